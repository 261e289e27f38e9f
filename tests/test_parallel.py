"""The parallel-platform models, checked against the kinematics library and hand derivations.

Independent of the model code: the legs' joint positions and the bodies' velocities are written
here from the geometry (kinetic and potential energy by hand); the gravity load of the reduced
equations is compared with the derivative of the potential energy along the constraint manifold
(forward kinematics of the kinematics library, central differences); the multipliers against
Newton-Euler of the platform; the cut-open tree (augmented form) against Pinocchio; a free
motion conserves energy and a driven one balances work and energy, both keeping all six loop
closures.
"""
import functools

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib.kinematics import parallel as pk
from course_lib.models import parallel as pm
from course_lib.models.coordinates import infer_kind

BUILDERS = {"3-RRR": pm.three_rrr, "3-PRR": pm.three_prr, "3-RPR": pm.three_rpr}


@functools.cache
def model(name, gravity=False):
    return BUILDERS[name](gravity=gravity)


@functools.cache
def statespace(name, gravity=False):
    return cl.statespace(model(name, gravity))


@functools.cache
def numeric(name, what, gravity=False):
    """One lambdified quantity of a model: "M", "F0" (reduced), "T", "V", "closures", "C1".."C3"."""
    m = model(name, gravity)
    q = list(m.q)
    qd = [qi.diff() for qi in q]
    ps = [p.symbol for p in m.parameters]
    args, expr = {
        "M": ([q, ps], lambda: m.eom.mass_matrix),
        # the reduced forcing at rest (speeds zero: a far smaller expression), and its input map
        "F0": ([q, list(m.inputs), ps], lambda: m.eom.forcing.xreplace(dict.fromkeys(qd, 0))),
        "T": ([q, qd, ps], lambda: m.kinetic_energy),
        "V": ([q, ps], lambda: m.potential_energy),
        "closures": ([q, ps], lambda: sp.Matrix(m.system.holonomic_constraints)),
    }.get(what) or ([q, ps], lambda: sp.Matrix(m.points[what]))
    return sp.lambdify(args, expr(), modules="numpy", cse=True)


def random_states(name, rng, count, *, gravity=False):
    m = model(name, gravity)
    g = pm.geometry(m)
    out = []
    while len(out) < count:
        pose = np.array([*rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.5, 0.5)])
        mode = g.working_modes[rng.integers(len(g.working_modes))]
        twist = rng.normal(size=3) * [0.05, 0.05, 0.5]
        try:
            x = pm.state(m, pose, twist, mode=mode)
        except pk.UnreachablePoseError:
            continue
        # away from singularities: there the reduced equations amplify rounding by 1/measure
        report = pk.singularity(g, pose, x[:3])
        if min(report.serial_measure, report.parallel_measure) > 0.05:
            out.append(x)
    return out


def unit(a):
    return np.array([np.cos(a), np.sin(a)])


def perp(v):
    return np.array([-v[1], v[0]])


def by_hand(name, x, p, gravity=False):
    """Joint positions, kinetic and potential energy from the state, written out per body."""
    v = dict(zip(model(name, gravity).parameter_names, p, strict=True))
    q, qd = x[:9], x[9:]
    qa, psi, pose = q[:3], q[3:6], q[6:]
    wa, wpsi, twist = qd[:3], qd[3:6], qd[6:]
    T = 0.5 * v["mp"] * twist[:2] @ twist[:2] + 0.5 * v["Ip"] * twist[2] ** 2
    heights = [(v["mp"], pose[1])]
    C, B = [], []
    for i in range(3):
        A = np.array([v[f"xA{i + 1}"], v[f"yA{i + 1}"]])
        d = unit(psi[i])
        if name == "3-RRR":
            e = unit(qa[i])
            Ci, vC = A + v["L1"] * e, v["L1"] * wa[i] * perp(e)
            vG1 = v["a1"] * wa[i] * perp(e)
            T += 0.5 * v["m1"] * vG1 @ vG1 + 0.5 * v["I1"] * wa[i] ** 2
            heights.append((v["m1"], (A + v["a1"] * e)[1]))
            Bi = Ci + v["L2"] * d
            G2, vG2 = Ci + v["a2"] * d, vC + v["a2"] * wpsi[i] * perp(d)
        elif name == "3-PRR":
            u = unit(v[f"alpha{i + 1}"])
            Ci, vC = A + qa[i] * u, wa[i] * u
            T += 0.5 * v["ms"] * wa[i] ** 2
            heights.append((v["ms"], Ci[1]))
            Bi = Ci + v["L2"] * d
            G2, vG2 = Ci + v["a2"] * d, vC + v["a2"] * wpsi[i] * perp(d)
        else:
            Ci = A
            vG1 = v["a1"] * wpsi[i] * perp(d)
            T += 0.5 * v["m1"] * vG1 @ vG1 + 0.5 * v["I1"] * wpsi[i] ** 2
            heights.append((v["m1"], (A + v["a1"] * d)[1]))
            Bi = A + qa[i] * d
            G2 = A + (qa[i] - v["a2"]) * d
            vG2 = wa[i] * d + (qa[i] - v["a2"]) * wpsi[i] * perp(d)
        T += 0.5 * v["m2"] * vG2 @ vG2 + 0.5 * v["I2"] * wpsi[i] ** 2
        heights.append((v["m2"], G2[1]))
        C.append(Ci)
        B.append(Bi)
    V = v.get("g", 0.0) * sum(m * h for m, h in heights)
    return dict(C=np.array(C), B=np.array(B), T=T, V=V)


def platform_joints(name, pose, p):
    v = dict(zip(model(name).parameter_names, p, strict=False))   # g, if any, comes last
    b = np.array([[v[f"xb{i}"], v[f"yb{i}"]] for i in (1, 2, 3)])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pose[:2] + b @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("name", BUILDERS)
def test_coordinates_constraints_and_inputs_are_declared(name):
    m = model(name)
    act = "theta" if name == "3-RRR" else "rho"
    assert [str(c) for c in m.q] == [f"{act}{i}(t)" for i in (1, 2, 3)] + [
        "psi1(t)", "psi2(t)", "psi3(t)", "x(t)", "y(t)", "phi(t)"]
    assert m.n_dof == 3 and len(m.system.holonomic_constraints) == 6
    assert list(m.system.q_ind) == list(m.q[:3])
    assert [str(r) for r in m.inputs] == [f"{'tau' if name == '3-RRR' else 'F'}{i}(t)"
                                          for i in (1, 2, 3)]
    assert m.gravity is None and "g" not in m.parameter_names
    assert model(name, True).parameter_names[-1] == "g"
    kinds = [c.kind for c in m.coordinates]
    assert kinds == ["angle" if name == "3-RRR" else "length"] * 3 + ["angle"] * 3 + [
        "length", "length", "angle"]
    assert m.coordinate("phi").display_unit() == "deg" and m.coordinate("x").unit == "m"
    assert kinds == [infer_kind(m.system, q) for q in m.q]   # what the kinematics say, too
    assert all(c.description for c in m.coordinates)
    units = {p.name: p.unit for p in m.parameters}
    assert units["mp"] == "kg" and units["Ip"] == "kg m^2" and units["xA1"] == "m"


@pytest.mark.parametrize("name", BUILDERS)
def test_loop_closures_agree_with_the_kinematics_library(name):
    m = model(name)
    p = m.parameter_values()
    rng = np.random.default_rng(1)
    for x in random_states(name, rng, 8):
        hand = by_hand(name, x, p)
        np.testing.assert_allclose(hand["B"], platform_joints(name, x[6:9], p), atol=1e-12)
        assert np.abs(numeric(name, "closures")(x[:9], p)).max() < 1e-12
        for i in range(3):
            np.testing.assert_allclose(numeric(name, f"C{i + 1}")(x[:9], p).ravel(),
                                       hand["C"][i], atol=1e-12)
        bent = x[:9].copy()
        bent[0] += 0.01                      # actuated joint moved, platform not: loop opened
        assert np.abs(numeric(name, "closures")(bent, p)).max() > 1e-4
    # the same joints through the forward kinematics: the start pose is one assembly mode
    g = pm.geometry(m)
    x = random_states(name, rng, 1)[0]
    fk = pk.forward_kinematics(g, x[:3])
    assert np.abs(fk.nearest(x[6:9]) - x[6:9]).max() < 1e-9


@pytest.mark.parametrize("name", BUILDERS)
def test_kinetic_energy_and_reduced_mass_matrix_match_a_hand_derivation(name):
    m = model(name)
    p = m.parameter_values(mp=0.35, I2=7e-4)
    rng = np.random.default_rng(2)
    for x in random_states(name, rng, 6):
        T_hand = by_hand(name, x, p)["T"]
        assert numeric(name, "T")(x[:9], x[9:], p) == pytest.approx(T_hand, rel=1e-12)
        M = numeric(name, "M")(x[:9], p)
        assert 0.5 * x[9:12] @ M @ x[9:12] == pytest.approx(T_hand, rel=1e-10)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", BUILDERS)
def test_gravity_load_is_the_gradient_of_the_potential_along_the_loops(name):
    """At rest and without inputs, forcing = -dV/dq_ind with V(q_ind) through the loops."""
    m, F_of = model(name, True), numeric(name, "F0", True)
    p = m.parameter_values()
    g = pm.geometry(m, p)
    rng = np.random.default_rng(3)
    x = random_states(name, rng, 1, gravity=True)[0]
    q0, pose0 = x[:3], x[6:9]
    mode = pk.working_mode(g, pose0, q0)

    def potential(qa):
        pose = pk.forward_kinematics(g, qa).nearest(pose0)
        return by_hand(name, pm.state(m, pose, mode=mode), p, gravity=True)["V"]

    h = 1e-6
    grad = np.array([(potential(q0 + h * e) - potential(q0 - h * e)) / (2 * h) for e in np.eye(3)])
    F = np.ravel(F_of(x[:9], np.zeros(3), p))
    np.testing.assert_allclose(F, -grad, rtol=1e-6, atol=1e-9)
    # and an input enters its own joint only: the reduced forcing at rest moves by r
    r = np.array([0.2, -0.1, 0.05])
    np.testing.assert_allclose(np.ravel(F_of(x[:9], r, p)) - F, r, atol=1e-12)


@pytest.mark.parametrize("name", BUILDERS)
def test_free_motion_conserves_energy_and_keeps_the_loops_closed(name):
    m = model(name)
    ss = statespace(name)
    p = ss.params()
    x0 = pm.state(m, [0.01, 0.0, 0.1], [0.05, -0.03, 0.4])
    # the initial speeds are consistent: the model's differentiated closures vanish
    assert np.abs(ss.residuals(0.0, x0, p)).max() < 1e-12
    res = cl.simulate(ss, x0, (0.0, 5.0), p=p, rtol=1e-10, atol=1e-12)
    assert res.success
    assert np.ptp(res.q[:, 6]) > 0.01                 # the platform does move
    assert np.abs(res.energy - res.energy[0]).max() < 1e-7 * max(1.0, res.energy[0])
    assert by_hand(name, x0, p)["T"] == pytest.approx(res.energy[0], rel=1e-12)
    worst = max(np.abs(ss.residuals(t, x, p)).max() for t, x in zip(res.t, res.x, strict=True))
    assert worst < 1e-9


def test_geometry_and_state_reject_bad_input():
    with pytest.raises(TypeError, match="gravity must be True or False"):
        pm.three_rrr(gravity="yes")
    with pytest.raises(TypeError, match="needs a parallel-platform model"):
        pm.geometry(cl.single_pendulum())
    with pytest.raises(pk.UnreachablePoseError, match="is unreachable"):
        pm.state(model("3-RRR"), [0.0, 0.3, 0.0])
    with pytest.raises(pk.WorkingModeError):
        pm.state(model("3-RPR"), [0.0, 0.0, 0.0], mode=(-1, 1, 1))
    with pytest.raises(cl.models.UnknownParameterError, match="Did you mean 'L1'"):
        pm.geometry(model("3-RRR"), {"l1": 0.3})


@pytest.mark.parametrize("name", BUILDERS)
def test_multipliers_are_the_pin_forces_newton_euler_of_the_platform(name):
    """The closures are leg end minus platform joint, so lambda_i is the platform's force on leg
    i at B_i: the platform moves under the reactions -lambda_i (and its weight)."""
    m = model(name, True)
    ss = statespace(name, True)
    p = ss.params()
    v = dict(zip(m.parameter_names, p, strict=True))
    rng = np.random.default_rng(5)
    for x in random_states(name, rng, 3, gravity=True):
        r = rng.normal(size=3) * (0.05 if name == "3-RRR" else 1.0)
        xdot, lam = ss.solve(0.0, x, r, p)
        forces = -np.asarray(lam).reshape(3, 2)       # on the platform, at its joints
        acc = xdot[15:18]                              # x'', y'', phi''
        arms = platform_joints(name, x[6:9], p) - x[6:8]
        np.testing.assert_allclose(v["mp"] * acc[:2], forces.sum(0) - [0.0, v["mp"] * v["g"]],
                                   rtol=1e-9, atol=1e-12)
        moment = np.sum(arms[:, 0] * forces[:, 1] - arms[:, 1] * forces[:, 0])
        assert v["Ip"] * acc[2] == pytest.approx(moment, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name, r", [("3-RRR", [0.004, -0.002, 0.003]),
                                     ("3-PRR", [0.05, -0.03, 0.02]),
                                     ("3-RPR", [0.05, -0.03, 0.02])])
def test_constant_inputs_work_energy_balance_under_gravity(name, r):
    """Forward dynamics under constant actuator torques or forces: the change of T + V equals
    the work of the inputs on the actuated joints (the passive joints and pins do none)."""
    m = model(name, True)
    ss = statespace(name, True)
    p = ss.params()
    res = cl.simulate(ss, pm.state(m, [0.01, 0.0, 0.1]), (0.0, 1.0), p=p, inputs=np.array(r),
                      rtol=1e-10, atol=1e-12, t_eval=np.linspace(0.0, 1.0, 2001))
    assert res.success and np.ptp(res.q[:, 7]) > 0.05        # it moves (falls, mostly)
    power = res.u[:, :3] @ np.array(r)
    work = np.concatenate([[0.0], np.cumsum((power[1:] + power[:-1]) / 2 * np.diff(res.t))])
    change = res.energy - res.energy[0]
    # trapezoidal work: accurate to ~1e-5 of the energy change; a wrong input map is off by O(1)
    assert np.abs(change - work).max() < 1e-4 * np.abs(change).max()
    worst = max(np.abs(ss.residuals(t, x, p)).max() for t, x in zip(res.t, res.x, strict=True))
    assert worst < 1e-9


def pinocchio_tree(pin, name, v):
    """The platform cut open at its joints, in Pinocchio: three two-body legs and a free planar
    platform (x, y sliders and a revolute). Joint coordinates: per leg the actuated joint and the
    passive joint relative to its parent body, then x, y, phi."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -v.get("g", 0.0), 0.0])

    def body(joint, mass, com, inertia):
        model.appendBodyToJoint(joint, pin.Inertia(mass, np.array([com, 0.0, 0.0]),
                                                   np.diag([inertia] * 3)), pin.SE3.Identity())

    for i in (1, 2, 3):
        at = pin.SE3(np.eye(3), np.array([v[f"xA{i}"], v[f"yA{i}"], 0.0]))
        if name == "3-RRR":
            j1 = model.addJoint(0, pin.JointModelRZ(), at, f"actuated{i}")
            body(j1, v["m1"], v["a1"], v["I1"])
            j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([v["L1"], 0, 0])),
                                f"elbow{i}")
        else:
            axis = np.array([np.cos(v[f"alpha{i}"]), np.sin(v[f"alpha{i}"]), 0.0])
            j1 = model.addJoint(0, pin.JointModelPrismaticUnaligned(axis), at, f"slider{i}")
            model.appendBodyToJoint(j1, pin.Inertia(v["ms"], np.zeros(3), np.zeros((3, 3))),
                                    pin.SE3.Identity())
            j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3.Identity(), f"pivot{i}")
        body(j2, v["m2"], v["a2"], v["I2"])
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "y")
    jphi = model.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "phi")
    body(jphi, v["mp"], 0.0, v["Ip"])
    return model


@pytest.mark.parametrize("name", ["3-RRR", "3-PRR"])
def test_cut_open_tree_agrees_with_pinocchio(name, pin):
    """The augmented form (constraints cut) is the open tree's: M = D^T M_pin D and
    forcing = D^T (tau - nle), D mapping our absolute angles to Pinocchio's joint angles."""
    m = model(name, True)
    aug = m.eom.augmented
    q = list(m.q)
    qd = [qi.diff() for qi in q]
    ps = [p.symbol for p in m.parameters]
    M_of = sp.lambdify([q, ps], aug.mass_matrix, modules="numpy", cse=True)
    F_of = sp.lambdify([q, qd, list(m.inputs), ps], aug.forcing, modules="numpy", cse=True)
    p = m.parameter_values(m1=0.2, I2=6e-4) if name == "3-RRR" else m.parameter_values(ms=0.4)
    v = dict(zip(m.parameter_names, p, strict=True))
    pm = pinocchio_tree(pin, name, v)
    data = pm.createData()
    D = np.zeros((9, 9))                      # pinocchio coordinates = D @ ours
    for i in range(3):
        D[2 * i, i] = 1.0
        D[2 * i + 1, 3 + i] = 1.0
        if name == "3-RRR":
            D[2 * i + 1, i] = -1.0            # the elbow angle is psi - theta
    D[6:, 6:] = np.eye(3)
    rng = np.random.default_rng(9)
    for x in random_states(name, rng, 3, gravity=True):
        qs, qds = x[:9], x[9:] + rng.normal(size=9)   # any speeds: the tree has no constraints
        r = rng.normal(size=3)
        qj, vj = D @ qs, D @ qds
        Mj = pin.crba(pm, data, qj)
        Mj = np.triu(Mj) + np.triu(Mj, 1).T
        nle = pin.nonLinearEffects(pm, data, qj, vj)
        tau = np.zeros(9)
        tau[0:6:2] = r                        # the inputs act on the actuated joints
        np.testing.assert_allclose(M_of(qs, p), D.T @ Mj @ D, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(np.ravel(F_of(qs, qds, r, p)), D.T @ (tau - nle), rtol=1e-9,
                                   atol=1e-12)
