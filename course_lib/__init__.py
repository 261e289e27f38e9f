"""course_lib: helper library of the course on automatic generation of equations of motion.

Import it in notebooks as ``import course_lib as cl``.
"""
from . import check, codegen, models
from .eom import EOM, lagrange
from .models import double_pendulum, furuta_pendulum, pendulum_chain, single_pendulum
from .simulate import SimulationError, SimulationResult, simulate
from .symbols import to_dynamic, to_plain

__version__ = "0.1.0"
__all__ = ["check", "codegen", "models", "EOM", "lagrange", "single_pendulum", "double_pendulum", "pendulum_chain", "furuta_pendulum",
           "to_plain", "to_dynamic", "simulate", "SimulationResult", "SimulationError"]
