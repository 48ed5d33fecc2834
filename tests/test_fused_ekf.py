"""The fused CasADi EKF is the filterpy-based EKF, to round-off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.filters.ekf import FilterParams, TensorEKF
from tt1d_ctrl.filters.fused_ekf import FusedEKF
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"


def _params(gate=None):
    return FilterParams(
        Ts=0.5, ell=0.1, c1=np.array([-0.6, -1.8, 0.0]),
        Q=np.diag([1e-4, 1e-4, 3e-4]), R=np.eye(3) * 1e-4, gate_nis=gate,
    )  # fmt: skip


def test_fused_equals_filterpy_over_a_sequence(rng):
    for gate in (None, 11.3):  # 11.3: chi2(3) 0.99 quantile, some updates gated
        ref = TensorEKF(_params(gate), [-0.55, -1.7, 0.05], np.eye(3) * 0.01)
        fused = FusedEKF(_params(gate), [-0.55, -1.7, 0.05], np.eye(3) * 0.01)
        gated = 0
        for k in range(40):
            u = rng.normal(size=2) * 0.1
            a, b = ref.predict(u), fused.predict(u)
            np.testing.assert_allclose(b.x, a.x, rtol=1e-12, atol=1e-13)
            T = tensor_from_poses(
                [-0.6, -1.8, 0.0], [-0.5 + 0.01 * k, -1.6 + 0.02 * k, 0.05]
            )
            z = (T / T[2])[[3, 4, 0]] + rng.normal(size=3) * 0.02
            a, b = ref.update(z), fused.update(z)
            gated += not a.updated
            assert a.updated == b.updated
            # Same equations in another arithmetic order: agreement to round-off
            # (1e-10 relative covers the 3x3 solves' conditioning here).
            np.testing.assert_allclose(b.x, a.x, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(b.P, a.P, rtol=1e-10, atol=1e-15)
            np.testing.assert_allclose(b.nis, a.nis, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(
                b.log_likelihood, a.log_likelihood, rtol=1e-9, atol=1e-9
            )
        if gate is not None:
            assert gated > 0  # the gate was exercised


def test_fused_closed_loop_equals_filterpy_loop():
    # The fused EKF is the 3-state filter, camera 1 taken as known.
    sc = load_scenario(SIMS / "paper_pb.toml").with_overrides(
        duration=10.0, pb__camera1_state="known"
    )
    a = simulate(sc.with_overrides(pb__filter="ekf"))
    b = simulate(sc.with_overrides(pb__filter="ekf_fused"))
    # Round-off differences of the filter feed back through the law; 1e-9 m over
    # 20 steps is far below any physical scale yet above accumulated round-off.
    np.testing.assert_allclose(b.x_hat, a.x_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)


def test_fused_step_equals_predict_then_update(rng):
    # step() is predict + update in one CasADi function (the heading of the prior is
    # not wrapped in between): the same belief to round-off, for both filters, gated
    # or not, and with z = None (a predict).
    for gate in (None, 11.3):
        ref = TensorEKF(_params(gate), [-0.55, -1.7, 3.1], np.eye(3) * 0.01)
        fused = FusedEKF(_params(gate), [-0.55, -1.7, 3.1], np.eye(3) * 0.01)
        two = FusedEKF(_params(gate), [-0.55, -1.7, 3.1], np.eye(3) * 0.01)
        for k in range(30):
            u = rng.normal(size=2) * 0.1 + [0.0, 0.3]  # the heading crosses +-pi
            T = tensor_from_poses(
                [-0.6, -1.8, 0.0], [-0.5 + 0.01 * k, -1.6 + 0.02 * k, 3.1]
            )
            z = (
                None
                if k % 7 == 3
                else (T / T[2])[[3, 4, 0]] + rng.normal(size=3) * 0.02
            )
            R = np.eye(3) * 4e-4
            a, b = ref.step(u, z, R), fused.step(u, z, R)
            two.predict(u)
            c = two.update(z, R)
            assert a.updated == b.updated == c.updated
            for x in (a, c):
                np.testing.assert_allclose(b.x, x.x, rtol=1e-10, atol=1e-12)
                np.testing.assert_allclose(b.P, x.P, rtol=1e-10, atol=1e-15)
            if z is not None:
                np.testing.assert_allclose(b.nis, a.nis, rtol=1e-9, atol=1e-12)


def test_advance_is_step_without_the_belief(rng):
    # advance() is the loop's path: the same state as step(), the NIS returned, the
    # belief built only when asked for; both filters, with and without z or u.
    for cls in (FusedEKF, TensorEKF):
        a = cls(_params(11.3), [-0.55, -1.7, 0.05], np.eye(3) * 0.01)
        b = cls(_params(11.3), [-0.55, -1.7, 0.05], np.eye(3) * 0.01)
        for k in range(12):
            u = None if k == 0 else rng.normal(size=2) * 0.1
            T = tensor_from_poses([-0.6, -1.8, 0.0], [-0.5, -1.6 + 0.02 * k, 0.05])
            z = (
                None
                if k % 5 == 2
                else (T / T[2])[[3, 4, 0]] + rng.normal(size=3) * 0.02
            )
            nis = a.advance(u, z)
            if u is None:
                ref = b.update(z)
            elif z is None:
                ref = b.predict(u)
            else:
                ref = b.step(u, z)
            np.testing.assert_allclose(a.mean, ref.x, rtol=0, atol=1e-14)
            np.testing.assert_allclose(a.covariance, ref.P, rtol=0, atol=1e-16)
            if z is None:
                assert np.isnan(nis)
            else:
                assert nis == pytest.approx(ref.nis, rel=1e-12)
                assert a.belief.updated == ref.updated
