"""Model-aware checks: the quantities a student derives, checked against a catalogue model.

``mass_matrix``, ``forcing``, ``kinetic_energy``, ``potential_energy``, ``equations`` and
``linearization`` each take the student's answer and a :class:`~course_lib.models.Model`, and
return a :class:`~course_lib.check.CheckResult` -- never an exception. They accept plain symbols
(``theta1``, ``theta1_dot``, ``m1``) or functions of time, any SymPy/numpy/list container, and
the model's own speeds (``u1`` for ``theta1_dot``). A wrong answer is diagnosed against the
mutated models of :mod:`course_lib.models.mutations`.

Every check is a thin wrapper around :func:`verdict`, a pure function of
``(kind, answer, model spec, options)``: the instructor's grader calls it in its own process with
the records of :data:`~course_lib.check.REGISTRY`, so the verdict a student sees is the one the
grader computes, and nothing in the student's kernel can change it.

The full equations and the linearization are checked in :mod:`.dynamics`.
"""
from __future__ import annotations

import difflib
import os
import itertools

import numpy as np
import sympy as sp

from .compare import (RTOL, ATOL, BorderlineTimeout, close, compile_answer, plain_by_name,
                      symbolically_zero, time_limit)
from .diagnose import entry_label, entry_notes, find_matches, involved_names, join, rank
from .normalize import (AnswerError, as_scalar, as_square, as_vector, is_unanswered, to_table,
                        unknown_message)
from .reference import reference
from .registry import record
from .result import CheckResult
from .sampling import sample

__all__ = ["mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations",
           "linearization", "verdict", "model_from_spec", "model_spec", "KINDS"]

KINDS = ("mass_matrix", "forcing", "kinetic_energy", "potential_energy", "equations",
         "linearization")
LABELS = {"mass_matrix": "mass matrix", "forcing": "forcing vector",
          "kinetic_energy": "kinetic energy", "potential_energy": "potential energy",
          "equations": "equations of motion", "linearization": "linearization"}
_PREFIX = {"mass_matrix": "M", "forcing": "forcing", "kinetic_energy": "T",
           "potential_energy": "V"}
_COMMON = {"rtol": RTOL, "atol": ATOL, "diagnose": True, "confirm": "auto", "timeout": 1.0}
_OPTIONS = {"mass_matrix": {}, "forcing": {}, "kinetic_energy": {},
            "potential_energy": {"constant": True}, "equations": {},
            "linearization": {"equilibrium": None, "inputs0": None, "numeric_rtol": 1e-6}}


# --- model specs (what the grader stores) --------------------------------------------------
def model_spec(model) -> dict:
    """``{"builder": name, "options": {...}}``: how to rebuild ``model`` in another process."""
    builder = getattr(model, "builder", None)
    return {"builder": None if builder is None else builder.__name__,
            "options": dict(getattr(model, "options", {}) or {})}


_SPEC_CACHE: dict = {}


def model_from_spec(spec):
    """The model a spec describes (a Model is returned as is).

    Only the catalogue functions exported by :mod:`course_lib.models` can be named, so a record
    cannot make the grader call anything else.

    Examples
    --------
    >>> model_from_spec({"builder": "double_pendulum", "options": {"angles": "absolute"}}).name
    'double pendulum (absolute angles)'
    """
    if hasattr(spec, "eom") and hasattr(spec, "links"):
        return spec
    from .. import models
    name = spec.get("builder") if isinstance(spec, dict) else None
    exported = set(getattr(models, "__all__", ()))
    func = getattr(models, name, None) if isinstance(name, str) and name in exported else None
    if func is None or isinstance(func, type) or not callable(func):
        raise ValueError(f"{name!r} is not a model of course_lib.models "
                         f"(known: {', '.join(sorted(n for n in exported if n[0].islower()))}).")
    options = dict(spec.get("options") or {})
    key = (name, tuple(sorted((k, repr(v)) for k, v in options.items())))
    if key not in _SPEC_CACHE:
        _SPEC_CACHE[key] = func(**options)
    return _SPEC_CACHE[key]


# --- results --------------------------------------------------------------------------------
def _result(status, message, meta, *, equivalent=False, wrong=(), diagnosis=None, details=None):
    return CheckResult(status, equivalent, [tuple(int(i) for i in w) for w in wrong], message,
                       diagnosis, dict(details or {}), meta["question"], meta["points"],
                       meta["hidden"], meta["kind"])


def verdict(kind, answer, spec, **options) -> CheckResult:
    """The verdict of a model-aware check, as a pure function of its inputs.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS` (or ``"compare"``, with ``spec`` the expected answer).
    answer : object
        The student's answer (SymPy objects, numbers, containers).
    spec : dict or Model
        ``{"builder": ..., "options": ...}`` as stored in a REGISTRY record, or the model.
    **options
        The check's options (``question``, ``points``, ``hidden`` and the kind's own).

    Examples
    --------
    >>> import sympy as sp
    >>> m, a, I = sp.symbols("m a I")
    >>> spec = {"builder": "single_pendulum", "options": {}}
    >>> verdict("mass_matrix", sp.Matrix([[I + m * a**2]]), spec).status
    'pass'
    """
    meta = {"question": options.pop("question", None), "points": options.pop("points", 1),
            "hidden": bool(options.pop("hidden", False)), "kind": kind}
    if kind == "compare":
        from .compare import compare_verdict
        return compare_verdict(spec, answer, **options, **{k: meta[k] for k in
                                                           ("question", "points", "hidden")})
    try:
        if kind not in KINDS:
            raise AnswerError("invalid", f"unknown check {kind!r}; use one of {', '.join(KINDS)}.")
        opts = dict(_COMMON, **_OPTIONS[kind])
        if os.environ.get("COURSE_LIB_GRADING") == "1":
            # inside a grading kernel: the grader recomputes every verdict and its diagnosis in
            # its own process, so the in-kernel check skips the costly diagnosis
            opts["diagnose"] = False
        unknown = set(options) - set(opts)
        if unknown:
            name = sorted(unknown)[0]
            close_ = difflib.get_close_matches(name, list(opts) + ["question", "points",
                                                                   "hidden"], n=1)
            raise AnswerError("invalid", f"unknown option {name!r} for this check"
                                         + (f"; did you mean {close_[0]!r}?" if close_ else "."))
        opts.update(options)
        if is_unanswered(answer):
            raise AnswerError("unanswered", "not answered yet: replace `...` by your answer.")
        try:
            model = model_from_spec(spec)
        except Exception as err:  # noqa: BLE001
            raise AnswerError("invalid", f"the model of this question cannot be built ({err}); "
                                         "this is a problem in the question itself.") from None
        ref = reference(model)
        if kind in ("equations", "linearization"):
            from . import dynamics
            return getattr(dynamics, kind)(answer, ref, opts, meta)
        return _quantity(kind, answer, ref, opts, meta)
    except AnswerError as err:
        return _result(err.status, err.message, meta)
    except Exception as err:  # noqa: BLE001 - a check never raises into a notebook
        return _result("invalid", f"the check could not process this answer "
                                  f"({type(err).__name__}: {err}). Please tell your instructor.",
                       meta, details={"error": repr(err)})


def _check(kind, answer, model, question, points, hidden, options):
    result = verdict(kind, answer, model, question=question, points=points, hidden=hidden,
                     **options)
    if question is not None:
        try:
            spec = {"model": model_spec(model)}
        except Exception:  # noqa: BLE001
            spec = {"model": None}
        record(result, kind=kind, spec=spec, options=options)
    return result


def mass_matrix(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check a mass matrix ``M(q)`` (n x n) against ``model.eom.mass_matrix``.

    Parameters
    ----------
    answer : sympy.Matrix, nested list, numpy array, or an EOM
        Rows and columns in the order of the model's coordinates ``q``.
    model : Model
    question, points, hidden :
        Question id (records the call in REGISTRY), points and whether the check is hidden.
    **options
        ``rtol``, ``atol`` (tolerances), ``diagnose`` (default True), ``confirm``/``timeout``
        (symbolic confirmation of borderline numbers, see :func:`course_lib.check.compare`).

    Returns
    -------
    CheckResult

    Examples
    --------
    The classic relative-angle mistake on the double pendulum: link 2's inertia multiplied by
    theta2_dot alone.

    >>> import sympy as sp, course_lib as cl
    >>> model = cl.double_pendulum()
    >>> m1, m2, L1, a1, a2, I1, I2, th2 = sp.symbols("m1 m2 L1 a1 a2 I1 I2 theta2")
    >>> c = sp.cos(th2)
    >>> M11 = I1 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*c)
    >>> M12 = m2*(a2**2 + L1*a2*c)
    >>> result = mass_matrix(sp.Matrix([[M11, M12], [M12, I2 + m2*a2**2]]), model)
    >>> result.status, result.wrong_entries
    ('fail', [(0, 0), (0, 1), (1, 0)])
    >>> print(result.diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Your mass matrix matches the model in which the rotational inertia I2 of link 2 multiplies
    theta2_dot**2 alone (it appears only in M[1, 1]). The angular velocity of link 2 is
    theta1_dot + theta2_dot (theta2 is measured relative to the link before it), so its
    rotational energy is I2*(theta1_dot + theta2_dot)**2/2 and I2 appears in M[0, 0], M[0, 1]
    and M[1, 1].
    """
    return _check("mass_matrix", answer, model, question, points, hidden, options)


def forcing(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check a forcing vector (the right-hand side of ``M q'' = forcing``), n entries.

    ``forcing = B r + Q - C(q, q') q' - G(q)``: inputs and friction included, ``M q''`` not.
    Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I, th = sp.symbols("m a g I theta")
    >>> forcing([-m*g*a*sp.sin(th)], cl.single_pendulum()).status
    'pass'
    >>> print(forcing([m*g*a*sp.sin(th)], cl.single_pendulum()).diagnosis)
    ... # doctest: +ELLIPSIS
    Your forcing vector matches the model in which gravity acts the wrong way ...
    """
    return _check("forcing", answer, model, question, points, hidden, options)


def kinetic_energy(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check a kinetic energy ``T(q, q')`` (a single expression). Options as for
    :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, I, thd = sp.symbols("m a I theta_dot")
    >>> kinetic_energy(m*a**2*thd**2/2, cl.single_pendulum()).diagnosis
    ... # doctest: +ELLIPSIS
    'Your kinetic energy matches the model in which the link has no rotational inertia ...'
    """
    return _check("kinetic_energy", answer, model, question, points, hidden, options)


def potential_energy(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check a potential energy ``V(q)`` (a single expression).

    A potential energy that differs from the model's by a constant (another zero level of height)
    is the same physics and passes, with a note, unless ``constant=False``. Other options as for
    :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, th = sp.symbols("m a g theta")
    >>> r = potential_energy(m*g*a*(1 - sp.cos(th)), cl.single_pendulum())
    >>> print(r)  # doctest: +NORMALIZE_WHITESPACE
    ✓ potential energy: correct, up to a constant: it differs from the model's by a*g*m, i.e.
    another zero level of height, which changes nothing in the equations of motion.
    """
    return _check("potential_energy", answer, model, question, points, hidden, options)


def equations(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check the full set of equations of motion.

    Accepted: a list/Matrix of expressions (each ``= 0``), equations ``Eq(lhs, rhs)`` (also one
    matrix equation), an EOM, a pair ``(M, forcing)``, or the accelerations solved as a dict
    ``{theta1_ddot: ...}``. Any row order, sign, scaling or combination that is still the same set
    of equations passes: the check compares the accelerations the equations imply, and says which
    convention was used. Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I, th, thdd = sp.symbols("m a g I theta theta_ddot")
    >>> r = equations([sp.Eq(-m*g*a*sp.sin(th), (I + m*a**2)*thdd)], cl.single_pendulum())
    >>> print(r)  # doctest: +NORMALIZE_WHITESPACE
    ✓ equations of motion: correct: everything on the other side of the equals sign
    (forcing - M q'' = 0, as in tau - ... = M q''), the same set of equations.
    """
    return _check("equations", answer, model, question, points, hidden, options)


def linearization(answer, model, *, question=None, points=1, hidden=False, **options):
    """Check a linearization ``x' = A x + B r`` about an equilibrium, state ``x = [q, q']``.

    Parameters
    ----------
    answer : (A, B), {"A": A, "B": B}, an object with ``.A``, ``.B``, or A alone (no inputs)
        A is 2n x 2n, B is 2n x (number of inputs); symbolic in the parameters, or numbers
        (then compared at the model's default parameter values, relative tolerance
        ``numeric_rtol``).
    model : Model
    **options
        ``equilibrium``: coordinates of the equilibrium, a dict by name or a sequence (default
        all zero); ``inputs0``: the inputs there (default zero); ``numeric_rtol`` (1e-6);
        the others as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I = sp.symbols("m a g I")
    >>> k = m*g*a/(I + m*a**2)
    >>> linearization(sp.Matrix([[0, 1], [-k, 0]]), cl.single_pendulum()).status
    'pass'
    >>> r = linearization(sp.Matrix([[0, 1], [k, 0]]), cl.single_pendulum())
    >>> print(r.diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Your linearization matches the model in which the linearization is about theta = pi instead
    of theta = 0. Linearize about the equilibrium the question asks for: the gravity terms change
    sign between the hanging and the upright position. (From the linearization alone this cannot
    be told apart from the model in which gravity acts the wrong way (the gravity terms have the
    opposite sign).)
    """
    return _check("linearization", answer, model, question, points, hidden, options)


# --- the quantity checks: M, forcing, T, V ---------------------------------------------------
def _listing(ref) -> str:
    params = ", ".join(ref.parameters)
    text = f"Its symbols are {params}; coordinates {', '.join(ref.q)}"
    text += f" with rates {', '.join(ref.rates)} and accelerations {', '.join(ref.accelerations)}"
    if ref.inputs:
        text += f"; inputs {', '.join(ref.inputs)}"
    return text + "."


def check_names(prog, ref, *, who="your answer"):
    """AnswerError for names the model does not have, with "did you mean"."""
    unknown = prog.names - ref.names
    if unknown:
        allowed = sorted(ref.names - {"t"})
        bases = {q.rstrip("0123456789") for q in ref.q}
        raise AnswerError("invalid", unknown_message(
            unknown, allowed, where="this model", listing=_listing(ref), rate_bases=bases))


def _forbidden(kind, ref):
    """Names a quantity cannot contain, with the reason."""
    rates, accs, inputs = set(ref.rates), set(ref.accelerations), set(ref.inputs)
    if kind == "mass_matrix":
        return rates | accs | inputs, "the mass matrix depends only on the coordinates and the " \
                                      "parameters"
    if kind == "forcing":
        return accs, "the forcing holds no accelerations: M q'' stays on the left of " \
                     "M q'' = forcing"
    if kind == "kinetic_energy":
        return accs | inputs, "the kinetic energy depends on the coordinates and their rates only"
    return rates | accs | inputs, "the potential energy depends on the configuration only"


def _shape(kind, table, ref):
    n = ref.n
    coords = f" (q = {', '.join(ref.q)})"
    if kind == "mass_matrix":
        return as_square(table, n, name="the mass matrix", coordinates=coords)
    if kind == "forcing":
        return as_vector(table, n, name="the forcing vector", coordinates=coords)
    return as_scalar(table, name=f"the {LABELS[kind]}")


def _from_eom(kind, answer):
    """An EOM object given where a part of it is asked for: take that part."""
    if hasattr(answer, "mass_matrix") and hasattr(answer, "forcing") and \
            hasattr(answer, "udot"):
        part = {"mass_matrix": "mass_matrix", "forcing": "forcing",
                "kinetic_energy": "kinetic_energy", "potential_energy": "potential_energy"}[kind]
        value = getattr(answer, part)
        if value is None:
            raise AnswerError("invalid", f"your EOM object has no {LABELS[kind]}.")
        return value
    return answer


def _quantity(kind, answer, ref, opts, meta):
    label = LABELS[kind]
    prefix = _PREFIX[kind]
    if kind == "kinetic_energy" and ref.progT is None or \
            kind == "potential_energy" and ref.progV is None:
        raise AnswerError("invalid", f"this model does not define its {label}; the question "
                                     "cannot be checked (tell your instructor).")
    table = _shape(kind, to_table(_from_eom(kind, answer), f"your {label}"), ref)
    prog = compile_answer(table, alias=ref.alias, who=f"your {label}")
    check_names(prog, ref)
    env = ref.env
    S, S_mag = prog.run(env)
    R, R_mag = ref.values(kind), ref.magnitudes(kind)
    details = {"method": "numeric", "samples": ref.samples, "rtol": opts["rtol"]}
    bad, why = _forbidden(kind, ref)
    used = sorted(prog.names & bad)
    if used:
        wrong = _entries_using(prog, env, used, S, S_mag)
        where = join(entry_label(prefix, k, table.shape) for k in wrong)
        return _result("fail", f"{why}; yours contains {join(used)}"
                               + (f" (in {where})" if table.shape != (1, 1) else "") + ".",
                       meta, wrong=[divmod(k, table.shape[1]) for k in wrong], details=details)
    if kind == "potential_energy" and opts["constant"]:
        return _potential(prog, table, ref, S, S_mag, R, R_mag, opts, meta, details)
    ok, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if not ok.all() and _confirmed(kind, ref, table, ok, ratio, opts):
        ok[:] = True
        details["method"] = "numeric+symbolic"
    if ok.all():
        return _result("pass", "correct.", meta, equivalent=True, details=details)
    return _wrong(kind, ref, prog, table, S, S_mag, R, R_mag, ok, opts, meta, details)


def _entries_using(prog, env, names, S, S_mag):
    """Entries whose values change when ``names`` are resampled."""
    other = dict(env)
    for name in names:
        other[name] = sample({name: "rate"}, seed=4242)[name] * 1.7
    S2 = prog.run(other)[0]
    moved = (np.abs(S2 - S) > 1e-10 + 1e-9 * S_mag).any(axis=-1)
    return [int(k) for k in np.flatnonzero(moved)]


def _confirmed(kind, ref, table, ok, ratio, opts):
    """Bounded symbolic confirmation of entries that are only just outside the tolerance."""
    if opts["confirm"] is False or not (ratio[~ok] <= 1e4).all():
        return False
    eom = ref.eom
    exprs = {"mass_matrix": list(eom.mass_matrix), "forcing": list(eom.forcing),
             "kinetic_energy": [eom.kinetic_energy], "potential_energy": [eom.potential_energy]}
    refs = exprs[kind]
    diffs = [plain_by_name(refs[k]) - plain_by_name(table.entries[k], ref.alias)
             for k in np.flatnonzero(~ok)]
    return bool(symbolically_zero(diffs, opts["timeout"]))


def _symbolic_offset(table, ref):
    """``V_answer - V_model`` simplified (a few tenths of a second at most), or None."""
    try:
        with time_limit(0.5):
            d = sp.expand(sp.expand_trig(plain_by_name(table.entries[0], ref.alias)
                                         - plain_by_name(ref.eom.potential_energy)))
            if {s.name for s in d.free_symbols} & set(ref.q):
                d = sp.simplify(d)
    except (BorderlineTimeout, RuntimeError):
        return None
    except Exception:  # noqa: BLE001 - wording only
        return None
    names = {s.name for s in d.free_symbols}
    return str(d) if not names & set(ref.q) else None


def _potential(prog, prog_table, ref, S, S_mag, R, R_mag, opts, meta, details):
    """V passes when it differs from the model's by a configuration-independent term."""
    env2 = _q_resampled(ref)
    S2, S2_mag = prog.run(env2)
    R2 = ref.values_at("potential_energy", env2)
    scale = np.maximum(np.maximum(S_mag, S2_mag), R_mag)
    ok_exact, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    shape_ok, _ = close(R - R2, scale, S - S2, scale, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if ok_exact.all():
        return _result("pass", "correct.", meta, equivalent=True, details=details)
    if shape_ok.all():
        constant = _symbolic_offset(prog_table, ref)
        details["constant"] = constant
        what = (f"it differs from the model's by {constant}" if constant else
                "it differs from the model's by a term that does not depend on the "
                "configuration")
        return _result("pass", f"correct, up to a constant: {what}, i.e. another zero level of "
                               "height, which changes nothing in the equations of motion.",
                       meta, equivalent=True, details=details)

    return _wrong("potential_energy", ref, prog, None, S - S2, scale, R - R2, scale, shape_ok,
                  opts, meta, details, env2=env2, S_full=(S, S_mag), R_full=(R, R_mag))


def _q_resampled(ref):
    if not hasattr(ref, "_q_env"):
        env = dict(ref.env)
        for q in ref.q:
            env[q] = sample({q: ref.roles[q]}, seed=ref.seed + 31337)[q]
        ref._q_env = env
    return ref._q_env


def mutation_candidates(ref, kind, *, env2=None, pairs=False):
    """(mutation, values) in priority order, lazily; for V (env2) values minus values at env2."""
    muts = [m for m in ref.catalogue() if kind in m.kinds]
    if pairs:
        muts = _pairs(ref, kind, muts)
    for m in muts:
        v = ref.values(kind, m)
        if v is not None and env2 is not None:
            key = (kind, "q-resampled", m.key)
            if key not in ref._values:
                try:
                    ref._values[key] = v - ref.values_at(kind, env2, m)
                except Exception:  # noqa: BLE001
                    ref._values[key] = None
            v = ref._values[key]
        yield m, v


def _pairs(ref, kind, muts):
    from ..models.mutations import combine
    cache = ref.__dict__.setdefault("_pairs", {})
    if kind not in cache:
        comb = [m for m in muts if m.combinable]
        out = []
        for a, b in itertools.combinations(comb, 2):
            c = combine(a, b)
            if c is not None and kind in c.kinds:
                out.append(c)
        cache[kind] = out
    return cache[kind]


def describe_full(kind, matches, details):
    """The diagnosis of a full match (naming the equally good alternatives too)."""
    matches = rank(kind, matches)
    first = matches[0]
    details["matched"] = first.key
    details["also_matches"] = [m.key for m in matches[1:]]
    text = describe_match(LABELS[kind], first)
    family = first.family.split("+")[0]
    others = [m.title for m in matches[1:] if m.family.split("+")[0] != family][:2]
    if others:
        text += (f" (From the {LABELS[kind]} alone this cannot be told apart from the model in "
                 f"which {join(others, 'or')}.)")
    return text


def describe_match(label, mutation, *, entries=None):
    """"Your mass matrix matches the model in which ..." (or "M[0, 0] matches ...")."""
    who = f"Your {label}" if entries is None else join(entries)
    verb = "match" if (entries is None and label.endswith("s")) or \
        (entries is not None and len(entries) > 1) else "matches"
    return f"{who} {verb} the model in which {mutation.title}. {mutation.explanation}"


def _wrong(kind, ref, prog, table, S, S_mag, R, R_mag, ok, opts, meta, details, *, env2=None,
           S_full=None, R_full=None):
    """The failing result: wrong entries, the matched mistake, or how the entries differ."""
    label = LABELS[kind]
    prefix = _PREFIX[kind]
    shape = table.shape if table is not None else (1, 1)
    wrong = np.flatnonzero(~ok)
    labels = [entry_label(prefix, k, shape, scalar_name=prefix) for k in wrong]
    if shape == (1, 1):
        message = f"your {label} is not the model's."
    else:
        message = f"{join(labels)} {'differs' if len(labels) == 1 else 'differ'} from the " \
                  f"model's {label}."
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _diagnose(kind, ref, prog, shape, S, S_mag, R, R_mag, ok, details, env2,
                              S_full, R_full)
    return _result("fail", message, meta, wrong=[divmod(int(k), shape[1]) for k in wrong],
                   diagnosis=diagnosis, details=details)


def _diagnose(kind, ref, prog, shape, S, S_mag, R, R_mag, ok, details, env2, S_full, R_full):
    label, prefix = LABELS[kind], _PREFIX[kind]
    wrong = ~ok
    full, partial = find_matches(S, S_mag, R, R_mag, mutation_candidates(ref, kind, env2=env2),
                                 wrong=wrong)
    if not full:
        full, _ = find_matches(S, S_mag, R, R_mag,
                               mutation_candidates(ref, kind, env2=env2, pairs=True), wrong=wrong)
    if full:
        return describe_full(kind, full, details)
    texts = []
    explained = np.zeros_like(wrong)
    for mutation, entries in partial[:1]:
        names = [entry_label(prefix, k, shape, scalar_name=prefix) for k in np.flatnonzero(entries)]
        texts.append(describe_match(label, mutation, entries=names))
        explained |= entries
        details["partial_match"] = {"mutation": mutation.key, "entries": names}
    rest = np.flatnonzero(wrong & ~explained)
    numbers = _numbers_for_parameters(kind, ref, prog, S, S_mag)
    if numbers:
        texts.append(numbers)
    if kind == "mass_matrix" and ref.n > 1:
        asym = _asymmetry(S, S_mag, ref)
        if asym:
            texts.append(asym)
    if len(rest):
        S0, S0_mag = S_full if S_full is not None else (S, S_mag)
        R0, R0_mag = R_full if R_full is not None else (R, R_mag)
        notes = entry_notes(S0, S0_mag, R0, R0_mag)
        names = sorted((ref.names - set(ref.alias)) & (prog.names | _reference_names(kind, ref)))
        where = involved_names(ref.perturbed(names), lambda e: prog.run(e)[0],
                               lambda e: ref.values_at(kind, e), S0, R0,
                               np.maximum(S0_mag, R0_mag))
        details["differences"] = {}
        groups = {}
        for k in rest:
            lab = entry_label(prefix, k, shape, scalar_name=prefix)
            details["differences"][lab] = where[k]
            if notes[k]:
                groups.setdefault(notes[k], []).append(lab)
            elif where[k]:
                texts.append(f"{lab} differs by terms that involve {join(where[k])}.")
        for note, labs in groups.items():
            if len(labs) == 1:
                texts.append(f"{labs[0]} {note}.")
            elif len(labs) == shape[0] * shape[1]:
                texts.append(f"Every entry of your {label} {note}.")
            else:
                texts.append(f"Each of {join(labs)} {note}.")
    return " ".join(texts) if texts else None


def _reference_names(kind, ref):
    prog = {"mass_matrix": ref.progM, "forcing": ref.progF, "kinetic_energy": ref.progT,
            "potential_energy": ref.progV}[kind]
    return set(prog.names) if prog is not None else set()


def _numbers_for_parameters(kind, ref, prog, S, S_mag):
    missing = sorted((_reference_names(kind, ref) & set(ref.parameters)) - prog.names)
    if not missing:
        return None
    env = dict(ref.env)
    for p in missing:
        env[p] = np.full(ref.samples, ref.defaults[p])
    try:
        R = ref.values_at(kind, env)
    except Exception:  # noqa: BLE001
        return None
    good, _ = close(R, np.abs(R), S, S_mag, rtol=1e-6, atol=1e-9)
    if good.all():
        return (f"Your answer uses numbers where the model has the parameters {join(missing)} "
                "(it matches the model at their default values); write the symbols, so that the "
                "answer holds for any parameter values.")
    return None


def _asymmetry(S, S_mag, ref):
    n = ref.n
    for i in range(n):
        for j in range(i + 1, n):
            a, b = S[i * n + j], S[j * n + i]
            ok, _ = close(a[None], S_mag[i * n + j][None], b[None], S_mag[j * n + i][None])
            if not ok[0]:
                k = int(np.argmax(np.abs(a - b)))
                point = ", ".join(f"{q} = {ref.env[q][k]:.2f}" for q in ref.q)
                return (f"Your mass matrix is not symmetric: M[{i}, {j}] != M[{j}, {i}] (e.g. at "
                        f"{point}); a mass matrix always is (M = the Hessian of T in the rates).")
    return None

