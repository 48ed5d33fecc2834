"""The position-based filter need not know its start: camera 1 is estimated with it.

Camera 1 is the start view, so its pose is known only as well as the start: the
prior's error is camera 1's error, fully correlated with the initial state. The
filter (tt1d_ctrl.filters.augmented_ekf) estimates both; the tests draw the prior
from its stated covariance, as a user's measured start would be.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from tt1d_ctrl.filters.augmented_ekf import AugmentedEKF
from tt1d_ctrl.filters.ekf import FilterParams
from tt1d_ctrl.functions import evaluate
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import prior_of_start, simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"
PB = load_scenario(SIMS / "paper_pb.toml")
#: At least 50 seeded runs, each with its own drawn prior.
SEEDS = tuple(range(50))


@pytest.fixture(scope="module")
def runs():
    return [simulate(PB.with_overrides(seed=s)) for s in SEEDS]


def test_the_published_prior_is_not_the_truth():
    assert PB.pb.prior_pose is None and PB.pb.prior_error == "drawn"
    errors = np.array([prior_of_start(PB.with_overrides(seed=s)) for s in SEEDS])
    errors -= np.asarray(PB.robot.x0)
    # The draws follow the stated prior covariance: normalised, chi2 with 3 dof.
    z = errors / np.asarray(PB.pb.prior_sigma)
    assert np.all(np.abs(errors[:, :2]).max(axis=1) > 0)
    mean_chi2 = float(np.mean(np.sum(z**2, axis=1)))
    low, high = chi2.ppf([0.005, 0.995], 3 * len(SEEDS)) / len(SEEDS)
    assert low <= mean_chi2 <= high
    # The same seed draws the same prior; another seed another.
    assert np.array_equal(prior_of_start(PB), prior_of_start(PB))
    assert not np.array_equal(
        prior_of_start(PB), prior_of_start(PB.with_overrides(seed=1))
    )


def test_drawn_priors_give_a_consistent_filter_and_runs_that_converge(runs):
    # Ensemble NEES: the mean over S runs at one step is chi2(3 S) / S if consistent;
    # 99 % band for S = 50: [2.18, 3.97]. Over the tracking phase (steps 5-70, the
    # tensor determined) measured: grand mean 2.59, 85 % of the steps inside the band.
    nees = np.array([r.nees for r in runs])
    tracking = nees[:, 5:71]
    assert np.isfinite(tracking).all()
    s = len(runs)
    low, high = chi2.ppf([0.005, 0.995], 3 * s) / s
    per_step = tracking.mean(axis=0)
    assert np.mean((per_step >= low) & (per_step <= high)) >= 0.8
    assert low <= tracking.mean() <= high
    # At least 98 % within 3 cm / 2 deg over the last second. Measured: 50 of 50
    # (worst 0.96 cm, 0.21 deg).
    converged = [r.summary["converged"] for r in runs]
    assert np.mean(converged) >= 0.98, [r.summary["envelope_position_m"] for r in runs]


def test_taking_the_prior_as_camera_1_exactly_is_overconfident(runs):
    # The paper's filter (camera 1 = the prior mean, exactly) on the first 10 of the
    # same drawn priors: measured median of the mean NEES 379 (a consistent filter: 3;
    # this filter on the same priors: 1.7).
    known = PB.with_overrides(pb__camera1_state="known")
    nees = [np.nanmean(simulate(known.with_overrides(seed=s)).nees) for s in SEEDS[:10]]
    assert np.median(nees) > 50
    assert np.median([np.nanmean(r.nees) for r in runs[:10]]) < 5


def test_measurement_jacobian_in_camera_1_against_finite_differences(rng):
    for _ in range(20):
        x = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-1, 1)])
        c1 = np.array([*rng.uniform(-3, -1, 2), rng.uniform(-1, 1)])
        z, H, H1 = (np.array(a) for a in evaluate("measurement_camera1", x, c1))
        z2, H2 = (np.array(a) for a in evaluate("measurement", x, c1))
        np.testing.assert_allclose(z, z2, rtol=0, atol=1e-14)
        np.testing.assert_allclose(H, H2, rtol=0, atol=1e-12)
        h = 1e-6
        fd = np.column_stack(
            [
                (np.array(evaluate("measurement", x, c1 + h * e)[0])
                 - np.array(evaluate("measurement", x, c1 - h * e)[0])) / (2 * h)
                for e in np.eye(3)
            ]
        )  # fmt: skip
        np.testing.assert_allclose(H1, fd, rtol=1e-6, atol=1e-7)


def test_augmented_filter_learns_camera_1_from_the_motion(rng):
    # Noise-free measurements of the true poses along a straight drive, a prior 5 cm
    # and 2 deg off (one of its sigmas): camera 1's estimate moves towards the truth
    # and both estimates stay within 3 sigma.
    c1 = np.array([-0.6, -1.8, 0.0])
    prior = c1 + np.array([0.05, -0.05, math.radians(2.0)])
    P0 = np.diag([0.05, 0.05, math.radians(2.0)]) ** 2
    params = FilterParams(
        Ts=0.5, ell=0.1, c1=prior, Q=np.eye(3) * 1e-8, R=np.eye(3) * 1e-6
    )
    ekf = AugmentedEKF(params, prior, P0)
    assert np.allclose(ekf.camera1, prior) and np.allclose(ekf.camera1_covariance, P0)
    x = c1.copy()
    u = np.array([0.05, 0.02])
    for _ in range(40):
        x = np.array(evaluate("exact_flow", x, u, 0.1, 0.5)[0]).ravel()
        T = tensor_from_poses(c1, x)
        ekf.advance(u, (T / T[2])[[3, 4, 0]])
    e1 = ekf.camera1 - c1
    assert np.hypot(*e1[:2]) < 0.5 * np.hypot(0.05, 0.05)
    for err, P in ((e1, ekf.camera1_covariance), (ekf.mean - x, ekf.covariance)):
        assert np.all(np.abs(err) <= 3 * np.sqrt(np.diag(P)))


def test_augmented_filter_needs_the_plain_ekf():
    params = FilterParams(
        Ts=0.5, ell=0.1, c1=np.zeros(3), Q=np.eye(3), R=np.eye(3), kind="ukf"
    )
    with pytest.raises(ValueError, match="kind = 'ekf'"):
        AugmentedEKF(params, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match=re.escape("needs pb.filter = 'ekf'")):
        PB.with_overrides(pb__filter="ukf")
