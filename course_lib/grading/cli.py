"""``course grade``: the command line of the grader (wired into :mod:`course_lib.cli`).

::

    course grade SUBMISSIONS --assignment solutions/02_double_pendulum.ipynb --out grades/02
                 [--workers N] [--regrade] [--cell-timeout S] [--timeout S] [--memory MB]
                 [--dask ADDRESS] [--sandbox auto|bwrap|none] [--unsandboxed-parallel]
                 [--copied review|zero] [--manual scores.csv] [--quiet]
    course grade --check-sandbox [--sandbox auto|bwrap|none]
    course grade --report OUT
    course grade [SUBMISSIONS] --assignment SOLUTION --out OUT --manual scores.csv

``--manual scores.csv`` merges an instructor's scores of the manually graded (rubric) items
(:mod:`.manual`: columns ``student, item, points, comment``) into OUT's records, feedback and
gradebook, after grading SUBMISSIONS when they are given; a CSV with a wrong row (unknown student
or item, points above the item's maximum, a missing column) is refused with every such row named,
and nothing in OUT changes. Until then the gradebook shows ``manual: pending`` for each item, and
``OUT/manual_template.csv`` lists the rows to fill in.

Every batch writes ``OUT/report.html``, the class report (:mod:`.classreport`); ``--report OUT``
builds it again from ``OUT/records`` alone (those of the students ``OUT/gradebook.csv`` lists,
when there is one) and grades nothing.

Exit status: 0 when the batch ran (whatever the grades; see the gradebook's status column),
2 when the assignment, the submissions or the options cannot be used (``--report``: when OUT
holds no records folder). ``--check-sandbox`` exits
0 when every isolation probe held, 1 when one did not (:mod:`.selftest`).
"""
from __future__ import annotations

import argparse
import sys

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``course grade`` to ``parser``."""
    from .kernels import Limits
    d = Limits()  # the one definition of the defaults (the exercises' headers state them too)
    parser.add_argument("submissions", nargs="?",
                        help="folder of submissions: one notebook per student (student id = "
                             "file name), or one folder per student")
    parser.add_argument("--assignment",
                        help="the solution notebook that defines the assignment (required)")
    parser.add_argument("--out", help="output folder: gradebook.csv, report.html, records/, "
                                      "feedback/ (required)")
    parser.add_argument("--workers", type=int, default=None,
                        help="submissions graded at once (default: the number of CPUs)")
    parser.add_argument("--regrade", action="store_true",
                        help="grade again submissions that are already graded")
    parser.add_argument("--cell-timeout", type=float, default=d.cell_timeout, metavar="S",
                        help=f"wall-time limit of one cell, s (default {d.cell_timeout:g}; "
                             "the exercises' headers state it)")
    parser.add_argument("--timeout", type=float, default=d.timeout, metavar="S",
                        help=f"wall-time limit of one notebook, s (default {d.timeout:g})")
    parser.add_argument("--memory", type=int, default=d.memory_mb, metavar="MB",
                        help=f"memory limit of a kernel, MB (default {d.memory_mb})")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="grade on this running Dask scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--sandbox", choices=("auto", "bwrap", "none"), default="auto",
                        help="how each kernel is confined: bubblewrap (auto: when it works "
                             "here) or none")
    parser.add_argument("--unsandboxed-parallel", action="store_true",
                        help="without a sandbox, still grade several submissions at once "
                             "(accepts that one kernel may read another's answers)")
    parser.add_argument("--cold-kernels", action="store_true",
                        help="start every kernel in a sandbox of its own with its own imports "
                             "(slower); by default, with bubblewrap, kernels are forked one "
                             "after the other from a template that imported the libraries once "
                             "inside each worker's sandbox, wiped between kernels")
    parser.add_argument("--copied", choices=("review", "zero"), default="review",
                        help="an answer copied from the library needs review and keeps its "
                             "points (review, the default) or also scores 0 (zero)")
    parser.add_argument("--check-sandbox", action="store_true",
                        help="run a short self-test of the kernels' isolation on this machine "
                             "and print what held; grades nothing")
    parser.add_argument("--report", metavar="OUT", default=None,
                        help="build OUT/report.html (the class report) again from the records "
                             "in OUT/records and grade nothing")
    parser.add_argument("--manual", metavar="CSV", default=None,
                        help="merge the instructor's scores of the manually graded (rubric) "
                             "items from this CSV (columns student, item, points, comment) into "
                             "OUT's records, feedback and gradebook; needs --assignment and "
                             "--out; grades SUBMISSIONS first when they are given")
    parser.add_argument("--kernel-mode", choices=("auto", "fork", "spawn"), default=None,
                        help=argparse.SUPPRESS)  # deprecated: kernels are always spawned
    parser.add_argument("--no-isolation", action="store_true",
                        help="deprecated: the same as --sandbox none")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _check(args) -> int:
    from .sandbox import SandboxUnavailable
    from .selftest import check_sandbox
    try:
        report = check_sandbox("none" if args.no_isolation else args.sandbox)
    except SandboxUnavailable as exc:
        print(f"course grade: {exc}", file=sys.stderr)
        return 2
    print(report.text())
    return 0 if report.held else 1


def _report(out) -> int:
    from pathlib import Path

    from .classreport import read_records, write_report
    if not (Path(out) / "records").is_dir():
        print(f"course grade --report: {out} holds no records/ folder (the --out of a batch)",
              file=sys.stderr)
        return 2
    records = read_records(out)
    gradebook = Path(out) / "gradebook.csv"
    left = ""
    if gradebook.is_file():    # the batch's students, as the gradebook lists them
        import csv
        with gradebook.open(encoding="utf-8", newline="") as fh:
            students = {row.get("student_id") for row in csv.DictReader(fh)}
        kept = [r for r in records if r["student"] in students]
        if len(kept) < len(records):
            left = (f" ({len(records) - len(kept)} record(s) of students the gradebook does not "
                    "list left out)")
        records = kept
    path = write_report(out, records)
    print(f"{path}: the class report of {len(records)} record(s){left}")
    return 0


def _manual(args) -> int:
    from pathlib import Path

    from .assignment import AssignmentError, load_assignment
    from .manual import ManualScoresError, merge_manual
    if not (args.assignment and args.out):
        print("course grade --manual: --assignment SOLUTION.ipynb and --out DIR required (the "
              "solution and the output folder of the graded batch)", file=sys.stderr)
        return 2
    try:
        assignment = load_assignment(args.assignment, cache_dir=Path(args.out) / ".cache")
        done = merge_manual(args.out, assignment, args.manual)
    except (AssignmentError, ManualScoresError) as exc:
        print(f"course grade --manual: {exc}", file=sys.stderr)
        return 2
    print(f"{args.manual}: {done['rows']} manual score(s) of {len(done['students'])} "
          f"student(s) merged into {Path(args.out) / 'gradebook.csv'}")
    return 0


def run(args) -> int:
    """Run ``course grade`` with parsed ``args``; returns the exit status."""
    if args.check_sandbox:
        return _check(args)
    if args.report:
        return _report(args.report)
    manual = getattr(args, "manual", None)
    if manual and not args.submissions:
        return _manual(args)
    from .assignment import AssignmentError
    from .batch import grade_batch
    from .kernels import Limits
    from .sandbox import SandboxUnavailable
    missing = [name for name, value in (("SUBMISSIONS", args.submissions),
                                        ("--assignment", args.assignment),
                                        ("--out", args.out)) if not value]
    if missing:
        print(f"course grade: {', '.join(missing)} required (course grade SUBMISSIONS "
              "--assignment SOLUTION.ipynb --out DIR), or --check-sandbox, or --report OUT",
              file=sys.stderr)
        return 2
    try:
        limits = Limits(cell_timeout=args.cell_timeout, timeout=args.timeout,
                        memory_mb=args.memory)
    except ValueError as exc:
        print(f"course grade: {exc}", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print("course grade: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        summary = grade_batch(args.submissions, args.assignment, args.out, workers=args.workers,
                              regrade=args.regrade, limits=limits, dask_address=args.dask,
                              sandbox="none" if args.no_isolation else args.sandbox,
                              unsandboxed_parallel=args.unsandboxed_parallel,
                              copied=args.copied, progress=not args.quiet,
                              warm=False if args.cold_kernels else None)
    except (AssignmentError, FileNotFoundError, SandboxUnavailable) as exc:
        print(f"course grade: {exc}", file=sys.stderr)
        return 2
    print(summary.text())
    return _manual(args) if manual else 0


def main(argv=None) -> int:  # pragma: no cover - ``python -m course_lib.grading.cli``
    parser = argparse.ArgumentParser(prog="course grade")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
