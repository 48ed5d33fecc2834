"""The ``tt1d`` command line.

Each subcommand lives in ``tt1d_ctrl/cli/<name>.py`` and provides
``add_parser(subparsers)`` and ``run(args) -> int``. Modules are imported only when
their subcommand runs, so ``tt1d --help`` stays fast. Bad input raises ``ValueError``
(or ``OSError`` for files); ``main`` turns it into a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

__all__ = ["main"]

#: Subcommand name -> (module under tt1d_ctrl.cli.common, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "derive": ("derive", "regenerate (or --check) the generated CasADi code"),
    "estimate": ("estimate", "estimate the 1D trifocal tensor from bearing triplets"),
    "simulate": ("simulate", "run a closed-loop scenario and write its results"),
    "sweep": ("sweep", "run a Monte Carlo campaign over a scenario's [sweep] table"),
    "report": ("report", "build the report (verdicts, figures) of a run or scenario"),
    "replay": ("replay", "run the controller over a recorded ROS bag"),
    "bench": ("bench", "time the per-step control path and closed loops"),
}


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print a one-line usage error and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser(selected: str | None) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="tt1d",
        description=(
            "Visual pose regulation of a unicycle robot from the 1D trifocal tensor "
            "of bearing measurements. Run 'tt1d COMMAND --help' for each command."
        ),
    )
    from tt1d_ctrl import __version__

    parser.add_argument("--version", action="version", version=f"tt1d {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (module, help_text) in COMMANDS.items():
        if name == selected:
            mod = importlib.import_module(f"tt1d_ctrl.cli.{module}")
            mod.add_parser(sub, name, help_text)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tt1d`` command; return its exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The command's exit code; 2 for no command or an error (printed to stderr as
        one line), 130 when interrupted.
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    selected = next((a for a in args_list if a in COMMANDS), None)
    parser = _build_parser(selected)
    args = parser.parse_args(args_list)
    args.argv = args_list  # the command line as given (campaigns record it)
    if args.command is None:
        parser.print_help()
        return 2
    from tt1d_ctrl.errors import TrackingLostError

    try:
        return int(args.run(args))
    except (ValueError, OSError, TrackingLostError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"tt1d {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tt1d {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
