"""Speed of one mass-matrix-plus-forcing check, diagnosis included: cold and warm, in one run.

For each model, three student answers (each a mass matrix and a forcing vector, in plain symbols
and expanded, as a hand derivation gives them):

* ``right``      -- both correct;
* ``diagnosed``  -- a classic mistake: link 2's rotational inertia forgotten in M and the forcing
                    given with the opposite sign (each check finds and names its mistake);
* ``unexplained``-- a wrong term that matches no mistake (the check tries every mutation and every
                    pair of mistakes, then names the entries and the symbols they involve).

Columns:

* ``cold`` -- what a student feels after a kernel restart: a fresh Python process imports
  course_lib, builds the model (``cl.double_pendulum()``, not timed) and runs the two checks; the
  time is forming the model's equations of motion (``of which EOM``: Kane's method in
  :mod:`course_lib.eom`, which the first check triggers) plus the check itself (``cold check``:
  reference, sample points and the mutations the answer needs), medians of ``cold_runs``
  processes;
* ``first`` -- the first check in a warm process on a model whose equations are already formed,
  reference cache cleared (the previous benchmark's "first");
* ``warm`` -- the median over repeated checks, what a student sees from the second check on and
  what the grader pays per submission.

Targets: cold <= 300 ms for the double pendulum and <= 600 ms for the 4-link chain; warm
<= 100 ms for the Furuta pendulum and <= 300 ms for the 4-link chain (diagnosis included), and no
slower than the baseline below (the previous implementation, same machine, same answers).

``ratio`` compares the warm medians; ``ratio of min`` the fastest of the repeats (the cost
without the scheduler's interruptions, which dominate medians of 1-ms calls on a loaded
machine). The baseline is course_lib at a git revision (``--baseline REV``, default
:data:`DEFAULT_BASELINE`, the previous landing), extracted into a temporary folder and measured
in the same run, model by model right beside ours, so both see the same machine load; its cold
first check (``base cold``) is measured the same way. ``--baseline none`` leaves it out.

``cold`` includes ``of which load``: loading the check engine, which ``import course_lib``
leaves to the first check (``course_lib._LAZY``).

Run: ``python benchmarks/bench_check.py [--repeats N] [--cold-runs N] [--baseline REV]``, or
``--smoke`` (one repeat, one cold run, the double pendulum only, no baseline); ``--help``.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

import sympy as sp

import course_lib as cl

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from _timing import checkout, report  # noqa: E402

#: the previous landing (the merge-base of this work with main), the default ``--baseline``
DEFAULT_BASELINE = "de159af"

MODELS = {
    "double pendulum": ("cl.double_pendulum()", "I2"),
    "Furuta pendulum": ("cl.models.furuta.furuta_pendulum()", None),
    "4-link chain": ("cl.pendulum_chain(4)", "I2"),
}


def _answers(model, inertia_name):
    eom = model.eom
    M = cl.to_plain(eom.mass_matrix).applyfunc(sp.expand)
    f = cl.to_plain(eom.forcing).applyfunc(sp.expand)
    if inertia_name is None:  # a full inertia tensor: forget the pendulum's
        zero = {s: 0 for s in model.links[1].inertia.free_symbols}
    else:
        zero = {sp.Symbol(inertia_name): 0}
    extra = sp.Symbol(model.parameter_names[0]) * sp.Symbol(model.parameter_names[1]) ** 2
    wrong_M = sp.Matrix(M)
    wrong_M[0, 0] += extra
    return {"right": (M, f), "diagnosed": (M.subs(zero), -f),
            "unexplained": (wrong_M, f * 1.5 + sp.ones(f.rows, 1) * extra)}


def _one(M, f, model):
    from course_lib import check   # loaded by the first check (course_lib._LAZY)
    start = time.perf_counter()
    r1 = check.mass_matrix(M, model)
    r2 = check.forcing(f, model)
    return time.perf_counter() - start, r1, r2


_CHILD = """
import json, sys, time
import sympy as sp
import course_lib as cl
import course_lib.models.furuta
sys.path.insert(0, {here!r})
M, f = (sp.sympify(x) for x in json.loads(sys.stdin.read()))
model = {build}          # built, equations not formed: as after a kernel restart
start = time.perf_counter()
import course_lib.check  # the check engine, loaded by the first check
load = time.perf_counter() - start
from bench_check import _one
start = time.perf_counter()
_ = model.eom            # Kane's method (course_lib.eom), which the first check triggers
eom = time.perf_counter() - start
seconds, r1, r2 = _one(M, f, model)
print(json.dumps({{"load": load, "eom": eom, "check": seconds,
                  "status": r1.status + "/" + r2.status}}))
"""


def cold(name, answer, runs, directory=None):
    """Median (load, EOM, check) seconds of the first check in fresh processes (model built),
    of the working tree's course_lib or of the checkout in ``directory``."""
    import os
    build, _ = MODELS[name]
    here = str(__import__("pathlib").Path(__file__).resolve().parent)
    code = _CHILD.format(here=here, build=build)
    text = json.dumps([sp.srepr(answer[0]), sp.srepr(answer[1])])
    env = dict(os.environ, PYTHONPATH=str(directory)) if directory else None
    got = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", code], input=text, capture_output=True,
                             text=True, check=True, env=env, cwd=directory)
        got.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return tuple(statistics.median(g[k] for g in got) for k in ("load", "eom", "check"))


_WARM_CHILD = """
import json, statistics, sys
import course_lib as cl
import course_lib.models.furuta
sys.path.insert(0, {here!r})
from bench_check import MODELS, _answers, _one
out = {{}}
for name, (build, inertia) in MODELS.items():
    if name != {only!r}:
        continue
    model = eval(build, {{"cl": cl}})
    for label, (M, f) in _answers(model, inertia).items():
        _, r1, r2 = _one(M, f, model)
        times = [_one(M, f, model)[0] for _ in range({repeats})]
        out[name + "|" + label] = [statistics.median(times) * 1e3, min(times) * 1e3,
                                   [r1.status, r2.status]]
print(json.dumps(out))
"""


def baseline_warm(directory, repeats, name):
    """Warm medians [ms] of another checkout of course_lib (``directory``) for one model,
    measured now (right after the same model's rows, so both see the same machine load)."""
    import os
    here = str(__import__("pathlib").Path(__file__).resolve().parent)
    env = dict(os.environ, PYTHONPATH=str(directory))
    code = _WARM_CHILD.format(here=here, repeats=repeats, only=name)
    out = subprocess.run([sys.executable, "-c", code],
                         capture_output=True, text=True, check=True, env=env, cwd=directory)
    return {tuple(k.split("|")): (v[0], v[1], tuple(v[2])) for k, v in
            json.loads(out.stdout.strip().splitlines()[-1]).items()}


def main(argv=None) -> int:
    import argparse
    import tempfile
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=15, help="warm checks per answer")
    parser.add_argument("--cold-runs", type=int, default=3, help="fresh processes per answer")
    parser.add_argument("--baseline", metavar="REV", default=DEFAULT_BASELINE,
                        help=f"git revision measured side by side (default {DEFAULT_BASELINE}, "
                             "the previous landing); 'none' to leave it out")
    parser.add_argument("--smoke", action="store_true",
                        help="one repeat, one cold run, the double pendulum, no baseline")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.cold_runs < 1:
        parser.error("--repeats and --cold-runs need at least 1")
    if args.smoke:
        args.repeats, args.cold_runs, args.baseline = 1, 1, "none"
    models = ("double pendulum",) if args.smoke else None
    with tempfile.TemporaryDirectory() as tmp:
        base = None if args.baseline == "none" else checkout(args.baseline, tmp)
        return _table(args.repeats, args.cold_runs, base, models)


def _table(repeats, cold_runs, baseline, models):
    import os
    import course_lib.models.furuta  # noqa: F401 - cl.models.furuta in MODELS
    from course_lib.check.reference import clear_cache
    load_before = os.getloadavg()[0]
    rows, disagree = [], []
    for name, (build, inertia) in MODELS.items():
        if models is not None and name not in models:
            continue
        base_warm = baseline_warm(baseline, repeats, name) if baseline else {}
        model = eval(build, {"cl": cl})  # noqa: S307 - the table above
        _ = model.eom  # the derivation is not part of "first" and "warm"
        for label, (M, f) in _answers(model, inertia).items():
            clear_cache()  # reference and mutations rebuilt
            first, r1, r2 = _one(M, f, model)
            times = [_one(M, f, model)[0] for _ in range(repeats)]
            found = ", ".join(filter(None, [r1.details.get("matched"), r2.details.get("matched")]))
            warm, fastest = statistics.median(times) * 1e3, min(times) * 1e3
            base, base_min, _ = base_warm.get((name, label), (None, None, None))
            load, eom, cold_check = cold(name, (M, f), cold_runs)
            base_cold = sum(cold(name, (M, f), cold_runs, baseline)) if baseline else None
            if (name, label) in base_warm and base_warm[(name, label)][2] != (r1.status, r2.status):
                disagree.append(f"{name}, {label}: ours {r1.status}/{r2.status}, baseline "
                                f"{'/'.join(base_warm[(name, label)][2])}")
            rows.append((name, label, f"{r1.status}/{r2.status}", found or "-",
                         f"{(load + eom + cold_check) * 1e3:.0f}", f"{load * 1e3:.0f}",
                         f"{eom * 1e3:.0f}", f"{cold_check * 1e3:.0f}",
                         f"{base_cold * 1e3:.0f}" if base_cold else "-", f"{first * 1e3:.1f}",
                         f"{warm:.1f}", f"{base:.1f}" if base else "-",
                         f"{warm / base:.2f}" if base else "-",
                         f"{fastest / base_min:.2f}" if base_min else "-"))
    head = ("model", "answer", "M/forcing", "diagnosis", "cold [ms]", "of which load",
            "EOM", "cold check", "base cold", "first [ms]", "warm [ms]", "base warm", "ratio",
            "ratio of min")
    return report(f"baseline: {baseline or 'none'}; load average {load_before:.1f} before, "
                  f"{os.getloadavg()[0]:.1f} after", head, rows, disagree, left=4,
                  failure="VERDICTS DIFFER")


if __name__ == "__main__":
    sys.exit(main())
