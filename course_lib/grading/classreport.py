"""The class report: ``OUT/report.html``, what a batch shows the instructor at one glance.

Written by every ``course grade`` batch next to the gradebook, and rebuilt from the records
alone with ``course grade --report OUT`` (:func:`write_report`). One HTML file, self-contained:
no script, no external font or stylesheet, the plots drawn with matplotlib and embedded as
base64 PNG, so it opens offline and can be mailed as it is. It shows

* the score distribution of every question and of the total (a table and one bar chart each);
* per question, the most frequent mistakes: wrong answers grouped by the mistake their
  diagnosis matched (the record's ``matched``, the check's ``details["matched"]``), else by the
  diagnosis text, else by the message, each with its count, one example message and who made it;
  and how many did not answer (unanswered, missing, not run);
* the submissions that need review, with their reasons;
* the time each submission took to grade (the records' ``timings``).

Every student-derived text (names, messages, diagnoses) is HTML-escaped. The numbers the tests
and the browser read are in ``data-`` attributes (``data-question``, ``data-mean``, ...), computed
as the gradebook computes them (a missing question scores 0), and the file holds nothing that
changes from one build to the next (no date), so the same records give the same file.
"""
from __future__ import annotations

import base64
import html
import io
import json
import statistics
from collections import Counter
from pathlib import Path

from .report import fmt, write_atomic

__all__ = ["report_html", "write_report", "read_records", "mistake_key", "NOT_ANSWERED", "WRONG"]

#: Statuses of a question that was not answered, and of one answered wrongly.
NOT_ANSWERED = ("unanswered", "missing", "not-run")
WRONG = ("fail", "invalid")
MISTAKES_SHOWN = 5            # groups of mistakes listed per question
STUDENTS_SHOWN = 8            # names listed per group
TIMES_SHOWN = 60              # rows of the timing table (the slowest first)
MESSAGE_CHARS = 800

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       margin: 2em auto; max-width: 72em; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { margin-top: 1.8em; border-bottom: 1px solid #ccc; }
h3 { margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.total td { font-weight: bold; background: #fafafa; }
.note { color: #555; } .warning { background: #fff3cd; border: 1px solid #e0c36b; padding: 0.5em; }
.empty { background: #eef; border: 1px solid #99c; padding: 0.5em; }
code { background: #f4f4f4; padding: 0 0.2em; } img { max-width: 100%; }
td.example { max-width: 40em; font-size: 0.92em; } td.count { white-space: nowrap; }
"""


def _e(text) -> str:
    """Untrusted text made inert in HTML, element content and attribute values alike."""
    return html.escape(str(text), quote=True)


def _cut(text, n=MESSAGE_CHARS) -> str:
    text = " ".join(str(text or "").split())
    return text if len(text) <= n else text[: n - 1] + "…"


def read_records(out) -> list:
    """Every readable record in ``out/records`` (a file that is not a record is skipped)."""
    records = []
    for path in sorted(Path(out, "records").glob("*.json")):
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and "student" in rec and "questions" in rec:
            records.append(rec)
    return records


def _questions(records, assignment):
    """``[(id, points, hidden)]`` in the assignment's order (else the records' order)."""
    if assignment is not None:
        return [(q.id, float(q.points), bool(q.hidden)) for q in assignment.questions]
    seen = {}
    for rec in records:
        for q in rec.get("questions", []):
            seen.setdefault(q["id"], (q["id"], float(q.get("points", 0)), bool(q.get("hidden"))))
    return list(seen.values())


def _verdicts(records, qid):
    """``[(student, verdict or None)]`` of question ``qid``, by student."""
    out = []
    for rec in records:
        v = next((q for q in rec.get("questions", []) if q["id"] == qid), None)
        out.append((rec["student"], v))
    return out


# --- numbers ---------------------------------------------------------------------------------
def _stats(values):
    if not values:
        return {}
    return {"mean": statistics.fmean(values), "median": statistics.median(values),
            "min": min(values), "max": max(values)}


def _question_rows(records, questions):
    rows = []
    for qid, points, hidden in questions:
        vs = _verdicts(records, qid)
        scores = [float(v["score"]) if v else 0.0 for _, v in vs]   # as the gradebook: 0
        statuses = Counter(v["status"] if v else "missing" for _, v in vs)
        answered = sum(statuses[s] for s in ("pass", *WRONG))
        rows.append({"id": qid, "points": points, "hidden": hidden, "scores": scores,
                     "statuses": statuses, "answered": answered,
                     "full": sum(s >= points - 1e-9 for s in scores) if points else 0,
                     **_stats(scores)})
    return rows


def _total_row(records, max_points):
    scores = [float(r["score"]) for r in records]
    return {"id": "total", "points": max_points, "scores": scores,
            "full": sum(s >= max_points - 1e-9 for s in scores) if max_points else 0,
            **_stats(scores)}


# --- the plots -------------------------------------------------------------------------------
def _bars(ax, scores, points):
    import numpy as np
    values = sorted({round(s, 4) for s in scores})
    if len(values) <= 12:
        counts = Counter(round(s, 4) for s in scores)
        gaps = np.diff(values) if len(values) > 1 else [points or 1.0]
        width = 0.7 * min(min(gaps), (points or 1.0) / 4)
        ax.bar(values, [counts[v] for v in values], width=width, color="#4878a8")
        if len(values) <= 6:            # else matplotlib's own ticks: labels must not collide
            ax.set_xticks(values, [fmt(v) for v in values])
    else:
        ax.hist(scores, bins=12, range=(0, max(points, max(scores))), color="#4878a8")
    ax.axvline(statistics.fmean(scores), color="#c44e52", ls="--", lw=1.2, label="mean")
    lo = min(0.0, min(scores))
    hi = max(points, max(scores)) or 1.0
    pad = 0.12 * (hi - lo or 1.0)
    ax.set_xlim(lo - pad, hi + pad)
    ax.set_ylabel("submissions", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.yaxis.get_major_locator().set_params(integer=True)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _distribution_plot(rows, total) -> str:
    """The bar charts of every question's scores and of the total, as base64 PNG."""
    from matplotlib.figure import Figure
    panels = [*rows, total]
    ncols = min(4, len(panels))
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(3.3 * ncols, 2.5 * nrows), layout="constrained")
    for i, row in enumerate(panels):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        name = "total" if row is total else f"{row['id']}{' (hidden)' if row['hidden'] else ''}"
        title = f"{name}: {fmt(row['points'])} point(s)"
        if row is not total and not row["answered"]:
            title += "\nnobody answered"
        ax.set_title(title, fontsize=9, parse_math=False)
        _bars(ax, row["scores"], row["points"])
        ax.set_xlabel("score", fontsize=8)
    return _png(fig)


def _time_plot(seconds) -> str:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6.5, 2.6), layout="constrained")
    ax = fig.add_subplot()
    ax.hist(seconds, bins=min(20, max(5, len(seconds) // 2)), color="#55a868")
    median = statistics.median(seconds)
    ax.axvline(median, color="#c44e52", ls="--", lw=1.2, label=f"median {median:.1f} s")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("time to grade one submission, s", fontsize=8)
    ax.set_ylabel("submissions", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.yaxis.get_major_locator().set_params(integer=True)
    return _png(fig)


def _img(data, alt, ident) -> str:
    return f'<img id="{ident}" alt="{_e(alt)}" src="data:image/png;base64,{data}">'


# --- the sections ----------------------------------------------------------------------------
def _status_text(statuses) -> str:
    order = ("pass", "fail", "invalid", "unanswered", "missing", "not-run", "error")
    return ", ".join(f"{statuses[s]} {s}" for s in order if statuses.get(s))


def _scores_section(records, rows, total) -> list:
    out = ["<h2 id=\"distribution\">Score distribution</h2>"]
    if not rows:
        out.append('<p class="empty">The assignment has no questions that these records '
                   "name.</p>")
    out.append('<table id="scores"><thead><tr><th>question</th><th>points</th><th>mean</th>'
               "<th>median</th><th>min</th><th>max</th><th>full marks</th><th>answered</th>"
               "<th>statuses</th></tr></thead><tbody>")
    n = len(records)
    for row in rows:
        st = row["statuses"]
        nobody = n and not row["answered"]
        attrs = (f'class="question{" nobody" if nobody else ""}" data-question="{_e(row["id"])}" '
                 f'data-points="{fmt(row["points"])}" data-n="{n}" '
                 + (f'data-mean="{fmt(row["mean"])}" data-median="{fmt(row["median"])}" '
                    f'data-min="{fmt(row["min"])}" data-max="{fmt(row["max"])}" ' if n else "")
                 + f'data-full="{row["full"]}" data-answered="{row["answered"]}" '
                 + " ".join(f'data-status-{s}="{c}"' for s, c in sorted(st.items())))
        name = _e(row["id"]) + (" <span class=\"note\">(hidden)</span>" if row["hidden"] else "")
        answered = "nobody answered" if nobody else f"{row['answered']} of {n}"
        out.append(f"<tr {attrs}><td>{name}</td><td class=\"num\">{fmt(row['points'])}</td>"
                   + _num_cells(row, n)
                   + f"<td class=\"num full\">{row['full']}</td><td class=\"answered\">{answered}"
                     f"</td><td>{_e(_status_text(st))}</td></tr>")
    attrs = (f'class="total" data-question="total" data-points="{fmt(total["points"])}" '
             f'data-n="{n}" data-full="{total["full"]}"'
             + (f' data-mean="{fmt(total["mean"])}" data-median="{fmt(total["median"])}" '
                f'data-min="{fmt(total["min"])}" data-max="{fmt(total["max"])}"' if n else ""))
    out.append(f"<tr {attrs}><td>total</td><td class=\"num\">{fmt(total['points'])}</td>"
               + _num_cells(total, n) + f"<td class=\"num full\">{total['full']}</td><td></td>"
               "<td></td></tr></tbody></table>")
    if n:
        out.append(_img(_distribution_plot(rows, total), "bar charts of the scores of every "
                        "question and of the total", "distribution-plot"))
        out.append('<p class="note">Each bar: the number of submissions with that score; the '
                   "dashed line: the mean.</p>")
    return out


def _num_cells(row, n) -> str:
    if not n:
        return "".join(f'<td class="num {k}">–</td>' for k in ("mean", "median", "min", "max"))
    return "".join(f'<td class="num {k}">{fmt(row[k])}</td>' for k in ("mean", "median", "min",
                                                                        "max"))


def mistake_key(v) -> tuple:
    """``(how, key)`` that groups a wrong answer with the same mistake of others: the mistake
    the diagnosis matched, else the diagnosis, else the message.

    Examples
    --------
    >>> mistake_key({"status": "fail", "matched": "missing_inertia", "diagnosis": "Your ..."})
    ('matched', 'missing_inertia')
    >>> mistake_key({"status": "fail", "diagnosis": "Your M misses I.", "message": "wrong"})
    ('diagnosis', 'Your M misses I.')
    >>> mistake_key({"status": "invalid", "message": "your answer `M` is text"})
    ('message', 'your answer `M` is text')
    """
    if v.get("matched"):
        return "matched", str(v["matched"])
    if v.get("diagnosis"):
        return "diagnosis", " ".join(str(v["diagnosis"]).split())
    return "message", " ".join(str(v.get("message", "")).split())


def _mistake_groups(vs):
    groups = {}
    for student, v in vs:
        if v is None or v["status"] not in WRONG:
            continue
        groups.setdefault(mistake_key(v), []).append((student, v))
    return sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0]))


def _names(students) -> str:
    names = ", ".join(_e(s) for s in students[:STUDENTS_SHOWN])
    more = len(students) - STUDENTS_SHOWN
    return names + (f" and {more} more" if more > 0 else "")


def _mistakes_section(records, rows) -> list:
    out = ['<h2 id="mistakes">Most frequent mistakes</h2>']
    if not records:
        out.append('<p class="empty">No submissions: no mistakes to count.</p>')
        return out
    out.append('<p class="note">Wrong answers (fail, invalid) grouped by the mistake the '
               "diagnosis matched, else by the diagnosis, else by the message; each with one "
               "example message.</p>")
    for row in rows:
        qid = row["id"]
        vs = sorted(_verdicts(records, qid), key=lambda sv: sv[0])
        groups = _mistake_groups(vs)
        st = row["statuses"]
        skipped = sum(st[s] for s in NOT_ANSWERED)
        out.append(f'<section class="question-mistakes" data-question="{_e(qid)}">'
                   f"<h3>Question {_e(qid)} <span class=\"note\">({fmt(row['points'])} point(s)"
                   f"{', hidden' if row['hidden'] else ''})</span></h3>")
        if not row["answered"]:
            out.append(f'<p class="warning nobody">Nobody answered question {_e(qid)}: '
                       f"{_e(_status_text(st))}.</p></section>")
            continue
        wrong = sum(len(g) for _, g in groups)
        line = f"{st['pass']} passed, {wrong} wrong"
        if skipped:
            line += ", " + ", ".join(f"{st[s]} {s}" for s in NOT_ANSWERED if st[s])
        if st["error"]:
            line += f", {st['error']} could not be graded (error: see the review list)"
        out.append(f'<p class="counts">{_e(line)}.</p>')
        if not groups:
            out.append('<p class="none">No wrong answer.</p></section>')
            continue
        out.append('<table class="mistakes"><thead><tr><th>count</th><th>mistake</th>'
                   "<th>example message</th><th>who</th></tr></thead><tbody>")
        for (how, key), members in groups[:MISTAKES_SHOWN]:
            student, v = members[0]
            what = (f"<code>{_e(key)}</code>: {_e(_cut(v.get('diagnosis') or ''))}"
                    if how == "matched" else _e(_cut(key)) if how == "diagnosis"
                    else f"<span class=\"note\">{_e(v['status'])}, no diagnosis</span>")
            example = _e(_cut(v.get("message", "")))
            out.append(f'<tr class="mistake" data-question="{_e(qid)}" data-by="{how}" '
                       f'data-key="{_e(key)}" data-count="{len(members)}" '
                       f'data-status="{_e(v["status"])}"><td class="num count">{len(members)}'
                       f' <span class="note">({100 * len(members) / len(records):.0f}&nbsp;%)</span></td><td class="what">{what}</td><td class="example" '
                       f'data-student="{_e(student)}">{example}</td>'
                       f'<td class="who">{_names([s for s, _ in members])}</td></tr>')
        out.append("</tbody></table>")
        rest = groups[MISTAKES_SHOWN:]
        if rest:
            out.append(f'<p class="note others" data-count="{sum(len(g) for _, g in rest)}">'
                       f"and {sum(len(g) for _, g in rest)} other wrong answer(s), in "
                       f"{len(rest)} other group(s).</p>")
        out.append("</section>")
    return out


def _review_section(records) -> list:
    out = ['<h2 id="review">Submissions that need review</h2>']
    review = sorted((r for r in records if r.get("status") == "needs review"),
                    key=lambda r: r["student"])
    if not records:
        out.append('<p class="empty">No submissions.</p>')
        return out
    if not review:
        out.append('<p class="none" id="no-review">No submission needs review.</p>')
        return out
    codes = Counter(p["code"] for r in review for p in r.get("reasons", []))
    if len(review) == len(records):
        out.append(f'<p class="warning" id="all-review">Every submission ({len(records)}) needs '
                   "review: no grade of this batch stands without a look. Most frequent reason: "
                   f"<code>{_e(codes.most_common(1)[0][0]) if codes else '-'}</code>.</p>")
    else:
        out.append(f"<p>{len(review)} of {len(records)} submission(s) need review.</p>")
    out.append('<table id="reason-counts"><thead><tr><th>reason</th><th>submissions</th></tr>'
               "</thead><tbody>")
    out += [f'<tr data-code="{_e(c)}" data-count="{k}"><td><code>{_e(c)}</code></td>'
            f'<td class="num">{k}</td></tr>' for c, k in sorted(codes.items(),
                                                                  key=lambda ck: (-ck[1], ck[0]))]
    out.append("</tbody></table>")
    out.append('<table id="review-list"><thead><tr><th>student</th><th>score</th><th>why</th>'
               "</tr></thead><tbody>")
    for r in review:
        reasons = "".join(f"<li><code>{_e(p['code'])}</code>: {_e(_cut(p.get('message', '')))}"
                          "</li>" for p in r.get("reasons", []))
        errors = [q["id"] for q in r.get("questions", []) if q.get("status") == "error"]
        if errors:
            reasons += f"<li>not graded (error): question(s) {_e(', '.join(errors))}</li>"
        out.append(f'<tr class="review" data-student="{_e(r["student"])}" '
                   f'data-status="{_e(r["status"])}" data-reasons="'
                   f'{_e(" ".join(p["code"] for p in r.get("reasons", [])))}">'
                   f"<td>{_e(r['student'])}</td><td class=\"num\">{fmt(r['score'])} / "
                   f"{fmt(r['max_score'])}</td><td><ul>{reasons}</ul></td></tr>")
    out.append("</tbody></table>")
    return out


_PHASES = ("kernel_start", "execute", "export", "verdicts")


def _times_section(records) -> list:
    out = ['<h2 id="times">Time per submission</h2>']
    timed = [r for r in records if isinstance(r.get("timings"), dict)
             and isinstance(r["timings"].get("total"), (int, float))]
    if not timed:
        out.append('<p class="empty">No submission was run (no timings recorded).</p>'
                   if records else '<p class="empty">No submissions.</p>')
        return out
    seconds = [float(r["timings"]["total"]) for r in timed]
    untimed = len(records) - len(timed)
    out.append(f'<p id="time-summary" data-n="{len(timed)}" data-total="{sum(seconds):.3f}" '
               f'data-median="{statistics.median(seconds):.3f}" data-max="{max(seconds):.3f}">'
               f"{len(timed)} submission(s) run: median {statistics.median(seconds):.1f} s, "
               f"slowest {max(seconds):.1f} s, {sum(seconds):.0f} s in all (summed over the "
               "workers)."
               + (f" {untimed} submission(s) were not run (nothing to run, or refused before "
                  "running): no timings." if untimed else "") + "</p>")
    out.append(_img(_time_plot(seconds), "histogram of the time to grade each submission",
                    "time-plot"))
    rows = sorted(timed, key=lambda r: (-float(r["timings"]["total"]), r["student"]))
    shown = rows[:TIMES_SHOWN]
    if len(rows) > len(shown):
        out.append(f'<p class="note">The {len(shown)} slowest of {len(rows)}:</p>')
    out.append('<table id="time-list"><thead><tr><th>student</th><th>total, s</th>'
               + "".join(f"<th>{p.replace('_', ' ')}, s</th>" for p in _PHASES)
               + "<th title=\"the total less the phases: reading the notebook, the worker's first "
                 "start\">other, s</th><th>status</th></tr></thead><tbody>")
    for r in shown:
        t = r["timings"]
        phases = [float(t[p]) if isinstance(t.get(p), (int, float)) else None for p in _PHASES]
        other = float(t["total"]) - sum(x for x in phases if x is not None)
        cells = "".join('<td class="num">–</td>' if x is None else f'<td class="num">{x:.2f}</td>'
                        for x in [*phases, other])
        out.append(f'<tr class="time" data-student="{_e(r["student"])}" '
                   f'data-total="{float(t["total"]):.3f}"><td>{_e(r["student"])}</td>'
                   f'<td class="num">{float(t["total"]):.2f}</td>{cells}'
                   f"<td>{_e(r['status'])}</td></tr>")
    out.append("</tbody></table>")
    return out


def report_html(records, *, assignment=None) -> str:
    """The class report of ``records`` (the batch's records, as written) as one HTML page.

    ``assignment`` (an :class:`~course_lib.grading.Assignment`) gives the questions in order
    and the points, as the gradebook has them; without it they are read from the records.
    """
    records = sorted(records, key=lambda r: r["student"])
    questions = _questions(records, assignment)
    name = (assignment.name if assignment is not None else
            next((r.get("assignment", {}).get("name") for r in records
                  if r.get("assignment", {}).get("name")), "") or "assignment")
    if assignment is not None:
        max_points = float(assignment.max_points)
    elif records:
        max_points = float(records[0].get("max_score", 0))
    else:
        max_points = sum(p for _, p, _ in questions)
    rows = _question_rows(records, questions)
    total = _total_row(records, max_points)
    n = len(records)
    review = sum(r.get("status") == "needs review" for r in records)
    title = f"Class report: {name}"
    head = [f"<h1>{_e(title)}</h1>"]
    if n:
        head.append(f'<p id="summary" data-n="{n}" data-review="{review}" '
                    f'data-graded="{n - review}" data-mean="{fmt(total["mean"])}" '
                    f'data-max-points="{fmt(max_points)}">{n} submission(s): {n - review} graded, '
                    f"{review} need review. Mean total {fmt(total['mean'])} of "
                    f"{fmt(max_points)} point(s); {len(questions)} question(s).</p>")
    else:
        head.append(f'<p id="summary" class="empty" data-n="0" data-review="0" data-graded="0" '
                    f'data-max-points="{fmt(max_points)}">No submissions: this batch is empty '
                    "(no record was written), so there is nothing to report yet.</p>")
    head.append('<p class="note">Built from the records in <code>records/</code> (the gradebook '
                "is built from the same ones); rebuild with <code>course grade --report "
                "OUT</code>.</p>")
    body = (head + _scores_section(records, rows, total) + _mistakes_section(records, rows)
            + _review_section(records) + _times_section(records))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def write_report(out, records=None, *, assignment=None) -> Path:
    """Write ``out/report.html`` atomically, from ``records`` (default: those in
    ``out/records``); returns its path."""
    records = read_records(out) if records is None else records
    path = Path(out) / "report.html"
    write_atomic(path, report_html(records, assignment=assignment))
    return path
