"""The symbolic reduction and the raw-DAE route (SUNDIALS IDAS), against independent results."""
import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

import course_lib as cl
from course_lib.dae import DAEError, DAESystem, naive_explicit, reduce, solve_dae

t = sp.Symbol("t")


def _cart_pendulum():
    x, th, T = dynamicsymbols("x theta T")
    m, mp, l, g = sp.symbols("m m_p l g")
    px, py = x + l * sp.sin(th), -l * sp.cos(th)
    eqs = [m * x.diff(t, 2) - T * sp.sin(th), mp * px.diff(t, 2) + T * sp.sin(th),
           mp * py.diff(t, 2) - T * sp.cos(th) + mp * g]
    return DAESystem(sp.Matrix(eqs), sp.Matrix([x, th]), sp.Matrix([T]), parameters=(m, mp, l, g),
                     defaults=dict(m=2.0, m_p=0.5, l=0.7, g=9.81), name="cart-pendulum")


def test_reduction_of_the_cart_pendulum_matches_its_lagrange_equations():
    dae = _cart_pendulum()
    red = reduce(dae)
    x, th = dae.q
    m, mp, l, g = dae.parameters
    # Lagrange by hand: T = (m + mp) x'^2/2 + mp l x' th' cos th + mp l^2 th'^2/2
    X, TH, XD, THD = sp.symbols("x theta x_dot theta_dot")
    eom = cl.lagrange((m + mp) * XD**2 / 2 + mp * l * XD * THD * sp.cos(TH) + mp * l**2 * THD**2 / 2,
                      -mp * g * l * sp.cos(TH), ["x", "theta"])
    hand = [cl.to_plain(e) for e in eom.mass_matrix.LUsolve(eom.forcing)]
    mine = [cl.to_plain(e) for e in red.explicit]
    rng = np.random.default_rng(3)
    for _ in range(4):
        vals = dict(zip([X, TH, XD, THD], rng.uniform(-2, 2, 4), strict=True))
        vals.update({m: 2.0, mp: 0.5, l: 0.7, g: 9.81})
        np.testing.assert_allclose([float(e.subs(vals)) for e in mine],
                                   [float(e.subs(vals)) for e in hand], rtol=1e-10)
    assert set(red.sizes) >= {"equations", "explicit", "unknowns", "cse"}


def test_ida_follows_the_reduced_vehicle_over_10_s():
    from course_lib.models.vehicle import PAPER_STEERING, vehicle, vehicle_dae
    dae = vehicle_dae(vehicle())
    steer = [PAPER_STEERING["delta_fl"], PAPER_STEERING["delta_fr"]]
    ss = dae.statespace()
    # from a zero guess of the 13 algebraic variables the initial-condition solve fails
    bad = solve_dae(dae, np.zeros(6), (0.0, 10.0), inputs=steer, t_eval=[2.0, 10.0],
                    rtol=1e-9, atol=1e-11)
    assert not bad.success and "IDA_LINESEARCH_FAIL" in bad.message and bad.t.size == 0
    # consistent values (what the elimination gives at t0) let it run
    xdot0, z_0 = ss.solve(0.0, np.zeros(6), np.array(steer), ss.params())
    res = solve_dae(dae, np.zeros(6), (0.0, 10.0), inputs=steer, t_eval=[2.0, 10.0],
                    rtol=1e-9, atol=1e-11, z0=np.r_[xdot0[3:], z_0])
    ref = cl.simulate(ss, np.zeros(6), (0.0, 10.0), inputs=steer, t_eval=[2.0, 10.0],
                      rtol=1e-11, atol=1e-13)
    assert res.success
    np.testing.assert_allclose(res.x[:, :5], ref.x[:, :5],
                               rtol=1e-6)
    np.testing.assert_allclose(res.unknowns[-1], [ref.outputs[k][-1] for k in ss.unknown_names],
                               rtol=1e-6, atol=1e-6)


def test_handing_the_raw_dae_to_an_explicit_solver_is_refused_with_the_reason():
    with pytest.raises(DAEError, match="singular M .* have no derivative in any equation"):
        naive_explicit(_cart_pendulum(), [0.0, 0.3, 0.0, 0.0], (0.0, 1.0))


def test_bad_systems_have_clear_messages():
    dae = _cart_pendulum()
    with pytest.raises(DAEError, match="2 equations for 2 accelerations and 1 unknowns"):
        reduce(DAESystem(dae.equations[:2, :], dae.q, dae.unknowns))
    x, F = dynamicsymbols("x F")
    with pytest.raises(DAEError, match="not linear"):
        reduce(DAESystem(sp.Matrix([x.diff(t, 2) - F**2, F - x]), sp.Matrix([x]), sp.Matrix([F])))
    F1, F2 = dynamicsymbols("F1 F2")
    with pytest.raises(DAEError, match="fix only 1 of the 2 unknowns"):
        reduce(DAESystem(sp.Matrix([x.diff(t, 2) - F1 - F2, F1 + F2 + x, x.diff(t, 2) + x]),
                         sp.Matrix([x]), sp.Matrix([F1, F2])))
    with pytest.raises(TypeError, match="reduce needs a DAESystem"):
        reduce([x])
    with pytest.raises(ValueError, match="x0 has 3 entries"):
        solve_dae(dae, [0.0, 0.0, 0.0], (0.0, 1.0))


def test_reduced_form_simulates_and_compiles_like_any_model():
    from course_lib.solvers import compiled_stepper
    dae = _cart_pendulum()
    eom = reduce(dae).eom()
    f = cl.codegen.numeric(eom)
    p = f.params(dae.defaults)
    x0 = [0.0, 1.0, 0.0, 0.0]
    ref = cl.simulate(f, x0, (0.0, 2.0), p=p, method="ode4", dt=1e-3, t_eval=[1.0, 2.0],
                      outputs=False)
    run = compiled_stepper(eom, "ode4").run(x0, (0.0, 2.0), dt=1e-3, every=1000, p=p)
    np.testing.assert_allclose(run.x[1:], ref.x, rtol=1e-12, atol=1e-12)
    # no external horizontal force: the horizontal momentum stays zero
    m, mp, l = 2.0, 0.5, 0.7
    x, th, xd, thd = run.x[-1]
    assert abs((m + mp) * xd + mp * l * thd * np.cos(th)) < 1e-9


# --- the four-bar through the general reduction (cl.statespace) against stage 03 ---------------

def _four_bar_newton_euler(model):
    """The four-bar written body by body (Newton-Euler, by hand, not from the model's System):
    3 links x (2 force + 1 moment) equations with the 8 pin-force components as unknowns, and
    the loop closure at B as a holonomic constraint. Pins (stage 03's convention): F_O ground on
    crank, F_A crank on coupler, F_B coupler on rocker, F_O4 ground on rocker."""
    th1, th2, th3 = model.q
    sym = {p.name: p.symbol for p in model.parameters}
    L0, L1, L2, L3, g = (sym[k] for k in ("L0", "L1", "L2", "L3", "g"))
    tau = model.inputs[0]
    F = dynamicsymbols("F_O_x F_O_y F_A_x F_A_y F_B_x F_B_y F_O4_x F_O4_y")
    FO, FA, FB, FO4 = (sp.Matrix(F[i:i + 2]) for i in range(0, 8, 2))
    e = lambda th: sp.Matrix([sp.cos(th), sp.sin(th)])
    n = lambda th: sp.Matrix([-sp.sin(th), sp.cos(th)])
    cross = lambda r, f: r[0] * f[1] - r[1] * f[0]
    O, D = sp.Matrix([0, 0]), sp.Matrix([L0, 0])
    A = L1 * e(th1)
    B = A + L2 * e(th2)
    Bp = D + L3 * e(th3)
    G = [O + sym["a1"] * e(th1) + sym["h1"] * n(th1), A + sym["a2"] * e(th2) + sym["h2"] * n(th2),
         D + sym["a3"] * e(th3) + sym["h3"] * n(th3)]
    weight = lambda m: sp.Matrix([0, -m * g])
    # (forces on the link, at points) per link
    loads = [[(O, FO), (A, -FA)], [(A, FA), (B, -FB)], [(D, FO4), (Bp, FB)]]
    eqs = []
    for i, (th, Gi, ld) in enumerate(zip((th1, th2, th3), G, loads, strict=True), start=1):
        m, inertia = sym[f"m{i}"], sym[f"I{i}"]
        force = sum((f for _, f in ld), sp.zeros(2, 1)) + weight(m)
        eqs += list(m * Gi.diff(t, 2) - force)
        moment = sum(cross(P - Gi, f) for P, f in ld) + (tau if i == 1 else 0)
        eqs.append(inertia * th.diff(t, 2) - moment)
    return eqs, list(B - Bp), list(F)


def test_four_bar_through_the_general_reduction_equals_stage_03_at_random_states():
    from course_lib import four_bar_dynamics as fbd
    model = cl.four_bar()
    eqs, closure, F = _four_bar_newton_euler(model)
    params = [p.symbol for p in model.parameters]
    ss = cl.statespace(eqs, list(model.q), [q.diff(t) for q in model.q], holonomic=closure,
                       unknowns=F, inputs=list(model.inputs), parameters=params,
                       defaults={p.name: p.default for p in model.parameters},
                       stabilization=None)
    dyn = fbd.numeric(model, stabilization=None)
    rng = np.random.default_rng(14)
    for k in range(6):
        # random parameters (masses, inertias, offsets) around the defaults, a random state
        # on the open branch and a random crank torque
        pv = dyn.params() * rng.uniform(0.7, 1.3, len(params))
        pv[[p.name for p in model.parameters].index("g")] = 9.81
        branch = "open" if k % 2 else "crossed"
        x = dyn.initial_state(rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8), branch=branch, p=pv)
        r = [rng.uniform(-0.5, 0.5)]
        xdot, z = ss.solve(0.0, x, np.array(r), pv)
        # stage 03's explicit reduced form (closed-form kinematics, M_r = N^T M N)
        red = fbd.reduced_rhs(model, branch=branch, p=pv)(0.0, x[[0, 3]], r)
        np.testing.assert_allclose(xdot[3], red[1], rtol=1e-9, atol=1e-9)
        # stage 03's state space: all three accelerations, and the pin forces as outputs
        qdd, _ = dyn.accelerations(0.0, x, r, pv)
        np.testing.assert_allclose(xdot[3:], qdd, rtol=1e-9, atol=1e-9 * np.max(np.abs(qdd)))
        out = dyn.outputs(0.0, x, r, pv)
        mine = dict(zip((str(cl.to_plain(f)) for f in F), z, strict=True))
        scale = max(abs(v) for v in mine.values())
        for name, value in mine.items():
            assert abs(value - out[name]) < 1e-9 * scale, (name, value, out[name])
