"""Matching, verification, tracking and recovery of features in rendered images.

Ground truth: the world point of a correspondence is where the ray of its
target-image keypoint meets its marker (``Renderer.ground_truth``); a match is
correct when the initial-image keypoint lies on the same marker within 2 cm of it.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.errors import TrackingLostError
from tt1d_ctrl.geometry.estimation import estimate_tensor
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.sim.scenario import SceneParams
from tt1d_ctrl.vision.camera import OmniCamera, PerspectiveCamera
from tt1d_ctrl.vision.features import (
    ImageMotion,
    detect,
    detect_in_windows,
    detection_mask,
    match,
)
from tt1d_ctrl.vision.render import Renderer, RenderParams
from tt1d_ctrl.vision.tracking import FeatureTracker, TrackerParams

LANDMARKS = SceneParams(count=60, radius_min=1.5, radius_max=4.0).landmarks()
START = np.array([-0.55, -1.35, np.radians(-35.0)])  # the paper's IB start
TARGET = np.zeros(3)
DEG = np.pi / 180


@pytest.fixture(scope="module")
def views():
    cv2.setNumThreads(1)
    r = Renderer(OmniCamera(), LANDMARKS, RenderParams())
    return r, r.render(START), r.render(TARGET)


def _correct(r, f1, f3, tr):
    m3, P = r.ground_truth(f3, tr.target_px)
    m1, P1 = r.ground_truth(f1, tr.initial_px)
    ok = (m1 == m3) & (m3 >= 0) & (np.linalg.norm(P1 - P, axis=1) < 0.02)
    return ok, P


def _match_quality(r, f1, f3, detector):
    mask = detection_mask(r.camera, 8)
    p3, d3, norm = detect(f3.image, mask, detector)
    p1, d1, _ = detect(f1.image, mask, detector)
    pairs = match(d3, d1, norm, 0.7)
    m3, P3 = r.ground_truth(f3, p3[pairs[:, 0]])
    m1, P1 = r.ground_truth(f1, p1[pairs[:, 1]])
    ok = (m1 == m3) & (m3 >= 0) & (np.linalg.norm(P1 - P3, axis=1) < 0.02)
    return int(ok.sum()), len(pairs)


def test_sift_is_the_better_matcher_on_these_markers(views):
    # The detector choice of tracking.py: on the paper's IB views SIFT gives ~180
    # correct matches out of ~200 (90 %), ORB ~70 out of ~170 (40 %). Bounds with
    # margin: SIFT at least twice ORB's correct matches and 80 % correct.
    r, f1, f3 = views
    sift_ok, sift_n = _match_quality(r, f1, f3, "sift")
    orb_ok, orb_n = _match_quality(r, f1, f3, "orb")
    assert sift_ok >= 2 * orb_ok
    assert sift_ok / sift_n >= 0.8
    assert orb_ok / orb_n < 0.6


def test_matched_bearings_are_within_their_stated_error(views):
    # theta3 is exact by the definition of ground truth; theta1 carries the
    # keypoint's repeatability between the views: measured median 0.05 deg, 95th
    # percentile 0.18 deg over ~180 correct matches. Bounds: 0.1 and 0.3 deg.
    r, f1, f3 = views
    tr = FeatureTracker(
        r.camera, TrackerParams(), f3.image, f1.image, np.random.default_rng(1)
    )
    ok, P = _correct(r, f1, f3, tr)
    assert ok.sum() >= 150
    e1 = np.abs(wrap_angle(tr.theta1[ok] - bearings(START, P[ok])))
    e3 = np.abs(wrap_angle(tr.theta3[ok] - bearings(TARGET, P[ok])))
    assert np.median(e1) < 0.1 * DEG
    assert np.percentile(e1, 95) < 0.3 * DEG
    np.testing.assert_allclose(e3, 0.0, rtol=0, atol=1e-9)


def _drive(r, tr, poses):
    out = []
    for p in poses:
        out.append((p, *tr.step(r.render(p).image)))
    return out


def test_tracked_bearings_and_tensor_match_the_truth_within_noise(views, rng):
    # Along 41 frames from the start towards the target, the verified triplets
    # have bearing errors of median < 0.1 deg (measured 0.04-0.07) and 90th
    # percentile < 0.3 deg (measured 0.15-0.24). The tensor estimated from them is
    # compared with the analytic one, T / T121 of eq. (4): its error must lie
    # within the 99th percentile of estimates from ideal bearings of the same
    # points with Gaussian noise of the measured RMS error (Monte Carlo, 200 runs).
    r, f1, f3 = views
    tr = FeatureTracker(
        r.camera, TrackerParams(), f3.image, f1.image, np.random.default_rng(1)
    )
    _, P = _correct(r, f1, f3, tr)
    end = np.array([-0.25, -0.6, -15.0 * DEG])
    poses = [START + (end - START) * k / 40 for k in range(41)]
    for k, (pose, th1, th2, th3, ids) in enumerate(_drive(r, tr, poses)):
        if k < 5:  # not yet verified: camera 2 is still next to camera 1
            continue
        keep = np.isfinite(P[ids]).all(1)  # (a keypoint off every marker: none)
        assert keep.mean() > 0.95
        th1, th2, th3, Q = th1[keep], th2[keep], th3[keep], P[ids[keep]]
        e2 = np.abs(wrap_angle(th2 - bearings(pose, Q)))
        assert np.median(e2) < 0.1 * DEG
        assert np.percentile(e2, 90) < 0.3 * DEG
        if k not in (20, 40):
            continue
        assert tr.determined
        T = tensor_from_poses(START, pose)
        N = T / T[2]
        err = np.abs(estimate_tensor(th1, th2, th3).normalized - N).max()
        e = np.concatenate(
            [
                wrap_angle(th1 - bearings(START, Q)),
                wrap_angle(th2 - bearings(pose, Q)),
                wrap_angle(th3 - bearings(TARGET, Q)),
            ]
        )
        sigma = np.sqrt(np.mean(e**2))
        mc = [
            np.abs(
                estimate_tensor(
                    *[
                        bearings(c, Q) + rng.normal(0, sigma, len(Q))
                        for c in (START, pose, TARGET)
                    ]
                ).normalized
                - N
            ).max()
            for _ in range(200)
        ]
        assert err <= np.percentile(mc, 99), (k, err, np.percentile(mc, 99))


def test_ransac_rejects_the_wrong_matches_once_the_robot_moves(views):
    # At camera 1 (k = 0) nothing can be verified (theory §8); after the robot has
    # moved, the 1D-TT RANSAC rejects the wrong matches and no correct one.
    r, f1, f3 = views
    tr = FeatureTracker(
        r.camera, TrackerParams(), f3.image, f1.image, np.random.default_rng(1)
    )
    ok, _ = _correct(r, f1, f3, tr)
    end = np.array([-0.3, -0.8, -20.0 * DEG])
    steps = _drive(r, tr, [START + (end - START) * k / 20 for k in range(21)])
    assert not (~ok & tr.rejected).sum() == 0 or not (~ok[tr.alive]).any()
    assert (ok & tr.rejected).sum() <= 1  # at most one correct one lost (noise)
    wrong_used = (~ok[steps[-1][4]]).sum()
    assert wrong_used <= 1, wrong_used


def test_camera1_is_not_determined_by_the_copy_of_its_image(views):
    # The current image at the start is a re-render of camera 1's: both smallest
    # singular values vanish and only the noise floor says "not determined".
    r, f1, f3 = views
    tr = FeatureTracker(
        r.camera, TrackerParams(), f3.image, f1.image, np.random.default_rng(1)
    )
    tr.step(r.render(START).image)
    assert not tr.determined
    for k in range(1, 8):
        tr.step(r.render(START + np.array([0.02, 0.03, 0.0]) * k).image)
    assert tr.determined  # 25 cm later


def test_lost_tracks_are_detected_and_recovered(views):
    # Random occlusions (30 % of the time, episodes of 5 frames) make tracks fail;
    # re-detection every 5 frames brings them back, and the loop keeps twice the
    # minimum of verified triplets, with accurate bearings, throughout.
    r0, f1, f3 = views
    p = RenderParams(occlusion_fraction=0.3, occlusion_frames=5.0)  # same patterns
    r = Renderer(r0.camera, LANDMARKS, p)
    tr = FeatureTracker(
        r.camera,
        TrackerParams(redetect_every=5),
        f3.image,
        f1.image,
        np.random.default_rng(1),
    )
    _, P = _correct(r0, f1, f3, tr)
    end = np.array([-0.3, -0.8, -20.0 * DEG])
    steps = _drive(r, tr, [START + (end - START) * k / 40 for k in range(41)])
    assert tr.lost > 50 and tr.recovered > 40 and tr.redetections >= 6
    used = [len(s[4]) for s in steps]
    assert min(used) >= 2 * tr.params.min_tracks
    pose, _, th2, _, ids = steps[-1]
    e2 = np.abs(wrap_angle(th2 - bearings(pose, P[ids])))
    assert np.median(e2) < 0.1 * DEG


def test_detection_in_windows_finds_the_full_images_keypoints(views):
    # Windows of 41 px around keypoints of the full detection (the tracker's
    # live-track windows): nearly all of them come back from the mosaic at the
    # same place (measured: 97 % within 0.01 px), at a fraction of the area.
    r, f1, _ = views
    mask = detection_mask(r.camera, 8)
    pts, _, _ = detect(f1.image, mask, "sift")
    some = pts[:: max(1, len(pts) // 40)]
    windows = np.column_stack((np.floor(some - 20), np.ceil(some + 21))).astype(int)
    got, desc, _ = detect_in_windows(f1.image, mask, "sift", windows)
    assert len(desc) == len(got)
    d = np.linalg.norm(got[:, None] - some[None], axis=2).min(0)
    assert np.mean(d < 0.01) >= 0.9
    inside = np.all((got[:, None] >= windows[None, :, :2] - 1), axis=2).any(1)
    assert inside.all()  # image coordinates, not the mosaic's


def test_too_few_tracks_raise_a_clear_error(views):
    r0, f1, f3 = views
    p = RenderParams(occluder_width=330 * DEG, occluder_start=0.3, period=0.1)
    r = Renderer(r0.camera, LANDMARKS, p)
    tr = FeatureTracker(
        r.camera, TrackerParams(), f3.image, f1.image, np.random.default_rng(1)
    )
    tr.step(r.render(START).image)  # t = 0: no occluder yet
    with pytest.raises(TrackingLostError, match=r"only \d+ feature tracks fit"):
        for _ in range(5):
            tr.step(r.render(START).image)


def test_image_rotation_is_estimated_from_angular_profiles(views):
    # The profile has 1024 bins (0.35 deg); the parabolic peak refines it to
    # ~0.05 deg for a pure rotation (bound 0.1 deg).
    r, f1, _ = views
    m = ImageMotion(r.camera, f1.image.shape)
    a = m.profile(f1.image)
    for turn in (-0.3, -0.02, 0.05, 0.2):
        f = r.render(START + np.array([0.0, 0.0, turn]))
        # a CCW turn of the robot increases bearings; mirrored: image angles fall
        assert m.shift(a, m.profile(f.image)) == pytest.approx(-turn, abs=0.1 * DEG)


def test_pinhole_image_shift_is_estimated_by_phase_correlation():
    # A turn of a pinhole camera shifts the image sideways by about fx tan(turn):
    # ground truth here is the median horizontal motion of the projected marker
    # centres (the motion is not uniform across a pinhole image). Phase correlation
    # on the image reduced 4x, measured: within 2.3 px up to 9 deg a frame (fx = 400
    # px: 71 px), beyond the ~5 deg where the column-mean correlation used before
    # flipped sign. The bound, 3 px, is well inside what LK's 21 px window absorbs
    # from its initial guess.
    cam = PerspectiveCamera()
    r = Renderer(cam, LANDMARKS, RenderParams())
    pose = np.array([0.0, -1.8, 0.0])
    f0 = r.render(pose)
    m = ImageMotion(cam, f0.image.shape)
    a = m.profile(f0.image)
    uv0, vis0 = cam.project(pose, LANDMARKS)
    for turn in np.radians([-9.0, -7.5, -4.7, -1.0, 2.0, 6.0]):
        turned = pose + np.array([0.0, 0.0, turn])
        uv1, vis1 = cam.project(turned, LANDMARKS)
        both = vis0 & vis1
        true = float(np.median(uv1[both, 0] - uv0[both, 0]))
        est = m.shift(a, m.profile(r.render(turned).image))
        assert est == pytest.approx(true, abs=3.0), (np.degrees(turn), est, true)


def test_derotation_removes_the_rotation_drift_of_lk(views):
    # A robot turning on the spot: translational LK on rotating windows drifts by
    # ~0.13 px per 0.05 rad (0.9 deg after 2.5 rad, measured); with the previous
    # image turned by the estimated rotation it stays near the detection error.
    # No re-detection here, to see the drift itself.
    r, f1, f3 = views
    med = {}
    for derotate in (True, False):
        tp = TrackerParams(derotate=derotate, redetect_every=10**6)
        tr = FeatureTracker(r.camera, tp, f3.image, f1.image, np.random.default_rng(1))
        ok, P = _correct(r, f1, f3, tr)
        for k in range(1, 51):
            pose = START + np.array([0.0, 0.0, 0.05 * k])
            tr._track(r.render(pose).image)
        ids = np.flatnonzero(tr.alive & ok)
        e = wrap_angle(r.camera.bearing(tr.current_px[ids]) - bearings(pose, P[ids]))
        med[derotate] = np.median(np.abs(e))
    assert med[True] < 0.15 * DEG
    assert med[False] > 0.5 * DEG


def test_perspective_tracks_leave_the_field_of_view_and_come_back():
    # A pinhole turning left then back: features leave the image (lost) and are
    # re-matched when they reappear.
    cam = PerspectiveCamera()
    r = Renderer(cam, LANDMARKS, RenderParams())
    start = np.array([0.0, -1.0, 0.0])
    f1, f3 = r.render(start), r.render(np.array([0.0, -0.5, 0.0]))
    tr = FeatureTracker(
        cam,
        TrackerParams(redetect_every=3, min_tracks=5),
        f3.image,
        f1.image,
        np.random.default_rng(2),
    )
    n0 = tr.n_alive
    turns = np.concatenate((np.linspace(0, 0.35, 8), np.linspace(0.35, 0, 8)))
    alive = []
    for a in turns:
        tr.step(r.render(start + np.array([0.0, 0.0, a])).image)
        alive.append(tr.n_alive)
    assert min(alive) < 0.8 * n0  # some left the field of view
    assert tr.recovered > 0 and alive[-1] >= 0.7 * n0


def test_too_few_initial_matches_raise(views):
    r, f1, _ = views
    blank = np.full_like(f1.image, 118)
    with pytest.raises(TrackingLostError, match="match the initial image"):
        FeatureTracker(
            r.camera, TrackerParams(), blank, f1.image, np.random.default_rng(0)
        )


@pytest.mark.parametrize(
    ("kwargs", "match_text"),
    [
        ({"detector": "surf"}, "detector"),
        ({"ratio": 1.0}, "ratio"),
        ({"min_tracks": 4}, "min_tracks"),
        ({"window": 10}, "odd"),
    ],
)
def test_bad_tracker_params_raise(kwargs, match_text):
    with pytest.raises(ValueError, match=match_text):
        TrackerParams(**kwargs)
