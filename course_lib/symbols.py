"""Two spellings of the same equations: functions of time and plain symbols.

SymPy mechanics writes a coordinate as a function of time, ``theta1(t)``, with derivatives
``Derivative(theta1(t), t)``. On paper, and in most students' first SymPy cells, the same
quantities are plain symbols ``theta1``, ``theta1_dot``, ``theta1_ddot``. This module converts
between the two, one naming rule for the whole course:

=========================  =====================
function of time           plain symbol
=========================  =====================
``theta1(t)``              ``theta1``
``theta1(t).diff(t)``      ``theta1_dot``
``theta1(t).diff(t, 2)``   ``theta1_ddot``
``theta1(t).diff(t, 3)``   ``theta1_dddot``
=========================  =====================

Conversions use ``xreplace`` (exact, structural, no simplification), so they are cheap and never
change the form of an expression.
"""
from __future__ import annotations

import re

import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.physics.mechanics import dynamicsymbols

__all__ = ["t", "plain_name", "to_plain", "to_dynamic", "time_functions", "DOTS"]

t = dynamicsymbols._t
DOTS = {0: "", 1: "_dot", 2: "_ddot", 3: "_dddot"}
_SUFFIX = re.compile(r"^(?P<base>.+?)(?P<dots>_d+ot)$")


def plain_name(name: str, order: int = 0) -> str:
    """The plain-symbol name of the ``order``-th time derivative of ``name``."""
    if order not in DOTS:
        raise ValueError(f"derivatives of order {order} have no plain name (at most 3)")
    return name + DOTS[order]


def time_functions(expr) -> set:
    """The undefined functions of ``t`` (``theta1(t)``, ``tau(t)``) that ``expr`` contains."""
    expr = sp.sympify(expr)
    return {f for f in expr.atoms(AppliedUndef) if f.args == (t,)}


def _plain_map(expr):
    mapping = {}
    for d in expr.atoms(sp.Derivative):
        f = d.expr
        if isinstance(f, AppliedUndef) and f.args == (t,) and all(v == t for v, _ in d.variable_count):
            order = sum(c for _, c in d.variable_count)
            mapping[d] = sp.Symbol(plain_name(type(f).__name__, order))
    for f in time_functions(expr):
        mapping[f] = sp.Symbol(type(f).__name__)
    return mapping


def to_plain(expr):
    """Replace functions of time and their derivatives by plain symbols.

    Works on expressions, matrices and lists of them.

    Examples
    --------
    >>> from sympy.physics.mechanics import dynamicsymbols
    >>> th = dynamicsymbols("theta")
    >>> to_plain(th.diff() ** 2 + th.diff(t, 2) * sp.sin(th))
    theta_ddot*sin(theta) + theta_dot**2
    """
    if isinstance(expr, (list, tuple)):
        return type(expr)(to_plain(e) for e in expr)
    expr = sp.sympify(expr)
    mapping = _plain_map(expr)
    return expr.xreplace(mapping) if mapping else expr


def to_dynamic(expr, names):
    """Replace plain symbols ``x, x_dot, x_ddot`` by ``x(t)`` and its derivatives, for x in ``names``.

    ``names`` are the base names of the quantities that vary in time (coordinates and inputs);
    a plain symbol whose name is not one of them, or one of them with a dot suffix, is left alone.

    Examples
    --------
    >>> e = to_dynamic(sp.Symbol("theta_dot") * sp.Symbol("m"), ["theta"])
    >>> e
    m*Derivative(theta(t), t)
    """
    if isinstance(expr, (list, tuple)):
        return type(expr)(to_dynamic(e, names) for e in expr)
    expr = sp.sympify(expr)
    names = {n.name if isinstance(n, sp.Symbol) else
             (type(n).__name__ if isinstance(n, AppliedUndef) else str(n)) for n in names}
    order_of = {v: k for k, v in DOTS.items()}
    mapping = {}
    for s in expr.free_symbols:
        if not isinstance(s, sp.Symbol):
            continue
        base, order = s.name, 0
        m = _SUFFIX.match(s.name)
        if m and m.group("dots") in order_of:
            base, order = m.group("base"), order_of[m.group("dots")]
        if base in names:
            f = sp.Function(base)(t)
            mapping[s] = f.diff(t, order) if order else f
    return expr.xreplace(mapping) if mapping else expr
