"""Input-output linearising control of the camera position (paper §IV-B, theory §7).

With ``M(phi) = [[-s, -ell c], [c, -ell s]]`` (``det M = ell``), eq. (12) reads
``xi_{k+1} = xi_k + Ts (M u - xd')`` for the position error ``xi = (x, y) - (x_d,
y_d)`` (called xi in the paper; a different quantity from the IB outputs, E14). The
law (13), ``u = M^-1 nu`` with ``nu = -k xi + xd'``, gives ``xi_{k+1} = (1 - k Ts)
xi_k``: exponentially stable iff ``0 < k Ts < 2`` (E11), monotone for ``k Ts <= 1``.
With the feed-forward taken as the reference's increment over one period,
``(x_d(t + Ts) - x_d(t)) / Ts`` (the default), that recursion is exact for the
discrete model (2); the paper's derivative ``x_d'(t)`` leaves a small error.
The heading is the zero dynamics; the path reference arrives tangent to the y axis
so that it ends near 0 (see :func:`tt1d_ctrl.control.references.path_reference`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.references import path_point
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.functions import Evaluator, casadi_function
from tt1d_ctrl.params import DEG, check_fields, key, pose_key
from tt1d_ctrl.registry import DEFAULT

__all__ = ["IOLinearizingController", "PBParams", "io_law"]


@dataclass(frozen=True, slots=True)
class PBParams:
    """Position-based scheme: EKF on tensor elements + IO linearisation (paper §IV).

    ``Ts`` sampling period (s); ``tau`` time at which the references reach the target
    (s); ``k`` gains of law (13) (1/s; 0 < k Ts < 2 required, theory E11);
    ``path_exponent`` p of the reference path ``x = x0 (y / y0)^p`` (2: the paper's
    parabola; 3: zero curvature at the target, no heading lag); ``feedforward``:
    "increment" ``(x_d(t + Ts) - x_d(t)) / Ts``, which makes ``xi_{k+1} = (1 - k Ts)
    xi_k`` exact for eq. (2), or "derivative" ``x_d'(t)`` as printed in the paper
    (leaves an O(Ts^2 x_d'') tracking error); ``filter`` the pose filter and
    ``law`` the pose law, by name (:mod:`tt1d_ctrl.registry`: the package's EKF and
    UKF (filterpy), the same EKF as one fused CasADi function per step, law (13),
    or an installed package's); ``prior_pose`` the stated prior
    of the start pose (m, m, rad); without one, ``prior_error``: "drawn" (the default:
    the prior is the true start plus an error drawn from ``N(0, prior_sigma^2)`` with
    the run's seed, as a user's measured start would be) or "none" (the prior is the
    true start, for analysis only); ``prior_sigma`` its standard deviations (m, m,
    rad); ``camera1_state``: "estimated" (camera 1, the start view, is part of the
    filter's state, correlated with the initial pose:
    :class:`~tt1d_ctrl.filters.augmented_ekf.AugmentedEKF`; needs ``filter = "ekf"``)
    or "known" (the prior mean taken as camera 1's exact pose, as in the paper);
    ``process_sigma`` per-step
    process noise std (m, m, rad); ``measurement_noise``: "fixed" (R =
    measurement_sigma^2 I) or "estimated" (R = first-order covariance of the tensor
    estimate from its residuals, plus measurement_sigma^2 I as a floor);
    ``measurement_sigma`` std of each normalised
    measured element; ``orientation_gain`` (1/s, an extension of the paper; 0: off):
    once the reference has arrived (``t >= tau``), the heading, which law (13)
    leaves free (its zero dynamics are not driven at rest, and the estimate's noise
    makes it wander), is regulated to 0: ``omega = -orientation_gain phi``, with ``v =
    -k_2 d`` on the distance ``d`` of the target along the heading; the camera, ``ell``
    ahead of the axle, then moves sideways by ``ell`` times the heading corrected.
    """

    Ts: float = field(default=0.5, metadata=key("Ts_s", "s", gt=0))
    tau: float = field(default=36.0, metadata=key("tau_s", "s", gt=0))
    k: tuple[float, float] = field(
        default=(0.4, 0.4), metadata=key("k", "1/s", length=2, gt=0)
    )
    path_exponent: float = field(default=4.0, metadata=key("path_exponent", None, ge=2))
    feedforward: str = field(
        default="increment",
        metadata=key("feedforward", None, choices=("increment", "derivative")),
    )
    filter: str = field(
        default=DEFAULT["pb.filter"],
        metadata=key("filter", None, component=("filters", None)),
    )
    law: str = field(
        default=DEFAULT["pb.law"], metadata=key("law", None, component=("laws", "pb"))
    )
    prior_pose: tuple[float, float, float] | None = field(
        default=None, metadata=pose_key("prior_pose")
    )
    prior_error: str = field(
        default="drawn", metadata=key("prior_error", None, choices=("drawn", "none"))
    )
    prior_sigma: tuple[float, float, float] = field(
        default=(0.05, 0.05, 2 * DEG), metadata=pose_key("prior_sigma", gt=0)
    )
    camera1_state: str = field(
        default="estimated",
        metadata=key("camera1_state", None, choices=("estimated", "known")),
    )
    process_sigma: tuple[float, float, float] = field(
        default=(0.002, 0.002, 0.1 * DEG),
        metadata=pose_key("process_sigma", gt=0),
    )
    measurement_noise: str = field(
        default="estimated",
        metadata=key("measurement_noise", None, choices=("fixed", "estimated")),
    )
    measurement_sigma: float = field(
        default=0.001, metadata=key("measurement_sigma", None, gt=0)
    )
    orientation_gain: float = field(
        default=1.0, metadata=key("orientation_gain", "1/s", ge=0)
    )

    def __post_init__(self) -> None:
        check_fields(self, "pb.")
        if not self.orientation_gain * self.Ts < 2:
            gts = self.orientation_gain * self.Ts
            raise ValueError(
                f"pb.orientation_gain = {self.orientation_gain:g} 1/s with Ts = "
                f"{self.Ts:g} s: gain * Ts = {gts:.3g} must be below 2 for the "
                "sampled heading loop phi+ = (1 - gain Ts) phi to converge"
            )


class IOLinearizingController:
    """Law (13) tracking a path reference that reaches the target at ``tau``.

    Parameters
    ----------
    params : PBParams
        ``Ts`` (s), ``tau`` (s), gains ``k`` (1/s).
    ell : float
        Camera offset ahead of the axle (m); must not be 0.

    Raises
    ------
    ValueError
        If ``ell == 0`` (the law is singular) or some ``k Ts`` is outside (0, 2).
    """

    def __init__(self, params: PBParams, ell: float) -> None:
        if ell == 0 or not np.isfinite(ell):
            raise ValueError(
                f"ell = {ell}: the IO-linearising law (13) needs a camera offset "
                "ell != 0 (det M = ell)"
            )
        for i, k in enumerate(params.k):
            if not 0 < k * params.Ts < 2:
                raise ValueError(
                    f"k[{i}] = {k} with Ts = {params.Ts}: k Ts = {k * params.Ts:.3g} "
                    "must lie in (0, 2) (theory E11)"
                )
        self.params = params
        self._law = Evaluator(io_law())
        self._law.inputs[3][...], self._law.inputs[4][...] = params.k, ell
        self.t0: float | None = None
        self._x0 = self._y0 = 0.0  # the path's start (m), set by start()

    def start(self, t: float, x_hat: NDArray[np.float64]) -> None:
        """Start the reference at time ``t`` (s) from the estimated position.

        Parameters
        ----------
        t : float
            Start time of the reference (s).
        x_hat : ndarray, shape (3,)
            Estimated pose ``(x, y, phi)`` (m, m, rad); its position is the path's
            start.

        Raises
        ------
        ValueError
            If the start has ``y == 0`` (no path from abeam of the target).
        """
        self.t0 = t
        self._x0, self._y0 = float(x_hat[0]), float(x_hat[1])
        self.reference(t)  # validates the start (y0 != 0)

    def reference(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Reference position (m) and velocity (m/s) at time ``t`` (s).

        Parameters
        ----------
        t : float
            Time (s), on the clock passed to :meth:`start`.

        Returns
        -------
        value, rate : ndarray, shape (2,)
            Reference position (m) and velocity (m/s) of
            :func:`~tt1d_ctrl.control.references.path_reference`, ``t - t0`` after the
            start.

        Raises
        ------
        RuntimeError
            If :meth:`start` was not called.
        """
        p = self.params
        xd, yd, xd_dot, yd_dot = path_point(
            self._since_start(t), self._x0, self._y0, p.tau, p.path_exponent
        )
        return np.array([xd, yd]), np.array([xd_dot, yd_dot])

    def __call__(
        self, t: float, x_hat: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Command ``(v, omega)`` from the estimated pose ``x_hat`` (3,) at ``t``.

        Parameters
        ----------
        t : float
            Time (s), on the clock passed to :meth:`start`.
        x_hat : ndarray, shape (3,)
            Estimated pose ``(x, y, phi)`` (m, m, rad).

        Returns
        -------
        u : ndarray, shape (2,)
            ``(v, omega)`` in m/s and rad/s.
        error : ndarray, shape (2,)
            Position tracking error ``xi`` (m).
        ref : ndarray, shape (2,)
            Reference position (m).
        """
        ref, rate = self.feedforward(t)
        p = self.params
        if p.orientation_gain > 0 and self._since_start(t) >= p.tau:
            # Arrived: regulate the heading, hold the distance along it.
            phi = float(wrap_angle(x_hat[2]))
            # the camera's position along its heading (the target is at the origin)
            along = -math.sin(phi) * x_hat[0] + math.cos(phi) * x_hat[1]
            u = np.array([-p.k[1] * along, -p.orientation_gain * phi])
            return u, np.asarray(x_hat[:2] - ref, dtype=float), np.array(ref)
        ev = self._law
        ev.inputs[0][...], ev.inputs[1][...], ev.inputs[2][...] = x_hat, ref, rate
        u, err = ev.run()
        return u.copy(), err.copy(), np.array(ref)

    def _since_start(self, t: float) -> float:
        if self.t0 is None:
            raise RuntimeError("IOLinearizingController.start() must be called first")
        return t - self.t0

    def feedforward(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """The reference position (m) at ``t`` (s) and the rate law (13) feeds forward.

        Parameters
        ----------
        t : float
            Time (s), on the clock passed to :meth:`start`.

        Returns
        -------
        ref : (float, float)
            Reference position ``(x_d, y_d)`` (m).
        rate : (float, float)
            ``(x_d(t + Ts) - x_d(t)) / Ts`` with ``feedforward = "increment"``, else
            the derivative ``x_d'(t)`` (m/s).

        Raises
        ------
        RuntimeError
            If :meth:`start` was not called.
        """
        p = self.params
        t = self._since_start(t)  # scalar arithmetic: this runs every control step
        xd, yd, xd_dot, yd_dot = path_point(
            t, self._x0, self._y0, p.tau, p.path_exponent
        )
        if p.feedforward == "increment":
            xn, yn, _, _ = path_point(
                t + p.Ts, self._x0, self._y0, p.tau, p.path_exponent
            )
            xd_dot, yd_dot = (xn - xd) / p.Ts, (yn - yd) / p.Ts
        return (xd, yd), (xd_dot, yd_dot)


@cache
def io_law() -> ca.Function:
    """``io_law(x_hat, ref, rate, k, ell) -> (u, error)``: law (13), one function.

    ``error = x_hat[:2] - ref`` (m), ``nu = rate - k error`` and ``u = M^-1(phi) nu``
    with the generated ``io_linearization``; ``k`` (2,) gains (1/s), ``ell`` (m).
    """
    m_inv = casadi_function("io_linearization")
    x, ref, rate, k = (
        ca.SX.sym(n, m) for n, m in (("x_hat", 3), ("ref", 2), ("rate", 2), ("k", 2))
    )
    ell = ca.SX.sym("ell")
    _, M_inv = m_inv(x[2], ell)
    err = x[:2] - ref
    u = M_inv @ (rate - k * err)
    return ca.Function(
        "io_law", [x, ref, rate, k, ell], [u, err],
        ["x_hat", "ref", "rate", "k", "ell"], ["u", "error"],
    )  # fmt: skip
