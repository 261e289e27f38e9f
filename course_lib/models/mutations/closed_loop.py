"""Mistakes of a closed kinematic loop (the four-bar of stage 03, any loop cut at a pin).

The stories here are told in the terms of a loop: the vectors that go round it, the pivots the
links turn about, the constraint Jacobian and the assembly branch. They apply to the models
whose ``Model.topology`` names ``"closed_loop"`` (see :data:`~course_lib.models.mutations.PROVIDERS`);
a serial chain never hears them.

=====================================  ==============================================  =============
family                                 the wrong model                                 kinds
=====================================  ==============================================  =============
``loop_orientation[k]``                link k's vector is traversed the wrong way      loop closure,
                                       round the loop (``L_k -> -L_k``)                Jacobian
``inertia_about_pivot[i]``             link i's inertia about its pivot is used as     M, T, forcing
                                       its central inertia (counted twice)
``central_inertia_about_pivot[i]``     vice versa: a link turning about a fixed pivot  M, T, forcing
                                       gets its central inertia only (no ``m (a^2 +
                                       h^2)``)
``jacobian_transposed``                ``d phi_i/dq_j`` laid out column by column      Jacobian
``wrong_branch``                       the other assembly branch (the loop closed the  numbers at a
                                       other way at the same crank angle)              configuration
=====================================  ==============================================  =============

The first three are substitutions of parameters, as every mutation of the catalogue; the last
two are read by the judges of :mod:`course_lib.check.closed_loop` (a transposed table, the other
branch's position analysis), which take their wording from here so that the text of a diagnosis
lives in one place.
"""
from __future__ import annotations

import sympy as sp

from .base import _KINETIC, Mutation

__all__ = ["closed_loop_mutations", "FAMILIES", "LOOP_KINDS"]

#: The families this provider contributes (their keys start with these names).
FAMILIES = ("loop_orientation", "inertia_about_pivot", "central_inertia_about_pivot",
            "jacobian_transposed", "wrong_branch")

#: The check kinds that judge a loop closure or its Jacobian.
LOOP_KINDS = frozenset({"loop_closure", "constraint_jacobian"})
_INERTIA_KINDS = frozenset({"mass_matrix", "kinetic_energy", "forcing", "equations",
                            "output"})
_LINK_NAMES = {0: "the ground link", 1: "the crank", 2: "the coupler", 3: "the rocker"}


def _offsets(model, link):
    """The centre-of-mass offsets of a link (``a_i`` along, ``h_i`` across), by role and index."""
    found = [link.com] if isinstance(link.com, sp.Symbol) else []
    for p in model.parameters_with_role("com"):
        s = p.symbol
        if s not in found and s.name[-1:] == str(link.index) and s.name[:-1] != "a":
            found.append(s)
    return found


def _fixed_pivot(eom, link):
    """Whether the link turns about a fixed pivot: its mass appears in no product of rates
    with another coordinate in the open tree's mass matrix (the crank and the rocker)."""
    aug = getattr(eom, "augmented", None) if getattr(eom, "constrained", False) else None
    M = aug.mass_matrix if aug is not None else eom.mass_matrix
    names = [str(q) for q in (aug.q if aug is not None else eom.q)]
    target = str(link.coordinate)
    k = next((i for i, name in enumerate(names) if name == target), None)
    if k is None or link.mass is None:
        return False
    return not any(M[r, c].has(link.mass) for r in range(M.rows) for c in range(M.cols)
                   if (r, c) != (k, k))


def _word(index, single):
    return _LINK_NAMES.get(index, f"link {index}") if not single else "the link"


def closed_loop_mutations(model, W) -> list:
    """The mistakes of ``model``'s closed loop (see the module docstring).

    Parameters
    ----------
    model : Model
        A model whose topology names ``"closed_loop"``.
    W : course_lib.models.mutations.base.Words
        Its wording helper.

    Returns
    -------
    list of Mutation

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib.models.mutations import catalogue
    >>> found = {m.key: m for m in catalogue(cl.four_bar())}
    >>> print(found["loop_orientation[3]"].title)
    the rocker's vector O4 -> B is added instead of subtracted (the loop is traversed the wrong way along the rocker, L3 -> -L3)
    >>> found["inertia_about_pivot[2]"].subs["I2"]
    I2 + m2*(a2**2 + h2**2)
    """
    system = getattr(model, "system", None)
    if not len(getattr(system, "holonomic_constraints", ()) or ()):
        return []    # a loop's stories need a loop: nothing to say about an open chain
    out = []
    single = len(model.links) == 1
    lengths = {link.index: link.length for link in model.links if link.length is not None}
    ground = next((p.symbol for p in model.parameters_with_role("length")
                   if p.symbol not in lengths.values()), None)
    if ground is not None:
        lengths[0] = ground
    vectors = {0: "O -> O4", 1: "O -> A", 2: "A -> B", 3: "O4 -> B"}
    for k, L in sorted(lengths.items()):
        name = _LINK_NAMES.get(k, f"link {k}")
        vec = vectors.get(k, f"of link {k}")
        sign = "subtracted instead of added" if k in (1, 2) else "added instead of subtracted"
        out.append(Mutation(
            f"loop_orientation[{k}]",
            f"{name}'s vector {vec} is {sign} (the loop is traversed the wrong way along "
            f"{name}, {L} -> -{L})",
            "Go round the loop once and keep the direction of each vector: the route O -> A -> B "
            "along crank and coupler must reach the same point B as the route O -> O4 -> B "
            "along ground and rocker, so phi = (r_A + r_AB) - (r_O4 + r_O4B) = 0. A vector "
            "taken against the direction of its link's angle changes the sign of its terms.",
            "loop", subs={L: -L}, kinds=LOOP_KINDS))
    for link in model.links:
        i, m, I = link.index, link.mass, link.inertia
        if not isinstance(I, sp.Symbol) or m is None:
            continue
        offsets = _offsets(model, link)
        if not offsets:
            continue
        arm = sum((s ** 2 for s in offsets), sp.S.Zero)
        word = _word(i, single)
        out.append(Mutation(
            f"inertia_about_pivot[{i}]",
            f"the moment of inertia of {word} about its pivot, {I} + {m}*({arm}), is used as "
            f"its central inertia {I}",
            f"{I} is the moment of inertia of {word} about its centre of mass. The velocity of "
            f"the centre of mass already brings {m}*({arm}) times the angular rate squared (the "
            f"parallel-axis part), so the inertia about the pivot counts it twice.",
            "inertia", subs={I: I + m * arm}, kinds=_INERTIA_KINDS))
        if _fixed_pivot(model.eom, link):
            zero = {s.name: sp.S.Zero for s in offsets}
            out.append(Mutation(
                f"central_inertia_about_pivot[{i}]",
                f"{word} turns about its pivot with its central inertia {I} alone (the "
                f"{m}*({arm}) of the parallel-axis theorem is missing)",
                f"{word[0].upper() + word[1:]} turns about a fixed pivot, at distance "
                f"sqrt({arm}) from its centre of mass: about the pivot its moment of inertia is "
                f"{I} + {m}*({arm}) (parallel-axis theorem), or write its kinetic energy as "
                f"{m} v_G**2/2 + {I} w**2/2 with the velocity v_G of its centre of mass.",
                "inertia", piece_subs={p: zero for p in _KINETIC}, kinds=_INERTIA_KINDS))
    out.append(Mutation(
        "jacobian_transposed", "the constraint Jacobian is transposed",
        "The constraint Jacobian has one row per loop-closure equation and one column per "
        "coordinate: J[i, j] = d phi_i/d q_j. Its transpose J^T is what multiplies the "
        "multipliers in M q'' = forcing + J^T lambda (the constraint forces).",
        "jacobian", kinds=frozenset({"constraint_jacobian"})))
    out.append(Mutation(
        "wrong_branch", "the linkage is assembled on the other branch",
        "At one crank angle a four-bar closes in two ways (B above or below the line A -> O4, "
        "mirror images of each other): the coupler and rocker angles, and with them every "
        "force and torque, differ. Solve the position analysis on the branch the question "
        "names (open: sin(theta3 - theta2) > 0; crossed: < 0), as cl.kinematics.four_bar."
        "position(geo, theta1, branch=...) does.",
        "branch", kinds=frozenset({"loop_quantity"})))
    return out
