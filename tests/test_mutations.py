"""The mutation catalogue: generic over models, and physically what its titles say."""
from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from course_lib.check.evaluate import Program
from course_lib.check.reference import reference
from course_lib.models.mutations import KINDS, Mutation, catalogue, combine

BUILDERS = {
    "single": lambda: cl.single_pendulum(),
    "single_ft": lambda: cl.single_pendulum(friction=True, torque=True),
    "double": lambda: cl.double_pendulum(),
    "double_abs": lambda: cl.double_pendulum(angles="absolute"),
    "double_ft": lambda: cl.double_pendulum(friction=True, torque=True),
    "chain3": lambda: cl.pendulum_chain(3),
    "chain3_abs": lambda: cl.pendulum_chain(3, angles="absolute"),
}
try:  # the Furuta pendulum: spatial, full inertia tensors, a DC motor
    from course_lib.models.furuta import furuta_pendulum
    BUILDERS["furuta"] = lambda: furuta_pendulum()
except ImportError:  # pragma: no cover - the model arrives with its own issue
    pass
# Coriolis terms with two different rates do not exist when every link has its own absolute
# angle: those mutations are the model itself there (harmless, they can never match).
NO_CROSS_TERMS = {"coriolis_cross_missing", "coriolis_cross_half"}


@functools.lru_cache(maxsize=None)
def model(name):
    return BUILDERS[name]()


def _eval(ref, exprs):
    values, _ = Program([sp.sympify(e) for e in exprs]).run(ref.env)
    return values


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_catalogue_is_generic_and_every_mutation_changes_something(name):
    mdl = model(name)
    muts = catalogue(mdl)
    keys = [m.key for m in muts]
    assert len(keys) == len(set(keys))
    ref = reference(mdl)
    kinds = ("mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations")
    for mut in muts:
        assert mut.kinds <= KINDS and mut.title and mut.explanation.endswith((".", ")"))
        changed = False
        for kind in kinds:
            if kind not in mut.kinds:
                continue
            values = ref.values(kind, mut)
            assert values is not None, (mut.key, kind)
            assert np.isfinite(values).all(), (mut.key, kind)
            base = ref.values(kind)
            changed |= not np.allclose(values, base, rtol=1e-9, atol=1e-12)
        lin = ref.linearization([0.0] * ref.n, [0.0] * len(ref.inputs), mut) \
            if "linearization" in mut.kinds else None
        if lin is not None:
            changed |= not np.allclose(lin, ref.linearization([0.0] * ref.n,
                                                                [0.0] * len(ref.inputs)))
        if not changed and mut.key in NO_CROSS_TERMS and "absolute" in mdl.name:
            continue
        assert changed, f"{mut.key} changes nothing in {mdl.name}"


def test_expected_mutations_exist():
    keys = {m.key for m in catalogue(model("double"))}
    for key in ("no_inertia[1]", "no_inertia[2]", "no_inertia_all", "inertia_diag_only[2]",
                "point_mass[2]", "point_mass_all", "uniform_rod_all", "parallel_axis_missing[1]",
                "parallel_axis_twice[2]", "gravity_sign", "no_gravity", "weight_missing[2]",
                "height_misses_length[1]", "velocity_misses_length[1]", "angles_absolute",
                "coriolis_missing", "centrifugal_missing", "coriolis_cross_missing",
                "coriolis_cross_half", "coriolis_sign", "kinetic_half", "diagonal_from_T",
                "coupling_half", "coupling_sign", "offdiag_sign", "forcing_negated",
                "sin_cos[theta1]+", "sin_cos[theta2]-", "sin_cos[theta1,theta2]+",
                "small_angle_gravity", "small_angle_all", "order[1,0]", "row_order[1,0]"):
        assert key in keys, key
    abs_keys = {m.key for m in catalogue(model("double_abs"))}
    assert "angles_relative" in abs_keys and "inertia_diag_only[2]" not in abs_keys
    ft_keys = {m.key for m in catalogue(model("double_ft"))}
    assert {"inputs_missing", "input_sign", "friction_missing", "friction_sign"} <= ft_keys
    single = {m.key for m in catalogue(model("single"))}
    assert "no_inertia_all" not in single and "coriolis_missing" not in single


@pytest.mark.parametrize("name", ["double", "double_abs", "double_ft", "chain3"] +
                         (["furuta"] if "furuta" in BUILDERS else []))
def test_numeric_split_matches_the_symbolic_one(name):
    mdl = model(name)
    ref = reference(mdl)
    eom = mdl.eom
    P = ref.pieces()
    cor = -(eom.coriolis * eom.u)
    np.testing.assert_allclose(P["Cor"], _eval(ref, cor), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(P["G"], _eval(ref, eom.gravity), rtol=1e-9, atol=1e-9)
    act = eom.actuation * eom.inputs if len(eom.inputs) else sp.zeros(eom.n, 1)
    Q = eom.forcing - cor + eom.gravity - act  # friction: what remains
    np.testing.assert_allclose(P["Fr"], _eval(ref, Q), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(P["Act"], _eval(ref, act), rtol=1e-9, atol=1e-9)
    # centrifugal: the squares of single rates in -C q'
    rates = list(eom.u)
    cen = sum((cor.xreplace({r: 0 for r in rates if r is not rj}) for rj in rates),
              sp.zeros(eom.n, 1))
    np.testing.assert_allclose(P["Cen"], _eval(ref, cen), rtol=1e-9, atol=1e-9)
    # gravity linearized about q = 0
    zero = {q: 0 for q in eom.q}
    glin = eom.gravity.subs(zero) + eom.gravity.jacobian(eom.q).subs(zero) * eom.q
    np.testing.assert_allclose(P["Glin"], _eval(ref, glin), rtol=1e-9, atol=1e-9)
    V = eom.potential_energy
    grad = sp.Matrix([V.diff(q) for q in eom.q]).subs(zero)
    V2 = V.subs(zero) + (grad.T * eom.q)[0] + (eom.q.T * sp.hessian(V, eom.q).subs(zero) *
                                                eom.q)[0] / 2
    np.testing.assert_allclose(P["V2"], _eval(ref, [V2])[0], rtol=1e-9, atol=1e-9)


def test_mean_mass_matrix_is_the_configuration_independent_part():
    mdl = model("double")
    ref = reference(mdl)
    M = mdl.eom.mass_matrix
    trig = {f: 0 for f in M.atoms(sp.sin, sp.cos)}
    np.testing.assert_allclose(ref.pieces()["Mc"].reshape(4, -1), _eval(ref, M.xreplace(trig)),
                               rtol=1e-9, atol=1e-12)


def _by_key(name):
    return {m.key: m for m in catalogue(model(name))}


@pytest.mark.parametrize("name", ["double", "chain3"])
def test_substitution_mutations_are_the_substituted_equations(name):
    mdl = model(name)
    ref = reference(mdl)
    muts = _by_key(name)
    eom = mdl.eom
    s = mdl.symbols
    cases = {
        "no_inertia[2]": {s["I2"]: 0},
        "point_mass[2]": {s["I2"]: 0, s["a2"]: s["L2"]},
        "uniform_rod[1]": {s["a1"]: s["L1"] / 2, s["I1"]: s["m1"] * s["L1"] ** 2 / 12},
        "gravity_sign": {s["g"]: -s["g"]},
    }
    for key, subs in cases.items():
        for kind, expr in (("mass_matrix", eom.mass_matrix), ("forcing", eom.forcing)):
            want = _eval(ref, expr.subs(subs))
            np.testing.assert_allclose(ref.values(kind, muts[key]), want, rtol=1e-9, atol=1e-12,
                                       err_msg=f"{key} {kind}")


def test_inertia_on_the_diagonal_only():
    mdl = model("double")
    ref = reference(mdl)
    I2 = mdl.symbols["I2"]
    M = mdl.eom.mass_matrix.subs(I2, 0) + sp.Matrix([[0, 0], [0, I2]])
    np.testing.assert_allclose(ref.values("mass_matrix", _by_key("double")["inertia_diag_only[2]"]),
                               _eval(ref, M), rtol=1e-12)


def test_angle_convention_mutation_is_the_variant_model():
    mdl = model("double")
    ref = reference(mdl)
    other = cl.double_pendulum(angles="absolute")
    want = _eval(ref, other.eom.mass_matrix)
    got = ref.values("mass_matrix", _by_key("double")["angles_absolute"])
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_wording_names_the_model_symbols():
    muts = _by_key("double")
    assert "theta1_dot + theta2_dot" in muts["no_inertia[2]"].explanation
    assert "M[0, 0], M[0, 1] and M[1, 1]" in muts["no_inertia[2]"].explanation
    assert muts["point_mass[2]"].title == "link 2 is a point mass at its end (a2 = L2, I2 = 0)"
    single = _by_key("single")
    assert single["no_inertia[1]"].title.startswith("the link has no rotational inertia (I = 0")
    assert "I + m*a**2" in single["parallel_axis_missing[1]"].explanation
    rel = _by_key("double_abs")["angles_relative"]
    assert "measured from the downward vertical" in rel.explanation


def test_combinations():
    muts = _by_key("double")
    both = combine(muts["point_mass_all"], muts["gravity_sign"])
    assert both.key == "point_mass_all+gravity_sign"
    assert both.title.startswith("every link is a point mass at its end, and gravity acts")
    assert combine(muts["no_inertia[1]"], muts["point_mass[1]"]) is None  # same family
    mixed = Mutation("x", "t", "e.", "other", subs={"g": sp.Integer(0)})
    assert combine(muts["gravity_sign"], mixed) is None  # both substitute g
    ref = reference(model("double"))
    s = model("double").symbols
    subs = {s["I1"]: 0, s["I2"]: 0, s["a1"]: s["L1"], s["a2"]: s["L2"], s["g"]: -s["g"]}
    np.testing.assert_allclose(ref.values("forcing", both),
                               _eval(ref, model("double").eom.forcing.subs(subs)), rtol=1e-9)


def test_a_model_without_builder_gets_diagnoses_too():
    built = cl.double_pendulum()
    custom = cl.models.Model(name="my pendulum", system=built.system, parameters=built.parameters,
                             derived={"kinetic_energy": built.kinetic_energy,
                                      "potential_energy": built.potential_energy},
                             links=built.links, gravity=built.gravity)
    keys = {m.key for m in catalogue(custom)}
    assert "no_inertia[2]" in keys and not any(k.startswith("angles_") for k in keys)
    from course_lib import check
    I2 = built.symbols["I2"]
    M = cl.to_plain(built.eom.mass_matrix.subs(I2, 0))
    assert check.mass_matrix(M, custom).details["matched"] == "no_inertia[2]"


# --- providers by topology, parameter roles ------------------------------------------------------
from dataclasses import replace as _replace  # noqa: E402

from course_lib.models.base import Parameter  # noqa: E402
from course_lib.models.mutations import PROVIDERS, providers  # noqa: E402

_CHAIN_FAMILIES = set(PROVIDERS["serial_chain"]["families"])
_CHAIN_WORDS = ("relative to the link before", "joint", "at its end", "mid-length", "uniform",
                "relative", "absolute", "v_joint")


def _family(key):
    return {k.split("[")[0].removesuffix("_all") for k in key.split("+")}


def test_every_model_declares_its_topology():
    assert providers(model("double")) == ("core", "serial_chain")
    if "furuta" in BUILDERS:
        assert providers(model("furuta")) == ("core", "serial_chain", "spatial")
    with pytest.raises(ValueError, match="unknown topology 'ring'; use some of serial_chain"):
        _replace(model("double"), topology=("ring",))


def test_the_families_register_the_providers_in_the_order_of_the_mistakes():
    from course_lib import families
    from course_lib.models import mutations
    order = lambda: {place: [name for name, _, _ in rows]  # noqa: E731
                     for place, rows in mutations._CONTRIBUTIONS.items()}
    assert list(PROVIDERS) == ["core", "serial_chain", "spatial", "closed_loop",
                               "parallel_platform", "vehicle"]
    before = order(), {k: dict(v) for k, v in PROVIDERS.items()}
    assert before[0] == {"inertia": ["serial_chain", "spatial"], "gravity": ["serial_chain"],
                         "core": ["core"],
                         "mechanism": ["closed_loop", "parallel_platform", "vehicle"]}
    families.register_all()   # idempotent
    assert (order(), {k: dict(v) for k, v in PROVIDERS.items()}) == before
    with pytest.raises(ValueError, match="the places are"):
        mutations.contribute("core", lambda W, model: [], place="first")


@pytest.mark.parametrize("name", ["double", "chain3"])
def test_a_closed_loop_gets_no_chain_mistakes(name):
    loop = _replace(model(name), topology=("closed_loop",))
    keys = [m.key for m in catalogue(loop)]
    assert keys and not any(_family(k) & _CHAIN_FAMILIES for k in keys)
    assert {m.provider for m in catalogue(loop)} == {"core"}
    assert any(_family(k) & _CHAIN_FAMILIES for k in (m.key for m in catalogue(model(name))))


def test_a_wrong_answer_on_a_closed_loop_never_gets_a_chain_diagnosis():
    from course_lib import check
    chain = model("double")
    loop = _replace(chain, topology=("closed_loop",))
    s = chain.symbols
    M = cl.to_plain(chain.eom.mass_matrix)
    I2 = s["I2"]
    diag_only = M.subs(I2, 0) + sp.Matrix([[0, 0], [0, I2]])   # the relative-angle mistake
    half_coupling = M.subs(s["L1"], s["L1"] / 2)                  # no physics story at all
    on_chain = check.mass_matrix(diag_only, chain)
    assert on_chain.details["matched"] == "inertia_diag_only[2]"
    for answer in (diag_only, half_coupling, M.subs(s["a2"], s["L2"])):
        r = check.mass_matrix(answer, loop)
        assert r.status == "fail"
        matched = [r.details.get("matched"), *r.details.get("also_matches", []),
                   (r.details.get("partial_match") or {}).get("mutation")]
        assert not any(_family(k) & _CHAIN_FAMILIES for k in matched if k), r.text()
        assert not any(w in (r.diagnosis or "") for w in _CHAIN_WORDS), r.text()
    r = check.mass_matrix(half_coupling, loop)
    assert "differs by terms that involve" in r.diagnosis and "L1" in r.diagnosis
    r = check.forcing(-cl.to_plain(chain.eom.forcing), loop)  # a core mistake is still named
    assert r.details["matched"] == "forcing_negated"


def test_friction_is_found_by_its_role_not_its_name():
    base = model("double_ft")

    def with_roles(role_of):
        params = tuple(Parameter(p.symbol, p.description, p.unit, p.default, role=role_of(p))
                       for p in base.parameters)
        return _replace(base, parameters=params)
    keys = {m.key for m in catalogue(base)}
    assert {"friction_missing", "friction_sign"} <= keys
    unnamed = with_roles(lambda p: None)  # b1, b2 without their role: no friction story
    assert not {"friction_missing", "friction_sign"} & {m.key for m in catalogue(unnamed)}
    friction = [p.name for p in base.parameters if p.role == "friction"]
    assert friction == ["b1", "b2"]


def test_parameter_roles_are_declared_and_checked():
    roles = {p.name: p.role for p in model("double").parameters}
    assert roles == {"m1": "mass", "L1": "length", "a1": "com", "I1": "inertia", "m2": "mass",
                     "L2": "length", "a2": "com", "I2": "inertia", "g": "gravity"}
    if "furuta" in BUILDERS:
        assert all(p.role for p in model("furuta").parameters)
    with pytest.raises(ValueError, match="unknown role 'weight'; use one of mass, inertia"):
        Parameter(sp.Symbol("m"), "mass", "kg", 1.0, role="weight")


@pytest.mark.parametrize("name,other", [("double_ft", dict(angles="absolute", friction=True,
                                                            torque=True)),
                                        ("chain3_abs", dict(n=3, angles="relative"))])
def test_angle_convention_by_coordinate_map_equals_the_rebuilt_variant(name, other):
    """The variant's values by a transform of this model's (no second derivation) equal those
    of the variant model derived by Kane's method."""
    mdl = model(name)
    ref = reference(mdl)
    rebuilt = mdl.builder(**{**mdl.options, **other}) if "n" not in other else \
        cl.pendulum_chain(**other)
    key = "angles_absolute" if other["angles"] == "absolute" else "angles_relative"
    mutation = {m.key: m for m in catalogue(mdl)}[key]
    assert mutation.coordinate_map is not None
    eom = rebuilt.eom
    for kind, exprs in (("mass_matrix", eom.mass_matrix), ("forcing", eom.forcing),
                        ("kinetic_energy", [eom.kinetic_energy]),
                        ("potential_energy", [eom.potential_energy])):
        np.testing.assert_allclose(ref.values(kind, mutation), _eval(ref, exprs), rtol=1e-10,
                                   atol=1e-12, err_msg=kind)


def test_the_angle_convention_is_diagnosed_without_deriving_the_variant(monkeypatch):
    """The other convention's values come from a transform of the model's own (no second
    Kane derivation on the first check)."""
    from course_lib import check
    from course_lib.check.reference import clear_cache
    other = cl.double_pendulum(angles="absolute")
    M_abs = cl.to_plain(other.eom.mass_matrix)
    mdl = cl.double_pendulum()
    clear_cache()

    def refuse(self, **changes):
        raise AssertionError("the variant model was built")
    monkeypatch.setattr(cl.models.Model, "variant", refuse)
    r = check.mass_matrix(M_abs, mdl)
    assert r.details["matched"] == "angles_absolute"


@pytest.mark.parametrize("name", ["double_ft", "chain3"])
def test_prefetched_pieces_give_the_same_values(name):
    from course_lib.check.reference import Reference
    one, batch = Reference(model(name)), Reference(model(name))
    for kind in ("mass_matrix", "forcing", "equations", "gravity"):
        muts = [m for m in one.catalogue() if kind in m.kinds]
        batch.prefetch(kind, muts)
        for m in muts:
            a, b = one.values(kind, m), batch.values(kind, m)
            assert (a is None) == (b is None), (kind, m.key)
            if a is not None:
                np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13, err_msg=m.key)


# --- the catalogue four-bar: a closed loop is never diagnosed with a serial chain's story --------
CHAIN_FAMILIES = set(PROVIDERS["serial_chain"]["families"])


def test_the_four_bar_declares_a_closed_loop_and_roles():
    m = cl.four_bar()
    assert providers(m) == ("core", "closed_loop")
    assert {p.name: p.role for p in m.parameters}["I2"] == "inertia"
    assert {p.name: p.role for p in m.parameters}["aP"] == "geometry"   # a coupler point, no com
    keys = {mut.key.split("[")[0] for mut in catalogue(m)}
    assert keys and not keys & CHAIN_FAMILIES


@pytest.mark.parametrize("wrong", ["coupler inertia dropped", "crank inertia doubled",
                                   "scaled", "diagonal of a chain"])
def test_a_wrong_four_bar_answer_gets_no_chain_diagnosis(wrong):
    from course_lib import check
    m = cl.four_bar()
    M = m.eom.mass_matrix
    I1, I2 = m["I1"], m["I2"]
    answer = {"coupler inertia dropped": lambda: M.subs(I2, 0),
              "crank inertia doubled": lambda: M.subs(I1, 2 * I1),
              "scaled": lambda: 1.1 * M,
              # what a student copying the chain's habit writes: each inertia on its own rate
              "diagonal of a chain": lambda: M + sp.Matrix([[I2]])}[wrong]()
    r = check.mass_matrix(cl.to_plain(answer), m)
    assert r.status == "fail"
    matched = [r.details.get("matched")] + list(r.details.get("also_matches", ()))
    assert not {str(k).split("[")[0] for k in matched if k} & CHAIN_FAMILIES, matched
    text = (r.diagnosis or "") + r.message
    assert "relative to" not in text and "absolute" not in text   # no angle-convention story
