"""From one observation of the current view to a tensor measurement.

:class:`Estimator` is the runtime controller's measurement path: bearings against
fixed views 1 and 3 (every landmark in every frame: the views are contracted once,
:class:`~tt1d_ctrl.geometry.fixed_views.FixedViewsEstimator`), bearing triplets, or
images it tracks itself (:class:`~tt1d_ctrl.vision.tracking.FeatureTracker`), each
turned into the normalised tensor by the :class:`~tt1d_ctrl.runtime.meter.TensorMeter`.
It never sees a pose.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.runtime.meter import TensorMeasurement, TensorMeter
from tt1d_ctrl.runtime.observation import Bearings, Image, Observation, Tensor, Triplets
from tt1d_ctrl.runtime.sensor_params import SensorParams
from tt1d_ctrl.vision.tracking import FeatureTracker

__all__ = ["Estimator"]


class Estimator:
    """Observation -> :class:`~tt1d_ctrl.runtime.meter.TensorMeasurement`.

    Parameters
    ----------
    params : SensorParams
        The estimator's settings (``min_gap``, RANSAC when ``outlier_fraction > 0``).
    seed : int
        Seed of RANSAC's draws.
    covariance : bool
        Also estimate the covariance of ``N`` (the PB filter's ``R``).
    views : tuple of ndarray, optional
        ``(theta1, theta3)`` (rad, (n,) each): views 1 and 3 of a sensor that sees
        every landmark in every frame, for :class:`Bearings` observations.
    tracker : FeatureTracker, optional
        For :class:`Image` observations: matches and tracks the current image
        against views 1 and 3.
    cov_scale : float
        Factor on the covariance of ``N`` from tracked images: a tracked bearing
        carries its track's drift since the last re-anchoring, the same error for up
        to ``redetect_every`` frames, which one frame's residuals cannot see (counting
        them as independent made the filter overconfident: mean NEES 1.5-11.3 on
        paper_pb_rendered seeds 0-11; as one measurement's worth, 0.17-1.65).

    Attributes
    ----------
    bearings : tuple of ndarray or None
        The triplets ``(theta1, theta2, theta3)`` (rad) of the last observation (None
        for an exact tensor), for cheirality (:mod:`tt1d_ctrl.control.polar`).
    index : ndarray or None
        With images: which correspondences the last triplets are.
    """

    def __init__(
        self,
        params: SensorParams,
        *,
        seed: int = 0,
        covariance: bool = False,
        views: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        tracker: FeatureTracker | None = None,
        cov_scale: float = 1.0,
    ) -> None:
        self.meter = TensorMeter(params, seed=seed, covariance=covariance)
        self.views = views
        self.tracker = tracker
        self.cov_scale = cov_scale
        if views is not None:
            self.meter.fix_views(*views)
        self.bearings: tuple[NDArray[np.float64], ...] | None = None
        self.index: NDArray[np.int_] | None = None

    def __call__(self, obs: Observation) -> TensorMeasurement:
        """The tensor measured from one observation of the current view.

        Parameters
        ----------
        obs : Bearings, Triplets, Image or Tensor
            The current view.

        Returns
        -------
        TensorMeasurement
            The normalised estimate, whether it is determined, its covariance.

        Raises
        ------
        ValueError
            An observation this estimator was not built for (bearings without fixed
            views, an image without a tracker).
        DegenerateGeometryError, TrackingLostError
            Too few triplets, a determined estimate that cannot be normalised, or too
            few tracks.
        """
        if isinstance(obs, Tensor):
            self.bearings = None
            return obs.measurement
        if isinstance(obs, Bearings):
            if self.views is None:
                raise ValueError(
                    "Bearings need the fixed views 1 and 3 (Estimator(views=...)); "
                    "give Triplets otherwise"
                )
            self.bearings = (self.views[0], obs.theta2, self.views[1])
            return self.meter.estimate_current(obs.theta2, obs.rows, obs.fit)
        if isinstance(obs, Image):
            if self.tracker is None:
                raise ValueError("an Image needs a tracker (Estimator(tracker=...))")
            self.bearings = self.index = None  # until the tracker has succeeded
            image = obs.image
            if image.ndim == 3:  # BGR, as cameras and cv_bridge give it
                image = np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), np.uint8)
            th1, th2, th3, index = self.tracker.step(image)
            self.index = index
            self.bearings = (th1, th2, th3)  # kept even if the estimate fails
            m = self.meter.estimate(*self.bearings)
            if m.determined and not self.tracker.determined:
                # the tracker also checks s[-2] against its noise floor: at camera 1
                # its current image copies the initial one (theory §8, E13)
                m = replace(m, determined=False)
        elif isinstance(obs, Triplets):
            self.bearings = (obs.theta1, obs.theta2, obs.theta3)
            m = self.meter.estimate(*self.bearings)
        else:
            raise ValueError(
                f"unknown observation {type(obs).__name__}: expected Bearings, "
                "Triplets, Image or Tensor"
            )
        if m.cov is not None and self.cov_scale != 1.0:
            m = replace(m, cov=m.cov * self.cov_scale)
        return m
