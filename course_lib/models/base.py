"""The :class:`Model` object every catalogue function returns, and its named parameters.

A model is a mechanism built on :mod:`sympy.physics.mechanics` (a ``System`` with bodies,
coordinates ``q``, speeds ``u``, kinematic equations and loads) plus what a course needs around
it: named physical parameters with units and default values, the actuator inputs, the kinetic
and potential energy, points to draw, and declared outputs (reaction forces, tip positions).
Its equations of motion are formed on demand and cached (:attr:`Model.eom`).

This module does not define any mechanism; the families live in the sibling modules.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import sympy as sp

from .coordinates import Coordinate, resolve_coordinates

__all__ = ["Parameter", "Link", "Coordinate", "Model", "UnknownParameterError",
           "UnknownCoordinateError", "newtonian_system", "ROLES", "TOPOLOGIES"]

#: What a parameter is for the physics (the checks' diagnoses read it, never the name).
ROLES = {
    "mass": "mass of a body", "inertia": "moment or product of inertia of a body",
    "com": "position of a centre of mass on its body", "length": "a length of the mechanism",
    "friction": "a friction coefficient", "motor": "a motor or drive constant",
    "gravity": "the gravitational acceleration", "spring": "a spring stiffness or free length",
    "geometry": "another geometric constant", "other": "anything else",
}

#: The topologies a model can declare (``Model.topology``); each names the provider of the
#: mistakes that belong to it in :mod:`course_lib.models.mutations`.
TOPOLOGIES = ("serial_chain", "closed_loop", "parallel_platform", "spatial", "vehicle")


class UnknownParameterError(KeyError):
    """A parameter name that the model does not have."""

    def __str__(self):  # KeyError would quote the message
        return str(self.args[0])


class UnknownCoordinateError(KeyError):
    """A coordinate name that the model does not have."""

    def __str__(self):
        return str(self.args[0])


@dataclass(frozen=True)
class Parameter:
    """A named physical constant of a model.

    Attributes
    ----------
    symbol : sympy.Symbol
        The symbol used in the equations (its name is the parameter's name).
    description : str
        What the parameter means, in words.
    unit : str
        SI unit, e.g. ``"kg m^2"``.
    default : float
        A physically sensible default value in that unit.
    role : str or None
        What the parameter is for the physics, a key of :data:`ROLES` (``"mass"``,
        ``"friction"``, ...); the checks find e.g. the friction coefficients by it.

    Examples
    --------
    >>> import sympy as sp
    >>> Parameter(sp.Symbol("b1"), "viscous friction of joint 1", "N m s/rad", 0.002,
    ...           role="friction").role
    'friction'
    """

    symbol: sp.Symbol
    description: str
    unit: str
    default: float
    role: str | None = None

    def __post_init__(self):
        if self.role is not None and self.role not in ROLES:
            raise ValueError(f"Parameter {self.symbol}: unknown role {self.role!r}; use one of "
                             f"{', '.join(ROLES)}.")

    @property
    def name(self) -> str:
        return self.symbol.name


@dataclass(frozen=True)
class Link:
    """What role each parameter plays for one rigid link (used by drawings and mutations).

    Attributes
    ----------
    index : int
        1-based link number.
    coordinate : sympy.Function
        The coordinate that turns this link (its joint angle or absolute angle).
    mass, inertia, com, length : sympy.Symbol or None
        Mass, central moment of inertia about the joint axis, distance from the joint to the
        centre of mass along the link, and joint-to-joint length.
    """

    index: int
    coordinate: Any
    mass: Any = None
    inertia: Any = None
    com: Any = None
    length: Any = None


def newtonian_system():
    """An empty ``System`` on a fixed ground body (inertial frame ``N``, fixed origin ``O``).

    Returns ``(system, ground)``; every family starts its mechanism from here.
    """
    from sympy.physics import mechanics as me
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    ground = me.RigidBody("ground", O, N, sp.S.Zero, (me.inertia(N, 0, 0, 0), O))
    return me.System.from_newtonian(ground), ground


def _suggest(name: str, names) -> str:
    lower = {n.lower(): n for n in names}
    if name.lower() in lower:          # l2 for L2: the commonest slip
        close = [lower[name.lower()]]
    else:
        close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.5)
    return f" Did you mean {close[0]!r}?" if close else ""


@dataclass(eq=False)
class Model:
    """A multibody model of the catalogue.

    Attributes
    ----------
    name : str
        Short human-readable name, e.g. ``"double pendulum (relative angles)"``.
    system : sympy.physics.mechanics.System
        The mechanism: bodies, coordinates, speeds, kinematic equations and loads.
    parameters : tuple of Parameter
        Physical constants in their canonical order (the order of a parameter vector ``p``).
    inputs : tuple of sympy.Symbol
        Actuator inputs ``r`` (joint torques, motor voltage), in the order of the input vector.
    derived : dict
        ``kinetic_energy``, ``potential_energy``, ``points`` and ``outputs`` (see the properties
        of the same names), each given as a value or as a function that computes it on first use
        (they cost as much as the equations themselves for long chains).
    options : dict
        The keyword arguments the model was built with (to rebuild variants and mutations).
    builder : callable
        The catalogue function that built the model, ``builder(**options)`` rebuilds it.
    links : tuple of Link
        The parameter roles per rigid link.
    gravity : sympy.Symbol or None
        The symbol of the gravitational acceleration.
    topology : tuple of str
        What kind of mechanism it is, entries of :data:`TOPOLOGIES` (``("serial_chain",)``,
        ``("closed_loop",)``, ...): the checks diagnose a wrong answer with the mistakes of these
        topologies only (besides those of any mechanism).
    coordinates : tuple of Coordinate
        Kind (angle, length), SI unit and meaning of each coordinate, aligned with :attr:`q`.
        Declared by the catalogue functions; when left out, inferred from the joints and the
        kinematics (:func:`~course_lib.models.coordinates.infer_kind`).
    """

    name: str
    system: Any
    parameters: tuple
    inputs: tuple = ()
    derived: dict = field(default_factory=dict, repr=False)
    options: dict = field(default_factory=dict)
    builder: Callable | None = None
    description: str = ""
    links: tuple = ()
    gravity: Any = None
    topology: tuple = ()
    coordinates: tuple = ()
    _eom: Any = field(default=None, repr=False)

    def __post_init__(self):
        tags = (self.topology,) if isinstance(self.topology, str) else tuple(self.topology)
        unknown = [t for t in tags if t not in TOPOLOGIES]
        if unknown:
            raise ValueError(f"{self.name}: unknown topology {unknown[0]!r}; use some of "
                             f"{', '.join(TOPOLOGIES)}.")
        self.topology = tags
        self.coordinates = resolve_coordinates(self.system, self.coordinates,
                                               model_name=self.name)

    def parameters_with_role(self, role) -> list:
        """The parameters whose :attr:`Parameter.role` is ``role``, in canonical order."""
        return [p for p in self.parameters if p.role == role]

    # --- derived quantities, computed on first use -------------------------------------------
    def _derived(self, key, default):
        value = self.derived.get(key, default)
        if callable(value):
            value = value()
            self.derived[key] = value
        return value

    @property
    def kinetic_energy(self) -> sp.Expr:
        """Kinetic energy ``T(q, q')`` (speeds written as coordinate rates where u = q')."""
        return self._derived("kinetic_energy", sp.S.Zero)

    @property
    def potential_energy(self) -> sp.Expr:
        """Potential energy ``V(q)`` (gravity, springs)."""
        return self._derived("potential_energy", sp.S.Zero)

    @property
    def points(self) -> dict:
        """Named points (planar x, y or spatial x, y, z in the inertial frame) for drawing."""
        return self._derived("points", {})

    @property
    def segments(self):
        """The pairs of :attr:`points` drawn as links; None: consecutive points (a chain)."""
        return self._derived("segments", None)

    @property
    def outputs(self) -> dict:
        """Declared outputs: expressions in q, q', q'', r, t and the parameters (e.g. pivot force)."""
        return self._derived("outputs", {})

    # --- nouns -----------------------------------------------------------------------------
    @property
    def q(self) -> sp.Matrix:
        """Generalized coordinates (functions of time), independent first."""
        return self.system.q

    @property
    def u(self) -> sp.Matrix:
        """Generalized speeds (functions of time)."""
        return self.system.u

    def coordinate(self, name) -> Coordinate:
        """The :class:`Coordinate` called ``name`` (plain name like ``"theta1"``, or its symbol)."""
        for c in self.coordinates:
            if name == c.name or name == c.symbol:
                return c
        names = [c.name for c in self.coordinates]
        raise UnknownCoordinateError(f"{self.name} has no coordinate {name!r}.{_suggest(str(name), names)} "
                       f"Its coordinates are: {', '.join(names)}.")

    @property
    def frame(self):
        """The inertial (Newtonian) reference frame."""
        return self.system.frame

    @property
    def symbols(self) -> dict:
        """Every parameter symbol by name."""
        return {p.name: p.symbol for p in self.parameters}

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def n_dof(self) -> int:
        """Degrees of freedom: the number of independent speeds (``== self.eom.n``).

        For a closed loop or a rolling contact, fewer than the coordinates ``len(self.q)``.
        """
        return len(self.system.u_ind)

    def parameter(self, name: str) -> Parameter:
        """The :class:`Parameter` called ``name``; a clear error for an unknown name."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise UnknownParameterError(
            f"{self.name} has no parameter {name!r}.{_suggest(name, self.parameter_names)} "
            f"Its parameters are: {', '.join(self.parameter_names)}.")

    def __getitem__(self, name: str) -> sp.Symbol:
        """The symbol of a parameter: ``model['m1']``."""
        return self.parameter(name).symbol

    # --- parameter values -------------------------------------------------------------------
    def defaults(self) -> dict[str, float]:
        """Default parameter values by name."""
        return {p.name: p.default for p in self.parameters}

    def parameter_values(self, values: Mapping[str, float] | None = None, /, **overrides) -> np.ndarray:
        """The parameter vector ``p`` in canonical order: defaults updated by ``values``/``overrides``.

        Keys may be names or symbols. Unknown names raise :class:`UnknownParameterError`.

        Examples
        --------
        >>> from course_lib.models import single_pendulum
        >>> model = single_pendulum()
        >>> model.parameter_values(m=2.0)[0]
        np.float64(2.0)
        """
        vals = self.defaults()
        merged = dict(values or {})
        merged.update(overrides)
        for key, value in merged.items():
            name = key.name if isinstance(key, sp.Symbol) else str(key)
            self.parameter(name)  # raises for unknown names
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise TypeError(f"Parameter {name!r} of {self.name} must be a number, "
                                f"got {value!r} ({type(value).__name__}).") from None
            if not np.isfinite(value):
                raise ValueError(f"Parameter {name!r} of {self.name} must be finite, got {value}.")
            vals[name] = value
        return np.array([vals[p.name] for p in self.parameters], dtype=float)

    def parameter_table(self) -> str:
        """Markdown table of the parameters (name, meaning, unit, default)."""
        rows = ["| symbol | meaning | unit | default |", "|---|---|---|---|"]
        rows += [f"| `{p.name}` | {p.description} | {p.unit} | {p.default:g} |" for p in self.parameters]
        return "\n".join(rows)

    # --- equations of motion ----------------------------------------------------------------
    @property
    def eom(self):
        """The equations of motion (:class:`course_lib.eom.EOM`), formed once and cached."""
        if self._eom is None:
            from ..eom import EOM
            self._eom = EOM.from_system(self.system, parameters=[p.symbol for p in self.parameters],
                                        inputs=self.inputs,
                                        kinetic_energy=lambda: self.kinetic_energy,
                                        potential_energy=lambda: self.potential_energy,
                                        name=self.name)
        return self._eom

    def variant(self, **changes) -> "Model":
        """The same family rebuilt with some options changed (e.g. ``angles="absolute"``)."""
        if self.builder is None:
            raise TypeError(f"{self.name} was not built by a catalogue function; it has no variants.")
        return self.builder(**{**self.options, **changes})

    def __repr__(self):
        return (f"<Model {self.name}: q = {list(self.q)}, {len(self.parameters)} parameters, "
                f"inputs = {list(self.inputs)}>")
