"""The grader on the real stage-03 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every visible check "not answered yet"), and a solution
with the coupler's inertia taken about its pin A is diagnosed by the closed-loop provider."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import KernelFactory, Limits, grade_batch, load_assignment

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "03_four_bar.ipynb"
EXERCISE = ROOT / "exercises" / "03_four_bar.ipynb"
LIMITS = Limits(cell_timeout=120, timeout=300)
RIGHT = "T += (I1 * theta1.diff(t)**2 + I2 * theta2.diff(t)**2 + I3 * theta3.diff(t)**2) / 2"
ABOUT_A = ("T += (I1 * theta1.diff(t)**2 + (I2 + m2 * (a2**2 + h2**2)) * theta2.diff(t)**2"
           " + I3 * theta3.diff(t)**2) / 2")


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    root = tmp_path_factory.mktemp("stage03")
    factory = KernelFactory(LIMITS, protected=[root, SOLUTION.parent])
    try:
        assignment = load_assignment(SOLUTION, cache_dir=assignment_cache, factory=factory)
        subs = root / "subs"
        subs.mkdir()
        nb = nbformat.read(SOLUTION, as_version=4)
        nbformat.write(nb, subs / "solution.ipynb")
        (subs / "exercise.ipynb").write_bytes(EXERCISE.read_bytes())
        assert any(RIGHT in c.source for c in nb.cells), "the solution no longer writes " + RIGHT
        for c in nb.cells:
            c.source = c.source.replace(RIGHT, ABOUT_A)
        nbformat.write(nb, subs / "about_A.ipynb")
        out = root / "out"
        grade_batch(subs, assignment, out, workers=1, limits=LIMITS, progress=False,
                    factory=factory)
    finally:
        factory.close()
    recs = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, recs


def by_id(rec):
    return {q["id"]: q for q in rec["questions"]}


def test_the_solution_scores_full_marks(graded):
    assignment, recs = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_coupler_inertia_about_its_pin_is_diagnosed(graded):
    _, recs = graded
    rec = recs["about_A"]
    q = by_id(rec)
    assert q["M_aug"]["status"] == "fail"
    assert "the moment of inertia of the coupler about its pivot" in q["M_aug"]["diagnosis"]
    assert q["phi"]["status"] == "pass"          # the loop closure does not depend on it
    assert 0 < rec["score"] < rec["max_score"]
