"""What a batch leaves in its output folder: records, gradebook, feedback, class report; all
written atomically.

::

    OUT/records/<student>.json     one record per student: verdicts, messages, timings, sandbox
    OUT/feedback/<student>.md      the student's feedback report (Markdown)
    OUT/gradebook.csv              one row per student, ready for an LMS import
    OUT/report.html                the class report for the instructor (:mod:`.classreport`)
    OUT/.cache/                    the assignment read from the solution (never given out)

Every file is written to a temporary name in the same folder and moved into place
(``os.replace``), so a batch killed at any moment leaves each file either absent, or complete.

The feedback shows the message and diagnosis of each wrong answer, says which checks were hidden
ones (and so were not shown in the notebook), and never contains a hidden reference answer: the
grader removes the reference expressions of hidden questions from what the checks wrote, and
never writes expected values anywhere but the cache.
"""
from __future__ import annotations

import csv
import html
import io
import json
import os
import tempfile
from pathlib import Path

__all__ = ["write_atomic", "write_json", "gradebook_text", "feedback_markdown", "fmt",
           "manual_score", "PENDING"]

#: What the gradebook shows for a manually graded item not scored yet (:mod:`.manual`).
PENDING = "manual: pending"

_MARK = {"pass": "✓", "fail": "✗", "unanswered": "…", "invalid": "!", "missing": "?",
         "not-run": "–", "error": "⚠"}


def write_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _plain(x):
    """JSON for what json does not know: NumPy scalars by value, anything else as text."""
    if hasattr(x, "item"):
        try:
            return x.item()
        except (TypeError, ValueError):
            pass
    return str(x)


def write_json(path, data) -> None:
    write_atomic(path, json.dumps(data, indent=1, ensure_ascii=False, default=_plain) + "\n")


def fmt(x) -> str:
    """Points as an LMS reads them.

    Examples
    --------
    >>> fmt(2.0), fmt(1.5), fmt(1 / 3)
    ('2', '1.5', '0.3333')
    """
    x = round(float(x), 4)
    return f"{x:g}"


def manual_score(record) -> float:
    """The points an instructor gave a record by hand (pending and stale items count 0)."""
    return sum(float(m["score"]) for m in record.get("manual", ())
               if m.get("status") == "graded")


def _manual_cell(item) -> str:
    return fmt(item["score"]) if item and item.get("status") == "graded" else PENDING


def gradebook_text(assignment, records) -> str:
    """The gradebook CSV: student_id, one column per question, one per manually graded item
    (``manual: pending`` until merged, :mod:`.manual`), total, max_points, status, reason.

    ``total`` is the autograded score plus the merged manual points; ``max_points`` counts the
    manual items too. Rows sorted by student id; only deterministic fields (no timings), so a
    batch that was interrupted and resumed writes the same file as one that was not.
    """
    qids = [q.id for q in assignment.questions]
    mids = [m.id for m in getattr(assignment, "manual", ()) or ()]
    extra = sum(m.points for m in getattr(assignment, "manual", ()) or ())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["student_id", *qids, *mids, "total", "max_points", "status", "reason"])
    for rec in sorted(records, key=lambda r: r["student"]):
        scores = {q["id"]: q["score"] for q in rec.get("questions", [])}
        manual = {m["id"]: m for m in rec.get("manual", ())}
        reason = "; ".join(p["code"] for p in rec.get("reasons", []))
        w.writerow([rec["student"], *(fmt(scores.get(q, 0)) for q in qids),
                    *(_manual_cell(manual.get(m)) for m in mids),
                    fmt(rec["score"] + manual_score(rec)), fmt(rec["max_score"] + extra),
                    rec["status"], reason])
    return buf.getvalue()


def _manual_lines(assignment, rec) -> list:
    items = list(getattr(assignment, "manual", ()) or ())
    if not items:
        return []
    got = {m["id"]: m for m in rec.get("manual", ())}
    lines = ["", "## Graded by your instructor", "",
             "| item | points | result |", "|---|---|---|"]
    notes = []
    for item in items:
        m = got.get(item.id) or {}
        if m.get("status") == "graded":
            result = f"{fmt(m['score'])} / {fmt(item.points)}"
            if m.get("comment"):
                notes.append(f"- **{_esc(item.id)}:** {_esc(m['comment'])}")
        elif m.get("status") == "stale":
            result = (f"pending (the score {fmt(m['score'])} was given for an earlier version "
                      "of your notebook)")
        else:
            result = "pending"
        lines.append(f"| {_esc(item.id)} | {fmt(item.points)} | {result} |")
    return lines + ([""] + notes if notes else [])


def _esc(text) -> str:
    """Student-derived text made inert in Markdown/HTML (no tags, no code-span breakouts)."""
    return html.escape(str(text), quote=False).replace("\n", " ")


def feedback_markdown(assignment, rec) -> str:
    """The student's feedback report."""
    lines = [f"# Feedback: {_esc(assignment.name)} — {_esc(rec['student'])}", ""]
    manual = list(getattr(assignment, "manual", ()) or ())
    if manual:
        waiting = sum(m.get("status") != "graded" for m in rec.get("manual", ())) \
            if rec.get("manual") else len(manual)
        total = rec["score"] + manual_score(rec)
        most = rec["max_score"] + sum(m.points for m in manual)
        lines.append(f"**Score: {fmt(total)} / {fmt(most)}** (checks {fmt(rec['score'])} / "
                     f"{fmt(rec['max_score'])}; graded by your instructor "
                     f"{fmt(manual_score(rec))} / {fmt(sum(m.points for m in manual))}"
                     + (f", {waiting} item(s) pending)" if waiting else ")"))
    else:
        lines.append(f"**Score: {fmt(rec['score'])} / {fmt(rec['max_score'])}**")
    lines.append("")
    if rec["status"] == "needs review":
        lines.append("**Status: needs review.** Your notebook could not be graded completely; "
                     "your instructor will look at it. Why:")
        lines += [f"- {_esc(p['message'])}" for p in rec.get("reasons", [])]
    else:
        lines.append("**Status: graded.**")
    for p in rec.get("notes", []):
        lines.append(f"- Note: {_esc(p['message'])}")
    lines.append("")
    hidden = [q for q in rec.get("questions", []) if q["hidden"]]
    if hidden:
        pts = sum(q["points"] for q in hidden)
        lines.append(f"This grade ran **every** check: the visible ones you could run in your "
                     f"notebook, and {len(hidden)} hidden check(s) worth {fmt(pts)} point(s) that "
                     "the exercise did not show you.")
    else:
        lines.append("This grade ran every check of the exercise; all of them were visible in "
                     "your notebook.")
    lines += ["", "Cells are named by their place in your notebook, counting every cell from the "
                  "top (Markdown cells too), and by their first line."]
    lines += ["", "| question | check | points | result |", "|---|---|---|---|"]
    for q in rec.get("questions", []):
        lines.append(f"| {_esc(q['id'])} | {'hidden' if q['hidden'] else 'visible'} | "
                     f"{fmt(q['score'])} / {fmt(q['points'])} | {_MARK.get(q['status'], '')} "
                     f"{q['status']} |")
    for q in rec.get("questions", []):
        if q["status"] == "pass":
            continue
        lines += ["", f"## Question {_esc(q['id'])} ({'hidden' if q['hidden'] else 'visible'} "
                      f"check, {fmt(q['points'])} point(s)): {q['status']}", ""]
        lines.append(_esc(q["message"]))
        if q.get("diagnosis"):
            lines += ["", f"**Diagnosis:** {_esc(q['diagnosis'])}"]
        if q.get("changed"):
            lines += ["", f"**Not what your notebook showed:** {_esc(q['changed'])}"]
        where = {"check cell": "right after your check cell", "checkpoint":
                 "after the last cell that set it, before the notebook stopped",
                 "end": "at the end of your notebook"}.get(q.get("where", ""))
        if where:
            lines += ["", f"_(Your answer was read {where}.)_"]
    lines += _manual_lines(assignment, rec)
    return "\n".join(lines) + "\n"
