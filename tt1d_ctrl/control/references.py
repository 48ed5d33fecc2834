"""Reference trajectories that reach the target at a fixed time (theory E15, §7)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["cosine_profile", "cosine_reference", "path_point", "path_reference"]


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
    c, c_dot = cosine_profile(t, tau)
    return s * c, s * c_dot


def cosine_profile(t: float, tau: float) -> tuple[float, float]:
    """The unit profile of :func:`cosine_reference`: ``(1 + cos(pi t / tau)) / 2``.

    Scalar arithmetic only (the control loop calls it every step).

    Parameters
    ----------
    t : float
        Time since the reference started (s); clamped to ``[0, tau]``.
    tau : float
        Arrival time (s), positive.

    Returns
    -------
    value, rate : float
        The profile (1 at ``t <= 0``, 0 at ``t >= tau``) and its rate (1/s).
    """
    if t >= tau:
        return 0.0, 0.0
    a = math.pi * max(t, 0.0) / tau
    return (1.0 + math.cos(a)) / 2.0, -math.pi * math.sin(a) / (2.0 * tau)


def path_reference(
    t: float, start: ArrayLike, tau: float, exponent: float = 2.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Path ``x = x0 (y / y0)^p`` to the origin, timed by a cosine law.

    ``y_d = y0 (1 + cos(pi t / tau)) / 2`` and ``x_d = x0 (y_d / y0)^p``. With ``p = 2``
    this is the parabola of the paper (theory §7): it arrives tangent to the y axis, but
    with curvature ``2 x0 / y0^2``, and the heading (the zero dynamics, which follow
    the tangent with a lag of about ``ell`` metres of travel) ends about ``ell``
    times that curvature short of 0. With ``p = 3`` the curvature vanishes at the
    target too, and so does that heading lag.

    Parameters
    ----------
    t : float
        Time since the reference started (s).
    start : array_like, shape (2,)
        Start position ``(x0, y0)`` in metres; ``y0`` must not be 0.
    tau : float
        Arrival time (s).
    exponent : float
        ``p >= 2``: 2 for the parabola, 3 for a path with zero end curvature.

    Returns
    -------
    value, rate : ndarray, shape (2,)
        Reference position (m) and velocity (m/s).
    """
    x0, y0 = np.asarray(start, dtype=float).tolist()
    xd, yd, xd_dot, yd_dot = path_point(t, x0, y0, tau, exponent)
    return np.array([xd, yd]), np.array([xd_dot, yd_dot])


def path_point(
    t: float, x0: float, y0: float, tau: float, exponent: float = 2.0
) -> tuple[float, float, float, float]:
    """Scalar form of :func:`path_reference`: ``(x_d, y_d, x_d', y_d')``.

    Parameters
    ----------
    t : float
        Time since the reference started (s).
    x0, y0 : float
        Start position (m); ``y0`` must not be 0.
    tau : float
        Arrival time (s).
    exponent : float
        ``p >= 2``.

    Returns
    -------
    xd, yd : float
        Reference position (m).
    xd_dot, yd_dot : float
        Reference velocity (m/s).

    Raises
    ------
    ValueError
        If ``y0`` is 0 or ``exponent < 2``.
    """
    if abs(y0) < 1e-9:
        raise ValueError(
            f"the path reference needs a start with y0 != 0 (abeam of the target "
            f"gives no path x = x0 (y/y0)^p), got y0 = {y0}"
        )
    if exponent < 2:
        raise ValueError(
            f"path exponent must be >= 2 (tangent arrival), got {exponent}"
        )
    r, r_dot = cosine_profile(t, tau)  # y_d / y0 and its rate
    rp = r ** (exponent - 1)
    return x0 * rp * r, y0 * r, exponent * x0 * rp * r_dot, y0 * r_dot
