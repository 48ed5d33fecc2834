"""The tensor meter with outliers: no spurious "determined" estimate at a degeneracy.

Bearings of the paper's scene (60 landmarks) with 0.2 deg noise and 20 % wrong
correspondences (a random bearing in the current view), as the ideal sensor makes
them; camera 1 is the paper's start.
"""

from __future__ import annotations

import math

import numpy as np

from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.geometry.estimation import estimate_tensor, normalize_tensor
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.runtime.meter import TensorMeter, near_degenerate
from tt1d_ctrl.sim.scenario import SceneParams, SensorParams

C1 = np.array([-0.55, -1.35, math.radians(-35.0)])
NOISE = math.radians(0.2)
OUTLIERS = 0.2


#: The landmarks of sims/paper_ib.toml (planar positions).
SCENE = SceneParams(count=60, radius_min=1.5, radius_max=4.0).landmarks()[:, :2]


class _Views:
    """Noisy bearings of the scene; views 1 and 3 drawn once, view 2 each frame."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.pts = SCENE
        self.theta1 = self._view(C1)
        self.theta3 = self._view(np.zeros(3))

    def _view(self, pose: np.ndarray) -> np.ndarray:
        th = bearings(pose, self.pts)
        return th + NOISE * self.rng.standard_normal(th.shape)

    def frame(self, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        th2 = self._view(pose)
        wrong = self.rng.random(th2.shape) < OUTLIERS
        th2[wrong] = self.rng.uniform(-math.pi, math.pi, int(wrong.sum()))
        return self.theta1, th2, self.theta3


def _meter() -> TensorMeter:
    params = SensorParams(noise=NOISE, outlier_fraction=OUTLIERS)
    return TensorMeter(params, seed=0)


def test_ransac_alone_calls_camera_1_determined():
    # The failure the meter guards against: at camera 1 every tensor antisymmetric in
    # (i, j) fits the true correspondences, and RANSAC picks the member that also fits
    # a few wrong ones. Its two smallest singular values then differ by far more than
    # min_gap = 2.5 (measured on these 10 frames: 8 of 10, gaps of 21-38).
    views, gaps = _Views(0), []
    for _ in range(10):
        est = estimate_tensor(*views.frame(C1), ransac=True, rng=0, residuals=False)
        s = est.singular_values
        gaps.append(s[-2] / s[-1])
    assert sum(g >= 2.5 for g in gaps) >= 5, gaps


def test_meter_at_camera_1_stays_undetermined():
    # At camera 1 RANSAC's estimate lies in the antisymmetric family (its symmetric
    # part is below DEGENERACY_MARGIN), so the meter does not count it. 30 frames at
    # camera 1: none determined.
    views, meter = _Views(0), _meter()
    determined = [meter.estimate(*views.frame(C1)).determined for _ in range(30)]
    assert not any(determined)


def test_meter_determines_and_gates_along_a_path():
    # Leaving camera 1 towards the target, 1 cm a frame: the first determined
    # measurement is a RANSAC estimate clear of the degenerate family that agrees
    # with the frame before; the following ones are least-squares fits on the
    # triplets the last determined tensor accepts, determined by the same gap test
    # as without outliers. Measured (seeds 3-5): first determined at 5-9 cm, one
    # later frame undetermined (seed 3 at 10 cm), none from 15 cm on; 40-53 triplets
    # kept (about 48 true ones a frame, and a wrong one that happens to fit); max
    # |N - N_true| 0.023-0.058 from five frames after the first (0.2 deg noise).
    for seed in (3, 4, 5):
        views, meter = _Views(seed), _meter()
        path = [C1 + np.array([0.0038 * k, 0.0093 * k, 0.0]) for k in range(40)]
        ms = [meter.estimate(*views.frame(c)) for c in path]
        first = next(k for k, m in enumerate(ms) if m.determined)
        assert 3 <= first <= 10, first
        assert sum(not m.determined for m in ms[first:]) <= 2
        assert all(m.determined for m in ms[15:])
        for c, m in zip(path[first + 5 :], ms[first + 5 :], strict=True):
            if m.determined:
                true = normalize_tensor(tensor_from_poses(C1, c))
                assert np.abs(m.N - true).max() < 0.1, (seed, c, m.N, true)
        for m in ms[first:]:
            assert 0.7 * 60 * (1 - OUTLIERS) <= m.n_used <= 60


def test_near_degenerate_families():
    # The true tensor at camera 1 is antisymmetric in (i, j) and at the target has
    # xi = 0 (theory §3, §8): both flagged; both measures grow like 0.5-0.6 x the
    # distance in metres here, so 10 cm away neither is.
    target = np.array([0.0, 0.0, 0.3])
    heading = np.array([-math.sin(C1[2]), math.cos(C1[2]), 0.0])
    assert near_degenerate(tensor_from_poses(C1, C1))
    assert near_degenerate(tensor_from_poses(C1, target))
    assert near_degenerate(tensor_from_poses(C1, C1 + 0.02 * heading))
    assert not near_degenerate(tensor_from_poses(C1, C1 + 0.1 * heading))
    assert not near_degenerate(tensor_from_poses(C1, target + np.array([0.1, 0, 0])))
    assert not near_degenerate(tensor_from_poses(C1, [-0.3, -0.9, -0.35]))


def test_meter_near_the_target_does_not_trust_ransac():
    # At the target every tensor with xi = 0 fits; a fresh meter (no tensor to gate
    # with) runs RANSAC there, whose estimate is flagged undetermined: 30 frames.
    views, meter = _Views(1), _meter()
    target = np.array([0.0, 0.0, 0.2])
    assert not any(meter.estimate(*views.frame(target)).determined for _ in range(30))
