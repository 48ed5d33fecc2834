"""Re-detection of the correspondences in the current image, for recovery.

At a recovery (step 4 of :mod:`tt1d_ctrl.vision.tracking`) the current image is
re-detected and the target descriptors of the correspondences are re-matched to it
(:func:`redetect`). With an omnidirectional camera and a determined tensor the
detection runs only in windows around where each correspondence is predicted
(:func:`redetection_windows`: bearing transferred by the tensor, image radius where
it was last seen), and a match must lie in its own window: SIFT's cost is its scale
pyramid, in proportion to the area (~3x less than the whole annulus). What the
matches do to the tracks (re-anchoring, revival) is the tracker's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.geometry.estimation import transfer_errors
from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.features import detect, detect_in_windows, match
from tt1d_ctrl.vision.omni_camera import OmniCamera
from tt1d_ctrl.vision.tracker_params import TrackerParams

__all__ = ["redetect", "redetection_windows"]


def redetection_windows(
    camera: Camera,
    params: TrackerParams,
    tensor: NDArray[np.float64] | None,
    pool: NDArray[np.int_],
    theta1: NDArray[np.float64],
    theta3: NDArray[np.float64],
    current_px: NDArray[np.float64],
    alive: NDArray[np.bool_],
    age: NDArray[np.int_],
) -> NDArray[np.int_] | None:
    """Re-detection windows ``(x0, y0, x1, y1)`` (px) of the correspondences.

    Centred where each is predicted: at the image angle of its bearing in the
    current view transferred from cameras 1 and 3 by ``tensor`` (modulo pi, the
    one nearest its last bearing), at the image radius where it was last
    tracked. None (detect everywhere) without a tensor, for a pinhole camera,
    or with ``window_margin`` 0.

    Parameters
    ----------
    camera : Camera
        The current view's camera.
    params : TrackerParams
        ``window_margin``, ``window_growth`` and ``window_max`` size the windows.
    tensor : ndarray, shape (8,), optional
        The last determined tensor; None if there is none.
    pool : ndarray of int, shape (k,)
        Which correspondences to give windows.
    theta1, theta3 : ndarray, shape (n,)
        Bearings (rad) of all the correspondences in cameras 1 and 3.
    current_px : ndarray, shape (n, 2)
        Their last tracked positions (px).
    alive : ndarray of bool, shape (n,)
        Tracked now (their windows do not grow).
    age : ndarray of int, shape (n,)
        Frames since each was last tracked.

    Returns
    -------
    ndarray of int, shape (k, 4), or None
        The windows of ``pool`` in its order (exclusive ends).
    """
    p, cam = params, camera
    if tensor is None or p.window_margin <= 0 or not isinstance(cam, OmniCamera):
        return None
    last = current_px[pool]
    T = tensor.reshape(2, 2, 2)
    t1, t3 = theta1[pool], theta3[pool]
    u = np.column_stack((np.sin(t1), np.cos(t1)))
    w = np.column_stack((np.sin(t3), np.cos(t3)))
    line = np.einsum("ijk,ni,nk->nj", T, u, w)  # T u w . v = 0
    th2 = np.arctan2(-line[:, 1], line[:, 0])
    old = cam.bearing(last)
    th2 = old + np.angle(np.exp(2j * (th2 - old))) / 2  # mod pi, nearest
    sign = -1.0 if cam.mirrored else 1.0
    gamma = cam.forward + sign * th2
    c = cam.center
    r = np.hypot(*(last - c).T)
    pred = c + r[:, None] * np.column_stack((np.cos(gamma), np.sin(gamma)))
    half = np.where(
        alive[pool],
        p.window_margin,
        np.minimum(p.window_margin + p.window_growth * age[pool], p.window_max),
    )
    lo = np.floor(pred - half[:, None]).astype(int)
    hi = np.ceil(pred + half[:, None]).astype(int) + 1
    return np.column_stack((lo, hi))


def redetect(
    image: NDArray[np.uint8],
    mask: NDArray[np.uint8],
    camera: Camera,
    params: TrackerParams,
    descriptors: NDArray,
    norm: int,
    pool: NDArray[np.int_],
    theta1: NDArray[np.float64],
    theta3: NDArray[np.float64],
    tensor: NDArray[np.float64] | None,
    windows: NDArray[np.int_] | None,
) -> tuple[NDArray[np.int_], NDArray[np.float64]]:
    """Re-detect ``image`` and match the correspondences of ``pool`` to it.

    The target descriptors of the correspondences in ``pool`` are matched to the
    image's keypoints (detected in ``windows`` only when given; a match must then
    lie in its own window). A match that does not fit ``tensor`` (Sampson error
    above the RANSAC threshold) is dropped.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width)
        The current view.
    mask : ndarray of uint8, shape (height, width)
        Where to detect (nonzero).
    camera : Camera
        Gives the bearings of the matched keypoints.
    params : TrackerParams
        ``detector``, ``ratio`` and ``ransac_threshold`` are used.
    descriptors : ndarray, shape (n, d)
        Target descriptors of all the correspondences.
    norm : int
        The OpenCV norm of the descriptors.
    pool : ndarray of int, shape (k,)
        Which correspondences to look for.
    theta1, theta3 : ndarray, shape (n,)
        Bearings (rad) of all the correspondences in cameras 1 and 3.
    tensor : ndarray, shape (8,), optional
        The gate; None matches ungated.
    windows : ndarray of int, shape (k, 4), optional
        From :func:`redetection_windows`; None detects in the whole mask.

    Returns
    -------
    ids : ndarray of int, shape (m,)
        The correspondences found.
    uv : ndarray, shape (m, 2)
        Their keypoints in ``image`` (px).
    """
    p = params
    if windows is None:
        pts, desc, _ = detect(image, mask, p.detector)
    else:
        pts, desc, _ = detect_in_windows(image, mask, p.detector, windows)
    pairs = match(descriptors[pool], desc, norm, p.ratio)
    if not len(pairs):
        return pool[:0], np.empty((0, 2))
    ids, uv = pool[pairs[:, 0]], pts[pairs[:, 1]].astype(float)
    if windows is not None:  # each in its own window
        w = windows[pairs[:, 0]]
        inside = np.all((uv >= w[:, :2]) & (uv < w[:, 2:]), axis=1)
        ids, uv = ids[inside], uv[inside]
    if tensor is not None:
        th2 = camera.bearing(uv)
        err = transfer_errors(tensor, theta1[ids], th2, theta3[ids], kind="sampson")
        ids, uv = ids[err < p.ransac_threshold], uv[err < p.ransac_threshold]
    return ids, uv
