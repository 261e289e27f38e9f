"""Where the checks evaluate answers: seeded random points of a physical domain.

Two expressions are judged equivalent when they agree at random points of the domain the
quantities live in. Choosing the domain is physics, not numerics:

==============  ==========================================  =====================================
role            values                                      why
==============  ==========================================  =====================================
``parameter``   log-uniform in [0.5, 2] (sign of default)   lengths, masses, inertias, g are
                                                            positive, so ``sqrt(L**2) == L``
``angle``       uniform over a full turn [-pi, pi]          an identity true on a small arc only
                                                            (``sin x ~ x``) must fail
``position``    uniform in [-1, 1]                          sliders, translations
``rate``        +-log-uniform in [1, 10]                    rates and accelerations of order 1-10
``input``       +-log-uniform in [1, 10]                    torques, voltages
``time``        uniform in [0, 10]
==============  ==========================================  =====================================

The parameters are deliberately *not* taken near their physical defaults: values of one order of
magnitude make every term of an equation count, so a missing term is never hidden below the
tolerance. Each name gets its own random stream (seeded by the name), so the values of one symbol
do not change when another symbol is added to a question, and a verdict is reproducible in the
grader's process.
"""
from __future__ import annotations

import re
import zlib

import numpy as np

__all__ = ["SAMPLES", "sample", "guess_role", "ROLES"]

#: Number of random sample points per check.
SAMPLES = 16

ROLES = ("parameter", "negative", "angle", "position", "rate", "input", "time")

_ANGLE_NAME = re.compile(r"^(theta|phi|psi|alpha|beta|gamma|varphi|vartheta|chi|q|th)_?\d*$",
                         re.IGNORECASE)


def _stream(name: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(name.encode("utf-8"))])


def _draw(role, rng, size):
    if isinstance(role, (tuple, list)):  # a range (a list once it went through JSON)
        lo, hi = role
        return rng.uniform(lo, hi, size)
    if role in ("parameter", "negative"):
        v = np.exp(rng.uniform(np.log(0.5), np.log(2.0), size))
        return -v if role == "negative" else v
    if role == "angle":
        return rng.uniform(-np.pi, np.pi, size)
    if role == "position":
        return rng.uniform(-1.0, 1.0, size)
    if role in ("rate", "input"):
        mag = np.exp(rng.uniform(0.0, np.log(10.0), size))
        return np.where(rng.random(size) < 0.5, -mag, mag)
    if role == "time":
        return rng.uniform(0.0, 10.0, size)
    raise ValueError(f"unknown sampling role {role!r}; use one of {ROLES} or a (low, high) pair")


def sample(roles, *, size: int = SAMPLES, seed: int = 0) -> dict:
    """Sample values for named quantities.

    Parameters
    ----------
    roles : mapping of str to str or (float, float)
        Each name's role (see the module docstring) or an explicit uniform range.
    size : int
        Number of sample points.
    seed : int
        Base seed; each name draws from its own stream derived from it.

    Returns
    -------
    dict of str to ndarray, shape (size,)

    Examples
    --------
    >>> env = sample({"L": "parameter", "theta": "angle"}, size=4)
    >>> bool((env["L"] > 0).all()), env["theta"].shape
    (True, (4,))
    """
    return {name: _draw(role, _stream(name, seed), size) for name, role in roles.items()}


def guess_role(name: str, *, time_function: bool = False, positive=None) -> str:
    """The role of a symbol known only by its name (for :func:`course_lib.check.compare`).

    ``*_dot``/``*_ddot`` are rates; names that are functions of time, or spelled like angles
    (``theta2``, ``phi``, ``q1``), are angles; ``t`` is time; anything else is a positive
    parameter, unless its assumptions say it is negative (``positive=False``).
    """
    if name == "t":
        return "time"
    if re.search(r"_d+ot$", name):
        return "rate"
    if positive is True:
        return "parameter"
    if time_function or _ANGLE_NAME.match(name):
        return "angle"
    if positive is False:
        return "negative"
    return "parameter"
