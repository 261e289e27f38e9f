"""course_lib.viz: drawings, animations, plots, the Explorer widget and the LaTeX printer."""
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sympy as sp  # noqa: E402

import course_lib as cl  # noqa: E402
from course_lib import viz  # noqa: E402
from course_lib.simulate import simulate  # noqa: E402

@pytest.fixture
def model(catalogue_model):
    """Every drawable (planar) serial chain of the catalogue (course_lib.models.catalogue)."""
    return catalogue_model


@pytest.mark.catalogue("planar", "chain")
def test_drawing_puts_the_tip_at_the_sum_of_the_links(model):
    d = viz.drawing(model)
    assert d is viz.drawing(model), "compiled once per model"
    p = model.parameter_values()
    q = np.array([0.3, -0.7, 1.1][: model.n_dof])
    tip = d.positions(q, p)["tip"]
    lengths = [p[model.parameter_names.index(link.length.name)] for link in model.links]
    absolute = np.cumsum(q) if model.options.get("angles", "relative") == "relative" else q
    expected = [sum(L * np.sin(a) for L, a in zip(lengths, absolute)),
                -sum(L * np.cos(a) for L, a in zip(lengths, absolute))]
    assert np.allclose(tip, expected)
    many = d.positions(np.tile(q[:, None], (1, 5)), p)["tip"]
    assert many.shape == (2, 5) and np.allclose(many[:, 3], expected)
    assert d.positions(q, p)["O"].tolist() == [0.0, 0.0]


def test_drawing_rejects_a_wrong_number_of_coordinates():
    d = viz.drawing(cl.double_pendulum())
    with pytest.raises(ValueError, match="2 coordinates"):
        d.positions(np.zeros(3), cl.double_pendulum().parameter_values())


def run(model, seconds=1.0, n=51):
    x0 = np.r_[np.full(model.n_dof, 0.4), np.zeros(model.n_dof)]
    return simulate(model, x0, (0, seconds), t_eval=np.linspace(0, seconds, n))


@pytest.mark.catalogue("planar", "chain")
def test_animation_is_small_html_with_one_image_per_frame(model):
    html = viz.animate(model, [run(model), run(model)], labels=["a", "b"], frames=12).data
    assert html.count("data:image/png;base64") == 12
    assert len(html) < 12 * 20_000, "frames of a stored animation must stay small"


@pytest.mark.parametrize("kwargs, words", [
    (dict(frames=1), "frames must be between"),
    (dict(frames=500), "frames must be between"),
    (dict(labels=["only one", "two"]), "1 results but 2 labels"),
    (dict(trace="nowhere"), "no point 'nowhere'"),
    (dict(t_span=(5, 6)), "no time interval"),
])
def test_animation_arguments_are_checked(kwargs, words):
    model = cl.single_pendulum()
    with pytest.raises(ValueError, match=words):
        viz.animate(model, run(model), **kwargs)


def test_animation_uses_the_parameters_each_result_recorded():
    model = cl.single_pendulum()
    short = simulate(model, [0.4, 0], (0, 1), p={"L": 0.1}, t_eval=np.linspace(0, 1, 11))
    anim = viz.animate(model, short, frames=3, as_html=False)
    line = anim._fig.axes[0].lines[1]               # the link, drawn at the first frame
    assert np.isclose(np.hypot(line.get_xdata()[-1], line.get_ydata()[-1]), 0.1)


def test_plots_return_their_axes():
    model = cl.double_pendulum()
    res = run(model)
    assert viz.plot_coordinates(res, model=model).get_legend_handles_labels()[1] == ["theta1",
                                                                                     "theta2"]
    assert viz.plot_energy(res, relative=True).get_ylabel() == "relative energy drift"
    assert viz.plot_outputs(res, ["R_x", "R_y"], units="N").get_ylabel() == "R_x, R_y (N)"
    assert len(viz.plot_runs({"a": res, "b": res}, index=1).lines) == 2
    rows = [{"method": "RK45", "error": 1e-5, "cpu_time": 0.01},
            {"method": "ode4", "error": 0.0, "cpu_time": 0.02}]
    assert len(viz.plot_error_vs_cpu(rows).lines) == 2
    with pytest.raises(KeyError, match="no output"):
        viz.plot_outputs(res, "torque")
    import matplotlib.pyplot as plt
    plt.close("all")


def test_plots_show_angles_in_degrees_and_lengths_in_metres(cart_pole):
    res = simulate(cart_pole, [0.1, 0.5, 0.0, 0.0], (0, 1), t_eval=np.linspace(0, 1, 21))
    ax = viz.plot_coordinates(res, model=cart_pole)
    x, theta = ax.lines
    assert np.allclose(x.get_ydata(), res.q[:, 0]) and np.allclose(theta.get_ydata(),
                                                                   np.degrees(res.q[:, 1]))
    assert ax.get_legend_handles_labels()[1] == ["x (m)", "theta (deg)"]
    assert ax.get_ylabel() == "coordinates (m, deg)"
    ax = viz.plot_coordinates(res, model=cart_pole, speeds=True)
    assert ax.get_legend_handles_labels()[1] == ["x_dot (m/s)", "theta_dot (deg/s)"]
    assert ax.get_ylabel() == "speed (m/s, deg/s)"
    assert np.allclose(ax.lines[0].get_ydata(), res.u[:, 0])
    ax = viz.plot_coordinates(res, model=cart_pole, degrees=False)
    assert ax.get_ylabel() == "coordinates (m, rad)"
    assert np.allclose(ax.lines[1].get_ydata(), res.q[:, 1])
    runs = {"a": res, "b": res}
    ax = viz.plot_runs(runs, model=cart_pole, index=0)
    assert ax.get_ylabel() == "x (m)" and np.allclose(ax.lines[0].get_ydata(), res.q[:, 0])
    ax = viz.plot_runs(runs, model=cart_pole, index=1, speeds=True)
    assert ax.get_ylabel() == "theta_dot (deg/s)"
    assert np.allclose(ax.lines[1].get_ydata(), np.degrees(res.u[:, 1]))
    import matplotlib.pyplot as plt
    plt.close("all")


def test_all_angle_models_keep_their_labels():
    model = cl.double_pendulum()
    res = run(model)
    assert viz.plot_coordinates(res, model=model).get_ylabel() == "angle (deg)"
    assert viz.plot_coordinates(res, model=model, speeds=True).get_ylabel() == "speed (deg/s)"
    assert viz.plot_coordinates(res).get_ylabel() == "angle (deg)"       # no model: angles
    assert viz.plot_runs({"a": res}, index=1).get_ylabel() == "q2 (deg)"
    assert viz.plot_runs({"a": res}, index=1, model=model).get_ylabel() == "theta2 (deg)"
    import matplotlib.pyplot as plt
    plt.close("all")


def test_plots_name_a_model_that_does_not_fit_the_result(cart_pole):
    res = run(cl.single_pendulum())
    with pytest.raises(ValueError, match="the result has 1 coordinates but cart-pole .* has 2; "
                                         "pass the model that was simulated"):
        viz.plot_coordinates(res, model=cart_pole)
    with pytest.raises(IndexError, match=r"index 2 is not a coordinate of .*: give 0 to 1 "
                                         r"\(x, theta\)"):
        viz.plot_runs({"a": res}, model=cart_pole, index=2)


def test_explorer_sets_lengths_in_metres_and_angles_in_degrees(cart_pole):
    ex = viz.Explorer(cart_pole, [0.1, 0.3, 0.0, 0.0], (0, 1),
                      initial={"x": (-1, 1), "theta": (-90, 90), "x_dot": (-2, 2)})
    x, theta, x_dot = (ex.controls[k] for k in ("x", "theta", "x_dot"))
    assert (x.description, theta.description, x_dot.description) == (
        "x(0) (m)", "theta(0) (deg)", "x_dot(0) (m/s)")
    assert np.isclose(x.value, 0.1) and np.isclose(theta.value, np.degrees(0.3))
    x.value, x_dot.value, theta.value = 0.5, 1.0, 45.0
    assert np.allclose(ex.result.q[0], [0.5, np.radians(45)])
    assert np.allclose(ex.result.u[0], [1.0, 0.0])
    x_line, theta_line = ex._lines
    assert x_line.axes is not theta_line.axes, "lengths on their own axis"
    assert x_line.axes.get_ylabel() == "position (m)" and theta_line.axes.get_ylabel() == "angle (deg)"
    assert np.allclose(x_line.get_ydata(), ex.result.q[:, 0])
    assert np.allclose(theta_line.get_ydata(), np.degrees(ex.result.q[:, 1]))
    lo, hi = x_line.axes.get_ylim()
    assert lo <= ex.result.q[:, 0].min() and hi >= ex.result.q[:, 0].max()
    assert bytes(ex.image.value).startswith(b"\x89PNG")


def falling_block():
    """A block on a vertical slider under gravity: one length coordinate z, nothing to turn."""
    from sympy.physics import mechanics as me

    from course_lib.models.base import Model, Parameter, newtonian_system
    system, ground = newtonian_system()
    N = ground.frame
    m, g = sp.symbols("m g")
    z, w = me.dynamicsymbols("z w")
    block = me.Particle("block", me.Point("B"), m)
    system.add_joints(me.PrismaticJoint("slider", ground, block, coordinates=z, speeds=w,
                                        joint_axis=N.y))
    system.apply_uniform_gravity(-g * N.y)
    derived = dict(kinetic_energy=m * z.diff() ** 2 / 2, potential_energy=m * g * z,
                   points={"O": (sp.S.Zero, sp.S.Zero), "block": (sp.S.Zero, z)})
    return Model(name="falling block", system=system, derived=derived, gravity=g,
                 parameters=(Parameter(m, "mass", "kg", 1.0),
                             Parameter(g, "gravitational acceleration", "m/s^2", 9.81)))


def test_a_model_of_lengths_only_is_drawn_in_metres():
    model = falling_block()
    res = simulate(model, [0.0, 2.0], (0, 0.5), t_eval=np.linspace(0, 0.5, 11))
    assert np.allclose(res.q[:, 0], 2.0 * res.t - 9.81 * res.t**2 / 2)       # free fall
    ax = viz.plot_coordinates(res, model=model)
    assert ax.get_ylabel() == "position (m)" and np.allclose(ax.lines[0].get_ydata(), res.q[:, 0])
    ex = viz.Explorer(model, [0.0, 2.0], (0, 0.5), initial={"z_dot": (-5, 5)}, trace="block")
    assert ex.controls["z_dot"].description == "z_dot(0) (m/s)"
    ex.controls["z_dot"].value = 3.0
    assert np.isclose(ex.result.u[0, 0], 3.0)
    (line,) = ex._lines
    assert line.axes is ex._ax and ex._ax.get_ylabel() == "position (m)"
    top = 3.0**2 / (2 * 9.81)                                              # highest point
    lo, hi = ex._ax.get_ylim()
    assert np.isclose(line.get_ydata().max(), top, rtol=1e-2) and lo <= 0.0 and hi >= top
    import matplotlib.pyplot as plt
    plt.close("all")


def test_explorer_resimulates_and_redraws_on_a_slider_change():
    model = cl.double_pendulum()
    ex = viz.Explorer(model, np.radians([30, 0, 0, 0]), (0, 2), parameters={"m2": (0.1, 2.0)},
                      initial={"theta1": (-90, 90), "theta2_dot": (-100, 100)})
    first, png = ex.result, bytes(ex.image.value)
    assert png.startswith(b"\x89PNG")
    ex.controls["theta1"].value = 45.0
    assert np.isclose(ex.result.q[0, 0], np.radians(45)) and ex.result is not first
    assert bytes(ex.image.value) != png
    ex.controls["m2"].value = 1.0
    assert np.isclose(ex.result.p[model.parameter_names.index("m2")], 1.0)
    ex.controls["theta2_dot"].value = 50.0
    assert np.isclose(ex.result.u[0, 1], np.radians(50))
    assert len(ex.timings) == 4 and all(t["total"] > 0 for t in ex.timings)
    assert "energy drift" in ex.message.value


def test_explorer_names_what_is_wrong():
    model = cl.double_pendulum()
    with pytest.raises(KeyError, match="Did you mean 'm2'"):
        viz.Explorer(model, np.zeros(4), parameters={"m3": (0, 1)})
    with pytest.raises(KeyError, match="no state 'phi'"):
        viz.Explorer(model, np.zeros(4), initial={"phi": (0, 1)})
    with pytest.raises(ValueError, match="needs 4"):
        viz.Explorer(model, np.zeros(3))
    with pytest.raises(ValueError, match="range"):
        viz.Explorer(model, np.zeros(4), parameters={"m2": (1, 1)})


def test_explorer_reports_a_failed_simulation_and_keeps_the_last_picture(monkeypatch):
    ex = viz.Explorer(cl.single_pendulum(), [0.5, 0.0], (0, 1), parameters={"m": (0.1, 1)})
    png = bytes(ex.image.value)
    sim = sys.modules["course_lib.simulate"]      # cl.simulate is the function of that name

    def broken(*args, **kwargs):
        raise sim.SimulationError("boom", time=0.5, cause=sim.NONFINITE)
    monkeypatch.setattr(sim, "simulate", broken)
    ex.controls["m"].value = 0.7
    assert "simulation failed" in ex.message.value and bytes(ex.image.value) == png


@pytest.mark.parametrize("expr, latex", [
    (sp.Symbol("theta1_dot"), r"\dot{\theta}_{1}"),
    (sp.Symbol("phi_ddot"), r"\ddot{\phi}"),
    (sp.Symbol("x_dddot"), r"\dddot{x}"),
    (sp.Symbol("theta"), r"\theta"),
    (sp.Function("theta2")(sp.Symbol("t")).diff(sp.Symbol("t")), r"\dot{\theta}_{2}"),
])
def test_latex_dots_the_rates(expr, latex):
    assert viz.latex(expr) == latex


def test_sliders_redraw_and_keep_the_last_picture_when_drawing_fails():
    from course_lib.viz import Sliders

    def draw(fig, omega):
        if omega > 5:
            raise ValueError("too fast")
        fig.clear()
        fig.add_subplot().plot([0, 1], [0, omega])
        return f"omega {omega:g}"

    box = Sliders(draw, {"omega": (1.0, 10.0, 0.5, 2.0)})
    first = box.image.value
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and box.message.value == "omega 2"
    box.controls["omega"].value = 4.0
    second = box.image.value
    assert second != first and box.message.value == "omega 4"
    box.controls["omega"].value = 6.0
    assert box.image.value == second
    assert "could not draw" in box.message.value and "too fast" in box.message.value


def test_sliders_bad_inputs_say_what_to_give():
    from course_lib.viz import Sliders
    with pytest.raises(TypeError, match="draw must be a function"):
        Sliders("plot", {"a": (0, 1)})
    with pytest.raises(ValueError, match="at least one slider"):
        Sliders(lambda fig: None, {})
    with pytest.raises(ValueError, match="outside"):
        Sliders(lambda fig, a: None, {"a": (0.0, 1.0, 0.1, 2.0)})
    with pytest.raises(ValueError, match="empty"):
        Sliders(lambda fig, a: None, {"a": (1.0, 0.0)})


def test_sliders_take_choices_as_toggle_buttons():
    from course_lib.viz import Sliders
    seen = []
    box = Sliders(lambda fig, a, branch: seen.append((a, branch)),
                  {"a": (0.0, 1.0), "branch": ["open", "crossed"]})
    box.controls["branch"].value = "crossed"
    assert seen == [(0.5, "open"), (0.5, "crossed")]
