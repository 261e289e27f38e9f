"""Graded as seen, stage 03: the grade of a closed-loop answer is the verdict the student saw.

A corpus of answer forms for the stage 03 questions (the loop closure, its Jacobian, the open
tree's and the reduced mass matrix, the multipliers and pin forces, the inverse-dynamics torque,
the numbers of the faulty steps), right ones in other forms and wrong ones with their
diagnosis, goes through both paths of ``tests/test_graded_as_seen.py``: the in-notebook check as
a student calls it, and the answer exported by the grading kernel's code (through JSON), decoded
and judged by the grader's ``judge``. Status, score, message and diagnosis must be identical.
The answers are derived here by hand (the loop closure, T of the open tree, Newton for the
coupler), not taken from the library, except the numbers of the analyses.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
import test_graded_as_seen as gas  # noqa: E402  (tests/ is on sys.path)
from course_lib import four_bar_dynamics as fbd
from test_graded_as_seen import graded  # noqa: E402  (tests/ is on sys.path): the grader's path

t = sp.Symbol("t")
L0, L1, L2, L3, g, tau = sp.symbols("L0 L1 L2 L3 g tau")
m1, m2, m3, a1, a2, a3 = sp.symbols("m1 m2 m3 a1 a2 a3")
h1, h2, h3, I1, I2, I3 = sp.symbols("h1 h2 h3 I1 I2 I3")
lam1, lam2 = sp.symbols("lambda1 lambda2")
TH = sp.symbols("theta1 theta2 theta3")
RATES = sp.symbols("theta1_dot theta2_dot theta3_dot")
ACCS = sp.symbols("theta1_ddot theta2_ddot theta3_ddot")
NAMES = ["theta1", "theta2", "theta3"]
_MODELS = {}


def model(key="four_bar"):
    if key not in _MODELS:
        _MODELS[key] = cl.four_bar() if key == "four_bar" else cl.four_bar(gravity="normal")
    return _MODELS[key]


# --- the hand derivations ----------------------------------------------------------------------
def _hand():
    q = [sp.Function(n)(t) for n in NAMES]
    e = lambda x: sp.Matrix([sp.cos(x), sp.sin(x)])               # noqa: E731
    n = lambda x: sp.Matrix([-sp.sin(x), sp.cos(x)])              # noqa: E731
    phi = list(L1 * e(q[0]) + L2 * e(q[1]) - sp.Matrix([L0, 0]) - L3 * e(q[2]))
    r = [a1 * e(q[0]) + h1 * n(q[0]), L1 * e(q[0]) + a2 * e(q[1]) + h2 * n(q[1]),
         sp.Matrix([L0, 0]) + a3 * e(q[2]) + h3 * n(q[2])]
    T = sum((m * ri.diff(t).dot(ri.diff(t)) / 2 for m, ri in zip((m1, m2, m3), r, strict=True)), sp.S.Zero)
    T += sum((I * qi.diff(t) ** 2 / 2 for I, qi in zip((I1, I2, I3), q, strict=True)), sp.S.Zero)
    V = g * (m1 * r[0][1] + m2 * r[1][1] + m3 * r[2][1])
    J = sp.Matrix(phi).jacobian(q)
    Lag = T - V
    rows = [Lag.diff(qi.diff(t)).diff(t) - Lag.diff(qi) - Q - (J.T * sp.Matrix([lam1, lam2]))[i]
            for i, (qi, Q) in enumerate(zip(q, (tau, 0, 0), strict=True))]
    lam = sp.solve(rows[1:], [lam1, lam2], dict=True)[0]
    F_A = m2 * r[1].diff(t, 2) - sp.Matrix([lam1, lam2]) + sp.Matrix([0, m2 * g])
    plain = cl.to_plain
    M = sp.hessian(plain(T), RATES).applyfunc(sp.expand)
    Jp = plain(J)
    s_dep = -Jp[:, 1:].LUsolve(Jp[:, 0])
    s = sp.Matrix([1, *s_dep])
    return dict(phi=[plain(x) for x in phi], J=Jp, M=M, J_red=(s.T * M * s)[0, 0], T=plain(T),
                lambda_x=plain(lam[lam1]), lambda_y=plain(lam[lam2]), F_A_x=plain(F_A[0]),
                tau=plain(rows[0].subs(tau, 0).subs(lam)))


@functools.cache
def derive():
    """The hand derivation, once, when the corpus is first built (seconds of SymPy: not at import)."""
    global H, PHI, JAC, M_AUG, J_RED, TAU, HOLD, HOLD_CROSSED
    H = _hand()
    PHI, JAC, M_AUG, J_RED, TAU = H["phi"], H["J"], H["M"], H["J_red"], H["tau"]
    HOLD, HOLD_CROSSED = numbers()
    

def numbers():
    m = model()
    hold = float(fbd.holding_torque(m, 1.0, branch="open")[0])
    other = float(fbd.holding_torque(m, 1.0, branch="crossed")[0])
    return hold, other


HOLD_OPTS = {"name": "holding_torque", "theta1": 1.0, "branch": "open"}


@dataclass
class Case:
    name: str
    kind: str
    answer: object
    status: str
    text: str | None = None
    options: dict | None = None


def dyn(expr):
    return cl.to_dynamic(expr, NAMES + ["tau"])


def corpus():
    derive()
    return [
    # loop closure
    Case("phi plain", "loop_closure", PHI, "pass", "correct."),
    Case("phi functions of t", "loop_closure", [dyn(x) for x in PHI], "pass"),
    Case("phi Matrix", "loop_closure", sp.Matrix(PHI), "pass"),
    Case("phi Eq list", "loop_closure",
         [sp.Eq(L1 * sp.cos(TH[0]) + L2 * sp.cos(TH[1]), L0 + L3 * sp.cos(TH[2])),
          sp.Eq(L1 * sp.sin(TH[0]) + L2 * sp.sin(TH[1]), L3 * sp.sin(TH[2]))], "pass"),
    Case("phi other sign", "loop_closure", [-x for x in PHI], "pass", "the other way round"),
    Case("phi y first", "loop_closure", PHI[::-1], "pass", "in the other order"),
    Case("phi scaled", "loop_closure", [2 * PHI[0], PHI[1] / 3], "pass", "scaled"),
    Case("phi times a function", "loop_closure", [PHI[0] * (3 + sp.sin(TH[1])), PHI[1]],
         "pass", "an equivalent set"),
    Case("phi floats", "loop_closure", [x.evalf() for x in PHI], "pass"),
    Case("phi rocker reversed", "loop_closure", [x.subs(L3, -L3) for x in PHI], "fail",
         "the rocker's vector O4 -> B is added instead of subtracted"),
    Case("phi ground reversed", "loop_closure", [x.subs(L0, -L0) for x in PHI], "fail",
         "the ground link's vector O -> O4"),
    Case("phi squared", "loop_closure", [PHI[0]**2 + PHI[1]**2, PHI[0]**2], "fail",
         "do not define the loop"),
    Case("phi one row", "loop_closure", PHI[:1], "invalid", "2 scalar equations"),
    Case("phi unanswered", "loop_closure", ..., "unanswered", "`...`"),
    Case("phi with a rate", "loop_closure", [PHI[0] + RATES[0], PHI[1]], "fail",
         "depends only on the coordinates"),
    # constraint Jacobian
    Case("J Matrix", "constraint_jacobian", JAC, "pass"),
    Case("J functions of t", "constraint_jacobian", JAC.applyfunc(dyn), "pass"),
    Case("J rows swapped and negated", "constraint_jacobian", -JAC[::-1, :], "pass",
         "another order"),
    Case("J of phi times a function", "constraint_jacobian",
         sp.Matrix([PHI[0] * (3 + sp.sin(TH[1])), PHI[1]]).jacobian(TH), "pass",
         "correct on the loop"),
    Case("J transposed", "constraint_jacobian", JAC.T, "fail", "is transposed"),
    Case("J of the reversed rocker", "constraint_jacobian", JAC.subs(L3, -L3), "fail",
         "the rocker's vector"),
    # mass matrices
    Case("M_aug Matrix", "augmented_mass_matrix", M_AUG, "pass"),
    Case("M_aug nested list", "augmented_mass_matrix", M_AUG.tolist(), "pass"),
    Case("M_aug trigsimp", "augmented_mass_matrix", M_AUG.applyfunc(sp.trigsimp), "pass"),
    Case("M_aug coupler inertia about A", "augmented_mass_matrix",
         M_AUG.subs(I2, I2 + m2 * (a2**2 + h2**2)), "fail",
         "the moment of inertia of the coupler about its pivot"),
    Case("M_aug rocker without parallel axis", "augmented_mass_matrix",
         M_AUG.subs({a3: 0, h3: 0}), "fail", "the rocker turns about its pivot"),
    Case("M_aug 2x2", "augmented_mass_matrix", M_AUG[:2, :2], "invalid", "3x3"),
    Case("J_red s^T M s", "reduced_mass_matrix", J_RED, "pass"),
    Case("J_red 1x1 Matrix", "reduced_mass_matrix", sp.Matrix([[J_RED]]), "pass"),
    Case("J_red functions of t", "reduced_mass_matrix", dyn(J_RED), "pass"),
    Case("J_red the crank alone", "reduced_mass_matrix", M_AUG[0, 0], "fail",
         "reduced inertia is not the model's"),
    Case("J_red crank inertia about O", "reduced_mass_matrix",
         J_RED.subs(I1, I1 + m1 * (a1**2 + h1**2)), "fail",
         "the moment of inertia of the crank about its pivot"),
    # the kinetic energy on the loop (all three rates, or the crank's alone)
    Case("T all three rates", "kinetic_energy", H["T"], "pass", "correct."),
    Case("T crank rate only", "kinetic_energy", J_RED * RATES[0]**2 / 2, "pass", "correct."),
    Case("T coupler inertia about A", "kinetic_energy", H["T"].subs(I2, I2 + m2 * (a2**2 + h2**2)),
         "fail", "the moment of inertia of the coupler about its pivot"),
    # multipliers and pin forces
    Case("lambda_x by hand", "pin_force", H["lambda_x"], "pass", options={"name": "lambda_x"}),
    Case("lambda_x as lambda1 (the unknown itself)", "pin_force", lam1, "fail",
         "the unknowns themselves", options={"name": "lambda_x"}),
    Case("lambda_x of -phi", "pin_force", -H["lambda_x"], "fail",
         "multiplier of the loop closure -phi", options={"name": "lambda_x"}),
    Case("lambda_x of 2 phi", "pin_force", H["lambda_x"] / 2, "fail",
         "multiplier of the loop closure 2*phi", options={"name": "lambda_x"}),
    Case("lambda_x of phi / L2", "pin_force", H["lambda_x"] * L2, "fail",
         "multiplier of the loop closure phi/L2", options={"name": "lambda_x"}),
    Case("lambda_y by hand", "pin_force", H["lambda_y"], "pass", options={"name": "lambda_y"}),
    Case("F_B_y as -lambda2", "pin_force", -lam2, "pass", options={"name": "F_B_y"}),
    Case("F_A_x by Newton", "pin_force", H["F_A_x"], "pass", options={"name": "F_A_x"}),
    Case("F_B_y reaction", "pin_force", lam2, "fail", "action and reaction",
         options={"name": "F_B_y"}),
    Case("F_A_x minus lambda sign", "pin_force", H["F_A_x"].subs(lam1, -lam1), "fail", None,
         options={"name": "F_A_x"}),
    Case("pin force no name", "pin_force", lam1, "invalid", "say which pin force"),
    # the torque
    Case("tau by hand", "crank_torque", TAU, "pass"),
    Case("tau functions of t", "crank_torque", dyn(TAU), "pass"),
    Case("tau gravity sign", "crank_torque", TAU.subs(g, -g), "fail",
         "gravity acts the wrong way"),
    Case("tau coupler inertia about A", "crank_torque", TAU.subs(I2, I2 + m2 * (a2**2 + h2**2)),
         "fail", "the coupler about its pivot"),
    Case("tau contains tau", "crank_torque", TAU + tau, "fail", "cannot contain tau"),
    # numbers
    Case("holding torque float", "loop_quantity", HOLD, "pass", options=HOLD_OPTS),
    Case("holding torque numpy", "loop_quantity", np.float64(HOLD), "pass", options=HOLD_OPTS),
    Case("holding torque Matrix", "loop_quantity", sp.Matrix([[HOLD]]), "pass",
         options=HOLD_OPTS),
    Case("holding torque other branch", "loop_quantity", HOLD_CROSSED, "fail",
         "assembled on the other branch", options=HOLD_OPTS),
    Case("holding torque sign", "loop_quantity", -HOLD, "fail", "wrong sign", options=HOLD_OPTS),
    Case("holding torque text", "loop_quantity", "0.1", "invalid", None, options=HOLD_OPTS),
]


# --- the two paths -----------------------------------------------------------------------------
def in_notebook(case, qid):
    """The check as a student calls it (test_graded_as_seen's path, on this stage's model)."""
    return gas.check_in_notebook(case, qid, model())


CORPUS = Lazy(corpus)     # built when first read, not at collection (tests/corpus.py)


def test_corpus_is_large_enough():
    assert len(CORPUS) >= 30
    assert sum(c.status != "pass" for c in CORPUS) >= 15
    assert len({c.name for c in CORPUS}) == len(CORPUS)


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(CORPUS, grade_is_the_verdict_seen) == len(CORPUS)


def grade_is_the_verdict_seen(case):
    seen, question = in_notebook(case, "q03")
    grade = graded(case, question)
    gas.assert_graded_as_seen(case, seen, grade)
