"""Session-wide test configuration: the test tiers, the order of the run, nbval's check records.

Tiers (markers registered in pyproject.toml), applied here to every collected item so that no
test file has to carry them (and a new test file lands in the right tier by its name alone):

=========  ==================================================  ===================================
marker     which items                                         why
=========  ==================================================  ===================================
kernel     nbval's notebook cells; the files matching          a kernel costs seconds to start and
           KERNEL_FILES (all grading tests but PURE_FILES);    a notebook tens of seconds to run
           any test using a fixture in KERNEL_FIXTURES
browser    the files in BROWSER_FILES                          a real JupyterLab in Chromium
slow       the files in SLOW_FILES                             benchmark smoke runs, collections
                                                               of the whole suite: minutes
=========  ==================================================  ===================================

``python3 tasks.py test --quick`` deselects all three (``-m "not slow and not kernel and not
browser"``) and runs the rest on two processes; ``python3 tasks.py test`` runs everything. In a
run that leaves the kernel tier out, a test that starts a Jupyter kernel anyway fails with a
message naming the fix (jupyter_client's ``start_kernel`` is replaced for the run).

Order: the real-browser tests run last (Playwright's sync API leaves an asyncio event loop
running in the main thread, after which nbclient -- nbval, the exercise and grading tests --
cannot start its own), and the tests that read a solution's check records
(``solution_records``, tests/conftest.py) run after nbval has executed the solutions, so that
they read the records of nbval's run instead of executing each solution once more: after the
last cell of a solution notebook, its kernel writes ``course_lib.check.REGISTRY`` to a file
(:func:`pytest_runtest_teardown`).
"""
import json
import tempfile
from fnmatch import fnmatch
from pathlib import Path

import pytest

import tasks

ROOT = Path(__file__).resolve().parent

# test files (fnmatch patterns) that start kernels: every grading test does, unless listed pure
KERNEL_FILES = {"test_grading*.py"}
PURE_FILES = {"test_grading_wire.py", "test_grading_provenance.py", "test_grading_as_seen_rules.py"}
BROWSER_FILES = {"test_browser.py"}
SLOW_FILES = {"test_benchmarks.py"}
# fixtures (tests/conftest.py) that execute notebooks: a test using one is a kernel test
KERNEL_FIXTURES = {"solution_records", "solution_assignment", "run_notebook"}

# Where nbval's runs of the solutions leave their check records: <dir>/<stem>.json
RECORDS_DIR = pytest.StashKey[Path]()

# Run in a solution's kernel after its last cell (``{path!r}`` is the file to write).
REPORT = ("import json as _json, course_lib as _cl\n"
          "with open({path!r}, 'w', encoding='utf-8') as _fh:\n"
          "    _json.dump(_cl.check.REGISTRY, _fh, default=str)")


def _is_nbval(item) -> bool:
    return type(item).__name__ == "IPyNbCell"


def tier(item):
    """The markers ``item`` belongs to (a set of names)."""
    name = item.path.name if getattr(item, "path", None) is not None else ""
    found = set()
    fixtures = set(getattr(item, "fixturenames", ()))
    kernel_file = name not in PURE_FILES and any(fnmatch(name, pat) for pat in KERNEL_FILES)
    if _is_nbval(item) or kernel_file or KERNEL_FIXTURES & fixtures:
        found.add("kernel")
    if name in BROWSER_FILES:
        found.add("browser")
    if name in SLOW_FILES:
        found.add("slow")
    return found


KERNEL_GUARD = pytest.StashKey[pytest.MonkeyPatch]()
NOT_IN_TIER = ("this test starts a Jupyter kernel but is not in the kernel tier, which this run "
               "leaves out: add its file to KERNEL_FILES (or its fixture to KERNEL_FIXTURES) in "
               "the root conftest.py")


def _refuse_kernels(config):
    """In a run without the kernel tier (``--quick``), starting a kernel fails with the fix."""
    from jupyter_client import manager

    def refuse(*args, **kwargs):
        raise RuntimeError(NOT_IN_TIER)

    async def refuse_async(*args, **kwargs):
        raise RuntimeError(NOT_IN_TIER)

    guard = pytest.MonkeyPatch()
    guard.setattr(manager.KernelManager, "start_kernel", refuse)
    guard.setattr(manager.AsyncKernelManager, "start_kernel", refuse_async)
    config.stash[KERNEL_GUARD] = guard


def pytest_report_header(config):
    """Which BLAS kernel this run uses: a stored output that differs between kernels is a bug."""
    try:
        import numpy  # noqa: F401  (loads its BLAS)
        from threadpoolctl import threadpool_info
    except ImportError:
        return "BLAS: threadpoolctl is not installed (a test extra), kernel unknown"
    blas = [f"{i.get('internal_api')} {i.get('version')} kernel {i.get('architecture')}, "
            f"{i.get('num_threads')} threads" for i in threadpool_info() if i.get("user_api") == "blas"]
    import os
    forced = {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ}
    return f"BLAS: {'; '.join(blas) or 'none loaded yet'}" + (f" (set: {forced})" if forced else "")


def pytest_addoption(parser):
    parser.addoption("--course-stream", default=None, choices=sorted(tasks.STREAMS),
                     help="run only the items of this stream of `tasks.py test` "
                          "(tasks.stream_of decides each item's stream)")


def _relative(item) -> str:
    path = getattr(item, "path", None)
    if path is None:
        return ""
    try:
        return Path(path).resolve().relative_to(ROOT).as_posix()
    except ValueError:          # outside the course (a test's own tmp_path): by its file name
        return f"tests/{Path(path).name}"


def pytest_configure(config):
    config.stash[RECORDS_DIR] = Path(tempfile.mkdtemp(prefix="course-records-"))
    if "not kernel" in (config.option.markexpr or ""):
        _refuse_kernels(config)


def pytest_unconfigure(config):
    guard = config.stash.get(KERNEL_GUARD, None)
    if guard is not None:
        guard.undo()


@pytest.fixture(scope="session")
def registry_report() -> str:
    """Code that writes ``course_lib.check.REGISTRY`` as JSON to ``{path}`` (``.format(path=)``)."""
    return REPORT


@pytest.fixture(scope="session")
def nbval_records_dir(pytestconfig) -> Path:
    """The folder where nbval's run of ``solutions/<stem>.ipynb`` left ``<stem>.json``."""
    return pytestconfig.stash[RECORDS_DIR]


@pytest.hookimpl(tryfirst=True)          # markers in place before -m deselects by them
def pytest_collection_modifyitems(session, config, items):
    groups = ([], [], [])                   # the rest, the readers of nbval's records, browser
    stream, other = config.getoption("--course-stream", None), []
    for item in items:
        tiers = tier(item)
        for marker in sorted(tiers):
            item.add_marker(marker)
        if stream is not None and tasks.stream_of(_relative(item), tiers) != stream:
            other.append(item)
            continue
        reader = "solution_records" in getattr(item, "fixturenames", ())
        groups[2 if "browser" in tiers else 1 if reader else 0].append(item)
    items[:] = [it for group in groups for it in group]
    if other:
        config.hook.pytest_deselected(items=other)


def _solution_stem(item):
    path = getattr(item, "path", None)
    if not _is_nbval(item) or path is None or path.parent != ROOT / "solutions":
        return None
    return path.stem


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_teardown(item, nextitem):
    """After the last cell of a solution under nbval, save its check records (kernel still up)."""
    stem = _solution_stem(item)
    if stem is None or (nextitem is not None and nextitem.parent is item.parent):
        return
    kernel = getattr(item.parent, "kernel", None)
    if kernel is None or not kernel.is_alive():
        return
    target = item.config.stash[RECORDS_DIR] / f"{stem}.json"
    partial = target.with_suffix(".part")
    try:
        msg_id = kernel.execute_cell_input(REPORT.format(path=str(partial)), allow_stdin=False)
        kernel.await_reply(msg_id, timeout=60)
        json.loads(partial.read_text(encoding="utf-8"))        # complete and readable
        partial.replace(target)
    except Exception:  # noqa: BLE001 -- without the records the readers execute the solution
        partial.unlink(missing_ok=True)
