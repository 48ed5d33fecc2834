"""The runtime controller: timestamped observations and odometry in, commands out.

:class:`RuntimeController` is what a robot runs: at each control period it takes the
time, an observation of the current view (:mod:`tt1d_ctrl.runtime.observation`:
bearings, bearing triplets or a camera image, which it tracks itself) and the
odometry (the command the robot executed over the last period), and returns a
timestamped :class:`Command`. It owns the tracking, the tensor estimate
(:class:`~tt1d_ctrl.runtime.estimator.Estimator`), the PB filter and the law
(:mod:`tt1d_ctrl.runtime.steppers`); it knows nothing of a simulator, which is one of
its clients (:func:`tt1d_ctrl.sim.simulation.simulate`).

Faults are handled, and said, in the command's ``status``:

* a missing frame (``None``), one it cannot use (wrong type, shape, size or values),
  or odometry that is not two finite numbers, when a step is due: the
  last command is held for up to ``hold_s`` (2.5 periods), then the robot is stopped
  for good (before the first frame it waits, standing still); the periods without a
  step still count: the PB filter predicts over them with the odometry, the polar
  law turns its heading by it;
* the clock going backwards or not finite, or a step later than ``max_gap_s`` (10
  periods) after the last one (a jump, or a stalled loop): the robot is stopped, for
  good;
* geometry the law cannot go on with (T121 crossing zero for the sliding mode, too
  few tracks): stopped, for good, with the reason.

The law steps on the grid of periods from its first step. Frames faster than the
control period (a camera at 30 Hz under a law at 10 Hz, or a PB law at ``Ts = 0.5
s``) do not all step it: the frame nearest each period's due time does, the others
keep the last command with the status :data:`BETWEEN` (not a fault: a missing or
repeated frame between two periods is one of them), so that the laws and the PB
filter step at their period. A camera at about the law's rate (the mean of its
last frame intervals at least 0.8 period) steps at every frame that lies within
half a period of its grid slot (timestamps' jitter up to a quarter period either
way, whatever the first frame's); a later frame fills the next slot. For such a
camera the grid follows the frames' phase, so that one slightly off the law's rate
waits one frame, or coasts one period, per period of drift. The grid's periods that
no frame filled are coasted through with the odometry, so that steps and coasts
together account for the time elapsed, within a period and a half (the grid's
phase, under a period, and the last frame's rounding), at any camera rate.

The laws' clock starts at the first step: the time given may be any clock (a ROS
time since the epoch included).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.control.io_linearizing import PBParams
from tt1d_ctrl.control.sliding_mode import IBParams
from tt1d_ctrl.errors import DegenerateGeometryError, TrackingLostError
from tt1d_ctrl.params import check_fields, key
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.log import StepRecord
from tt1d_ctrl.runtime.observation import Bearings, Image, Observation, Tensor, Triplets
from tt1d_ctrl.runtime.steppers import (
    StepLog,
    _ib_stepper,
    _pb_fused_stepper,
    _pb_step_applies,
    _pb_stepper,
)

__all__ = ["BETWEEN", "Command", "RuntimeController", "SafetyParams", "is_ok"]

#: The status of a frame that came between two control periods (the last command
#: stands; not a fault).
BETWEEN = "ok: between control periods"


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
    return status in ("ok", BETWEEN)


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


class RuntimeController:
    """The control loop of one scheme, driven by timestamped observations.

    Parameters
    ----------
    scheme : {"ib", "pb"}
        Image-based or position-based.
    estimator : Estimator
        The measurement path (views, tracker, RANSAC, covariance).
    period : float
        Control period (s): ``1 / ib.rate`` or ``pb.Ts``.
    log : StepLog, optional
        Where each step is logged: row ``k`` of time-major arrays (default a growing
        :class:`~tt1d_ctrl.runtime.log.StepRecord`; the simulator passes its
        preallocated :class:`~tt1d_ctrl.sim.result.SimulationResult`).
    ib : IBParams, optional
        The IB law (``scheme = "ib"``).
    pb : PBParams, optional
        The PB law and filter settings (``scheme = "pb"``).
    ell : float
        The camera offset the law and the filter assume (m).
    pb_filter : object, optional
        The PB filter, initialised at its prior (``scheme = "pb"``).
    prior : ndarray, shape (3,), optional
        The PB prior mean of the start (m, m, rad), where law (13) starts.
    min_gap : float
        The determination ratio (the fused PB step's).
    fused : bool
        Use the fused PB step where it applies (:mod:`tt1d_ctrl.runtime.pb_step`).
    safety : SafetyParams
        Hold and clock-jump limits.
    limits : tuple of float, optional
        The robot's ``(v_max, omega_max)`` (m/s, rad/s): the commands are clipped
        to them, as the robot's actuators would (default: not clipped).
    """

    def __init__(
        self,
        scheme: str,
        estimator: Estimator,
        period: float,
        log: StepLog | None = None,
        *,
        ib: IBParams | None = None,
        pb: PBParams | None = None,
        ell: float = 0.0,
        pb_filter: object | None = None,
        prior: NDArray[np.float64] | None = None,
        min_gap: float = 2.5,
        fused: bool = True,
        safety: SafetyParams | None = None,
        limits: tuple[float, float] | None = None,
    ) -> None:
        if scheme not in ("ib", "pb"):
            raise ValueError(f"scheme = {scheme!r}: expected 'ib' or 'pb'")
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period = {period!r}: expected a positive time (s)")
        self.scheme = scheme
        self.estimator = estimator
        self.log: StepLog = StepRecord() if log is None else log
        log = self.log
        self._reserve = getattr(log, "reserve", None)
        self.period = period
        if limits is not None:
            limits = tuple(limits)  # type: ignore[assignment]
            if len(limits) != 2 or not all(x > 0 and math.isfinite(x) for x in limits):
                raise ValueError(
                    f"limits = {limits!r}: expected (v_max, omega_max), two finite "
                    "numbers > 0 (m/s, rad/s)"
                )
        self.limits = limits
        self.safety = safety or SafetyParams()
        self._hold, self._max_gap = self.safety.resolved(period)
        self._u_exec = np.zeros(2)
        self._pb_filter = pb_filter

        def odometry() -> NDArray[np.float64]:
            return self._u_exec

        self.belief: Callable[[bool], tuple] | None = None
        if scheme == "ib":
            if ib is None:
                raise ValueError("the image-based controller needs its IBParams (ib=)")
            self._step = _ib_stepper(ib, ell, log, odometry, period, estimator)
        else:
            if pb is None or pb_filter is None or prior is None:
                raise ValueError(
                    "the position-based controller needs pb=, pb_filter= and prior="
                )
            fixed = estimator.views is not None
            if fused and _pb_step_applies(pb, fixed):
                self._step, self.belief = _pb_fused_stepper(
                    pb, ell, min_gap, pb_filter, prior, log, odometry, estimator
                )
            else:
                self._step, self.belief = _pb_stepper(
                    pb, ell, pb_filter, prior, log, odometry, estimator
                )
        #: Camera 1's heading estimate of the IB laws (None for PB, or a stated
        #: heading): how far it is, and where the batched simulator preloads it.
        self.heading: Camera1Heading | None = getattr(self._step, "heading", None)
        self.k = 0  #: steps given to the law so far
        self._t_last: float | None = None  # time of the last step given to the law
        self._t0 = 0.0  # time of the first step: the laws' clock starts there
        self._slot = -1  # the period of the grid the last step filled
        self._phase = 0.0  # the grid's offset from _t0 (s), following the frames
        self._due = -math.inf  # when the next step is due (s, the client's clock)
        self._t_frame: float | None = None  # time of the last frame, stepped or not
        self._intervals: deque[float] = deque(maxlen=_INTERVALS)  # between frames
        tracker = estimator.tracker
        self._image_shape = None if tracker is None else tuple(tracker.mask.shape)
        self._last = Command(0.0, 0.0, 0.0, "stopped: no step yet")
        self._stop: Command | None = None

    def step(
        self, t: float, obs: Observation | None, odometry: NDArray[np.float64]
    ) -> Command:
        """The command for the current view at time ``t``.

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
        if self._stop is not None:
            return Command(t, 0.0, 0.0, self._stop.status, True, self._stop.error)
        last_t = self._t_last
        t_frame = self._t_frame
        if not math.isfinite(t) or (t_frame is not None and t < t_frame):
            return self._halt(t, f"the clock went from {t_frame} s to {t} s")
        if last_t is not None and t - last_t > self._max_gap:
            return self._halt(
                t,
                f"no step for {t - last_t:.3g} s (more than max_gap_s = "
                f"{self._max_gap:g} s: the clock jumped or the loop stalled)",
            )
        if t_frame is not None and t > t_frame:  # a repeated frame is no interval
            self._intervals.append(t - t_frame)
        self._t_frame = t
        intervals = self._intervals
        frame = sum(intervals) / len(intervals) if len(intervals) > 1 else None
        if last_t is not None and t < self._due - _early(frame, self.period):
            last = self._last  # a frame faster than the law: no step is due
            return Command(t, last.v, last.omega, BETWEEN)
        u_exec = np.array(odometry, dtype=float)  # a copy: the caller's may change
        fault = _fault(obs, self._image_shape)
        if u_exec.shape != (2,) or not (
            math.isfinite(u_exec[0]) and math.isfinite(u_exec[1])
        ):
            fault = f"odometry {odometry!r}: expected two finite numbers (m/s, rad/s)"
        if fault is not None:
            if last_t is None:  # nothing to hold yet: stand still and wait
                return Command(t, 0.0, 0.0, f"waiting: {fault}")
            since = t - last_t
            if since <= self._hold:
                last = self._last
                return Command(t, last.v, last.omega, f"holding: {fault}")
            return self._halt(t, f"{fault}, for {since:.3g} s")
        if last_t is None:
            self._t0 = t  # the laws' clock starts at the first step
            slot = 0
        else:  # the grid period this step fills: the nearest (a tie, within
            # round-off, goes to the earlier), at least the next
            x = (t - self._t0 - self._phase) / self.period
            slot = max(math.ceil(x - 0.5 - 1e-9), self._slot + 1)
            missed = slot - self._slot - 1
            if missed > 0:  # periods of the grid without a step: their motion counts
                self._coast(u_exec, missed)
        self._u_exec = u_exec
        assert obs is not None
        if self._reserve is not None:
            self._reserve(self.k)
        try:
            u = self._step(self.k, t - self._t0, obs)
        except (DegenerateGeometryError, TrackingLostError) as exc:
            return self._halt(t, str(exc), exc)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            return self._halt(t, f"the law gave a non-finite command {u.tolist()}")
        self.k += 1
        self._t_last = t
        self._slot = slot
        self._follow(t, frame)
        v, w = float(u[0]), float(u[1])
        if self.limits is not None:  # as the actuators clip (the same numbers)
            v_max, w_max = self.limits
            v, w = min(max(v, -v_max), v_max), min(max(w, -w_max), w_max)
        self._last = Command(t, v, w)
        return self._last

    def _follow(self, t: float, frame: float | None) -> None:
        """Set the next due time after a step at ``t``, the grid following the frames.

        For a camera at the law's rate (its mean frame interval ``frame`` within 10 %
        of the period), the grid follows the frames' phase: it moves by the drift of a
        camera off the law's rate (``frame - period`` a step, once the mean is of a
        whole window of single intervals: a dropped frame's would read as drift) and
        by :data:`_FOLLOW` of each step's offset, so that neither the first frame's
        jitter nor a camera off the law's rate puts the frames at the middle of a
        period, where jitter would send them to alternate periods.
        A grid a whole period off its start is moved back by that period (to where
        it started: far from the next such move, whatever the jitter): the next
        step fills one period more (a slower camera: the period between is coasted
        through) or the next frame waits (a faster one), so that steps and coasts
        keep accounting for the time, within a period and a half. The grid of others
        stays where it is (each period has its nearest frame, or its coast).
        """
        period = self.period
        phase = self._phase
        if frame is not None and abs(frame - period) <= 0.1 * period:
            offset = t - self._t0 - phase - self._slot * period
            drift = 0.0  # a camera off the law's rate moves by frame - period a step
            window = self._intervals
            if (  # the mean of a whole window of single intervals (no dropped frame)
                len(window) == _INTERVALS
                and max(window) < 1.5 * period
                and min(window) > 0.5 * period
            ):
                drift = frame - period
            phase += drift + _FOLLOW * offset
            if phase >= period:  # a period later than its start: one coast
                phase -= period
            elif phase <= -period:  # a period earlier: one frame waits
                phase += period
            self._phase = phase
        self._due = self._t0 + phase + (self._slot + 1) * period

    def _coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Account for ``periods`` control periods without a step (held frames)."""
        if self._pb_filter is not None:
            for _ in range(periods):  # predict-only steps with the executed command
                self._pb_filter.advance(odometry, None)  # type: ignore[attr-defined]
        coast = getattr(self._step, "coast", None)
        if coast is not None:
            coast(odometry, periods)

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
        self._stop = Command(t, 0.0, 0.0, f"stopped: {why}", True, exc)
        return self._stop


#: The share of each step's offset from its grid period by which the grid follows
#: the frames (a time constant of 10 steps).
_FOLLOW = 0.1

#: How many of the last frame intervals set the camera's frame interval (their mean:
#: the span of the last frames over their count, which the timestamps' jitter moves
#: by twice the jitter over this count, however it alternates).
_INTERVALS = 8


def _early(frame: float | None, period: float) -> float:
    """How early (s) a frame may come and still step the law.

    ``frame``: the camera's frame interval, the mean of its last intervals (None
    before two). A camera at about the law's rate or slower (an interval of at
    least 0.8 period: one frame a period), or one of a single interval yet, steps at
    every frame past the middle of its period (half a period early at most); a
    faster one at the frame nearest the due time, half a frame interval early at
    most (the next would be later by more); and any frame within 0.1 % of a period
    (timestamps' rounding).
    """
    if frame is None or frame >= 0.8 * period:
        return 0.5 * period
    return max(0.5 * frame, 1e-3 * period)


def _fault(obs: Observation | None, shape: tuple | None) -> str | None:
    """Why an observation cannot be used (one line), or None.

    ``shape``: the ``(h, w)`` of the tracker's images, if any.
    """
    if obs is None:
        return "frame missing"
    if isinstance(obs, Bearings):  # the hot path: one array
        a = obs.theta2
        if a.ndim != 1 or not math.isfinite(float(a.sum())):
            return "bearings not finite, or not 1-D"
        return None
    if isinstance(obs, Image):
        im = obs.image
        ok = isinstance(im, np.ndarray) and im.dtype == np.uint8
        grey_or_bgr = ok and (im.ndim == 2 or (im.ndim == 3 and im.shape[2] == 3))
        if not grey_or_bgr or im.size == 0:
            return "undecodable image (expected a non-empty uint8 grey or BGR array)"
        if shape is not None and tuple(im.shape[:2]) != shape:
            h, w = im.shape[:2]
            return f"image of {w}x{h} px, expected {shape[1]}x{shape[0]}"
        return None
    arrays: tuple[NDArray[np.float64], ...]
    if isinstance(obs, Triplets):
        arrays = (obs.theta1, obs.theta2, obs.theta3)
    elif isinstance(obs, Tensor):
        return None
    else:
        return f"unknown observation {type(obs).__name__}"
    if any(a.ndim != 1 for a in arrays) or len({a.shape for a in arrays}) != 1:
        return "bearings of unequal or wrong shape (expected 1-D arrays of one length)"
    if not all(math.isfinite(float(a.sum())) for a in arrays):
        return "bearings not finite"
    return None
