"""Independent verification of the pendulum family (course_lib.models.pendulum).

The references are written here, not taken from course_lib:

* Lagrange's equations of the single and double compound pendulum from T, V, the Rayleigh
  dissipation function and the joint power, each written out from the geometry and
  differentiated with plain ``sympy.diff``;
* Pinocchio (pip package ``pin``), an independent rigid-body code, for the n-link chain:
  ``crba`` (M), ``rnea``/``nonLinearEffects`` (C q' + G) and ``aba`` (forward dynamics);
* Newton's law for the pivot reaction.

Equality is decided exactly where it is cheap (sines and cosines of sums expanded, then the
difference reduced modulo sin^2 + cos^2 = 1, which is decisive, not a heuristic simplify) and
numerically at 25 random states with random parameters to 1e-12 relative.
"""
from __future__ import annotations

import functools
import inspect
import itertools

import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

import course_lib as cl
from helpers import numeric, trig_identity_zero  # noqa: F401  (tests/ is on sys.path)
from course_lib.models import UnknownParameterError


t = dynamicsymbols._t
N_STATES = 25
RTOL = 1e-12


# --- helpers ------------------------------------------------------------------------------------


def random_values(model, rng) -> dict:
    """Physical random parameter values: every default scaled by a factor in [0.5, 2]."""
    return {p.name: (p.default * rng.uniform(0.5, 2.0) if p.name != "g" else 9.81)
            for p in model.parameters}


def random_states(model, rng, count=N_STATES):
    """(q, qd, qdd, r, p): angles over a full turn, rates and inputs of a few units."""
    n, k = model.n_dof, len(model.inputs)
    for _ in range(count):
        values = random_values(model, rng)
        yield (rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n),
               rng.uniform(-2, 2, k), model.parameter_values(values), values)


def assert_close(actual, expected, what):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, err_msg=what)


def build(builder, **options):
    """Models are cached for the module: the 4-link derivation alone takes about half a second."""
    function = getattr(cl, builder)
    defaults = {k: v.default for k, v in inspect.signature(function).parameters.items()
                if v.default is not inspect.Parameter.empty}
    return _build(builder, tuple(sorted({**defaults, **options}.items())))


@functools.cache
def _build(builder, options):
    model = getattr(cl, builder)(**dict(options))
    _ = model.eom.mass_matrix  # form the equations once
    return model


# --- the hand derivation ------------------------------------------------------------------------
@functools.cache
def _hand_lagrange(n, angles):
    """Lagrange's equations of the n-link planar compound pendulum, from the geometry.

    Link i: mass m_i, joint-to-joint length L_i, centre of mass at a_i from joint i, central
    inertia I_i; angles from the downward vertical, counter-clockwise, gravity along -y; viscous
    friction b_i and a torque tau_i at joint i, both acting on the relative rate of joint i.
    """
    sfx = (lambda i: "") if n == 1 else str
    q = [dynamicsymbols(f"theta{sfx(i)}") for i in range(1, n + 1)]
    m, L, a, I, b = ([sp.Symbol(f"{x}{sfx(i)}") for i in range(1, n + 1)] for x in "mLaIb")
    tau = [dynamicsymbols(f"tau{sfx(i)}") for i in range(1, n + 1)]
    g = sp.Symbol("g")
    # absolute angle of each link from the downward vertical
    phi = list(itertools.accumulate(q)) if angles == "relative" else list(q)
    T, V = sp.S.Zero, sp.S.Zero
    x_joint, y_joint = sp.S.Zero, sp.S.Zero
    for i in range(n):
        x = x_joint + a[i] * sp.sin(phi[i])
        y = y_joint - a[i] * sp.cos(phi[i])
        T += m[i] * (x.diff(t) ** 2 + y.diff(t) ** 2) / 2 + I[i] * phi[i].diff(t) ** 2 / 2
        V += m[i] * g * y
        x_joint += L[i] * sp.sin(phi[i])
        y_joint -= L[i] * sp.cos(phi[i])
    # rate of joint i: link i relative to link i-1
    w = [phi[0].diff(t)] + [phi[i].diff(t) - phi[i - 1].diff(t) for i in range(1, n)]
    D = sum((b[i] * w[i] ** 2 / 2 for i in range(n)), sp.S.Zero)    # Rayleigh dissipation
    P = sum((tau[i] * w[i] for i in range(n)), sp.S.Zero)            # power of the joint torques
    qd = [qi.diff(t) for qi in q]
    qdd = [qi.diff(t, 2) for qi in q]
    Lag = T - V
    E = sp.Matrix([Lag.diff(v).diff(t) - Lag.diff(x) + D.diff(v) - P.diff(v) for x, v in zip(q, qd)])
    return dict(M=E.jacobian(qdd), forcing=-E.xreplace({acc: 0 for acc in qdd}), T=T, V=V,
                Q=-sp.Matrix([D.diff(v) for v in qd]),
                B=sp.Matrix([[P.diff(v).diff(r) for r in tau] for v in qd]),
                tip=(x_joint, y_joint), b=b, tau=tau)


def hand_lagrange(n, *, angles="relative", friction=False, torque=False):
    """The hand derivation of one variant: friction coefficients or torques set to zero if absent."""
    full = _hand_lagrange(n, angles)
    off = {} if friction else {bi: 0 for bi in full["b"]}
    if not torque:
        off.update({ti: 0 for ti in full["tau"]})
    out = {k: full[k].xreplace(off) for k in ("M", "forcing", "T", "V", "Q")}
    out["B"] = full["B"] if torque else sp.zeros(n, 0)
    out["tip"] = full["tip"]
    return out


HAND_CASES = [("single_pendulum", 1, dict(friction=f, torque=f)) for f in (False, True)]
HAND_CASES += [("double_pendulum", 2, dict(angles="relative", friction=f, torque=f))
               for f in (False, True)]
HAND_CASES += [("double_pendulum", 2, dict(angles="absolute", friction=f, torque=tq))
               for f, tq in ((False, False), (True, False), (False, True), (True, True))]


def _case_id(case):
    builder, _, opts = case
    return "-".join([builder.split("_")[0]] + [str(v) if k == "angles" else k
                                                for k, v in opts.items() if v])


@pytest.mark.parametrize("case", HAND_CASES, ids=[_case_id(c) for c in HAND_CASES])
def test_equations_equal_the_hand_derivation(case):
    builder, n, opts = case
    model = build(builder, **opts)
    hand = hand_lagrange(n, **opts)
    eom = model.eom
    # exact: mass matrix, forcing, energies
    for what, gen, ref in (("M", eom.mass_matrix, hand["M"]), ("forcing", eom.forcing, hand["forcing"])):
        for idx in np.ndindex(gen.shape):
            assert trig_identity_zero(gen[idx] - ref[idx]), f"{model.name}: {what}{list(idx)} differs"
    assert trig_identity_zero(eom.kinetic_energy - hand["T"]), f"{model.name}: T differs"
    assert trig_identity_zero(eom.potential_energy - hand["V"]), f"{model.name}: V differs"
    # numeric, random states and random parameter values
    M_gen, M_ref = numeric(eom.mass_matrix, model, matrix=True), numeric(hand["M"], model, matrix=True)
    F_gen, F_ref = numeric(eom.forcing, model), numeric(hand["forcing"], model)
    for q, qd, _, r, p, _ in random_states(model, np.random.default_rng(1)):
        assert_close(M_gen(q, p=p), M_ref(q, p=p), f"{model.name}: M at q={q}")
        assert_close(F_gen(q, qd, r=r, p=p), F_ref(q, qd, r=r, p=p), f"{model.name}: forcing at q={q}")


@pytest.mark.parametrize("case", HAND_CASES, ids=[_case_id(c) for c in HAND_CASES])
def test_friction_and_actuation_split_equal_the_hand_derivation(case):
    builder, n, opts = case
    model = build(builder, **opts)
    hand = hand_lagrange(n, **opts)
    eom = model.eom
    assert eom.actuation.shape == hand["B"].shape
    assert sp.expand(eom.actuation - hand["B"]) == sp.zeros(*hand["B"].shape), \
        f"{model.name}: B = {eom.actuation}, expected {hand['B']}"
    assert all(trig_identity_zero(e) for e in eom.other_forces - hand["Q"]), \
        f"{model.name}: Q = {eom.other_forces.T}, expected {hand['Q'].T}"


# --- Pinocchio, n-link chain --------------------------------------------------------------------
def pinocchio_chain(pin, values, n):
    """The chain in Pinocchio: revolute-z joints, links hanging along -y, COM at (0, -a_i, 0)."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -values["g"], 0.0])
    parent, placement = 0, pin.SE3.Identity()
    for i in range(1, n + 1):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        inertia = np.diag([values[f"I{i}"]] * 3)  # only Izz matters in the plane
        model.appendBodyToJoint(joint, pin.Inertia(values[f"m{i}"], np.array([0.0, -values[f"a{i}"], 0.0]),
                                                   inertia), pin.SE3.Identity())
        parent, placement = joint, pin.SE3(np.eye(3), np.array([0.0, -values[f"L{i}"], 0.0]))
    return model


def relative_from_absolute(n):
    """D with q_relative = D q_absolute (joint angle i = link angle i - link angle i-1)."""
    return np.eye(n) - np.eye(n, k=-1)


CHAIN_CASES = [(n, angles) for n in (2, 3, 4) for angles in ("relative", "absolute")]


@pytest.mark.parametrize("n, angles", CHAIN_CASES, ids=[f"{n}-{a}" for n, a in CHAIN_CASES])
def test_chain_agrees_with_pinocchio(n, angles, pin):
    model = build("pendulum_chain", n=n, angles=angles, friction=True, torque=True)
    eom = model.eom
    M_f = numeric(eom.mass_matrix, model, matrix=True)
    Cqd_G = numeric(eom.coriolis * eom.u + eom.gravity, model)
    F_f = numeric(eom.forcing, model)
    D = np.eye(n) if angles == "relative" else relative_from_absolute(n)
    for q, qd, _, r, p, values in random_states(model, np.random.default_rng(n), count=20):
        pm = pinocchio_chain(pin, values, n)
        data = pm.createData()
        qj, vj = D @ q, D @ qd          # Pinocchio's joint angles and rates
        Mj = pin.crba(pm, data, qj)
        Mj = np.triu(Mj) + np.triu(Mj, 1).T
        nle = pin.nonLinearEffects(pm, data, qj, vj)
        assert_close(nle, pin.rnea(pm, data, qj, vj, np.zeros(n)), "pinocchio rnea vs nle")
        b = np.array([values[f"b{i}"] for i in range(1, n + 1)])
        tau = r - b * vj               # joint torques: inputs and joint friction
        # in absolute angles: T = qd' D' Mj D qd / 2 and the generalized forces are D' tau
        assert_close(M_f(q, p=p), D.T @ Mj @ D, f"{model.name}: M vs crba at q={q}")
        assert_close(Cqd_G(q, qd, p=p), D.T @ nle, f"{model.name}: C q' + G vs rnea at q={q}")
        assert_close(F_f(q, qd, r=r, p=p), D.T @ (tau - nle), f"{model.name}: forcing at q={q}")
        qdd = np.linalg.solve(M_f(q, p=p), F_f(q, qd, r=r, p=p))
        assert_close(D @ qdd, pin.aba(pm, data, qj, vj, tau), f"{model.name}: q'' vs aba at q={q}")


# --- equilibria and small oscillations -----------------------------------------------------------
# (options shared with the cases above, so that the cached models are reused)
FAMILY = [("single_pendulum", dict(friction=False, torque=False)),
          ("double_pendulum", dict(angles="relative", friction=False, torque=False)),
          ("double_pendulum", dict(angles="absolute", friction=False, torque=False)),
          ("pendulum_chain", dict(n=3, angles="relative", friction=True, torque=True)),
          ("pendulum_chain", dict(n=3, angles="absolute", friction=True, torque=True))]
FAMILY_IDS = ["single", "double-relative", "double-absolute", "chain3-relative", "chain3-absolute"]


@pytest.mark.parametrize("builder, opts", FAMILY, ids=FAMILY_IDS)
def test_hanging_and_inverted_positions_are_equilibria_and_hanging_is_stable(builder, opts):
    model = build(builder, **opts)
    eom, n = model.eom, model.n_dof
    F = numeric(eom.forcing, model)
    p = model.parameter_values()
    inverted = np.zeros(n)
    inverted[0] = np.pi            # relative: first joint turned, absolute: every link turned
    if opts.get("angles") == "absolute":
        inverted[:] = np.pi
    for q in (np.zeros(n), inverted):
        assert_close(F(q, p=p), np.zeros(n), f"{model.name}: not at rest at q = {q}")
    K = numeric(eom.gravity.jacobian(eom.q), model, matrix=True)
    assert np.all(np.linalg.eigvalsh(K(np.zeros(n), p=p)) > 0), "hanging down must be stable"
    assert np.any(np.linalg.eigvalsh(K(inverted, p=p)) < 0), "upside down must be unstable"


def test_single_pendulum_small_oscillation_frequency():
    model = build("single_pendulum")
    eom = model.eom
    m, a, I, g = (model[k] for k in ("m", "a", "I", "g"))
    th = model.q[0]
    stiffness = eom.gravity[0].diff(th).subs(th, 0)
    omega2 = sp.simplify(stiffness / eom.mass_matrix[0, 0].subs(th, 0))
    assert sp.simplify(omega2 - m * g * a / (I + m * a**2)) == 0


# --- declared outputs ---------------------------------------------------------------------------
def test_single_pendulum_pivot_reaction_is_newtons_law():
    model = build("single_pendulum", friction=True, torque=True)
    th = model.q[0]
    m, a, g, I, b = (model[k] for k in ("m", "a", "g", "I", "b"))
    # centre of mass (a sin th, -a cos th); ground force R on the link: m r_G'' = R + m (0, -g)
    xg, yg = a * sp.sin(th), -a * sp.cos(th)
    R_x, R_y = m * xg.diff(t, 2), m * yg.diff(t, 2) + m * g
    out = model.outputs
    assert sp.expand(out["R_x"] - R_x) == 0, out["R_x"]
    assert sp.expand(out["R_y"] - R_y) == 0, out["R_y"]
    # hanging at rest: the pivot carries the weight, (0, m g) (force of the ground on the link)
    rest = {th.diff(t, 2): 0, th.diff(t): 0, th: 0}
    assert out["R_x"].subs(rest) == 0 and sp.expand(out["R_y"].subs(rest) - m * g) == 0
    # along the equations, the moment of R about the centre of mass turns the link (Euler):
    # I th'' = (r_O - r_G) x R + tau - b th'
    eom = model.eom
    tau = model.inputs[0]
    euler = (-xg) * out["R_y"] - (-yg) * out["R_x"] + tau - b * th.diff(t) - I * th.diff(t, 2)
    f_euler = numeric(euler, model)
    M_f, F_f = numeric(eom.mass_matrix, model, matrix=True), numeric(eom.forcing, model)
    v_tip = numeric(out["v_tip"], model)
    for q, qd, _, r, p, values in random_states(model, np.random.default_rng(7)):
        qdd = np.linalg.solve(M_f(q, p=p), F_f(q, qd, r=r, p=p))
        assert abs(f_euler(q, qd, qdd, r, p)) <= 1e-12 * max(1.0, abs(r[0]) + abs(qd[0]))
        assert_close(v_tip(q, qd, p=p), values["L"] * abs(qd[0]), "v_tip")


@pytest.mark.parametrize("builder, opts", FAMILY, ids=FAMILY_IDS)
def test_pivot_carries_the_whole_weight_at_rest(builder, opts):
    model = build(builder, **opts)
    n = model.n_dof
    rest = {}
    for qi in model.q:
        rest.update({qi.diff(t, 2): 0, qi.diff(t): 0, qi: 0})
    total = sum(link.mass for link in model.links)
    assert model.outputs["R_x"].subs(rest) == 0
    assert sp.expand(model.outputs["R_y"].subs(rest) - total * model.gravity) == 0
    assert len(model.links) == n


@pytest.mark.parametrize("case", [c for c in HAND_CASES if not c[2]["friction"] and not c[2]["torque"]],
                         ids=lambda c: _case_id(c))
def test_tip_point_and_speed_equal_the_geometry(case):
    builder, n, opts = case
    model = build(builder, **opts)
    x, y = hand_lagrange(n, **opts)["tip"]
    tip = model.points["tip"]
    assert trig_identity_zero(tip[0] - x) and trig_identity_zero(tip[1] - y)
    assert model.points["O"] == (0, 0)
    speed2 = numeric(x.diff(t) ** 2 + y.diff(t) ** 2, model)
    v_tip = numeric(model.outputs["v_tip"], model)
    for q, qd, _, _, p, _ in random_states(model, np.random.default_rng(3)):
        assert_close(v_tip(q, qd, p=p), np.sqrt(speed2(q, qd, p=p)), "v_tip")


def test_pivot_reaction_of_the_double_pendulum_is_newtons_law():
    model = build("double_pendulum", angles="relative")
    th1, th2 = model.q
    m1, m2, a1, a2, L1, g = (model[k] for k in ("m1", "m2", "a1", "a2", "L1", "g"))
    x1, y1 = a1 * sp.sin(th1), -a1 * sp.cos(th1)
    x2 = L1 * sp.sin(th1) + a2 * sp.sin(th1 + th2)
    y2 = -L1 * sp.cos(th1) - a2 * sp.cos(th1 + th2)
    R_x = m1 * x1.diff(t, 2) + m2 * x2.diff(t, 2)
    R_y = m1 * y1.diff(t, 2) + m2 * y2.diff(t, 2) + (m1 + m2) * g
    assert trig_identity_zero(model.outputs["R_x"] - R_x)
    assert trig_identity_zero(model.outputs["R_y"] - R_y)


# --- parameters, variants, bad input ------------------------------------------------------------
@pytest.mark.parametrize("builder, opts", FAMILY, ids=FAMILY_IDS)
def test_every_parameter_is_documented_with_a_physical_default(builder, opts):
    model = build(builder, **opts)
    eom = model.eom
    names = model.parameter_names
    assert len(set(names)) == len(names)
    for p in model.parameters:
        assert p.description and p.unit and np.isfinite(p.default) and p.default > 0, p
    # every symbol of the equations is a declared parameter, in the EOM's canonical order
    assert eom.free_symbols <= set(model.symbols.values())
    assert list(eom.parameters) == [p.symbol for p in model.parameters]
    assert list(model.parameter_values()) == [p.default for p in model.parameters]


def test_parameter_values_by_name_and_by_symbol():
    model = build("double_pendulum", angles="relative")
    p = model.parameter_values({model["m2"]: 3.0}, L1=0.7)
    assert p[model.parameter_names.index("m2")] == 3.0
    assert p[model.parameter_names.index("L1")] == 0.7
    assert p[model.parameter_names.index("m1")] == model.parameter("m1").default
    assert model["a1"] is model.symbols["a1"] and model["a1"].name == "a1"


@pytest.mark.parametrize("bad, suggestion", [("M1", "m1"), ("l2", "L2"), ("a_1", "a1")])
def test_unknown_parameter_name_says_did_you_mean(bad, suggestion):
    model = build("double_pendulum", angles="relative")
    for call in (lambda: model.parameter_values(**{bad: 1.0}), lambda: model[bad],
                 lambda: model.parameter_values({bad: 1.0})):
        with pytest.raises(UnknownParameterError) as err:
            call()
        msg = str(err.value)
        assert repr(bad) in msg and f"Did you mean {suggestion!r}" in msg, msg
        assert isinstance(err.value, KeyError)


def test_unknown_parameter_without_a_close_name_lists_the_parameters():
    model = build("single_pendulum")
    with pytest.raises(UnknownParameterError, match=r"Its parameters are: m, L, a, I, g"):
        model.parameter_values(zeta=1.0)


@pytest.mark.parametrize("value, error, text", [("heavy", TypeError, "must be a number"),
                                                 (None, TypeError, "must be a number"),
                                                 ([1.0, 2.0], TypeError, "must be a number"),
                                                 (float("nan"), ValueError, "must be finite"),
                                                 (float("inf"), ValueError, "must be finite")])
def test_non_number_parameter_value_is_refused(value, error, text):
    model = build("single_pendulum")
    with pytest.raises(error, match=text) as err:
        model.parameter_values(m=value)
    assert "'m'" in str(err.value)


@pytest.mark.parametrize("n", [0, -1, 2.5, "3", True, None])
def test_chain_needs_a_whole_number_of_links(n):
    with pytest.raises(ValueError, match="whole number of links n >= 1"):
        cl.pendulum_chain(n)


def test_chain_accepts_numpy_integers():
    assert cl.pendulum_chain(np.int64(1)).n_dof == 1


@pytest.mark.parametrize("builder", [cl.pendulum_chain, cl.double_pendulum])
def test_misspelt_angles_option_is_refused(builder):
    with pytest.raises(ValueError, match=r"angles must be one of \('relative', 'absolute'\), "
                                         r"got 'relatve'"):
        builder(angles="relatve")


def test_unknown_option_is_refused():
    with pytest.raises(TypeError):
        cl.single_pendulum(angles="absolute")
    with pytest.raises(TypeError):
        cl.double_pendulum(frcition=True)


def test_variant_and_rebuild_keep_the_family():
    model = build("double_pendulum", angles="relative")
    absolute = model.variant(angles="absolute")
    assert absolute.options == dict(angles="absolute", friction=False, torque=False)
    assert absolute.builder is cl.double_pendulum and "absolute" in absolute.name
    rebuilt = model.builder(**model.options)
    assert sp.expand(rebuilt.eom.mass_matrix - model.eom.mass_matrix) == sp.zeros(2, 2)
    chain = build("pendulum_chain", n=3)
    assert chain.variant(torque=True).inputs == tuple(dynamicsymbols("tau1:4"))
