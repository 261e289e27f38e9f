"""course_lib.statespace (and the constrained EOM it integrates) on two mechanisms built the plain
sympy.physics.mechanics way (tests/constrained_mechanisms.py):

* a four-bar linkage: three pin joints (relative angles q1, q2, q3) and the loop closed at the
  rocker's far end by two holonomic constraints, q2, q3 and u2, u3 dependent;
* a rolling disk: yaw, lean, spin and the contact point's x, y, with the two no-slip
  (nonholonomic) constraints, u4, u5 dependent.

Each claim is checked against a computation written here independently of the code under test:

* the reduced mass matrix is symmetric positive definite, and equals N^T M N of the augmented
  form (two routes: SymPy's reduced Kane rows and a Kane formation with the loop cut);
* the multipliers equal the pin force (four-bar) and the contact force (disk) from Newton-Euler
  applied to each body with kinematics written by hand, at random states, to 1e-9;
* constraint residuals stay below 1e-9 over 10 s with stabilization and grow without it;
* the energy of the undamped four-bar is conserved to 1e-7 over 10 s;
* a singular constraint Jacobian stops with the time and the configuration; bad input is refused
  with its message.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from sympy.physics import mechanics as me

import course_lib as cl
from constrained_mechanisms import DISK, FOUR_BAR, four_bar_system, rolling_disk_system
from course_lib.eom import EOM
from course_lib.simulate import SimulationError
from course_lib.statespace import ConstraintSingularityError, StateSpaceError, statespace

N_STATES = 20
TOL = 1e-9

@functools.cache
def four_bar():
    system, T, V = four_bar_system()
    eom = EOM.from_system(system, kinetic_energy=T, potential_energy=V, name="four-bar")
    return system, eom, statespace(eom, defaults=FOUR_BAR)


def four_bar_values(rng):
    """Lengths that keep a crank-rocker (Grashof), masses and inertias scaled at random."""
    v = dict(FOUR_BAR)
    for k in ("m1", "m2", "m3", "I1", "I2", "I3"):
        v[k] *= rng.uniform(0.5, 2.0)
    for i, L in ((1, "L1"), (2, "L2"), (3, "L3")):
        v[f"a{i}"] = v[L] * rng.uniform(0.2, 0.8)
    return v


def four_bar_geometry(q, v):
    """Absolute angles, joint points A, B, C, P and centres of mass, by hand."""
    th = np.cumsum(q[:3])
    e = np.array([[np.cos(x), np.sin(x)] for x in th])
    A = np.zeros(2)
    B = A + v["L1"] * e[0]
    C = B + v["L2"] * e[1]
    P = C + v["L3"] * e[2]
    G = [A + v["a1"] * e[0], B + v["a2"] * e[1], C + v["a3"] * e[2]]
    return th, e, (A, B, C, P), G


def four_bar_state(ss, p, rng):
    """A random assembled state: a random guess projected onto the loop, checked by hand."""
    for _ in range(50):
        x = np.r_[rng.uniform(-np.pi, np.pi), rng.uniform(0.2, 2.5), rng.uniform(0.5, 2.5),
                  rng.uniform(-3, 3, 3)]
        x = ss.project(0.0, x, p)
        v = dict(zip(ss.parameter_names, p, strict=True))
        P = four_bar_geometry(x[:3], v)[2][3]
        if np.allclose(P, [v["L0"], 0.0], atol=1e-12):
            return x
    raise AssertionError("no assembled configuration found")


def cross(r, f):
    return r[0] * f[1] - r[1] * f[0]


def four_bar_newton_euler(x, xdot, v):
    """Pin forces from Newton-Euler on each link, given the motion (q, q', q'').

    Unknowns: F_A (ground on crank), F_B (crank on coupler), F_C (coupler on rocker), F_D (ground on
    rocker at P): 8 numbers for 9 equations (3 per link). Returns (F_D, residual of the 9 equations).
    """
    th, e, (A, B, C, P), G = four_bar_geometry(x[:3], v)
    w = np.cumsum(x[3:6])
    al = np.cumsum(xdot[3:6])
    n = [np.array([-s[1], s[0]]) for s in e]          # unit normal to each link
    # accelerations of the joints and centres of mass (planar rigid-body kinematics)
    acc = lambda base_acc, i, d: base_acc + d * (al[i] * n[i] - w[i] ** 2 * e[i])
    aB = acc(np.zeros(2), 0, v["L1"])
    aC = acc(aB, 1, v["L2"])
    aG = [acc(np.zeros(2), 0, v["a1"]), acc(aB, 1, v["a2"]), acc(aC, 2, v["a3"])]
    m = [v["m1"], v["m2"], v["m3"]]
    inertia = [v["I1"], v["I2"], v["I3"]]
    grav = np.array([0.0, -v["g"]])
    rows, rhs = [], []
    # unknown vector f = [FA, FB, FC, FD] (2 each); link i feels +F at its start, -F_next at its end
    ends = [(A, B), (B, C), (C, P)]
    for i in range(3):
        start, end = ends[i]
        Fx, Fy, Mz = np.zeros(8), np.zeros(8), np.zeros(8)
        for k, sign, point in ((i, 1.0, start), (i + 1, -1.0 if i < 2 else 1.0, end)):
            Fx[2 * k] += sign
            Fy[2 * k + 1] += sign
            r = point - G[i]
            Mz[2 * k] += sign * (-r[1])
            Mz[2 * k + 1] += sign * r[0]
        rows += [Fx, Fy, Mz]
        ma = m[i] * (aG[i] - grav)
        rhs += [ma[0], ma[1], inertia[i] * al[i]]
    A_, b_ = np.array(rows), np.array(rhs)
    f, *_ = np.linalg.lstsq(A_, b_, rcond=None)
    return f[6:8], A_ @ f - b_


def four_bar_parameters(ss, rng):
    return ss.params(four_bar_values(rng))


# --- the rolling disk ---------------------------------------------------------------------------------
@functools.cache
def rolling_disk():
    system, T, V = rolling_disk_system()
    eom = EOM.from_system(system, kinetic_energy=T, potential_energy=V, name="rolling disk")
    return system, eom, statespace(eom, defaults=DISK)


def disk_by_hand(x, xdot, v):
    """Centre acceleration and the rate of angular momentum about G, with rotations by hand."""
    q1, q2, q3, _, _, w1, w2, w3, _, _ = x
    a1, a2, a3 = xdot[5:8]
    r, m = v["r"], v["m"]
    c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    z = np.array([0.0, 0.0, 1.0])
    Yx, Yy = np.array([c1, s1, 0.0]), np.array([-s1, c1, 0.0])
    Ly = c2 * Yy + s2 * z
    Lz = -s2 * Yy + c2 * z
    # r_G = (q4, q5, 0) + r Lz; Lz = (s1 s2, -c1 s2, c2): differentiate twice by hand
    qd, qdd = x[5:10], xdot[5:10]
    dLz_dq = np.array([[c1 * s2, s1 * c2], [s1 * s2, -c1 * c2], [0.0, -s2]])   # d/dq1, d/dq2
    H = np.zeros((3, 2, 2))       # second derivatives of Lz with respect to q1, q2
    H[:, 0, 0] = [-s1 * s2, c1 * s2, 0.0]
    H[:, 0, 1] = H[:, 1, 0] = [c1 * c2, s1 * c2, 0.0]
    H[:, 1, 1] = [-s1 * s2, c1 * s2, -c2]
    aG = np.array([qdd[3], qdd[4], 0.0]) + r * (dLz_dq @ qdd[:2]
                                                + np.einsum("kij,i,j->k", H, qd[:2], qd[:2]))
    vG = np.array([qd[3], qd[4], 0.0]) + r * dLz_dq @ qd[:2]
    wL = w1 * z + w2 * Yx                       # angular velocity of the lean frame
    w = wL + w3 * Ly                            # of the disk
    dYx = np.cross(w1 * z, Yx)
    dLy = np.cross(wL, Ly)
    wdot = a1 * z + a2 * Yx + w2 * dYx + a3 * Ly + w3 * dLy
    Lx = np.cross(Ly, Lz)
    Rm = np.column_stack([Lx, Ly, Lz])          # the lean frame's axes in N
    I_N = Rm @ np.diag([m * r**2 / 4, m * r**2 / 2, m * r**2 / 4]) @ Rm.T
    # the inertia is constant in the lean frame: d(I_N)/dt = [wL x] I_N - I_N [wL x]
    Hdot = I_N @ wdot + np.cross(wL, I_N @ w) - I_N @ np.cross(wL, w)
    slip = vG + np.cross(w, -r * Lz)
    return aG, Hdot, -r * Lz, slip


def disk_state(ss, p, rng):
    x = np.r_[rng.uniform(-np.pi, np.pi), rng.uniform(-0.8, 0.8), rng.uniform(-np.pi, np.pi),
              rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 2)]
    return ss.project(0.0, x, p)


def plain_function(expr, eom):
    """``f(q, u_ind, p)`` of ``expr`` (functions of t and their rates as plain symbols)."""
    q = [sp.Symbol(str(cl.to_plain(x))) for x in eom.q]
    u = [sp.Symbol(str(cl.to_plain(x))) for x in eom.u]
    return sp.lambdify([q, u, list(eom.parameters)], cl.to_plain(expr), "numpy")


# --- the reduced form ---------------------------------------------------------------------------------
@pytest.mark.parametrize("build", [four_bar, rolling_disk], ids=["four-bar", "rolling-disk"])
def test_reduced_mass_matrix_is_symmetric_positive_definite_and_the_null_space_projection(build):
    system, eom, ss = build()
    params = list(eom.parameters)
    assert [s.name for s in params] == ss.parameter_names
    assert eom.n == len(system.u_ind) and eom.constrained
    aug = eom.augmented
    f_M = sp.lambdify([list(eom.q), params], eom.mass_matrix, "numpy")
    f_Ma = sp.lambdify([list(eom.q), params], aug.mass_matrix, "numpy")
    f_J = sp.lambdify([list(eom.q), params], aug.jacobian, "numpy")
    rng = np.random.default_rng(1)
    for _ in range(N_STATES):
        p = four_bar_parameters(ss, rng) if build is four_bar else ss.params(
            r=rng.uniform(0.1, 1.0), m=rng.uniform(0.5, 5.0))
        x = four_bar_state(ss, p, rng) if build is four_bar else disk_state(ss, p, rng)
        q = x[:ss.nq]
        M = np.array(f_M(q, p), dtype=float)
        np.testing.assert_allclose(M, M.T, rtol=1e-12, atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 1e-9 * np.abs(M).max()
        # independent route: null-space basis of J (numeric), N^T M_aug N
        J = np.array(f_J(q, p), dtype=float)
        k = eom.n
        Nb = np.vstack([np.eye(k), -np.linalg.solve(J[:, k:], J[:, :k])])
        Mr = Nb.T @ np.array(f_Ma(q, p), dtype=float) @ Nb
        np.testing.assert_allclose(M, Mr, rtol=1e-10, atol=1e-12 * np.abs(Mr).max())


@pytest.mark.parametrize("build", [four_bar, rolling_disk], ids=["four-bar", "rolling-disk"])
def test_reduced_accelerations_agree_with_the_saddle_point_solve(build):
    """SymPy's reduced Kane equations and the cut-loop multiplier form give the same motion."""
    system, eom, ss = build()
    params = list(eom.parameters)
    assert [s.name for s in params] == ss.parameter_names
    f_acc = plain_function(eom.mass_matrix.LUsolve(eom.forcing), eom)
    f_qdot = plain_function(eom.qdot, eom)
    rng = np.random.default_rng(2)
    plain = ss.stabilized(None)
    for _ in range(10):
        p = four_bar_parameters(ss, rng) if build is four_bar else ss.params()
        x = four_bar_state(ss, p, rng) if build is four_bar else disk_state(ss, p, rng)
        xdot = plain.rhs(0.0, x, None, p)
        k, nq = eom.n, ss.nq
        q, u_ind = x[:nq], x[nq:nq + k]
        np.testing.assert_allclose(np.ravel(f_acc(q, u_ind, p)), xdot[nq:nq + k], rtol=1e-9,
                                   atol=1e-9)
        np.testing.assert_allclose(np.ravel(f_qdot(q, u_ind, p)), xdot[:nq], rtol=1e-10,
                                   atol=1e-10)


# --- the multipliers against Newton-Euler ----------------------------------------------------------------
def test_four_bar_multipliers_are_the_pin_force_of_newton_euler():
    _, eom, ss = four_bar()
    assert ss.unknown_names == ["lambda1", "lambda2"] and ss.state_names[:3] == ["q1", "q2", "q3"]
    rng = np.random.default_rng(3)
    plain = ss.stabilized(None)
    for _ in range(N_STATES):
        p = four_bar_parameters(ss, rng)
        x = four_bar_state(ss, p, rng)
        xdot, lam = plain.solve(0.0, x, None, p)
        F_D, residual = four_bar_newton_euler(x, xdot, dict(zip(ss.parameter_names, p, strict=True)))
        scale = max(1.0, float(np.abs(F_D).max()))
        assert np.abs(residual).max() < TOL * scale, "the motion violates Newton-Euler"
        np.testing.assert_allclose(lam, F_D, rtol=TOL, atol=TOL * scale)


def test_rolling_disk_multipliers_are_the_friction_force_of_newton_euler():
    _, eom, ss = rolling_disk()
    rng = np.random.default_rng(4)
    plain = ss.stabilized(None)
    for _ in range(N_STATES):
        p = ss.params(r=rng.uniform(0.1, 1.0), m=rng.uniform(0.5, 5.0))
        v = dict(zip(ss.parameter_names, p, strict=True))
        x = disk_state(ss, p, rng)
        xdot, lam = plain.solve(0.0, x, None, p)
        aG, Hdot, r_contact, slip = disk_by_hand(x, xdot, v)
        scale = max(1.0, v["m"] * v["g"])
        np.testing.assert_allclose(slip[:2], 0.0, atol=1e-12)        # the state rolls
        F = v["m"] * (aG + np.array([0.0, 0.0, v["g"]]))             # contact force on the disk
        np.testing.assert_allclose(lam, F[:2], rtol=TOL, atol=TOL * scale)
        np.testing.assert_allclose(Hdot, np.cross(r_contact, F), rtol=TOL, atol=TOL * scale)


# --- drift, stabilization and energy ------------------------------------------------------------------------
def _run(ss, p, x0, **kw):
    res = cl.simulate(ss, x0, (0.0, 10.0), p=p, t_eval=np.linspace(0.0, 10.0, 201), **kw)
    resid = np.max(np.abs(np.array([res.outputs[k] for k in ss.residual_names])), axis=0)
    return res, resid


@functools.cache
def four_bar_runs():
    _, _, ss = four_bar()
    p = ss.params()
    x0 = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), p)
    return {kind: _run(ss.stabilized(kind), p, x0, rtol=1e-10, atol=1e-12)
            for kind in (None, "baumgarte", "projection")}, ss, p, x0


@pytest.mark.parametrize("kind", ["baumgarte", "projection"])
def test_four_bar_stabilized_residuals_stay_below_1e_9_over_10_s(kind):
    runs, *_ = four_bar_runs()
    res, resid = runs[kind]
    assert res.success and res.status == 0 and res.t[-1] == 10.0
    assert resid.max() < TOL, f"{kind}: residual {resid.max():.3g}"


def test_four_bar_residuals_grow_without_stabilization():
    _, _, ss = four_bar()
    p = ss.params()
    x0 = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), p)
    res, resid = _run(ss.stabilized(None), p, x0)          # default tolerances
    _, stab = _run(ss.stabilized("baumgarte"), p, x0)
    assert resid[-1] > 1e-7 and resid[-1] > 100 * resid[10], f"no visible drift: {resid[[10, -1]]}"
    assert stab.max() < resid[-1] / 10          # same tolerances, Baumgarte: no drift


@pytest.mark.parametrize("kind", ["baumgarte", "projection"])
def test_undamped_four_bar_conserves_energy_to_1e_7_over_10_s(kind):
    runs, *_ = four_bar_runs()
    res, _ = runs[kind]
    assert np.ptp(res.energy) < 1e-7, f"{kind}: energy drifts {np.ptp(res.energy):.3g} J"
    assert np.ptp(res.kinetic) > 1.0          # it does move: energy goes back and forth


def test_rolling_disk_nonholonomic_residual_with_and_without_stabilization():
    """At loose tolerances the no-slip residual grows; projection holds it at rounding level."""
    _, _, ss = rolling_disk()
    p = ss.params()
    x0 = ss.project(0.0, np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 8.0, 0.0, 0.0]), p)
    tol = dict(rtol=1e-6, atol=1e-8)
    res, stab = _run(ss.stabilized("projection"), p, x0, **tol)
    _, free = _run(ss.stabilized(None), p, x0, **tol)
    assert res.success and stab.max() < TOL
    assert free[-1] > 1e-8 and free[-1] > 5 * free[10], f"no visible drift: {free[[10, -1]]}"
    assert np.ptp(res.energy) < 1e-6 * abs(res.energy[0])       # rolling without slip: no work


# --- singular configurations and bad input -------------------------------------------------------------------
def test_a_singular_constraint_jacobian_stops_with_the_time_and_the_configuration():
    _, _, ss = four_bar()
    # L3 = 0.6: the linkage can lie flat along the ground, A-B-C-P collinear: J has rank 1
    p = ss.params(L3=0.6, a3=0.3)
    x = np.array([0.0, 0.0, np.pi, 0.5, -0.5, 0.0])
    with pytest.raises(ConstraintSingularityError, match=r"constraint Jacobian \(rank 1 of 2"):
        ss.rhs(0.0, x, None, p)
    with pytest.raises(SimulationError) as err:
        cl.simulate(ss, x, (0.0, 1.0), p=p)
    assert err.value.cause == "singular constraint Jacobian" and err.value.time == 0.0
    assert "t = 0 s" in str(err.value) and "q3 = 3.14159" in str(err.value)


def test_a_constrained_model_simulates_through_statespace_and_forwards_events():
    _, eom, ss = four_bar()
    x0 = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), ss.params())

    def crank_horizontal(t, x):
        return x[0]
    crank_horizontal.terminal = True
    crank_horizontal.direction = -1
    res = cl.simulate(ss, x0, (0.0, 10.0), events=crank_horizontal)
    assert res.status == 1 and res.success and len(res.t_events[0]) == 1
    assert abs(res.x_events[0][0][0]) < 1e-9 and res.t[-1] == pytest.approx(res.t_events[0][0])


def test_statespace_refuses_bad_equations_with_their_message():
    x, y = me.dynamicsymbols("x y")
    lam = me.dynamicsymbols("lambda")
    m = sp.Symbol("m")
    tt = cl.eom.t
    q, u = [x, y], [x.diff(tt), y.diff(tt)]
    E = [m * x.diff(tt, 2) + lam * x, m * y.diff(tt, 2) - lam]
    with pytest.raises(StateSpaceError, match="2 equations and 0 constraints .* for 2 accelerations "
                                              "and 1 unknowns"):
        statespace(E, q, u, unknowns=[lam])
    with pytest.raises(StateSpaceError, match="not linear in the accelerations"):
        statespace([E[0] * x.diff(tt, 2), E[1]], q, u, holonomic=[y - x**2 / 2], unknowns=[lam])
    k = me.dynamicsymbols("k")
    with pytest.raises(StateSpaceError, match=r"contain k, which are neither"):
        statespace([E[0] + k, E[1]], q, u, holonomic=[y - x**2 / 2], unknowns=[lam])
    with pytest.raises(ValueError, match="unknown stabilization 'drift'"):
        statespace(E, q, u, holonomic=[y], unknowns=[lam], stabilization="drift")
    with pytest.raises(ValueError, match=r"alpha \(1/s\) must be positive"):
        statespace(E, q, u, holonomic=[y], unknowns=[lam], alpha=-1)
    with pytest.raises(TypeError, match="give the coordinates q and speeds u"):
        statespace(E)
    ss = statespace(E, q, u, holonomic=[y - x**2 / 2], unknowns=[lam])
    with pytest.raises(KeyError, match=r"no default for \['m'\]"):
        ss.params()
    with pytest.raises(KeyError, match="has no parameter 'M'"):
        ss.params(M=1.0)


def test_general_equations_give_the_bead_on_a_parabola():
    """Equations given as expressions: the normal force of a bead at rest at the bottom is m g."""
    x, y = me.dynamicsymbols("x y")
    lam = me.dynamicsymbols("lambda")
    m, g = sp.symbols("m g")
    tt = cl.eom.t
    E = [m * x.diff(tt, 2) + lam * x, m * y.diff(tt, 2) + m * g - lam]
    ss = statespace(E, [x, y], [x.diff(tt), y.diff(tt)], holonomic=[y - x**2 / 2], unknowns=[lam],
                    defaults={"m": 2.0, "g": 9.81})
    xdot, z = ss.solve(0.0, np.zeros(4), None, ss.params())
    assert xdot.tolist() == [0.0, 0.0, 0.0, 0.0] and z[0] == pytest.approx(2.0 * 9.81)
    assert ss.operations["generated"] > 0 and ss.operations["equations"] > 0


def test_outputs_asked_for_are_evaluated_with_the_accelerations_and_multipliers():
    system, eom, ss = four_bar()
    q3 = system.q[2]
    lam = eom.augmented.multipliers
    asked = statespace(eom, defaults=FOUR_BAR, stabilization=None,
                       outputs={"q3_ddot": q3.diff(cl.eom.t, 2), "pin_force": sp.sqrt(lam.dot(lam))})
    assert asked.output_names == ["lambda1", "lambda2", "phi1", "phi2", "phi1_dot", "phi2_dot",
                                  "q3_ddot", "pin_force"]
    p = asked.params()
    x = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), p)
    xdot, z = asked.solve(0.0, x, None, p)
    out = asked.outputs(0.0, x, None, p)
    assert out["q3_ddot"] == pytest.approx(xdot[5], rel=1e-12)
    assert out["pin_force"] == pytest.approx(np.hypot(*z), rel=1e-12)


def test_a_catalogue_model_brings_its_declared_outputs():
    model = cl.single_pendulum(friction=True, torque=True)
    ss, f = statespace(model), cl.codegen.numeric(model)
    assert ss.extra_names == f.output_names == ["R_x", "R_y", "v_tip"]
    p, x, r = ss.params(), np.array([0.7, -1.3]), np.array([0.4])
    np.testing.assert_allclose(ss.rhs(0.0, x, r, p), f.rhs(0.0, x, r, p), rtol=1e-12)
    got, want = ss.outputs(0.0, x, r, p), f.outputs(0.0, x, r, p)
    for k in want:
        assert got[k] == pytest.approx(want[k], rel=1e-12, abs=1e-12)


def test_a_constrained_eom_is_simulated_through_its_statespace():
    _, eom, ss = four_bar()
    x0 = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), ss.params())
    res = cl.simulate(eom, x0, (0.0, 1.0), p=FOUR_BAR, t_eval=[0.5, 1.0])
    ref = cl.simulate(ss, x0, (0.0, 1.0), t_eval=[0.5, 1.0])
    assert res.state_names == tuple(ss.state_names) and "lambda1" in res.outputs
    np.testing.assert_allclose(res.x, ref.x, rtol=1e-12, atol=1e-12)
    heavy = eom.subs({eom.parameters[-2]: 2 * eom.parameters[-2]})     # m2 -> 2 m2
    assert eom.parameters[-2].name == "m2" and heavy.parameters == eom.parameters
    assert heavy.augmented.mass_matrix.has(eom.parameters[-2])
    p2 = {**FOUR_BAR, "m2": 2 * FOUR_BAR["m2"]}
    np.testing.assert_allclose(statespace(heavy).rhs(0.0, x0, None, ss.params(FOUR_BAR)),
                               ss.rhs(0.0, x0, None, ss.params(p2)), rtol=1e-12)


def test_reaction_forces_as_unknowns_reproduce_the_compound_pendulum():
    """Newton-Euler of one link in Cartesian coordinates with the pivot force as unknowns; the
    pivot as two holonomic constraints. theta'' and the force match the catalogue model."""
    tt = cl.eom.t
    x, y, th = me.dynamicsymbols("x y theta")
    Rx, Ry = me.dynamicsymbols("R_x R_y")
    m, a, inertia, g = sp.symbols("m a I g")
    E = [m * x.diff(tt, 2) - Rx, m * y.diff(tt, 2) - Ry + m * g,
         inertia * th.diff(tt, 2) + a * sp.sin(th) * Ry + a * sp.cos(th) * Rx]
    q = [x, y, th]
    ss = statespace(E, q, [v.diff(tt) for v in q], unknowns=[Rx, Ry],
                    holonomic=[x - a * sp.sin(th), y + a * sp.cos(th)], parameters=[m, a, inertia, g])
    model = cl.single_pendulum()
    f, p = cl.codegen.numeric(model), model.parameter_values()
    v = model.defaults()
    rng = np.random.default_rng(6)
    for _ in range(10):
        th0, w = rng.uniform(-np.pi, np.pi), rng.uniform(-3, 3)
        s, c = np.sin(th0), np.cos(th0)
        state = np.array([v["a"] * s, -v["a"] * c, th0, v["a"] * c * w, v["a"] * s * w, w])
        xdot, R = ss.solve(0.0, state, None, [v["m"], v["a"], v["I"], v["g"]])
        ref = f.outputs(0.0, np.array([th0, w]), None, p)
        assert xdot[5] == pytest.approx(f.rhs(0.0, np.array([th0, w]), None, p)[1], rel=1e-12)
        np.testing.assert_allclose(R, [ref["R_x"], ref["R_y"]], rtol=1e-11, atol=1e-12)
    # the moment equation first: a zero leading pivot, which the straight-line elimination hands
    # to LAPACK's pivoted LU; the same answer
    swapped = statespace([E[2], E[0], E[1]], q, [v.diff(tt) for v in q], unknowns=[Rx, Ry],
                         holonomic=[x - a * sp.sin(th), y + a * sp.cos(th)],
                         parameters=[m, a, inertia, g])
    pv = [v["m"], v["a"], v["I"], v["g"]]
    assert swapped._fast(swapped._values(0.0, state, None, pv)) is None
    for got, want in zip(swapped.solve(0.0, state, None, pv), ss.solve(0.0, state, None, pv),
                         strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_a_massless_bead_is_a_singular_mass_matrix_not_a_singular_jacobian():
    x, y, xd, yd, m, g = sp.symbols("x y x_dot y_dot m g")
    bead = cl.lagrange(m * (xd**2 + yd**2) / 2, m * g * y, ["x", "y"], constraints=[y - x**2 / 2])
    ss = statespace(bead, defaults={"m": 0.0, "g": 9.81})
    with pytest.raises(ConstraintSingularityError, match="the mass matrix is singular at t = 0"):
        ss.rhs(0.0, np.array([0.5, 0.125, 0.0, 0.0]), None, ss.params())
    with pytest.raises(SimulationError) as err:
        cl.simulate(ss, [0.5, 0.125, 0.0, 0.0], (0.0, 1.0))
    assert err.value.cause == "singular mass matrix"
    with pytest.raises(StateSpaceError, match=r"the outputs contain k"):
        statespace(bead, outputs={"bad": sp.Symbol("k") * x}, parameters=list(bead.parameters))


def test_codegen_numeric_refuses_constrained_equations_and_points_to_statespace():
    _, eom, _ = four_bar()
    for system in (eom, cl.four_bar()):
        with pytest.raises(ValueError, match=r"has constraints .*cl\.statespace\(model\).*"
                                             r"cl\.simulate\(model, x0, t_span\)"):
            cl.codegen.numeric(system)


@pytest.mark.parametrize("options", [{}, {"t_eval": np.linspace(0.0, 0.3, 7)},
                                     {"method": "ode4", "dt": 0.01}])
def test_projection_with_events_that_never_fire(options):
    """A projected run with events and no crossing ends normally with empty event arrays."""
    _, _, ss = four_bar()
    ss = ss.stabilized("projection")
    x0 = ss.project(0.0, np.array([0.8, 0.3, 1.5, 1.0, 0.0, 0.0]), ss.params())

    def never(t, x):
        return x[0] - 100.0
    never.terminal = True
    res = cl.simulate(ss, x0, (0.0, 0.3), events=[never, never], **options)
    assert res.status == 0 and res.success and res.t[-1] == pytest.approx(0.3)
    assert [te.shape for te in res.t_events] == [(0,), (0,)]
    assert [xe.shape for xe in res.x_events] == [(0, 6), (0, 6)]
    assert np.abs(res.outputs["phi1"]).max() < 1e-9


def test_a_model_goes_through_its_augmented_form_without_the_reduction():
    """statespace(model) needs only the multiplier form: model.eom (the reduced equations) is
    not formed, and the result equals the one through model.eom at random states."""
    lazy_model, eager_model = cl.four_bar(), cl.four_bar()
    lazy = statespace(lazy_model, backend="python")
    assert lazy_model._eom is None
    assert eager_model.eom.constrained   # formed first: the route through EOM.augmented
    eager = statespace(eager_model, backend="python")
    assert eager_model._eom is not None
    rng = np.random.default_rng(11)
    p = lazy.params()
    for _ in range(5):
        x = lazy.project(0.0, np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3)]), p)
        r = rng.uniform(-1, 1, 1)
        np.testing.assert_allclose(lazy.rhs(0.0, x, r, p), eager.rhs(0.0, x, r, p), rtol=1e-12,
                                   atol=1e-12)
        assert lazy.outputs(0.0, x, r, p) == pytest.approx(eager.outputs(0.0, x, r, p),
                                                           rel=1e-10, abs=1e-12)
        assert lazy.energy(x, p) == pytest.approx(eager.energy(x, p), rel=1e-12)


def test_the_compiled_saddle_point_solve_equals_the_python_one():
    from course_lib.codegen.compiled import compiler_available
    if not compiler_available():
        pytest.skip("no C compiler")
    _, eom, _ = four_bar()
    py = statespace(eom, defaults=FOUR_BAR, backend="python")
    c = statespace(eom, defaults=FOUR_BAR, backend="c")
    assert (py.backend, c.backend) == ("python", "c") and "def solve(" in py.source
    rng = np.random.default_rng(12)
    p = py.params()
    for _ in range(10):
        x = rng.uniform(-2, 2, 6)           # off the manifold too: Baumgarte's terms act
        for got, want in zip(c.solve(0.0, x, None, p), py.solve(0.0, x, None, p), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    # a singular constraint Jacobian: the C reports it, the diagnosis is the same
    ps = c.params(L3=0.6, a3=0.3)
    with pytest.raises(ConstraintSingularityError, match=r"constraint Jacobian \(rank 1 of 2"):
        c.rhs(0.0, np.array([0.0, 0.0, np.pi, 0.5, -0.5, 0.0]), None, ps)
    with pytest.raises(ValueError, match="backend must be one of 'auto', 'python', 'c'"):
        statespace(eom, backend="fortran")
