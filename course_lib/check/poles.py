"""The ``poles`` check kind: the eigenvalues of a linearization about an equilibrium.

A student who has linearized a model (by hand, from the EOM) reads its stability off the
eigenvalues of ``A``: the unstable pole of the upright pendulum, the oscillation of the hanging
one, the pole of a first-order motor. The check compares the set of numbers given with the
eigenvalues of the model's ``A`` about ``equilibrium`` (at the model's default parameters, or
those of ``parameters=``), by the complex-step linearization of the check reference (the one
the ``linearization`` kind uses; other parameter values enter as a substitution). The order does not matter: the two sets are paired by
:func:`scipy.optimize.linear_sum_assignment` (the pairing that minimises the total distance),
and each pair must agree to ``rtol`` times the largest pole's magnitude.

A wrong set is diagnosed with the poles of the plausible wrong models: the linearization about
the other equilibrium (an angle shifted by pi: hanging for upright), and every mistake of the
model's catalogue (gravity reversed, the back-emf of the motor forgotten, the inertia tensor
reduced to one moment, ...), at the same equilibrium.
"""
from __future__ import annotations

import numbers

import numpy as np
import sympy as sp
from scipy.optimize import linear_sum_assignment

from ..models.mutations import Mutation, combine
from .analysis import _values
from .diagnose import SEPARATION, admissible, clear_margin, describe_full
from .dynamics import _equilibrium, _linear_mutations
from .normalize import AnswerError
from .result import make_result

__all__ = ["judge_poles"]

DOC = """Check the poles (eigenvalues of ``A``) of the linearization ``x' = A x + B r`` about an
    equilibrium, state ``x = [q, q']``.

    Parameters
    ----------
    answer : sequence of numbers, numpy array, sympy Matrix, or dict {pole: multiplicity}
        All 2n eigenvalues, in any order, real or complex (``np.linalg.eigvals(A)`` as it comes).
    model : Model
    **options
        ``equilibrium`` (coordinates by name or in order, default all zero), ``inputs0``,
        ``parameters`` (values by name replacing the defaults), ``rtol`` (1e-4: each pole to
        ``rtol`` times the largest pole's magnitude).

    Examples
    --------
    >>> import numpy as np, sympy as sp, course_lib as cl
    >>> model = cl.furuta_pendulum()
    >>> up = cl.linear.linearize(model, {"theta2": sp.pi})
    >>> poles(np.linalg.eigvals(up.A), model, equilibrium={"theta2": sp.pi}).status
    'pass'
    >>> hanging = cl.linear.linearize(model, {"theta2": 0})
    >>> r = poles(np.linalg.eigvals(hanging.A), model, equilibrium={"theta2": sp.pi})
    >>> print(r.diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Your poles match the model in which the linearization is about theta1 = 0, theta2 = 0
    instead of theta1 = 0, theta2 = pi. Linearize about the equilibrium the question asks for:
    the gravity terms change sign between the hanging and the upright position. (From the poles
    alone this cannot be told apart from the model in which gravity acts the wrong way (the
    gravity terms have the opposite sign).)
    """


def _one(e):
    if isinstance(e, numbers.Number) and not isinstance(e, bool):
        return complex(e)
    try:
        expr = sp.sympify(e)
    except (sp.SympifyError, TypeError):
        raise AnswerError("invalid", f"{e!r} is not a number; give the poles as numbers "
                                     "(e.g. np.linalg.eigvals(A)).") from None
    if not isinstance(expr, sp.Expr) or isinstance(expr, sp.MatrixBase):
        raise AnswerError("invalid", f"{e!r} is not a number; give the poles as a flat list of "
                                     "numbers (e.g. np.linalg.eigvals(A)).")
    if getattr(expr, "free_symbols", None):
        names = ", ".join(sorted(s.name for s in expr.free_symbols))
        raise AnswerError("invalid", f"the poles are numbers, but yours contain the symbols "
                                     f"{names}: put in the parameter values "
                                     "(model.defaults()) before taking the eigenvalues.")
    try:
        return complex(sp.N(expr))
    except (TypeError, ValueError, AttributeError):
        raise AnswerError("invalid", f"{e} is not a number.") from None


def _as_poles(answer):
    """The answer as a 1-D complex array (a dict of pole -> multiplicity expanded)."""
    if isinstance(answer, str):
        raise AnswerError("invalid", f"your answer is text ({answer!r}); give the poles as "
                                     "numbers, e.g. np.linalg.eigvals(A).")
    if isinstance(answer, dict):
        out = []
        for k, v in answer.items():
            if not (isinstance(v, (int, sp.Integer)) and int(v) > 0):
                raise AnswerError("invalid", "a dict of poles maps each pole to its multiplicity "
                                             f"(a positive integer); {k} maps to {v!r}.")
            out += [_one(k)] * int(v)
        return np.array(out, dtype=complex)
    if isinstance(answer, sp.MatrixBase):
        answer = list(answer)
    if isinstance(answer, np.ndarray):
        answer = answer.ravel().tolist()
    if not isinstance(answer, (list, tuple)):
        raise AnswerError("invalid", "give the poles as a list or array of numbers (all the "
                                     "eigenvalues of A), not a single "
                                     f"{type(answer).__name__}.")
    return np.array([_one(e) for e in answer], dtype=complex)


def _override(ref, params):
    """The question's parameter values as a mutation of the defaults (None at the defaults)."""
    changed = {k: v for k, v in params.items() if v != ref.defaults[k]}
    if not changed:
        return None
    return Mutation(f"parameters[{','.join(f'{k}={v!r}' for k, v in sorted(changed.items()))}]",
                    "", "", "parameters", subs={k: sp.Float(v) for k, v in changed.items()},
                    kinds=frozenset({"linearization"}))


def _poles(ref, equilibrium, inputs0, mutation):
    """The eigenvalues of A of the (mutated) model, from the check reference's complex-step
    linearization at the default parameters."""
    n = 2 * ref.n
    AB = ref.linearization(equilibrium, inputs0, mutation, at_defaults=True)
    if AB is None:
        raise ValueError("this model cannot be linearized")
    return np.linalg.eigvals(np.real(AB).reshape(n, -1)[:, :n])


def _distance(a, b):
    """The largest distance of the best pairing of two sets of poles of equal size."""
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols], cols


def _candidates(ref, equilibrium, inputs0, base):
    """``(mutation, poles)`` of the plausible wrong models, lazily: the mistakes of the
    linearization step (the other equilibria first) and every mistake of the catalogue."""
    muts = _linear_mutations(ref, equilibrium) + admissible(
        ref, [m for m in ref.catalogue() if "linearization" in m.kinds])
    for m in muts:
        wrong = m if base is None else combine(base, m)
        if wrong is not None:
            yield m, (lambda w=wrong: _poles(ref, equilibrium, inputs0, w))


def judge_poles(kind, answer, ref, opts, meta):
    """The judge of the ``poles`` kind (see the module docstring)."""
    given = _as_poles(answer)
    n = 2 * ref.n
    if given.size != n:
        raise AnswerError("invalid", f"the linearization has {n} poles (one per state of "
                                     f"x = [q, q'], {n} states); you gave {given.size}.")
    if not np.isfinite(given).all():
        raise AnswerError("invalid", "your poles are not all finite numbers.")
    equilibrium, inputs0 = _equilibrium(ref, opts)
    try:
        params = _values(ref.model, opts.get("parameters") or {})
    except AttributeError:
        raise AnswerError("invalid", "parameters must be a dict of values by name; this is a "
                                     "problem in the question itself.") from None
    base = _override(ref, params)
    expected = _poles(ref, equilibrium, inputs0, base)
    tol = float(opts["rtol"]) * max(np.abs(expected).max(), 1e-12)
    gaps, _ = _distance(expected, given)
    details = {"method": "numeric (complex-step linearization)", "rtol": float(opts["rtol"]),
               "max_error": float(gaps.max()) / max(np.abs(expected).max(), 1e-300),
               "equilibrium": dict(zip(ref.q, equilibrium, strict=True))}
    if (gaps <= tol).all():
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    wrong = int((gaps > tol).sum())
    message = f"{wrong} of your {n} poles {'is' if wrong == 1 else 'are'} not the model's."
    diagnosis = None
    if opts["diagnose"]:
        full, full_r, other_r = [], [], [float(gaps.max()) / tol]  # the model's own poles too
        for mutation, poles in _candidates(ref, equilibrium, inputs0, base):
            try:
                alt = poles()
            except (ArithmeticError, ValueError, np.linalg.LinAlgError):
                continue
            if not np.isfinite(alt).all():
                continue
            alt_tol = float(opts["rtol"]) * max(np.abs(alt).max(), 1e-12)
            ratio = float(_distance(alt, given)[0].max()) / alt_tol
            if ratio <= 1:
                full.append(mutation)
                full_r.append(ratio)
            else:
                other_r.append(ratio)
        # the margin of check.diagnose (numbers: SEPARATION tolerances); equal poles of
        # different mistakes are told together
        if full and clear_margin(full_r, other_r, separation=SEPARATION):
            diagnosis = describe_full("poles", "linearization", full, details)
        elif full:
            details["ambiguous"] = [m.key for m in full]
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)
