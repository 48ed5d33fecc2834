"""Helpers the ``tt1d`` subcommands share (dispatch: ``tt1d_ctrl.cli.main``)."""

from __future__ import annotations

import argparse
import shutil
import sys
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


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


def prepare_out(out: Path, force: bool, own: Sequence[str]) -> None:
    """Create the output folder; a non-empty one only with ``force``.

    With ``force``, what the command writes there (``own``: its files' and
    folders' names) is removed first, and nothing else, so that no output of an
    earlier run (a figure, a frames folder) survives beside the new ones; a
    symbolic link is removed, not what it points to.

    Parameters
    ----------
    out : Path
        The output folder.
    force : bool
        Whether an existing, non-empty folder may be written into.
    own : sequence of str
        The names of what the command writes in ``out``.

    Raises
    ------
    ValueError
        If ``out`` is a file, or a non-empty folder without ``force``.
    """
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise ValueError(
                f"output folder {out} is not empty; pass --force to overwrite"
            )
        for name in own:
            path = out / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()
    out.mkdir(parents=True, exist_ok=True)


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
