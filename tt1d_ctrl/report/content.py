"""What the report says: its figures, errata table and the blocks of each section.

Data (:data:`FIGURES`, :data:`ERRATA`) and the builders of the report's tables
(verdicts, chattering comparison, observability cases) as blocks of
:mod:`tt1d_ctrl.report.render`. :mod:`tt1d_ctrl.report.build` assembles them.
The data live in their own modules and are re-exported here: :class:`FigureSpec`
and :data:`FIGURES` in :mod:`tt1d_ctrl.report.figure_specs`, :data:`ERRATA` in
:mod:`tt1d_ctrl.report.errata`.
"""

from __future__ import annotations

import math
from typing import Any

from tt1d_ctrl.analysis.verdicts import Analysis
from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.contracts import resolve
from tt1d_ctrl.report.errata import ERRATA
from tt1d_ctrl.report.figure_specs import FIGURES, FigureSpec
from tt1d_ctrl.report.render import Block, Heading, Table, Text
from tt1d_ctrl.sim.run_record import Verdict, json_safe

__all__ = [
    "ERRATA",
    "FIGURES",
    "SECTIONS",
    "FigureSpec",
    "basin_blocks",
    "chattering_blocks",
    "fmt",
    "mark",
    "observability_blocks",
    "section_of",
    "verdict_blocks",
]

SECTIONS = (
    ("basin", "Basin of attraction"),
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
        Heading(3, f"{v.title}: {v.label}"),
        Text(f"**{v.label}** `{v.key}`. Criterion: {v.criterion}."),
        Table(("figure", "value"), rows),
    ]
    if v.detail:
        out.append(Text(v.detail))
    return out


def basin_blocks(a: Analysis) -> list[Block]:
    """The basin table: per law, the share of the grid's starts that converge.

    Parameters
    ----------
    a : Analysis
        The analysed run; uses ``details['basin']``
        (:func:`~tt1d_ctrl.campaigns.basin.basin_campaigns`), absent when not run.

    Returns
    -------
    list of Block
        A text (the grid, the sensor, where the rerun commands are) and the table of
        outcomes; nothing without a basin.
    """
    from tt1d_ctrl.campaigns.basin import BASIN_BOX
    from tt1d_ctrl.campaigns.summary import CAUSES

    rows = a.details.get("basin")
    if not rows:
        return []
    (x0, x1), (y0, y1), (h0, h1) = (BASIN_BOX[k] for k in ("x_m", "y_m", "phi_deg"))
    text = Text(
        f"{rows[0]['runs']} starts on a grid (x in [{x0:g}, {x1:g}] m, y in [{y0:g}, "
        f"{y1:g}] m, headings in [{h0:g}, {h1:g}] deg), ideal sensor, "
        f"{rows[0]['duration_s']:g} s each, judged like the run (the envelope over "
        "the last second). "
        "`analysis.json` keeps each start's outcome and the `tt1d simulate` command "
        "that reruns it."
    )
    table = Table(
        ("law", "converged", *CAUSES[1:]),
        tuple(
            (
                r["label"],
                f"{100 * r['share']:.1f} % ({r['outcomes']['converged']})",
                *(str(r["outcomes"][c]) for c in CAUSES[1:]),
            )
            for r in rows
        ),
    )
    return [text, table]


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
        ("v_total_variation_mps", "TV of v [m/s]"),
        ("omega_total_variation_radps", "TV of ω [rad/s]"),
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
        note = resolve(law_of(a.record.scenario).chattering_note)
        intro = ("" if note is None else note(a.record.scenario)) + intro
    return [Text(intro), Table(header, tuple(body))]


def observability_blocks(a: Analysis) -> list[Block]:
    """The table of theory §6 configurations and their computed ranks.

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
            "Configurations of theory §6, evaluated with the generated Jacobians "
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
