"""The old door of the vehicle's quantities: they live in :mod:`course_lib.families.vehicle.check`.

Kept so that ``cl.check.vehicle.roll_gain`` (tutorial 07) and ``from course_lib.check import
vehicle`` keep working (docs/LAYOUT.md, "Old doors stay open"); ``course_lib`` imports it. Any
other name of the module (the helpers tests/test_stage07_claims.py reaches) is handed on too.
"""
from ..families.vehicle import check as _moved
from ..families.vehicle.check import raw_dae_rank, roll_gain, steady_yaw_rate

__all__ = ["roll_gain", "steady_yaw_rate", "raw_dae_rank"]


def __getattr__(name):
    return getattr(_moved, name)
