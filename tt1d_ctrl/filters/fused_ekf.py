"""An EKF whose predict and update steps are each one fused CasADi function.

The filter of the position-based scheme is :class:`tt1d_ctrl.filters.ekf.TensorEKF`,
built on filterpy. Its per-step cost (about 50 µs for predict + update, mostly NumPy and
Python overhead on 3x3 matrices) dominates the control loop. :class:`FusedEKF` runs
the same equations — predict with the generated eq. (2) and F, update with the
generated normalised measurement and H_n, Joseph-form covariance — composed once into
two CasADi functions evaluated through preallocated buffers (a few µs per step).
It is tested against TensorEKF to round-off, so filterpy stays the reference.
"""

from __future__ import annotations

import math
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.filters.ekf import Belief, FilterParams, _array, _covariance
from tt1d_ctrl.functions import Evaluator, casadi_function

__all__ = ["FusedEKF", "fused_functions"]

_LOG_2PI = float(np.log(2.0 * np.pi))


@cache
def fused_functions() -> tuple[ca.Function, ca.Function]:
    """``(ekf_predict, ekf_update)`` composed from the generated model functions.

    ``ekf_predict(x, P, u, Q, Ts, ell) -> (x_pred, P_pred)`` and
    ``ekf_update(x, P, z, R, c1) -> (x_post, P_post, y, S, nis, logdet_S)``.
    """
    f = casadi_function("discrete_model")
    h = casadi_function("measurement")
    x, u, z, c1 = (
        ca.SX.sym(n, k) for n, k in (("x", 3), ("u", 2), ("z", 3), ("c1", 3))
    )
    P, Q, R = (ca.SX.sym(n, 3, 3) for n in ("P", "Q", "R"))
    Ts, ell = ca.SX.sym("Ts"), ca.SX.sym("ell")
    xp, F, _ = f(x, u, Ts, ell)
    Pp = F @ P @ F.T + Q
    predict = ca.Function(
        "ekf_predict", [x, P, u, Q, Ts, ell], [xp, ca.densify(Pp)],
        ["x", "P", "u", "Q", "Ts", "ell"], ["x_pred", "P_pred"],
    )  # fmt: skip
    zh, H = h(x, c1)
    y = z - zh
    S = H @ P @ H.T + R
    K = ca.solve(S, H @ P).T  # P H^T S^-1, with S and P symmetric
    ikh = ca.SX.eye(3) - K @ H
    Pu = ikh @ P @ ikh.T + K @ R @ K.T  # Joseph form
    nis = y.T @ ca.solve(S, y)
    update = ca.Function(
        "ekf_update", [x, P, z, R, c1],
        [x + K @ y, ca.densify(Pu), y, ca.densify(S), nis, ca.log(ca.det(S))],
        ["x", "P", "z", "R", "c1"], ["x_post", "P_post", "y", "S", "nis", "logdet_S"],
    )  # fmt: skip
    return predict, update


@cache
def fused_step() -> ca.Function:
    """``ekf_step``: :func:`fused_functions`' predict then update, one function.

    ``ekf_step(x, P, u, Q, Ts, ell, z, R, c1) -> (x_pred, P_pred, x_post, P_post, y,
    S, nis, logdet_S)``; the heading of ``x_pred`` is not wrapped before the update
    (the model sees it through its sine and cosine only).
    """
    predict, update = fused_functions()
    ins = [ca.SX.sym(predict.name_in(i), predict.sparsity_in(i)) for i in range(6)]
    ins += [ca.SX.sym(n, update.sparsity_in(n)) for n in ("z", "R", "c1")]
    x_pred, P_pred = predict(*ins[:6])
    outs = update(x_pred, P_pred, *ins[6:])
    names_out = ["x_pred", "P_pred"] + [update.name_out(i) for i in range(6)]
    return ca.Function(
        "ekf_step", ins, [x_pred, P_pred, *outs],
        [str(a) for a in ins], names_out,
    )  # fmt: skip


class FusedEKF:
    """The EKF of :class:`~tt1d_ctrl.filters.ekf.TensorEKF`, fused into one function.

    Parameters
    ----------
    params : FilterParams
        ``kind`` must be ``"ekf"`` and ``metric`` False.
    x0 : array_like, shape (3,)
        Initial mean (m, m, rad).
    P0 : array_like, shape (3, 3)
        Initial covariance, symmetric positive definite.
    """

    def __init__(self, params: FilterParams, x0: ArrayLike, P0: ArrayLike) -> None:
        if params.kind != "ekf" or params.metric:
            raise ValueError("FusedEKF implements the normalised EKF (kind='ekf') only")
        self.params = params
        predict, update = fused_functions()
        self._p, self._u = Evaluator(predict), Evaluator(update)
        self._s = Evaluator(fused_step())
        for ev in (self._p, self._s):
            ev.inputs[3][...] = params.Q
            ev.inputs[4][...], ev.inputs[5][...] = params.Ts, params.ell
        self._u.inputs[4][...] = self._s.inputs[8][...] = params.c1
        self.x = np.array(_array("x0", x0, (3,)))
        self.x[2] = wrap_angle(self.x[2])
        self.P = np.array(_covariance("P0", P0, definite=True))
        # The last update's outputs (views of an evaluator's buffers) and whether it
        # was applied; the Belief is built from them only when asked for.
        self._raw: tuple | None = None
        self._belief: Belief | None = Belief(self.x.copy(), self.P.copy())

    @property
    def belief(self) -> Belief:
        """The belief after the last step (or the initial one)."""
        if self._belief is None:
            raw = self._raw
            if raw is None:
                self._belief = Belief(self.x.copy(), self.P.copy())
            else:
                y, S, nis, logdet, updated = raw
                ll = -0.5 * (nis + logdet + 3 * _LOG_2PI)
                self._belief = Belief(
                    self.x.copy(), self.P.copy(), y.copy(), S.copy(), nis, ll, updated
                )
        return self._belief

    @property
    def mean(self) -> NDArray[np.float64]:
        """The current mean (3,) (m, m, rad): a view, overwritten by the next step."""
        return self.x

    @property
    def covariance(self) -> NDArray[np.float64]:
        """The current covariance (3, 3): a view, overwritten by the next step."""
        return self.P

    def predict(self, u: ArrayLike) -> Belief:
        """Propagate through eq. (2) for one period with command ``u`` (m/s, rad/s).

        Parameters
        ----------
        u : array_like, shape (2,)
            Command ``(v, omega)`` (m/s, rad/s) held over the period ``params.Ts``.

        Returns
        -------
        Belief
            The prior (heading wrapped to (-pi, pi]), with ``updated=False`` and no
            innovation.
        """
        self.advance(u, None)
        return self.belief

    def update(self, z: ArrayLike | None, R: ArrayLike | None = None) -> Belief:
        """Correct with ``z = (T122, T211, T111) / T121``; None means no measurement.

        ``R`` (3, 3), if given, is this measurement's noise covariance instead of
        ``params.R``.

        Parameters
        ----------
        z : array_like, shape (3,), or None
            ``(T122, T211, T111) / T121`` (dimensionless); None when no tensor was
            estimated this step.
        R : array_like, shape (3, 3), optional
            Measurement noise covariance of this z; ``params.R`` when omitted.

        Returns
        -------
        Belief
            The posterior (Joseph form, heading wrapped); the prior with
            ``updated=False`` if the NIS exceeds ``params.gate_nis`` (innovation,
            ``S``, NIS and log-likelihood still reported); the last belief unchanged
            if z is None.
        """
        self.advance(None, z, R)
        return self.belief

    def step(
        self, u: ArrayLike, z: ArrayLike | None, R: ArrayLike | None = None
    ) -> Belief:
        """One period: :meth:`predict` with ``u``, then :meth:`update` with ``z``.

        Both in one CasADi call (:func:`fused_step`) when ``z`` is given.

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
        self.advance(u, z, R)
        return self.belief

    def advance(
        self, u: ArrayLike | None, z: ArrayLike | None, R: ArrayLike | None = None
    ) -> float:
        """:meth:`step` without building a :class:`Belief` (the control loop's path).

        Parameters
        ----------
        u : array_like, shape (2,), or None
            Command (m/s, rad/s) to predict with; None: no prediction.
        z : array_like, shape (3,), or None
            Measurement to correct with; None: no correction.
        R : array_like, shape (3, 3), optional
            Its noise covariance; ``params.R`` when omitted.

        Returns
        -------
        float
            The NIS of the correction (applied or gated), nan without ``z``.
        """
        if z is None:
            if u is None:
                return math.nan
            ev = self._p
            ev.inputs[0][...], ev.inputs[1][...], ev.inputs[2][...] = self.x, self.P, u
            self.set_state(*ev.run())
            self._raw, self._belief = None, None
            return math.nan
        if u is None:  # inputs (x, P, z, R, c1); outputs of the update
            ev, iz, post = self._u, 2, 0
        else:  # inputs (x, P, u, Q, Ts, ell, z, R, c1); x_pred, P_pred first
            ev, iz, post = self._s, 6, 2
            ev.inputs[2][...] = u
        ev.inputs[0][...], ev.inputs[1][...] = self.x, self.P
        ev.inputs[iz][...] = z
        ev.inputs[iz + 1][...] = self.params.R if R is None else R
        out = ev.run()
        if post:
            self.set_state(out[0], out[1])
        x, P, y, S, nis, logdet = out[post:]
        nis_f = float(nis[0])
        gate = self.params.gate_nis
        updated = gate is None or nis_f <= gate
        if updated:
            self.set_state(x, P)
        self._raw, self._belief = (y, S, nis_f, float(logdet[0]), updated), None
        return nis_f

    def set_state(self, x: NDArray[np.float64], P: NDArray[np.float64]) -> None:
        """Set the mean (heading wrapped) and covariance, e.g. from a fused step.

        Parameters
        ----------
        x : ndarray, shape (3,)
            Mean (m, m, rad).
        P : ndarray, shape (3, 3)
            Covariance.
        """
        self._raw, self._belief = None, None
        self.x[...] = x
        self.x[2] = wrap_angle(x[2])
        self.P[...] = P
