"""``run.regulation``: whether the run ended with its true pose at the target."""

from __future__ import annotations

import math

import numpy as np

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = ["regulation_verdict"]


def regulation_verdict(rec: RunRecord) -> Verdict:
    """``run.regulation``: the run finished with its true pose within tolerances.

    Parameters
    ----------
    rec : RunRecord
        The run; its last true pose ``x[-1]`` (m, m, rad), its summary's ``stopped``
        and the scenario's ``tolerances`` (position in m, orientation in rad).

    Returns
    -------
    Verdict
        Passed when the run was not stopped and the final distance to the target and
        the wrapped heading are within the tolerances; numbers in cm and degrees.
    """
    tol = rec.scenario.tolerances
    x = rec.get("x")[-1]
    pos = float(np.hypot(x[0], x[1]))
    ang = abs(float(wrap_angle(x[2])))
    stopped = rec.summary.get("stopped")
    return Verdict(
        "run.regulation",
        "Pose regulation: final pose at the target",
        stopped is None and pos <= tol.position and ang <= tol.orientation,
        f"the run was not stopped, and its final |position| ≤ {100 * tol.position:g}"
        f" cm and |φ| ≤ {math.degrees(tol.orientation):g} deg (scenario "
        "tolerances, true pose)",
        {
            "position_error_cm": 100 * pos,
            "orientation_error_deg": math.degrees(ang),
            "final_pose": [float(x[0]), float(x[1]), math.degrees(float(x[2]))],
            "duration_s": float(rec.get("t")[-1]),
            "stopped": stopped,
        },
        f"The run stopped early: {stopped}." if stopped else "",
    )
