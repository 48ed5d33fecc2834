"""Helpers the ``tt1d`` subcommands share (dispatch: ``tt1d_ctrl.cli.main``)."""

from __future__ import annotations

import argparse
import sys
import tomllib
from collections.abc import Callable
from typing import Any

from tt1d_ctrl.outdir import prepare_out as prepare_out  # the subcommands' import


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

    bars: list[tqdm] = []  # made at the first step, when the total is known

    def progress(k: int, n: int) -> None:
        if not bars:
            bars.append(tqdm(total=n, unit="step", desc=desc, file=sys.stderr))
        bar = bars[0]
        bar.total = n
        bar.update(k - bar.n)

    def close() -> None:
        for bar in bars:
            bar.close()

    return progress, close


def say_design_warnings(sc: Any, prog: str) -> None:
    """Print, one line each on stderr, where the scenario is outside its design.

    The library's lines (:func:`tt1d_ctrl.assembly.design.design_warnings`), said
    before the run; the run itself is then made with ``warn=False``.
    """
    from tt1d_ctrl.assembly.design import design_warnings

    for line in design_warnings(sc):
        print(f"{prog}: warning: {line}", file=sys.stderr)


def add_settings_argument(p: argparse.ArgumentParser, example: str) -> None:
    """The ``--set KEY=VALUE`` option (repeatable) that :func:`parse_settings` reads.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    example : str
        What the help shows after "e.g.".
    """
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a scenario key as the file would, in its unit (repeatable), e.g. "
        + example,
    )


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``["robot.ell_error_m=0.01", ...]`` -> ``{"robot.ell_error_m": 0.01, ...}``.

    Each VALUE is read as a TOML value (``0.01``, ``[2, 0]``, ``true``, ``"omni"``);
    a bare word that is not one is taken as a string (``camera.mode=rendered``).
    ``ValueError`` (one line) for an item without ``=``.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(
                f"--set {item!r}: expected KEY=VALUE, e.g. robot.ell_m=0.1"
            )
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out[key.strip()] = value
    return out
