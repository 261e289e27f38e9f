"""Speed of the four-bar's forward dynamics: the stabilized multiplier form against the reduced form.

Two numbers per formulation, side by side with two baselines: the double pendulum's generated
right-hand side (:func:`course_lib.codegen.numeric`, the target of issue 11: the four-bar's
stabilized right-hand side within 3x per call) and the four-bar's own explicit reduced form:

* ``rhs per call`` -- median over interleaved repeats (microseconds) at one state, and its ratio
  to the double pendulum's;
* ``10 s run`` -- CPU time (``SimulationResult.cpu_time``, integration only) of 10 s of free
  motion under gravity from a crank rate of 4 rad/s, RK45 at rtol 1e-8, atol 1e-10, with its
  ratio to the double pendulum's and to the reduced form's, and the number of rhs calls.

Formulations: ``index-1 + Baumgarte`` (``four_bar_dynamics.numeric``, x = [q, q'] of the three
angles, which integrates ``cl.statespace``: the saddle-point system solved per call by the
emitted, unrolled LDL^T, compiled C as ``backend="auto"`` picks it), the same through
``cl.statespace(..., backend="python")`` (the emitted Python), ``reduced``
(``four_bar_dynamics.reduced_rhs``, x = [theta1, theta1'], the dependent angles from the
closed-form position analysis, M_r = N^T M N) and the double pendulum (its own 10 s run from
0.5 rad, for scale).

Before timing, the script checks that the formulations agree: the crank acceleration of every
four-bar rhs at the timed state, and the crank angle at the end of the 10 s runs (1e-5 rad);
it exits 1 when they do not.

Run: ``python benchmarks/bench_four_bar.py [--repeats N]``; ``--smoke``: one repeat, few calls,
a 0.5 s run (the CI check that the script still runs; its numbers mean nothing).
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

import course_lib as cl
from course_lib import four_bar_dynamics as fbd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import per_call_us  # noqa: E402  (the benchmarks' shared timer)

OPTS = dict(rtol=1e-8, atol=1e-10)


def _setup():
    model = cl.four_bar()
    dyn = fbd.numeric(model)
    p = dyn.params()
    x0 = dyn.initial_state(0.3, 4.0, branch="open")
    r = np.zeros(1)
    reduced = fbd.reduced_rhs(dyn, branch="open")
    python = cl.statespace(model, backend="python")
    pend = cl.codegen.numeric(cl.double_pendulum())
    return dict(dyn=dyn, p=p, x0=x0, r=r, reduced=reduced, python=python, pend=pend,
                pp=pend.params(), xp=np.array([0.5, 0.0, 0.0, 0.0]))


def _runs(s, span):
    """The 10 s runs: (cpu, nfev, final crank angle) per formulation."""
    out = {}
    res = cl.simulate(s["pend"], s["xp"], (0.0, span), **OPTS)
    out["double pendulum (baseline)"] = (res.cpu_time, res.nfev, None)
    res = fbd.simulate(s["dyn"], s["x0"], (0.0, span), inputs=s["r"], **OPTS)
    out["four-bar index-1 + Baumgarte"] = (res.cpu_time, res.nfev, res.q[-1, 0])
    res = cl.simulate(s["python"], s["x0"], (0.0, span), inputs=s["r"], **OPTS)
    out["four-bar cl.statespace (Python) + Baumgarte"] = (res.cpu_time, res.nfev, res.q[-1, 0])
    red = s["reduced"]
    res = cl.simulate(lambda t, x: red(t, x, s["r"]), s["x0"][[0, 3]], (0.0, span), **OPTS)
    out["four-bar reduced"] = (res.cpu_time, res.nfev, res.x[-1, 0])
    return out


def _disagreement(s, runs):
    """What does not agree (None when everything does)."""
    acc = [s["dyn"].rhs(0.0, s["x0"], s["r"], s["p"])[3],
           s["python"].rhs(0.0, s["x0"], s["r"], s["p"])[3],
           s["reduced"](0.0, s["x0"][[0, 3]], s["r"])[1]]
    if np.ptp(acc) > 1e-9 * max(1.0, np.abs(acc).max()):
        return f"crank accelerations differ at the timed state: {acc}"
    ends = [v[2] for k, v in runs.items() if v[2] is not None]
    if np.ptp(ends) > 1e-5:
        return f"crank angles at the end of the runs differ: {ends}"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--span", type=float, default=10.0)
    ap.add_argument("--smoke", action="store_true", help="tiny arguments, for CI")
    args = ap.parse_args(argv)
    if args.smoke:
        args.repeats, args.calls, args.span = 1, 50, 0.5
    s = _setup()
    first = _runs(s, args.span)
    wrong = _disagreement(s, first)
    if wrong:
        print(f"the formulations disagree: {wrong}")
        return 1
    calls = per_call_us([lambda: s["pend"].rhs(0.0, s["xp"], None, s["pp"]),
                         lambda: s["dyn"].rhs(0.0, s["x0"], s["r"], s["p"]),
                         lambda: s["python"].rhs(0.0, s["x0"], s["r"], s["p"]),
                         lambda: s["reduced"](0.0, s["x0"][[0, 3]], s["r"])], (),
                        args.calls, args.repeats)
    runs = [first] + [_runs(s, args.span) for _ in range(args.repeats - 1)]
    names = list(first)
    cpu = {n: statistics.median(r[n][0] for r in runs) for n in names}
    nfev = {n: int(statistics.median(r[n][1] for r in runs)) for n in names}
    base_call, base_run, red_run = calls[0], cpu[names[0]], cpu["four-bar reduced"]
    print(f"four-bar forward dynamics, {args.repeats} repeats (medians), {args.span:g} s runs\n")
    print("| formulation | rhs per call (us) | x double pendulum | run CPU (s) | "
          "x double pendulum | x reduced | rhs calls |")
    print("|---|---|---|---|---|---|---|")
    for name, call in zip(names, calls, strict=True):
        print(f"| {name} | {call:.1f} | {call / base_call:.2f} | {cpu[name]:.3f} | "
              f"{cpu[name] / base_run:.2f} | {cpu[name] / red_run:.2f} | {nfev[name]} |")
    print(f"\nindex-1 + Baumgarte evaluated by: {s['dyn']._statespace.backend}")
    print("target: index-1 + Baumgarte rhs per call within 3x of the double pendulum's: "
          + ("met" if calls[1] <= 3 * base_call else "NOT met"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
