"""Generated numeric code: Python, C and Octave agree with an independent evaluation."""
import ctypes
import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib import codegen
from course_lib.symbols import t

MODELS = {
    "single": lambda: cl.single_pendulum(friction=True, torque=True),
    "double-relative": lambda: cl.double_pendulum(friction=True, torque=True),
    "double-absolute": lambda: cl.double_pendulum(angles="absolute", friction=True, torque=True),
    "chain3": lambda: cl.pendulum_chain(3, torque=True),
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def model(request):
    return MODELS[request.param]()


def _lambdified(model):
    """M and forcing through sympy.lambdify: independent of the generated source."""
    e = model.eom
    xs = sp.symbols(f"X0:{2 * e.n}")
    subs = {ud: sp.Symbol(f"A{i}") for i, ud in enumerate(e.udot)}
    subs.update({u: xs[e.n + i] for i, u in enumerate(e.u)})
    subs.update({q: xs[i] for i, q in enumerate(e.q)})
    rs = sp.symbols(f"R0:{len(e.inputs)}")
    subs.update(dict(zip(e.inputs, rs)))
    ps = [p.symbol for p in model.parameters]
    M = sp.lambdify([xs, ps], e.mass_matrix.xreplace(subs), "numpy")
    F = sp.lambdify([xs, rs, ps], e.forcing.xreplace(subs), "numpy")
    return M, F


def _states(model, k=20, seed=1):
    rng = np.random.default_rng(seed)
    n = model.n_dof
    return [np.concatenate([rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)]) for _ in range(k)]


def test_rhs_matches_independent_solve(model):
    f = codegen.numeric(model)
    M, F = _lambdified(model)
    rng = np.random.default_rng(7)
    for x in _states(model):
        p = model.parameter_values({n: v * rng.uniform(0.5, 1.5) for n, v in model.defaults().items()})
        r = rng.normal(size=len(model.inputs))
        Mx, Fx = np.array(M(x, p), float), np.array(F(x, r, p), float).ravel()
        np.testing.assert_allclose(f.mass_matrix(x, p), Mx, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(f.forcing(0.0, x, r, p), Fx, rtol=1e-12, atol=1e-13)
        xd = f.rhs(0.0, x, r, p)
        np.testing.assert_allclose(xd[: model.n_dof], x[model.n_dof:], rtol=0, atol=0)
        np.testing.assert_allclose(xd[model.n_dof:], np.linalg.solve(Mx, Fx), rtol=1e-11, atol=1e-12)


def test_numpy_solve_path_for_large_models(monkeypatch):
    model = cl.double_pendulum(friction=True)
    small = codegen.numeric(model)
    assert "_solve(" not in small.source
    monkeypatch.setattr(codegen, "UNROLL_MAX", 1)
    big = codegen.NumericModel(model.eom, model=model)
    assert "_solve(" in big.source
    for x in _states(model, 5):
        p = model.parameter_values()
        np.testing.assert_allclose(big.rhs(0, x, None, p), small.rhs(0, x, None, p), rtol=1e-12)


def test_energy_and_outputs_evaluate():
    model = cl.single_pendulum()
    f = codegen.numeric(model)
    p = model.parameter_values()
    m, a, I, g = (model.defaults()[k] for k in ("m", "a", "I", "g"))
    T, V = f.energy([0.4, 2.0], p)
    assert T == pytest.approx(0.5 * (I + m * a**2) * 4.0, rel=1e-14)
    assert V == pytest.approx(-m * g * a * np.cos(0.4), rel=1e-14)
    out = f.outputs(0.0, [0.0, 0.0], None, p)      # hanging at rest: the pivot carries the weight
    assert out["R_x"] == pytest.approx(0.0, abs=1e-15)
    assert out["R_y"] == pytest.approx(m * g, rel=1e-14)


def test_numeric_is_cached_per_model():
    model = cl.single_pendulum()
    assert codegen.numeric(model) is codegen.numeric(model)


def test_singular_mass_matrix_is_reported():
    model = cl.single_pendulum()
    f = codegen.numeric(model)
    p = model.parameter_values(I=0.0, a=0.0)
    with pytest.raises(codegen.SingularMassMatrixError, match="not positive definite at t = 1.5"):
        f.rhs(1.5, [0.1, 0.0], None, p)


def test_bad_inputs_have_clear_messages():
    model = cl.double_pendulum()
    f = codegen.numeric(model)
    with pytest.raises(ValueError, match=r"must have 4: \[theta1, theta2, theta1_dot, theta2_dot\]"):
        f.check_state([0.1, 0.2])
    with pytest.raises(ValueError, match="not finite"):
        f.check_state([0.1, np.nan, 0, 0])
    with pytest.raises(KeyError, match="(?i)did you mean 'm1'"):
        f.params(M1=1.0)
    with pytest.raises(TypeError, match="Model or EOM"):
        codegen.numeric("double pendulum")
    eom = cl.lagrange(sp.Symbol("k") * sp.Symbol("x_dot") ** 2 / 2, 0, ["x"])
    with pytest.raises(KeyError, match="no default parameter values"):
        codegen.numeric(eom).params()
    with pytest.raises(ValueError, match="not parameters"):
        codegen.NumericModel(eom, parameters=[])


needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (install gcc)")


@needs_cc
def test_c_source_compiles_and_matches_python(model, tmp_path):
    src = codegen.c_source(model, name="m")
    (tmp_path / "m.c").write_text(src)
    lib = tmp_path / "libm.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-Wno-unused-variable",
                    "-shared", "-fPIC", str(tmp_path / "m.c"), "-o", str(lib), "-lm"], check=True)
    so = ctypes.CDLL(str(lib))
    dp = ctypes.POINTER(ctypes.c_double)
    so.m_rhs.restype = ctypes.c_int
    so.m_rhs.argtypes = [ctypes.c_double, dp, dp, dp, dp]
    so.m_mass_matrix.argtypes = [dp, dp, dp]
    so.m_forcing.argtypes = [ctypes.c_double, dp, dp, dp, dp]
    f = codegen.numeric(model)
    n = model.n_dof
    ptr = lambda a: a.ctypes.data_as(dp)
    rng = np.random.default_rng(3)
    for x in _states(model):
        p = model.parameter_values()
        r = np.ascontiguousarray(rng.normal(size=max(1, len(model.inputs))))
        x = np.ascontiguousarray(x)
        xd, M, F = np.zeros(2 * n), np.zeros(n * n), np.zeros(n)
        assert so.m_rhs(0.0, ptr(x), ptr(r), ptr(p), ptr(xd)) == 0
        so.m_mass_matrix(ptr(x), ptr(p), ptr(M))
        so.m_forcing(0.0, ptr(x), ptr(r), ptr(p), ptr(F))
        rr = r[: len(model.inputs)]
        np.testing.assert_allclose(M.reshape(n, n), f.mass_matrix(x, p), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(F, f.forcing(0.0, x, rr, p), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(xd, f.rhs(0.0, x, rr, p), rtol=1e-12, atol=1e-12)
    bad = model.parameter_values({model.links[0].inertia.name: -10.0})
    assert so.m_rhs(0.0, ptr(x), ptr(r), ptr(bad), ptr(xd)) == -1


OCTAVE = shutil.which("octave-cli") or shutil.which("octave")


@pytest.mark.skipif(OCTAVE is None, reason="GNU Octave not installed (apt-get install octave)")
def test_octave_source_runs_and_matches_python(tmp_path):
    model = cl.double_pendulum(friction=True, torque=True)
    for fname, text in codegen.octave_source(model, name="dp").items():
        (tmp_path / fname).write_text(text)
    f = codegen.numeric(model)
    x, r, p = np.array([0.3, -1.1, 0.7, 2.0]), np.array([0.05, -0.02]), model.parameter_values()
    vec = lambda a: "[" + ";".join(repr(float(v)) for v in a) + "]"
    script = (f"format long; xd = dp_rhs(0, {vec(x)}, {vec(r)}, {vec(p)}); "
              "printf('%.17g\\n', xd);")
    out = subprocess.run([OCTAVE, "--no-gui", "--quiet", "--eval", script], cwd=tmp_path,
                         capture_output=True, text=True, check=True).stdout
    got = np.array([float(v) for v in out.split()])
    np.testing.assert_allclose(got, f.rhs(0.0, x, r, p), rtol=1e-12, atol=1e-12)


def test_octave_source_has_one_function_per_file():
    files = codegen.octave_source(cl.single_pendulum(), name="sp")
    assert sorted(files) == ["sp_forcing.m", "sp_mass_matrix.m", "sp_rhs.m"]
    for fname, text in files.items():
        assert text.startswith("function ") and fname[:-2] + "(" in text.splitlines()[0]
        assert text.rstrip().endswith("end")


def test_explicit_time_dependence_is_compiled():
    x = sp.Symbol("x")
    k, w = sp.symbols("k w")
    eom = cl.lagrange(sp.Symbol("x_dot") ** 2 / 2, k * x**2 / 2 - x * sp.cos(w * sp.Symbol("tt")),
                      ["x"])
    # a symbol called 'tt' is a parameter, whereas the true time enters through t:
    eom_t = cl.EOM(sp.Matrix([[1]]), sp.Matrix([sp.cos(w * t)]), [sp.Function("x")(t)],
                   parameters=[w])
    f = codegen.numeric(eom_t)
    assert f.rhs(2.0, [0.0, 0.0], None, [3.0])[1] == pytest.approx(np.cos(6.0), rel=1e-15)
    assert "tt" in codegen.numeric(eom).parameter_names
