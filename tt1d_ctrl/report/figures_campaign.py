"""Figures of a campaign (``tt1d sweep``), in the report's style.

Every panel judges runs as the campaign does: by the envelope (the worst error over
the last ``tolerances.window_s`` of each run), with the tolerance drawn, and ideal
and rendered runs told apart by their marker when both were swept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.report.figure_style import COLORS, add_legend, new_figure, save_figure
from tt1d_ctrl.sim.scenario import Tolerances

__all__ = ["FILES", "basin_figure", "write_campaign_figures"]

#: The figures :func:`write_campaign_figures` may write (what ``--force`` clears).
FILES = ("starts.png", "noise.png", "calibration.png", "basin.png")

#: Colour of each outcome of the basin figure (tt1d_ctrl.campaigns.summary.CAUSES).
OUTCOME_COLORS = {
    "converged": "#4daf4a",
    "T121 crossed zero": "#e41a1c",
    "stopped": "#ff7f00",
    "position off": "#984ea3",
    "heading off": "#377eb8",
}

#: Marker of each camera mode.
MARKERS = {"ideal": "o", "rendered": "^"}


def _groups(ok: list[dict]) -> list[tuple[str, np.ndarray]]:
    """(label, mask) per camera mode present (one group when none was swept)."""
    modes = sorted({r.get("camera", "ideal") for r in ok})
    cams = np.array([r.get("camera", "ideal") for r in ok])
    return [(m, cams == m) for m in modes]


def _scatter(ax: Any, x: np.ndarray, y: np.ndarray, ok: list[dict]) -> None:
    """Runs within (blue) and outside (red) the tolerances, a marker per camera."""
    conv = np.array([bool(r["converged"]) for r in ok])
    groups = _groups(ok)
    for mode, mask in groups:
        name = f" ({mode})" if len(groups) > 1 else ""
        for sel, color, what in ((conv, COLORS["ch1"], "within"),
                                 (~conv, COLORS["ch2"], "outside")):  # fmt: skip
            m = mask & sel
            if m.any():
                ax.scatter(x[m], y[m], s=16, c=color, marker=MARKERS.get(mode, "o"),
                           label=f"{what}{name}")  # fmt: skip


def basin_figure(rows: list[tuple[str, list[dict]]]) -> Any:
    """The basin of attraction: starts coloured by outcome, a panel per heading.

    Parameters
    ----------
    rows : list of (str, list of dict)
        Per law (a row of panels): its label and its results, each with
        ``x0_m_m_deg`` and ``outcome`` (:func:`~tt1d_ctrl.campaigns.summary.outcome`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    heads = np.unique(np.round([r["x0_m_m_deg"][2] for _, res in rows for r in res], 6))
    fig, axes = new_figure(len(rows), len(heads), height=3.2,
                           width=3.0 * len(heads) + 1.2)  # fmt: skip
    for row, (label, results) in enumerate(rows):
        x0 = np.array([r["x0_m_m_deg"] for r in results])
        causes = np.array([r["outcome"] for r in results])
        for col, head in enumerate(heads):
            ax = axes[row, col]
            sel = np.isclose(x0[:, 2], head, atol=1e-6)
            for cause, color in OUTCOME_COLORS.items():
                m = sel & (causes == cause)
                ax.scatter(x0[m, 0], x0[m, 1], s=70, marker="s", c=color,
                           label=cause)  # fmt: skip
            h = np.radians(head)
            ax.quiver(x0[sel, 0], x0[sel, 1], -np.sin(h), np.cos(h), color="white",
                      scale=30, width=0.006)  # fmt: skip
            ax.plot(0, 0, "*", color="black", ms=12)
            ok = 100 * np.mean(causes[sel] == "converged")
            name = f"{label}, heading" if label else "heading"
            ax.set_title(f"{name} {head:+.0f} deg: {ok:.0f} %", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        axes[row, 0].set_ylabel("start y [m]")
    for ax in axes[-1]:
        ax.set_xlabel("start x [m]")
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(names), fontsize=8)
    shares = ", ".join(
        f"{label} {100 * np.mean([r['outcome'] == 'converged' for r in res]):.1f} %"
        for label, res in rows
    ).strip()
    fig.suptitle(f"Basin of attraction ({len(rows[0][1])} starts): {shares} converge")
    return fig


def write_campaign_figures(
    summary: dict, tol: Tolerances, out: Path, *, grid: bool = False
) -> list[str]:
    """Write ``starts.png``, ``noise.png``, ``calibration.png`` and ``basin.png``.

    ``noise.png`` when the bearing noise was swept, ``calibration.png`` when
    calibration errors were; ``basin.png``
    (:func:`basin_figure`) for a grid over the start position whose results carry
    their outcome.

    Parameters
    ----------
    summary : dict
        The campaign's summary (``campaign.json``), with its ``results``.
    tol : Tolerances
        The scenario's tolerances (m, rad, s), drawn on every panel.
    out : Path
        The campaign's folder.
    grid : bool
        Whether the campaign is a grid (``sweep.mode = "grid"``).

    Returns
    -------
    list of str
        The files written (none when no run finished).
    """
    ok = [r for r in summary["results"] if "error" not in r]
    if not ok:
        return []
    tol_cm, tol_deg = 100 * tol.position, float(np.degrees(tol.orientation))
    window = f"over the last {tol.window:g} s"
    env = np.array([100 * r["envelope_position_m"] for r in ok])
    env_deg = np.array([r["envelope_orientation_deg"] for r in ok])
    x0 = np.array([r["x0_m_m_deg"] for r in ok])
    files = []

    fig, axes = new_figure(1, height=4.6, width=6.4)
    ax = axes[0, 0]
    heading = np.radians(x0[:, 2])
    ax.quiver(x0[:, 0], x0[:, 1], -np.sin(heading), np.cos(heading), color="0.7",
              scale=25, width=0.004, label="start heading")  # fmt: skip
    _scatter(ax, x0[:, 0], x0[:, 1], ok)
    ax.plot(0, 0, "*", color="black", ms=12, ls="none", label="target")
    ax.set(xlabel="start x [m]", ylabel="start y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="best")
    ax.set_title(f"Starts: within {tol_cm:g} cm and {tol_deg:g} deg {window}")
    save_figure(fig, out / "starts.png")
    files.append("starts.png")

    noise = np.array([r["noise_deg"] for r in ok])
    rows = ((env, tol_cm, "position [cm]"), (env_deg, tol_deg, "heading [deg]"))
    if np.ptp(noise) > 0:  # only when the noise was swept
        fig, axes = new_figure(2, height=2.4, width=6.4, sharex=True)
        for ax, (y, line, label) in zip(axes[:, 0], rows, strict=True):
            _scatter(ax, noise, y, ok)
            ax.axhline(line, color="black", ls="--", lw=1, label="tolerance")
            if (y > 0).all():  # misses metres away, successes under the line
                ax.set_yscale("log")
            ax.set_ylabel(f"worst {label}")
            ax.grid(alpha=0.3)
        add_legend(axes[0, 0], loc="upper left")
        axes[1, 0].set_xlabel("bearing noise std [deg]")
        axes[0, 0].set_title(f"Worst error {window} against bearing noise")
        save_figure(fig, out / "noise.png")
        files.append("noise.png")

    panels = []
    if "ell_error_m" in ok[0]:
        panels.append(
            ("error of ℓ [cm]", np.array([100 * r["ell_error_m"] for r in ok]))
        )
    if "center_error_u_px" in ok[0] or "center_error_v_px" in ok[0]:
        size = [float(np.hypot(*r.get("center_error", (0.0, 0.0)))) for r in ok]
        panels.append(("|error of the projection centre| [px]", np.array(size)))
    if panels:
        fig, axes = new_figure(2, len(panels), height=2.6, width=4.6 * len(panels),
                               sharex="col")  # fmt: skip
        for j, (label, x) in enumerate(panels):
            for i, (y, line, name) in enumerate(rows):
                ax = axes[i, j]
                _scatter(ax, x, y, ok)
                ax.axhline(line, color="black", ls="--", lw=1, label="tolerance")
                ax.set_ylabel(f"worst {name}")
                ax.grid(alpha=0.3)
            axes[1, j].set_xlabel(label)
        add_legend(axes[0, 0], loc="upper left")
        fig.suptitle(f"Worst error {window} against calibration errors")
        save_figure(fig, out / "calibration.png")
        files.append("calibration.png")
    every = summary["results"]
    if grid and all("outcome" in r and "x_m" in r and "y_m" in r for r in every):
        save_figure(basin_figure([("", every)]), out / "basin.png")
        files.append("basin.png")
    return files
