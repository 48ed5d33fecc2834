"""Closed-loop simulation of both schemes: robot, sensor, estimation, control.

The loop runs at the controller's period (IB: ``1 / ib.rate``; PB: ``pb.Ts``). At
each step the sensor takes the current view, the tensor is estimated from the
bearing triplets, the controller (and for PB the filter) maps it to a command, the
actuators accept it at most at their actuation rate, and the plant moves exactly
under the held command. Ground truth reaches only the plant, the sensor's projection
and the analysis below; never a controller or the filter.

With ``pb.filter = "ekf_fused"`` and the ideal sensor seeing every landmark, the PB
step after the tensor's SVD is one CasADi function (:mod:`tt1d_ctrl.pb_step`, the
same functions composed; ``simulate(..., fused=False)`` runs them one by one).

Start at camera 1 (``scene.camera1 = "initial"``, as in the paper): the tensor is not
determined while camera 2 is at camera 1 (SPEC E13). The IB scheme then drives
straight ahead at ``ib.bootstrap_v`` until the estimate is determined and starts its
references from that first determined measurement; the PB filter only predicts
(from its stated prior) until then. Both choices use no ground truth.

Near the target (camera 2 at camera 3 in position, SPEC E12) the estimate is
undetermined again (paper IB run: every step from about 8.5 s on). The IB law keeps
using it, because its outputs and law (9) survive there (every null-space member has
the same xi and N122 / N112); the PB filter only predicts, because T211 / T121 does
not survive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.alignment import target_bearing_after_straight_motion
from tt1d_ctrl.bearing_sensor import BearingSensor
from tt1d_ctrl.conventions import MEASURED_ELEMENTS, wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError, TrackingLostError
from tt1d_ctrl.metrics import chattering, pose_error
from tt1d_ctrl.robot import Robot
from tt1d_ctrl.scenario import Scenario
from tt1d_ctrl.sensor import T121_ZERO, TensorMeasurement, TensorMeter
from tt1d_ctrl.sliding_mode import Phase, SlidingModeController

__all__ = ["SimulationResult", "make_filter", "simulate"]

#: The turn towards the target ends within this bearing (rad).
ALIGNED = math.radians(1.0)

#: Measured elements of the EKF: (T122, T211, T111) / T121.
MEASURED = np.array(MEASURED_ELEMENTS)
_MEASURED_BLOCK = np.ix_(MEASURED, MEASURED)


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
    """Sensor + tensor meter, in the mode the scenario asks for."""

    def __init__(
        self,
        sc: Scenario,
        camera1: NDArray[np.float64],
        rng,
        period: float,
        frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
    ) -> None:
        if sc.camera.mode == "rendered":  # images -> features -> bearings
            from tt1d_ctrl.rendered_sensor import RenderedSensor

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
        return m

    def figures(self) -> dict:
        """Tracking figures of a rendered camera; empty for the ideal sensor."""
        figures = getattr(self.sensor, "figures", None)
        return figures() if figures is not None else {}


def _camera1(sc: Scenario) -> NDArray[np.float64]:
    if sc.scene.camera1 == "pose":
        return np.array(sc.scene.camera1_pose, dtype=float)
    return np.array(sc.robot.x0, dtype=float)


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
        All parameters (see :mod:`tt1d_ctrl.scenario`).
    progress : callable, optional
        Called as ``progress(step, total)`` after every step (for progress bars).
    frames : callable, optional
        With ``camera.mode = "rendered"``: called as ``frames(step, image)`` with each
        current view (BGR, tracks drawn) for ``--save-frames`` and ``--video``.
    fused : bool, optional
        Run the PB step after the SVD as one CasADi function (:mod:`tt1d_ctrl.pb_step`)
        where it applies: ``pb.filter = "ekf_fused"`` with the ideal sensor seeing
        every landmark (default True). False runs the step object by object; the
        results agree to round-off (tested).

    Returns
    -------
    SimulationResult
        Time-major arrays and the summary.
    """
    period = 1.0 / sc.ib.rate if sc.scheme == "ib" else sc.pb.Ts
    n = max(1, math.ceil(sc.duration / period - 1e-9))
    rng = np.random.default_rng(sc.seed)
    robot = Robot(sc.robot, rng)
    camera1 = _camera1(sc)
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


def _ib_stepper(
    sc: Scenario, res: SimulationResult, robot: Robot, period: float, measure: _Measure
):
    ctrl = SlidingModeController(sc.ib, sc.robot.ell_model)
    res.events.update(loop_closed_s=None)
    remaining: list[float] = []  # the bearing still to turn, once measured

    def step(k: int, t: float, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        m = measure(pose)
        res.N[k], res.determined[k] = m.N, m.determined
        if m.t121_crossed:
            raise DegenerateGeometryError(
                "the normalising element T121 changed sign (the robot crossed "
                "T121 = 0, SPEC §2): the normalised outputs xi jumped through "
                "infinity and the image-based law cannot continue"
            )
        if ctrl.t0 is None:
            if not m.determined:
                if t >= sc.ib.tau:  # the first step could no longer start
                    raise DegenerateGeometryError(
                        f"the tensor is still undetermined at the end of the first "
                        f"step (tau = {sc.ib.tau:g} s): camera 2 never left a "
                        "degenerate configuration (SPEC §8: camera 2 at camera 1, "
                        "or camera 1 at the target)"
                    )
                res.phase[k] = Phase.BOOTSTRAP
                return np.array([sc.ib.bootstrap_v, 0.0])
            if sc.ib.align:
                if not remaining:
                    remaining.append(target_bearing_after_straight_motion(m.N))
                    res.events["target_bearing_deg"] = math.degrees(remaining[0])
                else:  # odometry of the turn so far: the commands executed
                    remaining[0] += robot.u_nominal[1] * period
                if abs(remaining[0]) > ALIGNED:
                    res.phase[k] = Phase.ALIGN
                    return np.array([0.0, -sc.ib.align_gain * remaining[0]])
            ctrl.start(t, m.N)
            res.events["loop_closed_s"] = t
        u, st = ctrl(t, m.N)
        res.outputs[k], res.refs[k], res.s[k] = st.xi, st.ref, st.s
        res.det[k], res.phase[k] = st.det, st.phase
        res.events["switch_time_s"] = ctrl.switch_time
        res.events["step2_start_s"] = ctrl.step2_time
        return u

    return step


def make_filter(sc: Scenario, camera1: NDArray[np.float64]):
    """The PB scheme's filter (``pb.filter``) and its stated prior of the start pose.

    Camera 1 as the filter knows it: the stated prior when camera 1 is the start
    view (``scene.camera1 = "initial"``), else the stated auxiliary pose ``camera1``.

    Parameters
    ----------
    sc : Scenario
        The scenario: its ``pb`` table (filter kind, period, noise and prior
        standard deviations), ``robot.ell_model`` (m, the offset the filter assumes)
        and ``scene.camera1``.
    camera1 : ndarray, shape (3,)
        The pose of camera 1 (m, m, rad), used when it is not the start view.

    Returns
    -------
    filter : TensorEKF or FusedEKF
        Initialised at the prior, with ``R = measurement_sigma^2 I`` by default.
    prior : ndarray, shape (3,)
        ``pb.prior_pose``, or the nominal start ``robot.x0`` (m, m, rad).
    """
    from tt1d_ctrl.ekf import FilterParams, TensorEKF
    from tt1d_ctrl.fused_ekf import FusedEKF

    p = sc.pb
    prior = np.array(p.prior_pose if p.prior_pose is not None else sc.robot.x0)
    c1_hat = prior.copy() if sc.scene.camera1 == "initial" else camera1
    params = FilterParams(
        Ts=p.Ts,
        ell=sc.robot.ell_model,
        c1=c1_hat,
        Q=np.diag(np.square(p.process_sigma)),
        R=np.eye(3) * p.measurement_sigma**2,
        kind="ukf" if p.filter == "ukf" else "ekf",
    )
    filter_class = FusedEKF if p.filter == "ekf_fused" else TensorEKF
    return filter_class(params, prior, np.diag(np.square(p.prior_sigma))), prior


def _pb_parts(sc: Scenario, camera1: NDArray[np.float64], robot: Robot):
    """The PB scheme's filter, its law (13) started at the prior, the belief logger."""
    from tt1d_ctrl.io_linearizing import IOLinearizingController

    ekf, prior = make_filter(sc, camera1)
    ctrl = IOLinearizingController(sc.pb, sc.robot.ell_model)
    ctrl.start(0.0, prior)

    def belief(final: bool):
        """The filter's mean and covariance; at the end, predicted to the last time."""
        if final:
            ekf.advance(robot.u_nominal, None)
        return ekf.mean, ekf.covariance

    return ekf, ctrl, belief


def _pb_stepper(
    sc: Scenario,
    res: SimulationResult,
    camera1: NDArray[np.float64],
    robot: Robot,
    measure: _Measure,
):
    ekf, ctrl, belief = _pb_parts(sc, camera1, robot)
    floor = np.eye(3) * sc.pb.measurement_sigma**2

    def step(k: int, t: float, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        m = measure(pose)
        res.N[k], res.determined[k] = m.N, m.determined
        z = R = None
        if m.determined:
            z = m.N[MEASURED]
            if m.cov is not None:
                R = m.cov[_MEASURED_BLOCK] + floor
        # Predict with the command the robot executed (odometry), then update.
        nis = ekf.advance(robot.u_nominal if k > 0 else None, z, R)
        if z is not None:
            assert res.nis is not None
            res.nis[k] = nis
        x = ekf.mean
        u, err, ref = ctrl(t, x)
        res.outputs[k], res.refs[k], res.s[k] = x[:2], ref, err
        res.phase[k] = 1 if m.determined else 0
        return u

    return step, belief


def _pb_step_applies(sc: Scenario, measure: _Measure) -> bool:
    """The fused step (:mod:`tt1d_ctrl.pb_step`) covers this PB scenario."""
    return (
        sc.pb.filter == "ekf_fused"
        and measure.fixed
        and not measure.analytic
        and not any(sc.camera.center_error)  # not a CasADi function (the model's)
        and sc.pb.measurement_noise in ("estimated", "fixed")
    )


def _pb_fused_stepper(
    sc: Scenario,
    res: SimulationResult,
    camera1: NDArray[np.float64],
    robot: Robot,
    measure: _Measure,
):
    """:func:`_pb_stepper` with everything after the SVD in one CasADi call."""
    from tt1d_ctrl._linear_fit import _null_vectors
    from tt1d_ctrl.functions import Evaluator
    from tt1d_ctrl.fused_ekf import FusedEKF
    from tt1d_ctrl.pb_step import INPUTS, pb_step_function, rows_from_pose_function

    p = sc.pb
    ekf, ctrl, belief = _pb_parts(sc, camera1, robot)
    assert isinstance(ekf, FusedEKF)
    fixed = measure.meter.fixed_views
    assert isinstance(measure.sensor, BearingSensor) and fixed is not None
    sensor = measure.sensor
    pre = Evaluator(rows_from_pose_function(fixed.n))  # the view and its rows
    pose_arg, z_arg = pre.inputs[0], pre.inputs[3]
    pre.inputs[1][...], pre.inputs[2][...] = (
        sensor.landmarks[:, :2],
        sensor.params.noise,
    )
    pre.inputs[5][...], pre.inputs[6][...] = fixed.contractions
    ev = Evaluator(pb_step_function())
    arg = {name: ev.inputs[i] for i, name in enumerate(INPUTS)}
    fp = ekf.params
    constants = {
        "n": fixed.n, "Q": fp.Q, "Ts": fp.Ts, "ell": fp.ell, "R": fp.R,
        "use_cov": p.measurement_noise == "estimated",
        "floor": np.eye(3) * p.measurement_sigma**2, "min_gap": sc.sensor.min_gap,
        "gate": math.inf if fp.gate_nis is None else fp.gate_nis, "c1": fp.c1,
        "k": p.k,
    }  # fmt: skip
    for name, value in constants.items():
        arg[name][...] = value
    x_arg, P_arg, u_arg, predict = arg["x"], arg["P"], arg["u"], arg["predict"]
    ref_arg, rate_arg, vt_arg, s_arg = arg["ref"], arg["rate"], arg["vt"], arg["s"]
    assert res.nis is not None
    nis_log = res.nis

    def step(k: int, t: float, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        pose_arg[...] = pose
        sensor.draw(z_arg)
        s, vt = _null_vectors(pre.run()[0])
        vt_arg[...], s_arg[...] = vt, s
        x_arg[...], P_arg[...] = ekf.mean, ekf.covariance
        u_arg[...], predict[...] = robot.u_nominal, k > 0
        ref_arg[...], rate_arg[...] = ctrl.feedforward(t)
        x, P, u, err, N, _, determined, degenerate, nis, _ = ev.run()
        if determined[0]:
            if degenerate[0]:
                raise DegenerateGeometryError(T121_ZERO)
            nis_log[k] = nis[0]
        ekf.set_state(x, P)
        res.N[k], res.determined[k] = N, determined[0]
        res.outputs[k], res.refs[k], res.s[k] = x[:2], ref_arg, err
        res.phase[k] = determined[0]
        return u.copy()

    return step, belief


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
