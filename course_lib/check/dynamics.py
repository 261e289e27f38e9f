"""The checks of whole equations of motion and of a linearization (A, B).

**Equations.** A set of equations is right when it implies the model's accelerations, whatever
its order, signs, scaling or combinations. A student's equations ``R(q, q', q'', ...) = 0`` are
evaluated at ``q'' = 0`` and at ``q'' = e_j`` (they must be linear in ``q''``: the check verifies
it at random accelerations too), which gives at each sample point ``R = A q'' + b``. Each row ``i``
is then *consistent with the model* when it vanishes at the model's accelerations,
``A_i qdd_model + b_i = 0``; the set is equivalent when every row is consistent and ``A`` is
invertible. The relation ``P = A M^-1`` between the student's rows and the model's says which
convention the student used: the same rows, the other order, everything moved across the equals
sign, rows scaled, the accelerations solved for, or combinations. Mistakes are found the same way,
with the accelerations of the mutated models.

**Linearization.** The reference ``A`` and ``B`` of ``x' = A x + B r`` (``x = [q, q']``) are the
complex-step derivatives of the model's ``x' = f(x, r)`` about the equilibrium, at every sample
of the parameters: exact to rounding, for any model, with no symbolic differentiation. The same
pipeline linearizes the mutated models, plus the mistakes of the linearization step itself (the
wrong equilibrium, ``M^-1`` forgotten, the state ordered ``[q1, q1', q2, q2']``).
"""
from __future__ import annotations

import itertools

import numpy as np
import sympy as sp

from ..models.mutations import Mutation
from .compare import close, compile_answer
from .diagnose import (MARGIN, SEPARATION, admissible, clear_margin, describe_full,
                       describe_match, entry_notes, join, mutation_candidates)
from .evaluate import Program, split, stack
from .normalize import AnswerError, Table, as_square, as_vector, check_names, residual, to_table
from .result import make_result as _result

__all__ = ["equations", "linearization"]

_EQ_RTOL = 1e-8
_EQ_MATCH_RTOL = 1e-6


# --- equations of motion ---------------------------------------------------------------------
def _equations_table(answer, ref):
    """The answer as a column of residual expressions (each = 0)."""
    n = ref.n
    if hasattr(answer, "mass_matrix") and hasattr(answer, "forcing") and hasattr(answer, "udot"):
        return to_table(answer.mass_matrix * answer.udot - answer.forcing, "your equations")
    if isinstance(answer, list) and len(answer) == 1 and isinstance(answer[0], dict):
        answer = answer[0]
    if isinstance(answer, dict):
        rows = []
        for key, value in answer.items():
            if not isinstance(key, sp.Basic):
                raise AnswerError("invalid", f"your dict has the key {key!r}; give the solved "
                                             "accelerations as {theta1_ddot: ..., ...}.")
            rows.append(key - value)
        return to_table(rows, "your equations")
    if isinstance(answer, tuple) and len(answer) == 2 and isinstance(answer[0], sp.MatrixBase) \
            and answer[0].shape == (n, n):
        M = answer[0]
        f = to_table(answer[1], "your forcing")
        f = as_vector(f, n, name="the forcing vector")
        acc = sp.Matrix([sp.Symbol(a) for a in ref.accelerations])
        return to_table(M * acc - sp.Matrix(f.entries), "your equations")
    if isinstance(answer, sp.Equality):
        return to_table(residual(answer), "your equations")
    if isinstance(answer, (list, tuple)) and answer and all(isinstance(a, sp.Equality)
                                                            for a in answer):
        return to_table([residual(a) for a in answer], "your equations")
    if isinstance(answer, (list, tuple)) and any(isinstance(a, sp.Equality) for a in answer):
        raise AnswerError("invalid", "your list mixes equations (Eq) and expressions; give all "
                                     "equations as Eq(lhs, rhs), or all as expressions = 0.")
    return to_table(answer, "your equations")


def equations(kind, answer, ref, opts, meta):
    """The judge of the ``equations`` kind (see the module docstring)."""
    ref.require_eom(kind.label)
    n = ref.n
    table = as_vector(_equations_table(answer, ref), n, name="the set of equations",
                      coordinates=f" (q = {', '.join(ref.q)})")
    prog = compile_answer(table, alias=ref.alias, who="your equations")
    check_names(prog, ref)
    details = {"method": "numeric", "samples": ref.samples}
    accs = ref.accelerations
    if not prog.names & set(accs):
        raise AnswerError("invalid", f"your equations contain no accelerations ({join(accs)}): "
                                     "equations of motion relate the accelerations to the "
                                     "forces.")
    base = ref.env
    form = opts.get("form")
    if form not in (None, "explicit"):
        raise AnswerError("invalid", f"form={form!r} is not a form of the equations check: use "
                                     "form=\"explicit\" (solved for the accelerations) or leave it "
                                     "out; this is a problem in the question itself.")
    blocks = _acceleration_blocks(base, accs)
    blocks.append(base)  # random accelerations: the linearity test
    values, mags = prog.run(stack(blocks))
    parts = split(values, len(blocks))
    mparts = split(mags, len(blocks))
    b = parts[0]
    A = np.stack([parts[1 + j] - b for j in range(n)], axis=1)  # (n, n, N)
    rand = np.array([base[a] for a in accs])
    scale = np.max(np.stack(mparts), axis=0) * (1 + np.abs(rand).max(axis=0))
    predicted = b + np.einsum("ijn,jn->in", A, rand)
    linear, _ = close(predicted, scale, parts[-1], scale, rtol=1e-8, atol=1e-10)
    if not linear.all():
        rows = [f"equation {k}" for k in np.flatnonzero(~linear)]
        return _result("fail", f"{join(rows)} {'is' if len(rows) == 1 else 'are'} not linear in "
                               f"the accelerations ({join(accs)}): equations of motion are "
                               "M q'' = forcing, with q'' only to the first power.",
                       meta, wrong=[(k, 0) for k in np.flatnonzero(~linear)], details=details)
    missing = [accs[j] for j in range(n) if np.all(np.abs(A[:, j]) <= 1e-12 * (1 + scale))]
    acc_ref = ref.values("equations")
    row_scale = np.max(np.stack(mparts), axis=0) * (1 + np.abs(acc_ref).max(axis=0))
    consistent = _rows_consistent(A, b, acc_ref, row_scale, _EQ_RTOL)
    singular = _singular(A)
    if consistent.all() and not singular and not missing:
        unsound = _unsound(prog, ref, A, details)
        if unsound is not None:
            message, rows = unsound
            return _result("fail", message, meta, wrong=[(k, 0) for k in rows], details=details)
        if form == "explicit":
            not_solved = _not_solved(A, ref)
            if not_solved is not None:
                message, rows = not_solved
                return _result("fail", message, meta, wrong=[(k, 0) for k in rows],
                               details=details)
        convention = _convention(A, ref)
        details["convention"] = convention
        message = "correct." if convention == "as generated" else f"correct: {convention}."
        return _result("pass", message, meta, equivalent=True, details=details)
    if consistent.all():
        what = (f"they do not contain {join(missing)}" if missing else
                "they are not independent (one is a combination of the others)")
        return _result("fail", f"your equations hold for the model's motion, but they do not "
                               f"determine the accelerations: {what}. Give one independent "
                               "equation per coordinate.", meta, details=details)
    wrong = np.flatnonzero(~consistent)
    labels = [f"equation {k}" for k in wrong]
    message = (f"{join(labels)} {'is' if len(labels) == 1 else 'are'} not satisfied by the "
               f"model's motion.")
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _diagnose_equations(kind, ref, A, b, row_scale, consistent, details)
    if missing:
        message += f" Your equations do not contain {join(missing)}."
    return _result("fail", message, meta, wrong=[(int(k), 0) for k in wrong], diagnosis=diagnosis,
                   details=details)


def _acceleration_blocks(env, accs):
    """``env`` at ``q'' = 0`` and at ``q'' = e_j``: the answer there gives ``A`` and ``b``."""
    blocks = [{**env, **{a: 0 * env[a] for a in accs}}]
    for j in range(len(accs)):
        blocks.append({**env, **{a: 0 * env[a] + (1.0 if k == j else 0.0)
                                 for k, a in enumerate(accs)}})
    return blocks


def _coefficients(prog, env, accs):
    """``A`` (n, n, N) of the answer ``R = A q'' + b`` at ``env``."""
    n = len(accs)
    # plain float evaluation (Program.run): the soundness probes look for where the answer's
    # coefficients vanish, not at cancellation in its values (AnswerProgram's mpmath recheck)
    values = Program.run(prog, stack(_acceleration_blocks(env, accs)), magnitudes=False)[0]
    parts = split(values, n + 1)
    with np.errstate(all="ignore"):
        return np.stack([parts[1 + j] - parts[0] for j in range(n)], axis=1)


def _combination(prog, ref, env, accs):
    """``P = A M^-1`` (n, n, N) at ``env``: how the answer's rows combine the model's; NaN where
    the model's M is not positive definite (a sample point of no physical body, e.g. products
    of inertia as large as the moments: there the model's own equations may be singular)."""
    A = _coefficients(prog, env, accs)
    M = np.moveaxis(ref.M(env), -1, 0)
    with np.errstate(all="ignore"):
        sym = (M + np.swapaxes(M, 1, 2)) / 2
        good = np.isfinite(sym).all(axis=(1, 2))
        eig = np.full((len(M), len(M[0])), np.nan)
        eig[good] = np.linalg.eigvalsh(sym[good])
        physical = good & (eig.min(axis=1, initial=np.inf, where=np.isfinite(eig)) > 0)
        Minv = np.full_like(M, np.nan)
        Minv[physical] = np.linalg.inv(M[physical])
        return np.einsum("ijn,njk->ikn", A, Minv), A, physical


# --- soundness of the combination P = A M^-1 -----------------------------------------------------
_GRID = 145            # points of a sweep along one coordinate (2.5 deg apart over a full turn)
_ZERO = 1e-9           # |det P| below this fraction of its largest on a sweep: zero


def _rate_names(ref, env):
    """The rates in ``env``: the model's and, on a closed loop, the dependent angles' too."""
    names = set(ref.rates) | {k for k in env if k.endswith("_dot") and not k.endswith("_ddot")}
    return sorted(names & set(env))


def _unsound(prog, ref, A, details):
    """(message, rows) when the answer is the model's equations times a matrix ``P`` that
    depends on the rates, inputs or time, or that is singular somewhere in the domain; else None.

    Such a P keeps the equations right at the random sample points but not everywhere: at rest
    ``q' P (...) = 0`` says nothing about ``q''``, nor does ``cos(theta) (...) = 0`` at 90 deg.
    Sampled where the difference shows: the rest state (rates, inputs, time zero), sweeps along
    each coordinate (a full turn in steps of 2.5 deg, through every multiple of 90 deg) from
    the zero configuration and from sample points, and the sign of det P over all samples.
    """
    env = ref.env
    accs = ref.accelerations
    P, _, physical = _combination(prog, ref, env, accs)
    P = P[..., physical]
    for words, names, at in (("the rates", _rate_names(ref, env), "at rest, for one"),
                             ("the inputs", list(ref.inputs), "with no input"),
                             ("the time", ["t"], "at the start")):
        names = [k for k in names if k in prog.names]
        if not names:
            continue
        found = _depends_on(prog, ref, env, accs, P, names, words, at, details)
        if found is not None:
            return found
    if any(k.startswith("_") for k in env):  # derived sample data (a closed loop): no sweeps
        return _sign_change(P, ref, details)
    return _sweeps(prog, ref, accs, physical, details) or _sign_change(P, ref, details)


def _depends_on(prog, ref, env, accs, P, names, words, at, details):
    zero = {**env, **{k: 0 * env[k] for k in names}}
    P0, A0, physical = _combination(prog, ref, zero, accs)
    P0, A0 = P0[..., physical], A0[..., physical]
    scale = np.abs(P).max(axis=(0, 1)) + 1e-300
    diff = np.abs(P0 - P).max(axis=1) / scale  # (rows, N)
    rows = [int(i) for i in np.flatnonzero((~np.isfinite(diff) | (diff > 1e-7)).any(axis=1))]
    if not rows:
        return None
    if len(names) > 1:  # which of them the factor holds (the forcing may hold all)
        names = [k for k in names if _changes(prog, ref, env, accs, P, [k])] or names
    shown = join(names)
    details["unsound"] = {"depends_on": words, "rows": rows, "names": names}
    if len(rows) < ref.n:
        which = f"equation {rows[0]} is" if len(rows) == 1 else \
            f"{join(f'equation {k}' for k in rows)} are"
    else:
        which = "your equation is" if ref.n == 1 else "your equations are"
    dead = not np.isfinite(A0).all() or _singular(A0)
    if dead:
        consequence = (f"where {', '.join(f'{k} = 0' for k in names)} ({at}) "
                       f"{'it says' if which.endswith(' is') else 'they say'} "
                       "nothing about the accelerations")
    else:
        consequence = ("the coefficients of the accelerations of an equation of motion (the "
                       "rows of M) depend on the configuration only, and a factor with "
                       f"{words} in it makes them depend on {'the motion' if words == 'the rates' else words}")
    hint = (" d(T + V)/dt = 0 is the energy balance, the rates times the equation of motion, "
            "not the equation of motion itself." if words == "the rates" else "")
    return (f"{which} the model's multiplied by a factor that contains {words} ({shown}): "
            f"{consequence}.{hint} Divide the factor out (write the equations from Lagrange's "
            "d/dt(dL/dq') - dL/dq = Q, one per coordinate).", rows)


def _changes(prog, ref, env, accs, P, names):
    """Whether P changes when ``names`` are set to zero."""
    P0, _, physical = _combination(prog, ref, {**env, **{k: 0 * env[k] for k in names}}, accs)
    scale = np.abs(P).max(axis=(0, 1)) + 1e-300
    with np.errstate(all="ignore"):
        diff = np.abs(P0[..., physical] - P).max(axis=(0, 1)) / scale
    return bool((~np.isfinite(diff) | (diff > 1e-7)).any())


def _det(P):
    with np.errstate(all="ignore"):
        return np.real(np.linalg.det(np.moveaxis(P, -1, 0)))


def _sign_change(P, ref, details):
    d = _det(P)
    d = d[np.isfinite(d)]
    if d.size and d.min() < 0 < d.max():
        details["unsound"] = {"det_sign_change": True}
        return ("your equations are the model's combined with coefficients whose determinant "
                "changes sign between the sample points, so it is zero or infinite somewhere "
                "in between: there they say nothing about the accelerations. Combine rows "
                "only with factors that are nonzero everywhere (constants, or M^-1: solved "
                "for the accelerations).", list(range(ref.n)))
    return None


def _coordinate_grid(ref, q):
    role = ref.roles.get(q, "angle")
    if role == "angle":
        return np.linspace(-np.pi, np.pi, _GRID), True
    lo, hi = role if isinstance(role, tuple) else (-1.0, 1.0)
    return np.linspace(lo, hi, _GRID), False


def _base_points(ref, physical, bases=3):
    """Where the sweeps start: the zero configuration at the default parameters, and the first
    sample points of a physical M."""
    env = ref.env
    out = [{name: np.asarray(v)[k:k + 1] for name, v in env.items()}
           for k in np.flatnonzero(physical)[:bases]]
    zero = {name: np.asarray(v)[:1] for name, v in env.items()}
    for p in ref.parameters:
        if p in zero:
            zero[p] = np.array([ref.defaults[p]])
    for q in ref.q:
        role = ref.roles.get(q, "angle")
        lo, hi = role if isinstance(role, tuple) else (-1.0, 1.0)
        zero[q] = np.array([0.0 if lo <= 0 <= hi else (lo + hi) / 2])
    return [zero] + out


def _sweep_env(point, q, grid):
    env = {name: np.repeat(v, len(grid)) for name, v in point.items()}
    env[q] = grid.copy()
    return env


def _sweeps(prog, ref, accs, physical, details):
    """Sweep each coordinate from a few base points; the first place where det P is zero or
    changes sign (or is not finite), said in the coordinate's unit."""
    lines = [(point, q) for point in _base_points(ref, physical) for q in ref.q]
    envs = []
    for point, q in lines:
        grid, _ = _coordinate_grid(ref, q)
        envs.append(_sweep_env(point, q, grid))
    P, A, physical = _combination(prog, ref, stack(envs), accs)
    d_all = split(_det(P), len(lines))
    A_all = split(A, len(lines))
    ok_all = split(physical, len(lines))
    for (point, q), d, Aline, ok in zip(lines, d_all, A_all, ok_all, strict=True):
        if not ok.all():
            continue  # the model's own M is singular somewhere on this line
        grid, angle = _coordinate_grid(ref, q)
        found = _line_zero(prog, ref, accs, point, q, grid, d)
        if found is None:
            continue
        x, kind = found
        where = _where(ref, point, q, x, angle)
        details["unsound"] = {"coordinate": q, "at": float(x), "kind": kind}
        rows = _dead_rows(prog, ref, accs, point, q, x, Aline) if kind == "zero" else []
        return _vanishing_message(ref, rows, where, kind), rows or list(range(ref.n))
    return None


def _line_zero(prog, ref, accs, point, q, grid, d):
    """(x, "zero" | "infinite") of the first zero or pole of det P along a sweep, or None.

    Judged on ``|det P|^(1/n)``, the size of a factor common to all rows, so that a factor
    vanishing on every row of many rows is as sharp as on one."""
    finite = np.isfinite(d)
    if not finite.any():
        return None
    if not finite.all():
        return float(grid[np.flatnonzero(~finite)[0]]), "infinite"
    a = np.abs(d) ** (1.0 / ref.n)
    typical = float(np.median(a))
    if typical == 0:
        return float(grid[np.argmin(a)]), "zero"
    if a.max() > typical / _ZERO:
        return float(grid[np.argmax(a)]), "infinite"
    zero = np.flatnonzero(a <= _ZERO * typical)
    if zero.size:
        return float(min(grid[zero], key=_nicest)), "zero"
    flips = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    if flips.size:
        k = int(min(flips, key=lambda j: _nicest((grid[j] + grid[j + 1]) / 2)))
        x, value = _zoom(prog, ref, accs, point, q, grid[k], grid[k + 1], "flip")
        return x, ("zero" if value <= typical else "infinite")
    # a zero or a pole that does not change sign (a squared factor, or a factor on each of an
    # even number of rows): the most extreme local minimum and maximum, refined
    for what, sign, limit in (("min", 1.0, 0.1), ("max", -1.0, 10.0)):
        b = sign * a
        inner = np.flatnonzero((b[1:-1] <= b[:-2]) & (b[1:-1] <= b[2:])) + 1
        if not inner.size:
            continue
        k = int(inner[np.argmin(b[inner])])
        if sign * a[k] > sign * limit * typical:
            continue
        x, value = _zoom(prog, ref, accs, point, q, grid[k - 1], grid[k + 1], what)
        if what == "min" and value <= 1e-6 * typical:
            return x, "zero"
        if what == "max" and value >= 1e6 * typical:
            return x, "infinite"
    return None


def _nicest(x):
    """The order in which to name one of several zeros: the smallest, positive first."""
    return (round(abs(float(x)), 9), float(x) < 0)


def _det_at(prog, ref, accs, point, q, xs):
    P, _, _ = _combination(prog, ref, _sweep_env(point, q, np.asarray(xs, dtype=float)), accs)
    return _det(P)


def _zoom(prog, ref, accs, point, q, lo, hi, what, rounds=5, points=33):
    """Narrow [lo, hi] to the sign change of det P (``what="flip"``) or to the minimum
    (``"min"``) or maximum (``"max"``) of ``|det P|^(1/n)`` on finer and finer grids (one
    evaluation per round):
    ``(x, |det P|^(1/n) there)``."""
    x = (lo + hi) / 2
    for _ in range(rounds):
        xs = np.linspace(lo, hi, points)
        d = _det_at(prog, ref, accs, point, q, xs)
        a = np.abs(d) ** (1.0 / ref.n)
        if not np.isfinite(d).all():
            k = int(np.flatnonzero(~np.isfinite(d))[0])
            return float(xs[k]), np.inf
        if what == "flip":
            flips = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
            if not flips.size:
                break
            k = int(flips[0])
            lo, hi = xs[k], xs[k + 1]
            x = float(xs[k] if a[k] < a[k + 1] else xs[k + 1])
        else:
            k = int(np.argmin(a) if what == "min" else np.argmax(a))
            lo, hi = xs[max(k - 1, 0)], xs[min(k + 1, points - 1)]
            x = float(xs[k])
    value = abs(_det_at(prog, ref, accs, point, q, [x])[0]) ** (1.0 / ref.n)
    return x, value


def _dead_rows(prog, ref, accs, point, q, x, Aline):
    """The rows of A that vanish at ``x`` (multiplied by a factor that is zero there), judged
    against their typical size along the sweep."""
    _, A, _ = _combination(prog, ref, _sweep_env(point, q, np.array([x])), accs)
    norms = np.linalg.norm(A[..., 0], axis=1)
    typical = np.median(np.linalg.norm(Aline, axis=1), axis=-1)
    if not (np.isfinite(norms).all() and np.isfinite(typical).all()):
        return []
    return [int(i) for i in np.flatnonzero(norms <= 1e-6 * np.maximum(typical, 1e-300))]


def _value_text(x, angle):
    if angle:
        deg = np.degrees(x)
        text = f"{deg:.4g}".replace("-0", "0") if abs(deg) >= 1e-9 else "0"
        return f"{text} deg"
    return f"{x:.4g} m" if abs(x) >= 1e-12 else "0 m"


def _where(ref, point, q, x, angle):
    text = f"{q} = {_value_text(x, angle)}"
    others = [o for o in ref.q if o != q]
    if others:
        parts = []
        for o in others:
            _, o_angle = _coordinate_grid(ref, o)
            parts.append(f"{o} = {_value_text(float(point[o][0]), o_angle)}")
        text += f" (with {', '.join(parts)})"
    return text


def _vanishing_message(ref, rows, where, kind):
    if kind == "infinite":
        return (f"your equations are the model's divided by a factor that is zero at {where}: "
                "there they are infinite (undefined) and say nothing about the accelerations. "
                "Write the equations of motion without dividing by a function of the "
                "configuration that can vanish.")
    if rows and len(rows) < ref.n:
        which = join(f"equation {k}" for k in rows)
        return (f"{which} {'is' if len(rows) == 1 else 'are'} the model's multiplied by a factor "
                f"that vanishes at {where}: there {'it says' if len(rows) == 1 else 'they say'} "
                "nothing about the accelerations. A row may be multiplied only by a factor "
                "that is nonzero everywhere (a constant, a parameter); divide it out.")
    if rows:
        yours = "your equation is" if ref.n == 1 else "your equations are"
        they = "it says" if ref.n == 1 else "they say"
        return (f"{yours} the model's multiplied by a factor that vanishes at {where}: there "
                f"{they} nothing about the accelerations. Multiply only by factors that are "
                "nonzero everywhere (a constant, a parameter); divide it out.")
    return (f"your equations are the model's combined with coefficients whose determinant "
            f"vanishes at {where}: there they no longer determine the accelerations. Combine "
            "rows only with coefficients that are invertible everywhere (constants, or M^-1: "
            "solved for the accelerations).")


def _not_solved(A, ref):
    """(message, rows) unless each row is ``+-q_i'' + ...`` (the explicit form), else None."""
    n = ref.n
    rows = []
    for i in range(n):
        Ai = A[i]  # (n, N)
        big = np.abs(Ai) > 1e-9
        one = np.abs(np.abs(Ai) - 1) <= 1e-9
        if not ((big.sum(axis=0) == 1).all() and (one | ~big).all()):
            rows.append(i)
    if not rows:
        return None
    which = join(f"equation {k}" for k in rows)
    return (f"these are equations of motion, but not solved for the accelerations ({which} "
            f"{'does' if len(rows) == 1 else 'do'} not read q_i'' = f_i(q, q', ...)): the "
            "explicit form has each acceleration alone with the factor 1, "
            f"[{', '.join(f'{a} - f{k + 1}' for k, a in enumerate(ref.accelerations[:2]))}"
            f"{', ...' if n > 2 else ''}]. "
            "Solve M q'' = forcing for the accelerations (e.g. M.LUsolve(forcing)).", rows)


def _rows_consistent(A, b, acc, scale, rtol):
    res = b + np.einsum("ijn,jn->in", A, acc)
    good = np.abs(res) <= 1e-10 + rtol * scale
    good |= ~np.isfinite(acc).all(axis=0)[None, :]
    return good.all(axis=-1)


def _singular(A):
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(np.moveaxis(A, -1, 0))
    return bool((~np.isfinite(cond) | (cond > 1e12)).any())


def _convention(A, ref):
    """Which way the student wrote the model's equations, from P = A M^-1."""
    n = ref.n
    M = ref.values("mass_matrix").reshape(n, n, -1)
    P = np.einsum("ijn,jkn->ikn", A, np.linalg.inv(np.moveaxis(M, -1, 0)).transpose(1, 2, 0))
    const = np.allclose(P, P[..., :1], rtol=1e-6, atol=1e-9 * np.abs(P).max())
    if const:
        Pc = P[..., 0]
        tol = 1e-6 * np.abs(Pc).max()
        nz = np.abs(Pc) > tol
        if (nz.sum(axis=1) == 1).all() and (nz.sum(axis=0) == 1).all():
            perm = [int(np.flatnonzero(nz[i])[0]) for i in range(n)]
            c = [float(Pc[i, perm[i]]) for i in range(n)]
            same = perm == list(range(n))
            if same and all(abs(ci - 1) < 1e-6 for ci in c):
                return "as generated"
            if same and all(abs(ci + 1) < 1e-6 for ci in c):
                return ("everything on the other side of the equals sign (forcing - M q'' = 0, as "
                        "in tau - ... = M q''), the same set of equations")
            texts = []
            if not same:
                texts.append("your equations are in another order (" + ", ".join(
                    f"your equation {i} is the model's equation {perm[i]}" for i in range(n))
                    + ")")
            scaled = [(i, ci) for i, ci in enumerate(c) if abs(ci - 1) > 1e-6]
            if scaled:
                texts.append(join(f"equation {i} is multiplied by {ci:.4g}" for i, ci in scaled))
            return "; ".join(texts) + ", the same set of equations"
        return "your equations are constant combinations of the model's, the same set of equations"
    eye = np.eye(n)[..., None]
    if np.allclose(np.abs(A), np.abs(eye), atol=1e-9):
        return "you solved for the accelerations (q'' = M^-1 forcing), the same set of equations"
    return ("your equations are combinations of the model's with coefficients that depend on the "
            "configuration, the same set of equations")


def _residual_ratio(A, b, acc, scale, rtol):
    """The largest residual of the rows at accelerations ``acc``, in tolerances."""
    res = np.abs(b + np.einsum("ijn,jn->in", A, acc))
    return float((res / (1e-10 + rtol * scale)).max())


def _diagnose_equations(kind, ref, A, b, row_scale, consistent, details):
    label = kind.label
    best = None
    for pairs in (False, True):
        full, full_r, other_r = [], [], []
        for mutation, acc in mutation_candidates(ref, "equations", pairs=pairs):
            if acc is None or not np.isfinite(acc).all():
                continue
            scale = row_scale * (1 + np.abs(acc).max(axis=0))
            ok = _rows_consistent(A, b, acc, scale, _EQ_MATCH_RTOL)
            ratio = _residual_ratio(A, b, acc, scale, _EQ_MATCH_RTOL)
            if ok.all():
                full.append(mutation)
                full_r.append(ratio)
                continue
            other_r.append((ratio, mutation.key))
            gain = ok & ~consistent
            if gain.any() and (best is None or gain.sum() > best[1].sum()):
                best = (mutation, gain)
        if full:
            if clear_margin(full_r, [r for r, _ in other_r]):
                return describe_full(label, "equations", full, details)
            details["ambiguous"] = [m.key for m in full] + [
                k for r, k in other_r if r < max(MARGIN * max(full_r), 1.0)]
            return None  # another candidate as close: no cause named (the message says where)
        if best is not None:
            break
    if best is not None:
        mutation, rows = best
        names = [f"equation {k}" for k in np.flatnonzero(rows)]
        details["partial_match"] = {"mutation": mutation.key, "entries": names}
        return describe_match(label, mutation, entries=names)
    return None


# --- linearization ---------------------------------------------------------------------------
def _pair(answer):
    """(A, B or None) from the accepted forms of a linearization answer."""
    if isinstance(answer, dict):
        keys = {str(k).upper(): v for k, v in answer.items()}
        if "A" not in keys:
            raise AnswerError("invalid", "your dict has no 'A'; give {'A': A, 'B': B}.")
        return keys["A"], keys.get("B")
    if hasattr(answer, "A") and hasattr(answer, "B") and not isinstance(answer, sp.Basic):
        return answer.A, answer.B
    if isinstance(answer, (tuple, list)) and len(answer) in (2, 4):  # (A, B) or (A, B, C, D)
        first = answer[0]
        matrix_like = isinstance(first, (sp.MatrixBase, np.ndarray)) and np.ndim(first) == 2 or \
            isinstance(first, (list, tuple)) and first and isinstance(first[0], (list, tuple))
        if matrix_like or first is Ellipsis or first is None:
            return answer[0], answer[1]
    return answer, None


def _equilibrium(ref, opts):
    eq = opts.get("equilibrium")
    values = [0.0] * ref.n
    if isinstance(eq, dict):
        for key, v in eq.items():
            name = str(key) if not isinstance(key, sp.Basic) else str(key).replace("(t)", "")
            if name not in ref.q:
                raise AnswerError("invalid", f"the equilibrium names {name!r}, which is not a "
                                             f"coordinate ({', '.join(ref.q)}).")
            values[ref.q.index(name)] = float(sp.sympify(v))
    elif eq is not None:
        values = [float(sp.sympify(v)) for v in eq]
        if len(values) != ref.n:
            raise AnswerError("invalid", f"the equilibrium has {len(values)} values for "
                                         f"{ref.n} coordinates.")
    r0 = opts.get("inputs0")
    inputs0 = [0.0] * len(ref.inputs) if r0 is None else [float(sp.sympify(v)) for v in r0]
    return values, inputs0


def _linear_mutations(ref, equilibrium):
    """Mistakes of the linearization step (cached per equilibrium)."""
    return ref.memo(("linear mutations", tuple(equilibrium)),
                    lambda: _make_linear_mutations(ref, equilibrium))


def _make_linear_mutations(ref, equilibrium):
    kinds = frozenset({"linearization"})
    out = [Mutation("lin:no_mass_inverse", "the lower blocks of A and B miss the inverse mass "
                                           "matrix",
                    "x' = A x + B r needs the accelerations: q'' = M^-1 (forcing), so the lower "
                    "blocks are M^-1 d(forcing)/dx and M^-1 d(forcing)/dr.", "linear",
                    kinds=kinds, linear="no_mass_inverse")]
    if ref.n > 1:
        out.append(Mutation("lin:interleaved", "the state is ordered [q1, q1', q2, q2', ...]",
                            f"The course's state is x = [q, q'] = ({', '.join(ref.q)}, "
                            f"{', '.join(ref.rates)}).", "linear", kinds=kinds,
                            linear="interleaved"))
    out.append(Mutation("lin:transposed", "A is transposed (A[j, i] where A[i, j] belongs)",
                        "Row i of A is the equation of the rate of state i, column j multiplies "
                        "state j: A[i, j] = d(x_i')/d(x_j).", "linear", kinds=kinds,
                        linear="transposed"))
    for perm in itertools.permutations(range(ref.n)):
        if list(perm) == list(range(ref.n)) or ref.n > 3:
            continue
        state = [ref.q[k] for k in perm] + [ref.rates[k] for k in perm]
        out.append(Mutation(f"lin:order[{','.join(map(str, perm))}]",
                            f"the state is ordered ({', '.join(state)})",
                            f"The course's state is x = [q, q'] = ({', '.join(ref.q)}, "
                            f"{', '.join(ref.rates)}), in the order of the model's coordinates.",
                            "linear", kinds=kinds, linear="order:" + ",".join(map(str, perm))))
    here = ", ".join(f"{q} = {_angle_text(v)}" for q, v in zip(ref.q, equilibrium, strict=False))
    for r in range(1, len(ref.angles) + 1):
        for subset in itertools.combinations(ref.angles, r):
            shifted = [v + (np.pi if q in subset else 0.0) for q, v in zip(ref.q, equilibrium, strict=False)]
            there = ", ".join(f"{q} = {_angle_text(v)}" for q, v in zip(ref.q, shifted, strict=False))
            out.append(Mutation(f"lin:equilibrium[{','.join(subset)}]",
                                f"the linearization is about {there} instead of {here}",
                                "Linearize about the equilibrium the question asks for: the "
                                "gravity terms change sign between the hanging and the upright "
                                "position.", "equilibrium",
                                subs={q: sp.Symbol(q) + sp.pi for q in subset}, kinds=kinds,
                                combinable=True))
    return out


def _angle_text(v):
    k = v / np.pi
    if abs(k - round(k)) < 1e-9:
        k = int(round(k)) % 2
        return "0" if k == 0 else "pi"
    return f"{v:.4g}"


def linearization(kind, answer, ref, opts, meta):
    """The judge of the ``linearization`` kind (see the module docstring)."""
    ref.require_eom(kind.label)
    n, m = ref.n, len(ref.inputs)
    A_ans, B_ans = _pair(answer)
    from .normalize import is_unanswered
    if is_unanswered(A_ans) or (m and B_ans is not None and is_unanswered(B_ans)):
        raise AnswerError("unanswered", "not answered yet: replace `...` by your answer.")
    A_t = as_square(to_table(A_ans, "your A"), 2 * n, name="A",
                    coordinates=f" of the state x = [q, q'] ({2 * n} states)")
    if m and B_ans is None:
        raise AnswerError("invalid", f"this model has inputs ({', '.join(ref.inputs)}): give the "
                                     "pair (A, B).")
    entries = list(A_t.entries)
    notes = []
    if m:
        B_t = to_table(B_ans, "your B")
        if B_t.shape == (1, 2 * n) and m == 1:
            B_t = Table((2 * n, 1), B_t.entries, B_t.scalar, B_t.container)
        if B_t.shape != (2 * n, m):
            raise AnswerError("invalid", f"B must be {2 * n}x{m} (one row per state, one column "
                                         f"per input); yours is {B_t.shape[0]}x{B_t.shape[1]}.")
        rows = [A_t.entries[i * 2 * n:(i + 1) * 2 * n] + B_t.entries[i * m:(i + 1) * m]
                for i in range(2 * n)]
        entries = [e for row in rows for e in row]
    elif B_ans is not None:
        notes.append("this model has no inputs, so B was not checked")
    cols = 2 * n + m
    table = Table((2 * n, cols), entries, False, A_t.container)
    prog = compile_answer(table, alias=ref.alias, who="your linearization")
    check_names(prog, ref)
    bad = sorted(prog.names & set(ref.q + ref.rates + ref.accelerations + ref.inputs))
    if bad:
        return _result("fail", f"A and B are evaluated at the equilibrium, so they contain only "
                               f"parameters; yours contains {join(bad)}.", meta)
    equilibrium, inputs0 = _equilibrium(ref, opts)
    numeric = not (prog.names - {"t"})
    env = ref.linear_env(equilibrium, inputs0, at_defaults=numeric)
    S, S_mag = prog.run(env)
    R = ref.linearization(equilibrium, inputs0, at_defaults=numeric)
    rtol = opts["numeric_rtol"] if numeric else opts["rtol"] * 10
    rowmax = np.abs(R).reshape(2 * n, cols, -1).max(axis=1, keepdims=True)
    floor = np.broadcast_to(1e-9 * rowmax, (2 * n, cols, R.shape[-1])).reshape(R.shape)
    ok, ratio = close(R, np.maximum(np.abs(R), floor / rtol), S, S_mag, rtol=rtol,
                      atol=opts["atol"])
    details = {"method": "numeric (complex-step reference)", "samples": R.shape[-1],
               "equilibrium": dict(zip(ref.q, equilibrium, strict=False)), "at_defaults": numeric,
               "max_error": float(ratio.max())}
    if not _is_equilibrium(ref, equilibrium, inputs0):
        notes.append("note that this point is not an equilibrium of the model")
    if ok.all():
        message = "correct" + (f" ({'; '.join(notes)})" if notes else "") + "."
        return _result("pass", message, meta, equivalent=True, details=details)
    prefix = lambda k: _ab_label(k, n, cols)  # noqa: E731
    wrong = np.flatnonzero(~ok)
    message = f"{join(prefix(k) for k in wrong)} {'differs' if len(wrong) == 1 else 'differ'} " \
              f"from the model's linearization."
    diagnosis = None
    if opts["diagnose"]:
        diagnosis = _diagnose_linear(ref, S, S_mag, R, ok, equilibrium, inputs0, numeric, rtol,
                                     details, prefix)
    return _result("fail", message, meta, wrong=[divmod(int(k), cols) for k in wrong],
                   diagnosis=diagnosis, details=details)


def _ab_label(k, n, cols):
    i, j = divmod(int(k), cols)
    return f"A[{i}, {j}]" if j < 2 * n else f"B[{i}, {j - 2 * n}]"


def _is_equilibrium(ref, equilibrium, inputs0):
    env = ref.linear_env(equilibrium, inputs0)
    f = ref.F(env)
    return bool(np.all(np.abs(f) <= 1e-9 * (1 + np.abs(ref.magnitudes("forcing")).max())))


def _diagnose_linear(ref, S, S_mag, R, ok, equilibrium, inputs0, numeric, rtol, details, label):
    muts = _linear_mutations(ref, equilibrium)
    muts += admissible(ref, [m for m in ref.catalogue() if "linearization" in m.kinds])
    scale_floor = np.abs(R).max() * 1e-9
    best = None
    for pairs in (False, True):
        pool = muts if not pairs else ref.pairs("linearization", muts)
        full, full_r, other_r = [], [], []
        for mutation in pool:
            V = ref.linearization(equilibrium, inputs0, mutation, at_defaults=numeric)
            if V is None or V.shape != S.shape or not np.isfinite(V).all():
                continue
            good, ratio = close(V, np.maximum(np.abs(V), scale_floor), S, S_mag,
                                rtol=max(rtol, 1e-7), atol=1e-10)
            if good.all():
                full.append(mutation)
                full_r.append(float(ratio.max()))
                continue
            other_r.append((float(ratio.max()), mutation.key))
            changes = ~close(V, np.abs(V) + scale_floor, R, np.abs(R), rtol=1e-7)[0]
            gain = good & ~ok & changes
            if gain.any() and (best is None or gain.sum() > best[1].sum()):
                best = (mutation, gain)
        if full:
            # numbers are judged with the check's own tolerance: SEPARATION of them
            if clear_margin(full_r, [r for r, _ in other_r],
                            separation=SEPARATION if numeric else 1.0):
                return describe_full("linearization", "linearization", full, details)
            details["ambiguous"] = [m.key for m in full] + [
                k for r, k in other_r if r < max(MARGIN * max(full_r), 1.0)]
            best = None
            break
        if best is not None:
            break
    texts = []
    if best is not None:
        mutation, entries = best
        names = [label(k) for k in np.flatnonzero(entries)]
        details["partial_match"] = {"mutation": mutation.key, "entries": names}
        texts.append(describe_match("linearization", mutation, entries=names))
    notes = entry_notes(S, S_mag, R, np.abs(R))
    for k in np.flatnonzero(~ok):
        if best is not None and best[1][k]:
            continue
        if notes[k]:
            texts.append(f"{label(k)} {notes[k]}.")
    return " ".join(texts) if texts else None
