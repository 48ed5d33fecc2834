"""Figures of the stability analysis: IB surfaces and Lyapunov decay, PB error dynamics.

Also the IB counter-example (erratum E2: D21 printed vs corrected). Same conventions
as :mod:`tt1d_ctrl.report.figure_style` (colours, units, no pyplot).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from tt1d_ctrl.analysis.stability_pb import pb_error_system
from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.conventions import I122
from tt1d_ctrl.report.figure_style import (
    COLORS,
    add_legend,
    figure_legend,
    mark_events,
    new_figure,
    shade_phases,
)

__all__ = [
    "fig_counterexample",
    "fig_error_dynamics",
    "fig_polar",
    "fig_stability",
    "fig_surfaces",
]


def fig_surfaces(a: Analysis) -> Figure:
    """IB sliding surfaces with their quasi-sliding band, and |det D|.

    Parameters
    ----------
    a : Analysis
        The analysed run (an IB run: surfaces ``s`` (n, 2), ``det`` (n,) and
        ``series['band']``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (three rows against t in s: s1, s2 (dimensionless) and |det D| in
        1/m).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    s, det = rec.get("s"), rec.get("det")
    k0 = rec.closed_loop_start()
    band = a.series["band"]
    fig, axes = new_figure(3, sharex=True, height=2.0)
    for i in range(2):
        ax = axes[i, 0]
        shade_phases(ax, rec, label=i == 0)
        mark_events(ax, rec, label=i == 0)
        ax.axhspan(
            -band[i],
            band[i],
            color=COLORS["band"],
            alpha=0.7,
            label="band ±δ" if i == 0 else None,
        )
        ax.plot(
            t[k0:],
            s[k0:, i],
            color=COLORS[f"ch{i + 1}"],
            lw=1.2,
            label=f"s{i + 1} = ξ{i + 1} - ξ{i + 1}ᵈ",
        )
        ax.set_ylabel(f"s{i + 1} [-]")
        ax.grid(alpha=0.3)
    ax = axes[2, 0]
    shade_phases(ax, rec, label=False)
    mark_events(ax, rec)
    thr = rec.scenario.ib.switch_det / rec.scenario.ib.T_N
    ax.semilogy(
        t[k0:],
        np.maximum(np.abs(det[k0:]), 1e-6),
        color="black",
        lw=1.2,
        label="|det D| (controller's D)",
    )
    ax.axhline(
        thr, color=COLORS["switch"], ls=":", lw=1.2, label="commutation threshold"
    )
    ax.set_ylabel("|det D| [1/m]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3, which="both")
    figure_legend(fig)
    axes[0, 0].set_title(f"{rec.name}: sliding surfaces and the decoupling matrix")
    return fig


def fig_stability(a: Analysis) -> Figure:
    """IB: V = s's/2 against its band; |T122| in step 2 with the fitted decay.

    Parameters
    ----------
    a : Analysis
        The analysed run (an IB run: ``series['V']``, ``series['V_band']``, ``N`` and,
        when step 2 ran, the fitted and designed decays ``series['fit_t']`` (s),
        ``'fit_N122'``, ``'design_N122'``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two rows against t in s: V and |T122 / T121|, both dimensionless).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    k0 = rec.closed_loop_start()
    V = a.series["V"]
    fig, axes = new_figure(2, sharex=True, height=2.5)
    ax = axes[0, 0]
    shade_phases(ax, rec)
    mark_events(ax, rec, label=True)
    ax.semilogy(
        t[k0:], np.maximum(V[k0:], 1e-9), color="black", lw=1.2, label="V = ½ sᵀs"
    )
    ax.axhline(a.series["V_band"], color="0.4", ls=":", label="V_band = |δ|²/2")
    ax.set_ylabel("V [-]")
    ax.grid(alpha=0.3, which="both")
    ax = axes[1, 0]
    shade_phases(ax, rec, label=False)
    mark_events(ax, rec)
    N = rec.get("N")
    ax.semilogy(
        t[k0:],
        np.maximum(np.abs(N[k0:, I122]), 1e-5),
        ".",
        color="tab:red",
        ms=3.5,
        label="|N122| measured",
    )
    ax.semilogy(
        t,
        np.abs(a.series["N_true"][:, I122]),
        color="black",
        lw=0.8,
        alpha=0.7,
        label="|N122| true",
    )
    if "fit_t" in a.series:
        v = a.verdict("ib.orientation_decay").numbers
        ax.semilogy(
            a.series["fit_t"],
            np.abs(a.series["fit_N122"]),
            color="tab:blue",
            lw=1.5,
            label=f"fit: rate {v['measured_rate_per_s']:.3g} 1/s",
        )
        ax.semilogy(
            a.series["fit_t"],
            np.abs(a.series["design_N122"]),
            "--",
            color="tab:orange",
            lw=1.5,
            label=f"design: rate {v['design_rate_per_s']:.3g} 1/s",
        )
    ax.set_ylabel("|T122 / T121| [-]")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3, which="both")
    figure_legend(fig)
    axes[0, 0].set_title(f"{rec.name}: Lyapunov function and step-2 decay")
    return fig


def fig_error_dynamics(a: Analysis) -> Figure:
    """PB: poles of the error dynamics and the measured step decay (run and E11).

    Parameters
    ----------
    a : Analysis
        The analysed run (a PB run: ``series['step']``, ``series['zero']`` and, when
        present, the counter-example's step and ``kTs``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (left: poles in the z-plane with the unit circle; right: |ξ| in cm
        against t in s).
    """
    rec = a.record
    fig, axes = new_figure(1, 2, height=3.6, width=9.0)
    ax = axes[0, 0]
    w = np.linspace(0, 2 * math.pi, 300)
    ax.plot(np.cos(w), np.sin(w), color="0.5", lw=1)
    v = a.verdict("pb.error_dynamics").numbers
    poles = np.real(pb_error_system((v["k_1"], v["k_2"]), rec.scenario.pb.Ts).poles())
    ax.plot(
        poles,
        0 * poles,
        "x",
        color="tab:blue",
        ms=10,
        mew=2,
        label=f"poles, k·Ts = {v['kTs_1']:g}",
    )
    zd = a.series["zero"]
    eig = zd["eigenvalue"][zd["moving"]]
    if eig.size:
        ax.plot(
            [eig.min(), eig.max()],
            [0.08, 0.08],
            color="tab:green",
            lw=4,
            label="zero dynamics (moving)",
        )
    step_bad = a.series.get("counterexample", {}).get("step")
    if step_bad is not None:
        kb = a.details["counterexample"]["config"]["kTs"]
        ax.plot(
            [1 - kb],
            [0],
            "x",
            color="tab:red",
            ms=10,
            mew=2,
            label=f"pole, k·Ts = {kb:g} (E11)",
        )
    ax.set_aspect("equal")
    ax.set_xlim(-1.35, 1.35)
    ax.set_ylim(-1.2, 1.2)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="upper left")
    ax.set_title("discrete eigenvalues (python-control)", fontsize=10)
    ax = axes[0, 1]
    for step, color, name in (
        (a.series["step"], "tab:blue", f"k·Ts = {v['kTs_1']:g}"),
        (step_bad, "tab:red", "k·Ts = 2.1"),
    ):
        if step is None:
            continue
        err = np.hypot(*step["error"].T) * 100
        pred = np.hypot(*step["predicted"].T) * 100
        ax.semilogy(step["t"], err, "o", color=color, ms=5, label=f"measured, {name}")
        ax.semilogy(step["t"], pred, "-", color=color, lw=1, label="python-control")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|ξ| [cm]")
    ax.grid(alpha=0.3, which="both")
    add_legend(ax, loc="lower left")
    ax.set_title("step experiment on the true plant", fontsize=10)
    fig.suptitle(f"{rec.name}: error dynamics of law (13)")
    return fig


def fig_counterexample(a: Analysis) -> Figure:
    """IB, erratum E2: D21 printed vs corrected, both with phi1_hat = phi1.

    Parameters
    ----------
    a : Analysis
        The analysed run (an IB run: ``series['counterexample']`` (the runs with the
        corrected and the printed D21) and
        ``details['counterexample']['config']['phi1_deg']`` (degrees)).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (left: paths, x and y in m; right: |s| (dimensionless) against t in
        s).
    """
    ce = a.series["counterexample"]
    runs = (
        (ce["corrected"], "black", "corrected D21"),
        (ce["record"], "tab:red", "printed D21 (E2)"),
    )
    fig, axes = new_figure(1, 2, height=3.8, width=9.5)
    ax = axes[0, 0]
    for r, color, name in runs:
        x = r.get("x")
        ax.plot(x[:, 0], x[:, 1], color=color, lw=1.4, label=name)
        ax.plot(*x[-1, :2], "o", color=color, mfc="none")
    ax.plot(0, 0, "*", color="tab:red", ms=12, label="target")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="lower right")
    ax = axes[0, 1]
    for r, color, name in runs:
        t = r.get("t")[: r.n]
        k0 = r.closed_loop_start()
        s = r.get("s")[k0:]
        ax.semilogy(
            t[k0:],
            np.maximum(np.hypot(*s.T), 1e-5),
            color=color,
            lw=1.2,
            label=f"|s|, {name}",
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|s| [-]")
    ax.grid(alpha=0.3, which="both")
    add_legend(ax, loc="upper left")
    phi1 = a.details["counterexample"]["config"]["phi1_deg"]
    fig.suptitle(
        f"{a.record.name}: law (7) with φ̂1 = φ1 = {phi1:.0f}°, D21 corrected vs printed"
    )
    return fig


def fig_polar(a: Analysis) -> Figure:
    """IB polar law: V on the true path, and the polar terms against their truth.

    Parameters
    ----------
    a : Analysis
        A polar-law run: ``series['polar_V']`` (nan outside the law's steps) and
        ``series['polar_true']`` (n, 3) true (rho, alpha, gamma); the measured ones
        are the run's ``outputs`` (rho, alpha) and ``s`` (phi2, gamma).

    Returns
    -------
    matplotlib.figure.Figure
        Three rows against t in s: V (dimensionless, log scale), rho (units of
        |C1|), alpha and gamma (deg).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    V, true = a.series["polar_V"], a.series["polar_true"]
    out, s = rec.get("outputs"), rec.get("s")
    run = np.isfinite(V)
    fig, axes = new_figure(3, sharex=True, height=2.2)
    ax = axes[0, 0]
    shade_phases(ax, rec)
    mark_events(ax, rec, label=True)
    ax.semilogy(t[run], np.maximum(V[run], 1e-9), color="black", lw=1.2,
                label="V on the true path")  # fmt: skip
    ax.set_ylabel("V [-]")
    ax.grid(alpha=0.3, which="both")
    rows = (
        (axes[1, 0], ((out[:, 0], true[:, 0], "ρ = |C2| / |C1|", 1.0),), "ρ [-]"),
        (
            axes[2, 0],
            (
                (out[:, 1], true[:, 1], "α", math.degrees(1.0)),
                (s[:, 1], true[:, 2], "γ", math.degrees(1.0)),
            ),
            "angle [deg]",
        ),
    )
    for ax, curves, unit in rows:
        shade_phases(ax, rec, label=False)
        for i, (est, tru, name, scale) in enumerate(curves):
            ax.plot(t[run], scale * est[run], ".", ms=3, color=COLORS[f"ch{i + 1}"],
                    label=f"{name} from the tensor")  # fmt: skip
            ax.plot(t[run], scale * tru[run], color=COLORS[f"ch{i + 1}"], lw=0.9,
                    alpha=0.6, label=f"{name} true")  # fmt: skip
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        add_legend(ax, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{rec.name}: the polar law (theory §13)")
    return fig
