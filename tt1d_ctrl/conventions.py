"""Frames, signs, units and orderings: stated once, used everywhere.

Every other module of the package takes these conventions from here; the symbolic
derivations under ``derivations/`` state the same ones in sympy and the tests check
that the two agree (theory §1-§2).

Frames
------
* The **global frame** has its origin at camera 3, the target view, whose pose is
  ``(0, 0, 0)``. It is right-handed with z up.
* A **pose** is ``(x, y, phi)``: position in metres, heading ``phi`` in radians,
  measured **counter-clockwise from the global +y axis**. The heading direction is
  ``(-sin phi, cos phi)``.
* In the **camera frame** the x axis ``(cos phi, sin phi)`` points to the right of
  the robot and the y axis ``(-sin phi, cos phi)`` points forward. A global point
  ``P`` has camera coordinates ``q = R(phi)^T (P - C)``.
* ``t_i = -R(phi_i)^T (x_i, y_i)`` is the position of camera 3 in camera i's frame.

Bearings
--------
``theta = atan2(q_x, q_y)``: measured from the forward axis, **positive towards the
camera +x axis** (to the right, clockwise seen from above). The 1D projection of a
bearing is ``p = (sin theta, cos theta)``, proportional to ``(q_x, q_y)``. A
perspective camera looking forward gives ``p = (u_n, 1)`` with ``u_n = q_x / q_y``.
``p`` and ``-p`` are the same projective point.

Tensor
------
The eight elements are always ordered ``[T111, T112, T121, T122, T211, T212, T221,
T222]`` (flat index ``4(i-1) + 2(j-1) + (k-1)``), and the trifocal constraint is
``sum_ijk T_ijk u_i v_j w_k = 0`` with ``u`` from camera 1 (fixed auxiliary view),
``v`` from camera 2 (current view) and ``w`` from camera 3 (target view).

Units
-----
SI units and radians everywhere inside the package. Degrees appear only at the
command-line and report boundary, in names that say so (``phi_deg``).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CALIBRATION_CONSTRAINTS",
    "MEASURED_ELEMENTS",
    "TENSOR_LABELS",
    "as_pose",
    "bearing_to_point",
    "bearings",
    "camera_coordinates",
    "degrees_exact",
    "point_to_bearing",
    "rotation",
    "trifocal_rows",
    "wrap_angle",
]

#: Names of the eight tensor elements, in the vector order used everywhere.
TENSOR_LABELS: Final = (
    "T111",
    "T112",
    "T121",
    "T122",
    "T211",
    "T212",
    "T221",
    "T222",
)

#: Index of each element in the tensor vector, e.g. ``I121 == 2``.
I111, I112, I121, I122, I211, I212, I221, I222 = range(8)

#: The elements the position-based EKF measures, normalised by T121 (theory §6):
#: ``z = (T122, T211, T111) / T121``.
MEASURED_ELEMENTS: Final = (I122, I211, I111)

#: Rows ``K`` of the two calibration constraints ``K @ T = 0`` (theory §2, erratum E1):
#: ``-T111 + T122 + T212 + T221 = 0`` and ``T112 + T121 + T211 - T222 = 0``.
CALIBRATION_CONSTRAINTS: Final = np.array(
    [
        [-1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0],
        [0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, -1.0],
    ]
)
CALIBRATION_CONSTRAINTS.setflags(write=False)


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to the interval (-pi, pi].

    Parameters
    ----------
    angle : array_like
        Angles in radians, any shape.

    Returns
    -------
    ndarray
        The same angles in (-pi, pi], same shape.
    """
    if isinstance(angle, float):  # a scalar (also np.float64): no array round trip
        return np.float64(math.pi - (math.pi - angle) % math.tau)  # type: ignore[return-value]
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return wrapped


def degrees_exact(angle: float) -> float:
    """Degrees that :func:`math.radians` turns back into ``angle`` (rad) exactly.

    ``math.degrees`` then ``math.radians`` misses about 5 % of angles by an ulp;
    for the figures a user types back (a rerun command's ``--x0``), the nearest
    float to ``math.degrees(angle)`` that round-trips is returned (within a few
    ulps; an angle that came from degrees always has one), or
    ``math.degrees(angle)`` when none does.

    Parameters
    ----------
    angle : float
        An angle (rad).

    Returns
    -------
    float
        The angle in degrees.
    """
    d = math.degrees(angle)
    if math.radians(d) == angle:
        return d
    below = above = d
    for _ in range(8):  # outwards from math.degrees, nearest first
        below, above = math.nextafter(below, -math.inf), math.nextafter(above, math.inf)
        for cand in (below, above):
            if math.radians(cand) == angle:
                return cand
    return d


def rotation(phi: float) -> NDArray[np.float64]:
    """Rotation matrix ``R(phi) = [[cos, -sin], [sin, cos]]``.

    Parameters
    ----------
    phi : float
        Angle in radians, counter-clockwise.

    Returns
    -------
    ndarray, shape (2, 2)
        Maps camera coordinates to global directions.
    """
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def as_pose(pose: ArrayLike) -> NDArray[np.float64]:
    """A pose ``(x, y, phi)`` (m, m, rad) as a float array (3,), or ValueError.

    Parameters
    ----------
    pose : array_like, shape (3,)
        The pose.

    Returns
    -------
    ndarray, shape (3,)
    """
    c = np.asarray(pose, dtype=float)
    if c.shape != (3,):
        raise ValueError(
            f"pose must be (x, y, phi) with shape (3,), got shape {c.shape}"
        )
    if not np.all(np.isfinite(c)):
        raise ValueError(f"pose must be finite, got {c.tolist()}")
    return c


def _as_points(points: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1 and p.shape[0] in (2, 3):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(
            f"points must have shape (n, 2) or (n, 3) in metres, got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)):
        raise ValueError("points contain non-finite values")
    return p[:, :2]


def camera_coordinates(pose: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Planar coordinates ``q = R(phi)^T (P - C)`` of points in a camera frame.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Camera pose ``(x, y, phi)`` in metres and radians, global frame.
    points : array_like, shape (n, 2) or (n, 3)
        Points in metres, global frame; a third column (height) is ignored.

    Returns
    -------
    ndarray, shape (n, 2)
        ``(q_x, q_y)``: to the right of and ahead of the camera, in metres.
    """
    c = as_pose(pose)
    p = _as_points(points)
    d = p - c[:2]
    cphi, sphi = np.cos(c[2]), np.sin(c[2])
    return np.column_stack(
        (cphi * d[:, 0] + sphi * d[:, 1], -sphi * d[:, 0] + cphi * d[:, 1])
    )


def bearings(pose: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Bearings of planar points seen from a camera, in the package convention.

    ``theta = atan2(q_x, q_y)``: zero straight ahead, positive to the right.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Camera pose ``(x, y, phi)`` in metres and radians, global frame.
    points : array_like, shape (n, 2) or (n, 3)
        Points in metres, global frame; a third column (height) is ignored.

    Returns
    -------
    ndarray, shape (n,)
        Bearings in radians, in (-pi, pi].

    Raises
    ------
    ValueError
        If a point coincides with the camera centre (its bearing is undefined).
    """
    q = camera_coordinates(pose, points)
    r = np.hypot(q[:, 0], q[:, 1])
    if np.any(r < 1e-12):
        bad = np.flatnonzero(r < 1e-12).tolist()
        raise ValueError(f"points {bad} coincide with the camera centre: no bearing")
    return np.arctan2(q[:, 0], q[:, 1])


def bearing_to_point(theta: ArrayLike) -> NDArray[np.float64]:
    """1D projective point ``p = (sin theta, cos theta)`` of each bearing.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Bearings in radians.

    Returns
    -------
    ndarray, shape (n, 2)
        Unit-norm homogeneous 1D points.
    """
    t = np.asarray(theta, dtype=float)
    return np.stack((np.sin(t), np.cos(t)), axis=-1)


def point_to_bearing(p: ArrayLike) -> NDArray[np.float64]:
    """Bearing ``atan2(p_1, p_2)`` of 1D homogeneous points (inverse of the above).

    Parameters
    ----------
    p : array_like, shape (n, 2)
        Homogeneous 1D points; ``p`` and ``-p`` give bearings that differ by pi.

    Returns
    -------
    ndarray, shape (n,)
        Bearings in radians, in (-pi, pi].
    """
    q = np.asarray(p, dtype=float)
    return np.arctan2(q[..., 0], q[..., 1])


def trifocal_rows(u: ArrayLike, v: ArrayLike, w: ArrayLike) -> NDArray[np.float64]:
    """Rows ``u_n ⊗ v_n ⊗ w_n`` of the linear system ``A T = 0`` (theory §8).

    Parameters
    ----------
    u, v, w : array_like, shape (n, 2)
        Homogeneous 1D points of the same features in cameras 1, 2 and 3.

    Returns
    -------
    ndarray, shape (n, 8)
        One row per feature, columns in the tensor order ``TENSOR_LABELS``.
    """
    a = np.einsum(
        "ni,nj,nk->nijk",
        np.asarray(u, dtype=float),
        np.asarray(v, dtype=float),
        np.asarray(w, dtype=float),
    )
    return a.reshape(a.shape[0], 8)
