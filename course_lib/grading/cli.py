"""``course grade``: the command line of the grader (wired into :mod:`course_lib.cli`).

::

    course grade SUBMISSIONS --assignment solutions/02_double_pendulum.ipynb --out grades/02
                 [--workers N] [--regrade] [--cell-timeout S] [--timeout S] [--memory MB]
                 [--dask ADDRESS] [--kernel-mode auto|fork|spawn] [--no-isolation] [--quiet]

Exit status: 0 when the batch ran (whatever the grades; see the gradebook's status column),
2 when the assignment or the submissions cannot be used.
"""
from __future__ import annotations

import argparse
import sys

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``course grade`` to ``parser``."""
    parser.add_argument("submissions", help="folder of submissions: one notebook per student "
                                            "(student id = file name), or one folder per student")
    parser.add_argument("--assignment", required=True,
                        help="the solution notebook that defines the assignment")
    parser.add_argument("--out", required=True, help="output folder: gradebook.csv, records/, "
                                                     "feedback/")
    parser.add_argument("--workers", type=int, default=None,
                        help="submissions graded at once (default: the number of CPUs)")
    parser.add_argument("--regrade", action="store_true",
                        help="grade again submissions that are already graded")
    parser.add_argument("--cell-timeout", type=float, default=60.0, metavar="S",
                        help="wall-time limit of one cell, s (default 60)")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="S",
                        help="wall-time limit of one notebook, s (default 300)")
    parser.add_argument("--memory", type=int, default=2048, metavar="MB",
                        help="memory limit of a kernel, MB (default 2048)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="grade on this running Dask scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--kernel-mode", choices=("auto", "fork", "spawn"), default="auto",
                        help="start kernels from a warm fork server, or as new processes")
    parser.add_argument("--no-isolation", action="store_true",
                        help="skip the Landlock, network and capability layers (resource "
                             "limits stay); grades are unaffected, confinement is weaker")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    """Run ``course grade`` with parsed ``args``; returns the exit status."""
    from .assignment import AssignmentError
    from .batch import grade_batch
    from .kernels import Limits
    try:
        limits = Limits(cell_timeout=args.cell_timeout, timeout=args.timeout,
                        memory_mb=args.memory, isolate=not args.no_isolation)
    except ValueError as exc:
        print(f"course grade: {exc}", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print("course grade: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        summary = grade_batch(args.submissions, args.assignment, args.out, workers=args.workers,
                              regrade=args.regrade, limits=limits, dask_address=args.dask,
                              kernel_mode=args.kernel_mode, progress=not args.quiet)
    except (AssignmentError, FileNotFoundError) as exc:
        print(f"course grade: {exc}", file=sys.stderr)
        return 2
    print(summary.text())
    return 0


def main(argv=None) -> int:  # pragma: no cover - ``python -m course_lib.grading.cli``
    parser = argparse.ArgumentParser(prog="course grade")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
