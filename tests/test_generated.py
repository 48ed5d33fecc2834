"""Tests of the generated functions (tt1d_ctrl/_generated) against their sources.

* freshness: the committed files are what ``derivations.generate`` prints now;
* every spec of every derivation module, lambdified from sympy, against ``evaluate``;
* the theory §10 test vectors;
* every Jacobian and rate against central finite differences along the exact flow;
* the exact flow against a high-accuracy ODE solver;
* the IO-linearising law, the observability rank conditions, the singular sets;
* hypothesis properties of the tensor, and the buffered :class:`Evaluator`.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from conftest import THEORY_POINTS
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from derivations import dynamics, estimation_model, polar, tensor
from derivations.generate import generate
from tt1d_ctrl.conventions import CALIBRATION_CONSTRAINTS, bearings, rotation
from tt1d_ctrl.functions import NAMES, Evaluator, evaluate
from tt1d_ctrl.geometry.tensor import tensor_from_poses, trifocal_residuals

ROOT = Path(__file__).resolve().parents[1]
DEG = np.pi / 180.0
ORIGIN = np.zeros(3)
#: Output selector xi = L T (before normalisation), theory §2.
L = np.array([[0, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1, 1, 0]], dtype=float)
#: Central-difference step. Truncation error h^2 |f'''| / 6 ~ 2e-11 and round-off
#: eps |f| / h ~ 2e-11 for the O(1..10) functions here: both five decades below the
#: finite-difference tier 1e-6, which therefore cannot mask a wrong term (O(0.01+)).
H_FD = 1e-5


# ----------------------------------------------------------------------------------
# helpers


def translation(c):
    """t = -R(phi)^T (x, y), theory §1 (typed in, independent of the package)."""
    return -rotation(c[2]).T @ np.asarray(c[:2], dtype=float)


def random_pose(rng, box=3.0):
    return np.r_[rng.uniform(-box, box, 2), rng.uniform(-np.pi, np.pi)]


def random_offset(rng):
    """A camera offset ell with 0.05 <= |ell| <= 0.5 m, either sign."""
    return rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.5)


def well_normalised_poses(rng, min_t121=0.3):
    """Cameras 1, 2 with |T121| >= min_t121 m, so that N = T / T121 is O(1..10)."""
    while True:
        c1, c2 = random_pose(rng), random_pose(rng)
        if abs(tensor_from_poses(c1, c2)[2]) >= min_t121:
            return c1, c2


def central_difference(f, args, i, h=H_FD):
    """Jacobian (m, n) of f(*args) with respect to args[i] by central differences."""
    x0 = np.asarray(args[i], dtype=float)
    cols = []
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = h
        hi = f(*args[:i], x0 + e, *args[i + 1 :])
        lo = f(*args[:i], x0 - e, *args[i + 1 :])
        cols.append((np.asarray(hi) - np.asarray(lo)) / (2 * h))
    return np.stack(cols, axis=-1)


def first_output(name):
    """f(*args) = the first output of the generated function ``name``."""
    return lambda *args: evaluate(name, *args)[0]


def flow(x, u, ell, dt):
    (x_next,) = evaluate("exact_flow", x, u, ell, dt)
    return x_next


def rate_along_flow(g, x, u, ell, *g_args, h=H_FD):
    """d/dt g(flow(x, u, ell, t), *g_args) at t = 0 by a central difference in t."""
    return (g(flow(x, u, ell, h), *g_args) - g(flow(x, u, ell, -h), *g_args)) / (2 * h)


def tensor_of_camera2(c2, c1):
    return tensor_from_poses(c1, c2)


def xi_constant_normaliser(c2, c1, T_N):
    return L @ tensor_from_poses(c1, c2) / T_N


def xi_current_normaliser(c2, c1):
    T = tensor_from_poses(c1, c2)
    return L @ T / T[2]


# ----------------------------------------------------------------------------------
# freshness and symbolic-vs-generated


@pytest.fixture(scope="module")
def generated():
    """All generated files as derived now (runs every symbolic check, ~3 s)."""
    return generate(ROOT)


@pytest.fixture(scope="module")
def specs(generated):
    """Every Spec of every derivation module by name (caches warm after generate)."""
    out = {}
    for module in (tensor, dynamics, estimation_model, polar):
        for spec in module.functions():
            assert spec.name not in out, f"duplicate spec {spec.name}"
            out[spec.name] = spec
    return out


def test_generated_files_are_fresh(generated):
    diffs = []
    for path, text in sorted(generated.items()):
        old = path.read_text() if path.exists() else ""
        if old != text:
            rel = path.relative_to(ROOT)
            diffs += difflib.unified_diff(
                old.splitlines(keepends=True),
                text.splitlines(keepends=True),
                fromfile=f"{rel} (committed)",
                tofile=f"{rel} (derived)",
            )
    assert not diffs, (
        "generated files are stale; regenerate with `tt1d derive` and commit:\n"
        + "".join(diffs)
    )
    on_disk = set((ROOT / "tt1d_ctrl" / "_generated").glob("*.py"))
    assert on_disk == {p for p in generated if p.suffix == ".py"}, "orphan files"


def test_every_spec_is_generated(specs):
    assert sorted(specs) == sorted(NAMES)


def _sinc_free(expr):
    """sinc(z) -> sin(z)/z, so that z joins the denominators checked below."""
    return expr.replace(sp.sinc, lambda z: sp.sin(z) / z)


def _args(spec):
    return [list(s) if isinstance(s, sp.MatrixBase) else s for _, s, _ in spec.inputs]


@pytest.mark.parametrize("name", NAMES)
def test_generated_matches_lambdified_sympy(specs, name, rng):
    spec = specs[name]
    entries = [_sinc_free(e) for _, m, _ in spec.outputs for e in m]
    denominators = sorted(
        {
            p.base
            for e in entries
            for p in sp.preorder_traversal(e)
            if isinstance(p, sp.Pow) and p.exp.is_negative
        },
        key=sp.default_sort_key,
    )
    values = sp.lambdify(_args(spec), entries, "numpy")
    dens = sp.lambdify(_args(spec), denominators, "numpy")
    checked = 0
    for _ in range(200):
        args = [
            rng.uniform(-3, 3, s.rows)
            if isinstance(s, sp.MatrixBase)
            else rng.uniform(0.05, 3)
            if s.is_positive
            else rng.uniform(-3, 3)
            for _, s, _ in spec.inputs
        ]
        # Skip rule: every base raised to a negative power (sinc's argument included)
        # must satisfy |value| >= 0.1 at the point. Inputs are O(1), so outputs stay
        # below ~1e4 and the comparison below is well conditioned.
        if denominators and np.min(np.abs(np.array(dens(*args), float))) < 0.1:
            continue
        expected = np.array(values(*args), dtype=float)
        got = np.concatenate([np.ravel(o) for o in evaluate(name, *args)])
        # The same expression evaluated in double precision in a different order
        # (canonical CSE in CasADi vs the raw tree in NumPy): a few ulp times the
        # cancellation in a sum. Observed <= 3e-14 over 2000 points; 1e-12 is exact
        # algebra with margin, far below any wrong term.
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
        checked += 1
        if checked == 20:
            break
    assert checked == 20, f"only {checked} usable points for {name}"


# ----------------------------------------------------------------------------------
# theory §10 test vectors (printed to 6 decimals: rounding <= 5e-7)

VECTORS = {
    "A": dict(
        c1=(-0.55, -1.35, -35 * DEG),
        c2=(-0.30, -0.90, -20 * DEG),
        t1=(-0.323795, 1.421322),
        t2=(-0.025910, 0.948329),
        T=(
            0.057819,
            -0.558780,
            1.350468,
            -0.464896,
            -0.887570,
            0.239672,
            0.283043,
            -0.095883,
        ),
        N=(0.042814, -0.413768, 1, -0.344248, -0.657232, 0.177473, 0.209589, -0.071000),
        xi=(0.586232, 0.387062),
        D=((-0.606569, -0.387062), (-0.424724, 0.586232)),
        det=-0.519985,
        H=(
            (0.769751, -0.280166, 0.558780),
            (0.280166, 0.769751, 0.283043),
            (-0.196175, -0.538986, 1.350468),
        ),
    ),
    "B": dict(
        c1=(0.5, -2.0, 0.0),
        c2=(0.0, 0.0, 0.0),
        T=(0, -2, 2, 0, 0, -0.5, 0.5, 0),
        N=(0, -1, 1, 0, 0, -0.25, 0.25, 0),
        xi=(0, 0),
        D=((-0.5, 0), (0, 0)),
        det=0.0,
        H=((1, 0, 2), (0, 1, 0.5), (0, 0, 2)),
    ),
    "C": dict(
        c1=(1.0, -3.0, 0.3),
        c2=(-0.8, -1.6, -0.5),
        T=(
            -2.044011,
            -1.066675,
            2.755290,
            -1.453607,
            -1.740802,
            -0.588650,
            -0.001755,
            -0.052186,
        ),
        xi=(0.612863, -0.214280),
        D=((-0.346728, 0.214280), (0.107256, 0.612863)),
        det=-0.235480,
    ),
}
ATOL_PRINTED = 5e-7  # half a unit in the 6th printed decimal; rtol plays no part


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_spec_vectors(name):
    v = VECTORS[name]
    c1, c2 = np.array(v["c1"]), np.array(v["c2"])
    tol = dict(rtol=0, atol=ATOL_PRINTED)
    if "t1" in v:
        np.testing.assert_allclose(translation(c1), v["t1"], **tol)
        np.testing.assert_allclose(translation(c2), v["t2"], **tol)
    (T,) = evaluate("tensor_from_poses", c1, c2)
    np.testing.assert_allclose(T, v["T"], **tol)
    T_N = T[2]  # D of theory §10: corrected (6), ell = 0, T_N = metric T121
    N = T / T_N
    if "N" in v:
        np.testing.assert_allclose(N, v["N"], **tol)
    xi, D_A, _, _ = evaluate("ib_terms", N, c1[2], T_N, 0.0)
    np.testing.assert_allclose(xi, v["xi"], **tol)
    np.testing.assert_allclose(D_A, v["D"], **tol)
    D_A_poses, _, det_A, _ = evaluate("decoupling_from_poses", c1, c2, T_N, 0.0)
    np.testing.assert_allclose(D_A_poses, v["D"], **tol)
    ty2 = translation(c2)[1]
    for det in (np.linalg.det(D_A), det_A[0], -ty2 / T_N**2):
        np.testing.assert_allclose(det, v["det"], **tol)
    if "H" in v:
        _, H = evaluate("measurement_metric", c2, c1)
        np.testing.assert_allclose(H, v["H"], **tol)


def test_spec_vector_theta_hand_check():
    # theory §10 quick check: camera 3 sees (2, 3) at atan2(2, 3), (3, -2) at 2.158799.
    th = bearings(ORIGIN, THEORY_POINTS)
    np.testing.assert_allclose(th[[0, 2]], [0.588003, 2.158799], rtol=0, atol=5e-7)


# ----------------------------------------------------------------------------------
# Jacobians and rates vs central finite differences (tier 1e-6, see H_FD)

FD = dict(rtol=1e-6, atol=1e-6)


def test_discrete_model_jacobians(rng):
    for _ in range(20):
        x, u = random_pose(rng), rng.uniform(-1, 1, 2)
        Ts, ell = rng.uniform(0.05, 1.0), random_offset(rng)
        args = (x, u, Ts, ell)
        _, F, G = evaluate("discrete_model", *args)
        step = first_output("discrete_model")
        np.testing.assert_allclose(F, central_difference(step, args, 0), **FD)
        np.testing.assert_allclose(G, central_difference(step, args, 1), **FD)


@pytest.mark.parametrize("name", ["measurement", "measurement_metric"])
def test_measurement_jacobians(rng, name):
    for _ in range(20):
        c1, x = well_normalised_poses(rng)
        _, H = evaluate(name, x, c1)
        fd = central_difference(first_output(name), (x, c1), 0)
        np.testing.assert_allclose(H, fd, **FD)


def test_tensor_rates_are_the_derivative_along_the_flow(rng):
    for _ in range(20):
        c1, c2 = random_pose(rng), random_pose(rng)
        u, ell = rng.uniform(-1, 1, 2), random_offset(rng)
        T = tensor_from_poses(c1, c2)
        fd = rate_along_flow(tensor_of_camera2, c2, u, ell, c1)
        (Tdot,) = evaluate("tensor_rates", T, u, c1[2], ell, 1.0)
        np.testing.assert_allclose(Tdot, fd, **FD)
        # Elements in units of a constant normaliser s: rates of T / s.
        s = rng.uniform(0.5, 2.0)
        (Tdot_s,) = evaluate("tensor_rates", T / s, u, c1[2], ell, s)
        # Same rates divided by s: one division of round-off, exact algebra.
        np.testing.assert_allclose(Tdot_s, Tdot / s, rtol=1e-12, atol=1e-12)


def test_D_A_is_the_rate_of_xi_for_a_constant_normaliser(rng):
    for _ in range(20):
        c1, c2 = random_pose(rng), random_pose(rng)
        u, ell, T_N = rng.uniform(-1, 1, 2), random_offset(rng), rng.uniform(0.5, 2)
        fd = rate_along_flow(xi_constant_normaliser, c2, u, ell, c1, T_N)
        N = tensor_from_poses(c1, c2) / T_N
        _, D_A, _, _ = evaluate("ib_terms", N, c1[2], T_N, ell)
        D_A_poses, _, det_A, _ = evaluate("decoupling_from_poses", c1, c2, T_N, ell)
        np.testing.assert_allclose(D_A @ u, fd, **FD)
        np.testing.assert_allclose(D_A_poses @ u, fd, **FD)
        # det D_A = -(ell + ty2) / T_N^2 (theory §4): exact algebra.
        ty2 = translation(c2)[1]
        for det in (np.linalg.det(D_A), det_A[0]):
            np.testing.assert_allclose(
                det, -(ell + ty2) / T_N**2, rtol=1e-12, atol=1e-12
            )


def test_D_B_is_the_rate_of_xi_for_the_current_T121(rng):
    for _ in range(20):
        c1, c2 = well_normalised_poses(rng)
        u, ell = rng.uniform(-1, 1, 2), random_offset(rng)
        fd = rate_along_flow(xi_current_normaliser, c2, u, ell, c1)
        T = tensor_from_poses(c1, c2)
        # D_B's T_N input is the true current metric T121.
        _, _, D_B, _ = evaluate("ib_terms", T / T[2], c1[2], T[2], ell)
        _, D_B_poses, _, det_B = evaluate("decoupling_from_poses", c1, c2, 1.0, ell)
        np.testing.assert_allclose(D_B @ u, fd, **FD)
        np.testing.assert_allclose(D_B_poses @ u, fd, **FD)
        # det D_B = ty1 (y2 - ell cos phi2) / T121^3 (theory §4); |T121| >= 0.3 keeps
        # the values O(100) at most: exact algebra.
        want = translation(c1)[1] * (c2[1] - ell * np.cos(c2[2])) / T[2] ** 3
        for det in (np.linalg.det(D_B), det_B[0]):
            np.testing.assert_allclose(det, want, rtol=1e-12, atol=1e-12)


def test_camera_kinematics_is_the_rate_of_the_flow(rng):
    for _ in range(20):
        x, u, ell = random_pose(rng), rng.uniform(-1, 1, 2), random_offset(rng)
        (xdot,) = evaluate("camera_kinematics", x, u, ell)
        fd = (flow(x, u, ell, H_FD) - flow(x, u, ell, -H_FD)) / (2 * H_FD)
        np.testing.assert_allclose(xdot, fd, **FD)
        # The same later on: the flow solves eq. (1) at any time.
        t0 = rng.uniform(0.1, 3.0)
        fd = (flow(x, u, ell, t0 + H_FD) - flow(x, u, ell, t0 - H_FD)) / (2 * H_FD)
        (xdot_t0,) = evaluate("camera_kinematics", flow(x, u, ell, t0), u, ell)
        np.testing.assert_allclose(xdot_t0, fd, **FD)


# ----------------------------------------------------------------------------------
# exact flow vs an independent integrator


@pytest.mark.parametrize(
    ("omega", "dt"),
    [
        (0.7, 2.0),
        (-1.3, 3.0),
        (0.0, 2.5),  # straight line: sinc(0) = 1 exactly
        (1e-6, 1.0),  # |omega dt| ~ 1e-6: the series branch of sinc
        (-2e-4 * (1 - 1e-6), 1.0),  # just inside the series switch |omega dt/2| = 1e-4
        (2e-4 * (1 + 1e-6), 1.0),  # just outside it
    ],
)
def test_exact_flow_matches_ode_solution(rng, omega, dt):
    x, ell = random_pose(rng), random_offset(rng)
    u = np.array([rng.uniform(-1, 1), omega])
    sol = solve_ivp(
        lambda t, s: evaluate("camera_kinematics", s, u, ell)[0],
        (0.0, dt),
        x,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
    )
    assert sol.success
    # Integrated-trajectory tier: DOP853 at rtol 1e-11 is accurate to ~1e-10 here.
    np.testing.assert_allclose(flow(x, u, ell, dt), sol.y[:, -1], rtol=1e-8, atol=1e-8)


# ----------------------------------------------------------------------------------
# IO linearisation (theory §7)


def test_io_linearization(rng):
    for _ in range(20):
        phi, ell = rng.uniform(-np.pi, np.pi), random_offset(rng)
        M, M_inv = evaluate("io_linearization", phi, ell)
        # |ell| >= 0.05 keeps M^-1 below 20: exact algebra.
        exact = dict(rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(M_inv @ M, np.eye(2), **exact)
        np.testing.assert_allclose(np.linalg.det(M), ell, **exact)
        # M is the position block of G / Ts (eq. (12)).
        Ts = rng.uniform(0.05, 1.0)
        x = np.r_[rng.uniform(-3, 3, 2), phi]
        _, _, G = evaluate("discrete_model", x, [0.0, 0.0], Ts, ell)
        np.testing.assert_allclose(G[:2] / Ts, M, **exact)
        # One step of eq. (2) under law (13), u = M^-1 nu with
        # nu = -k xi + xd_dot: xi+ = xi + Ts (nu - xd_dot) = (1 - k Ts) xi.
        p_d, xd_dot, k = rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 2), rng.uniform(0, 2)
        xi = x[:2] - p_d
        nu = -k * xi + xd_dot
        x_next, _, _ = evaluate("discrete_model", x, M_inv @ nu, Ts, ell)
        xi_next = x_next[:2] - (p_d + Ts * xd_dot)
        np.testing.assert_allclose(xi_next, xi + Ts * (nu - xd_dot), **exact)
        np.testing.assert_allclose(xi_next, (1 - k * Ts) * xi, **exact)


# ----------------------------------------------------------------------------------
# observability (theory §6)

#: Numerical rank: singular values above 1e-10 times the largest. Rank-deficient
#: cases give ~1e-16 (round-off); full-rank random states gave >= 7e-4 (500 states,
#: |T121| >= 0.3): the threshold sits six decades from each.
RANK_RTOL = 1e-10


def rank(matrix):
    s = np.linalg.svd(matrix, compute_uv=False)
    return int(np.sum(s > RANK_RTOL * s[0]))


def observability(x, u, c1, Ts=0.5, ell=0.1):
    O_norm, O_metric = evaluate("observability", x, u, c1, Ts, ell)
    return rank(O_norm), rank(O_metric)


def test_observability_full_rank_at_random_states(rng):
    for _ in range(20):
        c1, x = well_normalised_poses(rng)
        u = rng.uniform(-1, 1, 2)
        assert observability(x, u, c1) == (3, 3)
        assert observability(x, [0.0, 0.0], c1) == (3, 3)


def test_observability_matrix_is_H_HF_HF2(rng):
    c1, x = well_normalised_poses(rng)
    u, Ts, ell = rng.uniform(-1, 1, 2), 0.5, 0.1
    O_norm, O_metric = evaluate("observability", x, u, c1, Ts, ell)
    _, F, _ = evaluate("discrete_model", x, u, Ts, ell)
    for name, got in (("measurement", O_norm), ("measurement_metric", O_metric)):
        _, H = evaluate(name, x, c1)
        want = np.vstack((H, H @ F, H @ F @ F))
        # Products of O(10) matrices: exact algebra.
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_observability_rank_drops_when_stationary():
    x = np.array([0.8, -1.5, 0.3])
    still, moving = [0.0, 0.0], [0.2, 0.3]
    # ty1 = x1 sin phi1 - y1 cos phi1 = 0 (T121 = tx2 sin phi1 stays nonzero).
    phi1, x1 = 0.7, 1.2
    c1 = np.array([x1, x1 * np.tan(phi1), phi1])
    assert abs(translation(c1)[1]) < 1e-15
    assert observability(x, still, c1)[0] == 2
    assert observability(x, moving, c1)[0] == 3  # the F terms restore it
    # cos phi1 = 0.
    c1 = np.array([1.0, -2.0, np.pi / 2])
    assert observability(x, still, c1) == (2, 2)
    # y1 = 0: det H = -y1 cos phi1 cos phi2 and det H_n = -ty1 y1 cos phi1 / T121^4.
    c1 = np.array([1.0, 0.0, 0.4])
    assert observability(x, still, c1) == (2, 2)


def test_metric_observability_at_cos_phi2_zero():
    # theory §6: phi1 = 0, phi2 = pi/2; normalised H is undefined there (T121 = 0).
    c1 = np.array([0.5, -2.0, 0.0])
    x = np.array([0.3, -1.0, np.pi / 2])
    assert observability(x, [0.0, 0.0], c1)[1] == 2
    assert observability(x, [0.2, 0.0], c1)[1] == 3  # moving: v = 0.2


# ----------------------------------------------------------------------------------
# singular sets and erratum E2 (theory §4)


def test_det_D_A_vanishes_on_the_line_ty2_minus_ell(rng):
    for _ in range(20):
        c1, ell, T_N = random_pose(rng), random_offset(rng), rng.uniform(0.5, 2)
        x2, phi2 = rng.uniform(-3, 3), rng.uniform(-1.2, 1.2)  # cos phi2 >= 0.36
        # ty2 = x2 sin phi2 - y2 cos phi2 = -ell.
        c2 = np.array([x2, (x2 * np.sin(phi2) + ell) / np.cos(phi2), phi2])
        assert abs(translation(c2)[1] + ell) < 1e-12
        D_A, _, det_A, _ = evaluate("decoupling_from_poses", c1, c2, T_N, ell)
        N = tensor_from_poses(c1, c2) / T_N
        _, D_A_n, _, _ = evaluate("ib_terms", N, c1[2], T_N, ell)
        # Exact zero up to round-off on O(10) entries.
        for det in (np.linalg.det(D_A), det_A[0], np.linalg.det(D_A_n)):
            np.testing.assert_allclose(det, 0.0, rtol=0, atol=1e-12)


def test_printed_D21_sign_erratum_E2(rng):
    for _ in range(20):
        c1, c2 = random_pose(rng), random_pose(rng)
        T_N = rng.uniform(0.5, 2)
        N = tensor_from_poses(c1, c2) / T_N
        _, D_A, _, D_paper = evaluate("ib_terms", N, c1[2], T_N, 0.0)
        # theory §4: D_A - D_(6) = [[0, 0], [2 s1 / T_N, 0]] at ell = 0. Exact algebra.
        want = np.array([[0.0, 0.0], [2 * np.sin(c1[2]) / T_N, 0.0]])
        np.testing.assert_allclose(D_A - D_paper, want, rtol=1e-12, atol=1e-12)


def test_D_A_and_D_B_coincide_at_xi_zero(rng):
    # theory §4: at x2 = y2 = 0 (xi = 0) with T_N = T121, for any phi2 and ell.
    c1 = np.array([0.5, -2.0, 0.3])
    for _ in range(10):
        c2 = np.array([0.0, 0.0, rng.uniform(-1.2, 1.2)])
        ell = random_offset(rng)
        T = tensor_from_poses(c1, c2)
        _, D_A, D_B, _ = evaluate("ib_terms", T / T[2], c1[2], T[2], ell)
        np.testing.assert_allclose(D_A, D_B, rtol=1e-12, atol=1e-12)  # exact algebra


# ----------------------------------------------------------------------------------
# hypothesis properties of the tensor

angle = st.floats(-np.pi, np.pi)
coordinate = st.floats(-4.0, 4.0)
pose = st.tuples(coordinate, coordinate, angle)
point = st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0))
PROPERTY = settings(max_examples=50, deadline=None, database=None, derandomize=True)


def _far(c, P, d=0.05):
    return bool(np.min(np.hypot(*(P - np.asarray(c[:2])).T)) > d)


def _relative(a, b):
    """Pose b (global) expressed in the frame of pose a."""
    return np.r_[rotation(a[2]).T @ (np.asarray(b[:2]) - a[:2]), b[2] - a[2]]


@PROPERTY
@given(c1=pose, c2=pose, c3=pose, pts=st.lists(point, min_size=1, max_size=20))
def test_trifocal_constraint_in_any_global_frame(c1, c2, c3, pts):
    # Frame invariance: place the target camera 3 anywhere; bearings depend only on
    # relative poses, so the tensor of the poses relative to camera 3 fits them.
    P = np.array(pts)
    c1, c2, c3 = map(np.array, (c1, c2, c3))
    assume(all(_far(c, P) for c in (c1, c2, c3)))
    T = tensor_from_poses(_relative(c3, c1), _relative(c3, c2))
    res = trifocal_residuals(T, *(bearings(c, P) for c in (c1, c2, c3)))
    # Unit 1D points: the residual is round-off on |T| (theory §1: 2.8e-16 on unit T).
    np.testing.assert_allclose(res, 0, rtol=0, atol=1e-12 * np.linalg.norm(T))


@PROPERTY
@given(c1=pose, c2=pose)
def test_calibration_constraints_hold(c1, c2):
    T = tensor_from_poses(c1, c2)
    # (K1), (K2) are identities of (4): four-term sums of O(|T|) elements.
    np.testing.assert_allclose(
        CALIBRATION_CONSTRAINTS @ T, 0, rtol=0, atol=1e-12 * (1 + np.linalg.norm(T))
    )


@PROPERTY
@given(c1=pose, c2=pose, s=st.floats(1e-3, 1e3))
def test_normalised_tensor_is_invariant_to_the_scene_scale(c1, c2, s):
    # T is homogeneous of degree one in the positions (t_i is linear in them), so
    # N = T / T121 is scale-free: bearings cannot tell a scene from a scaled copy,
    # and neither can N. This is why the metric scale must come from outside (§9).
    c1, c2 = np.array(c1), np.array(c2)
    T = tensor_from_poses(c1, c2)
    assume(abs(T[2]) > 0.1 * np.linalg.norm(T))
    scaled = tensor_from_poses(c1 * [s, s, 1], c2 * [s, s, 1])
    # Scaling is exact up to one rounding per product: exact algebra, relative.
    np.testing.assert_allclose(
        scaled, s * T, rtol=1e-12, atol=1e-12 * s * (1 + np.linalg.norm(T))
    )
    np.testing.assert_allclose(scaled / scaled[2], T / T[2], rtol=1e-12, atol=1e-12)


@PROPERTY
@given(c1=pose, c2=pose)
def test_xi_is_camera2_position_rotated(c1, c2):
    # theory §2: (xi2, xi1) = R(phi1) t2 = -R(phi1 - phi2) C2 (metric), so |xi| is the
    # distance of camera 2 to the target for any headings.
    c1, c2 = np.array(c1), np.array(c2)
    xi = L @ tensor_from_poses(c1, c2)
    want = -rotation(c1[2] - c2[2]) @ c2[:2]
    np.testing.assert_allclose(xi[::-1], want, rtol=1e-12, atol=1e-12)  # exact algebra
    np.testing.assert_allclose(np.hypot(*xi), np.hypot(*c2[:2]), rtol=1e-12, atol=1e-12)


@PROPERTY
@given(c1=pose, phi2=st.floats(-1.5, 1.5))
def test_tensor_at_the_target_position_any_heading(c1, phi2):
    # theory §3: at x2 = y2 = 0, T = ty1 (s2, -c2, c2, s2, 0...) + tx1 (0..., -s2, c2,
    # -c2, -s2); xi = 0, N112 = -1 and N122 = N111 = tan phi2.
    c1 = np.array(c1)
    tx1, ty1 = translation(c1)
    s2, c2 = np.sin(phi2), np.cos(phi2)
    T = tensor_from_poses(c1, [0.0, 0.0, phi2])
    want = ty1 * np.array([s2, -c2, c2, s2, 0, 0, 0, 0]) + tx1 * np.array(
        [0, 0, 0, 0, -s2, c2, -c2, -s2]
    )
    np.testing.assert_allclose(T, want, rtol=1e-12, atol=1e-12)  # exact algebra
    np.testing.assert_allclose(L @ T, 0, rtol=0, atol=1e-12)
    assume(abs(T[2]) > 0.1)
    N = T / T[2]
    np.testing.assert_allclose(
        [N[1], N[3], N[0]], [-1, np.tan(phi2), np.tan(phi2)], rtol=1e-12, atol=1e-12
    )


# ----------------------------------------------------------------------------------
# the buffered evaluator


def test_evaluator_matches_evaluate_and_reuses_its_buffers(rng):
    ev = Evaluator("measurement")
    c1, x = well_normalised_poses(rng)
    _, x_other = well_normalised_poses(rng)
    out = ev(x, c1)
    for got, want in zip(out, evaluate("measurement", x, c1), strict=True):
        # Same generated function, same inputs: identical numbers.
        np.testing.assert_allclose(got, want, rtol=0, atol=0)
    first = [o.copy() for o in out]
    again = ev(x_other, c1)
    assert all(a is b for a, b in zip(again, out, strict=True))
    # Documented behaviour: the earlier outputs are views the next call overwrote.
    for old, want in zip(out, evaluate("measurement", x_other, c1), strict=True):
        np.testing.assert_allclose(old, want, rtol=0, atol=0)
    assert not np.allclose(out[1], first[1])
    # Writing the input buffers and calling run() is the same evaluation.
    ev.inputs[0][:] = x
    ev.inputs[1][:] = c1
    for got, want in zip(ev.run(), first, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=0)
    # Matrix outputs keep their (rows, cols) layout (CasADi is column-major).
    ev_obs = Evaluator("observability")
    u = rng.uniform(-1, 1, 2)
    for got, want in zip(
        ev_obs(x, u, c1, 0.5, 0.1),
        evaluate("observability", x, u, c1, 0.5, 0.1),
        strict=True,
    ):
        assert got.shape == want.shape == (9, 3)
        np.testing.assert_allclose(got, want, rtol=0, atol=0)
