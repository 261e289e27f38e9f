"""Every claim of the stage-04 notebooks that a simulation or the widget could contradict.

Each test reads the sentence from its cell (by id), takes the numbers it states and computes them
again, with an independent construction where one exists (the distal lines' intersection for the
parallel singularity, a leg's stretched length for the serial one). A sentence edited so that it
no longer matches fails here, quoted.
"""
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

import course_lib as cl
from course_lib.kinematics import parallel as pk

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = "tutorials/04_parallel_platforms.ipynb"
SOLUTION = "solutions/04_parallel_platforms.ipynb"
pd = cl.platform_dynamics


def text(path, cell_id):
    nb = nbformat.read(ROOT / path, as_version=4)
    for c in nb.cells:
        if c.get("id") == cell_id:
            return " ".join(c.source.split())
    raise AssertionError(f"{path} has no cell {cell_id!r}; the claim test must follow the notebook")


def numbers(pattern, sentence, where):
    match = re.search(pattern, sentence)
    assert match, f"{where}: the sentence no longer says {pattern!r}:\n{sentence}"
    return [float(v) for v in match.groups()]


@pytest.fixture(scope="module")
def rrr():
    return cl.models.three_rrr()


@pytest.fixture(scope="module")
def dyn(rrr):
    return pd.dynamics(rrr)


def concurrency_gap(g, pose):
    """Distance from line 3 of the intersection of distal lines 1 and 2 [m]."""
    pts = pk.leg_points(g, pose, pk.inverse_kinematics(g, pose))
    C, B = pts["C"], pts["B"]
    d = (B - C) / np.linalg.norm(B - C, axis=1)[:, None]
    s = np.linalg.solve(np.column_stack([d[0], -d[1]]), C[1] - C[0])
    X = C[0] + s[0] * d[0]
    e = X - C[2]
    return abs(d[2, 0] * e[1] - d[2, 1] * e[0])


TURNING = (1, -1, 1)      # the tutorial's rotation (t04-14, t04-19): not the exercise's mode


def concurrency_gap_in(g, pose, mode):
    """concurrency_gap in working mode ``mode``."""
    pts = pk.leg_points(g, pose, pk.inverse_kinematics(g, pose, mode=mode))
    C, B = pts["C"], pts["B"]
    d = (B - C) / np.linalg.norm(B - C, axis=1)[:, None]
    s = np.linalg.solve(np.column_stack([d[0], -d[1]]), C[1] - C[0])
    e = C[0] + s[0] * d[0] - C[2]
    return abs(d[2, 0] * e[1] - d[2, 1] * e[0])


def test_the_rotation_meets_concurrent_distal_lines_where_the_text_says(rrr):
    sentence = text(TUTORIAL, "t04-19")
    (phi_s,) = numbers(r"\\varphi \\approx (-?\d\.\d+)\$? rad", sentence, "t04-19")
    assert "working mode $(+1, -1, +1)$" in sentence
    g = cl.models.parallel.geometry(rrr)
    assert concurrency_gap_in(g, [0.0, 0.0, phi_s], TURNING) < 2e-3 * g.length
    exact = pd.singular_rotation(g, mode=TURNING)
    assert abs(exact - phi_s) < 5e-4
    assert concurrency_gap_in(g, [0.0, 0.0, exact], TURNING) < 1e-9
    assert concurrency_gap_in(g, [0.0, 0.0, exact + 0.05], TURNING) > 1e-4   # not everywhere
    # the exercise's angle (mode (+1, +1, +1)) is neither stated nor near (issue 19 item 4)
    theirs = pd.singular_rotation(g)
    assert abs(abs(theirs) - abs(phi_s)) > 0.1
    for path, cell_id in ((TUTORIAL, "t04-14"), (TUTORIAL, "t04-17"), (TUTORIAL, "t04-19"),
                          (SOLUTION, "s04-26")):
        said = text(path, cell_id)
        assert f"{theirs:.3f}" not in said and f"{theirs:.2f}" not in said, (cell_id, said)


def test_every_pose_of_the_planned_rotation_is_reachable(rrr):
    sentence = text(SOLUTION, "s04-22")
    (end,) = numbers(r"to \$\\varphi = (-?\d\.\d+)\$ rad", sentence, "s04-22")
    assert "Every pose on the way is reachable" in sentence
    g = cl.models.parallel.geometry(rrr)
    path = np.column_stack([np.zeros(400), np.zeros(400), np.linspace(0.0, end, 400)])
    assert pk.inverse_kinematics(g, path).shape == (400, 3)


def test_torques_grow_like_one_over_det_a_and_change_sign(rrr, dyn):
    sentence = text(TUTORIAL, "t04-19")
    assert "grow like $1/|\\det A|$" in sentence and "change sign" in sentence
    (end,) = numbers(r"from \$0\$ to \$(-?\d\.\d+)\$ rad", sentence, "t04-19")
    g = cl.models.parallel.geometry(rrr)
    plan = pd.Segment([0.0, 0.0, 0.0], [0.0, 0.0, end], 1.0)
    phi_s = pd.singular_rotation(g, mode=TURNING)
    # the instant of the crossing, on the quintic rest-to-rest profile
    s = np.linspace(0, 1, 200001)
    frac = phi_s / end
    t_s = float(np.interp(frac, s**3 * (10 - 15 * s + 6 * s * s), s))
    gaps = np.array([1e-2, 1e-3, 1e-4])
    before = pd.inverse_dynamics(dyn, plan, t_s - gaps, mode=TURNING)
    after = pd.inverse_dynamics(dyn, plan, t_s + gaps, mode=TURNING)
    for side in (before, after):
        tau = np.abs(side.r).max(1)
        det = np.abs([pk.singularity(g, x[6:9], mode=TURNING).det_A for x in side.x])
        assert tau[2] > 50 * tau[0]                          # grows without limit ...
        product = tau * det
        assert product.max() < 3 * product.min()            # ... like 1 / |det A|
    assert np.all(np.sign(before.r[-1]) == -np.sign(after.r[-1]))


def test_the_widget_says_parallel_at_the_singular_angle_and_regular_before(rrr):
    sentence = text(TUTORIAL, "t04-17")
    (pct,) = numbers(r"within (\d+) %", sentence, "t04-17")
    (phi,) = numbers(r"towards \$(-?\d\.\d+)\$ rad", sentence, "t04-17")
    assert "working mode $(+1, -1, +1)$" in sentence
    ex = cl.viz.platform.PoseExplorer(rrr, mode=TURNING)
    assert ex.singularity.tolerance == pytest.approx(pct / 100)
    ex.controls["phi"].value = round(pd.singular_rotation(cl.models.parallel.geometry(rrr),
                                                          mode=TURNING), 3)
    assert ex.singularity.kind == "parallel"
    assert ex.message.startswith("parallel singularity")   # issue 20: it once read "regular"
    assert abs(ex.controls["phi"].value - phi) < 0.01
    ex.controls["phi"].value = phi - 0.2
    assert ex.singularity.kind == "none" and ex.message.startswith("regular")


def test_tracking_stays_within_the_stated_error_of_the_circle(rrr, dyn):
    sentence = text(TUTORIAL, "t04-21")
    where = "t04-21"
    (light,) = numbers(r"platform is (\d+) % too light", sentence, where)
    (inside,) = numbers(r"starts (\d+) cm inside", sentence, where)
    radius, period = numbers(r"circle of (\d+) cm radius in (\d+) s", sentence, where)
    after, bound = numbers(r"after (\d\.\d) s it stays within (\d+) mm", sentence, where)
    kp, kd = numbers(r"k_p = (\d+).*?k_d = (\d+)", sentence, where)
    circle = pd.Circle(center=(0.0, 0.0), radius=radius / 100, period=period)
    mp = rrr.defaults()["mp"]
    ctrl = pd.computed_torque(dyn, circle, kp=kp, p=dyn.params(mp=(1 - light / 100) * mp))
    assert ctrl.kd == pytest.approx(kd)
    t = np.linspace(0.0, period, 201)
    run = dyn.simulate([(radius - inside) / 100, 0.0, 0.0], (0.0, period), inputs=ctrl, t_eval=t,
                       rtol=1e-8, atol=1e-10)
    want = np.array([circle(tk)[0] for tk in t])
    err = np.hypot(*(run.q[:, 6:8] - want[:, :2]).T)
    assert err[0] == pytest.approx(inside / 100, abs=1e-9)
    assert err[t >= after].max() < bound / 1000
    assert err[t < 0.1].max() > bound / 1000                   # the transient is real


def test_the_default_3prr_meets_a_serial_singularity_on_the_circle():
    sentence = text(TUTORIAL, "t04-21")
    (radius,) = numbers(r"the same (\d+) cm circle", sentence, "t04-21")
    px, py = numbers(r"at \$\((-?\d+), (-?\d\.\d+)\)\$", sentence, "t04-21")
    assert radius == 5 and np.hypot(px, py) == pytest.approx(radius / 100)
    g = cl.models.parallel.geometry(cl.models.three_prr())
    s = pk.singularity(g, [px, py, 0.0], tol=1e-3)
    assert s.kind in ("serial", "combined")
    assert pk.singularity(g, [0.0, radius / 100, 0.0]).kind == "none"


@pytest.mark.parametrize("path, cell_id, pattern", [
    (TUTORIAL, "t04-09", r"at most \*\*(\w+)\*\* assembly modes"),
    (SOLUTION, "s04-11", r"in up to (\w+) \*assembly modes\*")])
def test_at_most_six_assembly_modes(rrr, path, cell_id, pattern):
    match = re.search(pattern, text(path, cell_id))
    assert match and match.group(1) == "six", text(path, cell_id)
    g = cl.models.parallel.geometry(rrr)
    rng = np.random.default_rng(7)
    counts = []
    while len(counts) < 20:
        pose = [*rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.5, 0.5)]
        try:
            q = pk.inverse_kinematics(g, pose)
        except pk.UnreachablePoseError:
            continue
        fk = pk.forward_kinematics(g, q)
        assert fk.count <= 6
        counts.append(fk.count)
    assert max(counts) >= 2


# --- every route to det A that Question 5 suggests is workable (issue 18: A.det() took a minute) --
def _bisect(det_at, lo=-0.3, hi=-0.65, width=2e-4):
    """The sign change of det_at between lo and hi (the solution's bisection, to ``width``)."""
    start = np.sign(det_at(lo))
    assert np.sign(det_at(hi)) != start, "det A has no sign change on the interval"
    while abs(hi - lo) > width:
        mid = (lo + hi) / 2
        if np.sign(det_at(mid)) == start:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def test_each_route_to_det_a_the_text_suggests_finds_the_singular_angle(rrr):
    """The routes of s04-22, each run as a student would (no timing here: the rule that each
    runs in seconds is kept in review); the fully symbolic A.det() the text warns against is
    measured only by its size."""
    import sympy as sp

    from stage04_answers import TH, jacobian_rows, phi, x, y      # tests/ is on sys.path
    sentence = text(SOLUTION, "s04-22")
    for words in ("Put the numbers in first", "`A.subs(values).subs({x: 0, y: 0})`",
                  "`np.linalg.det`", "Not `A.det()` of the fully symbolic `A`"):
        assert words in sentence, (words, sentence)
    match = re.search(r"some (\d[\d ]*) operations", sentence)
    assert match, f"s04-22 no longer states the size of A.det():\n{sentence}"
    ops = float(match.group(1).replace(" ", ""))
    g = cl.models.parallel.geometry(rrr)
    A, _ = jacobian_rows(squared=True)             # f.jacobian([x, y, phi]), as the solution
    values = {sp.Symbol(k): v for k, v in rrr.defaults().items()}
    on_the_spot = A.subs(values).subs({x: 0, y: 0})

    def joints(angle):
        return pk.inverse_kinematics(g, [0.0, 0.0, angle])

    det_of_substituted = sp.lambdify([phi, *TH], on_the_spot.det())       # the solution's
    numbers_of_A = sp.lambdify([phi, *TH], on_the_spot)
    routes = {
        "det of the substituted matrix": lambda a: det_of_substituted(a, *joints(a)),
        "np.linalg.det of the numbers": lambda a: np.linalg.det(
            np.array(numbers_of_A(a, *joints(a)), dtype=float)),
        "numbers put in, then .det()": lambda a: float(on_the_spot.subs(
            {phi: a, **dict(zip(TH, joints(a), strict=True))}).det()),
    }
    for name, det_at in routes.items():
        found = _bisect(det_at)
        r = cl.check.singular_angle(found, rrr)
        assert r.status == "pass", (name, found, r.message)
    # the route the text warns against: its size, as stated
    assert 0.8 * ops < sp.count_ops(A.det()) < 1.25 * ops


def test_the_free_response_stops_at_the_singularity_it_says(rrr, dyn):
    """t04-24..27 (issue 20, the paper's Figure 9): -0.5 N m at each active joint, stopped with
    a message at the first singularity; each sentence measured on the run."""
    from test_stage_claims import stored_output

    from course_lib.kinematics import parallel as pk

    free = dyn.free_response([-0.5, -0.5, -0.5], 5.0, t_eval=np.linspace(0.0, 5.0, 2001),
                             rtol=1e-8, atol=1e-10)
    assert free.stopped == "serial" and str(free) in stored_output(TUTORIAL, "t04-25")
    words = " ".join(text(TUTORIAL, "t04-27").split())
    t_said, phi_said, deg_said = numbers(
        r"after about ([\d.]+) s and ([\d.]+) rad \((\d+)°\) of turn", words, "t04-27")
    assert free.t_stop == pytest.approx(t_said, abs=0.005)
    # the stop does not depend on the solver's steps: halving the longest step keeps it
    finer = dyn.free_response([-0.5, -0.5, -0.5], 5.0, rtol=1e-8, atol=1e-10,
                              max_step=pd.WATCH_STEP / 2)
    assert finer.stopped == "serial" and finer.t_stop == pytest.approx(free.t_stop, abs=1e-4)
    assert "never lets the solver step more than 0.2 ms" in words and pd.WATCH_STEP == 2e-4
    g = dyn.geometry()
    q, x = free.run.q, free.run.x
    assert np.abs(q[:, 6:8]).max() < 1e-9                 # the centre stays put (symmetry)
    assert "stay in their working mode $(+1,+1,+1)$" in words
    assert {pk.working_mode(g, s[6:9], s[0:3]) for s in q} == {(1, 1, 1)}
    stop = free.run.x_events[1][0]
    assert stop[8] == pytest.approx(phi_said, abs=0.005)
    assert np.degrees(stop[8]) == pytest.approx(deg_said, abs=0.5)
    assert np.all(np.diff(q[:, 8]) >= 0)                  # turns one way,
    rate = x[:, 9 + 8]                                    # "first faster, then ... more slowly"
    peak = int(np.argmax(rate))
    assert 0 < peak < len(rate) - 1 and rate[-1] < 0.5 * rate[peak]
    assert np.all(np.diff(rate[:peak + 1]) > 0) and np.all(np.diff(rate[peak:]) < 0)
    assert "first faster, then, as its legs straighten, more and more slowly" in words
    elbows = np.angle(np.exp(1j * (stop[3:6] - stop[0:3])))          # psi_i - theta_i, wrapped
    assert np.all(np.abs(np.degrees(elbows)) < 1.0)       # "all three ... within a degree of stretched"
    at_stop = pk.singularity(g, stop[6:9], stop[0:3])
    assert at_stop.serial_measure == pytest.approx(1e-2, abs=1e-6)    # "fell to 0.01"
    assert at_stop.parallel_measure > 0.1
