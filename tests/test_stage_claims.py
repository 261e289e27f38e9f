"""Every physical claim of the stage notebooks that a widget or a simulation could contradict.

Each test reads the sentence from the notebook (by cell id), takes the numbers it states, and
computes them again: by simulating the catalogue model (what the notebook's widget shows) and,
where one exists, by an independent formula (the exact period of a pendulum through the complete
elliptic integral, T = 4 sqrt(J / (m g a)) K(sin^2(theta0 / 2)) with J = I + m a^2). A sentence
edited so that it no longer matches fails here with the sentence quoted.
"""
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
import sympy as sp
from scipy.special import ellipk

import course_lib as cl

ROOT = Path(__file__).resolve().parents[1]


def cell(path, cell_id):
    nb = nbformat.read(ROOT / path, as_version=4)
    for c in nb.cells:
        if c.get("id") == cell_id:
            return c
    raise AssertionError(f"{path} has no cell {cell_id!r}; the claim test must follow the notebook")


def text(path, cell_id):
    return " ".join(cell(path, cell_id).source.split())


def numbers(pattern, sentence, where):
    """The groups of ``pattern`` in ``sentence`` as floats (the test fails if it is not there)."""
    match = re.search(pattern, sentence)
    assert match, f"{where}: the sentence no longer says {pattern!r}:\n{sentence}"
    return [float(x) for x in match.groups()]


def stored_output(path, cell_id):
    outs = cell(path, cell_id).outputs
    return "".join(o.get("text", "") for o in outs if o.get("output_type") == "stream")


# --- stage 01 ----------------------------------------------------------------------------
T01 = "tutorials/01_single_pendulum.ipynb"
SINGLE = cl.single_pendulum()
DEFAULTS = SINGLE.defaults()


def down_crossings(t, q):
    k = np.nonzero((q[:-1] > 0) & (q[1:] <= 0))[0]
    return t[k] + (t[k + 1] - t[k]) * q[k] / (q[k] - q[k + 1])


def simulated_period(theta0_deg, **params):
    """Period of the catalogue model released from rest (mean of three down-crossing gaps)."""
    exact = exact_period(theta0_deg, **params)
    span = 3.6 * exact
    res = cl.simulate(SINGLE, [np.radians(theta0_deg), 0.0], (0, span), p=params or None,
                      t_eval=np.linspace(0, span, 4001), outputs=False)
    return float(np.mean(np.diff(down_crossings(res.t, res.q[:, 0]))))


def exact_period(theta0_deg, **params):
    v = {**DEFAULTS, **params}
    J = v["I"] + v["m"] * v["a"] ** 2
    return 4 * np.sqrt(J / (v["m"] * v["g"] * v["a"])) * ellipk(np.sin(np.radians(theta0_deg) / 2) ** 2)


def test_period_formula_is_the_simulated_period():
    for theta0, params in [(60, {}), (120, {"m": 2.0}), (10, {"I": 0.0})]:
        assert simulated_period(theta0, **params) == pytest.approx(exact_period(theta0, **params),
                                                                   rel=1e-6)


def test_a_larger_mass_shortens_the_period_as_stated():
    sentence = text(T01, "t01-53")
    (release,) = numbers(r"Released from (\d+)°", sentence, "01 explore")
    p_light, m_light, p_heavy, m_heavy = numbers(
        r"period is (\d\.\d+) s at \$m = (\d+\.?\d*)\$ kg and (\d\.\d+) s at \$m = (\d+\.?\d*)\$ kg",
        sentence, "01 explore")
    assert "a larger mass $m$, with $I$ kept, makes it **faster**" in sentence
    light, heavy = simulated_period(release, m=m_light), simulated_period(release, m=m_heavy)
    assert heavy < light
    assert round(light, 2) == p_light and round(heavy, 2) == p_heavy, (light, heavy)


def test_only_a_point_mass_swings_the_same_whatever_its_mass():
    sentence = text(T01, "t01-53")
    assert "only a point mass ($I = 0$) swings the same whatever its mass" in sentence
    assert simulated_period(60, I=0.0, m=0.1) == pytest.approx(simulated_period(60, I=0.0, m=2.0),
                                                               rel=1e-6)
    assert simulated_period(60, m=0.1) > 1.3 * simulated_period(60, m=2.0)


def test_a_larger_inertia_slows_the_swing():
    assert "a larger rotational inertia $I$ slows the swing" in text(T01, "t01-53")
    assert simulated_period(60, I=0.015) > simulated_period(60)


def test_the_shortest_period_is_at_a_equal_sqrt_i_over_m():
    sentence = text(T01, "t01-53")
    assert r"shortest at $a = \sqrt{I/m}$" in sentence
    (a_stated,) = numbers(r"\$a = \\sqrt\{I/m\}\$, (\d\.\d+) m with the defaults", sentence,
                          "01 explore")
    a_best = np.sqrt(DEFAULTS["I"] / DEFAULTS["m"])
    assert round(a_best, 3) == a_stated
    grid = np.linspace(0.04, 0.36, 33)
    periods = [simulated_period(60, a=a) for a in grid]
    k = int(np.argmin(periods))
    assert abs(grid[k] - a_best) <= grid[1] - grid[0]
    # shorter than both neighbours: closer to the pivot and farther from it are slower
    assert simulated_period(60, a=a_best) < min(simulated_period(60, a=0.8 * a_best),
                                                simulated_period(60, a=1.25 * a_best))


def test_point_mass_period_and_lead_as_stated():
    sentence = text(T01, "t01-24")
    p_point, p_link, lead = numbers(
        r"period at this release is (\d\.\d+) s against (\d\.\d+) s for the real link.*?"
        r"is (\d\.\d+) of a period ahead", sentence, "01 point mass")
    link = simulated_period(60)
    point = simulated_period(60, I=0.0)    # the point mass at G: the same model with I = 0
    assert round(point, 3) == p_point and round(link, 3) == p_link
    assert round(2 * link / point - 2, 2) == lead
    # the notebook's own faulty model is that point mass: its stored period cell agrees
    assert "swings visibly faster" in sentence and point < link


def test_equivalent_length_as_stated():
    (stated,) = numbers(r"\*equivalent length\* is (\d\.\d+) m", text(T01, "t01-28"), "01 ell")
    ell = DEFAULTS["I"] / (DEFAULTS["m"] * DEFAULTS["a"]) + DEFAULTS["a"]
    assert round(ell, 3) == stated
    # a point mass at ell swings like the link: the same period at a large release
    assert exact_period(120, I=0.0, a=ell) == pytest.approx(simulated_period(120), rel=1e-6)


def test_small_angle_error_figures_as_stated():
    sentence = text(T01, "t01-53")
    (below,) = numbers(r"Below about (\d+)° the small-angle period is within 1 %", sentence, "01")
    e60, e120 = numbers(r"at 60° it is already (\d+) % off, at 120° (\d+) %", sentence, "01")
    small = 2 * np.pi * np.sqrt((DEFAULTS["I"] + DEFAULTS["m"] * DEFAULTS["a"] ** 2)
                                / (DEFAULTS["m"] * DEFAULTS["g"] * DEFAULTS["a"]))
    ratio = {A: simulated_period(A) / small for A in (below, 25, 60, 120)}
    assert ratio[below] < 1.01 < ratio[25]
    assert round(100 * (ratio[60] - 1)) == e60 and round(100 * (ratio[120] - 1)) == e120


def test_pivot_force_claims_hold_over_a_period():
    sentence = text(T01, "t01-41")
    assert "$R_y$ peaks above $mg$" in sentence and "carries less than the weight" in sentence
    assert "its sign is opposite to that of $\\theta$" in sentence
    res = cl.simulate(SINGLE, [np.radians(60), 0.0], (0, 1.2), t_eval=np.linspace(0, 1.2, 1201))
    th, thd = res.q[:, 0], res.u[:, 0]
    Rx, Ry = res.outputs["R_x"], res.outputs["R_y"]
    weight = DEFAULTS["m"] * DEFAULTS["g"]
    bottom = np.argmin(np.abs(th))
    turning = np.argmin(np.abs(thd[10:])) + 10
    assert Ry[bottom] > weight and Ry[turning] < weight
    assert np.argmax(Ry) == pytest.approx(bottom, abs=3)
    away = np.abs(th) > 1e-3
    assert np.all(np.sign(Rx[away]) == -np.sign(th[away]))


def test_energy_drift_is_shown_against_the_kinetic_energy_scale():
    import matplotlib
    matplotlib.use("Agg")
    source = cell(T01, "t01-42").source
    assert "plot_energy(res, ax2, relative=True)" in source and "np.max(res.kinetic)" in source
    (drift,) = numbers(r"largest drift: (\S+) of the largest kinetic energy",
                       stored_output(T01, "t01-42"), "01 energy")
    res = cl.simulate(SINGLE, [np.radians(60), 0.0], (0, 2.5), t_eval=np.linspace(0, 2.5, 501))
    assert np.max(np.abs(res.energy - res.energy[0])) / np.max(res.kinetic) == pytest.approx(
        drift, rel=0.05)
    assert drift < 1e-6
    # the panel itself: the drift over the kinetic energy scale, not over max |E|
    ax = cl.viz.plot_energy(res, relative=True)
    shown = np.max(np.abs(ax.lines[0].get_ydata()))
    assert shown == pytest.approx(drift, rel=0.05)
    import matplotlib.pyplot as plt
    plt.close("all")


def test_equilibria_are_a_centre_and_a_saddle():
    sentence = text(T01, "t01-42f")
    assert "At $\\theta = 0$ the eigenvalues are $\\pm i\\omega_0$" in sentence
    assert "At $\\theta = \\pi$ they are $\\pm\\omega_0$" in sentence
    f = cl.codegen.numeric(SINGLE)
    p = SINGLE.parameter_values()
    omega0 = np.sqrt(DEFAULTS["m"] * DEFAULTS["g"] * DEFAULTS["a"]
                     / (DEFAULTS["I"] + DEFAULTS["m"] * DEFAULTS["a"] ** 2))
    for theta_e, expected in [(0.0, [-1j * omega0, 1j * omega0]), (np.pi, [-omega0, omega0])]:
        h = 1e-6    # the Jacobian of the model's own rhs, by central differences
        J = np.column_stack([(f.rhs(0, np.array([theta_e, 0.0]) + h * e, None, p)
                              - f.rhs(0, np.array([theta_e, 0.0]) - h * e, None, p)) / (2 * h)
                             for e in np.eye(2)])
        eig = np.sort_complex(np.linalg.eigvals(J))
        assert np.allclose(eig, np.sort_complex(np.array(expected, dtype=complex)), atol=1e-5)


# --- stage 02 ----------------------------------------------------------------------------
T02 = "tutorials/02_double_pendulum.ipynb"
DOUBLE = cl.double_pendulum()
X90 = np.radians([90.0, 0.0, 0.0, 0.0])


def test_fixed_step_costs_and_accuracy_as_stated():
    sentence = text(T02, "t02-45")
    costs = numbers(r"ode3, ode4 and ode5 cost (\d), (\d) and (\d) evaluations per step", sentence,
                    "02 solvers")
    assert "each is a hundred times or more as accurate as the one before" in sentence
    ref = cl.simulate(DOUBLE, X90, (0, 5), method="DOP853", rtol=1e-13, atol=1e-13,
                      t_eval=[5.0], outputs=False)
    errors = {}
    for method, cost in zip(["ode3", "ode4", "ode5"], costs, strict=True):
        for dt in (0.01, 0.002):
            run = cl.simulate(DOUBLE, X90, (0, 5), method=method, dt=dt, t_eval=[5.0],
                              outputs=False)
            errors[method, dt] = float(np.max(np.abs(run.q[-1] - ref.q[-1])))
            assert run.nfev / round(5 / dt) == pytest.approx(cost, abs=0.01), (method, dt)
    assert errors["ode3", 0.002] > 100 * errors["ode4", 0.002] > 100 * 100 * errors["ode5", 0.002]
    # "ode3 with dt = 0.01 is off by a fifth of a radian"
    assert "off by a fifth of a radian" in sentence
    assert 0.1 < errors["ode3", 0.01] < 0.3
    # five times smaller steps: ode4 gains more than 5**4
    assert errors["ode4", 0.01] / errors["ode4", 0.002] > 5 ** 4


def test_sensitivity_to_the_start_as_stated():
    sentence = text(T02, "t02-39")
    assert "At 10° the difference stays at $10^{-6}$" in sentence
    assert "by a factor of about ten every second or so" in sentence
    assert "after ten seconds the two runs have nothing in common" in sentence
    t = np.linspace(0, 15, 751)

    def gap(theta_deg):
        a = cl.simulate(DOUBLE, [np.radians(theta_deg), 0, 0, 0], (0, 15), t_eval=t, outputs=False)
        b = cl.simulate(DOUBLE, [np.radians(theta_deg) + 1e-6, 0, 0, 0], (0, 15), t_eval=t,
                        outputs=False)
        return np.max(np.abs(a.q - b.q), axis=1)

    small, big = gap(10), gap(120)
    assert np.max(small) < 1e-5
    growing = (big > 1e-5) & (big < 1e-1)
    slope = np.polyfit(t[growing], np.log10(big[growing]), 1)[0]   # decades per second
    assert 0.4 < slope < 2.5, slope
    assert np.max(big[t >= 10]) > 1.0


def test_the_faulty_inertia_model_and_the_flip_as_stated():
    sentence = text(T02, "t02-09")
    assert ("after two seconds link 2 of the real pendulum flips over while the faulty model "
            "keeps swinging gently") in sentence
    t = np.linspace(0, 5, 501)
    real = cl.simulate(DOUBLE, X90, (0, 5), t_eval=t, outputs=False)
    th1, th2 = sp.symbols("theta1 theta2")
    m1, m2, L1, a1, a2, I1, I2, g = sp.symbols("m1 m2 L1 a1 a2 I1 I2 g")
    w1, w2 = sp.symbols("theta1_dot theta2_dot")
    # the faulty energies, written here independently: I2 turns with theta2_dot alone
    vG1 = sp.Matrix([a1 * sp.cos(th1), a1 * sp.sin(th1)]) * w1
    vG2 = (sp.Matrix([L1 * sp.cos(th1), L1 * sp.sin(th1)]) * w1
           + sp.Matrix([a2 * sp.cos(th1 + th2), a2 * sp.sin(th1 + th2)]) * (w1 + w2))
    T_wrong = (m1 * vG1.dot(vG1) + I1 * w1**2 + m2 * vG2.dot(vG2) + I2 * w2**2) / 2
    V = -m1 * g * a1 * sp.cos(th1) - m2 * g * (L1 * sp.cos(th1) + a2 * sp.cos(th1 + th2))
    wrong = cl.lagrange(T_wrong, V, [sp.Symbol("theta1"), sp.Symbol("theta2")])
    f = cl.codegen.numeric(wrong, parameters=[par.symbol for par in DOUBLE.parameters])
    faulty = cl.simulate(f, X90, (0, 5), p=DOUBLE.parameter_values(), t_eval=t, outputs=False)
    early = t <= 2
    assert np.max(np.abs(real.q[early, 1])) < np.pi
    assert np.max(np.abs(real.q[~early, 1])) > np.pi          # link 2 goes over the top
    assert np.max(np.abs(faulty.q[:, 1])) < np.pi / 2          # gently
    assert np.max(np.abs(real.q[:, 1] - faulty.q[:, 1])[t <= 1]) > 0.05   # differ in swing 1


def test_dropping_coriolis_creates_energy_as_stated():
    (gain,) = numbers(r"largest energy gain without C q': (\d+)% of the model's largest kinetic",
                      stored_output(T02, "t02-27c"), "02 coriolis")
    assert "creates energy out of nothing, as much as the kinetic energy" in text(T02, "t02-27d")
    M, G = DOUBLE.eom.mass_matrix, DOUBLE.eom.gravity
    q = [cl.to_plain(qi) for qi in DOUBLE.q]
    par = [p.symbol for p in DOUBLE.parameters]
    M_of = sp.lambdify([q, par], cl.to_plain(M))
    G_of = sp.lambdify([q, par], cl.to_plain(G))
    p = DOUBLE.parameter_values()

    def rhs(t_, x):
        return np.r_[x[2:], np.linalg.solve(M_of(x[:2], p), -np.ravel(G_of(x[:2], p)))]

    t = np.linspace(0, 5, 501)
    noC = cl.simulate(rhs, X90, (0, 5), t_eval=t)
    real = cl.simulate(DOUBLE, X90, (0, 5), t_eval=t)
    f = cl.codegen.numeric(DOUBLE)
    E = np.array([sum(f.energy(x, p)) for x in noC.x])
    computed = (np.max(E) - E[0]) / np.max(real.kinetic)
    assert round(100 * computed) == gain and computed > 0.9
    # the real model keeps its energy; the power balance explains the gain (q'^T M' q' / 2)
    assert np.max(np.abs(real.energy - real.energy[0])) < 1e-6 * np.max(real.kinetic)


def test_hand_equations_simulate_like_the_generated_ones_as_stated():
    (stated,) = numbers(r"largest difference over the first 3 s: (?:below )?(\S+) rad",
                        stored_output(T02, "t02-34c"), "02 hand vs generated")
    assert stated < 1e-9
    assert "The two agree to the solver's tolerance" in text(T02, "t02-34d")


def test_energy_drift_panel_of_02_has_a_meaningful_scale():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    assert "the total energy is zero here" in text(T02, "t02-34d")
    res = cl.simulate(DOUBLE, X90, (0, 5), t_eval=np.linspace(0, 5, 501))
    assert abs(res.energy[0]) < 1e-12          # released at the height of the pivot
    ax = cl.viz.plot_energy(res, relative=True)
    shown = np.max(np.abs(ax.lines[0].get_ydata()))
    plt.close("all")
    assert shown < 1e-6, "the panel must not blow a tiny drift up to order one"
    assert shown == pytest.approx(np.max(np.abs(res.energy - res.energy[0]))
                                  / np.max(res.kinetic), rel=1e-9)


# --- stage 00 ----------------------------------------------------------------------------
T00 = "tutorials/00_getting_started.ipynb"


def test_stage00_widget_claims_hold():
    sentence = text(T00, "t00-42")
    assert "A larger release angle makes the swing slower" in sentence
    assert "with the link's own moment of inertia $I$ kept, a heavier link swings faster" in sentence
    assert "only a point mass, with $I = 0$, swings the same whatever its mass" in sentence
    assert "does not change the motion" not in sentence
    # the widget's sliders: release angle 5..175 degrees and m 0.1..2 kg, from 60 degrees
    assert simulated_period(120) > simulated_period(60) > simulated_period(10)
    assert simulated_period(60, m=2.0) < simulated_period(60, m=0.5) < simulated_period(60, m=0.1)
    assert simulated_period(60, I=0.0, m=2.0) == pytest.approx(simulated_period(60, I=0.0, m=0.1),
                                                               rel=1e-6)


def test_stage00_small_angle_period_is_too_short_as_stated():
    sentence = text("solutions/00_getting_started.ipynb", "s00-14f")
    assert "The shortcut's period is too short for this swing" in sentence
    v = DEFAULTS
    small = 2 * np.pi * np.sqrt((v["I"] + v["m"] * v["a"] ** 2) / (v["m"] * v["g"] * v["a"]))
    assert small < 0.9 * simulated_period(90)


# --- pictures: animations readable, smooth and offline ----------------------------------------
@pytest.mark.filterwarnings("ignore:Animation was deleted without rendering")
def test_animations_are_wide_smooth_and_need_no_network():
    import base64
    import gc
    import io

    import matplotlib
    matplotlib.use("Agg")
    import PIL.Image

    model = cl.double_pendulum()
    res = cl.simulate(model, np.radians([120.0, 0, 0, 0]), (0, 3), t_eval=np.linspace(0, 3, 61))
    html = cl.viz.animate(model, res, frames=10).data
    assert not re.search(r"(src|href)=[\"']?https?://", html), "nothing may be fetched at view time"
    assert "font-awesome" not in html and "fa fa-" not in html
    frame = re.search(r"data:image/png;base64,([A-Za-z0-9+/=\\\n]+)", html).group(1)
    width, _ = PIL.Image.open(io.BytesIO(base64.b64decode(frame.replace("\\\n", "")))).size
    assert width >= 400
    # the trace runs through many more instants than there are frames: a smooth curve
    anim = cl.viz.animate(model, res, frames=10, as_html=False)
    trace = [ln for ln in anim._fig.axes[0].lines if ln.get_linestyle() == "-"
             and len(ln.get_xdata()) == 0]
    assert trace, "the trace starts empty"
    anim._func(9)
    drawn = max(len(ln.get_xdata()) for ln in anim._fig.axes[0].lines)
    del anim
    gc.collect()          # while this test's warning filter holds
    assert drawn >= cl.viz.animation.TRACE_SAMPLES


def test_sketch_measures_the_angles_it_labels_and_puts_g_where_the_bodies_are():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rel, ab = cl.double_pendulum(), cl.double_pendulum(angles="absolute")
    q = np.radians([40.0, 35.0])
    s_rel = cl.viz.sketch(rel, q)
    s_abs = cl.viz.sketch(rel, q, angles="absolute")
    s_own = cl.viz.sketch(ab, np.cumsum(q))           # the same configuration, absolute model
    assert s_rel.angles == pytest.approx({"theta1": q[0], "theta2": q[1]})
    assert s_abs.angles == pytest.approx({"phi1": q[0], "phi2": q[0] + q[1]})
    assert s_own.angles == pytest.approx({"theta1": q[0], "theta2": q[0] + q[1]})
    v = rel.defaults()
    G2 = (v["L1"] * np.array([np.sin(q[0]), -np.cos(q[0])])
          + v["a2"] * np.array([np.sin(q.sum()), -np.cos(q.sum())]))
    assert np.allclose(s_rel.centres["G2"], G2) and np.allclose(s_own.centres["G2"], G2)
    texts = {t.get_text() for t in s_rel.ax.texts}
    assert {"$L_{1}$", "$a_{2}$", "$G_{1}$", r"$\theta_{2}$"} <= texts
    plt.close("all")


@pytest.mark.parametrize("kwargs, words", [
    (dict(angles="sideways"), "angles must be 'relative' or 'absolute'"),
    (dict(q=[0.1, 0.2, 0.3]), "q must have 2 coordinates"),
    (dict(names=["a"]), "give one name per angle: 2 angles, 1 names"),
])
def test_sketch_says_what_is_wrong(kwargs, words):
    with pytest.raises(ValueError, match=words):
        cl.viz.sketch(cl.double_pendulum(), **kwargs)


def test_spatial_points_are_projected_and_planar_models_refuse_other_planes():
    furuta = cl.furuta_pendulum()
    d = cl.viz.drawing(furuta, "xz")
    p = furuta.parameter_values()
    q = np.array([0.3, 0.7])
    xz = d.positions(q, p)
    spatial = {name: np.array([[float(c.subs(dict(zip([cl.to_plain(qi) for qi in furuta.q], q, strict=True)))
                                       .subs(furuta.defaults())) for c in map(cl.to_plain, xyz)]])
               for name, xyz in furuta.points.items()}
    for name, v in xz.items():     # the projection keeps x and z of each spatial point
        assert np.allclose(v, spatial[name][0, [0, 2]])
    assert cl.viz.drawing(furuta, "xz") is d and cl.viz.drawing(furuta) is not d
    with pytest.raises(ValueError, match="no xz projection"):
        cl.viz.Drawing(cl.single_pendulum(), plane="xz")
    with pytest.raises(ValueError, match="plane must be one of"):
        cl.viz.Drawing(cl.single_pendulum(), plane="top")


def test_structure_claims_of_02_hold():
    sentence = text(T02, "t02-17")
    assert "heavier\" to turn when it is stretched out ($\\cos\\theta_2 = 1$) than when folded" \
        in sentence
    th1, th2 = sp.symbols("theta1 theta2")
    M = cl.to_plain(DOUBLE.eom.mass_matrix).subs(DOUBLE.defaults())
    assert float(M[0, 0].subs(th2, 0)) > float(M[0, 0].subs(th2, np.pi))
    assert M[0, 1] != 0                                   # the links are coupled
    absolute = cl.double_pendulum(angles="absolute")
    listing = text(T02, "t02-30")
    assert "the **diagonal is constant**" in listing and "each entry of $G$ depends on **one** angle" \
        in listing
    Ma = cl.to_plain(absolute.eom.mass_matrix)
    Ga = cl.to_plain(absolute.eom.gravity)
    assert not (Ma[0, 0].free_symbols | Ma[1, 1].free_symbols) & {th1, th2}
    assert Ga[0].free_symbols & {th1, th2} == {th1} and Ga[1].free_symbols & {th1, th2} == {th2}
