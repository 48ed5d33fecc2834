"""The 1D trifocal tensor of given poses and its constraint (theory §1-§3).

``tensor_from_poses`` evaluates the generated function derived from the projection
matrices (``derivations/tensor.py``); the conventions are those of
:mod:`tt1d_ctrl.conventions`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import I121, as_pose, bearing_to_point, trifocal_rows
from tt1d_ctrl.functions import evaluate

__all__ = [
    "AT_TARGET_M",
    "at_target",
    "sign_condition",
    "target_depth",
    "tensor_from_poses",
    "trifocal_residuals",
]


def tensor_from_poses(c1: ArrayLike, c2: ArrayLike) -> NDArray[np.float64]:
    """Metric 1D trifocal tensor of cameras 1 and 2, camera 3 at the origin (eq. (4)).

    Parameters
    ----------
    c1, c2 : array_like, shape (3,)
        Poses ``(x, y, phi)`` of camera 1 (fixed auxiliary view) and camera 2
        (current view) in metres and radians, in the frame of camera 3.

    Returns
    -------
    ndarray, shape (8,)
        ``[T111, T112, T121, T122, T211, T212, T221, T222]`` in metres.

    Examples
    --------
    >>> T = tensor_from_poses([0.5, -2.0, 0.0], [0.0, 0.0, 0.0])
    >>> np.round(T, 6).tolist()
    [0.0, -2.0, 2.0, 0.0, 0.0, -0.5, 0.5, 0.0]
    """
    (T,) = evaluate("tensor_from_poses", as_pose(c1), as_pose(c2))
    return T + 0.0  # turn -0.0 into 0.0 for readable output


#: A camera centre closer than this to the target's (m) is at it: the tensor of
#: views 1 and 3 of one centre is degenerate (``camera1_at_target``).
AT_TARGET_M = 1e-9


def at_target(pose: ArrayLike) -> bool:
    """Whether a camera's centre is at the target's (within :data:`AT_TARGET_M`).

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``(x, y, phi)`` (m, m, rad) in the target's frame.

    Returns
    -------
    bool
    """
    x, y, _ = as_pose(pose)
    return bool(np.hypot(x, y) < AT_TARGET_M)


def sign_condition(c1: ArrayLike, c2: ArrayLike) -> float:
    """``ty1 cos(phi2)`` (m): the sign condition of the bounded law (8) (theory §4).

    Law (8) decreases ``|s1|`` only where ``c1 / T_N > 0``, that is where this is
    positive: the target in front of camera 1 (``ty1 > 0``) with camera 2 facing the
    same way (``|phi2| < 90 deg``). A start where it is not positive is outside what
    the image-based scheme is designed for.

    Parameters
    ----------
    c1, c2 : array_like, shape (3,)
        Poses ``(x, y, phi)`` (m, m, rad) of camera 1 and camera 2.

    Returns
    -------
    float
        ``ty1 cos(phi2)`` in metres, with ``ty1 = x1 sin(phi1) - y1 cos(phi1)``.

    Examples
    --------
    >>> sign_condition([-0.55, -1.35, 0.0], [-0.55, -1.35, 0.0])
    1.35
    """
    return target_depth(c1) * float(np.cos(as_pose(c2)[2]))


def target_depth(c1: ArrayLike) -> float:
    """``ty1`` (m): how far the target lies ahead of camera 1, along its axis.

    Parameters
    ----------
    c1 : array_like, shape (3,)
        Pose ``(x, y, phi)`` (m, m, rad) of camera 1.

    Returns
    -------
    float
        ``ty1 = x1 sin(phi1) - y1 cos(phi1)``: positive with the target in front,
        negative behind; the generated T121 with camera 2 at the target (theory
        §3).

    Examples
    --------
    >>> target_depth([0.0, -1.5, 0.0])
    1.5
    """
    return float(tensor_from_poses(c1, np.zeros(3))[I121])


def trifocal_residuals(
    T: ArrayLike, theta1: ArrayLike, theta2: ArrayLike, theta3: ArrayLike
) -> NDArray[np.float64]:
    """Algebraic residuals ``sum_ijk T_ijk u_i v_j w_k`` of eq. (3), one per triplet.

    Parameters
    ----------
    T : array_like, shape (8,)
        Tensor in the package order; scale it to unit norm for comparable residuals.
    theta1, theta2, theta3 : array_like, shape (n,)
        Bearings (rad) of the same features in cameras 1, 2 and 3.

    Returns
    -------
    ndarray, shape (n,)
        Zero for exact correspondences and the true tensor.
    """
    rows = trifocal_rows(
        bearing_to_point(theta1), bearing_to_point(theta2), bearing_to_point(theta3)
    )
    return rows @ np.asarray(T, dtype=float)
