"""Drawings and animations of spatial mechanisms (the Furuta pendulum) in three dimensions.

:class:`Spatial` evaluates a model's 3-D points (``model.points``, each ``(x, y, z)`` in the
inertial frame) with one :func:`sympy.lambdify` per model; :func:`draw3d` makes the labelled
picture of one configuration and :func:`animate3d` the animation along one or several
simulation results. Both use matplotlib's ``mplot3d`` axes, with equal scales on the three axes
(so a rod keeps its length whatever the view), the vertical through the first point dashed (the
motor axis of the Furuta pendulum), the inertial triad, and the mechanism's shadow on the floor
(its projection on the lowest plane it can reach), which is what makes the depth readable on a
flat picture.

The animation follows :func:`course_lib.viz.animate`: evenly spaced frames, a trace through every
sample of the run (smooth however few frames), several runs overlaid in different colours,
HTML from ``to_jshtml`` with palette PNG frames and Unicode player buttons (nothing is fetched
from the network when the notebook is viewed); the defaults give a 420 px wide picture.

Written here rather than taken from a library because the points are the model's own SymPy
expressions and the animation must be stored in the notebook as self-contained HTML; matplotlib
does the rendering.
"""
from __future__ import annotations

import weakref

import numpy as np
import sympy as sp
from matplotlib.figure import Figure

from ..symbols import to_plain
from .animation import _param_vectors, _player, _runs, _timeline
from .drawing import _segments

__all__ = ["Spatial", "spatial", "draw3d", "animate3d"]

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


class Spatial:
    """The 3-D points of a model as numbers, and the mechanism drawn from them on 3-D axes.

    Parameters
    ----------
    model : course_lib.models.Model
        A model whose points have three coordinates (x, y, z) in the inertial frame.
    segments : sequence of (str, str), optional
        Which points a link joins; default: the model's ``segments``, else consecutive points
        in the model's order.

    Attributes
    ----------
    names : list of str
        Point names, in the model's order.
    segments : list of (str, str)

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> model = cl.furuta_pendulum()
    >>> s = Spatial(model)
    >>> p = model.parameter_values(L1=0.1, L2=0.2)
    >>> (np.round(s.positions([0.0, np.pi], p)["tip"], 3) + 0.0).tolist()   # upright, arm along x
    [0.1, 0.0, 0.2]
    """

    def __init__(self, model, *, segments=None):
        points = model.points
        if not points:
            raise ValueError(f"{model.name} declares no points to draw.")
        dims = {len(v) for v in points.values()}
        if dims != {3}:
            raise ValueError(f"{model.name}: a 3-D drawing needs points with three coordinates "
                             f"(x, y, z); its points have {sorted(dims)}. Draw a planar model "
                             "with cl.viz.sketch or cl.viz.animate.")
        self.model = model
        self.names = list(points)
        self.segments = _segments(self.names, model.segments if segments is None else segments)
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
        p : array_like
            The parameter vector (canonical order).

        Returns
        -------
        dict of str to ndarray, shape (3,) or (3, n_t)
        """
        q = np.asarray(q, dtype=float)
        if q.shape[0] != self.n_q:
            raise ValueError(f"q has {q.shape[0]} rows; {self.model.name} has {self.n_q} "
                             "coordinates.")
        flat = self._f(list(q), list(np.asarray(p, dtype=float)))
        vals = [np.broadcast_to(np.asarray(v, dtype=float), q.shape[1:]) for v in flat]
        return {name: np.stack(vals[3 * k: 3 * k + 3]) for k, name in enumerate(self.names)}

    def extent(self, p) -> float:
        """A radius about the origin that contains the mechanism in any configuration."""
        rng = np.random.default_rng(0)
        pos = self.positions(rng.uniform(-np.pi, np.pi, size=(self.n_q, 64)), p)
        reach = max(float(np.max(np.linalg.norm(pos[n], axis=0))) for n in self.names)
        return 1.1 * reach if reach > 0 else 1.0

    def _polyline(self, pos):
        xyz, last = [], None
        for a, b in self.segments:
            if a != last:
                if xyz:
                    xyz.append(np.full(3, np.nan))
                xyz.append(pos[a])
            xyz.append(pos[b])
            last = b
        return np.array(xyz, dtype=float).T

    def draw(self, ax, q, p, *, color="C0", label=None, lw=3.0, floor=None):
        """Draw the mechanism at ``q`` on 3-D axes; returns (links, shadow) artists.

        ``floor`` is the height of the plane the shadow is drawn on (None: no shadow).
        """
        x, y, z = self._polyline(self.positions(q, p))
        (line,) = ax.plot(x, y, z, "-o", color=color, lw=lw, ms=4, label=label,
                          solid_capstyle="round")
        shadow = None
        if floor is not None:
            (shadow,) = ax.plot(x, y, np.full_like(z, floor), "-", color="0.6", lw=lw * 0.7,
                                alpha=0.6)
        return line, shadow

    def update(self, artists, q, p, *, floor=None):
        """Move the artists of :meth:`draw` to the configuration ``q``."""
        line, shadow = artists
        x, y, z = self._polyline(self.positions(q, p))
        line.set_data_3d(x, y, z)
        if shadow is not None:
            shadow.set_data_3d(x, y, np.full_like(z, floor))


def spatial(model) -> Spatial:
    """The :class:`Spatial` of a model, built once per model (its lambdified points are cached).

    Examples
    --------
    >>> import course_lib as cl
    >>> model = cl.furuta_pendulum()
    >>> spatial(model) is spatial(model), spatial(model).names
    (True, ['O', 'P', 'tip'])
    """
    s = _CACHE.get(model)
    if s is None:
        s = _CACHE[model] = Spatial(model)
    return s


def _axes(fig, reach, *, elev, azim, rect):
    ax = fig.add_axes(rect, projection="3d")
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_zlim(-reach, reach)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x (m)", fontsize=8, labelpad=-6)
    ax.set_ylabel("y (m)", fontsize=8, labelpad=-6)
    ax.set_zlabel("z (m)", fontsize=8, labelpad=-6)
    ax.tick_params(labelsize=6, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):   # white panes, light grid: light frames
        axis.set_pane_color((1.0, 1.0, 1.0, 0.0))
        axis._axinfo["grid"].update(color=(0.85, 0.85, 0.85, 1.0), linewidth=0.5)
    return ax


def _scenery(ax, base, reach):
    """The vertical through the base point (motor axis) and the inertial triad at the origin."""
    ax.plot([base[0]] * 2, [base[1]] * 2, [-reach, reach], "k--", lw=0.8)
    s = 0.35 * reach
    for k, (name, color) in enumerate((("N.x", "C3"), ("N.y", "C2"), ("N.z", "0.3"))):
        e = np.zeros(3)
        e[k] = s
        ax.quiver(0, 0, 0, *e, color=color, lw=1.0, arrow_length_ratio=0.15)
        ax.text(*(1.12 * e), name, color=color, fontsize=8)


def _parameters(model, p):
    return _param_vectors(model, p, 1)[0]


def draw3d(model, q, *, p=None, labels=True, color="C0", size=5.0, dpi=84, elev=22.0,
           azim=-58.0, title=None):
    """The labelled 3-D drawing of a spatial mechanism in one configuration.

    Parameters
    ----------
    model : course_lib.models.Model
        A model with 3-D points (e.g. :func:`course_lib.furuta_pendulum`).
    q : array_like, shape (n_q,)
        The coordinates to draw.
    p : array_like or mapping, optional
        Parameter vector or name -> value (default the model's defaults).
    labels : bool
        Name every point (``O`` the motor axis, ``P`` the pivot, ``tip``).
    color : str
    size, dpi : float
        Figure size in inches (square) and resolution; the default is 420 px wide.
    elev, azim : float
        The view (degrees), as :meth:`mpl_toolkits.mplot3d.axes3d.Axes3D.view_init`.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> fig = draw3d(cl.furuta_pendulum(), [0.4, 2.6])
    >>> [round(v) for v in fig.get_size_inches() * fig.dpi]
    [420, 420]
    """
    s = spatial(model)
    pv = _parameters(model, p)
    q = np.asarray(q, dtype=float)
    if q.shape != (s.n_q,):
        raise ValueError(f"q must hold the {s.n_q} coordinates of {model.name} "
                         f"({', '.join(str(to_plain(c)) for c in model.q)}), got shape {q.shape}.")
    reach = s.extent(pv)
    fig = Figure(figsize=(size, size), dpi=dpi)
    ax = _axes(fig, reach, elev=elev, azim=azim,
               rect=[0.0, 0.0, 1.0, 1.0] if title is None else [0.0, 0.0, 1.0, 0.92])
    if title:
        fig.suptitle(title, fontsize=9)
    pos = s.positions(q, pv)
    _scenery(ax, pos[s.names[0]], reach)
    s.draw(ax, q, pv, color=color, floor=-reach)
    if labels:
        for name in s.names:
            ax.text(*pos[name], f"  {name}", fontsize=9)
    return fig


def animate3d(model, results, *, p=None, labels=None, frames=40, t_span=None, trace="tip",
              size=5.0, dpi=84, speed=1.0, elev=22.0, azim=-58.0, title=None, as_html=True):
    """Animate a spatial mechanism in 3-D along one or several simulation results.

    Parameters
    ----------
    model : course_lib.models.Model
        A model with 3-D points.
    results : SimulationResult or sequence of SimulationResult
        Runs of that model (fields ``t``, ``q`` of shape (samples, coordinates), ``p``).
    p : array_like or mapping or sequence of them, optional
        Parameters of each run; default the ones each result records, else the defaults.
    labels : sequence of str, optional
        One legend label per run.
    frames : int
        Number of frames, evenly spaced in time (2 to :data:`~course_lib.viz.animation.MAX_FRAMES`).
    t_span : (float, float), optional
        The part of the runs to show (default all the time they share).
    trace : str or None
        The point whose path is drawn (default the tip); None for no trace.
    size, dpi : float
        Figure size (inches, square) and resolution; the default is 420 px wide.
    speed : float
        Playback speed relative to real time.
    elev, azim : float
        The view (degrees).
    title : str, optional
    as_html : bool
        Return ``IPython.display.HTML`` (default) or the ``FuncAnimation``.

    Returns
    -------
    IPython.display.HTML or matplotlib.animation.FuncAnimation

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 1, 21)
    >>> run = SimpleNamespace(t=t, q=np.column_stack([t, np.pi - 0.3 * np.cos(4 * t)]))
    >>> html = animate3d(cl.furuta_pendulum(), run, frames=4).data
    >>> html.count("data:image/png"), "font-awesome" in html
    (4, False)
    """
    runs = _runs(results, frames, labels)
    s = spatial(model)
    if trace is not None and trace not in s.names:
        raise ValueError(f"no point {trace!r} to trace; the points are {s.names}.")
    for k, r in enumerate(runs):
        width = np.asarray(r.q).reshape(len(r.t), -1).shape[1]
        if width != s.n_q:
            raise ValueError(f"result {k} has {width} coordinates per sample; {model.name} has "
                             f"{s.n_q}. Animate a run of this model.")
    if p is None:
        p = [getattr(r, "p", None) for r in runs]
    ps = _param_vectors(model, p, len(runs))
    times, qs, dense_qs, upto = _timeline(runs, frames, t_span)
    paths = [s.positions(dq, pi)[trace] for dq, pi in zip(dense_qs, ps, strict=True)] \
        if trace is not None else []
    reach = max(s.extent(pi) for pi in ps)

    fig = Figure(figsize=(size, size), dpi=dpi)
    ax = _axes(fig, reach, elev=elev, azim=azim,
               rect=[0.0, 0.0, 1.0, 1.0] if title is None else [0.0, 0.0, 1.0, 0.92])
    if title:
        fig.suptitle(title, fontsize=9)
    _scenery(ax, s.positions(qs[0][:, 0], ps[0])[s.names[0]], reach)
    arts, traces = [], []
    for k, (q, pi) in enumerate(zip(qs, ps, strict=True)):
        color = f"C{k}"
        arts.append(s.draw(ax, q[:, 0], pi, color=color, floor=-reach,
                           label=labels[k] if labels is not None else None))
        if trace is not None:
            (tr,) = ax.plot([], [], [], "-", color=color, lw=1.2, alpha=0.6)
            traces.append(tr)
    clock = ax.text2D(0.03, 0.95, "", transform=ax.transAxes, fontsize=10, va="top")
    if labels is not None:
        ax.legend(loc="upper right", fontsize=9, frameon=False)

    def frame(i):
        for k, q in enumerate(qs):
            s.update(arts[k], q[:, i], ps[k], floor=-reach)
            if trace is not None:
                traces[k].set_data_3d(*(paths[k][:, : upto[i]]))
        clock.set_text(f"t = {times[i]:.2f} s")
        return [a for pair in arts for a in pair if a is not None] + traces + [clock]

    return _player(fig, frame, times, speed=speed, as_html=as_html)
