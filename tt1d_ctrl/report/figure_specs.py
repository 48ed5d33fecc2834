"""The figures of the report: what each one shows, and where it goes.

:class:`FigureSpec` names a figure's file, its drawing function (from
:mod:`tt1d_ctrl.report.figures`, :mod:`tt1d_ctrl.report.figures_stability`,
:mod:`tt1d_ctrl.report.figures_estimation`, :mod:`tt1d_ctrl.report.figures_analysis`),
its caption, the schemes and the section it belongs to; :data:`FIGURES` lists them all,
in report order. :mod:`tt1d_ctrl.report.build` draws them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from matplotlib.figure import Figure

from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.report import figures as fr
from tt1d_ctrl.report import figures_analysis as fa
from tt1d_ctrl.report import figures_estimation as fe
from tt1d_ctrl.report import figures_stability as fs

__all__ = ["FIGURES", "FigureSpec"]


@dataclass(frozen=True, slots=True)
class FigureSpec:
    """A figure of the report: file name, drawing function, caption, where it goes."""

    file: str
    draw: Callable[[Analysis], Figure]
    caption: str
    schemes: tuple[str, ...]
    section: str
    needs: str | None = None  #: key of ``analysis.series`` it needs, if any


FIGURES = (
    FigureSpec(
        "basin.png",
        fa.fig_basin,
        "Basin of attraction over a grid of starts (x in [-1.5, 1.5] m, y in [-2.5, "
        "-1] m, five headings), ideal sensor: each start coloured by its outcome; "
        "image-based: the polar law (theory §13) and the paper's sliding mode.",
        ("ib", "pb"),
        "basin",
        needs="basin",
    ),
    FigureSpec(
        "paths.png",
        fr.fig_paths,
        "Path of the camera, true (black), with the robot drawn at nine instants "
        "(paper Fig. 3(a), 5(a)), and the odometry-only dead reckoning (green, "
        "dotted, eq. (2) from the start the robot is given). PB also: the EKF "
        "estimate (blue, dashed) and the reference (orange, wide); where they "
        "overlap they agree to millimetres. IB has no position reference: its "
        "references are in the space of ξ.",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "monte_carlo.png",
        fa.fig_monte_carlo,
        "The same scenario over seeded noise draws: final positions against the "
        "tolerance (x: outside over the last second), and the share of runs whose "
        "worst distance over the last second is within d.",
        ("ib", "pb"),
        "run",
        "monte_carlo",
    ),
    FigureSpec(
        "velocities.png",
        fr.fig_velocities,
        "Executed velocities, held between updates; background: phases (IB) "
        "or steps without a determined tensor (PB) (Fig. 3(b), 5(c)).",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "outputs.png",
        fr.fig_outputs,
        "Controlled outputs (coloured) against their references (orange) and "
        "their true values (black) (Fig. 3(c), 5(b)).",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "tensor.png",
        fr.fig_tensor,
        "The eight normalised tensor elements: estimated each step (dots; × "
        "where the estimate is undetermined, theory §8) and true (dashed) "
        "(Fig. 4(b)-(c), 6(b)).",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "image_points.png",
        fr.fig_image_points,
        "Motion of the image points: initial ·, target o, final + (Fig. 4(a), "
        "6(a)). Angle: the bearing; radius: the elevation (display only).",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "surfaces.png",
        fs.fig_surfaces,
        "Sliding surfaces with the quasi-sliding band ±δ, and |det D| with "
        "the commutation threshold and instant.",
        ("ib",),
        "stability",
        "V_band",  # the sliding-mode law's (not the polar law's)
    ),
    FigureSpec(
        "stability.png",
        fs.fig_stability,
        "V = ½ sᵀs against V_band, and |T122| in step 2 with the fitted and "
        "the designed exponential decay.",
        ("ib",),
        "stability",
        "V_band",
    ),
    FigureSpec(
        "polar.png",
        fs.fig_polar,
        "The polar law's Lyapunov function V on the true path (log scale), and its "
        "terms from the tensor against their true values: ρ, α and γ.",
        ("ib",),
        "stability",
        "polar_law",
    ),
    FigureSpec(
        "error_dynamics.png",
        fs.fig_error_dynamics,
        "Discrete eigenvalues of the error dynamics (python-control) with the "
        "zero-dynamics range, and the step experiment on the true plant.",
        ("pb",),
        "stability",
    ),
    FigureSpec(
        "ekf.png",
        fe.fig_ekf,
        "EKF estimation errors against the true pose, with ±3σ bounds, scaled to "
        "the errors once the filter has measured (the prior's band runs off the "
        "axes).",
        ("pb",),
        "estimation",
    ),
    FigureSpec(
        "nees.png",
        fe.fig_nees,
        "NEES with its 95% χ² band (3 dof), per sample and for the mean.",
        ("pb",),
        "estimation",
    ),
    FigureSpec(
        "observability.png",
        fe.fig_observability,
        "Rank, smallest singular value and condition number of [H; HF; HF²] "
        "along the true path (normalised and metric H) of the PB filter's model.",
        ("pb",),
        "observability",
    ),
    FigureSpec(
        "chattering.png",
        fa.fig_chattering,
        "ω for each switching function at 10 Hz, and its periodogram.",
        ("ib",),
        "chattering",
        needs="chattering",
    ),
    FigureSpec(
        "counterexample.png",
        fs.fig_counterexample,
        "The scenario with φ̂1 = φ1: the corrected D21 converges, the printed D21 of "
        "eq. (6) (erratum E2) does not.",
        ("ib",),
        "counterexample",
        needs="counterexample",
    ),
)
