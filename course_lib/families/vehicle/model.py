"""A vehicle in a turn: lateral velocity, yaw rate and roll of a sprung mass on an unsprung mass.

The 3-degree-of-freedom yaw-roll-lateral model of the stage 07 seed paper (its equations were
lost in the text, so the model is derived here from the standard formulation; every assumption is
listed below). Two rigid bodies:

* the **unsprung mass** ``m_u`` (axles and wheels, one rigid body), centre of mass ``O`` at height
  ``h_u`` above the road, moving with the constant forward speed ``U`` along its own x axis and
  the lateral velocity ``v`` along its y axis, turning at the yaw rate ``r`` about the vertical;
  it neither rolls, pitches nor heaves;
* the **sprung mass** ``m_s`` (the body), rolling by ``phi`` about the roll axis, a line along
  the vehicle's x axis through the roll centre ``R`` at ``h_r`` above ``O``; its centre of mass
  ``G`` is at ``h_g`` above ``R`` (the roll arm). ``O``, ``R`` and ``G`` are on one vertical line
  when ``phi = 0``. Central inertia ``J_x, J_y, J_z`` in the body's axes.

Frames: ``N`` the road; ``B`` the unsprung mass (x forward, y to the left, z up), yawed by
``psi``; ``S`` the sprung mass, rolled by ``phi`` about ``B.x`` (positive ``phi`` moves ``G`` to
the right, i.e. outwards in a left turn). Coordinates ``q = [y, psi, phi]`` with ``q' = u``:
``y`` is the integral of the lateral velocity (``y_dot = v``, a quasi-coordinate: no equation
contains ``y`` or ``psi``), ``psi_dot = r`` the yaw rate, ``phi_dot`` the roll rate.

Loads:

* the roll springs ``K_phi_f``, ``K_phi_r`` (N m/rad) and the dampers ``c_f``, ``c_r`` (N s/m,
  one at each wheel, at half the track ``t_w / 2`` from the roll axis: a roll damping of
  ``c t_w^2 / 2`` N m s/rad per axle) act between the two bodies about the roll axis;
* the tyres' lateral forces, along each wheel's own lateral axis (steered by ``delta_fl``,
  ``delta_fr`` at the front, the inputs; the rear wheels are not steered), at the contact points
  ``(x_i, y_i, -h_u)`` from ``O`` with ``x = a`` front, ``-b`` rear and ``y = +-t_w/2``. Slip
  angles ``alpha_i = delta_i - (v + x_i r) / U`` (small angles, the track's effect on the
  wheel's speed neglected: the bicycle model's slip per axle). Linear tyres (default):
  ``F_i = C_alpha_i alpha_i``; ``tyres="load-sensitive"``: ``F_i = C_alpha_i alpha_i Fz_i /
  Fz0_i``, the cornering stiffness proportional to the wheel's vertical load ``Fz_i`` (``Fz0_i``
  the static load). That law is linear in the loads, so the algebraic part stays a linear
  system; it couples tyre forces and loads (front/rear transfer), but an axle's total lateral
  force is unchanged by the left/right transfer, which a degressive (nonlinear) law would
  change: that one is not offered.
* gravity ``g`` on both bodies; the road's vertical forces ``Fz_i`` at the four contact points;
  a longitudinal force ``F_x`` at the rear axle's centre on the road that keeps ``U`` constant
  (a rear-wheel drive split equally left/right).

Algebraic unknowns (the paper's reaction forces) and how they are fixed: the force ``F_R`` (3
components in ``B``) and the moment ``M_R`` (about ``B.y``, ``B.z``; the roll axis transmits
only the springs' moment) of the unsprung on the sprung mass at ``R``; the four loads ``Fz_i``;
the drive force ``F_x``. Equations (:func:`vehicle_dae`): Newton and Euler for the sprung mass
(6), Newton and Euler about y, z for the unsprung mass (5), and, instead of its Euler equation
about x, one roll-moment balance per axle about that axle's roll centre (2), the unsprung mass
split between the axles as the static loads are (``b/L`` front): 13 equations for 3
accelerations and 10 unknowns. The four wheel loads of a rigid unsprung mass on four points are
otherwise statically indeterminate; the per-axle balance (the paper's torsional-spring
equation) is what fixes the left/right split of each axle.

Vertical balance (a consequence of the exact roll kinematics, kept on purpose): ``G`` turns on a
circle of radius ``h_g`` about the roll axis, so its height ``h_u + h_r + h_g cos(phi)`` changes
at second order in the roll, ``z_G'' = -h_g (phi'' sin(phi) + phi'^2 cos(phi))``, and the road
carries the weight plus that inertia force: ``Fz_fl + Fz_fr + Fz_rl + Fz_rr = (m_s + m_u) g +
m_s z_G''``, exactly, at every instant (the output ``a_z_G`` is ``z_G''``). In a steady turn
(``phi' = phi'' = 0``) the loads sum to the weight exactly; during the paper's transient the
difference stays below 1e-5 of the weight. The small-roll shortcut of many textbook models
(``z_G'' = 0``, ``G`` moving only sideways) is not made: it would contradict the rigid body's
own kinematics, and Kane's equations and the Newton-Euler equations would no longer agree.

Further assumptions: the roll axis is horizontal (the paper's ``eta = 0``); the two centres of
mass lie at the same longitudinal position; no pitch or heave of the body, no roll steer or
camber; the forward speed ``U`` and the cornering stiffnesses (absent from the paper's table)
are this module's choices: ``U = 10 m/s`` and ``C_alpha = 60 kN/rad`` per tyre. The paper's
table gives ``W_s = 23000 N`` for ``m_s = 2300 kg`` (``g = 10``); ``g = 9.81`` here. Its
entries ``e = 0.6 m`` and ``d = 0.4 m`` are not explained in the surviving text and are not used.
The paper's inertias (tens of kg m^2) are much smaller than a real car's; they are kept as the
defaults, as the paper's table has them. :data:`REALISTIC` replaces them, and the dampers, by a
set for the transients (:func:`realistic_parameters` says how each value is found).

The model (:func:`vehicle`) is the two-body :class:`sympy.physics.mechanics.System` whose
Kane's equations are :attr:`Model.eom` (the reaction forces do no work there and never appear);
:func:`vehicle_dae` is the same vehicle written as the paper does, Newton-Euler with the reaction
forces as unknowns, the system that :mod:`course_lib.dae` reduces or hands to a DAE solver. The
declared outputs (wheel loads, axle lateral forces, lateral acceleration) come from that
reduction.
"""
from __future__ import annotations

import sympy as sp
from sympy.physics import mechanics as me

from ...models.base import Coordinate, Model, Parameter, newtonian_system

__all__ = ["vehicle", "vehicle_dae", "PAPER_STEERING", "REALISTIC", "REALISTIC_ROLL_DAMPING",
           "realistic_parameters", "TYRES", "WHEELS"]

TYRES = ("linear", "load-sensitive")
WHEELS = ("fl", "fr", "rl", "rr")
#: The seed paper's steering angles (rad) of the front wheels, as its table gives them.
PAPER_STEERING = {"delta_fl": 0.0524, "delta_fr": 0.0698}

# name, description, unit, default (the paper's table where it has the value)
_PARAMETERS = (
    ("m_s", "sprung mass (the body)", "kg", 2300.0),
    ("m_u", "unsprung mass (axles and wheels)", "kg", 400.0),
    ("h_g", "roll arm: centre of mass G of the sprung mass above the roll centre R", "m", 0.3),
    ("h_r", "roll centre R above the unsprung centre of mass O", "m", 0.5),
    ("h_u", "unsprung centre of mass O above the road (assumed: wheel-centre height)", "m", 0.3),
    ("a", "front axle ahead of the centres of mass", "m", 1.5),
    ("b", "rear axle behind the centres of mass", "m", 1.5),
    ("t_w", "track width", "m", 1.5),
    ("J_x", "roll moment of inertia of the sprung mass about G", "kg m^2", 60.0),
    ("J_y", "pitch moment of inertia of the sprung mass about G", "kg m^2", 80.0),
    ("J_z", "yaw moment of inertia of the sprung mass about G", "kg m^2", 70.0),
    ("I_z", "yaw moment of inertia of the unsprung mass about O", "kg m^2", 60.0),
    ("K_phi_f", "roll stiffness of the front axle", "N m/rad", 100e3),
    ("K_phi_r", "roll stiffness of the rear axle", "N m/rad", 100e3),
    ("c_f", "damping rate of each front damper (at half the track)", "N s/m", 40e3),
    ("c_r", "damping rate of each rear damper (at half the track)", "N s/m", 40e3),
    ("C_alpha_f", "cornering stiffness of each front tyre (assumed)", "N/rad", 60e3),
    ("C_alpha_r", "cornering stiffness of each rear tyre (assumed)", "N/rad", 60e3),
    ("U", "forward speed, held constant (assumed)", "m/s", 10.0),
    ("g", "gravitational acceleration", "m/s^2", 9.81),
)

#: The damping ratio the realistic dampers are sized for (:func:`realistic_parameters`).
REALISTIC_ROLL_DAMPING = 0.5
#: The roll radius of gyration of the sprung mass the realistic set assumes (m).
ROLL_GYRATION = 0.6


def realistic_parameters(values=None) -> dict:
    """Inertias and roll dampers of a real car of the paper's mass and size, for the transients.

    The paper's table gives ``J_x = 60``, ``J_z = 70`` and ``I_z = 60 kg m^2`` for a 2300 kg body
    on a 3 m wheelbase, and dampers that give the roll a damping ratio above 6: a real car's
    yaw inertia (both bodies) is some fifty times larger and its body roll is underdamped. The
    steady turn (the roll gain, the steady yaw rate, the wheel loads) holds no damping, and
    inertia only through the yawing body's small gyroscopic roll moment (``J_y``, ``J_z``: the
    paper's steady roll moves by 0.02 % with this set), so the paper's results hold with either
    set; the transients change (how fast the yaw rate builds up, the roll eigenvalues, the step
    a stable explicit solver may take). This set keeps every value of ``values`` (default: the
    paper's) and replaces only these six:

    * ``J_z = m_s a b`` and ``I_z = m_u a b`` -- *derived*: the yaw radius of gyration ``k_z``
      of a car is close to ``sqrt(a b)`` (Milliken & Milliken, *Race Car Vehicle Dynamics*,
      1995, the "dynamic index" ``k_z^2 / (a b)``, near 1 for passenger cars; Rajamani's
      mid-size sedan, *Vehicle Dynamics and Control*, 2nd ed. 2012, ``m = 1573 kg``,
      ``I_z = 2873 kg m^2``, ``l_f = 1.1 m``, ``l_r = 1.58 m``, has 1.05). For the unsprung
      mass, wheels and axles at the axles with the static split ``b/L`` front, ``m_u a b`` is
      exact.
    * ``J_x = m_s k_x^2`` with ``k_x =`` :data:`ROLL_GYRATION` ``= 0.6 m`` -- *assumed* (about
      0.4 of the track), which puts the roll frequency on the paper's roll springs near 2 Hz.
    * ``J_y = J_z - J_x`` -- *derived* from the flat-body estimate ``J_z ~ J_x + J_y``; the
      model has no pitch, ``J_y`` enters only through the rolled body's yaw inertia.
    * ``c_f = c_r`` -- *derived*: a roll damping ratio :data:`REALISTIC_ROLL_DAMPING` of the body
      rolling about a fixed roll axis (``J_x + m_s h_g^2`` on the springs' net stiffness
      ``K_phi_f + K_phi_r - m_s g h_g``), shared equally by the four dampers at ``t_w / 2``.
      In the full model the unsprung mass moves sideways too, which lightens the roll's
      inertia a little: the tutorial computes the roll eigenvalues that result.

    Examples
    --------
    >>> r = realistic_parameters()
    >>> round(r["J_z"]), round(r["I_z"]), round(r["J_x"]), round(r["c_f"])
    (5175, 900, 828, 6285)
    """
    d = {name: value for name, _, _, value in _PARAMETERS}
    unknown = sorted(set(values or {}) - set(d))
    if unknown:
        raise ValueError(f"unknown vehicle parameters {unknown}; the vehicle's are {sorted(d)}.")
    d.update(values or {})
    ab = d["a"] * d["b"]
    J_x = d["m_s"] * ROLL_GYRATION ** 2
    J_z = d["m_s"] * ab
    stiffness = d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"]
    if stiffness <= 0:
        raise ValueError(f"the roll springs ({d['K_phi_f'] + d['K_phi_r']:g} N m/rad) do not hold "
                         f"the rolled body's weight ({d['m_s'] * d['g'] * d['h_g']:g} N m/rad): "
                         "no roll damping ratio to size the dampers for; stiffen the springs.")
    roll = 2 * REALISTIC_ROLL_DAMPING * (stiffness * (J_x + d["m_s"] * d["h_g"] ** 2)) ** 0.5
    damper = roll / d["t_w"] ** 2          # four dampers at t_w/2: c t_w^2 / 2 per axle, two axles
    return {"J_x": J_x, "J_y": J_z - J_x, "J_z": J_z, "I_z": d["m_u"] * ab,
            "c_f": damper, "c_r": damper}


#: The realistic inertias and dampers for the paper's vehicle (:func:`realistic_parameters`).
REALISTIC = realistic_parameters()

#: The physical role of each parameter (declared here, read by the checks' diagnoses).
_ROLES = {"m_s": "mass", "m_u": "mass", "h_g": "com", "h_r": "geometry", "h_u": "com",
          "a": "length", "b": "length", "t_w": "length", "J_x": "inertia", "J_y": "inertia",
          "J_z": "inertia", "I_z": "inertia", "K_phi_f": "spring", "K_phi_r": "spring",
          "c_f": "friction", "c_r": "friction", "C_alpha_f": "other", "C_alpha_r": "other",
          "U": "other", "g": "gravity"}


class Mechanics:
    """The mechanics of the vehicle, built once per model: frames, points, bodies, loads."""

    def __init__(self, tyres):
        if tyres not in TYRES:
            raise ValueError(f"tyres must be one of {TYRES}, got {tyres!r}: 'linear' for a "
                             "constant cornering stiffness, 'load-sensitive' for a cornering "
                             "stiffness proportional to the wheel's vertical load.")
        self.tyres = tyres
        self.params = tuple(Parameter(sp.Symbol(n), d, unit, v, role=_ROLES[n])
                            for n, d, unit, v in _PARAMETERS)
        P = self.P = {p.name: p.symbol for p in self.params}
        self.system, ground = newtonian_system()
        N = self.N = ground.frame
        self.q = list(me.dynamicsymbols("y psi phi"))
        v, r, p = self.u = list(me.dynamicsymbols("v r p"))
        self.delta = tuple(me.dynamicsymbols("delta_fl delta_fr"))
        self.loads = dict(zip(WHEELS, me.dynamicsymbols("Fz_fl Fz_fr Fz_rl Fz_rr"), strict=True))
        B = self.B = me.ReferenceFrame("B")
        B.orient_axis(N, N.z, self.q[1])
        B.set_ang_vel(N, r * N.z)
        S = self.S = me.ReferenceFrame("S")
        S.orient_axis(B, B.x, self.q[2])
        S.set_ang_vel(B, p * B.x)
        O = self.O = me.Point("O")
        O.set_vel(N, P["U"] * B.x + v * B.y)
        R = self.R = O.locatenew("R", P["h_r"] * B.z)
        R.v2pt_theory(O, N, B)
        G = self.G = R.locatenew("G", P["h_g"] * S.z)
        G.v2pt_theory(R, N, S)
        self.sprung = me.RigidBody("sprung", G, S, P["m_s"],
                                   (me.inertia(S, P["J_x"], P["J_y"], P["J_z"]), G))
        self.unsprung = me.RigidBody("unsprung", O, B, P["m_u"],
                                     (me.inertia(B, 0, 0, P["I_z"]), O))
        self.L = P["a"] + P["b"]
        self.mass = P["m_s"] + P["m_u"]
        half = P["t_w"] / 2
        self.x_of = {"fl": P["a"], "fr": P["a"], "rl": -P["b"], "rr": -P["b"]}
        self.y_of = {"fl": half, "fr": -half, "rl": half, "rr": -half}
        steer = {"fl": self.delta[0], "fr": self.delta[1], "rl": sp.S.Zero, "rr": sp.S.Zero}
        self.contact, self.lateral, self.direction = {}, {}, {}
        for w in WHEELS:
            Pw = O.locatenew(f"P_{w}", self.x_of[w] * B.x + self.y_of[w] * B.y - P["h_u"] * B.z)
            Pw.v2pt_theory(O, N, B)
            axle = w[0]
            C = P[f"C_alpha_{axle}"]
            alpha = steer[w] - (v + self.x_of[w] * r) / P["U"]
            if tyres == "load-sensitive":
                C = C * self.loads[w] / self.static_load(w)
            self.contact[w] = Pw
            self.lateral[w] = C * alpha
            self.direction[w] = -sp.sin(steer[w]) * B.x + sp.cos(steer[w]) * B.y
        # moment of the springs and dampers of each axle on the unsprung mass, about +B.x
        self.roll_moment = {ax: P[f"K_phi_{ax}"] * self.q[2] + P[f"c_{ax}"] * P["t_w"]**2 / 2 * p
                            for ax in "fr"}
        self.drive_point = O.locatenew("P_drive", -P["b"] * B.x - P["h_u"] * B.z)
        self.drive_point.v2pt_theory(O, N, B)

        s = self.system
        s.add_coordinates(*self.q)
        s.add_speeds(*self.u)
        s.add_kdes(*[qi.diff() - ui for qi, ui in zip(self.q, self.u, strict=True)])
        s.add_bodies(self.sprung, self.unsprung)
        s.apply_uniform_gravity(-P["g"] * N.z)
        s.add_actuators(me.TorqueActuator(-(self.roll_moment["f"] + self.roll_moment["r"]),
                                          B.x, S, B))
        for w in WHEELS:
            s.add_loads((self.contact[w], self.lateral[w] * self.direction[w]))
        # speeds -> coordinate rates, for what is written in q, q', q''
        t = me.dynamicsymbols._t
        self.rates = {ui.diff(t): qi.diff(t, 2) for qi, ui in zip(self.q, self.u, strict=True)}
        self.rates.update({ui: qi.diff(t) for qi, ui in zip(self.q, self.u, strict=True)})

    def static_load(self, wheel):
        P = self.P
        return self.mass * P["g"] * (P["b"] if wheel[0] == "f" else P["a"]) / (2 * self.L)

    def newton_euler(self):
        """The 13 Newton-Euler equations with the 10 reaction unknowns (see the module), cached."""
        if getattr(self, "_newton_euler", None) is None:
            self._newton_euler = self._form_newton_euler()
        return self._newton_euler

    def dae(self, defaults=None, name=""):
        from ...dae import DAESystem
        eqs, unknowns = self.newton_euler()
        return DAESystem(equations=sp.Matrix(eqs), q=sp.Matrix(self.q),
                         unknowns=sp.Matrix(unknowns), inputs=sp.Matrix(self.delta),
                         parameters=tuple(p.symbol for p in self.params),
                         defaults=dict(defaults or {}), name=name)

    def reduction(self):
        """The symbolic reduction of :meth:`dae` (:func:`course_lib.dae.reduce`), cached."""
        if getattr(self, "_reduction", None) is None:
            from ...dae import reduce
            self._reduction = reduce(self.dae())
        return self._reduction

    def _form_newton_euler(self):
        P, N, B = self.P, self.N, self.B
        FR = me.dynamicsymbols("F_Rx F_Ry F_Rz")
        MR = me.dynamicsymbols("M_Ry M_Rz")
        Fx = me.dynamicsymbols("F_x")
        F_R = FR[0] * B.x + FR[1] * B.y + FR[2] * B.z          # on the sprung mass, at R
        M_R = MR[0] * B.y + MR[1] * B.z
        spring = -(self.roll_moment["f"] + self.roll_moment["r"]) * B.x    # on the sprung mass
        G, O, R = self.G, self.O, self.R
        ms, mu, g = P["m_s"], P["m_u"], P["g"]
        eqs = []
        # sprung mass: Newton, Euler about G
        res = ms * G.acc(N) - F_R + ms * g * N.z
        eqs += [res.dot(B.x), res.dot(B.y), res.dot(B.z)]
        moment = M_R + spring + R.pos_from(G).cross(F_R)
        res = self.sprung.angular_momentum(G, N).dt(N) - moment
        eqs += [res.dot(B.x), res.dot(B.y), res.dot(B.z)]
        # unsprung mass: Newton, Euler about O (y, z)
        tyre = {w: self.lateral[w] * self.direction[w] + self.loads[w] * B.z for w in WHEELS}
        drive = Fx * B.x
        force = -F_R - mu * g * N.z + drive + sum(tyre.values(), 0 * B.x)
        res = mu * O.acc(N) - force
        eqs += [res.dot(B.x), res.dot(B.y), res.dot(B.z)]
        moment = (-M_R - spring + R.pos_from(O).cross(-F_R)
                  + self.drive_point.pos_from(O).cross(drive)
                  + sum((self.contact[w].pos_from(O).cross(tyre[w]) for w in WHEELS), 0 * B.x))
        res = self.unsprung.angular_momentum(O, N).dt(N) - moment
        eqs += [res.dot(B.y), res.dot(B.z)]
        # per axle: roll moments about the axle's roll centre, the unsprung mass split statically
        for ax, share, xa in (("f", P["b"] / self.L, P["a"]), ("r", P["a"] / self.L, -P["b"])):
            centre = O.locatenew(f"R_{ax}", xa * B.x + P["h_r"] * B.z)
            total = self.roll_moment[ax]
            for w in WHEELS:
                if w[0] == ax:
                    total += self.contact[w].pos_from(centre).cross(tyre[w]).dot(B.x)
            inertia = (O.locatenew(f"O_{ax}", xa * B.x).pos_from(centre)
                       .cross(-share * mu * O.acc(N))).dot(B.x)
            eqs.append(total + inertia)
        eqs = [sp.expand(e.xreplace(self.rates)) for e in eqs]
        unknowns = list(FR) + list(MR) + list(self.loads.values()) + [Fx]
        return eqs, unknowns


def vehicle(*, tyres: str = "linear") -> Model:
    """The 3-DOF lateral/yaw/roll vehicle of the stage 07 seed paper, in a turn.

    Parameters
    ----------
    tyres : {"linear", "load-sensitive"}
        Lateral tyre force proportional to the slip angle (default), or also to the wheel's
        vertical load (then the loads enter Kane's equations as unknown functions: the closed
        equations are ``vehicle_dae(model).statespace()``, which solves the linear system of
        accelerations and unknowns numerically at every call; its symbolic solve grows too
        large, and the model declares no outputs).

    Returns
    -------
    Model
        Coordinates ``y, psi, phi`` (``y_dot = v`` the lateral velocity, ``psi_dot = r`` the yaw
        rate, ``phi`` the roll angle), inputs ``delta_fl, delta_fr`` (front steering angles, rad;
        the paper's are :data:`PAPER_STEERING`), the paper's parameters (module docstring).
        Outputs: the wheel loads ``Fz_fl, Fz_fr, Fz_rl, Fz_rr``, the axle lateral forces
        ``Fy_f, Fy_r`` (along the vehicle's y axis), the drive force ``F_x``, the lateral
        acceleration ``a_y = v' + U r`` of ``O`` and the vertical acceleration ``a_z_G`` of the
        sprung mass's centre of mass (the loads sum to ``(m_s + m_u) g + m_s a_z_G``).

    Examples
    --------
    >>> from course_lib.models import vehicle
    >>> car = vehicle()
    >>> car.n_dof, [str(c) for c in car.inputs], car.defaults()["m_s"]
    (3, ['delta_fl(t)', 'delta_fr(t)'], 2300.0)
    """
    v = Mechanics(tyres)
    derived = dict(kinetic_energy=lambda: _energy(v)[0], potential_energy=lambda: _energy(v)[1],
                   points=lambda: _points(v), outputs=lambda: _outputs(v), mechanics=v,
                   segments=[("P_fl", "O"), ("O", "P_fr"), ("O", "R"), ("R", "G")])
    return Model(name=f"vehicle in a turn ({tyres} tyres)", system=v.system,
                 parameters=v.params, inputs=v.delta, builder=vehicle,
                 options=dict(tyres=tyres), gravity=v.P["g"], derived=derived, topology=("vehicle",),
                 coordinates=(
                     Coordinate(v.q[0], "length", description="lateral position, the integral of "
                                                              "the lateral velocity v"),
                     Coordinate(v.q[1], "angle", description="yaw angle psi of the unsprung mass"),
                     Coordinate(v.q[2], "angle", description="roll angle phi of the sprung mass "
                                                             "about the roll axis")),
                 description="sprung mass rolling about a roll axis on an unsprung mass, "
                             "constant forward speed, tyre lateral forces from slip angles")


def _energy(v):
    P, N = v.P, v.N
    T = sum((b.kinetic_energy(N) for b in (v.sprung, v.unsprung)), sp.S.Zero).xreplace(v.rates)
    V = (P["m_s"] * P["g"] * v.G.pos_from(v.O).dot(N.z)
         + (P["K_phi_f"] + P["K_phi_r"]) * v.q[2] ** 2 / 2)
    return T, V


def _points(v):
    # the front axle's cross-section seen from behind (the page's x is the vehicle's right,
    # -B.y; its y the height): the unsprung mass (O and the front contacts), the roll centre R
    # and the centre of mass G; drawn as the segments of the model
    pts = {}
    for name, pt in (("O", v.O), ("R", v.R), ("G", v.G), ("P_fl", v.contact["fl"]),
                     ("P_fr", v.contact["fr"])):
        r = pt.pos_from(v.O)
        pts[name] = (-r.dot(v.B.y), r.dot(v.B.z) + v.P["h_u"])
    return pts


def vehicle_dae(model: Model):
    """The vehicle as the paper writes it: Newton-Euler with the reaction forces as unknowns.

    Returns
    -------
    course_lib.dae.DAESystem
        13 equations, linear in the accelerations ``y'', psi'', phi''`` and in the 10 unknowns
        ``F_Rx, F_Ry, F_Rz, M_Ry, M_Rz, Fz_fl, Fz_fr, Fz_rl, Fz_rr, F_x`` (module docstring).

    Examples
    --------
    >>> from course_lib.models import vehicle, vehicle_dae
    >>> dae = vehicle_dae(vehicle())
    >>> len(dae.equations), len(dae.unknowns)
    (13, 10)
    """
    return _mechanics(model).dae(model.defaults(), model.name)


def _mechanics(model):
    v = model.derived.get("mechanics")
    if not isinstance(v, Mechanics):
        raise TypeError(f"vehicle_dae needs a model built by course_lib.models.vehicle(), got "
                        f"{getattr(model, 'name', type(model).__name__)!r}.")
    return v


def _outputs(v):
    if v.tyres != "linear":
        # the loads in the tyre forces couple the whole linear system: its symbolic solve grows
        # past what is practical, so the outputs come from vehicle_dae(model).statespace()
        return {}
    red = v.reduction()
    unknowns = list(v.dae().unknowns)
    z = dict(zip(unknowns, red.unknowns_of_accelerations, strict=True))
    out = {str(w).replace("(t)", ""): z[w] for w in v.loads.values()}
    for ax in "fr":
        out[f"Fy_{ax}"] = sum((v.lateral[w] * v.direction[w].dot(v.B.y)).xreplace(z).xreplace(v.rates)
                              for w in WHEELS if w[0] == ax)
    out["F_x"] = z[unknowns[-1]]
    out["a_y"] = (v.O.acc(v.N).dot(v.B.y)).xreplace(v.rates)
    out["a_z_G"] = (v.G.acc(v.N).dot(v.N.z)).xreplace(v.rates)
    return out
