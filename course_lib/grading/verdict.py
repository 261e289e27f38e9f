"""Every verdict recomputed in the grader's own process, from answers read as data.

:func:`judge` takes one question and what the kernel exported for it, parses the data under the
whitelist of :mod:`course_lib.grading.wire`, and calls :func:`course_lib.check.verdict`, the very
function behind the checks a student runs in the notebook, so a grade is what the student saw --
minus anything the notebook did to its own copy of SymPy, NumPy or ``course_lib``.

Before the check sees an answer, the grader itself turns away what no check should receive: text
(a string is never parsed or evaluated here), values of types it cannot read, answers too large
or too deeply nested. Each verdict runs under a bound on its CPU time (in the main thread), so a
crafted answer cannot stall the batch. For hidden questions, the reference expressions are
removed from whatever the check wrote, so feedback never reveals a hidden answer.
"""
from __future__ import annotations

import difflib
import time
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field

from . import wire

__all__ = ["QuestionVerdict", "judge", "judge_all", "VERDICT_TIMEOUT", "STATUSES"]

#: Bound of one verdict in the grader, s of the main thread's CPU time (not the wall clock:
#: a loaded machine must not change a grade; see course_lib.check.compare.time_limit).
VERDICT_TIMEOUT = 60.0
#: Question statuses: the check's four, and the grader's own.
STATUSES = ("pass", "fail", "unanswered", "invalid", "missing", "not-run", "error")


@dataclass
class QuestionVerdict:
    """The grade of one question.

    ``status``: ``pass``/``fail``/``unanswered``/``invalid`` as the check decides; ``missing``
    (no such variable), ``not-run`` (the notebook stopped before the answer existed) or ``error``
    (the grader could not finish this verdict: needs review). ``where`` says when the answer was
    read: right after the student's check cell, at a checkpoint, or at the end. ``copied``
    says why the answer looks taken from the library (:mod:`.provenance`), else empty.
    ``seen`` is the status the notebook's own check of the question gave in the graded run (read
    from the kernel: informative only), ``saved`` the one its saved output shows, ``changed``
    why the grade differs from what the student saw (:mod:`.submission`), else empty.
    ``traceback`` keeps, for ``error``, what failed in the check or the grader (for the
    instructor; the student's feedback does not show it). ``matched`` is the key of the mistake
    the diagnosis matched (the check's ``details["matched"]``, e.g. ``"missing_inertia"``),
    else empty: the class report (:mod:`.classreport`) counts mistakes by it.
    """

    id: str
    kind: str
    points: float
    hidden: bool
    status: str
    score: float = 0.0
    message: str = ""
    diagnosis: str | None = None
    wrong_entries: list = field(default_factory=list)
    where: str = ""
    seconds: float = 0.0
    copied: str = ""
    seen: str | None = None
    saved: str | None = None
    changed: str = ""
    traceback: str = ""
    matched: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


class _Timeout(BaseException):
    """The grader's bound on one verdict; a BaseException so that no catch-all inside the checks
    (or SymPy) can turn it into an ordinary failure."""


@contextmanager
def _bounded(seconds):
    """Raise :class:`_Timeout` in the block after ``seconds`` (main thread only; else no bound).

    The timer is the checks' own ``time_limit``, which also keeps any outer deadline.
    """
    from course_lib.check.compare import time_limit
    with ExitStack() as stack:
        try:
            stack.enter_context(time_limit(seconds, exception=_Timeout))
        except RuntimeError:      # no interval timer here (worker thread, Windows): no bound
            pass
        yield


def _foreign(value, depth=0):
    """The first part of ``value`` that no check may receive (text, unreadable types), or None."""
    if isinstance(value, (wire.TextAnswer, wire.Unsupported)):
        return value
    if depth > 50:
        return None
    if isinstance(value, (list, tuple)):
        for v in value:
            f = _foreign(v, depth + 1)
            if f is not None:
                return f
    if isinstance(value, dict):
        for k, v in value.items():
            f = _foreign(k, depth + 1) or _foreign(v, depth + 1)
            if f is not None:
                return f
    return None


def _secrets(question, check):
    """Text forms of the reference answer of a hidden question, to be kept out of feedback."""
    exprs = []
    try:
        if question.kind == "compare" and question.expected is not None:
            exprs.append(wire.decode(question.expected))
        elif question.model:
            model = check.model_from_spec(question.model)
            eom = model.eom
            exprs += {"mass_matrix": [eom.mass_matrix], "forcing": [eom.forcing],
                      "kinetic_energy": [model.kinetic_energy],
                      "potential_energy": [model.potential_energy],
                      "equations": [eom.mass_matrix, eom.forcing]}.get(question.kind, [])
    except Exception:  # noqa: BLE001 - redaction is a second line of defence
        return []
    from ..symbols import to_plain
    out = set()
    for e in exprs:
        items = list(e) if hasattr(e, "__iter__") and not hasattr(e, "free_symbols") or \
            hasattr(e, "shape") else [e]
        for item in items:
            for form in (item, to_plain(item)):
                text = str(form)
                if len(text) > 4:
                    out.add(text)
    return sorted(out, key=len, reverse=True)


def _redact(text, secrets):
    if not text:
        return text
    for s in secrets:
        text = text.replace(s, "[hidden]")
    return text


def _check_module():
    from .. import check
    return check


def judge(question, exported, execution=None, *, timeout: float = VERDICT_TIMEOUT,
          passed=None):
    """The :class:`QuestionVerdict` of ``question`` given its export (or None).

    ``execution`` (an :class:`~course_lib.grading.execute.Execution`) gives the context of a
    missing answer: the names the notebook defined and where it stopped. ``passed``: the
    quantities whose visible questions passed before this one
    (:func:`course_lib.check.registry.passed_quantities` of :func:`passed_record` entries), which
    the diagnosis does not blame, as in the notebook.
    """
    start = time.monotonic()
    base = dict(id=question.id, kind=question.kind, points=float(question.points),
                hidden=question.hidden)
    name = question.answer

    def done(status, message, **kw):
        return QuestionVerdict(**base, status=status, message=message,
                               where=getattr(exported, "where", ""),
                               seconds=round(time.monotonic() - start, 4), **kw)

    if exported is None or (exported.data is None and not exported.missing and not exported.error):
        stopped = _stopped(execution)
        if stopped:
            return done("not-run", f"not graded: {stopped} before `{name}` could be read.")
        return done("missing", f"`{name}` could not be read from your notebook.")
    failed = _failed_binder(question, exported, execution)
    if exported.missing:
        return done(*_missing(question, execution, failed))
    if exported.error:
        return done("invalid", f"your answer `{name}` could not be read: {exported.error}")
    try:
        answer = wire.decode(exported.data)
    except wire.WireError as exc:
        return done("invalid", f"your answer `{name}` cannot be graded: {exc}.")
    bad = _foreign(answer)
    if isinstance(bad, wire.TextAnswer):
        return done("invalid", f"your answer `{name}` is text, {bad}, not a SymPy expression: "
                               "build it from SymPy symbols and functions (a string is never run "
                               "as code by the grader).")
    if isinstance(bad, wire.Unsupported):
        return done("invalid", f"your answer `{name}` is (or contains) a {bad.type_name}, which "
                               "is not something the grader reads: give a SymPy expression, "
                               "matrix or list.")
    check = _check_module()
    options = dict(question.options or {})
    meta = dict(question=question.id, points=question.points, hidden=question.hidden)
    try:
        with _bounded(timeout):
            if question.kind == "compare":
                expected = wire.decode(question.expected)
                result = check.verdict("compare", answer, expected, **meta, **options)
            else:
                # the grader's verdict diagnoses (the in-kernel check skipped it), unless the
                # instructor's check asked for no diagnosis: said explicitly, never read from
                # the environment
                options.setdefault("diagnose", True)
                result = check.verdict(question.kind, answer, question.model, **meta,
                                       passed=passed, **options)
    except _Timeout:
        return done("error", f"the grader could not decide this answer within {timeout:g} s "
                             "of computing; "
                             "your instructor will look at it.")
    except Exception as exc:  # noqa: BLE001 - a grader bug must not cost a grade silently
        import traceback
        return done("error", f"the grader failed on this answer ({type(exc).__name__}: {exc}); "
                             "your instructor will look at it.",
                    traceback=traceback.format_exc()[-4000:])
    crash = (result.details or {}).get("check_error")
    if crash:  # our check crashed: not the student's invalid answer, and not a grade
        return done("error", "the check itself failed on this answer (a fault in the course's "
                             "checks, not in your answer); your instructor will look at it.",
                    traceback=str(crash)[-4000:])
    secrets = _secrets(question, check) if question.hidden else []
    diagnosis = result.diagnosis
    message = _redact(str(result.message or ""), secrets)
    if failed is not None and result.status != "pass":
        message += (f" (Note: {failed.label}, which sets `{question.answer_name}`, "
                    f"{_how(failed)} when the grader ran your notebook, so this is the value "
                    "from before that cell.)")
    matched = (result.details or {}).get("matched") if result.status != "pass" else None
    return done(str(result.status), message,
                diagnosis=None if diagnosis is None else _redact(str(diagnosis), secrets),
                matched=_redact(str(matched), secrets) if matched else "",
                score=float(result.score),
                wrong_entries=[[int(i) for i in e] for e in result.wrong_entries])


def _missing(question, execution, failed):
    """``(status, message)`` of an answer whose name the notebook never defined: the cell that
    should have set it and what went wrong there, else the names it has instead."""
    answer = question.answer_name
    if failed is not None:
        status = "missing" if failed.status == "error" else "not-run"
        return status, (f"not graded: {failed.label}, which sets `{answer}`, {_how(failed)} "
                        f"when the grader ran your notebook, so `{answer}` was never set."
                        + _fix(failed))
    hint = ""
    names = list(getattr(execution, "names", []) or [])
    close = difflib.get_close_matches(answer, names, n=1, cutoff=0.6)
    if close:
        hint = f" Did you rename it? Your notebook defines `{close[0]}`."
    stopped = _stopped(execution)
    if stopped:
        return "not-run", f"`{question.answer}` was not defined when {stopped}.{hint}"
    return "missing", (f"your notebook defines no `{answer}` (the answer to question "
                       f"{question.id}); keep the variable name the exercise gives.{hint}")


def _failed_binder(question, exported, execution):
    """The last cell that sets the answer (at or before where it was read) and did not finish
    in the graded run -- it raised, timed out or killed the kernel -- or None."""
    if execution is None:
        return None
    cells = getattr(execution, "binders", {}).get(question.answer, [])
    upto = getattr(exported, "cell", None)
    runs = [execution.run_of(i) for i in cells if upto is None or i <= upto]
    runs = [r for r in runs if r is not None and r.status != "skipped"]
    if not runs or runs[-1].status not in ("error", "timeout", "died"):
        return None
    return runs[-1]


def _how(run) -> str:
    if run.status == "timeout":
        return run.error or "timed out"
    if run.status == "died":
        return "killed the kernel"
    return f"raised {run.error}" if run.error else "raised an error"


def _fix(run) -> str:
    if run.status == "timeout":
        return (" Make that step faster (the exercise's header states the grader's time limit "
                "per cell) and run the notebook from the top before you save it.")
    return " Fix that cell and run the notebook from the top (Restart Kernel and Run All)."


def _stopped(execution):
    """"the kernel died in cell 7" etc. when the run did not reach the end, else ''."""
    if execution is None:
        return ""
    for code, message in execution.problems:
        if code in ("kernel-died", "kernel-hung", "notebook-timeout", "kernel-start",
                    "export-failed"):
            return message.split(";")[0]
    return ""


def judge_all(questions, values, execution=None):
    """The verdicts of ``questions`` in order, each diagnosed knowing which quantities passed
    before it (the notebook's REGISTRY records, rebuilt from the grader's own verdicts)."""
    from ..check.registry import passed_quantities
    records, verdicts = [], []
    for q in questions:
        v = judge(q, values.get(q.answer), execution, passed=passed_quantities(records))
        verdicts.append(v)
        records.append({"question": q.id, "kind": q.kind, "hidden": q.hidden,
                        "model": q.model, "status": v.status})
    return verdicts
