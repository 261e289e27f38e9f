"""The layering rule of course_lib (docs/LAYOUT.md), checked on the code's own imports.

Pure and fast: every module of course_lib is parsed with :mod:`ast` (nothing is imported), its
imports -- at module level and inside functions alike -- resolved to the modules of course_lib
they load, and three rules are held against the graph:

1. **Floors.** Each module stands on one floor of :data:`FLOORS`; it may import its own floor
   and those below, never a higher one.
2. **No circles** between modules (function-level imports included: a circle hidden in a
   function is still two modules that need each other).
3. **No private name crosses a module boundary**: ``from .x import _y`` (or ``x._y``) outside
   ``x``. A private *module* (``grading/_export.py``) may be imported inside its own package.

Today's violations are listed in :data:`KNOWN_UPWARD`, :data:`KNOWN_CIRCLES` and
:data:`KNOWN_PRIVATE`, each with the step of issue 22 that removes it. An entry that no longer
occurs fails the test as well, so the lists can only shrink: delete the entry with the change
that fixes it.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "course_lib"

#: The floors, lowest first: (name, module prefixes). A prefix covers the module and its
#: submodules; the longest prefix decides. ``pkg.__init__`` stands for the package module alone.
FLOORS = (
    ("foundation", ("course_lib.symbols", "course_lib.roundoff", "course_lib._fastimport",
                    "course_lib.stepping")),
    ("equations", ("course_lib.eom", "course_lib.constrained")),
    ("model", ("course_lib.models.__init__", "course_lib.models.base",
               "course_lib.models.coordinates", "course_lib.models.catalogue",
               "course_lib.models.mutations.__init__", "course_lib.models.mutations.base",
               "course_lib.models.mutations.core")),
    ("codegen", ("course_lib.codegen",)),
    ("statespace", ("course_lib.statespace",)),
    ("simulation", ("course_lib.simulate", "course_lib.dae")),
    ("analysis", ("course_lib.linear", "course_lib.solvers", "course_lib.control",
                  "course_lib.realtime")),
    ("viz", ("course_lib.viz",)),
    ("check", ("course_lib.check",)),
    # the families, and the modules of families still spread over models/, kinematics/, check/,
    # viz/ and the top; the old doors (re-exports) of the moved ones stand here too
    ("family", ("course_lib.families",
                "course_lib.models.pendulum", "course_lib.models.furuta",
                "course_lib.models.four_bar", "course_lib.models.parallel",
                "course_lib.models.vehicle",
                "course_lib.models.mutations.chain", "course_lib.models.mutations.spatial",
                "course_lib.models.mutations.closed_loop",
                "course_lib.models.mutations.parallel_platform",
                "course_lib.models.mutations.vehicle",
                "course_lib.kinematics", "course_lib.four_bar_dynamics",
                "course_lib.platform_dynamics",
                "course_lib.check.closed_loop", "course_lib.check.platform",
                "course_lib.check.platform_dynamics", "course_lib.check.platform_poses",
                "course_lib.check.vehicle",
                "course_lib.viz.platform",
                "course_lib.independent")),     # the Furuta pendulum in Pinocchio (furuta step)
    # what lists every family: the families' list (the catalogue and the mistakes' table, filled
    # by register(), stand on the model floor)
    ("registry", ("course_lib.families.__init__",)),
    ("grading", ("course_lib.grading", "course_lib.notebooks", "course_lib.release")),
    ("face", ("course_lib.__init__", "course_lib.cli")),
)

# (importer, imported): why it is there -- the step of issue 22 that removes it.
KNOWN_UPWARD = {
    ("course_lib.eom", "course_lib.check.normalize"):
        "equations read answers' spelling: the shared reader moves down to symbols (layer step)",
    ("course_lib.check.kinds", "course_lib.check.closed_loop"):
        "loop kinds wired in by hand: four-bar family register() (four-bar step)",
    ("course_lib.check.kinds", "course_lib.check.platform"):
        "platform kinds wired in by hand: platforms family register() (platforms step)",
    ("course_lib.check.kinds", "course_lib.check.platform_dynamics"):
        "platform kinds wired in by hand: platforms family register() (platforms step)",
    ("course_lib.viz", "course_lib.viz.platform"):
        "viz base re-exports the platforms' pictures: platforms family (platforms step)",
}

# a set of modules that import each other: why, and the step that opens it
KNOWN_CIRCLES = {
    frozenset({"course_lib.codegen", "course_lib.codegen.export"}):
        "export borrows codegen's private preparation: move _as_eom/_Prepared down (codegen step)",
}

# (importer, source module, private names): why, and the step that removes them
KNOWN_PRIVATE = {
    ("course_lib.check.closed_loop", "course_lib.check.derived", "_number _off_by"):
        "number judging helpers: make public in derived (check engine step)",
    ("course_lib.check.control", "course_lib.check.dynamics", "_equilibrium _linear_mutations"):
        "linearization helpers: make public in dynamics (check engine step)",
    ("course_lib.check.poles", "course_lib.check.dynamics", "_equilibrium _linear_mutations"):
        "linearization helpers: make public in dynamics (check engine step)",
    ("course_lib.check.poles", "course_lib.check.analysis", "_values"):
        "parameter values of a quantity: make public in analysis (check engine step)",
    ("course_lib.check.platform_dynamics", "course_lib.check.platform",
     "_begin _choice _joint_names _kin _platform_model _program _run"):
        "the platform judges' common steps: one module of families/platforms (platforms step)",
    ("course_lib.codegen.export", "course_lib.codegen", "_Prepared _as_eom"):
        "codegen's preparation: public in a codegen module of its own (codegen step)",
    ("course_lib.control", "course_lib.codegen", "_as_eom"):
        "codegen's preparation: public (codegen step)",
    ("course_lib.linear", "course_lib.codegen", "_Prepared _as_eom"):
        "codegen's preparation: public (codegen step)",
    ("course_lib.realtime", "course_lib.codegen", "_Prepared"):
        "codegen's preparation: public (codegen step)",
    ("course_lib.statespace", "course_lib.codegen", "_resolve_backend"):
        "backend choice: public (codegen step)",
    ("course_lib.grading.assignment", "course_lib.grading.execute", "_python _root_name"):
        "cell source helpers: public in grading (grading step)",
    ("course_lib.grading.provenance", "course_lib.grading.execute", "_python"):
        "cell source helpers: public in grading (grading step)",
    ("course_lib.models.mutations.chain", "course_lib.models.mutations.base",
     "_GRAVITY _KINETIC _square _symbols"):
        "the mistakes' core helpers: public in mutations.base (pendulum step)",
    ("course_lib.models.mutations.closed_loop", "course_lib.models.mutations.base", "_KINETIC"):
        "the mistakes' core helpers: public in mutations.base (four-bar step)",
    ("course_lib.kinematics.workspace", "course_lib.kinematics.parallel",
     "_ROUND _geometry _ik _measures"):
        "the platforms' kinematics internals: one family folder, public there (platforms step)",
    ("course_lib.viz.platform", "course_lib.viz.animation", "_offline _palette_frames"):
        "animation helpers: public in viz base (platforms step)",
    ("course_lib.viz.spatial", "course_lib.viz.animation",
     "_param_vectors _player _runs _timeline"):
        "animation helpers: public in viz base (Furuta step)",
    ("course_lib.viz.spatial", "course_lib.viz.drawing", "_segments"):
        "drawing helper: public in viz base (Furuta step)",
}


# --- the graph --------------------------------------------------------------------------------
def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules(package: Path = PACKAGE, root: Path = ROOT) -> dict:
    """Module name -> (is a package, source text) of every module under ``package``."""
    return {module_name(p, root): (p.name == "__init__.py", p.read_text(encoding="utf-8"))
            for p in sorted(package.rglob("*.py"))}


def _resolve(target: str, name, modules) -> str | None:
    """The module of ``modules`` that ``from target import name`` (or ``import target``) loads."""
    if name and f"{target}.{name}" in modules:
        return f"{target}.{name}"
    while target and target not in modules:
        target = target.rpartition(".")[0]
    return target or None


def imports(modules: dict) -> list:
    """``(importer, imported module, name or None, line)`` for every import inside ``modules``.

    ``name`` is the name taken (``from m import name``), or the attribute read on a module
    bound by an import (``m._x``); None for a whole-module import.
    """
    top = {m.split(".")[0] for m in modules}
    found = []
    for module, (is_package, source) in modules.items():
        tree = ast.parse(source, module)
        package = module if is_package else module.rpartition(".")[0]
        bound = {}   # local name -> module of ours it stands for
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] in top:
                        target = _resolve(alias.name, None, modules)
                        found.append((module, target, None, node.lineno))
                        if alias.asname:
                            bound[alias.asname] = target
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] not in top:
                    continue
                for alias in node.names:
                    imported = _resolve(target, alias.name, modules)
                    submodule = imported == f"{target}.{alias.name}"
                    found.append((module, imported, None if submodule else alias.name,
                                  node.lineno))
                    if submodule:
                        bound[alias.asname or alias.name] = imported
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and _private(node.attr)
                    and f"{bound[node.value.id]}.{node.attr}" not in modules):
                found.append((module, bound[node.value.id], node.attr, node.lineno))
    return [f for f in found if f[1] is not None and f[1] != f[0]]


def _private(name) -> bool:
    return bool(name) and name.startswith("_") and not name.startswith("__")


def floor_of(module: str, floors=FLOORS):
    """``(index, name)`` of the floor ``module`` stands on, or None when no prefix covers it."""
    best = None
    for index, (name, prefixes) in enumerate(floors):
        for prefix in prefixes:
            if prefix.endswith(".__init__"):
                covers = module == prefix[:-len(".__init__")]
            else:
                covers = module == prefix or module.startswith(prefix + ".")
            if covers:
                if best is None or len(prefix) > best[0]:
                    best = (len(prefix), index, name)
    return None if best is None else best[1:]


def upward(found, floors=FLOORS) -> dict:
    """(importer, imported) -> first line, for every import from a lower floor to a higher one."""
    out = {}
    for importer, imported, _, line in found:
        if floor_of(importer, floors)[0] < floor_of(imported, floors)[0]:
            out.setdefault((importer, imported), line)
    return out


def circles(found) -> set:
    """The strongly connected sets of two modules or more (Tarjan's algorithm)."""
    graph = {}
    for importer, imported, _, _ in found:
        graph.setdefault(importer, set()).add(imported)
        graph.setdefault(imported, set())
    index, low, stack, on_stack, out = {}, {}, [], set(), set()

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph[node]):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                out.add(frozenset(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return out


def family_of(module: str):
    """The family a module of ``course_lib/families/`` belongs to (None outside it)."""
    parts = module.split(".")
    return parts[2] if parts[:2] == ["course_lib", "families"] and len(parts) > 2 else None


def across_families(found) -> set:
    """(importer, imported) for every import from one family's folder into another's."""
    return {(a, b) for a, b, _, _ in found
            if family_of(a) and family_of(b) and family_of(a) != family_of(b)}


def private_crossings(found, modules) -> set:
    """(importer, source module, name) for every private name taken from another module."""
    out = set()
    for importer, imported, name, _ in found:
        if not _private(name):
            continue
        if f"{imported}.{name}" in modules:
            continue   # a private module, imported inside its package
        out.add((importer, imported, name))
    return out


def _expand(known) -> dict:
    return {(a, b, name): why for (a, b, names), why in known.items() for name in names.split()}


def _report(title, items) -> str:
    return title + "\n" + "\n".join(f"  {item}" for item in sorted(items, key=str))


# --- the rules --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def graph():
    modules = package_modules()
    return modules, imports(modules)


def test_every_module_stands_on_a_floor(graph):
    modules, _ = graph
    homeless = [m for m in modules if floor_of(m) is None]
    assert not homeless, _report("modules on no floor of FLOORS (add them):", homeless)


def test_no_import_runs_up(graph):
    _, found = graph
    seen = upward(found)
    new = {k: f"line {v}" for k, v in seen.items() if k not in KNOWN_UPWARD}
    gone = set(KNOWN_UPWARD) - set(seen)
    assert not new, _report("imports from a lower floor to a higher one (docs/LAYOUT.md):",
                            [f"{a} -> {b} ({line})" for (a, b), line in new.items()])
    assert not gone, _report("KNOWN_UPWARD entries that no longer occur (delete them):", gone)


def test_no_circles(graph):
    _, found = graph
    seen = circles(found)
    new = seen - set(KNOWN_CIRCLES)
    gone = set(KNOWN_CIRCLES) - seen
    assert not new, _report("modules that import each other:", [sorted(c) for c in new])
    assert not gone, _report("KNOWN_CIRCLES entries that no longer occur (delete them):",
                             [sorted(c) for c in gone])


def test_no_private_name_crosses_a_module(graph):
    modules, found = graph
    seen = private_crossings(found, modules)
    known = _expand(KNOWN_PRIVATE)
    new = seen - set(known)
    gone = set(known) - seen
    assert not new, _report("private names imported from another module:", new)
    assert not gone, _report("KNOWN_PRIVATE names no longer imported (delete them):", gone)


def test_families_import_no_other_family(graph):
    _, found = graph
    crossing = across_families(found)
    assert not crossing, _report("a family imports another (move the shared part to the core):",
                                 crossing)


def test_known_entries_say_why():
    for table in (KNOWN_UPWARD, KNOWN_CIRCLES, KNOWN_PRIVATE):
        for key, why in table.items():
            assert isinstance(why, str) and "step" in why, key


# --- the checker catches what it is for ---------------------------------------------------------
@pytest.fixture
def synthetic(tmp_path):
    """A tiny package ``pkg``: low imports high inside a function, a circle, a private name."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from . import low\n",
        "low.py": "def f():\n    from .high import g\n    return g\n",
        "high.py": "from . import low\nfrom .sub.deep import _hidden\nfrom . import _impl\n",
        "_impl.py": "x = 1\n",
        "sub/__init__.py": "",
        "sub/deep.py": "import pkg.high as h\n_hidden = h\ny = h._secret\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text, encoding="utf-8")
    modules = package_modules(pkg, tmp_path)
    floors = (("low", ("pkg.low", "pkg._impl", "pkg.sub")), ("high", ("pkg.high",)),
              ("face", ("pkg.__init__",)))
    return modules, imports(modules), floors


def test_checker_catches_a_synthetic_violation(synthetic):
    modules, found, floors = synthetic
    assert upward(found, floors) == {("pkg.low", "pkg.high"): 2, ("pkg.sub.deep", "pkg.high"): 1}
    assert circles(found) == {frozenset({"pkg.low", "pkg.high", "pkg.sub.deep"})}
    assert private_crossings(found, modules) == {("pkg.high", "pkg.sub.deep", "_hidden"),
                                                 ("pkg.sub.deep", "pkg.high", "_secret")}
    assert floor_of("pkg", floors) == (2, "face") and floor_of("pkg.sub.deep", floors)[1] == "low"


def test_checker_catches_a_family_importing_another():
    found = [("course_lib.families.a.check", "course_lib.families.b.model", "x", 3),
             ("course_lib.families.a.check", "course_lib.families.a.model", "y", 4),
             ("course_lib.families.a", "course_lib.check.kinds", None, 5)]
    assert across_families(found) == {("course_lib.families.a.check",
                                        "course_lib.families.b.model")}


def main():
    """Print the module-level figures of docs/LAYOUT.md (``python tests/test_layering.py``)."""
    modules = package_modules()
    found = imports(modules)
    pairs = {(a, b) for a, b, _, _ in found}
    private = private_crossings(found, modules)
    print(f"{len(modules)} modules, {len(pairs)} imports between distinct pairs of modules")
    print(_report(f"{len(upward(found))} imports run up:",
                  [f"{a} -> {b}" for a, b in upward(found)]))
    print(_report(f"{len(circles(found))} circles:", [sorted(c) for c in circles(found)]))
    print(f"{len(private)} private names in {len({(a, b) for a, b, _ in private})} imports "
          "cross a module boundary")
    print(f"KNOWN: {len(KNOWN_UPWARD)} upward, {len(KNOWN_CIRCLES)} circles, "
          f"{len(_expand(KNOWN_PRIVATE))} private names in {len(KNOWN_PRIVATE)} entries")


if __name__ == "__main__":
    main()
