"""Model-aware checks against anticipated student answers.

The "student" answers are derived here independently of the models (Lagrange's equations by hand,
from explicit positions of the centres of mass, in plain symbols: M from their Jacobians, the
velocity terms from the Christoffel symbols of M), the way a student does it with SymPy as a
pencil; each anticipated mistake is made *in that derivation* (the inertia forgotten,
sin and cos swapped in a position, the other angle convention, ...), not by editing the model's
equations, so the tests measure whether a mistake made in the physics is caught and named.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib import check

SYSTEMS = {
    "single": dict(n=1, angles="relative", single=True),
    "double": dict(n=2, angles="relative"),
    "double_abs": dict(n=2, angles="absolute"),
    "chain3": dict(n=3, angles="relative"),
    "double_ft": dict(n=2, angles="relative", friction=True, torque=True),
    "single_ft": dict(n=1, angles="relative", single=True, friction=True, torque=True),
}


@functools.lru_cache(maxsize=None)
def model(system):
    s = SYSTEMS[system]
    ft = dict(friction=s.get("friction", False), torque=s.get("torque", False))
    if s.get("single"):
        return cl.single_pendulum(**ft)
    if s["n"] == 2:
        return cl.double_pendulum(angles=s["angles"], **ft)
    return cl.pendulum_chain(s["n"], angles=s["angles"], **ft)


# --- a student's derivation ---------------------------------------------------------------
def _derive(n, angles="relative", *, single=False, friction=False, torque=False, drop_inertia=(),
            diag_inertia=(), point_mass=(), uniform=(), pa_missing=(), pa_twice=(), g_sign=1,
            no_gravity=False, half=False, coupling=1, swap=None, height_no_L=(), vel_no_L=(),
            weight_missing=()):
    """Lagrange by hand: M from the Jacobians of the centres of mass (M = the Hessian of T),
    the velocity terms from the Christoffel symbols of M, G = dV/dq."""
    sfx = (lambda i: "") if single else str
    th = [sp.Symbol(f"theta{sfx(i)}") for i in range(1, n + 1)]
    thd = [sp.Symbol(f"theta{sfx(i)}_dot") for i in range(1, n + 1)]
    m, L, a, I, b = ([sp.Symbol(f"{k}{sfx(i)}") for i in range(1, n + 1)] for k in "mLaIb")
    g = sp.Symbol("g")
    phi = [sum(th[:i + 1]) for i in range(n)] if angles == "relative" else list(th)

    def along(x):  # unit vector along a link at absolute angle x (from the downward vertical)
        if swap == "+":
            return sp.Matrix([sp.cos(x), sp.sin(x)])
        if swap == "-":
            return sp.Matrix([sp.cos(x), -sp.sin(x)])
        return sp.Matrix([sp.sin(x), -sp.cos(x)])

    def jac(r):
        return r.jacobian(th)

    M = sp.zeros(n, n)
    V = 0
    for i in range(n):
        k = i + 1
        ai = L[i] if k in point_mass else (L[i] / 2 if k in uniform else a[i])
        Ii = 0 if (k in point_mass or k in drop_inertia) else (
            m[i] * L[i] ** 2 / 12 if k in uniform else I[i])
        if k in pa_twice:
            Ii = Ii + m[i] * ai ** 2

        def joint(skip_lengths=(), i=i):
            r = sp.zeros(2, 1)
            for j in range(i):
                r += (0 if (j + 1) in skip_lengths else L[j]) * along(phi[j])
            return r
        Jj = jac(joint(vel_no_L))
        Jr = sp.zeros(2, n) if k in pa_missing else jac(ai * along(phi[i]))
        M += m[i] * (Jj.T * Jj + Jr.T * Jr + coupling * (Jj.T * Jr + Jr.T * Jj))
        w = sp.Matrix([[1 if j == i else 0 for j in range(n)]]) if k in diag_inertia else \
            sp.Matrix([[sp.diff(phi[i], q) for q in th]])
        M += Ii * w.T * w
        if k not in weight_missing and not no_gravity:
            V += g_sign * m[i] * g * (joint(height_no_L) + ai * along(phi[i]))[1]
    if half:
        M = 2 * M
    rates = sp.Matrix(thd)
    T = (rates.T * M * rates)[0] / 2
    dM = [M.diff(q) for q in th]
    cor = [-sum((dM[kk][i, j] - dM[i][j, kk] / 2) * thd[j] * thd[kk]
                for j in range(n) for kk in range(n)) for i in range(n)]
    rel = [sum(sp.diff(phi[0], q) * qd for q, qd in zip(th, thd))] + [
        sum(sp.diff(phi[i] - phi[i - 1], q) * qd for q, qd in zip(th, thd)) for i in range(1, n)]
    D = sum(b[i] * rel[i] ** 2 / 2 for i in range(n)) if friction else 0
    taus = [sp.Symbol(f"tau{sfx(i)}") for i in range(1, n + 1)]
    P = sum(taus[i] * rel[i] for i in range(n)) if torque else 0
    F = sp.Matrix([cor[i] - sp.diff(V, th[i]) - sp.diff(D, thd[i]) + sp.diff(P, thd[i])
                   for i in range(n)])
    acc = sp.Matrix([sp.Symbol(f"{q}_ddot") for q in th])
    return dict(mass_matrix=M, forcing=F, kinetic_energy=T, potential_energy=V,
                equations=M * acc - F, q=th, rates=thd, acc=acc)


@functools.lru_cache(maxsize=None)
def student(system, mistakes=()):
    s = dict(SYSTEMS[system])
    s.update(dict(mistakes))
    return _derive(**s)


# --- equivalent rewrites ----------------------------------------------------------------
def _all_symbols(e):
    return sorted(e.free_symbols, key=lambda s: s.name)


def _positive(e):
    return e.xreplace({s: sp.Symbol(s.name, positive=True) for s in _all_symbols(e)
                       if "theta" not in s.name and "tau" not in s.name})


def _real(e):
    return e.xreplace({s: sp.Symbol(s.name, real=True) for s in _all_symbols(e)})


def _half_angle(e):
    return e.xreplace({c: 1 - 2 * sp.sin(c.args[0] / 2) ** 2 for c in e.atoms(sp.cos)})


def _double_angle(e):
    return e.xreplace({s: 2 * sp.sin(s.args[0] / 2) * sp.cos(s.args[0] / 2)
                       for s in e.atoms(sp.sin)})


def _dynamic(e, system):
    names = [q.name for q in student(system)["q"]] + [f"tau{i}" for i in ("", "1", "2", "3")]
    return cl.to_dynamic(e, names)


REWRITES = {
    "as_derived": lambda e, s: e,
    "expanded": lambda e, s: e.applyfunc(sp.expand) if isinstance(e, sp.MatrixBase) else
    sp.expand(e),
    "trig_expanded": lambda e, s: sp.expand_trig(e),
    "half_angle": lambda e, s: _half_angle(e),
    "double_angle": lambda e, s: _double_angle(e),
    "floats": lambda e, s: e.evalf(),
    "positive_symbols": lambda e, s: _positive(e),
    "real_symbols": lambda e, s: _real(e),
    "functions_of_time": lambda e, s: _dynamic(e, s),
}
SLOW_REWRITES = {
    "factored": lambda e, s: e.applyfunc(sp.factor) if isinstance(e, sp.MatrixBase) else
    sp.factor(e),
    "trigsimp": lambda e, s: e.applyfunc(sp.trigsimp) if isinstance(e, sp.MatrixBase) else
    sp.trigsimp(e),
}
QUANTITIES = ("mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations")


@pytest.mark.parametrize("rewrite", sorted(REWRITES))
@pytest.mark.parametrize("system", ["single", "double", "double_abs", "chain3", "double_ft"])
def test_equivalent_rewrites_pass(system, rewrite):
    s = student(system)
    for kind in QUANTITIES:
        answer = REWRITES[rewrite](s[kind], system)
        result = getattr(check, kind)(answer, model(system))
        assert result.status == "pass", (kind, result.text())
        assert result.equivalent and result.wrong_entries == []


@pytest.mark.parametrize("rewrite,system", [("factored", "single"), ("factored", "double_abs"),
                                            ("trigsimp", "single")])
def test_simplified_forms_pass(system, rewrite):
    s = student(system)
    for kind in ("mass_matrix", "forcing", "kinetic_energy", "potential_energy"):
        result = getattr(check, kind)(SLOW_REWRITES[rewrite](s[kind], system), model(system))
        assert result.status == "pass", (kind, result.text())


@pytest.mark.parametrize("system", ["double", "chain3"])
def test_containers_pass(system):
    s = student(system)
    M, f = s["mass_matrix"], s["forcing"]
    mdl = model(system)
    for answer in (M.tolist(), tuple(tuple(r) for r in M.tolist()), np.array(M.tolist(), object),
                   sp.ImmutableMatrix(M), sp.Array(M.tolist())):
        assert check.mass_matrix(answer, mdl).status == "pass", type(answer)
    for answer in (list(f), f.T, np.array(list(f), dtype=object), tuple(f), [[e] for e in f]):
        assert check.forcing(answer, mdl).status == "pass", type(answer)


def test_single_pendulum_scalars_pass():
    s = student("single")
    mdl = model("single")
    assert check.mass_matrix(s["mass_matrix"][0, 0], mdl).status == "pass"
    assert check.forcing(s["forcing"][0], mdl).status == "pass"
    assert check.kinetic_energy(sp.Matrix([s["kinetic_energy"]]), mdl).status == "pass"


def test_model_speeds_and_eom_objects_are_accepted():
    mdl = model("double")
    assert check.kinetic_energy(mdl.kinetic_energy, mdl).status == "pass"
    s = student("double")
    speeds = {sp.Symbol("theta1_dot"): sp.Symbol("u1"), sp.Symbol("theta2_dot"): sp.Symbol("u2")}
    assert check.kinetic_energy(s["kinetic_energy"].xreplace(speeds), mdl).status == "pass"
    eom = cl.lagrange(s["kinetic_energy"], s["potential_energy"], ["theta1", "theta2"])
    assert check.mass_matrix(eom, mdl).status == "pass"
    assert check.forcing(eom, mdl).status == "pass"
    assert check.equations(eom, mdl).status == "pass"
    assert check.mass_matrix(mdl.eom.mass_matrix, mdl).status == "pass"


def test_numbers_close_to_rationals():
    mdl = model("single")
    m, a, I = sp.symbols("m a I")
    assert check.mass_matrix(I + 1.0 * m * a ** 2, mdl).status == "pass"
    wrong = check.mass_matrix(I + (1 + 1e-6) * m * a ** 2, mdl)
    assert wrong.status == "fail"


# --- anticipated mistakes made in the derivation ---------------------------------------------
def _links(system):
    return tuple(range(1, SYSTEMS[system]["n"] + 1))


def _first(system):
    return "theta" if SYSTEMS[system].get("single") else "theta1"


def _swap_key(system, sign):
    n = SYSTEMS[system]["n"]
    if SYSTEMS[system]["angles"] == "absolute" and n > 1:
        return f"sin_cos[{','.join(f'theta{i}' for i in range(1, n + 1))}]{sign}"
    return f"sin_cos[{_first(system)}]{sign}"


def _all(system, key):
    return f"{key}[1]" if SYSTEMS[system].get("single") else f"{key}_all"


MISTAKES = {
    # id: (mistakes in the derivation, expected diagnosis, systems)
    "inertia_forgotten": (lambda s: dict(drop_inertia=_links(s)), lambda s: _all(s, "no_inertia"),
                          "single double double_abs chain3"),
    "inertia_forgotten_link2": (lambda s: dict(drop_inertia=(2,)), lambda s: "no_inertia[2]",
                                "double double_abs chain3"),
    "inertia_times_own_rate": (lambda s: dict(diag_inertia=(2,)),
                               lambda s: "inertia_diag_only[2]", "double chain3"),
    "inertia_times_own_rates": (lambda s: dict(diag_inertia=(2, 3)),
                                lambda s: "inertia_diag_only_all", "chain3"),
    "point_masses": (lambda s: dict(point_mass=_links(s)), lambda s: _all(s, "point_mass"),
                     "single double double_abs chain3"),
    "point_mass_link2": (lambda s: dict(point_mass=(2,)), lambda s: "point_mass[2]",
                         "double double_abs"),
    "uniform_rods": (lambda s: dict(uniform=_links(s)), lambda s: _all(s, "uniform_rod"),
                     "single double"),
    "parallel_axis_missing": (lambda s: dict(pa_missing=(1,)),
                              lambda s: "parallel_axis_missing[1]", "single double double_abs"),
    "parallel_axis_twice": (lambda s: dict(pa_twice=(1,)), lambda s: "parallel_axis_twice[1]",
                            "single double"),
    "gravity_sign": (lambda s: dict(g_sign=-1), lambda s: "gravity_sign",
                     "single double double_abs chain3"),
    "no_gravity": (lambda s: dict(no_gravity=True), lambda s: "no_gravity", "single double"),
    "weight_of_link1_missing": (lambda s: dict(weight_missing=(1,)),
                                lambda s: "weight_missing[1]", "double double_abs"),
    "height_without_L1": (lambda s: dict(height_no_L=(1,)), lambda s: "height_misses_length[1]",
                          "double double_abs chain3"),
    "velocity_without_L1": (lambda s: dict(vel_no_L=(1,)),
                            lambda s: "velocity_misses_length[1]", "double double_abs"),
    "half_of_T_missing": (lambda s: dict(half=True), lambda s: "kinetic_half",
                          "single double double_abs"),
    "sin_cos_swapped_plus": (lambda s: dict(swap="+"), lambda s: _swap_key(s, "+"),
                             "single double double_abs"),
    "sin_cos_swapped_minus": (lambda s: dict(swap="-"), lambda s: _swap_key(s, "-"),
                              "single double double_abs chain3"),
    "other_angle_convention": (
        lambda s: dict(angles="absolute" if SYSTEMS[s]["angles"] == "relative" else "relative"),
        lambda s: "angles_absolute" if SYSTEMS[s]["angles"] == "relative" else "angles_relative",
        "double double_abs chain3"),
    "coupling_sign": (lambda s: dict(coupling=-1), lambda s: "coupling_sign", "double double_abs"),
    "coupling_half": (lambda s: dict(coupling=sp.Rational(1, 2)), lambda s: "coupling_half",
                      "double"),
    "point_masses_and_gravity_sign": (
        lambda s: dict(point_mass=_links(s), g_sign=-1),
        lambda s, kind: _all(s, "point_mass") + ("" if kind in ("mass_matrix", "kinetic_energy")
                                                 else "+gravity_sign"),
        "single double"),
    "torque_forgotten": (lambda s: dict(torque=False), lambda s: "inputs_missing",
                         "double_ft single_ft"),
    "friction_forgotten": (lambda s: dict(friction=False), lambda s: "friction_missing",
                           "double_ft single_ft"),
}
CASES = [(mid, system) for mid, (_, _, systems) in MISTAKES.items() for system in systems.split()]


@pytest.mark.parametrize("mistake,system", CASES, ids=[f"{m}-{s}" for m, s in CASES])
def test_mistake_fails_with_its_diagnosis(mistake, system):
    make, expected, _ = MISTAKES[mistake]
    right = student(system)
    wrong = student(system, tuple(sorted(make(system).items())))
    mdl = model(system)
    checked = 0
    for kind in QUANTITIES:
        same = check.compare(right[kind], wrong[kind]).status == "pass"
        result = getattr(check, kind)(wrong[kind], mdl)
        if same:
            assert result.status == "pass", (kind, result.text())
            continue
        checked += 1
        assert result.status == "fail", (kind, result.text())
        want = expected(system, kind) if expected.__code__.co_argcount == 2 else expected(system)
        assert want in _named(result), (kind, result.text())
        assert result.diagnosis.startswith("Your ")
    assert checked, "the mistake changed nothing"


# --- mistakes made on the equations directly ---------------------------------------------------
def _split_rates(expr, rates):
    """Terms of an expanded expression by their degree pattern in the rates."""
    out = {"none": 0, "square": 0, "cross": 0, "linear": 0}
    for term in sp.Add.make_args(sp.expand(expr)):
        degrees = [sp.degree(term, r) for r in rates]
        total = sum(degrees)
        key = ("none" if total == 0 else "linear" if total == 1 else
               "square" if max(degrees) == 2 else "cross")
        out[key] += term
    return out


@functools.lru_cache(maxsize=None)
def _forcing_mistakes(system):
    s = student(system)
    f, q, rates = s["forcing"], s["q"], s["rates"]
    zero_q = {x: 0 for x in q}
    parts = [_split_rates(e, rates) for e in f]
    G = -sp.Matrix([p["none"] for p in parts])
    J = G.jacobian(q).subs(zero_q)
    lin = J * sp.Matrix(q)
    sq = sp.Matrix([p["square"] for p in parts])
    cross = sp.Matrix([p["cross"] for p in parts])
    rest = sp.Matrix([p["linear"] for p in parts])
    out = {"forcing_negated": -f,
           "small_angle_gravity": f + G - lin - G.subs(zero_q)}
    if len(q) > 1:
        out.update({
            "coriolis_missing": -G + rest,
            "centrifugal_missing": -G + cross + rest,
            "coriolis_cross_missing": -G + sq + rest,
            "coriolis_cross_half": -G + sq + cross / 2 + rest,
            "coriolis_sign": -G - sq - cross + rest,
        })
    return out


def _forcing_cases():
    cases = []
    for system in ("single", "double", "double_abs", "chain3"):
        keys = ["forcing_negated", "small_angle_gravity"]
        if SYSTEMS[system]["n"] > 1:
            keys += ["coriolis_missing", "centrifugal_missing", "coriolis_sign"]
        if SYSTEMS[system]["n"] > 1 and SYSTEMS[system]["angles"] == "relative":
            keys += ["coriolis_cross_missing", "coriolis_cross_half"]  # absolute: no cross terms
        cases += [(k, system) for k in keys]
    return cases


@pytest.mark.parametrize("key,system", _forcing_cases(),
                         ids=[f"{k}-{s}" for k, s in _forcing_cases()])
def test_forcing_mistakes_are_named(key, system):
    wrong = _forcing_mistakes(system)[key]
    mdl = model(system)
    result = check.forcing(wrong, mdl)
    assert result.status == "fail"
    assert key in _named(result), result.text()
    acc = student(system)["acc"]
    eqs = check.equations(student(system)["mass_matrix"] * acc - wrong, mdl)
    assert eqs.status == "fail" and key in _named(eqs), eqs.text()


def _named(result):
    return [result.details.get("matched")] + result.details.get("also_matches", [])


def test_input_and_friction_sign_mistakes():
    mdl = model("double_ft")
    s = student("double_ft")
    f = s["forcing"]
    tau = {sp.Symbol("tau1"): -sp.Symbol("tau1"), sp.Symbol("tau2"): -sp.Symbol("tau2")}
    assert check.forcing(f.xreplace(tau), mdl).details["matched"] == "input_sign"
    b = {sp.Symbol("b1"): -sp.Symbol("b1"), sp.Symbol("b2"): -sp.Symbol("b2")}
    assert check.forcing(f.xreplace(b), mdl).details["matched"] == "friction_sign"


@pytest.mark.parametrize("system", ["double", "double_abs", "chain3"])
def test_mass_matrix_mistakes_are_named(system):
    M = student(system)["mass_matrix"]
    mdl = model(system)
    n = M.shape[0]
    rev = list(reversed(range(n)))
    perm = ",".join(map(str, rev))
    cases = {f"order[{perm}]": M.extract(rev, rev), f"row_order[{perm}]": M.extract(rev,
                                                                                    list(range(n))),
             "diagonal_from_T": M - sp.diag(*[M[i, i] / 2 for i in range(n)])}
    if n == 2:
        cases["offdiag_sign"] = sp.Matrix([[M[0, 0], -M[0, 1]], [-M[1, 0], M[1, 1]]])
    for key, answer in cases.items():
        result = check.mass_matrix(answer, mdl)
        assert result.status == "fail" and key in _named(result), result.text()


def test_numbers_instead_of_parameters_are_explained():
    mdl = model("double")
    M = student("double")["mass_matrix"]
    numbers = M.subs({sp.Symbol(k): v for k, v in mdl.defaults().items() if k in ("L1", "a2")})
    result = check.mass_matrix(numbers, mdl)
    assert result.status == "fail"
    assert "uses numbers where the model has the parameters L1 and a2" in result.diagnosis


def test_unexplained_difference_names_entries_and_symbols():
    mdl = model("double")
    M = student("double")["mass_matrix"]
    wrong = M + sp.Matrix([[sp.Symbol("m2") * sp.Symbol("L2") ** 2, 0], [0, 0]])
    result = check.mass_matrix(wrong, mdl)
    assert result.status == "fail" and result.wrong_entries == [(0, 0)]
    assert result.message == "M[0, 0] differs from the model's mass matrix."
    assert "M[0, 0] differs by terms that involve L2 and m2" in result.diagnosis
    asym = M + sp.Matrix([[0, sp.Symbol("m1")], [0, 0]])
    assert "not symmetric: M[0, 1] != M[1, 0]" in check.mass_matrix(asym, mdl).diagnosis
    sign = check.forcing(-student("double")["forcing"] * 3, mdl)
    assert "is -3 times the expected value" in sign.diagnosis


# --- potential and kinetic energy --------------------------------------------------------------
def test_potential_energy_up_to_a_constant():
    mdl = model("double")
    V = student("double")["potential_energy"]
    m1, m2, g, a1, L1, a2 = sp.symbols("m1 m2 g a1 L1 a2")
    lowest = V + m1 * g * a1 + m2 * g * (L1 + a2)
    result = check.potential_energy(lowest, mdl)
    assert result.status == "pass"
    assert "up to a constant" in result.message and "a1*g*m1" in result.message
    assert check.potential_energy(lowest, mdl, constant=False).status == "fail"
    assert check.potential_energy(V + sp.Symbol("theta1") * g, mdl).status == "fail"


def test_potential_energy_small_angle():
    mdl = model("single")
    m, g, a, th = sp.symbols("m g a theta")
    result = check.potential_energy(m * g * a * th ** 2 / 2, mdl)
    assert result.status == "fail" and result.details["matched"] == "small_angle_gravity"
    r = check.forcing(-m * g * a * th, mdl)
    assert r.details["matched"] == "small_angle_gravity"
    assert "sin(theta) ~ theta" in r.diagnosis


# --- full equations of motion ---------------------------------------------------------------------
@pytest.mark.parametrize("system", ["single", "double", "double_abs", "double_ft"])
def test_equation_conventions_pass_and_are_named(system):
    s = student(system)
    M, F, acc = s["mass_matrix"], s["forcing"], s["acc"]
    mdl = model(system)
    n = M.shape[0]
    E = M * acc - F
    conventions = {
        "as generated": E,
        "other side": F - M * acc,
        "matrix equation": sp.Eq(M * acc, F),
        "list of equations": [sp.Eq(F[i], (M * acc)[i]) for i in range(n)],
        "scaled": E * 2,
        "floats": E.evalf(),
    }
    if n > 1:
        conventions["reordered"] = E.extract(list(reversed(range(n))), [0])
        conventions["combined"] = sp.Matrix([E[0] + E[1]] + list(E[1:]))
    # what sp.solve(eqs, accelerations, dict=True) returns (LU: solve itself is slow here)
    conventions["solved"] = [dict(zip(acc, M.LUsolve(F)))]
    expected = {"as generated": "as generated", "other side": "everything on the other side",
                "reordered": "in another order", "solved": "solved for the accelerations",
                "combined": "constant combinations", "scaled": "multiplied by 2"}
    for name, answer in conventions.items():
        result = check.equations(answer, mdl)
        assert result.status == "pass", (name, result.text())
        if name in expected:
            assert expected[name] in result.details["convention"], (name, result.details)


def test_equation_mistakes_name_the_rows():
    mdl = model("double")
    s = student("double")
    E = s["mass_matrix"] * s["acc"] - s["forcing"]
    wrong = sp.Matrix([E[0], E[1] + sp.Symbol("m2") * sp.Symbol("g")])
    result = check.equations(wrong, mdl)
    assert result.status == "fail" and result.wrong_entries == [(1, 0)]
    assert result.message == "equation 1 is not satisfied by the model's motion."
    nonlinear = check.equations([E[0] * s["acc"][0], E[1]], mdl)
    assert "not linear in the accelerations" in nonlinear.message
    dependent = check.equations([E[0], 2 * E[0]], mdl)
    assert "do not determine the accelerations" in dependent.message
    static = check.equations(list(s["forcing"]), mdl)
    assert static.status == "invalid" and "contain no accelerations" in static.message


# --- linearization -----------------------------------------------------------------------------
def _linear(system, q0):
    s = student(system)
    q, rates = s["q"], s["rates"]
    at = dict(zip(q, q0))
    at.update({r: 0 for r in rates})
    M = s["mass_matrix"].subs(at)
    F = s["forcing"]
    inputs = [sym for sym in sorted(F.free_symbols, key=str) if sym.name.startswith("tau")]
    Jq, Jr = F.jacobian(q).subs(at), F.jacobian(inputs).subs(at) if inputs else None
    Jv = F.jacobian(rates).subs(at)
    n = len(q)
    Minv = M.inv()
    A = sp.zeros(2 * n)
    A[:n, n:] = sp.eye(n)
    A[n:, :n] = Minv * Jq
    A[n:, n:] = Minv * Jv
    if inputs:
        B = sp.zeros(2 * n, len(inputs))
        B[n:, :] = Minv * Jr
        return A, B, Jq, Jr
    return A, None, Jq, None


def test_linearization_pass_and_wrong_equilibrium():
    mdl = model("double_ft")
    A, B, Jq, Jr = _linear("double_ft", [0, 0])
    assert check.linearization((A, B), mdl).status == "pass"
    assert check.linearization({"A": A, "B": B}, mdl).status == "pass"
    Au, Bu, _, _ = _linear("double_ft", [sp.pi, 0])
    assert check.linearization((Au, Bu), mdl, equilibrium={"theta1": sp.pi}).status == "pass"
    wrong = check.linearization((Au, Bu), mdl)
    assert wrong.status == "fail"
    assert wrong.details["matched"] == "lin:equilibrium[theta1]", wrong.text()
    assert "theta1 = pi" in wrong.diagnosis
    no_inv = A.copy()
    no_inv[2:, :2] = Jq
    no_inv[2:, 2:] = _linear("double_ft", [0, 0])[0][2:, 2:] * 0 + \
        student("double_ft")["forcing"].jacobian(student("double_ft")["rates"]).subs(
            {sp.Symbol(n): 0 for n in ("theta1", "theta2", "theta1_dot", "theta2_dot")})
    B_no_inv = sp.zeros(4, 2)
    B_no_inv[2:, :] = Jr
    r = check.linearization((no_inv, B_no_inv), mdl)
    assert r.details.get("matched") == "lin:no_mass_inverse", r.text()


def test_linearization_numeric_and_state_order():
    mdl = model("double")
    A, _, _, _ = _linear("double", [0, 0])
    numeric = np.array(A.subs(mdl.defaults()).evalf(), dtype=float)
    assert check.linearization(numeric, mdl).status == "pass"
    assert check.linearization(np.round(numeric, 2), mdl).status == "fail"
    order = [0, 2, 1, 3]
    r = check.linearization(A.extract(order, order), mdl)
    assert r.details.get("matched") == "lin:interleaved", r.text()
    r = check.linearization(A.subs(sp.Symbol("I2"), 0), mdl)
    assert r.details.get("matched") == "no_inertia[2]", r.text()
    assert "only parameters" in check.linearization(A + sp.Symbol("theta1") * sp.eye(4),
                                                    mdl).message


# --- bad input ---------------------------------------------------------------------------------
BAD = [
    (..., "unanswered", "not answered yet"),
    (None, "unanswered", "not answered yet"),
    ([[..., ...], [..., ...]], "unanswered", "not answered yet"),
    ([[sp.Symbol("m1"), ...], [0, 1]], "unanswered", "entries [0, 1] are still `...`"),
    ("m1*L1**2", "invalid", "is text"),
    (True, "invalid", "`==` (which compares)"),
    ({"M": 1}, "invalid", "is a dict"),
    ({1, 2}, "invalid", "is a set"),
    (len, "invalid", "is a function"),
    ([[1, 2], [3]], "invalid", "rows of your matrix have different lengths"),
    ([[[1]], [[2]]], "invalid", "nested three levels deep"),
    (sp.Matrix([[1, 2, 3], [4, 5, 6]]), "invalid", "must be square"),
    (sp.eye(3), "invalid", "must be 2x2"),
    (sp.Matrix([[sp.Symbol("l1"), 0], [0, 1]]), "invalid",
     "`l1` is not a symbol of this model; did you mean `L1`?"),
    (sp.Matrix([[sp.Symbol("theta_1"), 0], [0, 1]]), "invalid", "did you mean `theta1`?"),
    (sp.Matrix([[sp.Symbol("x"), 0], [0, 1]]), "invalid", "`x` is not a symbol of this model."),
    (sp.Matrix([[sp.zoo, 0], [0, 1]]), "invalid", "infinite or undefined"),
    (sp.Matrix([[sp.Function("f")(sp.Symbol("m1")), 0], [0, 1]]), "invalid",
     "undefined function f(m1)"),
    (sp.Matrix([[sp.Symbol("theta1_dot"), 0], [0, 1]]), "fail",
     "depends only on the coordinates and the parameters; yours contains theta1_dot"),
    (sp.MatrixSymbol("M", 2, 2), "invalid", "symbolic matrix"),
    (sp.Eq(sp.Symbol("m1") + 1, 2), "invalid", "is an equation"),
]


@pytest.mark.parametrize("answer,status,text", BAD, ids=[b[2][:30] for b in BAD])
def test_bad_mass_matrix_input(answer, status, text):
    result = check.mass_matrix(answer, model("double"))
    assert result.status == status, result.text()
    assert text in result.message, result.message
    assert not result.equivalent and result.score == 0


def test_bad_input_of_other_quantities():
    mdl = model("double")
    th1dd = sp.Symbol("theta1_ddot")
    assert "a column of 2 entries" in check.forcing(sp.eye(2), mdl).message
    assert "needs 2 entries" in check.forcing([1, 2, 3], mdl).message
    assert "holds no accelerations" in check.forcing([th1dd, 0], mdl).message
    assert "depends on the configuration only" in check.potential_energy(
        sp.Symbol("theta1_dot"), mdl).message
    assert "a single expression" in check.kinetic_energy([1, 2], mdl).message
    assert "did you mean `theta1_dot`?" in check.kinetic_energy(sp.Symbol("dtheta1"), mdl).message
    assert "did you mean `theta2_dot`?" in check.kinetic_energy(sp.Symbol("omega2"), mdl).message
    assert "did you mean `theta1`?" in check.kinetic_energy(sp.Symbol("θ1"), mdl).message
    assert "unknown option 'qustion'" in check.mass_matrix(sp.eye(2), mdl, qustion=1).message
    single = model("single")
    assert "give the pair (A, B)" in check.linearization(sp.eye(2), model("single_ft")).message
    assert check.linearization((..., ...), single).status == "unanswered"


def test_checks_never_raise_on_odd_objects():
    mdl = model("double")
    odd = [object(), 1j, np.float64("nan"), sp.S.true, [], sp.Matrix([[sp.oo, 1], [1, 1]]),
           sp.Integral(sp.Symbol("m1"), sp.Symbol("m1")), sp.Derivative(sp.Symbol("m1"), "x")]
    for kind in ("mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations",
                 "linearization"):
        for answer in odd:
            result = getattr(check, kind)(answer, mdl)
            assert result.status in ("invalid", "fail", "unanswered"), (kind, answer)
            assert result.message


# --- registry, grader's verdict, rendering ------------------------------------------------------
def test_registry_records_and_verdict_reproduces():
    check.clear()
    mdl = model("double")
    M = student("double")["mass_matrix"]
    r1 = check.mass_matrix(M, mdl, question="q1", points=2)
    r2 = check.forcing([0, 0], mdl, question="q2", points=3, hidden=True)
    check.mass_matrix(M.subs(sp.Symbol("I2"), 0), mdl, question="q1", points=2)  # cell re-run
    assert [r["question"] for r in check.REGISTRY] == ["q1", "q2"]
    rec = check.REGISTRY[0]
    assert rec["model"] == {"builder": "double_pendulum",
                            "options": {"angles": "relative", "friction": False, "torque": False}}
    assert rec["kind"] == "mass_matrix" and rec["points"] == 2 and rec["status"] == "fail"
    assert check.REGISTRY[1]["hidden"] is True
    assert r1.score == 2.0 and r2.score == 0.0
    again = check.verdict(rec["kind"], M, rec["model"], **rec["options"], points=rec["points"])
    assert again.status == "pass" and again.score == 2.0
    assert check.verdict("mass_matrix", M, {"builder": "os.system", "options": {}}).status == \
        "invalid"
    check.clear()


def test_result_rendering_and_hidden_note():
    mdl = model("single")
    r = check.mass_matrix(sp.Symbol("m") * sp.Symbol("a") ** 2, mdl, question="q", points=1)
    html = r._repr_html_()
    assert "✗" in html and "Diagnosis" in html and "question q" in html
    assert str(r).startswith("✗ mass matrix [question q, 0/1 points]:")
    assert not r and r.to_dict()["status"] == "fail"
    with pytest.raises(check.CheckFailed):
        r.require()
    check.hidden_checks(True)
    try:
        note = check.mass_matrix(..., mdl)
        assert "Only the visible checks were run" in str(note)
        assert "Only the visible checks were run" in note._repr_html_()
    finally:
        check.hidden_checks(False)
    check.clear()


# --- the Furuta pendulum: spatial, full inertia tensors, a DC motor -------------------------
@functools.lru_cache(maxsize=None)
def furuta():
    from course_lib.models.furuta import furuta_pendulum
    mdl = furuta_pendulum()
    eom = mdl.eom
    M = cl.to_plain(eom.mass_matrix)
    F = cl.to_plain(eom.forcing)
    return mdl, M, F, cl.to_plain(eom.kinetic_energy), cl.to_plain(eom.potential_energy)


def test_furuta_rewrites_pass():
    mdl, M, F, T, V = furuta()
    for rewrite in ("expanded", "trig_expanded", "half_angle", "floats", "positive_symbols"):
        f = REWRITES[rewrite]
        for kind, value in (("mass_matrix", M), ("forcing", F), ("kinetic_energy", T),
                            ("potential_energy", V)):
            result = getattr(check, kind)(f(value, None), mdl)
            assert result.status == "pass", (rewrite, kind, result.text())
    dyn = cl.to_dynamic(M, ["theta1", "theta2"])
    assert check.mass_matrix(dyn, mdl).status == "pass"


def test_furuta_mistakes_are_named():
    mdl, M, F, T, V = furuta()
    J2 = mdl.links[1].inertia
    products = {J2[0, 1]: 0, J2[0, 2]: 0, J2[1, 2]: 0}
    tensor = {s: 0 for s in J2.free_symbols}
    g, Vm = sp.Symbol("g"), sp.Symbol("V_m")
    cases = [
        (check.mass_matrix, M.subs(products), "products_of_inertia_missing[2]"),
        (check.mass_matrix, M.subs(tensor), "no_inertia[2]"),
        (check.kinetic_energy, T.subs(tensor), "no_inertia[2]"),
        (check.forcing, F.subs(g, -g), "gravity_sign"),
        (check.forcing, -F, "forcing_negated"),
        (check.forcing, F.subs(Vm, 0), "inputs_missing"),
        (check.potential_energy, -V, "gravity_sign"),
        (check.mass_matrix, 2 * M, "kinetic_half"),
    ]
    for fn, answer, key in cases:
        result = fn(answer, mdl)
        assert result.status == "fail" and key in _named(result), (key, result.text())


def test_furuta_linearization_about_upright():
    mdl, M, F, _, _ = furuta()
    q = sp.symbols("theta1 theta2")
    rates = sp.symbols("theta1_dot theta2_dot")
    Vm = sp.Symbol("V_m")
    up = {q[0]: 0, q[1]: sp.pi, rates[0]: 0, rates[1]: 0, Vm: 0}
    Minv = M.subs(up).inv()
    A = sp.zeros(4)
    A[:2, 2:] = sp.eye(2)
    A[2:, :2] = Minv * F.jacobian(q).subs(up)
    A[2:, 2:] = Minv * F.jacobian(rates).subs(up)
    B = sp.zeros(4, 1)
    B[2:, :] = Minv * F.jacobian([Vm]).subs(up)
    assert check.linearization((A, B), mdl, equilibrium={"theta2": sp.pi}).status == "pass"
    wrong = check.linearization((A, B), mdl)  # the question asks about hanging down
    assert wrong.details.get("matched") == "lin:equilibrium[theta2]", wrong.text()
