"""Grade one submitted notebook: read it however broken it is, run it, judge every question.

:func:`grade_submission` turns the bytes of one student's notebook into a *record* (plain data,
see :mod:`course_lib.grading.report`). It never raises for anything the notebook contains:

==========================  ===========================================================
problem code                when
==========================  ===========================================================
``unreadable-notebook``     not JSON, or JSON that is not a notebook (nothing runs)
``not-utf8``                text that is not UTF-8 (read as Latin-1, then graded)
``wrong-assignment``        not most of this assignment's cells, nor most of its
                            questions and answer names (:func:`overlap`)
``no-notebook``             a student folder with no notebook (or several, none named
                            like the assignment)
``too-large``               a notebook file over the size limit
``kernel-start``            the kernel did not start
``cell-timeout``            a cell was interrupted at the per-cell limit (later cells run)
``notebook-timeout``        the notebook's time ran out (later cells not run)
``kernel-hung``             the kernel did not recover from an interrupt
``kernel-died``             the kernel exited (``os._exit``, crash, memory)
``memory-limit``            a cell raised MemoryError at the memory limit
``export-failed``           the answers could not be read (display machinery broken)
``grader-error``            the grader could not finish a verdict
``copied-answer``           a passing answer taken from the library (:mod:`.provenance`)
``changed-after-check``     the notebook as saved shows a verdict the graded run (top to
                            bottom) contradicts, or a cell below a check that sets its answer
                            ran before it (an out-of-order fix): the cells are named
``check-error``             a check of the course crashed on an answer (the traceback is kept
                            in the question's record)
``output-limit``            (note) more output than the cap; the rest was discarded
``cell-errors``             (note) cells raised errors (not those tagged
                            ``raises-exception``: the exercise means them to fail)
==========================  ===========================================================

Cells are named as the student finds them: their place among all the notebook's cells,
Markdown included (as JupyterLab lists them), and their first line.

Every problem but the notes sets the status to ``needs review``; the questions answered before
a crash or timeout are graded all the same (partial credit). Warnings and anything printed to
stderr are ignored.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import time
from dataclasses import dataclass

import nbformat

from .execute import SEEN, Execution, plan_exports, run_submission
from .provenance import POLICIES, find_copies
from .verdict import QuestionVerdict, judge_all

__all__ = ["grade_submission", "start_submission", "finish_submission", "Pending",
           "read_notebook", "overlap", "Overlap", "GRADER_VERSION", "NOTES"]

#: Bumped when a change can alter a verdict; records of another version are regraded.
GRADER_VERSION = "3"
NOTES = {"output-limit", "cell-errors"}
MAX_BYTES = 100_000_000


class Unreadable(ValueError):
    """A submission that is not a notebook."""


def read_notebook(data: bytes):
    """``(notebook, problems)`` from raw bytes; :class:`Unreadable` when it is no notebook.

    Only code cells matter to the grader.

    Examples
    --------
    >>> nb, problems = read_notebook(b'{"cells": [{"cell_type": "code", "source": ["x = 1"]}]}')
    >>> [c.source for c in nb.cells], problems
    (['x = 1'], [])
    >>> read_notebook(b'{"cells": [')
    Traceback (most recent call last):
    ...
    course_lib.grading.submission.Unreadable: the file is not valid notebook JSON (line 1, column 12): Expecting value
    """
    problems = []
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        text = data.decode("latin-1")
        problems.append(("not-utf8", f"the file is not UTF-8 text (byte {exc.start}); it was read "
                                     "as Latin-1, so some characters may have changed"))
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError) as exc:
        where = f" (line {exc.lineno}, column {exc.colno})" if hasattr(exc, "lineno") else ""
        raise Unreadable(f"the file is not valid notebook JSON{where}: "
                         f"{getattr(exc, 'msg', exc)}") from None
    if not isinstance(raw, dict):
        raise Unreadable("the file is JSON but not a notebook (no cells)")
    # Only the code cells matter: read them straight from the JSON (nbformat 4, or the
    # worksheets of nbformat 3), without schema validation, so that a damaged notebook is
    # salvaged cell by cell rather than refused.
    cells = raw.get("cells")
    if cells is None and isinstance(raw.get("worksheets"), list) and raw["worksheets"] \
            and isinstance(raw["worksheets"][0], dict):
        cells = raw["worksheets"][0].get("cells")
    if not isinstance(cells, list):
        raise Unreadable("the file is JSON but not a notebook (no list of cells)")
    sources, ids, infos = [], [], []
    for position, c in enumerate(cells):
        if not isinstance(c, dict):
            continue
        ids.append(str(c.get("id", "")))
        if c.get("cell_type") != "code":
            continue
        src = c.get("source", c.get("input", ""))
        if isinstance(src, list):
            src = "".join(s for s in src if isinstance(s, str))
        if isinstance(src, str):
            sources.append(src.replace("\x00", ""))
            infos.append(_cell_info(c, position, ids[-1]))
    clean = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(s) for s in sources])
    clean.metadata["course_lib_cell_ids"] = ids
    clean.metadata["course_lib_cells"] = infos
    return clean, problems


#: The marks of a rendered check result (course_lib.check.result) and the status they show.
_SHOWN = {"✓": "pass", "✗": "fail", "…": "unanswered", "!": "invalid"}
_SHOWN_LINE = re.compile(r"^([✓✗…!]) [^\n\[]*\[question ([^,\]]+)[,\]]", re.MULTILINE)


def _output_text(output) -> str:
    if not isinstance(output, dict):
        return ""
    if output.get("output_type") == "stream":
        text = output.get("text", "")
    else:
        data = output.get("data") if isinstance(output.get("data"), dict) else {}
        text = data.get("text/plain", "")
    if isinstance(text, list):
        text = "".join(t for t in text if isinstance(t, str))
    return text if isinstance(text, str) else ""


def shown_verdicts(outputs) -> dict:
    """``{question id: status}`` that a code cell's saved outputs show (the rendered results of
    its checks, :meth:`course_lib.check.CheckResult.text`); what the student saw when saving.

    Read from the student's file, so it proves nothing about a grade: the grader uses it only to
    ask for a review when the graded run contradicts it.

    Examples
    --------
    >>> shown_verdicts([{"output_type": "execute_result",
    ...                  "data": {"text/plain": "✓ mass matrix [question M, 2/2 points]: correct."}}])
    {'M': 'pass'}
    """
    shown = {}
    for output in outputs if isinstance(outputs, list) else []:
        for mark, qid in _SHOWN_LINE.findall(_output_text(output)[:100_000]):
            shown[qid.strip()] = _SHOWN[mark]
    return shown


def _cell_info(cell, position, cell_id) -> dict:
    """What the grader keeps of a code cell besides its source: where it is in the notebook as
    the student sees it (``number``, 1-based over all cells, Markdown included), its id, tags,
    execution count and the verdicts its saved outputs show."""
    meta = cell.get("metadata") if isinstance(cell.get("metadata"), dict) else {}
    tags = meta.get("tags") if isinstance(meta.get("tags"), list) else []
    count = cell.get("execution_count")
    return {"number": position + 1, "id": cell_id,
            "tags": [t for t in tags if isinstance(t, str)][:20],
            "count": count if isinstance(count, int) and not isinstance(count, bool) else None,
            "shown": shown_verdicts(cell.get("outputs"))}


@dataclass(frozen=True)
class Overlap:
    """How much of an assignment a notebook contains: ``(found, of)`` pairs and the names.

    ``cells``: the assignment's cell ids present; ``questions``: its visible question ids
    named in a ``question="..."`` call; ``names``: its answer variables the code mentions.
    """

    cells: tuple
    questions: tuple
    names: tuple
    found_questions: tuple = ()

    @staticmethod
    def _most(pair) -> bool:
        found, of = pair
        return of > 0 and found * 2 > of

    @property
    def belongs(self) -> bool:
        """Most of the cells, or most of the questions and most of the answer names."""
        return self._most(self.cells) or (self._most(self.questions) and self._most(self.names))

    def reason(self, name: str) -> str:
        named = f" ({', '.join(self.found_questions)})" if self.found_questions else ""
        return (f"this notebook shares {self.cells[0]} of {self.cells[1]} cells, "
                f"{self.questions[0]} of {self.questions[1]} questions{named} and "
                f"{self.names[0]} of {self.names[1]} answer names with {name}: it looks like "
                "another assignment; was the right file submitted?")


def overlap(assignment, nb) -> Overlap:
    """The :class:`Overlap` of notebook ``nb`` (from :func:`read_notebook`) with ``assignment``.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> a = NS(cell_ids=("c1", "c2", "c3"), questions=[NS(id="M", hidden=False,
    ...        answer_name="M"), NS(id="V", hidden=True, answer_name="V")])
    >>> import json
    >>> cell = {"id": "x", "cell_type": "code", "source": "M = 1; check(M, question='M')"}
    >>> nb, _ = read_notebook(json.dumps({"cells": [cell]}).encode())
    >>> o = overlap(a, nb)
    >>> o.cells, o.questions, o.names, o.belongs
    ((0, 3), (1, 1), (1, 2), False)
    """
    ids = set(nb.metadata.get("course_lib_cell_ids", []))
    wanted = [i for i in assignment.cell_ids if i]
    text = "\n".join(c.source for c in nb.cells)
    visible = [q.id for q in assignment.questions if not q.hidden]
    found = tuple(qid for qid in visible
                  if re.search(r"question\s*=\s*['\"]" + re.escape(qid) + r"['\"]", text))
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
    names = {q.answer_name for q in assignment.questions}
    return Overlap(cells=(len(ids & set(wanted)), len(set(wanted))),
                   questions=(len(found), len(visible)),
                   names=(len(names & words), len(names)), found_questions=found)


def _record(student, assignment, digest, size, filename):
    return {"student": student, "status": "graded", "reasons": [], "notes": [],
            "score": 0.0, "max_score": assignment.max_points,
            "assignment": {"name": assignment.name, "sha256": assignment.sha256},
            "submission": {"file": filename, "sha256": digest, "bytes": size},
            "grader": {"version": GRADER_VERSION}, "questions": [], "cells": [], "timings": {},
            "sandbox": {}}


def _finish(rec, problems, verdicts):
    for code, message in problems:
        (rec["notes"] if code in NOTES else rec["reasons"]).append({"code": code,
                                                                  "message": message})
    crashed = [v.id for v in verdicts if v.status == "error" and v.traceback
                and v.message.startswith("the check itself failed")]
    if crashed:
        rec["reasons"].append({"code": "check-error", "message":
                               f"a check of the course crashed on question(s) "
                               f"{', '.join(crashed)} (the traceback is in the question's "
                               "record): a fault of ours, not the student's"})
    if any(v.status == "error" and v.id not in crashed for v in verdicts):
        rec["reasons"].append({"code": "grader-error", "message":
                               "the grader could not finish some verdicts (see the questions)"})
    rec["questions"] = [v.to_dict() for v in verdicts]
    rec["score"] = round(sum(v.score for v in verdicts), 6)
    rec["status"] = "needs review" if rec["reasons"] else "graded"
    return rec


def _unrun(assignment, status, message):
    return [QuestionVerdict(id=q.id, kind=q.kind, points=float(q.points), hidden=q.hidden,
                            status=status, message=message) for q in assignment.questions]


def _as_checked(q, plan, execution):
    """``q``, or ``q`` reading the expression the notebook's own check of it judged (a renamed
    variable) when that was read at the check cell: graded as seen."""
    text = plan.read_as.get(q.id)
    got = execution.values.get(text) if text else None
    if got is None or got.data is None or got.where != "check cell":
        return q
    return dataclasses.replace(q, answer=text, setup="")


def _copies(nb, assignment, verdicts, execution, copied, graded=None):
    """The ``copied-answer`` problem (and the verdicts marked), or nothing."""
    try:
        found = find_copies([c.source for c in nb.cells], graded or assignment.questions, verdicts,
                            execution.values, provided=getattr(assignment, "provided", ()))
    except Exception as exc:  # noqa: BLE001 - the reading must not cost a grade
        return [("grader-error", f"the grader could not read where the answers came from: "
                                 f"{type(exc).__name__}: {exc}")]
    if not found:
        return []
    by_id = {v.id: v for v in verdicts}
    for c in found:
        v = by_id[c.question]
        v.copied = c.message
        if copied == "zero":
            v.score = 0.0
            v.message += " (0 points: the answer is copied from the library.)"
    cost = ("these answers score 0" if copied == "zero" else
            "the points are kept; an instructor should look")
    return [("copied-answer", "; ".join(c.message for c in found) + f" ({cost})")]


def _seen(execution, qid):
    from . import wire
    got = execution.values.get(SEEN + qid)
    if got is None or got.data is None or got.where != "check cell":
        return None
    try:
        value = wire.decode(got.data)
    except wire.WireError:
        return None
    text = getattr(value, "text", value)  # wire.TextAnswer: text stays data, never code
    return text if isinstance(text, str) and text in _SHOWN.values() else None


_MARK = {v: k for k, v in _SHOWN.items()}


def _changed(nb, assignment, plan, verdicts, execution, graded=None):
    """``changed-after-check``: a visible question whose grade (the notebook run from the top)
    is worse than what the student saw -- its saved check output shows ✓, or a cell below its
    check that sets the answer ran before the check (an out-of-order fix); the verdicts are
    marked (``changed``) and the cells named. Also records ``seen`` and ``saved``."""
    infos = nb.metadata.get("course_lib_cells") or [{} for _ in nb.cells]
    found = []
    for q, v in zip(graded or assignment.questions, verdicts, strict=True):
        if q.hidden:
            continue
        v.seen = _seen(execution, q.id)
        checks = sorted(i for i, keys in plan.final_after.items() if SEEN + q.id in keys)
        shown = [(i, infos[i].get("shown", {}).get(q.id)) for i in checks]
        shown = [(i, st) for i, st in shown if st]
        check_cell, v.saved = shown[-1] if shown else (checks[-1] if checks else None, None)
        if v.status == "pass" or check_cell is None:
            continue
        count = infos[check_cell].get("count")
        late = [i for i in plan.binders.get(q.answer, []) if i > check_cell
                and count is not None and infos[i].get("count") is not None
                and infos[i]["count"] < count]
        if v.saved != "pass" and not late:
            continue
        where = execution.label(check_cell)
        why = (f"question {q.id}: the notebook as saved shows {_MARK.get(v.saved, '')} "
               f"{v.saved} at its check, {where}, but run from the top it gives "
               f"{_MARK.get(v.status, '')} {v.status}" if v.saved else
               f"question {q.id}: run from the top, its check ({where}) gives "
               f"{_MARK.get(v.status, '')} {v.status}")
        if late:
            why += (f"; {execution.label(late[-1])}, below the check, sets `{q.answer_name}` "
                    f"and ran before it (execution count [{infos[late[-1]]['count']}] < "
                    f"[{count}]): the fix must go above the check")
        v.changed = why + ("; run the notebook from the top (Restart Kernel and Run All) "
                           "before saving")
        found.append(v.changed)
    return [("changed-after-check", "; ".join(found))] if found else []


@dataclass
class Pending:
    """A submission read and planned, waiting for its run (:func:`start_submission`)."""

    rec: dict
    nb: object
    problems: list
    plan: object
    t0: float


def start_submission(student: str, data: bytes, assignment, *, filename: str = "",
                     problem=None):
    """What can be known of a submission before it runs: its finished record when it cannot
    run (a problem, too large, unreadable, another assignment), else a :class:`Pending` for
    :func:`run_submission` and :func:`finish_submission`."""
    t0 = time.monotonic()
    digest = hashlib.sha256(data).hexdigest()
    rec = _record(student, assignment, digest, len(data), filename)
    if problem is not None:
        return _finish(rec, [problem], _unrun(assignment, "missing", problem[1]))
    if len(data) > MAX_BYTES:
        p = ("too-large", f"the notebook is {len(data) / 1e6:.0f} MB, more than "
                          f"{MAX_BYTES / 1e6:.0f} MB")
        return _finish(rec, [p], _unrun(assignment, "not-run", p[1]))
    try:
        nb, problems = read_notebook(data)
    except Unreadable as exc:
        p = ("unreadable-notebook", str(exc))
        return _finish(rec, [p], _unrun(assignment, "not-run", "not graded: " + str(exc)))
    shared = overlap(assignment, nb)
    if not shared.belongs:
        p = ("wrong-assignment", shared.reason(assignment.name))
        return _finish(rec, problems + [p], _unrun(assignment, "not-run", "not graded: " + p[1]))
    plan = plan_exports([c.source for c in nb.cells], assignment.questions)
    return Pending(rec, nb, problems, plan, t0)


def finish_submission(pending: Pending, execution: Execution, assignment, *,
                      copied: str = "review") -> dict:
    """The record of a :class:`Pending` submission once it has run (``execution``): every
    verdict, copied answers, answers changed after their check."""
    rec, nb, plan, t0 = pending.rec, pending.nb, pending.plan, pending.t0
    problems = pending.problems + execution.problems
    errors = [c for c in execution.cells if c.status == "error" and not c.deliberate]
    if errors:
        problems.append(("cell-errors", f"{len(errors)} cell(s) raised an error, the first "
                                        f"{errors[0].label or errors[0].index + 1}: "
                                        f"{errors[0].error}"))
    t1 = time.monotonic()
    graded = [_as_checked(q, plan, execution) for q in assignment.questions]
    verdicts = judge_all(graded, execution.values, execution)
    for q, g, v in zip(assignment.questions, graded, verdicts, strict=True):
        if g is not q:
            v.message += (f" (Graded `{g.answer}`, the answer your check cell judges; the "
                          f"exercise calls it `{q.answer}`.)")
    problems += _copies(nb, assignment, verdicts, execution, copied, graded)
    problems += _changed(nb, assignment, plan, verdicts, execution, graded)
    rec["cells"] = [{"index": c.index, "label": c.label, "status": c.status,
                     "seconds": c.seconds, "error": c.error, "deliberate": c.deliberate}
                    for c in execution.cells]
    rec["sandbox"] = execution.sandbox
    rec["timings"] = {**execution.timings, "verdicts": round(time.monotonic() - t1, 3),
                      "total": round(time.monotonic() - t0, 3)}
    rec["output_bytes"] = execution.output_bytes
    return _finish(rec, problems, verdicts)


def grade_submission(student: str, data: bytes, assignment, factory, limits, *,
                     filename: str = "", problem=None, copied: str = "review") -> dict:
    """The record of one submission (see the module docstring); never raises for bad input.

    ``problem``: a ``(code, message)`` found before reading (e.g. no notebook in the folder).
    ``copied``: what an answer copied from the library costs (:data:`.provenance.POLICIES`):
    ``"review"`` keeps its points, ``"zero"`` takes them; either way the record needs review.
    The same as :func:`start_submission`, :func:`run_submission`, :func:`finish_submission`.
    """
    if copied not in POLICIES:
        raise ValueError(f"copied must be one of {', '.join(POLICIES)}; got {copied!r}")
    pending = start_submission(student, data, assignment, filename=filename, problem=problem)
    if not isinstance(pending, Pending):
        return pending
    execution = run_submission(pending.nb, pending.plan, factory, limits)
    return finish_submission(pending, execution, assignment, copied=copied)
