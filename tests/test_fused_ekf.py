"""The fused CasADi EKF is the filterpy-based EKF, to round-off."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tt1d_ctrl.ekf import FilterParams, TensorEKF
from tt1d_ctrl.fused_ekf import FusedEKF
from tt1d_ctrl.geometry import tensor_from_poses
from tt1d_ctrl.scenario import load_scenario
from tt1d_ctrl.simulation import simulate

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
    sc = load_scenario(SIMS / "paper_pb.toml").with_overrides(duration=10.0)
    a = simulate(sc.with_overrides(pb__filter="ekf"))
    b = simulate(sc.with_overrides(pb__filter="ekf_fused"))
    # Round-off differences of the filter feed back through the law; 1e-9 m over
    # 20 steps is far below any physical scale yet above accumulated round-off.
    np.testing.assert_allclose(b.x_hat, a.x_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
