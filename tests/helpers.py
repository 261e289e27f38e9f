"""Helpers shared by the model tests (test_pendulum, test_eom, test_furuta)."""
import numpy as np
import sympy as sp

import course_lib as cl

_LAMBDIFIED = {}


def trig_identity_zero(expr) -> bool:
    """Decide exactly whether ``expr`` (trig polynomial in the angles) is identically zero.

    Sines and cosines of sums and multiples are expanded, each sin(x), cos(x) becomes a pair of
    variables s_x, c_x, and the numerator is reduced modulo s_x^2 + c_x^2 - 1. These generators
    are a Groebner basis (pairwise coprime leading terms), so the remainder is zero if and only if
    the expression vanishes for all angles.
    """
    e = sp.expand_trig(cl.to_plain(sp.sympify(expr)))
    trig = e.atoms(sp.sin, sp.cos)
    args = sorted({f.args[0] for f in trig}, key=str)
    assert all(isinstance(x, sp.Symbol) for x in args), f"unexpanded trig arguments: {args}"
    s = {x: sp.Dummy(f"s_{x}") for x in args}
    c = {x: sp.Dummy(f"c_{x}") for x in args}
    e = e.xreplace({**{sp.sin(x): s[x] for x in args}, **{sp.cos(x): c[x] for x in args}})
    num, _ = sp.fraction(sp.together(e))
    num = sp.expand(num)
    if num == 0:
        return True
    gens = [v for x in args for v in (s[x], c[x])]
    if not gens:
        return False
    _, rem = sp.reduced(num, [s[x] ** 2 + c[x] ** 2 - 1 for x in args], *gens)
    return sp.expand(rem) == 0


def numeric(expr, model, *, matrix=False):
    """``expr`` (in q, q', q'', inputs, parameters) as ``f(q, qd, qdd, r, p) -> ndarray``.

    Matrices come back as 1-d arrays (vectors), or 2-d with ``matrix=True``.
    """
    names = [type(qi).__name__ for qi in model.q]
    args = ([sp.Symbol(n) for n in names], [sp.Symbol(n + "_dot") for n in names],
            [sp.Symbol(n + "_ddot") for n in names], [sp.Symbol(type(r).__name__) for r in model.inputs],
            [p.symbol for p in model.parameters])
    key = (id(model), sp.ImmutableMatrix(expr) if isinstance(expr, sp.MatrixBase) else expr)
    if key not in _LAMBDIFIED:   # the same M and forcing are evaluated by many tests
        _LAMBDIFIED[key] = sp.lambdify(args, cl.to_plain(expr), "numpy")
    f = _LAMBDIFIED[key]
    n, k = len(names), len(model.inputs)

    def call(q, qd=None, qdd=None, r=None, p=None):
        z = np.zeros(n)
        value = np.array(f(q, z if qd is None else qd, z if qdd is None else qdd,
                           np.zeros(k) if r is None else r, p), dtype=float)
        return value if matrix or value.ndim == 0 else value.reshape(-1)
    return call


def random_inertia(rng, mass, size):
    """Central inertia matrix of a random cloud of point masses: physical, all products non-zero."""
    w = rng.uniform(0.2, 1.0, 5)
    w *= mass / w.sum()
    r = rng.uniform(-0.5, 0.5, (5, 3)) * size * rng.uniform(0.2, 1.0, 3)
    r -= (w[:, None] * r).sum(0) / mass
    return sum(wk * (rk @ rk * np.eye(3) - np.outer(rk, rk)) for wk, rk in zip(w, r))
