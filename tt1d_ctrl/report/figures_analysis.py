"""Figures of the robustness analysis: Monte Carlo over noise draws, chattering.

Same conventions as :mod:`tt1d_ctrl.report.figure_style` (colours, units, no pyplot).
The stability figures are in :mod:`tt1d_ctrl.report.figures_stability`, the estimation
ones in :mod:`tt1d_ctrl.report.figures_estimation`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from tt1d_ctrl.analysis.chattering import CUTOFF_HZ, VARIANTS
from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.report.figure_style import add_legend, new_figure

__all__ = [
    "fig_basin",
    "fig_chattering",
    "fig_monte_carlo",
]

VARIANT_COLORS = {
    "sign": "tab:red",
    "saturation": "tab:blue",
    "super_twisting": "tab:green",
}


def fig_monte_carlo(a: Analysis) -> Figure:
    """Final poses of the Monte Carlo runs, and the distribution of their errors.

    Parameters
    ----------
    a : Analysis
        The analysed run, with ``series['monte_carlo']`` (the results of
        :func:`tt1d_ctrl.campaigns.monte_carlo.noise_monte_carlo`) and its verdict.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: final positions in cm with the tolerance circle, marked by the
        verdict over the last window (left); the empirical distribution of the worst
        distance over that window in cm, with the tolerance and the required share
        (right).
    """
    rec = a.record
    results = [r for r in a.series["monte_carlo"] if "error" not in r]
    numbers = a.verdict("run.monte_carlo").numbers
    tol_cm = 100.0 * rec.scenario.tolerances.position
    xy = np.array([r["final_pose_m_m_deg"][:2] for r in results]).reshape(-1, 2) * 100.0
    inside = np.array([bool(r["converged"]) for r in results], dtype=bool)
    fig, axes = new_figure(1, 2, height=3.6)
    ax = axes[0, 0]
    circle = np.linspace(0.0, 2.0 * np.pi, 200)
    ax.plot(tol_cm * np.cos(circle), tol_cm * np.sin(circle), "k--", lw=1,
            label=f"tolerance {tol_cm:g} cm")  # fmt: skip
    ax.plot(*xy[inside].T, ".", color="tab:blue", ms=5, label="within")
    if (~inside).any():
        ax.plot(*xy[~inside].T, "x", color="tab:red", ms=6, label="outside")
    ax.plot(0.0, 0.0, "+", color="black", ms=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("final x [cm]")
    ax.set_ylabel("final y [cm]")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="upper left")
    ax.set_title("final positions (target +, x: outside)")
    ax = axes[0, 1]
    d = np.sort([100.0 * r["envelope_position_m"] for r in results])
    share = np.arange(1, d.size + 1) / max(1, len(a.series["monte_carlo"]))
    ax.step(d, share, where="post", color="tab:blue", label="runs within d")
    ax.axvline(tol_cm, color="black", ls="--", lw=1, label="tolerance")
    ax.axhline(numbers["required_share"], color="tab:orange", ls=":", lw=1.2,
               label=f"required {100 * numbers['required_share']:g} %")  # fmt: skip
    ax.set_xlabel(f"worst distance over the last {numbers['window_s']:g} s, d [cm]")
    ax.set_ylabel("share of runs [-]")
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    add_legend(ax, loc="lower right")
    ax.set_title(
        f"{numbers['within']} of {numbers['runs']} within "
        f"(noise {numbers['noise_deg']:g} deg)"
    )
    return fig


def fig_chattering(a: Analysis) -> Figure:
    """IB: ω of each switching function at 10 Hz, and its periodogram.

    Parameters
    ----------
    a : Analysis
        The analysed run (an IB run: ``series['chattering']``, one trace per switching
        function).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (ω in rad/s against t in s for each variant, and the PSD in
        (rad/s)²/Hz against f in Hz).
    """
    rec = a.record
    traces = a.series["chattering"]
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    grid = fig.add_gridspec(len(VARIANTS), 2, width_ratios=(1.6, 1))
    psd = fig.add_subplot(grid[:, 1])
    first = None
    floor = np.inf  # lower end of the spectrum axis: the data's, not the 1e-12 clip
    for i, name in enumerate(VARIANTS):
        tr = traces[name]
        ax = fig.add_subplot(grid[i, 0], sharex=first)
        first = first or ax
        c = VARIANT_COLORS[name]
        ax.step(tr["t"], tr["u"][:, 1], where="post", color=c, lw=1)
        ax.set_ylabel("ω [rad/s]")
        ax.set_ylim(-1.15, 1.15)
        ax.set_title(name, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        if i == len(VARIANTS) - 1:
            ax.set_xlabel("t [s]")
        f, P = tr["f"], tr["P_omega"]
        psd.semilogy(f[1:], np.maximum(P[1:], 1e-12), color=c, lw=1, label=name)
        positive = P[1:][P[1:] > 0]
        if positive.size:
            floor = min(floor, float(np.percentile(positive, 5)))
    psd.axvline(CUTOFF_HZ, color="0.3", ls=":", label=f"{CUTOFF_HZ:g} Hz cut-off")
    psd.set_xlabel("f [Hz]")
    psd.set_ylabel("PSD of ω [(rad/s)²/Hz]")
    psd.set_xlim(0, 5)  # the Nyquist frequency of the 10 Hz command
    if np.isfinite(floor):
        psd.set_ylim(bottom=0.5 * floor)
    psd.grid(alpha=0.3, which="both")
    add_legend(psd, loc="upper right")
    fig.suptitle(f"{rec.name}: chattering of ω by switching function (10 Hz)")
    return fig


def fig_basin(a: Analysis) -> Figure:
    """The basin of attraction of the scheme's law(s) over the report's grid.

    Parameters
    ----------
    a : Analysis
        With ``series['basin']`` (:func:`~tt1d_ctrl.campaigns.basin.basin_campaigns`).

    Returns
    -------
    matplotlib.figure.Figure
        A row of panels per law, a panel per start heading; cells coloured by outcome.
    """
    from tt1d_ctrl.report.figures_campaign import basin_figure

    return basin_figure([(row["label"], row["results"]) for row in a.series["basin"]])
