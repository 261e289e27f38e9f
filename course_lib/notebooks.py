"""Exercises generated from solution notebooks, and stored outputs stripped.

Each ``solutions/NN_topic.ipynb`` is the single source of ``exercises/NN_topic.ipynb``. The
solution marks its answers with the markers instructors know from nbgrader::

    ### BEGIN SOLUTION
    T = (I + m*a**2)*theta_dot**2/2
    ### END SOLUTION

and the checks that students must not see with ``### BEGIN HIDDEN TESTS`` /
``### END HIDDEN TESTS``. :func:`make_exercise` turns a solution into its exercise:

* a solution region in a code cell becomes ``name = ...`` for every name the region binds at
  its top level *and the rest of the notebook uses* (the answers that checks, hidden checks or
  later cells read; indentation kept, so ``T = <answer>`` reads ``T = ...``), or a bare ``...``
  when it binds none of them. The solution's intermediate steps (``r_G = ...`` on the way to
  ``T``) are not listed, so the skeleton does not steer the student into the solution's route; a cell that is nothing but a solution region also gets a
  ``# YOUR ANSWER HERE`` comment; in a Markdown cell the region becomes a prompt;
* the header (the first Markdown cell) gets :func:`grading_note`: the grader's time limits;
* hidden-test regions are removed (a cell left empty by that is dropped), and the exercise
  declares that it has hidden checks (:data:`HIDDEN_DECLARATION`, after
  ``import course_lib as cl``), so every check result tells the student that only the visible
  checks ran;
* outputs, execution counts and every cell metadata but the tags and the marker of a manually
  graded cell (``manual``, :mod:`course_lib.grading.manual`) are cleared; the notebook
  metadata is reduced to the kernel spec, so the file does not depend on where the solution
  was last executed;
* the result is serialised deterministically (:func:`notebook_text`: sorted keys, one-space
  indent, no timestamps), so a test can compare the committed exercise with a fresh
  generation byte for byte (:func:`check_exercises`).

:func:`execute_notebook` runs a tutorial or solution top to bottom in a fresh kernel (nbclient)
and stores its outputs, so that the committed outputs are the ones nbval compares against. The
grader (:mod:`course_lib.grading`) reads the solution notebook itself. What this module does not
do: judge answers (:mod:`course_lib.check`) or grade submissions. nbgrader does the same generation, but it drags in a database, a
server extension and its own checker; the part the course needs is the few functions below.

Examples
--------
>>> import nbformat
>>> nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
...     "x = 1\\n### BEGIN SOLUTION\\nT = m*v**2/2\\n### END SOLUTION\\nprint(T)")])
>>> print(make_exercise(nb).cells[0].source)
x = 1
T = ...
print(T)
"""
from __future__ import annotations

import ast
import copy
import hashlib
import re
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import nbformat

__all__ = ["SOLUTION_BEGIN", "SOLUTION_END", "HIDDEN_BEGIN", "HIDDEN_END", "ANSWER_PROMPT",
           "MARKDOWN_PROMPT", "HIDDEN_DECLARATION", "MarkerError",
           "exercise_source", "make_exercise", "strip_outputs", "notebook_text",
           "read_notebook", "write_notebook", "generate_exercises", "check_exercises",
           "SyncReport", "execute_notebook", "HiddenCheckError", "hidden_anchors",
           "provided_statements", "grading_note"]

SOLUTION_BEGIN = "### BEGIN SOLUTION"
SOLUTION_END = "### END SOLUTION"
HIDDEN_BEGIN = "### BEGIN HIDDEN TESTS"
HIDDEN_END = "### END HIDDEN TESTS"

#: The comment put above a whole-cell answer in the exercise.
ANSWER_PROMPT = "# YOUR ANSWER HERE: replace the ... below"
#: What a solution region of a Markdown cell becomes.
MARKDOWN_PROMPT = "_YOUR ANSWER HERE_"

#: Inserted after ``import course_lib as cl`` in an exercise whose solution has hidden tests.
HIDDEN_DECLARATION = ("cl.check.hidden_checks()  # some checks are hidden; they run when the "
                      "notebook is graded")
_IMPORT = "import course_lib as cl"

_KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}


class MarkerError(ValueError):
    """Solution or hidden-test markers that do not pair up."""


def _marker(line: str) -> str | None:
    stripped = line.strip()
    for m in (SOLUTION_BEGIN, SOLUTION_END, HIDDEN_BEGIN, HIDDEN_END):
        if stripped == m:
            return m
    return None


def _regions(lines, where):
    """Split ``lines`` into ("text" | "solution" | "hidden", indent, lines) chunks."""
    out, kind, indent, buf = [], "text", "", []
    closing = {SOLUTION_BEGIN: SOLUTION_END, HIDDEN_BEGIN: HIDDEN_END}
    names = {SOLUTION_BEGIN: "solution", HIDDEN_BEGIN: "hidden"}
    expect = None
    for number, line in enumerate(lines, start=1):
        m = _marker(line)
        if m is None:
            buf.append(line)
            continue
        if m in closing:
            if expect is not None:
                raise MarkerError(f"{where}, line {number}: {m!r} inside an open region; close it "
                                  f"with {expect!r} first (regions do not nest).")
            out.append((kind, indent, buf))
            kind, indent, buf, expect = names[m], line[: len(line) - len(line.lstrip())], [], closing[m]
        else:
            if m != expect:
                raise MarkerError(f"{where}, line {number}: {m!r} without a matching "
                                  f"{'opening marker' if expect is None else repr(expect)}.")
            out.append((kind, indent, buf))
            kind, indent, buf, expect = "text", "", [], None
    if expect is not None:
        raise MarkerError(f"{where}: a region is never closed; add {expect!r}.")
    out.append((kind, indent, buf))
    return out


def _bound_names(code: str):
    """The assignment lines ``name = ...`` for what ``code`` binds at its top level.

    ``None`` when the code does not parse on its own (then the region becomes ``...``).
    """
    try:
        tree = ast.parse(textwrap.dedent(code))
    except SyntaxError:
        return None
    lines, seen = [], set()

    def simple(target):
        if isinstance(target, ast.Name):
            return f"{target.id} = ..."
        if isinstance(target, (ast.Tuple, ast.List)) and target.elts and all(
                isinstance(e, ast.Name) for e in target.elts):
            # ``a, b = ..., ...`` so that unpacking still works when the exercise runs
            return ", ".join(e.id for e in target.elts) + " = " + ", ".join(["..."] * len(target.elts))
        return None  # subscripts and attributes need an object the exercise does not have

    for stmt in tree.body:
        if isinstance(stmt, ast.AnnAssign) and stmt.value is not None \
                and isinstance(stmt.target, ast.Name):
            line = f"{stmt.target.id}: {ast.unparse(stmt.annotation)} = ..."
            if line not in seen:
                seen.add(line)
                lines.append(line)
            continue
        if not isinstance(stmt, ast.Assign):
            continue
        targets = stmt.targets
        for target in targets:
            line = simple(target)
            if line is not None and line not in seen:
                seen.add(line)
                lines.append(line)
    return lines


def _used_names(cells, where_of) -> set:
    """Names read by the notebook's code outside solution regions (hidden checks included)."""
    used = set()
    for index, cell in enumerate(cells):
        if cell.cell_type != "code":
            continue
        lines = cell.source.split("\n")
        if not any(_marker(line) for line in lines):
            chunks = [("text", "", lines)]
        else:
            chunks = _regions(lines, where_of(index))
        for kind, _, body in chunks:
            if kind == "solution":
                continue
            try:
                tree = ast.parse(textwrap.dedent("\n".join(
                    line for line in body if not line.lstrip().startswith(("%", "!")))))
            except SyntaxError:
                continue
            used |= {node.id for node in ast.walk(tree)
                     if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load)}
    return used


def exercise_source(source: str, *, cell_type: str = "code", where: str = "cell",
                    keep=None) -> str:
    """The exercise version of one cell's source (see the module docstring).

    Parameters
    ----------
    source : str
        The cell source of the solution notebook.
    cell_type : {"code", "markdown", "raw"}
    where : str
        Where the cell is, for error messages (e.g. ``"solutions/01.ipynb, cell 7"``).
    keep : set of str, optional
        Only these bound names become ``name = ...`` (:func:`make_exercise` passes the names
        the rest of the notebook uses); default every name the region binds.

    Returns
    -------
    str
        The source with solution regions replaced and hidden-test regions removed.

    Raises
    ------
    MarkerError
        When the markers do not pair up.

    Examples
    --------
    >>> src = "def f(x):\\n    ### BEGIN SOLUTION\\n    return x**2\\n    ### END SOLUTION"
    >>> print(exercise_source(src))
    def f(x):
        ...
    >>> print(exercise_source("### BEGIN SOLUTION\\na, b = 1, 2\\n### END SOLUTION"))
    # YOUR ANSWER HERE: replace the ... below
    a, b = ..., ...
    """
    lines = source.split("\n")
    if not any(_marker(line) for line in lines):
        return source
    chunks = _regions(lines, where)
    only_solution = all(kind == "solution" or not "".join(body).strip()
                        for kind, _, body in chunks)
    out = []
    for kind, indent, body in chunks:
        if kind == "text":
            out.extend(body)
        elif kind == "hidden":
            continue
        elif cell_type != "code":
            out.append(indent + MARKDOWN_PROMPT)
        else:
            bound = _bound_names("\n".join(body))
            if bound is not None and keep is not None:
                bound = [b for b in bound if set(re.findall(r"\w+", b.split("=")[0])) & keep]
            if only_solution:
                out.append(indent + ANSWER_PROMPT)
            out.extend(indent + b for b in (bound or ["..."]))
    # A hidden region at the end leaves trailing blank lines behind; drop them.
    while out and not out[-1].strip():
        out.pop()
    return "\n".join(out)


def strip_outputs(nb):
    """Clear outputs and execution counts in place, and return the notebook.

    Examples
    --------
    >>> import nbformat
    >>> cell = nbformat.v4.new_code_cell("1 + 1", execution_count=3,
    ...     outputs=[nbformat.v4.new_output("execute_result", {"text/plain": "2"})])
    >>> nb = strip_outputs(nbformat.v4.new_notebook(cells=[cell]))
    >>> nb.cells[0].outputs, nb.cells[0].execution_count
    ([], None)
    """
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
            cell.metadata.pop("execution", None)
    nb.metadata.pop("widgets", None)
    return nb


def _cell_id(stem: str, index: int) -> str:
    return hashlib.sha1(f"{stem}:{index}".encode()).hexdigest()[:12]


def make_exercise(solution, *, name: str = "notebook"):
    """The exercise notebook generated from a solution notebook (a new object).

    Parameters
    ----------
    solution : nbformat.NotebookNode
        The solution notebook (it is not modified).
    name : str
        Its name, for error messages and for cell ids when the solution has none.

    Returns
    -------
    nbformat.NotebookNode
        Solution regions replaced, hidden tests removed, outputs cleared, metadata reduced to
        the kernel spec and the cell tags.

    Raises
    ------
    MarkerError
        Markers that do not pair up; :class:`HiddenCheckError` for a hidden check that breaks
        the rule of :func:`hidden_anchors`.
    """
    if solution.get("nbformat", 4) != 4:
        solution = nbformat.convert(solution, 4)
    nb = copy.deepcopy(solution)
    hidden_anchors(nb, name=name)  # a hidden check that breaks the rule is never handed out
    cells = []
    used = _used_names(nb.cells, lambda index: f"{name}, cell {index + 1}")
    for index, cell in enumerate(nb.cells):
        where = f"{name}, cell {index + 1}"
        source = cell.source
        had_hidden = any(_marker(line) == HIDDEN_BEGIN for line in source.split("\n"))
        source = exercise_source(source, cell_type=cell.cell_type, where=where, keep=used)
        if had_hidden and not source.strip():
            continue
        tags = list(cell.get("metadata", {}).get("tags", []))
        meta = {"tags": tags} if tags else {}
        if "manual" in cell.get("metadata", {}):    # a rubric item (grading.manual.KEY)
            meta["manual"] = copy.deepcopy(cell.metadata["manual"])
        new = {"cell_type": cell.cell_type, "metadata": meta,
               "source": source, "id": cell.get("id") or _cell_id(name, index)}
        if cell.cell_type == "code":
            new.update(outputs=[], execution_count=None)
        if cell.get("attachments") and cell.cell_type != "code":
            new["attachments"] = cell["attachments"]
        cells.append(nbformat.from_dict(new))
    if any(_marker(line) == HIDDEN_BEGIN for c in nb.cells for line in c.source.split("\n")):
        _declare_hidden(cells, name)
    header = next((c for c in cells if c.cell_type == "markdown"), None)
    if header is not None:
        header.source = header.source.rstrip("\n") + "\n\n" + grading_note()
    out = nbformat.v4.new_notebook(cells=cells)
    out.metadata = nbformat.from_dict({"kernelspec": dict(_KERNELSPEC),
                                       "language_info": {"name": "python"}})
    out.nbformat, out.nbformat_minor = 4, 5
    return out


def grading_note() -> str:
    """The paragraph an exercise's header gets: how the grader runs the notebook, with its time
    limits as the grader sets them (:class:`course_lib.grading.Limits`, the one definition).

    Examples
    --------
    >>> "60 s" in grading_note()
    True
    """
    from .grading.kernels import Limits
    limits = Limits()
    return textwrap.fill(f"**How it is graded.** The grader runs your notebook from the top in a fresh "
            f"kernel and stops any cell that runs longer than {limits.cell_timeout:g} s (the "
            f"whole notebook has {limits.timeout:g} s); what a stopped cell would have set "
            f"counts as not answered. Keep each step well under {limits.cell_timeout:g} s on "
            "the course machine: every route the text suggests does.", width=99)


def _declare_hidden(cells, name):
    for cell in cells:
        if cell.cell_type != "code":
            continue
        lines = cell.source.split("\n")
        for i, line in enumerate(lines):
            if line.strip() == _IMPORT:
                lines.insert(i + 1, line[: len(line) - len(line.lstrip())] + HIDDEN_DECLARATION)
                cell.source = "\n".join(lines)
                return
    raise MarkerError(f"{name} has hidden tests but no code cell with the line {_IMPORT!r}; "
                      "the exercise must declare its hidden checks after that import.")


def notebook_text(nb) -> str:
    """The notebook as it is stored: nbformat's stable JSON (sorted keys, indent 1) and a newline."""
    return nbformat.writes(nb) + "\n"


def read_notebook(path):
    """Read a notebook file (nbformat 4)."""
    with open(path, encoding="utf-8") as fh:
        return nbformat.read(fh, as_version=4)


def write_notebook(nb, path) -> None:
    """Write ``nb`` to ``path`` atomically in :func:`notebook_text` form."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(notebook_text(nb), encoding="utf-8")
    tmp.replace(path)


@dataclass
class SyncReport:
    """How the committed exercises compare with a fresh generation from the solutions.

    Attributes
    ----------
    up_to_date : list of Path
        Exercises equal to what the generator produces.
    stale : list of Path
        Exercises that differ (or, after :func:`generate_exercises`, were rewritten).
    missing : list of Path
        Exercises that do not exist yet (or, after generating, were created).
    orphans : list of Path
        Exercises with no solution notebook of the same name.
    """

    up_to_date: list = field(default_factory=list)
    stale: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    orphans: list = field(default_factory=list)

    @property
    def in_sync(self) -> bool:
        return not (self.stale or self.missing or self.orphans)

    def summary(self, *, wrote: bool = False) -> str:
        """One line per problem, or a single "in sync" line."""
        lines = []
        verb_stale, verb_missing = ("regenerated", "created") if wrote else ("out of date", "missing")
        lines += [f"{verb_stale}: {p}" for p in self.stale]
        lines += [f"{verb_missing}: {p}" for p in self.missing]
        lines += [f"no solution for: {p} (remove it, or add the solution notebook)"
                  for p in self.orphans]
        if not lines:
            lines.append(f"{len(self.up_to_date)} exercise(s) in sync with their solutions.")
        return "\n".join(lines)


def _pairs(solutions_dir, exercises_dir, names=None):
    solutions_dir, exercises_dir = Path(solutions_dir), Path(exercises_dir)
    if not solutions_dir.is_dir():
        raise FileNotFoundError(f"no solutions folder {solutions_dir}; run from the course root "
                                "or give the folder explicitly.")
    sources = sorted(p for p in solutions_dir.glob("*.ipynb"))
    if names:
        wanted = {Path(n).stem for n in names}
        unknown = wanted - {p.stem for p in sources}
        if unknown:
            raise FileNotFoundError(f"no solution notebook named {sorted(unknown)} in {solutions_dir}.")
        sources = [p for p in sources if p.stem in wanted]
    return [(src, exercises_dir / src.name) for src in sources]


def _expected(src: Path) -> str:
    return notebook_text(make_exercise(read_notebook(src), name=src.stem))


def check_exercises(solutions_dir="solutions", exercises_dir="exercises", names=None) -> SyncReport:
    """Compare every committed exercise with what :func:`make_exercise` makes of its solution.

    Nothing is written. ``names`` restricts the comparison to some notebooks (stems or file
    names); orphans are reported only when all notebooks are compared.
    """
    report = SyncReport()
    for src, dst in _pairs(solutions_dir, exercises_dir, names):
        if not dst.exists():
            report.missing.append(dst)
        elif dst.read_text(encoding="utf-8") != _expected(src):
            report.stale.append(dst)
        else:
            report.up_to_date.append(dst)
    if not names and Path(exercises_dir).is_dir():
        stems = {p.stem for p in Path(solutions_dir).glob("*.ipynb")}
        report.orphans = sorted(p for p in Path(exercises_dir).glob("*.ipynb") if p.stem not in stems)
    return report


def generate_exercises(solutions_dir="solutions", exercises_dir="exercises", names=None) -> SyncReport:
    """Write ``exercises/NN_*.ipynb`` from ``solutions/NN_*.ipynb``; only changed files are written.

    Returns the :class:`SyncReport` of what was rewritten (``stale``) and created (``missing``).
    """
    report = SyncReport()
    Path(exercises_dir).mkdir(parents=True, exist_ok=True)
    for src, dst in _pairs(solutions_dir, exercises_dir, names):
        text = _expected(src)
        if dst.exists() and dst.read_text(encoding="utf-8") == text:
            report.up_to_date.append(dst)
            continue
        (report.stale if dst.exists() else report.missing).append(dst)
        tmp = dst.with_name(f".{dst.name}.tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(dst)
    if not names:
        stems = {p.stem for p in Path(solutions_dir).glob("*.ipynb")}
        report.orphans = sorted(p for p in Path(exercises_dir).glob("*.ipynb") if p.stem not in stems)
    return report


def execute_notebook(path, *, timeout: int = 120, kernel_name: str = "python3", inplace: bool = True):
    """Run a notebook top to bottom in a fresh kernel (in its own folder) and store the outputs.

    Cells tagged ``raises-exception`` may raise; any other error stops the run and raises
    ``nbclient.exceptions.CellExecutionError`` naming the cell. No timings are recorded, so the
    stored file changes only when an output does.

    Parameters
    ----------
    path : str or Path
    timeout : int
        Seconds allowed per cell.
    kernel_name : str
    inplace : bool
        Write the executed notebook back to ``path`` (else only return it).

    Returns
    -------
    nbformat.NotebookNode
    """
    import os

    from nbclient import NotebookClient

    path = Path(path)
    nb = strip_outputs(read_notebook(path))
    env_backend = os.environ.pop("MPLBACKEND", None)   # it leaks into kernels and breaks inline
    try:
        NotebookClient(nb, timeout=timeout, kernel_name=kernel_name, record_timing=False,
                       store_widget_state=True,
                       resources={"metadata": {"path": str(path.parent.resolve())}}).execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    if inplace:
        write_notebook(nb, path)
    return nb


# --- the rule of hidden checks -------------------------------------------------------------------
class HiddenCheckError(MarkerError):
    """A hidden check that breaks the rule of :func:`hidden_anchors` (the message says which
    and how to fix it)."""


def _code_tree(source):
    lines = [ln for ln in source.split("\n") if not ln.lstrip().startswith(("%", "!"))]
    try:
        return ast.parse("\n".join(lines))
    except SyntaxError:
        return None


def _call_roots(tree) -> set:
    """ids of the Name nodes that are the root of a called function (``f`` of ``f(x)``,
    ``sp`` of ``sp.Matrix(x)``): calling is not reading an answer's value."""
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            while isinstance(func, ast.Attribute):
                func = func.value
            if isinstance(func, ast.Name):
                roots.add(id(func))
    return roots


def _guards(tree) -> set:
    """ids of the Name nodes in ``x is ...`` / ``x is not ...`` (a guard, not a use)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare) and all(isinstance(op, (ast.Is, ast.IsNot))
                                                 for op in node.ops) and any(
                isinstance(c, ast.Constant) and c.value is Ellipsis for c in node.comparators):
            out |= {id(n) for n in ast.walk(node.left) if isinstance(n, ast.Name)}
    return out


def _reads(trees, *, guards=True) -> set:
    """Names whose values the code reads (not called functions, not names it binds first)."""
    bound, reads = set(), set()
    for tree in trees:
        calls, skip = _call_roots(tree), (set() if guards else _guards(tree))
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) and \
                    id(node) not in calls and id(node) not in skip and node.id not in bound:
                reads.add(node.id)
        bound |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)
                  and isinstance(n.ctx, ast.Store)}
    return reads


def _shape(call) -> tuple:
    return (len(call.args), tuple(sorted(k.arg or "**" for k in call.keywords)))


def _calls(tree, names) -> list:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
            and n.func.id in names]


@dataclass
class _Layout:
    """What a solution notebook asks for and gives, cell by cell."""

    asked: dict = field(default_factory=dict)      # name -> last cell whose solution binds it
    functions: dict = field(default_factory=dict)  # def with a solution body -> its cell
    given_calls: dict = field(default_factory=dict)  # function -> [(cell, shape)] in given code
    modules: set = field(default_factory=set)
    checks: list = field(default_factory=list)     # (cell, qid, hidden, answer+setup trees)
    statements: list = field(default_factory=list)  # (cell, Assign node) outside hidden regions


def _check_sites(index, tree, hidden):
    for stmt_pos, stmt in enumerate(tree.body):
        for node in ast.walk(stmt):
            if not isinstance(node, ast.Call):
                continue
            q = next((k.value.value for k in node.keywords if k.arg == "question"
                      and isinstance(k.value, ast.Constant)), None)
            if not isinstance(q, str):
                continue
            func = node.func.attr if isinstance(node.func, ast.Attribute) else ""
            kw = {k.arg: k.value for k in node.keywords if k.arg}
            answer = (node.args[1] if len(node.args) > 1 else kw.get("actual")) \
                if func == "compare" else (node.args[0] if node.args else kw.get("answer"))
            if answer is not None:
                setup = ast.Module(body=tree.body[:stmt_pos], type_ignores=[])
                yield index, q, hidden, [setup, ast.Expression(body=answer)]


def _read_chunk(lay, index, kind, tree):
    if kind == "solution":
        lay.asked.update((node.id, index) for node in ast.walk(tree)
                         if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store))
    elif kind == "text":
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                lay.modules |= {(a.asname or a.name).split(".")[0] for a in node.names}
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                lay.given_calls.setdefault(node.func.id, []).append((index, _shape(node)))


def _layout(nb, name) -> _Layout:
    lay = _Layout()
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        chunks = _regions(cell.source.split("\n"), f"{name}, cell {index + 1}")
        for kind, _, body in chunks:
            tree = _code_tree(textwrap.dedent("\n".join(body)))
            if tree is not None:
                _read_chunk(lay, index, kind, tree)
        whole = _code_tree(cell.source)
        if whole is None:
            continue
        for node in ast.walk(whole):  # a def whose body the student writes: asked for by name
            if isinstance(node, ast.FunctionDef) and SOLUTION_BEGIN in \
                    "\n".join(cell.source.split("\n")[node.lineno - 1:node.end_lineno]):
                lay.functions[node.name] = index
        hidden_lines = [ln for kind, _, body in chunks if kind == "hidden" for ln in body]
        if hidden_lines:
            tree = _code_tree(textwrap.dedent("\n".join(hidden_lines)))
            lay.checks += list(_check_sites(index, tree, True)) if tree else []
        outside = "\n".join(ln for kind, _, body in chunks if kind != "hidden" for ln in body)
        tree = _code_tree(outside)
        if tree is not None:
            lay.checks += list(_check_sites(index, tree, False))
            lay.statements += [(index, n) for n in ast.walk(tree) if isinstance(n, ast.Assign)]
    lay.checks.sort(key=lambda c: c[0])
    return lay


def _contents(lay, trees) -> set:
    """The asked-for answers a visible check's answer is made of: its own names, the names its
    setup reads, and those the statements binding them read."""
    names = _reads(trees, guards=False)
    names |= {n.id for t in trees for n in ast.walk(t) if isinstance(n, ast.Name)
              and isinstance(n.ctx, ast.Store)}
    for _, stmt in lay.statements:
        targets = {n.id for t in stmt.targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        if targets & names:
            names |= _reads([stmt], guards=False)
    return names & (set(lay.asked) | set(lay.functions))


def hidden_anchors(nb, *, name: str = "notebook") -> dict:
    """``{hidden question: the visible question after whose check its answer is read}``.

    The rule of hidden checks (graded as seen): a hidden check

    * reads only answers a graded question asks for by name: names the solution's answers
      bind (the exercise lists them as ``name = ...``) -- not what a provided cell makes, which a
      student may skip or reuse;
    * calls a function the student writes only as the exercise's own code calls it (the same
      number of arguments and the same keywords), so a signature the visible checks accept
      works;
    * never grades an answer a visible check grades (nor what that answer is made of);
    * is read where the question that asks for its answer is checked (the first visible check
      after the answer's cell), not at the end of the notebook, which later cells may change.

    Raises
    ------
    HiddenCheckError
        naming the hidden check and what it must change.

    Examples
    --------
    >>> import nbformat
    >>> code = nbformat.v4.new_code_cell
    >>> nb = nbformat.v4.new_notebook(cells=[
    ...     code("import course_lib as cl\\neom = model.eom"),
    ...     code("### BEGIN SOLUTION\\nT = 1\\nT0 = 2\\n### END SOLUTION"),
    ...     code("cl.check.kinetic_energy(T, model, question='T')"),
    ...     code("### BEGIN HIDDEN TESTS\\ncl.check.compare(2, T0, question='T0', hidden=True)"
    ...          "\\n### END HIDDEN TESTS")])
    >>> hidden_anchors(nb)
    {'T0': 'T'}
    >>> nb.cells[3].source = nb.cells[3].source.replace("T0,", "eom,")
    >>> hidden_anchors(nb)
    Traceback (most recent call last):
    ...
    course_lib.notebooks.HiddenCheckError: notebook, cell 4: the hidden check 'T0' reads `eom`, which no graded question asks for by name (a provided cell makes it, or nothing does); a hidden check may read only the answers the exercise asks for
    """
    lay = _layout(nb, name)
    visible = [c for c in lay.checks if not c[2]]
    anchors = {}
    for cell, qid, hidden, trees in lay.checks:
        if not hidden:
            continue
        where = f"{name}, cell {cell + 1}: the hidden check {qid!r}"
        reads = _reads(trees) - lay.modules
        stray = sorted(n for n in reads if n not in lay.asked and n not in lay.functions)
        if stray:
            raise HiddenCheckError(
                f"{where} reads `{stray[0]}`, which no graded question asks for by name (a "
                "provided cell makes it, or nothing does); a hidden check may read only the "
                "answers the exercise asks for")
        called = set()
        for t in trees:
            for call in _calls(t, lay.functions):
                called.add(call.func.id)
                shapes = [s for c, s in lay.given_calls.get(call.func.id, []) if c < cell]
                if _shape(call) not in shapes:
                    raise HiddenCheckError(
                        f"{where} calls `{ast.unparse(call)}`, but the exercise's own code never "
                        f"calls `{call.func.id}` that way, so a student's signature that every "
                        "visible check accepts could fail here; remove the hidden check or read "
                        "a named answer")
        for _, vid, _, vtrees in visible:
            shared = (_reads(trees, guards=False) | called) & _contents(lay, vtrees)
            if shared:
                raise HiddenCheckError(
                    f"{where} grades `{sorted(shared)[0]}` again, already graded by the visible "
                    f"question {vid!r}; a hidden check probes another quantity, never the same "
                    "answer twice")
        made = [lay.asked.get(n, lay.functions.get(n, -1)) for n in reads | called]
        since = max(made, default=-1)
        anchor = next((vid for c, vid, _, _ in visible if since <= c <= cell), None)
        if anchor is None:
            raise HiddenCheckError(f"{where} has no visible check between the answer it reads "
                                   "and itself; put it after the check of the question that "
                                   "asks for that answer")
        anchors[qid] = anchor
    return anchors


def provided_statements(solution) -> frozenset:
    """The assignments the exercise of ``solution`` hands out (its code outside the answers:
    ``T2 = cl.to_plain(double.kinetic_energy)``), as ``ast.unparse`` text; what the exercise
    provides is never a copied answer (:mod:`course_lib.grading.provenance`).

    Examples
    --------
    >>> import nbformat
    >>> nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
    ...     "T2 = double.kinetic_energy\\n### BEGIN SOLUTION\\nM = T2\\n### END SOLUTION")])
    >>> sorted(provided_statements(nb))
    ['T2 = double.kinetic_energy']
    """
    out = set()
    for cell in make_exercise(solution).cells:
        if cell.cell_type != "code":
            continue
        tree = _code_tree(cell.source)
        for node in ast.walk(tree) if tree is not None else ():
            if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)) and not (
                    isinstance(node.value, ast.Constant) and node.value.value is Ellipsis) and \
                    not (isinstance(node.value, ast.Tuple) and all(
                        isinstance(e, ast.Constant) and e.value is Ellipsis
                        for e in node.value.elts)):
                out.add(ast.unparse(node))
    return frozenset(out)
