"""The pieces every provider of mistakes uses: :class:`Mutation`, combinations, wording.

See :mod:`course_lib.models.mutations` for what a mutation is and how the checks use it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import sympy as sp

from ...symbols import to_plain

__all__ = ["Mutation", "combine", "KINDS", "DYNAMIC", "Words", "plain_name", "plain_subs",
           "trig_angles"]

KINDS = frozenset({"mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations",
                   "linearization", "gravity", "coriolis", "output"})
DYNAMIC = frozenset({"forcing", "equations", "linearization", "output"})
_KINETIC = ("M", "Cor", "Cen", "Mc")
_GRAVITY = ("G", "V", "Glin", "V2")


@dataclass(frozen=True)
class Mutation:
    """One wrong model, and how its pieces follow from the right one.

    Attributes
    ----------
    key : str
        Stable identifier, e.g. ``"no_inertia[2]"``.
    title : str
        What the wrong model is, completing "your answer matches the model in which ...".
    explanation : str
        Why it is wrong, in the student's terms.
    family : str
        Kind of mistake (``"inertia"``, ``"gravity"``, ``"trig"``, ...); combinations pair
        mutations of different families.
    subs : dict of str to sympy.Expr
        Substitutions (by name) applied to every piece; evaluated simultaneously.
    piece_subs : dict of str to dict
        Substitutions applied to some pieces only.
    transform : callable or None
        ``transform(pieces, env) -> dict`` of replaced piece values; ``pieces[name]`` gives the
        (mutated) values, ``env`` the sample values of every symbol by name.
    source : dict
        Options of ``model.variant(...)`` whose pieces to use instead of the model's.
    kinds : frozenset of str
        The checks for which the mutation is a plausible mistake.
    combinable : bool
        Whether it takes part in pairs of mistakes.
    linear : str or None
        A mistake in the linearization step itself (``"no_mass_inverse"``, ``"interleaved"``).
    provider : str
        The entry of :data:`PROVIDERS` the mistake belongs to (``"core"``: any mechanism).
    coordinate_map : tuple of tuple of float or None
        For a ``source`` variant that is the same physics in other coordinates: P with
        ``q = P q_variant`` (the checks then transform instead of deriving the variant).
    """

    key: str
    title: str
    explanation: str
    family: str
    subs: dict = field(default_factory=dict)
    piece_subs: dict = field(default_factory=dict)
    transform: Callable | None = None
    source: dict = field(default_factory=dict)
    kinds: frozenset = KINDS
    combinable: bool = False
    linear: str | None = None
    provider: str = "core"
    coordinate_map: tuple | None = None


def plain_name(x) -> str:
    """The plain name of a symbol or a function of time (``theta1(t)`` -> ``"theta1"``)."""
    if isinstance(x, str):
        return x
    return str(to_plain(x))


def plain_subs(mapping) -> dict:
    """A substitution with plain names for keys and SymPy values."""
    return {plain_name(k): sp.sympify(v) for k, v in mapping.items()}


def _symbols(x) -> list:
    """The parameter symbols of a link attribute (a symbol, a tensor given as a sequence)."""
    if x is None:
        return []
    if isinstance(x, sp.Symbol):
        return [x]
    if isinstance(x, sp.Basic):
        return sorted(x.free_symbols, key=lambda s: s.name)
    try:
        return [s for item in x for s in _symbols(item)]
    except TypeError:
        return []


def combine(first: Mutation, second: Mutation) -> Mutation | None:
    """Both mistakes at once, or None when they cannot be combined (same family or symbols).

    Examples
    --------
    >>> from course_lib.models import single_pendulum
    >>> from course_lib.models.mutations import catalogue
    >>> found = {m.key: m for m in catalogue(single_pendulum())}
    >>> combine(found["point_mass[1]"], found["gravity_sign"]).key
    'point_mass[1]+gravity_sign'
    >>> combine(found["point_mass[1]"], found["no_inertia[1]"]) is None
    True
    """
    if first.family == second.family or (first.source and second.source):
        return None
    if set(first.subs) & set(second.subs):
        return None
    pieces = {}
    for ps in (first.piece_subs, second.piece_subs):
        for piece, subs in ps.items():
            if set(pieces.get(piece, {})) & set(subs):
                return None
            pieces[piece] = {**pieces.get(piece, {}), **subs}
    t1, t2 = first.transform, second.transform
    if t1 and t2:
        def transform(P, env, t1=t1, t2=t2):
            over = dict(t1(P, env))
            return {**over, **t2(P.overlay(over), env)}
    else:
        transform = t1 or t2
    return Mutation(key=f"{first.key}+{second.key}", title=f"{first.title}, and {second.title}",
                    explanation=f"{first.explanation} Also: {second.explanation}",
                    family=f"{first.family}+{second.family}", subs={**first.subs, **second.subs},
                    piece_subs=pieces, transform=transform,
                    source=first.source or second.source, kinds=first.kinds & second.kinds,
                    linear=first.linear or second.linear,
                    coordinate_map=first.coordinate_map or second.coordinate_map,
                    provider=first.provider if first.provider != "core" else second.provider)


# --- wording helpers ----------------------------------------------------------------------
class Words:
    """Names and phrases of one model, for the explanations."""

    def __init__(self, model):
        eom = model.eom
        self.model = model
        self.eom = eom
        self.n = eom.n
        self.q = [plain_name(q) for q in eom.q]
        self.rate = [plain_name(u) for u in eom.u]
        self.single = len(model.links) == 1
        self._M = eom.mass_matrix
        self._T_plain = None

    def in_mass_matrix(self, symbol) -> bool:
        return any(e.has(symbol) for e in self._M)

    def in_potential(self, symbol) -> bool:
        V = self.eom.potential_energy
        return V is not None and V.has(symbol)

    def link(self, i):
        return "the link" if self.single else f"link {i}"

    def Link(self, i):
        return "The link" if self.single else f"Link {i}"

    def entries_with(self, symbols) -> str:
        if self.n == 1:
            return "M"
        found = [f"M[{r}, {c}]" for r in range(self.n) for c in range(r, self.n)
                 if any(self._M[r, c].has(s) for s in symbols)]
        if not found:
            return "M"
        return found[0] if len(found) == 1 else ", ".join(found[:-1]) + " and " + found[-1]

    @property
    def _T(self):
        if self._T_plain is None:  # T costs as much as the EOM for long chains: only if needed
            T = self.eom.kinetic_energy
            self._T_plain = to_plain(T) if T is not None else False
        return self._T_plain or None

    def _planar_rate(self, inertia):
        """The angular rate ``w = c . q'`` that a scalar inertia multiplies (``I w**2 / 2`` in
        T), read off ``dM/dI = c c^T`` when that is a constant rank-one matrix (a body turning
        about a fixed axis): cheaper than forming and factoring T."""
        D = sp.Matrix(self.n, self.n, [e.diff(inertia) if e.has(inertia) else sp.S.Zero
                                        for e in self._M])
        if any(e.free_symbols for e in D):
            return None
        k = next((i for i in range(self.n) if D[i, i] > 0), None)
        if k is None:
            return None
        c = [D[k, j] / sp.sqrt(D[k, k]) for j in range(self.n)]
        if any(D[i, j] != c[i] * c[j] for i in range(self.n) for j in range(self.n)):
            return None
        w = sum((ci * sp.Symbol(r) for ci, r in zip(c, self.rate, strict=True)), sp.S.Zero)
        return str(-w if w.could_extract_minus_sign() else w)

    def angular_rate(self, inertia) -> str | None:
        """The angular rate that multiplies a scalar inertia in T (``theta1_dot + theta2_dot``)."""
        if not isinstance(inertia, sp.Symbol):
            return None
        try:
            found = self._planar_rate(inertia)
        except Exception:  # noqa: BLE001 - wording only: fall back to T
            found = None
        if found is not None:
            return found
        if self._T is None:
            return None
        try:
            coeff = sp.factor(2 * self._T.diff(inertia))
        except Exception:  # noqa: BLE001 - wording only
            return None
        if coeff.is_Pow and coeff.exp == 2:
            return str(coeff.base)
        return None

    def coordinate_index(self, coordinate):
        name = plain_name(coordinate)
        return self.q.index(name) if name in self.q else None


def _square(text):
    return f"{text}**2" if text.isidentifier() else f"({text})**2"


def trig_angles(eom) -> list:
    """The coordinates that enter through trigonometric functions (angles)."""
    found = set()
    exprs = list(eom.mass_matrix) + list(eom.forcing)
    if eom.potential_energy is not None:
        exprs.append(eom.potential_energy)
    arguments = set()
    for e in exprs:
        arguments |= {f.args[0] for f in e.atoms(sp.sin, sp.cos)}
    for q in eom.q:
        if any(arg.has(q) for arg in arguments):
            found.add(q)
    return [str(to_plain(q)) for q in eom.q if q in found]


