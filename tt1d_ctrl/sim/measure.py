"""The loop's measurement: the sensor the scenario asks for and the tensor meter.

:class:`Measure` assembles, from a scenario, the bearing sensor (ideal, or rendered
images tracked into bearings) and the :class:`~tt1d_ctrl.sim.meter.TensorMeter`, and
maps the current true pose (seen only by the sensor's projection) to a tensor
measurement.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.sim.bearing_sensor import BearingSensor
from tt1d_ctrl.sim.meter import TensorMeasurement, TensorMeter
from tt1d_ctrl.sim.scenario import Scenario

__all__ = ["Measure"]


class Measure:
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
        #: The bearing triplets (rad) of the last measurement (None: analytic), for
        #: cheirality (:mod:`tt1d_ctrl.control.polar`).
        self.bearings: tuple[NDArray[np.float64], ...] | None = None
        rendered = sc.camera.mode == "rendered"
        self.cov_scale = float(sc.camera.redetect_every) if rendered else 1.0
        # Every landmark in every view: views 1 and 3 are contracted once.
        self.fixed = isinstance(self.sensor, BearingSensor) and self.sensor.complete
        if self.fixed and not self.analytic:
            self.meter.fix_views(self.sensor.theta1, self.sensor.theta3)

    def __call__(self, pose: NDArray[np.float64]) -> TensorMeasurement:
        """The tensor measured from the views at the current true ``pose``.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            The current true pose (m, m, rad); only the sensor's projection sees it.

        Returns
        -------
        TensorMeasurement
            The normalised estimate, whether it is determined, its covariance.
        """
        if self.analytic:
            return self.meter.analytic(pose)
        if self.fixed:
            assert isinstance(self.sensor, BearingSensor)
            theta2 = self.sensor.current(pose)
            self.bearings = (self.sensor.theta1, theta2, self.sensor.theta3)
            return self.meter.estimate_current(theta2)
        th1, th2, th3, _ = self.sensor.measure(pose)
        self.bearings = (th1, th2, th3)
        m = self.meter.estimate(th1, th2, th3)
        if m.determined and not getattr(self.sensor, "determined", True):
            # the rendered sensor also checks s[-2] against its noise floor: at
            # camera 1 its current image copies the initial one (theory §8, E13)
            m = replace(m, determined=False)
        if m.cov is not None and self.cov_scale != 1.0:
            m = replace(m, cov=m.cov * self.cov_scale)
        return m

    def view_into(self, out: NDArray[np.float64], pose: NDArray[np.float64]) -> None:
        """Hand the true pose to the fused PB step's projection (its view input).

        Parameters
        ----------
        out : ndarray, shape (3,)
            The pose input of the fused step's view function
            (:func:`tt1d_ctrl.sim.pb_step.rows_from_pose_function`).
        pose : ndarray, shape (3,)
            The current true pose (m, m, rad): only the sensor's projection reads it.
        """
        out[...] = pose

    def figures(self) -> dict:
        """Tracking figures of a rendered camera; empty for the ideal sensor.

        Returns
        -------
        dict
            The rendered sensor's timing and track figures, or ``{}``.
        """
        figures = getattr(self.sensor, "figures", None)
        return figures() if figures is not None else {}
