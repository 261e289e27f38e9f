"""The catalogue of mechanisms: one module per family, each model defined once.

Every function returns a :class:`~course_lib.models.base.Model` built on
:mod:`sympy.physics.mechanics`; ``model.eom`` gives its equations of motion.
"""
from .base import Model, Parameter, UnknownParameterError
from .four_bar import four_bar
from .furuta import furuta_pendulum
from .parallel import three_prr, three_rpr, three_rrr
from .pendulum import double_pendulum, pendulum_chain, single_pendulum
# through the old door models/vehicle.py, loaded here first: a later `from
# course_lib.models.vehicle import ...` then leaves the name `vehicle` the function
from .vehicle import vehicle, vehicle_dae

__all__ = ["Model", "Parameter", "UnknownParameterError", "single_pendulum", "double_pendulum",
           "pendulum_chain", "furuta_pendulum", "four_bar", "three_rrr", "three_prr", "three_rpr",
           "vehicle", "vehicle_dae"]
