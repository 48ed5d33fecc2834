"""Exceptions raised by the package."""

from __future__ import annotations

__all__ = ["DegenerateGeometryError", "DesignWarning", "TrackingLostError"]


class DegenerateGeometryError(ValueError):
    """The geometry does not determine the requested quantity.

    Raised for too few bearing triplets, a null space of dimension above one (camera 2
    at camera 1, camera 2 at the target position), a vanishing normalising element,
    or a singular matrix, instead of returning NaN.
    """


class TrackingLostError(RuntimeError):
    """Too few feature tracks survive to estimate the tensor."""


class DesignWarning(UserWarning):
    """A valid scenario outside its components' design (one line: what, and why).

    :func:`~tt1d_ctrl.sim.simulation.simulate` raises them before a run
    (:mod:`tt1d_ctrl.assembly.design`); the CLI prints them as ``warning:`` lines.
    """
