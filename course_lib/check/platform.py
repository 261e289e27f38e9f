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

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..models.mutations.parallel_platform import kinematic_mistakes
from .compare import compile_answer
from .normalize import AnswerError, residual, to_table, unknown_message
from .result import make_result

__all__ = ["Case", "cases", "judge_leg_ik", "judge_jacobian", "judge_leg_closure", "DOCS",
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


def _run(prog, envs, what):
    parts = []
    for env in envs:
        values, _ = prog.run(env)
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
    """The configurations a student would reach with B_i = p + b_i (no rotation by phi)."""
    g = case.geometry
    B = case.pose[..., None, :2] + g.platform[None]
    q, margin = g.leg_ik(B, case.modes)
    if np.any(margin < 0):
        return None
    unrotated = Case(case.values, g, case.pose.copy(), q, case.modes)
    return unrotated, B


def judge_leg_closure(kind, answer, ref, opts, meta):
    """The judge of ``leg_closure``: expressions that vanish exactly where leg ``leg`` is
    assembled (any form: a vector loop with psi_i, a squared distance, a distance), and not
    where its actuated joint is moved away."""
    if isinstance(answer, sp.Equality) or (isinstance(answer, (list, tuple)) and answer and
                                            all(isinstance(a, sp.Equality) for a in answer)):
        # |B - C|**2 = L2**2, or the loop's two components as equations: lhs - rhs = 0
        answer = [residual(a) for a in answer] if isinstance(answer, (list, tuple)) else \
            residual(answer)
    model = _begin(answer, ref, "loop closure")
    leg, tol = opts["leg"], float(opts["tol"])
    if leg not in (1, 2, 3):
        raise AnswerError("invalid", f"leg must be 1, 2 or 3; got {leg!r}.")
    found = _cached_cases(ref, leg=leg - 1, mode=1)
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
    on = _run(prog, [c.env(model) for c in found], "loop closure")
    off = _run(prog, [_off_manifold(c, leg - 1).env(model) for c in found], "loop closure")
    L = found[0].geometry.length
    scale = np.abs(off).max() + L
    details = {"leg": leg}
    zero_on = np.all(np.abs(on) <= tol * scale)
    zero_off = np.all(np.abs(off).max(0) <= tol * scale)
    if zero_on and not zero_off:
        return make_result("pass", "correct: it vanishes exactly where the leg is assembled.",
                           meta, equivalent=True, details=details)
    if zero_on:
        raise AnswerError("invalid", "your loop closure is zero everywhere, also where the leg "
                                     "is not assembled: it is an identity, not a constraint.")
    message = (f"your loop closure does not vanish where leg {leg} is assembled (it is "
               f"{np.abs(on).max():.3g} at some assembled poses).")
    diagnosis = None
    if opts["diagnose"]:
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
                diagnosis = f"Your loop closure matches {mistake.title}. {mistake.explanation}"
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


# --- Jacobians A and B ----------------------------------------------------------------------
def _row_factors(S, R, radii, tol):
    """How each row of S (3, 3, N) is a row of R: a list of (kind, factor), or None.

    Row i passes when ``S[i] = c R[i]`` at every sample with c = 1, -1, the same constant at
    every pose of a parameter set, or ``+-2 r_i`` (the closure written as the squared distance
    ``|B_i - C_i|**2 - r_i**2``, differentiated).
    """
    out = []
    for i in range(3):
        s, r = S[i], R[i]
        den = np.sum(r * r, 0)
        if np.any(den <= 1e-300):
            return None
        c = np.sum(s * r, 0) / den
        scale = np.abs(s).max(0) + np.abs(c * r).max(0)
        if np.any(np.abs(s - c * r) > tol * scale + 1e-14) or np.any(np.abs(c) < 1e-12):
            return None
        if np.allclose(c, 1, rtol=0, atol=tol):
            out.append(("one", 1.0))
        elif np.allclose(c, -1, rtol=0, atol=tol):
            out.append(("minus", -1.0))
        elif np.allclose(np.abs(c), 2 * radii[:, i], rtol=tol, atol=0) and \
                np.all(np.sign(c) == np.sign(c[0])):
            out.append(("squared", float(np.sign(c[0]) * 2)))
        elif np.allclose(c, c[0], rtol=tol, atol=0):
            # one number for every pose and every parameter set: a factor that changed with
            # the parameters would be a typed number standing in for a parameter
            out.append(("constant", float(c[0])))
        else:
            return None
    return out


def _convention(factors, matrix, architecture):
    """The sentence that says how the student's rows differ from the library's."""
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

    def phrase(k, c):
        if k == "squared":
            return (f"{'' if c > 0 else '-'}2*{radius} times the library's (the closure written "
                    f"as a squared distance |B_i - C_i|**2 - {radius}**2)")
        if k == "minus":
            return "the library's with the other sign"
        return "the library's" if k == "one" else f"the library's times {c:.4g}"
    texts = [phrase(k, c) for k, c in factors]
    if len(set(texts)) == 1:
        said = f"every row is {texts[0]}"
    else:
        said = "; ".join(f"row {i} is {t}" for i, t in enumerate(texts) if factors[i][0] != "one")
    return (said + ". A row times a factor is the same velocity constraint as long as the "
            "same row of the other Jacobian carries the same factor")


def judge_jacobian(kind, answer, ref, opts, meta):
    """The judge of ``platform_jacobian``: A or B of ``A x' = B q'``, rows up to a factor."""
    model = _begin(answer, ref, "Jacobian")
    matrix = _choice(opts, "matrix", {"A": "the Jacobian of the platform pose",
                                      "B": "of the actuated joints"})
    tol = float(opts["tol"])
    found = _cached_cases(ref, matrix=matrix)
    allowed = list(found[0].env(model))
    columns = "platform coordinate (x, y, phi)" if matrix == "A" else \
        f"actuated joint ({', '.join(_joint_names(model))})"
    prog = _program(answer, (3, 3), matrix, allowed, (),
                    {"layout": f"one row per leg, one column per {columns}", "forbidden": ""})
    S = _run(prog, [c.env(model) for c in found], matrix).reshape(3, 3, -1)
    R = np.concatenate([c.reference() for c in found], -1)
    radii = np.concatenate([c.radii() for c in found], 0)
    details = {"matrix": matrix, "samples": int(R.shape[-1])}
    factors = _row_factors(S, R, radii, tol)
    if factors is not None:
        text = _convention(factors, matrix, found[0].geometry.architecture)
        details["factors"] = [c for _, c in factors]
        if text:
            details["convention"] = text
        return make_result("pass", f"correct{': ' + text if text else ''}.", meta,
                           equivalent=True, details=details)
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
        mistake, diagnosis = _first_diagnosis(
            kind.name, found, lambda v: _row_factors(S, v, radii, tol) is not None,
            f"{matrix}")
        if mistake is not None:
            details["matched"] = mistake.key
        elif _row_factors(S[..., :_POSES], R[..., :_POSES], radii[:_POSES], tol) is not None:
            diagnosis = _numbers_note(True, False).strip()
            details["matched"] = "numbers"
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
    >>> import sympy as sp, course_lib as cl
    >>> x, y, phi, xA1, yA1, xb1, yb1, L1, L2 = sp.symbols("x y phi xA1 yA1 xb1 yb1 L1 L2")
    >>> Bx = x + xb1*sp.cos(phi) - yb1*sp.sin(phi)
    >>> By = y + xb1*sp.sin(phi) + yb1*sp.cos(phi)
    >>> dx, dy = Bx - xA1, By - yA1
    >>> d2 = dx**2 + dy**2
    >>> beta = sp.acos((L1**2 + d2 - L2**2) / (2*L1*sp.sqrt(d2)))
    >>> model = cl.models.three_rrr()
    >>> leg_inverse_kinematics(sp.atan2(dy, dx) + beta, model, leg=1, mode=1).status
    'pass'
    >>> r = leg_inverse_kinematics(sp.atan2(dy, dx) - beta, model, leg=1, mode=1)
    >>> print(r.diagnosis)  # doctest: +ELLIPSIS
    Your angle matches the other working mode of the leg. Each leg reaches ...
    """

DOCS["platform_jacobian"] = """Check a Jacobian of the velocity constraints ``A x' = B q'``.

    ``matrix="A"``: ``A = df/dx`` (3 x 3, one row per leg, columns x, y, phi), the closures
    ``f_i = |B_i - C_i(q)| - r_i(q)``; ``matrix="B"``: ``B = -df/dq`` (diagonal). The answer
    may use the pose ``x, y, phi``, the actuated joints, the passive leg angles ``psi1..3`` and
    the parameters. A row of A and the same row of B can carry one factor (the same constraint):
    a row times -1 (the other sign convention), times ``2 L2`` (the closure as a squared
    distance), or by another constant passes, and the message says which. Diagnoses A and B
    swapped, the moment arm ``b_i`` not rotated by phi, the transpose, typed numbers.

    Parameters
    ----------
    answer : 3x3 sympy Matrix or nested list
    model : Model
    matrix : {"A", "B"}, keyword-only

    Returns
    -------
    CheckResult

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> th, psi = sp.symbols("theta1:4"), sp.symbols("psi1:4")
    >>> L1 = sp.Symbol("L1")
    >>> B = sp.diag(*[L1*sp.sin(psi[i] - th[i]) for i in range(3)])
    >>> platform_jacobian(B, cl.models.three_rrr(), matrix="B").status
    'pass'
    >>> print(platform_jacobian(-B, cl.models.three_rrr(), matrix="B").message)
    ... # doctest: +NORMALIZE_WHITESPACE
    correct: with the other sign convention: your B is df/dq, as in A x' + B q' = 0 (the library
    writes A x' = B q', B = -df/dq).
    """

DOCS["leg_closure"] = """Check the loop closure of one leg of a platform: one expression (a
    distance, a squared distance) or two (the x and y components of the vector loop, which may
    use the passive angle ``psi_i``) that vanish exactly where leg ``leg`` is assembled.

    Judged at assembled configurations (any form that vanishes there passes) and where the leg's
    actuated joint is moved away (it must not vanish there). Diagnoses the platform joint placed
    without the platform's rotation.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> x, y, phi, th, L1, L2 = sp.symbols("x y phi theta1 L1 L2")
    >>> xA, yA, xb, yb = sp.symbols("xA1 yA1 xb1 yb1")
    >>> Bx = x + xb*sp.cos(phi) - yb*sp.sin(phi)
    >>> By = y + xb*sp.sin(phi) + yb*sp.cos(phi)
    >>> f = (Bx - xA - L1*sp.cos(th))**2 + (By - yA - L1*sp.sin(th))**2 - L2**2
    >>> leg_closure(f, cl.models.three_rrr()).status
    'pass'
    """
