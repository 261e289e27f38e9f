"""Checks of the parallel platforms (stage 04): one leg's inverse kinematics, a Jacobian of the
velocity constraints, the mass matrix reduced to the platform pose.

Three kinds of the table (:mod:`.kinds`), for the models ``cl.models.three_rrr``, ``three_prr``
and ``three_rpr``:

* ``leg_inverse_kinematics`` -- an expression of the actuated joint of one leg (``theta_i``;
  ``rho_i``) in the platform pose ``x, y, phi`` and the geometry parameters, in a working mode.
  Judged numerically at poses sampled inside the workspace and at three sets of parameter values
  (the defaults and two perturbed ones, so that a number typed for a parameter is caught); angles
  are compared modulo 2 pi, so an ``atan2`` form and an ``acos`` form of the same angle both pass.
* ``platform_jacobian`` -- ``A`` (``matrix="A"``) or ``B`` of ``A x' = B q'``, 3 x 3, in the pose,
  the actuated joints, the passive leg angles ``psi_i`` and the parameters. A row multiplied by a
  factor is the same velocity constraint when the same row of the other matrix carries it, so a
  row scaled by a constant, by -1 (the other sign convention) or by ``2 r_i`` (the closure written
  as a squared distance) passes, and the message says which.
* ``singular_angle`` -- the platform angle where a rotation about the start position meets
  ``det A = 0`` (the stage's faulty step: the student drives the platform there and measures).
* ``platform_mass_matrix`` -- the mass matrix ``M_x`` of the whole mechanism in the platform
  rates (``T = x'^T M_x x' / 2``, ``space="platform"``) or ``M_q`` in the actuated rates
  (``space="actuated"``), as numbers at a stated pose and working mode with the default
  parameters (a symbolic answer is evaluated there). This is what a student derives in the
  notebook: each body's velocity from the velocity constraints, then the Hessian of T. The
  reference is the full-coordinate mass matrix of the model's Kane equations reduced by the
  velocity map of :func:`course_lib.models.parallel.state`.

The mass matrix and the singular angle (the dynamics questions) are judged in
:mod:`.platform_dynamics`, on the samples and readers of this module.

The mistakes are those of :mod:`course_lib.models.mutations.parallel_platform` (the provider
``parallel_platform``): kinematic ones recomputed from :mod:`course_lib.kinematics.parallel`,
mass ones by the parameter substitutions of its mutations. Written here rather than through
:mod:`.questions` because these answers are judged on the platform's *assembled* configurations
(poses in the workspace, joints from the inverse kinematics), which the generic sampler of
independent coordinates cannot produce.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from ..models.mutations.parallel_platform import kinematic_mistakes
from .compare import compile_answer
from .evaluate import Program
from .normalize import AnswerError, is_unanswered, residual, to_table, unknown_message
from .result import make_result

__all__ = ["Case", "cases", "mode_cases", "judge_leg_ik", "judge_jacobian", "judge_leg_closure", "DOCS",
           "OPTIONS"]

_SEED = 404            # the same samples in the notebook and in the grader
_POSES = 12            # poses per parameter set
_SPREAD = 0.06         # relative perturbation of the parameters in the second and third set
_TOL = 1e-6            # rad or m for joints; relative for Jacobian rows and mass matrices

#: The options of the three kinds, with their defaults (plain JSON data).
OPTIONS = {
    "leg_inverse_kinematics": {"leg": 1, "mode": 1, "tol": _TOL},
    "platform_jacobian": {"matrix": "A", "tol": _TOL},
    "platform_mass_matrix": {"pose": [0.02, 0.01, 0.2], "mode": [1, 1, 1],
                             "space": "platform", "tol": _TOL},
    "leg_closure": {"leg": 1, "tol": _TOL},
    "singular_angle": {"start": [0.0, 0.0, 0.0], "mode": [1, 1, 1], "tol": 1e-3},
}


def _kin():
    from ..kinematics import parallel
    return parallel


def _begin(answer, ref, what):
    """The answer's form read first (text and the like say so on any model), then the model."""
    to_table(answer, f"your {what}")
    return _platform_model(ref)


def _platform_model(ref):
    from ..models import parallel
    model = ref.model
    try:
        parallel.geometry(model)
    except TypeError:
        raise AnswerError("invalid", f"this check is about a parallel platform "
                                     f"(cl.models.three_rrr, three_prr, three_rpr); the model "
                                     f"given is {getattr(model, 'name', model)!r}.") from None
    return model


@dataclass(frozen=True)
class Case:
    """The sample configurations at one set of parameter values.

    Attributes
    ----------
    values : dict
        Parameter values by name.
    geometry : ThreeRRR, ThreePRR or ThreeRPR
        The kinematics of those values.
    pose, q, modes : ndarray (N, 3)
        Platform poses, actuated joints and the working mode of each sample.
    leg, mode : int
        The leg (0-based) and its working mode for the inverse-kinematics check.
    matrix : str
        ``"A"`` or ``"B"`` for the Jacobian check.
    """

    values: dict
    geometry: object
    pose: np.ndarray
    q: np.ndarray
    modes: np.ndarray
    leg: int = 0
    mode: int = 1
    matrix: str = "A"

    def jacobians(self):
        return _kin().jacobians(self.geometry, self.pose, self.q)

    def reference(self):
        jac = self.jacobians()
        return np.moveaxis(jac.A if self.matrix == "A" else jac.B, 0, -1)

    def swapped(self):
        jac = self.jacobians()
        return np.moveaxis(jac.B if self.matrix == "A" else jac.A, 0, -1)

    def transposed(self):
        return np.swapaxes(self.reference(), 0, 1)

    def moment_unrotated(self):
        if self.matrix != "A":
            return None
        A = self.jacobians().A.copy()
        b = self.geometry.platform
        A[..., 2] = b[None, :, 0] * A[..., 1] - b[None, :, 1] * A[..., 0]
        return np.moveaxis(A, 0, -1)

    def env(self, model):
        """Sample values of every name the answers may use: (N,) arrays."""
        n = len(self.pose)
        act = [str(c).split("(")[0] for c in model.q[:3]]
        pts = _kin().leg_points(self.geometry, self.pose, self.q)
        e = pts["B"] - pts["C"]
        psi = np.arctan2(e[..., 1], e[..., 0])
        env = {k: np.full(n, float(v)) for k, v in self.values.items()}
        env.update({"x": self.pose[:, 0], "y": self.pose[:, 1], "phi": self.pose[:, 2]})
        env.update({a: self.q[:, i] for i, a in enumerate(act)})
        env.update({f"psi{i + 1}": psi[:, i] for i in range(3)})
        return env

    def radii(self):
        return self.geometry.circles(self.q)[1]


def _perturbed(model, k):
    values = model.defaults()
    if k == 0:
        return values
    rng = np.random.default_rng(_SEED + k)
    return {n: v * (1 + _SPREAD * rng.uniform(-1, 1)) for n, v in values.items()}


def cases(model, *, leg=0, mode=1, matrix="A") -> tuple:
    """The sample configurations of a platform model: three parameter sets, 12 poses each.

    Poses are drawn in a box around the home pose and kept when every working mode reaches them
    with a margin and no singularity is near, so every answer is judged where it is defined.

    Examples
    --------
    >>> import course_lib as cl
    >>> found = cases(cl.models.three_rrr())
    >>> len(found), found[0].pose.shape
    (3, (12, 3))
    """
    from ..models import parallel
    kin = _kin()
    out = []
    for k in range(3):
        values = _perturbed(model, k)
        g = parallel.geometry(model, values)
        rng = np.random.default_rng(_SEED + 10 * k)
        L = g.length
        poses, qs, modes = [], [], []
        for _ in range(4000):
            if len(poses) == _POSES:
                break
            pose = np.array([*rng.uniform(-0.8 * L, 0.8 * L, 2), rng.uniform(-0.6, 0.6)])
            if abs(pose[2]) < 0.05:
                continue
            all_modes = np.array(g.working_modes)
            q, margin = g.leg_ik(g.platform_points(pose)[None], all_modes)
            if margin.min() < 0.05:
                continue
            pick = all_modes[rng.integers(len(all_modes))].copy()
            pick[leg] = mode if mode in g.leg_modes else pick[leg]
            qq = kin.inverse_kinematics(g, pose, mode=tuple(int(m) for m in pick))
            s = kin.singularity(g, pose, qq)
            if min(s.serial_measure, s.parallel_measure) < 0.05:
                continue
            poses.append(pose)
            qs.append(qq)
            modes.append(pick)
        if len(poses) < _POSES:
            raise AnswerError("invalid", "the check found too few poses in this platform's "
                                         "workspace to judge an answer; this is a problem in "
                                         "the question's model.")
        out.append(Case(values, g, np.array(poses), np.array(qs), np.array(modes), leg=leg,
                        mode=mode, matrix=matrix))
    return tuple(out)


def _cached_cases(ref, **kw):
    key = ("platform cases",) + tuple(sorted(kw.items()))
    return ref.memo(key, lambda: cases(ref.model, **kw))


#: Poses every all-modes sample set contains (in units of the platform's length for x and y):
#: the home pose and poses with x, y or phi zero, where a factor like x, sin(phi) or phi**2
#: vanishes.
_SPECIAL = ((0.0, 0.0, 0.0), (0.0, 0.4, 0.3), (0.4, 0.0, -0.3), (-0.3, 0.2, 0.0),
            (0.3, -0.3, 0.0), (0.0, -0.3, -0.4))
_MODE_POSES = 8        # random poses per parameter set, each taken in every working mode


def mode_cases(model, *, leg=0, matrix="A") -> tuple:
    """Sample configurations in **every working mode**: three parameter sets; in each, poses
    reachable in every working mode with a margin (the special poses of :data:`_SPECIAL` and
    random ones), each taken in every working mode where it is away from a singularity.

    Every assembled configuration of the platform is a pose with the joints of one working mode,
    so these samples hold every assembly mode too. The closure and the Jacobians are judged here:
    a closure must vanish in every working mode, and a row factor must not vanish anywhere.

    Examples
    --------
    >>> import course_lib as cl
    >>> found = mode_cases(cl.models.three_rrr())
    >>> len(found), sorted({tuple(m) for m in found[0].modes}) == sorted(
    ...     cl.models.parallel.geometry(cl.models.three_rrr()).working_modes)
    (3, True)
    """
    from ..models import parallel
    kin = _kin()
    out = []
    for k in range(3):
        values = _perturbed(model, k)
        g = parallel.geometry(model, values)
        rng = np.random.default_rng(_SEED + 10 * k + 1)
        L = g.length
        all_modes = np.array(g.working_modes)
        special = [np.array([a * L, b * L, c]) for a, b, c in _SPECIAL]
        poses, qs, modes = [], [], []
        taken = 0
        for trial in range(4000):
            if taken == len(special) + _MODE_POSES:
                break
            pose = special[trial] if trial < len(special) else \
                np.array([*rng.uniform(-0.8 * L, 0.8 * L, 2), rng.uniform(-0.6, 0.6)])
            q, margin = g.leg_ik(g.platform_points(pose)[None], all_modes)
            if margin.min() < 0.05:
                continue
            taken += 1
            for m, qq in zip(all_modes, q, strict=True):
                s = kin.singularity(g, pose, qq)
                if min(s.serial_measure, s.parallel_measure) < 0.05:
                    continue
                poses.append(pose)
                qs.append(qq)
                modes.append(m)
        if taken < len(special) // 2 + _MODE_POSES:
            raise AnswerError("invalid", "the check found too few poses in this platform's "
                                         "workspace to judge an answer; this is a problem in "
                                         "the question's model.")
        out.append(Case(values, g, np.array(poses), np.array(qs), np.array(modes), leg=leg,
                        mode=1, matrix=matrix))
    return tuple(out)


def _cached_mode_cases(ref):
    return ref.memo(("platform mode cases",), lambda: mode_cases(ref.model))


# --- reading answers ------------------------------------------------------------------------
def _choice(opts, name, meanings):
    """The option ``name`` if it is one of ``meanings`` (value -> what it means)."""
    value = opts[name]
    if value not in meanings:
        said = " or ".join(f'"{k}" ({v})' for k, v in meanings.items())
        raise AnswerError("invalid", f"{name} must be {said}; got {value!r}.")
    return value


def _program(answer, shape, what, allowed, forbidden, why):
    table = to_table(answer, f"your {what}")
    if shape == (1, 1) and table.shape != (1, 1):
        raise AnswerError("invalid", f"your {what} is a single expression (one joint of one "
                                     f"leg); yours is {table.container} of shape "
                                     f"{table.shape[0]}x{table.shape[1]}.")
    if shape != (1, 1) and table.shape != shape:
        raise AnswerError("invalid", f"your {what} must be {shape[0]}x{shape[1]} "
                                     f"({why['layout']}); yours is "
                                     f"{table.shape[0]}x{table.shape[1]}.")
    prog = compile_answer(table, who=f"your {what}")
    bad = sorted(prog.names & set(forbidden))
    if bad:
        raise AnswerError("invalid", f"your {what} contains {', '.join(bad)}: {why['forbidden']}.")
    unknown = prog.names - set(allowed)
    if unknown:
        raise AnswerError("invalid", unknown_message(
            unknown, sorted(allowed), where="this question",
            listing=f"It may use {', '.join(sorted(allowed))}."))
    return prog


def _run(prog, envs, what, *, precise=True):
    """The answer's values at every environment, concatenated; ``precise=False`` skips the
    high-precision second look at cancelling sums (a closure cancels at every assembled sample
    by construction, and is judged against the leg's length, not its terms)."""
    parts = []
    for env in envs:
        values, _ = prog.run(env) if precise else Program.run(prog, env)
        parts.append(values)
    values = np.concatenate(parts, axis=-1)
    if np.iscomplexobj(values):
        if np.abs(values.imag).max() > 1e-9 * max(1.0, np.abs(values.real).max()):
            raise AnswerError("invalid", f"your {what} is not real at some poses the mechanism "
                                         "reaches (an acos, asin or square root of a number "
                                         "outside its domain?): check the argument you built.")
        values = values.real
    if not np.all(np.isfinite(values)):
        raise AnswerError("invalid", f"your {what} is not real at some poses the mechanism "
                                     "reaches (an acos, asin or square root of a number outside "
                                     "its domain, or a division by zero?): check the argument "
                                     "you built.")
    return values


def _pose_text(case, k):
    x, y, phi = case.pose[k]
    return f"x = {x:.4g} m, y = {y:.4g} m, phi = {phi:.4g} rad"


def _numbers_note(ok_first, ok_all):
    if ok_first and not ok_all:
        return (" It is right at the default parameter values only: you typed a number where a "
                "parameter's symbol belongs; keep the symbols (L1, xA1, ...) so your answer holds "
                "for any geometry.")
    return ""


# --- one leg's inverse kinematics -----------------------------------------------------------
def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _joint_names(model):
    return [str(c).split("(")[0] for c in model.q[:3]]


def _first_diagnosis(kind, found, close, noun):
    """The first kinematic mistake whose values ``close(values) -> bool`` accepts."""
    for mistake in kinematic_mistakes(kind, found[0].geometry.actuator):
        parts = [mistake.apply(c) for c in found]
        if any(p is None for p in parts):
            continue
        if close(np.concatenate(parts, axis=-1)):
            return mistake, f"Your {noun} matches {mistake.title}. {mistake.explanation}"
    return None, None


def judge_leg_ik(kind, answer, ref, opts, meta):
    """The judge of ``leg_inverse_kinematics``: one joint value against the leg's IK."""
    model = _begin(answer, ref, "joint value")
    leg, mode, tol = opts["leg"], opts["mode"], float(opts["tol"])
    if leg not in (1, 2, 3):
        raise AnswerError("invalid", f"leg must be 1, 2 or 3; got {leg!r}.")
    from ..models import parallel
    g = parallel.geometry(model)
    if mode not in g.leg_modes:
        raise AnswerError("invalid", f"working mode {mode!r} does not exist for a leg of the "
                                     f"{g.architecture}: use one of {g.leg_modes}.")
    found = _cached_cases(ref, leg=leg - 1, mode=mode)
    revolute = g.actuator == "revolute"
    joints = _joint_names(model)
    act = joints[leg - 1]
    forbidden = joints + ["psi1", "psi2", "psi3"]
    allowed = [n for n in found[0].env(model) if n not in forbidden]
    prog = _program(answer, (1, 1), act, allowed, forbidden,
                    {"forbidden": f"the inverse kinematics gives {act} from the platform pose "
                                  "(x, y, phi) and the geometry, so it cannot contain joint "
                                  "coordinates"})
    S = _run(prog, [c.env(model) for c in found], act)[0]
    R = np.concatenate([c.geometry.leg_ik(c.geometry.platform_points(c.pose),
                                          np.full(3, mode))[0][:, leg - 1] for c in found])

    def gap(values):
        d = S - values
        return np.abs(_wrap(d) if revolute else d)

    unit = "rad" if revolute else "m"
    details = {"leg": leg, "mode": mode, "samples": int(R.size)}
    d = gap(R)
    if np.all(d <= tol):
        turns = bool(revolute and np.any(np.abs(S - R) > 1.0))
        details["modulo_2pi"] = turns
        return make_result("pass", "correct: the same angle up to whole turns (angles are "
                                   "equal modulo 2 pi)." if turns else "correct.", meta,
                           equivalent=True, details=details)
    n = _POSES
    bad = np.flatnonzero(d > tol)
    k = int(bad[0])
    message = (f"your {act} is not the model's at {len(bad)} of {R.size} sample poses; e.g. at "
               f"{_pose_text(found[k // n], k % n)} it differs by {d[k]:.4g} {unit}"
               + (" (modulo 2 pi)" if revolute else "") + ".")
    diagnosis = None
    if opts["diagnose"]:
        noun = "angle" if revolute else "joint value"
        mistake, diagnosis = _first_diagnosis(kind.name, found,
                                              lambda v: np.all(gap(v) <= tol), noun)
        if mistake is not None:
            details["matched"] = mistake.key
        elif np.all(d[:n] <= tol):
            diagnosis = _numbers_note(True, False).strip()
            details["matched"] = "numbers"
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


# --- one leg's loop closure ----------------------------------------------------------------
def _off_manifold(case, leg, shift=0.3):
    """The case with leg ``leg``'s actuated joint moved off its assembled value."""
    q = case.q.copy()
    q[:, leg] += shift * (case.geometry.length if case.geometry.actuator == "prismatic" else 1)
    return Case(case.values, case.geometry, case.pose, q, case.modes, leg=case.leg,
                mode=case.mode)


def _unrotated_case(case):
    """The configurations a student would reach with B_i = p + b_i (no rotation by phi), at
    the samples where every leg reaches that point (None if fewer than half do)."""
    g = case.geometry
    B = case.pose[..., None, :2] + g.platform[None]
    q, margin = g.leg_ik(B, case.modes)
    keep = np.all(margin >= 0, axis=-1)
    if keep.sum() < max(1, len(keep) // 2):
        return None
    unrotated = Case(case.values, g, case.pose[keep].copy(), q[keep], case.modes[keep])
    return unrotated, B[keep]


def _leg_mode_words(g, leg, mode):
    if g.actuator == "revolute":
        side = "left" if mode > 0 else "right"
        return f"the elbow on the {side} of the line from A_{leg} to B_{leg}"
    return f"the slider {'farther along' if mode > 0 else 'nearer the start of'} its guide"


def _closure_values(prog, found, model, leg):
    """The closure at the assembled samples, with leg ``leg`` (0-based) moved by +-0.3, and with
    each other leg moved: ``on`` (k, N), ``off`` (2, k, N), ``others`` {j: (k, N)}."""
    def at(shift=None, which=leg):
        cs = found if shift is None else [_off_manifold(c, which, shift) for c in found]
        return _run(prog, [c.env(model) for c in cs], "loop closure", precise=False)
    on = at()
    off = np.stack([at(0.3), at(-0.3)])
    others = {j: at(0.3, j) for j in range(3) if j != leg}
    # the closure's factor over the library's f = |B - C| - r: its rate across the assembled
    # set (the leg's joint moved by +-h) over df/dq = -B_ii
    h = 1e-6
    rate = (at(h, leg) - at(-h, leg)) / (2 * h * _shift_unit(found[0].geometry))
    df = np.concatenate([-c.jacobians().B[..., leg, leg] for c in found])
    return on, off, others, rate / df


def _shift_unit(g):
    return g.length if g.actuator == "prismatic" else 1.0


def _one_mode_diagnosis(on, found, leg, tol, scale, revolute):
    """The working mode (+1, -1) in which alone the closure vanishes, or None."""
    modes = np.concatenate([c.modes[:, leg] for c in found])
    size = np.abs(_wrap(on) if revolute else on).max(0)
    for mode in (1, -1):
        inside = modes == mode
        if inside.any() and (~inside).any() and np.all(size[inside] <= tol * scale) and \
                np.all(size[~inside] > tol * scale):
            return mode
    return None


def _closure_outcome(on, off, others, factor, sets, tol, scale):
    """What the values say: "pass", "identity", "other_leg" (with the leg), "factor_vanishes"
    (with the sample), "legs_mixed" (with the leg) or "not_zero". ``factor`` (k, N): the
    closure over the library's near each sample; it must not vanish (zero, or both signs in one
    parameter set), nor must the closure where the leg's joint is moved."""
    if not np.all(np.abs(on) <= tol * scale):
        return "not_zero", None
    moved = np.abs(off).max(1).max(0)               # (N,): largest over components and shifts
    zero_moved = moved <= tol * scale
    other_nonzero = {j: bool(np.any(np.abs(v) > tol * scale)) for j, v in others.items()}
    if np.all(zero_moved):
        nonzero = [j for j, v in other_nonzero.items() if v]
        return ("other_leg", nonzero[0]) if nonzero else ("identity", None)
    if np.any(zero_moved):
        return "factor_vanishes", int(np.flatnonzero(zero_moved)[0])
    if factor.shape[0] == 1:
        at = _vanishes(factor[0], sets)
    else:                                   # a vector loop: its rate must not be zero
        size = np.abs(factor).max(0)
        at = int(np.argmin(size)) if np.any(size <= 1e-7 * size.max()) else None
    if at is not None:
        return "factor_vanishes", at
    mixed = [j for j, v in other_nonzero.items() if v]
    if mixed:
        return "legs_mixed", mixed[0]
    return "pass", None


def judge_leg_closure(kind, answer, ref, opts, meta):
    """The judge of ``leg_closure``: expressions that vanish exactly where leg ``leg`` is
    assembled (any form: a vector loop with psi_i, a squared distance, a distance), in every
    working mode, and nowhere else: not where its actuated joint is moved away (at any sample),
    and unchanged when another leg's joint moves."""
    if isinstance(answer, sp.Equality) or (isinstance(answer, (list, tuple)) and answer and
                                            all(isinstance(a, sp.Equality) for a in answer)):
        # |B - C|**2 = L2**2, or the loop's two components as equations: lhs - rhs = 0
        answer = [residual(a) for a in answer] if isinstance(answer, (list, tuple)) else \
            residual(answer)
    model = _begin(answer, ref, "loop closure")
    leg, tol = opts["leg"], float(opts["tol"])
    if leg not in (1, 2, 3):
        raise AnswerError("invalid", f"leg must be 1, 2 or 3; got {leg!r}.")
    found = _cached_mode_cases(ref)
    table = to_table(answer, "your loop closure")
    if table.shape[0] * table.shape[1] > 2:
        raise AnswerError("invalid", f"your loop closure of one leg is one equation (a distance) "
                                     f"or two (the x and y components of the loop); yours has "
                                     f"{table.shape[0] * table.shape[1]} entries.")
    allowed = list(found[0].env(model))
    prog = _program(sp.Matrix(table.shape[0], table.shape[1], table.entries)
                    if not table.scalar else table.entries[0], table.shape if not table.scalar
                    else (1, 1), "loop closure", allowed, (),
                    {"layout": "", "forbidden": ""})
    on, off, others, factor = _closure_values(prog, found, model, leg - 1)
    g = found[0].geometry
    scale = np.abs(off).max() + g.length
    details = {"leg": leg, "samples": int(on.shape[-1]),
               "working_modes": [int(m) for m in g.leg_modes]}
    sets = np.concatenate([np.full(len(c.pose), k) for k, c in enumerate(found)])
    outcome, where = _closure_outcome(on, off, others, factor, sets, tol, scale)
    if outcome == "pass":
        return make_result("pass", "correct: it vanishes exactly where the leg is assembled, in "
                                   "every working mode.", meta, equivalent=True, details=details)
    if outcome == "identity":
        raise AnswerError("invalid", "your loop closure is zero everywhere, also where no leg "
                                     "is assembled: it is an identity, not a constraint.")
    diagnosis = None
    if outcome == "other_leg":
        message = (f"your loop closure does not depend on leg {leg}'s joint: it stays zero when "
                   f"leg {leg} is taken apart and changes when leg {where + 1}'s joint moves.")
        if opts["diagnose"]:
            details["matched"] = "other_leg"
            diagnosis = (f"It is the closure of leg {where + 1}, not of leg {leg}: the points "
                         f"of leg {where + 1} (A_{where + 1}, B_{where + 1}, "
                         f"theta{where + 1}) are in it. Write it with leg {leg}'s base joint "
                         f"A_{leg}, platform joint b_{leg} and joint of leg {leg}.")
        return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                           details=details)
    if outcome == "factor_vanishes":
        message = (f"your loop closure carries a factor that vanishes: near "
                   f"{_where(found, where)} it is zero also where leg {leg} is not "
                   f"assembled (its joint moved), or it changes sign between assembled "
                   f"configurations: there it says nothing.")
        if opts["diagnose"]:
            details["matched"] = "factor_vanishes"
            diagnosis = ("Your closure carries a factor that vanishes at some configurations "
                         "(e.g. x, sin(phi)): a closure times a factor is the same condition "
                         "only when the factor is nonzero everywhere. Leave the factor out.")
        return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                           details=details)
    if outcome == "legs_mixed":
        message = (f"your loop closure vanishes where leg {leg} is assembled, but it also "
                   f"changes when leg {where + 1}'s joint moves: it is not the condition of "
                   f"leg {leg} alone.")
        if opts["diagnose"]:
            details["matched"] = "legs_mixed"
            diagnosis = (f"It mixes in the closure of leg {where + 1}: one leg's closure holds "
                         f"the points of that leg only (A_{leg}, C_{leg}, B_{leg}).")
        return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                           details=details)
    message = (f"your loop closure does not vanish where leg {leg} is assembled (it is "
               f"{np.abs(on).max():.3g} at some assembled configurations).")
    if opts["diagnose"]:
        diagnosis = _closure_diagnosis(prog, found, model, leg, tol, scale, on, details)
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


def _closure_diagnosis(prog, found, model, leg, tol, scale, on, details):
    g = found[0].geometry
    mode = _one_mode_diagnosis(on, found, leg - 1, tol, scale, g.actuator == "revolute")
    if mode is not None:
        details["matched"] = "one_working_mode"
        joint = _joint_names(model)[leg - 1]
        return (f"Your closure vanishes where leg {leg} is assembled in working mode "
                f"{mode:+d} only ({_leg_mode_words(g, leg, mode)}): it is that mode's inverse "
                f"kinematics, {joint} minus its value in that mode. A loop closure holds at "
                f"every assembled configuration, in both working modes: write the condition "
                f"that the link of length {'L2' if g.architecture != '3-RPR' else joint} joins "
                f"C_{leg} to B_{leg}, e.g. |B_{leg} - C_{leg}|**2 - L2**2, which both modes "
                f"satisfy.")
    alt = [_unrotated_case(c) for c in found]
    if all(a is not None for a in alt):
        envs = []
        for case, B in alt:
            env = case.env(model)
            Cpts, _ = case.geometry.circles(case.q)
            e = B - Cpts
            env.update({f"psi{i + 1}": np.arctan2(e[:, i, 1], e[:, i, 0]) for i in range(3)})
            envs.append(env)
        vals = _run(prog, envs, "loop closure")
        if np.all(np.abs(vals) <= tol * scale):
            mistake = next(m for m in kinematic_mistakes("leg_inverse_kinematics")
                           if m.key == "offset_unrotated")
            details["matched"] = mistake.key
            return f"Your loop closure matches {mistake.title}. {mistake.explanation}"
    return None


# --- Jacobians A and B ----------------------------------------------------------------------
def _multiples(S, R, tol):
    """The factor of each row: ``c[i]`` (N,) with ``S[i] = c[i] R[i]`` at every sample, or None
    for a row that is no multiple of the library's (or is zero somewhere)."""
    out = []
    for i in range(3):
        s, r = S[i], R[i]
        den = np.sum(r * r, 0)
        if np.any(den <= 1e-300):
            out.append(None)
            continue
        c = np.sum(s * r, 0) / den
        scale = np.abs(s).max(0) + np.abs(c * r).max(0)
        out.append(None if np.any(np.abs(s - c * r) > tol * scale + 1e-14) else c)
    return out


def _vanishes(c, sets):
    """Whether the factor ``c`` (N,) vanishes somewhere on the workspace: it is zero at a sample,
    or takes both signs within one parameter set (each set's samples, all working modes, lie in
    one connected configuration space, where a continuous factor that changes sign is zero
    somewhere). Returns the index of a sample where it is smallest, or None."""
    size = np.abs(c)
    if np.any(size <= 1e-7 * size.max()):
        return int(np.argmin(size))
    for k in np.unique(sets):
        inside = np.flatnonzero(sets == k)
        if np.ptp(np.sign(c[inside])) > 0:
            return int(inside[np.argmin(size[inside])])
    return None


def _typed_number(c, sets, tol):
    """A factor that is 1 at the default parameters and another constant elsewhere: the
    signature of a number typed for a parameter."""
    first = sets == 0
    return bool(np.allclose(c[first], 1.0, rtol=0, atol=tol) and
                not np.allclose(c, 1.0, rtol=0, atol=tol) and
                all(np.ptp(c[sets == k]) <= tol * np.abs(c[sets == k]).max()
                    for k in np.unique(sets)))


def _factor_kind(c, radius, tol):
    """What the factor ``c`` (N,) of a row is: ``(kind, k)`` with kind "one", "minus",
    "constant" (k), "radius" (k r_i: 2 r_i from the squared closure), "radius2" (k r_i**2),
    "per_radius" (k / r_i), or "varying" ((min, max))."""
    def const(v):
        return np.allclose(v, v[0], rtol=tol, atol=0)
    if np.allclose(c, 1, rtol=0, atol=tol):
        return "one", 1.0
    if np.allclose(c, -1, rtol=0, atol=tol):
        return "minus", -1.0
    for kind, v in (("constant", c), ("radius", c / radius), ("radius2", c / radius ** 2),
                    ("per_radius", c * radius)):
        if const(v):
            return kind, float(np.round(v[0], 12))
    return "varying", (float(c.min()), float(c.max()))


def _number(k):
    text = f"{k:.4g}"
    return {"1": "", "-1": "-"}.get(text, text + "*")


def _phrase(kind, k, radius):
    if kind == "one":
        return "the library's"
    if kind == "minus":
        return "the library's with the other sign"
    if kind == "constant":
        return f"the library's times {k:.4g}"
    if kind == "radius":
        why = {2.0: f" (the closure written as a squared distance |B_i - C_i|**2 - "
                    f"{radius}**2)",
               1.0: f" (the half squared distance (|B_i - C_i|**2 - {radius}**2)/2, or the "
                    f"direction B_i - C_i not divided by its length {radius})"}.get(abs(k), "")
        return f"{_number(k)}{radius} times the library's{why}"
    if kind == "radius2":
        return f"{_number(k)}{radius}**2 times the library's"
    if kind == "per_radius":
        return f"{_number(k)}1/{radius} times the library's"
    lo, hi = k
    return (f"the library's times a factor that changes with the configuration (from {lo:.3g} "
            f"to {hi:.3g} at the samples, never zero)")


def _convention(factors, matrix, architecture):
    """The sentence that says how the student's rows differ from the library's (None: not)."""
    kinds = {k for k, _ in factors}
    if kinds == {"one"}:
        return None
    if kinds == {"minus"}:
        if matrix == "B":
            return ("with the other sign convention: your B is df/dq, as in A x' + B q' = 0 "
                    "(the library writes A x' = B q', B = -df/dq)")
        return ("with the other sign convention: every row times -1 (the closures written the "
                "other way round, f_i = r_i - |B_i - C_i|)")
    radius = "rho_i" if architecture == "3-RPR" else "L2"
    texts = [_phrase(k, c, radius) for k, c in factors]
    if len(set(texts)) == 1:
        said = f"every row is {texts[0]}"
    else:
        said = "; ".join(f"row {i} is {t}" for i, t in enumerate(texts) if factors[i][0] != "one")
    return (said + ". A row times a factor is the same velocity constraint as long as the "
            "same row of the other Jacobian carries the same factor")


def _is_matrix(item):
    if isinstance(item, (sp.MatrixBase, np.ndarray)):
        return np.ndim(item) == 2 if isinstance(item, np.ndarray) else True
    return isinstance(item, (list, tuple)) and len(item) == 3 and \
        all(isinstance(row, (list, tuple)) for row in item)


def _split_pair(answer, matrix):
    """``(judged, other)``: the matrix asked for and, when the answer is the pair ``(A, B)`` or
    ``{"A": A, "B": B}``, the other one (else None)."""
    if isinstance(answer, dict):
        if set(map(str, answer)) != {"A", "B"}:
            raise AnswerError("invalid", "give the Jacobians as {'A': A, 'B': B} (or the pair "
                                         "(A, B), or the one matrix asked for).")
        pair = {str(k): v for k, v in answer.items()}
        return pair[matrix], pair["B" if matrix == "A" else "A"]
    if isinstance(answer, (list, tuple)) and len(answer) == 2 and \
            all(_is_matrix(a) or is_unanswered(a) for a in answer) and \
            any(_is_matrix(a) for a in answer):
        A, B = answer
        judged, other = (A, B) if matrix == "A" else (B, A)
        if is_unanswered(judged):
            raise AnswerError("unanswered", f"not answered yet: replace `...` by your {matrix}.")
        return judged, None if is_unanswered(other) else other
    return answer, None


def _evaluate_jacobian(answer, found, model, matrix):
    allowed = list(found[0].env(model))
    columns = "platform coordinate (x, y, phi)" if matrix == "A" else \
        f"actuated joint ({', '.join(_joint_names(model))})"
    prog = _program(answer, (3, 3), matrix, allowed, (),
                    {"layout": f"one row per leg, one column per {columns}", "forbidden": ""})
    return _run(prog, [c.env(model) for c in found], matrix).reshape(3, 3, -1)


def _where(found, index):
    sizes = np.cumsum([len(c.pose) for c in found])
    k = int(np.searchsorted(sizes, index, side="right"))
    j = index - (int(sizes[k - 1]) if k else 0)
    return _pose_text(found[k], j) + f", working mode {tuple(int(m) for m in found[k].modes[j])}"


def judge_jacobian(kind, answer, ref, opts, meta):
    """The judge of ``platform_jacobian``: A or B of ``A x' = B q'``, rows up to a factor that
    is nonzero on the workspace (and, given the pair, the same factor in A and B)."""
    matrix = _choice(opts, "matrix", {"A": "the Jacobian of the platform pose",
                                      "B": "of the actuated joints"})
    judged, other = _split_pair(answer, matrix)
    model = _begin(judged, ref, "Jacobian")
    tol = float(opts["tol"])
    found = _cached_mode_cases(ref)
    S = _evaluate_jacobian(judged, found, model, matrix)
    O = None if other is None else _evaluate_jacobian(
        other, found, model, "B" if matrix == "A" else "A")
    cases_ = [replace(c, matrix=matrix) for c in found]
    R = np.concatenate([c.reference() for c in cases_], -1)
    sets = np.concatenate([np.full(len(c.pose), k) for k, c in enumerate(found)])
    radii = np.concatenate([c.radii() for c in found], 0)
    details = {"matrix": matrix, "samples": int(R.shape[-1]), "pair": other is not None}
    factors = _multiples(S, R, tol)
    if all(c is not None for c in factors):
        return _judge_factors(S, R, O, factors, cases_, sets, radii, tol, matrix, kind, opts,
                              meta, details)
    return _jacobian_wrong(S, R, cases_, radii, tol, matrix, kind, opts, meta, details)


def _judge_factors(S, R, O, factors, found, sets, radii, tol, matrix, kind, opts, meta, details):
    """Every row is a multiple of the library's: pass unless a factor vanishes, is a typed
    number, or differs from the other matrix's."""
    other = "B" if matrix == "A" else "A"
    if any(_typed_number(c, sets, tol) for c in factors):
        return _jacobian_wrong(S, R, found, radii, tol, matrix, kind, opts, meta, details)
    for i, c in enumerate(factors):
        at = _vanishes(c, sets)
        if at is not None:
            how = (f"it is 0 at {_where(found, at)}" if abs(c[at]) <= 1e-7 * np.abs(c).max()
                   else f"it takes both signs, e.g. {c[at]:.3g} at {_where(found, at)}, so it "
                        f"is zero somewhere between")
            message = (f"row {i} of your {matrix} (leg {i + 1}) is the model's times a factor "
                       f"that vanishes in the workspace ({how}): where it is zero the row says "
                       f"nothing, so it is not the same velocity constraint.")
            diagnosis = None
            if opts["diagnose"]:
                details["matched"] = "factor_vanishes"
                diagnosis = (f"Your row {i} carries a factor that vanishes somewhere in the "
                             f"workspace (such as x, sin(phi), or anything that changes sign). "
                             "A row may be multiplied only by a factor that is nonzero "
                             "everywhere the mechanism goes (a constant, 2*L2 from the squared "
                             "closure): leave that factor out.")
            return make_result("fail", message, meta, wrong=[(i, j) for j in range(3)],
                               diagnosis=diagnosis, details=details)
    architecture = found[0].geometry.architecture
    kinds = [_factor_kind(c, radii[:, i], tol) for i, c in enumerate(factors)]
    details["factors"] = [k if kind_ != "varying" else None for kind_, k in kinds]
    relation, note = None, ""
    if O is not None:
        theirs = _multiples(O, np.concatenate([c.swapped() for c in found], -1), tol)
        if all(d is not None for d in theirs):
            relation = _relation(factors, theirs, tol)
            if relation is None:
                return _factors_differ(factors, theirs, radii, matrix, other, architecture, tol,
                                       opts, meta, details)
            details["relation"] = relation
            same = all(k == "one" for k, _ in kinds)
            if relation > 0 and not same:
                note = f"; your {other}'s rows carry the same factors"
        else:
            note = (f" (your {other} is not the model's up to row factors, so the factors "
                    f"could not be compared: its own check says what is wrong)")
    if relation == -1:
        if matrix == "B":
            kinds = [(("minus", -1.0) if k == "one" else ("one", 1.0) if k == "minus" else
                      (k, -v if k != "varying" else v)) for k, v in kinds]
        common = _convention(kinds, "A", architecture)
        said = ("your B is df/dq, as in A x' + B q' = 0 (the library writes A x' = B q', "
                "B = -df/dq), the same constraint")
        text = f"{common}; {said}" if common else f"with the other sign convention: {said}"
    else:
        text = _convention(kinds, matrix if relation is None else "A", architecture)
        if note:
            text = (text + note) if text else note.lstrip("; ")
    if text:
        details["convention"] = text
    sep = "" if not text else " " if text.startswith("(") else ": "
    return make_result("pass", f"correct{sep}{text or ''}.", meta, equivalent=True,
                       details=details)


def _relation(factors, theirs, tol):
    """+1 when every row of both matrices carries the same factor, -1 when every row of one
    carries the other's with the sign changed (A x' + B q' = 0), None otherwise."""
    for sign in (1, -1):
        if all(np.allclose(c, sign * d, rtol=tol, atol=tol * np.abs(d).max())
               for c, d in zip(factors, theirs, strict=True)):
            return sign
    return None


def _factors_differ(factors, theirs, radii, matrix, other, architecture, tol, opts, meta,
                    details):
    radius = "rho_i" if architecture == "3-RPR" else "L2"
    differ = [i for i in range(3) if not np.allclose(
        factors[i], theirs[i], rtol=tol, atol=tol * np.abs(theirs[i]).max())]
    differ = differ or [0]
    i = differ[0]
    mine = _phrase(*_factor_kind(factors[i], radii[:, i], tol), radius)
    yours = _phrase(*_factor_kind(theirs[i], radii[:, i], tol), radius)
    rows = ", ".join(map(str, differ))
    message = (f"your {matrix} and your {other} carry different row factors: row {i} of your "
               f"{matrix} is {mine}, row {i} of your {other} is {yours}, so A x' = B q' is not "
               f"the velocity constraint (x' = A^-1 B q' comes out scaled on leg"
               f"{'s' if len(differ) > 1 else ''} {', '.join(str(d + 1) for d in differ)}).")
    diagnosis = None
    if opts["diagnose"]:
        details["matched"] = "factors_differ"
        diagnosis = (f"Rows {rows} of A and B come from different closures (e.g. A from the "
                     f"squared distance, B from the distance): row {i} of both must carry the "
                     f"same factor. Take A = df/dx and B = -df/dq of the same closures f.")
    return make_result("fail", message, meta, wrong=[(d, j) for d in differ for j in range(3)],
                       diagnosis=diagnosis, details=details)


def _jacobian_wrong(S, R, found, radii, tol, matrix, kind, opts, meta, details):
    scale = np.abs(R).max()
    wrong = sorted({(i, j) for i in range(3) for j in range(3)
                    if np.any(np.abs(S[i, j] - R[i, j]) > tol * scale)})
    rows = sorted({i for i, _ in wrong})
    message = (f"your {matrix} is not the model's: row{'s' if len(rows) > 1 else ''} "
               f"{', '.join(map(str, rows))} (leg{'s' if len(rows) > 1 else ''} "
               f"{', '.join(str(r + 1) for r in rows)}) differ{'' if len(rows) > 1 else 's'}, "
               f"also when each row may carry a factor of its own.")
    diagnosis = None
    if opts["diagnose"]:
        first = np.concatenate([np.full(len(c.pose), k) for k, c in enumerate(found)]) == 0
        at_defaults = _multiples(S[..., first], R[..., first], tol)
        if all(c is not None and np.allclose(c, 1.0, rtol=0, atol=tol) for c in at_defaults):
            details["matched"] = "numbers"
            return make_result("fail", message, meta, wrong=wrong,
                               diagnosis=_numbers_note(True, False).strip(), details=details)

        def close(v):   # a mistake whose rows are the library's up to factors is none
            return all(c is not None for c in _multiples(S, v, tol)) and \
                not all(c is not None for c in _multiples(v, R, tol))
        mistake, diagnosis = _first_diagnosis(kind.name, found, close, f"{matrix}")
        if mistake is not None:
            details["matched"] = mistake.key
    return make_result("fail", message, meta, wrong=wrong, diagnosis=diagnosis,
                       details=details)


# --- the docstrings of the public checks ----------------------------------------------------
DOCS = {}
DOCS["leg_inverse_kinematics"] = """Check one leg's inverse kinematics: the actuated joint of leg
    ``leg`` (``theta_i`` of the 3-RRR, ``rho_i`` of the 3-PRR and 3-RPR) as an expression of the
    platform pose ``x, y, phi`` and the geometry parameters, in working mode ``mode``.

    Judged at poses inside the workspace at three sets of parameter values; angles modulo 2 pi,
    so ``atan2`` and ``acos`` forms of the same angle pass. Diagnoses the other working mode, the
    platform joint placed without the platform's rotation, an angle measured from the wrong axis
    or clockwise, ``atan`` for ``atan2``, the link lengths swapped, numbers typed for parameters.

    Parameters
    ----------
    answer : sympy expression (or a 1x1 Matrix, a one-item list, ``Eq(theta1, ...)``)
    model : Model
        ``cl.models.three_rrr()``, ``three_prr()`` or ``three_rpr()``.
    leg : int, keyword-only
        1, 2 or 3 (default 1).
    mode : int, keyword-only
        The leg's working mode, +1 or -1 (3-RRR: +1 puts the elbow left of the line from
        ``A_i`` to ``B_i``; 3-PRR: +1 the slider farther along its guide). Default +1.
    question, points, hidden :
        As for every check.

    Returns
    -------
    CheckResult

    Examples
    --------
    Leg 2 of the 3-RRR:

    >>> import sympy as sp, course_lib as cl
    >>> x, y, phi, xA2, yA2, xb2, yb2, L1, L2 = sp.symbols("x y phi xA2 yA2 xb2 yb2 L1 L2")
    >>> Bx = x + xb2*sp.cos(phi) - yb2*sp.sin(phi)
    >>> By = y + xb2*sp.sin(phi) + yb2*sp.cos(phi)
    >>> dx, dy = Bx - xA2, By - yA2
    >>> d2 = dx**2 + dy**2
    >>> beta = sp.acos((L1**2 + d2 - L2**2) / (2*L1*sp.sqrt(d2)))
    >>> model = cl.models.three_rrr()
    >>> leg_inverse_kinematics(sp.atan2(dy, dx) + beta, model, leg=2, mode=1).status
    'pass'
    >>> r = leg_inverse_kinematics(sp.atan2(dy, dx) - beta, model, leg=2, mode=1)
    >>> print(r.diagnosis)  # doctest: +ELLIPSIS
    Your angle matches the other working mode of the leg. Each leg reaches ...
    """

DOCS["platform_jacobian"] = """Check a Jacobian of the velocity constraints ``A x' = B q'``.

    ``matrix="A"``: ``A = df/dx`` (3 x 3, one row per leg, columns x, y, phi), the closures
    ``f_i = |B_i - C_i(q)| - r_i(q)``; ``matrix="B"``: ``B = -df/dq`` (diagonal). The answer
    may use the pose ``x, y, phi``, the actuated joints, the passive leg angles ``psi1..3`` and
    the parameters. It is judged at configurations in **every working mode** (and so every
    assembly mode) at three sets of parameter values.

    A row may carry a factor: a row of A and the same row of B times the same factor is the same
    constraint, as long as the factor is nonzero everywhere in the workspace. So any constant
    (-1: the other sign convention), ``2 L2`` (the closure as a squared distance), ``L2`` (half
    of it, or the direction ``B_i - C_i`` not divided by its length), ``k L2`` passes, and the
    message says which factor it found. A factor that is zero at a sample or changes sign in the
    workspace fails (it vanishes somewhere: the row says nothing there). Give the pair
    ``(A, B)`` (or ``{"A": A, "B": B}``) to have the factors compared: the matrix ``matrix``
    is judged, and it fails when its row factors are not the other's (``B`` may also carry
    the opposite sign throughout: ``A x' + B q' = 0``). Diagnoses A and B swapped, the moment
    arm ``b_i`` not rotated by phi, the transpose, typed numbers, factors that vanish or differ.

    Parameters
    ----------
    answer : 3x3 sympy Matrix or nested list, or the pair (A, B) / {"A": A, "B": B}
    model : Model
    matrix : {"A", "B"}, keyword-only

    Returns
    -------
    CheckResult

    Examples
    --------
    The 3-PRR (sliders ``rho_i`` on guides at angles ``alpha_i``): ``B`` of the distance closure
    and of the squared one.

    >>> import sympy as sp, course_lib as cl
    >>> psi, al, L2 = sp.symbols("psi1:4"), sp.symbols("alpha1:4"), sp.Symbol("L2")
    >>> B = sp.diag(*[sp.cos(psi[i] - al[i]) for i in range(3)])
    >>> platform_jacobian(B, cl.models.three_prr(), matrix="B").status
    'pass'
    >>> print(platform_jacobian(-B, cl.models.three_prr(), matrix="B").message)
    ... # doctest: +NORMALIZE_WHITESPACE
    correct: with the other sign convention: your B is df/dq, as in A x' + B q' = 0 (the library
    writes A x' = B q', B = -df/dq).
    >>> print(platform_jacobian(2*L2*B, cl.models.three_prr(), matrix="B").message)
    ... # doctest: +ELLIPSIS
    correct: every row is 2*L2 times the library's (the closure written as a squared distance ...
    >>> print(platform_jacobian(sp.Symbol("x")*B, cl.models.three_prr(), matrix="B").message)
    ... # doctest: +ELLIPSIS
    row 0 of your B (leg 1) is the model's times a factor that vanishes in the workspace ...
    """

DOCS["leg_closure"] = """Check the loop closure of one leg of a platform: one expression (a
    distance, a squared distance) or two (the x and y components of the vector loop, which may
    use the passive angle ``psi_i``) that vanish exactly where leg ``leg`` is assembled.

    Judged at assembled configurations in **every working mode** of the leg (a closure holds
    for both elbows; one mode's inverse kinematics is no closure), where the leg's actuated
    joint is moved away (it must not vanish there, at any sample: a factor that vanishes, like
    ``x`` times the closure, fails) and where another leg's joint is moved (it must not change:
    the closure of another leg, or a mix, fails and is named). Any form that vanishes exactly
    there passes (a distance, its square, times a nonzero constant). Diagnoses the platform
    joint placed without the platform's rotation, one working mode's inverse kinematics, another
    leg's closure.

    Examples
    --------
    The 3-PRR (slider ``rho1`` on a guide at angle ``alpha1`` from ``A_1``, link ``L2``):

    >>> import sympy as sp, course_lib as cl
    >>> x, y, phi, rho, al, L2 = sp.symbols("x y phi rho1 alpha1 L2")
    >>> xA, yA, xb, yb = sp.symbols("xA1 yA1 xb1 yb1")
    >>> Bx = x + xb*sp.cos(phi) - yb*sp.sin(phi)
    >>> By = y + xb*sp.sin(phi) + yb*sp.cos(phi)
    >>> f = (Bx - xA - rho*sp.cos(al))**2 + (By - yA - rho*sp.sin(al))**2 - L2**2
    >>> leg_closure(f, cl.models.three_prr()).status
    'pass'
    >>> print(leg_closure(x*f, cl.models.three_prr()).diagnosis)  # doctest: +ELLIPSIS
    Your closure carries a factor that vanishes at some configurations ...
    """
