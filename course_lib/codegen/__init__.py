"""Numeric code from the equations of motion: fast Python functions, compiled C, C and Octave source.

:func:`numeric` turns an :class:`~course_lib.eom.EOM` (or a catalogue
:class:`~course_lib.models.Model`) into a :class:`NumericModel` whose right-hand side
``rhs(t, x, r, p)`` is what ``scipy.integrate.solve_ivp`` calls thousands of times. ``x = [q, u]``
is the state, ``r`` the input vector (the design's ``f(t, x, u, p)``: the third argument holds the
actuator inputs; we call it ``r``, as SymPy mechanics does, so that it is not confused with the
speeds ``u``), ``p`` the parameter vector in the model's canonical order.

All source text comes from one emitter (:mod:`course_lib.codegen.emit`): named expressions and a
signature in, Python, C or Octave out, one common subexpression elimination per function, the
model's own names in the code. Why the right-hand side is emitted rather than taken from
``sympy.lambdify``: a lambdified matrix builds new NumPy arrays at every call and the solve goes
through ``numpy.linalg.solve``, a fixed cost of ~10-20 microseconds per call that dwarfs the
arithmetic of a small mechanism. The emitted Python unpacks the state once and solves
``M u' = forcing`` with a fully unrolled LDL^T factorisation (``M`` is symmetric positive
definite; no symbolic inversion); above :data:`UNROLL_MAX` speeds the factorisation is left to
NumPy. For up to :data:`TRIG_MERGE_MAX` speeds, products of sines and cosines are first merged
into functions of sums (``sin a cos b + cos a sin b -> sin(a + b)``, SymPy's ``fu.TR10i``): it
saves trigonometric calls and costs too much for longer chains.

Python's per-operation cost grows with the chain's arithmetic, so from :data:`COMPILED_MIN_N`
speeds ``backend="auto"`` builds the C the emitter writes into a shared library at run time
(:mod:`course_lib.codegen.compiled`: the system's C compiler, cached by source hash, loaded with
ctypes) and falls back to Python, with one warning, where no compiler is found.

What this module does not do: integration (:mod:`course_lib.simulate`) or symbolic work on the
equations (:mod:`course_lib.eom`).
"""
from __future__ import annotations

import numpy as np
import sympy as sp
from sympy.simplify.fu import TR10i

from ..eom import EOM
from ..symbols import t as _t, to_plain
from .emit import (Argument, Emitted, EmitError, Signature, SingularMassMatrixError, Solve,
                   emit, python_namespace, scalar, vector)
from .export import c_files, c_source, octave_source

__all__ = ["numeric", "NumericModel", "SingularMassMatrixError", "c_source", "octave_source", "c_files",
           "UNROLL_MAX", "TRIG_MERGE_MAX", "COMPILED_MIN_N", "BACKENDS", "emit", "Signature",
           "Argument", "Solve", "Emitted", "EmitError", "scalar", "vector", "model_signature"]

UNROLL_MAX = 6
TRIG_MERGE_MAX = 3
#: Outputs larger than this (``sympy.count_ops``) skip the trigonometric merge: on the vehicle's
#: wheel loads (8,500 operations) it costs tens of seconds and saves little; every other
#: catalogue model's outputs are below it (the four-bar's, the largest, about 1,500).
TRIG_MERGE_OUTPUT_OPS = 5000
COMPILED_MIN_N = 3
BACKENDS = ("auto", "python", "c")


def _as_eom(system):
    from ..models.base import Model
    if isinstance(system, Model):
        return system, system.eom
    if isinstance(system, EOM):
        return None, system
    raise TypeError(f"expected a course_lib Model or EOM, got {type(system).__name__}; build one "
                    "with a function of course_lib.models or with course_lib.lagrange(...).")


def model_signature(eom, parameters, name, *, time=True, inputs=True) -> Signature:
    """The signature ``name(t, x, r, p)`` of a model's numeric functions (``x = [q, u]``).

    ``time=False`` drops ``t`` and ``inputs=False`` drops ``r`` (``mass_matrix(x, p)``).

    Examples
    --------
    >>> import course_lib as cl
    >>> eom = cl.single_pendulum(torque=True).eom
    >>> sig = model_signature(eom, eom.parameters, "rhs")
    >>> [a.name for a in sig.arguments]
    ['t', 'x', 'r', 'p']
    """
    args = [scalar("t", _t)] if time else []
    args.append(vector("x", list(eom.q) + list(eom.u)))
    if inputs:
        args.append(vector("r", list(eom.inputs), optional=True))
    args.append(vector("p", list(parameters)))
    return Signature(name, tuple(args))


class _Prepared:
    """A model's expressions for the emitter (trigonometric products merged when it is small)."""

    def __init__(self, eom, parameters):
        self.eom, self.parameters = eom, parameters
        self.n, self.nq = eom.n, len(eom.q)
        self.transform = TR10i if self.n <= TRIG_MERGE_MAX else None

    def __call__(self, expr):
        return sp.sympify(expr)

    def mass(self):
        return self.eom.mass_matrix.applyfunc(self)

    def rhs_parts(self):
        """(outputs, solve) of ``[q', u']`` with ``M u' = forcing``."""
        e = self.eom
        M = self.mass()
        solve = Solve(tuple(e.udot), M, tuple(self(f) for f in e.forcing))
        return {"xdot": [self(v) for v in e.qdot] + list(e.udot)}, solve

    def emit(self, outputs, name, language="python", *, solve=None, time=True, inputs=True,
             **options):
        sig = model_signature(self.eom, self.parameters, name, time=time, inputs=inputs)
        try:
            return emit(outputs, sig, language, solve=solve, transform=self.transform, **options)
        except EmitError as err:
            if not err.unknown:
                raise
            raise ValueError(f"the equations contain {', '.join(err.unknown)} which are neither "
                             "coordinates, speeds, inputs nor parameters; add them to the "
                             "model's parameters or inputs.") from None


class NumericModel:
    """Compiled numeric functions of one set of equations of motion.

    Attributes
    ----------
    n : int
        Number of speeds; the state has ``len(q) + n`` entries.
    parameter_names, input_names, output_names : list of str
    backend : {"python", "c"}
        What evaluates :meth:`rhs`: the generated Python, or the generated C built into a shared
        library (the other functions are always Python).
    source : str
        The generated Python source (readable, for the curious student).
    c_source : str or None
        The C of the compiled right-hand side (backend "c").
    operations : int
        Operation count of the right-hand side after common subexpression elimination.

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
    >>> print(f.source.splitlines()[1])
        theta, theta_dot = _tolist(x)
    """

    def __init__(self, eom: EOM, *, model=None, parameters=None, name="model", backend="python"):
        if backend not in ("python", "c"):
            raise ValueError(f"backend must be 'python' or 'c' here, not {backend!r} (numeric() "
                             "also accepts 'auto').")
        self.eom = eom
        self.model = model
        params = tuple(parameters if parameters is not None else
                       ([p.symbol for p in model.parameters] if model is not None else eom.parameters))
        missing = eom.free_symbols - set(params)
        if missing:
            raise ValueError(f"symbols {sorted(map(str, missing))} appear in the equations but are "
                             "not parameters; pass parameters=[...] listing every constant.")
        self.parameter_names = [p.name for p in params]
        self.input_names = [str(to_plain(r)) for r in eom.inputs]
        self.n = eom.n
        self.nq = len(eom.q)
        prep = _Prepared(eom, params)
        from . import UNROLL_MAX as unroll   # read at build time (tests change it)
        outputs = dict(model.outputs) if model is not None else {}
        self.output_names = list(outputs)
        self._prep, self._unroll, self._outputs_exprs, self._name = prep, unroll, outputs, name
        self._parts, self._ns = {}, python_namespace()
        import time     # (here: the import lines of this module are another change's)
        self.timings = {}
        start = time.perf_counter()
        xdot, solve = self._rhs_parts = prep.rhs_parts()
        # the Python and the C of the rhs share one cse (emit keeps the last few programs)
        rhs = self._part("rhs") if backend == "python" else None
        self.backend, self.c_source = "python", None
        if backend == "c":
            from .compiled import compiled_rhs
            c = prep.emit(xdot, "course_rhs", "c", solve=solve)
            self.c_source = "#include <math.h>\n\n" + c.source
            self._counted = c
            self.timings["emit"] = time.perf_counter() - start
            start = time.perf_counter()
            # the generated Python stands by to raise its error where the C reports failure
            self.rhs = compiled_rhs(self.c_source, "course_rhs", nx=self.nq + self.n,
                                    nr=len(eom.inputs), np_=len(params),
                                    fallback=lambda t, x, r, p: self._function("rhs")(t, x, r, p))
            self.timings["compile"] = time.perf_counter() - start
            self.backend = "c"
        else:
            self._counted = rhs
            self.rhs = self._function("rhs")
            self.timings["emit"] = time.perf_counter() - start
        # the other functions are generated when first called (or when .source is read): a
        # simulation needs energy and outputs, a controller design the mass matrix, few all four
        for fname in ("mass_matrix", "forcing", "energy", "outputs"):
            setattr(self, fname, self._lazy(fname))

    _ORDER = ("rhs", "mass_matrix", "forcing", "energy", "outputs")

    def _part(self, fname):
        """The generated Python source of one function (emitted once)."""
        if fname in self._parts:
            return self._parts[fname]
        prep, eom = self._prep, self.eom
        if fname == "rhs":
            xdot, solve = self._rhs_parts
            part = prep.emit(xdot, "rhs", solve=solve, unroll=self._unroll)
        elif fname == "mass_matrix":
            part = prep.emit({"M": prep.mass()}, "mass_matrix", time=False, inputs=False)
        elif fname == "forcing":
            part = prep.emit({"F": [prep(f) for f in eom.forcing]}, "forcing")
        elif fname == "energy":
            T = sp.S.Zero if eom.kinetic_energy is None else prep(eom.kinetic_energy)
            V = sp.S.Zero if eom.potential_energy is None else prep(eom.potential_energy)
            part = prep.emit({"T": T, "V": V}, "energy", time=False, inputs=False)
        elif self._outputs_exprs:
            # the accelerations come from rhs (an argument a of the outputs' own function), so
            # that outputs agree bit for bit with the accelerations the integrator saw
            exprs = {k: prep(v) for k, v in self._outputs_exprs.items()}
            sig = model_signature(eom, prep.parameters, "_outputs")
            sig = Signature("_outputs", sig.arguments + (vector("a", list(eom.udot)),))
            merge = prep.transform is not None and \
                sum(sp.count_ops(e) for e in exprs.values()) <= TRIG_MERGE_OUTPUT_OPS
            out = emit(exprs, sig, returns="dict", transform=prep.transform if merge else None)
            part = out.source + (f"\n\ndef outputs(t, x, r, p):\n    return _outputs(t, x, r, p, "
                                 f"rhs(t, x, r, p)[{self.nq}:])\n")
        else:
            part = "def outputs(t, x, r, p):\n    return {}\n"
        self._parts[fname] = part
        return part

    def _function(self, fname):
        """The generated Python function ``fname`` (its source executed once)."""
        key = "_" + fname + "_fn"
        fn = self._parts.get(key)
        if fn is None:
            if fname == "outputs" and self._outputs_exprs:
                self._function("rhs")          # the outputs call the Python rhs
            part = self._part(fname)
            source = part if isinstance(part, str) else part.source
            exec(compile(source, f"<course_lib generated: {self._name}.{fname}>", "exec"), self._ns)
            fn = self._parts[key] = self._ns[fname]
        return fn

    def _lazy(self, fname):
        def first_call(*args):
            fn = self._function(fname)
            setattr(self, fname, fn)    # from now on the generated function itself
            return fn(*args)
        first_call.__name__ = fname
        first_call.__doc__ = getattr(type(self), fname).__doc__
        return first_call

    @property
    def operations(self) -> int:
        """Operation count of the right-hand side after cse (counted when first asked for)."""
        return self._counted.operations

    @property
    def source(self) -> str:
        """The generated Python source of all five functions (generated now if not yet)."""
        texts = []
        for fname in self._ORDER:
            part = self._part(fname)
            texts.append((part if isinstance(part, str) else part.source).rstrip("\n"))
        return "\n\n".join(texts) + "\n"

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



def _resolve_backend(backend, n):
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, not "
                         f"{backend!r}.")
    if backend != "auto":
        return backend
    if n < COMPILED_MIN_N:
        return "python"
    from .compiled import compiler_available
    return "c" if compiler_available(warn=True) else "python"


def numeric(system, *, parameters=None, backend="auto") -> NumericModel:
    """Compile the numeric functions of a Model or EOM (cached on that object).

    Parameters
    ----------
    system : Model or EOM
    parameters : sequence of sympy.Symbol, optional
        Parameter order for ``p``; default the model's canonical order (not cached).
    backend : {"auto", "python", "c"}
        What evaluates the right-hand side. ``"auto"``: generated Python below
        :data:`COMPILED_MIN_N` speeds (a few microseconds per call there, no compile step, no
        compiler needed, and bit for bit the code the stored notebooks ran),
        compiled C from there on, or Python with one warning when no C compiler is found.
        ``"c"`` raises :class:`~course_lib.codegen.compiled.CompilerNotFound` without one.

    Notes
    -----
    The generated Python calls :mod:`math`, so a state far out of range raises ``ValueError``
    ("math domain error") or ``OverflowError`` instead of returning NaN (compiled C returns NaN);
    :func:`course_lib.simulate` turns both into a :class:`~course_lib.SimulationError`.

    Examples
    --------
    >>> import course_lib as cl
    >>> cl.codegen.numeric(cl.double_pendulum()).backend     # small: Python is fast enough
    'python'
    """
    model, eom = _as_eom(system)
    if eom.constrained:
        what = model.name if model is not None else (eom.name or "these equations")
        raise ValueError(
            f"{what} has constraints (a closed loop or a rolling contact): its numeric functions "
            "need the constraint forces and a cure of constraint drift, which cl.codegen.numeric "
            "does not give. Use cl.statespace(model) for rhs, multipliers and residuals, or "
            "cl.simulate(model, x0, t_span) to integrate it.")
    chosen = _resolve_backend(backend, eom.n)
    owner = model if model is not None else eom
    cache = getattr(owner, "_numeric", None)
    if not isinstance(cache, dict):
        cache = {}
    if parameters is None and chosen in cache:
        return cache[chosen]
    num = NumericModel(eom, model=model, parameters=parameters, backend=chosen,
                       name=(model.name if model is not None else eom.name) or "model")
    if parameters is None:
        cache[chosen] = num
        owner._numeric = cache   # lives and dies with the model: no global cache to leak
    return num
