"""The vehicle in a turn: Kane's equations against Newton-Euler, and the paper's must-shows.

Independent references written here: the steady-state roll gain of a sprung mass on a roll axis
(moment balance about the roll axis), the linear bicycle model's yaw-rate gain, and the vertical
momentum balance of the two masses.
"""
import numpy as np
import pytest
import sympy as sp
from scipy import optimize

import course_lib as cl
from course_lib.dae import reduce
from course_lib.models.vehicle import PAPER_STEERING, vehicle, vehicle_dae


@pytest.fixture(scope="module")
def car():
    return vehicle()


@pytest.fixture(scope="module")
def f(car):
    return cl.codegen.numeric(car)


@pytest.fixture(scope="module")
def reduction(car):
    return reduce(vehicle_dae(car))


def _lambdified(dae, exprs):
    args = list(dae.q) + dae.rates + list(dae.inputs) + list(dae.parameters)
    return sp.lambdify(args, list(exprs))


def test_newton_euler_reduction_equals_kanes_equations(car, f, reduction):
    dae = vehicle_dae(car)
    explicit = _lambdified(dae, reduction.explicit)
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = rng.uniform(-0.4, 0.4, 6)
        r = rng.uniform(-0.1, 0.1, 2)
        p = car.parameter_values(a=rng.uniform(1, 2), h_g=rng.uniform(0.2, 0.6),
                                 C_alpha_r=rng.uniform(4e4, 9e4))
        np.testing.assert_allclose(f.rhs(0.0, x, r, p)[3:], explicit(*x, *r, *p), rtol=1e-9)
    assert reduction.system1 and len(reduction.system0) == 3
    assert reduction.sizes["cse"] < reduction.sizes["unknowns"]


def _steady_state(f, p, delta):
    r = np.array([delta, delta])
    sol = optimize.fsolve(lambda w: f.rhs(0.0, np.r_[0.0, 0.0, w[0], w[1], w[2], 0.0], r, p)[3:],
                          np.zeros(3), xtol=1e-14, full_output=True)
    phi, v, yaw = sol[0]
    return phi, v, yaw


def test_steady_state_roll_gain_equals_closed_form(car, f):
    p = car.parameter_values()
    d = car.defaults()
    phi, _, yaw = _steady_state(f, p, 1e-4)
    a_y = d["U"] * yaw              # steady: v' = 0
    gain = d["m_s"] * d["h_g"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"])
    assert phi / a_y == pytest.approx(gain, rel=1e-6)


def test_yaw_rate_step_settles_to_the_bicycle_model(car):
    values = dict(a=1.2, b=1.8, C_alpha_f=5e4, C_alpha_r=7e4, U=15.0)
    p = car.parameter_values(values)
    d = {**car.defaults(), **values}
    delta = 1e-3
    res = cl.simulate(car, np.zeros(6), (0.0, 10.0), p=p, inputs=[delta, delta],
                      rtol=1e-11, atol=1e-13, t_eval=[0.0, 5.0, 10.0], outputs=False)
    L, m, U = d["a"] + d["b"], d["m_s"] + d["m_u"], d["U"]
    Cf, Cr = 2 * d["C_alpha_f"], 2 * d["C_alpha_r"]          # axle cornering stiffnesses
    K = m * (d["b"] / Cf - d["a"] / Cr) / L                   # understeer gradient, rad s^2/m
    r_bicycle = U * delta / (L + K * U**2)
    assert res.x[-1, 4] == pytest.approx(r_bicycle, rel=1e-5)
    assert res.x[-1, 4] == pytest.approx(res.x[-2, 4], rel=1e-6)      # settled


def test_wheel_loads_sum_to_the_weight(car, f):
    """The model's vertical balance (module docstring): the loads carry the weight plus the
    sprung mass's vertical inertia force, exactly; the weight alone in the steady turn."""
    p = car.parameter_values()
    d = car.defaults()
    steer = [PAPER_STEERING["delta_fl"], PAPER_STEERING["delta_fr"]]
    res = cl.simulate(car, np.zeros(6), (0.0, 5.0), p=p, inputs=steer, rtol=1e-10, atol=1e-12,
                      t_eval=np.linspace(0.0, 5.0, 201))
    total = sum(res.outputs[f"Fz_{w}"] for w in ("fl", "fr", "rl", "rr"))
    weight = (d["m_s"] + d["m_u"]) * d["g"]
    # z_G = h_u + h_r + h_g cos(phi), differentiated here by hand (phi'' from the rhs)
    phi, phid = res.q[:, 2], res.u[:, 2]
    phidd = np.array([f.rhs(t, x, np.array(steer), p)[5] for t, x in zip(res.t, res.x, strict=True)])
    zG_dd = -d["h_g"] * (np.cos(phi) * phid**2 + np.sin(phi) * phidd)
    np.testing.assert_allclose(res.outputs["a_z_G"], zG_dd, rtol=1e-9, atol=1e-12)
    # exactly, at every output time
    np.testing.assert_allclose(total, weight + d["m_s"] * res.outputs["a_z_G"], rtol=1e-12)
    # the correction is second order in the roll: small, not zero, during the transient
    share = np.abs(total / weight - 1)
    assert 1e-7 < np.max(share) < 2e-5                         # measured 7.9e-6
    assert total[-1] == pytest.approx(weight, rel=1e-9)        # steady turn: the weight
    # outer (right) wheels carry more in this left turn
    assert res.outputs["Fz_fr"][-1] > res.outputs["Fz_fl"][-1]


def test_whole_vehicle_roll_moment_about_the_road(car, f):
    """Moment about the road's centreline (B.x through the ground under O) in a steady turn:
    load transfer times half-track balances the inertia and weight of both masses."""
    p = car.parameter_values()
    d = car.defaults()
    phi, v, yaw = _steady_state(f, p, 0.02)
    x = np.array([0.0, 0.0, phi, v, yaw, 0.0])
    out = f.outputs(0.0, x, np.array([0.02, 0.02]), p)
    transfer = (out["Fz_fl"] + out["Fz_rl"] - out["Fz_fr"] - out["Fz_rr"]) * d["t_w"] / 2
    a_y = d["U"] * yaw
    hG = d["h_u"] + d["h_r"] + d["h_g"] * np.cos(phi)
    yG = -d["h_g"] * np.sin(phi)
    aGy = a_y + yaw**2 * d["h_g"] * np.sin(phi)      # centripetal part of the offset G
    # rate of the body's angular momentum in a steady yaw: omega x (I omega), the roll turning
    # the body's principal axes by phi (product of inertia (J_y - J_z) sin(phi) cos(phi))
    dH_x = -yaw**2 * (d["J_y"] - d["J_z"]) * np.sin(phi) * np.cos(phi)
    moment = (-(d["m_s"] * aGy * hG + d["m_u"] * a_y * d["h_u"]) + d["m_s"] * d["g"] * yG
              + dH_x)
    assert transfer == pytest.approx(moment, rel=1e-9)
    assert out["Fy_f"] + out["Fy_r"] == pytest.approx(
        d["m_s"] * aGy + d["m_u"] * a_y, rel=1e-9)


def test_numeric_elimination_equals_the_symbolic_one(car, reduction):
    dae = vehicle_dae(car)
    ss = dae.statespace()
    fun = _lambdified(dae, list(reduction.explicit) + list(reduction.unknowns))
    x, r = np.array([0, 0, 0.01, 0.3, 0.4, 0.1]), np.array([0.05, 0.04])
    xdot, z = ss.solve(0.0, x, r, ss.params())
    np.testing.assert_allclose(np.r_[xdot[3:], z], fun(*x, *r, *ss.params()), rtol=1e-9)


def test_load_sensitive_tyres_couple_the_loads(car):
    sensitive = vehicle_dae(vehicle(tyres="load-sensitive")).statespace()
    linear = vehicle_dae(car).statespace()
    p = sensitive.params()
    d = car.defaults()
    # straight ahead: static loads, the same vehicle
    _, z = sensitive.solve(0.0, np.zeros(6), np.zeros(2), p)
    np.testing.assert_allclose(z[5:9], (d["m_s"] + d["m_u"]) * d["g"] / 4, rtol=1e-12)
    # in a turn, the tyre forces follow the loads: F = C alpha Fz / Fz0, checked wheel by wheel
    x, r = np.array([0, 0, 0.01, 0.3, 0.4, 0.1]), np.array([0.05, 0.05])
    xdot_s, z_s = sensitive.solve(0.0, x, r, p)
    xdot_l, _ = linear.solve(0.0, x, r, p)
    assert not np.allclose(xdot_s, xdot_l, rtol=1e-4)
    # whole-vehicle lateral momentum with those tyre forces (v' + U r for O, plus the body)
    L, U, g, m = d["a"] + d["b"], d["U"], d["g"], d["m_s"] + d["m_u"]
    v, yaw = x[3], x[4]
    static = {"f": m * g * d["b"] / (2 * L), "r": m * g * d["a"] / (2 * L)}
    Fz = dict(zip(("fl", "fr", "rl", "rr"), z_s[5:9], strict=True))
    delta = {"fl": r[0], "fr": r[1], "rl": 0.0, "rr": 0.0}
    xw = {"f": d["a"], "r": -d["b"]}
    Fy = {w: d[f"C_alpha_{w[0]}"] * (delta[w] - (v + xw[w[0]] * yaw) / U) * Fz[w] / static[w[0]]
          for w in Fz}
    lateral = sum(F * np.cos(delta[w]) for w, F in Fy.items())
    phi, phid, phidd = x[2], x[5], xdot_s[5]
    aO = xdot_s[3] + U * yaw
    aG = aO - d["h_g"] * (np.cos(phi) * phidd - np.sin(phi) * phid**2) + yaw**2 * d["h_g"] * np.sin(phi)
    assert lateral == pytest.approx(d["m_u"] * aO + d["m_s"] * aG, rel=1e-9)


def test_bad_inputs_have_clear_messages():
    with pytest.raises(ValueError, match="tyres must be one of"):
        vehicle(tyres="pacejka")
    with pytest.raises(TypeError, match="needs a model built by course_lib.models.vehicle"):
        vehicle_dae(cl.single_pendulum())


def test_quantity_checks_of_stage_07(car):
    """The vehicle's ``quantity`` references against closed forms written here."""
    d = car.defaults()
    k = d["K_phi_f"] + d["K_phi_r"]
    gain = d["m_s"] * d["h_g"] / (k - d["m_s"] * d["g"] * d["h_g"])
    assert cl.check.quantity(gain, car, name="roll_gain", rtol=1e-6).status == "pass"
    wrong = cl.check.quantity(d["m_s"] * d["h_g"] / k, car, name="roll_gain")
    assert wrong.status == "fail" and "moment of the weight" in wrong.diagnosis
    wrong = cl.check.quantity(d["m_s"] * d["h_r"] / (k - d["m_s"] * d["g"] * d["h_r"]), car,
                              name="roll_gain")
    assert "roll centre h_r" in wrong.diagnosis
    values = dict(a=1.2, b=1.8, C_alpha_f=5e4, C_alpha_r=7e4, U=15.0)
    dd = {**d, **values}
    m, L, U, delta = dd["m_s"] + dd["m_u"], 3.0, 15.0, 1e-3
    K = m * (dd["b"] / (2 * dd["C_alpha_f"]) - dd["a"] / (2 * dd["C_alpha_r"])) / L
    r_bicycle = U * delta / (L + K * U**2)
    ok = cl.check.quantity(r_bicycle, car, name="steady_yaw_rate", amplitude=delta,
                           parameters=values, rtol=1e-5)
    assert ok.status == "pass"
    wrong = cl.check.quantity(U * delta / L, car, name="steady_yaw_rate", amplitude=delta,
                              parameters=values)
    assert "kinematic yaw rate" in wrong.diagnosis
    # the raw DAE's matrix: 3 kinematic rows and the 3 acceleration columns, 16 x 16
    assert cl.check.quantity(6, car, name="raw_dae_rank").status == "pass"
    assert "size of the matrix" in cl.check.quantity(16, car, name="raw_dae_rank").diagnosis
    bad = cl.check.quantity(1.0, cl.single_pendulum(), name="roll_gain")
    assert bad.status == "invalid" and "defined for the vehicle" in bad.message


def test_vehicle_mistakes_are_diagnosed_in_the_wheel_loads(car):
    """The vehicle provider's mistakes (models/mutations/vehicle.py) on the output check."""
    import sympy as sp
    from course_lib.models.mutations import catalogue, providers
    assert providers(car) == ("core", "vehicle")
    keys = {m.key for m in catalogue(car) if m.provider == "vehicle"}
    assert keys == {"roll_arm_h_r", "roll_arm_from_unsprung", "load_transfer_half_track"}
    assert not any(m.provider == "vehicle" for m in catalogue(cl.double_pendulum()))
    Fz = car.outputs["Fz_fl"]
    h_g, h_r, t_w = sp.symbols("h_g h_r t_w")
    assert cl.check.output(Fz, car, name="Fz_fl").status == "pass"
    wrong = cl.check.output(Fz.subs(h_g, h_r), car, name="Fz_fl")
    assert wrong.status == "fail" and "roll centre h_r is taken for the roll arm" in wrong.diagnosis
    wrong = cl.check.output(Fz.subs(t_w, t_w / 2), car, name="Fz_fl")
    assert wrong.status == "fail" and "half the track" in wrong.diagnosis


def test_the_drawing_is_the_front_axle_seen_from_behind(car):
    """Issue 20: the cross-section was the view from the front (the front-left contact on the
    page's right) under a title saying "from behind", and G was joined to P_fl by a link."""
    from course_lib.viz.drawing import drawing

    d = drawing(car)
    p = car.parameter_values()
    rolled = d.positions(np.array([0.0, 0.0, 0.1]), p)    # positive roll: G to the right
    assert rolled["P_fl"][0] < 0 < rolled["P_fr"][0]      # the left wheel on the page's left
    assert rolled["G"][0] > 0 and rolled["G"][1] > rolled["R"][1] > rolled["O"][1] > 0
    assert np.isclose(rolled["G"][0], car.defaults()["h_g"] * np.sin(0.1))
    links = {frozenset(s) for s in d.segments}
    assert frozenset(("G", "P_fl")) not in links
    assert links == {frozenset(s) for s in (("P_fl", "O"), ("O", "P_fr"), ("O", "R"), ("R", "G"))}
