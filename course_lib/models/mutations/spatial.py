"""Mistakes of spatial mechanisms: bodies that turn about more than one axis (full inertia tensors).

Generated from ``model.links`` whose inertia is a 3 x 3 matrix of parameters (the central
tensor in the link's own frame, as :func:`course_lib.furuta_pendulum` declares it) and from the
parameter roles, for the models whose ``Model.topology`` names ``"spatial"``:

* ``products_of_inertia_missing[i]``: the off-diagonal entries of link i's tensor dropped;
* ``inertia_scalar[i]``: the planar intuition, link i's tensor reduced to the one moment about
  its joint axis (the rotation it makes with the links before it is ignored, so the ``sin^2``
  and ``cos^2`` terms of the other moments and the products vanish);
* ``inertia_axes_swapped[i,ab]``: two principal moments of link i exchanged, a moment put about
  the wrong axis of the link's frame (``J2xx`` about ``B.z``);
* ``sin2_cos2_swapped[i]``: the two moments that the rotation of the links before it projects on
  with ``sin`` and ``cos`` of its joint angle exchanged, with the two products that go with them:
  the angular velocity resolved in the link's frame with ``sin`` and ``cos`` swapped;
* ``back_emf_missing``: a DC motor treated as a pure torque source (back-emf constant 0).

Each mistake is a substitution of parameters, so it holds for every check kind (the mass matrix,
the forcing, the energies and the linearization at any equilibrium) and its pole can be computed
like the model's. Which moments go with ``sin`` and which with ``cos`` is read off the mass
matrix (the entries that vary with the joint angle), not written per model.
"""
from __future__ import annotations

import re

import sympy as sp

from .base import Mutation

__all__: list = []

#: Every family the spatial provider contributes (PROVIDERS["spatial"])
FAMILIES = ("products_of_inertia_missing", "inertia_scalar", "inertia_axes_swapped",
            "sin2_cos2_swapped", "back_emf_missing", "inertia_moment_missing",
            "rotor_inertia_missing")

_AXES = "xyz"


def _axis_names(model, J):
    """Name of each axis of a link frame ("B.x"), from the descriptions of the diagonal moments."""
    described = {p.symbol: p.description for p in model.parameters}
    out = []
    for k in range(3):
        found = re.search(r"\b([A-Za-z]\w*\.[xyz]) axis", described.get(J[k, k], "") or "")
        out.append(found.group(1) if found else f"its {_AXES[k]} axis")
    return out


def _tensor(link):
    J = link.inertia
    if not isinstance(J, sp.MatrixBase) or J.shape != (3, 3):
        return None
    if not all(isinstance(J[r, c], sp.Symbol) for r in range(3) for c in range(3)):
        return None
    return J


def _joint_axis(W, J, link):
    """The index of the link-frame axis the joint turns about: the moment the link's own rate
    squared multiplies in M (``J2xx`` in ``M[1, 1]``), or None."""
    k = W.coordinate_index(link.coordinate)
    if k is None or k >= W.n:
        return None
    own = W._M[k, k]
    on = [a for a in range(3) if own.has(J[a, a])]
    return on[0] if len(on) == 1 else None


def _projected_pair(W, J, axis, angle):
    """The two other axes, ordered (the one with sin^2, the one with cos^2), when the mass matrix
    carries both with the square of the sin and cos of the link's joint angle; else None."""
    others = [a for a in range(3) if a != axis]
    q = sp.Symbol(angle)
    from ...symbols import to_plain
    entry = None
    for e in W._M:
        e = to_plain(e)
        if e.has(J[others[0], others[0]]) and e.has(J[others[1], others[1]]):
            entry = sp.expand(e)
            break
    if entry is None:
        return None
    s2 = [a for a in others if entry.coeff(J[a, a]).equals(sp.sin(q) ** 2)]
    c2 = [a for a in others if entry.coeff(J[a, a]).equals(sp.cos(q) ** 2)]
    if len(s2) == 1 and len(c2) == 1:
        return s2[0], c2[0]
    return None


def _products(W, J):
    return sorted({J[r, c] for r in range(3) for c in range(3) if r != c
                   if W.in_mass_matrix(J[r, c])}, key=lambda s: s.name)


def _link_mutations(W, model, link):
    J = _tensor(link)
    if J is None:
        return []
    i = link.index
    names = _axis_names(model, J)
    out = []
    products = _products(W, J)
    if products:
        listed = ", ".join(s.name for s in products)
        out.append(Mutation(
            f"products_of_inertia_missing[{i}]",
            f"the products of inertia of {W.link(i)} ({listed}) are missing",
            f"The inertia tensor of {W.link(i)} is full: unless the link's frame is along its "
            f"principal axes, its off-diagonal entries {listed} couple the rotations about "
            f"different axes (gyroscopic terms) and appear in {W.entries_with(products)}.",
            "inertia", subs={s: 0 for s in products}))
    axis = _joint_axis(W, J, link)
    moments = [J[a, a] for a in range(3)]
    if axis is not None:
        rest = [s for s in J.free_symbols if s != J[axis, axis] and W.in_mass_matrix(s)]
        if rest:
            rate = W.rate[W.coordinate_index(link.coordinate)]
            out.append(Mutation(
                f"inertia_scalar[{i}]",
                f"the inertia of {W.link(i)} is the single moment {J[axis, axis]} about its joint "
                f"axis {names[axis]} (the planar model: its other moments and products are "
                "missing)",
                f"{W.Link(i)} does not only turn at {rate} about {names[axis]}: it is carried "
                "round by the links before it, so its angular velocity has components on the "
                "other axes of its frame, and its rotational energy omega^T J omega / 2 brings "
                f"in {', '.join(sorted(s.name for s in rest))} (in "
                f"{W.entries_with(rest)}), with the sin^2 and cos^2 of its joint angle.",
                "inertia_tensor", subs={s: 0 for s in rest}))
    pair = None
    if axis is not None and link.coordinate is not None:
        pair = _projected_pair(W, J, axis, W.q[W.coordinate_index(link.coordinate)])
    if pair is not None:
        s_ax, c_ax = pair
        angle = W.q[W.coordinate_index(link.coordinate)]
        subs = {J[s_ax, s_ax]: J[c_ax, c_ax], J[c_ax, c_ax]: J[s_ax, s_ax],
                J[axis, s_ax]: J[axis, c_ax], J[axis, c_ax]: J[axis, s_ax]}
        out.append(Mutation(
            f"sin2_cos2_swapped[{i}]",
            f"the sin({angle})**2 and cos({angle})**2 terms of {W.link(i)}'s inertia are "
            f"swapped ({J[s_ax, s_ax]} with cos**2, {J[c_ax, c_ax]} with sin**2)",
            f"Resolve the angular velocity of the links before {W.link(i)} in its own frame: "
            f"at {angle} = 0 it lies along {names[c_ax]}, so the moment {J[c_ax, c_ax]} goes "
            f"with cos({angle})**2 and {J[s_ax, s_ax]} with sin({angle})**2 (and the products "
            f"{J[axis, c_ax]} with cos, {J[axis, s_ax]} with sin).",
            "inertia_tensor", subs=subs))
    in_M = [s for s in sorted(J.free_symbols, key=lambda s: s.name) if W.in_mass_matrix(s)]
    for a in range(3):
        if not W.in_mass_matrix(moments[a]) or in_M == [moments[a]]:
            continue  # the link's only inertia in M: that is no_inertia[i]
        out.append(Mutation(
            f"inertia_moment_missing[{i},{_AXES[a] * 2}]",
            f"the moment of inertia {moments[a]} of {W.link(i)} about {names[a]} is missing "
            f"({moments[a]} = 0)",
            f"{W.Link(i)}'s angular velocity has a component about {names[a]}, so its rotational "
            f"energy omega^T J omega / 2 includes {moments[a]} times that component squared, "
            f"over 2 ({moments[a]} appears in {W.entries_with([moments[a]])}).",
            "inertia_tensor", subs={moments[a]: 0}))
    for a, b in ((0, 1), (0, 2), (1, 2)):
        if not (W.in_mass_matrix(moments[a]) or W.in_mass_matrix(moments[b])):
            continue
        if pair is not None and {a, b} == set(pair):
            continue  # that swap is sin2_cos2_swapped, told in those terms
        out.append(Mutation(
            f"inertia_axes_swapped[{i},{_AXES[a]}{_AXES[b]}]",
            f"the moments of inertia {moments[a]} and {moments[b]} of {W.link(i)} are swapped "
            f"({moments[a]} about {names[b]}, {moments[b]} about {names[a]})",
            f"{moments[a]} is the moment of {W.link(i)} about {names[a]} and {moments[b]} about "
            f"{names[b]}, both through its centre of mass: check which axis of the link's frame "
            "each rotation is about (for a rod, the small moment is the one about its own "
            "length).", "inertia_tensor", subs={moments[a]: moments[b], moments[b]: moments[a]}))
    return out


def _motor_mutations(W, model):
    roles = getattr(model, "parameters_with_role", None)
    motor = roles("motor") if roles is not None else []
    out = []
    for par in motor:
        if "inertia" in (par.description or "") and W.in_mass_matrix(par.symbol):
            out.append(Mutation(
                "rotor_inertia_missing", f"the inertia {par.symbol} of the motor's rotor is "
                                         f"missing ({par.symbol} = 0)",
                f"The rotor turns with the arm, so its kinetic energy ({par.symbol} times the "
                f"square of its rate, over 2) is part of T: {par.symbol} ({par.description}) "
                f"appears in {W.entries_with([par.symbol])}.", "motor", subs={par.symbol: 0}))
        if "back-emf" in (par.description or ""):
            out.append(Mutation(
                "back_emf_missing", f"the motor's back-emf is missing ({par.symbol} = 0: the "
                                    "motor as a pure torque source)",
                "A turning motor generates the voltage k_m times its speed against the supply, so "
                "the current, and the torque, fall as the arm speeds up: the back-emf acts as "
                "viscous damping on the arm (k_t k_m / R_m) and belongs in the forcing.",
                "motor", subs={par.symbol: 0}, combinable=True))
    return out


def spatial_mutations(W, model) -> list:
    """The spatial provider's mistakes for ``model`` (see the module docstring).

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib.models.mutations import catalogue
    >>> found = {m.key: m for m in catalogue(cl.furuta_pendulum())}
    >>> print(found["sin2_cos2_swapped[2]"].title)  # doctest: +NORMALIZE_WHITESPACE
    the sin(theta2)**2 and cos(theta2)**2 terms of link 2's inertia are swapped (J2yy with
    cos**2, J2zz with sin**2)
    >>> sorted(k for k in found if k.startswith("inertia_axes_swapped"))
    ['inertia_axes_swapped[1,xz]', 'inertia_axes_swapped[1,yz]', 'inertia_axes_swapped[2,xy]', 'inertia_axes_swapped[2,xz]']
    """
    out = []
    for link in model.links:
        out += _link_mutations(W, model, link)
    return out + _motor_mutations(W, model)
