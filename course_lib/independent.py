"""The Furuta pendulum rebuilt in Pinocchio, an independent rigid-body code, to simulate beside ours.

`Pinocchio <https://github.com/stack-of-tasks/pinocchio>`_ (the pip package ``pin``) builds a
mechanism from its joint tree -- joints, placements, each body's mass, centre of mass and inertia
tensor -- and computes its dynamics by the articulated-body algorithm (``pin.aba``). Nothing of
course_lib's equations enters: :func:`furuta_model` reads only the model's parameter *values*
and its options (motor, gear, friction), and :func:`furuta_rhs` adds the joint torques of the
motor and of friction from their own physical laws (the DC motor's ``i = (V - k_m n_g w)/R_m``,
``tau = n_g k_t i``; viscous ``-b w``). So a simulation of :func:`furuta_rhs` beside the
generated equations is the comparison the seed paper makes between MapleSim and SimMechanics,
with an engine as unrelated to SymPy's Kane method as SimMechanics is to MapleSim.

Written here, not taken from a library: the translation from the catalogue's parameters to
Pinocchio's joint tree is the course's own (no package knows the QUBE-Servo's parameters);
the tests (tests/test_furuta.py) compare the two codes' mass matrix, bias forces and
accelerations at random states, the notebook compares whole trajectories.
"""
from __future__ import annotations

import numpy as np

__all__ = ["furuta_model", "furuta_rhs", "joint_torques", "IndependentEngineError"]


class IndependentEngineError(ImportError):
    """Pinocchio is missing, or the model is not one this module rebuilds."""


def _pinocchio():
    try:
        import pinocchio
    except ImportError as err:        # an ordinary dependency, but say what to do if it is absent
        raise IndependentEngineError(
            "Pinocchio is not installed: `.venv/bin/pip install pin` (it is one of course_lib's "
            "dependencies; `python3 tasks.py lab` installs it).") from err
    return pinocchio


def _values(model, values):
    if not hasattr(model, "options") or "actuator" not in getattr(model, "options", {}):
        raise IndependentEngineError(f"furuta_model rebuilds the Furuta pendulum "
                                     f"(cl.furuta_pendulum()), not {getattr(model, 'name', model)!r}.")
    if model.options.get("inductance"):
        raise IndependentEngineError("the inductance model keeps the current as a state; rebuild "
                                     "furuta_pendulum(inductance=False) for the comparison.")
    return {**model.defaults(), **(values or {})}


def furuta_model(model, values=None):
    """The Pinocchio model of ``model`` (a ``cl.furuta_pendulum(...)``) at parameter ``values``.

    The arm turns about the vertical ``z`` axis at the origin; the pendulum about the arm's
    ``x`` axis at ``L1`` along it, hanging at ``theta2 = 0`` (its centre of mass ``a2`` below the
    pivot). Each link's inertia tensor about its centre of mass is the catalogue's
    ``J{i}xx .. J{i}yz``; the motor's rotor adds its reflected inertia ``n_g^2 J_m`` to the arm's
    joint (Pinocchio's armature).
    """
    pin = _pinocchio()
    v = _values(model, values)
    pm = pin.Model()
    pm.gravity.linear = np.array([0.0, 0.0, -v["g"]])
    J = {i: np.array([[v[f"J{i}{a}{b}" if a <= b else f"J{i}{b}{a}"] for b in "xyz"]
                      for a in "xyz"]) for i in (1, 2)}
    arm = pm.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "motor_axis")
    pm.appendBodyToJoint(arm, pin.Inertia(v["m1"], np.array([v["a1"], 0.0, 0.0]), J[1]),
                         pin.SE3.Identity())
    pivot = pm.addJoint(arm, pin.JointModelRX(),
                        pin.SE3(np.eye(3), np.array([v["L1"], 0.0, 0.0])), "pivot")
    pm.appendBodyToJoint(pivot, pin.Inertia(v["m2"], np.array([0.0, 0.0, -v["a2"]]), J[2]),
                         pin.SE3.Identity())
    if model.options.get("actuator") == "motor":
        pm.armature[0] = v.get("n_g", 1.0) ** 2 * v["J_m"]
    return pm


def joint_torques(model, values, qd, r):
    """The torques of friction and of the actuator at the two joints (N m), from their laws."""
    v = _values(model, values)
    tau = np.zeros(2)
    if model.options.get("friction", True):
        tau -= np.array([v["b1"], v["b2"]]) * np.asarray(qd, float)
    actuator = model.options.get("actuator")
    u = float(np.ravel(r)[0]) if r is not None and np.size(r) else 0.0
    if actuator == "torque":
        tau[0] += u
    elif actuator == "motor":
        n_g = v.get("n_g", 1.0)
        current = (u - v["k_m"] * n_g * qd[0]) / v["R_m"]
        tau[0] += n_g * v["k_t"] * current
    return tau


def furuta_rhs(model, values=None, controller=None):
    """``x' = f(t, x)`` of the Furuta pendulum by Pinocchio's articulated-body algorithm.

    ``x = [theta1, theta2, theta1', theta2']``; ``controller(t, x) -> r`` (the voltage, or the
    torque) or None for no input. Integrate it with ``cl.simulate(rhs, x0, t_span, ...)``.

    Examples
    --------
    >>> import course_lib as cl
    >>> rhs = furuta_rhs(cl.furuta_pendulum())
    >>> [round(float(a), 6) + 0.0 for a in rhs(0.0, [0.0, 0.0, 0.0, 0.0])]    # hanging, at rest
    [0.0, 0.0, 0.0, 0.0]
    """
    pin = _pinocchio()
    v = _values(model, values)
    pm = furuta_model(model, v)
    data = pm.createData()

    def rhs(t, x):
        q, qd = np.asarray(x[:2], float), np.asarray(x[2:], float)
        r = None if controller is None else controller(t, x)
        tau = joint_torques(model, v, qd, r)
        return np.concatenate([qd, pin.aba(pm, data, q, qd, tau)])
    return rhs
