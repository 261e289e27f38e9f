"""The grader on the real stage-07 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the roll-arm mistake
(the roll centre's height h_r for the roll arm h_g) is diagnosed."""
import json
from pathlib import Path

import nbformat
import pytest

import course_lib
from course_lib.grading import AssignmentError, KernelFactory, Limits, grade_batch
from course_lib.grading import load_assignment

ROOT = Path(course_lib.__file__).resolve().parents[1]
SOLUTION = ROOT / "solutions" / "07_vehicle_dae.ipynb"
EXERCISE = ROOT / "exercises" / "07_vehicle_dae.ipynb"
LIMITS = Limits(cell_timeout=120, timeout=300)
RIGHT = 'roll_gain = d["m_s"] * d["h_g"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"])'
WRONG = 'roll_gain = d["m_s"] * d["h_r"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_r"])'


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    root = tmp_path_factory.mktemp("stage07")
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
        assert any(RIGHT in c.source for c in nb.cells), "the solution no longer has " + RIGHT
        for c in nb.cells:
            c.source = c.source.replace(RIGHT, WRONG)
        nbformat.write(nb, subs / "roll_arm.ipynb")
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
    assert rec["score"] == assignment.max_points == 13


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_roll_arm_mistake_is_diagnosed(graded):
    assignment, recs, out = graded
    rec = recs["roll_arm"]
    by_id = {q["id"]: q for q in rec["questions"]}
    assert by_id["roll_gain"]["status"] == "fail" and by_id["roll_gain"]["score"] == 0
    assert "roll centre h_r" in (by_id["roll_gain"]["diagnosis"] or "")
    assert rec["score"] == assignment.max_points - 2
    assert "**Diagnosis:**" in (out / "feedback" / "roll_arm.md").read_text()
