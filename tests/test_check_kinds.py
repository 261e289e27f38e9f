"""The table of check kinds and the kinds beyond M, forcing, T, V, equations and linearization.

Every reference is checked against something independent written here: G and the Christoffel
C from a hand derivation of the double pendulum (symbolic derivatives of M and V in the test),
the constraint Jacobian of a four-bar from its loop-closure equations differentiated by hand, the
pivot force from Newton's second law for the centre of mass, the periods from the closed forms
(2 pi sqrt(J / (m g a)), the complete elliptic integral) and from a simulation with
scipy.integrate.solve_ivp, the peak force from the same simulation.
"""
from __future__ import annotations

import functools
import json

import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me
from scipy.integrate import solve_ivp
from scipy.special import ellipk

import course_lib as cl
from course_lib import check
from course_lib.check import kinds
from course_lib.check.kinds import KINDS, Kind, verdict
from course_lib.check.questions import judge_entries
from course_lib.models.base import Model, Parameter, newtonian_system

S = sp.Symbol


@functools.lru_cache(maxsize=None)
def single():
    return cl.single_pendulum()


@functools.lru_cache(maxsize=None)
def double():
    return cl.double_pendulum()


def _double_by_hand():
    """M, C (Christoffel), G of the relative-angle double pendulum, derived here from T and V."""
    th1, th2, d1, d2 = S("theta1"), S("theta2"), S("theta1_dot"), S("theta2_dot")
    m1, m2, L1, a1, a2, I1, I2, g = (S(n) for n in "m1 m2 L1 a1 a2 I1 I2 g".split())
    G1 = sp.Matrix([a1 * sp.sin(th1), -a1 * sp.cos(th1)])
    G2 = sp.Matrix([L1 * sp.sin(th1) + a2 * sp.sin(th1 + th2),
                    -L1 * sp.cos(th1) - a2 * sp.cos(th1 + th2)])
    q, qd = sp.Matrix([th1, th2]), sp.Matrix([d1, d2])
    v1, v2 = G1.jacobian(q) * qd, G2.jacobian(q) * qd
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + I1 * d1**2 + I2 * (d1 + d2)**2) / 2
    V = g * (m1 * G1[1] + m2 * G2[1])
    M = sp.hessian(T, qd).applyfunc(sp.expand)
    C = sp.zeros(2, 2)
    for i in range(2):
        for j in range(2):
            C[i, j] = sum((M[i, j].diff(q[k]) + M[i, k].diff(q[j]) - M[j, k].diff(q[i])) / 2
                          * qd[k] for k in range(2))
    G = sp.Matrix([V.diff(x) for x in q])
    return M, C.applyfunc(sp.expand), G


# --- the table --------------------------------------------------------------------------------
def test_every_kind_is_one_entry_with_its_public_check():
    for name, kind in KINDS.items():
        assert isinstance(kind, Kind) and kind.name == name and kind.label
        if kind.needs_model:
            assert getattr(check, name) is kinds.PUBLIC[name]
            assert getattr(check, name).__doc__ == kind.doc and "Examples" in kind.doc
        json.dumps(kind.defaults())  # plain data: the grader recomputes from the record


def test_a_new_kind_is_one_entry(monkeypatch):
    """A kind added to the table (here: the tip position x) is checked by verdict at once."""
    def tip_x(ref, opts, mutation=None):
        return ref.memo("tip x", lambda: np.array([ref.env["L"] * np.sin(ref.env["theta"])]))
    entry = Kind("tip_x", "tip position x", judge_entries, prefix="x", shape="scalar",
                 forbidden=("rates", "accelerations", "inputs"), why="x depends on q only",
                 reference=tip_x, scale=lambda ref, opts: np.abs(tip_x(ref, opts)),
                 values_at=lambda ref, opts, env: np.array([env["L"] * np.sin(env["theta"])]),
                 names=lambda ref: {"L", "theta"}, diagnoses=("entries",))
    monkeypatch.setitem(KINDS, "tip_x", entry)
    L, th = S("L"), S("theta")
    assert verdict("tip_x", L * sp.sin(th), single()).status == "pass"
    r = verdict("tip_x", L * sp.cos(th), single())
    assert r.status == "fail" and r.message == "your tip position x is not the model's."
    assert "theta" in r.diagnosis


def test_verdict_is_pure_and_the_wrapper_skips_diagnosis_in_grading_kernels(monkeypatch):
    m, a = S("m"), S("a")
    monkeypatch.setenv("COURSE_LIB_GRADING", "1")
    assert verdict("mass_matrix", m * a**2, single()).diagnosis is not None  # env not read
    assert verdict("mass_matrix", m * a**2, single(), diagnose=False).diagnosis is None
    assert check.mass_matrix(m * a**2, single()).diagnosis is None
    monkeypatch.delenv("COURSE_LIB_GRADING")
    assert check.mass_matrix(m * a**2, single()).diagnosis is not None


def test_unknown_kind_and_option_messages():
    r = verdict("mass_matrx", 1, single())
    assert r.status == "invalid" and "unknown check 'mass_matrx'; use one of mass_matrix" in \
        r.message
    r = check.gravity([0], single(), rtl=1e-3)
    assert r.status == "invalid" and r.message == "unknown option 'rtl' for this check; did " \
                                                  "you mean 'rtol'?"


def test_a_model_changed_after_its_first_check_is_not_judged_stale():
    model = cl.double_pendulum()
    M, _, _ = _double_by_hand()
    assert check.mass_matrix(M, model).status == "pass"
    I2 = model.symbols["I2"]
    model._eom = model.eom.subs({I2: 0})  # the model now has no inertia on link 2
    assert check.mass_matrix(M, model).status != "pass"
    assert check.mass_matrix(M.subs(S("I2"), 0), model).status == "pass"
    fresh = cl.double_pendulum()
    assert check.mass_matrix(M, fresh).status == "pass"  # a fresh model is not affected


def test_a_changed_parameter_default_gives_a_new_reference():
    model = cl.single_pendulum()
    m, a, I = S("m"), S("a"), S("I")
    numbers = 0.5 * a**2 + I  # m written as its default value
    assert "default values" in check.mass_matrix(numbers, model).diagnosis
    model.parameters = tuple(Parameter(p.symbol, p.description, p.unit,
                                       2.0 if p.name == "m" else p.default)
                             for p in model.parameters)
    assert "default values" not in (check.mass_matrix(numbers, model).diagnosis or "")
    assert check.mass_matrix(m * a**2 + I, model).status == "pass"


# --- gravity ----------------------------------------------------------------------------------
def test_gravity_against_the_hand_derivation():
    _, _, G = _double_by_hand()
    assert check.gravity(G, double()).status == "pass"
    r = check.gravity(-G, double())
    assert r.status == "fail" and r.details["matched"] == "gravity_sign"
    r = check.gravity(G.subs(S("m2"), 0).applyfunc(lambda e: e), double())
    assert r.details["matched"] == "weight_missing[2]"
    r = check.gravity(G.subs(S("theta1_dot"), 1) + sp.Matrix([S("theta1_dot"), 0]), double())
    assert r.status == "fail" and r.message.startswith("G(q) holds the configuration forces: "
                                                       "no rates, accelerations or inputs; "
                                                       "yours contains theta1_dot")


def test_gravity_shape_message():
    r = check.gravity([1, 2, 3], double())
    assert r.status == "invalid" and r.message == (
        "the gravity vector needs 2 entries, one per equation (q = theta1, theta2); yours has 3.")


# --- Coriolis ---------------------------------------------------------------------------------
def test_coriolis_accepts_any_C_with_the_right_product_and_names_the_christoffel_one():
    _, C, _ = _double_by_hand()
    r = check.coriolis(C, double())
    assert r.status == "pass" and r.details["christoffel"] is True
    assert "Christoffel choice (M' - 2 C is skew-symmetric)" in r.message
    h = S("m2") * S("L1") * S("a2") * sp.sin(S("theta2"))
    N = h * sp.Matrix([[S("theta2_dot"), -S("theta1_dot")], [0, 0]])  # N q' = 0
    r = check.coriolis(C + N, double())
    assert r.status == "pass" and r.details["christoffel"] is False
    assert "not the Christoffel choice" in r.message


def test_coriolis_mistakes():
    _, C, _ = _double_by_hand()
    r = check.coriolis(-C, double())
    assert r.status == "fail" and r.details["matched"] == "coriolis_sign"
    r = check.coriolis(2 * C, double())
    assert r.status == "fail" and r.wrong_entries == [(0, 0), (1, 0)]
    # the mistake of forming C itself (issue 18: not "the 1/2 of T", T having passed)
    assert r.diagnosis.startswith("Your Coriolis matrix matches the model in which the factor 1/2 "
                                  "of the Christoffel symbols is missing")
    r = check.coriolis(C + sp.Matrix([[S("theta1_ddot"), 0], [0, 0]]), double())
    assert r.status == "fail" and "contains theta1_ddot" in r.message
    r = check.coriolis([[1, 2]], double())
    assert r.status == "invalid" and "must be square" in r.message


# --- constraint Jacobian: a four-bar built the plain SymPy way ---------------------------------
@functools.lru_cache(maxsize=None)
def four_bar():
    q1, q2, q3, u1, u2, u3 = me.dynamicsymbols("q1 q2 q3 u1 u2 u3")
    L1, L2, L3, d = sp.symbols("L1 L2 L3 d")
    m1, m2, m3 = sp.symbols("m1 m2 m3")
    system, ground = newtonian_system()
    N, O = ground.frame, ground.masscenter
    system.add_coordinates(q1)
    system.add_coordinates(q2, q3, independent=False)
    system.add_speeds(u1)
    system.add_speeds(u2, u3, independent=False)
    system.add_kdes(q1.diff() - u1, q2.diff() - u2, q3.diff() - u3)
    loop = (L1 * sp.cos(q1) + L2 * sp.cos(q2) - L3 * sp.cos(q3) - d,
            L1 * sp.sin(q1) + L2 * sp.sin(q2) - L3 * sp.sin(q3))
    system.add_holonomic_constraints(*loop)
    frames = [me.ReferenceFrame(f"B{i}") for i in (1, 2, 3)]
    for B, q, u in zip(frames, (q1, q2, q3), (u1, u2, u3), strict=True):
        B.orient_axis(N, N.z, q)
        B.set_ang_vel(N, u * N.z)
    P1 = O.locatenew("P1", L1 * frames[0].x)
    P1.v2pt_theory(O, N, frames[0])
    params = tuple(Parameter(s, s.name, "m" if s.name[0] in "Ld" else "kg", v) for s, v in
                   ((L1, 0.2), (L2, 0.5), (L3, 0.4), (d, 0.45), (m1, 1.0), (m2, 1.0),
                    (m3, 1.0)))
    return Model("four-bar (test)", system, params)


def test_constraint_jacobian_of_a_four_bar():
    q1, q2, q3 = S("q1"), S("q2"), S("q3")
    L1, L2, L3 = S("L1"), S("L2"), S("L3")
    J = sp.Matrix([[-L1 * sp.sin(q1), -L2 * sp.sin(q2), L3 * sp.sin(q3)],
                   [L1 * sp.cos(q1), L2 * sp.cos(q2), -L3 * sp.cos(q3)]])
    assert check.constraint_jacobian(J, four_bar()).status == "pass"
    r = check.constraint_jacobian(J.T, four_bar())
    assert r.status == "fail" and r.details["transposed"] is True
    assert r.message == "your constraint Jacobian is 3x2, the transpose of the model's shape."
    assert "one row per constraint" in r.diagnosis
    wrong = J.copy()
    wrong[0, 2] = -wrong[0, 2]
    r = check.constraint_jacobian(wrong, four_bar())
    assert r.status == "fail" and r.wrong_entries == [(0, 2)]
    assert r.message == "J[0, 2] differs from the model's constraint Jacobian."
    assert r.diagnosis == "J[0, 2] has the wrong sign."
    r = check.constraint_jacobian(J.subs(q1, S("q1_dot")), four_bar())
    assert r.status == "fail" and r.message.startswith(
        "the constraint Jacobian d phi/dq depends only on the coordinates and the parameters; "
        "yours contains q1_dot")


def test_constraint_jacobian_square_transpose_and_no_constraints():
    # one loop of two coordinates: a 1x2 Jacobian read as a column is the transpose
    r = check.constraint_jacobian(sp.Matrix([[1], [2]]), cl.single_pendulum())
    assert r.status == "invalid" and r.message.startswith("this model has no holonomic "
                                                          "constraints (phi(q) = 0)")


# --- outputs ----------------------------------------------------------------------------------
def _pivot_by_newton():
    """R = m a_G + m g e_y for the compound pendulum (Newton's second law of its centre of mass)."""
    m, a, g, th, d, dd = (S(n) for n in "m a g theta theta_dot theta_ddot".split())
    x, y = a * sp.sin(th), -a * sp.cos(th)
    t = S("t")
    f = sp.Function("f")(t)
    ax = sp.diff(x.subs(th, f), t, 2).subs({f.diff(t, 2): dd, f.diff(t): d, f: th})
    ay = sp.diff(y.subs(th, f), t, 2).subs({f.diff(t, 2): dd, f.diff(t): d, f: th})
    return m * ax, m * ay + m * g


def test_output_kept_or_eliminated_accelerations_pass():
    Rx, Ry = _pivot_by_newton()
    m, a, g, I, th, dd = (S(n) for n in "m a g I theta theta_ddot".split())
    acc = -m * g * a * sp.sin(th) / (I + m * a**2)
    for name, R in (("R_x", Rx), ("R_y", Ry)):
        r = check.output(R, single(), name=name)
        assert r.status == "pass" and r.details["accelerations"] == "kept"
        r = check.output(R.subs(dd, acc), single(), name=name)
        assert r.status == "pass" and r.details["accelerations"] == "eliminated"


def test_output_gravity_sign_and_gravity_missing_are_told_apart():
    Rx, Ry = _pivot_by_newton()
    m, a, g, I, th, dd = (S(n) for n in "m a g I theta theta_ddot".split())
    acc = -m * g * a * sp.sin(th) / (I + m * a**2)
    sign = check.output(Rx.subs(dd, acc).subs(g, -g), single(), name="R_x")
    missing = check.output(Rx.subs(dd, acc).subs(g, 0), single(), name="R_x")
    assert sign.details["matched"] == "gravity_sign" and missing.details["matched"] == \
        "no_gravity"
    assert sign.diagnosis != missing.diagnosis
    r = check.output(Ry - 2 * m * g, single(), name="R_y")  # weight with the wrong sign
    assert r.details["matched"] == "gravity_sign"


def test_output_bad_inputs():
    r = check.output(S("m"), single(), name="R_z")
    assert r.status == "invalid" and r.message == ("this model has no output 'R_z' (its "
                                                   "outputs: R_x, R_y, v_tip); this is a problem "
                                                   "in the question itself.")
    r = check.output(S("m"), single())
    assert r.status == "invalid" and "name=\"R_x\"" in r.message
    r = check.output([S("m"), 1], single(), name="R_x")
    assert r.status == "invalid" and "single expression" in r.message
    r = check.output(S("mass"), single(), name="R_x")
    assert r.status == "invalid" and "`mass` is not a symbol of this model" in r.message


# --- quantities -------------------------------------------------------------------------------
def _simulated_swing(model, amplitude, t_end=6.0):
    """Period (from the zero crossings of theta_dot) and peak |R| of a simulated swing."""
    p = model.defaults()
    J, k = p["I"] + p["m"] * p["a"]**2, p["m"] * p["g"] * p["a"]
    sol = solve_ivp(lambda t, x: [x[1], -k / J * np.sin(x[0])], (0, t_end), [amplitude, 0.0],
                    rtol=1e-12, atol=1e-12, dense_output=True, max_step=1e-3)
    t = np.linspace(0, t_end, 200001)
    th, d = sol.sol(t)
    turns = t[1:][(d[:-1] > 0) & (d[1:] <= 0)]  # theta at its maximum again
    dd = -k / J * np.sin(th)
    m, a, g = p["m"], p["a"], p["g"]
    Rx = m * a * (np.cos(th) * dd - np.sin(th) * d**2)
    Ry = m * a * (np.sin(th) * dd + np.cos(th) * d**2) + m * g
    return float(np.diff(turns).mean()), float(np.sqrt(Rx**2 + Ry**2).max())


def test_periods_against_closed_forms_and_simulation():
    model = cl.single_pendulum()
    p = model.defaults()
    J, k = p["I"] + p["m"] * p["a"]**2, p["m"] * p["g"] * p["a"]
    T0 = 2 * np.pi * np.sqrt(J / k)
    T2 = 4 * np.sqrt(J / k) * ellipk(np.sin(1.0)**2)
    from course_lib.check.analysis import peak_force, period
    assert period(model, p) == pytest.approx(T0, rel=1e-12)
    assert period(model, p, amplitude=2.0) == pytest.approx(T2, rel=1e-12)
    simulated, peak = _simulated_swing(model, 2.0)
    assert period(model, p, amplitude=2.0) == pytest.approx(simulated, rel=1e-6)
    assert peak_force(model, p, amplitude=2.0) == pytest.approx(peak, rel=1e-6)
    assert check.quantity(T2, model, name="period", amplitude=2.0).status == "pass"
    assert check.quantity(peak, model, name="peak_force", amplitude=2.0).status == "pass"


def test_period_of_two_degrees_of_freedom_is_the_slowest_mode():
    model = double()
    p = model.defaults()
    M, _, G = _double_by_hand()
    subs = {S(k): v for k, v in p.items()}
    zero = {S("theta1"): 0, S("theta2"): 0}
    K = G.jacobian([S("theta1"), S("theta2")]).subs(zero).subs(subs)
    M0 = M.subs(zero).subs(subs)
    w2 = np.linalg.eigvals(np.array(M0.inv() * K, dtype=float))
    expected = 2 * np.pi / np.sqrt(w2.min())
    r = check.quantity(expected, model, name="period")
    assert r.status == "pass"


def test_quantity_faulty_shortcuts_are_named():
    model = single()
    p = model.defaults()
    J, k = p["I"] + p["m"] * p["a"]**2, p["m"] * p["g"] * p["a"]
    r = check.quantity(2 * np.pi * np.sqrt(J / k), model, name="period", amplitude=2.0)
    assert r.status == "fail" and r.details["matched"] == "small_angle_period"
    assert r.message == "your period (1.02943 s) is not the model's: it is 24.8 % too small."
    r = check.quantity(2 * np.pi * np.sqrt(p["L"] / p["g"]), model, name="period")
    assert r.details["matched"] == "point_mass[1]"
    r = check.quantity(p["m"] * p["g"], model, name="peak_force", amplitude=2.0)
    assert r.details["matched"] == "static_weight"


@pytest.mark.parametrize("answer,options,text", [
    (S("m") * 2, {"name": "period"}, "the answer is a number, but yours contains the symbols m"),
    (1.0, {"name": "perod"}, "unknown quantity 'perod' (did you mean 'period'?)"),
    (1.0, {"name": "peak_force"}, "the peak pivot force needs amplitude=... (rad)"),
    (1.0, {"name": "period", "amplitude": 4.0}, "the amplitude must lie between 0 and pi"),
    (1.0, {"name": "period", "parameters": {"mm": 1}}, "has no parameter 'mm'. Did you mean"),
    ([1.0, 2.0], {"name": "period"}, "the answer is one number"),
])
def test_quantity_bad_inputs(answer, options, text):
    r = check.quantity(answer, single(), **options)
    assert r.status == "invalid" and text in r.message


def test_period_at_an_amplitude_needs_one_degree_of_freedom():
    r = check.quantity(1.0, double(), name="period", amplitude=1.0)
    assert r.status == "invalid" and "one degree of freedom; this model has 2" in r.message


# --- the grader recomputes every new kind from its record --------------------------------------
def test_records_of_the_new_kinds_reproduce_in_verdict():
    check.clear()
    Rx, _ = _pivot_by_newton()
    _, C, G = _double_by_hand()
    p = single().defaults()
    J, k = p["I"] + p["m"] * p["a"]**2, p["m"] * p["g"] * p["a"]
    answers = {"g": (check.gravity, G, double(), {}),
               "c": (check.coriolis, C, double(), {}),
               "o": (check.output, Rx, single(), {"name": "R_x"}),
               "p": (check.quantity, 4 * np.sqrt(J / k) * ellipk(np.sin(1.0)**2), single(),
                     {"name": "period", "amplitude": 2.0})}
    for qid, (fn, answer, model, options) in answers.items():
        assert fn(answer, model, question=qid, **options).status == "pass"
    records = json.loads(json.dumps(check.REGISTRY))
    for rec, (_, answer, _model, _options) in zip(records, answers.values(), strict=True):
        again = verdict(rec["kind"], answer, rec["model"], **rec["options"],
                        points=rec["points"], diagnose=False)
        assert again.status == "pass", rec
    check.clear()


# --- sampling domains from declared coordinates ---------------------------------------------------
def test_declared_coordinates_set_the_sampling_domains():
    from types import SimpleNamespace

    from course_lib.check.reference import Reference
    plain = Reference(cl.double_pendulum())
    declared = cl.double_pendulum()
    declared.coordinates = (SimpleNamespace(name="theta1", kind="angle", unit="rad"),
                            SimpleNamespace(name="theta2", kind="length", unit="m",
                                            range=(0.5, 2.0)))
    ref = Reference(declared)
    assert ref.roles["theta1"] == "angle" and ref.roles["theta2"] == (0.5, 2.0)
    assert ((ref.env["theta2"] >= 0.5) & (ref.env["theta2"] <= 2.0)).all()
    assert np.ptp(ref.env["theta1"]) > np.pi  # a full turn, not a small arc
    assert plain.roles["theta2"] == "angle"   # undeclared: read off sin/cos


def test_constraint_jacobian_of_the_same_constraints_written_otherwise():
    q1, q2, q3 = S("q1"), S("q2"), S("q3")
    L1, L2, L3 = S("L1"), S("L2"), S("L3")
    J = sp.Matrix([[-L1 * sp.sin(q1), -L2 * sp.sin(q2), L3 * sp.sin(q3)],
                   [L1 * sp.cos(q1), L2 * sp.cos(q2), -L3 * sp.cos(q3)]])
    r = check.constraint_jacobian(sp.Matrix([-J.row(0), J.row(1)]), four_bar())
    assert r.status == "pass" and r.message == (
        "correct: the same constraints, row 0 is multiplied by -1 (phi written the other way "
        "round).")
    r = check.constraint_jacobian(sp.Matrix([J.row(1), J.row(0)]), four_bar())
    assert r.status == "pass" and "your row 0 is the model's row 1" in r.message
    r = check.constraint_jacobian(sp.Matrix([J.row(0) + J.row(1), J.row(1)]), four_bar())
    assert r.status == "fail"  # a combination with another row is not row by row


def test_one_constraint_as_a_flat_list():
    th, x, w, v = me.dynamicsymbols("theta x omega v")
    L = S("L")
    system, _ = newtonian_system()
    system.add_coordinates(th)
    system.add_coordinates(x, independent=False)
    system.add_speeds(w)
    system.add_speeds(v, independent=False)
    system.add_kdes(th.diff() - w, x.diff() - v)
    system.add_holonomic_constraints(L * sp.sin(th) - x)
    slider = Model("slider (test)", system, (Parameter(L, "length", "m", 1.0, role="length"),))
    assert check.constraint_jacobian([L * sp.cos(S("theta")), -1], slider).status == "pass"
    column = check.constraint_jacobian(sp.Matrix([L * sp.cos(S("theta")), -1]), slider)
    assert column.status == "fail" and column.details["transposed"] is True


# --- messages ---------------------------------------------------------------------------------------
def test_a_bare_name_of_an_indexed_family_lists_the_family():
    r = check.mass_matrix(sp.Matrix([[S("m") * S("a1")**2, 0], [0, 1]]), double())
    assert r.status == "invalid" and r.message.startswith(
        "`m` is not a symbol of this model, which has one for each link: `m1`, `m2` (the "
        "masses); write the one you mean.")
    r = check.gravity([sp.sin(S("theta")), 0], double())
    assert "`theta1`, `theta2` (the coordinates)" in r.message
    r = check.mass_matrix(sp.Matrix([[S("l1"), 0], [0, 1]]), double())
    assert r.message.startswith("`l1` is not a symbol of this model; did you mean `L1`?")


def test_a_small_relative_error_is_said_as_such():
    m, L = S("m"), S("L")
    r = check.compare(m * L**2 / 3, m * L**2 / 3 * 1.0001)
    assert r.message == ("not equivalent to the expected answer: it is 0.01 % too large "
                         "(1.0001 times the expected value).")
    r = check.compare(m * L**2 / 3, m * L**2 / 12)
    assert r.message.endswith("it is 0.25 times the expected value.")


def test_small_oscillation_period_with_friction_is_the_damped_one():
    model = cl.single_pendulum(friction=True)
    p = model.defaults()
    J, k, b = p["I"] + p["m"] * p["a"]**2, p["m"] * p["g"] * p["a"], p["b"]
    damped = 2 * np.pi / np.sqrt(k / J - (b / (2 * J))**2)  # the damped oscillator
    from course_lib.check.analysis import period
    assert period(model, p) == pytest.approx(damped, rel=1e-10)
    r = check.quantity(1.0, model, name="period", parameters={"b": 10.0})
    assert r.status == "invalid" and "overdamped" in r.message
