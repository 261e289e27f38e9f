"""Reference values of numeric analysis answers: a period, a peak force.

The ``quantity`` check kind (:func:`course_lib.check.quantity`) judges a single number a
student obtained from an analysis -- by hand, from a formula, from a simulation -- against the
value computed here for the same model and parameter values. :data:`QUANTITIES` is the table of
named reference functions ``f(model, params, *, amplitude) -> float``; a new analysis answer is
one entry.

* ``period``: without ``amplitude``, the small-oscillation period about the hanging equilibrium
  ``q = 0`` (the slowest mode, ``2 pi / omega``, omega the imaginary parts of the eigenvalues of
  the linearization ``M q'' + D q' + K q = 0``, ``K = dG/dq`` and ``D`` the viscous friction, by
  complex steps: the damped period when the model has friction); with ``amplitude`` (one degree of freedom, released from rest), the exact
  period: ``4 sqrt(J/k) K(sin^2(theta0/2))`` with the complete elliptic integral
  :func:`scipy.special.ellipk` when the model is a compound pendulum (``M = J`` constant,
  ``G = k sin(theta)``), else the quadrature of ``dt = dtheta / theta'`` over a quarter swing
  (:func:`scipy.integrate.quad`, in a variable that removes the turning-point singularity);
  friction is left out there (a damped swing has no period of its own at an amplitude).
* ``peak_force``: the largest pivot force ``|(R_x, R_y)|`` over a swing from rest at
  ``amplitude`` (one degree of freedom): on the swing, energy gives ``theta'(theta)`` and the
  EOM ``theta''(theta)``, so the force is a function of the angle, maximised over
  ``[0, amplitude]`` (a fine grid, then :func:`scipy.optimize.minimize_scalar`), no time
  integration.

The model is evaluated numerically through the compiled programs of the check reference
(:mod:`.reference`), at the model's default parameters or those the question gives.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import sympy as sp
from scipy import integrate, optimize, special

from .normalize import AnswerError
from .reference import reference

__all__ = ["Quantity", "QUANTITIES", "resolve", "quantity_value", "alternatives", "Evaluator"]

_H = 1e-20


class Evaluator:
    """A model's M, G, V, forcing and outputs as functions of the state at fixed parameters."""

    def __init__(self, model, params):
        self.ref = reference(model)
        self.params = {k: float(v) for k, v in params.items()}
        self.n = self.ref.n

    def env(self, q, qd=None, qdd=None):
        q = np.atleast_2d(np.asarray(q, dtype=complex if np.iscomplexobj(q) else float))
        size = q.shape[1]
        ref = self.ref
        env = {p: np.full(size, self.params[p]) for p in ref.parameters}
        zeros = np.zeros((self.n, size))
        for name, values in ((ref.q, q), (ref.rates, zeros if qd is None else qd),
                             (ref.accelerations, zeros if qdd is None else qdd)):
            for i, key in enumerate(name):
                env[key] = np.asarray(values)[i]
        for r in ref.inputs:
            env[r] = np.zeros(size)
        env["t"] = np.zeros(size)
        return env

    def M(self, q):
        return self.ref.M(self.env(q))

    def G(self, q):
        return -self.ref.F(self.env(q))

    def V(self, q):
        return self.ref.V(self.env(q))

    def forcing(self, q, qd):
        return self.ref.F(self.env(q, qd))

    def output(self, name, q, qd, qdd):
        return self.ref.output_program(name).run(self.env(q, qd, qdd), magnitudes=False)[0][0]


def _one_dof(ev, what):
    if ev.n != 1:
        raise AnswerError("invalid", f"the {what} at an amplitude is defined here for models with "
                                     f"one degree of freedom; this model has {ev.n}. This is a "
                                     "problem in the question itself.")


def _small_period(ev):
    """``2 pi / omega`` of the slowest oscillating mode of ``M q'' + D q' + K q = 0`` about
    ``q = 0`` (``K = dG/dq``, ``D = -dforcing/dq'``, by complex steps; D = 0 without friction)."""
    n = ev.n
    zero = np.zeros((n, 1))
    K, D = np.zeros((n, n)), np.zeros((n, n))
    for j in range(n):
        q = zero.astype(complex)
        q[j] += 1j * _H
        K[:, j] = np.imag(ev.G(q))[:, 0] / _H
        D[:, j] = -np.imag(ev.forcing(zero, q))[:, 0] / _H
    M = np.real(ev.M(zero))[..., 0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    lam = np.linalg.eigvals(A)
    if np.real(lam).max() > 1e-9 * np.abs(lam).max():
        raise AnswerError("invalid", "q = 0 is not a stable equilibrium of this model with these "
                                     "parameters, so it has no small-oscillation period.")
    omega = np.imag(lam)[np.imag(lam) > 1e-9 * max(np.abs(lam).max(), 1e-300)]
    if not omega.size:
        raise AnswerError("invalid", "this model does not oscillate about q = 0 with these "
                                     "parameters (overdamped), so it has no period.")
    return float(2 * np.pi / omega.min())


def _compound(ev):
    """``(J, k)`` when ``M = J`` and ``G = k sin(theta)`` (a compound pendulum), else None."""
    th = np.linspace(0.3, 2.8, 7)[None]
    M = ev.M(th)[0, 0]
    G = ev.G(th)[0]
    k = G / np.sin(th[0])
    if np.allclose(M, M[0], rtol=1e-12) and np.allclose(k, k[0], rtol=1e-12) and k[0] > 0:
        return float(M[0]), float(k[0])
    return None


def _swing_rate(ev, theta, amplitude):
    """``theta'`` on a swing from rest at ``amplitude`` (energy conservation)."""
    th = np.atleast_1d(theta)[None]
    drop = ev.V(np.array([[amplitude]]))[0] - ev.V(th)
    return np.sqrt(np.maximum(2 * drop / ev.M(th)[0, 0], 0.0))


def period(model, params, *, amplitude=None):
    """The period of free oscillation (see the module docstring)."""
    ev = Evaluator(model, params)
    if amplitude is None:
        return _small_period(ev)
    _one_dof(ev, "period")
    th0 = abs(float(amplitude))
    if not 0 < th0 < np.pi:
        raise AnswerError("invalid", f"the amplitude must lie between 0 and pi (rad); the "
                                     f"question gives {amplitude}.")
    compound = _compound(ev)
    if compound is not None:
        J, k = compound
        return float(4 * np.sqrt(J / k) * special.ellipk(np.sin(th0 / 2) ** 2))

    def dt(phi):  # theta = th0 sin(phi): dtheta = th0 cos(phi) dphi, regular at phi = pi/2
        theta = th0 * np.sin(phi)
        rate = _swing_rate(ev, theta, th0)[0]
        return th0 * np.cos(phi) / rate if rate > 0 else 0.0
    value, _ = integrate.quad(dt, 0.0, np.pi / 2, epsabs=0, epsrel=1e-12, limit=200)
    return float(4 * value)


def _pivot_force(ev, theta, amplitude, names):
    th = np.atleast_1d(np.asarray(theta, dtype=float))[None]
    rate = _swing_rate(ev, th[0], amplitude)[None]
    acc = ev.forcing(th, rate) / ev.M(th)[0, 0]
    parts = [ev.output(n, th, rate, acc) for n in names]
    return np.sqrt(sum(np.real(p) ** 2 for p in parts))


def peak_force(model, params, *, amplitude=None, outputs=("R_x", "R_y")):
    """The largest pivot force over a swing from rest at ``amplitude`` (module docstring)."""
    ev = Evaluator(model, params)
    _one_dof(ev, "peak force")
    if amplitude is None:
        raise AnswerError("invalid", "the peak force needs the amplitude of the swing: "
                                     "amplitude=... (rad); this is a problem in the question.")
    th0 = abs(float(amplitude))
    grid = np.linspace(0.0, th0, 2001)
    force = _pivot_force(ev, grid, th0, outputs)
    k = int(np.argmax(force))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = optimize.minimize_scalar(lambda x: -_pivot_force(ev, x, th0, outputs)[0],
                                    bounds=(lo, hi), method="bounded",
                                    options={"xatol": 1e-12})
    return float(max(force[k], -best.fun))


def _static_force(model, params, *, amplitude=None, outputs=("R_x", "R_y")):
    ev = Evaluator(model, params)
    zero = np.zeros((1, 1))
    parts = [ev.output(n, zero, zero, zero) for n in outputs]
    return float(np.sqrt(sum(np.real(p[0]) ** 2 for p in parts)))


@dataclass(frozen=True)
class Quantity:
    """One named analysis answer.

    Attributes
    ----------
    name, label, unit : str
    compute : callable
        ``compute(model, params, *, amplitude) -> float``.
    amplitude : {"optional", "required"}
    related : tuple of (key, text, callable)
        Values a student plausibly gives instead (a faulty shortcut), each
        ``f(model, params, *, amplitude) -> float`` with the sentence that explains it.
    """

    name: str
    label: str
    unit: str
    compute: Callable
    amplitude: str = "optional"
    related: tuple = field(default_factory=tuple)
    mutations: bool = True   # False: the model's mistakes explain no value of it (stage 06's runs)


def _small_instead(model, params, *, amplitude=None):
    return None if amplitude is None else period(model, params)


#: The named reference functions of the ``quantity`` check.
QUANTITIES = {
    "period": Quantity(
        "period", "period", "s", period,
        related=(("small_angle_period", "Your value is the small-oscillation period (sin(theta) "
                  "~ theta): at a large amplitude the restoring torque grows more slowly than "
                  "the angle, so the swing takes longer; the exact period has the complete "
                  "elliptic integral K(sin(theta0/2)**2).", _small_instead),)),
    "peak_force": Quantity(
        "peak_force", "peak pivot force", "N", peak_force, amplitude="required",
        related=(("static_weight", "Your value is the pivot force at rest (the weight alone): "
                  "at the bottom of the swing the pivot also supplies the centripetal force, "
                  "m a theta_dot**2, of the moving centre of mass.", _static_force),)),
}


@dataclass(frozen=True)
class Spec:
    """A quantity question, resolved: which quantity, where, how precise."""

    name: str
    quantity: Quantity
    amplitude: float | None
    parameters: dict
    rtol: float


def resolve(opts) -> Spec:
    """The :class:`Spec` of the options of a ``quantity`` check, or an AnswerError."""
    name = opts.get("name")
    if name not in QUANTITIES:
        close = difflib.get_close_matches(str(name), list(QUANTITIES), n=1)
        raise AnswerError("invalid", f"unknown quantity {name!r}"
                                     + (f" (did you mean {close[0]!r}?)" if close else "")
                                     + f"; known: {', '.join(QUANTITIES)}. This is a problem in "
                                       "the question itself.")
    q = QUANTITIES[name]
    amplitude = opts.get("amplitude")
    try:
        amplitude = None if amplitude is None else float(amplitude)
        rtol = float(opts.get("rtol", 1e-3))
    except (TypeError, ValueError):
        raise AnswerError("invalid", "amplitude and rtol must be numbers; this is a problem in "
                                     "the question itself.") from None
    if q.amplitude == "required" and amplitude is None:
        raise AnswerError("invalid", f"the {q.label} needs amplitude=... (rad); this is a "
                                     "problem in the question itself.")
    params = opts.get("parameters") or {}
    if not isinstance(params, dict):
        raise AnswerError("invalid", "parameters must be a dict of values by name; this is a "
                                     "problem in the question itself.")
    return Spec(name, q, amplitude, dict(params), rtol)


def _values(model, parameters):
    try:
        vector = model.parameter_values(parameters)
    except (KeyError, TypeError, ValueError) as err:
        raise AnswerError("invalid", f"{err} This is a problem in the question itself.") from None
    return dict(zip(model.parameter_names, vector, strict=True))


def quantity_value(model, spec) -> float:
    """The model's value of the quantity ``spec`` asks for."""
    return spec.quantity.compute(model, _values(model, spec.parameters),
                                 amplitude=spec.amplitude)


def _mutated(params, mutation):
    """Parameter values of a mutation that only substitutes parameters, else None."""
    if not mutation.subs or mutation.piece_subs or mutation.transform or mutation.source:
        return None
    symbols = {sp.Symbol(k): sp.Float(v) for k, v in params.items()}
    out = dict(params)
    for key, expr in mutation.subs.items():
        if key not in params:
            return None
        value = sp.sympify(expr).xreplace(symbols)
        if value.free_symbols:
            return None
        out[key] = float(value)
    return out


def _number_text(value):
    return f"{value:.6g}"


def _given_left_out(model, params, spec):
    """``(key, text, value)``: the values with one parameter the question sets left at the
    model's default (the question's ``parameters`` not put in)."""
    defaults = _values(model, {})
    q = spec.quantity
    for name in sorted(spec.parameters):
        if name not in defaults or np.isclose(defaults[name], params[name], rtol=1e-12, atol=0):
            continue
        text = (f"Your value is the {q.label} with {name} = {_number_text(defaults[name])}, the "
                f"model's default, instead of {name} = {_number_text(params[name])}, which this "
                "question sets: put in every parameter value the question gives ("
                + ", ".join(f"{k} = {_number_text(v)}" for k, v in sorted(spec.parameters.items()))
                + ").")
        yield f"parameter_default[{name}]", text, _safe(q.compute, model,
                                                       {**params, name: defaults[name]},
                                                       spec.amplitude)
    changed = {k for k in spec.parameters if k in defaults and not np.isclose(
        defaults[k], params[k], rtol=1e-12, atol=0)}
    if len(changed) > 1:
        text = (f"Your value is the {q.label} at the model's default parameter values; this "
                "question sets " + ", ".join(f"{k} = {_number_text(params[k])}"
                                             for k in sorted(changed))
                + ": put them in.")
        yield "parameter_default[all]", text, _safe(q.compute, model,
                                                    {**params, **{k: defaults[k] for k in changed}},
                                                    spec.amplitude)


def _mutation_text(q, m, params, mp, spec, model):
    """"Your value is the period of the model in which ..." -- with the mutation's own
    explanation, unless the question's parameters already make part of it true (``I = 0``
    given: "the link has a rotational inertia I" would be false), then what differs."""
    text = f"Your value is the {q.label} of the model in which {m.title}."
    given = set(spec.parameters)
    idle = [k for k in m.subs if k in given and np.isclose(mp[k], params[k], rtol=1e-12, atol=0)]
    if not idle:
        return f"{text} {m.explanation}"
    described = {str(p.symbol): p for p in model.parameters}
    changed = [k for k in m.subs if k not in idle]

    def what(k):
        par = described.get(k)
        about = f" ({par.description})" if par is not None and par.description else ""
        return (f"{k}{about} is {_number_text(params[k])} in this question, not "
                f"{_number_text(mp[k])}")
    return (f"{text} This question sets {', '.join(f'{k} = {_number_text(params[k])}' for k in idle)}"
            f" itself; what differs from its model is that {join_words([what(k) for k in changed])}.")


def join_words(items):
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def alternatives(ref, spec):
    """``(key, text, value)`` of the plausible wrong values, most telling first, lazily."""
    model = ref.model
    params = _values(model, spec.parameters)
    q = spec.quantity
    for key, text, f in q.related:
        yield key, text, _safe(f, model, params, spec.amplitude)
    yield from _given_left_out(model, params, spec)
    if not q.mutations:
        return
    from .diagnose import admissible
    for m in admissible(ref, ref.catalogue()):
        mp = _mutated(params, m)
        if mp is None or all(np.isclose(mp[k], params[k], rtol=1e-12, atol=0) for k in m.subs):
            continue  # not a mutation of this question's model (it sets those values itself)
        text = _mutation_text(q, m, params, mp, spec, model)
        yield m.key, text, _safe(q.compute, model, mp, spec.amplitude)
        for key, more, f in q.related:
            value = _safe(f, model, mp, spec.amplitude)
            yield f"{m.key}+{key}", f"{text} Also: {more}", value


def _safe(f, model, params, amplitude):
    try:
        value = f(model, params, amplitude=amplitude)
    except (AnswerError, ArithmeticError, ValueError):
        return None
    return None if value is None or not np.isfinite(value) or value <= 0 else float(value)


# the families' quantities (e.g. the vehicle's), registered at import and added now that the
# table is loaded (docs/LAYOUT.md, "The register() protocol")
from ..models.catalogue import ready as _ready  # noqa: E402 - after QUANTITIES is complete

_ready("quantities", QUANTITIES)
