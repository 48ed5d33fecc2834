"""EKF of camera 2's pose together with camera 1's, correlated at the start.

Camera 1 is the start view (theory E13): its pose is the robot's start, which the
filter only knows through its prior. :class:`~tt1d_ctrl.filters.ekf.TensorEKF` takes
camera 1's pose as exactly the prior mean, so a prior wrong by one of its own sigmas
makes the filter overconfident (mean NEES in the hundreds): the error of camera 1 is
the error of the initial state, fully correlated with it, and it never shrinks.

Here camera 1's pose is part of the state, ``X = (x2, y2, phi2, x1, y1, phi1)``:

* at ``t = 0`` both halves are the prior mean and their covariance is
  ``[[P0, P0], [P0, P0]]`` (camera 2 *is* camera 1);
* predict: camera 2 moves by eq. (2) (generated ``discrete_model``), camera 1 is
  constant; process noise on camera 2 only;
* update: ``z = (T122, T211, T111) / T121`` with the Jacobians in both poses
  (generated ``measurement_camera1``), through filterpy's EKF (Joseph form).

The belief reported is camera 2's block (the interface of ``TensorEKF``); camera 1's
estimate is :attr:`AugmentedEKF.camera1`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.filters.filter_params import (
    Belief,
    FilterParams,
    PredictUpdate,
    _array,
    _covariance,
    gated_update,
)
from tt1d_ctrl.functions import Evaluator

__all__ = ["AugmentedEKF"]

Array = NDArray[np.float64]
_HEADINGS = (2, 5)


class _JointEKF(ExtendedKalmanFilter):
    """filterpy's EKF whose prediction moves camera 2 only."""

    def __init__(self, model: Evaluator) -> None:
        super().__init__(dim_x=6, dim_z=3, dim_u=2)
        self.model = model

    def predict_x(self, u: Any = 0) -> None:
        """``x2 = f(x2, u)``, camera 1 constant; ``F = diag(df/dx2, I)``."""
        self.model.inputs[0][:] = self.x[:3, 0]
        self.model.inputs[1][:] = u
        x_next, F, _ = self.model.run()
        self.F[...] = np.eye(6)
        self.F[:3, :3] = F
        self.x[:3, 0] = x_next


class AugmentedEKF(PredictUpdate):
    """EKF of camera 2's and camera 1's poses from normalised tensor elements.

    Parameters
    ----------
    params : FilterParams
        Model, noise and gate (``kind`` must be ``"ekf"``, ``metric`` False);
        ``params.c1`` is ignored: camera 1 starts at ``x0``.
    x0 : array_like, shape (3,)
        Prior mean of the start pose, camera 1 = camera 2 (m, m, rad).
    P0 : array_like, shape (3, 3)
        Its covariance, symmetric positive definite.

    Attributes
    ----------
    camera1 : ndarray, shape (3,)
        The current estimate of camera 1's pose (m, m, rad).
    camera1_covariance : ndarray, shape (3, 3)
        Its covariance.
    """

    def __init__(self, params: FilterParams, x0: ArrayLike, P0: ArrayLike) -> None:
        if params.kind != "ekf" or params.metric:
            raise ValueError(
                "AugmentedEKF needs FilterParams.kind = 'ekf' and metric = False, got "
                f"kind = {params.kind!r}, metric = {params.metric}"
            )
        self.params = params
        x = np.array(_array("x0", x0, (3,)))
        x[2] = wrap_angle(x[2])
        P = np.array(_covariance("P0", P0, definite=True))
        self._f = Evaluator("discrete_model")
        self._f.inputs[2][...], self._f.inputs[3][...] = params.Ts, params.ell
        self._h = Evaluator("measurement_camera1")
        kf = _JointEKF(self._f)
        kf.x = np.concatenate([x, x]).reshape(6, 1)
        kf.P = np.block([[P, P], [P, P]])  # camera 2 is camera 1 at the start
        kf.Q = np.zeros((6, 6))
        kf.Q[:3, :3] = params.Q
        kf.R = np.array(params.R)
        self._kf = kf
        self._belief = Belief(x=x.copy(), P=P.copy())

    def _hx(self, X: Array) -> Array:
        self._h.inputs[0][:], self._h.inputs[1][:] = X[:3, 0], X[3:, 0]
        return self._h.run()[0].reshape(3, 1).copy()

    def _H(self, X: Array) -> Array:
        self._h.inputs[0][:], self._h.inputs[1][:] = X[:3, 0], X[3:, 0]
        _, H, H1 = self._h.run()
        return np.hstack([H, H1])

    def _wrap(self) -> None:
        for i in _HEADINGS:
            self._kf.x[i] = wrap_angle(self._kf.x[i])

    def _camera2_belief(self, **extra: Any) -> Belief:
        return Belief(self._kf.x[:3, 0].copy(), np.array(self._kf.P[:3, :3]), **extra)

    @property
    def belief(self) -> Belief:
        """Camera 2's belief after the last step (or the initial one)."""
        return self._belief

    @property
    def mean(self) -> Array:
        """Camera 2's current mean (3,) (m, m, rad)."""
        return self._belief.x

    @property
    def covariance(self) -> Array:
        """Camera 2's current covariance (3, 3)."""
        return self._belief.P

    @property
    def camera1(self) -> Array:
        """Camera 1's current mean (3,) (m, m, rad)."""
        return self._kf.x[3:, 0].copy()

    @property
    def camera1_covariance(self) -> Array:
        """Camera 1's current covariance (3, 3)."""
        return np.array(self._kf.P[3:, 3:])

    def predict(self, u: ArrayLike) -> Belief:
        """Move camera 2 by eq. (2) for one period ``Ts``; camera 1 stays.

        Parameters
        ----------
        u : array_like, shape (2,)
            Command ``(v, omega)`` (m/s, rad/s) held over the period.

        Returns
        -------
        Belief
            Camera 2's prior.
        """
        self._kf.predict(u=_array("u", u, (2,)))
        self._wrap()
        self._belief = self._camera2_belief()
        return self._belief

    def update(self, z: ArrayLike | None, R: ArrayLike | None = None) -> Belief:
        """Correct both poses with one measurement.

        Parameters
        ----------
        z : array_like, shape (3,), or None
            ``(T122, T211, T111) / T121``; None when no tensor was estimated.
        R : array_like, shape (3, 3), optional
            Its noise covariance; ``params.R`` when omitted.

        Returns
        -------
        Belief
            Camera 2's posterior, or its prior if z is None or gated by
            ``params.gate_nis`` (the innovation and NIS are still reported).
        """
        if z is None:
            self._belief = self._camera2_belief()
            return self._belief
        z = _array("z", z, (3,))
        kf = self._kf
        Rz = None if R is None else np.array(_covariance("R", R, definite=True))

        def update() -> None:
            kf.update(z.reshape(3, 1), self._H, self._hx, R=Rz, residual=np.subtract)

        y, S, nis, ll, gated = gated_update(kf, update, self.params.gate_nis)
        if not gated:
            self._wrap()
        self._belief = self._camera2_belief(
            innovation=y, S=S, nis=nis, log_likelihood=ll, updated=not gated
        )
        return self._belief
