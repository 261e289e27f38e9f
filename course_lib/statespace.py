"""From constrained second-order equations to an explicit first-order system ``x' = f(t, x, r, p)``.

:func:`statespace` takes, in general form,

* second-order equations ``E(q, u, u', z, r, t) = 0``, linear in the accelerations ``u'`` and in
  a list of algebraic unknowns ``z`` (Lagrange multipliers, reaction forces);
* the kinematics ``q' = qdot(q, u)``;
* holonomic constraints ``phi(q, t) = 0`` and nonholonomic (velocity) constraints
  ``g(q, u, t) = 0``, linear in ``u``;

and returns a :class:`StateSpace`: the explicit first-order system in the state ``x = [q, u]``,
with the algebraic unknowns and the constraint residuals as outputs. A :class:`~course_lib.eom.EOM`
or a catalogue :class:`~course_lib.models.Model` is accepted too: a constrained one through its
augmented (multiplier) form, an open chain through ``M u' = forcing``, and a rolling contact
built into the kinematics (no multiplier form exists) through its reduced equations in
``x = [q, u_ind]``, which satisfy the constraints exactly.

How. The constraints are differentiated to the acceleration level (``phi'' = 0``, ``g' = 0``)
and stacked under the equations: a square linear system ``A(t, x, r, p) [u'; z] = b(t, x, r,
p)``, for a multiplier form the saddle-point system ``[[M, -J^T], [J, 0]] [u'; lambda] =
[forcing; -J' u - b']``. ``A`` and ``b`` are generated symbolically, their common subexpressions
eliminated (``sympy.cse``), and the system is solved *numerically* at every call: up to 8
unknowns by straight-line Gaussian elimination on Python floats (written here: for a system this
small the call overhead of any LAPACK binding costs more than the arithmetic), handing over to
LAPACK's LU with partial pivoting (``dgetrf``) whenever a pivot is small, and above 8 unknowns by
LAPACK directly. No symbolic solve: the symbolic inverse of a saddle-point matrix grows
combinatorially with its size (``benchmarks/bench_statespace.py``), the LU of its numbers does not.
:attr:`StateSpace.operations` reports the size of what was generated (``sympy.count_ops``).

Constraint drift. Integrating the acceleration-level constraints keeps ``phi'' = 0``, not
``phi = 0``: rounding and truncation errors make ``phi`` and ``phi'`` drift. Two cures, chosen
by ``stabilization``:

* ``"baumgarte"``: the constraint rows become ``phi'' + 2 alpha phi' + alpha^2 phi = 0`` and
  ``g' + alpha g = 0`` (critically damped, time constant ``1/alpha``), cheap and smooth;
* ``"projection"``: the state is projected back onto the constraint manifold (Gauss-Newton on
  ``phi(q) = 0``, then the minimum-norm correction of ``u`` onto ``J u + b = 0``) between steps,
  by :func:`course_lib.simulate` (:meth:`StateSpace.project`);
* ``None``: no cure, to see the drift.

A singular constraint Jacobian (a toggle position, a lost assembly) stops with a
:class:`ConstraintSingularityError` that names the time and the configuration.

Every numeric function is emitted by :mod:`course_lib.codegen.emit` (one cse per function).
A multiplier form -- ``A`` a saddle point ``[[M, -J^T], [J, 0]]``, checked by ``expand``
and at random points -- gets one function that computes the entries and solves for
``[u'; -lambda]`` by an unrolled
LDL^T without pivoting (``Solve(definite=False)``: it exists because ``M`` is positive definite
and ``J`` has full rank; a vanishing pivot hands the state to LAPACK's pivoted LU, which
diagnoses), in compiled C where :func:`course_lib.codegen.numeric` would pick it
(``backend=``), else in Python. Other systems take the general route above.

What this module does not do: form the equations (:mod:`course_lib.eom`), integrate them
(:func:`course_lib.simulate`), or reduce index symbolically (there is no symbolic solve here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp
from scipy import linalg
from sympy.core.function import AppliedUndef

from . import constrained as _con
from .symbols import t as _t, to_plain

__all__ = ["statespace", "StateSpace", "StateSpaceError", "ConstraintSingularityError",
           "STABILIZATIONS"]

#: The cures of constraint drift that :func:`statespace` knows.
STABILIZATIONS = (None, "baumgarte", "projection")
# |pivot| of the LU below this times the largest pivot: the linear system is singular.
_PIVOT_RATIO = 1e-12
_PROJECTION_TOL = 1e-12
_PROJECTION_ITER = 20
_array = np.array
# LAPACK's LU with partial pivoting, called directly: scipy.linalg.lu_factor adds ~20 us of
# argument checking per call, more than the factorisation of a small saddle-point system
_getrf, _getrs = linalg.lapack.dgetrf, linalg.lapack.dgetrs
# Up to this size the linear system is first solved by straight-line elimination on Python floats
# (no call overhead); a pivot below _FAST_PIVOT times the largest entry hands it to LAPACK.
_UNROLL_MAX = 8
_FAST_PIVOT = 1e-6


def _unrolled_solver(nz, offset):
    """Straight-line Gaussian elimination of ``A z = b`` stored flat in a list.

    ``v[offset:]`` holds ``A`` row by row, then ``b``. Returns ``z`` as a list, or None when a
    pivot is small (then the caller uses LAPACK's LU with partial pivoting). Without pivoting
    the order of elimination is the equations' own: for a multiplier form ``M`` first (positive
    definite), then the Schur complement ``J M^-1 J^T`` (positive definite where ``J`` has full
    rank), which is why this order needs no pivoting there.
    """
    a = lambda i, j: f"a{i}_{j}"
    lines = ["def solve(v):", f"    s = max(map(abs, v[{offset}:{offset + nz * nz}])) * {_FAST_PIVOT!r}"]
    lines += [f"    {a(i, j)} = v[{offset + i * nz + j}]" for i in range(nz) for j in range(nz)]
    lines += [f"    b{i} = v[{offset + nz * nz + i}]" for i in range(nz)]
    for k in range(nz):
        lines.append(f"    if not abs({a(k, k)}) > s: return None")
        for i in range(k + 1, nz):
            lines.append(f"    l = {a(i, k)} / {a(k, k)}")
            lines += [f"    {a(i, j)} -= l * {a(k, j)}" for j in range(k + 1, nz)]
            lines.append(f"    b{i} -= l * b{k}")
    for i in reversed(range(nz)):
        rest = "".join(f" - {a(i, j)} * z{j}" for j in range(i + 1, nz))
        lines.append(f"    z{i} = (b{i}{rest}) / {a(i, i)}")
    lines.append(f"    return [{', '.join(f'z{i}' for i in range(nz))}]")
    namespace = {}
    exec(compile("\n".join(lines), "<course_lib.statespace elimination>", "exec"), namespace)
    return namespace["solve"]


class StateSpaceError(ValueError):
    """Equations that cannot be put in explicit first-order form as given."""


class ConstraintSingularityError(np.linalg.LinAlgError):
    """The constraint Jacobian (or the mass matrix) is singular at the state reached.

    Attributes
    ----------
    time : float
    state : numpy.ndarray
    cause : str
        ``"singular constraint Jacobian"`` or ``"singular mass matrix"``.
    """

    def __init__(self, message, *, time, state, cause):
        super().__init__(message)
        self.time, self.state, self.cause = float(time), np.array(state, dtype=float), cause


def _names(items):
    return [str(to_plain(x)) for x in items]


def _column(items, what):
    if items is None:
        return sp.zeros(0, 1)
    if isinstance(items, sp.MatrixBase):
        return sp.Matrix(items).reshape(len(items), 1)
    if isinstance(items, sp.Basic):
        items = [items]
    items = list(items)
    if not items:
        return sp.zeros(0, 1)
    try:
        return sp.Matrix([sp.sympify(e) for e in items])
    except (TypeError, ValueError, sp.SympifyError) as exc:
        raise StateSpaceError(f"{what} must be a list of SymPy expressions: {exc}") from None


# --- numeric functions: all through codegen's emitter ---------------------------------------------
def _signature(name, args):
    """``Signature`` of ``(argument name, element or list of elements)`` pairs."""
    from .codegen.emit import Signature, scalar, vector
    return Signature(name, tuple(vector(a, list(e), optional=a == "r")
                                 if isinstance(e, (list, tuple)) else scalar(a, e)
                                 for a, e in args))


def _compile(args, exprs, name="f"):
    """``f(*args) -> list of floats`` of ``exprs`` (one cse), and the operation count produced.

    ``args`` are ``(name, element or list of elements)`` pairs: the arguments of the function.
    """
    from .codegen.emit import emit
    exprs = list(exprs)
    if not exprs:
        return (lambda *a: []), 0
    code = emit({"v": exprs}, _signature(name, args))
    inner = code.function()
    return (lambda *a: inner(*a).tolist()), code.operations


def _backend(backend, n):
    """``"python"`` or ``"c"``, picked as :func:`course_lib.codegen.numeric` picks."""
    from .codegen import _resolve_backend
    return _resolve_backend(backend, n)


def _saddle_point(A, b, n, nz, t):
    """``(K, rhs, signs)`` when ``A [u'; z] = b`` is a saddle point ``[[M, B], [G, 0]]`` with
    ``M`` symmetric and ``B = -G^T`` (every multiplier form): then ``K = [[M, G^T], [G, 0]]``
    in ``[u'; -z]`` is symmetric quasi-definite and solved by an unrolled LDL^T. None otherwise.
    Symmetry is decided structurally (``expand``), then numerically at random points."""
    if nz == n or any(A[i, j] != 0 for i in range(n, nz) for j in range(n, nz)):
        return None
    K = A.copy()
    K[:, n:] = -K[:, n:]
    diff = [sp.sympify(K[i, j] - K[j, i]) for i in range(nz) for j in range(i + 1, nz)]
    left = [d for d in diff if sp.expand(d) != 0]
    if left:
        free = set().union(*(d.free_symbols for d in left)) - {t}
        rng = np.random.default_rng(0)
        for _ in range(3):
            vals = {f: sp.Float(rng.uniform(0.3, 1.3)) for f in free}
            vals[t] = sp.Float(0.37)
            try:
                num = [abs(complex(sp.sympify(d).xreplace(vals).evalf())) for d in left]
            except (TypeError, ValueError):
                return None
            if max(num) > 1e-12:
                return None
    return K, b


@dataclass
class _Layout:
    """Plain real symbols for t, the state, inputs, parameters, accelerations and unknowns."""

    q: sp.Matrix
    u: sp.Matrix
    unknowns: sp.Matrix
    inputs: sp.Matrix
    parameters: tuple
    mapping: dict = field(default_factory=dict)

    def __post_init__(self):
        nq, nu = len(self.q), len(self.u)
        self.t = sp.Symbol("t", real=True)
        self.x = list(sp.symbols(f"x0:{nq + nu}", real=True))
        self.a = list(sp.symbols(f"a0:{nu}", real=True))
        self.z = list(sp.symbols(f"z0:{len(self.unknowns)}", real=True))
        self.r = list(sp.symbols(f"r0:{len(self.inputs)}", real=True))
        self.p = list(sp.symbols(f"p0:{len(self.parameters)}", real=True))
        m = {}
        # xreplace matches top-down: u' (maybe q'') before u (maybe q') before q
        m.update(zip(self.u.diff(_t), self.a, strict=True))
        m.update(zip(self.u, self.x[nq:], strict=True))
        m.update(zip(self.q, self.x[:nq], strict=True))
        m.update(zip(self.unknowns, self.z, strict=True))
        m.update(zip(self.inputs, self.r, strict=True))
        m.update(zip(self.parameters, self.p, strict=True))
        m[_t] = self.t
        self.mapping = m

    def sub(self, exprs, what):
        out = sp.Matrix(exprs).xreplace(self.mapping)
        allowed = set(self.mapping.values())
        left = {str(to_plain(s)) for s in out.free_symbols if s not in allowed}
        left |= {type(f).__name__ for f in out.atoms(AppliedUndef)}
        if left or out.has(sp.Derivative):
            names = sorted(left) or ["derivatives of the coordinates"]
            raise StateSpaceError(
                f"{what} contain {', '.join(names)}, which are neither coordinates, speeds, "
                "accelerations, unknowns, inputs nor parameters: list them among the parameters "
                "(or inputs, or unknowns), or give the kinematics qdot for every coordinate.")
        return out


def _rate_map(q, qdot):
    return {qi.diff(_t): e for qi, e in zip(q, qdot, strict=True) if qi.diff(_t) != e}


# --- the result -------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False, eq=False)
class StateSpace:
    """An explicit first-order system ``x' = f(t, x, r, p)`` from constrained equations.

    Attributes
    ----------
    name : str
    n : int
        Number of speeds in the state (all of them, dependent ones included).
    nq : int
        Number of coordinates; the state ``x = [q, u]`` has ``nq + n`` entries.
    state_names, parameter_names, input_names : list of str
    unknown_names : list of str
        The algebraic unknowns (``lambda1``, ...), solved at every call, outputs of the system.
    residual_names : list of str
        Constraint residuals: ``phi1, ...`` (holonomic), ``phi1_dot, ...`` (their rates) and
        ``g1, ...`` (nonholonomic).
    extra_names : list of str
        The outputs asked for with ``outputs=`` (a Model's declared outputs by default).
    output_names : list of str
        ``unknown_names + residual_names + extra_names``.
    stabilization : str or None
        ``"baumgarte"``, ``"projection"`` or None.
    alpha : float
        Baumgarte's rate (1/s).
    projection_interval : float
        With ``"projection"``: the longest time (s) between projections of an adaptive run.
    operations : dict
        ``{"equations": ..., "generated": ...}``: ``sympy.count_ops`` of the equations and
        constraints given, and of the cse'd expressions generated from them.
    energy : callable or None
        ``energy(x, p) -> (T, V)`` when the kinetic and potential energy are known.
    source : str
        The emitted Python of the saddle-point solve of a multiplier form (``""`` otherwise):
        ``solve(t, x, r, p, alpha) -> (x', z)``, cse'd entries and an unrolled LDL^T.
    backend : {"python", "c"}
        What evaluates that solve (``"c"``: the emitted C, compiled; the Python is its fallback).
    c_source : str
        Backend ``"c"``: the C of that solve, ``int course_solve(t, x, r, p, alpha, xdot, z)``
        (``""`` otherwise); :func:`course_lib.simulate` builds it into the compiled RK45 loop.

    Examples
    --------
    A bead on the parabola ``y = x^2/2`` under gravity, as a multiplier form written by hand;
    the multiplier is the normal force (over ``|grad phi|``):

    >>> import numpy as np, sympy as sp
    >>> import course_lib as cl
    >>> x, y, xd, yd, m, g = sp.symbols("x y x_dot y_dot m g")
    >>> bead = cl.lagrange(m * (xd**2 + yd**2) / 2, m * g * y, ["x", "y"],
    ...                    constraints=[y - x**2 / 2])
    >>> ss = cl.statespace(bead)
    >>> ss.state_names, ss.output_names
    (['x', 'y', 'x_dot', 'y_dot'], ['lambda1', 'phi1', 'phi1_dot'])
    >>> p = ss.params(m=1.0, g=9.81)
    >>> xdot, z = ss.solve(0.0, np.array([0.0, 0.0, 1.0, 0.0]), None, p)
    >>> float(z[0]), float(xdot[3])                    # at the bottom: m g + m v^2 * curvature
    (10.81, 1.0)
    """

    name: str
    n: int
    nq: int
    state_names: list
    parameter_names: list
    input_names: list
    unknown_names: list
    residual_names: list
    stabilization: str | None
    alpha: float
    projection_interval: float
    operations: dict
    energy: object
    _kernel: object
    _residual: object
    _projector: object
    _rows: dict
    _zero_inputs: list
    extra_names: list
    _extra: object
    _fast: object
    _defaults: dict
    _saddle: object = None
    source: str = ""
    backend: str = "python"
    #: backend "c": the C of ``course_solve(t, x, r, p, alpha, xdot, z)`` (the compiled loops
    #: of :mod:`course_lib.codegen.adaptive` build it in)
    c_source: str = ""

    @property
    def output_names(self) -> list:
        return list(self.unknown_names) + list(self.residual_names) + list(self.extra_names)

    # --- evaluation -----------------------------------------------------------------------
    def _values(self, t, x, r, p):
        """The generated kernel's flat list ``[q', A row by row, b]``."""
        xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
        if r is None:
            rl = self._zero_inputs
        else:
            rl = r.tolist() if isinstance(r, np.ndarray) else list(r)
        pl = p.tolist() if isinstance(p, np.ndarray) else list(p)
        alpha = self.alpha if self.stabilization == "baumgarte" else 0.0
        kernel = self._kernel
        if not callable(kernel):          # generated on first use (the saddle point's fallback)
            kernel = kernel["build"]()
            object.__setattr__(self, "_kernel", kernel)
        return kernel(t, xl, rl, pl, alpha)

    def _linear_system(self, t, x, r, p):
        vals = self._values(t, x, r, p)
        nq, nz = self.nq, self._rows["nz"]
        k = nq + nz * nz
        return vals[:nq], _array(vals[nq:k]).reshape(nz, nz), _array(vals[k:])

    def solve(self, t, x, r, p):
        """``(x', z)``: the state derivative and the algebraic unknowns at one state.

        Raises :class:`ConstraintSingularityError` where the linear system is singular.
        """
        if self._saddle is not None:
            try:
                xdot, z = self._saddle(t, x, r, p, self.alpha if self.stabilization ==
                                       "baumgarte" else 0.0)
                return xdot, z
            except np.linalg.LinAlgError:
                pass             # a small pivot: LAPACK's pivoted LU decides below
        fast = self._fast
        if fast is not None:
            vals = self._values(t, x, r, p)
            sol = fast(vals)
            if sol is not None:
                n, nq = self.n, self.nq
                return _array(vals[:nq] + sol[:n]), _array(sol[n:])
        qdot, A, b = self._linear_system(t, x, r, p)
        lu, piv, info = _getrf(A)
        d = np.abs(np.diag(lu))
        if info != 0 or not d.min() > _PIVOT_RATIO * d.max():
            self._singular(t, x, A)
        sol, _ = _getrs(lu, piv, b)
        n = self.n
        return _array(qdot + sol[:n].tolist()), sol[n:]

    def rhs(self, t, x, r, p):
        """``x' = [q', u']`` at time ``t``, state ``x``, inputs ``r`` (None: zero), parameters ``p``."""
        return self.solve(t, x, r, p)[0]

    def unknowns(self, t, x, r, p):
        """The algebraic unknowns (multipliers, reaction forces) at one state."""
        return self.solve(t, x, r, p)[1]

    def residuals(self, t, x, p):
        """The constraint residuals ``[phi, phi', g]`` at one state (zero on the manifold)."""
        xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
        return np.array(self._residual(t, xl, list(p)), dtype=float)

    def outputs(self, t, x, r, p):
        """Unknowns, residuals and the outputs asked for, by name (what
        :func:`course_lib.simulate` samples)."""
        xdot, z = self.solve(t, x, r, p)
        vals = z.tolist() + self.residuals(t, x, p).tolist()
        if self.extra_names:
            xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
            rl = self._zero_inputs if r is None else list(np.asarray(r, dtype=float))
            vals += list(self._extra(t, xl, rl, list(p), xdot[self.nq:].tolist(), z.tolist()))
        return {k: float(v) for k, v in zip(self.output_names, vals, strict=True)}

    def _singular(self, t, x, A):
        rows = self._rows
        n, nz, ne = self.n, rows["nz"], rows["ne"]
        J = A[ne:, :n]
        cause, what = "singular mass matrix", "the mass matrix"
        if J.size:
            s = np.linalg.svd(J, compute_uv=False) if np.all(np.isfinite(J)) else np.zeros(1)
            rank = int(np.sum(s > 1e-9 * max(1.0, float(s.max(initial=0.0)))))
            if rank < J.shape[0]:
                cause = "singular constraint Jacobian"
                what = (f"the constraint Jacobian (rank {rank} of {J.shape[0]} constraints): "
                        "the constraints do not fix the dependent speeds there (a toggle or "
                        "dead-centre position, or a lost assembly)")
        state = ", ".join(f"{k} = {v:.6g}" for k, v in zip(self.state_names, np.asarray(x).tolist(),
                                                          strict=True))
        raise ConstraintSingularityError(
            f"{self.name}: {what} is singular at t = {float(t):.10g} s, at {state}; "
            f"the linear system for the {nz} accelerations and unknowns has no unique solution. "
            "Start away from that configuration, or change the parameters.",
            time=t, state=x, cause=cause)

    # --- projection onto the constraint manifold -----------------------------------------------
    def project(self, t, x, p):
        """``x`` moved onto ``phi(q) = 0`` and ``J u + b = 0`` (Gauss-Newton, minimum norm)."""
        if not self._rows["nc"]:
            return np.array(x, dtype=float)
        x = np.array(x, dtype=float)
        nq, mh = self.nq, self._rows["mh"]
        pl = list(p)
        for _ in range(_PROJECTION_ITER):
            phi, Phi_q, _, _ = self._projector(t, x.tolist(), pl)
            phi = np.array(phi, dtype=float)
            if not mh or np.max(np.abs(phi)) < _PROJECTION_TOL:
                break
            Phi_q = np.array(Phi_q, dtype=float).reshape(mh, nq)
            x[:nq] -= np.linalg.lstsq(Phi_q, phi, rcond=None)[0]
        _, _, G, c = self._projector(t, x.tolist(), pl)
        G = np.array(G, dtype=float).reshape(-1, self.n)
        v = G @ x[nq:] + np.array(c, dtype=float)
        x[nq:] -= np.linalg.lstsq(G, v, rcond=None)[0]
        return x

    # --- parameters and variants --------------------------------------------------------------
    def params(self, values=None, /, **overrides) -> np.ndarray:
        """Parameter vector in canonical order: defaults updated by names (or symbols)."""
        merged = dict(self._defaults)
        for key, value in {**dict(values or {}), **overrides}.items():
            name = key.name if isinstance(key, sp.Symbol) else str(key)
            if name not in self.parameter_names:
                raise KeyError(f"{self.name} has no parameter {name!r}; its parameters are "
                               f"{self.parameter_names}.")
            merged[name] = float(value)
        missing = [k for k in self.parameter_names if k not in merged]
        if missing:
            raise KeyError(f"{self.name} has no default for {missing}: give their values, "
                           "e.g. ss.params(" + ", ".join(f"{k}=1.0" for k in missing) + ").")
        return np.array([merged[k] for k in self.parameter_names], dtype=float)

    def stabilized(self, stabilization, *, alpha=None) -> "StateSpace":
        """The same system with another cure of constraint drift (nothing is regenerated)."""
        _check_stabilization(stabilization)
        return replace(self, stabilization=stabilization,
                       alpha=self.alpha if alpha is None else _positive(alpha, "alpha (1/s)"))

    def __repr__(self):
        return (f"<StateSpace {self.name}: state {self.state_names}, unknowns "
                f"{self.unknown_names}, stabilization {self.stabilization!r}, "
                f"{self.operations['generated']} operations>")


def _check_stabilization(value):
    if value not in STABILIZATIONS:
        raise ValueError(f"unknown stabilization {value!r}; choose one of "
                         f"{', '.join(map(repr, STABILIZATIONS))}.")


def _positive(value, what):
    """``value`` as a positive finite float, or a clear error naming ``what``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be a number, got {value!r}.") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{what} must be positive and finite, got {value}.")
    return value


# --- the entry point -------------------------------------------------------------------------------
def _augmented_or_none(eom):
    """The multiplier form of constrained equations; None for an open chain, and for
    nonholonomic constraints built into the kinematics (then the reduced equations in
    ``x = [q, u_ind]`` are exact and nothing drifts). Holonomic ones cannot go that way."""
    if not eom.constrained:
        return None
    from .eom import EOMError
    try:
        return eom.augmented
    except EOMError as exc:
        if len(eom.holonomic):
            raise StateSpaceError(f"{exc} With holonomic constraints the reduced equations "
                                  "alone would let the loop drift apart.") from None
        return None


def _lazy_augmented(model):
    """The multiplier form of a constrained Model whose equations are not formed yet, formed
    without the reduced equations; None when it must go through ``model.eom``."""
    if model._eom is not None:
        return None
    return _con.augmented_form(model, reduce=False)


def _from_eom(system):
    """``(pieces, parameters, defaults, name)`` of a Model or EOM."""
    from .eom import EOM
    from .models.base import Model
    model = system if isinstance(system, Model) else None
    aug = _lazy_augmented(model) if model is not None else None
    eom = None
    if aug is None:
        eom = system.eom if model is not None else system
        if not isinstance(eom, EOM):
            return None
        aug = _augmented_or_none(eom)
    if aug is not None:
        mh = len(aug.holonomic)
        pieces = dict(equations=aug.equations, q=aug.q, u=aug.u, qdot=aug.qdot,
                      holonomic=aug.holonomic, nonholonomic=aug.velocity_constraints[mh:, :],
                      unknowns=aug.multipliers, inputs=aug.inputs)
    else:       # open chain, or rolling built into the kinematics: the reduced equations
        pieces = dict(equations=eom.equations, q=eom.q, u=eom.u, qdot=eom.qdot,
                      holonomic=sp.zeros(0, 1), nonholonomic=sp.zeros(0, 1),
                      unknowns=sp.zeros(0, 1), inputs=eom.inputs)
    if eom is None:         # the lazy route: the model's energies, speeds as coordinate rates
        T, V = _con.rates_of(model.system, (model.kinetic_energy, model.potential_energy))
    else:
        T, V = eom.kinetic_energy, eom.potential_energy
    pieces["energy"] = None if T is None or V is None else (T, V)
    if model is not None:
        params = tuple(p.symbol for p in model.parameters)
        defaults = model.defaults()
    else:
        params, defaults = tuple(eom.parameters), {}
    pieces["outputs"] = dict(model.outputs) if model is not None else {}
    return pieces, params, defaults, (system.name or "the system")


def statespace(system, q=None, u=None, *, qdot=None, holonomic=(), nonholonomic=(), unknowns=(),
               inputs=(), parameters=None, defaults=None, energy=None, outputs=None,
               stabilization="baumgarte", alpha=20.0, projection_interval=0.01,
               name="", backend="auto") -> StateSpace:
    """The explicit first-order system of constrained second-order equations.

    Parameters
    ----------
    system : Model, EOM or sequence of sympy.Expr
        A model or equations of motion (constrained ones through their augmented form), or the
        residuals ``E(q, u, u', z, r, t)`` of the second-order equations (``E = 0``), linear in
        ``u'`` and the unknowns.
    q, u : sequence of sympy functions of t
        Coordinates and speeds (with equations given as expressions).
    qdot : sequence, optional
        ``q'`` in terms of ``q, u``; default ``u`` (then ``u`` may be given as ``q'``).
    holonomic : sequence, optional
        ``phi(q, t) = 0``.
    nonholonomic : sequence, optional
        Velocity constraints ``g(q, u, t) = 0``, linear in ``u`` (not the derivatives of
        ``phi``, which are formed here).
    unknowns : sequence, optional
        Algebraic unknowns: multipliers, reaction forces (functions of t or symbols).
    inputs : sequence, optional
        Actuator inputs ``r``.
    parameters : sequence of sympy.Symbol, optional
        Order of the parameter vector ``p``; default: the other free symbols by name.
    defaults : mapping, optional
        Default parameter values by name (a Model brings its own).
    energy : (T, V), optional
        Kinetic and potential energy, for energy outputs of simulations.
    outputs : mapping of str to sympy.Expr, optional
        More outputs: expressions in the coordinates, speeds, accelerations (``q2(t).diff(t,
        2)``), unknowns, inputs, t and parameters (e.g. a pin force from the multipliers).
        Default: a Model's declared outputs, none otherwise.
    stabilization : {"baumgarte", "projection", None}, optional
        The cure of constraint drift (see the module docstring).
    alpha : float, optional
        Baumgarte's rate in 1/s (default 20).
    projection_interval : float, optional
        Longest time between two projections in adaptive runs (s).
    name : str, optional
    backend : {"auto", "python", "c"}, optional
        What evaluates the saddle-point solve of a multiplier form, chosen as
        :func:`course_lib.codegen.numeric` chooses (``"auto"``: compiled C from
        :data:`course_lib.codegen.COMPILED_MIN_N` speeds when a C compiler is found).

    Returns
    -------
    StateSpace

    Raises
    ------
    StateSpaceError
        The equations are not linear in the accelerations and unknowns, their count does not
        match, or they contain unknown symbols; each message says which and what to do.

    Examples
    --------
    An open chain goes through ``M u' = forcing``; a closed loop through its multiplier form:

    >>> import numpy as np, course_lib as cl
    >>> ss = cl.statespace(cl.single_pendulum())
    >>> ss.state_names, ss.unknown_names, ss.operations["generated"] > 0
    (['theta', 'theta_dot'], [], True)
    >>> bool(np.allclose(ss.rhs(0.0, [0.3, 0.1], None, ss.params()),
    ...                  cl.codegen.numeric(cl.single_pendulum()).rhs(0.0, np.array([0.3, 0.1]),
    ...                                                              None, ss.params())))
    True
    """
    _check_stabilization(stabilization)
    alpha = _positive(alpha, "alpha (1/s)")
    projection_interval = _positive(projection_interval, "projection_interval (s)")
    given = _from_eom(system)
    if given is not None:
        if q is not None or u is not None:
            raise TypeError("q and u come with the model/EOM; give them only with equations.")
        pieces, params, model_defaults, default_name = given
        if parameters is None:
            parameters = params
        defaults = {**model_defaults, **dict(defaults or {})}
        if energy is None:
            energy = pieces.pop("energy")
        else:
            pieces.pop("energy")
        if outputs is None:
            outputs = pieces.pop("outputs")
        else:
            pieces.pop("outputs")
    else:
        if q is None or u is None:
            raise TypeError("give the coordinates q and speeds u with the equations (or pass a "
                            "Model or EOM).")
        pieces = dict(equations=_column(system, "the equations"), q=_column(q, "q"),
                      u=_column(u, "u"), qdot=None if qdot is None else _column(qdot, "qdot"),
                      holonomic=_column(holonomic, "holonomic constraints"),
                      nonholonomic=_column(nonholonomic, "nonholonomic constraints"),
                      unknowns=_column(unknowns, "unknowns"), inputs=_column(inputs, "inputs"))
        if pieces["qdot"] is None:
            pieces["qdot"] = pieces["u"]
        default_name = "the system"
    pieces["outputs"] = dict(outputs or {})
    _backend(backend, 0)          # an unknown backend is refused before any generation
    return _build(pieces, parameters, dict(defaults or {}), energy, stabilization, alpha,
                  projection_interval, name or default_name, backend)


def _build(pc, parameters, defaults, energy, stabilization, alpha, interval, name, backend):
    q, u, qdot, z = pc["q"], pc["u"], pc["qdot"], pc["unknowns"]
    E, phi, g = pc["equations"], pc["holonomic"], pc["nonholonomic"]
    if len(qdot) != len(q):
        raise StateSpaceError(f"qdot has {len(qdot)} entries for {len(q)} coordinates.")
    ne, mh, mn = len(E), len(phi), len(g)
    nz = len(u) + len(z)
    if ne + mh + mn != nz:
        raise StateSpaceError(
            f"{ne} equations and {mh + mn} constraints ({mh} holonomic, {mn} nonholonomic) for "
            f"{len(u)} accelerations and {len(z)} unknowns: the count must match (one multiplier "
            "per constraint, one equation per speed).")
    rates = _rate_map(q, qdot)
    # velocity and acceleration level of the constraints, rates q' replaced by the kinematics
    phid = phi.diff(_t).xreplace(rates) if mh else sp.zeros(0, 1)
    acc_h = phid.diff(_t).xreplace(rates) if mh else sp.zeros(0, 1)
    acc_n = g.diff(_t).xreplace(rates) if mn else sp.zeros(0, 1)
    rate = sp.Dummy("alpha", real=True)       # Baumgarte's rate; 0 for none or projection
    rows = E.col_join(acc_h + 2 * rate * phid + rate**2 * phi).col_join(acc_n + rate * g)
    unknown_z = list(u.diff(_t)) + list(z)
    A = rows.jacobian(unknown_z)
    if any(A.has(w) for w in unknown_z):
        raise StateSpaceError("the equations are not linear in the accelerations and the "
                              "unknowns; write them as A [u'; z] = b (e.g. M u' - F - J^T lambda).")
    b = -rows.xreplace({w: 0 for w in unknown_z})
    if parameters is None:
        free = set().union(*(m.free_symbols for m in (E, qdot, phi, g))) - {_t}
        parameters = tuple(sorted((s for s in free if isinstance(s, sp.Symbol)),
                                  key=lambda s: s.name))
    parameters = tuple(parameters)
    lay = _Layout(q, u, z, pc["inputs"], parameters)
    res = phi.col_join(phid).col_join(g)
    lay.mapping[rate] = rate
    targs = (("t", lay.t), ("x", lay.x), ("r", lay.r), ("p", lay.p))
    args = targs + (("alpha", rate),)
    A_s, b_s, qdot_s = (lay.sub(m, "the equations") for m in (A, b, qdot))
    kernel_exprs = qdot_s.col_join(A_s.reshape(nz * nz, 1)).col_join(b_s)
    saddle = _saddle_point(A_s, b_s, len(u), nz, lay.t) if nz <= _UNROLL_MAX else None
    source, chosen, c_source = "", "python", ""
    if saddle is not None:
        # the hot path: one function, cse'd entries and the unrolled LDL^T of the saddle point
        from .codegen.emit import Solve, emit
        K, rhs_k = saddle
        mu = list(sp.symbols(f"mu0:{len(z)}", real=True))
        code = emit({"xdot": list(qdot_s) + lay.a, "z": [-m for m in mu]},
                    _signature("solve", args), solve=Solve(tuple(lay.a + mu), K, tuple(rhs_k),
                                                           definite=False), unroll=_UNROLL_MAX)
        saddle_fun, ops, source = code.function(), code.operations, code.source
        if _backend(backend, len(u)) == "c":
            from .codegen.compiled import compiled_solve
            c = emit({"xdot": list(qdot_s) + lay.a, "z": [-m for m in mu]},
                     _signature("course_solve", args), "c",
                     solve=Solve(tuple(lay.a + mu), K, tuple(rhs_k), definite=False))
            c_source = "#include <math.h>\n\n" + c.source
            saddle_fun = compiled_solve(
                c_source, "course_solve", nx=len(q) + len(u),
                nr=len(lay.r), np_=len(lay.p), outputs=(len(q) + len(u), len(z)),
                fallback=saddle_fun)
            chosen = "c"
        kernel = {"build": lambda: _compile(args, kernel_exprs, "kernel")[0]}
    else:
        saddle_fun = None
        kernel, ops = _compile(args, kernel_exprs, "kernel")
    # residuals and projection need neither inputs nor unknowns
    pargs = (("t", lay.t), ("x", lay.x), ("p", lay.p))
    residual, _ = _compile(pargs, lay.sub(res, "the constraints"))
    vel = phid.col_join(g)
    G = vel.jacobian(u) if len(vel) else sp.zeros(0, len(u))
    c = vel - G * u if len(vel) else sp.zeros(0, 1)
    Phi_q = phi.jacobian(q) if mh else sp.zeros(0, len(q))
    proj_parts = [lay.sub(m, "the constraints") for m in (phi, Phi_q, G, c)]
    sizes = [len(m) for m in proj_parts]
    flat, _ = _compile(pargs, sp.Matrix.vstack(
        *[m.reshape(len(m), 1) for m in proj_parts if len(m)]) if sum(sizes) else sp.zeros(0, 1))

    def projector(t, x, p, _f=flat, _s=sizes):
        vals = _f(t, x, p) if sum(_s) else []
        out, k = [], 0
        for s in _s:
            out.append(vals[k:k + s])
            k += s
        return out

    energy_fun = None
    if energy is not None:
        T, V = energy
        tv, _ = _compile((("x", lay.x), ("p", lay.p)), lay.sub(sp.Matrix([T, V]), "the energies"))

        def energy_fun(x, p, _tv=tv):
            xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
            T_, V_ = _tv(xl, list(p))
            return float(T_), float(V_)
    extra = pc["outputs"]
    extra_fun = None
    if extra:
        extra_fun, _ = _compile(targs + (("a", lay.a), ("z", lay.z)),
                                lay.sub(sp.Matrix([sp.sympify(e) for e in extra.values()]),
                                        "the outputs"))
    plain = lambda items: _names(items)
    residual_names = ([f"phi{i + 1}" for i in range(mh)] + [f"phi{i + 1}_dot" for i in range(mh)]
                      + [f"g{i + 1}" for i in range(mn)])
    given_ops = int(sum(sp.count_ops(e) for e in list(E) + list(qdot) + list(phi) + list(g)))
    return StateSpace(
        name=name, n=len(u), nq=len(q), state_names=plain(list(q) + list(u)),
        parameter_names=[s.name for s in parameters], input_names=plain(pc["inputs"]),
        unknown_names=plain(z), residual_names=residual_names, stabilization=stabilization,
        alpha=alpha, projection_interval=interval,
        operations={"equations": given_ops, "generated": ops}, energy=energy_fun,
        _kernel=kernel, _residual=residual, _projector=projector,
        _rows={"nz": nz, "ne": ne, "mh": mh, "nc": mh + mn},
        _zero_inputs=[0.0] * len(pc["inputs"]), extra_names=list(extra), _extra=extra_fun,
        _fast=_unrolled_solver(nz, len(q)) if 0 < nz <= _UNROLL_MAX else None,
        _saddle=saddle_fun, source=source, backend=chosen, c_source=c_source,
        _defaults={str(k.name if isinstance(k, sp.Symbol) else k): float(v)
                   for k, v in (defaults or {}).items()})

