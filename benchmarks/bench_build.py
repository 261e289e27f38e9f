"""Seconds to build a compiled right-hand side: ``codegen.numeric(backend="c")`` against PyDy's Cython.

For the pendulum chains (``cl.pendulum_chain(n)``, the double pendulum at n = 2), in one run and
one table, medians over ``--repeat`` interleaved rounds (the equations are derived once per size,
outside the timings, and shared by both builders):

* ``derive``: ``model.eom`` plus the model's outputs and energies (SymPy mechanics; once);
* ``ours cold``: ``NumericModel(eom, backend="c")`` with an empty compiled-code cache and no
  program kept in memory, split into ``emit`` (cse and printing of the Python and C) and
  ``cc`` (the C compiler and loading the library);
* ``ours all``: ``ours cold`` plus the first call of ``mass_matrix``, ``forcing``, ``energy``
  and ``outputs`` (generated when first used);
* ``ours hit``: the same build in a fresh process's position (no program kept in memory) with the
  library already in the cache directory: the cross-process cache hit;
* ``PyDy``: ``generate_ode_function(forcing, q, u, constants, mass_matrix=M,
  coordinate_derivatives=u, generator="cython")`` (its cse, C and Cython code, Cython and the C
  compiler; PyDy compiles afresh every time).

Target (issue 23, item 4): ``ours cold`` no slower than ``PyDy`` at 8 links; the last column is
that ratio. Every built function is first checked against the generated Python.

Run: ``.venv/bin/python benchmarks/bench_build.py [--sizes 4 8] [--repeat 3] [--no-pydy]``
(CI smoke: ``--smoke``, the double pendulum once).
"""
import argparse
import importlib
import os
import statistics
import tempfile
import time

import numpy as np

import course_lib as cl
from course_lib import codegen
from course_lib.codegen import compiled

EMITTER = importlib.import_module("course_lib.codegen.emit")   # (codegen.emit is the function)


def model_of(n):
    return cl.double_pendulum() if n == 2 else cl.pendulum_chain(n)


def forget_in_memory():
    """What a fresh process does not have: the programs emit keeps and the loaded libraries."""
    EMITTER._CORES.clear()
    compiled._LOADED.clear()


def ours(model, cache):
    os.environ[compiled.CACHE_ENV] = cache
    forget_in_memory()
    start = time.perf_counter()
    f = codegen.NumericModel(model.eom, model=model, backend="c", name=model.name)
    total = time.perf_counter() - start
    x = np.linspace(0.2, 1.1, f.nq + f.n)
    p = f.params()
    f.mass_matrix(x, p), f.forcing(0.0, x, None, p), f.energy(x, p), f.outputs(0.0, x, None, p)
    every = time.perf_counter() - start
    return f, total, f.timings["emit"], f.timings["compile"], every


def pydy(model):
    from pydy.codegen.ode_function_generators import generate_ode_function
    s = model.system
    start = time.perf_counter()
    fn = generate_ode_function(s.forcing, s.q, s.u, [p.symbol for p in model.parameters],
                               mass_matrix=s.mass_matrix, coordinate_derivatives=s.u,
                               generator="cython")
    return (lambda t, x, r, p: fn(x, t, p)), time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8])
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds (median)")
    ap.add_argument("--no-pydy", action="store_true", help="skip PyDy's Cython build")
    ap.add_argument("--smoke", action="store_true",
                    help="every code path at the smallest size: --sizes 2 --repeat 1")
    args = ap.parse_args()
    if args.smoke:
        args.sizes, args.repeat = [2], 1
    saved = os.environ.get(compiled.CACHE_ENV)
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows = []
    try:
        for n in args.sizes:
            model = model_of(n)
            start = time.perf_counter()
            _ = model.eom, model.outputs, model.eom.kinetic_energy, model.eom.potential_energy
            derive = time.perf_counter() - start
            cols = {k: [] for k in ("ours cold", "emit", "cc", "ours all", "ours hit", "PyDy")}
            x = np.linspace(0.2, 1.1, 2 * n) * np.resize([1.0, -1.0], 2 * n)
            p = model.parameter_values()
            ref = codegen.numeric(model, backend="python").rhs(0.0, x, None, p)
            for _ in range(args.repeat):
                with tempfile.TemporaryDirectory(prefix="bench_build_") as cache:
                    f, total, emit_s, cc_s, every = ours(model, cache)
                    cols["ours cold"].append(total)
                    cols["emit"].append(emit_s)
                    cols["cc"].append(cc_s)
                    cols["ours all"].append(every)
                    np.testing.assert_allclose(f.rhs(0.0, x, None, p), ref, rtol=1e-10, atol=1e-12)
                    if not args.no_pydy:
                        fn, seconds = pydy(model)
                        cols["PyDy"].append(seconds)
                        np.testing.assert_allclose(fn(0.0, x, None, p), ref, rtol=1e-10,
                                                   atol=1e-12)
                    before = {q.name: q.stat().st_mtime_ns for q in compiled.cache_dir().iterdir()}
                    g, hit, *_ = ours(model, cache)
                    after = {q.name: q.stat().st_mtime_ns for q in compiled.cache_dir().iterdir()}
                    assert after == before, "the cache was not hit: the library was compiled again"
                    cols["ours hit"].append(hit)
                    np.testing.assert_allclose(g.rhs(0.0, x, None, p), ref, rtol=1e-10, atol=1e-12)
            rows.append((model.name, n, derive, {k: statistics.median(v) for k, v in cols.items() if v}))
    finally:
        if saved is None:
            os.environ.pop(compiled.CACHE_ENV, None)
        else:
            os.environ[compiled.CACHE_ENV] = saved
    names = ["derive", "ours cold", "emit", "cc", "ours all", "ours hit", "PyDy"]
    head = f"{'build, s (median of ' + str(args.repeat) + ')':<24} | {'n':>2} | " + \
        " | ".join(f"{c:>9}" for c in names) + f" | {'cold/PyDy':>9}"
    print(head)
    print("-" * len(head))
    for name, n, derive, med in rows:
        cells = [f"{derive:>9.2f}"] + [f"{med[c]:>9.2f}" if c in med else f"{'-':>9}"
                                       for c in names[1:]]
        ratio = f"{med['ours cold'] / med['PyDy']:>9.2f}" if "PyDy" in med else f"{'-':>9}"
        print(f"{name[:24]:<24} | {n:>2} | " + " | ".join(cells) + f" | {ratio}")
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\nload average (1 min) {load0:.1f} before, {load1:.1f} after, on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
