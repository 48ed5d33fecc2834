"""The measurement path: the tensor estimated from bearing triplets, every step.

Part of the runtime controller (:mod:`tt1d_ctrl.runtime.estimator`): its bearings come
from a robot's camera, or in simulation from the ideal sensor or rendered images.
:class:`TensorMeter` turns bearing
triplets into the normalised tensor ``N = T / T121`` at every step (calibrated
5-point method; RANSAC when outliers are configured) and says whether the estimate
is *determined*: its null space must be one-dimensional, i.e. the two smallest
singular values must differ by the factor ``min_gap``. It is not when camera 2 is at
camera 1 (theory §8, E13), which is where the run starts when camera 1 is the initial
view. Nothing here sees a pose.

With outliers (``params.outlier_fraction > 0``) RANSAC alone is not enough where the
geometry is degenerate: at camera 1 and near the target every member of a 2-D family
fits the true correspondences, and RANSAC picks the member that also fits a few
wrong ones, whose singular values then look determined. So, once a tensor is known,
the inliers are those that fit the last determined tensor (the robot moves little
between steps) and the estimate is the least-squares one on them, degenerate where
the geometry is, as without outliers; and a RANSAC estimate counts as determined only
away from the two degenerate families (:func:`near_degenerate`) and when the next
frame's RANSAC estimate agrees with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import I121
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.geometry.estimation import (
    TensorEstimate,
    estimate_tensor,
    transfer_errors,
)
from tt1d_ctrl.geometry.fixed_views import FixedViewsEstimator
from tt1d_ctrl.geometry.kernels import ANTISYM, XI_FORMS
from tt1d_ctrl.runtime.sensor_params import SensorParams

__all__ = [
    "AGREEMENT",
    "DEGENERACY_MARGIN",
    "T121_ZERO",
    "CurrentFit",
    "TensorMeasurement",
    "TensorMeter",
    "determination_function",
    "near_degenerate",
]

#: The message of a determined estimate that cannot be normalised.
T121_ZERO = "estimated T121 = 0: cannot normalise"


@cache
def determination_function(k: int) -> ca.Function:
    """``determination(T, s, min_gap) -> (N, gap, determined, degenerate)``.

    The rule of :class:`TensorMeter`: the estimate ``T`` (8,) is *determined* when
    the ratio ``gap`` of its two smallest singular values (``s``, (k,), descending;
    the smallest floored at ``1e-15 s[0]``) is at least ``min_gap``; ``N = T / T121``
    (0 where ``degenerate``, ``|T121| < 1e-9``: a unit ``T`` cannot be normalised).
    Flags are 0 or 1.
    """
    T, s, min_gap = ca.SX.sym("T", 8), ca.SX.sym("s", k), ca.SX.sym("min_gap")
    gap = s[k - 2] / ca.fmax(s[k - 1], 1e-15 * s[0])
    degenerate = ca.fabs(T[I121]) < 1e-9
    N = ca.if_else(degenerate, ca.DM.zeros(8), T / T[I121])
    return ca.Function(
        "determination", [T, s, min_gap], [N, gap, gap >= min_gap, degenerate],
        ["T", "s", "min_gap"], ["N", "gap", "determined", "degenerate"],
    )  # fmt: skip


#: A RANSAC estimate within this distance (relative to |T|) of a degenerate family
#: is not trusted: its part symmetric in (i, j) (zero when camera 2 is at camera 1)
#: or its xi forms (zero at the target). Along the paper's runs both grow like
#: 0.5-0.6 x the distance in metres (camera 1 1.46 m from the target): 0.02 is about
#: 3-4 cm from camera 1 or from the target.
DEGENERACY_MARGIN = 0.02
#: Two unit RANSAC estimates of consecutive frames agree when ``|T . T'|`` is at
#: least this: the robot moves centimetres between frames, while RANSAC's choices
#: among near-degenerate solutions change with the wrong triplets it happens to fit.
AGREEMENT = 0.99


def near_degenerate(T: NDArray[np.float64]) -> bool:
    """Whether ``T`` (8,) lies within :data:`DEGENERACY_MARGIN` of a degenerate family.

    Where camera 2 is at camera 1 every tensor antisymmetric in (i, j) fits the true
    correspondences; where it is at the target every tensor with ``xi = 0`` does
    (theory §8). RANSAC then picks the member that also fits a few wrong triplets, and
    its singular values look determined.

    Parameters
    ----------
    T : ndarray, shape (8,)
        A tensor, any scale and sign.

    Returns
    -------
    bool
        True when the symmetric part or the xi forms of ``T / |T|`` have a norm below
        the margin.
    """
    u = T / np.sqrt(T @ T)
    symmetric = u - ANTISYM @ (ANTISYM.T @ u)
    return bool(
        min(np.sqrt(symmetric @ symmetric), np.linalg.norm(XI_FORMS @ u))
        < DEGENERACY_MARGIN
    )


@dataclass(frozen=True, slots=True)
class TensorMeasurement:
    """One normalised tensor measurement.

    ``N`` (8,) normalised tensor (``T / T121``); ``determined``: the estimate has a
    one-dimensional null space (``gap >= min_gap``); ``gap``: ratio of the two smallest
    singular values; ``n_used``: triplets used (inliers for RANSAC);
    ``t121_crossed``: the normalising element has changed sign since the first
    determined measurement, so ``N`` has jumped through infinity (theory §2: the
    normalisation breaks down where T121 = 0); ``cov`` (8, 8): first-order covariance
    of ``N`` from the fit's residuals, when the meter was asked for it.
    """

    N: NDArray[np.float64]
    determined: bool
    gap: float
    n_used: int
    t121_crossed: bool = False
    cov: NDArray[np.float64] | None = None


@dataclass(frozen=True, slots=True)
class CurrentFit:
    """One current view's fit against the fixed views, made by the caller.

    The batched simulator (:mod:`tt1d_ctrl.sim.batch`) fits the views of all its
    runs at once, with the very functions :meth:`TensorMeter.estimate_current` uses
    for one: ``T`` (8,) the unit null vector, sign fixed (a fresh array: the meter
    keeps it); ``N`` (8,), ``gap``, ``determined`` and ``degenerate`` what
    :func:`determination_function` gives for it and its singular values.
    """

    T: NDArray[np.float64]
    N: NDArray[np.float64]
    gap: float
    determined: bool
    degenerate: bool


class TensorMeter:
    """Normalised tensor from bearing triplets, every step.

    Parameters
    ----------
    params : SensorParams
        Mode ("estimated" or "analytic"), RANSAC threshold, ``min_gap``.
    seed : int
        Seed of the RANSAC sampling.
    covariance : bool
        Also estimate the covariance of ``N`` (for the EKF's measurement noise).
    """

    def __init__(
        self,
        params: SensorParams,
        seed: int = 0,
        covariance: bool = False,
    ) -> None:
        self.params = params
        self.covariance = covariance
        self._rng = np.random.default_rng(seed)
        self._fixed: FixedViewsEstimator | None = None
        self._decide = Evaluator(determination_function(6))
        self._decide.inputs[2][...] = params.min_gap
        self._last: NDArray[np.float64] | None = None  # last determined T, sign-tracked
        self._sign = 0.0  # sign of T121 in the first determined measurement
        self._candidate: NDArray[np.float64] | None = None  # last RANSAC estimate

    def _crossed(self, T: NDArray[np.float64]) -> bool:
        """Track the sign of T121 along the run; True once it differs from the start.

        An estimate's overall sign is arbitrary; consecutive estimates are aligned
        with each other (their dot product is positive when the pose moves little
        between steps), so the sign of the aligned T121 follows the metric one.
        """
        unit = T  # unit norm (the estimates are; analytic() normalises)
        if self._last is None:
            self._sign = -1.0 if unit[I121] < 0 else 1.0
        elif float(unit @ self._last) < 0:
            unit = -unit
        self._last = unit
        t121 = float(unit[I121])
        return t121 * self._sign < 0

    def exact(self, T: NDArray[np.float64]) -> TensorMeasurement:
        """The measurement of an exact tensor (the simulator's analysis mode).

        Parameters
        ----------
        T : ndarray, shape (8,)
            A tensor of exact (noise-free) views, any scale.

        Returns
        -------
        TensorMeasurement
            ``N = T / T121``, ``determined`` True, ``gap`` infinite, ``n_used`` 0;
            ``t121_crossed`` tracked along the calls.

        Raises
        ------
        DegenerateGeometryError
            If ``T121`` vanishes (the normalisation is undefined).
        """
        if abs(T[I121]) < 1e-12 * max(1.0, float(np.abs(T).max())):
            raise DegenerateGeometryError("T121 = 0: the normalisation is undefined")
        crossed = self._crossed(T / np.sqrt(T @ T))
        return TensorMeasurement(T / T[I121], True, np.inf, 0, crossed)

    def estimate(
        self,
        theta1: NDArray[np.float64],
        theta2: NDArray[np.float64],
        theta3: NDArray[np.float64],
    ) -> TensorMeasurement:
        """Estimate ``N`` from bearing triplets (rad), flagging an undetermined one.

        Calibrated 5-point estimate
        (:func:`~tt1d_ctrl.geometry.estimation.estimate_tensor`); with
        ``params.outlier_fraction > 0``, on the triplets the last determined tensor
        accepts, or with RANSAC (see the module docstring).

        Parameters
        ----------
        theta1, theta2, theta3 : ndarray, shape (m,)
            Bearings (rad) of the same points in cameras 1, 2 (current) and 3.

        Returns
        -------
        TensorMeasurement
            ``determined`` when the two smallest singular values differ by at least
            ``params.min_gap``; an undetermined estimate with ``T121 = 0`` has
            ``N = 0``. ``cov`` only when determined and the meter was built with
            ``covariance=True``.

        Raises
        ------
        DegenerateGeometryError
            If fewer than 5 triplets are given, or a determined estimate has
            ``T121 = 0``.
        """
        p = self.params
        if theta1.shape[0] < 5:
            raise DegenerateGeometryError(
                f"only {theta1.shape[0]} bearing triplets survive; the calibrated "
                "estimate needs at least 5"
            )
        if p.outlier_fraction > 0:
            return self._estimate_robust(theta1, theta2, theta3)
        est = estimate_tensor(
            theta1, theta2, theta3, covariance=self.covariance, residuals=False
        )
        return self._measurement(est)

    def _estimate_robust(
        self,
        theta1: NDArray[np.float64],
        theta2: NDArray[np.float64],
        theta3: NDArray[np.float64],
    ) -> TensorMeasurement:
        """With outliers: gate on the last determined tensor, else RANSAC.

        The gate keeps the triplets whose Sampson bearing error under the last
        determined tensor is below ``params.ransac_threshold`` and fits them by least
        squares; it is used while at least half of the expected inliers (and 5)
        pass. Otherwise RANSAC, whose estimate is determined only away from a
        degenerate configuration (:func:`near_degenerate`) and when it agrees
        (:data:`AGREEMENT`) with the RANSAC estimate of the frame before.
        """
        p = self.params
        views = (theta1, theta2, theta3)
        if self._last is not None:
            err = transfer_errors(self._last, *views, kind="sampson")
            gate = err < p.ransac_threshold
            if gate.sum() >= max(5.0, 0.5 * (1.0 - p.outlier_fraction) * gate.size):
                self._candidate = None
                est = estimate_tensor(
                    *(v[gate] for v in views),
                    covariance=self.covariance,
                    residuals=False,
                )
                return self._measurement(est)
        est = estimate_tensor(
            *views,
            ransac=True,
            threshold=p.ransac_threshold,
            rng=self._rng,
            covariance=self.covariance,
            residuals=False,
        )
        previous, self._candidate = self._candidate, est.T
        agrees = previous is not None and abs(float(est.T @ previous)) >= AGREEMENT
        return self._measurement(est, veto=near_degenerate(est.T) or not agrees)

    @property
    def fixed_views(self) -> FixedViewsEstimator | None:
        """The estimator of :meth:`fix_views`, or None before it is called."""
        return self._fixed

    def fix_views(
        self, theta1: NDArray[np.float64], theta3: NDArray[np.float64]
    ) -> None:
        """Fix the bearings of cameras 1 and 3 for :meth:`estimate_current`.

        For a sensor whose every landmark is seen in every view (no outliers, no
        dropped points): the estimate is then that of :meth:`estimate` on the same
        triplets, computed with
        :class:`~tt1d_ctrl.geometry.fixed_views.FixedViewsEstimator`.

        Parameters
        ----------
        theta1, theta3 : ndarray, shape (n,)
            Bearings (rad) of the landmarks in camera 1 and camera 3.

        Raises
        ------
        DegenerateGeometryError
            If fewer than 5 landmarks are given.
        """
        self._fixed = FixedViewsEstimator(theta1, theta3, covariance=self.covariance)

    def estimate_current(
        self,
        theta2: NDArray[np.float64],
        rows: NDArray[np.float64] | None = None,
        fit: CurrentFit | None = None,
    ) -> TensorMeasurement:
        """:meth:`estimate` from the current bearings, views 1 and 3 fixed before.

        Parameters
        ----------
        theta2 : ndarray, shape (n,)
            Bearings (rad) of the landmarks in camera 2, in the order given to
            :meth:`fix_views`.
        rows : ndarray, shape (n, 6), optional
            The design rows of ``theta2``
            (:meth:`~tt1d_ctrl.geometry.fixed_views.FixedViewsEstimator.rows`), when
            the caller built them (the batched simulator); built here otherwise.
        fit : CurrentFit, optional
            The fit of ``theta2`` itself, when the caller made it (the batched
            simulator); only for a meter without covariance.

        Returns
        -------
        TensorMeasurement
            As :meth:`estimate`.

        Raises
        ------
        RuntimeError
            If :meth:`fix_views` was not called.
        """
        fixed = self._fixed
        if fixed is None:
            raise RuntimeError("TensorMeter.fix_views() must be called first")
        if fit is not None:
            if self.covariance:
                raise ValueError("a CurrentFit has no covariance; give the rows")
            f = fit
            return self._conclude(
                f.T, f.N, f.gap, f.determined, f.degenerate, None, fixed.n
            )
        # no TensorEstimate: the loop needs only these
        lsq = fixed.fit(theta2) if rows is None else fixed.fit_rows(rows)
        cov = lsq.cov if lsq.dim == 1 else None  # None unless asked for
        return self._measure(lsq.T, lsq.s, cov, fixed.n)

    def _measurement(
        self, est: TensorEstimate, veto: bool = False
    ) -> TensorMeasurement:
        """The measurement of an estimate: determined (unless vetoed), normalised."""
        n_used = int(est.inliers.sum())
        return self._measure(est.T, est.singular_values, est.covariance, n_used, veto)

    def _measure(
        self,
        T: NDArray[np.float64],
        sv: NDArray[np.float64],
        cov: NDArray[np.float64] | None,
        n_used: int,
        veto: bool = False,
    ) -> TensorMeasurement:
        """The measurement of a unit tensor ``T`` with singular values ``sv``.

        ``veto`` makes it undetermined whatever the gap.
        """
        ev = self._decide
        ev.inputs[0][...], ev.inputs[1][...] = T, sv
        N, gap, determined, degenerate = ev.run()
        return self._conclude(
            T, N, float(gap[0]), bool(determined[0]), bool(degenerate[0]), cov,
            n_used, veto,
        )  # fmt: skip

    def _conclude(
        self,
        T: NDArray[np.float64],
        N: NDArray[np.float64],
        gap: float,
        determined: bool,
        degenerate: bool,
        cov: NDArray[np.float64] | None,
        n_used: int,
        veto: bool = False,
    ) -> TensorMeasurement:
        """The measurement from the determination of ``T`` (``N`` is copied)."""
        is_determined = determined and not veto
        if degenerate:
            if is_determined:
                raise DegenerateGeometryError(T121_ZERO)
            return TensorMeasurement(np.zeros(8), False, gap, n_used)
        crossed = self._crossed(T) if is_determined else False
        cov = cov if is_determined else None
        return TensorMeasurement(N.copy(), is_determined, gap, n_used, crossed, cov)
