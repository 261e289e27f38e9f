"""The vehicle in a turn (stage 07): the 3-DOF yaw-roll-lateral model and what belongs to it.

* :mod:`.model` -- :func:`vehicle`, :func:`vehicle_dae` (its Newton-Euler DAE), the paper's
  steering angles :data:`PAPER_STEERING`;
* :mod:`.check` -- the stage's numeric answers of the ``quantity`` check (roll gain, steady yaw
  rate, the raw DAE's rank) with their plausible wrong values;
* :mod:`.mutations` -- the vehicle provider's mistakes (heights and the track confused).

:func:`register` adds the catalogue entry (and ``vehicle_dae`` as a public helper), the
quantities and the mistakes to the core's tables. The old import paths
(``course_lib.models.vehicle``, ``course_lib.check.vehicle``,
``course_lib.models.mutations.vehicle``) re-export from here.
"""
from __future__ import annotations

from .model import PAPER_STEERING, REALISTIC, TYRES, WHEELS, vehicle, vehicle_dae

__all__ = ["NAME", "register", "vehicle", "vehicle_dae", "PAPER_STEERING", "REALISTIC", "TYRES", "WHEELS"]

NAME = "vehicle"


def register() -> None:
    """Add the vehicle's model, quantities and provider of mistakes to the generic tables."""
    # in the function: see course_lib.families.families (the core is loaded by now)
    from ...models.catalogue import add, add_helper, extend
    from ...models.mutations import register_provider
    from . import mutations
    add("vehicle", vehicle, "planar vehicle actuated friction", family=NAME)
    add_helper(vehicle_dae, family=NAME)
    # the quantities join the check engine's table when it loads (the first check), not here
    extend("quantities", _add_quantities, family=NAME)
    register_provider("vehicle", about="wheeled vehicles (nonholonomic constraints)",
                      families=mutations.FAMILIES, mistakes=mutations.vehicle_mutations)


def _add_quantities(table: dict) -> None:
    """Add the vehicle's quantities to the check engine's table (:func:`register` defers it).

    Runs as the check engine loads, whichever way it is first imported; it opens the old door
    ``cl.check.vehicle`` (tutorial 07) at the same moment.
    """
    from . import check
    from ...check import vehicle as _old_door  # noqa: F401 - binds course_lib.check.vehicle
    table.update(check.QUANTITIES)
