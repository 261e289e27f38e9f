"""Mistakes of any mechanism: trigonometry, small angles, Coriolis terms, the factor 1/2 of T,
signs, inputs, friction (found by ``Parameter.role``) and the order of the coordinates.
"""
from __future__ import annotations

import itertools

import sympy as sp

from .base import DYNAMIC, KINDS, Mutation, plain_name, trig_angles

__all__ = ["core_mutations"]


def core_mutations(W, model) -> list:
    """The core's own mistakes, in their order: the Coriolis terms, the energies, signs and loads
    (inputs, friction), trigonometry and small angles, the order of the coordinates."""
    return (_coriolis_mutations(W) + _energy_mutations(W)
            + _sign_and_load_mutations(W, model.eom, model)
            + _trig_mutations(W, trig_angles(model.eom)) + _order_mutations(W))


def _trig_mutations(W, angles):
    out = []
    quarter = sp.pi / 2
    groups = [([q], f"the terms of {q}") for q in angles]
    if len(angles) > 1:
        groups.append((list(angles), "the terms of every angle"))
    for qs, where in groups:
        for sign, tag in ((1, "+"), (-1, "-")):
            key = f"sin_cos[{','.join(qs)}]{tag}"
            out.append(Mutation(
                key, f"sin and cos are swapped in {where}",
                f"As if {', '.join(qs)} were measured a quarter turn away from the model's zero "
                "direction (e.g. from the horizontal instead of the downward vertical): check "
                "which of sin and cos gives each coordinate of the points of the link (for an "
                "angle from the downward vertical, x = a*sin(theta), y = -a*cos(theta)).",
                "trig", subs={q: sp.Symbol(q) + sign * quarter for q in qs},
                combinable=(len(qs) == len(angles))))
    if angles:
        out.append(Mutation(
            "small_angle_gravity", "the small-angle approximation sin(x) ~ x is used in the "
                                   "gravity terms",
            "sin(theta) ~ theta (and cos(theta) ~ 1 - theta**2/2) holds only for small swings; "
            "the equations of motion must hold over a full turn, so keep sin and cos.",
            "small_angle", transform=lambda P, env: {"G": P["Glin"], "V": P["V2"]},
            kinds=KINDS - {"mass_matrix", "kinetic_energy", "linearization"}, combinable=True))
        zero = {q: sp.S.Zero for q in angles}
        if W.n > 1:
            def frozen(P, env):
                z = 0 * P["Cor"]
                return {"Cor": z, "Cen": z}
            out.append(Mutation(
                "small_angle_mass_matrix", "the mass matrix is taken at q = 0 (cos(x) ~ 1 in M, "
                                           "so no velocity terms either)",
                "M depends on the configuration (through the cos of the joint angles): keep it, "
                "and the Coriolis and centrifugal terms that come from its variation.",
                "small_angle", piece_subs={"M": zero}, transform=frozen,
                kinds=KINDS - {"potential_energy", "linearization"}))

        def small_all(P, env):
            z = 0 * P["Cor"]
            return {"Cor": z, "Cen": z, "G": P["Glin"], "V": P["V2"]}
        out.append(Mutation(
            "small_angle_all", "the small-angle approximation is used everywhere (sin(x) ~ x, "
                               "cos(x) ~ 1, products of small quantities dropped)",
            "That gives the linearization about q = 0, not the equations of motion, which must "
            "hold for any angle: keep sin and cos, and the velocity terms.",
            "small_angle", piece_subs={"M": zero}, transform=small_all,
            kinds=KINDS - {"linearization"}))
    return out


def _coriolis_mutations(W):
    if W.n < 2:
        return []
    a, b = W.rate[0], W.rate[1]
    dyn = DYNAMIC - {"linearization"} | {"coriolis"}
    zero = lambda P: 0 * P["Cor"]  # noqa: E731
    return [
        Mutation("coriolis_missing", "the Coriolis and centrifugal terms (products of the rates) "
                                     "are missing",
                 "When M depends on the configuration, Lagrange's equations give velocity terms "
                 "besides M q'': d/dt(dT/dq') and dT/dq produce products of the rates such as "
                 f"{b}**2 and {a}*{b}.", "coriolis",
                 transform=lambda P, env: {"Cor": zero(P), "Cen": zero(P)}, kinds=dyn,
                 combinable=True),
        Mutation("centrifugal_missing", f"the centrifugal terms (squares of single rates, e.g. "
                                        f"{b}**2) are missing",
                 "d/dt(dT/dq') and dT/dq produce squares of single rates as well as products of "
                 "two different ones; keep both.", "coriolis",
                 transform=lambda P, env: {"Cor": P["Cor"] - P["Cen"], "Cen": zero(P)},
                 kinds=dyn),
        Mutation("coriolis_cross_missing", f"the Coriolis terms (products of two different rates, "
                                           f"e.g. {a}*{b}) are missing",
                 "d/dt(dT/dq') and dT/dq produce products of two different rates as well as "
                 "squares; keep both.", "coriolis",
                 transform=lambda P, env: {"Cor": P["Cen"]}, kinds=dyn),
        Mutation("coriolis_cross_half", f"the Coriolis terms are half their size (the factor 2 of "
                                        f"2*{a}*{b} is missing)",
                 f"Differentiating the coupling term of T in time gives the product {a}*{b} "
                 "twice; the Coriolis terms keep the factor 2.", "coriolis",
                 transform=lambda P, env: {"Cor": P["Cen"] + (P["Cor"] - P["Cen"]) / 2},
                 kinds=dyn),
        Mutation("coriolis_sign", "the Coriolis and centrifugal terms have the wrong sign",
                 "-C(q, q') q' is on the right-hand side: check the signs of d/dt(dT/dq') and "
                 "of -dT/dq.", "coriolis",
                 transform=lambda P, env: {"Cor": -P["Cor"], "Cen": -P["Cen"]}, kinds=dyn),
    ]


def _energy_mutations(W):
    out = [Mutation("kinetic_half", "the factor 1/2 of the kinetic energy is missing "
                                    "(T = m*v**2 instead of m*v**2/2)",
                    "T = m*v**2/2 + I*omega**2/2: without the 1/2 the mass matrix and the "
                    "velocity terms double.", "scale",
                    transform=lambda P, env: {"M": 2 * P["M"], "Cor": 2 * P["Cor"],
                                              "Cen": 2 * P["Cen"]},
                    kinds=KINDS - {"potential_energy"}, combinable=True)]
    if W.n > 1:
        def half_diag(P, env):
            M = P["M"].copy()
            for k in range(W.n):
                M[k, k] = M[k, k] / 2
            return {"M": M}
        out.append(Mutation(
            "diagonal_from_T", "the diagonal entries of M are read off T as the coefficients of "
                               "the squared rates (half their value)",
            f"T = q'^T M q' / 2, so the coefficient of {W.rate[0]}**2 in T is M[0, 0]/2: "
            "M[i, i] is twice that coefficient (equivalently, M = the Hessian of T with respect "
            "to the rates).", "scale", transform=half_diag, kinds=frozenset({"mass_matrix"})))

        def mean_part(P):
            return P["Mc"]

        def coupling(scale):
            def transform(P, env):
                Mc = mean_part(P)
                return {"M": Mc + scale * (P["M"] - Mc), "Cor": scale * P["Cor"],
                        "Cen": scale * P["Cen"]}
            return transform
        out.append(Mutation(
            "coupling_half", "the coupling terms (those that depend on the joint angles) are "
                             "half their size",
            "Expanding |v_joint + v_rel|**2 gives the cross term 2*(v_joint . v_rel): keep its "
            "factor 2.", "coupling", transform=coupling(0.5), kinds=KINDS - {"potential_energy"}))
        out.append(Mutation(
            "coupling_sign", "the coupling terms (those that depend on the joint angles) have the "
                             "wrong sign",
            "Check the sign of the cross term 2*(v_joint . v_rel) in |v|**2, e.g. "
            "cos(a - b) = cos(a)*cos(b) + sin(a)*sin(b).", "coupling",
            transform=coupling(-1.0), kinds=KINDS - {"potential_energy"}))

        def offdiag(P, env):
            M = -P["M"]
            for k in range(W.n):
                M[k, k] = -M[k, k]
            return {"M": M}
        out.append(Mutation(
            "offdiag_sign", "the off-diagonal entries of M have the wrong sign",
            "M is the Hessian of T with respect to the rates: the coefficient of "
            f"{W.rate[0]}*{W.rate[1]} in T is M[0, 1], with its sign.", "coupling",
            transform=offdiag, kinds=frozenset({"mass_matrix"})))
    return out


def _sign_and_load_mutations(W, eom, model):
    out = [Mutation("forcing_negated", "the forcing has the opposite sign (you gave the "
                                       "left-hand-side terms C q' + G)",
                    "The forcing is what stands on the right of M q'' = forcing: every term "
                    "changes sign when it crosses the equals sign.", "sign",
                    transform=lambda P, env: {k: -P[k] for k in ("Cor", "Cen", "G", "Fr", "Act")},
                    kinds=DYNAMIC - {"linearization"}, combinable=True)]
    inputs = [plain_name(r) for r in eom.inputs]
    if inputs:
        names = ", ".join(inputs)
        out += [Mutation("inputs_missing", f"the inputs ({names}) are missing",
                         f"The actuator inputs {names} do work on the system: their generalized "
                         "forces B r belong on the right-hand side.", "inputs",
                         transform=lambda P, env: {"Act": 0 * P["Act"]}, kinds=DYNAMIC,
                         combinable=True),
                Mutation("input_sign", f"the inputs ({names}) have the wrong sign",
                         "A torque that drives a joint forward appears with + on the right-hand "
                         "side (in the forcing).", "inputs",
                         transform=lambda P, env: {"Act": -P["Act"]}, kinds=DYNAMIC)]
    B = eom.actuation if inputs else None
    coupled = B is not None and B.shape == (W.n, W.n) and any(
        B[i, j] != 0 for i in range(W.n) for j in range(W.n) if i != j)
    if coupled:  # e.g. joint torques with absolute angles: tau2 also acts on link 1
        def own_joint(P, env):
            cols = P["ActCols"]
            return {"Act": sum((_only_row(cols[:, j], j) for j in range(W.n)), 0 * P["Act"])}
        out.append(Mutation(
            "reaction_torque_missing", "each input acts only in the equation of its own "
                                       "coordinate (the reaction on the link before is missing)",
            "A joint torque acts between two links: on the link it drives and, with the opposite "
            "sign, on the link before it; with absolute angles it appears in both equations.",
            "inputs", transform=own_joint, kinds=DYNAMIC))

    def divided(P, env):
        import numpy as np
        M = np.moveaxis(P["M"], -1, 0)
        return {k: np.linalg.solve(M, np.moveaxis(P[k], -1, 0)[..., None])[..., 0].T
                for k in ("Cor", "Cen", "G", "Fr", "Act")}
    out.append(Mutation(
        "forcing_is_acceleration", "the forcing is divided by the mass matrix (you gave the "
                                   "accelerations q'' = M^-1 forcing)",
        "The forcing is the right-hand side of M q'' = forcing, before dividing by M.", "sign",
        transform=divided, kinds=frozenset({"forcing"})))
    out.append(Mutation(
        "lagrange_sign", "the sign of dL/dq is wrong in Lagrange's equation (d/dt(dL/dq') + "
                         "dL/dq instead of d/dt(dL/dq') - dL/dq)",
        "Lagrange's equation is d/dt(dL/dq') - dL/dq = Q: with L = T - V, the term -dL/dq "
        "gives +dV/dq (the gravity terms) and -dT/dq (part of the velocity terms); with the "
        "wrong sign both change sign, although T and V are right.", "lagrange",
        transform=_lagrange_sign, kinds=frozenset({"forcing", "equations"})))
    roles = getattr(model, "parameters_with_role", None)
    friction = roles("friction") if roles is not None else []
    if friction and inputs:
        out.append(Mutation(
            "generalized_force_sign", f"the generalized forces Q (the inputs {names} and the "
                                      "friction) have the wrong sign (Q moved to the left-hand "
                                      "side of d/dt(dL/dq') - dL/dq = Q without changing its sign)",
            "Q, the work of the inputs and of the friction per unit of each coordinate, stands "
            "on the right of d/dt(dL/dq') - dL/dq = Q: moved to the left it changes sign.",
            "inputs", transform=lambda P, env: {"Act": -P["Act"], "Fr": -P["Fr"]},
            kinds=DYNAMIC))
    if friction:
        out += [Mutation("friction_missing", "the friction terms are missing",
                         "Viscous friction at a joint gives -b times the joint's relative rate on "
                         "the right-hand side.", "friction",
                         transform=lambda P, env: {"Fr": 0 * P["Fr"]}, kinds=DYNAMIC,
                         combinable=True),
                Mutation("friction_sign", "the friction terms have the wrong sign (friction "
                                          "feeds energy in)",
                         "Friction opposes the motion: -b times the joint rate in the forcing.",
                         "friction", transform=lambda P, env: {"Fr": -P["Fr"]}, kinds=DYNAMIC)]
    return out


def _kinetic_gradient(P):
    """``dT/dq_k = q'^T (dM/dq_k) q' / 2`` at the points of ``P["M"]`` (complex steps on M), and
    its part in the squares of single rates: two arrays (n, N). Only for a model whose
    coordinates all have speeds of their own (no closed loop)."""
    import numpy as np
    ref = P.ref
    if len(ref.q) != ref.n or not ref.quadratic:
        raise ValueError("dT/dq of a reduced or non-quadratic kinetic energy")
    env = P.env_for("M")
    base = {k: np.asarray(v, dtype=complex) for k, v in env.items()}
    rates = np.array([np.real(base[r]) for r in ref.rates])
    full, squares = [], []
    for q in ref.q:
        dM = np.imag(ref.M({**base, q: base[q] + 1e-20j})) / 1e-20
        full.append(0.5 * np.einsum("in,ijn,jn->n", rates, dM, rates))
        squares.append(0.5 * np.einsum("in,iin,in->n", rates, dM, rates))
    return np.array(full), np.array(squares)


def _lagrange_sign(P, env):
    """d/dt(dL/dq') + dL/dq: -C q' = dT/dq - M' q' becomes -(dT/dq + M' q'), G changes sign."""
    dT, dT_squares = _kinetic_gradient(P)
    return {"Cor": P["Cor"] - 2 * dT, "Cen": P["Cen"] - 2 * dT_squares, "G": -P["G"]}


def _only_row(column, j):
    out = 0 * column
    out[j] = column[j]
    return out


def _order_mutations(W):
    n = W.n
    if n < 2 or n > 4:
        return []
    perms = [p for p in itertools.permutations(range(n)) if list(p) != list(range(n))]
    if n == 4:
        perms = [p for p in perms if p == (3, 2, 1, 0) or
                 sum(a != b for a, b in zip(p, range(n), strict=False)) == 2]
    out = []
    for p in perms:
        order = ", ".join(W.q[k] for k in p)
        idx = list(p)

        def both(P, env, idx=idx):
            return {"M": P["M"][idx][:, idx], "Cor": P["Cor"][idx], "Cen": P["Cen"][idx],
                    "G": P["G"][idx], "Fr": P["Fr"][idx], "Act": P["Act"][idx]}

        def rows(P, env, idx=idx):
            return {"M": P["M"][idx]}
        model_order = ", ".join(W.q)
        out.append(Mutation(f"order[{','.join(map(str, p))}]",
                            f"the coordinates are in the order ({order})",
                            f"Order the rows (and the columns of M) as the model's coordinates "
                            f"q = ({model_order}).", "order", transform=both,
                            kinds=frozenset({"mass_matrix", "forcing"})))
        out.append(Mutation(f"row_order[{','.join(map(str, p))}]",
                            f"the rows of M are in the order ({order}) but the columns are not",
                            f"Row i of M belongs to the equation of {W.q[0]}, ... in the order of "
                            f"q = ({model_order}); the columns follow the accelerations in the "
                            "same order.", "order", transform=rows,
                            kinds=frozenset({"mass_matrix"})))
    return out


