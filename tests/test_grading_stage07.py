"""The grader on the real stage-07 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the roll-arm mistake
(the roll centre's height h_r for the roll arm h_g) is diagnosed."""
import pytest

from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

RIGHT = 'roll_gain = d["m_s"] * d["h_g"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"])'
WRONG = 'roll_gain = d["m_s"] * d["h_r"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_r"])'


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage07"), "07_vehicle_dae",
                       mistakes={"roll_arm": (RIGHT, WRONG)}, assignment_cache=assignment_cache)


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
    q = by_id(rec)
    assert q["roll_gain"]["status"] == "fail" and q["roll_gain"]["score"] == 0
    assert "roll centre h_r" in (q["roll_gain"]["diagnosis"] or "")
    assert rec["score"] == assignment.max_points - 2
    assert "**Diagnosis:**" in (out / "feedback" / "roll_arm.md").read_text()


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18); the broken
    submission (a fix below a check run before it, a renamed answer, a skipped provided cell)
    loses only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
