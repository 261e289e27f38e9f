"""The grader on the real stage-03 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every visible check "not answered yet"), and a solution
with the coupler's inertia taken about its pin A is diagnosed by the closed-loop provider."""
import pytest

from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

RIGHT = "T += (I1 * theta1.diff(t)**2 + I2 * theta2.diff(t)**2 + I3 * theta3.diff(t)**2) / 2"
ABOUT_A = ("T += (I1 * theta1.diff(t)**2 + (I2 + m2 * (a2**2 + h2**2)) * theta2.diff(t)**2"
           " + I3 * theta3.diff(t)**2) / 2")


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage03"), "03_four_bar",
                       mistakes={"about_A": (RIGHT, ABOUT_A)}, assignment_cache=assignment_cache)


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_coupler_inertia_about_its_pin_is_diagnosed(graded):
    _, recs, _ = graded
    rec = recs["about_A"]
    q = by_id(rec)
    assert q["M_aug"]["status"] == "fail"
    assert "the moment of inertia of the coupler about its pivot" in q["M_aug"]["diagnosis"]
    assert q["phi"]["status"] == "pass"          # the loop closure does not depend on it
    assert 0 < rec["score"] < rec["max_score"]


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18); the broken
    submission (a fix below a check run before it, a renamed answer, a skipped provided cell)
    loses only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
