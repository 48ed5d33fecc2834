"""The paper's two-step sliding mode as a component (paper §III, theory §4).

:class:`~tt1d_ctrl.control.sliding_mode.SlidingModeController` is the law: (7) on the
outputs ``xi``, commuting to the bounded law (8) near the decoupling singularity,
then (9) on the orientation. This module is its spec: the step (bootstrap, the
optional turn towards the target, camera 1's heading recovered from the tensor), its
columns, its design warnings (the target behind camera 1, law (8)'s sign condition),
its verdicts (:mod:`tt1d_ctrl.analysis.stability_ib`) and the comparison of its
switching functions (:mod:`tt1d_ctrl.analysis.chattering`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.components.bootstrap import undetermined
from tt1d_ctrl.contracts import Column, LawContext, LawSpec
from tt1d_ctrl.control.alignment import target_bearing_after_straight_motion
from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.control.ib_params import IBParams
from tt1d_ctrl.control.sliding_mode import Phase, SlidingModeController
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.tensor import at_target, sign_condition, target_depth

__all__ = ["ALIGNED", "COMPONENT", "SlidingModeLaw"]

#: The turn towards the target ends within this bearing (rad).
ALIGNED = math.radians(1.0)


class SlidingModeLaw:
    """The IB step: bootstrap, optional turn, then laws (7)-(9) with offset ``ell``.

    Parameters
    ----------
    ib : IBParams
        The law's gains, timing, decoupling and switching function.
    ctx : LawContext
        Period, offset, log and odometry (the turn's progress).
    """

    def __init__(self, ib: IBParams, ctx: LawContext) -> None:
        self.ib = ib
        self.ctx = ctx
        self.ctrl = SlidingModeController(ib, ctx.ell)
        #: Camera 1's heading from the tensor, or None for a stated one.
        self.heading = Camera1Heading() if ib.phi1_source == "recovered" else None
        self._min_gap = ctx.estimator.meter.params.min_gap
        self._remaining: float | None = None  # the bearing still to turn, once known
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
        ctrl, res = self.ctrl, self.ctx.log
        if m.t121_crossed:
            raise DegenerateGeometryError(
                "the normalising element T121 changed sign (the robot crossed "
                "T121 = 0, theory §2): the normalised outputs xi jumped through "
                "infinity and the image-based law cannot continue"
            )
        if ctrl.t0 is None:
            u = self._before_loop(k, t, m)
            if u is not None:
                return u
            ctrl.start(t, m.N)
            res.events["loop_closed_s"] = t
        heading = self.heading
        if heading is not None and m.determined and not heading.complete:
            phi1 = heading.add(m.N)  # camera 1's heading, from the tensor alone
            if phi1 is not None:
                ctrl.set_phi1(phi1)
                res.events["phi1_deg"] = math.degrees(phi1)
        u, st = ctrl(t, m.N)
        res.outputs[k], res.refs[k], res.s[k] = st.xi, st.ref, st.s
        res.det[k], res.phase[k] = st.det, st.phase
        res.law[k] = (*st.xi, *st.ref, *st.s, st.det)
        res.events["switch_time_s"] = ctrl.switch_time
        res.events["step2_start_s"] = ctrl.step2_time
        return u

    def _before_loop(self, k: int, t: float, m: Any) -> NDArray[np.float64] | None:
        """The bootstrap or the turn's command, or None once the loop may close."""
        ib, res = self.ib, self.ctx.log
        if not m.determined:
            if t >= ib.tau:  # the first step could no longer start
                first = (
                    "the tensor is still undetermined at the end of the first "
                    f"step (tau = {ib.tau:g} s)"
                )
                raise undetermined(first, m, t, ib, self._min_gap)
            res.phase[k] = Phase.BOOTSTRAP
            return np.array([ib.bootstrap_v, 0.0])
        if not ib.align:
            return None
        if self._remaining is None:
            self._remaining = target_bearing_after_straight_motion(m.N)
            res.events["target_bearing_deg"] = math.degrees(self._remaining)
        else:  # odometry of the turn so far: the commands executed
            self._remaining += self.ctx.odometry()[1] * self.ctx.period
        if abs(self._remaining) > ALIGNED:
            res.phase[k] = Phase.ALIGN
            return np.array([0.0, -ib.align_gain * self._remaining])
        return None

    def coast(self, odometry: NDArray[np.float64], periods: int) -> None:
        """Periods without a step change nothing the law keeps.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """


def warnings(sc: Any) -> list[str]:
    """Law (8) is designed for the target in front, with ``ty1 cos(phi2) > 0``."""
    if at_target(sc.camera1()):
        return []  # every tensor is degenerate: said for the scenario
    depth = target_depth(sc.camera1())
    if depth <= 0:  # both signs turned also make the product > 0
        return [
            f"ty1 = {depth:.3g} m <= 0: the target is behind camera 1; the "
            "sliding-mode law is designed for the target in front (theory §4), so it "
            "is not expected to converge (it may drive away; the polar law, ib.law "
            "= 'polar', is not bound so)"
        ]
    value = sign_condition(sc.camera1(), sc.robot.x0)
    if value <= 0:  # 0 at the target: said for the scenario
        return [
            f"ty1 cos(phi2) = {value:.3g} m <= 0 at the start (the target is in "
            "front of camera 1, but camera 2 is turned more than 90 deg from the "
            "target's heading): the bounded law (8) needs it positive (theory §4), "
            "so the sliding-mode law is not expected to converge"
        ]
    return []


def _reads() -> tuple[str, ...]:
    """Every field of ``[ib]`` but the polar law's own."""
    return tuple(f for f in IBParams.__dataclass_fields__ if not f.startswith("polar_"))


COMPONENT = LawSpec(
    name="sliding_mode",
    label="sliding-mode law",
    make=SlidingModeLaw,
    reads=_reads(),
    warnings=warnings,
    verdicts="tt1d_ctrl.analysis.stability_ib:ib_stability",
    scheme="ib",
    columns=(
        Column("xi1", None, "output N112 + N121 of law (7)"),
        Column("xi2", None, "output N212 + N221 of law (7)"),
        Column("xi1_ref", None, "the reference of xi1", bag=False),
        Column("xi2_ref", None, "the reference of xi2", bag=False),
        Column("s1", None, "sliding surface xi1 - xi1_ref"),
        Column("s2", None, "sliding surface xi2 - xi2_ref"),
        Column("det_D", None, "det of the decoupling matrix", bag=False),
    ),
    variant=lambda sc: sc.ib.switching,
    chattering_note=lambda sc: (
        "This run's own figures, with its switching function "
        f"`{sc.ib.switching}` (the report without --no-variants compares all of "
        "them). "
    ),
    compare="tt1d_ctrl.analysis.chattering:switching_section",
)
