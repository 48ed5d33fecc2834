"""What the runtime controller observes of the current view, one per control step.

:class:`~tt1d_ctrl.runtime.controller.RuntimeController` takes one of these with
each timestamped step: the current view's bearings against fixed views 1 and 3
(:class:`Bearings`), bearing triplets of matched points (:class:`Triplets`), a camera
image it tracks itself (:class:`Image`), or, in simulation analysis only, the exact
tensor (:class:`Tensor`). ``None`` is a missing frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.runtime.meter import CurrentFit, TensorMeasurement

__all__ = ["Bearings", "Image", "Observation", "Tensor", "Triplets"]


@dataclass(frozen=True, slots=True)
class Bearings:
    """The current view's bearings (rad), shape (n,), in the order of views 1 and 3.

    For a sensor that sees every landmark of the fixed views in every frame.
    ``rows`` (n, 6), optional: the design rows of ``theta2`` against the fixed views
    (:meth:`~tt1d_ctrl.geometry.fixed_views.FixedViewsEstimator.rows`), when the
    caller has built them already (the batched simulator builds them for many runs
    at once, :mod:`tt1d_ctrl.sim.batch`); the estimator builds them otherwise.
    ``fit``, optional: the whole fit of ``theta2``
    (:class:`~tt1d_ctrl.runtime.meter.CurrentFit`), when the caller made it (the
    batched simulator, for runs whose estimate needs no covariance).
    """

    theta2: NDArray[np.float64]
    rows: NDArray[np.float64] | None = field(default=None, compare=False, repr=False)
    fit: CurrentFit | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Triplets:
    """Bearings (rad) of matched points in views 1, 2 (current) and 3, each (m,)."""

    theta1: NDArray[np.float64]
    theta2: NDArray[np.float64]
    theta3: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Image:
    """A camera image of the current view (uint8, grey (h, w) or BGR (h, w, 3))."""

    image: NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class Tensor:
    """An exact tensor measurement (simulation analysis: ``sensor.mode = analytic``)."""

    measurement: TensorMeasurement


#: Any one observation.
Observation = Bearings | Triplets | Image | Tensor
