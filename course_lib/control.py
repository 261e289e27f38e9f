"""Controllers for the catalogue models: LQR, pole placement, feedback linearization, swing-up.

The linear designs stand on the Python Control Systems Library (``control.lqr``,
``control.place``, ``control.ctrb``) applied to :func:`course_lib.linearize`'s ``A, B``; nothing
here solves a Riccati equation or places poles by hand. What is written here is what the library
does not have: the plant with the motor current as an optional extra state (:func:`plant`), the
performance functional evaluated on a simulated response (:func:`cost`), the input-output
linearization of one coordinate derived symbolically from the model's ``M u' = forcing``
(:func:`feedback_linearization`), a cascade on it, the energy-based swing-up of Astrom and
Furuta, the sensitivity of the required input to a parameter (:func:`input_sensitivity`), and
the performance functional over a grid of the pendulum's gains (:func:`performance_grid`, with
the reason it integrates by hand in its docstring).

Every controller is a small frozen dataclass that is also a callable ``r(t, x)``, so it goes
straight into ``cl.simulate(model, x0, t_span, inputs=controller)`` (or
:meth:`Plant.simulate`); ``limit=10.0`` clips the input to +-10 (the QUBE's +-10 V amplifier).

Why the current is not in the EOM: :class:`course_lib.eom.EOM` holds second-order mechanics
(``M u' = forcing``). With ``furuta_pendulum(inductance=True)`` the mechanics are driven by the
current and the model declares ``L_m i_m' = V_m - R_m i_m - k_m n_g theta1'``;
:class:`Plant` appends that state, so ``x = [q, u, i_m]`` with input ``V_m``, and
:meth:`Plant.linearize` appends its (exactly linear) row to the mechanical ``A, B``.

What this module does not do: generate C for a controller (:mod:`course_lib.realtime`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp
from scipy.integrate import simpson
from scipy.optimize import brentq

from .symbols import to_plain

__all__ = ["Plant", "plant", "StateFeedback", "lqr", "place", "cost", "Controllability",
           "controllability", "IOLinearization", "feedback_linearization", "FeedbackLinearizing",
           "Cascade", "SwingUp", "Sensitivity", "input_sensitivity", "GainGrid",
           "performance_grid", "ControlError"]


class ControlError(ValueError):
    """A controller cannot be designed or applied as asked; the message says why and what to do."""


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _clip(r, limit):
    return r if limit is None else np.clip(r, -limit, limit)


# --- the plant --------------------------------------------------------------------------------
@dataclass(eq=False)
class Plant:
    """The numeric plant ``x' = f(t, x, r)`` of a model at fixed parameters.

    Attributes
    ----------
    model : Model
    p : ndarray
        The parameter vector (canonical order).
    numeric : NumericModel
        The mechanics (:func:`course_lib.codegen.numeric`).
    state_names, input_names : tuple of str
        ``x = [q, q']`` plus ``i_m`` when the model keeps the inductance; its inputs (``V_m``).
    electrical : tuple or None
        ``(L_m, R_m, k_m * n_g)`` when the current is a state.
    """

    model: object
    p: np.ndarray
    numeric: object
    state_names: tuple
    input_names: tuple
    electrical: tuple | None = None

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def rhs(self, t, x, r):
        """``x'`` (ndarray, ``(n_states,)``) at state ``x`` and input vector ``r``."""
        x = np.asarray(x, float)
        r = np.atleast_1d(np.asarray(r, float))
        if self.electrical is None:
            return self.numeric.rhs(t, x, r, self.p)
        L, R, k = self.electrical
        n = len(x) - 1
        mech = self.numeric.rhs(t, x[:n], x[n:], self.p)
        return np.append(mech, (r[0] - R * x[n] - k * x[n // 2]) / L)

    def closed_loop(self, controller):
        """The plain ``rhs(t, x)`` of the plant under ``controller(t, x) -> r``."""
        return lambda t, x: self.rhs(t, x, controller(t, x))

    def simulate(self, x0, t_span, controller, **options):
        """:func:`course_lib.simulate` of the closed loop; options as there."""
        from .simulate import simulate
        if self.electrical is None:
            return simulate(self.numeric, x0, t_span, p=self.p, inputs=controller, **options)
        return simulate(self.closed_loop(controller), x0, t_span, **options)

    def linearize(self, equilibrium=None, inputs0=None):
        """:func:`course_lib.linearize` of the mechanics, with the current's row appended.

        With the current as a state, ``inputs0`` is the voltage held there (0 at rest) and
        ``Linearization.symbolic`` is that of the current-driven mechanics alone.
        """
        from dataclasses import replace

        from .linear import linearize
        values = dict(zip(self.numeric.parameter_names, self.p, strict=True))
        if self.electrical is None:
            return linearize(self.model, equilibrium, inputs0, p=values)
        lin = linearize(self.model, equilibrium, None, p=values)
        L, R, k = self.electrical
        nx = lin.A.shape[0]
        A = np.zeros((nx + 1, nx + 1))
        A[:nx, :nx], A[:nx, nx] = lin.A, lin.B[:, 0]
        A[nx, nx // 2], A[nx, nx] = -k / L, -R / L
        B = np.zeros((nx + 1, 1))
        B[nx, 0] = 1.0 / L
        C = np.hstack([lin.C, np.zeros((lin.C.shape[0], 1))])
        x0 = np.append(lin.x0, 0.0)
        r0 = np.zeros(1) if inputs0 is None else np.atleast_1d(np.asarray(inputs0, float))
        return replace(lin, A=A, B=B, C=C, D=np.zeros((C.shape[0], 1)),
                       state_names=self.state_names, input_names=self.input_names, x0=x0, r0=r0)


def plant(model, *, p=None, backend="python") -> Plant:
    """The numeric plant of a model: its right-hand side, plus the current when it is a state.

    Parameters
    ----------
    model : Model
    p : dict, optional
        Parameter values by name (default the model's defaults).
    backend : str
        As :func:`course_lib.codegen.numeric`.

    Examples
    --------
    >>> import course_lib as cl
    >>> fast = cl.control.plant(cl.furuta_pendulum(inductance=True))
    >>> fast.state_names, fast.input_names
    (('theta1', 'theta2', 'theta1_dot', 'theta2_dot', 'i_m'), ('V_m',))
    >>> round(float(fast.linearize().eigenvalues()[0].real))    # -R_m/L_m, the electrical pole
    -7241
    """
    from .codegen import numeric
    if not hasattr(model, "parameter_values"):
        raise ControlError(f"plant needs a catalogue Model (e.g. cl.furuta_pendulum()), got "
                           f"{type(model).__name__}.")
    pv = model.parameter_values(p or {})
    f = numeric(model, backend=backend)
    states = tuple(str(to_plain(s)) for s in list(model.q) + list(model.q.diff()))
    elec = model.derived.get("electrical")
    if elec is None:
        return Plant(model, pv, f, states, tuple(f.input_names))
    values = dict(zip(f.parameter_names, pv, strict=True))
    ng = values.get("n_g", 1.0)
    return Plant(model, pv, f, states + (str(to_plain(elec["state"])),),
                 (str(to_plain(elec["input"])),),
                 (values["L_m"], values["R_m"], values["k_m"] * ng))


# --- linear designs on python-control ----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StateFeedback:
    """``r = r0 - K (x - x0)``, clipped to ``+-limit``; angles' deviations wrapped to [-pi, pi).

    Attributes
    ----------
    K : ndarray, ``(m, nx)``
    x0, r0 : ndarray
        The equilibrium it regulates to.
    limit : float or None
    P, E : ndarray or None
        LQR only: the Riccati solution (``J* = x0' P x0``) and the closed-loop poles.
    Q, R : ndarray or None
        LQR only: the weights of ``J = int x'Qx + r'Rr dt``.
    n_angles : int
        How many leading states are angles (wrapped).
    """

    K: np.ndarray
    x0: np.ndarray
    r0: np.ndarray
    limit: float | None = None
    P: np.ndarray | None = None
    E: np.ndarray | None = None
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    n_angles: int = 0

    def __call__(self, t, x):
        dx = np.asarray(x, float) - self.x0
        dx[:self.n_angles] = _wrap(dx[:self.n_angles])
        return _clip(self.r0 - self.K @ dx, self.limit)


def _lin_ab(lin):
    if not hasattr(lin, "A") or not hasattr(lin, "B"):
        raise ControlError(f"expected a Linearization (cl.linearize(...) or Plant.linearize()), "
                           f"got {type(lin).__name__}.")
    return lin.A, lin.B


def _n_angles(lin):
    return sum(1 for s in lin.state_names if s.startswith("theta") and not s.endswith("_dot"))


def lqr(lin, Q, R, *, limit=None) -> StateFeedback:
    """LQR state feedback (``control.lqr``) minimising ``J = int x'Qx + r'Rr dt``.

    Examples
    --------
    >>> import numpy as np, sympy as sp, course_lib as cl
    >>> up = cl.control.plant(cl.furuta_pendulum()).linearize({"theta2": sp.pi})
    >>> ctrl = cl.control.lqr(up, np.diag([5, 1, 0, 0]), [[1.0]], limit=10.0)
    >>> bool(np.all(ctrl.E.real < 0)), ctrl.K.shape
    (True, (1, 4))
    """
    import control
    A, B = _lin_ab(lin)
    Q, R = np.atleast_2d(np.asarray(Q, float)), np.atleast_2d(np.asarray(R, float))
    if Q.shape != A.shape or R.shape != (B.shape[1],) * 2:
        raise ControlError(f"Q must be {A.shape} and R {(B.shape[1],) * 2} for the states "
                           f"{list(lin.state_names)} and inputs {list(lin.input_names)}; got "
                           f"Q {Q.shape}, R {R.shape}.")
    if not controllability(lin).controllable:
        raise ControlError("the linearization is not controllable: no LQR gain stabilizes it "
                           "(see cl.control.controllability).")
    K, P, E = control.lqr(A, B, Q, R)
    return StateFeedback(np.asarray(K), lin.x0, lin.r0, limit, np.asarray(P), np.asarray(E), Q,
                         R, _n_angles(lin))


def place(lin, poles, *, limit=None) -> StateFeedback:
    """Pole placement (``control.place``): ``eig(A - B K) = poles``."""
    import control
    A, B = _lin_ab(lin)
    if len(poles) != A.shape[0]:
        raise ControlError(f"give {A.shape[0]} poles (one per state), got {len(poles)}.")
    K = np.atleast_2d(control.place(A, B, poles))
    return StateFeedback(K, lin.x0, lin.r0, limit, n_angles=_n_angles(lin))


def cost(result, Q, R, *, x0=None, r0=None) -> float:
    """``J = int (x-x0)'Q(x-x0) + (r-r0)'R(r-r0) dt`` from a simulated response (Simpson's rule).

    ``result`` is a :class:`~course_lib.simulate.SimulationResult` (sample it densely with
    ``t_eval``) or a tuple ``(t, x, r)`` of arrays ``(N,)``, ``(N, nx)``, ``(N, m)``.
    """
    t, x, r = (result.t, result.x, result.r) if hasattr(result, "t") else result
    if r is None:
        raise ControlError("the response carries no inputs r; pass (t, x, r) with r the inputs "
                           "the controller applied.")
    dx = np.asarray(x) - (0 if x0 is None else x0)
    dr = np.asarray(r).reshape(len(t), -1) - (0 if r0 is None else r0)
    integrand = (np.einsum("ni,ij,nj->n", dx, np.asarray(Q), dx)
                 + np.einsum("ni,ij,nj->n", dr, np.atleast_2d(R), dr))
    return float(simpson(integrand, x=np.asarray(t)))


@dataclass(frozen=True)
class Controllability:
    """``matrix = [B, AB, ..., A^(n-1) B]`` (``control.ctrb``) and the modes the input cannot move.

    ``rank`` is ``n`` minus the number of uncontrollable eigenvalues by the Popov-Belevitch-Hautus
    test (``rank [A - lambda I, B] < n``), which stays reliable when the poles are far apart
    (the motor current's pole is ~700x faster than the mechanics, so the columns of the Kalman
    matrix span eighteen orders of magnitude); ``uncontrollable`` lists those eigenvalues.
    """

    matrix: np.ndarray
    rank: int
    n: int
    uncontrollable: tuple

    @property
    def controllable(self) -> bool:
        return self.rank == self.n


def controllability(lin) -> Controllability:
    """Kalman's matrix (``control.ctrb``) and the PBH rank test of ``(A, B)``.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> cl.control.controllability(cl.linearize(cl.furuta_pendulum(), {"theta2": sp.pi})).rank
    4
    """
    import control
    A, B = _lin_ab(lin)
    n = A.shape[0]
    lost = []
    for lam in np.linalg.eigvals(A):
        H = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(H / max(np.max(np.abs(H)), 1e-300), compute_uv=False)
        if s[n - 1] < 1e-9:
            lost.append(complex(lam))
    return Controllability(np.asarray(control.ctrb(A, B)), n - len(lost), n, tuple(lost))


# --- input-output linearization ----------------------------------------------------------------
@dataclass(eq=False)
class IOLinearization:
    """``y'' = alpha(x) + beta(x) r`` for a coordinate ``y``, derived from ``M u' = forcing``.

    Attributes
    ----------
    output : str
    alpha, beta : sympy.Expr
        In plain names (``theta2``, ``theta1_dot``, parameters).
    authority_lost : tuple of float
        The values of ``output``'s partner coordinates where ``beta = 0`` at :attr:`p` -- the
        configurations in which the input cannot move ``y`` (the Furuta pendulum: horizontal).
    lost_in : str
        The coordinate those values are of.
    plant : Plant
    """

    output: str
    alpha: sp.Expr
    beta: sp.Expr
    authority_lost: tuple
    lost_in: str
    plant: Plant
    _fns: tuple = field(default=(), repr=False)
    _internal: tuple | None = field(default=None, repr=False)

    def evaluate(self, x):
        """``(alpha, beta)`` at state ``x``."""
        return tuple(float(f(*x, *self.plant.p)) for f in self._fns)

    def internal_dynamics(self, *, target=np.pi):
        """``A`` (2, 2) of the other coordinate's motion with ``y`` held at ``target``, at rest.

        With ``y = target`` and ``y' = y'' = 0`` the unactuated row of ``M q'' = forcing`` leaves
        ``M[k, j] q_j'' = forcing_k``; its Jacobian in ``(q_j, q_j')`` there. For the Furuta
        pendulum held upright it is ``[[0, 1], [0, 0]]``: a double integrator, so the arm's
        angle grows without bound (linearly) after any transient.
        """
        if self._internal is None:
            raise ControlError(f"the row of {self.output} is actuated: it has no internal "
                               "dynamics of this form.")
        acc, (qj, wj, qk, wk) = self._internal
        sub = {qk: target, wk: 0.0, qj: 0.0, wj: 0.0}
        sub.update(dict(zip([s.symbol for s in self.plant.model.parameters], self.plant.p,
                            strict=True)))
        row = [float(acc.diff(v).subs(sub)) for v in (qj, wj)]
        return np.array([[0.0, 1.0], row])

    def controller(self, *, omega, zeta=1.0, target=np.pi, limit=None):
        """``r = (v - alpha)/beta`` with ``v = -omega^2 e - 2 zeta omega e'``, ``e = y - target``."""
        return FeedbackLinearizing(self, float(omega), float(zeta), float(target), limit)


def feedback_linearization(model, *, output="theta2", p=None) -> IOLinearization:
    """Input-output linearization of one coordinate of a model with one input.

    ``q'' = M^-1 (F0 + B r)`` with ``F0`` the forcing at ``r = 0`` and ``B`` its input
    coefficients; the row of ``output`` gives ``alpha = [M^-1 F0]_k`` and ``beta = [M^-1 B]_k``.
    Relative degree two wherever ``beta != 0``.

    Examples
    --------
    >>> import course_lib as cl
    >>> io = cl.control.feedback_linearization(cl.furuta_pendulum())
    >>> [round(a, 4) for a in io.authority_lost], io.lost_in    # pendulum horizontal
    ([1.5708, 4.7124], 'theta2')
    """
    from .codegen import _as_eom
    pl = plant(model, p=p)
    if pl.electrical is not None:
        raise ControlError("feedback linearization of the pendulum needs the voltage or torque "
                           "model: with the inductance the current adds a derivative (relative "
                           "degree 3); build furuta_pendulum(inductance=False).")
    _, eom = _as_eom(model)
    if len(eom.inputs) != 1:
        raise ControlError(f"feedback_linearization needs one input, {model.name} has "
                           f"{len(eom.inputs)}.")
    names = [str(to_plain(q)) for q in eom.q]
    if output not in names:
        raise ControlError(f"output must be one of the coordinates {names}, got {output!r}.")
    k = names.index(output)
    r = eom.inputs[0]
    F = sp.Matrix(eom.forcing)
    B = F.diff(r)
    F0 = F.subs(r, 0)
    M = sp.Matrix(eom.mass_matrix)
    adj, det = M.adjugate(), M.det()
    alpha = to_plain(sp.Matrix(adj * F0)[k] / det)
    beta = to_plain(sp.factor(sp.Matrix(adj * B)[k]) / det)
    states = [sp.Symbol(s) for s in pl.state_names]
    params = [s.symbol for s in model.parameters]
    fns = tuple(sp.lambdify(states + params, e, "math") for e in (alpha, beta))
    values = dict(zip(params, pl.p, strict=True))
    num = sp.numer(sp.together(beta)).subs(values)
    free = sorted(num.free_symbols, key=str)
    lost, where = (), output
    if len(free) == 1:   # sampled sign changes refined by brentq (every root, no closed form needed)
        where = str(free[0])
        g = sp.lambdify(free, num, "math")
        grid = np.linspace(0.0, 2 * np.pi, 721)
        vals = [g(v) for v in grid]
        lost = tuple(brentq(g, a, b, xtol=1e-14) for a, b, fa, fb in
                     zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True) if fa * fb < 0)
    internal = None
    if len(names) == 2 and sp.simplify(B[k]) == 0:
        j = 1 - k
        qj, wj, qk, wk = (sp.Symbol(s) for s in (names[j], names[j] + "_dot", names[k],
                                                  names[k] + "_dot"))
        internal = (to_plain(F0[k] / M[k, j]), (qj, wj, qk, wk))
    return IOLinearization(output, alpha, beta, lost, where, pl, fns, internal)


@dataclass(frozen=True, eq=False)
class FeedbackLinearizing:
    """``r = (v - alpha(x)) / beta(x)``, ``v = -omega^2 e - 2 zeta omega e'``: ``e'' = v``."""

    io: IOLinearization
    omega: float
    zeta: float
    target: float
    limit: float | None = None

    def __call__(self, t, x, target=None):
        k = self.io.plant.state_names.index(self.io.output)
        n = len(x) // 2
        e = _wrap(x[k] - (self.target if target is None else target))
        v = -self.omega**2 * e - 2 * self.zeta * self.omega * x[n + k]
        a, b = self.io.evaluate(x)
        if abs(b) < 1e-12:
            raise ControlError(f"the input has lost authority over {self.io.output} at "
                               f"{self.io.lost_in} = {x[self.io.plant.state_names.index(self.io.lost_in)]:.4g} "
                               f"(beta = 0); stay away from {self.io.authority_lost}.")
        return _clip(np.array([(v - a) / b]), self.limit)


@dataclass(frozen=True, eq=False)
class Cascade:
    """Outer loop on the arm, inner feedback-linearized loop on the pendulum.

    With the pendulum held at ``pi + delta`` the arm obeys ``theta1'' ~= c delta`` (the pendulum's
    own equation with ``theta2'' = 0``; ``c`` from :meth:`design`); the outer loop asks for
    ``delta = -(omega_o^2 theta1 + 2 zeta omega_o theta1') / c``, so the arm follows
    ``theta1'' = -omega_o^2 theta1 - 2 zeta omega_o theta1'`` once the inner loop (much faster)
    has converged.
    """

    inner: FeedbackLinearizing
    c: float
    omega: float
    zeta: float = 1.0
    max_tilt: float = 0.3

    @classmethod
    def design(cls, io: IOLinearization, *, omega_inner, omega_outer, zeta=1.0, limit=None,
               max_tilt=0.3):
        """``c = d(theta1'')/d(theta2)`` on ``theta2'' = 0`` at upright rest, from the model."""
        if omega_outer >= omega_inner / 3:
            raise ControlError(f"the cascade needs a fast inner loop: omega_inner = {omega_inner} "
                               f"should be at least 3x omega_outer = {omega_outer}.")
        pl = io.plant
        x0 = np.zeros(pl.n_states)
        x0[pl.state_names.index(io.output)] = np.pi

        def arm_acc(delta):
            x = x0.copy()
            x[pl.state_names.index(io.output)] += delta
            M = pl.numeric.mass_matrix(x, pl.p)
            F = pl.numeric.forcing(0.0, x, np.zeros(1), pl.p)
            k = pl.state_names.index(io.output)
            return (F[k] - 0.0) / M[k, 1 - k]   # theta_k'' = 0 in row k

        h = 1e-6
        c = (arm_acc(h) - arm_acc(-h)) / (2 * h)
        return cls(io.controller(omega=omega_inner, zeta=zeta, limit=limit), float(c),
                   float(omega_outer), float(zeta), float(max_tilt))

    def __call__(self, t, x):
        n = len(x) // 2
        delta = -(self.omega**2 * x[0] + 2 * self.zeta * self.omega * x[n]) / self.c
        delta = float(np.clip(delta, -self.max_tilt, self.max_tilt))
        return self.inner(t, x, target=self.inner.target + delta)


@dataclass(frozen=True, eq=False)
class SwingUp:
    """Energy pumping (Astrom & Furuta) that hands over to a state feedback near upright.

    The pendulum's energy ``E = J_p theta2'^2/2 + m2 g a2 (1 - cos theta2)`` (``J_p`` its inertia
    about the pivot, ``E_up = 2 m2 g a2`` upright at rest) changes as ``E' = theta2' (W -
    M12 theta1'')``, ``W`` the pendulum row's centrifugal and friction terms. The arm
    acceleration ``theta1'' = max_acc sat(gain (E_up - E)/E_up) sign(-M12 theta2')`` is the
    largest pumping rate the input allows while the energy is short (``sat`` clips to [-1, 1]; it
    brakes when the energy overshoots); the voltage that asks for it comes from the model's own
    ``theta1'' = alpha1 + beta1 r`` and is clipped to ``limit``. With ``max_acc`` above what the
    motor can give, the law is bang-bang on the sign of ``-M12 theta2'``: at every instant the
    input that raises ``E`` fastest. Within ``switch`` rad of upright the ``catch`` controller
    (LQR) takes over.

    Limits found in the tests: the pendulum's viscous friction takes ``b2 theta2'^2`` out, the
    arm can put in at most ``|M12 theta2'| theta1''_max`` with ``theta1''_max`` ~ 100 1/s^2 at
    +-10 V (less as the arm speeds up, the arm friction ``b1`` and the back-emf eating the
    motor's torque). With the catalogue's pendulum damping ``b2 = 5e-4 N m s/rad`` (damping ratio
    0.18: a swing from upright to upright loses ``8 b2 omega0`` ~ 0.043 J, more than the 0.030 J
    of upright energy) the two balance at a swing of about 100 degrees and no law of this family
    gets further; with ``b2 = 4e-4`` the pendulum is caught in a few seconds.
    """

    io: IOLinearization
    catch: StateFeedback
    gain: float = 50.0
    max_acc: float = 1000.0
    arm_damping: float = 0.0
    switch: float = 0.35
    limit: float | None = None

    @cached_property
    def _pendulum(self):
        pl = self.io.plant
        v = dict(zip(pl.numeric.parameter_names, pl.p, strict=True))
        x = np.zeros(pl.n_states)
        M0 = pl.numeric.mass_matrix(x, pl.p)
        Jp, mga = M0[1, 1], v["m2"] * v["g"] * v["a2"]
        # The last rise from the bottom to upright loses int b2 theta2' dtheta2 = 4 b2 omega0
        # (theta2' = 2 omega0 cos(theta2/2) on the separatrix): the pump aims that much higher.
        target = 2 * mga + 4 * v.get("b2", 0.0) * np.sqrt(mga / Jp)
        return Jp, mga, feedback_linearization(pl.model, output="theta1", p=dict(v)), target

    def energy(self, x):
        """``E`` of the pendulum (J), 0 hanging at rest."""
        Jp, mga = self._pendulum[:2]
        return 0.5 * Jp * x[3] ** 2 + mga * (1 - np.cos(x[1]))

    def __call__(self, t, x):
        if abs(_wrap(x[1] - np.pi)) < self.switch:
            return self.catch(t, x)
        pl = self.io.plant
        _, mga, arm, target = self._pendulum
        M = pl.numeric.mass_matrix(x, pl.p)
        # copysign: at rest (theta2' = 0) it still gives a direction, so the pump starts itself.
        push = np.copysign(1.0, -M[0, 1] * x[3])
        deficit = (target - self.energy(x)) / (2 * mga)
        acc = (self.max_acc * np.clip(self.gain * deficit, -1.0, 1.0) * push
               - self.arm_damping * x[2])
        a, b = arm.evaluate(x)
        return _clip(np.array([(acc - a) / b]), self.limit)


# --- sensitivity --------------------------------------------------------------------------------
@dataclass(eq=False)
class Sensitivity:
    """The input a motion needs, ``r(q, q', q'')`` (the actuated row of the EOM), and ``dr/dk``.

    Attributes
    ----------
    parameter : str
    required : sympy.Expr
        ``r = (M[0, :] q'' - F0[0]) / B[0]`` in plain names (``theta1_ddot``, ...).
    derivative : sympy.Expr
        ``d required / d parameter``.
    """

    parameter: str
    required: sp.Expr
    derivative: sp.Expr
    plant: Plant
    _fns: tuple = field(default=(), repr=False)

    def evaluate(self, x, qdd):
        """``(required, derivative)`` at state ``x`` and accelerations ``qdd``."""
        return tuple(float(f(*x, *qdd, *self.plant.p)) for f in self._fns)

    def finite_difference(self, x, qdd, *, h=1e-6):
        """``d required / d parameter`` by central differences of the generated numeric M, F."""
        pl, k = self.plant, self.plant.numeric.parameter_names.index(self.parameter)

        def required(pk):
            p = pl.p.copy()
            p[k] = pk
            M = pl.numeric.mass_matrix(x, p)
            F0 = pl.numeric.forcing(0.0, x, np.zeros(1), p)
            B = pl.numeric.forcing(0.0, x, np.ones(1), p) - F0
            return (M[0] @ qdd - F0[0]) / B[0]

        step = h * max(abs(pl.p[k]), 1e-3)
        return (required(pl.p[k] + step) - required(pl.p[k] - step)) / (2 * step)


def input_sensitivity(model, parameter="m2", *, p=None) -> Sensitivity:
    """The input the arm needs for a motion, and its derivative with respect to a parameter.

    Examples
    --------
    >>> import course_lib as cl
    >>> s = cl.control.input_sensitivity(cl.furuta_pendulum(actuator="torque", friction=False))
    >>> s.derivative.has(sp.Symbol("theta2_ddot")), s.derivative.has(sp.Symbol("m2"))
    (True, False)
    """
    from .codegen import _as_eom
    pl = plant(model, p=p)
    _, eom = _as_eom(model)
    names = [s.name for s in (q.symbol for q in model.parameters)]
    if parameter not in names:
        raise ControlError(f"parameter must be one of {names}, got {parameter!r}.")
    if len(eom.inputs) != 1:
        raise ControlError(f"input_sensitivity needs one input, {model.name} has "
                           f"{len(eom.inputs)}.")
    r = eom.inputs[0]
    F = sp.Matrix(eom.forcing)
    M = sp.Matrix(eom.mass_matrix)
    qdd = list(eom.udot)
    required = to_plain((sum((M[0, j] * qdd[j] for j in range(len(qdd))), sp.S.Zero)
                         - F[0].subs(r, 0)) / F[0].diff(r))
    derivative = sp.simplify(required.diff(sp.Symbol(parameter)))
    syms = ([sp.Symbol(s) for s in pl.state_names] + [sp.Symbol(str(to_plain(a))) for a in qdd]
            + [s.symbol for s in model.parameters])
    fns = tuple(sp.lambdify(syms, e, "math") for e in (required, derivative))
    return Sensitivity(parameter, required, derivative, pl, fns)


# --- the performance functional over a grid of the pendulum's gains ----------------------------
@dataclass(frozen=True)
class GainGrid:
    """The performance functional ``1/J`` of a controller over a grid of two gains.

    Attributes
    ----------
    law : str
        ``"lqr"`` or ``"cascade"``.
    kp, kd : ndarray
        The gains of the grid (columns, rows): the pendulum's proportional and derivative gains.
    nominal : tuple of float
        The design's own ``(kp, kd)``.
    performance : ndarray, ``(len(kd), len(kp))``
        ``1/J``; NaN where the closed loop did not hold the pendulum.
    held : ndarray of bool, same shape
        Within 90 degrees of upright throughout and back within 0.05 rad, at rest, at the end.
    seconds : float
        Wall time of the grid.
    """

    law: str
    kp: np.ndarray
    kd: np.ndarray
    nominal: tuple
    performance: np.ndarray
    held: np.ndarray
    seconds: float

    @property
    def fraction_held(self) -> float:
        """The share of the grid's gain pairs that hold the pendulum."""
        return float(self.held.mean())


def _batch_dynamics(pl):
    """``qdd(x, r)`` of the plant over a batch of states ``x`` (N, 4) and inputs ``r`` (N,)."""
    from .codegen import _as_eom
    _, eom = _as_eom(pl.model)
    states = [sp.Symbol(s) for s in pl.state_names]
    params = [s.symbol for s in pl.model.parameters]
    r = eom.inputs[0]
    rs = sp.Symbol("r_in")
    M = to_plain(sp.Matrix(eom.mass_matrix))
    F = to_plain(sp.Matrix(eom.forcing).subs(r, rs))
    m_of = sp.lambdify(states + params, [M[0, 0], M[0, 1], M[1, 1]], "numpy", cse=True)
    f_of = sp.lambdify(states + [rs] + params, [F[0], F[1]], "numpy", cse=True)

    def qdd(x, u):
        a, b, d = (np.broadcast_to(v, u.shape) for v in m_of(*x.T, *pl.p))
        f0, f1 = (np.broadcast_to(v, u.shape) for v in f_of(*x.T, u, *pl.p))
        det = a * d - b * b
        return np.stack([(d * f0 - b * f1) / det, (a * f1 - b * f0) / det], axis=1)
    return qdd


def performance_grid(plant_, controller, kp, kd, *, x0, T=5.0, dt=1e-3, Q, R,
                     limit=10.0) -> GainGrid:
    """``1/J``, ``J = int_0^T (x-x_up)'Q(x-x_up) + u'R u dt``, over a grid of the pendulum's gains.

    ``controller`` is the design whose pendulum gains the grid varies, the arm's kept: a
    :class:`StateFeedback` about upright (the grid replaces ``K[1]``, ``K[3]``, the pendulum's
    angle and rate gains, in V/rad and V s/rad) or a :class:`Cascade` (the grid replaces the
    inner loop's ``v = -kp e - kd e'``, in 1/s^2 and 1/s; the outer loop on the arm is kept).
    Every pair of ``kp`` x ``kd`` starts from ``x0`` on ``plant_`` (a :class:`Plant` of a
    two-angle model with one input, the Furuta pendulum) and is simulated for ``T`` s with the
    input clipped to ``+-limit``.

    Written here, not with :func:`scipy.integrate.solve_ivp`: the grid is hundreds of independent
    closed loops, which solve_ivp integrates one at a time (30 to 45 times slower for 30 x 30:
    benchmarks/bench_gain_grid.py); this integrates them together, as one NumPy batch, with the classical fixed-step Runge-Kutta
    method at ``dt`` (1 ms, well below the closed loops' time constants). On sample pairs that
    hold and that do not, tests/test_control.py finds the same verdict as solve_ivp at rtol 1e-10
    and ``1/J`` within 0.1 % (the clipped input's kinks cost the fixed step its order there).

    Examples
    --------
    >>> import course_lib as cl
    >>> pl = cl.control.plant(cl.furuta_pendulum())
    >>> hold = cl.control.lqr(pl.linearize({"theta2": np.pi}), np.diag([5, 10, 0.1, 0.1]), [[1]])
    >>> grid = cl.control.performance_grid(pl, hold, [20.0, 42.6], [3.0],
    ...                                    x0=[0, np.pi + 0.1, 0, 0], T=3.0,
    ...                                    Q=np.diag([0.25, 4, 0.01, 1]), R=[[0.2]])
    >>> grid.performance.shape, grid.held.tolist()     # 20 V/rad on the angle is too little
    ((1, 2), [[False, True]])
    """
    import time

    start = time.perf_counter()
    if not isinstance(plant_, Plant) or plant_.n_states != 4 or plant_.electrical is not None:
        raise ControlError("performance_grid needs the Plant of a model with two angles and one "
                           "input, without the motor current as a state: "
                           "cl.control.plant(cl.furuta_pendulum()).")
    KP, KD = np.meshgrid(np.asarray(kp, float), np.asarray(kd, float))
    kp_all, kd_all = KP.ravel(), KD.ravel()
    if isinstance(controller, StateFeedback):
        law_name, x_up = "lqr", np.asarray(controller.x0, float)
        K = np.tile(np.asarray(controller.K, float).reshape(1, -1), (kp_all.size, 1))
        nominal = (float(K[0, 1]), float(K[0, 3]))
        K[:, 1], K[:, 3] = kp_all, kd_all

        def law(x):
            dx = x - x_up
            dx[:, :2] = _wrap(dx[:, :2])
            return -np.einsum("ni,ni->n", K, dx)
    elif isinstance(controller, Cascade):
        law_name, inner = "cascade", controller.inner
        x_up = np.array([0.0, inner.target, 0.0, 0.0])
        nominal = (inner.omega**2, 2 * inner.zeta * inner.omega)
        syms = ([sp.Symbol(s) for s in plant_.state_names]
                + [s.symbol for s in plant_.model.parameters])
        alpha, beta = (sp.lambdify(syms, e, "numpy", cse=True)
                       for e in (inner.io.alpha, inner.io.beta))
        c, wo, zo, tilt = controller.c, controller.omega, controller.zeta, controller.max_tilt

        def law(x):
            delta = np.clip(-(wo**2 * x[:, 0] + 2 * zo * wo * x[:, 2]) / c, -tilt, tilt)
            e = _wrap(x[:, 1] - inner.target - delta)
            v = -kp_all * e - kd_all * x[:, 3]
            a, b = alpha(*x.T, *plant_.p), beta(*x.T, *plant_.p)
            return (v - a) / np.where(np.abs(b) < 1e-12, np.nan, b)
    else:
        raise ControlError(f"performance_grid varies the pendulum gains of a StateFeedback "
                           f"(cl.control.lqr about upright) or of a Cascade, got "
                           f"{type(controller).__name__}.")
    qdd = _batch_dynamics(plant_)
    n, steps = kp_all.size, int(round(T / dt))
    x = np.tile(np.asarray(x0, float), (n, 1))
    weights, r_weight = np.diag(np.asarray(Q, float)), float(np.atleast_2d(R)[0, 0])

    def integrand(x, u):
        dx = x - x_up
        dx[:, :2] = _wrap(dx[:, :2])
        return dx**2 @ weights + r_weight * u**2

    def rhs(x):
        u = np.clip(law(x), -limit, limit) if limit is not None else law(x)
        return np.concatenate([x[:, 2:], qdd(x, u)], axis=1), u

    J = np.zeros(n)
    held = np.ones(n, dtype=bool)
    with np.errstate(all="ignore"):
        k1, u = rhs(x)
        for _ in range(steps):
            g0 = integrand(x, u)
            k2, _ = rhs(x + 0.5 * dt * k1)
            k3, _ = rhs(x + 0.5 * dt * k2)
            k4, _ = rhs(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            k1, u = rhs(x)
            J += 0.5 * dt * (g0 + integrand(x, u))        # the trapezoidal rule on the samples
            held &= np.abs(_wrap(x[:, 1] - x_up[1])) < np.pi / 2
        at_rest = (np.abs(_wrap(x[:, 1] - x_up[1])) < 0.05) & (np.abs(x[:, 3]) < 0.5)
        held &= at_rest & np.isfinite(J)
        performance = np.where(held, 1.0 / J, np.nan)
    shape = KP.shape
    return GainGrid(law_name, np.asarray(kp, float), np.asarray(kd, float), nominal,
                    performance.reshape(shape), held.reshape(shape),
                    time.perf_counter() - start)
