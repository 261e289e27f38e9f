"""course_lib: helper library of the course on automatic generation of equations of motion.

Import it in notebooks as ``import course_lib as cl``.

What every notebook needs is loaded here: the models (and the registry the families fill), the
equations of motion, simulation, state space, linearization and the symbols' helpers. The rest
loads on first use through the module's ``__getattr__`` (PEP 562): the check engine
(``cl.check``, some 30 modules), code generation (``cl.codegen``, which pulls in sympy's C
printers) and the notebooks' and stages' extras in :data:`_LAZY`. Each lazy module is imported by
a plain ``from . import name`` in :func:`_load`, so the dependency stays visible to
``tests/test_layering.py`` (which reads imports with :mod:`ast`), and
``benchmarks/bench_import.py`` measures what it saves.
"""
from . import linear, models, roundoff
from .linear import linearize
from .eom import EOM, lagrange
from .simulate import SimulationError, SimulationResult, simulate
from .statespace import StateSpace, statespace
from .symbols import to_dynamic, to_plain
from . import families as _families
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

#: the submodules loaded on first use (``cl.<name>``), with why each is not loaded at import
_LAZY = {
    "check": "the check engine: about 30 modules, loaded by a notebook's first check",
    "codegen": "sympy's C printers and the emitters, loaded by the first compiled build",
    "viz": "matplotlib and ipywidgets",
    "notebooks": "nbformat",
    "control": "python-control is slow to import",
    "realtime": "stage 06's real-time loop",
    "platform_dynamics": "stage 04",
    "independent": "Pinocchio beside the generated EOM",
    "dae": "stage 07", "solvers": "stage 07",
}


def _load(name):
    """Import the submodule ``name`` of :data:`_LAZY` (one plain import each: see the docstring)."""
    if name == "check":
        from . import check as module
    elif name == "codegen":
        from . import codegen as module
    elif name == "viz":
        from . import viz as module
    elif name == "notebooks":
        from . import notebooks as module
    elif name == "control":
        from . import control as module
    elif name == "realtime":
        from . import realtime as module
    elif name == "platform_dynamics":
        from . import platform_dynamics as module
    elif name == "independent":
        from . import independent as module
    elif name == "dae":
        from . import dae as module
    else:
        from . import solvers as module
    return module


_LOADING: set = set()


def __getattr__(name):
    # `from . import name` in _load asks this module for `name` first: while it loads, the
    # answer is "no such attribute", and the import system then imports the submodule
    if name in _LAZY and name not in _LOADING:
        _LOADING.add(name)
        try:
            module = _load(name)
        finally:
            _LOADING.discard(name)
        globals()[name] = module
        return module
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ += ["control", "realtime", "platform_dynamics", "dae", "solvers", "independent"]
