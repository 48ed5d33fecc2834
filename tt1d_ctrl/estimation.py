"""Estimation of the 1D trifocal tensor from bearing triplets (SPEC §8).

Each feature seen in the three views gives one row ``u ⊗ v ⊗ w`` of ``A T = 0``
(views and element order as in :mod:`tt1d_ctrl.conventions`). Two linear methods:

* **calibrated (5-point)**: ``T = Nk z`` with ``Nk`` an orthonormal basis of the null
  space of the calibration constraints ``K`` and ``z`` the last right singular vector
  of ``A Nk``; needs ``n >= 5`` and satisfies (K1), (K2) exactly;
* **uncalibrated (7-point)**: ``T`` is the last right singular vector of ``A``;
  needs ``n >= 7``.

Points are scaled to unit norm before the rows are built. That is the normalisation
of this problem: with unit points and unit ``T`` the algebraic residual of a feature
is ``|l_v| sin(delta_v)`` for each view v, with ``delta_v`` its bearing transfer error
and ``|l_v| <= 1`` (see :func:`transfer_errors`), so least squares minimises bearing
sines and weighs every feature alike. Only points are rescaled, not mixed by a
per-view similarity as in projective (Hartley) normalisation, so the tensor keeps the
form (4) and the calibration constraints still apply.

Degeneracy. The dimension of the solution space is the number of singular values
``<= rank_tol * s_max`` of the solved system, at least one. The default 1e-10 is
five decades above the round-off of noise-free degenerate data (second-smallest
singular value ~1e-16 relative, SPEC §8) and decades below what any real bearing
noise gives (sigma = 1e-6 rad already gives ~1e-6), so noisy data near a degenerate
pose (1 cm from the target: 3e-3) is never flagged. Noisy data *at* a degenerate pose
is flagged only with a ``rank_tol`` of the order of the noise. Two near-null
directions are then classified: antisymmetric in (i, j) (camera 2 at camera 1) or
all with ``xi1 = xi2 = 0`` (camera 2 at the target position), to
``max(1e-6, sqrt(rank_tol))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cache
from typing import Any, Final, Literal, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.bearing_errors import _TH, _Design, _errors, _points, transfer_errors
from tt1d_ctrl.conventions import CALIBRATION_CONSTRAINTS, I121
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator

__all__ = [
    "TensorEstimate",
    "estimate_tensor",
    "estimate_tensor_from_points",
    "normalize_tensor",
    "normalized_covariance",
    "transfer_errors",
]

#: Orthonormal basis (8, 6) of the null space of the calibration constraints.
NULL_K: Final = np.linalg.svd(CALIBRATION_CONSTRAINTS)[2][2:].T.copy()
NULL_K.setflags(write=False)

#: Default RANSAC inlier bound on the Sampson bearing error (rad): 3 sigma at 0.5 deg.
RANSAC_THRESHOLD: Final = 0.025

#: |T121| / |T| below this makes the normalisation N = T / T121 meaningless.
NORMALIZE_RTOL: Final = 1e-8

# Orthonormal basis of the tensors antisymmetric in (i, j): T11k = T22k = 0,
# T12k = -T21k. They fit every triplet when camera 2 sits at camera 1 (SPEC §8).
_ANTISYM: Final = np.array(
    [[0, 0, 1, 0, -1, 0, 0, 0], [0, 0, 0, 1, 0, -1, 0, 0]], dtype=float
).T / np.sqrt(2.0)
# Linear forms xi1 = T112 + T121 and xi2 = T212 + T221; they vanish on every
# null-space member when camera 2 is at the target position (SPEC §3, §8).
_XI_FORMS: Final = np.array([[0, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1, 1, 0]], float)
_BATCH: Final = 32  # RANSAC hypotheses solved and scored together


@dataclass(frozen=True, slots=True, eq=False)  # eq=False: arrays have no truth value
class TensorEstimate:
    """Result of a tensor estimate.

    Attributes
    ----------
    T : ndarray, shape (8,)
        Unit-norm tensor, element order of ``TENSOR_LABELS``, sign fixed so that
        ``T121 >= 0`` (if ``T121 == 0``, so that the largest element is positive).
    singular_values : ndarray, shape (6,) or (8,)
        Singular values, descending, of the system solved: ``A Nk`` (calibrated) or
        ``A`` (7-point), on the inliers. Zero-padded when there are fewer rows.
    inliers : ndarray of bool, shape (n,)
        Features used in the final fit (all of them without RANSAC).
    residuals : ndarray, shape (n,), or None
        Bearing error of each feature (``error`` of the estimate, Sampson by
        default), radians in [0, pi/2]; None if not asked for (``residuals=False``).
    calibrated : bool
        Whether the calibration constraints were imposed.
    null_space_dim : int
        Numerical dimension of the solution space, at least 1 (module docstring).
    degeneracy : str or None
        ``None``; ``"camera2_at_camera1"``; ``"camera2_at_target"``; or ``"unknown"``
        for another solution space of dimension > 1.
    iterations : int
        RANSAC hypotheses evaluated, 0 without RANSAC.
    covariance : ndarray, shape (8, 8), or None
        First-order covariance of :attr:`normalized` (see
        :func:`normalized_covariance`) when asked for and the estimate is determined.
    """

    T: NDArray[np.float64]
    singular_values: NDArray[np.float64]
    inliers: NDArray[np.bool_]
    residuals: NDArray[np.float64] | None
    calibrated: bool
    null_space_dim: int
    degeneracy: str | None
    iterations: int
    covariance: NDArray[np.float64] | None = None

    @property
    def normalized(self) -> NDArray[np.float64]:
        """Normalised tensor ``N = T / T121``, shape (8,) (SPEC §2).

        Raises
        ------
        DegenerateGeometryError
            If ``|T121|`` is negligible relative to ``|T|``.
        """
        return normalize_tensor(self.T)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable summary; ``normalized`` is None when undefined.

        Returns
        -------
        dict
            Every field (arrays as lists), plus ``normalized`` (list of 8, or None
            when the normalisation is degenerate) and ``n_inliers`` (int).
        """
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out = {
            k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in out.items()
        }
        try:
            out["normalized"] = self.normalized.tolist()
        except DegenerateGeometryError:
            out["normalized"] = None
        out["n_inliers"] = int(self.inliers.sum())
        return out


def normalize_tensor(T: ArrayLike) -> NDArray[np.float64]:
    """Normalise a tensor by its element T121, ``N = T / T121`` (SPEC §2).

    Parameters
    ----------
    T : array_like, shape (8,)
        Tensor of any scale and sign.

    Returns
    -------
    ndarray, shape (8,)
        ``N`` with ``N121 = 1``; independent of the scale and sign of ``T``.

    Raises
    ------
    ValueError
        If ``T`` is not a finite array of shape (8,).
    DegenerateGeometryError
        If ``|T121| <= NORMALIZE_RTOL * |T|`` (including ``T = 0``).
    """
    t = np.asarray(T, dtype=float)
    if t.shape != (8,) or not np.isfinite(t).all():
        raise ValueError(f"T must be a finite array of shape (8,), got shape {t.shape}")
    norm = float(np.sqrt(t @ t))
    ratio = abs(t[I121]) / norm if norm > 0.0 else 0.0
    if not ratio > NORMALIZE_RTOL:
        raise DegenerateGeometryError(
            f"cannot normalise by T121: |T121|/|T| = {ratio:.1e} <= {NORMALIZE_RTOL:g}"
            " (T121 vanishes, e.g. cos phi2 = 0 or ty1 = 0)"
        )
    return t / t[I121]


@cache
def _dgesvd() -> Any:
    """LAPACK's dgesvd, imported on first use (SciPy's linalg takes ~0.15 s)."""
    from scipy.linalg.lapack import dgesvd

    return dgesvd


def _null_vectors(M: NDArray) -> tuple[NDArray, NDArray]:
    """Singular values (descending, zero-padded to M's column count) and Vt."""
    k, m = M.shape[-2:]
    if M.ndim == 2 and k >= m:  # one system (the control loop's case): LAPACK directly
        _, s, vt, info = _dgesvd()(M, compute_uv=1, full_matrices=0)
        if info:
            raise np.linalg.LinAlgError(f"SVD did not converge (LAPACK info {info})")
        return s, vt
    if k < m:  # pad with zero rows so the SVD also returns the null directions
        pad = np.zeros((*M.shape[:-2], m - k, m))
        M = np.concatenate((M, pad), axis=-2)
    _, s, vt = np.linalg.svd(M, full_matrices=False)
    return s, vt


def _minimal_null_vectors(M: NDArray) -> NDArray:
    """Null vectors (B, m) of minimal samples ``M`` (B, m - 1, m), any sign.

    The last column of the complete QR factor of ``M^T``: orthogonal to the sample's
    rows, three times cheaper than the SVD for RANSAC's batches of 5x6 systems.
    """
    return np.linalg.qr(np.swapaxes(M, 1, 2), mode="complete")[0][:, :, -1]


def _fix_sign(T: NDArray) -> NDArray:
    ref = T[I121] if T[I121] != 0.0 else T[np.argmax(np.abs(T))]
    return -T if ref < 0.0 else T


class _Fit(NamedTuple):
    """One least-squares fit: what :func:`_fit_system` found."""

    T: NDArray  # (8,) unit norm, sign fixed
    s: NDArray  # singular values, descending
    dim: int  # dimension of the solution space
    degeneracy: str | None
    vt: NDArray  # right singular vectors (rows)
    cov: NDArray | None  # (8, 8) covariance of N if asked for (meaningful if dim 1)
    n: int  # rows of the system


def _fit(A: NDArray, calibrated: bool, rank_tol: float, covariance: bool) -> _Fit:
    """Least-squares null vector, singular values, dimension and degeneracy."""
    M = A @ NULL_K if calibrated else A
    return _fit_system(M, calibrated, rank_tol, covariance)


def _fit_system(
    M: NDArray, calibrated: bool, rank_tol: float, covariance: bool
) -> _Fit:
    """:func:`_fit` on the system ``M`` solved: ``A Nk`` (calibrated) or ``A``.

    The covariance of ``N`` only when ``covariance`` (else ``cov`` is None).
    """
    s, vt = _null_vectors(M)
    n = M.shape[0]
    cov = None
    if covariance:
        ev = _statistics(calibrated)
        ev.inputs[0][...], ev.inputs[1][...], ev.inputs[2][...] = vt, s, n
        T, cov_out = ev.run()
        cov = cov_out.copy()
    else:
        ev = _unit_tensor(calibrated)
        ev.inputs[0][...] = vt
        (T,) = ev.run()
    if float(s[-2]) > rank_tol * float(s[0]):  # s descends: a 1-D null space
        dim = 1
    else:
        dim = (
            max(1, int(np.count_nonzero(s <= rank_tol * s[0]))) if s[0] > 0 else len(s)
        )
    degeneracy = None
    if dim > 1:
        Q = NULL_K @ vt[-dim:].T if calibrated else vt[-dim:].T  # (8, dim)
        tol = max(1e-6, np.sqrt(rank_tol))
        if dim == 2 and np.linalg.norm(Q - _ANTISYM @ (_ANTISYM.T @ Q)) <= tol:
            degeneracy = "camera2_at_camera1"
        elif np.linalg.norm(_XI_FORMS @ Q) <= tol:
            degeneracy = "camera2_at_target"
        else:
            degeneracy = "unknown"
    return _Fit(_fix_sign(T.copy()), s, dim, degeneracy, vt, cov, n)


def _unit_tensor_expr(vt: ca.SX, basis: NDArray) -> ca.SX:
    """``T = basis z / |basis z|``, ``z`` the last right singular vector (row of vt)."""
    Tz = ca.DM(basis) @ vt[vt.size1() - 1, :].T
    return Tz / ca.norm_2(Tz)


@cache
def _unit_tensor(calibrated: bool) -> Evaluator:
    """``vt -> T``: the unit null vector alone (sign not fixed), one CasADi call."""
    basis = NULL_K if calibrated else np.eye(8)
    vt = ca.SX.sym("vt", basis.shape[1], basis.shape[1])
    return Evaluator(ca.Function("unit_tensor", [vt], [_unit_tensor_expr(vt, basis)]))


@cache
def _statistics(calibrated: bool) -> Evaluator:
    """``(vt, s, n) -> (T, cov)``: the null vector and its covariance, one CasADi call.

    ``T = basis z / |basis z|`` with ``z`` the last right singular vector (sign not
    fixed). ``cov`` is the first-order covariance of ``N = T / T121``: ``z`` moves
    along the other right singular vectors ``v_i`` by ``(v_i . noise) / s_i``, with a
    row noise of variance ``s_min^2 / (n - dof)``, so ``cov_T = B B^T`` with ``B =
    basis [v_i s_min / (s_i sqrt(n - dof))]_i``, and ``cov = L L^T`` with ``L = J B``,
    ``J = (I - N e_121^T) / T121``. Meaningless (inf or nan) when the solution space
    is not one-dimensional, ``n <= dof`` or ``T121 = 0``: :func:`_covariance` checks.
    """
    basis = NULL_K if calibrated else np.eye(8)
    k = basis.shape[1]
    vt, s, n = ca.SX.sym("vt", k, k), ca.SX.sym("s", k), ca.SX.sym("n")
    T = _unit_tensor_expr(vt, basis)
    scale = s[k - 1] / ca.sqrt(n - (k - 1)) / s[: k - 1]
    B = ca.DM(basis) @ (vt[: k - 1, :].T @ ca.diag(scale))
    L = (B - (T / T[I121]) @ B[I121, :]) / T[I121]
    f = ca.Function("tensor_statistics", [vt, s, n], [T, ca.densify(L @ L.T)])
    return Evaluator(f)


def _covariance(fit: _Fit, calibrated: bool) -> NDArray[np.float64]:
    """First-order covariance (8, 8) of ``T / T121`` from a fit (checked)."""
    dof = (6 if calibrated else 8) - 1
    if fit.dim > 1 or fit.n <= dof:
        raise DegenerateGeometryError(
            f"no covariance: solution space of dimension {fit.dim}, "
            f"{fit.n} inliers for {dof} unknowns"
        )
    T = fit.T
    if not abs(T[I121]) > NORMALIZE_RTOL * math.sqrt(T @ T):
        raise DegenerateGeometryError("no covariance: T121 vanishes, N is undefined")
    assert fit.cov is not None, "the fit was made without its covariance"
    return fit.cov


def _ransac(d: _Design, o: _Options, rng: np.random.Generator) -> tuple[NDArray, int]:
    """MSAC over minimal samples, batched; returns the best hypothesis' inliers."""
    n, k = len(d.A), (5 if o.calibrated else 7)
    M = d.A @ NULL_K if o.calibrated else d.A
    best_cost, best_in, needed, done = np.inf, np.ones(n, bool), o.max_iterations, 0
    while done < needed:
        nb = min(_BATCH, o.max_iterations - done)
        if n == k:
            idx = np.broadcast_to(np.arange(n), (nb, n))
        else:
            idx = np.argpartition(rng.random((nb, n)), k, axis=1)[:, :k]
        z = _minimal_null_vectors(M[idx])
        hyp = z @ NULL_K.T if o.calibrated else z
        err = _errors(d, hyp, o.error)
        cost = (np.minimum(err, o.threshold) ** 2).sum(axis=1)
        b, done = int(np.argmin(cost)), done + nb
        if cost[b] < best_cost:
            best_cost, best_in = cost[b], err[b] < o.threshold
            w = best_in.mean() ** k  # probability that a sample is all inliers
            if w >= 1.0:
                needed = done
            elif w > 0.0:
                trials = np.log(1.0 - o.confidence) / np.log1p(-w)
                needed = min(o.max_iterations, int(np.ceil(trials)))
    return best_in, done


class _Options(NamedTuple):  # a NamedTuple: cheaper to build than a dataclass
    calibrated: bool
    ransac: bool
    threshold: float
    confidence: float
    max_iterations: int
    error: str
    strict: bool
    rank_tol: float
    covariance: bool = False
    residuals: bool = True

    def check(self, n: int) -> None:
        k = 5 if self.calibrated else 7
        if n < k:
            method = "calibrated (5-point)" if self.calibrated else "7-point"
            raise DegenerateGeometryError(
                f"{method} estimation needs at least {k} bearing triplets, got {n}"
            )
        if self.error not in ("sampson", "transfer"):
            raise ValueError(f"error must be 'sampson' or 'transfer': {self.error!r}")
        ok = self.threshold > 0 and 0 < self.confidence < 1 and self.max_iterations >= 1
        if not ok:
            raise ValueError(
                "need threshold > 0 (rad), 0 < confidence < 1, max_iterations >= 1, "
                f"got {self.threshold}, {self.confidence}, {self.max_iterations}"
            )


def _estimate(x: NDArray, o: _Options, rng: Any) -> TensorEstimate:
    o.check(x.shape[1])
    iterations, inliers = 0, np.ones(x.shape[1], dtype=bool)
    if not o.ransac and not o.residuals:  # the rows alone (the control loop's path)
        A = x[0][:, :, None, None] * x[1][:, None, :, None] * x[2][:, None, None, :]
        fit = _fit(A.reshape(-1, 8), o.calibrated, o.rank_tol, o.covariance)
        return _result(fit, inliers, None, o, iterations)
    d = _Design(x)
    if not o.ransac:
        fit = _fit(d.A, o.calibrated, o.rank_tol, o.covariance)
        return _result(fit, inliers, _errors(d, fit.T, o.error), o, iterations)
    inliers, iterations = _ransac(d, o, np.random.default_rng(rng))
    fit = _fit(d.A[inliers], o.calibrated, o.rank_tol, o.covariance)
    residuals = _errors(d, fit.T, o.error)
    cost = float((np.minimum(residuals, o.threshold) ** 2).sum())
    for _ in range(5):  # refit on the inliers while the MSAC cost improves
        new = residuals < o.threshold
        if new.sum() < (5 if o.calibrated else 7) or np.array_equal(new, inliers):
            break
        cand = _fit(d.A[new], o.calibrated, o.rank_tol, o.covariance)
        res = _errors(d, cand.T, o.error)
        new_cost = float((np.minimum(res, o.threshold) ** 2).sum())
        if new_cost >= cost:
            break
        inliers, fit, residuals, cost = new, cand, res, new_cost
    return _result(fit, inliers, residuals, o, iterations)


def _result(
    fit: _Fit,
    inliers: NDArray,
    residuals: NDArray | None,
    o: _Options,
    iterations: int,
) -> TensorEstimate:
    T, s, dim, degeneracy = fit.T, fit.s, fit.dim, fit.degeneracy
    if o.strict and dim > 1:
        raise DegenerateGeometryError(
            f"tensor not determined: solution space of dimension {dim} "
            f"({degeneracy}); last singular values {s[-dim - 1 :].tolist()}"
        )
    cov = None
    if o.covariance and dim == 1:
        cov = _covariance(fit, o.calibrated)
        cov.setflags(write=False)
    for a in (T, s, inliers, residuals):
        if a is not None:
            a.setflags(write=False)
    return TensorEstimate(
        T, s, inliers, residuals, o.calibrated, dim, degeneracy, iterations, cov
    )


def estimate_tensor(
    theta1: ArrayLike,
    theta2: ArrayLike,
    theta3: ArrayLike,
    *,
    calibrated: bool = True,
    ransac: bool = False,
    threshold: float = RANSAC_THRESHOLD,
    confidence: float = 0.999,
    max_iterations: int = 2000,
    rng: np.random.Generator | int | None = None,
    error: Literal["sampson", "transfer"] = "sampson",
    strict: bool = False,
    rank_tol: float = 1e-10,
    covariance: bool = False,
    residuals: bool = True,
) -> TensorEstimate:
    """Estimate the 1D trifocal tensor from bearing triplets (SPEC §8).

    Parameters
    ----------
    theta1, theta2, theta3 : array_like, shape (n,)
        Bearings (rad) of the same n features in camera 1 (auxiliary), camera 2
        (current) and camera 3 (target), convention of SPEC §1. ``theta + pi``
        is the same measurement.
    calibrated : bool
        True: 5-point method with (K1), (K2) imposed, ``n >= 5``. False: 7-point
        method, ``n >= 7``.
    ransac : bool
        Robust estimate: MSAC over minimal samples with an adaptive number of
        iterations, then least-squares refits on the inliers until they settle.
    threshold : float
        Inlier bound (rad) on the ``error`` of each triplet, also used for the
        ``inliers`` of the result. The Sampson error of an inlier is distributed like
        ``sigma |N(0, 1)|``, so about 3 sigma; the default 0.025 suits 0.5 deg.
    confidence : float
        Probability, in (0, 1), of drawing at least one all-inlier sample.
    max_iterations : int
        Upper bound on the RANSAC hypotheses.
    rng : numpy.random.Generator or int or None
        Source (or seed) of the RANSAC samples.
    error : {"sampson", "transfer"}
        Bearing error of the inlier test and of ``residuals``, the ``kind`` of
        :func:`transfer_errors`; ``"transfer"`` needs a much larger threshold.
    strict : bool
        Raise instead of returning when the solution space has dimension > 1.
    rank_tol : float
        Relative singular-value bound of the dimension test (module docstring).
    covariance : bool
        Also compute the first-order covariance of the normalised tensor (from the
        same SVD; ``None`` in the result when the estimate is not determined).
    residuals : bool
        Compute the bearing error of every triplet (always with RANSAC); False
        skips it, for a control loop that only needs the tensor.

    Returns
    -------
    TensorEstimate
        Unit-norm tensor with diagnostics.

    Raises
    ------
    ValueError
        Bad shapes, non-finite bearings or bad RANSAC settings.
    DegenerateGeometryError
        Too few triplets, or (``strict=True``) a solution space of dimension > 1.
    """
    x = _points((theta1, theta2, theta3), _TH, True)
    opts = (calibrated, ransac, threshold, confidence, max_iterations, error)
    o = _Options(*opts, strict, rank_tol, covariance, residuals)
    return _estimate(x, o, rng)


def estimate_tensor_from_points(
    u: ArrayLike, v: ArrayLike, w: ArrayLike, **options: Any
) -> TensorEstimate:
    """Estimate the tensor from homogeneous 1D points, e.g. perspective ``(u_n, 1)``.

    Each point is scaled to unit norm first (the module docstring says why this and
    not a projective normalisation); the result is the same as :func:`estimate_tensor`
    on the bearings ``atan2(p_1, p_2)``.

    Parameters
    ----------
    u, v, w : array_like, shape (n, 2)
        Points of the same features in cameras 1, 2 and 3, nonzero, any scale/sign.
    **options
        Keywords of :func:`estimate_tensor` (``calibrated``, ``ransac``, ...).

    Returns
    -------
    TensorEstimate
        Unit-norm tensor with diagnostics.
    """
    x = _points((u, v, w), "u v w", False)
    return estimate_tensor(*np.arctan2(x[..., 0], x[..., 1]), **options)


def normalized_covariance(
    est: TensorEstimate, theta1: ArrayLike, theta2: ArrayLike, theta3: ArrayLike
) -> NDArray[np.float64]:
    """First-order covariance of ``est.normalized`` from the fit's own residuals.

    The null vector ``z`` of the solved system ``M`` (``A Nk`` calibrated, ``A``
    otherwise; inlier rows) moves, to first order in row noise of variance
    ``s2``, with covariance ``s2 sum_i v_i v_i^T / s_i^2`` over the right singular
    vectors other than ``z``. ``s2`` is estimated from the smallest singular value,
    ``s_min^2 / (n - dof)``; the covariance is then mapped through ``T = Nk z`` and
    ``N = T / T121``. Checked against Monte Carlo in the tests (within about 25 %).

    Parameters
    ----------
    est : TensorEstimate
        The estimate of the same bearings.
    theta1, theta2, theta3 : array_like, shape (n,)
        The bearings (rad) it was estimated from.

    Returns
    -------
    ndarray, shape (8, 8)
        Covariance of the normalised tensor (symmetric positive semidefinite).

    Raises
    ------
    DegenerateGeometryError
        If the estimate is not determined (solution space of dimension > 1) or has no
        redundancy (as many inliers as unknowns), or T121 vanishes.
    """
    if est.covariance is not None:
        return est.covariance
    x = _points((theta1, theta2, theta3), _TH, True)[:, est.inliers]
    fit = _fit(_Design(x).A, est.calibrated, 1e-10, True)
    fit = fit._replace(dim=est.null_space_dim)  # the estimate's own dimension test
    return _covariance(fit, est.calibrated)
