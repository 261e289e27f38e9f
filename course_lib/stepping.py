"""What solve_ivp does not do for the simulations of :mod:`course_lib.simulate`: events at a fixed
step, and integration in segments with a projection onto a constraint manifold between them.

* :class:`FixedStepEvents` -- solve_ivp's ``events`` (functions ``event(t, x)`` with the
  attributes ``terminal`` and ``direction``) for the fixed-step methods ode3/ode4/ode5: a sign
  change within a step is located by linear interpolation between its ends, the accuracy the
  step has anyway.
* :func:`integrate_projected` -- projection stabilization of constrained systems
  (:meth:`course_lib.statespace.StateSpace.project`): a solve_ivp run cannot be edited mid-way
  (the implicit methods keep a history of past steps), so the run is cut into segments and each
  starts from the projected end of the previous one.

Written here because SciPy offers neither; :class:`Run` is what one integration produced.
:class:`SimulationError` and the checks of ``t_span`` and ``t_eval`` stand here, below both
integrators (:mod:`course_lib.simulate` and the compiled loop of
:mod:`course_lib.codegen.adaptive`), which raise and check alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Run", "FixedStepEvents", "event_list", "integrate_projected", "SimulationError",
           "check_span", "check_t_eval"]


class SimulationError(RuntimeError):
    """A simulation that could not be carried to the end.

    Attributes
    ----------
    time : float
        When (s) the trouble was met: the evaluation that gave a non-finite derivative or a
        singular mass matrix, or the last step reached when the step size collapsed.
    cause : str
        ``"non-finite state"`` (the state or its derivative became inf or NaN),
        ``"singular mass matrix"`` (M singular, not positive definite or with a huge condition
        number) or ``"step-size collapse"`` (the adaptive solver could not take a step: the
        solution blows up or the system is extremely stiff).
    state : numpy.ndarray or None
        The state ``x = [q, u]`` where the trouble was met, when known.

    Examples
    --------
    A compound pendulum without inertia and with its mass at the pivot has ``M = 0``:

    >>> import course_lib as cl
    >>> from course_lib.simulate import simulate, SimulationError
    >>> try:
    ...     simulate(cl.single_pendulum(), [0.1, 0.0], (0.0, 1.0), p={"I": 0.0, "a": 0.0})
    ... except SimulationError as err:
    ...     print(err.cause, "at t =", err.time)
    singular mass matrix at t = 0.0
    """

    def __init__(self, message, *, time, cause, state=None):
        super().__init__(message)
        self.time = float(time)
        self.cause = cause
        self.state = None if state is None else np.array(state, dtype=float)



def check_span(t_span):
    """``(t0, t_end)`` as floats, or a ValueError saying what is wrong with ``t_span``."""
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be a pair (t0, t_end) of numbers, got {t_span!r}.") from None
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise ValueError(f"t_span = ({t0}, {t1}) must be finite.")
    if not t1 > t0:
        raise ValueError(f"t_span = ({t0:g}, {t1:g}) is not increasing: give (t0, t_end) with "
                         "t_end > t0.")
    return t0, t1


def check_t_eval(t_eval, t0, t1):
    """``t_eval`` as a float array within ``[t0, t1]`` and increasing (None stays None), or a
    ValueError saying what is wrong."""
    if t_eval is None:
        return None
    try:
        te = np.atleast_1d(np.array(t_eval, dtype=float))
    except (TypeError, ValueError):
        raise TypeError(f"t_eval must be a sequence of numbers, got {t_eval!r}.") from None
    if te.ndim != 1 or te.size == 0:
        raise ValueError("t_eval must be a non-empty 1-D sequence of times.")
    if not np.all(np.isfinite(te)):
        raise ValueError("t_eval must be finite.")
    if te[0] < t0 or te[-1] > t1:
        raise ValueError(f"t_eval must lie within t_span = ({t0:g}, {t1:g}); it spans "
                         f"[{te.min():g}, {te.max():g}].")
    if np.any(np.diff(te) <= 0):
        raise ValueError("t_eval must be strictly increasing.")
    return te



@dataclass
class Run:
    """What one integration produced (internal)."""

    t: np.ndarray
    x: np.ndarray
    nfev: int
    message: str
    status: int = 0                 # 0: reached t_end, 1: a terminal event
    t_events: list | None = None
    x_events: list | None = None


class FixedStepEvents:
    """solve_ivp's events for the fixed-step methods: a sign change of ``event(t, x)`` within a
    step is located by linear interpolation between its ends (the accuracy of the step).

    Examples
    --------
    >>> import numpy as np
    >>> def below_one(t, x):
    ...     return x[0] - 1.0
    >>> below_one.terminal = True
    >>> watch = FixedStepEvents(below_one, 0.0, np.array([2.0]))
    >>> watch.step(0.0, np.array([2.0]), 0.1, np.array([1.5]))      # no crossing yet
    False
    >>> watch.step(0.1, np.array([1.5]), 0.2, np.array([0.5]))      # crossed: stop
    True
    >>> watch.times(), watch.states()
    ([array([0.15])], [array([[1.]])])
    """

    def __init__(self, events, t0, x0):
        self.funs = event_list(events)
        self.g = [float(e(t0, x0)) for e in self.funs]
        self._t = [[] for _ in self.funs]
        self._x = [[] for _ in self.funs]
        self.dim = np.size(x0)

    def step(self, ta, xa, tb, xb):
        stop = False
        for k, e in enumerate(self.funs):
            ga, gb = self.g[k], float(e(tb, xb))
            direction = getattr(e, "direction", 0)
            if (ga < 0 <= gb and direction >= 0) or (ga > 0 >= gb and direction <= 0):
                s = ga / (ga - gb)
                self._t[k].append(ta + s * (tb - ta))
                self._x[k].append(xa + s * (xb - xa))
                stop = stop or bool(getattr(e, "terminal", False))
            self.g[k] = gb
        return stop

    def times(self):
        return [np.array(ts, dtype=float) for ts in self._t]

    def states(self):
        return [np.array(xs, dtype=float).reshape(len(xs), self.dim) for xs in self._x]


def event_list(events):
    funs = [events] if callable(events) else list(events)
    for e in funs:
        if not callable(e):
            raise TypeError(f"events must be a function event(t, x) or a list of them (as for "
                            f"solve_ivp), got {e!r}.")
    return funs


def integrate_projected(segment, x0, t0, t1, t_eval, events, project, interval):
    """Adaptive integration with a projection onto the constraint manifold between segments.

    A solve_ivp run cannot be edited mid-way (the implicit methods keep a history), so the span
    is cut into segments no longer than ``interval`` that end on every sample of ``t_eval``;
    each segment starts from the projected end of the previous one. Without ``t_eval`` the
    samples are the (projected) segment ends. ``segment(x, a, b) -> Run`` integrates one
    segment (with the events), ``project(t, x) -> x`` projects.

    Examples
    --------
    Uniform motion on the unit circle by Euler steps, which leave the circle; projected back
    (``x / |x|``) at the end of every segment:

    >>> import numpy as np
    >>> def segment(x, a, b):
    ...     ts = np.linspace(a, b, 11)
    ...     xs = [x]
    ...     for h in np.diff(ts):
    ...         xs.append(xs[-1] + h * np.array([-xs[-1][1], xs[-1][0]]))
    ...     return Run(ts, np.array(xs), 10, "Euler")
    >>> run = integrate_projected(segment, np.array([1.0, 0.0]), 0.0, 1.0, None, None,
    ...                           lambda t, x: x / np.hypot(*x), 0.25)
    >>> run.t.tolist(), bool(np.allclose(np.hypot(run.x[:, 0], run.x[:, 1]), 1.0))
    ([0.0, 0.25, 0.5, 0.75, 1.0], True)
    """
    n_seg = max(1, int(math.ceil((t1 - t0) / interval - 1e-9)))
    bounds = np.linspace(t0, t1, n_seg + 1)
    if t_eval is not None:
        bounds = np.union1d(bounds, t_eval)
    ts, xs, nfev, status = [], [], 0, 0
    t_ev = None if events is None else [[] for _ in event_list(events)]
    x_ev = None if events is None else [[] for _ in event_list(events)]
    if t_eval is None or t_eval[0] == t0:
        ts.append(t0)
        xs.append(x0)
    x, message = x0, ""
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b - a <= 1e-12 * max(1.0, abs(b)):
            continue
        run = segment(x, a, b)
        nfev += run.nfev
        message = run.message
        if events is not None:
            for k in range(len(t_ev)):
                t_ev[k].extend(run.t_events[k].tolist())
                x_ev[k].extend(list(run.x_events[k]))
        x = project(float(run.t[-1]), run.x[-1])
        on_sample = t_eval is None or np.any(np.abs(t_eval - b) <= 1e-12 * max(1.0, abs(b)))
        if run.status == 1 or on_sample:       # a terminal event ends the run at its time
            ts.append(float(run.t[-1]))
            xs.append(x)
        if run.status == 1:
            status = 1
            break
    t_ev = None if t_ev is None else [np.array(v, dtype=float) for v in t_ev]
    x_ev = None if x_ev is None else [np.array(v, dtype=float).reshape(len(v), x0.size)
                                      for v in x_ev]
    msg = (f"{message} Projected onto the constraint manifold at {len(bounds) - 1} segment "
           "ends.")
    return Run(np.array(ts, dtype=float), np.array(xs, dtype=float).reshape(len(ts), -1), nfev,
                msg, status, t_ev, x_ev)
