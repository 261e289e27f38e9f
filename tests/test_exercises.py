"""Exercises from one source: committed exercises are what the generator makes of the solutions,
an unanswered exercise runs top to bottom with every check "not answered yet", and every
solution scores full marks.

Each notebook runs in a fresh kernel (nbclient) in a temporary copy of its folder, so nothing
here writes into the repository.
"""
import csv
import json
import os
import shutil
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from course_lib import notebooks as nbs

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = sorted((ROOT / "solutions").glob("*.ipynb"))
STEMS = [p.stem for p in SOLUTIONS]

# run in the kernel after the notebook: the records of every check called with a question id
REPORT = ("import json as _json, course_lib as _cl\n"
          "print('REGISTRY=' + _json.dumps(_cl.check.REGISTRY, default=str))")


def run(nb, folder):
    """Execute ``nb`` (in place) in a fresh kernel in ``folder``; return the check records."""
    nb.cells.append(nbformat.v4.new_code_cell(REPORT))
    env_backend = os.environ.pop("MPLBACKEND", None)       # leaks into kernels: breaks inline
    try:
        NotebookClient(nb, timeout=120, kernel_name="python3", record_timing=False,
                       resources={"metadata": {"path": str(folder)}}).execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    text = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.output_type == "stream")
    line = next(s for s in text.splitlines() if s.startswith("REGISTRY="))
    return json.loads(line[len("REGISTRY="):])


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A copy of the course folders (the notebooks may read files next to them)."""
    root = tmp_path_factory.mktemp("course")
    for folder in ("solutions", "exercises"):
        shutil.copytree(ROOT / folder, root / folder)
    return root


@pytest.fixture(scope="module")
def solution_records(workdir):
    cache = {}

    def get(stem):
        if stem not in cache:
            nb = nbs.strip_outputs(nbs.read_notebook(workdir / "solutions" / f"{stem}.ipynb"))
            cache[stem] = run(nb, workdir / "solutions")
        return cache[stem]
    return get


def test_there_are_solution_notebooks():
    assert SOLUTIONS, "no solutions/*.ipynb found"


def test_committed_exercises_equal_the_generated_ones():
    report = nbs.check_exercises(ROOT / "solutions", ROOT / "exercises")
    assert report.in_sync, report.summary() + "\nRun `course exercises` and commit the result."


@pytest.mark.parametrize("stem", STEMS)
def test_exercise_carries_no_answer_and_no_hidden_test(stem):
    text = (ROOT / "exercises" / f"{stem}.ipynb").read_text(encoding="utf-8")
    for marker in (nbs.SOLUTION_BEGIN, nbs.HIDDEN_BEGIN, "hidden=True"):
        assert marker not in text, f"exercises/{stem}.ipynb contains {marker!r}"
    ex = nbs.read_notebook(ROOT / "exercises" / f"{stem}.ipynb")
    assert all(not c.get("outputs") for c in ex.cells), "stored outputs could show answers"


@pytest.mark.parametrize("stem", STEMS)
def test_solution_scores_full_marks(stem, solution_records):
    records = solution_records(stem)
    assert records, f"solutions/{stem}.ipynb records no check with question=..."
    ids = [r["question"] for r in records]
    assert len(ids) == len(set(ids)), f"question ids used twice: {ids}"
    lost = [f"{r['question']}: {r['status']}" for r in records if r["score"] != r["points"]]
    assert not lost, f"solutions/{stem}.ipynb does not score full marks: {lost}"


@pytest.mark.parametrize("stem", STEMS)
def test_solution_scores_full_marks_with_the_grader(stem, workdir, tmp_path):
    """The instructor's grader, in its own processes, gives the solution every point."""
    grading = pytest.importorskip("course_lib.grading")
    solution = workdir / "solutions" / f"{stem}.ipynb"
    (tmp_path / "submissions").mkdir()
    shutil.copy(solution, tmp_path / "submissions" / "solution.ipynb")
    grading.grade_batch(tmp_path / "submissions", solution, tmp_path / "out", workers=1,
                        progress=False)
    with open(tmp_path / "out" / "gradebook.csv", newline="", encoding="utf-8") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["status"] == "graded", row
    assert float(row["total"]) == float(row["max_points"]) > 0, row


@pytest.mark.parametrize("stem", STEMS)
def test_unanswered_exercise_runs_and_every_check_is_not_answered_yet(stem, workdir,
                                                                      solution_records):
    nb = nbs.read_notebook(workdir / "exercises" / f"{stem}.ipynb")
    records = run(nb, workdir / "exercises")         # raises if any cell errors
    visible = [r["question"] for r in solution_records(stem) if not r["hidden"]]
    assert [r["question"] for r in records] == visible, "the exercise runs other checks"
    assert {r["status"] for r in records} == {"unanswered"}, records
    shown = [o for c in nb.cells for o in c.get("outputs", [])
             if "not answered yet" in o.get("data", {}).get("text/plain", "")]
    assert len(shown) == len(visible), "every check cell shows 'not answered yet'"
