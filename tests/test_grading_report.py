"""The class report (``OUT/report.html``, course_lib.grading.classreport), without kernels.

Records are made by code (tests/class_records.py: a class of 40 on the small assignment of
grading_corpus, with diagnosed mistakes, review cases, a hostile student name) or by hand; the
report is parsed with the standard library and its numbers held to the gradebook written from
the same records. A pure file (PURE_FILES in the root conftest.py): the real batch is graded in
tests/test_grading_stage01.py, the rendering in Chromium in tests/test_browser_report.py.
"""
import base64
import json
import re
from collections import Counter

import pytest
import sympy as sp

from class_records import (HOSTILE, HOSTILE_MESSAGE, MISTAKES_M, ReportReader, assignment,
                           assert_report_matches_gradebook, synthetic_records, write_batch)
from course_lib.grading import cli as grading_cli
from course_lib.grading import classreport
from course_lib.grading.report import write_json


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "out"
    records = synthetic_records(40)
    text = write_batch(out, records)
    return {"out": out, "records": records, "text": text, "report": ReportReader(text)}


def test_the_numbers_are_the_gradebooks(batch):
    report = assert_report_matches_gradebook(batch["out"])
    # and the table shows them: the mean cell's text is the data attribute
    m = report.find("td", **{"class": "num mean"})
    assert [t for _, t in m] == [a["data-mean"] for a in report.rows("question").values()] + \
        [report.rows("total")["total"]["data-mean"]]


def test_a_wrong_mean_is_caught(batch, tmp_path):
    """The agreement check itself can fail: a report of other records does not pass it."""
    out = tmp_path / "out"
    write_batch(out, batch["records"])
    classreport.write_report(out, synthetic_records(40, seed=2), assignment=assignment())
    with pytest.raises(AssertionError):
        assert_report_matches_gradebook(out)


def test_mistakes_are_counted_by_the_matched_key_with_one_example(batch):
    records, report = batch["records"], batch["report"]
    wrong_m = sorted(((r["student"], q) for r in records for q in r["questions"]
                      if q["id"] == "M" and q["status"] in ("fail", "invalid")),
                     key=lambda sq: sq[0])
    expected = Counter(q.get("matched") or q.get("diagnosis") or q["message"] for _, q in wrong_m)
    rows = report.find("tr", data_question="M", **{"class": "mistake"})
    got = {a["data-key"]: int(a["data-count"]) for a, _ in rows}
    assert got == dict(expected)
    counts = [int(a["data-count"]) for a, _ in rows]
    assert counts == sorted(counts, reverse=True) and counts[0] >= 5
    top = rows[0][0]
    assert (top["data-by"], top["data-key"]) == ("matched", "missing_inertia")
    # the example is the first student's message, and the diagnosis is said in words
    first = next(s for s, q in wrong_m if q.get("matched") == "missing_inertia")
    example = report.find("td", **{"class": "example", "data-student": first})
    assert example and example[0][1] == MISTAKES_M[0][3]
    what = next(t for a, t in report.find("td", **{"class": "what"}) if "missing_inertia" in t)
    assert "rotational inertia I" in what


def test_without_a_matched_key_mistakes_are_grouped_by_diagnosis_then_message(batch):
    report, records = batch["report"], batch["records"]
    j_fails = sum(q["status"] == "fail" for r in records for q in r["questions"]
                  if q["id"] == "J")
    rows = report.find("tr", data_question="J", **{"class": "mistake"})
    assert [(a["data-by"], int(a["data-count"])) for a, _ in rows] == [("diagnosis", j_fails)]
    shape = [a for a, _ in report.find("tr", data_question="M", data_by="message")]
    assert {a["data-key"] for a in shape} >= {MISTAKES_M[2][3]}


def test_the_not_answered_are_counted_apart_from_the_mistakes(batch):
    records = batch["records"]
    for qid in ("M", "V", "J"):
        st = Counter(q["status"] for r in records for q in r["questions"] if q["id"] == qid)
        row = batch["report"].rows("question")[qid]
        assert int(row["data-answered"]) == st["pass"] + st["fail"] + st["invalid"]
        assert int(row.get("data-status-unanswered", 0)) == st["unanswered"]
        text = batch["report"].find("section", data_question=qid)[0][1]
        if st["unanswered"]:
            assert f"{st['unanswered']} unanswered" in text


def test_the_review_list_says_why(batch):
    report, records = batch["report"], batch["records"]
    review = {r["student"]: r for r in records if r["status"] == "needs review"}
    rows = {a["data-student"]: (a, t) for a, t in report.find("tr", **{"class": "review"})}
    assert set(rows) == set(review) and len(review) == 4
    for student, rec in review.items():
        attrs, text = rows[student]
        assert attrs["data-reasons"] == " ".join(p["code"] for p in rec["reasons"])
        for p in rec["reasons"]:
            assert p["message"] in text
    codes = {a["data-code"]: int(a["data-count"]) for a, _ in report.find("tr")
             if "data-code" in a}
    assert codes == {"cell-timeout": 2, "kernel-died": 1, "unreadable-notebook": 1}
    assert not report.find(id="all-review")


def test_hostile_names_and_messages_stay_text(batch):
    text, report = batch["text"], batch["report"]
    assert report.scripts == 0 and "<script" not in text.lower()
    assert "<img src=x" not in text and "onerror=alert" not in text.replace("onerror=alert(1)&gt;",
                                                                            "")
    # read back as text, exactly what the student wrote
    assert report.find("td", **{"class": "example", "data-student": HOSTILE})[0][1] == \
        HOSTILE_MESSAGE
    assert any(HOSTILE in t for _, t in report.find("td", **{"class": "who"}))
    assert HOSTILE in [a["data-student"] for a, _ in report.find("tr", **{"class": "time"})]


def test_nothing_is_fetched_from_elsewhere(batch):
    text, report = batch["text"], batch["report"]
    assert report.links and all(v.startswith("data:image/png;base64,") for v in report.links)
    for pattern in ("http://", "https://", "url(", "@import", "<link", "<iframe", "<object"):
        assert pattern not in text, pattern
    assert not re.search(r"""(src|href)\s*=\s*["']?//""", text)


def test_the_plots_are_pngs(batch):
    images = batch["report"].images
    assert len(images) == 2      # the score distributions, the times
    for src in images:
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_the_times_are_the_records(batch):
    records, report = batch["records"], batch["report"]
    timed = [r for r in records if r["timings"].get("total") is not None]
    summary = report.find(id="time-summary")[0]
    assert int(summary[0]["data-n"]) == len(timed) == len(records) - 1
    assert float(summary[0]["data-total"]) == pytest.approx(sum(r["timings"]["total"]
                                                                for r in timed), abs=1e-3)
    assert "1 submission(s) were not run" in summary[1]
    rows = [a for a, _ in report.find("tr", **{"class": "time"})]
    assert len(rows) == len(timed)
    totals = [float(a["data-total"]) for a in rows]
    assert totals == sorted(totals, reverse=True)      # the slowest first


def test_an_empty_batch_says_so(tmp_path):
    text = write_batch(tmp_path / "out", [])
    report = ReportReader(text)
    assert report.title == "Class report: 01_small"
    summary = report.find(id="summary")[0]
    assert summary[0]["data-n"] == "0" and "batch is empty" in summary[1]
    assert not report.images
    assert list(report.rows("question")) == ["M", "V", "V_level", "J"]   # the questions, no numbers
    assert_report_matches_gradebook(tmp_path / "out")


def test_a_question_nobody_answered_and_a_batch_all_in_review(tmp_path):
    records = synthetic_records(6)
    for rec in records:
        rec["status"] = "needs review"
        rec["reasons"] = rec["reasons"] or [{"code": "not-utf8", "message": "not UTF-8"}]
        j = next(q for q in rec["questions"] if q["id"] == "J")
        j.update(status="unanswered", score=0.0, message="`J` is still `...`.")
        rec["score"] = round(sum(q["score"] for q in rec["questions"]), 6)
    report = ReportReader(write_batch(tmp_path / "out", records))
    row = report.rows("question")["J"]
    assert "nobody" in row["class"] and row["data-answered"] == "0"
    nobody = report.find("p", **{"class": "warning nobody"})
    assert len(nobody) == 1 and "Nobody answered question J" in nobody[0][1]
    all_review = report.find(id="all-review")
    assert all_review and "Every submission (6) needs review" in all_review[0][1]
    assert_report_matches_gradebook(tmp_path / "out")


def test_course_grade_report_rebuilds_the_same_file(batch, tmp_path, capsys):
    written = (batch["out"] / "report.html").read_bytes()
    (batch["out"] / "report.html").unlink()
    parser = __import__("argparse").ArgumentParser()
    grading_cli.add_arguments(parser)
    assert grading_cli.run(parser.parse_args(["--report", str(batch["out"])])) == 0
    assert "40 record(s)" in capsys.readouterr().out
    assert (batch["out"] / "report.html").read_bytes() == written
    # a record left from a submission no longer in the batch is not in the gradebook: left out
    stale = dict(batch["records"][0], student="gone")
    write_json(batch["out"] / "records" / "gone.json", stale)
    assert grading_cli.run(parser.parse_args(["--report", str(batch["out"])])) == 0
    assert "1 record(s) of students the gradebook does not list left out" in \
        capsys.readouterr().out
    assert (batch["out"] / "report.html").read_bytes() == written
    (batch["out"] / "records" / "gone.json").unlink()
    assert grading_cli.run(parser.parse_args(["--report", str(tmp_path)])) == 2
    assert "no records/ folder" in capsys.readouterr().err


def test_an_empty_folder_of_submissions_gets_a_report(tmp_path):
    """``grade_batch`` on a folder with no submission (no kernel is started) writes the report
    beside the empty gradebook."""
    from course_lib.grading import grade_batch
    from course_lib.grading.assignment import Assignment, Question
    assign = Assignment(name="01_small", source=str(tmp_path / "01_small.ipynb"), sha256="0",
                        questions=(Question(id="M", kind="compare", points=2, hidden=False,
                                            answer="M"),))
    (tmp_path / "subs").mkdir()
    summary = grade_batch(tmp_path / "subs", assign, tmp_path / "out", workers=1,
                          sandbox="none", progress=False)
    assert summary.total == 0
    report = ReportReader((tmp_path / "out" / "report.html").read_text(encoding="utf-8"))
    assert report.find(id="summary")[0][0]["data-n"] == "0"
    assert list(report.rows("question")) == ["M"]
    assert_report_matches_gradebook(tmp_path / "out")


def test_the_verdict_records_the_mistake_its_diagnosis_matched():
    """What the report groups by comes from the check: ``details["matched"]`` in the record."""
    from course_lib.grading import _export
    from course_lib.grading.assignment import Question
    from course_lib.grading.execute import Exported
    from course_lib.grading.verdict import judge
    m, a = sp.symbols("m a")
    q = Question(id="M", kind="mass_matrix", points=2, hidden=False, answer="M",
                 model={"builder": "single_pendulum", "options": {}})
    data = json.loads(json.dumps(_export.encode(sp.Matrix([[m * a**2]]))))
    v = judge(q, Exported("M", data=data, where="check cell"))
    assert v.status == "fail" and v.diagnosis
    assert v.matched and v.to_dict()["matched"] == v.matched
    assert classreport.mistake_key(v.to_dict()) == ("matched", v.matched)
    I = sp.Symbol("I")
    right = json.loads(json.dumps(_export.encode(sp.Matrix([[I + m * a**2]]))))
    assert judge(q, Exported("M", data=right, where="check cell")).matched == ""
