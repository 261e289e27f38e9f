"""Graded as seen, end to end: ``course grade`` on a notebook built here gives the verdicts the
notebook showed (kernel tier: it starts grading kernels; the in-process corpus of answer forms is
tests/test_graded_as_seen.py)."""
from __future__ import annotations

import json

import course_lib as cl
from test_graded_as_seen import a, m, model, thd  # noqa: F401  (tests/ is on sys.path)

# --- end to end: `course grade` on a notebook built here -----------------------------------------
_SETUP = """import sympy as sp
import course_lib as cl
m, a, g, I = sp.symbols("m a g I")
th, thd, thdd = sp.symbols("theta theta_dot theta_ddot")
model = cl.single_pendulum()
double = cl.double_pendulum()
m1, m2, L1, a1, a2, I1, I2 = sp.symbols("m1 m2 L1 a1 a2 I1 I2")
th1, th2, t1d, t2d = sp.symbols("theta1 theta2 theta1_dot theta2_dot")
T2 = (I1 + m1*a1**2)*t1d**2/2 + I2*(t1d + t2d)**2/2 + m2*(L1**2*t1d**2 + a2**2*(t1d + t2d)**2
      + 2*L1*a2*t1d*(t1d + t2d)*sp.cos(th2))/2
V2 = -m1*g*a1*sp.cos(th1) - m2*g*(L1*sp.cos(th1) + a2*sp.cos(th1 + th2))
"""
# (answer cell of the solution, of the submission written another way); the check cells follow
_ANSWERS = [
    ("V = -m*g*a*sp.cos(th)", "V = m*g*a*(1 - sp.cos(th))"),                    # up to a constant
    ("T = (I + m*a**2)*thd**2/2", "T = sp.Matrix([[(I + m*a**2)*thd**2/2]])"),  # 1x1 Matrix
    ("eom = [(I + m*a**2)*thdd + m*g*a*sp.sin(th)]",
     "eom = [sp.Eq((I + m*a**2)*thdd, -m*g*a*sp.sin(th))]"),                    # Eq list
    ("eom2 = cl.lagrange(T2, V2, ['theta1', 'theta2'])\nM2h = sp.hessian(T2, (t1d, t2d))",
     "eom2 = cl.lagrange(T2, V2, ['theta2', 'theta1'])\n"                     # other order
     "M2h = sp.hessian(T2, (t1d, t2d)).T"),
]
_CHECKS = [
    'cl.check.potential_energy(V, model, question="V", points=1)',
    'cl.check.kinetic_energy(T, model, question="T", points=1)',
    'cl.check.equations(eom, model, question="eom", points=1)',
    'cl.check.equations(eom2, double, question="eom2", points=1)',
]
# a hidden check reads another answer the question asks for (M2h), never eom2 again
_HIDDEN = ['cl.check.mass_matrix(M2h, double, question="eom2_M", points=1, hidden=True)']


def _notebook(answers, hidden):
    import nbformat
    cells = [nbformat.v4.new_code_cell(_SETUP)]
    for answer, check in zip(answers, _CHECKS, strict=True):
        cells.append(nbformat.v4.new_code_cell(f"### BEGIN SOLUTION\n{answer}\n### END SOLUTION"))
        cells.append(nbformat.v4.new_code_cell(check))
    if hidden:
        cells.append(nbformat.v4.new_code_cell("### BEGIN HIDDEN TESTS\n" + "\n".join(_HIDDEN)
                                               + "\n### END HIDDEN TESTS"))
    nb = nbformat.v4.new_notebook(cells=cells)
    for i, c in enumerate(nb.cells):
        c.id = f"cell-{i}"
    return nb


def test_course_grade_gives_what_the_notebook_showed(tmp_path):
    """The answers written other ways, graded by the real command in a kernel: full marks, hidden
    checks included, and each visible verdict the one the same check gives in this process."""
    import csv

    import nbformat

    from course_lib.cli import main
    solution = tmp_path / "solutions" / "99_seen.ipynb"
    solution.parent.mkdir()
    nbformat.write(_notebook([s for s, _ in _ANSWERS], hidden=True), solution)
    subs = tmp_path / "subs"
    subs.mkdir()
    nbformat.write(_notebook([o for _, o in _ANSWERS], hidden=False), subs / "student.ipynb")
    wrong = [o for _, o in _ANSWERS]
    wrong[1] = "T = m*a**2*thd**2/2"                                          # point mass
    nbformat.write(_notebook(wrong, hidden=False), subs / "wrong.ipynb")
    out = tmp_path / "out"
    code = main(["grade", str(subs), "--assignment", str(solution), "--out", str(out),
                 "--workers", "1", "--quiet", "--cell-timeout", "300", "--timeout", "600"])
    assert code == 0
    record = json.loads((out / "records" / "student.json").read_text())
    got = {q["id"]: (q["status"], q["score"]) for q in record["questions"]}
    assert got == {q: ("pass", 1.0) for q in ("V", "T", "eom", "eom2", "eom2_M")}, \
        record["questions"]
    rows = {r["student_id"]: r for r in csv.DictReader((out / "gradebook.csv").open())}
    assert float(rows["student"]["total"]) == 5.0 and rows["student"]["status"] == "graded", rows
    assert float(rows["wrong"]["total"]) == 4.0, rows
    point_mass = next(q for q in json.loads((out / "records" / "wrong.json").read_text())[
        "questions"] if q["id"] == "T")
    in_process = cl.check.kinetic_energy(m * a**2 * thd**2 / 2, model("single"))
    assert point_mass["status"] == "fail" and point_mass["message"] == in_process.message
    assert point_mass["diagnosis"] == in_process.diagnosis
    assert "no rotational inertia" in point_mass["diagnosis"]
    # the visible verdicts are those the student saw: the same checks, in this process
    ns = {}
    exec(_SETUP + "\n".join(o for _, o in _ANSWERS), ns)  # noqa: S102 - the test's own text
    seen = {"V": cl.check.potential_energy(ns["V"], ns["model"]),
            "T": cl.check.kinetic_energy(ns["T"], ns["model"])}
    messages = {q["id"]: q["message"] for q in record["questions"]}
    for qid, result in seen.items():
        assert result.status == "pass" and messages[qid] == result.message
