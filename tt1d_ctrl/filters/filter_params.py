"""Values the pose filters share: immutable parameters in, beliefs out (theory §5, §6).

:class:`FilterParams` configures :class:`~tt1d_ctrl.filters.ekf.TensorEKF` and
:class:`~tt1d_ctrl.filters.fused_ekf.FusedEKF`, kept apart from their behaviour; each
step of either returns a :class:`Belief`. The validators ``_array`` and ``_covariance``
check the arrays both filters take. Both names are re-exported by
:mod:`tt1d_ctrl.filters.ekf`, where users import them from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Belief", "FilterParams", "PredictUpdate", "gated_update"]

Array = NDArray[np.float64]


def _array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> Array:
    """A read-only float copy of ``value`` with the given shape, or ValueError."""
    a = np.array(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    a.setflags(write=False)
    return a


def _covariance(name: str, value: ArrayLike, definite: bool) -> Array:
    """A (3, 3) symmetric positive (semi)definite matrix, or ValueError."""
    a = _array(name, value, (3, 3))
    scale = max(float(np.abs(a).max()), 1e-300)
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric, got {a.tolist()}")
    low = float(np.linalg.eigvalsh(a).min())
    if low <= 0.0 if definite else low < -1e-12 * scale:
        what = "positive definite" if definite else "positive semidefinite"
        raise ValueError(f"{name} must be {what}, smallest eigenvalue {low:.3g}")
    return a


@dataclass(frozen=True, slots=True)
class FilterParams:
    """Immutable parameters of a :class:`~tt1d_ctrl.filters.ekf.TensorEKF`.

    Attributes
    ----------
    Ts : float
        Sampling period (s), > 0.
    ell : float
        Camera offset ahead of the wheel axle (m), eq. (1).
    c1 : array_like, shape (3,)
        Known pose ``(x1, y1, phi1)`` of camera 1, in the state's length unit and rad.
    Q : array_like, shape (3, 3)
        Process noise covariance per step (m², m², rad²), symmetric PSD.
    R : array_like, shape (3, 3)
        Measurement noise covariance of z (dimensionless for the normalised z, m² for
        the metric one), symmetric positive definite.
    kind : {"ekf", "ukf"}
        Extended or unscented filter.
    metric : bool
        False: normalised z = (T122, T211, T111) / T121 (what images give). True: the
        metric elements with eq. (11), for analysis only (needs the metric scale).
    gate_nis : float or None
        Skip an update whose NIS exceeds it, e.g. ``chi2.ppf(0.999, 3) = 16.27``.
    sigma_points : tuple of float
        UKF ``(alpha, beta, kappa)``; ``(1, 2, 0)`` (``kappa = 3 - n``) keeps the
        weights of the mean >= 0.
    """

    Ts: float
    ell: float
    c1: ArrayLike
    Q: ArrayLike
    R: ArrayLike
    kind: Literal["ekf", "ukf"] = "ekf"
    metric: bool = False
    gate_nis: float | None = None
    sigma_points: tuple[float, float, float] = (1.0, 2.0, 0.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("Ts", "ell"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, Real)
                or not np.isfinite(float(v))
            ):
                raise ValueError(f"FilterParams.{name} must be a finite float, got {v}")
            set_(self, name, float(v))
        if self.Ts <= 0:
            raise ValueError(f"FilterParams.Ts must be > 0 (s), got {self.Ts}")
        set_(self, "c1", _array("FilterParams.c1", self.c1, (3,)))
        set_(self, "Q", _covariance("FilterParams.Q", self.Q, definite=False))
        set_(self, "R", _covariance("FilterParams.R", self.R, definite=True))
        if self.kind not in ("ekf", "ukf"):
            raise ValueError(f"FilterParams.kind must be ekf or ukf, got {self.kind!r}")
        if not isinstance(self.metric, bool):
            raise ValueError(f"FilterParams.metric must be a bool, got {self.metric!r}")
        g = self.gate_nis
        if g is not None and not (isinstance(g, Real) and 0 < g < np.inf):
            raise ValueError(f"FilterParams.gate_nis must be None or > 0, got {g}")
        sp = _array("FilterParams.sigma_points", self.sigma_points, (3,))
        if sp[0] <= 0:
            raise ValueError(f"FilterParams.sigma_points needs alpha > 0, got {sp}")
        set_(self, "sigma_points", tuple(float(v) for v in sp))


@dataclass(frozen=True, slots=True)
class Belief:
    """Gaussian belief of the camera-2 pose after a step.

    Attributes
    ----------
    x : ndarray, shape (3,)
        Mean ``(x2, y2, phi2)`` (m, m, rad), heading in (-pi, pi].
    P : ndarray, shape (3, 3)
        Covariance.
    innovation : ndarray, shape (3,), or None
        ``z - h(x_prior)`` of the last update (None after a predict).
    S : ndarray, shape (3, 3), or None
        Innovation covariance of the last update.
    nis, log_likelihood : float or None
        ``y^T S^-1 y`` (chi² with 3 dof if consistent) and ``log N(y; 0, S)``.
    updated : bool
        The last step applied a measurement (not a predict, missing or gated z).
    """

    x: Array
    P: Array
    innovation: Array | None = None
    S: Array | None = None
    nis: float | None = None
    log_likelihood: float | None = None
    updated: bool = False


_LOG_2PI = float(np.log(2.0 * np.pi))


def gated_update(
    kf: Any, update: Any, gate_nis: float | None, dim_z: int = 3
) -> tuple[Array, Array, float, float, bool]:
    """Run a filterpy ``update`` with an NIS gate; undo it when the gate rejects z.

    Parameters
    ----------
    kf : filterpy Kalman filter
        The filter (its ``x``, ``P``, ``y``, ``S``, ``SI`` after the update).
    update : callable
        ``update()`` performs the filterpy update on ``kf``.
    gate_nis : float or None
        Reject the update (restore the prior) if its NIS exceeds this.
    dim_z : int
        Dimension of the measurement (for the log-likelihood).

    Returns
    -------
    y : ndarray, shape (dim_z,)
        Innovation.
    S : ndarray, shape (dim_z, dim_z)
        Innovation covariance.
    nis : float
        ``y^T S^-1 y``.
    log_likelihood : float
        ``log N(y; 0, S)``.
    gated : bool
        Whether the update was rejected (``kf`` is back at its prior).
    """
    x_prior, P_prior = kf.x.copy(), kf.P.copy()
    update()
    y = kf.y.ravel().copy()
    nis = float(y @ kf.SI @ y)
    logdet = float(np.linalg.slogdet(kf.S)[1])
    gated = gate_nis is not None and nis > gate_nis
    if gated:
        kf.x, kf.P = x_prior, P_prior
    ll = -0.5 * (nis + logdet + dim_z * _LOG_2PI)
    return y, np.array(kf.S), nis, ll, gated


class PredictUpdate:
    """``advance(u, z, R)`` for a filter with ``predict(u)`` and ``update(z, R)``."""

    def predict(self, u: ArrayLike) -> Belief:  # pragma: no cover - overridden
        """Propagate the belief over one period with command ``u``.

        Parameters
        ----------
        u : array_like, shape (2,)
            Command (m/s, rad/s).

        Returns
        -------
        Belief
            The prior.
        """
        raise NotImplementedError

    def update(
        self, z: ArrayLike | None, R: ArrayLike | None = None
    ) -> Belief:  # pragma: no cover - overridden
        """Correct the belief with one measurement.

        Parameters
        ----------
        z : array_like, shape (3,), or None
            The measurement.
        R : array_like, shape (3, 3), optional
            Its noise covariance.

        Returns
        -------
        Belief
            The posterior.
        """
        raise NotImplementedError

    def advance(
        self, u: ArrayLike | None, z: ArrayLike | None, R: ArrayLike | None = None
    ) -> float:
        """:meth:`predict` with ``u`` then :meth:`update` with ``z``, each if given.

        The interface of :meth:`tt1d_ctrl.filters.fused_ekf.FusedEKF.advance`.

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
        if u is not None:
            self.predict(u)
        if z is None:
            return math.nan
        nis = self.update(z, R).nis
        return math.nan if nis is None else nis
