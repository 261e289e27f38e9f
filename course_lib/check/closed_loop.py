"""Checks of what students derive for a closed kinematic loop (stage 03, the four-bar).

A four-bar's ``eom.q`` holds all three angles, but only configurations that close the loop are
physical: a reduced inertia written with the help of the loop closure, or a torque that uses the
coupler's angle, is right *on* the loop and anything off it. So every check here evaluates at
sample points that satisfy the loop closure: the crank angle drawn inside the crank's range, the
coupler and rocker angles from the closed-form position analysis
(:func:`course_lib.kinematics.four_bar.position`), half the points on each assembly branch, the
rates and accelerations of the dependent angles from the velocity and acceleration analysis
(:class:`ClosedLoopReference`). The kinds:

==========================  ===================================================================
kind                        the answer and how it is judged
==========================  ===================================================================
``loop_closure``            the loop-closure equations ``phi(q) = 0``: any equivalent set (other
                            sign, scaled, reordered, x/y swapped, even multiplied by a nonzero
                            function) passes; judged by the residuals at closed configurations
                            and by the row space of their Jacobian there, never by expression
                            equality. Wrong loop orientations are diagnosed.
``augmented_mass_matrix``   the 3 x 3 mass matrix of the open tree (loop cut at B), all three
                            angles: the M of ``M q'' = forcing + J^T lambda``
``reduced_mass_matrix``     the 1 x 1 configuration-dependent inertia about the crank angle
``pin_force``               a pin force (``model.outputs``, e.g. ``F_A_x``) on the motion, the
                            multipliers ``lambda1, lambda2`` allowed in it; the force of the
                            other link (action-reaction) and the force at another pin diagnosed
``crank_torque``            the inverse-dynamics crank torque for a prescribed crank motion, in
                            the angles, rates and accelerations (any of the three)
``loop_quantity``           a number: the holding torque, the crank torque of a sine-wave crank
                            motion, the loop gap of the faulty "all angles free" integration;
                            the wrong assembly branch diagnosed
==========================  ===================================================================

The existing ``constraint_jacobian`` kind (:mod:`.derived`) is wrapped for closed-loop models so
that its diagnosis of a transposed answer, and of a loop traversed the wrong way, are the
closed-loop provider's (:mod:`course_lib.models.mutations.closed_loop`); the ``output`` kind is
wrapped so that a closed loop's outputs are judged on the loop, as ``pin_force`` judges them.
The model's own kinds of :data:`ON_THE_LOOP` judge a four-bar at closed sample points too; the
kinetic and potential energy on the open tree's form, whose rates are all three angles' (from
the velocity analysis), so that a T with the dependent rates in it (the model's own, or a
student's), with the crank's rate alone, or any mix, is right where it is right: on the loop.

Why by hand: no library judges "the same constraint manifold" from a student's expressions;
the rank test of the Jacobian row space is a few lines of NumPy (SVD) on the library's own
kinematics.
"""
from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import sympy as sp

from ..kinematics import four_bar as kin
from ..symbols import to_plain
from .compare import close, compile_answer
from .derived import constraint_jacobian_at
from .diagnose import describe_match, join, number_match
from .evaluate import Program
from .normalize import AnswerError, check_names, to_table
from .questions import forbidden_names, judge_entries, read_answer
from .reference import Reference, model_key, reference
from .result import make_result

__all__ = ["ClosedLoopReference", "closed_reference", "closure_env", "loop_kinds",
           "jacobian_judge", "output_judge", "loop_judge", "ON_THE_LOOP", "LOOP_QUANTITIES"]

_BRANCHES = ("open", "crossed")
_LENGTHS = ("L0", "L1", "L2", "L3")
_FD = 1e-6  # central difference step for the student's Jacobian (rank only)


# --- sample points on the loop ------------------------------------------------------------------
def _geometry(env, k):
    return kin.FourBarGeometry(*(float(env[n][k]) for n in _LENGTHS))


def closure_env(ref, env, *, seed=0):
    """``env`` moved onto the loop: positions, rates and accelerations that close it.

    The crank angle is drawn in the crank's range (15 % to 85 % of it, away from the toggle
    positions), the sample points alternate between the open and the crossed branch, and the
    dependent rates and accelerations follow from the crank's (a prescribed crank motion).
    Also stores ``"_ratio"`` (N, 3), ``dq/dtheta1``, and ``"_bias"`` (N, 3), the accelerations at
    ``theta1'' = 0``, for :class:`ClosedLoopReference`.
    """
    missing = [n for n in _LENGTHS if n not in env]
    if missing or len(ref.q) != 3:
        raise AnswerError("invalid", "this check knows the four-bar's loop (parameters L0..L3, "
                                     "three angles); this model is not one, tell your "
                                     "instructor.")
    env = dict(env)
    N = len(env[_LENGTHS[0]])
    rng = np.random.default_rng([seed, 3031])
    frac, side = rng.uniform(0.15, 0.85, N), np.where(rng.random(N) < 0.5, -1.0, 1.0)
    r1 = env.get(ref.rates[0], rng.uniform(1, 3, N))
    a1 = env.get(ref.accelerations[0], rng.uniform(1, 3, N))
    q, u, a, ratio, bias = (np.empty((N, 3)) for _ in range(5))
    for k in range(N):
        geo = _geometry(env, k)
        lo, hi = kin.crank_range(geo)
        pos = kin.position(geo, side[k] * (lo + frac[k] * (hi - lo)), branch=_BRANCHES[k % 2])
        vel = kin.velocity(geo, pos, r1[k])
        q[k], u[k] = pos.angles, vel.rates
        a[k] = kin.acceleration(geo, pos, vel, a1[k]).accelerations
        ratio[k] = kin.velocity(geo, pos, 1.0).rates
        bias[k] = kin.acceleration(geo, pos, vel, 0.0).accelerations
    for j, name in enumerate(ref.q):
        env[name] = q[:, j]
    for names, values in ((ref.rates, u), (ref.accelerations, a)):
        for j, name in enumerate(names):
            env[name] = values[:, j]
    env["_ratio"], env["_bias"] = ratio, bias
    return env


def _augmented_model(model):
    """A copy of ``model`` whose ``eom`` is the open tree of the augmented form (3 speeds)."""
    def build():
        from ..eom import EOM
        eom = model.eom
        aug = eom.augmented
        view = copy.copy(model)
        view._eom = EOM(aug.mass_matrix, aug.forcing, aug.q, aug.u, qdot=aug.qdot,
                        inputs=aug.inputs, parameters=list(eom.parameters),
                        kinetic_energy=eom.kinetic_energy,
                        potential_energy=eom.potential_energy, name=f"{model.name}, open tree")
        view.__dict__.pop("_check_reference_key", None)
        return view
    cache = model.derived.setdefault("_closed_loop_views", {})
    if "augmented" not in cache:
        cache["augmented"] = build()
    return cache["augmented"]


class ClosedLoopReference(Reference):
    """A :class:`~course_lib.check.reference.Reference` whose sample points close the loop.

    ``form="reduced"``: the model's reduced equations (speed ``theta1'``); ``"augmented"``: the
    open tree (all three speeds, the M of the multiplier form), the crank motion prescribed;
    ``"motion"``: the augmented form on the model's motion (the crank acceleration from the
    equations at the sampled torque) with the multipliers ``lambda1, lambda2`` at the points.
    """

    def __init__(self, model, *, form):
        super().__init__(model if form == "reduced" else _augmented_model(model))
        self.form = form
        self.env = closure_env(self, self.env, seed=self.seed)
        if form == "motion":
            self._on_motion(self.env)
            self.names = self.names | {"lambda1", "lambda2"}

    def unknown_names_text(self, unknown):
        """What to say of dependent rates or accelerations in an answer judged in the reduced
        form (whose one speed is the crank's), or None: read by :func:`.normalize.check_names`.
        """
        if self.form != "reduced" or not self.rates:
            return None
        aug = self.model.eom.augmented
        own = set(self.rates) | set(self.accelerations)
        dependent = {}
        for q, u in zip(aug.q, aug.u, strict=True):
            for name, what in ((str(to_plain(u)), "rate"), (str(to_plain(u.diff())),
                                                            "acceleration")):
                if name not in own:
                    dependent[name] = (what, str(to_plain(q)))
        used = sorted(set(unknown) & set(dependent))
        if not used:
            return None
        angle, crank, rate = dependent[used[0]][1], self.q[0], self.rates[0]
        parts = [f"`{n}` is the {dependent[n][0]} of the dependent angle {dependent[n][1]}"
                 for n in used]
        return (f"{join(parts)}, not a variable of the reduced equations this check judges "
                f"(their only speed is the crank's {rate}; on the loop {angle}_dot = "
                f"(d {angle}/d {crank}) {rate}, from the velocity analysis). Write your answer "
                f"without {'it' if len(used) == 1 else 'them'}.")

    def _on_motion(self, env):
        s, b = env["_ratio"], env["_bias"]
        base = {**env, **{n: b[:, j] for j, n in enumerate(self.accelerations)}}
        M, F = self.M(base), self.F(base)
        Mb = np.einsum("ijn,nj->in", M, b)
        Ms = np.einsum("ijn,nj->in", M, s)
        alpha = np.einsum("ni,in->n", s, F - Mb) / np.einsum("ni,in->n", s, Ms)
        acc = b + s * alpha[:, None]
        for j, n in enumerate(self.accelerations):
            env[n] = acc[:, j]
        J = constraint_jacobian_at(self, {}, env).reshape(2, 3, -1)
        rhs = np.einsum("ijn,nj->in", M, acc) - F
        lam = np.array([np.linalg.lstsq(J[:, :, k].T, rhs[:, k], rcond=None)[0]
                        for k in range(J.shape[-1])])
        env["lambda1"], env["lambda2"] = lam[:, 0], lam[:, 1]

    def q_resampled(self):
        return self.memo("q-resampled env", lambda: closure_env(self, self.env,
                                                                  seed=self.seed + 31337))


_CLOSED: dict = {}


def closed_reference(model, form="reduced") -> ClosedLoopReference:
    """The cached :class:`ClosedLoopReference` of ``model`` (by :func:`model_key` and form).

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> ref = closed_reference(cl.four_bar())
    >>> bool(np.abs(ref.constraint_values(ref.env)).max() < 1e-12)
    True
    """
    key = (model_key(model), form)
    if key not in _CLOSED:
        if len(_CLOSED) > 32:
            _CLOSED.pop(next(iter(_CLOSED)))
        _CLOSED[key] = ClosedLoopReference(model, form=form)
    return _CLOSED[key]


def _require_loop(ref, answer=None, *, number=False):
    """AnswerError unless ``ref`` is a closed loop; the answer is read first, so that what is
    wrong with the answer itself (text, a dict, ...) is said whatever the model."""
    if answer is not None:
        if number:
            from .derived import _number
            _number(answer)
        else:
            to_table(_equations(answer), "your answer")
    if "closed_loop" not in (getattr(ref.model, "topology", ()) or ()):
        raise AnswerError("invalid", "this check is for closed kinematic loops (a model whose "
                                     "topology is 'closed_loop', e.g. cl.four_bar()); this is a "
                                     "problem in the question itself, tell your instructor.")


def _mutation(ref, key):
    return next((m for m in ref.catalogue() if m.key == key), None)


# --- loop closure -------------------------------------------------------------------------------
def _equations(answer):
    """``Eq(lhs, rhs)`` (also inside a list, or of matrices) as ``lhs - rhs``."""
    if isinstance(answer, sp.Equality):
        lhs, rhs = answer.lhs, answer.rhs
        return sp.Matrix(lhs) - sp.Matrix(rhs) if hasattr(lhs, "shape") else lhs - rhs
    if isinstance(answer, (list, tuple)):
        return [_equations(a) for a in answer]
    return answer


def _student_jacobian(prog, env, q, *, plain=False):
    """d(answer)/dq by central differences; ``plain``: float evaluation only (no mpmath recheck
    of the cancellation that every closure shows on the loop: the probes of a sweep)."""
    run = (lambda e: Program.run(prog, e, magnitudes=False)[0]) if plain else \
        (lambda e: prog.run(e, magnitudes=False)[0])
    cols = []
    for name in q:
        h = _FD * np.maximum(1.0, np.abs(env[name]))
        up = run({**env, name: env[name] + h})
        dn = run({**env, name: env[name] - h})
        cols.append((up - dn) / (2 * h))
    return np.stack(cols, axis=1)  # (rows, n, N)


def _same_row_space(Js, Jm):
    """Per sample point: the rows of Js span the rows of Jm (rank test by SVD)."""
    out = []
    for k in range(Jm.shape[-1]):
        A = Jm[:, :, k] / np.linalg.norm(Jm[:, :, k], axis=1, keepdims=True)
        rows = Js[:, :, k]
        norms = np.linalg.norm(rows, axis=1, keepdims=True)
        if not np.all(np.isfinite(rows)) or np.any(norms == 0):
            out.append(False)
            continue
        B = rows / norms
        m = A.shape[0]
        sb = np.linalg.svd(B, compute_uv=False)
        sab = np.linalg.svd(np.vstack([A, B]), compute_uv=False)
        out.append(len(sb) >= m and sb[m - 1] > 1e-6 and (len(sab) <= m or sab[m] < 1e-5))
    return np.array(out)


def _loop_sweep(cref, bases=3, points=181):
    """Closed configurations along the crank's whole range, both branches, at the parameters of
    the first sample points: ``[(env, branch, k)]`` (each env ``points`` long)."""
    out = []
    env = cref.env
    for k in range(min(bases, cref.samples)):
        geo = _geometry(env, k)
        lo, hi = kin.crank_range(geo)
        if hi - lo < 1e-6:
            continue
        span = np.linspace(lo, hi, points)[1:-1]              # the toggle positions excluded
        crank = np.concatenate([span, -span[::-1]]) if lo > 0 or hi < np.pi else \
            np.linspace(-np.pi, np.pi, 2 * points)
        for branch in _BRANCHES:
            pos = kin.position(geo, crank, branch=branch)
            line = {name: np.repeat(np.asarray(v)[k:k + 1], len(crank), axis=0)
                    for name, v in env.items()}
            for j, name in enumerate(cref.q):
                line[name] = np.asarray(pos.angles)[:, j]
            out.append((line, branch, k))
    return out


def _vanishing_on_loop(cref, opts, student_jacobian):
    """Where the student's closure (or Jacobian) is the model's times a matrix C(q) that is
    singular on the loop: (theta1 in deg, branch) or None. On the loop ``J_s = C J_m``, so
    ``C = J_s J_m^+``; a zero or sign change of det C along the crank's range is where the
    answer's rows no longer span the constraint directions (a factor such as ``theta1 - 1``)."""
    m = cref.constraint_count()
    for env, branch, _ in _loop_sweep(cref):
        Jm = constraint_jacobian_at(cref, opts, env).reshape(m, len(cref.q), -1)
        Js = student_jacobian(env)
        norms = np.linalg.norm(Js, axis=1)                       # (rows, N)
        with np.errstate(all="ignore"):
            if np.median(norms.min(axis=0) / norms.max(axis=0)) < 1e-6:
                return "degenerate"  # a row whose gradient vanishes all along the loop
            C = np.einsum("ijn,njk->nik", Js, np.linalg.pinv(np.moveaxis(Jm, -1, 0)))
            d = np.linalg.det(C)
        if not np.isfinite(d).all():
            k = int(np.flatnonzero(~np.isfinite(d))[0])
            return float(np.degrees(env[cref.q[0]][k])), branch
        a = np.abs(d) ** (1.0 / m)
        typical = float(np.median(a))
        if typical == 0:
            continue
        theta = env[cref.q[0]]
        small = np.flatnonzero(a <= 1e-9 * typical)
        steps = np.abs(np.diff(theta)) < 0.5            # neighbours along the sweep
        flips = np.flatnonzero((np.sign(d[:-1]) != np.sign(d[1:])) & steps)
        if small.size:
            k = int(small[0])
        elif flips.size:
            k = int(flips[0])
            # the zero between the two neighbours, linearly
            w = d[k] / (d[k] - d[k + 1])
            return float(np.degrees(theta[k] + w * (theta[k + 1] - theta[k]))), branch
        else:
            continue
        return float(np.degrees(theta[k])), branch
    return None


def _vanishing_message(what, at):
    deg, branch = at
    return (f"your {what} is the model's multiplied by a factor that vanishes on the loop, at "
            f"theta1 = {deg:.4g} deg ({branch} branch): there it no longer gives the constraint "
            "directions (its Jacobian loses rank), so the multipliers and the constraint forces "
            "are undefined. Multiply a closure only by factors that are nonzero everywhere (a "
            "constant, a length); divide it out.")


def _combination(S, R):
    """The constant matrix C with S = C R over the samples, or None."""
    C, *_ = np.linalg.lstsq(R.T, S.T, rcond=None)
    C = C.T
    fit = C @ R
    scale = np.abs(S).max() + np.abs(R).max()
    if not np.allclose(fit, S, rtol=1e-7, atol=1e-9 * scale) or \
            abs(np.linalg.det(C)) < 1e-9 * max(1.0, np.abs(C).max() ** len(C)):
        return None
    return C


def _convention(C):
    """How a constant combination of the model's rows reads, in words."""
    m = len(C)
    rounded = np.round(C, 9)
    perm = [int(np.flatnonzero(np.abs(rounded[i]) > 1e-9)[0]) if np.count_nonzero(
        np.abs(rounded[i]) > 1e-9) == 1 else None for i in range(m)]
    if None in perm or sorted(perm) != list(range(m)):
        return "a constant combination of the model's equations (the same closure)"
    texts = []
    if perm != list(range(m)):
        texts.append("in the other order (your row 0 is the model's " +
                     ("y" if perm[0] == 1 else "x") + " equation)")
    factors = [C[i, perm[i]] for i in range(m)]
    if all(abs(f + 1) < 1e-9 for f in factors):
        texts.append("written the other way round (-phi)")
    elif any(abs(f - 1) > 1e-9 for f in factors):
        texts.append("scaled (" + ", ".join(f"row {i} times {f:.4g}" for i, f in
                                            enumerate(factors) if abs(f - 1) > 1e-9) + ")")
    return join(texts) if texts else "the model's equations"


#: Said with a loop closure that passes in another form than the model's.
MULTIPLIER_NOTE = ("Note that the multipliers lambda of M q'' = forcing + J^T lambda belong to the "
                   "closure they multiply: with this form they come out scaled (or reordered) "
                   "with it; where the multipliers are asked for, use phi as the question "
                   "writes it.")


def judge_loop_closure(kind, answer, ref, opts, meta):
    """The judge of ``loop_closure`` (see the module docstring)."""
    _require_loop(ref, answer)
    cref = closed_reference(ref.model, "reduced")
    table = to_table(_equations(answer), f"your {kind.label}")
    m = cref.constraint_count()
    if min(table.shape) != 1 or max(table.shape) != m:
        raise AnswerError("invalid", f"the loop closure of this model is {m} scalar equations "
                                     f"(the x and y components of one vector equation, each "
                                     f"= 0); yours is {table.container}. Give a list of {m} "
                                     "expressions, each = 0 where the loop closes.")
    prog = compile_answer(table, alias=cref.alias, who=f"your {kind.label}")
    check_names(prog, cref)
    details = {"method": "numeric (on the loop)", "samples": cref.samples, "rtol": opts["rtol"]}
    used = sorted(prog.names & forbidden_names(kind, cref))
    if used:
        return make_result("fail", f"{kind.why}; yours contains {join(used)}.", meta,
                           details=details)
    S, S_mag = prog.run(cref.env)
    zero, ratio = close(np.zeros_like(S), S_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    R_off = cref.constraint_values(ref.env)
    S_off = prog.run(ref.env, magnitudes=False)[0]
    if not zero.all():
        rows = [f"row {k}" for k in np.flatnonzero(~zero)]
        k = int(np.argmax(np.abs(S[~zero][0])))
        point = ", ".join(f"{q} = {cref.env[q][k]:.3f}" for q in cref.q)
        message = (f"{join(rows)} of your loop closure {'is' if len(rows) == 1 else 'are'} not "
                   f"zero where the loop closes (e.g. at {point}).")
        diagnosis = _loop_diagnosis(cref, ref, S_off, details) if opts["diagnose"] else None
        return make_result("fail", message, meta, wrong=[(int(r), 0) for r in
                                                         np.flatnonzero(~zero)],
                           diagnosis=diagnosis, details=details)
    Jm = constraint_jacobian_at(cref, opts, cref.env).reshape(m, len(cref.q), -1)
    Js = _student_jacobian(prog, cref.env, cref.q)
    spans = bool(_same_row_space(Js, Jm).all())
    at = _vanishing_on_loop(cref, opts, lambda env: _student_jacobian(
        prog, env, cref.q, plain=True)) if spans else None
    if not spans or at == "degenerate":
        return make_result(
            "fail", "your equations vanish where the loop closes but do not define the loop: "
                    "their Jacobian d(your phi)/dq does not have the rank of the model's there.",
            meta, details=details,
            diagnosis="Write each equation as a component of the closure vector itself "
                      "(x and y of r_A + r_AB - r_O4 - r_O4B = 0): a squared form such as "
                      "phi_x**2 + phi_y**2, or the same equation twice, has the same zeros but "
                      "no longer gives the constraint forces (its derivatives vanish or repeat "
                      "on the loop).")
    if at is not None:
        details["vanishes_at"] = {"theta1_deg": at[0], "branch": at[1]}
        return make_result("fail", _vanishing_message(kind.label, at), meta, details=details)
    C = _combination(S_off, R_off)
    how = _convention(C) if C is not None else (
        "an equivalent set: it vanishes exactly where the model's loop closes, and its Jacobian "
        "has the same row space there")
    details["convention"] = how
    text = "correct." if how == "the model's equations" else f"correct: {how}. {MULTIPLIER_NOTE}"
    return make_result("pass", text, meta, equivalent=True, details=details)


def _loop_diagnosis(cref, ref, S_off, details):
    for mut in cref.catalogue():
        if not mut.key.startswith("loop_orientation"):
            continue
        R = cref.constraint_values(cref.apply_subs(ref.env, mut.subs))
        if _combination(S_off, R) is not None:
            details["matched"] = mut.key
            return describe_match("loop closure", mut)
    return ("Go round the loop once: the route O -> A -> B along crank and coupler must reach "
            "the point B of the route O -> O4 -> B along ground and rocker; each vector is its "
            "link's length times (cos, sin) of the link's absolute angle.")


# --- the constraint Jacobian of a closed loop --------------------------------------------------
def jacobian_judge(base_judge):
    """``constraint_jacobian``'s judge on a closed loop: also right when the rows span the
    model's on the loop (whatever ``diagnose``), and the closed-loop provider's diagnoses."""
    def judge(kind, answer, ref, opts, meta):
        result = base_judge(kind, answer, ref, opts, meta)
        if result.status != "fail" or not _four_bar_like(ref.model):
            return result
        transposed = result.details.get("transposed")
        try:
            table = read_answer(kind, answer, ref)
            prog = compile_answer(table, alias=ref.alias)
            S, S_mag = prog.run(ref.env)
        except Exception:  # noqa: BLE001 - the entry-level message stands
            table = prog = None
        if prog is not None and not transposed and table.shape[0] == ref.constraint_count() \
                and _spans_on_the_loop(prog, ref, opts):
            n_q = len(ref.q)
            at = _vanishing_on_loop(ref, opts, lambda env: Program.run(
                prog, env, magnitudes=False)[0].reshape(ref.constraint_count(), n_q, -1))
            if at == "degenerate":
                return result
            if at is not None:
                return make_result("fail", _vanishing_message(kind.label, at), meta,
                                   details=dict(result.details, vanishes_at={
                                       "theta1_deg": at[0], "branch": at[1]}))
            return make_result(
                "pass", "correct on the loop: where the loop closes your rows span the same "
                        "directions as the model's d phi/dq (the Jacobian of an equivalent loop "
                        "closure, e.g. one multiplied by a function of q).", meta,
                equivalent=True, details=dict(result.details, convention="row space on the loop"))
        if not opts["diagnose"]:
            return result
        if transposed:
            mut = _mutation(ref, "jacobian_transposed")
            if mut is not None:
                result.diagnosis = describe_match(kind.label, mut)
            return result
        if prog is None:
            return result
        for mut in ref.catalogue():
            if not mut.key.startswith("loop_orientation"):
                continue
            R = constraint_jacobian_at(ref, opts, ref.apply_subs(ref.env, mut.subs))
            ok, _ = close(R, np.abs(R), S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
            if ok.all():
                result.details["matched"] = mut.key
                result.diagnosis = describe_match(kind.label, mut)
                break
        return result
    return judge


def _spans_on_the_loop(prog, ref, opts):
    """Whether the answer's rows and the model's Jacobian span the same space on the loop."""
    cref = closed_reference(ref.model, "reduced")
    m, n = ref.constraint_count(), len(cref.q)
    Js = prog.run(cref.env, magnitudes=False)[0].reshape(m, n, -1)
    Jm = constraint_jacobian_at(cref, opts, cref.env).reshape(m, n, -1)
    return bool(_same_row_space(Js, Jm).all())


# --- mass matrices on the loop --------------------------------------------------------------------
def _open_tree(model) -> bool:
    """Whether ``model`` is a constrained model other than a single closed loop (a parallel
    platform, ...): its open tree's mass matrix is judged at every sampled configuration."""
    if "closed_loop" in (getattr(model, "topology", ()) or ()):
        return False
    try:
        return model.eom.augmented is not None
    except (AttributeError, ValueError, NotImplementedError):
        return False


def _entries_on_loop(form):
    def judge(kind, answer, ref, opts, meta):
        if form == "augmented" and _open_tree(ref.model):
            # The tree's M(q) is defined whether or not the loops close, so the generic sampler
            # of every coordinate by its kind serves (no loop-closing sample points needed).
            view = _augmented_model(ref.model)
            return judge_entries(replace(kind, name="mass_matrix"), answer, reference(view),
                                 opts, meta)
        _require_loop(ref, answer)
        return judge_entries(replace(kind, name="mass_matrix"), answer,
                             closed_reference(ref.model, form), opts, meta)
    return judge


def _mass_pieces():
    return dict(reference=lambda ref, opts, mutation=None: ref.values("mass_matrix", mutation),
                scale=lambda ref, opts: ref.magnitudes("mass_matrix"),
                values_at=lambda ref, opts, env: ref.values_at("mass_matrix", env),
                names=lambda ref: set(ref.progM.names),
                expressions=lambda ref: list(ref.eom.mass_matrix))


# --- the inverse-dynamics torque ------------------------------------------------------------------
def _torque(ref, P, env):
    """``tau = s . (M q'' - F(tau=0)) / (s . b)``: the crank row of the projected equations."""
    s = env["_ratio"].T
    acc = np.array([env[a] for a in ref.accelerations])
    F0 = P["Cor"] + P["Fr"] - P["G"]
    b = P["ActCols"][:, 0, :] / env[ref.inputs[0]]
    lhs = np.einsum("ijn,jn->in", P["M"], acc) - F0
    return (np.einsum("in,in->n", s, lhs) / np.einsum("in,in->n", s, b))[None]


def _torque_reference(ref, opts, mutation=None):
    key = ("crank torque", None if mutation is None else mutation.key)

    def compute():
        try:
            with np.errstate(all="ignore"):
                return _torque(ref, ref.pieces(mutation), ref.env)
        except Exception:  # noqa: BLE001 - a mutation that does not apply
            if mutation is None:
                raise
            return None
    return ref.memo(key, compute)


def _torque_scale(ref, opts):
    """The size of the terms of the torque: ``|s| . (|M| |q''| + |F|) / |s . b|``."""
    env = ref.env
    M_mag = ref.progM.run(env)[1].reshape(ref.n, ref.n, -1)
    F_mag = ref.progF.run(env)[1]
    acc = np.abs(np.array([env[a] for a in ref.accelerations]))
    s = env["_ratio"].T
    b = ref.pieces()["ActCols"][:, 0, :] / env[ref.inputs[0]]
    terms = np.einsum("in,in->n", np.abs(s), np.einsum("ijn,jn->in", M_mag, acc) + F_mag)
    return (terms / np.abs(np.einsum("in,in->n", s, b)))[None]


def _torque_at(ref, opts, env):
    if "_ratio" not in env:
        env = {**env, "_ratio": ref.env["_ratio"]}
    with np.errstate(all="ignore"):
        return _torque(ref, ref.pieces(None, env), env)


def judge_crank_torque(kind, answer, ref, opts, meta):
    """The judge of ``crank_torque``: the torque expression on a prescribed crank motion."""
    _require_loop(ref, answer)
    cref = closed_reference(ref.model, "augmented")
    if not cref.inputs:
        raise AnswerError("invalid", "this model has no crank torque (build it with "
                                     "four_bar(torque=True)); a problem in the question itself.")
    return judge_entries(replace(kind, name="output"), answer, cref, opts, meta)


# --- pin forces -------------------------------------------------------------------------------------
_PIN_WORDS = {"O": "the ground on the crank at O", "A": "the crank on the coupler at A",
              "B": "the coupler on the rocker at B", "O4": "the ground on the rocker at O4"}


def _force_words(name):
    if not name.startswith(("F_", "lambda")):
        return f"the output {name}"
    if name.startswith("lambda"):
        return f"the multiplier {name} (the force of the rocker on the coupler at B)"
    pin, axis = name[2:].rsplit("_", 1)
    return f"the {axis} component of the force of {_PIN_WORDS.get(pin, pin)} ({name})"


def _four_bar_like(model):
    system = getattr(model, "system", None)
    names = {p.name for p in getattr(model, "parameters", ())}
    return ("closed_loop" in (getattr(model, "topology", ()) or ()) and set(_LENGTHS) <= names
            and len(getattr(system, "holonomic_constraints", ()) or ()) > 0)


#: The existing kinds that a four-bar's answers are judged on the loop for, with the form of
#: the :class:`ClosedLoopReference` they are judged by: the reduced equations (speed
#: ``theta1'``), except for the energies, judged on the open tree (all three rates, from the
#: velocity analysis): the model's T holds the dependent rates, and so may a student's; a V
#: with any rate in it is then told that V holds none, whichever angle's rate it is.
ON_THE_LOOP = {"mass_matrix": "reduced", "forcing": "reduced", "gravity": "reduced",
               "equations": "reduced", "kinetic_energy": "augmented",
               "potential_energy": "augmented"}


def loop_judge(base_judge, *, form="reduced"):
    """An existing kind's judge, at sample points that close the loop when the model is a
    four-bar (its reduced equations are functions of all three angles, right only there);
    ``form`` as for :class:`ClosedLoopReference`.

    Examples
    --------
    The four-bar's T holds the dependent rates; written with the crank's rate only it is
    ``J(q) theta1'**2 / 2``, the same energy on the loop:

    >>> import sympy as sp, course_lib as cl
    >>> model = cl.four_bar()
    >>> T = cl.to_plain(model.eom.kinetic_energy)
    >>> sorted(str(s) for s in T.free_symbols if str(s).endswith("_dot"))
    ['theta1_dot', 'theta2_dot', 'theta3_dot']
    >>> print(cl.check.kinetic_energy(T, model))
    ✓ kinetic energy: correct.
    >>> J = cl.to_plain(model.eom.mass_matrix)[0, 0]
    >>> cl.check.kinetic_energy(J * sp.Symbol("theta1_dot")**2 / 2, model).status
    'pass'
    """
    def judge(kind, answer, ref, opts, meta):
        if _four_bar_like(ref.model) and ref.eom is not None:
            ref = closed_reference(ref.model, form)
        return base_judge(kind, answer, ref, opts, meta)
    return judge


def output_judge(base_judge):
    """``output``'s judge, which on a closed loop evaluates on the loop (as ``pin_force``)."""
    def judge(kind, answer, ref, opts, meta):
        if _four_bar_like(ref.model) and isinstance(opts.get("name"), str):
            return judge_pin_force(kind, answer, ref, opts, meta, any_output=True)
        return base_judge(kind, answer, ref, opts, meta)
    return judge


_MULTIPLIERS = ("lambda1", "lambda2")
#: The outputs that are the multipliers themselves (their answer is the solved expression).
_MULTIPLIER_OUTPUTS = {"lambda_x": "lambda1", "lambda_y": "lambda2"}


def judge_pin_force(kind, answer, ref, opts, meta, *, any_output=False):
    """The judge of ``pin_force``: a pin force on the model's motion (lambda allowed)."""
    _require_loop(ref, answer)
    name = opts.get("name")
    outputs = getattr(ref.model, "outputs", None) or {}
    forces = [k for k in outputs if any_output or k.startswith(("F_", "lambda"))]
    if name not in forces:
        what = "output" if any_output else "pin force"
        raise AnswerError("invalid", f"say which {what} this is: name= one of "
                                     f"{', '.join(forces) or 'none'}; this is a problem in the "
                                     "question itself.")
    cref = closed_reference(ref.model, "motion")
    table = to_table(answer, f"your {name}")
    if table.shape != (1, 1):
        raise AnswerError("invalid", f"{name} is a single expression (a scalar); yours is "
                                     f"{table.container}.")
    prog = compile_answer(table, alias=cref.alias, who=f"your {name}")
    check_names(prog, cref)
    details = {"method": "numeric (on the model's motion, on the loop)",
               "samples": cref.samples, "rtol": opts["rtol"]}
    unknowns = sorted(prog.names & set(_MULTIPLIERS))
    if name in _MULTIPLIER_OUTPUTS and unknowns:
        details["unknowns"] = unknowns
        return make_result(
            "fail", f"your {name} is written with {join(unknowns)}, the unknowns themselves: "
                    f"{name} is what {_MULTIPLIER_OUTPUTS[name]} is, so an answer in terms of the "
                    "multipliers is not an answer. Solve the rows of theta2 and theta3 (they hold "
                    "no tau) for lambda1 and lambda2, e.g. sp.solve(rows[1:], [lam1, lam2], "
                    f"dict=True), and give the solution for {_MULTIPLIER_OUTPUTS[name]}.",
            meta, wrong=[(0, 0)], details=details)
    env = cref.env
    S, S_mag = prog.run(env)
    R, R_mag = cref.output_program(name).run(env)
    ok, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if ok.all():
        used = sorted(prog.names & {"lambda1", "lambda2"})
        details["multipliers"] = used
        return make_result("pass", "correct." if not used else
                           f"correct: written with the multipliers {join(used)}.", meta,
                           equivalent=True, details=details)
    diagnosis = _pin_diagnosis(cref, name, forces, S, S_mag, details) if opts["diagnose"] \
        else None
    return make_result("fail", f"your {name} is not the model's.", meta, wrong=[(0, 0)],
                       diagnosis=diagnosis, details=details)


def _pin_diagnosis(cref, name, forces, S, S_mag, details):
    env = cref.env
    if name in _MULTIPLIER_OUTPUTS:
        scaled = _other_closure(cref, name, S, details)
        if scaled is not None:
            return scaled
    for other in [name] + [f for f in forces if f != name]:
        R = cref.output_program(other).run(env, magnitudes=False)[0]
        for sign in ((-1.0,) if other == name else (1.0, -1.0)):
            if close(sign * R, np.abs(R), S, S_mag)[0].all():
                details["matched"] = f"{'-' if sign < 0 else ''}{other}"
                if other == name:
                    return (f"Your {name} has the wrong sign: it is the force the other way "
                            f"round (action and reaction). {name} is "
                            f"{_force_words(name)}.")
                what = _force_words(other)
                return (f"Your expression is {'minus ' if sign < 0 else ''}{what}, not "
                        f"{_force_words(name)}.")
    for mut in cref.catalogue():
        if "output" not in mut.kinds or not mut.subs or mut.source:
            continue
        try:
            R = cref.output_program(name).run(cref.apply_subs(env, mut.subs),
                                              magnitudes=False)[0]
        except Exception:  # noqa: BLE001
            continue
        if close(R, np.abs(R), S, S_mag)[0].all():
            details["matched"] = mut.key
            return describe_match(name, mut)
    return None


def _factor_text(k):
    """A constant as a student would write it (2, 1/2, -1, 0.3333)."""
    for den in (1, 2, 3, 4, 5, 10):
        num = k * den
        if abs(num - round(num)) < 1e-9 * max(1.0, abs(num)):
            num = int(round(num))
            return str(num) if den == 1 else f"{num}/{den}"
    return f"{k:.4g}"


def _closure_text(c, param, swapped):
    """How phi' = c * phi / param (rows swapped) reads: "-phi", "2*phi", "phi/L2"."""
    base = "phi" if not swapped else "phi with its rows swapped (y first)"
    text = {"1": base, "-1": f"-{base}"}.get(_factor_text(c), f"{_factor_text(c)}*{base}")
    if param:
        text = f"({text})/{param}" if swapped else f"{text}/{param}"
    return text


def _other_closure(cref, name, S, details):
    """The diagnosis of a multiplier that belongs to another form of the loop closure, one that
    Question 1 accepts: phi' = C phi with C = c I / p (a constant, a sign, a length) or the rows
    swapped gives lambda' = C^-T lambda, i.e. the model's multiplier of that row times p / c."""
    env = cref.env
    own = _MULTIPLIER_OUTPUTS[name]
    for comp in (own,) + tuple(m for m in _MULTIPLIERS if m != own):
        R = np.asarray(env[comp], dtype=float)
        with np.errstate(all="ignore"):
            ratio = np.real(S[0]) / R
        for param in ("",) + _LENGTHS:
            k = ratio / env[param] if param else ratio
            if not np.isfinite(k).all() or abs(k[0]) < 1e-12:
                continue
            if not np.allclose(k, k[0], rtol=1e-7, atol=0):
                continue
            k0 = float(np.median(k))
            if comp == own and not param and abs(k0 - 1) < 1e-9:
                return None  # the model's own multiplier: not this diagnosis
            c = 1.0 / k0                       # phi' = c phi / param
            closure = _closure_text(c, param, comp != own)
            details["matched"] = f"closure:{closure}"
            sign_too = ""
            if comp == own and not param and abs(c + 1) < 1e-9:
                sign_too = (" If your phi is the model's, your lambda is instead the force the "
                            "other way round (of the coupler on the rocker: action and reaction).")
            elif comp != own and not param and abs(c - 1) < 1e-9:
                other = next(k for k, v in _MULTIPLIER_OUTPUTS.items() if v == comp)
                sign_too = (f" If your phi is the model's, you gave {other} (the multiplier of "
                            f"the other row, {comp}) for {name}.")
            return (f"Your {name} is the multiplier of the loop closure {closure}, not of phi "
                    "as Question 1 writes it: the multipliers belong to the closure they multiply "
                    "(J^T lambda is the same force for phi' = C phi with lambda' = C^-T lambda), "
                    "so they scale, change sign or swap with it. Question 1 accepts "
                    f"{closure} as the same loop, but the lambda this question asks for (the force "
                    "of the rocker on the coupler at B) is that of phi = (crank-coupler route) - "
                    f"(ground-rocker route), unscaled, x then y: if your phi at Question 1 is "
                    f"{closure}, write it as the question does and solve again.{sign_too}")
    return None


# --- numbers at a configuration ---------------------------------------------------------------
def _dynamics_values(model, opts, branch):
    from .. import four_bar_dynamics as fbd
    p = model.parameter_values(opts.get("parameters") or {})
    name = opts["name"]
    if name == "holding_torque":
        return float(fbd.holding_torque(model, float(opts["theta1"]), branch=branch, p=p)[0])
    if name == "peak_torque":
        return _peak_torque(model, p, opts, branch)
    if name == "loop_gap":
        return _free_gap(model, p, float(opts["theta1"]), float(opts["duration"]), branch)
    if name == "start_gap":
        angles = np.asarray(opts["angles"], dtype=float)
        if angles.shape != (3,):
            raise AnswerError("invalid", "angles= must be the three angles theta1, theta2, "
                                         "theta3 (rad); a problem in the question itself.")
        return float(np.linalg.norm(fbd.numeric(model).residual(np.r_[angles, 0, 0, 0], p)[0]))
    if name == "drift":
        from ..simulate import simulate
        dyn = fbd.numeric(model, stabilization=None)
        x0 = dyn.initial_state(float(opts["theta1"]), 0.0, branch=branch, p=p)
        run = simulate(dyn, x0, (0.0, float(opts["duration"])), p=p, rtol=1e-6, atol=1e-9,
                       outputs=False)
        return float(np.linalg.norm(dyn.residual(run.x[-1], p)[0]))
    raise AnswerError("invalid", f"unknown quantity {name!r} for this check; use one of "
                                 f"{', '.join(LOOP_QUANTITIES)} (a problem in the question).")


def _peak_torque(model, p, opts, branch):
    """The largest |tau| of ``theta1 + amplitude sin(2 pi t / period)``: on a grid of 401
    instants over a period, refined around the grid's peak (bounded scalar search)."""
    from scipy.optimize import minimize_scalar
    from .. import four_bar_dynamics as fbd
    T, A, th0 = float(opts["period"]), float(opts["amplitude"]), float(opts["theta1"])
    w = 2 * np.pi / T

    def torque(t):
        t = np.atleast_1d(t)
        return fbd.inverse_dynamics(model, th0 + A * np.sin(w * t), A * w * np.cos(w * t),
                                    -A * w ** 2 * np.sin(w * t), branch=branch, p=p).torque
    t = np.linspace(0.0, T, 401)
    values = np.abs(torque(t))
    k = int(np.argmax(values))
    best = minimize_scalar(lambda s: -abs(float(torque(s)[0])), bounds=(t[k] - T / 400,
                                                                        t[k] + T / 400),
                           method="bounded", options={"xatol": 1e-10})
    return float(max(values[k], -best.fun))


def _free_gap(model, p, theta1, duration, branch):
    """The faulty step: the open tree integrated with the loop ignored (lambda = 0), from the
    closed rest state; the gap |phi| (m) of the loop after ``duration`` s."""
    from scipy.integrate import solve_ivp
    from .. import four_bar_dynamics as fbd
    dyn = fbd.numeric(model)
    x0 = dyn.initial_state(theta1, 0.0, branch=branch, p=p)
    tree = dyn._tree
    r = np.zeros(len(dyn.input_names))

    def rhs(t, x):
        return np.concatenate([x[3:], np.linalg.solve(tree.mass_matrix(x, p),
                                                      tree.forcing(t, x, r, p))])
    sol = solve_ivp(rhs, (0.0, duration), x0, rtol=1e-10, atol=1e-12)
    return float(np.linalg.norm(dyn.residual(sol.y[:, -1], p)[0]))


#: The numbers ``loop_quantity`` knows, with their options and unit.
LOOP_QUANTITIES = {
    "holding_torque": ("holding torque", "N m", ("theta1",)),
    "peak_torque": ("peak crank torque", "N m", ("theta1", "amplitude", "period")),
    "loop_gap": ("loop-closure gap", "m", ("theta1", "duration")),
    "start_gap": ("loop-closure gap of the starting angles", "m", ("angles",)),
    "drift": ("constraint drift", "m", ("theta1", "duration")),
}


def judge_loop_quantity(kind, answer, ref, opts, meta):
    """The judge of ``loop_quantity``: a number, the wrong branch diagnosed."""
    from .derived import _number, _off_by, rounded_too_coarsely, significant_figures
    _require_loop(ref, answer, number=True)
    name = opts.get("name")
    if name not in LOOP_QUANTITIES:
        raise AnswerError("invalid", f"say which quantity: name= one of "
                                     f"{', '.join(LOOP_QUANTITIES)}; a problem in the question.")
    label, unit, needed = LOOP_QUANTITIES[name]
    missing = [o for o in needed if opts.get(o) is None]
    if missing:
        raise AnswerError("invalid", f"the {label} needs the option(s) {join(missing)}; a problem "
                                     "in the question itself.")
    branch = opts["branch"]
    value = _number(answer)
    if not np.isfinite(value):
        raise AnswerError("invalid", f"your value is {value}, not a finite number.")
    model = ref.model
    key = ("loop quantity", name, branch, tuple(sorted((k, repr(v)) for k, v in opts.items()
                                                        if k in needed + ("parameters",))))
    expected = ref.memo(key, lambda: _dynamics_values(model, opts, branch))
    details = {"method": "numeric", "name": name, "expected_rtol": opts["rtol"]}
    tol = opts["rtol"] * abs(expected) + opts["atol"]
    if abs(value - expected) <= tol:
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    coarse = rounded_too_coarsely(value, expected, opts["rtol"], label, unit)
    if coarse is not None:
        details["significant_figures"] = significant_figures(opts["rtol"])
        return make_result("fail", coarse, meta, wrong=[(0, 0)], details=details)
    message = f"your {label} ({value:.6g} {unit}) is not the model's: {_off_by(value, expected)}."
    diagnosis = None
    if opts["diagnose"]:
        other = "crossed" if kin.branch_sign(branch) > 0 else "open"
        alt = ref.memo(key + ("other",), lambda: _dynamics_values(model, opts, other))
        # named only with the margin of check.diagnose over the model's own value (the two
        # branches may lie closer than a few tolerances: then neither is named)
        named, _ = number_match(value, [alt], rtol=opts["rtol"], atol=opts["atol"],
                                expected=expected)
        if named is not None:
            details["matched"] = "wrong_branch"
            mut = _mutation(ref, "wrong_branch")
            diagnosis = describe_match("value", mut) + f" (It is the {other} branch's value.)"
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


# --- the entries of the table ------------------------------------------------------------------------
def loop_kinds(Kind, docs) -> dict:
    """The kinds of this module as entries of :data:`course_lib.check.kinds.KINDS`."""
    conf = ("rates", "accelerations", "inputs")
    return {
        "loop_closure": Kind(
            "loop_closure", "loop closure", judge_loop_closure, prefix="phi", shape="free",
            forbidden=conf, why="the loop closure phi(q) = 0 depends only on the coordinates "
                                "and the parameters", diagnoses=("mutations",), needs_eom=False,
            doc=docs["loop_closure"]),
        "augmented_mass_matrix": Kind(
            "augmented_mass_matrix", "mass matrix", _entries_on_loop("augmented"), prefix="M",
            shape="square", forbidden=conf,
            why="the mass matrix depends only on the coordinates and the parameters",
            **_mass_pieces(), diagnoses=("mutations", "numbers", "asymmetry", "entries"),
            doc=docs["augmented_mass_matrix"]),
        "reduced_mass_matrix": Kind(
            "reduced_mass_matrix", "reduced inertia", _entries_on_loop("reduced"), prefix="M",
            shape="square", forbidden=conf,
            why="the reduced inertia depends only on the configuration and the parameters",
            **_mass_pieces(), diagnoses=("mutations", "numbers", "entries"),
            doc=docs["reduced_mass_matrix"]),
        "crank_torque": Kind(
            "crank_torque", "crank torque", judge_crank_torque, prefix="tau", shape="scalar",
            forbidden=("inputs",), why="the torque is what you compute: it cannot contain tau",
            reference=_torque_reference, scale=_torque_scale, values_at=_torque_at,
            names=lambda ref: set(ref.progM.names) | set(ref.progF.names),
            diagnoses=("mutations", "numbers", "entries"), doc=docs["crank_torque"]),
        "pin_force": Kind(
            "pin_force", "pin force", judge_pin_force, shape="scalar", options={"name": None},
            doc=docs["pin_force"]),
        "loop_quantity": Kind(
            "loop_quantity", "value", judge_loop_quantity,
            options={"name": None, "theta1": None, "branch": "open", "amplitude": None,
                     "period": None, "duration": None, "angles": None, "parameters": None,
                     "rtol": 1e-4,
                     "atol": 1e-9},
            doc=docs["loop_quantity"]),
    }



# --- the docstrings of the public checks ----------------------------------------------------------
DOCS = {}
DOCS["loop_closure"] = """Check loop-closure equations ``phi(q) = 0`` of a closed-loop model (the four-bar).

    Any equivalent set passes -- the other sign, scaled, reordered (y first), or any form that
    vanishes exactly where the model's loop closes with a Jacobian of the same row space -- and
    the message names the convention. Judged at configurations that close the loop (both
    branches) and at configurations that do not, never by comparing expressions.

    Parameters
    ----------
    answer : list of expressions (each = 0), a Matrix, or equations ``Eq(lhs, rhs)``
        In the angles ``theta1, theta2, theta3`` and the parameters.
    model : Model
    **options
        ``rtol``, ``atol``, ``diagnose`` as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> L0, L1, L2, L3 = sp.symbols("L0:4")
    >>> th1, th2, th3 = sp.symbols("theta1:4")
    >>> phi = [L1*sp.cos(th1) + L2*sp.cos(th2) - L3*sp.cos(th3) - L0,
    ...        L1*sp.sin(th1) + L2*sp.sin(th2) - L3*sp.sin(th3)]
    >>> print(loop_closure(phi, cl.four_bar()))
    ✓ loop closure: correct.
    >>> print(loop_closure([-phi[1], -phi[0]], cl.four_bar()).message)  # doctest: +ELLIPSIS
    correct: in the other order (your row 0 is the model's y equation) and written the other way round (-phi). Note that the multipliers lambda ...
    >>> wrong = [e.subs(L3, -L3) for e in phi]
    >>> print(loop_closure(wrong, cl.four_bar()).diagnosis)  # doctest: +ELLIPSIS
    Your loop closure matches the model in which the rocker's vector O4 -> B is added ...
    """

DOCS["augmented_mass_matrix"] = """Check the 3 x 3 mass matrix of the multiplier form ``M q'' = forcing + J^T lambda``.

    The loop is cut at the pin B, so the matrix is that of the open tree of crank, coupler and
    rocker in the three absolute angles (rows and columns in the order of ``model.q``). Judged
    at configurations that close the loop. Options as for :func:`mass_matrix`.

    Any other model with constraints (a parallel platform: the legs cut at the platform joints)
    is judged the same way on its open tree, the matrix in all its coordinates in the order of
    ``model.q``; the tree's matrix holds whether or not the loops close, so it is judged at
    configurations sampled by the coordinates' kinds.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> model = cl.four_bar()
    >>> M = cl.to_plain(model.eom.augmented.mass_matrix)
    >>> augmented_mass_matrix(M, model).status
    'pass'
    >>> I2, m2, a2, h2 = sp.symbols("I2 m2 a2 h2")
    >>> r = augmented_mass_matrix(M.subs(I2, I2 + m2*(a2**2 + h2**2)), model)
    >>> print(r.diagnosis)  # doctest: +ELLIPSIS
    Your mass matrix matches the model in which the moment of inertia of the coupler about its pivot...
    """

DOCS["reduced_mass_matrix"] = """Check the reduced inertia ``J(q) = s^T M s`` about the crank angle (1 x 1).

    ``s = dq/dtheta1`` (from the velocity analysis): the kinetic energy is ``J theta1'**2 / 2``.
    It may be written with all three angles (any form that is right on the loop passes).
    Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import course_lib as cl
    >>> model = cl.four_bar()
    >>> reduced_mass_matrix(cl.to_plain(model.eom.mass_matrix), model).status
    'pass'
    """

DOCS["crank_torque"] = """Check the inverse-dynamics crank torque for a prescribed crank motion.

    The answer is an expression in the angles, their rates and accelerations (the coupler's and
    rocker's may appear: they follow the crank through the loop) and the parameters: the torque
    ``tau`` that makes the crank move with ``theta1, theta1_dot, theta1_ddot``. Judged on
    configurations and motions that close the loop. Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> model = cl.four_bar(gravity="normal")
    >>> J = cl.to_plain(model.eom.mass_matrix)[0, 0]
    >>> f0 = cl.to_plain(model.eom.forcing)[0].subs(sp.Symbol("tau"), 0)
    >>> crank_torque(J*sp.Symbol("theta1_ddot") - f0, model).status
    'pass'
    """

DOCS["pin_force"] = """Check a pin force of a closed loop (``model.outputs[name]``, e.g. ``F_A_x``).

    Evaluated on the model's motion at configurations that close the loop; the accelerations of
    all three angles and the multipliers ``lambda1, lambda2`` (the model's, of ``eom.augmented``)
    may appear. The force of the other link (action and reaction) and a force at another pin are
    diagnosed. Options: ``name`` (required), the others as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> model = cl.four_bar()
    >>> l1, l2 = sp.symbols("lambda1 lambda2")
    >>> pin_force(-l1, model, name="F_B_x").status
    'pass'
    >>> print(pin_force(l1, model, name="F_B_x").diagnosis)  # doctest: +ELLIPSIS
    Your F_B_x has the wrong sign: it is the force the other way round (action and reaction)...
    """

DOCS["loop_quantity"] = """Check a number of a four-bar analysis at a configuration.

    ``name``: ``"holding_torque"`` (the crank torque that holds the linkage at rest at
    ``theta1``), ``"peak_torque"`` (the largest |tau| of the crank motion ``theta1 + amplitude
    sin(2 pi t / period)``), ``"loop_gap"`` (|phi| in m after ``duration`` s of integrating the
    three angles as if free, from rest at ``theta1``), ``"start_gap"`` (|phi| in m of the three
    ``angles``), ``"drift"`` (|phi| in m after ``duration`` s of the multiplier form without
    stabilization, ``cl.simulate(four_bar_dynamics.numeric(model, stabilization=None), x0,
    (0, duration), rtol=1e-6, atol=1e-9)`` from rest at ``theta1``); ``branch`` ("open" or "crossed"),
    ``parameters`` (values replacing the defaults), ``rtol`` (1e-4). A value of the other
    branch is diagnosed.

    Examples
    --------
    >>> import course_lib as cl
    >>> from course_lib import four_bar_dynamics as fbd
    >>> model = cl.four_bar()
    >>> tau = float(fbd.holding_torque(model, 1.0, branch="open")[0])
    >>> loop_quantity(tau, model, name="holding_torque", theta1=1.0).status
    'pass'
    >>> other = float(fbd.holding_torque(model, 1.0, branch="crossed")[0])
    >>> r = loop_quantity(other, model, name="holding_torque", theta1=1.0)
    >>> r.details["matched"]
    'wrong_branch'
    """
