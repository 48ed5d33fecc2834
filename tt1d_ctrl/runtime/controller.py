"""The runtime controller: timestamped observations and odometry in, commands out.

:class:`RuntimeController` is what a robot runs: at each control period it takes the
time, an observation of the current view (:mod:`tt1d_ctrl.runtime.observation`:
bearings, bearing triplets or a camera image, which it tracks itself) and the
odometry (the command the robot executed over the last period), and returns a
timestamped :class:`Command`. It owns the tracking, the tensor estimate
(:class:`~tt1d_ctrl.runtime.estimator.Estimator`), and steps the scheme's law
and PB filter (:mod:`tt1d_ctrl.runtime.steppers`); it knows nothing of a
simulator, which is one of
its clients (:func:`tt1d_ctrl.sim.simulation.simulate`).

Each step the controller asks its :class:`~tt1d_ctrl.runtime.grid.PeriodGrid`
whether a step of the law is due (frames faster than the control period come
:data:`BETWEEN` two periods: not a fault), and its
:class:`~tt1d_ctrl.runtime.watchdog.Watchdog` whether the frame, the odometry and
the clock can be used. Faults are handled, and said, in the command's ``status``:

* a missing or unusable frame, or bad odometry, when a step is due: the last
  command is held for up to ``hold_s`` (2.5 periods), then the robot is stopped for
  good (before the first frame it waits, standing still); the grid's periods
  without a step still count: the PB filter predicts over them with the odometry,
  the polar law turns its heading by it;
* the clock going backwards or not finite, or a step later than ``max_gap_s`` (10
  periods) after the last one: the robot is stopped, for good;
* geometry the law cannot go on with (T121 crossing zero for the sliding mode, too
  few tracks): stopped, for good, with the reason.

The laws' clock starts at the first step: the time given may be any clock (a ROS
time since the epoch included).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.contracts import PreloadsHeading
from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.errors import DegenerateGeometryError, TrackingLostError
from tt1d_ctrl.params import check_fields, key
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.grid import PeriodGrid
from tt1d_ctrl.runtime.log import StepRecord
from tt1d_ctrl.runtime.observation import Observation
from tt1d_ctrl.runtime.steppers import StepLog, Stepper
from tt1d_ctrl.runtime.watchdog import Status, Verdict, Watchdog

__all__ = ["BETWEEN", "Command", "RuntimeController", "SafetyParams", "Status", "is_ok"]

#: The status of a frame that came between two control periods (the last command
#: stands; not a fault): :attr:`Status.BETWEEN`'s line, a plain string.
BETWEEN: str = Status.BETWEEN.value


def is_ok(status: str) -> bool:
    """Whether a command's status is no fault: "ok" or :data:`BETWEEN`.

    Parameters
    ----------
    status : str
        A :class:`Command`'s status.

    Returns
    -------
    bool
        True for a step of the law or a frame between two periods.
    """
    return status in (Status.OK.value, BETWEEN)


@dataclass(frozen=True, slots=True)
class SafetyParams:
    """How the runtime controller meets missing frames and clock jumps.

    ``hold_s``: a missing or unusable frame holds the last command this long (s),
    then stops the robot (default 2.5 control periods); ``max_gap_s``: a step later
    than this after the last one (s) stops it (default 10 periods). Both stops latch:
    the controller must be made anew to move again.
    """

    hold_s: float | None = field(default=None, metadata=key("hold_s", "s", ge=0))
    max_gap_s: float | None = field(default=None, metadata=key("max_gap_s", "s", gt=0))

    def __post_init__(self) -> None:
        check_fields(self, "safety.")

    def resolved(self, period: float) -> tuple[float, float]:
        """``(hold_s, max_gap_s)`` for a control period (s), defaults filled in.

        Parameters
        ----------
        period : float
            The control period (s).

        Returns
        -------
        tuple of float
            The hold and the largest gap (s).

        Raises
        ------
        ValueError
            If the hold is not shorter than the largest gap.
        """
        hold = 2.5 * period if self.hold_s is None else self.hold_s
        gap = 10.0 * period if self.max_gap_s is None else self.max_gap_s
        if hold >= gap:
            raise ValueError(
                f"safety: hold_s = {hold:g} s must be shorter than max_gap_s = "
                f"{gap:g} s"
            )
        return hold, gap


@dataclass(frozen=True, slots=True)
class Command:
    """A timestamped command: ``v`` (m/s), ``omega`` (rad/s) at ``t`` (s).

    ``status``: "ok" (the law stepped), :data:`BETWEEN` (a frame between two
    periods: the last command stands), "waiting: ..." (before the first good frame),
    "holding: ..." or "stopped: ..." (why; :func:`is_ok` tells the first two from the
    others); ``stopped`` is True
    once the controller has stopped the robot for good; ``error`` the exception that
    stopped it, if any.
    """

    t: float
    v: float
    omega: float
    status: str = "ok"
    stopped: bool = False
    error: Exception | None = None

    @property
    def kind(self) -> Status:
        """The kind of the status (:class:`~tt1d_ctrl.runtime.watchdog.Status`)."""
        return Status.of(self.status)


class RuntimeController:
    """The control loop of one scheme, driven by timestamped observations.

    Parameters
    ----------
    estimator : Estimator
        The measurement path (views, tracker, RANSAC, covariance).
    period : float
        Control period (s): ``1 / ib.rate`` or ``pb.Ts``.
    stepper : Stepper
        The scheme's step (:mod:`tt1d_ctrl.runtime.steppers`): its law, and for PB
        its pose filter, made from a scenario's components by
        :func:`tt1d_ctrl.assembly.build.make_controller`.
    log : StepLog, optional
        Where each step is logged: row ``k`` of time-major arrays (default a growing
        :class:`~tt1d_ctrl.runtime.log.StepRecord`; the simulator passes its
        preallocated :class:`~tt1d_ctrl.sim.result.SimulationResult`). The stepper
        logs into the same one.
    safety : SafetyParams
        Hold and clock-jump limits.
    limits : tuple of float, optional
        The robot's ``(v_max, omega_max)`` (m/s, rad/s): the commands are clipped
        to them, as the robot's actuators would (default: not clipped).
    """

    def __init__(
        self,
        estimator: Estimator,
        period: float,
        stepper: Stepper,
        log: StepLog | None = None,
        *,
        safety: SafetyParams | None = None,
        limits: tuple[float, float] | None = None,
    ) -> None:
        _check(period)
        self.estimator = estimator
        self.log: StepLog = StepRecord() if log is None else log
        self._reserve = getattr(self.log, "reserve", None)
        self.period = period
        self.limits = _checked_limits(limits)
        self.safety = safety or SafetyParams()
        self._watchdog = Watchdog(
            *self.safety.resolved(period), _image_shape(estimator)
        )
        self._u_exec = np.zeros(2)
        self._step = stepper
        #: The pose filter's belief (PB), None for an image-based law.
        self.belief: Callable[[bool], tuple] | None = stepper.belief
        law = stepper.law
        #: Camera 1's heading estimate of a law that has one (None otherwise): how
        #: far it is, and where the batched simulator preloads it.
        self.heading: Camera1Heading | None = (
            law.heading if isinstance(law, PreloadsHeading) else None
        )
        self.k = 0  #: steps given to the law so far
        self._grid = PeriodGrid(period)
        self._last = Command(0.0, 0.0, 0.0, "stopped: no step yet")

    def step(
        self, t: float, obs: Observation | None, odometry: NDArray[np.float64]
    ) -> Command:
        """The command for the current view at time ``t``.

        The watchdog's latched stop or clock check first, then the grid's due time
        (a frame between two periods keeps the last command), then the watchdog's
        faults (wait, hold or stop), then a step of the law.

        Parameters
        ----------
        t : float
            Time of the observation (s), on the controller's clock.
        obs : Bearings, Triplets, Image, Tensor or None
            The current view; None when the frame is missing.
        odometry : ndarray, shape (2,)
            The command the robot executed over the last period (m/s, rad/s).

        Returns
        -------
        Command
            ``(v, omega)`` at ``t`` with its status.
        """
        watchdog, grid = self._watchdog, self._grid
        stop = watchdog.stopped or watchdog.clock(t, grid.last_frame, grid.last_step)
        if stop is not None:
            return self._command(t, stop)
        grid.add_frame(t)
        if not grid.is_due(t):  # a frame faster than the law: no step is due
            return self._command(t, Verdict(Status.BETWEEN))
        u_exec = np.array(odometry, dtype=float)  # a copy: the caller's may change
        fault = watchdog.fault(obs, u_exec, odometry)
        if fault is not None:
            return self._command(t, watchdog.on_fault(t, fault, grid.last_step))
        assert obs is not None
        return self._step_law(t, obs, u_exec)

    def _step_law(
        self, t: float, obs: Observation, u_exec: NDArray[np.float64]
    ) -> Command:
        """Step the law at ``t`` (s) on the grid, after coasting the periods missed."""
        grid = self._grid
        slot = grid.slot(t)
        if slot.missed > 0:  # periods of the grid without a step: their motion counts
            self._coast(u_exec, slot.missed)
        self._u_exec = u_exec
        if self._reserve is not None:
            self._reserve(self.k)
        try:
            u = self._step(self.k, slot.since_start, obs)
        except (DegenerateGeometryError, TrackingLostError) as exc:
            return self._halt(t, str(exc), exc)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            return self._halt(t, f"the law gave a non-finite command {u.tolist()}")
        self.k += 1
        grid.fill(t, slot)
        v, w = float(u[0]), float(u[1])
        if self.limits is not None:  # as the actuators clip (the same numbers)
            v_max, w_max = self.limits
            v, w = min(max(v, -v_max), v_max), min(max(w, -w_max), w_max)
        self._last = Command(t, v, w)
        return self._last

    def _command(self, t: float, verdict: Verdict) -> Command:
        """The command at ``t`` (s) of a decision that is no step of the law.

        A stop stands still, for good; a wait stands still; a hold or a frame
        between two periods keeps the last command.
        """
        if verdict.kind is Status.STOPPED:
            return Command(t, 0.0, 0.0, verdict.status, True, verdict.error)
        if verdict.kind is Status.WAITING:
            return Command(t, 0.0, 0.0, verdict.status)
        last = self._last
        return Command(t, last.v, last.omega, verdict.status)

    def _coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Account for ``periods`` control periods without a step (held frames)."""
        self._step.coast(odometry, periods)

    @property
    def stepper(self) -> Stepper:
        """The scheme's step: the law (and the pose filter) it drives."""
        return self._step

    @property
    def odometry(self) -> NDArray[np.float64]:
        """The command the robot executed over the last period (m/s, rad/s)."""
        return self._u_exec

    def finish(self, odometry: NDArray[np.float64]) -> tuple | None:
        """The PB filter's belief predicted over the last executed command.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over the last period (m/s, rad/s).

        Returns
        -------
        tuple or None
            ``(mean, covariance)`` of the PB filter; None for IB.
        """
        if self.belief is None:
            return None
        self._u_exec = np.asarray(odometry, dtype=float)
        return self.belief(True)

    def _halt(self, t: float, why: str, exc: Exception | None = None) -> Command:
        """Stop the robot for good at ``t`` (s), with why (latched by the watchdog)."""
        return self._command(t, self._watchdog.halt(why, exc))


def _check(period: float) -> None:
    """Refuse a period (s) that is not a positive time."""
    if not (period > 0 and math.isfinite(period)):
        raise ValueError(f"period = {period!r}: expected a positive time (s)")


def _checked_limits(
    limits: tuple[float, float] | None,
) -> tuple[float, float] | None:
    """The robot's ``(v_max, omega_max)`` as a tuple (m/s, rad/s), or None.

    Raises
    ------
    ValueError
        If they are not two finite numbers > 0.
    """
    if limits is not None:
        limits = tuple(limits)  # type: ignore[assignment]
        if len(limits) != 2 or not all(x > 0 and math.isfinite(x) for x in limits):
            raise ValueError(
                f"limits = {limits!r}: expected (v_max, omega_max), two finite "
                "numbers > 0 (m/s, rad/s)"
            )
    return limits


def _image_shape(estimator: Estimator) -> tuple | None:
    """The ``(h, w)`` of the estimator's tracked images, None without a tracker."""
    tracker = estimator.tracker
    return None if tracker is None else tuple(tracker.mask.shape)
