"""Monte Carlo over the noise draws of a scenario: one start, many seeds.

With bearing noise the final error of a closed loop is a random variable, and one
run says little about it. :func:`noise_monte_carlo` runs the scenario with the seeds
``seed, seed + 1, ...`` (same start, same landmarks; only the noise draws and
RANSAC's samples change) through :func:`tt1d_ctrl.campaigns.campaign.run_campaign`, and
:func:`monte_carlo_verdict` states which share of the runs ends within the
scenario's tolerances, with the worst runs and the commands that rerun them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.campaigns.campaign import run_campaign
from tt1d_ctrl.campaigns.summary import percentiles
from tt1d_ctrl.sim.run_record import Verdict
from tt1d_ctrl.sim.scenario import Scenario

__all__ = [
    "DEFAULT_RUNS",
    "DEFAULT_SHARE",
    "MonteCarloConfig",
    "is_random",
    "monte_carlo_verdict",
    "noise_monte_carlo",
]

#: Runs of the report's Monte Carlo (``tt1d report --mc-runs``).
DEFAULT_RUNS = 100
#: Share of the runs that must end within the tolerances (``--mc-share``).
DEFAULT_SHARE = 0.95
#: Worst runs listed, with their rerun commands.
_LISTED = 5


@dataclass(frozen=True, slots=True)
class MonteCarloConfig:
    """What the report's Monte Carlo runs.

    ``runs``: number of seeds; ``share``: the fraction, in (0, 1], of them that must
    end within the tolerances; ``workers``: local processes; ``scenario_path``: the
    scenario file as written in the rerun commands (None: no commands).
    """

    runs: int = DEFAULT_RUNS
    share: float = DEFAULT_SHARE
    workers: int = 1
    scenario_path: str | None = None

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"Monte Carlo runs must be >= 1, got {self.runs}")
        if not 0.0 < self.share <= 1.0:
            raise ValueError(f"Monte Carlo share must be in (0, 1], got {self.share}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")


def is_random(sc: Scenario) -> bool:
    """Whether the seed changes a run of ``sc`` (noise, outliers, drops, images).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    bool
        True with bearing noise, outliers, dropped points or actuator noise, and
        always with the rendered camera (the seed draws its marker patterns, image
        noise and occlusions); runs of a scenario without any of these are identical
        whatever the seed.
    """
    s, r = sc.sensor, sc.robot
    return bool(
        sc.camera.mode == "rendered"
        or s.noise > 0
        or s.outlier_fraction > 0
        or s.dropout_fraction > 0
        or r.noise_v > 0
        or r.noise_omega > 0
    )


def noise_monte_carlo(
    sc: Scenario,
    runs: int,
    *,
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
) -> list[dict]:
    """Run ``sc`` with the seeds ``sc.seed, ..., sc.seed + runs - 1``.

    Parameters
    ----------
    sc : Scenario
        The scenario; only its seed changes from run to run.
    runs : int
        Number of runs, at least 1.
    workers : int, optional
        Local processes (default 1: in this process).
    progress : callable, optional
        Called with the number of runs finished, as they finish (a batch at a
        time).

    Returns
    -------
    list of dict
        The results of :func:`tt1d_ctrl.campaigns.campaign.run_campaign`, in seed order
        (``seed``, ``converged``, ``final_pose_m_m_deg``, ``position_error_m``,
        ``orientation_error_deg``, ...; ``error`` for a run that raised).
    """
    planned = [{"seed": sc.seed + i} for i in range(runs)]
    return run_campaign(sc, planned, workers=workers, progress=progress)


def monte_carlo_verdict(
    results: list[dict], sc: Scenario, cfg: MonteCarloConfig
) -> Verdict:
    """``run.monte_carlo``: the share of seeded runs within the tolerances.

    Parameters
    ----------
    results : list of dict
        From :func:`noise_monte_carlo`.
    sc : Scenario
        The scenario (its tolerances and noise).
    cfg : MonteCarloConfig
        The required share and the scenario path of the rerun commands.

    Returns
    -------
    Verdict
        Passed when at least ``cfg.share`` of the runs kept the tolerances over the
        last ``tolerances.window`` seconds (their envelope; a stopped or failed run
        counts as outside). Numbers: the runs and seeds, the share, the percentiles
        of the envelope and of the last sample (cm, deg) over the runs that ran to
        their end, and the worst runs.
    """
    n = len(results)
    # precision over the runs that ran to their end (a stopped run's last second
    # is before its stop); stopped and failed runs count as outside
    ok = [r for r in results if "error" not in r and not r.get("stopped")]
    within = sum(bool(r["converged"]) for r in results)
    pos = [100.0 * r["envelope_position_m"] for r in ok]
    ang = [r["envelope_orientation_deg"] for r in ok]
    tol = sc.tolerances
    tol_deg = float(np.degrees(tol.orientation))

    def excess(r: dict) -> float:  # how far outside, relative to the tolerances
        return max(
            r["envelope_position_m"] / tol.position,
            r["envelope_orientation_deg"] / tol_deg,
        )

    def rank(r: dict) -> tuple[int, float]:  # worst first
        if "error" in r:
            return (0, 0.0)
        if r.get("stopped"):  # its envelope is the second before the stop
            return (1, -excess(r))
        return (2, -excess(r))  # by the envelope relative to the tolerances

    outside = sorted((r for r in results if not r["converged"]), key=rank)
    listed: list[dict[str, Any]] = []
    for r in outside[:_LISTED]:
        item: dict[str, Any] = {"seed": r["seed"]}
        if "error" in r:
            item["error"] = r["error"]
        else:
            item |= {
                "envelope_position_cm": 100.0 * r["envelope_position_m"],
                "envelope_orientation_deg": r["envelope_orientation_deg"],
                "final_position_cm": 100.0 * r["position_error_m"],
                "stopped": r["stopped"],
            }
        if cfg.scenario_path is not None:
            stem = Path(cfg.scenario_path).stem
            item["rerun"] = (
                f"tt1d simulate {cfg.scenario_path} --seed {r['seed']} "
                f"--out runs/{stem}_seed{r['seed']}"
            )
        listed.append(item)
    share = within / n
    numbers: dict[str, Any] = {
        "runs": n,
        "seeds": [results[0]["seed"], results[-1]["seed"]],
        "noise_deg": float(np.degrees(sc.sensor.noise)),
        "within": within,
        "share": share,
        "required_share": cfg.share,
        "errors": sum("error" in r for r in results),
        "stopped": sum(bool(r.get("stopped")) for r in results if "error" not in r),
        "window_s": tol.window,
        "envelope_position_cm": percentiles(pos),
        "envelope_orientation_deg": percentiles(ang),
        "final_position_cm": percentiles([100.0 * r["position_error_m"] for r in ok]),
        "final_orientation_deg": percentiles([r["orientation_error_deg"] for r in ok]),
        "outside": listed,
    }
    detail = ""
    if listed:
        worst = listed[0]
        if "error" in worst:
            what = worst["error"]
        elif worst["stopped"]:
            what = worst["stopped"]
        else:
            what = (
                f"envelope {worst['envelope_position_cm']:.3g} cm, "
                f"{worst['envelope_orientation_deg']:.3g} deg"
            )
        shown = "" if len(listed) == n - within else f" ({len(listed)} worst listed)"
        detail = f"{n - within} of {n} runs end outside{shown}; the worst is seed "
        detail += f"{worst['seed']} ({what})"
        detail += f": `{worst['rerun']}`." if "rerun" in worst else "."
    return Verdict(
        "run.monte_carlo",
        f"Pose regulation over {n} seeded noise draws",
        share >= cfg.share,
        f"at least {100 * cfg.share:g} % of {n} runs (seeds {numbers['seeds'][0]}-"
        f"{numbers['seeds'][1]}: same start and scene, new noise draws) stay within "
        f"{100 * tol.position:g} cm and {tol_deg:g} deg over their last "
        f"{tol.window:g} s",
        numbers,
        detail,
    )
