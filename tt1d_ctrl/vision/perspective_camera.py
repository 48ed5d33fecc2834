"""Pinhole camera looking forward, its optical axis along the heading.

:class:`PerspectiveCamera` images the local coordinates of
:mod:`tt1d_ctrl.vision.camera_base` through ``K``. Its bearings need more than the weak
calibration of the omnidirectional camera: a pinhole camera needs ``cx`` and ``fx``: its
1D projection ``p = (u_n, 1)`` with ``u_n = (u - cx) / fx`` (theory §1); with pixels
instead of ``u_n`` the calibration constraints of the 5-point method do not hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.vision.camera_base import (
    PAPER_CENTER,
    PAPER_SIZE,
    _as_K,
    _WorldProjection,
)

__all__ = ["PerspectiveCamera"]


@dataclass(frozen=True, slots=True, eq=False)
class PerspectiveCamera(_WorldProjection):
    """Pinhole camera looking forward, optical axis along the heading.

    Optical frame as in OpenCV: x to the right, y down, z forward. A local point ``d``
    has optical coordinates ``(q_x, -(z - height), q_y)``; its pixel is
    ``K (x/z, y/z, 1)``. It is seen when ``z > near`` and the pixel is in the image.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (px); skew must be 0.
    image_size : tuple of int
        ``(width, height)`` (px).
    height : float
        Height of the optical centre above the ground (m).
    near : float
        Smallest depth imaged (m).
    """

    K: NDArray[np.float64] = field(
        default_factory=lambda: np.array(
            [[400.0, 0.0, PAPER_CENTER[0]], [0.0, 400.0, PAPER_CENTER[1]], [0, 0, 1]]
        )
    )
    image_size: tuple[int, int] = PAPER_SIZE
    height: float = 1.0
    near: float = 0.1

    def __post_init__(self) -> None:
        K = _as_K(self.K)
        if K[0, 1] != 0:
            raise ValueError("the perspective camera needs zero skew (u_n = q_x / q_y)")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "image_size", tuple(int(s) for s in self.image_size))

    @property
    def center(self) -> NDArray[np.float64]:
        """Principal point ``(cx, cy)`` (px)."""
        return self.K[:2, 2].copy()

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad) between the image's left and right edges."""
        fx, cx, w = self.K[0, 0], self.K[0, 2], self.image_size[0]
        return float(np.arctan((w - 0.5 - cx) / fx) + np.arctan((cx + 0.5) / fx))

    def project_local(self, d: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Pixels (n, 2) and visibility (n,) of local points ``d`` (n, 3) (m).

        Parameters
        ----------
        d : ndarray, shape (n, 3)
            Local coordinates (right, forward, up) from the optical centre (m).

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px); nan where the depth is not beyond ``near``.
        visible : ndarray of bool, shape (n,)
            Depth beyond ``near`` and the pixel inside the image.
        """
        d = np.atleast_2d(np.asarray(d, dtype=float))
        z = d[:, 1]
        ok = z > self.near
        uv = np.full((d.shape[0], 2), np.nan)
        K = self.K
        uv[ok, 0] = K[0, 0] * d[ok, 0] / z[ok] + K[0, 2]
        uv[ok, 1] = -K[1, 1] * d[ok, 2] / z[ok] + K[1, 2]
        w, h = self.image_size
        with np.errstate(invalid="ignore"):
            inside = (uv[:, 0] > -0.5) & (uv[:, 0] < w - 0.5)
            inside &= (uv[:, 1] > -0.5) & (uv[:, 1] < h - 0.5)
        return uv, ok & inside

    def rays(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit local directions (n, 3) (right, forward, up) of pixels (n, 2).

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n, 3)
            Unit directions (right, forward, up) in the local frame.
        """
        p = np.atleast_2d(np.asarray(uv, dtype=float))
        K = self.K
        r = np.column_stack(
            (
                (p[:, 0] - K[0, 2]) / K[0, 0],
                np.ones(len(p)),
                -(p[:, 1] - K[1, 2]) / K[1, 1],
            )
        )
        return r / np.linalg.norm(r, axis=1, keepdims=True)

    def points_1d(self, uv: ArrayLike) -> NDArray[np.float64]:
        """1D projective points ``(u_n, 1)`` (n, 2) of pixels (theory §1).

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px); only ``u`` is used.

        Returns
        -------
        ndarray, shape (n, 2)
            ``(u_n, 1)`` with ``u_n = (u - cx) / fx`` (dimensionless).
        """
        p = np.atleast_2d(np.asarray(uv, dtype=float))
        un = (p[:, 0] - self.K[0, 2]) / self.K[0, 0]
        return np.column_stack((un, np.ones_like(un)))

    def bearing(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Bearings ``atan(u_n)`` (rad) of pixels (n, 2): needs ``cx`` and ``fx``.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px); only ``u`` is used.

        Returns
        -------
        ndarray, shape (n,)
            Bearings (rad) in (-pi/2, pi/2), positive to the robot's right (theory §1).
        """
        p = self.points_1d(uv)
        return np.arctan2(p[:, 0], p[:, 1])

    def view_mask(self) -> NDArray[np.uint8]:
        """The whole image (255).

        Returns
        -------
        ndarray of uint8, shape (height, width)
            255 everywhere.
        """
        w, h = self.image_size
        return np.full((h, w), 255, np.uint8)
