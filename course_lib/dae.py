"""Second-order equations with algebraic unknowns: the symbolic reduction and the raw DAE route.

A :class:`DAESystem` is what the stage 07 seed paper starts from: second-order equations of
motion ``E(q, q', q'', z, r, t) = 0`` written body by body (Newton-Euler), in which the reaction
forces ``z`` are unknowns beside the accelerations ``q''``. Two routes from there:

* :func:`reduce` -- the paper's method: eliminate symbolically. ``E`` is linear in ``w = [q'';
  z]``, ``A(q, q') w = b(q, q', r, t)``; the rows split into the ones that hold no unknown
  (``system0`` in the paper) and the ones that do (``system1``); the unknowns are solved from
  ``system1`` in terms of the accelerations, substituted into ``system0``, and the accelerations
  solved from what results: the canonical explicit form ``x' = f(t, x, r)`` with ``x = [q, q']``
  and the unknowns as explicit outputs ``z(t, x, r)``. Every solve is SymPy's (``linsolve`` on
  the sparse linear system), so the sizes of the intermediates are reported
  (:attr:`Reduction.sizes`, ``sympy.count_ops``);
* :func:`solve_dae` -- the raw system handed to a real DAE solver, SUNDIALS IDA through
  ``casadi`` (variable order BDF with Newton iterations on the residual ``E``, in which the
  unknowns are algebraic variables), to compare with the reduced form; and
  :func:`naive_explicit` -- the faulty intuitive step of handing the raw DAE to an explicit ODE
  solver: the unknowns frozen at their initial values, as if they were states without dynamics.

What this module does not do: constrained equations with multipliers and drift stabilization
(:mod:`course_lib.statespace`, which solves the same kind of linear system numerically at every
call), fixed-step integration (:mod:`course_lib.simulate`, :mod:`course_lib.solvers`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp

from .symbols import t as _t, to_plain

__all__ = ["DAESystem", "Reduction", "DAEError", "reduce", "solve_dae", "DAEResult",
           "naive_explicit"]


class DAEError(ValueError):
    """Equations that cannot be reduced or solved as given; the message says why."""


@dataclass(frozen=True, eq=False)
class DAESystem:
    """Second-order equations ``E(q, q', q'', z, r, t) = 0`` with algebraic unknowns ``z``.

    Attributes
    ----------
    equations : sympy.Matrix, shape (len(q) + len(z), 1)
        The residuals, linear in the accelerations ``q''`` and the unknowns ``z``.
    q : sympy.Matrix
        Coordinates (functions of t); the state is ``x = [q, q']``.
    unknowns : sympy.Matrix
        Algebraic unknowns (reaction forces, functions of t).
    inputs : sympy.Matrix
        Inputs ``r`` (functions of t).
    parameters : tuple of sympy.Symbol
        Order of the parameter vector ``p``.
    defaults : dict
        Default parameter values by name.
    name : str
    """

    equations: sp.Matrix
    q: sp.Matrix
    unknowns: sp.Matrix
    inputs: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))
    parameters: tuple = ()
    defaults: dict = field(default_factory=dict)
    name: str = ""

    @property
    def accelerations(self) -> list:
        return [qi.diff(_t, 2) for qi in self.q]

    @property
    def rates(self) -> list:
        return [qi.diff(_t) for qi in self.q]

    def statespace(self, **options):
        """The same elimination done numerically at every call (:func:`course_lib.statespace`,
        an LU of the linear system): what to use when the symbolic solve grows too large."""
        from .statespace import statespace
        options.setdefault("stabilization", None)
        return statespace(list(self.equations), self.q, self.rates, unknowns=list(self.unknowns),
                          inputs=list(self.inputs), parameters=self.parameters,
                          defaults=self.defaults, name=self.name, **options)


@dataclass(frozen=True, eq=False)
class Reduction:
    """The explicit form of a :class:`DAESystem`, step by step.

    Attributes
    ----------
    accelerations : list
        ``q''`` (functions of t).
    explicit : sympy.Matrix
        ``q''`` in terms of ``t, q, q', r`` and the parameters: with ``x = [q, q']``, the
        right-hand side ``x' = [q', explicit]``.
    unknowns : sympy.Matrix
        The unknowns ``z`` in terms of ``t, q, q', r`` and the parameters.
    unknowns_of_accelerations : sympy.Matrix
        The unknowns solved from ``system1`` alone, in terms of the accelerations ``q''`` as
        well (much smaller than :attr:`unknowns`; what generated outputs compute once the
        accelerations are known).
    system0, system1 : list of int
        Rows of the equations without unknowns (the dynamics) and with them.
    sizes : dict
        ``sympy.count_ops`` of each stage: ``"equations"``, ``"unknowns in accelerations"``
        (``z`` solved from ``system1``), ``"system0 substituted"``, ``"explicit"`` and
        ``"unknowns"`` (final), ``"cse"`` (explicit form and unknowns after common
        subexpression elimination, what generated code computes).
    """

    accelerations: list
    explicit: sp.Matrix
    unknowns: sp.Matrix
    system0: list
    system1: list
    sizes: dict
    unknowns_of_accelerations: sp.Matrix = None
    dae: DAESystem = None

    def eom(self):
        """The explicit form as an :class:`~course_lib.eom.EOM` (unit mass matrix, forcing the
        explicit accelerations), for :func:`course_lib.codegen.numeric` and
        :func:`course_lib.simulate`."""
        from .eom import EOM
        d = self.dae
        n = len(self.accelerations)
        return EOM(sp.eye(n), sp.Matrix(self.explicit), d.q, inputs=list(d.inputs),
                   parameters=list(d.parameters), name=d.name or "reduced DAE")


def _ops(exprs):
    return int(sum(sp.count_ops(e) for e in exprs))


def reduce(dae: DAESystem) -> Reduction:
    """Eliminate the unknowns symbolically: the canonical explicit form of a :class:`DAESystem`.

    The result is cached per process by the equations, coordinates and unknowns (the same
    system reduced twice costs one elimination).

    Raises
    ------
    DAEError
        When the counts do not match, the equations are not linear in the accelerations and
        unknowns, or the linear system is singular (the unknowns are not fixed by the
        equations).

    Examples
    --------
    A cart (mass ``m``, position ``x``) carrying a pendulum (length ``l``, mass ``m_p`` at the
    tip, angle ``theta`` from the downward vertical), written body by body with the rod's
    tension ``T`` as the unknown:

    >>> import sympy as sp
    >>> from sympy.physics.mechanics import dynamicsymbols
    >>> from course_lib.dae import DAESystem, reduce
    >>> x, th, T = dynamicsymbols("x theta T")
    >>> m, mp, l, g, t = sp.symbols("m m_p l g t")
    >>> px, py = x + l * sp.sin(th), -l * sp.cos(th)       # the pendulum's mass
    >>> eqs = [m * x.diff(t, 2) - T * sp.sin(th),          # cart: the rod pulls it
    ...        mp * px.diff(t, 2) + T * sp.sin(th),        # pendulum mass, x and y
    ...        mp * py.diff(t, 2) - T * sp.cos(th) + mp * g]
    >>> red = reduce(DAESystem(sp.Matrix(eqs), sp.Matrix([x, th]), sp.Matrix([T])))
    >>> red.system1, red.system0              # T from the cart's equation, then the others
    ([0], [1, 2])
    >>> sp.simplify(red.unknowns[0])
    m*m_p*(g*cos(theta(t)) + l*Derivative(theta(t), t)**2)/(m + m_p*sin(theta(t))**2)
    """
    if not isinstance(dae, DAESystem):
        raise TypeError(f"reduce needs a DAESystem, got {type(dae).__name__}; build one with "
                        "DAESystem(equations, q, unknowns) or course_lib.models.vehicle_dae(model).")
    E = sp.Matrix(dae.equations)
    acc = dae.accelerations
    z = list(dae.unknowns)
    if len(E) != len(acc) + len(z):
        raise DAEError(f"{len(E)} equations for {len(acc)} accelerations and {len(z)} unknowns "
                       f"({', '.join(_names(z)) or 'none'}): give one equation per coordinate "
                       "and one per unknown.")
    key = (sp.ImmutableMatrix(E), sp.ImmutableMatrix(dae.q), sp.ImmutableMatrix(z))
    done = _REDUCED.get(key)
    if done is None:
        done = _REDUCED[key] = _reduce(E, acc, z, dae)
        while len(_REDUCED) > _REDUCED_MAX:
            _REDUCED.pop(next(iter(_REDUCED)))
    return replace(done, dae=dae)


# the same equations are reduced once per process (a vehicle's outputs and a notebook's own
# cl.dae.reduce(vehicle_dae(car)) share one symbolic elimination); oldest entries dropped first
_REDUCED: dict = {}
_REDUCED_MAX = 16


def _reduce(E, acc, z, dae):
    w = list(acc) + list(z)
    A = E.jacobian(w)
    if any(A.has(x) for x in w):
        raise DAEError("the equations are not linear in the accelerations and the unknowns; "
                       "write them as A(q, q') [q''; z] = b.")
    sizes = {"equations": _ops(E)}
    zs = [sp.Dummy(f"z{i}") for i in range(len(z))]
    E = E.xreplace(dict(zip(z, zs, strict=True)))
    # system1: rows whose z-columns are independent (chosen at a random numeric point),
    # as many as unknowns; system0: the others, one per acceleration
    Az = A[:, len(acc):]
    Az_num = _numeric_matrix(Az, np.random.default_rng(0))
    system1, rank = [], 0
    for i in range(len(E)):
        if np.linalg.matrix_rank(Az_num[system1 + [i]], tol=1e-9) > rank:
            system1.append(i)
            rank += 1
    if rank < len(z):
        raise DAEError(f"the equations fix only {rank} of the {len(z)} unknowns "
                       f"({', '.join(_names(z))}): the unknowns are not determined (statically "
                       "indeterminate); add the equations that fix them.")
    system0 = [i for i in range(len(E)) if i not in system1]
    z_of_acc = _linear_solve([E[i] for i in system1], zs)
    sizes["unknowns in accelerations"] = _ops(z_of_acc)
    sub = dict(zip(zs, z_of_acc, strict=True))
    E0 = [sp.expand(E[i].xreplace(sub)) for i in system0]
    sizes["system0 substituted"] = _ops(E0)
    accs = [sp.Dummy(f"a{i}") for i in range(len(acc))]
    E0 = [e.xreplace(dict(zip(acc, accs, strict=True))) for e in E0]
    explicit = _linear_solve(E0, accs)
    sizes["explicit"] = _ops(explicit)
    back = dict(zip(acc, explicit, strict=True))
    unknowns = [e.xreplace(back) for e in z_of_acc]
    sizes["unknowns"] = _ops(unknowns)
    reps, red = sp.cse(list(explicit) + unknowns)
    sizes["cse"] = _ops([e for _, e in reps]) + _ops(red)
    return Reduction(accelerations=list(acc), explicit=sp.Matrix(explicit),
                     unknowns=sp.Matrix(unknowns), system0=system0, system1=system1,
                     sizes=sizes, dae=dae,
                     unknowns_of_accelerations=sp.Matrix(z_of_acc).xreplace(
                         dict(zip(accs, acc, strict=True))))


def _names(items):
    return [str(to_plain(x)) for x in items]


def _numeric_matrix(M, rng):
    """``M`` at random values of its symbols and functions of time (to choose pivot rows)."""
    from sympy.core.function import AppliedUndef
    atoms = list(M.atoms(AppliedUndef)) + list(M.atoms(sp.Derivative))
    vals = {a: float(rng.uniform(0.2, 0.9)) for a in atoms}
    Mn = M.xreplace(vals)
    vals = {s: float(rng.uniform(0.5, 1.5)) for s in Mn.free_symbols}
    return np.array(Mn.xreplace(vals).evalf(), dtype=float)


def _linear_solve(eqs, unknowns):
    """The unique solution of linear equations in ``unknowns`` (SymPy's linsolve), simplified
    only by cancelling trivial structure."""
    A, b = sp.linear_eq_to_matrix(eqs, unknowns)
    sol = A.LUsolve(b)
    return [sp.together(sp.expand(e)) for e in sol]


# --- the raw DAE route ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DAEResult:
    """A run of the raw DAE by SUNDIALS IDAS (through casadi).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
    x : numpy.ndarray, shape (N, 2 len(q))
        The differential states ``[q, q']``.
    accelerations : numpy.ndarray, shape (N, len(q))
    unknowns : numpy.ndarray, shape (N, len(z))
    cpu_time : float
        Process CPU time of the integration (s), building excluded.
    solver : str
    success : bool
    message : str
        The solver's complaint when it stopped early (``t[-1]`` is then the last time reached).
    """

    t: np.ndarray
    x: np.ndarray
    accelerations: np.ndarray
    unknowns: np.ndarray
    cpu_time: float
    solver: str
    success: bool
    message: str


def plain_layout(dae):
    """``((q, qd, a, z, r), E)``: the equations of ``dae`` in plain real symbols, one tuple per
    kind (coordinates, rates, accelerations, unknowns, inputs), in the order of ``dae``."""
    n, nz = len(dae.q), len(dae.unknowns)
    q = sp.symbols(f"q0:{n}", real=True)
    qd = sp.symbols(f"qd0:{n}", real=True)
    a = sp.symbols(f"a0:{n}", real=True)
    z = sp.symbols(f"z0:{nz}", real=True)
    r = sp.symbols(f"r0:{len(dae.inputs)}", real=True)
    m = dict(zip(dae.accelerations, a, strict=True))
    m.update(zip(dae.rates, qd, strict=True))
    m.update(zip(dae.q, q, strict=True))
    m.update(zip(dae.unknowns, z, strict=True))
    m.update(zip(dae.inputs, r, strict=True))
    E = sp.Matrix(dae.equations).xreplace(m)
    return (q, qd, a, z, r), E


def solve_dae(dae: DAESystem, x0, t_span, *, inputs=None, p=None, t_eval=None, rtol=1e-6,
              atol=1e-9, z0=None, max_num_steps=1_000_000) -> DAEResult:
    """Integrate the raw DAE with SUNDIALS IDAS (variable-order BDF, Newton on the residuals).

    The differential states are ``[q, q']``, the algebraic ones the accelerations and the
    unknowns; IDAS computes consistent initial algebraic values itself (``calc_ic``). Every
    step solves the nonlinear residual equations of all of them by Newton iterations with a
    Jacobian of the full residual: the cost the reduced form does not pay.

    Where it struggles: the algebraic variables need consistent initial values. ``z0`` is the
    guess of ``[q'', z]`` at ``t0`` (default zeros); from a poor guess IDAS' initial-condition
    calculation may fail (``IDA_LINESEARCH_FAIL``; for the vehicle from zeros at ``rtol =
    1e-9``), and then :attr:`DAEResult.success` is False with the solver's message. The reduced
    form has no such values to find: they are functions of the state.

    Examples
    --------
    >>> import numpy as np, sympy as sp
    >>> from sympy.physics.mechanics import dynamicsymbols
    >>> from course_lib.dae import DAESystem, solve_dae
    >>> x, F = dynamicsymbols("x F")          # a mass on a spring, the spring force unknown
    >>> t = sp.Symbol("t")
    >>> dae = DAESystem(sp.Matrix([x.diff(t, 2) - F, F + 4 * x]), sp.Matrix([x]),
    ...                 sp.Matrix([F]))
    >>> res = solve_dae(dae, [1.0, 0.0], (0.0, np.pi), t_eval=[np.pi], rtol=1e-10, atol=1e-12)
    >>> round(float(res.x[-1, 0]), 6), res.success    # cos(2 pi) = 1
    (1.0, True)
    """
    import time as _time
    try:
        import casadi as ca
    except ImportError:
        raise ImportError("solve_dae needs casadi (SUNDIALS IDAS): pip install casadi") from None
    (q, qd, a, z, r), E = plain_layout(dae)
    params = list(dae.parameters)
    n, nz = len(q), len(z)
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.size != 2 * n:
        raise ValueError(f"x0 has {x0.size} entries; it must have {2 * n}: [q, q'].")
    if p is None:
        missing = [s.name for s in params if s.name not in dae.defaults]
        if missing:
            raise ValueError(f"no default for the parameters {missing}: pass p=...")
        pv = np.array([dae.defaults[s.name] for s in params], dtype=float)
    elif isinstance(p, dict):
        pv = np.array([{**dae.defaults, **{str(k): v for k, v in p.items()}}[s.name]
                       for s in params], dtype=float)
    else:
        pv = np.asarray(p, dtype=float)
    rv = np.zeros(len(r)) if inputs is None else np.asarray(inputs, dtype=float).ravel()
    ps = [sp.Symbol(f"p{i}", real=True) for i in range(len(params))]
    E = E.xreplace(dict(zip(params, ps, strict=True)))
    fun = sp.lambdify([q, qd, a, z, r, ps], list(E),
                      modules=[{"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sqrt": ca.sqrt,
                                "exp": ca.exp, "atan": ca.atan}, "math"])
    X, Z = ca.SX.sym("x", 2 * n), ca.SX.sym("z", n + nz)
    P = ca.SX.sym("p", len(rv) + len(pv))
    Xl, Zl, Pl = ([v[i] for i in range(v.shape[0])] for v in (X, Z, P))
    alg = ca.vertcat(*fun(Xl[:n], Xl[n:], Zl[:n], Zl[n:], Pl[:len(rv)], Pl[len(rv):]))
    ode = ca.vertcat(X[n:], Z[:n])
    t0, t1 = (float(v) for v in t_span)
    grid = np.linspace(t0, t1, 101) if t_eval is None else np.asarray(t_eval, dtype=float)
    grid = grid[grid > t0]
    opts = dict(abstol=atol, reltol=rtol, max_num_steps=int(max_num_steps), calc_ic=True)
    F = ca.integrator("raw_dae", "idas", dict(x=X, z=Z, p=P, ode=ode, alg=alg), t0,
                      grid.tolist(), opts)
    start = _time.process_time()
    ok, msg = True, ""
    try:
        guess = np.zeros(n + nz) if z0 is None else np.asarray(z0, dtype=float).ravel()
        out = F(x0=x0, z0=guess, p=np.r_[rv, pv])
        xs, zs = np.array(out["xf"]).T, np.array(out["zf"]).T
        ts = grid
    except RuntimeError as exc:
        ok, msg = False, str(exc).splitlines()[-1]
        ts, xs, zs = grid[:0], np.zeros((0, 2 * n)), np.zeros((0, n + nz))
    cpu = _time.process_time() - start
    return DAEResult(t=ts, x=xs, accelerations=zs[:, :n], unknowns=zs[:, n:], cpu_time=cpu,
                     solver="IDAS (SUNDIALS, through casadi)", success=ok, message=msg)


def naive_explicit(dae: DAESystem, x0, t_span, *, inputs=None, p=None):
    """The faulty step: the raw DAE given to an explicit ODE solver as ``M(w) w' = F(w)``.

    With ``w = [q, q', z]`` the rows of the unknowns have no derivative: ``M`` is singular,
    there is no ``w' = M^{-1} F`` to hand to ``solve_ivp``. Raises :class:`DAEError` saying so
    (the cure: :func:`reduce` first, or a DAE solver, :func:`solve_dae`).
    """
    (q, qd, a, z, r), E = plain_layout(dae)
    n = len(q)
    w_dot = list(a) + list(sp.symbols(f"zd0:{len(z)}", real=True))
    # the residual written as M w' - F, w' = [q', q'', z']: the kinematics q' = qd on top
    M = sp.eye(n).row_join(sp.zeros(n, n + len(z))).col_join(
        sp.zeros(len(E), n).row_join(E.jacobian(w_dot)))
    x0 = np.asarray(x0, dtype=float).ravel()
    values = {s: float(v) for s, v in zip(list(q) + list(qd), x0, strict=True)}
    params = {s: float(dae.defaults.get(s.name, 1.0)) if p is None else float(p[s.name])
              for s in dae.parameters}
    Mn = np.array(M.xreplace(values).xreplace(params).xreplace(
        {s: 0.0 for s in list(z) + list(r)}).evalf(), dtype=float)
    rank = int(np.linalg.matrix_rank(Mn))
    if rank < Mn.shape[0]:
        raise DAEError(
            f"the raw DAE as M(w) w' = F(w) with w = [q, q', unknowns] has a singular M (rank "
            f"{rank} of {Mn.shape[0]}): the {len(z)} unknowns ({', '.join(_names(dae.unknowns))}) "
            "have no derivative in any equation, so an explicit ODE solver has no w' to step "
            "with. Eliminate them first (course_lib.dae.reduce, or DAESystem.statespace()) or "
            "use a DAE solver (course_lib.dae.solve_dae).")
    raise DAEError("the system has no algebraic unknowns: it is an ODE already.")
