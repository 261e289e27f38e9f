"""The ``course`` command (course_lib.cli)."""
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from course_lib import cli
from course_lib import notebooks as nbs

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def course(tmp_path, monkeypatch):
    (tmp_path / "solutions").mkdir()
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        "### BEGIN SOLUTION\nx = 42\n### END SOLUTION\nx")])
    nbs.write_notebook(nb, tmp_path / "solutions" / "01_demo.ipynb")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_exercises_generates_then_check_passes(course, capsys):
    assert cli.main(["exercises", "--check"]) == 1
    assert "missing: exercises/01_demo.ipynb" in capsys.readouterr().out
    assert cli.main(["exercises"]) == 0
    assert "created: exercises/01_demo.ipynb" in capsys.readouterr().out
    assert cli.main(["exercises", "--check"]) == 0
    assert "1 exercise(s) in sync" in capsys.readouterr().out


def test_check_fails_on_a_hand_edited_exercise_and_says_how_to_fix(course, capsys):
    cli.main(["exercises"])
    ex = course / "exercises" / "01_demo.ipynb"
    ex.write_text(ex.read_text().replace("x = ...", "x = 42"))
    assert cli.main(["exercises", "--check", "01_demo"]) == 1
    captured = capsys.readouterr()
    assert "out of date: exercises/01_demo.ipynb" in captured.out
    assert "Run `course exercises`" in captured.err


def test_bad_markers_and_missing_folders_give_status_2(course, capsys):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("### BEGIN SOLUTION\nx = 1")])
    nbs.write_notebook(nb, course / "solutions" / "02_bad.ipynb")
    assert cli.main(["exercises"]) == 2
    assert "02_bad, cell 1" in capsys.readouterr().err
    assert cli.main(["exercises", "--solutions", "nowhere"]) == 2
    assert "no solutions folder" in capsys.readouterr().err


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 2
    assert "exercises" in capsys.readouterr().out


def test_grade_is_loaded_only_when_asked(monkeypatch):
    calls = []
    monkeypatch.setattr(cli, "_add_grade", lambda sub, load: calls.append(load))
    cli.build_parser(["exercises", "--check"])
    cli.build_parser(["grade", "subs/"])
    assert calls == [False, True]


def test_grade_delegates_to_the_grading_cli(monkeypatch):
    from course_lib.grading import cli as grading_cli
    seen = {}
    monkeypatch.setattr(grading_cli, "run", lambda args: seen.setdefault("args", args) and 0 or 0)
    parser = cli.build_parser(["grade", "--help"])
    assert "grade" in parser.format_help()
    with pytest.raises(SystemExit) as info:
        cli.main(["grade", "--help"])
    assert info.value.code == 0


def test_the_course_command_checks_the_committed_exercises():
    """The same check as tests/test_exercises.py, through the installed entry point."""
    exe = Path(sys.executable).with_name("course")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "course_lib.cli"]
    done = subprocess.run(cmd + ["exercises", "--check"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
