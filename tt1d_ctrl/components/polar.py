"""The polar law as a component: the package's default image-based law (theory §13).

From each tensor and camera 1's heading (recovered from the tensors of the straight
bootstrap), :class:`~tt1d_ctrl.control.polar.PolarController` drives scale-free
polar coordinates of the target to zero: no T121 normaliser, no metric information,
no prior pose. This module is its spec: the step (bootstrap until camera 1's heading
is known, then the law), its columns, its rule (camera 1 is the start view), its
design warning (the camera on the axle) and its verdicts
(:mod:`tt1d_ctrl.analysis.stability_polar`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.components.bootstrap import undetermined
from tt1d_ctrl.contracts import Column, LawContext, LawSpec
from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.control.ib_params import SCHEME_KEYS, IBParams
from tt1d_ctrl.control.polar import PolarController
from tt1d_ctrl.control.sliding_mode import Phase

__all__ = ["COMPONENT", "PolarLaw"]


class PolarLaw:
    """The polar law's step: straight bootstrap until ``phi1`` is known, then §13.

    Parameters
    ----------
    ib : IBParams
        The law's gains and the scheme's timing.
    ctx : LawContext
        Period, log, odometry and the estimator (its last bearings, for the
        tensor's sign).
    """

    def __init__(self, ib: IBParams, ctx: LawContext) -> None:
        self.ib = ib
        self.ctx = ctx
        self.ctrl = PolarController(ib, ctx.period)
        #: Camera 1's heading, from the tensor alone (the batched engine preloads it).
        self.heading = Camera1Heading()
        self._min_gap = ctx.estimator.meter.params.min_gap
        ctx.log.events.update(loop_closed_s=None)

    def step(self, k: int, t: float, m: Any) -> NDArray[np.float64]:
        """The command at step ``k``, ``t`` s after the first (see ImageLaw).

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        m : TensorMeasurement
            The current view's tensor (``N`` (8,), ``determined``, ``gap``, ``cov``).

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        ib, ctrl, heading, res = self.ib, self.ctrl, self.heading, self.ctx.log
        if k > 0:
            ctrl.rotate(float(self.ctx.odometry()[1]))
        ctrl.track(m.N, m.determined)
        if m.determined and not heading.complete:
            heading.add(m.N)  # camera 1's heading, from the tensor alone
        if not ctrl.started:
            bearings = self.ctx.estimator.bearings
            if m.determined and bearings is not None:
                ctrl.vote(bearings)
            if heading.value is None or heading.used < ib.polar_min_tensors:
                if t >= ib.tau:
                    raise undetermined(self._why(heading), m, t, ib, self._min_gap)
                res.phase[k] = Phase.BOOTSTRAP
                return np.array([ib.bootstrap_v, 0.0])
            ctrl.start(heading.value)
            res.events["loop_closed_s"] = t
        assert heading.value is not None
        u, st = ctrl(t, heading.value, m.determined)
        assert ctrl.phi1 is not None
        res.events["phi1_deg"] = math.degrees(ctrl.phi1)  # the heading the law used
        res.outputs[k], res.refs[k] = (st.rho, st.alpha), np.nan
        res.s[k], res.det[k], res.phase[k] = (st.phi2, st.gamma), np.nan, st.phase
        res.law[k] = (st.rho, st.alpha, st.phi2, st.gamma)
        res.events["step2_start_s"] = ctrl.settle_time
        return u

    def _why(self, heading: Camera1Heading) -> str:
        ib = self.ib
        if heading.used:
            return (
                f"only {heading.used} of the {ib.polar_min_tensors} determined "
                "tensors the polar law starts from (ib.polar_min_tensors) after "
                f"{ib.tau:g} s (ib.tau_s)"
            )
        return f"the tensor is still undetermined after {ib.tau:g} s (ib.tau_s)"

    def coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Periods without a step: camera 2's heading still turned by odometry.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """
        for _ in range(periods):
            self.ctrl.rotate(float(odometry[1]))


def rules(sc: Any) -> None:
    """The polar law resolves its sign from the straight start at camera 1."""
    if sc.scene.camera1 != "initial":
        raise ValueError(
            "ib.law = 'polar' needs scene.camera1 = 'initial' (it resolves the "
            "tensor's sign and camera 2's heading from the straight start at camera 1, "
            "theory §13); use ib.law = 'sliding_mode' with a stated camera 1"
        )


def warnings(sc: Any) -> list[str]:
    """The polar law is proven for the camera on the axle."""
    if sc.robot.ell == 0:
        return []
    return [
        f"robot.ell_m = {sc.robot.ell:g}: the polar law assumes the camera on the "
        "axle (ell = 0, theory §13); with an offset it is not proven to converge, "
        "and may end centimetres off"
    ]


COMPONENT = LawSpec(
    name="polar",
    label="polar law",
    make=PolarLaw,
    reads=(
        *SCHEME_KEYS,
        "k_v",
        "lambda_omega",
        "step2_median",
        *(f for f in IBParams.__dataclass_fields__ if f.startswith("polar_")),
    ),
    rules=rules,
    warnings=warnings,
    verdicts="tt1d_ctrl.analysis.stability_polar:polar_stability",
    scheme="ib",
    columns=(
        Column("rho", None, "distance to the target, in units of camera 1's"),
        Column("alpha", "rad", "the target's bearing from camera 2's heading"),
        Column("phi2", "rad", "camera 2's heading, relative to the target's"),
        Column("gamma", "rad", "the line of sight to the target's axis"),
    ),
    variant=lambda sc: "polar",
    chattering_note=lambda sc: (
        "This run's own figures (the polar law has no switching function; the "
        "sliding-mode law's are compared in its report, reports/paper_ib). "
    ),
)
