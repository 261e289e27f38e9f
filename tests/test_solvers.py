"""Compiled fixed-step loop against the Python fixed-step methods; the solver comparison."""
import numpy as np
import pytest

import course_lib as cl
from course_lib.models.vehicle import PAPER_STEERING, vehicle
from course_lib.solvers import compare_solvers, compiled_stepper

STEER = [PAPER_STEERING["delta_fl"], PAPER_STEERING["delta_fr"]]


@pytest.fixture(scope="module")
def car():
    return vehicle()


@pytest.mark.parametrize("method", ["ode3", "ode4", "ode5"])
def test_compiled_loop_matches_python_fixed_step_over_10_s(car, method):
    dt = 1e-3 if method == "ode5" else 2e-3
    run = compiled_stepper(car, method).run(np.zeros(6), (0.0, 10.0), dt=dt, every=500,
                                            inputs=STEER)
    ref = cl.simulate(car, np.zeros(6), (0.0, 10.0), method=method, dt=dt, inputs=STEER,
                      t_eval=run.t, outputs=False)
    np.testing.assert_allclose(run.t, ref.t, rtol=0, atol=1e-12)
    scale = np.max(np.abs(ref.x), axis=0) + 1e-300
    assert np.max(np.abs(run.x - ref.x) / scale) < 1e-10
    assert run.steps == round(10.0 / dt) and np.any(run.x[-1] != 0)


def test_fixed_step_orders_show_in_the_comparison():
    pend = cl.single_pendulum()
    cmp = compare_solvers(pend, [1.0, 0.0], (0.0, 4.0), dt=1e-2,
                          methods=("ode3", "ode4", "ode5", "RK45", "LSODA"), samples=9)
    err = {r.method: r.error for r in cmp.rows}
    assert err["ode5"] < err["ode4"] < err["ode3"] < 1e-3
    assert all(not r.message for r in cmp.rows)
    table = cmp.table()
    assert table.count("\n") == 2 + len(cmp.rows) - 1 and "| ode5 | fixed, compiled |" in table
    ax = cmp.plot()
    assert len(ax.lines) == len(cmp.rows)


def test_compiled_stepper_bad_inputs(car):
    with pytest.raises(ValueError, match="fixed-step methods"):
        compiled_stepper(car, "RK45")
    step = compiled_stepper(cl.single_pendulum(), "ode4")
    with pytest.raises(ValueError, match="whole number of steps"):
        step.run([0.1, 0.0], (0.0, 1.0), dt=0.3)
    with pytest.raises(ValueError, match="x0 has 3 entries"):
        step.run([0.1, 0.0, 0.0], (0.0, 1.0), dt=0.1)
    with pytest.raises(ValueError, match="every = 3 must divide"):
        step.run([0.1, 0.0], (0.0, 1.0), dt=0.1, every=3)
    with pytest.raises(ValueError, match="component 'chi' is not a state"):
        compare_solvers(cl.single_pendulum(), [0.1, 0.0], (0.0, 1.0), component="chi")
    with pytest.raises(ValueError, match="unknown method 'ode45'"):
        compare_solvers(cl.single_pendulum(), [0.1, 0.0], (0.0, 1.0), methods=("ode45",))


# --- the compiled adaptive loop (course_lib.codegen.adaptive) against SciPy's own classes ---

def _scipy_run(car, method, t_span, t_eval=None, rtol=1e-6, atol=1e-9):
    from scipy.integrate import solve_ivp
    f = cl.codegen.numeric(car, backend="c")
    pv, r = f.params(), np.array(STEER)
    return solve_ivp(lambda t, x: f.rhs(t, x, r, pv), t_span, np.zeros(6), method=method,
                     rtol=rtol, atol=atol, t_eval=t_eval)


@pytest.mark.parametrize("method", ["RK45", "RK23"])
def test_compiled_adaptive_takes_scipys_steps(car, method):
    from course_lib.codegen.adaptive import compiled_adaptive
    T = 10.0 if method == "RK45" else 3.0
    run = compiled_adaptive(car, method).run(np.zeros(6), (0.0, T), rtol=1e-6, atol=1e-9,
                                             inputs=STEER)
    ref = _scipy_run(car, method, (0.0, T))
    # the same accepted steps (count, times to round-off) and the same evaluations; the error
    # estimate K^T E is a difference of O(|K|) terms, so its round-off (and the step's) is
    # up to 1e-6 relative on one step (measured 4e-7 RK45, 4e-6 RK23 at atol 1e-9), not 1e-16
    assert run.t.size == ref.t.size and run.nfev == ref.nfev and run.rejected > 0
    assert run.accepted == ref.t.size - 1
    np.testing.assert_array_equal(run.t[:2], ref.t[:2])     # the initial step exactly
    np.testing.assert_allclose(run.t, ref.t, rtol=0, atol=1e-7 * T)
    assert not np.array_equal(run.t, np.linspace(0.0, T, run.t.size))
    np.testing.assert_allclose(run.x, ref.y.T, rtol=0, atol=1e-6 * np.max(np.abs(ref.y)))
    # the dense-output samples at t_eval agree to round-off
    te = np.linspace(0.0, T, 41)
    run = compiled_adaptive(car, method).run(np.zeros(6), (0.0, T), rtol=1e-6, atol=1e-9,
                                             inputs=STEER, t_eval=te)
    ref = _scipy_run(car, method, (0.0, T), t_eval=te)
    np.testing.assert_array_equal(run.t, te)
    assert np.max(np.abs(run.x - ref.y.T)) < 1e-12 * np.max(np.abs(ref.y)) + 1e-15


def test_compiled_rk45_has_scipys_error_against_a_tight_reference(car):
    cmp = compare_solvers(car, np.zeros(6), (0.0, 5.0), rtol=1e-6, atol=1e-9, inputs=STEER,
                          component="phi", samples=51, methods=("RK45", "RK45 (compiled)"))
    py, c = cmp.rows
    assert c.kind == "adaptive, compiled" and not c.message and py.nfev == c.nfev
    assert 1e-9 < py.error < 1e-4
    # the compiled loop's samples equal SciPy's to round-off: 1e-12 of the largest |x| of the
    # whole state (course_lib.codegen.adaptive; tested above). Both errors are that difference
    # over the same reference's largest |phi|, so they may differ by as much, no more (not by a
    # fraction of the error itself: that asked the two runs to agree to 1e-15 of |x|)
    from course_lib.codegen.adaptive import compiled_adaptive
    whole = compiled_adaptive(car, "RK45").run(np.zeros(6), (0.0, 5.0), rtol=1e-6, atol=1e-9,
                                               inputs=STEER)
    promised = 1e-12 * np.max(np.abs(whole.x)) / np.max(np.abs(cmp.reference_x))
    assert abs(c.error - py.error) <= promised
    assert np.max(np.abs(cmp.samples["RK45 (compiled)"] - cmp.samples["RK45"])) \
        <= 1e-12 * np.max(np.abs(whole.x))
    assert "| RK45 (compiled) | adaptive, compiled | rtol = 1e-06 |" in cmp.table()


def test_compiled_adaptive_bad_inputs(car):
    from course_lib.codegen.adaptive import compiled_adaptive
    with pytest.raises(ValueError, match="compiled_adaptive runs"):
        compiled_adaptive(car, "ode5")
    st = compiled_adaptive(cl.single_pendulum(), "RK45")
    with pytest.raises(ValueError, match="rtol must be a finite number >= 100 machine"):
        st.run([0.1, 0.0], (0.0, 1.0), rtol=1e-20)
    with pytest.raises(ValueError, match="atol must be one non-negative number or 2"):
        st.run([0.1, 0.0], (0.0, 1.0), atol=[1e-9, 1e-9, 1e-9])
    with pytest.raises(ValueError, match="first_step must be positive and at most"):
        st.run([0.1, 0.0], (0.0, 1.0), first_step=2.0)
    with pytest.raises(ValueError, match="t_eval must lie within"):
        st.run([0.1, 0.0], (0.0, 1.0), t_eval=[0.5, 2.0])
    with pytest.raises(ValueError, match="not increasing"):
        st.run([0.1, 0.0], (1.0, 0.0))
    with pytest.raises(ValueError, match="inputs must be 0 constant values"):
        st.run([0.1, 0.0], (0.0, 1.0), inputs=[1.0])
    with pytest.raises(cl.SimulationError, match="more accepted steps than max_steps"):
        st.run([0.1, 0.0], (0.0, 10.0), max_steps=3)
    with pytest.raises(cl.SimulationError, match="right-hand side failed"):
        st.run([0.1, 0.0], (0.0, 1.0), p={"I": 0.0, "a": 0.0})
