"""The general comparison: equivalence by name-matched, seeded numeric evaluation."""
from __future__ import annotations

import time

import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import dynamicsymbols

import course_lib as cl
from course_lib import check
from course_lib.check.compare import close, symbolically_zero
from course_lib.check.evaluate import EvaluationError, Program
from course_lib.check.normalize import suggest

m, L, a, g, I = sp.symbols("m L a g I")
th, th1, th2 = sp.symbols("theta theta1 theta2")
thd = sp.Symbol("theta_dot")

EQUIVALENT = {
    "float for a rational": (m * L ** 2 / 3, m * L ** 2 * 0.3333333333333333),
    "0.5 for 1/2": (m * a ** 2 / 2, 0.5 * m * a ** 2),
    "expanded": ((L + a) ** 3 * m, sp.expand((L + a) ** 3 * m)),
    "factored": (m * L ** 2 + 2 * m * L * a + m * a ** 2, m * (L + a) ** 2),
    "half angle": (sp.cos(th), 1 - 2 * sp.sin(th / 2) ** 2),
    "cos(a-b) expanded": (sp.cos(th1 - th2),
                          sp.cos(th1) * sp.cos(th2) + sp.sin(th1) * sp.sin(th2)),
    "double angle": (sp.sin(2 * th), 2 * sp.sin(th) * sp.cos(th)),
    "pythagoras": (m * g, m * g * (sp.sin(th) ** 2 + sp.cos(th) ** 2)),
    "positive symbols": (m * L ** 2,
                         sp.Symbol("m", positive=True) * sp.Symbol("L", real=True) ** 2),
    "sqrt of a square of a length": (L, sp.sqrt(sp.Symbol("L") ** 2)),
    "exp form of cos": (sp.cos(th), (sp.exp(sp.I * th) + sp.exp(-sp.I * th)) / 2),
    "function of time": (m * L ** 2 * thd ** 2 / 2,
                         m * L ** 2 * dynamicsymbols("theta").diff() ** 2 / 2),
    "matrix vs nested list": (sp.Matrix([[m, 0], [0, I]]), [[m, 0], [0, I]]),
    "numpy object array": (sp.Matrix([[m * L, a], [0, I]]),
                           np.array([[m * L, a], [0, I]], dtype=object)),
    "row for column": (sp.Matrix([m, a]), sp.Matrix([[m, a]])),
    "flat list for column": (sp.Matrix([m, a]), [m, a]),
    "1x1 for scalar": (m * a, sp.Matrix([m * a])),
    "numbers": (sp.Matrix([[1, 0], [0, 2]]), np.eye(2) * [1, 2]),
    "cancelling sum": (L * a * m * ((th1 + th2) ** 2 - th1 ** 2) * sp.sin(th2),
                       L * a * m * (2 * th1 * th2 + th2 ** 2) * sp.sin(th2)),
}


@pytest.mark.parametrize("name", sorted(EQUIVALENT))
def test_equivalent_forms_pass(name):
    expected, actual = EQUIVALENT[name]
    result = check.compare(expected, actual)
    assert result.status == "pass", result.text()
    assert result.equivalent and result.wrong_entries == []


DIFFERENT = {
    "1e-6 relative error in a coefficient": (m * L ** 2 / 3, m * L ** 2 * (1 + 1e-6) / 3),
    "small angle": (sp.sin(th), th),
    "wrong sign": (-m * g * a * sp.sin(th), m * g * a * sp.sin(th)),
    "rounded pi": (sp.pi * m, 3.14159 * m),
    "sin for cos": (sp.cos(th), sp.sin(th)),
    "a rate missing": (m * L ** 2 * thd ** 2, m * L ** 2 * thd),
}


@pytest.mark.parametrize("name", sorted(DIFFERENT))
def test_different_forms_fail(name):
    expected, actual = DIFFERENT[name]
    result = check.compare(expected, actual)
    assert result.status == "fail", result.text()
    assert not result.equivalent and result.wrong_entries == [(0, 0)]


def test_wrong_entries_and_their_description():
    expected = sp.Matrix([[m * L ** 2, m * a], [m * a, I]])
    result = check.compare(expected, [[m * L ** 2, -m * a], [m * a, I + m * L]])
    assert result.wrong_entries == [(0, 1), (1, 1)]
    assert result.message == ("entry [0, 1] and entry [1, 1] differ from the expected answer: "
                              "entry [0, 1] has the wrong sign; entry [1, 1]: the difference "
                              "involves L and m.")
    transposed = check.compare(sp.Matrix([[m, a], [L, I]]), sp.Matrix([[m, L], [a, I]]))
    assert "transpose" in transposed.message
    half = check.compare(m * L ** 2, m * L ** 2 / 2)
    assert "half the expected value" in half.message


def test_equations_compare_up_to_a_factor():
    lhs = I * sp.Symbol("theta_ddot") + m * g * a * sp.sin(th)
    result = check.compare(sp.Eq(lhs, 0), sp.Eq(-2 * lhs, 0))
    assert result.status == "pass" and "constant factor" in result.message
    assert check.compare(sp.Eq(lhs, 0), sp.Eq(lhs + m, 0)).status == "fail"


def test_unknown_symbols():
    result = check.compare(m * L ** 2, m * sp.Symbol("l") ** 2)
    assert result.status == "invalid"
    assert result.message.startswith("`l` is not a symbol of this question; did you mean `L`?")
    extra = sp.Symbol("x")
    ok = check.compare(m * L, m * L + extra - extra * (sp.sin(th) ** 2 + sp.cos(th) ** 2))
    assert ok.status == "pass"
    assert check.compare(m * L, m * L * extra, symbols=["x"]).status == "fail"


def test_domains_from_assumptions_and_options():
    x = sp.Symbol("x")
    # x sampled positive by default, so sqrt(x**2) == x ...
    assert check.compare(x, sp.sqrt(x ** 2)).status == "pass"
    # ... unless the question says x may be negative
    assert check.compare(x, sp.sqrt(x ** 2), domain={"x": (-1, 1)}).status == "fail"
    assert check.compare(th, sp.asin(sp.sin(th))).status == "fail"  # angles: a full turn


BAD = [
    (..., "unanswered", "not answered yet"),
    (None, "unanswered", "not answered yet"),
    ("m*L**2", "invalid", "is text"),
    (m * L == m * L, "invalid", "truth value True"),
    ([[m, L], [a]], "invalid", "different lengths"),
    ([m, L, a], "invalid", "your answer is 3x1"),
    (sp.zoo * m, "invalid", "infinite or undefined"),
    (sp.Function("f")(L), "invalid", "undefined function f(L)"),
    (1 / (L - L + 0 * m), "invalid", "infinite or undefined"),
    ({1: m}, "invalid", "is a dict"),
]


@pytest.mark.parametrize("answer,status,text", BAD, ids=[b[2] for b in BAD])
def test_bad_input(answer, status, text):
    result = check.compare(sp.Matrix([m * L ** 2, a]) if "3x1" in text else m * L ** 2, answer)
    assert result.status == status, result.text()
    assert text in result.message, result.message


def test_bad_expected_answer_is_reported_not_raised():
    result = check.compare("m*L", m * L)
    assert result.status == "invalid" and "problem in the question itself" in result.message


def test_tolerance_uses_the_magnitude_of_the_terms():
    big = np.array([[1e8 + 1.0]])
    # a difference of rounding size next to terms of size 1e8 is not a difference
    ok, _ = close(np.array([[1.0]]), big, np.array([[1.0 + 1e-8]]), big)
    assert ok.all()
    ok, _ = close(np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0 + 1e-8]]),
                  np.array([[1.0]]))
    assert not ok.all()


def test_evaluation_reads_names_and_time_functions():
    q = dynamicsymbols("q")
    prog = Program([q.diff() * sp.Symbol("m", positive=True) + q.diff(dynamicsymbols._t, 2)])
    assert prog.names == {"q_dot", "m", "q_ddot"}
    values, _ = prog.run({"q_dot": np.array([2.0]), "m": np.array([3.0]),
                          "q_ddot": np.array([1.0])})
    assert values[0, 0] == 7.0
    with pytest.raises(EvaluationError):
        Program([sp.Function("f")(sp.Symbol("x"))])


def test_symbolic_confirmation_is_time_bounded():
    chain = cl.pendulum_chain(4)
    F = cl.to_plain(chain.eom.forcing)
    start = time.monotonic()
    # simplifying this (nonzero) 4-link difference runs for minutes: it is interrupted
    assert symbolically_zero([F[0] - F[1] + sp.expand(F[1])], timeout=0.3) is None
    assert time.monotonic() - start < 3
    assert symbolically_zero([m - m * (sp.sin(th) ** 2 + sp.cos(th) ** 2)], timeout=2) is True
    assert symbolically_zero([m - L], timeout=2) is False


def test_borderline_numbers_are_confirmed_symbolically():
    x = sp.Symbol("x")
    # exact identity whose two sides round differently: 1e-15-size terms around 1e9-size ones
    expected = (x + 10 ** 9) ** 2 - 10 ** 18 - 2 * 10 ** 9 * x
    actual = x ** 2
    result = check.compare(expected, actual, confirm=True)
    assert result.status == "pass"


def test_suggestions():
    names = ["m1", "L1", "a1", "I1", "theta1", "theta1_dot", "theta1_ddot", "tau1", "g"]
    bases = ["theta"]
    cases = {"l1": "L1", "theta_1": "theta1", "dtheta1": "theta1_dot", "theta1dot": "theta1_dot",
             "thetadot1": "theta1_dot", "theta1_dd": "theta1_ddot", "ddtheta1": "theta1_ddot",
             "omega1": "theta1_dot", "θ1": "theta1", "τ1": "tau1", "th1": "theta1",
             "M1": "m1", "i1": "I1"}
    for wrong, right in cases.items():
        assert suggest(wrong, names, rate_bases=bases) == right, wrong
    assert suggest("xyz", names, rate_bases=bases) is None


def test_registry_record_of_compare():
    check.clear()
    r = check.compare(m * L ** 2 / 3, m * L ** 2 / 3, question="inertia", points=2, rtol=1e-8)
    rec = check.REGISTRY[-1]
    assert rec["kind"] == "compare" and rec["points"] == 2 and rec["status"] == "pass"
    assert rec["options"]["rtol"] == 1e-8
    expected = sp.sympify(rec["expected"])
    again = check.verdict("compare", m * L ** 2 / 3, expected, **rec["options"])
    assert again.status == "pass" and r.score == 2.0
    check.clear()


def test_a_checks_time_bound_counts_computing_not_waiting():
    """A symbolic step's bound is CPU time: a busy machine (the process waiting for a core, as
    simulated by sleeping) does not turn a confirmed verdict into an unconfirmed one, while a
    computation past the bound is still cut off; an outer deadline is kept."""
    import time

    from course_lib.check.compare import BorderlineTimeout, time_limit

    import threading

    with time_limit(0.2):
        time.sleep(0.4)                       # waiting: not cut off
    stop = threading.Event()

    def burn():                               # another thread computing meanwhile (the
        while not stop.is_set():              # grader's threads that drive kernels)
            pass
    other = threading.Thread(target=burn)
    other.start()
    try:
        with time_limit(0.2):
            time.sleep(0.6)                   # its CPU does not count against the bound
    finally:
        stop.set()
        other.join()
    start = time.process_time()
    with pytest.raises(BorderlineTimeout):
        with time_limit(0.2):
            while time.process_time() - start < 5:
                pass                          # computing: cut off at 0.2 s of CPU
    assert time.process_time() - start < 2

    class Outer(Exception):
        pass
    start = time.process_time()
    with pytest.raises(Outer):
        with time_limit(0.3, exception=Outer):
            try:                              # a check's own step, bounded at 10 s, gives up
                with time_limit(10):          # at the outer deadline (as symbolically_zero)
                    while time.process_time() - start < 5:
                        pass
            except BorderlineTimeout:
                pass
            while time.process_time() - start < 5:   # and the outer deadline still comes
                pass
    assert time.process_time() - start < 2
