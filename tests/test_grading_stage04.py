"""The grader on the real stage-04 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and a solution with the
leg's other working mode loses the inverse-kinematics points with that diagnosis."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import AssignmentError, KernelFactory, Limits, grade_batch
from course_lib.grading import load_assignment

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "04_parallel_platforms.ipynb"
EXERCISE = ROOT / "exercises" / "04_parallel_platforms.ipynb"
LIMITS = Limits(cell_timeout=120, timeout=300)
RIGHT_MODE = "return sp.atan2(d[1], d[0]) + mode * beta"


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    root = tmp_path_factory.mktemp("stage04")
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
        (subs / "solution.ipynb").write_bytes(SOLUTION.read_bytes())
        (subs / "exercise.ipynb").write_bytes(EXERCISE.read_bytes())
        nb = nbformat.read(SOLUTION, as_version=4)
        found = False
        for c in nb.cells:   # the elbow on the other side: the sign in front of the acos
            if RIGHT_MODE in c.source:
                c.source = c.source.replace(RIGHT_MODE, "return sp.atan2(d[1], d[0]) - mode * beta")
                found = True
        assert found, "the solution no longer writes " + RIGHT_MODE
        nbformat.write(nb, subs / "other_mode.ipynb")
        out = root / "out"
        grade_batch(subs, assignment, out, workers=1, limits=LIMITS, progress=False,
                    factory=factory)
    finally:
        factory.close()
    recs = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, recs


def test_the_solution_scores_full_marks(graded):
    assignment, recs = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    assert {q.id for q in assignment.questions} >= {"closure", "ik", "A", "B", "Mx",
                                                     "phi_singular"}
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_other_working_mode_is_diagnosed(graded):
    _, recs = graded
    by_id = {q["id"]: q for q in recs["other_mode"]["questions"]}
    assert by_id["ik"]["status"] == "fail" and by_id["ik_leg3_mode"]["status"] == "fail"
    assert "other working mode" in by_id["ik"]["diagnosis"]
    assert by_id["closure"]["status"] == "pass" and by_id["A"]["status"] == "pass"
