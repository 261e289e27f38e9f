"""The EOM object (course_lib.eom): its physical split, identities, Lagrange's route, bad input.

Parametrized over the catalogue (pendulum family and Furuta pendulum), every identity that the
split ``M q'' + C q' + G = B r + Q`` must satisfy is checked against the mechanics, not against
the code's own definitions:

* M symmetric positive definite at random states and random physical parameters;
* ``M' - 2C`` skew-symmetric (Christoffel symbols) and ``C q'`` equal to the part of the forcing
  that is even in the rates (what Kane's method produced, independently of the split);
* ``G = dV/dq`` with ``V`` the model's potential energy; ``T = q'^T M q' / 2``;
* ``Q`` odd in the rates, zero without friction or back-emf, never supplying power;
* the energy balance ``dE/dt = q'^T (B r + Q)`` along the equations.

Numeric checks use 20 random states, parameters scaled from the defaults (full inertia tensors
drawn from random mass distributions) and a 1e-12 relative tolerance.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.physics import mechanics as me
from sympy.physics.mechanics import dynamicsymbols

import course_lib as cl
from helpers import numeric, random_inertia, trig_identity_zero  # noqa: F401  (tests/ is on sys.path)
from course_lib.eom import EOM, EOMError, lagrange
from course_lib.models.furuta import furuta_pendulum

t = dynamicsymbols._t
RTOL = 1e-12
N_STATES = 20

MODELS = {
    "single": (cl.single_pendulum, {}),
    "single-friction-torque": (cl.single_pendulum, dict(friction=True, torque=True)),
    "double-relative": (cl.double_pendulum, {}),
    "double-absolute-friction-torque": (cl.double_pendulum,
                                        dict(angles="absolute", friction=True, torque=True)),
    "chain3-relative-friction": (cl.pendulum_chain, dict(n=3, friction=True)),
    "chain3-absolute-torque": (cl.pendulum_chain, dict(n=3, angles="absolute", torque=True)),
    "furuta-motor": (furuta_pendulum, {}),
    "furuta-motor-gear": (furuta_pendulum, dict(gear=True)),
    "furuta-torque-frictionless": (furuta_pendulum, dict(actuator="torque", friction=False)),
    "furuta-free": (furuta_pendulum, dict(actuator=None, friction=False)),
}
# models with neither friction nor a motor (whose back-emf damps): Q must vanish
CONSERVATIVE = {"single", "double-relative", "chain3-absolute-torque", "furuta-torque-frictionless",
                "furuta-free"}


@functools.cache
def model_of(key):
    builder, options = MODELS[key]
    model = builder(**options)
    _ = model.eom.mass_matrix  # form the equations once per module
    return model


def random_values(model, rng) -> dict:
    """Defaults scaled by factors in [0.5, 2]; full inertia tensors replaced by random ones."""
    values = {p.name: p.default * rng.uniform(0.5, 2.0) for p in model.parameters}
    values["g"] = 9.81
    for link in model.links:
        i = link.index
        if f"J{i}xy" in values:
            J = random_inertia(rng, values[f"m{i}"], values[f"L{i}"])
            for (a, b) in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
                values[f"J{i}{'xyz'[a]}{'xyz'[b]}"] = J[a, b]
    return values


def random_states(model, seed, count=N_STATES):
    rng = np.random.default_rng(seed)
    n, k = model.n_dof, len(model.inputs)
    for _ in range(count):
        p = model.parameter_values(random_values(model, rng))
        yield (rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n),
               rng.uniform(-2, 2, k), p)


def assert_close(actual, expected, what):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, err_msg=what)


def is_zero_matrix(m) -> bool:
    return all(sp.expand(e) == 0 for e in m)


# --- identities of the split, over the catalogue ------------------------------------------------
@pytest.mark.parametrize("key", MODELS)
def test_mass_matrix_is_symmetric_positive_definite(key):
    model = model_of(key)
    M = model.eom.mass_matrix
    assert is_zero_matrix(M - M.T), f"{model.name}: M is not symmetric"
    assert not any(M.has(v) for v in model.eom.u), f"{model.name}: M depends on the rates"
    M_f = numeric(M, model, matrix=True)
    for q, _, _, _, p in random_states(model, 11):
        Mq = M_f(q, p=p)
        eig = np.linalg.eigvalsh(Mq)
        assert eig.min() > 1e-9 * eig.max(), f"{model.name}: M not positive definite at q={q}: {eig}"


@pytest.mark.parametrize("key", MODELS)
def test_split_reassembles_the_equations(key):
    model = model_of(key)
    eom = model.eom
    M, C, G, B, Q = eom.mass_matrix, eom.coriolis, eom.gravity, eom.actuation, eom.other_forces
    qd, qdd, r = eom.u, eom.udot, eom.inputs
    n = eom.n
    assert C.shape == (n, n) and G.shape == (n, 1) and Q.shape == (n, 1)
    assert B.shape == (n, len(r))
    assert eom.lagrangian and list(eom.u) == [qi.diff(t) for qi in eom.q]
    # M q'' + C q' + G = B r + Q is the same as equations = 0, and forcing = B r + Q - C q' - G
    # (numerically: the split may be simplified, e.g. sin^2 + cos^2 = 1 used in Q)
    lhs = numeric(M * qdd + C * qd + G - B * r - Q, model)
    residual, forcing = numeric(eom.equations, model), numeric(eom.forcing, model)
    rebuilt = numeric(B * r + Q - C * qd - G, model)
    for q_, qd_, qdd_, r_, p in random_states(model, 10):
        assert_close(lhs(q_, qd_, qdd_, r_, p), residual(q_, qd_, qdd_, r_, p), f"{model.name}: split")
        assert_close(rebuilt(q_, qd_, r=r_, p=p), forcing(q_, qd_, r=r_, p=p), f"{model.name}: forcing")


@pytest.mark.parametrize("key", MODELS)
def test_coriolis_makes_mdot_minus_2c_skew_symmetric(key):
    eom = model_of(key).eom
    M, C = eom.mass_matrix, eom.coriolis
    Mdot = sum((M.diff(qk) * vk for qk, vk in zip(eom.q, eom.u)), sp.zeros(*M.shape))
    S = Mdot - 2 * C
    assert is_zero_matrix(S + S.T), f"{eom.name}: M' - 2C is not skew-symmetric"
    # C is linear in the rates and has no configuration-only part
    assert is_zero_matrix(C.xreplace({v: 0 for v in eom.u}))
    assert is_zero_matrix(C.xreplace({v: 2 * v for v in eom.u}) - 2 * C)


@pytest.mark.parametrize("key", MODELS)
def test_coriolis_and_friction_are_the_even_and_odd_parts_of_the_forcing(key):
    """With r = 0: forcing(q') = -C(q') q' - G + Q(q') with Q odd and C q' even in q'."""
    model = model_of(key)
    eom = model.eom
    F = numeric(eom.forcing, model)
    Cqd, G, Q = (numeric(e, model) for e in (eom.coriolis * eom.u, eom.gravity, eom.other_forces))
    for q, qd, _, _, p in random_states(model, 12):
        plus, minus = F(q, qd, p=p), F(q, -qd, p=p)
        assert_close(-Cqd(q, qd, p=p) - G(q, p=p), (plus + minus) / 2, f"{model.name}: C q' + G")
        assert_close(Q(q, qd, p=p), (plus - minus) / 2, f"{model.name}: Q")


@pytest.mark.parametrize("key", MODELS)
def test_gravity_is_the_gradient_of_the_potential_energy(key):
    model = model_of(key)
    eom = model.eom
    V = eom.potential_energy
    assert not any(V.has(v) for v in eom.u)
    dV = numeric(sp.Matrix([V]).jacobian(eom.q).T, model)
    G = numeric(eom.gravity, model)
    for q, _, _, _, p in random_states(model, 13):
        assert_close(G(q, p=p), dV(q, p=p), f"{model.name}: G != dV/dq at q={q}")


@pytest.mark.parametrize("key", MODELS)
def test_kinetic_energy_is_the_quadratic_form_of_the_mass_matrix(key):
    model = model_of(key)
    eom = model.eom
    T = numeric(eom.kinetic_energy, model)
    M = numeric(eom.mass_matrix, model, matrix=True)
    for q, qd, _, _, p in random_states(model, 14):
        assert_close(T(q, qd, p=p), qd @ M(q, p=p) @ qd / 2, f"{model.name}: T at q={q}")


@pytest.mark.parametrize("key", MODELS)
def test_other_forces_are_dissipative_and_vanish_without_friction(key):
    model = model_of(key)
    eom = model.eom
    Q = eom.other_forces
    assert not any(Q.has(r) for r in eom.inputs), "Q must not depend on the inputs"
    Q_f = numeric(Q, model)
    for q, qd, _, _, p in random_states(model, 15):
        Qv = Q_f(q, qd, p=p)
        assert_close(Q_f(q, p=p), np.zeros(eom.n), f"{model.name}: Q at rest")
        assert qd @ Qv <= 1e-12 * (1 + np.abs(qd) @ np.abs(Qv)), \
            f"{model.name}: Q supplies power {qd @ Qv} at q={q}, q'={qd}"
        if key in CONSERVATIVE:
            assert_close(Qv, np.zeros(eom.n), f"{model.name}: Q must vanish")


@pytest.mark.parametrize("key", MODELS)
def test_actuation_is_linear_in_the_inputs(key):
    model = model_of(key)
    eom = model.eom
    B = eom.actuation
    assert B.shape == (eom.n, len(model.inputs))
    assert not any(B.has(r) for r in eom.inputs) and not any(B.has(v) for v in eom.u)
    F, B_f = numeric(eom.forcing, model), numeric(B, model, matrix=True)
    for q, qd, _, r, p in random_states(model, 16):
        assert_close(F(q, qd, r=r, p=p) - F(q, qd, p=p), B_f(q, p=p) @ r, f"{model.name}: B r")


@pytest.mark.parametrize("key", MODELS)
def test_energy_balance_along_the_equations(key):
    """dE/dt = q'^T (B r + Q): the power of the inputs and of friction, nothing else."""
    model = model_of(key)
    eom = model.eom
    E = eom.kinetic_energy + eom.potential_energy
    dE = numeric(E.diff(t), model)
    power = numeric(eom.u.T * (eom.actuation * eom.inputs + eom.other_forces), model)
    M, F = numeric(eom.mass_matrix, model, matrix=True), numeric(eom.forcing, model)
    for q, qd, _, r, p in random_states(model, 17):
        qdd = np.linalg.solve(M(q, p=p), F(q, qd, r=r, p=p))
        assert_close(dE(q, qd, qdd, r, p), power(q, qd, qdd, r, p),
                     f"{model.name}: energy balance at q={q}, q'={qd}, r={r}")


@pytest.mark.parametrize("key", ["single-friction-torque", "double-absolute-friction-torque",
                                 "furuta-motor"])
def test_plain_form_round_trips(key):
    model = model_of(key)
    eom = model.eom
    plain = eom.plain()
    assert not plain.atoms(AppliedUndef) and not plain.atoms(sp.Derivative)
    names = {s.name for s in plain.free_symbols}
    for qi in eom.q:   # theta1 itself may be absent: the Furuta arm angle is cyclic
        base = type(qi).__name__
        assert {base + "_dot", base + "_ddot"} <= names
    back = cl.to_dynamic(plain, [type(x).__name__ for x in list(eom.q) + list(eom.inputs)])
    assert is_zero_matrix(back - eom.equations)


# --- Lagrange's route ---------------------------------------------------------------------------
def _double_pendulum_energies(angles):
    """T, V of the double compound pendulum in plain symbols, as a student writes them."""
    th1, th2, th1d, th2d = sp.symbols("theta1 theta2 theta1_dot theta2_dot")
    m1, m2, L1, a1, a2, I1, I2, g = sp.symbols("m1 m2 L1 a1 a2 I1 I2 g")
    if angles == "relative":
        p2, p2d = th1 + th2, th1d + th2d      # absolute angle of link 2 and its rate
        w2 = th2d                              # joint 2 rate
    else:
        p2, p2d = th2, th2d
        w2 = th2d - th1d
    T = ((I1 + m1 * a1**2) * th1d**2 / 2 + I2 * p2d**2 / 2
         + m2 * (L1**2 * th1d**2 + a2**2 * p2d**2 + 2 * L1 * a2 * th1d * p2d * sp.cos(th1 - p2)) / 2)
    V = -m1 * g * a1 * sp.cos(th1) - m2 * g * (L1 * sp.cos(th1) + a2 * sp.cos(p2))
    return T, V, w2


LAGRANGE_CASES = ["single", "double-relative", "double-absolute"]


@pytest.mark.parametrize("case", LAGRANGE_CASES)
def test_lagrange_from_hand_energies_equals_the_generated_equations(case):
    b1, b2, b, tau, tau1, tau2 = sp.symbols("b1 b2 b tau tau1 tau2")
    if case == "single":
        th, thd = sp.symbols("theta theta_dot")
        m, a, I, g = sp.symbols("m a I g")
        T, V = (I + m * a**2) * thd**2 / 2, -m * g * a * sp.cos(th)
        D, P, q, inputs = b * thd**2 / 2, tau * thd, ["theta"], ["tau"]
        model = cl.single_pendulum(friction=True, torque=True)
    else:
        angles = case.split("-")[1]
        T, V, w2 = _double_pendulum_energies(angles)
        th1d = sp.Symbol("theta1_dot")
        D, P = b1 * th1d**2 / 2 + b2 * w2**2 / 2, tau1 * th1d + tau2 * w2
        q, inputs = ["theta1", "theta2"], ["tau1", "tau2"]
        model = cl.double_pendulum(angles=angles, friction=True, torque=True)
    hand = lagrange(T, V, q, dissipation=D, power=P, inputs=inputs)
    gen = model.eom
    assert [type(x).__name__ for x in hand.q] == [type(x).__name__ for x in gen.q]
    assert list(hand.inputs) == list(gen.inputs)
    M_h, M_g = numeric(hand.mass_matrix, model, matrix=True), numeric(gen.mass_matrix, model, matrix=True)
    F_h, F_g = numeric(hand.forcing, model), numeric(gen.forcing, model)
    for q_, qd, _, r, p in random_states(model, 21):
        assert_close(M_h(q_, p=p), M_g(q_, p=p), f"{case}: M")
        assert_close(F_h(q_, qd, r=r, p=p), F_g(q_, qd, r=r, p=p), f"{case}: forcing")
    assert is_zero_matrix(hand.actuation - gen.actuation)
    Q_h, Q_g = numeric(hand.other_forces, model), numeric(gen.other_forces, model)
    for q_, qd, _, _, p in random_states(model, 22, count=5):
        assert_close(Q_h(q_, qd, p=p), Q_g(q_, qd, p=p), f"{case}: Q")


def test_lagrange_reads_plain_symbols_and_functions_of_time_alike():
    m, L, g = sp.symbols("m L g")
    th, thd = sp.symbols("theta theta_dot")
    plain = lagrange(m * L**2 * thd**2 / 2, -m * g * L * sp.cos(th), ["theta"])
    x = dynamicsymbols("theta")
    dyn = lagrange(m * L**2 * x.diff(t) ** 2 / 2, -m * g * L * sp.cos(x), [x])
    sym = lagrange(m * L**2 * thd**2 / 2, -m * g * L * sp.cos(th), [th])
    for other in (dyn, sym):
        assert is_zero_matrix(other.mass_matrix - plain.mass_matrix)
        assert is_zero_matrix(other.forcing - plain.forcing)
    assert plain.mass_matrix == sp.Matrix([[L**2 * m]])
    assert sp.expand(plain.forcing[0] + g * L * m * sp.sin(x)) == 0
    assert plain.parameters == (L, g, m)          # sorted by name when not given


def test_lagrange_without_coordinates_is_refused():
    with pytest.raises(EOMError, match="at least one coordinate"):
        lagrange(sp.Symbol("theta_dot") ** 2, 0, [])


@pytest.mark.parametrize("bad", [3, sp.Symbol("x") + 1, None])
def test_lagrange_with_something_that_is_not_a_coordinate_is_refused(bad):
    with pytest.raises(EOMError, match="is not a coordinate"):
        lagrange(sp.Symbol("x_dot") ** 2, 0, [bad])


def test_lagrange_accepts_a_single_coordinate_name():
    th, thd = sp.symbols("theta theta_dot")
    eom = lagrange(thd**2 / 2, -sp.cos(th), "theta")
    assert eom.n == 1


def test_lagrange_refuses_energies_with_accelerations():
    thd, thdd = sp.symbols("theta_dot theta_ddot")
    with pytest.raises(EOMError, match="contains the acceleration"):
        lagrange(thd**2 / 2 + thdd**2, 0, ["theta"])


def test_lagrange_refuses_a_potential_energy_with_rates():
    th, thd = sp.symbols("theta theta_dot")
    with pytest.raises(EOMError, match="V contains coordinate rates"):
        lagrange(thd**2 / 2, -sp.cos(th) + thd**2, ["theta"])


# --- the EOM object itself ----------------------------------------------------------------------
def test_shape_mismatches_are_refused_with_the_fix():
    x, y = dynamicsymbols("x y")
    M2 = sp.eye(2)
    with pytest.raises(EOMError, match=r"mass matrix is 2x2 but there are 3 speeds u; it must be 3x3"):
        EOM(M2, [0, 0, 0], [x, y, dynamicsymbols("z")])
    with pytest.raises(EOMError, match=r"forcing vector has 3 entries but there are 2 speeds"):
        EOM(M2, [0, 0, 0], [x, y])
    with pytest.raises(EOMError, match=r"qdot has 1 entries for 2 coordinates"):
        EOM(M2, [0, 0], [x, y], qdot=[x.diff(t)])
    with pytest.raises(EOMError, match=r"mass matrix is 1x2"):
        EOM(sp.Matrix([[1, 2]]), [0, 0], [x, y])


def test_coriolis_needs_coordinate_rates_as_speeds():
    x = dynamicsymbols("x")
    w = dynamicsymbols("w")
    eom = EOM(sp.Matrix([[1]]), [-x], [x], [w], qdot=[2 * w])
    assert not eom.lagrangian and eom.udot == sp.Matrix([w.diff(t)])
    with pytest.raises(EOMError, match="needs u = q'"):
        _ = eom.coriolis
    rate_dependent = EOM(sp.Matrix([[1 + x.diff(t) ** 2]]), [0], [x])
    with pytest.raises(EOMError, match="depends on the speeds"):
        _ = rate_dependent.coriolis


def test_equations_of_a_joint_built_system_are_in_coordinate_rates():
    N = me.ReferenceFrame("N")
    ground = me.RigidBody("ground", frame=N)
    link = me.RigidBody("link", mass=sp.Symbol("m"))
    q, u = dynamicsymbols("theta u")
    joint = me.PinJoint("pin", ground, link, coordinates=q, speeds=u,
                        child_point=sp.Symbol("a") * link.frame.y, joint_axis=N.z)
    system = me.System.from_newtonian(ground)
    system.add_joints(joint)
    system.apply_uniform_gravity(-sp.Symbol("g") * N.y)
    eom = EOM.from_system(system)
    assert eom.lagrangian
    assert eom.coriolis == sp.zeros(1, 1)


def test_subs_makes_the_point_mass_model():
    model = cl.single_pendulum()
    m, a, I = model["m"], model["a"], model["I"]
    point = model.eom.subs({I: 0}, name="point mass")
    assert point.mass_matrix == sp.Matrix([[a**2 * m]])
    assert I not in point.parameters and m in point.parameters and point.name == "point mass"
    assert not point.kinetic_energy.has(I)
    assert is_zero_matrix(point.gravity - model.eom.gravity)


def test_accelerations_solve_the_equations():
    model = model_of("double-absolute-friction-torque")
    eom = model.eom
    acc = numeric(eom.accelerations(), model)
    M, F = numeric(eom.mass_matrix, model, matrix=True), numeric(eom.forcing, model)
    for q, qd, _, r, p in random_states(model, 31, count=5):
        assert_close(acc(q, qd, r=r, p=p), np.linalg.solve(M(q, p=p), F(q, qd, r=r, p=p)), "q''")


def test_equations_render_as_latex_and_text():
    eom = cl.double_pendulum().eom
    latex = eom._repr_latex_()
    assert latex.startswith("$\\displaystyle") and latex.endswith("$")
    assert "\\ddot{\\theta}_{1}" in latex and "=" in latex and "(t)" not in latex
    text = repr(eom)
    assert "2 equations" in text and "'theta1', 'theta2'" in text
