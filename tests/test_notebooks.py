"""course_lib.notebooks: exercises from solutions, and the static rules every course notebook keeps.

The notebooks themselves are *executed* by nbval (see the README's test command) and by
tests/test_exercises.py; here they are only read.
"""
import json
import re
from pathlib import Path

import nbformat
import pytest

from course_lib import notebooks as nbs

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("tutorials", "solutions", "exercises")
COURSE_NOTEBOOKS = sorted(p for f in FOLDERS for p in (ROOT / f).glob("*.ipynb"))
EXECUTED = [p for p in COURSE_NOTEBOOKS if p.parent.name != "exercises"]
IMPORTS = ["import sympy as sp", "import numpy as np", "import matplotlib.pyplot as plt",
           "import course_lib as cl"]


def code(src, **kw):
    return nbformat.v4.new_code_cell(src, **kw)


def notebook(*cells, **meta):
    nb = nbformat.v4.new_notebook(cells=list(cells))
    nb.metadata.update(meta)
    return nb


def ids(path):
    return [p.relative_to(ROOT).as_posix() for p in path]


# --- one cell ------------------------------------------------------------------------------
@pytest.mark.parametrize("src, expected", [
    ("### BEGIN SOLUTION\nx = 1\n### END SOLUTION", f"{nbs.ANSWER_PROMPT}\nx = ..."),
    ("y = 2\n### BEGIN SOLUTION\nx = y + 1\n### END SOLUTION\nprint(x)", "y = 2\nx = ...\nprint(x)"),
    ("### BEGIN SOLUTION\nT1 = 1\nT2 = 2\nT = T1 + T2\n### END SOLUTION\nT",
     "T1 = ...\nT2 = ...\nT = ...\nT"),
    ("def f(q):\n    ### BEGIN SOLUTION\n    return q**2\n    ### END SOLUTION\nf(1)",
     "def f(q):\n    ...\nf(1)"),
    ("if True:\n    ### BEGIN SOLUTION\n    M = sp.Matrix([[1]])\n    ### END SOLUTION",
     "if True:\n    M = ..."),
    ("### BEGIN SOLUTION\na, b = sp.symbols('a b')\n### END SOLUTION\nc = 1",
     "a, b = ..., ...\nc = 1"),
    ("### BEGIN SOLUTION\nM = sp.zeros(2)\nM[0, 0] = 1\nM = M.T\n### END SOLUTION\ncheck(M)",
     "M = ...\ncheck(M)"),
    ("### BEGIN SOLUTION\nT: float = 2.0\n### END SOLUTION\nT", "T: float = ...\nT"),
    ("### BEGIN SOLUTION\nprint('hi')\n### END SOLUTION\nx = 1", "...\nx = 1"),
    ("### BEGIN SOLUTION\nx = (1 +\n     2)\n### END SOLUTION\nx", "x = ...\nx"),
    ("### BEGIN SOLUTION\nfor i in range(3):\n    k = i\n### END SOLUTION\nz = 0", "...\nz = 0"),
    ("x = 1\n### BEGIN HIDDEN TESTS\ncheck(x, hidden=True)\n### END HIDDEN TESTS\ny = 2",
     "x = 1\ny = 2"),
    ("check(x)\n### BEGIN HIDDEN TESTS\ncheck(x, hidden=True)\n### END HIDDEN TESTS", "check(x)"),
    ("no markers\n  at all  \n", "no markers\n  at all  \n"),
])
def test_exercise_source_replaces_answers_and_removes_hidden_tests(src, expected):
    assert nbs.exercise_source(src) == expected


def test_exercise_source_of_a_markdown_answer_is_a_prompt():
    src = "Why?\n\n### BEGIN SOLUTION\nBecause the inertia was dropped.\n### END SOLUTION"
    assert nbs.exercise_source(src, cell_type="markdown") == f"Why?\n\n{nbs.MARKDOWN_PROMPT}"


def test_whole_cell_answer_keeps_its_indentation_and_gets_a_prompt():
    out = nbs.exercise_source("    ### BEGIN SOLUTION\n    x = 3\n    ### END SOLUTION\n")
    assert out == f"    {nbs.ANSWER_PROMPT}\n    x = ..."


@pytest.mark.parametrize("src, words", [
    ("### BEGIN SOLUTION\nx = 1", "never closed"),
    ("x = 1\n### END SOLUTION", "without a matching"),
    ("### BEGIN SOLUTION\n### BEGIN HIDDEN TESTS\n### END HIDDEN TESTS\n### END SOLUTION",
     "do not nest"),
    ("### BEGIN HIDDEN TESTS\nx\n### END SOLUTION", "'### END HIDDEN TESTS'"),
])
def test_unpaired_markers_are_reported_with_the_cell_and_line(src, words):
    with pytest.raises(nbs.MarkerError, match=re.escape(words)) as info:
        nbs.exercise_source(src, where="solutions/x.ipynb, cell 4")
    assert "solutions/x.ipynb, cell 4" in str(info.value)


@pytest.mark.parametrize("answered", ["x = 41 + 1", "x = (\n    42\n)", "x: int = 42"])
def test_the_exercise_of_an_answer_executes_and_leaves_an_ellipsis(answered):
    src = f"### BEGIN SOLUTION\n{answered}\n### END SOLUTION\nresult = x"
    env = {}
    exec(nbs.exercise_source(src), env)
    assert env["result"] is Ellipsis


# --- whole notebooks -----------------------------------------------------------------------
def solution_notebook():
    out = nbformat.v4.new_output("execute_result", {"text/plain": "42"}, execution_count=2)
    return notebook(
        nbformat.v4.new_markdown_cell("# Title"),
        code("%matplotlib inline\nimport sympy as sp\nimport course_lib as cl", execution_count=1,
             metadata={"execution": {"iopub.execute_input": "2024-01-01T00:00:00Z"},
                       "tags": ["keep-me"], "scrolled": True}),
        code("### BEGIN SOLUTION\nx = 42\n### END SOLUTION\nx", execution_count=2, outputs=[out]),
        code("### BEGIN HIDDEN TESTS\nassert x == 42\n### END HIDDEN TESTS", execution_count=3),
        kernelspec={"name": "python3", "display_name": "Python 3", "language": "python"},
        language_info={"name": "python", "version": "3.11.9"},
        widgets={"application/vnd.jupyter.widget-state+json": {"state": {}}})


def test_make_exercise_clears_outputs_metadata_and_hidden_cells():
    sol = solution_notebook()
    before = nbs.notebook_text(sol)
    ex = nbs.make_exercise(sol, name="01_demo")
    assert nbs.notebook_text(sol) == before, "the solution must not be modified"
    assert [c.cell_type for c in ex.cells] == ["markdown", "code", "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in ex.cells if c.cell_type == "code")
    assert ex.cells[1].metadata == {"tags": ["keep-me"]}
    assert ex.cells[1].source.split("\n")[-1] == nbs.HIDDEN_DECLARATION
    assert ex.cells[2].source == "x = ...\nx"
    assert set(ex.metadata) == {"kernelspec", "language_info"}
    assert ex.metadata.language_info == {"name": "python"}
    nbformat.validate(ex)


def test_generation_is_deterministic_and_independent_of_where_the_solution_ran():
    a = solution_notebook()
    b = nbformat.from_dict(json.loads(json.dumps(a)))
    b.metadata.language_info.version = "3.12.1"
    b.cells[1].execution_count = 7
    texts = {nbs.notebook_text(nbs.make_exercise(x, name="n")) for x in (a, b, a)}
    assert len(texts) == 1
    text = texts.pop()
    assert text.endswith("}\n") and "2024-01-01" not in text and "3.11.9" not in text
    assert json.loads(text)["cells"][0]["id"] == a.cells[0].id   # ids kept: minimal diffs


def test_cells_without_ids_get_stable_ones():
    nb = solution_notebook()
    nb.nbformat_minor = 4
    for c in nb.cells:
        del c["id"]
    one = nbs.make_exercise(nb, name="02_x")
    two = nbs.make_exercise(nb, name="02_x")
    assert [c.id for c in one.cells] == [c.id for c in two.cells]
    assert len({c.id for c in one.cells}) == len(one.cells)
    nbformat.validate(one)


def test_hidden_tests_need_the_course_import_to_be_declared():
    nb = notebook(code("import sympy as sp"),
                  code("### BEGIN HIDDEN TESTS\ncheck()\n### END HIDDEN TESTS"))
    with pytest.raises(nbs.MarkerError, match="hidden tests but no code cell"):
        nbs.make_exercise(nb, name="03_x")
    plain = notebook(code("import sympy as sp"))
    assert nbs.make_exercise(plain).cells[0].source == "import sympy as sp"   # nothing declared


def test_strip_outputs_clears_execution_state():
    nb = nbs.strip_outputs(solution_notebook())
    assert all(c.outputs == [] and c.execution_count is None
               and "execution" not in c.metadata for c in nb.cells if c.cell_type == "code")
    assert "widgets" not in nb.metadata


def test_generate_then_check_round_trip(tmp_path):
    sol, ex = tmp_path / "solutions", tmp_path / "exercises"
    sol.mkdir()
    nbs.write_notebook(solution_notebook(), sol / "01_demo.ipynb")
    report = nbs.check_exercises(sol, ex)
    assert report.missing == [ex / "01_demo.ipynb"] and not report.in_sync
    report = nbs.generate_exercises(sol, ex)
    assert report.missing == [ex / "01_demo.ipynb"]
    assert nbs.check_exercises(sol, ex).in_sync
    assert nbs.generate_exercises(sol, ex).up_to_date == [ex / "01_demo.ipynb"]   # nothing rewritten
    # An edit by hand is detected, and so is an exercise without a solution.
    (ex / "01_demo.ipynb").write_text((ex / "01_demo.ipynb").read_text().replace("x = ...", "x = 42"))
    (ex / "99_orphan.ipynb").write_text(nbs.notebook_text(notebook()))
    report = nbs.check_exercises(sol, ex)
    assert report.stale == [ex / "01_demo.ipynb"] and report.orphans == [ex / "99_orphan.ipynb"]
    assert "out of date" in report.summary() and "no solution for" in report.summary()


def test_unknown_names_and_missing_folders_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no solutions folder"):
        nbs.check_exercises(tmp_path / "nope", tmp_path / "ex")
    (tmp_path / "solutions").mkdir()
    with pytest.raises(FileNotFoundError, match="no solution notebook named"):
        nbs.check_exercises(tmp_path / "solutions", tmp_path / "ex", names=["07_x"])


# --- the course's notebooks ----------------------------------------------------------------
#: Stages that are projects: a solution and an exercise, no tutorial.
PROJECTS = {"08_final_project"}


def test_every_stage_has_a_tutorial_a_solution_and_an_exercise():
    stems = {f: {p.stem for p in (ROOT / f).glob("*.ipynb")} for f in FOLDERS}
    assert stems["solutions"] == stems["exercises"], "run `course exercises`"
    # the final project (stage 08) has no tutorial on purpose: the student models a mechanism
    # no tutorial works (docs/DESIGN.md, the curriculum)
    assert stems["solutions"] - PROJECTS <= stems["tutorials"]
    assert PROJECTS <= stems["solutions"] and not PROJECTS & stems["tutorials"]
    for stem in set().union(*stems.values()):
        assert re.fullmatch(r"\d\d_[a-z0-9_]+", stem), f"{stem}: name notebooks NN_topic.ipynb"


@pytest.mark.parametrize("path", COURSE_NOTEBOOKS, ids=ids(COURSE_NOTEBOOKS))
def test_notebook_conventions(path):
    nb = nbs.read_notebook(path)
    nbformat.validate(nb)
    cells = [c for c in nb.cells if c.cell_type == "code"]
    first = cells[0].source
    assert first.startswith("%matplotlib inline"), f"{path.name}: start with %matplotlib inline"
    for line in IMPORTS:
        assert line in first, f"{path.name}: the first code cell imports {line!r}"
    for c in cells:
        tags = set(c.metadata.get("tags", []))
        if "raises-exception" in tags:
            assert "nbval-check-output" in tags, (
                f"{path.name}: a cell that raises on purpose also needs the nbval-check-output tag")
        widget = any("application/vnd.jupyter.widget-view+json" in o.get("data", {})
                     for o in c.get("outputs", []))
        if widget:   # widget models and their timings differ from run to run
            assert "# NBVAL_IGNORE_OUTPUT" in c.source, f"{path.name}: a widget cell not ignored:\n{c.source[:200]}"


@pytest.mark.parametrize("path", EXECUTED, ids=ids(EXECUTED))
def test_stored_outputs_come_from_one_run_top_to_bottom(path):
    nb = nbs.read_notebook(path)
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), (
        f"{path.name}: execute it top to bottom in a fresh kernel before committing")
    for c in nb.cells:
        for out in c.get("outputs", []):
            if out.output_type == "error":
                assert "raises-exception" in c.metadata.get("tags", []), (
                    f"{path.name}: an error in an untagged cell:\n{c.source[:200]}")
            assert out.output_type != "stream" or out.name != "stderr", (
                f"{path.name}: stderr output (a warning?) in:\n{c.source[:200]}")


def test_tutorials_have_a_widget_and_an_animation():
    for path in sorted((ROOT / "tutorials").glob("*.ipynb")):
        text = path.read_text()
        assert "application/vnd.jupyter.widget-view+json" in text, f"{path.name}: no widget"
        if not path.name.startswith("00_"):
            assert "animation" in text, f"{path.name}: no animation"


def test_every_exercise_header_states_the_graders_time_limits():
    """The limits come from one definition (grading.Limits), also the defaults of `course grade`."""
    import argparse

    from course_lib.grading import Limits
    from course_lib.grading.cli import add_arguments
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args([])
    limits = Limits()
    assert (args.cell_timeout, args.timeout) == (limits.cell_timeout, limits.timeout)
    note = nbs.grading_note()
    assert f"longer than {limits.cell_timeout:g} s" in note and f"{limits.timeout:g} s" in note
    for path in sorted((ROOT / "solutions").glob("*.ipynb")):
        exercise = nbs.make_exercise(nbs.read_notebook(path), name=path.stem)
        header = next(c for c in exercise.cells if c.cell_type == "markdown")
        assert header.source.endswith(note), path.name
