"""The mechanism families: one folder each, holding what is particular to the family.

A family's folder holds its model builders, and as far as it has them its kinematics, dynamics,
check kinds and quantities, mistakes (a provider of :mod:`course_lib.models.mutations`) and
pictures, and one ``register()`` that adds them to the generic tables of the core, which imports
no family (docs/LAYOUT.md). :func:`register_all` runs when ``course_lib`` is imported.

Moved so far: :mod:`.vehicle`. The others still live in ``models/``, ``kinematics/``,
``check/`` and ``viz/`` and move one at a time (docs/LAYOUT.md, "Order of the remaining moves");
until then :mod:`.unmoved` registers their catalogue entries, one stand-in per family.
"""
from __future__ import annotations

__all__ = ["families", "register_all"]


def families() -> tuple:
    """The family packages, in the order they register (that of their tables' entries).

    Examples
    --------
    >>> [f.NAME for f in families()]
    ['pendulum', 'furuta', 'four_bar', 'platforms', 'vehicle']
    """
    # in a function: the check engine still loads the model list while it loads (docs/LAYOUT.md,
    # KNOWN_UPWARD of tests/test_layering.py), so a family's check module can only be imported
    # once the core is loaded
    from . import vehicle
    from .unmoved import FOUR_BAR, FURUTA, PENDULUM, PLATFORMS
    return (PENDULUM, FURUTA, FOUR_BAR, PLATFORMS, vehicle)


def register_all() -> None:
    """Register every family (idempotent: a second call changes nothing)."""
    for family in families():
        family.register()
