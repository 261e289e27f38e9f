"""The judges and reference functions of the kinds beyond M, forcing, T and V.

* **constraint Jacobian** ``d phi / dq`` of the holonomic constraints: the reference is the
  complex-step derivative of the compiled constraints (exact to rounding, no symbolic
  differentiation), so any model with ``phi(q) = 0`` has it, even one whose equations of motion
  cannot be formed; the entries are then judged like a mass matrix (:mod:`.questions`).
* **Coriolis matrix** ``C(q, q')``: C is not unique, only ``C q'`` is, so the answer is judged by
  the product ``C q'`` against the model's velocity terms (the even part of the forcing in the
  rates, :mod:`.reference`), and then compared with the Christoffel choice, computed from
  complex-step derivatives of M.
* **outputs** (``model.outputs[name]``, e.g. the pivot force ``R_x``): evaluated on the model's
  motion, the accelerations being those the EOM give at each sample state, so an answer that
  keeps ``q''`` and one that eliminated it through the EOM are both right; mistakes are the
  mutations of the model, with the student's ``q''`` or with the mutated model's.
* **quantities**: one number from an analysis (a period, a peak force), against the named
  reference functions of :mod:`.analysis`, with a relative tolerance.

The judges take ``(kind, answer, ref, options, meta)`` like every judge of the table
(:mod:`.kinds`) and return a :class:`~course_lib.check.CheckResult`.
"""
from __future__ import annotations

import numbers

import numpy as np
import sympy as sp

from .analysis import alternatives, quantity_value, resolve
from .compare import close, compile_answer
from .diagnose import (admissible, describe_full, describe_match, entry_notes, find_matches, join,
                       mutation_candidates, number_match)
from .evaluate import split, stack
from .normalize import AnswerError, as_square, check_names, to_table
from .questions import forbidden_names, judge_entries, read_answer
from .result import make_result

__all__ = ["constraint_jacobian_values", "constraint_jacobian_at", "christoffel",
           "judge_constraint_jacobian", "judge_coriolis", "judge_output", "judge_quantity"]

_H = 1e-20  # complex step


# --- constraint Jacobian ------------------------------------------------------------------------
def constraint_jacobian_at(ref, opts, env):
    """``d phi / dq`` at ``env`` by complex steps: values (constraints * n, N), row-major."""
    base = {k: np.asarray(v, dtype=complex) for k, v in env.items()}
    blocks = [{**base, q: base[q] + 1j * _H} for q in ref.q]
    parts = split(ref.constraint_values(stack(blocks)), len(blocks))
    J = np.stack([np.imag(p) / _H for p in parts], axis=1)  # (m, n, N)
    return J.reshape(J.shape[0] * J.shape[1], -1)


def constraint_jacobian_values(ref, opts, mutation=None):
    """The constraint Jacobian at the sample points (no mutation has one of its own)."""
    if mutation is not None:
        return None
    return ref.memo("constraint jacobian", lambda: constraint_jacobian_at(ref, opts, ref.env))


def judge_constraint_jacobian(kind, answer, ref, opts, meta):
    """The judge of ``constraint_jacobian``: entry by entry, and the same constraints written
    otherwise (rows in another order, a row times a constant, e.g. phi written the other way
    round) are right too: they define the same loop closure."""
    result = judge_entries(kind, answer, ref, opts, meta)
    if result.status != "fail" or result.details.get("transposed"):
        return result
    table = read_answer(kind, answer, ref)
    prog = compile_answer(table, alias=ref.alias, who=f"your {kind.label}")
    S, S_mag = prog.run(ref.env)
    R = kind.reference(ref, opts)
    m, n = table.shape
    S, S_mag, R = (x.reshape(m, n, -1) for x in (S, S_mag, R))
    found = []
    for i in range(m):
        match = next(((j, c) for j in range(m) if j not in [f[0] for f in found]
                      for c in [_row_factor(S[i], R[j])] if c is not None and
                      close(c * R[j], np.abs(c * R[j]), S[i], S_mag[i], rtol=opts["rtol"],
                            atol=opts["atol"])[0].all()), None)
        if match is None:
            return result
        found.append(match)
    texts = []
    if [j for j, _ in found] != list(range(m)):
        texts.append("your constraints are in another order (" + ", ".join(
            f"your row {i} is the model's row {j}" for i, (j, _) in enumerate(found)) + ")")
    scaled = [f"row {i} is multiplied by {c:.4g}" for i, (_, c) in enumerate(found)
              if abs(c - 1) > 1e-9]
    if scaled:
        texts.append(join(scaled) + " (phi written " + ("the other way round"
                                                         if all(abs(c + 1) < 1e-9 for _, c in
                                                                found if abs(c - 1) > 1e-9)
                                                         else "scaled") + ")")
    details = dict(result.details, convention="; ".join(texts))
    return make_result("pass", f"correct: the same constraints, {'; '.join(texts)}.", meta,
                       equivalent=True, details=details)


def _row_factor(s, r):
    """The constant c with s = c r (entries (n, N)), or None."""
    use = np.abs(r) > 1e-8 * max(np.abs(r).max(), 1e-300)
    if not use.any():
        return None
    ratios = s[use] / r[use]
    c = float(np.median(np.real(ratios)))
    return c if abs(c) > 1e-12 and np.allclose(ratios, c, rtol=1e-8) else None


# --- Coriolis matrix ------------------------------------------------------------------------------
def christoffel(ref, env):
    """The Christoffel choice of ``C(q, q')`` at ``env``: values (n * n, N), row-major.

    ``C_ij = sum_k c_ijk q'_k``, ``c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2``, the
    derivatives of M by complex steps.
    """
    n = ref.n
    dM, rates = _mass_derivatives(ref, env)
    c = 0.5 * (dM + np.einsum("ikjn->ijkn", dM) - np.einsum("jkin->ijkn", dM))
    return np.einsum("ijkn,kn->ijn", c, rates).reshape(n * n, -1)


def _mass_derivatives(ref, env):
    """``dM_ij/dq_k`` (n, n, n, N) by complex steps, and the rates (n, N), at ``env``."""
    n = ref.n
    base = {k: np.asarray(v, dtype=complex) for k, v in env.items()}
    blocks = [{**base, q: base[q] + 1j * _H} for q in ref.q]
    parts = split(ref.progM.run(stack(blocks), magnitudes=False)[0], len(blocks))
    dM = np.stack([np.imag(p).reshape(n, n, -1) / _H for p in parts], axis=2)  # dM_ij/dq_k
    return dM, np.array([np.real(base[r]) for r in ref.rates])


_C_RULE = ("C_ij = sum_k c_ijk q'_k with the Christoffel symbols c_ijk = (dM_ij/dq_k + "
           "dM_ik/dq_j - dM_jk/dq_i) / 2")
#: The mistakes of forming C itself: (key, title, explanation, C from (Christoffel C, M')).
_C_FORMS = (
    ("transposed", "C is the transpose of the Christoffel choice (C_ji where C_ij belongs)",
     f"Row i of C belongs to the equation of q_i and column j multiplies q'_j: {_C_RULE}.",
     lambda C, Md: np.swapaxes(C, 0, 1)),
    ("zero", "C is zero (no Christoffel symbols)",
     "M depends on the configuration, so Lagrange's equations give velocity terms C q': "
     f"{_C_RULE}.", lambda C, Md: 0 * C),
    ("mdot", "C is M' alone (the time derivative of M, without the -dT/dq part)",
     "d/dt(dT/dq') = M q'' + M' q' gives M' q', but Lagrange's equation also has -dT/dq = "
     f"-q'^T (dM/dq) q'/2; the Christoffel symbols combine both: {_C_RULE}.",
     lambda C, Md: Md),
    ("mdot_half", "C is M'/2 (half the time derivative of M)",
     "For the Christoffel choice M' - 2C is skew-symmetric, which does not make C = M'/2 "
     f"(that is only C's symmetric part): {_C_RULE}.", lambda C, Md: Md / 2),
    ("double", "the factor 1/2 of the Christoffel symbols is missing (C is twice the "
               "Christoffel choice)",
     f"{_C_RULE}: keep the 1/2.", lambda C, Md: 2 * C),
)


def _coriolis_forms(ref):
    """(mutation, values (n * n, N)) of the mistakes of forming C itself (:data:`_C_FORMS`)."""
    from ..models.mutations import Mutation

    def compute():
        n = ref.n
        dM, rates = _mass_derivatives(ref, ref.env)
        C = christoffel(ref, ref.env).reshape(n, n, -1)
        Md = np.einsum("ijkn,kn->ijn", dM, rates)
        return [(Mutation(f"coriolis_form:{key}", title, why, "coriolis_form",
                          kinds=frozenset({"coriolis"})), f(C, Md).reshape(n * n, -1))
                for key, title, why, f in _C_FORMS]
    return ref.memo("coriolis forms", compute)


def judge_coriolis(kind, answer, ref, opts, meta):
    """The judge of the ``coriolis`` kind: ``C q'`` against the model's velocity terms."""
    ref.require_eom(kind.label)
    n = ref.n
    table = as_square(to_table(answer, f"your {kind.label}"), n, name=f"the {kind.label}",
                      coordinates=f" (q = {', '.join(ref.q)})")
    prog = compile_answer(table, alias=ref.alias, who=f"your {kind.label}")
    check_names(prog, ref)
    details = {"method": "numeric", "samples": ref.samples, "rtol": opts["rtol"]}
    used = sorted(prog.names & forbidden_names(kind, ref))
    if used:
        return make_result("fail", f"{kind.why}; yours contains {join(used)}.", meta,
                           details=details)
    C, C_mag = prog.run(ref.env)
    rates = np.array([ref.env[r] for r in ref.rates])
    S = np.einsum("ijn,jn->in", C.reshape(n, n, -1), rates)
    S_mag = np.einsum("ijn,jn->in", C_mag.reshape(n, n, -1), np.abs(rates))
    R, R_mag = kind.reference(ref, opts), kind.scale(ref, opts)
    ok, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if ok.all():
        Cc = christoffel(ref, ref.env)
        same, _ = close(Cc, np.maximum(np.abs(Cc), C_mag), C, C_mag, rtol=1e-7, atol=1e-10)
        details["christoffel"] = bool(same.all())
        if same.all():
            message = ("correct: C q' is the model's, and your C is the Christoffel choice "
                       "(M' - 2 C is skew-symmetric).")
        else:
            message = ("correct: C q' is the model's. Your C is not the Christoffel choice "
                       "(C is not unique; with c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)/2 "
                       "M' - 2 C is skew-symmetric, which some control laws need).")
        return make_result("pass", message, meta, equivalent=True, details=details)
    wrong = np.flatnonzero(~ok)
    labels = [f"(C q')[{k}]" for k in wrong]
    message = (f"{join(labels)} {'differs' if len(labels) == 1 else 'differ'} from the model's "
               "velocity terms: C q' must equal the Coriolis and centrifugal terms of M q'' + "
               "C q' + G = B r + Q.")
    diagnosis = None
    if opts["diagnose"]:
        # first the mistakes of forming C itself, told on the matrix; then the models whose
        # C q' the answer's is
        Cc = christoffel(ref, ref.env)
        full, _ = find_matches(C, C_mag, Cc, np.abs(Cc), _coriolis_forms(ref), report={})
        if full:
            diagnosis = describe_full(kind.label, "coriolis", full, details)
        else:
            diagnosis = _diagnose_vector("C q'", "coriolis", ref, S, S_mag, R, R_mag, ok,
                                         details, label_of=lambda k: f"(C q')[{k}]")
    return make_result("fail", message, meta, wrong=[(int(k), 0) for k in wrong],
                       diagnosis=diagnosis, details=details)


def _diagnose_vector(label, name, ref, S, S_mag, R, R_mag, ok, details, *, label_of,
                     candidates=None):
    """A mutation matching the whole answer, one matching some entries, or entry notes."""
    pool = candidates if candidates is not None else mutation_candidates(ref, name)
    full, partial = find_matches(S, S_mag, R, R_mag, pool, wrong=~ok, report=details)
    if not full and candidates is None and "ambiguous" not in details:
        full, _ = find_matches(S, S_mag, R, R_mag, mutation_candidates(ref, name, pairs=True),
                               wrong=~ok, report=details)
    if full:
        return describe_full(label, name, full, details)
    texts = []
    explained = np.zeros_like(ok)
    for mutation, entries in partial[:1]:
        names = [label_of(k) for k in np.flatnonzero(entries)]
        texts.append(describe_match(label, mutation, entries=names))
        explained |= entries
        details["partial_match"] = {"mutation": mutation.key, "entries": names}
    notes = entry_notes(S, S_mag, R, R_mag)
    for k in np.flatnonzero(~ok & ~explained):
        if notes[k]:
            texts.append(f"{label_of(k)} {notes[k]}.")
    return " ".join(texts) if texts else None


# --- outputs --------------------------------------------------------------------------------------
def _on_motion(ref, env, accelerations):
    return {**env, **{a: accelerations[i] for i, a in enumerate(ref.accelerations)}}


def judge_output(kind, answer, ref, opts, meta):
    """The judge of the ``output`` kind: the answer on the model's motion."""
    name = opts.get("name")
    if not isinstance(name, str):
        raise AnswerError("invalid", "say which output this is: name=\"R_x\" (a key of "
                                     "model.outputs); this is a problem in the question itself.")
    ref.require_eom(f"output {name}")
    out = ref.output_program(name)
    label = name
    table = to_table(answer, f"your {label}")
    if table.shape != (1, 1):
        raise AnswerError("invalid", f"{label} is a single expression (a scalar); yours is "
                                     f"{table.container}.")
    prog = compile_answer(table, alias=ref.alias, who=f"your {label}")
    check_names(prog, ref)
    details = {"method": "numeric (on the model's motion)", "samples": ref.samples,
               "rtol": opts["rtol"]}
    env = _on_motion(ref, ref.env, ref.values("equations"))
    S, S_mag = prog.run(env)
    R, R_mag = out.run(env)
    ok, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if ok.all():
        kept = bool(prog.names & set(ref.accelerations))
        details["accelerations"] = "kept" if kept else "eliminated"
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    diagnosis = None
    if opts["diagnose"]:
        eliminated = not prog.names & set(ref.accelerations)
        pool = _output_candidates(ref, out, env, eliminated)
        diagnosis = _diagnose_vector(label, "output", ref, S, S_mag, R, R_mag, ok, details,
                                     label_of=lambda k: label, candidates=pool)
    return make_result("fail", f"your {label} is not the model's.", meta, wrong=[(0, 0)],
                       diagnosis=diagnosis, details=details)


def _output_candidates(ref, out, env, eliminated):
    """(mutation, output values) of the mistakes: the mutation's parameters with the model's
    accelerations, and (for an answer without q'') with the mutated model's accelerations."""
    for m in admissible(ref, ref.catalogue()):
        if "output" not in m.kinds:
            continue
        first = None
        if m.subs and not m.source:
            try:
                first = out.run(ref.apply_subs(env, m.subs), magnitudes=False)[0]
                yield m, first
            except Exception:  # noqa: BLE001 - a mutation that does not apply here
                first = None
        if not eliminated:
            continue
        acc = ref.values("equations", m)
        if acc is None or m.source:
            continue
        try:
            second = out.run(ref.apply_subs(_on_motion(ref, ref.env, acc), m.subs),
                             magnitudes=False)[0]
        except Exception:  # noqa: BLE001
            continue
        if first is None or not np.allclose(first, second, rtol=1e-12, atol=0):
            yield m, second


# --- quantities -----------------------------------------------------------------------------------
def _number(answer):
    if isinstance(answer, numbers.Real) and not isinstance(answer, bool):
        return float(answer)
    if isinstance(answer, np.ndarray) and answer.size == 1:
        return float(answer.reshape(-1)[0])
    table = to_table(answer, "your value")
    if table.shape != (1, 1):
        raise AnswerError("invalid", f"the answer is one number; yours is {table.container}.")
    expr = sp.sympify(table.entries[0])
    if expr.free_symbols:
        raise AnswerError("invalid", f"the answer is a number, but yours contains the symbols "
                                     f"{join(sorted(s.name for s in expr.free_symbols))}: put in "
                                     "the parameter values.")
    value = complex(sp.N(expr))
    if abs(value.imag) > 1e-12 * max(1.0, abs(value.real)):
        raise AnswerError("invalid", f"your value {expr} is not a real number.")
    return value.real


def _off_by(value, expected):
    if expected == 0:
        return f"it is {value:.6g} instead of 0"
    rel = (value - expected) / abs(expected)
    if abs(rel) >= 0.995 and np.sign(value) != np.sign(expected) and \
            abs(abs(value) - abs(expected)) <= 1e-3 * abs(expected):
        return "it has the wrong sign"
    return f"it is {abs(rel) * 100:.3g} % too {'large' if rel > 0 else 'small'}"


def significant_figures(rtol) -> int:
    """The significant figures a numeric question with relative tolerance ``rtol`` asks for: the
    fewest with which *every* correctly rounded value passes (rounding to N figures errs by up to
    5 10^-N relatively), e.g. 4 for the default 1e-3, 5 for 1e-4, 3 for 1 %."""
    return max(1, int(np.ceil(np.log10(5.0 / float(rtol)) - 1e-9)))


def _digits_given(value) -> int:
    """How many significant figures ``value`` has as written (its shortest repr)."""
    text = np.format_float_scientific(abs(float(value)), unique=True, trim="-")
    mantissa = text.split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return max(len(mantissa), 1)


def rounded_too_coarsely(value, expected, rtol, label, unit=""):
    """The message for a value that differs from ``expected`` only by rounding coarser than the
    question asks for (``rtol``, see :func:`significant_figures`), else None.

    Such a value has fewer significant figures than asked, and ``expected`` lies within one
    unit of its last figure (rounded or truncated). Whole numbers (ranks, counts) are exact.
    """
    asked = significant_figures(rtol)
    given = _digits_given(value)
    if value == 0 or given >= asked or np.sign(value) != np.sign(expected):
        return None
    if float(value).is_integer() and float(expected).is_integer():
        return None
    last = 10.0 ** (np.floor(np.log10(abs(value))) - given + 1)
    if abs(value - expected) > last * (1 + 1e-9):
        return None
    figures = "figure" if given == 1 else "figures"
    return (f"your {label} ({value:.6g}{' ' + unit if unit else ''}) is the model's rounded too "
            f"coarsely: it has {given} significant {figures}, and this question asks for "
            f"{asked}: give {asked} significant figures (or the unrounded value).")


def judge_quantity(kind, answer, ref, opts, meta):
    """The judge of the ``quantity`` kind: a number against :data:`.analysis.QUANTITIES`."""
    spec = resolve(opts)
    value = _number(answer)
    expected = quantity_value(ref.model, spec)
    unit = spec.quantity.unit
    details = {"method": "numeric", "expected_rtol": spec.rtol, "name": spec.name}
    if not np.isfinite(value):
        raise AnswerError("invalid", f"your value is {value}, not a finite number.")
    if abs(value - expected) <= spec.rtol * abs(expected) + 1e-12:
        details["relative_error"] = abs(value - expected) / abs(expected) if expected else 0.0
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    coarse = rounded_too_coarsely(value, expected, spec.rtol, spec.quantity.label, unit)
    if coarse is not None:
        details["significant_figures"] = significant_figures(spec.rtol)
        return make_result("fail", coarse, meta, wrong=[(0, 0)], details=details)
    message = (f"your {spec.quantity.label} ({value:.6g} {unit}) is not the model's: "
               f"{_off_by(value, expected)}.")
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _named_value(value, list(alternatives(ref, spec)), spec.rtol, 1e-12,
                                 expected, details)
    return make_result("fail", message, meta, wrong=[(0, 0)], diagnosis=diagnosis,
                       details=details)


def _named_value(value, found, rtol, atol, expected, details):
    """The text of the candidate ``(key, text, value)`` a number matches with the margin of
    :mod:`.diagnose` (the model's value a candidate too), else None (``details["ambiguous"]``
    lists the candidates too close to tell apart)."""
    named, close_ = number_match(value, [alt for _, _, alt in found], rtol=rtol, atol=atol,
                                 expected=expected)
    if named is None:
        if close_:
            details["ambiguous"] = [found[i][0] for i in close_]
        return None
    details["matched"] = found[named][0]
    details["also_matches"] = [found[i][0] for i in close_ if i != named]
    return found[named][1]
