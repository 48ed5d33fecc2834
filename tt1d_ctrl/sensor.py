"""The measurement path: bearings of landmarks and the tensor estimated from them.

:class:`BearingSensor` is an ideal central camera that returns bearings (SPEC §1) with
Gaussian noise, wrong correspondences (outliers) and dropped points. The images of
camera 1 (auxiliary view) and camera 3 (target view) are taken once, with their own
noise; the current view is taken at every step.

:class:`TensorMeter` turns bearing triplets into the normalised tensor ``N = T / T121``
at every step (calibrated 5-point method; RANSAC when outliers are configured) and
says whether the estimate is *determined*: its null space must be one-dimensional,
i.e. the two smallest singular values must differ by the factor ``min_gap``. It is
not when camera 2 is at camera 1 (SPEC §8, E13), which is where the run starts when
camera 1 is the initial view. Nothing here sees the true pose except the sensor's
own projection of the landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import I121, bearings, wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.estimation import TensorEstimate, estimate_tensor
from tt1d_ctrl.fixed_views import FixedViewsEstimator
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.scenario import CameraParams, SensorParams

__all__ = [
    "T121_ZERO",
    "BearingSensor",
    "CentreError",
    "TensorMeasurement",
    "TensorMeter",
    "determination_function",
    "view_function",
]

_TARGET = np.zeros(3)

#: The message of a determined estimate that cannot be normalised.
T121_ZERO = "estimated T121 = 0: cannot normalise"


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
    :func:`tt1d_ctrl.conventions.bearings` (SPEC §1), not wrapped. ``offset`` (n,)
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


@cache
def determination_function(k: int) -> ca.Function:
    """``determination(T, s, min_gap) -> (N, gap, determined, degenerate)``.

    The rule of :class:`TensorMeter`: the estimate ``T`` (8,) is *determined* when
    the ratio ``gap`` of its two smallest singular values (``s``, (k,), descending;
    the smallest floored at ``1e-15 s[0]``) is at least ``min_gap``; ``N = T / T121``
    (0 where ``degenerate``, ``|T121| < 1e-9``: a unit ``T`` cannot be normalised).
    Flags are 0 or 1.
    """
    T, s, min_gap = ca.SX.sym("T", 8), ca.SX.sym("s", k), ca.SX.sym("min_gap")
    gap = s[k - 2] / ca.fmax(s[k - 1], 1e-15 * s[0])
    degenerate = ca.fabs(T[I121]) < 1e-9
    N = ca.if_else(degenerate, ca.DM.zeros(8), T / T[I121])
    return ca.Function(
        "determination", [T, s, min_gap], [N, gap, gap >= min_gap, degenerate],
        ["T", "s", "min_gap"], ["N", "gap", "determined", "degenerate"],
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
        from tt1d_ctrl.rendered_sensor import known_camera, make_camera  # OpenCV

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


@dataclass(frozen=True, slots=True)
class TensorMeasurement:
    """One normalised tensor measurement.

    ``N`` (8,) normalised tensor (``T / T121``); ``determined``: the estimate has a
    one-dimensional null space (``gap >= min_gap``); ``gap``: ratio of the two smallest
    singular values; ``n_used``: triplets used (inliers for RANSAC);
    ``t121_crossed``: the normalising element has changed sign since the first
    determined measurement, so ``N`` has jumped through infinity (SPEC §2: the
    normalisation breaks down where T121 = 0); ``cov`` (8, 8): first-order covariance
    of ``N`` from the fit's residuals, when the meter was asked for it.
    """

    N: NDArray[np.float64]
    determined: bool
    gap: float
    n_used: int
    t121_crossed: bool = False
    cov: NDArray[np.float64] | None = None


class TensorMeter:
    """Normalised tensor from bearing triplets, every step.

    Parameters
    ----------
    params : SensorParams
        Mode ("estimated" or "analytic"), RANSAC threshold, ``min_gap``.
    camera1 : ndarray, shape (3,)
        True pose of camera 1: used **only** in the analytic mode (ground truth, for
        analysis), never by the estimated mode.
    seed : int
        Seed of the RANSAC sampling.
    covariance : bool
        Also estimate the covariance of ``N`` (for the EKF's measurement noise).
    """

    def __init__(
        self,
        params: SensorParams,
        camera1: NDArray[np.float64],
        seed: int = 0,
        covariance: bool = False,
    ) -> None:
        self.params = params
        self.covariance = covariance
        self._rng = np.random.default_rng(seed)
        self._analytic = Evaluator("tensor_from_poses")
        self._analytic.inputs[0][...] = camera1
        self._fixed: FixedViewsEstimator | None = None
        self._decide = Evaluator(determination_function(6))
        self._decide.inputs[2][...] = params.min_gap
        self._last: NDArray[np.float64] | None = None  # last determined T, sign-tracked
        self._sign = 0.0  # sign of T121 in the first determined measurement

    def _crossed(self, T: NDArray[np.float64]) -> bool:
        """Track the sign of T121 along the run; True once it differs from the start.

        An estimate's overall sign is arbitrary; consecutive estimates are aligned
        with each other (their dot product is positive when the pose moves little
        between steps), so the sign of the aligned T121 follows the metric one.
        """
        unit = T  # unit norm (the estimates are; analytic() normalises)
        if self._last is None:
            self._sign = -1.0 if unit[I121] < 0 else 1.0
        elif float(unit @ self._last) < 0:
            unit = -unit
        self._last = unit
        t121 = float(unit[I121])
        return t121 * self._sign < 0

    def analytic(self, pose: NDArray[np.float64]) -> TensorMeasurement:
        """The exact normalised tensor of the true ``pose`` (analysis only).

        Parameters
        ----------
        pose : ndarray, shape (3,)
            True pose of the current view, camera 2 (m, m, rad).

        Returns
        -------
        TensorMeasurement
            ``N = T / T121`` of the generated ``tensor_from_poses`` (camera 1 from
            the constructor), ``determined`` True, ``gap`` infinite, ``n_used`` 0;
            ``t121_crossed`` tracked along the calls.

        Raises
        ------
        DegenerateGeometryError
            If ``T121`` vanishes (the normalisation is undefined).
        """
        self._analytic.inputs[1][...] = pose
        (T,) = self._analytic.run()
        if abs(T[I121]) < 1e-12 * max(1.0, float(np.abs(T).max())):
            raise DegenerateGeometryError("T121 = 0: the normalisation is undefined")
        crossed = self._crossed(T / np.sqrt(T @ T))
        return TensorMeasurement(T / T[I121], True, np.inf, 0, crossed)

    def estimate(
        self,
        theta1: NDArray[np.float64],
        theta2: NDArray[np.float64],
        theta3: NDArray[np.float64],
    ) -> TensorMeasurement:
        """Estimate ``N`` from bearing triplets (rad), flagging an undetermined one.

        Calibrated 5-point estimate (:func:`~tt1d_ctrl.estimation.estimate_tensor`),
        with RANSAC when ``params.outlier_fraction > 0``.

        Parameters
        ----------
        theta1, theta2, theta3 : ndarray, shape (m,)
            Bearings (rad) of the same points in cameras 1, 2 (current) and 3.

        Returns
        -------
        TensorMeasurement
            ``determined`` when the two smallest singular values differ by at least
            ``params.min_gap``; an undetermined estimate with ``T121 = 0`` has
            ``N = 0``. ``cov`` only when determined and the meter was built with
            ``covariance=True``.

        Raises
        ------
        DegenerateGeometryError
            If fewer than 5 triplets are given, or a determined estimate has
            ``T121 = 0``.
        """
        p = self.params
        if theta1.shape[0] < 5:
            raise DegenerateGeometryError(
                f"only {theta1.shape[0]} bearing triplets survive; the calibrated "
                "estimate needs at least 5"
            )
        est = estimate_tensor(
            theta1,
            theta2,
            theta3,
            ransac=p.outlier_fraction > 0,
            threshold=p.ransac_threshold,
            rng=self._rng,
            covariance=self.covariance,
            residuals=False,
        )
        return self._measurement(est)

    @property
    def fixed_views(self) -> FixedViewsEstimator | None:
        """The estimator of :meth:`fix_views`, or None before it is called."""
        return self._fixed

    def fix_views(
        self, theta1: NDArray[np.float64], theta3: NDArray[np.float64]
    ) -> None:
        """Fix the bearings of cameras 1 and 3 for :meth:`estimate_current`.

        For a sensor whose every landmark is seen in every view (no outliers, no
        dropped points): the estimate is then that of :meth:`estimate` on the same
        triplets, computed with :class:`~tt1d_ctrl.fixed_views.FixedViewsEstimator`.

        Parameters
        ----------
        theta1, theta3 : ndarray, shape (n,)
            Bearings (rad) of the landmarks in camera 1 and camera 3.

        Raises
        ------
        DegenerateGeometryError
            If fewer than 5 landmarks are given.
        """
        self._fixed = FixedViewsEstimator(theta1, theta3, covariance=self.covariance)

    def estimate_current(self, theta2: NDArray[np.float64]) -> TensorMeasurement:
        """:meth:`estimate` from the current bearings, views 1 and 3 fixed before.

        Parameters
        ----------
        theta2 : ndarray, shape (n,)
            Bearings (rad) of the landmarks in camera 2, in the order given to
            :meth:`fix_views`.

        Returns
        -------
        TensorMeasurement
            As :meth:`estimate`.

        Raises
        ------
        RuntimeError
            If :meth:`fix_views` was not called.
        """
        fixed = self._fixed
        if fixed is None:
            raise RuntimeError("TensorMeter.fix_views() must be called first")
        fit = fixed.fit(theta2)  # no TensorEstimate: the loop needs only these
        cov = fit.cov if self.covariance and fit.dim == 1 else None
        return self._measure(fit.T, fit.s, cov, fixed.n)

    def _measurement(self, est: TensorEstimate) -> TensorMeasurement:
        """The measurement of an estimate: determined, normalised, sign-tracked."""
        n_used = int(est.inliers.sum())
        return self._measure(est.T, est.singular_values, est.covariance, n_used)

    def _measure(
        self,
        T: NDArray[np.float64],
        sv: NDArray[np.float64],
        cov: NDArray[np.float64] | None,
        n_used: int,
    ) -> TensorMeasurement:
        """The measurement of a unit tensor ``T`` with its singular values ``sv``."""
        ev = self._decide
        ev.inputs[0][...], ev.inputs[1][...] = T, sv
        N, gap, determined, degenerate = ev.run()
        gap_f, is_determined = float(gap[0]), bool(determined[0])
        if degenerate[0]:
            if is_determined:
                raise DegenerateGeometryError(T121_ZERO)
            return TensorMeasurement(np.zeros(8), False, gap_f, n_used)
        crossed = self._crossed(T) if is_determined else False
        cov = cov if is_determined else None
        return TensorMeasurement(N.copy(), is_determined, gap_f, n_used, crossed, cov)
