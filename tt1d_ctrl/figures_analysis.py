"""Figures of the analysis: surfaces, stability, EKF, observability, chattering.

Same conventions as :mod:`tt1d_ctrl.figures` (colours, units, no pyplot).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from tt1d_ctrl.analysis import Analysis
from tt1d_ctrl.chattering import CUTOFF_HZ, VARIANTS
from tt1d_ctrl.conventions import I122, wrap_angle
from tt1d_ctrl.figures import (
    COLORS,
    add_legend,
    figure_legend,
    mark_events,
    new_figure,
    shade_phases,
)
from tt1d_ctrl.stability_pb import pb_error_system

__all__ = [
    "fig_chattering",
    "fig_counterexample",
    "fig_ekf",
    "fig_error_dynamics",
    "fig_monte_carlo",
    "fig_nees",
    "fig_observability",
    "fig_stability",
    "fig_surfaces",
]

VARIANT_COLORS = {
    "sign": "tab:red",
    "saturation": "tab:blue",
    "super_twisting": "tab:green",
}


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
    figure_legend(fig)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{rec.name}: EKF estimation error (true pose as reference)")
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


def fig_monte_carlo(a: Analysis) -> Figure:
    """Final poses of the Monte Carlo runs, and the distribution of their errors.

    Parameters
    ----------
    a : Analysis
        The analysed run, with ``series['monte_carlo']`` (the results of
        :func:`tt1d_ctrl.monte_carlo.noise_monte_carlo`) and its verdict.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: final positions in cm with the tolerance circle (left); the
        empirical distribution of the final distance in cm, with the tolerance and
        the required share (right).
    """
    rec = a.record
    results = [r for r in a.series["monte_carlo"] if "error" not in r]
    numbers = a.verdict("run.monte_carlo").numbers
    tol_cm = 100.0 * rec.scenario.tolerances.position
    xy = np.array([r["final_pose"][:2] for r in results]).reshape(-1, 2) * 100.0
    inside = np.array([bool(r["converged"]) for r in results], dtype=bool)
    fig, axes = new_figure(1, 2, height=3.6)
    ax = axes[0, 0]
    circle = np.linspace(0.0, 2.0 * np.pi, 200)
    ax.plot(tol_cm * np.cos(circle), tol_cm * np.sin(circle), "k--", lw=1,
            label=f"tolerance {tol_cm:g} cm")  # fmt: skip
    ax.plot(*xy[inside].T, ".", color="tab:blue", ms=5, label="within")
    ax.plot(*xy[~inside].T, "x", color="tab:red", ms=6, label="outside")
    ax.plot(0.0, 0.0, "+", color="black", ms=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("final x [cm]")
    ax.set_ylabel("final y [cm]")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="upper left")
    ax.set_title("final positions (target +)")
    ax = axes[0, 1]
    d = np.sort(np.hypot(xy[:, 0], xy[:, 1]))
    share = np.arange(1, d.size + 1) / max(1, len(a.series["monte_carlo"]))
    ax.step(d, share, where="post", color="tab:blue", label="runs ending within d")
    ax.axvline(tol_cm, color="black", ls="--", lw=1, label="tolerance")
    ax.axhline(numbers["required_share"], color="tab:orange", ls=":", lw=1.2,
               label=f"required {100 * numbers['required_share']:g} %")  # fmt: skip
    ax.set_xlabel("final distance d [cm]")
    ax.set_ylabel("share of runs [-]")
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    add_legend(ax, loc="lower right")
    ax.set_title(
        f"{numbers['within']} of {numbers['runs']} within "
        f"(noise {numbers['noise_deg']:g} deg)"
    )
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
    psd.axvline(CUTOFF_HZ, color="0.3", ls=":", label=f"{CUTOFF_HZ:g} Hz cut-off")
    psd.set_xlabel("f [Hz]")
    psd.set_ylabel("PSD of ω [(rad/s)²/Hz]")
    psd.set_xlim(0, 5)  # the Nyquist frequency of the 10 Hz command
    psd.grid(alpha=0.3, which="both")
    add_legend(psd, loc="upper right")
    fig.suptitle(f"{rec.name}: chattering of ω by switching function (10 Hz)")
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
