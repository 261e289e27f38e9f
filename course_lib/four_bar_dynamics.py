"""Dynamics of the four-bar linkage: forward simulation, pin forces, inverse dynamics, statics.

Numeric, on top of the symbolic model :func:`course_lib.models.four_bar` and its constrained
equations (:attr:`course_lib.eom.EOM.augmented`, the loop cut at the pin ``B``)::

    M(q) q'' = forcing(q, q', tau) + Phi_q(q)^T lambda,      Phi(q) = 0

* :func:`numeric` -> :class:`FourBarDynamics`: the index-1 form (the constraint differentiated
  twice) solved for ``q''`` and ``lambda`` at every call, with the cures of drift of
  :mod:`course_lib.statespace` (Baumgarte, projection through :meth:`StateSpace.project
  <course_lib.statespace.StateSpace.project>`, or none). It has the ``rhs(t, x, r, p)`` /
  ``outputs`` interface of :class:`course_lib.codegen.NumericModel`, so
  :func:`course_lib.simulate` integrates it; its outputs are the model's: the multipliers, the
  pin forces at the four joints and the loop-closure residual.
* :func:`simulate` -- forward dynamics from a consistent state; it keeps the assembly branch it
  starts on and stops (a terminal event), with the time and configuration, where the linkage
  reaches a toggle position (there the branch would change).
* :func:`reduced_rhs` -- the explicit reduced form in ``x = [theta1, theta1']``: the dependent
  angles from the closed-form position analysis, ``M_r = N^T M N`` with ``N = dq/dtheta1``.
* :func:`inverse_dynamics` -- the crank torque (and multipliers, pin forces) for a prescribed
  crank motion; :func:`holding_torque` the static torque; :func:`equilibria` and
  :func:`small_oscillation` the rest positions and the linearized reduced model about them.

The forward dynamics are :func:`course_lib.statespace.statespace`'s (its generated, unrolled
LDL^T of the saddle-point system, the multipliers and the model's outputs): this module keeps
only what is four-bar specific (the toggle stop, the closed-form reduced form, inverse dynamics,
the holding torque, equilibria and small oscillations, pin forces through the model's outputs).

What this module does not do: kinematics (:mod:`course_lib.kinematics.four_bar`), symbolic
derivation (:mod:`course_lib.models.four_bar`, :mod:`course_lib.eom`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from . import codegen
from .constrained import augmented_form
from .eom import EOM
from .kinematics import four_bar as kin
from .simulate import SimulationError
from .statespace import STABILIZATIONS, statespace
from .simulate import simulate as _simulate
from .symbols import t as _t, to_plain


__all__ = ["FourBarDynamics", "numeric", "simulate", "reduced_rhs", "inverse_dynamics",
           "InverseDynamics", "holding_torque", "equilibria", "small_oscillation",
           "SmallOscillation", "TOGGLE"]

#: :attr:`course_lib.SimulationError.cause` of a run stopped at a toggle position.
TOGGLE = "toggle position"
_CONSISTENT = 1e-8     # m (position) and m/s (velocity): an initial state off by more is refused


def _check_model(model):
    from .models.base import Model
    if not isinstance(model, Model) or getattr(model.builder, "__name__", "") != "four_bar":
        raise TypeError(f"expected a model built by course_lib.four_bar(...), got "
                        f"{type(model).__name__}: {getattr(model, 'name', model)!r}.")
    return model


def _plain_args(model):
    names = [type(qi).__name__ for qi in model.q]
    q = [sp.Symbol(n) for n in names]
    qd = [sp.Symbol(n + "_dot") for n in names]
    qdd = [sp.Symbol(n + "_ddot") for n in names]
    r = [sp.Symbol(type(ri).__name__) for ri in model.inputs]
    return q, qd, qdd, r, [p.symbol for p in model.parameters]


def _tolist(v):
    return v.tolist() if isinstance(v, np.ndarray) else list(v)


class FourBarDynamics:
    """Numeric index-1 equations of a four-bar model, with constraint stabilization.

    Parameters
    ----------
    model : Model
        From :func:`course_lib.models.four_bar`.
    stabilization : {"baumgarte", "projection", None}
        The cure of constraint drift, as in :func:`course_lib.statespace.statespace`:
        ``phi'' + 2 alpha phi' + alpha^2 phi = 0`` in the right-hand side, a projection onto
        the constraint manifold between steps (done by :func:`course_lib.simulate` through
        :meth:`project`), or none (the loop slowly comes apart).
    alpha : float
        Baumgarte's gain (1/s): the residual decays critically damped with time constant 1/alpha.
    projection_interval : float
        Longest stretch (s) of an adaptive run between two projections.

    Attributes
    ----------
    n, nq : int
        3 speeds and 3 coordinates: ``x = [theta1, theta2, theta3, theta1', theta2', theta3']``.
    parameter_names, input_names, output_names : list of str
    source : str
        The generated source of the index-1 solve.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> dyn = fbd.numeric(cl.four_bar())
    >>> p = dyn.params()
    >>> x0 = dyn.initial_state(0.5, 0.0, branch="open", p=p)
    >>> qdd, lam = dyn.accelerations(0.0, x0, [0.0], p)
    >>> qdd.shape, lam.shape
    ((3,), (2,))
    """

    def __init__(self, model, *, stabilization="baumgarte", alpha=20.0, projection_interval=0.01):
        self.model = _check_model(model)
        if stabilization not in STABILIZATIONS:
            raise ValueError(f"stabilization must be one of {list(STABILIZATIONS)}, got "
                             f"{stabilization!r}: 'baumgarte' damps the drift in the equations, "
                             "'projection' moves the state back onto the loop between steps, "
                             "None leaves it (to see the drift).")
        for name, value in (("alpha", alpha), ("projection_interval", projection_interval)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}.")
        self.stabilization = stabilization
        self.alpha = float(alpha) if stabilization == "baumgarte" else 0.0
        self.projection_interval = float(projection_interval)
        aug = augmented_form(model, reduce=False)     # the reduced form is not needed here
        params = [p.symbol for p in model.parameters]
        tree = EOM(aug.mass_matrix, aug.forcing, aug.q, inputs=aug.inputs, parameters=params,
                   name=f"{model.name}, loop cut at B")
        self._tree = codegen.numeric(tree, parameters=params)
        self.n = self.nq = len(aug.q)
        self.parameter_names = [p.name for p in model.parameters]
        self.input_names = [str(to_plain(r)) for r in model.inputs]
        self._index = {name: i for i, name in enumerate(self.parameter_names)}

        q, qd, qdd, r, p = _plain_args(model)
        J = aug.jacobian
        gamma = (J * aug.u).diff(_t).xreplace(dict.fromkeys(aug.udot, 0))   # J' q'
        plain = lambda e: to_plain(sp.Matrix(e))
        self._J = sp.lambdify([q, p], plain(J), "numpy", cse=True)
        self._gamma = sp.lambdify([q, qd, p], plain(gamma), "numpy", cse=True)
        self._phi = sp.lambdify([q, p], plain(aug.holonomic), "numpy", cse=True)
        outputs = model.outputs
        self.output_names = list(outputs)
        self._outputs = sp.lambdify([q, qd, qdd, r, p], plain(list(outputs.values())), "numpy",
                                    cse=True)
        self._energy = sp.lambdify([q, qd, p], plain([model.kinetic_energy,
                                                      model.potential_energy]), "numpy")
        # gradient of the open tree's forcing at rest, for the linearized reduced model
        rest = {v: 0 for v in aug.u}
        rest.update({ri: 0 for ri in aug.inputs})
        self._dforcing = sp.lambdify([q, p], plain(aug.forcing.xreplace(rest).jacobian(aug.q)),
                                     "numpy", cse=True)
        # the hot path is the core's: cl.statespace's generated saddle-point solve
        # (generated once per model; the cures of drift are variants of it)
        base = model.derived.get("_statespace")
        if base is None:
            base = model.derived["_statespace"] = statespace(model)
        self._statespace = replace(base.stabilized(stabilization, alpha=alpha),
                                   projection_interval=float(projection_interval))
        self.source = self._statespace.source

    # --- parameters, geometry, states --------------------------------------------------------
    def params(self, values=None, /, **overrides) -> np.ndarray:
        """The parameter vector (defaults updated by names), as :meth:`Model.parameter_values`."""
        return self.model.parameter_values(values, **overrides)

    def _p(self, p):
        if p is None:
            return self.params()
        if isinstance(p, Mapping):
            return self.params(p)
        arr = np.asarray(p, dtype=float)
        if arr.shape != (len(self.parameter_names),):
            raise ValueError(f"p has {arr.size} values but the four-bar has "
                             f"{len(self.parameter_names)} parameters ({', '.join(self.parameter_names)}); "
                             "give a vector of that length or a mapping {name: value}.")
        return arr

    def geometry(self, p=None) -> kin.FourBarGeometry:
        """The :class:`~course_lib.kinematics.four_bar.FourBarGeometry` of parameters ``p``."""
        p = self._p(p)
        v = lambda name: float(p[self._index[name]])
        return kin.FourBarGeometry(ground=v("L0"), crank=v("L1"), coupler=v("L2"),
                                   rocker=v("L3"), coupler_point=(v("aP"), v("hP")))

    def initial_state(self, crank_angle, crank_rate=0.0, *, branch, p=None) -> np.ndarray:
        """A consistent state from the crank angle and rate (:func:`~course_lib.kinematics.four_bar.initial_state`)."""
        return kin.initial_state(self.geometry(p), crank_angle, crank_rate, branch=branch)

    def residual(self, x, p) -> tuple[np.ndarray, np.ndarray]:
        """The loop-closure residual ``Phi(q)`` (m) and its rate ``Phi_q q'`` (m/s)."""
        x = np.asarray(x, dtype=float)
        J = np.asarray(self._J(x[:3], p), dtype=float)
        return np.asarray(self._phi(x[:3], p), dtype=float).ravel(), J @ x[3:]

    # --- the equations -------------------------------------------------------------------------
    def mass_matrix(self, x, p) -> np.ndarray:
        """The open tree's mass matrix ``M(q)`` (3 x 3)."""
        return self._tree.mass_matrix(x, p)

    def accelerations(self, t, x, r, p) -> tuple[np.ndarray, np.ndarray]:
        """``(q'', lambda)`` from ``[[M, -Phi_q^T], [Phi_q, 0]] [q''; lambda] = [F; rhs_c]``.

        ``rhs_c = -J' q' - 2 alpha Phi' - alpha^2 Phi`` (Baumgarte; ``-J' q'`` without).
        """
        xdot, lam = self._statespace.solve(t, x, r, p)
        return xdot[3:], lam

    def rhs(self, t, x, r, p) -> np.ndarray:
        """``[q', q'']`` (6,)."""
        return self._statespace.rhs(t, x, r, p)

    def outputs(self, t, x, r, p) -> dict:
        """The model's outputs (multipliers, pin forces, residual) at a state, by name."""
        values = self._statespace.outputs(t, x, r, p)
        return {k: values[k] for k in self.output_names}

    def project(self, t, x, p) -> np.ndarray:
        """``x`` moved onto the loop closure and its rate (:meth:`course_lib.StateSpace.project`)."""
        return self._statespace.project(t, x, p)

    def energy(self, x, p) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, V)`` (J)."""
        x = np.asarray(x, dtype=float)
        T, V = np.asarray(self._energy(x[:3], x[3:], p), dtype=float).ravel()
        return float(T), float(V)

    def __repr__(self):
        return f"<FourBarDynamics {self.model.name}: stabilization {self.stabilization}>"


def numeric(model, *, stabilization="baumgarte", alpha=20.0,
            projection_interval=0.01) -> FourBarDynamics:
    """The numeric equations of a four-bar model (cached per model and options).

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> fbd.numeric(cl.four_bar()).output_names[:2]
    ['lambda_x', 'lambda_y']
    """
    _check_model(model)
    cache = model.derived.setdefault("_four_bar_dynamics", {})
    key = (stabilization, alpha, projection_interval)
    if key not in cache:
        cache[key] = FourBarDynamics(model, stabilization=stabilization, alpha=alpha,
                                     projection_interval=projection_interval)
    return cache[key]


def _as_dynamics(system):
    return system if isinstance(system, FourBarDynamics) else numeric(system)


# --- forward dynamics ---------------------------------------------------------------------------
def simulate(system, x0, t_span, *, p=None, inputs=None, **options):
    """Forward dynamics of the four-bar from a consistent state, stopped at a toggle position.

    Parameters
    ----------
    system : Model or FourBarDynamics
        A :func:`course_lib.models.four_bar` model (Baumgarte-stabilized) or its numeric form.
    x0 : array_like, shape (6,)
        ``[theta1, theta2, theta3, theta1', theta2', theta3']`` on the constraint manifold, e.g.
        from :meth:`FourBarDynamics.initial_state`; its branch is kept for the whole run.
    t_span : (float, float)
    p, inputs :
        Parameters and crank torque, as for :func:`course_lib.simulate`.
    **options
        Passed to :func:`course_lib.simulate` (``method``, ``t_eval``, ``rtol``, ``atol``,
        ``events``, ...). The toggle watch is the first event: ``t_events[0]`` (empty when the
        run ends normally), the caller's events follow.

    Returns
    -------
    course_lib.SimulationResult
        Its outputs hold ``lambda_x, lambda_y``, the pin forces ``F_O_x ... F_O4_y`` and the
        constraint residual ``phi_x, phi_y``.

    Raises
    ------
    course_lib.kinematics.four_bar.AssemblyError
        Parameters whose linkage closes at no crank angle.
    ValueError
        ``x0`` off the constraint manifold (with the residual and the fix).
    course_lib.SimulationError
        With ``cause == "toggle position"``, the time and the state, when the linkage reaches a
        toggle position; the other causes as for :func:`course_lib.simulate`.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> dyn = fbd.numeric(cl.four_bar())
    >>> x0 = dyn.initial_state(0.0, 0.0, branch="open")
    >>> res = fbd.simulate(dyn, x0, (0.0, 1.0), t_eval=np.linspace(0, 1, 11))
    >>> bool(np.abs(res.outputs["phi_x"]).max() < 1e-6)
    True
    """
    dyn = _as_dynamics(system)
    pv = dyn._p(p)
    dyn.geometry(pv)              # a linkage that cannot close is refused before anything runs
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (6,):
        raise ValueError(f"x0 must be the 6 values [theta1, theta2, theta3, theta1_dot, "
                         f"theta2_dot, theta3_dot], got shape {x0.shape}.")
    phi, dphi = dyn.residual(x0, pv)
    if np.abs(phi).max() > _CONSISTENT or np.abs(dphi).max() > _CONSISTENT:
        raise ValueError(
            f"x0 is not a closed, consistent configuration: the loop closure is off by "
            f"{np.linalg.norm(phi):.3g} m (|phi|, the gap at the cut pin B) and its rate by "
            f"{np.linalg.norm(dphi):.3g} m/s. Start from "
            "dyn.initial_state(crank_angle, crank_rate, branch=...), which solves the loop.")
    branch = int(np.sign(np.sin(x0[2] - x0[1])))
    if branch == 0:
        raise ValueError("x0 is a toggle position (coupler and rocker collinear): the branch is "
                         "not defined there; start a little away from it.")

    def toggle(t, x):       # sin(theta3 - theta2): zero where coupler and rocker are collinear
        return math.sin(x[2] - x[1])
    toggle.terminal = True
    toggle.direction = -branch
    events = options.pop("events", None)
    events = [] if events is None else [events] if callable(events) else list(events)
    res = _simulate(dyn, x0, t_span, p=pv, inputs=inputs, events=[toggle] + events, **options)
    hit = None
    if len(res.t_events[0]):
        hit = float(res.t_events[0][0]), np.asarray(res.x_events[0][0], dtype=float)
    if hit is not None:
        t_hit, x_hit = hit
        angles = ", ".join(f"theta{i + 1} = {v:.6g}" for i, v in enumerate(x_hit[:3]))
        raise SimulationError(
            f"the four-bar reached a toggle position at t = {t_hit:.6g} s ({angles} rad): "
            "coupler and rocker are collinear, the crank cannot turn further and the linkage "
            f"would pass onto the {'crossed' if branch > 0 else 'open'} branch. The run stops "
            "here; change the geometry (Grashof type) or the torque to stay clear of it.",
            time=t_hit, cause=TOGGLE, state=x_hit)
    return res


# --- the reduced form --------------------------------------------------------------------------
def _reduced_terms(dyn, theta1, rate, p, branch):
    """Closed configuration, the null-space column ``N = dq/dtheta1`` and ``c = N' theta1'``."""
    geo = dyn.geometry(p)
    pos = kin.position(geo, theta1, branch=branch)
    unit = kin.velocity(geo, pos, 1.0)
    N = unit.rates
    c = kin.acceleration(geo, pos, kin.velocity(geo, pos, rate), 0.0).accelerations
    return pos.angles, N, c


def reduced_rhs(system, *, branch, p=None):
    """The explicit reduced form ``x = [theta1, theta1']``: ``M_r theta1'' = f_r``.

    ``M_r = N^T M N`` and ``f_r = N^T (F - M c)`` with ``N = dq/dtheta1`` and ``c`` the
    accelerations at ``theta1'' = 0``, all from the closed-form kinematics: no drift, no
    multipliers. Returns ``rhs(t, x, r)`` for :func:`course_lib.simulate` (bind ``r`` with a
    closure).

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> f = fbd.reduced_rhs(cl.four_bar(), branch="open")
    >>> f(0.0, [0.3, 0.0], [0.0]).shape
    (2,)
    """
    dyn = _as_dynamics(system)
    pv = dyn._p(p)
    sigma = kin.branch_sign(branch)
    geo = dyn.geometry(pv)      # refuses a geometry that cannot close
    L0, L1, L2, L3 = geo.ground, geo.crank, geo.coupler, geo.rocker
    mass, forcing = dyn._tree.mass_matrix, dyn._tree.forcing
    sin, cos, atan2, acos, hypot = math.sin, math.cos, math.atan2, math.acos, math.hypot

    def rhs(t, x, r=None):
        # the closed-form position (kinematics.four_bar.position) and the velocity and
        # acceleration coefficients by Cramer's rule, on Python floats: this runs per call
        th1, w1 = float(x[0]), float(x[1])
        c1, s1 = cos(th1), sin(th1)
        ax, ay = L1 * c1, L1 * s1
        e = hypot(L0 - ax, ay)
        th2 = atan2(-ay, L0 - ax) + sigma * acos((L2 * L2 + e * e - L3 * L3) / (2 * L2 * e))
        c2, s2 = cos(th2), sin(th2)
        th3 = atan2(ay + L2 * s2, ax + L2 * c2 - L0)
        c3, s3 = cos(th3), sin(th3)
        det = L2 * L3 * (s2 * c3 - c2 * s3)
        k2 = L1 * L3 * (s3 * c1 - c3 * s1) / det
        k3 = L1 * L2 * (s2 * c1 - c2 * s1) / det
        w2, w3 = k2 * w1, k3 * w1
        gx = w1 * w1 * L1 * c1 + w2 * w2 * L2 * c2 - w3 * w3 * L3 * c3
        gy = w1 * w1 * L1 * s1 + w2 * w2 * L2 * s2 - w3 * w3 * L3 * s3
        N = (1.0, k2, k3)
        c = (0.0, (-L3 * c3 * gx - L3 * s3 * gy) / det, (-L2 * c2 * gx - L2 * s2 * gy) / det)
        state = [th1, th2, th3, w1, w2, w3]
        M = mass(state, pv).tolist()
        F = forcing(t, state, r, pv).tolist()
        MN = [M[i][0] + M[i][1] * k2 + M[i][2] * k3 for i in range(3)]
        Mc = [M[i][1] * c[1] + M[i][2] * c[2] for i in range(3)]
        inertia = MN[0] + MN[1] * k2 + MN[2] * k3
        force = sum(N[i] * (F[i] - Mc[i]) for i in range(3))
        return np.array([w1, force / inertia])
    return rhs


# --- inverse dynamics and statics --------------------------------------------------------------
@dataclass(frozen=True)
class InverseDynamics:
    """What a prescribed crank motion needs (arrays over the samples).

    Attributes
    ----------
    q, u, udot : ndarray, shape (N, 3)
        Angles, rates and accelerations of crank, coupler and rocker.
    torque : ndarray, shape (N,)
        The crank torque ``tau`` (N m).
    multipliers : ndarray, shape (N, 2)
        ``lambda``: the force of the rocker on the coupler at ``B`` (N).
    outputs : dict of str to ndarray, shape (N,)
        The model's outputs: pin forces ``F_O_x ... F_O4_y`` (N), multipliers, residual.
    """

    q: np.ndarray
    u: np.ndarray
    udot: np.ndarray
    torque: np.ndarray
    multipliers: np.ndarray
    outputs: dict


def inverse_dynamics(system, crank_angle, crank_rate, crank_acceleration, *, branch,
                     p=None) -> InverseDynamics:
    """The crank torque and the pin forces for a prescribed crank motion.

    The coupler and rocker follow from the kinematics; then the three augmented equations
    ``M q'' - F(q, q', 0) = B tau + Phi_q^T lambda`` are linear in ``(tau, lambda)``.

    Parameters
    ----------
    system : Model or FourBarDynamics
        Built with ``torque=True``.
    crank_angle, crank_rate, crank_acceleration : array_like, shape (N,)
        ``theta1(t), theta1'(t), theta1''(t)`` at the samples.
    branch : {"open", "crossed", 1, -1}
    p : optional
        Parameters.

    Examples
    --------
    A sine-wave crank motion ``theta1 = 0.5 sin(2 pi t)``:

    >>> import numpy as np, course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> t = np.linspace(0, 1, 5); w = 2 * np.pi
    >>> inv = fbd.inverse_dynamics(cl.four_bar(), 0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t),
    ...                            -0.5 * w**2 * np.sin(w * t), branch="open")
    >>> inv.torque.shape, sorted(inv.outputs)[:2]
    ((5,), ['F_A_x', 'F_A_y'])
    """
    dyn = _as_dynamics(system)
    if len(dyn.input_names) != 1:
        raise ValueError("inverse dynamics needs the crank torque: build the model with "
                         "four_bar(torque=True).")
    pv = dyn._p(p)
    geo = dyn.geometry(pv)
    th, w, al = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                      for v in (crank_angle, crank_rate, crank_acceleration)))
    pos = kin.position(geo, th, branch=branch)
    vel = kin.velocity(geo, pos, w)
    acc = kin.acceleration(geo, pos, vel, al)
    torques, lams, outs = [], [], []
    for q, u, a in zip(pos.angles, vel.rates, acc.accelerations, strict=True):
        x = np.concatenate([q, u])
        M = dyn._tree.mass_matrix(x, pv)
        F = dyn._tree.forcing(0.0, x, np.zeros(1), pv)
        B = dyn._tree.forcing(0.0, x, np.ones(1), pv) - F          # torque enters linearly
        J = np.asarray(dyn._J(q, pv), dtype=float)
        sol = np.linalg.solve(np.column_stack([B, J.T]), M @ a - F)
        torques.append(sol[0])
        lams.append(sol[1:])
        values = dyn._outputs(q, u, a, np.array([sol[0]]), pv)
        outs.append(np.asarray(values, dtype=float).ravel())
    outs = np.array(outs)
    return InverseDynamics(q=pos.angles, u=vel.rates, udot=acc.accelerations,
                           torque=np.array(torques), multipliers=np.array(lams),
                           outputs={n: outs[:, i] for i, n in enumerate(dyn.output_names)})


def holding_torque(system, crank_angle, *, branch, p=None) -> np.ndarray:
    """The crank torque (N m) that holds the linkage at rest at the crank angle(s).

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> float(fbd.holding_torque(cl.four_bar(gravity="normal"), 0.4, branch="open")[0])
    0.0
    """
    zero = np.zeros_like(np.atleast_1d(np.asarray(crank_angle, dtype=float)))
    return inverse_dynamics(system, crank_angle, zero, zero, branch=branch, p=p).torque


def equilibria(system, *, branch, p=None, samples=721) -> np.ndarray:
    """Crank angles (rad) where the linkage rests with no torque, over the crank's range.

    Sign changes of :func:`holding_torque` on a grid, refined by Brent's method
    (:func:`scipy.optimize.brentq`).
    """
    from scipy.optimize import brentq
    dyn = _as_dynamics(system)
    geo = dyn.geometry(p)
    lo, hi = kin.crank_range(geo)
    if lo == 0 and hi == np.pi:
        grid = [np.linspace(-np.pi, np.pi, samples)]
    else:   # stay clear of the toggles, where the crank angle is not a coordinate
        pad = 1e-6
        grid = [np.linspace(lo + pad, hi - pad, samples // 2)]
        grid.append(-grid[0][::-1])
    roots = []
    f = lambda th: float(holding_torque(dyn, th, branch=branch, p=p)[0])
    for g in grid:
        tau = holding_torque(dyn, g, branch=branch, p=p)
        for k in np.flatnonzero(np.sign(tau[:-1]) * np.sign(tau[1:]) < 0):
            roots.append(brentq(f, g[k], g[k + 1], xtol=1e-14, rtol=1e-14))
    return np.array(sorted(set(np.round(roots, 12))))


@dataclass(frozen=True)
class SmallOscillation:
    """The linearized reduced model ``M_r dtheta'' + k dtheta = 0`` about an equilibrium.

    Attributes
    ----------
    crank_angle : float
        The equilibrium (rad).
    inertia : float
        ``M_r`` (kg m^2), the inertia reduced to the crank.
    stiffness : float
        ``k = -d f_r / d theta1`` (N m/rad); positive for a stable equilibrium.
    stable : bool
    frequency : float
        ``sqrt(k / M_r)`` (rad/s); NaN when unstable.
    period : float
        ``2 pi / frequency`` (s); NaN when unstable.
    """

    crank_angle: float
    inertia: float
    stiffness: float
    stable: bool
    frequency: float
    period: float


def small_oscillation(system, crank_angle, *, branch, p=None) -> SmallOscillation:
    """Linearize the reduced model at a rest position (friction and torque off).

    At rest ``f_r = N^T F(q)``; its exact derivative along the loop is
    ``d f_r / d theta1 = N'^T F + N^T F_q N`` with ``N' = dN/dtheta1`` (the dependent
    accelerations at unit crank rate) and ``F_q`` the gradient of the open tree's forcing.

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> model = cl.four_bar()
    >>> rest = fbd.equilibria(model, branch="open")
    >>> osc = [fbd.small_oscillation(model, th, branch="open") for th in rest]
    >>> sorted(o.stable for o in osc)
    [False, True]
    """
    dyn = _as_dynamics(system)
    pv = dyn._p(p)
    theta = float(crank_angle)
    q, N, dN = _reduced_terms(dyn, theta, 1.0, pv, kin.branch_sign(branch))
    x = np.concatenate([q, np.zeros(3)])
    M = dyn._tree.mass_matrix(x, pv)
    F = dyn._tree.forcing(0.0, x, np.zeros(len(dyn.input_names)), pv)
    Fq = np.asarray(dyn._dforcing(q, pv), dtype=float)
    inertia = float(N @ M @ N)
    stiffness = -float(dN @ F + N @ Fq @ N)
    stable = stiffness > 0
    freq = float(np.sqrt(stiffness / inertia)) if stable else float("nan")
    return SmallOscillation(crank_angle=theta, inertia=inertia, stiffness=stiffness,
                            stable=bool(stable), frequency=freq,
                            period=2 * np.pi / freq if stable else float("nan"))
