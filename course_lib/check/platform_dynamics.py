"""Checks of the parallel platforms' dynamics questions (stage 04): the mass matrix reduced to
the platform pose (or to the actuated joints), the angle at which a rotation of the platform
meets a parallel singularity (where the actuator torques blow up), and the time at which the
platform under constant torques closes on a singularity (:data:`QUANTITIES`, entries of the
``quantity`` check, added to :data:`course_lib.check.analysis.QUANTITIES` by the platforms'
registration in :mod:`course_lib.families.unmoved`).

The judges of a reported pose (an assembly mode, a serial singularity) are in
:mod:`.platform_poses`, re-exported here for the table of kinds.

The kinematics questions, the sample configurations and the answer readers are in
:mod:`.platform`; this module adds the two judges that need the model's equations (the
full-coordinate mass matrix of its Kane equations) or its dynamics layer
(:func:`course_lib.platform_dynamics.singular_rotation`). See :mod:`.platform` for how each is
registered in the table of kinds.
"""
from __future__ import annotations

import numpy as np

from ..models.mutations.parallel_platform import kinematic_mistakes, platform_mutations
from .analysis import Quantity
from .evaluate import Program
from .normalize import AnswerError, to_table
from .platform import Case, _begin, _choice, _joint_names, _kin, _platform_model, _program, _run
from .platform_poses import DOCS as POSE_DOCS, OPTIONS as POSE_OPTIONS, judge_assembly_mode, \
    judge_serial_singularity
from .result import make_result

__all__ = ["judge_mass_matrix", "judge_singular_angle", "mass_matrix_reference", "DOCS",
           "judge_assembly_mode", "judge_serial_singularity", "POSE_DOCS", "POSE_OPTIONS",
           "free_response_time", "TUTORIAL_RUN", "QUANTITIES"]

DOCS = {}


# --- the mass matrix reduced to the platform pose -------------------------------------------
def _speed_map(model, pose, mode, values, *, swapped=False):
    """E (9, 3): all nine rates u = E x' for a platform twist x' (the velocity map)."""
    from ..models import parallel
    g = parallel.geometry(model, values)
    q = _kin().inverse_kinematics(g, pose, mode=mode)
    jac = _kin().jacobians(g, pose, q)
    K = jac.J if swapped else jac.inverse          # q' = K x'
    cols = [parallel.leg_speeds(g, pose, q, e, K @ e) for e in np.eye(3)]
    return np.column_stack(cols), q


def _full_mass(ref):
    """The compiled 9 x 9 mass matrix of the model's equations in all rates u."""
    def build():
        M = ref.model.eom.augmented.mass_matrix
        return Program(list(M))
    return ref.memo("platform full mass matrix", build)


def mass_matrix_reference(ref, *, pose, mode, space="platform", values=None, swapped=False):
    """The reduced mass matrix (3, 3) at a pose: ``E^T M E``, or in the actuated rates.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib.check.reference import reference
    >>> Mx = mass_matrix_reference(reference(cl.models.three_rrr()), pose=[0, 0, 0],
    ...                            mode=(1, 1, 1))
    >>> bool(np.allclose(Mx, Mx.T)), bool(np.all(np.linalg.eigvalsh(Mx) > 0))
    (True, True)
    """
    from ..models import parallel
    model = ref.model
    values = dict(model.defaults(), **(values or {}))
    pose = np.asarray(pose, dtype=float)
    E, q = _speed_map(model, pose, tuple(mode), values, swapped=swapped)
    g = parallel.geometry(model, values)
    pts = _kin().leg_points(g, pose, q)
    e = pts["B"] - pts["C"]
    psi = np.arctan2(e[:, 1], e[:, 0])
    env = {k: np.array([float(v)]) for k, v in values.items()}
    names = [str(c).split("(")[0] for c in model.q]
    for n, v in zip(names, [*q, *psi, *pose], strict=True):
        env[n] = np.array([float(v)])
    M9 = _full_mass(ref).run(env, magnitudes=False)[0].real.reshape(9, 9)
    Mx = E.T @ M9 @ E
    if space == "actuated":
        J = _kin().jacobians(g, pose, q).J
        return J.T @ Mx @ J
    return Mx


def judge_mass_matrix(kind, answer, ref, opts, meta):
    """The judge of ``platform_mass_matrix``: 3 x 3 numbers at the stated pose."""
    model = _begin(answer, ref, "mass matrix")
    space = _choice(opts, "space", {"platform": "M_x, in x', y', phi'",
                                    "actuated": "M_q, in the actuated rates"})
    tol = float(opts["tol"])
    try:
        pose = np.asarray(opts["pose"], dtype=float).reshape(3)
        mode = tuple(int(m) for m in opts["mode"])
        reference_at = lambda **kw: mass_matrix_reference(  # noqa: E731
            ref, pose=pose, mode=mode, **{"space": space, **kw})
        R = reference_at()
    except (TypeError, ValueError) as err:
        raise AnswerError("invalid", f"the question's pose or working mode is not one the "
                                     f"platform can take ({err}); this is a problem in the "
                                     "question itself.") from None
    from ..models import parallel
    g = parallel.geometry(model)
    q = _kin().inverse_kinematics(g, pose, mode=mode)
    one = Case(model.defaults(), g, pose[None], q[None], np.array([mode]))
    env = one.env(model)
    rates = "x', y', phi'" if space == "platform" else ", ".join(f"{n}'" for n in
                                                                  _joint_names(model))
    prog = _program(answer, (3, 3), "mass matrix", list(env), (),
                    {"layout": f"one row and one column per rate: {rates}", "forbidden": ""})
    S = _run(prog, [env], "mass matrix").reshape(3, 3)
    scale = np.abs(R).max()
    details = {"space": space, "pose": pose.tolist(), "mode": list(mode)}
    close = lambda X: np.abs(S - X) <= tol * scale + 1e-15  # noqa: E731
    if close(R).all():
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    wrong = [tuple(w) for w in np.argwhere(~close(R))]
    which = ("every entry differs" if len(wrong) == 9 else
             f"{'entries' if len(wrong) > 1 else 'entry'} "
             f"{', '.join(f'M[{i}, {j}]' for i, j in wrong)} "
             f"differ{'' if len(wrong) > 1 else 's'}")
    message = (f"your mass matrix is not the model's at this pose: {which} (largest difference "
               f"{np.abs(S - R).max():.4g} against entries up to {scale:.4g}).")
    diagnosis = None
    if opts["diagnose"]:
        candidates = [(m.key, f"Your mass matrix matches the model in which {m.title}. "
                              f"{m.explanation}",
                       reference_at(values={k: float(v) for k, v in m.subs.items()}))
                      for m in platform_mutations(None, model)]
        other = "actuated" if space == "platform" else "platform"
        candidates.append((
            "space", f"Your matrix is the mass matrix in the {other} rates; the question asks "
                     f"for it in the {space} rates ({rates}). The two are related by "
                     "x' = J q' (J = A^-1 B): M_q = J^T M_x J.",
            reference_at(space=other)))
        for mistake in kinematic_mistakes(kind.name, g.actuator):
            candidates.append((mistake.key, f"Your mass matrix matches the one built with "
                                            f"{mistake.title}. {mistake.explanation}",
                               reference_at(swapped=True)))
        diagnosis = _with_margin(S, R, candidates, tol * scale + 1e-15, details)
    return make_result("fail", message, meta, wrong=wrong, diagnosis=diagnosis,
                       details=details)


def _with_margin(S, R, candidates, tol, details):
    """The text of the first candidate ``(key, text, matrix)`` the numbers match, named with
    the margin of :mod:`course_lib.check.diagnose` (the model's matrix a candidate too)."""
    from .diagnose import SEPARATION, clear_margin

    def ratio(X):
        return float(np.abs(S - X).max() / tol)
    rated = [(key, text, ratio(alt)) for key, text, alt in candidates if alt is not None]
    matched = [(key, text, r) for key, text, r in rated if r <= 1]
    if not matched:
        return None
    others = [r for key, _, r in rated if r > 1] + [ratio(R)]
    if not clear_margin([r for _, _, r in matched], others, separation=SEPARATION):
        details["ambiguous"] = [key for key, _, _ in matched]
        return None
    details["matched"] = matched[0][0]
    return matched[0][1]


# --- the angle of a parallel singularity ---------------------------------------------------
def _number(answer):
    table = to_table(answer, "your angle")
    if table.shape != (1, 1):
        raise AnswerError("invalid", f"your angle is one number (in rad); yours is "
                                     f"{table.container}.")
    value = table.entries[0]
    if getattr(value, "free_symbols", None):
        raise AnswerError("invalid", f"your angle is one number (in rad), but it contains "
                                     f"{', '.join(sorted(map(str, value.free_symbols)))}.")
    try:
        number = complex(value)
    except (TypeError, ValueError):
        raise AnswerError("invalid", "your angle is not a number.") from None
    if number.imag or not np.isfinite(number.real):
        raise AnswerError("invalid", f"your angle is {value}, not a finite real number.")
    return number.real


def judge_singular_angle(kind, answer, ref, opts, meta):
    """The judge of ``singular_angle``: where turning the platform meets ``det A = 0``."""
    from ..models import parallel
    from ..platform_dynamics import PlatformDynamicsError, singular_rotation
    value, tol = _number(answer), float(opts["tol"])
    model = _platform_model(ref)
    try:
        start = np.asarray(opts["start"], dtype=float).reshape(3)
        mode = tuple(int(m) for m in opts["mode"])
        expected = singular_rotation(parallel.geometry(model), start, mode=mode)
    except (TypeError, ValueError, PlatformDynamicsError) as err:
        raise AnswerError("invalid", f"the question's start pose or working mode has no "
                                     f"parallel singularity to find ({err}); this is a problem "
                                     "in the question itself.") from None
    details = {"start": start.tolist(), "mode": list(mode), "tol": tol}
    if abs(value - expected) <= tol:
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    message = (f"your angle ({value:.6g} rad) is not where this rotation meets the parallel "
               f"singularity: it is off by more than {tol:g} rad.")
    diagnosis = None
    if opts["diagnose"]:
        if abs(value - np.degrees(expected)) <= np.degrees(tol):
            details["matched"] = "degrees"
            diagnosis = ("Your value is the right angle in degrees; give it in radians (the "
                         "unit of phi).")
        elif abs(value + expected - 2 * start[2]) <= tol:
            details["matched"] = "direction"
            diagnosis = ("Your value has the right size but the wrong direction of rotation "
                         "from the start: look at the sign of phi where det A changes sign.")
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


DOCS["platform_mass_matrix"] = """Check the mass matrix of a platform reduced to 3 rates, as
    numbers at a pose.

    ``space="platform"``: ``M_x`` with ``T = x'^T M_x x' / 2`` (x' = (x', y', phi'), the whole
    mechanism: platform and legs); ``space="actuated"``: ``M_q`` in the actuated rates. At the
    ``pose`` and working ``mode`` given, default parameter values (symbols in the answer are
    evaluated there). Diagnoses the legs left out, links as point masses, the platform's inertia
    left out, A and B swapped in the velocity map, the other space.

    Parameters
    ----------
    answer : 3x3 numbers (array, Matrix, nested list)
    model : Model
    pose : (x, y, phi), keyword-only
        Default (0.02, 0.01, 0.2).
    mode : three ints, keyword-only
        Working mode, default (1, 1, 1).
    space : {"platform", "actuated"}, keyword-only

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> model = cl.models.three_rrr()
    >>> p = model.defaults()
    >>> r = platform_mass_matrix(np.diag([p["mp"], p["mp"], p["Ip"]]), model)
    >>> r.status, r.details["matched"]
    ('fail', 'legs_massless')
    """

DOCS["singular_angle"] = """Check the platform angle [rad] at which turning the platform about
    its start position meets a parallel singularity (``det A = 0``: the torques blow up there).

    ``start`` is the pose the rotation starts from (its x, y are kept), ``mode`` the working
    mode; ``tol`` (1e-3 rad) the tolerance. Diagnoses degrees for radians and the wrong direction.

    Examples
    --------
    >>> import course_lib as cl
    >>> model = cl.models.three_rrr()
    >>> singular_angle(0.2985, model, mode=[1, -1, 1]).status
    'pass'
    >>> singular_angle(17.1, model, mode=[1, -1, 1]).diagnosis
    'Your value is the right angle in degrees; give it in radians (the unit of phi).'
    """


# --- the free response under constant torques (a quantity) -----------------------------------
#: The run the tutorial shows (t04-25): the catalogue's parameters, -0.5 N m at each active joint.
TUTORIAL_RUN = {"torque": -0.5, "t_end": 5.0}
#: The reference run's solver settings. ``max_step`` matters more than the tolerances: the
#: singularity measures are watched only at the solver's steps, and a dip below ``near``
#: shorter than a step is missed (``free_response`` bounds its steps by ``WATCH_STEP`` unless
#: told otherwise; the exercise gives ``max_step=1e-3``). For the exercise's run the stopping
#: time agrees to 1e-9 relative over rtol 1e-6..1e-10 and max_step 1e-3..2e-4
#: (tests/test_stage04_checks.py measures it), so a question's ``rtol=1e-3`` admits the four
#: digits ``free_response`` prints and nothing of another run.
_RUN = {"rtol": 1e-10, "atol": 1e-12, "max_step": 1e-3}
_RUNS: dict = {}


def free_response_time(model, params, *, amplitude, settings=None):
    """When the platform, at rest at pose 0 in working mode (+1, +1, +1) with the constant torque
    ``amplitude`` [N m] at each active joint, closes on a singularity (s): ``t_stop`` of
    :meth:`course_lib.platform_dynamics.PlatformDynamics.free_response` (its default ``near``
    of 0.01), within ``TUTORIAL_RUN["t_end"]`` s, with the solver ``settings`` (``_RUN``)."""
    from .. import platform_dynamics
    if getattr(model, "builder", None) is None or model.builder.__name__ != "three_rrr":
        raise AnswerError("invalid", f"the free-response time is defined here for the 3-RRR "
                                     f"(cl.models.three_rrr()), not for "
                                     f"{getattr(model, 'name', model)!r}: a problem in the "
                                     "question itself.")
    if amplitude is None:
        raise AnswerError("invalid", "the free response needs the torque: amplitude=... (N m at "
                                     "each active joint); a problem in the question itself.")
    settings = settings or _RUN
    key = (tuple(sorted((k, float(v)) for k, v in params.items())), float(amplitude),
           tuple(sorted(settings.items())))
    if key not in _RUNS:
        dyn = platform_dynamics.dynamics(model)
        free = dyn.free_response([float(amplitude)] * 3, TUTORIAL_RUN["t_end"],
                                 p=dyn.params(dict(params)), **settings)
        _RUNS[key] = free.t_stop
    if _RUNS[key] is None:
        raise AnswerError("invalid", f"with these parameters and {amplitude:g} N m the platform "
                                     f"meets no singularity within {TUTORIAL_RUN['t_end']:g} s: "
                                     "a problem in the question itself.")
    return float(_RUNS[key])


def _tutorial_time(model, params, *, amplitude=None):
    return free_response_time(model, model.defaults(), amplitude=TUTORIAL_RUN["torque"])


def _tutorial_torque(model, params, *, amplitude=None):
    return free_response_time(model, params, amplitude=TUTORIAL_RUN["torque"])


QUANTITIES = {
    "free_response_time": Quantity(
        "free_response_time", "time to the singularity", "s", free_response_time,
        amplitude="required", mutations=False,
        related=(
            ("tutorial_run", "Your value is the time of the tutorial's run, computed with the "
             "tutorial's parameters (the catalogue's defaults) and -0.5 N m, not the "
             "exercise's: run dyn.free_response with the exercise's torque and "
             "p=dyn.params(...) of its parameter values.", _tutorial_time),
            ("tutorial_torque", "Your value is the time with the tutorial's torque, -0.5 N m at "
             "each active joint, on the exercise's parameters: put in the exercise's torque.",
             _tutorial_torque))),
}
