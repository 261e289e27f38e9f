"""The grader on the real stage-08 assignment (the final project, the 3-RPR platform), in one batch:
the solution scores full marks on the checks and, with the instructor's rubric scores merged from
a CSV, full marks in all; the exercise as generated scores nothing, its rubric items pending; a
solution that puts the rod's centre of mass ``a2`` from the base (the intuitive slip of the hand
route) loses the points of the two answers built from that kinetic energy, and only those."""
import csv
import io

import pytest

from course_lib.grading.manual import ManualScoresError, merge_manual
from course_lib.grading.report import PENDING
from stage_grading import assert_graded_as_seen, by_id, grade_stage  # tests/ is on sys.path

ROD_RIGHT = "(rho[i] - a2)**2 * psi_dot[i]**2"
ROD_WRONG = "a2**2 * psi_dot[i]**2"          # the rod's centre of mass measured from A_i


@pytest.fixture(scope="module")
def graded(tmp_path_factory, assignment_cache):
    return grade_stage(tmp_path_factory.mktemp("stage08"), "08_final_project",
                       mistakes={"rod_com": (ROD_RIGHT, ROD_WRONG)},
                       assignment_cache=assignment_cache)


def _book(out):
    return {r["student_id"]: r for r in csv.DictReader(io.StringIO(
        (out / "gradebook.csv").read_text()))}


def test_the_assignment_has_checks_and_rubric_items(graded):
    assignment, _, _ = graded
    assert {q.id for q in assignment.questions} == {"closure", "closure_leg3", "ik", "M9",
                                                    "M9_mech", "Mx", "A", "B"}
    assert [(m.id, m.points) for m in assignment.manual] == [
        ("workspace", 2.0), ("tracking_bound", 3.0), ("routes", 2.0)]
    assert any(q.hidden for q in assignment.questions)


def test_the_solution_scores_full_marks_with_the_rubric_merged(graded, tmp_path):
    assignment, recs, out = graded
    rec = recs["solution"]
    assert rec["status"] == "graded", rec["reasons"]
    assert rec["score"] == assignment.max_points
    book = _book(out)
    assert {book["solution"][m.id] for m in assignment.manual} == {PENDING}
    assert "student,item,points,comment" in (out / "manual_template.csv").read_text()
    scores = tmp_path / "scores.csv"
    scores.write_text("student,item,points,comment\n" + "".join(
        f"solution,{m.id},{m.points:g},as the rubric asks\n" for m in assignment.manual))
    merge_manual(out, assignment, scores)
    book = _book(out)
    most = assignment.max_points + sum(m.points for m in assignment.manual)
    assert float(book["solution"]["total"]) == float(book["solution"]["max_points"]) == most
    assert book["exercise"]["total"] == "0"
    assert {book["exercise"][m.id] for m in assignment.manual} == {PENDING}
    feedback = (out / "feedback" / "solution.md").read_text()
    assert f"**Score: {most:g} / {most:g}**" in feedback
    # a bad row after that changes nothing of what is merged
    scores.write_text("student,item,points\nsolution,routes,5\n")
    with pytest.raises(ManualScoresError, match="more than the item's maximum 2"):
        merge_manual(out, assignment, scores)
    assert float(_book(out)["solution"]["total"]) == most


def test_the_exercise_is_unanswered_everywhere(graded):
    _, recs, _ = graded
    rec = recs["exercise"]
    assert rec["score"] == 0
    assert {q["status"] for q in rec["questions"]} == {"unanswered"}
    assert {m["status"] for m in rec["manual"]} == {"pending"}


def test_the_rod_measured_from_the_base_loses_the_energy_points(graded):
    assignment, recs, _ = graded
    q = by_id(recs["rod_com"])
    lost = {k for k, v in q.items() if v["status"] != "pass"}
    assert lost == {"M9", "Mx"}, {k: q[k]["message"] for k in lost}
    assert recs["rod_com"]["score"] == assignment.max_points - q["M9"]["points"] - q["Mx"]["points"]


def test_graded_as_seen(graded):
    """Every question's grade is the verdict its own check showed (issue 18)."""
    assert_graded_as_seen(*graded)
