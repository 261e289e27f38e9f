"""Fixtures shared by the test files: the model catalogue, and the solutions executed once.

The model catalogue
-------------------
The model-generic tests run over the library's registry,
:data:`course_lib.models.catalogue.CATALOGUE` (an id, the builder with its options, and tags
saying what the model is, and the family that registered it; tests/test_catalogue.py checks
every tag against the model). A new model is added once, by its family's ``register()``
(``catalogue.add``), and every test that takes the ``catalogue_model`` fixture runs on it,
every family included (pendulums, Furuta, four-bar, platforms, vehicle). Use::

    def test_something(catalogue_model):                 # every entry
        ...

    @pytest.mark.catalogue("planar", "conservative")     # only entries with all these tags
    def test_other(catalogue_model, catalogue_key):      # catalogue_key: the entry's id
        ...

    def test_by_name(catalogue):                         # one entry, by id
        model = catalogue["furuta-motor"]

Models are built once per test session (their ``eom`` is cached on them): do not modify them;
build your own with ``catalogue.build(key)`` if a test must.

Tags: see :mod:`course_lib.models.catalogue` (``planar``, ``spatial``, ``chain``,
``closed-loop``, ``parallel``, ``vehicle``, ``actuated``, ``friction``, ``conservative``).

The solutions, executed once
----------------------------
``solution_records(stem)`` gives the records of every check a solution ran (``question``,
``kind``, ``status``, ``score``, ...), read from nbval's run of the solution when the suite runs
nbval (see the root conftest.py), else from one nbclient execution per session.
``solution_assignment(stem)`` gives the grader's :class:`~course_lib.grading.Assignment` built
from the solution (one execution per session; it raises unless the grader's own verdict passes
every answer), cached in ``assignment_cache`` -- grading tests that load the same solution with
``cache_dir=assignment_cache`` reuse it instead of executing the solution again.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

from course_lib.models import catalogue as catalogue_registry
from course_lib.models.catalogue import CATALOGUE

ROOT = Path(__file__).resolve().parents[1]


def catalogue_ids(*tags) -> list[str]:
    """The ids of the entries that carry every one of ``tags`` (the library's registry)."""
    return catalogue_registry.ids(*tags)


class Catalogue:
    """The catalogue's models by id, each built once per session (``catalogue["single"]``)."""

    def __init__(self):
        self._built = {}

    def __getitem__(self, key):
        if key not in CATALOGUE:
            raise KeyError(f"no catalogue entry {key!r}; the entries are {sorted(CATALOGUE)}.")
        if key not in self._built:
            self._built[key] = CATALOGUE[key].build()
        return self._built[key]

    def build(self, key):
        """A fresh model of entry ``key`` (for a test that modifies it)."""
        return CATALOGUE[key].build()

    def ids(self, *tags):
        return catalogue_ids(*tags)

    def tags(self, key):
        return CATALOGUE[key].tags


_CATALOGUE = Catalogue()


def pytest_generate_tests(metafunc):
    if "catalogue_key" in metafunc.fixturenames:
        marker = metafunc.definition.get_closest_marker("catalogue")
        ids = catalogue_ids(*(marker.args if marker else ()))
        metafunc.parametrize("catalogue_key", ids, scope="session")


@pytest.fixture(scope="session")
def pin():
    """Pinocchio, the independent rigid-body code the models are cross-checked against.

    One of course_lib's dependencies (``pin``); without it only the tests that take this fixture skip,
    with the reason, not their whole modules.
    """
    return pytest.importorskip("pinocchio", reason="Pinocchio is not installed (pip install pin, "
                                                   "a test extra): the cross-check against an "
                                                   "independent rigid-body code is skipped")


@pytest.fixture(scope="session")
def catalogue() -> Catalogue:
    """The catalogue's models by id, built once per session."""
    return _CATALOGUE


@pytest.fixture(scope="session")
def catalogue_model(catalogue_key):
    """Each model of the catalogue (restricted by ``@pytest.mark.catalogue(*tags)``)."""
    return _CATALOGUE[catalogue_key]


# --- a model with a length coordinate (no catalogue model has one yet) -------------------------
@pytest.fixture(scope="session")
def cart_pole():
    """A pendulum on a cart that slides along N.x, built with sympy's joints, no declarations.

    Its coordinates, ``x`` (PrismaticJoint, a length) and ``theta`` (PinJoint, an angle), are
    left for the Model to infer; points ``O``, ``cart``, ``tip`` are planar (x, y).
    """
    import sympy as sp
    from sympy.physics import mechanics as me

    from course_lib.models.base import Model, Parameter, newtonian_system

    system, ground = newtonian_system()
    N = ground.frame
    M, m, L, g = sp.symbols("M m L g")
    x, theta, v, w = me.dynamicsymbols("x theta v omega")
    C = me.ReferenceFrame("C")
    Cc = me.Point("Cc")
    cart = me.RigidBody("cart", Cc, C, M, (me.inertia(C, 0, 0, 0), Cc))
    bob = me.Particle("bob", me.Point("B"), m)
    pole_frame = me.ReferenceFrame("P")
    slider = me.PrismaticJoint("slider", ground, cart, coordinates=x, speeds=v, joint_axis=N.x)
    pin = me.PinJoint("pin", cart, bob, coordinates=theta, speeds=w, child_point=L * pole_frame.y,
                      child_interframe=pole_frame, joint_axis=N.z)
    system.add_joints(slider, pin)
    system.apply_uniform_gravity(-g * N.y)
    rates = {v: x.diff(), w: theta.diff()}
    tip = bob.masscenter.pos_from(ground.masscenter)
    params = (Parameter(M, "mass of the cart", "kg", 1.0), Parameter(m, "mass of the bob", "kg", 0.2),
              Parameter(L, "length of the pole", "m", 0.5),
              Parameter(g, "gravitational acceleration", "m/s^2", 9.81))
    derived = dict(
        kinetic_energy=lambda: (cart.kinetic_energy(N) + bob.kinetic_energy(N)).xreplace(rates),
        potential_energy=lambda: m * g * tip.dot(N.y),
        points={"O": (sp.S.Zero, sp.S.Zero), "cart": (x, sp.S.Zero),
                "tip": (tip.dot(N.x), tip.dot(N.y))})
    return Model(name="cart-pole (test fixture)", system=system, parameters=params,
                 derived=derived, gravity=g)


# --- the solutions, executed once ----------------------------------------------------------
@pytest.fixture(scope="session")
def course_copy(tmp_path_factory) -> Path:
    """A copy of solutions/ and exercises/: notebooks run there, never in the repository."""
    root = tmp_path_factory.mktemp("course")
    for folder in ("solutions", "exercises"):
        shutil.copytree(ROOT / folder, root / folder)
    return root


@pytest.fixture(scope="session")
def run_notebook(registry_report):
    """``run(nb, folder) -> records``: execute ``nb`` in place in a fresh kernel in ``folder``.

    Returns the records of every check the notebook called with a question id (what
    ``course_lib.check.REGISTRY`` holds at the end); raises if a cell errors.
    """
    import nbformat
    from nbclient import NotebookClient

    def run(nb, folder, *, timeout=120):
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / "registry.json"
            nb.cells.append(nbformat.v4.new_code_cell(registry_report.format(path=str(target))))
            env_backend = os.environ.pop("MPLBACKEND", None)    # leaks into kernels: breaks inline
            try:
                NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                               resources={"metadata": {"path": str(folder)}}).execute()
            finally:
                if env_backend is not None:
                    os.environ["MPLBACKEND"] = env_backend
            return json.loads(target.read_text(encoding="utf-8"))
    return run


@pytest.fixture(scope="session")
def solution_records(course_copy, run_notebook, nbval_records_dir):
    """``get(stem) -> records`` of ``solutions/<stem>.ipynb``: nbval's run, else one execution."""
    from course_lib import notebooks as nbs
    cache = {}

    def get(stem):
        if stem not in cache:
            saved = nbval_records_dir / f"{stem}.json"
            if saved.is_file():
                cache[stem] = json.loads(saved.read_text(encoding="utf-8"))
            else:
                path = course_copy / "solutions" / f"{stem}.ipynb"
                cache[stem] = run_notebook(nbs.strip_outputs(nbs.read_notebook(path)),
                                           path.parent)
        return cache[stem]
    return get


@pytest.fixture(scope="session")
def assignment_cache(tmp_path_factory) -> Path:
    """``cache_dir`` for :func:`course_lib.grading.load_assignment`, shared by the session."""
    return tmp_path_factory.mktemp("assignments")


@pytest.fixture(scope="session")
def solution_assignment(course_copy, assignment_cache):
    """``get(stem) -> Assignment`` built by the grader from ``solutions/<stem>.ipynb`` (cached)."""
    from course_lib import grading
    cache = {}

    def get(stem):
        if stem not in cache:
            cache[stem] = grading.load_assignment(course_copy / "solutions" / f"{stem}.ipynb",
                                                  cache_dir=assignment_cache)
        return cache[stem]
    return get
