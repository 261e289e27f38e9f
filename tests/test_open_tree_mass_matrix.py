"""The open-tree mass matrix check (``augmented_mass_matrix``) on a constrained model that is not a
single closed loop: the 3-RPR platform cut at its platform joints (stage 08). The reference is an
independent hand derivation of the seven bodies' kinetic energy, written here."""
import pytest
import sympy as sp

import course_lib as cl

NAMES = ["rho1", "rho2", "rho3", "psi1", "psi2", "psi3", "x", "y", "phi"]


def _hand_mass_matrix(*, rod_from_base=False):
    """M9 = Hessian of T: cylinders turn about A_i, rods slide along and turn with the leg,
    the platform translates and turns; ``rod_from_base`` puts the rod's centre at a2 from A_i."""
    rates = sp.symbols([f"{n}_dot" for n in NAMES])
    rho = sp.symbols("rho1:4")
    m1, m2, a1, a2, I1, I2, mp, Ip = sp.symbols("m1 m2 a1 a2 I1 I2 mp Ip")
    T = mp * (rates[6]**2 + rates[7]**2) / 2 + Ip * rates[8]**2 / 2
    for i in range(3):
        arm = a2 if rod_from_base else rho[i] - a2
        T += (I1 + m1 * a1**2 + I2 + m2 * arm**2) * rates[3 + i]**2 / 2 + m2 * rates[i]**2 / 2
    return sp.hessian(T, rates)


@pytest.fixture(scope="module")
def model():
    return cl.three_rpr()


def test_the_hand_derivation_passes(model):
    assert cl.check.augmented_mass_matrix(_hand_mass_matrix(), model).status == "pass"


def test_the_rod_measured_from_the_base_fails_on_the_leg_angles(model):
    r = cl.check.augmented_mass_matrix(_hand_mass_matrix(rod_from_base=True), model)
    assert r.status == "fail"
    assert sorted(r.wrong_entries) == [(3, 3), (4, 4), (5, 5)]
    assert "a2, m2 and rho1" in r.diagnosis


def test_legs_left_out_are_diagnosed(model):
    m1, m2, I1, I2 = sp.symbols("m1 m2 I1 I2")
    M = _hand_mass_matrix().subs({m1: 0, m2: 0, I1: 0, I2: 0})
    r = cl.check.augmented_mass_matrix(M, model)
    assert r.status == "fail" and "legs' bodies are left out" in r.diagnosis


def test_a_matrix_of_the_wrong_size_is_refused_with_the_size(model):
    r = cl.check.augmented_mass_matrix(sp.eye(3), model)
    assert r.status == "invalid" and "9" in r.message
