"""Tests of tt1d_ctrl.filters.ekf: the camera-2 pose EKF/UKF (theory §5, §6, §9)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import THEORY_POINTS, tensor_oracle
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.filters.ekf import FilterParams, TensorEKF, initial_belief_from_tensor
from tt1d_ctrl.functions import evaluate
from tt1d_ctrl.geometry.tensor import tensor_from_poses

C1 = np.array([-0.6, -1.8, 0.0])
TS, ELL = 0.5, 0.1
Q = np.diag([0.005**2, 0.005**2, np.deg2rad(0.5) ** 2])
R = 0.01**2 * np.eye(3)  # theory §7: noise 0.01 on N
P0 = np.diag([0.05**2, 0.05**2, np.deg2rad(3.0) ** 2])
X0 = np.array([1.0, -2.2, 0.35])


def params(**kw) -> FilterParams:
    base = dict(Ts=TS, ell=ELL, c1=C1, Q=Q, R=R)
    return FilterParams(**(base | kw))


# Independent numpy model, typed in from theory §1, §5 and §6 (eq. (11)).
def f_ref(x, u):
    s, c = np.sin(x[2]), np.cos(x[2])
    v, w = u
    return x + TS * np.array([-v * s - w * ELL * c, v * c - w * ELL * s, w])


def F_ref(x, u):
    s, c = np.sin(x[2]), np.cos(x[2])
    v, w = u
    return np.array(
        [
            [1, 0, TS * (w * ELL * s - v * c)],
            [0, 1, -TS * (w * ELL * c + v * s)],
            [0, 0, 1],
        ]
    )


def h_ref(x, c1=C1):
    T = tensor_oracle(c1, x)
    return T[[3, 4, 0]] / T[2]


def H_ref(x, c1=C1):
    """H_n = (H - h_m grad(T121)^T / T121) / T121 with H of the printed eq. (11)."""
    x1, y1, p1 = c1
    s1, k1 = np.sin(p1), np.cos(p1)
    s, c = np.sin(x[2]), np.cos(x[2])
    tx1, ty1 = -x1 * k1 - y1 * s1, x1 * s1 - y1 * k1
    tx2, ty2 = -x[0] * c - x[1] * s, x[0] * s - x[1] * c
    H = np.array(
        [
            [k1 * c, k1 * s, ty1 * c - ty2 * k1],
            [-k1 * s, k1 * c, -tx1 * c + tx2 * k1],
            [-s1 * s, s1 * c, ty1 * c + tx2 * s1],
        ]
    )
    T = tensor_oracle(c1, x)
    hm, T121 = T[[3, 4, 0]], T[2]
    grad = np.array([-s1 * c, -s1 * s, -T[0]])
    return (H - np.outer(hm, grad) / T121) / T121


def nominal_controls(x0, n):
    """Pure pursuit of the target at 0.1 m/s on the noise-free model."""
    x, us = np.array(x0, dtype=float), []
    for _ in range(n):
        w = 0.5 * float(wrap_angle(np.arctan2(x[0], -x[1]) - x[2]))
        us.append((0.1, w))
        x = f_ref(x, us[-1])
    return np.array(us)


def simulate(rng, us, x0=X0):
    """True states (after each step) and measurements z = h(x) + v, w ~ Q, v ~ R."""
    xs, zs, x = [], [], np.array(x0)
    for u in us:
        x = f_ref(x, u) + rng.multivariate_normal(np.zeros(3), Q)
        xs.append(x)
        zs.append(h_ref(x) + rng.multivariate_normal(np.zeros(3), R))
    return np.array(xs), np.array(zs)


def test_reduction_to_linear_kf():
    # Linearised at the prior, one EKF step is a linear KF on the affine model
    # x+ = F x + b, z = H x + d, which filterpy's (linear) KalmanFilter runs.
    u, z = np.array([0.12, -0.2]), np.array([0.2, -0.1, 0.3])
    ekf = TensorEKF(params(), X0, P0)
    prior, post = ekf.predict(u), ekf.update(z)
    xm, F, _ = evaluate("discrete_model", X0, u, TS, ELL)
    h, H = evaluate("measurement", xm, C1)
    kf = KalmanFilter(dim_x=3, dim_z=3, dim_u=3)
    kf.x, kf.P, kf.F, kf.B, kf.Q = X0.reshape(3, 1), P0.copy(), F, np.eye(3), Q
    kf.H, kf.R = H, R
    kf.predict(u=(xm - F @ X0).reshape(3, 1))
    kf.update((z - (h - H @ xm)).reshape(3, 1))
    # Closed form by hand: x+ = x- + K (z - h), Joseph-form P+.
    Pm = F @ P0 @ F.T + Q
    S = H @ Pm @ H.T + R
    K = Pm @ H.T @ np.linalg.inv(S)
    IKH = np.eye(3) - K @ H
    # Same floating-point operations in a different order: round-off only, 1e-12.
    tol = dict(rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(prior.x, xm, **tol)
    np.testing.assert_allclose(prior.P, Pm, **tol)
    np.testing.assert_allclose(post.x, kf.x.ravel(), **tol)
    np.testing.assert_allclose(post.P, kf.P, **tol)
    np.testing.assert_allclose(post.x, xm + K @ (z - h), **tol)
    np.testing.assert_allclose(post.P, IKH @ Pm @ IKH.T + K @ R @ K.T, **tol)
    np.testing.assert_allclose(post.S, S, **tol)
    y = z - h
    nis = y @ np.linalg.solve(S, y)
    ll = -0.5 * (nis + np.log(np.linalg.det(2 * np.pi * S)))
    np.testing.assert_allclose([post.nis, post.log_likelihood], [nis, ll], **tol)


def test_oracle_against_numpy_ekf(rng):
    us = np.column_stack((rng.uniform(0, 0.2, 50), rng.uniform(-0.3, 0.3, 50)))
    _, zs = simulate(rng, us)
    ekf = TensorEKF(params(), X0, P0)
    x, P = X0.copy(), P0.copy()
    for u, z in zip(us, zs, strict=True):
        F = F_ref(x, u)
        x, P = f_ref(x, u), F @ P @ F.T + Q
        x[2] = wrap_angle(x[2])
        H = H_ref(x)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        x = x + K @ (z - h_ref(x))
        x[2] = wrap_angle(x[2])
        IKH = np.eye(3) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        ekf.predict(u)
        b = ekf.update(z)
        # Two implementations of the same formulas, 50 steps of round-off: 1e-9
        # relative (P entries ~1e-5, so atol 1e-15 is far below them).
        np.testing.assert_allclose(b.x, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b.P, P, rtol=1e-9, atol=1e-15)


def monte_carlo(rng, kind, runs=50, steps=40):
    """Per-step NEES and NIS averaged over runs, shape (steps,) each."""
    us = nominal_controls(X0, steps)
    nees, nis = np.zeros((runs, steps)), np.zeros((runs, steps))
    for r in range(runs):
        xs, zs = simulate(rng, us)
        filt = TensorEKF(params(kind=kind), rng.multivariate_normal(X0, P0), P0)
        for k in range(steps):
            filt.predict(us[k])
            b = filt.update(zs[k])
            e = xs[k] - b.x
            e[2] = wrap_angle(e[2])
            nees[r, k] = e @ np.linalg.solve(b.P, e)
            nis[r, k] = b.nis
    return nees.mean(0), nis.mean(0)


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_consistency_nees_nis(rng, kind):
    runs = 50
    nees, nis = monte_carlo(rng, kind, runs=runs)
    # runs * (run-averaged NEES) ~ chi2(3 runs) if consistent; two-sided 99% bounds.
    lo, hi = chi2.ppf([0.005, 0.995], 3 * runs) / runs
    # 40 steps at 99%: 0.4 expected outside by chance; allow 2.
    assert np.sum((nees < lo) | (nees > hi)) <= 2, (lo, hi, nees)
    assert np.sum((nis < lo) | (nis > hi)) <= 2, (lo, hi, nis)
    # Grand means: time-correlated, so only a loose check that they are near 3.
    assert 2.5 < nees.mean() < 3.5 and 2.5 < nis.mean() < 3.5


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_heading_wraps_without_jump(kind):
    x0 = np.array([0.4, -1.2, np.pi - 0.02])
    P = np.diag([1e-4, 1e-4, 0.05**2])  # UKF sigma headings straddle +-pi
    filt = TensorEKF(params(kind=kind), x0, P)
    b = filt.predict([0.05, 0.1])  # crosses +pi: the heading comes back near -pi
    assert -np.pi < b.x[2] <= np.pi and b.x[2] < 0
    # One Euler step of the heading (linear in omega): exact up to round-off, also
    # for the UKF's circular mean of sigma points symmetric about the mean heading.
    expected = wrap_angle(np.pi - 0.02 + TS * 0.1)
    np.testing.assert_allclose(b.x[2], expected, rtol=1e-12, atol=1e-12)
    # The truth lies on the other side of the cut: the correction of -0.04 rad must
    # cross back to near +pi, not jump by 2 pi or pull the heading towards 0.
    truth = np.array([*b.x[:2], np.pi - 0.01])
    post = filt.update(h_ref(truth))
    assert -np.pi < post.x[2] <= np.pi and post.x[2] > 0
    assert abs(float(wrap_angle(post.x[2] - truth[2]))) < 0.005
    assert np.linalg.norm(post.innovation) < 0.2


def test_ukf_tends_to_ekf_for_small_covariance():
    small = dict(x0=X0, P0=P0 * 1e-8)
    u, z = [0.1, 0.2], h_ref(f_ref(X0, [0.1, 0.2]) + np.array([1e-5, -1e-5, 1e-5]))
    b = []
    for kind in ("ekf", "ukf"):
        filt = TensorEKF(params(kind=kind, Q=Q * 1e-8), **small)
        filt.predict(u)
        b.append(filt.update(z))
    # Second-order terms scale with the covariance (1e-8 * P0): 1e-6 relative.
    np.testing.assert_allclose(b[1].x, b[0].x, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(b[1].P, b[0].P, rtol=1e-4, atol=1e-16)


def test_gating_and_missing_measurement():
    filt = TensorEKF(params(gate_nis=chi2.ppf(0.999, 3)), X0, P0)
    prior = filt.predict([0.1, 0.0])
    b = filt.update(h_ref(prior.x) + 1.0)  # 100 sigma outlier
    assert not b.updated and b.nis > 1e3
    np.testing.assert_array_equal(b.x, prior.x)
    np.testing.assert_array_equal(b.P, prior.P)
    nb = filt.update(None)
    assert not nb.updated and nb.innovation is None and nb is filt.belief
    np.testing.assert_array_equal(nb.x, prior.x)
    assert filt.update(h_ref(prior.x)).updated


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        (dict(Ts=0.0), "Ts"),
        (dict(Ts=np.nan), "Ts"),
        (dict(ell=np.inf), "ell"),
        (dict(c1=[0.0, 1.0]), "c1"),
        (dict(c1=[0.0, np.nan, 0.0]), "c1"),
        (dict(Q=np.ones((2, 2))), "Q"),
        (dict(Q=np.triu(np.ones((3, 3)))), "Q"),
        (dict(Q=-np.eye(3)), "Q"),
        (dict(R=np.diag([1.0, 1.0, 0.0])), "R"),
        (dict(R=np.full((3, 3), np.nan)), "R"),
        (dict(kind="pf"), "kind"),
        (dict(gate_nis=-1.0), "gate_nis"),
    ],
)
def test_params_validation(kw, field):
    with pytest.raises(ValueError, match=f"FilterParams.{field} "):
        params(**kw)


def test_filter_input_validation():
    with pytest.raises(ValueError, match="x0"):
        TensorEKF(params(), [0.0, 1.0], P0)
    with pytest.raises(ValueError, match="P0"):
        TensorEKF(params(), X0, np.zeros((3, 3)))
    filt = TensorEKF(params(), X0, P0)
    with pytest.raises(ValueError, match="u "):
        filt.predict([0.1, np.nan])
    with pytest.raises(ValueError, match="z "):
        filt.update([0.1, 0.2])


def test_initial_belief_from_tensor():
    c1, c2 = np.array([-0.6, -1.8, 0.1]), np.array([0.7, -1.4, 0.3])
    T = tensor_from_poses(c1, c2)
    N = T / T[2]
    b = initial_belief_from_tensor(N, c1, R, phi2_hint=0.0)
    # Closed-form recovery of exact data with an exact prior: round-off, 1e-9.
    np.testing.assert_allclose(b.x, c2, rtol=1e-9, atol=1e-9)
    H = H_ref(c2, c1)
    np.testing.assert_allclose(
        b.P, np.linalg.inv(H.T @ np.linalg.solve(R, H)), rtol=1e-9
    )
    # The same N fits phi2 + pi: the hint picks the half-plane.
    flipped = initial_belief_from_tensor(-N, c1, R, phi2_hint=np.pi)
    np.testing.assert_allclose(
        flipped.x, [*c2[:2], c2[2] - np.pi], rtol=1e-9, atol=1e-9
    )
    # Bearings settle it by cheirality instead (scale from |C1| of the prior).
    theta = tuple(bearings(c, THEORY_POINTS) for c in (c1, c2, np.zeros(3)))
    b = initial_belief_from_tensor(3.0 * T, c1, R, theta=theta)
    np.testing.assert_allclose(b.x, c2, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="modulo pi"):
        initial_belief_from_tensor(N, c1, R)
    T11 = tensor_from_poses(c1, c1)
    with pytest.raises(DegenerateGeometryError, match="camera 2 at camera 1"):
        initial_belief_from_tensor(T11 / T11[2], c1, R, phi2_hint=0.0)


def test_metric_measurement():
    filt = TensorEKF(params(metric=True), X0, P0)
    prior = filt.predict([0.1, 0.1])
    z = tensor_oracle(C1, X0)[[3, 4, 0]]
    b = filt.update(z)
    # Generated metric h vs eq. (4) typed by hand: round-off only.
    expected = z - tensor_oracle(C1, prior.x)[[3, 4, 0]]
    np.testing.assert_allclose(b.innovation, expected, rtol=1e-12, atol=1e-14)
