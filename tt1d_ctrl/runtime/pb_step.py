"""The position-based control step after the SVD, as one CasADi function.

With the ideal sensor seeing every landmark and the fused EKF, a step of the PB
scheme is: the SVD of the tensor's system (LAPACK), then

1. the null vector and the first-order covariance of ``N``
   (:func:`tt1d_ctrl.geometry.kernels.statistics`),
2. the meter's determination rule
   (:func:`tt1d_ctrl.runtime.meter.determination_function`),
3. the EKF's predict (with the command executed) and update with ``z = (N122, N211,
   N111)`` and ``R`` the covariance block plus the floor (or a fixed ``R``), gated
   (:func:`tt1d_ctrl.filters.fused_ekf.fused_functions`), kept only if determined,
4. law (13) on the new mean (:func:`tt1d_ctrl.control.io_linearizing.io_law`).

:func:`pb_step_function` composes those very functions into one, so that the control
loop pays one SVD and one evaluation a step instead of a dozen calls with their
Python glue. :mod:`tt1d_ctrl.runtime.steppers` uses it where it applies; the tests
check it against the step-by-step objects (equal to round-off).
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from tt1d_ctrl.control.io_linearizing import io_law
from tt1d_ctrl.conventions import MEASURED_ELEMENTS
from tt1d_ctrl.filters.fused_ekf import fused_functions
from tt1d_ctrl.geometry.kernels import statistics
from tt1d_ctrl.runtime.meter import determination_function

__all__ = ["INPUTS", "OUTPUTS", "pb_step_function"]

#: Names of the inputs of :func:`pb_step_function`, in order.
INPUTS = (
    "vt", "s", "n", "x", "P", "u", "predict", "Q", "Ts", "ell", "use_cov", "R",
    "floor", "min_gap", "gate", "c1", "ref", "rate", "k",
)  # fmt: skip
#: Names of its outputs, in order.
OUTPUTS = (
    "x_new", "P_new", "u_cmd", "error", "N", "gap", "determined", "degenerate",
    "nis", "accepted",
)  # fmt: skip

_MEASURED = list(MEASURED_ELEMENTS)


@cache
def pb_step_function() -> ca.Function:
    """``pb_step``: one PB control step from the SVD of the calibrated system.

    Inputs (:data:`INPUTS`): ``vt`` (6, 6), ``s`` (6,) the SVD, ``n`` its rows;
    ``x`` (3,), ``P`` (3, 3) the filter's belief; ``u`` (2,) the command executed
    and ``predict`` (0 or 1: predict with it first); ``Q``, ``Ts``, ``ell`` the
    model's; ``use_cov`` (1: ``R`` = the estimate's covariance block + ``floor``; 0:
    ``R`` as given); ``min_gap``; ``gate`` (NIS bound, inf for none); ``c1`` the
    filter's camera 1; ``ref``, ``rate`` (2,) the reference and the rate law (13)
    feeds forward; ``k`` (2,) its gains.

    Outputs (:data:`OUTPUTS`): the new belief ``x_new`` (heading not wrapped),
    ``P_new``; the command ``u_cmd`` and tracking ``error`` of law (13); the
    measurement ``N``, ``gap``, ``determined``, ``degenerate`` (flags 0/1); the
    ``nis`` of the update and whether it was ``accepted`` (determined and within the
    gate; otherwise the belief is the prediction).
    """
    stats = statistics(True).function
    decide = determination_function(6)
    predict, update = fused_functions()
    law = io_law()
    shapes = {
        "vt": (6, 6), "s": (6, 1), "x": (3, 1), "P": (3, 3), "u": (2, 1),
        "Q": (3, 3), "R": (3, 3), "floor": (3, 3), "c1": (3, 1), "ref": (2, 1),
        "rate": (2, 1), "k": (2, 1),
    }  # fmt: skip
    sym = {name: ca.SX.sym(name, *shapes.get(name, (1, 1))) for name in INPUTS}
    T, cov = stats(sym["vt"], sym["s"], sym["n"])
    N, gap, determined, degenerate = decide(T, sym["s"], sym["min_gap"])
    z = N[_MEASURED]
    R_est = cov[_MEASURED, _MEASURED] + sym["floor"]
    R = ca.if_else(sym["use_cov"], R_est, sym["R"])
    x_pred, P_pred = predict(
        sym["x"], sym["P"], sym["u"], sym["Q"], sym["Ts"], sym["ell"]
    )
    x_pred = ca.if_else(sym["predict"], x_pred, sym["x"])
    P_pred = ca.if_else(sym["predict"], P_pred, sym["P"])
    x_post, P_post, _, _, nis, _ = update(x_pred, P_pred, z, R, sym["c1"])
    accepted = ca.logic_and(determined, nis <= sym["gate"])
    x_new = ca.if_else(accepted, x_post, x_pred)
    P_new = ca.if_else(accepted, P_post, P_pred)
    u_cmd, error = law(x_new, sym["ref"], sym["rate"], sym["k"], sym["ell"])
    outs = [
        x_new, P_new, u_cmd, error, N, gap, determined, degenerate, nis, accepted,
    ]  # fmt: skip
    return ca.Function(
        "pb_step", [sym[n] for n in INPUTS], [ca.densify(o) for o in outs],
        list(INPUTS), list(OUTPUTS),
    )  # fmt: skip
