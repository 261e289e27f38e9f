"""The assignment, read from its solution notebook: questions, points, checks, visible or hidden.

The solution notebook is the single source of an exercise. :func:`load_assignment` learns from it

* by reading its code (``ast``): every check call with ``question="id"`` -- the check (the called
  function's name), the answer expression (the first argument; the second for ``compare``), the
  cell it is in, and whether it lies inside a ``### BEGIN HIDDEN TESTS`` region;
* by running it once, confined like a submission: the records of
  :data:`course_lib.check.REGISTRY` (points, hidden flag, model spec ``{"builder", "options"}``,
  options), the expected value of each ``compare`` question (read as data right after its check
  cell), and the solution's own answers, which must pass their own checks in the grader (a
  solution that does not score full marks is refused).

The result is cached as JSON under the output folder, keyed by the notebook's hash, so a batch
does not run the solution again. The cache holds the expected values of ``compare`` questions
(the model-aware questions need none: the grader rebuilds the model from its spec); it lives in
a folder that no grading kernel may read. Nothing of it goes into the exercise.
"""
from __future__ import annotations

import ast
import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import nbformat

from .execute import ExportPlan, _python, _root_name, run_submission
from .kernels import KernelFactory, Limits

__all__ = ["Question", "Assignment", "AssignmentError", "load_assignment", "scan_checks",
           "FORMAT"]

#: Version of the cached assignment format (a change invalidates caches).
FORMAT = 2
HIDDEN_BEGIN, HIDDEN_END = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"


class AssignmentError(ValueError):
    """A solution notebook that cannot define an assignment (says what to fix in it)."""


@dataclass(frozen=True)
class Question:
    """One graded question.

    Attributes
    ----------
    id : str
        The ``question=`` of its check call.
    kind : str
        The check: ``mass_matrix``, ``forcing``, ..., or ``compare``.
    points : float
    hidden : bool
        A hidden check (absent from the exercise).
    answer : str
        The answer expression, as written in the check call (usually a variable name).
    setup : str
        Code of the check cell before the call, when it derives the answer (else empty).
    cell : int
        Index of the check cell in the solution notebook; ``cell_id`` its nbformat id.
    model : dict or None
        ``{"builder", "options"}`` of a model-aware check.
    options : dict
        The check's other keyword options (plain data).
    expected : dict or None
        For ``compare``: the expected value as an exported node table.
    after : str
        For a hidden question: the visible question after whose check cell its answer is read
        (:func:`course_lib.notebooks.hidden_anchors`), so that it is graded as it was then.
    """

    id: str
    kind: str
    points: float
    hidden: bool
    answer: str
    setup: str = ""
    cell: int = -1
    cell_id: str = ""
    model: dict | None = None
    options: dict = field(default_factory=dict)
    expected: dict | None = None
    after: str = ""

    @property
    def answer_name(self) -> str:
        return _root_name(self.answer)


@dataclass(frozen=True)
class Assignment:
    """The questions of one exercise, in notebook order."""

    name: str
    source: str
    sha256: str
    questions: tuple
    cell_ids: tuple = ()
    provided: tuple = ()  # what the exercise hands out (notebooks.provided_statements)
    manual: tuple = ()    # the rubric items an instructor scores by hand (.manual.ManualItem)

    @property
    def max_points(self) -> float:
        return float(sum(q.points for q in self.questions))

    def question(self, qid: str) -> Question:
        for q in self.questions:
            if q.id == qid:
                return q
        raise KeyError(qid)

    def to_dict(self) -> dict:
        return {"format": FORMAT, "name": self.name, "source": self.source,
                "sha256": self.sha256, "cell_ids": list(self.cell_ids),
                "provided": list(self.provided),
                "manual": [asdict(m) for m in self.manual],
                "questions": [asdict(q) for q in self.questions]}

    @classmethod
    def from_dict(cls, data: dict) -> "Assignment":
        if data.get("format") != FORMAT:
            raise ValueError("cached assignment of another format")
        from .manual import ManualItem
        return cls(name=data["name"], source=data["source"], sha256=data["sha256"],
                   cell_ids=tuple(data.get("cell_ids", ())),
                   provided=tuple(data.get("provided", ())),
                   manual=tuple(ManualItem(**m) for m in data.get("manual", ())),
                   questions=tuple(Question(**q) for q in data["questions"]))


def _hidden_lines(source: str):
    ranges, start = [], None
    for number, line in enumerate(source.split("\n"), start=1):
        if line.strip() == HIDDEN_BEGIN:
            start = number
        elif line.strip() == HIDDEN_END and start is not None:
            ranges.append((start, number))
            start = None
    return ranges


def scan_checks(nb) -> list:
    """The check calls of a (solution) notebook: one dict per ``question=`` call site.

    Keys: ``id``, ``kind``, ``answer``, ``expected`` (expression text, compare only), ``setup``,
    ``cell``, ``cell_id``, ``in_hidden_region``.
    """
    sites = []
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        code = _python(cell.source)
        try:
            tree = ast.parse(code)
        except SyntaxError as exc:
            raise AssignmentError(f"cell {index + 1} of the solution is not valid Python: "
                                  f"{exc}") from None
        hidden = _hidden_lines(cell.source)
        for stmt_pos, stmt in enumerate(tree.body):
            for node in ast.walk(stmt):
                if not isinstance(node, ast.Call):
                    continue
                qkw = next((k for k in node.keywords if k.arg == "question"), None)
                if qkw is None:
                    continue
                if not (isinstance(qkw.value, ast.Constant) and isinstance(qkw.value.value, str)):
                    raise AssignmentError(
                        f"cell {index + 1}: a check with question= must name the question with a "
                        f"string literal (question=\"q1\"), got {ast.unparse(qkw.value)}")
                func = node.func
                kind = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                kw = {k.arg: k.value for k in node.keywords if k.arg}
                if kind == "compare":
                    answer = node.args[1] if len(node.args) > 1 else kw.get("actual")
                    expected = node.args[0] if node.args else kw.get("expected")
                else:
                    answer = node.args[0] if node.args else kw.get("answer")
                    expected = None
                if answer is None:
                    raise AssignmentError(f"cell {index + 1}: the check of question "
                                          f"{qkw.value.value!r} has no answer argument")
                answer_text = ast.unparse(answer)
                before = tree.body[:stmt_pos]
                bound = {n.id for s in before for n in ast.walk(s)
                         if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
                setup = "\n".join(ast.unparse(s) for s in before) \
                    if _root_name(answer_text) in bound else ""
                sites.append({
                    "id": qkw.value.value, "kind": kind, "answer": answer_text,
                    "expected": ast.unparse(expected) if expected is not None else None,
                    "setup": setup, "cell": index, "cell_id": str(cell.get("id") or ""),
                    "in_hidden_region": any(a <= node.lineno <= b for a, b in hidden)})
    seen = {}
    for site in sites:
        if site["id"] in seen:
            raise AssignmentError(f"question {site['id']!r} is checked twice (cells "
                                  f"{seen[site['id']] + 1} and {site['cell'] + 1}); give each "
                                  "check its own question id")
        seen[site["id"]] = site["cell"]
    return sites


def _file_hash(path: Path) -> str:
    h = hashlib.sha256()
    h.update(f"course-lib-assignment-{FORMAT}\n".encode())
    h.update(path.read_bytes())
    return h.hexdigest()


def load_assignment(path, *, cache_dir=None, factory: KernelFactory | None = None,
                    limits: Limits | None = None, self_test: bool = True) -> Assignment:
    """The assignment defined by the solution notebook at ``path`` (cached in ``cache_dir``).

    Raises
    ------
    AssignmentError
        When the notebook does not run, has no graded question, or fails its own checks.
    """
    path = Path(path)
    if not path.is_file():
        raise AssignmentError(f"no solution notebook {path}")
    digest = _file_hash(path)
    cache = Path(cache_dir) / f"assignment-{path.stem}-{digest[:16]}.json" if cache_dir else None
    if cache is not None and cache.is_file():
        try:
            return Assignment.from_dict(json.loads(cache.read_text(encoding="utf-8")))
        except (ValueError, KeyError, TypeError):
            pass  # a stale or damaged cache: build it again
    assignment = _build(path, digest, factory, limits, self_test)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_name(cache.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(assignment.to_dict(), indent=1), encoding="utf-8")
        os.replace(tmp, cache)
    return assignment


def _build(path, digest, factory, limits, self_test):
    from . import wire
    try:
        nb = nbformat.read(path, as_version=4)
    except Exception as exc:  # noqa: BLE001
        raise AssignmentError(f"{path} is not a readable notebook: {exc}") from None
    sites = scan_checks(nb)
    if not sites:
        raise AssignmentError(f"{path} has no check called with question=...; nothing to grade")
    from .. import notebooks
    try:
        anchors = notebooks.hidden_anchors(nb, name=path.name)
        provided = tuple(sorted(notebooks.provided_statements(nb)))
    except notebooks.MarkerError as exc:
        raise AssignmentError(str(exc)) from None
    exprs, final_after = {"registry": "__import__('course_lib.check').check.REGISTRY"}, {}
    for s in sites:
        exprs["answer:" + s["id"]] = {"expr": s["answer"], "setup": s["setup"]}
        keys = ["answer:" + s["id"]]
        if s["expected"] is not None:
            exprs["expected:" + s["id"]] = {"expr": s["expected"], "setup": s["setup"]}
            keys.append("expected:" + s["id"])
        final_after.setdefault(s["cell"], []).extend(keys)
    plan = ExportPlan(exprs=exprs, final_after=final_after)
    limits = limits or Limits(cell_timeout=600, timeout=1800, memory_mb=4096)
    own = factory is None
    factory = factory or KernelFactory(limits, protected=[str(path.parent)], prestart=False)
    try:
        execution = run_submission(nb, plan, factory, limits)
    finally:
        if own:
            factory.close()
    failed = [c for c in execution.cells if c.status not in ("ok",)
              and not (c.status == "error"
                       and "raises-exception" in nb.cells[c.index].metadata.get("tags", []))]
    if failed:
        c = failed[0]
        raise AssignmentError(f"the solution notebook {path.name} does not run: cell "
                              f"{c.index + 1} {c.status} {c.error}".strip())
    got = execution.values.get("registry")
    if got is None or got.data is None:
        raise AssignmentError("the solution's check records could not be read "
                              f"({getattr(got, 'error', '') or 'course_lib.check not imported?'})")
    records = {r.get("question"): r for r in wire.plain(wire.decode(got.data))
               if isinstance(r, dict)}
    questions = []
    for s in sites:
        rec = records.get(s["id"])
        if rec is None:
            raise AssignmentError(f"the check of question {s['id']!r} (cell {s['cell'] + 1}) "
                                  "never ran when the solution was executed")
        expected = None
        if s["kind"] == "compare":
            e = execution.values.get("expected:" + s["id"])
            if e is None or e.data is None:
                raise AssignmentError(f"the expected value of question {s['id']!r} could not "
                                      f"be read: {getattr(e, 'error', '')}")
            expected = e.data
        options = rec.get("options") or {}
        questions.append(Question(
            id=s["id"], kind=str(rec.get("kind", s["kind"])), points=float(rec.get("points", 1)),
            hidden=bool(rec.get("hidden")) or s["in_hidden_region"], answer=s["answer"],
            setup=s["setup"], cell=s["cell"], cell_id=s["cell_id"],
            model=rec.get("model"), options=dict(options), expected=expected,
            after=anchors.get(s["id"], "")))
    extra = set(records) - {s["id"] for s in sites}
    if extra:
        raise AssignmentError(f"question(s) {sorted(extra)} were checked by code the grader "
                              "cannot read (a loop or a helper function?); call each check "
                              "directly in a cell, with question=\"...\" as a literal")
    from .manual import scan_manual
    try:
        manual = scan_manual(nb, reserved=[q.id for q in questions])
    except ValueError as exc:
        raise AssignmentError(f"{path.name}: {exc}") from None
    assignment = Assignment(name=path.stem, source=str(path), sha256=digest,
                            questions=tuple(questions), provided=provided, manual=manual,
                            cell_ids=tuple(str(c.get("id")) for c in nb.cells if c.get("id")))
    if self_test:
        from .verdict import judge
        wrong = []
        for q in assignment.questions:
            v = judge(q, execution.values.get("answer:" + q.id), execution)
            if v.status != "pass":
                wrong.append(f"{q.id}: {v.status}: {v.message}")
        if wrong:
            raise AssignmentError("the solution does not pass its own checks in the grader: "
                                  + "; ".join(wrong))
    return assignment
