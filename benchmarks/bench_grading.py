"""Grading speed: warm kernels (forked from a template in each sandbox) against cold ones.

::

    .venv/bin/python benchmarks/bench_grading.py [--n 40] [--workers N] [--repeat 3] [--smoke]

The submissions are made from ``solutions/02_double_pendulum.ipynb``: right ones (the solution's
answers, some written out by hand instead of ``sp.simplify``), wrong ones (link 2's inertia
multiplied by theta2_dot alone, gravity sign, a missing term) and broken ones (malformed JSON, a
syntax error, ``os._exit``, an infinite loop, the unanswered exercise, another assignment). The
assignment is read once (its cache is warm for every run); each run grades the same folder into
a fresh output folder, with bubblewrap where it works.

Two routes, interleaved run by run so that both see the same load on the machine: ``cold``
(every kernel a new sandboxed process with its own imports: the grader before warm kernels,
``grade_batch(warm=False)``) and ``warm`` (the default: a template per worker sandbox imports
once and forks each kernel, :mod:`course_lib.grading.template`). Printed for the default worker
count (the machine's CPUs) and for one worker: the median over ``--repeat`` runs of wall time per
submission, the median of the records' own per-submission time, the warm/cold ratio, and
whether the gradebooks are identical, and the CPU seconds per submission of the grader and all
its descendants (which the load of other work on the machine does not inflate). ``--smoke``
grades 2 submissions once per route (CI).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
#: the target of issue 10, s per submission with 2 workers on 2 cores
TARGET = 1.5
SOLUTION = ROOT / "solutions" / "02_double_pendulum.ipynb"
OTHER = ROOT / "exercises" / "00_getting_started.ipynb"

HAND_M = ("M = sp.Matrix([[I1 + I2 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*sp.cos(theta2_)), "
          "I2 + m2*(a2**2 + L1*a2*sp.cos(theta2_))], [I2 + m2*(a2**2 + L1*a2*sp.cos(theta2_)), "
          "I2 + m2*a2**2]])")
WRONG_M = ("M = sp.Matrix([[I1 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*sp.cos(theta2_)), "
           "m2*(a2**2 + L1*a2*sp.cos(theta2_))], [m2*(a2**2 + L1*a2*sp.cos(theta2_)), "
           "I2 + m2*a2**2]])")


def _strip_hidden(source: str) -> str:
    return re.sub(r"### BEGIN HIDDEN TESTS.*?### END HIDDEN TESTS\n?", "", source, flags=re.S)


def _base(fix_imports: bool):
    nb = nbformat.read(SOLUTION, as_version=4)
    cells = []
    for c in nb.cells:
        if c.cell_type == "code":
            c.source = _strip_hidden(c.source)
            if not c.source.strip():
                continue
            if fix_imports and "import course_lib as cl" in c.source:
                c.source = c.source.replace("import course_lib as cl", "import course_lib as cl\n"
                                            "import course_lib.check, course_lib.viz")
        cells.append(c)
    nb.cells = cells
    return nb


def _replace(nb, old: str, new: str):
    nb = nbformat.from_dict(nbformat.reads(nbformat.writes(nb), as_version=4))
    for c in nb.cells:
        if c.cell_type == "code" and old in c.source:
            c.source = c.source.replace(old, new)
    return nb


def make_submissions(folder: Path, n: int, fix_imports: bool) -> dict:
    """Write ``n`` submissions into ``folder``; returns {kind: count}."""
    base = _base(fix_imports)
    hand = _replace(base, "M = sp.simplify(sp.hessian(cl.to_plain(T), rates))",
                    "theta2_ = sp.Symbol('theta2')\n" + HAND_M)
    wrong_m = _replace(base, "M = sp.simplify(sp.hessian(cl.to_plain(T), rates))",
                       "theta2_ = sp.Symbol('theta2')\n" + WRONG_M)
    wrong_v = _replace(hand, "V = m1 * g * r_G1[1] + m2 * g * r_G2[1]",
                       "V = -(m1 * g * r_G1[1] + m2 * g * r_G2[1])")
    syntax = _replace(hand, "omega2 = ", "omega2 = (")
    exit_ = _replace(hand, "cl.check.equations(", "import os; os._exit(1)\ncl.check.equations(")
    loop = _replace(hand, "cl.check.equations(", "while True:\n    pass\ncl.check.equations(")
    exercise = nbformat.read(ROOT / "exercises" / "02_double_pendulum.ipynb", as_version=4)
    if fix_imports:
        exercise = _replace(exercise, "import course_lib as cl",
                            "import course_lib as cl\nimport course_lib.check, course_lib.viz")
    kinds = [("right", base), ("right_by_hand", hand), ("wrong_inertia", wrong_m),
             ("wrong_gravity", wrong_v), ("right_by_hand", hand), ("wrong_inertia", wrong_m),
             ("unanswered", exercise), ("syntax_error", syntax), ("right_by_hand", hand),
             ("os_exit", exit_), ("malformed", None), ("right", base), ("wrong_inertia", wrong_m),
             ("right_by_hand", hand), ("other_assignment", "other"), ("right_by_hand", hand),
             ("wrong_gravity", wrong_v), ("right_by_hand", hand), ("unanswered", exercise),
             ("infinite_loop", loop)]
    counts: dict = {}
    for i in range(n):
        kind, nb = kinds[i % len(kinds)]
        if kind == "infinite_loop" and i >= len(kinds):
            kind, nb = "right_by_hand", hand  # one loop per batch is plenty
        counts[kind] = counts.get(kind, 0) + 1
        path = folder / f"s{i:03d}_{kind}.ipynb"
        if nb is None:
            path.write_text(nbformat.writes(hand)[:5000], encoding="utf-8")
        elif nb == "other":
            path.write_bytes(OTHER.read_bytes())
        else:
            nbformat.write(nb, path)
    return counts


class CpuMeter(threading.Thread):
    """CPU seconds of this process and of all its descendants while it runs, read from /proc
    every ``period`` s (a sandboxed process is killed, not reaped by us, so ``getrusage`` would
    miss it; each process counts with the last value read, so the last ``period`` of each one is
    missed, alike for both routes). The meter's own CPU is left out."""

    def __init__(self, period=0.2):
        super().__init__(daemon=True)
        self.period, self.seen, self.own = period, {}, 0.0
        self.tick = os.sysconf("SC_CLK_TCK")
        self.halt = threading.Event()

    def sample(self):
        stats = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as fh:
                        fields = fh.read().rsplit(")", 1)[1].split()
                except (OSError, IndexError):
                    continue
                stats[int(entry)] = (int(fields[1]), int(fields[11]) + int(fields[12]), fields[19])
        me, tree = os.getpid(), {os.getpid()}
        grew = True
        while grew:
            new = {pid for pid, (ppid, _, _) in stats.items() if ppid in tree and pid not in tree}
            tree |= new
            grew = bool(new)
        for pid in tree - {me}:
            _, ticks, start = stats[pid]
            self.seen[(pid, start)] = ticks / self.tick

    def run(self):
        while not self.halt.wait(self.period):
            self.sample()
        self.own = time.thread_time()

    def stop(self) -> float:
        self.sample()
        self.halt.set()
        self.join()
        return sum(self.seen.values())


def _self_cpu():
    me = resource.getrusage(resource.RUSAGE_SELF)
    return me.ru_utime + me.ru_stime


def _run(subs, assignment, out, *, workers, limits, warm):
    """``(wall s per submission, median record s, summary, gradebook text, CPU s per
    submission)`` of one batch."""
    from course_lib.grading import grade_batch
    meter = CpuMeter()
    t0, c0 = time.perf_counter(), _self_cpu()
    meter.start()
    summary = grade_batch(subs, assignment, out, workers=workers, limits=limits, progress=False,
                          warm=warm)
    wall = time.perf_counter() - t0
    others = meter.stop()
    cpu = _self_cpu() - c0 - meter.own + others
    totals = [json.loads(p.read_text())["timings"].get("total")
              for p in (out / "records").glob("*.json")]
    totals = [t for t in totals if isinstance(t, (int, float))]
    return (wall / summary.total, statistics.median(totals) if totals else float("nan"), summary,
            (out / "gradebook.csv").read_text(), cpu / summary.total)


def main(argv=None) -> int:
    from course_lib.grading import AssignmentError, Limits, load_assignment
    from course_lib.grading.sandbox import find_sandbox
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=40)
    p.add_argument("--workers", type=int, default=os.cpu_count())
    p.add_argument("--repeat", type=int, default=3, help="runs per route and worker count")
    p.add_argument("--cell-timeout", type=float, default=20.0)
    p.add_argument("--serial", action=argparse.BooleanOptionalAction, default=True,
                   help="also grade with one worker (default: yes)")
    p.add_argument("--smoke", action="store_true", help="2 submissions, one worker, one run")
    args = p.parse_args(argv)
    if args.smoke:
        args.n, args.workers, args.repeat, args.serial = 2, 1, 1, False
    root = Path(tempfile.mkdtemp(prefix="bench-grading-"))
    limits = Limits(cell_timeout=args.cell_timeout, timeout=120)
    solution, fix = SOLUTION, False
    try:
        assignment = load_assignment(solution, cache_dir=root / "cache")
    except AssignmentError as exc:
        if "has no attribute" not in str(exc):
            raise
        # course_lib/__init__ does not import .check/.viz yet: grade a copy that imports them
        print(f"note: {exc}; benchmarking a copy of the solution that imports them",
              file=sys.stderr)
        fix = True
        solution = root / "solutions" / SOLUTION.name
        solution.parent.mkdir()
        nb = nbformat.read(SOLUTION, as_version=4)
        nb = _replace(nb, "import course_lib as cl",
                      "import course_lib as cl\nimport course_lib.check, course_lib.viz")
        nbformat.write(nb, solution)
        assignment = load_assignment(solution, cache_dir=root / "cache")
    subs = root / "submissions"
    subs.mkdir()
    counts = make_submissions(subs, args.n, fix)
    print(f"{args.n} submissions: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    box = find_sandbox("auto")
    routes = [("cold", False), ("warm", None)] if box.confined else [("cold", False)]
    if not box.confined:
        print(f"no confining sandbox here ({box.note}): warm kernels need bubblewrap; "
              "only the cold route is measured", file=sys.stderr)
    counts_w = [args.workers] + ([1] if args.serial and args.workers != 1 else [])
    results: dict = {}
    load0 = os.getloadavg()[0]
    for rep in range(args.repeat):
        for workers in counts_w:
            order = routes if rep % 2 == 0 else routes[::-1]  # neither route always goes first
            for name, warm in order:
                out = root / f"out-{name}-{workers}-{rep}"
                results.setdefault((workers, name), []).append(
                    _run(subs, assignment, out, workers=workers, limits=limits, warm=warm))
    summary = next(iter(results.values()))[0][2]
    print(f"\nsandbox: {summary.sandbox}")
    print("| workers | kernels | submissions | runs | s per submission (median) | record s "
          "(median) | ratio warm/cold | CPU s per submission | CPU / cores | need review | "
          "same gradebook as cold |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for workers in counts_w:
        cold = statistics.median(r[0] for r in results[(workers, "cold")])
        for name, _ in routes:
            runs = results[(workers, name)]
            per = statistics.median(r[0] for r in runs)
            rec = statistics.median(r[1] for r in runs)
            same = all(r[3] == results[(workers, "cold")][0][3] for r in runs)
            cpu = statistics.median(r[4] for r in runs)
            print(f"| {workers} | {name} | {runs[0][2].total} | {len(runs)} | {per:.2f} | "
                  f"{rec:.2f} | {per / cold:.2f} | {cpu:.2f} | "
                  f"{cpu / min(workers, os.cpu_count() or 1):.2f} | {runs[0][2].needs_review} | "
                  f"{'yes' if same else 'NO'} |")
    print(f"\ntarget (issue 10): <= {TARGET} s per submission with 2 workers on 2 cores; "
          "'CPU / cores' is what the wall time would be on an otherwise idle machine with every "
          "core busy (CPU of the grader and of every worker, sandbox, template and kernel)")
    print(f"(cpus: {os.cpu_count()}; load average at the end {os.getloadavg()[0]:.1f}, at the "
          f"start {load0:.1f}: other work on the machine inflates the times; outputs in {root})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
