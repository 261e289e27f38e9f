"""Numeric positions of a model's named points, and a drawing of the mechanism.

:class:`Drawing` turns :attr:`Model.points <course_lib.models.Model.points>` (SymPy expressions in
the coordinates and parameters) into one NumPy function, compiled once per model, that gives every
point at many instants in one call; :meth:`Drawing.draw` puts the mechanism on matplotlib axes
(links as a polyline through the points, in the order the model lists them, which is the order
along a chain). Animations (:mod:`course_lib.viz.animation`) and the widgets redraw with it.

The points are a drawing aid, not dynamics: they are evaluated with :func:`sympy.lambdify`, which
is fast enough for a few hundred frames; the equations of motion go through
:mod:`course_lib.codegen`.
"""
from __future__ import annotations

import weakref

import numpy as np
import sympy as sp

from ..symbols import to_plain

__all__ = ["Drawing", "drawing"]

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


class Drawing:
    """The points of a planar model as numbers, and the mechanism drawn from them.

    Parameters
    ----------
    model : course_lib.models.Model
        A planar model (points with two coordinates x, y).
    segments : sequence of (str, str), optional
        Which points are joined by a link; default: consecutive points in the model's order.

    Attributes
    ----------
    names : list of str
        Point names, in the model's order.
    segments : list of (str, str)

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> model = cl.single_pendulum()
    >>> d = Drawing(model)
    >>> xy = d.positions(np.array([0.0]), model.parameter_values(L=0.4))
    >>> np.round(xy["tip"], 3).tolist()
    [0.0, -0.4]
    """

    def __init__(self, model, *, segments=None):
        points = model.points
        if not points:
            raise ValueError(f"{model.name} declares no points to draw.")
        dims = {len(v) for v in points.values()}
        if dims != {2}:
            raise ValueError(f"{model.name}: only planar drawings (x, y) are supported; its points "
                             f"have {sorted(dims)} coordinates.")
        self.model = model
        self.names = list(points)
        self.segments = list(segments) if segments is not None else list(zip(self.names, self.names[1:]))
        unknown = {n for s in self.segments for n in s} - set(self.names)
        if unknown:
            raise ValueError(f"segments name unknown points {sorted(unknown)}; the points are "
                             f"{self.names}.")
        q = [to_plain(qi) for qi in model.q]
        p = [par.symbol for par in model.parameters]
        exprs = [to_plain(sp.sympify(c)) for name in self.names for c in points[name]]
        self._f = sp.lambdify([q, p], exprs, modules="numpy", cse=True)
        self.n_q = len(q)

    def positions(self, q, p) -> dict:
        """Every point at the coordinates ``q``.

        Parameters
        ----------
        q : array_like, shape (n_q,) or (n_q, n_t)
            Coordinates at one instant or at ``n_t`` instants.
        p : array_like
            The parameter vector (canonical order).

        Returns
        -------
        dict of str to ndarray, shape (2,) or (2, n_t)
        """
        q = np.asarray(q, dtype=float)
        if q.shape[0] != self.n_q:
            raise ValueError(f"q has {q.shape[0]} rows; {self.model.name} has {self.n_q} coordinates.")
        flat = self._f(list(q), list(np.asarray(p, dtype=float)))
        shape = q.shape[1:]
        vals = [np.broadcast_to(np.asarray(v, dtype=float), shape) for v in flat]
        return {name: np.stack([vals[2 * k], vals[2 * k + 1]]) for k, name in enumerate(self.names)}

    def extent(self, p) -> float:
        """A radius that contains the mechanism in any configuration (sum of segment lengths).

        Estimated from a few random configurations, so it also works for closed loops.
        """
        rng = np.random.default_rng(0)
        q = rng.uniform(-np.pi, np.pi, size=(self.n_q, 64))
        pos = self.positions(q, p)
        reach = max(float(np.max(np.hypot(*pos[n]))) for n in self.names)
        return 1.1 * reach if reach > 0 else 1.0

    def draw(self, ax, q, p, *, color="C0", label=None, lw=3.0):
        """Draw the mechanism at ``q`` on ``ax``; returns the matplotlib Line2D (links and joints)."""
        pos = self.positions(q, p)
        xs, ys = self._polyline(pos)
        (line,) = ax.plot(xs, ys, "-o", color=color, lw=lw, ms=4, label=label,
                          solid_capstyle="round")
        return line

    def _polyline(self, pos):
        xs, ys, last = [], [], None
        for a, b in self.segments:
            if a != last:
                if xs:  # a break in the polyline
                    xs.append(np.nan); ys.append(np.nan)
                xs.append(pos[a][0]); ys.append(pos[a][1])
            xs.append(pos[b][0]); ys.append(pos[b][1])
            last = b
        return np.array(xs, dtype=float), np.array(ys, dtype=float)

    def update(self, line, q, p):
        """Move a line made by :meth:`draw` to the coordinates ``q``."""
        line.set_data(*self._polyline(self.positions(q, p)))


def drawing(model) -> Drawing:
    """The :class:`Drawing` of ``model`` (compiled once per model object)."""
    if model not in _CACHE:
        _CACHE[model] = Drawing(model)
    return _CACHE[model]
