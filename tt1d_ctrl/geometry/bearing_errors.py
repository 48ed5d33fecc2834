"""Bearing-space errors of feature triplets under a 1D trifocal tensor.

Given two of the three views, the trifocal constraint is linear in the third view's
point, which predicts its bearing modulo pi. These errors, in radians, are what
RANSAC thresholds and what an estimate reports as residuals (see
:func:`transfer_errors`).
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["transfer_errors"]

_TH: Final = "theta1 theta2 theta3"


def _points(arrays: tuple, names: str, bearings: bool) -> NDArray[np.float64]:
    """Validate three views of n features; return unit 1D points, shape (3, n, 2)."""
    a = [np.asarray(x, dtype=float) for x in arrays]
    if bearings and a[0].ndim == a[1].ndim == a[2].ndim == 1:
        n = a[0].shape[0]
        if a[1].shape[0] == n == a[2].shape[0]:  # the common case, checked cheaply
            x = np.array(a)
            if np.isfinite(x).all():
                out = np.empty((3, n, 2))
                np.sin(x, out=out[..., 0])
                np.cos(x, out=out[..., 1])
                return out
    want = "a 1-D array of bearings (rad)" if bearings else "shape (n, 2) (1D points)"
    for name, x in zip(names.split(), a, strict=True):
        if x.ndim != (1 if bearings else 2) or (not bearings and x.shape[1] != 2):
            raise ValueError(f"{name} must be {want}, got shape {x.shape}")
    if not len(a[0]) == len(a[1]) == len(a[2]):
        raise ValueError(
            f"{names.replace(' ', ', ')} must hold one entry per feature each, got "
            f"lengths {len(a[0])}, {len(a[1])}, {len(a[2])}"
        )
    x = np.stack(a)
    if not np.isfinite(x).all():
        bad = [
            nm
            for nm, y in zip(names.split(), a, strict=True)
            if not np.isfinite(y).all()
        ]
        raise ValueError(f"{', '.join(bad)} contain non-finite values")
    if bearings:
        return np.stack((np.sin(x), np.cos(x)), axis=-1)
    r = np.sqrt((x * x).sum(-1, keepdims=True))
    if not r.all():
        raise ValueError(f"{names} must be nonzero 1D points (a zero has no direction)")
    return x / r


# T[..., _LINES[v]] is the (4, 2) map from the pair product of the other two views
# to the line l_v that view v's point must lie on: l1 = T(., v, w), l2 = T(u, ., w),
# l3 = T(u, v, .), with pair products ordered (v w), (u w), (u v).
_LINES: Final = np.array(
    [
        [[4 * i + q for i in range(2)] for q in range(4)],
        [[4 * (q // 2) + 2 * j + q % 2 for j in range(2)] for q in range(4)],
        [[2 * q + k for k in range(2)] for q in range(4)],
    ]
)


class _Design:
    """Rows ``A`` (n, 8) of the system, pair products (3, n, 4) and ``w`` (n, 2)."""

    __slots__ = ("A", "pairs", "w")

    def __init__(self, x: NDArray) -> None:
        n, w = x.shape[1], x[2]
        self.pairs = (x[[1, 0, 0], :, :, None] * x[[2, 2, 1], :, None, :]).reshape(
            3, n, 4
        )
        self.w = w
        self.A = (self.pairs[2][:, :, None] * w[:, None, :]).reshape(n, 8)


def _errors(d: _Design, T: NDArray, kind: str) -> NDArray[np.float64]:
    """Bearing error (rad) of each feature for one (8,) or many (B, 8) tensors.

    ``l_v`` is the line view v's point must lie on given the two others; with unit
    points ``l_v . p_v = T(u, v, w) = r`` for each v, and ``|l_v|^2 - r^2`` is the
    squared derivative of ``r`` with respect to bearing v. Hence:

    * ``"transfer"``: the bearing predicted in view v differs from the measured one,
      modulo pi, by ``asin(|r| / |l_v|)``; the largest over v is
      ``asin(|r| / min_v |l_v|)``;
    * ``"sampson"``: ``|r| / sqrt(sum_v (|l_v|^2 - r^2))``, the first-order smallest
      bearing perturbation (2-norm over the three views) that satisfies the
      constraint, clipped to pi/2.

    A line that vanishes (feature on a baseline, any bearing fits) implies ``r = 0``
    and gives error 0.
    """
    Tb = np.atleast_2d(T)
    lines = d.pairs @ Tb[:, _LINES]  # (B, 3, n, 2)
    r = np.abs((lines[:, 2] * d.w).sum(-1))  # (B, n)
    sq = (lines * lines).sum(-1)  # (B, 3, n)
    floor = 1e-24 * (Tb * Tb).sum(-1)[:, None]
    if kind == "sampson":
        grad = np.maximum(sq.sum(1) - 3.0 * r * r, floor)
        err = np.minimum(r / np.sqrt(grad), np.pi / 2)
    else:
        err = np.arcsin(np.minimum(r / np.sqrt(np.maximum(sq.min(1), floor)), 1.0))
    return err[0] if np.ndim(T) == 1 else err


def transfer_errors(
    T: ArrayLike,
    theta1: ArrayLike,
    theta2: ArrayLike,
    theta3: ArrayLike,
    *,
    kind: Literal["transfer", "sampson"] = "transfer",
) -> NDArray[np.float64]:
    """Bearing-space error of each triplet under a tensor.

    Given two views the constraint is linear in the third view's point, which
    predicts its bearing modulo pi. ``kind="transfer"`` gives the largest of the three
    differences between predicted and measured bearings; it is ill-conditioned for
    features near a baseline (a few percent of inliers exceed 40 sigma).
    ``kind="sampson"`` combines the three to first order: the smallest perturbation
    ``sqrt(d1^2 + d2^2 + d3^2)`` of the bearings that satisfies the constraint,
    distributed like ``sigma |N(0, 1)|`` for inliers with bearing noise sigma. The
    RANSAC inlier test uses it by default.

    Parameters
    ----------
    T : array_like, shape (8,)
        Tensor, any scale and sign.
    theta1, theta2, theta3 : array_like, shape (n,)
        Bearings (rad) of the same features in cameras 1, 2 and 3 (theory §1).
    kind : {"transfer", "sampson"}
        Which error.

    Returns
    -------
    ndarray, shape (n,)
        Errors in radians, in [0, pi/2]; invariant to ``theta + pi`` and to the
        scale and sign of ``T``.
    """
    t = np.asarray(T, dtype=float)
    if t.shape != (8,) or not np.isfinite(t).all():
        raise ValueError(f"T must be a finite array of shape (8,), got shape {t.shape}")
    if kind not in ("sampson", "transfer"):
        raise ValueError(f"kind must be 'transfer' or 'sampson', got {kind!r}")
    return _errors(_Design(_points((theta1, theta2, theta3), _TH, True)), t, kind)
