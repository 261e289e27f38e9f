"""The registry (course_lib.models.catalogue): every model once, tags that are true, one list.

The model-generic tests choose their models by tag, so a wrong tag would run a test on a model
it does not describe, or quietly leave a family out. Each tag is checked here against the built
model itself (its points, topology, constraints, inputs and parameter roles), for every entry.
The public names (``cl.<name>``, ``cl.models.<name>`` and its ``__all__``) and the grader's
whitelist are read from the registry; here they are checked to agree with it.
"""
from __future__ import annotations

import numpy as np
import pytest

import course_lib as cl
from course_lib import families
from course_lib.check.kinds import model_from_spec
from course_lib.grading import provenance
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
        reg.add("flying", cl.single_pendulum, "planar flying", family="pendulum")
    assert "flying" not in reg.CATALOGUE


# --- one list: the public names and the whitelist read the registry -----------------------------
def test_public_names_whitelist_and_registry_agree():
    public = reg.public()
    assert list(public) == list(reg.builders()) + list(reg.HELPERS)
    for name, function in public.items():
        assert getattr(cl, name) is function and getattr(cl.models, name) is function, name
        assert name in cl.__all__ and name in cl.models.__all__, name
    lower = {n for n in cl.models.__all__ if n[:1].islower()}
    assert lower == set(public) == provenance._builders()
    assert {"three_rrr", "three_prr", "three_rpr", "four_bar", "vehicle", "single_pendulum",
            "double_pendulum", "pendulum_chain", "furuta_pendulum"} <= set(reg.builders())
    for key, entry in reg.CATALOGUE.items():
        spec = {"builder": entry.name, "options": entry.options}
        assert type(model_from_spec(spec)) is type(entry.build()), key


@pytest.mark.parametrize("name", ["os.system", "Model", "catalogue", "", None, "__import__"])
def test_a_bad_spec_name_is_refused_with_the_valid_names(name):
    with pytest.raises(ValueError, match="is not a model of course_lib.models") as err:
        model_from_spec({"builder": name})
    assert "(known: " + ", ".join(sorted(reg.public())) + ")" in str(err.value)


def test_each_public_name_is_the_builder_of_one_family():
    by_name = {}
    for key, entry in reg.CATALOGUE.items():
        by_name.setdefault(entry.name, set()).add((entry.builder, entry.family))
        assert entry.family in {f.NAME for f in families.families()}, key
    assert all(len(owners) == 1 for owners in by_name.values()), by_name
    assert set(by_name) == set(reg.builders())
    assert len({id(b) for b in reg.builders().values()}) == len(reg.builders())
    assert not set(reg.HELPERS) & set(reg.builders())
    assert reg.HELPERS["vehicle_dae"][1] == "vehicle"


def test_registration_is_idempotent_and_refuses_a_second_owner():
    before = dict(reg.CATALOGUE), dict(reg.HELPERS)
    families.register_all()
    assert (dict(reg.CATALOGUE), dict(reg.HELPERS)) == before
    with pytest.raises(ValueError, match="registered already"):
        reg.add("single", cl.double_pendulum, "planar chain conservative", family="pendulum")

    def four_bar():
        """Not the four-bar: a second function under a taken public name."""

    with pytest.raises(ValueError, match="taken already"):
        reg.add("impostor", four_bar, "planar", family="x")
    with pytest.raises(ValueError, match="taken already"):
        reg.add_helper(four_bar, family="x")
    assert (dict(reg.CATALOGUE), dict(reg.HELPERS)) == before
