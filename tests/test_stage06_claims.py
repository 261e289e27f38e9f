"""Every claim of the stage-06 notebooks that a simulation could contradict, computed again.

Each test reads the sentence (or the stored output) from the notebook by cell id, takes the
numbers it states and recomputes them from the catalogue model: the swing-up's stall and catch
at the stated bearing frictions, with the friction loss of one swing checked by quadrature of
the free pendulum's separatrix; the fall of the hanging gain applied upright; the designed
decay of the feedback-linearized pendulum and the arm's run-away; the cascade's bounds; the
cost against x0'Px0 and the C loop against Python as the stored outputs print them.
"""
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib import control as C
from course_lib.check.control import LAB, lqr_fall_time

ROOT = Path(__file__).resolve().parents[1]
T06 = "tutorials/06_furuta_control.ipynb"
S06 = "solutions/06_furuta_control.ipynb"
UP = {"theta2": sp.pi}
TILT = np.radians(10.0)       # the release of Q3 and t06-12, from upright
MODEL = cl.furuta_pendulum()


def cell(path, cell_id):
    nb = nbformat.read(ROOT / path, as_version=4)
    for c in nb.cells:
        if c.get("id") == cell_id:
            return c
    raise AssertionError(f"{path} has no cell {cell_id!r}; the claim test must follow the notebook")


def text(path, cell_id):
    return " ".join(cell(path, cell_id).source.split())


def numbers(pattern, sentence, where):
    match = re.search(pattern, sentence)
    assert match, f"{where}: the sentence no longer says {pattern!r}:\n{sentence}"
    return [float(x) for x in match.groups()]


def stored(path, cell_id):
    return "".join(o.get("text", "") for o in cell(path, cell_id).outputs
                   if o.get("output_type") == "stream")


def swing_up(b2):
    pl = C.plant(MODEL, p={"b2": b2}, backend="c")
    catch = C.lqr(pl.linearize(UP), LAB["Q"], LAB["R"], limit=10.0)
    pump = C.SwingUp(C.feedback_linearization(MODEL, p={"b2": b2}), catch, limit=10.0)
    run = pl.simulate([0.0, 0.0, 0.0, 0.0], (0.0, 20.0), pump, t_eval=np.linspace(0, 20, 2001),
                      max_step=0.005)
    from_upright = np.abs((run.x[:, 1] - np.pi + np.pi) % (2 * np.pi) - np.pi)
    return run, from_upright, pump


@pytest.mark.parametrize("where", [(T06, "t06-20"), (S06, "s06-28")])
def test_swing_up_stalls_near_the_stated_angle_and_the_lighter_bearing_is_caught(where):
    sentence = text(*where)
    b_cat, stall, b_light = numbers(r"b_2 = (\d)\\cdot10\^\{-4\}.*?stalls near (\d+)°.*?"
                                    r"b_2 = (\d)\\cdot10\^\{-4\}", sentence, where)
    catalogue = dict(zip(C.plant(MODEL).numeric.parameter_names, C.plant(MODEL).p, strict=True))
    assert catalogue["b2"] == pytest.approx(b_cat * 1e-4)
    _, err, pump = swing_up(b_cat * 1e-4)
    assert np.max(np.degrees(np.pi - err)) == pytest.approx(stall, abs=10.0)
    assert np.all(err > pump.switch)
    run, err, pump = swing_up(b_light * 1e-4)
    caught = np.argmax(err < pump.switch)
    assert caught > 0 and np.all(err[caught:] < pump.switch) and err[-1] < 1e-6
    assert np.max(np.abs(run.r)) <= 10.0


def test_one_swing_loses_more_than_the_upright_energy_at_the_catalogue_bearing():
    sentence = text(T06, "t06-20")
    assert "$8 b_2\\omega_0$, more than the whole upright energy" in sentence
    pl = C.plant(MODEL)
    v = dict(zip(pl.numeric.parameter_names, pl.p, strict=True))
    Jp = pl.numeric.mass_matrix(np.zeros(4), pl.p)[1, 1]
    mga = v["m2"] * v["g"] * v["a2"]
    phi = np.linspace(-np.pi, np.pi, 40001)
    loss = v["b2"] * np.trapezoid(np.sqrt(2 * mga * (1 + np.cos(phi)) / Jp), phi)
    assert loss == pytest.approx(8 * v["b2"] * np.sqrt(mga / Jp), rel=1e-6)
    assert loss > 2 * mga
    up, one = numbers(r"upright energy ([\d.]+) mJ; loss of one swing at b2 = 5e-4: ([\d.]+) mJ",
                      stored(T06, "t06-21"), "t06-21")
    assert (up, one) == (pytest.approx(2e3 * mga, abs=0.05), pytest.approx(1e3 * loss, abs=0.05))


def test_the_catalogue_bearing_is_quanser_s_and_its_free_decay_as_stated():
    """t06-20 (issue 20, item 6): why b2 stays 5e-4 (the manufacturer's model, as the catalogue's
    docstring says), and the free decay it implies, with the arm held: the damping ratio from the
    linearized pendulum and the amplitude ratio of a simulated small swing."""
    words = " ".join(text(T06, "t06-20").split())
    assert "pendulum damping of Quanser's own model of the QUBE-Servo 2" in words
    from course_lib.models import furuta as catalogue
    assert ("``0.0005 N m s/rad`` (pendulum), the values of the manufacturer's own model"
            in " ".join(catalogue.__doc__.split()))
    (zeta_said,) = numbers(r"damping\s+ratio of ([\d.]+), each period's amplitude a third of the last",
                           words, "t06-20")
    pl = C.plant(MODEL)
    v = dict(zip(pl.numeric.parameter_names, pl.p, strict=True))
    Jp = pl.numeric.mass_matrix(np.zeros(4), pl.p)[1, 1]
    mga = v["m2"] * v["g"] * v["a2"]
    zeta = v["b2"] / (2 * np.sqrt(mga * Jp))
    assert round(zeta, 2) == zeta_said
    from scipy.integrate import solve_ivp
    swing = solve_ivp(lambda t, x: [x[1], -(mga * np.sin(x[0]) + v["b2"] * x[1]) / Jp], (0, 1.5),
                      [0.05, 0.0], rtol=1e-10, atol=1e-13, dense_output=True)
    t = np.linspace(0, 1.5, 30001)
    th = swing.sol(t)[0]
    peaks = th[1:-1][(th[1:-1] > th[:-2]) & (th[1:-1] > th[2:])]
    assert len(peaks) >= 2 and 0.30 < peaks[0] / 0.05 < 0.37         # "a third"


def _fall_time(pl, controller, tilt=TILT):
    t = np.linspace(0.0, 1.0, 20001)
    run = pl.simulate([0.0, np.pi + tilt, 0.0, 0.0], (0.0, 1.0), controller, t_eval=t,
                      rtol=1e-9, atol=1e-11)
    from_upright = np.pi - np.abs((run.x[:, 1] + np.pi) % (2 * np.pi) - np.pi)
    return run.t[np.argmax(from_upright > np.pi / 2)], run.r[0, 0]


def test_the_hanging_gain_lets_the_pendulum_fall_as_designed_and_about_upright():
    """s06-14 and t06-13 explain the computation that Q3 measures (the controller as designed,
    regulating towards hanging) and, apart, the hanging gain about upright (issue 18: the text
    once explained the measured fall by the second computation's pole)."""
    assert "falls within half a second" in text(S06, "s06-14")
    for cell, nb in (("s06-14", S06), ("t06-13", T06)):
        words = " ".join(text(nb, cell).split())
        assert "towards *hanging*" in words or "170° from hanging" in words
        assert "right half plane" in words and "no voltage at all" in words
    t_fall = lqr_fall_time(MODEL, MODEL.defaults(), amplitude=np.radians(10.0))
    assert 0.0 < t_fall < 0.5
    pl = C.plant(MODEL, backend="c")
    up, hang = pl.linearize(UP), pl.linearize(None)
    designed = C.lqr(hang, LAB["Q"], LAB["R"], limit=10.0)
    assert np.allclose(designed.x0, 0.0)                 # it regulates towards hanging
    K = designed.K
    about_up = C.StateFeedback(K, up.x0, up.r0, limit=10.0, n_angles=2)
    free = C.StateFeedback(0 * K, up.x0, up.r0, n_angles=2)
    t_designed, v_designed = _fall_time(pl, designed)
    (t_up, _), (t_free, _) = _fall_time(pl, about_up), _fall_time(pl, free)
    assert t_designed == pytest.approx(t_fall, abs=1e-3)
    assert t_free < t_designed                           # the push slows the fall a little
    assert abs(t_up - t_free) < 0.01                     # as fast as with no voltage at all
    assert max(np.linalg.eigvals(up.A - up.B @ K).real) > 1.0   # a pole in the right half plane
    out = stored(T06, "t06-12")
    v, stated = numbers(r"V_m at release ([-\d.]+) V, 90 degrees from upright after ([\d.]+) s",
                        out, "t06-12")
    assert stated == pytest.approx(t_fall, abs=2e-3) and v == pytest.approx(v_designed, abs=0.01)
    pole, free_pole, stated_up = numbers(
        r"a closed-loop pole at \+([\d.]+) 1/s \(the free pendulum's: \+([\d.]+) 1/s\), "
        r"90 degrees after ([\d.]+) s", out, "t06-12")
    assert pole == pytest.approx(max(np.linalg.eigvals(up.A - up.B @ K).real), abs=0.01)
    assert free_pole == pytest.approx(max(np.linalg.eigvals(up.A).real), abs=0.01)
    stated_free, = numbers(r"no voltage: 90 degrees after ([\d.]+) s", out, "t06-12")
    assert stated_up == pytest.approx(t_up, abs=0.006)
    assert stated_free == pytest.approx(t_free, abs=0.006)


def test_lqr_returns_upright_from_10_and_20_degrees_within_the_limit():
    out = stored(T06, "t06-10")
    for degrees in (10, 20):
        volts, left = numbers(rf"from {degrees} deg: largest \|V_m\| ([\d.]+) V, after 3 s "
                              r"([\d.e+-]+) deg", out, "t06-10")
        assert volts <= 10.0 and left < 1e-3
    pl = C.plant(MODEL, backend="c")
    hold = C.lqr(pl.linearize(UP), LAB["Q"], LAB["R"], limit=10.0)
    run = pl.simulate([0.0, np.pi + np.radians(20), 0.0, 0.0], (0.0, 3.0), hold)
    assert abs(np.degrees(run.x[-1, 1] - np.pi)) < 1e-3


def test_feedback_linearization_follows_the_design_while_the_arm_runs_away():
    assert "follows the design exactly, and the arm keeps turning" in text(T06, "t06-18")
    io = C.feedback_linearization(MODEL)
    tilt = np.radians(10.0)
    t = np.linspace(0, 5, 501)
    run = io.plant.simulate([0.0, np.pi + tilt, 0.0, 0.0], (0.0, 5.0), io.controller(omega=8.0),
                            t_eval=t, rtol=1e-10, atol=1e-12)
    designed = (tilt + 8.0 * tilt * t) * np.exp(-8.0 * t)
    assert np.max(np.abs(run.x[:, 1] - np.pi - designed)) < 1e-6
    assert abs(run.x[-1, 0]) > 10.0 and np.all(np.abs(run.x[250:, 2]) > 1.0)
    np.testing.assert_allclose(io.internal_dynamics(), [[0, 1], [0, 0]], atol=1e-12)


def test_the_cascade_keeps_both_bounded_as_printed():
    arm, tilt = numbers(r"largest \|arm\| ([\d.]+) deg, largest pendulum tilt ([\d.]+) deg over "
                        r"20 s", stored(S06, "s06-27"), "s06-27")
    io = C.feedback_linearization(MODEL)
    run = io.plant.simulate([0.3, np.pi + np.radians(10.0), 0.0, 0.0], (0.0, 20.0),
                            C.Cascade.design(io, omega_inner=20.0, omega_outer=2.0),
                            t_eval=np.linspace(0, 20, 801))
    assert np.degrees(np.max(np.abs(run.x[:, 0]))) == pytest.approx(arm, rel=2e-2)
    assert np.degrees(np.max(np.abs(run.x[:, 1] - np.pi))) == pytest.approx(tilt, rel=2e-2)
    assert np.max(np.abs(run.x[-40:] - [0, np.pi, 0, 0])) < 1e-3


@pytest.mark.parametrize("where", [(T06, "t06-08"), (S06, "s06-08")])
def test_cost_of_the_response_equals_x0_p_x0_as_printed(where):
    diff, = numbers(r"relative difference ([\d.e+-]+)", stored(*where), where)
    assert diff < 1e-4


@pytest.mark.parametrize("where", [(T06, "t06-24"), (S06, "s06-31")])
def test_c_and_python_agree_as_printed(where):
    diff, = numbers(r"largest difference C vs Python (?:below )?([\d.e+-]+)", stored(*where), where)
    assert diff < 1e-9


def test_the_gain_grid_as_stated():
    """t06-19b..d: the paper's Figure 15 on our model (issue 20), each sentence measured."""
    intro = " ".join(text(T06, "t06-19b").split())
    assert "0.05 to 3 times each design's own gains" in intro and "10° from upright" in intro
    model = MODEL
    io = C.feedback_linearization(model)
    pl = io.plant
    hold = C.lqr(pl.linearize(UP), LAB["Q"], LAB["R"], limit=10.0)
    cascade = C.Cascade.design(io, omega_inner=20.0, omega_outer=2.0)
    scale = np.linspace(0.05, 3.0, 30)
    R1, R2 = np.diag([0.25, 4.0, 0.01, 1.0]), [[0.2]]
    x0 = [0.0, np.pi + TILT, 0.0, 0.0]
    gains = {"LQR": (hold, hold.K[0, 1], hold.K[0, 3]),
             "cascade (model-based)": (cascade, 400.0, 40.0)}
    # the limited grids as the tutorial computes them; the unlimited ones on every third gain
    # of each axis (a 10 x 10 subgrid), enough to compare what holds with and without the limit
    sub = scale[::3]
    grids = {(name, limit): C.performance_grid(pl, ctrl, kp * axis, kd * axis, x0=x0, T=5.0,
                                               Q=R1, R=R2, limit=limit)
             for name, (ctrl, kp, kd) in gains.items()
             for limit, axis in ((10.0, scale), (None, sub))}
    out = stored(T06, "t06-19c")
    near = np.argmin(abs(scale - 1.0))
    for name in gains:
        grid = grids[(name, 10.0)]
        j_design, share, smallest = numbers(
            re.escape(name) + r": 1/J near the design ([\d.]+); holds the pendulum on about "
            r"(\d+) % of the grid; smallest proportional gain that holds: ([\d.]+) x", out,
            "t06-19c")
        assert j_design == pytest.approx(grid.performance[near, near], rel=5e-3)
        assert share == 5 * round(20 * grid.fraction_held)
        assert smallest == pytest.approx(scale[grid.held.any(axis=0)].min(), abs=0.006)
    lqr, cas = grids[("LQR", 10.0)], grids[("cascade (model-based)", 10.0)]
    words = " ".join(text(T06, "t06-19d").split())
    assert "about the same share for both" in words
    assert abs(lqr.fraction_held - cas.fraction_held) < 0.05
    assert "below about 0.6 times its design the pendulum falls" in words
    assert not lqr.held[:, scale < 0.6].any() and lqr.held[:, scale < 0.7].any()
    assert "holds down to a small fraction" in words
    assert cas.held[:, scale < 0.2].any()
    assert "(large $k_p$, small $k_d$)" in words
    assert not cas.held[scale < 0.7, -1].any() and cas.held[scale > 1.5, -1].all()
    assert "without the limit both hold the same shares" in words
    for name in gains:
        free, limited = grids[(name, None)].held, grids[(name, 10.0)].held[::3, ::3]
        assert free.shape == limited.shape == (10, 10)
        assert abs(free.mean() - limited.mean()) < 0.02, name
