"""The families not moved into a folder of their own yet, registered from this one place.

Until its move (docs/LAYOUT.md, "Order of the remaining moves") each family below keeps its
builders where they are and registers its catalogue entries from here, so that the registry
(:mod:`course_lib.models.catalogue`) has one source of truth. A move replaces the family's
stand-in here by the ``register()`` of its folder:

* :data:`PENDULUM` -- ``models/pendulum.py``, step 5 (pendulum chains);
* :data:`FURUTA` -- ``models/furuta.py``, step 4 (Furuta);
* :data:`FOUR_BAR` -- ``models/four_bar.py``, step 6 (four-bar);
* :data:`PLATFORMS` -- ``models/parallel.py``, step 7 (platforms).

Each registers its entries of the catalogue and its provider of mistakes (``models/mutations/``
``chain.py``, ``spatial.py``, ``closed_loop.py``, ``parallel_platform.py``), each at the place
of the mistakes' order where the aggregator called it by hand before.
"""
from __future__ import annotations

from types import SimpleNamespace

from ..models.catalogue import add, extend
from ..models.four_bar import four_bar
from ..models.furuta import furuta_pendulum
from ..models.mutations import chain, closed_loop, contribute, parallel_platform, \
    register_provider, spatial
from ..models.parallel import three_prr, three_rpr, three_rrr
from ..models.pendulum import double_pendulum, pendulum_chain, single_pendulum

__all__ = ["PENDULUM", "FURUTA", "FOUR_BAR", "PLATFORMS"]


def _pendulum() -> None:
    family = "pendulum"
    add("single", single_pendulum, "planar chain conservative", family=family)
    add("single-friction-torque", single_pendulum, "planar chain friction actuated",
        family=family, friction=True, torque=True)
    add("double-relative", double_pendulum, "planar chain conservative", family=family)
    add("double-absolute-friction-torque", double_pendulum, "planar chain friction actuated",
        family=family, angles="absolute", friction=True, torque=True)
    add("chain3-relative-friction", pendulum_chain, "planar chain friction", family=family,
        n=3, friction=True)
    add("chain3-absolute-torque", pendulum_chain, "planar chain conservative actuated",
        family=family, n=3, angles="absolute", torque=True)
    register_provider("serial_chain", families=chain.FAMILIES,
                      about="links in series from a fixed base, each turning about the joint "
                            "before it")
    # for every model: chain.py writes the core's mistakes of a body's inertia and weight in
    # terms of links beside the chain's own (each kept by the provider its key belongs to)
    contribute("serial_chain", chain.inertia_mutations, place="inertia", every_model=True)
    contribute("serial_chain", chain.gravity_mutations, place="gravity", every_model=True)


def _furuta() -> None:
    family = "furuta"
    add("furuta-motor", furuta_pendulum, "spatial chain friction actuated", family=family)
    add("furuta-motor-gear", furuta_pendulum, "spatial chain friction actuated", family=family,
        gear=True)
    add("furuta-torque-frictionless", furuta_pendulum, "spatial chain conservative actuated",
        family=family, actuator="torque", friction=False)
    add("furuta-free", furuta_pendulum, "spatial chain conservative", family=family,
        actuator=None, friction=False)
    register_provider("spatial", families=spatial.FAMILIES,
                      about="bodies turning about more than one axis (full inertia tensors)")
    contribute("spatial", spatial.spatial_mutations, place="inertia")   # after the chain's


def _four_bar() -> None:
    add("four-bar", four_bar, "planar closed-loop actuated conservative", family="four_bar")
    register_provider("closed_loop", families=closed_loop.FAMILIES,
                      about="closed kinematic loops (dependent coordinates, constraints)")
    contribute("closed_loop", lambda W, model: closed_loop.closed_loop_mutations(model, W))


def _platforms() -> None:
    for key, build in (("3-RRR", three_rrr), ("3-PRR", three_prr), ("3-RPR", three_rpr)):
        add(key, build, "planar closed-loop parallel actuated conservative", family="platforms")
    register_provider("parallel_platform", about="a platform carried by several legs",
                      families=parallel_platform.FAMILIES)
    contribute("parallel_platform", parallel_platform.platform_mutations)
    # stage 04's free-response time joins the check engine's table when it loads (the first
    # check), as the vehicle's quantities do
    extend("quantities", _platform_quantities, family="platforms")


def _platform_quantities(table: dict) -> None:
    from ..check import platform_dynamics as checks
    table.update(checks.QUANTITIES)


#: the stand-ins, each with the NAME and register() a family's folder has
PENDULUM = SimpleNamespace(NAME="pendulum", register=_pendulum)
FURUTA = SimpleNamespace(NAME="furuta", register=_furuta)
FOUR_BAR = SimpleNamespace(NAME="four_bar", register=_four_bar)
PLATFORMS = SimpleNamespace(NAME="platforms", register=_platforms)
