"""The Furuta pendulum and the four-bar rebuilt in Pinocchio, an independent rigid-body code.

`Pinocchio <https://github.com/stack-of-tasks/pinocchio>`_ (the pip package ``pin``) builds a
mechanism from its joint tree -- joints, placements, each body's mass, centre of mass and inertia
tensor -- and computes its dynamics by the articulated-body algorithm (``pin.aba``). Nothing of
course_lib's equations enters: :func:`furuta_model` reads only the model's parameter *values*
and its options (motor, gear, friction), and :func:`furuta_rhs` adds the joint torques of the
motor and of friction from their own physical laws (the DC motor's ``i = (V - k_m n_g w)/R_m``,
``tau = n_g k_t i``; viscous ``-b w``). So a simulation of :func:`furuta_rhs` beside the
generated equations is the comparison the seed paper makes between MapleSim and SimMechanics,
with an engine as unrelated to SymPy's Kane method as SimMechanics is to MapleSim.

The four-bar linkage (stage 03) is a closed loop: :func:`four_bar_model` builds the open tree
of the loop cut at the pin ``B`` from the catalogue's lengths, masses, centres of mass and
inertias, and closes it with a Pinocchio ``RigidConstraintModel``; :func:`four_bar_rhs` runs
Pinocchio's constrained dynamics (``pin.constraintDynamics``, a proximal solve of the
constrained articulated-body equations, :func:`four_bar_rhs` says why it suits), and the joint
friction and crank torque come from their own laws again (:func:`four_bar_torques`). Our
four-bar eliminates the multipliers through a generated saddle-point solve; Pinocchio's path
shares nothing with it but the parameter values.

Written here, not taken from a library: the translation from the catalogue's parameters to
Pinocchio's joint tree is the course's own (no package knows the QUBE-Servo's or the bench
four-bar's parameters); the tests (tests/test_furuta.py, tests/test_four_bar.py) compare the two
codes' mass matrix, bias forces and accelerations at random states, the notebooks (stage 03 and
05) whole trajectories.
"""
from __future__ import annotations

import numpy as np

__all__ = ["furuta_model", "furuta_rhs", "joint_torques", "four_bar_model", "four_bar_rhs",
           "four_bar_torques", "four_bar_coordinates", "four_bar_energy", "FOUR_BAR_PROXIMAL",
           "IndependentEngineError"]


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


# --- the four-bar linkage: a closed loop, by Pinocchio's constrained dynamics -------------------
#: Pinocchio's proximal solve of the loop-closure constraint: tolerance, regularization, iterations.
FOUR_BAR_PROXIMAL = (1e-14, 1e-10, 50)


def _four_bar_values(model, values):
    if getattr(getattr(model, "builder", None), "__name__", "") != "four_bar":
        raise IndependentEngineError(f"four_bar_model rebuilds the four-bar linkage "
                                     f"(cl.four_bar()), not {getattr(model, 'name', model)!r}.")
    defaults = model.defaults()
    unknown = sorted(set(values or {}) - set(defaults))
    if unknown:
        raise IndependentEngineError(f"{model.name} has no parameters {unknown}; its parameters "
                                     f"are {sorted(defaults)}.")
    return {**defaults, **(values or {})}


def four_bar_model(model, values=None):
    """The Pinocchio model of ``model`` (a ``cl.four_bar(...)``) and its loop-closure constraint.

    The open tree of the cut loop: the crank turns about ``z`` at the origin ``O``, the coupler
    about ``z`` at ``A`` (``L1`` along the crank), the rocker about ``z`` at ``O4 = (L0, 0)``.
    Pinocchio's joint angles are the crank's ``theta1``, the coupler's angle *relative to the
    crank* ``theta2 - theta1`` and the rocker's ``theta3``. Link ``i`` carries mass ``m_i``, its
    centre of mass ``(a_i, h_i)`` in its own frame and the central moment ``I_i`` about ``z``
    (its moments about ``x`` and ``y`` do no work in the plane and are set to ``I_i`` too).
    Gravity ``g`` along ``-y`` (``gravity="in-plane"``) or ``-z`` (``"normal"``).

    Returns
    -------
    (pinocchio.Model, list of pinocchio.RigidConstraintModel)
        The tree and one point constraint (``CONTACT_3D``) that makes the coupler's end ``B``
        (``L2`` along the coupler) and the rocker's end (``L3`` along the rocker) one point, with
        no Baumgarte correction (its gains stay zero, so the loop is held only at the
        acceleration level, as in our ``stabilization=None``).
    """
    pin = _pinocchio()
    v = _four_bar_values(model, values)
    pm = pin.Model()
    down = np.array([0.0, 1.0, 0.0] if model.options.get("gravity") == "in-plane" else [0.0, 0.0, 1.0])
    pm.gravity.linear = -v["g"] * down

    def at(along):                                 # a placement along a link's own x axis
        return pin.SE3(np.eye(3), np.array([along, 0.0, 0.0]))
    joints = {}
    for name, parent, place in (("crank", 0, at(0.0)), ("coupler", 1, at(v["L1"])),
                                ("rocker", 0, at(v["L0"]))):
        joints[name] = pm.addJoint(parent, pin.JointModelRZ(), place, name)
    for i, name in enumerate(("crank", "coupler", "rocker"), start=1):
        inertia = np.eye(3) * v[f"I{i}"]
        pm.appendBodyToJoint(joints[name], pin.Inertia(v[f"m{i}"], np.array(
            [v[f"a{i}"], v[f"h{i}"], 0.0]), inertia), pin.SE3.Identity())
    pin_B = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, pm, joints["coupler"],
                                     at(v["L2"]), joints["rocker"], at(v["L3"]),
                                     pin.ReferenceFrame.LOCAL)
    return pm, [pin_B]


def four_bar_coordinates(x):
    """Our state ``[theta1, theta2, theta3, rates]`` as Pinocchio's ``(q, v)`` (coupler relative)."""
    x = np.asarray(x, float)
    to_tree = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return to_tree @ x[:3], to_tree @ x[3:]


def four_bar_torques(model, values, x, r=None):
    """The generalized forces of the crank torque and joint friction in Pinocchio's joints.

    A torque pair ``T`` on one link and ``-T`` on the other, at each of the four pins, from the
    joint's relative rate (viscous ``T = -b_j w``) or the input (``tau`` on the crank against
    the ground); the coupler's absolute rate is the sum of Pinocchio's first two joint rates, so
    a torque on the coupler loads both of them.
    """
    v = _four_bar_values(model, values)
    w1, w2, w3 = np.asarray(x, float)[3:]
    # the generalized force of a unit torque on each link (the coupler's angle is q0 + q1)
    on = {"ground": np.zeros(3), "crank": np.array([1.0, 0.0, 0.0]),
          "coupler": np.array([1.0, 1.0, 0.0]), "rocker": np.array([0.0, 0.0, 1.0])}
    pairs = []                                     # (torque, on this link, reacting on that one)
    if model.options.get("friction"):
        for j, (body, partner, rate) in enumerate((("crank", "ground", w1),
                                                   ("coupler", "crank", w2 - w1),
                                                   ("rocker", "coupler", w3 - w2),
                                                   ("rocker", "ground", w3)), start=1):
            pairs.append((-v[f"b{j}"] * rate, body, partner))
    if model.options.get("torque", True) and r is not None and np.size(r):
        pairs.append((float(np.ravel(r)[0]), "crank", "ground"))
    return sum((T * (on[body] - on[partner]) for T, body, partner in pairs), np.zeros(3))


def four_bar_rhs(model, values=None, controller=None):
    """``x' = f(t, x)`` of the four-bar by Pinocchio's constrained dynamics.

    ``x = [theta1, theta2, theta3, theta1', theta2', theta3']`` (absolute angles, as
    ``cl.four_bar()``'s state); ``controller(t, x) -> tau`` or None. Each call runs
    ``pin.constraintDynamics`` on the open tree with the pin ``B`` as a point constraint and
    returns the absolute accelerations.

    Why ``constraintDynamics`` and how: the loop is closed by a ``RigidConstraintModel`` between
    the coupler's and the rocker's end. Pinocchio's only point constraint is three-dimensional,
    and for a planar linkage its ``z`` row vanishes identically (every point stays in the plane),
    so the constraint's Delassus matrix is singular; the proximal solve (regularization ``mu``,
    iterated to ``FOUR_BAR_PROXIMAL``'s tolerance) converges to the exact accelerations anyway,
    with the vanishing row's multiplier zero. No Baumgarte gains: the comparison with our
    multiplier form is at the acceleration level, and over a few seconds the drift of both is far
    below the agreement asked for.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib.kinematics import four_bar as kin
    >>> model = cl.four_bar()
    >>> d = model.defaults()
    >>> geo = kin.FourBarGeometry(d["L0"], d["L1"], d["L2"], d["L3"])
    >>> x = kin.initial_state(geo, np.radians(60), 0.0, branch="open")
    >>> four_bar_rhs(model)(0.0, x).shape
    (6,)
    """
    pin = _pinocchio()
    v = _four_bar_values(model, values)
    pm, closure = four_bar_model(model, v)
    data = pm.createData()
    constraints, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in closure:
        constraints.append(c)
        datas.append(c.createData())
    pin.initConstraintDynamics(pm, data, constraints, datas)
    settings = pin.ProximalSettings(*FOUR_BAR_PROXIMAL)

    def rhs(t, x):
        q, qd = four_bar_coordinates(x)
        r = None if controller is None else controller(t, x)
        tau = four_bar_torques(model, v, x, r)
        a = pin.constraintDynamics(pm, data, q, qd, tau, constraints, datas, settings)
        return np.concatenate([np.asarray(x, float)[3:], [a[0], a[0] + a[1], a[2]]])
    return rhs


def four_bar_energy(model, values=None):
    """``E(x)``: kinetic plus potential energy (J) of the four-bar, computed by Pinocchio."""
    pin = _pinocchio()
    v = _four_bar_values(model, values)
    pm, _ = four_bar_model(model, v)
    data = pm.createData()

    def energy(x):
        q, qd = four_bar_coordinates(x)
        return float(pin.computeKineticEnergy(pm, data, q, qd)
                     + pin.computePotentialEnergy(pm, data, q))
    return energy
