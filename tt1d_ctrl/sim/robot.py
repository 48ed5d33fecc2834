"""The simulated camera-robot: eq. (1) integrated exactly under held commands.

The plant is the generated ``exact_flow`` (eq. (1) solved in closed form for a
constant command), so there is no integration error however long a command is held.
Commands pass through the actuators first: velocity limits, an actuation rate above
which new commands are ignored (10 Hz by default: the paper's robot cannot execute
commands faster), and optional Gaussian actuator noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.params import check_fields, key, pose_key

__all__ = ["Robot", "RobotParams", "dead_reckoning"]


@dataclass(frozen=True, slots=True)
class RobotParams:
    """The camera-robot (eq. (1)) and its actuators.

    Attributes: ``x0`` true start pose of the camera (m, m, rad); ``ell`` camera offset
    ahead of the axle (m); ``ell_error`` (m) error of the offset the controllers and
    the filter assume (they use :attr:`ell_model` ``= ell + ell_error``, the robot
    moves with ``ell``); ``v_max`` (m/s), ``omega_max`` (rad/s) velocity limits;
    ``actuation_rate`` (Hz) highest rate at which the robot accepts a new command;
    ``noise_v`` (m/s), ``noise_omega`` (rad/s) standard deviations of actuator noise.
    """

    x0: tuple[float, float, float] = field(metadata=pose_key("x0"))
    ell: float = field(default=0.0, metadata=key("ell_m", "m"))
    ell_error: float = field(default=0.0, metadata=key("ell_error_m", "m"))
    v_max: float = field(default=0.5, metadata=key("v_max_mps", "m/s", gt=0))
    omega_max: float = field(
        default=1.0, metadata=key("omega_max_radps", "rad/s", gt=0)
    )
    actuation_rate: float = field(
        default=10.0, metadata=key("actuation_rate_hz", "Hz", gt=0)
    )
    noise_v: float = field(default=0.0, metadata=key("noise_v_mps", "m/s", ge=0))
    noise_omega: float = field(
        default=0.0, metadata=key("noise_omega_radps", "rad/s", ge=0)
    )

    @property
    def ell_model(self) -> float:
        """The offset (m) the controllers and the filter use: ``ell + ell_error``."""
        return self.ell + self.ell_error

    def __post_init__(self) -> None:
        check_fields(self, "robot.")


class Robot:
    """A unicycle carrying a camera ``ell`` ahead of its axle, with real actuators.

    Parameters
    ----------
    params : RobotParams
        Start pose, camera offset, limits, actuation rate, actuator noise.
    rng : numpy.random.Generator
        Source of actuator noise.

    Attributes
    ----------
    x : ndarray, shape (3,)
        True camera pose (m, m, rad), heading wrapped to (-pi, pi].
    u : ndarray, shape (2,)
        Command being executed (m/s, rad/s), after limits and noise.
    u_nominal : ndarray, shape (2,)
        The same before actuator noise: what the robot's own controller knows.
    t : float
        Time (s).
    """

    def __init__(self, params: RobotParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._flow = Evaluator("exact_flow")
        self._flow.inputs[2][...] = params.ell
        self.x = np.array(params.x0, dtype=float)
        self.u = np.zeros(2)
        self.u_nominal = np.zeros(2)
        self.t = 0.0
        self._period = 1.0 / params.actuation_rate
        self._next_accept = 0.0
        self.accepted = 0
        self.ignored = 0

    def command(self, u: Sequence[float] | NDArray[np.float64]) -> bool:
        """Offer a command (v, omega); return whether the actuators took it.

        A command arriving less than one actuation period after the last accepted
        one is ignored (the robot keeps executing the previous command).

        Parameters
        ----------
        u : sequence of float or ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s); clipped to ``v_max`` and ``omega_max``, then,
            if configured, perturbed by Gaussian actuator noise.

        Returns
        -------
        bool
            True if the command was accepted (it is now :attr:`u`), False if it was
            ignored.

        Raises
        ------
        ValueError
            If an accepted command is not finite.
        """
        if self.t + 1e-9 < self._next_accept:
            self.ignored += 1
            return False
        p = self.params
        v, w = float(u[0]), float(u[1])
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"command must be finite, got v={v}, omega={w}")
        v = min(max(v, -p.v_max), p.v_max)
        w = min(max(w, -p.omega_max), p.omega_max)
        self.u_nominal[0], self.u_nominal[1] = v, w
        if p.noise_v > 0 or p.noise_omega > 0:
            v += p.noise_v * self._rng.standard_normal()
            w += p.noise_omega * self._rng.standard_normal()
        self.u[0], self.u[1] = v, w
        self._next_accept = self.t + self._period
        self.accepted += 1
        return True

    def advance(self, dt: float) -> NDArray[np.float64]:
        """Execute the held command for ``dt`` seconds; return the new true pose.

        Parameters
        ----------
        dt : float
            Duration (s); the pose follows eq. (1) exactly under the held :attr:`u`.

        Returns
        -------
        ndarray, shape (3,)
            :attr:`x` itself (not a copy): the true camera pose (m, m, rad), heading
            wrapped to (-pi, pi].
        """
        ev = self._flow
        ev.inputs[0][...] = self.x
        ev.inputs[1][...] = self.u
        ev.inputs[3][...] = dt
        (x_next,) = ev.run()
        return self.arrive(x_next, dt)

    def arrive(self, x_next: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Take the pose the held command reached after ``dt`` s (:meth:`advance`).

        For a caller that evaluates ``exact_flow`` itself, e.g. the batched simulator
        for all its robots at once.

        Parameters
        ----------
        x_next : ndarray, shape (3,)
            The flow's pose (m, m, rad), heading not wrapped.
        dt : float
            The duration it was held (s).

        Returns
        -------
        ndarray, shape (3,)
            :attr:`x` itself, heading wrapped to (-pi, pi].
        """
        self.x[:2] = x_next[:2]
        self.x[2] = wrap_angle(float(x_next[2]))
        self.t += dt
        return self.x


def dead_reckoning(
    u: NDArray[np.float64],
    period: float,
    ell: float,
    start: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Poses from commands alone: eq. (2) integrated from ``start`` (odometry).

    Parameters
    ----------
    u : ndarray, shape (n, 2)
        Commands (m/s, rad/s), each held for ``period`` s.
    period : float
        Control period (s).
    ell : float
        Camera offset ahead of the axle (m).
    start : ndarray, shape (3,), optional
        The first pose (m, m, rad; default the origin of the frame it is given in).

    Returns
    -------
    ndarray, shape (n + 1, 3)
        ``(x, y, phi)`` at each step, ``start`` first (the generated
        ``discrete_model``).
    """
    ev = Evaluator("discrete_model")
    out = np.zeros((u.shape[0] + 1, 3))
    if start is not None:
        out[0] = start
    for k in range(u.shape[0]):
        out[k + 1] = ev(out[k], u[k], period, ell)[0]
    return out
