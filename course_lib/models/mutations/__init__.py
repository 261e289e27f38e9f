"""The catalogue of plausible mistakes: mutated versions of a model's equations of motion.

When a student's mass matrix, forcing, energy or equations are wrong, the checks look here for
the mistake they match: each :class:`Mutation` describes, in the physics of the model, a wrong
model ("link 2 has no rotational inertia", "gravity acts the wrong way", "absolute instead of
relative angles") and how to obtain its equations from the right ones. :func:`catalogue` builds
the list for any model of :mod:`course_lib.models` from its nouns -- ``model.links`` (mass,
inertia, centre-of-mass distance and length of each link), ``model.gravity``, the coordinates,
inputs and friction of ``model.eom``, and ``model.variant(...)`` -- so a new model gets its
diagnoses for free. Nothing here is written per model.

A mutation is expressed on the *physical split* of the equations, the pieces::

    M q'' = forcing,    forcing = Cor + Fr + Act - G

========  =============  ==================================================================
piece     shape          meaning
========  =============  ==================================================================
``M``     (n, n, N)      mass matrix
``Cor``   (n, N)         Coriolis and centrifugal forces on the right-hand side, ``-C(q, q') q'``
``Cen``   (n, N)         the centrifugal part of ``Cor`` (squares of single rates)
``G``     (n, N)         gravity and other configuration forces, on the left-hand side
``Fr``    (n, N)         friction (the part of the forcing odd in the rates)
``Act``   (n, N)         actuation ``B r``
``T``     (N,)           kinetic energy (``q'^T M q' / 2`` when the model is scleronomic)
``V``     (N,)           potential energy
``Glin``  (n, N)         ``G`` linearized about ``q = 0`` (small angles)
``V2``    (N,)           ``V`` to second order about ``q = 0``
``Mc``    (n, n, N)      the part of ``M`` that does not depend on the configuration
========  =============  ==================================================================

(N is the number of sample points; :mod:`course_lib.check.reference` evaluates the pieces
numerically.) A mutation combines three cheap operations:

* ``subs``: substitute parameters or coordinates everywhere (``I2 -> 0``, ``g -> -g``,
  ``a2 -> L2``, ``theta1 -> theta1 + pi/2``);
* ``piece_subs``: substitute in some pieces only (``a1 -> 0`` in the kinetic pieces but not in
  gravity: the parallel-axis term missing);
* ``transform``: recombine piece values (drop ``Cor``, double ``M``, use ``Glin`` for ``G``);

or takes its pieces from a variant of the model (``source={"angles": "absolute"}``), which costs
one derivation of the variant, done once and cached.
"""
from __future__ import annotations

from dataclasses import replace

from .base import KINDS, Mutation, Words, combine, plain_subs
from .core import core_mutations

__all__ = ["Mutation", "catalogue", "combine", "providers", "register_provider", "contribute",
           "KINDS", "PLACES", "PROVIDERS"]

#: Who contributes which mistakes. ``core`` applies to every model (gravity, signs, inputs,
#: friction, the Coriolis terms, the factor 1/2 of T, trigonometry, small angles, the order of
#: the coordinates, a body's inertia or weight forgotten); the others only to the models whose
#: ``Model.topology`` names them, because their stories are told in the terms of that topology
#: (joints in series, a link's end, relative angles). A model that declares none of them gets the
#: core mistakes and otherwise the entry-level message, never another topology's story. The
#: families add theirs with :func:`register_provider` (``import course_lib`` registers them).
PROVIDERS = {"core": {"about": "any mechanism", "families": ()}}
_PROVIDER_OF = {}
#: Where a contribution stands in :func:`catalogue`'s order, most classic first: a body's
#: inertia, then gravity and the angle convention, then the core's own mistakes (Coriolis, the
#: energies, signs and loads, trigonometry, the order of the coordinates), then the mechanism's.
PLACES = ("inertia", "gravity", "core", "mechanism")


#: place -> [(provider, every model?, function(W, model) -> [Mutation, ...]), ...], in the order
#: of registration within a place (:func:`contribute`)
_CONTRIBUTIONS = {place: [] for place in PLACES}
_CONTRIBUTIONS["core"].append(("core", True, core_mutations))


def register_provider(name, *, about, families, mistakes=None) -> None:
    """Add a family's provider of mistakes (the ``register()`` protocol of docs/LAYOUT.md).

    ``families`` are the keys of its mistakes (without ``[i]``); ``mistakes(model)``, when given,
    returns them for a model whose ``topology`` names ``name``, after the core's (place
    ``"mechanism"``, in the order of registration; :func:`contribute` for another place).
    Registering again replaces the entry.
    """
    PROVIDERS[name] = {"about": about, "families": tuple(families)}
    _PROVIDER_OF.update({family: name for family in families})
    if mistakes is not None:
        contribute(name, lambda W, model: mistakes(model))


def contribute(provider, function, *, place="mechanism", every_model=False) -> None:
    """Add ``function(W, model) -> [Mutation, ...]`` of ``provider`` at ``place`` of the order.

    It runs for the models whose topology names ``provider``, or for every model when
    ``every_model`` (its mistakes are then kept by the provider their key belongs to). A second
    contribution of the same provider at the same place replaces the first.
    """
    if place not in PLACES:
        raise ValueError(f"unknown place {place!r} of the mistakes' order; the places are "
                         f"{PLACES}.")
    rows = _CONTRIBUTIONS[place]
    row = (provider, every_model, function)
    mine = [i for i, (name, _, _) in enumerate(rows) if name == provider]
    if mine:
        rows[mine[0]] = row
    else:
        rows.append(row)


def _provider_of(key):
    family = key.split("[")[0]
    family = family[:-4] if family.endswith("_all") else family
    return _PROVIDER_OF.get(family, "core")


def providers(model) -> tuple:
    """The providers of mistakes that apply to ``model``: ``core`` and its declared topology.

    Examples
    --------
    >>> from course_lib.models import double_pendulum
    >>> providers(double_pendulum())
    ('core', 'serial_chain')
    """
    declared = getattr(model, "topology", ()) or ()
    declared = (declared,) if isinstance(declared, str) else tuple(declared)
    return ("core",) + tuple(t for t in declared if t in PROVIDERS and t != "core")


def catalogue(model) -> tuple:
    """The plausible mistakes for ``model``, most classic first.

    Parameters
    ----------
    model : course_lib.models.Model

    Returns
    -------
    tuple of Mutation

    Examples
    --------
    >>> from course_lib.models import double_pendulum
    >>> from course_lib.models.mutations import catalogue
    >>> found = {m.key: m for m in catalogue(double_pendulum())}
    >>> print(found["inertia_diag_only[2]"].title)  # doctest: +NORMALIZE_WHITESPACE
    the rotational inertia I2 of link 2 multiplies theta2_dot**2 alone (it appears only in
    M[1, 1])
    >>> print(found["no_inertia[2]"].explanation)  # doctest: +NORMALIZE_WHITESPACE
    Link 2 is a compound body: besides its mass m2 it has a moment of inertia I2 about its centre
    of mass, and its rotation at the angular rate theta1_dot + theta2_dot adds
    I2*(theta1_dot + theta2_dot)**2/2 to the kinetic energy, so I2 appears in M[0, 0], M[0, 1]
    and M[1, 1].
    """
    W = Words(model)
    active = set(providers(model))
    out = []
    for place in PLACES:
        for provider, every_model, function in _CONTRIBUTIONS[place]:
            if every_model or provider in active:
                out += function(W, model)
    normalised = []
    for mut in out:
        provider = _provider_of(mut.key)
        if provider not in active:
            continue
        pieces = {p: plain_subs(s) for p, s in mut.piece_subs.items()}
        normalised.append(replace(mut, subs=plain_subs(mut.subs), provider=provider,
                                  piece_subs=pieces))
    return tuple(normalised)
