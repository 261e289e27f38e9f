"""Pictures of the planar parallel platforms (stage 04): a labelled drawing, an animation along a
path, and a widget that moves the platform with the singularity indicator live.

* :func:`draw_platform` -- base joints ``A_i``, legs (``A_i -> C_i -> B_i``), the platform
  triangle, the working mode of each leg and, optionally, the singularity of the pose;
* :func:`animate_platform` -- the platform following a path of poses in one working mode, with the
  trace of its centre and ``det A`` / the parallel measure shown frame by frame;
* :class:`PoseExplorer` -- sliders for ``x, y, phi`` that redraw the platform and say which
  singularity (none, serial, parallel, combined) the pose is at or near.

Drawn from the numeric kinematics of :mod:`course_lib.kinematics.parallel` (the legs' joints,
:func:`~course_lib.kinematics.parallel.leg_points`), because the generic chain drawing of
:mod:`.drawing` knows serial chains, not three legs closed at a platform. The animation uses the
same offline player as :func:`course_lib.viz.animate`; the widget renders one bare figure to PNG,
as :class:`course_lib.viz.Explorer` does.
"""
from __future__ import annotations

import io

import ipywidgets as widgets
import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.figure import Figure

from ..kinematics import parallel as _kin
from .animation import _offline, _palette_frames

__all__ = ["draw_platform", "animate_platform", "PoseExplorer"]

_LEG_COLORS = ("C0", "C1", "C2")


def _geometry(obj):
    if hasattr(obj, "leg_ik"):
        return obj
    from ..models import parallel
    return parallel.geometry(obj)


def _extent(g):
    pts = np.vstack([g.base, g.platform])
    return 1.25 * float(np.max(np.abs(pts))) + 0.05


class _Artists:
    """The lines of one drawing, updated in place for animations and widgets."""

    def __init__(self, ax, g, *, labels=True):
        self.g = g
        self.ax = ax
        ax.plot(*np.vstack([g.base, g.base[:1]]).T, ":", color="0.6", lw=1)
        ax.plot(*g.base.T, "ks", ms=7)
        self.legs = [ax.plot([], [], "-o", color=c, lw=3, ms=5, solid_capstyle="round")[0]
                     for c in _LEG_COLORS]
        self.platform = ax.fill([0, 0, 0], [0, 0, 0], color="0.35", alpha=0.45, ec="k")[0]
        (self.centre,) = ax.plot([], [], "k+", ms=10)
        self.labels = []
        if labels:
            for i, a in enumerate(g.base):
                ax.annotate(f"$A_{i + 1}$", a, xytext=(6, -12), textcoords="offset points")
            self.labels = [ax.text(0, 0, "", fontsize=9, color=c) for c in _LEG_COLORS]
        self.status = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)

    def update(self, pose, q, mode, text=""):
        pts = _kin.leg_points(self.g, pose, q)
        for i, line in enumerate(self.legs):
            line.set_data([pts["A"][i, 0], pts["C"][i, 0], pts["B"][i, 0]],
                          [pts["A"][i, 1], pts["C"][i, 1], pts["B"][i, 1]])
            if self.labels:
                self.labels[i].set_position(pts["C"][i] + 0.01)
                self.labels[i].set_text(f"leg {i + 1}: mode {mode[i]:+d}")
        self.platform.set_xy(pts["B"])
        self.centre.set_data([pose[0]], [pose[1]])
        self.status.set_text(text)
        return [*self.legs, self.platform, self.centre, self.status, *self.labels]


def _axes(fig, g, title=None):
    ax = fig.add_axes([0.08, 0.07, 0.9, 0.86 if title else 0.9])
    r = _extent(g)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=10)
    return ax


#: A pose whose singularity measure is below this is drawn as at or near that singularity: a
#: slider or a trajectory's sample rarely lands on the singular pose itself.
NEAR = 1e-2


def _singularity(g, pose, q):
    """The singularity of the pose and the words every picture of this module writes for it (one
    classification: the indicator's colour and its text cannot disagree)."""
    s = _kin.singularity(g, pose, q, tol=NEAR)
    return s, (f"{s.kind} singularity" if s.kind != "none" else "regular") + \
        f"   det A = {s.det_A:+.3g}   parallel measure {s.parallel_measure:.3f}"


def _status(g, pose, q):
    return _singularity(g, pose, q)[1]


def draw_platform(platform, pose=(0.0, 0.0, 0.0), *, mode=(1, 1, 1), ax=None, status=True,
                  title=None):
    """A labelled drawing of a platform at a pose, in a working mode.

    Parameters
    ----------
    platform : Model or geometry
        ``cl.models.three_rrr()`` (and the others) or a geometry of
        :mod:`course_lib.kinematics.parallel`.
    pose : (x [m], y [m], phi [rad])
    mode : tuple of 3 ints, keyword-only
    ax : matplotlib Axes, optional
    status : bool
        Write the singularity of the pose and ``det A`` in the corner.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import course_lib as cl
    >>> ax = draw_platform(cl.models.three_rrr(), (0.02, 0.0, 0.1))
    >>> len(ax.lines) >= 3
    True
    """
    import matplotlib.pyplot as plt
    g = _geometry(platform)
    pose = np.asarray(pose, dtype=float)
    q = _kin.inverse_kinematics(g, pose, mode=mode)
    if ax is None:
        fig = plt.figure(figsize=(5.2, 5.2))
        ax = _axes(fig, g, title or f"{g.architecture} at x = {pose[0]:.3g} m, "
                                    f"y = {pose[1]:.3g} m, phi = {pose[2]:.3g} rad")
    art = _Artists(ax, g)
    art.update(pose, q, mode, _status(g, pose, q) if status else "")
    for i, b in enumerate(g.platform_points(pose)):
        ax.annotate(f"$B_{i + 1}$", b, xytext=(5, 5), textcoords="offset points")
    return ax


def animate_platform(platform, poses, *, mode=(1, 1, 1), t=None, frames=60, size=5.0, dpi=84,
                     title=None, as_html=True, joints=None):
    """Animate a platform following a path of poses (its legs solved by the inverse kinematics).

    Parameters
    ----------
    platform : Model or geometry
    poses : array (k, 3)
        The path; the trace of the platform centre uses every sample.
    mode : tuple of 3 ints, keyword-only
        The working mode held along the path (written beside each leg).
    joints : array (k, 3), optional
        The actuated joints along the path, e.g. ``x[:, 0:3]`` of a simulation, whose working
        modes may change on the way (each frame then writes the mode it is in); default the
        inverse kinematics of ``poses`` in ``mode``.
    t : array (k,), optional
        Times of the poses [s] (default 0..1 s).
    frames : int
        Frames of the animation (evenly spaced along the samples).
    size, dpi : float
        Figure size (inches, square) and resolution: 420 px wide by default.

    Returns
    -------
    IPython.display.HTML (or the FuncAnimation with ``as_html=False``)

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> s = np.linspace(0, 2 * np.pi, 50)
    >>> path = np.column_stack([0.05 * np.cos(s), 0.05 * np.sin(s), 0 * s])
    >>> html = animate_platform(cl.models.three_rrr(), path, frames=4)
    >>> "<img" in html.data or "animation" in html.data
    True
    """
    g = _geometry(platform)
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) < 2:
        raise ValueError(f"poses must be a path of shape (k, 3), k >= 2; got {poses.shape}.")
    if joints is None:
        q = _kin.inverse_kinematics(g, poses, mode=mode)
        modes = [tuple(mode)] * len(poses)
    else:
        q = np.asarray(joints, dtype=float)
        if q.shape != poses.shape:
            raise ValueError(f"joints must be the actuated joints along the path, shape "
                             f"{poses.shape}; got {q.shape}.")
        modes = [_kin.working_mode(g, pose, qi) for pose, qi in zip(poses, q, strict=True)]
    t = np.linspace(0.0, 1.0, len(poses)) if t is None else np.asarray(t, dtype=float)
    pick = np.unique(np.linspace(0, len(poses) - 1, frames).round().astype(int))
    fig = Figure(figsize=(size, size), dpi=dpi)
    ax = _axes(fig, g, title)
    ax.plot(poses[:, 0], poses[:, 1], "-", color="0.75", lw=1)
    (trace,) = ax.plot([], [], "-", color="C3", lw=1.5)
    art = _Artists(ax, g)

    def frame(k):
        i = pick[k]
        trace.set_data(poses[: i + 1, 0], poses[: i + 1, 1])
        text = f"t = {t[i]:.2f} s   " + _status(g, poses[i], q[i])
        return [trace, *art.update(poses[i], q[i], modes[i], text)]

    interval = 1000.0 * (t[-1] - t[0]) / max(len(pick) - 1, 1)
    anim = FuncAnimation(fig, frame, frames=len(pick), interval=interval, blit=False)
    if not as_html:
        return anim
    from IPython.display import HTML
    return HTML(_offline(_palette_frames(anim.to_jshtml(default_mode="loop"))))


class PoseExplorer(widgets.VBox):
    """Sliders for the platform pose; the drawing and the singularity indicator follow.

    Parameters
    ----------
    platform : Model or geometry
    pose : (x, y, phi), optional
        The starting pose.
    mode : tuple of 3 ints, keyword-only
    ranges : dict, optional
        ``{"x": (min, max), "y": ..., "phi": ...}`` in m and rad.

    Attributes
    ----------
    controls : dict of str to FloatSlider
    singularity : Singularity or None
        Of the pose shown (None when a leg cannot reach it).
    message : str
        The indicator's text.

    Examples
    --------
    >>> import course_lib as cl
    >>> ex = PoseExplorer(cl.models.three_rrr())
    >>> ex.singularity.kind, ex.message.split()[0]      # the colour and the words agree
    ('none', 'regular')
    >>> ex.controls["x"].value = 0.5
    >>> ex.message.startswith("unreachable")
    True
    """

    def __init__(self, platform, pose=(0.0, 0.0, 0.0), *, mode=(1, 1, 1), ranges=None,
                 size=(5.0, 5.0), dpi=80, **kwargs):
        self.g = _geometry(platform)
        self.mode = tuple(self.g.mode(mode).tolist())
        L = self.g.length
        ranges = dict({"x": (-2 * L, 2 * L), "y": (-2 * L, 2 * L), "phi": (-1.2, 1.2)},
                      **(ranges or {}))
        units = {"x": "m", "y": "m", "phi": "rad"}
        self.controls = {
            k: widgets.FloatSlider(value=float(v), min=ranges[k][0], max=ranges[k][1],
                                   step=0.001 if k != "phi" else 0.005, readout_format=".3f",
                                   description=f"{k} [{units[k]}]", continuous_update=True)
            for k, v in zip(("x", "y", "phi"), pose, strict=True)}
        self.figure = Figure(figsize=size, dpi=dpi)
        self.ax = _axes(self.figure, self.g, f"{self.g.architecture}, working mode {self.mode}")
        self.artists = _Artists(self.ax, self.g)
        self.image = widgets.Image(format="png")
        self.readout = widgets.HTML()
        self.singularity = None
        self.message = ""
        for c in self.controls.values():
            c.observe(self._redraw, names="value")
        super().__init__([*self.controls.values(), self.image, self.readout], **kwargs)
        self._redraw()

    def pose(self):
        return np.array([self.controls[k].value for k in ("x", "y", "phi")])

    def _redraw(self, change=None):
        pose = self.pose()
        try:
            q = _kin.inverse_kinematics(self.g, pose, mode=self.mode)
        except _kin.UnreachablePoseError as err:
            self.singularity = None
            self.message = f"unreachable: {err}"
            self.readout.value = f"<b style='color:#b00'>{self.message}</b>"
            return
        self.singularity, self.message = _singularity(self.g, pose, q)
        self.artists.update(pose, q, self.mode, self.message)
        color = "#080" if self.singularity.kind == "none" else "#b00"
        self.readout.value = f"<b style='color:{color}'>{self.message}</b>"
        buf = io.BytesIO()
        self.figure.savefig(buf, format="png")
        self.image.value = buf.getvalue()
