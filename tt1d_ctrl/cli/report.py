"""``tt1d report``: the report of a finished run, or of a scenario run first."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from tt1d_ctrl.cli.common import new_parser, prepare_out, step_progress

#: Default share of the Monte Carlo (as tt1d_ctrl.campaigns.monte_carlo.DEFAULT_SHARE;
#: not imported from there, to keep 'tt1d --help' free of the package's heavy imports).
DEFAULT_SHARE = 0.95

HELP = """\
Build the report of a run: every verdict (stability, observability, chattering,
estimation) with the numbers behind it, the figures, the errata and the derived
expressions. SOURCE is either a run folder written by 'tt1d simulate' or a scenario
file (SCENARIO.toml), which is simulated first (its run is kept in OUT/run/).
Writes into the output folder:
  report.md       the report (figures linked, maths as LaTeX)
  report.html     the same in one self-contained file (figures embedded)
  analysis.json   every verdict and figure of merit, and the list of figures
  *.png           the figures
With bearing noise (or outliers, drops, actuator noise) the report also runs the
scenario over --mc-runs seeds (default 100 with the ideal sensor, 0 with the
rendered camera) and checks that at least --mc-share of them end within the
scenario's tolerances (verdict run.monte_carlo, figure monte_carlo.png, with the
command that reruns each worst run alone).
Exit status: 0 when the report is written, whatever its verdicts (the last line,
report.md and analysis.json say PASS or FAIL and why); 1 when the run stopped; 2 on
bad input. A non-empty output folder is overwritten only with --force. --publish
regenerates the published reports reports/paper_ib, reports/ib_polar and
reports/paper_pb from sims/ (run it from the repository root; it overwrites them).

examples:
  tt1d report runs/paper_ib                       # writes runs/paper_ib/report/
  tt1d report sims/paper_pb.toml --out runs/pb_report --force
  tt1d report --publish
  tt1d report sims/paper_ib.toml --mc-runs 500 --workers 2 --out runs/ib_mc
"""

#: The published reports: scenario file -> report folder (relative to the repo root).
PUBLISHED = {
    "sims/paper_ib.toml": "reports/paper_ib",
    "sims/ib_polar.toml": "reports/ib_polar",
    "sims/paper_pb.toml": "reports/paper_pb",
}
_OWN_FILES = ("report.md", "report.html", "analysis.json")


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``report`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument(
        "source",
        type=Path,
        nargs="?",
        metavar="RUN_DIR|SCENARIO.toml",
        help="a run folder of 'tt1d simulate', or a scenario file to run first",
    )
    p.add_argument(
        "--out",
        type=Path,
        help="output folder (default: RUN_DIR/report, or runs/<scenario>_report)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="overwrite the output folder (its earlier outputs removed first)",
    )
    p.add_argument(
        "--publish",
        action="store_true",
        help="regenerate reports/paper_ib, ib_polar and paper_pb from sims/",
    )
    p.add_argument(
        "--no-variants",
        action="store_true",
        help="skip the comparison of switching functions (IB; 12 short runs)",
    )
    p.add_argument(
        "--no-basin",
        action="store_true",
        help="skip the basin of attraction (a grid of 125 starts per law, ideal "
        "sensor; about 10 s per law on 2 workers)",
    )
    p.add_argument(
        "--mc-runs",
        type=int,
        metavar="N",
        help="seeded runs of the Monte Carlo (default 100; 0 with the rendered "
        "camera); 0 skips it",
    )
    p.add_argument(
        "--mc-share",
        type=float,
        default=DEFAULT_SHARE,
        metavar="P",
        help=f"share of those runs that must end within the tolerances "
        f"(default {DEFAULT_SHARE:g})",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="worker processes of the Monte Carlo (default: up to 2)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(run=run)


def _say(args: argparse.Namespace, msg: str) -> None:
    if not args.quiet:
        from tqdm import tqdm

        # Through tqdm, so that a status line never lands inside a progress bar.
        tqdm.write(f"tt1d report: {msg}", file=sys.stderr)


def _simulate(args: argparse.Namespace, scenario: Path, out: Path):
    """Run a scenario, keep its run folder in ``out/run``; return (record, stopped)."""
    from tt1d_ctrl.sim.outputs import write_run
    from tt1d_ctrl.sim.run_record import RunRecord
    from tt1d_ctrl.sim.scenario_io import load_scenario
    from tt1d_ctrl.sim.simulation import simulate

    sc = load_scenario(scenario)
    progress, close = step_progress(f"{sc.scheme} closed loop", args.quiet)
    try:
        res = simulate(sc, progress=progress)
    finally:
        close()
    (out / "run").mkdir(exist_ok=True)
    write_run(res, out / "run")
    return RunRecord.from_result(res, name=scenario.stem), res.stopped


def _one(args: argparse.Namespace, source: Path, out: Path | None) -> int:
    from tt1d_ctrl.campaigns.basin import BasinConfig
    from tt1d_ctrl.report.build import build_report
    from tt1d_ctrl.report.figure_specs import FIGURES
    from tt1d_ctrl.sim.run_record import RunRecord

    own = (*_OWN_FILES, *(f.file for f in FIGURES), "run")  # what a report writes
    if source.is_dir():
        out = out or source / "report"
        rec = RunRecord.from_folder(source)
        stopped = rec.summary.get("stopped")
        prepare_out(out, args.force, own)
    elif source.is_file() and source.suffix == ".toml":
        out = out or Path("runs") / f"{source.stem}_report"
        prepare_out(out, args.force, own)
        rec, stopped = _simulate(args, source, out)
    elif source.exists():
        raise ValueError(f"{source}: expected a run folder or a .toml scenario file")
    else:
        raise ValueError(f"{source}: no such run folder or scenario file")
    mc = _monte_carlo(args, rec, source)
    t0 = time.perf_counter()
    bar = _run_progress(args, mc)

    def count_run(n: int) -> None:
        assert bar is not None
        bar.update(n)
        if bar.n >= bar.total:  # done: no bar left open under the status lines
            bar.close()

    try:
        a = build_report(
            rec,
            out,
            source=source.as_posix(),
            compare_variants=not args.no_variants,
            monte_carlo=mc,
            monte_carlo_progress=count_run if bar is not None else None,
            progress=lambda m: _say(args, m),
            basin=None
            if args.no_basin
            else BasinConfig(workers=args.workers, scenario_path=_rerun_path(source)),
        )
    finally:
        if bar is not None:
            bar.close()
    failed = [v.key for v in a.failing]
    verdict = "PASS" if not failed else f"FAIL ({', '.join(failed)})"
    print(
        f"{rec.scheme.upper()} report {verdict}: {a.counts()}; wrote "
        f"{out}/report.html in {time.perf_counter() - t0:.1f} s"
    )
    if stopped:
        print(f"tt1d report: the run {stopped}", file=sys.stderr)
        return 1
    return 0


def _rerun_path(source: Path) -> str:
    """The scenario file the basin's rerun commands name (a run folder has none)."""
    return source.as_posix() if source.suffix == ".toml" else "SCENARIO.toml"


def _monte_carlo(args: argparse.Namespace, rec, source: Path):
    """The Monte Carlo of the options, or None (asked to skip, or no randomness)."""
    from tt1d_ctrl.campaigns.monte_carlo import (
        DEFAULT_RUNS,
        MonteCarloConfig,
        is_random,
    )

    runs = args.mc_runs
    if runs is None:
        runs = 0 if rec.scenario.camera.mode == "rendered" else DEFAULT_RUNS
    if runs == 0 or not is_random(rec.scenario):
        return None
    return MonteCarloConfig(
        runs=runs,
        share=args.mc_share,
        workers=args.workers,
        scenario_path=source.as_posix() if source.suffix == ".toml" else None,
    )


def _check_options(args: argparse.Namespace) -> None:
    """One-line errors for bad Monte Carlo options, before anything runs."""
    if args.mc_runs is not None and args.mc_runs < 0:
        raise ValueError(f"--mc-runs must be >= 0, got {args.mc_runs}")
    if not 0.0 < args.mc_share <= 1.0:  # also rejects nan
        raise ValueError(f"--mc-share must be in (0, 1], got {args.mc_share}")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")


def _run_progress(args: argparse.Namespace, mc):
    """A bar counting the Monte Carlo runs (None when quiet or without one)."""
    if mc is None or args.quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=mc.runs, unit="run", desc="monte carlo", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Build one report, or with ``--publish`` the published ones; the exit code."""
    _check_options(args)
    if args.publish:
        if args.source is not None or args.out is not None:
            raise ValueError("--publish takes no SOURCE and no --out")
        missing = [s for s in PUBLISHED if not Path(s).is_file()]
        if missing:
            raise ValueError(
                f"--publish needs {', '.join(missing)}: run it from the repository root"
            )
        args.force = True
        codes = [_one(args, Path(s), Path(o)) for s, o in PUBLISHED.items()]
        return max(codes)
    if args.source is None:
        raise ValueError("give a run folder or a scenario file (or --publish)")
    return _one(args, args.source, args.out)
