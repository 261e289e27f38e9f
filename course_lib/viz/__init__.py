"""Pictures of the course: plots of simulation results, animations of mechanisms, widgets.

* :mod:`~course_lib.viz.plots` -- coordinates, energy and outputs over time, runs side by side,
  error against CPU time;
* :mod:`~course_lib.viz.animation` -- :func:`animate`, a mechanism moving along one or several
  simulation results (HTML that stays in the notebook);
* :mod:`~course_lib.viz.widgets` -- :class:`Explorer`, sliders that re-simulate and redraw;
* :mod:`~course_lib.viz.drawing` -- the numeric positions of a model's points, and :func:`sketch`, the
  labelled drawing of a mechanism (lengths, centres of mass, angles with their arcs);
* :mod:`~course_lib.viz.printing` -- :func:`init_printing`: equations typeset with dotted rates;
* :mod:`~course_lib.viz.spatial` -- :func:`draw3d` and :func:`animate3d`, spatial mechanisms (the
  Furuta pendulum) on 3-D axes.
* :mod:`~course_lib.viz.platform` -- the parallel platforms drawn, animated along a path, and a
  pose widget with the singularity indicator (stage 04).

Use as ``cl.viz.animate(model, result)``.
"""
from .animation import animate
from .drawing import Drawing, Sketch, drawing, sketch
from .plots import (new_axes, plot_coordinates, plot_energy, plot_error_vs_cpu, plot_outputs,
                    plot_runs)
from .printing import init_printing, latex
from .spatial import Spatial, animate3d, draw3d
from .widgets import Explorer, Sliders
from . import platform  # stage 04: cl.viz.platform.draw_platform, animate_platform, ...

__all__ = ["animate", "Drawing", "drawing", "sketch", "Sketch", "Explorer", "new_axes", "plot_coordinates",
           "plot_energy", "plot_outputs", "plot_runs", "plot_error_vs_cpu", "init_printing",
           "latex",
           "Spatial",
           "draw3d",
           "animate3d",
           "platform",
           "Sliders"]
