"""Analysis of a finished run: every verdict of the report, with its numbers.

:func:`analyze` gathers, for one :class:`~tt1d_ctrl.sim.run_record.RunRecord`:

* **regulation**: the final true pose against the scenario's tolerances, and, when
  asked for, over many seeded noise draws (:mod:`tt1d_ctrl.campaigns.monte_carlo`);
* **stability** (:mod:`~tt1d_ctrl.analysis.stability_ib`,
:mod:`~tt1d_ctrl.analysis.stability_pb`):
  IB reaching condition, Lyapunov function, commutation and second-step decay; PB
  error-dynamics eigenvalues (python-control) against the measured decay, and the
  zero dynamics;
* **estimation** (PB): EKF errors within their ±3σ bounds, NEES against its χ² band;
* **observability** (:mod:`tt1d_ctrl.analysis.observability`): rank and conditioning of
  ``[H; HF; HF^2]`` along the run, and the configurations of theory §6 where it drops;
* **chattering** (:mod:`tt1d_ctrl.analysis.chattering`, IB): the switching functions
  compared at 10 Hz and at a finer rate;
* **counter-example**: a configuration the corrected theory says must fail, run to
  show that the verdicts can fail (IB: the printed D21 of eq. (6) with the true
  ``phi1``, erratum E2; PB: ``k Ts = 2.1``, erratum E11).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from tt1d_ctrl.analysis.chattering import CUTOFF_HZ, GRID_HZ, high_frequency_share
from tt1d_ctrl.analysis.counterexamples import run_counterexample
from tt1d_ctrl.analysis.observability import (
    observability_along,
    singular_cases,
    singular_cases_verdict,
    trajectory_verdict,
)
from tt1d_ctrl.analysis.regulation import regulation_verdict
from tt1d_ctrl.assembly.components import filter_of, law_of
from tt1d_ctrl.campaigns.basin import BasinConfig, basin_campaigns, basin_laws
from tt1d_ctrl.campaigns.monte_carlo import (
    MonteCarloConfig,
    is_random,
    monte_carlo_verdict,
    noise_monte_carlo,
)
from tt1d_ctrl.contracts import resolve
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.sim.metrics import chattering
from tt1d_ctrl.sim.run_record import RunRecord, Verdict, json_safe

__all__ = [
    "Analysis",
    "RunRecord",
    "Verdict",
    "analyze",
    "estimation_verdict",
    "regulation_verdict",
]


@dataclass(slots=True)
class Analysis:
    """Verdicts and figures of one run.

    Attributes
    ----------
    record : RunRecord
        The run analysed.
    verdicts : list of Verdict
        Every verdict, in report order.
    details : dict
        JSON-ready sections (``stability``, ``observability``, ``chattering``,
        ``estimation``, ``counterexample``).
    series : dict
        Arrays for the figures (not written to JSON).
    """

    record: RunRecord
    verdicts: list[Verdict]
    details: dict[str, Any] = field(default_factory=dict)
    series: dict[str, Any] = field(default_factory=dict)

    @property
    def failing(self) -> list[Verdict]:
        """The checks and facts that failed (a counter-example not shown is none)."""
        return [v for v in self.verdicts if v.kind != "demo" and not v.passed]

    @property
    def passed(self) -> bool:
        """Whether every check and fact passed (counter-examples apart)."""
        return not self.failing

    def counts(self) -> str:
        """``"9 of 9 checks pass, 1 of 1 derived facts hold, ..."``: in words.

        Returns
        -------
        str
            The passing checks out of all checks, the facts that hold, and the
            counter-examples shown.
        """
        checks = [v for v in self.verdicts if v.kind == "check"]
        ok = sum(v.passed for v in checks)
        text = f"{ok} of {len(checks)} checks pass"
        facts = [v for v in self.verdicts if v.kind == "fact"]
        if facts:
            held = sum(v.passed for v in facts)
            text += f", {held} of {len(facts)} derived facts hold"
        demos = [v for v in self.verdicts if v.kind == "demo"]
        if demos:
            shown = sum(v.passed for v in demos)
            text += f", {shown} of {len(demos)} counter-examples shown"
        return text

    def verdict(self, key: str) -> Verdict:
        """The verdict with this key (``KeyError`` listing the keys otherwise).

        Parameters
        ----------
        key : str
            Stable identifier of the verdict (``"ib.reaching"``).

        Returns
        -------
        Verdict

        Raises
        ------
        KeyError
            If no verdict has this key; the message lists the keys.
        """
        for v in self.verdicts:
            if v.key == key:
                return v
        raise KeyError(f"no verdict {key!r}; have {[v.key for v in self.verdicts]}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready content of ``analysis.json`` (without the figure list).

        Returns
        -------
        dict
            ``run``, ``scheme``, ``passed``, ``failing`` (the keys of the checks and
            facts that failed), ``verdicts`` (each from
            :meth:`Verdict.to_dict`), ``summary`` and the sections of
            :attr:`details`, passed through :func:`json_safe`.
        """
        rec = self.record
        return json_safe(
            {
                "run": rec.name,
                "scheme": rec.scheme,
                "passed": self.passed,
                "failing": [v.key for v in self.failing],
                "verdicts": [v.to_dict() for v in self.verdicts],
                "summary": rec.summary,
                **self.details,
            }
        )


def effective_samples(a: NDArray[np.float64]) -> float:
    """The effective number of independent samples of a correlated series.

    ``n / tau`` with the integrated autocorrelation time ``tau = 1 + 2 sum rho_k``
    of the sample autocorrelations ``rho_k``, summed by Geyer's initial positive
    sequence: in pairs ``rho_2m + rho_2m+1`` (``rho_0 = 1``) up to the first pair
    that is not positive. ``n`` for an uncorrelated series, 1 for a constant one
    (its samples repeat one value), never below 1 nor above ``n``.

    Parameters
    ----------
    a : ndarray, shape (n,)
        The series (e.g. one run's NEES, dimensionless).

    Returns
    -------
    float
        The effective sample size.
    """
    n = a.size
    if n < 3:
        return float(max(n, 1))
    d = a - a.mean()
    energy = float(d @ d)
    if energy == 0.0:
        return 1.0
    rho = np.correlate(d, d, "full")[n - 1 :] / energy  # lags 0 .. n - 1
    pairs = rho[: 2 * (n // 2)].reshape(-1, 2).sum(axis=1)  # Gamma_m, m = 0, 1, ...
    stop = np.flatnonzero(pairs <= 0.0)
    tau = 2.0 * float(pairs[: stop[0] if stop.size else pairs.size].sum()) - 1.0
    if tau <= 1.0:  # anticorrelated: no fewer samples than there are
        return float(n)
    return float(max(1.0, n / tau))


def estimation_verdict(rec: RunRecord) -> tuple[Verdict, dict[str, Any]]:
    """``pb.estimation``: EKF errors within ±3σ and NEES against its χ² band.

    The per-sample 95% band of a 3-dof NEES is ``[chi2.ppf(0.025, 3),
    chi2.ppf(0.975, 3)]``; for the time average of ``M`` independent samples it
    would be ``chi2.ppf(., 3 M) / M``, but one run's successive errors are
    correlated (most PB steps only predict), so ``M`` is the series' effective
    number of samples (:func:`effective_samples`: ``M`` over its integrated
    autocorrelation time), which widens the band as the correlation demands.

    Parameters
    ----------
    rec : RunRecord
        A PB run: true poses ``x``, estimates ``x_hat`` and standard deviations
        ``sigma`` (n + 1, 3) in m, m, rad, and ``nees`` (n,) (non-finite values are
        skipped).

    Returns
    -------
    verdict : Verdict
        Passed when at least 95% of the errors of each coordinate are within ±3σ and
        the mean NEES is below the upper end of its band.
    bands : dict
        ``nees_band`` and ``mean_nees_band``: (low, high) of the per-sample and of
        the mean NEES (dimensionless).
    """
    x, x_hat, sigma = rec.get("x"), rec.get("x_hat"), rec.get("sigma")
    err = x_hat - x
    err[:, 2] = wrap_angle(err[:, 2])
    inside = np.abs(err) <= 3.0 * sigma
    share = inside.mean(axis=0)
    nees = rec.get("nees")
    nees = nees[np.isfinite(nees)]
    M = effective_samples(nees)
    band = (float(stats.chi2.ppf(0.025, 3)), float(stats.chi2.ppf(0.975, 3)))
    mean_band = (
        float(stats.chi2.ppf(0.025, 3 * M) / M),
        float(stats.chi2.ppf(0.975, 3 * M) / M),
    )
    mean_nees = float(nees.mean()) if nees.size else math.nan
    in_band = float(np.mean((nees >= band[0]) & (nees <= band[1]))) if nees.size else 0
    ok = bool(np.all(share >= 0.95) and mean_nees <= mean_band[1])
    tone = (
        "conservative (covariance larger than the errors)"
        if mean_nees < mean_band[0]
        else "consistent"
        if mean_nees <= mean_band[1]
        else "overconfident"
    )
    verdict = Verdict(
        "pb.estimation",
        "EKF errors within ±3σ, NEES not overconfident",
        ok,
        "at least 95% of the errors of x, y and φ within ±3σ, and the mean NEES "
        "below the upper end of its 95% χ² band (3 dof)",
        {
            "within_3sigma_x": share[0],
            "within_3sigma_y": share[1],
            "within_3sigma_phi": share[2],
            "mean_nees": mean_nees,
            "mean_nees_band_low": mean_band[0],
            "mean_nees_band_high": mean_band[1],
            "nees_samples": int(nees.size),
            "nees_effective_samples": M,
            "share_nees_in_95_band": in_band,
            "max_abs_error_cm": 100 * float(np.abs(err[:, :2]).max()),
            "max_abs_error_deg": math.degrees(float(np.abs(err[:, 2]).max())),
        },
        f"The filter is {tone}.",
    )
    return verdict, {"nees_band": band, "mean_nees_band": mean_band}


def _chattering_section(
    rec: RunRecord, run_comparison: bool
) -> tuple[list[Verdict], dict[str, Any], dict[str, Any]]:
    dt = rec.period
    k0 = rec.closed_loop_start() if rec.scheme == "ib" else 0
    u = rec.get("u")[k0:]
    spec = law_of(rec.scenario)
    variant = resolve(spec.variant)
    own = {
        "variant": spec.name if variant is None else variant(rec.scenario),
        "rate_hz": 1.0 / dt,
        "noise_deg": math.degrees(rec.scenario.sensor.noise),
        **chattering(u, u.shape[0] * dt),
        "omega_hf_share": high_frequency_share(u[:, 1], dt),
        "v_hf_share": high_frequency_share(u[:, 0], dt),
    }
    section: dict[str, Any] = {"cutoff_hz": CUTOFF_HZ, "grid_hz": GRID_HZ, "run": own}
    compare = resolve(spec.compare)
    if not run_comparison or compare is None:
        return [], section, {}  # a law with no variants to compare
    verdicts, rows, traces = compare(rec.scenario)
    section["rows"] = rows
    return verdicts, section, traces


def estimation_section(
    rec: RunRecord,
) -> tuple[list[Verdict], dict[str, Any], dict[str, Any]]:
    """The package's filters' verdict (:func:`estimation_verdict`), as a hook.

    Parameters
    ----------
    rec : RunRecord
        A PB run.

    Returns
    -------
    verdicts, details, series
        ``[pb.estimation]``, its bands, no series.
    """
    verdict, details = estimation_verdict(rec)
    return [verdict], details, {}


def _component_verdicts(
    spec: Any, rec: RunRecord
) -> tuple[list[Verdict], dict[str, Any], dict[str, Any]]:
    """A component's own verdicts (its spec's hook), or none."""
    hook = resolve(spec.verdicts)
    return ([], {}, {}) if hook is None else hook(rec)


def analyze(
    rec: RunRecord,
    *,
    compare_variants: bool = True,
    counterexample: bool = True,
    monte_carlo: MonteCarloConfig | None = None,
    monte_carlo_progress: Callable[[int], None] | None = None,
    progress: Callable[[str], None] | None = None,
    basin: BasinConfig | None = None,
    basin_progress: Callable[[int], None] | None = None,
) -> Analysis:
    """Every verdict of the report for one run.

    Parameters
    ----------
    rec : RunRecord
        A finished run (IB or PB).
    compare_variants : bool
        Run the switching-function comparison (IB; 12 short simulations, ~1 s).
    counterexample : bool
        Run the counter-example of the scheme (E2 for IB, E11 for PB).
    monte_carlo : MonteCarloConfig, optional
        Also run the scenario over that many seeds (``run.monte_carlo``); skipped
        when the seed changes nothing (no noise, outliers or drops).
    monte_carlo_progress : callable, optional
        Called with the number of Monte Carlo runs finished, as they finish.
    progress : callable, optional
        Called with a line saying each long stage as it starts (and how to skip it).
    basin : BasinConfig, optional
        Also run the basin grid of the scheme (:mod:`tt1d_ctrl.campaigns.basin`;
        ``details["basin"]``, drawn as ``basin.png``).
    basin_progress : callable, optional
        Called with the number of basin-grid runs finished, as they finish.

    Returns
    -------
    Analysis
    """
    say = progress or (lambda _msg: None)
    N_true = rec.true_tensor()
    verdicts = [regulation_verdict(rec)]
    details: dict[str, Any] = {}
    series: dict[str, Any] = {"N_true": N_true}
    if monte_carlo is not None and is_random(rec.scenario):
        say(f"Monte Carlo over {monte_carlo.runs} seeds (--mc-runs 0 skips it)")
        results = noise_monte_carlo(
            rec.scenario,
            monte_carlo.runs,
            workers=monte_carlo.workers,
            progress=monte_carlo_progress,
        )
        verdicts.append(monte_carlo_verdict(results, rec.scenario, monte_carlo))
        keep = ("seed", "converged", "stopped", "error", "final_pose_m_m_deg")
        details["monte_carlo"] = [{k: r[k] for k in keep if k in r} for r in results]
        series["monte_carlo"] = results
    if basin is not None:
        laws = len(basin_laws(rec.scenario))
        say(
            f"basin of attraction: {basin.grid_points**3} starts x {laws} law(s), "
            "ideal sensor (--no-basin skips it)"
        )
        rows = basin_campaigns(rec.scenario, basin, basin_progress)
        details["basin"] = rows
        series["basin"] = rows
    v, d, s = _component_verdicts(law_of(rec.scenario), rec)
    pose_filter = filter_of(rec.scenario)
    if pose_filter is not None:
        est, est_d, est_s = _component_verdicts(pose_filter, rec)
        v += est
        details["estimation"] = est_d
        s |= est_s
    verdicts += v
    details["stability"] = d
    series |= s

    if rec.scheme == "pb":  # the filter's model; the IB scheme has no filter
        obs = observability_along(rec)
        Ts, ell = rec.period, rec.scenario.robot.ell_model
        rows = singular_cases(Ts, ell)
        verdicts += [
            trajectory_verdict(rec, obs),
            singular_cases_verdict(rows, Ts, ell),
        ]
        details["observability"] = {"singular_cases": rows}
        series["observability"] = obs

    if compare_variants and law_of(rec.scenario).compare is not None:
        say(
            "comparing the switching functions: 12 short runs of the scenario "
            "(--no-variants skips them; with rendered images they take about a minute)"
        )
    cv, cd, traces = _chattering_section(rec, compare_variants)
    verdicts += cv
    details["chattering"] = cd
    series["chattering"] = traces

    if counterexample:
        say("running the counter-example (ideal sensor)")
        ce, ce_d, ce_s = run_counterexample(rec)
        verdicts.append(ce)
        details["counterexample"] = ce_d
        series["counterexample"] = ce_s
    return Analysis(rec, verdicts, details, series)
