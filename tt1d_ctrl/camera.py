"""Camera models: a central catadioptric camera (unified sphere model) and a pinhole.

Both cameras ride on the robot with their single effective viewpoint at the camera
centre of SPEC §1, ``height`` metres above the ground. A world point ``P = (x, y, z)``
has *local* coordinates ``d = (q_x, q_y, z - height)``: to the right, ahead, and
above the viewpoint (``q`` from :func:`tt1d_ctrl.conventions.camera_coordinates`).
Each camera maps ``d`` to its own optical frame and then to pixels ``(u, v)``
(``u`` to the right of the image, ``v`` down, origin at the top-left pixel's centre).

:class:`OmniCamera` is Mei's unified sphere model with the parameters and formulas of
OpenCV's ``cv2.omnidir`` (``K`` with ``fx, fy, skew, cx, cy``; mirror parameter
``xi``; distortion ``D = (k1, k2, p1, p2)``), so that the output of
``cv2.omnidir.calibrate`` loads directly (:meth:`OmniCamera.from_omnidir`,
:func:`load_omnidir_calibration`). Its default is the paper's: 800x600 images,
projection centre (404, 316), a camera looking up into a hyperbolic mirror.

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

**Weak calibration.** :func:`bearing_from_pixel` needs only the projection centre and
the mounting (where the heading appears in the image, and whether the image is
mirrored): for a model with ``fx = fy``, no skew and no tangential distortion the
image azimuth about the centre equals the world azimuth (radial distortion does not
change it), so the focal lengths, ``xi`` and ``k1, k2`` are not needed. A pinhole
camera needs ``cx`` and ``fx``: its 1D projection ``p = (u_n, 1)`` with
``u_n = (u - cx) / fx`` (SPEC §1); with pixels instead of ``u_n`` the calibration
constraints of the 5-point method do not hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import camera_coordinates, wrap_angle

__all__ = [
    "Camera",
    "OmniCamera",
    "PerspectiveCamera",
    "bearing_from_pixel",
    "load_omnidir_calibration",
]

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
        """Bearings (rad, SPEC §1) of pixels (n, 2), from the weak calibration.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n,)
            Bearings (rad), positive to the robot's right (SPEC §1).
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
        Bearings (rad) in (-pi, pi], positive to the robot's right (SPEC §1).
    """
    p = np.atleast_2d(np.asarray(uv, dtype=float))
    c = np.asarray(center, dtype=float)
    gamma = np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0])
    sign = -1.0 if mirrored else 1.0
    return wrap_angle(sign * (gamma - forward))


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
        """Bearings (rad) of pixels (n, 2), from the projection centre only.

        Uses :func:`bearing_from_pixel` with this camera's ``forward`` and
        ``mirrored``.

        Parameters
        ----------
        uv : array_like, shape (n, 2)
            Pixel coordinates (px).

        Returns
        -------
        ndarray, shape (n,)
            Bearings (rad) in (-pi, pi], positive to the robot's right (SPEC §1).
        """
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
        """1D projective points ``(u_n, 1)`` (n, 2) of pixels (SPEC §1).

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
            Bearings (rad) in (-pi/2, pi/2), positive to the robot's right (SPEC §1).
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


_CALIBRATION_NODES = (
    "K camera_matrix xi D distortion_coefficients image_size size image_width "
    "image_height"
).split()


def load_omnidir_calibration(path: str | Path, **mount: Any) -> OmniCamera:
    """Load a ``cv2.omnidir.calibrate`` result saved to a file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` with arrays ``K``, ``xi``, ``D`` and ``image_size`` (or ``size``), or
        an OpenCV ``FileStorage`` file (``.yml``, ``.yaml``, ``.xml``, ``.json``) with
        nodes ``K`` (or ``camera_matrix``), ``xi``, ``D`` (or
        ``distortion_coefficients``) and ``image_width``/``image_height`` (or
        ``image_size``).
    **mount
        Mounting of :class:`OmniCamera` (``height``, ``mirrored``, ``forward``,
        ``rim_radius``, ``blind_radius``).

    Returns
    -------
    OmniCamera

    Raises
    ------
    ValueError
        Missing file, unknown format, or a missing or invalid parameter.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such calibration file")
    values: dict[str, Any] = {}
    if p.suffix == ".npz":
        with np.load(p) as data:
            values = {k: data[k] for k in data.files}
    elif p.suffix in (".yml", ".yaml", ".xml", ".json"):
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
        try:
            for name in _CALIBRATION_NODES:
                node = fs.getNode(name)
                if node.empty():
                    continue
                if node.isReal() or node.isInt():
                    values[name] = node.real()
                elif node.isSeq():
                    values[name] = [node.at(i).real() for i in range(node.size())]
                else:
                    values[name] = node.mat()
        finally:
            fs.release()
    else:
        raise ValueError(f"{p}: expected .npz, .yml, .yaml, .xml or .json")

    def get(*names: str) -> Any:
        for n in names:
            if n in values:
                return values[n]
        raise ValueError(f"{p}: missing {' or '.join(names)}")

    K, xi, D = get("K", "camera_matrix"), get("xi"), get("D", "distortion_coefficients")
    if "image_width" in values and "image_height" in values:
        size = (values["image_width"], values["image_height"])
    else:
        size = get("image_size", "size")
    try:
        return OmniCamera.from_omnidir(K, xi, D, np.asarray(size, float), **mount)
    except (TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"{p}: invalid calibration ({exc})") from None
