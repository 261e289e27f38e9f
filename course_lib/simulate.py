"""Simulation: integrate the equations of motion of a model in time.

:func:`simulate` is the one entry point. It takes a catalogue :class:`~course_lib.models.Model`
(compiled once through :func:`course_lib.codegen.numeric`, which caches per model), a
:class:`~course_lib.codegen.NumericModel`, or a plain right-hand side ``rhs(t, x)`` for any other
ODE, and returns a :class:`SimulationResult`: the samples ``t``, the state ``x = [q, u]`` and,
for models, kinetic and potential energy and every declared output at each sample.

Methods are chosen by name from one table, :data:`METHODS`:

* every method of :func:`scipy.integrate.solve_ivp` (``"RK45"``, ``"RK23"``, ``"DOP853"``,
  ``"Radau"``, ``"BDF"``, ``"LSODA"``; a :class:`scipy.integrate.OdeSolver` subclass is accepted
  too), adaptive, error-controlled by ``rtol`` and ``atol``;
* the fixed-step explicit Runge-Kutta methods of Simulink, ``"ode3"`` (Bogacki-Shampine, order
  3), ``"ode4"`` (the classic Runge-Kutta, order 4) and ``"ode5"`` (Dormand-Prince, the
  fifth-order solution, order 5), with step ``dt`` and no error control: the methods of
  real-time and hardware-in-the-loop code, where every step must take the same time.

The fixed-step methods are written here (a short loop over a Butcher tableau) because SciPy has
none: its explicit Runge-Kutta classes always adapt the step.

Failures stop with :class:`SimulationError`, which names the time and the cause (a non-finite
state, a singular mass matrix, the collapse of the step size) instead of returning a
half-finished result that looks like a success. The checks cost almost nothing on the hot path:
one sum per right-hand-side call; condition numbers are only computed once something
has already gone wrong.

Events (``events=``) are solve_ivp's, forwarded; the fixed-step methods locate them within a
step. Constrained models go through :func:`course_lib.statespace.statespace` (multipliers and
constraint residuals become outputs); its projection onto the constraint manifold is carried
out here, between steps or segments, because a solve_ivp run cannot be edited mid-way.

What this module does not do: form the constrained first-order system or its stabilization
(:mod:`course_lib.statespace`), plotting (:mod:`course_lib.viz`).
"""
from __future__ import annotations

import difflib
import inspect
import math
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy import integrate

from .stepping import (FixedStepEvents, Run, SimulationError, event_list, integrate_projected)
from .stepping import check_span as _check_span, check_t_eval as _check_t_eval

__all__ = ["simulate", "SimulationResult", "SimulationError", "METHODS", "FixedStepMethod"]

#: Causes named by :attr:`SimulationError.cause`.
NONFINITE = "non-finite state"
SINGULAR = "singular mass matrix"
COLLAPSE = "step-size collapse"
SINGULAR_CONSTRAINTS = "singular constraint Jacobian"

# A mass matrix this badly conditioned is reported as singular (only looked at after a failure).
_COND_LIMIT = 1e10
# Numerical troubles (NaN/inf derivatives, math domain errors) tolerated during one run: an
# adaptive method rejects such a trial step and retries a smaller one, so a few are harmless;
# LSODA, however, may retry forever at the same time.
_MAX_TROUBLES = 5000
_MAX_FIXED_STEPS = 10_000_000


@dataclass(frozen=True, repr=False, eq=False)
class SimulationResult:
    """The samples of one simulation.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times (s): ``t_eval`` when given, otherwise every step of the solver.
    x : numpy.ndarray, shape (N, nq + n)
        The state ``[q, u]`` at every sample (for a plain ``rhs(t, x)``: its state).
    q : numpy.ndarray, shape (N, nq), or None
        Generalized coordinates (None for a plain ``rhs(t, x)``).
    u : numpy.ndarray, shape (N, n), or None
        Generalized speeds, ``q'`` for the catalogue models (None for a plain ``rhs(t, x)``).
    kinetic, potential, energy : numpy.ndarray, shape (N,), or None
        Kinetic energy T, potential energy V and ``T + V`` (J) at every sample; None for a plain
        ``rhs(t, x)``.
    outputs : dict of str to numpy.ndarray, shape (N,)
        Every declared output of the model (e.g. the pivot force ``R_x``, ``R_y``); empty for a
        plain ``rhs(t, x)`` or with ``outputs=False``.
    r : numpy.ndarray, shape (N, n_inputs), or None
        The inputs applied at every sample (None for a plain ``rhs(t, x)``).
    p : numpy.ndarray or None
        The parameter vector used, in the model's canonical order.
    state_names : tuple of str
        Names of the columns of ``x`` (``theta1, ..., theta1_dot, ...``).
    method : str
        Name of the method (``"RK45"``, ``"ode4"``, ...).
    nfev : int
        Number of right-hand-side evaluations.
    cpu_time : float
        Process time (s) of the integration alone (not of compiling the model nor of evaluating
        energies and outputs afterwards).
    success : bool
        The solver's verdict: True when it reached ``t_end`` or a terminal event (a simulation
        that fails raises :class:`SimulationError` instead of returning).
    message : str
        The solver's report.
    status : int
        As solve_ivp's: 0 when ``t_end`` was reached, 1 when a terminal event stopped the run.
    t_events, x_events : list of numpy.ndarray or None
        With ``events``: for each event function, the times and states of its crossings.
    engine : str
        What integrated: ``"compiled"`` (SciPy's RK45/RK23 as one C loop around the compiled
        right-hand side, :mod:`course_lib.codegen.adaptive`), ``"solve_ivp"`` or ``"fixed-step"``.
    engine_note : str
        Why a system with a compiled right-hand side was not run by the compiled loop (or how
        that run ended); ``""`` otherwise.

    Examples
    --------
    >>> import numpy as np
    >>> import course_lib as cl
    >>> from course_lib.simulate import simulate
    >>> res = simulate(cl.double_pendulum(), [0.5, 0.0, 0.0, 0.0], (0.0, 1.0), method="ode4",
    ...                dt=0.01)
    >>> res.x.shape, res.q.shape, res.state_names
    ((101, 4), (101, 2), ('theta1', 'theta2', 'theta1_dot', 'theta2_dot'))
    >>> res.nfev, bool(np.ptp(res.energy) < 1e-6 * abs(res.energy[0]))
    (400, True)
    """

    t: np.ndarray
    x: np.ndarray
    q: np.ndarray | None
    u: np.ndarray | None
    kinetic: np.ndarray | None
    potential: np.ndarray | None
    energy: np.ndarray | None
    outputs: dict = field(default_factory=dict)
    r: np.ndarray | None = None
    p: np.ndarray | None = None
    state_names: tuple = ()
    method: str = ""
    nfev: int = 0
    cpu_time: float = 0.0
    success: bool = True
    message: str = ""
    status: int = 0
    t_events: list | None = None
    x_events: list | None = None
    engine: str = "solve_ivp"
    engine_note: str = ""

    def __repr__(self):
        span = f"[{self.t[0]:g}, {self.t[-1]:g}] s" if len(self.t) else "no samples"
        outs = f", outputs {list(self.outputs)}" if self.outputs else ""
        return (f"<SimulationResult {self.method}: {len(self.t)} samples on {span}, "
                f"state {list(self.state_names)}{outs}, nfev = {self.nfev}, "
                f"cpu_time = {self.cpu_time:.3g} s>")


# --- the method table ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FixedStepMethod:
    """An explicit Runge-Kutta method used at a fixed step (Butcher tableau ``c``, ``A``, ``b``).

    Attributes
    ----------
    name : str
    order : int
        Order of convergence: halving ``dt`` divides the global error by ``2**order``.
    c : numpy.ndarray, shape (s,)
    A : numpy.ndarray, shape (s, s), strictly lower triangular
    b : numpy.ndarray, shape (s,)
    description : str

    Examples
    --------
    Any explicit tableau can be passed as ``method``; Heun's second-order method:

    >>> import numpy as np
    >>> from course_lib.simulate import FixedStepMethod, simulate
    >>> heun = FixedStepMethod.from_rows("heun", 2, [0, 1], [[], [1]], [1 / 2, 1 / 2])
    >>> res = simulate(lambda t, x: -x, [1.0], (0.0, 1.0), method=heun, dt=0.01)
    >>> res.method, bool(abs(res.x[-1, 0] - np.exp(-1.0)) < 1e-5)
    ('heun', True)
    """

    name: str
    order: int
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    description: str = ""

    @classmethod
    def from_rows(cls, name, order, c, rows, b, description=""):
        """The method from the rows of ``A`` below the diagonal (``rows[i]`` has i entries)."""
        s = len(c)
        if len(rows) != s or len(b) != s or any(len(row) > i for i, row in enumerate(rows)):
            raise ValueError(f"an explicit tableau with {len(c)} stages needs {len(c)} rows of A "
                             "(row i with at most i entries, below the diagonal) and as many "
                             "weights b.")
        A = np.zeros((s, s))
        for i, row in enumerate(rows):
            A[i, :len(row)] = row
        return cls(name, order, np.array(c, float), A, np.array(b, float), description)

    def __repr__(self):
        return f"<FixedStepMethod {self.name}: order {self.order}, {len(self.c)} stages>"


METHODS = {
    "RK45": integrate.RK45,
    "RK23": integrate.RK23,
    "DOP853": integrate.DOP853,
    "Radau": integrate.Radau,
    "BDF": integrate.BDF,
    "LSODA": integrate.LSODA,
    # The higher-order weights only: the embedded error estimates are of no use at a fixed step.
    "ode3": FixedStepMethod.from_rows(
        "ode3", 3, [0, 1 / 2, 3 / 4],
        [[], [1 / 2], [0, 3 / 4]],
        [2 / 9, 1 / 3, 4 / 9],
        "Bogacki-Shampine, 3 stages (Simulink ode3)"),
    "ode4": FixedStepMethod.from_rows(
        "ode4", 4, [0, 1 / 2, 1 / 2, 1],
        [[], [1 / 2], [0, 1 / 2], [0, 0, 1]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6],
        "classic Runge-Kutta, 4 stages (Simulink ode4)"),
    "ode5": FixedStepMethod.from_rows(
        "ode5", 5, [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1],
        [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]],
        [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
        "Dormand-Prince, fifth-order solution, 6 stages (Simulink ode5)"),
}
"""Every method :func:`simulate` knows, by name: SciPy solver classes and fixed-step tableaux."""

_MATLAB_NAMES = {"ode45": "RK45", "ode23": "RK23", "ode15s": "BDF", "ode23s": "Radau",
                 "ode113": "LSODA"}


def _resolve_method(method):
    if isinstance(method, str):
        if method in METHODS:
            return method, METHODS[method]
        if method in _MATLAB_NAMES:
            hint = f" MATLAB's {method} is closest to method={_MATLAB_NAMES[method]!r}."
        else:
            close = [m for m in METHODS if m.lower() == method.lower()] or \
                difflib.get_close_matches(method, list(METHODS), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown method {method!r}.{hint} Valid methods: "
                         f"{', '.join(METHODS)} (or a scipy.integrate.OdeSolver subclass).")
    if inspect.isclass(method) and issubclass(method, integrate.OdeSolver):
        return method.__name__, method
    if isinstance(method, FixedStepMethod):
        return method.name, method
    raise TypeError(f"method must be a name ({', '.join(METHODS)}) or a "
                    f"scipy.integrate.OdeSolver subclass, got {method!r}.")


# --- the problem: system, parameters, inputs ---------------------------------------------------
@dataclass
class _Problem:
    base: object                 # (t, x) -> dx, no checks
    dim: int
    nq: int | None               # None for a plain rhs(t, x)
    name: str
    state_names: list
    numeric: object = None
    p: np.ndarray | None = None
    r: np.ndarray | None = None  # constant inputs
    r_fun: object = None         # or r(t, x)
    n_inputs: int = 0
    direct: tuple | None = None  # (rhs, r, p): lets the monitor call rhs(t, x, r, p) itself

    def monitor(self):
        return _Monitor(self.base, self.dim, self.direct)


def _numeric_of(system):
    """``(NumericModel or None, name)`` of what was passed as ``system``."""
    from .eom import EOM
    from .models.base import Model
    if isinstance(system, (Model, EOM)):
        eom = system.eom if isinstance(system, Model) else system
        if eom.constrained:          # closed loops, rolling: the multiplier form, stabilized
            if getattr(system, "_statespace", None) is None:
                from .statespace import statespace
                system._statespace = statespace(system)
            return system._statespace, (system.name or "the model")
        from . import codegen
        return codegen.numeric(system), (system.name or "the model")
    if hasattr(system, "rhs") and hasattr(system, "n"):
        eom = getattr(system, "eom", None)
        return system, (getattr(eom, "name", "") or "the model")
    if callable(system):
        return None, getattr(system, "__name__", "rhs")
    raise TypeError(f"system must be a course_lib Model, a NumericModel from "
                    f"cl.codegen.numeric(model), or a function rhs(t, x); got "
                    f"{type(system).__name__}.")


def _state_names(f, dim):
    if getattr(f, "state_names", None):
        return list(f.state_names)
    eom = getattr(f, "eom", None)
    if eom is not None:
        from .symbols import to_plain
        return [str(to_plain(s)) for s in list(eom.q) + list(eom.u)]
    nq = getattr(f, "nq", f.n)
    return [f"q{i + 1}" for i in range(nq)] + [f"u{i + 1}" for i in range(dim - nq)]


def _vector(value, what):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be a sequence of numbers, got {value!r}.") from None
    return np.atleast_1d(arr)


def _check_x0(x0, dim, names, name):
    arr = _vector(x0, "x0")
    if arr.ndim != 1 or arr.size != dim:
        order = f"[{', '.join(names)}]" if names else "the order of the state"
        half = f"2n = {dim} values in the order [q..., u...] = {order}" if names else \
            f"{dim} values"
        raise ValueError(f"x0 has shape {arr.shape} ({arr.size} values) but {name} has a state "
                         f"of length {dim}: give {half}.")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        label = names[bad[0]] if names else f"x0[{bad[0]}]"
        raise ValueError(f"x0 must be finite, but {label} = {arr[bad[0]]}: give a finite initial "
                         "state.")
    return arr


def _check_params(f, p, name):
    if p is None:
        return np.asarray(f.params(), dtype=float)
    if isinstance(p, Mapping):
        return np.asarray(f.params(p), dtype=float)
    arr = _vector(p, "p")
    names = list(f.parameter_names)
    if arr.ndim != 1 or arr.size != len(names):
        raise ValueError(f"p has {arr.size} values but {name} has {len(names)} parameters "
                         f"({', '.join(names)}, in this order); give a vector of that length or "
                         "a mapping {name: value} (missing names keep their defaults).")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"parameter {names[bad[0]]} = {arr[bad[0]]} is not finite.")
    return arr


def _check_inputs(f, inputs, name, t0, x0):
    names = list(getattr(f, "input_names", []))
    k = len(names)
    if inputs is None:
        return np.zeros(k), None
    if callable(inputs):
        probe = _vector(inputs(t0, x0), "inputs(t, x)")
        if probe.shape != (k,):
            raise ValueError(f"inputs(t, x) returned {probe.size} values at t = {t0:g} but "
                             f"{name} has {k} inputs ({', '.join(names) or 'none'}).")
        return None, inputs
    arr = _vector(inputs, "inputs")
    if k == 0 and arr.size:
        raise ValueError(f"{name} has no inputs, so inputs must be None (build the model with "
                         "an actuator, e.g. torque=True, to drive it).")
    if arr.shape != (k,):
        raise ValueError(f"inputs has {arr.size} values but {name} has {k} inputs "
                         f"({', '.join(names)}); give a vector of that length or a function "
                         "r(t, x).")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"inputs = {arr.tolist()} is not finite.")
    return arr, None


def _problem(system, x0, t0, p, inputs):
    f, name = _numeric_of(system)
    if f is None:
        if p is not None or inputs is not None:
            raise TypeError("p and inputs are for models; a plain rhs(t, x) takes neither (bind "
                            "parameters with a closure or functools.partial).")
        arr = _vector(x0, "x0")
        if arr.ndim != 1:
            raise ValueError(f"x0 must be a 1-D state vector, got shape {arr.shape}.")
        _check_x0(arr, arr.size, None, name)

        def base(t, x, _rhs=system, _asarray=np.asarray):
            return _asarray(_rhs(t, x), dtype=float)
        return _Problem(base, arr.size, None, name, [f"x[{i}]" for i in range(arr.size)]), arr
    nq = getattr(f, "nq", f.n)
    dim = nq + f.n
    names = _state_names(f, dim)
    x0 = _check_x0(x0, dim, names, name)
    pv = _check_params(f, p, name)
    r, r_fun = _check_inputs(f, inputs, name, t0, x0)
    rhs = f.rhs
    if r_fun is None:
        def base(t, x):
            return rhs(t, x, r, pv)
    else:
        def base(t, x, _vec=np.atleast_1d):
            return rhs(t, x, _vec(r_fun(t, x)), pv)
    k = len(getattr(f, "input_names", []))
    direct = (rhs, r, pv) if r_fun is None else None
    return _Problem(base, dim, nq, name, names, f, pv, r, r_fun, k, direct), x0


# --- failures ----------------------------------------------------------------------------------
class _Abort(Exception):
    """Internal: stop the integration now (too many troubles, or a fixed step gone bad)."""


class _Monitor:
    """Wraps the right-hand side: numerical trouble becomes NaN (so that an adaptive solver
    rejects the trial step and retries a smaller one) and is remembered for the diagnosis."""

    # math.sin(inf) -> ValueError("math domain error"), 1e200**2 -> OverflowError, a singular
    # mass matrix -> LinAlgError (codegen.SingularMassMatrixError)
    TROUBLE = (ArithmeticError, np.linalg.LinAlgError, ValueError)

    def __init__(self, base, dim, direct=None):
        self.count = 0
        self.last = None          # (t, x, exception or None)
        self.dim = dim
        isfinite, total = math.isfinite, sum
        all_finite = np.isfinite
        trouble = self.trouble
        kinds = self.TROUBLE
        # the hot path: one call of the generated rhs and one sum of Python floats (inf or NaN
        # whenever an entry is; cheaper than any NumPy call on a short vector; the exact test
        # only runs then)
        if direct is not None:
            rhs, r, p = direct

            def fun(t, x):
                try:
                    d = rhs(t, x, r, p)
                except kinds as exc:
                    return trouble(t, x, exc)
                if not isfinite(total(d.tolist())) and not all_finite(d).all():
                    return trouble(t, x, None)
                return d
        else:
            def fun(t, x):
                try:
                    d = base(t, x)
                except kinds as exc:
                    return trouble(t, x, exc)
                if not isfinite(total(d.tolist())) and not all_finite(d).all():
                    return trouble(t, x, None)
                return d
        self.fun = fun

    def trouble(self, t, x, exc):
        if exc is not None and not _is_trouble(exc):
            raise exc                     # a genuine error in the user's code: let it through
        self.count += 1
        x = np.array(x, dtype=float)
        # keep the last trouble met at a finite state: later stages of a step only carry its NaN
        if self.last is None or np.all(np.isfinite(x)):
            self.last = (float(t), x, exc)
        if self.count > _MAX_TROUBLES:
            raise _Abort()
        return np.full(self.dim, np.nan)


def _is_trouble(exc):
    """Numerical trouble (as opposed to a bug in the user's code)."""
    if isinstance(exc, (ArithmeticError, np.linalg.LinAlgError)):
        return True
    return isinstance(exc, ValueError) and "math domain error" in str(exc)


def _fmt_state(prob, x):
    if x is None:
        return ""
    items = [f"{n} = {v:.6g}" for n, v in zip(prob.state_names, x, strict=True)]
    if len(items) > 8:
        items = items[:8] + ["..."]
    return ", ".join(items)


def _mass_condition(prob, x):
    """Condition number of M at x (inf when singular or not computable); None without M."""
    f = prob.numeric
    if f is None or x is None or not np.all(np.isfinite(x)) or not hasattr(f, "mass_matrix"):
        return None
    try:
        with np.errstate(all="ignore"):
            M = np.asarray(f.mass_matrix(x, prob.p), dtype=float)
            s = np.linalg.svd(M, compute_uv=False)
    except Exception:             # the diagnosis must not fail in turn
        return math.inf
    if not np.all(np.isfinite(s)) or s[-1] <= 0.0:
        return math.inf
    return float(s[0] / s[-1])


def _error(prob, method_name, *, time, state, exc=None, stalled=None):
    """The :class:`SimulationError` for a failure at ``time``, its cause diagnosed."""
    head = f"simulation of {prob.name} with {method_name} stopped at t = {time:.10g} s"
    at = f" at {_fmt_state(prob, state)}" if state is not None else ""
    if getattr(exc, "cause", None) == SINGULAR_CONSTRAINTS:
        return SimulationError(f"{head}: {exc}", time=time, cause=SINGULAR_CONSTRAINTS,
                               state=state)
    cond = _mass_condition(prob, state)
    if isinstance(exc, np.linalg.LinAlgError) or (cond is not None and cond > _COND_LIMIT):
        cnum = f" (condition number {cond:.3g})" if cond is not None else ""
        why = f"; {exc}" if exc is not None else (
            ". Check the parameters (a mass or an inertia of zero makes M singular) and whether "
            "the mechanism passes a singular configuration.")
        msg = f"{head}: singular mass matrix{cnum}{at}{why}"
        return SimulationError(msg, time=time, cause=SINGULAR, state=state)
    big = float(np.max(np.abs(state))) if state is not None and np.all(np.isfinite(state)) \
        else 0.0
    grows = (f" The state is huge (max |x| = {big:.3g}): the solution probably blows up in "
             "finite time." if big > 1e6 else "")
    if stalled is not None:
        stiff = "" if method_name in ("Radau", "BDF", "LSODA") else \
            "; if the system is stiff, try method='Radau' or 'BDF'"
        msg = (f"{head}: the step size collapsed ({stalled}){at}.{grows} Check the model and "
               f"the initial state{stiff}.")
        return SimulationError(msg, time=time, cause=COLLAPSE, state=state)
    why = f"the right-hand side raised {type(exc).__name__}: {exc}" if exc is not None else \
        "the derivative is inf or NaN"
    fixed = isinstance(METHODS.get(method_name), FixedStepMethod)
    step = "; or the step dt is too large for this system (numerical instability): try a " \
        "smaller dt" if fixed else ""
    msg = (f"{head}: non-finite state ({why}){at}.{grows} The system blows up or divides by "
           f"zero there: check the parameters and the initial state{step}.")
    return SimulationError(msg, time=time, cause=NONFINITE, state=state)


def _from_monitor(prob, method_name, mon, fallback_time, fallback_state):
    if mon.last is not None:
        t, x, exc = mon.last
        return _error(prob, method_name, time=t, state=x, exc=exc)
    return _error(prob, method_name, time=fallback_time, state=fallback_state)


# --- integration ----------------------------------------------------------------------------------
def _check_dt(dt, fixed, method_name, t0, t1):
    if not fixed:
        if dt is not None:
            raise ValueError(f"dt is the step of the fixed-step methods (ode3, ode4, ode5); "
                             f"{method_name} chooses its own steps: drop dt, or use t_eval for "
                             "the sample times and max_step to bound the step.")
        return None
    if dt is None:
        raise ValueError(f"the fixed-step method {method_name} needs a step: pass dt=... (s), "
                         "e.g. dt=1e-3.")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise TypeError(f"dt must be a number of seconds, got {dt!r}.") from None
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite step in seconds, got {dt}.")
    if dt > t1 - t0:
        raise ValueError(f"dt = {dt:g} s is longer than the interval t_span = ({t0:g}, {t1:g}); "
                         "choose dt much smaller than t_end - t0.")
    if (t1 - t0) / dt > _MAX_FIXED_STEPS:
        raise ValueError(f"dt = {dt:g} s would take {(t1 - t0) / dt:.3g} steps over "
                         f"({t0:g}, {t1:g}), more than {_MAX_FIXED_STEPS:.0e}: choose a larger dt.")
    return dt


def _fixed_grid(t0, t1, dt, t_eval):
    """Step times (t0 + k dt, shortened to land on t_eval and t1) and which of them are samples."""
    k = int(math.floor((t1 - t0) / dt + 1e-9))
    grid = t0 + dt * np.arange(k + 1)
    tol = 1e-9 * dt
    if t1 - grid[-1] > tol:
        grid = np.append(grid, t1)
    else:
        grid[-1] = t1
    if t_eval is None:
        return grid, np.ones(grid.size, dtype=bool)
    # grid points within tol of a sample are replaced by the sample (no vanishing steps)
    idx = np.clip(np.searchsorted(t_eval, grid), 1, t_eval.size) - 1
    near = np.minimum(np.abs(grid - t_eval[idx]),
                      np.abs(grid - t_eval[np.minimum(idx + 1, t_eval.size - 1)]))
    keep = (near > tol) | (grid == t0)
    times = np.union1d(grid[keep], t_eval)
    return times, np.isin(times, t_eval)


def _integrate_fixed(prob, tab, x0, t0, t1, dt, t_eval, events=None, project=None):
    times, is_out = _fixed_grid(t0, t1, dt, t_eval)
    watch = None if events is None else FixedStepEvents(events, t0, x0)
    status = 0
    mon = prob.monitor()
    fun = mon.fun
    s = len(tab.c)
    c = tab.c.tolist()
    K = np.empty((s, prob.dim))
    X = np.empty((int(is_out.sum()), prob.dim))
    j = 0
    if is_out[0]:
        X[0] = x0
        j = 1
    x = x0
    isfinite = math.isfinite
    steps = times.tolist()
    h_scaled = None
    for i in range(len(steps) - 1):
        t = steps[i]
        h = steps[i + 1] - t
        if h != h_scaled:         # the tableau times h, once per distinct step length
            h_scaled = h
            hA = [h * tab.A[m, :m] for m in range(s)]
            hb = h * tab.b
            hc = [h * cm for cm in c]
        K[0] = fun(t, x)
        for m in range(1, s):
            K[m] = fun(t + hc[m], x + hA[m] @ K[:m])
        x_prev, x = x, x + hb @ K
        if not isfinite(sum(x.tolist())) and not np.all(np.isfinite(x)):
            if mon.last is not None:      # a stage of this step had inf/NaN or raised
                raise _from_monitor(prob, tab.name, mon, t, None)
            raise _error(prob, tab.name, time=steps[i + 1], state=None)
        if project is not None:
            x = project(steps[i + 1], x)
        if is_out[i + 1]:
            X[j] = x
            j += 1
        if watch is not None and watch.step(t, x_prev, steps[i + 1], x):
            status, steps = 1, steps[:i + 2]
            break
    nfev = s * (len(steps) - 1)
    t_out = times[:len(steps)][is_out[:len(steps)]]
    msg = f"{tab.name}: {len(steps) - 1} steps of dt = {dt:g} s ({tab.description})."
    if status == 1:
        msg += " A termination event occurred."
    t_ev, x_ev = (None, None) if watch is None else (watch.times(), watch.states())
    return Run(t_out, X[:j], nfev, msg, status, t_ev, x_ev)


def _integrate_adaptive(prob, name, solver, x0, t0, t1, t_eval, rtol, atol, max_step,
                        events=None):
    def run(t_eval):
        mon = prob.monitor()
        try:
            sol = integrate.solve_ivp(mon.fun, (t0, t1), x0, method=solver, t_eval=t_eval,
                                      rtol=rtol, atol=atol, max_step=max_step, events=events)
        except _Abort:
            raise _from_monitor(prob, name, mon, t0, x0) from None
        except ValueError as exc:
            # implicit methods refuse a Jacobian with NaN in it (scipy.linalg: "array must not
            # contain infs or NaNs"): the trouble we turned into NaN is the real cause
            if mon.last is None or "infs or NaNs" not in str(exc):
                raise
            raise _from_monitor(prob, name, mon, t0, x0) from exc
        return sol, mon

    sol, mon = run(t_eval)
    if sol.status == -1:
        if t_eval is not None:          # the steps do not depend on t_eval: rerun to find the stall
            sol, mon = run(None)
        t_stop, x_stop = float(sol.t[-1]), sol.y[:, -1]
        if mon.last is not None and mon.last[0] >= t_stop:
            raise _from_monitor(prob, name, mon, t_stop, x_stop)
        raise _error(prob, name, time=t_stop, state=x_stop, stalled=sol.message)
    if not np.all(np.isfinite(sol.y)):     # LSODA may carry a NaN to the end and "succeed"
        k = int(np.flatnonzero(~np.all(np.isfinite(sol.y), axis=0))[0])
        raise _from_monitor(prob, name, mon, float(sol.t[k]), None)
    t_ev = None if events is None else [np.asarray(te, dtype=float) for te in sol.t_events]
    x_ev = None if events is None else [np.asarray(ye, dtype=float) for ye in sol.y_events]
    return Run(sol.t, sol.y.T.copy(), int(sol.nfev), sol.message, int(sol.status), t_ev, x_ev)


def _samples(prob, t, X, outputs):
    """Inputs, energies and outputs at every sample."""
    f, N = prob.numeric, t.size
    if prob.r_fun is None:
        R = np.tile(prob.r, (N, 1))
    else:
        R = np.array([np.atleast_1d(prob.r_fun(ti, xi)) for ti, xi in zip(t, X, strict=True)],
                     dtype=float).reshape(N, prob.n_inputs)
    energy = getattr(f, "energy", None)
    T = V = None
    if energy is not None:
        TV = np.array([energy(xi, prob.p) for xi in X], dtype=float).reshape(N, 2)
        T, V = TV[:, 0].copy(), TV[:, 1].copy()
    out = {}
    names = list(getattr(f, "output_names", []))
    if outputs and names:
        vals = [f.outputs(ti, xi, ri, prob.p) for ti, xi, ri in zip(t, X, R, strict=True)]
        out = {n: np.array([v[n] for v in vals], dtype=float) for n in names}
    return R, T, V, out


def simulate(system, x0, t_span, *, method="RK45", p=None, inputs=None, t_eval=None, rtol=1e-8,
             atol=1e-10, dt=None, max_step=np.inf, outputs=True, events=None,
             compiled=None) -> SimulationResult:
    """Integrate a model (or any ODE ``x' = rhs(t, x)``) from ``x0`` over ``t_span``.

    Parameters
    ----------
    system : Model, EOM, NumericModel or callable
        A catalogue model such as ``cl.double_pendulum()`` (compiled once by
        :func:`course_lib.codegen.numeric`), a :class:`~course_lib.codegen.NumericModel`, or a
        plain right-hand side ``rhs(t, x) -> array`` of any ODE (then there are no energies,
        outputs, parameters or inputs).
    x0 : array_like, shape (nq + n,)
        Initial state ``[q..., u...]`` (for the pendulums ``[theta1, theta2, theta1_dot,
        theta2_dot]``).
    t_span : (float, float)
        ``(t0, t_end)`` in s, ``t_end > t0``.
    method : str or scipy.integrate.OdeSolver subclass, optional
        A name from :data:`METHODS`: ``"RK45"`` (default), ``"RK23"``, ``"DOP853"``,
        ``"Radau"``, ``"BDF"``, ``"LSODA"`` (adaptive, :func:`scipy.integrate.solve_ivp`) or the
        fixed-step ``"ode3"``, ``"ode4"``, ``"ode5"`` (Simulink's names; need ``dt``).
    p : None, mapping or array_like, optional
        Parameters: None for the defaults, ``{"m1": 2.0}`` to change some (unknown names raise
        with the list of valid ones), or the full vector in the model's canonical order.
    inputs : None, array_like or callable, optional
        Inputs ``r`` (e.g. joint torques): None for zero, a constant vector of length
        ``n_inputs``, or a function ``r(t, x)``.
    t_eval : array_like, optional
        Sample times within ``t_span``, strictly increasing. Default: every solver step.
    rtol, atol : float, optional
        Relative and absolute error tolerances of the adaptive methods.
    dt : float, optional
        Step (s) of the fixed-step methods, required by them and refused by the others. Steps
        are shortened where needed to land exactly on ``t_eval`` and ``t_end``.
    max_step : float, optional
        Largest step of the adaptive methods.
    outputs : bool, optional
        Evaluate the model's declared outputs at every sample (default True).
    events : callable or list of callables, optional
        ``event(t, x) -> float``, forwarded to :func:`scipy.integrate.solve_ivp` (attributes
        ``terminal`` and ``direction`` as there); the crossings are in
        :attr:`SimulationResult.t_events` and ``x_events``. The fixed-step methods locate a
        crossing by linear interpolation within the step and stop after the step of the first
        terminal one.

    compiled : None, bool, optional
        ``RK45`` and ``RK23`` of a system whose right-hand side is compiled C (a model of
        ``codegen.COMPILED_MIN_N`` speeds or more, a constrained model's saddle-point solve) run
        as one compiled C loop (:mod:`course_lib.codegen.adaptive`: SciPy's algorithm step for
        step, the same samples and ``nfev`` to round-off) unless the run needs what only
        solve_ivp does (events, inputs that are a function ``r(t, x)``); then solve_ivp runs it
        and :attr:`SimulationResult.engine_note` says why. None (default): so. False: always
        solve_ivp. True: the compiled loop or a ValueError saying why not. A run the compiled
        loop cannot finish is run again by solve_ivp, which diagnoses the failure.

    A :class:`~course_lib.statespace.StateSpace` (or a constrained model, which goes through
    :func:`course_lib.statespace.statespace`) with ``stabilization="projection"`` is projected
    onto its constraint manifold at the start, after every fixed step, and between segments of
    at most ``projection_interval`` s of an adaptive run.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        The integration could not reach ``t_end``: a non-finite state, a singular mass matrix
        or the collapse of the step size; the error names the time and the cause.
    ValueError, TypeError
        Bad arguments (wrong length of ``x0``, non-finite ``x0``, ``t_span`` not increasing,
        unknown method, missing or bad ``dt``, ...), each with what to do.
    KeyError
        An unknown parameter name in ``p``.

    Examples
    --------
    The compound pendulum released from 0.1 rad, sampled ten times; its energy is conserved:

    >>> import numpy as np
    >>> import course_lib as cl
    >>> from course_lib.simulate import simulate
    >>> res = simulate(cl.single_pendulum(), [0.1, 0.0], (0.0, 2.0), t_eval=np.linspace(0, 2, 10))
    >>> res.q.shape, res.u.shape, sorted(res.outputs)
    ((10, 1), (10, 1), ['R_x', 'R_y', 'v_tip'])
    >>> bool(np.ptp(res.energy) < 1e-8 * abs(res.energy[0]))
    True

    Any ODE, here ``x' = -x`` with the classic Runge-Kutta method at a fixed step:

    >>> res = simulate(lambda t, x: -x, [1.0], (0.0, 1.0), method="ode4", dt=0.1)
    >>> res.t.size, bool(abs(res.x[-1, 0] - np.exp(-1.0)) < 1e-6)
    (11, True)

    A failure names its time and cause (here x = 1/(1 - t), which blows up at t = 1):

    >>> from course_lib.simulate import SimulationError
    >>> try:
    ...     simulate(lambda t, x: x**2, [1.0], (0.0, 2.0))
    ... except SimulationError as err:
    ...     print(err.cause, "at t =", round(err.time, 6))
    step-size collapse at t = 1.0
    """
    name, tab = _resolve_method(method)
    t0, t1 = _check_span(t_span)
    prob, x0 = _problem(system, x0, t0, p, inputs)
    t_eval = _check_t_eval(t_eval, t0, t1)
    fixed = isinstance(tab, FixedStepMethod)
    dt = _check_dt(dt, fixed, name, t0, t1)

    # one evaluation at the start: a wrong shape or a singular start fails here, clearly
    with np.errstate(all="ignore"):
        try:
            d0 = prob.base(t0, x0)
        except _Monitor.TROUBLE as exc:
            if not _is_trouble(exc):
                raise
            raise _error(prob, name, time=t0, state=x0, exc=exc) from exc
    if np.shape(d0) != (prob.dim,):
        raise ValueError(f"the right-hand side of {prob.name} returned shape {np.shape(d0)} for "
                         f"a state of length {prob.dim}; it must return one derivative per "
                         "state entry.")
    if not np.all(np.isfinite(d0)):
        raise _error(prob, name, time=t0, state=x0)
    if not isinstance(d0, np.ndarray):           # e.g. a stub returning lists
        prob.base = lambda t, x, _base=prob.base: np.asarray(_base(t, x), dtype=float)
        prob.direct = None
    if events is not None:
        event_list(events)
    project = _projection(prob)
    if project is not None:
        x0 = project(t0, x0)

    stepper, note = _compiled_loop(prob, name, fixed, events, compiled)
    start = _time.process_time()
    with np.errstate(all="ignore"):
        run = None
        if stepper is not None:
            run, note = _try_compiled(stepper, prob, project, x0, t0, t1, t_eval, rtol, atol,
                                      max_step)
        if run is not None:
            pass
        elif fixed:
            run = _integrate_fixed(prob, tab, x0, t0, t1, dt, t_eval, events, project)
        elif project is not None:
            def segment(x, a, b):
                return _integrate_adaptive(prob, name, tab, x, a, b, None, rtol, atol, max_step,
                                           events)
            run = integrate_projected(segment, x0, t0, t1, t_eval, events, project,
                                      prob.numeric.projection_interval)
        else:
            run = _integrate_adaptive(prob, name, tab, x0, t0, t1, t_eval, rtol, atol, max_step,
                                      events)
    cpu = _time.process_time() - start
    t, X = run.t, run.x
    engine = "fixed-step" if fixed else ("compiled" if stepper is not None and not note else
                                          "solve_ivp")
    common = dict(state_names=tuple(prob.state_names), method=name, nfev=run.nfev,
                  cpu_time=cpu, success=run.status >= 0, message=run.message,
                  status=run.status, t_events=run.t_events, x_events=run.x_events,
                  engine=engine, engine_note=note)
    if prob.numeric is None:
        return SimulationResult(t=t, x=X, q=None, u=None, kinetic=None, potential=None,
                                energy=None, outputs={}, r=None, p=None, **common)
    R, T, V, out = _samples(prob, t, X, outputs)
    return SimulationResult(t=t, x=X, q=X[:, :prob.nq], u=X[:, prob.nq:], kinetic=T,
                            potential=V, energy=None if T is None else T + V, outputs=out, r=R,
                            p=prob.p, **common)


#: solve_ivp's message for a run that reached t_end (the compiled loop's run says the same).
_REACHED = "The solver successfully reached the end of the integration interval."


def _compiled_loop(prob, name, fixed, events, compiled):
    """``(stepper or None, note)``: the compiled RK45/RK23 loop when the run allows it, else
    why not (said only when the system's right-hand side is compiled C)."""
    if compiled not in (None, True, False):
        raise TypeError(f"compiled must be None, True or False, got {compiled!r}.")
    if compiled is False:
        return None, ""
    f = prob.numeric
    if fixed:
        why = f"{name} is a fixed-step method (the compiled fixed-step loop is " \
            "course_lib.solvers.compiled_stepper)"
    elif f is None:
        why = "a plain rhs(t, x) has no compiled right-hand side"
    else:
        from .codegen.adaptive import unsupported
        why = unsupported(f, name)
    if why is None and events is not None:
        why = "events are located by solve_ivp; the compiled loop has none"
    if why is None and prob.r_fun is not None:
        why = "inputs is a function r(t, x), which the compiled loop cannot call"
    if why is None and prob.direct is None:
        why = "the right-hand side is not the system's own"
    if why is None:
        from .codegen.adaptive import adaptive_stepper
        return adaptive_stepper(f, name), ""
    if compiled:
        raise ValueError(f"compiled=True, but the compiled loop cannot run {prob.name}: {why}. "
                         "Leave compiled=None to let solve_ivp run it.")
    worth_saying = not fixed and getattr(f, "backend", None) == "c"
    return None, (f"solve_ivp ran it: {why}" if worth_saying else "")


def _try_compiled(stepper, prob, project, x0, t0, t1, t_eval, rtol, atol, max_step):
    """``(Run, "")`` of the compiled loop, or ``(None, why)`` when it stopped (solve_ivp then
    runs it again and diagnoses)."""
    try:
        if project is None:
            return _run_compiled(stepper, prob, x0, t0, t1, t_eval, rtol, atol, max_step), ""

        def piece(x, a, b):
            return _run_compiled(stepper, prob, x, a, b, None, rtol, atol, max_step)
        return integrate_projected(piece, x0, t0, t1, t_eval, None, project,
                                   prob.numeric.projection_interval), ""
    except (SimulationError, ValueError) as exc:
        return None, f"the compiled loop stopped ({exc}); solve_ivp ran it again"


def _run_compiled(stepper, prob, x0, t0, t1, t_eval, rtol, atol, max_step):
    """One run of the compiled loop as a :class:`~course_lib.stepping.Run` (rows grown as
    needed when every step is a sample)."""
    from .codegen.adaptive import CAPACITY
    rows = 1024
    while True:
        try:
            out = stepper.run(x0, (t0, t1), rtol=rtol, atol=atol, t_eval=t_eval,
                              inputs=prob.r if prob.n_inputs else None, p=prob.p,
                              max_step=max_step, max_steps=rows)
            break
        except SimulationError as err:
            if err.cause != CAPACITY or t_eval is not None:
                raise
            rows *= 8
    if not np.all(np.isfinite(out.x)):
        raise SimulationError("the compiled loop reached a non-finite state", time=t1,
                              cause=NONFINITE)
    return Run(out.t, out.x, out.nfev, _REACHED, 0)


def _projection(prob):
    """``project(t, x)`` when the system asks for projection onto its constraints, else None."""
    f = prob.numeric
    if f is None or getattr(f, "stabilization", None) != "projection":
        return None
    return lambda t, x, _f=f, _p=prob.p: _f.project(t, x, _p)
