"""simulate(): exact solutions for every method, convergence orders, physics of the models,
clear errors for bad input and for failures during the integration."""
import importlib
import math

import numpy as np
import pytest
from scipy import integrate

import course_lib as cl
from course_lib import codegen
from course_lib.simulate import (COLLAPSE, METHODS, NONFINITE, SINGULAR, FixedStepMethod,
                                 SimulationError, SimulationResult, simulate)

# the module itself (cl.simulate will be the function of the same name)
simulate_module = importlib.import_module("course_lib.simulate")

ADAPTIVE = [m for m, v in METHODS.items() if not isinstance(v, FixedStepMethod)]
FIXED = [m for m, v in METHODS.items() if isinstance(v, FixedStepMethod)]
ORDER = {"ode3": 3, "ode4": 4, "ode5": 5}


def _options(method, dt=1e-3):
    """Accurate settings for any method: tight tolerances, or a small fixed step."""
    if method in FIXED:
        return dict(dt=dt)
    return dict(rtol=1e-10, atol=1e-12)


# --- exact solutions ------------------------------------------------------------------------------
def harmonic(t, x):
    return np.array([x[1], -x[0]])


def decay(t, x):
    return -0.7 * x


EXACT = {
    # name: (rhs, x0, exact x(t))
    "harmonic": (harmonic, [1.0, 0.0], lambda t: np.column_stack([np.cos(t), -np.sin(t)])),
    "decay": (decay, [2.0, -1.0], lambda t: np.outer(np.exp(-0.7 * t), [2.0, -1.0])),
}


def test_method_table_holds_every_solve_ivp_method_and_simulinks_fixed_steps():
    assert set(ADAPTIVE) == {"RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA"}
    assert FIXED == ["ode3", "ode4", "ode5"]
    for name in ADAPTIVE:
        assert issubclass(METHODS[name], integrate.OdeSolver)


@pytest.mark.parametrize("problem", sorted(EXACT))
@pytest.mark.parametrize("method", list(METHODS))
def test_exact_solution_is_reproduced(method, problem):
    rhs, x0, exact = EXACT[problem]
    t_eval = np.linspace(0.0, 3.0, 31)
    res = simulate(rhs, x0, (0.0, 3.0), method=method, t_eval=t_eval, **_options(method))
    assert isinstance(res, SimulationResult)
    assert res.method == method and res.success
    np.testing.assert_array_equal(res.t, t_eval)            # samples exactly where asked
    assert res.x.shape == (31, 2)
    np.testing.assert_allclose(res.x, exact(t_eval), rtol=0, atol=2e-7)
    assert res.nfev > 0 and res.cpu_time >= 0
    assert res.q is None and res.energy is None and res.outputs == {}


@pytest.mark.parametrize("method", FIXED)
def test_fixed_step_convergence_order(method):
    """Halving dt divides the global error by 2**order (ode3: 8, ode4: 16, ode5: 32)."""
    errors = []
    for dt in (0.1, 0.05, 0.025):
        res = simulate(harmonic, [1.0, 0.0], (0.0, 4.0), method=method, dt=dt)
        errors.append(np.abs(res.x[-1] - [math.cos(4.0), -math.sin(4.0)]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, ORDER[method], atol=0.15)


def test_a_custom_tableau_is_a_method_too():
    heun = FixedStepMethod.from_rows("heun", 2, [0, 1], [[], [1]], [1 / 2, 1 / 2])
    errors = [abs(simulate(decay, [1.0, 1.0], (0.0, 2.0), method=heun, dt=dt).x[-1, 0]
                  - math.exp(-1.4)) for dt in (0.1, 0.05)]
    assert math.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.1)
    with pytest.raises(ValueError, match="below the diagonal"):
        FixedStepMethod.from_rows("implicit", 1, [1], [[1]], [1])


@pytest.mark.parametrize("method", ["ode3", "ode5"])
def test_fixed_step_tableaux_are_scipys_bogacki_shampine_and_dormand_prince(method):
    """Our tableaux carry the same coefficients as SciPy's RK23 and RK45 (higher-order weights)."""
    ours, theirs = METHODS[method], {"ode3": integrate.RK23, "ode5": integrate.RK45}[method]
    s, k = len(ours.c), theirs.A.shape[1]
    np.testing.assert_allclose(ours.c, theirs.C, rtol=1e-15)
    np.testing.assert_allclose(ours.A[:, :k], theirs.A[:s], rtol=1e-15)
    assert not np.any(ours.A[:, k:]) and not np.any(np.triu(ours.A))
    np.testing.assert_allclose(ours.b, theirs.B, rtol=1e-15)


@pytest.mark.parametrize("method", FIXED)
def test_fixed_step_lands_on_t_eval_and_end(method):
    res = simulate(decay, [1.0, 1.0], (0.0, 1.0), method=method, dt=0.3)
    np.testing.assert_allclose(res.t, [0.0, 0.3, 0.6, 0.9, 1.0], rtol=0, atol=1e-15)
    assert res.t[-1] == 1.0                                          # last step shortened
    assert res.nfev == len(METHODS[method].c) * 4
    t_eval = [0.25, 0.5, 0.95]
    res = simulate(decay, [1.0, 1.0], (0.0, 1.0), method=method, dt=0.01, t_eval=t_eval)
    np.testing.assert_array_equal(res.t, t_eval)
    np.testing.assert_allclose(res.x[:, 0], np.exp(-0.7 * np.array(t_eval)), rtol=1e-6)


def test_solver_class_is_accepted_like_solve_ivp_does():
    res = simulate(harmonic, [1.0, 0.0], (0.0, 2.0), method=integrate.DOP853, rtol=1e-10,
                   atol=1e-12)
    assert res.method == "DOP853"
    np.testing.assert_allclose(res.x[-1], [math.cos(2.0), -math.sin(2.0)], atol=1e-8)


@pytest.mark.parametrize("method", ["RK45", "RK23", "DOP853"])
def test_trial_steps_into_a_math_domain_error_are_retried(method):
    """x' = -x with a sqrt that fails for x < 0: big trial steps overshoot below zero and must be
    rejected and retried (as NumPy's NaN would be), not reported as a failure."""
    overshoots = []

    def rhs(t, x):
        if x[0] < 0:
            overshoots.append(t)
        return np.array([-x[0] * math.sqrt(x[0]) / math.sqrt(x[0])])   # ValueError for x < 0

    res = simulate(rhs, [1.0], (0.0, 60.0), method=method, rtol=1e-6, atol=1e-8)
    assert overshoots, "the test needs trial steps that overshoot"
    assert res.t[-1] == 60.0 and 0.0 <= res.x[-1, 0] < 1e-8


def test_endless_numerical_trouble_is_cut_short(monkeypatch):
    """A solver that keeps retrying on NaN (LSODA can, at one time, forever) is stopped."""
    monkeypatch.setattr(simulate_module, "_MAX_TROUBLES", 3)
    with pytest.raises(SimulationError) as info:
        simulate(lambda t, x: -x * math.sqrt(x[0]) / math.sqrt(x[0]), [1.0], (0.0, 60.0),
                 rtol=1e-6, atol=1e-8)
    assert info.value.cause == NONFINITE and "math domain error" in str(info.value)
    assert info.value.state[0] < 0


# --- models -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def double():
    return cl.double_pendulum()


@pytest.fixture(scope="module")
def single():
    return cl.single_pendulum()


def test_double_pendulum_energy_is_conserved(double):
    res = simulate(double, [1.0, 0.5, 0.0, 0.0], (0.0, 10.0), method="DOP853", rtol=1e-12,
                   atol=1e-12)
    assert res.t[-1] == 10.0
    assert res.q.shape == res.u.shape == (res.t.size, 2)
    assert res.state_names == ("theta1", "theta2", "theta1_dot", "theta2_dot")
    np.testing.assert_allclose(res.energy, res.kinetic + res.potential, rtol=1e-15)
    assert np.ptp(res.kinetic) > 0.1 * abs(res.energy[0])      # the energy really is exchanged
    drift = np.max(np.abs(res.energy - res.energy[0])) / abs(res.energy[0])
    assert drift < 1e-8


@pytest.mark.parametrize("overrides", [{}, {"g": 1.62, "m": 2.0, "I": 0.02}])
def test_small_angle_period_of_the_compound_pendulum(single, overrides):
    values = {**single.defaults(), **overrides}
    m, a, I, g = (values[k] for k in ("m", "a", "I", "g"))
    period = 2 * math.pi * math.sqrt((I + m * a**2) / (m * g * a))
    t_eval = np.linspace(0.0, 10 * period, 20001)
    res = simulate(single, [1e-4, 0.0], (0.0, t_eval[-1]), p=overrides, t_eval=t_eval,
                   method="DOP853", rtol=1e-12, atol=1e-16)
    q, t = res.q[:, 0], res.t
    k = np.flatnonzero((q[:-1] > 0) & (q[1:] <= 0))               # downward zero crossings
    crossings = t[k] - q[k] * (t[k + 1] - t[k]) / (q[k + 1] - q[k])
    assert crossings.size == 10
    assert np.mean(np.diff(crossings)) == pytest.approx(period, rel=1e-6)


def test_friction_makes_the_energy_decrease_monotonically():
    model = cl.single_pendulum(friction=True)
    res = simulate(model, [1.2, 0.0], (0.0, 20.0), t_eval=np.linspace(0, 20, 2001), rtol=1e-11,
                   atol=1e-12, p={"b": 0.01})
    E = res.energy
    assert np.all(np.diff(E) <= 1e-10 * abs(E[0]))
    assert E[-1] - E[0] < -0.5 * (E[0] - res.potential.min())     # most of the swing is gone


def test_outputs_are_sampled_and_physical(single):
    res = simulate(single, [0.0, 0.0], (0.0, 1.0), t_eval=[0.0, 0.5, 1.0])   # hanging at rest
    assert sorted(res.outputs) == ["R_x", "R_y", "v_tip"]
    d = single.defaults()
    np.testing.assert_allclose(res.outputs["R_y"], d["m"] * d["g"], rtol=1e-12)
    np.testing.assert_allclose(res.outputs["R_x"], 0.0, atol=1e-12)
    assert simulate(single, [0.0, 0.0], (0.0, 1.0), outputs=False).outputs == {}


def test_constant_and_callable_inputs_hold_the_equilibrium():
    model = cl.single_pendulum(torque=True)
    d = model.defaults()
    tau = 0.3
    theta = math.asin(tau / (d["m"] * d["g"] * d["a"]))          # tau = m g a sin(theta)
    t_eval = np.linspace(0, 2, 41)
    for inputs in ([tau], lambda t, x: [tau]):
        res = simulate(model, [theta, 0.0], (0.0, 2.0), inputs=inputs, t_eval=t_eval)
        np.testing.assert_allclose(res.q[:, 0], theta, atol=1e-9)
        np.testing.assert_array_equal(res.r, np.full((41, 1), tau))
    free = simulate(model, [theta, 0.0], (0.0, 2.0), t_eval=t_eval)      # no torque: it swings
    assert np.min(free.q[:, 0]) < -0.9 * theta


def test_numeric_model_and_parameter_vector_give_the_same_result(double):
    x0, span = [0.3, -0.2, 0.0, 1.0], (0.0, 1.0)
    p = double.parameter_values(m2=0.8)
    a = simulate(double, x0, span, p={"m2": 0.8}, t_eval=[1.0])
    b = simulate(codegen.numeric(double), x0, span, p=p, t_eval=[1.0])
    np.testing.assert_allclose(b.x, a.x, rtol=1e-14)
    np.testing.assert_array_equal(a.p, p)
    c = simulate(double, x0, span, t_eval=[1.0])
    assert np.max(np.abs(c.x - a.x)) > 1e-3                        # the parameter did matter


# --- bad input: each message says what is wrong and what to do ------------------------------------
BAD = {
    "x0 length": (dict(x0=[0.1, 0.2]), ValueError,
                  r"2n = 4 values in the order \[q\.\.\., u\.\.\.\] = "
                  r"\[theta1, theta2, theta1_dot, theta2_dot\]"),
    "x0 nan": (dict(x0=[0.1, np.nan, 0, 0]), ValueError, "x0 must be finite, but theta2 = nan"),
    "x0 inf": (dict(x0=[0.1, 0, np.inf, 0]), ValueError, "theta1_dot = inf"),
    "method": (dict(method="RK99"), ValueError,
               "unknown method 'RK99'.*Valid methods: RK45, RK23, DOP853, Radau, BDF, LSODA, "
               "ode3, ode4, ode5"),
    "method case": (dict(method="rk45"), ValueError, "Did you mean 'RK45'"),
    "method matlab": (dict(method="ode45"), ValueError, "closest to method='RK45'"),
    "method type": (dict(method=42), TypeError, "method must be a name"),
    "fixed without dt": (dict(method="ode4"), ValueError, "ode4 needs a step: pass dt="),
    "dt zero": (dict(method="ode4", dt=0.0), ValueError, "positive finite step"),
    "dt nan": (dict(method="ode5", dt=np.nan), ValueError, "positive finite step"),
    "dt too long": (dict(method="ode3", dt=5.0), ValueError, "longer than the interval"),
    "dt too small": (dict(method="ode3", dt=1e-9), ValueError, "choose a larger dt"),
    "dt adaptive": (dict(dt=0.01), ValueError, "RK45 chooses its own steps"),
    "span": (dict(t_span=(1.0, 0.0)), ValueError, r"t_span = \(1, 0\) is not increasing"),
    "span shape": (dict(t_span=(0.0,)), ValueError, r"pair \(t0, t_end\)"),
    "t_eval outside": (dict(t_eval=[0.5, 2.0]), ValueError, "t_eval must lie within t_span"),
    "t_eval order": (dict(t_eval=[0.5, 0.2]), ValueError, "strictly increasing"),
    "param name": (dict(p={"M1": 1.0}), KeyError, "(?i)did you mean 'm1'"),
    "param vector": (dict(p=[1.0, 2.0]), ValueError, "p has 2 values but .* has 9 parameters"),
    "inputs": (dict(inputs=[1.0]), ValueError, "has no inputs"),
    "option": (dict(step_size=0.1), TypeError, "step_size"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_refused_with_a_clear_message(double, case):
    changes, exc, match = BAD[case]
    kwargs = dict(x0=[0.1, 0.2, 0.0, 0.0], t_span=(0.0, 1.0))
    kwargs.update(changes)
    with pytest.raises(exc, match=match):
        simulate(double, **kwargs)


def test_bad_system_and_bad_rhs_are_refused():
    with pytest.raises(TypeError, match="Model, a NumericModel .* or a function rhs"):
        simulate("double pendulum", [0.0], (0.0, 1.0))
    with pytest.raises(TypeError, match="p and inputs are for models"):
        simulate(decay, [1.0], (0.0, 1.0), p=[1.0])
    with pytest.raises(ValueError, match=r"returned shape \(3,\) for a state of length 2"):
        simulate(lambda t, x: np.zeros(3), [1.0, 2.0], (0.0, 1.0))
    with pytest.raises(ValueError, match=r"x0 must be finite, but x0\[1\] = nan"):
        simulate(decay, [1.0, np.nan], (0.0, 1.0))


def test_a_bug_in_the_rhs_is_not_disguised_as_a_simulation_error():
    def rhs(t, x):
        if t > 0.5:
            raise ValueError("a bug in my model")
        return -x
    with pytest.raises(ValueError, match="a bug in my model"):
        simulate(rhs, [1.0], (0.0, 1.0))


# --- failures during the integration -------------------------------------------------------------
def infinite_after_half(t, x):
    return np.full_like(x, np.inf) if t >= 0.5 else -x


@pytest.mark.parametrize("method", list(METHODS))
def test_non_finite_derivative_stops_with_its_time(method):
    kwargs = dict(dt=0.01) if method in FIXED else {}
    with pytest.raises(SimulationError) as info:
        simulate(infinite_after_half, [1.0], (0.0, 1.0), method=method, **kwargs)
    err = info.value
    assert isinstance(err, RuntimeError)
    assert err.cause == NONFINITE
    # BDF and LSODA stop at their first trial step beyond 0.5 (SciPy's BDF gives up on a NaN
    # Jacobian, LSODA on its own); the others pin the time down
    assert 0.5 <= err.time < (0.56 if method in ("BDF", "LSODA") else 0.5 + 1e-9)
    assert f"t = {err.time:.10g} s" in str(err) and "non-finite state" in str(err)
    assert err.state is not None and np.all(np.isfinite(err.state))


@pytest.mark.parametrize("method", list(METHODS))
def test_finite_time_blow_up_stops_at_the_blow_up(method):
    """x' = x^2, x(0) = 1: x = 1/(1 - t) blows up at t = 1."""
    kwargs = dict(dt=0.01) if method in FIXED else {}
    with pytest.raises(SimulationError) as info:
        simulate(lambda t, x: x**2, [1.0], (0.0, 2.0), method=method, **kwargs)
    err = info.value
    if method in FIXED:               # no error control: the steps go past t = 1, then overflow
        assert err.cause == NONFINITE and 1.0 < err.time < 1.05
    elif method == "LSODA":           # LSODA retries forever on the overflow; stopped, not hung
        assert err.cause == NONFINITE and err.time == pytest.approx(1.0, abs=1e-3)
    else:
        assert err.cause == COLLAPSE and err.time == pytest.approx(1.0, abs=1e-3)
        assert "step size collapsed" in str(err) and "blows up in finite time" in str(err)


def test_collapse_time_is_found_with_t_eval_too():
    """The last sample reached (0.8) is not where the solver stalled (1.0)."""
    with pytest.raises(SimulationError) as info:
        simulate(lambda t, x: x**2, [1.0], (0.0, 2.0), t_eval=np.linspace(0, 2, 6))
    assert info.value.cause == COLLAPSE and info.value.time == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("method", ["RK45", "BDF", "LSODA", "ode4"])
def test_singular_mass_matrix_of_a_massless_pendulum(single, method):
    kwargs = dict(dt=0.01) if method in FIXED else {}
    with pytest.raises(SimulationError, match=r"stopped at t = 0 s: singular mass matrix") as info:
        simulate(single, [0.1, 0.0], (0.0, 1.0), p={"I": 0.0, "a": 0.0}, method=method, **kwargs)
    assert info.value.cause == SINGULAR and info.value.time == 0.0
    assert "theta = 0.1, theta_dot = 0" in str(info.value)


class ShrinkingMass:
    """A NumericModel-like stub: q' = u, M(q) u' = 0 with M = 1 - q, singular once q reaches 1."""

    n = nq = 1
    parameter_names, input_names, output_names = [], [], []

    def params(self, values=None, /, **kw):
        return np.zeros(0)

    def mass_matrix(self, x, p):
        return np.array([[1.0 - x[0]]])

    def rhs(self, t, x, r, p):
        if not 1.0 - x[0] > 0:
            raise np.linalg.LinAlgError("M is not positive definite")
        return np.array([x[1], 0.0])

    def energy(self, x, p):
        return 0.5 * (1.0 - x[0]) * x[1] ** 2, 0.0

    def outputs(self, t, x, r, p):
        return {}


@pytest.mark.parametrize("method", ["RK45", "DOP853", "ode5"])
def test_mass_matrix_turning_singular_during_the_motion(method):
    kwargs = dict(dt=0.01) if method in FIXED else {}
    with pytest.raises(SimulationError, match="singular mass matrix") as info:
        simulate(ShrinkingMass(), [0.0, 1.0], (0.0, 2.0), method=method, **kwargs)
    assert info.value.cause == SINGULAR
    assert info.value.time == pytest.approx(1.0, abs=0.01)       # q = t reaches 1 at t = 1


def test_result_repr_and_stub_energy():
    res = simulate(ShrinkingMass(), [0.0, 1.0], (0.0, 0.5), method="ode4", dt=0.1)
    np.testing.assert_allclose(res.q[:, 0], res.t, atol=1e-14)
    np.testing.assert_allclose(res.kinetic, 0.5 * (1.0 - res.t), atol=1e-14)
    assert res.state_names == ("q1", "u1")
    assert repr(res).startswith("<SimulationResult ode4: 6 samples on [0, 0.5] s")


def test_a_stub_whose_rhs_returns_lists_still_works():
    class ListStub(ShrinkingMass):
        def rhs(self, t, x, r, p):
            return [x[1], 0.0]
    res = simulate(ListStub(), [0.0, 0.5], (0.0, 1.0), t_eval=[1.0])
    np.testing.assert_allclose(res.x, [[0.5, 0.5]], rtol=1e-12)


# --- events and the solver's verdict --------------------------------------------------------------
def _crossing(level, *, terminal=False, direction=0):
    def event(t, x):
        return x[0] - level
    event.terminal, event.direction = terminal, direction
    return event


@pytest.mark.parametrize("method", ADAPTIVE + FIXED)
def test_events_are_located_at_the_exact_crossing(method):
    """x = 2 exp(-0.7 t) crosses 1 at t = ln 2 / 0.7; a terminal event stops the run there."""
    t_cross = math.log(2.0) / 0.7
    opts = _options(method, dt=1e-3)
    res = simulate(decay, [2.0, -1.0], (0.0, 3.0), method=method, events=_crossing(1.0), **opts)
    assert res.status == 0 and res.success and res.t[-1] == 3.0
    assert len(res.t_events) == 1 and res.t_events[0].shape == (1,)
    # fixed steps interpolate linearly: an error of order dt^2 within the step
    tol = 1e-6 if method in FIXED else 1e-8
    assert res.t_events[0][0] == pytest.approx(t_cross, abs=tol)
    np.testing.assert_allclose(res.x_events[0][0], [1.0, -0.5], atol=tol)
    stop = simulate(decay, [2.0, -1.0], (0.0, 3.0), method=method,
                    events=[_crossing(1.0, terminal=True), _crossing(5.0)], **opts)
    assert stop.status == 1 and stop.success
    assert stop.t[-1] == pytest.approx(t_cross, abs=1.5e-3) and stop.t[-1] < 3.0
    assert stop.t_events[1].size == 0 and "event" in stop.message.lower()


def test_event_direction_is_respected():
    res = simulate(harmonic, [1.0, 0.0], (0.0, 4 * math.pi), events=[
        _crossing(0.0, direction=-1), _crossing(0.0, direction=1), _crossing(0.0)])
    down, up, both = (te.size for te in res.t_events)
    assert (down, up, both) == (2, 2, 4)
    np.testing.assert_allclose(res.t_events[0], [math.pi / 2, 5 * math.pi / 2], atol=1e-7)


def test_success_is_the_solvers_verdict():
    res = simulate(decay, [1.0, 1.0], (0.0, 1.0))
    sol = integrate.solve_ivp(decay, (0.0, 1.0), [1.0, 1.0], rtol=1e-8, atol=1e-10)
    assert res.success is bool(sol.success) and res.status == sol.status == 0
    assert res.message == sol.message and res.t_events is None


def test_bad_events_are_refused():
    with pytest.raises(TypeError, match="events must be a function event"):
        simulate(decay, [1.0, 1.0], (0.0, 1.0), events=[_crossing(0.5), 3])


def test_projection_is_applied_between_steps_of_a_constrained_statespace():
    """A bead on the circle x^2 + y^2 = 1 (a pendulum in Cartesian coordinates): projected after
    every fixed step and every segment, the state never leaves the circle."""
    import sympy as sp
    x, y, xd, yd, m, g = sp.symbols("x y x_dot y_dot m g")
    bead = cl.lagrange(m * (xd**2 + yd**2) / 2, m * g * y, ["x", "y"],
                       constraints=[(x**2 + y**2 - 1) / 2])
    ss = cl.statespace(bead, defaults={"m": 1.0, "g": 9.81}, stabilization="projection",
                       projection_interval=0.05)
    x0 = [np.sin(1.0), -np.cos(1.0), 0.0, 0.0]
    for method, opts in (("RK45", dict(rtol=1e-4, atol=1e-6)), ("ode4", dict(dt=0.02))):
        res = simulate(ss, x0, (0.0, 5.0), method=method, **opts)
        radius = np.hypot(res.q[:, 0], res.q[:, 1])
        np.testing.assert_allclose(radius, 1.0, atol=1e-12)
        np.testing.assert_allclose(res.outputs["phi1_dot"], 0.0, atol=1e-12)
        loose = simulate(ss.stabilized(None), x0, (0.0, 5.0), method=method, **opts)
        assert np.abs(np.hypot(loose.q[:, 0], loose.q[:, 1]) - 1.0).max() > 1e-6


# --- the compiled loop (codegen.adaptive) as simulate's engine for compiled models -----------------
def _pair(system, x0, t_span, **options):
    """The same run by the compiled loop and by solve_ivp."""
    fast = simulate(system, x0, t_span, **options)
    slow = simulate(system, x0, t_span, compiled=False, **options)
    return fast, slow


def test_compiled_chain_run_is_scipys_run_and_conserves_energy():
    """The undamped 4-link chain (C rhs): solve_ivp's RK45 (its samples to 1e-9, its number
    of steps), and T + V constant to the tolerance over 10 s (an independent check: physics).
    (The steps themselves agree to round-off only where the error estimate is well above it:
    at atol 1e-12 the first steps of a chain starting at rest are set by round-off, and the
    loop sums in another order than NumPy.)"""
    chain = cl.pendulum_chain(4)
    x0 = [0.9, -0.4, 0.3, 0.2, 0.0, 0.0, 0.0, 0.0]
    fast, slow = _pair(chain, x0, (0.0, 10.0), rtol=1e-10, atol=1e-12)
    assert fast.engine == "compiled" and fast.engine_note == "" and slow.engine == "solve_ivp"
    assert fast.t.size > 1024                                # the rows grew (from 1024)
    assert abs(fast.t.size - slow.t.size) <= 0.02 * slow.t.size
    assert abs(fast.nfev - slow.nfev) <= 0.02 * slow.nfev
    assert fast.message == slow.message and fast.success and fast.status == 0
    assert fast.t[0] == 0.0 and fast.t[-1] == 10.0 and np.all(np.diff(fast.t) > 0)
    E = fast.energy
    assert np.ptp(E) < 1e-7 * np.max(np.abs(fast.kinetic))
    te = np.linspace(0.0, 10.0, 201)
    a, b = _pair(chain, x0, (0.0, 10.0), t_eval=te, rtol=1e-8, atol=1e-10)
    assert a.engine == "compiled" and np.array_equal(a.t, te)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    assert set(a.outputs) == set(b.outputs) and a.outputs


def test_compiled_run_with_constant_inputs_and_parameters():
    chain = cl.pendulum_chain(3, torque=True)
    x0 = np.zeros(6)
    opts = dict(inputs=[0.02, 0.0, -0.01], p={"m1": 0.3}, t_eval=np.linspace(0, 2, 21))
    fast, slow = _pair(chain, x0, (0.0, 2.0), **opts)
    assert fast.engine == "compiled"
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(fast.r, slow.r)
    assert np.abs(fast.x[-1]).max() > 1e-3          # the torques moved it


def test_compiled_furuta_numeric_is_run_by_the_loop():
    """A model below COMPILED_MIN_N runs compiled when its NumericModel is built with C."""
    model = cl.furuta_pendulum()
    f = codegen.numeric(model, backend="c")
    x0 = [0.0, 0.3, 0.0, 0.0]
    te = np.linspace(0.0, 3.0, 31)
    fast = simulate(f, x0, (0.0, 3.0), t_eval=te)
    slow = simulate(codegen.numeric(model, backend="python"), x0, (0.0, 3.0), t_eval=te)
    assert fast.engine == "compiled" and slow.engine == "solve_ivp" and slow.engine_note == ""
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-9)


def test_compiled_four_bar_through_its_statespace():
    """The four-bar's saddle-point solve in C: Baumgarte in one loop, projection in segments."""
    from course_lib import four_bar_dynamics
    model = cl.four_bar()
    dyn = four_bar_dynamics.numeric(model)
    x0 = dyn.initial_state(0.5, 0.0, branch="open")
    ss = cl.statespace(model)
    assert ss.backend == "c" and "course_solve" in ss.c_source
    te = np.linspace(0.0, 2.0, 41)
    fast, slow = _pair(ss, x0, (0.0, 2.0), t_eval=te)
    assert fast.engine == "compiled" and fast.nfev == slow.nfev
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.outputs["phi1"], 0.0, atol=1e-6)
    proj = ss.stabilized("projection")
    fast, slow = _pair(proj, x0, (0.0, 1.0), t_eval=te[:21])
    assert fast.engine == "compiled"
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.outputs["phi1"], 0.0, atol=1e-10)


def test_what_the_compiled_loop_does_not_run_is_said():
    chain = cl.pendulum_chain(3, torque=True)
    x0 = np.zeros(6)
    cases = {
        "events": (dict(events=lambda t, x: x[0] - 1.0), "events are located by solve_ivp"),
        "inputs r(t, x)": (dict(inputs=lambda t, x: [0.0, 0.0, 0.0]), "inputs is a function"),
        "DOP853": (dict(method="DOP853"), "runs RK45 and RK23"),
    }
    for what, (opts, words) in cases.items():
        res = simulate(chain, x0, (0.0, 0.5), **opts)
        assert res.engine == "solve_ivp" and words in res.engine_note, what
        with pytest.raises(ValueError, match=f"compiled=True, but the compiled loop cannot run.*{words}"):
            simulate(chain, x0, (0.0, 0.5), compiled=True, **opts)
    assert simulate(chain, x0, (0.0, 0.5), method="RK23").engine == "compiled"
    fixed = simulate(chain, x0, (0.0, 0.1), method="ode4", dt=0.01)
    assert fixed.engine == "fixed-step" and fixed.engine_note == ""
    small = simulate(cl.double_pendulum(), [0.1, 0, 0, 0], (0.0, 0.5))   # Python rhs: no note
    assert small.engine == "solve_ivp" and small.engine_note == ""
    with pytest.raises(ValueError, match="not compiled C"):
        simulate(cl.double_pendulum(), [0.1, 0, 0, 0], (0.0, 0.5), compiled=True)
    with pytest.raises(TypeError, match="compiled must be None, True or False"):
        simulate(chain, x0, (0.0, 0.5), compiled="yes")


def test_a_run_the_compiled_loop_refuses_is_run_by_solve_ivp():
    """rtol below 100 machine epsilons: the loop refuses it, solve_ivp runs (and warns, as
    SciPy does: it raises rtol to that floor); the note says what happened."""
    chain = cl.pendulum_chain(3)
    with pytest.warns(UserWarning, match="rtol"):
        res = simulate(chain, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0], (0.0, 0.05), rtol=1e-15)
    assert res.engine == "solve_ivp" and res.success
    assert "the compiled loop stopped (rtol must be" in res.engine_note
    assert "solve_ivp ran it again" in res.engine_note
