"""The performance functional over a grid of the pendulum's gains (stage 06, the paper's Fig. 15).

Rows: ``cl.control.performance_grid`` (all pairs of the grid as one NumPy batch, fixed-step RK4
at 1 ms) for the LQR and for the cascade, against the baseline -- each pair by
:meth:`Plant.simulate` (``solve_ivp``, rtol 1e-8) with the controllers' own classes, one after
another, on a sample of the grid's pairs and scaled to the whole grid. Wall seconds (medians
of ``--repeat`` batch runs; the baseline's sample is run once), the ratio, and the issue's
target (a 30 x 30 grid under 30 s). ``--smoke`` for tiny arguments.

    .venv/bin/python benchmarks/bench_gain_grid.py [--n 30] [--sample 12] [--repeat 3] [--smoke]
"""
import argparse
import statistics
import time
from dataclasses import replace

import numpy as np

import course_lib as cl
from course_lib import control as C

R1, R2 = np.diag([0.25, 4.0, 0.01, 1.0]), [[0.2]]


def designs():
    model = cl.furuta_pendulum()
    io = C.feedback_linearization(model)
    pl = io.plant
    hold = C.lqr(pl.linearize({"theta2": np.pi}), np.diag([5.0, 10.0, 0.1, 0.1]), [[1.0]],
                 limit=10.0)
    cascade = C.Cascade.design(io, omega_inner=20.0, omega_outer=2.0, limit=10.0)
    return pl, {"LQR": (hold, hold.K[0, 1], hold.K[0, 3]), "cascade": (cascade, 400.0, 40.0)}


def one_pair(pl, ctrl, kp, kd, x0, T):
    """The baseline: one closed loop of the grid by solve_ivp."""
    if isinstance(ctrl, C.StateFeedback):
        K = np.array(ctrl.K, float)
        K[0, 1], K[0, 3] = kp, kd
        ctrl = replace(ctrl, K=K)
    else:
        omega = np.sqrt(kp)
        ctrl = replace(ctrl, inner=replace(ctrl.inner, omega=omega, zeta=kd / (2 * omega)))
    run = pl.simulate(x0, (0.0, T), ctrl, t_eval=np.linspace(0.0, T, int(T * 1000) + 1),
                      rtol=1e-8, atol=1e-10)
    return C.cost(run, R1, R2) if run.success else np.nan


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=30, help="grid points per axis (default 30)")
    ap.add_argument("--sample", type=int, default=12,
                    help="pairs the baseline runs, scaled to the grid (default 12)")
    ap.add_argument("--repeat", type=int, default=3, help="batch runs per row (default 3)")
    ap.add_argument("--smoke", action="store_true", help="a 3 x 3 grid over 0.5 s, 2 pairs")
    args = ap.parse_args()
    n, sample, repeat, T = ((3, 2, 1, 0.5) if args.smoke
                            else (args.n, args.sample, args.repeat, 5.0))
    pl, laws = designs()
    scale = np.linspace(0.05, 3.0, n)
    x0 = [0.0, np.pi + np.radians(10.0), 0.0, 0.0]
    rng = np.random.default_rng(0)
    print(f"grid {n} x {n} = {n * n} closed loops of {T:g} s, both designs; baseline: "
          f"{sample} pairs by solve_ivp, scaled to {n * n}")
    print(f"{'design':8s} {'batch [s]':>10s} {'solve_ivp [s]':>14s} {'ratio':>7s} "
          f"{'held':>6s}")
    total = 0.0
    for name, (ctrl, kp0, kd0) in laws.items():
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            grid = C.performance_grid(pl, ctrl, kp0 * scale, kd0 * scale, x0=x0, T=T, Q=R1,
                                      R=R2)
            times.append(time.perf_counter() - t0)
        batch = statistics.median(times)
        total += batch
        pairs = rng.integers(0, n, size=(sample, 2))
        t0 = time.perf_counter()
        for i, j in pairs:
            one_pair(pl, ctrl, kp0 * scale[j], kd0 * scale[i], x0, T)
        baseline = (time.perf_counter() - t0) / sample * n * n
        print(f"{name:8s} {batch:10.2f} {baseline:14.1f} {baseline / batch:7.1f} "
              f"{grid.fraction_held:6.0%}")
    print(f"both grids: {total:.2f} s (target for a 30 x 30 grid: under 30 s)")


if __name__ == "__main__":
    main()
