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
    subs.update(dict(zip(e.inputs, rs, strict=True)))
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


# --- the emitter ------------------------------------------------------------------------------
from course_lib.codegen import compiled  # noqa: E402


def test_generated_code_uses_the_models_own_names():
    f = codegen.numeric(cl.double_pendulum(torque=True), backend="python")
    first = f.source.splitlines()[:4]
    assert first[1] == "    theta1, theta2, theta1_dot, theta2_dot = _tolist(x)"
    assert "tau1, tau2 = _tolist(r)" in first[2]
    assert "m1, L1, a1, I1, m2, L2, a2, I2, g = _tolist(p)" in first[3]
    assert "theta1_ddot" in f.source and "x0" not in f.source and "p0" not in f.source
    src = codegen.c_source(cl.double_pendulum(), name="dp")
    assert "const double theta2 = x[1];" in src and "const double L1 = p[1];" in src
    assert "const double I1 = p[3];" in src   # only the C macro I is renamed, not I1


def _clash_eom():
    """One DOF whose parameter names are keywords, math functions or internal names somewhere."""
    names = ["lambda", "gamma", "y0", "i", "r", "x", "s0", "M_0_0", "end", "I", "D_0", "p"]
    syms = {n: sp.Symbol(n) for n in names}
    th = sp.Function("theta")(t)
    S = syms
    M = sp.Matrix([[1 + S["M_0_0"] + S["I"] * S["D_0"]]])
    F = sp.Matrix([-S["gamma"] * sp.sin(th) - S["lambda"] * th.diff(t) + S["y0"] * sp.cos(th) * S["r"]
                   + S["i"] * S["s0"] + S["x"] - S["end"] * S["p"]])
    return cl.EOM(M, F, [th], parameters=[syms[n] for n in names]), names


def test_clashing_names_are_mapped_safely_in_every_language(tmp_path):
    eom, names = _clash_eom()
    rng = np.random.default_rng(5)
    p = rng.uniform(0.5, 2.0, len(names))
    x = np.array([0.7, -0.4])
    th, thd = x
    v = dict(zip(names, p, strict=True))
    acc = (-v["gamma"] * np.sin(th) - v["lambda"] * thd + v["y0"] * np.cos(th) * v["r"]
           + v["i"] * v["s0"] + v["x"] - v["end"] * v["p"]) / (1 + v["M_0_0"] + v["I"] * v["D_0"])
    f = codegen.numeric(eom, backend="python")
    assert f.rhs(0.0, x, None, p)[1] == pytest.approx(acc, rel=1e-14)
    for lang in ("python", "c", "octave"):
        e = codegen.emit({"xdot": [eom.u[0], eom.udot[0]]},
                         codegen.model_signature(eom, eom.parameters, "rhs"), lang,
                         solve=codegen.Solve(tuple(eom.udot), eom.mass_matrix, tuple(eom.forcing)))
        idents = {str(k): v for k, v in e.identifiers.items()}
        assert len(set(e.identifiers.values())) == len(e.identifiers)   # no two share a name
        assert idents["gamma"] == "gamma_"          # math.gamma, C's gamma(), Octave's gamma
        assert idents["r"] == "r_" and idents["x"] == "x_" and idents["p"] == "p_"  # arguments
        assert idents["s0"] == "s0" and idents["M_0_0"] == "M_0_0"  # internal names move aside
        reserved = {"python": ["lambda"], "c": ["y0", "I"], "octave": ["i", "end", "I"]}[lang]
        assert all(idents[k] == k + "_" for k in reserved)
        assert idents["y0"] == ("y0_" if lang == "c" else "y0")
    if shutil.which("cc"):
        src = "#include <math.h>\n" + codegen.c_source(eom, name="clash")
        lib = compiled.build(src)
        fun = lib.clash_rhs
        fun.restype = ctypes.c_int
        fun.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
        out, r = np.zeros(2), np.zeros(1)
        assert fun(0.0, x.ctypes.data, r.ctypes.data, p.ctypes.data, out.ctypes.data) == 0
        assert out[1] == pytest.approx(acc, rel=1e-13)
    if OCTAVE:
        for fname, text in codegen.octave_source(eom, name="clash").items():
            (tmp_path / fname).write_text(text)
        vec = lambda a: "[" + ";".join(repr(float(v)) for v in a) + "]"
        script = f"xd = clash_rhs(0, {vec(x)}, [], {vec(p)}); printf('%.17g\\n', xd);"
        out = subprocess.run([OCTAVE, "--no-gui", "--quiet", "--eval", script], cwd=tmp_path,
                             capture_output=True, text=True, check=True).stdout
        assert float(out.split()[1]) == pytest.approx(acc, rel=1e-13)


def test_same_name_different_assumptions_get_two_identifiers():
    m, m_pos = sp.Symbol("m"), sp.Symbol("m", positive=True)
    sig = codegen.Signature("f", (codegen.vector("p", [m, m_pos]),))
    e = codegen.emit({"y": m - 2 * m_pos}, sig)
    assert sorted(e.identifiers.values()) == ["m", "m_"]
    assert e.function()([5.0, 1.0]) == 3.0


def test_emit_refuses_bad_input_with_clear_messages():
    a, b = sp.symbols("a b")
    sig = codegen.Signature("f", (codegen.vector("p", [a]),))
    with pytest.raises(codegen.EmitError, match=r"contain b, which no argument of f\(p\) provides"):
        codegen.emit({"y": a + b}, sig)
    with pytest.raises(codegen.EmitError, match="unknown language 'fortran'"):
        codegen.emit({"y": a}, sig, "fortran")
    with pytest.raises(codegen.EmitError, match="'for' cannot name an argument in python"):
        codegen.emit({"y": a}, codegen.Signature("f", (codegen.vector("for", [a]),)))
    with pytest.raises(codegen.EmitError, match="'double' cannot name a function in c"):
        codegen.emit({"y": a}, codegen.Signature("double", (codegen.vector("p", [a]),)), "c")
    with pytest.raises(codegen.EmitError, match="a is given twice in the signature"):
        codegen.emit({"y": a}, codegen.Signature("f", (codegen.vector("p", [a]),
                                                       codegen.vector("q", [a]))))
    with pytest.raises(codegen.EmitError, match="argument name 'p' is used twice"):
        codegen.emit({"y": a}, codegen.Signature("f", (codegen.vector("p", [a]),
                                                       codegen.vector("p", [b]))))
    with pytest.raises(codegen.EmitError, match="2 unknowns, a 1x1 matrix"):
        codegen.emit({"y": a}, sig, solve=codegen.Solve((b, a), sp.Matrix([[1]]), (a,)))
    with pytest.raises(codegen.EmitError, match="at least one named output"):
        codegen.emit({}, sig)
    with pytest.raises(codegen.EmitError, match="returns must be 'values' or 'dict'"):
        codegen.emit({"y": a}, sig, returns="tuple")
    with pytest.raises(codegen.EmitError, match="only Python source can be executed"):
        codegen.emit({"y": a}, sig, "c").function()
    with pytest.raises(ValueError, match="backend must be one of 'auto', 'python', 'c'"):
        codegen.numeric(cl.single_pendulum(), backend="cython")
    eom = cl.EOM(sp.Matrix([[1]]), sp.Matrix([-sp.Function("tau3")(t)]), [sp.Function("x")(t)],
                 parameters=[])
    with pytest.raises(ValueError, match="contain tau3 which are neither coordinates, speeds"):
        codegen.numeric(eom, backend="python")


@needs_cc
def test_outputs_with_accelerations_agree_in_c_and_python():
    """The pivot reaction (which needs q'') through the emitter in C, against the Python outputs."""
    model = cl.double_pendulum(friction=True, torque=True)
    eom = model.eom
    params = [p.symbol for p in model.parameters]
    names = list(model.outputs)
    e = codegen.emit({"y": [model.outputs[k] for k in names]},
                     codegen.model_signature(eom, params, "outs"), "c",
                     solve=codegen.Solve(tuple(eom.udot), eom.mass_matrix, tuple(eom.forcing)))
    assert e.returns_status and e.declaration.startswith("int outs(double t, const double *x")
    fun = compiled.build("#include <math.h>\n" + e.source).outs
    fun.restype = ctypes.c_int
    fun.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
    f = codegen.numeric(model, backend="python")
    rng = np.random.default_rng(11)
    for x in _states(model, 10):
        r, p, y = rng.normal(size=2), model.parameter_values(), np.zeros(len(names))
        assert fun(0.3, x.ctypes.data, r.ctypes.data, p.ctypes.data, y.ctypes.data) == 0
        want = f.outputs(0.3, x, r, p)
        np.testing.assert_allclose(y, [want[k] for k in names], rtol=1e-11, atol=1e-11)


# --- the compiled backend ---------------------------------------------------------------------
@needs_cc
def test_compiled_backend_matches_python(model):
    fp = codegen.numeric(model, backend="python")
    fc = codegen.numeric(model, backend="c")
    assert (fp.backend, fc.backend) == ("python", "c") and "theta1" in (fc.c_source or "") + "theta1"
    rng = np.random.default_rng(2)
    for x in _states(model, 10):
        p = model.parameter_values()
        r = rng.normal(size=len(model.inputs))
        np.testing.assert_allclose(fc.rhs(0.0, x, r, p), fp.rhs(0.0, x, r, p), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(fc.rhs(0.0, list(x), None, p), fp.rhs(0.0, x, None, p),
                                   rtol=1e-12, atol=1e-13)
    out1 = fc.rhs(0.0, x, None, p)
    out2 = fc.rhs(0.0, x + 0.1, None, p)
    assert not np.shares_memory(out1, out2)      # each call returns its own array


@needs_cc
def test_auto_backend_is_chosen_by_model_size():
    assert codegen.numeric(cl.double_pendulum()).backend == "python"
    big = cl.pendulum_chain(codegen.COMPILED_MIN_N)
    f = codegen.numeric(big)
    assert f.backend == "c"
    assert codegen.numeric(big) is f and codegen.numeric(big, backend="python") is not f


@needs_cc
def test_compiled_singular_mass_matrix_raises_the_python_error():
    model = cl.pendulum_chain(3)
    f = codegen.numeric(model, backend="c")
    p = model.parameter_values({"I1": 0.0, "a1": 0.0, "m2": 0.0, "m3": 0.0, "I2": 0.0, "I3": 0.0})
    with pytest.raises(codegen.SingularMassMatrixError, match="not positive definite at t = 2.5"):
        f.rhs(2.5, np.zeros(6), None, p)


def test_missing_compiler_falls_back_to_python_with_one_message(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/bin/cc")
    monkeypatch.setattr(compiled, "_WARNED", [])
    with pytest.warns(compiled.CompilerWarning, match="no C compiler found .CC='/nonexistent/bin/cc'"):
        f = codegen.numeric(cl.pendulum_chain(3))
    assert f.backend == "python"
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # said once per process, not per model
        assert codegen.numeric(cl.pendulum_chain(3, torque=True)).backend == "python"
    with pytest.raises(compiled.CompilerNotFound, match="apt-get install gcc"):
        codegen.numeric(cl.pendulum_chain(3), backend="c")


@needs_cc
def test_build_is_cached_by_source_hash(monkeypatch, tmp_path):
    monkeypatch.setenv("COURSE_LIB_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    src = "double twice(double v) { return 2.0 * v; }\n"
    lib = compiled.build(src)
    lib.twice.restype, lib.twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert lib.twice(1.25) == 2.5
    assert len(list((tmp_path / "codegen").glob("*.so"))) == 1
    monkeypatch.setattr(compiled, "_LOADED", {})       # a fresh process: found on disk
    with monkeypatch.context() as m:
        m.setattr(compiled.subprocess, "run", lambda *a, **k: pytest.fail("recompiled"))
        again = compiled.build(src)
    again.twice.restype, again.twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert again.twice(1.0) == 2.0
    with pytest.raises(compiled.CompileError, match="could not compile the generated C"):
        compiled.build("this is not C")


@needs_cc
def test_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("COURSE_LIB_CACHE", str(tmp_path / "mine"))
    assert compiled.cache_dir() == tmp_path / "mine" / "codegen"
    monkeypatch.delenv("COURSE_LIB_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compiled.cache_dir() == tmp_path / "xdg" / "course_lib" / "codegen"
    assert (tmp_path / "xdg" / "course_lib" / "codegen").is_dir()


@needs_cc
def test_build_cache_miss_hit_and_corrupt_entry(monkeypatch, tmp_path):
    """A new source is compiled (miss) and found again by a fresh process (hit); an entry that
    does not load (a truncated library, a file that is no library) is compiled again and
    replaced, not fatal. (A corrupt entry is written before its path is ever loaded here: the
    dynamic loader keeps a loaded library by path, and a mapped file must not be overwritten.)"""
    monkeypatch.setenv("COURSE_LIB_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    runs = []
    real_run = compiled.subprocess.run
    monkeypatch.setattr(compiled.subprocess, "run", lambda *a, **k: runs.append(a) or real_run(*a, **k))

    def call(src, name, value):
        lib = compiled.build(src)
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
        return fn(value)

    def entry(src):
        return tmp_path / "codegen" / f"course_lib_{compiled.cache_key(src, compiled.compiler())}.so"
    src = "double thrice(double v) { return 3.0 * v; }\n"
    assert call(src, "thrice", 2.0) == 6.0 and len(runs) == 1             # miss: compiled
    assert [p.name for p in (tmp_path / "codegen").iterdir()] == [entry(src).name]  # no temp left
    monkeypatch.setattr(compiled, "_LOADED", {})                         # a fresh process
    assert call(src, "thrice", 1.0) == 3.0 and len(runs) == 1             # hit: not compiled
    for k, junk in enumerate((entry(src).read_bytes()[:200], b"not a library")):
        other = f"double plus{k}(double v) {{ return v + {k}.0; }}\n"
        entry(other).write_bytes(junk)                                    # a corrupt entry
        assert call(other, f"plus{k}", 1.0) == 1.0 + k and len(runs) == 2 + k   # rebuilt
        assert entry(other).stat().st_size > 200


@needs_cc
def test_concurrent_builds_of_one_source_all_load(monkeypatch, tmp_path):
    """Builders that miss together each compile into a file of their own and rename it onto
    the entry: every one loads a whole library, and no temporary file is left."""
    import threading
    monkeypatch.setenv("COURSE_LIB_CACHE", str(tmp_path))
    src = "int answer(void) { return 42; }\n"
    folder = compiled.cache_dir()
    target = folder / f"course_lib_{compiled.cache_key(src, compiled.compiler())}.so"
    errors = []

    def one():
        try:
            compiled._compile_into(compiled.compiler(), src, folder, target)
            assert ctypes.CDLL(str(target)).answer() == 42
        except Exception as exc:   # noqa: BLE001 - reported below
            errors.append(exc)
    threads = [threading.Thread(target=one) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert [p.name for p in folder.iterdir()] == [target.name]


@needs_cc
def test_compile_error_leaves_no_file(monkeypatch, tmp_path):
    monkeypatch.setenv("COURSE_LIB_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    with pytest.raises(compiled.CompileError, match="could not compile the generated C"):
        compiled.build("this is not C either")
    assert list((tmp_path / "codegen").iterdir()) == []


def test_numeric_generates_the_other_functions_when_first_used():
    """rhs at build time; mass matrix, forcing, energy, outputs on first call, the same code."""
    model = cl.pendulum_chain(3)
    f = codegen.NumericModel(model.eom, model=model)
    assert set(f._parts) == {"rhs", "_rhs_fn"}
    x, p = np.linspace(0.1, 0.6, 6), model.parameter_values()
    M = f.mass_matrix(x, p)
    assert "mass_matrix" in f._parts and "energy" not in f._parts
    assert f.mass_matrix is f._function("mass_matrix")            # the stub replaced itself
    np.testing.assert_allclose(M, M.T)
    np.testing.assert_allclose(f.rhs(0.0, x, None, p)[3:],
                               np.linalg.solve(M, f.forcing(0.0, x, None, p)), rtol=1e-11)
    assert f.source.count("\ndef ") == 5 and set(f._parts) >= {"energy", "outputs"}
    assert f.timings["emit"] > 0 and "compile" not in f.timings


@needs_cc
def test_c_files_give_a_header_and_source_that_compile_together(tmp_path):
    """A plant rhs and a state-feedback law exported as lqr.h / lqr.c, built and called."""
    model = cl.double_pendulum(torque=True)
    eom, params = model.eom, [p.symbol for p in model.parameters]
    plant = codegen.emit({"xdot": list(eom.u) + list(eom.udot)},
                         codegen.model_signature(eom, params, "plant_rhs"), "c",
                         solve=codegen.Solve(tuple(eom.udot), eom.mass_matrix, tuple(eom.forcing)))
    K = sp.Matrix(2, 4, sp.symbols("k0:8"))
    xs = list(eom.q) + list(eom.u)
    law = codegen.emit({"r": list(-K * sp.Matrix(xs))},
                       codegen.Signature("control_law", (codegen.vector("x", xs),
                                                         codegen.vector("K", list(K)))), "c")
    files = codegen.c_files([(plant, "x' = f(t, x, r, p); returns -1 if M is singular"),
                             (law, "r = -K x")], name="lqr", doc="test export",
                            defines={"LQR_NX": 4})
    assert files["lqr.h"].count("#ifndef LQR_H") == 1 and "#define LQR_NX 4" in files["lqr.h"]
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    lib = tmp_path / "liblqr.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-shared", "-fPIC", "-I",
                    str(tmp_path), str(tmp_path / "lqr.c"), "-o", str(lib), "-lm"], check=True)
    so = ctypes.CDLL(str(lib))
    so.control_law.argtypes = [ctypes.c_void_p] * 3
    so.plant_rhs.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
    Kv = np.random.default_rng(4).normal(size=8)
    x, r, xd = np.array([0.1, -0.2, 0.3, 0.05]), np.zeros(2), np.zeros(4)
    so.control_law(x.ctypes.data, Kv.ctypes.data, r.ctypes.data)
    np.testing.assert_allclose(r, -Kv.reshape(2, 4) @ x, rtol=1e-14)
    p = model.parameter_values()
    assert so.plant_rhs(0.0, x.ctypes.data, r.ctypes.data, p.ctypes.data, xd.ctypes.data) == 0
    np.testing.assert_allclose(xd, codegen.numeric(model).rhs(0.0, x, r, p), rtol=1e-12)


@needs_cc
def test_compiled_chain_conserves_energy_and_follows_the_python_trajectory():
    """Undamped 4-link chain over 2 s: energy (an independent check) and the Python backend."""
    model = cl.pendulum_chain(4)
    x0 = np.radians([60.0, -30.0, 20.0, 10.0, 0, 0, 0, 0])
    runs = {b: cl.simulate(codegen.numeric(model, backend=b), x0, (0.0, 2.0), p=model.parameter_values(),
                           rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 2, 41))
            for b in ("python", "c")}
    for res in runs.values():
        assert res.success
        E = res.energy
        assert np.max(np.abs(E - E[0])) < 1e-7 * np.max(np.abs(res.kinetic))
    np.testing.assert_allclose(runs["c"].x, runs["python"].x, rtol=0, atol=1e-7)
