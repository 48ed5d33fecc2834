"""Settings of the feature tracker: matching, tracking and recovery.

:class:`TrackerParams` is the immutable configuration of
:class:`~tt1d_ctrl.vision.tracking.FeatureTracker`, kept apart from its behaviour; it is
re-exported by :mod:`tt1d_ctrl.vision.tracking`, where users import it from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrackerParams"]


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """Matching, tracking and recovery settings.

    Attributes
    ----------
    detector : {"sift", "orb", "akaze"}
        Keypoints and descriptors used for matching and re-detection.
    ratio : float
        Lowe's ratio test bound, in (0, 1).
    max_tracks : int
        Correspondences tracked at once (the rest is a reserve for recovery).
    min_tracks : int
        Fewest verified triplets with which the loop goes on (>= 5).
    window : int
        Side of the LK window (px, odd).
    levels : int
        Pyramid levels of LK above the image (3 follows 30 px per frame).
    max_lk_error : float
        Largest mean absolute grey-level difference of a tracked window.
    ransac_threshold : float
        Inlier bound on the Sampson bearing error (rad).
    min_gap : float
        The estimate counts as determined when ``s[-2] / s[-1] >= min_gap``, and
        ``s[-2]`` is also ``min_gap`` times above the smallest singular value that
        bearing errors of ``noise_floor`` give (below).
    noise_floor : float
        Bearing accuracy (rad) assumed of tracked features. With unit 1D points the
        smallest singular value is about ``0.6 sigma sqrt(m)`` for m triplets of
        bearing noise sigma (measured); at camera 1 the current image is a copy of
        the initial one, both smallest singular values vanish and their ratio alone
        says nothing, so the floor decides.
    derotate : bool
        Omnidirectional camera: estimate the image rotation between frames from
        angular intensity profiles and rotate the previous image by it before LK.
        Translational LK on a rotating window is biased by the rotation times the
        offset of the point from its window's gradient centroid (0.13 px per 0.05
        rad, growing with the net rotation); derotation leaves only the residual.
    derotate_min : float
        Smaller image rotations (rad) are not compensated (saves a 0.5 ms warp; the
        re-anchoring at re-detections removes the little drift they leave).
    patience : int
        Consecutive determined outlier verdicts before a track is rejected.
    redetect_every : int
        Frames between recovery attempts while tracks are lost.
    mask_margin : int
        Detection and tracking keep this far (px) from the mask's edges.
    anchor_radius : float
        At a re-detection, a live track moves onto its re-detected keypoint when
        that lies within this distance (px).
    window_margin : int
        Half side (px) of the re-detection window of a live track; a lost one's
        grows by ``window_growth`` px a frame since it was last tracked, up to
        ``window_max`` px. 0 re-detects in the whole image.
    window_growth, window_max : float
        See ``window_margin`` (px per frame, px).
    """

    detector: str = "sift"
    ratio: float = 0.7
    max_tracks: int = 100
    min_tracks: int = 8
    window: int = 11
    levels: int = 3
    max_lk_error: float = 25.0
    ransac_threshold: float = np.radians(0.5)
    min_gap: float = 2.5
    noise_floor: float = np.radians(0.1)
    derotate: bool = True
    derotate_min: float = np.radians(0.25)
    patience: int = 3
    redetect_every: int = 10
    mask_margin: int = 8
    anchor_radius: float = 3.0
    window_margin: int = 20
    window_growth: float = 2.0
    window_max: float = 56.0

    def __post_init__(self) -> None:
        if self.detector not in ("sift", "orb", "akaze"):
            raise ValueError(f"detector must be sift, orb or akaze: {self.detector!r}")
        if not 0 < self.ratio < 1:
            raise ValueError(f"ratio must lie in (0, 1), got {self.ratio}")
        if self.min_tracks < 5 or self.max_tracks < self.min_tracks:
            raise ValueError("need 5 <= min_tracks <= max_tracks")
        if self.window < 5 or self.window % 2 == 0 or self.levels < 0:
            raise ValueError("window must be odd and >= 5, levels >= 0")
