"""Turn whatever a student typed into a table of SymPy expressions, or a clear message why not.

A student's answer arrives as a SymPy ``Matrix``, an expression, a nested list, a numpy object
array, an equation, ``...`` (the exercise placeholder), a string, a bool from ``==``, ... This
module accepts every reasonable container (:func:`to_table`), shapes it for the question
(:func:`as_square`, :func:`as_vector`, :func:`as_scalar`) and, for anything it cannot accept,
raises :class:`AnswerError` carrying the status (``"unanswered"`` or ``"invalid"``) and a message
that says what is wrong and what to do. The checks catch it; nothing here reaches the student as a
traceback.

It also finds the symbols an answer uses that the question does not know, with a "did you mean"
built for the ways students misspell mechanics symbols (``l1`` for ``L1``, ``theta_1``,
``dtheta1``, ``theta1dot``, ``omega1``, Greek letters typed as Unicode): :func:`suggest`.

Symbols themselves are not rewritten here (no ``xreplace`` to plain names, which costs 0.1 s on a
4-link answer): :class:`~course_lib.check.evaluate.Program` reads them by name.
"""
from __future__ import annotations

import difflib
import numbers
import re
from dataclasses import dataclass

import numpy as np
import sympy as sp

__all__ = ["AnswerError", "Table", "to_table", "as_square", "as_vector", "as_scalar",
           "is_unanswered", "residual", "suggest", "unknown_message", "describe", "check_names",
           "is_eom", "is_equations", "eom_part"]


class AnswerError(Exception):
    """An answer that cannot be checked: ``status`` is ``"unanswered"`` or ``"invalid"``."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass
class Table:
    """An answer as a matrix of SymPy expressions.

    Attributes
    ----------
    shape : tuple of int
        ``(rows, cols)``; a single expression is ``(1, 1)``.
    entries : list of sympy.Expr
        Row-major.
    scalar : bool
        True when the answer was a single expression, not a container.
    container : str
        What the student gave, in words (for messages).
    """

    shape: tuple
    entries: list
    scalar: bool
    container: str

    def entry(self, i, j=0):
        return self.entries[i * self.shape[1] + j]


def describe(x) -> str:
    """What an object is, in a student's words: ``"a 2x1 SymPy Matrix"``, ``"text (a str)"``."""
    if isinstance(x, sp.MatrixBase):
        return f"a {x.shape[0]}x{x.shape[1]} SymPy Matrix"
    if isinstance(x, np.ndarray):
        return f"a numpy array of shape {x.shape}"
    if isinstance(x, (list, tuple)):
        return f"a {type(x).__name__} of {len(x)} item{'s' if len(x) != 1 else ''}"
    if isinstance(x, str):
        return "text (a str)"
    if isinstance(x, (bool, sp.logic.boolalg.BooleanAtom)):
        return f"the truth value {x}"
    if isinstance(x, sp.Expr):
        return "a SymPy expression"
    return f"a {type(x).__name__}"


def is_unanswered(x) -> bool:
    """``...`` or None, also inside a container (every entry still a placeholder)."""
    if x is Ellipsis or x is None:
        return True
    if isinstance(x, (list, tuple)) and x:
        return all(is_unanswered(item) for item in x)
    if isinstance(x, np.ndarray) and x.dtype == object and x.size:
        return all(is_unanswered(item) for item in x.ravel())
    return False


def _has_placeholder(x) -> bool:
    if x is Ellipsis or x is None:
        return True
    if isinstance(x, (list, tuple)):
        return any(_has_placeholder(item) for item in x)
    if isinstance(x, np.ndarray) and x.dtype == object:
        return any(_has_placeholder(item) for item in x.ravel())
    return False


def is_eom(x) -> bool:
    """Whether ``x`` is an equations-of-motion object (``cl.lagrange``'s result, ``model.eom``)."""
    return all(hasattr(x, a) for a in ("mass_matrix", "forcing", "udot", "q")) and \
        not isinstance(x, sp.Basic)


def is_equations(x) -> bool:
    """Whether ``x`` is written as equations: ``Eq``, a matrix ``Eq`` or a list of ``Eq``."""
    if isinstance(x, sp.Equality):
        return True
    return isinstance(x, (list, tuple)) and bool(x) and all(isinstance(i, sp.Equality) for i in x)


def _coordinate_name(q) -> str:
    return type(q).__name__ if isinstance(q, sp.core.function.AppliedUndef) else str(q)


def eom_part(eom, part: str, q_names):
    """``eom.<part>`` with rows and columns in the order of the coordinates ``q_names``.

    ``cl.lagrange(T, V, ["theta2", "theta1"])`` is the same physics as the model's equations
    with the coordinates in another order; its mass matrix, forcing, ... are read in the
    question's order, so that it is judged the same as the equations themselves (which are
    compared by name, in any order).

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> model = cl.double_pendulum()
    >>> T, V = model.kinetic_energy, model.potential_energy
    >>> swapped = cl.lagrange(T, V, ["theta2", "theta1"])
    >>> in_order = cl.lagrange(T, V, ["theta1", "theta2"])
    >>> eom_part(swapped, "mass_matrix", ["theta1", "theta2"]) == in_order.mass_matrix
    True
    """
    value = getattr(eom, part, None)
    if value is None:
        return None
    try:
        names = [_coordinate_name(q) for q in eom.q]
    except TypeError:
        return value
    if names == list(q_names) or sorted(names) != sorted(q_names) or \
            not isinstance(value, sp.MatrixBase):
        return value
    order = [names.index(q) for q in q_names]
    if value.shape == (len(names), len(names)):
        return value.extract(order, order)
    if value.shape == (len(names), 1):
        return value.extract(order, [0])
    return value


def residual(eq):
    """``lhs - rhs`` of an equation (also of a matrix equation)."""
    lhs, rhs = eq.lhs, eq.rhs
    if isinstance(lhs, sp.MatrixBase) or isinstance(rhs, sp.MatrixBase):
        lhs = lhs if isinstance(lhs, sp.MatrixBase) else sp.Matrix([lhs])
        rhs = rhs if isinstance(rhs, sp.MatrixBase) else sp.Matrix([rhs])
        if lhs.shape != rhs.shape:
            raise AnswerError("invalid", f"the two sides of your equation have different shapes "
                                         f"({lhs.shape[0]}x{lhs.shape[1]} and "
                                         f"{rhs.shape[0]}x{rhs.shape[1]}).")
        return lhs - rhs
    return lhs - rhs


def _scalar(x, where):
    """One entry as a SymPy expression (numbers included), or AnswerError."""
    if x is Ellipsis or x is None:
        raise AnswerError("unanswered", f"{where} is still `...`: fill it in.")
    if isinstance(x, (bool, np.bool_, sp.logic.boolalg.BooleanAtom)):
        raise AnswerError("invalid", f"{where} is the truth value {x}, not an expression. Did you "
                                     "write `==` (which compares) where you meant to build the "
                                     "expression?")
    if isinstance(x, str):
        raise AnswerError("invalid", f"{where} is text ({x[:40]!r}); write it as a SymPy "
                                     "expression (e.g. m*L**2/3), not as a string.")
    if isinstance(x, sp.Equality):
        raise AnswerError("invalid", f"{where} is an equation ({str(x)[:60]}); give the "
                                     "expression itself.")
    if isinstance(x, sp.Expr):
        return x
    if isinstance(x, sp.Poly):
        return x.as_expr()
    if isinstance(x, (numbers.Number, np.number)):
        try:
            return sp.sympify(x, strict=True)
        except (sp.SympifyError, TypeError):
            pass
    if isinstance(x, sp.Basic):
        raise AnswerError("invalid", f"{where} is {describe(x)} ({str(x)[:40]}), not a "
                                     "mathematical expression.")
    raise AnswerError("invalid", f"{where} is {describe(x)}, not a SymPy expression or a number.")


def _rows_of(x):
    """A list/array/Matrix as a list of rows (lists), or None if it is not a container."""
    if isinstance(x, sp.MatrixBase):
        return [list(x.row(i)) for i in range(x.rows)], x.cols == 1 or x.rows == 1
    if isinstance(x, np.ndarray):
        if x.ndim == 0:
            return None
        if x.ndim > 2:
            raise AnswerError("invalid", f"your answer is a numpy array with {x.ndim} dimensions; "
                                         "give a vector or a matrix.")
        items = x.tolist()
        return ([row for row in items] if x.ndim == 2 else [[v] for v in items]), x.ndim == 1
    if isinstance(x, sp.NDimArray):
        if x.rank() > 2:
            raise AnswerError("invalid", f"your answer is a SymPy array of rank {x.rank()}; give a "
                                         "vector or a matrix.")
        items = x.tolist()
        return ([list(r) for r in items] if x.rank() == 2 else [[v] for v in items]), x.rank() == 1
    if isinstance(x, (list, tuple)):
        if not x:
            raise AnswerError("invalid", "your answer is an empty list.")
        rows = []
        nested = [isinstance(item, (list, tuple, np.ndarray, sp.MatrixBase)) for item in x]
        if not any(nested):
            return [[item] for item in x], True
        if not all(nested):
            raise AnswerError("invalid", "your list mixes rows (lists) and single entries; give "
                                         "either a flat list or a list of rows of equal length.")
        for item in x:
            if isinstance(item, sp.MatrixBase):
                if min(item.shape) > 1:
                    raise AnswerError("invalid", "your list holds matrices; give a list of rows "
                                                 "or a single Matrix.")
                rows.append(list(item))
            elif isinstance(item, np.ndarray):
                if item.ndim != 1:
                    raise AnswerError("invalid", "your list holds arrays of more than one "
                                                 "dimension; give a list of rows.")
                rows.append(item.tolist())
            else:
                if any(isinstance(v, (list, tuple, np.ndarray, sp.MatrixBase)) for v in item):
                    raise AnswerError("invalid", "your list is nested three levels deep; a "
                                                 "matrix is a list of rows, each a list of "
                                                 "entries.")
                rows.append(list(item))
        lengths = sorted({len(r) for r in rows})
        if len(lengths) > 1:
            raise AnswerError("invalid", f"the rows of your matrix have different lengths "
                                         f"({', '.join(str(len(r)) for r in rows)}); every row "
                                         "needs the same number of entries.")
        return rows, False
    return None


def to_table(x, what: str = "your answer") -> Table:
    """Any accepted answer as a :class:`Table`; :class:`AnswerError` otherwise.

    Accepted: SymPy expressions and numbers (a 1x1 table), SymPy matrices and arrays, numpy
    arrays (object or numeric), nested lists/tuples, an equation ``Eq(M, ...)`` whose left side is
    a bare symbol (its right side is taken).

    Examples
    --------
    >>> import sympy as sp, numpy as np
    >>> m, L = sp.symbols("m L")
    >>> to_table([[m * L**2, 0], [0, m]]).shape
    (2, 2)
    >>> to_table(np.array([m, 0.5 * L], dtype=object)).shape
    (2, 1)
    >>> to_table(...)
    Traceback (most recent call last):
    ...
    course_lib.check.normalize.AnswerError: not answered yet: replace `...` by your answer.
    """
    if is_unanswered(x):
        raise AnswerError("unanswered", "not answered yet: replace `...` by your answer.")
    if isinstance(x, sp.Poly):
        x = x.as_expr()
    if isinstance(x, sp.Equality):
        if isinstance(x.lhs, (sp.Symbol, sp.MatrixSymbol)) or isinstance(x.lhs, sp.Function):
            x = x.rhs
        else:
            raise AnswerError("invalid", f"{what} is an equation; give the expression itself "
                                         "(e.g. the right-hand side).")
    if isinstance(x, sp.MatrixExpr) and not isinstance(x, sp.MatrixBase):
        if x.atoms(sp.MatrixSymbol):
            raise AnswerError("invalid", f"{what} is a symbolic matrix ({x}), not a matrix of "
                                         "explicit entries; build it with sp.Matrix([...]).")
        try:
            x = x.as_explicit()
        except Exception:  # noqa: BLE001
            raise AnswerError("invalid", f"{what} is a symbolic matrix ({x}), not a matrix of "
                                         "explicit entries; build it with sp.Matrix([...]).") \
                from None
    if isinstance(x, (dict, set, frozenset)):
        raise AnswerError("invalid", f"{what} is {describe(x)}; give a SymPy Matrix or "
                                     "expression.")
    if type(x).__name__ == "Vector" and hasattr(x, "to_matrix"):
        raise AnswerError("invalid", f"{what} is a mechanics Vector; give its components, e.g. "
                                     "`v.to_matrix(N)`.")
    if callable(x) and not isinstance(x, sp.Basic):
        raise AnswerError("invalid", f"{what} is a function ({getattr(x, '__name__', x)!s}); "
                                     "call it and give its result.")
    rows = _rows_of(x)
    if rows is None:
        return Table((1, 1), [_scalar(x, what)], True, describe(x))
    rows, flat = rows
    if _has_placeholder([v for r in rows for v in r]):
        missing = [f"[{i}, {j}]" if len(rows[0]) > 1 else f"[{i}]"
                   for i, r in enumerate(rows) for j, v in enumerate(r)
                   if v is Ellipsis or v is None]
        raise AnswerError("unanswered", f"not answered yet: entries {', '.join(missing)} are "
                                        "still `...`.")
    entries = []
    for i, r in enumerate(rows):
        for j, v in enumerate(r):
            where = f"entry [{i}, {j}]" if len(r) > 1 else f"entry [{i}]"
            entries.append(_scalar(v, where))
    return Table((len(rows), len(rows[0])), entries, False, describe(x))


def _size(shape):
    return f"{shape[0]}x{shape[1]}"


def as_square(table: Table, n: int, *, name: str = "the matrix", coordinates: str = "") -> Table:
    """``table`` as an n x n matrix (a single expression is accepted when n == 1)."""
    if table.shape == (n, n):
        return table
    if table.shape[0] != table.shape[1]:
        raise AnswerError("invalid", f"{name} must be square ({n}x{n}, one row and one column per "
                                     f"coordinate{coordinates}); yours is "
                                     f"{_size(table.shape)}.")
    raise AnswerError("invalid", f"{name} must be {n}x{n}, one row and one column per coordinate"
                                 f"{coordinates}; yours is {_size(table.shape)}.")


def as_vector(table: Table, n: int, *, name: str = "the vector", coordinates: str = "") -> Table:
    """``table`` as a column of n entries (row vectors and flat lists are accepted)."""
    if table.shape == (n, 1):
        return table
    if table.shape == (1, n):
        return Table((n, 1), table.entries, table.scalar, table.container)
    if min(table.shape) > 1:
        raise AnswerError("invalid", f"{name} is a column of {n} entries, one per equation"
                                     f"{coordinates}; yours is a {_size(table.shape)} matrix.")
    raise AnswerError("invalid", f"{name} needs {n} entries, one per equation{coordinates}; "
                                 f"yours has {max(table.shape)}.")


def as_scalar(table: Table, *, name: str = "the answer") -> Table:
    """``table`` as a single expression (a 1x1 matrix is accepted)."""
    if table.shape == (1, 1):
        return table
    raise AnswerError("invalid", f"{name} is a single expression (a scalar); yours is "
                                 f"{table.container}.")


# --- unknown symbols and "did you mean" -------------------------------------------------------
_GREEK = {"θ": "theta", "ϑ": "theta", "φ": "phi", "ϕ": "phi", "ψ": "psi", "α": "alpha",
          "β": "beta", "γ": "gamma", "τ": "tau", "ω": "omega", "ℓ": "l", "λ": "lambda",
          "μ": "mu", "ρ": "rho", "δ": "delta", "ξ": "xi", "η": "eta", "χ": "chi", "Θ": "theta",
          "Φ": "phi", "Ψ": "psi", "Ω": "omega", "ḟ": "f"}
_SUFFIXES = (("dddot", 3), ("ddot", 2), ("dot", 1), ("dd", 2), ("d", 1), ("p", 1))


def _canon(name: str, rate_bases=()):
    """(letters, digits, derivative order) of a name, the way students vary it."""
    s = "".join(_GREEK.get(c, c) for c in name)
    order = s.count("'") + s.count("\u0307") * 1
    s = s.replace("'", "").replace("\u0307", "")
    s = re.sub(r"[_\s{}\\^]", "", s).lower()
    bases = {b.lower() for b in rate_bases}
    for suffix, k in _SUFFIXES:
        if s.endswith(suffix) and len(s) > len(suffix):
            rest = s[: -len(suffix)]
            if suffix in ("dot", "ddot", "dddot") or rest[-1].isdigit() or rest in bases:
                s, order = rest, order + k
                break
    m = re.match(r"^(d{1,2})([a-z]+\d*)$", s)
    if m and re.sub(r"\d", "", m.group(2)) in bases:
        s, order = m.group(2), order + len(m.group(1))
    letters = re.sub(r"\d", "", s)
    digits = re.sub(r"\D", "", s)
    if letters in ("th", "tht") and "theta" in bases:
        letters = "theta"
    if letters in ("omega", "w") and "theta" in bases:
        letters, order = "theta", order + 1
    return letters, digits, order


def suggest(name: str, allowed, *, rate_bases=(), context=()) -> str | None:
    """The allowed name a student most probably meant by ``name``, or None.

    A name without the link number the model gives it (``m`` where the model has ``m1`` and
    ``m2``) is taken as the same quantity of one link: the link whose other symbols the answer
    uses (``context``), else the first link, rather than whichever name is closest in spelling.

    Examples
    --------
    >>> allowed = ["m1", "L1", "theta1", "theta1_dot", "theta1_ddot"]
    >>> suggest("l1", allowed), suggest("dtheta1", allowed, rate_bases=["theta"])
    ('L1', 'theta1_dot')
    >>> suggest("omega1", allowed, rate_bases=["theta"]), suggest("θ1", allowed)
    ('theta1_dot', 'theta1')
    >>> links = ["m1", "m2", "a1", "a2", "I1", "I2"]
    >>> suggest("m", links), suggest("m", links, context=["a2", "I2"])
    ('m1', 'm2')
    """
    allowed = list(allowed)
    lower = {a.lower(): a for a in allowed}
    if name.lower() in lower:
        return lower[name.lower()]
    key = _canon(name, rate_bases)
    for a in allowed:
        if _canon(a, rate_bases) == key:
            return a
    if not key[1]:  # no link number: the same quantity of one of the links
        same = [a for a in allowed if _canon(a, rate_bases)[::2] == key[::2]
                and _canon(a, rate_bases)[1]]
        if same:
            used = [_canon(c, rate_bases)[1] for c in context]
            return min(same, key=lambda a: (-used.count(_canon(a, rate_bases)[1]),
                                            int(_canon(a, rate_bases)[1]), a))
    close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
    if close:
        return close[0]
    close = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=0.6)
    return lower[close[0]] if close else None


def unknown_message(unknown, allowed, *, where="this model", listing="", rate_bases=(),
                    context=(), descriptions=None) -> str:
    """The message for symbols an answer uses that the question does not have.

    ``context``: the known names the answer uses (they say which link an unnumbered name is
    about); ``descriptions``: what each allowed name is (``"mass of link 1"``), told with the
    guess.
    """
    parts = []
    descriptions = descriptions or {}
    for name in sorted(unknown):
        guess = suggest(name, allowed, rate_bases=rate_bases, context=context)
        text = f"`{name}` is not a symbol of {where}"
        text += f"; did you mean `{guess}`?" if guess else "."
        if guess and descriptions.get(guess):
            text += f" (`{guess}` is the {descriptions[guess].split(' (')[0]}.)"
        parts.append(text)
    message = " ".join(parts)
    return message + (f" {listing}" if listing else "")


def _listing(ref) -> str:
    params = ", ".join(ref.parameters)
    text = f"Its symbols are {params}; coordinates {', '.join(ref.q)}"
    text += f" with rates {', '.join(ref.rates)} and accelerations {', '.join(ref.accelerations)}"
    if ref.inputs:
        text += f"; inputs {', '.join(ref.inputs)}"
    return text + "."


_PLURAL = {"mass": "the masses", "inertia": "the moments of inertia",
           "com": "the distances to the centres of mass", "length": "the lengths",
           "friction": "the friction coefficients", "motor": "the motor constants",
           "coordinate": "the coordinates", "rate": "the rates"}


def _indexed(name, allowed, roles):
    """``m`` for a model with ``m1, m2``: the indexed names of the same role, or None."""
    same = sorted(a for a in allowed if re.fullmatch(re.escape(name) + r"_?\d+", a))
    kinds = {roles.get(a) for a in same}
    if len(same) < 2 or len(kinds) != 1:
        return None
    role = kinds.pop()
    what = f" ({_PLURAL.get(role, role)})" if role else ""
    return (f"`{name}` is not a symbol of this model, which has one for each link: "
            f"{', '.join(f'`{a}`' for a in same)}{what}; write the one you mean.")


def _likely_member(name, allowed, context, descriptions, bases):
    """" The rest of your answer is about link 2: probably `m2` (...)." when it says so."""
    digits = [re.sub(r"\D", "", c) for c in context]
    digits = [d for d in digits if d]
    if not digits:
        return ""
    guess = suggest(name, allowed, rate_bases=bases, context=context)
    link = re.sub(r"\D", "", guess or "")
    if not link or digits.count(link) * 2 <= len(digits):
        return ""  # the answer's other symbols do not point to one link
    what = descriptions.get(guess, "").split(" (")[0]
    return (f" The rest of your answer is about link {link}: probably `{guess}`"
            + (f" (the {what})." if what else "."))


def check_names(prog, ref):
    """AnswerError for names the model (``ref``, a check reference) does not have.

    "Did you mean" goes by spelling, and a bare name of an indexed family (``m`` where the model
    has ``m1, m2``) lists the family rather than guessing one of its members.
    """
    unknown = prog.names - ref.names
    explain = getattr(ref, "unknown_names_text", None)  # a reference's own word on some names
    text = explain(unknown) if unknown and explain is not None else None
    if text:
        raise AnswerError("invalid", text)
    if unknown:
        allowed = sorted(ref.names - {"t"})
        bases = {q.rstrip("0123456789") for q in ref.q}
        roles = {p.name: p.role for p in getattr(ref.model, "parameters", ())
                 if getattr(p, "role", None)}
        roles.update({q: "coordinate" for q in ref.q})
        roles.update({r: "rate" for r in ref.rates})
        descriptions = {p.name: p.description for p in getattr(ref.model, "parameters", ())
                        if getattr(p, "description", None)}
        context = sorted(prog.names & ref.names)
        family = [text + _likely_member(n, allowed, context, descriptions, bases)
                  for n, text in ((n, _indexed(n, allowed, roles)) for n in sorted(unknown))
                  if text]
        rest = {n for n in unknown if not _indexed(n, allowed, roles)}
        parts = family + ([unknown_message(rest, allowed, where="this model", rate_bases=bases,
                                           context=context, descriptions=descriptions)]
                          if rest else [])
        raise AnswerError("invalid", " ".join(parts) + f" {_listing(ref)}")
