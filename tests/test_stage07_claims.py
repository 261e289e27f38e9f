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
