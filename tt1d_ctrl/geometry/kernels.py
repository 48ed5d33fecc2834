"""The linear fit's kernels, public for the engines that fit many views at once.

One current view's fit against fixed views is an SVD of its design rows, the unit
null vector of the last right singular vector, its sign fixed so that T121 > 0, and
the first-order covariance of ``N = T / T121``; the degenerate null spaces are told
apart by :data:`ANTISYM` (camera 2 at camera 1) and :data:`XI_FORMS` (camera 2 at
the target). :class:`~tt1d_ctrl.runtime.meter.
TensorMeter` runs them for one view; the batched simulator
(:mod:`tt1d_ctrl.sim.batch`), the fused PB step (:mod:`tt1d_ctrl.runtime.pb_step`)
and the benchmark run the very same functions, named here.
"""

from __future__ import annotations

from numpy.typing import NDArray

from tt1d_ctrl.geometry._linear_fit import _ANTISYM as ANTISYM
from tt1d_ctrl.geometry._linear_fit import _XI_FORMS as XI_FORMS
from tt1d_ctrl.geometry._linear_fit import _fix_signs, _null_vectors
from tt1d_ctrl.geometry._linear_fit import _statistics as statistics
from tt1d_ctrl.geometry._linear_fit import _unit_tensor as unit_tensor

__all__ = [
    "ANTISYM",
    "XI_FORMS",
    "fix_signs",
    "null_vectors",
    "statistics",
    "unit_tensor",
]


def null_vectors(M: NDArray) -> tuple[NDArray, NDArray]:
    """The SVD of a design matrix, for its null vectors.

    Parameters
    ----------
    M : ndarray, shape (k, m) or (B, k, m)
        The system(s).

    Returns
    -------
    s : ndarray, shape (m,) or (B, m)
        Singular values, descending, zero-padded to ``m``.
    vt : ndarray, shape (m, m) or (B, m, m)
        Right singular vectors (rows): the last is the null vector.
    """
    return _null_vectors(M)


def fix_signs(T: NDArray) -> NDArray:
    """Each row of ``T`` with the sign making T121 > 0 (else its largest positive).

    Parameters
    ----------
    T : ndarray, shape (B, 8)
        Unit tensors.

    Returns
    -------
    ndarray, shape (B, 8)
        A new array.
    """
    return _fix_signs(T)
