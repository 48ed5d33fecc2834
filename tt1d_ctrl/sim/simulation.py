"""Closed-loop simulation of both schemes: robot, sensor, estimation, control.

The loop runs at the controller's period (IB: ``1 / ib.rate``; PB: ``pb.Ts``). At
each step the sensor takes the current view, the tensor is estimated from the
bearing triplets, the controller (and for PB the filter) maps it to a command, the
actuators accept it at most at their actuation rate, and the plant moves exactly
under the held command. Ground truth reaches only the plant, the sensor's projection
and the analysis below; never a controller or the filter.

This module holds the loop, the result record (:class:`SimulationResult`), the
sensor wrapper and the analysis of a run (:func:`summarize`). The step of each
scheme, from the current view to a command (the IB bootstrap and alignment, the PB
filter and its fused CasADi step, behaviour at camera 1 and near the target), is in
:mod:`tt1d_ctrl.sim.steppers`; :func:`make_filter` is re-exported from there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError, TrackingLostError
from tt1d_ctrl.sim.bearing_sensor import BearingSensor
from tt1d_ctrl.sim.meter import TensorMeasurement, TensorMeter
from tt1d_ctrl.sim.metrics import chattering, pose_error
from tt1d_ctrl.sim.robot import Robot
from tt1d_ctrl.sim.scenario import Scenario

# The "x as x" imports re-export names that lived here before the split.
from tt1d_ctrl.sim.steppers import _MEASURED_BLOCK as _MEASURED_BLOCK
from tt1d_ctrl.sim.steppers import ALIGNED as ALIGNED
from tt1d_ctrl.sim.steppers import MEASURED as MEASURED
from tt1d_ctrl.sim.steppers import (
    _ib_stepper,
    _pb_fused_stepper,
    _pb_step_applies,
    _pb_stepper,
    make_filter,
)
from tt1d_ctrl.sim.steppers import _pb_parts as _pb_parts

__all__ = ["SimulationResult", "make_filter", "simulate"]


@dataclass(slots=True)
class SimulationResult:
    """Time-major record of a run (``n`` control steps, ``n + 1`` poses).

    Attributes
    ----------
    t : (n + 1,) s.  x : (n + 1, 3) true camera pose (m, m, rad).
    u : (n, 2) command executed by the robot (m/s, rad/s).
    N : (n, 8) measured normalised tensor (zeros where not ``determined``).
    determined : (n,) bool.  outputs, refs : (n, 2) controlled outputs and references
    (IB: xi; PB: estimated position, m).  s : (n, 2) IB sliding surfaces or PB
    tracking errors.  det : (n,) det of the IB decoupling matrix.  phase : (n,) int.
    x_hat : (n + 1, 3) and sigma : (n + 1, 3) PB estimate and its standard deviations
    (None for IB).  nees, nis : (n,) PB filter consistency (nan before updates).
    tracking : dict, figures of the rendered camera's image chain (empty for the
    ideal sensor).  summary : dict, the run's figures (see :func:`summarize`).
    """

    scenario: Scenario
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    N: NDArray[np.float64]
    determined: NDArray[np.bool_]
    outputs: NDArray[np.float64]
    refs: NDArray[np.float64]
    s: NDArray[np.float64]
    det: NDArray[np.float64]
    phase: NDArray[np.int_]
    x_hat: NDArray[np.float64] | None = None
    sigma: NDArray[np.float64] | None = None
    nis: NDArray[np.float64] | None = None
    nees: NDArray[np.float64] | None = None
    events: dict[str, float | None] = field(default_factory=dict)
    tracking: dict = field(default_factory=dict)
    stopped: str | None = None
    summary: dict = field(default_factory=dict)

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` control steps (after a stop).

        In place: arrays of ``n + 1`` samples (``t``, ``x``, ...) keep ``steps + 1``
        rows, arrays of ``n`` steps keep ``steps`` rows.

        Parameters
        ----------
        steps : int
            Number of control steps to keep, ``0 <= steps <= n``.
        """
        n = self.u.shape[0]
        for f in fields(self):
            a = getattr(self, f.name)
            if isinstance(a, np.ndarray):
                setattr(
                    self, f.name, a[: steps + 1] if a.shape[0] == n + 1 else a[:steps]
                )


def _allocate(sc: Scenario, n: int) -> SimulationResult:
    pb = sc.scheme == "pb"
    return SimulationResult(
        scenario=sc,
        t=np.zeros(n + 1),
        x=np.zeros((n + 1, 3)),
        u=np.zeros((n, 2)),
        N=np.zeros((n, 8)),
        determined=np.zeros(n, dtype=bool),
        outputs=np.zeros((n, 2)),
        refs=np.zeros((n, 2)),
        s=np.zeros((n, 2)),
        det=np.zeros(n),
        phase=np.zeros(n, dtype=int),
        x_hat=np.zeros((n + 1, 3)) if pb else None,
        sigma=np.zeros((n + 1, 3)) if pb else None,
        nis=np.full(n, np.nan) if pb else None,
        nees=np.full(n, np.nan) if pb else None,
    )


class _Measure:
    """Sensor + tensor meter, in the mode the scenario asks for.

    With the rendered camera the covariance of ``N`` (the PB filter's ``R``) is
    multiplied by ``camera.redetect_every``: a tracked bearing carries the drift of
    its track since the last re-anchoring, the same error for up to that many frames,
    which the residuals of one frame cannot see. Counting those frames as independent
    made the filter overconfident (paper_pb_rendered, seeds 0-11: mean NEES 1.5-11.3,
    down to 64 % of the y errors within 3 sigma); as one measurement's worth of
    information it is consistent or conservative (mean NEES 0.17-1.65, all within 3
    sigma).
    """

    def __init__(
        self,
        sc: Scenario,
        camera1: NDArray[np.float64],
        rng,
        period: float,
        frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
    ) -> None:
        if sc.camera.mode == "rendered":  # images -> features -> bearings
            from tt1d_ctrl.sim.rendered_sensor import RenderedSensor

            self.sensor: BearingSensor | RenderedSensor = RenderedSensor(
                sc.scene.landmarks(),
                camera1,
                sc.camera,
                sc.sensor,
                start=np.array(sc.robot.x0),
                seed=sc.seed,
                period=period,
                frames=frames,
            )
        else:
            self.sensor = BearingSensor(
                sc.scene.landmarks(), camera1, sc.sensor, rng, camera=sc.camera
            )
        with_cov = sc.scheme == "pb" and sc.pb.measurement_noise == "estimated"
        self.meter = TensorMeter(sc.sensor, camera1, seed=sc.seed, covariance=with_cov)
        self.analytic = sc.sensor.mode == "analytic"
        rendered = sc.camera.mode == "rendered"
        self.cov_scale = float(sc.camera.redetect_every) if rendered else 1.0
        # Every landmark in every view: views 1 and 3 are contracted once.
        self.fixed = isinstance(self.sensor, BearingSensor) and self.sensor.complete
        if self.fixed and not self.analytic:
            self.meter.fix_views(self.sensor.theta1, self.sensor.theta3)

    def __call__(self, pose: NDArray[np.float64]) -> TensorMeasurement:
        if self.analytic:
            return self.meter.analytic(pose)
        if self.fixed:
            assert isinstance(self.sensor, BearingSensor)
            return self.meter.estimate_current(self.sensor.current(pose))
        th1, th2, th3, _ = self.sensor.measure(pose)
        m = self.meter.estimate(th1, th2, th3)
        if m.determined and not getattr(self.sensor, "determined", True):
            # the rendered sensor also checks s[-2] against its noise floor: at
            # camera 1 its current image copies the initial one (SPEC §8, E13)
            m = replace(m, determined=False)
        if m.cov is not None and self.cov_scale != 1.0:
            m = replace(m, cov=m.cov * self.cov_scale)
        return m

    def figures(self) -> dict:
        """Tracking figures of a rendered camera; empty for the ideal sensor."""
        figures = getattr(self.sensor, "figures", None)
        return figures() if figures is not None else {}


def simulate(
    sc: Scenario,
    *,
    progress: Callable[[int, int], None] | None = None,
    frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
    fused: bool = True,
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
        (:mod:`tt1d_ctrl.sim.pb_step`) where it applies: ``pb.filter = "ekf_fused"``
        with the ideal sensor seeing every landmark (default True). False runs the step
        object by object; the results agree to round-off (tested).

    Returns
    -------
    SimulationResult
        Time-major arrays and the summary.
    """
    period = 1.0 / sc.ib.rate if sc.scheme == "ib" else sc.pb.Ts
    n = max(1, math.ceil(sc.duration / period - 1e-9))
    rng = np.random.default_rng(sc.seed)
    robot = Robot(sc.robot, rng)
    camera1 = sc.camera1()
    measure = _Measure(sc, camera1, rng, period, frames)
    res = _allocate(sc, n)
    res.x[0] = robot.x
    if sc.scheme == "ib":
        step, belief = _ib_stepper(sc, res, robot, period, measure), None
    elif fused and _pb_step_applies(sc, measure):
        step, belief = _pb_fused_stepper(sc, res, camera1, robot, measure)
    else:
        step, belief = _pb_stepper(sc, res, camera1, robot, measure)
    # PB: the filter's covariance at every step (NEES and sigma after the run)
    P_hat = np.zeros((n + 1, 3, 3) if belief is not None else (0, 3, 3))
    for k in range(n):
        t = k * period
        try:
            u = step(k, t, robot.x)
        except (DegenerateGeometryError, TrackingLostError) as exc:
            # A stop, not a crash: the loop cannot go on without driving on garbage.
            if k == 0:
                raise
            res.stopped = f"stopped at t = {t:.2f} s: {exc}"
            res.truncate(k)
            n = k
            break
        if belief is not None:
            res.x_hat[k], P_hat[k] = belief(False)  # type: ignore[index]
        robot.command(u)
        res.u[k] = robot.u
        robot.advance(period)
        res.t[k + 1] = robot.t
        res.x[k + 1] = robot.x
        if progress is not None:
            progress(k + 1, n)
    if belief is not None:
        res.x_hat[n], P_hat[n] = belief(True)  # type: ignore[index]
        _belief_statistics(res, P_hat[: n + 1])
    res.tracking = measure.figures()
    res.summary = summarize(res, period)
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
    dur = float(res.t[-1])
    out = {
        "scheme": sc.scheme,
        "x0": [sc.robot.x0[0], sc.robot.x0[1], math.degrees(sc.robot.x0[2])],
        "final_pose": [float(final[0]), float(final[1]), math.degrees(final[2])],
        "position_error_m": pos_err,
        "orientation_error_deg": math.degrees(ang_err),
        "converged": bool(
            res.stopped is None
            and pos_err <= sc.tolerances.position
            and ang_err <= sc.tolerances.orientation
        ),
        "stopped": res.stopped,
        "duration_s": dur,
        "control_rate_hz": 1.0 / period,
        "actuation_rate_hz": sc.robot.actuation_rate,
        "steps": int(res.u.shape[0]),
        "max_abs_v": float(np.abs(res.u[:, 0]).max()),
        "max_abs_omega": float(np.abs(res.u[:, 1]).max()),
        "chattering": chattering(res.u, dur),
        "sensor_mode": sc.sensor.mode,
        "camera_mode": sc.camera.mode,
        "undetermined_steps": int((~res.determined).sum()),
    }
    if sc.scheme == "ib":
        out["switch_time_s"] = res.events.get("switch_time_s")
        out["step2_start_s"] = res.events.get("step2_start_s")
        out["loop_closed_s"] = res.events.get("loop_closed_s")
    else:
        assert res.x_hat is not None
        e = res.x[-1] - res.x_hat[-1]
        out["estimation_error_m"] = float(np.hypot(e[0], e[1]))
        out["estimation_error_deg"] = math.degrees(abs(float(wrap_angle(e[2]))))
        assert res.nees is not None
        out["mean_nees"] = float(np.nanmean(res.nees))
    out.update(res.tracking)
    return out
