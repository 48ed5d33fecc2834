"""Counter-examples: a configuration the corrected theory says must fail, run.

Each scheme's report runs, beside the scenario, the case an erratum predicts to fail
(IB: the printed D21 of eq. (6) with the true heading of camera 1, theory E2; PB:
gains with ``k Ts`` beyond 2, theory E11), and its corrected twin.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tt1d_ctrl.analysis.regulation import regulation_verdict
from tt1d_ctrl.analysis.stability_ib import ib_stability
from tt1d_ctrl.analysis.stability_pb import pb_step_experiment
from tt1d_ctrl.registry import ROLES, law_spec
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = ["UNSTABLE_KTS", "run_counterexample"]


#: Gain of the PB counter-example: k Ts = 2.1 at Ts = 0.5 s (theory §7: diverges).
UNSTABLE_KTS = 2.1


def run_counterexample(rec: RunRecord) -> tuple[Verdict, dict[str, Any], Any]:
    """The scheme's counter-example verdict, its figures and its series.

    Parameters
    ----------
    rec : RunRecord
        The run whose scenario the counter-example starts from.

    Returns
    -------
    verdict : Verdict
        ``counterexample.E2`` (IB) or ``counterexample.E11`` (PB).
    details : dict
        The figures of both runs (the failing case and its corrected twin).
    series : object
        What the report's counter-example figure draws.
    """
    # The errata are the laws': their counter-examples run with the ideal sensor
    # (a rendered chain only adds its own errors, and minutes) and a correct model
    # of the offset (an ell error rescales law (13)'s loop gain, theory §7).
    sc = rec.scenario.with_overrides(camera__mode="ideal", robot__ell_error=0.0)
    if rec.scheme == "ib":
        from tt1d_ctrl.sim.simulation import simulate

        phi1 = float(rec.camera1[2])
        decoupling = "A" if sc.ib.decoupling == "paper" else sc.ib.decoupling
        runs = {
            d: RunRecord.from_result(
                simulate(  # a variant of the run, said for the run itself
                    sc.with_overrides(  # E2 is the printed sliding-mode law's
                        ib__law=ROLES["paper_ib_law"],
                        ib__switching="sign",  # a stronger robust term hides it
                        ib__decoupling=d,
                        ib__phi1=phi1,
                        ib__phi1_source="given",
                    ),
                    warn=False,
                ),
                name=f"{rec.name}, D21 {label}",
            )
            for d, label in ((decoupling, "corrected"), ("paper", "as printed"))
        }
        bad_rec, good_rec = runs["paper"], runs[decoupling]
        verdicts, _, series = ib_stability(bad_rec)
        verdicts = [regulation_verdict(bad_rec), *verdicts]
        failed = [v.key for v in verdicts if not v.passed]
        reg = verdicts[0].numbers
        good = regulation_verdict(good_rec)
        shown = "run.regulation" in failed and "ib.reaching" in failed
        theory = (
            "theory §4: the printed D21 gives "
            "det D·T_N² = -(tx2 sin 2φ1 + ty2 cos 2φ1) instead of -ty2; with "
            "φ̂1 = 0, as the paper recommends, the error disappears."
        )
        if not shown:
            theory = (
                "Not reproduced from this scenario: the printed D21 run kept "
                f"{'the regulation' if 'run.regulation' not in failed else 'reaching'}"
                f" ({reg['position_error_cm']:.3g} cm). " + theory
            )
        elif not good.passed:
            theory = (
                "The corrected twin did not converge from this scenario either "
                f"({good.numbers['position_error_cm']:.3g} cm). " + theory
            )
        verdict = Verdict(
            "counterexample.E2",
            "Erratum E2 in closed loop: the printed D21 with φ̂1 = φ1 fails"
            + (
                f" (the {law_spec(ROLES['paper_ib_law']).label}'s)"
                if rec.scenario.ib.law != ROLES["paper_ib_law"]
                else ""
            ),
            shown and good.passed,
            "the same scenario (ideal sensor, the paper's sign switching) with "
            "decoupling = 'paper' (D21 = -sin φ1/T_N as printed) "
            f"and φ̂1 = true φ1 = {math.degrees(phi1):.1f} deg fails the regulation "
            f"and reaching verdicts, and with the corrected D21 ({decoupling!r}) and "
            "the same φ̂1 it converges",
            {
                "position_error_cm": reg["position_error_cm"],
                "orientation_error_deg": reg["orientation_error_deg"],
                "failed_verdicts": failed,
                "corrected_position_error_cm": good.numbers["position_error_cm"],
                "corrected_orientation_error_deg": good.numbers[
                    "orientation_error_deg"
                ],
            },
            theory,
            kind="demo",
        )
        details = {
            "config": {"decoupling": "paper", "phi1_deg": math.degrees(phi1)},
            "verdicts": [v.to_dict() for v in verdicts],
        }
        return (
            verdict,
            details,
            {
                "record": bad_rec,
                "corrected": good_rec,
                "series": series,
            },
        )
    k = np.full(2, UNSTABLE_KTS / sc.pb.Ts)
    step = pb_step_experiment(sc, k)  # the run's plant, the gains beyond the bound
    design = pb_step_experiment(sc)  # the same plant, the scenario's gains
    ratio, ratio_design = step["ratio"], design["ratio"]
    grows = bool(np.all(np.abs(ratio) > 1.0))
    contracts = bool(np.all(np.abs(ratio_design) < 1.0))
    verdict = Verdict(
        "counterexample.E11",
        f"Erratum E11: k·Ts = {UNSTABLE_KTS:g} is unstable although k > 0",
        grows and contracts,
        f"on the run's plant, law (13) with k = {k[0]:g} 1/s (k·Ts = "
        f"{UNSTABLE_KTS:g}) makes the position error grow (|ratio| > 1 per step in "
        "both axes), while the scenario's gains make it contract",
        {
            "k_1": k[0],
            "kTs": UNSTABLE_KTS,
            "pole_1": 1.0 - UNSTABLE_KTS,
            "measured_ratio_1": ratio[0],
            "measured_ratio_2": ratio[1],
            "design_measured_ratio_1": ratio_design[0],
            "design_measured_ratio_2": ratio_design[1],
        },
        ("" if grows else "Not reproduced: with these gains the error did not "
         f"grow in both axes (ratios {ratio[0]:.3g}, {ratio[1]:.3g}). ")
        + ("" if contracts else "The scenario's own gains do not contract it "
           f"(ratios {ratio_design[0]:.3g}, {ratio_design[1]:.3g}). ")
        + "The paper's condition k > 0 is for continuous time (theory §7); sampled "
        "at Ts the eigenvalue 1 - k·Ts leaves the unit circle at k·Ts = 2.",
        kind="demo",
    )  # fmt: skip
    details = {"config": {"k": k, "kTs": UNSTABLE_KTS}}
    return verdict, details, {"step": step}
