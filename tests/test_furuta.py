"""Independent verification of the Furuta pendulum (course_lib.models.furuta).

References written here, not taken from course_lib:

* a hand derivation: the angular velocities of arm and pendulum in body components and the
  centre-of-mass positions in inertial components, written out from the geometry, then T, V and
  Lagrange's equations with plain ``sympy.diff``;
* Pinocchio (pip package ``pin``): the same two-link spatial mechanism with the same full inertia
  tensors, ``crba`` / ``nonLinearEffects`` / ``aba``, the motor rotor as joint armature;
* energy conservation of the free, frictionless mechanism under ``scipy.integrate.solve_ivp``.

Random parameters carry full inertia tensors (all products of inertia non-zero) drawn from random
mass distributions, so a sign error in a product of inertia or a frame mix-up cannot hide.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from sympy.physics.mechanics import dynamicsymbols

from helpers import numeric, random_inertia, trig_identity_zero  # noqa: F401  (tests/ is on sys.path)
import course_lib as cl
from course_lib import independent
from course_lib.models.furuta import ACTUATORS, furuta_pendulum


t = dynamicsymbols._t
RTOL = 1e-12
VARIANTS = {
    "motor": dict(),
    "motor-gear": dict(gear=True),
    "torque": dict(actuator="torque"),
    "free-frictionless": dict(actuator=None, friction=False),
}


@functools.cache
def model_of(key):
    model = furuta_pendulum(**VARIANTS[key])
    _ = model.eom.mass_matrix  # form the equations once per module
    return model


def inertia_entries(i, J):
    return {f"J{i}{'xyz'[a]}{'xyz'[b]}": J[a, b]
            for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))}


def random_values(model, rng):
    values = {p.name: p.default * rng.uniform(0.5, 2.0) for p in model.parameters}
    values["g"] = 9.81
    if "n_g" in values:
        values["n_g"] = rng.uniform(2.0, 70.0)
    for i in (1, 2):
        values.update(inertia_entries(i, random_inertia(rng, values[f"m{i}"], values[f"L{i}"])))
    return values


def random_states(model, seed, count=20):
    rng = np.random.default_rng(seed)
    k = len(model.inputs)
    for _ in range(count):
        values = random_values(model, rng)
        yield (rng.uniform(-np.pi, np.pi, 2), rng.uniform(-10, 10, 2), rng.uniform(-50, 50, 2),
               rng.uniform(-10, 10, k), model.parameter_values(values), values)


def assert_close(actual, expected, what):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = float(np.max(np.abs(expected), initial=0.0))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * max(scale, 1e-9),
                               err_msg=what)


# --- the hand derivation ------------------------------------------------------------------------
def tensor(i):
    xx, yy, zz, xy, xz, yz = sp.symbols(f"J{i}xx J{i}yy J{i}zz J{i}xy J{i}xz J{i}yz")
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def lagrange_lhs(T, V, q):
    """d/dt dL/dq' - dL/dq, L = T - V, with plain sympy.diff."""
    Lag = T - V
    return sp.Matrix([Lag.diff(x.diff(t)).diff(t) - Lag.diff(x) for x in q])


@functools.cache
def _mechanism():
    """T, V and Lagrange's left-hand side of arm and pendulum, from the geometry written out.

    Arm frame A: A.z = N.z (motor axis), A.x along the arm. Pendulum frame B: A turned by theta2
    about A.x, so B.y = cos(th2) A.y + sin(th2) A.z, B.z = -sin(th2) A.y + cos(th2) A.z and
    hence A.z = sin(th2) B.y + cos(th2) B.z. The pendulum hangs along -B.z.
    """
    th1, th2 = dynamicsymbols("theta1 theta2")
    m1, m2, L1, L2, a1, a2, g = sp.symbols("m1 m2 L1 L2 a1 a2 g")
    d1, d2 = th1.diff(t), th2.diff(t)
    # angular velocities in body components
    w_arm = sp.Matrix([0, 0, d1])                                   # in A
    w_pend = sp.Matrix([d2, d1 * sp.sin(th2), d1 * sp.cos(th2)])    # in B: th2' B.x + th1' A.z
    # centre-of-mass positions in N components: A.x = (c1, s1, 0), A.y = (-s1, c1, 0)
    Ax = sp.Matrix([sp.cos(th1), sp.sin(th1), 0])
    Ay = sp.Matrix([-sp.sin(th1), sp.cos(th1), 0])
    Nz = sp.Matrix([0, 0, 1])
    down = sp.sin(th2) * Ay - sp.cos(th2) * Nz                       # -B.z in N components
    r1 = a1 * Ax
    r2 = L1 * Ax + a2 * down
    v1, v2 = r1.diff(t), r2.diff(t)
    T = (m1 * v1.dot(v1) + (w_arm.T * tensor(1) * w_arm)[0]
         + m2 * v2.dot(v2) + (w_pend.T * tensor(2) * w_pend)[0]) / 2
    V = m1 * g * r1[2] + m2 * g * r2[2]
    return dict(q=[th1, th2], T=T, V=V, lhs=lagrange_lhs(T, V, [th1, th2]), tip=L1 * Ax + L2 * down)


def hand(actuator="motor", friction=True, gear=False):
    """M, forcing, T, V of one variant: the mechanism plus rotor, friction and actuator."""
    mech = _mechanism()
    th1, th2 = q = mech["q"]
    d1, d2 = th1.diff(t), th2.diff(t)
    T, lhs = mech["T"], mech["lhs"]
    Q = sp.zeros(2, 1)
    inputs = []
    if friction:
        b1, b2 = sp.symbols("b1 b2")
        Q -= sp.Matrix([b1 * d1, b2 * d2])
    if actuator == "torque":
        tau1 = dynamicsymbols("tau1")
        Q[0] += tau1
        inputs = [tau1]
    elif actuator == "motor":
        R_m, k_t, k_m, J_m = sp.symbols("R_m k_t k_m J_m")
        n_g = sp.Symbol("n_g") if gear else 1
        V_m = dynamicsymbols("V_m")
        T_rotor = J_m * (n_g * d1) ** 2 / 2                 # rotor turning at n_g theta1'
        T += T_rotor
        lhs = lhs + lagrange_lhs(T_rotor, 0, q)
        Q[0] += n_g * k_t * (V_m - k_m * n_g * d1) / R_m    # armature current times k_t, geared
        inputs = [V_m]
    E = lhs - Q
    qdd = [th1.diff(t, 2), th2.diff(t, 2)]
    return dict(M=E.jacobian(qdd), forcing=-E.xreplace({a: 0 for a in qdd}), T=T, V=mech["V"],
                Q=Q, inputs=inputs, tip=mech["tip"])


@pytest.mark.parametrize("key", VARIANTS)
def test_mass_matrix_equals_the_hand_derivation(key):
    model = model_of(key)
    ref = hand(**model.options)
    M = model.eom.mass_matrix
    for idx in np.ndindex(2, 2):
        assert trig_identity_zero(M[idx] - ref["M"][idx]), \
            f"{model.name}: M{list(idx)} = {M[idx]}, hand: {ref['M'][idx]}"
    # the arm's own products of inertia and transverse moments cannot enter: it turns about z only
    for name in ("J1xx", "J1yy", "J1xy", "J1xz", "J1yz"):
        assert not M.has(model[name])
    M_f, M_h = numeric(M, model, matrix=True), numeric(ref["M"], model, matrix=True)
    for q, _, _, _, p, _ in random_states(model, 1):
        assert_close(M_f(q, p=p), M_h(q, p=p), f"{model.name}: M at q={q}")


@pytest.mark.parametrize("key", VARIANTS)
def test_forcing_and_energies_equal_the_hand_derivation(key):
    model = model_of(key)
    ref = hand(**model.options)
    eom = model.eom
    assert list(eom.inputs) == ref["inputs"]
    assert trig_identity_zero(eom.kinetic_energy - ref["T"]), f"{model.name}: T"
    assert trig_identity_zero(eom.potential_energy - ref["V"]), f"{model.name}: V"
    for i in range(2):
        assert trig_identity_zero(eom.forcing[i] - ref["forcing"][i]), f"{model.name}: forcing[{i}]"
    F_f, F_h = numeric(eom.forcing, model), numeric(ref["forcing"], model)
    for q, qd, _, r, p, _ in random_states(model, 2):
        assert_close(F_f(q, qd, r=r, p=p), F_h(q, qd, r=r, p=p), f"{model.name}: forcing at q={q}")


# --- Pinocchio (the model rebuilt from the same values: course_lib.independent) ----------------
@pytest.mark.parametrize("key", VARIANTS)
def test_furuta_agrees_with_pinocchio(key, pin):
    model = model_of(key)
    eom = model.eom
    M_f = numeric(eom.mass_matrix, model, matrix=True)
    Cqd_G = numeric(eom.coriolis * eom.u + eom.gravity, model)
    F_f = numeric(eom.forcing, model)
    for q, qd, _, r, p, values in random_states(model, 3):
        pm = independent.furuta_model(model, values)
        data = pm.createData()
        Mp = pin.crba(pm, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        nle = pin.nonLinearEffects(pm, data, q, qd)
        tau = independent.joint_torques(model, values, qd, r)
        assert_close(M_f(q, p=p), Mp, f"{model.name}: M vs crba at q={q}")
        assert_close(Cqd_G(q, qd, p=p), nle, f"{model.name}: C q' + G vs nonLinearEffects at q={q}")
        assert_close(F_f(q, qd, r=r, p=p), tau - nle, f"{model.name}: forcing at q={q}, q'={qd}")
        qdd = np.linalg.solve(M_f(q, p=p), F_f(q, qd, r=r, p=p))
        assert_close(qdd, pin.aba(pm, data, q, qd, tau), f"{model.name}: q'' vs aba at q={q}")


# --- simulation: energy -------------------------------------------------------------------------
def _rhs_and_energy(model, p, r=None):
    eom = model.eom
    M_f, F_f = numeric(eom.mass_matrix, model, matrix=True), numeric(eom.forcing, model)
    E_f = numeric(eom.kinetic_energy + eom.potential_energy, model)

    def rhs(_t, x):
        q, qd = x[:2], x[2:]
        return np.concatenate([qd, np.linalg.solve(M_f(q, p=p), F_f(q, qd, r=r, p=p))])
    return rhs, (lambda x: float(E_f(x[:2], x[2:], p=p)))


def test_energy_is_conserved_without_friction_and_motor():
    model = model_of("free-frictionless")
    values = random_values(model, np.random.default_rng(5))
    p = model.parameter_values(values)
    rhs, energy = _rhs_and_energy(model, p)
    x0 = np.array([0.3, 2.6, 4.0, -1.0])       # a large swing near upright, arm spinning
    sol = solve_ivp(rhs, (0.0, 5.0), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False)
    assert sol.success, sol.message
    E = np.array([energy(x) for x in sol.y.T])
    scale = values["m2"] * values["g"] * values["a2"] + abs(E[0])
    assert np.max(np.abs(E - E[0])) / scale < 1e-8, f"energy drift {np.max(np.abs(E - E[0])) / scale:.2e}"
    # the motion is not trivial: the pendulum swung through a large angle, the arm turned
    assert np.ptp(sol.y[1]) > 1.0 and np.ptp(sol.y[0]) > 1.0


def test_short_circuited_motor_and_friction_only_take_energy_out():
    model = model_of("motor")
    p = model.parameter_values()
    rhs, energy = _rhs_and_energy(model, p, r=np.zeros(1))   # V_m = 0: the motor brakes
    sol = solve_ivp(rhs, (0.0, 2.0), np.array([0.0, 2.0, 5.0, 0.0]), method="DOP853",
                    rtol=1e-10, atol=1e-12, t_eval=np.linspace(0, 2, 201))
    assert sol.success, sol.message
    E = np.array([energy(x) for x in sol.y.T])
    assert np.all(np.diff(E) <= 1e-10 * np.abs(E).max()), "energy increased without input"
    assert E[-1] < E[0] - 0.05 * (E[0] - E.min() + abs(E[0]))


# --- equilibria, motor, outputs, points ---------------------------------------------------------
def test_hanging_and_upright_are_equilibria_upright_unstable():
    model = model_of("free-frictionless")
    eom = model.eom
    th2 = eom.q[1]
    assert eom.gravity == sp.Matrix([0, model["a2"] * model["g"] * model["m2"] * sp.sin(th2)])
    F = numeric(eom.forcing, model)
    K = numeric(eom.gravity.jacobian(eom.q), model, matrix=True)
    M = numeric(eom.mass_matrix, model, matrix=True)
    p = model.parameter_values()
    weight = model.defaults()["m2"] * model.defaults()["g"] * model.defaults()["a2"]
    for arm in (0.0, 1.3):
        for down, sign in ((0.0, 1), (np.pi, -1)):
            q = np.array([arm, down])
            assert np.all(np.abs(F(q, p=p)) < 1e-12 * weight), f"not at rest at q = {q}"
            assert K(q, p=p)[1, 1] == pytest.approx(sign * weight)
    # linearized about upright: a real positive eigenvalue (the pendulum falls)
    q_up = np.array([0.0, np.pi])
    lam = np.linalg.eigvals(np.linalg.solve(M(q_up, p=p), -K(q_up, p=p)))
    assert lam.real.max() > 1.0
    # about hanging: pure oscillation, the omega^2 of the pendulum on a free arm
    lam_down = np.linalg.eigvals(np.linalg.solve(M(np.zeros(2), p=p), -K(np.zeros(2), p=p)))
    assert lam_down.real.max() < 1e-12


def test_motor_enters_as_input_gain_and_back_emf_damping():
    model = model_of("motor-gear")
    eom = model.eom
    th1 = eom.q[0]
    R_m, k_t, k_m, n_g, b1, b2 = (model[k] for k in ("R_m", "k_t", "k_m", "n_g", "b1", "b2"))
    assert sp.simplify(eom.actuation - sp.Matrix([n_g * k_t / R_m, 0])) == sp.zeros(2, 1)
    damping = sp.Matrix([-(b1 + n_g**2 * k_t * k_m / R_m) * th1.diff(t), -b2 * eom.q[1].diff(t)])
    assert all(trig_identity_zero(e) for e in eom.other_forces - damping), eom.other_forces
    assert sp.simplify(eom.mass_matrix[0, 0] - model_of("torque").eom.mass_matrix[0, 0]
                       - n_g**2 * model["J_m"]) == 0
    V_m = model.inputs[0]
    i_m = (V_m - k_m * n_g * th1.diff(t)) / R_m
    assert sp.simplify(model.outputs["i_m"] - i_m) == 0
    assert sp.simplify(model.outputs["tau_m"] - k_t * i_m) == 0
    stall = numeric(model.outputs["i_m"], model)(np.zeros(2), r=[6.0], p=model.parameter_values())
    assert stall == pytest.approx(6.0 / 8.4)


def test_points_follow_the_geometry():
    model = model_of("motor")
    ref = hand()["tip"]
    tip = model.points["tip"]
    assert len(tip) == 3 and model.points["O"] == (0, 0, 0)
    assert all(trig_identity_zero(tip[i] - ref[i]) for i in range(3))
    th1, th2 = model.q
    L1, L2 = model["L1"], model["L2"]
    P = model.points["P"]
    assert sp.simplify(P[0] ** 2 + P[1] ** 2 - L1**2) == 0 and P[2] == 0
    upright = [e.subs(th2, sp.pi) for e in tip]
    assert upright[2] == L2 and sp.simplify(upright[0] - L1 * sp.cos(th1)) == 0


# --- catalogue entry: parameters, options, bad input --------------------------------------------
def test_defaults_are_the_qube_servo_2_hardware():
    d = model_of("motor").defaults()
    hardware = dict(m1=0.095, L1=0.085, m2=0.024, L2=0.129, R_m=8.4, k_t=0.042, k_m=0.042,
                    b1=0.0015, b2=0.0005, g=9.81)
    assert {k: d[k] for k in hardware} == pytest.approx(hardware)
    assert d["a1"] == pytest.approx(0.085 / 2) and d["a2"] == pytest.approx(0.129 / 2)
    assert d["J2xx"] == pytest.approx(0.024 * 0.129**2 / 12) == d["J2yy"]
    assert d["J1zz"] == pytest.approx(0.095 * 0.085**2 / 12)
    assert all(d[f"J{i}{ab}"] == 0 for i in (1, 2) for ab in ("xy", "xz", "yz"))
    for p in model_of("motor-gear").parameters:
        assert p.description and p.unit and np.isfinite(p.default) and p.default >= 0, p


@pytest.mark.parametrize("key", VARIANTS)
def test_catalogue_entry_is_complete(key):
    model = model_of(key)
    opts = {"actuator": "motor", "friction": True, "gear": False, **VARIANTS[key]}
    assert model.options == opts and model.builder is furuta_pendulum
    assert [type(q).__name__ for q in model.q] == ["theta1", "theta2"] and model.n_dof == 2
    assert [type(r).__name__ for r in model.inputs] == {"motor": ["V_m"], "torque": ["tau1"],
                                                       None: []}[opts["actuator"]]
    assert [l.mass.name for l in model.links] == ["m1", "m2"]
    for link in model.links:   # the full central inertia matrix, in the link's own frame
        assert link.inertia == tensor(link.index)
    assert model.gravity.name == "g" and model.parameter_names[-1] == "g"
    assert model.eom.free_symbols <= set(model.symbols.values())
    assert list(model.eom.parameters) == [p.symbol for p in model.parameters]
    assert model.variant(actuator=None, friction=False, gear=False).inputs == ()


def test_unknown_actuator_is_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"actuator must be one of \['motor', 'torque', None\], "
                                         r"got 'servo'"):
        furuta_pendulum(actuator="servo")
    assert set(ACTUATORS) == {"motor", "torque", None}


def test_gear_without_motor_is_refused():
    with pytest.raises(ValueError, match="gear=True needs actuator='motor'"):
        furuta_pendulum(actuator="torque", gear=True)


def test_unknown_option_is_refused():
    with pytest.raises(TypeError):
        furuta_pendulum(motor_inductance=True)


def test_unknown_parameter_name_says_did_you_mean():
    with pytest.raises(KeyError, match="Did you mean 'J2xx'"):
        model_of("motor").parameter_values(j2xx=1e-6)
    with pytest.raises(KeyError, match="Did you mean 'R_m'"):
        model_of("motor").parameter_values(Rm=8.0)


# --- Cazzolato & Prime (2011) --------------------------------------------------------------------
def cazzolato_prime(th, dth, tau, v):
    """Cazzolato & Prime, "On the Dynamics of the Furuta Pendulum" (J. Control Sci. Eng., 2011),
    the general equations (principal axes of both links along the link frames, viscous damping),
    written from the paper's form with its symbols: ``M(theta) theta'' + h = tau``.

    Their frames, mapped to ours: theta1 and theta2 are ours (theta2 = 0 hanging, positive
    towards the pivot's motion); their pendulum frame has x along the pendulum and z along the
    pivot axis, so their J2xx, J2yy, J2zz are our J2zz, J2yy, J2xx; their l1, l2 (centre-of-mass
    distances) are our a1, a2; the arm's J1zz is about the vertical in both.
    """
    th2 = th[1]
    d1, d2 = dth
    J1zz, J2xx, J2yy, J2zz = v["J1zz"], v["J2zz"], v["J2yy"], v["J2xx"]    # theirs <- ours
    m1, m2, l1, l2, L1, g = v["m1"], v["m2"], v["a1"], v["a2"], v["L1"], v["g"]
    s, c, s2 = np.sin(th2), np.cos(th2), np.sin(2 * th2)
    k = m2 * l2**2 + J2yy - J2xx
    M = np.array([[J1zz + m1 * l1**2 + m2 * L1**2 + (m2 * l2**2 + J2yy) * s**2 + J2xx * c**2,
                   m2 * L1 * l2 * c],
                  [m2 * L1 * l2 * c, m2 * l2**2 + J2zz]])
    h = np.array([-m2 * L1 * l2 * s * d2**2 + d1 * d2 * s2 * k + v["b1"] * d1,
                  -0.5 * d1**2 * s2 * k + v["b2"] * d2 + g * m2 * l2 * s])
    return M, np.asarray(tau, float) - h


def test_equations_equal_cazzolato_and_prime_at_random_states():
    from course_lib.codegen import numeric as generated
    model = furuta_pendulum(actuator="torque")
    f = generated(model)
    rng = np.random.default_rng(2011)
    for _ in range(25):
        values = random_values(model, rng)
        for i in (1, 2):     # their general form: principal axes along the link frames
            for ab in ("xy", "xz", "yz"):
                values[f"J{i}{ab}"] = 0.0
        p = model.parameter_values(values)
        th, dth, tau1 = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-10, 10, 2), rng.uniform(-1, 1)
        x = np.concatenate([th, dth])
        M_ref, F_ref = cazzolato_prime(th, dth, [tau1, 0.0], values)
        assert_close(f.mass_matrix(x, p), M_ref, "mass matrix vs Cazzolato & Prime")
        assert_close(f.forcing(0.0, x, [tau1], p), F_ref, "forcing vs Cazzolato & Prime")


# --- options: inductance and the arm inertia convention -------------------------------------------
def upright_unstable_pole(model, values):
    """sqrt(k M00 / det M) of the frictionless torque-driven mechanism upright, by hand."""
    v = values
    M00 = v["J1zz"] + v["m1"] * v["a1"] ** 2 + v["m2"] * v["L1"] ** 2 + v["J2zz"]
    M11 = v["J2xx"] + v["m2"] * v["a2"] ** 2
    M01 = v["m2"] * v["L1"] * v["a2"]
    k = v["m2"] * v["g"] * v["a2"]
    return np.sqrt(k * M00 / (M00 * M11 - M01**2))


def test_arm_inertia_convention_moves_the_unstable_pole():
    from course_lib.linear import linearize
    poles = {}
    for conv in ("rod", "centred"):
        model = furuta_pendulum(actuator="torque", friction=False, arm_inertia=conv)
        values = {p.name: p.default for p in model.parameters}
        about_axis = values["J1zz"] + values["m1"] * values["a1"] ** 2
        assert about_axis == pytest.approx(0.095 * 0.085**2 / (3 if conv == "rod" else 12))
        lam = linearize(model, {"theta2": sp.pi}).eigenvalues()[-1].real
        assert lam == pytest.approx(upright_unstable_pole(model, values), rel=1e-12)
        poles[conv] = lam
    # The lighter (centred) arm recoils more, so the pendulum falls faster: 16.2 vs 13.0 1/s
    # for the bare mechanism (with the motor's back-emf damping: 10.5 vs 9.9 1/s).
    assert poles["centred"] == pytest.approx(1.245 * poles["rod"], rel=1e-3)
    assert model.options["arm_inertia"] == "centred"
    assert "arm_inertia" not in furuta_pendulum().options      # defaults keep the old spec


def test_inductance_model_is_current_driven_with_the_electrical_equation_declared():
    model = furuta_pendulum(inductance=True)
    assert [type(r).__name__ for r in model.inputs] == ["i_m"]
    assert "L_m" in model.parameter_names and model.options["inductance"] is True
    elec = model.derived["electrical"]
    L_m, R_m, k_m = sp.symbols("L_m R_m k_m")
    th1 = dynamicsymbols("theta1")
    assert sp.simplify(elec["rate"] - (elec["input"] - R_m * elec["state"]
                                       - k_m * th1.diff(t)) / L_m) == 0
    # Mechanics: the torque k_t i_m on the rotor, no back-emf (that is in the current's state).
    assert model.eom.actuation.T == sp.Matrix([[sp.Symbol("k_t"), 0]])


@pytest.mark.parametrize("kw, match", [
    (dict(actuator="torque", inductance=True), "inductance=True needs actuator='motor'"),
    (dict(arm_inertia="end"), "arm_inertia must be one of"),
])
def test_bad_options_are_refused_with_a_reason(kw, match):
    with pytest.raises(ValueError, match=match):
        furuta_pendulum(**kw)


def test_the_independent_engine_refuses_what_it_does_not_rebuild():
    with pytest.raises(independent.IndependentEngineError, match="rebuilds the Furuta pendulum"):
        independent.furuta_model(cl.single_pendulum())
    with pytest.raises(independent.IndependentEngineError, match="inductance=False"):
        independent.furuta_rhs(furuta_pendulum(inductance=True))
