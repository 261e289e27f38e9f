"""The EOM object (course_lib.eom): its physical split, identities, Lagrange's route, bad input.

Parametrized over the catalogue's open chains (pendulum family and Furuta pendulum), every identity that the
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
from course_lib.models.catalogue import CATALOGUE
from course_lib.models.catalogue import ids as catalogue_ids

t = dynamicsymbols._t
RTOL = 1e-12
N_STATES = 20

# The registry's open chains (course_lib.models.catalogue): the split M q'' + C q' + G = B r + Q
# with Christoffel C is defined for unconstrained Lagrangian coordinates; the closed loops
# (reduced form, C refused) and the vehicle (quasi-coordinates) have their own tests.
MODELS = catalogue_ids("chain")
# models with neither friction nor a motor (whose back-emf damps): Q must vanish
CONSERVATIVE = set(catalogue_ids("chain", "conservative"))


@functools.cache
def model_of(key):
    model = CATALOGUE[key].build()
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
    Mdot = sum((M.diff(qk) * vk for qk, vk in zip(eom.q, eom.u, strict=True)), sp.zeros(*M.shape))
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


# --- constrained systems (dependent coordinates and speeds) -------------------------------------
@functools.cache
def four_bar_eom():
    from constrained_mechanisms import four_bar_system
    system, T, V = four_bar_system()
    return system, EOM.from_system(system, kinetic_energy=T, potential_energy=V, name="four-bar")


def test_four_bar_with_dependent_speeds_comes_out_as_one_degree_of_freedom():
    """SymPy's mass matrix with dependent speeds has the constraint rows (3x3, not symmetric);
    the EOM holds the reduced 1x1 equation and the augmented form separately."""
    system, eom = four_bar_eom()
    assert system.mass_matrix.shape == (3, 3)
    rng = np.random.default_rng(0)
    at = {s: rng.uniform(0.5, 1.5) for s in system.mass_matrix.free_symbols - {t}}
    at.update({x: rng.uniform(-1, 1) for x in system.q})
    M_sympy = np.array(system.mass_matrix.xreplace(at), dtype=float)
    assert not np.allclose(M_sympy, M_sympy.T)            # SymPy's: constraint rows below
    assert eom.n == len(system.u_ind) == 1 and eom.constrained and eom.lagrangian
    assert eom.mass_matrix.shape == (1, 1) and eom.forcing.shape == (1, 1)
    q1, q2, q3 = system.q
    assert list(eom.q) == [q1, q2, q3] and list(eom.q_ind) == [q1] and list(eom.q_dep) == [q2, q3]
    assert list(eom.u) == [q1.diff(t)] and list(eom.u_dep) == [q2.diff(t), q3.diff(t)]
    assert len(eom.holonomic) == 2 and "L0" in {s.name for s in eom.parameters}
    aug = eom.augmented
    assert aug.mass_matrix.shape == (3, 3) and aug.jacobian.shape == (2, 3)
    assert is_zero_matrix(aug.mass_matrix - aug.mass_matrix.T)
    assert list(aug.u) == [x.diff(t) for x in (q1, q2, q3)] and len(aug.multipliers) == 2
    with pytest.raises(EOMError, match="defined for unconstrained equations"):
        _ = eom.coriolis


def _four_bar_by_hand():
    """T and V of the four-bar in relative angles, and the loop closure, as a student writes them."""
    q = sp.symbols("q1:4")
    qd = sp.symbols("q1_dot q2_dot q3_dot")
    L0, L1, L2, L3 = sp.symbols("L0:4", positive=True)
    a, m, inertia, g = sp.symbols("a1:4"), sp.symbols("m1:4"), sp.symbols("I1:4"), sp.Symbol("g")
    th = [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
    thd = [qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]]
    e = [sp.Matrix([sp.cos(x), sp.sin(x)]) for x in th]
    de = [sp.Matrix([-sp.sin(x), sp.cos(x)]) * w for x, w in zip(th, thd, strict=True)]
    joints_v = [sp.zeros(2, 1), L1 * de[0], L1 * de[0] + L2 * de[1]]
    joints = [sp.zeros(2, 1), L1 * e[0], L1 * e[0] + L2 * e[1]]
    T = sum(m[i] * (joints_v[i] + a[i] * de[i]).dot(joints_v[i] + a[i] * de[i]) / 2
            + inertia[i] * thd[i] ** 2 / 2 for i in range(3))
    V = sum(m[i] * g * (joints[i] + a[i] * e[i])[1] for i in range(3))
    closure = joints[2] + L3 * e[2] - sp.Matrix([L0, 0])
    return T, V, list(closure)


def test_lagrange_with_a_loop_closure_matches_the_generated_four_bar():
    from course_lib.statespace import statespace
    system, gen = four_bar_eom()
    T, V, closure = _four_bar_by_hand()
    hand = lagrange(T, V, ["q1", "q2", "q3"], constraints=closure)
    assert hand.n == 1 and [str(cl.to_plain(x)) for x in hand.q_dep] == ["q2", "q3"]
    names = [s.name for s in gen.parameters]
    ss_gen = statespace(gen, stabilization=None)
    ss_hand = statespace(hand, parameters=[{s.name: s for s in hand.parameters}[n] for n in names],
                         stabilization=None)
    from constrained_mechanisms import FOUR_BAR
    rng = np.random.default_rng(5)
    f_Mg = sp.lambdify([list(cl.to_plain(gen.q)), list(gen.parameters)], cl.to_plain(gen.mass_matrix))
    f_Mh = sp.lambdify([list(cl.to_plain(hand.q)), list(hand.parameters)],
                       cl.to_plain(hand.mass_matrix))
    for _ in range(10):
        p = ss_gen.params({k: v * rng.uniform(0.8, 1.25) for k, v in FOUR_BAR.items()})
        x = ss_gen.project(0.0, np.r_[rng.uniform(-3, 3), 0.4, 1.5, rng.uniform(-2, 2, 3)], p)
        xd_g, lam_g = ss_gen.solve(0.0, x, None, p)
        xd_h, lam_h = ss_hand.solve(0.0, x, None, p)
        assert_close(xd_h, xd_g, "q', q'' of the hand four-bar")
        np.testing.assert_allclose(lam_h, lam_g, rtol=1e-10, atol=1e-10)
        byname = dict(zip(names, p, strict=True))
        ph = [byname[s.name] for s in hand.parameters]
        np.testing.assert_allclose(f_Mh(x[:3], ph), f_Mg(x[:3], p), rtol=1e-10)


def test_rolling_built_into_the_kinematics_has_no_multiplier_form():
    from constrained_mechanisms import rolling_disk_system
    eom = EOM.from_system(rolling_disk_system(embedded=True)[0])
    assert eom.n == 3 and eom.mass_matrix.shape == (3, 3) and len(eom.u_dep) == 2
    with pytest.raises(EOMError, match="the augmented form does not exist for this system"):
        _ = eom.augmented


def _two_particles(constrain="x1", dependent="u2", n_constraints=1, q_dep=()):
    x1, x2, u1, u2 = dynamicsymbols("x1 x2 u1 u2")
    m = sp.Symbol("m")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    P1 = O.locatenew("P1", x1 * N.x)
    P1.set_vel(N, u1 * N.x)
    P2 = O.locatenew("P2", x2 * N.y)
    P2.set_vel(N, u2 * N.y)
    system = me.System(N, O)
    system.add_bodies(me.Particle("p1", P1, m), me.Particle("p2", P2, m))
    coords = {"x1": x1, "x2": x2}
    system.add_coordinates(*[c for k, c in coords.items() if k not in q_dep])
    for k in q_dep:
        system.add_coordinates(coords[k], independent=False)
    speeds = {"u1": u1, "u2": u2}
    system.add_speeds(*[s for k, s in speeds.items() if k != dependent])
    if dependent:
        system.add_speeds(speeds[dependent], independent=False)
    system.add_kdes(u1 - x1.diff(t), u2 - x2.diff(t))
    rate = {"x1": u1, "x2": u2}[constrain]
    system.add_nonholonomic_constraints(*[rate - k for k in range(1, n_constraints + 1)])
    return system


def test_dependent_speeds_the_constraints_do_not_fix_are_refused():
    with pytest.raises(EOMError, match=r"cannot be solved for the dependent speeds u2.*Declare "
                                       "other speeds as dependent"):
        EOM.from_system(_two_particles(constrain="x1", dependent="u2"))
    # the right choice comes out right: u1 = 1, the free particle keeps its equation
    eom = EOM.from_system(_two_particles(constrain="x1", dependent="u1"))
    assert eom.n == 1 and list(eom.dependent_speeds) == [1]


def test_constraint_counts_that_do_not_match_are_refused_with_the_fix():
    with pytest.raises(EOMError, match=r"1 dependent speeds \(u2\) but 2 velocity constraints"):
        EOM.from_system(_two_particles(constrain="x2", n_constraints=2))
    with pytest.raises(EOMError, match=r"1 dependent coordinates \(x2\) but 0 holonomic"):
        EOM.from_system(_two_particles(constrain="x2", q_dep=("x2",)))
    with pytest.raises(EOMError, match="needs Kane's method"):
        EOM.from_system(_two_particles(constrain="x2"), method=me.LagrangesMethod)


def test_lagrange_constraints_bad_input_is_refused():
    x, y, xd, yd = sp.symbols("x y x_dot y_dot")
    T, V = (xd**2 + yd**2) / 2, y
    with pytest.raises(EOMError, match=r"dependent coordinates \['z'\] are not among"):
        lagrange(T, V, ["x", "y"], constraints=[y - x], dependent=["z"])
    with pytest.raises(EOMError, match="leave no degree of freedom"):
        lagrange(T, V, ["x", "y"], constraints=[y - x, y + x])
    with pytest.raises(EOMError, match="depends on the coordinates .* only"):
        lagrange(T, V, ["x", "y"], constraints=[yd - x])
    eom = lagrange(T, V, ["x", "y"], constraints=[y - x], dependent=["x"])
    assert [str(cl.to_plain(c)) for c in eom.q] == ["y", "x"] and eom.n == 1


def test_subs_keeps_a_rescaled_parameter_and_the_numeric_functions_work():
    model = cl.double_pendulum()
    m2 = model["m2"]
    heavy = model.eom.subs({m2: 2 * m2})
    assert m2 in heavy.parameters and heavy.parameters == model.eom.parameters
    f, f0 = cl.codegen.numeric(heavy, parameters=heavy.parameters), cl.codegen.numeric(model)
    p = model.parameter_values()
    p2 = model.parameter_values(m2=2 * model.defaults()["m2"])
    x = np.array([0.3, -0.4, 0.0, 0.0])
    np.testing.assert_allclose(f.mass_matrix(x, p), f0.mass_matrix(x, p2), rtol=1e-13)
    k = sp.Symbol("k")
    assert k in model.eom.subs({m2: k * model["m1"]}).parameters   # brought in: appended


def test_constrained_system_with_speeds_that_are_not_coordinate_rates():
    """A bead on y = x^2/2 with u_x = 2 x': reduced M = m (1 + x^2) / 4; at the bottom moving
    with x' = 1 the normal force is m g + m x'^2 (curvature 1)."""
    from course_lib.statespace import statespace
    m, g = sp.symbols("m g")
    x, y, ux, uy = dynamicsymbols("x y u_x u_y")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    P = O.locatenew("P", x * N.x + y * N.y)
    P.set_vel(N, ux / 2 * N.x + uy * N.y)
    system = me.System(N, O)
    system.add_bodies(me.Particle("bead", P, m))
    system.add_coordinates(x)
    system.add_coordinates(y, independent=False)
    system.add_speeds(ux)
    system.add_speeds(uy, independent=False)
    system.add_kdes(ux - 2 * x.diff(t), uy - y.diff(t))
    system.add_holonomic_constraints(y - x**2 / 2)
    system.add_loads((P, -m * g * N.y))
    eom = EOM.from_system(system)
    assert not eom.lagrangian and list(eom.u) == [ux]
    assert sp.simplify(eom.mass_matrix[0] - m * (1 + x**2) / 4) == 0
    assert sp.simplify(eom.qdot - sp.Matrix([ux / 2, x * ux / 2])) == sp.zeros(2, 1)
    ss = statespace(eom, defaults={"m": 1.0, "g": 9.81})
    xdot, lam = ss.solve(0.0, np.array([0.0, 0.0, 2.0, 0.0]), None, ss.params())
    np.testing.assert_allclose(xdot, [1.0, 0.0, 0.0, 1.0], atol=1e-14)
    assert lam[0] == pytest.approx(9.81 + 1.0, rel=1e-14)
