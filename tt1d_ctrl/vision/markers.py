"""The markers of the rendered scene: their patterns and where camera rays meet them.

Each landmark is a square planar marker of side ``marker_size``, vertical, centred at
the landmark's position and height, facing the target (its normal points
horizontally towards the origin), with a random pattern of its own (seeded). The
patterns are :func:`marker_textures`, each kept with a mipmap for minification;
:class:`MarkerScene` holds the markers' planes and intersects camera rays with them;
:class:`~tt1d_ctrl.vision.render.Renderer` draws them (``marker_size`` is one of its
:class:`~tt1d_ctrl.vision.render_params.RenderParams`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.vision.camera_base import Camera, local_coordinates

__all__ = ["MarkerScene", "marker_textures"]

_TEXTURE = 64  # px, side of the finest texture level


def marker_textures(n: int, rng: np.random.Generator) -> list[NDArray[np.uint8]]:
    """Random marker patterns: a black frame around 5x5 cells of random grey.

    Parameters
    ----------
    n : int
        Number of markers.
    rng : numpy.random.Generator
        Source of the patterns.

    Returns
    -------
    list of ndarray of uint8, shape (64, 64)
        One pattern per marker; row 0 is the marker's top, column 0 its left edge
        seen from the front.
    """
    levels = np.array([15, 70, 130, 190, 245], np.uint8)
    out = []
    for _ in range(n):
        tex = np.full((_TEXTURE, _TEXTURE), 235, np.uint8)
        tex[3:-3, 3:-3] = 10
        cells = levels[rng.integers(0, len(levels), (5, 5))]
        tex[9:-10, 9:-10] = np.kron(cells, np.ones((9, 9), np.uint8))
        out.append(tex)
    return out


def _mipmap(tex: NDArray[np.uint8]) -> list[NDArray[np.uint8]]:
    levels = [tex]
    while levels[-1].shape[0] > 8:
        levels.append(np.asarray(cv2.pyrDown(levels[-1]), dtype=np.uint8))
    return levels


class MarkerScene:
    """Square markers facing the target, and where a camera's rays meet them.

    Parameters
    ----------
    camera : Camera
        :class:`~tt1d_ctrl.vision.camera.OmniCamera` or
        :class:`~tt1d_ctrl.vision.camera.PerspectiveCamera`.
    landmarks : array_like, shape (n, 3)
        Marker centres (m): planar position and height above the ground.

    Attributes
    ----------
    landmarks : ndarray, shape (n, 3)
        Marker centres (m).
    normal, axis_s : ndarray, shape (n, 3)
        Unit normals (horizontal, towards the target) and s axes (horizontal, to
        the right seen from the front) of the markers.
    """

    def __init__(self, camera: Camera, landmarks: ArrayLike) -> None:
        self.camera = camera
        L = np.asarray(landmarks, dtype=float)
        if L.ndim != 2 or L.shape[1] != 3 or not np.isfinite(L).all():
            raise ValueError(f"landmarks must be finite, shape (n, 3), got {L.shape}")
        r = np.hypot(L[:, 0], L[:, 1])
        if np.any(r < 1e-9):
            raise ValueError("a marker at the origin has no direction to face")
        self.landmarks = L
        normal = np.column_stack((-L[:, 0] / r, -L[:, 1] / r, np.zeros(len(L))))
        self.normal = normal  # towards the target, horizontal
        self.axis_s = np.column_stack((-normal[:, 1], normal[:, 0], np.zeros(len(L))))

    def _local_planes(self, pose: NDArray[np.float64]):
        """Marker centres, normals and s axes in the camera's local frame."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        Rt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        centre = local_coordinates(pose, self.landmarks, self.camera.height)
        return centre, self.normal @ Rt.T, self.axis_s @ Rt.T

    def texture_coordinates(
        self, pose: NDArray[np.float64], uv: ArrayLike, markers: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Where pixels' rays meet markers' planes.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            Camera pose (m, m, rad).
        uv : array_like, shape (n, 2)
            Pixels.
        markers : array_like of int, shape (n,)
            The marker each pixel is intersected with.

        Returns
        -------
        st : ndarray, shape (n, 2)
            ``(s, t)`` (m) on the marker, from its centre: s to the right seen from
            the front, t up; nan where the ray does not meet the plane in front.
        depth : ndarray, shape (n,)
            Distance (m) along the ray.
        """
        idx = np.asarray(markers, dtype=int)
        centre, normal, axis_s = self._local_planes(pose)
        # normals and s axes are horizontal: per marker, c.n, c.s and c_z, then a
        # few scalar products per ray (much cheaper than (n, 3) reductions)
        cn = np.einsum("ij,ij->i", centre, normal)[idx]
        cs = np.einsum("ij,ij->i", centre, axis_s)[idx]
        rx, ry, rz = self.camera.rays(uv).T
        den = rx * normal[idx, 0] + ry * normal[idx, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = cn / den
        lam = np.where((lam > 0) & np.isfinite(lam), lam, np.nan)
        s = lam * (rx * axis_s[idx, 0] + ry * axis_s[idx, 1]) - cs
        t = lam * rz - centre[idx, 2]
        return np.column_stack((s, t)), lam

    def world_points(self, markers: ArrayLike, st: ArrayLike) -> NDArray[np.float64]:
        """World points (n, 3) (m) at marker coordinates ``st`` (n, 2) (m).

        The inverse of :meth:`texture_coordinates` on each marker's plane.

        Parameters
        ----------
        markers : array_like of int, shape (n,)
            The marker of each point.
        st : array_like, shape (n, 2)
            ``(s, t)`` (m) on the marker, from its centre: s to the right seen from
            the front, t up.

        Returns
        -------
        ndarray, shape (n, 3)
            World points (m).
        """
        idx = np.asarray(markers, dtype=int)
        st = np.atleast_2d(np.asarray(st, dtype=float))
        P = self.landmarks[idx] + st[:, :1] * self.axis_s[idx]
        P[:, 2] += st[:, 1]
        return P
