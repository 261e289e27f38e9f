"""Stage 05 checks: the Furuta mass matrix from a hand derivation, the spatial provider's
diagnoses (each message asserted), the linearization and the poles checks."""
import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib.check import verdict
from course_lib.models.mutations import catalogue, providers

S = sp.Symbol


@pytest.fixture(scope="module")
def model():
    return cl.furuta_pendulum()


def hand_mass_matrix():
    """T of both links written out with plain SymPy (no sympy.physics.mechanics): the pendulum's
    angular velocity in its own frame B is (theta2', theta1' sin theta2, theta1' cos theta2)."""
    t = S("t")
    th1, th2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
    m1, m2, L1, a1, a2, Jm = sp.symbols("m1 m2 L1 a1 a2 J_m")
    J1 = sp.Matrix(3, 3, lambda r, c: S("J1" + "xyz"[min(r, c)] + "xyz"[max(r, c)]))
    J2 = sp.Matrix(3, 3, lambda r, c: S("J2" + "xyz"[min(r, c)] + "xyz"[max(r, c)]))
    c1, s1, c2, s2 = sp.cos(th1), sp.sin(th1), sp.cos(th2), sp.sin(th2)
    r1 = a1 * sp.Matrix([c1, s1, 0])
    r2 = sp.Matrix([L1 * c1 - a2 * s2 * s1, L1 * s1 + a2 * s2 * c1, -a2 * c2])
    w1 = sp.Matrix([0, 0, th1.diff(t)])                       # in A
    w2 = sp.Matrix([th2.diff(t), th1.diff(t) * s2, th1.diff(t) * c2])   # in B
    v1, v2 = r1.diff(t), r2.diff(t)
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + (w1.T * J1 * w1)[0] + (w2.T * J2 * w2)[0]
         + Jm * th1.diff(t) ** 2) / 2
    T = cl.to_plain(T)
    rates = sp.symbols("theta1_dot theta2_dot")
    return sp.hessian(T, rates)


def test_mass_matrix_equals_the_hand_derivation(model):
    M_hand = hand_mass_matrix()
    M_model = cl.to_plain(model.eom.mass_matrix)
    assert sp.simplify(M_hand - M_model) == sp.zeros(2, 2)
    assert cl.check.mass_matrix(M_hand, model).status == "pass"
    # the sin^2 / cos^2 structure the stage teaches: J2yy with sin^2, J2zz with cos^2
    th2 = S("theta2")
    M00 = sp.expand(M_hand[0, 0])
    assert M00.coeff(S("J2yy")) == sp.sin(th2) ** 2 and M00.coeff(S("J2zz")) == sp.cos(th2) ** 2


def _swap(*pairs):
    out = {}
    for a, b in pairs:
        out[S(a)], out[S(b)] = S(b), S(a)
    return out


def mistakes():
    J2 = ["J2yy", "J2zz", "J2xy", "J2xz", "J2yz"]
    return [
        ("products_of_inertia_missing[2]", {S(k): 0 for k in ("J2xy", "J2xz", "J2yz")},
         "the products of inertia of link 2 (J2xy, J2xz, J2yz) are missing"),
        ("inertia_scalar[2]", {S(k): 0 for k in J2},
         "the inertia of link 2 is the single moment J2xx about its joint axis B.x (the planar "
         "model"),
        ("sin2_cos2_swapped[2]", _swap(("J2yy", "J2zz"), ("J2xy", "J2xz")),
         "the sin(theta2)**2 and cos(theta2)**2 terms of link 2's inertia are swapped (J2yy with "
         "cos**2, J2zz with sin**2)"),
        ("inertia_axes_swapped[2,xz]", _swap(("J2xx", "J2zz")),
         "the moments of inertia J2xx and J2zz of link 2 are swapped (J2xx about B.z, J2zz about "
         "B.x)"),
        ("inertia_axes_swapped[1,xz]", _swap(("J1xx", "J1zz")),
         "the moments of inertia J1xx and J1zz of link 1 are swapped (J1xx about A.z, J1zz about "
         "A.x)"),
    ]


@pytest.mark.parametrize("key, subs, words", mistakes(), ids=[m[0] for m in mistakes()])
def test_each_spatial_mistake_of_the_mass_matrix_is_named(model, key, subs, words):
    M = hand_mass_matrix().xreplace(subs)
    r = cl.check.mass_matrix(M, model)
    assert r.status == "fail"
    assert r.diagnosis.startswith(f"Your mass matrix matches the model in which {words}"), \
        r.diagnosis
    assert r.details["matched"] == key


def test_the_spatial_provider_is_the_one_that_tells_them(model):
    found = {m.key: m.provider for m in catalogue(model)}
    assert providers(model) == ("core", "serial_chain", "spatial")
    for key in ("products_of_inertia_missing[2]", "inertia_scalar[2]", "sin2_cos2_swapped[2]",
                "inertia_axes_swapped[2,xy]", "back_emf_missing"):
        assert found[key] == "spatial"
    # a planar chain gets none of them
    planar = {m.key for m in catalogue(cl.double_pendulum())}
    assert not any(k.startswith(("inertia_scalar", "sin2_cos2", "inertia_axes", "back_emf"))
                   for k in planar)


@pytest.fixture(scope="module")
def upright(model):
    return cl.linear.linearize(model, {"theta2": sp.pi})


def test_linearization_by_hand_passes_and_its_mistakes_are_named(model, upright):
    A, B = upright.symbolic.A, upright.symbolic.B
    up = {"equilibrium": {"theta2": sp.pi}}
    assert cl.check.linearization((A, B), model, **up).status == "pass"
    g = S("g")
    r = cl.check.linearization((A.subs(g, -g), B), model, **up)
    assert r.status == "fail" and r.diagnosis.startswith(
        "Your linearization matches the model in which gravity acts the wrong way")
    hanging = cl.linear.linearize(model, {"theta2": 0}).symbolic
    r = cl.check.linearization((hanging.A, hanging.B), model, **up)
    assert r.diagnosis.startswith(
        "Your linearization matches the model in which the linearization is about theta1 = 0, "
        "theta2 = 0 instead of theta1 = 0, theta2 = pi."), r.diagnosis
    r = cl.check.linearization((A.subs(S("J2xz"), 0), B), model, **up)
    assert "the products of inertia of link 2 (J2xy, J2xz, J2yz) are missing" in r.diagnosis


def test_poles_pass_in_any_order_and_form(model, upright):
    lam = np.linalg.eigvals(upright.A)
    up = {"equilibrium": {"theta2": sp.pi}}
    assert cl.check.poles(lam[::-1], model, **up).status == "pass"
    assert cl.check.poles(list(lam), model, **up).status == "pass"
    assert cl.check.poles(sp.Matrix([complex(x) for x in lam]), model, **up).status == "pass"
    # the unstable pole is there and is the one of test_furuta (9.9 1/s with the back-emf)
    assert 9.8 < lam.real.max() < 10.0


@pytest.mark.parametrize("p, words", [
    ({"k_m": 0.0}, "the motor's back-emf is missing (k_m = 0: the motor as a pure torque "
                   "source)"),
    ({"a1": 0.0}, "the parallel-axis (Steiner) term m1*a1**2 of link 1 is missing"),
])
def test_poles_of_a_wrong_model_are_named(model, p, words):
    lam = np.linalg.eigvals(cl.linear.linearize(model, {"theta2": sp.pi}, p=p).A)
    r = cl.check.poles(lam, model, equilibrium={"theta2": sp.pi})
    assert r.status == "fail"
    assert r.diagnosis.startswith(f"Your poles match the model in which {words}"), r.diagnosis


def test_poles_about_the_wrong_equilibrium_are_named(model):
    lam = np.linalg.eigvals(cl.linear.linearize(model, {"theta2": 0}).A)
    r = cl.check.poles(lam, model, equilibrium={"theta2": sp.pi})
    assert r.message == "3 of your 4 poles are not the model's."
    assert "the linearization is about theta1 = 0, theta2 = 0 instead of theta1 = 0, " \
           "theta2 = pi" in r.diagnosis
    # with other parameters (the other path) the same story
    r = cl.check.poles(np.linalg.eigvals(cl.linear.linearize(model, {"theta2": 0},
                                                             p={"m2": 0.05}).A),
                       model, equilibrium={"theta2": sp.pi}, parameters={"m2": 0.05})
    assert "instead of theta1 = 0, theta2 = pi" in r.diagnosis
    assert cl.check.poles(lam, model, equilibrium=[0, 0]).status == "pass"


@pytest.mark.parametrize("answer, words", [
    ([S("g"), 1, 2, 3], "yours contain the symbols g: put in the parameter values"),
    ([1, 2], "the linearization has 4 poles (one per state of x = [q, q'], 4 states); you "
             "gave 2."),
    (3.0, "give the poles as a list or array of numbers"),
    ({1.0: 0.5}, "maps each pole to its multiplicity"),
    ([np.inf, 1, 2, 3], "not all finite"),
    (..., "not answered yet"),
])
def test_bad_poles_are_explained(model, answer, words):
    r = cl.check.poles(answer, model, equilibrium={"theta2": sp.pi})
    assert r.status in ("invalid", "unanswered") and words in r.message, r.message


def test_bad_question_options_are_explained(model):
    r = verdict("poles", [1, 2, 3, 4], model, equilibrium={"phi": 1})
    assert r.status == "invalid" and "'phi', which is not a coordinate" in r.message
    r = verdict("poles", [1, 2, 3, 4], model, parameters={"mass": 1.0})
    assert r.status == "invalid" and "problem in the question itself" in r.message
