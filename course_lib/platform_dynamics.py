"""Dynamics of the planar parallel platforms: forward and inverse dynamics, computed-torque tracking.

Numeric, on top of the models :func:`course_lib.models.parallel.three_rrr` (``three_prr``,
``three_rpr``) and their constrained equations integrated by :func:`course_lib.statespace`: all
nine coordinates (actuated joints, passive leg angles, platform pose) with the six loop closures
as holonomic constraints and their multipliers solved at every call::

    M(q) q'' = forcing(q, q', r) + Phi_q(q)^T lambda,      Phi(q) = 0

* :func:`dynamics` -> :class:`PlatformDynamics`: the model, its :class:`~course_lib.StateSpace`
  and the kinematics geometry; :meth:`PlatformDynamics.state` a consistent state from a platform
  pose and twist, :meth:`PlatformDynamics.input_map` the accelerations as an affine function of
  the actuator torques or forces, :meth:`PlatformDynamics.simulate` forward dynamics (constant or
  state-dependent inputs) from a pose.
* :func:`inverse_dynamics` -> :class:`InverseDynamics`: the actuator torques (forces) and the
  passive joints' motion that make the platform follow a prescribed trajectory.
* :func:`computed_torque` -> :class:`ComputedTorque`: a tracking controller, the model's inverse
  dynamics plus PD on the error in the task space (platform pose) or the joint space (actuated
  joints); a callable ``r(t, x)`` for ``inputs=`` of :func:`course_lib.simulate`.
* :class:`Circle` and :class:`Segment`: platform trajectories ``t -> (pose, twist, accel)``;
  :func:`through_parallel_singularity` a rotation of the platform that crosses ``det A = 0``
  (the stage's faulty intuitive step: the torques needed there grow without bound).

How the inverse dynamics is solved. At a state on the constraint manifold the accelerations are
affine in the inputs, ``u' = a0 + S r`` (the saddle-point system's matrix does not depend on
``r``; its right-hand side is linear in it). Four solves of the statespace layer give ``a0`` and
``S``; the platform rows of ``S`` (a 3 x 3 matrix, ``M_x^-1 J^-T`` of the textbooks) are then
solved for ``r``. The same map is the computed-torque law. Near a parallel singularity those rows
lose rank, which is the growth of the torques. Written here, not in the statespace layer, because
it needs the platform's coordinates (which rows are the task space) and its kinematics.

What this module does not do: kinematics (:mod:`course_lib.kinematics.parallel`), form the
equations (:mod:`course_lib.models.parallel`, :mod:`course_lib.eom`), integrate
(:func:`course_lib.simulate`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy import optimize

from .kinematics import parallel as _kin
from .models import parallel as _pm
from .simulate import simulate as _simulate
from .statespace import ConstraintSingularityError, statespace as _statespace

__all__ = ["PlatformDynamics", "dynamics", "InverseDynamics", "inverse_dynamics",
           "ComputedTorque", "computed_torque", "Circle", "Segment", "SingularCrossing",
           "through_parallel_singularity", "PlatformDynamicsError", "singular_rotation",
           "FreeResponse"]

_SPACES = ("task", "joint")
_BUILDERS = (_pm.three_rrr, _pm.three_prr, _pm.three_rpr)
_CACHE = {}


class PlatformDynamicsError(ValueError):
    """A request the platform's dynamics cannot answer (a singular configuration, bad input)."""


def _vector3(value, what):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlatformDynamicsError(f"{what} must be 3 numbers, got {value!r}.") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PlatformDynamicsError(f"{what} must be 3 finite numbers (x [m], y [m], phi [rad] "
                                    f"or their rates), got {arr.tolist()}.")
    return arr


def _positive(value, what):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise PlatformDynamicsError(f"{what} must be a positive number, got {value!r}.")
    return float(value)


#: The longest solver step of :meth:`PlatformDynamics.free_response` unless one is given (s):
#: short enough that no dip of a singularity measure below its threshold passes between two
#: steps (the stopping time of the catalogue's run agrees at 2e-4, 1e-4 and 5e-5 s).
WATCH_STEP = 2e-4


@dataclass(frozen=True)
class FreeResponse:
    """A motion under given inputs, and where it stopped (:meth:`PlatformDynamics.free_response`).

    Attributes
    ----------
    run : SimulationResult
        Up to the stop (its last sample is the stop when ``stopped`` is set).
    stopped : {"parallel", "serial"} or None
        The singularity met, None when the run reached its end.
    t_stop : float or None
    message : str
    """

    run: object
    stopped: str | None
    t_stop: float | None
    message: str

    def __str__(self):
        return self.message


@dataclass(frozen=True, eq=False)
class PlatformDynamics:
    """A platform model with its explicit constrained equations.

    Attributes
    ----------
    model : Model
        Built by ``three_rrr``, ``three_prr`` or ``three_rpr``.
    statespace : StateSpace
        :func:`course_lib.statespace` of the model: ``x = [q (9), u (9)]``, outputs the six
        multipliers and the closures' residuals.
    actuated, platform : slice
        The rows of ``u'`` (and columns of ``q``) of the actuated joints (0:3) and of the
        platform pose (6:9).

    Examples
    --------
    >>> from course_lib.models import parallel as pm
    >>> from course_lib import platform_dynamics as pd
    >>> dyn = pd.dynamics(pm.three_rrr())
    >>> x = dyn.state([0.01, 0.0, 0.1], [0.0, 0.02, 0.0])
    >>> x[dyn.platform].tolist(), dyn.statespace.input_names
    ([0.01, 0.0, 0.1], ['tau1', 'tau2', 'tau3'])
    """

    model: object
    statespace: object
    actuated: ClassVar[slice] = slice(0, 3)
    platform: ClassVar[slice] = slice(6, 9)

    def params(self, values=None, /, **overrides) -> np.ndarray:
        """The parameter vector (defaults updated by names), as :meth:`StateSpace.params`."""
        return self.statespace.params(values, **overrides)

    def _p(self, p):
        if p is None or isinstance(p, dict):
            return self.params(p or {})
        arr = np.asarray(p, dtype=float)
        names = self.statespace.parameter_names
        if arr.shape != (len(names),):
            raise PlatformDynamicsError(f"p has {arr.size} values but {self.model.name} has "
                                        f"{len(names)} parameters ({', '.join(names)}); give a "
                                        "vector of that length or a mapping {name: value}.")
        return arr

    def geometry(self, p=None):
        """The kinematics geometry (:mod:`course_lib.kinematics.parallel`) of parameters ``p``."""
        return _pm.geometry(self.model, self._p(p))

    def state(self, pose, twist=(0.0, 0.0, 0.0), *, mode=(1, 1, 1), p=None) -> np.ndarray:
        """A consistent state (18,) at a platform pose and twist, in working ``mode``."""
        return _pm.state(self.model, _vector3(pose, "pose"), _vector3(twist, "twist"), mode=mode,
                         p=self._p(p))

    def free_response(self, inputs, t_end, *, pose=(0.0, 0.0, 0.0), mode=(1, 1, 1), near=1e-2,
                      p=None, **options) -> FreeResponse:
        """The motion under given actuator inputs, stopped where the platform meets a singularity.

        ``inputs`` as in :meth:`simulate` (constant torques, e.g. ``[-0.5, -0.5, -0.5]`` N m,
        or a callable). The run starts at rest at ``pose`` in working ``mode`` and stops at
        ``t_end`` or, with a message that says where and why, as soon as one of the singularity
        measures of :func:`course_lib.kinematics.parallel.singularity` (of the pose and the
        actuated joints of the state) falls to ``near`` -- closing on a parallel singularity (``det A``
        vanishes: the platform gains a freedom the actuators cannot hold, and the equations of
        motion have no unique solution there) or a serial one (a leg stretched or folded: the
        edge of the workspace).

        The measures are watched at the solver's steps, so a dip below ``near`` shorter than a
        step would pass unseen: a leg that comes within a degree of stretched and bends back
        does so in well under a millisecond. Unless ``max_step`` is given, no step is longer
        than :data:`WATCH_STEP` (0.2 ms); with no limit, at rtol 1e-8, the catalogue's run at
        -0.5 N m steps over the serial singularity it meets at 0.18 s and stops at 0.64 s
        instead, after its legs have passed through stretched poses unseen.
        """
        p = self._p(p)
        g = self.geometry(p)
        near = _positive(near, "near")
        options.setdefault("max_step", WATCH_STEP)

        def measure(which):
            def event(t, x):
                s = _kin.singularity(g, x[self.platform], x[self.actuated], tol=near)
                return (s.parallel_measure if which == "parallel" else s.serial_measure) - near
            event.terminal, event.direction = True, -1
            return event
        events = [measure("parallel"), measure("serial")]
        run = self.simulate(pose, (0.0, _positive(t_end, "t_end")), mode=mode, inputs=inputs,
                            p=p, events=events, **options)
        hits = [(float(te[0]), kind) for te, kind in zip(run.t_events, ("parallel", "serial"),
                                                            strict=True) if len(te)]
        if not hits:
            return FreeResponse(run, None, None, f"reached t = {run.t[-1]:.3g} s with no "
                                                 f"singularity (measures above {near:g})")
        t_stop, kind = min(hits)
        x_stop = run.x_events[("parallel", "serial").index(kind)][0]
        pose_stop = np.round(x_stop[self.platform], 4) + 0.0
        why = ("det A vanishes there: the actuators cannot hold the platform, and its motion is "
               "not determined by them" if kind == "parallel" else
               "a leg is stretched or folded there: the edge of the workspace")
        return FreeResponse(run, kind, t_stop,
                            f"stopped at t = {t_stop:.4g} s, closing on a {kind} singularity "
                            f"(its measure fell to {near:g}) at pose (x, y, phi) = "
                            f"{pose_stop.tolist()}: {why}")

    def input_map(self, t, x, p) -> tuple[np.ndarray, np.ndarray]:
        """``(a0, S)`` with ``u' = a0 + S r`` at state ``x``: ``a0`` (9,), ``S`` (9, 3).

        Raises :class:`PlatformDynamicsError` at a configuration where the constrained equations
        are singular (a parallel or serial singularity).
        """
        ss, nq = self.statespace, self.statespace.nq
        try:
            a0 = ss.solve(t, x, np.zeros(3), p)[0][nq:]
            S = np.column_stack([ss.solve(t, x, e, p)[0][nq:] - a0 for e in np.eye(3)])
        except ConstraintSingularityError as err:
            raise PlatformDynamicsError(
                f"{self.model.name}: the equations of motion are singular at t = {t:.6g} s, "
                f"pose {np.round(x[6:9], 9).tolist()} (the loop closures' Jacobian lost rank: "
                "a parallel or serial singularity); no actuator torques determine the motion "
                "there. Keep the trajectory away from det A = 0 and det B = 0 "
                "(kinematics.parallel.singularity).") from err
        return a0, S

    def simulate(self, pose, t_span, *, twist=(0.0, 0.0, 0.0), mode=(1, 1, 1), inputs=None,
                 p=None, **options):
        """Forward dynamics from a platform pose: :func:`course_lib.simulate` of the statespace.

        ``inputs`` are the actuator torques (3-RRR, N m) or forces (N): None, a constant (3,) or
        a callable ``r(t, x)`` such as a :class:`ComputedTorque`; other options go to
        :func:`course_lib.simulate`.
        """
        p = self._p(p)
        x0 = self.state(pose, twist, mode=mode, p=p)
        return _simulate(self.statespace, x0, t_span, p=p, inputs=inputs, **options)


def dynamics(model, *, stabilization="baumgarte", alpha=20.0) -> PlatformDynamics:
    """The constrained dynamics of a platform model (builds its :func:`course_lib.statespace`).

    Parameters
    ----------
    model : Model
        From :func:`course_lib.models.parallel.three_rrr`, ``three_prr`` or ``three_rpr``.
    stabilization : {"baumgarte", "projection", None}, keyword-only
        The cure of constraint drift of :func:`course_lib.statespace`.
    alpha : float, keyword-only
        Baumgarte's rate (1/s).

    Returns
    -------
    PlatformDynamics
        Cached per builder, its options and the stabilization: the builders are deterministic
        and forming the equations takes seconds (:mod:`course_lib.eom` forms the reduced form
        too), so a second call returns the same object.

    Examples
    --------
    >>> import numpy as np
    >>> from course_lib.models import parallel as pm
    >>> from course_lib import platform_dynamics as pd
    >>> dyn = pd.dynamics(pm.three_rrr())
    >>> x = dyn.state([0.01, 0.0, 0.1])
    >>> a0, S = dyn.input_map(0.0, x, dyn.params())
    >>> a0.shape, S.shape, bool(np.allclose(a0, 0.0))      # at rest, no torque: no acceleration
    ((9,), (9, 3), True)
    """
    if getattr(model, "builder", None) not in _BUILDERS:
        raise TypeError(f"dynamics() needs a parallel-platform model (three_rrr, three_prr, "
                        f"three_rpr from course_lib.models.parallel); got "
                        f"{getattr(model, 'name', model)!r}.")
    key = (model.builder, tuple(sorted(model.options.items())), stabilization, float(alpha))
    if key not in _CACHE:
        ss = _statespace(model, stabilization=stabilization, alpha=alpha)
        _CACHE[key] = PlatformDynamics(model=model, statespace=ss)
    return _CACHE[key]


# --- trajectories ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Circle:
    """The platform's centre on a circle at constant speed, its orientation fixed.

    Attributes
    ----------
    center : tuple
        ``(x, y)`` [m] of the circle's centre.
    radius : float
        [m] (5 cm by default).
    period : float
        [s] for one turn.
    phi : float
        The platform's constant rotation [rad].

    Examples
    --------
    >>> pose, twist, accel = Circle(radius=0.05, period=2.0)(0.0)
    >>> pose.tolist(), (twist.round(6) + 0.0).tolist(), (accel.round(6) + 0.0).tolist()
    ([0.05, 0.0, 0.0], [0.0, 0.15708, 0.0], [-0.49348, 0.0, 0.0])
    """

    center: tuple = (0.0, 0.0)
    radius: float = 0.05
    period: float = 2.0
    phi: float = 0.0

    def __post_init__(self):
        _positive(self.radius, "radius (m)")
        _positive(self.period, "period (s)")
        c = np.asarray(self.center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise PlatformDynamicsError(f"center must be (x, y) in m, got {self.center!r}.")

    def __call__(self, t):
        w = 2 * math.pi / self.period
        c, s = math.cos(w * t), math.sin(w * t)
        cx, cy = (float(v) for v in self.center)
        R = self.radius
        return (np.array([cx + R * c, cy + R * s, self.phi]),
                np.array([-R * w * s, R * w * c, 0.0]),
                np.array([-R * w * w * c, -R * w * w * s, 0.0]))


@dataclass(frozen=True)
class Segment:
    """A rest-to-rest straight motion of the pose from ``start`` to ``end`` in ``duration`` s.

    The time law is the quintic ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero speed and
    acceleration at both ends); before and after, the pose rests at the ends.

    Examples
    --------
    >>> seg = Segment([0.0, 0.0, 0.0], [0.0, 0.0, -0.6], 1.0)
    >>> pose, twist, accel = seg(0.5)
    >>> (pose.round(6) + 0.0).tolist(), (twist.round(6) + 0.0).tolist()
    ([0.0, 0.0, -0.3], [0.0, 0.0, -1.125])
    """

    start: np.ndarray
    end: np.ndarray
    duration: float

    def __post_init__(self):
        object.__setattr__(self, "start", _vector3(self.start, "start"))
        object.__setattr__(self, "end", _vector3(self.end, "end"))
        _positive(self.duration, "duration (s)")

    def __call__(self, t):
        T = self.duration
        tau = min(max(t / T, 0.0), 1.0)
        s = tau ** 3 * (10 - 15 * tau + 6 * tau * tau)
        ds = 30 * tau * tau * (1 - tau) ** 2 / T
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T ** 2
        d = self.end - self.start
        return self.start + s * d, ds * d, dds * d


def _trajectory(trajectory, t):
    if not callable(trajectory):
        raise PlatformDynamicsError(f"trajectory must be a callable t -> (pose, twist, accel) "
                                    f"such as Circle() or Segment(...), got {trajectory!r}.")
    try:
        pose, twist, accel = trajectory(t)
    except (TypeError, ValueError) as err:
        raise PlatformDynamicsError(f"trajectory({t:g}) must return (pose, twist, accel), three "
                                    f"vectors of 3 numbers: {err}") from None
    return (_vector3(pose, f"pose at t = {t:g}"), _vector3(twist, f"twist at t = {t:g}"),
            _vector3(accel, f"acceleration at t = {t:g}"))


# --- inverse dynamics -----------------------------------------------------------------------------
@dataclass(frozen=True)
class InverseDynamics:
    """The inputs and the joints' motion along a prescribed platform trajectory.

    Attributes
    ----------
    t : ndarray (N,)
    r : ndarray (N, 3)
        Actuator torques [N m] (3-RRR) or forces [N] (3-PRR, 3-RPR).
    x : ndarray (N, 18)
        The state ``[q, u]``: actuated joints, passive leg angles, pose; their rates.
    accelerations : ndarray (N, 9)
        ``u'`` of all nine coordinates (the passive joints' included).
    multipliers : ndarray (N, 6)
        The loop closures' multipliers (the pin forces at the platform joints).
    parallel_measure : ndarray (N,)
        Inverse condition number of A (homogenised); 0 at a parallel singularity.
    input_names : list of str
    """

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray
    accelerations: np.ndarray
    multipliers: np.ndarray
    parallel_measure: np.ndarray
    input_names: list

    @property
    def passive(self) -> np.ndarray:
        """``(N, 3, 3)``: angle, rate and acceleration of the passive leg angles psi1..3."""
        return np.stack([self.x[:, 3:6], self.x[:, 12:15], self.accelerations[:, 3:6]], 1)


def inverse_dynamics(dyn, trajectory, t, *, mode=(1, 1, 1), p=None) -> InverseDynamics:
    """Actuator torques (forces) and joint motion for a platform trajectory.

    Parameters
    ----------
    dyn : PlatformDynamics
        From :func:`dynamics`.
    trajectory : callable
        ``t -> (pose, twist, accel)``, each (3,): e.g. :class:`Circle`, :class:`Segment`.
    t : array_like (N,)
        Times [s].
    mode : tuple, keyword-only
        Working mode of the legs (the inverse kinematics' branch).
    p : mapping or array, optional
        Parameter values.

    Returns
    -------
    InverseDynamics

    Examples
    --------
    >>> import numpy as np
    >>> from course_lib.models import parallel as pm
    >>> from course_lib import platform_dynamics as pd
    >>> dyn = pd.dynamics(pm.three_rrr())
    >>> inv = pd.inverse_dynamics(dyn, pd.Circle(), np.linspace(0.0, 2.0, 5))
    >>> inv.r.shape, inv.input_names
    ((5, 3), ['tau1', 'tau2', 'tau3'])
    """
    if not isinstance(dyn, PlatformDynamics):
        raise TypeError(f"inverse_dynamics() needs the PlatformDynamics of dynamics(model), got "
                        f"{type(dyn).__name__}.")
    p = dyn._p(p)
    times = np.atleast_1d(np.asarray(t, dtype=float))
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise PlatformDynamicsError(f"t must be a 1-d array of finite times, got shape "
                                    f"{times.shape}.")
    g = dyn.geometry(p)
    ss, nq = dyn.statespace, dyn.statespace.nq
    rs, xs, accs, lams, measures = [], [], [], [], []
    for tk in times.tolist():
        pose, twist, accel = _trajectory(trajectory, tk)
        x = dyn.state(pose, twist, mode=mode, p=p)
        report = _kin.singularity(g, pose, x[:3])
        a0, S = dyn.input_map(tk, x, p)
        Sx = S[dyn.platform]
        if report.parallel_measure < 1e-12 or np.linalg.cond(Sx) > 1e14:
            raise PlatformDynamicsError(
                f"the platform pose {np.round(pose, 9).tolist()} at t = {tk:g} s is at a parallel "
                f"singularity ({report}): no finite actuator torques give the platform an "
                "arbitrary acceleration there. Plan the trajectory around it.")
        r = np.linalg.solve(Sx, accel - a0[dyn.platform])
        xdot, lam = ss.solve(tk, x, r, p)
        rs.append(r)
        xs.append(x)
        accs.append(xdot[nq:])
        lams.append(lam)
        measures.append(report.parallel_measure)
    return InverseDynamics(t=times, r=np.array(rs), x=np.array(xs), accelerations=np.array(accs),
                           multipliers=np.array(lams), parallel_measure=np.array(measures),
                           input_names=list(ss.input_names))


# --- tracking -------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ComputedTorque:
    """Computed-torque tracking: ``r(t, x)`` with the model's accelerations set to a PD law.

    In the task space, ``x_p'' = x_d'' + kd (x_d' - x_p') + kp (x_d - x_p)`` for the platform
    pose ``x_p``; in the joint space the same law on the actuated joints, the desired joints from
    the inverse kinematics of the desired pose (``joint_rates`` for their rates). The torques
    follow from ``u' = a0 + S r`` (:meth:`PlatformDynamics.input_map`), so with an exact model
    the error obeys ``e'' + kd e' + kp e = 0``. Make it with :func:`computed_torque`.

    Attributes
    ----------
    dynamics : PlatformDynamics
    trajectory : callable
        ``t -> (pose, twist, accel)``.
    p : ndarray
        Parameter values of the model used by the controller.
    kp, kd : float
        Stiffness [1/s^2] and damping [1/s] of the error dynamics.
    space : {"task", "joint"}
    mode : tuple
        Working mode (for the joint space's inverse kinematics).
    """

    dynamics: PlatformDynamics
    trajectory: object
    p: np.ndarray
    kp: float
    kd: float
    space: str
    mode: tuple

    def desired(self, t):
        """The desired ``(position, rate, acceleration)`` in the controller's space at ``t``."""
        pose, twist, accel = _trajectory(self.trajectory, t)
        if self.space == "task":
            return pose, twist, accel
        g = self.dynamics.geometry(self.p)
        q = _kin.inverse_kinematics(g, pose, mode=self.mode)
        rates = _kin.joint_rates(g, pose, q, twist, accel)
        return q, rates.qdot, rates.qddot

    def __call__(self, t, x):
        x = np.asarray(x, dtype=float)
        rows = self.dynamics.platform if self.space == "task" else self.dynamics.actuated
        nq = self.dynamics.statespace.nq
        qd, vd, ad = self.desired(t)
        e = qd - x[rows]
        # angles from the inverse kinematics are in (-pi, pi], the state's are continuous: the
        # error of an angle is taken modulo 2 pi (else a joint passing pi gets a 2 pi kick)
        if self.space == "task":
            e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
        elif self.dynamics.geometry(self.p).actuator == "revolute":
            e = (e + math.pi) % (2 * math.pi) - math.pi
        v = ad + self.kd * (vd - x[nq:][rows]) + self.kp * e
        a0, S = self.dynamics.input_map(t, x, self.p)
        return np.linalg.solve(S[rows], v - a0[rows])


def computed_torque(dyn, trajectory, *, kp=400.0, kd=None, space="task", mode=(1, 1, 1),
                    p=None) -> ComputedTorque:
    """A computed-torque-plus-PD tracking controller, for ``inputs=`` of :func:`course_lib.simulate`.

    Parameters
    ----------
    dyn : PlatformDynamics
    trajectory : callable
        ``t -> (pose, twist, accel)``, e.g. :class:`Circle`.
    kp : float, keyword-only
        Stiffness of the error dynamics [1/s^2] (``omega_n^2``).
    kd : float, keyword-only
        Damping [1/s]; default ``2 sqrt(kp)`` (critically damped).
    space : {"task", "joint"}, keyword-only
        Where the PD acts: on the platform pose or on the actuated joints.
    mode : tuple, keyword-only
        Working mode of the legs.
    p : mapping or array, optional
        The controller's parameter values (the plant's may differ, to show model error).

    Examples
    --------
    >>> import numpy as np
    >>> from course_lib.models import parallel as pm
    >>> from course_lib import platform_dynamics as pd
    >>> dyn = pd.dynamics(pm.three_rrr())
    >>> ctrl = pd.computed_torque(dyn, pd.Circle(radius=0.05, period=2.0))
    >>> res = dyn.simulate([0.05, 0.0, 0.0], (0.0, 1.0), inputs=ctrl, t_eval=[1.0], rtol=1e-8)
    >>> bool(np.hypot(*(res.q[-1, 6:8] - ctrl.desired(1.0)[0][:2])) < 1e-3)
    True
    """
    if not isinstance(dyn, PlatformDynamics):
        raise TypeError(f"computed_torque() needs the PlatformDynamics of dynamics(model), got "
                        f"{type(dyn).__name__}.")
    if space not in _SPACES:
        raise PlatformDynamicsError(f"space must be one of {list(_SPACES)}, got {space!r}: "
                                    "'task' controls the platform pose, 'joint' the actuated "
                                    "joints.")
    kp = _positive(kp, "kp (1/s^2)")
    kd = 2.0 * math.sqrt(kp) if kd is None else _positive(kd, "kd (1/s)")
    p = dyn._p(p)
    _trajectory(trajectory, 0.0)
    mode = tuple(int(m) for m in mode)
    if mode not in dyn.geometry(p).working_modes:
        raise _kin.WorkingModeError(f"mode {mode} is not a working mode of the "
                                    f"{dyn.geometry(p).architecture}; choose one of "
                                    f"{list(dyn.geometry(p).working_modes)}.")
    return ComputedTorque(dynamics=dyn, trajectory=trajectory, p=p, kp=kp, kd=kd, space=space,
                          mode=mode)


# --- the faulty intuitive step: through a parallel singularity ------------------------------------
@dataclass(frozen=True)
class SingularCrossing:
    """A rotation of the platform that crosses a parallel singularity.

    Attributes
    ----------
    segment : Segment
        From the start pose to beyond the singular pose.
    singular_pose : ndarray (3,)
        Where ``det A = 0`` on the way.
    t_singular : float
        When the segment passes it [s].
    """

    segment: Segment
    singular_pose: np.ndarray
    t_singular: float


def singular_rotation(geometry, start=(0.0, 0.0, 0.0), *, mode=(1, 1, 1)) -> float:
    """The platform angle [rad] nearest ``start`` where turning the platform about its position
    reaches a parallel singularity (``det A = 0``) in the working ``mode``.

    The angle is scanned in both directions up to 90 degrees (or until a leg is out of reach)
    for a sign change of ``det A``, which is then refined by Brent's method.

    Examples
    --------
    >>> from course_lib.models import parallel as pm
    >>> round(singular_rotation(pm.geometry(pm.three_rrr()), mode=(1, -1, 1)), 3)
    0.298
    """
    g = geometry
    start = _vector3(start, "start")

    def det_a(phi):
        pose = np.array([start[0], start[1], phi])
        return _kin.singularity(g, pose, _kin.inverse_kinematics(g, pose, mode=mode)).det_A

    found = []
    for sign in (1.0, -1.0):
        prev_phi, prev = start[2], det_a(start[2])
        for phi in start[2] + sign * np.linspace(0.01, math.pi / 2, 158):
            try:
                cur = det_a(phi)
            except _kin.UnreachablePoseError:
                break
            if np.sign(cur) != np.sign(prev):
                found.append(optimize.brentq(det_a, prev_phi, phi, xtol=1e-14))
                break
            prev_phi, prev = phi, cur
    if not found:
        raise PlatformDynamicsError(f"turning the platform at {start[:2].tolist()} in mode {mode} "
                                    "reaches no parallel singularity within +-90 degrees before "
                                    "a leg is out of reach; try another start or working mode.")
    return float(min(found, key=lambda a: abs(a - start[2])))


def through_parallel_singularity(dyn, *, start=(0.0, 0.0, 0.0), mode=(1, 1, 1), overshoot=0.3,
                                 duration=1.0, p=None) -> SingularCrossing:
    """A rest-to-rest rotation about the start position that crosses ``det A = 0``.

    The platform is turned from ``start`` (its position kept) in the direction where the
    working mode's ``det A`` first changes sign; the segment ends ``overshoot`` of the way
    beyond the singular angle (so the singular pose is passed at about
    ``1 / (1 + overshoot)`` of the rotation, where the platform still accelerates).

    Examples
    --------
    >>> from course_lib.models import parallel as pm
    >>> from course_lib import platform_dynamics as pd
    >>> crossing = pd.through_parallel_singularity(pd.dynamics(pm.three_rrr()))
    >>> round(float(crossing.singular_pose[2]), 3)
    -0.505
    """
    p = dyn._p(p)
    g = dyn.geometry(p)
    start = _vector3(start, "start")
    overshoot = _positive(overshoot, "overshoot")
    phi_s = singular_rotation(g, start, mode=mode)
    end = start.copy()
    end[2] = start[2] + (1 + overshoot) * (phi_s - start[2])
    seg = Segment(start, end, _positive(duration, "duration (s)"))
    frac = 1.0 / (1.0 + overshoot)
    tau = optimize.brentq(lambda s: s ** 3 * (10 - 15 * s + 6 * s * s) - frac, 0.0, 1.0)
    return SingularCrossing(segment=seg, singular_pose=np.array([start[0], start[1], phi_s]),
                            t_singular=tau * seg.duration)
