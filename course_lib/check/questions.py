"""The entry-by-entry judge of the model-aware checks: M, forcing, T, V, G, C, J, outputs.

A quantity a student derives (a mass matrix, a forcing vector, an energy, a gravity vector, a
constraint Jacobian, a model output) is judged the same way whatever it is: the answer is read
into a table of the shape its kind declares (:mod:`course_lib.check.kinds`), compiled, evaluated
at the reference's sample points and compared with the reference values entry by entry. A wrong
answer is then explained by the diagnoses its kind lists: the mutated models of
:mod:`course_lib.models.mutations` that apply to the model's topology, numbers typed for
parameters, an asymmetric mass matrix, a transposed matrix, and for the rest which symbols the
difference involves.

Nothing here knows a particular kind: names, shapes, forbidden symbols, reference values and
diagnoses all come from the kind's entry, so a new kind needs no change in this module. The full
equations and the linearization have judges of their own, in :mod:`.dynamics`; the coriolis
matrix, outputs and numeric analysis answers in :mod:`.derived`.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from .compare import BorderlineTimeout, close, compile_answer, plain_by_name, symbolically_zero, \
    time_limit
from .evaluate import Program
from .diagnose import (describe_full, describe_match, entry_label, entry_notes, find_matches,
                       involved_names, join, mutation_candidates, transform_candidates)
from .normalize import (AnswerError, Table, as_scalar, as_square, as_vector, check_names,
                        eom_part, is_eom, is_equations, to_table)
from .result import make_result
from .sampling import sample

__all__ = ["judge_entries", "read_answer", "forbidden_names", "reference_values"]


# --- reading an answer into the kind's shape ----------------------------------------------------
def _from_eom(kind, answer, ref):
    """An EOM object given where a part of it is asked for: take that part (in the order of the
    model's coordinates, whatever order the EOM was formed in)."""
    if kind.part and is_eom(answer):
        value = eom_part(answer, kind.part, ref.q)
        if value is None:
            raise AnswerError("invalid", f"your EOM object has no {kind.label}.")
        return value
    return answer


def read_answer(kind, answer, ref) -> Table:
    """The answer as a table of the shape ``kind.shape`` declares, or an AnswerError."""
    table = to_table(_from_eom(kind, answer, ref), f"your {kind.label}")
    n = ref.n
    coords = f" (q = {', '.join(ref.q)})"
    if kind.shape == "square":
        return as_square(table, n, name=f"the {kind.label}", coordinates=coords)
    if kind.shape == "vector":
        return as_vector(table, n, name=f"the {kind.label}", coordinates=coords)
    if kind.shape == "constraints x q":
        rows = ref.constraint_count()
        n = len(ref.q)  # every coordinate, dependent ones too (ref.n counts independent speeds)
        if table.shape == (rows, n):
            return table
        if rows == 1 and table.shape == (n, 1) and "Matrix" not in table.container:
            # one constraint given as a flat list (a column Matrix is a transposed answer)
            return Table((1, n), table.entries, table.scalar, table.container)
        if table.shape == (n, rows) and rows != n:
            table.transposed = True
            return table
        raise AnswerError("invalid", f"the {kind.label} has one row per constraint ({rows}) and "
                                     f"one column per coordinate{coords}: {rows}x{n}; yours is "
                                     f"{table.shape[0]}x{table.shape[1]}.")
    return as_scalar(table, name=f"the {kind.label}")


def forbidden_names(kind, ref):
    """The names ``kind`` cannot contain (the groups ``kind.forbidden`` lists)."""
    groups = {"coordinates": ref.q, "rates": ref.rates, "accelerations": ref.accelerations,
              "inputs": ref.inputs}
    return set().union(*(set(groups[g]) for g in kind.forbidden)) if kind.forbidden else set()


def reference_values(kind, ref, opts, mutation=None):
    """The kind's reference values at the sample points (for ``mutation``), or None."""
    return kind.reference(ref, opts, mutation)


# --- the judge ----------------------------------------------------------------------------------
def judge_entries(kind, answer, ref, opts, meta):
    """The verdict on a quantity compared entry by entry (see the module docstring)."""
    label = kind.label
    if kind.needs_eom:
        ref.require_eom(label)
    if kind.available is not None and not kind.available(ref):
        raise AnswerError("invalid", f"this model does not define its {label}; the question "
                                     "cannot be checked (tell your instructor).")
    if kind.name == "forcing" and _as_equations(answer, ref):
        result = _forcing_from_equations(kind, answer, ref, opts, meta)
        if result is not None:
            return result
    table = read_answer(kind, answer, ref)
    prog = compile_answer(table, alias=ref.alias, who=f"your {label}")
    check_names(prog, ref)
    env = ref.env
    S, S_mag = prog.run(env)
    details = {"method": "numeric", "samples": ref.samples, "rtol": opts["rtol"]}
    used = sorted(prog.names & forbidden_names(kind, ref))
    if used:
        wrong = _entries_using(prog, env, used, S, S_mag)
        where = join(entry_label(kind.prefix, k, table.shape) for k in wrong)
        return make_result("fail", f"{kind.why}; yours contains {join(used)}"
                                   + (f" (in {where})" if table.shape != (1, 1) else "") + ".",
                           meta, wrong=[divmod(k, table.shape[1]) for k in wrong],
                           details=details)
    if getattr(table, "transposed", False):
        details["transposed"] = True
        return make_result("fail", f"your {label} is {table.shape[0]}x{table.shape[1]}, the "
                                   f"transpose of the model's shape.", meta,
                           diagnosis=_transposed_text(kind, ref),
                           details=details)
    R, R_mag = reference_values(kind, ref, opts), kind.scale(ref, opts)
    if kind.name == "potential_energy" and opts.get("constant"):
        return _potential(kind, prog, table, ref, S, S_mag, R, R_mag, opts, meta, details)
    ok, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if not ok.all() and _confirmed(kind, ref, table, ok, ratio, opts):
        ok[:] = True
        details["method"] = "numeric+symbolic"
    if ok.all():
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    return _wrong(kind, ref, prog, table, S, S_mag, R, R_mag, ok, opts, meta, details)


def _as_equations(answer, ref):
    """A forcing answered with the whole equations (``Eq``s, or ``M q'' + C q' + G - B r``)."""
    if is_equations(answer):
        return True
    if is_eom(answer):
        return False
    try:
        table = to_table(answer)
        names = Program(table.entries, alias=ref.alias).names
    except Exception:  # noqa: BLE001 - the usual reading reports what is wrong
        return False
    return bool(names & set(ref.accelerations))


def _forcing_from_equations(kind, answer, ref, opts, meta):
    """Equations where the forcing is asked: right when they are the model's equations (graded
    as seen: the answer that passed the equations check passes here), the forcing being their
    right-hand side; None otherwise (the forcing's own reading says what is wrong)."""
    from .dynamics import equations
    try:
        result = equations(kind, answer, ref, dict(opts, diagnose=False), meta)
    except AnswerError:
        return None
    if result.status != "pass":
        return None
    result.message = ("correct: your answer is the equations of motion, and the forcing they "
                      "imply (the right-hand side of M q'' = forcing) is the model's.")
    return result


def _transposed_text(kind, ref):
    return (f"Rows and columns are swapped: the {kind.label} has one row per constraint "
            f"(d phi_i/dq) and one column per coordinate ({', '.join(ref.q)}), in that order.")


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
    if opts["confirm"] is False or kind.expressions is None or not (ratio[~ok] <= 1e4).all():
        return False
    refs = kind.expressions(ref)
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


def _potential(kind, prog, prog_table, ref, S, S_mag, R, R_mag, opts, meta, details):
    """V passes when it differs from the model's by a configuration-independent term."""
    env2 = ref.q_resampled()
    S2, S2_mag = prog.run(env2)
    R2 = ref.values_at("potential_energy", env2)
    scale = np.maximum(np.maximum(S_mag, S2_mag), R_mag)
    ok_exact, ratio = close(R, R_mag, S, S_mag, rtol=opts["rtol"], atol=opts["atol"])
    shape_ok, _ = close(R - R2, scale, S - S2, scale, rtol=opts["rtol"], atol=opts["atol"])
    details["max_error"] = float(ratio.max())
    if ok_exact.all():
        return make_result("pass", "correct.", meta, equivalent=True, details=details)
    if shape_ok.all():
        constant = _symbolic_offset(prog_table, ref)
        details["constant"] = constant
        what = (f"it differs from the model's by {constant}" if constant else
                "it differs from the model's by a term that does not depend on the "
                "configuration")
        return make_result("pass", f"correct, up to a constant: {what}, i.e. another zero level "
                                   "of height, which changes nothing in the equations of motion.",
                           meta, equivalent=True, details=details)
    return _wrong(kind, ref, prog, None, S - S2, scale, R - R2, scale, shape_ok, opts, meta,
                  details, offset=True, S_full=(S, S_mag), R_full=(R, R_mag))


def _wrong(kind, ref, prog, table, S, S_mag, R, R_mag, ok, opts, meta, details, *, offset=False,
           S_full=None, R_full=None):
    """The failing result: wrong entries, the matched mistake, or how the entries differ."""
    label, prefix = kind.label, kind.prefix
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
        diagnosis = _diagnose(kind, ref, prog, shape, S, S_mag, R, R_mag, ok, opts, details,
                              offset, S_full, R_full)
    return make_result("fail", message, meta, wrong=[divmod(int(k), shape[1]) for k in wrong],
                       diagnosis=diagnosis, details=details)


def _mutation_values(kind, opts, offset):
    """How the candidates' values are computed (None: the reference's own quantity)."""
    if offset or kind.name in _OWN:
        return None
    return lambda ref, m: reference_values(kind, ref, opts, m)


_OWN = ("mass_matrix", "forcing", "kinetic_energy", "potential_energy", "gravity")


def _diagnose(kind, ref, prog, shape, S, S_mag, R, R_mag, ok, opts, details, offset, S_full,
              R_full):
    label, prefix = kind.label, kind.prefix
    wrong = ~ok
    texts = []
    explained = np.zeros_like(wrong)
    if "mutations" in kind.diagnoses:
        compute = _mutation_values(kind, opts, offset)
        full, partial = find_matches(S, S_mag, R, R_mag,
                                     mutation_candidates(ref, kind.name, offset=offset,
                                                         compute=compute), wrong=wrong,
                                     report=details)
        if not full and not offset and "ambiguous" not in details:
            full, _ = find_matches(S, S_mag, R, R_mag, transform_candidates(ref, kind.name),
                                   wrong=wrong, report=details)
        if not full and "ambiguous" not in details:
            full, _ = find_matches(S, S_mag, R, R_mag,
                                   mutation_candidates(ref, kind.name, offset=offset, pairs=True,
                                                       compute=compute), wrong=wrong,
                                   report=details)
        if full:
            return describe_full(label, kind.name, full, details)
        for mutation, entries in partial[:1]:
            names = [entry_label(prefix, k, shape, scalar_name=prefix)
                     for k in np.flatnonzero(entries)]
            texts.append(describe_match(label, mutation, entries=names))
            explained |= entries
            details["partial_match"] = {"mutation": mutation.key, "entries": names}
    rest = np.flatnonzero(wrong & ~explained)
    if "transpose" in kind.diagnoses and shape[0] == shape[1] > 1:
        n = shape[0]
        order = [j * n + i for i in range(n) for j in range(n)]
        if close(R, R_mag, S[order], S_mag[order], rtol=opts["rtol"], atol=opts["atol"])[0].all():
            details["transposed"] = True
            return f"Your {label} is the transpose of the model's. " + _transposed_text(kind, ref)
    if "numbers" in kind.diagnoses:
        numbers = _numbers_for_parameters(kind, ref, opts, prog, S, S_mag)
        if numbers:
            texts.append(numbers)
    if "asymmetry" in kind.diagnoses and ref.n > 1:
        asym = _asymmetry(S, S_mag, ref)
        if asym:
            texts.append(asym)
    if len(rest) and "entries" in kind.diagnoses:
        texts += _entry_texts(kind, ref, prog, shape, rest, S, S_mag, R, R_mag, opts, details,
                              S_full, R_full)
    return " ".join(texts) if texts else None


def _entry_texts(kind, ref, prog, shape, rest, S, S_mag, R, R_mag, opts, details, S_full,
                 R_full):
    """For entries no mistake explains: off by a factor, zero, or which symbols differ."""
    prefix, texts = kind.prefix, []
    S0, S0_mag = S_full if S_full is not None else (S, S_mag)
    R0, R0_mag = R_full if R_full is not None else (R, R_mag)
    notes = entry_notes(S0, S0_mag, R0, R0_mag)
    names = sorted((ref.names - set(ref.alias)) & (prog.names | _reference_names(kind, ref)))
    where = involved_names(ref.perturbed(names), lambda e: prog.run(e)[0],
                           lambda e: kind.values_at(ref, opts, e), S0, R0,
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
            texts.append(f"Every entry of your {kind.label} {note}.")
        else:
            texts.append(f"Each of {join(labs)} {note}.")
    return texts


def _reference_names(kind, ref):
    return set(kind.names(ref)) if kind.names is not None else set()


def _numbers_for_parameters(kind, ref, opts, prog, S, S_mag):
    missing = sorted((_reference_names(kind, ref) & set(ref.parameters)) - prog.names)
    if not missing:
        return None
    env, zero = dict(ref.env), dict(ref.env)
    for p in missing:
        env[p] = np.full(ref.samples, ref.defaults[p])
        zero[p] = 0 * ref.env[p]
    try:
        R = kind.values_at(ref, opts, env)
        R0 = kind.values_at(ref, opts, zero)
    except Exception:  # noqa: BLE001
        return None
    good, _ = close(R, np.abs(R), S, S_mag, rtol=1e-6, atol=1e-9)
    # the margin (check.diagnose): a default that is small at the sample scale (a rotor's
    # 4.6e-6 kg m^2) makes "numbers for J_m" and "no J_m at all" the same values; an answer
    # that is the model without those parameters has no numbers to blame
    dropped, _ = close(R0, np.abs(R0), S, S_mag, rtol=1e-6, atol=1e-9)
    if good.all() and not dropped.all():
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
