"""Camera models against cv2.omnidir, a ray-traced mirror and the theory §1 bearings."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.vision.camera import (
    OmniCamera,
    PerspectiveCamera,
    bearing_from_pixel,
    load_omnidir_calibration,
)


def _distorted_camera() -> OmniCamera:
    K = np.array([[131.0, 0.4, 404.0], [0.0, 129.0, 316.0], [0.0, 0.0, 1.0]])
    return OmniCamera(K=K, xi=0.87, D=np.array([0.03, -0.004, 0.002, -0.001]))


def _omnidir_project(cam: OmniCamera, X: np.ndarray) -> np.ndarray:
    uv, _ = cv2.omnidir.projectPoints(
        X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.xi, cam.D[None]
    )
    return uv.reshape(-1, 2)


def _visible_sphere_points(rng, cam: OmniCamera, n: int) -> np.ndarray:
    X = rng.normal(size=(4 * n, 3))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    X = X[X[:, 2] > -0.5 * cam.xi][:n]  # well inside the imageable half-space
    return X * rng.uniform(0.5, 5.0, (len(X), 1))


def test_projection_matches_omnidir(rng):
    # Same double-precision formula: agreement to round-off of pixel values ~1e2.
    cam = _distorted_camera()
    X = _visible_sphere_points(rng, cam, 200)
    uv, _ = cam.project_model(X)
    np.testing.assert_allclose(uv, _omnidir_project(cam, X), rtol=0, atol=1e-9)


def test_back_projection_matches_omnidir_undistort(rng):
    # cv2.omnidir.undistortPoints returns the ray as X/Z; both invert the distortion
    # by 20 fixed-point steps, so they agree far below a micro-pixel.
    cam = _distorted_camera()
    X = _visible_sphere_points(rng, cam, 200)
    X = X[np.abs(X[:, 2]) > 0.2 * np.linalg.norm(X, axis=1)]  # X/Z well defined
    uv, _ = cam.project_model(X)
    rays = cam.unproject_model(uv)
    und = cv2.omnidir.undistortPoints(
        uv.reshape(-1, 1, 2), cam.K, cam.D[None], np.array([[cam.xi]]), np.eye(3)
    ).reshape(-1, 2)
    np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], und, rtol=0, atol=1e-7)
    # and the rays are the original directions: the round trip is exact to 1e-9
    np.testing.assert_allclose(
        rays, X / np.linalg.norm(X, axis=1, keepdims=True), rtol=0, atol=1e-9
    )


def _ray_traced_hyperboloid(P: np.ndarray, a: float, b: float, f_pin: float):
    """Image of world points (viewpoint frame: x right, y forward, z up) by a real
    mirror: the upper sheet of a hyperboloid with foci at the origin and at
    (0, 0, -d), a pinhole of focal f_pin at the lower focus looking up, mounted with
    its image x axis to the robot's left and y axis backwards (heading at the top of
    the image). Returns pixel offsets from the image centre."""
    d = 2 * np.sqrt(a * a + b * b)
    u = P / np.linalg.norm(P, axis=1, keepdims=True)
    # mirror point M = lam u on ((z + d/2)^2 / a^2 - r^2 / b^2 = 1), upper sheet
    A = u[:, 2] ** 2 / a**2 - (u[:, 0] ** 2 + u[:, 1] ** 2) / b**2
    B = u[:, 2] * d / a**2
    C = d * d / (4 * a * a) - 1.0
    disc = np.sqrt(B * B - 4 * A * C)
    roots = np.stack(((-B - disc) / (2 * A), (-B + disc) / (2 * A)))
    upper = (roots > 0) & (roots * u[:, 2] + d / 2 > 0)  # in front, on the upper sheet
    lam = np.where(upper, roots, np.inf).min(axis=0)
    M = lam[:, None] * u
    ray = M - np.array([0.0, 0.0, -d])  # from the pinhole to the mirror point
    # camera axes: x_c = -right, y_c = -forward, z_c = up (right-handed, looks up)
    x_c, y_c, z_c = -ray[:, 0], -ray[:, 1], ray[:, 2]
    return f_pin * np.column_stack((x_c / z_c, y_c / z_c)), M


def test_default_mount_reproduces_a_ray_traced_mirror(rng):
    # Independent of the unified model: reflect off a real hyperboloid and image with
    # a pinhole looking up. The Mei equivalent has xi = d / sqrt(d^2 + 4 p^2) with
    # 4p the latus rectum, and generalised focal f_pin 2p / sqrt(d^2 + 4p^2).
    a, b, f_pin = 0.03, 0.04, 600.0
    d, p = 2 * np.hypot(a, b), b * b / (2 * a)
    xi = d / np.hypot(d, 2 * p)
    gamma = f_pin * 2 * p / np.hypot(d, 2 * p)
    cam = OmniCamera(K=np.array([[gamma, 0, 404], [0, gamma, 316], [0, 0, 1]]), xi=xi)
    P = rng.normal(size=(300, 3)) * [2.0, 2.0, 0.6]
    # rays steeper than the asymptote (a/b: 36.9 deg) miss this mirror
    P = P[np.arctan2(P[:, 2], np.hypot(P[:, 0], P[:, 1])) < np.radians(30)]
    traced, M = _ray_traced_hyperboloid(P, a, b, f_pin)
    assert np.all(M[:, 2] + d / 2 >= a - 1e-12)  # the reflection is on the mirror
    uv, _ = cam.project_local(P)
    # exact geometry on both sides: agreement to round-off
    np.testing.assert_allclose(uv - cam.center, traced, rtol=0, atol=1e-8)
    # a point to the robot's right appears on the left of the image (mirror image)
    uv_right, _ = cam.project_local(np.array([[1.0, 0.0, 0.0]]))
    assert uv_right[0, 0] < cam.center[0]


def test_mirror_sign_is_handled_not_assumed(rng):
    # Bearings from the mirrored image agree with theory §1 only with mirrored=True;
    # reading the same pixels as a direct image flips their sign.
    cam = OmniCamera()
    P = np.column_stack((rng.uniform(-4, 4, (100, 2)), rng.uniform(0.5, 1.5, 100)))
    pose = np.array([0.3, -0.8, np.radians(25.0)])
    uv, vis = cam.project(pose, P)
    truth = bearings(pose, P)[vis]
    got = bearing_from_pixel(uv[vis], cam.center, mirrored=True)
    np.testing.assert_allclose(wrap_angle(got - truth), 0, rtol=0, atol=1e-12)
    flipped = bearing_from_pixel(uv[vis], cam.center, mirrored=False)
    np.testing.assert_allclose(wrap_angle(flipped + truth), 0, rtol=0, atol=1e-12)


def test_landmark_to_the_right_has_a_positive_bearing():
    cam = OmniCamera()
    pose = np.array([0.0, 0.0, 0.0])
    ahead_right = np.array([[1.0, 2.0, 1.2], [2.0, 0.1, 0.8]])  # x > 0: to the right
    uv, vis = cam.project(pose, ahead_right)
    assert vis.all()
    assert np.all(cam.bearing(uv) > 0)
    ahead, _ = cam.project(pose, np.array([[0.0, 2.0, 1.0]]))
    assert ahead[0, 1] < cam.center[1]  # the heading is at the top of the image
    np.testing.assert_allclose(cam.bearing(ahead), 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("forward_deg", [-90.0, 90.0, 0.0, 37.0])
@pytest.mark.parametrize("mirrored", [True, False])
def test_bearing_inverts_every_mount(rng, forward_deg, mirrored):
    cam = OmniCamera(forward=np.radians(forward_deg), mirrored=mirrored)
    # one reflection in the optics: the model frame is improper for both mounts
    assert np.linalg.det(cam.mount) == pytest.approx(-1.0, abs=1e-12)
    theta = rng.uniform(-np.pi, np.pi, 50)
    d = np.column_stack((np.sin(theta), np.cos(theta), rng.uniform(-0.3, 0.3, 50)))
    uv, vis = cam.project_local(d)
    assert vis.all()
    np.testing.assert_allclose(
        wrap_angle(cam.bearing(uv) - theta), 0, rtol=0, atol=1e-12
    )


def test_weak_calibration_ignores_focal_xi_and_radial_distortion(rng):
    # Only the centre is used: focal length, xi and k1, k2 do not change azimuths.
    K = np.array([[95.0, 0.0, 404.0], [0.0, 95.0, 316.0], [0, 0, 1]])
    cam = OmniCamera(K=K, xi=0.7, D=np.array([0.05, -0.01, 0.0, 0.0]))
    theta = rng.uniform(-np.pi, np.pi, 100)
    d = np.column_stack((np.sin(theta), np.cos(theta), rng.uniform(-0.5, 0.3, 100)))
    uv, _ = cam.project_local(d)
    np.testing.assert_allclose(
        wrap_angle(cam.bearing(uv) - theta), 0, rtol=0, atol=1e-12
    )


def test_weak_calibration_error_with_unequal_focals_is_bounded(rng):
    # With a = fy / fx the image azimuth is atan2(a y, x): its largest deviation from
    # atan2(y, x) is atan((a - 1) / (2 sqrt(a))), the stated error of the weak method.
    a = 1.02
    K = np.array([[130.0, 0.0, 404.0], [0.0, 130.0 * a, 316.0], [0, 0, 1]])
    cam = OmniCamera(K=K)
    theta = np.linspace(-np.pi, np.pi, 721)
    d = np.column_stack((np.sin(theta), np.cos(theta), np.zeros_like(theta)))
    uv, _ = cam.project_local(d)
    err = np.abs(wrap_angle(cam.bearing(uv) - theta))
    bound = np.arctan((a - 1) / (2 * np.sqrt(a)))
    assert err.max() <= bound + 1e-12
    assert err.max() >= 0.99 * bound  # the bound is attained (sampled every 0.5 deg)


def test_visibility_of_the_mirror_annulus():
    cam = OmniCamera()
    elev = np.radians([-80.0, -30.0, 0.0, 25.0, 45.0, 70.0])
    d = np.column_stack((np.zeros(6), np.cos(elev), np.sin(elev)))
    uv, vis = cam.project_local(d)
    r = np.hypot(*(uv - cam.center).T)
    np.testing.assert_array_equal(
        vis, (r >= cam.blind_radius) & (r <= cam.rim_radius) & np.isfinite(r)
    )
    assert vis.tolist() == [False, True, True, True, False, False]
    # the radius grows with elevation (the image centre sees the ground)
    assert np.all(np.diff(r[:4]) > 0)


def test_perspective_bearings_and_field_of_view(rng):
    cam = PerspectiveCamera()
    pose = np.array([-0.4, -1.0, np.radians(-20.0)])
    P = np.column_stack((rng.uniform(-5, 5, (400, 2)), rng.uniform(0.5, 1.5, 400)))
    uv, vis = cam.project(pose, P)
    theta = bearings(pose, P)
    half = cam.horizontal_fov / 2
    # seen exactly when in front and inside the horizontal field of view (the
    # vertical one is wide enough here: |elevation| < atan(316/400) at >= 1 m... or
    # the point is outside it; both are checked through the pixel rows)
    in_rows = (uv[:, 1] > -0.5) & (uv[:, 1] < cam.image_size[1] - 0.5)
    in_fov = (np.abs(theta) < half - 1e-9) & in_rows
    np.testing.assert_array_equal(vis, in_fov)
    assert 0 < vis.sum() < len(P)  # some landmarks leave the field of view
    np.testing.assert_allclose(cam.bearing(uv[vis]), theta[vis], rtol=0, atol=1e-12)
    # p = (u_n, 1) is proportional to (q_x, q_y), theory §1
    p = cam.points_1d(uv[vis])
    np.testing.assert_allclose(p[:, 0], np.tan(theta[vis]), rtol=1e-12, atol=1e-12)
    assert cam.horizontal_fov == pytest.approx(2 * np.arctan(400 / 400), abs=0.01)


def test_perspective_rays_invert_projection(rng):
    cam = PerspectiveCamera()
    d = np.column_stack(
        (rng.uniform(-1, 1, 50), rng.uniform(1, 3, 50), rng.uniform(-0.5, 0.5, 50))
    )
    uv, _ = cam.project_local(d)
    np.testing.assert_allclose(
        cam.rays(uv), d / np.linalg.norm(d, axis=1, keepdims=True), rtol=0, atol=1e-12
    )


def _calibrate(rng):
    """A real cv2.omnidir.calibrate run on synthetic chessboard views."""
    truth = _distorted_camera()
    grid = np.array([[i * 0.1, j * 0.1, 0] for j in range(6) for i in range(9)])
    obj, img = [], []
    while len(obj) < 10:
        rvec = rng.normal(scale=0.4, size=3)
        tvec = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.3, 0.8)])
        ip, _ = cv2.omnidir.projectPoints(
            grid.reshape(-1, 1, 3), rvec, tvec, truth.K, truth.xi, truth.D[None]
        )
        if np.all((ip > 0) & (ip < (800, 600))):
            obj.append(grid.reshape(-1, 1, 3))
            img.append(ip + rng.normal(scale=0.1, size=ip.shape))
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-8)
    rms, K, xi, D, *_ = cv2.omnidir.calibrate(
        obj, img, (800, 600), None, None, None, 0, crit
    )
    assert rms < 0.5  # px: the calibration converged (noise 0.1 px)
    return K, xi, D


def test_omnidir_calibration_loads_directly(rng, tmp_path):
    K, xi, D = _calibrate(rng)
    direct = OmniCamera.from_omnidir(K, xi, D, (800, 600))
    yml = tmp_path / "calib.yml"
    fs = cv2.FileStorage(str(yml), cv2.FILE_STORAGE_WRITE)
    fs.write("K", K)
    fs.write("xi", float(xi[0, 0]))
    fs.write("D", D)
    fs.write("image_width", 800)
    fs.write("image_height", 600)
    fs.release()
    npz = tmp_path / "calib.npz"
    np.savez(npz, K=K, xi=xi, D=D, image_size=np.array([800, 600]))
    X = _visible_sphere_points(rng, direct, 50)
    ref, _ = cv2.omnidir.projectPoints(
        X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, float(xi[0, 0]), D
    )
    for cam in (direct, load_omnidir_calibration(yml), load_omnidir_calibration(npz)):
        assert cam.image_size == (800, 600)
        np.testing.assert_array_equal(cam.K, K)
        assert cam.xi == float(xi[0, 0])
        uv, _ = cam.project_model(X)
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"K": np.eye(3) * -1}, "fx, fy > 0"),
        ({"D": np.zeros(3)}, "k1, k2, p1, p2"),
        ({"xi": -0.1}, "xi"),
        ({"blind_radius": 300.0}, "blind_radius"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OmniCamera(**kwargs)


def test_bad_calibration_files_raise(tmp_path):
    with pytest.raises(ValueError, match="no such calibration file"):
        load_omnidir_calibration(tmp_path / "missing.yml")
    bad = tmp_path / "calib.npz"
    np.savez(bad, K=np.eye(3))
    with pytest.raises(ValueError, match="missing xi"):
        load_omnidir_calibration(bad)
    txt = tmp_path / "calib.txt"
    txt.write_text("K = 1")
    with pytest.raises(ValueError, match=r"expected \.npz"):
        load_omnidir_calibration(txt)
