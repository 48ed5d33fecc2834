"""Subcommands of the ``tt1d`` command line, one module each (see ``tt1d_ctrl.cli``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable


def new_parser(
    sub: argparse._SubParsersAction, name: str, help_text: str, description: str
) -> argparse.ArgumentParser:
    """The subcommand's parser: one-line help in the list, ``description`` verbatim."""
    return sub.add_parser(
        name,
        help=help_text,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def step_progress(
    desc: str, quiet: bool
) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A ``progress(step, total)`` callback drawing a bar on stderr, and its closer.

    With ``quiet`` both do nothing.
    """
    if quiet:
        return (lambda k, n: None), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=1, unit="step", desc=desc, file=sys.stderr)

    def progress(k: int, n: int) -> None:
        bar.total = n
        bar.update(k - bar.n)

    return progress, bar.close
