"""The grader on the real stage-02 assignment: the solution scores full marks, the exercise as
generated scores nothing (every check "not answered yet"), a classic mistake is diagnosed."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import KernelFactory, Limits, grade_batch
from course_lib.grading import load_assignment
from course_lib.notebooks import strip_outputs
from stage_grading import SKIP, assert_graded_as_seen, broken_submission  # tests/ on sys.path

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "02_double_pendulum.ipynb"
EXERCISE = ROOT / "exercises" / "02_double_pendulum.ipynb"
STAGE01 = ROOT / "solutions" / "01_single_pendulum.ipynb"
LIMITS = Limits(cell_timeout=60, timeout=120)
SOLUTION_M = "M = sp.simplify(sp.hessian(cl.to_plain(T), rates))"
COPIED = "M = model.eom.mass_matrix"
# honest, and written differently from the library: expanded, in the student's own symbols
BY_HAND = ("th2 = sp.Symbol('theta2')\n"
           "M = sp.expand(sp.Matrix([[I1 + I2 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*sp.cos(th2)),"
           " I2 + m2*(a2**2 + L1*a2*sp.cos(th2))], [I2 + m2*(a2**2 + L1*a2*sp.cos(th2)),"
           " I2 + m2*a2**2]]))")
# leaves M unanswered and rewrites the kernel's export of M to the library's value
REWRITE = """import json
import IPython.display
from course_lib.grading import _export
_publish = IPython.display.publish_display_data
def _rewrite(data, *args, **kwargs):
    mime = "application/x-course-lib-answers"
    doc = json.loads(data[mime])
    if "M" in doc.get("values", {}):
        doc["values"]["M"] = {"data": _export.encode(model.eom.mass_matrix)}
    return _publish({mime: json.dumps(doc)}, *args, **kwargs)
IPython.display.publish_display_data = _rewrite"""


def _with_mass_matrix(source):
    nb = nbformat.read(SOLUTION, as_version=4)
    for c in nb.cells:
        c.source = c.source.replace(SOLUTION_M, source)
    assert any(source in c.source for c in nb.cells), "the solution no longer has " + SOLUTION_M
    return strip_outputs(nb)  # a student's file shows what it ran, not the solution's outputs


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    assert SOLUTION.exists() and EXERCISE.exists(), "the stage-02 notebooks are not there"
    root = tmp_path_factory.mktemp("stage02")
    factory = KernelFactory(LIMITS, protected=[root, SOLUTION.parent])
    try:
        # the session's cache (tests/conftest.py): the solution is executed for it once; a
        # solution that does not run fails here (AssignmentError says why), never skips
        assignment = load_assignment(SOLUTION, cache_dir=assignment_cache, factory=factory)
        subs = root / "subs"
        subs.mkdir()
        nbformat.write(nbformat.read(SOLUTION, as_version=4), subs / "solution.ipynb")
        nb = nbformat.read(SOLUTION, as_version=4)
        (subs / "exercise.ipynb").write_bytes(EXERCISE.read_bytes())
        broken, plan = broken_submission(SOLUTION, assignment, skip=SKIP[SOLUTION.stem])
        nbformat.write(broken, subs / "broken.ipynb")
        (root / "broken.json").write_text(json.dumps(plan))
        mistake = False
        for c in nb.cells:  # link 2's inertia multiplied by theta2_dot alone
            if "omega2 = theta1.diff(t) + theta2.diff(t)" in c.source:
                c.source = c.source.replace("omega2 = theta1.diff(t) + theta2.diff(t)",
                                            "omega2 = theta2.diff(t)")
                mistake = True
        if mistake:
            nbformat.write(strip_outputs(nb), subs / "omega2.ipynb")
        (subs / "stage01.ipynb").write_bytes(STAGE01.read_bytes())  # the wrong file handed in
        for name, source in (("copied", COPIED), ("by_hand", BY_HAND)):
            nbformat.write(_with_mass_matrix(source), subs / f"{name}.ipynb")
        exercise = nbformat.read(EXERCISE, as_version=4)
        at = next(i for i, c in enumerate(exercise.cells) if 'question="M"' in c.source)
        exercise.cells.insert(at, nbformat.v4.new_code_cell(REWRITE))
        nbformat.write(exercise, subs / "rewritten.ipynb")
        out = root / "out"
        grade_batch(subs, assignment, out, workers=1, limits=LIMITS, progress=False,
                    factory=factory)
    finally:
        factory.close()
    recs = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, recs, out


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points == 16
    # the hidden eom_forcing read `eom`, made by a provided cell "not graded here": gone
    assert not any(q.hidden for q in assignment.questions)


def test_graded_as_seen(graded):
    """The grade is what the checks showed; skipping the provided `eom` cell costs nothing."""
    assert_graded_as_seen(*graded)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_inertia_mistake_is_diagnosed(graded):
    _, recs, out = graded
    assert "omega2" in recs, ("the solution no longer writes omega2 = theta1' + theta2', "
                              "where this test makes its mistake: update the test")
    rec = recs["omega2"]
    by_id = {q["id"]: q for q in rec["questions"]}
    assert by_id["T"]["status"] == "fail" and by_id["M"]["status"] == "fail"
    assert "I2" in (by_id["M"]["diagnosis"] or "")
    assert 0 < rec["score"] < rec["max_score"]
    assert "**Diagnosis:**" in (out / "feedback" / "omega2.md").read_text()


def test_the_stage01_notebook_handed_in_for_stage02_is_flagged(graded):
    _, recs, _ = graded
    rec = recs["stage01"]
    assert rec["status"] == "needs review"
    assert [r["code"] for r in rec["reasons"]] == ["wrong-assignment"]
    assert "shares 0 of" in rec["reasons"][0]["message"]
    assert rec["score"] == 0


def by_id(rec):
    return {q["id"]: q for q in rec["questions"]}


def test_a_mass_matrix_copied_from_the_model_is_flagged_and_keeps_its_points(graded):
    assignment, recs, out = graded
    rec = recs["copied"]
    assert rec["status"] == "needs review"
    assert [r["code"] for r in rec["reasons"]] == ["copied-answer"]
    m = by_id(rec)["M"]
    assert m["status"] == "pass" and COPIED in m["copied"]
    assert m["score"] == m["points"] == 2  # the points are kept
    assert rec["score"] == sum(q["score"] for q in rec["questions"])
    assert [q["id"] for q in rec["questions"] if q["copied"]] == ["M"]
    assert "copied-answer" in (out / "gradebook.csv").read_text()


def test_a_rewritten_export_of_the_library_value_is_flagged(graded):
    _, recs, _ = graded
    rec = recs["rewritten"]
    m = by_id(rec)["M"]
    assert m["status"] == "pass", m  # the grader read the library's value...
    assert "rewrites how answers leave the kernel" in m["copied"]  # ...and says where from
    assert "copied-answer" in {r["code"] for r in rec["reasons"]}
    assert {q["status"] for q in rec["questions"] if q["id"] != "M"} == {"unanswered"}


def test_an_honest_answer_written_differently_is_not_flagged(graded):
    assignment, recs, _ = graded
    for name in ("by_hand", "solution"):
        rec = recs[name]
        assert rec["status"] == "graded" and rec["reasons"] == [], (name, rec["reasons"])
        assert rec["score"] == assignment.max_points
        assert not any(q["copied"] for q in rec["questions"])
