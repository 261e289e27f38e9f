"""The test tiers: what ``tasks.py test --quick`` selects, collected as pytest itself sees it.

The markers are applied by the root conftest.py; here the selections are listed by a separate
pytest process (``--collect-only``, nothing executed) over the full suite's arguments, and the
node ids are checked: the quick tier holds no notebook, kernel or browser test, and every one of
those is in its tier. (Marked slow itself: each collection of the notebooks takes seconds.)
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import tasks  # noqa: E402


def collected(*marker_args):
    cmd = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
           *tasks.PYTEST_ARGS, *marker_args]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return [ln for ln in done.stdout.splitlines() if "::" in ln]


@pytest.fixture(scope="module")
def everything():
    return collected()


@pytest.fixture(scope="module")
def quick():
    return collected("-m", tasks.QUICK_MARKERS)


def test_quick_tier_has_no_notebook_kernel_or_browser_test(quick):
    assert quick, "the quick tier selects nothing"
    bad = [n for n in quick if n.startswith(("tutorials/", "solutions/", "tests/test_browser.py",
                                             "tests/test_grading.py", "tests/test_benchmarks.py"))
           or "test_unanswered_exercise" in n or "scores_full_marks" in n]
    assert not bad, f"the quick tier would run: {bad[:5]}"
    assert any(n.startswith("course_lib/") for n in quick), "doctests belong to the quick tier"
    assert any("test_committed_exercises_equal_the_generated_ones" in n for n in quick), \
        "a test that only reads notebooks is quick"


def test_quick_arguments_run_in_parallel_without_notebooks():
    assert "--nbval" not in tasks.QUICK_ARGS and "-n" in tasks.QUICK_ARGS
    assert tasks.QUICK_MARKERS == "not slow and not kernel and not browser"


def test_a_kernel_started_outside_the_kernel_tier_fails_with_the_fix(tmp_path):
    (tmp_path / "test_sneaky.py").write_text(
        "def test_starts_a_kernel():\n"
        "    from jupyter_client import KernelManager\n"
        "    KernelManager(kernel_name='python3').start_kernel()\n", encoding="utf-8")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "conftest",
           "-m", tasks.QUICK_MARKERS, str(tmp_path / "test_sneaky.py")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stdout[-2000:]
    assert "not in the kernel tier" in done.stdout and "KERNEL_FILES" in done.stdout


def test_the_streams_of_the_full_run_select_every_item_exactly_once(everything):
    """`tasks.py test` runs STREAMS side by side: together they are PYTEST_ARGS, no item twice."""
    def listed(selection):
        selection = list(selection)
        if "-n" in selection:            # xdist workers would each collect again: not needed
            k = selection.index("-n")
            del selection[k:k + 2]
        cmd = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
               *selection]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        return [ln for ln in done.stdout.splitlines() if "::" in ln]

    streams = {name: listed(sel) for name, sel in tasks.STREAMS.items()}
    assert all(streams.values()), {n: len(v) for n, v in streams.items()}
    joined = [n for items in streams.values() for n in items]
    twice = sorted({n for n in joined if joined.count(n) > 1})
    assert not twice, f"in two streams: {twice[:5]}"
    assert sorted(joined) == sorted(everything), (
        f"missing: {sorted(set(everything) - set(joined))[:5]}, "
        f"extra: {sorted(set(joined) - set(everything))[:5]}")
    # every notebook cell runs in one of the two notebook streams (never in the unit stream,
    # which leaves the kernel tier out)
    cells = [n for n in everything if n.startswith(("tutorials/", "solutions/"))]
    assert {n.split("/")[0] for n in cells} == {"tutorials", "solutions"}
    assert sorted(cells) == sorted(n for n in streams["grading"] + streams["notebooks"]
                                   if n.startswith(("tutorials/", "solutions/")))
    solutions = streams["grading"]
    assert any(n.startswith("solutions/") for n in solutions)
    assert any("test_solution_scores_full_marks" in n for n in solutions), \
        "the readers of nbval's records run in the same process as the solutions"
