"""The output folders the commands write: what they refuse and what they replace.

A command writes its outputs into a folder the user names. It refuses a path that is
a file and a non-empty folder without ``force``; with ``force`` it replaces only what
it writes itself, by exact name (``own``), never another file of the folder, so
that no output of an earlier run survives beside the new ones and no user's file is
lost. A symbolic link among them is removed, not what it points to.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

__all__ = ["check_out", "clear_own", "prepare_out"]


def check_out(out: Path, force: bool) -> None:
    """Refuse ``out`` if it is a file, or a non-empty folder without ``force``.

    Parameters
    ----------
    out : Path
        The output folder (it need not exist).
    force : bool
        Whether an existing, non-empty folder may be written into.

    Raises
    ------
    ValueError
        If ``out`` is a file, or a non-empty folder without ``force``.
    """
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f"output folder {out} is not empty; pass --force to overwrite")


def clear_own(out: Path, own: Sequence[str]) -> None:
    """Remove from ``out`` the files and folders named ``own``, and nothing else.

    Parameters
    ----------
    out : Path
        The output folder.
    own : sequence of str
        The names of what the command writes in ``out``.
    """
    for name in own:
        path = out / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


def prepare_out(out: Path, force: bool, own: Sequence[str]) -> None:
    """Create the output folder; a non-empty one only with ``force``.

    With ``force``, what the command writes there (``own``) is removed first
    (:func:`clear_own`), and nothing else.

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
    check_out(out, force)
    if out.is_dir():
        clear_own(out, own)
    out.mkdir(parents=True, exist_ok=True)
