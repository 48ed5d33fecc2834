"""Pinhole camera looking forward, its optical axis along the heading.

:class:`PerspectiveCamera` images the local coordinates of
:mod:`tt1d_ctrl.vision.camera_base` through OpenCV's pinhole model: ``K`` (``fx, fy``,
skew ``s``, ``cx, cy``) and the distortion ``D = (k1, k2, p1, p2, k3)``, so that the
output of ``cv2.calibrateCamera`` loads directly
(:func:`~tt1d_ctrl.vision.perspective_calibration.load_pinhole_calibration`).

**Bearings.** A pinhole camera needs more than the weak calibration of the
omnidirectional camera. Its 1D projection is ``p = (x_n, 1)`` (theory §1), ``x_n =
q_x / q_y`` the undistorted normalised abscissa of the pixel. ``bearing_method =
"centre"`` (the package's weak calibration, and its default) takes ``x_n = (u - cx) /
fx``: exact only without skew and distortion (``fy`` and ``cy`` are not needed);
``"calibrated"`` undoes the whole model, the skew here and the distortion by
``cv2.undistortPoints`` iterated to convergence. With pixels instead of ``x_n`` the
calibration constraints of the 5-point method do not hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.vision.camera_base import (
    PAPER_CENTER,
    PAPER_SIZE,
    _as_K,
    _WorldProjection,
)

__all__ = ["PerspectiveCamera"]

#: ``cv2.undistortPoints`` iterations: its default is a fixed 5, which leaves an error
#: of ~1e-4 rad in the corners with ordinary distortion; this converges to round-off.
_UNDISTORT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
#: A projected point is seen only if undistorting its pixel gives it back (normalised
#: units): beyond the fold of the distortion polynomial the image folds back.
_ROUND_TRIP = 1e-6
#: A pixel has a ray only if the undistorted point distorts back onto it (normalised
#: units): pixels beyond the fold's image (a strong lens' edges) have none.
_NO_RAY = 1e-9


def _distort(x: NDArray, D: NDArray) -> NDArray:
    """OpenCV's distortion of normalised points (n, 2): ``D = (k1, k2, p1, p2, k3)``."""
    k1, k2, p1, p2, k3 = D
    r2 = (x * x).sum(1)
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xx, yy = x[:, 0], x[:, 1]
    return np.column_stack(
        (
            xx * radial + 2 * p1 * xx * yy + p2 * (r2 + 2 * xx * xx),
            yy * radial + p1 * (r2 + 2 * yy * yy) + 2 * p2 * xx * yy,
        )
    )


def _as_D(D: ArrayLike) -> NDArray[np.float64]:
    """``(k1, k2, p1, p2, k3)`` from 4 or 5 coefficients (or more, all zero beyond)."""
    d = np.asarray(D, dtype=float).reshape(-1)
    if d.size == 4:
        d = np.append(d, 0.0)
    if d.size < 5 or np.any(d[5:]) or not np.isfinite(d).all():
        raise ValueError(
            "D must hold OpenCV's (k1, k2, p1, p2[, k3]) (the rational, thin-prism "
            f"and tilt terms are not modelled), got {D!r}"
        )
    return d[:5].copy()


@dataclass(frozen=True, slots=True, eq=False)
class PerspectiveCamera(_WorldProjection):
    """Pinhole camera looking forward, optical axis along the heading.

    Optical frame as in OpenCV: x to the right, y down, z forward. A local point ``d``
    has optical coordinates ``(q_x, -(z - height), q_y)``; its normalised point ``x =
    (x/z, y/z)`` goes through the distortion ``D`` and then ``K`` to pixels (``u = fx
    xd + s yd + cx``, ``v = fy yd + cy``). It is seen when ``z > near``, the pixel is
    in the image and (with distortion) undistorting the pixel gives the point back.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (px).
    image_size : tuple of int
        ``(width, height)`` (px).
    height : float
        Height of the optical centre above the ground (m).
    near : float
        Smallest depth imaged (m).
    D : ndarray, shape (5,)
        ``(k1, k2, p1, p2, k3)``; 4 coefficients are read with ``k3 = 0``.
    bearing_method : str
        ``"centre"`` (``x_n = (u - cx) / fx``, the weak calibration) or
        ``"calibrated"`` (the whole model; module docstring).
    """

    K: NDArray[np.float64] = field(
        default_factory=lambda: np.array(
            [[400.0, 0.0, PAPER_CENTER[0]], [0.0, 400.0, PAPER_CENTER[1]], [0, 0, 1]]
        )
    )
    image_size: tuple[int, int] = PAPER_SIZE
    height: float = 1.0
    near: float = 0.1
    D: NDArray[np.float64] = field(default_factory=lambda: np.zeros(5))
    bearing_method: str = "centre"

    def __post_init__(self) -> None:
        if self.bearing_method not in ("centre", "calibrated"):
            raise ValueError(
                f"bearing_method = {self.bearing_method!r}: expected 'centre' (u_n = "
                "(u - cx) / fx, the weak calibration) or 'calibrated'"
            )
        object.__setattr__(self, "K", _as_K(self.K))
        object.__setattr__(self, "D", _as_D(self.D))
        object.__setattr__(self, "image_size", tuple(int(s) for s in self.image_size))

    @classmethod
    def from_calibration(
        cls, K: ArrayLike, D: ArrayLike, image_size: ArrayLike, **mount
    ) -> PerspectiveCamera:
        """Camera from the outputs of ``cv2.calibrateCamera`` (any array shapes).

        Parameters
        ----------
        K : array_like, shape (3, 3)
            Camera matrix (px).
        D : array_like, size 4 or 5
            ``(k1, k2, p1, p2[, k3])`` (``cv2.calibrateCamera`` returns a (1, 5)
            array; longer ones only with zeros beyond ``k3``).
        image_size : array_like, shape (2,)
            ``(width, height)`` (px), the ``imageSize`` passed to the calibration.
        **mount
            ``height``, ``near``, ``bearing_method``.

        Returns
        -------
        PerspectiveCamera
        """
        w, h = (int(s) for s in np.asarray(image_size).reshape(2))
        return cls(K=np.asarray(K, float), D=_as_D(D), image_size=(w, h), **mount)

    @property
    def center(self) -> NDArray[np.float64]:
        """Principal point ``(cx, cy)`` (px)."""
        return self.K[:2, 2].copy()

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad) between the image's left and right edges.

        Along the principal row ``v = cy``, through the whole model (nan when a lens
        folds before the edges).
        """
        w, cy = self.image_size[0], self.K[1, 2]
        x = self.normalised(np.array([[w - 0.5, cy], [-0.5, cy]]))[:, 0]
        return float(np.arctan(x[0]) - np.arctan(x[1]))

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
            Depth beyond ``near``, the pixel inside the image and (with distortion)
            on the branch of the distortion that undistortion inverts.
        """
        d = np.atleast_2d(np.asarray(d, dtype=float))
        z = d[:, 1]
        ok = z > self.near
        uv = np.full((d.shape[0], 2), np.nan)
        K = self.K
        if np.any(self.D):
            x = np.column_stack((d[ok, 0] / z[ok], -d[ok, 2] / z[ok]))
            xd = _distort(x, self.D)
            uv[ok, 0] = K[0, 0] * xd[:, 0] + K[0, 1] * xd[:, 1] + K[0, 2]
            uv[ok, 1] = K[1, 1] * xd[:, 1] + K[1, 2]
            back = np.abs(self.normalised(uv[ok]) - x).max(axis=1, initial=0.0)
            ok[ok] = back < _ROUND_TRIP
        else:  # K[0, 1] = 0 adds an exact 0: the skew-free arithmetic, bit for bit
            uv[ok, 0] = K[0, 0] * d[ok, 0] / z[ok] + K[0, 1] * (-d[ok, 2] / z[ok])
            uv[ok, 0] += K[0, 2]
            uv[ok, 1] = -K[1, 1] * d[ok, 2] / z[ok] + K[1, 2]
        w, h = self.image_size
        with np.errstate(invalid="ignore"):
            inside = (uv[:, 0] > -0.5) & (uv[:, 0] < w - 0.5)
            inside &= (uv[:, 1] > -0.5) & (uv[:, 1] < h - 0.5)
        return uv, ok & inside

    def normalised(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Undistorted normalised points ``(x/z, y/z)`` (n, 2) of pixels (n, 2).

        The inverse of the whole model: ``K`` with its skew, then the distortion by
        ``cv2.undistortPoints`` (on the pixels with the skew removed, as OpenCV's
        pinhole functions ignore ``K[0, 1]``), iterated to convergence.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n, 2)
            Normalised coordinates, x to the right and y down (dimensionless); nan
            for a pixel that no point maps to (beyond the image of the distortion's
            fold, where the iteration does not converge).
        """
        p = np.atleast_2d(np.asarray(uv, dtype=float))
        K = self.K
        yd = (p[:, 1] - K[1, 2]) / K[1, 1]
        if not np.any(self.D):
            xd = (p[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
            return np.column_stack((xd, yd))
        K0 = K.copy()
        K0[0, 1] = 0.0
        straight = np.column_stack((p[:, 0] - K[0, 1] * yd, p[:, 1]))
        if not len(p):
            return np.zeros((0, 2))
        x = cv2.undistortPoints(
            straight.reshape(-1, 1, 2), K0, self.D, criteria=_UNDISTORT
        )
        x = np.asarray(x, dtype=np.float64).reshape(-1, 2)
        xd = np.column_stack(((straight[:, 0] - K[0, 2]) / K[0, 0], yd))
        with np.errstate(invalid="ignore"):
            lost = ~(np.abs(_distort(x, self.D) - xd).max(axis=1) < _NO_RAY)
        x[lost] = np.nan
        return x

    def rays(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit local directions (n, 3) (right, forward, up) of pixels (n, 2).

        The whole model (:meth:`normalised`), whatever ``bearing_method``.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n, 3)
            Unit directions (right, forward, up) in the local frame.
        """
        x = self.normalised(uv)
        r = np.column_stack((x[:, 0], np.ones(len(x)), -x[:, 1]))
        return r / np.linalg.norm(r, axis=1, keepdims=True)

    def points_1d(self, uv: ArrayLike) -> NDArray[np.float64]:
        """1D projective points ``(u_n, 1)`` (n, 2) of pixels (theory §1).

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px); only ``u`` is used by the ``"centre"`` method.

        Returns
        -------
        ndarray, shape (n, 2)
            ``(u_n, 1)``: ``u_n = (u - cx) / fx`` (``"centre"``) or the normalised
            abscissa of the whole model (``"calibrated"``, :meth:`normalised`)
            (dimensionless).
        """
        if self.bearing_method == "calibrated":
            un = self.normalised(uv)[:, 0]
        else:
            p = np.atleast_2d(np.asarray(uv, dtype=float))
            un = (p[:, 0] - self.K[0, 2]) / self.K[0, 0]
        return np.column_stack((un, np.ones_like(un)))

    def bearing(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Bearings ``atan(u_n)`` (rad) of pixels (n, 2), as ``bearing_method`` says.

        ``"centre"``: ``u_n = (u - cx) / fx``, exact only without skew and
        distortion; ``"calibrated"``: the whole model (:meth:`points_1d`).

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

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
