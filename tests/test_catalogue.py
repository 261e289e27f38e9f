"""The catalogue's registry (course_lib.models.catalogue): every model once, and tags that are true.

The model-generic tests choose their models by tag, so a wrong tag would run a test on a model
it does not describe, or quietly leave a family out. Each tag is checked here against the built
model itself (its points, topology, constraints, inputs and parameter roles), for every entry.
"""
from __future__ import annotations

import numpy as np
import pytest

from course_lib.models import catalogue as reg
from course_lib.models.base import ROLES, TOPOLOGIES


def tags_of(model) -> set:
    """The tags a model deserves, read off the model (not off the registry)."""
    dims = {len(xy) for xy in model.points.values()}
    holonomic = list(getattr(model.system, "holonomic_constraints", []) or [])
    friction = bool(model.parameters_with_role("friction"))
    motor = bool(model.parameters_with_role("motor"))
    found = {"planar"} if dims == {2} else {"spatial"} if dims == {3} else set()
    found |= {"chain"} if "serial_chain" in model.topology else set()
    found |= {"closed-loop"} if holonomic else set()
    found |= {"parallel"} if "parallel_platform" in model.topology else set()
    found |= {"vehicle"} if "vehicle" in model.topology else set()
    found |= {"actuated"} if model.inputs else set()
    found |= {"friction"} if friction else set()
    found |= {"conservative"} if not (friction or motor or "vehicle" in model.topology) else set()
    return found


@pytest.mark.parametrize("key", list(reg.CATALOGUE))
def test_every_tag_is_true_of_the_model(catalogue, key):
    model = catalogue[key]
    assert reg.CATALOGUE[key].tags == tags_of(model), (key, sorted(tags_of(model)))


@pytest.mark.parametrize("key", list(reg.CATALOGUE))
def test_every_model_declares_what_the_course_relies_on(catalogue, key):
    model = catalogue[key]
    assert model.topology and set(model.topology) <= set(TOPOLOGIES)
    assert all(p.role in ROLES and p.unit is not None for p in model.parameters), key
    p = model.parameter_values()
    assert p.shape == (len(model.parameters),) and np.isfinite(p).all()
    assert len(model.coordinates) == len(model.q)


def test_every_family_is_in_the_catalogue():
    families = {tag for entry in reg.CATALOGUE.values() for tag in entry.tags}
    assert {"chain", "spatial", "closed-loop", "parallel", "vehicle"} <= families
    assert reg.ids("closed-loop", "parallel") == ["3-RRR", "3-PRR", "3-RPR"]


def test_unknown_tags_are_refused_with_the_list():
    with pytest.raises(ValueError, match="the tags are"):
        reg.ids("wheeled")
    with pytest.raises(ValueError, match="unknown catalogue tags"):
        reg._entry(reg.single_pendulum, "planar flying")
