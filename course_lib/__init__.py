"""course_lib: helper library of the course on automatic generation of equations of motion.

Import it in notebooks as ``import course_lib as cl``.
"""
from . import check, codegen, linear, models, roundoff
from .linear import linearize
from .eom import EOM, lagrange
from .simulate import SimulationError, SimulationResult, simulate
from .statespace import StateSpace, statespace
from .symbols import to_dynamic, to_plain
from . import families as _families
from .check import vehicle as _old_door_check_vehicle  # noqa: F401 - cl.check.vehicle (stage 07)
# loaded before the names are bound: a later `from course_lib.models.vehicle import ...` then
# leaves cl.models.vehicle the function (docs/LAYOUT.md, "Old doors stay open")
from .models import vehicle as _old_door_models_vehicle  # noqa: F401
from .models import catalogue as _catalogue

__version__ = "0.1.0"
__all__ = ["check", "codegen", "models", "roundoff", "viz", "notebooks", "linear", "linearize", "EOM", "lagrange",
           "to_plain", "to_dynamic", "simulate", "SimulationResult", "SimulationError",
           "statespace", "StateSpace"]

_families.register_all()   # each family adds its models, kinds, quantities, mistakes to the tables
# one public name per catalogue builder (cl.four_bar, cl.three_rrr, ...), read from the registry,
# here and at cl.models, each added to the module's __all__
_catalogue.publish(vars(models))
_catalogue.publish(globals())


_LAZY_STAGE07 = ("dae", "solvers")   # stage 07: cl.dae, cl.solvers, loaded on first use


def __getattr__(name):
    # viz (matplotlib, ipywidgets) and notebooks (nbformat) load on first use: importing them
    # eagerly adds about half a second to every kernel start, the grader's kernels included.
    if name in ("viz", "notebooks", "control", "realtime", "platform_dynamics",
                "independent") + _LAZY_STAGE07:
        import importlib
        module = importlib.import_module(f"{__name__}.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ += ["control", "realtime"]   # loaded on first use, as viz (python-control is slow to import)
__all__ += ["platform_dynamics"]  # stage 04, loaded on first use
__all__ += ["dae", "solvers"]      # stage 07
__all__ += ["independent"]         # Pinocchio beside the generated EOM, loaded on first use
