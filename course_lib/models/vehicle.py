"""The old door of the vehicle model: it lives in :mod:`course_lib.families.vehicle.model`.

Kept so that ``from course_lib.models.vehicle import PAPER_STEERING`` (notebook 07) and the
tests' imports keep working (docs/LAYOUT.md, "Old doors stay open"); any other name of the
module is handed on too.
"""
from ..families.vehicle import model as _moved
from ..families.vehicle.model import PAPER_STEERING, REALISTIC, TYRES, WHEELS, vehicle, vehicle_dae

__all__ = ["vehicle", "vehicle_dae", "PAPER_STEERING", "REALISTIC", "TYRES", "WHEELS"]


def __getattr__(name):
    return getattr(_moved, name)
