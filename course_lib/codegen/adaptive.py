"""A compiled adaptive Runge-Kutta loop: SciPy's RK45 (and RK23), step for step, in C.

:func:`compiled_adaptive` writes the embedded Runge-Kutta pair of SciPy's
:class:`scipy.integrate.RK45` (Dormand-Prince 5(4)) or :class:`scipy.integrate.RK23`
(Bogacki-Shampine 3(2)) around the right-hand side that :mod:`course_lib.codegen.emit` writes
for the model (the same C as :func:`course_lib.codegen.numeric` with ``backend="c"``), builds
both into one shared library (:func:`course_lib.codegen.compiled.build`) and runs a whole
integration in one ctypes call. The tableaux (``A``, ``B``, ``C``, ``E`` and the dense-output
matrix ``P``) are read from SciPy's own classes, and the algorithm is SciPy's, transcribed: the
initial step of :func:`scipy.integrate._ivp.common.select_initial_step` (Hairer, Norsett and
Wanner, Sec. II.4), the RMS error norm of ``K^T E h / (atol + max(|y|, |y_new|) rtol)``, the step
factor ``min(10, 0.9 err^(-1/(p+1)))`` (at most 1 right after a rejection, at least 0.2 on a
rejection), the minimum step ``10 ulp(t)``, the last step shortened to land on ``t_end``, and
the samples at ``t_eval`` from the same quartic (cubic) dense output. So the accepted steps and
the samples equal ``scipy.integrate.solve_ivp(..., method="RK45")``'s to round-off (the order of
a few sums differs from NumPy's), and ``nfev`` counts the same evaluations.

Why a hand-written loop: a stiff mode (the vehicle's roll, an eigenvalue near -1008 1/s)
limits an explicit method's step by stability, not accuracy, so a long run takes hundreds of thousands of steps;
SciPy's per-step cost (tens of microseconds of Python around each step, a Python call per stage)
then dominates a right-hand side that costs well under a microsecond in C. No well-kept library
offers SciPy's controller around a generated C function (SUNDIALS ARKODE has its own controller,
so its steps would not be comparable with the course's ``RK45``).

What this module does not do: the fixed-step loops (:mod:`course_lib.solvers`), events, or
backward integration.
"""
from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass

import numpy as np

from ..stepping import SimulationError, check_span, check_t_eval
from .compiled import CompiledLoop

__all__ = ["compiled_adaptive", "AdaptiveStepper", "AdaptiveRun", "ADAPTIVE_METHODS",
           "adaptive_stepper", "unsupported", "CAPACITY"]

ADAPTIVE_METHODS = ("RK45", "RK23")
_STATUS = {1: "the step size fell below 10 ulp(t) (the step control could not meet the "
              "tolerances)",
           2: "the right-hand side failed (mass matrix not positive definite)",
           3: "more accepted steps than max_steps"}
#: The cause of a run that filled its rows (``max_steps``) before ``t_end``.
CAPACITY = _STATUS[3]


def _tableau(method):
    from scipy.integrate import RK23, RK45
    cls = {"RK45": RK45, "RK23": RK23}[method]
    s = cls.n_stages
    A = np.zeros((s, s))
    A[:, :cls.A.shape[1]] = cls.A
    return cls, s, A


def _c_array(name, values):
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        return f"static const double {name}[{arr.size}] = {{{', '.join(map(repr, map(float, arr)))}}};"
    rows = ",\n    ".join("{" + ", ".join(map(repr, map(float, row))) + "}" for row in arr)
    return f"static const double {name}[{arr.shape[0]}][{arr.shape[1]}] = {{\n    {rows}\n}};"


def _loop_source(method, nx, rhs_symbol):
    cls, s, A = _tableau(method)
    order = cls.error_estimator_order
    npow = cls.P.shape[1]
    head = "\n".join([_c_array("AD_C", cls.C), _c_array("AD_A", A), _c_array("AD_B", cls.B),
                      _c_array("AD_E", cls.E), _c_array("AD_P", cls.P)])
    return head + f"""
#define AD_NX {nx}
#define AD_S {s}
#define AD_NP {npow}

static double ad_norm(const double *v)
{{
    double acc = 0.0;
    int n;
    for (n = 0; n < AD_NX; ++n) acc += v[n] * v[n];
    return sqrt(acc) / sqrt((double)AD_NX);
}}

/* SciPy's RK{method[2:]} from (t0, x0) to t1. Samples: at t_eval (n_eval > 0, dense output) or
   t0 and every accepted step (n_eval == 0, at most `capacity` rows). stats: nfev, accepted,
   rejected, rows written. where: the time and step of a failure. Returns 0 (t1 reached),
   1 (step too small), 2 (right-hand side failed), 3 (capacity full). */
int course_adaptive(double t0, double t1, const double *x0, const double *r, const double *p,
                    double rtol, const double *atol, double max_step, double first_step,
                    const double *t_eval, long n_eval, long capacity, double *out_t,
                    double *out_x, long *stats, double *where)
{{
    double y[AD_NX], yn[AD_NX], tmp[AD_NX], sc[AD_NX], K[AD_S + 1][AD_NX];
    double t = t0, h_abs, h, t_new, en, factor, min_step;
    long nfev = 1, nacc = 0, nrej = 0, nout = 0, ie = 0;
    int n, m, st, rejected;
    const double expo = -1.0 / ({order}.0 + 1.0);
    for (n = 0; n < AD_NX; ++n) y[n] = x0[n];
    where[0] = t0; where[1] = 0.0;
    if ({rhs_symbol}(t, y, r, p, K[0])) {{ stats[0] = nfev; return 2; }}
    if (n_eval == 0) {{
        out_t[0] = t0;
        for (n = 0; n < AD_NX; ++n) out_x[n] = y[n];
        nout = 1;
    }}
    if (first_step > 0.0) {{
        h_abs = first_step;
    }} else {{                                   /* select_initial_step */
        double d0, d1, d2, h0, h1, interval = fabs(t1 - t0);
        for (n = 0; n < AD_NX; ++n) sc[n] = atol[n] + fabs(y[n]) * rtol;
        for (n = 0; n < AD_NX; ++n) tmp[n] = y[n] / sc[n];
        d0 = ad_norm(tmp);
        for (n = 0; n < AD_NX; ++n) tmp[n] = K[0][n] / sc[n];
        d1 = ad_norm(tmp);
        h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
        if (h0 > interval) h0 = interval;
        for (n = 0; n < AD_NX; ++n) tmp[n] = y[n] + h0 * K[0][n];
        if ({rhs_symbol}(t0 + h0, tmp, r, p, yn)) {{ stats[0] = nfev + 1; return 2; }}
        ++nfev;
        for (n = 0; n < AD_NX; ++n) tmp[n] = (yn[n] - K[0][n]) / sc[n];
        d2 = ad_norm(tmp) / h0;
        if (d1 <= 1e-15 && d2 <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3);
        else h1 = pow(0.01 / fmax(d1, d2), 1.0 / ({order}.0 + 1.0));
        h_abs = 100.0 * h0;
        if (h1 < h_abs) h_abs = h1;
        if (interval < h_abs) h_abs = interval;
        if (max_step < h_abs) h_abs = max_step;
    }}
    while (t < t1) {{
        min_step = 10.0 * fabs(nextafter(t, INFINITY) - t);
        if (h_abs > max_step) h_abs = max_step;
        else if (h_abs < min_step) h_abs = min_step;
        rejected = 0;
        for (;;) {{
            if (h_abs < min_step) {{
                where[0] = t; where[1] = h_abs;
                stats[0] = nfev; stats[1] = nacc; stats[2] = nrej; stats[3] = nout;
                return 1;
            }}
            h = h_abs;
            t_new = t + h;
            if (t_new - t1 > 0) t_new = t1;
            h = t_new - t;
            h_abs = fabs(h);
            for (st = 1; st < AD_S; ++st) {{          /* rk_step */
                for (n = 0; n < AD_NX; ++n) {{
                    double acc = 0.0;
                    for (m = 0; m < st; ++m) acc += K[m][n] * AD_A[st][m];
                    tmp[n] = y[n] + acc * h;
                }}
                if ({rhs_symbol}(t + AD_C[st] * h, tmp, r, p, K[st])) {{
                    where[0] = t; where[1] = h; stats[0] = nfev; return 2;
                }}
            }}
            for (n = 0; n < AD_NX; ++n) {{
                double acc = 0.0;
                for (m = 0; m < AD_S; ++m) acc += K[m][n] * AD_B[m];
                yn[n] = y[n] + h * acc;
            }}
            if ({rhs_symbol}(t + h, yn, r, p, K[AD_S])) {{
                where[0] = t; where[1] = h; stats[0] = nfev; return 2;
            }}
            nfev += AD_S;
            for (n = 0; n < AD_NX; ++n) {{
                double acc = 0.0, big = fabs(y[n]) > fabs(yn[n]) ? fabs(y[n]) : fabs(yn[n]);
                for (m = 0; m <= AD_S; ++m) acc += K[m][n] * AD_E[m];
                tmp[n] = acc * h / (atol[n] + big * rtol);
            }}
            en = ad_norm(tmp);
            if (en < 1.0) {{
                factor = en == 0.0 ? 10.0 : fmin(10.0, 0.9 * pow(en, expo));
                if (rejected && factor > 1.0) factor = 1.0;
                h_abs *= factor;
                break;
            }}
            factor = 0.9 * pow(en, expo);
            h_abs *= (factor > 0.2) ? factor : 0.2;    /* NaN: 0.2, as Python's max */
            rejected = 1;
            ++nrej;
        }}
        ++nacc;
        if (n_eval > 0) {{
            if (ie < n_eval && t_eval[ie] <= t_new) {{
                double Q[AD_NX][AD_NP];
                int j;
                for (n = 0; n < AD_NX; ++n)
                    for (j = 0; j < AD_NP; ++j) {{
                        double acc = 0.0;
                        for (m = 0; m <= AD_S; ++m) acc += K[m][n] * AD_P[m][j];
                        Q[n][j] = acc;
                    }}
                while (ie < n_eval && t_eval[ie] <= t_new) {{
                    double xi = (t_eval[ie] - t) / h, pw[AD_NP];
                    pw[0] = xi;
                    for (j = 1; j < AD_NP; ++j) pw[j] = pw[j - 1] * xi;
                    out_t[ie] = t_eval[ie];
                    for (n = 0; n < AD_NX; ++n) {{
                        double acc = 0.0;
                        for (j = 0; j < AD_NP; ++j) acc += Q[n][j] * pw[j];
                        out_x[ie * AD_NX + n] = h * acc + y[n];
                    }}
                    ++ie;
                }}
                nout = ie;
            }}
        }} else {{
            if (nout >= capacity) {{
                where[0] = t; where[1] = h;
                stats[0] = nfev; stats[1] = nacc; stats[2] = nrej; stats[3] = nout;
                return 3;
            }}
            out_t[nout] = t_new;
            for (n = 0; n < AD_NX; ++n) out_x[nout * AD_NX + n] = yn[n];
            ++nout;
        }}
        t = t_new;
        for (n = 0; n < AD_NX; ++n) {{ y[n] = yn[n]; K[0][n] = K[AD_S][n]; }}
    }}
    stats[0] = nfev; stats[1] = nacc; stats[2] = nrej; stats[3] = nout;
    return 0;
}}
"""


@dataclass(frozen=True)
class AdaptiveRun:
    """The samples of one compiled adaptive run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        ``t_eval``, or ``t0`` and every accepted step.
    x : numpy.ndarray, shape (N, nx)
    nfev : int
        Right-hand-side evaluations (counted as SciPy counts them).
    accepted, rejected : int
        Accepted and rejected steps.
    cpu_time : float
        Process CPU time of the C call (s).
    method : str
    """

    t: np.ndarray
    x: np.ndarray
    nfev: int
    accepted: int
    rejected: int
    cpu_time: float
    method: str


def _state(x0, nx):
    arr = np.asarray(x0, dtype=float).ravel()
    if arr.size != nx or not np.all(np.isfinite(arr)):
        raise ValueError(f"x0 must be {nx} finite numbers (the state), got {arr.tolist()}.")
    return arr


class AdaptiveStepper(CompiledLoop):
    """SciPy's RK45 or RK23 compiled together with a model's right-hand side.

    Attributes as :class:`course_lib.codegen.compiled.CompiledLoop`'s.
    """

    def __init__(self, numeric, method, source):
        super().__init__(numeric, method, source, "course_adaptive", ctypes.c_int,
                         [ctypes.c_double] * 2 + [ctypes.c_void_p] * 3 + [ctypes.c_double] +
                         [ctypes.c_void_p] + [ctypes.c_double] * 2 + [ctypes.c_void_p] +
                         [ctypes.c_long] * 2 + [ctypes.c_void_p] * 4)

    def run(self, x0, t_span, *, rtol=1e-3, atol=1e-6, t_eval=None, inputs=None, p=None,
            max_step=np.inf, first_step=None, max_steps=1_000_000) -> AdaptiveRun:
        """Integrate from ``t_span[0]`` to ``t_span[1]`` as ``solve_ivp(method=...)`` would.

        ``rtol``, ``atol``, ``t_eval``, ``max_step`` and ``first_step`` mean what they mean to
        :func:`scipy.integrate.solve_ivp` (SciPy's defaults); ``inputs`` are constant inputs,
        ``p`` the parameters (a mapping of overrides or the full vector). Without ``t_eval``
        every accepted step is a sample, at most ``max_steps`` of them.

        Raises ``ValueError`` for a state or inputs of the wrong length, a span that does not
        increase, ``t_eval`` outside the span or not increasing, tolerances that are not
        positive, and ``course_lib.SimulationError`` when the step control fails or the
        right-hand side does.
        """
        f = self.numeric
        x0 = f.check_state(x0, "x0") if hasattr(f, "check_state") else _state(x0, self.nx)
        t0, t1 = check_span(t_span)
        rtol = float(rtol)
        if not (math.isfinite(rtol) and rtol >= 100 * np.finfo(float).eps):
            raise ValueError(f"rtol must be a finite number >= 100 machine epsilons (2.2e-14), "
                             f"got {rtol:g}.")
        av = np.broadcast_to(np.asarray(atol, dtype=float), (self.nx,)).copy() \
            if np.ndim(atol) == 0 or np.size(atol) == self.nx else None
        if av is None or not np.all(np.isfinite(av)) or np.any(av < 0):
            raise ValueError(f"atol must be one non-negative number or {self.nx} of them (one "
                             f"per state), got {atol!r}.")
        max_step = float(max_step)
        if not max_step > 0:
            raise ValueError(f"max_step must be positive, got {max_step:g}.")
        if first_step is None:
            fs = 0.0
        else:
            fs = float(first_step)
            if not (0 < fs <= t1 - t0):
                raise ValueError(f"first_step must be positive and at most t_end - t0 = "
                                 f"{t1 - t0:g} s, got {fs:g}.")
        te = check_t_eval(t_eval, t0, t1)
        r, pv = self._inputs_and_params(inputs, p)
        rows = te.size if te is not None else int(max_steps) + 1
        te_buf = np.zeros(1) if te is None else np.ascontiguousarray(te)
        out_t, out_x = np.zeros(rows), np.zeros((rows, self.nx))
        stats, where = np.zeros(4, dtype=np.int64), np.zeros(2)
        start = time.process_time()
        status = self._fun(t0, t1, x0.ctypes.data, r.ctypes.data, pv.ctypes.data, rtol,
                           av.ctypes.data, max_step, fs, te_buf.ctypes.data,
                           0 if te is None else te.size, rows - 1, out_t.ctypes.data,
                           out_x.ctypes.data, stats.ctypes.data, where.ctypes.data)
        cpu = time.process_time() - start
        if status:
            hint = {1: "loosen rtol/atol or check the model for a singularity",
                    2: "check the parameters and the state there",
                    3: "pass t_eval, or a larger max_steps"}[status]
            raise SimulationError(f"{self.method} (compiled): {_STATUS[status]} at t = "
                                  f"{where[0]:.6g} s (step {where[1]:.3g} s); {hint}.",
                                  time=where[0], cause=_STATUS[status])
        n = int(stats[3])
        return AdaptiveRun(t=out_t[:n].copy(), x=out_x[:n].copy(), nfev=int(stats[0]),
                           accepted=int(stats[1]), rejected=int(stats[2]), cpu_time=cpu,
                           method=self.method)


def compiled_adaptive(system, method="RK45") -> AdaptiveStepper:
    """SciPy's adaptive ``RK45`` or ``RK23`` as one compiled loop around a model's C rhs.

    Parameters
    ----------
    system : Model or EOM
        What :func:`course_lib.codegen.numeric` accepts (the explicit form of a DAE:
        :meth:`course_lib.dae.Reduction.eom`).
    method : {"RK45", "RK23"}

    See :func:`adaptive_stepper` for a :class:`~course_lib.codegen.NumericModel` or a
    :class:`~course_lib.statespace.StateSpace` already built with compiled C.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from scipy.integrate import solve_ivp
    >>> from course_lib.codegen.adaptive import compiled_adaptive
    >>> pend = cl.single_pendulum()
    >>> run = compiled_adaptive(pend, "RK45").run([1.0, 0.0], (0.0, 5.0), rtol=1e-6, atol=1e-9)
    >>> f = cl.codegen.numeric(pend)
    >>> ref = solve_ivp(lambda t, x: f.rhs(t, x, None, f.params()), (0.0, 5.0), [1.0, 0.0],
    ...                 rtol=1e-6, atol=1e-9)
    >>> run.t.size == ref.t.size, run.nfev == ref.nfev, bool(np.allclose(run.x, ref.y.T, atol=1e-12))
    (True, True, True)
    """
    from . import numeric
    if method not in ADAPTIVE_METHODS:
        raise ValueError(f"compiled_adaptive runs {ADAPTIVE_METHODS}, not {method!r}; the "
                         "fixed-step methods are course_lib.solvers.compiled_stepper's and the "
                         "others go through cl.simulate.")
    f = numeric(system, backend="c")
    source = f.c_source + "\n" + _loop_source(method, f.nq + f.n, "course_rhs")
    return AdaptiveStepper(f, method, source)


def unsupported(system, method) -> str | None:
    """Why :func:`adaptive_stepper` cannot run ``system`` with ``method``; None when it can.

    ``system`` is what :func:`course_lib.simulate` integrates: a
    :class:`~course_lib.codegen.NumericModel` or a :class:`~course_lib.statespace.StateSpace`.
    """
    if method not in ADAPTIVE_METHODS:
        return (f"the compiled loop runs {' and '.join(ADAPTIVE_METHODS)} (SciPy's explicit "
                f"pairs), not {method}")
    if getattr(system, "backend", None) != "c" or not getattr(system, "c_source", ""):
        return ("its right-hand side is not compiled C (backend 'python': below "
                "codegen.COMPILED_MIN_N speeds, without a C compiler, or a constrained system "
                "without the emitted saddle-point solve)")
    return None


def _statespace_rhs(ss):
    """``course_rhs`` around a StateSpace's ``course_solve``: x' of the saddle-point solve at
    the system's Baumgarte rate (0 without Baumgarte), the unknowns dropped."""
    alpha = ss.alpha if ss.stabilization == "baumgarte" else 0.0
    nz = max(1, len(ss.unknown_names))
    return (f"{ss.c_source}\n"
            "static int course_rhs(double t, const double *x, const double *r, const double *p,\n"
            "                      double *xdot)\n{\n"
            f"    double z[{nz}];\n"
            f"    return course_solve(t, x, r, p, {float(alpha)!r}, xdot, z);\n}}\n")


def adaptive_stepper(system, method="RK45") -> AdaptiveStepper:
    """SciPy's RK45 or RK23 compiled around the C that ``system`` already evaluates.

    ``system``: a :class:`~course_lib.codegen.NumericModel` with ``backend == "c"``, or a
    :class:`~course_lib.statespace.StateSpace` with ``backend == "c"`` (its saddle-point solve;
    the Baumgarte rate of its stabilization is built in, so :meth:`StateSpace.stabilized` gives
    another loop). Built once per system and method (kept on the system; the library is cached
    on disk by :func:`course_lib.codegen.compiled.build`).

    Raises ``ValueError`` saying why (:func:`unsupported`) when it cannot.
    """
    why = unsupported(system, method)
    if why is not None:
        raise ValueError(f"no compiled loop for this system: {why}.")
    kept = getattr(system, "_adaptive_steppers", None)
    if kept is None:
        kept = {}
        object.__setattr__(system, "_adaptive_steppers", kept)   # StateSpace is frozen
    key = (method, getattr(system, "stabilization", None), getattr(system, "alpha", None))
    if key not in kept:
        from . import NumericModel
        rhs = system.c_source if isinstance(system, NumericModel) else _statespace_rhs(system)
        source = rhs + "\n" + _loop_source(method, system.nq + system.n, "course_rhs")
        kept[key] = AdaptiveStepper(system, method, source)
    return kept[key]
