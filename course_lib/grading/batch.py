"""Grade a folder of submissions: in parallel, resumable, on one machine or on a Dask cluster.

:func:`grade_batch` finds the submissions (:func:`discover`: one notebook per student, or one
folder per student), skips those already graded (same notebook bytes, same assignment, same
grader version) unless ``regrade``, and grades the others

* in a process pool sized to the machine (``concurrent.futures``; each worker process keeps one
  kernel factory, so its fork server and its models stay warm across submissions), or in this
  process when ``workers=1``;
* or, with ``dask_address``, as tasks on a running ``distributed`` cluster: the notebook bytes
  travel with the task and the record comes back, so workers need no shared file system.

Only the process that called :func:`grade_batch` writes, and each record is written the moment
it arrives (atomically, :mod:`.report`): a killed batch loses no finished grade, and running the
same command again resumes it. A worker process that dies takes only its current submissions
with it; they are retried once in a fresh pool and then recorded as ``grader-error``.
"""
from __future__ import annotations

import atexit
import concurrent.futures as cf
import hashlib
import json
import multiprocessing
import multiprocessing.util
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .assignment import Assignment, load_assignment
from .kernels import KernelFactory, Limits
from .report import feedback_markdown, gradebook_text, write_atomic, write_json
from .submission import GRADER_VERSION, MAX_BYTES, grade_submission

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

    def text(self) -> str:
        return (f"{self.total} submission(s): {self.graded} graded now, {self.skipped} already "
                f"graded (skipped), {self.needs_review} need review. Gradebook: "
                f"{self.out / 'gradebook.csv' if self.out else '-'}")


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


# --- workers ---------------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(assignment_data, limits, mode, protected):
    assignment = Assignment.from_dict(assignment_data)
    factory = KernelFactory(limits, mode=mode, protected=protected,
                            warm_models=_models(assignment))
    # a pool worker ends through multiprocessing, which runs its finalizers but not atexit
    multiprocessing.util.Finalize(None, factory.close, exitpriority=10)
    atexit.register(factory.close)
    _WORKER.update(assignment=assignment, factory=factory, limits=limits)
    _warm(assignment)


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


def _grade_job(student, filename, data, problem):
    w = _WORKER
    record = grade_submission(student, data, w["assignment"], w["factory"], w["limits"],
                              filename=filename, problem=problem)
    _clear_registry()
    return record


def _clear_registry():
    try:
        from .. import check
        check.clear()
    except Exception:  # noqa: BLE001
        pass


_REMOTE: dict = {}


def grade_remote(assignment_data, limits, mode, student, filename, data, problem):
    """The Dask task: grade one submission on a worker; returns its record.

    The worker process keeps its kernel factory and the assignment between tasks.
    """
    import threading
    lock = _REMOTE.setdefault("lock", threading.Lock())
    with lock:
        key = (assignment_data["sha256"], limits, mode)
        if _REMOTE.get("key") != key:
            if "factory" in _REMOTE:
                _REMOTE["factory"].close()
            assignment = Assignment.from_dict(assignment_data)
            _REMOTE.update(key=key, assignment=assignment,
                           factory=KernelFactory(limits, mode=mode,
                                                 warm_models=_models(assignment)))
            atexit.register(_REMOTE["factory"].close)
            _warm(assignment)
        assignment, factory = _REMOTE["assignment"], _REMOTE["factory"]
    return grade_submission(student, data, assignment, factory, limits, filename=filename,
                            problem=problem)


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
                regrade: bool = False, limits: Limits = Limits(), dask_address: str | None = None,
                kernel_mode: str = "auto", progress: bool = True,
                factory: KernelFactory | None = None) -> BatchSummary:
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
    kernel_mode : {"auto", "fork", "spawn"}
    progress : bool
        Show a progress bar (tqdm, on stderr).
    factory : KernelFactory, optional
        Kernels to use when grading in this process (``workers=1``), e.g. to reuse one warm
        fork server for several batches; it must protect the same folders.

    With more than one worker the pool starts its processes with ``spawn``: a script that calls
    this function must guard its entry point with ``if __name__ == "__main__":``.
    """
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
        write_json(out / "records" / f"{names[record['student']]}.json", record)
        write_atomic(out / "feedback" / f"{names[record['student']]}.md",
                     feedback_markdown(assignment, record))
        summary.graded += 1
        if bar is not None:
            bar.update(1)

    workers = workers or os.cpu_count() or 1
    try:
        if dask_address:
            _run_dask(todo, assignment, limits, kernel_mode, dask_address, save)
        elif workers == 1:
            _run_here(todo, assignment, limits, kernel_mode, protected, save, factory)
        else:
            _run_pool(todo, assignment, limits, kernel_mode, protected, workers, save)
    finally:
        if bar is not None:
            bar.close()
        records = [r for r in (_load_record(out / "records" / f"{names[s.student]}.json")
                               for s in subs) if r is not None]
        write_atomic(out / "gradebook.csv", gradebook_text(assignment, records))
        summary.needs_review = sum(r["status"] == "needs review" for r in records)
    return summary


def _run_here(todo, assignment, limits, mode, protected, save, factory=None):
    own = factory is None
    if not todo:
        return
    if own:
        factory = KernelFactory(limits, mode=mode, protected=protected,
                                warm_models=_models(assignment))
    try:
        _warm(assignment)
        for s in todo:
            student, filename, data, problem = _job(s)
            save(grade_submission(student, data, assignment, factory, limits,
                                  filename=filename, problem=problem))
            _clear_registry()
    finally:
        if own:
            factory.close()


def _run_pool(todo, assignment, limits, mode, protected, workers, save):
    ctx = multiprocessing.get_context("spawn")  # no inherited threads, sockets or kernels
    pending = list(todo)
    attempts: dict = {}
    while pending:
        retry = []
        with cf.ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=ctx,
                                    initializer=_init_worker,
                                    initargs=(assignment.to_dict(), limits, mode,
                                              protected)) as pool:
            futures = {}
            queue = list(pending)

            def feed():
                while queue and len(futures) < 2 * workers:
                    s = queue.pop(0)
                    futures[pool.submit(_grade_job, *_job(s))] = s
            feed()
            broken = False
            while futures:
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    s = futures.pop(fut)
                    try:
                        save(fut.result())
                    except cf.process.BrokenProcessPool:
                        broken = True
                        retry.append(s)
                    except Exception as exc:  # noqa: BLE001
                        student, filename, data, _ = _job(s)
                        save(_error_record(assignment, student, filename, data,
                                           f"the grader failed: {type(exc).__name__}: {exc}"))
                if broken:
                    retry += [futures.pop(f) for f in list(futures)]
                    retry += queue
                    queue.clear()
                    break
                feed()
        pending = []
        for s in retry:
            attempts[s.student] = attempts.get(s.student, 0) + 1
            if attempts[s.student] >= 2:
                student, filename, data, _ = _job(s)
                save(_error_record(assignment, student, filename, data,
                                   "a grading worker process died twice on this submission"))
            else:
                pending.append(s)


def _run_dask(todo, assignment, limits, mode, address, save):
    from distributed import Client, as_completed
    with Client(address) as client:
        data = assignment.to_dict()
        futures = {}
        for s in todo:
            student, filename, content, problem = _job(s)
            fut = client.submit(grade_remote, data, limits, mode, student, filename, content,
                                problem, pure=False, key=f"grade-{safe_name(student)}-"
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
