"""Instructor side: batch-grade submitted notebooks safely, fast, and with nothing lost.

``course grade SUBMISSIONS --assignment solutions/NN_topic.ipynb --out DIR`` (see
:mod:`.cli`), or from Python::

    from course_lib.grading import grade_batch
    grade_batch("submissions/", "solutions/02_double_pendulum.ipynb", "grades/02")

How a grade is made
-------------------
1. :mod:`.assignment` reads the solution notebook, the single source of the exercise: its check
   calls (question ids, the check, the answer variable) and, by running it once, the check
   records, points, hidden flags and expected values. The solution must pass its own checks.
2. :mod:`.execute` runs each submission in a fresh kernel (:mod:`.kernels`) inside its own
   sandbox (:mod:`.sandbox`: bubblewrap; the kernel is forked from a template that imported the
   libraries once in that worker's sandbox, which is wiped between kernels, :mod:`.template`),
   in a temporary folder holding only that notebook,
   with per-cell and per-notebook time limits, a memory limit and an output cap, and reads
   each answer out as data (:mod:`._export`), after the student's own check cell where there
   is one.
3. :mod:`.verdict` parses that data under a whitelist (:mod:`.wire`; no ``eval``, no
   ``sympify`` of anything from the kernel) and recomputes every verdict in the grader's process
   with :func:`course_lib.check.verdict` -- the function behind the checks the student ran;
   :mod:`.provenance` flags passing answers taken from the library.
4. :mod:`.submission` turns all of it into a record with a status (``graded`` or ``needs
   review`` with reasons; a notebook of another assignment is ``wrong-assignment``);
   :mod:`.report` writes records, feedback and the gradebook atomically; :mod:`.batch` runs
   submissions in parallel (a process pool, or a Dask cluster), resumes an interrupted batch and
   skips what is graded. :mod:`.selftest` (``course grade --check-sandbox``) tries the
   isolation on this machine.

What a notebook can and cannot do
---------------------------------
Nothing done inside the kernel decides a grade: not monkeypatching SymPy, NumPy or
``course_lib``, not editing or deleting check cells, not printing fake results, not answering
with a string of code (text is never evaluated), not a forged export (it is parsed as data, and
an answer forged as data is just an answer). What the sandbox adds (named in the batch summary
and in every record under ``sandbox``): a kernel sees only its own processes, has no network
and no way to another kernel's or the grader's sockets, sees only the Python installation, the
``course_lib`` package and its own folder (so not ``solutions/``, not other submissions, not
the output folder), can write only its own folder, holds no capabilities when the grader runs
as root, and every process it starts dies with it; memory, CPU time and file size are bounded.
Not isolated: the kernel can read the Python installation and the course package (which are
public) and use the CPU for its time budget. Where no sandbox tool works, kernels get resource
limits only, and a batch grades one submission at a time unless the instructor accepts the risk
(``--unsandboxed-parallel``); grades stay correct either way, since reference answers are
computed in the grader.
"""
from .._fastimport import skip_iri_format_checker

skip_iri_format_checker()   # before nbformat: 7.6 s less per grading process (course_lib._fastimport)
from .assignment import Assignment, AssignmentError, Question, load_assignment
from .batch import BatchSummary, discover, grade_batch
from .kernels import KernelFactory, Limits
from .sandbox import Sandbox, SandboxUnavailable, find_sandbox
from .selftest import SandboxReport, check_sandbox
from .submission import GRADER_VERSION, grade_submission
from .verdict import QuestionVerdict, judge

__all__ = ["Assignment", "AssignmentError", "Question", "load_assignment", "BatchSummary",
           "discover", "grade_batch", "KernelFactory", "Limits", "GRADER_VERSION",
           "grade_submission", "QuestionVerdict", "judge", "Sandbox", "SandboxUnavailable",
           "find_sandbox", "SandboxReport", "check_sandbox"]
