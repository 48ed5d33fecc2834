"""The per-step control logic of both schemes: from the current view to a command.

One concept: the step of :class:`~tt1d_ctrl.runtime.controller.RuntimeController`,
which the simulator drives like any other client. Each stepper returns ``step(k, t,
obs)``, which turns the observation of the current view into a tensor measurement
(:class:`~tt1d_ctrl.runtime.estimator.Estimator`), maps it to a command (IB: the
polar law or the sliding-mode laws (7)-(9), with the bootstrap and alignment; PB: the
filter and law (13)) and logs the step into a record (:class:`StepLog`). Each is
given its own parameters (the law's table, the offset ``ell`` the model assumes, the
PB filter), never a scenario, and knows the plant only by odometry.

With ``pb.filter = "ekf_fused"`` and bearings against fixed views, the PB step after
the tensor's SVD is one CasADi function (:mod:`tt1d_ctrl.runtime.pb_step`, the same
functions composed; ``fused=False`` runs them one by one).

Start at camera 1 (``scene.camera1 = "initial"``, as in the paper): the tensor is not
determined while camera 2 is at camera 1 (theory E13). The IB scheme then drives
straight ahead at ``ib.bootstrap_v`` until the estimate is determined and starts its
references from that first determined measurement; the PB filter only predicts
(from its stated prior) until then. Both choices use no ground truth.

Near the target (camera 2 at camera 3 in position, theory E12) the estimate is
undetermined again (paper IB run: every step from about 8.5 s on). The IB law keeps
using it, because its outputs and law (9) survive there (every null-space member has
the same xi and N122 / N112); the PB filter only predicts, because T211 / T121 does
not survive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.alignment import target_bearing_after_straight_motion
from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.control.io_linearizing import IOLinearizingController, PBParams
from tt1d_ctrl.control.polar import PolarController
from tt1d_ctrl.control.sliding_mode import IBParams, Phase, SlidingModeController
from tt1d_ctrl.conventions import MEASURED_ELEMENTS
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.meter import T121_ZERO, TensorMeasurement
from tt1d_ctrl.runtime.observation import Bearings, Observation

__all__ = ["ALIGNED", "MEASURED", "StepLog"]


class StepLog(Protocol):
    """Where a stepper logs each step: time-major arrays, one row per step ``k``.

    :class:`~tt1d_ctrl.sim.result.SimulationResult` is one; ``N`` (n, 8),
    ``determined`` (n,), ``outputs``, ``refs``, ``s`` (n, 2), ``det`` (n,), ``phase``
    (n,), ``nis`` (n,) or None, and the ``events`` dictionary.
    """

    N: NDArray[np.float64]
    determined: NDArray[np.bool_]
    outputs: NDArray[np.float64]
    refs: NDArray[np.float64]
    s: NDArray[np.float64]
    det: NDArray[np.float64]
    phase: NDArray[np.int_]
    nis: Any
    events: dict


#: The command the robot last executed (m/s, rad/s): odometry, all a stepper knows
#: of the plant. A stepper never sees a pose, only observations of the current view.
Odometry = Callable[[], NDArray[np.float64]]

#: The turn towards the target ends within this bearing (rad).
ALIGNED = math.radians(1.0)

#: Measured elements of the EKF: (T122, T211, T111) / T121.
MEASURED = np.array(MEASURED_ELEMENTS)
_MEASURED_BLOCK = np.ix_(MEASURED, MEASURED)


def _undetermined(
    first: str, m: TensorMeasurement, t: float, ib: IBParams, min_gap: float
) -> DegenerateGeometryError:
    """The stop of an IB run whose tensor was not (often enough) determined by ``tau``.

    Two causes look alike to the meter, and the message names both with what the
    controller knows: the straight bootstrap's length (its commanded speed over the
    time) and, when the last estimate was undetermined, its singular-value gap
    against the determination's ratio.
    """
    gap = (
        ""
        if m.determined
        else f", and the last estimate's singular-value gap {m.gap:.3g} < "
        f"sensor.min_gap = {min_gap:g}"
    )
    return DegenerateGeometryError(
        f"{first}: {ib.bootstrap_v * t:.2g} m of straight bootstrap{gap}: either "
        "camera 2 never left a degenerate configuration (theory §8: camera 2 at "
        "camera 1, or camera 1 at the target) or the bearing noise hides the "
        "geometry (sensor.noise_deg)"
    )


def _ib_stepper(
    ib: IBParams,
    ell: float,
    res: StepLog,
    odometry: Odometry,
    period: float,
    estimate: Estimator,
):
    """The IB step of ``ib.law``: the polar law, or the paper's sliding mode."""
    if ib.law == "polar":
        return _ib_polar_stepper(ib, res, odometry, period, estimate)
    return _ib_sliding_stepper(ib, ell, res, odometry, period, estimate)


def _ib_polar_stepper(
    ib: IBParams,
    res: StepLog,
    odometry: Odometry,
    period: float,
    estimate: Estimator,
):
    """The polar law's step: straight bootstrap until ``phi1`` is known, then §13."""
    ctrl = PolarController(ib, period)
    heading = Camera1Heading()
    min_gap = estimate.meter.params.min_gap
    res.events.update(loop_closed_s=None)
    nan2 = np.full(2, np.nan)

    def step(k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        m = estimate(obs)
        res.N[k], res.determined[k] = m.N, m.determined
        if k > 0:
            ctrl.rotate(float(odometry()[1]))
        ctrl.track(m.N, m.determined)
        if m.determined and not heading.complete:
            heading.add(m.N)  # camera 1's heading, from the tensor alone
        if not ctrl.started:
            if m.determined and estimate.bearings is not None:
                ctrl.vote(estimate.bearings)
            if heading.value is None or heading.used < ib.polar_min_tensors:
                if t >= ib.tau:
                    first = (
                        f"only {heading.used} of the {ib.polar_min_tensors} "
                        "determined tensors the polar law starts from "
                        f"(ib.polar_min_tensors) after {ib.tau:g} s (ib.tau_s)"
                        if heading.used
                        else f"the tensor is still undetermined after {ib.tau:g} s "
                        "(ib.tau_s)"
                    )
                    raise _undetermined(first, m, t, ib, min_gap)
                res.phase[k] = Phase.BOOTSTRAP
                return np.array([ib.bootstrap_v, 0.0])
            ctrl.start(heading.value)
            res.events["loop_closed_s"] = t
        assert heading.value is not None
        u, st = ctrl(t, heading.value, m.determined)
        assert ctrl.phi1 is not None
        res.events["phi1_deg"] = math.degrees(ctrl.phi1)  # the heading the law used
        res.outputs[k], res.refs[k] = (st.rho, st.alpha), nan2
        res.s[k], res.det[k], res.phase[k] = (st.phi2, st.gamma), np.nan, st.phase
        res.events["step2_start_s"] = ctrl.settle_time
        return u

    def coast(odometry: NDArray[np.float64], periods: int) -> None:
        """Periods without a step: camera 2's heading still turned by odometry."""
        for _ in range(periods):
            ctrl.rotate(float(odometry[1]))

    step.coast = coast  # type: ignore[attr-defined]
    step.heading = heading  # type: ignore[attr-defined]
    return step


def _ib_sliding_stepper(
    ib: IBParams,
    ell: float,
    res: StepLog,
    odometry: Odometry,
    period: float,
    estimate: Estimator,
):
    """The IB step: bootstrap, optional turn, then laws (7)-(9) with offset ``ell``."""
    ctrl = SlidingModeController(ib, ell)
    heading = Camera1Heading() if ib.phi1_source == "recovered" else None
    min_gap = estimate.meter.params.min_gap
    res.events.update(loop_closed_s=None)
    remaining: list[float] = []  # the bearing still to turn, once measured

    def step(k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        m = estimate(obs)
        res.N[k], res.determined[k] = m.N, m.determined
        if m.t121_crossed:
            raise DegenerateGeometryError(
                "the normalising element T121 changed sign (the robot crossed "
                "T121 = 0, theory §2): the normalised outputs xi jumped through "
                "infinity and the image-based law cannot continue"
            )
        if ctrl.t0 is None:
            if not m.determined:
                if t >= ib.tau:  # the first step could no longer start
                    first = (
                        "the tensor is still undetermined at the end of the first "
                        f"step (tau = {ib.tau:g} s)"
                    )
                    raise _undetermined(first, m, t, ib, min_gap)
                res.phase[k] = Phase.BOOTSTRAP
                return np.array([ib.bootstrap_v, 0.0])
            if ib.align:
                if not remaining:
                    remaining.append(target_bearing_after_straight_motion(m.N))
                    res.events["target_bearing_deg"] = math.degrees(remaining[0])
                else:  # odometry of the turn so far: the commands executed
                    remaining[0] += odometry()[1] * period
                if abs(remaining[0]) > ALIGNED:
                    res.phase[k] = Phase.ALIGN
                    return np.array([0.0, -ib.align_gain * remaining[0]])
            ctrl.start(t, m.N)
            res.events["loop_closed_s"] = t
        if heading is not None and m.determined and not heading.complete:
            phi1 = heading.add(m.N)  # camera 1's heading, from the tensor alone
            if phi1 is not None:
                ctrl.set_phi1(phi1)
                res.events["phi1_deg"] = math.degrees(phi1)
        u, st = ctrl(t, m.N)
        res.outputs[k], res.refs[k], res.s[k] = st.xi, st.ref, st.s
        res.det[k], res.phase[k] = st.det, st.phase
        res.events["switch_time_s"] = ctrl.switch_time
        res.events["step2_start_s"] = ctrl.step2_time
        return u

    step.heading = heading  # type: ignore[attr-defined]
    return step


def _pb_parts(
    pb: PBParams, ell: float, ekf, prior: NDArray[np.float64], odometry: Odometry
):
    """The PB law (13) started at the filter's prior, and the belief logger."""
    ctrl = IOLinearizingController(pb, ell)
    ctrl.start(0.0, prior)

    def belief(final: bool):
        """The filter's mean and covariance; at the end, predicted to the last time."""
        if final:
            ekf.advance(odometry(), None)
        return ekf.mean, ekf.covariance

    return ctrl, belief


def _pb_stepper(
    pb: PBParams,
    ell: float,
    ekf,
    prior: NDArray[np.float64],
    res: StepLog,
    odometry: Odometry,
    estimate: Estimator,
):
    """The PB step: filter update on the measured elements, then law (13)."""
    ctrl, belief = _pb_parts(pb, ell, ekf, prior, odometry)
    floor = np.eye(3) * pb.measurement_sigma**2

    def step(k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        m = estimate(obs)
        res.N[k], res.determined[k] = m.N, m.determined
        z = R = None
        if m.determined:
            z = m.N[MEASURED]
            if m.cov is not None:
                R = m.cov[_MEASURED_BLOCK] + floor
        # Predict with the command the robot executed (odometry), then update.
        nis = ekf.advance(odometry() if k > 0 else None, z, R)
        if z is not None:
            assert res.nis is not None
            res.nis[k] = nis
        x = ekf.mean
        u, err, ref = ctrl(t, x)
        res.outputs[k], res.refs[k], res.s[k] = x[:2], ref, err
        res.phase[k] = 1 if m.determined else 0
        return u

    return step, belief


def _pb_step_applies(pb: PBParams, fixed_views: bool) -> bool:
    """The fused step (:mod:`tt1d_ctrl.runtime.pb_step`) covers this PB run.

    ``fixed_views``: the observations are :class:`Bearings` against fixed views.
    """
    return (
        pb.filter == "ekf_fused"
        and fixed_views
        and pb.orientation_gain == 0  # the fused step is law (13) alone
        and pb.measurement_noise in ("estimated", "fixed")
    )


def _pb_fused_stepper(
    pb: PBParams,
    ell: float,
    min_gap: float,
    ekf,
    prior: NDArray[np.float64],
    res: StepLog,
    odometry: Odometry,
    estimate: Estimator,
):
    """:func:`_pb_stepper` with everything after the SVD in one CasADi call."""
    from tt1d_ctrl.filters.fused_ekf import FusedEKF
    from tt1d_ctrl.functions import Evaluator
    from tt1d_ctrl.geometry._linear_fit import _null_vectors
    from tt1d_ctrl.runtime.pb_step import INPUTS, pb_step_function

    p = pb
    ctrl, belief = _pb_parts(pb, ell, ekf, prior, odometry)
    assert isinstance(ekf, FusedEKF)
    fixed = estimate.meter.fixed_views
    assert fixed is not None
    ev = Evaluator(pb_step_function())
    arg = {name: ev.inputs[i] for i, name in enumerate(INPUTS)}
    fp = ekf.params
    constants = {
        "n": fixed.n, "Q": fp.Q, "Ts": fp.Ts, "ell": fp.ell, "R": fp.R,
        "use_cov": p.measurement_noise == "estimated",
        "floor": np.eye(3) * p.measurement_sigma**2, "min_gap": min_gap,
        "gate": math.inf if fp.gate_nis is None else fp.gate_nis, "c1": fp.c1,
        "k": p.k,
    }  # fmt: skip
    for name, value in constants.items():
        arg[name][...] = value
    x_arg, P_arg, u_arg, predict = arg["x"], arg["P"], arg["u"], arg["predict"]
    ref_arg, rate_arg, vt_arg, s_arg = arg["ref"], arg["rate"], arg["vt"], arg["s"]

    def step(k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        assert isinstance(obs, Bearings)
        rows = fixed.rows(obs.theta2) if obs.rows is None else obs.rows
        s, vt = _null_vectors(rows)
        vt_arg[...], s_arg[...] = vt, s
        x_arg[...], P_arg[...] = ekf.mean, ekf.covariance
        u_arg[...], predict[...] = odometry(), k > 0
        ref_arg[...], rate_arg[...] = ctrl.feedforward(t)
        x, P, u, err, N, _, determined, degenerate, nis, _ = ev.run()
        if determined[0]:
            if degenerate[0]:
                raise DegenerateGeometryError(T121_ZERO)
            res.nis[k] = nis[0]
        ekf.set_state(x, P)
        res.N[k], res.determined[k] = N, determined[0]
        res.outputs[k], res.refs[k], res.s[k] = x[:2], ref_arg, err
        res.phase[k] = determined[0]
        return u.copy()

    return step, belief
