"""Turning towards the target before the image-based law (an extension of the paper).

The references of law (7) shrink ``xi1`` and ``xi2`` in proportion, which keeps the
target's bearing relative to the heading constant: the robot follows an equiangular
spiral, and from a start whose bearing to the target is large (here above about 22°)
the heading sweeps through ±90° relative to camera 1, where ``T121 = ty1 cos phi2 +
tx2 sin phi1`` vanishes and the normalised outputs break down (theory §2). Turning in
place towards the target first makes that spiral a straight line.

The bearing of the target comes from the first determined tensor by pose recovery
(theory §9), with the ambiguities resolved by odometry alone: since the start, the
robot has only driven straight ahead (the bootstrap), so camera 2 has camera 1's
heading and lies ahead of it. No ground truth is used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.recovery import recover_poses

__all__ = ["target_bearing_after_straight_motion"]


def target_bearing_after_straight_motion(N: NDArray[np.float64]) -> float:
    """Bearing (rad, theory §1) of the target seen from camera 2.

    Parameters
    ----------
    N : ndarray, shape (8,)
        A determined tensor (any scale and sign) of camera 1 and a camera 2 reached
        from it by a straight forward motion, without rotation.

    Returns
    -------
    float
        ``atan2(t2_x, t2_y)`` of the target position ``t2`` in camera 2's frame: 0
        straight ahead, positive to the right.

    Raises
    ------
    DegenerateGeometryError
        If the tensor does not determine the poses (theory §8, §9).
    """
    rec = recover_poses(np.asarray(N, dtype=float))

    def odometry_cost(c) -> float:
        # Same heading, and camera 2 ahead of camera 1 along that heading.
        forward = np.array([-np.sin(c.phi1), np.cos(c.phi1)])
        step = c.c2 - c.c1
        norm = float(np.hypot(*step))
        if norm == 0.0:
            return np.inf
        along = float(step @ forward) / norm
        return float(wrap_angle(c.phi2 - c.phi1) ** 2) + (1.0 - along) ** 2

    best = min(rec.candidates, key=odometry_cost)
    if not np.isfinite(odometry_cost(best)):
        raise DegenerateGeometryError("pose recovery gave camera 2 at camera 1")
    c, s = np.cos(best.phi2), np.sin(best.phi2)
    t2 = -np.array([c * best.c2[0] + s * best.c2[1], -s * best.c2[0] + c * best.c2[1]])
    return float(np.arctan2(t2[0], t2[1]))
