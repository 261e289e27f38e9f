"""Microseconds per right-hand-side call: course_lib's generated code against PyDy and by hand.

For the double pendulum and the 4-, 6- and 8-link chains (``cl.pendulum_chain(n)``), in one run
and one table (medians over ``--repeat`` interleaved rounds of ``--calls`` calls each):

* ``hand``: a hand-written scalar Python right-hand side (double pendulum only; issue 2's
  baseline): math.sin/cos, the 2x2 mass matrix solved by Cramer's rule, one array returned;
* ``python``: ``cl.codegen.numeric(model, backend="python").rhs`` (emitted Python, unrolled LDL^T);
* ``C``: ``backend="c"``, the emitter's C built into a shared library and called through ctypes;
* ``auto``: what ``numeric(model)`` picks (Python below ``COMPILED_MIN_N`` speeds, else C);
* ``PyDy numpy`` / ``PyDy LU``: PyDy's Cython backend,
  ``generate_ode_function(forcing, q, u, constants, mass_matrix=M, coordinate_derivatives=u,
  generator="cython", linear_sys_solver="numpy" | "sympy:LU")``.

Target (issue 8): ``auto`` no slower than PyDy's Cython backend (the faster of its two solvers) at
every size; the last column is that ratio. Every function is first checked against ``python``.

Run: ``.venv/bin/python benchmarks/bench_rhs.py [--sizes 2 4 6 8] [--calls 5000] [--repeat 7]
[--no-pydy]`` (CI smoke: ``--sizes 2 --calls 20 --repeat 1 --no-pydy``).
"""
import argparse
import math
import time

import numpy as np

import course_lib as cl
from course_lib import codegen
from _timing import per_call_us  # noqa: E402  (benchmarks/ is the script's folder)


def hand_rhs(t, x, r, p):
    th1, th2, w1, w2 = x.tolist()
    m1, L1, a1, I1, m2, L2, a2, I2, g = p.tolist()
    c2, s2 = math.cos(th2), math.sin(th2)
    h = m2 * L1 * a2 * s2
    M11 = I1 + I2 + m1 * a1 * a1 + m2 * (L1 * L1 + a2 * a2 + 2.0 * L1 * a2 * c2)
    M12 = I2 + m2 * (a2 * a2 + L1 * a2 * c2)
    M22 = I2 + m2 * a2 * a2
    s12 = math.sin(th1 + th2)
    F1 = h * (2.0 * w1 * w2 + w2 * w2) - (m1 * a1 + m2 * L1) * g * math.sin(th1) - m2 * a2 * g * s12
    F2 = -h * w1 * w1 - m2 * a2 * g * s12
    det = M11 * M22 - M12 * M12
    return np.array([w1, w2, (M22 * F1 - M12 * F2) / det, (M11 * F2 - M12 * F1) / det])


def pydy_rhs(model, solver):
    """PyDy's Cython right-hand side of the same equations, as ``rhs(t, x, r, p)``."""
    from pydy.codegen.ode_function_generators import generate_ode_function
    _ = model.eom   # forms the System's equations
    s = model.system
    f = generate_ode_function(s.forcing, s.q, s.u, [p.symbol for p in model.parameters],
                              mass_matrix=s.mass_matrix, coordinate_derivatives=s.u,
                              generator="cython", linear_sys_solver=solver)
    return lambda t, x, r, p: f(x, t, p)




def model_of(n):
    return cl.double_pendulum() if n == 2 else cl.pendulum_chain(n)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[2, 4, 6, 8])
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-pydy", action="store_true", help="skip PyDy (its Cython build is slow)")
    ap.add_argument("--smoke", action="store_true",
                    help="every code path at the smallest size: --sizes 2 --calls 20 --repeat 1")
    args = ap.parse_args()
    if args.smoke:
        args.sizes, args.calls, args.repeat = [2], 20, 1
    cols = ["hand", "python", "C", "auto", "PyDy numpy", "PyDy LU"]
    rows, builds = [], []
    for n in args.sizes:
        model = model_of(n)
        t0 = time.perf_counter()
        _ = model.eom
        t1 = time.perf_counter()
        fns = {"python": codegen.numeric(model, backend="python").rhs}
        t2 = time.perf_counter()
        fns["C"] = codegen.numeric(model, backend="c").rhs
        t3 = time.perf_counter()
        auto = codegen.numeric(model)
        fns["auto"] = auto.rhs
        if n == 2:
            fns["hand"] = hand_rhs
        build = {"eom": t1 - t0, "python": t2 - t1, "C": t3 - t2}
        if not args.no_pydy:
            for col, solver in (("PyDy numpy", "numpy"), ("PyDy LU", "sympy:LU")):
                t4 = time.perf_counter()
                fns[col] = pydy_rhs(model, solver)
                build[col] = time.perf_counter() - t4
        p = model.parameter_values()
        x = np.linspace(0.2, 1.1, 2 * n) * np.resize([1.0, -1.0], 2 * n)
        ref = fns["python"](0.0, x, None, p)
        for name, fn in fns.items():
            np.testing.assert_allclose(fn(0.0, x, None, p), ref, rtol=1e-10, atol=1e-12,
                                       err_msg=f"{name} disagrees at n = {n}")
        names = [c for c in cols if c in fns]
        times = dict(zip(names, per_call_us([fns[c] for c in names], (0.0, x, None, p),
                                            args.calls, args.repeat), strict=True))
        rows.append((model.name, n, auto.backend, times))
        builds.append((n, build))
    width = 12
    head = f"{'rhs, us per call (median)':<34} | {'n':>2} | " + " | ".join(f"{c:>{width}}" for c in cols)
    head += f" | {'auto/PyDy':>9}"
    print(head)
    print("-" * len(head))
    for name, n, _, times in rows:
        cells = [f"{times[c]:>{width}.2f}" if c in times else f"{'-':>{width}}" for c in cols]
        pydy = [times[c] for c in ("PyDy numpy", "PyDy LU") if c in times]
        ratio = f"{times['auto'] / min(pydy):>9.2f}" if pydy else f"{'-':>9}"
        print(f"{name[:34]:<34} | {n:>2} | " + " | ".join(cells) + f" | {ratio}")
    print(f"\nauto = {', '.join(f'n={n}: {b}' for _, n, b, _ in rows)} "
          f"(codegen.COMPILED_MIN_N = {codegen.COMPILED_MIN_N})")
    print("build seconds: " + "; ".join(
        f"n={n}: " + ", ".join(f"{k} {v:.1f}" for k, v in b.items()) for n, b in builds))


if __name__ == "__main__":
    main()
