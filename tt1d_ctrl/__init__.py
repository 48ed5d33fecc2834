"""tt1d-ctrl: visual pose regulation of mobile robots from the 1D trifocal tensor.

The public API. Conventions (frames, bearing sign, tensor order, units) are stated
once in :mod:`tt1d_ctrl.conventions`; every derived quantity is evaluated through the
generated CasADi functions of :mod:`tt1d_ctrl.functions`.
"""

from tt1d_ctrl.conventions import (
    CALIBRATION_CONSTRAINTS,
    TENSOR_LABELS,
    bearing_to_point,
    bearings,
    camera_coordinates,
    point_to_bearing,
    wrap_angle,
)
from tt1d_ctrl.errors import DegenerateGeometryError, TrackingLostError
from tt1d_ctrl.estimation import (
    TensorEstimate,
    estimate_tensor,
    estimate_tensor_from_points,
    normalize_tensor,
    transfer_errors,
)
from tt1d_ctrl.functions import Evaluator, casadi_function, evaluate
from tt1d_ctrl.geometry import tensor_from_poses, trifocal_residuals
from tt1d_ctrl.recovery import PosePrior, PoseRecovery, recover_poses

__version__ = "0.1.0"

__all__ = [
    "CALIBRATION_CONSTRAINTS",
    "TENSOR_LABELS",
    "DegenerateGeometryError",
    "Evaluator",
    "PosePrior",
    "PoseRecovery",
    "TensorEstimate",
    "TrackingLostError",
    "bearing_to_point",
    "bearings",
    "camera_coordinates",
    "casadi_function",
    "estimate_tensor",
    "estimate_tensor_from_points",
    "evaluate",
    "normalize_tensor",
    "point_to_bearing",
    "recover_poses",
    "tensor_from_poses",
    "transfer_errors",
    "trifocal_residuals",
    "wrap_angle",
]
