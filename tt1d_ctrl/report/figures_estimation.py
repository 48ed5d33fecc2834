"""Figures of the estimation analysis: EKF errors, NEES and local observability.

Same conventions as :mod:`tt1d_ctrl.report.figure_style` (colours, units, no pyplot).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.report.figure_style import (
    COLORS,
    add_legend,
    figure_legend,
    mark_events,
    new_figure,
    shade_phases,
)

__all__ = [
    "fig_ekf",
    "fig_nees",
    "fig_observability",
]


def fig_ekf(a: Analysis) -> Figure:
    """PB: EKF errors with their ±3σ bounds.

    Parameters
    ----------
    a : Analysis
        The analysed run (a PB run: ``x_hat``, ``x`` and ``sigma`` (n + 1, 3) in m, m,
        rad).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (three rows against t in s: x and y errors in cm, heading error in
        degrees).
    """
    rec = a.record
    t = rec.get("t")
    err = rec.get("x_hat") - rec.get("x")
    err[:, 2] = wrap_angle(err[:, 2])
    sig = rec.get("sigma")
    scale = (100.0, 100.0, 180.0 / math.pi)
    names = ("x̂ - x [cm]", "ŷ - y [cm]", "φ̂ - φ [deg]")
    fig, axes = new_figure(3, sharex=True, height=1.9)
    for i, ax in enumerate(axes[:, 0]):
        shade_phases(ax, rec, label=i == 0)
        ax.fill_between(
            t,
            -3 * sig[:, i] * scale[i],
            3 * sig[:, i] * scale[i],
            color=COLORS["band"],
            alpha=0.8,
            label="±3σ" if i == 0 else None,
        )
        ax.plot(
            t,
            err[:, i] * scale[i],
            color=COLORS[f"ch{i + 1}"],
            lw=1.2,
            label="error" if i == 0 else None,
        )
        ax.set_ylabel(names[i])
        ax.grid(alpha=0.3)
        # Scaled to the error once the filter has measured (the prior's ±3σ band,
        # 15 cm, would flatten millimetre errors), with its band where it fits.
        k0 = min(rec.closed_loop_start() + 1, t.size - 1)
        reach = max(
            float(np.abs(err[k0:, i]).max()),
            float(np.percentile(3 * sig[k0:, i], 50)),
        )
        if reach > 0:
            ax.set_ylim(-1.3 * reach * scale[i], 1.3 * reach * scale[i])
    figure_legend(fig)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{rec.name}: EKF error against the true pose")
    return fig


def fig_nees(a: Analysis) -> Figure:
    """PB: NEES with the per-sample 95% χ² band (3 dof) and the band of its mean.

    Parameters
    ----------
    a : Analysis
        The analysed run (a PB run: ``nees`` (n,) and the bands
        ``details['estimation']['nees_band']`` and ``['mean_nees_band']``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one axes: NEES (dimensionless) against t in s).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    nees = rec.get("nees")
    lo, hi = a.details["estimation"]["nees_band"]
    mlo, mhi = a.details["estimation"]["mean_nees_band"]
    fig, axes = new_figure(1, height=3.0)
    ax = axes[0, 0]
    shade_phases(ax, rec)
    ax.axhspan(lo, hi, color=COLORS["band"], alpha=0.8, label="95% band, one sample")
    ax.axhspan(mlo, mhi, color="tab:orange", alpha=0.3, label="95% band of the mean")
    ax.semilogy(
        t, np.maximum(nees, 1e-4), ".-", color="tab:blue", lw=0.8, ms=3, label="NEES"
    )
    ax.axhline(
        np.nanmean(nees),
        color="tab:blue",
        ls="--",
        lw=1,
        label=f"mean NEES = {np.nanmean(nees):.3g}",
    )
    ax.set_ylabel("NEES [-]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3, which="both")
    add_legend(ax, loc="lower right", ncol=2)
    ax.set_title(f"{rec.name}: normalised estimation error squared (χ², 3 dof)")
    return fig


def fig_observability(a: Analysis) -> Figure:
    """Rank, smallest singular value and condition number of [H; HF; HF²].

    Parameters
    ----------
    a : Analysis
        The analysed run (``series['observability']``: times ``t`` (s) and ``rank``,
        ``sigma_min``, ``cond`` for the normalised and the metric ``H``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (three rows against t in s, all dimensionless).
    """
    rec = a.record
    obs = a.series["observability"]
    t = obs["t"]
    fig, axes = new_figure(3, sharex=True, height=1.9)
    rows = (("rank", "rank [-]"), ("sigma_min", "σ_min [-]"), ("cond", "condition [-]"))
    for ax, (key, label) in zip(axes[:, 0], rows, strict=True):
        shade_phases(ax, rec, label=key == "rank")
        mark_events(ax, rec)
        vals = np.concatenate((obs[key], obs[f"{key}_metric"]))
        wide = key != "rank" and vals.min() > 0 and vals.max() / vals.min() > 100
        plot = ax.step if key == "rank" else ax.semilogy if wide else ax.plot
        kw = {"where": "post"} if key == "rank" else {}
        plot(t, obs[key], color="tab:blue", lw=1.3, label="normalised H (EKF)", **kw)
        plot(
            t,
            obs[f"{key}_metric"],
            color="tab:orange",
            ls="--",
            lw=1.3,
            label="metric H, eq. (11)",
            **kw,
        )
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylim(0, 3.5)
    figure_legend(fig)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(
        f"{rec.name}: local observability [H; HF; HF²] along the true path"
    )
    return fig
