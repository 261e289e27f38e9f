"""Numeric code from the equations of motion: fast Python functions, C and MATLAB/Octave source.

:func:`numeric` turns an :class:`~course_lib.eom.EOM` (or a catalogue
:class:`~course_lib.models.Model`) into a :class:`NumericModel` whose right-hand side
``rhs(t, x, r, p)`` is what ``scipy.integrate.solve_ivp`` calls thousands of times. ``x = [q, u]``
is the state, ``r`` the input vector (the design's ``f(t, x, u, p)``: the third argument holds the
actuator inputs; we call it ``r``, as SymPy mechanics does, so that it is not confused with the
speeds ``u``), ``p`` the parameter vector in the model's canonical order.

Why the right-hand side is emitted as source text rather than taken from ``sympy.lambdify``:
a lambdified matrix builds new NumPy arrays at every call and the solve goes through
``numpy.linalg.solve``, a fixed cost of ~10-20 microseconds per call that dwarfs the arithmetic of a
small mechanism. Here the expressions are still printed by SymPy's own printers after common
subexpression elimination (``sympy.cse``), but they are wrapped in a scalar function that
unpacks the state once and solves ``M u' = forcing`` with a fully unrolled LDL^T factorisation
(``M`` is symmetric positive definite; no symbolic inversion). Above :data:`UNROLL_MAX` speeds the
factorisation is left to NumPy. For up to :data:`TRIG_MERGE_MAX` speeds, products of sines and
cosines are first merged into functions of sums (``sin a cos b + cos a sin b -> sin(a + b)``,
SymPy's ``fu.TR10i``): it saves trigonometric calls and costs too much for longer chains.
C and MATLAB/Octave export use ``sympy.printing`` (``ccode``,
``octave_code``) with the same cse; the C solve is a short Cholesky loop.

What this module does not do: integration (:mod:`course_lib.simulate`) or symbolic work on the
equations (:mod:`course_lib.eom`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.octave import OctaveCodePrinter
from sympy.printing.pycode import PythonCodePrinter
from sympy.simplify.fu import TR10i

from .eom import EOM
from .symbols import t as _t, to_plain

__all__ = ["numeric", "NumericModel", "SingularMassMatrixError", "c_source", "octave_source",
           "UNROLL_MAX"]

UNROLL_MAX = 6
TRIG_MERGE_MAX = 3


class SingularMassMatrixError(np.linalg.LinAlgError):
    """The mass matrix is not positive definite at the state reached."""


def _as_eom(system):
    from .models.base import Model
    if isinstance(system, Model):
        return system, system.eom
    if isinstance(system, EOM):
        return None, system
    raise TypeError(f"expected a course_lib Model or EOM, got {type(system).__name__}; build one "
                    "with a function of course_lib.models or with course_lib.lagrange(...).")


@dataclass
class _Layout:
    """Plain symbols standing for the state, inputs, parameters and accelerations."""

    eom: EOM
    parameters: tuple
    n: int = 0
    nq: int = 0
    x: list = field(default_factory=list)
    r: list = field(default_factory=list)
    p: list = field(default_factory=list)
    udot: list = field(default_factory=list)
    mapping: dict = field(default_factory=dict)

    def __post_init__(self):
        e = self.eom
        self.n, self.nq = e.n, len(e.q)
        self.x = list(sp.symbols(f"x0:{self.nq + self.n}", real=True))
        self.r = list(sp.symbols(f"r0:{len(e.inputs)}", real=True)) if len(e.inputs) else []
        self.p = list(sp.symbols(f"p0:{len(self.parameters)}", real=True)) if self.parameters else []
        self.udot = list(sp.symbols(f"a0:{self.n}", real=True))
        m = {}
        # xreplace matches top-down, so u' and u (possibly derivatives of q) go before q
        for ud, a in zip(e.udot, self.udot):
            m[ud] = a
        for ui, xi in zip(e.u, self.x[self.nq:]):
            m[ui] = xi
        for qi, xi in zip(e.q, self.x[:self.nq]):
            m[qi] = xi
        for ri, s in zip(e.inputs, self.r):
            m[ri] = s
        for pi, s in zip(self.parameters, self.p):
            m[pi] = s
        m[_t] = sp.Symbol("t", real=True)
        self.mapping = m

    def sub(self, expr):
        expr = sp.sympify(expr).xreplace(self.mapping)
        if self.n <= TRIG_MERGE_MAX:
            expr = TR10i(expr)
        left = {s for s in expr.free_symbols if s not in set(self.mapping.values())}
        fun = {f for f in expr.atoms(sp.Function) if isinstance(f, sp.core.function.AppliedUndef)}
        if left or fun or expr.has(sp.Derivative):
            what = sorted(str(to_plain(s)) for s in (left | fun))
            raise ValueError(f"the equations contain {', '.join(what) or 'derivatives'} which are "
                             "neither coordinates, speeds, inputs nor parameters; add them to the "
                             "model's parameters or inputs.")
        return expr


class _PyPrinter(PythonCodePrinter):
    def __init__(self):
        super().__init__({"fully_qualified_modules": False, "standard": "python3"})

    def _print_Symbol(self, expr):
        return expr.name

    def _print_Pow(self, expr, rational=False):
        # x*x is about twice as fast as x**2 on Python floats
        if expr.exp == 2 and expr.base.is_Symbol:
            return f"{expr.base.name}*{expr.base.name}"
        return super()._print_Pow(expr, rational=rational)


_PY = _PyPrinter()


def _py_block(assignments, indent="    "):
    return [f"{indent}{name} = {_PY.doprint(expr)}" for name, expr in assignments]


def _cse(named_exprs):
    names = [n for n, _ in named_exprs]
    exprs = [e for _, e in named_exprs]
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("s"), order="none")
    return reps, list(zip(names, reduced))


def _unpack(lay, with_r=True):
    lines = []
    xs = ", ".join(s.name for s in lay.x)
    lines.append(f"    {xs}{',' if len(lay.x) == 1 else ''} = _tolist(x)")
    if lay.p:
        ps = ", ".join(s.name for s in lay.p)
        lines.append(f"    {ps}{',' if len(lay.p) == 1 else ''} = _tolist(p)")
    if lay.r and with_r:
        rs = ", ".join(s.name for s in lay.r)
        zeros = ", ".join("0.0" for _ in lay.r)
        lines.append(f"    {rs}{',' if len(lay.r) == 1 else ''} = "
                     f"_tolist(r) if r is not None else ({zeros},)")
    return lines


def _ldl_lines(n):
    """Unrolled LDL^T solve of M a = F with M given as M_i_j (i <= j) and F_i."""
    L = lambda i, j: f"L_{i}_{j}"
    lines = []
    for j in range(n):
        d = f"M_{j}_{j}" + "".join(f" - {L(j, k)}*{L(j, k)}*D_{k}" for k in range(j))
        lines.append(f"    D_{j} = {d}")
        lines.append(f"    if not D_{j} > 0.0: _singular(t, {j}, D_{j})")
        for i in range(j + 1, n):
            s = f"M_{j}_{i}" + "".join(f" - {L(i, k)}*{L(j, k)}*D_{k}" for k in range(j))
            lines.append(f"    {L(i, j)} = ({s})/D_{j}")
    for i in range(n):
        y = f"F_{i}" + "".join(f" - {L(i, k)}*y_{k}" for k in range(i))
        lines.append(f"    y_{i} = {y}")
    for i in reversed(range(n)):
        a = f"y_{i}/D_{i}" + "".join(f" - {L(k, i)}*a_{k}" for k in range(i + 1, n))
        lines.append(f"    a_{i} = {a}")
    return lines


def _singular(t, j, d):
    raise SingularMassMatrixError(
        f"the mass matrix is not positive definite at t = {t:.6g} (pivot {j} of its LDL^T "
        f"factorisation is {d:.3g}): check the parameters (a mass or inertia of zero?) and whether "
        "the state is at a singular configuration.")


def _tolist(v):
    return v.tolist() if isinstance(v, np.ndarray) else list(v)


class NumericModel:
    """Compiled numeric functions of one set of equations of motion.

    Attributes
    ----------
    n : int
        Number of speeds; the state has ``len(q) + n`` entries.
    parameter_names, input_names, output_names : list of str
    source : str
        The generated Python source (readable, for the curious student).

    Methods (all plain floats in, NumPy out)
    ----------------------------------------
    rhs(t, x, r, p) -> ndarray (nq + n,)
        ``[q', u']``.
    mass_matrix(x, p) -> ndarray (n, n)
    forcing(t, x, r, p) -> ndarray (n,)
    energy(x, p) -> (T, V)
    outputs(t, x, r, p) -> dict of str to float
        The model's declared outputs (accelerations solved first when they need them).

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> f = cl.codegen.numeric(cl.single_pendulum())
    >>> p = f.params()
    >>> bool(np.all(f.rhs(0.0, np.array([0.0, 0.0]), None, p) == 0))   # hanging at rest
    True
    >>> xdot = f.rhs(0.0, np.array([np.pi / 2, 0.0]), None, p)
    >>> bool(np.isclose(xdot[1], -0.5 * 9.81 * 0.18 / (0.0075 + 0.5 * 0.18**2)))
    True
    """

    def __init__(self, eom: EOM, *, model=None, parameters=None, name="model"):
        self.eom = eom
        self.model = model
        params = tuple(parameters if parameters is not None else
                       ([p.symbol for p in model.parameters] if model is not None else eom.parameters))
        missing = eom.free_symbols - set(params)
        if missing:
            raise ValueError(f"symbols {sorted(map(str, missing))} appear in the equations but are "
                             "not parameters; pass parameters=[...] listing every constant.")
        self._params = params
        self.parameter_names = [p.name for p in params]
        self.input_names = [str(to_plain(r)) for r in eom.inputs]
        self.n = eom.n
        self.nq = len(eom.q)
        lay = _Layout(eom, params)
        self._layout = lay
        ns = {"_tolist": _tolist, "_singular": _singular, "np": np, "_array": np.array,
              "_solve": np.linalg.solve, "_SingularMassMatrixError": SingularMassMatrixError}
        ns.update({k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
        src = [self._rhs_source(lay), self._mass_source(lay), self._forcing_source(lay),
               self._energy_source(lay)]
        outputs = dict(model.outputs) if model is not None else {}
        self.output_names = list(outputs)
        src.append(self._outputs_source(lay, outputs))
        self.source = "\n\n".join(src) + "\n"
        exec(compile(self.source, f"<course_lib generated: {name}>", "exec"), ns)
        # the generated functions are the public methods: no wrapper on the hot path
        self.rhs, self.mass_matrix = ns["rhs"], ns["mass_matrix"]
        self.forcing, self.energy, self.outputs = ns["forcing"], ns["energy"], ns["outputs"]

    # --- source generation ------------------------------------------------------------------
    def _mf_assignments(self, lay):
        e = self.eom
        named = []
        for i in range(lay.n):
            for j in range(i, lay.n):
                named.append((f"M_{i}_{j}", lay.sub(e.mass_matrix[i, j])))
        named += [(f"F_{i}", lay.sub(e.forcing[i])) for i in range(lay.n)]
        named += [(f"qd_{i}", lay.sub(e.qdot[i])) for i in range(lay.nq)]
        return named

    def _rhs_source(self, lay):
        reps, red = _cse(self._mf_assignments(lay))
        lines = ["def rhs(t, x, r, p):"] + _unpack(lay) + _py_block(reps) + _py_block(red)
        n = lay.n
        if n <= UNROLL_MAX:
            lines += _ldl_lines(n)
            acc = [f"a_{i}" for i in range(n)]
        else:
            rows = ", ".join("[" + ", ".join(f"M_{min(i, j)}_{max(i, j)}" for j in range(n)) + "]"
                             for i in range(n))
            lines.append(f"    _a = _solve(_array([{rows}]), _array([{', '.join(f'F_{i}' for i in range(n))}]))")
            acc = [f"_a[{i}]" for i in range(n)]
        lines.append(f"    return _array([{', '.join([f'qd_{i}' for i in range(lay.nq)] + acc)}])")
        return "\n".join(lines)

    def _mass_source(self, lay):
        e = self.eom
        named = [(f"M_{i}_{j}", lay.sub(e.mass_matrix[i, j]))
                 for i in range(lay.n) for j in range(i, lay.n)]
        reps, red = _cse(named)
        rows = ", ".join("[" + ", ".join(f"M_{min(i, j)}_{max(i, j)}" for j in range(lay.n)) + "]"
                         for i in range(lay.n))
        lines = ["def mass_matrix(x, p):"] + _unpack(lay, with_r=False) + _py_block(reps) + _py_block(red)
        lines.append(f"    return _array([{rows}])")
        return "\n".join(lines)

    def _forcing_source(self, lay):
        named = [(f"F_{i}", lay.sub(self.eom.forcing[i])) for i in range(lay.n)]
        reps, red = _cse(named)
        lines = ["def forcing(t, x, r, p):"] + _unpack(lay) + _py_block(reps) + _py_block(red)
        lines.append(f"    return _array([{', '.join(f'F_{i}' for i in range(lay.n))}])")
        return "\n".join(lines)

    def _energy_source(self, lay):
        e = self.eom
        T = sp.S.Zero if e.kinetic_energy is None else lay.sub(e.kinetic_energy)
        V = sp.S.Zero if e.potential_energy is None else lay.sub(e.potential_energy)
        reps, red = _cse([("T", T), ("V", V)])
        lines = ["def energy(x, p):"] + _unpack(lay, with_r=False) + _py_block(reps) + _py_block(red)
        lines.append("    return float(T), float(V)")
        return "\n".join(lines)

    def _outputs_source(self, lay, outputs):
        lines = ["def outputs(t, x, r, p):"]
        if not outputs:
            return "\n".join(lines + ["    return {}"])
        named = [(f"y_{k}", lay.sub(expr)) for k, expr in enumerate(outputs.values())]
        needs_acc = any(e.has(*lay.udot) for _, e in named)
        lines += _unpack(lay)
        if needs_acc:
            nq = lay.nq
            lines.append("    _xd = rhs(t, x, r, p)")
            lines.append("    " + ", ".join(a.name for a in lay.udot) +
                         ("," if lay.n == 1 else "") + f" = _xd[{nq}:].tolist()")
        reps, red = _cse(named)
        lines += _py_block(reps) + _py_block(red)
        body = ", ".join(f"{name!r}: float(y_{k})" for k, name in enumerate(outputs))
        lines.append(f"    return {{{body}}}")
        return "\n".join(lines)

    # --- public calls (documented here, bound in __init__ to the generated functions) --------
    def rhs(self, t, x, r, p):  # pragma: no cover - replaced per instance
        """``[q', u']`` at time ``t``, state ``x``, inputs ``r`` (None: all zero), parameters ``p``."""

    def mass_matrix(self, x, p):  # pragma: no cover
        """``M(q)`` as an (n, n) array."""

    def forcing(self, t, x, r, p):  # pragma: no cover
        """The forcing vector (n,)."""

    def energy(self, x, p):  # pragma: no cover
        """Kinetic and potential energy ``(T, V)`` in J."""

    def outputs(self, t, x, r, p):  # pragma: no cover
        """The declared outputs by name."""

    def params(self, values=None, /, **overrides) -> np.ndarray:
        """Parameter vector from defaults and overrides (names), in canonical order."""
        if self.model is not None:
            return self.model.parameter_values(values, **overrides)
        merged = {**dict(values or {}), **overrides}
        unknown = set(map(str, merged)) - set(self.parameter_names)
        if unknown:
            raise KeyError(f"unknown parameters {sorted(unknown)}; the parameters are "
                           f"{self.parameter_names}.")
        missing = [n for n in self.parameter_names if n not in map(str, merged)]
        if missing:
            raise KeyError(f"these equations have no default parameter values: give {missing}.")
        merged = {str(k): float(v) for k, v in merged.items()}
        return np.array([merged[n] for n in self.parameter_names])

    def check_state(self, x, what="x"):
        """``x`` as a float array of the right length, or a clear error."""
        arr = np.asarray(x, dtype=float).ravel()
        if arr.size != self.nq + self.n:
            names = [str(to_plain(s)) for s in list(self.eom.q) + list(self.eom.u)]
            raise ValueError(f"{what} has {arr.size} entries; it must have {self.nq + self.n}: "
                             f"[{', '.join(names)}].")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} = {arr.tolist()} is not finite; give finite numbers.")
        return arr

    def __repr__(self):
        return (f"<NumericModel {self.eom.name or ''}: n = {self.n}, "
                f"parameters {self.parameter_names}, inputs {self.input_names}>")


def numeric(system, *, parameters=None) -> NumericModel:
    """Compile the numeric functions of a Model or EOM (cached on that object).

    Parameters
    ----------
    system : Model or EOM
    parameters : sequence of sympy.Symbol, optional
        Parameter order for ``p``; default the model's canonical order (not cached).

    Notes
    -----
    The generated code calls :mod:`math`, so a state far out of range raises ``ValueError``
    ("math domain error") or ``OverflowError`` instead of returning NaN;
    :func:`course_lib.simulate` turns both into a :class:`~course_lib.SimulationError`.
    """
    model, eom = _as_eom(system)
    owner = model if model is not None else eom
    if parameters is None and getattr(owner, "_numeric", None) is not None:
        return owner._numeric
    num = NumericModel(eom, model=model, parameters=parameters,
                       name=(model.name if model is not None else eom.name) or "model")
    if parameters is None:
        owner._numeric = num   # lives and dies with the model: no global cache to leak
    return num


# --- C and MATLAB/Octave export --------------------------------------------------------------
def _c_ident(name):
    out = "".join(ch if ch.isalnum() else "_" for ch in name).lower()
    out = "_".join(part for part in out.split("_") if part)
    return out if out and not out[0].isdigit() else f"model_{out}"


def _c_body(printer, lay, named, out, indexer):
    reps, red = _cse(named)
    lines = [f"    const double {s.name} = x[{i}];" for i, s in enumerate(lay.x)]
    lines += [f"    const double {s.name} = p[{i}];" for i, s in enumerate(lay.p)]
    lines += [f"    const double {s.name} = r[{i}];" for i, s in enumerate(lay.r)]
    lines += [f"    const double {s} = {printer.doprint(e)};" for s, e in reps]
    lines += [f"    {out}[{indexer(name)}] = {printer.doprint(e)};" for name, e in red]
    return lines


def c_source(system, *, name=None) -> str:
    """C99 source of ``mass_matrix``, ``forcing`` and ``rhs`` (needs only ``<math.h>``).

    Functions (prefix ``name_``, default from the model name)::

        void P_mass_matrix(const double *x, const double *p, double *M);    /* n*n, row-major */
        void P_forcing(double t, const double *x, const double *r, const double *p, double *F);
        int  P_rhs(double t, const double *x, const double *r, const double *p, double *xdot);

    ``P_rhs`` returns 0, or -1 when the mass matrix is not positive definite. State order
    ``x = [q, u]``; parameter order as :attr:`NumericModel.parameter_names`.
    """
    model, eom = _as_eom(system)
    params = tuple(p.symbol for p in model.parameters) if model is not None else eom.parameters
    lay = _Layout(eom, params)
    prefix = _c_ident(name or (model.name if model is not None else eom.name) or "model")
    pr = C99CodePrinter()
    n, nq = lay.n, lay.nq
    mnamed = [(f"{i}_{j}", lay.sub(eom.mass_matrix[i, j])) for i in range(n) for j in range(n)]
    fnamed = [(f"{i}", lay.sub(eom.forcing[i])) for i in range(n)]
    qnamed = [(f"{i}", lay.sub(eom.qdot[i])) for i in range(nq)]
    mi = lambda s: f"{int(s.split('_')[0]) * n + int(s.split('_')[1])}"
    header = [
        f"/* Generated by course_lib.codegen from: {model.name if model else eom.name} */",
        f"/* state x = [{', '.join(str(to_plain(s)) for s in list(eom.q) + list(eom.u))}] */",
        f"/* parameters p = [{', '.join(p.name for p in params)}] */",
        f"/* inputs r = [{', '.join(str(to_plain(s)) for s in eom.inputs)}] */",
        "#include <math.h>", "",
        f"#define {prefix.upper()}_NQ {nq}", f"#define {prefix.upper()}_NU {n}", "",
    ]
    unused = "    (void)t; (void)r;"
    body = header
    body += [f"void {prefix}_mass_matrix(const double *x, const double *p, double *M) {{"]
    body += [l for l in _c_body(pr, lay, mnamed, "M", mi) if "= r[" not in l] + ["}", ""]
    body += [f"void {prefix}_forcing(double t, const double *x, const double *r, const double *p, "
             "double *F) {", unused]
    body += _c_body(pr, lay, fnamed, "F", str) + ["}", ""]
    body += [f"static void {prefix}_qdot(double t, const double *x, const double *r, "
             "const double *p, double *qd) {", unused]
    body += _c_body(pr, lay, qnamed, "qd", str) + ["}", ""]
    body += [
        f"int {prefix}_rhs(double t, const double *x, const double *r, const double *p, "
        "double *xdot) {",
        f"    double M[{n * n}], F[{n}], a[{n}];",
        "    int i, j, k;",
        f"    {prefix}_mass_matrix(x, p, M);",
        f"    {prefix}_forcing(t, x, r, p, F);",
        f"    {prefix}_qdot(t, x, r, p, xdot);",
        "    /* Cholesky M = L L^T in place (lower triangle), then two triangular solves */",
        f"    for (j = 0; j < {n}; ++j) {{",
        f"        double d = M[j * {n} + j];",
        f"        for (k = 0; k < j; ++k) d -= M[j * {n} + k] * M[j * {n} + k];",
        "        if (!(d > 0.0)) return -1;",
        f"        M[j * {n} + j] = sqrt(d);",
        f"        for (i = j + 1; i < {n}; ++i) {{",
        f"            double s = M[i * {n} + j];",
        f"            for (k = 0; k < j; ++k) s -= M[i * {n} + k] * M[j * {n} + k];",
        f"            M[i * {n} + j] = s / M[j * {n} + j];",
        "        }",
        "    }",
        f"    for (i = 0; i < {n}; ++i) {{",
        "        double s = F[i];",
        f"        for (k = 0; k < i; ++k) s -= M[i * {n} + k] * a[k];",
        f"        a[i] = s / M[i * {n} + i];",
        "    }",
        f"    for (i = {n} - 1; i >= 0; --i) {{",
        "        double s = a[i];",
        f"        for (k = i + 1; k < {n}; ++k) s -= M[k * {n} + i] * a[k];",
        f"        a[i] = s / M[i * {n} + i];",
        "    }",
        f"    for (j = 0; j < {n}; ++j) xdot[{nq} + j] = a[j];",
        "    return 0;",
        "}",
    ]
    return "\n".join(body) + "\n"


def octave_source(system, *, name=None) -> dict:
    """MATLAB/Octave function files ``{filename: source}`` for mass matrix, forcing and rhs.

    ``P_rhs(t, x, r, p)`` returns ``[qdot; M \\ F]`` (column vectors, 1-based as MATLAB is).
    Write them with ``for f, s in octave_source(model).items(): open(f, "w").write(s)``.
    """
    model, eom = _as_eom(system)
    params = tuple(p.symbol for p in model.parameters) if model is not None else eom.parameters
    lay = _Layout(eom, params)
    prefix = _c_ident(name or (model.name if model is not None else eom.name) or "model")
    pr = OctaveCodePrinter({"inline": True})
    n, nq = lay.n, lay.nq

    def unpack(with_r):
        out = [f"  {s.name} = x({i + 1});" for i, s in enumerate(lay.x)]
        out += [f"  {s.name} = p({i + 1});" for i, s in enumerate(lay.p)]
        out += [f"  {s.name} = r({i + 1});" for i, s in enumerate(lay.r) if with_r]
        return out

    def body(named, target, shape, index, with_r=True):
        reps, red = _cse(named)
        lines = unpack(with_r) + [f"  {s} = {pr.doprint(e)};" for s, e in reps]
        lines.append(f"  {target} = zeros({shape[0]}, {shape[1]});")
        lines += [f"  {target}({index(nm)}) = {pr.doprint(e)};" for nm, e in red]
        return lines

    doc = (f"  % Generated by course_lib.codegen from: {model.name if model else eom.name}\n"
           f"  % x = [{'; '.join(str(to_plain(s)) for s in list(eom.q) + list(eom.u))}], "
           f"p = [{'; '.join(p.name for p in params)}], "
           f"r = [{'; '.join(str(to_plain(s)) for s in eom.inputs)}]")
    mnamed = [(f"{i + 1}, {j + 1}", lay.sub(eom.mass_matrix[i, j])) for i in range(n) for j in range(n)]
    fnamed = [(f"{i + 1}", lay.sub(eom.forcing[i])) for i in range(n)]
    qnamed = [(f"{i + 1}", lay.sub(eom.qdot[i])) for i in range(nq)]
    files = {}
    files[f"{prefix}_mass_matrix.m"] = "\n".join(
        [f"function M = {prefix}_mass_matrix(x, p)", doc] + body(mnamed, "M", (n, n), str, with_r=False) + ["end"])
    files[f"{prefix}_forcing.m"] = "\n".join(
        [f"function F = {prefix}_forcing(t, x, r, p)", doc] + body(fnamed, "F", (n, 1), str) + ["end"])
    files[f"{prefix}_rhs.m"] = "\n".join(
        [f"function xdot = {prefix}_rhs(t, x, r, p)", doc] + body(qnamed, "qd", (nq, 1), str) +
        [f"  M = {prefix}_mass_matrix(x, p);", f"  F = {prefix}_forcing(t, x, r, p);",
         "  xdot = [qd; M \\ F];", "end"])
    return {k: v + "\n" for k, v in files.items()}
