"""``run.regulation``: whether the run settled with its true pose at the target."""

from __future__ import annotations

import math

from tt1d_ctrl.sim.metrics import envelope, judged, pose_error
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = ["regulation_verdict"]


def regulation_verdict(rec: RunRecord) -> Verdict:
    """``run.regulation``: the run kept its true pose at the target to the end.

    Judged by the envelope: the worst distance and heading error over the last
    ``tolerances.window`` seconds (:func:`tt1d_ctrl.sim.metrics.envelope`), so that a
    limit cycle cannot pass on the parity of its last step.

    Parameters
    ----------
    rec : RunRecord
        The run: its true poses ``x`` (m, m, rad) at times ``t`` (s), its summary's
        ``stopped`` and the scenario's ``tolerances`` (position in m, orientation in
        rad, window in s).

    Returns
    -------
    Verdict
        Passed when the run was not stopped, lasted its envelope window
        (:func:`~tt1d_ctrl.sim.metrics.judged`) and its envelope is within the
        tolerances; numbers in cm and degrees (the envelope, and the last sample).
    """
    tol = rec.scenario.tolerances
    t, xs = rec.get("t"), rec.get("x")
    pos, ang = envelope(t, xs, tol.window)
    final_pos, final_ang = pose_error(xs[-1])
    x = xs[-1]
    stopped = rec.summary.get("stopped")
    whole = judged(float(t[-1] - t[0]), tol.window)
    if stopped:
        why = f"The run stopped early: {stopped}."
    elif not whole:
        why = f"The run is shorter than the {tol.window:g} s window it is judged over."
    else:
        why = ""
    return Verdict(
        "run.regulation",
        "Pose regulation: the pose settles at the target",
        stopped is None and whole and pos <= tol.position and ang <= tol.orientation,
        f"the run was not stopped, lasted its window, and over its last "
        f"{tol.window:g} s its worst "
        f"|position| ≤ {100 * tol.position:g} cm and worst |φ| ≤ "
        f"{math.degrees(tol.orientation):g} deg (scenario tolerances, true pose)",
        {
            "envelope_position_cm": 100 * pos,
            "envelope_orientation_deg": math.degrees(ang),
            "window_s": tol.window,
            "position_error_cm": 100 * final_pos,
            "orientation_error_deg": math.degrees(final_ang),
            "final_pose_m_m_deg": [float(x[0]), float(x[1]), math.degrees(float(x[2]))],
            "duration_s": float(t[-1]),
            "stopped": stopped,
        },
        why,
    )
