"""Keep one slow optional import out of the course's own processes: jsonschema's IRI checker.

JupyterLab's jupyter-events installs jsonschema with its "format-nongpl" extra, whose
``rfc3987-syntax`` builds an Earley parser of RFC 3987 when it is imported: 7.6 s of CPU on the
course machine, paid by every process that imports nbformat (each pytest process and pytest-xdist
worker, nbval, ``course grade``, ``course exercises``), i.e. most of a test collection. jsonschema
imports it only to check strings of format "iri" / "iri-reference", which no notebook schema
uses; marking the module absent (a ``None`` entry in ``sys.modules``, the documented way to make
an import fail) makes jsonschema leave out that one checker, nothing else.

Only the course's own tool processes do this -- the pytest plugin (``-p
course_lib._fastimport`` in pyproject.toml's addopts, loaded before nbval imports nbformat),
:func:`course_lib.cli.main` and the instructor's side (importing :mod:`course_lib.grading`,
whose spawned pool workers would pay it each) -- never ``import course_lib`` in a student's
kernel; and nothing changes in a process that has imported jsonschema already. Written by hand
because no setting of jsonschema or pip leaves an installed extra unimported.
"""
from __future__ import annotations

import sys

__all__ = ["skip_iri_format_checker"]


def skip_iri_format_checker() -> bool:
    """Mark ``rfc3987_syntax`` absent unless jsonschema or it is already imported; True if done."""
    if "jsonschema" in sys.modules or sys.modules.get("rfc3987_syntax") is not None:
        return False
    sys.modules["rfc3987_syntax"] = None
    return True


# loaded as a pytest plugin (-p course_lib._fastimport): before any other plugin imports nbformat
skip_iri_format_checker()
