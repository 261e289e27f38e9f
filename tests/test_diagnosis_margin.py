"""Diagnoses with a margin (issue 18): a cause is named only when the answer matches it clearly
better than every other candidate, never a quantity whose own check passed, and the mistakes
that were blamed on the wrong thing are named for what they are.

Each test here reproduces a defect of the issue (it failed before the fix); the property tests
at the end generate each mutation's answer on a few models and check the margin rule.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib.check import clear
from course_lib.check.analysis import quantity_value, resolve

S = sp.Symbol


@pytest.fixture(autouse=True)
def _empty_registry():
    clear()
    yield
    clear()


@pytest.fixture(scope="module")
def single():
    return cl.single_pendulum()


@pytest.fixture(scope="module")
def double():
    return cl.double_pendulum()


def _period(model, **options):
    return quantity_value(model, resolve({"name": "period", **options}))


# --- the rule itself ---------------------------------------------------------------------------
def test_number_match_needs_a_margin():
    from course_lib.check.diagnose import MARGIN, SEPARATION, number_match
    assert number_match(1.0, [1.0, 1.5], rtol=1e-3) == (0, [0])
    # a second candidate inside the tolerance: nothing named
    assert number_match(1.0, [1.0, 1.0006], rtol=1e-3)[0] is None
    # the model's own value too close: nothing named
    assert number_match(1.0, [1.0], rtol=0.05, expected=1.09)[0] is None
    assert number_match(1.0, [1.0], rtol=0.05, expected=1.0 + 0.05 * SEPARATION * 1.2)[0] == 0
    # equal values are one candidate, told together
    assert number_match(2.0, [2.0, 2.0 * (1 + 1e-12)], rtol=1e-3) == (0, [0, 1])
    # a match at 0.5 tolerances with another candidate 3 tolerances away: not MARGIN times
    assert MARGIN * 0.5 > 3
    assert number_match(1.0005, [1.0, 1.003], rtol=1e-3)[0] is None


# --- defect 2: only I2 set to 0 -> "link 1 is a point mass at its end" (0.06 % coincidence) -----
def test_a_numeric_coincidence_names_no_cause(double):
    point = {"I1": 0.0, "I2": 0.0}
    value = _period(double, parameters={"I2": 0.0})        # I1 left at its default
    r = cl.check.quantity(value, double, name="period", parameters=point)
    assert r.status == "fail"
    assert r.diagnosis is None or "point mass" not in r.diagnosis, r.diagnosis
    assert "point_mass[1]" in r.details.get("ambiguous", [])


def test_a_parameter_left_at_its_default_is_named(double):
    value = _period(double, parameters={"I1": 0.0})        # I2 left at its default
    r = cl.check.quantity(value, double, name="period", parameters={"I1": 0.0, "I2": 0.0})
    assert r.details["matched"] == "parameter_default[I2]"
    assert "I2 = 0.0075, the model's default, instead of I2 = 0" in r.diagnosis


# --- defect 5: parameters={"I": 0} and "the link ... has a rotational inertia I" ---------------
def test_question_parameters_make_the_explanation_true(single):
    amp = float(np.radians(60))
    options = {"name": "period", "amplitude": amp, "parameters": {"I": 0.0}}
    at_end = _period(single, amplitude=amp, parameters={"I": 0.0, "a": single.defaults()["L"]})
    r = cl.check.quantity(at_end, single, **options)
    assert r.details["matched"] == "point_mass[1]"
    assert "rotational inertia I about it" not in r.diagnosis
    assert "This question sets I = 0 itself" in r.diagnosis and "a (" in r.diagnosis
    # the compound period where the point mass is asked: the question's I = 0 not put in
    compound = _period(single, amplitude=amp)
    r = cl.check.quantity(compound, single, **options)
    assert r.details["matched"] == "parameter_default[I]"
    assert "compound link" not in (r.diagnosis or "")


# --- defect 4: stage 03 Q9 drift 1.0e-3 -> "the crossed branch's value" --------------------------
@pytest.fixture(scope="module")
def four_bar():
    return cl.four_bar()


DRIFT = {"name": "drift", "theta1": float(np.radians(60)), "duration": 20.0, "rtol": 0.05}


def test_branches_closer_than_the_margin_are_not_named(four_bar):
    r = cl.check.loop_quantity(1.0e-3, four_bar, **DRIFT)
    assert r.status == "fail"
    assert r.diagnosis is None, r.diagnosis
    assert "matched" not in r.details


def test_the_other_branch_far_enough_is_still_named(four_bar):
    from course_lib import four_bar_dynamics as fbd
    hold = float(fbd.holding_torque(four_bar, 1.0, branch="crossed")[0])
    r = cl.check.loop_quantity(hold, four_bar, name="holding_torque", theta1=1.0)
    assert r.details["matched"] == "wrong_branch"


# --- defect 1: Q on the left-hand side, d/dt dL/dq' + dL/dq, and a V that passed ----------------
t = S("t")
th = sp.Function("theta")(t)
m, a, g, I, b = sp.symbols("m a g I b")
T1 = (I + m * a**2) * th.diff(t)**2 / 2
V1 = -m * g * a * sp.cos(th)
LAG = T1 - V1
DDT = LAG.diff(th.diff(t)).diff(t)
DQ = LAG.diff(th)
Q1 = sp.Function("tau")(t) - b * th.diff(t)


@pytest.fixture(scope="module")
def driven():
    return cl.single_pendulum(friction=True, torque=True)


def test_q_on_the_left_is_named_as_such(driven):
    r = cl.check.equations(sp.Eq(DDT - DQ + Q1, 0), driven)
    assert r.status == "fail"
    assert r.details["matched"] == "generalized_force_sign", r.diagnosis
    assert "gravity" not in r.diagnosis


def test_a_passed_v_is_not_blamed(single, driven):
    assert cl.check.potential_energy(V1, single, question="V").status == "pass"
    for answer, model in ((sp.Eq(DDT + DQ, 0), single), (sp.Eq(DDT + DQ, Q1), driven)):
        r = cl.check.equations(answer, model, question="eom")
        assert r.details["matched"] == "lagrange_sign", r.diagnosis
        assert "gravity acts the wrong way" not in r.diagnosis
        assert "grow upwards" not in r.diagnosis
    # without the passed V, the classic reading stays first (and the other is mentioned)
    clear()
    r = cl.check.equations(sp.Eq(DDT + DQ, 0), single)
    assert r.details["matched"] == "gravity_sign" and "lagrange_sign" in r.details["also_matches"]


def test_the_grader_keeps_what_passed_before(single):
    import json

    from course_lib.grading import _export
    from course_lib.grading.assignment import Question
    from course_lib.grading.execute import Exported
    from course_lib.grading.verdict import judge_all
    spec = cl.check.model_spec(single)
    seen_v = cl.check.potential_energy(V1, single, question="V", points=1)
    seen = cl.check.equations(sp.Eq(DDT + DQ, 0), single, question="eom", points=3)
    questions = [Question(id="V", kind="potential_energy", points=1.0, hidden=False,
                          answer="V", model=spec, options={}),
                 Question(id="eom", kind="equations", points=3.0, hidden=False,
                          answer="eom", model=spec, options={})]
    values = {name: Exported(key=name, data=json.loads(json.dumps(_export.encode(x))),
                             where="check cell")
              for name, x in (("V", V1), ("eom", sp.Eq(DDT + DQ, 0)))}
    graded = judge_all(questions, values)
    assert [v.status for v in graded] == [seen_v.status, seen.status]
    assert graded[1].diagnosis == seen.diagnosis and "lagrange" in seen.details["matched"]


# --- defect 3: the mistakes of forming C are named, not a Steiner term or T ----------------------
def _coriolis_answers():
    m2, L1, a2, th2, t1d, t2d = sp.symbols("m2 L1 a2 theta2 theta1_dot theta2_dot")
    th1 = S("theta1")
    h = m2 * L1 * a2 * sp.sin(th2)
    C = sp.Matrix([[-h * t2d, -h * (t1d + t2d)], [h * t1d, 0]])
    c2 = sp.cos(th2)
    I1, I2, m1, a1 = sp.symbols("I1 I2 m1 a1")
    M = sp.Matrix([[I1 + I2 + m1 * a1**2 + m2 * (L1**2 + a2**2 + 2 * L1 * a2 * c2),
                    I2 + m2 * (a2**2 + L1 * a2 * c2)],
                   [I2 + m2 * (a2**2 + L1 * a2 * c2), I2 + m2 * a2**2]])
    Mdot = M.applyfunc(lambda e: e.diff(th1) * t1d + e.diff(th2) * t2d)
    return {"transposed": C.T, "zero": sp.zeros(2), "mdot": Mdot, "mdot_half": Mdot / 2,
            "double": 2 * C}


@pytest.mark.parametrize("form", ["transposed", "zero", "mdot", "mdot_half", "double"])
def test_the_mistakes_of_forming_c_are_named(double, form):
    r = cl.check.coriolis(_coriolis_answers()[form], double)
    assert r.status == "fail"
    assert r.details["matched"] == f"coriolis_form:{form}", r.diagnosis
    for wrong in ("Steiner", "kinetic energy", "coupling terms"):
        assert wrong not in r.diagnosis


# --- defect 6: stage 05 -- a missing inertia term, the permuted state, A transposed ------------
@pytest.fixture(scope="module")
def furuta_hand():
    import test_stage05_as_seen as s5   # the hand derivations of stage 05 (tests/ on sys.path)
    s5.derive()                          # built on first use (tests/corpus.py), not at import
    return s5


@pytest.mark.parametrize("name, key", [("J_m", "rotor_inertia_missing"),
                                       ("J2zz", "inertia_moment_missing[2,zz]")])
def test_a_missing_inertia_term_is_not_numbers(furuta_hand, name, key):
    model = furuta_hand.gas.model("furuta", furuta_hand.MODELS)
    T = furuta_hand.T.subs(S(name), 0)
    for check, answer in ((cl.check.kinetic_energy, T),
                          (cl.check.mass_matrix, furuta_hand.mass_matrix(T))):
        r = check(answer, model)
        assert r.status == "fail"
        assert "numbers" not in r.diagnosis, r.diagnosis
        assert r.details["matched"] == key, r.diagnosis
        assert f"{name} = 0" in r.diagnosis


def test_the_permuted_state_and_the_transpose_are_named(furuta_hand):
    model = furuta_hand.gas.model("furuta", furuta_hand.MODELS)
    A, B = furuta_hand.A_up, furuta_hand.B_up
    P = sp.Matrix([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    r = cl.check.linearization((P * A * P, P * B), model, **furuta_hand.UP)
    assert r.details["matched"] == "lin:order[1,0]", r.diagnosis
    assert "(theta2, theta1, theta2_dot, theta1_dot)" in r.diagnosis
    assert "no gravity" not in r.diagnosis
    r = cl.check.linearization((A.T, B), model, **furuta_hand.UP)
    assert r.details["matched"] == "lin:transposed", r.diagnosis
    assert "ordered" not in r.diagnosis


# --- the property: each mutation's answer names that mutation, or nothing ------------------------
_PROPERTY_MODELS = {"single": lambda: cl.single_pendulum(), "double": lambda: cl.double_pendulum(),
                    "furuta": lambda: cl.furuta_pendulum()}
_BUILT: dict = {}


def _model(key):
    if key not in _BUILT:
        _BUILT[key] = _PROPERTY_MODELS[key]()
    return _BUILT[key]


def _substitutions(model):
    """The parameter-substitution mutations of the model's catalogue (an answer of each is the
    model's expression with the substitution made, exactly as a student's would be)."""
    from course_lib.check.reference import reference
    ref = reference(model)
    names = set(ref.parameters)
    return ref, [m for m in ref.catalogue()
                 if m.subs and not m.piece_subs and not m.transform and not m.source
                 and set(m.subs) <= names]


def _expression(model, kind):
    eom = model.eom
    return {"mass_matrix": lambda: cl.to_plain(eom.mass_matrix),
            "kinetic_energy": lambda: cl.to_plain(model.kinetic_energy),
            "forcing": lambda: cl.to_plain(eom.forcing)}[kind]()


def _named(result):
    if "matched" not in result.details:
        return []
    return [result.details["matched"], *result.details.get("also_matches", [])]


def _same_values(ref, kind, a, b):
    va, vb = ref.values(kind, a), ref.values(kind, b)
    return va is not None and vb is not None and np.allclose(va, vb, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("key", sorted(_PROPERTY_MODELS))
@pytest.mark.parametrize("kind", ["mass_matrix", "kinetic_energy", "forcing"])
def test_each_mutation_names_itself_or_nothing(key, kind):
    model = _model(key)
    ref, mutations = _substitutions(model)
    expr = _expression(model, kind)
    tried = 0
    for m in mutations:
        if kind not in m.kinds or _same_values(ref, kind, m, None):
            continue
        answer = expr.xreplace({S(k): v for k, v in m.subs.items()})
        r = getattr(cl.check, kind)(answer, model)
        assert r.status == "fail", (m.key, r.message)
        named = _named(r)
        tried += 1
        if not named:
            continue  # nothing named: another candidate was as close
        # what is named has the values of the answer's own mistake (the same model, told in
        # other words when the quantity cannot tell them apart), never another
        assert m.key in named or all(_same_values(ref, kind, m, n) for n in
                                     [c for c in ref.catalogue() if c.key == named[0]]), \
            (m.key, named, r.diagnosis)
    assert tried >= 3


@pytest.mark.parametrize("key, options", [
    ("single", {"name": "period", "amplitude": 1.0}),
    ("single", {"name": "period", "parameters": {"I": 0.0}}),
    ("double", {"name": "period"}),
    ("double", {"name": "period", "parameters": {"I1": 0.0, "I2": 0.0}}),
])
def test_numbers_name_their_mistake_or_nothing(key, options):
    from course_lib.check.analysis import alternatives
    from course_lib.check.diagnose import SEPARATION
    model = _model(key)
    ref, _ = _substitutions(model)
    spec = resolve(options)
    found = [(k, v) for k, _, v in alternatives(ref, spec) if v is not None]
    expected = quantity_value(model, spec)
    rtol = spec.rtol
    named_any = 0
    for k, v in found:
        if abs(v - expected) <= rtol * abs(expected):
            continue  # a "mistake" that changes nothing here
        r = cl.check.quantity(v, model, **options)
        assert r.status == "fail"
        if "matched" not in r.details:
            # nothing named: some other candidate (or the model's value) lies inside the margin
            others = [abs(v - w) / (rtol * abs(w)) for kk, w in found
                      if abs(w - v) > 1e-9 * abs(v)]
            others.append(abs(v - expected) / (rtol * abs(expected)))
            assert min(others) < SEPARATION, (k, r.details)
            continue
        named_any += 1
        named = r.details["matched"]
        w = dict(found)[named]
        assert abs(w - v) <= 1e-9 * abs(v), (k, named, v, w)      # the same value: a tie
        # and every other candidate is outside the margin
        for kk, ww in found:
            if abs(ww - v) > 1e-9 * abs(v):
                assert abs(v - ww) / (rtol * abs(ww)) >= SEPARATION, (k, kk)
    assert named_any >= 2


@pytest.mark.parametrize("key", ["single", "double"])
def test_a_passed_quantity_is_never_blamed_later(key):
    from course_lib.check.reference import reference
    model = _model(key)
    ref, mutations = _substitutions(model)
    V = cl.to_plain(model.potential_energy)
    T = cl.to_plain(model.kinetic_energy)
    forcing = cl.to_plain(model.eom.forcing)
    by_key = {c.key: c for c in ref.catalogue()}

    def changes(kind, k):
        c = by_key.get(k)
        if c is None or kind not in c.kinds:
            return False
        if kind == "potential_energy":
            a, b = ref.offset_values(kind, c), ref.offset_values(kind)
        else:
            a, b = ref.values(kind, c), ref.values(kind)
        return a is not None and not np.allclose(a, b, rtol=1e-9, atol=1e-12)
    blamed_before = 0
    for m in mutations:
        if "forcing" not in m.kinds or _same_values(ref, "forcing", m, None):
            continue
        answer = forcing.xreplace({S(k): v for k, v in m.subs.items()})
        clear()
        before = _named(cl.check.forcing(answer, model))
        blamed_before += any(changes("potential_energy", k) or changes("kinetic_energy", k)
                             for k in before)
        assert cl.check.potential_energy(V, model, question="V").status == "pass"
        assert cl.check.kinetic_energy(T, model, question="T").status == "pass"
        r = cl.check.forcing(answer, model, question="forcing")
        assert r.status == "fail"
        for k in _named(r):
            assert not changes("potential_energy", k), (m.key, k, r.diagnosis)
            assert not changes("kinetic_energy", k), (m.key, k, r.diagnosis)
    assert blamed_before >= 2   # without the passed checks, T and V would have been blamed
    assert reference(model) is ref


def test_a_quantity_checked_again_is_diagnosed_again(single):
    assert cl.check.potential_energy(V1, single, question="V").status == "pass"
    r = cl.check.potential_energy(-cl.to_plain(V1), single, question="V_again")
    assert r.details["matched"] == "gravity_sign", r.diagnosis


def test_a_number_is_not_vouched_for_by_a_passed_t(single):
    # stage 01 asks for the period of the faulty point-mass model after T passed: a number
    # from a simulation may come from another model than the student's own T
    assert cl.check.kinetic_energy(T1, single, question="T").status == "pass"
    amp = float(np.radians(60))
    point = _period(single, amplitude=amp, parameters={"I": 0.0})
    r = cl.check.quantity(point, single, name="period", amplitude=amp, question="period")
    assert r.details.get("matched") == "no_inertia[1]", r.diagnosis
