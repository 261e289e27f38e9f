#!/usr/bin/env python3
"""The course's two set-up commands, needing nothing but Python 3.11+.

    python3 tasks.py lab             install into .venv and open the course in JupyterLab
    python3 tasks.py test            install into .venv (with the test extras) and run every test,
                                     as three pytest processes sharing the cores (see STREAMS)
    python3 tasks.py test --quick    only the tests that start no kernel and no browser (no
                                     notebook), on two processes: a couple of minutes
    python3 tasks.py lint            ruff (pyflakes, bugbear, complexity; see pyproject.toml)

Both create the virtual environment ``.venv`` next to this file on first use and re-install only
when ``pyproject.toml`` changed. Extra arguments after ``test`` go to pytest
(``python3 tasks.py test -k codegen``); after ``lab`` to JupyterLab.

Written as a Python script rather than a Makefile so that a student's machine needs no make.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")

# What the README's test command runs: unit tests, doctests of the library, and every tutorial
# and solution notebook under nbval (exercises are checked by tests/test_exercises.py).
PYTEST_ARGS = ["tests", "course_lib", "tutorials", "solutions", "--nbval", "--nbval-current-env",
               "--nbval-sanitize-with", "tests/nbval_sanitize.cfg",
               "--ignore-glob=tests/*.ipynb", "--ignore-glob=course_lib/*.ipynb"]
# `test --quick`: the unit tests and doctests, without the tiers that start kernels or browsers
# or take minutes (markers applied by conftest.py), spread over two processes by pytest-xdist.
QUICK_MARKERS = "not slow and not kernel and not browser"
QUICK_ARGS = ["tests", "course_lib", "-m", QUICK_MARKERS, "-n",
              str(min(2, os.cpu_count() or 1)), "--ignore-glob=tests/*.ipynb",
              "--ignore-glob=course_lib/*.ipynb"]
_NBVAL = ["--nbval", "--nbval-current-env", "--nbval-sanitize-with", "tests/nbval_sanitize.cfg"]
_IGNORE = ["--ignore-glob=tests/*.ipynb", "--ignore-glob=course_lib/*.ipynb"]
# `test` without extra arguments: the items of PYTEST_ARGS split into streams that run at the
# same time, each in its own pytest process. Which stream runs an item is decided by one
# function, stream_of(path, markers), applied by the root conftest.py to the items of each
# stream's collection (option --course-stream): so every item runs in exactly one stream by
# construction; the paths below only spare each stream the collection of what it never runs
# (tests/test_tiers.py checks that they cover every item stream_of gives the stream). A kernel
# spends most of its time in one single-threaded process (SymPy), so two streams of notebooks
# keep two cores busy where one pytest would keep one; the unit tests spread over two
# pytest-xdist workers meanwhile. The grading stream holds the solution notebooks together with
# the tests that read nbval's check records of them (tests/test_exercises.py, see conftest.py)
# and the grading tests; nbval cannot run under pytest-xdist, hence processes, not workers.
_GRADING_FILES = ("test_exercises.py", "test_grading*.py")
_GRADING = sorted(str(p.relative_to(ROOT)) for pattern in _GRADING_FILES
                  for p in (ROOT / "tests").glob(pattern))
STREAMS = {
    "unit": ["tests", "course_lib", "-n", str(min(2, os.cpu_count() or 1)), *_IGNORE],
    "grading": ["solutions", *_GRADING, *_NBVAL, *_IGNORE],
    "notebooks": ["tests", "tutorials", *_NBVAL, *(f"--ignore={g}" for g in _GRADING), *_IGNORE],
}


def stream_of(path: str, markers) -> str:
    """The stream of :data:`STREAMS` that runs an item of ``path`` carrying ``markers``.

    ``path`` is the item's file relative to this folder (``tests/test_eom.py``,
    ``solutions/03_four_bar.ipynb``), ``markers`` the names of its tier markers (root
    conftest.py). Without a kernel or browser an item is a unit test; a kernel item runs beside
    the solutions when it is a solution cell or in a grading file, else with the tutorials.
    """
    from fnmatch import fnmatch

    parts = path.replace("\\", "/").split("/")
    if not {"kernel", "browser"} & set(markers):
        return "unit"
    if parts[0] == "solutions" or (parts[0] == "tests" and len(parts) == 2 and any(
            fnmatch(parts[1], pattern) for pattern in _GRADING_FILES)):
        return "grading"
    return "notebooks"


def _run(cmd, **kw):
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.run([str(c) for c in cmd], cwd=ROOT, **kw)


def ensure_env(extras: str) -> None:
    """Create .venv and install the project with ``extras`` unless already up to date."""
    if sys.version_info < (3, 11):
        sys.exit(f"Python 3.11 or newer is needed; this is {sys.version.split()[0]}. "
                 "Run the command with a newer python3.")
    if not PY.exists():
        print(f"Creating the virtual environment {VENV} ...", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    stamp = VENV / ".course_lib-installed"
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + extras.encode()).hexdigest()
    if stamp.exists() and stamp.read_text() == digest:
        compile_bytecode()
        return
    _run([PY, "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
    target = f".[{extras}]" if extras else "."
    result = _run([PY, "-m", "pip", "install", "--quiet", "-e", target])
    if result.returncode:
        sys.exit("Installing the course failed (see pip's message above). Check the network "
                 "connection to the package index and run the command again.")
    _run([PY, "-m", "ipykernel", "install", "--sys-prefix", "--name", "python3",
          "--display-name", "Python 3 (ipykernel)"], check=True, stdout=subprocess.DEVNULL)
    stamp.write_text(digest)
    compile_bytecode()


def compile_bytecode() -> None:
    """Write course_lib's bytecode (``__pycache__``), as pip does for every installed package.

    course_lib is installed editable, so nothing compiles it ahead; where the environment sets
    ``PYTHONDONTWRITEBYTECODE`` (containers often do) every process -- each notebook kernel,
    each grading kernel, each test process -- would compile its modules from source again
    (about 0.2 s of CPU each). ``compileall`` writes only what is missing or stale (0.2 s
    when nothing is), and a stale file is never used: Python checks it against the
    source.
    """
    _run([PY, "-m", "compileall", "-q", "-j", "0", str(ROOT / "course_lib")],
         stdout=subprocess.DEVNULL)


def lab_command(args, *, euid=None) -> list:
    """The JupyterLab command line of ``lab``; ``--allow-root`` is added when run as root.

    JupyterLab refuses to start as root unless told ``--allow-root``, and a fresh container is
    root, so the flag is added there (once, even if the caller gave it too).
    """
    if euid is None:
        euid = os.geteuid() if hasattr(os, "geteuid") else -1
    cmd = [PY, "-m", "jupyter", "lab", f"--ServerApp.root_dir={ROOT}",
           "tutorials/00_getting_started.ipynb", *args]
    if euid == 0 and "--allow-root" not in args:
        cmd.append("--allow-root")
    return cmd


def lab(args) -> int:
    ensure_env("")
    return _run(lab_command(args)).returncode


def test(args) -> int:
    ensure_env("test,browser")
    env = dict(os.environ, PYDEVD_DISABLE_FILE_VALIDATION="1")
    if "--quick" in args:
        args = [a for a in args if a != "--quick"]
        return _run([PY, "-m", "pytest", *QUICK_ARGS, *args], env=env).returncode
    if args:        # a selection of the user's (-k, a file): one pytest over the whole suite
        return _run([PY, "-m", "pytest", *PYTEST_ARGS, *args], env=env).returncode
    return run_streams(env)


def run_streams(env) -> int:
    """Run the STREAMS at the same time; print each one's output when it ends; 0 if all pass.

    Each stream writes to its own log file (``.test-logs/<name>.log``, kept for reading); a
    line every minute says which are still running, so that a long run is never silent.
    """
    import time

    logs = ROOT / ".test-logs"
    logs.mkdir(exist_ok=True)
    running, results, start = {}, {}, time.monotonic()
    for name, selection in STREAMS.items():
        cmd = [str(PY), "-m", "pytest", *selection, "--course-stream", name,
               "-p", "no:cacheprovider"]
        print(f"+ [{name}] {' '.join(cmd[1:])}  > .test-logs/{name}.log", flush=True)
        fh = open(logs / f"{name}.log", "w", encoding="utf-8")
        running[name] = (subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=fh,
                                          stderr=subprocess.STDOUT), fh)
    last_beat, cpu = time.monotonic(), {}
    while running:
        time.sleep(1.0)
        for name in list(running):
            proc, fh = running[name]
            code = _reap(proc, cpu, name)
            if code is None:
                continue
            running.pop(name)
            fh.close()
            results[name] = (code, time.monotonic() - start)
            print(f"\n===== stream {name}: exit {code} after {results[name][1]:.0f} s, "
                  f"{cpu.get(name, float('nan')):.0f} CPU s =====", flush=True)
            print((logs / f"{name}.log").read_text(encoding="utf-8", errors="replace"), flush=True)
        if running and time.monotonic() - last_beat > 60:
            last_beat = time.monotonic()
            print(f"... {time.monotonic() - start:.0f} s, still running: "
                  f"{', '.join(running)}", flush=True)
    print("\nstreams of the full run (wall, CPU of the stream and everything it started):",
          flush=True)
    for name, (code, took) in results.items():
        tail = [ln for ln in (logs / f"{name}.log").read_text(encoding="utf-8", errors="replace")
                .splitlines() if ln.strip()][-1:]
        print(f"  {name:10s} exit {code}  {took:6.0f} s  {cpu.get(name, float('nan')):6.0f} CPU s"
              f"  {tail[0] if tail else ''}", flush=True)
    print(f"  {'total':10s}         {time.monotonic() - start:6.0f} s  "
          f"{sum(cpu.values()):6.0f} CPU s", flush=True)
    return max((code for code, _ in results.values()), default=0)


def _reap(proc, cpu, name):
    """The exit code of ``proc`` if it ended (CPU seconds into ``cpu[name]``), else None.

    ``os.wait4`` reports the CPU time of the process and of every descendant it waited for (the
    xdist workers, the notebook kernels), which ``Popen.poll`` does not.
    """
    if not hasattr(os, "wait4"):
        code = proc.poll()
        return code
    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
    if pid == 0:
        return None
    cpu[name] = usage.ru_utime + usage.ru_stime
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode


def lint(args) -> int:
    ensure_env("test,browser")     # the same environment as the tests: no second install
    return _run([PY, "-m", "ruff", "check", *(args or ["."])]).returncode


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"lab": lab, "test": test, "lint": lint}
    if not argv or argv[0] not in commands:
        print(__doc__)
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
