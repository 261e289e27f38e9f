"""Linear models about an equilibrium: ``x' = A x + B r``, ``y = C x + D r``, symbolic and numeric.

:func:`linearize` takes a catalogue :class:`~course_lib.models.Model` (or an
:class:`~course_lib.eom.EOM`), an equilibrium configuration and the inputs held there, and returns
a :class:`Linearization`: the numeric ``A, B, C, D`` at the parameter values, the names of the
states ``x = [q, q']``, inputs and outputs, and (computed on first use) the same matrices as SymPy
expressions in the parameters. :func:`to_control` hands it to the Python Control Systems Library
(``control.StateSpace``) for LQR, pole placement and simulation of the linear loop.

How. With ``M(q) u' = F(q, u, r)`` and ``q' = G(q, u)``, the lower blocks are
``M0^-1 (dF/dq - dM/dq a0)`` and ``M0^-1 dF/du``, ``M0^-1 dF/dr`` (``a0 = M0^-1 F0`` vanishes at
an equilibrium): the Jacobians of ``F`` are taken symbolically, the equilibrium is substituted
(``sin(pi) = 0`` then simplifies by itself) and only then is anything inverted -- numerically
for ``A, B``, symbolically (LU) for :attr:`Linearization.symbolic`. SymPy's own
``KanesMethod.linearize`` does the same in general form; it is used in the tests as the
independent reference, not here, because it returns a tuple whose shape depends on a flag and
works on the speeds rather than the course's ``[q, q']``.

The complex-step derivative :func:`complex_step_jacobian` (``f'(x) = Im f(x + ih) / h`` with
``h = 1e-20``: exact to rounding, no cancellation) is the vectorised one the answer checks use on
their sample points; ``linearize(..., method="complex-step")`` applies it to the generated
right-hand side evaluated in complex arithmetic, an independent numeric route to ``A, B``.

What this module does not do: controller design (python-control, and later
:mod:`course_lib.control`) or checking a student's linearization (:mod:`course_lib.check`).
"""
from __future__ import annotations

import cmath
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from .symbols import to_plain

__all__ = ["linearize", "Linearization", "SymbolicLinearization", "to_control",
           "complex_step_jacobian", "METHODS", "LinearizationError"]

METHODS = ("symbolic", "complex-step")
_H = 1e-20


class LinearizationError(ValueError):
    """A linearization that cannot be formed as asked; the message says what to change."""


def complex_step_jacobian(fun, env, names, *, h=_H):
    """Derivatives of ``fun`` with respect to the entries ``names`` of ``env``, by complex steps.

    Parameters
    ----------
    fun : callable
        ``fun(env) -> array (k, N)``, evaluated in complex arithmetic (NumPy functions, no
        ``abs`` or comparisons on the perturbed values).
    env : dict of str to array (N,)
        The point(s) of evaluation; N independent samples are differentiated at once.
    names : sequence of str
        The entries of ``env`` to differentiate with respect to.
    h : float
        The complex step (1e-20: the derivative is exact to rounding, there is no subtraction).

    Returns
    -------
    ndarray (k, len(names), N)
        ``J[i, j, s] = d fun_i / d env[names[j]]`` at sample ``s``.

    Examples
    --------
    >>> import numpy as np
    >>> f = lambda e: np.stack([np.sin(e["a"]) * e["b"], e["a"] ** 2])
    >>> J = complex_step_jacobian(f, {"a": np.array([0.0, 1.0]), "b": np.array([2.0, 3.0])},
    ...                           ["a", "b"])
    >>> (np.round(J[:, :, 1], 12) + 0.0).tolist()      # at a = 1, b = 3
    [[1.620906917604, 0.841470984808], [2.0, 0.0]]
    """
    names = list(names)
    if not names:
        raise LinearizationError("give at least one name to differentiate with respect to.")
    missing = [n for n in names if n not in env]
    if missing:
        raise LinearizationError(f"{missing} are not in the environment; it has {sorted(env)}.")
    base = {k: np.asarray(v, dtype=complex) for k, v in env.items()}
    size = {v.shape[-1] for v in base.values() if v.ndim}
    if len(size) > 1:
        raise LinearizationError(f"the environment's arrays have different lengths {sorted(size)}.")
    N = size.pop() if size else 1
    base = {k: np.broadcast_to(v, (N,)) for k, v in base.items()}
    # every perturbation in one vectorised call: blocks side by side along the sample axis
    stacked = {k: np.concatenate([v + 1j * h if k == name else v for name in names])
               for k, v in base.items()}
    with np.errstate(all="ignore"):
        values = np.asarray(fun(stacked))
    parts = np.split(values, len(names), axis=-1)
    return np.stack([np.imag(p) / h for p in parts], axis=1)


@dataclass(frozen=True)
class SymbolicLinearization:
    """``A, B, C, D`` as SymPy matrices in the parameters, and the mass matrix at the equilibrium."""

    A: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix
    D: sp.Matrix
    mass_matrix: sp.Matrix


@dataclass(eq=False)
class Linearization:
    """``x' = A x + B r``, ``y = C x + D r`` about ``(x0, r0)`` (deviations from them).

    Attributes
    ----------
    A, B, C, D : ndarray
        ``(nx, nx)``, ``(nx, m)``, ``(ny, nx)``, ``(ny, m)`` at :attr:`parameters`.
    state_names, input_names, output_names : tuple of str
        ``x = [q, q']`` by plain name (``theta1``, ..., ``theta1_dot``, ...).
    x0, r0 : ndarray
        The equilibrium state and inputs.
    parameters : dict of str to float
    is_equilibrium : bool
        Whether ``x0, r0`` is one (``|q''| < 1e-9`` there); the linearization is still the
        Jacobian when it is not.
    method : str
        How ``A, B`` were computed (see :data:`METHODS`).
    symbolic : SymbolicLinearization
        The same matrices in the parameters (computed on first use; symbolic inversion of the
        mass matrix at the equilibrium).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    x0: np.ndarray
    r0: np.ndarray
    parameters: dict
    is_equilibrium: bool
    method: str
    _parts: object = field(default=None, repr=False)

    @cached_property
    def symbolic(self) -> SymbolicLinearization:
        return self._parts.symbolic()

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A`` (the poles), sorted by real part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(ev.real, kind="stable")]


# --- building blocks ------------------------------------------------------------------------
def _plain(x):
    return str(to_plain(x))


def _equilibrium(eom, equilibrium):
    q = [_plain(v) for v in eom.q]
    values = [sp.S.Zero] * len(q)
    if isinstance(equilibrium, dict):
        for key, v in equilibrium.items():
            name = _plain(key) if isinstance(key, sp.Basic) else str(key)
            if name not in q:
                raise LinearizationError(f"the equilibrium names {name!r}, which is not a "
                                         f"coordinate of the model ({', '.join(q)}).")
            values[q.index(name)] = v
    elif equilibrium is not None:
        values = list(np.atleast_1d(np.asarray(equilibrium, dtype=object)))
        if len(values) != len(q):
            raise LinearizationError(f"the equilibrium has {len(values)} values for the "
                                     f"{len(q)} coordinates ({', '.join(q)}).")
    return [_number(v, "the equilibrium") for v in values]


def _number(v, what):
    if isinstance(v, (float, np.floating)) and np.isfinite(v):
        k = float(v) / np.pi          # np.pi from a student: exactly sp.pi, so sin(pi) is 0
        if abs(k - round(k)) < 1e-12:
            return sp.pi * int(round(k))
    try:
        value = sp.sympify(v)
    except (sp.SympifyError, TypeError):
        raise LinearizationError(f"{what} must hold numbers (e.g. sp.pi or 3.14), got {v!r}.") \
            from None
    if value.free_symbols or not value.is_number:
        raise LinearizationError(f"{what} must hold numbers, got {value}; give values, not "
                                 "symbols.")
    return value


class _Parts:
    """Jacobians of the equations at the equilibrium, in plain symbols (x, r replaced)."""

    def __init__(self, eom, params, q0, r0, outputs):
        self.eom, self.params = eom, list(params)
        nq, n, m = len(eom.q), eom.n, len(eom.inputs)
        self.nq, self.n, self.m = nq, n, m
        xs = [sp.Dummy(_plain(v)) for v in list(eom.q) + list(eom.u)]
        rs = [sp.Dummy(_plain(v)) for v in eom.inputs]
        acc = [sp.Dummy(_plain(v)) for v in eom.udot]
        sub = dict(zip(eom.udot, acc, strict=True))
        sub.update(zip(eom.u, xs[nq:], strict=True))      # rates before coordinates (xreplace
        sub.update(zip(eom.q, xs[:nq], strict=True))      # matches the largest node first)
        sub.update(zip(eom.inputs, rs, strict=True))
        self.point = dict(zip(xs, list(q0) + [sp.S.Zero] * n, strict=True))
        self.point.update(zip(rs, r0, strict=True))
        at = lambda e: sp.Matrix(e).xreplace(self.point)
        M = eom.mass_matrix.xreplace(sub)
        F = eom.forcing.xreplace(sub)
        G = eom.qdot.xreplace(sub)
        self.M0, self.F0 = at(M), at(F)
        self.Fx, self.Fr = at(F.jacobian(xs)), at(F.jacobian(rs)) if m else sp.zeros(n, 0)
        self.Gx, self.Gr = at(G.jacobian(xs)), at(G.jacobian(rs)) if m else sp.zeros(nq, 0)
        # dM/dq_k a0, as the matrix whose column k is (dM/dq_k) a0: needs a0, so kept per k
        self.dM = [at(M.diff(x)) for x in xs[:nq]]
        self.static = all(sp.sympify(f).is_zero for f in self.F0)
        h = sp.Matrix([sp.sympify(e) for e in outputs.values()]).xreplace(sub) if outputs else \
            sp.zeros(0, 1)
        self.Hx, self.Hr = at(h.jacobian(xs)), at(h.jacobian(rs)) if m else sp.zeros(len(h), 0)
        self.Ha = at(h.jacobian(acc))
        self.acc = acc   # Hx may still hold the accelerations (R_x = ... q'' cos q): set to a0

    def numeric(self, p):
        """``(A, B, C, D, a0)`` at parameter vector ``p``."""
        from .codegen import Signature, emit, vector
        vals = {}

        def run(mats, args, values):
            mats = {k: v for k, v in mats.items() if 0 not in sp.Matrix(v).shape}
            if not mats:
                return
            fn = emit(mats, Signature("parts", args)).function()
            out = fn(*values)
            vals.update(zip(mats, out if len(mats) > 1 else (out,), strict=True))
        get = lambda k, shape: np.asarray(vals[k], float).reshape(shape) if k in vals else \
            np.zeros(shape)
        n, nq, m = self.n, self.nq, self.m
        nx, ny = nq + n, self.Hx.shape[0]
        mats = {"M0": self.M0, "F0": list(self.F0), "Fx": self.Fx, "Fr": self.Fr, "Gx": self.Gx,
                "Gr": self.Gr}
        mats.update({f"dM{k}": d for k, d in enumerate(self.dM)})
        run(mats, (vector("p", self.params),), (list(p),))
        M0 = get("M0", (n, n))
        a0 = np.linalg.solve(M0, get("F0", (n,)))
        if ny:
            run({"Hx": self.Hx, "Hr": self.Hr, "Ha": self.Ha},
                (vector("p", self.params), vector("a", self.acc)), (list(p), a0.tolist()))
        Fx = get("Fx", (n, nx))
        for k in range(nq):
            Fx[:, k] -= get(f"dM{k}", (n, n)) @ a0
        A = np.vstack([get("Gx", (nq, nx)), np.linalg.solve(M0, Fx)])
        B = np.vstack([get("Gr", (nq, m)), np.linalg.solve(M0, get("Fr", (n, m)))])
        Ha = get("Ha", (ny, n))
        C = get("Hx", (ny, nx)) + Ha @ A[nq:]
        D = get("Hr", (ny, m)) + Ha @ B[nq:]
        return A, B, C, D, a0

    def symbolic(self):
        nq = self.nq
        Fx = sp.Matrix(self.Fx)
        a0 = sp.zeros(self.n, 1)
        if not self.static:
            a0 = self.M0.LUsolve(self.F0)
            for k in range(nq):
                Fx[:, k] = Fx[:, k] - self.dM[k] * a0
        at_a0 = dict(zip(self.acc, a0, strict=True))
        A = sp.Matrix.vstack(self.Gx, self.M0.LUsolve(Fx))
        B = sp.Matrix.vstack(self.Gr, self.M0.LUsolve(self.Fr)) if self.m else \
            sp.zeros(A.shape[0], 0)
        Hx, Hr, Ha = (X.xreplace(at_a0) for X in (self.Hx, self.Hr, self.Ha))
        C = Hx + Ha * A[nq:, :]
        D = Hr + Ha * B[nq:, :] if self.m else sp.zeros(Hx.shape[0], 0)
        # at an equilibrium the entries are rational in the parameters: cancel makes them
        # readable; elsewhere (sin(0.5) floats everywhere) cancel costs minutes, so not there
        small = lambda e: sp.cancel(e) if self.static and sp.count_ops(e) < 400 else e
        simp = lambda X: X.applyfunc(small)
        return SymbolicLinearization(simp(A), simp(B), simp(C), simp(D), self.M0)


def _outputs(model, eom, outputs):
    """name -> expression (functions of time) of the requested outputs."""
    q, u = list(eom.q), list(eom.u)
    states = {_plain(v): v for v in q + u}
    declared = dict(model.outputs) if model is not None else {}
    if outputs is None:
        return {_plain(v): v for v in q}
    if isinstance(outputs, str) and outputs == "state":
        return dict(states)
    if isinstance(outputs, dict):
        return {str(k): sp.sympify(v) for k, v in outputs.items()}
    if isinstance(outputs, str):
        outputs = [outputs]
    out = {}
    for name in outputs:
        name = _plain(name) if isinstance(name, sp.Basic) else str(name)
        if name in states:
            out[name] = states[name]
        elif name in declared:
            out[name] = declared[name]
        else:
            known = list(states) + list(declared)
            raise LinearizationError(f"{name!r} is neither a state nor a declared output of the "
                                     f"model; choose from {', '.join(known)}, or give a dict "
                                     "{name: expression}.")
    return out


def _parameter_vector(model, eom, p):
    names = [s.name for s in eom.parameters] if model is None else model.parameter_names
    if model is not None and (p is None or isinstance(p, dict)):
        return model.parameter_values(p or {}), names
    if p is None:
        raise LinearizationError(f"these equations have no default parameter values: give "
                                 f"p={{...}} for {', '.join(names) or 'no parameters'}.")
    if isinstance(p, dict):
        given = {(k.name if isinstance(k, sp.Symbol) else str(k)): float(v) for k, v in p.items()}
        missing = [n for n in names if n not in given]
        if missing:
            raise LinearizationError(f"give values for the parameters {missing}.")
        return np.array([given[n] for n in names]), names
    arr = np.asarray(p, dtype=float).ravel()
    if arr.size != len(names):
        raise LinearizationError(f"p has {arr.size} entries for the {len(names)} parameters "
                                 f"({', '.join(names)}).")
    return arr, names


def _complex_step_ab(model, eom, params, x0, r0, p):
    """``A, B`` by complex steps through the generated right-hand side in complex arithmetic."""
    from .codegen import _Prepared, python_namespace
    prep = _Prepared(eom, params)
    xdot, solve = prep.rhs_parts()
    ns = python_namespace()
    ns.update({k: getattr(cmath, k) for k in dir(cmath) if not k.startswith("_")})
    # unroll=0: NumPy's solve, which (unlike the unrolled LDL^T's pivot test) takes complex values
    rhs = prep.emit(xdot, "rhs", solve=solve, unroll=0).function(ns)
    nx, m = len(x0), len(r0)
    names = [f"x{i}" for i in range(nx)] + [f"r{j}" for j in range(m)]
    env = {k: np.array([v]) for k, v in zip(names, list(x0) + list(r0), strict=True)}

    def fun(e):
        N = len(e[names[0]])
        out = np.empty((nx, N), dtype=complex)
        for s in range(N):
            x = [e[f"x{i}"][s] for i in range(nx)]
            r = [e[f"r{j}"][s] for j in range(m)]
            out[:, s] = rhs(0.0, x, r if m else None, list(p))
        return out
    J = complex_step_jacobian(fun, env, names)[:, :, 0]
    return J[:, :nx], J[:, nx:]


def linearize(system, equilibrium=None, inputs0=None, *, outputs=None, p=None,
              method="symbolic") -> Linearization:
    """Linearize a model's equations about an equilibrium configuration (at rest).

    Parameters
    ----------
    system : Model or EOM
    equilibrium : dict or sequence, optional
        The coordinates there, by name (``{"theta1": sp.pi}``, others 0) or all in order; the
        speeds are zero. Default: every coordinate 0.
    inputs0 : sequence, optional
        The inputs held there (default zero).
    outputs : None, "state", list of str or dict, optional
        ``y``: default the coordinates (what encoders measure); ``"state"`` the whole state; names
        of states or of the model's declared outputs (``"R_y"``, ``"i_m"``); or a dict
        ``{name: expression}``. Outputs may depend on the accelerations.
    p : dict or sequence, optional
        Parameter values (default the model's defaults; required for a bare EOM).
    method : {"symbolic", "complex-step"}
        How the numeric ``A, B`` are computed: symbolic Jacobians evaluated at ``p`` (exact), or
        complex-step derivatives of the generated right-hand side. ``C, D`` are always symbolic.

    Returns
    -------
    Linearization

    Examples
    --------
    The single pendulum hanging and upright: ``theta'' = -+ m g a / (I + m a^2) theta``.

    >>> import numpy as np, sympy as sp, course_lib as cl
    >>> model = cl.single_pendulum()
    >>> down = cl.linearize(model)
    >>> up = cl.linearize(model, {"theta": sp.pi})
    >>> down.state_names, down.output_names
    (('theta', 'theta_dot'), ('theta',))
    >>> k = 0.5 * 9.81 * 0.18 / (0.0075 + 0.5 * 0.18**2)     # m g a / (I + m a^2)
    >>> bool(np.isclose(down.A[1, 0], -k) and np.isclose(up.A[1, 0], k))
    True
    >>> up.symbolic.A
    Matrix([
    [                  0, 1],
    [a*g*m/(I + a**2*m), 0]])
    """
    if method not in METHODS:
        raise LinearizationError(f"method must be one of {', '.join(METHODS)}, not {method!r}.")
    from .codegen import _as_eom
    model, eom = _as_eom(system)
    q0 = _equilibrium(eom, equilibrium)
    m = len(eom.inputs)
    if inputs0 is None:
        r0 = [sp.S.Zero] * m
    else:
        r0 = list(np.atleast_1d(np.asarray(inputs0, dtype=object)))
        if len(r0) != m:
            raise LinearizationError(f"inputs0 has {len(r0)} values for the {m} inputs "
                                     f"({', '.join(_plain(r) for r in eom.inputs) or 'none'}).")
        r0 = [_number(v, "inputs0") for v in r0]
    pvec, pnames = _parameter_vector(model, eom, p)
    params = [s.symbol for s in model.parameters] if model is not None else list(eom.parameters)
    outs = _outputs(model, eom, outputs)
    parts = _Parts(eom, params, q0, r0, outs)
    A, B, C, D, a0 = parts.numeric(pvec)
    x0 = np.array([float(v) for v in q0] + [0.0] * eom.n)
    r0n = np.array([float(v) for v in r0])
    if method == "complex-step":
        A, B = _complex_step_ab(model, eom, params, x0, r0n, pvec)
    return Linearization(A, B, C, D, tuple(_plain(v) for v in list(eom.q) + list(eom.u)),
                         tuple(_plain(r) for r in eom.inputs), tuple(outs), x0, r0n,
                         dict(zip(pnames, map(float, pvec), strict=True)),
                         bool(np.all(np.abs(a0) < 1e-9)), method, parts)


def to_control(lin: Linearization, *, name=None):
    """The linearization as a ``control.StateSpace`` with its state, input and output names.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> sys = cl.linear.to_control(cl.linearize(cl.single_pendulum(torque=True), {"theta": sp.pi}))
    >>> sys.state_labels, sys.input_labels
    (['theta', 'theta_dot'], ['tau'])
    """
    import control
    if not isinstance(lin, Linearization):
        raise TypeError(f"to_control needs a Linearization from cl.linearize(...), got "
                        f"{type(lin).__name__}.")
    kw = {} if name is None else {"name": name}
    return control.ss(lin.A, lin.B, lin.C, lin.D, states=list(lin.state_names),
                      inputs=list(lin.input_names) or None, outputs=list(lin.output_names), **kw)
