"""Records of a class made by code, and the reading of ``report.html`` the tests share.

:func:`synthetic_records` gives ``n`` records shaped as :func:`course_lib.grading.grade_submission`
writes them, for the small assignment of :mod:`grading_corpus` (M 2 points, V 1, V_level 1
hidden, J 1): diagnosed mistakes (with the ``matched`` key the grader records, and without it,
as older records are), invalid and missing answers, submissions sent to review (a cell timeout,
a dead kernel, a file that is no notebook) and timings; student 3 has a hostile name and message.
:class:`ReportReader` parses the report's ``data-`` attributes with the standard library's HTML
parser; :func:`assert_report_matches_gradebook` holds a batch's report to its gradebook.
"""
from __future__ import annotations

import csv
import io
import random
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

QUESTIONS = (("M", "mass_matrix", 2.0, False), ("V", "potential_energy", 1.0, False),
             ("V_level", "compare", 1.0, True), ("J", "compare", 1.0, False))
HOSTILE = '<script>alert("x")</script>&amp;'
HOSTILE_MESSAGE = 'your answer `M` is text, "<img src=x onerror=alert(1)>", not a SymPy expression'
#: (status, matched, diagnosis, message) of the mistakes of M, in the proportions drawn
MISTAKES_M = [
    ("fail", "missing_inertia", "Your mass matrix matches the model in which the rotational "
     "inertia I of the pendulum is left out.", "M[0, 0] is wrong: m*a**2 differs from I + m*a**2"),
    ("fail", "double_ma2", "Your mass matrix matches the model in which m a^2 is counted twice.",
     "M[0, 0] is wrong: I + 2*a**2*m differs"),
    ("fail", "", "", "your mass matrix has shape (2, 2); the model's is (1, 1)"),
]


def assignment():
    """A stand-in for the Assignment the report reads: name, questions, max_points."""
    qs = [SimpleNamespace(id=i, kind=k, points=p, hidden=h) for i, k, p, h in QUESTIONS]
    return SimpleNamespace(name="01_small", questions=qs, max_points=sum(q.points for q in qs))


def _verdict(qid, kind, points, hidden, status, *, score=None, message="", diagnosis=None,
             matched=""):
    v = {"id": qid, "kind": kind, "points": points, "hidden": hidden, "status": status,
         "score": points if status == "pass" and score is None else (score or 0.0),
         "message": message or ("correct." if status == "pass" else f"{status}."),
         "diagnosis": diagnosis or None, "wrong_entries": [], "where": "check cell",
         "seconds": 0.01, "copied": "", "seen": None, "saved": None, "changed": "",
         "traceback": ""}
    if matched:
        v["matched"] = matched
    return v


def _record(student, verdicts, *, reasons=(), timings=True, rng=None):
    rng = rng or random.Random(0)
    rec = {"student": student, "status": "needs review" if reasons else "graded",
           "reasons": [{"code": c, "message": m} for c, m in reasons], "notes": [],
           "score": round(sum(v["score"] for v in verdicts), 6),
           "max_score": sum(p for _, _, p, _ in QUESTIONS),
           "assignment": {"name": "01_small", "sha256": "0" * 64},
           "submission": {"file": f"{student}.ipynb", "sha256": "1" * 64, "bytes": 1000},
           "grader": {"version": "3"}, "questions": verdicts, "cells": [], "timings": {},
           "sandbox": {"name": "bwrap"}}
    if timings:
        start, run = round(rng.uniform(0.3, 1.2), 3), round(rng.uniform(2.0, 9.0), 3)
        rec["timings"] = {"kernel_start": start, "execute": run, "export": 0.05,
                          "verdicts": 0.4, "total": round(start + run + 0.6, 3)}
    return rec


def synthetic_records(n=40, seed=1):
    """``n`` records of a class (see the module docstring); deterministic for a ``seed``."""
    rng = random.Random(seed)
    records = []
    for i in range(n):
        student = HOSTILE if i == 3 else f"student{i:03d}"
        vs, reasons = [], []
        for qid, kind, points, hidden in QUESTIONS:
            r = rng.random()
            if qid == "M" and i == 3:
                vs.append(_verdict(qid, kind, points, hidden, "invalid", message=HOSTILE_MESSAGE))
            elif qid == "M" and r < 0.45:
                status, matched, diagnosis, message = MISTAKES_M[0 if r < 0.25 else 1 if r < 0.38
                                                                  else 2]
                vs.append(_verdict(qid, kind, points, hidden, status, message=message,
                                   diagnosis=diagnosis, matched=matched))
            elif qid == "J" and r < 0.2:
                vs.append(_verdict(qid, kind, points, hidden, "fail",
                                   message="J is wrong: it differs from the expected value",
                                   diagnosis="Your J lacks the parallel-axis term m a^2."))
            elif r < 0.08:
                vs.append(_verdict(qid, kind, points, hidden, "unanswered",
                                   message=f"`{qid}` is still `...`: no answer yet."))
            else:
                vs.append(_verdict(qid, kind, points, hidden, "pass"))
        timed = True
        if i in (5, 17):
            reasons.append(("cell-timeout", "cell 9 (`while True:`) was interrupted at the "
                                            "per-cell limit of 120 s"))
        if i == 11:
            reasons.append(("kernel-died", "the kernel died in cell 8 (`os._exit(3)`)"))
            for v in vs[1:]:
                v.update(status="not-run", score=0.0, diagnosis=None, message="not graded: "
                         "the kernel died in cell 8 before `V` could be read.")
                v.pop("matched", None)
        if i == 23:
            reasons.append(("unreadable-notebook", "the file is not valid notebook JSON"))
            vs = [_verdict(q, k, p, h, "not-run", message="not graded: the file is not valid "
                           "notebook JSON") for q, k, p, h in QUESTIONS]
            timed = False
        records.append(_record(student, vs, reasons=reasons, timings=timed, rng=rng))
    return records


_VOID = {"img", "meta", "br", "link", "hr", "input"}


class ReportReader(HTMLParser):
    """Every element of a report, with its attributes and text.

    ``elements``: ``[(tag, attrs, text)]`` in document order; ``title``; ``images``: the
    ``src`` of every ``img``; ``links``: every ``src``/``href`` value.
    """

    def __init__(self, text):
        super().__init__(convert_charrefs=True)
        self.elements, self.images, self.links, self.title = [], [], [], ""
        self._open, self._in_title, self.scripts = [], False, 0
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "title":
            self._in_title = True
        if tag == "script":
            self.scripts += 1
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        self.links += [v for k, v in attrs.items() if k in ("src", "href") and v is not None]
        if tag in _VOID:
            self.elements.append((tag, attrs, []))
        else:
            self._open.append((tag, attrs, []))

    def handle_endtag(self, tag):
        if tag == "title":
            self._in_title = False
        if not any(t == tag for t, _, _ in self._open):
            return                      # a stray end tag
        while self._open:
            element = self._open.pop()
            self.elements.append(element)
            if self._open:
                self._open[-1][2].extend(element[2])
            if element[0] == tag:
                break

    def handle_data(self, data):
        if self._in_title:
            self.title += data
        if self._open:
            self._open[-1][2].append(data)

    def find(self, tag=None, **attrs):
        """``[(attrs, text)]`` of the elements with these attributes (``data_question="M"``)."""
        want = {k.replace("_", "-"): v for k, v in attrs.items()}
        return [(a, "".join(t)) for g, a, t in self.elements if (tag is None or g == tag)
                and all(a.get(k) == v for k, v in want.items())]

    def rows(self, cls):
        """``{data-question: attrs}`` of the ``tr`` elements of class ``cls``."""
        return {a["data-question"]: a for g, a, _ in self.elements
                if g == "tr" and cls in a.get("class", "").split()}


def write_batch(out, records, assign=None):
    """``out`` as a batch leaves it: records, gradebook and report, from ``records``; returns
    the report's text."""
    from course_lib.grading.classreport import write_report
    from course_lib.grading.report import gradebook_text, write_atomic, write_json
    assign = assign or assignment()
    for i, rec in enumerate(records):
        write_json(Path(out) / "records" / f"s{i:03d}.json", rec)
    write_atomic(Path(out) / "gradebook.csv", gradebook_text(assign, records))
    write_report(out, records, assignment=assign)
    return (Path(out) / "report.html").read_text(encoding="utf-8")


def gradebook(path):
    """``(question ids, rows)`` of a gradebook.csv: rows as dicts of text."""
    text = Path(path).read_text(encoding="utf-8")
    reader = csv.DictReader(io.StringIO(text))
    rows = list(reader)
    qids = reader.fieldnames[1:reader.fieldnames.index("total")]
    return qids, rows


def assert_report_matches_gradebook(out):
    """``out/report.html`` shows the gradebook's numbers: per question and for the total the
    count, mean, min, max and the number of full marks; the count of submissions in review."""
    qids, rows = gradebook(Path(out) / "gradebook.csv")
    report = ReportReader((Path(out) / "report.html").read_text(encoding="utf-8"))
    questions, total = report.rows("question"), report.rows("total")["total"]
    assert list(questions) == qids
    n = len(rows)
    for qid, col in [*((q, q) for q in qids), ("total", "total")]:
        got = total if qid == "total" else questions[qid]
        scores = [float(r[col]) for r in rows]
        assert int(got["data-n"]) == n, (qid, got)
        if not n:
            assert "data-mean" not in got
            continue
        assert abs(float(got["data-mean"]) - sum(scores) / n) < 1e-3, (qid, got, scores)
        assert float(got["data-min"]) == min(scores) and float(got["data-max"]) == max(scores)
        points = float(got["data-points"])
        assert int(got["data-full"]) == sum(s >= points - 1e-9 for s in scores), (qid, got)
    summary = report.find(id="summary")[0][0]
    assert int(summary["data-n"]) == n
    assert int(summary["data-review"]) == sum(r["status"] == "needs review" for r in rows)
    review = {a["data-student"]: a for a, _ in report.find("tr", **{"class": "review"})}
    assert set(review) == {r["student_id"] for r in rows if r["status"] == "needs review"}
    for r in rows:
        if r["student_id"] in review:
            assert review[r["student_id"]]["data-reasons"] == r["reason"].replace("; ", " ")
    return report
