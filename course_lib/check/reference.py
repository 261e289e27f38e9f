"""A model's reference answers, evaluated at the check's sample points, and those of its mutations.

:func:`reference` returns, once per model (cached by ``builder`` and ``options``, so the grader
rebuilding a model from its spec finds it warm), a :class:`Reference` that holds

* the compiled mass matrix, forcing, energies and kinematics of ``model.eom``;
* the seeded sample environment of the model's quantities (see :mod:`.sampling`);
* the values, at those points, of every quantity a check asks for (mass matrix, forcing, T, V,
  accelerations, linearization) -- for the model and, lazily, for every mutation of
  :func:`course_lib.models.mutations.catalogue`.

The physical split of the forcing (Coriolis, centrifugal, gravity, friction, actuation) is
computed *numerically*, by evaluating the forcing at transformed sample points: gravity is the
forcing at zero rates and inputs, the Coriolis terms its even part in the rates, friction its odd
part, the small-angle gravity a complex-step derivative about ``q = 0``. No symbolic expansion or
simplification is needed, so even the 4-link chain's reference and its ~80 mutations cost
milliseconds, and a new model needs nothing written for it.
"""
from __future__ import annotations

import itertools

import numpy as np

from ..linear import complex_step_jacobian
from ..symbols import to_plain
from .evaluate import Program, split, stack
from .normalize import AnswerError
from .sampling import SAMPLES, sample

__all__ = ["Reference", "ModelReference", "reference", "model_reference", "model_key", "clear_cache"]

_H = 1e-20  # complex step
_F_VARIANTS = (("keep", "keep"), ("keep", "zero"), ("neg", "zero"), ("zero", "zero"))


def _name(x):
    return str(to_plain(x))


def coordinate_kinds(model) -> dict:
    """``{name: "angle" | "length" | (low, high)}`` from ``model.coordinates``, when declared.

    A coordinate declared as an angle is sampled over a full turn, a length over its declared
    ``range`` (or the default position range); without declarations the checks fall back to
    reading angles off the trigonometric functions of the equations.
    """
    out = {}
    coords = getattr(model, "coordinates", None)
    if not coords:
        return out
    items = coords.items() if isinstance(coords, dict) else ((None, c) for c in coords)
    for key, c in items:
        name = key if isinstance(key, str) else None
        for attr in ("name", "symbol", "coordinate"):
            if name is None and getattr(c, attr, None) is not None:
                name = getattr(c, attr)
        kind = c if isinstance(c, str) else getattr(c, "kind", None)
        if name is None or kind is None:
            continue
        span = getattr(c, "range", None) or getattr(c, "domain", None)
        if kind != "angle" and isinstance(span, (tuple, list)) and len(span) == 2:
            kind = (float(span[0]), float(span[1]))
        out[name if isinstance(name, str) else _name(name)] = kind
    return out


def _shape(model):
    """A cheap fingerprint of what the model is made of (before its equations are formed)."""
    system = getattr(model, "system", None)
    parts = ("bodies", "loads", "actuators", "holonomic_constraints",
             "nonholonomic_constraints")
    sizes = tuple(len(getattr(system, p, ()) or ()) for p in parts) if system is not None else ()
    params = tuple((p.name, float(p.default), getattr(p, "role", None))
                   for p in getattr(model, "parameters", ()))
    coords = tuple((str(getattr(c, "symbol", getattr(c, "name", c))), getattr(c, "kind", None))
                   for c in (getattr(model, "coordinates", None) or ()))
    return (sizes, params, tuple(str(r) for r in getattr(model, "inputs", ())),
            _hashable(getattr(model, "links", ())), str(getattr(model, "gravity", None)),
            coords, tuple(getattr(model, "topology", ()) or ()),
            tuple(getattr(model, "providers", ()) or ()))


def _hashable(links):
    try:
        return hash(tuple(links))
    except TypeError:  # a mutable Matrix in a link (an inertia tensor): its entries
        return hash(tuple(tuple(tuple(v) if hasattr(v, "shape") else v for v in
                                (link.index, link.coordinate, link.mass, link.inertia, link.com,
                                 link.length)) for link in links))


def _content(model):
    """A hash of the equations the reference is computed from, or None before they exist."""
    eom = getattr(model, "_eom", None)
    if eom is None:
        return None
    system = getattr(model, "system", None)
    constraints = tuple(getattr(system, "holonomic_constraints", ()) or ())
    return hash((_flat(eom.mass_matrix), _flat(eom.forcing), _flat(eom.q), constraints))


def _flat(matrix):
    return tuple(matrix.flat()) if hasattr(matrix, "flat") else tuple(matrix)


def _stamp(model):
    """The parts that may be swapped on a model object (not edited in place), held strongly so
    that no new object can take an old one's place unnoticed."""
    eom = getattr(model, "_eom", None)
    return (eom, getattr(eom, "mass_matrix", None), getattr(eom, "forcing", None),
            getattr(model, "parameters", None), getattr(model, "links", None),
            getattr(model, "options", None), getattr(model, "coordinates", None),
            getattr(model, "topology", None), getattr(model, "inputs", None))


def _same(a, b):
    return a is not None and len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


_MEMO = "_check_reference_key"  # where a model object keeps its memoised key (dies with it)


def model_key(model):
    """The identity of a model for caching: its builder, options and content.

    Two models built by the same call share their reference (the grader rebuilding a model from
    its spec finds it warm, without forming its equations again); a model changed after a check
    (another parameter default, its equations replaced) gets a new key, so it is never judged
    against a stale reference. The key of a model object is memoised until one of its parts is
    replaced (``model._eom``, ``model.parameters``, ...); SymPy matrices edited in place are not
    watched (replace the EOM instead, e.g. ``model._eom = model.eom.subs(...)``).

    Examples
    --------
    >>> import course_lib as cl
    >>> model_key(cl.double_pendulum()) == model_key(cl.double_pendulum())
    True
    >>> model_key(cl.double_pendulum()) == model_key(cl.double_pendulum(angles="absolute"))
    False
    """
    stamp, key = getattr(model, "__dict__", {}).get(_MEMO, (None, None))
    now = _stamp(model)
    if _same(stamp, now):
        return key
    builder = getattr(model, "builder", None)
    head = (None if builder is None else (builder.__module__, builder.__name__),
            tuple(sorted((k, repr(v)) for k, v in dict(getattr(model, "options", {}) or
                                                        {}).items())))
    key = head + (_shape(model), _content(model))
    if hasattr(model, "__dict__"):
        model.__dict__[_MEMO] = (now, key)
    return key


_BY_KEY: dict = {}
_CACHE_SIZE = 32


def reference(model) -> "Reference":
    """The cached :class:`Reference` of ``model`` (keyed by :func:`model_key`).

    Examples
    --------
    The gravity torque of a single pendulum at the sample points, split numerically out of the
    forcing, is ``m g a sin(theta)``:

    >>> import numpy as np, course_lib as cl
    >>> ref = reference(cl.single_pendulum())
    >>> G = ref.pieces()["G"][0]
    >>> e = ref.env
    >>> bool(np.allclose(G, e["m"] * e["g"] * e["a"] * np.sin(e["theta"])))
    True
    >>> key = {m.key: m for m in ref.catalogue()}["no_inertia[1]"]
    >>> bool(np.allclose(ref.values("mass_matrix", key)[0], e["m"] * e["a"] ** 2))
    True
    """
    key = model_key(model)
    if key[-1] is None and key[0] is None:  # no builder, no equations yet: form them first
        try:
            _ = model.eom
        except Exception:  # noqa: BLE001 - the reference then holds no EOM (see Reference)
            pass
        key = model_key(model)
    ref = _BY_KEY.get(key)
    if ref is not None and (key if ref.model is model else model_key(ref.model)) != ref.key:
        ref = None  # the model it was built from changed since: never judge against it
    if ref is None:
        while len(_BY_KEY) >= _CACHE_SIZE:  # forget the oldest
            _BY_KEY.pop(next(iter(_BY_KEY)))
        ref = Reference(model)
        ref.key = model_key(model)
        _BY_KEY[key] = _BY_KEY[ref.key] = ref  # also under the key with its equations formed
    return ref


class ModelReference:
    """What the kinds that read only the model get (``Kind.model_only``): the model and a memo.

    The platforms' kinematic checks (inverse kinematics, Jacobians, loop closure, the singular
    angle) compute their references from the model's geometry; a full :class:`Reference` would
    form the platform's equations of motion first (seconds, for nothing they use).
    """

    def __init__(self, model):
        self.model = model
        self._memo = {}

    def memo(self, key, compute):
        """A value computed once per model: ``compute()`` on the first call with ``key``."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]


_MODEL_ONLY: dict = {}


def model_reference(model):
    """The :class:`Reference` of ``model`` if one is cached, else its cached
    :class:`ModelReference`: never forms the model's equations of motion.

    Examples
    --------
    >>> import course_lib as cl
    >>> m = cl.three_rrr()
    >>> ref = model_reference(m)
    >>> model_key(ref.model) == model_key(m), m._eom is None     # the equations not formed
    (True, True)
    """
    key = model_key(model)
    full = _BY_KEY.get(key)
    if full is not None and full.model is model:
        return full
    ref = _MODEL_ONLY.get(key)
    if ref is None or ref.model is not model and model_key(ref.model) != key:
        while len(_MODEL_ONLY) >= _CACHE_SIZE:
            _MODEL_ONLY.pop(next(iter(_MODEL_ONLY)))
        ref = _MODEL_ONLY[key] = ModelReference(model)
    return ref


def clear_cache():
    """Forget every cached reference (the next check of each model starts cold)."""
    _BY_KEY.clear()
    _MODEL_ONLY.clear()


class Pieces:
    """The numeric pieces of one (possibly mutated) model at one environment, computed lazily.

    ``pieces[name]`` for the names of :mod:`course_lib.models.mutations`; ``piece_env`` gives a
    different environment to some pieces; :meth:`overlay` returns a view with some pieces
    replaced by given values.
    """

    def __init__(self, ref, env, piece_env=None, overrides=None, cache=None):
        self.ref = ref
        self.env = env
        self.piece_env = piece_env or {}
        self.overrides = overrides or {}
        self._cache = {} if cache is None else cache

    def overlay(self, overrides):
        return Pieces(self.ref, self.env, self.piece_env, {**self.overrides, **overrides},
                      self._cache)

    def env_for(self, piece):
        return self.piece_env.get(piece, self.env)

    def __getitem__(self, name):
        if name in self.overrides:
            return self.overrides[name]
        env = self.env_for(name)
        key = (name, id(env))
        if name == "T" and self.ref.quadratic:  # T = q'^T M q' / 2 follows M's points
            if "M" in self.overrides:  # an overridden M: this mutation's own T
                return self._compute(name, env)[0]
            key = (name, id(env), id(self.env_for("M")))
        if key not in self._cache:
            self._cache[key] = self._compute(name, env)
        return self._cache[key][0]

    # everything cached keeps its env alive, so id(env) stays unique
    def _compute(self, name, env):
        ref = self.ref
        if name == "M":
            return ref.M(env), env
        if name == "F":
            return ref.F(env), env
        if name in ("G", "Cor", "Fr", "Act"):
            f, f_r0, f_neg, f_0 = ref.F_variants(env)
            value = {"G": -f_0, "Cor": (f_r0 + f_neg) / 2 - f_0, "Fr": (f_r0 - f_neg) / 2,
                     "Act": f - f_r0}[name]
            return value, env
        if name == "Cen":
            return ref.centrifugal(env), env
        if name == "ActCols":
            return ref.actuation_columns(env), env
        if name in ("Glin", "V2"):
            return ref.small_angle(env)[0 if name == "Glin" else 1], env
        if name == "Mc":
            return ref.mean_mass_matrix(env), env
        if name == "T":
            if ref.quadratic:
                M = self["M"]
                rates = np.array([env[r] for r in ref.rates])
                return 0.5 * np.einsum("in,ijn,jn->n", rates, M, rates), env
            return ref.T(env), env
        if name == "V":
            return ref.V(env), env
        if name == "qdot":
            return ref.qdot(env), env
        raise KeyError(f"unknown piece {name!r}")

    # --- derived quantities -----------------------------------------------------------------
    def forcing(self):
        parts = ("Cor", "Fr", "Act", "G")
        if not any(p in self.overrides or p in self.piece_env for p in parts):
            return self["F"]
        return self["Cor"] + self["Fr"] + self["Act"] - self["G"]


class Reference:
    """The numeric reference of one model (see the module docstring).

    Attributes
    ----------
    model : Model
    n : int
    q, rates, accelerations, inputs, parameters : list of str
        Plain names of the coordinates, their rates (the speeds), accelerations, inputs and
        parameters.
    alias : dict of str to str
        Other names students may use for the same quantities (``u1`` -> ``theta1_dot``).
    angles : list of str
        Coordinates that enter through sin/cos.
    env : dict of str to ndarray
        The sample points.
    quadratic : bool
        True when ``T = q'^T M q' / 2`` (scleronomic model).
    """

    def __init__(self, model, *, samples=SAMPLES, seed=0):
        self.model = model
        try:
            eom = model.eom
            self.eom_error = None
        except Exception as err:  # noqa: BLE001 - kinds that need no EOM still work
            eom, self.eom_error = None, err
        self.eom = eom
        self._constraints = None
        if eom is None:
            self._kinematic_only(model)
        else:
            self._from_eom(model, eom)
        kinds = coordinate_kinds(model)
        roles = {}
        for p in self.parameters:
            roles[p] = "negative" if self.defaults[p] < 0 else "parameter"
        for q in self.q:
            kind = kinds.get(q)
            if isinstance(kind, tuple):
                roles[q] = kind
            elif kind == "angle" or kind is None and q in self.angles:
                roles[q] = "angle"
            else:
                roles[q] = "position"
        for r in self.rates + self.accelerations + self.inputs:
            roles[r] = "rate" if r not in self.inputs else "input"
        roles["t"] = "time"
        self.roles = roles
        self.seed = seed
        self.samples = samples
        self.env = sample(roles, size=samples, seed=seed)
        self.names = set(roles) | set(self.alias)
        self._values = {}
        self._variants = {}
        self._subs_programs = {}
        self._catalogue = None
        self._mags = {}
        self._memo = {}
        self._piece_cache = {}
        self._quadratic = None if eom is not None else True

    def _from_eom(self, model, eom):
        self.n = eom.n
        self.q = [_name(q) for q in eom.q]
        self.rates = [_name(u) for u in eom.u]
        self.accelerations = [_name(u.diff()) for u in eom.u]
        self.inputs = [_name(r) for r in eom.inputs]
        self.parameters = [s.name for s in eom.parameters]
        defaults = {p.name: p.default for p in getattr(model, "parameters", ())}
        self.defaults = {p: float(defaults.get(p, 1.0)) for p in self.parameters}
        self.alias = {}
        if eom.lagrangian:
            for u, rate, acc in zip(model.u, self.rates, self.accelerations, strict=False):
                name = _name(u)
                if name != rate:
                    self.alias[name] = rate
                    self.alias[name + "_dot"] = acc
        self.progM = Program(list(eom.mass_matrix))
        self.progF = Program(list(eom.forcing))
        self._progT = None  # formed on first use: T costs as much as the EOM for long chains
        self.progV = Program([eom.potential_energy]) if eom.potential_energy is not None else None
        self.progQd = None if eom.lagrangian else Program(list(eom.qdot))
        trig = self.progM.trig_names | self.progF.trig_names
        if self.progV is not None:
            trig |= self.progV.trig_names
        self.angles = [q for q in self.q if q in trig]

    def _kinematic_only(self, model):
        """Names and constraints of a model whose equations of motion cannot be formed."""
        self.q = [_name(q) for q in model.q]
        self.n = len(self.q)
        self.rates = [q + "_dot" for q in self.q]
        self.accelerations = [q + "_ddot" for q in self.q]
        self.inputs = [_name(r) for r in getattr(model, "inputs", ())]
        self.parameters = [p.name for p in model.parameters]
        self.defaults = {p.name: float(p.default) for p in model.parameters}
        self.alias = {}
        self.progM = self.progF = self.progV = self.progQd = None
        self._progT = False
        prog = self.constraints()
        trig = prog.trig_names if prog is not None else set()
        self.angles = [q for q in self.q if q in trig]

    @property
    def progT(self):
        """The compiled kinetic energy, or None when the model does not give one."""
        if self._progT is None:
            T = self.eom.kinetic_energy
            # a model that does not give its T reports 0: there is no reference to check against
            self._progT = Program([T]) if T is not None and T != 0 else False
        return self._progT or None

    @property
    def quadratic(self) -> bool:
        """True when ``T = q'^T M q' / 2`` (scleronomic model)."""
        if self._quadratic is None:
            self._quadratic = self._check_quadratic()
        return self._quadratic

    def require_eom(self, what):
        """AnswerError (invalid) when the model's equations of motion could not be formed."""
        if self.eom is None:
            raise AnswerError("invalid", f"the equations of motion of this model could not be "
                                         f"formed ({self.eom_error}), so its {what} cannot be "
                                         "checked; tell your instructor.")

    def memo(self, key, compute):
        """A value computed once per reference: ``compute()`` on the first call with ``key``."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]

    def constraints(self):
        """The :class:`Program` of the holonomic constraints ``phi(q) = 0``, or None."""
        if self._constraints is None:
            exprs = []
            if self.eom is not None and len(getattr(self.eom, "holonomic", ()) or ()):
                exprs = list(self.eom.holonomic)
            else:
                system = getattr(self.model, "system", None)
                exprs = list(getattr(system, "holonomic_constraints", ()) or ())
            self._constraint_rows = len(exprs)
            self._constraints = Program(exprs) if exprs else False
        return self._constraints or None

    def output_program(self, name):
        """The compiled ``model.outputs[name]``; AnswerError (invalid) for an unknown name."""
        outputs = getattr(self.model, "outputs", None) or {}
        if name not in outputs:
            known = ", ".join(sorted(outputs)) or "none"
            raise AnswerError("invalid", f"this model has no output {name!r} (its outputs: "
                                         f"{known}); this is a problem in the question itself.")
        return self.memo(("output", name), lambda: Program([outputs[name]], alias=self.alias))

    def constraint_count(self) -> int:
        """The number of holonomic constraints; AnswerError (invalid) when there are none."""
        prog = self.constraints()
        if prog is None:
            raise AnswerError("invalid", "this model has no holonomic constraints (phi(q) = 0), "
                                         "so it has no constraint Jacobian; this is a problem in "
                                         "the question itself, tell your instructor.")
        return self._constraint_rows

    def constraint_values(self, env):
        """``phi(q)`` at ``env``: array (constraints, N)."""
        return self._run(self.constraints(), env)

    # --- programs at environments -----------------------------------------------------------
    def _run(self, prog, env):
        return prog.run(env, magnitudes=False)[0]

    def M(self, env):
        n = self.n
        return self._run(self.progM, env).reshape(n, n, -1)

    def F(self, env):
        return self._run(self.progF, env)

    def _rates_env(self, env, mode, inputs):
        e = dict(env)
        if mode == "zero":
            for r in self.rates:
                e[r] = 0 * env[r]
        elif mode == "neg":
            for r in self.rates:
                e[r] = -env[r]
        elif isinstance(mode, tuple):  # ("only", j, sign)
            _, j, sgn = mode
            for k, r in enumerate(self.rates):
                e[r] = sgn * env[r] if k == j else 0 * env[r]
        if inputs == "zero":
            for r in self.inputs:
                e[r] = 0 * env[r]
        return e

    def F_variants(self, env):
        variants = _F_VARIANTS if self.inputs else _F_VARIANTS[1:]
        envs = [self._rates_env(env, mode, inp) for mode, inp in variants]
        parts = split(self.F(stack(envs)), len(envs))
        if not self.inputs:
            parts = [parts[0]] + parts
        return parts

    def centrifugal(self, env):
        envs = [self._rates_env(env, "zero", "zero")]
        for j in range(self.n):
            envs += [self._rates_env(env, ("only", j, 1), "zero"),
                     self._rates_env(env, ("only", j, -1), "zero")]
        parts = split(self.F(stack(envs)), len(envs))
        f0 = parts[0]
        return sum(((parts[1 + 2 * j] + parts[2 + 2 * j]) / 2 - f0 for j in range(self.n)),
                   0 * f0)

    def actuation_columns(self, env):
        """``B[:, j] r_j`` for every input j: array (n, m, N)."""
        base = self._rates_env(env, "keep", "zero")
        envs = [base] + [{**base, r: env[r]} for r in self.inputs]
        parts = split(self.F(stack(envs)), len(envs))
        return np.stack([p - parts[0] for p in parts[1:]], axis=1)

    def small_angle(self, env):
        """``G`` linearized and ``V`` to second order about ``q = 0``: (Glin, V2)."""
        base = self._rates_env(env, "zero", "zero")
        z = {q: 0 * base[q] for q in self.q}
        envs = [{**base, **z}]
        for qj in self.q:
            envs.append({**base, **z, qj: 0 * base[qj] + 1j * _H})
        parts = split(self.F(stack(envs)), len(envs))
        g0 = -np.real(parts[0])
        J = np.stack([-np.imag(p) / _H for p in parts[1:]], axis=1)  # (n, n, N)
        qv = np.array([env[q] for q in self.q])
        glin = g0 + np.einsum("ijn,jn->in", J, qv)
        v0 = self.V({**env, **z}) if self.progV is not None else 0 * qv[0]
        v2 = v0 + np.einsum("in,in->n", g0, qv) + 0.5 * np.einsum("in,ijn,jn->n", qv, J, qv)
        return glin, v2

    def mean_mass_matrix(self, env):
        angles = [q for q in self.angles if q in self._mass_matrix_names()]
        if not angles or len(angles) > 5:
            return self.M(env)
        grid = (0.0, 2 * np.pi / 3, 4 * np.pi / 3)
        envs = [{**env, **{q: 0 * env[q] + v for q, v in zip(angles, point, strict=False)}}
                for point in itertools.product(grid, repeat=len(angles))]
        values = self.M(stack(envs))
        return np.mean(np.stack(np.split(values, len(envs), axis=-1)), axis=0)

    def _mass_matrix_names(self):
        return self.progM.names

    def T(self, env):
        return self._run(self.progT, env)[0]

    def V(self, env):
        return self._run(self.progV, env)[0]

    def qdot(self, env):
        if self.progQd is None:
            return np.array([env[r] for r in self.rates])
        return self._run(self.progQd, env)

    def _check_quadratic(self):
        if self.progT is None:
            return True
        rates = np.array([self.env[r] for r in self.rates])
        M = self.M(self.env)
        quad = 0.5 * np.einsum("in,ijn,jn->n", rates, M, rates)
        T = self.T(self.env)
        return bool(np.allclose(quad, T, rtol=1e-9, atol=1e-12))

    # --- environments and mutations ---------------------------------------------------------
    def apply_subs(self, env, subs):
        """``env`` with the names of ``subs`` replaced by their expressions (simultaneously)."""
        if not subs:
            return env
        key = tuple(sorted((k, str(v)) for k, v in subs.items()))
        prog = self._subs_programs.get(key)
        if prog is None:
            names = list(subs)
            prog = self._subs_programs[key] = (names, Program([subs[k] for k in names],
                                                              alias=self.alias))
        names, program = prog
        size = len(next(iter(env.values())))
        values = program.run(env, magnitudes=False)[0]
        out = dict(env)
        for k, v in zip(names, values, strict=False):
            out[k] = np.broadcast_to(v, (size,)).copy()
        return out

    def variant(self, source, coordinate_map=None):
        """The reference of ``model.variant(**source)``.

        With ``coordinate_map`` P (n x n numbers: this model's coordinates are ``q = P q_var``
        of the variant's, e.g. relative = S^-1 absolute angles), the variant is the same physics
        in other coordinates, so its values are this model's, transformed (``M_var = P^T M P``,
        ``forcing_var = P^T forcing``, T and V unchanged): no second derivation.
        """
        key = tuple(sorted(source.items()))
        if key not in self._variants:
            if coordinate_map is not None:
                self._variants[key] = _Transformed.of(self, np.asarray(coordinate_map, float))
            else:
                self._variants[key] = reference(self.model.variant(**source))
        return self._variants[key]

    def _sample_subs(self, env, subs):
        """``apply_subs`` at the sample points, memoised: the same mutated points (and so the
        same cached pieces) for every kind and every mutation with these substitutions."""
        key = ("subs env", id(env), tuple(sorted((k, str(v)) for k, v in subs.items())))
        return self.memo(key, lambda: (self.apply_subs(env, subs), env))[0]

    def prefetch(self, kind, mutations):
        """Evaluate in one run per piece the pieces that ``mutations`` need for ``kind`` at
        their mutated sample points (their own substitutions; variants and pieces with
        substitutions of their own are left to :meth:`pieces`). An optimisation only: the
        values are those :meth:`pieces` would compute one mutation at a time."""
        names = _PREFETCH.get(kind)
        if not names:
            return
        pending, seen = [], set()
        for m in mutations:
            if m.source or not m.subs or (kind, m.key) in self._values:
                continue
            menv = self._sample_subs(self.env, m.subs)
            if id(menv) in seen or (names[0], id(menv)) in self._piece_cache:
                continue
            seen.add(id(menv))
            pending.append(menv)
        if len(pending) < 2:
            return
        big = stack(pending)
        computed = {}
        with np.errstate(all="ignore"):
            if "M" in names:
                computed["M"] = self.M(big)
            if "F" in names:
                computed["F"] = self.F(big)
            if "G" in names:
                f, f_r0, f_neg, f_0 = self.F_variants(big)
                computed.update(G=-f_0, Cor=(f_r0 + f_neg) / 2 - f_0, Fr=(f_r0 - f_neg) / 2,
                                Act=f - f_r0)
        for name, value in computed.items():
            for menv, part in zip(pending, split(value, len(pending)), strict=True):
                self._piece_cache.setdefault((name, id(menv)), (part, menv))

    def pieces(self, mutation=None, env=None):
        at_samples = env is None or env is self.env
        env = self.env if env is None else env
        if mutation is None:
            return Pieces(self, env, cache=self._piece_cache if at_samples else None)
        ref = self.variant(mutation.source, getattr(mutation, "coordinate_map", None)) \
            if mutation.source else self
        if at_samples:  # pieces at the sample points are shared by every mutation and kind
            menv = ref._sample_subs(env, mutation.subs)
            piece_env = {p: ref._sample_subs(menv, s) for p, s in mutation.piece_subs.items()}
            P = Pieces(ref, menv, piece_env, cache=ref._piece_cache)
        else:
            menv = ref.apply_subs(env, mutation.subs)
            piece_env = {p: ref.apply_subs(menv, s) for p, s in mutation.piece_subs.items()}
            P = Pieces(ref, menv, piece_env)
        if mutation.transform is not None:
            P = P.overlay(mutation.transform(P, env))
        return P

    def catalogue(self):
        if self._catalogue is None:
            from ..models.mutations import catalogue
            try:
                self._catalogue = catalogue(self.model)
            except Exception:  # noqa: BLE001 - a model the catalogue cannot read: no diagnoses
                self._catalogue = ()
        return self._catalogue

    # --- values of the checked quantities ---------------------------------------------------
    def derive(self, kind, P):
        """The values of quantity ``kind`` from pieces ``P``: array (entries, N)."""
        if kind not in QUANTITIES:
            raise ValueError(f"unknown quantity {kind!r}; known: {', '.join(QUANTITIES)}")
        return QUANTITIES[kind](P, self)

    def values(self, kind, mutation=None):
        """Values of ``kind`` for the model (or a mutation) at :attr:`env`; None if undefined."""
        key = (kind, None if mutation is None else mutation.key)
        if key not in self._values:
            try:
                with np.errstate(all="ignore"):
                    self._values[key] = self.derive(kind, self.pieces(mutation))
            except Exception:  # noqa: BLE001 - a mutation that does not apply to this model
                if mutation is None:
                    raise
                self._values[key] = None
        return self._values[key]

    def q_resampled(self):
        """The sample environment with the coordinates drawn again (to remove constants of V)."""
        def compute():
            env = dict(self.env)
            for q in self.q:
                env[q] = sample({q: self.roles[q]}, seed=self.seed + 31337)[q]
            return env
        return self.memo("q-resampled env", compute)

    def offset_values(self, kind, mutation=None):
        """Values at :attr:`env` minus values at :meth:`q_resampled` (a constant cancels)."""
        key = (kind, "q-resampled", None if mutation is None else mutation.key)
        if key not in self._values:
            v = self.values(kind, mutation)
            try:
                self._values[key] = None if v is None else \
                    v - self.values_at(kind, self.q_resampled(), mutation)
            except Exception:  # noqa: BLE001
                if mutation is None:
                    raise
                self._values[key] = None
        return self._values[key]

    def pairs(self, kind, mutations):
        """Every admissible pair of the combinable ``mutations`` that applies to ``kind``."""
        def compute():
            from ..models.mutations import combine
            out = []
            for a, b in itertools.combinations([m for m in mutations if m.combinable], 2):
                c = combine(a, b)
                if c is not None and kind in c.kinds:
                    out.append(c)
            return out
        return self.memo(("pairs", kind, tuple(m.key for m in mutations)), compute)

    def magnitudes(self, kind):
        """Magnitude of the terms of the reference values (the tolerance scale)."""
        if kind not in self._mags:
            self._mags[kind] = MAGNITUDES[kind](self)
        return self._mags[kind]

    def values_at(self, kind, env, mutation=None):
        """Values of ``kind`` at another environment (not cached)."""
        with np.errstate(all="ignore"):
            return self.derive(kind, self.pieces(mutation, env))

    # --- linearization ------------------------------------------------------------------------
    def linear_env(self, equilibrium, inputs0, *, at_defaults=False):
        size = 1 if at_defaults else self.samples
        env = {}
        for p in self.parameters:
            env[p] = np.full(size, self.defaults[p]) if at_defaults else self.env[p]
        for q, v in zip(self.q, equilibrium, strict=False):
            env[q] = np.full(size, float(v))
        for r in self.rates + self.accelerations:
            env[r] = np.zeros(size)
        for r, v in zip(self.inputs, inputs0, strict=False):
            env[r] = np.full(size, float(v))
        env["t"] = np.zeros(size)
        return env

    def linearization(self, equilibrium, inputs0, mutation=None, *, at_defaults=False):
        """``[A | B]`` about the equilibrium, values (2n * (2n + m), N), by complex steps."""
        key = ("linearization", tuple(equilibrium), tuple(inputs0), at_defaults,
               None if mutation is None else mutation.key)
        if key in self._values:
            return self._values[key]
        try:
            value = self._linearization(equilibrium, inputs0, mutation, at_defaults)
        except Exception:  # noqa: BLE001
            if mutation is None:
                raise
            value = None
        self._values[key] = value
        return value

    def _linearization(self, equilibrium, inputs0, mutation, at_defaults):
        n, m = self.n, len(self.inputs)
        base = self.linear_env(equilibrium, inputs0, at_defaults=at_defaults)

        def xdot(env):
            P = self.pieces(mutation, env)
            M, f = P["M"], P.forcing()
            if mutation is not None and mutation.linear == "no_mass_inverse":
                acc = f
            else:
                acc = np.linalg.solve(np.moveaxis(M, -1, 0), np.moveaxis(f, -1, 0)[..., None])[
                    ..., 0].T
            return np.concatenate([P["qdot"], acc], axis=0)  # (2n, N)

        # the same complex-step linearizer as course_lib.linear (one implementation)
        AB = complex_step_jacobian(xdot, base, self.q + self.rates + self.inputs)  # (2n, 2n+m, N)
        linear = None if mutation is None else mutation.linear
        order = None
        if linear == "interleaved":
            order = [k for pair in zip(range(n), range(n, 2 * n), strict=False) for k in pair]
        elif linear and linear.startswith("order:"):  # the coordinates permuted in q and q'
            perm = [int(k) for k in linear[len("order:"):].split(",")]
            order = perm + [n + k for k in perm]
        if order is not None:
            AB = np.concatenate([AB[order][:, order], AB[order][:, 2 * n:]], axis=1)
        if linear == "transposed":  # A transposed, B as it is
            AB = np.concatenate([np.swapaxes(AB[:, :2 * n], 0, 1), AB[:, 2 * n:]], axis=1)
        return AB.reshape(2 * n * (2 * n + m), -1)

    # --- perturbations for "which symbols does the difference involve" -----------------------
    def perturbed(self, names):
        """Environments with one name resampled each: list of (name, env)."""
        out = []
        for name in names:
            role = self.roles.get(name, "parameter")
            other = sample({name: role}, size=self.samples, seed=self.seed + 7919)[name]
            out.append((name, {**self.env, name: other}))
        return out


class _Transformed(Reference):
    """A reference in other coordinates ``q_var`` with ``q = P q_var`` (see ``variant``)."""

    @classmethod
    def of(cls, base, P):
        self = cls.__new__(cls)
        self.__dict__.update(base.__dict__)
        self.base, self.P = base, P
        self._values, self._variants, self._mags, self._memo = {}, {}, {}, {}
        self._piece_cache = {}
        self._catalogue = ()
        return self

    def _to_base(self, env):
        out = dict(env)
        for names in (self.q, self.rates, self.accelerations):
            values = np.einsum("ij,jn->in", self.P, np.array([env[k] for k in names]))
            out.update(zip(names, values, strict=True))
        return out

    def M(self, env):
        M = self.base.M(self._to_base(env))
        return np.einsum("ki,kln,lj->ijn", self.P, M, self.P)

    def F(self, env):
        return np.einsum("ki,kn->in", self.P, self.base.F(self._to_base(env)))

    def T(self, env):
        return self.base.T(self._to_base(env))

    def V(self, env):
        return self.base.V(self._to_base(env))

    def qdot(self, env):
        qd = self.base.qdot(self._to_base(env))
        return np.linalg.solve(self.P, qd)

    def _mass_matrix_names(self):
        return set(self.angles)


#: The pieces :meth:`Reference.prefetch` evaluates for each kind (the first one marks them done).
_PREFETCH = {"mass_matrix": ("M",), "kinetic_energy": ("M",), "forcing": ("F", "G"),
             "equations": ("M", "F", "G"), "gravity": ("G",), "coriolis": ("G",)}


# --- the quantities a check compares, as functions of the pieces -----------------------------
def _accelerations(P, ref):
    M, f = P["M"], P.forcing()
    return np.linalg.solve(np.moveaxis(M, -1, 0), np.moveaxis(f, -1, 0)[..., None])[..., 0].T


#: ``name -> f(pieces, ref) -> values (entries, N)``: what each model-aware check compares.
QUANTITIES = {
    "mass_matrix": lambda P, ref: P["M"].reshape(ref.n * ref.n, P["M"].shape[-1]),
    "forcing": lambda P, ref: P.forcing(),
    "kinetic_energy": lambda P, ref: P["T"][None],
    "potential_energy": lambda P, ref: P["V"][None],
    "equations": _accelerations,
    "gravity": lambda P, ref: P["G"],
    "coriolis": lambda P, ref: -P["Cor"],
}


def _zero_rates_magnitudes(ref):
    return ref.progF.run(ref._rates_env(ref.env, "zero", "zero"))[1]


#: ``name -> f(ref) -> magnitudes``: the size of the terms a reference value is made of.
MAGNITUDES = {
    "mass_matrix": lambda ref: ref.progM.run(ref.env)[1],
    "forcing": lambda ref: ref.progF.run(ref.env)[1],
    "kinetic_energy": lambda ref: ref.progT.run(ref.env)[1],
    "potential_energy": lambda ref: ref.progV.run(ref.env)[1],
    "gravity": _zero_rates_magnitudes,
    "coriolis": lambda ref: ref.progF.run(ref._rates_env(ref.env, "keep", "zero"))[1],
}
