"""Checks of a platform pose a student reports (stage 04): one assembly mode of the forward
kinematics, and a pose at which a leg of a 3-RRR is stretched or folded (a serial singularity).

Two kinds of the table (:mod:`.kinds`, stage-04 block, through :mod:`.platform_dynamics`):

* ``assembly_mode`` -- the pose ``(x, y, phi)`` of the assembly mode of given actuated joints
  ``q`` in which the legs are in the working modes ``mode``. The reference is
  :func:`course_lib.kinematics.parallel.forward_kinematics` (every real root of its polynomial);
  a pose of another assembly mode of the same ``q`` is named as such (with its working modes),
  a pose the legs cannot hold at ``q`` is told by how many millimetres each distal link misses
  its platform joint, an angle in degrees is named.
* ``serial_singularity`` -- a pose at which leg ``leg`` is fully stretched
  (``|B_i - A_i| = L1 + L2``) or folded (``|L1 - L2|``): ``det B = 0``, a motor turns without
  moving the platform. Any such pose passes if every other leg still reaches its platform joint.
  A pose near the singularity fails with the distance in millimetres and the angle the elbow is
  still bent by; another leg stretched, the other of stretched and folded, and degrees are named.

Both judge numbers against the library's kinematics directly (no sampling, no symbols): the
answer is one pose, not an expression. Written here, not on :mod:`.questions`, because the
generic judges compare expressions at sample states; a pose has no sample states.
"""
from __future__ import annotations

import numpy as np

from .normalize import AnswerError, to_table
from .result import make_result

__all__ = ["judge_assembly_mode", "judge_serial_singularity", "OPTIONS", "DOCS"]

#: The options of the two kinds, with their defaults (plain JSON data).
OPTIONS = {
    "assembly_mode": {"q": None, "mode": [1, 1, 1], "turned": None, "tol": 1e-4},
    "serial_singularity": {"leg": 1, "how": "stretched", "tol": 1e-6},
}
DOCS = {}
_TURNED = {None: "", "counter-clockwise": 1.0, "clockwise": -1.0}
_HOW = {"stretched": "fully stretched (|B_i - A_i| = L1 + L2)",
        "folded": "folded back on itself (|B_i - A_i| = |L1 - L2|)"}


def _parallel():
    from ..kinematics import parallel
    return parallel


def _geometry(ref):
    """The kinematics geometry of the check's model at its default parameters."""
    from ..models import parallel
    try:
        return parallel.geometry(ref.model)
    except TypeError:
        raise AnswerError("invalid", f"this check is about a parallel platform "
                                     f"(cl.models.three_rrr, three_prr, three_rpr); the model "
                                     f"given is {getattr(ref.model, 'name', ref.model)!r}."
                          ) from None


def _pose(answer):
    """The answer as three floats (x [m], y [m], phi [rad])."""
    table = to_table(answer, "your pose")
    if table.shape not in ((3, 1), (1, 3)):
        raise AnswerError("invalid", f"your pose is three numbers (x [m], y [m], phi [rad]); "
                                     f"yours is {table.container} of shape "
                                     f"{table.shape[0]}x{table.shape[1]}.")
    values = []
    for name, entry in zip(("x", "y", "phi"), table.entries, strict=True):
        if getattr(entry, "free_symbols", None):
            raise AnswerError("invalid", f"your {name} contains "
                                         f"{', '.join(sorted(map(str, entry.free_symbols)))}; "
                                         "give numbers.")
        try:
            value = complex(entry)
        except (TypeError, ValueError):
            raise AnswerError("invalid", f"your {name} is not a number.") from None
        if value.imag or not np.isfinite(value.real):
            raise AnswerError("invalid", f"your {name} is {entry}, not a finite real number.")
        values.append(value.real)
    return np.array(values)


def _question_error(what, err=""):
    why = f" ({err})" if str(err) else ""
    return AnswerError("invalid", f"the question's {what}{why}; this is a problem in the "
                                  "question itself.")


def _modes_text(mode):
    return "(" + ", ".join(f"{int(m):+d}" for m in mode) + ")"


def _angle_gap(a, b):
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def _same_pose(pose, other, tol):
    return max(abs(pose[0] - other[0]), abs(pose[1] - other[1]),
               _angle_gap(pose[2], other[2])) <= tol


# --- one assembly mode of the forward kinematics -----------------------------------------------
def _words(mode, turned=None):
    """"working modes (+1, -1, +1)", and "turned clockwise (phi < 0)" when ``turned`` says."""
    text = f"working modes {_modes_text(mode)}"
    if turned:
        text += f", turned {turned} (phi {'>' if _TURNED[turned] > 0 else '<'} 0)"
    return text


def _turn_of(phi):
    return "counter-clockwise" if phi > 0 else "clockwise"


def _asked_mode(g, opts):
    """(fk, q, words, index): every assembly mode of the question's joints, what the question
    says of the one it asks for, and its index."""
    kin = _parallel()
    turned = opts.get("turned")
    if turned not in _TURNED:
        raise _question_error(f'turned must be None, "counter-clockwise" or "clockwise", not '
                              f"{turned!r}") from None
    try:
        q = np.asarray(opts["q"], dtype=float).reshape(3)
        mode = tuple(int(m) for m in opts["mode"])
        fk = kin.forward_kinematics(g, q)
    except (TypeError, ValueError) as err:
        raise _question_error("actuated joints q or working mode are not usable", err) from None
    hits = [k for k, m in enumerate(fk.modes) if tuple(int(v) for v in m) == mode
            and (not turned or np.sign(fk.poses[k][2]) == _TURNED[turned])]
    if len(hits) != 1:
        raise _question_error(f"{_words(mode, turned)} names {len(hits)} of the {fk.count} "
                              "assembly modes of these joints, not one") from None
    return fk, q, _words(mode, turned), hits[0]


def _misses(g, pose, q):
    """How far each leg's distal link misses its platform joint at ``q`` [m] (signed)."""
    return np.asarray(_parallel().closure(g, pose, q), dtype=float).reshape(3)


def judge_assembly_mode(kind, answer, ref, opts, meta):
    """The judge of ``assembly_mode``: the pose of one assembly mode of given joints."""
    pose = _pose(answer)
    g = _geometry(ref)
    tol = float(opts["tol"])
    fk, q, words, k = _asked_mode(g, opts)
    expected = fk.poses[k]
    details = {"q": q.tolist(), "asked": words, "tol": tol, "count": int(fk.count)}
    if _same_pose(pose, expected, tol):
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    miss = _misses(g, pose, q)
    if np.abs(miss).max() <= tol * g.length:
        message = (f"your pose is assembled at these joint angles, but it is not the assembly "
                   f"mode the question asks for ({words}).")
    else:
        worst = int(np.argmax(np.abs(miss)))
        message = (f"your pose is not one the legs can hold at these joint angles: the distal "
                   f"link of leg {worst + 1} misses its platform joint by "
                   f"{1e3 * abs(miss[worst]):.3g} mm (legs 1-3: "
                   f"{', '.join(f'{1e3 * m:.3g}' for m in miss)} mm).")
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _assembly_diagnosis(pose, fk, k, words, tol, details)
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


def _assembly_diagnosis(pose, fk, k, words, tol, details):
    for j, other in enumerate(fk.poses):
        if j != k and _same_pose(pose, other, tol):
            details["matched"] = "other_assembly_mode"
            return (f"Your pose is another assembly mode of the same joint angles: the one in "
                    f"{_words(fk.modes[j], _turn_of(other[2]))}. These joints hold the platform "
                    f"in {fk.count} assembly modes; the question asks for the one in {words} "
                    "(mode +1: the elbow on the left of the line from A_i to B_i). Compare each "
                    "of fk.poses, its fk.modes and its drawing with the description.")
    in_radians = np.array([pose[0], pose[1], np.radians(pose[2])])
    if any(_same_pose(in_radians, other, tol) for other in fk.poses):
        details["matched"] = "degrees"
        return "Your phi is in degrees; give the platform's angle in radians."
    return None


# --- a serial singularity: one leg stretched or folded ------------------------------------------
def _reach(g, pose):
    """|B_i - A_i| of each leg [m] (3,), and the stretched and folded lengths (3,) each."""
    B = _parallel().leg_points(g, pose, np.zeros(3))["B"]
    d = np.linalg.norm(B - g.base, axis=1)
    return d, g.proximal + g.distal, np.abs(g.proximal - g.distal)


def _elbow_bend(g, d, i, how):
    """How far (deg) the elbow of leg i is from the straight (or folded) line, at distance d."""
    l1, l2 = g.proximal[i], g.distal[i]
    c = np.clip((l1**2 + l2**2 - d**2) / (2 * l1 * l2), -1.0, 1.0)
    inner = np.degrees(np.arccos(c))          # the angle at the elbow, 180 deg when stretched
    return 180.0 - inner if how == "stretched" else inner


def judge_serial_singularity(kind, answer, ref, opts, meta):
    """The judge of ``serial_singularity``: a pose at which leg ``leg`` is stretched or folded."""
    pose = _pose(answer)
    g = _geometry(ref)
    if g.actuator != "revolute":
        raise AnswerError("invalid", f"this check is about the legs of a 3-RRR (a revolute "
                                     f"motor, two links); the model is a {g.architecture}. "
                                     "This is a problem in the question itself.")
    how = opts["how"]
    if how not in _HOW:
        raise _question_error(f'how must be "stretched" or "folded", not {how!r}') from None
    try:
        leg = int(opts["leg"])
    except (TypeError, ValueError) as err:
        raise _question_error("leg is not a leg number", err) from None
    if leg not in (1, 2, 3):
        raise _question_error(f"leg is {leg}; the legs are 1, 2, 3") from None
    tol = float(opts["tol"])
    i = leg - 1
    d, stretched, folded = _reach(g, pose)
    target = (stretched if how == "stretched" else folded)[i]
    off = d[i] - target
    details = {"leg": leg, "how": how, "tol": tol, "off_by": float(off)}
    others = [j for j in range(3) if j != i
              and not (folded[j] - tol <= d[j] <= stretched[j] + tol)]
    length = "L1 + L2" if how == "stretched" else "|L1 - L2|"
    if abs(off) <= tol and not others:
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    if abs(off) > tol:
        side = ("beyond its reach: no elbow angle joins it there" if
                (off > 0) == (how == "stretched") else
                f"short of {how}: its elbow is still bent by "
                f"{_elbow_bend(g, d[i], i, how):.3g} deg")
        message = (f"at your pose leg {leg} is not {_HOW[how]}: |B_{leg} - A_{leg}| = "
                   f"{d[i]:.6g} m against {length} = {target:.6g} m, {1e3 * abs(off):.3g} mm "
                   f"{side} (the check accepts {1e3 * tol:g} mm).")
    else:
        j = others[0]
        message = (f"leg {leg} is {how} at your pose, but leg {j + 1} cannot reach its platform "
                   f"joint there (|B_{j + 1} - A_{j + 1}| = {d[j]:.4g} m, its links reach "
                   f"{folded[j]:.4g} to {stretched[j]:.4g} m): the platform cannot be in that "
                   "pose.")
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _serial_diagnosis(g, pose, i, how, tol, details)
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


def _serial_diagnosis(g, pose, i, how, tol, details):
    d, stretched, folded = _reach(g, pose)
    for j in range(3):
        for kind, target in (("stretched", stretched[j]), ("folded", folded[j])):
            if (j, kind) == (i, how) or abs(d[j] - target) > tol:
                continue
            if j == i:
                details["matched"] = kind
                return (f"Your pose has leg {i + 1} {_HOW[kind]}, the other serial singularity "
                        f"of the leg; the question asks for it {_HOW[how]}.")
            details["matched"] = "other_leg"
            return (f"Your pose has leg {j + 1} {kind}, not leg {i + 1}: the legs are numbered "
                    "by their base joints A_1, A_2, A_3 (g.base).")
    in_radians = np.array([pose[0], pose[1], np.radians(pose[2])])
    d2, s2, f2 = _reach(g, in_radians)
    if abs(d2[i] - (s2 if how == "stretched" else f2)[i]) <= tol:
        details["matched"] = "degrees"
        return "Your phi is in degrees; give the platform's angle in radians."
    return None


DOCS["assembly_mode"] = """Check the pose of one assembly mode of a platform's forward
    kinematics.

    ``q`` are the actuated joints (rad for the 3-RRR, m for the sliders), ``mode`` the working
    modes of the three legs in the assembly mode asked for (as ``forward_kinematics(g, q).modes``
    lists them) and ``turned`` (None, ``"counter-clockwise"``: phi > 0, ``"clockwise"``) where
    several assembly modes share those working modes; the answer is its pose ``(x [m], y [m], phi [rad])``, within ``tol`` (1e-4, m
    and rad). Diagnoses another assembly mode of the same joints (naming its working modes) and
    degrees; a pose the legs cannot hold is told by how far each distal link misses.

    Parameters
    ----------
    answer : three numbers (list, array, Matrix)
    model : Model
    q : three numbers, keyword-only
    mode : three ints, keyword-only
    turned : {None, "counter-clockwise", "clockwise"}, keyword-only

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from course_lib.kinematics import parallel as pk
    >>> model = cl.models.three_rrr()
    >>> g = cl.models.parallel.geometry(model)
    >>> q = pk.inverse_kinematics(g, [0.0, 0.03, 0.1], mode=(1, 1, 1)).tolist()
    >>> asked = dict(q=q, mode=[1, 1, 1], turned="counter-clockwise")   # two share the modes
    >>> assembly_mode([0.0, 0.03, 0.1], model, **asked).status
    'pass'
    >>> assembly_mode([0.0, 0.03, 5.73], model, **asked).details["matched"]
    'degrees'
    """

DOCS["serial_singularity"] = """Check a pose at which one leg of a 3-RRR is stretched or folded
    (a serial singularity: ``det B = 0``).

    ``leg`` (1, 2 or 3) names the leg, ``how`` ``"stretched"`` (``|B_i - A_i| = L1 + L2``) or
    ``"folded"`` (``|L1 - L2|``); every other leg must still reach its platform joint. ``tol``
    (1e-6 m) on ``|B_i - A_i|``. A pose off the singularity is told by how many millimetres and
    how far the elbow is still bent; another leg, the other of stretched and folded, and degrees
    are diagnosed.

    Parameters
    ----------
    answer : three numbers (x [m], y [m], phi [rad])
    model : Model
    leg : int, keyword-only
    how : {"stretched", "folded"}, keyword-only

    Examples
    --------
    >>> import course_lib as cl
    >>> model = cl.models.three_rrr()             # A_1 = (0, 0.4), b_1 = (0, 0.1), L1 + L2 = 0.4
    >>> serial_singularity([0.0, -0.1, 0.0], model, leg=1).status
    'pass'
    >>> r = serial_singularity([0.0, -0.099, 0.0], model, leg=1)
    >>> r.status, round(r.details["off_by"] * 1e3, 3)
    ('fail', -1.0)
    """
