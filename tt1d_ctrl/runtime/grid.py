"""The grid of control periods on which the runtime controller steps its law.

The law steps on the grid of periods from its first step. Frames faster than the
control period (a camera at 30 Hz under a law at 10 Hz, or a PB law at ``Ts = 0.5
s``) do not all step it: the frame nearest each period's due time does, the others
come between two periods, so that the laws and the PB filter step at their period.
A camera at about the law's rate (the mean of its last frame intervals at least 0.8
period) steps at every frame that lies within half a period of its grid slot
(timestamps' jitter up to a quarter period either way, whatever the first frame's);
a later frame fills the next slot. For such a camera the grid follows the frames'
phase, so that one slightly off the law's rate waits one frame, or coasts one
period, per period of drift. The grid's periods that no frame filled are the
controller's to coast through, so that steps and coasts together account for the
time elapsed, within a period and a half (the grid's phase, under a period, and the
last frame's rounding), at any camera rate.

:class:`PeriodGrid` holds only times: it is told of frames and steps, and answers
whether a step is due, which period it fills and how many it missed.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["PeriodGrid", "Slot"]

#: The share of each step's offset from its grid period by which the grid follows
#: the frames (a time constant of 10 steps).
_FOLLOW = 0.1

#: How many of the last frame intervals set the camera's frame interval (their mean:
#: the span of the last frames over their count, which the timestamps' jitter moves
#: by twice the jitter over this count, however it alternates).
_INTERVALS = 8


@dataclass(frozen=True, slots=True)
class Slot:
    """The grid period a step at ``t`` would fill.

    ``index``: the period, counted from the first step's (0); ``missed``: the
    periods between it and the last one filled, which no frame filled (to coast
    through); ``since_start``: ``t`` on the laws' clock (s), which starts at the
    first step.
    """

    index: int
    missed: int
    since_start: float


class PeriodGrid:
    """The control periods from the first step, following a camera's frames.

    Parameters
    ----------
    period : float
        The control period (s).
    """

    def __init__(self, period: float) -> None:
        self.period = period
        #: Time of the last step (s, the client's clock), None before the first.
        self.last_step: float | None = None
        #: Time of the last frame, stepped or not (s), None before the first.
        self.last_frame: float | None = None
        self.t0 = 0.0  #: time of the first step (s): the laws' clock starts there
        self._slot = -1  # the period the last step filled
        self._phase = 0.0  # the grid's offset from t0 (s), following the frames
        self._due = -math.inf  # when the next step is due (s)
        self._intervals: deque[float] = deque(maxlen=_INTERVALS)  # between frames

    @property
    def interval(self) -> float | None:
        """The camera's frame interval (s): the mean of its last intervals.

        None before two intervals.
        """
        intervals = self._intervals
        return sum(intervals) / len(intervals) if len(intervals) > 1 else None

    @property
    def due(self) -> float:
        """When the next step is due (s; -inf before the first step)."""
        return self._due

    @property
    def phase(self) -> float:
        """The grid's offset from its start (s), within a period either way."""
        return self._phase

    def add_frame(self, t: float) -> None:
        """Take a frame; a repeated one (the same time) adds no interval.

        Parameters
        ----------
        t : float
            The frame's time (s), no earlier than the last frame's.
        """
        t_frame = self.last_frame
        if t_frame is not None and t > t_frame:
            self._intervals.append(t - t_frame)
        self.last_frame = t

    def is_due(self, t: float) -> bool:
        """Whether a frame steps the law (else it comes between two periods).

        The first frame always does; a later one if it is no earlier than the due
        time less :func:`_early`.

        Parameters
        ----------
        t : float
            The frame's time (s), taken by :meth:`add_frame`.

        Returns
        -------
        bool
            True when a step is due.
        """
        if self.last_step is None:
            return True
        return t >= self._due - _early(self.interval, self.period)

    def slot(self, t: float) -> Slot:
        """The period a step fills, and the periods it missed.

        The nearest one (a tie, within round-off, goes to the earlier), at least
        the next; the first step fills period 0.

        Parameters
        ----------
        t : float
            The step's time (s).

        Returns
        -------
        Slot
            The period, the periods missed since the last step's, and ``t`` on
            the laws' clock.
        """
        if self.last_step is None:
            return Slot(0, 0, 0.0)
        x = (t - self.t0 - self._phase) / self.period
        index = max(math.ceil(x - 0.5 - 1e-9), self._slot + 1)
        return Slot(index, index - self._slot - 1, t - self.t0)

    def fill(self, t: float, slot: Slot) -> None:
        """Take a step and set the next due time, following the frames.

        Parameters
        ----------
        t : float
            The step's time (s).
        slot : Slot
            Its period, from :meth:`slot` at ``t``.
        """
        if self.last_step is None:
            self.t0 = t  # the laws' clock starts at the first step
        self.last_step = t
        self._slot = slot.index
        self._follow(t, self.interval)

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
            offset = t - self.t0 - phase - self._slot * period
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
        self._due = self.t0 + phase + (self._slot + 1) * period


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
