"""Manually graded (rubric) items: the marker, "manual: pending", and the merge of an instructor's CSV.

Pure: the records are written by hand the way a batch writes them (no kernel starts); the
stage-08 batch (tests/test_grading_stage08.py) does the same on a real assignment.
"""
import argparse
import csv
import io
import json

import nbformat
import pytest

from course_lib import notebooks as nbs
from course_lib.grading import Assignment, Question
from course_lib.grading import cli as grading_cli
from course_lib.grading.assignment import _file_hash
from course_lib.grading.manual import (ManualItem, ManualScoresError, carry, merge_manual,
                                       scan_manual, template_csv)
from course_lib.grading.report import PENDING, feedback_markdown, gradebook_text, write_json

ITEMS = (ManualItem("discussion", 2.0, "c-7"), ManualItem("bound", 3.0, "c-9"))


def _assignment(source="sol.ipynb", sha="a" * 64):
    q = Question(id="T", kind="kinetic_energy", points=2.0, hidden=False, answer="T")
    return Assignment(name="sol", source=str(source), sha256=sha, questions=(q,), manual=ITEMS)


def _record(student, score=2.0, sha="s" * 64, assignment=None):
    assignment = assignment or _assignment()
    return {"student": student, "status": "graded", "reasons": [], "notes": [], "score": score,
            "max_score": 2.0, "assignment": {"name": "sol", "sha256": assignment.sha256},
            "submission": {"file": f"{student}.ipynb", "sha256": sha, "bytes": 1},
            "grader": {"version": "3"},
            "questions": [{"id": "T", "kind": "kinetic_energy", "points": 2.0, "hidden": False,
                           "status": "pass" if score else "fail", "score": score,
                           "message": "ok"}],
            "cells": [], "timings": {}, "sandbox": {}}


@pytest.fixture
def out(tmp_path):
    """An output folder as a batch leaves it: two graded students, manual items pending."""
    a = _assignment()
    folder = tmp_path / "out"
    for rec in (_record("alice"), _record("bob", score=0.0)):
        carry(folder, a, rec)
        write_json(folder / "records" / f"{rec['student']}.json", rec)
        (folder / "feedback").mkdir(parents=True, exist_ok=True)
        (folder / "feedback" / f"{rec['student']}.md").write_text(feedback_markdown(a, rec))
    recs = [json.loads(p.read_text()) for p in sorted((folder / "records").glob("*.json"))]
    (folder / "gradebook.csv").write_text(gradebook_text(a, recs))
    return folder


def _csv(path, rows, header=("student", "item", "points", "comment")):
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _gradebook(folder):
    return {r["student_id"]: r for r in csv.DictReader(io.StringIO(
        (folder / "gradebook.csv").read_text()))}


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# --- the marker ------------------------------------------------------------------------------
def _nb(*metas):
    cells = [nbformat.v4.new_markdown_cell("### BEGIN SOLUTION\nmy words\n### END SOLUTION")
             for _ in metas]
    for i, (c, m) in enumerate(zip(cells, metas)):
        c.id = f"c-{i}"
        if m is not None:
            c.metadata["manual"] = m
    return nbformat.v4.new_notebook(cells=cells)


def test_scan_reads_the_items_in_notebook_order():
    nb = _nb({"id": "b", "points": 3}, None, {"id": "a", "points": 1.5})
    assert scan_manual(nb) == (ManualItem("b", 3.0, "c-0"), ManualItem("a", 1.5, "c-2"))


@pytest.mark.parametrize("meta, words", [
    ({"points": 2}, "must be"), ({"id": "", "points": 2}, "must be"), ("d", "must be"),
    ({"id": "d", "points": 0}, "positive number of points"),
    ({"id": "d", "points": "2"}, "positive number of points"),
    ({"id": "d", "points": True}, "positive number of points"),
    ({"id": "T", "points": 1}, "used twice")])
def test_a_bad_marker_is_refused_with_what_to_write(meta, words):
    with pytest.raises(ValueError, match=words):
        scan_manual(_nb(meta), reserved=["T"])


def test_two_items_with_one_id_are_refused():
    with pytest.raises(ValueError, match="'d' of a manual item is used twice"):
        scan_manual(_nb({"id": "d", "points": 1}, {"id": "d", "points": 2}))


def test_the_exercise_keeps_the_marker_and_prompts_for_the_answer():
    ex = nbs.make_exercise(_nb({"id": "d", "points": 2}), name="x")
    assert ex.cells[0].metadata["manual"] == {"id": "d", "points": 2}
    assert ex.cells[0].source.startswith(nbs.MARKDOWN_PROMPT + "\n")   # then the header note


def test_the_assignment_cache_keeps_the_items():
    a = _assignment()
    assert Assignment.from_dict(a.to_dict()).manual == ITEMS


# --- pending ---------------------------------------------------------------------------------
def test_a_batch_lists_every_item_as_pending(out):
    book = _gradebook(out)
    assert book["alice"]["discussion"] == book["alice"]["bound"] == PENDING
    assert (book["alice"]["total"], book["alice"]["max_points"]) == ("2", "7")
    feedback = (out / "feedback" / "alice.md").read_text()
    assert "## Graded by your instructor" in feedback
    assert "| discussion | 2 | pending |" in feedback and "2 item(s) pending" in feedback
    rows = list(csv.reader(io.StringIO(template_csv(
        _assignment(), [json.loads(p.read_text()) for p in (out / "records").glob("*.json")]))))
    assert rows[0] == ["student", "item", "points", "comment"]
    assert rows[1:] == [["alice", "discussion", "", ""], ["alice", "bound", "", ""],
                        ["bob", "discussion", "", ""], ["bob", "bound", "", ""]]


def test_an_assignment_without_items_keeps_its_gradebook():
    a = Assignment(name="s", source="s.ipynb", sha256="a" * 64, questions=_assignment().questions)
    rec = _record("alice", assignment=a)
    carry("/nonexistent", a, rec)
    assert "manual" not in rec
    assert gradebook_text(a, [rec]).splitlines()[0] == \
        "student_id,T,total,max_points,status,reason"
    assert "Graded by your instructor" not in feedback_markdown(a, rec)


# --- the merge -------------------------------------------------------------------------------
def test_merged_scores_reach_records_feedback_and_gradebook(out, tmp_path):
    scores = _csv(tmp_path / "scores.csv", [("alice", "discussion", "2", "clear and complete"),
                                            ("alice", "bound", "2.5", "scaling not measured"),
                                            ("bob", "bound", "0", "")])
    done = merge_manual(out, _assignment(), scores)
    assert done == {"rows": 3, "students": ["alice", "bob"]}
    book = _gradebook(out)
    assert (book["alice"]["discussion"], book["alice"]["bound"], book["alice"]["total"],
            book["alice"]["max_points"]) == ("2", "2.5", "6.5", "7")
    assert (book["bob"]["discussion"], book["bob"]["bound"], book["bob"]["total"]) == \
        (PENDING, "0", "0")
    rec = json.loads((out / "records" / "alice.json").read_text())
    assert rec["score"] == 2.0                       # the autograded score is kept as it was
    assert [(m["id"], m["score"], m["status"]) for m in rec["manual"]] == \
        [("discussion", 2.0, "graded"), ("bound", 2.5, "graded")]
    feedback = (out / "feedback" / "alice.md").read_text()
    assert "**Score: 6.5 / 7**" in feedback and "| bound | 3 | 2.5 / 3 |" in feedback
    assert "scaling not measured" in feedback


def test_a_second_csv_adds_to_the_first_and_replaces_only_its_rows(out, tmp_path):
    merge_manual(out, _assignment(), _csv(tmp_path / "1.csv", [("alice", "discussion", "1", ""),
                                                               ("alice", "bound", "3", "")]))
    merge_manual(out, _assignment(), _csv(tmp_path / "2.csv", [("alice", "discussion", "2", "")],
                                          header=("student", "item", "points")))
    book = _gradebook(out)
    assert (book["alice"]["discussion"], book["alice"]["bound"], book["alice"]["total"]) == \
        ("2", "3", "7")


@pytest.mark.parametrize("rows, words", [
    ([("carol", "bound", "1", "")], "row 2 (student 'carol', item 'bound'): no graded "
                                    "submission of student 'carol'"),
    ([("alice", "essay", "1", "")], "row 2 (student 'alice', item 'essay'): the assignment has "
                                    "no manual item 'essay'; its items are discussion, bound"),
    ([("alice", "bound", "1", ""), ("bob", "bound", "3.5", "")],
     "row 3 (student 'bob', item 'bound'): points 3.5 is more than the item's maximum 3"),
    ([("alice", "bound", "-1", "")], "points -1 is negative"),
    ([("alice", "bound", "two", "")], "points 'two' is not a number"),
    ([("alice", "bound", "", "")], "points '' is not a number"),
    ([("alice", "bound", "nan", "")], "points 'nan' is not a number"),
    ([("alice", "bound", "1", ""), ("alice", "bound", "2", "")],
     "row 3 (student 'alice', item 'bound'): the same student and item as row 2"),
])
def test_a_bad_row_is_named_and_nothing_is_lost(out, tmp_path, rows, words):
    merge_manual(out, _assignment(), _csv(tmp_path / "ok.csv", [("bob", "discussion", "1", "")]))
    before = _snapshot(out)
    with pytest.raises(ManualScoresError) as err:
        merge_manual(out, _assignment(), _csv(tmp_path / "scores.csv", rows))
    assert words in str(err.value) and "nothing merged" in str(err.value)
    assert _snapshot(out) == before                     # every file as it was, byte for byte
    assert _gradebook(out)["bob"]["discussion"] == "1"


def test_every_bad_row_is_listed_at_once(out, tmp_path):
    with pytest.raises(ManualScoresError, match="3 problem") as err:
        merge_manual(out, _assignment(), _csv(tmp_path / "s.csv", [
            ("carol", "bound", "1", ""), ("alice", "essay", "1", ""), ("alice", "bound", "9", "")]))
    assert "row 2" in str(err.value) and "row 3" in str(err.value) and "row 4" in str(err.value)


@pytest.mark.parametrize("header, words", [
    (("student", "item", "comment"), "no column 'points'"),
    (("name", "item", "points"), "no column 'student'"),
    ((), "it reads \\(nothing\\)")])
def test_a_missing_column_is_named(out, tmp_path, header, words):
    before = _snapshot(out)
    path = tmp_path / "s.csv"
    path.write_text(",".join(header) + ("\nalice,bound,1\n" if header else ""))
    with pytest.raises(ManualScoresError, match=words):
        merge_manual(out, _assignment(), path)
    assert _snapshot(out) == before


def test_no_records_or_no_items_or_no_file(tmp_path, out):
    with pytest.raises(ManualScoresError, match="holds no records/ folder: grade the"):
        merge_manual(tmp_path / "empty", _assignment(), tmp_path / "s.csv")
    plain = Assignment(name="s", source="s.ipynb", sha256="a" * 64, questions=())
    with pytest.raises(ManualScoresError, match="has no manually graded item"):
        merge_manual(out, plain, tmp_path / "s.csv")
    with pytest.raises(ManualScoresError, match="no scores file"):
        merge_manual(out, _assignment(), tmp_path / "missing.csv")


def test_a_regrade_keeps_the_scores_and_a_new_notebook_makes_them_stale(out, tmp_path):
    a = _assignment()
    merge_manual(out, a, _csv(tmp_path / "s.csv", [("alice", "bound", "3", "good")]))
    same = carry(out, a, _record("alice"))            # the batch grading alice's notebook again
    assert same["manual"][1]["status"] == "graded" and same["manual"][1]["score"] == 3
    other = carry(out, a, _record("alice", sha="t" * 64))   # she handed in a new notebook
    assert other["manual"][1]["status"] == "stale"
    assert gradebook_text(a, [other]).splitlines()[1].split(",")[2:4] == [PENDING, PENDING]
    assert "was given for an earlier version" in feedback_markdown(a, other)


def test_the_cli_merges_and_refuses_with_exit_status_2(out, tmp_path, capsys):
    solution = tmp_path / "sol.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), solution)
    digest = _file_hash(solution)
    a = _assignment(solution, sha=digest)
    for path in (out / "records").glob("*.json"):   # graded against this very solution
        rec = json.loads(path.read_text())
        rec["assignment"]["sha256"] = digest
        write_json(path, rec)
    cache = out / ".cache" / f"assignment-sol-{digest[:16]}.json"
    cache.parent.mkdir()
    cache.write_text(json.dumps(a.to_dict()))
    parser = argparse.ArgumentParser()
    grading_cli.add_arguments(parser)
    assert "--manual" in parser.format_help()
    good = _csv(tmp_path / "good.csv", [("alice", "bound", "3", "")])
    args = parser.parse_args(["--assignment", str(solution), "--out", str(out),
                              "--manual", str(good)])
    assert grading_cli.run(args) == 0
    assert "1 manual score(s) of 1 student(s) merged" in capsys.readouterr().out
    assert _gradebook(out)["alice"]["bound"] == "3"
    bad = _csv(tmp_path / "bad.csv", [("alice", "bound", "4", "")])
    args = parser.parse_args(["--assignment", str(solution), "--out", str(out),
                              "--manual", str(bad)])
    assert grading_cli.run(args) == 2
    assert "more than the item's maximum 3" in capsys.readouterr().err
    args = parser.parse_args(["--manual", str(bad)])
    assert grading_cli.run(args) == 2
    assert "--assignment SOLUTION.ipynb and --out DIR required" in capsys.readouterr().err
