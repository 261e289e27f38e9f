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
import weakref

import numpy as np

from ..symbols import to_plain
from .evaluate import Program, split, stack
from .sampling import SAMPLES, sample

__all__ = ["Reference", "reference", "model_key"]

_H = 1e-20  # complex step
_F_VARIANTS = (("keep", "keep"), ("keep", "zero"), ("neg", "zero"), ("zero", "zero"))


def _name(x):
    return str(to_plain(x))


def model_key(model):
    """The identity of a model for caching: its builder and options (or the object itself)."""
    if getattr(model, "builder", None) is not None:
        opts = tuple(sorted((k, repr(v)) for k, v in dict(model.options).items()))
        return (model.builder.__module__, model.builder.__name__, opts)
    return None


_BY_KEY: dict = {}
_BY_OBJECT = weakref.WeakKeyDictionary()


def reference(model) -> "Reference":
    """The cached :class:`Reference` of ``model``.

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
    if key is not None:
        ref = _BY_KEY.get(key)
        if ref is None:
            ref = _BY_KEY[key] = Reference(model)
        return ref
    ref = _BY_OBJECT.get(model)
    if ref is None:
        ref = _BY_OBJECT[model] = Reference(model)
    return ref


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
        eom = model.eom
        self.eom = eom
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
            for u, rate, acc in zip(model.u, self.rates, self.accelerations):
                name = _name(u)
                if name != rate:
                    self.alias[name] = rate
                    self.alias[name + "_dot"] = acc
        self.progM = Program(list(eom.mass_matrix))
        self.progF = Program(list(eom.forcing))
        T = eom.kinetic_energy
        # a model that does not give its T reports 0: there is no reference to check against
        self.progT = Program([T]) if T is not None and T != 0 else None
        self.progV = Program([eom.potential_energy]) if eom.potential_energy is not None else None
        self.progQd = None if eom.lagrangian else Program(list(eom.qdot))
        trig = self.progM.trig_names | self.progF.trig_names
        if self.progV is not None:
            trig |= self.progV.trig_names
        self.angles = [q for q in self.q if q in trig]
        roles = {}
        for p in self.parameters:
            roles[p] = "negative" if self.defaults[p] < 0 else "parameter"
        for q in self.q:
            roles[q] = "angle" if q in self.angles else "position"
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
        self.quadratic = self._check_quadratic()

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
        angles = [q for q in self.angles if q in self.progM.names]
        if not angles or len(angles) > 5:
            return self.M(env)
        grid = (0.0, 2 * np.pi / 3, 4 * np.pi / 3)
        envs = [{**env, **{q: 0 * env[q] + v for q, v in zip(angles, point)}}
                for point in itertools.product(grid, repeat=len(angles))]
        values = self.M(stack(envs))
        return np.mean(np.stack(np.split(values, len(envs), axis=-1)), axis=0)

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
        for k, v in zip(names, values):
            out[k] = np.broadcast_to(v, (size,)).copy()
        return out

    def variant(self, source):
        key = tuple(sorted(source.items()))
        if key not in self._variants:
            self._variants[key] = reference(self.model.variant(**source))
        return self._variants[key]

    def pieces(self, mutation=None, env=None):
        env = self.env if env is None else env
        if mutation is None:
            return Pieces(self, env)
        ref = self.variant(mutation.source) if mutation.source else self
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
        n = self.n
        if kind == "mass_matrix":
            M = P["M"]
            return M.reshape(n * n, M.shape[-1])
        if kind == "forcing":
            return P.forcing()
        if kind == "kinetic_energy":
            return P["T"][None]
        if kind == "potential_energy":
            return P["V"][None]
        if kind == "equations":
            M, f = P["M"], P.forcing()
            return np.linalg.solve(np.moveaxis(M, -1, 0), np.moveaxis(f, -1, 0)[..., None])[
                ..., 0].T
        raise ValueError(f"unknown kind {kind!r}")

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

    def magnitudes(self, kind):
        """Magnitude of the terms of the reference values (the tolerance scale)."""
        if kind not in self._mags:
            prog = {"mass_matrix": self.progM, "forcing": self.progF,
                    "kinetic_energy": self.progT, "potential_energy": self.progV}[kind]
            self._mags[kind] = prog.run(self.env)[1]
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
        for q, v in zip(self.q, equilibrium):
            env[q] = np.full(size, float(v))
        for r in self.rates + self.accelerations:
            env[r] = np.zeros(size)
        for r, v in zip(self.inputs, inputs0):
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
        base = {k: v.astype(complex) for k, v in base.items()}
        blocks = [base]
        for name in self.q + self.rates + self.inputs:
            blocks.append({**base, name: base[name] + 1j * _H})
        env = stack(blocks)
        with np.errstate(all="ignore"):
            P = self.pieces(mutation, env)
            M, f = P["M"], P.forcing()
            if mutation is not None and mutation.linear == "no_mass_inverse":
                acc = f
            else:
                acc = np.linalg.solve(np.moveaxis(M, -1, 0), np.moveaxis(f, -1, 0)[..., None])[
                    ..., 0].T
            qdot = P["qdot"]
        state = np.concatenate([qdot, acc], axis=0)  # (2n, N * blocks)
        parts = split(state, len(blocks))
        columns = [np.imag(p) / _H for p in parts[1:]]  # each (2n, N)
        AB = np.stack(columns, axis=1)  # (2n, 2n + m, N)
        if mutation is not None and mutation.linear == "interleaved":
            order = [k for pair in zip(range(n), range(n, 2 * n)) for k in pair]
            AB = np.concatenate([AB[order][:, order], AB[order][:, 2 * n:]], axis=1)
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
