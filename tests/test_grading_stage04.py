"""The grader on the real stage-04 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and a solution with the
leg's other working mode loses the inverse-kinematics points with that diagnosis."""
import pytest

from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

RIGHT_MODE = "return sp.atan2(d[1], d[0]) + mode * beta"
OTHER_MODE = "return sp.atan2(d[1], d[0]) - mode * beta"   # the elbow on the other side


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage04"), "04_parallel_platforms",
                       mistakes={"other_mode": (RIGHT_MODE, OTHER_MODE)},
                       assignment_cache=assignment_cache)


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    assert {q.id for q in assignment.questions} >= {"closure", "ik", "A", "B", "Mx",
                                                     "phi_singular", "assembly_mode", "serial",
                                                     "t_close"}
    assert any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_other_working_mode_is_diagnosed(graded):
    _, recs, _ = graded
    q = by_id(recs["other_mode"])
    assert q["ik"]["status"] == "fail" and q["ik_leg3_mode"]["status"] == "fail"
    assert "other working mode" in q["ik"]["diagnosis"]
    assert q["closure"]["status"] == "pass" and q["A"]["status"] == "pass"


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18); the broken
    submission (a fix below a check run before it, a renamed answer, a skipped provided cell)
    loses only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
