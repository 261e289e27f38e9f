"""Graded as seen, stage 04: the grade of an answer is the verdict the student saw in the notebook.

The questions of ``solutions/04_parallel_platforms.ipynb`` (loop closure, one leg's inverse
kinematics, A and B, the reduced mass matrix, the singular angle), answered in the forms students
give them and with the mistakes of the stage made in the derivation (tests/stage04_answers.py),
go through both paths, as in tests/test_graded_as_seen.py:

1. the in-notebook check, called as the notebook calls it (``question=``, ``points=``);
2. the answer exported by the grading kernel's code (:func:`course_lib.grading._export.encode`,
   through JSON), decoded and judged by the grader's :func:`course_lib.grading.verdict.judge` from
   the question built out of the REGISTRY record of path 1.

Status, score, message and diagnosis must be identical; every wrong answer's diagnosis is
asserted.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

import course_lib as cl
from corpus import Lazy, each_case  # noqa: E402  (tests/ is on sys.path)
import test_graded_as_seen as gas  # noqa: E402  (tests/ is on sys.path)
from course_lib.check.platform_dynamics import mass_matrix_reference
from course_lib.check.reference import reference
from stage04_answers import (L1, L2, TH, closure_forms, jacobian_rows, leg_angle,  # tests/ on path
                             leg_angle_acos_form, slider_B, slider_travel, textbook_rows, x)

MODEL = cl.models.three_rrr()
PRR = cl.models.three_prr()
POSE = [0.02, 0.01, 0.2]
PHI_S = -0.50536051
Q_LOCKED = [-0.932, 0.8296, -2.8781]       # question 6's motors
T_CLOSE = 0.10843715                       # question 8 (tests/test_stage04_checks.py measures it)


@dataclass
class Case:
    name: str
    kind: str
    answer: object
    status: str
    matched: str | None = None
    text: str | None = None
    options: dict | None = None
    model: object = None          # the 3-RRR unless given


def dynamic(expr):
    """The same expression in functions of time, as sympy.physics.mechanics writes it."""
    names = ["x", "y", "phi", "theta1", "theta2", "theta3", "psi1", "psi2", "psi3"]
    return cl.to_dynamic(expr, names)


def mass(**kw):
    return mass_matrix_reference(reference(MODEL), pose=POSE, mode=(1, 1, 1), **kw)


def corpus():
    sq, dist, vec = (closure_forms()[k] for k in ("squared", "distance", "vector"))
    cases = [
        Case("closure squared", "leg_closure", sq, "pass"),
        Case("closure distance", "leg_closure", dist, "pass"),
        Case("closure vector loop with psi1", "leg_closure", vec, "pass"),
        Case("closure vector as a list", "leg_closure", list(vec), "pass"),
        Case("closure as Eq", "leg_closure", sp.Eq(sp.expand(sq + L2**2), L2**2), "pass"),
        Case("closure expanded, functions of t", "leg_closure", dynamic(sp.expand(sq)), "pass"),
        Case("closure times -3", "leg_closure", -3 * sq, "pass"),
        Case("closure unrotated offset", "leg_closure", closure_forms(rotated=False)["squared"],
             "fail", "offset_unrotated", "without the platform's rotation"),
        Case("closure unrotated vector", "leg_closure", closure_forms(rotated=False)["vector"],
             "fail", "offset_unrotated"),
        Case("closure: the IK of mode +1", "leg_closure", TH[0] - leg_angle(), "fail",
             "one_working_mode", "in working mode +1 only"),
        Case("closure: the IK of mode -1", "leg_closure", TH[0] - leg_angle(mode=-1), "fail",
             "one_working_mode", "in working mode -1 only"),
        Case("closure of leg 2 for leg 1", "leg_closure", closure_forms(1)["squared"], "fail",
             "other_leg", "closure of leg 2, not of leg 1"),
        Case("closure times x", "leg_closure", x * sq, "fail", "factor_vanishes",
             "carries a factor that vanishes"),
        Case("closure plus leg 2's", "leg_closure", sq + closure_forms(1)["squared"], "fail",
             "legs_mixed", "changes when leg 2's joint moves"),
    ]
    ik = leg_angle()
    cases += [
        Case("IK atan2 + acos", "leg_inverse_kinematics", ik, "pass"),
        Case("IK from a cos + b sin = c", "leg_inverse_kinematics", leg_angle_acos_form(), "pass"),
        Case("IK plus a whole turn", "leg_inverse_kinematics", ik + 2 * sp.pi, "pass",
             text="modulo 2 pi"),
        Case("IK Eq(theta1, ...)", "leg_inverse_kinematics", sp.Eq(sp.Symbol("theta1"), ik),
             "pass"),
        Case("IK 1x1 Matrix", "leg_inverse_kinematics", sp.Matrix([[ik]]), "pass"),
        Case("IK one-item list", "leg_inverse_kinematics", [ik], "pass"),
        Case("IK functions of t", "leg_inverse_kinematics", dynamic(ik), "pass"),
        Case("IK leg 3, mode -1", "leg_inverse_kinematics", leg_angle(2, mode=-1), "pass",
             options={"leg": 3, "mode": -1}),
        Case("IK other working mode", "leg_inverse_kinematics", leg_angle(mode=-1), "fail",
             "working_mode", "other working mode"),
        Case("IK unrotated offset", "leg_inverse_kinematics", leg_angle(rotated=False), "fail",
             "offset_unrotated", "B_i = p + R(phi) b_i"),
        Case("IK from the y-axis", "leg_inverse_kinematics", ik - sp.pi / 2, "fail",
             "angle_from_y_axis"),
        Case("IK clockwise", "leg_inverse_kinematics", -ik, "fail", "angle_clockwise"),
        Case("IK atan for atan2", "leg_inverse_kinematics", leg_angle(direction=sp.atan), "fail",
             "atan_quadrant", "atan2"),
        Case("IK lengths swapped", "leg_inverse_kinematics", leg_angle(lengths=(L2, L1)), "fail",
             "lengths_swapped"),
        Case("IK typed L1", "leg_inverse_kinematics", ik.subs(L1, 0.2), "fail", "numbers"),
        Case("IK leg 1 for leg 2", "leg_inverse_kinematics", ik, "fail", None, "not the model's",
             options={"leg": 2}),
    ]
    A, B = jacobian_rows()
    As, Bs = jacobian_rows(squared=True)
    jA, jB = {"matrix": "A"}, {"matrix": "B"}
    cases += [
        Case("A with psi", "platform_jacobian", A, "pass", options=jA),
        Case("A squared closure", "platform_jacobian", As, "pass", text="2*L2", options=jA),
        Case("A other sign", "platform_jacobian", -A, "pass", text="other sign", options=jA),
        Case("A nested list", "platform_jacobian", A.tolist(), "pass", options=jA),
        Case("A numpy object array", "platform_jacobian", np.array(A.tolist(), dtype=object),
             "pass", options=jA),
        Case("A functions of t", "platform_jacobian", dynamic(As), "pass", options=jA),
        Case("B for A", "platform_jacobian", B, "fail", "jacobians_swapped", options=jA),
        Case("A arm unrotated", "platform_jacobian", jacobian_rows(rotated=False)[0], "fail",
             "moment_arm_unrotated", options=jA),
        Case("A transposed", "platform_jacobian", A.T, "fail", "transposed", options=jA),
        Case("B with psi", "platform_jacobian", B, "pass", options=jB),
        Case("B squared closure", "platform_jacobian", Bs, "pass", options=jB),
        Case("B = df/dq", "platform_jacobian", -B, "pass", text="A x' + B q' = 0", options=jB),
        Case("B diagonal list", "platform_jacobian", [[B[i, j] for j in range(3)] for i in range(3)],
             "pass", options=jB),
        Case("A for B", "platform_jacobian", A, "fail", "jacobians_swapped", options=jB),
        Case("B typed L1", "platform_jacobian", B.subs(L1, 0.2), "fail", "numbers", options=jB),
        Case("A half squared closure", "platform_jacobian", As / 2, "pass",
             text="every row is L2 times", options=jA),
        Case("A 3 x squared closure", "platform_jacobian", 3 * As, "pass",
             text="every row is 6*L2 times", options=jA),
        Case("A squared closure / 4", "platform_jacobian", As / 4, "pass",
             text="every row is 0.5*L2 times", options=jA),
        Case("A textbook (B_i - C_i)", "platform_jacobian", textbook_rows(), "pass",
             text="every row is L2 times", options=jA),
        Case("A row 0 times x", "platform_jacobian", sp.Matrix.vstack(x * A[0, :], A[1:, :]),
             "fail", "factor_vanishes", "row 0 of your A (leg 1)", options=jA),
        Case("B pair (A, B)", "platform_jacobian", (A, B), "pass", options=jB),
        Case("B pair squared", "platform_jacobian", (As, Bs), "pass",
             text="your A's rows carry the same factors", options=jB),
        Case("B pair as a dict", "platform_jacobian", {"A": As / 2, "B": Bs / 2}, "pass",
             options=jB),
        Case("B pair, B = df/dq", "platform_jacobian", (A, -B), "pass",
             text="A x' + B q' = 0", options=jB),
        Case("B pair, A squared and B not", "platform_jacobian", (As, B), "fail",
             "factors_differ", "different row factors", options=jB),
        Case("B pair, A not answered", "platform_jacobian", (..., B), "pass", options=jB),
        Case("B pair, B not answered", "platform_jacobian", (A, ...), "unanswered", None,
             "replace `...` by your B", options=jB),
        Case("B pair, neither answered", "platform_jacobian", (..., ...), "unanswered", None,
             "not answered yet", options=jB),
    ]
    p = MODEL.defaults()
    jM = {"pose": POSE, "mode": [1, 1, 1]}
    cases += [
        Case("Mx numpy", "platform_mass_matrix", mass(), "pass", options=jM),
        Case("Mx Matrix", "platform_mass_matrix", sp.Matrix(mass()), "pass", options=jM),
        Case("Mx nested list", "platform_mass_matrix", mass().tolist(), "pass", options=jM),
        Case("Mx platform only", "platform_mass_matrix", np.diag([p["mp"], p["mp"], p["Ip"]]),
             "fail", "legs_massless", "only the platform has mass", options=jM),
        Case("Mx point-mass links", "platform_mass_matrix", mass(values={"I1": 0, "I2": 0}),
             "fail", "links_point_masses", options=jM),
        Case("Mx no Ip", "platform_mass_matrix", mass(values={"Ip": 0}), "fail",
             "platform_inertia_missing", options=jM),
        Case("Mx with A and B swapped", "platform_mass_matrix", mass(swapped=True), "fail",
             "jacobians_swapped", options=jM),
        Case("Mq for Mx", "platform_mass_matrix", mass(space="actuated"), "fail", "space",
             options=jM),
    ]
    cases += [
        Case("phi_s float", "singular_angle", PHI_S, "pass"),
        Case("phi_s numpy", "singular_angle", np.float64(PHI_S), "pass"),
        Case("phi_s sympy Float", "singular_angle", sp.Float(PHI_S), "pass"),
        Case("phi_s degrees", "singular_angle", float(np.degrees(PHI_S)), "fail", "degrees"),
        Case("phi_s direction", "singular_angle", -PHI_S, "fail", "direction"),
        Case("phi_s end of the plan", "singular_angle", -0.65, "fail", None, "not where"),
    ]
    g = cl.models.parallel.geometry(MODEL)
    fk = cl.kinematics.parallel.forward_kinematics(g, Q_LOCKED)
    cw, ccw = fk.poses[np.argmin(fk.poses[:, 2])], fk.poses[np.argmax(fk.poses[:, 2])]
    jF = {"q": Q_LOCKED, "mode": [1, 1, 1], "turned": "clockwise"}
    u2 = -g.base[1] / np.linalg.norm(g.base[1])
    stretched2 = np.array([*(g.base[1] + 0.4 * u2 - g.platform[1]), 0.0])
    stretched1 = np.array([*(g.base[0] + 0.4 * np.array([0.0, -1.0]) - g.platform[0]), 0.0])
    jS = {"leg": 2, "how": "stretched"}
    jT = {"name": "free_response_time", "amplitude": 0.4, "parameters": {"Ip": 0.0015},
          "rtol": 1e-3}
    cases += [
        Case("FK clockwise mode", "assembly_mode", cw.tolist(), "pass", options=jF),
        Case("FK rounded to 4 decimals", "assembly_mode", np.round(cw, 4), "pass", options=jF),
        Case("FK the other assembly mode", "assembly_mode", ccw.tolist(), "fail",
             "other_assembly_mode", "another assembly mode", options=jF),
        Case("FK phi in degrees", "assembly_mode", [cw[0], cw[1], float(np.degrees(cw[2]))],
             "fail", "degrees", options=jF),
        Case("FK pose off by 3 mm", "assembly_mode", (cw + [0.003, 0, 0]).tolist(), "fail", None,
             "misses its platform joint", options=jF),
        Case("serial leg 2 stretched", "serial_singularity", stretched2.tolist(), "pass",
             options=jS),
        Case("serial 1 mm short", "serial_singularity", (stretched2 - [*(1e-3 * u2), 0]).tolist(),
             "fail", None, "1 mm short of stretched", options=jS),
        Case("serial leg 1 for leg 2", "serial_singularity", stretched1.tolist(), "fail",
             "other_leg", options=jS),
        Case("t_close right", "quantity", T_CLOSE, "pass", options=jT),
        Case("t_close 4 figures", "quantity", round(T_CLOSE, 4), "pass", options=jT),
        Case("t_close the tutorial's print", "quantity", 0.1824, "fail", "tutorial_run",
             "tutorial's parameters", options=jT),
        Case("t_close catalogue Ip", "quantity", 0.1012, "fail", "parameter_default[Ip]",
             "the model's default", options=jT),
        Case("t_close the tutorial's torque", "quantity", 0.1891, "fail", "tutorial_torque",
             options=jT),
    ]
    cases += [
        Case("3-PRR slider far", "leg_inverse_kinematics", slider_travel(), "pass", model=PRR),
        Case("3-PRR slider near for far", "leg_inverse_kinematics", slider_travel(mode=-1), "fail",
             "working_mode", "slider nearer", model=PRR),
        Case("3-PRR slider unrotated", "leg_inverse_kinematics", slider_travel(rotated=False),
             "fail", "offset_unrotated", model=PRR),
        Case("3-PRR B", "platform_jacobian", slider_B(), "pass", options=jB, model=PRR),
        Case("3-PRR B other sign", "platform_jacobian", -slider_B(), "pass", text="df/dq",
             options=jB, model=PRR),
    ]
    return cases


CASES = Lazy(corpus)      # built when first read, not at collection (tests/corpus.py)


def in_notebook(case, qid):
    """The check as a student calls it (test_graded_as_seen's path, on this stage's model)."""
    return gas.check_in_notebook(case, qid, case.model or MODEL)


graded = gas.graded


def test_corpus_is_large_enough():
    assert len(CASES) >= 30 and sum(c.status != "pass" for c in CASES) >= 15
    assert len({c.name for c in CASES}) == len(CASES)


def test_grade_is_the_verdict_seen():
    """Every answer of the corpus, through both paths (a failure names each failing answer)."""
    assert each_case(CASES, grade_is_the_verdict_seen) == len(CASES)


def grade_is_the_verdict_seen(case):
    seen, question = in_notebook(case, "q04")
    grade = graded(case, question)
    gas.assert_graded_as_seen(case, seen, grade)
    assert grade.message == seen.message and grade.diagnosis == seen.diagnosis
    assert seen.details.get("matched") == case.matched, seen.details
    if case.status != "pass" and case.matched is not None:
        assert seen.diagnosis, case.name
