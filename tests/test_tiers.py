"""The test tiers and the streams of the full run, checked without collecting the whole suite.

The markers are applied by the root conftest.py (``tier``); ``tasks.py test`` runs the items in
three streams side by side, and which stream runs an item is one function,
``tasks.stream_of(path, markers)``, applied to each stream's collection (``--course-stream``):
an item runs in exactly one stream by construction. What is left to check, cheaply: that the
function sends each kind of item where its tier and its readers need it, that each stream's
paths cover every file the function gives it (else an item would be collected by no stream),
and -- in a small pytest run of its own on files made here -- that the option really deselects.
"""
import os
import subprocess
import sys
from fnmatch import fnmatch
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import tasks  # noqa: E402


def _root_conftest():
    """The root conftest.py (the tiers), by path: ``import conftest`` finds tests/conftest.py."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("course_root_conftest", ROOT / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


root_conftest = _root_conftest()

SUBPROCESS_TIMEOUT = 300       # a small pytest run of a few files: seconds, also when loaded


def _item(path, fixtures=(), nbval=False, name="test_x"):
    """A stand-in for a collected item: what ``tier`` and ``stream_of`` read of it."""
    cls = type("IPyNbCell" if nbval else "Function", (), {})
    item = cls()
    item.path = ROOT / path
    item.fixturenames = list(fixtures)
    item.name = item.originalname = name
    return item


def _stream(path, **kw):
    return tasks.stream_of(path, root_conftest.tier(_item(path, **kw)))


@pytest.mark.parametrize("path, kw, stream, markers", [
    ("tests/test_eom.py", {}, "unit", set()),
    ("course_lib/eom.py", {}, "unit", set()),                       # a doctest
    ("tests/test_benchmarks.py", {}, "unit", {"slow"}),
    ("tests/test_control.py", {"name": "test_swing_up_from_hanging_reaches_upright_and_stays"},
     "unit", {"slow"}),                                            # one of SLOW_TESTS
    ("tests/test_grading_wire.py", {}, "unit", set()),              # a pure grading file
    ("tests/test_grading_report.py", {}, "unit", set()),            # the class report, pure
    ("tests/test_exercises.py", {}, "unit", set()),                 # reads notebooks only
    ("tests/test_exercises.py", {"fixtures": ["solution_records"]}, "grading", {"kernel"}),
    ("tests/test_grading.py", {}, "grading", {"kernel"}),
    ("tests/test_grading_stage05.py", {}, "grading", {"kernel"}),
    ("solutions/03_four_bar.ipynb", {"nbval": True}, "grading", {"kernel"}),
    ("tutorials/03_four_bar.ipynb", {"nbval": True}, "notebooks", {"kernel"}),
    ("tests/test_notebooks.py", {"fixtures": ["run_notebook"]}, "notebooks", {"kernel"}),
    ("tests/test_browser.py", {}, "notebooks", {"browser"}),
    ("tests/test_browser_report.py", {}, "notebooks", {"browser"}),  # report.html in Chromium
])
def test_each_kind_of_item_has_its_tier_and_stream(path, kw, stream, markers):
    assert root_conftest.tier(_item(path, **kw)) == markers
    assert _stream(path, **kw) == stream


def test_every_notebook_cell_runs_in_a_notebook_stream_never_in_the_unit_stream():
    """The unit stream runs under pytest-xdist, where nbval cannot run."""
    notebooks = sorted(ROOT.glob("tutorials/*.ipynb")) + sorted(ROOT.glob("solutions/*.ipynb"))
    assert notebooks
    for nb in notebooks:
        rel = nb.relative_to(ROOT).as_posix()
        assert _stream(rel, nbval=True) == ("grading" if rel.startswith("solutions/")
                                            else "notebooks"), rel


def _covers(selection, rel):
    """Whether a stream's selection (paths, --ignore) collects the file ``rel``."""
    paths = [a for a in selection if not a.startswith("-") and not a.isdigit()]
    ignored = {a.split("=", 1)[1] for a in selection if a.startswith("--ignore=")}
    return rel not in ignored and any(rel == p or rel.startswith(p.rstrip("/") + "/")
                                      for p in paths)


def test_each_stream_collects_every_file_that_stream_of_gives_it():
    files = [p.relative_to(ROOT).as_posix() for pattern in
             ("tests/test_*.py", "course_lib/**/*.py", "tutorials/*.ipynb", "solutions/*.ipynb")
             for p in sorted(ROOT.glob(pattern))]
    kinds = [{}, {"fixtures": ["solution_records"]}, {"fixtures": ["run_notebook"]}]
    checked = 0
    for rel in files:
        # doctests (course_lib/) use no fixtures; test files may use any
        for kw in ([{"nbval": True}] if rel.endswith(".ipynb") else
                   [{}] if rel.startswith("course_lib/") else kinds):
            stream = _stream(rel, **kw)
            assert _covers(tasks.STREAMS[stream], rel), \
                f"{rel} ({kw}) belongs to the {stream} stream, whose paths do not collect it"
            checked += 1
    assert checked > 200


def test_the_quick_tier_is_the_unit_stream_without_the_slow_tests():
    assert "--nbval" not in tasks.QUICK_ARGS and "-n" in tasks.QUICK_ARGS
    assert tasks.QUICK_MARKERS == "not slow and not kernel and not browser"
    assert [a for a in tasks.QUICK_ARGS if not a.startswith("-")][:2] == ["tests", "course_lib"]
    assert "--nbval" not in tasks.STREAMS["unit"] and "-n" in tasks.STREAMS["unit"]


def _pytest(tmp_path, *args):
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "conftest",
           *args]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    try:
        return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=SUBPROCESS_TIMEOUT)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"a pytest run of two small files took over {SUBPROCESS_TIMEOUT} s; the "
                    f"machine is overloaded or pytest hangs: {exc.stdout!r:.2000}")


@pytest.fixture
def two_files(tmp_path):
    (tmp_path / "test_plain.py").write_text("def test_plain():\n    pass\n", encoding="utf-8")
    (tmp_path / "test_grading_fake.py").write_text("def test_graded():\n    pass\n",
                                                   encoding="utf-8")
    return tmp_path


@pytest.mark.parametrize("stream, ran", [("unit", "test_plain"), ("grading", "test_graded")])
def test_the_stream_option_deselects_the_other_streams_items(two_files, stream, ran):
    done = _pytest(two_files, "--course-stream", stream, "-rA", "test_plain.py",
                   "test_grading_fake.py")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    passed = [ln for ln in done.stdout.splitlines() if "PASSED" in ln]
    assert len(passed) == 1 and ran in passed[0], done.stdout[-2000:]
    assert "1 deselected" in done.stdout


def test_a_kernel_started_outside_the_kernel_tier_fails_with_the_fix(tmp_path):
    (tmp_path / "test_sneaky.py").write_text(
        "def test_starts_a_kernel():\n"
        "    from jupyter_client import KernelManager\n"
        "    KernelManager(kernel_name='python3').start_kernel()\n", encoding="utf-8")
    done = _pytest(tmp_path, "-m", tasks.QUICK_MARKERS, "test_sneaky.py")
    assert done.returncode == 1, done.stdout[-2000:]
    assert "not in the kernel tier" in done.stdout and "KERNEL_FILES" in done.stdout


def test_stream_of_reads_windows_paths_too():
    assert tasks.stream_of("solutions\\01_single_pendulum.ipynb", {"kernel"}) == "grading"


def _test_functions():
    """{file name: names of its module-level test functions}, read with ast (nothing collected)."""
    import ast

    found = {}
    for path in (ROOT / "tests").glob("test_*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found[path.name] = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)
                            and n.name.startswith("test")}
    return found


def test_each_slow_test_pattern_names_tests_that_exist():
    """A renamed test must not leave the quick tier silently (its pattern would match nothing)."""
    functions = _test_functions()
    for pattern in root_conftest.SLOW_TESTS:
        hits = [f"{name}::{fn}" for name, fns in functions.items() for fn in fns
                if fnmatch(f"{name}::{fn}", pattern)]
        assert hits, f"SLOW_TESTS pattern {pattern!r} in conftest.py names no test"


def test_slow_tests_match_by_file_and_function_not_parameters():
    assert root_conftest.is_slow_test("test_control.py", "test_swing_up_from_hanging[0.0004]")
    assert not root_conftest.is_slow_test("test_control.py", "test_lqr_gain")
    assert not root_conftest.is_slow_test("test_other.py", "test_swing_up_from_hanging")
