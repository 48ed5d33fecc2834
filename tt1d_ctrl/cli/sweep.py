"""``tt1d sweep``: a Monte Carlo campaign over a scenario's ``[sweep]`` table."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from tt1d_ctrl.cli.common import new_parser

HELP = """\
Run many closed loops of a scenario, varying what its [sweep] table says, in
parallel, and write into the output folder:
  campaign.json    success rate (also per camera mode when swept), percentiles of
                   final errors, convergence time and chattering, every run's
                   figures, and each failure with the 'tt1d simulate' command that
                   reruns it alone
  starts.png       final position error over the start positions (failures marked)
  noise.png        final position error against bearing noise
  calibration.png  final errors against the calibration errors (when swept)
Run i has seed SEED + i.

[sweep] keys (a quantity left out keeps the scenario's value):
  mode = "random"               uniform draws ("grid": full factorial design)
  grid_points = 3               values per swept range in grid mode
  x_m, y_m, phi_deg = [lo, hi]  start pose (m, m, deg)
  noise_deg = [lo, hi]          bearing noise std (deg)
  outlier_fraction = [lo, hi]   wrong correspondences per frame
  ell_error_m = [lo, hi]        error of the camera offset the controller assumes (m)
  center_error_u_px = [lo, hi]  error of the known projection centre (px), and
  center_error_v_px = [lo, hi]    (with the ideal sensor: omnidirectional model)
  camera = ["ideal", "rendered"]  modes to choose from, with and without rendering

examples:
  tt1d sweep sims/sweep_ib.toml --runs 200 --workers 2 --seed 1 --out runs/sweep
  tt1d sweep sims/sweep_pb_calibration.toml --runs 100 --out runs/calibration
"""


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``sweep`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    p.add_argument("--runs", type=int, default=100, help="number of runs (100)")
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="worker processes (default: up to 2)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of run 0 (default 0)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask distributed scheduler (needs dask[distributed]) "
        "instead of local worker processes",
    )
    p.add_argument("--out", type=Path, default=Path("runs/sweep"), help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite the output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _plots(summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = [r for r in summary["results"] if "error" not in r]
    if not ok:
        return
    x0 = np.array([r["x0_m_m_deg"] for r in ok])
    err = np.array([100 * r["position_error_m"] for r in ok])
    conv = np.array([r["converged"] for r in ok])
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
    heading = np.radians(x0[:, 2])
    ax.quiver(
        x0[:, 0],
        x0[:, 1],
        -np.sin(heading),
        np.cos(heading),
        color="0.6",
        scale=25,
        width=0.004,
        label="start heading",
    )
    norm = LogNorm(vmin=max(0.01, err.min()), vmax=max(err.max(), 0.02))
    sc = ax.scatter(x0[:, 0], x0[:, 1], c=err, cmap="viridis", s=30, norm=norm)
    ax.scatter(x0[~conv, 0], x0[~conv, 1], marker="x", c="red", s=60, label="failed")
    ax.plot(0, 0, marker="*", c="k", ms=12, ls="none", label="target")
    fig.colorbar(sc, label="final position error (cm, log scale)")
    ax.set(xlabel="start x (m)", ylabel="start y (m)", title="Success over the starts")
    ax.set_aspect("equal")
    ax.legend()
    fig.savefig(out / "starts.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    noise = np.array([r["noise_deg"] for r in ok])
    ax.scatter(noise, err, s=15, c=np.where(conv, "tab:blue", "tab:red"))
    ax.set(
        xlabel="bearing noise std (deg)",
        ylabel="final position error (cm)",
        title="Error against bearing noise (red: not converged)",
    )
    ax.grid(alpha=0.3)
    fig.savefig(out / "noise.png", dpi=120)
    plt.close(fig)
    _calibration_plot(ok, out)


def _calibration_plot(ok: list[dict], out: Path) -> None:
    """Final errors against the swept calibration errors, if any were swept."""
    import matplotlib.pyplot as plt
    import numpy as np

    panels = []
    if "ell_error_m" in ok[0]:
        panels.append(("error of ell (cm)", [100 * r["ell_error_m"] for r in ok]))
    if "center_error_u_px" in ok[0] or "center_error_v_px" in ok[0]:
        size = [float(np.hypot(*r.get("center_error", (0.0, 0.0)))) for r in ok]
        panels.append(("|error of the projection centre| (px)", size))
    if not panels:
        return
    conv = np.array([r["converged"] for r in ok])
    colour = np.where(conv, "tab:blue", "tab:red")
    fig, axes = plt.subplots(
        2, len(panels), figsize=(4.5 * len(panels), 6), layout="constrained",
        squeeze=False, sharex="col",
    )  # fmt: skip
    for j, (label, x) in enumerate(panels):
        pos = axes[0, j]
        pos.scatter(x, [100 * r["position_error_m"] for r in ok], s=15, c=colour)
        deg = axes[1, j]
        deg.scatter(x, [r["orientation_error_deg"] for r in ok], s=15, c=colour)
        pos.set(ylabel="final position error (cm)")
        deg.set(xlabel=label, ylabel="final heading error (deg)")
        for ax in (pos, deg):
            ax.grid(alpha=0.3)
    fig.suptitle("Final errors against calibration errors (red: not converged)")
    fig.savefig(out / "calibration.png", dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Plan, run and summarise the campaign; return the exit code."""
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    from tt1d_ctrl.campaigns.campaign import (
        load_sweep,
        plan_runs,
        run_campaign,
    )
    from tt1d_ctrl.campaigns.summary import summarize_campaign
    from tt1d_ctrl.cli.simulate import prepare_out

    if args.scheduler is not None:
        from tt1d_ctrl.campaigns.campaign import require_dask

        require_dask()
    sc, spec = load_sweep(args.scenario)
    planned = plan_runs(sc, spec, args.runs, args.seed)
    prepare_out(args.out, args.force)
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(planned), unit="run", desc="campaign", file=sys.stderr)
    results = run_campaign(
        sc,
        planned,
        workers=args.workers,
        progress=None if bar is None else bar.update,
        scheduler=args.scheduler,
    )
    if bar is not None:
        bar.close()
    summary = summarize_campaign(results, str(args.scenario))
    (args.out / "campaign.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plots(summary, args.out)
    pe, ae = summary["envelope_position_m"], summary["envelope_orientation_deg"]
    print(
        f"{summary['runs']} runs: success {100 * summary['success_rate']:.1f} %, "
        f"{len(summary['failures'])} failed"
        + (
            ""
            if pe is None
            else f"; worst error over the last second p50 {100 * pe['p50']:.2f} cm "
            f"{ae['p50']:.2f} deg, p95 {100 * pe['p95']:.2f} cm {ae['p95']:.2f} deg"
        )
        + f"; wrote {args.out}/"
    )
    return 0
