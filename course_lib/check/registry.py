"""The record of the checks a notebook ran with a question id, for the grader.

Every check called with ``question="id"`` appends (or, when the cell is re-run, replaces) one
plain-data record in :data:`REGISTRY`. The grader executes the *solution* notebook and reads these
records to learn the assignment: which question runs which check, on which model or expected
expression, for how many points, visible or hidden. It then recomputes each verdict in its own
process with :func:`course_lib.check.verdict` from the record and the student's exported answer,
so nothing executed in the student's kernel decides a grade.

A record::

    {"question": "q2", "kind": "mass_matrix", "points": 2, "hidden": False,
     "model": {"builder": "double_pendulum", "options": {"angles": "relative", ...}},
     "options": {},                # the check's keyword options (plain data)
     "status": "pass", "score": 2.0}

For :func:`course_lib.check.compare` the record has ``"expected"`` (``sympy.srepr`` of the
expected answer) instead of ``"model"``.

The records are also the notebook's memory of what the student already got right:
:func:`passed_quantities` lists the quantities (T, V, M, G, the forcing) whose visible check
passed, and a later check's diagnosis never blames one of them (a right V is not "gravity acts
the wrong way" in the equations built from it). The grader keeps the same list from its own
verdicts, in the order of the assignment (:func:`course_lib.grading.submission`), so the
diagnosis it records is the one the student saw.
"""
from __future__ import annotations

__all__ = ["REGISTRY", "record", "clear", "passed_quantities", "VOUCHING", "VOUCHED_FOR"]

#: The records of the checks run with a question id, in the order first run.
REGISTRY: list = []


def _plain(value):
    """Options as JSON-able data (numbers, strings, lists, dicts); other values as str."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def record(result, *, kind, spec, options):
    """Store the record of ``result`` (a CheckResult with a question id) in REGISTRY."""
    if result.question is None:
        return None
    entry = {"question": result.question, "kind": kind, "points": result.points,
             "hidden": result.hidden, **spec, "options": _plain(dict(options)),
             "status": result.status, "score": result.score}
    for i, old in enumerate(REGISTRY):
        if old["question"] == result.question:
            REGISTRY[i] = entry
            break
    else:
        REGISTRY.append(entry)
    return entry


def clear():
    """Forget every record (e.g. between notebooks in one process)."""
    REGISTRY.clear()


#: The kinds whose pass vouches for a quantity that later answers are derived from.
VOUCHING = ("kinetic_energy", "potential_energy", "mass_matrix", "gravity", "forcing")
#: The kinds whose answers are derived from those quantities (symbolically, in the notebook);
#: a number from a simulation or a formula (a period, poles, a gain) may come from another
#: model than the student's own T and V, so nothing is vouched for it.
VOUCHED_FOR = ("equations", "forcing", "mass_matrix", "gravity", "coriolis", "linearization",
               "kinetic_energy", "potential_energy", "augmented_mass_matrix",
               "reduced_mass_matrix", "crank_torque")


def passed_quantities(records=None, *, exclude=None) -> list:
    """``[{"kind", "model"}]`` of the visible checks of :data:`VOUCHING` kinds that passed.

    ``records``: REGISTRY (default) or the grader's own list of the same shape; ``exclude``:
    the question being checked (its own earlier verdict vouches for nothing).
    """
    records = REGISTRY if records is None else records
    out = []
    for r in records:
        if r.get("status") != "pass" or r.get("kind") not in VOUCHING or r.get("hidden") \
                or r.get("question") == exclude or not isinstance(r.get("model"), dict):
            continue
        item = {"kind": r["kind"], "model": r["model"]}
        if item not in out:
            out.append(item)
    return out
