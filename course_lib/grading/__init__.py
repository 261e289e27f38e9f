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
2. :mod:`.execute` runs each submission in a fresh, confined kernel (:mod:`.kernels`,
   :mod:`._sandbox`) in its own temporary folder holding only that notebook, with per-cell and
   per-notebook time limits, a memory limit and an output cap, and reads each answer out as
   data (:mod:`._export`), after the student's own check cell where there is one.
3. :mod:`.verdict` parses that data under a whitelist (:mod:`.wire`; no ``eval``, no
   ``sympify`` of anything from the kernel) and recomputes every verdict in the grader's process
   with :func:`course_lib.check.verdict` -- the function behind the checks the student ran.
4. :mod:`.submission` turns all of it into a record with a status (``graded`` or ``needs
   review`` with reasons); :mod:`.report` writes records, feedback and the gradebook
   atomically; :mod:`.batch` runs submissions in parallel (a process pool, or a Dask cluster),
   resumes an interrupted batch and skips what is graded.

What a notebook can and cannot do
---------------------------------
Nothing done inside the kernel decides a grade: not monkeypatching SymPy, NumPy or
``course_lib``, not editing or deleting check cells, not printing fake results, not answering
with a string of code (text is never evaluated), not a forged export (it is parsed as data, and
an answer forged as data is just an answer). What the confinement adds, where the OS allows it
(recorded per student under ``sandbox``): no network, no reading outside the Python
installation, the ``course_lib`` package and its own folder (so not ``solutions/``, not other
submissions, not the output folder), no signals to the grader, no capabilities when the grader
runs as root, bounded memory, CPU time and file size. Not isolated: the kernel can read the
Python installation and the course package (which are public), list folder names, use the CPU
for its time budget, and as root it still owns root's files in the read-only folders. Without
Landlock (Linux < 5.13, macOS) files readable by the grader's user are readable by the kernel --
grades stay correct, since reference answers are computed in the grader and the solution folder
is only ever read by the grader.
"""
from .assignment import Assignment, AssignmentError, Question, load_assignment
from .batch import BatchSummary, discover, grade_batch
from .kernels import KernelFactory, Limits
from .submission import GRADER_VERSION, grade_submission
from .verdict import QuestionVerdict, judge

__all__ = ["Assignment", "AssignmentError", "Question", "load_assignment", "BatchSummary",
           "discover", "grade_batch", "KernelFactory", "Limits", "GRADER_VERSION",
           "grade_submission", "QuestionVerdict", "judge"]
