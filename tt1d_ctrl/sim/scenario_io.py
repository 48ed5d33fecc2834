"""Reading and validating scenarios: TOML keys with units to SI dataclasses.

The dataclasses live in :mod:`tt1d_ctrl.sim.scenario` with their keys, units and bounds
as field metadata; this module turns parsed TOML (or a run folder's
``scenario.json``) into them, and checks values and cross-field rules. Every error is
a one-line ``ValueError`` naming the key (``robot.x0``) and what is expected.
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import MISSING, fields, replace
from pathlib import Path
from typing import Any

from tt1d_ctrl import registry
from tt1d_ctrl.params import to_si
from tt1d_ctrl.registry import DEFAULT, ROLES
from tt1d_ctrl.sim.scenario import TABLES, Scenario, validate

__all__ = [
    "load_scenario",
    "load_scenario_json",
    "parse_scenario",
    "scenario_from_dict",
    "validate",
]


def _build(cls: type, table: dict[str, Any], prefix: str) -> Any:
    meta = {f.metadata["key"]: f for f in fields(cls) if "key" in f.metadata}
    nested = {
        name: f
        for name, f in TABLES.items()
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
            kwargs[f.name] = to_si(value, where, dict(f.metadata))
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
    data = dict(data)
    own = _own_table(data)
    sc = _build(Scenario, data, "")
    if own is not None:
        spec, table = own
        sc = replace(sc, law_params=_build(spec.params, table, f"{spec.name}."))
    return validate(sc)


def _own_table(data: dict[str, Any]) -> tuple[Any, dict[str, Any]] | None:
    """The selected law's own table ``[name]``, taken out of ``data``, and its spec.

    None when the file has no table named for its law (a law with a table of its
    own then takes its defaults).
    """
    scheme = data.get("scheme")
    if scheme not in ("ib", "pb"):
        return None  # the parser names a missing or bad scheme
    table = data.get(scheme, {})
    name = None
    if isinstance(table, dict):
        name = table.get("law", DEFAULT[f"{scheme}.law"])
    if not isinstance(name, str) or name in TABLES or name not in data:
        return None
    spec = registry.law_spec(name, scheme)
    if spec.params is None:
        raise ValueError(
            f"[{name}]: the law {name!r} has no table of its own (it reads [{scheme}])"
        )
    own = data.pop(name)
    if not isinstance(own, dict):
        raise ValueError(f"{name} = {own!r}: expected a table [{name}]")
    return spec, own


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
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: not valid TOML ({exc})") from None
    data.pop("sweep", None)  # the campaign table, read by tt1d_ctrl.campaigns.campaign
    tables = set(data)  # the file's own
    for key, value in (settings or {}).items():
        _set(data, key, value)
    try:
        return parse_scenario(data)
    except ValueError as exc:
        text = str(exc)

        def named(k: str) -> bool:  # the message names this --set's key or table
            # the key whole, as messages name keys: "KEY = value" or "'KEY'"
            if re.search(rf"(?<![\w.]){re.escape(k)}(?=\s*=|')", text):
                return True
            table = k.split(".")[0]
            return table not in tables and f"'{table}'" in text

        # Blame a --set value when the message names it, else the file.
        given = next((k for k in settings or {} if named(k)), None)
        where = f"{p} with --set {given}" if given else str(p)
        raise ValueError(f"{where}: {exc}") from None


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


#: Keys a run folder written before they existed does not hold, with the value that
#: reproduces how its run was made (the law before the key): a run is rebuilt as it
#: ran, not with today's defaults.
_LEGACY: dict[str, dict[str, Any]] = {
    "ib": {
        "law": ROLES["legacy_ib_law"],  # the only law before the polar one
        "phi1_source": "given",
        "settle_layer": 0.0,
        "step2_distance": "xi1",
        "step2_median": 1,
    },
    "pb": {"prior_error": "none", "camera1_state": "known", "orientation_gain": 0.0},
}


def load_scenario_json(path: str | Path) -> Scenario:
    """A run folder's ``scenario.json`` (the effective scenario, SI units, radians).

    Parameters
    ----------
    path : str or Path
        The file, as ``tt1d simulate`` wrote it.

    Returns
    -------
    Scenario
        The very scenario of that run (its floats exact), checked by :func:`validate`.

    Raises
    ------
    ValueError
        Missing file, not JSON, or not a scenario: one line naming the file.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such scenario file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from None
    try:
        return scenario_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from None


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

    try:
        data = {
            name: {**_LEGACY.get(name, {}), **table} if name in _LEGACY else table
            for name, table in data.items()
        }
        tables = {
            name: cls(**{k: tup(v) for k, v in data.get(name, {}).items()})
            for name, cls in TABLES.items()
        }
        top = {k: v for k, v in data.items() if k not in TABLES}
        own = top.pop("law_params", None)
        sc = Scenario(**top, **tables)
        if own is not None:
            cls = type(sc.law_params)
            sc = replace(sc, law_params=cls(**{k: tup(v) for k, v in own.items()}))
        return validate(sc)
    except (TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"does not describe a scenario ({exc})") from None
