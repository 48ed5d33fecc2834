"""Feature correspondences across the three views and tracking of the current one.

1. **Matching** (:func:`match_views`). The target image (camera 3) and the initial
   image (camera 1) are matched with SIFT keypoints and descriptors: nearest
   neighbours in both directions (mutual) that pass Lowe's ratio test. SIFT is the
   default because the markers are small (10-40 px) and appear at other scales and
   rotations in the two views (an omnidirectional image rotates them with the
   robot's heading and their azimuth); on the paper's scenes it gives about twice the
   correct matches of ORB, with 90 % of matches correct against 40 % (ORB) at ratio
   0.7, and AKAZE finds too few keypoints on markers this small (measured numbers in
   ``tests/test_tracking.py``). Its cost (~80 ms an image) is paid only when matching
   and re-detecting, not per frame. ORB and AKAZE remain selectable.
2. **Verification.** With camera 1 the initial view, camera 2 starts *at* camera 1,
   where the 1D trifocal tensor has a two-dimensional solution space (theory §8) and
   two 1D views have no constraint at all: a wrong match cannot be detected before
   the robot has moved. From then on every step runs RANSAC on the tensor
   (``estimate_tensor(..., ransac=True)``) over the live triplets; a track that is
   an outlier of a *determined* estimate ``patience`` steps in a row is rejected for
   good. Only RANSAC inliers are returned.
3. **Tracking.** The current image is tracked frame to frame with pyramidal
   Lucas-Kanade (``cv2.calcOpticalFlowPyrLK``). A track is lost when LK fails, its
   matching error exceeds ``max_lk_error``, or it leaves the detection mask (the
   mirror's annulus, or the image for a pinhole).
4. **Recovery.** Every ``redetect_every`` frames while tracks are lost (at once when
   fewer than ``min_tracks`` are left; not while the verification is undetermined
   after having been determined), the current image is re-detected and the
   target descriptors of the correspondences are re-matched to it; a match counts
   only if its bearing triplet fits the last determined tensor (Sampson error below
   the RANSAC threshold); with an omnidirectional camera and a determined tensor
   the detection runs only in windows around where each correspondence is
   predicted (:mod:`tt1d_ctrl.vision._redetect`). Lost correspondences come back; live
   ones within ``anchor_radius`` of their match move onto it, which resets the
   drift that frame-to-frame tracking accumulates.
   Correspondences beyond ``max_tracks`` are kept in reserve and can be recovered
   the same way.
5. **Stop.** Fewer than ``min_tracks`` verified triplets after recovery raise
   :class:`~tt1d_ctrl.errors.TrackingLostError`.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.errors import TrackingLostError
from tt1d_ctrl.geometry.estimation import estimate_tensor
from tt1d_ctrl.vision._redetect import redetect, redetection_windows
from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.features import ImageMotion, detect, detection_mask, match
from tt1d_ctrl.vision.tracker_params import TrackerParams

__all__ = ["FeatureTracker", "TrackerParams"]

_LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.01)


def _lk_region(mask: NDArray[np.uint8], levels: int) -> tuple[int, int, int, int]:
    """The image region ``(x0, y0, x1, y1)`` (px) that LK and derotation work in.

    The bounding box of the detection mask (tracks die outside it) grown by 4
    pixels of the coarsest pyramid level, its corner on that level's grid (so the
    pyramids of the region are those of the image there), clipped to the image.
    The full image costs ~40 % more for the paper's 800x600 omnidirectional image.
    """
    h, w = mask.shape
    g = 2**levels
    x, y, bw, bh = cv2.boundingRect(mask)
    x0, y0 = max((x - 4 * g) // g * g, 0), max((y - 4 * g) // g * g, 0)
    return x0, y0, min(x + bw + 4 * g, w), min(y + bh + 4 * g, h)


class FeatureTracker:
    """Correspondences between the three views, tracked in the current one.

    Parameters
    ----------
    camera : Camera
        Gives the bearings of pixels (weak calibration) and the view mask.
    params : TrackerParams
    target, initial : ndarray of uint8, shape (height, width)
        Images of camera 3 (target) and camera 1 (auxiliary view).
    start : ndarray of uint8, optional
        The current image before the first step when it differs from ``initial``
        (camera 1 not at the start); it is matched to the target like camera 1.
    rng : numpy.random.Generator
        RANSAC samples.

    Attributes
    ----------
    target_px, initial_px, current_px : ndarray, shape (n, 2)
        Positions of the n correspondences in the three views (px); ``current_px``
        is the last tracked position.
    theta1, theta3 : ndarray, shape (n,)
        Their bearings in cameras 1 and 3 (rad).
    alive, rejected : ndarray of bool, shape (n,)
        Tracked now; rejected as an outlier for good.
    """

    def __init__(
        self,
        camera: Camera,
        params: TrackerParams,
        target: NDArray[np.uint8],
        initial: NDArray[np.uint8],
        rng: np.random.Generator,
        start: NDArray[np.uint8] | None = None,
    ) -> None:
        self.camera, self.params, self._rng = camera, params, rng
        self.mask = detection_mask(camera, params.mask_margin)
        pt, dt, self._norm = detect(target, self.mask, params.detector)
        pi, di, _ = detect(initial, self.mask, params.detector)
        pairs = match(dt, di, self._norm, params.ratio)
        if len(pairs) < params.min_tracks:
            raise TrackingLostError(
                f"only {len(pairs)} features of the target image match the initial "
                f"image (at least {params.min_tracks} needed)"
            )
        self.target_px = pt[pairs[:, 0]].astype(float)
        self.initial_px = pi[pairs[:, 1]].astype(float)
        self.descriptors = dt[pairs[:, 0]]
        self.theta1 = camera.bearing(self.initial_px)
        self.theta3 = camera.bearing(self.target_px)
        n = len(pairs)
        self.current_px = self.initial_px.copy()
        self.alive = np.zeros(n, bool)
        self.alive[self._spread(np.arange(n), params.max_tracks)] = True
        self._seen = np.zeros(n, int)  # frame at which each was last tracked
        self.frames = 0
        self.rejected = np.zeros(n, bool)
        self._outlier_runs = np.zeros(n, int)
        self.lost = self.recovered = self.redetections = self.rejections = 0
        self.anchored = 0
        if start is not None:
            self.alive[:] = False
            self._rematch(start, np.arange(n), tensor=None)
            self._prev = start
        else:
            self._prev = initial
        self._roi = _lk_region(self.mask, params.levels)
        self._motion = ImageMotion(camera, self._prev.shape)
        self._prev_profile = self._motion.profile(self._prev)
        self._last_T: NDArray[np.float64] | None = None
        self.determined = False
        self._since_redetect = 0
        self.times = {"track": 0.0, "verify": 0.0, "recover": 0.0}

    @property
    def n_alive(self) -> int:
        """Correspondences tracked now."""
        return int(self.alive.sum())

    def _spread(self, idx: NDArray[np.int_], k: int) -> NDArray[np.int_]:
        """At most k of the given correspondences, spread over the target image."""
        if len(idx) <= k:
            return idx
        order = self._rng.permutation(idx)
        cells = np.floor(self.target_px[order] / 8.0).astype(int)
        _, first = np.unique(cells, axis=0, return_index=True)  # one per 8 px cell
        chosen = order[np.sort(first)]
        rest = np.setdiff1d(order, chosen, assume_unique=True)
        return np.concatenate((chosen, rest))[:k]

    def _track(self, image: NDArray[np.uint8]) -> None:
        p = self.params
        idx = np.flatnonzero(self.alive)
        profile = self._motion.profile(image)
        if len(idx):
            x0, y0, x1, y1 = self._roi  # LK and warp only where tracks can be
            prev, cur = self._prev[y0:y1, x0:x1], image[y0:y1, x0:x1]
            origin = np.array((x0, y0), np.float32)
            p0 = self.current_px[idx].astype(np.float32) - origin
            guess, flags = None, 0
            shift = self._motion.shift(self._prev_profile, profile)
            if self._motion.omni and p.derotate and abs(shift) > p.derotate_min:
                M = self._motion.rotation(shift)
                M[:, 2] += M[:, :2] @ origin - origin  # the same map in the region
                prev = np.asarray(cv2.warpAffine(prev, M, cur.shape[::-1]), np.uint8)
                p0 = p0 @ M[:, :2].T.astype(np.float32) + M[:, 2].astype(np.float32)
            elif not self._motion.omni:
                guess = (p0 + np.array((shift, 0.0), np.float32)).reshape(-1, 1, 2)
                flags = cv2.OPTFLOW_USE_INITIAL_FLOW
            p1, status, err = cv2.calcOpticalFlowPyrLK(
                prev,
                cur,
                p0.reshape(-1, 1, 2),
                guess,
                winSize=(p.window, p.window),
                maxLevel=p.levels,
                criteria=_LK_CRITERIA,
                flags=flags,
            )
            p1 = p1.reshape(-1, 2) + origin
            ok = (status.ravel() == 1) & (err.ravel() < p.max_lk_error)
            ok &= np.isfinite(p1).all(1)
            h, w = image.shape
            ui = np.clip(np.rint(p1[:, 0]), 0, w - 1).astype(int)
            vi = np.clip(np.rint(p1[:, 1]), 0, h - 1).astype(int)
            ok &= self.mask[vi, ui] > 0
            self.current_px[idx[ok]] = p1[ok]
            self._seen[idx[ok]] = self.frames + 1
            self.alive[idx[~ok]] = False
            self.lost += int((~ok).sum())
        self._prev = image
        self._prev_profile = profile

    def _rematch(
        self,
        image: NDArray[np.uint8],
        pool: NDArray[np.int_],
        tensor: NDArray[np.float64] | None,
    ) -> int:
        """Re-detect ``image``; re-anchor live tracks and revive lost ones.

        The target descriptors of the correspondences in ``pool`` are matched to the
        image's keypoints. A match that does not fit ``tensor`` (Sampson error above
        the RANSAC threshold) is ignored. A live track whose match lies within
        ``anchor_radius`` of it moves onto the keypoint: this resets the drift of
        frame-to-frame tracking. A lost one whose match is not on a live track comes
        back. Returns the number revived.
        """
        p = self.params
        windows = redetection_windows(
            self.camera,
            p,
            tensor,
            pool,
            self.theta1,
            self.theta3,
            self.current_px,
            self.alive,
            self.frames - self._seen,
        )
        ids, uv = redetect(
            image,
            self.mask,
            self.camera,
            p,
            self.descriptors,
            self._norm,
            pool,
            self.theta1,
            self.theta3,
            tensor,
            windows,
        )
        if not len(ids):
            return 0
        live = self.alive[ids]
        near = np.linalg.norm(uv - self.current_px[ids], axis=1) <= p.anchor_radius
        anchor = live & near
        self.current_px[ids[anchor]] = uv[anchor]
        self.anchored += int(anchor.sum())
        ids, uv = ids[~live], uv[~live]
        alive = np.flatnonzero(self.alive)
        if len(alive) and len(ids):  # not on top of a live track (one point twice)
            d = np.linalg.norm(uv[:, None] - self.current_px[alive][None], axis=2)
            ids, uv = ids[d.min(1) > 2.0], uv[d.min(1) > 2.0]
        order = {int(i): k for k, i in enumerate(ids)}
        keep = self._spread(ids, max(p.max_tracks - self.n_alive, 0))
        uv = uv[[order[int(i)] for i in keep]]
        self.alive[keep] = True
        self.current_px[keep] = uv
        self._outlier_runs[keep] = 0
        return len(keep)

    def _recover(self, image: NDArray[np.uint8], force: bool) -> None:
        self._since_redetect += 1
        lost = np.flatnonzero(~self.alive & ~self.rejected)
        if not len(lost) or self.n_alive >= self.params.max_tracks:
            return
        stale = not self.determined and self._last_T is not None
        if not force and (self._since_redetect < self.params.redetect_every or stale):
            # Undetermined now (camera 2 next to camera 1 or 3), the last determined
            # tensor is a stale gate: it rejected every match in the last 6
            # re-detections of sims/paper_ib_rendered.toml (~75 ms each). Never
            # determined, the matches are not gated (as before the first tensor).
            return
        self._since_redetect = 0
        self.redetections += 1
        pool = np.flatnonzero(~self.rejected)
        self.recovered += self._rematch(image, pool, self._last_T)

    def step(
        self, image: NDArray[np.uint8]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray]:
        """Track into a new current image and return the verified triplets.

        Parameters
        ----------
        image : ndarray of uint8, shape (height, width)
            The current view.

        Returns
        -------
        theta1, theta2, theta3 : ndarray, shape (m,)
            Bearings (rad) of the RANSAC inliers in cameras 1, 2 and 3.
        index : ndarray of int, shape (m,)
            Which correspondences they are.

        Raises
        ------
        TrackingLostError
            Fewer than ``min_tracks`` verified triplets survive recovery.
        """
        p = self.params
        t0 = time.perf_counter()
        self._track(image)
        t1 = time.perf_counter()
        self._recover(image, force=self.n_alive < p.min_tracks)
        t2 = time.perf_counter()
        self.times["track"] += t1 - t0
        self.times["recover"] += t2 - t1
        self.frames += 1
        idx = np.flatnonzero(self.alive)
        if len(idx) < p.min_tracks:
            raise TrackingLostError(self._lost_message(len(idx)))
        th2 = self.camera.bearing(self.current_px[idx])
        est = estimate_tensor(
            self.theta1[idx],
            th2,
            self.theta3[idx],
            ransac=True,
            threshold=p.ransac_threshold,
            rng=self._rng,
        )
        inl = est.inliers
        sv = est.singular_values
        floor = 0.6 * p.noise_floor * np.sqrt(inl.sum())
        self.determined = bool(sv[-2] >= p.min_gap * max(sv[-1], floor))
        if self.determined:
            self._last_T = est.T
            runs = self._outlier_runs
            runs[idx[inl]] = 0
            runs[idx[~inl]] += 1
            bad = idx[runs[idx] >= p.patience]
            self.rejected[bad], self.alive[bad] = True, False
            self.rejections += len(bad)
        self.times["verify"] += time.perf_counter() - t2
        if inl.sum() < p.min_tracks:
            raise TrackingLostError(self._lost_message(int(inl.sum())))
        return self.theta1[idx[inl]], th2[inl], self.theta3[idx[inl]], idx[inl]

    def _lost_message(self, n: int) -> str:
        return (
            f"tracking lost: only {n} feature tracks fit this frame's 1D-TT "
            f"verification (at least {self.params.min_tracks} needed; "
            f"{self.n_alive} tracked, {int(self.rejected.sum())} rejected as "
            f"outliers so far, {self.redetections} re-detections)"
        )

    def annotate(self, image: NDArray[np.uint8], text: str = "") -> NDArray[np.uint8]:
        """A colour copy of ``image`` with the correspondences drawn.

        Target positions as blue circles, initial positions as grey dots, live tracks
        as green crosses joined to their target position (like the paper's Fig. 4a),
        rejected ones in red where they were last seen; ``text`` at the top left.

        Parameters
        ----------
        image : ndarray of uint8, shape (height, width)
            Grey image, usually the frame just tracked.
        text : str
            Caption drawn at the top left; none if empty.

        Returns
        -------
        ndarray of uint8, shape (height, width, 3)
            The annotated BGR copy; ``image`` is not modified.
        """
        out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)

        def at(p: NDArray) -> tuple[int, int]:
            return round(float(p[0])), round(float(p[1]))

        for i in np.flatnonzero(self.alive):
            cv2.line(
                out,
                at(self.target_px[i]),
                at(self.current_px[i]),
                (60, 160, 60),
                1,
                cv2.LINE_AA,
            )
        for q1, q3 in zip(self.initial_px, self.target_px, strict=True):
            cv2.circle(out, at(q1), 1, (170, 170, 170), -1)
            cv2.circle(out, at(q3), 3, (255, 120, 0), 1, cv2.LINE_AA)
        for i in np.flatnonzero(self.alive | self.rejected):
            colour = (0, 0, 255) if self.rejected[i] else (0, 230, 0)
            cv2.drawMarker(out, at(self.current_px[i]), colour, cv2.MARKER_CROSS, 7)
        if text:
            cv2.putText(
                out,
                text,
                (8, 20),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )
        _legend(out)
        return np.asarray(out, dtype=np.uint8)


#: The overlay's colours (BGR) and what they mean, drawn at the bottom left.
LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("target view", (255, 120, 0)),
    ("start view", (170, 170, 170)),
    ("tracked", (0, 230, 0)),
    ("rejected", (0, 0, 255)),
)


def _legend(out: NDArray) -> None:
    """Draw :data:`LEGEND` in the bottom-left corner of ``out`` (BGR, in place)."""
    h = out.shape[0]
    for i, (name, colour) in enumerate(LEGEND):
        y = h - 12 - 16 * (len(LEGEND) - 1 - i)
        cv2.circle(out, (14, y - 4), 4, colour, -1, cv2.LINE_AA)
        cv2.putText(out, name, (24, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
