"""The ideal bearing sensor: landmarks' bearings with noise, outliers and drops.

:class:`BearingSensor` is an ideal central camera that returns bearings (theory §1) with
Gaussian noise, wrong correspondences (outliers) and dropped points, and optionally
the systematic error of a wrong projection centre (:class:`CentreError`). The images
of camera 1 (auxiliary view) and camera 3 (target view) are taken once, with their
own noise; the current view is taken at every step. :func:`view_function` is its
view as one CasADi function. Nothing here but the projection sees the true pose.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.runtime.sensor_params import SensorParams
from tt1d_ctrl.vision.camera_params import CameraParams

__all__ = ["BearingSensor", "CentreError", "SensorParams", "view_function"]


_TARGET = np.zeros(3)


class BearingSensor:
    """Bearings of fixed landmarks from the three views, with configurable errors.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 3)
        Landmark positions (m); height is ignored (planar bearings).
    camera1 : ndarray, shape (3,)
        True pose of the auxiliary view (m, m, rad).
    params : SensorParams
        Noise (rad), outlier and dropout fractions.
    rng : numpy.random.Generator
        Source of every random error.
    camera : CameraParams, optional
        Only its ``center_error`` (px) is used: when nonzero, every landmark is
        projected with the omnidirectional model of ``camera`` and its bearing moves
        by the change of its image angle about ``center + center_error`` instead of
        ``center`` (the error a wrong projection centre makes, without rendering).
    """

    def __init__(
        self,
        landmarks: NDArray[np.float64],
        camera1: NDArray[np.float64],
        params: SensorParams,
        rng: np.random.Generator,
        *,
        camera: CameraParams | None = None,
    ) -> None:
        self.landmarks = np.asarray(landmarks, dtype=float)
        self.params = params
        self._rng = rng
        self._xy = self.landmarks[:, :2].copy()
        self._ev = Evaluator(view_function(self._xy.shape[0]))
        self._ev.inputs[1][...] = self._xy
        self._ev.inputs[2][...] = params.noise
        self._centre: CentreError | None = None
        if camera is not None and any(camera.center_error):
            self._centre = CentreError(camera, self.landmarks)
        bearings(camera1, self._xy)  # validates the landmarks and camera 1 once
        self.theta1 = self._view(camera1)
        self.theta3 = self._view(_TARGET)

    def _view(self, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        ev = self._ev
        ev.inputs[0][...] = pose
        if self._centre is not None:
            ev.inputs[4][...] = self._centre(pose)
        self.draw(ev.inputs[3])
        (theta,) = ev.run()
        return wrap_angle(theta)

    def draw(self, out: NDArray[np.float64]) -> NDArray[np.float64]:
        """Draw the standard normal noise of the next view into ``out`` (n,).

        What :meth:`current` draws for its ``sigma z`` term (:func:`view_function`),
        from the same stream; nothing without bearing noise.

        Parameters
        ----------
        out : ndarray, shape (n,)
            Contiguous float64 buffer.

        Returns
        -------
        ndarray
            ``out``.
        """
        if self.params.noise > 0:
            self._rng.standard_normal(out=out)
        return out

    @property
    def complete(self) -> bool:
        """Every landmark is seen, and matched, in every view (no outliers or drops)."""
        return self.params.outlier_fraction == 0 and self.params.dropout_fraction == 0

    def current(self, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        """Bearings (rad) of all the landmarks from ``pose``, with bearing noise only.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            True pose of the current view, camera 2 (m, m, rad).

        Returns
        -------
        ndarray, shape (n,)
            One bearing per landmark, in (-pi, pi]; what :meth:`measure` returns as
            ``theta2`` when the sensor is :attr:`complete`.
        """
        return self._view(pose)

    def measure(
        self, pose: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray]:
        """Bearing triplets of the landmarks seen from the current ``pose``.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            True pose of the current view, camera 2 (m, m, rad).

        Returns
        -------
        theta1, theta2, theta3 : ndarray, shape (m,)
            Bearings (rad) in cameras 1, 2 (current) and 3 of the points kept.
        index : ndarray of int, shape (m,)
            Which landmarks they are (dropped points are left out; an outlier keeps
            its index but its current bearing is a random direction).
        """
        p = self.params
        theta2 = self.current(pose)
        n = theta2.shape[0]
        index = np.arange(n)
        if p.dropout_fraction > 0:
            keep = self._rng.random(n) >= p.dropout_fraction
            index = index[keep]
        if p.outlier_fraction > 0:
            wrong = self._rng.random(index.shape[0]) < p.outlier_fraction
            theta2 = theta2.copy()
            theta2[index[wrong]] = self._rng.uniform(-np.pi, np.pi, int(wrong.sum()))
        return self.theta1[index], theta2[index], self.theta3[index], index


@cache
def view_function(n: int) -> ca.Function:
    """``bearing_view(pose, xy, sigma, z, offset) -> theta``: n noisy bearings (rad).

    ``theta = atan2(c dx + s dy, c dy - s dx) + offset + sigma z`` for landmarks at
    ``xy`` (n, 2) (m) seen from ``pose`` (m, m, rad), with ``(dx, dy) = xy - (x, y)``
    and ``(c, s)`` the cosine and sine of the heading: the convention of
    :func:`tt1d_ctrl.conventions.bearings` (theory §1), not wrapped. ``offset`` (n,)
    is a systematic error (:class:`CentreError`), ``z`` (n,) standard normal draws,
    ``sigma`` the noise std (rad).
    """
    pose, xy = ca.SX.sym("pose", 3), ca.SX.sym("xy", n, 2)
    sigma, z, offset = ca.SX.sym("sigma"), ca.SX.sym("z", n), ca.SX.sym("offset", n)
    c, s = ca.cos(pose[2]), ca.sin(pose[2])
    dx, dy = xy[:, 0] - pose[0], xy[:, 1] - pose[1]
    theta = ca.atan2(c * dx + s * dy, c * dy - s * dx) + offset + sigma * z
    return ca.Function(
        "bearing_view", [pose, xy, sigma, z, offset], [theta],
        ["pose", "xy", "sigma", "z", "offset"], ["theta"],
    )  # fmt: skip


class CentreError:
    """Bearing errors (rad) that a wrong projection centre makes, per landmark.

    Parameters
    ----------
    camera : CameraParams
        An omnidirectional camera (``model = "omni"``); ``center`` is the true
        projection centre, ``center + center_error`` the one bearings use (px).
    landmarks : ndarray, shape (n, 3)
        Landmark positions (m), heights included (they set the image radius).
    """

    def __init__(self, camera: CameraParams, landmarks: NDArray[np.float64]) -> None:
        from tt1d_ctrl.vision.camera_params import known_camera, make_camera

        self.true = make_camera(camera)
        self.known = known_camera(camera)
        self.landmarks = landmarks

    def __call__(self, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        """Error (rad) of each landmark's bearing from ``pose`` (m, m, rad), (n,).

        Parameters
        ----------
        pose : ndarray, shape (3,)
            True pose of the view (m, m, rad).

        Returns
        -------
        ndarray, shape (n,)
            ``bearing(pixel; center + center_error) - bearing(pixel; center)``,
            wrapped to (-pi, pi]; 0 for a landmark the model cannot image (too steep
            above the mirror: its image radius grows without bound towards that
            limit, where a centre error no longer moves the image angle).
        """
        uv, _ = self.true.project(pose, self.landmarks)
        imaged = np.isfinite(uv).all(axis=1)
        error = np.zeros(uv.shape[0])
        error[imaged] = wrap_angle(
            self.known.bearing(uv[imaged]) - self.true.bearing(uv[imaged])
        )
        return error
