"""The grader on the real 01 assignment: the solution and a solution worked out of order, graded
as their checks showed (stage 01)."""
import pytest

from class_records import assert_report_matches_gradebook  # tests/ is on sys.path
from stage_grading import assert_graded_as_seen, grade_stage


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage01"), "01_single_pendulum", mistakes={},
                       assignment_cache=assignment_cache)


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed; the broken submission loses
    only the question its run from the top did not answer, and that one goes to review."""
    assert_graded_as_seen(*graded)


def test_the_class_report_agrees_with_the_gradebook(graded):
    """The batch wrote report.html beside the gradebook, from the same records: the same
    numbers per question and in total, the broken submission in the review list with its
    reason, and the exercise as handed out counted as not answered, not as mistakes."""
    assignment, recs, out = graded
    report = assert_report_matches_gradebook(out)
    assert report.title == f"Class report: {assignment.name}"
    assert list(report.rows("question")) == [q.id for q in assignment.questions]
    review = {a["data-student"]: a for a, _ in report.find("tr", **{"class": "review"})}
    assert "broken" in review and "changed-after-check" in review["broken"]["data-reasons"]
    assert "solution" not in review
    times = {a["data-student"]: float(a["data-total"])
             for a, _ in report.find("tr", **{"class": "time"})}
    assert times == {name: pytest.approx(rec["timings"]["total"], abs=1e-3)
                     for name, rec in recs.items()}
    assert len(report.images) == 2
