"""One emitter for all generated code: named expressions and a signature in, source out.

Everything :mod:`course_lib` turns into code -- the right-hand side, the mass matrix and forcing,
energies, declared outputs, constraint residuals and, later, controllers and closed-loop steps --
goes through :func:`emit`::

    emitted = emit({"xdot": [...]}, Signature("rhs", (scalar("t", t), vector("x", [...]),
                   vector("r", [...], optional=True), vector("p", [...]))),
                   "python" | "c" | "octave", solve=Solve(unknowns, M, F))

One :func:`sympy.cse` pass covers every output (and the matrix and right-hand side of the linear
solve, when there is one), and the code is printed by SymPy's own printers
(:class:`~sympy.printing.pycode.PythonCodePrinter`, :class:`~sympy.printing.c.C99CodePrinter`,
:class:`~sympy.printing.octave.OctaveCodePrinter`). The generated code uses the model's own
names (``theta1``, ``theta1_dot``, ``L1``) rather than ``x0``/``p0``: each element of an argument
is unpacked into a local variable named after it. Names that are not identifiers of the language,
or that are its keywords, its math functions (``gamma``, ``y0`` in C's ``<math.h>``, ``i``, ``e``
in Octave) or the names of the arguments themselves (a radius ``r`` beside the input vector
``r``), get a trailing underscore; every internal name (common subexpressions ``s0``, the solve's
``M_0_1``) is chosen clear of them. :attr:`Emitted.identifiers` says which name each element got.

Why a linear solve is part of the emitter rather than left to the caller: ``M u' = F`` is solved
with an unrolled LDL^T factorisation in Python for small ``n`` (no NumPy call on the hot path;
above ``unroll`` speeds ``numpy.linalg.solve``), a Cholesky loop in C (returns -1 when ``M`` is
not positive definite) and ``M \\ F`` in Octave -- never a symbolic inversion, which explodes past
three coordinates. Outputs may then use the unknowns (reaction forces need the accelerations):
subexpressions that depend on them are placed after the solve.

What this module does not do: decide what to generate (:mod:`course_lib.codegen` does, for a
model), compile C (:mod:`course_lib.codegen.compiled`) or write files.
"""
from __future__ import annotations

import keyword
import math
import re
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.printing.c import C99CodePrinter
from sympy.printing.octave import OctaveCodePrinter
from sympy.printing.pycode import PythonCodePrinter

from ..symbols import to_plain

__all__ = ["emit", "Signature", "Argument", "scalar", "vector", "Solve", "Emitted", "EmitError",
           "LANGUAGES", "SingularMassMatrixError", "python_namespace"]

LANGUAGES = ("python", "c", "octave")


class EmitError(ValueError):
    """Expressions or a signature that cannot be turned into code; the message says why.

    ``EmitError(unknown, message)`` for expressions with names no argument provides: then
    :attr:`unknown` lists them (plain names).
    """

    def __init__(self, *args):
        self.unknown = args[0] if len(args) == 2 else []
        super().__init__(args[-1])


class SingularMassMatrixError(np.linalg.LinAlgError):
    """The mass matrix is not positive definite at the state reached."""


# --- the inputs of emit ---------------------------------------------------------------------
@dataclass(frozen=True)
class Argument:
    """One argument of a generated function: a scalar, or a vector of named elements.

    Attributes
    ----------
    name : str
        The argument's name in the code (``"x"``, ``"p"``).
    elements : tuple
        The SymPy objects the entries stand for: symbols, functions of time ``theta1(t)``, their
        derivatives. A scalar has one element.
    is_scalar : bool
    optional : bool
        Python only: the argument may be None, meaning all entries zero (the inputs ``r``).
    """

    name: str
    elements: tuple
    is_scalar: bool = False
    optional: bool = False


def scalar(name, element=None) -> Argument:
    """A scalar argument (e.g. the time ``t``); ``element`` defaults to ``Symbol(name)``."""
    return Argument(name, (sp.Symbol(name) if element is None else element,), is_scalar=True)


def vector(name, elements, *, optional=False) -> Argument:
    """A vector argument whose entries stand for ``elements`` (in order)."""
    return Argument(name, tuple(elements), optional=optional)


@dataclass(frozen=True)
class Signature:
    """The generated function's name and its arguments, in order."""

    name: str
    arguments: tuple


@dataclass(frozen=True)
class Solve:
    """``matrix * unknowns = rhs`` solved before the outputs (``matrix`` symmetric positive definite).

    ``unknowns`` are SymPy objects (e.g. the accelerations ``theta1(t).diff(t, 2)``) that the
    outputs may contain; only the upper triangle of ``matrix`` is evaluated.
    """

    unknowns: tuple
    matrix: sp.Matrix
    rhs: tuple
    #: False for a symmetric *quasi-definite* matrix (a saddle point ``[[M, J^T], [J, 0]]``
    #: with ``M`` positive definite and ``J`` of full rank): the same LDL^T without pivoting,
    #: whose pivots are then positive and negative; a pivot that vanishes (relative 1e-12)
    #: against the terms it is formed from and the pivots before it is a singular matrix.
    definite: bool = True


@dataclass(frozen=True)
class Emitted:
    """The source of one generated function.

    Attributes
    ----------
    language, name : str
    source : str
        The function definition.
    declaration : str
        C: its prototype (for a header); Python/Octave: its first line.
    identifiers : dict
        Element (SymPy object) -> the identifier it has in the code.
    operations : int
        Operation count of the generated arithmetic after common subexpression elimination
        (``sympy.count_ops``), the size of what was produced.
    returns_status : bool
        C: the function returns ``int`` (0, or -1 for a mass matrix that is not positive definite).
    """

    language: str
    name: str
    source: str
    declaration: str
    identifiers: dict = field(repr=False)
    _operations: object = field(repr=False, compare=False)   # an int, or what counts it
    returns_status: bool = False

    @property
    def operations(self) -> int:
        """``sympy.count_ops`` of the arithmetic after cse (counted when first asked for)."""
        if callable(self._operations):
            object.__setattr__(self, "_operations", self._operations())
        return self._operations

    def function(self, namespace=None):
        """Python only: execute the source and return the function."""
        if self.language != "python":
            raise EmitError(f"only Python source can be executed here; this is {self.language}.")
        ns = python_namespace() if namespace is None else namespace
        exec(compile(self.source, f"<course_lib generated: {self.name}>", "exec"), ns)
        return ns[self.name]


# --- names ----------------------------------------------------------------------------------
_C_MATH = {"acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil", "copysign",
           "cos", "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs", "fdim", "floor", "fma",
           "fmax", "fmin", "fmod", "frexp", "gamma", "hypot", "ilogb", "j0", "j1", "jn", "ldexp",
           "lgamma", "log", "log10", "log1p", "log2", "logb", "lrint", "lround", "modf", "nan",
           "nearbyint", "nextafter", "pow", "remainder", "rint", "round", "scalbn", "signbit",
           "sin", "sinh", "sqrt", "tan", "tanh", "tgamma", "trunc", "y0", "y1", "yn", "M_PI",
           "M_E", "NAN", "INFINITY", "HUGE_VAL", "I", "isnan", "isinf", "isfinite", "main",
           "bool", "true", "false", "_Bool", "_Complex", "_Imaginary"}
_OCTAVE_RESERVED = {
    "break", "case", "catch", "classdef", "continue", "do", "else", "elseif", "end", "end_try_catch",
    "end_unwind_protect", "endclassdef", "endenumeration", "endevents", "endfor", "endfunction",
    "endif", "endmethods", "endparfor", "endproperties", "endswitch", "endwhile", "enumeration",
    "events", "for", "function", "global", "if", "methods", "otherwise", "parfor", "persistent",
    "properties", "return", "switch", "try", "until", "unwind_protect", "unwind_protect_cleanup",
    "while", "i", "j", "I", "J", "e", "pi", "Inf", "inf", "NaN", "nan", "NA", "eps", "zeros",
    "ones", "eye", "size", "numel", "abs", "sqrt", "power", "mod", "rem", "max", "min", "sum",
    "true", "false", "ans", "nargin", "nargout", "realmax", "realmin", "sign", "double",
    "atan2", "floor", "ceil", "round", "log", "log2", "log10", "exp", "fix", "disp", "error"}
_PY_RESERVED = (set(keyword.kwlist) | set(keyword.softkwlist) | set(dir(math))
                | {"float", "int", "abs", "min", "max", "len", "range", "np", "math"})
_RESERVED = {"python": _PY_RESERVED,
             "c": set(C99CodePrinter().reserved_words) | _C_MATH,
             "octave": _OCTAVE_RESERVED | set(OctaveCodePrinter().known_functions)}


class _Namer:
    """Identifiers for one function: unique, valid in the language, clear of its reserved words."""

    def __init__(self, language):
        self.language = language
        self.taken = set()

    def _valid(self, name):
        name = re.sub(r"\W", "_", str(name), flags=re.ASCII) or "v"
        if name[0].isdigit() or (self.language == "octave" and name[0] == "_"):
            name = "v" + name
        return name

    def fresh(self, base):
        name = self._valid(base)
        while name in self.taken or name in _RESERVED[self.language] or name.startswith("__"):
            name += "_"
        self.taken.add(name)
        return name

    def reserve(self, name):
        if name in self.taken:
            raise EmitError(f"the argument name {name!r} is used twice in the signature; give each "
                            "argument its own name.")
        self.taken.add(name)


def _element_name(e):
    if isinstance(e, sp.Symbol):
        return e.name
    return str(to_plain(e))


# --- printers: internal symbols print as their identifiers ----------------------------------
class _Names:
    def __init__(self, names, settings):
        super().__init__(settings)
        self._names = names

    def _ident(self, expr):
        return self._names.get(expr, expr.name)

    def _print_Symbol(self, expr):
        return self._ident(expr)

    _print_Dummy = _print_Symbol


class _PyPrinter(_Names, PythonCodePrinter):
    def __init__(self, names):
        super().__init__(names, {"fully_qualified_modules": False, "standard": "python3"})

    def _print_Pow(self, expr, rational=False):
        # x*x is about twice as fast as x**2 on Python floats
        if expr.exp == 2 and expr.base.is_Symbol:
            name = self._ident(expr.base)
            return f"{name}*{name}"
        return super()._print_Pow(expr, rational=rational)


class _CPrinter(_Names, C99CodePrinter):
    def __init__(self, names):
        super().__init__(names, {})


class _OctavePrinter(_Names, OctaveCodePrinter):
    def __init__(self, names):
        super().__init__(names, {"inline": True})


_PRINTERS = {"python": _PyPrinter, "c": _CPrinter, "octave": _OctavePrinter}


def _tolist(v):
    return v.tolist() if isinstance(v, np.ndarray) else list(v)


def _singular(t, j, d):
    raise SingularMassMatrixError(
        f"the mass matrix is not positive definite at t = {t:.6g} (pivot {j} of its LDL^T "
        f"factorisation is {d:.3g}): check the parameters (a mass or inertia of zero?) and whether "
        "the state is at a singular configuration.")


def python_namespace() -> dict:
    """The globals generated Python code runs in: :mod:`math` and a few helpers."""
    ns = {k: getattr(math, k) for k in dir(math) if not k.startswith("_")}
    ns.update({"_tolist": _tolist, "_singular": _singular, "np": np, "_array": np.array,
               "_solve": np.linalg.solve})
    return ns


# --- the program: names, one cse, early/late split ------------------------------------------
def _shape(value):
    if isinstance(value, sp.MatrixBase):
        return value.shape, list(value)
    if isinstance(value, (list, tuple)):
        return (len(value),), [sp.sympify(v) for v in value]
    try:
        return (), [sp.sympify(value)]
    except (sp.SympifyError, TypeError):
        raise EmitError(f"an output must be a SymPy expression, a Matrix or a list of expressions; "
                        f"got {type(value).__name__}.") from None


def _flat_inputs(outputs, solve):
    items = []
    for value in outputs.values():
        items += list(value) if isinstance(value, (sp.MatrixBase, list, tuple)) else [value]
    if solve is not None:
        items += list(sp.Matrix(solve.matrix)) + list(solve.rhs)
    return items


def _replace(e, mapping, memo):
    """``e.xreplace(mapping)``, each shared subexpression rebuilt once (``memo``).

    SymPy's xreplace walks an expression as a tree; the equations of a chain are a DAG whose
    subtrees are shared many times over (the 8-link chain's: about 1,200 visits per distinct node),
    so the walk over the distinct nodes is what makes emitting a long chain affordable.
    """
    try:
        return memo[e]
    except KeyError:
        pass
    if e in mapping:
        r = mapping[e]
    elif not e.args:
        r = e
    else:
        args = tuple(_replace(a, mapping, memo) for a in e.args)
        r = e.func(*args) if any(a is not b for a, b in zip(args, e.args, strict=True)) else e
    memo[e] = r
    return r


def _nodes(exprs):
    """The distinct subexpressions of ``exprs`` (each visited once, unlike preorder_traversal)."""
    seen, stack = set(), list(exprs)
    while stack:
        e = stack.pop()
        if e not in seen:
            seen.add(e)
            stack.extend(e.args)
    return seen


class _Core:
    """What a function computes, independent of the language it is printed in: the elements
    replaced by positional internal symbols (``x0``, ``p3``, ``a1``), one ``sympy.cse`` and the
    split of the common subexpressions at the solve. Kept for the last few programs
    (:data:`_CORES`), so that the Python and the C of one right-hand side share one cse."""

    def __init__(self, outputs, signature, solve, transform):
        given_exprs = [sp.sympify(v) for v in _flat_inputs(outputs, solve)]
        given = {e for e in _nodes(given_exprs) if e.is_Symbol}
        self.cse_cls = cse_cls = sp.Dummy if any(re.fullmatch(r"s\d+", g.name) for g in given) \
            else sp.Symbol

        def internal(name, **assumptions):
            sym = sp.Symbol(name, **assumptions)
            return sp.Dummy(name, **assumptions) if sym in given else sym
        mapping = {}
        self.code = {}   # argument name -> [(index, internal symbol, element)]
        for a in signature.arguments:
            entries = []
            for k, e in enumerate(a.elements):
                e = sp.sympify(e)
                if e in mapping:
                    raise EmitError(f"{_element_name(e)} is given twice in the signature "
                                    f"(again in {a.name}); each element has one place.")
                # internally positional (x0, p3): SymPy orders terms by name, so the arithmetic
                # and its rounding do not depend on what the model calls its symbols
                d = internal(a.name if a.is_scalar else f"{a.name}{k}", real=True)
                mapping[e] = d
                entries.append((k, d, e))
            self.code[a.name] = entries
        self.solve = None
        self.unknowns = []   # [(element, internal symbol)]
        self.definite = True
        flat, self.layout = [], []
        if solve is not None:
            n = len(solve.unknowns)
            Mx = sp.Matrix(solve.matrix)
            if Mx.shape != (n, n) or len(solve.rhs) != n:
                raise EmitError(f"the solve has {n} unknowns, a {Mx.shape[0]}x{Mx.shape[1]} "
                                f"matrix and {len(solve.rhs)} right-hand sides; they must agree.")
            for k, u in enumerate(solve.unknowns):
                u = sp.sympify(u)
                d = internal(f"a{k}", real=True)
                mapping[u] = d
                self.unknowns.append((u, d))
            self.solve = [d for _, d in self.unknowns]
            self.definite = bool(getattr(solve, "definite", True))
            for i in range(n):
                for j in range(i, n):
                    flat.append(Mx[i, j])
            flat += [sp.sympify(v) for v in solve.rhs]
        self.n_solve_entries = len(flat)
        for name, value in outputs.items():
            shape, entries = _shape(value)
            self.layout.append((name, shape, len(entries)))
            flat += entries
        codes = set(mapping.values())
        memo = {}
        subbed = []
        for e0 in flat:
            e = _replace(sp.sympify(e0), mapping, memo)
            if transform is not None:
                e = transform(e)
            subbed.append(e)
        stray_nodes = {e for e in _nodes(subbed) if (e.is_Symbol and e not in codes) or
                       isinstance(e, (AppliedUndef, sp.Derivative))}
        for e in subbed if stray_nodes else ():   # the exact test, only to name what is wrong
            if (e.free_symbols - codes) or e.atoms(AppliedUndef) or e.has(sp.Derivative):
                stray = e.free_symbols - codes | e.atoms(AppliedUndef) | e.atoms(sp.Derivative)
                # name them as they were given (theta(t), not the dummy time inside)
                undo = {d: k for k, d in mapping.items()}
                what = sorted({_element_name(s.xreplace(undo)) for s in stray}) or ["derivatives"]
                raise EmitError(what, f"the expressions contain {', '.join(what)}, which no argument of "
                                f"{signature.name}({', '.join(a.name for a in signature.arguments)})"
                                " provides; add them to an argument of the signature.")
        self.generated = []

        def gen():
            k = 0
            while True:
                d = cse_cls(f"s{k}")
                self.generated.append(d)
                yield d
                k += 1
        reps, reduced = sp.cse(subbed, symbols=gen(), order="none")
        late = set(self.solve or ())
        early_reps, late_reps = [], []
        for s_, e in reps:
            if e.free_symbols & late:
                late.add(s_)
                late_reps.append((s_, e))
            else:
                early_reps.append((s_, e))
        if any(e.free_symbols & late for e in reduced[:self.n_solve_entries]):
            raise EmitError("the matrix or right-hand side of the solve contains its own unknowns.")
        self.early, self.late, self.reps = early_reps, late_reps, reps
        self.reduced = reduced
        self.used = set().union(*(e.free_symbols for _, e in reps), *(e.free_symbols for e in reduced))
        self._operations = None

    def operations(self):
        """``count_ops`` of the generated arithmetic (counted once, when first asked for)."""
        if self._operations is None:
            self._operations = int(sum(sp.count_ops(e) for _, e in self.reps) +
                                   sum(sp.count_ops(e) for e in self.reduced))
        return self._operations

    @staticmethod
    def key(outputs, signature, solve, transform):
        """What the core depends on (the function's name only enters error messages)."""
        outs = []
        for name, value in outputs.items():
            shape, entries = _shape(value)
            outs.append((name, shape, tuple(entries)))
        sol = None
        if solve is not None:
            Mx = sp.Matrix(solve.matrix)
            sol = (tuple(map(sp.sympify, solve.unknowns)), Mx.shape, tuple(Mx),
                   tuple(map(sp.sympify, solve.rhs)), bool(getattr(solve, "definite", True)))
        return (signature.arguments, tuple(outs), sol, transform)


#: The last few cores (:class:`_Core`), by :meth:`_Core.key`.
_CORES: dict = {}
_CORES_KEPT = 8


def _core(outputs, signature, solve, transform):
    try:
        key = _Core.key(outputs, signature, solve, transform)
        hash(key)
    except (TypeError, sp.SympifyError):   # unhashable or not SymPy: no reuse, the core says why
        return _Core(outputs, signature, solve, transform)
    core = _CORES.pop(key, None)
    if core is None:
        core = _Core(outputs, signature, solve, transform)
    _CORES[key] = core                      # most recent last
    while len(_CORES) > _CORES_KEPT:
        _CORES.pop(next(iter(_CORES)))
    return core


class _Program:
    """A core (:class:`_Core`) named for one language: identifiers and the printer."""

    def __init__(self, outputs, signature, language, solve, transform=None):
        if language not in LANGUAGES:
            raise EmitError(f"unknown language {language!r}; choose one of {', '.join(LANGUAGES)}.")
        if not isinstance(signature, Signature):
            raise EmitError("signature must be a course_lib.codegen.Signature(name, arguments).")
        if not outputs:
            raise EmitError("give at least one named output to generate code for.")
        self.language = language
        self.namer = namer = _Namer(language)
        namer.reserve(self._fname(signature.name))
        self.sig = signature
        for a in signature.arguments:
            if not re.fullmatch(r"[A-Za-z]\w*", a.name, flags=re.ASCII) or \
                    a.name in _RESERVED[language]:
                raise EmitError(f"{a.name!r} cannot name an argument in {language}; use a plain "
                                "identifier that is not a keyword.")
            namer.reserve(a.name)
        # Python returns the outputs (by position or as dict keys): their names are not code
        self.out_names = {name: name if language == "python" else namer.fresh(name)
                          for name in outputs}
        core = _core(outputs, signature, solve, transform)
        self.idents, self.print_names = {}, {}
        self.code = {}   # argument name -> [(index, internal symbol)]
        for a in signature.arguments:
            entries = []
            for k, d, e in core.code[a.name]:
                ident = a.name if a.is_scalar else namer.fresh(_element_name(e))
                self.print_names[d] = ident
                self.idents[e] = ident
                entries.append((k, d))
            self.code[a.name] = entries
        for u, d in core.unknowns:
            ident = namer.fresh(_element_name(u))
            self.print_names[d] = ident
            self.idents[u] = ident
        for k, d in enumerate(core.generated):
            self.print_names[d] = namer.fresh(f"s{k}")
        self.solve, self.definite = core.solve, core.definite
        self.n_solve_entries, self.layout = core.n_solve_entries, core.layout
        self.early, self.late, self.reduced, self.used = core.early, core.late, core.reduced, \
            core.used
        self.operations = core.operations
        self.pr = _PRINTERS[language](self.print_names).doprint

    def ident(self, d):
        return self.print_names[d]

    def _fname(self, name):
        pattern = r"[A-Za-z]\w*" if self.language == "octave" else r"[A-Za-z_]\w*"
        if not re.fullmatch(pattern, name, flags=re.ASCII) or \
                name in _RESERVED[self.language]:
            raise EmitError(f"{name!r} cannot name a function in {self.language}; use a plain "
                            "identifier that is not a keyword.")
        return name

    def outputs(self):
        """[(name, shape, reduced entries)] in order."""
        k = self.n_solve_entries
        out = []
        for name, shape, size in self.layout:
            out.append((name, shape, self.reduced[k:k + size]))
            k += size
        return out

    def solve_entries(self):
        n = len(self.solve)
        M, k = {}, 0
        for i in range(n):
            for j in range(i, n):
                M[i, j] = self.reduced[k]
                k += 1
        return M, self.reduced[k:k + n]

    def time_ident(self):
        for a in self.sig.arguments:
            if a.is_scalar:
                return a.name
        return "0.0"


# --- Python ---------------------------------------------------------------------------------
def _py_ldl(prog, M, F, unknowns, t, definite=True):
    n, fresh, pr = len(unknowns), prog.namer.fresh, prog.pr
    Mn = {(i, j): fresh(f"M_{i}_{j}") for i in range(n) for j in range(i, n)}
    Fn = [fresh(f"F_{i}") for i in range(n)]
    lines = [f"    {Mn[k]} = {pr(e)}" for k, e in M.items()]
    lines += [f"    {Fn[i]} = {pr(e)}" for i, e in enumerate(F)]
    D = [fresh(f"D_{j}") for j in range(n)]
    L = {(i, j): fresh(f"L_{i}_{j}") for i in range(n) for j in range(i)}
    y = [fresh(f"y_{i}") for i in range(n)]
    a = [prog.ident(u) for u in unknowns]
    for j in range(n):
        d = Mn[j, j] + "".join(f" - {L[j, k]}*{L[j, k]}*{D[k]}" for k in range(j))
        lines.append(f"    {D[j]} = {d}")
        if definite:
            lines.append(f"    if not {D[j]} > 0.0: _singular({t}, {j}, {D[j]})")
        else:
            # against the terms it is formed from and the pivots before it (a row of J that
            # vanishes as a whole is singular too, though every term of it is small)
            size = f"abs({Mn[j, j]})" + "".join(f" + (1.0 + {L[j, k]}*{L[j, k]})*abs({D[k]})"
                                                for k in range(j))
            lines.append(f"    if not abs({D[j]}) > 1e-12*({size}): _singular({t}, {j}, {D[j]})")
        for i in range(j + 1, n):
            s = Mn[j, i] + "".join(f" - {L[i, k]}*{L[j, k]}*{D[k]}" for k in range(j))
            lines.append(f"    {L[i, j]} = ({s})/{D[j]}")
    for i in range(n):
        lines.append(f"    {y[i]} = {Fn[i]}" + "".join(f" - {L[i, k]}*{y[k]}" for k in range(i)))
    for i in reversed(range(n)):
        lines.append(f"    {a[i]} = {y[i]}/{D[i]}" +
                     "".join(f" - {L[k, i]}*{a[k]}" for k in range(i + 1, n)))
    return lines


def _py_solve(prog, unroll):
    M, F = prog.solve_entries()
    n, t = len(prog.solve), prog.time_ident()
    if n <= unroll:
        return _py_ldl(prog, M, F, prog.solve, t, prog.definite)
    pr = prog.pr
    rows = ", ".join("[" + ", ".join(pr(M[min(i, j), max(i, j)]) for j in range(n)) + "]"
                     for i in range(n))
    names = ", ".join(prog.ident(u) for u in prog.solve) + ("," if n == 1 else "")
    return [f"    {names} = _solve(_array([{rows}]), _array([{', '.join(pr(e) for e in F)}]))"
            ".tolist()"]


def _py_value(shape, entries, pr, as_float):
    if shape == ():
        return f"float({pr(entries[0])})" if as_float else pr(entries[0])
    if len(shape) == 1:
        return f"_array([{', '.join(pr(e) for e in entries)}])"
    r, c = shape
    rows = ", ".join("[" + ", ".join(pr(entries[i * c + j]) for j in range(c)) + "]"
                     for i in range(r))
    return f"_array([{rows}])"


def _python(prog, returns, unroll):
    pr = prog.pr
    args = prog.sig.arguments
    lines = [f"def {prog.sig.name}({', '.join(a.name for a in args)}):"]
    for a in args:
        entries = prog.code[a.name]
        if a.is_scalar or not entries:
            continue
        names = ", ".join(prog.ident(d) for _, d in entries) + ("," if len(entries) == 1 else "")
        if a.optional:
            zeros = ", ".join("0.0" for _ in entries) + ("," if len(entries) == 1 else "")
            lines.append(f"    {names} = _tolist({a.name}) if {a.name} is not None else ({zeros})")
        else:
            lines.append(f"    {names} = _tolist({a.name})")
    lines += [f"    {prog.ident(s)} = {pr(e)}" for s, e in prog.early]
    if prog.solve is not None:
        lines += _py_solve(prog, unroll)
    lines += [f"    {prog.ident(s)} = {pr(e)}" for s, e in prog.late]
    outs = prog.outputs()
    if returns == "dict":
        body = ", ".join(f"{name!r}: {_py_value(shape, ent, pr, True)}" for name, shape, ent in outs)
        lines.append(f"    return {{{body}}}")
    else:
        vals = [_py_value(shape, ent, pr, True) for _, shape, ent in outs]
        lines.append(f"    return {', '.join(vals)}")
    return "\n".join(lines)


# --- C --------------------------------------------------------------------------------------
def _c_system(prog):
    """Declarations and entries of the solve's matrix (lower triangle, row-major) and rhs."""
    M, F = prog.solve_entries()
    n, fresh, pr = len(prog.solve), prog.namer.fresh, prog.pr
    names = (fresh("Ms"), fresh("bs"), fresh("i"), fresh("j"), fresh("k"), fresh("acc"))
    A, b, i_, j_, k_ = names[:5]
    lines = [f"    double {A}[{n * n}], {b}[{n}];", f"    int {i_}, {j_}, {k_};"]
    lines += [f"    {A}[{j * n + i}] = {pr(e)};" for (i, j), e in M.items()]
    lines += [f"    {b}[{i}] = {pr(e)};" for i, e in enumerate(F)]
    return n, names, lines


def _c_ldl(prog):
    """LDL^T without pivoting of a symmetric quasi-definite matrix (``Solve(definite=False)``),
    with the pivot test of the Python code; returns -1 on a vanishing pivot."""
    n, (A, b, i_, j_, k_, s_), lines = _c_system(prog)
    D, sc = prog.namer.fresh("Ds"), prog.namer.fresh("scale")
    lines.append(f"    double {D}[{n}];")
    lines += [
        f"    for ({j_} = 0; {j_} < {n}; ++{j_}) {{",
        f"        double {s_} = {A}[{j_} * {n} + {j_}], {sc} = fabs({s_});",
        f"        for ({k_} = 0; {k_} < {j_}; ++{k_}) {{",
        f"            const double l_ = {A}[{j_} * {n} + {k_}];",
        f"            {s_} -= l_ * l_ * {D}[{k_}];",
        f"            {sc} += (1.0 + l_ * l_) * fabs({D}[{k_}]);",
        "        }",
        f"        if (!(fabs({s_}) > 1e-12 * {sc})) return -1;",
        f"        {D}[{j_}] = {s_};",
        f"        for ({i_} = {j_} + 1; {i_} < {n}; ++{i_}) {{",
        f"            {s_} = {A}[{i_} * {n} + {j_}];",
        f"            for ({k_} = 0; {k_} < {j_}; ++{k_}) {s_} -= {A}[{i_} * {n} + {k_}] * {A}[{j_} * {n} + {k_}] * {D}[{k_}];",
        f"            {A}[{i_} * {n} + {j_}] = {s_} / {D}[{j_}];",
        "        }",
        "    }",
        f"    for ({i_} = 0; {i_} < {n}; ++{i_}) {{",
        f"        double {s_} = {b}[{i_}];",
        f"        for ({k_} = 0; {k_} < {i_}; ++{k_}) {s_} -= {A}[{i_} * {n} + {k_}] * {b}[{k_}];",
        f"        {b}[{i_}] = {s_};",
        "    }",
        f"    for ({i_} = {n} - 1; {i_} >= 0; --{i_}) {{",
        f"        double {s_} = {b}[{i_}] / {D}[{i_}];",
        f"        for ({k_} = {i_} + 1; {k_} < {n}; ++{k_}) {s_} -= {A}[{k_} * {n} + {i_}] * {b}[{k_}];",
        f"        {b}[{i_}] = {s_};",
        "    }",
    ]
    lines += [f"    const double {prog.ident(u)} = {b}[{i}];" for i, u in enumerate(prog.solve)]
    return lines


def _c_solve(prog):
    if not prog.definite:
        return _c_ldl(prog)
    # lower triangle of the symmetric matrix, Cholesky A = L L^T in place
    n, (A, b, i_, j_, k_, s_), lines = _c_system(prog)
    lines += [
        f"    for ({j_} = 0; {j_} < {n}; ++{j_}) {{",
        f"        double {s_} = {A}[{j_} * {n} + {j_}];",
        f"        for ({k_} = 0; {k_} < {j_}; ++{k_}) {s_} -= {A}[{j_} * {n} + {k_}] * {A}[{j_} * {n} + {k_}];",
        f"        if (!({s_} > 0.0)) return -1;",
        f"        {A}[{j_} * {n} + {j_}] = sqrt({s_});",
        f"        for ({i_} = {j_} + 1; {i_} < {n}; ++{i_}) {{",
        f"            {s_} = {A}[{i_} * {n} + {j_}];",
        f"            for ({k_} = 0; {k_} < {j_}; ++{k_}) {s_} -= {A}[{i_} * {n} + {k_}] * {A}[{j_} * {n} + {k_}];",
        f"            {A}[{i_} * {n} + {j_}] = {s_} / {A}[{j_} * {n} + {j_}];",
        "        }",
        "    }",
        f"    for ({i_} = 0; {i_} < {n}; ++{i_}) {{",
        f"        double {s_} = {b}[{i_}];",
        f"        for ({k_} = 0; {k_} < {i_}; ++{k_}) {s_} -= {A}[{i_} * {n} + {k_}] * {b}[{k_}];",
        f"        {b}[{i_}] = {s_} / {A}[{i_} * {n} + {i_}];",
        "    }",
        f"    for ({i_} = {n} - 1; {i_} >= 0; --{i_}) {{",
        f"        double {s_} = {b}[{i_}];",
        f"        for ({k_} = {i_} + 1; {k_} < {n}; ++{k_}) {s_} -= {A}[{k_} * {n} + {i_}] * {b}[{k_}];",
        f"        {b}[{i_}] = {s_} / {A}[{i_} * {n} + {i_}];",
        "    }",
    ]
    lines += [f"    const double {prog.ident(u)} = {b}[{i}];" for i, u in enumerate(prog.solve)]
    return lines


def _c(prog, static):
    pr = prog.pr
    args = []
    for a in prog.sig.arguments:
        args.append(f"double {a.name}" if a.is_scalar else f"const double *{a.name}")
    outs = prog.outputs()
    args += [f"double *{prog.out_names[name]}" for name, _, _ in outs]
    kind = "int" if prog.solve is not None else "void"
    decl = f"{'static ' if static else ''}{kind} {prog.sig.name}({', '.join(args)})"
    lines = [decl + " {"]
    for a in prog.sig.arguments:
        entries = prog.code[a.name]
        used = [(k, d) for k, d in entries if d in prog.used]
        if not used:
            lines.append(f"    (void){a.name};")
        if not a.is_scalar:
            lines += [f"    const double {prog.ident(d)} = {a.name}[{k}];" for k, d in used]
    lines += [f"    const double {prog.ident(s)} = {pr(e)};" for s, e in prog.early]
    if prog.solve is not None:
        lines += _c_solve(prog)
    lines += [f"    const double {prog.ident(s)} = {pr(e)};" for s, e in prog.late]
    for name, _, entries in outs:
        target = prog.out_names[name]
        lines += [f"    {target}[{k}] = {pr(e)};" for k, e in enumerate(entries)]
    if prog.solve is not None:
        lines.append("    return 0;")
    lines.append("}")
    return "\n".join(lines), decl + ";"


# --- Octave ---------------------------------------------------------------------------------
def _octave(prog):
    pr = prog.pr
    outs = prog.outputs()
    names = [prog.out_names[name] for name, _, _ in outs]
    ret = names[0] if len(names) == 1 else f"[{', '.join(names)}]"
    first = f"function {ret} = {prog.sig.name}({', '.join(a.name for a in prog.sig.arguments)})"
    lines = [first]
    for a in prog.sig.arguments:
        if not a.is_scalar:
            lines += [f"  {prog.ident(d)} = {a.name}({k + 1});" for k, d in prog.code[a.name]
                      if d in prog.used]
    lines += [f"  {prog.ident(s)} = {pr(e)};" for s, e in prog.early]
    if prog.solve is not None:
        M, F = prog.solve_entries()
        n, fresh = len(prog.solve), prog.namer.fresh
        A, b, sol = fresh("Ms"), fresh("bs"), fresh("sol")
        lines.append(f"  {A} = zeros({n}, {n});")
        for (i, j), e in M.items():
            lines.append(f"  {A}({i + 1}, {j + 1}) = {pr(e)};")
            if i != j:
                lines.append(f"  {A}({j + 1}, {i + 1}) = {A}({i + 1}, {j + 1});")
        lines.append(f"  {b} = [{'; '.join(pr(e) for e in F)}];")
        lines.append(f"  {sol} = {A} \\ {b};")
        lines += [f"  {prog.ident(u)} = {sol}({i + 1});" for i, u in enumerate(prog.solve)]
    lines += [f"  {prog.ident(s)} = {pr(e)};" for s, e in prog.late]
    for (_, shape, entries), target in zip(outs, names, strict=True):
        if shape == ():
            lines.append(f"  {target} = {pr(entries[0])};")
            continue
        r, c = (shape[0], 1) if len(shape) == 1 else shape
        lines.append(f"  {target} = zeros({r}, {c});")
        lines += [f"  {target}({k // c + 1}, {k % c + 1}) = {pr(e)};" for k, e in enumerate(entries)]
    lines.append("end")
    return "\n".join(lines), first


def emit(outputs, signature, language="python", *, solve=None, returns="values", unroll=6,
         static=False, transform=None) -> Emitted:
    """Source code of one function computing named outputs from the arguments of ``signature``.

    Parameters
    ----------
    outputs : dict of str to expression, list of expressions or Matrix
        What the function computes, by name. A scalar expression, a list (a vector) or a Matrix
        (row-major in C; an array of its shape in Python and Octave).
    signature : Signature
        The function's name and arguments (:func:`scalar`, :func:`vector`).
    language : {"python", "c", "octave"}
    solve : Solve, optional
        A symmetric positive definite linear system solved before the outputs, which may contain
        its unknowns.
    returns : {"values", "dict"}
        Python only: return the outputs in order (one value, or a tuple), or a dict by name with
        every (scalar) output a float.
    unroll : int
        Python only: the solve is unrolled (LDL^T) up to this many unknowns, else NumPy's.
    static : bool
        C only: declare the function ``static``.
    transform : callable, optional
        Applied to every expression once the elements are replaced by the internal positional
        symbols (e.g. ``sympy.simplify.fu.TR10i``), before the common subexpressions.

    Returns
    -------
    Emitted
        ``source``, ``declaration``, ``identifiers`` (element -> name in code), ``operations``.

    In C the arguments are ``double t`` for scalars and ``const double *x`` for vectors, followed
    by one ``double *name`` per output; with a solve the function returns ``int`` (0, or -1 when
    the matrix is not positive definite). In Python a scalar output is a float, a vector a 1-D
    array, a Matrix a 2-D array; a failed solve raises :class:`SingularMassMatrixError`.

    Examples
    --------
    A pendulum's acceleration, with the model's own names (one of them a C math function):

    >>> import sympy as sp
    >>> from course_lib.codegen.emit import emit, Signature, scalar, vector, Solve
    >>> theta, omega, gamma, acc = sp.symbols("theta omega gamma theta_ddot")
    >>> sig = Signature("rhs", (scalar("t"), vector("x", [theta, omega]), vector("p", [gamma])))
    >>> e = emit({"xdot": [omega, acc]}, sig, "c", solve=Solve((acc,), sp.Matrix([[1]]),
    ...                                                     (-gamma * sp.sin(theta),)))
    >>> print(e.declaration)
    int rhs(double t, const double *x, const double *p, double *xdot);
    >>> "const double gamma_ = p[0];" in e.source
    True
    >>> f = emit({"xdot": [omega, acc]}, sig, "python",
    ...          solve=Solve((acc,), sp.Matrix([[1]]), (-gamma * sp.sin(theta),))).function()
    >>> f(0.0, [sp.pi.evalf() / 2, 0.0], [9.81]).tolist()
    [0.0, -9.81]
    """
    if returns not in ("values", "dict"):
        raise EmitError(f"returns must be 'values' or 'dict', not {returns!r}.")
    prog = _Program(outputs, signature, language, solve, transform)
    if language == "python":
        source = _python(prog, returns, unroll)
        decl = source.splitlines()[0]
    elif language == "c":
        source, decl = _c(prog, static)
    else:
        source, decl = _octave(prog)
    idents = {e: name for e, name in prog.idents.items()}
    return Emitted(language, signature.name, source + "\n", decl, idents, prog.operations,
                   returns_status=language == "c" and solve is not None)
