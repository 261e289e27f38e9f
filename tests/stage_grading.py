"""One `course grade` batch over a stage's real assignment, shared by tests/test_grading_stageNN.py.

The batch holds the solution, the exercise as generated, one copy of the solution per
intuitive mistake with a line of the solution replaced by the mistaken line (the line must still
be in the solution, so that an edited solution cannot silently turn the mistake into a no-op),
and ``broken``: the solution as a student leaves it after working out of order
(:func:`broken_submission`: a fix below a check, run before it; a renamed answer; a provided
cell skipped). :func:`assert_graded_as_seen` then holds the batch to the rule of issue 18: a
question's grade is the last verdict its own check showed for the same answer.
"""
import json
import re
from pathlib import Path

import nbformat

from course_lib import notebooks as nbs
from course_lib.grading import KernelFactory, Limits, grade_batch, load_assignment

ROOT = Path(__file__).resolve().parents[1]
LIMITS = Limits(cell_timeout=120, timeout=300)


def grade_stage(root, stem, *, mistakes, assignment_cache, limits=LIMITS, broken=True):
    """``(assignment, records by submission name, output folder)`` of one batch in ``root``.

    ``mistakes`` maps a submission name to ``(right, wrong)``: the solution with every
    occurrence of the source text ``right`` replaced by ``wrong``; ``broken`` adds the
    submission of :func:`broken_submission` (its plan in ``root/broken.json``).
    """
    solution = ROOT / "solutions" / f"{stem}.ipynb"
    exercise = ROOT / "exercises" / f"{stem}.ipynb"
    factory = KernelFactory(limits, protected=[root, solution.parent])
    out = root / "out"
    try:
        assignment = load_assignment(solution, cache_dir=assignment_cache, factory=factory)
        subs = root / "subs"
        subs.mkdir()
        (subs / "solution.ipynb").write_bytes(solution.read_bytes())
        (subs / "exercise.ipynb").write_bytes(exercise.read_bytes())
        if broken:
            nb, plan = broken_submission(solution, assignment, skip=SKIP.get(stem))
            nbformat.write(nb, subs / "broken.ipynb")
            (root / "broken.json").write_text(json.dumps(plan))
        for name, (right, wrong) in mistakes.items():
            nb = nbformat.read(solution, as_version=4)
            assert any(right in c.source for c in nb.cells), \
                f"solutions/{stem}.ipynb no longer has {right!r}"
            for c in nb.cells:
                c.source = c.source.replace(right, wrong)
            # saved without the solution's outputs: a student's file shows what it ran
            nbformat.write(nbs.strip_outputs(nb), subs / f"{name}.ipynb")
        grade_batch(subs, assignment, out, workers=1, limits=limits, progress=False,
                    factory=factory)
    finally:
        factory.close()
    records = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, records, out


def by_id(record):
    """A record's questions by id."""
    return {q["id"]: q for q in record["questions"]}


#: The provided cell that the broken submission of each stage skips (not graded, read by no
#: later cell; stage 02's is the `eom` cell a hidden check used to read).
SKIP = {"01_single_pendulum": "s01-09c", "02_double_pendulum": "s02-06f",
        "03_four_bar": "s03-29", "04_parallel_platforms": "s04-23",
        "05_furuta_pendulum": "s05-15", "06_furuta_control": "s06-23",
        "07_vehicle_dae": "s07-42", "08_final_project": "s08-03"}


def _answer_cell(nb, q):
    """The solution cell right before the check of ``q`` whose answer region binds its name."""
    cell = nb.cells[q.cell - 1] if q.cell > 0 else None
    if cell is None or cell.cell_type != "code" or nbs.SOLUTION_BEGIN not in cell.source:
        return None
    for kind, indent, body in nbs._regions(cell.source.split("\n"), "cell"):
        bound = nbs._bound_names("\n".join(body)) if kind == "solution" and not indent else None
        if bound and any(q.answer in re.findall(r"\w+", b.split("=")[0]) for b in bound):
            return q.cell - 1, "\n".join(body)
    return None


def _read_elsewhere(nb, name, cells):
    return any(re.search(rf"\b{re.escape(name)}\b", c.source) for i, c in enumerate(nb.cells)
               if c.cell_type == "code" and i not in cells)


def broken_submission(solution, assignment, *, skip=None):
    """``(notebook, plan)``: the solution worked out of order, as it is saved.

    * ``out_of_order``: the first visible question's answer cell ends with ``X = ...`` (the
      student's first attempt) and the answer is written in a new cell below the check, run
      before the check was run again: the saved check shows ✓, the run from the top does not;
    * ``renamed``: the last question whose answer no other cell reads is renamed ``X_mine`` in
      its answer cell and in its check (the check the student ran judged ``X_mine``);
    * ``skipped``: the provided cell ``skip`` is deleted (nothing graded needs it).
    """
    nb = nbformat.read(solution, as_version=4)
    answers = [(q, _answer_cell(nb, q)) for q in assignment.questions
               if not q.hidden and q.answer.isidentifier() and not q.setup]
    answers = [(q, a) for q, a in answers if a is not None]
    first, (index, body) = answers[0]
    renamed = next(q for q, (i, _) in reversed(answers) if q is not first
                   and not _read_elsewhere(nb, q.answer, {i, q.cell}))
    for i in (renamed.cell - 1, renamed.cell):
        nb.cells[i].source = re.sub(rf"(?<![\w\"']){renamed.answer}\b(?![\"'])",
                                    renamed.answer + "_mine", nb.cells[i].source)
    answer_cell = nb.cells[index]
    answer_cell.source += f"\n{first.answer} = ...  # my first try"
    fix = nbformat.v4.new_code_cell(body, execution_count=answer_cell.execution_count)
    fix.id = "late-fix"
    nb.cells.insert(first.cell + 1, fix)
    at = next(i for i, c in enumerate(nb.cells) if c.get("id") == skip) if skip else None
    if skip:
        del nb.cells[at]
    label = f"cell {first.cell + 2 - (at is not None and at <= first.cell)}"
    return nb, {"out_of_order": first.id, "answer": first.answer, "fix_cell": label,
                "renamed": renamed.id, "renamed_answer": renamed.answer, "skipped": skip}


def assert_graded_as_seen(assignment, records, out):
    """The rule, on every record of the batch: each visible question's grade is the verdict the
    notebook's own check gave it (read from the kernel right after that check); the solution
    is graded as its saved outputs show; the broken submission loses only what its run from the
    top showed, and its out-of-order fix is sent to review with the fix cell named."""
    visible = [q.id for q in assignment.questions if not q.hidden]
    for name, rec in records.items():
        if "copied-answer" in {r["code"] for r in rec["reasons"]}:
            continue  # a forged export is not what the notebook's check saw; flagged instead
        for q in rec["questions"]:
            if q["seen"] is not None:
                assert q["status"] == q["seen"], (name, q["id"], q["message"])
    sol = by_id(records["solution"])
    for qid in visible:
        assert sol[qid]["status"] == sol[qid]["seen"] == sol[qid]["saved"] == "pass", sol[qid]
    assert records["solution"]["status"] == "graded", records["solution"]["reasons"]
    # a cell tagged raises-exception fails on purpose: no "cell raised an error" note
    assert "cell-errors" not in {n["code"] for n in records["solution"]["notes"]}
    if "broken" not in records:
        return
    plan = json.loads((out.parent / "broken.json").read_text())
    rec = records["broken"]
    got = by_id(rec)
    q = got[plan["out_of_order"]]
    assert (q["status"], q["saved"]) == ("unanswered", "pass"), q
    assert f"{plan['fix_cell']} (`" in q["changed"], q["changed"]
    assert f"sets `{plan['answer']}` and ran before it" in q["changed"], q["changed"]
    assert "changed-after-check" in {r["code"] for r in rec["reasons"]}
    r = got[plan["renamed"]]
    assert r["status"] == "pass" and f"Graded `{plan['renamed_answer']}_mine`" in r["message"], r
    # nothing else is lost: the skipped provided cell and the renaming cost no point
    others = [x for x in rec["questions"] if x["id"] != plan["out_of_order"]]
    assert all(x["status"] == "pass" for x in others), [(x["id"], x["message"]) for x in others
                                                        if x["status"] != "pass"]
    assert rec["score"] == assignment.max_points - got[plan["out_of_order"]]["points"]
    assert "changed-after-check" in (out / "feedback" / "broken.md").read_text() or \
        "Not what your notebook showed" in (out / "feedback" / "broken.md").read_text()
