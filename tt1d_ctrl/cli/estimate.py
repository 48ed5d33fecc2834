"""``tt1d estimate``: the 1D trifocal tensor from a CSV file of bearing triplets."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

from tt1d_ctrl.cli.common import new_parser

HELP = """\
Read bearing triplets from a CSV file with a header row naming the columns
theta1,theta2,theta3 (cameras 1, 2, 3 = auxiliary, current, target view; radians,
zero straight ahead, positive to the right; --deg for degrees). Other columns are
ignored. Prints the estimated tensor as JSON: T (unit norm, order T111..T222),
normalized (T / T121), inliers, residuals (rad), singular values, degeneracy, and
with --covariance the first-order 8 x 8 covariance of normalized (from the fit's own
residuals; null, with a warning saying why, when there is none: a tensor not
determined, no redundancy (5 triplets, 7 uncalibrated), or T121 = 0).

The calibrated 5-point method (default) needs at least 5 triplets, --uncalibrated
(7-point) at least 7. Use --ransac when some correspondences may be wrong.

example:
  tt1d estimate triplets.csv --ransac --threshold-deg 1.5 --seed 1 --out est.json
"""

COLUMNS = ("theta1", "theta2", "theta3")


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``estimate`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument("file", type=Path, metavar="FILE.csv", help="bearing triplets")
    p.add_argument("--deg", action="store_true", help="bearings are in degrees")
    p.add_argument(
        "--uncalibrated",
        action="store_true",
        help="7-point method without the calibration constraints",
    )
    p.add_argument("--ransac", action="store_true", help="robust to outliers")
    p.add_argument(
        "--threshold-deg",
        type=float,
        default=None,
        help="RANSAC inlier threshold on the bearing error, degrees "
        "(default 1.43, i.e. 0.025 rad)",
    )
    p.add_argument("--seed", type=int, default=None, help="RANSAC seed (default 0)")
    p.add_argument(
        "--covariance",
        action="store_true",
        help="add the first-order covariance of 'normalized' (8 x 8)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="also write the JSON to this file"
    )
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(run=run)


def read_triplets(path: Path, *, deg: bool) -> tuple[list[float], ...]:
    """Columns theta1, theta2, theta3 of ``path`` in radians; ``ValueError`` if bad."""
    if not path.is_file():
        raise ValueError(f"{path}: no such file (expected a CSV of bearing triplets)")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise ValueError(
                f"{path}: missing column(s) {', '.join(missing)}; expected a header "
                f"with {','.join(COLUMNS)} (found {','.join(header) or 'no header'})"
            )
        reader.fieldnames = header
        cols: tuple[list[float], ...] = ([], [], [])
        for line, row in enumerate(reader, start=2):
            if None in row:  # more fields than the header names
                raise ValueError(
                    f"{path}:{line}: {len(header) + len(row[None])} values for the "
                    f"{len(header)} columns of the header ({','.join(header)})"
                )
            for col, c in zip(cols, COLUMNS, strict=True):
                text = (row.get(c) or "").strip()
                try:
                    value = float(text)
                except ValueError:
                    raise ValueError(
                        f"{path}:{line}: {c} = {text!r} is not a number"
                    ) from None
                if not math.isfinite(value):
                    raise ValueError(f"{path}:{line}: {c} = {text} is not finite")
                if not deg and abs(value) > math.pi + 1e-9:
                    raise ValueError(
                        f"{path}:{line}: {c} = {text} is outside [-pi, pi] rad; for "
                        "bearings in degrees pass --deg"
                    )
                if deg and abs(value) > 360.0:
                    raise ValueError(
                        f"{path}:{line}: {c} = {text} deg is outside [-360, 360]"
                    )
                col.append(math.radians(value) if deg else value)
    return cols


#: Median bearing residual (rad) beyond any plausible measurement noise: 3 deg, ten
#: times the noise the scenarios study, and far beyond a calibrated camera's.
IMPLAUSIBLE_RESIDUAL = math.radians(3.0)


#: What each degenerate family means (theory §8), for the warning.
_DEGENERACY = {
    "camera2_at_camera1": "camera 2 at camera 1",
    "camera2_at_target": "camera 2 at the target position",
    "camera1_at_target": "camera 1 at the target position",
    "unknown": "the triplets do not fix it: e.g. the cameras at one place, or the "
    "points on a line",
}


def _warn_implausible(est) -> None:
    """One line on stderr when the fit's residuals are beyond any plausible noise."""
    import numpy as np

    if est.residuals is None or est.residuals.size == 0:
        return
    inl = est.residuals[est.inliers] if est.inliers.any() else est.residuals
    median = float(np.median(inl))
    if median > IMPLAUSIBLE_RESIDUAL:
        deg = math.degrees(median)
        print(
            f"tt1d estimate: warning: median bearing residual {deg:.2g} deg, beyond "
            "any plausible noise: are the columns bearings of the same "
            "points in the views 1, 2, 3, positive to the right (theory §1)?",
            file=sys.stderr,
        )


def run(args: argparse.Namespace) -> int:
    """Estimate and print the tensor; return the exit code."""
    if args.out is not None:  # refused before anything is printed
        if args.out.is_dir():
            raise ValueError(f"--out {args.out} is a folder; expected a file (.json)")
        if not args.out.parent.is_dir():
            raise ValueError(f"--out {args.out}: no folder {args.out.parent}")
        if args.out.exists() and not args.force:
            raise ValueError(f"{args.out} exists; pass --force to overwrite it")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    t = args.threshold_deg
    for given, name in ((t, "--threshold-deg is RANSAC's inlier bound"),
                        (args.seed, "--seed is RANSAC's seed")):  # fmt: skip
        if given is not None and not args.ransac:
            raise ValueError(f"{name}: pass --ransac too")
    if t is not None and not (0 < t < 180):
        raise ValueError(f"--threshold-deg must lie in (0, 180) degrees, got {t}")
    theta = read_triplets(args.file, deg=args.deg)
    need = 7 if args.uncalibrated else 5
    if len(theta[0]) < need:
        method = (
            "7-point (--uncalibrated)" if args.uncalibrated else "calibrated 5-point"
        )
        raise ValueError(
            f"{args.file}: {len(theta[0])} triplets; the {method} method "
            f"needs at least {need}"
        )
    from tt1d_ctrl.errors import DegenerateGeometryError
    from tt1d_ctrl.geometry.estimation import (
        RANSAC_THRESHOLD,
        estimate_tensor,
        normalized_covariance,
    )

    threshold = RANSAC_THRESHOLD
    if args.threshold_deg is not None:
        threshold = math.radians(args.threshold_deg)
    est = estimate_tensor(
        *theta,
        calibrated=not args.uncalibrated,
        ransac=args.ransac,
        rng=0 if args.seed is None else args.seed,
        threshold=threshold,
    )
    result = est.to_dict()
    no_covariance = None
    if args.covariance:  # null, with why, where there is none
        try:
            result["covariance"] = normalized_covariance(est, *theta).tolist()
        except DegenerateGeometryError as exc:
            no_covariance = str(exc)
    text = json.dumps(result, indent=2)
    print(text)
    _warn_implausible(est)
    if est.null_space_dim > 1:
        why = _DEGENERACY.get(str(est.degeneracy), "the triplets do not fix it")
        print(
            f"tt1d estimate: warning: the tensor is not determined: its solution "
            f"space has dimension {est.null_space_dim} ({why}); 'normalized' is one "
            "member of it",
            file=sys.stderr,
        )
    if no_covariance is not None:
        print(
            f"tt1d estimate: warning: {no_covariance} (covariance null)",
            file=sys.stderr,
        )
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0
