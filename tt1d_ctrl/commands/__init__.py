"""Subcommands of the ``tt1d`` command line, one module each (see ``tt1d_ctrl.cli``)."""

from __future__ import annotations

import argparse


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
