"""Graded as seen, stage 05: the answers to the Furuta questions through both paths.

The answers are derived here by hand with plain SymPy (positions, angular velocities resolved
in each link's frame, T with the full tensors; A and B at rest from the Hessian of V, the
damping and the motor's gain), not taken from the library. Each goes through the in-notebook
check as a student calls it and through the grader's path (the kernel's export, decoded and
judged by the grader), with the pattern and the helpers of ``tests/test_graded_as_seen.py``;
status, score, message and diagnosis must be identical, and the intended diagnosis of every
wrong answer is asserted.
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
import test_graded_as_seen as gas
from test_graded_as_seen import Case

#: this corpus's models (a registry builder's public name and options), as gas.MODELS
MODELS = {"furuta": ("furuta_pendulum", {}),
          "centred": ("furuta_pendulum", {"arm_inertia": "centred"})}

S = sp.Symbol
t = S("t")
m1, m2, L1, a1, a2, g, J_m = sp.symbols("m1 m2 L1 a1 a2 g J_m")
b1, b2, R_m, k_t, k_m = sp.symbols("b1 b2 R_m k_t k_m")
th1, th2 = sp.symbols("theta1 theta2")
rates = sp.symbols("theta1_dot theta2_dot")
J1 = sp.Matrix(3, 3, lambda r, c: S("J1" + "xyz"[min(r, c)] + "xyz"[max(r, c)]))
J2 = sp.Matrix(3, 3, lambda r, c: S("J2" + "xyz"[min(r, c)] + "xyz"[max(r, c)]))


def energies(J2=J2, planar=False):
    """T and V of the Furuta pendulum by hand (plain symbols, rates theta_i_dot)."""
    f1, f2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
    c1, s1, c2, s2 = sp.cos(f1), sp.sin(f1), sp.cos(f2), sp.sin(f2)
    r1 = a1 * sp.Matrix([c1, s1, 0])
    r2 = sp.Matrix([L1 * c1 - a2 * s2 * s1, L1 * s1 + a2 * s2 * c1, -a2 * c2])
    w1 = sp.Matrix([0, 0, f1.diff(t)])
    w2 = sp.Matrix([f2.diff(t), 0, 0]) if planar else \
        sp.Matrix([f2.diff(t), f1.diff(t) * s2, f1.diff(t) * c2])
    v1, v2 = r1.diff(t), r2.diff(t)
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + (w1.T * J1 * w1)[0] + (w2.T * J2 * w2)[0]
         + J_m * f1.diff(t) ** 2) / 2
    V = m1 * g * r1[2] + m2 * g * r2[2]
    return cl.to_plain(T), cl.to_plain(V)


def mass_matrix(T):
    return sp.simplify(sp.hessian(T, rates))


def swap(M, *pairs):
    subs = {}
    for a, b in pairs:
        subs[S(a)], subs[S(b)] = S(b), S(a)
    return M.xreplace(subs)


def linear_ab(M, V, theta2_eq, gravity=1):
    """A, B at rest: M0 q'' = -d2V/dq2 q - D q' + b V_m (the velocity terms are of second order);
    D: the friction and the back-emf (k_t k_m / R_m) at the motor axis, b: k_t / R_m."""
    at = {th1: 0, th2: theta2_eq}
    K = sp.hessian(V, (th1, th2)).subs(at) * gravity
    D = sp.diag(b1 + k_t * k_m / R_m, b2)
    Minv = M.subs(at).inv()
    A = sp.zeros(4, 4)
    A[:2, 2:] = sp.eye(2)
    A[2:, :2] = -Minv * K
    A[2:, 2:] = -Minv * D
    B = sp.zeros(4, 1)
    B[2:, :] = Minv * sp.Matrix([k_t / R_m, 0])
    return A, B


@functools.cache
def derive():
    """The hand derivation, once, when the corpus is first built (seconds of SymPy: not at import)."""
    global T, V, M, T_planar, A_up, B_up, A_down, B_down, A_gminus
    T, V = energies()
    M = mass_matrix(T)
    T_planar, _ = energies(planar=True)
    A_up, B_up = linear_ab(M, V, sp.pi)
    A_down, B_down = linear_ab(M, V, 0)
    A_gminus, _ = linear_ab(M, V, sp.pi, gravity=-1)


def numeric(X, key="furuta", **changes):
    values = {S(k): v for k, v in {**gas.model(key, MODELS).defaults(), **changes}.items()}
    return np.array(X.subs(values), dtype=float)


def poles(A, key="furuta", **changes):
    return np.linalg.eigvals(numeric(A, key, **changes))


def dynamic(expr):
    return cl.to_dynamic(expr, ["theta1", "theta2"])


UP = {"equilibrium": {"theta2": sp.pi}}
EQ = "the linearization is about theta1 = 0, theta2 = 0 instead of theta1 = 0, theta2 = pi"


def stage05():
    derive()
    lam_up = poles(A_up)
    return [
        # question T
        Case("T plain", "kinetic_energy", "furuta", T, "pass"),
        Case("T functions of t", "kinetic_energy", "furuta", dynamic(T), "pass"),
        Case("T expanded", "kinetic_energy", "furuta", sp.expand(T), "pass"),
        Case("T 1x1 Matrix", "kinetic_energy", "furuta", sp.Matrix([[T]]), "pass"),
        Case("T Eq(T, ...)", "kinetic_energy", "furuta", sp.Eq(S("T"), T), "pass"),
        Case("T planar pendulum", "kinetic_energy", "furuta", T_planar, "fail",
             "the inertia of link 2 is the single moment J2xx about its joint axis B.x"),
        Case("T sin2 cos2 swapped", "kinetic_energy", "furuta",
             swap(T, ("J2yy", "J2zz"), ("J2xy", "J2xz")), "fail",
             "the sin(theta2)**2 and cos(theta2)**2 terms of link 2's inertia are swapped"),
        Case("T products dropped", "kinetic_energy", "furuta",
             T.xreplace({S("J2xy"): 0, S("J2xz"): 0, S("J2yz"): 0}), "fail",
             "the products of inertia of link 2 (J2xy, J2xz, J2yz) are missing"),
        # question V
        Case("V plain", "potential_energy", "furuta", V, "pass"),
        Case("V another zero level", "potential_energy", "furuta", V + m2 * g * a2, "pass",
             "up to a constant"),
        Case("V functions of t", "potential_energy", "furuta", dynamic(V), "pass"),
        Case("V gravity sign", "potential_energy", "furuta", -V, "fail",
             "gravity acts the wrong way"),
        # question M
        Case("M simplified", "mass_matrix", "furuta", M, "pass"),
        Case("M raw Hessian", "mass_matrix", "furuta", sp.hessian(T, rates), "pass"),
        Case("M nested list", "mass_matrix", "furuta", M.tolist(), "pass"),
        Case("M numpy object array", "mass_matrix", "furuta", np.array(M.tolist(), dtype=object),
             "pass"),
        Case("M functions of t", "mass_matrix", "furuta", M.applyfunc(dynamic), "pass"),
        Case("M planar pendulum", "mass_matrix", "furuta", mass_matrix(T_planar), "fail",
             "the inertia of link 2 is the single moment J2xx about its joint axis B.x"),
        Case("M sin2 cos2 swapped", "mass_matrix", "furuta",
             swap(M, ("J2yy", "J2zz"), ("J2xy", "J2xz")), "fail",
             "(J2yy with cos**2, J2zz with sin**2)"),
        Case("M J2xx about the long axis", "mass_matrix", "furuta", swap(M, ("J2xx", "J2zz")),
             "fail", "the moments of inertia J2xx and J2zz of link 2 are swapped"),
        Case("M arm moment about its length", "mass_matrix", "furuta", swap(M, ("J1xx", "J1zz")),
             "fail", "the moments of inertia J1xx and J1zz of link 1 are swapped"),
        Case("M products dropped", "mass_matrix", "furuta",
             M.xreplace({S("J2xy"): 0, S("J2xz"): 0, S("J2yz"): 0}), "fail",
             "the products of inertia of link 2 (J2xy, J2xz, J2yz) are missing"),
        Case("M numbers for parameters", "mass_matrix", "furuta",
             M.subs(gas.model("furuta", MODELS).defaults()), "fail", "numbers"),
        Case("M unanswered", "mass_matrix", "furuta", ..., "unanswered", "`...`"),
        # question AB_up
        Case("AB pair", "linearization", "furuta", (A_up, B_up), "pass", options=UP),
        Case("AB dict", "linearization", "furuta", {"A": A_up, "B": B_up}, "pass", options=UP),
        Case("AB numbers", "linearization", "furuta", (numeric(A_up), numeric(B_up)), "pass",
             options=UP),
        Case("AB B as a row", "linearization", "furuta", (A_up, B_up.T), "pass", options=UP),
        Case("AB simplified", "linearization", "furuta",
             (sp.simplify(A_up), sp.simplify(B_up)), "pass", options=UP),
        Case("AB hanging for upright", "linearization", "furuta", (A_down, B_down), "fail", EQ,
             options=UP),
        Case("AB gravity sign", "linearization", "furuta", (A_gminus, B_up), "fail",
             "gravity acts the wrong way", options=UP),
        Case("AB sin2 cos2 swapped", "linearization", "furuta",
             linear_ab(swap(M, ("J2yy", "J2zz"), ("J2xy", "J2xz")), V, sp.pi), "fail",
             "the sin(theta2)**2 and cos(theta2)**2 terms of link 2's inertia are swapped",
             options=UP),
        Case("AB J2xx about the long axis", "linearization", "furuta",
             linear_ab(swap(M, ("J2xx", "J2zz")), V, sp.pi), "fail",
             "the moments of inertia J2xx and J2zz of link 2 are swapped", options=UP),
        Case("AB planar pendulum", "linearization", "furuta",
             linear_ab(mass_matrix(T_planar), V, sp.pi), "fail",
             "the single moment J2xx about its joint axis B.x", options=UP),
        Case("AB A alone", "linearization", "furuta", A_up, "invalid",
             "give the pair (A, B)", options=UP),
        # questions poles_zero, poles_up, poles_centred
        Case("poles_up numpy", "poles", "furuta", lam_up, "pass", options=UP),
        Case("poles_up reversed list", "poles", "furuta", list(lam_up[::-1]), "pass",
             options=UP),
        Case("poles_up sympy Matrix", "poles", "furuta", sp.Matrix([float(x.real) for x in lam_up]),
             "pass", options=UP),
        Case("poles_up sympy eigenvals", "poles", "furuta",
             sp.Matrix(numeric(A_up)).eigenvals(), "pass", options=UP),
        Case("poles_up hanging", "poles", "furuta", poles(A_down), "fail", EQ, options=UP),
        Case("poles_up no back-emf", "poles", "furuta", poles(A_up, k_m=0.0), "fail",
             "the motor's back-emf is missing (k_m = 0", options=UP),
        Case("poles_up symbols left", "poles", "furuta", [sp.sqrt(g / a2), -sp.sqrt(g / a2), 0, -b1],
             "invalid", "put in the parameter values", options=UP),
        Case("poles_up too few", "poles", "furuta", lam_up[:3], "invalid",
             "the linearization has 4 poles", options=UP),
        Case("poles_zero numpy", "poles", "furuta", poles(A_down), "pass",
             options={"equilibrium": {"theta2": 0}}),
        Case("poles_zero equilibrium in order", "poles", "furuta", poles(A_down), "pass",
             options={"equilibrium": [0, 0]}),
        Case("poles_centred", "poles", "centred", poles(A_up, "centred"), "pass", options=UP),
        Case("poles_centred with the rod's values", "poles", "centred", lam_up, "fail",
             "every centre of mass is taken at mid-length",
             options=UP),
    ]


CORPUS = Lazy(stage05)    # built when first read, not at collection (tests/corpus.py)


def test_corpus_is_large_enough():
    assert len(CORPUS) >= 30
    assert sum(c.status != "pass" for c in CORPUS) >= 12
    assert len({c.name for c in CORPUS}) == len(CORPUS)


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(CORPUS, grade_is_the_verdict_seen) == len(CORPUS)


def grade_is_the_verdict_seen(case):
    seen, question = gas.in_notebook(case, "q05", MODELS)
    grade = gas.graded(case, question)
    assert seen.status == case.status, (seen.message, seen.diagnosis)
    assert (grade.status, grade.score) == (seen.status, seen.score), (grade.message,
                                                                     seen.message)
    assert gas._constant_free(grade.message) == gas._constant_free(seen.message)
    assert grade.diagnosis == seen.diagnosis
    if case.text is not None:
        assert case.text in f"{seen.message} {seen.diagnosis or ''}", (seen.message,
                                                                      seen.diagnosis)
    assert "Please tell your instructor" not in seen.message
