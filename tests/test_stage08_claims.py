"""The numbers stage 08's solution states in its text and its rubric answers, computed again.

The workspace of the project's stroke (0.25-0.5 m) and its conditioning, and the computed-torque
tracking of the 5 cm circle with and without the unknown 0.1 kg payload: the error with the
exact model is at the integrator's tolerance, the payload's about the estimate the solution
gives (missing force over apparent mass over kp), and it halves when kp doubles."""
import numpy as np
import pytest

import course_lib as cl

pd = cl.platform_dynamics


@pytest.fixture(scope="module")
def dyn():
    return pd.dynamics(cl.three_rpr())


def _inside(g, phi):
    ws = cl.kinematics.workspace.workspace_map(g, phi=phi, n=120)
    return ws, np.where(ws.reachable, ws.inverse_condition, np.nan)


def test_the_workspace_and_its_conditioning_as_stated():
    g = cl.models.parallel.geometry(cl.three_rpr())
    g = cl.kinematics.parallel.ThreeRPR(g.base, g.platform, stroke=(0.25, 0.5))
    ws, inside = _inside(g, 0.0)
    assert round(1e4 * ws.area) == 545
    assert (round(np.nanmin(inside), 2), round(np.nanmax(inside), 2)) == (0.50, 0.73)
    X, Y = np.meshgrid(ws.x, ws.y)
    best = np.nanargmax(inside)
    assert np.hypot(X.flat[best], Y.flat[best]) < 0.01           # at the centre of the base
    turned, _ = _inside(g, 0.5)
    assert round(1e4 * turned.area) == 363


def _worst(dyn, kp, plant):
    circle = pd.Circle(center=(0.0, 0.0), radius=0.05, period=2.0)
    times = np.linspace(0.0, 2.0, 201)
    wanted = np.array([circle(t)[0] for t in times])
    run = dyn.simulate(wanted[0], (0.0, 2.0), twist=circle(0.0)[1],
                       inputs=pd.computed_torque(dyn, circle, kp=kp), p=plant, t_eval=times,
                       rtol=1e-8, atol=1e-10)
    return np.hypot(*(run.q[:, 6:8] - wanted[:, :2]).T).max()


def test_the_tracking_errors_as_stated(dyn):
    assert _worst(dyn, 400.0, dyn.params()) < 1e-9                 # the exact model
    loaded = _worst(dyn, 400.0, dyn.params(mp=0.3))
    assert round(1e3 * loaded, 3) == 0.213 and loaded < 0.0005     # the bound kept
    # the solution's estimate: 0.1 kg x 0.05 m x pi^2 / s^2 over 0.58 kg over kp
    estimate = 0.1 * 0.05 * np.pi**2 / 0.58 / 400.0
    assert 0.8 < loaded / estimate < 1.25
    stiffer = _worst(dyn, 800.0, dyn.params(mp=0.3))
    assert round(1e3 * stiffer, 3) == 0.108 and 0.45 < stiffer / loaded < 0.55
