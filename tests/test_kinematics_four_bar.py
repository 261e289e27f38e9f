"""Kinematics of the four-bar (course_lib.kinematics.four_bar) against independent references.

The references are written here: the distances |AB| = coupler and |O4 B| = rocker of each pin
(not the library's loop-closure function), the side of the line A -> O4 on which B lies (the
branch), central finite differences of the positions for the velocities and accelerations,
and each Grashof type checked against the motion the position analysis allows.
"""
from __future__ import annotations

import numpy as np
import pytest

from course_lib.kinematics import four_bar as fb
from course_lib.kinematics.four_bar import AssemblyError, FourBarGeometry

CRANK_ROCKER = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25,
                               coupler_point=(0.20, 0.08))
TURN = np.linspace(-np.pi, np.pi, 721)

# One constructed example per Grashof type: (kind, lengths ground, crank, coupler, rocker,
# does the crank turn fully?)
TYPES = [
    ("crank-rocker", (3.0, 1.0, 3.5, 2.5), True),
    ("rocker-crank", (3.0, 2.5, 3.5, 1.0), False),
    ("double crank", (1.0, 3.0, 3.5, 2.5), True),
    ("double rocker", (3.0, 2.5, 1.0, 3.5), False),
    ("triple rocker", (3.0, 1.5, 2.0, 2.2), False),
    ("change point", (3.0, 1.0, 3.0, 1.0), True),    # a parallelogram
]


def _geometry(lengths, point=(0.3, -0.1)):
    ground, crank, coupler, rocker = lengths
    return FourBarGeometry(ground=ground, crank=crank, coupler=coupler, rocker=rocker,
                           coupler_point=point)


def _side(pos, geo):
    """Which side of the line A -> O4 the pin B is on: the branch, from the points alone."""
    AO4 = np.array([geo.ground, 0.0]) - pos.A
    AB = pos.B - pos.A
    return np.sign(AO4[..., 0] * AB[..., 1] - AO4[..., 1] * AB[..., 0])


# --- position ------------------------------------------------------------------------------------
@pytest.mark.parametrize("branch", ["open", "crossed"])
def test_position_closes_the_loop_over_a_full_turn(branch):
    geo = CRANK_ROCKER
    pos = fb.position(geo, TURN, branch=branch)
    th = pos.angles
    A = geo.crank * np.stack([np.cos(th[:, 0]), np.sin(th[:, 0])], -1)
    B_coupler = A + geo.coupler * np.stack([np.cos(th[:, 1]), np.sin(th[:, 1])], -1)
    B_rocker = np.array([geo.ground, 0]) + geo.rocker * np.stack([np.cos(th[:, 2]),
                                                                   np.sin(th[:, 2])], -1)
    assert np.abs(B_coupler - B_rocker).max() < 1e-12
    assert np.abs(fb.loop_closure(geo, th)).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(pos.B - pos.A, axis=-1), geo.coupler, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pos.B - [geo.ground, 0], axis=-1), geo.rocker,
                               rtol=1e-12)
    expected = 1 if branch == "open" else -1
    assert pos.branch == expected and np.all(_side(pos, geo) == expected)
    # the branch is sin(theta3 - theta2) and never flips over the turn of a crank-rocker
    assert np.all(np.sign(np.sin(th[:, 2] - th[:, 1])) == expected)
    # no jumps: consecutive rocker angles 0.5 deg of crank apart stay close
    assert np.abs(np.diff(np.unwrap(th[:, 2]))).max() < 0.02


def test_branches_are_mirror_images_about_the_line_to_the_rocker_pivot():
    geo = CRANK_ROCKER
    open_, crossed = (fb.position(geo, TURN, branch=b) for b in (1, -1))
    # reflecting B across the line A -> O4 gives the other branch
    d = np.array([geo.ground, 0.0]) - open_.A
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    r = open_.B - open_.A
    mirrored = open_.A + 2 * (r * d).sum(-1, keepdims=True) * d - r
    np.testing.assert_allclose(mirrored, crossed.B, atol=1e-12)
    np.testing.assert_allclose(open_.transmission_angle, crossed.transmission_angle, atol=1e-12)


def test_coupler_point_is_fixed_on_the_coupler():
    geo = CRANK_ROCKER
    pos = fb.position(geo, TURN, branch="open")
    along, across = geo.coupler_point
    np.testing.assert_allclose(np.linalg.norm(pos.P - pos.A, axis=-1), np.hypot(along, across),
                               rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pos.P - pos.B, axis=-1),
                               np.hypot(geo.coupler - along, across), rtol=1e-12)
    # on the left of A -> B for across > 0
    AB, AP = pos.B - pos.A, pos.P - pos.A
    assert np.all(AB[:, 0] * AP[:, 1] - AB[:, 1] * AP[:, 0] > 0)


def test_transmission_angle_is_the_angle_between_coupler_and_rocker():
    geo = CRANK_ROCKER
    pos = fb.position(geo, TURN, branch="crossed")
    BA, BO4 = pos.A - pos.B, np.array([geo.ground, 0.0]) - pos.B
    # the angle between the links (coupler A->B and rocker O4->B) is the angle at B of the
    # triangle A B O4
    cos = (BA * BO4).sum(-1) / (np.linalg.norm(BA, axis=-1) * np.linalg.norm(BO4, axis=-1))
    np.testing.assert_allclose(pos.transmission_angle, np.arccos(cos), atol=1e-9)
    np.testing.assert_allclose(fb.transmission_angle(geo, TURN), pos.transmission_angle)


@pytest.mark.parametrize("kind, lengths, crank_turns", TYPES, ids=[t[0] for t in TYPES])
def test_transmission_range_bounds_the_motion(kind, lengths, crank_turns):
    geo = _geometry(lengths)
    lo, hi = fb.crank_range(geo)
    turn = np.linspace(lo, hi, 20001)
    mu = fb.position(geo, turn, branch="open").transmission_angle
    np.testing.assert_allclose(fb.transmission_range(geo), [mu.min(), mu.max()], atol=1e-9)


# --- Grashof ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, lengths, crank_turns", TYPES, ids=[t[0] for t in TYPES])
def test_grashof_type_of_a_constructed_example(kind, lengths, crank_turns):
    geo = _geometry(lengths)
    g = geo.grashof
    assert g.kind == kind
    assert g.grashof == (kind != "triple rocker")
    assert g.crank_turns == crank_turns
    # the motion agrees: the position analysis closes at every crank angle or it does not
    turn = np.linspace(-np.pi, np.pi, 361)
    if crank_turns:
        fb.position(geo, turn, branch="open")
    else:
        with pytest.raises(AssemblyError):
            fb.position(geo, turn, branch="open")


@pytest.mark.parametrize("kind, lengths, crank_turns", TYPES, ids=[t[0] for t in TYPES])
def test_the_rocker_turns_fully_only_when_grashof_says_so(kind, lengths, crank_turns):
    # swap crank and rocker (look at the linkage from the other ground pivot): the rocker of
    # the original turns fully iff the crank of the mirrored one does
    ground, crank, coupler, rocker = lengths
    swapped = _geometry((ground, rocker, coupler, crank)).grashof
    rocker_turns = kind in ("rocker-crank", "double crank", "change point")
    assert swapped.crank_turns == rocker_turns


def test_crank_range_limits_are_toggle_positions():
    geo = _geometry((3.0, 2.5, 1.0, 3.5))      # double rocker: crank rocks on two arcs
    lo, hi = fb.crank_range(geo)
    assert 0 < lo < hi < np.pi
    toggles = fb.toggle_positions(geo)
    np.testing.assert_allclose(toggles, [-hi, -lo, lo, hi])
    for theta in toggles:
        inside = theta - np.sign(theta) * 1e-7 if abs(theta) == hi else theta + np.sign(theta) * 1e-7
        pos = fb.position(geo, theta, branch="open")
        assert min(pos.transmission_angle, np.pi - pos.transmission_angle) < 1e-5
        # both branches meet at a toggle
        other = fb.position(geo, theta, branch="crossed")
        np.testing.assert_allclose(pos.B, other.B, atol=1e-6)
        fb.position(geo, inside, branch="open")
        outside = theta + np.sign(theta) * 1e-6 if abs(theta) == hi else theta - np.sign(theta) * 1e-6
        with pytest.raises(AssemblyError, match="does not exist at crank angle"):
            fb.position(geo, outside, branch="open")


def test_dead_centres_are_the_extreme_rocker_angles_of_a_crank_rocker():
    geo = CRANK_ROCKER
    for branch in ("open", "crossed"):
        dc = fb.dead_centres(geo, branch=branch)
        for name in ("extended", "folded"):
            pos = getattr(dc, name)
            assert pos is not None and pos.branch == fb.branch_sign(branch)
            # crank and coupler collinear
            cross = np.sin(pos.coupler - pos.crank)
            assert abs(cross) < 1e-9
            assert (np.cos(pos.coupler - pos.crank) > 0) == (name == "extended")
            # the rocker stands still there: its angle is extreme
            assert abs(fb.velocity(geo, pos, 1.0).rates[2]) < 1e-9
        dense = fb.position(geo, np.linspace(-np.pi, np.pi, 200001), branch=branch).rocker
        extremes = sorted([float(dc.extended.rocker), float(dc.folded.rocker)])
        np.testing.assert_allclose(extremes, [dense.min(), dense.max()], atol=1e-8)
    assert fb.toggle_positions(geo).size == 0


# --- velocity and acceleration ---------------------------------------------------------------------
@pytest.mark.parametrize("branch", ["open", "crossed"])
def test_velocity_and_acceleration_match_finite_differences(branch):
    geo = CRANK_ROCKER
    h = 1e-5
    rng = np.random.default_rng(3)
    for theta, rate, alpha in zip(rng.uniform(-np.pi, np.pi, 10), rng.uniform(-5, 5, 10),
                                  rng.uniform(-20, 20, 10), strict=True):
        pos = fb.position(geo, theta, branch=branch)
        ahead, behind = (fb.position(geo, theta + s * h, branch=branch) for s in (1, -1))
        dth = np.angle(np.exp(1j * (ahead.angles - behind.angles))) / (2 * h)
        vel = fb.velocity(geo, pos, rate)
        np.testing.assert_allclose(vel.rates, dth * rate, atol=1e-8)
        np.testing.assert_allclose(vel.P, (ahead.P - behind.P) / (2 * h) * rate, atol=1e-8)
        np.testing.assert_allclose(vel.B, (ahead.B - behind.B) / (2 * h) * rate, atol=1e-8)
        # theta_dep'' = g'(theta1) rate^2 + g(theta1) alpha with g the rates per unit crank rate
        g = fb.velocity(geo, pos, 1.0)
        g_ahead, g_behind = (fb.velocity(geo, p, 1.0) for p in (ahead, behind))
        acc = fb.acceleration(geo, pos, vel, alpha)
        expected = (g_ahead.rates - g_behind.rates) / (2 * h) * rate ** 2 + g.rates * alpha
        np.testing.assert_allclose(acc.accelerations, expected, rtol=1e-6, atol=1e-6)
        expected_P = (g_ahead.P - g_behind.P) / (2 * h) * rate ** 2 + g.P * alpha
        np.testing.assert_allclose(acc.P, expected_P, rtol=1e-6, atol=1e-6)


def test_initial_state_is_on_the_constraint_manifold():
    geo = CRANK_ROCKER
    x0 = fb.initial_state(geo, 0.7, -3.0, branch="crossed")
    assert x0[0] == 0.7 and x0[3] == -3.0
    assert np.abs(fb.loop_closure(geo, x0[:3])).max() < 1e-15
    assert np.abs(fb.constraint_jacobian(geo, x0[:3]) @ x0[3:]).max() < 1e-14
    assert np.sign(np.sin(x0[2] - x0[1])) == -1


def test_position_arrays_keep_their_shape():
    pos = fb.position(CRANK_ROCKER, np.zeros((4, 5)), branch=1)
    assert pos.angles.shape == (4, 5, 3) and pos.P.shape == (4, 5, 2)
    vel = fb.velocity(CRANK_ROCKER, pos, np.ones((4, 5)))
    assert vel.rates.shape == (4, 5, 3)


# --- bad input ---------------------------------------------------------------------------------------
def test_geometry_that_cannot_close_is_refused_with_the_reason():
    with pytest.raises(AssemblyError, match=r"cannot be assembled at any crank angle: the ground "
                                            r"\(10 m\) is longer than the three other links "
                                            r"together \(3 m\)"):
        FourBarGeometry(ground=10, crank=1, coupler=1, rocker=1)


def test_crank_angle_without_the_branch_names_angle_and_range():
    geo = _geometry((3.0, 1.5, 2.0, 2.2))   # triple rocker: the crank cannot reach pi
    lo, hi = fb.crank_range(geo)
    with pytest.raises(AssemblyError, match=r"open branch does not exist at crank angle "
                                            r"theta1 = 3\.1 rad.*closes for 0 <= \|theta1\| <= "
                                            + f"{hi:.6g}".replace(".", r"\.")):
        fb.position(geo, [0.0, 3.1], branch="open")


@pytest.mark.parametrize("bad, message", [
    (dict(ground=-1.0), "ground length must be positive"),
    (dict(crank="long"), "crank length must be a number"),
    (dict(coupler_point=(1.0,)), "coupler_point must be two finite numbers"),
    (dict(rocker=np.inf), "rocker length must be positive and finite"),
])
def test_bad_geometry_values(bad, message):
    values = dict(ground=0.3, crank=0.1, coupler=0.35, rocker=0.25)
    values.update(bad)
    with pytest.raises((ValueError, TypeError), match=message):
        FourBarGeometry(**values)


def test_bad_branch_and_angles():
    with pytest.raises(ValueError, match="branch must be 'open' \\(\\+1\\) or 'crossed' \\(-1\\), "
                                         "got 'up'"):
        fb.position(CRANK_ROCKER, 0.0, branch="up")
    with pytest.raises(TypeError, match="crank angle must be a number"):
        fb.position(CRANK_ROCKER, "zero", branch="open")
    with pytest.raises(ValueError, match="crank angle must be finite"):
        fb.position(CRANK_ROCKER, np.nan, branch="open")
    with pytest.raises(ValueError, match="takes one crank angle"):
        fb.initial_state(CRANK_ROCKER, [0.1, 0.2], branch="open")


def test_velocity_at_a_toggle_is_refused():
    geo = _geometry((3.0, 2.5, 1.0, 3.5))
    pos = fb.position(geo, fb.toggle_positions(geo)[-1], branch="open")
    with pytest.raises(AssemblyError, match="toggle position"):
        fb.velocity(geo, pos, 1.0)


@pytest.mark.parametrize("lengths, words", [
    ((0.30, 0.10, 0.35, 0.25), "the crank turns fully"),
    ((0.30, 0.40, 0.30, 0.25), "crank between -103 and +103 deg"),       # the triple rocker
    ((0.30, 0.25, 0.50, 0.10), "crank beyond +-"),
    ((0.30, 0.25, 0.35, 0.10), "crank between +53 and +109 deg, or between -109 and -53 deg"),
])
def test_crank_sweeps_are_contiguous_and_cover_the_range(lengths, words):
    """Issue 20: the explorer joined two sweeps (0..hi and -hi..0) into one line and drew a
    0.53 m chord through the triple rocker's coupler curve, and wrote "0..103 deg" for
    -103..+103 deg."""
    d, a, b, c = lengths
    geo = fb.FourBarGeometry(ground=d, crank=a, coupler=b, rocker=c, coupler_point=(0.15, 0.05))
    lo, hi = fb.crank_range(geo)
    assert fb.crank_range_text(geo).startswith(words)
    sweeps = fb.crank_sweeps(geo)
    for sweep in sweeps:
        wrapped = np.abs(np.angle(np.exp(1j * sweep)))
        assert np.all(wrapped >= lo - 1e-12) and np.all(wrapped <= hi + 1e-12)
        assert np.max(np.abs(np.diff(sweep))) < 0.02                    # contiguous
        for branch in ("open", "crossed"):
            P = fb.position(geo, sweep, branch=branch).P
            step = np.hypot(*np.diff(P, axis=0).T)
            assert step.max() < 0.05 * (a + b + c + d)                  # no chord
    covered = np.concatenate(sweeps)
    reach = np.abs(np.angle(np.exp(1j * covered)))
    assert reach.min() == pytest.approx(lo, abs=0.02) and reach.max() == pytest.approx(hi, abs=0.02)
    assert np.any(np.sin(covered) > 0.1) and np.any(np.sin(covered) < -0.1)   # both signs
