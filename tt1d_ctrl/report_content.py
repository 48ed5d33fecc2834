"""What the report says: its figures, errata table and the blocks of each section.

Data (:data:`FIGURES`, :data:`ERRATA`) and the builders of the report's tables
(verdicts, chattering comparison, observability cases) as blocks of
:mod:`tt1d_ctrl.report_render`. :mod:`tt1d_ctrl.report` assembles them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from matplotlib.figure import Figure

from tt1d_ctrl import figures as fr
from tt1d_ctrl import figures_analysis as fa
from tt1d_ctrl import figures_estimation as fe
from tt1d_ctrl import figures_stability as fs
from tt1d_ctrl.analysis import Analysis
from tt1d_ctrl.report_render import Block, Heading, Table, Text
from tt1d_ctrl.run_record import Verdict, json_safe

__all__ = [
    "ERRATA",
    "FIGURES",
    "SECTIONS",
    "FigureSpec",
    "chattering_blocks",
    "fmt",
    "mark",
    "observability_blocks",
    "section_of",
    "verdict_blocks",
]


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
        "paths.png",
        fr.fig_paths,
        "Paths: true (black), odometry-only dead reckoning (green, eq. (2) from "
        "the stated start), EKF estimate (blue) and reference (orange) for PB; "
        "the robot drawn at nine instants (paper Fig. 3(a), 5(a)). The IB "
        "references are in the space of ξ, not of positions.",
        ("ib", "pb"),
        "run",
    ),
    FigureSpec(
        "monte_carlo.png",
        fa.fig_monte_carlo,
        "The same scenario over seeded noise draws: final positions against the "
        "tolerance, and the share of runs ending within a distance.",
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
        "where the estimate is undetermined, SPEC §8) and true (dashed) "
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
    ),
    FigureSpec(
        "stability.png",
        fs.fig_stability,
        "V = ½ sᵀs against V_band, and |T122| in step 2 with the fitted and "
        "the designed exponential decay.",
        ("ib",),
        "stability",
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
        "EKF estimation errors against the true pose, with ±3σ bounds.",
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
        "along the true path (normalised and metric H).",
        ("ib", "pb"),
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

#: Errata of the paper (SPEC §11), with where this report checks each one.
ERRATA = (
    (
        "E1",
        "2nd calibration constraint T112+T121+T211+T222 = 0",
        "T112+T121+T211-T222 = 0 (the printed one fails for (4))",
        "derivations",
    ),
    ("E2", "(6) D21 = -sin φ1/T_N", "+sin φ1/T_N", "IB counter-example"),
    (
        "E3",
        "(6) for normalised elements, T121 constant",
        "exact only for a constant normaliser (D_A); current T121 gives D_B",
        "derivations",
    ),
    (
        "E4",
        "D singular when reaching the target",
        "det D = -ty2/T_N²: the whole line ty2 = 0; column 2 vanishes at x2 = y2 = 0",
        "ib.commutation",
    ),
    ("E5", "T^m_N not defined", "metric T121: a positive tuning constant", "scenario"),
    (
        "E6",
        "T122' = -T112 ω",
        "general ℓ: -(T112 + ℓ c1) ω; normalised form in SPEC §4",
        "ib.orientation_decay",
    ),
    (
        "E7",
        "(9) never singular",
        "needs cos φ2 ≠ 0 at the start of step 2, ty1 ≠ 0",
        "ib.orientation_decay",
    ),
    (
        "E8",
        "bearing convention not stated",
        "θ from the forward axis, positive clockwise; u = cam 1, v = cam 2, w = cam 3",
        "conventions",
    ),
    (
        "E9",
        "φ reference implicit",
        "φ counter-clockwise from +y; heading (-sin φ, cos φ)",
        "conventions",
    ),
    (
        "E10",
        "(11) full rank due to the cosines",
        "det H = -y1 cos φ1 cos φ2; normalised -ty1 y1 cos φ1/T121⁴",
        "obs.singular_cases",
    ),
    (
        "E11",
        "(13) stable iff k > 0",
        "discrete time: 0 < k Ts < 2",
        "pb.error_dynamics, PB counter-example",
    ),
    (
        "E12",
        "no problem with the short baseline",
        "at C2 = C3 the estimate has a 2-D null space; ξ and T122/T112 survive",
        "tensor figure",
    ),
    (
        "E13",
        "camera 1 = initial view",
        "the tensor is undetermined at C2 = C1",
        "bootstrap phase",
    ),
    ("E14", "ξ reused in (12)", "a different quantity (position error)", "—"),
    (
        "E15",
        "references not given",
        "cosine references; PB path x = x0 (y/y0)^p",
        "outputs figure",
    ),
)

SECTIONS = (
    ("stability", "Stability"),
    ("estimation", "Estimation"),
    ("observability", "Observability"),
    ("chattering", "Chattering"),
    ("counterexample", "Counter-example: the verdicts can fail"),
)
_PREFIX = {
    "run": "run",
    "ib": "stability",
    "pb": "stability",
    "obs": "observability",
    "chattering": "chattering",
    "counterexample": "counterexample",
}


def fmt(v: Any) -> str:
    """A number or structure in a table cell.

    Parameters
    ----------
    v : Any
        The value: None, bool, int, float, list or tuple, dict, or anything with a
        ``str``. Floats get four significant digits, non-finite ones and None a dash;
        sequences and dicts are formatted element by element.

    Returns
    -------
    str
        The cell text, in the value's own units.
    """
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(fmt(x) for x in v) + "]" if v else "none"
    if isinstance(v, dict):
        return "; ".join(f"{k}: {fmt(x)}" for k, x in v.items())
    return str(v)


def mark(passed: bool) -> str:
    """``**PASS**`` or ``**FAIL**``.

    Parameters
    ----------
    passed : bool
        Whether the verdict passed.

    Returns
    -------
    str
        ``"**PASS**"`` if ``passed``, else ``"**FAIL**"`` (Markdown bold).
    """
    return "**PASS**" if passed else "**FAIL**"


def section_of(v: Verdict) -> str:
    """The report section of a verdict (by its key).

    Parameters
    ----------
    v : Verdict
        The verdict; the prefix of its ``key`` before the first dot picks the section.

    Returns
    -------
    str
        A section key: ``"run"`` or one of the keys of :data:`SECTIONS`; unknown
        prefixes go to ``"stability"``.
    """
    if v.key == "pb.estimation":
        return "estimation"
    return _PREFIX.get(v.key.split(".")[0], "stability")


def verdict_blocks(v: Verdict) -> list[Block]:
    """A verdict in full: result, criterion, its numbers, interpretation.

    Parameters
    ----------
    v : Verdict
        The verdict to present.

    Returns
    -------
    list of Block
        A heading, the result with its criterion, a table of its numbers (in the
        units their names state) and, when the verdict has one, its detail text.
    """
    rows = tuple((k, fmt(x)) for k, x in json_safe(v.numbers).items())
    out: list[Block] = [
        Heading(3, f"{v.title}: {'PASS' if v.passed else 'FAIL'}"),
        Text(f"{mark(v.passed)} `{v.key}`. Criterion: {v.criterion}."),
        Table(("figure", "value"), rows),
    ]
    if v.detail:
        out.append(Text(v.detail))
    return out


def chattering_blocks(a: Analysis) -> list[Block]:
    """The chattering table (all variants for IB, the run's own row for PB).

    Parameters
    ----------
    a : Analysis
        The analysed run; uses ``details['chattering']`` (``rows`` of every variant,
        or the run's own ``run`` row, ``cutoff_hz`` and ``grid_hz`` in Hz).

    Returns
    -------
    list of Block
        An introductory text and the table: sign changes per second, total variation
        of v (m/s) and ω (rad/s), power share above the cut-off, and, when present,
        the final position (cm) and orientation (deg) errors.
    """
    ch = a.details["chattering"]
    cols = (
        ("v_sign_changes_per_s", "v sign changes /s"),
        ("omega_sign_changes_per_s", "ω sign changes /s"),
        ("v_total_variation", "TV of v [m/s]"),
        ("omega_total_variation", "TV of ω [rad/s]"),
        ("v_hf_share", f"v power > {ch['cutoff_hz']:g} Hz"),
        ("omega_hf_share", f"ω power > {ch['cutoff_hz']:g} Hz"),
    )
    rows = ch.get("rows") or [ch["run"]]
    header = ("variant", "rate [Hz]", "noise [deg]", *(c[1] for c in cols))
    extra = "position_error_cm" in rows[0]
    if extra:
        header += ("final error [cm]", "final φ error [deg]")
    worst: dict[tuple[float, float, str], float] = {}
    for r in rows:
        g = (r["rate_hz"], r["noise_deg"])
        for key, _ in cols:
            worst[(*g, key)] = max(worst.get((*g, key), -1.0), r[key])
    body = []
    for r in rows:
        g = (r["rate_hz"], r["noise_deg"])
        cells = [f"`{r['variant']}`", fmt(r["rate_hz"]), fmt(r["noise_deg"])]
        for key, _ in cols:
            c = fmt(float(r[key]))
            cells.append(
                f"**{c}**" if len(rows) > 1 and r[key] == worst[(*g, key)] else c
            )
        if extra:
            cells += [fmt(r["position_error_cm"]), fmt(r["orientation_error_deg"])]
        body.append(tuple(cells))
    intro = (
        "Over the closed-loop part of each run. Total variation (TV): sum of the "
        "absolute command increments. Power share: periodogram (scipy.signal) of the "
        f"held command resampled at {ch['grid_hz']:g} Hz."
    )
    if "rows" in ch:
        intro = (
            "The image-based scenario run with each switching function of laws (7) "
            "and (8), at the 10 Hz actuation limit and at 50 Hz, with the scenario's "
            "bearing noise and without. " + intro + " Bold: the largest value of its "
            "(rate, noise) group."
        )
    else:
        intro = (
            "This run's own figures (the switching functions are compared in the "
            "image-based report). " + intro
        )
    return [Text(intro), Table(header, tuple(body))]


def observability_blocks(a: Analysis) -> list[Block]:
    """The table of SPEC §6 configurations and their computed ranks.

    Parameters
    ----------
    a : Analysis
        The analysed run; uses ``details['observability']['singular_cases']``.

    Returns
    -------
    list of Block
        An introductory text and the table: expected and computed ranks of the
        normalised and the metric observability matrices, why, and the result.
    """
    rows = a.details["observability"]["singular_cases"]
    body = tuple(
        (
            r["name"],
            fmt(r["expected_rank"]),
            fmt(r["rank"]),
            fmt(r["expected_rank_metric"]),
            fmt(r["rank_metric"]),
            r["why"],
            mark(r["ok"]),
        )
        for r in rows
    )
    return [
        Text(
            "Configurations of SPEC §6, evaluated with the generated Jacobians "
            "(Ts = 0.5 s, ℓ = 0.1 m); '–': T121 = 0, normalisation undefined."
        ),
        Table(
            (
                "configuration",
                "expected rank (normalised)",
                "rank",
                "expected rank (metric)",
                "rank",
                "why",
                "result",
            ),
            body,
        ),
    ]
