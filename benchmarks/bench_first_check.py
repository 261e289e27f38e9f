"""The first check of every stage, cold: what a student waits for after a kernel restart.

For each solution notebook, a fresh Python process runs the notebook's code cells in order up
to its first cell that calls ``cl.check`` and times that cell alone (everything before it --
the import, building the model, the student's derivation -- is not counted; what the check
needs, the check engine's loading and the model's equations of motion included, is). IPython
magics and shell lines are left out. Python's bytecode is cached (a fresh
``PYTHONPYCACHEPREFIX`` folder, filled by one uncounted run per stage), as in a kernel of an
installed course: without it, the check engine's ~30 modules would be compiled from source
inside the first check (``import course_lib`` leaves them to it). ``--baseline REV`` runs the same cells against course_lib
of a git revision (default ``de159af``, the previous landing), checked out into a temporary
folder, stage by stage beside ours. Target: <= 1 s for every stage (issue 23).

Run: ``python benchmarks/bench_first_check.py [--runs N] [--stages 00,04] [--baseline REV]``;
``--smoke`` runs stage 00 once, without the baseline. Exit status 1 when the two disagree on
the check's status.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import checkout, report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, sys, time
cells = json.loads(sys.stdin.read())
ns = {"__name__": "__main__"}
for source in cells[:-1]:
    exec(compile(source, "<cell>", "exec"), ns)
start = time.perf_counter()
exec(compile(cells[-1], "<cell>", "exec"), ns)
seconds = time.perf_counter() - start
from course_lib.check import REGISTRY
statuses = [r["status"] for r in REGISTRY]   # the checks with a question id, as recorded
print(json.dumps({"seconds": seconds, "statuses": statuses}))
"""


def cells_to_first_check(notebook):
    """The code cells of ``notebook`` up to its first check, magics and shell lines removed."""
    import nbformat
    nb = nbformat.read(notebook, as_version=4)
    out = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        lines = [ln for ln in cell.source.splitlines() if not ln.lstrip().startswith(("%", "!"))]
        out.append("\n".join(lines))
        if "cl.check." in cell.source:
            return out, cell.get("id", "?")
    raise SystemExit(f"{notebook.name} calls no cl.check: nothing to time")


def first_check(cells, directory=None, cache=None):
    """Seconds and recorded statuses of the last cell, run after the others in a fresh process
    (course_lib of ``directory`` if given; Python's bytecode cached in ``cache`` if given)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    if cache:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(cache)
    if directory:
        env["PYTHONPATH"] = str(directory)
    done = subprocess.run([sys.executable, "-c", _CHILD], input=json.dumps(cells), text=True,
                          capture_output=True, env=env, cwd=directory or ROOT / "solutions")
    if done.returncode:
        raise SystemExit(f"the cells failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1, help="fresh processes per stage")
    parser.add_argument("--stages", default=None, help="comma-separated stage numbers (00,04)")
    parser.add_argument("--baseline", metavar="REV", default="de159af",
                        help="git revision run beside ours ('none' to leave it out)")
    parser.add_argument("--smoke", action="store_true", help="stage 00 once, no baseline")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs needs at least 1")
    if args.smoke:
        args.runs, args.stages, args.baseline = 1, "00", "none"
    books = sorted((ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))
    if args.stages:
        wanted = set(args.stages.split(","))
        unknown = wanted - {b.name[:2] for b in books}
        if unknown:
            parser.error(f"--stages: no solution notebook for {sorted(unknown)}; stages are "
                         f"{', '.join(b.name[:2] for b in books)}")
        books = [b for b in books if b.name[:2] in wanted]
    rows, bad = [], []
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = None if args.baseline == "none" else checkout(args.baseline, tmp)
        for book in books:
            cells, cell_id = cells_to_first_check(book)
            ours, theirs = [], []
            cache = Path(tmp) / "pycache"
            first_check(cells, cache=cache)        # uncounted: fills the bytecode cache
            if base:
                first_check(cells, base, cache)
            for _ in range(args.runs):   # interleaved, ours then the baseline's
                ours.append(first_check(cells, cache=cache))
                if base:
                    theirs.append(first_check(cells, base, cache))
            mine = statistics.median(r["seconds"] for r in ours)
            other = statistics.median(r["seconds"] for r in theirs) if theirs else None
            if theirs and ours[-1]["statuses"] != theirs[-1]["statuses"]:
                bad.append(f"{book.name}: ours {ours[-1]['statuses']}, baseline "
                           f"{theirs[-1]['statuses']}")
            rows.append((book.name[:2], cell_id, ",".join(ours[-1]["statuses"]) or "-",
                         f"{mine:.2f}", "-" if other is None else f"{other:.2f}"))
    head = ("stage", "cell", "status", "first check [s]", f"baseline {args.baseline} [s]")
    return report(f"{args.runs} run(s) per stage; load average {load_before:.1f} before, "
                  f"{os.getloadavg()[0]:.1f} after; target <= 1 s", head, rows, bad, left=3,
                  failure="STATUSES DIFFER")


if __name__ == "__main__":
    sys.exit(main())
