"""Graded as seen, stage 06: the LQR gain and the measured quantities, through both paths.

Each answer goes (1) through the in-notebook check as a student calls it and (2) through the
grader's path: exported by the grading kernel's code (:func:`course_lib.grading._export.encode`,
through JSON), decoded under the grader's whitelist and judged by
:func:`course_lib.grading.verdict.judge` from the question the REGISTRY record of (1) describes.
Status, score, message and diagnosis must be identical; every wrong answer's text is asserted.

The gains are computed here independently of the check (SciPy's Riccati solver on A and B by
central finite differences of the plant's right-hand side; the check uses complex steps of the
EOM and a Lyapunov equation); the measured quantities by the student's own route (a simulation
sampled every millisecond, a root of beta found by SymPy).
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as sla
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
import test_graded_as_seen as gas  # noqa: E402  (tests/ is on sys.path)
from course_lib import control as C
from test_graded_as_seen import graded          # the grader's path, shared with stages 00-02
from test_stage06_check import ab, model        # A, B by finite differences; the one model

UP = {"theta2": sp.pi}
Q = np.diag([5.0, 10.0, 0.1, 0.1])
R = np.array([[1.0]])
TILT = np.radians(10.0)



def gain(A, B, Qw=Q, Rw=R):
    """The gain and the Riccati solution (SciPy), A and B from :func:`test_stage06_check.ab`."""
    P = sla.solve_continuous_are(A, B, Qw, Rw)
    return np.linalg.solve(Rw, B.T @ P), P


def fall_time_measured():
    """The student's route: the hanging gain on the nonlinear loop, sampled every ms."""
    pl = C.plant(model(), backend="c")
    ctrl = C.lqr(cl.linearize(model()), Q, R, limit=10.0)
    run = pl.simulate([0.0, np.pi + TILT, 0.0, 0.0], (0.0, 3.0), ctrl,
                      t_eval=np.linspace(0, 3, 3001))
    from_upright = np.pi - np.abs((run.x[:, 1] + np.pi) % (2 * np.pi) - np.pi)
    return float(run.t[np.argmax(from_upright > np.pi / 2)])


def arm_drift_measured():
    io = C.feedback_linearization(model())
    run = io.plant.simulate([0.0, np.pi + TILT, 0.0, 0.0], (0.0, 5.0), io.controller(omega=8.0),
                            t_eval=np.linspace(0, 5, 501))
    return float(run.x[-1, 0])


@dataclass
class Case:
    name: str
    kind: str
    answer: object
    status: str
    text: str | None = None
    options: dict | None = None


def gain_cases():
    K, P = gain(*ab())
    E = np.linalg.eigvals(ab()[0] - ab()[1] @ K)
    K_hang = gain(*ab(theta2=0.0))[0]
    Q2, R2 = np.diag([1.0, 50.0, 0.0, 0.0]), np.array([[0.5]])
    K2 = gain(*ab(), Q2, R2)[0]
    q, r = 3.0, 0.5
    K_swapped = gain(*ab(), r * np.eye(4), np.array([[q]]))[0]
    K_noemf = gain(*ab(k_m=0.0))[0]
    K_nofric = gain(*ab(b1=0.0, b2=0.0, k_m=0.0))[0]
    design = lambda k, qq=Q, rr=R: {"K": k, "Q": qq, "R": rr}  # noqa: E731
    right = "the LQR gain of your Q and R"
    alone = "a gain alone is not an LQR design"
    K_placed = np.asarray(control.place(*ab(), [-0.05, -3.0, -6.0, -9.0]))   # stabilizing
    return [
        Case("design dict", "lqr_gain", design(K), "pass", right),
        Case("design tuple", "lqr_gain", (K, Q, R), "pass", right),
        Case("design of lists", "lqr_gain", design(K.tolist(), Q.tolist(), R.tolist()), "pass",
             right),
        Case("R a number", "lqr_gain", design(K, Q, 1.0), "pass", right),
        Case("K a flat list", "lqr_gain", design(K[0].tolist()), "pass", right),
        Case("K rounded to 2 decimals", "lqr_gain", design(np.round(K, 2)), "pass", right),
        Case("K as a SymPy Matrix", "lqr_gain", design(sp.Matrix(K)), "pass", right),
        Case("K of SymPy Floats", "lqr_gain", design([sp.Float(k) for k in K[0]]), "pass", right),
        Case("other weights", "lqr_gain", design(K2, Q2, R2), "pass", right),
        Case("other weights, Q as list", "lqr_gain", design(K2, Q2.tolist(), [[0.5]]), "pass",
             right),
        Case("K alone", "lqr_gain", K, "invalid", alone),
        Case("K alone, list", "lqr_gain", K[0].tolist(), "invalid", alone),
        Case("K alone, Matrix", "lqr_gain", sp.Matrix(K), "invalid", alone),
        Case("control.lqr's triple", "lqr_gain", (K, P, E), "invalid", alone),
        Case("pole placement alone", "lqr_gain", K_placed, "invalid", alone),
        Case("pole placement with the weights", "lqr_gain", design(K_placed), "fail",
             "not the LQR gain of these Q and R"),
        Case("the question's weights", "lqr_gain", K, "pass", right,
             {"Q": Q.tolist(), "R": R.tolist()}),
        Case("sign", "lqr_gain", design(-K), "fail", "opposite sign: it is the LQR gain for "
                                                     "r = +K x"),
        Case("sign, K alone", "lqr_gain", -K, "invalid", alone),
        Case("sign, the question's weights", "lqr_gain", -K, "fail", "opposite sign",
             {"Q": Q.tolist(), "R": R.tolist()}),
        Case("hanging", "lqr_gain", design(K_hang), "fail",
             "designed for the wrong equilibrium: it is the LQR gain of the linearization about "
             "theta1 = 0, theta2 = 0"),
        Case("hanging, K alone", "lqr_gain", K_hang, "invalid", alone),
        Case("R times 10", "lqr_gain", design(gain(*ab(), Q, 10 * R)[0]), "fail",
             "R multiplied by 10"),
        Case("R times 0.1", "lqr_gain", design(gain(*ab(), Q, 0.1 * R)[0]), "fail",
             "R multiplied by 0.1"),
        Case("Q and R swapped", "lqr_gain", design(K_swapped, q * np.eye(4), [[r]]), "fail",
             "Q and R swapped (Q = 0.5 I, R = 3)"),
        Case("interleaved state", "lqr_gain", design(K[:, [0, 2, 1, 3]]), "fail",
             "ordered [q1, q1', q2, q2', ...]"),
        Case("A without the velocity terms", "lqr_gain", design(K_nofric), "fail",
             "the LQR gain of A and B of the model in which the friction terms are missing"),
        Case("A without the back-emf", "lqr_gain", design(K_noemf), "fail", "back-emf"),
        Case("one percent off", "lqr_gain", design(1.01 * K), "fail", "above the optimum"),
        Case("transposed", "lqr_gain", K.T, "invalid", "transpose it (K.T)"),
        Case("three entries", "lqr_gain", K[:, :3], "invalid", "K must be 1x4"),
        Case("symbolic", "lqr_gain", sp.Matrix([[sp.Symbol("m2"), 1, 2, 3]]), "invalid",
             "contains m2: a gain is numbers"),
        Case("R missing", "lqr_gain", {"K": K, "Q": Q}, "invalid", "give both weights"),
        Case("Q negative", "lqr_gain", design(K, -Q), "invalid", "positive semidefinite"),
        Case("unanswered", "lqr_gain", ..., "unanswered", "not answered yet"),
        Case("K unanswered in the design", "lqr_gain", design(...), "unanswered",
             "your gain K"),
        Case("text", "lqr_gain", "K = lqr(A, B, Q, R)", "invalid", None),
    ]


def quantity_cases():
    fall = {"name": "lqr_fall_time", "amplitude": TILT, "rtol": 0.01}
    drift = {"name": "arm_drift", "amplitude": TILT, "rtol": 0.01}
    lost = {"name": "authority_angle"}
    beta_root = sp.solve(sp.cos(sp.Symbol("theta2")), sp.Symbol("theta2"))[0]   # beta ~ cos
    measured = fall_time_measured()
    return [
        Case("fall time measured", "quantity", measured, "pass", "correct", fall),
        Case("fall time as numpy float", "quantity", np.float64(measured), "pass", None, fall),
        Case("fall time of the upright design", "quantity", 3.0, "fail", "is not the model's",
             fall),
        Case("fall time in ms", "quantity", 1000 * measured, "fail", "is not the model's", fall),
        Case("authority angle", "quantity", float(beta_root), "pass", "correct", lost),
        Case("authority angle, SymPy", "quantity", beta_root, "pass", "correct", lost),
        Case("authority angle in degrees", "quantity", 90.0, "fail", "in degrees", lost),
        Case("authority angle 3pi/2", "quantity", 3 * np.pi / 2, "fail", "is not the model's",
             lost),
        Case("arm drift", "quantity", abs(arm_drift_measured()), "pass", "correct", drift),
        Case("arm drift signed", "quantity", -abs(arm_drift_measured()), "fail",
             "is not the model's", drift),
        Case("arm drift unanswered", "quantity", ..., "unanswered", "not answered yet", drift),
    ]


def beta_cases():
    """Q4's beta by the student's route (Cramer's rule, d/dV_m), its forms and its mistakes."""
    M11, M12, M21, M22, f1, f2, detM, V_m = sp.symbols("M11 M12 M21 M22 f1 f2 detM V_m")
    m2, L1, a2, k_t, R_m, th2 = sp.symbols("m2 L1 a2 k_t R_m theta2")
    coupling = m2 * L1 * a2 * sp.cos(th2)
    theta2_ddot = (M11 * f2 - coupling * (f1 + k_t / R_m * V_m)) / detM
    beta = theta2_ddot.diff(V_m)
    opt = {"output": "theta2"}
    return [
        Case("beta by Cramer's rule", "input_gain", beta, "pass", "correct", opt),
        Case("beta with M21 kept", "input_gain", -M21 * k_t / (R_m * detM), "pass", None, opt),
        Case("beta with M12 (symmetric M)", "input_gain", -M12 * k_t / (R_m * detM), "pass",
             None, opt),
        Case("beta, functions of t", "input_gain", cl.to_dynamic(beta, ["theta2"]), "pass",
             None, opt),
        Case("beta = k_t/R_m", "input_gain", k_t / R_m, "fail",
             "the input's own coefficient b = k_t/R_m in the equation of theta1", opt),
        Case("beta with the wrong sign", "input_gain", -beta, "fail", "wrong sign", opt),
        Case("beta without detM", "input_gain", beta * detM, "fail", "division by detM", opt),
        Case("beta of the arm", "input_gain", M22 * k_t / (R_m * detM), "fail",
             "other coordinate (theta1'')", opt),
        Case("beta, theta2'' handed in", "input_gain", theta2_ddot, "invalid",
             "cannot contain V_m", opt),
        Case("beta unanswered", "input_gain", ..., "unanswered", "not answered yet", opt),
    ]


CASES = Lazy(lambda: gain_cases() + quantity_cases() + beta_cases())   # built when first read (tests/corpus.py)


def in_notebook(case, qid):
    """The check as a student calls it (test_graded_as_seen's path, on this stage's model)."""
    return gas.check_in_notebook(case, qid, model(),
                                 options={"equilibrium": UP} if case.kind == "lqr_gain" else None)


def test_corpus_is_large_enough():
    assert len(CASES) >= 30
    assert sum(c.status == "pass" for c in CASES) >= 12
    assert sum(c.status != "pass" for c in CASES) >= 12
    assert len({c.name for c in CASES}) == len(CASES)


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(CASES, grade_is_the_verdict_seen) == len(CASES)


def grade_is_the_verdict_seen(case):
    seen, question = in_notebook(case, "q06")
    grade = graded(case, question)
    gas.assert_graded_as_seen(case, seen, grade)
