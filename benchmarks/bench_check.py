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
machine). The baseline column is :data:`BASELINE_WARM_MS` unless ``--baseline DIR`` names a checkout of
the previous implementation (``git archive d5a80d6 course_lib | tar -x -C DIR``), which is then
measured in the same run, on the same machine, side by side.

Run: ``python benchmarks/bench_check.py [repeats] [cold_runs] [--baseline DIR]``, or
``--smoke`` (one repeat, one cold run, the double pendulum only).
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

import sympy as sp

import course_lib as cl
from course_lib import check

#: Warm medians [ms] of the previous implementation (commit d5a80d6, this benchmark's answers),
#: the baseline the ratios are taken against.
BASELINE_WARM_MS = {
    ("double pendulum", "right"): 0.5, ("double pendulum", "diagnosed"): 1.6,
    ("double pendulum", "unexplained"): 4.9, ("Furuta pendulum", "right"): 0.6,
    ("Furuta pendulum", "diagnosed"): 1.4, ("Furuta pendulum", "unexplained"): 5.4,
    ("4-link chain", "right"): 2.5, ("4-link chain", "diagnosed"): 4.6,
    ("4-link chain", "unexplained"): 13.4,
}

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
    start = time.perf_counter()
    r1 = check.mass_matrix(M, model)
    r2 = check.forcing(f, model)
    return time.perf_counter() - start, r1, r2


_CHILD = """
import json, sys
import sympy as sp
import course_lib as cl
import course_lib.models.furuta
sys.path.insert(0, {here!r})
from bench_check import _one
M, f = (sp.sympify(x) for x in json.loads(sys.stdin.read()))
model = {build}          # built, equations not formed: as after a kernel restart
import time
start = time.perf_counter()
_ = model.eom            # Kane's method (course_lib.eom), which the first check triggers
eom = time.perf_counter() - start
seconds, r1, r2 = _one(M, f, model)
print(json.dumps({{"eom": eom, "check": seconds, "status": r1.status + "/" + r2.status}}))
"""


def cold(name, answer, runs):
    """Median (EOM, check) seconds of the first check in fresh processes (model built)."""
    build, _ = MODELS[name]
    here = str(__import__("pathlib").Path(__file__).resolve().parent)
    code = _CHILD.format(here=here, build=build)
    text = json.dumps([sp.srepr(answer[0]), sp.srepr(answer[1])])
    eoms, checks = [], []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", code], input=text, capture_output=True,
                             text=True, check=True)
        got = json.loads(out.stdout.strip().splitlines()[-1])
        eoms.append(got["eom"])
        checks.append(got["check"])
    return statistics.median(eoms), statistics.median(checks)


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
        _one(M, f, model)
        times = [_one(M, f, model)[0] for _ in range({repeats})]
        out[name + "|" + label] = [statistics.median(times) * 1e3, min(times) * 1e3]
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
    return {tuple(k.split("|")): tuple(v) for k, v in
            json.loads(out.stdout.strip().splitlines()[-1]).items()}


def main(repeats=15, cold_runs=3, baseline=None, models=None):
    import course_lib.models.furuta  # noqa: F401 - cl.models.furuta in MODELS
    from course_lib.check.reference import clear_cache
    base_warm = dict(BASELINE_WARM_MS)
    rows = []
    for name, (build, inertia) in MODELS.items():
        if models is not None and name not in models:
            continue
        if baseline is not None:
            base_warm.update(baseline_warm(baseline, repeats, name))
        model = eval(build, {"cl": cl})  # noqa: S307 - the table above
        _ = model.eom  # the derivation is not part of "first" and "warm"
        for label, (M, f) in _answers(model, inertia).items():
            clear_cache()  # reference and mutations rebuilt
            first, r1, r2 = _one(M, f, model)
            times = [_one(M, f, model)[0] for _ in range(repeats)]
            found = ", ".join(filter(None, [r1.details.get("matched"), r2.details.get("matched")]))
            warm, fastest = statistics.median(times) * 1e3, min(times) * 1e3
            base = base_warm.get((name, label))
            base, base_min = base if isinstance(base, tuple) else (base, None)
            eom, cold_check = cold(name, (M, f), cold_runs)
            rows.append((name, label, f"{r1.status}/{r2.status}", found or "-",
                         f"{(eom + cold_check) * 1e3:.0f}", f"{eom * 1e3:.0f}",
                         f"{cold_check * 1e3:.0f}", f"{first * 1e3:.1f}",
                         f"{warm:.1f}", f"{base:.1f}" if base else "-",
                         f"{warm / base:.2f}" if base else "-",
                         f"{fastest / base_min:.2f}" if base_min else "-"))
    head = ("model", "answer", "M/forcing", "diagnosis", "cold [ms]", "of which EOM",
            "cold check", "first [ms]", "warm [ms]", "baseline warm", "ratio",
            "ratio of min")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    line = "  ".join(f"{{:<{w}}}" if i < 4 else f"{{:>{w}}}" for i, w in enumerate(widths))
    print(line.format(*head))
    print(line.format(*["-" * w for w in widths]))
    for r in rows:
        print(line.format(*r))


if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--smoke" in argv:      # every code path once, on the smallest model (tests/test_benchmarks.py)
        main(1, 1, models=("double pendulum",))
        sys.exit(0)
    base_dir = None
    if "--baseline" in argv:
        i = argv.index("--baseline")
        base_dir = argv[i + 1]
        del argv[i:i + 2]
    main(*[int(a) for a in argv[:2]], baseline=base_dir)
