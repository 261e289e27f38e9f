"""Speed of one mass-matrix-plus-forcing check, diagnosis included.

For each model, three student answers (each a mass matrix and a forcing vector, in plain symbols
and expanded, as a hand derivation gives them):

* ``right``      -- both correct;
* ``diagnosed``  -- a classic mistake: link 2's rotational inertia forgotten in M and the forcing
                    given with the opposite sign (each check finds and names its mistake);
* ``unexplained``-- a wrong term that matches no mistake (the check tries every mutation and every
                    pair of mistakes, then names the entries and the symbols they involve).

``first`` is the first check on a freshly built model (the model's own derivation excluded: it is
done before timing): the reference, the sample points and the mutations it needs are computed
then and cached. ``median`` is the median over repeated checks, what a student sees from the
second check on and what the grader pays per submission. Targets: <= 100 ms for the Furuta
pendulum, <= 300 ms for the 4-link chain (median, diagnosis included).

Run: ``python benchmarks/bench_check.py [repeats]``
"""
from __future__ import annotations

import statistics
import sys
import time

import sympy as sp

import course_lib as cl
from course_lib import check
from course_lib.check import reference as _reference


def _models():
    out = [("double pendulum", lambda: cl.double_pendulum(), "I2"),
           ("4-link chain", lambda: cl.pendulum_chain(4), "I2")]
    try:
        from course_lib.models.furuta import furuta_pendulum
        out.insert(1, ("Furuta pendulum", lambda: furuta_pendulum(), None))
    except ImportError:
        print("(course_lib.models.furuta not available: Furuta row skipped)")
    return out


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


def main(repeats=15):
    rows = []
    for name, build, inertia in _models():
        model = build()
        _ = model.eom  # the derivation is not part of the check
        for label, (M, f) in _answers(model, inertia).items():
            _reference._BY_KEY.clear()  # cold: reference and mutations rebuilt
            first, r1, r2 = _one(M, f, model)
            times = [_one(M, f, model)[0] for _ in range(repeats)]
            found = ", ".join(filter(None, [r1.details.get("matched"), r2.details.get("matched")]))
            rows.append((name, label, f"{r1.status}/{r2.status}", found or "-", first * 1e3,
                         statistics.median(times) * 1e3))
    head = ("model", "answer", "M/forcing", "diagnosis", "first [ms]", "median [ms]")
    widths = [max(len(str(r[i])) if i < 4 else 10 for r in rows + [head]) for i in range(6)]
    line = "  ".join(f"{{:<{w}}}" if i < 4 else f"{{:>{w}}}" for i, w in enumerate(widths))
    print(line.format(*head))
    print(line.format(*["-" * w for w in widths]))
    for r in rows:
        print(line.format(*r[:4], f"{r[4]:.1f}", f"{r[5]:.1f}"))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 15)
