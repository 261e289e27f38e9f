"""The LQR-gain check kind: is a state-feedback gain ``K`` (``r = -K x``) the one asked for?

A gain is judged by what it does, not by its digits: the closed loop ``x' = (A - B K) x`` of the
model's own linearization about the question's equilibrium (``[A | B]`` by complex steps at the
model's default parameters, :meth:`course_lib.check.reference.Reference.linearization`) must be
stable, and it must be *the* optimal gain of the weights ``Q, R`` (the student's, handed in
with the gain, or the question's options; a gain without weights is refused: any stabilizing
gain, a pole placement with a pole at -0.05 1/s, would pass for an LQR design). The cost matrix
of the gain itself, ``P_K`` from the Lyapunov equation
``(A - BK)' P_K + P_K (A - BK) + Q + K'RK = 0``, satisfies the Riccati equation exactly when
``K = R^-1 B' P_K`` (the relative residual ``|K - R^-1 B' P_K| / |K|`` is reported); what is
compared with ``cost_rtol`` is what the residual costs: the largest relative excess of
``x0' P_K x0`` over the optimum ``x0' P x0`` (the Riccati solution), which grows with the square
of the gain's error. So a gain from another (equally right) route -- ``control.lqr``, ``scipy``'s
Riccati solver, a hand-written Newton-Kleinman iteration -- passes, and rounding to a few digits
fails only as far as it changes the closed loop.

Written here because no library judges a gain: python-control computes one (``control.lqr``),
and SciPy solves the Lyapunov equation (:func:`scipy.linalg.solve_continuous_lyapunov`); the
diagnoses are the course's. A wrong gain is explained by the mistake whose gain it is:

* the sign convention (``r = +K x``: ``-K`` is right);
* the linearization about another equilibrium (hanging instead of upright), with the measured
  closed-loop pole it leaves in the right half plane;
* ``R`` scaled (or, for ``Q = q I``, ``Q`` and ``R`` swapped): the factor found by a
  one-dimensional search of the weight ratio;
* ``A, B`` of a wrong linearization: the linearization mistakes of :mod:`.dynamics` and the
  mutations of the model's providers (:mod:`course_lib.models.mutations`, those marked for the
  ``linearization`` check), each turned into its LQR gain with the same ``Q, R``.

What it does not do: judge the gain of a plant with the motor current as a state (the state is
``x = [q, q']`` of the mechanics), or an output feedback.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import sympy as sp
from scipy.optimize import minimize_scalar

from ..roundoff import below
from .dynamics import _equilibrium, _linear_mutations
from .normalize import AnswerError, is_unanswered
from .result import make_result

__all__ = ["judge_lqr_gain", "entry", "DOC"]

DOC = """Check a state-feedback gain ``K`` for ``r = -K x`` (the LQR gain), state ``x = [q, q']``.

    Parameters
    ----------
    answer : the design with its weights, ``{"K": K, "Q": Q, "R": R}`` or ``(K, Q, R)``; the gain
        alone (array (m, 2n) or (2n,), list, Matrix) only when the question gives the weights
        as options. Numbers (the gain at the model's default parameter values).
    model : Model
    **options
        ``equilibrium`` (dict by name or sequence; default all zero), ``inputs0``; ``Q``, ``R``:
        the question's weights when the answer carries none (a gain with no weights at all is
        refused as "not an LQR design": only the weights tell the optimal gain from any other
        stabilizing one); ``cost_rtol`` (1e-5): how much more than the
        optimum your gain may cost, ``max over x0 of (x0' P_K x0 - x0' P x0) / x0' P x0``, with
        ``P_K`` the cost matrix of your gain and ``P`` the Riccati solution (the Furuta
        pendulum's gain rounded to two decimals passes, 1 % off fails).

    Examples
    --------
    >>> import numpy as np, sympy as sp, control, course_lib as cl
    >>> model = cl.furuta_pendulum()
    >>> up = cl.linearize(model, {"theta2": sp.pi})
    >>> Q, R = np.diag([1.0, 20.0, 0.5, 0.5]), np.array([[2.0]])
    >>> K, S, E = control.lqr(up.A, up.B, Q, R)
    >>> lqr_gain({"K": K, "Q": Q, "R": R}, model, equilibrium={"theta2": sp.pi}).status
    'pass'
    >>> print(lqr_gain({"K": -K, "Q": Q, "R": R}, model,
    ...                equilibrium={"theta2": sp.pi}).diagnosis)  # doctest: +ELLIPSIS
    Your gain has the opposite sign: it is the LQR gain for r = +K x. ...
    """


# --- reading the answer --------------------------------------------------------------------------
def _numbers(value, what):
    if is_unanswered(value):
        raise AnswerError("unanswered", f"not answered yet: replace `...` by your {what}.")
    if isinstance(value, str):
        raise AnswerError("invalid", f"your {what} is text; give numbers (a NumPy array).")
    if isinstance(value, sp.MatrixBase):
        value = value.tolist()
    try:
        arr = np.array(value, dtype=object)
    except Exception:  # noqa: BLE001 - ragged nesting
        raise AnswerError("invalid", f"your {what} is not a rectangular array of numbers.") \
            from None
    if arr.dtype == object and arr.ndim and any(isinstance(v, (list, tuple)) for v in
                                                 arr.ravel()):
        raise AnswerError("invalid", f"your {what} is not a rectangular array of numbers.")
    out = np.empty(arr.shape)
    for idx, v in np.ndenumerate(arr):
        if isinstance(v, sp.Basic) and v.free_symbols:
            names = ", ".join(sorted(str(s) for s in v.free_symbols))
            raise AnswerError("invalid", f"your {what} contains {names}: a gain is numbers, at "
                                         "the model's default parameter values "
                                         "(model.defaults()); compute it from the numeric A, B.")
        try:
            c = complex(v)
        except (TypeError, ValueError):
            raise AnswerError("invalid", f"your {what} holds {type(v).__name__} "
                                         f"{str(v)[:40]!r}, not a number.") from None
        if abs(c.imag) > 1e-12 * max(abs(c.real), 1.0) or not np.isfinite(c.real):
            raise AnswerError("invalid", f"your {what} holds {v}, not a finite real number.")
        out[idx] = c.real
    return out


#: What a gain without weights is told.
NO_WEIGHTS = ("a gain alone is not an LQR design: many gains stabilize the loop (pole placement, "
              "a guess), and only the weights tell whether K is the optimal one. Give "
              "{'K': K, 'Q': Q, 'R': R} with the Q and R you designed with (control.lqr(A, B, "
              "Q, R) returns K, P, E: hand in K with Q and R, not P and E).")


def _parts(answer):
    """``(K, Q, R)`` of an answer (Q, R None when it carries no weights)."""
    if isinstance(answer, dict):
        unknown = sorted(str(k) for k in answer if k not in ("K", "Q", "R"))
        if unknown or "K" not in answer:
            raise AnswerError("invalid", "give the design as {'K': K, 'Q': Q, 'R': R}: the gain "
                                         "and the weights it is optimal for"
                                         + (f"; unknown key {unknown[0]!r}." if unknown else "."))
        if ("Q" in answer) != ("R" in answer):
            raise AnswerError("invalid", "give both weights Q and R with the gain, or neither.")
        return answer["K"], answer.get("Q"), answer.get("R")
    if isinstance(answer, tuple) and len(answer) == 3:
        return answer          # (K, Q, R) or control.lqr's (K, S, E): told apart by the shapes
    if hasattr(answer, "K") and not isinstance(answer, (np.ndarray, sp.Basic, list)):
        raise AnswerError("invalid", f"give the gain as numbers: {type(answer).__name__}.K "
                                     "(an array), or {'K': ctrl.K, 'Q': Q, 'R': R} with your "
                                     "weights.")
    return answer, None, None


def _read(answer, nx, m):
    K, Q, R = _parts(answer)
    if Q is not None and np.size(R) == nx and np.shape(Q) == (nx, nx) and nx != m * m:
        Q = R = None                       # control.lqr's (K, S, E): the gain alone
    K = _numbers(K, "gain K")
    if K.ndim == 1 and m == 1:
        K = K[None, :]
    if K.ndim != 2 or K.shape != (m, nx):
        if K.ndim == 2 and K.shape == (nx, m):
            raise AnswerError("invalid", f"K must be {m}x{nx} (one row per input, one column per "
                                         f"state); yours is {nx}x{m}: transpose it (K.T).")
        raise AnswerError("invalid", f"K must be {m}x{nx} (one row per input, one column per state "
                                     f"of x = [q, q']); yours has shape {K.shape}.")
    if Q is not None:
        Q, R = _weights(_numbers(Q, "weight Q"), _numbers(R, "weight R"), nx, m)
    return K, Q, R


def _weights(Q, R, nx, m):
    Q, R = np.atleast_2d(Q), np.atleast_2d(R)
    if Q.shape != (nx, nx):
        raise AnswerError("invalid", f"Q must be {nx}x{nx} (one row and column per state); "
                                     f"yours is {Q.shape[0]}x{Q.shape[1]}.")
    if R.shape != (m, m):
        raise AnswerError("invalid", f"R must be {m}x{m} (one per input); yours is "
                                     f"{R.shape[0]}x{R.shape[1]}.")
    if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh((Q + Q.T) / 2)) < -1e-12:
        raise AnswerError("invalid", "Q must be symmetric and positive semidefinite "
                                     "(x'Qx >= 0 for every state).")
    if not np.allclose(R, R.T) or np.min(np.linalg.eigvalsh((R + R.T) / 2)) <= 0:
        raise AnswerError("invalid", "R must be symmetric and positive definite (every input "
                                     "costs something).")
    return Q, R


# --- the judgement -------------------------------------------------------------------------------
def _ab(ref, equilibrium, inputs0, mutation=None):
    n, m = ref.n, len(ref.inputs)
    v = ref.linearization(equilibrium, inputs0, mutation, at_defaults=True)
    if v is None:
        return None
    AB = np.asarray(v).reshape(2 * n, 2 * n + m, -1)[..., 0].real
    if not np.isfinite(AB).all():
        return None
    return AB[:, :2 * n], AB[:, 2 * n:]


def _cost_matrix(A, B, K, Q, R):
    """``P_K``: ``J = x0' P_K x0`` of the loop ``r = -K x`` (None if it is not stable)."""
    Acl = A - B @ K
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        return None
    return sla.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ R @ K))


def _residual(A, B, K, Q, R):
    """``|K - R^-1 B' P_K| / |K|`` (inf for a gain that does not stabilize)."""
    P = _cost_matrix(A, B, K, Q, R)
    if P is None:
        return np.inf
    return float(np.linalg.norm(K - np.linalg.solve(R, B.T @ P)) / max(np.linalg.norm(K), 1e-300))


def _excess(A, B, K, Q, R):
    """The largest relative extra cost of ``K`` over the optimum, over all initial states:
    ``max (x0' P_K x0 - x0' P x0) / x0' P x0`` (inf for a gain that does not stabilize)."""
    P_K, P = _cost_matrix(A, B, K, Q, R), _riccati(A, B, Q, R)
    if P_K is None or P is None:
        return np.inf
    try:
        return float(max(sla.eigh(P_K - P, P, eigvals_only=True).max(), 0.0))
    except (np.linalg.LinAlgError, ValueError):   # P only semidefinite: compare norms
        return float(np.linalg.norm(P_K - P) / np.linalg.norm(P))


def _riccati(A, B, Q, R):
    try:
        return sla.solve_continuous_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError):
        return None


def _lqr(A, B, Q, R):
    P = _riccati(A, B, Q, R)
    return None if P is None else np.linalg.solve(R, B.T @ P)


def _poles_text(A, B, K):
    poles = np.linalg.eigvals(A - B @ K)
    worst = poles[np.argmax(poles.real)]
    return worst, (f"{worst.real:.3g}" + (f" {'+' if worst.imag > 0 else '-'} "
                                          f"{abs(worst.imag):.3g}j" if abs(worst.imag) > 1e-9
                                          else ""))


def _same(K, other, tol):
    return other is not None and np.linalg.norm(K - other) <= tol * max(np.linalg.norm(other),
                                                                        1e-300)


def judge_lqr_gain(kind, answer, ref, opts, meta):
    """The judge of the ``lqr_gain`` kind (see the module docstring)."""
    ref.require_eom(kind.label)
    n, m = ref.n, len(ref.inputs)
    if m == 0:
        _numbers(_parts(answer)[0], "gain K")     # what is wrong with the answer comes first
        raise AnswerError("invalid", "this model has no inputs: there is no gain to check "
                                     "(this is a problem in the question itself).")
    K, Q, R = _read(answer, 2 * n, m)
    if Q is None and opts.get("Q") is not None:
        Q, R = _weights(_numbers(opts["Q"], "question's Q"), _numbers(opts["R"], "question's R"),
                        2 * n, m)
    if Q is None:
        # a gain alone: any stabilizing gain (pole placement, a guess) would pass for "LQR"
        raise AnswerError("invalid", NO_WEIGHTS)
    equilibrium, inputs0 = _equilibrium(ref, opts)
    A, B = _ab(ref, equilibrium, inputs0)
    tol = float(opts["cost_rtol"])
    worst, worst_text = _poles_text(A, B, K)
    stable = worst.real < 0
    details = {"closed_loop_poles": [complex(p) for p in np.linalg.eigvals(A - B @ K)],
               "weights": True}
    res, extra = _residual(A, B, K, Q, R), _excess(A, B, K, Q, R)
    details.update(riccati_residual=res, extra_cost=extra)
    if extra <= tol:
        return make_result("pass", f"correct: the closed loop is stable (slowest pole "
                                   f"{worst_text} 1/s) and K = R^-1 B' P_K with P_K the "
                                   f"cost matrix of your gain (relative residual "
                                   f"{below(res, 1e-10)}): the LQR gain of your Q and R.", meta,
                           equivalent=True, details=details)
    if stable:
        message = (f"K stabilizes the loop but is not the LQR gain of these Q and R: "
                   f"|K - R^-1 B' P_K| is {res:.2g} of |K|, and from some initial states "
                   f"its cost x0' P_K x0 is {_percent(extra)} above the optimum (allowed "
                   f"{_percent(tol)}).")
    else:
        message = (f"with r = -K x the closed loop is unstable: it has a pole at "
                   f"{worst_text} 1/s.")
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _diagnose(ref, K, Q, R, A, B, equilibrium, inputs0, tol, details)
    return make_result("fail", message, meta, diagnosis=diagnosis, details=details)


def _percent(x):
    return f"{100 * x:.2g} %" if np.isfinite(x) else "infinitely"


def _ok(A, B, K, Q, R, tol):
    return _excess(A, B, K, Q, R) <= tol


def _diagnose(ref, K, Q, R, A, B, equilibrium, inputs0, tol, details):
    if _ok(A, B, -K, Q, R, tol):
        details["matched"] = "sign"
        return ("Your gain has the opposite sign: it is the LQR gain for r = +K x. The course "
                "(and python-control, MATLAB's lqr) writes r = -K x: use -K, or apply "
                "r = -K x with your K negated.")
    muts = _linear_mutations(ref, equilibrium)
    for mutation in muts:
        if not mutation.key.startswith("lin:equilibrium"):
            continue
        other = _shifted(ref, mutation, equilibrium, inputs0)
        if other is None:
            continue
        A2, B2 = other
        if _ok(A2, B2, K, Q, R, max(tol, 1e-4)):
            details["matched"] = mutation.key
            _, text = _poles_text(A, B, K)
            about = mutation.title.replace("the linearization is ", "", 1)
            return (f"Your gain is designed for the wrong equilibrium: it is the LQR gain "
                    f"of the linearization {about}. "
                    f"Applied where the question asks, it leaves a closed-loop pole at {text} 1/s: "
                    "linearize about the equilibrium you want to hold (gravity's terms in A "
                    "change sign between hanging and upright).")
    scaled = _scaled(A, B, K, Q, R, tol)
    if scaled is not None:
        details["matched"] = "weights"
        return scaled
    pool = [mu for mu in muts if not mu.key.startswith("lin:equilibrium")]
    pool += [mu for mu in ref.catalogue() if "linearization" in mu.kinds]
    if ref.n > 1:   # the columns of K in the order [q1, q1', q2, q2', ...]
        perm = _interleave_order(ref.n)
        if _ok(A, B, K[:, np.argsort(perm)], Q, R, tol):
            details["matched"] = "lin:interleaved"
            return (f"Your gain is for the state ordered [q1, q1', q2, q2', ...]; the course's "
                    f"state is x = [q, q'] = ({', '.join(ref.q + ref.rates)}): reorder the "
                    "columns of K.")
    for mutation in pool:
        if mutation.linear == "interleaved":
            continue
        wrong = _ab(ref, equilibrium, inputs0, mutation)
        if wrong is None:
            continue
        A2, B2 = wrong
        if _same(K, _lqr(A2, B2, Q, R), max(tol, 1e-4)):
            details["matched"] = mutation.key
            return (f"Your gain is the LQR gain of A and B of the model in which "
                    f"{mutation.title}. {mutation.explanation}")
    return None


def _shifted(ref, mutation, equilibrium, inputs0):
    """``A, B`` about the equilibrium the mutation moves to (its angles shifted by pi)."""
    shifted = [v + (np.pi if q in {str(k) for k in mutation.subs} else 0.0)
               for q, v in zip(ref.q, equilibrium, strict=False)]
    return _ab(ref, shifted, inputs0)


def _interleave_order(n):
    return [i // 2 + (n if i % 2 else 0) for i in range(2 * n)]


def _scaled(A, B, K, Q, R, tol):
    """The factor ``c`` for which ``K`` is the LQR gain of ``(Q, c R)``, told as a mistake."""
    def miss(logc):
        return min(_residual(A, B, K, Q, R * 10.0 ** logc), 1e6)

    best = minimize_scalar(miss, bounds=(-8.0, 8.0), method="bounded",
                           options={"xatol": 1e-10})
    if not best.success or miss(best.x) > 1e-4 or abs(best.x) < 1e-3:
        return None
    c = 10.0 ** best.x
    q, r = Q[0, 0], R[0, 0]
    if R.shape == (1, 1) and np.allclose(Q, q * np.eye(len(Q))) and q > 0 and \
            abs(np.log10(c) - 2 * np.log10(q / r)) < 1e-3:
        return (f"Your gain is the LQR gain with Q and R swapped (Q = {r:g} I, R = {q:g}). Q "
                "weighs the states (one entry per state), R the input.")
    return (f"Your gain is the LQR gain of your Q with R multiplied by {c:.4g} (or Q divided by "
            f"it): only the ratio of the weights matters, and yours is off by that factor. "
            "Use the R you chose (a larger R: gentler inputs, a slower loop).")


def entry(Kind):
    """The :data:`~course_lib.check.kinds.KINDS` entry of this kind (``Kind`` passed in, so
    that :mod:`.kinds` imports this module and not the other way round)."""
    return Kind("lqr_gain", "LQR gain", judge_lqr_gain, prefix="K",
                options={"equilibrium": None, "inputs0": None, "Q": None, "R": None,
                         "cost_rtol": 1e-5}, doc=DOC)


# --- the measured consequences of the stage's faulty steps (entries of analysis.QUANTITIES) ------
#: The lab's design the measured quantities use: weights, the amplifier's limit, the designed
#: rate of the feedback-linearized pendulum, and how long each run lasts (s).
LAB = {"Q": np.diag([5.0, 10.0, 0.1, 0.1]), "R": np.array([[1.0]]), "limit": 10.0,
       "omega": 8.0, "fall_horizon": 3.0, "drift_time": 5.0}


def _plant(model, params):
    from ..control import plant
    try:     # the compiled right-hand side: a 3 s run in a tenth of a second
        return plant(model, p=dict(params), backend="c")
    except Exception:  # noqa: BLE001 - no C compiler: the same numbers, slower
        return plant(model, p=dict(params))


def lqr_fall_time(model, params, *, amplitude):
    """When the pendulum, tilted ``amplitude`` rad from upright and held by the LQR gain of the
    *hanging* linearization (:data:`LAB` weights, +-10 V), is first 90 degrees from upright (s);
    inf if it never is within ``LAB["fall_horizon"]``."""
    from ..control import lqr
    pl = _plant(model, params)
    ctrl = lqr(pl.linearize(None), LAB["Q"], LAB["R"], limit=LAB["limit"])
    T = LAB["fall_horizon"]
    t = np.linspace(0.0, T, int(T * 2000) + 1)
    res = pl.simulate([0.0, np.pi + amplitude, 0.0, 0.0], (0.0, T), ctrl, t_eval=t,
                      rtol=1e-9, atol=1e-11)
    err = np.abs((res.x[:, 1] + np.pi) % (2 * np.pi) - np.pi)    # from hanging
    tilt = np.pi - err                        # angle from upright, 0..pi
    past = np.flatnonzero(tilt > np.pi / 2)
    if not len(past):
        return np.inf
    k = past[0]
    return float(np.interp(np.pi / 2, tilt[k - 1:k + 1], res.t[k - 1:k + 1]))


def arm_drift(model, params, *, amplitude):
    """How far the arm has turned (rad, absolute) after ``LAB["drift_time"]`` s of the
    pendulum's feedback linearization (``omega = LAB["omega"]``, no limit) from a tilt of
    ``amplitude`` rad: the unstable internal dynamics, measured."""
    from ..control import feedback_linearization
    io = feedback_linearization(model, p=dict(params))
    T = LAB["drift_time"]
    res = io.plant.simulate([0.0, np.pi + amplitude, 0.0, 0.0], (0.0, T),
                            io.controller(omega=LAB["omega"]), rtol=1e-9, atol=1e-11)
    return float(abs(res.x[-1, 0]))


def authority_angle(model, params, *, amplitude=None):
    """The first pendulum angle in (0, pi) at which the input cannot move it (beta = 0), rad."""
    from ..control import feedback_linearization
    lost = [a for a in feedback_linearization(model, p=dict(params)).authority_lost
            if 0 < a < np.pi]
    if not lost:
        raise AnswerError("invalid", "this model's input never loses authority over theta2; "
                                     "this is a problem in the question itself.")
    return float(lost[0])


def _register():
    from .analysis import QUANTITIES, Quantity
    degrees = ("degrees", "Your value is in degrees: give the angle in radians "
               "(np.radians).", lambda model, params, amplitude=None: float(
                   np.degrees(authority_angle(model, params))))
    QUANTITIES.setdefault("lqr_fall_time", Quantity(
        "lqr_fall_time", "fall time", "s", lqr_fall_time, amplitude="required",
        mutations=False))
    QUANTITIES.setdefault("arm_drift", Quantity(
        "arm_drift", "arm's excursion", "rad", arm_drift, amplitude="required",
        mutations=False))
    QUANTITIES.setdefault("authority_angle", Quantity(
        "authority_angle", "angle", "rad", authority_angle, amplitude="optional",
        related=(degrees,), mutations=False))


_register()


# --- the input gain beta of an input-output linearization (stage 06 Q4) --------------------------
INPUT_GAIN_DOC = """Check ``beta`` of ``y'' = alpha + beta r``: the input's gain on one coordinate's
    acceleration (the input-output linearization of ``output``), an expression.

    The reference is the model's own: ``beta = [M^-1 B]_k`` for the coordinate ``k`` named by
    ``output`` (``M`` the mass matrix, ``B`` the input's column of ``M q'' = f + B r``), at
    configurations over a full turn of every angle (the angles where cos and sin vanish among
    them) and three sets of parameter values (the defaults and two perturbed ones, so that a
    number typed for a parameter is caught). Besides the coordinates and the parameters, the
    answer may keep the symbols of a derivation by hand: ``M11, M12, M21, M22, ...`` (the
    entries of ``M``), ``detM`` (its determinant), ``f1, f2, ...`` (the forcing without the
    input) and ``b1, b2, ...`` (the input's coefficient in each row; ``b`` when one row carries
    it): each is replaced by the model's value. Diagnoses the input's coefficient itself
    (``b = k_t/R_m``, the mass matrix not inverted), the other coordinate's gain, the sign of
    Cramer's rule, ``detM`` left out, the torque's gain for the voltage's.

    Parameters
    ----------
    answer : sympy expression
    model : Model
        With one input (e.g. ``cl.furuta_pendulum()``).
    output : str, keyword-only
        The coordinate whose acceleration the gain is of (default ``"theta2"``).

    Examples
    --------
    The arm's gain (``theta1''`` per volt) of the Furuta pendulum:

    >>> import sympy as sp, course_lib as cl
    >>> M22, detM, k_t, R_m = sp.symbols("M22 detM k_t R_m")
    >>> model = cl.furuta_pendulum()
    >>> input_gain(M22 * k_t / (R_m * detM), model, output="theta1").status
    'pass'
    >>> print(input_gain(k_t / R_m, model, output="theta1").diagnosis)  # doctest: +ELLIPSIS
    Your beta is the input's own coefficient b = k_t/R_m in the equation of theta1: V_m ...
    """

_GAIN_SEED = 606
_GAIN_SAMPLES = 24


def _gain_model(ref, opts):
    """``(model, k, names, q, rates)``: the model, the output's index and the plain names."""
    from ..symbols import to_plain
    model = ref.model
    eom = ref.eom
    q = [str(to_plain(c)) for c in eom.q]
    output = opts["output"]
    if not isinstance(output, str) or output not in q:
        raise AnswerError("invalid", f"output must be one of the coordinates "
                                     f"{', '.join(q)}; got {output!r}.")
    if len(eom.inputs) != 1:
        raise AnswerError("invalid", "this check is about a model with one input (the gain "
                                     "beta of y'' = alpha + beta r); this is a problem in the "
                                     "question itself.")
    return model, q.index(output), q


def _gain_programs(ref):
    """Numeric M(q, p), B(q, p), f(q, q', p) (the forcing at zero input) of the model."""
    def build():
        from ..symbols import to_plain
        eom = ref.eom
        r0 = {u: 0 for u in eom.inputs}
        M = to_plain(eom.mass_matrix)
        Bm = to_plain(eom.actuation)
        F = to_plain(sp.Matrix(eom.forcing).subs(r0))
        names = sorted({str(s) for e in (M, Bm, F) for s in e.free_symbols})
        syms = [sp.Symbol(n) for n in names]
        return names, [(e.shape, sp.lambdify(syms, list(e), "numpy")) for e in (M, Bm, F)]
    return ref.memo(("input gain programs",), build)


def _entries(program, args, n):
    """A lambdified matrix (shape, f) at ``args``: an array (rows, cols, n)."""
    shape, f = program
    return np.array([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in f(*args)]) \
        .reshape(shape + (n,))


def _gain_samples(ref, q, rates, sets=3):
    """Environments (name -> (N,) arrays): coordinates over a full turn (with 0, pi/2, pi,
    3 pi/2 among them), rates, parameters (the defaults and two sets perturbed by 6 %)."""
    model = ref.model
    rng = np.random.default_rng(_GAIN_SEED)
    special = np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2, np.pi / 4, -2.0])
    envs = []
    for k in range(sets):
        values = model.defaults()
        if k:
            values = {n: v * (1 + 0.06 * rng.uniform(-1, 1)) for n, v in values.items()}
        n = _GAIN_SAMPLES
        env = {name: np.full(n, float(v)) for name, v in values.items()}
        for j, name in enumerate(q):
            col = rng.uniform(-np.pi, np.pi, n)
            col[:len(special)] = np.roll(special, j)
            env[name] = col
        for name in rates:
            env[name] = rng.uniform(-2.0, 2.0, n)
        envs.append(env)
    return envs


def _gain_placeholders(ref, env, k):
    """The model's values of the hand symbols, and the reference beta, at ``env``."""
    names, (pM, pB, pF) = _gain_programs(ref)
    args = [env[nm] for nm in names]
    n_s = len(next(iter(env.values())))
    M = _entries(pM, args, n_s)
    B = _entries(pB, args, n_s)[:, 0]
    F = _entries(pF, args, n_s)[:, 0]
    nq = M.shape[0]
    Mt = np.moveaxis(M, -1, 0)
    det = np.linalg.det(Mt)
    beta = np.linalg.solve(Mt, np.moveaxis(B, -1, 0)[..., None])[..., 0].T     # (nq, N)
    hand = {f"M{i + 1}{j + 1}": M[i, j] for i in range(nq) for j in range(nq)}
    hand.update({f"f{i + 1}": F[i] for i in range(nq)}, detM=det)
    hand.update({f"b{i + 1}": B[i] for i in range(nq)})
    rows = np.flatnonzero(np.abs(B).max(1) > 0)
    if len(rows) == 1:
        hand["b"] = B[rows[0]]
    return hand, beta, M, B, det


def _gain_mistakes(k, beta, M, B, det):
    """The plausible wrong betas at the samples: key -> (values, diagnosis)."""
    nq = M.shape[0]
    row = int(np.argmax(np.abs(B).max(1)))
    out = {"input_coefficient": (B[k] if k == row else B[row], "coefficient")}
    out["sign"] = (-beta[k], "sign")
    if nq > 1:
        other = (k + 1) % nq
        out["other_coordinate"] = (beta[other], "other")
        adj = beta[k] * det
        out["det_missing"] = (adj, "det")
        out["input_missing"] = (beta[k] / np.where(B[row] == 0, 1.0, B[row]), "torque")
    return out


def _gain_diagnosis(which, b_text, k, q, row, inp):
    """What the mistake ``which`` is, told in the model's names (``row``: the input's row)."""
    out = q[k]
    texts = {
        "coefficient": (f"Your beta is the input's own coefficient b = {b_text} in the equation "
                        f"of {q[row]}: {inp} enters that row of M q'' = f + b {inp}, and reaches "
                        f"{out}'' only through the mass matrix. Solve M q'' = f + b {inp} for "
                        f"the accelerations (Cramer's rule) and take the coefficient of {inp} "
                        f"in {out}''."),
        "sign": (f"Your beta has the wrong sign: by Cramer's rule {out}'' is the determinant "
                 "with the right-hand side in its column divided by detM; for 2 x 2, "
                 f"theta2'' = (M11 (f2 + b2 {inp}) - M21 (f1 + b1 {inp})) / detM."),
        "other": (f"Your beta is the gain of the other coordinate ({q[(k + 1) % len(q)]}''): "
                  f"take the row of {out}'' in the solution of M q'' = f + b {inp}."),
        "det": "Your beta is missing the division by detM (Cramer's rule divides by det M).",
        "torque": (f"Your beta is the gain of the torque on {q[row]}'s row, not of {inp}: "
                   f"{inp} acts there as b {inp} with b = {b_text}; multiply by it."),
    }
    return texts[which]


def judge_input_gain(kind, answer, ref, opts, meta):
    """The judge of ``input_gain`` (see :data:`INPUT_GAIN_DOC`)."""
    from .compare import compile_answer
    from .normalize import to_table, unknown_message
    from ..symbols import to_plain
    table = to_table(answer, "your beta")
    if table.shape != (1, 1):
        raise AnswerError("invalid", f"your beta is a single expression (the coefficient of the "
                                     f"input); yours is {table.container} of shape "
                                     f"{table.shape[0]}x{table.shape[1]}.")
    ref.require_eom(kind.label)
    model, k, q = _gain_model(ref, opts)
    eom = ref.eom
    rates = [f"{c}_dot" for c in q]
    inputs = [str(to_plain(u)) for u in eom.inputs]
    prog = compile_answer(table, who="your beta")
    bad = sorted(prog.names & set(inputs))
    if bad:
        raise AnswerError("invalid", f"your beta contains {', '.join(bad)}: beta is the "
                                     f"coefficient of {bad[0]} in {q[k]}'' = alpha + beta "
                                     f"{bad[0]}, so it cannot contain {bad[0]} itself; take the "
                                     f"derivative of your {q[k]}'' with respect to {bad[0]}.")
    envs = _gain_samples(ref, q, rates)
    hand_names = set(_gain_placeholders(ref, {n: v[:1] for n, v in envs[0].items()}, k)[0])
    allowed = set(model.defaults()) | set(q) | set(rates) | hand_names
    unknown = prog.names - allowed
    if unknown:
        raise AnswerError("invalid", unknown_message(
            unknown, sorted(allowed), where="this question",
            listing=f"It may use the coordinates ({', '.join(q)}), the parameters and the "
                    f"symbols of the hand derivation ({', '.join(sorted(hand_names))})."))
    parts, refs, extra = [], [], []
    for env in envs:
        hand, beta, M, B, det = _gain_placeholders(ref, env, k)
        values, _ = prog.run({**env, **hand})
        parts.append(np.broadcast_to(np.asarray(values[0], dtype=complex), beta[k].shape))
        refs.append(beta[k])
        extra.append(_gain_mistakes(k, beta, M, B, det))
        extra_rows = B
    S = np.concatenate(parts)
    R = np.concatenate(refs)
    if np.abs(S.imag).max() > 1e-9 * max(1.0, np.abs(S.real).max()) or \
            not np.all(np.isfinite(S)):
        raise AnswerError("invalid", "your beta is not a finite real number at some "
                                     "configurations (a division by zero?): check it.")
    S = S.real
    tol = float(opts["rtol"]) * np.abs(R).max() + float(opts["atol"])
    details = {"output": q[k], "samples": int(R.size)}
    if np.all(np.abs(S - R) <= tol):
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    bad = np.flatnonzero(np.abs(S - R) > tol)
    message = (f"your beta is not the model's gain of {inputs[0]} on {q[k]}'' at {len(bad)} of "
               f"{R.size} sample configurations.")
    diagnosis = None
    if opts["diagnose"]:
        b_text = _input_coefficient_text(eom)
        for key in extra[0]:
            values = np.concatenate([e[key][0] for e in extra])
            if np.all(np.abs(S - values) <= tol) and np.any(np.abs(values - R) > tol):
                details["matched"] = key
                row = int(np.argmax(np.abs(extra_rows).max(1)))
                diagnosis = _gain_diagnosis(extra[0][key][1], b_text, k, q, row, inputs[0])
                break
        else:
            n0 = len(refs[0])
            if np.all(np.abs(S[:n0] - R[:n0]) <= tol):
                details["matched"] = "numbers"
                diagnosis = ("It is right at the default parameter values only: you typed a "
                             "number where a parameter's symbol belongs; keep the symbols so "
                             "your answer holds for any parameter values.")
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


def _input_coefficient_text(eom):
    from ..symbols import to_plain
    col = [to_plain(e) for e in sp.Matrix(eom.actuation)]
    nonzero = [e for e in col if e != 0]
    return str(nonzero[0]) if len(nonzero) == 1 else "b_i"


def input_gain_entry(Kind):
    """The :data:`~course_lib.check.kinds.KINDS` entry of ``input_gain``."""
    return Kind("input_gain", "input gain beta", judge_input_gain, prefix="beta",
                options={"output": "theta2"}, doc=INPUT_GAIN_DOC)
