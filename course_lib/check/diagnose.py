"""Say what is wrong with an answer: which mistake it matches, or how its entries differ.

Two sources of explanation, tried in order:

1. **The physics** (:func:`find_matches`): the answer's values at the sample points are compared
   with those of every mutated model of :func:`course_lib.models.mutations.catalogue` (then with
   pairs of mistakes). A full match names the mistake ("your mass matrix matches the model in
   which link 2 has no rotational inertia ..."); a match of some wrong entries only is reported
   for those entries.
2. **The numbers** (:func:`entry_notes`, :func:`involved_names`): for entries no mistake
   explains, whether the entry is off by a constant factor (wrong sign, twice, half), should be
   zero or is missing, and which symbols the difference between answer and reference involves
   (found by resampling one symbol at a time: a symbol the difference does not depend on leaves it
   unchanged).

Everything here works on arrays of values; nothing is symbolic, so a diagnosis costs about as
much as the check itself.

**The margin rule.** A cause is named only when the answer matches it clearly better than every
other candidate (the other mistakes and, for a number, the model's own value). Each candidate
``i`` has a normalised error ``e_i``: the largest ``|answer - candidate| / tolerance`` over the
entries and sample points (``tolerance = atol + rtol * scale``; ``e_i <= 1`` is a match).
Candidates whose values coincide with the best one's are indistinguishable by this quantity:
they are named together ("cannot be told apart"). The best candidate ``c`` is named when
``e_c <= 1`` and every other candidate has ``e_i >= max(MARGIN * e_c, SEPARATION)``: at least
:data:`MARGIN` times further from the answer and, for a number judged with the check's own
tolerance, at least :data:`SEPARATION` tolerances away (for symbolic answers, matched at
:data:`MATCH_RTOL`, one tolerance: ``e_i > 1``). Otherwise no cause is named and the
message says only how the answer differs (:func:`number_match`, :func:`find_matches`).

A candidate that would change a quantity whose own check passed in this notebook is not a
candidate at all (:func:`course_lib.check.registry.passed_quantities`): the student's right V
is not blamed for a sign in their equations.
"""
from __future__ import annotations

import contextvars
from contextlib import contextmanager

import numpy as np

__all__ = ["entry_label", "join", "factor_text", "find_matches", "rank", "entry_notes", "involved_names",
           "mutation_candidates", "transform_candidates", "describe_full", "describe_match",
           "MATCH_RTOL", "PRIORITY", "MARGIN", "SEPARATION", "number_match", "clear_margin",
           "vouched", "admissible"]

#: Relative tolerance for matching an answer with a mutated model.
MATCH_RTOL = 1e-7
#: How many times further from the answer than the named candidate every other one must be.
MARGIN = 10.0
#: For numbers: how many check tolerances every other candidate must be from the answer.
SEPARATION = 2.0
#: Values of two candidates that agree to this relative precision are the same value.
_TIE_RTOL = 1e-9


def number_match(value, candidates, *, rtol, atol=0.0, expected=None):
    """Which candidate value a number matches with the margin of the module docstring.

    Parameters
    ----------
    value : float
        The answer.
    candidates : sequence of float or None
        The values of the candidate mistakes, in priority order (None: not computable).
    rtol, atol : float
        The check's tolerance.
    expected : float, optional
        The model's own value (a candidate too: an answer near it names no mistake).

    Returns
    -------
    named : int or None
        Index of the candidate to name (the first of those with the same value).
    close : list of int
        The candidates within the margin (the named one and its equals, or the ambiguous ones).

    Examples
    --------
    >>> number_match(1.0, [1.0, 1.5], rtol=1e-3)
    (0, [0])
    >>> number_match(1.0, [1.0, 1.0006], rtol=1e-3)   # 0.06 % apart: a coincidence
    (None, [0, 1])
    >>> number_match(1.0, [1.04], rtol=0.05, expected=1.136)   # 9 % apart, 5 % tolerance
    (None, [0])
    """
    vals = np.array([np.nan if c is None else float(c) for c in candidates], dtype=float)
    if not vals.size or not np.isfinite(vals).any():
        return None, []
    with np.errstate(all="ignore"):
        err = np.abs(value - vals) / (rtol * np.abs(vals) + atol + 1e-300)
    err = np.where(np.isfinite(err), err, np.inf)
    best = int(np.argmin(err))
    if not err[best] <= 1.0:
        return None, []
    same = np.abs(vals - vals[best]) <= _TIE_RTOL * np.abs(vals[best]) + 1e-15
    need = max(MARGIN * err[best], SEPARATION)
    others = [float(e) for e, s in zip(err, same, strict=True) if not s]
    if expected is not None:
        others.append(abs(value - expected) / (rtol * abs(expected) + atol + 1e-300))
    ties = [int(i) for i in np.flatnonzero(same)]
    if all(e >= need for e in others):
        return ties[0], ties
    return None, sorted(set(ties) | {int(i) for i in np.flatnonzero(err < need)})


def join(items, word="and") -> str:
    items = [str(i) for i in items]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def entry_label(prefix, index, shape, *, scalar_name=None) -> str:
    """``M[0, 1]`` for a matrix, ``forcing[1]`` for a vector, the bare name for a scalar."""
    rows, cols = shape
    i, j = divmod(index, cols)
    if rows * cols == 1:
        return scalar_name or prefix
    if cols == 1:
        return f"{prefix}[{i}]"
    return f"{prefix}[{i}, {j}]"


def _close(a, a_scale, b, b_scale, rtol, atol=1e-10):
    diff = np.abs(a - b)
    tol = atol + rtol * np.maximum(a_scale, b_scale)
    good = (diff <= tol) | (~np.isfinite(a) & ~np.isfinite(b))
    return good.all(axis=-1)


def _ratio(a, a_scale, b, b_scale, rtol, atol=1e-10) -> float:
    """The largest ``|a - b| / tolerance`` over every entry and point (both undefined: 0)."""
    with np.errstate(all="ignore"):
        diff = np.abs(a - b)
        tol = atol + rtol * np.maximum(a_scale, b_scale)
        r = np.where(~np.isfinite(a) & ~np.isfinite(b), 0.0, diff / tol)
    r = np.where(np.isnan(r), np.inf, r)
    return float(r.max()) if r.size else 0.0


def clear_margin(matched, others, *, separation=1.0) -> bool:
    """The margin rule on normalised errors: ``matched`` (those of the candidates named
    together, each <= 1) against ``others`` (every other candidate's)."""
    if not matched:
        return False
    need = max(MARGIN * max(matched), separation)
    return all(r >= need for r in others)


def find_matches(student, s_scale, reference, r_scale, candidates, *, rtol=MATCH_RTOL,
                 wrong=None, up_to_constant=None, report=None):
    """Mutations whose values agree with the answer.

    Parameters
    ----------
    student, s_scale : ndarray (E, N)
        The answer's values and the magnitudes of its terms.
    reference, r_scale : ndarray (E, N)
        The model's values and magnitudes.
    candidates : iterable of (Mutation, ndarray (E, N) or None)
        Evaluated lazily, in priority order.
    wrong : ndarray of bool (E,), optional
        Entries where the answer differs from the reference (for partial matches).
    up_to_constant : callable, optional
        ``f(values) -> values`` removing what a check accepts anyway (a constant offset of V).
    report : dict, optional
        Gets ``"ambiguous"``: the keys of the matches and of the candidates inside the margin,
        when the margin rule (module docstring) names none.

    Returns
    -------
    full : list of Mutation
        The mutations agreeing in every entry, in priority order (several when the quantity
        cannot tell them apart, e.g. a forcing without its Coriolis terms); empty when another
        candidate lies inside the margin.
    partial : list of (Mutation, ndarray of bool (E,))
        Mutations agreeing with some wrong entries (only when no full match), best first.
    """
    partial, full = [], []
    full_r, other_r = [], []
    wrong = np.ones(student.shape[0], bool) if wrong is None else wrong
    s = student if up_to_constant is None else up_to_constant(student)
    for mutation, values in candidates:
        if values is None or values.shape != student.shape:
            continue
        v = values if up_to_constant is None else up_to_constant(values)
        scale = np.maximum(r_scale, np.abs(values))
        ok = _close(s, s_scale, v, scale, rtol)
        if ok.all():
            full.append(mutation)
            full_r.append(_ratio(s, s_scale, v, scale, rtol))
            continue
        other_r.append((_ratio(s, s_scale, v, scale, rtol), mutation.key))
        if full:
            continue
        changes = ~_close(v, scale, reference if up_to_constant is None else
                          up_to_constant(reference), r_scale, rtol)
        explained = ok & wrong & changes
        # a mistake that would also have changed entries the student got right is not theirs:
        # naming it would blame a link (a term) the answer has right
        if explained.any() and not (changes & ~wrong).any():
            partial.append((mutation, explained))
    if full:
        if clear_margin(full_r, [r for r, _ in other_r]):
            return full, []
        if report is not None:
            need = max(MARGIN * max(full_r), 1.0)
            report["ambiguous"] = [m.key for m in full] + [k for r, k in other_r if r < need]
        return [], []
    partial.sort(key=lambda item: -int(item[1].sum()))
    return [], partial


#: For each checked quantity, the families of mistakes to name first when several match.
PRIORITY = {
    "forcing": ("gravity", "lagrange", "sign", "coriolis", "small_angle", "inputs", "friction",
                "trig"),
    "equations": ("gravity", "lagrange", "sign", "coriolis", "small_angle", "inputs",
                  "friction"),
    "potential_energy": ("gravity", "trig", "small_angle"),
    "linearization": ("equilibrium", "linear"),
}


def rank(kind, mutations):
    """``mutations`` ordered for naming: the kind's preferred families first, stable."""
    order = PRIORITY.get(kind, ())

    def key(item):
        index, m = item
        fam = m.family.split("+")[0]
        return (order.index(fam) if fam in order else len(order), "+" in m.family, index)
    return [m for _, m in sorted(enumerate(mutations), key=key)]


def entry_notes(student, s_scale, reference, r_scale, *, rtol=1e-7) -> list:
    """For each entry, a short note on how it differs (or None): sign, factor, zero."""
    notes = []
    for s, ss, r, rs in zip(student, s_scale, reference, r_scale, strict=False):
        tol = 1e-10 + rtol * np.maximum(ss, rs)
        r_zero = bool((np.abs(r) <= tol).all())
        s_zero = bool((np.abs(s) <= tol).all())
        if r_zero and not s_zero:
            notes.append("should be zero")
            continue
        if s_zero and not r_zero:
            notes.append("is zero but should not be")
            continue
        use = np.abs(r) > 100 * tol
        if use.sum() >= 2:
            ratios = s[use] / r[use]
            c = np.median(np.real(ratios))
            if np.allclose(ratios, c, rtol=1e-6, atol=1e-9) and abs(c - 1) > 1e-6:
                if abs(c + 1) < 1e-6:
                    notes.append("has the wrong sign")
                elif abs(c - 2) < 1e-6:
                    notes.append("is twice the expected value")
                elif abs(c - 0.5) < 1e-6:
                    notes.append("is half the expected value")
                elif abs(c - 1) < 1e-2:  # "1 times" would hide a small error
                    notes.append(f"is {abs(c - 1) * 100:.2g} % too {'large' if c > 1 else 'small'} "
                                 f"({c:.6g} times the expected value)")
                else:
                    notes.append(factor_text(c))
                continue
        notes.append(None)
    return notes


def factor_text(c) -> str:
    """How an entry that is ``c`` times the expected value is off, in words.

    Near 1 the factor says little ("1 times the expected value" for 1.0001), so the relative
    error is given instead.

    Examples
    --------
    >>> factor_text(1.0001), factor_text(0.97), factor_text(0.25), factor_text(-3)
    ('is 0.01 % too large', 'is 3 % too small', 'is 0.25 times the expected value', 'is -3 times the expected value')
    """
    c = float(c)
    if 0.5 < c < 2:
        pct = abs(c - 1) * 100
        amount = f"{pct:.2g}" if pct >= 1e-3 else f"{pct:.1e}"
        return f"is {amount} % too {'large' if c > 1 else 'small'}"
    return f"is {c:.4g} times the expected value"


def involved_names(names, student_at, reference_at, base_student, base_reference, scale, *,
                   rtol=1e-7) -> list:
    """For each entry, the names the difference ``student - reference`` depends on.

    ``student_at(env)``/``reference_at(env)`` evaluate at a stacked environment; the caller
    passes a list of ``(name, env)`` with one name resampled in each.
    """
    if not names:
        return [[] for _ in range(base_student.shape[0])]
    labels = [name for name, _ in names]
    from .evaluate import stack
    env = stack([e for _, e in names])
    s = np.split(student_at(env), len(names), axis=-1)
    r = np.split(reference_at(env), len(names), axis=-1)
    d0 = base_student - base_reference
    out = [[] for _ in range(base_student.shape[0])]
    for label, si, ri in zip(labels, s, r, strict=False):
        moved = np.abs((si - ri) - d0) > 1e-10 + rtol * scale
        moved = moved.any(axis=-1)
        for k in np.flatnonzero(moved):
            out[k].append(label)
    return out


# --- what the notebook already vouches for ------------------------------------------------------
_VOUCHED = contextvars.ContextVar("course_lib_vouched", default=())


@contextmanager
def vouched(kinds):
    """Within the block, mutations that change one of the quantities ``kinds`` (whose checks
    passed in this notebook, for this model) are no candidates (:func:`admissible`)."""
    token = _VOUCHED.set(tuple(kinds))
    try:
        yield
    finally:
        _VOUCHED.reset(token)


def admissible(ref, mutations):
    """``mutations`` without those that change a quantity the notebook vouches for."""
    kinds = _VOUCHED.get()
    mutations = list(mutations)
    if not kinds:
        return mutations
    return [m for m in mutations if not any(
        k in m.kinds and ref.memo(("changes vouched", k, m.key), lambda k=k, m=m: _changes(ref, k, m))
        for k in kinds)]


def _changes(ref, kind, mutation) -> bool:
    """Whether ``mutation`` changes the values of ``kind`` (V up to a constant)."""
    try:
        with np.errstate(all="ignore"):
            if kind == "potential_energy":
                a, b = ref.offset_values(kind, mutation), ref.offset_values(kind)
            else:
                a, b = ref.values(kind, mutation), ref.values(kind)
            scale = np.abs(ref.magnitudes(kind))
    except Exception:  # noqa: BLE001 - a quantity the model does not have: vouches for nothing
        return False
    if a is None or b is None or a.shape != b.shape or not np.isfinite(a).all():
        return False
    scale = np.maximum(np.broadcast_to(scale, b.shape), np.abs(a))
    return not _close(a, scale, b, scale, 1e-9).all()


# --- the mutations of a reference, and how a match is told ------------------------------------
def mutation_candidates(ref, kind, *, offset=False, pairs=False, compute=None):
    """(mutation, values) in priority order, lazily.

    ``offset``: values minus their values at resampled coordinates (a constant of V cancels);
    ``pairs``: the pairs of combinable mistakes instead of the single ones; ``compute``:
    ``f(ref, mutation) -> values`` for a quantity that is not one of the reference's own.
    Mutations that change a quantity vouched for (:func:`vouched`) are left out.
    """
    muts = admissible(ref, [m for m in ref.catalogue() if kind in m.kinds])
    if pairs:
        muts = ref.pairs(kind, muts)
    if compute is None and not offset:  # once per kind: later checks find the values cached
        ref.memo(("prefetched", kind, pairs), lambda: ref.prefetch(kind, muts) or True)
    for m in muts:
        if compute is not None:
            yield m, compute(ref, m)
        elif offset:
            yield m, ref.offset_values(kind, m)
        else:
            yield m, ref.values(kind, m)


def describe_full(label, kind, matches, details):
    """The diagnosis of a full match (naming the equally good alternatives too)."""
    matches = rank(kind, matches)
    first = matches[0]
    details["matched"] = first.key
    details["also_matches"] = [m.key for m in matches[1:]]
    text = describe_match(label, first)
    family = first.family.split("+")[0]
    # two mistakes told in the same words (a family and its all-links form) are named once
    others = list(dict.fromkeys(m.title for m in matches[1:]
                                if m.family.split("+")[0] != family))[:2]
    if others:
        text += (f" (From the {label} alone this cannot be told apart from the model in "
                 f"which {join(others, 'or')}.)")
    return text


def describe_match(label, mutation, *, entries=None):
    """"Your mass matrix matches the model in which ..." (or "M[0, 0] matches ...")."""
    who = f"Your {label}" if entries is None else join(entries)
    plural = label.endswith("s") or label.startswith("equations")  # "equations of motion"
    verb = "match" if (entries is None and plural) or \
        (entries is not None and len(entries) > 1) else "matches"
    return f"{who} {verb} the model in which {mutation.title}. {mutation.explanation}"


# --- the other angle convention and the transform between them ---------------------------------
_TRANSFORMS = (
    ("none", "the mass matrix of the other angle convention is used without the transform",
     "{other} M has to be carried over: with {rel_to_abs}, the kinetic energy "
     "q_dot^T M q_dot / 2 is the same, so M = S^T M_other S (S is the matrix of that linear "
     "map)."),
    ("inverse", "the transform uses S^-1 where S belongs (S^-T M_other S^-1)",
     "With {rel_to_abs}, the rates of the other convention are S times yours, so the kinetic "
     "energy gives M = S^T M_other S; S^-1 maps the other way."),
    ("order", "the transform is written S M_other S^T instead of S^T M_other S",
     "With {rel_to_abs}, q_dot_other = S q_dot and T = q_dot_other^T M_other q_dot_other / 2 "
     "= q_dot^T (S^T M_other S) q_dot / 2: the transpose goes on the left."),
)


def _angle_map(n, to_absolute):
    """S with q_other = S q: cumulative sums (relative -> absolute) or differences."""
    S = np.tril(np.ones((n, n)))
    return S if to_absolute else np.linalg.inv(S)


def transform_candidates(ref, kind):
    """(mutation, values) of the mistakes of moving a mass matrix between relative and
    absolute angles: the other convention's M untransformed, S^-1 for S, S M S^T.

    Only for a chain model that has both conventions (``model.variant(angles=...)``); the
    values are the other model's M at the same configuration, transformed numerically.
    """
    model = getattr(ref, "model", None)
    options = dict(getattr(model, "options", {}) or {})
    if kind != "mass_matrix" or options.get("angles") not in ("relative", "absolute") \
            or ref.n < 2:
        return
    # built once per reference: the other model, its M at the sample points, the products
    yield from ref.memo("transform candidates", lambda: list(_transform_candidates(ref, options)))


def _transform_candidates(ref, options):
    from ..models.mutations import Mutation
    from .reference import reference
    model = ref.model
    to_absolute = options["angles"] == "relative"
    try:
        other = reference(model.variant(angles="absolute" if to_absolute else "relative"))
    except Exception:  # noqa: BLE001 - a family without the other convention
        return
    n, env = ref.n, dict(ref.env)
    S = _angle_map(n, to_absolute)
    q = np.array([env[name] for name in ref.q])
    moved = S @ q
    for i, name in enumerate(ref.q):
        env[name] = moved[i]
    try:
        Mo = other.values_at("mass_matrix", env).reshape(n, n, -1)
    except Exception:  # noqa: BLE001
        return
    Si = np.linalg.inv(S)
    products = {"none": Mo, "inverse": np.einsum("ki,kln,lj->ijn", Si, Mo, Si),
                "order": np.einsum("ik,kln,jl->ijn", S, Mo, S)}
    mine, theirs = ("relative", "absolute") if to_absolute else ("absolute", "relative")
    rel_to_abs = ("the absolute angles the cumulative sums of the relative ones "
                  "(phi_i = theta_1 + ... + theta_i)" if to_absolute else
                  "the relative angles the differences of the absolute ones "
                  "(theta_i = phi_i - phi_(i-1))")
    for key, title, why in _TRANSFORMS:
        yield (Mutation(f"transform:{key}", title.replace("other angle convention",
                                                          f"{theirs} angles"),
                        why.format(other=f"The {theirs}-angle", rel_to_abs=rel_to_abs)
                        + f" This question's angles are {mine}.", "transform",
                        kinds=frozenset({"mass_matrix"})),
               products[key].reshape(n * n, -1))
