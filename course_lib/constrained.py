"""Constrained equations of motion: dependent speeds eliminated, and the multiplier form.

A mechanism with a closed loop or a rolling contact is described, the standard
:mod:`sympy.physics.mechanics` way, with more coordinates and speeds than it has degrees of
freedom, and with constraints that fix the dependent ones:

* holonomic (configuration) constraints ``phi(q) = 0``, one per dependent coordinate;
* velocity constraints ``J(q, t) u + b(q, t) = 0``, one per dependent speed: the time
  derivative of ``phi`` and the nonholonomic constraints (a rolling contact).

This module turns such a description into the two explicit forms that :class:`~course_lib.eom.EOM`
holds (see :mod:`course_lib.eom`):

* the *reduced* form in the independent speeds, ``M_r u_ind' = forcing_r``, obtained with the
  dependent speeds ``u_dep = A_rs u_ind + B_rs`` and their accelerations eliminated;
* the *augmented* form :class:`AugmentedEOM`, ``M u' = forcing + J^T lambda``: the equations of
  the mechanism with its constraints cut, plus the constraint forces.

The elimination is SymPy's own (``KanesMethod`` with ``u_dependent``) carried one step further:
SymPy returns the reduced dynamic rows over *all* accelerations stacked on the differentiated
constraints; here the constraint rows are solved for ``u_dep'`` (an ``m x m`` linear solve, ``m``
the number of constraints) and substituted, which gives the symmetric positive definite ``M_r``.
The augmented form is formed by a second ``KanesMethod`` in which every speed is independent,
because SymPy offers no public route from the reduced equations back to the uncut ones. Lagrange's
equations with multipliers (:func:`course_lib.eom.lagrange` with ``constraints=``) take the other
route: the augmented form is written by hand and reduced here with the null-space basis
``N = [I; A_rs]``: ``M_r = N^T M N``.

What this module does not do: integrate the constrained equations (:mod:`course_lib.statespace`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

from .symbols import t, time_functions, to_plain

__all__ = ["AugmentedEOM", "multipliers", "EOMError", "is_constrained"]

# A velocity-constraint Jacobian this badly conditioned at random states is structurally singular.
_SINGULAR = 1e-10
# Dependent blocks up to this size are solved by Cramer's rule (see solve_block).
_ADJUGATE_MAX = 3


def multipliers(m: int) -> sp.Matrix:
    """The Lagrange multipliers ``lambda1(t), ..., lambdam(t)`` as a column."""
    return sp.Matrix(me.dynamicsymbols(f"lambda1:{m + 1}")) if m else sp.zeros(0, 1)


@dataclass(frozen=True, eq=False)
class AugmentedEOM:
    """The multiplier form ``M u' = forcing + J^T lambda`` with ``J u + b = 0``.

    Attributes
    ----------
    mass_matrix : sympy.Matrix, shape (n_u, n_u)
        Mass matrix of *all* speeds with the constraints cut (symmetric positive definite).
    forcing : sympy.Matrix, shape (n_u, 1)
        Everything but ``M u'`` and the constraint forces.
    q : sympy.Matrix, shape (n_q, 1)
        All coordinates, independent first.
    u : sympy.Matrix, shape (n_u, 1)
        All speeds, independent first (``q'`` when the kinematics are ``q' = u``).
    qdot : sympy.Matrix, shape (n_q, 1)
        ``q'`` in terms of ``q`` and all speeds.
    jacobian : sympy.Matrix, shape (m, n_u)
        The constraint Jacobian ``J``: velocity constraints ``J u + b = 0``.
    bias : sympy.Matrix, shape (m, 1)
        ``b`` (zero for a constraint that does not depend on time explicitly).
    multipliers : sympy.Matrix, shape (m, 1)
        ``lambda1(t), ...``: generalized constraint forces.
    holonomic : sympy.Matrix, shape (m_h, 1)
        ``phi(q) = 0``; their derivatives are the first ``m_h`` velocity constraints.
    nonholonomic : sympy.Matrix, shape (m - m_h, 1)
        The remaining velocity constraints (rolling contacts).
    inputs : sympy.Matrix
        Actuator inputs.

    Examples
    --------
    >>> import sympy as sp
    >>> import course_lib as cl
    >>> x, y, xd, yd = sp.symbols("x y x_dot y_dot")
    >>> m, g = sp.symbols("m g")
    >>> bead = cl.lagrange(m * (xd**2 + yd**2) / 2, m * g * y, ["x", "y"],
    ...                    constraints=[y - x**2 / 2])
    >>> aug = bead.augmented
    >>> aug.jacobian, aug.multipliers.T
    (Matrix([[-x(t), 1]]), Matrix([[lambda1(t)]]))
    >>> cl.to_plain(aug.equations.T)
    Matrix([[lambda1*x + m*x_ddot, g*m - lambda1 + m*y_ddot]])
    """

    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    q: sp.Matrix
    u: sp.Matrix
    qdot: sp.Matrix
    jacobian: sp.Matrix
    bias: sp.Matrix
    multipliers: sp.Matrix
    holonomic: sp.Matrix
    nonholonomic: sp.Matrix
    inputs: sp.Matrix

    @property
    def udot(self) -> sp.Matrix:
        return self.u.diff(t)

    @property
    def equations(self) -> sp.Matrix:
        """Residual ``M u' - forcing - J^T lambda`` (zero along the motion)."""
        return self.mass_matrix * self.udot - self.forcing - self.jacobian.T * self.multipliers

    @property
    def velocity_constraints(self) -> sp.Matrix:
        """``J u + b`` (zero along the motion)."""
        return self.jacobian * self.u + self.bias

    def subs(self, values) -> "AugmentedEOM":
        """The same form with some symbols replaced."""
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("mass_matrix", "forcing", "qdot", "jacobian", "bias", "holonomic",
                  "nonholonomic"):
            fields[k] = fields[k].subs(values)
        return AugmentedEOM(**fields)

    def xreplace(self, mapping) -> "AugmentedEOM":
        fields = {k: getattr(self, k).xreplace(mapping) for k in self.__dataclass_fields__}
        return AugmentedEOM(**fields)

    def __repr__(self):
        return (f"<AugmentedEOM: {len(self.u)} speeds, {len(self.multipliers)} multipliers "
                f"{[str(to_plain(x)) for x in self.multipliers]}>")


# --- helpers ---------------------------------------------------------------------------------------
class EOMError(ValueError):
    """Equations that cannot be formed or split as asked (defined here, below :mod:`eom`, which
    hands it on as ``course_lib.eom.EOMError``: the constrained forms raise it too)."""


def is_constrained(system) -> bool:
    """Whether a SymPy ``System`` has dependent coordinates or speeds or any constraint."""
    return bool(len(system.q_dep) or len(system.u_dep) or len(system.holonomic_constraints)
                or len(system.nonholonomic_constraints) or len(system.velocity_constraints))


def _error(message):
    return EOMError(message)


def _names(items):
    return ", ".join(str(to_plain(x)) for x in items)


def _at_random(matrix, seed):
    """``matrix`` as floats at random values of every coordinate, rate, parameter and t."""
    rng = np.random.default_rng(seed)
    matrix = sp.Matrix(matrix)
    mapping = {d: rng.uniform(-1.0, 1.0) for d in matrix.atoms(sp.Derivative)}
    mapping.update({f: rng.uniform(-np.pi, np.pi) for f in time_functions(matrix)})
    mapping.update({s: rng.uniform(0.5, 1.5) for s in matrix.free_symbols if s != t})
    mapping[t] = 0.37
    return np.array(matrix.xreplace(mapping).evalf(), dtype=float)


def _structurally_singular(matrix) -> bool:
    for seed in range(3):
        try:
            s = np.linalg.svd(_at_random(matrix, seed), compute_uv=False)
        except (TypeError, ValueError):    # not numeric: leave it to the caller's checks
            return False
        if s.size and s[-1] > _SINGULAR * s[0]:
            return False
    return True


def kdes_are_identity(kdes, q, u) -> bool:
    """``q' = u``, written either way round (joints write u - q', by hand one writes q' - u)."""
    return len(q) == len(u) == len(kdes) and all(
        sp.expand(k - (qi.diff(t) - ui)) == 0 or sp.expand(k + (qi.diff(t) - ui)) == 0
        for k, qi, ui in zip(kdes, q, u, strict=True))


def rates_map(q, u) -> dict:
    """``{u': q'', u: q'}``: speeds written as coordinate rates."""
    to_q = {}
    for qi, ui in zip(q, u, strict=True):
        to_q[ui.diff(t)] = qi.diff(t, 2)
        to_q[ui] = qi.diff(t)
    return to_q


def split_velocity_constraints(vel, u):
    """``(J, b)`` with ``vel = J u + b``; refuses constraints that are not linear in ``u``."""
    vel = sp.Matrix(vel)
    J = vel.jacobian(u)
    if any(J.has(x) for x in u):
        raise _error("the velocity constraints are not linear in the speeds "
                     f"({_names(u)}); constraints must read J(q, t) u + b(q, t) = 0.")
    b = (vel - J * sp.Matrix(u)).applyfunc(sp.expand)
    return J, b


def solve_dependent(J, b, p, u_dep):
    """``A_rs, B_rs`` with ``u_dep = A_rs u_ind + B_rs`` from ``J u + b = 0`` (``p`` independent)."""
    J_dep = J[:, p:]
    if _structurally_singular(J_dep):
        raise _error(f"the velocity constraints cannot be solved for the dependent speeds "
                     f"{_names(u_dep)}: their Jacobian is singular at every configuration tried. "
                     "Declare other speeds as dependent (those whose joints close the loop or "
                     "whose motion the contact fixes).")
    sol = solve_block(J_dep, J[:, :p].row_join(b))
    return -sol[:, :p], -sol[:, p:]


def solve_block(A, B):
    """``A^-1 B`` for the dependent block ``A`` of the constraints, finite wherever ``A`` is regular.

    SymPy's ``LUsolve`` pivots on the first entry that is not *symbolically* zero: for the
    four-bar that is ``L2 sin(theta2)``, so its solution divides by ``sin(theta2)`` and is NaN at
    ``theta2 = 0``, a regular configuration. Up to :data:`_ADJUGATE_MAX` constraints the solution
    is written as ``adj(A) B / det(A)`` instead (Cramer's rule), whose only denominator is the
    determinant; larger blocks keep ``LUsolve`` (the adjugate's cofactors grow too fast).
    """
    A, B = sp.Matrix(A), sp.Matrix(B)
    if A.rows > _ADJUGATE_MAX:
        return A.LUsolve(B)
    if A.rows == 1:
        return B / A[0, 0]
    det = A.det(method="berkowitz")
    return (A.adjugate() * B) / det


def _loads(system):
    loads = tuple(system.loads) + tuple(load for act in system.actuators
                                        for load in act.to_loads())
    return list(loads) if loads else None


# --- from a SymPy System ----------------------------------------------------------------------------
def check_counts(system, method):
    """Refuse what the elimination cannot handle, each with its fix."""
    q_dep, u_dep = list(system.q_dep), list(system.u_dep)
    hol, vel = list(system.holonomic_constraints), list(system.velocity_constraints)
    if not (isinstance(method, type) and issubclass(method, me.KanesMethod)):
        raise _error(f"a system with dependent coordinates or speeds needs Kane's method "
                     f"(method=KanesMethod), got {getattr(method, '__name__', method)!r}: "
                     "LagrangesMethod would return the multipliers as extra unknowns, which "
                     "EOM.from_system does not take apart.")
    if len(system.u_aux):
        raise _error(f"auxiliary speeds ({_names(system.u_aux)}) are not supported: remove "
                     "them, and compute the non-contributing forces as outputs instead.")
    if len(hol) != len(q_dep):
        raise _error(f"the system has {len(q_dep)} dependent coordinates ({_names(q_dep)}) but "
                     f"{len(hol)} holonomic constraints; add one configuration constraint per "
                     "dependent coordinate (System.add_holonomic_constraints), or declare the "
                     "coordinates independent.")
    if len(vel) != len(u_dep):
        raise _error(f"the system has {len(u_dep)} dependent speeds "
                     f"({_names(u_dep) or 'none'}) but {len(vel)} velocity constraints (the "
                     "derivatives of the holonomic constraints and the nonholonomic ones); "
                     "declare one dependent speed per velocity constraint "
                     "(System.add_speeds(u, independent=False)).")


def _kinematics(system):
    """``{q': qdot(q, u)}`` from the kinematic differential equations (linear in q')."""
    q, u, kdes = sp.Matrix(system.q), sp.Matrix(system.u), sp.Matrix(system.kdes)
    if kdes_are_identity(kdes, q, u):
        return {qi.diff(t): ui for qi, ui in zip(q, u, strict=True)}
    qd = q.diff(t)
    K = kdes.jacobian(qd)
    if len(kdes) != len(q) or any(K.has(x) for x in qd) or _structurally_singular(K):
        raise _error(f"the kinematic differential equations must give every q' ({_names(qd)}) "
                     "as a function of q and u, one equation per coordinate.")
    sol = K.LUsolve(-kdes.xreplace({x: 0 for x in qd}))
    return dict(zip(qd, sol, strict=True))


def reduced_from_system(system):
    """SymPy's constrained Kane equations, reduced to the independent speeds.

    Returns ``(M_r, F_r, qdot, dependent_speeds, J, b)`` in the speeds ``u`` of the system.
    """
    u_all, u_ind, u_dep = sp.Matrix(system.u), sp.Matrix(system.u_ind), sp.Matrix(system.u_dep)
    p = len(u_ind)
    qd_map = _kinematics(system)
    J, b = split_velocity_constraints(sp.Matrix(system.velocity_constraints).xreplace(qd_map),
                                      list(u_all))
    A_rs, B_rs = solve_dependent(J, b, p, u_dep)      # refuse a bad choice before SymPy fails
    system.validate_system()
    system.form_eoms(eom_method=me.KanesMethod, constraint_solver=solve_block)
    # SymPy's rows: K_d u' = F_d (reduced dynamics), K_c u' = F_c (differentiated constraints)
    MM, FF = system.mass_matrix, system.forcing
    K_d, F_d, K_c, F_c = MM[:p, :], FF[:p, :], MM[p:, :], FF[p:, :]
    sol = solve_block(K_c[:, p:], K_c[:, :p].row_join(F_c))
    A_acc, w = -sol[:, :p], sol[:, p:]          # u_dep' = A_acc u_ind' + w
    M_r = K_d[:, :p] + K_d[:, p:] * A_acc
    F_r = F_d - K_d[:, p:] * w
    dep = A_rs * u_ind + B_rs
    to_ind = dict(zip(u_dep, dep, strict=True))
    qdot = sp.Matrix([qd_map[qi.diff(t)] for qi in system.q]).xreplace(to_ind)
    return M_r, F_r.xreplace(to_ind), qdot, dep, J, b


def augmented_from_system(system, J, b, inputs):
    """The equations with the constraints cut (every speed independent), plus ``J`` and ``b``."""
    kane = me.KanesMethod(system.frame, q_ind=list(system.q), u_ind=list(system.u),
                          kd_eqs=list(system.kdes), forcelist=_loads(system),
                          bodies=list(system.bodies), explicit_kinematics=False)
    kane.kanes_equations()
    M = kane.mass_matrix
    if _structurally_singular(M):
        raise _error(
            "the augmented form does not exist for this system: with the constraints cut, the "
            f"speeds {_names(system.u)} do not all move a body (its mass matrix is singular), "
            "so the constraints are built into its kinematics. The reduced form "
            "(eom.mass_matrix, eom.forcing) is complete; to get the constraint forces, write the "
            "kinematics without using the constraints (e.g. the contact point moving with its "
            "own coordinates) and state the constraints separately.")
    qd = kane.kindiffdict()
    return AugmentedEOM(
        mass_matrix=M, forcing=kane.forcing, q=sp.Matrix(system.q), u=sp.Matrix(system.u),
        qdot=sp.Matrix([qd[qi.diff(t)] for qi in system.q]), jacobian=J, bias=b,
        multipliers=multipliers(len(J.col(0)) if J.cols else 0),
        holonomic=sp.Matrix(system.holonomic_constraints),
        nonholonomic=sp.Matrix(system.nonholonomic_constraints), inputs=sp.Matrix(inputs))


def augmented_of_system(system, inputs):
    """The augmented form of a constrained SymPy System alone, without the reduced equations.

    What :func:`course_lib.statespace.statespace` integrates: the reduction (SymPy's constrained
    Kane formation and the elimination of the dependent speeds) is not needed for it and is the
    expensive part for several loops. Speeds are written as coordinate rates when ``q' = u``.
    """
    check_counts(system, me.KanesMethod)
    qd_map = _kinematics(system)
    J, b = split_velocity_constraints(sp.Matrix(system.velocity_constraints).xreplace(qd_map),
                                      list(system.u))
    aug = augmented_from_system(system, J, b, inputs)
    q, u = sp.Matrix(system.q), sp.Matrix(system.u)
    if kdes_are_identity(sp.Matrix(system.kdes), q, u):
        return aug.xreplace(rates_map(q, u))
    return aug


def augmented_form(model, *, reduce=True):
    """A catalogue Model's multiplier form, formed once: ``model.eom.augmented`` when its
    equations are formed (or ``reduce``), else from its System alone (cached on the model), so
    that what needs only the multiplier form (:func:`course_lib.statespace.statespace`, the
    four-bar's pin forces) does not form the reduced equations. None for an open chain, and
    when the System has no augmented form (rolling built into the kinematics).
    """
    if not is_constrained(model.system):
        return None
    if model._eom is None and not reduce:
        if "_augmented" not in model.derived:
            try:
                model.derived["_augmented"] = augmented_of_system(model.system, model.inputs)
            except EOMError:
                model.derived["_augmented"] = None   # model.eom says what is wrong, or reduces
        if model.derived["_augmented"] is not None:
            return model.derived["_augmented"]
    return model.derived.get("_augmented") or model.eom.augmented


def rates_of(system, exprs):
    """``exprs`` with the speeds written as coordinate rates when the kinematics are ``q' = u``."""
    q, u = sp.Matrix(system.q), sp.Matrix(system.u)
    if not kdes_are_identity(sp.Matrix(system.kdes), q, u):
        return tuple(exprs)
    to_q = rates_map(q, u)
    return tuple(None if e is None else sp.sympify(e).xreplace(to_q) for e in exprs)


# --- from the multiplier form written by hand -------------------------------------------------------
def reduce_augmented(aug: AugmentedEOM, p: int):
    """``(M_r, F_r, qdot, dependent_speeds)`` of an augmented form with ``u = q'``.

    ``N = [I; A_rs]`` spans the admissible speeds; ``u' = N u_ind' + [0; w]`` with ``w`` from the
    differentiated constraints; ``N^T J^T = 0`` removes the multipliers.
    """
    u, J, b = aug.u, aug.jacobian, aug.bias
    u_ind, u_dep = u[:p, :], u[p:, :]
    A_rs, B_rs = solve_dependent(J, b, p, u_dep)
    qdd = {ud: 0 for ud in aug.udot}
    gamma = aug.velocity_constraints.diff(t).xreplace(qdd)      # J' u + b'
    w = -solve_block(J[:, p:], gamma)
    N = sp.eye(p).col_join(A_rs)
    M_r = N.T * aug.mass_matrix * N
    F_r = N.T * (aug.forcing - aug.mass_matrix[:, p:] * w)
    dep = A_rs * u_ind + B_rs
    to_ind = dict(zip(u_dep, dep, strict=True))
    return M_r, F_r.xreplace(to_ind), aug.qdot.xreplace(to_ind), dep
