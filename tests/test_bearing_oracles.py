"""Calibrated bearings against OpenCV's own unprojections; the weak method's error.

Oracles: ``cv2.omnidir.undistortPoints`` (omnidirectional) and ``cv2.undistortPoints``
(pinhole) on random pixels, and the true bearings (theory §1) of points projected by
``cv2.projectPoints`` or by the models. The centre-only (weak) method's error with an
asymmetric calibration is measured against its closed form.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.vision.camera_params import CameraParams, known_camera, make_camera
from tt1d_ctrl.vision.omni_camera import OmniCamera
from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera

#: Omnidirectional calibrations: the issue's realistic one (fx 265, fy 262, xi 0.93),
#: a skewed one with stronger distortion, and a distortion-free one with fy = 1.1 fx.
OMNI = {  # (fx, s, cx), (fy, cy), xi, (k1, k2, p1, p2)
    "realistic": (
        (265.0, 0.0, 404.0),
        (262.0, 316.0),
        0.93,
        (-0.04, 8e-3, 4e-4, -3e-4),
    ),
    "skewed": ((265.0, 1.5, 404.0), (300.0, 316.0), 0.8, (-0.1, 0.02, 1e-3, -8e-4)),
    "asymmetric": ((130.0, 0.0, 404.0), (143.0, 316.0), 0.9, (0.0, 0.0, 0.0, 0.0)),
}

#: A pinhole calibration as cv2.calibrateCamera gives it: fx != fy, the five
#: coefficients (k1, k2, p1, p2, k3) of a wide-angle lens, no skew (OpenCV's pinhole
#: functions have none); the tests add a skew where OpenCV is not the oracle.
PINHOLE_K = np.array([[400.0, 0.0, 404.0], [0.0, 420.0, 316.0], [0.0, 0.0, 1.0]])
PINHOLE_D = np.array([-0.12, 0.03, 5e-4, -3e-4, -4e-3])


def _omni(case: str, method: str = "calibrated") -> OmniCamera:
    row0, (fy, cy), xi, D = OMNI[case]
    K = np.array([row0, (0.0, fy, cy), (0.0, 0.0, 1.0)])
    return OmniCamera(K=K, xi=xi, D=np.array(D), bearing_method=method)


def _annulus_pixels(cam: OmniCamera, rng, n: int = 4000) -> np.ndarray:
    r = np.sqrt(rng.uniform(cam.blind_radius**2, cam.rim_radius**2, n))
    a = rng.uniform(-math.pi, math.pi, n)
    return cam.center + np.column_stack((r * np.cos(a), r * np.sin(a)))


@pytest.mark.parametrize("case", sorted(OMNI))
def test_omni_calibrated_bearings_are_opencv_rays(rng, case):
    # cv2.omnidir.undistortPoints (R = I) returns the ray's perspective coordinates
    # (X/Z, Y/Z) in the unified model's frame, which lose the ray's sign: of the rays
    # +-(X/Z, Y/Z, 1) the one that cv2.omnidir.projectPoints maps back onto the pixel
    # is the ray (the other lands >= 239 px away; OpenCV's round trip is within
    # 4e-13 px). Its bearing, through the camera's mount, is the calibrated bearing:
    # measured within 9e-16 rad in all three cases, so 1e-12 holds with a margin.
    cam = _omni(case)
    K, xi, D = cam.K, np.array([[cam.xi]]), cam.D.reshape(1, 4)
    uv = _annulus_pixels(cam, rng)
    xy = cv2.omnidir.undistortPoints(uv.reshape(-1, 1, 2), K, D, xi, np.eye(3))
    ray = np.column_stack((xy.reshape(-1, 2), np.ones(len(uv))))
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)

    def miss(r: np.ndarray) -> np.ndarray:
        z = np.zeros(3)
        px, _ = cv2.omnidir.projectPoints(r.reshape(-1, 1, 3), z, z, K, cam.xi, D)
        return np.linalg.norm(px.reshape(-1, 2) - uv, axis=1)

    plus, minus = miss(ray), miss(-ray)
    ray[minus < plus] *= -1
    assert np.minimum(plus, minus).max() < 1e-9  # OpenCV's own round trip (px)
    assert np.maximum(plus, minus).min() > 10.0  # the sign is never in doubt
    local = cam.from_model(ray)
    opencv = np.arctan2(local[:, 0], local[:, 1])
    np.testing.assert_allclose(
        wrap_angle(cam.bearing(uv) - opencv), 0.0, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("ratio", [1.02, 1.05, 1.1])
def test_omni_centre_only_error_grows_with_the_asymmetry(ratio):
    # fy = ratio * fx (no distortion): the image azimuth is atan2(a y, x), whose
    # largest deviation from the true azimuth is atan((a - 1) / (2 sqrt a)): measured
    # 0.57, 1.40, 2.73 deg for a = 1.02, 1.05, 1.1; the calibrated bearing stays exact.
    K = np.array([[130.0, 0.0, 404.0], [0.0, 130.0 * ratio, 316.0], [0, 0, 1]])
    theta = np.linspace(-math.pi, math.pi, 1441)
    d = np.column_stack((np.sin(theta), np.cos(theta), np.full_like(theta, -0.2)))
    errors = {}
    for method in ("centre", "calibrated"):
        cam = OmniCamera(K=K, bearing_method=method)
        uv, _ = cam.project_local(d)
        errors[method] = np.abs(wrap_angle(cam.bearing(uv) - theta)).max()
    bound = math.atan((ratio - 1) / (2 * math.sqrt(ratio)))
    assert errors["centre"] == pytest.approx(bound, rel=1e-4)  # sampled every 0.25 deg
    assert errors["calibrated"] < 1e-12


def test_pinhole_calibrated_bearings_are_cv_undistort_points(rng):
    # OpenCV's own unprojection of the same pixels, iterated to convergence (200
    # iterations): the same bearings within 2.4e-15 rad (measured). Its default of a
    # fixed 5 iterations is off by 6.4e-5 rad in the corners (measured), hence the
    # model's stopping rule.
    cam = PerspectiveCamera(K=PINHOLE_K, D=PINHOLE_D, bearing_method="calibrated")
    uv = rng.uniform((-0.5, -0.5), (799.5, 599.5), (4000, 2))
    src = uv.reshape(-1, 1, 2)
    converged = cv2.undistortPoints(
        src, PINHOLE_K, PINHOLE_D, criteria=(cv2.TERM_CRITERIA_COUNT, 200, 0.0)
    ).reshape(-1, 2)
    np.testing.assert_allclose(
        cam.bearing(uv), np.arctan(converged[:, 0]), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(cam.normalised(uv), converged, rtol=0, atol=1e-12)
    default = cv2.undistortPoints(src, PINHOLE_K, PINHOLE_D).reshape(-1, 2)
    assert np.abs(cam.bearing(uv) - np.arctan(default[:, 0])).max() > 1e-5


def test_pinhole_projection_is_cv_project_points(rng):
    # The model's forward map is OpenCV's (optical frame x right, y down, z forward):
    # within 2.3e-13 px (measured); the points it sees are those OpenCV puts in the
    # image, and their calibrated bearings are the true ones (2.4e-15 rad measured).
    cam = PerspectiveCamera(K=PINHOLE_K, D=PINHOLE_D, bearing_method="calibrated")
    n = 4000
    d = np.column_stack(
        (rng.uniform(-2, 2, n), rng.uniform(1, 4, n), rng.uniform(-1.5, 1.5, n))
    )
    uv, seen = cam.project_local(d)
    optical = np.column_stack((d[:, 0], -d[:, 2], d[:, 1]))
    z = np.zeros(3)
    px, _ = cv2.projectPoints(optical.reshape(-1, 1, 3), z, z, PINHOLE_K, PINHOLE_D)
    px = px.reshape(-1, 2)
    np.testing.assert_allclose(uv[seen], px[seen], rtol=0, atol=1e-9)
    inside = np.all((px > -0.5) & (px < np.array(cam.image_size) - 0.5), axis=1)
    np.testing.assert_array_equal(seen, inside)
    truth = np.arctan2(d[:, 0], d[:, 1])
    np.testing.assert_allclose(cam.bearing(px[seen]), truth[seen], rtol=0, atol=1e-12)


@pytest.mark.parametrize("skew", [0.0, 2.0])
def test_pinhole_calibrated_bearings_are_true_bearings(rng, skew):
    # World points seen from a pose, projected through the whole model (skew
    # included, which OpenCV's pinhole functions ignore): the calibrated bearings are
    # the true ones and the rays invert the projection; the centre-only bearings
    # carry the distortion's error (measured 4.8 deg at worst).
    K = PINHOLE_K.copy()
    K[0, 1] = skew
    exact = PerspectiveCamera(K=K, D=PINHOLE_D, bearing_method="calibrated")
    weak = PerspectiveCamera(K=K, D=PINHOLE_D)
    pose = np.array([0.2, -1.0, math.radians(15.0)])
    P = np.column_stack((rng.uniform(-5, 5, (3000, 2)), rng.uniform(0.3, 2.5, 3000)))
    uv, seen = exact.project(pose, P)
    assert seen.sum() > 500
    truth = bearings(pose, P[seen])
    np.testing.assert_allclose(
        wrap_angle(exact.bearing(uv[seen]) - truth), 0, rtol=0, atol=1e-12
    )
    d = exact.rays(uv[seen])
    back, _ = exact.project_local(d)
    np.testing.assert_allclose(back, uv[seen], rtol=0, atol=1e-9)
    err = np.abs(wrap_angle(weak.bearing(uv[seen]) - truth))
    assert math.degrees(err.max()) > 2.0


def test_a_lens_that_folds_inside_the_image_is_handled():
    # k1 = -0.25, k3 = -0.01 fold the image back at x/z = 1.47 (u = 778 px on the
    # principal row): points beyond the fold are not seen even where their pixel falls
    # back inside the image, and pixels beyond the fold's image have no ray (nan).
    cam = PerspectiveCamera(D=np.array([-0.25, 0.06, 1e-3, -1e-3, -0.01]))
    x = np.linspace(0.0, 2.4, 25)
    uv, seen = cam.project_local(np.column_stack((x, np.ones(25), np.zeros(25))))
    inside = (uv[:, 0] > -0.5) & (uv[:, 0] < 799.5)
    np.testing.assert_array_equal(seen, x < 1.45)
    assert inside[x > 1.5].all()  # folded back into the image, yet not seen
    edge = cam.normalised(np.array([[770.0, 316.0], [790.0, 316.0]]))[:, 0]
    assert np.isfinite(edge[0]) and np.isnan(edge[1])
    assert np.isnan(cam.horizontal_fov)


def test_pinhole_centre_only_error_with_an_asymmetric_calibration():
    # The weak pinhole method u_n = (u - cx) / fx over every 5th pixel of the image,
    # against the true bearings of the pixels' rays (the whole model, tested above):
    # exact with fy = 1.05 fx (fy is not used); with a skew s = 0.8 px its u_n is
    # x + (s / fx) y, 0.086 deg off at worst; with the lens' distortion 5.1 deg off at
    # worst, 1.2 deg in the median (measured).
    u, v = np.meshgrid(np.linspace(-0.5, 799.5, 161), np.linspace(-0.5, 599.5, 121))
    uv = np.column_stack((u.ravel(), v.ravel()))

    def weak_error(K: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        exact = PerspectiveCamera(K=K, D=D, bearing_method="calibrated")
        d = exact.rays(uv)
        err = PerspectiveCamera(K=K, D=D).bearing(uv) - np.arctan2(d[:, 0], d[:, 1])
        return err, exact.normalised(uv)

    err, _ = weak_error(PINHOLE_K, np.zeros(5))
    np.testing.assert_allclose(err, 0.0, rtol=0, atol=1e-12)
    skewed = PINHOLE_K.copy()
    skewed[0, 1] = 0.8
    err, x = weak_error(skewed, np.zeros(5))
    expected = np.arctan(x[:, 0] + 0.8 / 400.0 * x[:, 1]) - np.arctan(x[:, 0])
    np.testing.assert_allclose(err, expected, rtol=0, atol=1e-12)
    assert 0.08 < math.degrees(np.abs(err).max()) < 0.09
    err, _ = weak_error(PINHOLE_K, PINHOLE_D)
    assert 5.0 < math.degrees(np.abs(err).max()) < 5.3
    assert 1.1 < math.degrees(np.median(np.abs(err))) < 1.3


def test_camera_table_builds_the_whole_pinhole_model(tmp_path):
    # focal_px, skew_px, distortion and k3 make the pinhole's K and D; "auto" is the
    # centre-only method unless a cv2.calibrateCamera file is loaded (.npz, or the
    # YAML of OpenCV's calibration sample), which replaces the intrinsics.
    p = CameraParams(
        model="perspective",
        focal=(400.0, 420.0),
        skew=0.8,
        distortion=tuple(PINHOLE_D[:4]),
        k3=PINHOLE_D[4],
    )
    cam = make_camera(p)
    assert isinstance(cam, PerspectiveCamera) and cam.bearing_method == "centre"
    np.testing.assert_array_equal(cam.K[0], [400.0, 0.8, 404.0])
    np.testing.assert_array_equal(cam.D, PINHOLE_D)
    shifted = known_camera(replace(p, center_error=(2.0, -1.0)))
    assert isinstance(shifted, PerspectiveCamera)
    np.testing.assert_array_equal(shifted.D, PINHOLE_D)
    np.testing.assert_array_equal(shifted.center, [406.0, 315.0])
    assert make_camera(replace(p, bearings="calibrated")).bearing_method == (
        "calibrated"
    )
    npz = tmp_path / "pinhole.npz"
    np.savez(npz, K=PINHOLE_K, D=PINHOLE_D.reshape(1, 5), image_size=[800, 600])
    yml = tmp_path / "pinhole.yml"
    fs = cv2.FileStorage(str(yml), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", PINHOLE_K)
    fs.write("distortion_coefficients", PINHOLE_D.reshape(5, 1))
    fs.release()
    for path, size in ((npz, (800, 600)), (yml, (640, 480))):
        cam = make_camera(CameraParams(model="perspective", calibration=str(path)))
        assert isinstance(cam, PerspectiveCamera)
        assert cam.bearing_method == "calibrated" and cam.image_size == size
        np.testing.assert_array_equal(cam.K, PINHOLE_K)
        np.testing.assert_array_equal(cam.D, PINHOLE_D)
    weak = CameraParams(model="perspective", calibration=str(npz), bearings="centre")
    assert make_camera(weak).bearing_method == "centre"
    bad = tmp_path / "rational.npz"
    np.savez(bad, K=PINHOLE_K, D=np.r_[PINHOLE_D, 0.1, 0, 0], image_size=[800, 600])
    with pytest.raises(ValueError, match="k3"):
        make_camera(CameraParams(model="perspective", calibration=str(bad)))
    with pytest.raises(ValueError, match=r"camera\.k3"):
        CameraParams(k3=0.01)  # the omnidirectional model has no k3
    with pytest.raises(ValueError, match="bearing_method"):
        PerspectiveCamera(bearing_method="exact")
