"""THE registry of the course's models: every model once, with the family that registered it.

Each entry is an id, a builder (a catalogue function such as
:func:`course_lib.models.double_pendulum`) with its options, tags saying what the model is, and
the family whose ``register()`` added it (docs/LAYOUT.md, "The registry"). Everything that must
know the models reads this one table instead of keeping its own list: the public names
``cl.<builder>`` and ``cl.models.<builder>`` (:func:`publish`), the grader's whitelist
(:func:`course_lib.check.kinds.model_from_spec`, :func:`builder`), the builders the grader's
provenance recognises, and the model-generic tests (``tests/conftest.py``)::

    >>> from course_lib.models.catalogue import CATALOGUE, builders, ids
    >>> ids("closed-loop")
    ['four-bar', '3-RRR', '3-PRR', '3-RPR']
    >>> CATALOGUE["double-relative"].build().name
    'double pendulum (relative angles)'
    >>> CATALOGUE["3-RRR"].family, CATALOGUE["3-RRR"].name
    ('platforms', 'three_rrr')
    >>> list(builders())[:3]
    ['single_pendulum', 'double_pendulum', 'pendulum_chain']

This module imports no family: the entries arrive by each family's ``register()``
(:func:`course_lib.families.register_all`, run by ``import course_lib``) through :func:`add`.
A builder is public once, under its own ``__name__``; a family may make a helper public beside
its builders (:func:`add_helper`: the vehicle's ``vehicle_dae``).

Tags (``tests/test_catalogue.py`` checks every tag against the built model, so a tag cannot
claim what the model is not):

=============  ========================================================================
tag            the model ...
=============  ========================================================================
planar         has 2-D points (x, y), drawn in the plane
spatial        has 3-D points
chain          is an open serial chain of links (``topology`` "serial_chain")
closed-loop    has holonomic constraints between its coordinates (four-bar, platforms)
parallel       is a parallel platform (``topology`` "parallel_platform")
vehicle        is the vehicle in a turn (rolling constraints, tyres)
actuated       has inputs (a torque, a motor voltage, steering)
friction       has a parameter of role "friction"
conservative   has neither friction nor a motor (whose back-emf damps), nor tyres: ``Q = 0``
=============  ========================================================================
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Entry", "CATALOGUE", "HELPERS", "TAGS", "add", "add_helper", "builder", "builders",
           "ids", "public", "publish", "extend", "ready"]

TAGS = ("planar", "spatial", "chain", "closed-loop", "parallel", "vehicle", "actuated",
        "friction", "conservative")


@dataclass(frozen=True)
class Entry:
    """One model of the catalogue: how to build it, what it is, and who registered it."""

    builder: Callable
    options: dict = field(default_factory=dict)
    tags: frozenset = frozenset()
    family: str = ""

    @property
    def name(self) -> str:
        """The builder's public name (``cl.<name>``, ``cl.models.<name>``, a spec's builder)."""
        return self.builder.__name__

    def build(self):
        """A new model of this entry (models are not shared: build once and keep it)."""
        return self.builder(**self.options)


#: id -> Entry: every configuration of a catalogue model that the course uses, in the order the
#: families register (course_lib.families.families()).
CATALOGUE: dict = {}
#: public name -> (function, family): what a family makes public beside its builders.
HELPERS: dict = {}


def add(key: str, builder: Callable, tags: str, *, family: str, **options) -> Entry:
    """Register the entry ``key`` (a family's ``register()`` calls this; idempotent).

    ``tags`` is a space-separated string of :data:`TAGS`. Registering the same entry again
    changes nothing; another entry under a taken id, or another function under a taken public
    name, raises ``ValueError``.
    """
    entry = Entry(builder, options, frozenset(tags.split()), family)
    unknown = entry.tags - set(TAGS)
    if unknown:
        raise ValueError(f"unknown catalogue tags {sorted(unknown)}; the tags are {TAGS}.")
    if CATALOGUE.get(key, entry) != entry:
        raise ValueError(f"catalogue entry {key!r} is registered already, by the "
                         f"{CATALOGUE[key].family} family.")
    _claim(entry.name, builder, family)
    CATALOGUE[key] = entry
    return entry


def add_helper(function: Callable, *, family: str) -> None:
    """Make ``function`` public under its own name beside the builders (idempotent)."""
    _claim(function.__name__, function, family)
    HELPERS[function.__name__] = (function, family)


#: a family's additions to a table of a higher floor not loaded yet: table -> {family: fill}
_WAITING: dict = {}
#: the tables of higher floors loaded so far: name -> the table
_READY: dict = {}


def extend(table: str, fill: Callable[[dict], None], *, family: str) -> None:
    """Have ``fill(target)`` add ``family``'s entries to the table called ``table``.

    For tables that stand on a higher floor than the families' ``register()`` may load at
    import (the check engine's ``"quantities"``, :data:`course_lib.check.analysis.QUANTITIES`,
    loads with the first check): ``fill`` runs now if the table is loaded, else when its module
    calls :func:`ready`. Idempotent per (table, family), as ``register()`` must be.
    """
    if not callable(fill):
        raise TypeError(f"extend({table!r}, ...): fill must be a function of the table, "
                        f"got {type(fill).__name__} (registering the {family} family).")
    if table in _READY:
        fill(_READY[table])
    else:
        _WAITING.setdefault(table, {})[family] = fill


def ready(table: str, target: dict) -> None:
    """The module holding ``table`` has loaded it (``target``): run the waiting fills, in order."""
    _READY[table] = target
    for fill in _WAITING.pop(table, {}).values():
        fill(target)


def _claim(name, function, family):
    taken = public().get(name)
    if taken is not None and taken is not function:
        raise ValueError(f"the public name {name!r} is taken already by another function "
                         f"(registering the {family} family).")


def builders() -> dict:
    """Public name -> builder, once per builder, in the catalogue's order."""
    return {entry.name: entry.builder for entry in CATALOGUE.values()}


def public() -> dict:
    """Every public name of the registry: the builders, then the families' helpers."""
    return {**builders(), **{name: function for name, (function, _) in HELPERS.items()}}


def builder(name) -> Callable:
    """The public function ``name`` of the registry (the grader's whitelist).

    Examples
    --------
    >>> builder("four_bar").__name__
    'four_bar'
    >>> builder("os.system")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: 'os.system' is not a model of course_lib.models (known: double_pendulum, ...).
    """
    names = public()
    if not isinstance(name, str) or name not in names:
        raise ValueError(f"{name!r} is not a model of course_lib.models "
                         f"(known: {', '.join(sorted(names))}).")
    return names[name]


def publish(namespace: dict) -> None:
    """Bind every public name of the registry in a module's ``namespace`` and its ``__all__``.

    The face does it for ``course_lib`` and ``course_lib.models`` once the families registered.
    """
    names = public()
    namespace.update(names)
    listed = namespace.setdefault("__all__", [])
    listed += [name for name in names if name not in listed]


def ids(*tags) -> list:
    """The ids of the entries that carry every one of ``tags``, in the catalogue's order."""
    unknown = set(tags) - set(TAGS)
    if unknown:
        raise ValueError(f"no catalogue entry is tagged {sorted(unknown)}; the tags are "
                         f"{list(TAGS)}.")
    return [key for key, entry in CATALOGUE.items() if set(tags) <= entry.tags]
