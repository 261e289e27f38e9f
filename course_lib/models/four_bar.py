"""The planar four-bar linkage: a closed kinematic loop with dependent coordinates.

Layout and coordinates follow :mod:`course_lib.kinematics.four_bar`: the crank pivot ``O`` at
the origin, the rocker pivot ``O4`` at ``(L0, 0)``, and three **absolute** angles measured
counter-clockwise from the ground line ``N.x``:

* ``theta1`` -- the crank ``O -> A`` (link 1, length ``L1``), the independent coordinate;
* ``theta2`` -- the coupler ``A -> B`` (link 2, length ``L2``), dependent;
* ``theta3`` -- the rocker ``O4 -> B`` (link 3, length ``L3``), dependent.

The loop closure (the crank-coupler route to ``B`` meets the rocker's ``B``) is declared as two
holonomic configuration constraints of the :class:`~sympy.physics.mechanics.System`; it is not
eliminated by hand. Speeds ``u_i = theta_i'``, ``u1`` independent, ``u2, u3`` dependent (their
velocity constraints are the time derivative of the loop closure).

Each link ``i`` is a compound body: mass ``m_i``, central moment of inertia ``I_i`` (z axis), and
its centre of mass anywhere on the link, ``a_i`` along it from its proximal joint (``O``, ``A``
and ``O4``) and ``h_i`` across it (to the left). The coupler carries the coupler point ``P`` at
``(aP, hP)`` in the same way (the point a coupler-curve drawing traces).

Loads: gravity ``g`` along ``-N.y`` (``gravity="in-plane"``, the linkage in a vertical plane) or
along ``-N.z`` (``gravity="normal"``, the linkage lying on a table: gravity does no work); a crank
torque ``tau`` between ground and crank (``torque=True``); viscous friction in the four joints
(``friction=True``): joint 1 at ``O``, 2 at ``A``, 3 at ``B``, 4 at ``O4``, each a torque
``-b_j`` times the relative rate of the two links it joins.

Outputs (expressions in ``q, q', q''``, the inputs and the parameters), with the sign convention
"force exerted by the link nearer the crank pivot or the ground on the next one":

* ``lambda_x, lambda_y`` -- the Lagrange multipliers of the loop closure, which are the force of
  the rocker on the coupler at the cut pin ``B``, from the coupler and rocker rows of the
  augmented Lagrange equations ``M q'' = forcing + Phi_q^T lambda``;
* ``F_O_*`` (ground on crank), ``F_A_*`` (crank on coupler), ``F_B_*`` (coupler on rocker),
  ``F_O4_*`` (ground on rocker) -- the pin forces, from ``lambda`` and each link's momentum
  balance;
* ``phi_x, phi_y`` -- the loop-closure residual (m), zero on the constraint manifold; its growth
  in a simulation is the constraint drift.

``model.eom`` is the reduced form in the crank angle (SPD ``1 x 1`` mass matrix) and
``model.eom.augmented`` the form with multipliers that students write by hand: the open tree
(the loop cut at ``B``), ``M q'' = forcing + Phi_q^T lambda``; both from
:meth:`course_lib.eom.EOM.from_system`.
"""
from __future__ import annotations

import sympy as sp
from sympy.physics import mechanics as me

from ..constrained import augmented_form
from .base import Coordinate, Link, Model, Parameter, newtonian_system

__all__ = ["four_bar", "GRAVITY"]

GRAVITY = ("in-plane", "normal")

# A bench-top crank-rocker of aluminium flat bar (25 x 6 mm, 0.4 kg/m) with steel hubs: Grashof
# (0.10 + 0.30 < 0.30 + 0.25), crank shortest, transmission angle between 41 and 93 deg (above
# the 40 deg rule of thumb). Centres of mass off the bar axes (hubs, the coupler plate that
# carries the tracing point P); central inertias a little above those of uniform bars.
#: The physical role of each parameter (what the checks' diagnoses read, never the name).
_ROLES = {"L": "length", "m": "mass", "a": "com", "h": "com", "I": "inertia"}
_DEFAULTS = {
    "L0": (0.30, "m", "ground link length, crank pivot O to rocker pivot O4"),
    "L1": (0.10, "m", "crank length, O to the crank pin A"),
    "L2": (0.30, "m", "coupler length, A to the pin B"),
    "L3": (0.25, "m", "rocker length, O4 to the pin B"),
    "m1": (0.08, "kg", "mass of the crank"),
    "a1": (0.035, "m", "crank centre of mass, along the crank from O"),
    "h1": (0.0, "m", "crank centre of mass, across the crank (to its left)"),
    "I1": (8.0e-5, "kg m^2", "moment of inertia of the crank about its centre of mass"),
    "m2": (0.14, "kg", "mass of the coupler (with its plate)"),
    "a2": (0.14, "m", "coupler centre of mass, along the coupler from A"),
    "h2": (0.02, "m", "coupler centre of mass, across the coupler (to its left)"),
    "I2": (1.2e-3, "kg m^2", "moment of inertia of the coupler about its centre of mass"),
    "m3": (0.11, "kg", "mass of the rocker"),
    "a3": (0.125, "m", "rocker centre of mass, along the rocker from O4"),
    "h3": (0.0, "m", "rocker centre of mass, across the rocker (to its left)"),
    "I3": (6.0e-4, "kg m^2", "moment of inertia of the rocker about its centre of mass"),
    "aP": (0.18, "m", "coupler point P, along the coupler from A"),
    "hP": (0.08, "m", "coupler point P, across the coupler (to its left)"),
}
_FRICTION = 1.0e-3   # N m s/rad, a plain bearing


def _check_options(gravity):
    if gravity not in GRAVITY:
        raise ValueError(f"gravity must be one of {GRAVITY}, got {gravity!r}: 'in-plane' for a "
                         "linkage in a vertical plane (gravity along -y), 'normal' for one lying "
                         "flat (gravity along -z, normal to the plane of motion).")


def four_bar(*, gravity: str = "in-plane", friction: bool = False, torque: bool = True) -> Model:
    """The planar four-bar linkage with compound links (see the module docstring).

    Parameters
    ----------
    gravity : {"in-plane", "normal"}
        Gravity along ``-y`` in the plane of motion, or normal to it (no effect on the motion).
    friction : bool
        Viscous friction ``b1..b4`` in the four joints.
    torque : bool
        A crank torque input ``tau`` (default True).

    Returns
    -------
    Model
        Coordinates ``theta1`` (independent), ``theta2, theta3`` (dependent); the loop closure in
        ``model.system.holonomic_constraints``; parameters ``L0..L3``, ``m_i, a_i, h_i, I_i``,
        ``aP, hP`` (``b1..b4``), ``g``; points ``O, A, B, O4, P``.

    Examples
    --------
    >>> import course_lib as cl
    >>> model = cl.four_bar()
    >>> list(model.system.q_ind), list(model.system.q_dep), model.n_dof
    ([theta1(t)], [theta2(t), theta3(t)], 1)
    >>> model.system.holonomic_constraints[1]
    L1*sin(theta1(t)) + L2*sin(theta2(t)) - L3*sin(theta3(t))
    """
    _check_options(gravity)
    system, ground = newtonian_system()
    N, O = ground.frame, ground.masscenter
    sym = {name: sp.Symbol(name) for name in _DEFAULTS}
    params = [Parameter(sym[n], desc, unit, value, role="geometry" if n.endswith("P") else _ROLES[n[0]])
              for n, (value, unit, desc) in _DEFAULTS.items()]
    g = sp.Symbol("g")

    q = me.dynamicsymbols("theta1:4")
    u = me.dynamicsymbols("u1:4")
    frames = []
    for i, (qi, ui) in enumerate(zip(q, u, strict=True), start=1):
        F = me.ReferenceFrame(f"A{i}")
        F.orient_axis(N, N.z, qi)
        F.set_ang_vel(N, ui * N.z)
        frames.append(F)
    A1, A2, A3 = frames
    O4 = O.locatenew("O4", sym["L0"] * N.x)
    O4.set_vel(N, 0)
    A = O.locatenew("A", sym["L1"] * A1.x)
    A.v2pt_theory(O, N, A1)
    B = A.locatenew("B", sym["L2"] * A2.x)
    B.v2pt_theory(A, N, A2)
    B_rocker = O4.locatenew("B3", sym["L3"] * A3.x)
    B_rocker.v2pt_theory(O4, N, A3)
    P = A.locatenew("P", sym["aP"] * A2.x + sym["hP"] * A2.y)
    P.v2pt_theory(A, N, A2)

    bodies, links = [], []
    for i, (F, base) in enumerate(zip(frames, (O, A, O4), strict=True), start=1):
        m, a, h, I = (sym[f"{k}{i}"] for k in "mahI")
        G = base.locatenew(f"G{i}", a * F.x + h * F.y)
        G.v2pt_theory(base, N, F)
        bodies.append(me.RigidBody(f"link{i}", G, F, m, (me.inertia(F, 0, 0, I), G)))
        links.append(Link(i, q[i - 1], mass=m, inertia=I, com=a, length=sym[f"L{i}"]))

    closure = B.pos_from(O) - B_rocker.pos_from(O)
    phi = [closure.dot(N.x), closure.dot(N.y)]

    inputs = []
    if friction:
        # joint j: (the body turned, its partner, relative rate)
        joints = [(A1, N, u[0]), (A2, A1, u[1] - u[0]), (A3, A2, u[2] - u[1]), (A3, N, u[2])]
        for j, (body, partner, rate) in enumerate(joints, start=1):
            b = sp.Symbol(f"b{j}")
            params.append(Parameter(b, f"viscous friction coefficient of joint {j} "
                                       f"({('O', 'A', 'B', 'O4')[j - 1]})", "N m s/rad",
                                    _FRICTION, role="friction"))
            system.add_actuators(me.TorqueActuator(-b * rate, N.z, body, partner))
    if torque:
        tau = me.dynamicsymbols("tau")
        inputs.append(tau)
        system.add_actuators(me.TorqueActuator(tau, N.z, A1, N))
    params.append(Parameter(g, "gravitational acceleration", "m/s^2", 9.81, role="gravity"))

    system.add_coordinates(q[0], independent=True)
    system.add_coordinates(q[1], q[2], independent=False)
    system.add_speeds(u[0], independent=True)
    system.add_speeds(u[1], u[2], independent=False)
    system.add_kdes(*[qi.diff() - ui for qi, ui in zip(q, u, strict=True)])
    system.add_holonomic_constraints(*phi)
    system.add_bodies(*bodies)
    down = N.y if gravity == "in-plane" else N.z
    system.apply_uniform_gravity(-g * down)

    t = me.dynamicsymbols._t
    rates = {ui.diff(t): qi.diff(t, 2) for qi, ui in zip(q, u, strict=True)}
    rates.update({ui: qi.diff(t) for qi, ui in zip(q, u, strict=True)})

    def kinetic_energy():
        return sum((b.kinetic_energy(N) for b in bodies), sp.S.Zero).xreplace(rates)

    def potential_energy():
        return sum((b.mass * g * b.masscenter.pos_from(O).dot(down) for b in bodies), sp.S.Zero)

    def points():   # in the order a drawing joins them: crank, coupler plate via P, rocker
        return {name: (pt.pos_from(O).dot(N.x), pt.pos_from(O).dot(N.y))
                for name, pt in (("O", O), ("A", A), ("P", P), ("B", B), ("O4", O4))}

    built = []    # the model, once made: its constrained EOM gives the multiplier form

    def outputs():
        form = augmented_form(built[0], reduce=False)    # no reduction needed here
        residual = form.equations.xreplace(dict.fromkeys(form.multipliers, 0))  # Phi_q^T lambda
        # the coupler and rocker rows: Phi_dep^T lambda = residual_dep (Phi_dep is invertible
        # away from the toggle positions, where sin(theta2 - theta3) = 0)
        Jd = form.jacobian[:, 1:].T
        det = sp.trigsimp(Jd.det())                      # L2 L3 sin(theta3 - theta2)
        lam = (Jd.adjugate() * residual[1:, :] / det)
        gvec = -g * N.y if gravity == "in-plane" else 0 * N.x

        def momentum(body):   # m (a_G - g): the net force a link needs besides gravity
            return (body.mass * body.masscenter.acc(N) - body.mass * gvec).xreplace(rates)

        lam_vec = lam[0] * N.x + lam[1] * N.y
        F_A = momentum(bodies[1]) - lam_vec       # coupler: F_A + lambda + m2 g = m2 a_G2
        F_O = momentum(bodies[0]) + F_A           # crank: F_O - F_A + m1 g = m1 a_G1
        F_O4 = momentum(bodies[2]) + lam_vec      # rocker: F_O4 + F_B + m3 g = m3 a_G3, F_B = -lam
        out = {"lambda_x": lam[0], "lambda_y": lam[1]}
        for name, vec in (("O", F_O), ("A", F_A), ("B", -lam_vec), ("O4", F_O4)):
            out[f"F_{name}_x"] = vec.dot(N.x)
            out[f"F_{name}_y"] = vec.dot(N.y)
        out["phi_x"], out["phi_y"] = phi
        return out

    # the links as drawn: crank, the coupler A-B with its coupler point P as a triangle, rocker
    segments = [("O", "A"), ("A", "B"), ("A", "P"), ("P", "B"), ("B", "O4")]
    derived = dict(kinetic_energy=kinetic_energy, potential_energy=potential_energy,
                   points=points, outputs=outputs, segments=segments)
    model = Model(name=f"four-bar linkage (gravity {gravity})", system=system,
                 parameters=tuple(params), inputs=tuple(inputs), builder=four_bar,
                 options=dict(gravity=gravity, friction=friction, torque=torque),
                 description="planar four-bar: crank, coupler and rocker on a fixed ground link, "
                             "one closed loop", links=tuple(links), gravity=g, derived=derived,
                 topology=("closed_loop",),
                 coordinates=(
                     Coordinate(q[0], "angle", description="crank (link 1) from the ground line"),
                     Coordinate(q[1], "angle", description="coupler (link 2) from the ground "
                                                           "line (dependent)"),
                     Coordinate(q[2], "angle", description="rocker (link 3) from the ground "
                                                           "line (dependent)")))
    built.append(model)
    return model
