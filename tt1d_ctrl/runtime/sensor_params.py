"""The ``[sensor]`` table: how bearings are measured and the tensor estimated.

The bearing errors (``noise``, ``outlier_fraction``, ``dropout_fraction``) are what a
simulated sensor adds; the estimator's settings (``mode``, ``ransac_threshold``,
``min_gap``, and the outlier fraction it must expect) are the runtime controller's
(:class:`~tt1d_ctrl.runtime.meter.TensorMeter`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tt1d_ctrl.params import DEG, check_fields, key

__all__ = ["SensorParams"]


@dataclass(frozen=True, slots=True)
class SensorParams:
    """How bearings are measured and the tensor obtained from them.

    ``mode``: ``"estimated"`` (bearings -> calibrated 5-point estimate at every step)
    or ``"analytic"`` (the exact tensor of the true poses: ground truth, for analysis
    only). ``noise`` bearing noise std (rad); ``outlier_fraction`` share of wrong
    correspondences per frame (RANSAC is used when > 0); ``dropout_fraction`` share of
    points missing per frame; ``ransac_threshold`` (rad); ``min_gap``: the estimate is
    used only when its two smallest singular values differ by this factor (a 1-D null
    space, theory §8: not at camera 1).
    """

    mode: str = field(
        default="estimated",
        metadata=key("mode", None, choices=("estimated", "analytic")),
    )
    noise: float = field(
        default=0.0, metadata=key("noise_deg", "deg", scale=DEG, ge=0, lt=90)
    )
    outlier_fraction: float = field(
        default=0.0, metadata=key("outlier_fraction", None, ge=0, lt=0.5)
    )
    dropout_fraction: float = field(
        default=0.0, metadata=key("dropout_fraction", None, ge=0, lt=0.8)
    )
    ransac_threshold: float = field(
        default=1.5 * DEG,
        metadata=key("ransac_threshold_deg", "deg", scale=DEG, gt=0),
    )
    min_gap: float = field(default=2.5, metadata=key("min_gap", None, gt=1))

    def __post_init__(self) -> None:
        check_fields(self, "sensor.")
