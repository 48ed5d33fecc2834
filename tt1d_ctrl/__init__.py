"""tt1d-ctrl: visual pose regulation of mobile robots from the 1D trifocal tensor.

The public API. Conventions (frames, bearing sign, tensor order, units) are stated
once in :mod:`tt1d_ctrl.conventions`; every derived quantity is evaluated through the
generated CasADi functions of :mod:`tt1d_ctrl.functions`.
"""

import os as _os

# Every matrix here is tiny (at most tens of rows): a multi-threaded BLAS only adds
# synchronisation, up to 1000x on a small SVD. Pin it to one thread unless the user
# chose otherwise; effective when tt1d_ctrl is imported before numpy (as by `tt1d`).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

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
from tt1d_ctrl.functions import Evaluator, casadi_function, evaluate
from tt1d_ctrl.geometry.estimation import (
    TensorEstimate,
    estimate_tensor,
    estimate_tensor_from_points,
    normalize_tensor,
    transfer_errors,
)
from tt1d_ctrl.geometry.recovery import PosePrior, PoseRecovery, recover_poses
from tt1d_ctrl.geometry.tensor import tensor_from_poses, trifocal_residuals


def __getattr__(name: str):
    # The closed loop pulls in filterpy and the scenario machinery: imported lazily so
    # that ``import tt1d_ctrl`` (and ``tt1d --help``) stay fast.
    lazy = {
        "simulate": ("tt1d_ctrl.sim.simulation", "simulate"),
        "SimulationResult": ("tt1d_ctrl.sim.simulation", "SimulationResult"),
        "load_scenario": ("tt1d_ctrl.sim.scenario_io", "load_scenario"),
        "Scenario": ("tt1d_ctrl.sim.scenario", "Scenario"),
        "SlidingModeController": (
            "tt1d_ctrl.control.sliding_mode",
            "SlidingModeController",
        ),
        "IOLinearizingController": (
            "tt1d_ctrl.control.io_linearizing",
            "IOLinearizingController",
        ),
        "TensorEKF": ("tt1d_ctrl.filters.ekf", "TensorEKF"),
        "FilterParams": ("tt1d_ctrl.filters.ekf", "FilterParams"),
    }
    if name in lazy:
        import importlib

        module, attr = lazy[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'tt1d_ctrl' has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "CALIBRATION_CONSTRAINTS",
    "TENSOR_LABELS",
    "DegenerateGeometryError",
    "Evaluator",
    "FilterParams",
    "IOLinearizingController",
    "PosePrior",
    "PoseRecovery",
    "Scenario",
    "SimulationResult",
    "SlidingModeController",
    "TensorEKF",
    "TensorEstimate",
    "TrackingLostError",
    "bearing_to_point",
    "bearings",
    "camera_coordinates",
    "casadi_function",
    "estimate_tensor",
    "estimate_tensor_from_points",
    "evaluate",
    "load_scenario",
    "normalize_tensor",
    "point_to_bearing",
    "recover_poses",
    "simulate",
    "tensor_from_poses",
    "transfer_errors",
    "trifocal_residuals",
    "wrap_angle",
]
