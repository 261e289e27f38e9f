"""The grader on the real 01 assignment: the solution and a solution worked out of order, graded
as their checks showed (stage 01)."""
import pytest

from stage_grading import assert_graded_as_seen, grade_stage  # tests/ is on sys.path


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage01"), "01_single_pendulum", mistakes={},
                       assignment_cache=assignment_cache)


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed; the broken submission loses
    only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)
