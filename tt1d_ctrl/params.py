"""Parameter fields: a component's dataclass declares its TOML keys, units, bounds.

A component (the robot, a sensor, a law, the filter's settings) owns a frozen
dataclass whose fields carry, as metadata, the key they have in a scenario file (with
its unit in its name: ``tau_s``, ``noise_deg``), the scale from that unit to SI
(degrees to radians), and the bounds the value must respect. :func:`key` and
:func:`pose_key` build that metadata; :func:`to_si` converts a TOML value through it
and :func:`check_fields` re-checks a built dataclass (values in SI units). Every error
is a one-line ``ValueError`` naming the key (``robot.x0``) and what is expected.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

__all__ = ["DEG", "check_fields", "key", "number", "pose_key", "to_si"]

#: One degree in radians: the scale of every ``*_deg`` key.
DEG = math.pi / 180.0


def key(
    name: str, unit: str | None = None, *, scale: float = 1.0, **check: Any
) -> dict[str, Any]:
    """Field metadata: the TOML key ``name``, its unit, its scale to SI and its checks.

    Parameters
    ----------
    name : str
        The key in the scenario file, unit suffix included (``"tau_s"``).
    unit : str, optional
        The unit shown in error messages (``"s"``, ``"[m, m]"``).
    scale : float
        Factor from the file's unit to SI (``DEG`` for degrees).
    **check
        Bounds and kinds: ``gt``, ``ge``, ``lt``; ``choices``; ``component``, a
        ``(kind, scheme)`` of :mod:`tt1d_ctrl.registry` whose names are the choices
        (``("laws", "ib")``, ``("filters", None)``); ``integer``, ``boolean``,
        ``text``, ``pose``, ``points``; ``length`` of a tuple.

    Returns
    -------
    dict
        The metadata for ``dataclasses.field(metadata=...)``.
    """
    return {"key": name, "unit": unit, "scale": scale, **check}


def pose_key(name: str, **check: Any) -> dict[str, Any]:
    """Field metadata of a pose ``[x_m, y_m, phi_deg]`` stored as (m, m, rad).

    Parameters
    ----------
    name : str
        The key in the scenario file.
    **check
        Bounds, as for :func:`key`.

    Returns
    -------
    dict
        The metadata for ``dataclasses.field(metadata=...)``.
    """
    return key(name, "[m, m, deg]", pose=True, **check)


def number(value: Any, where: str, meta: dict[str, Any]) -> float:
    """``value`` as a float within the bounds of ``meta``; ``ValueError`` at ``where``.

    Parameters
    ----------
    value : object
        The value read (an int or float, not a bool).
    where : str
        The key, named in the message (``"pb.k"``).
    meta : dict
        The field's metadata (:func:`key`): its unit and bounds.

    Returns
    -------
    float
        The value, unscaled.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        unit = f" in {meta['unit']}" if meta.get("unit") else ""
        raise ValueError(f"{where} = {value!r}: expected a number{unit}")
    if not math.isfinite(value):
        raise ValueError(f"{where} = {value}: expected a finite number")
    for op, bound, text in (
        ("gt", meta.get("gt"), ">"),
        ("ge", meta.get("ge"), ">="),
        ("lt", meta.get("lt"), "<"),
    ):
        if bound is None:
            continue
        ok = {"gt": value > bound, "ge": value >= bound, "lt": value < bound}[op]
        if not ok:
            raise ValueError(f"{where} = {value:.12g}: expected a value {text} {bound}")
    return float(value)


def to_si(value: Any, where: str, meta: dict[str, Any]) -> Any:
    """A TOML value converted through a field's metadata to SI, or ``ValueError``.

    Parameters
    ----------
    value : object
        The value as parsed from TOML (in the key's unit).
    where : str
        The key, named in the message.
    meta : dict
        The field's metadata (:func:`key`).

    Returns
    -------
    object
        The value in SI units and radians (a float, an int, a tuple, a str, a bool).
    """
    if meta.get("boolean"):
        if not isinstance(value, bool):
            raise ValueError(f"{where} = {value!r}: expected true or false")
        return value
    if meta.get("text"):
        if not isinstance(value, str):
            raise ValueError(f"{where} = {value!r}: expected a string")
        return value
    if "component" in meta:
        from tt1d_ctrl import registry

        kind, scheme = meta["component"]
        if not isinstance(value, str):
            raise ValueError(f"{where} = {value!r}: expected a name (a string)")
        try:
            if kind == "laws":
                registry.law_spec(value, scheme)
            else:
                registry.spec(kind, value)
        except ValueError as exc:
            raise ValueError(f"{where} = {value!r}: {exc}") from None
        return value
    if "choices" in meta:
        if value not in meta["choices"]:
            options = ", ".join(repr(c) for c in meta["choices"])
            raise ValueError(f"{where} = {value!r}: expected one of {options}")
        return value
    if meta.get("integer"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} = {value!r}: expected an integer")
        return int(number(value, where, meta))
    if meta.get("pose"):
        if not isinstance(value, list) or len(value) != 3:
            raise ValueError(f"{where} = {value!r}: expected [x_m, y_m, phi_deg]")
        nums = [number(v, where, meta) for v in value]
        return (nums[0], nums[1], nums[2] * DEG)
    if meta.get("points"):
        if not isinstance(value, list) or len(value) < 5:
            raise ValueError(f"{where}: expected a list of at least 5 [x_m, y_m, z_m]")
        pts = []
        for p in value:
            if not isinstance(p, list) or len(p) not in (2, 3):
                raise ValueError(f"{where}: each point must be [x_m, y_m] or [x, y, z]")
            nums = [number(v, where, {}) for v in p]
            pts.append((nums[0], nums[1], nums[2] if len(nums) == 3 else 1.0))
        return tuple(pts)
    if "length" in meta:
        n = meta["length"]
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = [value] * n
        if not isinstance(value, list) or len(value) != n:
            raise ValueError(f"{where} = {value!r}: expected {n} numbers")
        return tuple(number(v, where, meta) * meta["scale"] for v in value)
    return number(value, where, meta) * meta["scale"]


def check_fields(obj: Any, prefix: str) -> None:
    """Re-check every field of a table against its metadata (values in SI units).

    Parameters
    ----------
    obj : dataclass instance
        A table built in SI units (a component's parameters).
    prefix : str
        The table's name and a dot (``"robot."``), or ``""`` at the top level.

    Raises
    ------
    ValueError
        Naming the first key out of its bounds or of the wrong kind.
    """
    for f in fields(obj):
        meta, value = dict(f.metadata), getattr(obj, f.name)
        if "key" not in meta or value is None:
            continue
        where = f"{prefix}{meta['key']}"
        if any(k in meta for k in ("choices", "component", "boolean", "text")):
            to_si(value, where, meta)
        elif meta.get("integer"):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{where} = {value!r}: expected an integer")
            number(value, where, meta)
        elif meta.get("pose") and not (isinstance(value, tuple) and len(value) == 3):
            raise ValueError(
                f"{where} = {value!r}: expected a pose of 3 numbers (x, y, phi) in "
                "m, m, rad"
            )
        elif meta.get("points"):
            for p in value:
                for v in p:
                    number(v, where, {})
        elif isinstance(value, tuple):
            for v in value:
                number(v, where, meta)
        else:  # shown in the key's unit; every bound is 0 or on a unitless key
            number(value / meta["scale"], where, meta)
