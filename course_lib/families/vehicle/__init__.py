"""The vehicle in a turn (stage 07): the 3-DOF yaw-roll-lateral model and what belongs to it.

* :mod:`.model` -- :func:`vehicle`, :func:`vehicle_dae` (its Newton-Euler DAE), the paper's
  steering angles :data:`PAPER_STEERING`;
* :mod:`.check` -- the stage's numeric answers of the ``quantity`` check (roll gain, steady yaw
  rate, the raw DAE's rank) with their plausible wrong values;
* :mod:`.mutations` -- the vehicle provider's mistakes (heights and the track confused).

:func:`register` adds the quantities and the mistakes to the core's tables. The old import paths
(``course_lib.models.vehicle``, ``course_lib.check.vehicle``,
``course_lib.models.mutations.vehicle``) re-export from here.
"""
from __future__ import annotations

from .model import PAPER_STEERING, TYRES, WHEELS, vehicle, vehicle_dae

__all__ = ["NAME", "register", "vehicle", "vehicle_dae", "PAPER_STEERING", "TYRES", "WHEELS"]

NAME = "vehicle"


def register() -> None:
    """Add the vehicle's quantities and its provider of mistakes to the generic tables."""
    # in the function: see course_lib.families.families (the core is loaded by now)
    from ...check.analysis import QUANTITIES
    from ...models.mutations import register_provider
    from . import check, mutations
    QUANTITIES.update(check.QUANTITIES)
    register_provider("vehicle", about="wheeled vehicles (nonholonomic constraints)",
                      families=mutations.FAMILIES, mistakes=mutations.vehicle_mutations)
