"""Stage 07's analysis answers about the vehicle in a turn: entries of the ``quantity`` check.

:data:`QUANTITIES`, added to :data:`course_lib.check.analysis.QUANTITIES` by the family's
``register()`` (:mod:`course_lib.families.vehicle`), each a reference computed from the model
itself, never a closed form typed in here, with the plausible wrong values a student gives
instead:

* ``roll_gain`` -- the steady-state roll angle per lateral acceleration, ``phi / a_y``
  (rad s^2/m), from the steady turn of the model's own equations at a small steering angle
  (``a_y = U r``; :func:`scipy.optimize.fsolve` on the accelerations). Mistakes: the gravity
  moment of the rolled body left out (``m_s h_g / (K_f + K_r)``), the height of the roll
  centre ``h_r`` taken for the roll arm ``h_g``, or their sum.
* ``steady_yaw_rate`` -- the yaw rate (rad/s) the vehicle settles to after a steering step of
  ``amplitude`` rad on both front wheels. Mistakes: the kinematic (neutral-steer) value
  ``U delta / L``; one tyre's cornering stiffness per axle in the bicycle model.
* ``raw_dae_rank`` -- the rank of the matrix of the raw DAE written as ``M(w) w' = F(w)`` with
  ``w = [q, q', reaction forces]``, the faulty step of handing it to an explicit ODE solver
  (:func:`course_lib.dae.naive_explicit`'s matrix). Mistake: its size.

What this module does not do: judge (:func:`course_lib.check.derived.judge_quantity` does).
"""
from __future__ import annotations

import numpy as np
import sympy as sp
from scipy import optimize

from ...check.analysis import Quantity
from ...check.normalize import AnswerError
from .model import Mechanics, vehicle_dae

__all__ = ["roll_gain", "steady_yaw_rate", "raw_dae_rank", "QUANTITIES"]

_SMALL_STEER = 1e-4     # rad: the steady turn whose roll gain is measured (linear range)


def _vehicle(model):
    mech = model.derived.get("mechanics") if hasattr(model, "derived") else None
    if not isinstance(mech, Mechanics):
        raise AnswerError("invalid", f"this quantity is defined for the vehicle "
                                     f"(cl.models.vehicle()), not for "
                                     f"{getattr(model, 'name', model)!r}: a problem in the "
                                     "question itself.")
    return mech


def _numeric(model):
    """The model's explicit right-hand side (Kane's equations, no outputs), once per model."""
    from ... import codegen
    f = model.derived.get("_check_numeric")
    if f is None:
        params = [p.symbol for p in model.parameters]
        f = model.derived["_check_numeric"] = codegen.numeric(model.eom, parameters=params)
    return f


def _p(model, params):
    return np.array([float(params[p.name]) for p in model.parameters])


def _steady(model, params, delta):
    """``(phi, v, r)`` of the steady turn at the steering angle ``delta`` (both front wheels)."""
    _vehicle(model)
    f, p = _numeric(model), _p(model, params)
    steer = np.array([delta, delta])
    U = float(params["U"])
    guess = np.array([0.0, 0.0, U * delta / float(params["a"] + params["b"])])
    def accelerations(w):
        return f.rhs(0.0, np.r_[0.0, 0.0, w[0], w[1], w[2], 0.0], steer, p)[3:]
    sol, info, _, msg = optimize.fsolve(accelerations, guess, xtol=1e-14, full_output=True)
    # fsolve may report slow progress at round-off level: judge by the residual itself
    scale = np.max(np.abs(accelerations(np.zeros(3)))) + 1e-300
    if not np.all(np.isfinite(sol)) or np.max(np.abs(info["fvec"])) > 1e-9 * scale:
        raise AnswerError("invalid", f"the vehicle has no steady turn at these parameters "
                                     f"({msg.strip()}); a problem in the question itself.")
    return sol


def roll_gain(model, params, *, amplitude=None):
    """Steady-state ``phi / a_y`` (rad s^2/m) of the model (module docstring)."""
    phi, _, r = _steady(model, params, _SMALL_STEER)
    return float(phi / (float(params["U"]) * r))


def _roll_gain_with(arm, gravity):
    def value(model, params, *, amplitude=None):
        _vehicle(model)
        h = sum(float(params[k]) for k in arm)
        k = float(params["K_phi_f"]) + float(params["K_phi_r"])
        ms, g = float(params["m_s"]), float(params["g"])
        return ms * h / (k - (ms * g * h if gravity else 0.0))
    return value


def steady_yaw_rate(model, params, *, amplitude=None):
    """The settled yaw rate (rad/s) after a steering step of ``amplitude`` rad."""
    if amplitude is None:
        raise AnswerError("invalid", "the steady yaw rate needs the steering angle: "
                                     "amplitude=... (rad); a problem in the question.")
    return float(_steady(model, params, float(amplitude))[2])


def _kinematic_yaw_rate(model, params, *, amplitude=None):
    if amplitude is None:
        return None
    return float(params["U"]) * float(amplitude) / float(params["a"] + params["b"])


def _single_tyre_yaw_rate(model, params, *, amplitude=None):
    """The bicycle model with one tyre's cornering stiffness per axle (not the axle's two)."""
    if amplitude is None:
        return None
    L = float(params["a"] + params["b"])
    m = float(params["m_s"] + params["m_u"])
    K = m * (float(params["b"]) / float(params["C_alpha_f"])
             - float(params["a"]) / float(params["C_alpha_r"])) / L
    U = float(params["U"])
    return U * float(amplitude) / (L + K * U**2)


def raw_dae_rank(model, params, *, amplitude=None):
    """Rank of the raw DAE's matrix for ``w = [q, q', z]`` at rest (module docstring)."""
    return _raw_matrix(model, params)[0]


def _raw_matrix(model, params):
    from ...dae import plain_layout
    _vehicle(model)
    dae = vehicle_dae(model)
    (q, qd, a, z, r), E = plain_layout(dae)
    n = len(q)
    zd = sp.symbols(f"zd0:{len(z)}", real=True)
    M = sp.eye(n).row_join(sp.zeros(n, n + len(z))).col_join(
        sp.zeros(len(E), n).row_join(E.jacobian(list(a) + list(zd))))
    values = {s: 0.0 for s in list(q) + list(qd) + list(z) + list(r)}
    values.update({s: float(params[s.name]) for s in dae.parameters})
    Mn = np.array(M.xreplace(values).evalf(), dtype=float)
    return int(np.linalg.matrix_rank(Mn)), Mn.shape[0]


def _raw_size(model, params, *, amplitude=None):
    return _raw_matrix(model, params)[1]


#: The vehicle's entries of the ``quantity`` check, by name.
QUANTITIES = {
    "roll_gain": Quantity(
        "roll_gain", "roll gain phi / a_y", "rad s^2/m", roll_gain,
        related=(
            ("no_gravity_moment", "Your value leaves out the moment of the weight of the rolled "
             "body, m_s g h_g phi: as the body rolls its centre of mass moves outwards and its "
             "weight helps the roll, so the springs' stiffness is reduced by m_s g h_g.",
             _roll_gain_with(("h_g",), False)),
            ("roll_centre_height", "Your value uses the height of the roll centre h_r where the "
             "roll arm h_g belongs: the body rolls about the roll axis, so what matters is the "
             "height of its centre of mass above that axis, h_g.",
             _roll_gain_with(("h_r",), True)),
            ("height_above_unsprung", "Your value uses h_r + h_g, the height of the centre of "
             "mass above the unsprung mass's, as the roll arm: the body rolls about the roll "
             "axis, so the arm is h_g, measured from the roll centre.",
             _roll_gain_with(("h_r", "h_g"), True)))),
    "steady_yaw_rate": Quantity(
        "steady_yaw_rate", "steady yaw rate", "rad/s", steady_yaw_rate, amplitude="required",
        related=(("kinematic", "Your value is the kinematic yaw rate U delta / L, which a vehicle "
                  "reaches only at very low speed: the tyres need slip angles to make the "
                  "lateral forces of the turn, and unless the axles' stiffnesses balance the "
                  "weight distribution exactly (neutral steer) the vehicle under- or oversteers.", _kinematic_yaw_rate),
                 ("single_tyre", "Your value is the bicycle model with one tyre's cornering "
                  "stiffness per axle: each axle has two tyres, so the bicycle's tyre has "
                  "twice the stiffness (2 C_alpha), and the understeer gradient is half as "
                  "large.", _single_tyre_yaw_rate))),
    "raw_dae_rank": Quantity(
        "raw_dae_rank", "rank of the raw DAE's matrix", "", raw_dae_rank,
        related=(("size", "Your value is the size of the matrix, not its rank: the reaction "
                  "forces have no derivative anywhere, so their columns are zero and the rank "
                  "is smaller than the size.", _raw_size),)),
}
