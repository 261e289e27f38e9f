"""Graded as seen, by construction: the rules the grader and the exercise generator enforce, on
the real solutions and on notebooks made here, without starting a kernel (the stages' grading
batches check the same end to end: tests/stage_grading.py).

* what an exercise hands out is never a copied answer (stage 00 Q3's ``T2``);
* a hidden check reads only an answer a graded question asks for by name, as it was at that
  question's check, and never grades an answer twice (the removed hidden checks of stages 02, 05
  and 06 are refused);
* a crash inside one of our checks is a review (``check-error``) with its traceback, never the
  student's invalid answer;
* a cell that timed out or raised is named as the reason, as the student finds it;
* a saved ✓ that the run from the top contradicts, or an out-of-order fix, is a review
  (``changed-after-check``) naming the cells.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import nbformat
import pytest
import sympy as sp

import course_lib as cl
from course_lib import notebooks as nbs
from course_lib.grading import _export, submission
from course_lib.grading.assignment import AssignmentError, Question, load_assignment
from course_lib.grading.execute import CellRun, Execution, Exported, cell_label, plan_exports
from course_lib.grading.provenance import find_copies, library_bindings
from course_lib.grading.verdict import QuestionVerdict, judge

ROOT = Path(__file__).resolve().parents[1]


def solution(stem):
    return nbs.read_notebook(ROOT / "solutions" / f"{stem}.ipynb")


def code_sources(nb):
    return [c.source for c in nb.cells if c.cell_type == "code"]


# --- what the exercise provides is never copied ----------------------------------------------
def test_stage00_mass_matrix_from_the_given_energy_is_not_copied():
    nb = solution("00_getting_started")
    provided = nbs.provided_statements(nb)
    assert "T2 = cl.to_plain(double.kinetic_energy)" in provided
    sources = code_sources(nb)
    # without knowing what the exercise gives, the solution's own answer looks copied ...
    assert "M" in library_bindings(sources, ["M"])
    # ... and it is not: the Hessian of the given T2 is the student's work
    assert library_bindings(sources, ["M"], provided=provided) == {}
    q = Question(id="M", kind="mass_matrix", points=1, hidden=False, answer="M")
    v = QuestionVerdict(id="M", kind="mass_matrix", points=1, hidden=False, status="pass")
    index = next(i for i, s in enumerate(sources) if "question=\"M\"" in s)
    assert find_copies(sources, [q], [v], {"M": Exported("M", data={}, cell=index)},
                       provided=provided) == []
    # taking the answer from the model is still a copy, given statements or not
    copied = sources[:index] + ["M = double.eom.mass_matrix"] + sources[index:]
    assert "M" in library_bindings(copied, ["M"], provided=provided)


# --- the rule of hidden checks ---------------------------------------------------------------
def test_the_solutions_hidden_checks_follow_the_rule():
    anchors = {p.stem: nbs.hidden_anchors(nbs.read_notebook(p), name=p.name)
               for p in sorted((ROOT / "solutions").glob("*.ipynb"))}
    assert len(anchors) == 9
    assert anchors["08_final_project"] == {"closure_leg3": "closure"}
    assert anchors["03_four_bar"] == {"lambda_y": "lambda"}
    assert anchors["04_parallel_platforms"] == {"closure_leg2": "closure", "ik_leg3_mode": "ik"}
    for stem in ("02_double_pendulum", "05_furuta_pendulum", "06_furuta_control"):
        assert anchors[stem] == {}, stem


# the hidden checks issue 18 found, put back where they were (after the cell with this id)
REMOVED = [
    ("02_double_pendulum", "s02-06f",
     'cl.check.forcing(eom, model, question="eom_forcing", points=1, hidden=True)',
     "reads `eom`, which no graded question asks for by name"),
    ("05_furuta_pendulum", "s05-12",
     'kane_M = system.mass_matrix if system is not ... else ...\n'
     'cl.check.mass_matrix(kane_M, model, question="kane_M", points=1, hidden=True)',
     "grades `system` again, already graded by the visible question 'kane'"),
    ("05_furuta_pendulum", "s05-18",
     'AB_down = linear_ab(0) if A_up is not ... else ...\n'
     'cl.check.linearization(AB_down, model, equilibrium={"theta2": 0}, question="AB_down", '
     'points=1, hidden=True)',
     "calls `linear_ab(0)`, but the exercise's own code never calls `linear_ab` that way"),
    ("06_furuta_control", "s06-31",
     'cl.check.lqr_gain(K, model, equilibrium=UP, question="K_stabilizes", points=1, '
     'hidden=True)',
     "grades `K` again, already graded by the visible question 'K'"),
]


def _with_hidden(stem, after_id, code):
    nb = solution(stem)
    at = next(i for i, c in enumerate(nb.cells) if c.get("id") == after_id)
    cell = nbformat.v4.new_code_cell(f"{nbs.HIDDEN_BEGIN}\n{code}\n{nbs.HIDDEN_END}")
    cell.id = "put-back"
    nb.cells.insert(at + 1, cell)
    return nb


@pytest.mark.parametrize("stem,after_id,code,words", REMOVED, ids=[r[2][:40] for r in REMOVED])
def test_a_hidden_check_that_breaks_the_rule_is_refused(stem, after_id, code, words, tmp_path):
    nb = _with_hidden(stem, after_id, code)
    with pytest.raises(nbs.HiddenCheckError, match="hidden check") as info:
        nbs.hidden_anchors(nb, name=stem)
    assert words in str(info.value)
    with pytest.raises(nbs.HiddenCheckError):      # `course exercises` and `course release`
        nbs.make_exercise(nb, name=stem)
    path = tmp_path / f"{stem}.ipynb"                # the grader, before it runs anything
    nbs.write_notebook(nb, path)
    with pytest.raises(AssignmentError, match="hidden check"):
        load_assignment(path, self_test=False)


def test_a_hidden_answer_is_read_at_the_check_of_the_question_that_asks_for_it():
    nb = solution("03_four_bar")
    sources = code_sources(nb)
    questions = [Question(id="lambda", kind="pin_force", points=2, hidden=False,
                          answer="lambda_x"),
                 Question(id="lambda_y", kind="pin_force", points=1, hidden=True,
                          answer="lambda_y", after="lambda")]
    # a student's scratch cell at the end reuses the name
    plan = plan_exports(sources + ["lambda_y = 0  # scratch"], questions)
    check = next(i for i, s in enumerate(sources) if 'question="lambda"' in s)
    assert "lambda_y" in plan.final_after[check]
    assert plan.checkpoint_after[len(sources)] == ["lambda_y"]  # a checkpoint only: not final


# --- a crash inside a check -------------------------------------------------------------------
def test_a_crash_inside_a_check_is_a_review_with_its_traceback(monkeypatch):
    from course_lib.check import kinds

    def boom(*args, **kwargs):
        raise ZeroDivisionError("a bug of ours")

    monkeypatch.setitem(kinds.KINDS, "mass_matrix",
                        dataclasses.replace(kinds.KINDS["mass_matrix"], judge=boom))
    m, a, I = sp.symbols("m a I")
    seen = cl.check.mass_matrix(sp.Matrix([[I + m * a**2]]), cl.single_pendulum())
    assert seen.status == "invalid" and "Please tell your instructor" in seen.message
    assert "ZeroDivisionError: a bug of ours" in seen.details["check_error"]
    q = Question(id="M", kind="mass_matrix", points=2, hidden=False, answer="M",
                 model={"builder": "single_pendulum", "options": {}})
    data = json.loads(json.dumps(_export.encode(sp.Matrix([[I + m * a**2]]))))
    v = judge(q, Exported("M", data=data, where="check cell"))
    assert (v.status, v.score) == ("error", 0.0)
    assert "Traceback" in v.traceback and "a bug of ours" in v.traceback
    assert "not in your answer" in v.message
    rec = submission._finish(submission._record("s", _Assignment(), "", 0, ""), [], [v])
    assert rec["status"] == "needs review"
    assert [r["code"] for r in rec["reasons"]] == ["check-error"]
    assert "a bug of ours" in rec["questions"][0]["traceback"]


@dataclasses.dataclass
class _Assignment:
    name: str = "x"
    sha256: str = ""
    max_points: float = 2.0


# --- cells named as the student sees them -----------------------------------------------------
def _saved(cells):
    """A notebook file's bytes from ``(type, source, count, outputs, tags)`` tuples."""
    raw = []
    for i, (kind, source, count, outputs, tags) in enumerate(cells):
        cell = {"cell_type": kind, "id": f"c{i}", "metadata": {"tags": tags} if tags else {},
                "source": source}
        if kind == "code":
            cell.update(execution_count=count, outputs=outputs)
        raw.append(cell)
    return json.dumps({"cells": raw, "metadata": {}, "nbformat": 4,
                       "nbformat_minor": 5}).encode()


def _shows(text):
    return [{"output_type": "execute_result", "execution_count": 1, "metadata": {},
             "data": {"text/plain": text}}]


def test_cells_are_numbered_as_in_jupyterlab_with_their_first_line():
    data = _saved([("markdown", "# Title", None, [], []),
                   ("code", "import sympy as sp", 1, [], []),
                   ("markdown", "## Question 1", None, [], []),
                   ("code", "### BEGIN SOLUTION\ntau_expr = 1\n### END SOLUTION", 2, [],
                    ["raises-exception"])])
    nb, _ = submission.read_notebook(data)
    assert [cell_label(nb, i) for i in range(2)] == ["cell 2 (`import sympy as sp`)",
                                                     "cell 4 (`tau_expr = 1`)"]
    infos = nb.metadata["course_lib_cells"]
    assert infos[1]["tags"] == ["raises-exception"] and infos[1]["count"] == 2


def _execution(run, binds="tau_expr"):
    ex = Execution(cells=[CellRun(0, "ok", label="cell 2 (`import sympy as sp`)"), run])
    ex.binders = {binds: [run.index]}
    ex.names = ["tau_expression", "sp"]
    return ex


def test_a_timed_out_cell_is_reported_as_timed_out_not_as_a_missing_name():
    run = CellRun(1, "timeout", seconds=60.0, label="cell 14 (`tau_expr = sp.solve(rows, tau)`)",
                  error="timed out after 60 s (the grader's limit per cell)")
    q = Question(id="tau", kind="crank_torque", points=2, hidden=False, answer="tau_expr")
    v = judge(q, Exported("tau_expr", missing=True, where="end"), _execution(run))
    assert v.status == "not-run" and v.score == 0
    assert "cell 14 (`tau_expr = sp.solve(rows, tau)`)" in v.message
    assert "timed out after 60 s" in v.message
    assert "defines no" not in v.message and "keep the variable name" not in v.message


def test_a_cell_that_raised_is_reported_not_as_a_rename():
    run = CellRun(1, "error", label="cell 14 (`tau_expr = solve(rows)`)",
                  error="NameError: name 'solve' is not defined")
    q = Question(id="tau", kind="crank_torque", points=2, hidden=False, answer="tau_expr")
    v = judge(q, Exported("tau_expr", missing=True, where="end"), _execution(run))
    assert v.status == "missing"
    assert "cell 14 (`tau_expr = solve(rows)`), which sets `tau_expr`, raised NameError" \
        in v.message
    assert "Did you rename it" not in v.message


# --- changed after the check ------------------------------------------------------------------
ANSWER = "### BEGIN SOLUTION\nT = ...\n### END SOLUTION"
CHECK = 'cl.check.kinetic_energy(T, model, question="T", points=2)'
FIX = "T = (I + m*a**2)*theta_dot**2/2"


def _graded_as(status):
    return QuestionVerdict(id="T", kind="kinetic_energy", points=2, hidden=False, status=status)


def _changed(cells, status, seen):
    nb, _ = submission.read_notebook(_saved(cells))
    q = Question(id="T", kind="kinetic_energy", points=2, hidden=False, answer="T")
    plan = plan_exports([c.source for c in nb.cells], [q])
    check = next(i for i, c in enumerate(nb.cells) if "question=" in c.source)
    ex = Execution(labels={i: cell_label(nb, i) for i in range(len(nb.cells))})
    ex.values["seen:T"] = Exported("seen:T", data=_export.encode(seen), where="check cell",
                                   cell=check)
    v = _graded_as(status)
    problems = submission._changed(nb, type("A", (), {"questions": [q]})(), plan, [v], ex)
    return v, problems


def test_a_fix_below_the_check_run_before_it_is_a_review_naming_the_cells():
    ok = "✓ kinetic energy [question T, 2/2 points]: correct."
    v, problems = _changed([("markdown", "# 01", None, [], []),
                            ("code", ANSWER, 1, [], []),
                            ("code", CHECK, 3, _shows(ok), []),
                            ("code", FIX, 2, [], [])], "unanswered", "unanswered")
    assert [code for code, _ in problems] == ["changed-after-check"]
    assert (v.saved, v.seen) == ("pass", "unanswered")
    assert "shows ✓ pass at its check, cell 3" in v.changed
    assert f"cell 4 (`{FIX}`), below the check, sets `T` and ran before it" in v.changed


def test_a_saved_pass_the_run_from_the_top_contradicts_is_a_review():
    ok = "✓ kinetic energy [question T, 2/2 points]: correct."
    v, problems = _changed([("code", ANSWER, 1, [], []), ("code", CHECK, 2, _shows(ok), [])],
                           "fail", "fail")
    assert [code for code, _ in problems] == ["changed-after-check"]
    assert "run from the top it gives ✗ fail" in v.changed


def test_what_was_seen_and_graded_alike_is_no_review():
    bad = "✗ kinetic energy [question T, 0/2 points]: your kinetic energy is not the model's."
    for cells, status in (([("code", ANSWER, 1, [], []), ("code", CHECK, 2, _shows(bad), [])],
                           "fail"),
                          ([("code", ANSWER, 1, [], []), ("code", CHECK, 2, [], []),
                            ("code", FIX, 3, [], [])], "fail"),      # a fix run after the check
                          ([("code", ANSWER, None, [], []), ("code", CHECK, None, [], [])],
                           "unanswered")):
        v, problems = _changed(cells, status, status)
        assert problems == [] and v.changed == "", cells


def test_a_renamed_answer_is_read_as_the_students_check_judged_it():
    q = Question(id="T", kind="kinetic_energy", points=2, hidden=False, answer="T")
    plan = plan_exports(["T_mine = 1", 'cl.check.kinetic_energy(T_mine, model, question="T")'],
                        [q])
    assert plan.read_as == {"T": "T_mine"} and "T_mine" in plan.final_after[1]
    # a call is never re-run by the export: only names, attributes and constant subscripts
    plan = plan_exports(['cl.check.kinetic_energy(f(), model, question="T")'], [q])
    assert plan.read_as == {}
