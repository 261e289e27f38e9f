"""The equations-of-motion object: ``M(q) u' = forcing(q, u, r, t)`` and its physical split.

:class:`EOM` is what every route to the equations produces, so that a hand derivation and a
generated one can be put side by side:

* :meth:`EOM.from_system` -- the automated route, Kane's method on a
  :class:`sympy.physics.mechanics.System` (what :attr:`course_lib.models.Model.eom` uses);
* :func:`lagrange` -- the traditional route, Lagrange's equations from a kinetic energy T, a
  potential energy V, a Rayleigh dissipation function and the supplied power, written by hand.

Conventions. State ``x = [q, u]``. When the kinematic equations are ``q' = u`` (every model of
the pendulum family, and whatever :func:`lagrange` returns) the speeds *are* the coordinate
rates: :attr:`EOM.u` holds ``q'`` itself, so the equations read in ``q, q', q''`` exactly as a
student writes them. The split into physical terms is::

    M(q) q'' + C(q, q') q' + G(q) = B r + Q(q, q')

``C`` from the Christoffel symbols of ``M`` (so ``M' - 2C`` is skew-symmetric), ``G`` the
configuration-only forces (gravity, springs), ``B = d forcing / d r`` the actuation map and ``Q``
what remains: friction and other velocity-dependent non-conservative forces. ``forcing`` is the
whole right-hand side once ``M q''`` is kept on the left: ``forcing = B r + Q - C q' - G``.

Constraints. A closed loop or a rolling contact has dependent coordinates ``q_dep`` (fixed by
the holonomic constraints ``phi(q) = 0``) and dependent speeds ``u_dep`` (fixed by the velocity
constraints ``J(q) u + b = 0``: the time derivative of ``phi`` and the nonholonomic constraints).
The EOM object then holds two explicit forms of the same equations:

* the *reduced* form -- :attr:`EOM.mass_matrix`, :attr:`EOM.forcing` and :attr:`EOM.u` are those
  of the independent speeds only, ``M_r(q) u_ind' = forcing_r(q, u_ind)``, with ``M_r``
  symmetric positive definite and ``u_dep = A_rs(q) u_ind + B_rs(q)`` eliminated
  (:attr:`EOM.dependent_speeds`). SymPy's ``KanesMethod.mass_matrix`` with dependent speeds is
  *not* this: it stacks the ``p`` reduced dynamic rows over all speeds on the ``m`` rows of the
  differentiated velocity constraints. Here the constraint rows are solved for ``u_dep'`` and
  put back in, which is SymPy's own elimination (``KanesMethod._form_eoms``) carried to the end.
* the *augmented* form -- :attr:`EOM.augmented`, an :class:`AugmentedEOM` with the mass matrix
  of all speeds when the constraints are cut, the constraint Jacobian ``J`` and the multipliers
  ``lambda``: ``M u' = forcing + J^T lambda``, ``J u + b = 0``. The multipliers are the
  generalized constraint forces (for a loop cut at a pin written as a position constraint in
  the inertial frame: the components of the pin force). :mod:`course_lib.statespace` integrates
  this form.

:attr:`EOM.n` (and :attr:`course_lib.models.Model.n_dof`) is the number of *independent*
speeds: the degrees of freedom of the mechanism in velocity (one for the four-bar, three for a
rolling disk), which is also ``len(EOM.u)`` and the size of ``M``.

What this module does not do: numeric evaluation (:mod:`course_lib.codegen`) or integration
(:mod:`course_lib.simulate`). Lagrange's equations are written out here (a few lines of
``diff``) rather than through ``LagrangesMethod`` because the course's traditional route takes a
dissipation function and a supplied-power function, which ``LagrangesMethod`` does not accept.
"""
from __future__ import annotations

from functools import cached_property

import sympy as sp
from sympy.physics import mechanics as me
from sympy.physics.vector.printing import vlatex

from . import constrained as _con
from .constrained import AugmentedEOM, EOMError, is_constrained
from .symbols import t, time_functions, to_dynamic, to_plain

__all__ = ["EOM", "AugmentedEOM", "lagrange", "EOMError"]


def _column(items, what):
    if items is None:
        return sp.zeros(0, 1)
    if isinstance(items, sp.MatrixBase):
        return items.reshape(len(items), 1) if items.shape[1] != 1 else sp.Matrix(items)
    if isinstance(items, (sp.Basic, str)):
        items = [items]
    items = list(items)
    if not items:
        return sp.zeros(0, 1)
    try:
        return sp.Matrix(items)
    except (TypeError, ValueError) as exc:
        raise EOMError(f"{what} must be a list of SymPy expressions: {exc}") from None


class EOM:
    """Equations of motion ``M(q) u' = forcing`` with kinematics ``q' = qdot(q, u)``.

    Parameters
    ----------
    mass_matrix : sympy.Matrix, shape (n, n)
        ``M(q)``, symmetric positive definite.
    forcing : sympy.Matrix, shape (n, 1)
        Everything but ``M u'``, moved to the right-hand side.
    q : sequence of sympy functions of t
        Generalized coordinates.
    u : sequence, optional
        Generalized speeds; default ``q'`` (Lagrangian coordinates).
    qdot : sequence, optional
        ``q'`` as expressions of ``q, u``; default ``u``.
    inputs : sequence, optional
        Actuator inputs ``r`` (functions of time or plain symbols).
    parameters : sequence of sympy.Symbol, optional
        Constant parameters in the canonical order of a parameter vector ``p``; default: every
        other free symbol, sorted by name.
    kinetic_energy, potential_energy : sympy.Expr, optional
        ``T`` and ``V`` when known (used for energy outputs and checks), or functions returning
        them, called on first use. For constrained equations, as given: in all the rates
        (dependent ones too), not reduced.
    holonomic : sequence, optional
        Holonomic constraints ``phi(q) = 0``, one per dependent coordinate.
    nonholonomic : sequence, optional
        Nonholonomic constraints, expressions linear in the speeds that vanish.
    q_dep : sequence, optional
        The dependent coordinates; they close ``q`` (independent first).
    u_dep : sequence, optional
        The dependent speeds (not in ``u``, which holds the independent ones).
    dependent_speeds : sequence, optional
        ``u_dep`` in terms of ``q`` and ``u`` (``A_rs u + B_rs``).
    augmented : AugmentedEOM or callable, optional
        The multiplier form, or a function that forms it on first use.
    name : str, optional

    Examples
    --------
    >>> from course_lib.models import single_pendulum
    >>> eom = single_pendulum().eom
    >>> eom.mass_matrix, eom.gravity
    (Matrix([[I + a**2*m]]), Matrix([[a*g*m*sin(theta(t))]]))
    """

    def __init__(self, mass_matrix, forcing, q, u=None, *, qdot=None, inputs=(), parameters=None,
                 kinetic_energy=None, potential_energy=None, holonomic=None, nonholonomic=None,
                 q_dep=None, u_dep=None, dependent_speeds=None, augmented=None, name=""):
        self.q = _column(q, "q")
        self.q_dep = _column(q_dep, "q_dep")
        self.u_dep = _column(u_dep, "u_dep")
        self.dependent_speeds = _column(dependent_speeds, "dependent_speeds")
        self._augmented = augmented
        self.u = self.q.diff(t) if u is None else _column(u, "u")
        self.qdot = self.u if qdot is None else _column(qdot, "qdot")
        self.mass_matrix = sp.Matrix(mass_matrix)
        self.forcing = _column(forcing, "forcing")
        self.inputs = _column(inputs, "inputs")
        self.holonomic = _column(holonomic, "holonomic constraints")
        self.nonholonomic = _column(nonholonomic, "nonholonomic constraints")
        self._energy = {"T": kinetic_energy, "V": potential_energy}
        self._rates = {}
        self.name = name
        n = len(self.u)
        if self.mass_matrix.shape != (n, n):
            raise EOMError(f"the mass matrix is {self.mass_matrix.shape[0]}x"
                           f"{self.mass_matrix.shape[1]} but there are {n} speeds u; it must be "
                           f"{n}x{n}.")
        if self.forcing.shape != (n, 1):
            raise EOMError(f"the forcing vector has {len(self.forcing)} entries but there are {n} "
                           "speeds u; give one entry per equation.")
        if len(self.qdot) != len(self.q):
            raise EOMError(f"qdot has {len(self.qdot)} entries for {len(self.q)} coordinates.")
        if list(self.q[len(self.q) - len(self.q_dep):, :]) != list(self.q_dep):
            raise EOMError("q must list the independent coordinates first, then q_dep, the "
                           "dependent ones, in the same order.")
        if len(self.holonomic) != len(self.q_dep):
            raise EOMError(f"there are {len(self.holonomic)} holonomic constraints for "
                           f"{len(self.q_dep)} dependent coordinates; give one constraint per "
                           "dependent coordinate.")
        if len(self.dependent_speeds) != len(self.u_dep):
            raise EOMError(f"dependent_speeds has {len(self.dependent_speeds)} entries for "
                           f"{len(self.u_dep)} dependent speeds u_dep; give u_dep in terms of "
                           "q and the independent speeds, one expression each.")
        if parameters is None:
            parameters = sorted(self.free_symbols, key=lambda s: s.name)
        self.parameters = tuple(parameters)

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def from_system(cls, system, *, parameters=None, inputs=None, kinetic_energy=None,
                    potential_energy=None, name="", method=me.KanesMethod):
        """Form the equations of a :class:`sympy.physics.mechanics.System`.

        When the kinematic equations are ``q' = u`` the speeds are replaced by ``q'``
        everywhere (energies too), so the result reads in coordinates and their rates.

        A system with dependent coordinates or speeds (``q_dep``, ``u_dep``, holonomic,
        nonholonomic or velocity constraints) gives the reduced equations in the independent
        speeds, with the augmented form (all speeds, constraint Jacobian, multipliers) in
        :attr:`EOM.augmented`; see the module docstring. Such a system needs Kane's method and
        as many constraints as dependent quantities; anything else is refused with
        :class:`EOMError`.

        Examples
        --------
        A slider on a rail: x is free, y = x**2 / 2 is a holonomic constraint, y dependent.

        >>> import sympy as sp
        >>> from sympy.physics import mechanics as me
        >>> m, g = sp.symbols("m g")
        >>> x, y, ux, uy = me.dynamicsymbols("x y u_x u_y")
        >>> N = me.ReferenceFrame("N"); O = me.Point("O"); O.set_vel(N, 0)
        >>> P = O.locatenew("P", x * N.x + y * N.y); P.set_vel(N, ux * N.x + uy * N.y)
        >>> system = me.System(N, O)
        >>> system.add_bodies(me.Particle("bead", P, m))
        >>> system.add_coordinates(x); system.add_coordinates(y, independent=False)
        >>> system.add_speeds(ux); system.add_speeds(uy, independent=False)
        >>> system.add_kdes(ux - x.diff(), uy - y.diff())
        >>> system.add_holonomic_constraints(y - x**2 / 2)
        >>> system.add_loads((P, -m * g * N.y))
        >>> eom = EOM.from_system(system)
        >>> eom.n, eom.mass_matrix, eom.dependent_speeds
        (1, Matrix([[m*x(t)**2 + m]]), Matrix([[x(t)*Derivative(x(t), t)]]))
        >>> eom.augmented.mass_matrix, eom.augmented.jacobian
        (Matrix([
        [m, 0],
        [0, m]]), Matrix([[-x(t), 1]]))
        """
        if is_constrained(system):
            return _from_constrained_system(cls, system, method, dict(
                parameters=parameters, kinetic_energy=kinetic_energy,
                potential_energy=potential_energy, name=name), inputs)
        system.validate_system()
        system.form_eoms(eom_method=method)
        M, F = system.mass_matrix, system.forcing
        q, u = sp.Matrix(system.q), sp.Matrix(system.u)
        kdes = sp.Matrix(system.kdes)
        if inputs is None:
            inputs = sorted(time_functions(F) - set(q) - set(u), key=str)
        T, V = kinetic_energy, potential_energy
        if _con.kdes_are_identity(kdes, q, u):
            to_q = _con.rates_map(q, u)
            eom = cls(M.xreplace(to_q), F.xreplace(to_q), q, inputs=inputs,
                      parameters=parameters, kinetic_energy=T, potential_energy=V, name=name)
            eom._rates = to_q   # energies given lazily may still be written with u
            return eom
        qdot_sol = sp.solve(list(kdes), [qi.diff(t) for qi in q], dict=True)[0]
        return cls(M, F, q, u, qdot=[qdot_sol[qi.diff(t)] for qi in q], inputs=inputs,
                   parameters=parameters, kinetic_energy=T, potential_energy=V, name=name)

    # --- nouns ------------------------------------------------------------------------------
    @property
    def constrained(self) -> bool:
        """True for equations with dependent coordinates or speeds (closed loops, rolling)."""
        return bool(len(self.q_dep) or len(self.u_dep) or len(self.holonomic)
                    or len(self.nonholonomic))

    @property
    def q_ind(self) -> sp.Matrix:
        """The independent coordinates (all of ``q`` for an open chain)."""
        return self.q[:len(self.q) - len(self.q_dep), :]

    @property
    def u_ind(self) -> sp.Matrix:
        """The independent speeds: ``u`` itself (the speeds of the reduced equations)."""
        return self.u

    @property
    def augmented(self) -> AugmentedEOM:
        """The multiplier form :class:`AugmentedEOM` (for an open chain: ``M``, no constraints).

        Raises :class:`EOMError` when the system's kinematics have the constraints built in.
        """
        value = self._augmented
        if callable(value):
            value = value()
            self._augmented = value
        if value is None:
            if self.constrained:
                raise EOMError("these constrained equations were given without their augmented "
                               "form; build them with EOM.from_system or lagrange(..., "
                               "constraints=...).")
            value = AugmentedEOM(self.mass_matrix, self.forcing, self.q, self.u, self.qdot,
                                 sp.zeros(0, self.n), sp.zeros(0, 1), sp.zeros(0, 1),
                                 sp.zeros(0, 1), sp.zeros(0, 1), self.inputs)
            self._augmented = value
        return value

    @property
    def constraint_jacobian(self) -> sp.Matrix:
        """``J`` of the velocity constraints ``J u_all + b = 0`` (m x all speeds)."""
        return self.augmented.jacobian

    def _energy_of(self, key):
        value = self._energy[key]
        if callable(value):
            value = value()
        if value is not None:
            value = sp.sympify(value).xreplace(self._rates) if self._rates else sp.sympify(value)
        self._energy[key] = value
        return value

    @property
    def kinetic_energy(self):
        """Kinetic energy ``T`` when known, else None."""
        return self._energy_of("T")

    @property
    def potential_energy(self):
        """Potential energy ``V`` when known, else None."""
        return self._energy_of("V")

    @property
    def n(self) -> int:
        """Degrees of freedom: the number of independent speeds, of equations and the size of M.

        The same number as :attr:`course_lib.models.Model.n_dof`. For a closed loop or a rolling
        contact it is smaller than the number of coordinates ``len(q)``.
        """
        return len(self.u)

    @property
    def udot(self) -> sp.Matrix:
        """``u'`` -- the accelerations ``q''`` in Lagrangian coordinates."""
        return self.u.diff(t)

    @property
    def lagrangian(self) -> bool:
        """True when the speeds are the rates of the independent coordinates (``u = q_ind'``)."""
        return list(self.u) == list(self.q_ind.diff(t))

    @property
    def free_symbols(self) -> set:
        """Constant symbols of the equations (parameters), not t nor the inputs."""
        syms = set(self.mass_matrix.free_symbols) | set(self.forcing.free_symbols)
        for extra in (self.holonomic, self.nonholonomic, self.dependent_speeds):
            syms |= extra.free_symbols     # a loop's ground length appears only in phi(q)
        return {s for s in syms if s != t} - set(self.inputs)

    @property
    def equations(self) -> sp.Matrix:
        """The residual ``M u' - forcing``: the equations of motion are ``equations = 0``."""
        return self.mass_matrix * self.udot - self.forcing

    def _zero_rates(self):
        z = {ui.diff(t): 0 for ui in self.u}
        z.update({ui: 0 for ui in self.u})
        return z

    @cached_property
    def coriolis(self) -> sp.Matrix:
        """``C(q, q')`` from the Christoffel symbols of the first kind.

        ``C[i, j] = sum_k c_ijk q'_k`` with ``c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2``,
        the choice for which ``M' - 2 C`` is skew-symmetric.
        """
        if not self.lagrangian:
            raise EOMError("C(q, q') from Christoffel symbols needs u = q'; these equations use "
                           "other speeds, so the Coriolis/centrifugal split is not defined here.")
        if self.constrained:
            raise EOMError("C(q, q') from Christoffel symbols is defined for unconstrained "
                           "equations; the reduced mass matrix of a closed loop depends on the "
                           "dependent coordinates too. Split eom.augmented.mass_matrix instead.")
        M, q, qd = self.mass_matrix, list(self.q), list(self.u)
        if any(M.has(v) for v in qd):
            raise EOMError("the mass matrix depends on the speeds; it must depend on q only.")
        n = self.n
        dM = [M.diff(qk) for qk in q]
        C = sp.zeros(n, n)
        for i in range(n):
            for j in range(n):
                C[i, j] = sum((dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[k]
                              for k in range(n)) / 2
        return C

    @cached_property
    def gravity(self) -> sp.Matrix:
        """``G(q)``: the forces that remain at rest with no input (gravity, springs), left side."""
        z = self._zero_rates()
        z.update({r: 0 for r in self.inputs})
        return -self.forcing.xreplace(z)

    @cached_property
    def actuation(self) -> sp.Matrix:
        """``B = d forcing / d r``: how the inputs enter (n x number of inputs)."""
        if not len(self.inputs):
            return sp.zeros(self.n, 0)
        return self.forcing.jacobian(self.inputs)

    @cached_property
    def other_forces(self) -> sp.Matrix:
        """``Q(q, q')``: friction, back-emf and other non-conservative forces (no inputs).

        The part of ``forcing - B r`` that is odd in the rates: ``C q'`` is quadratic and ``G``
        independent of them, so they cancel exactly, with no trigonometric simplification
        (``forcing + C q' + G - B r`` is the same thing only modulo sin^2 + cos^2 = 1).
        """
        rest = self.forcing - self.actuation * self.inputs
        flipped = rest.xreplace({v: -v for v in self.u})
        return ((rest - flipped) / 2).applyfunc(sp.expand)

    def accelerations(self, simplify: bool = False) -> sp.Matrix:
        """``u' = M^-1 forcing`` solved symbolically (LU); only sensible for a few DOF."""
        acc = self.mass_matrix.LUsolve(self.forcing)
        return acc.applyfunc(sp.simplify) if simplify else acc

    # --- transformations --------------------------------------------------------------------
    def subs(self, values, *, name=None) -> "EOM":
        """The same equations with some symbols replaced (e.g. ``{I2: 0}``).

        A parameter stays a parameter as long as it appears in the replacements
        (``{m2: 2*m2}`` keeps ``m2``); symbols that the replacements bring in are appended.

        Examples
        --------
        >>> import course_lib as cl
        >>> model = cl.double_pendulum()
        >>> heavy = model.eom.subs({model["m2"]: 2 * model["m2"]})
        >>> heavy.parameters == model.eom.parameters
        True
        """
        values = dict(values)
        f = lambda key: (lambda: None if self._energy_of(key) is None
                         else self._energy_of(key).subs(values))
        brought = set().union(*(sp.sympify(v).free_symbols for v in values.values())) - {t}
        params = [p for p in self.parameters if p not in values or p in brought]
        params += sorted(brought - set(params) - set(self.inputs), key=lambda s: s.name)
        aug = self._augmented
        if aug is not None:
            aug = (lambda: self.augmented.subs(values))
        return EOM(self.mass_matrix.subs(values), self.forcing.subs(values), self.q, self.u,
                   qdot=self.qdot.subs(values), inputs=self.inputs, parameters=params,
                   kinetic_energy=f("T"), potential_energy=f("V"),
                   holonomic=self.holonomic.subs(values), nonholonomic=self.nonholonomic.subs(values),
                   q_dep=self.q_dep, u_dep=self.u_dep,
                   dependent_speeds=self.dependent_speeds.subs(values), augmented=aug,
                   name=self.name if name is None else name)

    def plain(self, expr=None):
        """``expr`` (default: the residual ``M q'' - forcing``) with plain symbols ``theta_dot``."""
        return to_plain(self.equations if expr is None else expr)

    # --- display ----------------------------------------------------------------------------
    def _latex_body(self):
        return (vlatex(self.mass_matrix) + vlatex(self.udot) + " = " + vlatex(self.forcing))

    def _repr_latex_(self):
        return "$\\displaystyle " + self._latex_body() + "$"

    def __repr__(self):
        name = f" {self.name}" if self.name else ""
        extra = ""
        if self.constrained:
            extra = (f", dependent {[str(to_plain(x)) for x in list(self.q_dep) + list(self.u_dep)]}"
                     f", {len(self.holonomic)} holonomic and {len(self.nonholonomic)} "
                     "nonholonomic constraints")
        return (f"<EOM{name}: {self.n} equations in q = {[str(to_plain(x)) for x in self.q]}, "
                f"inputs = {[str(to_plain(r)) for r in self.inputs]}{extra}>")


def _from_constrained_system(cls, system, method, options, inputs):
    """Reduced equations (SymPy's elimination, completed) and the augmented form, lazily."""
    _con.check_counts(system, method)
    M_r, F_r, qdot, dep, J, b = _con.reduced_from_system(system)
    q, u_all = sp.Matrix(system.q), sp.Matrix(system.u)
    if inputs is None:
        inputs = sorted(time_functions(F_r) - set(q) - set(u_all), key=str)
    to_q = (_con.rates_map(q, u_all) if _con.kdes_are_identity(sp.Matrix(system.kdes), q, u_all)
            else {})
    X = (lambda e: sp.Matrix(e).xreplace(to_q)) if to_q else (lambda e: sp.Matrix(e))

    def augmented():
        aug = _con.augmented_from_system(system, J, b, inputs)
        return aug.xreplace(to_q) if to_q else aug

    eom = cls(X(M_r), X(F_r), q, X(system.u_ind), qdot=X(qdot), inputs=inputs,
              holonomic=system.holonomic_constraints, nonholonomic=X(system.nonholonomic_constraints),
              q_dep=system.q_dep, u_dep=X(system.u_dep), dependent_speeds=X(dep),
              augmented=augmented, **options)
    eom._rates = to_q
    return eom


def _names(seq, what="coordinate"):
    if isinstance(seq, (str, sp.Symbol, sp.core.function.AppliedUndef)):  # one, given bare
        seq = [seq]
    if isinstance(seq, sp.MatrixBase):
        seq = list(seq)
    if seq is None or seq is Ellipsis or not hasattr(seq, "__iter__"):
        raise EOMError(f"the {what}s must be a list of names or symbols (e.g. ['theta1', "
                       f"'theta2']); got {seq!r}.")
    out = []
    for s in seq:
        if isinstance(s, str):
            out.append(s)
        elif isinstance(s, sp.Symbol):
            out.append(s.name)
        elif isinstance(s, sp.core.function.AppliedUndef):
            out.append(type(s).__name__)
        else:
            raise EOMError(f"{s!r} is not a {what}: give names, symbols or functions of t.")
    twice = sorted({n for n in out if out.count(n) > 1})
    if twice:
        raise EOMError(f"the {what} {', '.join(twice)} is given twice; give each {what} once.")
    return out


_ENERGY_EXAMPLE = {"T": "(I + m*a**2)*theta_dot**2/2", "V": "-m*g*a*cos(theta)",
                   "the dissipation function": "b*theta_dot**2/2", "the power": "tau*theta_dot"}


def _energy(expr, what):
    """One scalar expression of an energy-like argument, or EOMError saying what is wrong.

    Read like a check's answer (:func:`course_lib.check.normalize.to_table`): a 1x1 matrix (as
    ``q_dot.T * M * q_dot / 2`` gives), a one-item list, ``Eq(T, ...)`` are the expression they
    hold; text, ``...``, truth values, functions and larger matrices are refused.
    """
    from .check.normalize import AnswerError, to_table  # lazy: the checks import this module
    example = _ENERGY_EXAMPLE[what]
    if expr is None:
        raise EOMError(f"{what} is None: give it as a SymPy expression, e.g. {example}.")
    try:
        table = to_table(expr, what)
    except AnswerError as err:
        text = err.message
        if err.status == "unanswered":
            text = f"{what} is still `...`: replace it by your expression"
        if "e.g." not in text:
            text = f"{text.rstrip('.')} (e.g. {example})."
        raise EOMError(text) from None
    if table.shape != (1, 1):
        raise EOMError(f"{what} must be a single expression (a scalar); yours is "
                       f"{table.container}. For a matrix product such as q_dot.T*M*q_dot, take "
                       "its only entry: (q_dot.T*M*q_dot)[0].")
    value = table.entries[0]
    bad = [e for e in (sp.nan, sp.oo, -sp.oo, sp.zoo) if value.has(e)]
    if bad:
        raise EOMError(f"{what} contains {bad[0]} (a division by zero?); it must be finite.")
    return value


def _check_energies(qnames, rnames, T, V, D, P):
    """EOMError for what Lagrange's equations cannot use: undefined functions, rates of names
    that are not coordinates, a T without a coordinate's rate."""
    from sympy.core.function import AppliedUndef
    known = set(qnames) | set(rnames)
    for what, expr in (("T", T), ("V", V), ("the dissipation function", D), ("the power", P)):
        for f in expr.atoms(AppliedUndef):
            if type(f).__name__ not in known or f.args != (t,):
                raise EOMError(f"{what} contains {to_plain(f)}, which is neither a coordinate "
                               f"({', '.join(qnames)}) nor an input; write functions of time "
                               "only for the coordinates, and the rest as plain symbols.")
        plain = {s.name for s in to_plain(expr).free_symbols}
        for name in sorted(plain):
            for suffix in ("_ddot", "_dot"):
                base = name[: -len(suffix)] if name.endswith(suffix) else None
                if base and base not in known:
                    raise EOMError(f"{what} contains {name}, the rate of {base}, but {base} is "
                                   f"not among the coordinates q = [{', '.join(qnames)}]; "
                                   "add it to q (or correct the name).")
    rates = {s.name for s in to_plain(T).free_symbols}
    missing = [n for n in qnames if n + "_dot" not in rates]
    if missing:
        raise EOMError(f"T contains no {', '.join(n + '_dot' for n in missing)}: every "
                       "coordinate's rate appears in the kinetic energy (else its row of the mass "
                       "matrix is zero and the equations cannot be solved for the accelerations).")


def lagrange(T, V, q, *, dissipation=0, power=0, inputs=(), constraints=(), dependent=None,
             parameters=None, name="") -> EOM:
    """Lagrange's equations from energies written by hand.

    ``d/dt(dL/dq') - dL/dq = dPi/dq' - dD/dq'`` with ``L = T - V``, ``D`` the Rayleigh
    dissipation function and ``Pi`` the power supplied by the inputs (e.g. ``tau1*theta1_dot``).

    Parameters
    ----------
    T, V : sympy.Expr
        Kinetic and potential energy, in functions of time (``theta(t)``, ``theta(t).diff(t)``)
        or in plain symbols (``theta``, ``theta_dot``).
    q : sequence
        The coordinates: names, plain symbols or functions of t.
    dissipation : sympy.Expr, optional
        Rayleigh dissipation function ``D(q, q')`` (``b*theta_dot**2/2`` for viscous friction).
    power : sympy.Expr, optional
        Supplied power ``Pi = sum_i Q_i(q, r) q_i'``, linear in the rates (``tau1*theta1_dot``);
        ``dPi/dq'`` are the generalized input forces. Forces that depend on the rates, such as
        a motor's back-emf, belong in ``dissipation`` (``k_t*k_m*theta1_dot**2/(2*R_m)``).
    inputs : sequence, optional
        Names or symbols of the inputs appearing in ``power`` (they become functions of t).
    constraints : sequence, optional
        Holonomic constraints ``phi(q, t) = 0`` (a loop closure), in the same spelling as T.
        Lagrange's equations then carry the multipliers:
        ``d/dt(dL/dq') - dL/dq = ... + phi_q^T lambda`` (:attr:`EOM.augmented`), and the
        returned equations are reduced to the independent coordinates.
    dependent : sequence, optional
        Which coordinates the constraints fix (names); default the last ``len(constraints)``.

    Returns
    -------
    EOM
        In functions of time, Lagrangian coordinates (``u = q'``; with constraints ``u =
        q_ind'`` and ``q`` ordered independent first).

    Examples
    --------
    >>> import sympy as sp
    >>> m, a, I, g = sp.symbols("m a I g")
    >>> th, thd = sp.symbols("theta theta_dot")
    >>> eom = lagrange((I + m*a**2)*thd**2/2, -m*g*a*sp.cos(th), ["theta"])
    >>> eom.mass_matrix, eom.forcing
    (Matrix([[I + a**2*m]]), Matrix([[-a*g*m*sin(theta(t))]]))
    """
    qnames = _names(q)
    if not qnames:
        raise EOMError("give at least one coordinate q.")
    constraints = [constraints] if isinstance(constraints, (str, sp.Basic)) else list(constraints)
    dep = _dependent_names(qnames, constraints, dependent)
    qnames = [n for n in qnames if n not in dep] + dep
    rnames = _names(inputs, "input")
    dyn = lambda e: to_dynamic(sp.sympify(e), qnames + rnames)
    T, V, D, P = (dyn(_energy(e, w)) for e, w in ((T, "T"), (V, "V"),
                                                   (dissipation, "the dissipation function"),
                                                   (power, "the power")))
    qs = [sp.Function(n)(t) for n in qnames]
    qd = [qi.diff(t) for qi in qs]
    qdd = [qi.diff(t, 2) for qi in qs]
    for what, expr in (("T", T), ("V", V), ("the dissipation function", D), ("the power", P)):
        acc = sorted(str(to_plain(d)) for d in expr.atoms(sp.Derivative)
                     if d.derivative_count >= 2)
        if acc:
            raise EOMError(f"{what} contains the acceleration(s) {', '.join(acc)}; energies depend "
                           "on coordinates and their rates only (theta, theta_dot).")
    if V.has(*qd):
        raise EOMError("V contains coordinate rates (theta_dot); a potential energy depends on "
                       "the coordinates only. Move velocity-dependent terms into T.")
    _check_energies(qnames, rnames, T, V, D, P)
    L = T - V
    E = sp.Matrix([L.diff(v).diff(t) - L.diff(x) - P.diff(v) + D.diff(v)
                   for x, v in zip(qs, qd, strict=True)])
    M = E.jacobian(qdd)
    F = -E.xreplace({a: 0 for a in qdd})
    if any(M.has(a) for a in qdd):
        raise EOMError("the equations are not linear in the accelerations; check T.")
    F = F.applyfunc(sp.expand)
    M = M.applyfunc(sp.expand)
    rs = [sp.Function(n)(t) for n in rnames]
    if not constraints:
        return EOM(M, F, qs, inputs=rs, parameters=parameters, kinetic_energy=T,
                   potential_energy=V, name=name)
    phi = sp.Matrix([dyn(c) for c in constraints])
    if any(phi.has(v) for v in qd) or phi.atoms(sp.Derivative):
        raise EOMError("a holonomic constraint depends on the coordinates (and t) only; these "
                       "contain rates. Velocity constraints are not taken by lagrange().")
    J = phi.jacobian(qs)
    b = (phi.diff(t) - J * sp.Matrix(qd)).applyfunc(sp.expand)
    aug = AugmentedEOM(M, F, sp.Matrix(qs), sp.Matrix(qd), sp.Matrix(qd), J, b,
                       _con.multipliers(len(phi)), phi, sp.zeros(0, 1), sp.Matrix(rs))
    p = len(qs) - len(dep)
    M_r, F_r, qdot, dep_speeds = _con.reduce_augmented(aug, p)
    return EOM(M_r, F_r, qs, qd[:p], qdot=qdot, inputs=rs, parameters=parameters,
               kinetic_energy=T, potential_energy=V, holonomic=phi, q_dep=qs[p:], u_dep=qd[p:],
               dependent_speeds=dep_speeds, augmented=aug, name=name)


def _dependent_names(qnames, constraints, dependent):
    m = len(constraints)
    if m >= len(qnames):
        raise EOMError(f"{m} constraints on {len(qnames)} coordinates leave no degree of "
                       "freedom; give fewer constraints or more coordinates.")
    if dependent is None:
        return qnames[len(qnames) - m:] if m else []
    dep = _names(dependent)
    unknown = [d for d in dep if d not in qnames]
    if unknown:
        raise EOMError(f"dependent coordinates {unknown} are not among the coordinates "
                       f"{qnames}.")
    if len(dep) != m:
        raise EOMError(f"{m} constraints fix {m} dependent coordinates, but dependent names "
                       f"{len(dep)}: {dep}.")
    return dep
