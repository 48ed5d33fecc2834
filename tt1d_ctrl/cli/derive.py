"""``tt1d derive``: regenerate the generated CasADi code from the sympy derivations."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tt1d_ctrl.cli.common import new_parser

HELP = """\
Run the symbolic derivations in derivations/ (sympy), check every identity they
claim (calibration constraints, decoupling determinants, Jacobians, ...), and write
tt1d_ctrl/_generated/*.py (CasADi builders) and reports/derivations.md (LaTeX).
With --check nothing is written: the command prints a unified diff of every stale
file and exits with status 1, so CI catches generated code that was edited by hand
or not regenerated after a change to a derivation.
"""


def add_parser(sub: argparse._SubParsersAction, name: str, help_text: str) -> None:
    """Register the ``derive`` subcommand."""
    p = new_parser(sub, name, help_text, HELP)
    p.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 with a diff if generated files are stale",
    )
    p.add_argument(
        "--root",
        type=Path,
        default=None,
        help="project checkout to write into (default: the one holding "
        "the derivations package)",
    )
    p.set_defaults(run=run)


def _project_root(explicit: Path | None) -> Path:
    import derivations

    root = explicit or Path(derivations.__file__).resolve().parent.parent
    if not (root / "tt1d_ctrl").is_dir():
        raise ValueError(
            f"{root} is not a tt1d-ctrl checkout (no tt1d_ctrl/ folder); "
            "pass --root DIR"
        )
    return root


def run(args: argparse.Namespace) -> int:
    """Regenerate, or check, the generated files; return the exit code."""
    from derivations.emit import diff_or_write
    from derivations.generate import generate

    root = _project_root(args.root)
    files = generate(root)
    stale = diff_or_write(files, check=args.check, echo=print)
    if args.check:
        if stale:
            print(
                f"{stale} generated file(s) are stale: run 'tt1d derive' and commit",
                file=sys.stderr,
            )
            return 1
        print(f"generated files are fresh ({len(files)} checked)")
    elif not stale:
        print(f"nothing to do: {len(files)} generated files already fresh")
    return 0
