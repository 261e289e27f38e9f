"""Graded as seen, stage 07: each answer's grade is the verdict the student saw in the notebook.

The answer forms of the stage 07 questions (the double pendulum reduced by hand, the raw DAE's
rank, the vehicle's roll gain and yaw rate), right ones written other ways and wrong ones with
the mistake made in the derivation, through both paths of tests/test_graded_as_seen.py (the
same in-process pattern, here without that module's own corpus): the check as a student calls
it, and the answer exported by the grading kernel's code, decoded and judged by the grader's
``verdict``. The answers are
derived here by hand: Newton-Euler of each link, the moment balance about the roll axis, the
linear bicycle model.
"""
from __future__ import annotations

from dataclasses import dataclass

import functools

import numpy as np
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
import test_graded_as_seen as gas  # noqa: E402  (tests/ is on sys.path)

MODELS = {"double": cl.double_pendulum(), "vehicle": cl.vehicle()}


@dataclass
class Case:
    name: str
    kind: str
    model: str
    answer: object
    status: str
    text: str | None = None
    options: dict | None = None


def in_notebook(case, qid):
    """The check as a student calls it (test_graded_as_seen's path, on this stage's model)."""
    return gas.check_in_notebook(case, qid, MODELS[case.model])


graded = gas.graded


t = sp.Symbol("t")
m1, m2, L1, L2, a1, a2, I1, I2, g = sp.symbols("m1 m2 L1 L2 a1 a2 I1 I2 g")
th1, th2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
Rx, Ry, Px, Py = sp.symbols("R_x R_y P_x P_y")
down = lambda angle: sp.Matrix([sp.sin(angle), -sp.cos(angle)])
cross = lambda r, f: r[0] * f[1] - r[1] * f[0]
r_A, r_G1 = L1 * down(th1), a1 * down(th1)
r_G2 = r_A + a2 * down(th1 + th2)
R, P = sp.Matrix([Rx, Ry]), sp.Matrix([Px, Py])
W = lambda m: sp.Matrix([0, -m * g])
acc = [th1.diff(t, 2), th2.diff(t, 2)]


@functools.cache
def derive():
    """The elimination by hand, once, when the corpus is first built (not at import)."""
    global P_sol, R_sol, forces, euler, reduced, M_red, F_red, qdd, explicit, qdd_compact
    # Newton of each link, solved: P = m2 (a_G2 - g), R = m1 (a_G1 - g) + P
    P_sol = m2 * r_G2.diff(t, 2) - W(m2)
    R_sol = m1 * r_G1.diff(t, 2) - W(m1) + P_sol
    forces = {Rx: R_sol[0], Ry: R_sol[1], Px: P_sol[0], Py: P_sol[1]}
    euler = [I1 * th1.diff(t, 2) - cross(-r_G1, R) - cross(r_A - r_G1, -P),
             I2 * (th1 + th2).diff(t, 2) - cross(r_A - r_G2, P)]
    reduced = [sp.expand(e.subs(forces)) for e in euler]
    M_red = sp.Matrix(reduced).jacobian(acc)
    F_red = -(sp.Matrix(reduced) - M_red * sp.Matrix(acc)).expand()
    qdd = M_red.LUsolve(F_red)
    explicit = [acc[i] - qdd[i] for i in range(2)]
    # a compact equivalent of qdd (what simplify gives, without its tens of seconds): M and F
    # simplified entry by entry, then solved by the adjugate
    M_s, F_s = M_red.applyfunc(sp.trigsimp), F_red.applyfunc(sp.trigsimp)
    qdd_compact = M_s.adjugate() * F_s / sp.factor_terms(M_s.det())


D = MODELS["vehicle"].defaults()
K = D["K_phi_f"] + D["K_phi_r"]
GAIN = D["m_s"] * D["h_g"] / (K - D["m_s"] * D["g"] * D["h_g"])
BIKE = dict(a=1.2, b=1.8, C_alpha_f=5e4, C_alpha_r=7e4, U=15.0)
B = {**D, **BIKE}
DELTA = 1e-3
L_, MASS = B["a"] + B["b"], B["m_s"] + B["m_u"]
UNDER = MASS * (B["b"] / (2 * B["C_alpha_f"]) - B["a"] / (2 * B["C_alpha_r"])) / L_
YAW = B["U"] * DELTA / (L_ + UNDER * B["U"] ** 2)
ROLL = dict(name="roll_gain", rtol=1e-4)  # question 5: 5 significant figures
YAW_OPTS = dict(name="steady_yaw_rate", amplitude=DELTA, parameters=BIKE, rtol=1e-4)
RANK = dict(name="raw_dae_rank")
EXPLICIT = dict(form="explicit")  # question 3 asks for the equations solved for the accelerations


def plain(e):
    return cl.to_plain(e)


def cases():
    derive()
    out = []
    for name, expr in (("R_x", R_sol[0]), ("R_y", R_sol[1])):
        o = dict(name=name)
        out += [
            Case(f"{name} as solved", "output", "double", forces[sp.Symbol(name)], "pass", options=o),
            Case(f"{name} plain symbols", "output", "double", plain(expr), "pass", options=o),
            Case(f"{name} expanded trig", "output", "double", sp.expand(sp.expand_trig(expr)),
                 "pass", options=o),
            Case(f"{name} 1x1 Matrix", "output", "double", sp.Matrix([[expr]]), "pass", options=o),
            Case(f"{name} Eq", "output", "double", sp.Eq(sp.Symbol(name), expr), "pass", options=o),
            Case(f"{name} on the ground (sign)", "output", "double", -expr, "fail",
                 f"{name} has the wrong sign", options=o),
            Case(f"{name} link 1 alone (P forgotten)", "output", "double",
                 (m1 * r_G1.diff(t, 2) - W(m1))[0 if name == "R_x" else 1], "fail",
                 f"your {name} is not the model's", options=o),
        ]
    out += [
        Case("R_y without the weights", "output", "double",
             R_sol[1] - (m1 + m2) * g, "fail", "no gravity", options=dict(name="R_y")),
        Case("reduced, Euler about each centre", "equations", "double", reduced, "pass",
             "constant combinations"),
        Case("reduced, Matrix", "equations", "double", sp.Matrix(reduced), "pass"),
        Case("reduced, other side", "equations", "double", [-e for e in reduced], "pass"),
        Case("reduced, reversed", "equations", "double", reduced[::-1], "pass"),
        Case("reduced, plain symbols", "equations", "double", [plain(e) for e in reduced], "pass"),
        Case("reduced, Eq forms", "equations", "double",
             [sp.Eq(M_red[i, 0] * acc[0] + M_red[i, 1] * acc[1], F_red[i]) for i in range(2)],
             "pass"),
        Case("reduced, summed rows (about O)", "equations", "double",
             [reduced[0] + reduced[1], reduced[1]], "pass"),
        Case("reduced, forces not substituted", "equations", "double", euler, "invalid",
             "`P_x` is not a symbol of this model"),
        Case("reduced, link 2 turning by theta2'' alone", "equations", "double",
             [reduced[0], sp.expand(reduced[1] - I2 * th1.diff(t, 2))], "fail",
             "angular velocity of link 2 is theta1_dot + theta2_dot"),
        Case("reduced, the -P moment at the elbow forgotten", "equations", "double",
             [sp.expand((I1 * th1.diff(t, 2) - cross(-r_G1, R)).subs(forces)), reduced[1]],
             "fail", "equation 0 is not satisfied by the model's motion"),
        Case("explicit, list", "equations", "double", explicit, "pass", "solved for the accelerations",
             options=EXPLICIT),
        Case("explicit, solved dict", "equations", "double",
             {acc[i]: qdd[i] for i in range(2)}, "pass", options=EXPLICIT),
        Case("explicit, Eq forms", "equations", "double",
             [sp.Eq(acc[i], qdd[i]) for i in range(2)], "pass", options=EXPLICIT),
        Case("explicit, simplified", "equations", "double",
             [acc[i] - qdd_compact[i] for i in range(2)], "pass", options=EXPLICIT),
        Case("explicit, reversed and other side", "equations", "double",
             [qdd[1] - acc[1], qdd[0] - acc[0]], "pass", options=EXPLICIT),
        Case("explicit, the reduced form handed in (not solved)", "equations", "double",
             list(reduced), "fail", "not solved for the accelerations", options=EXPLICIT),
        Case("explicit, solved rows scaled by 2", "equations", "double",
             [2 * (acc[i] - qdd[i]) for i in range(2)], "fail", "not solved for the accelerations",
             options=EXPLICIT),
        Case("explicit, M and F swapped into F/M entrywise", "equations", "double",
             [acc[i] - F_red[i] / M_red[i, i] for i in range(2)], "fail",
             "equation 0 and equation 1 are not satisfied", options=EXPLICIT),
        Case("rank, int", "quantity", "vehicle", 6, "pass", options=RANK),
        Case("rank, numpy int", "quantity", "vehicle", np.int64(6), "pass", options=RANK),
        Case("rank, sympy Integer", "quantity", "vehicle", sp.Integer(6), "pass", options=RANK),
        Case("rank, the size instead", "quantity", "vehicle", 16, "fail", "size of the matrix",
             options=RANK),
        Case("rank, only the 3 accelerations", "quantity", "vehicle", 3, "fail", "50 % too small",
             options=RANK),
        Case("roll gain, float", "quantity", "vehicle", float(GAIN), "pass", options=ROLL),
        Case("roll gain, numpy", "quantity", "vehicle", np.float64(GAIN), "pass", options=ROLL),
        Case("roll gain, sympy Float", "quantity", "vehicle", sp.Float(GAIN), "pass", options=ROLL),
        Case("roll gain, exact fraction", "quantity", "vehicle",
             sp.Rational(2300 * 3, 10) / (200000 - sp.Rational(2300 * 981 * 3, 1000)), "pass",
             options=ROLL),
        Case("roll gain, as printed to 6 figures", "quantity", "vehicle", float(f"{GAIN:.6g}"),
             "pass", options=ROLL),
        Case("roll gain, a calculator's 3 figures", "quantity", "vehicle", float(f"{GAIN:.3g}"),
             "fail", "rounded too coarsely: it has 3 significant figures, and this question asks "
             "for 5", options=ROLL),
        Case("roll gain without the weight's moment", "quantity", "vehicle",
             D["m_s"] * D["h_g"] / K, "fail", "moment of the weight", options=ROLL),
        Case("roll gain with h_r", "quantity", "vehicle",
             D["m_s"] * D["h_r"] / (K - D["m_s"] * D["g"] * D["h_r"]), "fail",
             "roll centre h_r", options=ROLL),
        Case("roll gain with h_r + h_g", "quantity", "vehicle",
             D["m_s"] * 0.8 / (K - D["m_s"] * D["g"] * 0.8), "fail", "h_r + h_g", options=ROLL),
        Case("yaw rate, float", "quantity", "vehicle", float(YAW), "pass", options=YAW_OPTS),
        Case("yaw rate, 0-d array", "quantity", "vehicle", np.array(YAW), "pass",
             options=YAW_OPTS),
        Case("yaw rate, kinematic", "quantity", "vehicle", B["U"] * DELTA / L_, "fail",
             "kinematic yaw rate", options=YAW_OPTS),
        Case("yaw rate, one tyre's stiffness per axle", "quantity", "vehicle",
             B["U"] * DELTA / (L_ + 2 * UNDER * B["U"] ** 2), "fail", "one tyre's cornering stiffness",
             options=YAW_OPTS),
    ]
    return out


CASES = Lazy(cases)       # built when first read, not at collection (tests/corpus.py)


def test_corpus_is_large_enough():
    assert len(CASES) >= 30 and sum(c.status != "pass" for c in CASES) >= 10
    assert all(c.text for c in CASES if c.status != "pass")     # every wrong answer's words
    assert len({c.name for c in CASES}) == len(CASES)


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(CASES, grade_is_the_verdict_seen) == len(CASES)


def grade_is_the_verdict_seen(case):
    seen, question = in_notebook(case, "q07")
    grade = graded(case, question)
    gas.assert_graded_as_seen(case, seen, grade)
    assert grade.message == seen.message and grade.diagnosis == seen.diagnosis
    if case.status != "pass":
        assert seen.score == 0 and (seen.diagnosis or seen.message)
