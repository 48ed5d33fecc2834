"""Camera basics: the local frame, the :class:`Camera` protocol, weak calibration.

The camera models (:mod:`tt1d_ctrl.vision.omni_camera`,
:mod:`tt1d_ctrl.vision.perspective_camera`, both re-exported by
:mod:`tt1d_ctrl.vision.camera`) ride on the robot with their single effective viewpoint
at the camera centre of theory §1, ``height`` metres above the ground. A world point ``P
= (x, y, z)`` has *local* coordinates ``d = (q_x, q_y, z - height)``
(:func:`local_coordinates`): to the right, ahead, and above the viewpoint (``q`` from
:func:`tt1d_ctrl.conventions.camera_coordinates`). Each camera maps ``d`` to its own
optical frame and then to pixels ``(u, v)`` (``u`` to the right of the image, ``v``
down, origin at the top-left pixel's centre). :class:`Camera` is what the renderer and
the tracker need from a camera model; ``_WorldProjection`` gives every model ``project``
from its ``project_local``.

**Weak calibration.** :func:`bearing_from_pixel` needs only the projection centre and
the mounting (where the heading appears in the image, and whether the image is
mirrored): for a model with ``fx = fy``, no skew and no tangential distortion the
image azimuth about the centre equals the world azimuth (radial distortion does not
change it), so the focal lengths, ``xi`` and ``k1, k2`` are not needed. A pinhole
camera needs more, ``cx`` and ``fx`` (:mod:`tt1d_ctrl.vision.perspective_camera`).
Either model can instead use its whole calibration (``bearing_method =
"calibrated"``): exact whatever ``fx``, ``fy``, the skew and the distortion.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import camera_coordinates, wrap_angle

__all__ = ["Camera", "bearing_from_pixel", "local_coordinates"]

#: The paper's image size (width, height) and projection centre (px).
PAPER_SIZE = (800, 600)
PAPER_CENTER = (404.0, 316.0)


class Camera(Protocol):
    """What the renderer and the tracker need from a camera model."""

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` (px)."""
        ...

    @property
    def height(self) -> float:
        """Height of the viewpoint above the ground (m)."""
        ...

    @property
    def center(self) -> NDArray[np.float64]:
        """Projection centre or principal point ``(cx, cy)`` (px)."""
        ...

    def project_local(self, d: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Pixels (n, 2) of local points ``d`` (n, 3) and which of them are seen.

        Parameters
        ----------
        d : ndarray, shape (n, 3)
            Local coordinates (right, forward, up) from the viewpoint (m).

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px); nan where the point cannot be imaged.
        visible : ndarray of bool, shape (n,)
            The point is imaged inside the camera's view.
        """
        ...

    def project(self, pose: ArrayLike, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """Pixels (n, 2) and visibility (n,) of world points (n, 3) from ``pose``.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Robot pose ``(x, y, phi)`` (m, m, rad).
        points : array_like, shape (n, 3)
            World points (m); the third column is the height above the ground.

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px); nan where the point cannot be imaged.
        visible : ndarray of bool, shape (n,)
            The point is imaged inside the camera's view.
        """
        ...

    def rays(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit local directions (n, 3) of pixels (n, 2).

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n, 3)
            Unit directions (right, forward, up) in the local frame.
        """
        ...

    def bearing(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Bearings (rad, theory §1) of pixels (n, 2), as the model's method says.

        The weak calibration (:func:`bearing_from_pixel` for the omnidirectional
        camera, ``cx`` and ``fx`` for the pinhole) or the whole model.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n,)
            Bearings (rad), positive to the robot's right (theory §1).
        """
        ...

    def view_mask(self) -> NDArray[np.uint8]:
        """8-bit mask (height, width): 255 where the scene can appear.

        Returns
        -------
        ndarray of uint8, shape (height, width)
            255 where the scene can appear, 0 elsewhere.
        """
        ...


def local_coordinates(
    pose: ArrayLike, points: ArrayLike, height: float
) -> NDArray[np.float64]:
    """Local coordinates ``(q_x, q_y, z - height)`` of world points.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Camera pose ``(x, y, phi)`` (m, m, rad).
    points : array_like, shape (n, 3)
        World points (m); the third column is the height above the ground.
    height : float
        Height of the camera's viewpoint above the ground (m).

    Returns
    -------
    ndarray, shape (n, 3)
        Right, forward, up (m) from the viewpoint.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    q = camera_coordinates(pose, p)
    return np.column_stack((q, p[:, 2] - height))


def bearing_from_pixel(
    uv: ArrayLike,
    center: ArrayLike,
    *,
    forward: float = -np.pi / 2,
    mirrored: bool = True,
) -> NDArray[np.float64]:
    """Bearing of image points from the projection centre only (weak calibration).

    The image angle ``gamma = atan2(v - cy, u - cx)`` runs from the +u axis towards
    the +v axis (clockwise on the screen). In a direct image (a top view) the bearing,
    clockwise from the heading, is ``gamma - forward``; a mirror reverses it.

    Parameters
    ----------
    uv : array_like, shape (n, 2)
        Pixel coordinates.
    center : array_like, shape (2,)
        Projection centre ``(cx, cy)`` (px).
    forward : float
        Image angle ``gamma`` (rad) at which points straight ahead appear; the default
        -pi/2 is the top of the image.
    mirrored : bool
        The image is a mirror image of a top view (a camera looking up into a mirror).

    Returns
    -------
    ndarray, shape (n,)
        Bearings (rad) in (-pi, pi], positive to the robot's right (theory §1).
    """
    p = np.atleast_2d(np.asarray(uv, dtype=float))
    c = np.asarray(center, dtype=float)
    gamma = np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0])
    sign = -1.0 if mirrored else 1.0
    return wrap_angle(sign * (gamma - forward))


def _as_K(K: ArrayLike) -> NDArray[np.float64]:
    k = np.asarray(K, dtype=float).reshape(3, 3)
    if not (np.isfinite(k).all() and k[0, 0] > 0 and k[1, 1] > 0):
        raise ValueError(f"K must be a finite camera matrix with fx, fy > 0, got {k}")
    if not np.allclose(k[2], (0.0, 0.0, 1.0)) or k[1, 0] != 0:
        raise ValueError(f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {k}")
    return k


class _WorldProjection:
    """``project`` of world points, shared by the camera models (``project_local``)."""

    __slots__ = ()
    height: float

    def project_local(self, d: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Pixels and visibility of local directions; each camera model defines it.

        Parameters
        ----------
        d : ndarray, shape (n, 3)
            Directions (right, forward, up) from the viewpoint.

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px).
        visible : ndarray of bool, shape (n,)
            The point is imaged inside the camera's view.
        """
        raise NotImplementedError

    def project(self, pose: ArrayLike, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """Pixels (n, 2) and visibility (n,) of world points (n, 3) from ``pose``.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Robot pose ``(x, y, phi)`` (m, m, rad).
        points : array_like, shape (n, 3)
            World points (m); the third column is the height above the ground.

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px); nan where the point cannot be imaged.
        visible : ndarray of bool, shape (n,)
            The point is imaged inside the camera's view.
        """
        return self.project_local(local_coordinates(pose, points, self.height))
