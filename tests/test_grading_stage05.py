"""The grader on the real stage-05 assignment, in one batch: the solution scores full marks, the
exercise as generated scores nothing (every check "not answered yet"), and the faulty step of
the stage -- the mass matrix of the planar pendulum -- is graded with its diagnosis."""
import pytest

from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

OMEGA_B = "omega_B = sp.Matrix([theta2.diff(t), theta1.diff(t) * s2, theta1.diff(t) * c2])"
PLANAR = "omega_B = sp.Matrix([theta2.diff(t), 0, 0])"


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage05"), "05_furuta_pendulum",
                       mistakes={"planar": (OMEGA_B, PLANAR)}, assignment_cache=assignment_cache)


def test_the_solution_scores_full_marks(graded):
    assignment, recs, _ = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    ids = {q.id for q in assignment.questions}
    assert {"T", "V", "M", "kane", "AB_up", "poles_zero", "poles_up", "poles_centred"} == ids
    # the hidden kane_M (re-graded the student's system) and AB_down (called the student's
    # linear_ab(0) at the end of the notebook) are gone (issue 18)
    assert not any(q.hidden for q in assignment.questions)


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


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18); the broken
    submission (a fix below a check run before it, a renamed answer, a skipped provided cell)
    loses only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
