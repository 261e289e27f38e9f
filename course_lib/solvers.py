"""Solver choice for long runs: a compiled fixed-step loop and a side-by-side comparison.

* :func:`compiled_stepper` -- the right-hand side generated as C through
  :mod:`course_lib.codegen`'s emitter, with the fixed-step Runge-Kutta loop of one of
  :data:`course_lib.simulate.METHODS`' tableaux (``ode3``, ``ode4``, ``ode5``) written around it
  in C and called once from Python through ctypes: the whole run is one call, so ten million
  steps take seconds, not hours. The loop is written here because no well-kept library offers a
  fixed-step explicit Runge-Kutta loop over a generated C function (SciPy's classes adapt the
  step and call back into Python at every stage).
* :func:`compare_solvers` -- one model run by several methods (fixed-step ``ode3/4/5`` at a
  step, adaptive ``RK45``, ``RK23``, ``LSODA``, ``BDF``...) over one horizon, each against a
  tight reference, tabulated with its CPU time as the seed paper's table does
  (:class:`SolverComparison`, with :meth:`~SolverComparison.table` and
  :meth:`~SolverComparison.plot`). ``"RK45 (compiled)"`` and ``"RK23 (compiled)"`` are SciPy's
  RK45 and RK23 step for step as one C loop (:mod:`course_lib.codegen.adaptive`).

What this module does not do: the Python integration itself (:func:`course_lib.simulate`).
"""
from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

import numpy as np

from .codegen.compiled import CompiledLoop
from .roundoff import below

__all__ = ["compiled_stepper", "CompiledStepper", "CompiledRun", "compare_solvers",
           "SolverComparison", "SolverRow", "FIXED", "ADAPTIVE", "COMPILED_ADAPTIVE"]

FIXED = ("ode3", "ode4", "ode5")
ADAPTIVE = ("RK45", "RK23", "DOP853", "LSODA", "BDF", "Radau")
COMPILED_ADAPTIVE = {"RK45 (compiled)": "RK45", "RK23 (compiled)": "RK23"}
# Relative errors below this are round-off (of the run and of its reference) and differ between
# machines: SolverComparison.table prints them as "below 1e-11" (course_lib.roundoff).
_ERROR_FLOOR = 1e-11


def _c_double(v):
    return repr(float(v))


def _loop_source(tab, nx, rhs_symbol):
    s = len(tab.c)
    lines = [f"static const double RK_C[{s}] = {{{', '.join(map(_c_double, tab.c))}}};",
             f"static const double RK_B[{s}] = {{{', '.join(map(_c_double, tab.b))}}};",
             f"static const double RK_A[{s}][{s}] = {{"]
    lines += ["    {" + ", ".join(_c_double(a) for a in row) + "}," for row in tab.A]
    lines += ["};", f"""
/* nsteps fixed steps of h from (t0, x0); the state every `every` steps into out (row 0: x0).
   Returns 0, or the 1-based number of the step whose stage or result failed. */
long course_run(double t0, double h, long nsteps, long every, const double *x0,
                const double *r, const double *p, double *out)
{{
    double x[{nx}], xs[{nx}], k[{s}][{nx}];
    long i, j = 1;
    int n, m, st;
    for (n = 0; n < {nx}; ++n) {{ x[n] = x0[n]; out[n] = x0[n]; }}
    for (i = 0; i < nsteps; ++i) {{
        double t = t0 + (double)i * h;
        double t_next = t0 + (double)(i + 1) * h;
        double hh = t_next - t;
        for (st = 0; st < {s}; ++st) {{
            for (n = 0; n < {nx}; ++n) {{
                double acc = 0.0;
                for (m = 0; m < st; ++m) acc += (hh * RK_A[st][m]) * k[m][n];
                xs[n] = x[n] + acc;
            }}
            if ({rhs_symbol}(t + hh * RK_C[st], xs, r, p, k[st])) return i + 1;
        }}
        for (n = 0; n < {nx}; ++n) {{
            double acc = 0.0;
            for (st = 0; st < {s}; ++st) acc += (hh * RK_B[st]) * k[st][n];
            x[n] += acc;
            if (!isfinite(x[n])) return i + 1;
        }}
        if ((i + 1) % every == 0) {{
            for (n = 0; n < {nx}; ++n) out[j * {nx} + n] = x[n];
            ++j;
        }}
    }}
    return 0;
}}
"""]
    return "\n".join(lines)


@dataclass(frozen=True)
class CompiledRun:
    """The samples of one compiled fixed-step run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
    x : numpy.ndarray, shape (N, nx)
    steps : int
    cpu_time : float
        Process CPU time of the C call (s).
    method : str
    """

    t: np.ndarray
    x: np.ndarray
    steps: int
    cpu_time: float
    method: str


class CompiledStepper(CompiledLoop):
    """A fixed-step Runge-Kutta loop compiled together with a model's right-hand side.

    Attributes as :class:`course_lib.codegen.compiled.CompiledLoop`'s.
    """

    def __init__(self, numeric, tab, source):
        super().__init__(numeric, tab.name, source, "course_run", ctypes.c_long,
                         [ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long] +
                         [ctypes.c_void_p] * 4)

    def run(self, x0, t_span, *, dt, every=1, inputs=None, p=None) -> CompiledRun:
        """Integrate from ``t_span[0]`` with step ``dt`` to ``t_span[1]`` (a whole number of
        steps), keeping every ``every``-th state.

        Raises ``ValueError`` for a state of the wrong length, a span that is not a whole
        number of steps, or constant inputs of the wrong length; ``course_lib.SimulationError``
        when a step gives a non-finite state.
        """
        from .simulate import SimulationError
        f = self.numeric
        x0 = f.check_state(x0, "x0")
        t0, t1 = (float(v) for v in t_span)
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}.")
        nsteps = int(round((t1 - t0) / dt))
        if nsteps < 1 or abs(nsteps * dt - (t1 - t0)) > 1e-9 * max(1.0, abs(t1 - t0)):
            raise ValueError(f"t_span = ({t0:g}, {t1:g}) is not a whole number of steps of "
                             f"dt = {dt:g} s: choose dt dividing t1 - t0.")
        every = int(every)
        if every < 1 or nsteps % every:
            raise ValueError(f"every = {every} must divide the {nsteps} steps.")
        r, pv = self._inputs_and_params(inputs, p)
        out = np.zeros((nsteps // every + 1, self.nx))
        start = time.process_time()
        status = self._fun(t0, dt, nsteps, every, x0.ctypes.data, r.ctypes.data,
                           pv.ctypes.data, out.ctypes.data)
        cpu = time.process_time() - start
        if status:
            raise SimulationError(f"{self.method} (compiled): the state became non-finite in "
                                  f"step {status}, at t = {t0 + status * dt:.6g} s; reduce dt.",
                                  time=t0 + status * dt, cause="non-finite state")
        t = t0 + dt * every * np.arange(out.shape[0])
        return CompiledRun(t=t, x=out, steps=nsteps, cpu_time=cpu, method=self.method)


def compiled_stepper(system, method="ode5") -> CompiledStepper:
    """The compiled fixed-step loop of a Model or EOM (see the module docstring).

    Parameters
    ----------
    system : Model or EOM
        What :func:`course_lib.codegen.numeric` accepts (the explicit form of a DAE:
        :meth:`course_lib.dae.Reduction.eom`).
    method : {"ode3", "ode4", "ode5"} or FixedStepMethod

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib.solvers import compiled_stepper
    >>> step = compiled_stepper(cl.single_pendulum(), "ode4")
    >>> run = step.run([0.5, 0.0], (0.0, 1.0), dt=1e-3, every=500)
    >>> ref = cl.simulate(cl.single_pendulum(), [0.5, 0.0], (0.0, 1.0), method="ode4",
    ...                   dt=1e-3, t_eval=run.t)
    >>> bool(np.allclose(run.x, ref.x, rtol=0, atol=1e-12)), run.steps
    (True, 1000)
    """
    from . import codegen
    from .simulate import METHODS, FixedStepMethod
    if isinstance(method, str):
        if method not in FIXED:
            raise ValueError(f"compiled_stepper runs the fixed-step methods {FIXED}, not "
                             f"{method!r}; adaptive methods go through cl.simulate.")
        tab = METHODS[method]
    elif isinstance(method, FixedStepMethod):
        tab = method
    else:
        raise TypeError(f"method must be one of {FIXED} or a FixedStepMethod, got {method!r}.")
    f = codegen.numeric(system, backend="c")
    source = f.c_source + "\n" + _loop_source(tab, f.nq + f.n, "course_rhs")
    return CompiledStepper(f, tab, source)


@dataclass(frozen=True)
class SolverRow:
    """One method of a :class:`SolverComparison`.

    Attributes
    ----------
    method : str
    kind : str
        ``"fixed"``, ``"fixed, compiled"``, ``"adaptive"`` or ``"adaptive, compiled"``.
    setting : str
        ``"dt = ..."`` or ``"rtol = ..."``.
    error : float
        Largest error of the compared state component over the sample times, relative to its
        largest magnitude in the reference.
    cpu_time : float
        Process CPU time of the run (s).
    nfev : int or None
        Right-hand-side evaluations.
    message : str
        Empty, or why the run failed.
    """

    method: str
    kind: str
    setting: str
    error: float
    cpu_time: float
    nfev: int | None
    message: str = ""


@dataclass(frozen=True)
class SolverComparison:
    """Error against a tight reference and CPU time per method, over one horizon.

    Attributes
    ----------
    rows : list of SolverRow
    component : str
        The state component compared (e.g. ``"phi"``).
    t_span : tuple
    reference : str
        How the reference was computed.
    t : numpy.ndarray
        Sample times of the comparison.
    reference_x : numpy.ndarray
        The reference samples of the component.
    samples : dict of str to numpy.ndarray
        Each method's samples of the component.
    """

    rows: list
    component: str
    t_span: tuple
    reference: str
    t: np.ndarray
    reference_x: np.ndarray
    samples: dict

    def table(self) -> str:
        """A Markdown table: method, kind, setting, relative error, CPU time, evaluations."""
        out = [f"| method | kind | setting | max rel. error of {self.component} | CPU (s) | "
               "rhs evaluations |", "|---|---|---|---|---|---|"]
        for r in self.rows:
            # an error at the level of round-off differs between machines: its bound is printed
            err = r.message or below(r.error, _ERROR_FLOOR, fmt=".3g")
            nf = "" if r.nfev is None else str(r.nfev)
            out.append(f"| {r.method} | {r.kind} | {r.setting} | {err} | {r.cpu_time:.3g} | {nf} |")
        return "\n".join(out)

    def plot(self, ax=None):
        """Error against CPU time, one point per method (log-log); returns the axes."""
        import matplotlib.pyplot as plt
        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        for r in self.rows:
            if not r.message and r.error > 0:
                ax.loglog(r.cpu_time, r.error, "o" if r.kind.startswith("adaptive") else "s")
                ax.annotate(r.method, (r.cpu_time, r.error), textcoords="offset points",
                            xytext=(4, 4))
        ax.set_xlabel("CPU time (s)")
        ax.set_ylabel(f"max relative error of {self.component}")
        ax.set_title(f"{self.t_span[1] - self.t_span[0]:g} s simulated; reference: {self.reference}")
        ax.grid(True, which="both", alpha=0.3)
        return ax

    def __repr__(self):
        return f"<SolverComparison of {len(self.rows)} methods>\n" + self.table()


def compare_solvers(system, x0, t_span, *, methods=("ode3", "ode4", "ode5", "RK45", "RK23",
                                                   "LSODA", "BDF"),
                    dt=1e-3, rtol=1e-6, atol=1e-9, inputs=None, p=None, component=None,
                    samples=101, compiled=True, reference_rtol=1e-12) -> SolverComparison:
    """Run one model with several methods over one horizon; error and CPU time of each.

    Parameters
    ----------
    system : Model or EOM
    x0 : array_like
        Initial state ``[q, u]``.
    t_span : (float, float)
    methods : sequence of str
        Fixed-step ``ode3/ode4/ode5`` (at ``dt``, compiled when ``compiled``), any adaptive
        method of :func:`course_lib.simulate` (at ``rtol``, ``atol``) and the compiled
        ``"RK45 (compiled)"``, ``"RK23 (compiled)"`` (:data:`COMPILED_ADAPTIVE`).
    dt, rtol, atol : float
    inputs : array_like, optional
        Constant inputs.
    p : mapping or array, optional
        Parameters (default: the model's defaults).
    component : str, optional
        The state component compared (default: the last coordinate).
    samples : int
        Number of equally spaced comparison times (``dt`` must divide their spacing).
    compiled : bool
        Fixed-step methods through :func:`compiled_stepper` (else :func:`course_lib.simulate`).
    reference_rtol : float
        ``DOP853`` at this tolerance is the reference.

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib.solvers import compare_solvers
    >>> cmp = compare_solvers(cl.single_pendulum(), [1.0, 0.0], (0.0, 2.0), dt=1e-3,
    ...                       methods=("ode3", "ode5", "RK45"), samples=5)
    >>> [r.method for r in cmp.rows], cmp.rows[1].error < cmp.rows[0].error
    (['ode3', 'ode5', 'RK45'], True)
    """
    from . import codegen
    from .simulate import METHODS, simulate
    f = codegen.numeric(system)
    names = [str(n) for n in _state_names(f)]
    if component is None:
        component = names[f.nq - 1]
    if component not in names:
        raise ValueError(f"component {component!r} is not a state of the model; its states are "
                         f"{names}.")
    k = names.index(component)
    for m in methods:
        if m not in METHODS and m not in COMPILED_ADAPTIVE:
            raise ValueError(f"unknown method {m!r}; choose from "
                             f"{list(METHODS) + list(COMPILED_ADAPTIVE)}.")
    t0, t1 = (float(v) for v in t_span)
    t_eval = np.linspace(t0, t1, int(samples))
    pv = f.params() if p is None else (f.params(p) if isinstance(p, dict) else np.asarray(p, float))
    r = None if inputs is None else np.asarray(inputs, dtype=float)
    ref = simulate(system, x0, (t0, t1), method="DOP853", p=pv, inputs=r, t_eval=t_eval,
                   rtol=reference_rtol, atol=reference_rtol * 1e-3, outputs=False)
    ref_x = ref.x[:, k]
    scale = max(float(np.max(np.abs(ref_x))), 1e-300)
    rows, got = [], {}
    for m in methods:
        fixed = m in FIXED
        try:
            if m in COMPILED_ADAPTIVE:
                from .codegen.adaptive import compiled_adaptive
                run = compiled_adaptive(system, COMPILED_ADAPTIVE[m]).run(
                    x0, (t0, t1), rtol=rtol, atol=atol, t_eval=t_eval, inputs=r, p=pv)
                xs, cpu, nfev, kind = run.x[:, k], run.cpu_time, run.nfev, "adaptive, compiled"
            elif fixed and compiled:
                spacing = (t1 - t0) / (len(t_eval) - 1)
                every = int(round(spacing / dt))
                run = compiled_stepper(system, m).run(x0, (t0, t1), dt=dt, every=every,
                                                      inputs=r, p=pv)
                xs, cpu, nfev, kind = run.x[:, k], run.cpu_time, run.steps * len(METHODS[m].c), \
                    "fixed, compiled"
            else:
                opts = dict(dt=dt) if fixed else dict(rtol=rtol, atol=atol)
                start = time.process_time()
                # compiled=False: this row is SciPy's loop ("RK45 (compiled)" is the other one)
                res = simulate(system, x0, (t0, t1), method=m, p=pv, inputs=r, t_eval=t_eval,
                               outputs=False, compiled=False, **opts)
                cpu = time.process_time() - start
                xs, nfev, kind = res.x[:, k], res.nfev, "fixed" if fixed else "adaptive"
            err = float(np.max(np.abs(xs - ref_x))) / scale
            got[m] = xs
            rows.append(SolverRow(m, kind, f"dt = {dt:g} s" if fixed else f"rtol = {rtol:g}",
                                  err, cpu, nfev))
        except Exception as exc:        # a failed method is a row of the table, not a crash
            rows.append(SolverRow(m, "fixed" if fixed else "adaptive",
                                  f"dt = {dt:g} s" if fixed else f"rtol = {rtol:g}",
                                  float("nan"), 0.0, None, f"failed: {exc}"))
    return SolverComparison(rows=rows, component=component, t_span=(t0, t1),
                            reference=f"DOP853, rtol = {reference_rtol:g}", t=t_eval,
                            reference_x=ref_x, samples=got)


def _state_names(f):
    from .symbols import to_plain
    return [to_plain(s) for s in list(f.eom.q) + list(f.eom.u)]
