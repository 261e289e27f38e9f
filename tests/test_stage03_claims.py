"""Every claim of the stage 03 notebooks that a simulation or the widget could contradict.

Each test reads the sentence from its cell (by id), takes the numbers it states and computes
them again with the catalogue model; where the notebook prints the numbers, its stored output is
read too. Independent routes where they exist: the weight of the linkage from its masses, the
prescribed crank motion against the forward simulation driven by the computed torque.
"""
import re

import numpy as np
import pytest

import course_lib as cl
from course_lib import four_bar_dynamics as fbd
from course_lib.kinematics import four_bar as kin

from test_stage_claims import cell, numbers, stored_output, text  # tests/ is on sys.path

T03 = "tutorials/03_four_bar.ipynb"
S03 = "solutions/03_four_bar.ipynb"


@pytest.fixture(scope="module")
def model():
    return cl.four_bar()


@pytest.fixture(scope="module")
def geo(model):
    d = model.defaults()
    return kin.FourBarGeometry(d["L0"], d["L1"], d["L2"], d["L3"], coupler_point=(d["aP"], d["hP"]))


def test_the_three_routes_agree(model):
    printed = stored_output(T03, "t03-17")
    hand, kane, packaged = numbers(r"by hand (-?[\d.]+), Kane (-?[\d.]+), cl.four_bar (-?[\d.]+)",
                                   printed, "t03-17")
    assert "agree to rounding" in text(T03, "t03-18")
    assert hand == pytest.approx(kane, abs=1e-9) and hand == pytest.approx(packaged, abs=1e-9)


def test_pinocchio_and_our_four_bar_agree_over_the_free_swing(model, geo, pin):
    """t03-19b..d (issue 20): the free swing from rest at 60 deg through our saddle-point solve
    and through Pinocchio's constrainedDynamics, from the same values; the bound the text states."""
    assert "Release both from rest at 60°" in text(T03, "t03-19b")
    (bound,) = numbers(r"agree to within \$10\^\{(-\d+)\}\$ rad over the whole swing",
                       text(T03, "t03-19d"), "t03-19d")
    printed = stored_output(T03, "t03-19c")
    assert f"largest difference over 3 s: below 1e{int(bound):03d} rad" in printed
    (swept,) = numbers(r"crank swings over (\d+) deg", printed, "t03-19c")
    x0 = kin.initial_state(geo, np.radians(60), 0.0, branch="open")
    times = np.linspace(0, 3, 301)
    ours = fbd.simulate(model, x0, (0, 3), t_eval=times, rtol=1e-10, atol=1e-12, outputs=False)
    theirs = cl.simulate(cl.independent.four_bar_rhs(model), x0, (0, 3), t_eval=times,
                         rtol=1e-10, atol=1e-12)
    gap = np.abs(ours.x[:, 0] - theirs.x[:, 0]).max()
    assert gap < 10.0 ** bound
    assert gap > 0                                  # two computations, not one curve drawn twice
    assert abs(np.degrees(np.ptp(ours.x[:, 0])) - swept) < 0.5    # a real swing (314 deg)


def test_pin_forces_over_a_cycle(model):
    sentence = text(T03, "t03-22")
    (weight_said,) = numbers(r"whole linkage \(about ([\d.]+) N\)", sentence, "t03-22")
    d = model.defaults()
    weight = d["g"] * (d["m1"] + d["m2"] + d["m3"])
    assert abs(weight - weight_said) < 0.5
    (turns,) = numbers(r"Drive the crank at a constant ([\d.]+) turns per second",
                       text(T03, "t03-20"), "t03-20")
    turn = np.linspace(0, 2 * np.pi, 721)
    cycle = fbd.inverse_dynamics(model, turn, np.full_like(turn, 2 * np.pi * turns),
                                 np.zeros_like(turn), branch="open")
    peak = {pin: np.hypot(cycle.outputs[f"F_{pin}_x"], cycle.outputs[f"F_{pin}_y"]).max()
            for pin in ("O", "A", "B", "O4")}
    assert "the peak force in every pin exceeds the weight" in sentence
    assert min(peak.values()) > weight
    assert "crank's pins $O$ and $A$ carry the largest forces" in sentence
    assert min(peak["O"], peak["A"]) > max(peak["B"], peak["O4"])
    assert "The torque changes sign four times a turn" in sentence
    signs = np.sign(cycle.torque)
    assert int(np.count_nonzero(signs != np.roll(signs, 1))) == 4


def test_the_computed_torque_reproduces_the_crank_motion(model, geo):
    sentence = text(T03, "t03-24")
    (bound,) = numbers(r"better than \$10\^\{(-\d+)\}\$ rad over two cycles", sentence, "t03-24")
    A, T = 0.5, 0.5
    w = 2 * np.pi / T

    def prescribed(t):
        return np.pi / 2 + A * np.sin(w * t), A * w * np.cos(w * t), -A * w**2 * np.sin(w * t)

    times = np.linspace(0, 2 * T, 401)
    start = kin.initial_state(geo, np.pi / 2, A * w, branch="open")
    run = fbd.simulate(model, start, (0, 2 * T), t_eval=times, rtol=1e-10, atol=1e-12,
                       inputs=lambda t, x: fbd.inverse_dynamics(model, *prescribed(t),
                                                                branch="open").torque,
                       outputs=False)
    assert np.abs(run.q[:, 0] - prescribed(times)[0]).max() < 10 ** bound


@pytest.mark.parametrize("where", [(T03, "t03-26"), (S03, "s03-40")])
def test_drift_and_its_cure(model, geo, where):
    sentence = text(*where)
    assert "about a millimetre in 20 s" in sentence
    (bound_b,) = numbers(r"Baumgarte.*?below \$10\^\{(-\d+)\}\$ m", sentence, where)
    x0 = kin.initial_state(geo, np.radians(60), 0.0, branch="open")
    gaps = {}
    for cure in (None, "baumgarte", "projection"):   # the largest gap over the whole run
        run = cl.simulate(fbd.numeric(model, stabilization=cure), x0, (0, 20), rtol=1e-6,
                          atol=1e-9, outputs=False, t_eval=np.linspace(0, 20, 2001))
        gaps[cure] = float(np.linalg.norm(kin.loop_closure(geo, run.x[:, :3]), axis=-1).max())
    assert 3e-4 < gaps[None] < 3e-3
    assert gaps["baumgarte"] < 10 ** bound_b
    if where[0] == T03:
        (bound_p,) = numbers(r"projection below \$10\^\{(-\d+)\}\$ m", sentence, where)
        assert gaps["projection"] < 10 ** bound_p


def test_free_angles_part_by_more_than_half_a_metre_within_half_a_second(model, geo):
    sentence = text(S03, "s03-30")
    assert "within half a second the two ends $B$ are more than half a metre apart" in sentence
    from scipy.integrate import solve_ivp
    dyn = fbd.numeric(model)
    p = dyn.params()
    tree = dyn._tree
    x0 = kin.initial_state(geo, np.radians(60), 0.0, branch="open")
    run = solve_ivp(lambda t, x: np.concatenate([x[3:], np.linalg.solve(
        tree.mass_matrix(x, p), tree.forcing(t, x, np.zeros(1), p))]), (0, 0.5), x0,
        t_eval=np.linspace(0, 0.5, 51), rtol=1e-10, atol=1e-12)
    gaps = np.linalg.norm(kin.loop_closure(geo, run.y[:3].T), axis=-1)
    assert gaps.max() > 0.5


def test_the_widget_examples_are_the_grashof_types_named():
    sentence = text(T03, "t03-26")
    found = re.findall(r"`L0 = ([\d.]+), L1 = ([\d.]+)` \(([a-z -]+):", sentence)
    assert len(found) == 3, sentence
    for L0, L1, kind in found:
        geo = kin.FourBarGeometry(float(L0), float(L1), 0.30, 0.25)
        assert geo.grashof.kind == kind, (L0, L1, geo.grashof.kind)
    # the defaults the widget starts from are the model's
    explore = cell(T03, "t03-27").source
    starts = dict(re.findall(r'"(L\d)": \(\*lengths, ([\d.]+)\)', explore))
    model = cl.four_bar()
    assert {k: float(v) for k, v in starts.items()} == {
        k: model.defaults()[k] for k in ("L0", "L1", "L2", "L3")}, starts


# --- every route to the torque that Question 6 suggests is workable (issue 18: sp.solve took 132 s)
@pytest.fixture(scope="module")
def q6_namespace():
    """The solution's cells up to Question 6, run in this process as a student's kernel would."""
    import os

    import nbformat
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    nb = nbformat.read(root / S03, as_version=4)
    namespace, here = {}, os.getcwd()
    os.chdir(root / "solutions")
    try:
        for c in nb.cells:
            if c.get("id") == "s03-22":
                break
            if c.cell_type == "code":
                source = "\n".join(ln for ln in c.source.splitlines() if not ln.startswith("%"))
                exec(compile(source, c.get("id"), "exec"), namespace)   # noqa: S102
    finally:
        os.chdir(here)
    return namespace


def test_each_route_to_the_torque_the_text_suggests_gives_the_crank_torque(q6_namespace, model):
    """The routes of s03-22, each run as a student would (no timing here: the rule that each
    takes about a second is measured by hand, see the closing note of issue 18; the plain
    sp.solve the text warns of takes half a minute)."""
    import sympy as sp

    words = " ".join(text(S03, "s03-22").split())
    g = q6_namespace
    tau, lam1, lam2, rows = g["tau"], g["lam1"], g["lam2"], g["rows"]
    put_in = {lam1: g["lambda_x"], lam2: g["lambda_y"]}
    routes = {
        "`rows[0].subs(tau, 0).subs({lam1: lambda_x, lam2: lambda_y})`":
            lambda: rows[0].subs(tau, 0).subs(put_in),
        "`sp.solve(rows, [tau, lam1, lam2])`":
            lambda: sp.solve(rows, [tau, lam1, lam2], dict=True)[0][tau],
        "`sp.solve(row, tau, simplify=False)`":
            lambda: sp.solve(rows[0].subs(put_in), tau, simplify=False)[0],
    }
    for snippet, route in routes.items():
        assert snippet in words, snippet
        result = cl.check.crank_torque(route(), model, question="tau")
        assert result.status == "pass", (snippet, result.message)
    assert "plain `sp.solve(row, tau)` first simplifies" in words
