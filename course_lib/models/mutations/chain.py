"""Mistakes of a serial chain (and the per-body ones of any mechanism with links).

Generated from ``model.links`` (mass, inertia, centre of mass and length of each link): inertia
forgotten, point masses, the centre of mass at mid-length, the parallel-axis term, weights, the
heights and velocities of the links below a joint, relative vs absolute angles. Which of them a
model gets is decided by :data:`course_lib.models.mutations.PROVIDERS` (the per-body inertia and
weight are core, the chain stories, :data:`FAMILIES`, need ``"serial_chain"`` in
``Model.topology``). :func:`inertia_mutations` and :func:`gravity_mutations` are the two
contributions to the aggregator's order (``course_lib/families/unmoved.py`` registers them).
"""
from __future__ import annotations

import sympy as sp

from .base import _GRAVITY, _KINETIC, KINDS, Mutation, _square, _symbols

#: Every family the serial-chain provider contributes (PROVIDERS["serial_chain"]); the others
#: of this module are core mistakes
FAMILIES = ("inertia_diag_only", "point_mass", "com_midpoint", "rod_about_end", "uniform_rod",
            "parallel_axis_missing", "parallel_axis_twice", "weight_at_end",
            "height_misses_length", "velocity_misses_length", "angles_absolute",
            "angles_relative", "coupling_half", "coupling_sign", "reaction_torque_missing")


def inertia_mutations(W, model) -> list:
    """A body's inertia and mass distribution mistaken, per link and for all links at once."""
    links = tuple(model.links)
    inertia = _inertia_mutations(W, links)
    return _all_links(inertia, links, W) + inertia


def gravity_mutations(W, model) -> list:
    """Gravity and the heights of the links mistaken, then the other angle convention."""
    return _gravity_mutations(W, tuple(model.links), model.gravity) + _angle_convention(model, W)


def _inertia_mutations(W, links):
    out = []
    multi = not W.single
    for link in links:
        i, m, a, L = link.index, link.mass, link.com, link.length
        inertia = _symbols(link.inertia)
        tensor = not isinstance(link.inertia, sp.Symbol)
        I = link.inertia if not tensor else None
        k = W.coordinate_index(link.coordinate)
        if inertia:
            w = W.angular_rate(I)
            if I is not None:
                rot = (f"its rotation at the angular rate {w} adds {I}*{_square(w)}/2 to the "
                       "kinetic energy" if w else "its rotation adds to the kinetic energy")
                has = f"a moment of inertia {I} about its centre of mass, and {rot}, so {I}"
                title = (f"{W.link(i)} has no rotational inertia ({I} = 0, a point mass at its "
                         "centre of mass)")
            else:
                names = ", ".join(s.name for s in inertia)
                has = (f"an inertia tensor about its centre of mass ({names}), and its rotation "
                       "adds omega^T J omega / 2 to the kinetic energy, so these entries")
                title = f"{W.link(i)} has no rotational inertia (its inertia tensor is zero)"
            out.append(Mutation(
                f"no_inertia[{i}]", title,
                f"{W.Link(i)} is a compound body: besides its mass {m} it has {has} appear"
                f"{'s' if I is not None else ''} in {W.entries_with(inertia)}.",
                "inertia", subs={s: 0 for s in inertia}, combinable=W.single))
            # a link whose coordinate has a speed of its own (not a dependent coordinate of a
            # closed loop, where the reduced M has no row for it)
            if I is not None and k is not None and k < len(W.rate) and w and w != W.rate[k]:
                def diag(P, env, I=I.name, k=k):
                    M = P["M"].copy()
                    M[k, k] = M[k, k] + env[I]
                    return {"M": M}
                zero = {I: 0}
                out.append(Mutation(
                    f"inertia_diag_only[{i}]",
                    f"the rotational inertia {I} of {W.link(i)} multiplies {W.rate[k]}**2 alone "
                    f"(it appears only in M[{k}, {k}])",
                    f"The angular velocity of {W.link(i)} is {w} ({W.q[k]} is measured relative "
                    f"to the link before it), so its rotational energy is {I}*{_square(w)}/2 and "
                    f"{I} appears in {W.entries_with([I])}.",
                    "inertia", piece_subs={p: zero for p in _KINETIC}, transform=diag,
                    kinds=KINDS - {"potential_energy"}))
        if inertia and isinstance(a, sp.Symbol) and isinstance(L, sp.Symbol):
            subs = {s: 0 for s in inertia}
            subs[a] = L
            out.append(Mutation(
                f"point_mass[{i}]",
                f"{W.link(i)} is a point mass at its end ({a} = {L}, "
                f"{I if I is not None else 'inertia'} = 0)",
                f"In this model {W.link(i)} is a compound link: its centre of mass is at distance "
                f"{a} from joint {i} and it has a rotational inertia "
                f"{I if I is not None else ''} about it.".replace("  ", " "),
                "inertia", subs=subs, combinable=W.single))
            out.append(Mutation(
                f"com_midpoint[{i}]",
                f"the centre of mass of {W.link(i)} is taken at mid-length ({a} = {L}/2)",
                f"In this model the centre of mass of {W.link(i)} is at distance {a} from joint "
                f"{i}, not necessarily at its middle: keep the symbol {a}.", "inertia",
                subs={a: L / 2}, combinable=W.single))
            if I is not None:
                out.append(Mutation(
                    f"rod_about_end[{i}]",
                    f"{W.link(i)} is a uniform rod whose moment of inertia about its end, "
                    f"{m}*{L}**2/3, is used as its central inertia",
                    f"{m}*{L}**2/3 is a uniform rod's moment of inertia about its end; the "
                    "velocity of the centre of mass already brings the parallel-axis part, so "
                    f"the rotational term takes the central inertia ({I} in this model).",
                    "inertia", subs={a: L / 2, I: m * L ** 2 / 3}, combinable=W.single))
                out.append(Mutation(
                    f"uniform_rod[{i}]",
                    f"{W.link(i)} is a uniform slender rod ({a} = {L}/2, {I} = {m}*{L}**2/12)",
                    f"In this model {W.link(i)} is not uniform: its centre of mass is at {a} from "
                    f"the joint and its central moment of inertia is {I}; keep the symbols {a} and "
                    f"{I}.", "inertia", subs={a: L / 2, I: m * L ** 2 / 12}, combinable=W.single))
        if isinstance(a, sp.Symbol) and m is not None:
            Iname = I if I is not None else "the central inertia"
            zero = {a.name: sp.S.Zero}
            more = (f", and the coupling terms with the links above it through {a}"
                    if i > 1 and multi else "")
            out.append(Mutation(
                f"parallel_axis_missing[{i}]",
                f"the parallel-axis (Steiner) term {m}*{a}**2 of {W.link(i)} is missing",
                f"{Iname} is the moment of inertia about the centre of mass; {W.link(i)} turns "
                f"about joint {i}, at distance {a} from its centre of mass, so its kinetic energy "
                f"also carries {m}*{a}**2 times its angular rate squared (parallel-axis theorem: "
                f"about the joint the moment of inertia is {Iname} + {m}*{a}**2){more}.",
                "inertia", piece_subs={p: zero for p in _KINETIC},
                kinds=KINDS - {"potential_energy"}, combinable=W.single))
            if I is not None:
                out.append(Mutation(
                    f"parallel_axis_twice[{i}]",
                    f"the parallel-axis term {m}*{a}**2 of {W.link(i)} is counted twice",
                    f"{I} + {m}*{a}**2 is the moment of inertia about joint {i}; the velocity of "
                    f"the centre of mass already brings {m}*{a}**2 into the kinetic energy, so "
                    f"the rotational term takes the central inertia {I} alone.",
                    "inertia", subs={I: I + m * a ** 2}, kinds=KINDS - {"potential_energy"}))
    return out


def _all_links(single_mutations, links, W):
    """The classic "for every link" versions of the per-link inertia mistakes."""
    if W.single:
        return []
    out = []
    by_key = {m.key: m for m in single_mutations}
    words = {"no_inertia": "no link has rotational inertia (point masses at the centres of mass)",
             "point_mass": "every link is a point mass at its end",
             "uniform_rod": "every link is a uniform slender rod",
             "com_midpoint": "every centre of mass is taken at mid-length",
             "rod_about_end": "every link is a uniform rod whose moment of inertia about its end "
                              "is used as its central inertia",
             "inertia_diag_only": "each link's rotational inertia multiplies its own joint rate "
                                  "alone (only on the diagonal of M)"}
    for family_key, title in words.items():
        parts = [by_key[f"{family_key}[{link.index}]"] for link in links
                 if f"{family_key}[{link.index}]" in by_key]
        if len(parts) < 2 or (family_key != "inertia_diag_only" and len(parts) < len(links)):
            continue
        subs, piece_subs, transforms = {}, {}, []
        for p in parts:
            subs.update(p.subs)
            for piece, s in p.piece_subs.items():
                piece_subs[piece] = {**piece_subs.get(piece, {}), **s}
            if p.transform:
                transforms.append(p.transform)

        def transform(P, env, transforms=tuple(transforms)):
            over = {}
            for t in transforms:
                over.update(t(P.overlay(over), env))
            return over
        explanation = " ".join(p.explanation for p in parts[:1]) + \
            " The same holds for every link."
        out.append(Mutation(f"{family_key}_all", title, explanation, "inertia", subs=subs,
                            piece_subs=piece_subs, transform=transform if transforms else None,
                            kinds=parts[0].kinds, combinable=True))
    return out


def _gravity_mutations(W, links, g):
    if g is None:
        return []
    out = [
        Mutation("gravity_sign", "gravity acts the wrong way (the gravity terms have the "
                 "opposite sign)",
                 "Heights in V = m*g*h grow upwards, against gravity; with an angle measured from "
                 "the downward vertical a centre of mass at distance a below its joint is at "
                 "height -a*cos(theta), and on the left-hand side gravity gives +m*g*a*sin(theta) "
                 "(a term changes sign when it crosses the equals sign).",
                 "gravity", subs={g: -g}, combinable=True),
        Mutation("no_gravity", "there is no gravity",
                 f"The weight of every link acts: the gravity terms (those with {g}) belong in "
                 "the equations.", "gravity", subs={g: 0}),
    ]
    if not W.single:
        for link in links:
            if link.mass is None or not W.in_potential(link.mass):
                continue  # e.g. a horizontal arm: its weight does no work
            zero = {link.mass.name: sp.S.Zero}
            out.append(Mutation(
                f"weight_missing[{link.index}]", f"the weight of link {link.index} is missing",
                f"Link {link.index} has mass {link.mass}: its weight {link.mass}*{g} enters V and "
                "the gravity terms of every equation it affects.", "gravity",
                piece_subs={p: zero for p in _GRAVITY},
                kinds=KINDS - {"mass_matrix", "kinetic_energy"}))
    for link in links:
        a, L = link.com, link.length
        if isinstance(a, sp.Symbol) and isinstance(L, sp.Symbol) and W.in_potential(a):
            at_end = {a.name: L}
            out.append(Mutation(
                f"weight_at_end[{link.index}]",
                f"the weight of {W.link(link.index)} acts at its end ({L}) instead of at its "
                f"centre of mass ({a})", f"Gravity acts at the centre of mass: the height of "
                f"{W.link(link.index)}'s weight is measured to the point at {a} from its joint.",
                "gravity", piece_subs={p: at_end for p in _GRAVITY},
                kinds=KINDS - {"mass_matrix", "kinetic_energy"}))
    if not W.single:
        for link in links[:-1]:
            if not isinstance(link.length, sp.Symbol):
                continue
            L, i = link.length, link.index
            zero = {L.name: sp.S.Zero}
            if W.in_potential(L):
                out.append(Mutation(
                    f"height_misses_length[{i}]",
                    f"the heights of the links below joint {i + 1} miss the length {L} of link "
                    f"{i}",
                    f"Every height is measured from the fixed pivot, through each joint above: "
                    f"the centres of mass below joint {i + 1} hang {L} (along link {i}) lower "
                    f"than joint {i}, so {L} appears in their potential energy.", "gravity",
                    piece_subs={p: zero for p in _GRAVITY},
                    kinds=KINDS - {"mass_matrix", "kinetic_energy"}))
            if not W.in_mass_matrix(L):
                continue
            out.append(Mutation(
                f"velocity_misses_length[{i}]",
                f"the velocities of the links below joint {i + 1} miss the motion of that joint",
                f"Joint {i + 1} moves: its velocity, {L} times the angular rate of link {i}, adds "
                f"to the velocity of every centre of mass below it, so {L} appears in their "
                "kinetic energy (and in the coupling terms of M).", "kinematics",
                piece_subs={p: {L.name: sp.S.Zero} for p in _KINETIC},
                kinds=KINDS - {"potential_energy"}))
    return out


def _angle_convention(model, W):
    angles = model.options.get("angles") if isinstance(model.options, dict) else None
    if angles not in ("relative", "absolute") or model.builder is None or W.n < 2:
        return []
    if angles == "relative":
        title = ("the angles are absolute (each theta_i measured from the downward vertical) "
                 "instead of relative")
        text = (f"In this model {W.q[1]} is the angle of link 2 relative to link 1 (what the "
                f"encoder of joint 2 measures): the absolute angle of link 2 is "
                f"{W.q[0]} + {W.q[1]} and its angular velocity {W.rate[0]} + {W.rate[1]}.")
        other = "absolute"
    else:
        title = ("the angles are relative (joint angles, each link measured from the one before) "
                 "instead of absolute")
        text = (f"In this model every angle is measured from the downward vertical: "
                f"{W.q[1]} is the absolute angle of link 2, and link 2 turns at {W.rate[1]}, not "
                f"{W.rate[0]} + {W.rate[1]}.")
        other = "relative"
    n = W.n
    # relative = S^-1 absolute (theta_i = phi_i - phi_(i-1)); absolute = S relative
    P = [[(1.0 if j <= i else 0.0) if angles == "absolute" else
          (1.0 if j == i else -1.0 if j == i - 1 else 0.0) for j in range(n)] for i in range(n)]
    return [Mutation(f"angles_{other}", title, text, "angles", source={"angles": other},
                     combinable=True, coordinate_map=tuple(map(tuple, P)))]


