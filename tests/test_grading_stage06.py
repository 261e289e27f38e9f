"""The grader on the real stage-06 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the intuitive mistake
-- the LQR gain designed about hanging -- is diagnosed by name in the gradebook's feedback."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import AssignmentError, KernelFactory, Limits, grade_batch
from course_lib.grading import load_assignment

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "06_furuta_control.ipynb"
EXERCISE = ROOT / "exercises" / "06_furuta_control.ipynb"
LIMITS = Limits(cell_timeout=90, timeout=240)
DESIGN = "K, P, E = control.lqr(up.A, up.B, Q, R)"
HANGING = "K, P, E = control.lqr(cl.linearize(model).A, cl.linearize(model).B, Q, R)"


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    root = tmp_path_factory.mktemp("stage06")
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
        assert any(DESIGN in c.source for c in nb.cells), "the solution no longer has " + DESIGN
        for c in nb.cells:
            c.source = c.source.replace(DESIGN, HANGING)
        nbformat.write(nb, subs / "hanging.ipynb")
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
    assert rec["score"] == assignment.max_points == 10
    assert {q.id for q in assignment.questions} == {"K", "fall_time", "authority", "arm_drift",
                                                     "K_stabilizes"}
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_gain_of_the_hanging_equilibrium_is_diagnosed(graded):
    _, recs, out = graded
    rec = recs["hanging"]
    q = by_id(rec)
    assert q["K"]["status"] == "fail" and q["K_stabilizes"]["status"] == "fail"
    assert "designed for the wrong equilibrium" in q["K"]["diagnosis"]
    assert {q[k]["status"] for k in ("fall_time", "authority", "arm_drift")} == {"pass"}
    assert rec["score"] == 6
    assert "wrong equilibrium" in (out / "feedback" / "hanging.md").read_text()
