"""Graded as seen: the grade of an answer is the verdict the student saw on it in the notebook.

A corpus of answer forms for the questions of stages 00-02 (right answers written other ways,
wrong answers with the mistake made in the derivation) goes through both paths:

1. the in-notebook check, called as a student calls it (``cl.check.kinetic_energy(T, model,
   question=..., points=...)``);
2. the grader's path: the answer exported by the code the grading kernel runs
   (:func:`course_lib.grading._export.encode`, through JSON), decoded under the grader's
   whitelist and judged by :func:`course_lib.grading.verdict.judge` from the question the
   assignment loader builds out of the REGISTRY record of path 1.

Status, score, message and diagnosis must be identical, and every wrong answer's message or
diagnosis is asserted. The answers are derived here by hand (Lagrange on the single and double
pendulum, written out below), not taken from the library. A few go end to end through
``course grade`` on a notebook built in the test.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
from course_lib.check import REGISTRY, clear
from course_lib.eom import EOMError
from course_lib.grading import _export
from course_lib.grading.assignment import Question
from course_lib.grading.execute import Exported
from course_lib.grading.verdict import judge
from course_lib.models import catalogue

t = sp.Symbol("t")
m, a, g, I, L = sp.symbols("m a g I L")
th, thd, thdd, tau = sp.symbols("theta theta_dot theta_ddot tau")
m1, m2, L1, L2, a1, a2, I1, I2 = sp.symbols("m1 m2 L1 L2 a1 a2 I1 I2")
th1, th2, t1d, t2d, t1dd, t2dd = sp.symbols(
    "theta1 theta2 theta1_dot theta2_dot theta1_ddot theta2_ddot")

#: the corpus's models by key: the public name of a builder of the registry
#: (course_lib.models.catalogue) and its options; each stage file keeps its own such list
MODELS = {
    "single": ("single_pendulum", {}),
    "driven": ("single_pendulum", {"torque": True}),
    "double": ("double_pendulum", {}),
    "absolute": ("double_pendulum", {"angles": "absolute"}),
}
_BUILT = {}


def model(key, models=MODELS):
    """The model ``models[key]``, built once per session from the registry's builder."""
    name, options = models[key]
    spec = (name, tuple(sorted(options.items())))
    if spec not in _BUILT:
        _BUILT[spec] = catalogue.builder(name)(**options)
    return _BUILT[spec]


# --- the hand derivations ----------------------------------------------------------------------
# Single compound pendulum: centre of mass at distance a below the pivot, angle theta from the
# downward vertical; v_com = a*theta_dot, so T = (m a^2 + I) theta_dot^2 / 2, V = -m g a cos.
J = I + m * a**2
T1 = J * thd**2 / 2
V1 = -m * g * a * sp.cos(th)
EOM1 = J * thdd + m * g * a * sp.sin(th)          # = 0  (Lagrange: d/dt dL/dq' - dL/dq)
# Pivot force on the link (Newton for the centre of mass): R = m a_com - m g_vec, g_vec = (0, -g)
x_c, y_c = a * sp.sin(th), -a * sp.cos(th)
ax_c = -a * sp.sin(th) * thd**2 + a * sp.cos(th) * thdd
ay_c = a * sp.cos(th) * thd**2 + a * sp.sin(th) * thdd
RX, RY = m * ax_c, m * ay_c + m * g
# Double pendulum, theta2 relative to link 1: com of link 2 at L1 e(theta1) + a2 e(theta1+theta2)
c2 = sp.cos(th2)
M11 = I1 + I2 + m1 * a1**2 + m2 * (L1**2 + a2**2 + 2 * L1 * a2 * c2)
M12 = I2 + m2 * (a2**2 + L1 * a2 * c2)
M22 = I2 + m2 * a2**2
M2 = sp.Matrix([[M11, M12], [M12, M22]])
qd2 = sp.Matrix([t1d, t2d])
qdd2 = sp.Matrix([t1dd, t2dd])
T2 = sp.expand((qd2.T * M2 * qd2)[0] / 2)
V2 = -m1 * g * a1 * sp.cos(th1) - m2 * g * (L1 * sp.cos(th1) + a2 * sp.cos(th1 + th2))
G2 = sp.Matrix([sp.diff(V2, q) for q in (th1, th2)])
h = m2 * L1 * a2 * sp.sin(th2)
Cqd2 = sp.Matrix([-h * (2 * t1d * t2d + t2d**2), h * t1d**2])
C2 = sp.Matrix([[-h * t2d, -h * (t1d + t2d)], [h * t1d, 0]])
F2 = -Cqd2 - G2
# Absolute angles phi1 = theta1, phi2 = theta1 + theta2 (named theta1, theta2 by the model)
M_abs = sp.Matrix([[I1 + m1 * a1**2 + m2 * L1**2, m2 * L1 * a2 * sp.cos(th2 - th1)],
                   [m2 * L1 * a2 * sp.cos(th2 - th1), I2 + m2 * a2**2]])


S = sp.Matrix([[1, 0], [1, 1]])                     # phi = S theta
M_abs_at = M_abs.subs(th2, th1 + th2)                # M_abs at phi = S theta, in theta


# --- the corpus --------------------------------------------------------------------------------
@dataclass
class Case:
    """One answer: the check it is given to, and what it must give (``text`` in message or
    diagnosis; None: no assertion on the text of a right answer)."""

    name: str
    kind: str
    model: str
    answer: object
    status: str
    text: str | None = None
    options: dict | None = None
    expected: object = None  # compare only


def dyn(expr, names):
    return cl.to_dynamic(expr, names)


def positive(expr):
    """The same expression in symbols with assumptions (matched by name all the same)."""
    return expr.xreplace({s: sp.Symbol(s.name, positive=True) for s in expr.free_symbols})


def scalar_forms(prefix, kind, key, expr, qnames, name):
    """A right scalar answer in the forms students give it."""
    return [
        Case(f"{prefix} plain", kind, key, expr, "pass"),
        Case(f"{prefix} functions of t", kind, key, dyn(expr, qnames), "pass"),
        Case(f"{prefix} 1x1 Matrix", kind, key, sp.Matrix([[expr]]), "pass"),
        Case(f"{prefix} one-item list", kind, key, [expr], "pass"),
        Case(f"{prefix} Eq(name, ...)", kind, key, sp.Eq(sp.Symbol(name), expr), "pass"),
        Case(f"{prefix} numpy", kind, key, np.array([expr], dtype=object), "pass"),
        Case(f"{prefix} assumptions", kind, key, positive(expr), "pass"),
        Case(f"{prefix} floats", kind, key, expr.evalf(), "pass"),
        Case(f"{prefix} expanded", kind, key, sp.expand(sp.expand_trig(expr)), "pass"),
    ]


def matrix_forms(prefix, kind, key, M, qnames):
    return [
        Case(f"{prefix} Matrix", kind, key, M, "pass"),
        Case(f"{prefix} nested list", kind, key, M.tolist(), "pass"),
        Case(f"{prefix} numpy", kind, key, np.array(M.tolist(), dtype=object), "pass"),
        Case(f"{prefix} ImmutableMatrix", kind, key, sp.ImmutableMatrix(M), "pass"),
        Case(f"{prefix} functions of t", kind, key, M.applyfunc(lambda e: dyn(e, qnames)), "pass"),
        Case(f"{prefix} expanded", kind, key, M.applyfunc(sp.expand), "pass"),
        Case(f"{prefix} floats", kind, key, M.evalf(), "pass"),
    ]


def equation_forms(prefix, key, residuals, accs, qnames, lhs, rhs):
    """Right equations of motion written the ways students write them."""
    R = sp.Matrix(residuals)
    n = len(residuals)
    solved = sp.solve(list(R), accs, dict=True)[0]
    return [
        Case(f"{prefix} residuals", "equations", key, list(R), "pass"),
        Case(f"{prefix} residual Matrix", "equations", key, R, "pass"),
        Case(f"{prefix} Eq list", "equations", key,
             [sp.Eq(lhs[i], rhs[i]) for i in range(n)], "pass"),
        Case(f"{prefix} matrix Eq", "equations", key, sp.Eq(sp.Matrix(lhs), sp.Matrix(rhs)),
             "pass"),
        Case(f"{prefix} other side", "equations", key, list(-R), "pass", "other side"),
        Case(f"{prefix} scaled", "equations", key, list(2 * R), "pass", "multiplied by 2"),
        Case(f"{prefix} reversed rows", "equations", key, list(R)[::-1], "pass",
             "another order" if n > 1 else None),
        Case(f"{prefix} solved dict", "equations", key, solved, "pass"),
        Case(f"{prefix} functions of t", "equations", key,
             [dyn(r, qnames) for r in R], "pass"),
    ]


def periods(key, amplitude=None, **changes):
    """Pendulum period at the model's defaults: 2 pi sqrt(J / (m g a)) for small swings, and
    4 sqrt(J / (m g a)) K(sin^2(amplitude / 2)) (complete elliptic integral) for a finite one."""
    from scipy.special import ellipk
    p = {**model(key).defaults(), **changes}
    w = np.sqrt(p["m"] * p["g"] * p["a"] / (p["I"] + p["m"] * p["a"]**2))
    if amplitude is None:
        return 2 * np.pi / w
    return 4 / w * ellipk(np.sin(amplitude / 2)**2)


def quantity_forms(prefix, key, value, options):
    return [
        Case(f"{prefix} float", "quantity", key, float(value), "pass", options=options),
        Case(f"{prefix} numpy scalar", "quantity", key, np.float64(value), "pass",
             options=options),
        Case(f"{prefix} sympy Float", "quantity", key, sp.Float(value), "pass", options=options),
        Case(f"{prefix} 0-d array", "quantity", key, np.array(value), "pass", options=options),
        Case(f"{prefix} 1x1 Matrix", "quantity", key, sp.Matrix([[value]]), "pass",
             options=options),
    ]


def stage00():
    cases = []
    small = {"name": "period"}
    big = {"name": "period", "amplitude": float(np.radians(90))}
    cases += quantity_forms("period small", "single", periods("single"), small)
    cases += quantity_forms("period 90 deg", "single", periods("single", np.radians(90)), big)
    cases += [
        Case("period 90 deg, small-angle value", "quantity", "single", periods("single"), "fail",
             "small-oscillation period", options=big),
        Case("period 90 deg, 1 % off", "quantity", "single",
             1.01 * periods("single", np.radians(90)), "fail", "1 % too large", options=big),
        Case("period text", "quantity", "single", "1.2", "invalid", "text", options=small),
        Case("period with a symbol", "quantity", "single", 2 * sp.pi * sp.sqrt(L / g), "invalid",
             "put in the parameter values", options=small),
    ]
    cases += scalar_forms("V", "potential_energy", "single", V1, ["theta"], "V")
    cases += [
        Case("V zero at the lowest point", "potential_energy", "single",
             m * g * a * (1 - sp.cos(th)), "pass", "up to a constant"),
        Case("V zero at the pivot level, sin form", "potential_energy", "single",
             -m * g * a * sp.sin(th + sp.pi / 2), "pass"),
        Case("V gravity sign", "potential_energy", "single", -V1, "fail",
             "gravity acts the wrong way"),
        Case("V small angle", "potential_energy", "single", m * g * a * th**2 / 2, "fail",
             "small"),
        Case("V tip instead of centre of mass", "potential_energy", "single",
             -m * g * L * sp.cos(th), "fail", "L"),
        Case("V with a rate", "potential_energy", "single", V1 + thd, "fail",
             "depends on the configuration only"),
        Case("V unanswered", "potential_energy", "single", ..., "unanswered", "`...`"),
        Case("V text", "potential_energy", "single", "-m*g*a*cos(theta)", "invalid", "text"),
        Case("V truth value", "potential_energy", "single", True, "invalid", "truth value"),
        Case("V misspelt symbol", "potential_energy", "single", -m * g * sp.Symbol("A") *
             sp.cos(th), "invalid", "did you mean `a`"),
        Case("V matrix", "potential_energy", "single", sp.eye(2), "invalid",
             "single expression"),
    ]
    cases += scalar_forms("T", "kinetic_energy", "single", T1, ["theta"], "T")
    cases += [
        Case("T from velocity components", "kinetic_energy", "single",
             m * ((a * sp.cos(th) * thd)**2 + (a * sp.sin(th) * thd)**2) / 2 + I * thd**2 / 2,
             "pass"),
        Case("T point mass", "kinetic_energy", "single", m * a**2 * thd**2 / 2, "fail",
             "no rotational inertia"),
        Case("T 0.01 % off", "kinetic_energy", "single", T1 * sp.Float("1.0001"), "fail",
             "0.01 % too large"),
        Case("T with an acceleration", "kinetic_energy", "single", T1 + thdd, "fail",
             "rates only"),
        Case("T two items", "kinetic_energy", "single", [T1, T1], "invalid",
             "single expression"),
    ]
    cases += matrix_forms("M", "mass_matrix", "double", M2, ["theta1", "theta2"])
    wrong_I2 = sp.Matrix([[M11 - I2, M12 - I2], [M12 - I2, M22]])  # omega2 = theta2_dot
    cases += [
        Case("M relative-angle inertia mistake", "mass_matrix", "double", wrong_I2, "fail",
             "rotational inertia I2 of link 2"),
        Case("M off-diagonal sign", "mass_matrix", "double",
             sp.Matrix([[M11, -M12], [-M12, M22]]), "fail", "wrong sign"),
        Case("M asymmetric", "mass_matrix", "double", sp.Matrix([[M11, M12], [0, M22]]),
             "fail", "not symmetric"),
        Case("M 3x3", "mass_matrix", "double", sp.eye(3), "invalid", "2x2"),
        Case("M with a rate", "mass_matrix", "double", M2 + sp.diag(t1d, 0), "fail",
             "depends only on the coordinates"),
    ]
    return cases


def stage01():
    cases = []
    cases += scalar_forms("T", "kinetic_energy", "single", T1, ["theta"], "T")[:5]
    cases += scalar_forms("V", "potential_energy", "single", V1, ["theta"], "V")[:4]
    cases.append(Case("V zero at the lowest point", "potential_energy", "single",
                      m * g * a * (1 - sp.cos(th)), "pass", "up to a constant"))
    cases += equation_forms("eom", "single", [EOM1], [thdd], ["theta"],
                            [J * thdd], [-m * g * a * sp.sin(th)])
    cases += [
        Case("eom from cl.lagrange", "equations", "single", cl.lagrange(T1, V1, ["theta"]),
             "pass"),
        Case("eom from cl.lagrange, 1x1 T", "equations", "single",
             cl.lagrange(sp.Matrix([[T1]]), V1, ["theta"]), "pass"),
        Case("eom from cl.lagrange, V zero at the bottom", "equations", "single",
             cl.lagrange(T1, m * g * a * (1 - sp.cos(th)), ["theta"]), "pass"),
        Case("eom (M, forcing)", "equations", "single",
             (sp.Matrix([[J]]), sp.Matrix([-m * g * a * sp.sin(th)])), "pass"),
        Case("eom gravity sign", "equations", "single", [J * thdd - m * g * a * sp.sin(th)],
             "fail", "gravity acts the wrong way"),
        Case("eom point mass", "equations", "single", [m * a**2 * thdd + m * g * a * sp.sin(th)],
             "fail", "no rotational inertia"),
        Case("eom small angle", "equations", "single", [J * thdd + m * g * a * th], "fail",
             "sin"),
        Case("eom no acceleration", "equations", "single", [m * g * a * sp.sin(th)], "invalid",
             "no accelerations"),
        Case("eom not linear", "equations", "single", [J * thdd**2 + m * g * a * sp.sin(th)],
             "fail", "not linear"),
        Case("eom unanswered", "equations", "single", ..., "unanswered", "`...`"),
        Case("eom text", "equations", "single", "J*theta_ddot", "invalid", "text"),
    ]
    drive = [J * thdd + m * g * a * sp.sin(th) - tau]
    cases += equation_forms("driven", "driven", drive, [thdd], ["theta", "tau"],
                            [J * thdd], [tau - m * g * a * sp.sin(th)])[:5]
    cases += [
        Case("driven from cl.lagrange", "equations", "driven",
             cl.lagrange(T1, V1, ["theta"], power=tau * thd, inputs=["tau"]), "pass"),
        Case("driven torque forgotten", "equations", "driven", [EOM1], "fail", "tau"),
        Case("driven torque sign", "equations", "driven", [EOM1 + tau], "fail", "tau"),
    ]
    sixty = {"name": "period", "amplitude": float(np.radians(60))}
    point = {**sixty, "parameters": {"I": 0.0}}
    cases += quantity_forms("period 60 deg", "single", periods("single", np.radians(60)),
                            sixty)[:3]
    cases += [
        Case("period 60 deg, point mass", "quantity", "single",
             periods("single", np.radians(60), I=0.0), "pass", options=point),
        Case("period 60 deg, point mass asked, compound given", "quantity", "single",
             periods("single", np.radians(60)), "fail", "too large", options=point),
    ]
    R = sp.Matrix([RX, RY])
    R_model = sp.Matrix([model("single").outputs["R_x"], model("single").outputs["R_y"]])
    eliminate = {thdd: -m * g * a * sp.sin(th) / J}
    cases += [
        Case("R as the notebook writes it", "compare", "single", R, "pass", expected=R_model),
        Case("R functions of t", "compare", "single", R.applyfunc(lambda e: dyn(e, ["theta"])),
             "pass", expected=R_model),
        Case("R list", "compare", "single", list(R), "pass", expected=R_model),
        Case("R gravity sign", "compare", "single", sp.Matrix([RX, RY - 2 * m * g]), "fail",
             "entry", expected=R_model),
        Case("R_y output", "output", "single", RY, "pass", options={"name": "R_y"}),
        Case("R_y output, theta_ddot eliminated", "output", "single", RY.subs(eliminate),
             "pass", options={"name": "R_y"}),
        Case("R_x output, theta_ddot eliminated", "output", "single", RX.subs(eliminate),
             "pass", options={"name": "R_x"}),
        Case("R_y gravity sign", "output", "single", RY - 2 * m * g, "fail",
             "gravity acts the wrong way", options={"name": "R_y"}),
        Case("R_y gravity forgotten", "output", "single", RY - m * g, "fail",
             "no gravity", options={"name": "R_y"}),
        Case("R_y point mass", "output", "single", RY.subs(eliminate).subs(I, 0), "fail",
             "no rotational inertia", options={"name": "R_y"}),
    ]
    return cases


def stage02():
    rel = ["theta1", "theta2"]
    cases = []
    cases += scalar_forms("T", "kinetic_energy", "double", T2, rel, "T")[:6]
    cases += scalar_forms("V", "potential_energy", "double", V2, rel, "V")[:4]
    cases += [
        Case("V zero at the lowest point", "potential_energy", "double",
             V2 + (m1 * a1 + m2 * L1 + m2 * a2) * g, "pass", "up to a constant"),
        Case("T relative-angle mistake", "kinetic_energy", "double",
             T2 - I2 * ((t1d + t2d)**2 - t2d**2) / 2, "fail", "I2"),
    ]
    cases += matrix_forms("M", "mass_matrix", "double", M2, rel)[:4]
    cases += [
        Case("M from cl.lagrange", "mass_matrix", "double", cl.lagrange(T2, V2, rel), "pass"),
        Case("M from cl.lagrange, coordinates swapped", "mass_matrix", "double",
             cl.lagrange(T2, V2, rel[::-1]), "pass"),
        Case("G", "compare", "double", G2, "pass", expected=model("double").eom.gravity),
        Case("G list", "compare", "double", list(G2), "pass",
             expected=model("double").eom.gravity),
        Case("G sign", "compare", "double", -G2, "fail", "wrong sign",
             expected=model("double").eom.gravity),
        Case("G gravity kind", "gravity", "double", G2, "pass"),
        Case("G gravity kind, list", "gravity", "double", list(G2), "pass"),
        Case("G gravity kind, row", "gravity", "double", G2.T, "pass"),
        Case("C Christoffel", "coriolis", "double", C2, "pass", "Christoffel choice"),
        Case("C another valid choice", "coriolis", "double",
             sp.Matrix([[-h * (2 * t2d), -h * t2d], [h * t1d, 0]]), "pass",
             "not the Christoffel choice"),
        Case("C sign", "coriolis", "double", -C2, "fail", "wrong sign"),
        Case("C with an acceleration", "coriolis", "double", C2 + sp.diag(t1dd, 0), "fail",
             "rates only"),
        Case("forcing of eom still None", "forcing", "double", None, "unanswered", "`...`"),
        Case("forcing of cl.lagrange's EOM from a 1x1 T", "forcing", "double",
             cl.lagrange(sp.Matrix([[T2]]), V2, rel), "pass"),
        Case("G gravity kind, link 2 forgotten", "gravity", "double",
             G2.subs(m2, 0), "fail", "G"),
    ]
    lhs = list(M2 * qdd2 + Cqd2 + G2)
    cases += equation_forms("eom", "double", lhs, [t1dd, t2dd], rel, lhs, [0, 0])
    eom_l = cl.lagrange(T2, V2, rel)
    eom_swapped = cl.lagrange(T2, V2, rel[::-1])
    cases += [
        Case("eom M q'' + C q' + G by hand", "equations", "double", M2 * qdd2 + C2 * qd2 + G2,
             "pass"),
        Case("eom from cl.lagrange", "equations", "double", eom_l, "pass"),
        Case("eom from cl.lagrange, coordinates swapped", "equations", "double", eom_swapped,
             "pass"),
        Case("eom Coriolis dropped", "equations", "double", list(M2 * qdd2 + G2), "fail",
             "Coriolis"),
        Case("eom gravity sign", "equations", "double", list(M2 * qdd2 + Cqd2 - G2), "fail",
             "gravity acts the wrong way"),
        # the hidden forcing check of stage 02 reads the same variable as the equations check
        Case("forcing of cl.lagrange's EOM", "forcing", "double", eom_l, "pass"),
        Case("forcing of cl.lagrange's EOM, coordinates swapped", "forcing", "double",
             eom_swapped, "pass"),
        Case("forcing of M q'' + C q' + G", "forcing", "double", M2 * qdd2 + C2 * qd2 + G2,
             "pass"),
        Case("forcing of an Eq list", "forcing", "double",
             [sp.Eq(lhs[i], 0) for i in range(2)], "pass"),
        Case("forcing of a matrix Eq", "forcing", "double",
             sp.Eq(M2 * qdd2, F2), "pass"),
        Case("forcing by hand", "forcing", "double", F2, "pass"),
        Case("forcing Coriolis dropped", "forcing", "double", -G2, "fail", "Coriolis"),
        Case("M_abs", "mass_matrix", "absolute", M_abs, "pass"),
        Case("M_abs from cl.lagrange", "mass_matrix", "absolute",
             cl.lagrange(model("absolute").kinetic_energy, model("absolute").potential_energy,
                         rel), "pass"),
        Case("M_abs given the relative matrix", "mass_matrix", "absolute", M2, "fail", "M"),
        # the absolute-angle route: M_rel = S^T M_abs(phi = S theta) S, S = [[1, 0], [1, 1]]
        Case("M from M_abs, transformed", "mass_matrix", "double", S.T * M_abs_at * S, "pass"),
        Case("M from M_abs, S not applied", "mass_matrix", "double", M_abs_at, "fail",
             "used without the transform"),
        Case("M from M_abs, S^-1 for S", "mass_matrix", "double",
             S.inv().T * M_abs_at * S.inv(), "fail", "uses S^-1 where S belongs"),
        Case("M from M_abs, S M S^T", "mass_matrix", "double", S * M_abs_at * S.T, "fail",
             "S M_other S^T instead of S^T M_other S"),
        Case("M link 2's inertia missing off the diagonal", "mass_matrix", "double",
             sp.Matrix([[M11, M12 - I2], [M12 - I2, M22]]), "fail", "involve I2"),
        Case("M point masses", "mass_matrix", "double", M2.subs({I1: 0, I2: 0}), "fail",
             "no link has rotational inertia"),
        Case("M numbers for parameters", "mass_matrix", "double",
             M2.subs(model("double").defaults()), "fail", "numbers"),
        Case("T unanswered", "kinetic_energy", "double", ..., "unanswered", "`...`"),
        Case("T misspelt rate", "kinetic_energy", "double", T2.subs(t1d, sp.Symbol("dtheta1")),
             "invalid", "did you mean `theta1_dot`"),
        Case("V gravity sign", "potential_energy", "double", -V2, "fail",
             "gravity acts the wrong way"),
        Case("eom unanswered", "equations", "double", [..., ...], "unanswered", "`...`"),
    ]
    return cases


# built when a test first reads them, not when pytest collects this module (tests/corpus.py)
CORPUS = {"00": Lazy(stage00), "01": Lazy(stage01), "02": Lazy(stage02)}
ALL = Lazy(lambda: [(stage, c) for stage, cases in CORPUS.items() for c in cases])


# --- the two paths -----------------------------------------------------------------------------
def in_notebook(case, qid, models=MODELS):
    """The check as a student calls it; returns the result and the question the grader builds.

    ``models``: the list ``case.model`` names (a stage file passes its own)."""
    on_model = None if case.kind == "compare" else model(case.model, models)
    return check_in_notebook(case, qid, on_model)


def check_in_notebook(case, qid, on_model, *, options=None):
    """``in_notebook`` on a given model (the stage files' corpora), ``options`` added to the case's."""
    clear()
    options = {**(options or {}), **dict(case.options or {})}
    if case.kind == "compare":
        result = cl.check.compare(case.expected, case.answer, question=qid, points=2)
    else:
        check = getattr(cl.check, case.kind)
        result = check(case.answer, on_model, question=qid, points=2, **options)
    rec = next(r for r in REGISTRY if r["question"] == qid)
    expected = None
    if case.kind == "compare":
        expected = json.loads(json.dumps(_export.encode(case.expected)))
    question = Question(id=qid, kind=rec["kind"], points=float(rec["points"]),
                        hidden=bool(rec["hidden"]), answer="answer", model=rec.get("model"),
                        options=dict(rec.get("options") or {}), expected=expected)
    clear()
    return result, question


def graded(case, question):
    """The grader's verdict on the answer as the grading kernel exports it."""
    data = json.loads(json.dumps(_export.encode(case.answer)))  # what crosses the wire
    return judge(question, Exported(key="answer:" + question.id, data=data, where="check cell"))


def _constant_free(message):
    import re
    return re.sub(r"differs from the model's by .*?, i\.e\.", "differs by C, i.e.", message)


def test_corpus_is_large_enough():
    for stage, cases in CORPUS.items():
        assert len(cases) >= 40, (stage, len(cases))
        assert sum(c.status != "pass" for c in cases) >= 8, stage
    names = [c.name for _, c in ALL]
    assert len(set(zip([s for s, _ in ALL], names, strict=True))) == len(names)


def assert_graded_as_seen(case, seen, grade):
    """The grade equals the verdict seen (status, score, words), and the case's words are there."""
    assert seen.status == case.status, (seen.message, seen.diagnosis)
    assert (grade.status, grade.score) == (seen.status, seen.score), (grade.message,
                                                                     seen.message)
    if isinstance(case.answer, str):
        # the grader never hands text to a check (it is not parsed): its own message
        assert "is text" in grade.message and "never run as code" in grade.message
    else:
        # the constant of a V "up to a constant" is simplified under a time bound: on a busy
        # machine one side may name it and the other not; the verdict is the same
        assert _constant_free(grade.message) == _constant_free(seen.message)
        assert grade.diagnosis == seen.diagnosis
    if case.text is not None:
        assert case.text in f"{seen.message} {seen.diagnosis or ''}", (seen.message,
                                                                      seen.diagnosis)
    assert "Please tell your instructor" not in seen.message


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(ALL, lambda sc: grade_is_the_verdict_seen(*sc),
                     name=lambda sc: f"{sc[0]}-{sc[1].name}") == len(ALL)


def grade_is_the_verdict_seen(stage, case):
    seen, question = in_notebook(case, f"q{stage}")
    grade = graded(case, question)
    assert_graded_as_seen(case, seen, grade)
    assert "Please report this" not in seen.message
    if case.name == "M link 2's inertia missing off the diagonal":
        assert "link 1" not in seen.diagnosis.lower() and "I1" not in seen.diagnosis


def test_lagrange_in_any_coordinate_order_reads_in_the_model_order():
    # hand check of the reordering, independent of the judge: swapped rows and columns
    swapped = cl.lagrange(T2, V2, ["theta2", "theta1"])
    M_sw = swapped.mass_matrix.applyfunc(cl.to_plain)
    assert sp.simplify(M_sw[0, 0] - M22) == 0 and sp.simplify(M_sw[1, 1] - M11) == 0
    from course_lib.check.normalize import eom_part
    M_read = eom_part(swapped, "mass_matrix", ["theta1", "theta2"]).applyfunc(cl.to_plain)
    assert (M_read - M2).applyfunc(sp.simplify) == sp.zeros(2)


# --- item 6: no traceback on anything a student can type -----------------------------------------
_f = sp.Function
BAD_INPUTS = {
    "placeholder": ..., "None": None, "text": "m*g*a", "int": 3, "float": 2.5, "bool": True,
    "flat list": [1, 2, 3], "three levels": [[1, [2]]], "empty list": [], "dict": {"a": 1},
    "set": {1}, "Eq": sp.Eq(th, 1), "Eq list": [sp.Eq(th, 1)], "f(t)": _f("f")(t),
    "theta(t)": _f("theta")(t), "undefined function": _f("f")(th), "unknown symbol": sp.Symbol("zeta"),
    "1x1": sp.Matrix([[th]]), "3x3": sp.eye(3), "nan": sp.nan, "oo": sp.oo, "zoo": sp.zoo,
    "imaginary": sp.I * th, "function": lambda x: x, "third derivative": sp.Derivative(_f("theta")(t), t, 3),
    "3-d array": np.zeros((2, 2, 2)), "Piecewise": sp.Piecewise((1, th > 0), (0, True)),
    "relational": th > 1, "Integral": sp.Integral(th, th), "MatrixSymbol": sp.MatrixSymbol("M", 2, 2),
    "tuple": (th, th), "complex": 1 + 2j, "Poly": sp.Poly(th**2), "mixed list": [th, [th]],
}


def _options(kind, key):
    if kind == "output":
        return {"name": "R_x" if key == "single" else sorted(model(key).outputs)[0]}
    return {"name": "period"} if kind == "quantity" else {}


@pytest.mark.parametrize("kind", sorted(cl.check.KINDS))
def test_no_traceback_from_any_check(kind):
    for key in ("single", "double"):
        for label, answer in BAD_INPUTS.items():
            if kind == "compare":
                r = cl.check.compare(sp.Matrix([th]), answer)
            else:
                r = getattr(cl.check, kind)(answer, model(key), **_options(kind, key))
            assert isinstance(r, cl.check.CheckResult), (kind, label)
            if kind == "compare" and label in ("theta(t)", "1x1"):
                assert r.status == "pass"  # theta itself, in two of its forms
                continue
            assert r.status in ("invalid", "unanswered", "fail"), (kind, key, label, r.message)
            text = r.message
            assert text and "Please tell your instructor" not in text and \
                "Please report" not in text and "Traceback" not in text, (kind, key, label, text)
            if label == "placeholder":
                assert r.status == "unanswered" and "`...`" in text
            if label == "text":
                assert "text" in text, (kind, text)


LAGRANGE_INPUTS = [  # (which argument, value, words the message must contain)
    ("T", ..., "T is still `...`"), ("V", ..., "V is still `...`"),
    ("T", None, "T is None"), ("V", "m*g*a", "V is text"), ("T", True, "truth value"),
    ("T", [T1, T1], "single expression"), ("V", sp.eye(2), "single expression"),
    ("T", {"T": 1}, "dict"), ("V", lambda x: x, "is a function"),
    ("T", sp.Float(3.0), "T contains no theta_dot"), ("V", sp.nan, "must be finite"),
    ("T", T1 + _f("f")(th), "neither a coordinate"), ("V", V1 + thd, "coordinate rates"),
    ("T", T1 + thdd, "acceleration"), ("T", T1 + sp.Symbol("phi_dot")**2, "rate of phi"),
    ("q", ["theta", "theta"], "given twice"), ("q", None, "list of names"), ("q", 3, "list of names"),
    ("q", [], "at least one coordinate"), ("q", [th**2], "is not a coordinate"),
    ("q", ["phi"], "theta is not among the coordinates"),
]


@pytest.mark.parametrize("which,value,words", LAGRANGE_INPUTS,
                         ids=[f"{w}-{i}" for i, (w, _, _) in enumerate(LAGRANGE_INPUTS)])
def test_lagrange_says_what_is_wrong(which, value, words):
    args = {"T": T1, "V": V1, "q": ["theta"]}
    args[which] = value
    with pytest.raises(EOMError) as info:
        cl.lagrange(args["T"], args["V"], args["q"])
    assert words in str(info.value)


@pytest.mark.parametrize("T", [sp.Matrix([[T1]]), [T1], np.array([T1], dtype=object),
                               sp.Eq(sp.Symbol("T"), T1), dyn(T1, ["theta"])])
def test_lagrange_reads_a_scalar_however_it_is_held(T):
    eom = cl.lagrange(T, V1, ["theta"])
    assert sp.simplify(cl.to_plain(eom.mass_matrix[0, 0]) - J) == 0
    assert sp.simplify(cl.to_plain(eom.forcing[0]) + m * g * a * sp.sin(th)) == 0


@pytest.mark.parametrize("answer,meant,not_meant", [
    (sp.Matrix([[sp.Symbol("m") * a1**2 + I1, 0], [0, I2]]),
     "probably `m1` (the mass of link 1)", "probably `m2`"),
    (sp.Matrix([[1, 0], [0, I2 + sp.Symbol("m") * a2**2]]),
     "probably `m2` (the mass of link 2)", "probably `m1`"),
    (sp.Matrix([[m1 * a1**2 + sp.Symbol("I"), 0], [0, 1]]),
     "probably `I1` (the moment of inertia of link 1", "probably `I2`"),
])
def test_did_you_mean_ranks_by_role(answer, meant, not_meant):
    r = cl.check.mass_matrix(answer, model("double"))
    assert r.status == "invalid" and meant in r.message and not_meant not in r.message


def test_did_you_mean_follows_the_link_the_answer_is_about():
    from course_lib.check.normalize import suggest
    links = ["m1", "m2", "a1", "a2", "I1", "I2"]
    assert suggest("m", links) == "m1"
    assert suggest("m", links, context=["a2", "I2"]) == "m2"
    assert suggest("I", links, context=["m1", "a1"]) == "I1"


def test_pivot_force_tells_gravity_sign_from_gravity_missing():
    sign = cl.check.output(RY - 2 * m * g, model("single"), name="R_y")
    missing = cl.check.output(RY - m * g, model("single"), name="R_y")
    assert "gravity acts the wrong way" in sign.diagnosis
    assert "no gravity" in missing.diagnosis and "wrong way" not in missing.diagnosis


def test_large_exact_zero_does_not_hide_a_wrong_answer():
    zero = (m + 10**20)**2 - m**2 - 2 * 10**20 * m - 10**40   # 0 in exact arithmetic
    assert sp.expand(zero) == 0
    right = cl.check.kinetic_energy(T1 + zero, model("single"))
    wrong = cl.check.kinetic_energy(m * a**2 * thd**2 / 2 + zero, model("single"))
    assert right.status == "pass"
    assert wrong.status == "fail" and "no rotational inertia" in wrong.diagnosis
    off = cl.check.compare(m * a**2, m * a**2 * sp.Float("1.0001") + zero)
    assert off.status == "fail" and "0.01 % too large" in off.message
    # the same through the grader's export
    case = Case("wrong plus zero", "kinetic_energy", "single", m * a**2 * thd**2 / 2 + zero,
                "fail")
    seen, question = in_notebook(case, "qz")
    assert graded(case, question).status == "fail"


def test_a_coefficient_slightly_off_says_how_far():
    r = cl.check.kinetic_energy(T1 * sp.Float("0.9999"), model("single"))
    assert "is 0.01 % too small" in r.diagnosis and "is 1 times" not in r.diagnosis
    r = cl.check.kinetic_energy(T1 * 3, model("single"))
    assert "is 3 times the expected value" in r.diagnosis


def test_indices_cannot_be_misread():
    r = cl.check.mass_matrix(sp.Matrix([[M11, -M12], [-M12, M22]]), model("double"))
    assert "M[0, 1]" in r.message
    assert "Indices count from 0, as in Python: M[0, 1] is row 1, column 2." in r.text()
    assert "M[0, 1] is row 1, column 2" in r._repr_html_()
    f = cl.check.forcing([F2[0], -F2[1]], model("double"))
    assert "forcing[1] is entry 2" in f.text()
    e = cl.check.equations([lhs_ for lhs_ in (M2 * qdd2 + Cqd2 - G2)], model("double"))
    assert "equation 0 is the first" in e.text()
    assert cl.check.mass_matrix(M2, model("double")).index_note is None


def test_grammar_of_the_diagnoses():
    e = cl.check.equations([J * thdd - m * g * a * sp.sin(th)], model("single"))
    assert e.diagnosis.startswith("Your equations of motion match the model")
    from course_lib.check.reference import reference
    texts = " ".join(mu.explanation + " " + mu.title
                     for mu in reference(model("single")).catalogue())
    assert "model's the" not in texts and "This model's the link" not in texts


def test_compare_does_not_call_a_preamble_symbol_foreign():
    R = m * a * sp.cos(th) * thdd + g * m
    r = cl.check.compare(R, R.subs(thdd, -m * g * a * sp.sin(th) / J))
    assert r.status == "fail" and "not a symbol of this question" not in r.message
    assert "the expected answer does not depend on I, yours does" in r.message
    typo = cl.check.compare(m * L**2 / 3, sp.Symbol("l")**2 * m / 3)
    assert typo.status == "invalid" and "did you mean `L`?" in typo.message
