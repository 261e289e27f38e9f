"""The answer format between kernel and grader: faithful for SymPy/NumPy, strict on anything else."""
import json

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib.grading import _export, wire

t = sp.Symbol("t")
th1, th2 = sp.Function("theta1")(t), sp.Function("theta2")(t)


def roundtrip(obj):
    return wire.decode(json.loads(json.dumps(_export.encode(obj))))


@pytest.mark.parametrize("obj", [
    sp.Matrix([[sp.Symbol("I1") + sp.Symbol("m1") * sp.cos(th2), 0], [sp.Rational(1, 3), sp.pi]]),
    sp.Symbol("m") * th1.diff(t) ** 2 / 2 + sp.sin(th1 - th2) * th2.diff(t, 2),
    sp.Eq(sp.Symbol("x"), sp.exp(-sp.Symbol("k")) * sp.atan2(sp.Symbol("y"), 2)),
    sp.Float("0.1", 30) * sp.Symbol("a") + sp.Float(2.5) + sp.I * sp.E,
    [1, 2.5, None, Ellipsis, True, 3 + 4j, (sp.Symbol("a"), [sp.Integer(7)])],
    {"theta1_ddot": sp.Symbol("g") * sp.sin(sp.Symbol("theta1"))},
    sp.Abs(sp.Symbol("x")) + sp.sqrt(sp.Symbol("y")) + sp.log(sp.Symbol("z"), 2),
])
def test_roundtrip_is_exact(obj):
    assert roundtrip(obj) == obj


def test_numpy_arrays_roundtrip():
    a = np.arange(6.0).reshape(2, 3)
    assert np.array_equal(roundtrip(a), a)
    obj = np.array([[sp.Symbol("m"), 1]], dtype=object)
    back = roundtrip(obj)
    assert back.shape == (1, 2) and back[0, 0] == sp.Symbol("m")


def test_eom_objects_roundtrip_and_pass_the_checks():
    model = cl.double_pendulum()
    eom = cl.lagrange(model.kinetic_energy, model.potential_energy, list(model.q))
    back = roundtrip(eom)
    assert isinstance(back, cl.EOM)
    assert back.mass_matrix == eom.mass_matrix
    import course_lib.check as check
    assert check.verdict("equations", back, check.model_spec(model)).status == "pass"


def test_symbol_assumptions_are_dropped_names_kept():
    back = roundtrip(sp.Symbol("m", positive=True) * 2)
    assert back == 2 * sp.Symbol("m")


def test_strings_are_never_evaluated():
    back = roundtrip("__import__('os').system('echo pwned')")
    assert isinstance(back, wire.TextAnswer)
    assert back.text.startswith("__import__")
    assert isinstance(roundtrip(["m*g*l"])[0], wire.TextAnswer)


def test_unsupported_types_are_named():
    assert roundtrip(lambda x: x) == wire.Unsupported("function")
    assert roundtrip(sp.Piecewise((1, sp.Symbol("x") > 0), (0, True))).type_name == "sympy.Piecewise"
    assert isinstance(roundtrip(sp.Matrix([sp.Lambda(sp.Symbol("x"), 1)])), wire.Unsupported)


def test_huge_powers_are_not_evaluated():
    back = roundtrip(sp.Pow(sp.Integer(10), sp.Integer(10 ** 9), evaluate=False))
    assert isinstance(back, sp.Pow) and back.exp == 10 ** 9


def test_exponential_dags_and_deep_nesting_are_refused():
    e = sp.Symbol("x")
    for _ in range(40):
        e = sp.Add(sp.Mul(e, e, evaluate=False), 1, evaluate=False)
    data = _export.encode(e)
    assert len(data["nodes"]) < 200  # shared sub-expressions travel once
    with pytest.raises(wire.WireError, match="terms"):
        wire.decode(data)
    e = sp.Symbol("x")
    for _ in range(300):
        e = sp.sin(e)
    with pytest.raises(wire.WireError, match="nested"):
        wire.decode(_export.encode(e))


def test_cycles_are_refused_in_the_kernel():
    a = []
    a.append(a)
    with pytest.raises(_export._TooBig):
        _export.encode(a)


def node_table(*nodes, root=None):
    return {"nodes": list(nodes), "root": len(nodes) - 1 if root is None else root}


@pytest.mark.parametrize("data, match", [
    ("not a table", "node table"),
    (node_table(["Symbol", ["x"], []], root=5), "root"),
    (node_table(["Add", [], [1]], ["Symbol", ["x"], []]), "precede"),
    (node_table(["Add", [], [0]]), "precede"),
    (node_table(["Eval", ["__import__('os')"], []]), "malformed node"),
    (node_table(["Symbol", ["a b\x00"], []]), "symbol name"),
    (node_table(["Integer", ["1e9"], []]), "integer"),
    (node_table(["Integer", ["9" * 5000], []]), "integer"),
    (node_table(["Float", ["__import__('os')", 53], []]), "float"),
    (node_table(["Float", ["1.0", 10 ** 9], []]), "precision"),
    (node_table(["Rational", ["1", "0"], []]), "denominator"),
    (node_table(["Undef", ["os.system"], []]), "function name"),
    (node_table(["Symbol", ["x"], []], ["Matrix", [2, 2], [0]]), "shape"),
    (node_table(["str", ["m*g", 3], []], ["Matrix", [1, 1], [0]]), "string"),
    (node_table(["Symbol", ["x"], []], ["Derivative", [[1]], [0, 0, 0]]), "derivative"),
])
def test_malformed_or_hostile_data_is_refused(data, match):
    with pytest.raises(wire.WireError, match=match):
        wire.decode(data)


def test_unknown_functions_decode_as_unsupported_not_as_calls():
    data = node_table(["Symbol", ["x"], []], ["Fn", ["eval"], [0]])
    assert wire.decode(data) == wire.Unsupported("sympy.eval")


def test_loads_caps_the_size():
    with pytest.raises(wire.WireError, match="bytes"):
        wire.loads("[" * 100, limits=wire.Limits(max_bytes=10))
    with pytest.raises(wire.WireError, match="JSON"):
        wire.loads("{nope")


def test_export_reports_missing_and_broken_names():
    ns = {"M": sp.Matrix([[1]]), "boom": None}
    out = _export.export(ns, {"nonce": "n", "exprs": {"M": "M", "X": "X", "B": "boom.x"},
                              "names": True})
    assert out["values"]["M"]["data"]["nodes"]
    assert out["values"]["X"] == {"missing": True, "name": "X"}
    assert "AttributeError" in out["values"]["B"]["error"]
    assert out["names"] == ["M", "boom"]


def test_export_setup_derives_an_answer_when_the_check_cell_is_gone():
    ns = {"sp": sp, "A": sp.Symbol("a")}
    req = {"nonce": "n", "exprs": {"r": {"expr": "renamed", "setup": "renamed = A * 2"}}}
    out = _export.export(ns, req)
    assert wire.decode(out["values"]["r"]["data"]) == 2 * sp.Symbol("a")
    assert "renamed" not in ns
