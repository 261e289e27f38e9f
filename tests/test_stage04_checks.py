"""The stage-04 checks (course_lib/check/platform.py) and the platform provider's mistakes.

Every student answer here is derived in the test itself, by hand, the way a student would
(the loop closure of one leg, the law of cosines, differentiation of the closures), with each
mistake made in the derivation; the references are the library's numeric kinematics. The
reduced mass matrix is checked against the kinetic energy of every body of the model.
"""
import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me

import course_lib as cl
from course_lib.check import verdict
from course_lib.check.platform_dynamics import mass_matrix_reference
from course_lib.check.reference import reference
from course_lib.kinematics import parallel as pk
from course_lib.models import parallel
from course_lib.models.mutations import PROVIDERS, _provider_of
from course_lib.models.mutations.parallel_platform import platform_mutations
from stage04_answers import (A_PTS, B_PTS, L1, L2, PSI, ROT, TH, closure_forms,  # noqa: F401
                             jacobian_rows, leg_angle, leg_angle_acos_form, phi, platform_joint,
                             textbook_rows, x, y)  # tests/ is on sys.path

POSE = [0.02, 0.01, 0.2]


@pytest.fixture(scope="module")
def rrr():
    return cl.models.three_rrr()


@pytest.fixture(scope="module")
def prr():
    return cl.models.three_prr()


def check_ik(answer, model, **kw):
    return cl.check.leg_inverse_kinematics(answer, model, **kw)


# --- inverse kinematics of one leg -------------------------------------------------------------
@pytest.mark.parametrize("leg", [1, 2, 3])
@pytest.mark.parametrize("mode", [1, -1])
def test_leg_ik_right_answer_passes_each_leg_and_mode(rrr, leg, mode):
    assert check_ik(leg_angle(leg - 1, mode=mode), rrr, leg=leg, mode=mode).status == "pass"


def test_leg_ik_accepts_other_forms_and_whole_turns(rrr):
    assert check_ik(leg_angle_acos_form(), rrr).status == "pass"
    r = check_ik(leg_angle() - 4 * sp.pi, rrr)
    assert r.status == "pass" and "modulo 2 pi" in r.message
    assert check_ik(sp.Eq(sp.Symbol("theta1"), leg_angle()), rrr).status == "pass"
    assert check_ik(sp.Matrix([leg_angle()]), rrr).status == "pass"


@pytest.mark.parametrize("answer, key, words", [
    (lambda: leg_angle(mode=-1), "working_mode", "other working mode"),
    (lambda: leg_angle(rotated=False), "offset_unrotated", "without the platform's rotation"),
    (lambda: leg_angle(rotated=False, mode=-1), "offset_unrotated+working_mode",
     "and the other working mode"),
    (lambda: leg_angle() - sp.pi / 2, "angle_from_y_axis", "from the base y-axis"),
    (lambda: -leg_angle(), "angle_clockwise", "measured clockwise"),
    (lambda: sp.pi / 2 - leg_angle(), "angle_from_y_axis_clockwise", "compass bearing"),
    (lambda: leg_angle(direction=sp.atan), "atan_quadrant", "use atan2(dy, dx)"),
    (lambda: leg_angle(lengths=(L2, L1)), "lengths_swapped", "law of cosines"),
    (lambda: leg_angle().subs(L1, 0.2), "numbers", "you typed a number"),
])
def test_leg_ik_mistakes_are_diagnosed(rrr, answer, key, words):
    r = check_ik(answer(), rrr)
    assert r.status == "fail" and r.details["matched"] == key
    assert words in r.diagnosis
    assert r.message.startswith("your theta1 is not the model's at ")


def test_leg_ik_slider_of_the_3prr(prr):
    """rho: the slider at A + rho u on the guide, |B - (A + rho u)| = L2: a quadratic in rho."""
    rho, al = sp.Symbol("rho"), sp.Symbol("alpha1")
    u = sp.Matrix([sp.cos(al), sp.sin(al)])
    d = platform_joint(0) - sp.Matrix(A_PTS[0])
    far = d.dot(u) + sp.sqrt(d.dot(u)**2 - d.dot(d) + L2**2)
    quadratic = (rho**2 - 2 * rho * d.dot(u) + d.dot(d) - L2**2).subs(rho, far)
    at = {s: v for s, v in zip(sorted(quadratic.free_symbols, key=str),
                               np.linspace(0.05, 0.3, len(quadratic.free_symbols)), strict=True)}
    assert abs(complex(quadratic.subs(at).evalf())) < 1e-12
    assert check_ik(far, prr, mode=1).status == "pass"
    near = d.dot(u) - sp.sqrt(d.dot(u)**2 - d.dot(d) + L2**2)
    r = check_ik(near, prr, mode=1)
    assert r.details["matched"] == "working_mode" and "slider nearer" in r.diagnosis


@pytest.mark.parametrize("answer, kw, status, words", [
    (..., {}, "unanswered", "not answered yet"),
    (sp.Symbol("theta1") + x, {}, "invalid", "cannot contain joint coordinates"),
    (sp.Symbol("L3") * x, {}, "invalid", "`L3` is not a symbol of this question"),
    ([x, y], {}, "invalid", "is a single expression"),
    (x, {"leg": 4}, "invalid", "leg must be 1, 2 or 3"),
    (x, {"mode": 2}, "invalid", "working mode 2 does not exist"),
    (sp.acos(x + 5), {}, "invalid", "is not real at some poses"),
    (x, {"bogus": 1}, "invalid", "unknown option 'bogus'"),
])
def test_leg_ik_bad_input(rrr, answer, kw, status, words):
    r = check_ik(answer, rrr, **kw)
    assert r.status == status and words in r.message


def test_checks_refuse_a_model_that_is_no_platform():
    r = check_ik(x, cl.single_pendulum())
    assert r.status == "invalid" and "parallel platform" in r.message


# --- Jacobians A and B ---------------------------------------------------------------------------
def test_jacobians_by_hand_agree_with_finite_differences(rrr):
    """The hand A and B (as evaluated by the check) against central differences of the closure."""
    A, B = jacobian_rows(squared=True)
    g = parallel.geometry(rrr)
    pose = np.array(POSE)
    q = cl.kinematics.parallel.inverse_kinematics(g, pose)
    vals = {sp.Symbol(k): v for k, v in rrr.defaults().items()}
    vals.update({x: pose[0], y: pose[1], phi: pose[2], **dict(zip(TH, q, strict=True))})
    An = np.array(A.subs(vals), dtype=float)
    Bn = np.array(B.subs(vals), dtype=float)
    h = 1e-6

    def f(p, qq):
        C, r = g.circles(qq)
        e = g.platform_points(p) - C
        return np.sum(e * e, -1) - r**2
    dA = np.column_stack([(f(pose + h * e, q) - f(pose - h * e, q)) / (2 * h) for e in np.eye(3)])
    dB = -np.column_stack([(f(pose, q + h * e) - f(pose, q - h * e)) / (2 * h) for e in np.eye(3)])
    assert np.allclose(An, dA, atol=1e-6) and np.allclose(Bn, dB, atol=1e-6)


@pytest.mark.parametrize("which", ["A", "B"])
def test_jacobian_right_and_conventions(rrr, which):
    A, B = jacobian_rows()
    J = A if which == "A" else B
    assert cl.check.platform_jacobian(J, rrr, matrix=which).message == "correct."
    r = cl.check.platform_jacobian(-J, rrr, matrix=which)
    assert r.status == "pass" and "other sign convention" in r.message
    As, Bs = jacobian_rows(squared=True)
    r = cl.check.platform_jacobian(As if which == "A" else Bs, rrr, matrix=which)
    assert r.status == "pass" and "every row is 2*L2 times" in r.message
    assert r.details["factors"] == pytest.approx([2.0] * 3)


def test_jacobian_one_factor_per_leg(rrr):
    A, _ = jacobian_rows()
    mixed = sp.Matrix.vstack(A[0, :], -A[1, :], 3 * A[2, :])
    r = cl.check.platform_jacobian(mixed, rrr, matrix="A")
    assert r.status == "pass"
    assert "row 1 is the library's with the other sign; row 2 is the library's times 3" in \
        r.message


@pytest.mark.parametrize("make, which, key, words", [
    (lambda A, B: B, "A", "jacobians_swapped", "Jacobians A and B swapped"),
    (lambda A, B: A, "B", "jacobians_swapped", "inverse velocity map is q' = B^-1 A x'"),
    (lambda A, B: jacobian_rows(rotated=False)[0], "A", "moment_arm_unrotated",
     "not rotated by phi"),
    (lambda A, B: A.T, "A", "transposed", "One row per leg"),
    (lambda A, B: B.subs(L1, 0.2), "B", "numbers", "you typed a number"),
])
def test_jacobian_mistakes_are_diagnosed(rrr, make, which, key, words):
    r = cl.check.platform_jacobian(make(*jacobian_rows()), rrr, matrix=which)
    assert r.status == "fail" and r.details["matched"] == key and words in r.diagnosis
    assert "also when each row may carry a factor of its own" in r.message


@pytest.mark.parametrize("answer, kw, words", [
    (sp.eye(2), {}, "must be 3x3 (one row per leg, one column per platform coordinate"),
    (sp.eye(3) * sp.Symbol("theta1_dot"), {}, "did you mean `theta1`?"),
    (sp.eye(3), {"matrix": "C"}, "matrix must be \"A\""),
])
def test_jacobian_bad_input(rrr, answer, kw, words):
    r = cl.check.platform_jacobian(answer, rrr, **kw)
    assert r.status == "invalid" and words in r.message


# --- the mass matrix reduced to the platform pose ------------------------------------------------
def kinetic_energy_at(model, pose, twist):
    """T of every body of the model at the consistent state of a pose and twist."""
    x0 = parallel.state(model, pose, twist)
    t = me.dynamicsymbols._t
    T = model.derived["kinetic_energy"]()
    rates = {q.diff(t): v for q, v in zip(model.q, x0[9:], strict=True)}
    coords = {q: v for q, v in zip(model.q, x0[:9], strict=True)}
    params = {sp.Symbol(k): v for k, v in model.defaults().items()}
    return float(T.subs(rates).subs(coords).subs(params))


@pytest.mark.parametrize("builder", [cl.models.three_rrr, cl.models.three_prr,
                                     cl.models.three_rpr])
def test_reduced_mass_matrix_gives_the_kinetic_energy_of_every_body(builder):
    model = builder()
    pose = [0.01, -0.02, 0.15]
    Mx = mass_matrix_reference(reference(model), pose=pose, mode=(1, 1, 1))
    rng = np.random.default_rng(4)
    for _ in range(3):
        twist = rng.normal(size=3) * [0.1, 0.1, 1.0]
        assert 0.5 * twist @ Mx @ twist == pytest.approx(kinetic_energy_at(model, pose, twist),
                                                         rel=1e-10)
    assert cl.check.platform_mass_matrix(Mx, model, pose=pose).status == "pass"


def test_mass_matrix_mistakes_are_diagnosed(rrr):
    ref = reference(rrr)
    p = rrr.defaults()
    at = lambda **kw: mass_matrix_reference(ref, pose=POSE, mode=(1, 1, 1), **kw)  # noqa: E731
    cases = [(np.diag([p["mp"], p["mp"], p["Ip"]]), "legs_massless", "only the platform has mass"),
             (at(values={"I1": 0, "I2": 0}), "links_point_masses", "point masses"),
             (at(values={"Ip": 0}), "platform_inertia_missing", "Ip is left out"),
             (at(swapped=True), "jacobians_swapped", "Jacobians A and B swapped"),
             (at(space="actuated"), "space", "M_q = J^T M_x J")]
    for answer, key, words in cases:
        r = cl.check.platform_mass_matrix(answer, rrr)
        assert r.status == "fail" and r.details["matched"] == key and words in r.diagnosis, key
    r = cl.check.platform_mass_matrix(at(space="actuated"), rrr, space="actuated")
    assert r.status == "pass"
    r = cl.check.platform_mass_matrix(at(values={"Ip": 0}), rrr)
    assert "entry M[2, 2] differs" in r.message


@pytest.mark.parametrize("answer, kw, words", [
    (np.eye(2), {}, "must be 3x3 (one row and one column per rate: x', y', phi')"),
    (np.eye(3), {"space": "joint"}, "space must be \"platform\""),
    (np.eye(3), {"pose": [5.0, 0.0, 0.0]}, "is not one the platform can take"),
])
def test_mass_matrix_bad_input(rrr, answer, kw, words):
    r = cl.check.platform_mass_matrix(answer, rrr, **kw)
    assert r.status == "invalid" and words in r.message


# --- the grader's path and the provider -----------------------------------------------------------
def test_grader_verdict_equals_the_notebook_check(rrr):
    spec = {"builder": "three_rrr", "options": {"gravity": False}}
    for kind, answer, opts in [("leg_inverse_kinematics", leg_angle(mode=-1), {"mode": 1}),
                               ("platform_jacobian", jacobian_rows()[1], {"matrix": "A"})]:
        seen = cl.check.KINDS and getattr(cl.check, kind)(answer, rrr, **opts)
        graded = verdict(kind, answer, spec, **opts)
        assert (seen.status, seen.message, seen.diagnosis) == \
            (graded.status, graded.message, graded.diagnosis)


def test_provider_declares_its_families_and_its_mass_mistakes(rrr):
    """The provider's entry and its mutations (the full catalogue of a platform costs tens of
    seconds to derive, so the catalogue's call is checked through the family -> provider map)."""
    families = PROVIDERS["parallel_platform"]["families"]
    assert {"working_mode", "offset_unrotated", "jacobians_swapped", "legs_massless"} <= \
        set(families)
    found = {m.key: m for m in platform_mutations(None, rrr)}
    assert found["legs_massless"].subs == {n: 0 for n in ("m1", "m2", "I1", "I2")}
    assert _provider_of("legs_massless") == "parallel_platform"
    assert platform_mutations(None, cl.double_pendulum()) == []


# --- the angle of the parallel singularity (the faulty step's measured quantity) ----------------
def test_singular_angle_is_where_the_distal_lines_meet(rrr):
    """At the reference angle the three distal links' lines are concurrent (checked here with
    the lines' intersection, not det A), and the check accepts it."""
    from course_lib.platform_dynamics import singular_rotation
    g = parallel.geometry(rrr)
    phi_s = singular_rotation(g)
    pose = np.array([0.0, 0.0, phi_s])
    pts = cl.kinematics.parallel.leg_points(g, pose, cl.kinematics.parallel.inverse_kinematics(g, pose))
    C, B = pts["C"], pts["B"]

    def meet(i, j):   # intersection of the lines C_i B_i and C_j B_j
        d1, d2 = B[i] - C[i], B[j] - C[j]
        s = np.linalg.solve(np.column_stack([d1, -d2]), C[j] - C[i])
        return C[i] + s[0] * d1
    assert np.linalg.norm(meet(0, 1) - meet(0, 2)) < 1e-8
    assert cl.check.singular_angle(phi_s + 5e-4, rrr).status == "pass"


@pytest.mark.parametrize("answer, status, matched, words", [
    (-28.956, "fail", "degrees", "in degrees"),
    (0.50536, "fail", "direction", "wrong direction"),
    (-0.3, "fail", None, "off by more than 0.001 rad"),
    ("-0.5", "invalid", None, "text"),
    (sp.Symbol("phi"), "invalid", None, "it contains phi"),
    ([-0.5, 0.1], "invalid", None, "one number"),
])
def test_singular_angle_answers(rrr, answer, status, matched, words):
    r = cl.check.singular_angle(answer, rrr)
    assert r.status == status and r.details.get("matched") == matched
    assert words in (r.diagnosis or r.message)


# --- one leg's loop closure -----------------------------------------------------------------------
@pytest.mark.parametrize("form", ["squared", "distance", "vector"])
@pytest.mark.parametrize("leg", [1, 3])
def test_leg_closure_forms_pass_and_unrotated_is_diagnosed(rrr, form, leg):
    assert cl.check.leg_closure(closure_forms(leg - 1)[form], rrr, leg=leg).status == "pass"
    r = cl.check.leg_closure(closure_forms(leg - 1, rotated=False)[form], rrr, leg=leg)
    assert r.status == "fail" and r.details["matched"] == "offset_unrotated"
    assert f"does not vanish where leg {leg} is assembled" in r.message


@pytest.mark.parametrize("answer, words", [
    (sp.S(0), "it is an identity, not a constraint"),
    (sp.Matrix([x, y, phi]), "one equation (a distance) or two"),
    (closure_forms()["squared"] + sp.Symbol("L3"), "`L3` is not a symbol of this question"),
])
def test_leg_closure_bad_input(rrr, answer, words):
    r = cl.check.leg_closure(answer, rrr)
    assert r.status == "invalid" and words in r.message


BAD = {"placeholder": ..., "None": None, "text": "theta1", "bool": True, "dict": {"a": 1},
       "set": {1}, "function": lambda v: v, "nan": sp.nan, "oo": sp.oo, "imaginary": sp.I * x,
       "relational": x > 1, "Integral": sp.Integral(x, x), "MatrixSymbol": sp.MatrixSymbol("M", 3, 3),
       "3-d array": np.zeros((2, 2, 2)), "f(t)": sp.Function("f")(sp.Symbol("t")),
       "empty list": [], "complex": 1 + 2j}


@pytest.mark.parametrize("kind", ["leg_closure", "leg_inverse_kinematics", "platform_jacobian",
                                  "platform_mass_matrix", "singular_angle"])
def test_no_traceback_on_the_platform(rrr, kind):
    for label, answer in BAD.items():
        r = getattr(cl.check, kind)(answer, rrr)
        assert r.status in ("invalid", "unanswered", "fail"), (kind, label, r.message)
        assert "Please tell your instructor" not in r.message, (kind, label, r.message)
        if label == "placeholder":
            assert r.status == "unanswered"
        if label == "text":
            assert "text" in r.message, (kind, r.message)


# --- soundness (issue 18): a closure holds in every working mode; any consistent row factor -----
def test_inverse_kinematics_of_one_working_mode_is_no_loop_closure(rrr):
    """theta1 - IK(+1) vanishes where leg 1 is assembled with its elbow left, not right."""
    for mode in (1, -1):
        r = cl.check.leg_closure(TH[0] - leg_angle(0, mode=mode), rrr, leg=1)
        assert r.status == "fail", r.message
        assert r.details["matched"] == "one_working_mode"
        assert f"working mode {mode:+d} only" in r.diagnosis


def test_the_closure_of_another_leg_is_named(rrr):
    r = cl.check.leg_closure(closure_forms(1)["squared"], rrr, leg=1)
    assert r.status == "fail" and r.details["matched"] == "other_leg"
    assert "closure of leg 2, not of leg 1" in r.diagnosis
    assert "identity" not in r.message + (r.diagnosis or "")


@pytest.mark.parametrize("name, factor, words", [
    ("half squared closure", sp.Rational(1, 2), "every row is L2 times the library's"),
    ("3 x squared closure", 3, "every row is 6*L2 times the library's"),
    ("squared closure / 4", sp.Rational(1, 4), "every row is 0.5*L2 times the library's"),
])
def test_any_consistent_constant_row_factor_passes(rrr, name, factor, words):
    As, Bs = jacobian_rows(squared=True)
    for J, which in ((factor * As, "A"), (factor * Bs, "B")):
        r = cl.check.platform_jacobian(J, rrr, matrix=which)
        assert r.status == "pass", (name, which, r.message)
        assert words in r.message, r.message
    r = cl.check.platform_jacobian((factor * As, factor * Bs), rrr, matrix="B")
    assert r.status == "pass" and words in r.message


def test_the_textbook_form_of_a_passes(rrr):
    r = cl.check.platform_jacobian(textbook_rows(), rrr, matrix="A")
    assert r.status == "pass", r.message
    assert "every row is L2 times the library's" in r.message


def test_factors_that_differ_between_a_and_b_fail(rrr):
    A, B = jacobian_rows()
    As, Bs = jacobian_rows(squared=True)
    for pair, which in (((As, B), "B"), ((A, Bs), "B"), ((As, B), "A")):
        r = cl.check.platform_jacobian(pair, rrr, matrix=which)
        assert r.status == "fail", r.message
        assert r.details["matched"] == "factors_differ"
        assert "the same factor" in r.diagnosis and "row 0" in r.diagnosis
    assert cl.check.platform_jacobian((A, B), rrr, matrix="B").message == "correct."


@pytest.mark.parametrize("factor", [x, sp.sin(phi), phi**2, x**2 + y**2])
def test_a_row_factor_that_vanishes_in_the_workspace_fails(rrr, factor):
    A, B = jacobian_rows()
    scaled = sp.Matrix.vstack(factor * A[0, :], A[1, :], A[2, :])
    r = cl.check.platform_jacobian(scaled, rrr, matrix="A")
    assert r.status == "fail", r.message
    assert r.details["matched"] == "factor_vanishes"
    assert "row 0" in r.diagnosis.lower() and "vanishes" in r.diagnosis


def test_the_solution_checks_b_with_the_pair_so_that_factors_are_compared():
    from pathlib import Path

    import nbformat

    from course_lib.grading.assignment import scan_checks
    nb = nbformat.read(Path(__file__).resolve().parents[1] / "solutions" /
                       "04_parallel_platforms.ipynb", as_version=4)
    sites = {s["id"]: s for s in scan_checks(nb)}
    assert sites["B"]["answer"] == "(A, B)" and sites["A"]["answer"] == "A"


# --- questions 6-8 (issue 20 item 1, issue 19 item 4): assembly mode, serial singularity, free
# response; each answer derived here independently of the check's code -------------------------
pd = cl.platform_dynamics
Q_LOCKED = [-0.932, 0.8296, -2.8781]


def _fk_by_hand(g, q):
    """Every pose at ``q`` by a scan in phi and a solve of the two legs' circles (no library FK):
    for each phi, B_1 and B_2 on their circles about the elbows fix the centre; leg 3's miss is
    zero at an assembly mode."""
    from scipy import optimize
    pk_ = pk
    C, r = pk_.leg_points(g, [0, 0, 0], np.asarray(q))["C"], g.distal

    def centre(phi):
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        b = g.platform @ R.T
        sols = []
        for guess in ([0.05, 0.0], [-0.05, 0.0], [0.0, 0.05], [0.0, -0.05]):
            f = lambda p: [np.hypot(*(p + b[k] - C[k])) - r[k] for k in (0, 1)]  # noqa: E731
            s = optimize.fsolve(f, guess, full_output=True)
            if s[2] == 1:
                sols.append((s[0], np.hypot(*(s[0] + b[2] - C[2])) - r[2]))
        return sols
    found = []
    for angle in np.linspace(-np.pi, np.pi, 721):
        for p, miss in centre(angle):
            if abs(miss) < 2e-3:
                found.append([*p, angle])
    return np.array(found)


def test_assembly_mode_passes_the_clockwise_mode_and_names_the_other():
    model = cl.models.three_rrr()
    g = cl.models.parallel.geometry(model)
    fk = pk.forward_kinematics(g, Q_LOCKED)
    by_hand = _fk_by_hand(g, Q_LOCKED)
    cw = fk.poses[np.argmin(fk.poses[:, 2])]
    assert np.min(np.abs(by_hand[:, 2] - cw[2])) < 0.02     # the scan finds it too
    opts = dict(q=Q_LOCKED, mode=[1, 1, 1], turned="clockwise")
    assert cl.check.assembly_mode(np.round(cw, 4), model, **opts).status == "pass"
    other = cl.check.assembly_mode(fk.poses[np.argmax(fk.poses[:, 2])], model, **opts)
    assert other.status == "fail" and other.details["matched"] == "other_assembly_mode"
    assert "counter-clockwise" in other.diagnosis
    deg = cl.check.assembly_mode([cw[0], cw[1], np.degrees(cw[2])], model, **opts)
    assert deg.details["matched"] == "degrees"
    off = cl.check.assembly_mode(cw + [0.003, 0, 0], model, **opts)
    assert off.status == "fail" and "mm" in off.message and off.diagnosis is None


@pytest.mark.parametrize("answer, words", [
    ("pose", "is text"), ([0.1, 0.2], "three numbers"), ([[0.0, 0.0, 0.0]] * 2, "three numbers")])
def test_assembly_mode_refuses_bad_answers(answer, words):
    r = cl.check.assembly_mode(answer, cl.models.three_rrr(), q=Q_LOCKED, mode=[1, 1, 1],
                               turned="clockwise")
    assert r.status == "invalid" and words in r.message, r.message


def test_assembly_mode_refuses_an_ambiguous_question():
    r = cl.check.assembly_mode([0, 0, 0], cl.models.three_rrr(), q=Q_LOCKED, mode=[1, 1, 1])
    assert r.status == "invalid" and "names 2 of the 2 assembly modes" in r.message
    r = cl.check.assembly_mode([0, 0, 0], cl.models.three_rrr(), q=Q_LOCKED, turned="sideways")
    assert r.status == "invalid" and "turned must be" in r.message


def _stretched(g, leg, phi=0.0):
    i = leg - 1
    u = -g.base[i] / np.linalg.norm(g.base[i])
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    return np.array([*(g.base[i] + (g.proximal[i] + g.distal[i]) * u - R @ g.platform[i]), phi])


def test_serial_singularity_passes_a_stretched_leg_and_says_how_far_a_near_one_is():
    model = cl.models.three_rrr()
    g = cl.models.parallel.geometry(model)
    pose = _stretched(g, 2, phi=0.1)
    s = pk.singularity(g, pose)
    assert s.kind in ("serial", "combined") and 1 in s.serial_legs     # det B = 0 there (0-based)
    assert cl.check.serial_singularity(pose, model, leg=2).status == "pass"
    u = -g.base[1] / np.linalg.norm(g.base[1])
    near = cl.check.serial_singularity(pose - [*(5e-4 * u), 0.0], model, leg=2)
    assert near.status == "fail" and "0.5 mm short of stretched" in near.message
    assert "elbow is still bent by" in near.message
    beyond = cl.check.serial_singularity(pose + [*(5e-4 * u), 0.0], model, leg=2)
    assert "beyond its reach" in beyond.message
    wrong_leg = cl.check.serial_singularity(_stretched(g, 1), model, leg=2)
    assert wrong_leg.details["matched"] == "other_leg"
    deg = cl.check.serial_singularity([*pose[:2], np.degrees(0.1)], model, leg=2)
    assert deg.details["matched"] == "degrees"


def test_serial_singularity_refuses_bad_questions_and_other_platforms():
    model = cl.models.three_rrr()
    assert "legs are 1, 2, 3" in cl.check.serial_singularity([0, 0, 0], model, leg=4).message
    assert "stretched" in cl.check.serial_singularity([0, 0, 0], model, how="bent").message
    r = cl.check.serial_singularity([0, 0, 0], cl.models.three_prr())
    assert r.status == "invalid" and "3-RRR" in r.message


def test_free_response_time_is_stable_over_solver_settings_and_far_from_the_wrong_runs():
    """The tolerance of question t_close (rtol 1e-3) against the simulation's own accuracy: the
    stopping time over rtol 1e-6..1e-10 and max_step 1e-3..2e-4 spreads by far less, and every
    diagnosed wrong run lies far outside."""
    from course_lib.check.platform_dynamics import free_response_time
    model = cl.models.three_rrr()
    dyn = pd.dynamics(model)
    p = dyn.params(Ip=0.0015)
    times = [dyn.free_response([0.4] * 3, 5.0, p=p, rtol=rt, atol=rt * 1e-2, max_step=ms).t_stop
             for rt, ms in ((1e-6, 1e-3), (1e-8, 1e-3), (1e-10, 1e-3), (1e-8, 2e-4))]
    assert np.ptp(times) < 1e-6 * np.mean(times)
    ref = free_response_time(model, {**model.defaults(), "Ip": 0.0015}, amplitude=0.4)
    assert ref == pytest.approx(np.mean(times), rel=1e-6)
    wrong = [free_response_time(model, model.defaults(), amplitude=0.4),
             free_response_time(model, model.defaults(), amplitude=-0.5),
             free_response_time(model, {**model.defaults(), "Ip": 0.0015}, amplitude=-0.5)]
    assert min(abs(w - ref) / ref for w in wrong) > 0.03
    free = dyn.free_response([0.4] * 3, 5.0, p=p, rtol=1e-8, atol=1e-10, max_step=1e-3)
    assert free.stopped == "parallel"


def test_free_response_time_refuses_other_models_and_a_missing_torque():
    r = cl.check.quantity(0.1, cl.models.three_prr(), name="free_response_time", amplitude=0.4)
    assert r.status == "invalid" and "3-RRR" in r.message
    r = cl.check.quantity(0.1, cl.models.three_rrr(), name="free_response_time")
    assert r.status == "invalid" and "amplitude" in r.message
