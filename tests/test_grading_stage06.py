"""The grader on the real stage-06 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the intuitive mistake
-- the LQR gain designed about hanging -- is diagnosed by name in the gradebook's feedback."""
import pytest

from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

DESIGN = "K, P, E = control.lqr(up.A, up.B, Q, R)"
HANGING = "K, P, E = control.lqr(cl.linearize(model).A, cl.linearize(model).B, Q, R)"


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage06"), "06_furuta_control",
                       mistakes={"hanging": (DESIGN, HANGING)}, assignment_cache=assignment_cache)


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points == 10
    # no hidden check: the one that re-graded the gain K a second time is gone (issue 18)
    assert {q.id for q in assignment.questions} == {"K", "fall_time", "beta", "authority",
                                                     "arm_drift"}
    assert not any(q.hidden for q in assignment.questions)


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}


def test_the_gain_of_the_hanging_equilibrium_is_diagnosed(graded):
    _, recs, out = graded
    rec = recs["hanging"]
    q = by_id(rec)
    assert q["K"]["status"] == "fail" and "K_stabilizes" not in q   # charged once
    assert "designed for the wrong equilibrium" in q["K"]["diagnosis"]
    assert {q[k]["status"] for k in ("fall_time", "beta", "authority", "arm_drift")} == {"pass"}
    assert rec["score"] == 7 == rec["max_score"] - q["K"]["points"]
    assert "wrong equilibrium" in (out / "feedback" / "hanging.md").read_text()


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18); the broken
    submission (a fix below a check run before it, a renamed answer, a skipped provided cell)
    loses only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
