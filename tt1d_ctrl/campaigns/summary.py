"""What a campaign's runs add up to: percentiles, rerun commands, the summary.

:func:`summarize_campaign` is the content of ``campaign.json`` besides the runs:
counts of converged, failed and stopped runs, percentiles of the final errors, and a
command that reruns each failure on its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tt1d_ctrl.campaigns.campaign import _SETTINGS

__all__ = ["CAUSES", "outcome", "percentiles", "rerun_command", "summarize_campaign"]

#: The outcome of a run, in the order the basin figure lists them.
CAUSES = (
    "converged",
    "T121 crossed zero",
    "stopped",
    "position off",
    "heading off",
)


def percentiles(values: list[float]) -> dict[str, float] | None:
    """``{"p50", "p90", "p95", "max"}`` of ``values``; None when there are none.

    Parameters
    ----------
    values : list of float
        The figures (any unit).

    Returns
    -------
    dict or None
        The 50th, 90th and 95th percentiles and the maximum, in the unit of
        ``values``.
    """
    if not values:
        return None
    q = np.percentile(values, [50, 90, 95, 100])
    return {
        "p50": float(q[0]),
        "p90": float(q[1]),
        "p95": float(q[2]),
        "max": float(q[3]),
    }


def _num(value: float) -> str:
    """The shortest text that reads back as the same float (``0.2``, not 17 digits)."""
    return repr(float(value))


def rerun_command(run: dict, scenario_path: str, extra: str = "") -> str:
    """The ``tt1d simulate`` command that repeats one run of a campaign alone.

    Parameters
    ----------
    run : dict
        A result of :func:`run_campaign` (its seed, start, noise and swept values).
    scenario_path : str
        The scenario file, as written in the command.
    extra : str, optional
        Options appended before ``--out`` (the basin grid's ``--duration``, ``--set
        ib.law=...``).

    Returns
    -------
    str
        The command line (``--set`` for the swept calibration errors, focal lengths
        and bearing method), writing into
        its own folder ``runs/<scenario>_seed<seed>`` (``--force`` to repeat it).
    """
    x, y, phi = (_num(v) for v in run["x0_m_m_deg"])
    stem = Path(scenario_path).stem
    cmd = (
        f"tt1d simulate {scenario_path} --seed {run['seed']} "
        f"--x0 {x} {y} {phi} --noise-deg {_num(run['noise_deg'])}"
    )
    for key, target in _SETTINGS.items():
        if key in run:
            cmd += f" --set {target}={_num(run[key])}"
    if "center_error" in run:
        du, dv = (_num(v) for v in run["center_error"])
        cmd += f" --set camera.center_error_px=[{du},{dv}]"
    if "focal" in run:
        fx, fy = (_num(v) for v in run["focal"])
        cmd += f" --set camera.focal_px=[{fx},{fy}]"
    if "bearings" in run:
        cmd += f" --set camera.bearings={run['bearings']}"
    if "camera" in run:
        cmd += f" --camera {run['camera']}"
    return cmd + extra + f" --out runs/{stem}_seed{run['seed']}"


def outcome(run: dict, position: float, orientation_deg: float) -> str:
    """Why a run converged or not: one of :data:`CAUSES`.

    Parameters
    ----------
    run : dict
        A result of :func:`~tt1d_ctrl.campaigns.campaign.run_campaign`.
    position : float
        The position tolerance (m).
    orientation_deg : float
        The orientation tolerance (deg).

    Returns
    -------
    str
        "converged"; "T121 crossed zero" (the sliding-mode law's stop, theory §2);
        "stopped" (any other stop or error); "position off" (the envelope's position
        beyond the tolerance); else "heading off".
    """
    if run["converged"]:
        return CAUSES[0]
    why = run.get("stopped") or run.get("error") or ""
    if "T121" in why:
        return CAUSES[1]
    if why:
        return CAUSES[2]
    if run["envelope_position_m"] > position:
        return CAUSES[3]
    return CAUSES[4]


def _success_by(results: list[dict], key: str) -> dict[str, dict]:
    """Runs and success rate per value of a swept choice (``camera``, ``bearings``)."""
    out = {}
    for value in sorted({r[key] for r in results if key in r}):
        group = [r["converged"] for r in results if r.get(key) == value]
        out[value] = {"runs": len(group), "success_rate": sum(group) / len(group)}
    return out


def summarize_campaign(
    results: list[dict],
    scenario_path: str,
    tolerances: tuple[float, float] | None = None,
    extra: str = "",
) -> dict:
    """The statistics of ``campaign.json``, with each failure's rerun command.

    Parameters
    ----------
    results : list of dict
        The results of :func:`run_campaign`.
    scenario_path : str
        The scenario file, as written in the rerun commands.
    tolerances : (float, float), optional
        Position (m) and orientation (deg) tolerances: each result then gets its
        ``outcome`` (:func:`outcome`) and the summary counts them (``outcomes``).
    extra : str, optional
        Appended to every rerun command (:func:`rerun_command`).

    Returns
    -------
    dict
        ``runs``, ``success_rate`` (fraction), ``success_by_camera`` (runs and
        success rate per camera mode, when swept), ``success_by_bearings`` (the same
        per bearing method, only when swept), counts of ``errors`` and ``stopped``
        runs, the ``finished`` runs (neither an error nor stopped: they ran to their
        end) and over them the percentiles (p50, p90, p95, max) of the envelope
        (worst over the last window) and of the final position error (m) and
        orientation error (deg), the convergence time (s) and chattering figures, the
        ``failures``, and all ``results``, each with its ``rerun`` command.
    """
    results = [{**r, "rerun": rerun_command(r, scenario_path, extra)} for r in results]
    outcomes: dict[str, int] = {}
    if tolerances is not None:
        results = [{**r, "outcome": outcome(r, *tolerances)} for r in results]
        outcomes = {c: sum(r["outcome"] == c for r in results) for c in CAUSES}
    # the precision figures are of the runs that ran to their end: a stopped run's
    # "last second" is before its stop, not of a regulation
    ok = [r for r in results if "error" not in r and not r.get("stopped")]
    failures = [r for r in results if not r["converged"]]
    times = [r["convergence_time_s"] for r in ok if r["convergence_time_s"] is not None]
    by_camera = _success_by(results, "camera")
    by_bearings = _success_by(results, "bearings")
    return {
        "runs": len(results),
        "success_rate": sum(r["converged"] for r in results) / max(1, len(results)),
        "success_by_camera": by_camera,
        **({"success_by_bearings": by_bearings} if by_bearings else {}),
        "errors": sum("error" in r for r in results),
        "stopped": sum(bool(r.get("stopped")) for r in results),
        "finished": len(ok),
        "envelope_position_m": percentiles([r["envelope_position_m"] for r in ok]),
        "envelope_orientation_deg": percentiles(
            [r["envelope_orientation_deg"] for r in ok]
        ),
        "position_error_m": percentiles([r["position_error_m"] for r in ok]),
        "orientation_error_deg": percentiles([r["orientation_error_deg"] for r in ok]),
        "convergence_time_s": percentiles(times),
        "omega_sign_changes_per_s": percentiles(
            [r["omega_sign_changes_per_s"] for r in ok]
        ),
        "omega_total_variation_radps": percentiles(
            [r["omega_total_variation_radps"] for r in ok]
        ),
        "outcomes": outcomes,
        "failures": failures,
        "results": results,
    }
