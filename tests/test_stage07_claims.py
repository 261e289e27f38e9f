"""Every claim of the stage 07 notebooks that a simulation or a computation could contradict.

Numbers are read from the notebook sentences (by cell id) where a sentence states one, and
computed again here from the model: the eigenvalues of its linearization, its reduction, the
raw DAE's matrix, simulations. A sentence edited so that it no longer matches fails here.
"""
import re
from pathlib import Path

import matplotlib
import nbformat
import numpy as np
import pytest

import course_lib as cl
from course_lib.check import vehicle as quantities
from course_lib.models.vehicle import PAPER_STEERING, vehicle, vehicle_dae

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parents[1]
SOL, TUT = "solutions/07_vehicle_dae.ipynb", "tutorials/07_vehicle_dae.ipynb"
STEER = [PAPER_STEERING["delta_fl"], PAPER_STEERING["delta_fr"]]


def cell(path, cell_id):
    nb = nbformat.read(ROOT / path, as_version=4)
    for c in nb.cells:
        if c.get("id") == cell_id:
            return c
    raise AssertionError(f"{path} has no cell {cell_id!r}; the claim test must follow the notebook")


def text(path, cell_id):
    return " ".join(cell(path, cell_id).source.split())


def number(pattern, path, cell_id):
    sentence = text(path, cell_id)
    match = re.search(pattern, sentence)
    assert match, f"{path} {cell_id}: the sentence no longer says {pattern!r}:\n{sentence}"
    return float(match.group(1).replace(",", "").replace("−", "-"))


@pytest.fixture(scope="module")
def car():
    return vehicle()


@pytest.fixture(scope="module")
def numeric(car):
    return cl.codegen.numeric(car.eom, parameters=[p.symbol for p in car.parameters])


def test_roll_eigenvalue_near_the_stated_one(car, numeric):
    stated = number(r"eigenvalue at rest is near (−?-?\d+) 1/s", SOL, "s07-40")
    assert stated == number(r"eigenvalue at rest is near (−?-?\d+) 1/s", TUT, "t07-18")
    p, x0, r = car.parameter_values(), np.zeros(6), np.zeros(2)
    h = 1e-7
    J = np.column_stack([(numeric.rhs(0.0, x0 + h * e, r, p) - numeric.rhs(0.0, x0 - h * e, r, p))
                         / (2 * h) for e in np.eye(6)])
    lam, vec = np.linalg.eig(J)
    k = np.argmin(lam.real)
    assert abs(lam[k].imag) < 1e-6 and lam[k].real == pytest.approx(stated, rel=0.01)
    # that mode is the roll: the roll rate is its largest component
    assert np.argmax(np.abs(vec[:, k])) == 5


def test_raw_dae_matrix_has_the_stated_rank(car):
    rank, size = number(r"rank (\d+) of \d+", SOL, "s07-29"), number(r"rank \d+ of (\d+)", SOL, "s07-29")
    d = car.defaults()
    assert quantities.raw_dae_rank(car, d) == rank == 6
    assert quantities._raw_size(car, d) == size == 16
    with pytest.raises(cl.dae.DAEError, match="rank 6 of 16"):
        cl.dae.naive_explicit(vehicle_dae(car), np.zeros(6), (0.0, 1.0))


def test_reduction_sizes_stated_in_the_tutorial(car):
    stated = number(r"in terms of the accelerations instead \(([\d,]+)\)", TUT, "t07-10")
    sizes = cl.dae.reduce(vehicle_dae(car)).sizes
    assert sizes["unknowns in accelerations"] == stated
    assert sizes["unknowns"] > 10_000 > sizes["unknowns in accelerations"]       # "tens of thousands"
    assert sizes["cse"] < sizes["explicit"]                                       # "shrinks"


def test_by_hand_mass_matrix_is_not_symmetric_but_invertible():
    """The solution's own cells (Part 1), run here: M_red not symmetric, invertible."""
    ns = {}
    for cid in ("s07-01", "s07-03", "s07-05", "s07-09", "s07-12"):
        src = cell(SOL, cid).source.replace("%matplotlib inline", "")
        exec(compile(src, f"{SOL}:{cid}", "exec"), ns)
    import sympy as sp
    M = cl.to_plain(ns["M_red"])
    vals = {sp.Symbol(k): v for k, v in cl.double_pendulum().defaults().items()}
    rng = np.random.default_rng(7)
    for _ in range(3):
        at = {**vals, sp.Symbol("theta1"): rng.uniform(-3, 3), sp.Symbol("theta2"): rng.uniform(-3, 3)}
        Mn = np.array(M.subs(at), dtype=float)
        assert abs(Mn[0, 1] - Mn[1, 0]) > 1e-4 * np.abs(Mn).max()
        assert abs(np.linalg.det(Mn)) > 1e-6 * np.abs(Mn).max() ** 2


def test_defaults_are_neutral_steer_and_the_bike_is_not(car):
    assert "no longer neutral-steer" in text(SOL, "s07-34")
    bike = dict(a=1.2, b=1.8, C_alpha_f=5e4, C_alpha_r=7e4)
    for values, neutral in (({}, True), (bike, False)):
        d = {**car.defaults(), **values}
        K = (d["m_s"] + d["m_u"]) * (d["b"] / d["C_alpha_f"] - d["a"] / d["C_alpha_r"])
        assert (abs(K) < 1e-12) == neutral


def test_idas_reaches_the_end_and_agrees_with_the_reduced_form(car, numeric):
    assert "IDAS" in text(SOL, "s07-29")
    dae = vehicle_dae(car)
    times = np.linspace(0.1, 10.0, 100)
    raw = cl.dae.solve_dae(dae, np.zeros(6), (0.0, 10.0), inputs=STEER, t_eval=times)
    assert raw.success and raw.t[-1] == pytest.approx(10.0)
    ref = cl.simulate(numeric, np.zeros(6), (0.0, 10.0), inputs=STEER, t_eval=times, rtol=1e-10,
                      atol=1e-12, p=car.parameter_values(), outputs=False)
    assert np.max(np.abs(raw.x[:, 2] - ref.x[:, 2])) < 1e-6 * np.max(np.abs(ref.x[:, 2]))


def test_roll_in_the_animated_turn_goes_outwards_overshoots_and_settles(car, numeric):
    assert "rolls outwards and creeps to its steady roll without overshoot" in text(TUT, "t07-16")
    run = cl.simulate(numeric, np.zeros(6), (0.0, 3.0), inputs=[0.2, 0.2], p=car.parameter_values(),
                      t_eval=np.linspace(0.0, 3.0, 301), outputs=False, rtol=1e-9, atol=1e-12)
    phi = run.x[:, 2]
    steady = quantities._steady(car, car.defaults(), 0.2)[0]
    assert steady > 0 and np.all(phi[1:] > 0)               # outwards: G to the right, left turn
    assert np.all(np.diff(phi) > 0) and phi.max() < steady   # no overshoot
    assert abs(phi[-1] / steady - 1) < 1e-2                  # within 1 % after 3 s


def test_long_compiled_runs_agree_after_1000_s(car):
    """s07-42 prints both rolls after 1000 s to 6 decimals: they agree to that."""
    out = "".join(o.get("text", "") for o in cell(SOL, "s07-42").outputs)
    a, b = (float(v) for v in re.findall(r"(-?\d+\.\d+) rad", out))
    assert a == b
    # and both are the steady roll of the paper's turn (left and right wheels steered apart)
    f = cl.codegen.numeric(car.eom, parameters=[p.symbol for p in car.parameters])
    run = cl.simulate(f, np.zeros(6), (0.0, 60.0), inputs=STEER, p=car.parameter_values(),
                      t_eval=[60.0], outputs=False, rtol=1e-10, atol=1e-12)
    assert round(run.x[-1, 2], 6) == a


# --- the paper's inertias against a real car's (issue 20, item 6) --------------------------------
def _eigen(numeric, p):
    """Eigenvalues and eigenvectors at rest, by central differences of the generated rhs (not
    the tutorial's complex-step linearization)."""
    x0, r, h = np.zeros(6), np.zeros(2), 1e-6
    J = np.column_stack([(numeric.rhs(0.0, x0 + h * e, r, p) - numeric.rhs(0.0, x0 - h * e, r, p))
                         / (2 * h) for e in np.eye(6)])
    return np.linalg.eig(J)


def _step(numeric, p):
    times = np.r_[np.linspace(0.0, 0.5, 5001), 8.0]
    run = cl.simulate(numeric, np.zeros(6), (0.0, 8.0), inputs=STEER, p=p, t_eval=times,
                      rtol=1e-10, atol=1e-12, outputs=False)
    r = run.x[:-1, 4]
    k = int(np.argmax(r >= 0.632 * run.x[-1, 4]))          # the first sample past 63 %
    t63 = np.interp(0.632 * run.x[-1, 4], r[k - 1:k + 1], run.t[k - 1:k + 1])
    return t63, run.x[-1]


def test_the_realistic_set_is_derived_as_its_docstring_says(car):
    from course_lib.models.vehicle import REALISTIC
    from course_lib.families.vehicle.model import realistic_parameters
    d = car.defaults()
    assert set(REALISTIC) == {"J_x", "J_y", "J_z", "I_z", "c_f", "c_r"}
    ab = d["a"] * d["b"]
    assert REALISTIC["J_z"] == pytest.approx(d["m_s"] * ab)       # dynamic index 1
    assert REALISTIC["J_x"] == pytest.approx(d["m_s"] * 0.6 ** 2)
    assert REALISTIC["J_y"] == pytest.approx(REALISTIC["J_z"] - REALISTIC["J_x"])
    # the unsprung mass as two point masses at the axles, split statically: m_u a b exactly
    other = realistic_parameters({"a": 1.1, "b": 1.58, "m_u": 300.0})
    L = 1.1 + 1.58
    assert other["I_z"] == pytest.approx(300.0 * (1.58 / L * 1.1 ** 2 + 1.1 / L * 1.58 ** 2))
    # the dampers: damping ratio 0.5 of the body rolling about a fixed axis
    roll_damping = (REALISTIC["c_f"] + REALISTIC["c_r"]) * d["t_w"] ** 2 / 2
    K = d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"]
    J = REALISTIC["J_x"] + d["m_s"] * d["h_g"] ** 2
    assert roll_damping / (2 * np.sqrt(K * J)) == pytest.approx(0.5)
    # Rajamani's sedan (m 1573 kg, I_z 2873 kg m^2, l_f 1.1 m, l_r 1.58 m): dynamic index near 1
    assert 2873 / (1573 * 1.1 * 1.58) == pytest.approx(1.05, abs=0.005)


@pytest.mark.parametrize("values, words", [
    ({"J_q": 1.0}, r"unknown vehicle parameters \['J_q'\]"),
    ({"K_phi_f": 1000.0, "K_phi_r": 1000.0}, "do not hold the rolled body's weight"),
])
def test_the_realistic_set_refuses_what_it_cannot_size(values, words):
    from course_lib.families.vehicle.model import realistic_parameters
    with pytest.raises(ValueError, match=words):
        realistic_parameters(values)


def test_the_two_parameter_sets_as_the_tutorial_states(car, numeric):
    from course_lib.models.vehicle import REALISTIC
    from test_stage_claims import stored_output
    before = text(TUT, "t07-17b")
    after = text(TUT, "t07-17d")
    d = car.defaults()
    real = {**d, **REALISTIC}
    assert "over 5,000 kg m² for this body alone" in before and d["m_s"] * d["a"] * d["b"] > 5000
    over = number(r"some ([\d,]+) with the axles", TUT, "t07-17b")
    assert abs(real["J_z"] + real["I_z"] - over) <= 100
    paper_total = number(r"nearly fifty times the paper's (\d+)", TUT, "t07-17b")
    assert paper_total == d["J_z"] + d["I_z"]
    assert 45 < (real["J_z"] + real["I_z"]) / paper_total < 50
    paper_p, real_p = car.parameter_values(), car.parameter_values(REALISTIC)
    t63_paper, end_paper = _step(numeric, paper_p)
    t63_real, end_real = _step(numeric, real_p)
    assert number(r"63 % of its steady value ([\d.]+) ms", TUT, "t07-17d") == round(1e3 * t63_paper, 1)
    assert number(r"with a car's inertias it takes (\d+) ms", TUT, "t07-17d") == round(1e3 * t63_real)
    # the steady turn holds no damping, and inertia only through the yawing body's gyroscopic
    # roll moment: the same yaw rate and lateral velocity, the roll moved by the stated 0.02 %
    assert "The steady yaw rate is the same for both" in after
    np.testing.assert_allclose(end_real[[3, 4]], end_paper[[3, 4]], rtol=1e-6)
    moved = number(r"the steady roll of the paper's turn by ([\d.]+) %", TUT, "t07-17b")
    assert round(100 * abs(end_real[2] / end_paper[2] - 1), 2) == moved
    # ... and that is the gyroscopic term: without the difference J_y - J_z it is gone
    spin_free = car.parameter_values({**REALISTIC, "J_y": REALISTIC["J_z"]})
    _, end_spin_free = _step(numeric, spin_free)
    assert abs(end_spin_free[2] / end_paper[2] - 1) < 0.1 * abs(end_real[2] / end_paper[2] - 1)
    lam_p, vec_p = _eigen(numeric, paper_p)
    lam_r, vec_r = _eigen(numeric, real_p)

    def roll(lam, vec):
        return lam[[k for k in range(6) if abs(lam[k]) > 1e-6 and np.argmax(np.abs(vec[:, k])) in (2, 5)]]
    roll_p, roll_r = roll(lam_p, vec_p), roll(lam_r, vec_r)
    assert "overdamp the roll" in before and "two real eigenvalues" in after
    assert len(roll_p) == 2 and np.all(np.abs(roll_p.imag) < 1e-9) and np.all(roll_p.real < 0)
    assert len(roll_r) == 2 and abs(roll_r[0].imag) > 1.0                 # a damped oscillation
    zeta = -roll_r[0].real / abs(roll_r[0])
    assert number(r"damping ratio (0\.\d+)", TUT, "t07-17d") == round(zeta, 2)
    assert number(r"about (\d) Hz", TUT, "t07-17d") == round(abs(roll_r[0]) / (2 * np.pi))
    assert number(r"largest eigenvalue falls from (\d+) to", TUT, "t07-17d") == round(np.abs(lam_p).max())
    assert number(r"largest eigenvalue falls from \d+ to (\d+) 1/s", TUT, "t07-17d") == round(
        np.abs(lam_r).max())
    printed = stored_output(TUT, "t07-17c")
    assert f"{1e3 * t63_paper:13.1f} ms{1e3 * t63_real:15.0f} ms" in printed
    assert f"{np.abs(lam_p).max():12.0f} 1/s{np.abs(lam_r).max():14.1f} 1/s" in printed
    assert f"{zeta:18.2f}" in printed.splitlines()[4]
    assert "steady yaw rates equal: below 1e-06 apart" in printed


# --- the roll animation (issue 20, item 7) --------------------------------------------------------
def test_the_roll_animation_states_its_exaggeration_and_reads_out_the_true_roll(car, numeric):
    source = cell(TUT, "t07-17").source
    factor = float(re.search(r"exaggeration = (\d+)", source).group(1))
    assert number(r"draws the roll (\d+) times larger", TUT, "t07-16") == factor
    assert 'exaggerate={"phi": exaggeration}, readout="phi"' in source
    turn = cl.simulate(car, np.zeros(6), (0.0, 3.0), inputs=[0.2, 0.2],
                       t_eval=np.linspace(0.0, 3.0, 151), outputs=False)
    assert number(r"A roll of about ([\d.]+)°", TUT, "t07-16") == round(np.degrees(turn.q[:, 2].max()), 1)
    anim = cl.viz.animate(car, turn, frames=5, trace="G", exaggerate={"phi": factor},
                          readout="phi", axis_labels=("right (m)", "height (m)"), as_html=False)
    anim._init_draw()
    ax = anim._fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("right (m)", "height (m)")
    for i, t in enumerate(np.linspace(0.0, 3.0, 5)):
        anim._func(i)
        texts = [x.get_text() for x in ax.texts]
        assert f"phi drawn x {factor:g}" in texts
        phi = np.interp(t, turn.t, turn.q[:, 2])
        assert any(f"t = {t:.2f} s\nphi = {np.degrees(phi) + 0.0:.2f} deg" == x for x in texts)
        (body,) = [ln for ln in ax.lines if ln.get_marker() == "o"]     # joints: ..., O, R, G
        xs, ys = body.get_data()
        drawn = np.arctan2(xs[-1] - xs[-2], ys[-1] - ys[-2])
        assert drawn == pytest.approx(factor * phi, abs=1e-9)


@pytest.mark.parametrize("kwargs, error, words", [
    (dict(exaggerate={"theta": 2.0}), KeyError, "no coordinate 'theta'"),
    (dict(exaggerate={"phi": -1.0}), ValueError, "must be a positive number"),
    (dict(readout="roll"), KeyError, "no coordinate 'roll'"),
])
def test_the_animation_refuses_bad_exaggerations_and_readouts(car, kwargs, error, words):
    from types import SimpleNamespace
    run = SimpleNamespace(t=np.linspace(0, 1, 5), q=np.zeros((5, 3)))
    with pytest.raises(error, match=words):
        cl.viz.animate(car, run, frames=3, trace="G", as_html=False, **kwargs)


def test_the_tutorial_checks_the_roll_gain_on_another_body_than_the_exercises(car):
    """t07-14/15 (issue 19): the closed form is checked for a taller body (h_g = 0.55 m), so no
    output of the tutorial states exercise 07's Question 5 answer (the gain at car.defaults())."""
    d = car.defaults()
    answer = d["m_s"] * d["h_g"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"])
    assert answer == pytest.approx(quantities.roll_gain(car, d), rel=1e-9)
    words = " ".join(text(TUT, "t07-14").split())
    assert "$h_g = 0.55$ m instead of 0.3 m" in words and d["h_g"] == 0.3
    taller = dict(d, h_g=0.55)
    printed = "".join(o.get("text", "") for o in cell(TUT, "t07-15").outputs)
    shown = float(re.search(r"closed form ([\d.]+), model", printed).group(1))
    assert shown == pytest.approx(quantities.roll_gain(car, taller), abs=1e-8)
    nb = nbformat.read(ROOT / TUT, as_version=4)
    outputs = "\n".join(str(o) for c in nb.cells for o in c.get("outputs", []))
    for digits in (3, 4, 5):            # the answer at any precision a student would copy
        assert f"{answer:.{digits}g}" not in outputs, f"{answer:.{digits}g}"
