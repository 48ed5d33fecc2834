"""Feature primitives of the image chain: detection, matching, global image motion.

:func:`detect` and :func:`match` serve the matching of views and the re-detection of
:mod:`tt1d_ctrl.vision.tracking`; :class:`ImageMotion` predicts the frame-to-frame image
rotation (omnidirectional) or shift (pinhole) that the tracker compensates.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.omni_camera import OmniCamera

__all__ = ["ImageMotion", "detect", "detect_in_windows", "detection_mask", "match"]


def _detector(name: str) -> tuple[Any, int]:
    """An OpenCV detector-descriptor and its norm (the stubs lack the factories)."""
    f: Any = cv2
    if name == "sift":
        return f.SIFT_create(), cv2.NORM_L2
    if name == "orb":
        return f.ORB_create(2000, edgeThreshold=15, patchSize=15), cv2.NORM_HAMMING
    return f.xfeatures2d.AKAZE_create(threshold=0.0005), cv2.NORM_HAMMING


def detection_mask(camera: Camera, margin: int) -> NDArray[np.uint8]:
    """The camera's view mask shrunk by ``margin`` px (also from the image border).

    Parameters
    ----------
    camera : Camera
        The camera model; its ``view_mask()`` (height, width) is eroded.
    margin : int
        Margin in pixels; 0 or less leaves the mask as it is.

    Returns
    -------
    ndarray of uint8, shape (height, width)
        255 where features may be detected, 0 elsewhere.
    """
    m: NDArray[np.uint8] = camera.view_mask().copy()
    if margin > 0:
        m = np.asarray(
            cv2.erode(m, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))
        )
        m[:margin], m[-margin:], m[:, :margin], m[:, -margin:] = 0, 0, 0, 0
    return m


def detect(
    image: NDArray[np.uint8], mask: NDArray[np.uint8], detector: str
) -> tuple[NDArray[np.float32], NDArray, int]:
    """Keypoints and descriptors of an 8-bit image.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width)
        The grey image.
    mask : ndarray of uint8, shape (height, width)
        Where to detect (nonzero), e.g. from :func:`detection_mask`.
    detector : str
        ``"sift"``, ``"orb"`` or ``"akaze"`` (any other name gives AKAZE).

    Returns
    -------
    points : ndarray of float32, shape (n, 2)
        Keypoint positions (px).
    descriptors : ndarray, shape (n, d)
        float32 (SIFT) or uint8 (ORB, AKAZE) descriptors; (0, d) when none.
    norm : int
        The OpenCV norm to compare them with.
    """
    det, norm = _detector(detector)
    x, y, w, h = cv2.boundingRect(mask)  # detect in the mask's box only (speed)
    kp, desc = det.detectAndCompute(
        image[y : y + h, x : x + w], mask[y : y + h, x : x + w]
    )
    pts = np.array([k.pt for k in kp], np.float32).reshape(-1, 2)
    pts += np.array((x, y), np.float32)
    if desc is None:
        dtype = np.float32 if norm == cv2.NORM_L2 else np.uint8
        desc = np.zeros((0, det.descriptorSize()), dtype)
    return pts, desc, norm


_GAP = 16  # px of blank between tiles of the mosaic


def _area(r: NDArray[np.int_]) -> NDArray[np.int_]:
    return np.prod(np.maximum(r[..., 2:] - r[..., :2], 0), axis=-1)


def _tiles(windows: NDArray[np.int_], shape: tuple[int, ...]) -> NDArray[np.int_]:
    """Rectangles ``(x0, y0, x1, y1)`` (px) that cover the windows, each whole.

    Greedy: a window joins the first tile whose bounding box with it is no larger
    than the two apart (they overlap enough), else starts a tile; repeated until
    no two tiles merge. Windows are clipped to the image.
    """
    h, w = shape[:2]
    rects = np.clip(windows, 0, [w, h, w, h])
    rects = rects[_area(rects) > 0]
    while True:
        tiles = np.empty_like(rects)  # the first m rows are the tiles so far
        area = np.empty(len(rects), dtype=rects.dtype)
        m = 0
        for r in rects:
            if m:
                t = tiles[:m]
                box = np.concatenate(
                    (np.minimum(t[:, :2], r[:2]), np.maximum(t[:, 2:], r[2:])), axis=1
                )
                fits = np.flatnonzero(_area(box) <= area[:m] + _area(r))
                if len(fits):
                    tiles[fits[0]] = box[fits[0]]
                    area[fits[0]] = _area(box[fits[0]])
                    continue
            tiles[m], area[m] = r, _area(r)
            m += 1
        if m == len(rects):
            return tiles[:m].astype(int).reshape(-1, 4)
        rects = tiles[:m].copy()


def detect_in_windows(
    image: NDArray[np.uint8],
    mask: NDArray[np.uint8],
    detector: str,
    windows: NDArray[np.int_],
    max_share: float = 0.5,
) -> tuple[NDArray[np.float32], NDArray, int]:
    """Keypoints and descriptors of an 8-bit image inside windows only.

    Overlapping windows are merged into tiles (:func:`_tiles`), the tiles packed
    row by row into one mosaic, 16 px apart, and :func:`detect` runs once on it: a scale
    pyramid costs in proportion to its area, so this is as many times faster than
    a full detection as the tiles are smaller than the mask's box. Keypoints keep
    6 px from the tiles' edges; within a tile they are those of the full image as
    long as their support lies inside it (the callers' windows leave 16 px around
    the features they look for).

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width)
        The grey image.
    mask : ndarray of uint8, shape (height, width)
        Where to detect (nonzero), e.g. from :func:`detection_mask`.
    detector : str
        As for :func:`detect`.
    windows : ndarray of int, shape (m, 4)
        Rectangles ``(x0, y0, x1, y1)`` (px, exclusive ends) to detect in.
    max_share : float
        When the tiles cover more than this share of the mask's bounding box, the
        whole box is detected instead (as :func:`detect`; no faster).

    Returns
    -------
    points, descriptors, norm
        As :func:`detect` returns them, with points in image coordinates (px).
    """
    tiles = _tiles(np.asarray(windows, dtype=int), image.shape)
    _, _, bw, bh = cv2.boundingRect(mask)
    if _area(tiles).sum() > max_share * bw * bh:
        return detect(image, mask, detector)
    tiles = tiles[np.argsort(tiles[:, 1] - tiles[:, 3], kind="stable")]  # tall first
    room = float(
        (
            _area(tiles)
            + _GAP * (tiles[:, 2] - tiles[:, 0] + tiles[:, 3] - tiles[:, 1] + _GAP)
        ).sum()
    )
    width = max(int(np.sqrt(room)), int((tiles[:, 2] - tiles[:, 0]).max(initial=0)))
    place, x, y, row = [], 0, 0, 0  # shelf packing, row by row
    for x0, y0, x1, y1 in tiles.tolist():
        if x + x1 - x0 > width:
            x, y, row = 0, y + row + _GAP, 0
        place.append((x, y))
        x, row = x + x1 - x0 + _GAP, max(row, y1 - y0)
    mosaic = np.zeros((max(y + row, 1), width), np.uint8)
    where = np.zeros_like(mosaic)
    for (x0, y0, x1, y1), (u, v) in zip(tiles.tolist(), place, strict=True):
        mosaic[v : v + y1 - y0, u : u + x1 - x0] = image[y0:y1, x0:x1]
        where[v + 6 : v + y1 - y0 - 6, u + 6 : u + x1 - x0 - 6] = mask[
            y0 + 6 : y1 - 6, x0 + 6 : x1 - 6
        ]
    pts, desc, norm = detect(mosaic, where, detector)
    if len(pts) and len(tiles):
        # which tile each keypoint lies in: shift it back by that tile's offset
        pl = np.array(place, np.float32)
        size = (tiles[:, 2:] - tiles[:, :2]).astype(np.float32)
        inside = np.all((pts[:, None] >= pl) & (pts[:, None] < pl + size), axis=2)
        k = np.argmax(inside, axis=1)
        pts = pts - pl[k] + tiles[k, :2].astype(np.float32)
    return pts, desc, norm


def match(a: NDArray, b: NDArray, norm: int, ratio: float) -> NDArray[np.int_]:
    """Mutual nearest neighbours of two descriptor sets that pass the ratio test.

    Parameters
    ----------
    a, b : ndarray, shape (n_a, d) and (n_b, d)
        Descriptors, as :func:`detect` returns them.
    norm : int
        The OpenCV norm of the descriptors (from :func:`detect`).
    ratio : float
        Lowe's ratio: a match is kept when its distance is below ``ratio`` times that
        of the second-nearest neighbour (dimensionless, in (0, 1]).

    Returns
    -------
    ndarray of int, shape (m, 2)
        Index pairs ``(i in a, j in b)``; empty when either set has fewer than 2
        descriptors.
    """
    if len(a) < 2 or len(b) < 2:
        return np.zeros((0, 2), int)
    bf = cv2.BFMatcher(norm)
    back = {m.queryIdx: m.trainIdx for m in bf.match(b, a)}
    pairs = [
        (m.queryIdx, m.trainIdx)
        for m, n in bf.knnMatch(a, b, k=2)
        if m.distance < ratio * n.distance and back.get(m.trainIdx) == m.queryIdx
    ]
    return np.array(pairs, int).reshape(-1, 2)


#: The pinhole's phase correlation runs on the image reduced by this factor.
_PHASE_SCALE = 4


class ImageMotion:
    """Global image motion between frames (~0.1-0.3 ms).

    Omnidirectional camera: the mean grey level along 1024 rays of the annulus; a
    rotation of the robot turns the image about the projection centre and shifts this
    profile circularly; the shift is the peak of the cross-correlation within 0.6 rad,
    refined to a fraction of a bin by a parabola. Pinhole: a rotation shifts the
    image sideways (by ``fx tan`` of the turn); the shift is OpenCV's phase
    correlation of the images reduced 4 times (Hanning window). The cross-correlation
    of column means used before picked a false peak of the opposite sign once the
    robot turned ~5 deg a frame (fx = 400 px), and LK then lost almost every track.
    """

    def __init__(self, camera: Camera, shape: tuple[int, ...]) -> None:
        self.omni = isinstance(camera, OmniCamera)
        h, w = shape[:2]
        self.center = np.asarray(camera.center, dtype=float)
        if self.omni:
            assert isinstance(camera, OmniCamera)
            self.bins = 1024
            a = np.arange(self.bins) * (2 * np.pi / self.bins)
            r = np.linspace(camera.blind_radius + 10, camera.rim_radius - 10, 24)
            u = np.clip(np.rint(self.center[0] + np.cos(a)[:, None] * r), 0, w - 1)
            v = np.clip(np.rint(self.center[1] + np.sin(a)[:, None] * r), 0, h - 1)
            self._flat = (v * w + u).astype(np.intp).ravel()
            n = self.bins
            lag = np.minimum(np.arange(n), n - np.arange(n))  # |shift| of each lag
            self._far = lag > self.bins * 0.6 / (2 * np.pi)  # at most 0.6 rad a frame
        else:
            small = (h // _PHASE_SCALE, w // _PHASE_SCALE)
            self._window = cv2.createHanningWindow(small[::-1], cv2.CV_32F)

    def profile(self, image: NDArray[np.uint8]) -> NDArray:
        """What :meth:`shift` compares: a 1D profile, or a reduced image.

        Parameters
        ----------
        image : ndarray of uint8, shape (height, width)
            Grey image of the ``shape`` given at construction.

        Returns
        -------
        ndarray, shape (1024,) or (height // 4, width // 4)
            Omnidirectional: mean grey level along each of 1024 rays, at image angles
            ``2 pi k / 1024`` (rad, from +u towards +v), mean removed; pinhole: the
            image reduced 4 times (float32).
        """
        if self.omni:
            prof = image.ravel()[self._flat].reshape(self.bins, -1).mean(1)
            return prof - prof.mean()
        shape = self._window.shape[::-1]
        small = cv2.resize(image, shape, interpolation=cv2.INTER_AREA)
        return small.astype(np.float32)

    def shift(self, a: NDArray, b: NDArray) -> float:
        """Motion from profile ``a`` to ``b``: rad of image angle, or px.

        Parameters
        ----------
        a, b : ndarray
            Profiles from :meth:`profile` of the earlier and the later frame.

        Returns
        -------
        float
            Shift of ``b`` relative to ``a``: image angle (rad, from +u towards +v,
            at most 0.6 rad in magnitude) for the omnidirectional camera, columns (px)
            for the pinhole.
        """
        if not self.omni:
            (du, _), _ = cv2.phaseCorrelate(a, b, self._window)
            return float(du) * _PHASE_SCALE
        n = len(a)
        c = np.fft.irfft(np.fft.rfft(b, n) * np.conj(np.fft.rfft(a, n)), n)
        c[self._far[: len(c)]] = -np.inf  # a frame's motion is bounded
        k = int(np.argmax(c))
        y0, y1, y2 = c[k - 1], c[k], c[(k + 1) % n]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        s = k + frac
        s = s - n if s > n / 2 else s
        return s * 2 * np.pi / self.bins

    def rotation(self, angle: float) -> NDArray[np.float64]:
        """2x3 affine map turning the image by ``angle`` (rad of image angle).

        Parameters
        ----------
        angle : float
            Rotation (rad) about the projection centre, from +u towards +v.

        Returns
        -------
        ndarray, shape (2, 3)
            ``[R | c - R c]``, mapping a pixel ``p`` (px) to ``c + R (p - c)``
            (the form ``cv2.warpAffine`` takes).
        """
        c, s = np.cos(angle), np.sin(angle)
        R = np.array([[c, -s], [s, c]])
        return np.column_stack((R, self.center - R @ self.center))
