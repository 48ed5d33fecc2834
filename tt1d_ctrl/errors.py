"""Exceptions raised by the package."""

from __future__ import annotations

__all__ = ["DegenerateGeometryError", "TrackingLostError"]


class DegenerateGeometryError(ValueError):
    """The geometry does not determine the requested quantity.

    Raised for too few bearing triplets, a null space of dimension above one (camera 2
    at camera 1, camera 2 at the target position), a vanishing normalising element,
    or a singular matrix, instead of returning NaN.
    """


class TrackingLostError(RuntimeError):
    """Too few feature tracks survive to estimate the tensor."""
