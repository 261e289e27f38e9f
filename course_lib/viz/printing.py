"""Typeset equations the way they are written on paper: theta_dot as a dotted theta.

The course spells rates in two ways (:mod:`course_lib.symbols`): as functions of time,
``theta1(t).diff(t)``, and as plain symbols, ``theta1_dot``. SymPy's default LaTeX shows the
first as :math:`\\frac{d}{dt}\\theta_1(t)` and the second as :math:`\\theta_{1 dot}`.
:func:`latex` prints both as :math:`\\dot\\theta_1` (and ``_ddot`` as a double dot), and drops
the ``(t)`` of coordinates, as :func:`sympy.physics.vector.vlatex` does; :func:`init_printing`
makes it the notebook's LaTeX printer, so every expression a cell returns is shown that way.

Only the display changes: the expressions, their names and the text output stay as they are.
"""
from __future__ import annotations

import re

import sympy as sp
from sympy.physics.vector.printing import VectorLatexPrinter
from sympy.printing.conventions import split_super_sub
from sympy.printing.latex import translate

__all__ = ["latex", "init_printing", "CourseLatexPrinter"]

_RATE = re.compile(r"^(?P<base>.+?)_(?P<d>d{1,3})ot$")
_ACCENT = {1: r"\dot", 2: r"\ddot", 3: r"\dddot"}


class CourseLatexPrinter(VectorLatexPrinter):
    """SymPy's vector LaTeX printer, plus dotted plain-symbol rates (``theta1_dot``)."""

    def _print_Symbol(self, expr, style="plain"):
        m = _RATE.match(expr.name)
        if not m:
            return super()._print_Symbol(expr, style)
        name, supers, subs = split_super_sub(m.group("base"))
        out = f"{_ACCENT[len(m.group('d'))]}{{{translate(name)}}}"
        if subs:
            out += "_{" + " ".join(translate(s) for s in subs) + "}"
        if supers:
            out += "^{" + " ".join(translate(s) for s in supers) + "}"
        return out


def latex(expr, **settings) -> str:
    """LaTeX of ``expr`` with dotted rates and coordinates without ``(t)``.

    Examples
    --------
    >>> import sympy as sp
    >>> latex(sp.Symbol("theta1_dot")**2 * sp.Symbol("m1"))
    'm_{1} \\\\dot{\\\\theta}_{1}^{2}'
    >>> from sympy.physics.mechanics import dynamicsymbols
    >>> latex(dynamicsymbols("phi").diff())
    '\\\\dot{\\\\phi}'
    """
    return CourseLatexPrinter(settings).doprint(expr)


def init_printing(**settings) -> None:
    """Show every SymPy result of the notebook with :func:`latex` (call once, after the imports).

    Extra keyword arguments go to :func:`sympy.init_printing`.
    """
    settings.setdefault("use_latex", "mathjax")      # text/latex for MathJax, no PNG rendering
    sp.init_printing(latex_printer=latex, pretty_print=False, **settings)
