"""Bearings from the whole calibration when the user has one (omnidirectional).

The paper's weak calibration takes a bearing as the image angle about the projection
centre: exact only for a symmetric, undistorted camera. With a full ``cv2.omnidir``
calibration the exact unprojection gives the bearing whatever fx, fy and the
distortion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.vision.camera_params import CameraParams, bearing_method, make_camera
from tt1d_ctrl.vision.omni_camera import OmniCamera

#: A realistic calibration (the issue's): fx 265, fy 262, xi 0.93, some distortion.
REALISTIC = {
    "K": np.array([[265.0, 0.0, 404.0], [0.0, 262.0, 316.0], [0.0, 0.0, 1.0]]),
    "xi": 0.93,
    "D": np.array([-0.04, 0.008, 4e-4, -3e-4]),
}


def _seen(cam: OmniCamera, rng, n: int = 400):
    pose = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi)])
    r = rng.uniform(1.5, 4.0, n)
    a = rng.uniform(-math.pi, math.pi, n)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a), rng.uniform(0.3, 2.5, n)))
    pts[:, :2] += pose[:2]
    uv, ok = cam.project(pose, pts)
    return pose, pts[ok], uv[ok]


@pytest.mark.parametrize("fy", [262.0, 300.0])
def test_calibrated_bearings_are_exact_the_centre_ones_are_not(rng, fy):
    K = REALISTIC["K"].copy()
    K[1, 1] = fy
    exact = OmniCamera(
        K=K, xi=REALISTIC["xi"], D=REALISTIC["D"], bearing_method="calibrated"
    )
    weak = OmniCamera(K=K, xi=REALISTIC["xi"], D=REALISTIC["D"])
    pose, pts, uv = _seen(exact, rng)
    truth = bearings(pose, pts[:, :2])
    err_exact = np.abs(wrap_angle(exact.bearing(uv) - truth))
    err_weak = np.abs(wrap_angle(weak.bearing(uv) - truth))
    # Round trip through OpenCV's projection and unprojection: round-off.
    assert err_exact.max() < 1e-9
    # The weak calibration's systematic error (measured: 0.36 deg at worst with fy
    # 262, several degrees with fy 300).
    assert math.degrees(err_weak.max()) > (0.2 if fy == 262.0 else 2.0)


def test_the_method_follows_the_calibration_unless_stated(tmp_path):
    assert bearing_method(CameraParams()) == "centre"  # the paper's files
    assert bearing_method(CameraParams(calibration="x.npz")) == "calibrated"
    assert (
        bearing_method(CameraParams(calibration="x.npz", bearings="centre")) == "centre"
    )
    assert bearing_method(CameraParams(bearings="calibrated")) == "calibrated"
    path = tmp_path / "cal.npz"
    np.savez(
        path,
        K=REALISTIC["K"],
        xi=REALISTIC["xi"],
        D=REALISTIC["D"],
        image_size=[800, 600],
    )
    cam = make_camera(CameraParams(calibration=str(path)))
    assert isinstance(cam, OmniCamera) and cam.bearing_method == "calibrated"
    with pytest.raises(ValueError, match="bearing_method"):
        OmniCamera(bearing_method="exact")
