"""Numbers that round-off decides, printed as the bound they satisfy rather than their last digits.

A residual of an exact identity (a closure evaluated at an assembled pose, ``cos(pi/2)``, the
difference between two evaluations of the same formula, the Riccati residual of a gain that *is*
the LQR gain) is zero in exact arithmetic; what a computer prints for it, ``2.8e-17`` or
``-0.0``, depends on the BLAS kernel, the libm and the order of the operations, not on the
physics. Printed in full in a stored notebook output or a doctest, it differs on the next
machine, and nbval or doctest fail there although nothing is wrong. So such a number is printed
as the bound it is known to satisfy (``below 1e-12``), and negative zeros are made positive
before printing. ``tests/test_roundoff_guard.py`` fails on a stored output or doctest that prints
round-off, so that a new cell doing it fails at home rather than on someone else's machine.

Written here (a few lines) because no library formats "a number or the bound below which it is
noise"; NumPy's printing options set precision, not a floor.

>>> import numpy as np
>>> below(2.8e-17, 1e-12, "m")
'below 1e-12 m'
>>> below(3.14159e-3, 1e-12, "rad")
'3.1e-03 rad'
>>> below(-5.6e-16, 1e-9, fmt=".4g"), below(17.8512, 1e-9, fmt=".4g")
('below 1e-09', '17.85')
>>> unsigned_zero([-0.0, 1.5, -2.0]).tolist()
[0.0, 1.5, -2.0]
>>> unsigned_zero(np.round([-1e-17 - 1e-17j, 9.947 + 0j], 3)).tolist()
[0j, (9.947+0j)]
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["below", "unsigned_zero"]


def below(value, floor: float, unit: str = "", *, fmt: str = ".1e") -> str:
    """``value`` formatted with ``fmt``, or ``"below <floor>"`` when ``|value| < floor``.

    ``floor`` is the bound the computation promises (a power of ten, printed as ``1e-12``): pick
    it well above the round-off the quantity can carry on any machine and well below what would
    mean something physically. ``value`` may be an array: its largest absolute entry is used
    (a scalar keeps its sign).
    """
    if not (isinstance(floor, (int, float)) and floor > 0 and math.isfinite(floor)):
        raise ValueError(f"floor must be a positive finite number (a power of ten such as "
                         f"1e-12), not {floor!r}.")
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        raise ValueError("below() needs a number or a non-empty array.")
    shown = float(arr) if arr.ndim == 0 else float(np.max(np.abs(arr)))
    suffix = f" {unit}" if unit else ""
    if abs(shown) < floor:
        return f"below {floor:.0e}{suffix}"
    return f"{shown:{fmt}}{suffix}"


def unsigned_zero(values):
    """``values`` as a float (or complex) array with every ``-0.0`` made ``0.0``, for printing.

    Rounding a tiny negative number gives ``-0.0``, which prints with its sign and differs between
    machines whose round-off has the other sign.
    """
    arr = np.asarray(values)
    if not np.iscomplexobj(arr):
        arr = arr.astype(float)
    return arr + 0.0            # -0.0 + 0.0 is 0.0 (also both parts of a complex number)
