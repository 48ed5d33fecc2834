"""The feature tracker of a ``[camera]`` table: one construction for every client.

The simulator's rendered sensor and ``tt1d replay`` build the
:class:`~tt1d_ctrl.vision.tracking.FeatureTracker` the same way, so that a replay of
a rendered run tracks exactly as the run did: the settings from the camera table
(:func:`tracker_params`) and the random stream :data:`TRACKER_STREAM` of the seed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.camera_params import CameraParams, known_camera
from tt1d_ctrl.vision.tracker_params import TrackerParams
from tt1d_ctrl.vision.tracking import FeatureTracker

__all__ = ["TRACKER_STREAM", "make_tracker", "tracker_params"]

#: The tracker's random stream: a second key beside the run's seed.
TRACKER_STREAM = 3


def tracker_params(camera: CameraParams, min_gap: float) -> TrackerParams:
    """The tracker's settings of a camera table.

    Parameters
    ----------
    camera : CameraParams
        Its detector, track counts, re-detection period and RANSAC threshold.
    min_gap : float
        The determination ratio of the tensor estimate (``sensor.min_gap``).

    Returns
    -------
    TrackerParams
    """
    return TrackerParams(
        detector=camera.detector,
        max_tracks=camera.max_tracks,
        min_tracks=camera.min_tracks,
        redetect_every=camera.redetect_every,
        ransac_threshold=camera.ransac_threshold,
        min_gap=min_gap,
    )


def make_tracker(
    camera: CameraParams,
    min_gap: float,
    target: NDArray[np.uint8],
    initial: NDArray[np.uint8],
    seed: int,
    start: NDArray[np.uint8] | None = None,
    model: Camera | None = None,
) -> FeatureTracker:
    """The tracker of the target and camera-1 images.

    Parameters
    ----------
    camera : CameraParams
        The camera table (settings; and the model the robot knows, unless ``model``).
    min_gap : float
        ``sensor.min_gap``.
    target, initial : ndarray of uint8
        The target view and camera 1's view (grey).
    seed : int
        The run's seed (the tracker's stream is ``[seed, TRACKER_STREAM]``).
    start : ndarray of uint8, optional
        The first current view, when camera 1 is not the start.
    model : Camera, optional
        The camera model bearings come from (default: the one the robot knows,
        ``known_camera(camera)``; e.g. a calibration file's).

    Returns
    -------
    FeatureTracker

    Raises
    ------
    TrackingLostError
        Too few features of the target image match camera 1's.
    """
    return FeatureTracker(
        known_camera(camera) if model is None else model,
        tracker_params(camera, min_gap),
        target,
        initial,
        np.random.default_rng([seed, TRACKER_STREAM]),
        start,
    )
