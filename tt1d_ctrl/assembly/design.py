"""Where a scenario is outside its components' design: the lines said, and why.

A scenario can be valid (every rule holds) and still ask for what its law or filter
was not designed for: a start the law is not proven from, settings the selected law
does not read, a run shorter than the law's references. :func:`design_warnings`
gives those lines, the scenario's own and each component's
(:meth:`~tt1d_ctrl.contracts.Spec.design_warnings`); :func:`warn_design` raises them
as :class:`~tt1d_ctrl.errors.DesignWarning`, which :func:`~tt1d_ctrl.sim.simulation.
simulate` does before every run, so that the API, sweeps and the CLI all see them.
"""

from __future__ import annotations

import warnings
from dataclasses import fields
from typing import Any

from tt1d_ctrl.assembly.components import components_of, law_of
from tt1d_ctrl.errors import DesignWarning
from tt1d_ctrl.geometry.tensor import at_target

__all__ = ["design_warnings", "unused_settings", "warn_design"]


def unused_settings(sc: Any) -> list[str]:
    """The keys of the scheme's table, set away from their defaults, its law ignores.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    list of str
        Their scenario keys (``"ib.switching"``); empty for PB, whose table every
        law reads.
    """
    if sc.scheme != "ib":
        return []
    table = sc.ib
    reads = set(law_of(sc).reads)
    default = type(table)()
    return [
        f"ib.{f.metadata['key']}"
        for f in fields(table)
        if f.name not in reads and getattr(table, f.name) != getattr(default, f.name)
    ]


def _scenario_warnings(sc: Any) -> list[str]:
    """The lines on the scenario itself: its duration, offset and camera 1."""
    out = []
    n = sc.steps
    if n * sc.period - sc.duration > 1e-9 * max(1.0, sc.duration):  # rounded up
        out.append(
            f"duration_s = {sc.duration:.12g} s is not a whole number of control "
            f"periods of {sc.period:g} s: the run takes {n} steps "
            f"({n * sc.period:g} s)"
        )
    if sc.robot.ell < 0:
        out.append(
            f"robot.ell_m = {sc.robot.ell:g} < 0 puts the camera behind the axle: the "
            "heading dynamics under law (13) are then unstable (pb.zero_dynamics), "
            "and the robot tends to arrive turned round"
        )
    return out


def _camera1_warning(sc: Any) -> list[str]:
    """Camera 1 at the target: every tensor is degenerate."""
    if not at_target(sc.camera1()):
        return []
    lasts = sc.steps * sc.period
    if sc.scheme == "pb":
        ends = "the filter never updates (it only predicts)"
    elif lasts >= sc.ib.tau:
        ends = f"the run stops undetermined at tau = {sc.ib.tau:g} s"
    else:
        ends = "the loop never closes"
    return [
        "camera 1 is at the target position: views 1 and 3 share their centre, so "
        f"every tensor is degenerate (camera1_at_target) and {ends}; start, or "
        "place camera 1 (scene.camera1_pose), away from the target"
    ]


def design_warnings(sc: Any) -> list[str]:
    """Every line on where the scenario is outside its components' design.

    Parameters
    ----------
    sc : Scenario
        The scenario (valid).

    Returns
    -------
    list of str
        One line each, in the order said: the scenario's, then its law's unread
        settings, then its components' own.
    """
    out = _scenario_warnings(sc)
    specs = components_of(sc)
    component = [line for spec in specs for line in spec.design_warnings(sc)]
    if sc.scheme == "pb":  # the law's reference ends before camera 1's warning
        out += component + _camera1_warning(sc)
        return out
    out += _camera1_warning(sc)
    unused = unused_settings(sc)
    if unused:
        out.append(
            f"{', '.join(unused)} {'has' if len(unused) == 1 else 'have'} no effect "
            f"under ib.law = {sc.ib.law!r} (the other law's)"
        )
    return out + component


def warn_design(sc: Any, stacklevel: int = 2) -> list[str]:
    """Raise each of :func:`design_warnings` as a :class:`DesignWarning`.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    stacklevel : int
        As :func:`warnings.warn` (the caller's caller by default).

    Returns
    -------
    list of str
        The lines raised.
    """
    lines = design_warnings(sc)
    for line in lines:
        warnings.warn(line, DesignWarning, stacklevel=stacklevel + 1)
    return lines
