"""``tt1d sweep``: a Monte Carlo campaign over a scenario's ``[sweep]`` table."""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

from tt1d_ctrl import __version__
from tt1d_ctrl.cli.common import add_settings_argument, new_parser, parse_settings

HELP = """\
Run many closed loops of a scenario, varying what its [sweep] table says, in
parallel, and write into the output folder:
  campaign.json    success rate (also per camera mode when swept), percentiles of
                   the envelope, final errors, convergence time and chattering
                   over the runs that ran to their end (not stopped), every run's
                   figures, each failure with the 'tt1d simulate' command that
                   reruns it alone, and how it ran (meta: command, engine,
                   workers, wall time, runs per second)
  starts.png       final position error over the start positions (failures marked)
  noise.png        final position error against bearing noise (when swept)
  calibration.png  final errors against the calibration errors (when swept)
  basin.png        the basin of attraction (grid mode over x_m and y_m): each start
                   coloured by its outcome (converged, T121 crossed zero, stopped,
                   position or heading off), one panel per start heading
Run i has seed SEED + i. With the ideal sensor seeing every landmark (no outliers,
dropped points, centre error or rendering) each worker steps its runs in lockstep
(the batched engine, each run equal to its single run); --engine single runs them
one by one (the same results; for comparison).

[sweep] keys (a quantity left out keeps the scenario's value):
  mode = "random"               uniform draws ("grid": full factorial design)
  grid_points = 3               values per swept range in grid mode
  x_m, y_m, phi_deg = [lo, hi]  start pose (m, m, deg)
  noise_deg = [lo, hi]          bearing noise std (deg)
  outlier_fraction = [lo, hi]   wrong correspondences per frame
  ell_error_m = [lo, hi]        error of the camera offset the controller assumes (m)
  center_error_u_px = [lo, hi]  error of the known projection centre (px), and
  center_error_v_px = [lo, hi]    (with the ideal sensor: omnidirectional model)
  fy_over_fx = [lo, hi]         asymmetry of the camera's true model, fy = ratio * fx
                                (rendered runs only; fx from camera.focal_px or the
                                model's default): the centre-only bearings of the
                                omnidirectional camera suffer from it, the calibrated
                                ones do not (the pinhole's use fx and cx only)
  camera = ["ideal", "rendered"]  modes to choose from, with and without rendering
  bearings = ["centre", "calibrated"]  bearing methods to choose from
                                (camera.bearings)

examples:
  tt1d sweep sims/sweep_ib.toml --runs 200 --workers 2 --seed 1 --out runs/sweep
  tt1d sweep sims/sweep_pb_calibration.toml --runs 100 --out runs/calibration
  tt1d sweep sims/sweep_pb_asymmetry.toml --out runs/asymmetry   (the whole grid)
  tt1d sweep sims/basin_ib.toml --out runs/basin        (the whole grid)
"""


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``sweep`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    p.add_argument(
        "--runs",
        type=int,
        default=None,
        help="number of runs (random mode: 100; grid mode: the whole grid once; a "
        "grid's first N starts in its order, more than the grid repeating it with "
        "new seeds)",
    )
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
        help="run on a Dask distributed scheduler (the [dask] extra) "
        "instead of local worker processes",
    )
    p.add_argument(
        "--engine",
        choices=("batched", "single"),
        default="batched",
        help="batched: runs in lockstep where the scenario allows (default); "
        "single: one by one",
    )
    add_settings_argument(
        p,
        "--set ib.law=sliding_mode (the rerun commands carry it), or a key of the "
        "[sweep] table: --set sweep.x_m=[-1,1]",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/sweep"),
        help="output folder (default runs/sweep)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="overwrite the output folder (its earlier outputs removed first)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Plan, run and summarise the campaign; return the exit code."""
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    from tt1d_ctrl.campaigns.campaign import (
        grid_size,
        load_sweep,
        plan_runs,
        run_campaign,
    )
    from tt1d_ctrl.campaigns.summary import summarize_campaign
    from tt1d_ctrl.cli.common import prepare_out

    if args.scheduler is not None:
        from tt1d_ctrl.campaigns.campaign import require_dask

        require_dask()
    settings = parse_settings(args.set)
    sc, spec = load_sweep(args.scenario, settings)
    runs = args.runs
    if runs is None:
        runs = grid_size(spec) if spec.mode == "grid" else 100
    planned = plan_runs(sc, spec, runs, args.seed)
    from tt1d_ctrl.report.figures_campaign import FILES

    prepare_out(args.out, args.force, ("campaign.json", *FILES))
    bar = None
    started = time.perf_counter()
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(planned), unit="run", desc="campaign", file=sys.stderr)
    results = run_campaign(
        sc,
        planned,
        workers=args.workers,
        progress=None if bar is None else bar.update,
        scheduler=args.scheduler,
        engine=args.engine,
    )
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - started
    tol = sc.tolerances
    extra = "".join(  # reruns keep the scenario's (a run has no [sweep] table)
        f" --set {item}" for item in args.set if not item.strip().startswith("sweep.")
    )
    summary = summarize_campaign(
        results,
        str(args.scenario),
        (tol.position, math.degrees(tol.orientation)),
        extra=extra,
    )
    summary["meta"] = {
        "command": shlex.join(["tt1d", *getattr(args, "argv", ["sweep"])]),
        "version": __version__,
        "engine": args.engine,
        "workers": None if args.scheduler else args.workers,
        "scheduler": args.scheduler,
        "seed": args.seed,
        "settings": list(args.set),
        "wall_s": wall,
        "runs_per_s": len(planned) / wall if wall > 0 else None,
    }
    (args.out / "campaign.json").write_text(json.dumps(summary, indent=2) + "\n")
    from tt1d_ctrl.report.figures_campaign import write_campaign_figures

    write_campaign_figures(summary, sc.tolerances, args.out, grid=spec.mode == "grid")
    pe, ae = summary["envelope_position_m"], summary["envelope_orientation_deg"]
    causes = ", ".join(  # the failures by outcome, as campaign.json counts them
        f"{n} {cause}"
        for cause, n in summary.get("outcomes", {}).items()
        if cause != "converged" and n
    )
    print(
        f"{summary['runs']} runs: success {100 * summary['success_rate']:.1f} % "
        f"(within {100 * tol.position:g} cm / {math.degrees(tol.orientation):g} deg "
        f"over the last {tol.window:g} s), {len(summary['failures'])} failed"
        + (f" ({causes})" if causes else "")
        + (
            ""
            if pe is None
            else f"; worst error over the last second of the {summary['finished']} "
            f"that ran to the end p50 {100 * pe['p50']:.2f} cm {ae['p50']:.2f} deg, "
            f"p95 {100 * pe['p95']:.2f} cm {ae['p95']:.2f} deg"
        )
        + f"; {wall:.1f} s ({len(planned) / max(wall, 1e-9):.1f} runs/s, "
        f"{args.engine}); wrote {args.out}/"
    )
    return 0
