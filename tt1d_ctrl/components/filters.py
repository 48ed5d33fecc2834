"""The package's pose filters as components: the EKF, the UKF and the fused EKF.

Each spec makes its filter from a scenario's ``[pb]`` table (theory §5, §6): the
model of the measured elements with the offset the controller assumes, the process
and measurement noise, the prior of the start; and camera 1 as the filter knows it.
When camera 1 is the start view (``scene.camera1 = "initial"``), it is either part
of the EKF's state, correlated with the start (``pb.camera1_state = "estimated"``,
:class:`~tt1d_ctrl.filters.augmented_ekf.AugmentedEKF`), or the prior mean taken as
exact (``"known"``); else the stated auxiliary pose.

The fused EKF also has a step of its own: with bearings against fixed views and law
(13) alone, everything after the tensor's SVD is one CasADi function
(:mod:`tt1d_ctrl.runtime.pb_step`), the same functions composed.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.contracts import FilterSpec
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.filters.augmented_ekf import AugmentedEKF
from tt1d_ctrl.filters.ekf import FilterParams, TensorEKF
from tt1d_ctrl.filters.fused_ekf import FusedEKF
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.geometry.kernels import null_vectors
from tt1d_ctrl.runtime.meter import T121_ZERO
from tt1d_ctrl.runtime.observation import Bearings, Observation
from tt1d_ctrl.runtime.pb_step import INPUTS, pb_step_function
from tt1d_ctrl.runtime.steppers import PoseStepper

__all__ = ["EKF", "EKF_FUSED", "UKF", "FusedStep"]


def _params(
    sc: Any, c1: NDArray[np.float64], kind: Literal["ekf", "ukf"]
) -> FilterParams:
    p = sc.pb
    return FilterParams(
        Ts=p.Ts,
        ell=sc.robot.ell_model,
        c1=c1,
        Q=np.diag(np.square(p.process_sigma)),
        R=np.eye(3) * p.measurement_sigma**2,
        kind=kind,
    )


def _camera1(sc: Any, prior: NDArray[np.float64], camera1: NDArray[np.float64]):
    """Camera 1 as the filter knows it: the prior mean when it is the start view."""
    return prior.copy() if sc.scene.camera1 == "initial" else camera1


def _P0(sc: Any) -> NDArray[np.float64]:
    return np.diag(np.square(sc.pb.prior_sigma))


def make_ekf(sc: Any, prior: NDArray[np.float64], camera1: NDArray[np.float64]):
    """The EKF (filterpy), with camera 1 in its state where it is estimated."""
    params = _params(sc, _camera1(sc, prior, camera1), "ekf")
    if sc.scene.camera1 == "initial" and sc.pb.camera1_state == "estimated":
        return AugmentedEKF(params, prior, _P0(sc))
    return TensorEKF(params, prior, _P0(sc))


def make_ukf(sc: Any, prior: NDArray[np.float64], camera1: NDArray[np.float64]):
    """The UKF (filterpy) of the same model."""
    return TensorEKF(_params(sc, _camera1(sc, prior, camera1), "ukf"), prior, _P0(sc))


def make_fused(sc: Any, prior: NDArray[np.float64], camera1: NDArray[np.float64]):
    """The EKF as one fused CasADi function per step."""
    return FusedEKF(_params(sc, _camera1(sc, prior, camera1), "ekf"), prior, _P0(sc))


def three_states(sc: Any) -> None:
    """A filter with camera 1 known: it has no camera 1 to estimate."""
    if sc.pb.camera1_state == "estimated" and sc.scene.camera1 == "initial":
        raise ValueError(
            f"pb.camera1_state = 'estimated' needs pb.filter = 'ekf' (got "
            f"{sc.pb.filter!r}); set pb.camera1_state = 'known' for the UKF or the "
            "fused EKF"
        )


def fused_applies(pb: Any, law: Any, fixed_views: bool) -> bool:
    """The fused step covers this PB run: law (13) alone, bearings on fixed views.

    Parameters
    ----------
    pb : PBParams
        The PB table.
    law : LawSpec
        The pose law's spec.
    fixed_views : bool
        The observations are :class:`Bearings` against fixed views.

    Returns
    -------
    bool
    """
    return (
        fixed_views
        and law.name == "io_linearizing"
        and pb.orientation_gain == 0  # the fused step is law (13) alone
        and pb.measurement_noise in ("estimated", "fixed")
    )


class FusedStep(PoseStepper):
    """The PB step with everything after the SVD in one CasADi call.

    :class:`~tt1d_ctrl.runtime.steppers.PoseStepper`'s step, with
    :func:`~tt1d_ctrl.runtime.pb_step.pb_step_function`.

    Parameters
    ----------
    law : IOLaw
        Law (13) (its feed-forward and gains enter the fused function).
    pose_filter : FusedEKF
        The fused EKF, at its prior.
    estimate : Estimator
        Bearings against fixed views.
    log, odometry, floor
        As :class:`~tt1d_ctrl.runtime.steppers.PoseStepper`.
    pb : PBParams
        The PB table (``measurement_noise``, the gains).
    """

    def __init__(
        self, law: Any, pose_filter: Any, estimate: Any, log: Any, odometry: Any,
        floor: NDArray[np.float64], pb: Any,
    ) -> None:  # fmt: skip
        super().__init__(law, pose_filter, estimate, log, odometry, floor)
        assert isinstance(pose_filter, FusedEKF)
        fixed = estimate.meter.fixed_views
        assert fixed is not None
        self._fixed = fixed
        self._ev = ev = Evaluator(pb_step_function())
        self._arg = arg = {name: ev.inputs[i] for i, name in enumerate(INPUTS)}
        fp = pose_filter.params
        constants = {
            "n": fixed.n, "Q": fp.Q, "Ts": fp.Ts, "ell": fp.ell, "R": fp.R,
            "use_cov": pb.measurement_noise == "estimated", "floor": floor,
            "min_gap": estimate.meter.params.min_gap,
            "gate": math.inf if fp.gate_nis is None else fp.gate_nis, "c1": fp.c1,
            "k": pb.k,
        }  # fmt: skip
        for name, value in constants.items():
            arg[name][...] = value

    def __call__(self, k: int, t: float, obs: Observation) -> NDArray[np.float64]:
        """The fused predict, update and law (13) for the bearings ``obs``.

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
        assert isinstance(obs, Bearings)
        arg, res, f = self._arg, self._log, self.filter
        rows = self._fixed.rows(obs.theta2) if obs.rows is None else obs.rows
        s, vt = null_vectors(rows)
        arg["vt"][...], arg["s"][...] = vt, s
        arg["x"][...], arg["P"][...] = f.mean, f.covariance
        arg["u"][...], arg["predict"][...] = self._odometry(), k > 0
        ref, rate = arg["ref"], arg["rate"]
        ref[...], rate[...] = self.law.ctrl.feedforward(t)
        x, P, u, err, N, _, determined, degenerate, nis, _ = self._ev.run()
        if determined[0]:
            if degenerate[0]:
                raise DegenerateGeometryError(T121_ZERO)
            res.nis[k] = nis[0]
        f.set_state(x, P)
        res.N[k], res.determined[k] = N, determined[0]
        res.outputs[k], res.refs[k], res.s[k] = x[:2], ref, err
        res.law[k] = (*ref, *err)
        res.phase[k] = determined[0]
        return u.copy()


def fused_step(
    law: Any, pose_filter: Any, estimate: Any, log: Any, odometry: Any,
    floor: NDArray[np.float64], pb: Any,
) -> FusedStep:  # fmt: skip
    """The fused EKF's own step (:class:`FusedStep`)."""
    return FusedStep(law, pose_filter, estimate, log, odometry, floor, pb)


EKF = FilterSpec(
    name="ekf",
    label="EKF",
    make=make_ekf,
    verdicts="tt1d_ctrl.analysis.verdicts:estimation_section",
)
UKF = FilterSpec(
    name="ukf",
    label="UKF",
    make=make_ukf,
    rules=three_states,
    verdicts="tt1d_ctrl.analysis.verdicts:estimation_section",
)
EKF_FUSED = FilterSpec(
    name="ekf_fused",
    label="fused EKF",
    make=make_fused,
    rules=three_states,
    verdicts="tt1d_ctrl.analysis.verdicts:estimation_section",
    fused=fused_applies,
    fused_step=fused_step,
)
