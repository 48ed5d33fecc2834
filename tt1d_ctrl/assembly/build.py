"""The runtime controller a scenario describes, built from its components.

:func:`make_controller` is what the simulator, ``tt1d replay`` and a robot's own
program call: the scenario's law (and for PB its pose filter at its prior) made
from their specs (:mod:`tt1d_ctrl.assembly.components`), wrapped in the scheme's
stepper (:mod:`tt1d_ctrl.runtime.steppers`) and driven by a
:class:`~tt1d_ctrl.runtime.controller.RuntimeController`. Ground truth never
enters: the PB prior is stated, or drawn around the start with its stated error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl import registry
from tt1d_ctrl.assembly.components import filter_of, law_of, law_params
from tt1d_ctrl.contracts import LawContext, resolve
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.runtime.controller import RuntimeController, SafetyParams
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.log import StepRecord
from tt1d_ctrl.runtime.steppers import ImageStepper, PoseStepper, StepLog

__all__ = ["make_controller", "make_filter", "prior_of_start"]


def make_controller(
    sc: Any,
    estimator: Estimator,
    log: StepLog | None = None,
    *,
    fused: bool = True,
    safety: SafetyParams | None = None,
) -> RuntimeController:
    """The runtime controller a scenario describes, for any client.

    Parameters
    ----------
    sc : Scenario
        The scheme, its law (``ib.law``, ``pb.law``) and its table,
        ``robot.ell_model`` (the offset the law and the filter assume), the robot's
        limits, and for PB the filter (``pb.filter``) and its prior
        (:func:`make_filter`).
    estimator : Estimator
        The measurement path for the observations the client will give (fixed
        views, triplets, or a tracker of images).
    log : StepLog, optional
        Where the steps are logged (default: the controller's own growing record,
        with the law's columns).
    fused : bool
        Use the filter's fused step where it has one and it applies.
    safety : SafetyParams, optional
        Hold and clock-jump limits (default: the scenario's ``[safety]`` table).

    Returns
    -------
    RuntimeController
    """
    spec = law_of(sc)
    period = sc.period
    log = StepRecord(columns=len(spec.columns)) if log is None else log

    def odometry() -> NDArray[np.float64]:  # the controller's, once it is made
        return ctrl.odometry

    table = sc.ib if sc.scheme == "ib" else sc.pb
    ell = sc.robot.ell_model
    if sc.scheme == "ib":
        ctx = LawContext(period, ell, log, odometry, estimator, table)
        stepper: Any = ImageStepper(spec.make(law_params(sc), ctx), estimator, log)
    else:
        pose_filter, prior = make_filter(sc, sc.camera1())
        ctx = LawContext(period, ell, log, odometry, estimator, table, prior)
        law = spec.make(law_params(sc), ctx)
        floor = np.eye(3) * sc.pb.measurement_sigma**2
        fspec = filter_of(sc)
        assert fspec is not None
        applies = resolve(fspec.fused)
        fixed = estimator.views is not None
        parts = (law, pose_filter, estimator, log, odometry, floor)
        if fused and applies is not None and applies(sc.pb, spec, fixed):
            stepper = resolve(fspec.fused_step)(*parts, sc.pb)  # type: ignore[misc]
        else:
            stepper = PoseStepper(*parts)
    ctrl = RuntimeController(
        estimator,
        period,
        stepper,
        log,
        safety=safety if safety is not None else sc.safety,
        limits=(sc.robot.v_max, sc.robot.omega_max),
    )
    return ctrl


#: The random stream of the drawn prior (a second key beside the seed).
_PRIOR_STREAM = 0x7072  # "pr"


def prior_of_start(sc: Any) -> NDArray[np.float64]:
    """The PB filter's prior mean of the start pose (m, m, rad).

    Parameters
    ----------
    sc : Scenario
        Its ``pb.prior_pose`` (stated), else ``pb.prior_error``: "drawn" adds to the
        true start ``robot.x0`` an error from ``N(0, diag(pb.prior_sigma^2))``, drawn
        from its own stream of the run's seed (the other draws are unchanged);
        "none" is the true start.

    Returns
    -------
    ndarray, shape (3,)
        The prior mean, heading wrapped.
    """
    p = sc.pb
    if p.prior_pose is not None:
        return np.array(p.prior_pose, dtype=float)
    prior = np.array(sc.robot.x0, dtype=float)
    if p.prior_error == "drawn":
        rng = np.random.default_rng([sc.seed, _PRIOR_STREAM])
        prior += rng.normal(0.0, 1.0, 3) * np.asarray(p.prior_sigma)
        prior[2] = wrap_angle(prior[2])
    return prior


def make_filter(sc: Any, camera1: NDArray[np.float64]) -> tuple[Any, NDArray]:
    """The PB scheme's filter (``pb.filter``) and its prior of the start pose.

    Parameters
    ----------
    sc : Scenario
        The scenario: its ``pb`` table (filter, period, noise and prior),
        ``robot.ell_model`` (m, the offset the filter assumes) and ``scene.camera1``.
    camera1 : ndarray, shape (3,)
        The pose of camera 1 (m, m, rad), used when it is not the start view.

    Returns
    -------
    filter : PoseFilter
        The filter the spec makes, initialised at the prior.
    prior : ndarray, shape (3,)
        The prior mean of the start (:func:`prior_of_start`), m, m, rad.
    """
    prior = prior_of_start(sc)
    return registry.filter_spec(sc.pb.filter).make(sc, prior, camera1), prior
