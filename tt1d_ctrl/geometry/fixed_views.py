"""Tensor estimation when views 1 and 3 stay fixed: the control loop's path.

In the closed loop, camera 1 (the auxiliary view) and camera 3 (the target) are
imaged once; only the current view, camera 2, changes from step to step. A row of
the calibrated system is ``M_n = (u_n ⊗ v_n ⊗ w_n)^T Nk`` (module
:mod:`tt1d_ctrl.geometry.estimation`), linear in the current point ``v_n``, so
everything that involves ``u`` and ``w`` is contracted once::

    M_n = v_n1 C_n1 + v_n2 C_n2,    C_nj = sum_ik u_ni w_nk Nk[(i, j, k), :]

and each step costs two products instead of building the rows and projecting them.
The fit itself (SVD, null vector, dimension, degeneracy, covariance) is the one of
:func:`~tt1d_ctrl.geometry.estimation.estimate_tensor`, so the result equals
``estimate_tensor(theta1, theta2, theta3, residuals=False)`` to round-off (tested).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.geometry._linear_fit import NULL_K, _Fit, _fit_system
from tt1d_ctrl.geometry._ransac import _Options
from tt1d_ctrl.geometry.bearing_errors import _TH, _points
from tt1d_ctrl.geometry.estimation import TensorEstimate, _result

__all__ = ["FixedViewsEstimator", "design_rows"]


class FixedViewsEstimator:
    """Least-squares tensor from the current bearings, views 1 and 3 given once.

    Parameters
    ----------
    theta1, theta3 : array_like, shape (n,)
        Bearings (rad) of the same n features in camera 1 and camera 3.
    calibrated : bool, optional
        5-point method with (K1), (K2) imposed (default), or the 7-point method.
    rank_tol : float, optional
        Relative singular-value bound of the dimension test (as
        :func:`~tt1d_ctrl.geometry.estimation.estimate_tensor`).
    covariance : bool, optional
        Also compute the first-order covariance of the normalised tensor.

    Attributes
    ----------
    n : int
        Number of features.
    inliers : ndarray of bool, shape (n,)
        All True (read-only): the ``inliers`` of every estimate.

    Raises
    ------
    ValueError
        Bad shapes or non-finite bearings.
    DegenerateGeometryError
        Fewer features than the method needs (5 or 7).
    """

    __slots__ = ("_CT", "_opts", "inliers", "n")

    def __init__(
        self,
        theta1: ArrayLike,
        theta3: ArrayLike,
        *,
        calibrated: bool = True,
        rank_tol: float = 1e-10,
        covariance: bool = False,
    ) -> None:
        t1 = np.asarray(theta1, dtype=float)
        x = _points((t1, t1, theta3), _TH, True)  # validates both views
        self.n = x.shape[1]
        self._opts = _Options(
            calibrated,
            False,
            1.0,
            0.5,
            1,
            "sampson",
            False,
            rank_tol,
            covariance,
            False,
        )
        self._opts.check(self.n)
        basis = NULL_K if calibrated else np.eye(8)
        K = basis.reshape(2, 2, 2, basis.shape[1])  # (i, j, k, unknown)
        C = np.einsum("ni,nk,ijkc->jnc", x[0], x[2], K)  # (2, n, unknowns)
        self._CT = np.ascontiguousarray(C.transpose(0, 2, 1))  # (2, unknowns, n)
        self._CT.setflags(write=False)
        self.inliers = np.ones(self.n, dtype=bool)
        self.inliers.setflags(write=False)

    @property
    def contractions(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(C1, C2)``, each (n, unknowns): views 1 and 3 contracted with the basis."""
        return self._CT[0].T, self._CT[1].T

    def estimate(self, theta2: NDArray[np.float64]) -> TensorEstimate:
        """Estimate the tensor from the current bearings ``theta2`` (n,), rad.

        Parameters
        ----------
        theta2 : ndarray, shape (n,)
            Bearings (rad) of the features in camera 2, same order as the views
            given at construction.

        Returns
        -------
        TensorEstimate
            As :func:`~tt1d_ctrl.geometry.estimation.estimate_tensor` with
            ``residuals=False``: unit-norm tensor, singular values, dimension,
            degeneracy, and the covariance if asked for.

        Raises
        ------
        ValueError
            If ``theta2`` is not a finite array of shape (n,).
        """
        return _result(self.fit(theta2), self.inliers, None, self._opts, 0)

    def fit(self, theta2: NDArray[np.float64]) -> _Fit:
        """The least-squares fit behind :meth:`estimate` (package-internal, lean).

        Parameters
        ----------
        theta2 : ndarray, shape (n,)
            Bearings (rad) of the features in camera 2.

        Returns
        -------
        _Fit
            Unit tensor ``T`` (sign fixed), singular values ``s``, dimension,
            degeneracy, ``vt`` and the covariance ``cov`` of ``N`` (meaningful when
            the dimension is 1).

        Raises
        ------
        ValueError
            If ``theta2`` is not a finite array of shape (n,).
        """
        return self.fit_rows(self.rows(theta2))

    def fit_rows(self, M: NDArray[np.float64]) -> _Fit:
        """:meth:`fit` of the system ``M`` of :meth:`rows` (built by the caller).

        Parameters
        ----------
        M : ndarray, shape (n, 6) or (n, 8)
            The rows of the current bearings, e.g. one run's block of the rows the
            batched simulator builds for all its runs at once.

        Returns
        -------
        _Fit
            As :meth:`fit`.
        """
        o = self._opts
        return _fit_system(M, o.calibrated, o.rank_tol, o.covariance)

    def rows(self, theta2: NDArray[np.float64]) -> NDArray[np.float64]:
        """The system ``M`` (n, unknowns) of the current bearings ``theta2`` (n,), rad.

        Parameters
        ----------
        theta2 : ndarray, shape (n,)
            Bearings (rad) of the features in camera 2.

        Returns
        -------
        ndarray, shape (n, 6) or (n, 8)
            ``A Nk`` (calibrated) or ``A`` (:func:`design_rows`), in Fortran order
            (LAPACK takes it without a copy).

        Raises
        ------
        ValueError
            If ``theta2`` is not a finite array of shape (n,).
        """
        if theta2.shape != (self.n,) or not math.isfinite(float(theta2.sum())):
            raise ValueError(
                f"theta2 must be a finite array of shape ({self.n},) (rad), got "
                f"shape {np.shape(theta2)}"
            )
        return design_rows(theta2, self._CT[0], self._CT[1])


def design_rows(
    theta2: NDArray[np.float64], C1T: NDArray[np.float64], C2T: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The rows of the current bearings: ``M = sin(theta2) C1 + cos(theta2) C2``.

    Row by row, the current point being ``(sin theta2, cos theta2)`` (theory §1), with
    ``C1``, ``C2`` the contractions of views 1 and 3 (module docstring). Batched
    alike: the batched simulator builds all its runs' rows in one call.

    Parameters
    ----------
    theta2 : ndarray, shape (..., n)
        Current bearings (rad).
    C1T, C2T : ndarray, shape (..., k, n)
        The contractions, transposed.

    Returns
    -------
    ndarray, shape (..., n, k)
        The systems, each in Fortran order (LAPACK takes them without a copy).
    """
    s, c = np.sin(theta2)[..., None, :], np.cos(theta2)[..., None, :]
    return np.swapaxes(s * C1T + c * C2T, -1, -2)
