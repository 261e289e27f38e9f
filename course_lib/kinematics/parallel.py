"""Kinematics of the planar parallel platforms 3-RRR, 3-PRR and 3-RPR (stage 04).

A rigid platform is held by three legs, each a chain of three one-axis joints from the base to
the platform; the underlined (actuated) joint is the first one for 3-RRR and 3-PRR, the middle
one for 3-RPR. The platform pose is ``x = (x, y, phi)``: the position of the platform frame's
origin in the base frame [m] and its rotation [rad]; the actuated joints are ``q`` (angles [rad]
for 3-RRR, slider displacements or leg lengths [m] for 3-PRR and 3-RPR). Leg ``i`` joins the base
point ``A_i`` to the platform point ``B_i = p + R(phi) b_i``.

What this module computes (numeric, NumPy; every function broadcasts over leading axes of the
pose where that makes sense, so maps are computed without Python loops):

* :func:`inverse_kinematics` -- the closed-form IK of each leg in the chosen *working mode*
  (elbow left/right of the 3-RRR, near/far slider of the 3-PRR); :func:`inverse_kinematics_all`
  returns every working mode (8 for 3-RRR and 3-PRR, 1 for 3-RPR);
* :func:`forward_kinematics` -- *every* real assembly mode for given ``q``. Whatever the
  architecture, fixing ``q`` puts each ``B_i`` on a known circle (centre ``C_i``, radius
  ``r_i``), so the problem is the 3-RPR's. Subtracting the first circle equation from the other
  two leaves two equations linear in ``p``; with ``p`` eliminated the first equation becomes a
  trigonometric polynomial ``F(phi)`` of degree at most 4 whose top harmonic vanishes, i.e.
  of degree 3: six roots (Gosselin, Sefrioui and Richard 1992 give it as a polynomial of degree
  6 in ``tan(phi/2)``; written in ``z = exp(i phi)`` instead, no root hides at ``phi = pi``).
  Its coefficients are taken exactly (to rounding) from 16 samples by an FFT, its roots are those
  of the companion polynomial ``z^4 F`` (:func:`numpy.roots`, numerically absent end
  coefficients dropped), and the real assembly modes are the roots on the unit circle, each
  refined by Newton's method on the three closures. No root-finder start is guessed, so no mode
  is missed; at a double root (a parallel singularity, where two modes coincide) the two nearly
  equal poses are merged into one;
* :func:`jacobians` -- ``A`` and ``B`` of the velocity constraints ``A xdot = B qdot``, from the
  closures ``f_i = |B_i - C_i(q)| - r_i(q) = 0`` (``A = df/dx``, ``B = -df/dq``; each row of
  ``A`` is the unit direction of the leg's last link and its moment about the platform origin);
* :func:`joint_rates` and :func:`platform_rates` -- velocity and acceleration analysis, inverse
  and forward, from the closures differentiated twice;
* :func:`singularity` -- serial (``det B = 0``: a leg stretched or folded, a 3-PRR link normal to
  its guide), parallel (``det A = 0``: the three last links' lines concurrent or parallel) and
  combined singularities, each with a dimensionless condition measure.

Workspace, manipulability and condition-number maps are in :mod:`.workspace`. Written by hand
because no maintained Python library covers planar parallel platforms (Pinocchio and the
robotics toolboxes do serial chains and leave the closures to the user).

What it does not do: dynamics (the models in :mod:`course_lib.models.parallel`), joint limits of
revolute joints, collisions between links.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["ThreeRRR", "ThreePRR", "ThreeRPR", "KinematicsError", "GeometryError",
           "UnreachablePoseError", "NoAssemblyError", "WorkingModeError",
           "closure", "inverse_kinematics", "inverse_kinematics_all", "forward_kinematics",
           "ForwardKinematics", "WorkingModes", "leg_points", "jacobians", "Jacobians",
           "singularity", "Singularity", "working_mode", "joint_rates", "platform_rates", "Rates"]

# An IK argument of acos or sqrt this far outside its domain is rounding, not unreachability.
_ROUND = 1e-12
# Roots of the companion polynomial within this distance of the unit circle are real modes
# candidates (Newton and the residual test decide); double roots split by ~sqrt(eps).
_UNIT_CIRCLE = 1e-5
# A refined assembly mode closes every leg to this, relative to the mechanism's size (regular
# roots refine to rounding; near-tangent complex pairs, which are no mode, stay far above it)
_RESIDUAL = 1e-12
_SAMPLES = 16      # FFT samples of the degree-4 trigonometric polynomial (needs >= 9)


class KinematicsError(ValueError):
    """A kinematic problem without the solution that was asked for."""


class GeometryError(KinematicsError):
    """A geometry description that is not a mechanism (shapes, lengths, strokes)."""


class UnreachablePoseError(KinematicsError):
    """A platform pose that some leg cannot reach in the working mode asked for."""


class NoAssemblyError(KinematicsError):
    """Actuated joint values (or a geometry) for which the legs cannot be closed."""


class WorkingModeError(KinematicsError):
    """A working mode that the architecture does not have."""


def _rot(phi):
    """Rotation matrices R(phi), shape (..., 2, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _cross(a, b):
    """z-component of the planar cross product, over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _numbers(value, name):
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GeometryError(f"{name} must be numbers (metres, radians); got {value!r}") from None


def _points(value, name):
    arr = _numbers(value, name)
    if arr.shape != (3, 2) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} must be three finite points, shape (3, 2); got shape "
                            f"{arr.shape}: pass [[x1, y1], [x2, y2], [x3, y3]] in metres")
    return arr


def _lengths(value, name, *, positive=True):
    arr = _numbers(value, name)
    arr = np.full(3, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} must be one number or three, one per leg; got {value!r}")
    if positive and np.any(arr <= 0):
        raise GeometryError(f"{name} must be positive lengths in metres; got {arr.tolist()}")
    return arr


def _strokes(value, name):
    if value is None:
        return np.array([[-np.inf, np.inf]] * 3)
    arr = _numbers(value, name)
    if arr.shape == (2,):
        arr = np.tile(arr, (3, 1))
    if arr.shape != (3, 2) or np.any(np.isnan(arr)) or np.any(arr[:, 0] >= arr[:, 1]):
        raise GeometryError(f"{name} must be (min, max) with min < max, for all legs or one pair "
                            f"per leg, in metres; got {value!r}")
    return arr


@dataclass(frozen=True, eq=False)
class _Platform:
    """What the three architectures share: base points, platform points, working modes."""

    base: np.ndarray
    platform: np.ndarray

    architecture = ""          # "3-RRR", ...
    leg_modes = (1, -1)        # working modes of one leg
    actuator = "revolute"      # or "prismatic": the unit of q

    def __post_init__(self):
        object.__setattr__(self, "base", _points(self.base, "base"))
        object.__setattr__(self, "platform", _points(self.platform, "platform"))
        if abs(_cross(self.platform[1] - self.platform[0],
                      self.platform[2] - self.platform[0])) < 1e-12 * self.length ** 2:
            raise GeometryError("the three platform joints are collinear: the platform is not "
                                "a rigid triangle; move one of them off the line")

    @cached_property
    def length(self) -> float:
        """Characteristic length [m]: the platform's largest joint radius (homogenises phi)."""
        return float(np.max(np.hypot(*self.platform.T)))

    @property
    def working_modes(self) -> tuple:
        """Every working mode of the platform, one sign per leg (8 tuples for two per leg)."""
        return tuple(itertools.product(self.leg_modes, repeat=3))

    def mode(self, mode) -> np.ndarray:
        """The working mode as an int array (3,), checked; raises :class:`WorkingModeError`."""
        arr = np.asarray(mode)
        if arr.shape != (3,) or not all(m in self.leg_modes for m in arr.tolist()):
            raise WorkingModeError(
                f"working mode {mode!r} does not exist for the {self.architecture}: give one "
                f"value per leg from {self.leg_modes}, e.g. {self.working_modes[0]}")
        return arr.astype(int)

    def platform_points(self, pose) -> np.ndarray:
        """The platform joints ``B_i`` in the base frame for poses (..., 3), shape (..., 3, 2)."""
        pose = np.asarray(pose, dtype=float)
        R = _rot(pose[..., 2])[..., None, :, :]
        return pose[..., None, :2] + (R @ self.platform[..., None])[..., 0]

    def home(self) -> np.ndarray:
        """The pose (0, 0, 0)."""
        return np.zeros(3)

    def circle_curvature(self, q):
        """d^2 C_i / d q_i^2 (..., 3, 2); the radii are linear in q (d^2 r / dq^2 = 0)."""
        return np.zeros(np.shape(q) + (2,))


@dataclass(frozen=True, eq=False)
class ThreeRRR(_Platform):
    """3-RRR: actuated revolute at ``A_i``, proximal link, passive elbow, distal link to ``B_i``.

    Parameters
    ----------
    base : array (3, 2)
        Actuated base joints ``A_i`` [m].
    platform : array (3, 2)
        Platform joints ``b_i`` in the platform frame [m].
    proximal, distal : float or array (3,)
        Link lengths [m], base-to-elbow and elbow-to-platform.

    ``q_i`` is the proximal link's absolute angle from the base x-axis. Working mode ``+1``
    puts the elbow to the left of the line ``A_i -> B_i`` (counter-clockwise), ``-1`` right.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> g.architecture, len(g.working_modes)
    ('3-RRR', 8)
    """

    proximal: np.ndarray = None
    distal: np.ndarray = None

    architecture = "3-RRR"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "proximal", _lengths(self.proximal, "proximal"))
        object.__setattr__(self, "distal", _lengths(self.distal, "distal"))

    @classmethod
    def symmetric(cls, *, base_radius=0.4, platform_radius=0.1, proximal=0.2, distal=0.2,
                  offset=0.0):
        """Base and platform joints at 90, 210, 330 degrees (platform ones turned by ``offset``).

        Examples
        --------
        >>> (ThreeRRR.symmetric().base.round(3) + 0.0).tolist()      # + 0.0: no -0.0
        [[0.0, 0.4], [-0.346, -0.2], [0.346, -0.2]]
        """
        return cls(_circle(base_radius, 0.0), _circle(platform_radius, offset),
                   proximal, distal)

    def circles(self, q):
        """Elbows ``C_i`` (..., 3, 2) and distal lengths (..., 3): where each ``B_i`` must lie."""
        q = np.asarray(q, dtype=float)
        C = self.base + self.proximal[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
        return C, np.broadcast_to(self.distal, q.shape)

    def circle_rates(self, q):
        """d C_i / d q_i (..., 3, 2) and d r_i / d q_i (..., 3)."""
        q = np.asarray(q, dtype=float)
        dC = self.proximal[:, None] * np.stack([-np.sin(q), np.cos(q)], -1)
        return dC, np.zeros(q.shape)

    def circle_curvature(self, q):
        C, _ = self.circles(q)
        return self.base - C

    def leg_ik(self, B, mode):
        """q (..., 3) and the reach margin (..., 3) (< 0: unreachable) for joints B (..., 3, 2)."""
        d = B - self.base
        dist = np.hypot(d[..., 0], d[..., 1])
        l1, l2 = self.proximal, self.distal
        with np.errstate(divide="ignore", invalid="ignore"):
            c = (l1 ** 2 + dist ** 2 - l2 ** 2) / (2 * l1 * dist)
        margin = 1.0 - np.abs(c)
        beta = np.arccos(np.clip(c, -1.0, 1.0))
        q = np.arctan2(d[..., 1], d[..., 0]) + mode * beta
        return _wrap(q), margin

    def _unreachable(self, leg, B):
        dist = float(np.hypot(*(B - self.base[leg])))
        lo = abs(self.proximal[leg] - self.distal[leg])
        hi = self.proximal[leg] + self.distal[leg]
        return (f"leg {leg + 1} cannot reach it: its platform joint is {dist:.6g} m from its "
                f"base joint, outside the annulus {lo:.6g} m .. {hi:.6g} m that the links "
                f"{self.proximal[leg]:.6g} m and {self.distal[leg]:.6g} m can span")

    def mode_of(self, B, q):
        """The working mode (..., 3) realised by joints B with proximal angles q."""
        C, _ = self.circles(q)
        return np.where(_cross(C - self.base, B - self.base) <= 0, 1, -1)


@dataclass(frozen=True, eq=False)
class ThreePRR(_Platform):
    """3-PRR: actuated slider on a fixed guide, passive revolute, link, revolute at ``B_i``.

    Parameters
    ----------
    base : array (3, 2)
        Origins ``A_i`` of the guides [m] (slider at ``q_i = 0``).
    platform : array (3, 2)
        Platform joints ``b_i`` in the platform frame [m].
    direction : float or array (3,)
        Guide directions [rad] from the base x-axis: the slider is at ``A_i + q_i u_i``.
    link : float or array (3,)
        Lengths [m] of the links from slider to platform.
    stroke : (min, max) or array (3, 2), optional
        Slider travel [m]; unlimited by default.

    Working mode ``+1`` is the slider position farther along ``u_i``, ``-1`` the nearer one.

    Examples
    --------
    >>> g = ThreePRR.symmetric()
    >>> g.architecture, g.actuator, g.stroke[0].tolist()
    ('3-PRR', 'prismatic', [-0.4, 0.4])
    """

    direction: np.ndarray = None
    link: np.ndarray = None
    stroke: np.ndarray = None

    architecture = "3-PRR"
    actuator = "prismatic"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "direction", _lengths(self.direction, "direction", positive=False))
        object.__setattr__(self, "link", _lengths(self.link, "link"))
        object.__setattr__(self, "stroke", _strokes(self.stroke, "stroke"))

    @classmethod
    def symmetric(cls, *, base_radius=0.4, platform_radius=0.1, link=0.35, stroke=(-0.4, 0.4),
                  offset=0.0):
        """Guides tangent to a circle (the sides of an equilateral triangle), symmetric.

        Examples
        --------
        >>> np.degrees(ThreePRR.symmetric().direction).round(1).tolist()
        [180.0, 300.0, 60.0]
        """
        angles = np.radians([90.0, 210.0, 330.0])
        return cls(_circle(base_radius, 0.0), _circle(platform_radius, offset),
                   (angles + np.pi / 2) % (2 * np.pi), link, stroke)

    @property
    def _u(self):
        return np.stack([np.cos(self.direction), np.sin(self.direction)], -1)

    def circles(self, q):
        q = np.asarray(q, dtype=float)
        return self.base + q[..., None] * self._u, np.broadcast_to(self.link, q.shape)

    def circle_rates(self, q):
        q = np.asarray(q, dtype=float)
        return np.broadcast_to(self._u, q.shape + (2,)), np.zeros(q.shape)

    def leg_ik(self, B, mode):
        d = B - self.base
        ud = np.sum(d * self._u, -1)
        disc = ud ** 2 - np.sum(d * d, -1) + self.link ** 2
        q = ud + mode * np.sqrt(np.maximum(disc, 0.0))
        margin = np.minimum(disc / self.link ** 2,
                            np.minimum(q - self.stroke[:, 0], self.stroke[:, 1] - q))
        return q, margin

    def _unreachable(self, leg, B):
        d = B - self.base[leg]
        u = self._u[leg]
        off = abs(_cross(u, d))
        if off > self.link[leg]:
            return (f"leg {leg + 1} cannot reach it: its platform joint is {off:.6g} m from the "
                    f"guide's line, farther than the link length {self.link[leg]:.6g} m")
        lo, hi = self.stroke[leg]
        return (f"leg {leg + 1} cannot reach it in this working mode: the slider would leave "
                f"its stroke {lo:.6g} m .. {hi:.6g} m; try the other working mode of that leg "
                f"or a pose nearer the guide's middle")

    def mode_of(self, B, q):
        C, _ = self.circles(q)
        return np.where(np.sum((C - B) * self._u, -1) >= 0, 1, -1)


@dataclass(frozen=True, eq=False)
class ThreeRPR(_Platform):
    """3-RPR: passive revolute at ``A_i``, actuated leg of length ``q_i``, revolute at ``B_i``.

    Parameters
    ----------
    base, platform : array (3, 2)
        Base joints ``A_i`` and platform joints ``b_i`` (platform frame) [m].
    stroke : (min, max) or array (3, 2), optional
        Leg length range [m]; ``(0, inf)`` by default.

    The inverse kinematics is unique (one working mode, ``+1`` per leg).

    Examples
    --------
    >>> ThreeRPR.symmetric().working_modes
    ((1, 1, 1),)
    """

    stroke: np.ndarray = None

    architecture = "3-RPR"
    actuator = "prismatic"
    leg_modes = (1,)

    def __post_init__(self):
        super().__post_init__()
        stroke = (0.0, np.inf) if self.stroke is None else self.stroke
        object.__setattr__(self, "stroke", _strokes(stroke, "stroke"))
        if np.any(self.stroke[:, 0] < 0):
            raise GeometryError("a 3-RPR leg length cannot be negative: give strokes with "
                                f"min >= 0; got {self.stroke.tolist()}")

    @classmethod
    def symmetric(cls, *, base_radius=0.4, platform_radius=0.1, stroke=(0.05, 0.6),
                  offset=np.pi / 3):
        """Equilateral base and platform, the platform turned by ``offset`` (60 degrees).

        Examples
        --------
        >>> ThreeRPR.symmetric().stroke[0].tolist()
        [0.05, 0.6]
        """
        return cls(_circle(base_radius, 0.0), _circle(platform_radius, offset), stroke)

    def circles(self, q):
        q = np.asarray(q, dtype=float)
        return np.broadcast_to(self.base, q.shape + (2,)), q

    def circle_rates(self, q):
        q = np.asarray(q, dtype=float)
        return np.zeros(q.shape + (2,)), np.ones(q.shape)

    def leg_ik(self, B, mode):
        d = B - self.base
        q = np.hypot(d[..., 0], d[..., 1])
        return q, np.minimum(q - self.stroke[:, 0], self.stroke[:, 1] - q)

    def _unreachable(self, leg, B):
        lo, hi = self.stroke[leg]
        dist = float(np.hypot(*(B - self.base[leg])))
        return (f"leg {leg + 1} cannot reach it: it would need the length {dist:.6g} m, "
                f"outside its stroke {lo:.6g} m .. {hi:.6g} m")

    def mode_of(self, B, q):
        return np.ones(np.broadcast_shapes(np.shape(B)[:-1], np.shape(q)), dtype=int)


def _circle(radius, offset):
    ang = np.radians([90.0, 210.0, 330.0]) + offset
    return radius * np.stack([np.cos(ang), np.sin(ang)], -1)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _geometry(geometry):
    if not isinstance(geometry, _Platform):
        raise TypeError(f"expected a platform geometry (ThreeRRR, ThreePRR or ThreeRPR), got "
                        f"{type(geometry).__name__}; build one with e.g. ThreeRRR.symmetric()")
    return geometry


def _pose(pose, *, single=True):
    try:
        arr = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(1, np.nan)
    if arr.shape[-1:] != (3,) or (single and arr.ndim != 1) or not np.all(np.isfinite(arr)):
        raise KinematicsError(f"a platform pose is (x [m], y [m], phi [rad]); got {pose!r}")
    return arr


def _configuration(pose, q):
    """Poses (..., 3) and joints (..., 3) of a batch, checked (closure, jacobians)."""
    pose = _pose(pose, single=False)
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        q = np.full(1, np.nan)
    if q.shape[-1:] != (3,) or not np.all(np.isfinite(q)):
        raise KinematicsError(f"the actuated joints are three finite numbers per configuration, "
                              f"shape (..., 3); got {q!r}")
    try:
        np.broadcast_shapes(pose.shape, q.shape)
    except ValueError:
        raise KinematicsError(f"poses of shape {pose.shape} and joints of shape {q.shape} do not "
                              "pair up: give one pose per set of joints") from None
    return pose, q


def _joints(q):
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(1, np.nan)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise KinematicsError(f"the actuated joints are three finite numbers (one per leg); "
                              f"got {q!r}")
    return arr


def closure(geometry, pose, q) -> np.ndarray:
    """Loop-closure residuals ``f_i = |B_i - C_i(q)| - r_i(q)`` [m], shape (..., 3).

    Zero exactly when every leg is assembled; the sign says whether the leg is too short (> 0).

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> pose = np.array([0.02, -0.01, 0.1])
    >>> bool(np.abs(closure(g, pose, inverse_kinematics(g, pose))).max() < 1e-12)
    True
    """
    g = _geometry(geometry)
    pose, q = _configuration(pose, q)
    B = g.platform_points(pose)
    C, r = g.circles(q)
    e = B - C
    return np.hypot(e[..., 0], e[..., 1]) - r


def _ik(g, pose, mode):
    """Vectorised IK: q (..., 3) and reach margin (..., 3)."""
    q, margin = g.leg_ik(g.platform_points(pose), mode)
    return q, np.broadcast_to(margin, q.shape)


def inverse_kinematics(geometry, pose, *, mode=(1, 1, 1)) -> np.ndarray:
    """Actuated joints ``q`` that put the platform at ``pose`` in the working ``mode``.

    Parameters
    ----------
    geometry : ThreeRRR, ThreePRR or ThreeRPR
    pose : array (3,) or (k, 3)
        ``(x [m], y [m], phi [rad])``, or a path of k such poses.
    mode : tuple of 3 ints, keyword-only
        One working mode per leg, from ``geometry.leg_modes``.

    Returns
    -------
    ndarray (3,) or (k, 3)

    Raises
    ------
    UnreachablePoseError
        When a leg cannot reach its platform joint (naming the leg, why, and for a path the
        first pose out of reach).
    WorkingModeError
        For a mode the architecture does not have.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> inverse_kinematics(g, [0.0, 0.0, 0.0], mode=(1, 1, 1)).round(4).tolist()
    [-0.8481, 1.2463, -2.9425]
    >>> path = [[0.05 * np.cos(s), 0.05 * np.sin(s), 0.0] for s in np.linspace(0, 6.28, 50)]
    >>> inverse_kinematics(g, path).shape
    (50, 3)
    """
    g = _geometry(geometry)
    m = g.mode(mode)
    pose = _pose(pose, single=False)
    if pose.ndim > 2:
        raise KinematicsError(f"give one pose (3,) or a path (k, 3); got shape {pose.shape}")
    q, margin = _ik(g, pose, m)
    out = np.flatnonzero(np.any(margin < -_ROUND, axis=-1)) if pose.ndim == 2 else []
    where = ""
    if len(out):
        where = f" (pose {out[0]} of the path, {len(out)} out of reach in all)"
        pose, margin = pose[out[0]], margin[out[0]]
    bad = np.flatnonzero(margin < -_ROUND) if pose.ndim == 1 else []
    if len(bad):
        B = g.platform_points(pose)
        raise UnreachablePoseError(f"pose {pose.tolist()}{where} is unreachable: "
                                   + "; ".join(g._unreachable(i, B[i]) for i in bad))
    return q


@dataclass(frozen=True)
class WorkingModes:
    """Inverse kinematics of one pose in every working mode.

    Attributes
    ----------
    modes : ndarray (k, 3) of int
        The working modes that reach the pose (all of them, unless a stroke is exceeded).
    q : ndarray (k, 3)
        The actuated joints of each.
    """

    modes: np.ndarray
    q: np.ndarray


def inverse_kinematics_all(geometry, pose) -> WorkingModes:
    """The inverse kinematics of ``pose`` in every working mode that reaches it.

    Examples
    --------
    >>> sol = inverse_kinematics_all(ThreeRRR.symmetric(), [0.0, 0.0, 0.0])
    >>> sol.q.shape
    (8, 3)
    """
    g = _geometry(geometry)
    pose = _pose(pose)
    modes = np.array(g.working_modes)
    q, margin = _ik(g, pose[None], modes)
    ok = np.all(margin >= -_ROUND, axis=-1)
    if not ok.any():
        inverse_kinematics(g, pose, mode=g.working_modes[int(np.argmax(margin.min(-1)))])
    return WorkingModes(modes=modes[ok], q=q[ok])


def working_mode(geometry, pose, q) -> tuple:
    """The working mode (one sign per leg) in which joints ``q`` hold the platform at ``pose``.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> working_mode(g, [0, 0, 0], inverse_kinematics(g, [0, 0, 0], mode=(1, -1, 1)))
    (1, -1, 1)
    """
    g = _geometry(geometry)
    return tuple(int(m) for m in g.mode_of(g.platform_points(_pose(pose)), _joints(q)))


def leg_points(geometry, pose, q) -> dict:
    """The joints of each leg for drawing: ``{"A": (3, 2), "C": (3, 2), "B": (3, 2)}``.

    ``A`` base joints, ``C`` the middle joints (elbow, slider; the base joint for 3-RPR),
    ``B`` platform joints, all in the base frame [m].

    Examples
    --------
    >>> pts = leg_points(ThreeRRR.symmetric(), [0, 0, 0], [1.0, 2.0, 3.0])
    >>> sorted(pts), pts["C"].shape
    (['A', 'B', 'C'], (3, 2))
    """
    g = _geometry(geometry)
    C, _ = g.circles(q)
    return {"A": g.base.copy(), "C": np.array(C), "B": g.platform_points(pose)}


@dataclass(frozen=True)
class Jacobians:
    """The velocity constraints ``A xdot = B qdot`` at a configuration.

    Attributes
    ----------
    A : ndarray (..., 3, 3)
        ``df/dx``: row i is ``[n_i, (R b_i) x n_i]``, ``n_i`` the unit vector along leg i's
        last link (from ``C_i`` to ``B_i``). Units: 1, 1, m.
    B : ndarray (..., 3, 3)
        ``-df/dq``, diagonal: ``n_i . dC_i/dq_i + dr_i/dq_i`` (m/rad for 3-RRR, 1 otherwise).
    length : float
        The characteristic length [m] used to homogenise phi.
    actuator : str
        ``"revolute"`` or ``"prismatic"`` (the unit of q).
    """

    A: np.ndarray
    B: np.ndarray
    length: float
    actuator: str

    @property
    def J(self) -> np.ndarray:
        """Forward velocity map ``xdot = J qdot`` (``A^-1 B``), shape (..., 3, 3)."""
        return np.linalg.solve(self.A, self.B)

    @property
    def inverse(self) -> np.ndarray:
        """Inverse velocity map ``qdot = B^-1 A xdot``, shape (..., 3, 3)."""
        return np.linalg.solve(self.B, self.A)

    def homogeneous(self) -> np.ndarray:
        """``J`` made dimensionless: phi times ``length``, and revolute q times ``length``."""
        L = self.length
        Sx = np.array([1.0, 1.0, L])
        sq = L if self.actuator == "revolute" else 1.0
        return Sx[:, None] * self.J / sq


def jacobians(geometry, pose, q) -> Jacobians:
    """The Jacobians A and B of the velocity constraints ``A xdot = B qdot``.

    Broadcasts over leading axes of ``pose`` (..., 3) and ``q`` (..., 3).

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> pose = np.array([0.01, 0.02, 0.1])
    >>> jac = jacobians(g, pose, inverse_kinematics(g, pose))
    >>> jac.A.shape, bool(np.allclose(np.diag(np.diag(jac.B)), jac.B))
    ((3, 3), True)
    """
    g = _geometry(geometry)
    pose, q = _configuration(pose, q)
    B_pts = g.platform_points(pose)
    C, _ = g.circles(q)
    e = B_pts - C
    n = e / np.hypot(e[..., 0], e[..., 1])[..., None]
    Rb = B_pts - pose[..., None, :2]
    A = np.concatenate([n, _cross(Rb, n)[..., None]], -1)
    dC, dr = g.circle_rates(q)
    b = np.sum(n * dC, -1) + dr
    Bm = b[..., :, None] * np.eye(3)
    return Jacobians(A=A, B=Bm, length=g.length, actuator=g.actuator)


@dataclass(frozen=True)
class Rates:
    """Velocities and accelerations of a configuration: platform and actuated joints.

    Attributes
    ----------
    twist, accel : ndarray (3,)
        ``(x', y', phi')`` and ``(x'', y'', phi'')``.
    qdot, qddot : ndarray (3,)
        Rates and accelerations of the actuated joints.
    """

    twist: np.ndarray
    accel: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray


def _acceleration_bias(g, pose, q, twist, qdot):
    """c in ``A x'' - B q'' + c = 0``: the second derivative of the closures at zero accelerations.

    With ``e_i = B_i - C_i``, ``n_i = e_i/|e_i|`` and ``e_i' = p' + phi' E R b_i - C_i' q_i'``:
    ``c_i = -phi'^2 n_i.(R b_i) - q_i'^2 n_i.C_i'' + (|e_i'|^2 - (n_i.e_i')^2) / |e_i|``.
    """
    Bp = g.platform_points(pose)
    C, _ = g.circles(q)
    dC, _ = g.circle_rates(q)
    e = Bp - C
    dist = np.hypot(e[:, 0], e[:, 1])
    n = e / dist[:, None]
    Rb = Bp - pose[:2]
    de = twist[:2] + twist[2] * np.column_stack([-Rb[:, 1], Rb[:, 0]]) - dC * qdot[:, None]
    ne = np.sum(n * de, 1)
    return (-twist[2] ** 2 * np.sum(n * Rb, 1)
            - qdot ** 2 * np.sum(n * g.circle_curvature(q), 1)
            + (np.sum(de * de, 1) - ne ** 2) / dist)


def _solve(M, rhs, kind, pose):
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        raise KinematicsError(
            f"pose {np.asarray(pose).tolist()} is at a {kind} singularity: det "
            f"{'B' if kind == 'serial' else 'A'} = 0, so the rates asked for are not determined; "
            "move off it (see singularity())") from None


def joint_rates(geometry, pose, q, twist, accel=(0.0, 0.0, 0.0)) -> Rates:
    """Inverse velocity and acceleration analysis: the actuated joints' rates for a platform motion.

    ``q' = B^-1 A x'`` and ``q'' = B^-1 (A x'' + c)`` (see :func:`_acceleration_bias`), what
    inverse dynamics along a platform trajectory needs.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> pose = np.array([0.02, 0.0, 0.1])
    >>> r = joint_rates(g, pose, inverse_kinematics(g, pose), twist=[0.0, 0.1, 0.0])
    >>> r.qddot.shape, bool(np.abs(r.qddot).max() > 0)   # a straight line needs joint accelerations
    ((3,), True)
    """
    g = _geometry(geometry)
    pose, q = _pose(pose), _joints(q)
    twist, accel = _pose(twist), _pose(accel)
    jac = jacobians(g, pose, q)
    qdot = _solve(jac.B, jac.A @ twist, "serial", pose)
    c = _acceleration_bias(g, pose, q, twist, qdot)
    return Rates(twist=twist, accel=accel, qdot=qdot,
                 qddot=_solve(jac.B, jac.A @ accel + c, "serial", pose))


def platform_rates(geometry, pose, q, qdot, qddot=(0.0, 0.0, 0.0)) -> Rates:
    """Forward velocity and acceleration analysis: the platform's motion for given joint rates.

    ``x' = A^-1 B q'`` and ``x'' = A^-1 (B q'' - c)``; singular at a parallel singularity.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> q = inverse_kinematics(g, [0.0, 0.0, 0.0])
    >>> twist = platform_rates(g, [0.0, 0.0, 0.0], q, qdot=[1.0, 1.0, 1.0]).twist
    >>> (twist.round(6) + 0.0).tolist()      # + 0.0: a round-off -0.0 prints as 0.0
    [0.0, 0.0, -3.0]

    (equal joint rates of the symmetric platform in its symmetric mode: a pure rotation)
    """
    g = _geometry(geometry)
    pose, q = _pose(pose), _joints(q)
    qdot, qddot = _joints(qdot), _joints(qddot)
    jac = jacobians(g, pose, q)
    twist = _solve(jac.A, jac.B @ qdot, "parallel", pose)
    c = _acceleration_bias(g, pose, q, twist, qdot)
    return Rates(twist=twist, accel=_solve(jac.A, jac.B @ qddot - c, "parallel", pose), qdot=qdot,
                 qddot=qddot)


@dataclass(frozen=True)
class ForwardKinematics:
    """Every real assembly mode of the platform for given actuated joints.

    Attributes
    ----------
    q : ndarray (3,)
        The actuated joints.
    poses : ndarray (k, 3)
        One platform pose ``(x, y, phi)`` per assembly mode, sorted by phi in (-pi, pi].
    modes : ndarray (k, 3) of int
        The working mode of each assembly (the legs' branches it realises).
    residual : ndarray (k,)
        Largest loop-closure residual [m] of each pose after refinement.
    coefficients : ndarray (9,) complex
        Fourier coefficients ``c_-4 .. c_4`` of the eliminant ``F(phi) = sum c_k exp(i k phi)``.
    roots : ndarray complex
        Roots ``z = exp(i phi)`` of ``z^4 F``; the real modes are those on the unit circle.
    """

    q: np.ndarray
    poses: np.ndarray
    modes: np.ndarray
    residual: np.ndarray
    coefficients: np.ndarray
    roots: np.ndarray

    @property
    def count(self) -> int:
        """The number of real assembly modes."""
        return len(self.poses)

    def nearest(self, pose) -> np.ndarray:
        """The assembly mode closest to ``pose`` (phi compared modulo 2 pi)."""
        d = self.poses - np.asarray(pose, dtype=float)
        d[:, 2] = _wrap(d[:, 2]) * 0.1
        return self.poses[int(np.argmin(np.hypot(np.hypot(d[:, 0], d[:, 1]), d[:, 2])))]


def _eliminant(C, r, b, phi):
    """F(phi) = D^2 (|p + w_0|^2 - r_0^2) with p eliminated, and p = N / D; phi (k,)."""
    w = (_rot(phi)[:, None] @ b[..., None])[..., 0] - C            # (k, 3, 2)
    M = 2.0 * (w[:, 1:] - w[:, :1])                                  # (k, 2, 2)
    ww = np.sum(w * w, -1)
    h = (r[1:] ** 2 - r[0] ** 2) - (ww[:, 1:] - ww[:, :1])           # (k, 2)
    D = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    N = np.stack([M[:, 1, 1] * h[:, 0] - M[:, 0, 1] * h[:, 1],
                  M[:, 0, 0] * h[:, 1] - M[:, 1, 0] * h[:, 0]], -1)
    F = np.sum(N * N, -1) + 2 * D * np.sum(N * w[:, 0], -1) + D ** 2 * (ww[:, 0] - r[0] ** 2)
    return F, N, D


def _newton(C, r, b, poses, length, iterations=30):
    """Newton's method on the closures ``|p + R b_i - C_i| = r_i`` from several poses (k, 3).

    The circles (C, r) are fixed during forward kinematics, so they are passed in rather than
    recomputed from q at every step; the rows of the Jacobian are those of :func:`jacobians`.
    """
    poses = poses.copy()
    for _ in range(iterations if len(poses) else 0):
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        Rb = np.stack([c[:, None] * b[:, 0] - s[:, None] * b[:, 1],
                       s[:, None] * b[:, 0] + c[:, None] * b[:, 1]], -1)     # (k, 3, 2)
        e = poses[:, None, :2] + Rb - C
        dist = np.hypot(e[..., 0], e[..., 1])
        f = dist - r
        if np.max(np.abs(f)) < 1e-15 * length:
            break
        n = e / dist[..., None]
        A = np.concatenate([n, _cross(Rb, n)[..., None]], -1)
        ok = np.abs(np.linalg.det(A)) > 1e-300
        step = np.zeros_like(poses)
        step[ok] = np.linalg.solve(A[ok], f[ok][..., None])[..., 0]
        for k in np.flatnonzero(~ok):        # exactly singular: least squares
            step[k] = np.linalg.lstsq(A[k], f[k], rcond=None)[0]
        poses -= step
        if np.max(np.abs(step)) < 1e-16 * length:
            break
    return poses


def forward_kinematics(geometry, q) -> ForwardKinematics:
    """Every real assembly mode of the platform for the actuated joints ``q``.

    Parameters
    ----------
    geometry : ThreeRRR, ThreePRR or ThreeRPR
    q : array (3,)
        Actuated joints (rad for 3-RRR, m for 3-PRR and 3-RPR).

    Raises
    ------
    NoAssemblyError
        When no real assembly mode exists (the legs cannot be closed), or the geometry is
        architecturally singular (a continuum of modes).

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> pose = np.array([0.03, -0.02, 0.2])
    >>> fk = forward_kinematics(g, inverse_kinematics(g, pose, mode=(1, -1, 1)))
    >>> bool(np.abs(fk.nearest(pose) - pose).max() < 1e-12), fk.count >= 1
    (True, True)
    """
    g = _geometry(geometry)
    q = _joints(q)
    C, r = g.circles(q)
    C, r = np.array(C), np.array(r)
    phi = 2 * np.pi * np.arange(_SAMPLES) / _SAMPLES
    F, _, _ = _eliminant(C, r, g.platform, phi)
    c = np.fft.fft(F) / _SAMPLES                  # c[k]: coefficient of exp(+i k phi)
    coef = c[np.arange(4, -5, -1) % _SAMPLES]     # c_4 .. c_-4: z^4 F, highest power first
    scale = (np.max(np.abs(C - C.mean(0))) + g.length + np.max(r)) ** 8
    if np.max(np.abs(coef)) < 1e-13 * scale:
        raise NoAssemblyError(
            f"the legs admit a continuum of platform poses at q = {q.tolist()} (an "
            "architecture singularity: the eliminant vanishes identically); change the "
            "geometry, e.g. make the platform triangle differ from the base one")
    # strip numerically absent top/bottom harmonics so numpy.roots sees the true degree
    lead = np.abs(coef) > 1e-13 * np.max(np.abs(coef))
    first, last = np.flatnonzero(lead)[[0, -1]]
    roots = np.roots(coef[first:last + 1])
    cand = np.angle(roots[np.abs(np.abs(roots) - 1.0) < _UNIT_CIRCLE])
    _, N, D = _eliminant(C, r, g.platform, cand)
    regular = np.abs(D) > 1e-9 * np.max(np.abs(N), axis=-1, initial=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = np.where(regular[:, None], N / D[:, None],   # else: from the circle centres' mean
                      (C[None] - (_rot(cand)[:, None] @ g.platform[..., None])[..., 0]).mean(1))
    L = g.length
    refined = _newton(C, r, g.platform, np.column_stack([xy, cand]), L)
    refined[:, 2] = _wrap(refined[:, 2])
    err = np.max(np.abs(closure(g, refined, q)), axis=-1, initial=0.0)
    # a double root (parallel singularity) splits into two poses ~sqrt(eps) apart, each closing
    # the loops to rounding: one mode, best estimated by their mean
    poses = []
    for pose in refined[err < _RESIDUAL * (L + np.max(r))]:
        for k, group in enumerate(poses):
            if _same(pose, group[0], L):
                poses[k].append(pose)
                break
        else:
            poses.append([pose])
    poses = [grp[0] if len(grp) == 1 else _newton(C, r, g.platform, np.mean(grp, 0)[None], L)[0]
             for grp in poses]
    if not poses:
        raise NoAssemblyError(
            f"no assembly mode: with q = {q.tolist()} the three legs of the {g.architecture} "
            "cannot meet one rigid platform (the eliminant in phi has no real root); pick "
            "actuated joints from inverse_kinematics of a reachable pose, or longer links")
    poses = np.array(poses)[np.argsort([p[2] for p in poses])]
    res = np.max(np.abs(closure(g, poses, q)), axis=-1)
    modes = g.mode_of(g.platform_points(poses), q[None])
    return ForwardKinematics(q=q, poses=poses, modes=np.asarray(modes), residual=res,
                             coefficients=coef[::-1].copy(), roots=roots)


def _same(a, b, length):
    d = a - b
    return np.hypot(d[0], d[1]) < 1e-6 * length and abs(_wrap(d[2])) < 1e-6


@dataclass(frozen=True)
class Singularity:
    """What kind of singularity a configuration is at, or near.

    Attributes
    ----------
    kind : str
        ``"none"``, ``"serial"`` (det B = 0: the platform cannot move along some direction),
        ``"parallel"`` (det A = 0: the platform can move with the actuators locked) or
        ``"combined"`` (both).
    serial_measure : float
        ``min_i |B_ii| / (|dC_i/dq_i| + |dr_i/dq_i|)``, in [0, 1]: for 3-RRR the sine of the
        angle between a leg's two links, for 3-PRR the cosine of a link's angle to its guide.
    parallel_measure : float
        Inverse condition number of A with phi homogenised (its third column divided by the
        characteristic length), in [0, 1]; 0 when the last links' lines are concurrent.
    serial_legs : tuple of int
        The 0-based legs whose serial measure is below the tolerance.
    det_A, det_B : float
        The determinants (A with phi homogenised).
    tolerance : float
        The threshold applied to both measures.
    """

    kind: str
    serial_measure: float
    parallel_measure: float
    serial_legs: tuple
    det_A: float
    det_B: float
    tolerance: float

    @property
    def serial(self) -> bool:
        return self.kind in ("serial", "combined")

    @property
    def parallel(self) -> bool:
        return self.kind in ("parallel", "combined")

    def __str__(self):
        text = {"none": "no singularity", "serial": "serial singularity (det B = 0)",
                "parallel": "parallel singularity (det A = 0)",
                "combined": "combined singularity (det A = det B = 0)"}[self.kind]
        legs = f" at leg(s) {', '.join(str(i + 1) for i in self.serial_legs)}" \
            if self.serial_legs else ""
        return (f"{text}{legs}: serial measure {_measure_text(self.serial_measure)}, parallel "
                f"measure {_measure_text(self.parallel_measure)} (tolerance {self.tolerance:g})")


def _measure_text(value):
    """A measure to 3 figures; at a singular pose it is round-off: printed as a bound."""
    return f"below {_MEASURE_FLOOR:.0e}" if abs(value) < _MEASURE_FLOOR else f"{value:.3g}"


# A measure computed at a pose found to be singular (exactly, or by a root finder converged to
# ~1e-12) is round-off, whose digits depend on the machine; printed as "below 1e-09". Far below
# any tolerance a student would use (the default is 1e-6).
_MEASURE_FLOOR = 1e-9


def _measures(g, jac, q):
    """Serial measure per leg (..., 3) and parallel measure (...,) from Jacobians."""
    dC, dr = g.circle_rates(q)
    b = np.abs(np.diagonal(jac.B, axis1=-2, axis2=-1))
    serial = b / (np.hypot(dC[..., 0], dC[..., 1]) + np.abs(dr))
    Ah = jac.A * np.array([1.0, 1.0, 1.0 / g.length])
    s = np.linalg.svd(Ah, compute_uv=False)
    return serial, s[..., -1] / s[..., 0], Ah


def singularity(geometry, pose, q=None, *, mode=(1, 1, 1), tol=1e-6) -> Singularity:
    """Detect and classify a singularity of the configuration (``pose``, ``q``).

    Parameters
    ----------
    geometry : ThreeRRR, ThreePRR or ThreeRPR
    pose : array (3,)
    q : array (3,), optional
        Actuated joints; by default the inverse kinematics of ``pose`` in ``mode``.
    mode : tuple, keyword-only
        Working mode used when ``q`` is not given.
    tol : float, keyword-only
        A measure below this counts as singular.

    Examples
    --------
    >>> g = ThreeRRR.symmetric()
    >>> str(singularity(g, [0.0, 0.0, 0.0]))
    'no singularity: serial measure 0.992, parallel measure 0.935 (tolerance 1e-06)'
    """
    g = _geometry(geometry)
    pose = _pose(pose)
    q = inverse_kinematics(g, pose, mode=mode) if q is None else _joints(q)
    f = np.max(np.abs(closure(g, pose, q)))
    if f > 1e-6 * g.length:
        raise KinematicsError(f"q = {q.tolist()} does not assemble the platform at pose "
                              f"{pose.tolist()} (closure residual {f:.3g} m); pass joints from "
                              "inverse_kinematics or forward_kinematics")
    jac = jacobians(g, pose, q)
    serial, par, Ah = _measures(g, jac, q)
    legs = tuple(int(i) for i in np.flatnonzero(serial < tol))
    kind = {(False, False): "none", (True, False): "serial", (False, True): "parallel",
            (True, True): "combined"}[(bool(legs), bool(par < tol))]
    return Singularity(kind=kind, serial_measure=float(serial.min()), parallel_measure=float(par),
                       serial_legs=legs, det_A=float(np.linalg.det(Ah)),
                       det_B=float(np.linalg.det(jac.B)), tolerance=tol)
