"""Law (13) as a component: the position-based scheme's pose law (paper §IV-B).

:class:`~tt1d_ctrl.control.io_linearizing.IOLinearizingController` tracks a path
reference from the filter's prior to the target by input-output linearisation of
the camera position (theory §7). This module is its spec: the step on the filter's
estimate, its columns, its rules (the offset, ``0 < k Ts < 2``, a start off the
target's abeam line), its design warning (a run shorter than ``pb.tau``) and its
verdicts (:mod:`tt1d_ctrl.analysis.stability_pb`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.contracts import Column, LawContext, LawSpec
from tt1d_ctrl.control.io_linearizing import IOLinearizingController, PBParams

__all__ = ["COMPONENT", "IOLaw"]


class IOLaw:
    """Law (13) started at the filter's prior, on the estimate at each step.

    Parameters
    ----------
    pb : PBParams
        Period, gains, reference path and feed-forward.
    ctx : LawContext
        The offset the law assumes, the log and the prior mean (m, m, rad).
    """

    def __init__(self, pb: PBParams, ctx: LawContext) -> None:
        self.ctx = ctx
        self.ctrl = IOLinearizingController(pb, ctx.ell)
        assert ctx.prior is not None
        self.ctrl.start(0.0, ctx.prior)

    def step(
        self,
        k: int,
        t: float,
        mean: NDArray[np.float64],
        covariance: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The command at step ``k`` from the estimated pose (see PoseLaw).

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        mean : ndarray, shape (3,)
            The estimated pose (m, m, rad).
        covariance : ndarray, shape (3, 3)
            Its covariance.

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        res = self.ctx.log
        u, err, ref = self.ctrl(t, mean)
        res.outputs[k], res.refs[k], res.s[k] = mean[:2], ref, err
        res.law[k] = (*ref, *err)
        return u


def rules(sc: Any) -> None:
    """Law (13) needs a camera offset, a stable sampled loop and ``y0 != 0``."""
    for i, k in enumerate(sc.pb.k):
        if not 0 < k * sc.pb.Ts < 2:
            raise ValueError(
                f"pb.k[{i}] = {k}: k * Ts = {k * sc.pb.Ts:.3g} must lie in (0, 2) for "
                "the discrete closed loop to be stable (theory E11)"
            )
    if sc.robot.ell == 0:
        raise ValueError(
            "robot.ell_m = 0: the IO-linearising law (13) is singular for ell = 0 "
            "(det M = ell); the position-based scheme needs a camera offset"
        )
    if sc.robot.ell_model == 0:
        raise ValueError(
            f"robot.ell_error_m = {sc.robot.ell_error}: the controller's offset "
            "ell_m + ell_error_m = 0 makes law (13) singular"
        )


def prior_rule(sc: Any) -> None:
    """The reference path ``x = x0 (y / y0)^p`` needs the prior's ``y0 != 0``."""
    prior = sc.pb.prior_pose if sc.pb.prior_pose is not None else sc.robot.x0
    if abs(prior[1]) < 1e-9:
        raise ValueError(
            "pb: the start (pb.prior_pose, or robot.x0) has y = 0, abeam of the "
            "target: the reference path x = x0 (y / y0)^p needs y0 != 0"
        )


def _rules(sc: Any) -> None:
    prior_rule(sc)
    rules(sc)


def warnings(sc: Any) -> list[str]:
    """The references reach the target at ``pb.tau``: a shorter run ends on its way."""
    lasts = sc.steps * sc.period
    if lasts < sc.pb.tau - 1e-9 * max(1.0, sc.pb.tau):
        return [
            f"the run lasts {lasts:g} s, less than pb.tau_s = {sc.pb.tau:g} s, when "
            "law (13)'s references reach the target: it ends on its way, not at the "
            "target"
        ]
    return []


COMPONENT = LawSpec(
    name="io_linearizing",
    label="EKF + IO-linearising law",
    make=IOLaw,
    rules=_rules,
    warnings=warnings,
    verdicts="tt1d_ctrl.analysis.stability_pb:pb_stability",
    scheme="pb",
    columns=(
        Column("ref_x", "m", "the reference of law (13)", bag=False),
        Column("ref_y", "m", "the reference of law (13)", bag=False),
        Column("error_x", "m", "the estimate's tracking error", bag=False),
        Column("error_y", "m", "the estimate's tracking error", bag=False),
    ),
    variant=lambda sc: "IO-linearising",
    chattering_note=lambda sc: (
        "This run's own figures (the switching functions are compared in the "
        "image-based report). "
    ),
)
