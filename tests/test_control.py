"""Controllers on the Furuta pendulum (course_lib.control), each against something independent:
finite-difference Jacobians of the nonlinear right-hand side, the Riccati equation, the cost of
a simulated response against x0'Px0, the closed form of a critically damped error, a hand
derivation of the torque's dependence on the pendulum mass, and the physics of each loop."""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib import control as C

UP = {"theta2": sp.pi}
Q = np.diag([5.0, 10.0, 0.1, 0.1])
R = np.array([[1.0]])


@functools.cache
def model(**kw):
    return cl.furuta_pendulum(**kw)


@functools.cache
def plant(inductance=False):
    return C.plant(model(inductance=inductance))


def fd_jacobians(pl, x0, r0, h=1e-6):
    n, m = len(x0), len(r0)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        A[:, j] = (pl.rhs(0, x0 + e, r0) - pl.rhs(0, x0 - e, r0)) / (2 * h)
    for j in range(m):
        e = np.zeros(m)
        e[j] = h
        B[:, j] = (pl.rhs(0, x0, r0 + e) - pl.rhs(0, x0, r0 - e)) / (2 * h)
    return A, B


@pytest.mark.parametrize("inductance", [False, True])
@pytest.mark.parametrize("where", [UP, None], ids=["upright", "hanging"])
def test_a_b_equal_finite_difference_jacobians(inductance, where):
    pl = plant(inductance)
    lin = pl.linearize(where)
    A, B = fd_jacobians(pl, lin.x0, lin.r0)
    scale = max(np.max(np.abs(lin.A)), 1.0)
    np.testing.assert_allclose(lin.A, A, rtol=1e-6, atol=1e-6 * scale)
    np.testing.assert_allclose(lin.B, B, rtol=1e-6, atol=1e-6 * np.max(np.abs(lin.B)))


def test_inductance_adds_the_electrical_pole_and_vanishes_as_it_goes_to_zero():
    slow = plant(False).linearize(UP).eigenvalues()
    fast = plant(True).linearize(UP).eigenvalues()
    v = dict(zip(plant(True).numeric.parameter_names, plant(True).p, strict=True))
    assert fast[0].real == pytest.approx(-v["R_m"] / v["L_m"], rel=2e-2)   # ~ -R/L
    tiny = C.plant(model(inductance=True), p={"L_m": 1e-9}).linearize(UP).eigenvalues()
    np.testing.assert_allclose(np.sort_complex(tiny[1:]), np.sort_complex(slow), atol=1e-4)
    assert not np.allclose(np.sort_complex(fast[1:]), np.sort_complex(slow), atol=1e-4)


def test_controllable_upright_and_not_without_the_arm():
    c = C.controllability(plant().linearize(UP))
    assert c.controllable and c.rank == 4
    # The pendulum on the motor axis (L1 = 0) no longer feels the arm's acceleration.
    lost = C.controllability(C.plant(model(), p={"L1": 0.0}).linearize(UP))
    assert not lost.controllable and lost.rank == 2 and len(lost.uncontrollable) == 2
    with pytest.raises(C.ControlError, match="not controllable"):
        C.lqr(C.plant(model(), p={"L1": 0.0}).linearize(UP), Q, R)


def test_lqr_gain_satisfies_the_riccati_equation():
    lin = plant().linearize(UP)
    ctrl = C.lqr(lin, Q, R, limit=10.0)
    A, B, P, K = lin.A, lin.B, ctrl.P, ctrl.K
    residual = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(P @ A))
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ P), rtol=1e-10)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)),
                               np.sort_complex(ctrl.E), rtol=1e-8)


def test_cost_of_the_simulated_linear_loop_equals_x0_p_x0():
    lin = plant().linearize(UP)
    ctrl = C.lqr(lin, Q, R)
    Acl = lin.A - lin.B @ ctrl.K
    slowest = -np.max(np.linalg.eigvals(Acl).real)
    T = 40.0 / slowest
    dx0 = np.array([0.0, np.radians(10.0), 0.0, 0.0])
    t = np.linspace(0.0, T, 40001)
    res = cl.simulate(lambda t, x: Acl @ x, dx0, (0.0, T), t_eval=t, rtol=1e-12, atol=1e-14)
    J = C.cost((res.t, res.x, -(ctrl.K @ res.x.T).T), Q, R)
    assert J == pytest.approx(dx0 @ ctrl.P @ dx0, rel=1e-4)


@pytest.mark.parametrize("tilt", [10.0, 20.0])
def test_lqr_with_the_10_volt_limit_returns_upright(tilt):
    pl = plant()
    ctrl = C.lqr(pl.linearize(UP), Q, R, limit=10.0)
    x0 = np.array([0.0, np.pi + np.radians(tilt), 0.0, 0.0])
    res = pl.simulate(x0, (0.0, 5.0), ctrl, t_eval=np.linspace(0, 5, 501))
    assert np.max(np.abs(res.r)) <= 10.0
    if tilt == 20.0:
        assert np.max(np.abs(res.r)) == pytest.approx(10.0)    # the limit was active
    assert np.max(np.abs(res.x[-1] - ctrl.x0)) < 1e-3


def test_feedback_linearization_is_exact_and_reports_where_authority_is_lost():
    io = C.feedback_linearization(model())
    np.testing.assert_allclose(io.authority_lost, [np.pi / 2, 3 * np.pi / 2], atol=1e-12)
    pl, rng = plant(), np.random.default_rng(3)
    for _ in range(10):   # theta2'' = alpha + beta V, against the nonlinear rhs itself
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)])
        a, b = io.evaluate(x)
        assert pl.rhs(0, x, [0.0])[3] == pytest.approx(a, rel=1e-10, abs=1e-10)
        assert pl.rhs(0, x, [1.0])[3] - pl.rhs(0, x, [0.0])[3] == pytest.approx(b, rel=1e-9)
    ctrl = io.controller(omega=8.0)
    with pytest.raises(C.ControlError, match="lost authority over theta2 at theta2 = 1.571"):
        ctrl(0.0, [0.0, np.pi / 2, 0.0, 0.0])


def test_feedback_linearization_decays_as_designed_while_the_arm_runs_away():
    pl, omega, e0 = plant(), 8.0, np.radians(10.0)
    ctrl = C.feedback_linearization(model()).controller(omega=omega)
    t = np.linspace(0.0, 20.0, 401)
    res = pl.simulate([0.0, np.pi + e0, 0.0, 0.0], (0.0, 20.0), ctrl, t_eval=t)
    designed = (e0 + omega * e0 * t) * np.exp(-omega * t)    # e'' + 2 w e' + w^2 e = 0
    np.testing.assert_allclose(res.x[:, 1] - np.pi, designed, atol=1e-6)
    # Internal dynamics with the pendulum held upright: a double integrator (Jordan block).
    Az = C.feedback_linearization(model()).internal_dynamics()
    np.testing.assert_allclose(Az, [[0.0, 1.0], [0.0, 0.0]], atol=1e-12)
    arm = res.x[:, 0]
    assert abs(arm[-1]) > 50.0                               # internal dynamics: unbounded
    assert abs(arm[-1] - arm[200]) == pytest.approx(abs(arm[200] - arm[0]), rel=0.05)
    assert np.all(np.abs(res.x[100:, 2]) > 1.0)              # the arm keeps turning


def test_cascade_keeps_pendulum_and_arm_bounded_for_20_seconds():
    io = C.feedback_linearization(model())
    ctrl = C.Cascade.design(io, omega_inner=20.0, omega_outer=2.0)
    assert ctrl.c < 0        # tilting the pendulum forward accelerates the arm backward
    res = plant().simulate([0.3, np.pi + np.radians(10.0), 0.0, 0.0], (0.0, 20.0), ctrl,
                           t_eval=np.linspace(0, 20, 401))
    assert np.max(np.abs(res.x[:, 0])) < 1.5 and np.max(np.abs(res.x[:, 1] - np.pi)) < 0.3
    assert np.max(np.abs(res.x[-40:] - [0, np.pi, 0, 0])) < 1e-3
    with pytest.raises(C.ControlError, match="fast inner loop"):
        C.Cascade.design(io, omega_inner=5.0, omega_outer=2.0)


def swing_up_run(b2):
    pl = C.plant(model(), p={"b2": b2})
    catch = C.lqr(pl.linearize(UP), Q, R, limit=10.0)
    ctrl = C.SwingUp(C.feedback_linearization(model(), p={"b2": b2}), catch, limit=10.0)
    res = pl.simulate([0.0, 0.0, 0.0, 0.0], (0.0, 20.0), ctrl, t_eval=np.linspace(0, 20, 2001),
                      max_step=0.005)
    err = np.abs((res.x[:, 1] - np.pi + np.pi) % (2 * np.pi) - np.pi)
    return pl, ctrl, res, err


@pytest.mark.parametrize("b2", [4e-4, 5e-5])
def test_swing_up_from_hanging_reaches_upright_and_stays(b2):
    _, ctrl, res, err = swing_up_run(b2)
    caught = np.argmax(err < ctrl.switch)
    assert 0 < caught and res.t[caught] < 10.0
    assert np.all(err[caught:] < ctrl.switch)                # stays once caught
    assert err[-1] < 1e-6 and np.max(np.abs(res.r)) <= 10.0


def test_swing_up_at_the_catalogue_pendulum_damping_stalls_near_100_degrees():
    """b2 = 5e-4 (the catalogue's): pumping at +-10 V balances the pendulum's friction.

    Independent of the law: the friction loss of one swing from upright to upright is
    int b2 theta2' dtheta2 over the free pendulum's separatrix, 8 b2 omega0, more than the
    upright energy 2 m2 g a2; the pump saturates the voltage and the swing stops growing.
    """
    catalogue = dict(zip(plant().numeric.parameter_names, plant().p, strict=True))
    pl, ctrl, res, err = swing_up_run(catalogue["b2"])
    v = dict(zip(pl.numeric.parameter_names, pl.p, strict=True))
    assert v["b2"] == 5e-4
    Jp = pl.numeric.mass_matrix(np.zeros(4), pl.p)[1, 1]
    mga = v["m2"] * v["g"] * v["a2"]
    w0 = np.sqrt(mga / Jp)
    phi = np.linspace(-np.pi, np.pi, 20001)                   # the separatrix, by quadrature
    speed = np.sqrt(2 * mga * (1 + np.cos(phi)) / Jp)
    loss = v["b2"] * np.trapezoid(speed, phi)
    assert loss == pytest.approx(8 * v["b2"] * w0, rel=1e-6) and loss > 2 * mga
    swing = np.degrees(np.pi - err)
    assert 95.0 < np.max(swing) < 110.0 and np.all(err > ctrl.switch)
    assert np.mean(np.abs(res.r) > 9.999) > 0.5              # the voltage is at its limit


def test_torque_sensitivity_to_pendulum_mass_symbolic_numeric_and_by_hand():
    m = model(actuator="torque", friction=False)
    s = C.input_sensitivity(m, "m2")
    L1, a2 = 0.085, 0.129 / 2
    rng = np.random.default_rng(7)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)])
        qdd = rng.uniform(-20, 20, 2)
        _, th2, w1, w2 = x
        hand = ((L1**2 + a2**2 * np.sin(th2) ** 2) * qdd[0] + L1 * a2 * np.cos(th2) * qdd[1]
                + 2 * a2**2 * np.sin(th2) * np.cos(th2) * w1 * w2 - L1 * a2 * np.sin(th2) * w2**2
)
        tau, dtau = s.evaluate(x, qdd)
        assert dtau == pytest.approx(hand, rel=1e-10, abs=1e-12)
        assert s.finite_difference(x, qdd) == pytest.approx(dtau, rel=1e-6, abs=1e-9)


def test_bad_inputs_are_refused_with_a_reason():
    lin = plant().linearize(UP)
    with pytest.raises(C.ControlError, match=r"Q must be \(4, 4\)"):
        C.lqr(lin, np.eye(3), R)
    with pytest.raises(C.ControlError, match="give 4 poles"):
        C.place(lin, [-1, -2])
    with pytest.raises(C.ControlError, match="expected a Linearization"):
        C.lqr("A", Q, R)
    with pytest.raises(C.ControlError, match="relative degree 3"):
        C.feedback_linearization(model(inductance=True))
    with pytest.raises(C.ControlError, match="is actuated"):
        C.feedback_linearization(model(), output="theta1").internal_dynamics()
    with pytest.raises(C.ControlError, match="coordinates"):
        C.feedback_linearization(model(), output="theta3")
    with pytest.raises(C.ControlError, match="parameter must be one of"):
        C.input_sensitivity(model(), "mass")
    with pytest.raises(C.ControlError, match="carries no inputs"):
        C.cost((np.zeros(3), np.zeros((3, 4)), None), Q, R)
    with pytest.raises(C.ControlError, match="catalogue Model"):
        C.plant(model().eom)


def test_pole_placement_places_the_poles():
    lin = plant().linearize(UP)
    poles = [-3.0, -4.0, -5.0, -30.0]
    ctrl = C.place(lin, poles, limit=10.0)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(lin.A - lin.B @ ctrl.K).real), np.sort(poles),
                               rtol=1e-8)


def test_lqr_on_the_plant_with_the_current_state_returns_upright():
    """The 5-state plant (current kept): LQR on its linearization, the stiff loop by LSODA."""
    pl = plant(True)
    lin = pl.linearize(UP)
    ctrl = C.lqr(lin, np.diag([5.0, 10.0, 0.1, 0.1, 0.0]), R, limit=10.0)
    assert ctrl.K.shape == (1, 5) and ctrl.n_angles == 2
    res = pl.simulate([0.0, np.pi + np.radians(10.0), 0.0, 0.0, 0.0], (0.0, 5.0), ctrl,
                      method="LSODA", t_eval=np.linspace(0, 5, 101))
    assert np.max(np.abs(res.x[-1, :4] - lin.x0[:4])) < 1e-3
    # Dropping the inductance barely changes the design: the electrical pole is ~700x faster.
    slow = C.lqr(plant(False).linearize(UP), Q, R)
    np.testing.assert_allclose(ctrl.K[0, :4], slow.K[0], rtol=0.02)


# --- the performance functional over a gain grid (issue 20: the paper's Figure 15) ------------
GRID_R1, GRID_R2 = np.diag([0.25, 4.0, 0.01, 1.0]), [[0.2]]


@functools.cache
def _grid_designs():
    model = cl.furuta_pendulum()
    pl = C.plant(model)
    hold = C.lqr(pl.linearize({"theta2": np.pi}), np.diag([5.0, 10.0, 0.1, 0.1]), [[1.0]],
                 limit=10.0)
    cascade = C.Cascade.design(C.feedback_linearization(model), omega_inner=20.0,
                               omega_outer=2.0, limit=10.0)
    return pl, hold, cascade


def _one_by_solve_ivp(pl, controller, kp, kd, x0, T=5.0):
    """The same closed loop, built with the controllers' own classes and solve_ivp."""
    from dataclasses import replace
    if isinstance(controller, C.StateFeedback):
        K = np.array(controller.K, float)
        K[0, 1], K[0, 3] = kp, kd
        ctrl = replace(controller, K=K)
        x_up = np.asarray(controller.x0, float)
    else:
        # omega^2 = kp, 2 zeta omega = kd
        omega = np.sqrt(kp)
        inner = replace(controller.inner, omega=omega, zeta=kd / (2 * omega))
        ctrl = replace(controller, inner=inner)
        x_up = np.array([0.0, np.pi, 0.0, 0.0])
    run = pl.simulate(x0, (0.0, T), ctrl, t_eval=np.linspace(0.0, T, 5001), rtol=1e-10,
                      atol=1e-12)
    if not run.success:
        return np.nan, False
    tilt = np.abs((run.x[:, 1] - x_up[1] + np.pi) % (2 * np.pi) - np.pi)
    held = bool(tilt.max() < np.pi / 2 and tilt[-1] < 0.05 and abs(run.x[-1, 3]) < 0.5)
    return 1.0 / C.cost(run, GRID_R1, GRID_R2, x0=x_up), held


@pytest.mark.parametrize("law", ["lqr", "cascade"])
def test_the_batch_grid_equals_solve_ivp_pair_by_pair(law):
    """performance_grid integrates the grid by hand (fixed-step RK4 over a NumPy batch): each
    pair's 1/J and held/not held as solve_ivp finds them with the controllers' own classes, on
    pairs that hold and pairs that do not (the design's, too small, poorly damped)."""
    pl, hold, cascade = _grid_designs()
    ctrl = hold if law == "lqr" else cascade
    kp0, kd0 = ((hold.K[0, 1], hold.K[0, 3]) if law == "lqr"
                else (cascade.inner.omega**2, 2 * cascade.inner.omega))
    scales = [0.3, 1.0, 2.5]
    x0 = [0.0, np.pi + np.radians(10.0), 0.0, 0.0]
    grid = C.performance_grid(pl, ctrl, kp0 * np.array(scales), kd0 * np.array([0.4, 1.0, 2.0]),
                              x0=x0, Q=GRID_R1, R=GRID_R2)
    assert grid.law == law and grid.nominal == pytest.approx((kp0, kd0))
    both = set()
    for i, sd in enumerate([0.4, 1.0, 2.0]):
        for j, sp_ in enumerate(scales):
            value, held = _one_by_solve_ivp(pl, ctrl, kp0 * sp_, kd0 * sd, x0)
            assert grid.held[i, j] == held, (sp_, sd)
            both.add(held)
            if held:
                assert grid.performance[i, j] == pytest.approx(value, rel=1e-3)   # docstring
            else:
                assert np.isnan(grid.performance[i, j])
    assert both == {True, False}                      # the sample has both kinds of pair


def test_the_grid_refuses_what_it_cannot_vary():
    pl, hold, _ = _grid_designs()
    with pytest.raises(C.ControlError, match="StateFeedback .* or of a Cascade"):
        C.performance_grid(pl, lambda t, x: 0.0, [1.0], [1.0], x0=np.zeros(4), Q=GRID_R1,
                           R=GRID_R2)
    with pytest.raises(C.ControlError, match="two angles and one input"):
        C.performance_grid(C.plant(cl.furuta_pendulum(inductance=True)), hold, [1.0], [1.0],
                           x0=np.zeros(5), Q=GRID_R1, R=GRID_R2)
