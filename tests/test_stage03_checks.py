"""The stage 03 checks of a closed loop (course_lib/check/closed_loop.py) and the closed-loop
provider's diagnoses (course_lib/models/mutations/closed_loop.py).

The references are checked against independent computations: the loop closes at every sample
point (the model's own phi), the reduced inertia is s^T M s with s from the velocity analysis,
the torque is the one the saddle-point inverse dynamics of four_bar_dynamics gives, the
multipliers at the sample points are the model's lambda outputs (adjugate formula) and solve
J^T lambda = M q'' - forcing.
"""
import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib import check
from course_lib import four_bar_dynamics as fbd
from course_lib.check.closed_loop import closed_reference
from course_lib.kinematics import four_bar as kin

S = sp.Symbol
L0, L1, L2, L3 = sp.symbols("L0:4")
th1, th2, th3 = sp.symbols("theta1:4")
l1, l2 = sp.symbols("lambda1 lambda2")
PHI = [L1 * sp.cos(th1) + L2 * sp.cos(th2) - L3 * sp.cos(th3) - L0,
       L1 * sp.sin(th1) + L2 * sp.sin(th2) - L3 * sp.sin(th3)]


@pytest.fixture(scope="module")
def model():
    return cl.four_bar()


def _hand_mass_matrix():
    """The open tree's M by hand: T of crank and rocker about their pivots, the coupler's
    centre-of-mass velocity v_A + w2 x r_AG2 (absolute angles)."""
    m1, m2, m3, a1, a2, a3, h1, h2, h3, I1, I2, I3 = sp.symbols(
        "m1 m2 m3 a1 a2 a3 h1 h2 h3 I1 I2 I3")
    d1, d2, d3 = sp.symbols("theta1_dot theta2_dot theta3_dot")
    vA = sp.Matrix([-L1 * sp.sin(th1), L1 * sp.cos(th1)]) * d1
    rG = sp.Matrix([a2 * sp.cos(th2) - h2 * sp.sin(th2), a2 * sp.sin(th2) + h2 * sp.cos(th2)])
    vG2 = vA + d2 * sp.Matrix([-rG[1], rG[0]])
    T = ((I1 + m1 * (a1**2 + h1**2)) * d1**2 + m2 * vG2.dot(vG2) + I2 * d2**2
         + (I3 + m3 * (a3**2 + h3**2)) * d3**2) / 2
    rates = [d1, d2, d3]
    return sp.Matrix(3, 3, lambda i, j: sp.expand(T.diff(rates[i], rates[j])))


# --- the sample points --------------------------------------------------------------------------
@pytest.mark.parametrize("form", ["reduced", "augmented", "motion"])
def test_every_sample_point_closes_the_loop_on_both_branches(model, form):
    ref = closed_reference(model, form)
    env = ref.env
    assert np.abs(ref.constraint_values(env)).max() < 1e-12
    branch = np.sign(np.sin(env["theta3"] - env["theta2"]))
    assert set(branch) == {1.0, -1.0}
    if form != "reduced":   # the dependent rates satisfy J q' = 0
        J = np.stack([kin.constraint_jacobian(kin.FourBarGeometry(*(env[f"L{i}"][k]
                                                                    for i in range(4))),
                                              np.array([env[f"theta{i}"][k] for i in (1, 2, 3)]))
                      for k in range(ref.samples)])
        u = np.array([env[f"theta{i}_dot"] for i in (1, 2, 3)]).T
        assert np.abs(np.einsum("kij,kj->ki", J, u)).max() < 1e-12


def test_reduced_inertia_is_s_M_s_and_the_torque_is_the_inverse_dynamics(model):
    ref = closed_reference(model, "augmented")
    red = closed_reference(model, "reduced")
    M = ref.values("mass_matrix").reshape(3, 3, -1)
    s = ref.env["_ratio"]
    J = np.einsum("ki,ijk,kj->k", s, M, s)
    Jr = red.values("mass_matrix")[0]
    # the two references sample the same points (same seed, same names)
    assert np.allclose(J, Jr, rtol=1e-10)
    tau = check.KINDS["crank_torque"].reference(ref, {})[0]
    for k in (0, 1, 5):   # an independent route: the saddle-point inverse dynamics
        p = model.parameter_values({n: ref.env[n][k] for n in ref.parameters})
        branch = "open" if k % 2 == 0 else "crossed"
        inv = fbd.inverse_dynamics(model, ref.env["theta1"][k], ref.env["theta1_dot"][k],
                                   ref.env["theta1_ddot"][k], branch=branch, p=p)
        assert inv.torque[0] == pytest.approx(tau[k], rel=1e-8)


def test_the_multipliers_on_the_motion_are_the_models_lambda(model):
    ref = closed_reference(model, "motion")
    env = ref.env
    for name, sym in (("lambda_x", "lambda1"), ("lambda_y", "lambda2")):
        R = ref.output_program(name).run(env, magnitudes=False)[0][0]
        assert np.allclose(R, env[sym], rtol=1e-9, atol=1e-12)


# --- loop closure ----------------------------------------------------------------------------------
@pytest.mark.parametrize("answer, text", [
    (PHI, "correct."),
    ([-e for e in PHI], "correct: written the other way round (-phi)."),
    ([PHI[1], PHI[0]], "correct: in the other order (your row 0 is the model's y equation)."),
    ([3 * PHI[0], PHI[1] / 2], "correct: scaled (row 0 times 3, row 1 times 0.5)."),
    ([sp.Eq(L1 * sp.cos(th1) + L2 * sp.cos(th2), L0 + L3 * sp.cos(th3)),
      sp.Eq(L1 * sp.sin(th1) + L2 * sp.sin(th2), L3 * sp.sin(th3))], "correct."),
    (sp.Matrix(PHI), "correct."),
    ([PHI[0] * (2 + sp.cos(th1)), PHI[1] + PHI[0]],
     "correct: an equivalent set: it vanishes exactly where the model's loop closes, and its "
     "Jacobian has the same row space there."),
])
def test_loop_closure_accepts_every_equivalent_set(model, answer, text):
    from course_lib.check.closed_loop import MULTIPLIER_NOTE
    r = check.loop_closure(answer, model)
    assert r.status == "pass", r.message
    assert r.message == (text if text == "correct." else f"{text} {MULTIPLIER_NOTE}")


@pytest.mark.parametrize("k, words", [
    (0, "the ground link's vector O -> O4 is added instead of subtracted"),
    (1, "the crank's vector O -> A is subtracted instead of added"),
    (2, "the coupler's vector A -> B is subtracted instead of added"),
    (3, "the rocker's vector O4 -> B is added instead of subtracted"),
])
def test_loop_closure_wrong_orientation_is_diagnosed(model, k, words):
    L = (L0, L1, L2, L3)[k]
    r = check.loop_closure([-e.subs(L, -L) for e in PHI], model)
    assert r.status == "fail" and r.details["matched"] == f"loop_orientation[{k}]"
    assert r.message.startswith("row")
    assert r.diagnosis.startswith(f"Your loop closure matches the model in which {words}")


def test_loop_closure_that_vanishes_but_does_not_define_the_loop(model):
    # the same zeros, but d(phi_x**2 + phi_y**2)/dq = 2 phi_x dphi_x/dq + ... = 0 on the loop:
    # rank 1 with either second row (the first once passed by a finite-difference accident)
    for answer in ([PHI[0]**2 + PHI[1]**2, PHI[1]], [PHI[0]**2 + PHI[1]**2, PHI[0]**2]):
        r = check.loop_closure(answer, model)
        assert r.status == "fail"
        assert r.message.startswith("your equations vanish where the loop closes but do not "
                                    "define the loop")
        assert "phi_x**2 + phi_y**2" in r.diagnosis


@pytest.mark.parametrize("answer, status, text", [
    (..., "unanswered", "not answered yet: replace `...` by your answer."),
    (PHI[:1], "invalid", "the loop closure of this model is 2 scalar equations"),
    ([PHI[0], PHI[1] + S("theta1_dot")], "fail",
     "the loop closure phi(q) = 0 depends only on the coordinates and the parameters; yours "
     "contains theta1_dot."),
    ([PHI[0], PHI[1] + S("Lx")], "invalid", "`Lx` is not a symbol of this model."),
    ("L1*cos(theta1)", "invalid", ""),
])
def test_loop_closure_bad_inputs(model, answer, status, text):
    r = check.loop_closure(answer, model)
    assert r.status == status
    assert r.message.startswith(text)


def test_loop_checks_refuse_a_model_without_a_loop():
    r = check.loop_closure(PHI, cl.single_pendulum())
    assert r.status == "invalid"
    assert r.message.startswith("this check is for closed kinematic loops")


# --- constraint Jacobian: what it accepts and what the provider adds ---------------------------
def test_constraint_jacobian_accepts_and_diagnoses_on_the_four_bar(model):
    J = sp.Matrix(PHI).jacobian([th1, th2, th3])
    assert check.constraint_jacobian(J, model).status == "pass"
    r = check.constraint_jacobian(-J[::-1, :], model)
    assert r.status == "pass" and "another order" in r.message
    r = check.constraint_jacobian(J.T, model)
    assert r.status == "fail" and r.details["transposed"]
    assert r.diagnosis.startswith("Your constraint Jacobian matches the model in which the "
                                  "constraint Jacobian is transposed. The constraint Jacobian "
                                  "has one row per loop-closure equation")
    r = check.constraint_jacobian(J.subs(L3, -L3), model)
    assert r.status == "fail" and r.details["matched"] == "loop_orientation[3]"


# --- mass matrices ---------------------------------------------------------------------------------
def test_augmented_mass_matrix_by_hand_passes_and_inertia_mistakes_are_named(model):
    M = _hand_mass_matrix()
    assert check.augmented_mass_matrix(M, model).status == "pass"
    assert check.augmented_mass_matrix(sp.trigsimp(M), model).status == "pass"
    I2, m2, a2, h2 = sp.symbols("I2 m2 a2 h2")
    r = check.augmented_mass_matrix(M.subs(I2, I2 + m2 * (a2**2 + h2**2)), model)
    assert r.details["matched"] == "inertia_about_pivot[2]"
    assert r.diagnosis.startswith("Your mass matrix matches the model in which the moment of "
                                  "inertia of the coupler about its pivot, I2 + m2*(a2**2 + "
                                  "h2**2), is used as its central inertia I2.")
    a3, h3 = sp.symbols("a3 h3")
    r = check.augmented_mass_matrix(M.subs({a3: 0, h3: 0}), model)
    assert r.details["matched"] == "central_inertia_about_pivot[3]"
    assert "the rocker turns about its pivot with its central inertia I3 alone" in r.diagnosis
    r = check.augmented_mass_matrix(M[:2, :2], model)
    assert r.status == "invalid" and "3x3" in r.message


def test_reduced_inertia_written_with_the_velocity_ratios(model):
    """J = s^T M s with s = (1, theta2', theta3') / theta1' from J_dep s_dep = -J_1."""
    M = _hand_mass_matrix()
    Jq = sp.Matrix(PHI).jacobian([th1, th2, th3])
    s_dep = -Jq[:, 1:].LUsolve(Jq[:, :1])
    s = sp.Matrix([1, s_dep[0], s_dep[1]])
    J = (s.T * M * s)[0, 0]
    r = check.reduced_mass_matrix(J, model)
    assert r.status == "pass", r.message
    r = check.reduced_mass_matrix(sp.Matrix([[J]]), model)
    assert r.status == "pass"
    r = check.reduced_mass_matrix(M[0, 0], model)   # the crank's row alone: no loop
    assert r.status == "fail" and r.message == "your reduced inertia is not the model's."
    I1, m1, a1, h1 = sp.symbols("I1 m1 a1 h1")
    r = check.reduced_mass_matrix(J.subs(I1, I1 + m1 * (a1**2 + h1**2)), model)
    assert r.details["matched"] == "inertia_about_pivot[1]"
    r = check.reduced_mass_matrix(M, model)
    assert r.status == "invalid" and "must be 1x1" in r.message


# --- torque and pin forces -------------------------------------------------------------------------
def _torque(model):
    J = cl.to_plain(model.eom.mass_matrix)[0, 0]
    f0 = cl.to_plain(model.eom.forcing)[0].subs(S("tau"), 0)
    return J * S("theta1_ddot") - f0


def test_crank_torque_and_its_mistakes(model):
    tau = _torque(model)
    assert check.crank_torque(tau, model).status == "pass"
    r = check.crank_torque(tau.subs(S("g"), -S("g")), model)
    assert r.details["matched"] == "gravity_sign"
    I2, m2, a2, h2 = sp.symbols("I2 m2 a2 h2")
    r = check.crank_torque(tau.subs(I2, I2 + m2 * (a2**2 + h2**2)), model)
    assert r.details["matched"] == "inertia_about_pivot[2]"
    r = check.crank_torque(tau + S("tau"), model)
    assert r.status == "fail" and r.message.startswith("the torque is what you compute: it "
                                                       "cannot contain tau")


def test_pin_forces_with_multipliers_and_accelerations(model):
    out = {k: cl.to_plain(v) for k, v in model.outputs.items()}
    assert check.pin_force(out["F_A_y"], model, name="F_A_y").status == "pass"
    r = check.pin_force(l1, model, name="lambda_x")    # the unknown itself is no answer
    assert r.status == "fail" and "the unknowns themselves" in r.message
    r = check.pin_force(-l2, model, name="F_B_y")     # a pin force with the multipliers is one
    assert r.status == "pass" and r.message == "correct: written with the multipliers lambda2."
    r = check.pin_force(l2, model, name="F_B_y")
    assert r.diagnosis.startswith("Your F_B_y has the wrong sign: it is the force the other way "
                                  "round (action and reaction).")
    r = check.pin_force(out["F_O_x"], model, name="F_A_x")
    assert r.diagnosis == ("Your expression is the x component of the force of the ground on "
                           "the crank at O (F_O_x), not the x component of the force of the "
                           "crank on the coupler at A (F_A_x).")
    r = check.pin_force(l1, model, name="phi_x")
    assert r.status == "invalid" and r.message.startswith("say which pin force this is")


# --- numbers ---------------------------------------------------------------------------------------
def test_loop_quantities_and_the_wrong_branch(model):
    tau = float(fbd.holding_torque(model, 2.0, branch="crossed")[0])
    r = check.loop_quantity(tau, model, name="holding_torque", theta1=2.0, branch="crossed")
    assert r.status == "pass"
    other = float(fbd.holding_torque(model, 2.0, branch="open")[0])
    r = check.loop_quantity(other, model, name="holding_torque", theta1=2.0, branch="crossed")
    assert r.status == "fail" and r.details["matched"] == "wrong_branch"
    assert r.diagnosis.startswith("Your value matches the model in which the linkage is "
                                  "assembled on the other branch.")
    assert r.diagnosis.endswith("(It is the open branch's value.)")
    r = check.loop_quantity(1.0, model, name="peak_torque", theta1=1.0)
    assert r.status == "invalid"
    assert r.message.startswith("the peak crank torque needs the option(s) amplitude and period")
    r = check.loop_quantity(1.0, model, name="gap")
    assert r.status == "invalid" and "holding_torque, peak_torque, loop_gap" in r.message


def test_loop_gap_is_the_free_integration_of_the_open_tree(model):
    """An independent run: the tree's M q'' = forcing integrated by solve_ivp (LSODA)."""
    from scipy.integrate import solve_ivp
    dyn = fbd.numeric(model)
    p = dyn.params()
    x0 = dyn.initial_state(1.0, 0.0, branch="open")
    tree = dyn._tree
    sol = solve_ivp(lambda t, x: np.concatenate([x[3:], np.linalg.solve(
        tree.mass_matrix(x, p), tree.forcing(t, x, np.zeros(1), p))]), (0, 1.0), x0,
        method="LSODA", rtol=1e-11, atol=1e-12)
    gap = float(np.linalg.norm(dyn.residual(sol.y[:, -1], p)[0]))
    assert gap > 0.01   # the loop comes apart by centimetres within a second
    r = check.loop_quantity(gap, model, name="loop_gap", theta1=1.0, duration=1.0)
    assert r.status == "pass", r.message


def test_closed_loop_provider_only_on_a_loop():
    from course_lib.models.mutations import catalogue
    keys = {m.key for m in catalogue(cl.four_bar())}
    assert {"loop_orientation[3]", "inertia_about_pivot[2]", "central_inertia_about_pivot[1]",
            "jacobian_transposed", "wrong_branch"} <= keys
    assert "central_inertia_about_pivot[2]" not in keys   # the coupler has no fixed pivot
    assert not any(k.startswith("loop_") for k in (m.key for m in catalogue(cl.double_pendulum())))


def test_the_output_kind_judges_a_loop_on_the_loop(model):
    """cl.check.output on the four-bar: the same verdicts as pin_force (graded as seen for
    either spelling), and the residual outputs too."""
    out = {k: cl.to_plain(v) for k, v in model.outputs.items()}
    assert check.output(out["F_O_y"], model, name="F_O_y").status == "pass"
    assert check.output(-l1, model, name="F_B_x").status == "pass"
    r = check.output(l1, model, name="F_B_x")
    assert r.status == "fail" and "action and reaction" in r.diagnosis
    assert check.output(PHI[0], model, name="phi_x").status == "pass"   # zero on the loop
    r = check.output(l1, model, name="F_Q_x")
    assert r.status == "invalid" and r.message.startswith("say which output this is")


def test_constraint_jacobian_of_an_equivalent_loop_closure_passes_on_the_loop(model):
    """The Jacobian of c(q) phi is c J + phi dc/dq: off the loop not the model's, on it a
    row-scaled J, the same constraint directions (what loop_closure accepts for phi)."""
    c = 2 + sp.cos(th1)
    J = sp.Matrix([c * PHI[0], PHI[1]]).jacobian([th1, th2, th3])
    assert check.loop_closure([c * PHI[0], PHI[1]], model).status == "pass"
    r = check.constraint_jacobian(J, model)
    assert r.status == "pass" and r.message.startswith("correct on the loop")
    wrong = sp.Matrix(PHI).jacobian([th1, th2, th3])
    wrong[0, 2] = 0
    assert check.constraint_jacobian(wrong, model).status == "fail"


def test_jacobian_on_the_loop_is_the_same_verdict_without_diagnosis(model):
    c = 2 + sp.cos(th1)
    J = sp.Matrix([c * PHI[0], PHI[1]]).jacobian([th1, th2, th3])
    assert check.verdict("constraint_jacobian", J, model, diagnose=False).status == "pass"


def test_the_models_own_kinds_judge_a_four_bar_on_the_loop(model):
    """A reduced inertia simplified with the loop closure is right on the loop only: the
    mass_matrix kind judges it there, as reduced_mass_matrix does."""
    Jr = cl.to_plain(model.eom.mass_matrix)[0, 0]
    # theta3 written through the closure: cos(theta3) = (L1 cos th1 + L2 cos th2 - L0) / L3
    on_loop = Jr.subs(sp.cos(th3), (L1 * sp.cos(th1) + L2 * sp.cos(th2) - L0) / L3)
    assert on_loop != Jr
    for kind in ("mass_matrix", "reduced_mass_matrix"):
        assert getattr(check, kind)(on_loop, model).status == "pass", kind
    assert check.equations(model.eom, model).status == "pass"
    assert check.forcing(cl.to_plain(model.eom.forcing), model).status == "pass"
    r = check.mass_matrix(Jr.subs(S("I2"), 0), model)
    assert r.details["matched"] == "no_inertia[2]"


# --- the energies on the loop -------------------------------------------------------------------
RATES = sp.symbols("theta1_dot theta2_dot theta3_dot")


def _hand_kinetic_energy():
    """T = q'^T M q' / 2 of the open tree by hand, and the velocity ratios s = dq/dtheta1 of
    the loop (J_dep s_dep = -J_1): the dependent rates are s_dep theta1' on the loop."""
    d = sp.Matrix(RATES)
    T = sp.expand((d.T * _hand_mass_matrix() * d)[0, 0] / 2)
    Jq = sp.Matrix(PHI).jacobian([th1, th2, th3])
    return T, -Jq[:, 1:].LUsolve(Jq[:, :1])


def test_kinetic_energy_of_the_model_is_judged_on_the_loop(model):
    """The reported defect: the model's own T holds the dependent rates theta2', theta3'."""
    T = cl.to_plain(model.eom.kinetic_energy)
    assert {"theta2_dot", "theta3_dot"} <= {s.name for s in T.free_symbols}
    r = check.kinetic_energy(T, model)
    assert (r.status, r.message) == ("pass", "correct."), r.message
    assert check.verdict("kinetic_energy", T, model, diagnose=False).status == "pass"


def test_kinetic_energy_in_three_forms_passes(model):
    """By hand with the three rates, with the crank's rate only (theta2', theta3' replaced by
    the velocity ratios: T = J(q) theta1'**2/2), and with theta2' left in."""
    T, s_dep = _hand_kinetic_energy()
    crank = T.subs({RATES[1]: s_dep[0] * RATES[0], RATES[2]: s_dep[1] * RATES[0]})
    mixed = T.subs(RATES[2], s_dep[1] * RATES[0])
    assert RATES[1] not in crank.free_symbols and RATES[2] not in crank.free_symbols
    # the crank-only form is the reduced inertia's energy, checked independently of T
    r = check.reduced_mass_matrix(sp.diff(crank, RATES[0], 2), model)
    assert r.status == "pass", r.message
    for answer in (T, crank, mixed, cl.to_dynamic(T, ["theta1", "theta2", "theta3"])):
        r = check.kinetic_energy(answer, model)
        assert (r.status, r.message) == ("pass", "correct."), (r.message, r.diagnosis)
    # off the loop the forms differ: a judge at unconstrained points would fail two of them
    at = {th1: 0.3, th2: 1.1, th3: 2.0, RATES[0]: 1.0, RATES[1]: 0.4, RATES[2]: -0.7,
          **{S(n): v for n, v in model.defaults().items()}}
    assert abs(float(T.subs(at)) - float(crank.subs(at))) > 1e-3


@pytest.mark.parametrize("change, key, words", [
    ({"I2": "I2 + m2*(a2**2 + h2**2)"}, "inertia_about_pivot[2]",
     "Your kinetic energy matches the model in which the moment of inertia of the coupler "
     "about its pivot, I2 + m2*(a2**2 + h2**2), is used as its central inertia I2."),
    ({"a3": "0", "h3": "0"}, "central_inertia_about_pivot[3]",
     "Your kinetic energy matches the model in which the rocker turns about its pivot with "
     "its central inertia I3 alone (the m3*(a3**2 + h3**2) of the parallel-axis theorem is "
     "missing)."),
])
def test_kinetic_energy_inertia_mistakes_are_named_on_the_loop(model, change, key, words):
    T, s_dep = _hand_kinetic_energy()
    crank = T.subs({RATES[1]: s_dep[0] * RATES[0], RATES[2]: s_dep[1] * RATES[0]})
    subs = {S(k): sp.sympify(v) for k, v in change.items()}
    for answer in (T.subs(subs), crank.subs(subs)):
        r = check.kinetic_energy(answer, model)
        assert (r.status, r.message) == ("fail", "your kinetic energy is not the model's.")
        assert r.details["matched"] == key
        assert r.diagnosis.startswith(words), r.diagnosis


def test_kinetic_energy_core_mistake_on_the_loop(model):
    T, _ = _hand_kinetic_energy()
    r = check.kinetic_energy(2 * T, model)
    assert r.status == "fail" and r.details["matched"] == "kinetic_half"
    assert r.diagnosis.startswith("Your kinetic energy matches the model in which the factor "
                                  "1/2 of the kinetic energy is missing")


def test_kinetic_energy_of_links_all_on_fixed_pivots_is_not_the_loops(model):
    """Each link turning about a fixed pivot (the coupler has none): no mistake of the
    catalogue, the coupler's terms named."""
    Ii, mi, ai, hi = (sp.symbols(f"{c}1:4") for c in ("I", "m", "a", "h"))
    T = sum(((Ii[k] + mi[k] * (ai[k]**2 + hi[k]**2)) * RATES[k]**2 / 2 for k in range(3)),
            sp.S.Zero)
    r = check.kinetic_energy(T, model)
    assert (r.status, r.message) == ("fail", "your kinetic energy is not the model's.")
    assert "matched" not in r.details
    assert r.diagnosis == ("T differs by terms that involve L1, a2, h2, m2, theta1, theta1_dot, "
                           "theta2 and theta2_dot.")


@pytest.mark.parametrize("answer, status, text", [
    (sp.Matrix(3, 3, lambda i, j: RATES[i] * RATES[j]), "invalid",
     "the kinetic energy is a single expression (a scalar); yours is a 3x3 SymPy Matrix."),
    (RATES[1]**2 + S("tau"), "fail",
     "the kinetic energy depends on the coordinates and their rates only; yours contains tau."),
    (S("theta2_ddot") * RATES[1], "fail",
     "the kinetic energy depends on the coordinates and their rates only; yours contains "
     "theta2_ddot."),
    (S("theta4_dot")**2, "invalid", "`theta4_dot` is not a symbol of this model; did you mean "
                                    "`theta3_dot`?"),
])
def test_kinetic_energy_bad_inputs(model, answer, status, text):
    r = check.kinetic_energy(answer, model)
    assert r.status == status and r.message.startswith(text), r.message


def test_potential_energy_on_the_loop(model):
    """V holds no rate: the same verdicts as before, and a dependent rate in V is told so (not
    'not a symbol of this model')."""
    g = S("g")
    V = cl.to_plain(model.eom.potential_energy)
    assert check.potential_energy(V, model).message == "correct."
    assert check.potential_energy(V + 3 * g, model).message.startswith(
        "correct, up to a constant: it differs from the model's by 3*g")
    assert check.potential_energy(V.subs(g, -g), model).details["matched"] == "gravity_sign"
    for rate in RATES:
        r = check.potential_energy(V + rate, model)
        assert (r.status, r.message) == ("fail", "the potential energy depends on the "
                                                 f"configuration only; yours contains {rate}.")


@pytest.mark.parametrize("kind, answer", [
    ("mass_matrix", lambda J: J + RATES[1]),
    ("forcing", lambda J: sp.Matrix([J * RATES[1] ** 2])),
    ("gravity", lambda J: [J * S("theta3_ddot")]),
])
def test_reduced_kinds_name_a_dependent_rate_as_such(model, kind, answer):
    """In the reduced equations (one speed) a dependent rate is told what it is, not
    'not a symbol of this model'; a name the model lacks keeps the usual message."""
    J = cl.to_plain(model.eom.mass_matrix)[0, 0]
    r = getattr(check, kind)(answer(J), model)
    name = "theta2_dot" if kind != "gravity" else "theta3_ddot"
    what = "rate of the dependent angle theta2" if kind != "gravity" else \
        "acceleration of the dependent angle theta3"
    assert r.status == "invalid"
    assert r.message.startswith(f"`{name}` is the {what}, not a variable of the reduced "
                                "equations this check judges (their only speed is the crank's "
                                "theta1_dot; on the loop"), r.message
    assert r.message.endswith("Write your answer without it.")
    r = check.mass_matrix(J + S("theta4_dot"), model)
    assert r.message.startswith("`theta4_dot` is not a symbol of this model")
