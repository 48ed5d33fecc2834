"""Figures of merit of a closed-loop run: final errors, their envelope, chattering.

A run's precision is judged by its *envelope*: the worst distance to the target and
the worst heading error over the last ``window`` seconds (:func:`envelope`), not by
one sample. In the second step of the image-based scheme the paper's law drives
``v = k_v sign(s1)`` at the actuation limit, so the distance alternates from step to
step (noise-free paper run: 0.77 / 1.22 cm); the last sample alone would make the
verdict depend on the parity of the last step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle

__all__ = ["chattering", "envelope", "judged", "pose_error", "sign_changes"]


def sign_changes(u: NDArray[np.float64], tol: float = 1e-9) -> int:
    """Number of sign reversals of a command sequence, ignoring values below ``tol``.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Command samples, time-major.
    tol : float
        Magnitude under which a sample counts as zero (it neither starts nor ends a
        sign run).

    Returns
    -------
    int
        Number of sign reversals between successive nonzero samples.
    """
    s = np.sign(np.where(np.abs(u) > tol, u, 0.0))
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def chattering(u: NDArray[np.float64], duration: float) -> dict[str, float]:
    """Chattering figures of a command history ``u`` (n, 2) over ``duration`` (s).

    The usual measures of a sampled sliding-mode law's chattering.

    Parameters
    ----------
    u : ndarray, shape (n, 2)
        Commands ``(v, omega)`` (m/s, rad/s), time-major.
    duration : float
        Duration the commands cover (s); must be positive.

    Returns
    -------
    dict of str to float
        ``v_sign_changes_per_s`` and ``omega_sign_changes_per_s`` (1/s), and
        ``v_total_variation_mps`` and ``omega_total_variation_radps``, the sums of
        absolute increments.

    Raises
    ------
    ValueError
        If ``duration`` is not positive.
    """
    if duration <= 0:
        raise ValueError(f"duration must be positive, got {duration}")
    return {
        "v_sign_changes_per_s": sign_changes(u[:, 0]) / duration,
        "omega_sign_changes_per_s": sign_changes(u[:, 1]) / duration,
        "v_total_variation_mps": float(np.abs(np.diff(u[:, 0])).sum()),
        "omega_total_variation_radps": float(np.abs(np.diff(u[:, 1])).sum()),
    }


def pose_error(x: NDArray[np.float64]) -> tuple[float, float]:
    """Distance (m) and absolute heading error (rad) of a pose to the target (0,0,0).

    Parameters
    ----------
    x : ndarray, shape (3,)
        Pose ``(x, y, phi)`` (m, m, rad).

    Returns
    -------
    distance : float
        ``hypot(x, y)`` (m).
    heading_error : float
        ``|wrap(phi)|`` (rad), in [0, π].
    """
    return float(np.hypot(x[0], x[1])), float(abs(wrap_angle(x[2])))


def judged(duration: float, window: float) -> bool:
    """Whether a run lasts the whole window its regulation is judged over.

    A run shorter than its envelope window has no last ``window`` seconds: it can
    neither pass the regulation verdict nor count as converged.

    Parameters
    ----------
    duration : float
        The run's length (s).
    window : float
        The envelope window (s, ``tolerances.window_s``).

    Returns
    -------
    bool
        ``duration >= window`` (to 1 ns: the periods' sum has round-off).
    """
    return duration >= window - 1e-9


def envelope(
    t: NDArray[np.float64], x: NDArray[np.float64], window: float
) -> tuple[float, float]:
    """Worst distance (m) and heading error (rad) over the last ``window`` seconds.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s), increasing.
    x : ndarray, shape (n, 3)
        True poses ``(x, y, phi)`` (m, m, rad) at those times, time-major.
    window : float
        Length (s) of the final interval judged, > 0: the samples with
        ``t >= t[-1] - window`` (at least the last one).

    Returns
    -------
    distance : float
        ``max hypot(x, y)`` over the window (m).
    heading_error : float
        ``max |wrap(phi)|`` over the window (rad).

    Raises
    ------
    ValueError
        If ``window`` is not positive or ``t`` and ``x`` do not match.
    """
    if not window > 0:
        raise ValueError(f"window must be positive, got {window}")
    if t.ndim != 1 or x.shape != (t.shape[0], 3) or t.shape[0] == 0:
        raise ValueError(f"t (n,) and x (n, 3) expected, got {t.shape}, {x.shape}")
    last = x[t >= t[-1] - window - 1e-9]
    return (
        float(np.hypot(last[:, 0], last[:, 1]).max()),
        float(np.abs(wrap_angle(last[:, 2])).max()),
    )
