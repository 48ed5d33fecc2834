"""The control loop's estimator (views 1 and 3 fixed) equals the general one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.estimation import estimate_tensor
from tt1d_ctrl.geometry.fixed_views import FixedViewsEstimator
from tt1d_ctrl.runtime.meter import TensorMeter
from tt1d_ctrl.sim.scenario import SensorParams

C1 = np.array([-0.55, -1.35, math.radians(-35.0)])


def triplets(seed: int, n: int = 20, noise: float = 0.003, c2=(-0.3, -0.9, -0.35)):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-4.0, 4.0, (n, 2))
    return [
        bearings(np.asarray(c, float), pts) + noise * rng.standard_normal(n)
        for c in (C1, c2, np.zeros(3))
    ]


@pytest.mark.parametrize("calibrated", [True, False])
@pytest.mark.parametrize("seed", range(5))
def test_fixed_views_equal_general_estimate(calibrated, seed):
    # Same system, contracted in another order: equal to round-off. Measured: T
    # within 5e-16, covariance within 7e-15 of its largest entry.
    th1, th2, th3 = triplets(seed)
    fixed = FixedViewsEstimator(th1, th3, calibrated=calibrated, covariance=True)
    a = fixed.estimate(th2)
    b = estimate_tensor(
        th1, th2, th3, calibrated=calibrated, covariance=True, residuals=False
    )
    np.testing.assert_allclose(a.T, b.T, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=1e-12)
    assert a.null_space_dim == b.null_space_dim == 1
    assert a.covariance is not None and b.covariance is not None
    scale = np.abs(b.covariance).max()
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=0, atol=1e-11 * scale)
    assert a.inliers.all() and a.residuals is None


def test_fixed_views_flag_camera2_at_camera1_like_the_general_estimate():
    th1, _, th3 = triplets(0, noise=0.0)
    fixed = FixedViewsEstimator(th1, th3)
    a = fixed.estimate(th1.copy())  # the current view is camera 1's
    b = estimate_tensor(th1, th1, th3, residuals=False)
    assert a.null_space_dim == b.null_space_dim == 2
    assert a.degeneracy == b.degeneracy == "camera2_at_camera1"


def test_fixed_views_reject_bad_bearings():
    th1, th2, th3 = triplets(0)
    fixed = FixedViewsEstimator(th1, th3)
    with pytest.raises(ValueError, match=r"theta2 must be a finite array of shape"):
        fixed.estimate(th2[:-1])
    bad = th2.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fixed.estimate(bad)
    with pytest.raises(DegenerateGeometryError, match="at least 5"):
        FixedViewsEstimator(th1[:4], th3[:4])


def test_meter_estimate_current_equals_estimate():
    th1, th2, th3 = triplets(1)
    params = SensorParams()
    general = TensorMeter(params, covariance=True)
    fixed = TensorMeter(params, covariance=True)
    with pytest.raises(RuntimeError, match="fix_views"):
        fixed.estimate_current(th2)
    fixed.fix_views(th1, th3)
    a, b = fixed.estimate_current(th2), general.estimate(th1, th2, th3)
    assert a.determined and b.determined and a.n_used == b.n_used == 20
    np.testing.assert_allclose(a.N, b.N, rtol=0, atol=1e-12)
    assert a.cov is not None and b.cov is not None
    np.testing.assert_allclose(a.cov, b.cov, rtol=1e-9, atol=0)
