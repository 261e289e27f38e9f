"""Run one submission in a fresh confined kernel and read its answers out as data.

:func:`run_submission` executes the code cells in order with nbclient (errors do not stop the
run), under a per-cell and a per-notebook wall-time limit, keeps only tracebacks of the outputs
(counting and discarding the rest beyond a cap), and exports the answer variables with
:mod:`course_lib.grading._export`:

* right after the student's own check cell of a question (the cell that calls a check with
  ``question="id"``): the value the student's check judged, final for that question;
* after any cell that (re)binds an answer variable: a checkpoint, kept in case the kernel dies
  or hangs later, so that every question answered before a crash or timeout still counts;
* at the end, for the questions not exported at a check cell (hidden questions, deleted check
  cells).

Once every answer has been read after its (last) check cell, nothing the notebook does later can
change a grade, so the remaining cells are not run (the stage-02 exercise ends with an ungraded
simulation: skipping it saves a third of the grading time).

Nothing here judges an answer; :mod:`course_lib.grading.verdict` does, in the grader's process.
"""
from __future__ import annotations

import ast
import asyncio
import functools
import json
import os
import re
import secrets
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellTimeoutError, DeadKernelError

from . import _export
from .kernels import KernelFactory, Limits, stop_kernel

__all__ = ["CellRun", "Exported", "Execution", "ExportPlan", "plan_exports", "run_submission"]

EXPORT_SOURCE = Path(_export.__file__).read_text(encoding="utf-8")
_TIMEOUT_ENAME = "CellTimeout"
EXPORT_TIMEOUT = 15.0
PROBE_TIMEOUT = 10.0


@dataclass
class CellRun:
    """How one code cell ran: ``status`` in ok, error, timeout, died, not-run, skipped (after
    every answer was final)."""

    index: int
    status: str
    seconds: float = 0.0
    error: str = ""
    label: str = ""
    deliberate: bool = False  # tagged ``raises-exception``: the exercise means it to fail


@dataclass
class Exported:
    """One answer as read from the kernel.

    ``data`` is the node table (untrusted, parsed later), or None with ``missing`` (the name was
    not defined) or ``error`` (it could not be read); ``where`` says when it was read
    ("check cell", "checkpoint" or "end") and ``cell`` after which cell (0-based).
    """

    key: str
    data: dict | None = None
    missing: bool = False
    error: str = ""
    where: str = ""
    cell: int | None = None


@dataclass
class Execution:
    """Everything the grader learnt from running a submission."""

    cells: list = field(default_factory=list)
    values: dict = field(default_factory=dict)
    names: list = field(default_factory=list)
    problems: list = field(default_factory=list)  # (code, message)
    sandbox: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    output_bytes: int = 0
    binders: dict = field(default_factory=dict)  # export key -> cells that bind its name
    labels: dict = field(default_factory=dict)   # cell index -> how the student finds it

    def label(self, index) -> str:
        return self.labels.get(index) or f"cell {index + 1}"

    def run_of(self, index):
        return next((c for c in self.cells if c.index == index), None)

    def problem(self, code: str, message: str):
        if not any(c == code for c, _ in self.problems):
            self.problems.append((code, message))


@dataclass
class ExportPlan:
    """Which answer expressions to read, and after which cells.

    ``exprs`` maps an export key to the instructor's expression (``"M_hand"``); ``final_after``
    maps a cell index to the keys whose check cell it is; ``checkpoint_after`` to the keys whose
    variables it binds.
    """

    exprs: dict
    final_after: dict = field(default_factory=dict)
    checkpoint_after: dict = field(default_factory=dict)
    binders: dict = field(default_factory=dict)
    read_as: dict = field(default_factory=dict)   # question -> what its own check judged
    fallback: dict = field(default_factory=dict)  # the exercise's answer -> that expression


def _plain_reference(node) -> bool:
    """A name, or attributes and constant subscripts of one (``T``, ``sol.T``, ``res[0]``):
    safe to read again, nothing is called."""
    while isinstance(node, (ast.Attribute, ast.Subscript)):
        if isinstance(node, ast.Subscript) and not isinstance(node.slice, ast.Constant):
            return False
        node = node.value
    return isinstance(node, ast.Name)


def _checked_as(sources, answers) -> dict:
    """``{question: expression}`` where the notebook's own check of a visible question judges
    another expression than the exercise's (a renamed variable, ``check(T_mine, ...,
    question="T")``): the grader then reads what the student's check judged."""
    out = {}
    for source in sources:
        try:
            tree = ast.parse(_python(source))
        except (SyntaxError, ValueError):
            continue
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            qid = next((k.value.value for k in node.keywords if k.arg == "question"
                        and isinstance(k.value, ast.Constant)), None)
            if qid not in answers:
                continue
            kw = {k.arg: k.value for k in node.keywords if k.arg}
            compare = isinstance(node.func, ast.Attribute) and node.func.attr == "compare"
            arg = (node.args[1] if len(node.args) > 1 else kw.get("actual")) if compare \
                else (node.args[0] if node.args else kw.get("answer"))
            if arg is not None and _plain_reference(arg) and ast.unparse(arg) != answers[qid]:
                out[qid] = ast.unparse(arg)
    return out


#: Export key of what the student's own check of a question showed in the graded run.
SEEN = "seen:"


def seen_expr(qid: str) -> str:
    """The expression that reads, in a kernel, the status its last check of ``qid`` gave."""
    return (f"next((r.get('status') for r in __import__('course_lib.check').check.REGISTRY "
            f"if isinstance(r, dict) and r.get('question') == {qid!r}), None)")


def cell_label(nb, index: int) -> str:
    """How a student finds code cell ``index`` of ``nb`` (the grader's copy from
    :func:`~.submission.read_notebook`, or a notebook as saved): its place among all cells,
    Markdown included, as JupyterLab lists them, and its first line.

    Examples
    --------
    >>> import nbformat
    >>> nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("\\nT = 1\\nV = 2")])
    >>> nb.metadata["course_lib_cells"] = [{"number": 7}]
    >>> cell_label(nb, 0)
    'cell 7 (`T = 1`)'
    """
    infos = nb.metadata.get("course_lib_cells")
    number = index + 1
    if isinstance(infos, list) and len(infos) == len(nb.cells) and isinstance(infos[index], dict):
        number = infos[index].get("number", number)
    lines = [ln.strip() for ln in nb.cells[index].source.split("\n")
             if ln.strip() and not ln.strip().startswith("###")]
    first = lines[0] if lines else ""
    if len(first) > 60:
        first = first[:57] + "..."
    return f"cell {number} (`{first}`)" if first else f"cell {number}"


def cell_tags(nb, index: int) -> list:
    infos = nb.metadata.get("course_lib_cells")
    if isinstance(infos, list) and len(infos) == len(nb.cells) and isinstance(infos[index], dict):
        return list(infos[index].get("tags") or [])
    return list(nb.cells[index].get("metadata", {}).get("tags", []))


@functools.lru_cache(maxsize=4096)
def _python(source: str) -> str:
    """A cell's source as plain Python (IPython's magics and ``!`` lines transformed); cached,
    since a batch's notebooks share most of their cells and every reader of the cells asks."""
    try:
        from IPython.core.inputtransformer2 import TransformerManager
        return TransformerManager().transform_cell(source)
    except Exception:  # noqa: BLE001 - fall back to the raw text
        return source


def _root_name(expr: str) -> str:
    m = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*)", expr)
    return m.group(1) if m else expr


def plan_exports(sources, questions) -> ExportPlan:
    """The export plan for a notebook's code cell sources and the assignment's questions.

    ``questions``: objects with ``id`` and ``answer`` (the answer expression), optionally
    ``setup``, ``hidden`` and ``after`` (a hidden answer is read after the check cell of that
    question). At each check cell the plan also reads ``seen:<id>``, the status the notebook's
    own check gave there (informative: the grade is the grader's verdict); ``binders`` lists
    the cells that set each answer's name.

    Examples
    --------
    >>> from types import SimpleNamespace as Q
    >>> plan = plan_exports(["M = 1", "%time x = 2", "check(M, question='q1')"],
    ...                     [Q(id="q1", answer="M")])
    >>> plan.checkpoint_after, plan.final_after, plan.binders
    ({0: ['M']}, {2: ['M', 'seen:q1']}, {'M': [0]})
    """
    exprs = {}
    key_of = {}
    for q in questions:
        key_of.setdefault(q.id, set()).add(q.answer)
        setup = getattr(q, "setup", "")
        exprs[q.answer] = {"expr": q.answer, "setup": setup} if setup else q.answer
    for q in questions:  # a hidden answer is read where the question that asks for it is checked
        after = getattr(q, "after", "")
        if getattr(q, "hidden", False) and after in key_of:
            key_of[after].add(q.answer)
    read_as = _checked_as(sources, {q.id: q.answer for q in questions
                                    if not getattr(q, "hidden", False)})
    for qid, text in read_as.items():
        key_of[qid].add(text)
        exprs.setdefault(text, text)
    roots = {}
    for key in exprs:
        roots.setdefault(_root_name(key), []).append(key)
    seen_of = {q.id: SEEN + q.id for q in questions if not getattr(q, "hidden", False)}
    plan = ExportPlan(exprs=exprs, read_as=read_as,
                      fallback={next(q.answer for q in questions if q.id == qid): text
                                for qid, text in read_as.items()})
    for index, source in enumerate(sources):
        checked, bound, seen = set(), set(), set()
        code = _python(source)
        try:
            tree = ast.parse(code)
        except (SyntaxError, ValueError):
            tree = None
        if tree is not None:
            for node in ast.walk(tree):
                if isinstance(node, ast.Call):
                    for kw in node.keywords:
                        if (kw.arg == "question" and isinstance(kw.value, ast.Constant)
                                and kw.value.value in key_of):
                            checked |= key_of[kw.value.value]
                            seen.add(kw.value.value)
                elif isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
                    bound.add(node.id)
                elif isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
                    bound.add(node.name)
                elif isinstance(node, (ast.Import, ast.ImportFrom)):
                    bound.update((a.asname or a.name).split(".")[0] for a in node.names)
                elif isinstance(node, (ast.Global, ast.Nonlocal)):
                    bound.update(node.names)
            if any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                   and n.func.id in ("exec", "eval", "globals", "setattr") for n in ast.walk(tree)):
                bound.update(roots)  # the cell may bind anything
        else:  # not Python even after IPython's transforms: go by the words in it
            words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", source))
            bound.update(words & set(roots))
            for qid, keys_q in key_of.items():
                if re.search(r"question\s*=\s*['\"]" + re.escape(qid) + r"['\"]", source):
                    checked |= keys_q
                    seen.add(qid)
        keys = {k for name in bound & set(roots) for k in roots[name]}
        for k in keys:
            plan.binders.setdefault(k, []).append(index)
        seen_keys = {seen_of[qid] for qid in seen if qid in seen_of}
        for key in seen_keys:
            plan.exprs[key] = seen_expr(key[len(SEEN):])
        if checked or seen_keys:
            plan.final_after[index] = sorted(checked | seen_keys)
        if keys - checked:
            plan.checkpoint_after[index] = sorted(keys - checked)
    return plan


class GradingClient(NotebookClient):
    """nbclient's executor, keeping only tracebacks and counting the bytes of every output."""

    def __init__(self, nb, km, *, output_cap: int, **kw):
        super().__init__(nb, km=km, **kw)
        self.output_cap = output_cap
        self.output_bytes = 0
        self.kept_bytes = 0
        self.last_reply = None
        self.on_cell_executed = self._remember

    def _remember(self, cell, cell_index, execute_reply):
        self.last_reply = execute_reply

    def output(self, outs, msg, display_id, cell_index):
        content = msg.get("content", {})
        msg_type = msg.get("msg_type")
        if msg_type == "stream":
            size = len(content.get("text", ""))
        elif msg_type in ("display_data", "execute_result", "update_display_data"):
            size = sum(len(v) if isinstance(v, str) else len(json.dumps(v))
                       for v in content.get("data", {}).values())
        else:
            size = len(json.dumps(content)) if msg_type == "error" else 0
        self.output_bytes += size
        if msg_type != "error" or self.kept_bytes > self.output_cap:
            return None
        tb = [str(line)[-2000:] for line in content.get("traceback", [])[-30:]]
        out = nbformat.v4.new_output("error", ename=str(content.get("ename", ""))[:200],
                                     evalue=str(content.get("evalue", ""))[:2000], traceback=tb)
        self.kept_bytes += sum(map(len, tb)) + len(out.evalue)
        outs.append(out)
        return out

    def clear_output(self, outs, msg, cell_index):
        outs[:] = [o for o in outs if o.get("output_type") == "error"]

    def handle_comm_msg(self, outs, msg, cell_index):
        """Widgets need no front end here; their messages are counted, never stored."""
        self.output_bytes += len(json.dumps(msg.get("content", {}), default=str))


async def _read_answers(kc, plan_exprs, keys, *, names=False, timeout=EXPORT_TIMEOUT):
    """Ask the kernel for the values of ``keys``; returns the parsed reply dict or raises."""
    nonce = secrets.token_hex(8)
    request = {"nonce": nonce, "exprs": {k: plan_exprs[k] for k in keys}, "names": names}
    code = (f"exec(compile({EXPORT_SOURCE!r}, '<course-lib-export>', 'exec'), "
            f"{{'_COURSE_LIB_REQUEST': {request!r}, '__name__': '__course_lib_export__', "
            f"'_COURSE_LIB_USER_NS': get_ipython().user_ns}})")
    found = []

    def hook(msg):
        if msg.get("msg_type") == "display_data":
            text = msg.get("content", {}).get("data", {}).get(_export.MIME)
            if isinstance(text, str):
                found.append(text)

    reply = await kc.execute_interactive(code, silent=False, store_history=False,
                                         allow_stdin=False, stop_on_error=False,
                                         timeout=timeout, output_hook=hook)
    content = reply.get("content", {})
    if content.get("status") != "ok":
        raise RuntimeError(f"{content.get('ename', 'error')}: {content.get('evalue', '')}"[:300])
    from .wire import loads
    for text in found:
        doc = loads(text)
        if isinstance(doc, dict) and doc.get("nonce") == nonce:
            return doc
    raise RuntimeError("the kernel published no answers (was IPython's display replaced?)")


async def _responsive(kc, timeout=PROBE_TIMEOUT) -> bool:
    try:
        reply = await kc.execute_interactive("", silent=True, store_history=False,
                                             stop_on_error=False, timeout=timeout)
        return reply.get("content", {}).get("status") in ("ok", "error")
    except (TimeoutError, asyncio.TimeoutError):
        return False
    except Exception:  # noqa: BLE001
        return False


def _all_final(plan, execution, index) -> bool:
    """Has every answer been read after its last check cell (at or before cell ``index``)?"""
    last = {}
    for cell, keys in plan.final_after.items():
        for k in keys:
            last[k] = max(last.get(k, -1), cell)
    if set(last) != set(plan.exprs) or max(last.values(), default=0) > index:
        return False

    def final(key):
        got = execution.values.get(key)
        return got is not None and got.data is not None and got.where == "check cell"
    # a renamed answer read as the student's check judged it stands for the exercise's name
    return all(final(k) or (k in plan.fallback and final(plan.fallback[k])) for k in plan.exprs)


def _store(execution, doc, keys, where, cell):
    """Keep what was read; a good value is never replaced by a missing one, and the value read
    right after the student's own check cell is final."""
    values = doc.get("values") if isinstance(doc.get("values"), dict) else {}
    for key in keys:
        item = values.get(key)
        if not isinstance(item, dict):
            continue
        prev = execution.values.get(key)
        if (prev is not None and prev.where == "check cell" and prev.data is not None
                and where != "check cell"):
            continue
        got = Exported(key=key, where=where, cell=cell)
        if isinstance(item.get("data"), dict):
            got.data = item["data"]
        elif item.get("missing"):
            got.missing = True
        else:
            got.error = str(item.get("error", "could not be read"))[:300]
        if got.data is None and prev is not None and prev.data is not None:
            continue
        execution.values[key] = got
    if isinstance(doc.get("names"), list):
        execution.names = [n for n in doc["names"] if isinstance(n, str)][:2000]


async def _run(nb, plan: ExportPlan, factory: KernelFactory, limits: Limits, workdir: str, km):
    execution = Execution()
    t0 = time.monotonic()
    client = GradingClient(nb, km, output_cap=int(limits.output_mb * 1e6),
                           timeout=int(limits.cell_timeout), allow_errors=True,
                           interrupt_on_timeout=True, startup_timeout=int(limits.startup_timeout),
                           error_on_timeout={"ename": _TIMEOUT_ENAME, "evalue": "cell timed out",
                                             "traceback": []},
                           iopub_timeout=2, shutdown_kernel="immediate", record_timing=False,
                           store_widget_state=False,
                           skip_cells_with_tag="course-grader-never-skips")
    code_cells = [(i, c) for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    execution.labels = {i: cell_label(nb, i) for i, _ in code_cells}
    execution.binders = {k: list(v) for k, v in plan.binders.items()}
    label = execution.label
    try:
        try:
            if not km.has_kernel:
                await factory.start(km, workdir)
            await client.async_start_new_kernel_client()
        except Exception as exc:  # noqa: BLE001
            log = ""
            try:
                log = Path(workdir, ".kernel.log").read_text(errors="replace")[-1500:]
            except OSError:
                pass
            execution.problem("kernel-start", f"the kernel did not start: {exc} {log}".strip())
            execution.cells = [CellRun(i, "not-run", label=label(i)) for i, _ in code_cells]
            return execution
        execution.sandbox = factory.record(limits)
        t1 = time.monotonic()
        execution.timings["kernel_start"] = round(t1 - t0, 3)
        deadline = t1 + limits.timeout
        kc = client.kc
        alive = True
        for pos, (index, cell) in enumerate(code_cells):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                execution.problem("notebook-timeout", f"the notebook ran out of its "
                                  f"{limits.timeout:g} s; cells from {label(index)} on were "
                                  "not run")
                execution.cells += [CellRun(i, "not-run", label=label(i))
                                    for i, _ in code_cells[pos:]]
                break
            client.timeout = max(1, int(min(limits.cell_timeout, remaining) + 0.999))
            client.last_reply = None
            start = time.monotonic()
            run = CellRun(index, "ok", label=label(index),
                          deliberate="raises-exception" in cell_tags(nb, index))
            try:
                await client.async_execute_cell(cell, index, execution_count=pos + 1)
            except DeadKernelError:
                run.status = "died"
            except CellTimeoutError:
                run.status = "timeout"
            run.seconds = round(time.monotonic() - start, 3)
            content = (client.last_reply or {}).get("content", {})
            if run.status == "ok" and content.get("status") == "error":
                ename = content.get("ename", "")
                run.status = "timeout" if ename == _TIMEOUT_ENAME else "error"
                run.error = f"{ename}: {content.get('evalue', '')}"[:300]
                if ename == "MemoryError":
                    execution.problem("memory-limit", f"{label(index)} ran out of memory "
                                      f"(limit {limits.memory_mb} MB)")
            execution.cells.append(run)
            if run.status == "timeout":
                run.error = f"timed out after {client.timeout} s (the grader's limit per cell)"
                execution.problem("cell-timeout", f"{label(index)} timed out after "
                                  f"{client.timeout} s (the grader's limit per cell) and was "
                                  "interrupted")
                if not await _responsive(kc):
                    execution.problem("kernel-hung", f"the kernel did not recover from the "
                                      f"interrupt of {label(index)}; later cells were not run")
                    execution.cells += [CellRun(i, "not-run", label=label(i))
                                        for i, _ in code_cells[pos + 1:]]
                    alive = False
                    break
            if run.status == "died" or not await km.is_alive():
                run.status = "died"
                execution.problem("kernel-died", f"the kernel died in {label(index)} (os._exit, "
                                  f"a crash, or the {limits.memory_mb} MB memory limit); "
                                  "later cells were not run")
                execution.cells += [CellRun(i, "not-run", label=label(i))
                                    for i, _ in code_cells[pos + 1:]]
                alive = False
                break
            for keys, where in ((plan.final_after.get(index), "check cell"),
                                (plan.checkpoint_after.get(index), "checkpoint")):
                if not keys:
                    continue
                try:
                    doc = await _read_answers(kc, plan.exprs, keys)
                    _store(execution, doc, keys, where, index)
                except Exception as exc:  # noqa: BLE001 - the kernel is untrusted
                    if not await _responsive(kc):
                        alive = False
                        execution.problem("export-failed", f"reading answers after "
                                          f"{label(index)} failed and the kernel hung: {exc}")
                        break
            if not alive:
                execution.cells += [CellRun(i, "not-run", label=label(i))
                                    for i, _ in code_cells[pos + 1:]]
                break
            if _all_final(plan, execution, index):
                execution.cells += [CellRun(i, "skipped", label=label(i))
                                    for i, _ in code_cells[pos + 1:]]
                break
        t2 = time.monotonic()
        execution.timings["execute"] = round(t2 - t1, 3)
        pending = [k for k in plan.exprs if k not in execution.values
                   or execution.values[k].where != "check cell" or execution.values[k].data is None]
        if alive and await km.is_alive():
            try:
                doc = await _read_answers(kc, plan.exprs, pending, names=True)
                _store(execution, doc, pending, "end", None)
            except Exception as exc:  # noqa: BLE001
                execution.problem("export-failed", f"the answers could not be read at the end "
                                  f"of the notebook: {exc}")
        execution.timings["export"] = round(time.monotonic() - t2, 3)
        if client.output_bytes > limits.output_mb * 1e6:
            execution.problem("output-limit", f"the notebook printed {client.output_bytes / 1e6:.1f}"
                              f" MB of output; everything past {limits.output_mb:g} MB was "
                              "discarded")
        execution.output_bytes = client.output_bytes
        return execution
    finally:
        # No polite shutdown: the kernel and whatever it left running are killed outright.
        try:
            if client.kc is not None:
                client.kc.stop_channels()
        except Exception:  # noqa: BLE001
            pass
        stop_kernel(km)
        try:
            await km.cleanup_resources()
        except Exception:  # noqa: BLE001
            pass
        await factory.prestart()


def run_submission(notebook, plan: ExportPlan, factory: KernelFactory, limits: Limits) -> Execution:
    """Execute ``notebook`` (an nbformat v4 notebook of code cells) in a fresh temporary folder.

    The folder holds the notebook only (as ``submission.ipynb``) and is deleted afterwards; the
    kernel is the factory's spare one when it has one (started, never used), else a new one.
    """
    workdir, km = factory.take(limits)
    try:
        nbformat.write(notebook, os.path.join(workdir, "submission.ipynb"))
        return factory.loop().run_until_complete(_run(notebook, plan, factory, limits, workdir,
                                                      km))
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
