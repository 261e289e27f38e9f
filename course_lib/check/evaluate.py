"""Evaluate SymPy expressions at many sample points at once, reading symbols by *name*.

This is the numeric engine under every check. An expression (or a list of them) is compiled once
into a :class:`Program` -- the expression DAG flattened into a list of numpy operations, each
distinct subexpression once -- and the program is then run on an *environment*: a mapping from
symbol names to arrays of sample values. Along with each value it returns the *magnitude of the
terms* the value is made of (the same expression with every sum and product taken over absolute
values), which the comparison uses as the scale of its relative tolerance: a sum that cancels to
nearly zero is judged against the size of its terms, not against its own rounding error.

Reading by name is how the course matches a student's symbols with the model's:

* a symbol is its name, whatever its assumptions (``Symbol('m', positive=True)`` is ``m``);
* a function of time ``theta1(t)`` reads as ``theta1`` and its derivatives as ``theta1_dot``,
  ``theta1_ddot`` (the naming rule of :mod:`course_lib.symbols`, so no ``to_plain`` rewrite of
  the tree is needed);
* an optional alias table renames names (``u1`` -> ``theta1_dot`` when the speeds are the rates).

Why this is written here and not done with :func:`sympy.lambdify`: lambdify prints the expression
to Python source and compiles it, 0.1-0.4 s for the 4-link chain's equations, and a check
evaluates every student answer exactly once, so the printing would dominate the check; walking the
DAG costs about 1 ms for the same equations. Rebuilding the tree with plain symbols
(``xreplace``) before evaluating would cost another 0.1 s. lambdify is still used, per node, for
the rare functions the table below does not cover (``Piecewise``, ``Max``, ...).

What this module does not do: decide equivalence (:mod:`course_lib.check.compare`) or choose the
sample points (:mod:`course_lib.check.sampling`).
"""
from __future__ import annotations

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from ..symbols import DOTS

__all__ = ["Program", "EvaluationError", "stack", "split"]


class EvaluationError(ValueError):
    """An expression that cannot be evaluated numerically; ``str(err)`` is student-facing."""


_UFUNCS = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan, sp.exp: np.exp, sp.log: np.log,
    sp.asin: np.arcsin, sp.acos: np.arccos, sp.atan: np.arctan, sp.sinh: np.sinh,
    sp.cosh: np.cosh, sp.tanh: np.tanh, sp.asinh: np.arcsinh, sp.acosh: np.arccosh,
    sp.atanh: np.arctanh, sp.Abs: np.abs, sp.sign: np.sign, sp.floor: np.floor,
    sp.ceiling: np.ceil, sp.re: np.real, sp.im: np.imag, sp.conjugate: np.conj,
    sp.sec: lambda x: 1 / np.cos(x), sp.csc: lambda x: 1 / np.sin(x),
    sp.cot: lambda x: 1 / np.tan(x),
}
_BINARY = {sp.atan2: np.arctan2}
_TRIG = (sp.sin, sp.cos, sp.tan, sp.sec, sp.csc, sp.cot)

# op codes
_SYM, _CONST, _ADD, _MUL, _IPOW, _SQRT, _POW, _FUNC, _FUNC2, _LAMBDA = range(10)


def _time_derivative_name(d):
    """``theta1_dot`` for ``Derivative(theta1(t), t)``; None if ``d`` is not of that form."""
    f = d.expr
    if not (isinstance(f, AppliedUndef) and len(f.args) == 1 and f.args[0].is_Symbol
            and f.args[0].name == "t"):
        return None
    if not all(v.is_Symbol and v.name == "t" for v, _ in d.variable_count):
        return None
    order = sum(int(c) for _, c in d.variable_count)
    if order not in DOTS:
        return None
    return type(f).__name__ + DOTS[order]


def _describe(e) -> str:
    text = str(e)
    return text if len(text) <= 60 else text[:57] + "..."


class Program:
    """A list of expressions compiled for fast repeated numeric evaluation.

    Parameters
    ----------
    exprs : sequence of sympy.Basic
        The expressions (entries of a matrix in row-major order, for instance).
    alias : dict of str to str, optional
        Names to read as other names (``{"u1": "theta1_dot"}``).

    Attributes
    ----------
    names : set of str
        The names the expressions depend on (after aliasing).
    spelled : dict of str to str
        For each name, how the expressions spell it (``"theta1(t)"``, ``"m1"``).
    trig_names : set of str
        Names that occur inside the argument of a trigonometric function (angle-like names).
    is_complex : bool
        True when an expression contains the imaginary unit.

    Raises
    ------
    EvaluationError
        For anything without a numeric value: an undefined function ``f(x)``, an unevaluated
        derivative, a comparison, infinity.

    Examples
    --------
    A single pendulum's mass matrix entry and forcing, read with plain names:

    >>> import numpy as np, sympy as sp, course_lib as cl
    >>> eom = cl.single_pendulum().eom
    >>> prog = Program([eom.mass_matrix[0, 0], eom.forcing[0]])
    >>> sorted(prog.names)
    ['I', 'a', 'g', 'm', 'theta']
    >>> env = {"I": np.array([0.1]), "a": np.array([0.5]), "m": np.array([2.0]),
    ...        "g": np.array([10.0]), "theta": np.array([np.pi / 2])}
    >>> values, scale = prog.run(env)
    >>> values.round(6).tolist()
    [[0.6], [-10.0]]
    """

    def __init__(self, exprs, *, alias=None):
        self._alias = dict(alias or {})
        self._memo = {}
        self.ops = []
        self.names = set()
        self.spelled = {}
        self.trig_names = set()
        self.is_complex = False
        self._in_trig = 0
        try:
            self.outputs = [self._visit(sp.sympify(e)) for e in exprs]
        except RecursionError:
            raise EvaluationError("the expression is nested too deeply to evaluate") from None
        del self._memo

    # --- compilation ----------------------------------------------------------------------
    def _emit(self, key, op):
        self.ops.append(op)
        index = len(self.ops) - 1
        self._memo[key] = index
        return index

    def _name(self, key, name, spelled):
        name = self._alias.get(name, name)
        self.names.add(name)
        self.spelled.setdefault(name, spelled)
        if self._in_trig:
            self.trig_names.add(name)
        return self._emit(key, (_SYM, name))

    def _visit(self, e):
        index = self._memo.get(e)
        if index is not None:
            if self._in_trig and self.ops[index][0] != _CONST:
                self._mark_trig(index)
            return index
        if e.is_Symbol:
            return self._name(e, e.name, e.name)
        if e.is_Atom and e.is_number:
            if e is sp.I:
                self.is_complex = True
                return self._emit(e, (_CONST, 1j))
            if e.is_finite is False or e is sp.nan:
                raise EvaluationError(f"it contains {e} (infinite or undefined: a division by "
                                      "zero?)")
            value = complex(e)
            if value.imag:
                self.is_complex = True
                return self._emit(e, (_CONST, value))
            return self._emit(e, (_CONST, value.real))
        if e.is_Add or e.is_Mul:
            args = [self._visit(a) for a in e.args]
            return self._emit(e, (_ADD if e.is_Add else _MUL, args))
        if e.is_Pow:
            base, expo = e.args
            b = self._visit(base)
            if expo.is_Integer:
                return self._emit(e, (_IPOW, b, int(expo)))
            if expo == sp.S.Half:
                return self._emit(e, (_SQRT, b))
            return self._emit(e, (_POW, b, self._visit(expo)))
        if isinstance(e, AppliedUndef):
            if len(e.args) == 1 and e.args[0].is_Symbol and e.args[0].name == "t":
                return self._name(e, type(e).__name__, str(e))
            raise EvaluationError(f"it contains the undefined function {_describe(e)}; write "
                                  "functions of time as f(t), or use plain symbols")
        if isinstance(e, sp.Derivative):
            name = _time_derivative_name(e)
            if name is not None:
                return self._name(e, name, str(e))
            done = e.doit()
            if done != e:
                return self._visit(done)
            raise EvaluationError(f"it contains the unevaluated derivative {_describe(e)}")
        func = type(e)
        if func in _UFUNCS and len(e.args) == 1:
            trig = func in _TRIG
            self._in_trig += trig
            try:
                arg = self._visit(e.args[0])
            finally:
                self._in_trig -= trig
            return self._emit(e, (_FUNC, _UFUNCS[func], arg))
        if func in _BINARY and len(e.args) == 2:
            return self._emit(e, (_FUNC2, _BINARY[func], self._visit(e.args[0]),
                                  self._visit(e.args[1])))
        if isinstance(e, (sp.logic.boolalg.Boolean, sp.core.relational.Relational)):
            raise EvaluationError(f"it contains a comparison or a truth value ({_describe(e)}), "
                                  "not an expression")
        if isinstance(e, sp.MatrixBase) or getattr(e, "is_Matrix", False):
            raise EvaluationError("an entry is itself a matrix")
        if not isinstance(e, sp.Expr):
            raise EvaluationError(f"it contains {_describe(e)} ({type(e).__name__}), which is "
                                  "not a mathematical expression")
        if hasattr(e, "doit"):
            done = e.doit()
            if done != e:
                return self._visit(done)
        return self._lambdify(e)

    def _mark_trig(self, index):
        # a shared subexpression met again inside a trig function: its names are angle-like
        stack_ = [index]
        seen = set()
        while stack_:
            i = stack_.pop()
            if i in seen:
                continue
            seen.add(i)
            op = self.ops[i]
            if op[0] == _SYM:
                self.trig_names.add(op[1])
            elif op[0] in (_ADD, _MUL, _LAMBDA):
                stack_.extend(op[1] if op[0] != _LAMBDA else op[2])
            elif op[0] in (_IPOW, _SQRT, _FUNC):
                stack_.append(op[1] if op[0] != _FUNC else op[2])
            elif op[0] in (_POW, _FUNC2):
                stack_.extend(op[1:] if op[0] == _POW else op[2:])

    def _lambdify(self, e):
        syms = sorted(e.free_symbols, key=lambda s: s.name)
        if e.atoms(AppliedUndef) or e.atoms(sp.Derivative):
            raise EvaluationError(f"it contains {_describe(e)}, which cannot be evaluated "
                                  "numerically")
        try:
            f = sp.lambdify(syms, e, modules="numpy")
        except Exception:  # noqa: BLE001 - any printer failure means: not evaluable
            raise EvaluationError(f"it contains {_describe(e)} ({type(e).__name__}), which "
                                  "cannot be evaluated numerically") from None
        args = [self._visit(s) for s in syms]
        return self._emit(e, (_LAMBDA, f, args))

    # --- evaluation -----------------------------------------------------------------------
    def run(self, env, *, magnitudes=True):
        """Evaluate at every sample point of ``env``.

        Parameters
        ----------
        env : mapping of str to ndarray, shape (N,)
            Sample values of every name in :attr:`names` (real or complex).
        magnitudes : bool
            Also return the magnitude of the terms of each value.

        Returns
        -------
        values : ndarray, shape (len(exprs), N)
        scale : ndarray, shape (len(exprs), N), or None
            The value of each expression with sums and products taken over absolute values.
        """
        missing = self.names - set(env)
        if missing:
            raise EvaluationError(f"no sample values for {', '.join(sorted(missing))}")
        size = len(next(iter(env.values()))) if env else 1
        vals = [None] * len(self.ops)
        mags = [None] * len(self.ops) if magnitudes else None
        absolute = np.abs
        with np.errstate(all="ignore"):
            for i, op in enumerate(self.ops):
                code = op[0]
                if code == _SYM:
                    v = env[op[1]]
                    vals[i] = v
                    if magnitudes:
                        mags[i] = absolute(v)
                elif code == _CONST:
                    vals[i] = op[1]
                    if magnitudes:
                        mags[i] = abs(op[1])
                elif code == _ADD or code == _MUL:
                    args = op[1]
                    v = vals[args[0]]
                    if code == _ADD:
                        for j in args[1:]:
                            v = v + vals[j]
                    else:
                        for j in args[1:]:
                            v = v * vals[j]
                    vals[i] = v
                    if magnitudes:
                        m = mags[args[0]]
                        if code == _ADD:
                            for j in args[1:]:
                                m = m + mags[j]
                        else:
                            for j in args[1:]:
                                m = m * mags[j]
                        mags[i] = m
                elif code == _IPOW:
                    b, k = vals[op[1]], op[2]
                    v = np.power(b, k) if k >= 0 else np.power(b + 0.0, float(k))
                    vals[i] = v
                    if magnitudes:
                        mags[i] = mags[op[1]] ** k if k > 0 else absolute(v)
                elif code == _SQRT:
                    b = vals[op[1]]
                    v = np.sqrt(b) if np.iscomplexobj(b) else np.sqrt(b + 0.0)
                    vals[i] = v
                    if magnitudes:
                        mags[i] = np.maximum(absolute(v), np.sqrt(mags[op[1]]))
                elif code == _POW:
                    v = np.power(vals[op[1]] + 0.0, vals[op[2]])
                    vals[i] = v
                    if magnitudes:
                        mags[i] = absolute(v)
                elif code == _FUNC:
                    v = op[1](vals[op[2]])
                    vals[i] = v
                    if magnitudes:
                        mags[i] = absolute(v)
                elif code == _FUNC2:
                    v = op[1](vals[op[2]], vals[op[3]])
                    vals[i] = v
                    if magnitudes:
                        mags[i] = absolute(v)
                else:  # _LAMBDA
                    v = op[1](*[vals[j] for j in op[2]])
                    vals[i] = v
                    if magnitudes:
                        mags[i] = absolute(v)
        complex_ = self.is_complex or any(np.iscomplexobj(v) for v in env.values())
        dtype = complex if complex_ else float
        out = np.empty((len(self.outputs), size), dtype=dtype)
        for k, o in enumerate(self.outputs):
            out[k] = vals[o]
        if not magnitudes:
            return out, None
        scale = np.empty((len(self.outputs), size), dtype=float)
        for k, o in enumerate(self.outputs):
            scale[k] = np.real(mags[o])
        return out, scale


def stack(envs):
    """Concatenate environments (same names) into one, to evaluate them in a single run."""
    keys = envs[0].keys()
    return {k: np.concatenate([np.asarray(e[k]) for e in envs]) for k in keys}


def split(values, count):
    """Split the last axis of ``values`` (from a :func:`stack` of ``count`` envs) into a list."""
    return np.split(values, count, axis=-1)
