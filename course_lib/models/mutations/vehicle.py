"""The old door of the vehicle's mistakes: they live in :mod:`course_lib.families.vehicle.mutations`."""
from ...families.vehicle.mutations import FAMILIES, vehicle_mutations

__all__ = ["vehicle_mutations", "FAMILIES"]
