"""Mistakes of the parallel platforms (3-RRR, 3-PRR, 3-RPR): kinematics and the reduced mass.

Two kinds of wrong model, both told in the terms of a platform carried by three legs:

* :func:`platform_mutations` -- :class:`~.base.Mutation` objects on the equations (parameter
  substitutions): the legs' masses forgotten (only the platform moves), the links taken as point
  masses, the platform's rotational inertia forgotten. The core catalogue calls it for every model
  whose topology is ``"parallel_platform"``; the stage-04 mass-matrix check
  (:mod:`course_lib.check.platform`) applies the same substitutions to its numeric reference.
* :data:`KINEMATIC` -- wrong *kinematics*, which no substitution of parameters expresses: the
  wrong working mode of a leg, the platform joint placed without the platform's rotation (the
  body-frame offset ``b_i`` added unrotated), an actuated angle measured from the wrong axis or
  the wrong way round, ``atan`` for ``atan2``, the two link lengths swapped in the law of
  cosines, the Jacobians ``A`` and ``B`` of ``A x' = B q'`` swapped, the moment arm of the
  platform column of ``A`` not rotated, and the velocity map ``A^-1 B`` used where ``B^-1 A``
  is needed. Each entry is data: its key, family, the checks it concerns, its wording, and a
  function computing the wrong answer numerically from the kinematics of
  :mod:`course_lib.kinematics.parallel` (so the diagnosis is the physics of the mistake, not a
  pattern on the student's expression).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .base import Mutation

__all__ = ["platform_mutations", "KinematicMistake", "KINEMATIC", "kinematic_mistakes",
           "FAMILIES"]

_EOM_KINDS = frozenset({"mass_matrix", "kinetic_energy", "platform_mass_matrix"})


def _legs(model):
    """Mass and inertia parameters of the legs' bodies (all but the platform's mp, Ip)."""
    masses = [p.name for p in model.parameters if p.role == "mass" and p.name != "mp"]
    inertias = [p.name for p in model.parameters if p.role == "inertia" and p.name != "Ip"]
    return masses, inertias


def platform_mutations(W, model) -> list:
    """The mass-related mistakes of a parallel platform, as mutations of its equations.

    Parameters
    ----------
    W : course_lib.models.mutations.base.Words
        The wording helper of the model (unused but for the catalogue's uniform call).
    model : Model
        A model whose ``topology`` holds ``"parallel_platform"``.

    Examples
    --------
    >>> from course_lib.models import three_rrr
    >>> keys = [m.key for m in platform_mutations(None, three_rrr())]
    >>> keys
    ['legs_massless', 'links_point_masses', 'platform_inertia_missing']
    """
    if "parallel_platform" not in (getattr(model, "topology", ()) or ()):
        return []
    masses, inertias = _legs(model)
    zero = {n: 0 for n in masses + inertias}
    out = [Mutation(
        "legs_massless", "only the platform has mass: the legs' bodies are left out",
        "Every body that moves carries kinetic energy: when the platform moves, the proximal "
        "and distal links (sliders, cylinders, rods) of the three legs move too, at rates fixed "
        "by the velocity constraints A x' = B q', so their masses and inertias belong in the "
        "mass matrix, through the map from x' to each body's velocity.",
        "legs_massless", subs=zero, kinds=_EOM_KINDS)]
    if inertias:
        out.append(Mutation(
            "links_point_masses", "the legs' links are point masses (their rotational inertias "
                                  + ", ".join(inertias) + " are left out)",
            "Each link of a leg is a compound body: it also turns, at the rate of its angle, and "
            "that adds I w**2/2 to the kinetic energy of each link.",
            "links_point_masses", subs={n: 0 for n in inertias}, kinds=_EOM_KINDS))
    out.append(Mutation(
        "platform_inertia_missing", "the platform's rotational inertia Ip is left out",
        "The platform turns at the rate phi_dot: its kinetic energy is mp*(x_dot**2 + "
        "y_dot**2)/2 + Ip*phi_dot**2/2.", "platform_inertia_missing", subs={"Ip": 0},
        kinds=_EOM_KINDS))
    return out


# --- kinematic mistakes ---------------------------------------------------------------------
@dataclass(frozen=True)
class KinematicMistake:
    """One wrong kinematics, as data.

    Attributes
    ----------
    key, family : str
        Identifier (``"working_mode"``) and kind of mistake (pairs combine different families).
    kinds : frozenset of str
        The checks it concerns (``"leg_inverse_kinematics"``, ``"platform_jacobian"``,
        ``"platform_mass_matrix"``).
    title : str
        Completes "your answer matches ...".
    explanation : str
        Why it is wrong, what to do.
    apply : callable
        ``apply(case) -> values``: the wrong answer at the sample configurations of ``case``
        (a :class:`course_lib.check.platform.Case`), in the shape of the right one; None when
        the mistake does not apply to the architecture.
    actuators : tuple of str
        The architectures' actuator kinds it applies to (``"revolute"``, ``"prismatic"``).
    """

    key: str
    family: str
    kinds: frozenset
    title: str
    explanation: str
    apply: Callable
    actuators: tuple = ("revolute", "prismatic")


def _ik_leg(case, *, mode_sign=1, geometry=None):
    """The leg's IK in the case's working mode (times ``mode_sign``), at the case's poses."""
    g = geometry or case.geometry
    if mode_sign != 1 and len(g.leg_modes) == 1:
        return None
    q, _ = g.leg_ik(g.platform_points(case.pose), np.full(3, case.mode * mode_sign))
    return q[..., case.leg]


def _ik_unrotated(case, mode_sign=1):
    """IK with B_i = p + b_i: the platform joint placed without the platform's rotation."""
    g = case.geometry
    if mode_sign != 1 and len(g.leg_modes) == 1:
        return None
    B = case.pose[..., None, :2] + g.platform[None]
    q, _ = g.leg_ik(B, np.full(3, case.mode * mode_sign))
    return q[..., case.leg]


def _atan(case):
    """atan(dy/dx) for atan2(dy, dx): right in the half-plane dx > 0 only."""
    g = case.geometry
    B = g.platform_points(case.pose)[..., case.leg, :]
    d = B - g.base[case.leg]
    q = _ik_leg(case)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q - np.arctan2(d[..., 1], d[..., 0]) + np.arctan(d[..., 1] / d[..., 0])


def _lengths_swapped(case):
    from ...kinematics.parallel import ThreeRRR
    g = case.geometry
    if not isinstance(g, ThreeRRR):
        return None
    swapped = ThreeRRR(g.base, g.platform, g.distal, g.proximal)
    return _ik_leg(case, geometry=swapped)


_IK = frozenset({"leg_inverse_kinematics"})
_JAC = frozenset({"platform_jacobian"})
_MASS = frozenset({"platform_mass_matrix"})
_ROTATION = ("The platform joint is B_i = p + R(phi) b_i: b_i is fixed in the platform, so it "
             "turns with it; written in the base frame it is rotated by phi "
             "(b_x cos(phi) - b_y sin(phi), b_x sin(phi) + b_y cos(phi)).")
_MODE = ("Each leg reaches its platform joint in two ways (for the 3-RRR: the elbow on the "
         "left or on the right of the line from A_i to B_i; for the 3-PRR: the slider nearer "
         "or farther along its guide): the sign in front of the acos (or of the square root) "
         "picks one. The question's working mode says which; the other is a different "
         "assembly of the same mechanism.")

#: The kinematic mistakes, most classic first.
KINEMATIC = (
    KinematicMistake(
        "working_mode", "working_mode", _IK, "the other working mode of the leg", _MODE,
        lambda case: _ik_leg(case, mode_sign=-1)),
    KinematicMistake(
        "offset_unrotated", "offset_unrotated", _IK,
        "the platform joint placed without the platform's rotation (B_i = p + b_i)", _ROTATION,
        _ik_unrotated),
    KinematicMistake(
        "offset_unrotated+working_mode", "offset_unrotated+working_mode", _IK,
        "the platform joint placed without the platform's rotation, and the other working mode",
        _ROTATION + " " + _MODE, lambda case: _ik_unrotated(case, mode_sign=-1)),
    KinematicMistake(
        "angle_from_y_axis", "angle_axis", _IK,
        "the angle measured from the base y-axis instead of the x-axis",
        "The actuated angle theta_i is measured from the base x-axis, counter-clockwise: "
        "the proximal link points along (cos(theta_i), sin(theta_i)).",
        lambda case: _ik_leg(case) - np.pi / 2, actuators=("revolute",)),
    KinematicMistake(
        "angle_clockwise", "angle_axis", _IK, "the angle measured clockwise",
        "The actuated angle theta_i is counter-clockwise positive (the right-hand rule about "
        "the z-axis out of the plane).", lambda case: -_ik_leg(case), actuators=("revolute",)),
    KinematicMistake(
        "angle_from_y_axis_clockwise", "angle_axis", _IK,
        "the angle measured clockwise from the base y-axis (a compass bearing)",
        "The actuated angle theta_i is measured from the base x-axis, counter-clockwise.",
        lambda case: np.pi / 2 - _ik_leg(case), actuators=("revolute",)),
    KinematicMistake(
        "atan_quadrant", "atan_quadrant", _IK,
        "atan(dy/dx) used for the direction of A_i -> B_i (right only where dx > 0)",
        "atan(dy/dx) cannot tell (dx, dy) from (-dx, -dy) and is off by pi in half the plane: "
        "use atan2(dy, dx), which takes the signs of both.", _atan, actuators=("revolute",)),
    KinematicMistake(
        "lengths_swapped", "lengths_swapped", _IK,
        "the two link lengths swapped in the law of cosines (the angle at the platform joint "
        "instead of the one at the base joint)",
        "In the triangle A_i, elbow, B_i the angle at A_i between A_i -> B_i and the proximal "
        "link has cos = (L1**2 + d**2 - L2**2) / (2 L1 d), d = |B_i - A_i|.", _lengths_swapped,
        actuators=("revolute",)),
    KinematicMistake(
        "jacobians_swapped", "jacobians_swapped", _JAC | _MASS,
        "the Jacobians A and B swapped (B x' = A q' instead of A x' = B q')",
        "A multiplies the platform twist x' = (x', y', phi') and is df/dx of the closures; B "
        "multiplies the actuated rates q' and is -df/dq (diagonal: each closure involves one "
        "actuated joint). The inverse velocity map is q' = B^-1 A x', the forward one "
        "x' = A^-1 B q'.", lambda case: case.swapped()),
    KinematicMistake(
        "moment_arm_unrotated", "offset_unrotated", _JAC,
        "the moment arm of the platform column of A taken as b_i, not rotated by phi",
        "The third column of A is the moment (R(phi) b_i) x n_i of the leg's direction n_i "
        "about the platform origin; " + _ROTATION, lambda case: case.moment_unrotated()),
    KinematicMistake(
        "transposed", "transposed", _JAC, "the transposed Jacobian",
        "One row per leg (its closure), one column per platform coordinate x, y, phi.",
        lambda case: case.transposed()),
)

#: Every family the parallel-platform provider contributes (PROVIDERS["parallel_platform"]).
FAMILIES = ("legs_massless", "links_point_masses", "platform_inertia_missing",
            *dict.fromkeys(m.key for m in KINEMATIC))


def kinematic_mistakes(kind, actuator="revolute") -> tuple:
    """The kinematic mistakes plausible for check ``kind`` and the architecture's actuator.

    Examples
    --------
    >>> [m.key for m in kinematic_mistakes("leg_inverse_kinematics", "prismatic")]
    ['working_mode', 'offset_unrotated', 'offset_unrotated+working_mode']
    """
    return tuple(m for m in KINEMATIC if kind in m.kinds and actuator in m.actuators)
