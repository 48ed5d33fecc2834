"""Reading and validating scenarios: TOML keys with units to SI dataclasses.

The dataclasses live in :mod:`tt1d_ctrl.sim.scenario` with their keys, units and bounds
as field metadata; this module turns parsed TOML (or a run folder's
``scenario.json``) into them, and checks values and cross-field rules. Every error is
a one-line ``ValueError`` naming the key (``robot.x0``) and what is expected.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from tt1d_ctrl.sim.scenario import _DEG, _TABLES, Scenario

__all__ = ["load_scenario", "parse_scenario", "scenario_from_dict", "validate"]


def _number(value: Any, where: str, meta: dict[str, Any]) -> float:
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
            raise ValueError(f"{where} = {value}: expected a value {text} {bound}")
    return float(value)


def _convert(value: Any, where: str, meta: dict[str, Any]) -> Any:
    if meta.get("boolean"):
        if not isinstance(value, bool):
            raise ValueError(f"{where} = {value!r}: expected true or false")
        return value
    if meta.get("text"):
        if not isinstance(value, str):
            raise ValueError(f"{where} = {value!r}: expected a string")
        return value
    if "choices" in meta:
        if value not in meta["choices"]:
            options = ", ".join(repr(c) for c in meta["choices"])
            raise ValueError(f"{where} = {value!r}: expected one of {options}")
        return value
    if meta.get("integer"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} = {value!r}: expected an integer")
        return int(_number(value, where, meta))
    if meta.get("pose"):
        if not isinstance(value, list) or len(value) != 3:
            raise ValueError(f"{where} = {value!r}: expected [x_m, y_m, phi_deg]")
        nums = [_number(v, where, meta) for v in value]
        return (nums[0], nums[1], nums[2] * _DEG)
    if meta.get("points"):
        if not isinstance(value, list) or len(value) < 5:
            raise ValueError(f"{where}: expected a list of at least 5 [x_m, y_m, z_m]")
        pts = []
        for p in value:
            if not isinstance(p, list) or len(p) not in (2, 3):
                raise ValueError(f"{where}: each point must be [x_m, y_m] or [x, y, z]")
            nums = [_number(v, where, {}) for v in p]
            pts.append((nums[0], nums[1], nums[2] if len(nums) == 3 else 1.0))
        return tuple(pts)
    if "length" in meta:
        n = meta["length"]
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = [value] * n
        if not isinstance(value, list) or len(value) != n:
            raise ValueError(f"{where} = {value!r}: expected {n} numbers")
        return tuple(_number(v, where, meta) * meta["scale"] for v in value)
    return _number(value, where, meta) * meta["scale"]


def _build(cls: type, table: dict[str, Any], prefix: str) -> Any:
    meta = {f.metadata["key"]: f for f in fields(cls) if "key" in f.metadata}
    nested = {
        name: f
        for name, f in _TABLES.items()
        if any(x.name == name for x in fields(cls))
    }
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        where = f"{prefix}{key}"
        if key in nested:
            if not isinstance(value, dict):
                raise ValueError(f"{where} = {value!r}: expected a table [{key}]")
            kwargs[key] = _build(nested[key], value, f"{key}.")
        elif key in meta:
            f = meta[key]
            kwargs[f.name] = _convert(value, where, dict(f.metadata))
        else:
            expected = sorted([*meta, *nested])
            raise ValueError(
                f"unknown key {where!r}; expected one of {', '.join(expected)}"
            )
    for f in fields(cls):
        no_default = f.default is MISSING and f.default_factory is MISSING
        if f.name not in kwargs and no_default:
            key = f.metadata.get("key", f.name)
            raise ValueError(f"missing key {prefix}{key!s}")
    return cls(**kwargs)


def _check_values(obj: Any, prefix: str) -> None:
    """Re-check every field of a table against its metadata (values in SI units)."""
    for f in fields(obj):
        meta, value = dict(f.metadata), getattr(obj, f.name)
        if "key" not in meta or value is None:
            continue
        where = f"{prefix}{meta['key']}"
        if "choices" in meta or meta.get("boolean") or meta.get("text"):
            _convert(value, where, meta)
        elif meta.get("integer"):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{where} = {value!r}: expected an integer")
            _number(value, where, meta)
        elif meta.get("points"):
            for p in value:
                for v in p:
                    _number(v, where, {})
        elif isinstance(value, tuple):
            for v in value:
                _number(v, where, meta)
        else:  # shown in the key's unit; every bound is 0 or on a unitless key
            _number(value / meta["scale"], where, meta)


def validate(sc: Scenario) -> Scenario:
    """Check a scenario's values and cross-field rules; return it or raise.

    Parameters
    ----------
    sc : Scenario
        The scenario to check (SI units, radians).

    Returns
    -------
    Scenario
        ``sc`` itself, unchanged.

    Raises
    ------
    ValueError
        Naming the key (``pb.k``) and what is expected.
    """
    for name in _TABLES:
        _check_values(getattr(sc, name), f"{name}.")
    _check_values(sc, "")
    if sc.scene.height[0] > sc.scene.height[1]:
        raise ValueError("scene.height_m = [low, high]: low must not exceed high")
    if abs(sc.ib.bootstrap_v) > sc.robot.v_max:
        raise ValueError(
            f"ib.bootstrap_v_mps = {sc.ib.bootstrap_v}: must not exceed "
            f"robot.v_max_mps = {sc.robot.v_max}"
        )
    prior = sc.pb.prior_pose if sc.pb.prior_pose is not None else sc.robot.x0
    if sc.scheme == "pb" and abs(prior[1]) < 1e-9:
        raise ValueError(
            "pb: the start (pb.prior_pose, or robot.x0) has y = 0, abeam of the "
            "target: the reference path x = x0 (y / y0)^p needs y0 != 0"
        )
    if sc.scene.camera1 == "pose" and sc.scene.camera1_pose is None:
        raise ValueError(
            "scene.camera1 = 'pose' needs scene.camera1_pose = [x_m, y_m, phi_deg]"
        )
    if sc.scene.radius_min >= sc.scene.radius_max:
        raise ValueError("scene.radius_min_m must be smaller than scene.radius_max_m")
    lo, hi = sc.scene.sector
    if not lo < hi <= lo + 2 * math.pi + 1e-9:
        raise ValueError(
            "scene.sector_deg = [low, high]: need low < high <= low + 360, got "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}]"
        )
    cam = sc.camera
    if any(v != round(v) for v in cam.image_size):
        raise ValueError(f"camera.image_size_px = {list(cam.image_size)}: whole pixels")
    if cam.blind_radius >= cam.rim_radius:
        raise ValueError("camera.blind_px must be smaller than camera.rim_px")
    if cam.min_tracks > cam.max_tracks:
        raise ValueError("camera.min_tracks must not exceed camera.max_tracks")
    for i, k in enumerate(sc.pb.k):
        if sc.scheme == "pb" and not 0 < k * sc.pb.Ts < 2:
            raise ValueError(
                f"pb.k[{i}] = {k}: k * Ts = {k * sc.pb.Ts:.3g} must lie in (0, 2) for "
                "the discrete closed loop to be stable (SPEC E11)"
            )
    if sc.scheme == "pb" and sc.robot.ell == 0:
        raise ValueError(
            "robot.ell_m = 0: the IO-linearising law (13) is singular for ell = 0 "
            "(det M = ell); the position-based scheme needs a camera offset"
        )
    if sc.scheme == "pb" and sc.robot.ell_model == 0:
        raise ValueError(
            f"robot.ell_error_m = {sc.robot.ell_error}: the controller's offset "
            "ell_m + ell_error_m = 0 makes law (13) singular"
        )
    if any(sc.camera.center_error) and sc.camera.mode == "ideal":
        if sc.camera.model != "omni":
            raise ValueError(
                "camera.center_error_px with camera.mode = 'ideal' needs "
                "camera.model = 'omni' (the ideal sensor projects every landmark)"
            )
    return sc


def parse_scenario(data: dict[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML; ``ValueError`` names a bad key.

    Parameters
    ----------
    data : dict
        The parsed TOML document, keys in the file's units (``*_m``, ``*_deg``,
        ``*_s``, ...), converted here to SI units and radians.

    Returns
    -------
    Scenario
        The scenario, checked by :func:`validate`.

    Raises
    ------
    ValueError
        Naming the bad key and what is expected.
    """
    return validate(_build(Scenario, data, ""))


def load_scenario(
    path: str | Path, settings: Mapping[str, Any] | None = None
) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The scenario file.
    settings : mapping, optional
        Keys to set before validation, as the file would: ``"table.key"`` (or a
        top-level ``"key"``) to a TOML value in the key's unit, e.g.
        ``{"robot.ell_error_m": 0.01, "camera.center_error_px": [2.0, 0.0]}``.

    Returns
    -------
    Scenario
        Frozen, in SI units and radians.

    Raises
    ------
    ValueError
        Missing file, bad TOML, unknown or missing key, wrong type or unit, NaN,
        value out of range: one line naming the key.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such scenario file")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML ({exc})") from None
    data.pop("sweep", None)  # the campaign table, read by tt1d_ctrl.campaigns.campaign
    for key, value in (settings or {}).items():
        _set(data, key, value)
    try:
        return parse_scenario(data)
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from None


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``table.key`` (or ``key``) in parsed TOML; the parser checks the rest."""
    *tables, name = key.split(".")
    if not name or len(tables) > 1 or (tables and not tables[0]):
        raise ValueError(f"cannot set {key!r}: expected KEY or TABLE.KEY")
    target = data
    if tables:
        sub = data.setdefault(tables[0], {})
        if not isinstance(sub, dict):
            raise ValueError(f"cannot set {key!r}: {tables[0]!r} is not a table")
        target = sub
    target[name] = value


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Rebuild a :class:`Scenario` from ``dataclasses.asdict`` output (SI, radians).

    This is the inverse of what ``scenario.json`` in a run folder holds; lists become
    tuples again. A table missing from ``data`` (a run folder written before that
    table existed) takes its defaults. Use :func:`load_scenario` for user-written TOML.

    Parameters
    ----------
    data : dict
        The output of ``dataclasses.asdict(scenario)`` (or its JSON round trip), in
        SI units and radians.

    Returns
    -------
    Scenario
        The scenario, checked by :func:`validate`.

    Raises
    ------
    ValueError
        If ``data`` does not describe a scenario or fails :func:`validate`.
    """

    def tup(v: Any) -> Any:
        return tuple(tup(x) for x in v) if isinstance(v, list) else v

    tables = {
        name: cls(**{k: tup(v) for k, v in data.get(name, {}).items()})
        for name, cls in _TABLES.items()
    }
    top = {k: v for k, v in data.items() if k not in _TABLES}
    try:
        return validate(Scenario(**top, **tables))
    except TypeError as exc:
        raise ValueError(
            f"scenario.json does not describe a scenario ({exc})"
        ) from None
