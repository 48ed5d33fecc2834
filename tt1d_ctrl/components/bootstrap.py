"""The straight bootstrap the package's image-based laws share, and its stop.

Start at camera 1 (``scene.camera1 = "initial"``, as in the paper): the tensor is not
determined while camera 2 is at camera 1 (theory E13). The image-based laws then
drive straight ahead at ``ib.bootstrap_v`` until the estimate is determined, using
no ground truth, and give up at ``ib.tau`` if it never is.
"""

from __future__ import annotations

from typing import Any

from tt1d_ctrl.control.ib_params import IBParams
from tt1d_ctrl.errors import DegenerateGeometryError

__all__ = ["undetermined"]


def undetermined(
    first: str, m: Any, t: float, ib: IBParams, min_gap: float
) -> DegenerateGeometryError:
    """The stop of an IB run whose tensor was not (often enough) determined by ``tau``.

    Two causes look alike to the meter, and the message names both with what the
    controller knows: the straight bootstrap's length (its commanded speed over the
    time) and, when the last estimate was undetermined, its singular-value gap
    against the determination's ratio.

    Parameters
    ----------
    first : str
        What failed, first in the message.
    m : TensorMeasurement
        The last measurement.
    t : float
        Time since the first step (s).
    ib : IBParams
        The law's table (``bootstrap_v``).
    min_gap : float
        The determination's ratio (``sensor.min_gap``).

    Returns
    -------
    DegenerateGeometryError
        To raise.
    """
    gap = (
        ""
        if m.determined
        else f", and the last estimate's singular-value gap {m.gap:.3g} < "
        f"sensor.min_gap = {min_gap:g}"
    )
    return DegenerateGeometryError(
        f"{first}: {ib.bootstrap_v * t:.2g} m of straight bootstrap{gap}: either "
        "camera 2 never left a degenerate configuration (theory §8: camera 2 at "
        "camera 1, or camera 1 at the target) or the bearing noise hides the "
        "geometry (sensor.noise_deg)"
    )
