"""The stability verdict of the polar image-based law (theory §13).

The law's Lyapunov function ``V = rho^2/2 + alpha^2/2 + h (|C1|/L) gamma^2/2``
decreases whenever ``k_alpha > (k_v / rho_s) |1/|C1| - 1/L|`` (proven in
``derivations/polar.py``, for the camera on the axle, ``ell = 0``, and commands within
the robot's limits). Two verdicts read the run: ``ib.polar_condition``, the condition
with the run's true ``|C1|`` (camera 1's distance to the target, which the law does
not know); ``ib.polar_lyapunov``, ``V`` evaluated on the true path (generated
``ib_polar_lyapunov``) over the steps of the polar law.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tt1d_ctrl.control.sliding_mode import Phase
from tt1d_ctrl.functions import casadi_function
from tt1d_ctrl.geometry.tensor import at_target as camera_at_target
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = ["V_END", "V_GROWTH", "polar_stability"]

#: V may exceed its value at the start of the polar law by this fraction (the
#: sampled law at 10 Hz and the noise of the estimated terms).
V_GROWTH = 0.05
#: ... and must end the polar law below this fraction of it.
V_END = 0.1


def polar_stability(rec: RunRecord) -> tuple[list[Verdict], dict[str, Any], dict]:
    """``ib.polar_condition`` and ``ib.polar_lyapunov``: the condition, and V.

    Parameters
    ----------
    rec : RunRecord
        An IB run of the polar law.

    Returns
    -------
    verdicts : list of Verdict
        ``[ib.polar_condition, ib.polar_lyapunov]``: the sufficient condition with
        the true ``|C1|``; ``V`` on the true path.
    details : dict
        The numbers of both.
    series : dict
        ``polar_law`` True, ``polar_true`` (n, 3) true (rho, alpha, gamma) and
        ``polar_V`` (n,) V on the true path (nan outside the polar law's steps).
    """
    p = rec.scenario.ib
    n = rec.n
    rho1 = float(np.hypot(*rec.camera1[:2]))
    at_target = camera_at_target(rec.camera1)  # |C1| = 0: no V is defined
    if at_target:
        bound = math.inf
        state, V = np.full((n, 3), np.nan), np.full(n, np.nan)
    else:
        bound = p.polar_k_v / p.polar_rho_s * abs(1.0 / rho1 - 1.0 / p.polar_L)
        x = rec.get("x")[:n]
        f = casadi_function("ib_polar_lyapunov").map(n)  # the steps as columns
        state, V = f(x.T, rho1, p.polar_h, p.polar_L)
        state, V = np.asarray(state).T, np.ravel(np.asarray(V))
    margin = p.polar_k_alpha - bound
    polar = rec.get("phase")[:n] == Phase.POLAR
    V_run = np.where(polar, V, np.nan)
    steps = np.flatnonzero(polar)
    if steps.size:
        v0 = float(V[steps[0]])
        growth = float(V[steps].max() / v0 - 1.0) if v0 > 0 else 0.0
        end = float(V[steps[-1]] / v0) if v0 > 0 else 0.0
    else:
        v0 = growth = end = math.nan
    ell = rec.scenario.robot.ell  # the proof's camera is on the axle
    if at_target:
        why = (
            "camera 1 is at the target (|C1| = 0): the condition's 1/|C1| and V "
            "(theory §13) are not defined, and every tensor of such views is "
            "degenerate (camera1_at_target)"
        )
    elif ell != 0.0:
        why = (
            f"the run's camera offset ell = {ell:g} m is not 0: the condition is "
            "proven for the camera on the axle only, so it guarantees nothing here"
        )
    elif margin > 0:
        why = "the gains guarantee V' <= 0 at this distance"
    else:
        why = (
            "the condition fails: with this |C1| the stand-in L is too far from it "
            "for k_alpha, so V' <= 0 is no longer guaranteed (the run may still "
            "converge)"
        )
    cond = Verdict(
        "ib.polar_condition",
        "Polar law: the stability condition of theory §13 for this run",
        margin > 0 and ell == 0.0,
        f"k_alpha > (k_v/rho_s)|1/|C1| - 1/L| with the run's true |C1| = {rho1:.3g} m "
        "(sufficient for V' <= 0 with ell = 0 and unsaturated commands)",
        {
            "C1_distance_m": rho1,
            "k_alpha": p.polar_k_alpha,
            "condition_bound": bound,
            "margin": margin,
            "ell_m": ell,
        },
        why,
    )
    ok = bool(steps.size) and growth <= V_GROWTH and end <= V_END
    numbers = {
        "polar_steps": int(steps.size),
        "V_start": v0,
        "V_growth": growth,
        "V_end_over_start": end,
    }
    if ok:
        why = "V never rose above its start beyond the allowance, and fell below it"
    elif at_target:
        why = "camera 1 is at the target: V is not defined (|C1| = 0)"
    elif not steps.size:
        why = "the polar law never ran"
    else:
        why = (
            "V grew or did not fall along the true path: the law did not converge "
            "as designed (an offset ell or saturated commands break the proof's "
            "assumptions)"
        )
    lyap = Verdict(
        "ib.polar_lyapunov",
        "Polar law: V decreasing along the true path (theory §13)",
        ok,
        f"on the true path V stays within {V_GROWTH:.0%} of its start and ends the "
        f"polar law below {V_END:.0%} of it",
        numbers,
        why,
    )
    series = {"polar_law": True, "polar_true": state, "polar_V": V_run}
    return [cond, lyap], {**cond.numbers, **numbers}, series
