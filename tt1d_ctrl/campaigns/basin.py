"""The basin of attraction of a scheme: its outcome over a grid of starts.

The standard figure of nonlinear control papers: success over a grid of start
positions for several headings, with the cause of each failure. :func:`basin_campaigns`
runs the report's grid (:data:`BASIN_BOX`: x in [-1.5, 1.5] m, y in [-2.5, -1] m,
headings in [-90, 90] deg, ``grid_points`` values each) with the ideal sensor, for the
run's law and, for the image-based scheme, the other law beside it (the polar law
and the paper's sliding mode). Every cell keeps its outcome
(:func:`~tt1d_ctrl.campaigns.summary.outcome`) and the command that reruns it.
``tt1d sweep`` draws the same figure from any ``[sweep]`` grid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tt1d_ctrl import registry
from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.campaigns.campaign import SweepSpec, grid_size, plan_runs, run_campaign
from tt1d_ctrl.campaigns.summary import summarize_campaign
from tt1d_ctrl.sim.scenario import Scenario

__all__ = [
    "BASIN_BOX",
    "BASIN_DURATION",
    "BasinConfig",
    "basin_campaigns",
    "basin_laws",
]

#: The box of starts of the basin grid (m, m, deg).
BASIN_BOX = {"x_m": (-1.5, 1.5), "y_m": (-2.5, -1.0), "phi_deg": (-90.0, 90.0)}
#: The shortest run of a basin cell per scheme (s): the far corners are 2.9 m away.
BASIN_DURATION = {"ib": 25.0, "pb": 40.0}


def basin_laws(sc: Scenario) -> list[tuple[str, str | None]]:
    """The laws a basin map shows side by side: ``(label, ib.law or None)``.

    The run's own law first; for the image-based scheme also the package's other
    image-based laws (a law of an installed package is mapped when it is the run's
    own). None: the scheme's law is not changed (the position-based scheme).

    Parameters
    ----------
    sc : Scenario
        The run's scenario.

    Returns
    -------
    list of (str, str or None)
    """
    own = law_of(sc)
    if sc.scheme != "ib":
        return [(own.label, None)]
    others = [n for n in registry.BUILTIN["laws"] if n != own.name]
    laws = [own] + [registry.law_spec(n) for n in others]
    return [(spec.label, spec.name) for spec in laws if spec.scheme == "ib"]


@dataclass(frozen=True, slots=True)
class BasinConfig:
    """What the report's basin grid runs.

    ``grid_points``: values per swept quantity (x, y, heading; 5 gives 125 starts);
    ``workers``: local processes; ``scenario_path``: the scenario file as written in
    the rerun commands.
    """

    grid_points: int = 5
    workers: int = 1
    scenario_path: str = "SCENARIO.toml"

    def __post_init__(self) -> None:
        if self.grid_points < 2:
            raise ValueError(
                f"the basin grid needs >= 2 points per axis, got {self.grid_points}"
            )


def basin_campaigns(
    sc: Scenario,
    cfg: BasinConfig,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the basin grid for the scheme's law(s).

    Parameters
    ----------
    sc : Scenario
        The run's scenario: its scheme, law, gains and noise; the sensor is ideal
        and the duration at least :data:`BASIN_DURATION`.
    cfg : BasinConfig
        Grid size, workers, scenario path of the rerun commands.
    progress : callable, optional
        Called with the number of runs finished, as they finish (a batch at a
        time).

    Returns
    -------
    list of dict
        Per law, the run's own first: ``label``, ``law``, ``duration_s``, ``runs``,
        ``share`` (fraction that converged), ``outcomes`` (count per cause) and
        ``results`` (each with ``x0_m_m_deg``, ``outcome`` and ``rerun``).
    """
    spec = SweepSpec("grid", dict(BASIN_BOX), grid_points=cfg.grid_points)
    duration = max(sc.duration, BASIN_DURATION[sc.scheme])
    base = sc.with_overrides(camera__mode="ideal", duration=duration)
    planned = plan_runs(base, spec, grid_size(spec), base.seed)
    tol = (sc.tolerances.position, math.degrees(sc.tolerances.orientation))
    out = []
    for label, law in basin_laws(sc):
        one = base if law is None else base.with_overrides(ib__law=law)
        extra = f" --camera ideal --duration {duration:g}"
        if law is not None:
            extra += f" --set ib.law={law}"
        results = run_campaign(one, planned, workers=cfg.workers, progress=progress)
        summary = summarize_campaign(results, cfg.scenario_path, tol, extra=extra)
        if law is not None:  # each law's reruns in their own folders
            stem = Path(cfg.scenario_path).stem
            for r in summary["results"]:
                r["rerun"] = r["rerun"].replace(
                    f"--out runs/{stem}_seed", f"--out runs/{stem}_{law}_seed"
                )
        keep = ("x0_m_m_deg", "seed", "outcome", "rerun", "envelope_position_m",
                "envelope_orientation_deg")  # fmt: skip
        out.append(
            {
                "label": label,
                "law": law,
                "duration_s": duration,
                "runs": summary["runs"],
                "share": summary["success_rate"],
                "outcomes": summary["outcomes"],
                "results": [
                    {k: r[k] for k in keep if k in r} for r in summary["results"]
                ],
            }
        )
    return out
