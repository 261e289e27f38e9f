"""course_lib.viz.spatial: the 3-D points against a hand derivation, the drawing, the animation."""
from types import SimpleNamespace

import numpy as np
import pytest

import course_lib as cl
import course_lib.viz.spatial as sv


@pytest.fixture(scope="module")
def model():
    return cl.furuta_pendulum()


def test_points_equal_the_hand_kinematics(model):
    # Arm along A.x = (c1, s1, 0); the pendulum turned about A.x by theta2 from hanging, so its tip
    # is the pivot plus L2 (sin theta2 A.y - cos theta2 N.z), A.y = (-s1, c1, 0).
    p = model.parameter_values(L1=0.11, L2=0.23)
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, size=(2, 25))
    pos = sv.spatial(model).positions(q, p)
    c1, s1, c2, s2 = np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])
    pivot = np.stack([0.11 * c1, 0.11 * s1, 0 * c1])
    tip = pivot + 0.23 * np.stack([-s2 * s1, s2 * c1, -c2])
    np.testing.assert_allclose(pos["P"], pivot, atol=1e-14)
    np.testing.assert_allclose(pos["tip"], tip, atol=1e-14)
    np.testing.assert_allclose(pos["O"], 0.0)
    # the extent contains every configuration
    assert sv.spatial(model).extent(p) >= np.max(np.linalg.norm(tip, axis=0))


def test_drawing_is_wide_enough_and_labelled(model):
    fig = cl.viz.draw3d(model, [0.3, 2.8], title="Furuta")
    assert min(fig.get_size_inches() * fig.dpi) >= 400
    ax = fig.axes[0]
    texts = {t.get_text().strip() for t in ax.texts}
    assert {"O", "P", "tip", "N.x", "N.y", "N.z"} <= texts
    assert ax.name == "3d"


def run_of(t, a):
    return SimpleNamespace(t=t, q=np.column_stack([0.5 * t, np.pi - a * np.cos(5 * t)]), p=None)


def test_animation_is_offline_html_with_one_frame_each_and_a_smooth_trace(model):
    t = np.linspace(0, 1, 11)
    html = cl.viz.animate3d(model, [run_of(t, 0.3), run_of(t, 0.5)], labels=["a", "b"],
                            frames=6).data
    assert html.count("data:image/png") == 6
    assert "font-awesome" not in html and "http" not in html.split("<script")[0]
    anim = cl.viz.animate3d(model, run_of(t, 0.3), frames=3, as_html=False)
    anim._init_draw()
    anim._func(2)
    fig = anim._fig
    assert min(fig.get_size_inches() * fig.dpi) >= 400
    trace = [ln for ln in fig.axes[0].lines if ln.get_alpha() == 0.6 and ln.get_color() == "C0"]
    xs = trace[-1].get_data_3d()[0]
    assert len(xs) >= cl.viz.animation.TRACE_SAMPLES   # not only through the 11 samples


@pytest.mark.parametrize("call, words", [
    (lambda m: cl.viz.draw3d(cl.single_pendulum(), [0.1]), "three coordinates"),
    (lambda m: cl.viz.draw3d(m, [0.1]), "2 coordinates"),
    (lambda m: cl.viz.animate3d(m, run_of(np.linspace(0, 1, 5), 0.1), frames=1), "between 2"),
    (lambda m: cl.viz.animate3d(m, [], frames=5), "at least one"),
    (lambda m: cl.viz.animate3d(m, run_of(np.linspace(0, 1, 5), 0.1), trace="knee"),
     "no point 'knee'"),
    (lambda m: cl.viz.animate3d(m, SimpleNamespace(t=np.linspace(0, 1, 5), q=np.zeros((5, 3))),
                                frames=3), "3 coordinates per sample"),
    (lambda m: cl.viz.animate3d(m, run_of(np.linspace(0, 1, 5), 0.1), labels=["a", "b"]),
     "1 results but 2 labels"),
])
def test_bad_inputs_are_explained(model, call, words):
    with pytest.raises(ValueError, match=words):
        call(model)
