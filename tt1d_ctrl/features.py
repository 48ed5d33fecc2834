"""Feature primitives of the image chain: detection, matching, global image motion.

:func:`detect` and :func:`match` serve the matching of views and the re-detection of
:mod:`tt1d_ctrl.tracking`; :class:`ImageMotion` predicts the frame-to-frame image
rotation (omnidirectional) or shift (pinhole) that the tracker compensates.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.camera import Camera, OmniCamera

__all__ = ["ImageMotion", "detect", "detection_mask", "match"]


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


class ImageMotion:
    """Global image motion between frames from 1D intensity profiles (~0.1 ms).

    Omnidirectional camera: the mean grey level along 1024 rays of the annulus; a
    rotation of the robot turns the image about the projection centre and shifts this
    profile circularly. Pinhole: the column means, shifted by a rotation's horizontal
    image motion. The shift is the peak of the cross-correlation within 0.6 rad or
    80 px, refined to a fraction of a bin by a parabola.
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
        n = self.bins if self.omni else 2 * w
        lag = np.minimum(np.arange(n), n - np.arange(n))  # |shift| of each lag
        limit = self.bins * 0.6 / (2 * np.pi) if self.omni else 80  # 0.6 rad, 80 px
        self._far = lag > limit

    def profile(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        """The 1D profile of an image, mean removed.

        Parameters
        ----------
        image : ndarray of uint8, shape (height, width)
            Grey image of the ``shape`` given at construction.

        Returns
        -------
        ndarray, shape (1024,) or (width,)
            Omnidirectional: mean grey level along each of 1024 rays, at image angles
            ``2 pi k / 1024`` (rad, from +u towards +v); pinhole: the column means.
        """
        if self.omni:
            prof = image.ravel()[self._flat].reshape(self.bins, -1).mean(1)
        else:
            prof = image.mean(0)
        return prof - prof.mean()

    def shift(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        """Motion from profile ``a`` to ``b``: rad of image angle, or px.

        Parameters
        ----------
        a, b : ndarray
            Profiles from :meth:`profile` of the earlier and the later frame.

        Returns
        -------
        float
            Shift of ``b`` relative to ``a``: image angle (rad, from +u towards +v)
            for the omnidirectional camera, columns (px) for the pinhole; at most
            0.6 rad or 80 px in magnitude.
        """
        n = len(a) if self.omni else 2 * len(a)  # zero-padded: no wrap for columns
        c = np.fft.irfft(np.fft.rfft(b, n) * np.conj(np.fft.rfft(a, n)), n)
        c[self._far[: len(c)]] = -np.inf  # a frame's motion is bounded
        k = int(np.argmax(c))
        y0, y1, y2 = c[k - 1], c[k], c[(k + 1) % n]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        s = k + frac
        s = s - n if s > n / 2 else s
        return s * 2 * np.pi / self.bins if self.omni else s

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
