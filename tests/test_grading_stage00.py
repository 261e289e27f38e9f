"""The grader on the real 00 assignment: the solution and a solution worked out of order, graded
as their checks showed (stage 00 (its Q3 answer, derived from the given T2, is not a copy))."""
import pytest

from stage_grading import assert_graded_as_seen, grade_stage  # tests/ is on sys.path


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage00"), "00_getting_started", mistakes={},
                       assignment_cache=assignment_cache)


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed; the broken submission loses
    only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)


def test_the_given_energy_is_not_a_copied_answer(graded):
    """Q3's T2 = cl.to_plain(double.kinetic_energy) is handed out by the exercise: the Hessian
    of it is the student's work, not "taken from the catalogue model" (issue 18)."""
    _, recs, _ = graded
    for name in ("solution", "broken"):
        assert "copied-answer" not in {r["code"] for r in recs[name]["reasons"]}, name
        assert not any(q["copied"] for q in recs[name]["questions"]), name
