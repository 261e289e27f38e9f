"""The LQR-gain check (course_lib/check/control.py): each diagnosis made by making the mistake.

The gains are computed here independently of the check: A and B by central finite differences
of the plant's nonlinear right-hand side (the check uses complex steps of the EOM), the
gain from SciPy's Riccati solver (the check's pass criterion is a Lyapunov equation).
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
import sympy as sp

import course_lib as cl
from course_lib import control as C

ROOT = Path(__file__).resolve().parents[1]
UP = {"theta2": sp.pi}
Q = np.diag([5.0, 10.0, 0.1, 0.1])
R = np.array([[1.0]])


@functools.cache
def model():
    return cl.furuta_pendulum()


@functools.cache
def ab(theta2=np.pi, **p):
    pl = C.plant(model(), p=p or None)
    x0, h = np.array([0.0, theta2, 0.0, 0.0]), 1e-6
    A = np.column_stack([(pl.rhs(0, x0 + h * e, [0.0]) - pl.rhs(0, x0 - h * e, [0.0])) / (2 * h)
                         for e in np.eye(4)])
    B = ((pl.rhs(0, x0, [h]) - pl.rhs(0, x0, [-h])) / (2 * h))[:, None]
    return A, B


def gain(A, B, Qw=Q, Rw=R):
    P = sla.solve_continuous_are(A, B, Qw, Rw)
    return np.linalg.solve(Rw, B.T @ P)


def check(answer, **options):
    return cl.check.lqr_gain(answer, model(), equilibrium=UP, **options)


def test_the_lqr_gain_passes_in_every_form():
    K = gain(*ab())
    for answer in ({"K": K, "Q": Q, "R": R}, (K, Q, R), {"K": K.tolist(), "Q": Q.tolist(),
                                                          "R": 1.0}):
        r = check(answer)
        assert r.status == "pass", r.message
        assert "the LQR gain of your Q and R" in r.message
        assert r.details["riccati_residual"] < 1e-6
    for answer in (K, K[0], K.tolist(), sp.Matrix(K), [sp.Float(k) for k in K[0]]):
        # the gain alone is judged against the question's weights when it gives them
        assert check(answer, Q=Q.tolist(), R=R.tolist()).status == "pass"
        assert check(answer).status == "invalid"               # no weights: no LQR design


def test_rounding_that_barely_changes_the_loop_passes_and_one_percent_fails():
    K = gain(*ab())
    assert check({"K": np.round(K, 2), "Q": Q, "R": R}).status == "pass"
    off = check({"K": 1.01 * K, "Q": Q, "R": R})
    assert off.status == "fail" and "above the optimum" in off.message
    assert off.details["extra_cost"] == pytest.approx(9e-5, rel=0.2)   # quadratic in the error


def test_sign_convention_is_diagnosed():
    K = gain(*ab())
    for answer in ({"K": -K, "Q": Q, "R": R}, -K):
        r = check(answer, Q=Q.tolist(), R=R.tolist())
        assert r.status == "fail" and "closed loop is unstable" in r.message
        assert r.diagnosis.startswith("Your gain has the opposite sign: it is the LQR gain for "
                                      "r = +K x.")


def test_gain_for_the_hanging_equilibrium_is_diagnosed_with_its_unstable_pole():
    K = gain(*ab(theta2=0.0))
    r = check({"K": K, "Q": Q, "R": R})
    assert r.status == "fail"
    pole = max(np.linalg.eigvals(ab()[0] - ab()[1] @ K).real)
    assert pole > 1.0 and f"{pole:.3g} 1/s" in r.message
    assert "designed for the wrong equilibrium" in r.diagnosis
    assert "theta2 = 0 instead of" in r.diagnosis
    assert "designed for the wrong equilibrium" in check(K, Q=Q.tolist(),
                                                         R=R.tolist()).diagnosis


def test_r_scaled_and_q_r_swapped_are_diagnosed():
    A, B = ab()
    r = check({"K": gain(A, B, Q, 10 * R), "Q": Q, "R": R})
    assert r.status == "fail" and "K stabilizes the loop but is not the LQR gain" in r.message
    assert "R multiplied by 10 (or Q divided by it)" in r.diagnosis
    q, rr = 3.0, 0.5
    swapped = gain(A, B, rr * np.eye(4), np.array([[q]]))
    r = check({"K": swapped, "Q": q * np.eye(4), "R": [[rr]]})
    assert "Q and R swapped (Q = 0.5 I, R = 3)" in r.diagnosis


def test_a_b_from_a_wrong_linearization_are_diagnosed():
    # every velocity term left out of A: the bearings' friction and the motor's back-emf
    K = gain(*ab(b1=0.0, b2=0.0, k_m=0.0))
    r = check({"K": K, "Q": Q, "R": R})
    assert r.status == "fail"
    assert "the LQR gain of A and B of the model in which the friction terms are missing" in \
        r.diagnosis
    # the state ordered [theta1, theta1_dot, theta2, theta2_dot]
    K = gain(*ab())
    r = check({"K": K[:, [0, 2, 1, 3]], "Q": Q, "R": R})
    assert "ordered [q1, q1', q2, q2', ...]" in r.diagnosis


def test_bad_answers_say_what_to_do():
    K = gain(*ab())
    cases = [
        (K.T, "invalid", "yours is 4x1: transpose it (K.T)"),
        (K[:, :3], "invalid", "K must be 1x4"),
        (sp.Matrix([[sp.Symbol("m2"), 1, 2, 3]]), "invalid", "contains m2: a gain is numbers"),
        ({"K": K, "Q": Q}, "invalid", "give both weights Q and R"),
        ({"K": K, "Q": np.eye(3), "R": R}, "invalid", "Q must be 4x4"),
        ({"K": K, "Q": -Q, "R": R}, "invalid", "positive semidefinite"),
        ({"K": K, "Q": Q, "R": [[0.0]]}, "invalid", "positive definite"),
        ({"gain": K}, "invalid", "give the design as {'K': K, 'Q': Q, 'R': R}"),
        ("K", "invalid", "is text"),
        (C.lqr(C.plant(model()).linearize(UP), Q, R), "invalid", "StateFeedback.K"),
        (..., "unanswered", "not answered yet"),
        ({"K": ..., "Q": Q, "R": R}, "unanswered", "your gain K"),
    ]
    for answer, status, text in cases:
        r = check(answer)
        assert r.status == status, (answer, r.message)
        assert text in r.message, r.message
        assert "Please tell your instructor" not in r.message


# --- soundness (issue 18): an LQR design is judged against the optimum of its own weights -------
def placed_gain(poles=(-0.05, -3.0, -6.0, -9.0)):
    """A stabilizing gain that is no LQR design: pole placement with a pole at -0.05 1/s."""
    import control
    A, B = ab()
    return np.asarray(control.place(A, B, list(poles)))


def test_a_stabilizing_gain_alone_is_not_an_lqr_design():
    K = placed_gain()
    assert max(np.linalg.eigvals(ab()[0] - ab()[1] @ K).real) < 0     # it does stabilize
    triple = (gain(*ab()), np.eye(4), -np.ones(4))          # control.lqr's (K, S, E)
    for answer in (K, K[0].tolist(), sp.Matrix(K), gain(*ab()), triple):
        r = check(answer)
        assert r.status == "invalid", r.message
        assert "not an LQR design" in r.message
        assert "{'K': K, 'Q': Q, 'R': R}" in r.message


def test_a_placed_gain_handed_in_with_weights_fails():
    r = check({"K": placed_gain(), "Q": Q, "R": R})
    assert r.status == "fail" and "not the LQR gain of these Q and R" in r.message


def test_the_wrong_key_message_offers_no_gain_alone():
    r = check({"gain": gain(*ab())})
    assert r.status == "invalid" and "K alone" not in r.message


# --- Q4's beta (issue 18: it was asked for and never checked) -----------------------------------
M11, M12, M21h, M22, f1, f2, detM, V_m = sp.symbols("M11 M12 M21 M22 f1 f2 detM V_m")
m2, L1, a2, k_t, R_m, th2 = sp.symbols("m2 L1 a2 k_t R_m theta2")


def cramer_beta():
    """The student's route of Q4: Cramer's rule on the 2 x 2 system, d/dV_m."""
    M21 = m2 * L1 * a2 * sp.cos(th2)
    theta2_ddot = (M11 * f2 - M21 * (f1 + k_t / R_m * V_m)) / detM
    return theta2_ddot.diff(V_m)


def test_the_solution_checks_beta():
    import nbformat

    from course_lib.grading.assignment import scan_checks
    nb = nbformat.read(ROOT / "solutions" / "06_furuta_control.ipynb", as_version=4)
    sites = {s["id"]: s for s in scan_checks(nb)}
    assert sites["beta"]["kind"] == "input_gain" and sites["beta"]["answer"] == "beta"
    assert "K_stabilizes" not in sites        # the gain is graded once, at Q1


@pytest.mark.parametrize("answer", [cramer_beta(), -k_t * M21h / (R_m * detM),
                                    -k_t * M12 / (R_m * detM), sp.together(cramer_beta()),
                                    cl.to_dynamic(cramer_beta(), ["theta2"])])
def test_beta_right_forms_pass(answer):
    r = cl.check.input_gain(answer, model(), output="theta2")
    assert r.status == "pass", r.message


@pytest.mark.parametrize("answer, key, words", [
    (k_t / R_m, "input_coefficient", "the input's own coefficient b = k_t/R_m"),
    (-cramer_beta(), "sign", "wrong sign"),
    (cramer_beta() * detM, "det_missing", "division by detM"),
    (cramer_beta() * R_m / k_t, "input_missing", "multiply by it"),
    (M22 * k_t / (R_m * detM), "other_coordinate", "other coordinate (theta1'')"),
    (cramer_beta().subs(L1, 0.085), "numbers", "you typed a number"),
])
def test_beta_mistakes_are_diagnosed(answer, key, words):
    r = cl.check.input_gain(answer, model(), output="theta2")
    assert r.status == "fail" and r.details["matched"] == key, (r.message, r.details)
    assert words in r.diagnosis


@pytest.mark.parametrize("answer, status, words", [
    (..., "unanswered", "not answered yet"),
    ((M11 * f2 - M21h * (f1 + k_t / R_m * V_m)) / detM, "invalid", "cannot contain V_m"),
    (sp.Symbol("q") * k_t, "invalid", "`q` is not a symbol of this question"),
    ([k_t, R_m], "invalid", "is a single expression"),
    ("k_t/R_m", "invalid", "text"),
])
def test_beta_bad_input(answer, status, words):
    r = cl.check.input_gain(answer, model(), output="theta2")
    assert r.status == status and words in r.message, r.message


BAD = {"placeholder": ..., "None": None, "text": "beta", "bool": True, "dict": {"a": 1},
       "set": {1}, "function": lambda v: v, "nan": sp.nan, "oo": sp.oo, "imaginary": sp.I * th2,
       "relational": th2 > 1, "Integral": sp.Integral(th2, th2),
       "MatrixSymbol": sp.MatrixSymbol("M", 2, 2), "3-d array": np.zeros((2, 2, 2)),
       "f(t)": sp.Function("f")(sp.Symbol("t")), "empty list": [], "complex": 1 + 2j,
       "zero over detM": 1 / (detM - detM), "rate": sp.Symbol("theta2_dot")}


@pytest.mark.parametrize("label", sorted(BAD))
def test_beta_bad_inputs_get_a_message_not_a_traceback(label):
    r = cl.check.input_gain(BAD[label], model(), output="theta2")
    assert r.status in ("invalid", "unanswered", "fail"), (label, r.message)
    assert "Please tell your instructor" not in r.message, (label, r.message)
    if label == "placeholder":
        assert r.status == "unanswered"
    if label == "text":
        assert "text" in r.message
