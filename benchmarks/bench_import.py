"""How long ``import course_lib`` takes, against the floor it stands on, in fresh processes.

The floor is ``import sympy.physics.mechanics, scipy.integrate``: what course_lib cannot do
without. Each run starts a fresh interpreter for each command, in turn (ours, floor, ours, ...,
and the baseline revision's course_lib when ``--baseline REV`` is given), so that a change of the
machine's load falls on all of them alike; the table gives medians of the runs and the median of
the pair-by-pair margin ``ours - floor``. Target: margin <= 0.2 s (issue 23).

Two rows per command, because Python's bytecode cache decides much of the cost:

* ``bytecode cached`` -- every module's compiled bytecode in a cache (a fresh
  ``PYTHONPYCACHEPREFIX`` folder, filled by one run that is not counted): what a kernel sees on
  an installed course, where Python writes the cache on first import;
* ``compiled``        -- ``PYTHONDONTWRITEBYTECODE=1`` and no cache for course_lib (the
  site-packages of sympy and scipy keep theirs, written by pip): every course_lib module is
  compiled from source at each import, as on a machine that sets that variable.

``-X importtime`` gives the columns ``course_lib self`` (the sum of the self times of the
course_lib modules loaded) and ``modules`` (how many). The script fails (status 1) when an
import fails or when ``import course_lib`` loads one of the modules meant to load on first use
(``course_lib._LAZY``).

Run: ``python benchmarks/bench_import.py [--runs N] [--baseline REV]``; ``--smoke`` runs
each command twice.
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import checkout, print_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLOOR = "import sympy.physics.mechanics, scipy.integrate"
_CODE = ("import sys, time; t0 = time.perf_counter(); {stmt}; t1 = time.perf_counter(); "
         "import json; print(json.dumps([t1 - t0, sorted(m for m in sys.modules "
         "if m.startswith('course_lib'))]))")
_LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|\s*(\S+)")


def _once(stmt, env, cwd):
    """(seconds of the import, course_lib self seconds, course_lib modules loaded)."""
    import json
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", _CODE.format(stmt=stmt)],
                          capture_output=True, text=True, env=env, cwd=cwd)
    if done.returncode:
        raise SystemExit(f"{stmt!r} failed:\n{done.stderr[-2000:]}")
    seconds, loaded = json.loads(done.stdout.strip().splitlines()[-1])
    own = sum(int(m.group(1)) for m in map(_LINE.match, done.stderr.splitlines())
              if m and m.group(3).startswith("course_lib"))
    return seconds, own * 1e-6, loaded


def _env(mode, cache, cwd):
    """The environment of one run: the bytecode mode, and the checkout to import from."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPYCACHEPREFIX",
                                                            "PYTHONDONTWRITEBYTECODE")}
    if cwd != str(ROOT):
        env["PYTHONPATH"] = cwd
    if mode == "bytecode cached":
        env["PYTHONPYCACHEPREFIX"] = cache
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="Prints one table: per mode, the floor, ours (and "
                                            "the baseline), medians of interleaved runs.")
    parser.add_argument("--runs", type=int, default=15, help="fresh processes per command and "
                        "mode (default 15)")
    parser.add_argument("--baseline", metavar="REV", default=None,
                        help="also time course_lib of this git revision (e.g. de159af), "
                             "checked out into a temporary folder, in the same runs")
    parser.add_argument("--smoke", action="store_true", help="two runs each (the smoke test)")
    args = parser.parse_args(argv)
    runs = 2 if args.smoke else args.runs
    if runs < 1:
        parser.error(f"--runs {runs}: give at least 1 run")
    import course_lib
    lazy = set(course_lib._LAZY)   # the face's own table of what loads on first use

    with tempfile.TemporaryDirectory() as tmp:
        commands = {"floor": (FLOOR, str(ROOT)), "ours": ("import course_lib", str(ROOT))}
        if args.baseline:
            base = checkout(args.baseline, Path(tmp) / "baseline")
            commands[f"baseline {args.baseline}"] = ("import course_lib", str(base))
        rows, bad = [], []
        for mode in ("bytecode cached", "compiled"):
            cache = str(Path(tmp) / "pycache")
            samples = {name: [] for name in commands}
            for stmt, cwd in commands.values():   # one uncounted run each: fills the cache
                _once(stmt, _env(mode, cache, cwd), cwd)
            for _ in range(runs):
                for name, (stmt, cwd) in commands.items():
                    samples[name].append(_once(stmt, _env(mode, cache, cwd), cwd))
            early = {m.split(".")[1] for m in samples["ours"][-1][2] if m.count(".") >= 1} & lazy
            bad += [f"{mode}: import course_lib loaded course_lib.{m}" for m in sorted(early)]
            floor = [s[0] for s in samples["floor"]]
            for name, got in samples.items():
                times = [s[0] for s in got]
                margin = statistics.median(t - f for t, f in zip(times, floor))
                rows.append((mode, name, f"{statistics.median(times):.2f}",
                             "-" if name == "floor" else f"{margin:+.2f}",
                             f"{statistics.median(s[1] for s in got) * 1e3:.0f}",
                             str(len(got[-1][2]))))
    head = ("bytecode", "import", "median [s]", "margin over floor [s]", "course_lib self [ms]",
            "modules")
    print(f"{runs} interleaved runs per command; load average {os.getloadavg()[0]:.1f} before, "
          "target margin <= 0.2 s")
    print_table(head, rows, left=2)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    for message in bad:
        print("FAIL:", message)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
