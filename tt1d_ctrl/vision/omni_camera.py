"""Central catadioptric camera: Mei's unified sphere model in ``cv2.omnidir`` form.

:class:`OmniCamera` is Mei's unified sphere model with the parameters and formulas of
OpenCV's ``cv2.omnidir`` (``K`` with ``fx, fy, skew, cx, cy``; mirror parameter
``xi``; distortion ``D = (k1, k2, p1, p2)``), so that the output of
``cv2.omnidir.calibrate`` loads directly (:meth:`OmniCamera.from_omnidir`,
:func:`load_omnidir_calibration`). Its default is the paper's: 800x600 images,
projection centre (404, 316), a camera looking up into a hyperbolic mirror. Local
coordinates, pixels and the weak calibration of its bearings (the projection centre
and the mounting only) are those of :mod:`tt1d_ctrl.vision.camera_base`.

**The mirror flip.** A camera looking up into a mirror (the paper's "hypercatadioptric
system looking upwards") sees the world from below: its image is the *mirror image*
of a top view, so with the heading at the top of the image an object to the robot's
right appears on the left. ``mirrored=True`` states this (the default);
``mirrored=False`` is a camera looking down into a mirror below it, whose image is a
direct top view. Either way the optics contain one reflection, so the map from the
local frame to the unified model's frame is improper (determinant -1): the sphere's z
axis points towards the camera (the image centre shows the camera's own reflection)
while the image axes keep the world's azimuths. The tests check the default against
a ray-traced hyperboloid imaged by a pinhole, independently of the unified model.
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
    bearing_from_pixel,
)

__all__ = ["OmniCamera"]


def _distort(x: NDArray, D: NDArray) -> NDArray:
    """Radial-tangential distortion of normalised points (n, 2), as in cv2.omnidir."""
    k1, k2, p1, p2 = D
    r2 = (x * x).sum(1)
    radial = 1.0 + k1 * r2 + k2 * r2 * r2
    xx, yy = x[:, 0], x[:, 1]
    return np.column_stack(
        (
            xx * radial + 2 * p1 * xx * yy + p2 * (r2 + 2 * xx * xx),
            yy * radial + p1 * (r2 + 2 * yy * yy) + 2 * p2 * xx * yy,
        )
    )


def _undistort(xd: NDArray, D: NDArray, iterations: int = 20) -> NDArray:
    """Invert :func:`_distort` by fixed-point iteration (as cv2.omnidir does)."""
    if not np.any(D):
        return xd
    k1, k2, p1, p2 = D
    x = xd.copy()
    for _ in range(iterations):
        r2 = (x * x).sum(1)
        radial = 1.0 + k1 * r2 + k2 * r2 * r2
        xx, yy = x[:, 0], x[:, 1]
        dx = 2 * p1 * xx * yy + p2 * (r2 + 2 * xx * xx)
        dy = p1 * (r2 + 2 * yy * yy) + 2 * p2 * xx * yy
        x = np.column_stack(((xd[:, 0] - dx) / radial, (xd[:, 1] - dy) / radial))
    return x


@dataclass(frozen=True, slots=True, eq=False)
class OmniCamera(_WorldProjection):
    """Central catadioptric camera, unified sphere model in ``cv2.omnidir`` form.

    A model-frame point ``X`` goes to the unit sphere, ``Xs = X / |X|``, then to the
    normalised plane ``x = (Xs_x, Xs_y) / (Xs_z + xi)``, then through the distortion
    ``D`` and ``K`` to pixels. It is seen when ``Xs_z + xi > 0`` and its pixel lies
    between ``blind_radius`` and ``rim_radius`` of the projection centre.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (px).
    xi : float
        Mirror parameter (0: pinhole; 1: parabolic mirror; hyperbolic in between).
    D : ndarray, shape (4,)
        ``(k1, k2, p1, p2)``.
    image_size : tuple of int
        ``(width, height)`` (px).
    height : float
        Height of the single effective viewpoint above the ground (m).
    mirrored : bool
        The camera looks up into the mirror, so the image is a mirror image of a top
        view (module docstring); False: it looks down into a mirror below it.
    forward : float
        Image angle (rad, from +u towards +v) at which the heading appears.
    rim_radius, blind_radius : float
        Outer edge of the mirror and radius of the camera's own reflection (px).
    """

    K: NDArray[np.float64] = field(
        default_factory=lambda: np.array(
            [[130.0, 0.0, PAPER_CENTER[0]], [0.0, 130.0, PAPER_CENTER[1]], [0, 0, 1]]
        )
    )
    xi: float = 0.9
    D: NDArray[np.float64] = field(default_factory=lambda: np.zeros(4))
    image_size: tuple[int, int] = PAPER_SIZE
    height: float = 1.0
    mirrored: bool = True
    forward: float = -np.pi / 2
    rim_radius: float = 280.0
    blind_radius: float = 30.0
    bearing_method: str = "centre"
    mount: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        K = _as_K(self.K)
        D = np.asarray(self.D, dtype=float).reshape(-1)
        if D.shape != (4,) or not np.isfinite(D).all():
            raise ValueError(f"D must hold (k1, k2, p1, p2), got {self.D!r}")
        if not (np.isfinite(self.xi) and 0 <= self.xi):
            raise ValueError(f"xi must be finite and >= 0, got {self.xi}")
        if not 0 <= self.blind_radius < self.rim_radius:
            raise ValueError("need 0 <= blind_radius < rim_radius (px)")
        if self.bearing_method not in ("centre", "calibrated"):
            raise ValueError(
                f"bearing_method = {self.bearing_method!r}: expected 'centre' (the "
                "projection centre only, the paper's weak calibration) or 'calibrated'"
            )
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "xi", float(self.xi))
        object.__setattr__(self, "image_size", tuple(int(s) for s in self.image_size))
        object.__setattr__(self, "mount", self._mount_matrix())

    @classmethod
    def from_omnidir(
        cls, K: ArrayLike, xi: ArrayLike, D: ArrayLike, image_size: ArrayLike, **mount
    ) -> OmniCamera:
        """Camera from the outputs of ``cv2.omnidir.calibrate`` (any array shapes).

        Parameters
        ----------
        K : array_like, shape (3, 3)
            Camera matrix.
        xi : array_like, size 1
            Mirror parameter (``cv2.omnidir`` returns a (1, 1) array).
        D : array_like, size 4
            ``(k1, k2, p1, p2)`` (``cv2.omnidir`` returns a (1, 4) array).
        image_size : array_like, shape (2,)
            ``(width, height)`` (px), the ``size`` passed to the calibration.
        **mount
            ``height``, ``mirrored``, ``forward``, ``rim_radius``, ``blind_radius``.

        Returns
        -------
        OmniCamera
        """
        xi_value = float(np.asarray(xi, dtype=float).reshape(-1)[0])
        w, h = (int(s) for s in np.asarray(image_size).reshape(2))
        return cls(
            K=np.asarray(K, float),
            xi=xi_value,
            D=np.asarray(D, float).reshape(-1),
            image_size=(w, h),
            **mount,
        )

    @property
    def center(self) -> NDArray[np.float64]:
        """Projection centre ``(cx, cy)`` (px): all the calibration bearings use."""
        return self.K[:2, 2].copy()

    def _mount_matrix(self) -> NDArray[np.float64]:
        """3x3 map ``mount`` from local ``(right, forward, up)`` to the model frame.

        Orthogonal: its transpose maps model rays back. Determinant -1 when mirrored.
        """
        s, c = np.sin(self.forward), np.cos(self.forward)
        if self.mirrored:  # image angle gamma = forward - theta; z towards the camera
            B = np.array([[s, c], [-c, s]])
        else:  # gamma = forward + theta
            B = np.array([[-s, c], [c, s]])
        M = np.zeros((3, 3))
        M[:2, :2] = B
        M[2, 2] = -1.0 if self.mirrored else 1.0
        return M

    def to_model(self, d: ArrayLike) -> NDArray[np.float64]:
        """Model-frame coordinates (n, 3) of local points ``d`` (n, 3) (m).

        Parameters
        ----------
        d : array_like, shape (n, 3)
            Local coordinates (right, forward, up) from the viewpoint (m).

        Returns
        -------
        ndarray, shape (n, 3)
            The same points in the unified model's frame (m), ``d @ mount.T``.
        """
        return np.atleast_2d(np.asarray(d, dtype=float)) @ self.mount.T

    def from_model(self, X: ArrayLike) -> NDArray[np.float64]:
        """Local coordinates (n, 3) of model-frame points or rays ``X`` (n, 3).

        Parameters
        ----------
        X : array_like, shape (n, 3)
            Points (m) or directions in the unified model's frame.

        Returns
        -------
        ndarray, shape (n, 3)
            The same points or directions in the local frame (right, forward, up),
            ``X @ mount``.
        """
        return np.atleast_2d(np.asarray(X, dtype=float)) @ self.mount

    def project_model(self, X: ArrayLike) -> tuple[NDArray, NDArray[np.bool_]]:
        """Pixels of model-frame points, the formula of ``cv2.omnidir.projectPoints``.

        Parameters
        ----------
        X : array_like, shape (n, 3)
            Points in the model frame (m, any scale).

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (nan where the point cannot be imaged, ``Xs_z + xi <= 0``).
        visible : ndarray of bool, shape (n,)
            Imaged, and between the blind and rim radii.
        """
        P = np.atleast_2d(np.asarray(X, dtype=float))
        Xs = P / np.linalg.norm(P, axis=1, keepdims=True)
        den = Xs[:, 2] + self.xi
        ok = den > 1e-9
        x = np.full((P.shape[0], 2), np.nan)
        x[ok] = Xs[ok, :2] / den[ok, None]
        xd = _distort(x, self.D)
        K = self.K
        uv = np.column_stack(
            (
                K[0, 0] * xd[:, 0] + K[0, 1] * xd[:, 1] + K[0, 2],
                K[1, 1] * xd[:, 1] + K[1, 2],
            )
        )
        r = np.hypot(uv[:, 0] - K[0, 2], uv[:, 1] - K[1, 2])
        with np.errstate(invalid="ignore"):
            visible = ok & (r <= self.rim_radius) & (r >= self.blind_radius)
        return uv, visible

    def unproject_model(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit rays (n, 3) in the model frame of pixels (n, 2): the inverse map.

        Undoes ``K``, then the distortion ``D`` (by fixed-point iteration), then lifts
        the normalised point to the unit sphere.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n, 3)
            Unit rays in the unified model's frame.
        """
        p = np.atleast_2d(np.asarray(uv, dtype=float))
        K = self.K
        yd = (p[:, 1] - K[1, 2]) / K[1, 1]
        xd = (p[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        x = _undistort(np.column_stack((xd, yd)), self.D)
        r2 = (x * x).sum(1)
        lam = (self.xi + np.sqrt(1.0 + (1.0 - self.xi**2) * r2)) / (1.0 + r2)
        return np.column_stack((lam * x[:, 0], lam * x[:, 1], lam - self.xi))

    def project_local(self, d: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Pixels (n, 2) and visibility (n,) of local points ``d`` (n, 3) (m).

        Parameters
        ----------
        d : ndarray, shape (n, 3)
            Local coordinates (right, forward, up) from the viewpoint (m).

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Pixels (px); nan where the point cannot be imaged (``Xs_z + xi <= 0``).
        visible : ndarray of bool, shape (n,)
            Imaged, and between the blind and rim radii.
        """
        return self.project_model(self.to_model(d))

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
        return self.from_model(self.unproject_model(uv))

    def bearing(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Bearings (rad) of pixels (n, 2): weak or full calibration.

        ``bearing_method = "centre"`` (the paper's weak calibration): the image angle
        about the projection centre, :func:`bearing_from_pixel` with this camera's
        ``forward`` and ``mirrored``; exact only for a symmetric, undistorted camera.
        ``"calibrated"``: the direction of the exact unprojection :meth:`rays` (K,
        xi and the distortion, as ``cv2.omnidir.undistortPoints``), ``atan2(right,
        forward)``.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n,)
            Bearings (rad) in (-pi, pi], positive to the robot's right (theory §1).
        """
        if self.bearing_method == "calibrated":
            d = self.rays(uv)
            return np.arctan2(d[:, 0], d[:, 1])
        return bearing_from_pixel(
            uv, self.center, forward=self.forward, mirrored=self.mirrored
        )

    def view_mask(self) -> NDArray[np.uint8]:
        """255 inside the mirror's annulus (blind to rim radius), 0 elsewhere.

        Returns
        -------
        ndarray of uint8, shape (height, width)
            The annulus about the projection centre, drawn anti-aliased.
        """
        w, h = self.image_size
        m = np.zeros((h, w), np.uint8)
        c = (round(self.K[0, 2]), round(self.K[1, 2]))
        cv2.circle(m, c, int(self.rim_radius), 255, -1, cv2.LINE_AA)
        cv2.circle(m, c, int(np.ceil(self.blind_radius)), 0, -1, cv2.LINE_AA)
        return m
