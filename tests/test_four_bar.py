"""The four-bar model (course_lib.models.four_bar) and its dynamics (course_lib.four_bar_dynamics).

Every reference is derived here, independently of the library:

* Lagrange's equations of the open tree (the loop cut at B) from T and V written out from the
  geometry, and the loop closure with its Jacobian, compared exactly (trig identities reduced);
* Pinocchio (``crba``, ``nonLinearEffects``) for the open tree's mass matrix and forcing;
* Newton-Euler of each link (force and moment balance, all four pin forces and the three
  accelerations as unknowns, an 11 x 11 linear system) for the multipliers and pin forces;
* virtual work for the static holding torque (velocity coefficients from a 2 x 2 solve here);
* the nonlinear simulation itself for the small-oscillation period and for the inverse
  dynamics (the torque fed back must reproduce the prescribed crank motion);
* the energy balance.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import cumulative_simpson

import course_lib as cl
from course_lib import four_bar_dynamics as fbd
from course_lib.kinematics import four_bar as kin
from helpers import trig_identity_zero  # tests/ is on sys.path


GRAVITY = 9.81


@functools.cache
def model(**options):
    return cl.four_bar(**options)


@functools.cache
def dynamics(stabilization="baumgarte", **options):
    return fbd.numeric(model(**options), stabilization=stabilization)


def random_parameters(dyn, rng):
    """Defaults scaled by factors in [0.7, 1.4] (lengths less, so the linkage stays a crank-rocker)."""
    values = {}
    for p in dyn.model.parameters:
        if p.name == "g":
            continue
        spread = (0.95, 1.05) if p.name.startswith("L") else (0.7, 1.4)
        values[p.name] = p.default * rng.uniform(*spread) if p.default else rng.uniform(-0.02, 0.02)
    return dyn.params(values)


# --- the model against a hand derivation ---------------------------------------------------------
def _hand_open_tree():
    """T, V of the three links written from the geometry (absolute angles, plain symbols)."""
    th = sp.symbols("theta1:4")
    w = sp.symbols("theta1_dot theta2_dot theta3_dot")
    L0, L1, L2, L3, g = sp.symbols("L0 L1 L2 L3 g")
    m = sp.symbols("m1:4")
    a = sp.symbols("a1:4")
    h = sp.symbols("h1:4")
    I = sp.symbols("I1:4")
    e = lambda ang: sp.Matrix([sp.cos(ang), sp.sin(ang)])
    n = lambda ang: sp.Matrix([-sp.sin(ang), sp.cos(ang)])
    A = L1 * e(th[0])
    G = [a[0] * e(th[0]) + h[0] * n(th[0]), A + a[1] * e(th[1]) + h[1] * n(th[1]),
         sp.Matrix([L0, 0]) + a[2] * e(th[2]) + h[2] * n(th[2])]
    vel = lambda r: sum((r.diff(q) * qd for q, qd in zip(th, w, strict=True)), sp.zeros(2, 1))
    T = sum(m[i] * vel(G[i]).dot(vel(G[i])) / 2 + I[i] * w[i] ** 2 / 2 for i in range(3))
    V = sum(m[i] * g * G[i][1] for i in range(3))
    B_coupler = A + L2 * e(th[1])
    B_rocker = sp.Matrix([L0, 0]) + L3 * e(th[2])
    return T, V, th, list(B_coupler - B_rocker)


def test_augmented_form_equals_hand_lagrange():
    T, V, th, phi = _hand_open_tree()
    hand = cl.lagrange(T, V, [str(q) for q in th])
    aug = model().eom.augmented
    for i in range(3):
        for j in range(3):
            assert trig_identity_zero(aug.mass_matrix[i, j] - hand.mass_matrix[i, j]), (i, j)
        forcing = aug.forcing[i].xreplace({model().inputs[0]: 0})
        assert trig_identity_zero(forcing - hand.forcing[i]), i
    hand_J = sp.Matrix(phi).jacobian(th)
    plain_J = cl.to_plain(aug.jacobian)
    assert (plain_J - hand_J).applyfunc(sp.expand) == sp.zeros(2, 3)
    assert (cl.to_plain(sp.Matrix(model().system.holonomic_constraints)) - sp.Matrix(phi)
            ).applyfunc(sp.expand) == sp.zeros(2, 1)


def test_energies_equal_the_hand_derivation():
    T, V, th, _ = _hand_open_tree()
    assert trig_identity_zero(cl.to_plain(model().kinetic_energy) - T)
    assert trig_identity_zero(cl.to_plain(model().potential_energy) - V)
    flat = model(gravity="normal")
    assert flat.potential_energy == 0
    assert trig_identity_zero(cl.to_plain(flat.kinetic_energy) - T)


def test_model_points_are_those_of_the_kinematics():
    """Two definitions of the layout (model and kinematics module) must agree."""
    dyn = dynamics()
    rng = np.random.default_rng(4)
    names = ["theta1", "theta2", "theta3"] + dyn.parameter_names
    pts = model().points
    f = {k: sp.lambdify([sp.Symbol(n) for n in names], cl.to_plain(sp.Matrix(v)), "numpy")
         for k, v in pts.items()}
    for _ in range(5):
        p = random_parameters(dyn, rng)
        geo = dyn.geometry(p)
        pos = kin.position(geo, rng.uniform(-np.pi, np.pi), branch="crossed")
        got = {k: np.asarray(fun(*pos.angles, *p), dtype=float).ravel() for k, fun in f.items()}
        np.testing.assert_allclose(got["A"], pos.A, atol=1e-14)
        np.testing.assert_allclose(got["B"], pos.B, atol=1e-14)
        np.testing.assert_allclose(got["P"], pos.P, atol=1e-14)
        np.testing.assert_allclose(got["O4"], [geo.ground, 0.0], atol=1e-14)


def test_crank_torque_and_friction_enter_the_crank_row_and_the_joints():
    fric = model(friction=True).eom.augmented
    tau = model(friction=True).inputs[0]
    assert fric.forcing.jacobian([tau]) == sp.Matrix([1, 0, 0])
    rates = sp.Matrix(fric.u)
    b1, b2, b3, b4 = sp.symbols("b1:5")
    w1, w2, w3 = rates
    # Rayleigh: D = (b1 w1^2 + b2 (w2-w1)^2 + b3 (w3-w2)^2 + b4 w3^2) / 2, Q = -dD/dw
    D = (b1 * w1 ** 2 + b2 * (w2 - w1) ** 2 + b3 * (w3 - w2) ** 2 + b4 * w3 ** 2) / 2
    Q = -sp.Matrix([D]).jacobian(rates).T
    plain = model().eom.augmented.forcing
    extra = (fric.forcing - plain).applyfunc(sp.expand)
    assert (extra - Q).applyfunc(sp.expand) == sp.zeros(3, 1)


def test_model_nouns_and_defaults():
    m = model()
    assert [str(cl.to_plain(q)) for q in m.q] == ["theta1", "theta2", "theta3"]
    assert m.n_dof == 1 and m.eom.mass_matrix.shape == (1, 1)
    assert set(m.points) == {"O", "A", "B", "O4", "P"}
    assert {"lambda_x", "F_O_x", "F_A_y", "F_B_x", "F_O4_y", "phi_x"} <= set(m.outputs)
    assert all(p.unit and p.description for p in m.parameters)
    geo = dynamics().geometry()
    assert geo.grashof.kind == "crank-rocker"
    mu = kin.position(geo, np.linspace(-np.pi, np.pi, 361), branch="open").transmission_angle
    assert np.degrees(mu.min()) > 40 and np.degrees(mu.max()) < 140   # a usable linkage
    np.testing.assert_allclose(kin.transmission_range(geo), [mu.min(), mu.max()], atol=1e-12)
    assert cl.models.four_bar is cl.four_bar and "four_bar" in cl.models.__all__


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="gravity must be one of \\('in-plane', 'normal'\\)"):
        cl.four_bar(gravity="down")
    with pytest.raises(TypeError, match="expected a model built by course_lib.four_bar"):
        fbd.numeric(cl.single_pendulum())
    with pytest.raises(ValueError, match="stabilization must be one of"):
        fbd.FourBarDynamics(model(), stabilization="none")


def _pinocchio_open_tree(pin, v):
    """The four-bar with its loop cut at B in Pinocchio: crank and coupler in series from O
    (joint angles theta1 and theta2 - theta1), the rocker on its own joint at O4."""
    pm = pin.Model()
    pm.gravity.linear = np.array([0.0, -v["g"], 0.0])
    place = lambda x: pin.SE3(np.eye(3), np.array([x, 0.0, 0.0]))
    parents = [(0, place(0.0)), (1, place(v["L1"])), (0, place(v["L0"]))]
    for i, (parent, placement) in enumerate(parents, start=1):
        joint = pm.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        inertia = np.diag([v[f"I{i}"]] * 3)          # only Izz matters in the plane
        pm.appendBodyToJoint(joint, pin.Inertia(v[f"m{i}"], np.array([v[f"a{i}"], v[f"h{i}"], 0.0]),
                                                inertia), pin.SE3.Identity())
    return pm


def test_open_tree_agrees_with_pinocchio(pin):
    dyn = dynamics()
    D = np.array([[1.0, 0, 0], [-1, 1, 0], [0, 0, 1]])     # joint angles from absolute angles
    rng = np.random.default_rng(21)
    for _ in range(10):
        p = random_parameters(dyn, rng)
        v = dict(zip(dyn.parameter_names, p, strict=True))
        pm = _pinocchio_open_tree(pin, v)
        data = pm.createData()
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.uniform(-5, 5, 3)])  # any state
        tau = rng.uniform(-1, 1)
        qj, vj = D @ x[:3], D @ x[3:]
        Mj = pin.crba(pm, data, qj)
        Mj = np.triu(Mj) + np.triu(Mj, 1).T
        nle = pin.nonLinearEffects(pm, data, qj, vj)
        np.testing.assert_allclose(dyn.mass_matrix(x, p), D.T @ Mj @ D, rtol=1e-12, atol=1e-14)
        forcing = dyn._tree.forcing(0.0, x, [tau], p)
        np.testing.assert_allclose(forcing, D.T @ (np.array([tau, 0, 0]) - nle), rtol=1e-11,
                                   atol=1e-12)


# --- the closed loop in Pinocchio (course_lib.independent: constraintDynamics) --------------------
@pytest.mark.parametrize("options", [{}, {"friction": True}, {"gravity": "normal"}],
                         ids=["gravity", "friction", "flat"])
def test_constrained_accelerations_agree_with_pinocchio(pin, options):
    """Our saddle-point solve against Pinocchio's constrained dynamics of the same values, at
    random states on the loop (both branches), random parameters, torques and rates."""
    from course_lib import independent
    dyn = dynamics(None, **options)
    rng = np.random.default_rng(5)
    for k in range(8):
        p = random_parameters(dyn, rng)
        values = dict(zip(dyn.parameter_names, p, strict=True))
        x = dyn.initial_state(rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8),
                              branch=("open", "crossed")[k % 2], p=p)
        tau = rng.uniform(-0.2, 0.2)
        theirs = independent.four_bar_rhs(dyn.model, values, controller=lambda t, x, tau=tau: [tau])(0.0, x)
        ours = dyn.rhs(0.0, x, [tau], p)
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9 * np.abs(ours).max())
        assert np.abs(theirs[3:]).max() > 0.1           # a state that accelerates, not rest
        # the two engines' energies, each from its own kinematics
        assert independent.four_bar_energy(dyn.model, values)(x) == pytest.approx(
            sum(dyn.energy(x, p)), rel=1e-12)


def test_free_swing_agrees_with_pinocchio_and_conserves_energy(pin):
    """A whole trajectory: the free swing of the undriven loop, integrated through both engines;
    Pinocchio's own energy of its run stays constant (no friction, no torque)."""
    from course_lib import independent
    dyn = dynamics()
    x0 = dyn.initial_state(0.3, 4.0, branch="open")
    times = np.linspace(0.0, 2.0, 201)
    ours = fbd.simulate(dyn, x0, (0.0, 2.0), t_eval=times, rtol=1e-10, atol=1e-12, outputs=False)
    theirs = cl.simulate(independent.four_bar_rhs(dyn.model), x0, (0.0, 2.0), t_eval=times,
                         rtol=1e-10, atol=1e-12)
    assert np.ptp(ours.x[:, 0]) > 2.0                   # the crank turns a long way
    np.testing.assert_allclose(theirs.x, ours.x, atol=1e-6)
    energy = [independent.four_bar_energy(dyn.model)(x) for x in theirs.x]
    assert np.ptp(energy) < 1e-8 * np.abs(energy).max()
    gap = kin.loop_closure(dyn.geometry(), theirs.x[:, :3])
    assert np.abs(gap).max() < 1e-8                     # Pinocchio holds the loop (no Baumgarte)


def test_pinocchio_four_bar_refuses_other_models_and_unknown_values():
    from course_lib import independent
    with pytest.raises(independent.IndependentEngineError, match=r"rebuilds the four-bar"):
        independent.four_bar_model(cl.single_pendulum())
    with pytest.raises(independent.IndependentEngineError, match=r"no parameters \['L9'\]"):
        independent.four_bar_rhs(model(), {"L9": 0.1})
    with pytest.raises(independent.IndependentEngineError, match="rebuilds the Furuta"):
        independent.furuta_rhs(model())


# --- Newton-Euler of each link -------------------------------------------------------------------
def _newton_euler(x, tau, p, names, friction):
    """Accelerations and pin forces of the four-bar from the three links' Newton-Euler equations.

    Unknowns: theta1'', theta2'', theta3'', F_O, F_A, F_B, F_O4 (forces of ground on crank, crank
    on coupler, coupler on rocker, ground on rocker). Equations: force and moment (about the
    centre of mass) of each link, and the loop closure differentiated twice.
    """
    v = dict(zip(names, p, strict=True))
    th, w = x[:3], x[3:]
    e = lambda a: np.array([np.cos(a), np.sin(a)])
    n = lambda a: np.array([-np.sin(a), np.cos(a)])
    A = v["L1"] * e(th[0])
    B = A + v["L2"] * e(th[1])
    O4 = np.array([v["L0"], 0.0])
    base = [np.zeros(2), A, O4]
    rel = [v[f"a{i}"] * e(th[i - 1]) + v[f"h{i}"] * n(th[i - 1]) for i in (1, 2, 3)]
    G = [base[i] + rel[i] for i in range(3)]
    # a_G = sum_k (d a_G / d theta_k'') theta_k'' + centripetal part; k x r = (-r_y, r_x)
    acc_lin = np.zeros((3, 2, 3))
    acc_0 = np.zeros((3, 2))
    acc_lin[0][:, 0] = np.array([-rel[0][1], rel[0][0]])
    acc_0[0] = -w[0] ** 2 * rel[0]
    rA = A
    acc_lin[1][:, 0] = np.array([-rA[1], rA[0]])
    acc_lin[1][:, 1] = np.array([-rel[1][1], rel[1][0]])
    acc_0[1] = -w[0] ** 2 * rA - w[1] ** 2 * rel[1]
    acc_lin[2][:, 2] = np.array([-rel[2][1], rel[2][0]])
    acc_0[2] = -w[2] ** 2 * rel[2]
    b = [v.get(f"b{j}", 0.0) if friction else 0.0 for j in (1, 2, 3, 4)]
    torque = [tau - b[0] * w[0] + b[1] * (w[1] - w[0]),
              -b[1] * (w[1] - w[0]) + b[2] * (w[2] - w[1]),
              -b[2] * (w[2] - w[1]) - b[3] * w[2]]
    # forces acting on each link: (point, sign, index of the force among F_O, F_A, F_B, F_O4)
    acting = [[(np.zeros(2), 1, 0), (A, -1, 1)], [(A, 1, 1), (B, -1, 2)], [(B, 1, 2), (O4, 1, 3)]]
    K, rhs = np.zeros((11, 11)), np.zeros(11)
    grav = np.array([0.0, -v["g"]])
    for i in range(3):
        m, I = v[f"m{i + 1}"], v[f"I{i + 1}"]
        rows = slice(3 * i, 3 * i + 2)
        K[rows, :3] = m * acc_lin[i]
        rhs[rows] = m * grav - m * acc_0[i]
        K[3 * i + 2, i] = I
        rhs[3 * i + 2] = torque[i]
        for point, sign, k in acting[i]:
            cols = slice(3 + 2 * k, 5 + 2 * k)
            K[rows, cols] -= sign * np.eye(2)
            arm = point - G[i]
            K[3 * i + 2, cols] -= sign * np.array([-arm[1], arm[0]])   # moment of the force
    # loop closure twice differentiated: L1 e1'' + L2 e2'' - L3 e3'' = 0
    L = [v["L1"], v["L2"], -v["L3"]]
    for k in range(3):
        K[9:11, k] = L[k] * n(th[k])
        rhs[9:11] += L[k] * w[k] ** 2 * e(th[k])
    sol = np.linalg.solve(K, rhs)
    return sol[:3], sol[3:].reshape(4, 2)


@pytest.mark.parametrize("friction", [False, True])
def test_pin_forces_equal_newton_euler_of_each_link(friction):
    dyn = dynamics(friction=friction)
    rng = np.random.default_rng(11)
    names = dyn.parameter_names
    for _ in range(20):
        p = random_parameters(dyn, rng)
        branch = rng.choice(["open", "crossed"])
        x = dyn.initial_state(rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8), branch=branch, p=p)
        tau = rng.uniform(-0.5, 0.5)
        qdd_ne, forces = _newton_euler(x, tau, p, names, friction)
        qdd, lam = dyn.accelerations(0.0, x, [tau], p)
        out = dyn.outputs(0.0, x, [tau], p)
        scale = max(1.0, np.abs(forces).max())
        np.testing.assert_allclose(qdd, qdd_ne, rtol=1e-9, atol=1e-9 * max(1, np.abs(qdd_ne).max()))
        for k, joint in enumerate(("O", "A", "B", "O4")):
            got = [out[f"F_{joint}_x"], out[f"F_{joint}_y"]]
            np.testing.assert_allclose(got, forces[k], rtol=1e-9, atol=1e-9 * scale,
                                       err_msg=f"pin force at {joint}")
        # the multipliers are the force of the rocker on the coupler at B, both routes
        np.testing.assert_allclose(lam, -forces[2], rtol=1e-9, atol=1e-9 * scale)
        np.testing.assert_allclose([out["lambda_x"], out["lambda_y"]], -forces[2], rtol=1e-9,
                                   atol=1e-9 * scale)


# --- statics ------------------------------------------------------------------------------------
def test_holding_torque_equals_virtual_work():
    dyn = dynamics()
    rng = np.random.default_rng(5)
    p = random_parameters(dyn, rng)
    v = dict(zip(dyn.parameter_names, p, strict=True))
    geo = dyn.geometry(p)
    for branch in ("open", "crossed"):
        angles = np.linspace(-np.pi, np.pi, 37)
        torque = fbd.holding_torque(dyn, angles, branch=branch, p=p)
        for theta1, tau in zip(angles, torque, strict=True):
            th = kin.position(geo, theta1, branch=branch).angles
            # velocity coefficients d theta2/d theta1, d theta3/d theta1 from the loop closure
            Jd = np.array([[-v["L2"] * np.sin(th[1]), v["L3"] * np.sin(th[2])],
                           [v["L2"] * np.cos(th[1]), -v["L3"] * np.cos(th[2])]])
            k2, k3 = np.linalg.solve(Jd, [v["L1"] * np.sin(th[0]), -v["L1"] * np.cos(th[0])])
            k = [1.0, k2, k3]
            # d y_G / d theta1 of each centre of mass
            dy1 = v["a1"] * np.cos(th[0]) - v["h1"] * np.sin(th[0])
            dy2 = (v["L1"] * np.cos(th[0]) + (v["a2"] * np.cos(th[1]) - v["h2"] * np.sin(th[1]))
                   * k[1])
            dy3 = (v["a3"] * np.cos(th[2]) - v["h3"] * np.sin(th[2])) * k[2]
            # virtual work: tau d theta1 - sum m g dy_G = 0
            expected = v["g"] * (v["m1"] * dy1 + v["m2"] * dy2 + v["m3"] * dy3)
            assert tau == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_gravity_normal_to_the_plane_needs_no_holding_torque():
    tau = fbd.holding_torque(dynamics(gravity="normal"), np.linspace(-3, 3, 7), branch="open")
    assert np.abs(tau).max() < 1e-14


# --- the small oscillation ------------------------------------------------------------------------
def test_small_oscillation_frequency_matches_the_nonlinear_simulation():
    dyn = dynamics()
    rest = fbd.equilibria(dyn, branch="open")
    osc = [fbd.small_oscillation(dyn, th, branch="open") for th in rest]
    stable = [o for o in osc if o.stable]
    assert len(stable) == 1 and len(osc) == 2
    o = stable[0]
    assert abs(fbd.holding_torque(dyn, o.crank_angle, branch="open")[0]) < 1e-12
    amplitude = 1e-3
    x0 = dyn.initial_state(o.crank_angle + amplitude, 0.0, branch="open")
    t = np.linspace(0, 8 * o.period, 16001)
    res = fbd.simulate(dyn, x0, (0, t[-1]), t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853")
    s = res.q[:, 0] - o.crank_angle
    k = np.flatnonzero((s[:-1] > 0) & (s[1:] <= 0))          # downward zero crossings
    crossings = t[k] + s[k] / (s[k] - s[k + 1]) * (t[k + 1] - t[k])
    period = np.diff(crossings).mean()
    assert len(crossings) >= 7
    assert period == pytest.approx(o.period, rel=1e-4)
    # and the amplitude stays (no friction): the run is a pure oscillation
    assert np.abs(s).max() == pytest.approx(amplitude, rel=1e-3)


def test_unstable_rest_position_has_negative_stiffness():
    dyn = dynamics()
    for th in fbd.equilibria(dyn, branch="crossed"):
        osc = fbd.small_oscillation(dyn, th, branch="crossed")
        assert np.isnan(osc.frequency) == (not osc.stable)
        assert (osc.stiffness > 0) == osc.stable and osc.inertia > 0


# --- inverse dynamics ------------------------------------------------------------------------------
def _sine(t, mean=0.5, amp=1.2, period=1.0):
    w = 2 * np.pi / period
    return mean + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w ** 2 * np.sin(w * t)


def test_inverse_dynamics_torque_reproduces_the_crank_motion():
    dyn = dynamics()
    branch = "open"

    def torque(t, x):
        return fbd.inverse_dynamics(dyn, *_sine(t), branch=branch).torque

    t = np.linspace(0.0, 2.0, 201)      # two cycles of the crank
    x0 = dyn.initial_state(*_sine(0.0)[:2], branch=branch)
    res = fbd.simulate(dyn, x0, (0.0, 2.0), inputs=torque, t_eval=t, rtol=1e-12, atol=1e-14,
                       method="DOP853")
    expected = _sine(t)[0]
    assert np.abs(res.q[:, 0] - expected).max() < 1e-6
    # the pin forces of the inverse dynamics are those of the forward run
    inv = fbd.inverse_dynamics(dyn, *_sine(t), branch=branch)
    for name in ("F_O_x", "F_A_y", "F_B_x", "F_O4_y", "lambda_y"):
        np.testing.assert_allclose(res.outputs[name], inv.outputs[name], atol=1e-5)
    np.testing.assert_allclose(inv.multipliers[:, 1], inv.outputs["lambda_y"], atol=1e-9)


def test_inverse_dynamics_at_rest_is_the_holding_torque():
    dyn = dynamics()
    angles = np.linspace(-3, 3, 13)
    zero = np.zeros_like(angles)
    inv = fbd.inverse_dynamics(dyn, angles, zero, zero, branch="crossed")
    np.testing.assert_allclose(inv.torque, fbd.holding_torque(dyn, angles, branch="crossed"))
    with pytest.raises(ValueError, match="needs the crank torque"):
        fbd.inverse_dynamics(dynamics(torque=False), angles, zero, zero, branch="open")


# --- forward dynamics: energy, drift, the reduced form ---------------------------------------------
def test_free_motion_conserves_energy_and_stays_closed():
    dyn = dynamics()
    x0 = dyn.initial_state(0.3, 4.0, branch="open")
    res = fbd.simulate(dyn, x0, (0.0, 3.0), t_eval=np.linspace(0, 3, 301), rtol=1e-10,
                       atol=1e-12)
    assert np.ptp(res.energy) < 1e-7 * np.abs(res.energy).max()
    assert np.abs(res.outputs["phi_x"]).max() < 1e-9
    assert np.abs(res.outputs["phi_y"]).max() < 1e-9


def test_friction_power_balance():
    dyn = dynamics(friction=True)
    x0 = dyn.initial_state(0.3, 6.0, branch="open")
    res = fbd.simulate(dyn, x0, (0.0, 2.0), t_eval=np.linspace(0, 2, 4001), rtol=1e-11,
                       atol=1e-13, inputs=[0.05])
    v = dict(zip(dyn.parameter_names, res.p, strict=True))
    w = res.u
    rel = [w[:, 0], w[:, 1] - w[:, 0], w[:, 2] - w[:, 1], w[:, 2]]
    power = 0.05 * w[:, 0] - sum(v[f"b{j + 1}"] * rel[j] ** 2 for j in range(4))
    # E(t) - E(0) = integral of the power (Simpson's rule on a fine grid)
    work = cumulative_simpson(power, x=res.t, initial=0.0)
    np.testing.assert_allclose(res.energy - res.energy[0], work, atol=1e-8)
    torque_work = 0.05 * (res.q[-1, 0] - res.q[0, 0])
    assert torque_work - work[-1] > 1e-3       # the joints dissipated energy


def test_without_stabilization_the_loop_drifts_apart():
    x0 = dynamics().initial_state(0.3, 6.0, branch="open")
    span, t = (0.0, 20.0), np.linspace(0, 20, 201)
    loose = fbd.simulate(dynamics(None), x0, span, t_eval=t, rtol=1e-5, atol=1e-7)
    held = fbd.simulate(dynamics(), x0, span, t_eval=t, rtol=1e-5, atol=1e-7)
    drift = lambda r: np.hypot(r.outputs["phi_x"], r.outputs["phi_y"]).max()
    assert drift(loose) > 100 * drift(held)
    assert drift(held) < 1e-5


def test_reduced_form_agrees_with_the_augmented_form():
    dyn = dynamics()
    rhs = fbd.reduced_rhs(dyn, branch="crossed")
    t = np.linspace(0, 1.0, 11)
    x0 = dyn.initial_state(-0.4, 3.0, branch="crossed")
    full = fbd.simulate(dyn, x0, (0, 1.0), t_eval=t, rtol=1e-11, atol=1e-13, inputs=[0.02])
    red = cl.simulate(lambda s, x: rhs(s, x, [0.02]), x0[[0, 3]], (0, 1.0), t_eval=t,
                      rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(red.x[:, 0], full.q[:, 0], atol=1e-8)
    np.testing.assert_allclose(red.x[:, 1], full.u[:, 0], atol=1e-7)


# --- bad input -----------------------------------------------------------------------------------
def test_geometry_that_cannot_close_is_an_error_before_integration():
    dyn = dynamics()
    with pytest.raises(kin.AssemblyError, match="cannot be assembled at any crank angle"):
        dyn.initial_state(0.0, 0.0, branch="open", p={"L0": 2.0})
    with pytest.raises(kin.AssemblyError, match="cannot be assembled"):
        fbd.holding_torque(dyn, 0.0, branch="open", p={"L2": 1.0})
    x0 = dyn.initial_state(0.3, 0.0, branch="open")
    with pytest.raises(kin.AssemblyError, match=r"the coupler \(1 m\) is longer than the three "
                                                r"other links together \(0\.65 m\)"):
        fbd.simulate(dyn, x0, (0.0, 1.0), p={"L2": 1.0})


def test_branch_missing_at_the_crank_angle_is_an_error():
    dyn = dynamics()
    triple = {"L0": 0.30, "L1": 0.15, "L2": 0.20, "L3": 0.22}   # triple rocker: no theta1 = pi
    with pytest.raises(kin.AssemblyError, match="open branch does not exist at crank angle "
                                                "theta1 = 3.1"):
        dyn.initial_state(3.1, 0.0, branch="open", p=triple)
    with pytest.raises(ValueError, match="branch must be 'open'"):
        dyn.initial_state(0.0, 0.0, branch="upper")


def test_inconsistent_initial_state_is_refused():
    dyn = dynamics()
    with pytest.raises(ValueError, match="not a closed, consistent configuration.*initial_state"):
        fbd.simulate(dyn, [0.3, 0.5, 1.5, 0, 0, 0], (0, 1))
    x0 = dyn.initial_state(0.3, 1.0, branch="open")
    x0[4] += 0.1
    with pytest.raises(ValueError, match="its rate by"):
        fbd.simulate(dyn, x0, (0, 1))


def test_simulation_through_a_toggle_stops_with_time_and_configuration():
    dyn = dynamics()
    triple = {"L0": 0.30, "L1": 0.15, "L2": 0.20, "L3": 0.22}
    geo = dyn.geometry(triple)
    lo, hi = kin.crank_range(geo)
    assert geo.grashof.kind == "triple rocker" and lo == 0 and hi < np.pi
    # driven hard towards the crank's limit, the linkage reaches the toggle
    x0 = dyn.initial_state(hi - 0.3, 2.0, branch="open", p=triple)
    with pytest.raises(cl.SimulationError, match="toggle position at t = ") as info:
        fbd.simulate(dyn, x0, (0.0, 5.0), p=triple, inputs=[2.0])
    err = info.value
    assert err.cause == fbd.TOGGLE and 0 < err.time < 5
    theta = err.state[:3]
    # the configuration where it stopped: coupler and rocker collinear, crank at its limit
    assert abs(np.sin(theta[2] - theta[1])) < 1e-3
    assert abs(abs(theta[0]) - hi) < 1e-3


def test_core_reduced_equations_equal_the_null_space_reduction():
    """``model.eom`` (the core's reduction of the System) against N^T M N and N^T (F - M c)."""
    m = model()
    dyn = dynamics()
    eom = m.eom
    names = ["theta1", "theta2", "theta3", "theta1_dot", "tau"] + dyn.parameter_names
    args = [sp.Symbol(n) for n in names]
    M_r = sp.lambdify(args, cl.to_plain(eom.mass_matrix[0, 0]), "numpy")
    f_r = sp.lambdify(args, cl.to_plain(eom.forcing[0]), "numpy")
    rng = np.random.default_rng(2)
    for _ in range(20):
        p = random_parameters(dyn, rng)
        branch = rng.choice(["open", "crossed"])
        theta1, rate, tau = rng.uniform(-np.pi, np.pi), rng.uniform(-5, 5), rng.uniform(-1, 1)
        x = dyn.initial_state(theta1, rate, branch=branch, p=p)
        geo = dyn.geometry(p)
        pos = kin.position(geo, theta1, branch=branch)
        N = kin.velocity(geo, pos, 1.0).rates
        c = kin.acceleration(geo, pos, kin.velocity(geo, pos, rate), 0.0).accelerations
        M = dyn.mass_matrix(x, p)
        F = dyn._tree.forcing(0.0, x, [tau], p)
        vals = [*x[:4], tau, *p]
        assert M_r(*vals) == pytest.approx(N @ M @ N, rel=1e-9)
        assert f_r(*vals) == pytest.approx(N @ (F - M @ c), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("stabilization", ["baumgarte", None])
def test_index1_solve_equals_the_core_statespace(stabilization):
    """The generated unrolled solve against cl.statespace's LU solve, on and off the manifold."""
    dyn = dynamics(stabilization, friction=True)
    ss = cl.statespace(dyn.model, stabilization=stabilization)
    rng = np.random.default_rng(8)
    for k in range(20):
        p = random_parameters(dyn, rng)
        x = dyn.initial_state(rng.uniform(-np.pi, np.pi), rng.uniform(-6, 6),
                              branch=rng.choice(["open", "crossed"]), p=p)
        if k % 2:
            x = x + rng.normal(0, 1e-3, 6)       # off the loop: Baumgarte's terms act
        r = rng.uniform(-1, 1, 1)
        np.testing.assert_allclose(dyn.rhs(0.0, x, r, p), ss.rhs(0.0, x, r, p), rtol=1e-9,
                                   atol=1e-9)
        _, lam = dyn.accelerations(0.0, x, r, p)
        np.testing.assert_allclose(lam, ss.unknowns(0.0, x, r, p), rtol=1e-9, atol=1e-9)


def test_projection_keeps_the_loop_closed():
    dyn = dynamics("projection")
    x0 = dyn.initial_state(0.3, 6.0, branch="open")
    res = fbd.simulate(dyn, x0, (0.0, 20.0), t_eval=np.linspace(0, 20, 201), rtol=1e-5,
                       atol=1e-7)
    assert np.hypot(res.outputs["phi_x"], res.outputs["phi_y"]).max() < 1e-10
    projected = dyn.project(0.0, x0 + 1e-3, dyn.params())
    phi, dphi = dyn.residual(projected, dyn.params())
    assert np.abs(phi).max() < 1e-12 and np.abs(dphi).max() < 1e-12


def _reduced_at(m, x, p_values, tau=0.0):
    """``(M_r, f_r, u_dep)`` of ``model.eom`` (the core's reduction) at a state, by lambdify."""
    eom = m.eom
    names = ["theta1", "theta2", "theta3", "theta1_dot", "tau"] + [p.name for p in m.parameters]
    args = [sp.Symbol(n) for n in names]
    f = sp.lambdify(args, cl.to_plain(sp.Matrix([eom.mass_matrix[0, 0], eom.forcing[0],
                                                *eom.dependent_speeds])), "numpy")
    return np.asarray(f(*x[:4], tau, *p_values), dtype=float).ravel()


def _null_space_reference(dyn, x, p, tau=0.0):
    """N^T M N, N^T (F - M c) and the dependent rates, from J numerically (2 x 2 solves here)."""
    J = np.asarray(dyn._J(x[:3], p), dtype=float)
    N = np.concatenate([[1.0], -np.linalg.solve(J[:, 1:], J[:, 0])])
    w = x[3]
    # J' q' with q' = N w, from a central difference of J along the motion
    h = 1e-6
    qd = N * w
    dJ = (np.asarray(dyn._J(x[:3] + h * qd, p), dtype=float)
          - np.asarray(dyn._J(x[:3] - h * qd, p), dtype=float)) / (2 * h)
    c = np.concatenate([[0.0], -np.linalg.solve(J[:, 1:], dJ @ qd)])
    x = np.concatenate([x[:3], qd])      # the dependent rates enter the forcing
    M = dyn.mass_matrix(x, p)
    F = dyn._tree.forcing(0.0, x, [tau], p)
    return N @ M @ N, N @ (F - M @ c), N[1:] * w


@pytest.mark.parametrize("case", ["catalogue", "parallelogram"])
def test_reduced_form_is_finite_where_the_coupler_is_horizontal(case):
    """theta2 = 0 exactly is a regular configuration; the reduced form must not divide by
    sin(theta2) there (SymPy's LUsolve pivot), only by the dependent block's determinant."""
    m = model()
    dyn = dynamics()
    values = m.defaults()
    theta1 = 0.9
    if case == "parallelogram":      # L0 = L2, L1 = L3: the coupler stays parallel to the ground
        values.update(L0=0.3, L2=0.3, L1=0.1, L3=0.1)
        theta3 = theta1
    else:                            # the catalogue's links, the ground length closing the loop
        theta3 = np.pi - np.arcsin(values["L1"] * np.sin(theta1) / values["L3"])
        values["L0"] = (values["L1"] * np.cos(theta1) + values["L2"]
                        - values["L3"] * np.cos(theta3))
    p = dyn.params(values)
    x = np.array([theta1, 0.0, theta3, 2.5, 0.0, 0.0])
    phi, _ = dyn.residual(x, p)
    assert np.abs(phi).max() < 1e-12          # a closed configuration with theta2 = 0 exactly
    got = _reduced_at(m, x, p, tau=0.3)
    assert np.all(np.isfinite(got))
    M_r, f_r, u_dep = _null_space_reference(dyn, x, p, tau=0.3)
    assert got[0] == pytest.approx(M_r, rel=1e-9)
    assert got[1] == pytest.approx(f_r, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(got[2:], u_dep, rtol=1e-9, atol=1e-12)


def test_the_drawing_shows_the_coupler_side_whose_angle_is_theta2():
    """Issue 20: the stage 03 figure drew A-P-B but not the side A-B that theta2 measures."""
    from course_lib.viz.drawing import drawing

    links = {frozenset(s) for s in drawing(cl.four_bar()).segments}
    assert frozenset(("A", "B")) in links
    assert {frozenset(("O", "A")), frozenset(("B", "O4"))} <= links       # crank and rocker
