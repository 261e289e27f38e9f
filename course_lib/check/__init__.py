"""Student-facing answer checks: is an answer right, and if not, what is wrong in physical terms.

``import course_lib as cl`` then, in a notebook::

    cl.check.mass_matrix(M, model, question="q2", points=2)   # M: the student's matrix
    cl.check.forcing(f, model)
    cl.check.kinetic_energy(T, model); cl.check.potential_energy(V, model)
    cl.check.equations(eqs, model)          # any order, sign, scaling of the same equations
    cl.check.linearization((A, B), model, equilibrium={"theta1": sp.pi})
    cl.check.compare(expected, actual)      # any two expressions or matrices

Each returns a :class:`CheckResult` (status ``pass``/``fail``/``unanswered``/``invalid``, the wrong
entries, a message and a physical diagnosis) that renders as a short block in JupyterLab, and
never raises. Calls with ``question=`` are recorded in :data:`REGISTRY`; :func:`verdict` is the
pure function the grader uses to recompute every verdict in its own process.

Modules: :mod:`.normalize` (reading answers), :mod:`.evaluate` (numeric engine),
:mod:`.sampling` (where answers are evaluated), :mod:`.compare` (equivalence),
:mod:`.reference` (a model's values and its mutations'), :mod:`.diagnose` (what is wrong),
:mod:`.questions` and :mod:`.dynamics` (the model-aware checks), :mod:`.result`,
:mod:`.registry`. The mistakes themselves are catalogued with the models, in
:mod:`course_lib.models.mutations`.
"""
from .compare import compare
from .questions import (equations, forcing, kinetic_energy, linearization, mass_matrix,
                        model_from_spec, model_spec, potential_energy, verdict, KINDS)
from .registry import REGISTRY, clear
from .result import CheckFailed, CheckResult, hidden_checks

__all__ = ["compare", "mass_matrix", "forcing", "kinetic_energy", "potential_energy",
           "equations", "linearization", "verdict", "model_from_spec", "model_spec", "KINDS",
           "CheckResult", "CheckFailed", "REGISTRY", "clear", "hidden_checks"]
