"""Reference trajectories that reach the target at a fixed time (SPEC E15, §7)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["cosine_reference", "parabolic_reference"]


def cosine_reference(
    t: float, start: ArrayLike, tau: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sinusoidal reference from ``start`` to zero in ``tau`` seconds, and its rate.

    ``r(t) = start (1 + cos(pi t / tau)) / 2`` for ``0 <= t <= tau``, then 0: smooth,
    with zero rate at both ends (the paper's "suitable sinusoidal references").

    Parameters
    ----------
    t : float
        Time since the reference started (s).
    start : array_like, shape (m,)
        Value at ``t = 0``.
    tau : float
        Arrival time (s), positive.

    Returns
    -------
    value, rate : ndarray, shape (m,)
        The reference and its time derivative (per second).
    """
    s = np.asarray(start, dtype=float)
    if t >= tau:
        return np.zeros_like(s), np.zeros_like(s)
    a = math.pi * max(t, 0.0) / tau
    return s * (1.0 + math.cos(a)) / 2.0, -s * math.pi * math.sin(a) / (2.0 * tau)


def parabolic_reference(
    t: float, start: ArrayLike, tau: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Parabolic path ``x = x0 (y / y0)^2`` to the origin, timed by a cosine law.

    ``y_d = y0 (1 + cos(pi t / tau)) / 2`` and ``x_d = x0 (y_d / y0)^2``: the path
    arrives tangent to the y axis, so the zero dynamics (heading) end near 0 (SPEC §7).

    Parameters
    ----------
    t : float
        Time since the reference started (s).
    start : array_like, shape (2,)
        Start position ``(x0, y0)`` in metres; ``y0`` must not be 0.
    tau : float
        Arrival time (s).

    Returns
    -------
    value, rate : ndarray, shape (2,)
        Reference position (m) and velocity (m/s).
    """
    x0, y0 = np.asarray(start, dtype=float)
    if abs(y0) < 1e-9:
        raise ValueError(
            f"parabolic reference needs a start with y0 != 0 (abeam of the target "
            f"gives no parabola x = x0 (y/y0)^2), got y0 = {y0}"
        )
    (yd,), (yd_dot,) = cosine_reference(t, [y0], tau)
    r = yd / y0
    return np.array([x0 * r * r, yd]), np.array([2.0 * x0 * r * yd_dot / y0, yd_dot])
