"""The per-step control of both schemes: from the current view to a command.

One concept: the step of :class:`~tt1d_ctrl.runtime.controller.RuntimeController`,
which the simulator drives like any other client. A stepper is called as ``step(k,
t, obs)``: it turns the observation of the current view into a tensor measurement
(:class:`~tt1d_ctrl.runtime.estimator.Estimator`), logs it, and hands it to the
scheme's components (:mod:`tt1d_ctrl.contracts`): :class:`ImageStepper` to an
image-based law, :class:`PoseStepper` to a pose filter and then a pose law. Each
knows the plant only by odometry, and never sees a pose.

Near the target (camera 2 at camera 3 in position, theory E12) the estimate is
undetermined again (paper IB run: every step from about 8.5 s on). The image-based
laws keep using it, because their outputs survive there; the pose filter only
predicts, because T211 / T121 does not survive.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import MEASURED_ELEMENTS
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.observation import Observation

__all__ = ["MEASURED", "ImageStepper", "PoseStepper", "StepLog", "Stepper"]


class StepLog(Protocol):
    """Where a stepper logs each step: time-major arrays, one row per step ``k``.

    :class:`~tt1d_ctrl.sim.result.SimulationResult` is one; ``N`` (n, 8),
    ``determined`` (n,), ``law`` (n, c): the law's columns (NaN where it computed
    none), ``outputs``, ``refs``, ``s`` (n, 2), ``det`` (n,): the package's own
    laws' terms for their analyses, ``phase`` (n,), ``nis`` (n,) or None, and the
    ``events`` dictionary.
    """

    N: NDArray[np.float64]
    determined: NDArray[np.bool_]
    law: NDArray[np.float64]
    outputs: NDArray[np.float64]
    refs: NDArray[np.float64]
    s: NDArray[np.float64]
    det: NDArray[np.float64]
    phase: NDArray[np.int_]
    nis: Any
    events: dict


class Stepper(Protocol):
    """One scheme's step: ``step(k, t, obs)`` to a command ``(v, omega)``.

    ``coast(odometry, periods)`` accounts for periods without a step; ``belief``
    is None (IB) or returns the pose filter's ``(mean, covariance)``, at the end
    predicted over the last command (``belief(True)``); ``law`` the law stepped.
    """

    law: Any
    belief: Callable[[bool], tuple] | None

    def __call__(self, k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        """The command for the view ``obs`` at step ``k``, ``t`` s after the first.

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        obs : Observation
            The current view.

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        ...

    def coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Account for ``periods`` periods without a step, under ``odometry``.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """
        ...


#: The command the robot last executed (m/s, rad/s): odometry, all a stepper knows
#: of the plant.
Odometry = Callable[[], NDArray[np.float64]]

#: Measured elements of the pose filters: (T122, T211, T111) / T121.
MEASURED = np.array(MEASURED_ELEMENTS)
_MEASURED_BLOCK = np.ix_(MEASURED, MEASURED)


class ImageStepper:
    """The IB step: the tensor measurement of each view to an image-based law.

    Parameters
    ----------
    law : ImageLaw
        The law (:class:`~tt1d_ctrl.contracts.ImageLaw`).
    estimate : Estimator
        The measurement path.
    log : StepLog
        Where each step's measurement is logged.
    """

    belief = None

    def __init__(self, law: Any, estimate: Estimator, log: StepLog) -> None:
        self.law = law
        self._estimate = estimate
        self._log = log

    def __call__(self, k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        """The law's command for the view ``obs`` at step ``k``.

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        obs : Observation
            The current view.

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        m = self._estimate(obs)
        res = self._log
        res.N[k], res.determined[k] = m.N, m.determined
        return self.law.step(k, t, m)

    def coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Periods without a step, as the law accounts for them.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """
        self.law.coast(odometry, periods)


class PoseStepper:
    """The PB step: the filter's update on the measured elements, then a pose law.

    Parameters
    ----------
    law : PoseLaw
        The pose law (:class:`~tt1d_ctrl.contracts.PoseLaw`).
    pose_filter : PoseFilter
        The filter (:class:`~tt1d_ctrl.contracts.PoseFilter`), at its prior.
    estimate : Estimator
        The measurement path (with the covariance of ``N`` where ``R`` is estimated).
    log : StepLog
        Where each step is logged (``nis`` at the updates).
    odometry : callable
        The command the robot executed over the last period (m/s, rad/s).
    floor : ndarray, shape (3, 3)
        Added to the estimated covariance of the measured elements (``R``'s floor).
    """

    def __init__(
        self,
        law: Any,
        pose_filter: Any,
        estimate: Estimator,
        log: StepLog,
        odometry: Odometry,
        floor: NDArray[np.float64],
    ) -> None:
        self.law = law
        self.filter = pose_filter
        self._estimate = estimate
        self._log = log
        self._odometry = odometry
        self._floor = floor

    def __call__(self, k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        """Predict with the executed command, update, and step the pose law.

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        obs : Observation
            The current view.

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        m = self._estimate(obs)
        res, f = self._log, self.filter
        res.N[k], res.determined[k] = m.N, m.determined
        z = R = None
        if m.determined:
            z = m.N[MEASURED]
            if m.cov is not None:
                R = m.cov[_MEASURED_BLOCK] + self._floor
        nis = f.advance(self._odometry() if k > 0 else None, z, R)
        if z is not None:
            assert res.nis is not None
            res.nis[k] = nis
        u = self.law.step(k, t, f.mean, f.covariance)
        res.phase[k] = 1 if m.determined else 0
        return u

    def coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Predict-only steps with the executed command.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """
        for _ in range(periods):
            self.filter.advance(odometry, None)

    def belief(self, final: bool) -> tuple:
        """The filter's mean and covariance; at the end, predicted to the last time.

        Parameters
        ----------
        final : bool
            Predict over the last executed command first (the run's end).

        Returns
        -------
        mean : ndarray, shape (3,)
        covariance : ndarray, shape (3, 3)
        """
        if final:
            self.filter.advance(self._odometry(), None)
        return self.filter.mean, self.filter.covariance
