"""The grader on the real stage-05 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the faulty step of
the stage -- the mass matrix of the planar pendulum -- is graded with its diagnosis."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import AssignmentError, KernelFactory, Limits, grade_batch
from course_lib.grading import load_assignment

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "05_furuta_pendulum.ipynb"
EXERCISE = ROOT / "exercises" / "05_furuta_pendulum.ipynb"
LIMITS = Limits(cell_timeout=90, timeout=240)
OMEGA_B = "omega_B = sp.Matrix([theta2.diff(t), theta1.diff(t) * s2, theta1.diff(t) * c2])"
PLANAR = "omega_B = sp.Matrix([theta2.diff(t), 0, 0])"


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    if not SOLUTION.exists() or not EXERCISE.exists():
        pytest.skip("the stage-05 notebooks are not there")
    root = tmp_path_factory.mktemp("stage05")
    factory = KernelFactory(LIMITS, protected=[root, SOLUTION.parent])
    try:
        try:
            assignment = load_assignment(SOLUTION, cache_dir=assignment_cache, factory=factory)
        except AssignmentError as exc:
            if "has no attribute" in str(exc):
                pytest.skip(f"the solution does not run yet: {exc}")
            raise
        subs = root / "subs"
        subs.mkdir()
        nb = nbformat.read(SOLUTION, as_version=4)
        nbformat.write(nb, subs / "solution.ipynb")
        (subs / "exercise.ipynb").write_bytes(EXERCISE.read_bytes())
        assert any(OMEGA_B in c.source for c in nb.cells), "the solution no longer has " + OMEGA_B
        for c in nb.cells:   # the planar pendulum: the arm's rotation not resolved in B
            c.source = c.source.replace(OMEGA_B, PLANAR)
        nbformat.write(nb, subs / "planar.ipynb")
        out = root / "out"
        grade_batch(subs, assignment, out, workers=1, limits=LIMITS, progress=False,
                    factory=factory)
    finally:
        factory.close()
    recs = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, recs, out


def by_id(rec):
    return {q["id"]: q for q in rec["questions"]}


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    ids = {q.id for q in assignment.questions}
    assert {"T", "V", "M", "kane", "AB_up", "poles_zero", "poles_up", "poles_centred",
            "kane_M", "AB_down"} <= ids
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_planar_pendulum_is_diagnosed(graded):
    _, recs, out = graded
    rec = recs["planar"]
    q = by_id(rec)
    assert q["T"]["status"] == "fail" and q["M"]["status"] == "fail"
    assert "the single moment J2xx about its joint axis B.x" in (q["M"]["diagnosis"] or "")
    # Kane's route is the student's own and right; the poles upright barely see the tensor
    assert q["kane"]["status"] == "pass"
    assert 0 < rec["score"] < rec["max_score"]
    assert "**Diagnosis:**" in (out / "feedback" / "planar.md").read_text()
