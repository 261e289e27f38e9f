"""CPU seconds of whole simulations: ``cl.simulate`` (the compiled RK45 loop) against solve_ivp.

For the pendulum chains (``cl.pendulum_chain(n)``, default the 6-link chain), ``--duration`` s
(default 10) from a released state at ``rtol`` 1e-8, ``atol`` 1e-10, in one run and one table,
medians over ``--repeat`` interleaved rounds:

* ``ours``: ``cl.simulate(model, x0, t_span)``: RK45 as one C loop around the compiled rhs
  (:mod:`course_lib.codegen.adaptive`), the integration's process time (``res.cpu_time``);
* ``ours total``: the whole ``cl.simulate`` call, wall clock, with the energies and the declared
  outputs at every sample (generated Python; what a notebook waits for);
* ``ivp + our C``: ``cl.simulate(..., compiled=False)``: ``scipy.integrate.solve_ivp`` calling
  the same compiled rhs through ctypes (``res.cpu_time``);
* ``ivp + PyDy``: ``solve_ivp(lambda t, x: f(x, t, p), ...)`` with PyDy's Cython rhs
  (``generate_ode_function(..., generator="cython")``), process time: the anchor.

Target (issue 23, item 5): ``ivp + PyDy`` / ``ours`` >= 20 at 6 links. Before timing, the three
runs are checked to agree over the first 0.5 s (to 1e-3 of the largest angle, printed: the chain
is chaotic, so runs whose rhs differ in round-off take other steps and part by their own errors,
amplified about e-fold every 0.1 s; ours and solve_ivp on our C take the same steps), and the
drift of T + V over the whole run (the chain is undamped) is printed for each (below 1e-4 of
itself); so is ``nfev``.

Run: ``.venv/bin/python benchmarks/bench_simulate.py [--sizes 4 6] [--duration 10] [--repeat 5]
[--no-pydy]`` (CI smoke: ``--smoke``, the 3-link chain for 0.5 s once, without PyDy).
"""
import argparse
import os
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

import course_lib as cl

RTOL, ATOL = 1e-8, 1e-10


def pydy_rhs(model, p):
    """PyDy's Cython rhs as solve_ivp's ``fun(t, x)`` at parameters ``p``."""
    from pydy.codegen.ode_function_generators import generate_ode_function
    _ = model.eom   # forms the System's equations
    s = model.system
    f = generate_ode_function(s.forcing, s.q, s.u, [q.symbol for q in model.parameters],
                              mass_matrix=s.mass_matrix, coordinate_derivatives=s.u,
                              generator="cython")
    return lambda t, x: f(x, t, p)


def initial_state(n):
    return np.concatenate([0.6 * np.resize([1.0, -0.5], n), np.zeros(n)])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[6])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved rounds (median)")
    ap.add_argument("--no-pydy", action="store_true", help="skip PyDy's Cython rhs")
    ap.add_argument("--smoke", action="store_true",
                    help="every code path at the smallest size: --sizes 3 --duration 0.5 "
                         "--repeat 1 --no-pydy")
    args = ap.parse_args()
    if args.smoke:
        args.sizes, args.duration, args.repeat, args.no_pydy = [3], 0.5, 1, True
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows = []
    for n in args.sizes:
        model = cl.pendulum_chain(n)
        x0, span = initial_state(n), (0.0, args.duration)
        p = model.parameter_values()
        # agreement over the first 0.5 s (the chain is chaotic and stiff: runs whose rhs differ
        # in round-off take other steps and part by their own errors later) and the drift of
        # T + V over the whole run (undamped: an independent measure of each run's accuracy)
        first = (0.0, min(0.5, args.duration))
        te = np.linspace(*first, 11)
        f = cl.codegen.numeric(model)
        check = {"ours": cl.simulate(model, x0, first, rtol=RTOL, atol=ATOL, t_eval=te).x,
                 "ivp + our C": cl.simulate(model, x0, first, rtol=RTOL, atol=ATOL, t_eval=te,
                                            compiled=False).x}
        whole = {"ours": cl.simulate(model, x0, span, rtol=RTOL, atol=ATOL, outputs=False).x,
                 "ivp + our C": cl.simulate(model, x0, span, rtol=RTOL, atol=ATOL,
                                            outputs=False, compiled=False).x}
        fn = None
        if not args.no_pydy:
            fn = pydy_rhs(model, p)
            check["ivp + PyDy"] = solve_ivp(fn, first, x0, t_eval=te, rtol=RTOL, atol=ATOL).y.T
            whole["ivp + PyDy"] = solve_ivp(fn, span, x0, rtol=RTOL, atol=ATOL).y.T
        scale = np.max(np.abs(check["ivp + our C"][:, :n]))
        agree = {}
        for name, xs in check.items():
            err = np.max(np.abs(xs - check["ivp + our C"]))
            # 1e-3: a wrong model parts by order one; right ones by their own errors, which this
            # chaotic chain amplifies about e-fold every 0.1 s
            assert err < 1e-3 * scale, f"{name} disagrees by {err:.3g} in the first {first[1]} s"
            agree[name] = err / scale
        errors = {}
        for name, xs in whole.items():
            E = np.array([sum(f.energy(xi, p)) for xi in xs])
            errors[name] = float(np.max(np.abs(E - E[0])) / abs(E[0]))
        for name, err in errors.items():
            # a sanity bound (the same physics); each run's drift is printed
            assert err < 1e-4, f"{name}: T + V drifts by {err:.3g} of itself"
        samples = {k: [] for k in ("ours", "ours total", "ivp + our C", "ivp + PyDy")}
        nfev = {}
        for _ in range(args.repeat):
            start = time.perf_counter()
            res = cl.simulate(model, x0, span, rtol=RTOL, atol=ATOL)
            samples["ours total"].append(time.perf_counter() - start)
            samples["ours"].append(res.cpu_time)
            nfev["ours"] = res.nfev
            res = cl.simulate(model, x0, span, rtol=RTOL, atol=ATOL, outputs=False,
                              compiled=False)
            samples["ivp + our C"].append(res.cpu_time)
            nfev["ivp + our C"] = res.nfev
            if fn is not None:
                start = time.process_time()
                sol = solve_ivp(fn, span, x0, rtol=RTOL, atol=ATOL)
                samples["ivp + PyDy"].append(time.process_time() - start)
                nfev["ivp + PyDy"] = sol.nfev
        rows.append((model.name, n, {k: statistics.median(v) for k, v in samples.items() if v},
                     nfev, errors, agree))
    names = ["ours", "ours total", "ivp + our C", "ivp + PyDy"]
    head = (f"{f'{args.duration:g} s simulated, CPU s (median of {args.repeat})':<36} | {'n':>2} | "
            + " | ".join(f"{c:>11}" for c in names) + f" | {'PyDy/ours':>9} | {'C/ours':>7}")
    print(head)
    print("-" * len(head))
    for name, n, med, nfev, errors, agree in rows:
        cells = [f"{med[c]:>11.4f}" if c in med else f"{'-':>11}" for c in names]
        pydy = f"{med['ivp + PyDy'] / med['ours']:>9.1f}" if "ivp + PyDy" in med else f"{'-':>9}"
        print(f"{name[:36]:<36} | {n:>2} | " + " | ".join(cells) + f" | {pydy} | "
              f"{med['ivp + our C'] / med['ours']:>7.1f}")
        print(f"{'':<36} | {'':>2} | nfev: " + ", ".join(f"{k} {v}" for k, v in nfev.items()))
        print(f"{'':<36} | {'':>2} | max |x - x(ivp + our C)| / max |q| over 0-0.5 s: " +
              ", ".join(f"{k} {v:.1e}" for k, v in agree.items()))
        print(f"{'':<36} | {'':>2} | max |T + V - E0| / |E0|: " +
              ", ".join(f"{k} {v:.1e}" for k, v in errors.items()))
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\nrtol {RTOL:g}, atol {ATOL:g}; load average (1 min) {load0:.1f} before, {load1:.1f} "
          f"after, on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
