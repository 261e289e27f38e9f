"""Every benchmark script runs with tiny arguments, so that none of them rots unnoticed.

The convention (docs/CONTRACTS.md, "Benchmarks"): each ``benchmarks/*.py`` accepts ``--smoke``,
which runs every code path of the script with the smallest arguments (seconds, not minutes),
prints its table and exits 0 -- non-zero when what it measures disagrees (each script checks
that the things it times compute the same result before timing them). Nothing here looks at the
times: speed is reported by running the scripts, never asserted.

Marked ``slow`` by the root conftest.py (``tasks.py test --quick`` leaves it out).
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "benchmarks").glob("bench_*.py"))  # _timing.py is their helper

# Until a script has its --smoke flag, the tiny arguments it already takes (drop an entry once
# its script accepts --smoke; every script does today).
SMALL_ARGS: dict = {}


def smoke_args(script: Path) -> list[str]:
    if '"--smoke"' in script.read_text(encoding="utf-8"):
        return ["--smoke"]
    if script.name in SMALL_ARGS:
        return SMALL_ARGS[script.name]
    pytest.fail(f"benchmarks/{script.name} has no --smoke flag: add one that runs the script "
                "with tiny arguments (see docs/CONTRACTS.md, Benchmarks)")


def test_there_are_benchmarks():
    assert SCRIPTS, "no benchmarks/*.py found"


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_benchmark_runs_with_tiny_arguments(script, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["MPLBACKEND"] = "Agg"
    done = subprocess.run([sys.executable, str(script), *smoke_args(script)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, (f"benchmarks/{script.name} failed:\n{done.stdout[-2000:]}\n"
                                  f"{done.stderr[-3000:]}")
    lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
    assert len(lines) >= 2, f"benchmarks/{script.name} printed no table:\n{done.stdout}"


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_benchmark_help_exits_zero(script):
    # every benchmark says how to run it, without running anything (bench_check.py used to
    # crash on int('--help'))
    done = subprocess.run([sys.executable, str(script), "--help"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, (f"benchmarks/{script.name} --help exited "
                                  f"{done.returncode}:\n{done.stderr[-2000:]}")
    assert "usage" in done.stdout.lower(), f"benchmarks/{script.name} --help printed no usage"
