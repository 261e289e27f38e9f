"""The ``course`` command: exercises from solutions, JupyterLab, grading.

::

    course exercises            regenerate exercises/ from solutions/
    course exercises --check    exit 1 (and say which) when a committed exercise is out of date
    course execute NB...        run notebooks top to bottom in a fresh kernel, store their outputs
    course lab                  start JupyterLab on the course folder (``--allow-root`` as root)
    course release DIR          write what students receive: tutorials, exercises, set-up
    course grade ...            batch-grade submissions (see ``course grade --help``)

``course grade`` is defined by :mod:`course_lib.grading.cli` (``add_arguments(parser)`` and
``run(args) -> int``); it is imported only when that subcommand is used, so the other
subcommands work without the grader's dependencies. Run from the course root (the folder that
holds ``solutions/`` and ``exercises/``), or pass the folders explicitly.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]


def _exercises(args) -> int:
    from . import notebooks
    try:
        if args.check:
            report = notebooks.check_exercises(args.solutions, args.exercises, args.names or None)
        else:
            report = notebooks.generate_exercises(args.solutions, args.exercises, args.names or None)
    except (FileNotFoundError, notebooks.MarkerError) as exc:
        print(f"course exercises: {exc}", file=sys.stderr)
        return 2
    print(report.summary(wrote=not args.check))
    if args.check and not report.in_sync:
        print("Run `course exercises` to regenerate them from solutions/ (never edit exercises/ "
              "by hand).", file=sys.stderr)
        return 1
    return 0


def _execute(args) -> int:
    import time

    from nbclient.exceptions import CellExecutionError

    from . import notebooks
    status = 0
    for name in args.paths:
        start = time.perf_counter()
        try:
            notebooks.execute_notebook(name, timeout=args.timeout)
        except FileNotFoundError as exc:
            print(f"course execute: {exc}", file=sys.stderr)
            status = 2
            continue
        except CellExecutionError as exc:
            print(f"course execute: {name} failed (nothing written):\n{exc}", file=sys.stderr)
            status = 1
            continue
        print(f"executed {name} in {time.perf_counter() - start:.1f} s")
    return status


def _lab(args) -> int:
    root = Path(args.root)
    if not root.is_dir():
        print(f"course lab: no folder {root}", file=sys.stderr)
        return 2
    cmd = [sys.executable, "-m", "jupyter", "lab", f"--ServerApp.root_dir={root.resolve()}",
           *args.lab_args]
    if _is_root() and "--allow-root" not in args.lab_args:
        cmd.append("--allow-root")   # JupyterLab refuses to start as root without it
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130


def _is_root() -> bool:
    import os
    return hasattr(os, "geteuid") and os.geteuid() == 0


def _release(args) -> int:
    from .release import ReleaseError, release
    try:
        report = release(args.dest, root=args.root, force=args.force)
    except ReleaseError as exc:
        print(f"course release: {exc}", file=sys.stderr)
        return 2
    print(report.summary())
    return 0


def _grade_unavailable(exc):
    def run(args) -> int:
        print(f"course grade is not available: {exc}. Install the grading extras or check that "
              "course_lib.grading.cli exists.", file=sys.stderr)
        return 2
    return run


def _add_grade(sub, load: bool) -> None:
    help_ = "batch-grade submitted notebooks against a solution notebook"
    if not load:  # listed in ``course --help`` without importing the grader
        p = sub.add_parser("grade", help=help_, add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        return
    p = sub.add_parser("grade", help=help_, description=help_)
    try:
        from .grading import cli as grading_cli
    except ImportError as exc:
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(func=_grade_unavailable(exc))
        return
    grading_cli.add_arguments(p)
    p.set_defaults(func=grading_cli.run)


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The argument parser; the ``grade`` subcommand is loaded only when ``argv`` asks for it."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="course", description="The course command: exercises from solutions, JupyterLab, grading.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    ex = sub.add_parser("exercises", help="generate exercises/ from solutions/ (or --check them)",
                        description="Generate each exercises/NN_*.ipynb from solutions/NN_*.ipynb: "
                                    "answers replaced by ..., hidden tests removed, outputs "
                                    "cleared.")
    ex.add_argument("names", nargs="*", help="only these notebooks (stems or file names)")
    ex.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 when an exercise differs from its generation")
    ex.add_argument("--solutions", default="solutions", help="folder of solution notebooks")
    ex.add_argument("--exercises", default="exercises", help="folder of exercise notebooks")
    ex.set_defaults(func=_exercises)

    run = sub.add_parser("execute", help="run notebooks top to bottom and store their outputs",
                         description="Execute each notebook in a fresh kernel (in its folder) and "
                                     "write it back with the new outputs, ready to commit.")
    run.add_argument("paths", nargs="+", help="notebook files")
    run.add_argument("--timeout", type=int, default=120, help="seconds allowed per cell")
    run.set_defaults(func=_execute)

    lab = sub.add_parser("lab", help="start JupyterLab on the course folder")
    lab.add_argument("--root", default=".", help="folder to serve (default: here)")
    lab.add_argument("lab_args", nargs=argparse.REMAINDER, help="passed on to jupyter lab")
    lab.set_defaults(func=_lab)

    rel = sub.add_parser("release", help="write what students receive into a new folder",
                         description="Write the student copy of the course into DEST: tutorials, "
                                     "exercises generated from solutions/, the library and "
                                     "SETUP.md; never solutions or hidden checks.")
    rel.add_argument("dest", help="the folder to write (new or empty)")
    rel.add_argument("--root", default=".", help="the course root (default: here)")
    rel.add_argument("--force", action="store_true", help="replace the contents of a non-empty DEST")
    rel.set_defaults(func=_release)

    first = next((a for a in argv if not a.startswith("-")), None)
    _add_grade(sub, load=first == "grade")
    return parser


def main(argv=None) -> int:
    """Entry point of the ``course`` command; returns the exit status."""
    from ._fastimport import skip_iri_format_checker
    skip_iri_format_checker()          # 7.6 s less before nbformat loads (see that module)
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
