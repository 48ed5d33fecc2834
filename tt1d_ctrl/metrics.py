"""Figures of merit of a closed-loop run: final errors and chattering."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle

__all__ = ["chattering", "pose_error", "sign_changes"]


def sign_changes(u: NDArray[np.float64], tol: float = 1e-9) -> int:
    """Number of sign reversals of a command sequence, ignoring values below ``tol``.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Command samples, time-major.
    tol : float
        Magnitude under which a sample counts as zero (it neither starts nor ends a
        sign run).
    """
    s = np.sign(np.where(np.abs(u) > tol, u, 0.0))
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def chattering(u: NDArray[np.float64], duration: float) -> dict[str, float]:
    """Chattering figures of a command history ``u`` (n, 2) over ``duration`` (s).

    Returns sign changes per second of v and omega and the total variation of omega
    (rad/s, the sum of absolute increments), the usual measures of a sampled
    sliding-mode law's chattering.
    """
    if duration <= 0:
        raise ValueError(f"duration must be positive, got {duration}")
    return {
        "v_sign_changes_per_s": sign_changes(u[:, 0]) / duration,
        "omega_sign_changes_per_s": sign_changes(u[:, 1]) / duration,
        "v_total_variation": float(np.abs(np.diff(u[:, 0])).sum()),
        "omega_total_variation": float(np.abs(np.diff(u[:, 1])).sum()),
    }


def pose_error(x: NDArray[np.float64]) -> tuple[float, float]:
    """Distance (m) and absolute heading error (rad) of a pose to the target (0,0,0)."""
    return float(np.hypot(x[0], x[1])), float(abs(wrap_angle(x[2])))
