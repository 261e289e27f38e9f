"""Planar parallel platforms 3-RRR, 3-PRR and 3-RPR: closed-loop models with three legs.

A rigid triangular platform (mass ``mp``, central inertia ``Ip``, centre of mass at the platform
frame's origin) is held by three identical legs. Each leg is a chain of two bodies from its base
joint ``A_i`` to the platform joint ``B_i``; the chain is *cut* at ``B_i`` and closed again by two
holonomic constraints (``B_i`` of the leg = ``B_i`` of the platform, in inertial components). So
every model has nine coordinates, six loop-closure constraints and three degrees of freedom:

* the three actuated joints (independent coordinates, first): ``theta_i`` (3-RRR, the proximal
  link's absolute angle from the base x-axis) or ``rho_i`` (3-PRR, the slider's travel along its
  guide; 3-RPR, the leg length);
* the three passive leg angles ``psi_i`` (absolute angle of the distal link, of the 3-PRR link, of
  the 3-RPR leg) and the platform pose ``x, y, phi`` (dependent).

Every coordinate is declared with its kind (angle in rad or length in m, :attr:`Model.coordinates`).
The bodies are compound links: mass, centre of mass off the joint (``a``) and central inertia.

* 3-RRR: proximal link ``m1, L1, a1, I1`` (centre of mass ``a1`` from ``A_i``), distal link
  ``m2, L2, a2, I2`` (``a2`` from the elbow); torques ``tau_i`` on the proximal links.
* 3-PRR: slider ``ms`` (translates along the guide of direction ``alpha_i``), link ``m2, L2, a2,
  I2`` (``a2`` from the slider's joint); forces ``F_i`` on the sliders along their guides.
* 3-RPR: cylinder ``m1, a1, I1`` (pivots at ``A_i``), rod ``m2, a2, I2`` (its centre of mass
  ``a2`` before the platform joint, so at ``rho_i - a2`` from ``A_i``); forces ``F_i`` between
  cylinder and rod along the leg.

Geometry parameters per leg: base joints ``xA_i, yA_i`` (3-PRR: the guide's origin, where
``rho_i = 0``), platform joints ``xb_i, yb_i`` in the platform frame; defaults from the symmetric
geometries of :mod:`course_lib.kinematics.parallel`, to which :func:`geometry` converts a model's
parameter values (same conventions: the kinematics of a model are that module's). The plane is
horizontal by default; ``gravity=True`` adds ``g`` along ``-y``.

The equations are formed by Kane's method on the cut chains (:attr:`Model.eom`: the reduced form
in the actuated rates, and ``eom.augmented`` with the six multipliers, the pin forces at the
``B_i``); :func:`course_lib.statespace` integrates the augmented form.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

from .base import Coordinate, Link, Model, Parameter, newtonian_system

__all__ = ["three_rrr", "three_prr", "three_rpr", "geometry", "state", "leg_speeds"]

# Default inertial data: aluminium bars of 0.2 m (about 0.15 kg, a hub at the joint end) and a
# 5 mm aluminium triangle of radius 0.1 m for the platform.
_LINK = dict(m=0.15, a=0.09, I=5.5e-4)
_PLATFORM = dict(mp=0.2, Ip=1.0e-3)
_SLIDER = 0.3
_ROD = dict(m1=0.25, a1=0.1, I1=1.2e-3, m2=0.15, a2=0.12, I2=8.0e-4)


def _placement(geom, params):
    """Symbols and parameters of the base and platform joints, defaults from ``geom``."""
    A, b = [], []
    for i in range(3):
        xA, yA, xb, yb = sp.symbols(f"xA{i + 1} yA{i + 1} xb{i + 1} yb{i + 1}")
        params += [Parameter(xA, f"x of base joint {i + 1}", "m", float(geom.base[i, 0])),
                   Parameter(yA, f"y of base joint {i + 1}", "m", float(geom.base[i, 1])),
                   Parameter(xb, f"x of platform joint {i + 1} in the platform frame", "m",
                             float(geom.platform[i, 0])),
                   Parameter(yb, f"y of platform joint {i + 1} in the platform frame", "m",
                             float(geom.platform[i, 1]))]
        A.append((xA, yA))
        b.append((xb, yb))
    return A, b


def _rotating(name, frame_parent, angle, rate):
    F = me.ReferenceFrame(name)
    F.orient_axis(frame_parent, frame_parent.z, angle)
    F.set_ang_vel(frame_parent, rate * frame_parent.z)
    return F


def _kinematics():
    """:mod:`course_lib.kinematics.parallel`, imported with the first platform built or solved
    rather than with the catalogue (``import course_lib`` registers the platforms' builders)."""
    from ..kinematics import parallel
    return parallel


def _platform_model(architecture, *, gravity):
    kin = _kinematics()
    kind = {"3-RRR": kin.ThreeRRR, "3-PRR": kin.ThreePRR, "3-RPR": kin.ThreeRPR}[architecture]
    geom = kind.symmetric()
    system, ground = newtonian_system()
    N, O = ground.frame, ground.masscenter
    params, bodies, links, loads, inputs = [], [], [], [], []
    A, b = _placement(geom, params)

    act_name = "theta" if architecture == "3-RRR" else "rho"
    qa = me.dynamicsymbols(f"{act_name}1:4")
    psi = me.dynamicsymbols("psi1:4")
    x, y, phi = me.dynamicsymbols("x y phi")
    q_dep = [*psi, x, y, phi]
    names = [f"{act_name}{i}" for i in (1, 2, 3)] + [f"psi{i}" for i in (1, 2, 3)] + ["x", "y", "phi"]
    u = me.dynamicsymbols(" ".join(f"u_{n}" for n in names))
    ua, upsi, (ux, uy, uphi) = u[:3], u[3:6], u[6:]

    # platform
    mp, Ip = sp.symbols("mp Ip")
    E = _rotating("E", N, phi, uphi)
    Pc = O.locatenew("Pc", x * N.x + y * N.y)
    Pc.set_vel(N, ux * N.x + uy * N.y)
    bodies.append(me.RigidBody("platform", Pc, E, mp, (me.inertia(E, 0, 0, Ip), Pc)))
    B_plat = []
    for i in range(3):
        Bi = Pc.locatenew(f"B{i + 1}", b[i][0] * E.x + b[i][1] * E.y)
        Bi.v2pt_theory(Pc, N, E)
        B_plat.append(Bi)

    if architecture == "3-RRR":
        m1, L1, a1, I1, m2, L2, a2, I2 = sp.symbols("m1 L1 a1 I1 m2 L2 a2 I2")
        params += [Parameter(m1, "mass of a proximal link", "kg", _LINK["m"]),
                   Parameter(L1, "length of a proximal link (base joint to elbow)", "m",
                             float(geom.proximal[0])),
                   Parameter(a1, "distance from the base joint to a proximal link's centre of mass",
                             "m", _LINK["a"]),
                   Parameter(I1, "moment of inertia of a proximal link about its centre of mass",
                             "kg m^2", _LINK["I"]),
                   Parameter(m2, "mass of a distal link", "kg", _LINK["m"]),
                   Parameter(L2, "length of a distal link (elbow to platform joint)", "m",
                             float(geom.distal[0])),
                   Parameter(a2, "distance from the elbow to a distal link's centre of mass", "m",
                             _LINK["a"]),
                   Parameter(I2, "moment of inertia of a distal link about its centre of mass",
                             "kg m^2", _LINK["I"])]
    elif architecture == "3-PRR":
        ms, m2, L2, a2, I2 = sp.symbols("ms m2 L2 a2 I2")
        alphas = sp.symbols("alpha1:4")
        params += [Parameter(al, f"direction of guide {i + 1} from the base x-axis", "rad",
                             float(geom.direction[i])) for i, al in enumerate(alphas)]
        params += [Parameter(ms, "mass of a slider", "kg", _SLIDER),
                   Parameter(m2, "mass of a link", "kg", _LINK["m"]),
                   Parameter(L2, "length of a link (slider joint to platform joint)", "m",
                             float(geom.link[0])),
                   Parameter(a2, "distance from the slider joint to a link's centre of mass", "m",
                             _LINK["a"]),
                   Parameter(I2, "moment of inertia of a link about its centre of mass",
                             "kg m^2", _LINK["I"])]
    else:
        m1, a1, I1, m2, a2, I2 = sp.symbols("m1 a1 I1 m2 a2 I2")
        params += [Parameter(m1, "mass of a cylinder", "kg", _ROD["m1"]),
                   Parameter(a1, "distance from the base joint to a cylinder's centre of mass",
                             "m", _ROD["a1"]),
                   Parameter(I1, "moment of inertia of a cylinder about its centre of mass",
                             "kg m^2", _ROD["I1"]),
                   Parameter(m2, "mass of a rod", "kg", _ROD["m2"]),
                   Parameter(a2, "distance from a rod's centre of mass to its platform joint",
                             "m", _ROD["a2"]),
                   Parameter(I2, "moment of inertia of a rod about its centre of mass", "kg m^2",
                             _ROD["I2"])]
    params += [Parameter(mp, "mass of the platform", "kg", _PLATFORM["mp"]),
               Parameter(Ip, "moment of inertia of the platform about its centre of mass",
                         "kg m^2", _PLATFORM["Ip"])]

    closures, leg_points = [], {}
    for i in range(3):
        s = str(i + 1)
        Ai = O.locatenew(f"A{s}", A[i][0] * N.x + A[i][1] * N.y)
        Ai.set_vel(N, 0)
        D = _rotating(f"D{s}", N, psi[i], upsi[i])      # the leg's last body
        if architecture == "3-RRR":
            P = _rotating(f"P{s}", N, qa[i], ua[i])
            G1 = Ai.locatenew(f"G1_{s}", a1 * P.x)
            G1.v2pt_theory(Ai, N, P)
            Ci = Ai.locatenew(f"C{s}", L1 * P.x)
            Ci.v2pt_theory(Ai, N, P)
            bodies.append(me.RigidBody(f"proximal{s}", G1, P, m1, (me.inertia(P, 0, 0, I1), G1)))
            tau = me.dynamicsymbols(f"tau{s}")
            inputs.append(tau)
            loads.append((P, tau * N.z))
            links.append(Link(len(links) + 1, qa[i], mass=m1, inertia=I1, com=a1, length=L1))
            length2 = L2
        elif architecture == "3-PRR":
            guide = sp.cos(alphas[i]) * N.x + sp.sin(alphas[i]) * N.y
            Ci = Ai.locatenew(f"C{s}", qa[i] * guide)
            Ci.set_vel(N, ua[i] * guide)
            bodies.append(me.Particle(f"slider{s}", Ci, ms))
            force = me.dynamicsymbols(f"F{s}")
            inputs.append(force)
            loads.append((Ci, force * guide))
            length2 = L2
        else:
            Ci = Ai
            G1 = Ai.locatenew(f"G1_{s}", a1 * D.x)
            G1.v2pt_theory(Ai, N, D)
            bodies.append(me.RigidBody(f"cylinder{s}", G1, D, m1, (me.inertia(D, 0, 0, I1), G1)))
            links.append(Link(len(links) + 1, psi[i], mass=m1, inertia=I1, com=a1))
            length2 = qa[i]
        if architecture == "3-RPR":
            G2 = Ai.locatenew(f"G2_{s}", (qa[i] - a2) * D.x)
            G2.set_vel(N, ua[i] * D.x + (qa[i] - a2) * upsi[i] * D.y)
            force = me.dynamicsymbols(f"F{s}")
            inputs.append(force)
            loads += [(G2, force * D.x), (G1, -force * D.x)]
            end = Ai.locatenew(f"E{s}", qa[i] * D.x)
            end.set_vel(N, ua[i] * D.x + qa[i] * upsi[i] * D.y)
            rod = "rod"
        else:
            G2 = Ci.locatenew(f"G2_{s}", a2 * D.x)
            G2.v2pt_theory(Ci, N, D)
            end = Ci.locatenew(f"E{s}", length2 * D.x)
            end.v2pt_theory(Ci, N, D)
            rod = "distal" if architecture == "3-RRR" else "link"
        bodies.append(me.RigidBody(f"{rod}{s}", G2, D, m2, (me.inertia(D, 0, 0, I2), G2)))
        links.append(Link(len(links) + 1, psi[i], mass=m2, inertia=I2, com=a2,
                          length=None if architecture == "3-RPR" else length2))
        gap = end.pos_from(O) - B_plat[i].pos_from(O)
        closures += [gap.dot(N.x), gap.dot(N.y)]
        for key, point in (("A", Ai), ("C", Ci), ("B", B_plat[i])):
            r = point.pos_from(O)
            leg_points[f"{key}{s}"] = (r.dot(N.x), r.dot(N.y))

    system.add_coordinates(*qa)
    system.add_coordinates(*q_dep, independent=False)
    system.add_speeds(*ua)
    system.add_speeds(*upsi, ux, uy, uphi, independent=False)
    q_all = [*qa, *q_dep]
    system.add_kdes(*[qi.diff() - ui for qi, ui in zip(q_all, u, strict=True)])
    system.add_holonomic_constraints(*closures)
    system.add_bodies(*bodies)
    system.add_loads(*loads)
    g = None
    if gravity:
        g = sp.Symbol("g")
        params.append(Parameter(g, "gravitational acceleration (along -y)", "m/s^2", 9.81))
        system.apply_uniform_gravity(-g * N.y)

    rates = {ui: qi.diff() for qi, ui in zip(q_all, u, strict=True)}
    rates.update({ui.diff(): qi.diff(me.dynamicsymbols._t, 2)
                  for qi, ui in zip(q_all, u, strict=True)})

    def kinetic_energy():
        return sum((bd.kinetic_energy(N) for bd in bodies), sp.S.Zero).xreplace(rates)

    def potential_energy():
        if g is None:
            return sp.S.Zero
        return sum((bd.mass * g * bd.masscenter.pos_from(O).dot(N.y) for bd in bodies), sp.S.Zero)

    def points():
        pts = {"O": (sp.S.Zero, sp.S.Zero), "P": (x, y)}
        pts.update(leg_points)
        return pts

    if architecture == "3-RRR":
        actuated = [Coordinate(c, "angle", description=f"actuated: proximal link {i} from the base "
                               "x-axis, counter-clockwise") for i, c in enumerate(qa, 1)]
    else:
        what = "slider travel along guide" if architecture == "3-PRR" else "length of leg"
        actuated = [Coordinate(c, "length", description=f"actuated: {what} {i}")
                    for i, c in enumerate(qa, 1)]
    last = {"3-RRR": "distal link", "3-PRR": "link", "3-RPR": "leg"}[architecture]
    coordinates = (*actuated,
                   *[Coordinate(c, "angle", description=f"passive: {last} {i} from the base x-axis")
                     for i, c in enumerate(psi, 1)],
                   Coordinate(x, "length", description="platform centre, x"),
                   Coordinate(y, "length", description="platform centre, y"),
                   Coordinate(phi, "angle", description="platform rotation, counter-clockwise"))
    derived = dict(kinetic_energy=kinetic_energy, potential_energy=potential_energy, points=points)
    return system, tuple(params), tuple(inputs), dict(links=tuple(links), gravity=g, derived=derived,
                                                      coordinates=coordinates)


def _role(name):
    """The physical role of a platform parameter (declared here, read by the checks)."""
    if name == "g":
        return "gravity"
    if name[0] in "xy" or name.startswith("al"):   # joint placements, guide directions
        return "geometry"
    return {"m": "mass", "L": "length", "a": "com", "I": "inertia"}.get(name[0], "geometry")


def _build(architecture, builder, gravity):
    if not isinstance(gravity, bool):
        raise TypeError(f"gravity must be True or False (the plane vertical or horizontal); got "
                        f"{gravity!r}")
    system, params, inputs, extra = _platform_model(architecture, gravity=gravity)
    params = tuple(replace(p, role=_role(p.name)) for p in params)
    extra["topology"] = ("parallel_platform",)
    plane = "vertical plane, gravity along -y" if gravity else "horizontal plane"
    return Model(name=f"{architecture} parallel platform ({plane})", system=system,
                 parameters=params, inputs=inputs, builder=builder,
                 options=dict(gravity=gravity),
                 description=f"planar {architecture} platform: three legs closed at the platform "
                             "by holonomic constraints", **extra)


def three_rrr(*, gravity: bool = False) -> Model:
    """The 3-RRR platform: actuated revolute, passive elbow, passive revolute at the platform.

    Parameters
    ----------
    gravity : bool, keyword-only
        The plane vertical with ``g`` along ``-y`` (default: horizontal, no gravity).

    Returns
    -------
    Model
        Coordinates ``theta1..3`` (actuated, independent), ``psi1..3, x, y, phi`` (dependent);
        inputs ``tau1..3``; six holonomic loop closures.

    Examples
    --------
    >>> model = three_rrr()
    >>> [str(c) for c in model.q[:3]], model.n_dof, len(model.system.holonomic_constraints)
    (['theta1(t)', 'theta2(t)', 'theta3(t)'], 3, 6)
    """
    return _build("3-RRR", three_rrr, gravity)


def three_prr(*, gravity: bool = False) -> Model:
    """The 3-PRR platform: actuated sliders on fixed guides, links to the platform.

    Coordinates ``rho1..3`` (slider travel, independent), ``psi1..3, x, y, phi``; inputs
    ``F1..3`` along the guides.

    Examples
    --------
    >>> model = three_prr()
    >>> [str(f) for f in model.inputs], model.n_dof
    (['F1(t)', 'F2(t)', 'F3(t)'], 3)
    """
    return _build("3-PRR", three_prr, gravity)


def three_rpr(*, gravity: bool = False) -> Model:
    """The 3-RPR platform: legs of actuated length between base and platform revolutes.

    Coordinates ``rho1..3`` (leg lengths, independent), ``psi1..3, x, y, phi``; inputs
    ``F1..3`` along the legs.

    Examples
    --------
    >>> three_rpr(gravity=True).parameter_names[-1]
    'g'
    """
    return _build("3-RPR", three_rpr, gravity)


def geometry(model, p=None):
    """The kinematic geometry (:mod:`course_lib.kinematics.parallel`) of a platform model.

    Parameters
    ----------
    model : Model
        Built by :func:`three_rrr`, :func:`three_prr` or :func:`three_rpr`.
    p : mapping or array, optional
        Parameter values (defaults otherwise).

    Examples
    --------
    >>> g = geometry(three_rrr(), {"L1": 0.25})
    >>> g.architecture, g.proximal.tolist()
    ('3-RRR', [0.25, 0.25, 0.25])
    """
    kin = _kinematics()
    builders = {three_rrr: kin.ThreeRRR, three_prr: kin.ThreePRR, three_rpr: kin.ThreeRPR}
    if getattr(model, "builder", None) not in builders:
        raise TypeError(f"geometry() needs a parallel-platform model (three_rrr, three_prr, "
                        f"three_rpr); got {getattr(model, 'name', model)!r}")
    values = p if p is not None and not isinstance(p, dict) else model.parameter_values(p or {})
    v = dict(zip(model.parameter_names, np.asarray(values, dtype=float).tolist(), strict=True))
    base = [[v[f"xA{i}"], v[f"yA{i}"]] for i in (1, 2, 3)]
    platform = [[v[f"xb{i}"], v[f"yb{i}"]] for i in (1, 2, 3)]
    kind = builders[model.builder]
    if kind is kin.ThreeRRR:
        return kind(base, platform, v["L1"], v["L2"])
    if kind is kin.ThreePRR:
        return kind(base, platform, [v[f"alpha{i}"] for i in (1, 2, 3)], v["L2"])
    return kind(base, platform)


def state(model, pose, twist=(0.0, 0.0, 0.0), *, mode=(1, 1, 1), p=None) -> np.ndarray:
    """A consistent state ``x = [q, u]`` (18,) of a platform model at a platform pose and twist.

    The actuated joints come from the inverse kinematics in the working ``mode``, the passive
    angles from the legs' last links; the speeds from ``qdot = B^-1 A xdot`` and the legs'
    velocities, so every loop closure and its time derivative vanish.

    Parameters
    ----------
    model : Model
        A parallel-platform model.
    pose, twist : array (3,)
        ``(x, y, phi)`` [m, m, rad] and its rate ``(x', y', phi')``.
    mode : tuple, keyword-only
        Working mode of the legs.
    p : mapping or array, optional
        Parameter values.

    Examples
    --------
    >>> x0 = state(three_rrr(), [0.01, 0.0, 0.1], [0.0, 0.02, 0.0])
    >>> x0.shape
    (18,)
    """
    g = geometry(model, p)
    pose = np.asarray(pose, dtype=float)
    twist = np.asarray(twist, dtype=float)
    kin = _kinematics()
    q = kin.inverse_kinematics(g, pose, mode=mode)
    pts = kin.leg_points(g, pose, q)
    e = pts["B"] - pts["C"]
    psi = np.arctan2(e[:, 1], e[:, 0])
    qdot = kin.jacobians(g, pose, q).inverse @ twist
    return np.concatenate([q, psi, pose, leg_speeds(g, pose, q, twist, qdot)])


def leg_speeds(g, pose, q, twist, qdot) -> np.ndarray:
    """All nine rates ``u = [q', psi', x']`` (9,) for a platform twist and actuated rates.

    The passive rates ``psi_i'`` follow from the velocity of the platform joint relative to the
    leg's middle joint, normal to the leg's last link. ``qdot`` is normally ``B^-1 A x'``; the
    checks pass other values to build the velocity map of a mistake.

    Examples
    --------
    >>> g = geometry(three_rrr())
    >>> pose, twist = np.array([0.01, 0.0, 0.1]), np.array([0.0, 0.02, 0.0])
    >>> from course_lib.kinematics import parallel as kin
    >>> q = kin.inverse_kinematics(g, pose)
    >>> u = leg_speeds(g, pose, q, twist, kin.jacobians(g, pose, q).inverse @ twist)
    >>> bool(np.allclose(u, state(three_rrr(), pose, twist)[9:]))
    True
    """
    pose, twist, qdot = (np.asarray(v, dtype=float) for v in (pose, twist, qdot))
    pts = _kinematics().leg_points(g, pose, q)
    e = pts["B"] - pts["C"]
    psi = np.arctan2(e[:, 1], e[:, 0])
    Rb = pts["B"] - pose[:2]
    vB = twist[:2] + twist[2] * np.column_stack([-Rb[:, 1], Rb[:, 0]])
    dC, _ = g.circle_rates(q)
    vC = dC * qdot[:, None]
    normal = np.column_stack([-np.sin(psi), np.cos(psi)])
    psidot = np.sum((vB - vC) * normal, 1) / np.hypot(e[:, 0], e[:, 1])
    return np.concatenate([qdot, psidot, twist])
