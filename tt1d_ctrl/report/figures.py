"""Figures of a run: paths, commands, outputs, tensor, image points (paper Fig. 3-6).

Every figure is a function ``fig_<name>(analysis) -> matplotlib.figure.Figure``
built without pyplot (no global state, no interactive backend: the Agg canvas that
``Figure.savefig`` uses). Colours, units, legends and the shading of phases are the
shared style of :mod:`tt1d_ctrl.report.figure_style`, whose helpers are re-exported
here.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from numpy.typing import NDArray

from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.conventions import TENSOR_LABELS, bearings, rotation
from tt1d_ctrl.report.figure_style import (
    COLORS,
    add_legend,
    figure_legend,
    mark_events,
    new_figure,
    save_figure,
    shade_phases,
)
from tt1d_ctrl.sim.robot import dead_reckoning
from tt1d_ctrl.sim.run_record import RunRecord
from tt1d_ctrl.sim.simulation import prior_of_start

__all__ = [
    "COLORS",
    "add_legend",
    "fig_image_points",
    "fig_outputs",
    "fig_paths",
    "fig_tensor",
    "fig_velocities",
    "figure_legend",
    "mark_events",
    "new_figure",
    "odometry",
    "save_figure",
    "shade_phases",
]

Array = NDArray[np.float64]


def odometry(rec: RunRecord) -> Array:
    """Dead reckoning: eq. (2) integrated from the stated start with the commands.

    Start: the PB filter's prior of the start
    (:func:`~tt1d_ctrl.sim.simulation.prior_of_start`: stated, or drawn with the
    seed), the IB robot's nominal start ``robot.x0``.

    Parameters
    ----------
    rec : RunRecord
        The run; its commands ``u`` (n, 2) (m/s, rad/s), held for ``rec.period`` s.

    Returns
    -------
    ndarray, shape (n + 1, 3)
        Poses ``(x, y, phi)`` (m, m, rad), the start first.
    """
    sc = rec.scenario
    x0 = prior_of_start(sc) if rec.scheme == "pb" else np.asarray(sc.robot.x0)
    return dead_reckoning(rec.get("u")[: rec.n], rec.period, sc.robot.ell, x0)


def _robot(ax: Axes, pose: Array, size: float, color: str, label: str | None) -> None:
    """A triangle at ``pose`` pointing along the heading (-sin phi, cos phi)."""
    q = np.array([[0.0, size], [0.45 * size, -0.5 * size], [-0.45 * size, -0.5 * size]])
    pts = pose[:2] + q @ rotation(pose[2]).T
    ax.add_patch(Polygon(pts, closed=True, fc="none", ec=color, lw=1, label=label))


def fig_paths(a: Analysis) -> Figure:
    """Paths: true, estimated, odometry, reference; the robot drawn at intervals.

    Parameters
    ----------
    a : Analysis
        The analysed run (true poses ``x``; PB also the estimate ``x_hat`` and the
        references ``refs``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one axes, x and y in metres, equal aspect).
    """
    rec = a.record
    x = rec.get("x")
    fig, axes = new_figure(1, height=5.2, width=6.8)
    ax = axes[0, 0]
    if rec.scheme == "pb":  # wide and light underneath: the lines on it stay visible
        refs = rec.get("refs")
        ax.plot(
            refs[:, 0],
            refs[:, 1],
            color=COLORS["reference"],
            lw=6,
            alpha=0.35,
            solid_capstyle="round",
            label="reference path",
        )
    ax.plot(x[:, 0], x[:, 1], color=COLORS["true"], lw=1.6, label="true path")
    odo = odometry(rec)
    ax.plot(
        odo[:, 0],
        odo[:, 1],
        color=COLORS["odometry"],
        ls=":",
        lw=1.6,
        label="odometry only (dead reckoning, eq. (2))",
    )
    if rec.scheme == "pb":
        xh = rec.get("x_hat")
        ax.plot(
            xh[:, 0],
            xh[:, 1],
            color=COLORS["estimate"],
            ls="--",
            lw=1.2,
            label="EKF estimate",
        )
    span = float(np.ptp(x[:, :2], axis=0).max()) or 1.0
    size = 0.045 * span
    for j, k in enumerate(np.linspace(0, rec.n, 9).round().astype(int)):
        _robot(ax, x[k], size, COLORS["robot"], "robot (true pose)" if j == 0 else None)
    c1 = rec.camera1
    ax.plot(*c1[:2], "s", color=COLORS["ch3"], ms=7, mfc="none", label="camera 1")
    ax.plot(0, 0, "*", color=COLORS["ch2"], ms=12, label="target (camera 3)")
    _robot(ax, np.zeros(3), size, COLORS["ch2"], None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    add_legend(ax, loc="lower right")
    ax.set_title(f"{rec.name}: paths ({rec.scheme.upper()})")
    return fig


def fig_velocities(a: Analysis) -> Figure:
    """Commands executed by the robot, with the phases and limits.

    Parameters
    ----------
    a : Analysis
        The analysed run (commands ``u`` and the robot's limits ``v_max``,
        ``omega_max``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two rows: v in m/s and ω in rad/s against t in s).
    """
    rec = a.record
    t, u = rec.get("t")[: rec.n], rec.get("u")
    fig, axes = new_figure(2, sharex=True)
    limits = (rec.scenario.robot.v_max, rec.scenario.robot.omega_max)
    labels = ("v [m/s]", "ω [rad/s]")
    for i, ax in enumerate(axes[:, 0]):
        shade_phases(ax, rec, label=i == 0)
        mark_events(ax, rec, label=i == 0)
        ax.step(
            t,
            u[:, i],
            where="post",
            color=COLORS[f"ch{i + 1}"],
            lw=1.2,
            label="executed command" if i == 0 else None,
        )
        for sgn in (-1, 1):
            ax.axhline(
                sgn * limits[i],
                color="0.5",
                ls=":",
                lw=1,
                label="limit" if i == 0 and sgn > 0 else None,
            )
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    figure_legend(fig)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{rec.name}: velocities (held {rec.period:g} s)")
    return fig


def fig_outputs(a: Analysis) -> Figure:
    """Controlled outputs against their references (IB: xi; PB: position).

    Parameters
    ----------
    a : Analysis
        The analysed run (``outputs``, ``refs``; true values from ``series['xi_true']``
        (IB) or ``x`` (PB)).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two rows against t in s: ξ1, ξ2 (dimensionless) or x, y in metres).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    out, refs = rec.get("outputs"), rec.get("refs")
    fig, axes = new_figure(2, sharex=True)
    if rec.scheme == "ib" and "polar_true" in a.series:  # the polar law, theory §13
        names = ("ρ = |C2| / |C1|, from the tensor", "α, bearing of the target")
        true = a.series["polar_true"][:, :2]
        units = ("ρ [-]", "α [rad]")
    elif rec.scheme == "ib":
        names = ("ξ1 = T112 + T121, measured", "ξ2 = T212 + T221, measured")
        true = a.series["xi_true"]
        units = ("ξ1 [-]", "ξ2 [-]")
    else:
        names = ("x̂, EKF estimate", "ŷ, EKF estimate")
        true = rec.get("x")[: rec.n, :2]
        units = ("x [m]", "y [m]")
    k0 = rec.closed_loop_start() if rec.scheme == "ib" else 0
    for i, ax in enumerate(axes[:, 0]):
        shade_phases(ax, rec, label=i == 0)
        mark_events(ax, rec)
        ax.plot(
            t[k0:],
            out[k0:, i],
            color=COLORS[f"ch{i + 1}"],
            lw=1.3,
            label=names[i],
        )
        ax.plot(
            t[k0:],
            refs[k0:, i],
            color=COLORS["reference"],
            ls="--",
            lw=1.3,
            label="reference",
        )
        ax.plot(
            t, true[:, i], color=COLORS["true"], lw=0.8, alpha=0.7, label="true value"
        )
        ax.set_ylabel(units[i])
        ax.grid(alpha=0.3)
        add_legend(ax, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(f"{rec.name}: controlled outputs and references")
    return fig


def fig_tensor(a: Analysis) -> Figure:
    """The eight normalised tensor elements: estimated (markers) and true (lines).

    Parameters
    ----------
    a : Analysis
        The analysed run (estimates ``N`` (n, 8), ``determined``, and
        ``series['N_true']`` (n, 8)).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two rows of four elements, dimensionless, against t in s).
    """
    rec = a.record
    t = rec.get("t")[: rec.n]
    N, N_true = rec.get("N"), a.series["N_true"]
    det = rec.get("determined").astype(bool)
    fig, axes = new_figure(2, sharex=True, height=2.8)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for row, ax in enumerate(axes[:, 0]):
        cols = slice(4 * row, 4 * row + 4)
        shown = N_true[:, cols]  # the axis spans the truth (else the estimates)
        shown = shown[np.isfinite(shown)]
        if not shown.size:  # no true tensor (camera 1 at the target): the estimates
            shown = N[det, cols][np.isfinite(N[det, cols])]
        lo, hi = (shown.min(), shown.max()) if shown.size else (-1.0, 1.0)
        pad = 0.25 * (hi - lo) + 0.1
        for j in range(4):
            i = 4 * row + j
            c = colors[j]
            name = f"N{TENSOR_LABELS[i][1:]}"
            ax.plot(t, N_true[:, i], color=c, lw=1.0, ls="--", alpha=0.8)
            ax.plot(t[det], N[det, i], ".", color=c, ms=3.5, label=name)
            ax.plot(
                t[~det],
                np.clip(N[~det, i], lo - pad, hi + pad),
                "x",
                color=c,
                ms=3,
                alpha=0.35,
            )
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel("T_ijk / T121 [-]")
        ax.grid(alpha=0.3)
        add_legend(ax, loc="upper left", ncol=4)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(
        f"{rec.name}: normalised tensor (dots: determined estimate, ×: undetermined, "
        "clipped; dashed: true)",
        fontsize=9,
    )
    return fig


def _image(pose: Array, landmarks: Array) -> Array:
    """Image points of a camera looking up: angle = bearing, radius from elevation.

    Bearing theta (0 ahead, positive to the right) gives the direction
    ``(sin theta, cos theta)``; the radius ``1 - 2 elevation / pi`` puts high
    points near the centre, as a hypercatadioptric image does. Display only.
    """
    th = bearings(pose, landmarks)
    d = np.hypot(*(landmarks[:, :2] - pose[:2]).T)
    r = 1.0 - 2.0 * np.arctan2(landmarks[:, 2], d) / math.pi
    return np.column_stack((r * np.sin(th), r * np.cos(th)))


def fig_image_points(a: Analysis) -> Figure:
    """Image point motion: initial '·', target 'o' and final '+' (paper Fig. 4a).

    Parameters
    ----------
    a : Analysis
        The analysed run (true poses ``x`` and the ``landmarks`` (m, 3) in metres).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one axes, dimensionless image coordinates in the unit disc).
    """
    rec = a.record
    x, pts = rec.get("x"), rec.get("landmarks")
    tracks = np.array([_image(x[k], pts) for k in range(rec.n + 1)])
    fig, axes = new_figure(1, height=5.6, width=6.2)
    ax = axes[0, 0]
    circle = np.linspace(0, 2 * math.pi, 200)
    ax.plot(np.cos(circle), np.sin(circle), color="0.6", lw=0.8)
    for j in range(pts.shape[0]):
        ax.plot(tracks[:, j, 0], tracks[:, j, 1], color="tab:blue", lw=0.6, alpha=0.5)
    target = _image(np.zeros(3), pts)
    ax.plot(*tracks[0].T, ".", color="black", ms=5, label="initial")
    ax.plot(*target.T, "o", mfc="none", color="tab:red", ms=7, label="target")
    ax.plot(*tracks[-1].T, "+", color="tab:green", ms=7, label="final")
    ax.set_aspect("equal")
    ax.set_xlabel("image u [-] (right of the heading)")
    ax.set_ylabel("image v [-] (ahead)")
    ax.set_title(
        f"{rec.name}: motion of the image points (bearing = angle, elevation = radius)",
        fontsize=9,
    )
    add_legend(ax, loc="upper right")
    return fig
