"""Decide whether two expressions or matrices are the same, robustly and cheaply.

:func:`compare` is the general check an instructor can use on any pair of answers; the
model-aware checks of :mod:`course_lib.check.questions` are built from the same parts:

* the answer is read into a table of expressions (:mod:`.normalize`), compiled
  (:mod:`.evaluate`) and evaluated, symbols matched by name, at seeded random points of a physical
  domain (:mod:`.sampling`);
* two values agree when ``|e - a| <= atol + rtol * scale``, where ``scale`` is the magnitude of
  the *terms* of both expressions, not of their possibly cancelling sum (:func:`close`). With
  ``rtol = 1e-9`` a float 0.5 for 1/2 or 0.3333333333333333 for 1/3 passes, while a relative error
  of 1e-6 in one coefficient fails by three orders of magnitude; rounding in a sum that cancels
  (a centrifugal term at a point where two large terms nearly cancel) does not fail;
* symbolic simplification only *confirms*, under a hard time bound (:func:`symbolically_zero`,
  interrupted by a timer signal; skipped where no timer is available): it is tried when the
  numbers are borderline, or on request. ``trigsimp`` on a 4-link difference runs for minutes, so
  nothing ever depends on it finishing.
"""
from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager

import numpy as np
import sympy as sp

from ..symbols import to_plain
from .diagnose import entry_label, entry_notes, involved_names, join
from .evaluate import EvaluationError, Program
from .normalize import AnswerError, Table, is_unanswered, residual, to_table
from .registry import record
from .result import make_result
from .sampling import SAMPLES, guess_role, sample

__all__ = ["compare", "close", "symbolically_zero", "RTOL", "ATOL", "compile_answer",
           "AnswerProgram", "CANCELLATION_DIGITS",
           "plain_by_name", "time_limit", "BorderlineTimeout"]

#: Default relative tolerance (against the magnitude of the terms).
RTOL = 1e-9
#: Default absolute tolerance.
ATOL = 1e-12
_BORDERLINE = 1e4  # errors up to this many tolerances are "borderline": try symbolic


class BorderlineTimeout(Exception):
    """The time bound of a symbolic confirmation ran out."""


def close(expected, e_scale, actual, a_scale, *, rtol=RTOL, atol=ATOL):
    """Per-entry agreement of two value arrays (entries, N).

    Points where the expected value is undefined (nan, inf) are ignored; an answer undefined
    where the expected value is defined disagrees.

    Returns
    -------
    ok : ndarray of bool (entries,)
    ratio : ndarray (entries,)
        The largest error as a multiple of the tolerance (inf where the answer is undefined).
    """
    expected, actual = np.asarray(expected), np.asarray(actual)
    defined = np.isfinite(expected)
    with np.errstate(all="ignore"):
        diff = np.abs(expected - actual)
        tol = atol + rtol * np.maximum(np.nan_to_num(e_scale, posinf=0.0),
                                       np.nan_to_num(a_scale, posinf=0.0))
        ratio_pts = np.where(defined, np.where(np.isfinite(diff), diff / tol, np.inf), 0.0)
    ratio = ratio_pts.max(axis=-1)
    none_defined = ~defined.any(axis=-1)
    both_undefined = none_defined & ~np.isfinite(actual).any(axis=-1)
    ok = (ratio <= 1.0) & ~none_defined | both_undefined
    return ok, ratio


#: The bounds in force, innermost last: [deadline in the main thread's CPU seconds, exception,
#: whether it was raised] (each block is ended once, so its own clean-up is never interrupted).
_DEADLINES: list = []
#: How often (s of the process's CPU time) the main thread's clock is read against them.
_TICK = 0.01


def _tick(signum, frame):
    now = time.thread_time()
    if _DEADLINES and not _DEADLINES[-1][2] and any(d[0] <= now for d in _DEADLINES):
        _DEADLINES[-1][2] = True
        raise _DEADLINES[-1][1]()      # the innermost block ends first, then the expired one


@contextmanager
def time_limit(seconds, exception=None):
    """Interrupt the block after ``seconds`` of the main thread's CPU time with ``exception``
    (default :class:`BorderlineTimeout`; main thread, POSIX).

    CPU time of the thread that computes, not the wall clock: a bound decides whether a
    symbolic step may confirm a verdict, so on the wall clock a busy machine -- a class graded
    in parallel, CI beside other jobs -- would turn a confirmed answer into an unconfirmed one,
    and the grade would differ from what the notebook showed; nor may the grader's threads that
    drive kernels meanwhile count against it. Python has no timer on one thread's CPU clock, so
    a profiling timer (``ITIMER_PROF``) ticks every :data:`_TICK` s of the process's CPU and the
    handler, which runs on the main thread, compares ``time.thread_time()`` with the deadlines.

    Raises :class:`RuntimeError` on entry where no interval timer can be used (another thread,
    Windows); callers then skip the symbolic step. Bounds nest: an inner block ends at the
    earlier of its own and any outer deadline (with its own exception), and an outer deadline
    that passed meanwhile ends the outer block right after.
    """
    if not hasattr(signal, "setitimer") or threading.current_thread() is not \
            threading.main_thread():
        raise RuntimeError("no interval timer here")
    exc_type = BorderlineTimeout if exception is None else exception
    first = not _DEADLINES
    if first:
        old_handler = signal.signal(signal.SIGPROF, _tick)
        signal.setitimer(signal.ITIMER_PROF, _TICK, _TICK)
    _DEADLINES.append([time.thread_time() + seconds, exc_type, False])
    try:
        yield
    finally:
        _DEADLINES.pop()
        if first:
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGPROF, old_handler)


def plain_by_name(expr, alias=None):
    """``expr`` with functions of time as plain symbols and every symbol without assumptions."""
    expr = to_plain(sp.sympify(expr))
    alias = alias or {}
    mapping = {s: sp.Symbol(alias.get(s.name, s.name)) for s in expr.free_symbols
               if isinstance(s, sp.Symbol)}
    mapping = {k: v for k, v in mapping.items() if k != v}
    return expr.xreplace(mapping) if mapping else expr


def symbolically_zero(differences, timeout=1.0):
    """True if every expression simplifies to 0 within ``timeout`` seconds, False if one
    provably does not, None if the time ran out or no timer is available."""
    try:
        with time_limit(timeout):
            for d in differences:
                d = sp.expand(d)
                if d == 0:
                    continue
                d = sp.simplify(sp.expand_trig(d))
                if d != 0:
                    return False
            return True
    except (BorderlineTimeout, RuntimeError):
        return None
    except Exception:  # noqa: BLE001 - SymPy failing on an odd expression: no confirmation
        return None


#: Digits a value may lose to cancellation before it is re-evaluated in higher precision.
CANCELLATION_DIGITS = 7
_PRECISE_POINTS = 400  # at most this many (entry, sample) values re-evaluated per run


class AnswerProgram(Program):
    """A student's answer compiled for evaluation, with a precise second look at cancellation.

    The comparison's tolerance scales with the magnitude of an expression's terms, so that a
    sum that cancels in exact arithmetic is not failed for its rounding error. The other side of
    that coin: a wrong answer plus a large exact zero (``(m + 10**20)**2 - m**2 - 2*10**20*m -
    10**40``) has terms so large that any error hides in their rounding. Where an answer's terms
    dwarf its value by more than :data:`CANCELLATION_DIGITS` decimal digits, the value is
    recomputed with mpmath (SymPy ``Float`` arithmetic) at enough digits to resolve it, and its
    magnitude becomes that of the precise value, so the tolerance is the honest one.

    Examples
    --------
    >>> import numpy as np, sympy as sp
    >>> m = sp.Symbol("m")
    >>> zero = (m + 10**20)**2 - m**2 - 2 * 10**20 * m - 10**40
    >>> prog = AnswerProgram([m + zero])
    >>> values, scale = prog.run({"m": np.array([0.5, 2.0])})
    >>> values.tolist(), bool(scale.max() < 10)
    ([[0.5, 2.0]], True)
    """

    def __init__(self, exprs, *, alias=None):
        super().__init__(exprs, alias=alias)
        self._exprs = list(exprs)
        self._plain = {}

    def run(self, env, *, magnitudes=True):
        values, scale = super().run(env, magnitudes=True)
        if np.iscomplexobj(values) or any(np.iscomplexobj(v) for v in env.values()):
            return values, scale if magnitudes else None
        with np.errstate(all="ignore"):
            # digits lost, counted down to the absolute tolerance (an exact 0.0 needs no more)
            lost = np.log10(scale / np.maximum(np.abs(values), ATOL))
        suspect = np.argwhere(np.isfinite(values) & (scale > 1e-12)
                              & (lost > CANCELLATION_DIGITS))
        if len(suspect):
            order = np.argsort(-lost[tuple(suspect.T)])[:_PRECISE_POINTS]
            for e, k in suspect[order]:
                # enough digits to resolve the absolute tolerance against the terms' size (the
                # float value itself cannot say how many: it is what cancellation spoilt)
                digits = int(min(20 + np.log10(max(scale[e, k], 1.0) / ATOL), 600))
                precise = self._precise(e, env, k, digits)
                if precise is not None:
                    values[e, k] = precise
                    scale[e, k] = abs(precise) + scale[e, k] * 10.0 ** (3 - digits)
        return values, scale if magnitudes else None

    def _precise(self, e, env, k, digits):
        expr = self._plain.get(e)
        if expr is None:
            expr = self._plain[e] = plain_by_name(self._exprs[e], self._alias)
        subs = {s: sp.Float(float(env[s.name][k]), digits) for s in expr.free_symbols
                if s.name in env}
        try:
            value = complex(sp.N(expr.xreplace(subs), digits))
        except (TypeError, ValueError, ZeroDivisionError, OverflowError):
            return None
        return value.real if not value.imag and np.isfinite(value.real) else None


def compile_answer(table: Table, *, alias=None, who="your answer") -> Program:
    """The :class:`AnswerProgram` of a table, or an AnswerError saying why it cannot be
    evaluated."""
    try:
        return AnswerProgram(table.entries, alias=alias)
    except EvaluationError as err:
        raise AnswerError("invalid", f"{who} cannot be evaluated numerically: {err}.") from None


def _table(x, who):
    """Like to_table, but equations (Eq, or lists of them) become residuals: (table, is_eq)."""
    if isinstance(x, sp.Tuple):
        x = list(x)
    if isinstance(x, sp.Equality):
        r = residual(x)
        t = to_table(r if isinstance(r, sp.MatrixBase) else r, who)
        return t, True
    if isinstance(x, (list, tuple)) and x and all(isinstance(i, sp.Equality) for i in x):
        return to_table([residual(i) for i in x], who), True
    return to_table(x, who), False


def _reconcile(expected: Table, actual: Table):
    if expected.shape == actual.shape:
        return actual
    if sorted(expected.shape) == sorted(actual.shape) and 1 in expected.shape:
        return Table(expected.shape, actual.entries, actual.scalar, actual.container)
    shape = lambda s: "a single expression" if s == (1, 1) else f"{s[0]}x{s[1]}"  # noqa: E731
    raise AnswerError("invalid", f"your answer is {shape(actual.shape)} ({actual.container}), "
                                 f"but the expected answer is {shape(expected.shape)}.")


def _result(status, message, *, kind="compare", equivalent=False, wrong=(), diagnosis=None,
            details=None, question=None, points=1, hidden=False):
    return make_result(status, message, {"question": question, "points": points,
                                         "hidden": hidden, "kind": kind},
                       equivalent=equivalent, wrong=wrong, diagnosis=diagnosis, details=details)


def compare(expected, actual, *, rtol=RTOL, atol=ATOL, symbols=None, domain=None,
            confirm="auto", timeout=1.0, question=None, points=1, hidden=False):
    """Check that ``actual`` is equivalent to ``expected``; never raises.

    Parameters
    ----------
    expected : sympy expression, Matrix, nested list, numpy array or equation
        The reference (the instructor's answer). Equations (``Eq``, or lists of them) are
        compared as equations: ``lhs - rhs`` up to a nonzero constant factor per equation.
    actual : same kinds
        The student's answer. Functions of time (``theta(t)``, ``theta(t).diff(t)``) and plain
        symbols (``theta``, ``theta_dot``) are the same quantities; symbols are matched by name
        whatever their assumptions.
    rtol, atol : float
        Tolerances (see the module docstring).
    symbols : sequence of str or sympy.Symbol, optional
        Further names the answer may use (beyond those of ``expected``).
    domain : dict, optional
        Sampling role (``"angle"``, ``"parameter"``, ``"rate"``, ...) or ``(low, high)`` range per
        name, overriding the guess from the name (see :mod:`course_lib.check.sampling`).
    confirm : {"auto", True, False}
        Symbolic confirmation: only for borderline numbers ("auto"), always, or never.
    timeout : float
        Hard bound in seconds for the symbolic confirmation.
    question : str, optional
        Question id: the call is recorded in :data:`course_lib.check.REGISTRY`.
    points : float
        Points of the question.
    hidden : bool
        Whether the check is a hidden one.

    Returns
    -------
    CheckResult

    Examples
    --------
    The moment of inertia of a uniform rod about its end, written two ways:

    >>> import sympy as sp
    >>> m, L = sp.symbols("m L", positive=True)
    >>> compare(m * L**2 / 3, sp.Symbol("m") * sp.Symbol("L")**2 * 0.3333333333333333).status
    'pass'
    >>> r = compare(m * L**2 / 3, m * L**2 / 12)
    >>> r.status, r.message
    ('fail', 'not equivalent to the expected answer: it is 0.25 times the expected value.')

    Trigonometric rewrites pass, an identity true only for small angles does not:

    >>> th = sp.Symbol("theta")
    >>> compare(sp.cos(th), 1 - 2 * sp.sin(th / 2)**2).status, compare(sp.sin(th), th).status
    ('pass', 'fail')
    """
    options = dict(rtol=rtol, atol=atol, symbols=[str(s) for s in symbols or ()],
                   domain=dict(domain or {}), confirm=confirm, timeout=timeout)
    meta = dict(question=question, points=points, hidden=hidden)
    result = _verdict(expected, actual, options, meta)
    record(result, kind="compare", spec={"expected": _expected_text(expected)}, options=options)
    return result


def _expected_text(expected):
    """The expected answer as ``srepr`` text (shape and equations kept), for the record."""
    try:
        if isinstance(expected, sp.Basic):
            return sp.srepr(expected)
        if isinstance(expected, (list, tuple)) and expected and \
                all(isinstance(e, sp.Equality) for e in expected):
            return sp.srepr(sp.Tuple(*expected))
        table = _table(expected, "the expected answer")[0]
        return sp.srepr(sp.Matrix(*table.shape, table.entries))
    except Exception:  # noqa: BLE001 - an expected answer the check will report as unusable
        return repr(expected)


def compare_verdict(expected, actual, **options):
    """The pure verdict of :func:`compare` (no recording), for the grader.

    ``expected`` may be the ``"expected"`` text of a REGISTRY record (``sympy.srepr``); it is
    parsed, so it must come from the instructor's solution notebook, never from a submission
    (student answers are never parsed from text).
    """
    if isinstance(expected, str):
        try:
            expected = sp.sympify(expected)
        except (sp.SympifyError, SyntaxError, TypeError) as err:
            return _result("invalid", f"the expected answer of this question cannot be read "
                                      f"({err}).")
    meta = {k: options.pop(k) for k in ("question", "points", "hidden") if k in options}
    base = dict(rtol=RTOL, atol=ATOL, symbols=[], domain={}, confirm="auto", timeout=1.0)
    base.update(options)
    return _verdict(expected, actual, base, {"points": 1, "hidden": False, "question": None,
                                             **meta})


def _verdict(expected, actual, options, meta):
    try:
        return _compare(expected, actual, options, meta)
    except AnswerError as err:
        return _result(err.status, err.message, **meta)
    except Exception as err:  # noqa: BLE001 - a check never raises into a notebook
        import traceback  # a fault of the check: the grader sends it to review (check_error)
        return _result("invalid", f"the check could not evaluate this answer ({type(err).__name__}"
                                  f": {err}). Please report this to your instructor.",
                       details={"error": repr(err),
                                "check_error": traceback.format_exc()[-4000:]}, **meta)


def _compare(expected, actual, options, meta):
    if is_unanswered(actual):
        raise AnswerError("unanswered", "not answered yet: replace `...` by your answer.")
    try:
        e_table, e_eq = _table(expected, "the expected answer")
        e_prog = Program(e_table.entries)
    except (AnswerError, EvaluationError) as err:
        raise AnswerError("invalid", f"the expected answer of this question cannot be used "
                                     f"({getattr(err, 'message', err)}); this is a problem in the "
                                     "question itself, tell your instructor.") from None
    a_table, a_eq = _table(actual, "your answer")
    a_table = _reconcile(e_table, a_table)
    a_prog = compile_answer(a_table)
    eq_mode = e_eq or a_eq
    rtol, atol = options["rtol"], options["atol"]

    positive = {}
    for e in e_table.entries:
        for s in e.free_symbols:
            if isinstance(s, sp.Symbol):
                positive.setdefault(s.name, s.is_positive)
    allowed = set(e_prog.names) | set(options["symbols"]) | {"t"}
    names = allowed | a_prog.names
    spelled = {**a_prog.spelled, **e_prog.spelled}
    roles = {}
    for name in names:
        roles[name] = options["domain"].get(name) or guess_role(
            name, time_function="(t)" in spelled.get(name, ""), positive=positive.get(name))
    env = sample(roles)
    e_vals, e_mags = e_prog.run(env)
    a_vals, a_mags = a_prog.run(env)
    if not np.isfinite(a_vals).any() and np.isfinite(e_vals).any():
        raise AnswerError("invalid", "your answer has no finite value at any sample point (a "
                                     "division by zero, or the square root of a negative number?).")
    factors = None
    if eq_mode:
        a_vals, a_mags, factors = _rescale_equations(e_vals, a_vals, a_mags)
    ok, ratio = close(e_vals, e_mags, a_vals, a_mags, rtol=rtol, atol=atol)
    details = {"method": "numeric", "samples": SAMPLES, "rtol": rtol, "atol": atol,
               "max_error": float(np.max(ratio)) if ratio.size else 0.0}
    unknown = a_prog.names - allowed
    if not ok.all():
        confirmed = _confirm(e_table, a_table, ok, ratio, options, factors, always=False)
        if confirmed:
            ok[:] = True
            details["method"] = "numeric+symbolic"
    elif options["confirm"] is True:
        confirmed = _confirm(e_table, a_table, ok, ratio, options, factors, always=True)
        details["symbolic"] = {True: "confirmed", False: "contradicted", None: "timed out"}[
            confirmed]
    if unknown and not ok.all():
        from .normalize import suggest, unknown_message
        names = sorted(allowed - {"t"})
        if any(suggest(n, names) for n in unknown):  # a misspelling: say which name it is
            raise AnswerError("invalid", unknown_message(unknown, names,
                                                         where="this question"))
        # a symbol the question may well allow (a parameter of the preamble) that the expected
        # answer does not contain: not a misspelling, but part of why the answers differ
    extra = sorted(unknown) if unknown and not ok.all() else []
    if ok.all():
        message = "correct."
        if eq_mode and factors is not None and any(abs(f - 1) > 1e-9 for f in factors):
            message = "correct (the same equations, multiplied by a constant factor)."
        if unknown:
            message = (f"correct (your answer contains {join(sorted(unknown))}, which cancels "
                       "out).")
        return _result("pass", message, equivalent=True, details=details, **meta)

    wrong = [divmod(k, e_table.shape[1]) for k in np.flatnonzero(~ok)]
    notes = entry_notes(a_vals, a_mags, e_vals, e_mags)
    perturbed = [(n, {**env, n: sample({n: roles[n]}, seed=7919)[n]}) for n in sorted(names)]
    where = involved_names(perturbed, lambda v: a_prog.run(v)[0], lambda v: e_prog.run(v)[0],
                           a_vals, e_vals, np.maximum(e_mags, a_mags))
    parts = []
    diffs = {}
    single = int((~ok).sum()) == 1
    for k in np.flatnonzero(~ok):
        label = entry_label("entry ", k, e_table.shape, scalar_name="it")
        diffs[label] = where[k]
        if notes[k]:
            parts.append(f"{'it' if single else label} {notes[k]}")
        elif where[k]:
            parts.append(("" if single else f"{label}: ") +
                         f"the difference involves {join(where[k])}")
    if e_table.shape[0] == e_table.shape[1] > 1:
        n = e_table.shape[0]
        T = np.array([a_vals[j * n + i] for i in range(n) for j in range(n)])
        if close(e_vals, e_mags, T, a_mags[[j * n + i for i in range(n) for j in range(n)]],
                 rtol=rtol, atol=atol)[0].all():
            parts = ["your matrix is the transpose of the expected one"]
    details["differences"] = diffs
    shown = [entry_label("entry ", k, e_table.shape) for k in np.flatnonzero(~ok)]
    if e_table.shape == (1, 1):
        message = "not equivalent to the expected answer"
    else:
        message = f"{join(shown)} {'differs' if len(shown) == 1 else 'differ'} from the " \
                  "expected answer"
    if extra:
        parts.append(f"the expected answer does not depend on {join(extra)}, yours does")
    message += (": " + "; ".join(parts) + ".") if parts else "."
    return _result("fail", message, wrong=wrong, details=details, **meta)


def _rescale_equations(e_vals, a_vals, a_mags):
    """Equations are the same up to a nonzero constant factor: scale each answer row."""
    factors = []
    a_vals, a_mags = a_vals.copy(), a_mags.copy()
    for k in range(e_vals.shape[0]):
        e, a = e_vals[k], a_vals[k]
        use = np.abs(e) > 1e-9 * np.max(np.abs(e)) if np.any(e) else np.zeros_like(e, bool)
        c = 1.0
        if use.any():
            ratios = a[use] / e[use]
            c0 = float(np.median(np.real(ratios)))
            if abs(c0) > 1e-12 and np.allclose(ratios, c0, rtol=1e-8):
                c = c0
        factors.append(c)
        a_vals[k] = a / c
        a_mags[k] = a_mags[k] / abs(c)
    return a_vals, a_mags, factors


def _confirm(e_table, a_table, ok, ratio, options, factors, *, always):
    """Symbolic confirmation of entries (borderline ones, or all when ``always``)."""
    if options["confirm"] is False:
        return None
    idx = [k for k in range(len(ok)) if always or (not ok[k] and ratio[k] <= _BORDERLINE)]
    if not always and len(idx) != int((~ok).sum()):
        return None  # some entry is clearly wrong: nothing to confirm
    diffs = []
    for k in idx:
        c = 1 if factors is None else sp.nsimplify(factors[k])
        diffs.append(plain_by_name(e_table.entries[k]) - plain_by_name(a_table.entries[k]) / c)
    return symbolically_zero(diffs, options["timeout"])
