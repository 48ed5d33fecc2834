"""The polar image-based law: Lyapunov regulation in scale-free polar coordinates.

The package's default image-based law (``ib.law = "polar"``, theory §13; the paper's
two-step sliding mode is ``"sliding_mode"``). From each tensor and camera 1's heading
``phi1`` (recovered from the tensor, :mod:`tt1d_ctrl.control.camera1_heading`) the
generated ``ib_polar_terms`` give camera 2's distance to the target in units of
camera 1's (``rho = |C2| / |C1|``), twice its heading ``psi = 2 phi2`` and the target
in its frame ``u = t2 / |t1|`` up to the estimate's sign. No normalisation by
``T121`` (which crosses zero on wide starts, theory §2), no metric information, no
prior pose, no ``ell``: a scale-free law.

Three binary ambiguities remain, resolved without ground truth:

* ``phi2`` is known modulo ``pi``: the branch nearest ``phi1`` plus the rotation
  since the start (odometry of the executed ``omega``; at the start camera 2 has
  camera 1's heading, the bootstrap drives straight);
* the sign of the estimate: consecutive estimates are aligned (their dot product is
  positive, the pose moves little in a step), and the sign of the aligned sequence is
  fixed on the last tensor of the straight bootstrap, where camera 2 lies ahead of
  camera 1 along ``phi1`` (odometry);
* ``phi1`` (recovered modulo ``pi``) cannot be told from ``phi1 + pi`` by the tensor
  and odometry (the target's view turned round gives the same 1D projections):
  cheirality does, the pose-recovery candidate that puts the points in front of the
  cameras (theory §9), a vote of the last :data:`VOTES` determined tensors of the
  bootstrap. Without bearings (the analytic sensor) the representative in
  ``[-pi/2, pi/2)`` is kept.

Law (generated ``ib_polar_law``): ``v = k_v sat(rho / rho_s) cos(alpha)``, ``omega =
k_alpha alpha + (c / L) cos(alpha) sinc(alpha) (alpha + h gamma)``, ``c = k_v /
max(rho, rho_s)``, with ``alpha`` the target's bearing from the heading
(counter-clockwise) and ``gamma = alpha + phi2`` the line of sight. Near the target
(``rho < polar_end``, or an undetermined tensor with ``rho < polar_end_undetermined``)
the line of sight is no longer measurable (the null space of theory E12) and the
last centimetres are settled on what survives there: ``v = k_v sat(q /
polar_layer)`` on the target's forward distance ``q = ty2 / |t1|`` and ``omega =
-lambda_omega phi2`` (median of the last ``step2_median`` steps, as in the
sliding-mode law's settling), ``phi2`` from ``psi``, which holds for every member of
that null space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.sliding_mode import IBParams, Phase, _median
from tt1d_ctrl.conventions import rotation, wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.geometry.recovery import recover_poses

__all__ = ["VOTES", "PolarController", "PolarState"]

#: Bootstrap steps whose cheirality decides camera 1's heading beyond ±90°.
VOTES = 3


@dataclass(frozen=True, slots=True)
class PolarState:
    """What the polar law computed at one step (for logs and analysis).

    ``rho`` distance to the target in units of ``|C1|``; ``alpha`` bearing of the
    target from the heading and ``gamma`` line of sight (rad, counter-clockwise);
    ``phi2`` heading (rad); ``phase`` :class:`~tt1d_ctrl.control.sliding_mode.Phase`
    (``POLAR`` or ``ORIENTATION`` for the settling).
    """

    rho: float
    alpha: float
    gamma: float
    phi2: float
    phase: int


class PolarController:
    """The polar law of theory §13, with its sign and branch tracking.

    Parameters
    ----------
    params : IBParams
        The ``polar_*`` gains, ``k_v``, ``lambda_omega`` and ``step2_median`` of the
        settling.
    period : float
        Control period (s): the odometry of the rotation adds ``omega * period``
        per step.

    Notes
    -----
    Every step: :meth:`track` with the measured tensor (and :meth:`rotate` with the
    executed ``omega`` of the previous step); once camera 1's heading is known,
    :meth:`start`, then :meth:`__call__` every step.
    """

    def __init__(self, params: IBParams, period: float) -> None:
        self.params = params
        self._period = period
        self._terms = Evaluator("ib_polar_terms")
        self._law = Evaluator("ib_polar_law")
        gains = (
            params.polar_k_v,
            params.polar_rho_s,
            params.polar_k_alpha,
            params.polar_h,
            params.polar_L,
        )
        for i, value in enumerate(gains, start=3):
            self._law.inputs[i][...] = value
        self.turn = 0.0  # rotation since the start (rad), from odometry
        self.flip = 0.0  # pi when cheirality puts camera 1's heading beyond ±90°
        self._votes: list[tuple] = []  # (unit T, bearings) of the last steps
        self._phi1: float | None = None  # camera 1's heading as last used
        self._sign: tuple[float, float] | None = None  # (phi1, sign) of the sequence
        self.started = False
        self.settle_time: float | None = None
        self._prev: NDArray[np.float64] | None = None  # last determined unit T
        self._unit: NDArray[np.float64] | None = None  # this step's, aligned
        self._boot: NDArray[np.float64] | None = None  # the bootstrap's last
        self._t1: tuple[float, float] | None = None  # t1's direction when settling
        self._recent: list[tuple[float, float]] = []

    @property
    def phi1(self) -> float | None:
        """Camera 1's heading (rad) the law used last (with cheirality's turn)."""
        return self._phi1

    def rotate(self, omega: float) -> None:
        """Add one period of the executed angular velocity to the rotation.

        Parameters
        ----------
        omega : float
            The angular velocity the robot executed over the last period (rad/s).
        """
        self.turn += omega * self._period

    def track(self, N: NDArray[np.float64], determined: bool) -> None:
        """Align the estimate with the last determined one; keep the bootstrap's.

        The aligned sequence has one sign throughout (the pose moves little between
        steps); :meth:`_boot_sign` fixes it on the bootstrap's last tensor.

        Parameters
        ----------
        N : ndarray, shape (8,)
            The measured normalised tensor (any scale and sign; 0 if degenerate).
        determined : bool
            Whether the estimate is determined.
        """
        norm = float(np.sqrt(N @ N))
        if norm == 0.0:
            self._unit = self._prev
            return
        unit = N / norm
        if self._prev is not None and float(unit @ self._prev) < 0.0:
            unit = -unit
        if determined:
            self._prev = unit
            if not self.started:
                self._boot = unit
        self._unit = unit

    def vote(self, bearings: tuple[NDArray[np.float64], ...]) -> None:
        """Keep this step's tensor and bearings for cheirality's vote at the start.

        ``phi1`` is known modulo ``pi``; the tensor and its odometry cannot tell it
        from ``phi1 + pi`` (with ``phi2 + pi`` and the sign of T: the target's view
        turned round, the same 1D projections). Cheirality can: the candidate of pose
        recovery that puts the points in front of the three cameras (theory §9).
        The last :data:`VOTES` bootstrap steps vote in :meth:`start`.

        Parameters
        ----------
        bearings : tuple of ndarray
            The bearing triplets (rad) this step's tensor was estimated from.
        """
        if self._unit is not None:
            self._votes.append((self._unit, tuple(np.array(b) for b in bearings)))
            del self._votes[:-VOTES]

    def start(self, phi1: float) -> None:
        """Close the loop (after the straight bootstrap, with a determined tensor).

        Parameters
        ----------
        phi1 : float
            Camera 1's heading now (rad), the representative in ``[-pi/2, pi/2)``;
            it is ``phi1 + pi`` from now on when cheirality puts camera 1's heading
            more than 90° from it on most of the kept steps (:meth:`vote`).
        """
        if self._boot is None:
            raise RuntimeError("PolarController.start() needs a determined tensor")
        away = []
        for unit, bearings in self._votes:
            try:
                rec = recover_poses(unit, *bearings)
            except DegenerateGeometryError:
                continue
            away.append(abs(float(wrap_angle(rec.phi1 - phi1))) > math.pi / 2)
        if away and 2 * sum(away) > len(away):
            self.flip = math.pi
        self.started = True

    def __call__(
        self, t: float, phi1: float, determined: bool
    ) -> tuple[NDArray[np.float64], PolarState]:
        """Command ``(v, omega)`` (m/s, rad/s) at time ``t`` (s).

        Parameters
        ----------
        t : float
            Time since the run's start (s).
        phi1 : float
            Camera 1's heading (rad), the representative in ``[-pi/2, pi/2)``
            (turned by ``pi`` when :meth:`start`'s cheirality vote said so, and kept
            on its branch as the estimate is refined).
        determined : bool
            Whether the tensor of this step (given to :meth:`track`) is determined.

        Returns
        -------
        u : ndarray, shape (2,)
            ``(v, omega)``.
        state : PolarState
        """
        p = self.params
        unit = self._unit
        assert unit is not None and self._boot is not None
        # the estimate may still move by a few tenths of a degree (and across the
        # representative's edge): keep the branch it had when the loop closed
        ref = phi1 + self.flip if self._phi1 is None else self._phi1
        phi1 = phi1 + math.pi * round((ref - phi1) / math.pi)
        self._phi1 = phi1
        rho, psi, u, h = self._polar_terms(unit, phi1)
        half = 0.5 * psi
        branch = half + math.pi * round((phi1 + self.turn - half) / math.pi)
        phi2 = float(wrap_angle(branch))  # the settling turns the short way
        if self._sign is None or self._sign[0] != phi1:  # of the aligned sequence
            self._sign = (phi1, self._boot_sign(self._boot, phi1))
        sign = self._sign[1]
        t2 = sign * u
        alpha = math.atan2(-t2[0], t2[1])
        gamma = float(wrap_angle(alpha + phi2))
        c2, s2 = math.cos(phi2), math.sin(phi2)
        t1 = (c2 * h[0] + s2 * h[1], -s2 * h[0] + c2 * h[1])  # R(phi2)^T h
        if self.settle_time is None and (
            rho < p.polar_end or (not determined and rho < p.polar_end_undetermined)
        ):
            self.settle_time = t
            self._t1 = (sign * t1[0], sign * t1[1])
        if self.settle_time is not None:
            assert self._t1 is not None
            # t1 is constant: its direction fixes the sign whatever the null space
            dot = t1[0] * self._t1[0] + t1[1] * self._t1[1]
            s_t1 = 1.0 if dot > 0.0 else -1.0
            self._recent.append((s_t1 * u[1], phi2))
            del self._recent[: -p.step2_median]
            q = _median([f for f, _ in self._recent])
            v = p.k_v * min(1.0, max(-1.0, q / p.polar_layer))
            w = -p.lambda_omega * _median([a for _, a in self._recent])
            return np.array([v, w]), PolarState(
                rho, alpha, gamma, phi2, Phase.ORIENTATION
            )
        law = self._law
        law.inputs[0][...], law.inputs[1][...], law.inputs[2][...] = rho, alpha, gamma
        (cmd,) = law.run()
        return cmd.copy(), PolarState(rho, alpha, gamma, phi2, Phase.POLAR)

    def _polar_terms(
        self, unit: NDArray[np.float64], phi1: float
    ) -> tuple[float, float, NDArray[np.float64], NDArray[np.float64]]:
        ev = self._terms
        ev.inputs[0][...], ev.inputs[1][...] = unit, phi1
        rho, psi, u, h = ev.run()
        return float(rho[0]), float(psi[0]), u.copy(), h.copy()

    def _boot_sign(self, boot: NDArray[np.float64], phi1: float) -> float:
        """Sign making camera 2 lie ahead of camera 1 on the bootstrap's tensor.

        During the straight bootstrap ``phi2 = phi1``, so with the tensor's sign
        ``C2 - C1 = R(phi1) (t1 - t2)`` (up to the positive scale) must point along
        camera 1's heading ``(-sin phi1, cos phi1)``.
        """
        _, _, u, h = self._polar_terms(boot, phi1)
        R = rotation(phi1)
        t1 = R.T @ h  # h = R(phi2) t1 with phi2 = phi1
        step = R @ (t1 - u)
        return 1.0 if step @ np.array([-math.sin(phi1), math.cos(phi1)]) > 0 else -1.0
