"""Estimation of the 1D trifocal tensor from bearing triplets (theory §8).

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
singular value ~1e-16 relative, theory §8) and decades below what any real bearing
noise gives (sigma = 1e-6 rad already gives ~1e-6), so noisy data near a degenerate
pose (1 cm from the target: 3e-3) is never flagged. Noisy data *at* a degenerate pose
is flagged only with a ``rank_tol`` of the order of the noise. Two near-null
directions are then classified: antisymmetric in (i, j) (camera 2 at camera 1) or
all with ``xi1 = xi2 = 0`` (camera 2 at the target position), to
``max(1e-6, sqrt(rank_tol))``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import I121
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry._linear_fit import NORMALIZE_RTOL, _covariance, _Fit, _fit
from tt1d_ctrl.geometry._ransac import _Options, _ransac
from tt1d_ctrl.geometry.bearing_errors import (
    _TH,
    _Design,
    _errors,
    _points,
    transfer_errors,
)

__all__ = [
    "TensorEstimate",
    "estimate_tensor",
    "estimate_tensor_from_points",
    "normalize_tensor",
    "normalized_covariance",
    "transfer_errors",
]

#: Default RANSAC inlier bound on the Sampson bearing error (rad): 3 sigma at 0.5 deg.
RANSAC_THRESHOLD: Final = 0.025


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
        ``None``; ``"camera2_at_camera1"``; ``"camera2_at_target"``;
        ``"camera1_at_target"``; or ``"unknown"`` for another solution space of
        dimension > 1 (e.g. identical or collinear bearings).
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
        """Normalised tensor ``N = T / T121``, shape (8,) (theory §2).

        Of an undetermined estimate (``null_space_dim > 1``), one member of the
        solution space: only what every member shares is meaningful (theory §8).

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
    """Normalise a tensor by its element T121, ``N = T / T121`` (theory §2).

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
    """Estimate the 1D trifocal tensor from bearing triplets (theory §8).

    Parameters
    ----------
    theta1, theta2, theta3 : array_like, shape (n,)
        Bearings (rad) of the same n features in camera 1 (auxiliary), camera 2
        (current) and camera 3 (target), convention of theory §1. ``theta + pi``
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
