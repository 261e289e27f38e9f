"""The seed paper's long run of the vehicle: 1000 s simulated, side by side with the raw DAE.

Rows: fixed-step ode5 at 1e-4 s compiled (10 million steps; the paper: 30,019 s of CPU in
Simulink), ode4/ode3 compiled, adaptive RK45 at rtol 1e-6 on the reduced form (the paper's ode45:
1420 s) through SciPy and the same RK45 compiled (:mod:`course_lib.codegen.adaptive`: SciPy's
steps, one C loop), RK23 both ways, LSODA, and the raw DAE through SUNDIALS IDAS, from a zero guess of its algebraic
variables and from consistent ones. Errors of the roll angle phi relative to its largest value,
against DOP853 at rtol 1e-12, sampled every 0.1 s (the transient lasts about 10 s). One run, one table; ``--smoke`` for tiny arguments.

    .venv/bin/python benchmarks/bench_vehicle.py [--smoke]
"""
import argparse
import time

import numpy as np

from course_lib.dae import solve_dae
from course_lib.models.vehicle import PAPER_STEERING, vehicle, vehicle_dae
from course_lib.solvers import compare_solvers, compiled_stepper

PAPER = {"ode5": 30019.27, "ode4": 27129.41, "ode3": 16517.89, "RK45": 1420.0, "RK23": 972.39,
         "LSODA": 1607.06}     # CPU s for 1000 s (LSODA beside the paper's ode113, Adams)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true", help="10 s and dt = 1e-3 instead")
    args = ap.parse_args()
    horizon, dt = (10.0, 1e-3) if args.smoke else (1000.0, 1e-4)
    car = vehicle()
    steer = [PAPER_STEERING["delta_fl"], PAPER_STEERING["delta_fr"]]
    start = time.perf_counter()
    cmp = compare_solvers(car, np.zeros(6), (0.0, horizon), dt=dt, rtol=1e-6, atol=1e-9,
                          inputs=steer, component="phi", samples=10001,
                          methods=("ode5", "ode4", "ode3", "RK45", "RK45 (compiled)", "RK23",
                                   "RK23 (compiled)", "LSODA"))
    dae = vehicle_dae(car)
    ss = dae.statespace()
    rows = []
    for label, z0 in (("IDAS raw DAE, zero guess", None), ("IDAS raw DAE, consistent", "c")):
        if z0 == "c":
            xd, z = ss.solve(0.0, np.zeros(6), np.array(steer), ss.params())
            z0 = np.r_[xd[3:], z]
        res = solve_dae(dae, np.zeros(6), (0.0, horizon), inputs=steer, t_eval=cmp.t[1:],
                        rtol=1e-6, atol=1e-9, z0=z0)
        if res.success:
            k = 2
            err = np.max(np.abs(res.x[:, k] - cmp.reference_x[1:])) / np.max(np.abs(cmp.reference_x))
            rows.append((label, f"{err:.3g}", res.cpu_time, res.t[-1]))
        else:
            rows.append((label, "failed: " + res.message[-60:], res.cpu_time, 0.0))
    print(f"vehicle, {horizon:g} s simulated, fixed step {dt:g} s, rtol 1e-6 "
          f"(total wall {time.perf_counter() - start:.1f} s)\n")
    print("| method | kind | setting | max rel. error of phi | CPU (s) | paper's CPU (s) |")
    print("|---|---|---|---|---|---|")
    # the medians side by side: ours against the paper's (the named baseline)
    for r in cmp.rows:
        err = r.message[:60] or f"{r.error:.3g}"
        paper = PAPER.get(r.method.split()[0], "")
        print(f"| {r.method} | {r.kind} | {r.setting} | {err} | {r.cpu_time:.3g} | {paper} |")
    for label, err, cpu, reached in rows:
        print(f"| {label} | DAE (BDF), reached t = {reached:g} s | rtol = 1e-06 | {err} | {cpu:.3g} "
              "| Maple stopped at 0.09 s |")
    # the paper's "more than 45000 s" run: compiled ode5, sampled every 1000 s
    long_horizon, long_dt = (450.0, 1e-3) if args.smoke else (45000.0, 1e-3)
    run = compiled_stepper(car, "ode5").run(np.zeros(6), (0.0, long_horizon), dt=long_dt,
                                            every=int(round(long_horizon / 45 / long_dt)),
                                            inputs=steer)
    drift = abs(run.x[-1, 2] - run.x[len(run.x) // 2, 2]) / abs(run.x[-1, 2])
    print(f"| ode5, {long_horizon:g} s | fixed, compiled | dt = {long_dt:g} s ({run.steps:.3g} "
          f"steps) | phi(end) = {run.x[-1, 2]:.6g} rad, rel. change over the second half "
          f"{drift:.1e} | {run.cpu_time:.3g} | > 45000 s completed (Simulink) |")


if __name__ == "__main__":
    main()
