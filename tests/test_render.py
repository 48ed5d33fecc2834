"""The renderer: exact marker geometry, ground truth, noise, blur and occlusion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.sim.scenario import SceneParams
from tt1d_ctrl.vision.camera import OmniCamera, PerspectiveCamera
from tt1d_ctrl.vision.render import Renderer, RenderParams

LANDMARKS = SceneParams(count=60, radius_min=1.5, radius_max=4.0).landmarks()
START = np.array([-0.55, -1.35, np.radians(-35.0)])


def _exact_marker(r: Renderer, frame, j: int) -> tuple[np.ndarray, tuple]:
    """Marker j of a frame ray-cast pixel by pixel: the exact map, same mipmap."""
    i = int(frame.drawn[j])
    x0, y0, x1, y1 = (int(v) for v in frame.boxes[j])
    u, v = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1))
    st, _ = r.texture_coordinates(
        frame.pose, np.column_stack((u.ravel(), v.ravel())), np.full(u.size, i)
    )
    tex = r.texture(i, max(x1 - x0, y1 - y0))
    a, n = r.params.marker_size, tex.shape[0]
    mx = ((st[:, 0] / a + 0.5) * n - 0.5).reshape(u.shape).astype(np.float32)
    my = ((0.5 - st[:, 1] / a) * n - 0.5).reshape(u.shape).astype(np.float32)
    out = frame.image[y0:y1, x0:x1].copy()
    cv2.remap(
        tex,
        np.nan_to_num(mx, nan=-1e3),
        np.nan_to_num(my, nan=-1e3),
        cv2.INTER_LINEAR,
        dst=out,
        borderMode=cv2.BORDER_TRANSPARENT,
    )
    inside = (mx > 1) & (mx < n - 2) & (my > 1) & (my < n - 2)
    return out, inside


def test_markers_are_drawn_where_the_exact_projection_puts_them():
    # Compositing interpolates the exact texture coordinates of an 8 x 8 grid of
    # each box. Against a per-pixel ray cast the grey levels inside the markers
    # agree to interpolation error: a mean below 3 grey levels (measured 0.1-1.1),
    # while a 0.5 px misplacement of cells of 15-245 would give ~20.
    r = Renderer(OmniCamera(), LANDMARKS, RenderParams(noise=0.0))
    frame = r.render(START)
    checked = 0
    b = frame.boxes
    for j in range(len(frame.drawn)):
        later = b[j + 1 :]
        overlapped = np.any(
            (later[:, 0] < b[j, 2])
            & (later[:, 2] > b[j, 0])
            & (later[:, 1] < b[j, 3])
            & (later[:, 3] > b[j, 1])
        )
        if overlapped:  # a nearer marker is drawn over part of it
            continue
        exact, inside = _exact_marker(r, frame, j)
        x0, y0, x1, y1 = frame.boxes[j]
        got = frame.image[y0:y1, x0:x1].astype(float)
        diff = np.abs(got - exact.astype(float))[inside]
        assert diff.mean() < 3.0, (j, diff.mean())
        checked += 1
    assert checked >= 20


def test_ground_truth_returns_the_world_point_seen_at_a_pixel(rng):
    r = Renderer(OmniCamera(), LANDMARKS, RenderParams(noise=0.0))
    frame = r.render(START)
    idx = frame.drawn
    st = rng.uniform(-0.18, 0.18, (len(idx), 2))  # inside the 0.4 m squares
    P = r.world_points(idx, st)
    uv, _ = r.camera.project(START, P)
    marker, points = r.ground_truth(frame, uv)
    # a nearer marker may cover the point: the pixel then shows that one's point
    front = marker == idx
    assert front.mean() > 0.8
    np.testing.assert_allclose(points[front], P[front], rtol=0, atol=1e-9)
    d = np.linalg.norm(points[~front, :2] - START[:2], axis=1)
    assert np.all(d < np.linalg.norm(P[~front, :2] - START[:2], axis=1))
    background = np.array([[r.camera.center[0] + 100.0, r.camera.center[1] + 5]])
    m, p = r.ground_truth(frame, background)
    assert m[0] == -1 and np.isnan(p).all()


def test_markers_face_the_target_and_backs_are_not_drawn():
    L = np.array([[0.0, 2.0, 1.0], [0.0, -2.0, 1.0]])  # both face the origin
    r = Renderer(OmniCamera(), L, RenderParams(noise=0.0))
    # from (0, 3) the first marker shows its back, the second its front
    frame = r.render(np.array([0.0, 3.0, 0.0]))
    assert frame.drawn.tolist() == [1]
    frame = r.render(np.zeros(3))
    assert sorted(frame.drawn.tolist()) == [0, 1]


def test_image_noise_has_the_stated_deviation():
    # rint(N(0, 4)) has standard deviation sqrt(4 + 1/12) = 2.02; 10^5 background
    # pixels estimate it to 0.5 %
    r = Renderer(OmniCamera(), LANDMARKS[:1], RenderParams(noise=2.0))
    img = r.render(START).image.astype(float)
    # background inside the annulus (radius 116-227 px), away from the marker
    patch = np.concatenate(
        [img[280:350, 180:240].ravel(), img[150:200, 380:430].ravel()]
    )
    assert np.std(patch) == pytest.approx(np.sqrt(4 + 1 / 12), rel=0.03)
    assert np.mean(patch) == pytest.approx(118.0, abs=0.1)


def test_blur_smooths_the_markers():
    sharp = Renderer(OmniCamera(), LANDMARKS, RenderParams(noise=0.0)).render(START)
    blurred = Renderer(
        OmniCamera(), LANDMARKS, RenderParams(noise=0.0, blur=1.5)
    ).render(START)

    def energy(img):
        return np.abs(cv2.Laplacian(img, cv2.CV_64F)).sum()

    assert energy(blurred.image) < 0.6 * energy(sharp.image)


def test_occluder_wedge_hides_its_bearings_from_its_start_time():
    p = RenderParams(
        noise=0.0,
        occluder_width=np.radians(90.0),
        occluder_bearing=np.radians(90.0),
        occluder_start=0.2,
        period=0.1,
    )
    r = Renderer(OmniCamera(), LANDMARKS, p)
    before = [r.render(START) for _ in range(2)][-1]  # t = 0.0, 0.1
    after = r.render(START)  # t = 0.2
    theta = wrap_angle(bearings(START, LANDMARKS))
    in_wedge = np.abs(wrap_angle(theta - np.radians(90.0))) < np.radians(40.0)
    assert np.intersect1d(before.drawn, np.flatnonzero(in_wedge)).size > 0
    cam = r.camera
    uv, vis = cam.project(START, LANDMARKS)
    for i in np.flatnonzero(in_wedge & vis):
        u, v = np.rint(uv[i]).astype(int)
        assert after.image[v, u] == 25  # the occluder's grey covers the marker centre
    # the other side is untouched
    out = np.flatnonzero(~in_wedge & vis & (np.abs(theta) < np.radians(120)))
    same = [
        before.image[v, u] == after.image[v, u] for u, v in np.rint(uv[out]).astype(int)
    ]
    assert np.mean(same) > 0.95


def test_random_occlusion_hides_the_stated_share(rng):
    # Stationary share of a two-state chain; 200 frames x ~50 markers, episodes of
    # 5 frames: the share is estimated to about +-0.03
    p = RenderParams(noise=0.0, occlusion_fraction=0.3, occlusion_frames=5.0, seed=4)
    r = Renderer(OmniCamera(), LANDMARKS, p)
    full = len(
        Renderer(OmniCamera(), LANDMARKS, RenderParams(noise=0.0)).render(START).drawn
    )
    counts = [len(r.render(START).drawn) for _ in range(200)]
    share = 1 - np.mean(counts[20:]) / full
    assert share == pytest.approx(0.3, abs=0.05)


def test_perspective_view_loses_markers_outside_its_field_of_view():
    r = Renderer(PerspectiveCamera(), LANDMARKS, RenderParams(noise=0.0))
    seen = [set(r.render(np.array([0.0, 0.0, a])).drawn) for a in np.radians([0, 60])]
    theta = bearings(np.zeros(3), LANDMARKS)
    half = r.camera.horizontal_fov / 2
    assert all(abs(theta[i]) < half for i in seen[0])
    assert seen[0] - seen[1]  # turning 60 deg: landmarks leave the field of view
    assert seen[1] - seen[0]  # and others enter it


def test_render_is_deterministic_for_a_seed():
    a = Renderer(OmniCamera(), LANDMARKS, RenderParams(seed=3)).render(START).image
    b = Renderer(OmniCamera(), LANDMARKS, RenderParams(seed=3)).render(START).image
    c = Renderer(OmniCamera(), LANDMARKS, RenderParams(seed=4)).render(START).image
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def test_bad_landmarks_raise():
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        Renderer(OmniCamera(), np.zeros((4, 2)), RenderParams())
    with pytest.raises(ValueError, match="origin"):
        Renderer(OmniCamera(), np.zeros((1, 3)), RenderParams())
