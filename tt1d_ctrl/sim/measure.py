"""The loop's sensor: the current true pose to an observation for the controller.

:class:`Measure` assembles, from a scenario, the sensor it asks for (ideal bearings,
rendered images, or, for analysis, the exact tensor) and the runtime controller's
:class:`~tt1d_ctrl.runtime.estimator.Estimator` matching it, and maps the current
true pose (seen only by the sensor's projection) to an observation
(:mod:`tt1d_ctrl.runtime.observation`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.meter import TensorMeter
from tt1d_ctrl.runtime.observation import Bearings, Observation, Tensor, Triplets
from tt1d_ctrl.sim.bearing_sensor import BearingSensor
from tt1d_ctrl.sim.scenario import Scenario

__all__ = ["Measure"]


class Measure:
    """The scenario's sensor, and the estimator the controller needs for it.

    Parameters
    ----------
    sc : Scenario
        Its ``[sensor]``, ``[camera]`` and scene tables, its seed and start.
    camera1 : ndarray, shape (3,)
        True pose of camera 1 (m, m, rad): the sensor's (the views it renders or
        projects), never the estimator's.
    rng : numpy.random.Generator
        The ideal sensor's noise stream.
    period : float
        Control period (s) (the rendered occluder's clock).
    frames : callable, optional
        With rendered images: ``frames(step, image)`` for every annotated frame.

    Attributes
    ----------
    estimator : Estimator
        For the runtime controller: fixed views with the ideal sensor seeing every
        landmark, bearing triplets otherwise, the tracker with rendered images (its
        covariance of ``N`` times ``camera.redetect_every``, see
        :class:`~tt1d_ctrl.runtime.estimator.Estimator`).
    """

    def __init__(
        self,
        sc: Scenario,
        camera1: NDArray[np.float64],
        rng,
        period: float,
        frames: Callable[[int, NDArray[np.uint8]], None] | None = None,
    ) -> None:
        with_cov = sc.scheme == "pb" and sc.pb.measurement_noise == "estimated"
        self.analytic = sc.sensor.mode == "analytic"
        self.rendered = sc.camera.mode == "rendered"
        if self.rendered:  # images, which the controller tracks into bearings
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
        # Every landmark in every view: views 1 and 3 are contracted once.
        self.fixed = isinstance(self.sensor, BearingSensor) and self.sensor.complete
        fixed = self.fixed and not self.analytic
        self._truth: Evaluator | None = None  # the exact tensor (analysis mode)
        if self.analytic:
            self._truth = Evaluator("tensor_from_poses")
            self._truth.inputs[0][...] = camera1
            self._exact = TensorMeter(sc.sensor)
        self.estimator = Estimator(
            sc.sensor,
            seed=sc.seed,
            covariance=with_cov,
            views=(self.sensor.theta1, self.sensor.theta3) if fixed else None,
            tracker=getattr(self.sensor, "tracker", None),
            cov_scale=float(sc.camera.redetect_every) if self.rendered else 1.0,
        )

    def __call__(self, pose: NDArray[np.float64]) -> Observation:
        """The observation of the current view at the true ``pose``.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            The current true pose (m, m, rad); only the sensor's projection sees it.

        Returns
        -------
        Observation
            Bearings against the fixed views, bearing triplets, a rendered image, or
            (analysis mode) the exact tensor.
        """
        if self._truth is not None:
            self._truth.inputs[1][...] = pose
            (T,) = self._truth.run()
            return Tensor(self._exact.exact(T))
        if self.fixed:
            assert isinstance(self.sensor, BearingSensor)
            return Bearings(self.sensor.current(pose))
        if self.rendered:
            return self.sensor.observe(pose)  # type: ignore[union-attr]
        assert isinstance(self.sensor, BearingSensor)
        th1, th2, th3, _ = self.sensor.measure(pose)
        return Triplets(th1, th2, th3)

    def after_step(self) -> None:
        """After the controller's step: the rendered sensor's figures and frames."""
        if self.rendered:
            b = self.estimator.bearings
            self.sensor.after_step(  # type: ignore[union-attr]
                None if b is None else b[1], self.estimator.index
            )

    def figures(self) -> dict:
        """Tracking figures of a rendered camera; empty for the ideal sensor.

        Returns
        -------
        dict
            The rendered sensor's timing and track figures, or ``{}``.
        """
        figures = getattr(self.sensor, "figures", None)
        return figures() if figures is not None else {}
