"""Animations of planar mechanisms from simulation results, small enough to store in a notebook.

:func:`animate` draws a model (its :attr:`~course_lib.models.Model.points`) at evenly spaced
instants of one or several simulation results and returns matplotlib's ``FuncAnimation`` as
self-contained HTML (``to_jshtml``: PNG frames and a play/step control, no kernel needed to
replay; the player's buttons are Unicode symbols, so nothing is fetched from the network when
the notebook is viewed). Defaults keep a notebook readable and light: 40 frames, a 5-inch figure at 84 dpi
(420 px wide, large enough to read), each frame reduced to a 64-colour palette. The trace of
a point is drawn through every sample of the run (at least :data:`TRACE_SAMPLES` over the
animated time), not only through the frames, so it stays a smooth curve however few frames
there are. Several results of the same model (the full model beside a faulty one, two nearly equal
initial conditions) are overlaid in different colours, which is how a wrong model is *seen* to
drift away from the right one.

What this module does not do: simulate (:func:`course_lib.simulate`) or draw spatial mechanisms.
"""
from __future__ import annotations

import base64
import io
import re
from collections.abc import Mapping

import numpy as np
import PIL.Image
from matplotlib.animation import FuncAnimation
from matplotlib.figure import Figure

from .drawing import drawing

__all__ = ["animate", "MAX_FRAMES", "TRACE_SAMPLES"]

#: More frames than this make a notebook heavy; :func:`animate` refuses them.
MAX_FRAMES = 200

#: The trace of a point is drawn through at least this many instants of the animated time.
TRACE_SAMPLES = 600


def _one(model, pi):
    if pi is None:
        return model.parameter_values()
    if isinstance(pi, Mapping):
        return model.parameter_values(pi)
    return np.asarray(pi, dtype=float)


def _param_vectors(model, p, k):
    """One parameter vector per run, from None, a mapping, a vector or a list of those."""
    per_run = isinstance(p, (list, tuple)) and all(
        pi is None or isinstance(pi, Mapping) or np.ndim(pi) == 1 for pi in p)
    if not per_run:
        return [_one(model, p)] * k
    if len(p) != k:
        raise ValueError(f"give one parameter vector per result: {k} results, {len(p)} vectors.")
    return [_one(model, pi) for pi in p]


def animate(model, results, *, p=None, labels=None, frames=40, t_span=None, trace="tip",
            size=5.0, dpi=84, speed=1.0, title=None, as_html=True, exaggerate=None,
            readout=None, axis_labels=None):
    """Animate a planar mechanism along one or several simulation results.

    Parameters
    ----------
    model : course_lib.models.Model
        The model whose points are drawn.
    results : SimulationResult or sequence of SimulationResult
        Runs of that model (fields ``t``, ``q`` of shape (samples, coordinates), and ``p``).
    p : array_like or mapping or sequence of them, optional
        The parameter values of each run (vector or name -> value); default the ones each
        result records (``result.p``), else the model's defaults.
    labels : sequence of str, optional
        One legend label per run.
    frames : int
        Number of frames (evenly spaced in time; at most :data:`MAX_FRAMES`).
    t_span : (float, float), optional
        The part of the runs to show (default: all the time they share).
    trace : str or None
        A point whose path is drawn behind the mechanism (default the tip); None for no trace.
    size, dpi : float
        Figure size in inches (square) and resolution; the default is 420 px wide.
    speed : float
        Playback speed relative to real time.
    title : str, optional
    as_html : bool
        Return ``IPython.display.HTML`` (default) or the ``FuncAnimation`` itself.
    exaggerate : mapping, optional
        ``{coordinate name: factor}``: that coordinate is *drawn* multiplied by the factor (a
        1° roll is invisible at the scale of a car), and the picture says so
        (``"phi drawn x 20"``); traces follow the drawing, readouts keep the true values.
    readout : str or sequence of str, optional
        Coordinates whose true value at each frame is printed beside the clock, in their
        display unit (degrees for an angle), of the first result, from the samples the frame
        draws.
    axis_labels : (str, str), optional
        Label the axes (their ticks in m) instead of the bare default picture.

    Returns
    -------
    IPython.display.HTML or matplotlib.animation.FuncAnimation

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> from types import SimpleNamespace
    >>> model = cl.single_pendulum()
    >>> t = np.linspace(0, 1, 11)
    >>> run = SimpleNamespace(t=t, q=0.5 * np.cos(3 * t)[:, None])     # q: (samples, coordinates)
    >>> html = animate(model, run, frames=5)
    >>> "<img" in html.data or "animation" in html.data
    True
    """
    runs = _runs(results, frames, labels)
    if p is None:
        p = [getattr(r, "p", None) for r in runs]
    ps = _param_vectors(model, p, len(runs))
    d = drawing(model)
    if trace is not None and trace not in d.names:
        raise ValueError(f"no point {trace!r} to trace; the points are {d.names}.")

    scale, shown = _scales(model, exaggerate), _readouts(model, readout)
    times, qs, dense_qs, upto = _timeline(runs, frames, t_span)
    drawn = [scale[:, None] * q for q in qs]
    pos = [d.positions(scale[:, None] * dq, pi) for dq, pi in zip(dense_qs, ps, strict=True)] \
        if trace is not None or axis_labels is not None else []
    reach = max(d.extent(pi) for pi in ps)

    fig = Figure(figsize=(size, size), dpi=dpi)
    ax = fig.add_axes([0.02, 0.02, 0.96, 0.96] if title is None else [0.02, 0.02, 0.96, 0.88])
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    if axis_labels is None:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.plot([0], [0], "ks", ms=6)                    # the origin, where a chain is pinned
    else:                                                # labelled: the axes fit what moves
        ax.set_position([0.17, 0.1, 0.8, 0.8] if title else [0.17, 0.1, 0.8, 0.86])
        ax.set(xlabel=axis_labels[0], ylabel=axis_labels[1])
        xy = np.concatenate([np.stack(list(p_.values()), axis=-1).reshape(2, -1) for p_ in pos],
                            axis=1)
        centre, half = (xy.max(axis=1) + xy.min(axis=1)) / 2, np.ptp(xy, axis=1).max() / 2 + 0.15 * reach
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
    if title:
        fig.suptitle(title, fontsize=9)
    notes = [f"{model.coordinates[i].name} drawn x {f:g}" for i, f in enumerate(scale) if f != 1.0]
    if notes:
        ax.text(0.03, 0.03, "; ".join(notes), transform=ax.transAxes, fontsize=9, va="bottom",
                color="C3")
    lines, traces = [], []
    for k, (q, pi) in enumerate(zip(drawn, ps, strict=True)):
        color = f"C{k}"
        label = labels[k] if labels is not None else None
        lines.append(d.draw(ax, q[:, 0], pi, color=color, label=label))
        if trace is not None:
            (tr,) = ax.plot([], [], "-", color=color, lw=1.2, alpha=0.6)
            traces.append(tr)
    clock = ax.text(0.03, 0.95, "", transform=ax.transAxes, fontsize=10, va="top")
    if labels is not None:
        ax.legend(loc="lower right", fontsize=9, frameon=False)

    def frame(i):
        for k, q in enumerate(drawn):
            d.update(lines[k], q[:, i], ps[k])
            if trace is not None:
                traces[k].set_data(pos[k][trace][0, : upto[i]], pos[k][trace][1, : upto[i]])
        values = [f"{c.name} = {c.display_scale * qs[0][j, i] + 0.0:.2f} {c.display_unit()}"
                  for j, c in shown]
        clock.set_text("\n".join([f"t = {times[i]:.2f} s", *values]))
        return [*lines, *traces, clock]

    return _player(fig, frame, times, speed=speed, as_html=as_html)


def _scales(model, exaggerate):
    """The factor each coordinate is drawn with (1 but for those ``exaggerate`` names)."""
    scale = np.ones(len(model.coordinates))
    names = [c.name for c in model.coordinates]
    for name, factor in dict(exaggerate or {}).items():
        model.coordinate(name)                       # an unknown name is refused with the names
        if not (isinstance(factor, (int, float)) and np.isfinite(factor) and factor > 0):
            raise ValueError(f"exaggerate[{name!r}] must be a positive number (the factor the "
                             f"coordinate is drawn with), got {factor!r}.")
        scale[names.index(model.coordinate(name).name)] = float(factor)
    return scale


def _readouts(model, readout):
    """``(index, Coordinate)`` of each coordinate to print at every frame."""
    wanted = [readout] if isinstance(readout, str) else list(readout or ())
    names = [c.name for c in model.coordinates]
    return [(names.index(c.name), c) for c in map(model.coordinate, wanted)]


def _runs(results, frames, labels):
    """The runs to animate as a list, after checking the number of frames and of labels."""
    runs = list(results) if isinstance(results, (list, tuple)) else [results]
    if not runs:
        raise ValueError("give at least one simulation result to animate.")
    if not 2 <= frames <= MAX_FRAMES:
        raise ValueError(f"frames must be between 2 and {MAX_FRAMES} (notebooks store every "
                         f"frame), got {frames}.")
    if labels is not None and len(labels) != len(runs):
        raise ValueError(f"{len(runs)} results but {len(labels)} labels.")
    return runs


def _timeline(runs, frames, t_span):
    """The instants of the frames and of the traces, and the coordinates of every run at them.

    Returns ``times`` (the frames), ``qs`` (per run, coordinates x frames), ``dense_qs`` (per
    run, coordinates x trace instants: every sample of the run in the interval and at least
    :data:`TRACE_SAMPLES` instants) and ``upto`` (how many trace instants each frame shows).
    """
    t0 = max(float(r.t[0]) for r in runs)
    t1 = min(float(r.t[-1]) for r in runs)
    if t_span is not None:
        t0, t1 = max(t0, float(t_span[0])), min(t1, float(t_span[1]))
    if not t1 > t0:
        raise ValueError("the results share no time interval to animate"
                         + (f" within t_span = {tuple(t_span)}." if t_span is not None else "."))
    times = np.linspace(t0, t1, frames)
    dense = np.union1d(np.linspace(t0, t1, TRACE_SAMPLES), times)
    for r in runs:
        rt = np.asarray(r.t, dtype=float)
        dense = np.union1d(dense, rt[(rt >= t0) & (rt <= t1)])

    def at(r, ts):
        # results store q as (samples, coordinates); drawings want (coordinates, instants)
        return np.array([np.interp(ts, r.t, qi) for qi in np.asarray(r.q).reshape(len(r.t), -1).T])
    upto = np.searchsorted(dense, times, side="right")
    return times, [at(r, times) for r in runs], [at(r, dense) for r in runs], upto


def _player(fig, frame, times, *, speed, as_html):
    """The animation of ``frame`` at ``times``: the FuncAnimation, or its offline HTML player."""
    interval = 1000.0 * (times[-1] - times[0]) / (len(times) - 1) / speed
    anim = FuncAnimation(fig, frame, frames=len(times), interval=interval, blit=False)
    if not as_html:
        return anim
    from IPython.display import HTML
    return HTML(_offline(_palette_frames(anim.to_jshtml(default_mode="loop"))))


_LINK = re.compile(r'<link rel="stylesheet"\s+href="https?://[^"]*font-awesome[^"]*">')
_ICONS = {"fa-play fa-flip-horizontal": "\u25c0", "fa-play": "\u25b6", "fa-pause": "\u275a\u275a",
          "fa-fast-backward": "\u23ee", "fa-fast-forward": "\u23ed",
          "fa-step-backward": "\u23ea", "fa-step-forward": "\u23e9",
          "fa-minus": "\u2212", "fa-plus": "+"}


def _offline(html: str) -> str:
    """The player without its web font: icons as Unicode symbols, no stylesheet fetched.

    matplotlib's player draws its buttons with an icon font loaded from a CDN, which fails
    offline (and leaves empty buttons); the symbols need nothing but the browser's fonts.
    """
    html = _LINK.sub("", html)
    for name, symbol in _ICONS.items():
        html = html.replace(f'<i class="fa {name}"></i>', symbol)
    return html


_FRAME = re.compile(r"data:image/png;base64,([A-Za-z0-9+/=\\\n]+)")


def _palette_frames(html: str, colors: int = 64) -> str:
    """The same animation with every PNG frame reduced to a small colour palette.

    A drawing of a few lines needs few colours; a palette PNG is about a third of the size of
    the RGBA frame matplotlib writes, which matters because every frame is stored in the notebook.
    """
    def shrink(match):
        raw = base64.b64decode(match.group(1).replace("\\\n", "").replace("\n", ""))
        img = PIL.Image.open(io.BytesIO(raw)).convert("RGB").quantize(colors)
        out = io.BytesIO()
        img.save(out, format="png", optimize=True)
        return "data:image/png;base64," + base64.b64encode(out.getvalue()).decode("ascii")
    return _FRAME.sub(shrink, html)
