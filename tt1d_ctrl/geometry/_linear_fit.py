"""The linear least-squares fit of the 1D trifocal tensor (theory §8).

One concept: the null vector of the solved system ``M`` (``A Nk`` calibrated, ``A``
otherwise) and what comes with it, from one SVD: the unit tensor, the singular
values, the dimension of the solution space and its degeneracy class, and the
first-order covariance of the normalised tensor. Minimal samples, RANSAC's, get
their null vectors by a batched QR instead. The methods, the dimension test and the
degeneracy classes are described in :mod:`tt1d_ctrl.geometry.estimation`.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any, Final, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import CALIBRATION_CONSTRAINTS, I121
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator

__all__: list[str] = []  # a private module: no public API

#: Orthonormal basis (8, 6) of the null space of the calibration constraints.
NULL_K: Final = np.linalg.svd(CALIBRATION_CONSTRAINTS)[2][2:].T.copy()
NULL_K.setflags(write=False)

#: |T121| / |T| below this makes the normalisation N = T / T121 meaningless.
NORMALIZE_RTOL: Final = 1e-8

# Orthonormal basis of the tensors antisymmetric in (i, j): T11k = T22k = 0,
# T12k = -T21k. They fit every triplet when camera 2 sits at camera 1 (theory §8).
_ANTISYM: Final = np.array(
    [[0, 0, 1, 0, -1, 0, 0, 0], [0, 0, 0, 1, 0, -1, 0, 0]], dtype=float
).T / np.sqrt(2.0)
# Linear forms xi1 = T112 + T121 and xi2 = T212 + T221; they vanish on every
# null-space member when camera 2 is at the target position (theory §3, §8).
_XI_FORMS: Final = np.array([[0, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1, 1, 0]], float)
# Linear forms h of pose recovery (theory §9; its h = R2 t1 up to scale): they vanish
# on every null-space member when camera 1 is at the target position.
_H_FORMS: Final = 0.5 * np.array(
    [[-1, 0, 0, -1, 0, 1, -1, 0], [0, -1, 1, 0, -1, 0, 0, -1]], float
)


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
    """``T`` (8,) with the sign making T121 positive (or, if it is 0, the largest)."""
    ref = T[I121] if T[I121] != 0.0 else T[np.argmax(np.abs(T))]
    return -T if ref < 0.0 else T


def _fix_signs(T: NDArray) -> NDArray:
    """:func:`_fix_sign` of each row of ``T`` (B, 8), in a new array."""
    big = T[np.arange(T.shape[0]), np.argmax(np.abs(T), axis=1)]
    ref = np.where(T[:, I121] != 0.0, T[:, I121], big)
    return np.where((ref < 0.0)[:, None], -T, T)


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
        elif np.linalg.norm(_H_FORMS @ Q) <= tol:
            degeneracy = "camera1_at_target"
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
