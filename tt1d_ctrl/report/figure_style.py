"""The shared style of the report figures: colours, sizes, legends, phases, events.

Colours and line styles are fixed here, in :data:`COLORS`, and used by every figure,
those of a run (:mod:`tt1d_ctrl.report.figures`) and those of the analysis sections
(:mod:`tt1d_ctrl.report.figures_stability`, :mod:`tt1d_ctrl.report.figures_estimation`,
:mod:`tt1d_ctrl.report.figures_analysis`):
black is ground truth, blue the estimate or first channel, red the second channel,
orange the reference, green the odometry. Angles are plotted in degrees, lengths in
metres (errors in centimetres), each axis says which. Figures are made by
:func:`new_figure` (no pyplot) and written by :func:`save_figure`; the phases and
events of a run are drawn by :func:`shade_phases` and :func:`mark_events`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from tt1d_ctrl.control.sliding_mode import Phase
from tt1d_ctrl.sim.run_record import RunRecord

__all__ = [
    "COLORS",
    "DPI",
    "PHASE_COLORS",
    "PHASE_NAMES",
    "add_legend",
    "figure_legend",
    "mark_events",
    "new_figure",
    "save_figure",
    "shade_phases",
]

COLORS = {
    "true": "black",
    "estimate": "tab:blue",
    "odometry": "tab:green",
    "reference": "tab:orange",
    "ch1": "tab:blue",
    "ch2": "tab:red",
    "ch3": "tab:purple",
    "switch": "tab:red",
    "step2": "tab:purple",
    "band": "#cfe3f5",
    "robot": "0.45",
}
#: Background of the IB phases (bootstrap, law (7), law (8), law (9)).
PHASE_COLORS = {
    Phase.BOOTSTRAP: "0.90",
    Phase.ALIGN: "#d9f0d3",
    Phase.BOUNDED: "#fbe3cf",
    Phase.ORIENTATION: "#e8e0f3",
}
PHASE_NAMES = {
    Phase.BOOTSTRAP: "bootstrap (tensor undetermined)",
    Phase.ALIGN: "turn towards the target",
    Phase.BOUNDED: "bounded law (8)",
    Phase.ORIENTATION: "step 2, law (9)",
}
DPI = 110


def new_figure(
    rows: int, cols: int = 1, *, height: float = 2.3, width: float = 7.5, **kw: Any
) -> tuple[Figure, Any]:
    """A figure of ``rows x cols`` axes, ``height`` inches a row, constrained.

    Parameters
    ----------
    rows : int
        Number of rows of axes.
    cols : int, optional
        Number of columns of axes (default 1).
    height : float, optional
        Height of one row, in inches (default 2.3); 0.4 in is added for titles.
    width : float, optional
        Width of the figure, in inches (default 7.5).
    **kw : Any
        Passed on to :meth:`matplotlib.figure.Figure.subplots` (e.g. ``sharex``).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The new figure, with the constrained layout.
    axes : ndarray of matplotlib.axes.Axes
        The axes, always 2-D, shape (rows, cols).
    """
    fig = Figure(figsize=(width, height * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def save_figure(fig: Figure, path: Path) -> None:
    """Write ``fig`` as a PNG at :data:`DPI` (no date in the metadata).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to write.
    path : pathlib.Path
        Destination file (PNG).
    """
    fig.savefig(path, dpi=DPI, metadata={"Software": None})


def add_legend(ax: Axes, **kw: Any) -> None:
    """A legend in the report's style (small, nearly opaque) on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose labelled artists get the legend.
    **kw : Any
        Passed on to :meth:`matplotlib.axes.Axes.legend`; ``loc`` defaults to
        ``"best"``.
    """
    opts: dict[str, Any] = {"loc": "best", **kw}
    ax.legend(fontsize=8, framealpha=0.9, **opts)


def figure_legend(fig: Figure, ncol: int = 4) -> None:
    """One legend below all axes of ``fig``: every labelled artist, once.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; the labels of all its axes are gathered, the first artist of each
        label is kept.
    ncol : int, optional
        Number of legend columns (default 4).
    """
    seen: dict[str, Any] = {}
    for ax in fig.axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, h)
    fig.legend(
        list(seen.values()),
        list(seen),
        loc="outside lower center",
        ncol=ncol,
        fontsize=8,
        frameon=False,
    )


def _spans(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Index ranges [start, end) where ``mask`` holds."""
    m = np.concatenate(([False], mask, [False])).astype(int)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def shade_phases(ax: Axes, rec: RunRecord, label: bool = True) -> None:
    """Shade the IB phases, or the PB steps without a determined tensor.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to shade; the horizontal axis is time in seconds.
    rec : RunRecord
        The run; IB uses its ``phase`` array (colours of :data:`PHASE_COLORS`), PB its
        ``determined`` array.
    label : bool, optional
        Whether to label the first span of each kind for the legend (default True).
    """
    t = rec.get("t")
    dt = rec.period
    if rec.scheme == "ib":
        phase = rec.get("phase")
        for ph, color in PHASE_COLORS.items():
            for i, (a, b) in enumerate(_spans(phase == ph)):
                name = PHASE_NAMES[ph] if label and i == 0 else None
                ax.axvspan(t[a], t[a] + (b - a) * dt, color=color, lw=0, label=name)
    else:
        spans = _spans(~rec.get("determined").astype(bool))
        for i, (a, b) in enumerate(spans):
            name = "no tensor: EKF predicts only" if label and i == 0 else None
            ax.axvspan(t[a], t[a] + (b - a) * dt, color="0.90", lw=0, label=name)


def mark_events(ax: Axes, rec: RunRecord, label: bool = False) -> None:
    """Vertical lines at the IB commutation and at the start of step 2.

    Nothing is drawn for a PB run, or for an event missing from the summary
    (``switch_time_s``, ``step2_start_s``).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to mark; the horizontal axis is time in seconds.
    rec : RunRecord
        The run whose summary gives the event times (s).
    label : bool, optional
        Whether to label the lines for the legend (default False).
    """
    if rec.scheme != "ib":
        return
    for key, color, name in (
        ("switch_time_s", COLORS["switch"], "commutation to (8)"),
        ("step2_start_s", COLORS["step2"], "step 2"),
    ):
        tk = rec.summary.get(key)
        if tk is not None:
            ax.axvline(tk, color=color, ls="--", lw=1, label=name if label else None)
