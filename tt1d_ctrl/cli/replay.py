"""``tt1d replay``: the runtime controller over a recorded ROS bag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tt1d_ctrl.cli.common import new_parser

HELP = """\
Run the runtime controller over the camera images of a recorded bag (ROS 2 folder,
.mcap or .db3; ROS 1 .bag; raw or compressed images), or over the ideal sensor's
/tt1d/bearings of a tt1d simulate bag, with the odometry the robot reported, and
write into the output folder:
  commands.csv   t_s, v_mps, omega_radps, status: what it would have sent
  tensor.csv     the estimated normalised tensor at each image, and if determined
  estimate.csv   PB: the filter's pose
  replay.mcap    a bag of those outputs (/cmd_vel, /tt1d/tensor, /tt1d/estimate)
  report.md      when the bag holds a true pose or commands: the errors
The scheme, law and tracker settings come from --scenario, else from the bag's
/tt1d/scenario (tt1d simulate --bag writes it), else the defaults (the polar law);
the camera from --camera (a cv2.omnidir calibration), else the bag's own scenario,
else its CameraInfo (distortion_model "omnidir_mei", d = [xi, k1, k2, p1, p2]), else
--scenario's; the target view from --target IMAGE, else the bag's
/tt1d/reference/target.

examples:
  tt1d simulate sims/paper_ib_rendered.toml --out runs/ib --bag runs/ib.mcap
  tt1d replay runs/ib.mcap --out runs/ib_replay
  tt1d replay robot_run/ --camera omnidir.yml --target target.png \\
      --image-topic /camera/image_raw/compressed --odom-topic /odom --out runs/real
"""


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``replay`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument("bag", type=Path, metavar="BAG", help="the recorded bag")
    p.add_argument("--scenario", type=Path, metavar="FILE.toml",
                   help="scheme, law, tracker and filter settings")  # fmt: skip
    p.add_argument("--camera", type=Path, metavar="CALIB",
                   help="a cv2.omnidir calibration (.yml, .xml, .npz)")  # fmt: skip
    p.add_argument("--target", type=Path, metavar="IMAGE",
                   help="the target view, when the bag has none")  # fmt: skip
    p.add_argument("--image-topic", default="/camera/image_raw",
                   help="camera images (default /camera/image_raw)")  # fmt: skip
    p.add_argument("--odom-topic", default="/odom",
                   help="odometry, nav_msgs/Odometry (default /odom)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True,
                   help="output folder (new, or empty; see --force)")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty folder: the replay's own files "
                   "there are replaced, every other file kept")  # fmt: skip
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Replay the bag and write the outputs; return the exit code."""
    from tt1d_ctrl.bags.messages import typestore

    typestore()  # one line without the [ros] extra
    from tt1d_ctrl.bags.replay import REPLAY_FILES, replay_bag, write_replay
    from tt1d_ctrl.outdir import check_out
    from tt1d_ctrl.runtime.controller import is_ok

    check_out(args.out, args.force)
    bag = args.bag
    inputs = [bag, *(bag.iterdir() if bag.is_dir() else ())]
    for name in REPLAY_FILES:
        mine = args.out / name
        if mine.exists() and any(mine.samefile(f) for f in inputs if f.exists()):
            raise ValueError(f"--out {args.out} would replace the bag's {name}")

    result = replay_bag(
        args.bag,
        scenario=args.scenario,
        camera=args.camera,
        target=args.target,
        image_topic=args.image_topic,
        odom_topic=args.odom_topic,
    )
    for warning in result.warnings:
        print(f"tt1d replay: warning: {warning}", file=sys.stderr)
    files = write_replay(result, args.out)  # its own files only, once all is written
    stops = sum(not is_ok(s) for s in result.status)
    print(
        f"replayed {len(result.t)} frames ({stops} not ok); wrote "
        f"{', '.join(files)} to {args.out}/"
    )
    return 0
