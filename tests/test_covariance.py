"""The first-order covariance of the normalised tensor against Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.estimation import (
    estimate_tensor,
    normalize_tensor,
    normalized_covariance,
)
from tt1d_ctrl.geometry.tensor import tensor_from_poses

C1 = np.array([-0.6, -1.8, 0.0])


@pytest.mark.parametrize(
    ("c2", "high"),
    [
        ((-0.3, -0.9, 0.2), 1.35),
        ((-0.55, -1.55, 0.1), 1.35),
        ((0.02, -0.03, 0.0), 1.55),
    ],
)
def test_predicted_std_matches_monte_carlo(rng, c2, high):
    # 400 trials: the Monte Carlo std of each element is known to about 3.5 %
    # (1/sqrt(2 * 400)); first-order theory plus the residual-based noise estimate
    # agree within 25 % at well-conditioned poses (measured worst 20 %): factor 1.35.
    # 3.6 cm from the target the system is nearly degenerate (theory §8) and the
    # prediction is conservative for N211, N212, N221 (measured 1.24-1.39x): allow
    # 1.55 above, never more than 1.35 below.
    pts = rng.uniform(-4.0, 4.0, (60, 2))
    truth = normalize_tensor(tensor_from_poses(C1, c2))
    sigma = np.radians(0.2)
    errors, predicted = [], []
    for _ in range(400):
        th = [
            bearings(c, pts) + sigma * rng.standard_normal(60)
            for c in (C1, c2, np.zeros(3))
        ]
        est = estimate_tensor(*th)
        errors.append(est.normalized - truth)
        predicted.append(np.diag(normalized_covariance(est, *th)))
    mc = np.std(errors, axis=0)
    pred = np.sqrt(np.mean(predicted, axis=0))
    keep = mc > 1e-6  # N121 = 1 exactly
    ratio = pred[keep] / mc[keep]
    assert np.all((ratio > 1 / 1.35) & (ratio < high)), ratio


def test_covariance_refuses_an_undetermined_estimate(rng):
    pts = rng.uniform(-4.0, 4.0, (20, 2))
    th = [bearings(c, pts) for c in (C1, C1, np.zeros(3))]  # camera 2 at camera 1
    est = estimate_tensor(*th)
    with pytest.raises(DegenerateGeometryError, match="dimension"):
        normalized_covariance(est, *th)
