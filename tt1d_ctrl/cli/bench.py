"""``tt1d bench``: time the per-step control path and whole closed loops."""

from __future__ import annotations

import argparse
import json

from tt1d_ctrl.cli.common import new_parser

HELP = """\
Measure, with repetitions and medians, on one thread: tensor estimation from 20
bearing triplets (calibrated, and RANSAC with 30 % outliers), one image-based
control step, one position-based step (EKF predict + update and law (13)), 400-step
ideal-sensor closed loops of both schemes including estimation (and the PB loop
written in plain NumPy beside it: the speed-up holds from machine to machine),
campaigns on 2 worker processes (1000 IB runs with the batched engine and one by
one; a 10^4-start basin map, timed on 500 starts), one rendered and one tracked 800x600
omnidirectional frame (tracking: the mean over whole re-detection cycles, and the
median frame and the re-detection frame apart). Prints the machine (CPU, cores,
BLAS) and a table with each target and whether it is met, or JSON with --json;
the floors (the SVDs alone of a campaign's steps, LAPACK's cost that an engine
whose runs equal their single runs cannot avoid) and the PB loop's best speed-up
(its SVD and fused step alone) say whether a target is within reach at all.
--quick uses few repetitions (noisier).
"""

#: Targets on a 2-core machine, for the table's last columns: the PB loop and a
#: rendered and tracked frame (issue 6); the PB loop at least 4x the plain NumPy
#: loop, 1000 IB runs in about a second and a 10^4-start basin map in 15 s (the
#: batched-engine issue).
TARGETS = {
    "pb_loop_400_ms": ("<", 15.0),
    "pb_loop_speedup": (">=", 4.0),
    "campaign_1000_s": ("<", 1.0),
    "basin_10000_s": ("<", 15.0),
    "render_track_frame_ms": ("<", 1.5),
}

#: Figures that bound a target's figure (what it can be at best on this machine):
#: their verdict says whether the target is within reach.
BOUNDS = {
    "pb_loop_speedup_bound": "pb_loop_speedup",
    "campaign_svd_floor_s": "campaign_1000_s",
    "basin_svd_floor_s": "basin_10000_s",
}


#: What each figure is, for the table's last column.
MEANINGS = {
    "tensor_estimate_us": "tensor from 20 bearing triplets",
    "ransac_estimate_us": "the same with RANSAC, 30 % outliers",
    "ib_step_us": "one IB step, sliding-mode law",
    "ib_polar_step_us": "one IB step, polar law (default)",
    "pb_step_us": "one PB step, fused EKF and law (13)",
    "pb_step_filterpy_us": "the same with filterpy's EKF",
    "ib_loop_400_ms": "400-step IB loop, sliding mode",
    "ib_polar_loop_400_ms": "400-step IB loop, polar law",
    "pb_loop_400_ms": "400-step PB loop (fused)",
    "pb_numpy_loop_400_ms": "the same loop in plain NumPy",
    "pb_loop_speedup": "NumPy loop / package loop",
    "pb_loop_speedup_bound": "its best: NumPy loop / (SVD + fused step) x 400",
    "campaign_1000_s": "1000 IB runs, 2 workers, batched",
    "runs_per_s": "their rate",
    "campaign_svd_floor_s": "its floor: their steps' SVDs alone, 2 workers",
    "campaign_single_1000_s": "the same runs one by one",
    "campaign_speedup": "one by one / batched",
    "basin_10000_s": "10^4-start basin map, batched",
    "basin_svd_floor_s": "its floor: its steps' SVDs alone, 2 workers",
    "render_frame_ms": "one rendered 800x600 frame",
    "track_frame_ms": "one tracked frame (mean)",
    "track_frame_median_ms": "a frame without re-detection",
    "redetect_frame_ms": "a frame with re-detection",
    "render_track_frame_ms": "rendered and tracked (mean)",
}


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``bench`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--quick", action="store_true", help="few repetitions")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic data")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print it; return the exit code."""
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    import cv2

    cv2.setNumThreads(1)
    from tt1d_ctrl.campaigns.bench import machine, run_benchmark

    figures = run_benchmark(quick=args.quick, seed=args.seed)
    host = machine()
    if args.json:
        print(json.dumps({**figures, "machine": host}, indent=2))
        return 0
    print(
        f"on {host['cpu']}, {host['cores']} cores, Python {host['python']}, "
        f"NumPy {host['numpy']} ({host['blas']})"
    )
    print(f"{'figure':<24}{'value':>10}  {'target':<10}{'verdict':<13}what")
    if args.quick:
        print(
            "(--quick: few repetitions; campaign_1000_s: 1000 runs at 200's rate, "
            "basin_10000_s: 10^4 starts at 100's)"
        )
    for key, value in figures.items():
        shown = "n/a" if value is None else f"{value:.1f}"
        bounded = BOUNDS.get(key)
        target = TARGETS.get(key if bounded is None else bounded)
        aim, verdict = "", ""
        if target is not None:
            op, bound = target
            met = value is not None and (value < bound if op == "<" else value >= bound)
            aim = f"{op} {bound:g}"
            if bounded is None:
                verdict = "met" if met else "NOT met"
            else:  # the best the figure can be: is its target within reach?
                verdict = "in reach" if met else "OUT of reach"
        meaning = MEANINGS.get(key, "")
        print(f"{key:<24}{shown:>10}  {aim:<10}{verdict:<13}{meaning}".rstrip())
    return 0
