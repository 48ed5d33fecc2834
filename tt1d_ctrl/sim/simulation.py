"""Closed-loop simulation of both schemes: robot, sensor, estimation, control.

The loop runs at the controller's period (IB: ``1 / ib.rate``; PB: ``pb.Ts``). At
each step the sensor takes the current view, the tensor is estimated from the
bearing triplets, the controller (and for PB the filter) maps it to a command, the
actuators accept it at most at their actuation rate, and the plant moves exactly
under the held command. Ground truth reaches only the plant, the sensor's projection
and the analysis below; never a controller or the filter.

This module holds the loop and the analysis of a run (:func:`summarize`); the
controller, its law and the PB filter are built from the scenario's components by
:mod:`tt1d_ctrl.assembly.build` (:func:`make_controller`, :func:`make_filter`, both
re-exported here). The record is
:class:`~tt1d_ctrl.sim.result.SimulationResult` (re-exported here), the sensor
:class:`~tt1d_ctrl.sim.measure.Measure`. The control is the runtime controller a
robot runs (:class:`~tt1d_ctrl.runtime.controller.RuntimeController`: tracking,
tensor estimate, filter and law, :mod:`tt1d_ctrl.runtime.steppers`), given each
step's time, observation and odometry; the simulator is one of its clients.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.assembly.build import make_controller, make_filter, prior_of_start
from tt1d_ctrl.assembly.design import warn_design
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.runtime.controller import Command, SafetyParams
from tt1d_ctrl.runtime.observation import Observation
from tt1d_ctrl.sim.measure import Measure
from tt1d_ctrl.sim.metrics import chattering, envelope, judged, pose_error
from tt1d_ctrl.sim.result import SimulationResult, allocate
from tt1d_ctrl.sim.robot import Robot
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.vision.camera_params import bearing_method

__all__ = [
    "Run",
    "SimulationResult",
    "control_period",
    "make_controller",
    "make_filter",
    "prior_of_start",
    "simulate",
]


def simulate(
    sc: Scenario,
    *,
    progress: Callable[[int, int], None] | None = None,
    frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
    fused: bool = True,
    observations: Callable[[int, Observation], None] | None = None,
    references: Callable[[dict[str, NDArray]], None] | None = None,
    warn: bool = True,
) -> SimulationResult:
    """Run the closed loop of a scenario.

    Parameters
    ----------
    sc : Scenario
        All parameters (see :mod:`tt1d_ctrl.sim.scenario`).
    progress : callable, optional
        Called as ``progress(step, total)`` after every step (for progress bars).
    frames : callable, optional
        With ``camera.mode = "rendered"``: called as ``frames(step, image)`` with each
        current view (BGR, tracks drawn) for ``--save-frames`` and ``--video``.
    fused : bool, optional
        Run the PB step after the SVD as one CasADi function
        (:mod:`tt1d_ctrl.runtime.pb_step`) where it applies: ``pb.filter =
        "ekf_fused"`` with the ideal sensor seeing every landmark (default True).
        False runs the step object by object; the results agree to round-off
        (tested).
    observations : callable, optional
        Called as ``observations(step, obs)`` with each observation the controller
        is given (bearings, triplets, a rendered image, or the exact tensor), e.g. to
        record the run as a ROS 2 bag (:mod:`tt1d_ctrl.bags`).
    references : callable, optional
        Called once with what the controller's estimator is made from: with rendered
        images the tracker's reference images (``"target"``, ``"initial"`` and, when
        camera 1 is not the start, ``"start"``; grey uint8); with the ideal sensor
        seeing every landmark, the fixed views' bearings ``"theta1"``, ``"theta3"``
        (rad).
    warn : bool
        Raise the scenario's design warnings first (the package's own reruns of a
        scenario's variants, and a CLI that has said them, pass False).

    Returns
    -------
    SimulationResult
        Time-major arrays and the summary.

    Warns
    -----
    DesignWarning
        Where the scenario is outside its components' design
        (:func:`~tt1d_ctrl.assembly.design.design_warnings`), before the run.
    """
    if warn:
        warn_design(sc)
    run = Run(sc, frames=frames, fused=fused)
    measure, robot, period = run.measure, run.robot, run.period
    if references is not None:
        if hasattr(measure.sensor, "references"):
            references(measure.sensor.references)
        elif measure.estimator.views is not None:
            theta1, theta3 = measure.estimator.views
            references({"theta1": theta1, "theta3": theta3})
    for k in range(run.n):
        t = k * period
        obs = measure(robot.x)
        if observations is not None:
            observations(k, obs)
        cmd = run.ctrl.step(t, obs, robot.u_nominal)
        measure.after_step()
        if not run.act(k, t, cmd):
            break
        robot.advance(period)
        run.moved(k)
        if progress is not None:
            progress(k + 1, run.n)
    return run.finish()


def control_period(sc: Scenario) -> float:
    """The controller's period of a scenario.

    Parameters
    ----------
    sc : Scenario
        Its scheme and, for IB, ``ib.rate`` (Hz), for PB ``pb.Ts`` (s).

    Returns
    -------
    float
        ``1 / ib.rate`` (IB) or ``pb.Ts`` (PB), in seconds.
    """
    return sc.period


class Run:
    """One run's parts and its step bookkeeping, shared by the two engines.

    :func:`simulate` steps one run; the batched engine (:mod:`tt1d_ctrl.sim.batch`)
    steps many in lockstep.

    Parameters
    ----------
    sc : Scenario
        The run.
    frames : callable, optional
        As :func:`simulate`.
    fused : bool
        As :func:`simulate`.

    Attributes
    ----------
    period : float
        Control period (s).
    n : int
        Control steps planned; the steps run once :meth:`act` has stopped it.
    robot : Robot
        The plant (the run's random stream is shared with the sensor).
    measure : Measure
        The sensor and the controller's estimator.
    res : SimulationResult
        The record, allocated for ``n`` steps.
    ctrl : RuntimeController
        The controller, logging into ``res``.
    """

    def __init__(
        self,
        sc: Scenario,
        *,
        frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
        fused: bool = True,
    ) -> None:
        self.period = period = control_period(sc)
        self.n = n = sc.steps
        rng = np.random.default_rng(sc.seed)
        self.robot = Robot(sc.robot, rng)
        self.measure = Measure(sc, sc.camera1(), rng, period, frames)
        self.res = res = allocate(sc, n)
        res.x[0] = self.robot.x
        self.ctrl = make_controller(
            sc,
            self.measure.estimator,
            res,
            fused=fused,
            # the simulator's clock is exact and every frame arrives
            safety=SafetyParams(hold_s=0.0, max_gap_s=2.0 * period),
        )
        # PB: the filter's covariance at every step (NEES and sigma after the run)
        pb = self.ctrl.belief is not None
        self._P_hat = np.zeros((n + 1, 3, 3) if pb else (0, 3, 3))

    def act(self, k: int, t: float, cmd: Command) -> bool:
        """Carry out the controller's command of step ``k`` at ``t`` (s).

        Parameters
        ----------
        k : int
            The step.
        t : float
            Its time (s).
        cmd : Command
            What the controller answered.

        Returns
        -------
        bool
            False when the command stops the run (the record is truncated to ``k``
            steps); True after the belief is logged, the command offered to the robot
            and the executed one logged.

        Raises
        ------
        Exception
            A stop at the first step raises its error (or a ``RuntimeError`` with
            its status): the run cannot start.
        """
        res = self.res
        if cmd.stopped:
            # A stop, not a crash: the loop cannot go on without driving on garbage.
            if k == 0:  # a run that cannot start: no record to keep
                raise cmd.error or RuntimeError(
                    f"the run stopped at its first step: {cmd.status}"
                )
            res.stopped = f"stopped at t = {t:.2f} s: {cmd.error or cmd.status}"
            res.truncate(k)
            self.n = k
            return False
        belief = self.ctrl.belief
        if belief is not None:
            res.x_hat[k], self._P_hat[k] = belief(False)  # type: ignore[index]
        self.robot.command(np.array([cmd.v, cmd.omega]))
        res.u[k] = self.robot.u
        return True

    def moved(self, k: int) -> None:
        """Log the pose the robot reached at the end of step ``k``.

        Parameters
        ----------
        k : int
            The step just executed.
        """
        self.res.t[k + 1] = self.robot.t
        self.res.x[k + 1] = self.robot.x

    def finish(self) -> SimulationResult:
        """Close the run: the PB filter's last belief and statistics, the summary.

        Returns
        -------
        SimulationResult
            The record.
        """
        res, n = self.res, self.n
        if self.ctrl.belief is not None:
            res.x_hat[n], self._P_hat[n] = self.ctrl.finish(self.robot.u_nominal)  # type: ignore[index,misc]
            _belief_statistics(res, self._P_hat[: n + 1])
        res.tracking = self.measure.figures()
        res.summary = summarize(res, self.period)
        return res


def _belief_statistics(res: SimulationResult, P: NDArray[np.float64]) -> None:
    """Standard deviations and NEES of the logged beliefs (P: (n + 1, 3, 3))."""
    assert res.x_hat is not None and res.sigma is not None and res.nees is not None
    res.sigma[...] = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
    e = res.x[:-1] - res.x_hat[:-1]
    e[:, 2] = wrap_angle(e[:, 2])
    res.nees[...] = np.einsum(
        "ni,ni->n", e, np.linalg.solve(P[:-1], e[..., None])[..., 0]
    )


def summarize(res: SimulationResult, period: float) -> dict:
    """The figures of ``summary.json`` (units in the key names)."""
    sc = res.scenario
    final = res.x[-1]
    pos_err, ang_err = pose_error(final)
    tol = sc.tolerances
    env_pos, env_ang = envelope(res.t, res.x, tol.window)
    dur = float(f"{res.t[-1]:.12g}")  # the sum of the periods, without its round-off
    out = {
        "scheme": sc.scheme,
        "x0_m_m_deg": [sc.robot.x0[0], sc.robot.x0[1], math.degrees(sc.robot.x0[2])],
        "final_pose_m_m_deg": [
            float(final[0]),
            float(final[1]),
            math.degrees(final[2]),
        ],
        "position_error_m": pos_err,
        "orientation_error_deg": math.degrees(ang_err),
        "envelope_position_m": env_pos,
        "envelope_orientation_deg": math.degrees(env_ang),
        "envelope_window_s": tol.window,
        "converged": bool(  # judged over a whole window: a shorter run is not
            res.stopped is None
            and judged(dur, tol.window)
            and env_pos <= tol.position
            and env_ang <= tol.orientation
        ),
        "stopped": res.stopped,
        "duration_s": dur,
        "control_rate_hz": 1.0 / period,
        "actuation_rate_hz": sc.robot.actuation_rate,
        "steps": int(res.u.shape[0]),
        "max_abs_v_mps": float(np.abs(res.u[:, 0]).max()),
        "max_abs_omega_radps": float(np.abs(res.u[:, 1]).max()),
        "chattering": chattering(res.u, dur),
        "sensor_mode": sc.sensor.mode,
        "camera_mode": sc.camera.mode,
        "camera_bearings": bearing_method(sc.camera),
        "undetermined_steps": int((~res.determined).sum()),
    }
    if sc.scheme == "ib":
        out["switch_time_s"] = res.events.get("switch_time_s")
        out["step2_start_s"] = res.events.get("step2_start_s")
        out["loop_closed_s"] = res.events.get("loop_closed_s")
        out["phi1_deg"] = res.events.get("phi1_deg", math.degrees(sc.ib.phi1))
    else:
        assert res.x_hat is not None
        e = res.x[-1] - res.x_hat[-1]
        out["estimation_error_m"] = float(np.hypot(e[0], e[1]))
        out["estimation_error_deg"] = math.degrees(abs(float(wrap_angle(e[2]))))
        assert res.nees is not None
        out["mean_nees"] = float(np.nanmean(res.nees))
        prior = prior_of_start(sc)
        out["prior_pose_m_m_deg"] = [
            float(prior[0]),
            float(prior[1]),
            math.degrees(prior[2]),
        ]
        d = prior - np.asarray(sc.robot.x0)
        out["prior_error_m"] = float(np.hypot(d[0], d[1]))
        out["prior_error_deg"] = math.degrees(abs(float(wrap_angle(d[2]))))
    out.update(res.tracking)
    return out
