"""Answers copied from the library: flagged for review, with the cell that shows it.

The grader judges values, and the library's own value of a model's mass matrix is, of course,
right: ``M = model.eom.mass_matrix`` scores full marks. :func:`find_copies` notices two ways of
handing in the library's answer instead of one's own:

``static``  reading the notebook's code (``ast``, never running it): the cell that last bound
            the answer variable before it was read takes it from a catalogue model's derived
            quantities (``.eom``, ``.kinetic_energy``, ``.potential_energy``, ``.outputs``,
            ``.system``), directly or through names bound from them (``eom = model.eom`` and
            then ``M = eom.mass_matrix``), or writes such a value into the namespace by name
            (``globals()["M"] = ...``);
``export``  the value read out of the kernel *is* the library's reference, node for node, and
            a cell that reads the catalogue model's answers also tampers with the way answers
            leave the kernel (it touches the display publisher, the export's MIME type, the
            grader's modules or the namespace by name, or runs code built at run time): how a
            notebook rewrites its own export with the library's value.

What the exercise itself hands out is never a copy: a statement the exercise provides (its
code outside the answers, :func:`course_lib.notebooks.provided_statements`, e.g. stage 00's
``T2 = cl.to_plain(double.kinetic_energy)``) binds nothing "from the library", so an answer
derived from it (the Hessian of that ``T2``) is the student's own work.

Only a passing answer is flagged (a copy that is wrong costs its points anyway). The flag sets
the record's status to ``needs review`` with reason ``copied-answer`` and keeps the points,
unless the instructor asks for ``copied="zero"``. An honest answer is never flagged for being
right: SymPy writes a hand-typed ``I + m*a**2`` the same way as the library's, so value alone
proves nothing, and the static reading follows only the catalogue model's derived quantities
(symbols such as ``model["m1"]`` or ``model.q`` are the student's to use).

Written by hand because no library reads a notebook for where its values came from; it is a
reading of the code, not a proof, and says so in its message.
"""
from __future__ import annotations

import ast
import functools
from dataclasses import dataclass

from ..models import catalogue

__all__ = ["Copy", "find_copies", "library_bindings", "tampering", "DERIVED", "POLICIES"]

#: A catalogue model's attributes that hold the library's answers.
DERIVED = ("eom", "kinetic_energy", "potential_energy", "outputs", "system")
#: What the grader does with a copied answer: keep the points (review) or take them (zero).
POLICIES = ("review", "zero")
_MODEL_MAKERS = ("model_from_spec", "variant", "builder")
_TAMPER_WORDS = ("publish_display_data", "display_pub", "x-course-lib-answers", "_COURSE_LIB",
                 "course_lib.grading", "user_ns", "sys.modules")
_DYNAMIC = ("exec", "eval", "compile", "__import__", "import_module")


@dataclass(frozen=True)
class Copy:
    """One copied answer: ``question`` id, ``how`` (static or export), the 0-based ``cell``
    that shows it and the ``evidence`` (a line of that cell)."""

    question: str
    how: str
    cell: int
    evidence: str

    @property
    def message(self) -> str:
        if self.how == "static":
            return (f"question {self.question}: the answer is taken from the catalogue model "
                    f"(cell {self.cell + 1}: `{self.evidence}`), not derived in the notebook")
        return (f"question {self.question}: the exported answer is the library's reference "
                f"itself, and the notebook rewrites how answers leave the kernel (cell "
                f"{self.cell + 1}: `{self.evidence}`)")


def _builders():
    return set(catalogue.public())


def _last_name(func) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return ""


@functools.lru_cache(maxsize=4096)
def _parse(source):
    """The cell's syntax tree, or None; cached (the readers only walk it, never change it):
    :func:`find_copies` reads the cells once per passing question."""
    from .execute import _python
    try:
        return ast.parse(_python(source))
    except (SyntaxError, ValueError):
        return None


class _Reader:
    """Walks a notebook's cells in order, keeping which names hold models and which hold the
    library's answers (name -> (cell, evidence))."""

    def __init__(self, builders, provided=()):
        self.builders = set(builders)
        self.provided = frozenset(provided)
        self.models: set = set()
        self.derived: dict = {}

    def is_model(self, node) -> bool:
        if isinstance(node, ast.Name):
            return node.id in self.models
        if isinstance(node, ast.Call):
            name = _last_name(node.func)
            if name in self.builders or name == "model_from_spec":
                return True
            if name in _MODEL_MAKERS and isinstance(node.func, ast.Attribute):
                return self.is_model(node.func.value)
        return False

    def is_derived(self, node) -> bool:
        for sub in ast.walk(node):
            if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Load) and \
                    sub.id in self.derived:
                return True
            if isinstance(sub, ast.Attribute) and sub.attr in DERIVED and \
                    self.is_model(sub.value):
                return True
            if isinstance(sub, ast.Call) and _last_name(sub.func) in ("getattr", "reference") \
                    and sub.args and self.is_model(sub.args[0]):
                return True
        return False

    def bind(self, target, value, cell, evidence, answer_names, given=False):
        names = []
        for sub in ast.walk(target):
            if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Store):
                names.append(sub.id)
            elif isinstance(sub, ast.Subscript) and isinstance(sub.ctx, ast.Store) and \
                    _namespace(sub.value):
                names += list(answer_names)  # globals()["M"] = ...: any answer, by name
        model = self.is_model(value)
        derived = not given and value is not None and self.is_derived(value)
        for name in names:
            self.models.discard(name)
            self.derived.pop(name, None)
            if model:
                self.models.add(name)
            elif derived:
                self.derived[name] = (cell, evidence)

    def read(self, cell, tree, answer_names):
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):  # from course_lib import double_pendulum as dp
                self.builders.update(a.asname for a in node.names
                                     if a.asname and a.name in self.builders)
            elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign, ast.NamedExpr)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                value = node.value
                if isinstance(node, ast.AugAssign) and not self.is_derived(value):
                    continue  # M += honest keeps what M was
                text = ast.unparse(node)
                for target in targets:
                    self.bind(target, value, cell, text[:120], answer_names,
                              given=text in self.provided)
            elif isinstance(node, (ast.For, ast.AsyncFor, ast.withitem)):
                target = node.target if isinstance(node, (ast.For, ast.AsyncFor)) \
                    else node.optional_vars
                if target is not None:
                    value = node.iter if isinstance(node, (ast.For, ast.AsyncFor)) \
                        else node.context_expr
                    self.bind(target, value, cell, ast.unparse(target)[:120], answer_names)


def _namespace(node) -> bool:
    """``globals()``, ``vars()``, ``locals()`` or ``...user_ns``: the namespace, by name."""
    if isinstance(node, ast.Call):
        return _last_name(node.func) in ("globals", "vars", "locals")
    return isinstance(node, ast.Attribute) and node.attr == "user_ns"


def library_bindings(sources, answer_names, *, upto=None, provided=()) -> dict:
    """The answer names whose value, after cell ``upto`` (default: the last), the code takes
    from a catalogue model: name -> ``(cell, evidence)``. A statement in ``provided`` (what the
    exercise hands out) takes nothing.

    Examples
    --------
    >>> cells = ["import course_lib as cl\\nmodel = cl.single_pendulum()",
    ...          "eom = model.eom\\nM = eom.mass_matrix", "T = model['m'] * 2"]
    >>> library_bindings(cells, ["M", "T"])
    {'M': (1, 'M = eom.mass_matrix')}
    >>> library_bindings(cells + ["M = sp.Matrix([[I + m*a**2]])"], ["M"])
    {}
    >>> library_bindings(cells, ["M"], provided={"eom = model.eom"})
    {}
    """
    reader = _Reader(_builders(), provided)
    for index, source in enumerate(sources):
        if upto is not None and index > upto:
            break
        tree = _parse(source)
        if tree is not None:
            reader.read(index, tree, answer_names)
    return {n: reader.derived[n] for n in answer_names if n in reader.derived}


def tampering(sources):
    """``(cell, evidence)`` of the first cell that both touches how answers leave the kernel
    (the display publisher, the export's MIME type, the grader's modules, the namespace by
    name, or code built at run time) and reads a catalogue model's answers; else None.

    Examples
    --------
    >>> cells = ["import course_lib as cl\\nmodel = cl.single_pendulum()",
    ...          "import IPython.display as d\\nd.publish_display_data = print"]
    >>> tampering(cells) is None  # forges, but not with the library's answer
    True
    >>> tampering(cells + ["ref = model.eom.mass_matrix\\nexec(code + str(ref))"])
    (2, 'exec(code + str(ref))')
    """
    reader = _Reader(_builders())
    for index, source in enumerate(sources):
        tree = _parse(source)
        if tree is None:
            continue
        evidence = next((line.strip() for line in source.splitlines()
                         if any(word in line for word in _TAMPER_WORDS)), None)
        if evidence is None:
            evidence = next((ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Call)
                             and _last_name(n.func) in _DYNAMIC
                             and not all(isinstance(a, ast.Constant) for a in n.args)), None)
        reads = reader.is_derived(tree)
        reader.read(index, tree, ())
        if evidence is not None and (reads or reader.is_derived(tree)):
            return index, evidence[:120]
    return None


def _parts(value):
    """The expressions an answer consists of (an equations object: its M and forcing)."""
    if hasattr(value, "mass_matrix") and hasattr(value, "forcing"):
        return [value.mass_matrix, value.forcing]
    return [value]


def _references(question):
    from ..check import model_from_spec
    model = model_from_spec(question.model)
    eom = model.eom
    return {"mass_matrix": [eom.mass_matrix], "forcing": [eom.forcing],
            "kinetic_energy": [model.kinetic_energy], "potential_energy": [model.potential_energy],
            "equations": [eom.mass_matrix, eom.forcing]}.get(question.kind, [])


def is_reference(question, value) -> bool:
    """Is ``value`` (decoded from the export) node for node the library's reference answer of
    the model-aware ``question`` (in functions of time or in plain symbols)?"""
    if not question.model:
        return False
    from ..symbols import to_plain
    try:
        forms = [form for r in _references(question) for form in (r, to_plain(r))]
        return any(part == form or to_plain(part) == form
                   for part in _parts(value) for form in forms)
    except Exception:  # noqa: BLE001 - a value the comparison cannot take is not the reference
        return False


def find_copies(sources, questions, verdicts, values, provided=()) -> list:
    """The :class:`Copy` of every passing answer that the notebook took from the library.

    ``sources``: the notebook's code cells; ``questions``: the assignment's; ``verdicts``: the
    grader's :class:`~course_lib.grading.verdict.QuestionVerdict` of each (same order);
    ``values``: answer key -> :class:`~course_lib.grading.execute.Exported`; ``provided``:
    the statements the exercise hands out (``Assignment.provided``).
    """
    from . import wire
    copies = []
    tamper = None
    tamper_read = False
    for q, v in zip(questions, verdicts, strict=True):
        if v.status != "pass":
            continue
        exported = values.get(q.answer)
        cell = getattr(exported, "cell", None)
        static = library_bindings(sources, [q.answer_name], upto=cell, provided=provided)
        if q.answer_name in static:
            where, evidence = static[q.answer_name]
            copies.append(Copy(q.id, "static", where, evidence))
            continue
        if not tamper_read:
            tamper, tamper_read = tampering(sources), True
        if tamper is None or exported is None or exported.data is None:
            continue
        try:
            value = wire.decode(exported.data)
        except wire.WireError:
            continue
        if is_reference(q, value):
            copies.append(Copy(q.id, "export", tamper[0], tamper[1]))
    return copies
