"""Tests of tt1d_ctrl.geometry.estimation: theory §8 and the §10 test vectors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import THEORY_POINTS, tensor_oracle
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tt1d_ctrl.conventions import CALIBRATION_CONSTRAINTS, bearings, trifocal_rows
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.estimation import (
    TensorEstimate,
    estimate_tensor,
    estimate_tensor_from_points,
    normalize_tensor,
    transfer_errors,
)

ORIGIN = (0.0, 0.0, 0.0)
DEG = np.pi / 180.0

# theory §10, angles in rad. Bearings of THEORY_POINTS in cameras 1, 2 and 3.
THETA3 = [0.588003, -0.358771, 2.158799, -1.815775, 0.099669]
VECTORS = {
    "A": dict(
        c1=(-0.55, -1.35, -35 * DEG),
        c2=(-0.30, -0.90, -20 * DEG),
        theta1=[-0.080649, -0.786604, 1.141024, -2.080558, -0.446994],
        theta2=[0.183778, -0.589237, 1.543481, -1.946883, -0.214295],
        T=[
            0.057819,
            -0.558780,
            1.350468,
            -0.464896,
            -0.887570,
            0.239672,
            0.283043,
            -0.095883,
        ],
        N=[
            0.042814,
            -0.413768,
            1,
            -0.344248,
            -0.657232,
            0.177473,
            0.209589,
            -0.071000,
        ],
    ),
    "B": dict(
        c1=(0.5, -2.0, 0.0),
        c2=(0.0, 0.0, 0.0),
        theta1=[0.291457, -0.321751, 1.570796, -1.352127, 0.0],
        theta2=THETA3,
        T=[0, -2, 2, 0, 0, -0.5, 0.5, 0],
        N=[0, -1, 1, 0, 0, -0.25, 0.25, 0],
    ),
    "C": dict(
        c1=(1.0, -3.0, 0.3),
        c2=(-0.8, -1.6, -0.5),
        theta1=[0.465149, -0.043024, 1.407149, -0.890290, 0.237581],
        theta2=[0.046789, -0.624355, 1.175673, -1.885448, -0.305520],
        T=[
            -2.044011,
            -1.066675,
            2.755290,
            -1.453607,
            -1.740802,
            -0.588650,
            -0.001755,
            -0.052186,
        ],
        N=None,
    ),
}


def scene(rng, n, sigma=0.0, box=3.0, heading=np.pi, points=6.0, good=False):
    """Random cameras 1, 2 (positions in a box, headings uniform) and n points.

    ``good`` rejects configurations near a degeneracy (theory §8) or with a small
    normaliser, for tests of statistics that are not about those cases.
    """
    while True:
        c1 = np.r_[rng.uniform(-box, box, 2), rng.uniform(-heading, heading)]
        c2 = np.r_[rng.uniform(-box, box, 2), rng.uniform(-heading, heading)]
        T = tensor_oracle(c1, c2)
        ok = abs(T[2]) > 0.05 * np.linalg.norm(T)
        if good:
            dists = [np.hypot(*c1[:2]), np.hypot(*c2[:2]), np.hypot(*(c1 - c2)[:2])]
            ok = ok and min(dists) > 1.0 and abs(T[2]) > 0.2 * np.linalg.norm(T)
        if ok:
            break
    P = rng.uniform(-points, points, (n, 2))
    th = [bearings(c, P) + sigma * rng.standard_normal(n) for c in (c1, c2, ORIGIN)]
    return c1, c2, th


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_spec_vectors_bearings_and_tensor(name):
    v = VECTORS[name]
    th = [bearings(c, THEORY_POINTS) for c in (v["c1"], v["c2"], ORIGIN)]
    # The listed values have 6 decimals: rounding error <= 5e-7.
    for got, listed in zip(th, (v["theta1"], v["theta2"], THETA3), strict=True):
        np.testing.assert_allclose(got, listed, rtol=0, atol=1e-6)
    # The listed T: same 6-decimal rounding.
    np.testing.assert_allclose(
        tensor_oracle(v["c1"], v["c2"]), v["T"], rtol=0, atol=1e-6
    )


@pytest.mark.parametrize("name", ["A", "C"])
def test_spec_vectors_estimate_recovers_N(name):
    v = VECTORS[name]
    th = [bearings(c, THEORY_POINTS) for c in (v["c1"], v["c2"], ORIGIN)]
    est = estimate_tensor(*th)
    T = tensor_oracle(v["c1"], v["c2"])
    assert est.null_space_dim == 1 and est.degeneracy is None
    # Noise-free 5-point minimal solve: observed error 2e-13 (theory §8: <= 3e-11).
    np.testing.assert_allclose(est.normalized, T / T[2], rtol=1e-10, atol=1e-10)
    if v["N"] is not None:  # listed to 6 decimals
        np.testing.assert_allclose(est.normalized, v["N"], rtol=0, atol=1e-6)


def test_spec_vector_B_target_is_degenerate_but_ib_quantities_survive():
    v = VECTORS["B"]
    th = [bearings(c, THEORY_POINTS) for c in (v["c1"], v["c2"], ORIGIN)]
    est = estimate_tensor(*th)
    assert est.null_space_dim == 2 and est.degeneracy == "camera2_at_target"
    N = est.normalized
    # xi1 = N112 + 1, xi2 = N212 + N221 and N122 = tan(phi2) = 0 are exact (theory §8);
    # exact algebra on an SVD null vector: 1e-12.
    np.testing.assert_allclose([N[1] + 1, N[5] + N[6], N[3]], 0, rtol=0, atol=1e-12)
    with pytest.raises(DegenerateGeometryError, match="dimension 2"):
        estimate_tensor(*th, strict=True)


@pytest.mark.parametrize(("calibrated", "n"), [(True, 5), (False, 7)])
def test_exact_recovery_noise_free(rng, calibrated, n):
    for _ in range(200):
        c1, c2, th = scene(rng, n)
        est = estimate_tensor(*th, calibrated=calibrated)
        T = tensor_oracle(c1, c2)
        assert est.null_space_dim == 1 and est.degeneracy is None
        # Minimal noise-free solves: observed <= 3e-12 (theory §8: 3e-11); 1e-9 leaves
        # room for the worst-conditioned random draws (|T121|/|T| >= 0.05).
        np.testing.assert_allclose(est.normalized, T / T[2], rtol=1e-9, atol=1e-9)
        # Residuals of exact data are round-off.
        np.testing.assert_allclose(est.residuals, 0, rtol=0, atol=1e-9)
        assert est.T[2] >= 0 and abs(np.linalg.norm(est.T) - 1) < 1e-12


def test_calibration_constraints_hold_exactly(rng):
    for _ in range(50):
        _, _, th = scene(rng, 20, sigma=1.0 * DEG)
        cal = estimate_tensor(*th)
        # T = Nk z with Nk orthonormal and K Nk = 0 to round-off: exact algebra.
        np.testing.assert_allclose(
            CALIBRATION_CONSTRAINTS @ cal.T, 0, rtol=0, atol=1e-14
        )
        assert cal.singular_values.shape == (6,)
    uncal = estimate_tensor(*th, calibrated=False)
    assert np.abs(CALIBRATION_CONSTRAINTS @ uncal.T).max() > 1e-8  # noise breaks K
    assert uncal.singular_values.shape == (8,)


def _polar(rmin, rmax):
    return st.tuples(st.floats(rmin, rmax), st.floats(-np.pi, np.pi)).map(
        lambda ra: (ra[0] * np.cos(ra[1]), ra[0] * np.sin(ra[1]))
    )


# Cameras 0.5-4 m from the target, points 0.5-6 m from it: never at camera 3.
pose = st.tuples(_polar(0.5, 4.0), st.floats(-np.pi, np.pi)).map(
    lambda pp: (*pp[0], pp[1])
)
point = _polar(0.5, 6.0)


def _far(c, P, d=0.05):
    return bool(np.min(np.hypot(*(P - np.asarray(c[:2])).T)) > d)


@settings(max_examples=100, deadline=None, database=None, derandomize=True)
@given(c1=pose, c2=pose, pts=st.lists(point, min_size=1, max_size=30))
def test_trifocal_constraint_residual_vanishes(c1, c2, pts):
    P = np.array(pts)
    assume(_far(c1, P) and _far(c2, P))
    T = tensor_oracle(c1, c2)
    p = [
        np.c_[np.sin(t), np.cos(t)] for t in (bearings(c, P) for c in (c1, c2, ORIGIN))
    ]
    rows = trifocal_rows(*p)
    # Unit points: the residual is round-off on |T| (theory §1: 2.8e-16 on unit T);
    # the desired value is 0, so rtol plays no part.
    np.testing.assert_allclose(
        rows @ T, 0, rtol=0, atol=1e-13 * (1 + np.linalg.norm(T))
    )


@settings(max_examples=60, deadline=None, database=None, derandomize=True)
@given(
    c1=pose,
    c2=pose,
    pts=st.lists(point, min_size=8, max_size=12),
    noise=st.lists(st.floats(-0.01, 0.01), min_size=36, max_size=36),
    flips=st.lists(st.booleans(), min_size=36, max_size=36),
    scale=st.floats(1e-3, 1e3),
    negate=st.booleans(),
)
def test_normalized_estimate_invariances(c1, c2, pts, noise, flips, scale, negate):
    P = np.array(pts)
    n = len(P)
    assume(_far(c1, P, 0.1) and _far(c2, P, 0.1))
    T = tensor_oracle(c1, c2)
    assume(abs(T[2]) > 0.1 * np.linalg.norm(T))
    e = np.reshape(noise[: 3 * n], (3, n))
    th = [bearings(c, P) + e[i] for i, c in enumerate((c1, c2, ORIGIN))]
    est = estimate_tensor(*th)
    assume(est.singular_values[-2] > 1e-3 * est.singular_values[0])  # not degenerate
    N = est.normalized
    f = np.reshape(flips[: 3 * n], (3, n))
    flipped = estimate_tensor(*[t + np.pi * fi for t, fi in zip(th, f, strict=True)])
    # The same least-squares problem up to row signs; conditioning bounded by the
    # assumptions: 1e-9.
    np.testing.assert_allclose(flipped.normalized, N, rtol=1e-9, atol=1e-9)
    c = -scale if negate else scale
    # One division by c and one by c * T121: round-off only.
    np.testing.assert_allclose(normalize_tensor(c * est.T), N, rtol=1e-12, atol=1e-12)
    # r / |l| is scale-free; the floor under |l| is 1e-12 |T| and never active here.
    np.testing.assert_allclose(
        transfer_errors(c * est.T, *th),
        transfer_errors(est.T, *th),
        rtol=1e-9,
        atol=1e-12,
    )
    # Points of any scale and sign per feature: unit-normalised back to the bearings.
    pts3 = [np.c_[np.sin(t), np.cos(t)] * (c * (1 + np.arange(n)))[:, None] for t in th]
    from_points = estimate_tensor_from_points(*pts3)
    np.testing.assert_allclose(from_points.normalized, N, rtol=1e-9, atol=1e-9)


def test_perspective_points_match_bearings(rng):
    c1, c2, th = scene(rng, 400, heading=0.5)
    front = np.all([np.cos(t) > 0.2 for t in th], axis=0)  # in front of all three
    assert front.sum() >= 8
    th = [t[front] for t in th]
    pers = [np.c_[np.tan(t), np.ones_like(t)] for t in th]  # p = (u_n, 1)
    T = tensor_oracle(c1, c2)
    # Noise-free, >= 5 points: the exact tensor to round-off times conditioning.
    np.testing.assert_allclose(
        estimate_tensor_from_points(*pers).normalized, T / T[2], rtol=1e-9, atol=1e-9
    )


def test_transfer_errors_match_explicit_bearing_prediction(rng):
    c1, c2, th = scene(rng, 50, 1.0 * DEG)
    T = tensor_oracle(c1, c2).reshape(2, 2, 2)
    p = [np.c_[np.sin(t), np.cos(t)] for t in th]
    lines = [
        np.einsum("ijk,nj,nk->ni", T, p[1], p[2]),
        np.einsum("ijk,ni,nk->nj", T, p[0], p[2]),
        np.einsum("ijk,ni,nj->nk", T, p[0], p[1]),
    ]
    worst = np.zeros(50)
    for t, ln in zip(th, lines, strict=True):
        predicted = np.arctan2(-ln[:, 1], ln[:, 0])  # the point is orthogonal to l
        diff = np.abs(np.angle(np.exp(2j * (t - predicted)))) / 2  # modulo pi
        worst = np.maximum(worst, diff)
    # Two formulas for the same angle: round-off amplified by asin near pi/2.
    np.testing.assert_allclose(
        transfer_errors(T.ravel(), *th), worst, rtol=1e-9, atol=1e-9
    )


def test_sampson_error_is_half_normal_under_bearing_noise(rng):
    sigma = 0.5 * DEG
    errs = []
    for _ in range(100):
        c1, c2, th = scene(rng, 20, sigma)
        errs.append(transfer_errors(tensor_oracle(c1, c2), *th, kind="sampson"))
    errs = np.concatenate(errs) / sigma
    # sigma |N(0, 1)| has median 0.674 and 95th percentile 1.960. Over 2000 samples
    # the sampling error of those quantiles is ~3-5%; first-order effects add ~1%.
    np.testing.assert_allclose(np.median(errs), 0.674, rtol=0.08, atol=0)
    np.testing.assert_allclose(np.percentile(errs, 95), 1.960, rtol=0.1, atol=0)


#: theory §8 table: (calibrated, n, sigma in deg) -> median of max|N_est - N_true|.
THEORY_MEDIANS = {
    (True, 8, 0.5): 0.073,
    (True, 20, 0.5): 0.030,
    (True, 50, 1.0): 0.032,
    (False, 8, 0.5): 0.19,
    (False, 20, 0.5): 0.036,
    (False, 50, 1.0): 0.037,
}


def test_noise_statistics_match_spec_table(rng):
    medians = {}
    for (calibrated, n, sigma), spec in THEORY_MEDIANS.items():
        errs = []
        for _ in range(300):
            c1, c2, th = scene(rng, n, sigma * DEG, heading=0.6, points=5.0)
            T = tensor_oracle(c1, c2)
            est = estimate_tensor(*th, calibrated=calibrated)
            errs.append(np.abs(est.normalized - T / T[2]).max())
        medians[calibrated, n, sigma] = med = float(np.median(errs))
        # theory §10 does not state its random configurations; with ours (cameras in a
        # 6 m box, headings within ±0.6 rad, points in a 10 m box) the medians come out
        # at 1.1-1.4 times the table. A factor 2 either way is the bound.
        assert spec / 2 < med < 2 * spec, (calibrated, n, sigma, med, spec)
    # The calibrated method is the better one at every row (theory §8).
    for _, n, sigma in THEORY_MEDIANS:
        assert medians[True, n, sigma] < medians[False, n, sigma]


@pytest.mark.parametrize("calibrated", [True, False])
def test_ransac_with_30_percent_outliers(rng, calibrated):
    precision, recall, err_ransac, err_clean = [], [], [], []
    for _ in range(40):
        c1, c2, th = scene(rng, 40, 0.5 * DEG, good=True)
        out = np.zeros(40, dtype=bool)
        out[rng.choice(40, 12, replace=False)] = True
        for i in np.flatnonzero(out):  # a wrong match in one random view
            th[rng.integers(3)][i] = rng.uniform(-np.pi, np.pi)
        est = estimate_tensor(*th, calibrated=calibrated, ransac=True, rng=rng)
        clean = estimate_tensor(*[t[~out] for t in th], calibrated=calibrated)
        N = tensor_oracle(c1, c2)
        N = N / N[2]
        tp = np.sum(est.inliers & ~out)
        precision.append(tp / est.inliers.sum())
        recall.append(tp / np.sum(~out))
        err_ransac.append(np.abs(est.normalized - N).max())
        err_clean.append(np.abs(clean.normalized - N).max())
        assert est.iterations >= 1 and est.inliers.sum() >= (5 if calibrated else 7)
    # About 8% of random wrong matches satisfy the single scalar constraint within
    # 3 sigma by chance (one constraint per triplet), and 0.3% of inliers exceed it.
    assert np.mean(precision) > 0.93 and np.mean(recall) > 0.95
    # "Within noise": no worse than the least-squares fit on the true inliers by
    # more than 1.5 in the median (observed 1.1-1.3).
    assert np.median(err_ransac) < 1.5 * np.median(err_clean)


def test_ransac_is_reproducible_and_exact_without_outliers(rng):
    c1, c2, th = scene(rng, 20)
    a = estimate_tensor(*th, ransac=True, rng=7)
    b = estimate_tensor(*th, ransac=True, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a.T, b.T)  # same seed, same samples
    assert a.inliers.all() and a.iterations <= 32  # one batch suffices for w = 1
    T = tensor_oracle(c1, c2)
    # Noise-free: exact recovery as in the minimal tests.
    np.testing.assert_allclose(a.normalized, T / T[2], rtol=1e-9, atol=1e-9)


def test_bad_inputs_raise_value_errors(rng):
    _, _, th = scene(rng, 8)
    with pytest.raises(ValueError, match="at least 5"):
        estimate_tensor(*[t[:4] for t in th])
    with pytest.raises(DegenerateGeometryError, match="at least 7"):
        estimate_tensor(*[t[:6] for t in th], calibrated=False)
    bad = th[1].copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="theta2 contain non-finite"):
        estimate_tensor(th[0], bad, th[2])
    with pytest.raises(ValueError, match="lengths 8, 7, 8"):
        estimate_tensor(th[0], th[1][:-1], th[2])
    with pytest.raises(ValueError, match="theta1 must be a 1-D"):
        estimate_tensor(th[0][:, None], th[1], th[2])
    with pytest.raises(ValueError, match="error must be"):
        estimate_tensor(*th, error="algebraic")
    with pytest.raises(ValueError, match="threshold > 0"):
        estimate_tensor(*th, ransac=True, threshold=-1.0)
    with pytest.raises(ValueError, match="nonzero"):
        estimate_tensor_from_points(np.zeros((8, 2)), np.ones((8, 2)), np.ones((8, 2)))
    with pytest.raises(ValueError, match="shape \\(8,\\)"):
        transfer_errors(np.ones(7), *th)


@pytest.mark.parametrize("calibrated", [True, False])
def test_camera2_at_camera1_is_detected(rng, calibrated):
    _, _, th = scene(rng, 20)
    th[1] = th[0]  # C2 = C1
    est = estimate_tensor(*th, calibrated=calibrated)
    assert est.null_space_dim == 2 and est.degeneracy == "camera2_at_camera1"
    # xi1 = 1 is still determined (theory §8), exact algebra.
    np.testing.assert_allclose(est.normalized[1] + 1, 1, rtol=0, atol=1e-12)
    with pytest.raises(DegenerateGeometryError, match="camera2_at_camera1"):
        estimate_tensor(*th, calibrated=calibrated, strict=True)


@pytest.mark.parametrize("calibrated", [True, False])
def test_camera2_at_target_position_is_detected(rng, calibrated):
    c1, _, th = scene(rng, 20)
    P = rng.uniform(-6, 6, (20, 2))
    phi2 = 0.4
    th = [bearings(c, P) for c in (c1, (0.0, 0.0, phi2), ORIGIN)]
    est = estimate_tensor(*th, calibrated=calibrated)
    assert est.null_space_dim == 2 and est.degeneracy == "camera2_at_target"
    N = est.normalized
    # Every null-space member has xi1 = xi2 = 0 and N122 = tan(phi2): exact algebra.
    np.testing.assert_allclose(
        [N[1] + N[2], N[5] + N[6], N[3]], [0, 0, np.tan(phi2)], rtol=1e-12, atol=1e-12
    )


@pytest.mark.parametrize("calibrated", [True, False])
def test_camera1_at_target_position_is_detected(rng, calibrated):
    # Camera 1 at the target (any heading): every null-space member has h = 0, the
    # forms of pose recovery that fix phi2 and C2 (theory §9); it was "unknown".
    from tt1d_ctrl.geometry._linear_fit import _H_FORMS
    from tt1d_ctrl.geometry._pose_algebra import _roots_batch

    P = rng.uniform(-6, 6, (20, 2))
    th = [bearings(c, P) for c in ((0.0, 0.0, 0.3), (-0.4, -1.2, 0.2), ORIGIN)]
    est = estimate_tensor(*th, calibrated=calibrated)
    assert est.null_space_dim == 2 and est.degeneracy == "camera1_at_target"
    T = rng.standard_normal((5, 8))  # the forms are recovery's h
    np.testing.assert_allclose(T @ _H_FORMS.T, _roots_batch(T)[1], atol=1e-15)


def test_near_degenerate_noisy_data_is_not_flagged(rng):
    for c2 in ((0.01, 0.0, 0.4), (1e-6, 0.0, 0.4)):
        c1, _, th = scene(rng, 20)
        P = rng.uniform(-6, 6, (20, 2))
        th = [bearings(c, P) + 1e-3 * rng.standard_normal(20) for c in (c1, c2, ORIGIN)]
        est = estimate_tensor(*th)
        assert est.null_space_dim == 1 and est.degeneracy is None


def test_normalized_raises_instead_of_nan_when_T121_vanishes(rng):
    # phi1 = 0 and phi2 = pi/2 give T121 = ty1 cos(phi2) + tx2 sin(phi1) = 0
    # (theory §2).
    c1, c2 = (0.7, -2.0, 0.0), (0.5, -1.0, np.pi / 2)
    P = rng.uniform(-6, 6, (20, 2))
    est = estimate_tensor(*[bearings(c, P) for c in (c1, c2, ORIGIN)])
    assert est.null_space_dim == 1 and est.T[2] >= 0
    with pytest.raises(DegenerateGeometryError, match="T121"):
        _ = est.normalized
    assert json.loads(json.dumps(est.to_dict()))["normalized"] is None
    with pytest.raises(DegenerateGeometryError):
        normalize_tensor(np.zeros(8))


def test_to_dict_round_trips_through_json(rng):
    _, _, th = scene(rng, 12, 0.5 * DEG)
    est = estimate_tensor(*th, ransac=True, rng=rng)
    d = json.loads(json.dumps(est.to_dict()))
    assert isinstance(est, TensorEstimate) and d["calibrated"] is True
    assert len(d["T"]) == 8 and len(d["residuals"]) == 12 and d["degeneracy"] is None
    # JSON floats round-trip exactly (repr is shortest round-trip).
    np.testing.assert_allclose(d["normalized"], est.normalized, rtol=1e-15, atol=0)
    assert not est.T.flags.writeable
    tr = estimate_tensor(*th, error="transfer")
    # The residuals are the chosen kind of error, computed the same way.
    np.testing.assert_allclose(
        tr.residuals, transfer_errors(tr.T, *th), rtol=1e-12, atol=1e-15
    )
