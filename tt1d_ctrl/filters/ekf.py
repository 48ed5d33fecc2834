"""EKF and UKF of the camera-2 pose from the 1D trifocal tensor (theory §5, §6, §9).

A typed wrapper over filterpy: immutable :class:`FilterParams`, a :class:`Belief`
returned by every step (both defined in :mod:`tt1d_ctrl.filters.filter_params` and
re-exported here); filterpy's column vectors and attribute configuration stay inside
:class:`TensorEKF`. State ``x = (x2, y2, phi2)`` (m, m, rad), camera 1 known.

* Predict: eq. (2) and F (theory §5), generated ``discrete_model``. filterpy's EKF
  predicts ``x = F x + B u``, which does not fit a nonlinear f, so ``predict_x`` (the
  hook its docstring names for that) is overridden: one evaluation at the prior x sets
  ``x = f(x, u)`` and ``F``, then filterpy forms ``P = F P F^T + Q``.
* Update: ``z = (T122, T211, T111) / T121`` with ``H_n`` (``measurement``), or the
  metric elements with eq. (11) (``measurement_metric``, for analysis), through
  filterpy's ``update(z, HJacobian, Hx, residual=...)``. Its covariance step is the
  Joseph form ``(I-KH) P (I-KH)^T + K R K^T`` (checked in filterpy 2.0.0
  ``kalman/EKF.py``). z holds no angles, so its residual is a plain difference; the
  state heading is wrapped by :func:`~tt1d_ctrl.conventions.wrap_angle` after each step.
* UKF: ``UnscentedKalmanFilter`` with ``MerweScaledSigmaPoints``, a heading-wrapping
  state residual and a circular mean of the heading; its covariance step is the usual
  ``P - K S K^T`` (no H, hence no Joseph form).
* Each filter owns :class:`~tt1d_ctrl.functions.Evaluator` instances: no symbolic work
  and no CasADi allocation per step.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
from filterpy.kalman import (
    ExtendedKalmanFilter,
    MerweScaledSigmaPoints,
    UnscentedKalmanFilter,
)
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.filters.filter_params import (
    Belief,
    FilterParams,
    PredictUpdate,
    _array,
    _covariance,
    gated_update,
)
from tt1d_ctrl.functions import Evaluator, evaluate
from tt1d_ctrl.geometry.recovery import PosePrior, recover_poses

__all__ = ["Belief", "FilterParams", "TensorEKF", "initial_belief_from_tensor"]

Array = NDArray[np.float64]


class _EKF(ExtendedKalmanFilter):
    """filterpy's EKF whose state prediction is the generated nonlinear f."""

    def __init__(self, model: Evaluator) -> None:
        super().__init__(dim_x=3, dim_z=3, dim_u=2)
        self.model = model

    def predict_x(self, u: Any = 0) -> None:
        """Set ``x = f(x, u)`` and ``F = df/dx`` at the prior x (used by predict)."""
        self.model.inputs[0][:] = self.x[:, 0]
        self.model.inputs[1][:] = u
        x_next, F, _ = self.model.run()
        self.F[...] = F
        self.x[:, 0] = x_next


def _residual_x(a: Array, b: Array) -> Array:
    d = np.subtract(a, b)
    d[2] = wrap_angle(d[2])
    return d


def _circular_mean(sigmas: Array, Wm: Array) -> Array:
    m = Wm @ sigmas
    m[2] = np.arctan2(Wm @ np.sin(sigmas[:, 2]), Wm @ np.cos(sigmas[:, 2]))
    return m


class TensorEKF(PredictUpdate):
    """EKF or UKF of the camera-2 pose from normalised tensor elements.

    Parameters
    ----------
    params : FilterParams
        Model, noise and filter kind.
    x0 : array_like, shape (3,)
        Initial mean ``(x2, y2, phi2)`` (m, m, rad).
    P0 : array_like, shape (3, 3)
        Initial covariance, symmetric positive definite.
    """

    def __init__(self, params: FilterParams, x0: ArrayLike, P0: ArrayLike) -> None:
        self.params = params
        x = np.array(_array("x0", x0, (3,)))
        x[2] = wrap_angle(x[2])
        P = np.array(_covariance("P0", P0, definite=True))
        self._f = Evaluator("discrete_model")
        self._f.inputs[2][...], self._f.inputs[3][...] = params.Ts, params.ell
        self._h = Evaluator("measurement_metric" if params.metric else "measurement")
        self._h.inputs[1][:] = params.c1
        kf: Any
        if params.kind == "ekf":
            kf = _EKF(self._f)
            kf.x = x.reshape(3, 1)
        else:
            alpha, beta, kappa = params.sigma_points
            points = MerweScaledSigmaPoints(3, alpha, beta, kappa, subtract=_residual_x)
            kf = UnscentedKalmanFilter(
                dim_x=3, dim_z=3, dt=params.Ts, hx=self._hz, fx=self._fx,
                points=points, x_mean_fn=_circular_mean, residual_x=_residual_x,
            )  # fmt: skip
            kf.x = x
        kf.P, kf.Q, kf.R = P, np.array(params.Q), np.array(params.R)
        self._kf = kf
        self._belief = Belief(x=x.copy(), P=P.copy())

    # Generated functions in filterpy's calling conventions (x is (3,) or (3, 1)).
    def _fx(self, x: Array, dt: float, u: Array) -> Array:
        self._f.inputs[0][:], self._f.inputs[1][:] = x, u
        return self._f.run()[0]  # a view: filterpy copies it into sigmas_f

    def _hz(self, x: Array, i: int = 0) -> Array:
        self._h.inputs[0][:] = x.ravel()
        return self._h.run()[i].copy()  # copies: the next evaluation overwrites

    def _x(self) -> Array:
        return self._kf.x.ravel()

    def _wrap(self) -> None:
        self._kf.x[2] = wrap_angle(self._kf.x[2])

    @property
    def belief(self) -> Belief:
        """The belief after the last step (or the initial one)."""
        return self._belief

    def predict(self, u: ArrayLike) -> Belief:
        """Propagate the belief through eq. (2) for one period ``Ts``.

        Parameters
        ----------
        u : array_like, shape (2,)
            Command ``(v, omega)`` (m/s, rad/s) held over the period.

        Returns
        -------
        Belief
            The prior, with ``updated=False`` and no innovation.
        """
        self._kf.predict(u=_array("u", u, (2,)))  # EKF: predict_x(u); UKF: fx(.., u)
        self._wrap()
        self._belief = Belief(x=self._x().copy(), P=np.array(self._kf.P))
        return self._belief

    def update(self, z: ArrayLike | None, R: ArrayLike | None = None) -> Belief:
        """Correct the belief with one measurement.

        Parameters
        ----------
        z : array_like, shape (3,), or None
            ``(T122, T211, T111) / T121`` (or the metric elements if
            ``params.metric``); None when no tensor was estimated this step.
        R : array_like, shape (3, 3), optional
            Measurement noise covariance of this z (e.g. estimated with the tensor);
            ``params.R`` when omitted.

        Returns
        -------
        Belief
            The posterior, or the prior with ``updated=False`` if z is None or its NIS
            exceeds ``params.gate_nis`` (the innovation and NIS are still reported).
        """
        if z is None:
            self._belief = Belief(x=self._x().copy(), P=np.array(self._kf.P))
            return self._belief
        z = _array("z", z, (3,))
        kf = self._kf
        Rz = None if R is None else np.array(_covariance("R", R, definite=True))
        if self.params.kind == "ekf":
            H, hx = partial(self._hz, i=1), lambda x: self._hz(x).reshape(3, 1)

            def update() -> None:
                kf.update(z.reshape(3, 1), H, hx, R=Rz, residual=np.subtract)
        else:

            def update() -> None:
                kf.update(z, R=Rz)

        y, S, nis, ll, gated = gated_update(kf, update, self.params.gate_nis)
        if not gated:
            self._wrap()
        self._belief = Belief(
            self._x().copy(), np.array(kf.P), y, S, nis, ll, not gated
        )
        return self._belief

    @property
    def mean(self) -> NDArray[np.float64]:
        """The current mean (3,) (m, m, rad), that of :attr:`belief`."""
        return self._belief.x

    @property
    def covariance(self) -> NDArray[np.float64]:
        """The current covariance (3, 3), that of :attr:`belief`."""
        return self._belief.P

    def step(
        self, u: ArrayLike, z: ArrayLike | None, R: ArrayLike | None = None
    ) -> Belief:
        """One period: :meth:`predict` with ``u``, then :meth:`update` with ``z``.

        Parameters
        ----------
        u : array_like, shape (2,)
            Command ``(v, omega)`` (m/s, rad/s) held over the period.
        z : array_like, shape (3,), or None
            The measurement at the end of the period (see :meth:`update`).
        R : array_like, shape (3, 3), optional
            Its noise covariance; ``params.R`` when omitted.

        Returns
        -------
        Belief
            As :meth:`update`.
        """
        self.predict(u)
        return self.update(z, R)


def initial_belief_from_tensor(
    N: ArrayLike,
    c1_prior: ArrayLike,
    R: ArrayLike,
    *,
    theta: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    phi2_hint: float | None = None,
) -> Belief:
    """Initial belief of the camera-2 pose from one tensor by pose recovery (theory §9).

    The metric scale is ``|C1| = hypot(x1, y1)`` of ``c1_prior``, and the candidate
    whose camera 1 is closest to ``c1_prior`` resolves the two-fold root ambiguity.
    N fixes phi2 only modulo pi (``phi2 + pi`` gives ``-T``, the same N): bearings
    (cheirality) or a rough ``phi2_hint`` settle it.

    Parameters
    ----------
    N : array_like, shape (8,)
        Tensor in the package order, any scale and sign (normally ``T / T121``).
    c1_prior : array_like, shape (3,)
        Pose ``(x1, y1, phi1)`` of camera 1 (m, m, rad), as used by the filter.
    R : array_like, shape (3, 3)
        Covariance of this tensor's ``(T122, T211, T111) / T121``; P0 is the inverse
        information ``(H_n^T R^-1 H_n)^-1`` at the recovered pose (first order).
    theta : tuple of 3 array_like, shape (n,), optional
        Bearings (rad) in cameras 1, 2, 3 the tensor was estimated from.
    phi2_hint : float, optional
        Rough heading (rad) of camera 2; only its half-plane matters.

    Returns
    -------
    Belief
        ``x0 = (x2, y2, phi2)`` in the unit of ``c1_prior`` and ``P0``.

    Raises
    ------
    ValueError
        Bad shapes, non-finite values, or neither ``theta`` nor ``phi2_hint``.
    DegenerateGeometryError
        Camera 2 at camera 1 (theory E13), a camera at the target position, or
        a singular measurement Jacobian (e.g. ``T121 = 0``).
    """
    N = _array("N", N, (8,))
    c1 = _array("c1_prior", c1_prior, (3,))
    R = _covariance("R", R, definite=True)
    if theta is None and phi2_hint is None:
        raise ValueError("phi2 is known only modulo pi: give theta or phi2_hint")
    distance = float(np.hypot(c1[0], c1[1]))
    if distance == 0.0:
        raise DegenerateGeometryError("c1_prior at the target position: no scale")
    rec = recover_poses(N, *(theta or ()), prior=PosePrior(c1=c1))
    x0 = rec.scaled(c1_distance=distance).pose2
    if theta is None and abs(float(wrap_angle(x0[2] - phi2_hint))) > np.pi / 2:
        x0[2] = wrap_angle(x0[2] + np.pi)  # same N: the half-plane of the hint
    _, H = evaluate("measurement", x0, c1)
    info = H.T @ np.linalg.solve(R, H)
    if not np.isfinite(info).all() or np.linalg.cond(info) > 1e12:
        raise DegenerateGeometryError(f"measurement Jacobian singular at {x0}")
    P0 = np.linalg.inv(info)
    return Belief(x=x0, P=0.5 * (P0 + P0.T))
