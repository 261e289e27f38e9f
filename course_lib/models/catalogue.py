"""The registry of the catalogue: every model of the course once, with tags saying what it is.

The catalogue functions (:mod:`course_lib.models.pendulum`, ``four_bar``, ``parallel``,
``furuta``, ``vehicle``) define the models; this registry lists each configuration the course
uses, by id, so that code which must treat *every* model -- the model-generic tests, a benchmark,
a survey in a notebook -- reads one list instead of keeping its own::

    >>> from course_lib.models.catalogue import CATALOGUE, ids
    >>> ids("closed-loop")
    ['four-bar', '3-RRR', '3-PRR', '3-RPR']
    >>> CATALOGUE["double-relative"].build().name
    'double pendulum (relative angles)'

Tags (a new model adds its entry here once; ``tests/test_catalogue.py`` checks every tag
against the built model, so a tag cannot claim what the model is not):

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

from .four_bar import four_bar
from .furuta import furuta_pendulum
from .parallel import three_prr, three_rpr, three_rrr
from .pendulum import double_pendulum, pendulum_chain, single_pendulum
from ..families.vehicle import vehicle

__all__ = ["Entry", "CATALOGUE", "TAGS", "ids"]

TAGS = ("planar", "spatial", "chain", "closed-loop", "parallel", "vehicle", "actuated",
        "friction", "conservative")


@dataclass(frozen=True)
class Entry:
    """One model of the catalogue: how to build it and what it is."""

    builder: Callable
    options: dict = field(default_factory=dict)
    tags: frozenset = frozenset()

    def build(self):
        """A new model of this entry (models are not shared: build once and keep it)."""
        return self.builder(**self.options)


def _entry(builder, tags, **options):
    tags = frozenset(tags.split())
    unknown = tags - set(TAGS)
    if unknown:
        raise ValueError(f"unknown catalogue tags {sorted(unknown)}; the tags are {TAGS}.")
    return Entry(builder, options, tags)


#: id -> Entry: every configuration of a catalogue model that the course uses.
CATALOGUE = {
    "single": _entry(single_pendulum, "planar chain conservative"),
    "single-friction-torque": _entry(single_pendulum, "planar chain friction actuated",
                                     friction=True, torque=True),
    "double-relative": _entry(double_pendulum, "planar chain conservative"),
    "double-absolute-friction-torque": _entry(double_pendulum, "planar chain friction actuated",
                                              angles="absolute", friction=True, torque=True),
    "chain3-relative-friction": _entry(pendulum_chain, "planar chain friction",
                                       n=3, friction=True),
    "chain3-absolute-torque": _entry(pendulum_chain, "planar chain conservative actuated",
                                     n=3, angles="absolute", torque=True),
    "furuta-motor": _entry(furuta_pendulum, "spatial chain friction actuated"),
    "furuta-motor-gear": _entry(furuta_pendulum, "spatial chain friction actuated", gear=True),
    "furuta-torque-frictionless": _entry(furuta_pendulum, "spatial chain conservative actuated",
                                         actuator="torque", friction=False),
    "furuta-free": _entry(furuta_pendulum, "spatial chain conservative",
                          actuator=None, friction=False),
    "four-bar": _entry(four_bar, "planar closed-loop actuated conservative"),
    "3-RRR": _entry(three_rrr, "planar closed-loop parallel actuated conservative"),
    "3-PRR": _entry(three_prr, "planar closed-loop parallel actuated conservative"),
    "3-RPR": _entry(three_rpr, "planar closed-loop parallel actuated conservative"),
    "vehicle": _entry(vehicle, "planar vehicle actuated friction"),
}


def ids(*tags) -> list:
    """The ids of the entries that carry every one of ``tags``, in the catalogue's order."""
    unknown = set(tags) - set(TAGS)
    if unknown:
        raise ValueError(f"no catalogue entry is tagged {sorted(unknown)}; the tags are "
                         f"{list(TAGS)}.")
    return [key for key, entry in CATALOGUE.items() if set(tags) <= entry.tags]
