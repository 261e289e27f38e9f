"""`course release DIR` (course_lib.release) and `python3 tasks.py lab` as root."""
import importlib.util
from pathlib import Path

import nbformat
import pytest

from course_lib import cli
from course_lib import notebooks as nbs
from course_lib.release import ReleaseError, release, verify

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def released(tmp_path_factory):
    dest = tmp_path_factory.mktemp("release") / "student"
    return release(dest, root=ROOT)


def test_release_holds_tutorials_exercises_library_and_setup(released):
    dest = released.dest
    tutorials = sorted(p.name for p in (ROOT / "tutorials").glob("*.ipynb"))
    solutions = sorted(p.name for p in (ROOT / "solutions").glob("*.ipynb"))
    assert sorted(p.name for p in (dest / "tutorials").glob("*.ipynb")) == tutorials
    assert sorted(p.name for p in (dest / "exercises").glob("*.ipynb")) == solutions
    assert (dest / "course_lib" / "__init__.py").exists()
    assert (dest / "tasks.py").exists() and (dest / "pyproject.toml").exists()
    setup = (dest / "SETUP.md").read_text()
    assert "python3 tasks.py lab" in setup
    for name in solutions:
        assert f"exercises/{name}" in setup
    # the tutorials keep their worked outputs
    nb = nbs.read_notebook(dest / "tutorials" / tutorials[1])
    assert any(c.get("outputs") for c in nb.cells if c.cell_type == "code")


def test_release_gives_nothing_away(released):
    dest = released.dest
    assert not (dest / "solutions").exists()
    assert not (dest / "tests").exists() and not (dest / "benchmarks").exists()
    assert not list(dest.rglob("__pycache__"))
    hidden_ids = set()
    for sol in (ROOT / "solutions").glob("*.ipynb"):
        for cell in nbs.read_notebook(sol).cells:
            if nbs.HIDDEN_BEGIN in cell.source:
                hidden_ids |= {line.split('question="')[1].split('"')[0]
                               for line in cell.source.split("\n") if 'question="' in line}
    assert hidden_ids, "the solutions have hidden checks; the test must see them"
    for path in dest.rglob("*.ipynb"):
        text = path.read_text()
        assert "BEGIN SOLUTION" not in text and "BEGIN HIDDEN TESTS" not in text, path
        for qid in hidden_ids:
            assert f'question=\\"{qid}\\"' not in text, (path, qid)
    for ex in (dest / "exercises").glob("*.ipynb"):
        outputs = [c.get("outputs") for c in nbs.read_notebook(ex).cells if c.cell_type == "code"]
        assert not any(outputs), f"{ex.name} carries outputs (they could show answers)"


def test_release_exercises_equal_the_generation(released):
    for ex in (released.dest / "exercises").glob("*.ipynb"):
        expected = nbs.make_exercise(nbs.read_notebook(ROOT / "solutions" / ex.name), name=ex.stem)
        assert ex.read_text() == nbs.notebook_text(expected)


def test_verify_catches_a_leaked_solution(released, tmp_path):
    leak = tmp_path / "leak"
    (leak / "exercises").mkdir(parents=True)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        "### BEGIN SOLUTION\nx = 1\n### END SOLUTION")])
    nbs.write_notebook(nb, leak / "exercises" / "01_x.ipynb")
    with pytest.raises(ReleaseError, match="BEGIN SOLUTION.*give answers"):
        verify(leak, solutions_dir=ROOT / "solutions")
    (leak / "exercises" / "01_x.ipynb").unlink()
    (leak / "solutions").mkdir()
    with pytest.raises(ReleaseError, match="never holds solutions"):
        verify(leak, solutions_dir=ROOT / "solutions")


def test_release_refuses_a_non_empty_folder_and_a_wrong_root(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    assert cli.main(["release", str(tmp_path / "full"), "--root", str(ROOT)]) == 2
    assert "is not empty; choose a new folder or pass --force" in capsys.readouterr().err
    assert (tmp_path / "full" / "notes.txt").exists()
    assert cli.main(["release", str(tmp_path / "out"), "--root", str(tmp_path)]) == 2
    assert "has no tutorials/ folder" in capsys.readouterr().err
    with pytest.raises(ReleaseError, match="inside the course's own folders"):
        release(ROOT / "exercises" / "x", root=ROOT)


def test_release_command_writes_and_reports(tmp_path, capsys):
    assert cli.main(["release", str(tmp_path / "s"), "--root", str(ROOT)]) == 0
    out = capsys.readouterr().out
    assert "no solutions, no hidden checks" in out and str(tmp_path / "s") in out
    assert cli.main(["release", str(tmp_path / "s"), "--root", str(ROOT), "--force"]) == 0


def _tasks():
    spec = importlib.util.spec_from_file_location("course_tasks", ROOT / "tasks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_lab_passes_allow_root_as_root_only():
    tasks = _tasks()
    as_root = [str(c) for c in tasks.lab_command([], euid=0)]
    assert as_root[-1] == "--allow-root" and "lab" in as_root
    assert "--allow-root" not in [str(c) for c in tasks.lab_command([], euid=1000)]
    given = [str(c) for c in tasks.lab_command(["--allow-root"], euid=0)]
    assert given.count("--allow-root") == 1


def test_course_lab_passes_allow_root_as_root(monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(cli, "_is_root", lambda: True)

    def call(cmd):
        seen["cmd"] = cmd
        return 0
    monkeypatch.setattr(cli.subprocess, "call", call)
    assert cli.main(["lab", "--root", str(tmp_path)]) == 0
    assert seen["cmd"][-1] == "--allow-root"


def _check_calls(nb):
    import ast
    for cell in nb.cells:
        if cell.cell_type != "code" or "question=" not in cell.source:
            continue
        lines = [ln for ln in cell.source.split("\n") if not ln.strip().startswith("###")]
        tree = ast.parse("\n".join(lines))
        calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                 and any(k.arg == "question" for k in n.keywords)]
        yield cell, calls


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "solutions").glob("*.ipynb")))
def test_check_cells_hold_no_reference_expression(name):
    """A graded check gets the student's answer by name and the model; the library computes the
    reference, so the check cell shows nothing of the answer."""
    import ast
    nb = nbs.read_notebook(ROOT / "solutions" / name)
    seen = 0
    for cell, calls in _check_calls(nb):
        for call in calls:
            seen += 1
            assert isinstance(call.func, ast.Attribute) and ast.unparse(call.func).startswith(
                "cl.check."), ast.unparse(call)
            answer, *rest = call.args
            assert isinstance(answer, ast.Name) or (     # a name, or a pair of names: (A, B)
                isinstance(answer, ast.Tuple) and all(isinstance(e, ast.Name) for e in answer.elts)
            ), f"{name}: the answer must be a name or a tuple of names: {cell.source}"
            assert all(isinstance(a, ast.Name) for a in rest), cell.source
            for kw in call.keywords:     # options: literals, np.radians(...), dicts of literals
                if kw.arg in ("question", "points", "hidden"):
                    continue
                text = ast.unparse(kw.value)
                assert not any(bad in text for bad in ("eom", "outputs", "sp.", "Matrix")), (
                    f"{name}: option {kw.arg}={text} looks like a reference expression")
    assert seen, f"{name} has no graded checks"


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "solutions").glob("*.ipynb")))
def test_hidden_checks_are_never_stricter_than_visible_ones(name):
    """No hidden potential_energy(..., constant=False) behind a visible constant=True, and a hidden
    check never re-grades an answer the visible checks graded with the same kind."""
    nb = nbs.read_notebook(ROOT / "solutions" / name)
    visible, hidden = [], []
    import ast
    for _, calls in _check_calls(nb):
        for call in calls:
            kind = call.func.attr
            answer = ast.unparse(call.args[0])         # a name, or a pair such as (A, B)
            options = {k.arg: ast.unparse(k.value) for k in call.keywords
                       if k.arg not in ("question", "points", "hidden")}
            is_hidden = any(k.arg == "hidden" and ast.unparse(k.value) == "True"
                            for k in call.keywords)
            (hidden if is_hidden else visible).append((kind, answer, options))
    for kind, answer, options in hidden:
        assert options.get("constant") != "False", f"{name}: hidden check stricter on V"
        assert (kind, answer) not in {(k, a) for k, a, _ in visible}, (
            f"{name}: the hidden {kind} check re-grades {answer!r}, already graded visibly")


def test_the_skeleton_lists_the_answers_not_the_solutions_steps():
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("import course_lib as cl"),
        nbformat.v4.new_code_cell("### BEGIN SOLUTION\nr_G = sp.Matrix([a, b])\n"
                                  "T = m * r_G.dot(r_G) / 2\nhelper = 3\nV = helper * g\n"
                                  "### END SOLUTION"),
        nbformat.v4.new_code_cell("cl.check.kinetic_energy(T, model, question='T')"),
        nbformat.v4.new_code_cell("### BEGIN HIDDEN TESTS\n"
                                  "cl.check.potential_energy(V, model, question='V', hidden=True)\n"
                                  "### END HIDDEN TESTS"),
    ])
    source = nbs.make_exercise(nb).cells[1].source
    assert "T = ..." in source and "V = ..." in source     # read by a check, a hidden one too
    assert "r_G" not in source and "helper" not in source  # the solution's own steps
    # the committed exercises follow the rule: no solution step of stage 01 is listed
    ex01 = nbs.read_notebook(ROOT / "exercises" / "01_single_pendulum.ipynb")
    text = "\n".join(c.source for c in ex01.cells)
    assert "run_point = ..." not in text and "swing = ..." not in text
    assert "period_point = ..." in text and "R_peak = ..." in text
