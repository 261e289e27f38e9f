"""Grade a folder of submissions: in parallel, resumable, on one machine or on a Dask cluster.

:func:`grade_batch` finds the submissions (:func:`discover`: one notebook per student, or one
folder per student), skips those already graded (same notebook bytes, same assignment, same
grader version) unless ``regrade``, and grades the others

* in this process (:func:`_run_local`): what depends only on the assignment (the grader's
  imports, the check references of its models, the kernel factory and its font cache) is made
  once per batch; ``workers`` threads each drive one kernel at a time, forked from a warm
  template in that thread's own sandbox (:mod:`.template`), while the main thread reads the
  next submissions and judges each finished run -- so the next kernel runs while the last one
  is judged, even with one worker. (Until issue 23 this was a process pool: every worker
  process imported everything and built the references again, and on two loaded cores two
  workers were no faster than one while costing 24 % more CPU.)

The sandbox (:func:`~.sandbox.find_sandbox`) is chosen once, here;
without one that isolates kernels the batch grades one submission at a time (it says so on
stderr), unless the instructor passes ``unsandboxed_parallel``.
* or, with ``dask_address``, as tasks on a running ``distributed`` cluster: the notebook bytes
  travel with the task and the record comes back, so workers need no shared file system.

Only the process that called :func:`grade_batch` writes, and each record is written the moment
it arrives (atomically, :mod:`.report`): a killed batch loses no finished grade, and running the
same command again resumes it. At the end (also of a batch interrupted) the gradebook and the
class report (``report.html``, :mod:`.classreport`) are written from the same records. A
submission whose grading fails (a grader bug) is recorded as ``grader-error``; the batch goes on.
"""
from __future__ import annotations

import atexit
import hashlib
import json
import os
import queue
import re
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from .assignment import Assignment, load_assignment
from .kernels import KernelFactory, Limits
from .manual import carry, template_csv
from .sandbox import Sandbox, find_sandbox
from .report import feedback_markdown, gradebook_text, write_atomic, write_json
from .provenance import POLICIES
from .execute import run_submission
from .submission import (GRADER_VERSION, MAX_BYTES, Pending, finish_submission,
                         grade_submission, start_submission)

__all__ = ["Submission", "discover", "grade_batch", "BatchSummary", "grade_remote"]


@dataclass(frozen=True)
class Submission:
    """One student's submission: ``path`` to the notebook (None with a ``problem``)."""

    student: str
    path: Path | None
    problem: tuple | None = None


@dataclass
class BatchSummary:
    """What a batch did."""

    total: int = 0
    graded: int = 0
    skipped: int = 0
    needs_review: int = 0
    out: Path | None = None
    students: list = field(default_factory=list)
    sandbox: str = ""
    workers: int = 1
    kernels: str = ""

    def text(self) -> str:
        return (f"{self.total} submission(s): {self.graded} graded now, {self.skipped} already "
                f"graded (skipped), {self.needs_review} need review. Gradebook: "
                f"{self.out / 'gradebook.csv' if self.out else '-'}\n"
                f"Sandbox: {self.sandbox}; {self.workers} at a time"
                + (f"; {self.kernels}." if self.kernels else "."))


def _notebooks(folder: Path):
    real = folder.resolve()
    return sorted(p for p in folder.rglob("*.ipynb")
                  if p.is_file() and not any(part.startswith(".") for part in
                                             p.relative_to(folder).parts)
                  and (p.is_symlink() or p.resolve().is_relative_to(real)))


def discover(path, assignment_name: str = "") -> list:
    """The submissions under ``path``: ``*.ipynb`` files (student = file stem) and folders
    (student = folder name, the notebook inside it: the only one, or the one named like the
    assignment)."""
    path = Path(path)
    if path.is_file():
        return [Submission(path.stem, path)]
    if not path.is_dir():
        raise FileNotFoundError(f"no submissions at {path}")
    out = []
    for entry in sorted(path.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_symlink() and entry.is_dir():
            out.append(Submission(entry.name, None, (
                "unreadable-notebook", "the student folder is a symbolic link; it was not "
                                       "followed")))
        elif entry.is_file() and entry.suffix == ".ipynb":
            out.append(Submission(entry.stem, entry))
        elif entry.is_dir():
            found = _notebooks(entry)
            named = [p for p in found if p.stem == assignment_name]
            if len(found) == 1 or len(named) == 1:
                out.append(Submission(entry.name, (named or found)[0]))
            elif not found:
                out.append(Submission(entry.name, None, ("no-notebook",
                                                         "the folder holds no notebook")))
            else:
                out.append(Submission(entry.name, None, (
                    "no-notebook", f"the folder holds {len(found)} notebooks and none is named "
                                   f"{assignment_name}.ipynb: "
                                   + ", ".join(p.name for p in found[:5]))))
    return out


def safe_name(student: str) -> str:
    """A file name for a student id (unsafe characters replaced, collisions made unique).

    Examples
    --------
    >>> safe_name("alice"), safe_name("Bob Smith")
    ('alice', 'Bob_Smith-d6ceae')
    """
    name = re.sub(r"[^A-Za-z0-9._@+-]", "_", student).strip(".") or "student"
    if name != student:
        name += "-" + hashlib.sha1(student.encode()).hexdigest()[:6]
    return name[:120]


# --- what every kernel's grader shares ---------------------------------------------------
def _warm(assignment):
    """Build the models the checks need once per worker (not per submission)."""
    try:
        from ..check import model_from_spec
        from ..check.reference import reference
        for spec in _models(assignment):
            reference(model_from_spec(spec))
    except Exception:  # noqa: BLE001 - warming is an optimisation only
        pass


def _models(assignment):
    specs = []
    for q in assignment.questions:
        if q.model and q.model not in specs:
            specs.append(q.model)
    return specs


def _clear_registry():
    try:
        from .. import check
        check.clear()
    except Exception:  # noqa: BLE001
        pass


_REMOTE: dict = {}


def grade_remote(assignment_data, limits, sandbox, student, filename, data, problem, *,
                 copied="review", unsandboxed_parallel=False, warm=None):
    """The Dask task: grade one submission on a worker; returns its record.

    The worker process keeps its kernel factory and the assignment between tasks, and chooses
    its own sandbox (``sandbox``: a name of :func:`~.sandbox.find_sandbox`). Without a
    confining sandbox its tasks run one at a time, unless ``unsandboxed_parallel``.
    """
    import contextlib
    import threading
    lock = _REMOTE.setdefault("lock", threading.Lock())
    with lock:
        key = (assignment_data["sha256"], limits, sandbox, warm)
        if _REMOTE.get("key") != key:
            if "factory" in _REMOTE:
                _REMOTE["factory"].close()
            assignment = Assignment.from_dict(assignment_data)
            _REMOTE.update(key=key, assignment=assignment,
                           factory=KernelFactory(limits, sandbox=sandbox, warm=warm,
                                                 warm_models=_models(assignment)))
            atexit.register(_REMOTE["factory"].close)
            _warm(assignment)
        assignment, factory = _REMOTE["assignment"], _REMOTE["factory"]
    alone = not factory.sandbox.confined and not unsandboxed_parallel
    serial = _REMOTE.setdefault("serial", threading.Lock())
    with serial if alone else contextlib.nullcontext():
        return grade_submission(student, data, assignment, factory, limits, filename=filename,
                                problem=problem, copied=copied)


# --- the batch -------------------------------------------------------------------------------
def _load_record(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _job(sub: Submission):
    """``(student, file name, bytes, problem)``: what a worker needs to grade a submission."""
    if sub.path is None:
        return sub.student, "", b"", sub.problem
    try:
        if sub.path.is_symlink():  # e.g. a link to the solution notebook, in an unpacked archive
            return sub.student, sub.path.name, b"", (
                "unreadable-notebook", "the submission is a symbolic link, not a notebook file; "
                                       "it was not followed")
        size = sub.path.stat().st_size
        if size > MAX_BYTES:
            return sub.student, sub.path.name, b"", (
                "too-large", f"the notebook is {size / 1e6:.0f} MB, more than "
                             f"{MAX_BYTES / 1e6:.0f} MB")
        return sub.student, sub.path.name, sub.path.read_bytes(), None
    except OSError as exc:
        return sub.student, sub.path.name, b"", ("unreadable-notebook",
                                                 f"the file cannot be read: {exc}")


def _error_record(assignment, student, filename, data, message):
    return grade_submission(student, data, assignment, None, None, filename=filename,
                            problem=("grader-error", message))


def grade_batch(submissions, assignment, out, *, workers: int | None = None,
                regrade: bool = False, limits: Limits | None = None,
                dask_address: str | None = None, sandbox: str = "auto",
                unsandboxed_parallel: bool = False, copied: str = "review",
                progress: bool = True, factory: KernelFactory | None = None,
                warm: bool | None = None, kernel_mode: str | None = None) -> BatchSummary:
    """Grade every submission under ``submissions`` against ``assignment`` into ``out``.

    Parameters
    ----------
    submissions : path
        A folder of notebooks and/or student folders, or one notebook.
    assignment : path or Assignment
        The solution notebook (read once and cached in ``out/.cache``).
    out : path
        The output folder (records, feedback, gradebook).
    workers : int, optional
        Parallel submissions; default the number of CPUs. 1 grades in this process.
    regrade : bool
        Grade again what is already graded.
    limits : Limits
    dask_address : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``) to grade on instead.
    sandbox : {"auto", "bwrap", "none"}
        How kernels are confined (:func:`~course_lib.grading.sandbox.find_sandbox`), chosen
        once here and named in the summary. Without a confining sandbox the batch grades one
        submission at a time and says so on stderr, unless ``unsandboxed_parallel``.
    unsandboxed_parallel : bool
        Grade in parallel even without a sandbox (the instructor accepts that one kernel may
        read another's answers).
    copied : {"review", "zero"}
        What an answer copied from the library costs (:mod:`.provenance`): its record needs
        review either way; ``"zero"`` also takes its points.
    progress : bool
        Show a progress bar (tqdm, on stderr).
    factory : KernelFactory, optional
        Kernels to use when grading in this process (``workers=1``), e.g. to reuse one factory
        for several batches; it must protect the same folders.
    warm : bool, optional
        Fork kernels from a pre-imported template inside each worker's sandbox
        (:mod:`.template`); default yes where the sandbox confines kernels. ``False`` starts
        every kernel cold (the route before warm kernels, kept for comparison and as a way out).
    kernel_mode : str, optional
        Deprecated and ignored (kernels are always new processes in their own sandbox).
    """
    limits = limits or Limits()
    if copied not in POLICIES:
        raise ValueError(f"copied must be one of {', '.join(POLICIES)}; got {copied!r}")
    out = Path(out)
    subs_root = Path(submissions)
    if not subs_root.exists():
        raise FileNotFoundError(f"no submissions at {subs_root}")
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(assignment, Assignment):
        assignment_path = Path(assignment)
        assignment = load_assignment(assignment_path, cache_dir=out / ".cache")
        protected = [str(assignment_path.resolve().parent)]
    else:
        protected = [str(Path(assignment.source).resolve().parent)]
    protected += [str(out.resolve()), str(subs_root.resolve())]
    subs = discover(subs_root, assignment.name)
    names = {}
    for s in subs:
        names[s.student] = safe_name(s.student)
    summary = BatchSummary(total=len(subs), out=out, students=[s.student for s in subs])

    todo = []
    for s in subs:
        rec_path = out / "records" / f"{names[s.student]}.json"
        if not regrade and rec_path.exists():
            old = _load_record(rec_path)
            digest = hashlib.sha256(_job(s)[2]).hexdigest()
            if (old and old.get("assignment", {}).get("sha256") == assignment.sha256
                    and old.get("grader", {}).get("version") == GRADER_VERSION
                    and old.get("submission", {}).get("sha256") == digest):
                summary.skipped += 1
                continue
        todo.append(s)

    bar = None
    if progress and todo:
        try:
            from tqdm import tqdm
            bar = tqdm(total=len(todo), unit="notebook", desc="grading", file=sys.stderr)
        except ImportError:  # the bar is a nicety; grading goes on without it
            bar = None

    def save(record):
        carry(out, assignment, record)   # the instructor's manual scores survive a regrade
        write_json(out / "records" / f"{names[record['student']]}.json", record)
        write_atomic(out / "feedback" / f"{names[record['student']]}.md",
                     feedback_markdown(assignment, record))
        summary.graded += 1
        if bar is not None:
            bar.update(1)

    workers = workers or os.cpu_count() or 1
    if not limits.isolate:
        sandbox = "none"
    box = factory.sandbox if factory is not None else find_sandbox(sandbox)
    if not box.confined and workers > 1 and not unsandboxed_parallel and not dask_address:
        print(f"course grade: kernels are not sandboxed here ({box.note or 'sandbox none'}): "
              "grading one submission at a time, so that no kernel has a neighbour to read; "
              "install bubblewrap, or pass --unsandboxed-parallel to accept the risk",
              file=sys.stderr)
        workers = 1
    if warm and not box.confined:
        raise ValueError(f"warm kernels need a sandbox that confines them (bubblewrap); this one "
                         f"is {box.name!r}: pass warm=None or False, or install bubblewrap")
    summary.sandbox, summary.workers = box.describe(), workers
    if factory is not None:
        warm_kernels = factory.warm
    else:
        warm_kernels = box.confined if warm is None else warm
    summary.kernels = ("kernels forked from a warm template in each worker's sandbox"
                       if warm_kernels else "each kernel started cold")
    try:
        if dask_address:
            _run_dask(todo, assignment, limits, sandbox, dask_address, save, copied,
                      unsandboxed_parallel, warm)
        else:
            _run_local(todo, assignment, limits, box, protected, workers, save, factory,
                       copied, warm)
    finally:
        if bar is not None:
            bar.close()
        records = [r for r in (_load_record(out / "records" / f"{names[s.student]}.json")
                               for s in subs) if r is not None]
        write_atomic(out / "gradebook.csv", gradebook_text(assignment, records))
        if assignment.manual:
            write_atomic(out / "manual_template.csv", template_csv(assignment, records))
        _class_report(out, records, assignment)
        summary.needs_review = sum(r["status"] == "needs review" for r in records)
    return summary


def _class_report(out, records, assignment):
    """``out/report.html`` from the same records as the gradebook; a failure here costs no
    grade (it is said on stderr, and ``course grade --report OUT`` builds the file again)."""
    try:
        from .classreport import write_report
        write_report(out, records, assignment=assignment)
    except Exception as exc:  # noqa: BLE001 - the report is derived from what is written
        print(f"course grade: report.html not written ({type(exc).__name__}: {exc}); the "
              f"records and the gradebook are; build it with `course grade --report {out}`",
              file=sys.stderr)


def _run_local(todo, assignment, limits, box: Sandbox, protected, workers, save, factory=None,
               copied="review", warm=None):
    """Grade ``todo`` in this process: ``workers`` threads each drive one kernel at a time
    (the kernels run in their own sandboxes, so they run side by side), while this thread reads
    the next submissions and judges each finished run. Everything that depends only on the
    assignment -- the grader's imports, the check references, the font cache -- is made once
    here and shared; each thread leases its own warm template from the one factory, so two
    kernels graded at the same time are still in two sandboxes. Judging stays on the main
    thread: the symbolic comparisons' time limits are interval timers, which only it has."""
    if not todo:
        return
    own = factory is None
    if own:
        factory = KernelFactory(limits, sandbox=box, protected=protected,
                                warm_models=_models(assignment), warm=warm)
    jobs: queue.Queue = queue.Queue()
    done: queue.Queue = queue.Queue()

    def drive():
        try:
            while (item := jobs.get()) is not None:
                sub, pending = item
                try:
                    done.put((sub, pending, run_submission(pending.nb, pending.plan, factory,
                                                           limits), None))
                except BaseException as exc:  # noqa: BLE001 - reported as the grader's error
                    done.put((sub, pending, None, exc))
        finally:
            factory.drop_loop()

    threads = [threading.Thread(target=drive, name=f"grading-{i}", daemon=True)
               for i in range(workers)]
    try:
        _warm(assignment)
        for thread in threads:
            thread.start()
        pending_subs = iter(todo)
        running = 0

        def feed():
            nonlocal running
            while running < workers:
                sub = next(pending_subs, None)
                if sub is None:
                    return
                student, filename, data, problem = _job(sub)
                started = start_submission(student, data, assignment, filename=filename,
                                           problem=problem)
                if isinstance(started, Pending):
                    jobs.put((sub, started))
                    running += 1
                else:
                    save(started)
        feed()
        while running:
            sub, pending, execution, exc = done.get()
            running -= 1
            feed()  # the next kernel starts while this one is judged
            try:
                if exc is not None:
                    raise exc
                record = finish_submission(pending, execution, assignment, copied=copied)
            except Exception as err:  # noqa: BLE001 - one submission's failure, not the batch's
                student, filename, data, _ = _job(sub)
                record = _error_record(assignment, student, filename, data,
                                       f"the grader failed: {type(err).__name__}: {err}")
            save(record)
            _clear_registry()
    finally:
        for _ in threads:
            jobs.put(None)
        if own:
            factory.close()
        for thread in threads:
            if thread.is_alive():
                thread.join(timeout=10)


def _run_dask(todo, assignment, limits, sandbox, address, save, copied="review",
              unsandboxed_parallel=False, warm=None):
    from distributed import Client, as_completed
    with Client(address) as client:
        data = assignment.to_dict()
        futures = {}
        for s in todo:
            student, filename, content, problem = _job(s)
            fut = client.submit(grade_remote, data, limits, sandbox, student, filename, content,
                                problem, copied=copied,
                                unsandboxed_parallel=unsandboxed_parallel, warm=warm,
                                pure=False,
                                key=f"grade-{safe_name(student)}-"
                                    f"{hashlib.sha1(content).hexdigest()[:8]}")
            futures[fut] = s
        for fut in as_completed(futures):
            s = futures[fut]
            try:
                save(fut.result())
            except Exception as exc:  # noqa: BLE001 - a lost worker, a failed task
                student, filename, content, _ = _job(s)
                save(_error_record(assignment, student, filename, content,
                                   f"the Dask task failed: {type(exc).__name__}: {exc}"))
