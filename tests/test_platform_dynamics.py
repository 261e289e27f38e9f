"""Forward and inverse dynamics and computed-torque tracking of the parallel platforms.

Independent of the module: the actuator torques of a prescribed platform motion are computed
here by Newton-Euler of every body (platform, last links, proximal links or sliders), the passive
joints' accelerations written out from the loop geometry; the inverse dynamics' torques are fed
to the forward simulation, which must reproduce the trajectory; forward then inverse dynamics
returns the constant torques simulated; a parallel singularity is located by the concurrency of
the last links' lines (not by det A) and the torques grow like 1/distance to it. Energy drift and
residuals of free motion, and the work balance under constant inputs, are in test_parallel.py.
"""
import functools

import numpy as np
import pytest

import course_lib as cl
from course_lib import platform_dynamics as pd
from course_lib.kinematics import parallel as pk
from course_lib.models import parallel as pm

BUILDERS = {"3-RRR": pm.three_rrr, "3-PRR": pm.three_prr, "3-RPR": pm.three_rpr}
# a motion of all three pose coordinates, inside every default workspace
SEGMENT = pd.Segment([0.01, -0.01, 0.05], [-0.02, 0.015, -0.1], 1.0)


@functools.cache
def dyn(name):
    return pd.dynamics(BUILDERS[name]())


def unit(a):
    return np.array([np.cos(a), np.sin(a)])


def perp(v):
    return np.array([-v[1], v[0]])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def newton_euler(name, pose, twist, accel, qa, qa_dot, qa_ddot, v):
    """Actuator torques (forces) and passive accelerations psi'' by Newton-Euler of each body.

    f_i is the force of leg i on the platform at B_i. Platform: mp p'' = sum f_i,
    Ip phi'' = sum (R b_i) x f_i. The leg's last link (3-RRR, 3-PRR) about its pivot C_i, or the
    whole leg (3-RPR) about A_i: (B_i - P_i) x (-f_i) = sum of I w' + (G - P) x m a_G. These six
    equations give f; the first body's equation gives the input.
    """
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    rows, rhs, legs = [], [], []
    for i in range(3):
        A = np.array([v[f"xA{i + 1}"], v[f"yA{i + 1}"]])
        Rb = R @ np.array([v[f"xb{i + 1}"], v[f"yb{i + 1}"]])
        B = pose[:2] + Rb
        dB = twist[:2] + twist[2] * perp(Rb)
        ddB = accel[:2] + accel[2] * perp(Rb) - twist[2] ** 2 * Rb
        if name == "3-RPR":
            rho = np.hypot(*(B - A))
            d = (B - A) / rho
            rho_dot, psi_dot = d @ dB, perp(d) @ dB / rho
            psi_ddot = (perp(d) @ ddB - 2 * rho_dot * psi_dot) / rho
            rho_ddot = d @ ddB + rho * psi_dot ** 2
            aG1 = v["a1"] * (psi_ddot * perp(d) - psi_dot ** 2 * d)
            aG2 = (rho_ddot * d + 2 * rho_dot * psi_dot * perp(d)
                   + (rho - v["a2"]) * (psi_ddot * perp(d) - psi_dot ** 2 * d))
            pivot = A
            moment = ((v["I1"] + v["I2"]) * psi_ddot + v["m1"] * cross(v["a1"] * d, aG1)
                      + v["m2"] * cross((rho - v["a2"]) * d, aG2))
            legs.append(dict(d=d, aG2=aG2, psi_ddot=psi_ddot, rho_ddot=rho_ddot))
        else:
            if name == "3-RRR":
                e = unit(qa[i])
                C = A + v["L1"] * e
                dC = v["L1"] * qa_dot[i] * perp(e)
                ddC = v["L1"] * (qa_ddot[i] * perp(e) - qa_dot[i] ** 2 * e)
            else:
                e = unit(v[f"alpha{i + 1}"])
                C, dC, ddC = A + qa[i] * e, qa_dot[i] * e, qa_ddot[i] * e
            d = (B - C) / v["L2"]
            psi_dot = perp(d) @ (dB - dC) / v["L2"]
            psi_ddot = perp(d) @ (ddB - ddC) / v["L2"]
            aG2 = ddC + v["a2"] * (psi_ddot * perp(d) - psi_dot ** 2 * d)
            pivot = C
            moment = v["I2"] * psi_ddot + v["m2"] * cross(v["a2"] * d, aG2)
            legs.append(dict(A=A, C=C, e=e, aG2=aG2, psi_ddot=psi_ddot))
        row = np.zeros(6)
        arm = B - pivot
        row[2 * i: 2 * i + 2] = [-arm[1], arm[0]]          # arm x f_i
        rows.append(row)
        rhs.append(-moment)
    for k in range(2):                                       # mp p'' = sum f_i
        row = np.zeros(6)
        row[k::2] = 1.0
        rows.append(row)
        rhs.append(v["mp"] * accel[k])
    row = np.zeros(6)
    for i in range(3):
        Rb = R @ np.array([v[f"xb{i + 1}"], v[f"yb{i + 1}"]])
        row[2 * i: 2 * i + 2] = [-Rb[1], Rb[0]]
    rows.append(row)
    rhs.append(v["Ip"] * accel[2])
    f = np.linalg.solve(np.array(rows), np.array(rhs)).reshape(3, 2)
    r = np.zeros(3)
    for i, leg in enumerate(legs):
        if name == "3-RPR":       # the rod along the leg: m2 aG2.d = F - f.d
            r[i] = v["m2"] * leg["aG2"] @ leg["d"] + f[i] @ leg["d"]
            continue
        h = v["m2"] * leg["aG2"] + f[i]                      # force of the first body on the link
        if name == "3-RRR":
            r[i] = (v["I1"] + v["m1"] * v["a1"] ** 2) * qa_ddot[i] + cross(leg["C"] - leg["A"], h)
        else:
            r[i] = v["ms"] * qa_ddot[i] + leg["e"] @ h
    return r, np.array([leg["psi_ddot"] for leg in legs])


@pytest.mark.parametrize("name", BUILDERS)
@pytest.mark.parametrize("trajectory", [SEGMENT, pd.Circle(center=(0.005, 0.0), radius=0.04,
                                                            period=1.5, phi=0.03)],
                         ids=["segment", "circle"])
def test_inverse_dynamics_matches_newton_euler_of_each_body(name, trajectory):
    d = dyn(name)
    p = d.params(mp=0.4, Ip=9e-4, a2=0.07)
    v = dict(zip(d.statespace.parameter_names, p, strict=True))
    g = d.geometry(p)
    times = np.linspace(0.0, 1.0, 8)[1:-1]     # the segment's rest ends excluded: moving
    inv = pd.inverse_dynamics(d, trajectory, times, p=p)
    assert inv.r.shape == (6, 3) and inv.multipliers.shape == (6, 6)
    for k, t in enumerate(times):
        pose, twist, accel = trajectory(t)
        qa = pk.inverse_kinematics(g, pose)
        rates = pk.joint_rates(g, pose, qa, twist, accel)
        r, psi_ddot = newton_euler(name, pose, twist, accel, qa, rates.qdot, rates.qddot, v)
        scale = np.abs(r).max()
        assert scale > 1e-4                                  # torques are needed: it moves
        np.testing.assert_allclose(inv.r[k], r, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(inv.x[k, :3], qa, atol=1e-12)
        np.testing.assert_allclose(inv.accelerations[k, :3], rates.qddot, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(inv.passive[k, 2], psi_ddot, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(inv.accelerations[k, 6:], accel, rtol=1e-9, atol=1e-12)


def test_inverse_dynamics_torques_drive_the_forward_simulation_along_the_trajectory():
    d = dyn("3-RRR")
    p = d.params()
    traj = pd.Circle(radius=0.05, period=2.0)

    def feedforward(t, x):        # open loop: the torques of the prescribed motion, not of x
        return pd.inverse_dynamics(d, traj, [t], p=p).r[0]

    pose0, twist0, _ = traj(0.0)
    t = np.linspace(0.0, 1.0, 21)
    res = d.simulate(pose0, (0.0, 1.0), twist=twist0, inputs=feedforward, p=p, t_eval=t,
                     rtol=1e-9, atol=1e-11)
    want = np.array([traj(tk)[0] for tk in t])
    assert np.abs(res.q[:, 6:9] - want).max() < 1e-6
    # the passive joints move as the inverse dynamics says
    inv = pd.inverse_dynamics(d, traj, t, p=p)
    np.testing.assert_allclose(res.q[:, 3:6], inv.passive[:, 0], atol=1e-6)
    np.testing.assert_allclose(res.r, inv.r, rtol=1e-6, atol=1e-9 * np.abs(inv.r).max())
    # without the torques the platform coasts off the circle
    free = d.simulate(pose0, (0.0, 1.0), twist=twist0, p=p, t_eval=t, rtol=1e-6)
    assert np.abs(free.q[:, 6:8] - want[:, :2]).max() > 0.01


def test_forward_then_inverse_dynamics_returns_the_constant_torques():
    d = dyn("3-RRR")
    p = d.params()
    r = np.array([0.004, -0.002, 0.003])
    t = np.linspace(0.0, 0.8, 9)
    res = d.simulate([0.01, 0.0, 0.1], (0.0, 0.8), inputs=r, p=p, t_eval=t, rtol=1e-11,
                     atol=1e-13)
    assert np.ptp(res.q[:, 8]) > 0.05                      # it turns

    def sampled(tk):
        x = res.x[np.argmin(np.abs(res.t - tk))]
        accel = d.statespace.rhs(tk, x, r, p)[15:18]
        return x[6:9], x[15:18], accel

    inv = pd.inverse_dynamics(d, sampled, t, p=p, mode=pk.working_mode(d.geometry(p),
                                                                      res.q[0, 6:9], res.q[0, :3]))
    # the simulated states lie on the loops to ~1e-10, so the torques come back to about that
    np.testing.assert_allclose(inv.r, np.tile(r, (len(t), 1)), atol=1e-7)


# the default 3-PRR's 5 cm circle touches a serial singularity (a link normal to its guide, at
# (0, -0.05)), where no finite joint rate follows it: it gets a 3 cm circle
@pytest.mark.parametrize("name, space, radius", [("3-RRR", "task", 0.05), ("3-RRR", "joint", 0.05),
                                                 ("3-PRR", "task", 0.03)])
def test_tracking_controller_keeps_the_platform_within_1_mm_of_a_circle(name, space, radius):
    d = dyn(name)
    circle = pd.Circle(center=(0.0, 0.0), radius=radius, period=2.0)
    # the controller's model is wrong (platform 30 % lighter): the PD part has work to do
    ctrl = pd.computed_torque(d, circle, kp=400.0, space=space, p=d.params(mp=0.7 * d.params()[
        d.statespace.parameter_names.index("mp")]))
    assert ctrl.kd == pytest.approx(40.0)
    t = np.linspace(0.0, 2.0, 201)
    # starting 1 cm inside the circle, at rest; the error decays like (1 + 20 t) exp(-20 t)
    res = d.simulate([radius - 0.01, 0.0, 0.0], (0.0, 2.0), inputs=ctrl, t_eval=t, rtol=1e-8,
                     atol=1e-10)
    want = np.array([circle(tk)[0] for tk in t])
    err = np.hypot(*(res.q[:, 6:8] - want[:, :2]).T)
    assert err[0] == pytest.approx(0.01, abs=1e-9)
    after = t >= 0.5
    assert err[after].max() < 1e-3
    assert np.abs(res.q[after, 8]).max() < 1e-2              # orientation held too
    distance = np.hypot(res.q[after, 6], res.q[after, 7])
    assert np.abs(distance - radius).max() < 1e-3             # it does go round
    assert np.ptp(np.unwrap(np.arctan2(res.q[:, 7], res.q[:, 6]))) > 1.9 * np.pi
    worst = max(np.abs(d.statespace.residuals(tk, x, d.params())).max()
                for tk, x in zip(res.t, res.x, strict=True))
    assert worst < 1e-9


def test_weak_gains_do_not_track_within_1_mm():
    """The 1 mm claim is the controller's doing: with a soft PD and the wrong model it fails."""
    d = dyn("3-RRR")
    circle = pd.Circle(radius=0.05, period=2.0)
    mp = d.params()[d.statespace.parameter_names.index("mp")]
    ctrl = pd.computed_torque(d, circle, kp=1.0, space="task", p=d.params(mp=0.2 * mp))
    t = np.linspace(0.5, 2.0, 31)
    res = d.simulate([0.04, 0.0, 0.0], (0.0, 2.0), inputs=ctrl, t_eval=t, rtol=1e-6)
    want = np.array([circle(tk)[0] for tk in t])
    assert np.hypot(*(res.q[:, 6:8] - want[:, :2]).T).max() > 1e-3


def concurrency(g, pose, q):
    """Distance of the intersection of the last links' lines 1 and 2 from line 3 [m]."""
    pts = pk.leg_points(g, pose, q)
    C, B = pts["C"], pts["B"]
    dirs = (B - C) / np.linalg.norm(B - C, axis=1)[:, None]
    s = np.linalg.solve(np.column_stack([dirs[0], -dirs[1]]), C[1] - C[0])
    X = C[0] + s[0] * dirs[0]
    return abs(cross(dirs[2], X - C[2]))


def test_torques_blow_up_approaching_a_parallel_singularity():
    d = dyn("3-RRR")
    p = d.params()
    g = d.geometry(p)
    crossing = pd.through_parallel_singularity(d)
    pose_s = crossing.singular_pose
    # independent: at the singular pose the three distal links' lines meet in one point
    assert concurrency(g, pose_s, pk.inverse_kinematics(g, pose_s)) < 1e-9
    assert concurrency(g, [0.0, 0.0, 0.0], pk.inverse_kinematics(g, [0.0, 0.0, 0.0])) > 1e-2
    seg, ts = crossing.segment, crossing.t_singular
    np.testing.assert_allclose(seg(ts)[0], pose_s, atol=1e-12)
    gaps = np.array([1e-1, 1e-2, 1e-3, 1e-4])
    inv = pd.inverse_dynamics(d, seg, ts - gaps * seg.duration)
    size = np.abs(inv.r).max(1)
    # the platform's rate and acceleration stay bounded, the torques grow like 1/gap
    assert np.all(np.diff(size) > 0)
    np.testing.assert_allclose(size[2:] / size[1:-1], 10.0, rtol=0.1)   # the 1/gap regime
    assert size[-1] > 1e3 * np.abs(pd.inverse_dynamics(d, seg, [0.3 * ts]).r).max()
    assert np.all(np.diff(inv.parallel_measure) < 0)
    with pytest.raises(pd.PlatformDynamicsError, match="parallel singularity"):
        pd.inverse_dynamics(d, seg, [ts])


def test_bad_input_is_refused_with_a_clear_message():
    d = dyn("3-RRR")
    with pytest.raises(TypeError, match="needs a parallel-platform model"):
        pd.dynamics(cl.single_pendulum())
    with pytest.raises(pd.PlatformDynamicsError, match="space must be one of"):
        pd.computed_torque(d, pd.Circle(), space="cartesian")
    with pytest.raises(pd.PlatformDynamicsError, match="kp .* must be a positive number"):
        pd.computed_torque(d, pd.Circle(), kp=-1.0)
    with pytest.raises(pk.WorkingModeError, match="not a working mode"):
        pd.computed_torque(d, pd.Circle(), mode=(2, 1, 1))
    with pytest.raises(pd.PlatformDynamicsError, match="trajectory must be a callable"):
        pd.inverse_dynamics(d, [0.0, 0.0, 0.0], [0.0])
    with pytest.raises(pd.PlatformDynamicsError, match="must return .pose, twist, accel"):
        pd.inverse_dynamics(d, lambda t: [0.0, 0.0], [0.0])
    with pytest.raises(pd.PlatformDynamicsError, match="pose at t = 0 must be 3 finite numbers"):
        pd.inverse_dynamics(d, lambda t: [0.0, 0.0, 0.0], [0.0])
    with pytest.raises(pd.PlatformDynamicsError, match="twist at t = 0 must be 3 finite"):
        pd.inverse_dynamics(d, lambda t: ([0, 0, 0], [0, np.nan, 0], [0, 0, 0]), [0.0])
    with pytest.raises(pd.PlatformDynamicsError, match="radius .* must be a positive number"):
        pd.Circle(radius=0.0)
    with pytest.raises(pd.PlatformDynamicsError, match="p has 2 values"):
        pd.inverse_dynamics(d, pd.Circle(), [0.0], p=[1.0, 2.0])
    with pytest.raises(pk.UnreachablePoseError, match="is unreachable"):
        pd.inverse_dynamics(d, pd.Circle(radius=0.3), [0.0])
    with pytest.raises(TypeError, match="PlatformDynamics of dynamics"):
        pd.inverse_dynamics(d.statespace, pd.Circle(), [0.0])


def test_free_response_stops_with_a_message_at_the_workspace_edge_and_refuses_bad_input():
    """The 3-PRR under -0.5 N at each slider: a leg stretches (a serial singularity) and the run
    says so; bad options are refused with messages."""
    d = dyn("3-PRR")
    free = d.free_response([-0.5, -0.5, -0.5], 5.0, rtol=1e-8, atol=1e-10)
    assert free.stopped == "serial" and "edge of the workspace" in str(free)
    x = free.run.x_events[1][0]
    assert pk.singularity(d.geometry(), x[6:9], x[0:3]).serial_measure == pytest.approx(
        1e-2, abs=1e-6)
    calm = d.free_response([0.0, 0.0, 0.0], 0.2)          # at rest, no torque: no singularity
    assert calm.stopped is None and "no singularity" in str(calm)
    with pytest.raises(pd.PlatformDynamicsError, match="near must be a positive number"):
        d.free_response([0.0, 0.0, 0.0], 1.0, near=0.0)
    with pytest.raises(pd.PlatformDynamicsError, match="t_end must be a positive number"):
        d.free_response([0.0, 0.0, 0.0], -1.0)


def test_animate_platform_refuses_joints_of_another_path():
    poses = np.zeros((5, 3))
    with pytest.raises(ValueError, match="joints must be the actuated joints along the path"):
        cl.viz.platform.animate_platform(cl.models.three_rrr(), poses, joints=np.zeros((4, 3)))
