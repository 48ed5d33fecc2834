"""Tests of tt1d_ctrl.geometry.recovery: poses from a calibrated tensor (theory §9)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import THEORY_POINTS, tensor_oracle

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.estimation import estimate_tensor
from tt1d_ctrl.geometry.recovery import PosePrior, PoseRecovery, recover_poses

ORIGIN = (0.0, 0.0, 0.0)
DEG = np.pi / 180.0


def scene(rng, n, sigma=0.0, heading=np.pi, points=6.0):
    """Cameras 1, 2 in a 6 m box (at least 0.5 m from the target and each other)."""
    while True:
        c1 = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-heading, heading)]
        c2 = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-heading, heading)]
        if min(np.hypot(*c1[:2]), np.hypot(*c2[:2]), np.hypot(*(c1 - c2)[:2])) > 0.5:
            break
    P = rng.uniform(-points, points, (n, 2))
    th = [bearings(c, P) + sigma * rng.standard_normal(n) for c in (c1, c2, ORIGIN)]
    return c1, c2, th


def is_pose(cand, c1, c2, tol=1e-9):
    """Candidate equals the true poses once scaled to the true |C1|."""
    s = np.hypot(*c1[:2])
    return (
        abs(wrap_angle(cand.phi1 - c1[2])) < tol
        and abs(wrap_angle(cand.phi2 - c2[2])) < tol
        and np.allclose(cand.c1 * s, c1[:2], rtol=0, atol=tol)
        and np.allclose(cand.c2 * s, c2[:2], rtol=0, atol=tol)
    )


def test_all_16_candidates_reproduce_plus_minus_T(rng):
    for _ in range(200):
        c1, c2, _ = scene(rng, 0)
        T = tensor_oracle(c1, c2)
        rec = recover_poses(3.7 * T)  # any scale
        assert len(rec.candidates) == 16 and not rec.resolved
        assert rec.selected_by == "unresolved"
        assert any(is_pose(c, c1, c2) for c in rec.candidates)
        u = T / np.linalg.norm(T)
        for c in rec.candidates:
            assert c.cheirality is None
            Tc = tensor_oracle((*c.c1, c.phi1), (*c.c2, c.phi2))
            Tc = Tc / np.linalg.norm(Tc)
            sign = np.sign(Tc @ u)
            # Exact algebra (theory §9: all 16 reproduce ±T to 1.8e-15).
            np.testing.assert_allclose(sign * Tc, u, rtol=1e-12, atol=1e-12)
            # |C1| = |h| = 1 by construction of the unit: round-off.
            np.testing.assert_allclose(np.hypot(*c.c1), 1.0, rtol=1e-12, atol=1e-12)


def test_cheirality_keeps_the_truth_and_a_prior_picks_it(rng):
    trials, ambiguous = 500, 0
    for _ in range(trials):
        c1, c2, th = scene(rng, 30)
        T = tensor_oracle(c1, c2)
        rec = recover_poses(T, *th)
        assert rec.resolved and rec.selected_by == "cheirality"
        assert any(is_pose(c, c1, c2) for c in rec.candidates)
        assert all(c.cheirality == 1.0 for c in rec.candidates)
        ambiguous += rec.ambiguous
        if rec.ambiguous:
            assert {c.root for c in rec.candidates} == {1, -1}
        else:  # unique survivor: the truth
            assert len(rec.candidates) == 1 and is_pose(rec, c1, c2)
        # A known camera 1 (theory §6) in metres resolves the genuine ambiguity.
        with_prior = recover_poses(T, *th, prior=PosePrior(c1=c1))
        assert with_prior.selected_by == "prior" and is_pose(with_prior, c1, c2)
    # theory §9: the ± root survives in 46 of 2000 configurations (2.3%).
    assert 0 < ambiguous < 0.08 * trials


def test_prior_without_bearings_picks_the_truth(rng):
    for _ in range(50):
        c1, c2, _ = scene(rng, 0)
        rec = recover_poses(tensor_oracle(c1, c2), prior=PosePrior(c1=c1, c2=c2))
        assert not rec.resolved and rec.selected_by == "prior" and is_pose(rec, c1, c2)


@pytest.mark.parametrize(
    ("c1", "c2"),
    [
        ((-0.55, -1.35, -35 * DEG), (-0.30, -0.90, -20 * DEG)),
        ((1, -3, 0.3), (-0.8, -1.6, -0.5)),
    ],
    ids=["A", "C"],
)
def test_spec_vectors_recover_their_poses(c1, c2):
    th = [bearings(c, THEORY_POINTS) for c in (c1, c2, ORIGIN)]
    rec = recover_poses(estimate_tensor(*th), *th)
    metric = rec.scaled(c1_distance=float(np.hypot(*c1[:2])))
    # Noise-free 5-point estimate (error ~1e-13) then closed-form recovery.
    np.testing.assert_allclose(metric.pose1, c1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(metric.pose2, c2, rtol=1e-9, atol=1e-9)
    assert metric.scale_source.startswith("c1_distance")


def test_uncalibrated_estimate_recovers_poses(rng):
    c1, c2, th = scene(rng, 12)
    est = estimate_tensor(*th, calibrated=False)
    rec = recover_poses(est, *th, prior=PosePrior(c2=c2))
    # Noise-free 7-point estimate (error ~1e-12) satisfies (K1), (K2) to round-off.
    assert is_pose(rec, c1, c2, tol=1e-8)


def test_scaled_applies_one_metric_length(rng):
    c1, c2, th = scene(rng, 30)
    rec = recover_poses(tensor_oracle(c1, c2), *th, prior=PosePrior(c2=c2))
    for kwargs in (
        {"c1_distance": np.hypot(*c1[:2])},
        {"c2_distance": np.hypot(*c2[:2])},
        {"baseline": np.hypot(*(c1 - c2)[:2])},
    ):
        metric = rec.scaled(**kwargs)
        # A single positive factor applied to exact positions: round-off.
        np.testing.assert_allclose(metric.c1, c1[:2], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(metric.c2, c2[:2], rtol=1e-9, atol=1e-9)
        # Scaling leaves the headings untouched: bit for bit.
        np.testing.assert_allclose(metric.phi1, rec.phi1, rtol=0, atol=0)
        assert all(
            np.allclose(a.c1 / b.c1, metric.c1 / rec.c1)
            for a, b in zip(metric.candidates, rec.candidates, strict=True)
        )
    for bad in ({}, {"c1_distance": 1.0, "baseline": 2.0}, {"c2_distance": -1.0}):
        with pytest.raises(ValueError):
            rec.scaled(**bad)


#: theory §9 table: sigma (deg) -> (median, 95th percentile) of heading error and of
#: the direction error of C1, C2, in degrees (upper ends of the stated ranges).
THEORY_PIPELINE = {0.5: ((0.18, 1.3), (0.40, 1.54)), 1.0: ((0.35, 2.4), (0.75, 3.1))}


@pytest.mark.parametrize("sigma", sorted(THEORY_PIPELINE))
def test_noisy_pipeline_matches_spec_table(rng, sigma):
    heading_err, direction_err = [], []
    for _ in range(300):
        c1, c2, th = scene(rng, 40, sigma * DEG, heading=0.6, points=5.0)
        rec = recover_poses(estimate_tensor(*th), *th, cheirality_tol=0.05)
        assert np.isfinite([rec.phi1, rec.phi2, *rec.c1, *rec.c2]).all()
        heading_err += [wrap_angle(rec.phi1 - c1[2]), wrap_angle(rec.phi2 - c2[2])]
        for got, true in ((rec.c1, c1), (rec.c2, c2)):
            direction_err.append(
                wrap_angle(np.arctan2(*got[::-1]) - np.arctan2(*true[1::-1]))
            )
    for errs, (median, p95) in zip(
        (heading_err, direction_err), THEORY_PIPELINE[sigma], strict=True
    ):
        errs = np.abs(np.rad2deg(errs))
        # theory §10 does not state its random configurations; ours are the §8 ones of
        # test_estimation. Medians within a factor 2 of the table, 95th percentiles
        # (tail of near-degenerate draws) within a factor 3.
        assert median / 2 < np.median(errs) < 2 * median
        assert np.percentile(errs, 95) < 3 * p95


def test_degenerate_tensors_raise_instead_of_nan(rng):
    c1, _, _ = scene(rng, 0)
    with pytest.raises(DegenerateGeometryError, match="camera 2 at camera 1"):
        recover_poses(tensor_oracle(c1, c1))
    with pytest.raises(DegenerateGeometryError, match="camera 2 at the target"):
        recover_poses(tensor_oracle(c1, (0.0, 0.0, 0.3)))
    with pytest.raises(DegenerateGeometryError, match="camera 1 at the target"):
        recover_poses(tensor_oracle((0.0, 0.0, 0.3), c1))
    with pytest.raises(DegenerateGeometryError, match="zero"):
        recover_poses(np.zeros(8))
    with pytest.raises(ValueError, match="shape \\(8,\\)"):
        recover_poses(np.ones(7))


def test_arbitrary_tensors_give_finite_candidates(rng):
    # Random 8-vectors violate (K1), (K2) and often give circles that do not meet:
    # beta is clipped to 0 and the two roots merge (theory §9). No NaN, no warning.
    merged = 0
    for _ in range(200):
        rec = recover_poses(
            rng.standard_normal(8), *rng.uniform(-np.pi, np.pi, (3, 10))
        )
        assert isinstance(rec, PoseRecovery)
        for c in rec.candidates:
            assert np.isfinite([c.phi1, c.phi2, *c.c1, *c.c2, c.cheirality]).all()
        merged += len({c.root for c in rec.candidates}) == 1
    assert merged > 0


def test_bearing_arguments_are_validated(rng):
    c1, c2, th = scene(rng, 10)
    T = tensor_oracle(c1, c2)
    with pytest.raises(ValueError, match="all three"):
        recover_poses(T, th[0], th[1])
    with pytest.raises(ValueError, match="equal length"):
        recover_poses(T, th[0], th[1][:5], th[2])
    with pytest.raises(ValueError, match="finite"):
        recover_poses(T, th[0], th[1], np.full(10, np.inf))
