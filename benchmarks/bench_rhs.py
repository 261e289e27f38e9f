"""Microseconds per right-hand-side call for the double pendulum: generated against by hand.

Baseline (issue 2): a hand-written scalar Python right-hand side of the same model (relative
angles), the fastest thing a careful student writes: math.sin/cos, the 2x2 mass matrix solved by
Cramer's rule, one NumPy array returned. Also shown for context: the common
``sympy.lambdify`` of M and forcing followed by ``numpy.linalg.solve``. Target: generated code
within 1.5x of the hand-written baseline. The script first checks that all three agree.

Run: ``.venv/bin/python benchmarks/bench_rhs.py [--calls 20000] [--repeat 7]``
"""
import argparse
import math
import statistics
import timeit

import numpy as np
import sympy as sp

import course_lib as cl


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


def lambdify_rhs(model):
    e = model.eom
    xs = sp.symbols("x0:4")
    sub = {e.u[0]: xs[2], e.u[1]: xs[3], e.q[0]: xs[0], e.q[1]: xs[1]}
    ps = [p.symbol for p in model.parameters]
    M = sp.lambdify([xs, ps], e.mass_matrix.xreplace(sub), "numpy", cse=True)
    F = sp.lambdify([xs, ps], e.forcing.xreplace(sub), "numpy", cse=True)

    def rhs(t, x, r, p):
        return np.concatenate([x[2:], np.linalg.solve(M(x, p), F(x, p).ravel())])
    return rhs


def per_call_us(fns, args, calls, repeat):
    """Median microseconds per call of each function, measured interleaved (fair under load)."""
    samples = [[] for _ in fns]
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            samples[k].append(timeit.timeit(lambda: fn(*args), number=calls) / calls * 1e6)
    return [statistics.median(s) for s in samples]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    model = cl.double_pendulum()
    gen = cl.codegen.numeric(model)
    lam = lambdify_rhs(model)
    p = model.parameter_values()
    x = np.array([0.7, -1.2, 0.3, 2.1])
    ref = hand_rhs(0.0, x, None, p)
    for name, fn in [("generated", gen.rhs), ("lambdify", lam)]:
        np.testing.assert_allclose(fn(0.0, x, None, p), ref, rtol=1e-12, err_msg=name)
    rows = [("hand-written scalar Python (baseline)", hand_rhs),
            ("course_lib.codegen.numeric(...).rhs", gen.rhs),
            ("sympy.lambdify + numpy.linalg.solve", lam)]
    times = per_call_us([fn for _, fn in rows], (0.0, x, None, p), args.calls, args.repeat)
    print(f"{'double pendulum rhs':<40} | {'us/call (median)':>16} | {'x baseline':>10}")
    print("-" * 73)
    for (name, _), us in zip(rows, times):
        print(f"{name:<40} | {us:>16.2f} | {us / times[0]:>10.2f}")


if __name__ == "__main__":
    main()
