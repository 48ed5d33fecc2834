"""``tt1d simulate``: run a closed-loop scenario and write its results."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from tt1d_ctrl.cli.common import (
    add_settings_argument,
    new_parser,
    parse_settings,
    prepare_out,
    say_design_warnings,
    step_progress,
)

HELP = """\
Run a closed-loop scenario (a TOML file, see sims/, or a run folder's scenario.json)
and write into the output folder:
  summary.json     final errors, convergence verdict, commands' range, chattering,
                   the IB commutation and second-step times or the PB estimation error
  trajectory.csv   one row per control step: time, true pose, executed command,
                   the law's phase, its outputs and references (named for the law),
                   PB estimate, the eight normalised tensor elements; phase (IB):
                   0 bootstrap (no determined tensor yet), 1 law (7), 2 law (8), 3
                   second step (the sliding mode's, or the polar law's settling),
                   4 turning towards the target first (align_first), 5 polar law;
                   (PB) 1 when the step's tensor was determined (an update), else 0
  arrays.npz       every time-major array of the run (SI units, radians)
  scenario.json    the effective scenario after overrides (SI units, radians)
Angles are in degrees in summary.json and trajectory.csv (names ending _deg).
A run that cannot go on (the IB normalisation crossing T121 = 0, too few tracked
features) stops with a message, writes what it has, and exits with status 1.
With --camera rendered (or camera.mode = "rendered" in the file) the bearings come
from rendered images (matched, tracked and verified features; summary.json adds the
tracking figures); --save-frames writes frames/frame_NNNN.png into the output folder
and --video FILE (.webm, which browsers play; .mp4 or .avi) a video of the camera's
view with the tracks drawn and a legend of their colours.

examples:
  tt1d simulate sims/paper_ib.toml --out runs/ib
  tt1d simulate sims/paper_pb.toml --x0 -0.4 -1.5 10 --noise-deg 0.5 --seed 3 \\
      --out runs/pb_noisy --force
  tt1d simulate sims/paper_ib.toml --camera rendered --video runs/ib.webm \\
      --out runs/ib_rendered
"""


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``simulate`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument(
        "scenario",
        type=Path,
        metavar="SCENARIO.toml",
        help="a scenario file (see sims/), or a run folder's scenario.json to run "
        "that run again",
    )
    p.add_argument(
        "--x0",
        nargs=3,
        type=float,
        metavar=("X", "Y", "PHI_DEG"),
        help="true start pose of the camera (m, m, degrees), instead of robot.x0",
    )
    p.add_argument("--seed", type=int, help="seed of every random draw")
    p.add_argument(
        "--noise-deg",
        type=float,
        help="bearing noise std (degrees) of the ideal sensor",
    )
    p.add_argument(
        "--camera",
        choices=("ideal", "rendered"),
        help="bearings from the ideal sensor or from rendered images (camera.mode)",
    )
    p.add_argument(
        "--save-frames",
        action="store_true",
        help="write the rendered views with their tracks to OUT/frames/",
    )
    p.add_argument(
        "--video",
        type=Path,
        metavar="FILE",
        help="write them as a video (.webm plays in browsers; .mp4/.avi); the "
        "drawing and encoding take most of the time (about 60 s for the 14 s "
        "run of sims/ib_polar.toml, against 3 s without)",
    )
    p.add_argument(
        "--bag",
        type=Path,
        metavar="FILE.mcap",
        help="also write the run as a ROS 2 bag (MCAP): camera images (or bearings), "
        "/cmd_vel, /odom, the true pose, /tf, the estimated tensor and state "
        "(needs the [ros] extra)",
    )
    p.add_argument("--duration", type=float, help="simulated time (s)")
    add_settings_argument(
        p, "--set robot.ell_error_m=0.01 --set camera.center_error_px=[2,0]"
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output folder (created; an existing one needs --force)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help=(
            "overwrite the output folder (its earlier outputs removed first: "
            "the run's files, frames/ and the earlier run's report/; nothing "
            "else) and the --video and --bag files"
        ),
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.set_defaults(run=run)


def _overrides(args: argparse.Namespace) -> dict:
    changes: dict = {}
    if args.x0 is not None:
        x, y, phi_deg = args.x0
        if not all(math.isfinite(v) for v in args.x0):
            raise ValueError(f"--x0 must be finite, got {args.x0}")
        changes["robot__x0"] = (x, y, math.radians(phi_deg))
    if args.seed is not None:
        if args.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {args.seed}")
        changes["seed"] = args.seed
    if args.noise_deg is not None:
        if not (math.isfinite(args.noise_deg) and args.noise_deg >= 0):
            raise ValueError(f"--noise-deg must be >= 0, got {args.noise_deg}")
        changes["sensor__noise"] = math.radians(args.noise_deg)
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ValueError(f"--duration must be positive (s), got {args.duration}")
        changes["duration"] = args.duration
    if args.camera is not None:
        changes["camera__mode"] = args.camera
    return changes


#: What simulate writes in --out, and what --force replaces there: its files, the
#: frames folder, and ``report`` (``tt1d report RUN_DIR``'s default output, which
#: would describe the run replaced).
OWN = (
    "summary.json", "trajectory.csv", "arrays.npz", "scenario.json", "frames", "report"
)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Simulate, write the outputs, print a summary; return the exit code."""
    from tt1d_ctrl.sim.scenario_io import load_scenario, load_scenario_json

    if args.scenario.suffix == ".json":  # a run folder's scenario.json: that run
        if args.set:
            raise ValueError(
                "--set reads a TOML scenario's keys (in their units); a run's "
                "scenario.json is in SI: use the options (--x0, --seed, ...) or a "
                "TOML file"
            )
        sc = load_scenario_json(args.scenario)
    else:
        sc = load_scenario(args.scenario, parse_settings(args.set))
    changes = _overrides(args)
    if changes:
        sc = sc.with_overrides(**changes)
    if (args.save_frames or args.video) and sc.camera.mode != "rendered":
        raise ValueError(
            "--save-frames and --video need rendered images: pass --camera rendered"
        )
    if args.video is not None:  # before the output folder is made
        from tt1d_ctrl.sim.rendered_sensor import check_video

        check_video(args.video)
        if args.video.exists() and not args.force:
            raise ValueError(f"--video {args.video} exists; pass --force to overwrite")
    if args.bag is not None:  # refused before anything runs
        from tt1d_ctrl.bags.messages import typestore

        if args.bag.suffix != ".mcap":
            raise ValueError(f"--bag {args.bag}: expected a .mcap file")
        if args.bag.exists() and not args.force:
            raise ValueError(f"--bag {args.bag} exists; pass --force to overwrite")
        typestore()
    prepare_out(args.out, args.force, OWN)
    say_design_warnings(sc, "tt1d simulate")
    writer = None
    if args.save_frames or args.video:
        from tt1d_ctrl.sim.rendered_sensor import FrameWriter

        period = sc.period
        folder = args.out / "frames" if args.save_frames else None
        writer = FrameWriter(folder, args.video, fps=1.0 / period)

    from tt1d_ctrl.sim.outputs import write_run
    from tt1d_ctrl.sim.simulation import simulate

    progress, close = step_progress(f"{sc.scheme} closed loop", args.quiet)
    seen: list = []
    refs: dict = {}
    try:
        res = simulate(
            sc,
            progress=progress,
            frames=writer,
            observations=None if args.bag is None else lambda k, obs: seen.append(obs),
            references=None if args.bag is None else refs.update,
            warn=False,  # said above, before the run
        )
    finally:
        close()
        if writer is not None:
            writer.close()
    write_run(res, args.out)
    if args.bag is not None:
        from tt1d_ctrl.bags.writer import write_run_bag
        from tt1d_ctrl.vision.camera_params import known_camera

        # the camera the robot knows (its bearings' calibration), as a robot's bag
        camera = known_camera(sc.camera) if sc.camera.mode == "rendered" else None
        write_run_bag(
            res, args.bag, seen, camera=camera, references=refs, force=args.force
        )
    if res.stopped is not None:
        print(f"tt1d simulate: {res.stopped}; wrote {args.out}/", file=sys.stderr)
        return 1
    if not args.quiet:
        from tt1d_ctrl.sim.metrics import judged

        s = res.summary
        verdict = "converged" if s["converged"] else "did NOT converge"
        if not judged(s["duration_s"], s["envelope_window_s"]):
            verdict = "is not judged (shorter than its envelope window)"
        print(
            f"{sc.scheme.upper()} {verdict}: worst error over the last "
            f"{s['envelope_window_s']:g} s {100 * s['envelope_position_m']:.2f} cm, "
            f"{s['envelope_orientation_deg']:.2f} deg (final "
            f"{100 * s['position_error_m']:.2f} cm, "
            f"{s['orientation_error_deg']:.2f} deg) after {s['duration_s']:.1f} s "
            f"({s['steps']} steps at {s['control_rate_hz']:g} Hz); wrote {args.out}/"
        )
    return 0
