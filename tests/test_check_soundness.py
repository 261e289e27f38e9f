"""Soundness of the checks (issue 18): only right work passes, right work in any sound form passes.

The equations kind accepts the model's equations transformed by ``P`` (``your rows = P (M q'' -
forcing)``) only when ``P`` contains no rates, inputs or time and is invertible on the whole
domain. The property tests below generate sound and unsound transformations of the reference
EOM of several catalogue models and assert the verdicts; their counts are asserted too, so a
generator that silently yields nothing fails.
"""
import pytest
import sympy as sp

import course_lib as cl
from course_lib import check

MODELS = {"single": cl.single_pendulum, "double": cl.double_pendulum,
          "furuta": cl.furuta_pendulum}


@pytest.fixture(scope="module")
def eoms():
    """Per model: (model, M, forcing, accelerations, coordinates, rates) in plain symbols."""
    out = {}
    for name, build in MODELS.items():
        model = build()
        M = cl.to_plain(model.eom.mass_matrix)
        F = cl.to_plain(model.eom.forcing)
        names = [cl.to_plain(q).name for q in model.q]
        q = [sp.Symbol(n) for n in names]
        rates = [sp.Symbol(n + "_dot") for n in names]
        acc = [sp.Symbol(n + "_ddot") for n in names]
        out[name] = (model, M, F, sp.Matrix(acc), q, rates)
    return out


def _residual(e):
    model, M, F, acc, q, rates = e
    return M * acc - F


# --- the defects of issue 18, as found -------------------------------------------------------------
def test_energy_balance_is_not_the_equation_of_motion():
    model = cl.single_pendulum()
    t = sp.Symbol("t")
    T, V = model.kinetic_energy, model.potential_energy
    T = T.subs(sp.Symbol("theta_dot"), sp.Function("theta")(t).diff(t))
    result = check.equations(sp.Eq(sp.diff(T + V, t), 0), model)
    assert result.status == "fail", result.text()
    assert "factor that contains the rates" in result.message
    assert "at rest" in result.message


def test_factor_cos_or_theta_minus_one_fails_and_says_where(eoms):
    model, M, F, acc, q, rates = eoms["single"]
    E = _residual(eoms["single"])
    cos_form = check.equations(sp.cos(q[0]) * E, model)
    assert cos_form.status == "fail", cos_form.text()
    assert "theta = 90 deg" in cos_form.message or "theta = -90 deg" in cos_form.message
    shifted = check.equations((q[0] - 1) * E, model)
    assert shifted.status == "fail", shifted.text()
    assert "theta = 57.3 deg" in shifted.message, shifted.message


def test_explicit_form_is_required_when_asked(eoms):
    model, M, F, acc, q, rates = eoms["double"]
    E = _residual(eoms["double"])
    reduced = list(E)
    r = check.equations(reduced, model, form="explicit")
    assert r.status == "fail", r.text()
    assert "not solved for the accelerations" in r.message
    qdd = M.LUsolve(F)
    explicit = [acc[i] - qdd[i] for i in range(2)]
    for answer in (explicit, {acc[i]: qdd[i] for i in range(2)},
                   [sp.Eq(acc[i], qdd[i]) for i in range(2)], explicit[::-1],
                   [qdd[i] - acc[i] for i in range(2)]):
        result = check.equations(answer, model, form="explicit")
        assert result.status == "pass", result.text()
    # the default still accepts the reduced form
    assert check.equations(reduced, model).status == "pass"


def test_explicit_form_option_is_validated(eoms):
    model = eoms["single"][0]
    r = check.equations(list(_residual(eoms["single"])), model, form="solved")
    assert r.status == "invalid" and "form" in r.message


# --- property tests of the equations kind -------------------------------------------------------------
def _sound(e):
    """(name, P) with P invertible on the whole domain, free of rates, inputs and time."""
    model, M, F, acc, q, rates = e
    n = len(q)
    out = [("sign", -sp.eye(n)), ("scaled by 3", 3 * sp.eye(n)),
           ("scaled by -1/4", -sp.eye(n) / 4),
           ("scaled by a parameter", sp.Symbol(model.parameters[0].name) * sp.eye(n)),
           ("scaled by 1 + sin(q)**2", (1 + sp.sin(q[-1]) ** 2) * sp.eye(n)),
           ("adjugate of M", M.adjugate() if n > 1 else sp.eye(1))]
    if n > 1:
        out += [("rows swapped", sp.Matrix([[0, 1], [1, 0]])),
                ("rows scaled differently", sp.diag(2, -5)),
                ("constant combination", sp.Matrix([[1, 2], [3, -1]])),
                ("rotation by q", sp.Matrix([[sp.cos(q[1]), sp.sin(q[1])],
                                             [-sp.sin(q[1]), sp.cos(q[1])]])),
                ("unit triangular in q", sp.Matrix([[1, sp.cos(q[1])], [0, 1]])),
                ("combination times M^-1", sp.Matrix([[1, 1], [0, 2]]) * M.adjugate())]
    return out


def _unsound(e):
    """(name, P, words) with P vanishing somewhere in the domain or depending on the rates."""
    model, M, F, acc, q, rates = e
    n = len(q)
    one = sp.eye(n)
    first = sp.diag(*([1] * n))

    def row0(f):
        P = first.copy()
        P[0, 0] = f
        return P
    out = [("rate factor", rates[0] * one, "contains the rates"),
           ("rate factor on row 0", row0(rates[-1]), "contains the rates"),
           ("nowhere-zero rate factor", (1 + rates[0] ** 2) * one, "contains the rates"),
           ("cos(q) factor", sp.cos(q[-1]) * one, "vanishes"),
           ("sin(q) factor on row 0", row0(sp.sin(q[0])), "vanishes"),
           ("(q - 1) factor", row0(q[0] - 1), "vanishes"),
           ("(q - 1)**2 factor", (q[-1] - 1) ** 2 * one, "vanishes"),
           ("1/cos(q) factor", one / sp.cos(q[-1]), "infinite"),
           ("1/(q - 1)**2 factor (a pole, no sign change)", one / (q[-1] - 1) ** 2, "infinite"),
           ("(q - 1) factor on every row", (q[-1] - 1) * one, "vanishes"),
           ("time factor", sp.Symbol("t") * one, "contains the time")]
    if model.inputs:
        r = sp.Symbol(cl.to_plain(model.inputs[0]).name)
        out.append(("input factor", r * one, "contains the inputs"))
    if n > 1:
        out += [("combination singular at 90 deg",
                 sp.Matrix([[1, sp.sin(q[0])], [sp.sin(q[0]), 1]]), "vanishes"),
                ("combination singular where q2 = 1",
                 sp.Matrix([[1, 0], [1, q[1]]]), "vanishes")]
    return out


COUNTS = {}


@pytest.mark.parametrize("name", list(MODELS))
def test_sound_transformations_pass(eoms, name):
    e = eoms[name]
    E = _residual(e)
    cases = _sound(e)
    failed = []
    for label, P in cases:
        result = check.equations(P * E, e[0])
        if result.status != "pass":
            failed.append((label, result.text()))
    COUNTS[("sound", name)] = len(cases)
    assert len(cases) >= (6 if name == "single" else 12)
    assert not failed, failed


@pytest.mark.parametrize("name", list(MODELS))
def test_unsound_transformations_fail_and_say_why(eoms, name):
    e = eoms[name]
    E = _residual(e)
    cases = _unsound(e)
    wrong = []
    for label, P, words in cases:
        result = check.equations(P * E, e[0])
        if result.status != "fail" or words not in result.message:
            wrong.append((label, result.status, result.text()))
    COUNTS[("unsound", name)] = len(cases)
    assert len(cases) >= 11
    assert not wrong, wrong


@pytest.mark.parametrize("name", ["double"])
def test_unsound_inverse_direction(eoms, name):
    """Both ways: dividing the model's rows by a factor with a zero makes them undefined there."""
    e = eoms[name]
    model, M, F, acc, q, rates = e
    E = _residual(e)
    result = check.equations(sp.Matrix([E[0] / (q[1] - 1), E[1]]), model)
    assert result.status == "fail" and "infinite" in result.message, result.text()
    result = check.equations(sp.Matrix([E[0] / 7, E[1] / (2 + sp.cos(q[1]))]), model)
    assert result.status == "pass", result.text()


# --- numeric answers: the precision a question asks for ------------------------------------------------
def _round(x, figures):
    return float(f"{x:.{figures - 1}e}")


@pytest.fixture(scope="module")
def car():
    return cl.vehicle()


def test_roll_gain_as_printed_passes_at_the_stated_precision(car):
    d = car.defaults()
    gain = d["m_s"] * d["h_g"] / (d["K_phi_f"] + d["K_phi_r"] - d["m_s"] * d["g"] * d["h_g"])
    printed = float(f"{gain:.6g}")                    # 0.00357085, as the tutorial prints it
    assert check.quantity(printed, car, name="roll_gain", rtol=1e-4).status == "pass"
    r = check.quantity(0.00357, car, name="roll_gain", rtol=1e-4)
    assert r.status == "fail" and "rounded too coarsely" in r.message, r.text()
    assert "give 5 significant figures" in r.message
    # the tight tolerance says what is wrong with a 6-figure value too (no bare "0.0001 % too small")
    r = check.quantity(printed, car, name="roll_gain", rtol=1e-6)
    assert "rounded too coarsely" in r.message and "give 7 significant figures" in r.message


def test_significant_figures_follow_the_tolerance():
    from course_lib.check.derived import significant_figures
    assert [significant_figures(t) for t in (1e-3, 1e-4, 1e-6, 0.01, 0.05)] == [4, 5, 7, 3, 2]


QUANTITY_QUESTIONS = [  # (model, options) of the stages' numeric questions
    (cl.single_pendulum, dict(name="period")),
    (cl.single_pendulum, dict(name="period", amplitude=1.0471975511965976)),
    (cl.single_pendulum, dict(name="peak_force", amplitude=1.5707963267948966)),
    (cl.double_pendulum, dict(name="period")),
    (cl.double_pendulum, dict(name="period", parameters={"I1": 0.0, "I2": 0.0})),
]


@pytest.mark.parametrize("build, options", QUANTITY_QUESTIONS,
                         ids=[f"{b.__name__}-{o['name']}-{i}" for i, (b, o) in
                              enumerate(QUANTITY_QUESTIONS)])
def test_rounding_passes_at_the_stated_precision_and_is_named_below(build, options):
    from course_lib.check.analysis import quantity_value, resolve
    from course_lib.check.derived import significant_figures
    model = build()
    spec = resolve({**options, "rtol": 1e-3})
    exact = quantity_value(model, spec)
    asked = significant_figures(1e-3)
    for figures in range(asked, asked + 4):          # as asked, or finer: passes
        r = check.quantity(_round(exact, figures), model, **options)
        assert r.status == "pass", (figures, r.text())
    coarse = 0
    for figures in range(2, asked):                  # coarser: fails, and says so
        value = _round(exact, figures)
        r = check.quantity(value, model, **options)
        if abs(value - exact) <= 1e-3 * abs(exact):
            assert r.status == "pass"                # rounding that happens to be close enough
            continue
        coarse += 1
        assert r.status == "fail" and "rounded too coarsely" in r.message, r.text()
        assert f"give {asked} significant figures" in r.message
    assert coarse >= 1
    wrong = check.quantity(_round(exact * 1.2, 2), model, **options)   # wrong, and rounded
    assert wrong.status == "fail" and "rounded too coarsely" not in wrong.message


def test_whole_numbers_are_not_rounding(car):
    r = check.quantity(7, car, name="raw_dae_rank")
    assert r.status == "fail" and "rounded" not in r.message, r.text()


def test_loop_quantity_rounding_is_named():
    from course_lib import four_bar_dynamics as fbd
    model = cl.four_bar()
    tau = float(fbd.holding_torque(model, 1.0, branch="open")[0])
    assert check.loop_quantity(_round(tau, 5), model, name="holding_torque",
                               theta1=1.0).status == "pass"
    r = check.loop_quantity(_round(tau, 2), model, name="holding_torque", theta1=1.0)
    assert r.status == "fail" and "rounded too coarsely" in r.message, r.text()
    assert "give 5 significant figures" in r.message


# --- stage 03: the multipliers --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def four_bar_lagrange():
    """The four-bar's open-tree Lagrange rows without constraint forces (plain symbols), and the
    multipliers of a closure phi: lambda = (J_dep^T)^-1 (rows of theta2, theta3)."""
    t = sp.Symbol("t")
    L0, L1, L2, L3, g = sp.symbols("L0 L1 L2 L3 g")
    m, a, h, I = ([sp.Symbol(f"{k}{i}") for i in (1, 2, 3)] for k in "mahI")
    q = [sp.Function(f"theta{i}")(t) for i in (1, 2, 3)]
    e = lambda x: sp.Matrix([sp.cos(x), sp.sin(x)])               # noqa: E731
    n = lambda x: sp.Matrix([-sp.sin(x), sp.cos(x)])              # noqa: E731
    phi = sp.Matrix(L1 * e(q[0]) + L2 * e(q[1]) - sp.Matrix([L0, 0]) - L3 * e(q[2]))
    r = [a[0] * e(q[0]) + h[0] * n(q[0]), L1 * e(q[0]) + a[1] * e(q[1]) + h[1] * n(q[1]),
         sp.Matrix([L0, 0]) + a[2] * e(q[2]) + h[2] * n(q[2])]
    T = sum((mi * ri.diff(t).dot(ri.diff(t)) / 2 for mi, ri in zip(m, r, strict=True)), sp.S.Zero)
    T += sum((Ii * qi.diff(t) ** 2 / 2 for Ii, qi in zip(I, q, strict=True)), sp.S.Zero)
    V = g * sum(mi * ri[1] for mi, ri in zip(m, r, strict=True))
    Lag = T - V
    rows = sp.Matrix([Lag.diff(qi.diff(t)).diff(t) - Lag.diff(qi) for qi in q[1:]])

    def multipliers(C):
        J = (C * phi).jacobian(q[1:])
        return [cl.to_plain(x) for x in J.T.LUsolve(rows)]
    return multipliers, L2


def test_the_unknowns_themselves_are_not_an_answer():
    model = cl.four_bar()
    lam1, lam2 = sp.symbols("lambda1 lambda2")
    for answer, name in ((lam1, "lambda_x"), (lam2, "lambda_y"), (2 * lam1 / 2, "lambda_x"),
                         (lam1 + 0 * lam2, "lambda_x")):
        r = check.pin_force(answer, model, name=name)
        assert r.status == "fail", r.text()
        assert "the unknowns themselves" in r.message and "solve" in r.message
    # a pin force in terms of the multipliers is an answer (lambda is the force at B)
    assert check.pin_force(-lam1, model, name="F_B_x").status == "pass"


@pytest.mark.parametrize("C, words", [
    (-sp.eye(2), "-phi"), (2 * sp.eye(2), "2*phi"), (sp.eye(2) / sp.Symbol("L2"), "phi/L2"),
    (sp.Matrix([[0, 1], [1, 0]]), "rows swapped")])
def test_multipliers_of_another_accepted_closure_are_explained(four_bar_lagrange, C, words):
    multipliers, _ = four_bar_lagrange
    model = cl.four_bar()
    phi = sp.Matrix([cl.to_plain(model.outputs["phi_x"]), cl.to_plain(model.outputs["phi_y"])])
    assert check.loop_closure(list(C * phi), model).status == "pass"   # Q1 accepts this closure
    lam = multipliers(C)
    r = check.pin_force(lam[0], model, name="lambda_x")
    assert r.status == "fail"                         # Q4 judges the model's lambda
    assert r.diagnosis is not None and "Question 1" in r.diagnosis, r.text()
    assert words in r.diagnosis, r.diagnosis


def test_loop_closure_pass_message_warns_about_the_multipliers():
    model = cl.four_bar()
    phi = [cl.to_plain(model.outputs["phi_x"]), cl.to_plain(model.outputs["phi_y"])]
    r = check.loop_closure([-p for p in phi], model)
    assert r.status == "pass" and "multipliers" in r.message, r.text()
    assert "multipliers" not in check.loop_closure(phi, model).message


# --- stage 03: a loop closure times a factor that vanishes on the loop ------------------------------------
def test_loop_closure_times_a_vanishing_factor_fails():
    model = cl.four_bar()
    phi = [cl.to_plain(model.outputs["phi_x"]), cl.to_plain(model.outputs["phi_y"])]
    th1 = sp.Symbol("theta1")
    for factor, where in ((th1 - 1, "theta1 = 57.3 deg"), (sp.cos(th1), "theta1 = 90 deg")):
        r = check.loop_closure([phi[0] * factor, phi[1]], model)
        assert r.status == "fail", r.text()
        assert "vanishes" in r.message and where in r.message, r.message
        J = sp.Matrix(phi).jacobian(sp.symbols("theta1:4"))
        r = check.constraint_jacobian(sp.Matrix([J[0, :] * factor, J[1, :]]), model)
        assert r.status == "fail" and "vanishes" in r.message, r.text()
    # a factor nonzero everywhere is the same closure
    assert check.loop_closure([phi[0] * (2 + sp.cos(th1)), phi[1]], model).status == "pass"
    J = sp.Matrix(phi).jacobian(sp.symbols("theta1:4"))
    assert check.constraint_jacobian(sp.Matrix([J[0, :] * (2 + sp.cos(th1)), J[1, :]]),
                                     model).status == "pass"
