"""Kinematics of the planar four-bar linkage: Grashof type, position, velocity, acceleration.

Layout (the convention of :func:`course_lib.models.four_bar` too). The crank pivot ``O`` is at
the origin, the rocker pivot ``O4`` at ``(ground, 0)``: the ground link lies along the x axis.
All angles are **absolute**, measured counter-clockwise from the x axis:

* ``theta1`` -- the crank ``O -> A`` (length ``crank``),
* ``theta2`` -- the coupler ``A -> B`` (length ``coupler``),
* ``theta3`` -- the rocker ``O4 -> B`` (length ``rocker``).

The loop closes when both routes to the pin ``B`` meet::

    crank*cos(theta1) + coupler*cos(theta2) - rocker*cos(theta3) - ground = 0
    crank*sin(theta1) + coupler*sin(theta2) - rocker*sin(theta3)          = 0

For a crank angle the pin ``B`` is an intersection of two circles (radius ``coupler`` about
``A``, radius ``rocker`` about ``O4``): there are two solutions, the two **assembly branches**,
or none. The branch is the sign of ``sin(theta3 - theta2)``, the side of the line ``A -> O4`` on
which ``B`` lies: ``+1`` (``"open"``, ``B`` to the left of ``A -> O4``, the usual drawing of a
crank-rocker with the coupler above the ground line) or ``-1`` (``"crossed"``). It only changes
where coupler and rocker are collinear (a toggle position), so a motion keeps its branch, and
every function here takes it explicitly: nothing is ever solved iteratively and left to jump.

The **coupler point** ``P`` is fixed on the coupler at ``(along, across)`` in the coupler's own
frame: ``along`` from ``A`` towards ``B``, ``across`` perpendicular to it (to the left).

Special positions:

* **toggle positions**: coupler and rocker collinear (transmission angle 0 or pi). The crank,
  as the driver, cannot pass them: they are the limits of a crank that only rocks;
* **dead centres**: crank and coupler collinear (extended or folded). Driven from the rocker
  (a treadle), the mechanism cannot pass them; a crank-rocker's rocker reaches its extreme
  angles there.

Everything is closed-form NumPy (no solver): law of cosines for the position, the 2x2 linear
velocity and acceleration equations of the differentiated loop closure. Written by hand because
no maintained library offers four-bar analysis with explicit branches; the formulas are short.
What this module does not do: dynamics (:mod:`course_lib.four_bar_dynamics`) or drawing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FourBarGeometry", "GrashofType", "FourBarPosition", "FourBarVelocity",
           "FourBarAcceleration", "DeadCentres", "AssemblyError", "BRANCHES", "grashof", "branch_sign",
           "crank_range", "crank_sweeps", "crank_range_text", "position", "velocity", "acceleration", "loop_closure",
           "constraint_jacobian", "transmission_angle", "transmission_range", "toggle_positions", "dead_centres",
           "initial_state"]

BRANCHES = {"open": 1, "crossed": -1, 1: 1, -1: -1}
_REL = 1e-12   # relative tolerance on lengths: equality of Grashof sums, tangent circles


class AssemblyError(ValueError):
    """The loop cannot close: for this geometry, or at this crank angle."""


def branch_sign(branch) -> int:
    """``+1`` for ``"open"`` or ``+1``, ``-1`` for ``"crossed"`` or ``-1``; anything else raises.

    Examples
    --------
    >>> branch_sign("crossed")
    -1
    """
    try:
        return BRANCHES[branch]
    except (KeyError, TypeError):
        raise ValueError(f"branch must be 'open' (+1) or 'crossed' (-1), got {branch!r}; the "
                         "branch is the side of the line from the crank pin A to the rocker "
                         "pivot on which the pin B lies.") from None


@dataclass(frozen=True)
class FourBarGeometry:
    """Link lengths of a four-bar and the coupler point.

    Attributes
    ----------
    ground, crank, coupler, rocker : float
        Lengths in m: pivot to pivot ``O -> O4``, ``O -> A``, ``A -> B``, ``O4 -> B``.
    coupler_point : tuple of float
        ``(along, across)`` of the coupler point ``P`` in the coupler frame, from ``A`` (m).

    Raises
    ------
    AssemblyError
        When the longest link is longer than the three others together: the loop closes at no
        crank angle at all.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> geo.grashof.kind
    'crank-rocker'
    """

    ground: float
    crank: float
    coupler: float
    rocker: float
    coupler_point: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ("ground", "crank", "coupler", "rocker"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise TypeError(f"the {name} length must be a number in m, got {value!r}.") from None
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"the {name} length must be positive and finite, got {value}.")
            object.__setattr__(self, name, value)
        try:
            point = tuple(float(v) for v in self.coupler_point)
        except (TypeError, ValueError):
            point = ()
        if len(point) != 2 or not all(np.isfinite(point)):
            raise ValueError("coupler_point must be two finite numbers (along, across) in m, got "
                             f"{self.coupler_point!r}.")
        object.__setattr__(self, "coupler_point", point)
        lengths = dict(ground=self.ground, crank=self.crank, coupler=self.coupler,
                       rocker=self.rocker)
        longest = max(lengths, key=lengths.get)
        rest = sum(lengths.values()) - lengths[longest]
        if lengths[longest] > rest * (1 + _REL):
            raise AssemblyError(
                f"this four-bar cannot be assembled at any crank angle: the {longest} "
                f"({lengths[longest]:g} m) is longer than the three other links together "
                f"({rest:g} m). Shorten the {longest} or lengthen the others.")

    @property
    def lengths(self) -> np.ndarray:
        """``[ground, crank, coupler, rocker]``."""
        return np.array([self.ground, self.crank, self.coupler, self.rocker])

    @property
    def grashof(self) -> "GrashofType":
        """The Grashof classification (:func:`grashof`)."""
        return grashof(self)


@dataclass(frozen=True)
class GrashofType:
    """Grashof classification of a four-bar.

    Attributes
    ----------
    kind : str
        ``"crank-rocker"`` (shortest link the crank: the crank turns fully, the rocker rocks),
        ``"rocker-crank"`` (shortest the rocker: the rocker turns fully, the crank rocks),
        ``"double crank"`` (shortest the ground, a drag link: both turn fully),
        ``"double rocker"`` (shortest the coupler: the coupler turns fully, crank and rocker
        rock), ``"triple rocker"`` (non-Grashof: no link turns fully), ``"change point"``
        (``s + l = p + q``: the linkage can fold flat and switch branch there).
    grashof : bool
        ``s + l <= p + q``: at least one link turns fully relative to the others.
    shortest, longest : str
        Names of the shortest and longest links.
    s_plus_l, p_plus_q : float
        Shortest plus longest, and the sum of the two others (m).
    crank_turns : bool
        Whether the crank can make full turns relative to the ground.
    """

    kind: str
    grashof: bool
    shortest: str
    longest: str
    s_plus_l: float
    p_plus_q: float
    crank_turns: bool


def grashof(geometry: FourBarGeometry) -> GrashofType:
    """Classify a four-bar by Grashof's criterion ``s + l`` against ``p + q``.

    Examples
    --------
    >>> grashof(FourBarGeometry(ground=0.1, crank=0.3, coupler=0.35, rocker=0.25)).kind
    'double crank'
    """
    names = ("ground", "crank", "coupler", "rocker")
    lengths = dict(zip(names, geometry.lengths, strict=True))
    order = sorted(names, key=lengths.get)
    s, l = lengths[order[0]], lengths[order[-1]]
    sl, pq = s + l, sum(lengths.values()) - s - l
    if abs(sl - pq) <= _REL * (sl + pq):
        kind, is_grashof = "change point", True
    elif sl > pq:
        kind, is_grashof = "triple rocker", False
    else:
        kind = {"crank": "crank-rocker", "rocker": "rocker-crank", "ground": "double crank",
                "coupler": "double rocker"}[order[0]]
        is_grashof = True
    lo, hi = crank_range(geometry)
    return GrashofType(kind=kind, grashof=is_grashof, shortest=order[0], longest=order[-1],
                       s_plus_l=float(sl), p_plus_q=float(pq),
                       crank_turns=bool(lo == 0.0 and hi == np.pi))


def crank_range(geometry: FourBarGeometry) -> tuple[float, float]:
    """The crank angles at which the loop closes: ``lo <= |theta1| <= hi`` (rad, in [0, pi]).

    The distance ``e`` from the crank pin ``A`` to ``O4`` must lie between ``|coupler - rocker|``
    and ``coupler + rocker``; ``e^2 = crank^2 + ground^2 - 2 crank ground cos(theta1)``.
    ``(0, pi)`` means a full turn; ``lo > 0`` excludes the crank angles around 0, ``hi < pi``
    those around pi. The limits are toggle positions.

    Examples
    --------
    >>> crank_range(FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25))
    (0.0, 3.141592653589793)
    """
    a, b, c, d = geometry.crank, geometry.coupler, geometry.rocker, geometry.ground
    cos_hi = (a * a + d * d - (b + c) ** 2) / (2 * a * d)   # e = b + c
    cos_lo = (a * a + d * d - (b - c) ** 2) / (2 * a * d)   # e = |b - c|
    lo = 0.0 if cos_lo >= 1 else float(np.arccos(cos_lo))
    hi = float(np.pi) if cos_hi <= -1 else float(np.arccos(cos_hi))
    return lo, hi


def crank_sweeps(geometry: FourBarGeometry, n: int = 200) -> list:
    """The crank angles the loop closes at, as contiguous sweeps (rad), for drawing a curve.

    :func:`crank_range` gives ``lo <= |theta1| <= hi``: one sweep through 0 and pi for a full
    turn, one through 0 (``-hi..hi``) when ``lo = 0``, one through pi (``lo..2 pi - lo``) when
    ``hi = pi``, and two apart (``lo..hi`` and ``-hi..-lo``) otherwise. Plot each sweep as its
    own line: joining them draws a chord the coupler never travels.

    Examples
    --------
    >>> triple = FourBarGeometry(ground=0.30, crank=0.40, coupler=0.30, rocker=0.25)
    >>> [(round(float(s[0]), 3), round(float(s[-1]), 3)) for s in crank_sweeps(triple)]
    [(-1.791, 1.791)]
    """
    lo, hi = crank_range(geometry)
    if lo == 0.0:
        return [np.linspace(-hi, hi, 2 * n)]
    if hi == np.pi:
        return [np.linspace(lo, 2 * np.pi - lo, 2 * n)]
    return [np.linspace(lo, hi, n), np.linspace(-hi, -lo, n)]


def crank_range_text(geometry: FourBarGeometry) -> str:
    """Where the crank can go, in words and degrees (signed: the range is symmetric about 0).

    Examples
    --------
    >>> crank_range_text(FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25))
    'the crank turns fully'
    >>> crank_range_text(FourBarGeometry(ground=0.30, crank=0.40, coupler=0.30, rocker=0.25))
    'crank between -103 and +103 deg'
    """
    lo, hi = (round(float(np.degrees(a))) for a in crank_range(geometry))
    if lo == 0 and hi == 180:
        return "the crank turns fully"
    if lo == 0:
        return f"crank between -{hi} and +{hi} deg"
    if hi == 180:
        return f"crank beyond +-{lo} deg (through 180 deg)"
    return f"crank between +{lo} and +{hi} deg, or between -{hi} and -{lo} deg"


# --- position -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FourBarPosition:
    """A closed configuration (arrays broadcast over the crank angles given).

    Attributes
    ----------
    angles : ndarray, shape (..., 3)
        ``[theta1, theta2, theta3]`` (rad), absolute; ``theta2, theta3`` in (-pi, pi].
    branch : int
        ``+1`` open, ``-1`` crossed.
    A, B, P : ndarray, shape (..., 2)
        Crank pin, coupler-rocker pin and coupler point (m).
    transmission_angle : ndarray, shape (...)
        Angle between coupler and rocker at ``B``, in [0, pi] (rad); best near pi/2.
    """

    angles: np.ndarray
    branch: int
    A: np.ndarray
    B: np.ndarray
    P: np.ndarray
    transmission_angle: np.ndarray

    @property
    def crank(self):
        return self.angles[..., 0]

    @property
    def coupler(self):
        return self.angles[..., 1]

    @property
    def rocker(self):
        return self.angles[..., 2]


def _rot(angle, along, across):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([along * c - across * s, along * s + across * c], axis=-1)


def _check_angles(value, what):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be a number or an array of numbers (rad), got "
                        f"{value!r}.") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {value!r}.")
    return arr


def _coupler_point(geometry, A, theta2):
    along, across = geometry.coupler_point
    return A + _rot(theta2, along, across)


def position(geometry: FourBarGeometry, crank_angle, *, branch) -> FourBarPosition:
    """Closed-form position analysis: the coupler and rocker angles for crank angle(s).

    Parameters
    ----------
    geometry : FourBarGeometry
    crank_angle : float or array_like
        ``theta1`` (rad).
    branch : {"open", "crossed", 1, -1}
        Which of the two assemblies (module docstring); required, never guessed.

    Raises
    ------
    AssemblyError
        At a crank angle where the loop cannot close (the branch does not exist there); the
        message gives the angle and the range where it does.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> pos = position(geo, 1.0, branch="open")
    >>> bool(abs(loop_closure(geo, pos.angles)).max() < 1e-15)
    True
    """
    sigma = branch_sign(branch)
    th1 = _check_angles(crank_angle, "the crank angle")
    a, b, c, d = geometry.crank, geometry.coupler, geometry.rocker, geometry.ground
    A = _rot(th1, a, 0.0)
    AO4 = np.array([d, 0.0]) - A
    e = np.hypot(AO4[..., 0], AO4[..., 1])
    cos_gamma = (b * b + e * e - c * c) / (2 * b * e)
    slack = _REL * (b + c)
    bad = (e > b + c + slack) | (e < abs(b - c) - slack)
    if np.any(bad):
        k = np.flatnonzero(np.atleast_1d(bad))[0]
        first, dist = float(np.atleast_1d(th1)[k]), float(np.atleast_1d(e)[k])
        lo, hi = crank_range(geometry)
        raise AssemblyError(
            f"the {'open' if sigma > 0 else 'crossed'} branch does not exist at crank angle "
            f"theta1 = {first:.6g} rad: the crank pin is {dist:.6g} m from the rocker pivot, but "
            f"coupler and rocker reach only {abs(b - c):g} to {b + c:g} m from it. This linkage "
            f"closes for {lo:.6g} <= |theta1| <= {hi:.6g} rad (mod 2 pi).")
    gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    th2 = np.arctan2(AO4[..., 1], AO4[..., 0]) + sigma * gamma
    B = A + _rot(th2, b, 0.0)
    th3 = np.arctan2(B[..., 1], B[..., 0] - d)
    th2 = np.angle(np.exp(1j * th2))
    P = _coupler_point(geometry, A, th2)
    mu = np.arccos(np.clip((b * b + c * c - e * e) / (2 * b * c), -1.0, 1.0))
    return FourBarPosition(angles=np.stack(np.broadcast_arrays(th1, th2, th3), axis=-1),
                           branch=sigma, A=A, B=B, P=P, transmission_angle=mu)


def loop_closure(geometry: FourBarGeometry, angles) -> np.ndarray:
    """The loop-closure residual ``phi(theta)`` (m), shape (..., 2); zero on a closed loop."""
    th = _check_angles(angles, "angles")
    a, b, c, d = geometry.crank, geometry.coupler, geometry.rocker, geometry.ground
    return (_rot(th[..., 0], a, 0.0) + _rot(th[..., 1], b, 0.0) - _rot(th[..., 2], c, 0.0)
            - np.array([d, 0.0]))


def constraint_jacobian(geometry: FourBarGeometry, angles) -> np.ndarray:
    """``d phi / d theta``, shape (..., 2, 3): columns for theta1, theta2, theta3."""
    th = _check_angles(angles, "angles")
    a, b, c = geometry.crank, geometry.coupler, geometry.rocker
    cols = [_rot(th[..., 0], 0.0, a), _rot(th[..., 1], 0.0, b), -_rot(th[..., 2], 0.0, c)]
    return np.stack(cols, axis=-1)


def transmission_angle(geometry: FourBarGeometry, crank_angle) -> np.ndarray:
    """Transmission angle (rad, in [0, pi]) at crank angle(s); the same on both branches."""
    return position(geometry, crank_angle, branch=1).transmission_angle


def transmission_range(geometry: FourBarGeometry) -> tuple[float, float]:
    """Smallest and largest transmission angle (rad) over the crank's whole range of motion.

    The transmission angle grows with the distance ``e = |A O4|`` (law of cosines in the
    triangle ``A B O4``), and ``e`` is extreme at the ends of :func:`crank_range`, so no sampling
    is needed. A linkage is usually judged usable when both stay within 40 to 140 degrees.

    Examples
    --------
    >>> lo, hi = transmission_range(FourBarGeometry(ground=0.30, crank=0.10, coupler=0.30,
    ...                                             rocker=0.25))
    >>> round(float(np.degrees(lo)), 1), round(float(np.degrees(hi)), 1)
    (41.4, 92.9)
    """
    a, b, c, d = geometry.crank, geometry.coupler, geometry.rocker, geometry.ground
    lo, hi = crank_range(geometry)
    mu = []
    for theta in (lo, hi):
        e2 = a * a + d * d - 2 * a * d * np.cos(theta)
        mu.append(float(np.arccos(np.clip((b * b + c * c - e2) / (2 * b * c), -1.0, 1.0))))
    return mu[0], mu[1]


# --- velocity and acceleration ------------------------------------------------------------------
@dataclass(frozen=True)
class FourBarVelocity:
    """Angular rates and point velocities of a moving four-bar.

    Attributes
    ----------
    rates : ndarray, shape (..., 3)
        ``[theta1', theta2', theta3']`` (rad/s).
    A, B, P : ndarray, shape (..., 2)
        Velocities of the crank pin, pin B and coupler point (m/s).
    """

    rates: np.ndarray
    A: np.ndarray
    B: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class FourBarAcceleration:
    """Angular accelerations and point accelerations.

    Attributes
    ----------
    accelerations : ndarray, shape (..., 3)
        ``[theta1'', theta2'', theta3'']`` (rad/s^2).
    A, B, P : ndarray, shape (..., 2)
        Accelerations of the crank pin, pin B and coupler point (m/s^2).
    """

    accelerations: np.ndarray
    A: np.ndarray
    B: np.ndarray
    P: np.ndarray


def _solve_dependent(geometry, pos, rhs):
    """Solve ``J_dep [x2, x3] = rhs``; ``J_dep`` is singular exactly at a toggle position."""
    J = constraint_jacobian(geometry, pos.angles)
    Jd = J[..., :, 1:]
    det = np.linalg.det(Jd)
    scale = geometry.coupler * geometry.rocker
    if np.any(np.abs(det) < 1e-10 * scale):
        raise AssemblyError("the linkage is at a toggle position (coupler and rocker collinear): "
                            "the coupler and rocker rates are not determined by the crank rate "
                            "there. Move the crank angle away from the toggle.")
    return np.linalg.solve(Jd, rhs[..., None])[..., 0], J


def _point_kinematics(geometry, angles, rates, accs=None):
    """Velocities (or accelerations) of A, B, P from the link angles and rates."""
    a, b = geometry.crank, geometry.coupler
    along, across = geometry.coupler_point
    th1, th2 = angles[..., 0], angles[..., 1]
    w1, w2 = rates[..., 0][..., None], rates[..., 1][..., None]
    if accs is None:
        vA = w1 * _rot(th1, 0.0, a)
        return vA, vA + w2 * _rot(th2, 0.0, b), vA + w2 * _rot(th2, -across, along)
    al1, al2 = accs[..., 0][..., None], accs[..., 1][..., None]
    aA = al1 * _rot(th1, 0.0, a) - w1 ** 2 * _rot(th1, a, 0.0)
    aB = aA + al2 * _rot(th2, 0.0, b) - w2 ** 2 * _rot(th2, b, 0.0)
    aP = aA + al2 * _rot(th2, -across, along) - w2 ** 2 * _rot(th2, along, across)
    return aA, aB, aP


def velocity(geometry: FourBarGeometry, pos: FourBarPosition, crank_rate) -> FourBarVelocity:
    """Velocity analysis: ``J_dep [theta2', theta3'] = -J_crank theta1'``.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> pos = position(geo, 1.0, branch="open")
    >>> vel = velocity(geo, pos, 2.0)
    >>> bool(abs(constraint_jacobian(geo, pos.angles) @ vel.rates).max() < 1e-14)
    True
    """
    w1 = np.broadcast_to(_check_angles(crank_rate, "the crank rate"), pos.crank.shape)
    J1 = constraint_jacobian(geometry, pos.angles)[..., :, 0]
    dep, _ = _solve_dependent(geometry, pos, -J1 * w1[..., None])
    rates = np.concatenate([w1[..., None], dep], axis=-1)
    return FourBarVelocity(rates, *_point_kinematics(geometry, pos.angles, rates))


def _gamma(geometry, angles, rates):
    """``(d/dt J) theta'``: the velocity-product part of the loop closure's second derivative."""
    a, b, c = geometry.crank, geometry.coupler, geometry.rocker
    w = rates
    return -(w[..., 0:1] ** 2 * _rot(angles[..., 0], a, 0.0)
             + w[..., 1:2] ** 2 * _rot(angles[..., 1], b, 0.0)
             - w[..., 2:3] ** 2 * _rot(angles[..., 2], c, 0.0))


def acceleration(geometry: FourBarGeometry, pos: FourBarPosition, vel: FourBarVelocity,
                 crank_acceleration) -> FourBarAcceleration:
    """Acceleration analysis: ``J_dep [theta2'', theta3''] = -J_crank theta1'' - J' theta'``.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> pos = position(geo, 1.0, branch="open")
    >>> acc = acceleration(geo, pos, velocity(geo, pos, 2.0), 0.0)
    >>> acc.accelerations.shape
    (3,)
    """
    al1 = np.broadcast_to(_check_angles(crank_acceleration, "the crank acceleration"),
                          pos.crank.shape)
    J1 = constraint_jacobian(geometry, pos.angles)[..., :, 0]
    rhs = -J1 * al1[..., None] - _gamma(geometry, pos.angles, vel.rates)
    dep, _ = _solve_dependent(geometry, pos, rhs)
    accs = np.concatenate([al1[..., None], dep], axis=-1)
    return FourBarAcceleration(accs, *_point_kinematics(geometry, pos.angles, vel.rates, accs))


# --- special positions and initial conditions ---------------------------------------------------
def toggle_positions(geometry: FourBarGeometry) -> np.ndarray:
    """Crank angles (rad) of the toggle positions: coupler and rocker collinear.

    They are the limits of :func:`crank_range` that lie inside (-pi, pi]: none for a crank that
    turns fully, two or four otherwise. Both branches meet there.

    Examples
    --------
    >>> toggle_positions(FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25))
    array([], dtype=float64)
    """
    lo, hi = crank_range(geometry)
    angles = ([-lo, lo] if lo > 0 else []) + ([-hi, hi] if hi < np.pi else [])
    return np.array(sorted(angles), dtype=float)


@dataclass(frozen=True)
class DeadCentres:
    """The two dead-centre positions of a branch (None where one does not exist).

    Attributes
    ----------
    extended : FourBarPosition or None
        Crank along the coupler, ``|OB| = crank + coupler``.
    folded : FourBarPosition or None
        Crank folded back on the coupler, ``|OB| = |coupler - crank|``.
    """

    extended: FourBarPosition | None
    folded: FourBarPosition | None


def dead_centres(geometry: FourBarGeometry, *, branch) -> DeadCentres:
    """Dead-centre positions on a branch: crank and coupler collinear.

    For a crank-rocker these are the rocker's extreme angles.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> dc = dead_centres(geo, branch="open")
    >>> float(abs(dc.extended.coupler - dc.extended.crank)) < 1e-9
    True
    """
    sigma = branch_sign(branch)
    a, b, c, d = geometry.crank, geometry.coupler, geometry.rocker, geometry.ground
    found = {}
    for name, r, flip in (("extended", a + b, 0.0), ("folded", abs(b - a), np.pi)):
        found[name] = None
        cos_beta = (r * r + d * d - c * c) / (2 * r * d) if r > 0 else 2.0
        if abs(cos_beta) > 1 + _REL:
            continue
        beta = np.arccos(np.clip(cos_beta, -1, 1))
        for sign in (1, -1):
            # B is at angle sign*beta from O; the crank points at B (extended) or away from it
            # (folded with coupler > crank).
            th1 = sign * beta + (flip if b > a else 0.0)
            try:
                pos = position(geometry, th1, branch=sigma)
            except AssemblyError:
                continue
            target = _rot(sign * beta, r, 0.0)
            if np.linalg.norm(pos.B - target) < 1e-9 * (a + b + c + d):
                found[name] = pos
                break
    return DeadCentres(**found)


def initial_state(geometry: FourBarGeometry, crank_angle: float, crank_rate: float = 0.0, *,
                  branch) -> np.ndarray:
    """A consistent state ``x = [theta1, theta2, theta3, theta1', theta2', theta3']``.

    The coupler and rocker angles close the loop on the chosen branch and their rates satisfy
    the velocity constraint, so a simulation starts on the constraint manifold.

    Examples
    --------
    >>> geo = FourBarGeometry(ground=0.30, crank=0.10, coupler=0.35, rocker=0.25)
    >>> initial_state(geo, 0.5, 1.0, branch="open").shape
    (6,)
    """
    theta = _check_angles(crank_angle, "the crank angle")
    rate = _check_angles(crank_rate, "the crank rate")
    if theta.ndim or rate.ndim:
        raise ValueError("initial_state takes one crank angle and one crank rate (numbers); use "
                         "position() and velocity() for arrays of them.")
    pos = position(geometry, float(theta), branch=branch)
    vel = velocity(geometry, pos, float(rate))
    return np.concatenate([pos.angles, vel.rates])
