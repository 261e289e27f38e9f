"""Every claim of the stage-05 notebooks that a simulation or a computation could contradict.

Each test reads the sentence from the notebook (by cell id), takes the numbers it states and
computes them again from the catalogue model: the mass matrix at the default parameters, the
poles of the library's linearization, simulations of the nonlinear model. A sentence edited so
that it no longer matches fails here with the sentence quoted.
"""
import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from test_stage_claims import numbers, text

T05 = "tutorials/05_furuta_pendulum.ipynb"
S05 = "solutions/05_furuta_pendulum.ipynb"
UP = {"theta2": sp.pi}


@pytest.fixture(scope="module")
def model():
    return cl.furuta_pendulum()


def unstable(model, **p):
    return cl.linear.linearize(model, UP, p=p or None).eigenvalues().real.max()


def test_the_planar_shortcut_is_too_light_when_horizontal(model):
    sentence = text(T05, "t05-15")
    (percent,) = numbers(r"too light in between, by about (\d+(?:\.\d+)?) %", sentence, "t05-15")
    p = model.defaults()
    M = cl.to_plain(model.eom.mass_matrix)
    th2 = sp.Symbol("theta2")
    values = {sp.Symbol(k): v for k, v in p.items()}
    for angle, missing in ((sp.pi / 2, p["J2yy"]), (0, p["J2zz"]), (sp.pi, p["J2zz"])):
        full = float(M[0, 0].subs(values).subs(th2, angle))
        # the planar model keeps J2xx only: it misses J2yy sin^2 + J2zz cos^2 (no products here)
        share = 100 * missing / full
        if angle == sp.pi / 2:
            assert abs(share - percent) <= 0.5, (share, sentence)
        else:
            assert share < 0.1, "'right hanging and upright' needs a tiny J2zz"
    assert "right hanging and upright" in sentence


def test_the_poles_upright_and_hanging(model):
    sentence = text(T05, "t05-25")
    (rate, time10) = numbers(r"about (\d+\.\d) 1/s: a small tilt grows like .*? tenfold in about "
                             r"(\d+\.\d+) s", sentence, "t05-25")
    (omega, hz) = numbers(r"oscillates at about (\d+\.\d) rad/s \((\d\.\d) Hz\)", sentence,
                          "t05-25")
    lam_up = cl.linear.linearize(model, UP).eigenvalues()
    assert np.sum(lam_up.real > 1e-9) == 1
    assert abs(lam_up.real.max() - rate) <= 0.05
    assert abs(np.log(10) / lam_up.real.max() - time10) <= 0.005
    lam_down = cl.linear.linearize(model, {"theta2": 0}).eigenvalues()
    assert np.all(lam_down.real <= 1e-9)
    w = np.abs(lam_down.imag).max()
    assert abs(w - omega) <= 0.05 and abs(w / (2 * np.pi) - hz) <= 0.05
    assert np.sum(np.abs(lam_down) < 1e-9) == 1 and np.sum(np.abs(lam_up) < 1e-9) == 1  # arm
    # the nonlinear model: a tilt of 1e-4 rad grows at the unstable pole's rate
    run = cl.simulate(model, [0.0, np.pi - 1e-4, 0.0, 0.0], (0, 0.5), t_eval=[0.2, 0.4],
                      rtol=1e-10, atol=1e-12, outputs=False)
    tilt = np.pi - run.q[:, 1]
    assert abs(np.log(tilt[1] / tilt[0]) / 0.2 - rate) <= 0.1


def test_the_solution_s_reading_of_the_zero_angle_poles(model):
    sentence = text(S05, "s05-23")
    assert "every pole has a real part at most zero" in sentence
    lam = cl.linear.linearize(model, {"theta2": 0}).eigenvalues()
    assert np.all(lam.real <= 1e-12)
    assert "one pole is positive" in text(S05, "s05-24")
    assert np.sum(cl.linear.linearize(model, UP).eigenvalues().real > 0) == 1


def test_the_arm_convention_and_the_back_emf(model):
    sentence = text(T05, "t05-29")
    bare_rod, bare_centred, rod, centred = numbers(
        r"from about (\d+) to (\d+) 1/s for the bare mechanism .*? only from (\d+\.\d) to "
        r"(\d+\.\d+) 1/s with the motor", sentence, "t05-29")
    bare = {"k_m": 0.0, "b1": 0.0, "b2": 0.0}
    assert abs(unstable(model, **bare) - bare_rod) <= 0.5
    assert abs(unstable(model, a1=0.0, **bare) - bare_centred) <= 0.5
    assert abs(unstable(model) - rod) <= 0.05
    assert abs(unstable(model, a1=0.0) - centred) <= 0.05
    # the catalogue's option is the same change (a1 = 0, the tensor kept)
    assert abs(unstable(cl.furuta_pendulum(arm_inertia="centred")) - unstable(model, a1=0.0)) \
        < 1e-9


def test_the_inductance_pole_and_what_dropping_it_costs(model):
    sentence = text(T05, "t05-31")
    (electrical, ratio, moved) = numbers(
        r"-R_m/L_m \\approx -(\d+)\$ 1/s, some (\d+) times faster than the unstable pole, and the "
        r"mechanical poles move by less than (\d+\.\d) %", sentence, "t05-31")
    fast = cl.control.plant(cl.furuta_pendulum(inductance=True))
    lam = fast.linearize(equilibrium={"theta2": np.pi}).eigenvalues()
    pole = lam.real.min()
    assert abs(-pole - electrical) <= 5
    slow = cl.linear.linearize(model, UP).eigenvalues()
    assert abs(-pole / slow.real.max() - ratio) <= 0.1 * ratio
    mech = np.sort_complex(lam[np.abs(lam) < 1000])
    base = np.sort_complex(slow)
    rel = np.abs(mech - base) / np.maximum(np.abs(base), 1.0)
    assert rel.max() < moved / 100


def test_the_release_near_upright(model):
    sentence = text(T05, "t05-31")
    (t_cross, degrees, arm) = numbers(
        r"through the hanging position about (\d\.\d+) s after the release and some (\d+)° up "
        r"the other side, and the arm turns in reaction, by up to about (\d+)°", sentence,
        "t05-31")
    times = np.linspace(0, 1.2, 1201)
    run = cl.simulate(model, [0.0, np.pi - np.radians(5), 0.0, 0.0], (0, 1.2), t_eval=times,
                      outputs=False)
    th2 = run.q[:, 1]
    k = int(np.argmax(th2 < 0))
    assert k > 0 and abs(times[k] - t_cross) <= 0.02
    assert abs(np.degrees(-th2.min()) - degrees) <= 3
    assert abs(np.degrees(np.abs(run.q[:, 0]).max()) - arm) <= 1.5


def test_pinocchio_and_the_generated_eom_agree_over_the_swing(model):
    """t05-34b..d (issue 20, the paper's Figures 16-17): the same release simulated by the
    generated EOM and by Pinocchio's articulated-body algorithm from the same values."""
    from test_stage_claims import stored_output

    words = " ".join(text(T05, "t05-34b").split())
    assert "Release the pendulum at 2.5 rad, the motor's terminals at 0 V" in words
    assert "agree to the integrator's tolerance over the whole swing" in " ".join(
        text(T05, "t05-34d").split())
    times = np.linspace(0.0, 5.0, 2001)
    release = [0.0, 2.5, 0.0, 0.0]
    ours = cl.simulate(model, release, (0.0, 5.0), t_eval=times, rtol=1e-10, atol=1e-12)
    theirs = cl.simulate(cl.independent.furuta_rhs(model), release, (0.0, 5.0), t_eval=times,
                         rtol=1e-10, atol=1e-12)
    angles = np.abs(ours.x[:, :2] - theirs.x[:, :2]).max()
    rates = np.abs(ours.x[:, 2:] - theirs.x[:, 2:]).max()
    assert angles < 1e-9 and rates < 1e-8
    assert np.ptp(ours.x[:, 1]) > 3.0                    # a real swing, not a state at rest
    assert ("largest difference over 5 s: below 1e-09 rad in the angles, below 1e-08 rad/s in "
            "the rates") in stored_output(T05, "t05-34c")
