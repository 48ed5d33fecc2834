"""The runtime controller's watchdog: faults, holds and stops.

When a step is due, the watchdog meets what the controller cannot use:

* a missing frame (``None``), one it cannot use (wrong type, shape, size or values),
  or odometry that is not two finite numbers: the last command is held for up to
  ``hold_s``, then the robot is stopped for good (before the first step it waits,
  standing still);
* the clock going backwards or not finite, or a step later than ``max_gap_s`` after
  the last one (a jump, or a stalled loop): the robot is stopped, for good.

A stop latches: the controller must be made anew to move again. The watchdog also
latches the stops the controller decides (geometry the law cannot go on with).
Its decisions are :class:`Verdict` values; :class:`Status` names their kinds and
writes a command's status line.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.runtime.observation import Bearings, Image, Observation, Tensor, Triplets

__all__ = ["Status", "Verdict", "Watchdog"]


class Status(enum.StrEnum):
    """The kind of a command's status: its status line up to the colon.

    OK: the law stepped; BETWEEN: a frame between two control periods (the last
    command stands, no fault); WAITING: a fault before the first step (standing
    still); HOLDING: a fault, the last command held; STOPPED: stopped for good.
    """

    OK = "ok"
    BETWEEN = "ok: between control periods"
    WAITING = "waiting"
    HOLDING = "holding"
    STOPPED = "stopped"

    def line(self, why: str = "") -> str:
        """The status line of this kind: ``"<kind>: <why>"``, or the kind alone.

        Parameters
        ----------
        why : str
            Why (the fault or the stop); ignored for OK and BETWEEN.

        Returns
        -------
        str
            A plain string, as :attr:`Command.status` holds it.
        """
        if self in (Status.OK, Status.BETWEEN):
            return self.value
        return f"{self.value}: {why}"

    @classmethod
    def of(cls, line: str) -> Status:
        """The kind of a status line.

        Parameters
        ----------
        line : str
            A command's status, as :meth:`line` writes it.

        Returns
        -------
        Status
            Its kind.

        Raises
        ------
        ValueError
            If the line is of no kind.
        """
        if line in (Status.OK.value, Status.BETWEEN.value):
            return cls(line)
        return cls(line.partition(": ")[0])


@dataclass(frozen=True, slots=True)
class Verdict:
    """A decision of the watchdog: its kind, why, and the error that stopped it."""

    kind: Status
    why: str = ""
    error: Exception | None = None

    @property
    def status(self) -> str:
        """The status line, as the command says it."""
        return self.kind.line(self.why)


class Watchdog:
    """Faults, holds and stops of one controller.

    Parameters
    ----------
    hold_s : float
        How long a fault holds the last command (s) before it stops the robot.
    max_gap_s : float
        The largest time between two steps (s); a later step stops the robot.
    image_shape : tuple of int, optional
        The ``(h, w)`` of the tracker's images, if any: other images are faults.
    """

    def __init__(
        self, hold_s: float, max_gap_s: float, image_shape: tuple | None = None
    ) -> None:
        self.hold_s = hold_s
        self.max_gap_s = max_gap_s
        self.image_shape = image_shape
        #: The latched stop, None while the robot may move.
        self.stopped: Verdict | None = None

    def halt(self, why: str, error: Exception | None = None) -> Verdict:
        """Stop the robot for good.

        Parameters
        ----------
        why : str
            Why (one line).
        error : Exception, optional
            The exception that stopped it, if any.

        Returns
        -------
        Verdict
            The stop, latched as :attr:`stopped`.
        """
        self.stopped = Verdict(Status.STOPPED, why, error)
        return self.stopped

    def clock(
        self, t: float, last_frame: float | None, last_step: float | None
    ) -> Verdict | None:
        """The stop a frame's time calls for, latched, or None.

        The clock going backwards or not finite, or a gap beyond ``max_gap_s``
        since the last step, stops the robot.

        Parameters
        ----------
        t : float
            The frame's time (s).
        last_frame : float or None
            The last frame's time (s), None before the first.
        last_step : float or None
            The last step's time (s), None before the first.

        Returns
        -------
        Verdict or None
            The stop, or None when the clock is fine.
        """
        if not math.isfinite(t) or (last_frame is not None and t < last_frame):
            return self.halt(f"the clock went from {last_frame} s to {t} s")
        if last_step is not None and t - last_step > self.max_gap_s:
            return self.halt(
                f"no step for {t - last_step:.3g} s (more than max_gap_s = "
                f"{self.max_gap_s:g} s: the clock jumped or the loop stalled)"
            )
        return None

    def fault(
        self, obs: Observation | None, u: NDArray[np.float64], odometry: object
    ) -> str | None:
        """Why a due step cannot use its inputs (one line), or None.

        Parameters
        ----------
        obs : Bearings, Triplets, Image, Tensor or None
            The current view; None when the frame is missing.
        u : ndarray
            The odometry as floats, shape (2,) when usable (m/s, rad/s).
        odometry : object
            The odometry as the caller gave it, named in the fault.

        Returns
        -------
        str or None
            The odometry's fault, else the observation's, else None.
        """
        fault = _fault(obs, self.image_shape)
        if u.shape != (2,) or not (math.isfinite(u[0]) and math.isfinite(u[1])):
            fault = f"odometry {odometry!r}: expected two finite numbers (m/s, rad/s)"
        return fault

    def on_fault(self, t: float, fault: str, last_step: float | None) -> Verdict:
        """What a fault does when a step is due: wait, hold, or stop.

        Before the first step the robot waits, standing still; up to ``hold_s``
        after the last step the last command is held; later the robot is stopped,
        for good.

        Parameters
        ----------
        t : float
            The time of the due step (s).
        fault : str
            Why its inputs cannot be used (:meth:`fault`).
        last_step : float or None
            The last step's time (s), None before the first.

        Returns
        -------
        Verdict
            WAITING, HOLDING or STOPPED (latched), with the fault.
        """
        if last_step is None:  # nothing to hold yet: stand still and wait
            return Verdict(Status.WAITING, fault)
        since = t - last_step
        if since <= self.hold_s:
            return Verdict(Status.HOLDING, fault)
        return self.halt(f"{fault}, for {since:.3g} s")


def _fault(obs: Observation | None, shape: tuple | None) -> str | None:
    """Why an observation cannot be used (one line), or None.

    ``shape``: the ``(h, w)`` of the tracker's images, if any.
    """
    if obs is None:
        return "frame missing"
    if isinstance(obs, Bearings):  # the hot path: one array
        return _bearings_fault(obs.theta2)
    if isinstance(obs, Image):
        return _image_fault(obs.image, shape)
    if isinstance(obs, Triplets):
        return _triplets_fault((obs.theta1, obs.theta2, obs.theta3))
    if isinstance(obs, Tensor):
        return None
    return f"unknown observation {type(obs).__name__}"


def _bearings_fault(a: NDArray[np.float64]) -> str | None:
    """Why the bearings of a :class:`Bearings` cannot be used, or None."""
    if a.ndim != 1 or not math.isfinite(float(a.sum())):
        return "bearings not finite, or not 1-D"
    return None


def _image_fault(im: NDArray[np.uint8], shape: tuple | None) -> str | None:
    """Why an image cannot be used, or None (``shape``: the expected ``(h, w)``)."""
    ok = isinstance(im, np.ndarray) and im.dtype == np.uint8
    grey_or_bgr = ok and (im.ndim == 2 or (im.ndim == 3 and im.shape[2] == 3))
    if not grey_or_bgr or im.size == 0:
        return "undecodable image (expected a non-empty uint8 grey or BGR array)"
    if shape is not None and tuple(im.shape[:2]) != shape:
        h, w = im.shape[:2]
        return f"image of {w}x{h} px, expected {shape[1]}x{shape[0]}"
    return None


def _triplets_fault(arrays: tuple[NDArray[np.float64], ...]) -> str | None:
    """Why the bearing arrays of :class:`Triplets` cannot be used, or None."""
    if any(a.ndim != 1 for a in arrays) or len({a.shape for a in arrays}) != 1:
        return "bearings of unequal or wrong shape (expected 1-D arrays of one length)"
    if not all(math.isfinite(float(a.sum())) for a in arrays):
        return "bearings not finite"
    return None
