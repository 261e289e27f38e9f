"""Position, velocity and acceleration analysis of closed-loop mechanisms.

One module per family, numeric (NumPy/SciPy), independent of the symbolic models:

* :mod:`.four_bar` -- Grashof classification, closed-form position analysis with both assembly
  branches, velocity and acceleration analysis, toggle positions, transmission angle (stage 03);
* :mod:`.parallel` -- planar parallel platforms 3-RRR, 3-PRR, 3-RPR: inverse kinematics per
  working mode, forward kinematics with every assembly mode, Jacobians, singularities,
  the singularity types (stage 04);
* :mod:`.workspace` -- constant-orientation workspace, manipulability and condition-number maps
  of the parallel platforms, with a plot (stage 04).
"""
from . import parallel, workspace  # noqa: E402,F401 - cl.kinematics.parallel / .workspace in notebooks
