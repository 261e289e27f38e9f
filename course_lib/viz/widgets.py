"""Interactive exploration: sliders for parameters and initial conditions, one figure redrawn.

:class:`Explorer` is an ipywidgets box: a slider per chosen parameter or initial condition,
one figure (coordinates over time beside the path of the tip), and a one-line readout. Every
slider change re-simulates the model (:func:`course_lib.simulate`) and redraws the *same*
figure: the lines get new data and the figure is rendered once to PNG into an ``Image`` widget,
so nothing is re-created and nothing flickers. The figure is a bare
:class:`matplotlib.figure.Figure`, not a pyplot one, so the inline backend does not print it a
second time at the end of the cell.

Why not ``ipywidgets.interact``: it rebuilds the figure on every change (slower, and it flickers)
and cannot keep the last good picture when a simulation fails. Why not ipympl: the course runs
with the plain inline backend, which works the same in JupyterLab, in nbval and in a static view.

Angles are shown and set in degrees, lengths in metres: the kind of each coordinate comes from
:attr:`Model.coordinates <course_lib.models.Model.coordinates>`. When a model has both, the
angles are drawn against the left axis and the lengths against a second axis on the right.

:class:`Sliders` is the same box for any picture: sliders of the notebook's own quantities (a
controller's weights, an initial tilt) and a function that redraws one figure from their values;
the stages whose pictures are not one model's free motion (a closed loop, stage 06) use it.

A change costs the simulation plus the drawing; :attr:`Explorer.timings` records both and
``benchmarks/bench_widget.py`` prints them for the double pendulum.
"""
from __future__ import annotations

import io
import time
from collections.abc import Mapping

import ipywidgets as widgets
import matplotlib.ticker
import numpy as np
import PIL.Image
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..symbols import to_plain
from .drawing import drawing

__all__ = ["Explorer", "Sliders"]


def _spec(spec, what):
    if isinstance(spec, Mapping):
        return dict(spec)
    try:
        lo, hi, *rest = spec
    except (TypeError, ValueError):
        raise TypeError(f"{what}: give a range (min, max) or (min, max, step), got {spec!r}.") from None
    if not hi > lo:
        raise ValueError(f"{what}: the range ({lo}, {hi}) is empty; give min < max.")
    return {"min": float(lo), "max": float(hi), "step": float(rest[0]) if rest else (hi - lo) / 100}


class Explorer(widgets.VBox):
    """Re-simulate a model and redraw one figure whenever a slider moves.

    Parameters
    ----------
    model : course_lib.models.Model
    x0 : array_like, shape (2n,)
        Initial state ``[q, u]`` in rad and rad/s.
    t_span : (float, float)
        Simulated interval (s).
    parameters : mapping of str to (min, max) or (min, max, step), optional
        Parameters to put on sliders, in their SI units; they start at ``p`` (or the defaults).
    initial : mapping of str to (min, max) or (min, max, step), optional
        Initial conditions to put on sliders, angles **in degrees** (deg/s for rates), lengths in
        metres (m/s): keys are coordinate names (``"theta1"``) or their rates (``"theta1_dot"``
        or the speed ``"u1"``).
    p : mapping or array_like, optional
        Parameter values of everything not on a slider.
    method, rtol, atol : optional
        Passed to :func:`course_lib.simulate` (looser than the library's defaults: a picture
        needs three digits, not ten).
    samples : int
        Points per curve.
    trace : str or None
        The point whose path is drawn on the right (default ``"tip"``); None for the time plot only.
    readout : callable, optional
        ``readout(result) -> str`` for the line under the figure.
    size : (float, float), dpi : int

    Attributes
    ----------
    controls : dict of str to ipywidgets.FloatSlider
    image : ipywidgets.Image
        The rendered figure.
    figure : matplotlib.figure.Figure
    result : SimulationResult
        The last simulation.
    timings : list of dict
        For each redraw: ``simulate``, ``draw`` and ``total`` in seconds.

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> ex = Explorer(cl.single_pendulum(), [np.pi / 3, 0.0], (0.0, 2.0),
    ...               parameters={"m": (0.1, 2.0)}, initial={"theta": (-170, 170)})
    >>> sorted(ex.controls)
    ['m', 'theta']
    >>> ex.controls["theta"].value = 30.0          # re-simulates and redraws
    >>> round(float(ex.result.q[0, 0]), 4)            # the new release angle, in rad
    0.5236
    """

    def __init__(self, model, x0, t_span=(0.0, 10.0), *, parameters=None, initial=None, p=None,
                 method="RK45", rtol=1e-6, atol=1e-8, samples=300, trace="tip", readout=None,
                 size=(7.0, 2.6), dpi=90, **kwargs):
        from ..codegen import numeric

        self.model = model
        self.numeric = numeric(model)
        n = self.numeric.n
        self.x0 = np.asarray(x0, dtype=float).ravel()
        if self.x0.size != 2 * n:
            raise ValueError(f"x0 has {self.x0.size} entries; {model.name} needs {2 * n}: "
                             f"[{', '.join(self._state_names())}].")
        self.t_span = (float(t_span[0]), float(t_span[1]))
        self.t_eval = np.linspace(*self.t_span, int(samples))
        self.p = model.parameter_values(p) if (p is None or isinstance(p, Mapping)) else \
            np.asarray(p, dtype=float)
        self.options = dict(method=method, rtol=rtol, atol=atol)
        self.readout_fn = readout or self._default_readout
        self.trace = trace
        self.timings = []
        self.result = None
        self._extent = {}

        self.controls = {}
        self._param_index = {}
        for name, spec in (parameters or {}).items():
            par = model.parameter(name)            # clear error for an unknown name
            k = model.parameter_names.index(par.name)
            opts = _spec(spec, f"parameter {name!r}")
            self._param_index[name] = k
            self.controls[name] = widgets.FloatSlider(
                value=float(np.clip(self.p[k], opts["min"], opts["max"])),
                description=f"{name} ({par.unit})", continuous_update=False,
                style={"description_width": "initial"}, readout_format=".3g", **opts)
        self._state_index = {}
        names = self._state_names()
        for name, spec in (initial or {}).items():
            k = self._state_lookup(name, names)
            opts = _spec(spec, f"initial condition {name!r}")
            self._state_index[name] = k
            coord = self._coordinate_of(k)
            unit = coord.display_unit(rate=k >= len(model.q))
            self.controls[name] = widgets.FloatSlider(
                value=float(np.clip(coord.display_scale * self.x0[k], opts["min"], opts["max"])),
                description=f"{name}(0) ({unit})", continuous_update=False,
                style={"description_width": "initial"}, readout_format=".1f", **opts)

        self.figure = Figure(figsize=size, dpi=dpi, layout="constrained")
        self._canvas = FigureCanvasAgg(self.figure)
        self._background, self._limits, self._moving = None, None, []
        self._build_axes()
        # shown at its own pixel size: a stretched PNG looks blurred
        self.image = widgets.Image(format="png", width=int(size[0] * dpi), height=int(size[1] * dpi))
        self.message = widgets.HTML()
        for c in self.controls.values():
            c.observe(self.update, names="value")
        super().__init__(children=[*self.controls.values(), self.image, self.message], **kwargs)
        self.update()

    # --- state names ------------------------------------------------------------------------
    def _state_names(self):
        qn = [str(to_plain(q)) for q in self.model.q]
        return qn + [f"{q}_dot" for q in qn]

    def _state_lookup(self, name, names):
        if name in names:
            return names.index(name)
        un = [str(to_plain(u)) for u in self.model.u]
        if name in un:
            return len(self.model.q) + un.index(name)
        raise KeyError(f"{self.model.name} has no state {name!r}; the state is "
                       f"[{', '.join(names)}] (speeds may also be called {', '.join(un)}).")

    def _coordinate_of(self, k):
        """The Coordinate of state entry k: coordinate k, or the one whose rate speed k is.

        The state is ``[q, u]``; speed j is the rate of coordinate j (independent ones first).
        """
        nq = len(self.model.q)
        return self.model.coordinates[k if k < nq else k - nq]

    # --- drawing ----------------------------------------------------------------------------
    def _build_axes(self):
        fig = self.figure
        ncols = 2 if self.trace else 1
        axes = fig.subplots(1, ncols, width_ratios=[2, 1] if ncols == 2 else None)
        axes = np.atleast_1d(axes)
        ax = axes[0]
        kinds = [c.kind for c in self.model.coordinates]
        self._angle_rows = [i for i, k in enumerate(kinds) if k == "angle"]
        self._length_rows = [i for i, k in enumerate(kinds) if k != "angle"]
        # angles against the left axis; lengths against a second axis on the right (or the
        # left one when there is no angle)
        self._lax = (ax.twinx() if self._angle_rows else ax) if self._length_rows else None
        self._lines = []
        for i, name in enumerate(self._state_names()[: self.numeric.n]):
            target = ax if kinds[i] == "angle" else self._lax
            color = f"C{i % 10}"
            self._lines.append(target.plot([], [], label=name, color=color, animated=True)[0])
        self._moving += self._lines
        ax.set_xlim(*self.t_span)
        ax.set_xlabel("t (s)")
        if self._angle_rows:
            ax.set_ylabel("angle (deg)")      # modulo 360 once a link goes over the top
        if self._length_rows:
            self._lax.set_ylabel("position (m)")
        ax.legend(handles=self._lines, fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                  ncols=len(self._lines), frameon=False,
                  borderaxespad=0.1)                        # above the axes, off the curves
        ax.grid(alpha=0.3)
        self._ax = ax
        if self.trace:
            d = drawing(self.model)
            self._drawing = d
            pa = axes[1]
            pa.set_aspect("equal")
            pa.set_xticks([])
            pa.set_yticks([])
            pa.plot([0], [0], "ks", ms=4)
            (self._path,) = pa.plot([], [], "-", lw=0.8, color="C3", alpha=0.7, animated=True)
            self._mech = d.draw(pa, self.x0[: self.numeric.n], self.p, color="0.3", lw=2)
            self._mech.set_animated(True)
            self._moving += [self._path, self._mech]
            pa.set_title(f"{self.trace} path, start in grey", fontsize=8)
            self._pax = pa

    def _render(self, limits):
        """The figure as PNG bytes, redrawing only the moving artists when the axes are unchanged.

        A full Agg draw (ticks, labels, layout) happens only when the axis limits change; its
        picture without the moving lines is kept, and every other redraw pastes it back and
        draws just the lines on top (blitting). PNG compression level 1 is ~5x faster than the
        default and the picture is small anyway.
        """
        canvas = self._canvas
        if self._background is None:
            # Lay the figure out once, with the widest tick labels it may get, then freeze the
            # layout: later full redraws skip the layout engine.
            widest = (-1000.0, 1000.0)                              # the widest tick labels
            self._apply_limits((widest if limits[0] else None,
                                widest if limits[1] else None, limits[2]))
            canvas.draw()
            self.figure.set_layout_engine("none")
        if self._background is None or limits != self._limits:
            self._apply_limits(limits)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            self._limits = limits
        else:
            canvas.restore_region(self._background)
        for artist in self._moving:
            artist.axes.draw_artist(artist)
        width, height = canvas.get_width_height()
        img = PIL.Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        buf = io.BytesIO()
        img.save(buf, format="png", compress_level=1)
        return buf.getvalue()

    def _apply_limits(self, limits):
        angles, lengths, reach = limits
        if angles is not None:
            self._ax.set_ylim(*angles)
            if angles == (-180.0, 180.0):
                self._ax.set_yticks([-180, -90, 0, 90, 180])
            else:
                self._ax.yaxis.set_major_locator(matplotlib.ticker.AutoLocator())
        if lengths is not None:
            self._lax.set_ylim(*lengths)
            self._lax.yaxis.set_major_locator(matplotlib.ticker.AutoLocator())
        if self.trace:
            self._pax.set_xlim(-reach, reach)
            self._pax.set_ylim(-reach, reach)

    @staticmethod
    def _nice_range(lo, hi):
        """Angle-axis limits on a coarse grid, so that most slider moves keep the same axes."""
        step = 30.0 if hi - lo <= 360 else 90.0
        margin = 0.05 * step                     # keep the curve off the frame
        return (float(step * np.floor((lo - margin) / step)),
                float(step * np.ceil((hi + margin) / step)))

    @staticmethod
    def _nice_length_range(lo, hi):
        """Length-axis limits on round tick values (MaxNLocator), so that most moves keep them."""
        span = hi - lo
        margin = 0.05 * span if span > 1e-12 else 0.1 * max(abs(lo), abs(hi), 1e-3)
        ticks = matplotlib.ticker.MaxNLocator(nbins=4).tick_values(lo - margin, hi + margin)
        return float(ticks[0]), float(ticks[-1])

    @staticmethod
    def _keep_or_renew(current, lo, hi, nice):
        """Keep the axis limits while the curves fit and fill a fair part of them (fewer redraws)."""
        if current is None or lo < current[0] or hi > current[1] or \
                (hi - lo) < 0.4 * (current[1] - current[0]):
            return nice(lo, hi)
        return current

    @staticmethod
    def _default_readout(res):
        E = np.asarray(res.energy)
        drift = float(np.max(np.abs(E - E[0])))
        return f"energy drift {drift:.1e} J over the run"

    def values(self):
        """The parameter vector and initial state the sliders currently set."""
        p, x0 = self.p.copy(), self.x0.copy()
        for name, k in self._param_index.items():
            p[k] = self.controls[name].value
        for name, k in self._state_index.items():
            x0[k] = self.controls[name].value / self._coordinate_of(k).display_scale
        return p, x0

    def update(self, change=None):
        """Re-simulate with the slider values and redraw (the sliders call this)."""
        from ..simulate import SimulationError, simulate

        start = time.perf_counter()
        p, x0 = self.values()
        try:
            res = simulate(self.numeric, x0, self.t_span, p=p, t_eval=self.t_eval,
                           outputs=False, **self.options)
        except (SimulationError, ValueError, ArithmeticError) as exc:
            self.message.value = f"<b>simulation failed</b>: {exc}"
            return
        mid = time.perf_counter()
        self.result = res
        q = np.asarray(res.q).reshape(len(res.t), -1).T      # (coordinates, samples)
        shown = q.copy()
        yrange = lrange = None
        if self._angle_rows:
            deg = np.degrees(q[self._angle_rows])
            if np.max(np.abs(deg)) > 180.0:
                # a link that goes over the top: show the angle modulo a turn, on fixed axes,
                # with a gap where it wraps round (no vertical line across the plot)
                deg = (deg + 180.0) % 360.0 - 180.0
                wraps = np.abs(np.diff(deg, axis=1)) > 180.0
                deg[:, 1:][wraps] = np.nan
                yrange = (-180.0, 180.0)
            else:
                yrange = self._keep_or_renew(self._limits[0] if self._limits else None,
                                             float(deg.min()), float(deg.max()), self._nice_range)
            shown[self._angle_rows] = deg
        if self._length_rows:
            lengths = q[self._length_rows]
            lrange = self._keep_or_renew(self._limits[1] if self._limits else None,
                                         float(lengths.min()), float(lengths.max()),
                                         self._nice_length_range)
        for line, row in zip(self._lines, shown):
            line.set_data(res.t, row)
        reach = None
        if self.trace:
            pos = self._drawing.positions(q, p)
            self._path.set_data(*pos[self.trace])
            self._drawing.update(self._mech, q[:, 0], p)
            key = p.tobytes()
            if key not in self._extent:
                self._extent[key] = self._drawing.extent(p)
            reach = self._extent[key]
        self.image.value = self._render((yrange, lrange, reach))
        end = time.perf_counter()
        self.timings.append({"simulate": mid - start, "draw": end - mid, "total": end - start})
        # no timing in the readout: the stored widget state stays the same from run to run
        self.message.value = self.readout_fn(res)


def _png(figure, canvas) -> bytes:
    canvas.draw()
    width, height = canvas.get_width_height()
    img = PIL.Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    buf = io.BytesIO()
    img.save(buf, format="png", compress_level=1)
    return buf.getvalue()


class Sliders(widgets.VBox):
    """Sliders whose values redraw one figure: ``draw(figure, **values)`` after every change.

    Parameters
    ----------
    draw : callable
        ``draw(figure, **values) -> str or None``: clears and fills the bare
        :class:`matplotlib.figure.Figure` it is given from the slider values (keyword arguments
        named as in ``controls``); a returned string is shown under the picture. An exception
        it raises (a simulation that fails) is shown there instead, and the last good picture
        stays.
    controls : mapping of str to (min, max), (min, max, step) or (min, max, step, value), or a list of str
        One slider per numeric entry, labelled with its key (put the unit in the label text via
        ``labels``); the value starts at ``value`` or the middle of the range. A list of strings
        gives toggle buttons of those choices instead (the first one chosen): an assembly
        branch, a working mode.
    labels : mapping of str to str, optional
        The text shown before each slider (default: the key).
    size : (float, float), dpi : int

    Attributes
    ----------
    controls : dict of str to ipywidgets.FloatSlider or ipywidgets.ToggleButtons
    image : ipywidgets.Image
    figure : matplotlib.figure.Figure
    message : ipywidgets.HTML
        The line under the picture.

    Examples
    --------
    >>> import numpy as np
    >>> def draw(fig, omega):
    ...     fig.clear()
    ...     t = np.linspace(0.0, 1.0, 50)
    ...     fig.add_subplot().plot(t, np.sin(omega * t))
    ...     return f"omega = {omega:g} rad/s"
    >>> box = Sliders(draw, {"omega": (1.0, 10.0, 0.5, 2.0)}, labels={"omega": "omega (rad/s)"})
    >>> box.message.value
    'omega = 2 rad/s'
    >>> box.controls["omega"].value = 4.0       # redraws
    >>> box.message.value
    'omega = 4 rad/s'
    """

    def __init__(self, draw, controls, *, labels=None, size=(7.0, 3.0), dpi=90, **kwargs):
        if not callable(draw):
            raise TypeError(f"draw must be a function draw(figure, **values), got {draw!r}.")
        if not controls:
            raise ValueError("give at least one slider: controls={'name': (min, max)}.")
        labels = dict(labels or {})
        self.draw_fn = draw
        self.controls = {}
        for name, spec in controls.items():
            if isinstance(spec, list) and spec and all(isinstance(o, str) for o in spec):
                self.controls[name] = widgets.ToggleButtons(
                    options=spec, value=spec[0], description=labels.get(name, name),
                    style={"description_width": "initial"})
                continue
            start = None
            if not isinstance(spec, Mapping) and len(tuple(spec)) == 4:
                *spec, start = spec
            opts = _spec(spec, f"slider {name!r}")
            value = (opts["min"] + opts["max"]) / 2 if start is None else float(start)
            if not opts["min"] <= value <= opts["max"]:
                raise ValueError(f"slider {name!r}: the start value {value} is outside "
                                 f"({opts['min']}, {opts['max']}).")
            self.controls[name] = widgets.FloatSlider(
                value=value, description=labels.get(name, name), continuous_update=False,
                style={"description_width": "initial"}, readout_format=".3g", **opts)
        self.figure = Figure(figsize=size, dpi=dpi, layout="constrained")
        self._canvas = FigureCanvasAgg(self.figure)
        self.image = widgets.Image(format="png", width=int(size[0] * dpi), height=int(size[1] * dpi))
        self.message = widgets.HTML()
        for c in self.controls.values():
            c.observe(self.update, names="value")
        super().__init__(children=[*self.controls.values(), self.image, self.message], **kwargs)
        self.update()

    def values(self) -> dict:
        """The slider values, by name."""
        return {name: c.value for name, c in self.controls.items()}

    def update(self, change=None):
        """Redraw from the slider values (the sliders call this)."""
        try:
            text = self.draw_fn(self.figure, **self.values())
        except Exception as exc:  # noqa: BLE001 -- shown to the student, the last picture stays
            self.message.value = f"<b>could not draw</b>: {type(exc).__name__}: {exc}"
            return
        self.image.value = _png(self.figure, self._canvas)
        self.message.value = "" if text is None else str(text)
