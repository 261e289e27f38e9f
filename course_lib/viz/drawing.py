"""Numeric positions of a model's named points, and a drawing of the mechanism.

:class:`Drawing` turns :attr:`Model.points <course_lib.models.Model.points>` (SymPy expressions in
the coordinates and parameters) into one NumPy function, compiled once per model, that gives every
point at many instants in one call; :meth:`Drawing.draw` puts the mechanism on matplotlib axes
(links as a polyline through the points, in the order the model lists them, which is the order
along a chain); :func:`sketch` makes the labelled drawing of a chain that the stages show
(lengths and centre-of-mass distances as dimension lines, centres of mass from the model's own
bodies, angles as arcs from their reference lines, relative or absolute). Spatial points are
projected on an inertial plane (``plane="xy"``, ``"xz"`` or ``"yz"``). Animations (:mod:`course_lib.viz.animation`) and the widgets redraw with it.

The points are a drawing aid, not dynamics: they are evaluated with :func:`sympy.lambdify`, which
is fast enough for a few hundred frames; the equations of motion go through
:mod:`course_lib.codegen`.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..symbols import to_plain

__all__ = ["Drawing", "drawing", "sketch", "Sketch"]

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()

#: Projections of spatial points onto the drawing plane: which inertial axes become (x, y).
_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _segments(names, segments):
    """The links to draw: the given point pairs (checked), default consecutive points."""
    segments = list(segments) if segments is not None else list(zip(names[:-1], names[1:], strict=True))
    unknown = {n for s in segments for n in s} - set(names)
    if unknown:
        raise ValueError(f"segments name unknown points {sorted(unknown)}; the points are "
                         f"{names}.")
    return segments


class Drawing:
    """The points of a planar model as numbers, and the mechanism drawn from them.

    Parameters
    ----------
    model : course_lib.models.Model
        A model whose points have two (x, y) or three (x, y, z) coordinates.
    segments : sequence of (str, str), optional
        Which points are joined by a link; default: the model's ``segments``, else consecutive
        points in the model's order.
    plane : {"xy", "xz", "yz"}
        The inertial plane the points are projected on (spatial models); "xy" for planar ones.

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
    >>> (np.round(xy["tip"], 3) + 0.0).tolist()
    [0.0, -0.4]
    """

    def __init__(self, model, *, segments=None, plane="xy"):
        points = model.points
        if not points:
            raise ValueError(f"{model.name} declares no points to draw.")
        dims = {len(v) for v in points.values()}
        if not dims <= {2, 3}:
            raise ValueError(f"{model.name}: points need 2 (x, y) or 3 (x, y, z) coordinates; "
                             f"its points have {sorted(dims)}.")
        if plane not in _PLANES:
            raise ValueError(f"plane must be one of {sorted(_PLANES)}, got {plane!r}.")
        axes = _PLANES[plane]
        if max(axes) >= min(dims):
            raise ValueError(f"{model.name} is planar (x, y); it has no {plane} projection. "
                             "Use plane='xy'.")
        self.model = model
        self.plane = plane
        self.names = list(points)
        self.segments = _segments(self.names, model.segments if segments is None else segments)
        q = [to_plain(qi) for qi in model.q]
        p = [par.symbol for par in model.parameters]
        exprs = [to_plain(sp.sympify(points[name][k])) for name in self.names for k in axes]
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


def drawing(model, plane="xy") -> Drawing:
    """The :class:`Drawing` of ``model`` on ``plane`` (compiled once per model object)."""
    per_model = _CACHE.setdefault(model, {})
    if plane not in per_model:
        per_model[plane] = Drawing(model, plane=plane)
    return per_model[plane]


@dataclass
class Sketch:
    """A labelled drawing made by :func:`sketch`.

    Attributes
    ----------
    ax : matplotlib.axes.Axes
        The axes it was drawn on.
    angles : dict of str to float
        Each drawn angle (its label's plain name, e.g. ``"theta2"``) and its value in rad, as
        measured on the drawing from its reference line.
    points : dict of str to ndarray, shape (2,)
        The model's points (joints, tip) where they were drawn.
    centres : dict of str to ndarray, shape (2,)
        The centres of mass ``G1``, ``G2``, ... where they were drawn.
    """

    ax: object
    angles: dict
    points: dict
    centres: dict


def _centres(model, q, p, axes):
    """Centre of mass of every body of ``model`` at ``q`` (from the System, not from the points)."""
    origin = model.system.fixed_point
    frame = model.system.frame
    basis = (frame.x, frame.y, frame.z)
    moving = [b for b in model.system.bodies if b.masscenter != origin]   # not the ground
    exprs = [[to_plain(b.masscenter.pos_from(origin).dot(basis[k])) for k in axes]
             for b in moving]
    qs = [to_plain(qi) for qi in model.q]
    f = sp.lambdify([qs, [par.symbol for par in model.parameters]], exprs, modules="numpy")
    values = np.asarray(f(list(q), list(p)), dtype=float)
    return {f"G{k + 1}": values[k] for k in range(len(exprs))}


def _dimension(ax, start, end, offset, text, color):
    """A dimension line parallel to start -> end, shifted by ``offset`` (m), labelled ``text``."""
    d = end - start
    n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-12)
    a, b = start + offset * n, end + offset * n
    for p0 in (start, end):
        ax.plot(*np.c_[p0 + 0.25 * offset * n, p0 + 1.2 * offset * n], color=color, lw=0.6)
    ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="<->", color=color, lw=0.8,
                                                   shrinkA=0, shrinkB=0))
    mid = (a + b) / 2 + 0.9 * abs(offset) * n * np.sign(offset)
    ax.text(*mid, text, color=color, ha="center", va="center", fontsize=11)


def _arc(ax, centre, radius, start, stop, text, color):
    """An arc with an arrowhead from the direction ``start`` to ``stop`` (rad, from +x)."""
    ts = np.linspace(start, stop, 40)
    xs, ys = centre[0] + radius * np.cos(ts), centre[1] + radius * np.sin(ts)
    ax.plot(xs[:-1], ys[:-1], color=color, lw=1.1)
    ax.annotate("", xy=(xs[-1], ys[-1]), xytext=(xs[-3], ys[-3]),
                arrowprops=dict(arrowstyle="-|>", color=color, lw=1.1, mutation_scale=9))
    mid = (start + stop) / 2
    ax.text(centre[0] + 1.35 * radius * np.cos(mid), centre[1] + 1.35 * radius * np.sin(mid),
            text, color=color, ha="center", va="center", fontsize=12)


def sketch(model, q=None, *, p=None, ax=None, angles=None, names=None, title=None) -> Sketch:
    """A labelled drawing of a chain mechanism, generated from the model.

    Every link is drawn between its joints, with its length ``L_i`` and the distance ``a_i`` of
    its centre of mass ``G_i`` as dimension lines, the centre of mass where the model's bodies
    put it, and each angle as an arc from its reference line: the downward vertical for an
    absolute angle, the extension of the previous link for a relative (joint) angle.

    Parameters
    ----------
    model : course_lib.models.Model
        A planar chain (its :attr:`~course_lib.models.Model.links` in order along the chain and
        its points: the pivot, then one point at the end of each link).
    q : array_like, shape (n,), optional
        The configuration drawn (the model's coordinates, rad); default 40 degrees for the first
        coordinate and 35 degrees more for each further link, which shows every angle.
    p : array_like or mapping, optional
        Parameter values (default the model's defaults).
    ax : matplotlib.axes.Axes, optional
    angles : {"relative", "absolute"}, optional
        Which angles to draw; default the model's own coordinates.
    names : sequence of str, optional
        The label of each angle (plain names such as ``"phi1"``, typeset as LaTeX); default the
        model's coordinate names when ``angles`` is the model's convention, else ``phi_i``
        (absolute) or ``theta_i`` (relative).
    title : str, optional

    Returns
    -------
    Sketch

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> model = cl.double_pendulum()
    >>> s = cl.viz.sketch(model, np.radians([30, 45]), angles="absolute")
    >>> {k: round(float(np.degrees(v)), 6) for k, v in s.angles.items()}
    {'phi1': 30.0, 'phi2': 75.0}
    >>> round(float(np.hypot(*s.centres["G1"])), 6) == model.defaults()["a1"]
    True
    """
    import matplotlib.pyplot as plt

    links = list(model.links)
    d = drawing(model)
    if not links or len(d.names) != len(links) + 1:
        raise ValueError(f"{model.name}: sketch draws chains (a pivot and one point at the end "
                         f"of each link); this model has {len(links)} links and the points "
                         f"{d.names}. Use Drawing.draw for other mechanisms.")
    own = model.options.get("angles", "relative")
    angles = own if angles is None else angles
    if angles not in ("relative", "absolute"):
        raise ValueError(f"angles must be 'relative' or 'absolute', got {angles!r}.")
    n = len(links)
    if q is None:
        rel = np.radians([40.0] + [35.0] * (n - 1))
        q = rel if own == "relative" else np.cumsum(rel)
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (n,):
        raise ValueError(f"q must have {n} coordinates for {model.name}, got {q.shape[0]}.")
    if names is None:
        if angles == own:
            names = [to_plain(qi).name for qi in model.q]
        else:
            names = [f"{'phi' if angles == 'absolute' else 'theta'}{i}" for i in range(1, n + 1)]
            if n == 1:
                names = [names[0][:-1]]
    if len(names) != n:
        raise ValueError(f"give one name per angle: {n} angles, {len(names)} names.")
    p = model.parameter_values(p) if (p is None or hasattr(p, "keys")) else np.asarray(p, float)

    pos = d.positions(q, p)
    joints = [np.asarray(pos[name], dtype=float) for name in d.names]
    centres = _centres(model, q, p, _PLANES[d.plane])
    if ax is None:
        _, ax = plt.subplots(figsize=(4.8, 4.8), layout="constrained")
    reach = d.extent(p)
    size = reach / 7.0                         # scale of arcs, offsets, markers
    ax.set_aspect("equal")
    ax.axis("off")
    # the ground: a hatched block above the pivot
    ax.fill_between([-size, size], [0.35 * size] * 2, [0.0] * 2, hatch="////", facecolor="none",
                    edgecolor="0.4", lw=0)
    ax.plot([-size, size], [0, 0], color="0.3", lw=1)

    drawn = {}
    absolute_dirs = []
    symbol = {par.symbol.name: par.symbol for par in model.parameters}
    for k, link in enumerate(links):
        start, end = joints[k], joints[k + 1]
        ax.plot(*np.c_[start, end], color="0.15", lw=5, solid_capstyle="round", zorder=2)
        ax.plot(*start, "o", ms=8, mfc="white", mec="0.15", mew=1.5, zorder=3)
        direction = np.arctan2(*(end - start)[::-1])        # from +x, rad
        absolute_dirs.append(direction)
        tex = (lambda s: f"${sp.latex(symbol.get(s.name, s))}$")
        if link.length is not None:
            _dimension(ax, start, end, 1.1 * size, tex(link.length), "C0")
        gname = f"G{k + 1}"
        if link.com is not None and gname in centres:
            G = centres[gname]
            _dimension(ax, start, G, -0.9 * size, tex(link.com), "C2")
            ax.plot(*G, "o", ms=10, mfc="white", mec="C3", mew=1.5, zorder=4)
            ax.plot(*G, "+", ms=10, color="C3", mew=1.5, zorder=5)
            label = "$G$" if n == 1 else f"$G_{{{k + 1}}}$"
            ax.text(G[0] + 0.35 * size, G[1] - 0.45 * size, label, color="C3", fontsize=11)
        # reference line and arc of this link's angle
        down = -np.pi / 2
        ref = down if (angles == "absolute" or k == 0) else absolute_dirs[k - 1]
        value = np.angle(np.exp(1j * (direction - ref)))     # wrapped to (-pi, pi]
        ref_end = start + 2.2 * size * np.array([np.cos(ref), np.sin(ref)])
        ax.plot(*np.c_[start, ref_end], "--", color="0.5", lw=0.9)
        radius = (1.5 + 0.4 * (k % 2)) * size
        _arc(ax, start, radius, ref, ref + value, f"${sp.latex(sp.Symbol(names[k]))}$", "C1")
        drawn[names[k]] = float(value)
    ax.plot(*joints[-1], "o", ms=5, color="0.15", zorder=3)
    for name, xy in zip(d.names[1:], joints[1:], strict=True):
        ax.text(xy[0] + 0.3 * size, xy[1] + 0.3 * size, name, fontsize=9, color="0.3")
    allxy = np.array(joints + list(centres.values()))
    lo, hi = allxy.min(axis=0) - 2.5 * size, allxy.max(axis=0) + 2.5 * size
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], max(hi[1], 0.8 * size))
    if title:
        ax.set_title(title, fontsize=10)
    return Sketch(ax=ax, angles=drawn, points=dict(zip(d.names, joints, strict=True)), centres=centres)
