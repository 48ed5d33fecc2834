"""The registry: components by name, the package's own and those of installed packages.

A scenario selects its components by name: ``ib.law``, ``pb.law`` and ``pb.filter``.
The names resolve here, and only here, to specs
(:class:`~tt1d_ctrl.contracts.LawSpec`, :class:`~tt1d_ctrl.contracts.FilterSpec`):
the package's own (:data:`BUILTIN`) and any that an installed package declares as
entry points, so that a researcher's law is selectable with no edit of the
package::

    # the researcher's pyproject.toml
    [project.entry-points."tt1d_ctrl.laws"]
    mylaw = "mylaws.spec:COMPONENT"

A law's scheme is its spec's ``scheme``; the filters' group is
``tt1d_ctrl.filters``. A spec is imported when first asked for.
"""

from __future__ import annotations

from functools import cache
from importlib import import_module
from importlib.metadata import entry_points
from typing import Any

__all__ = [
    "BUILTIN",
    "DEFAULT",
    "GROUPS",
    "ROLES",
    "filter_spec",
    "law_spec",
    "names",
    "spec",
]

#: The entry-point group of each kind of component.
GROUPS = {"laws": "tt1d_ctrl.laws", "filters": "tt1d_ctrl.filters"}

#: The package's own components: name -> "module:attribute" of its spec.
BUILTIN: dict[str, dict[str, str]] = {
    "laws": {
        "polar": "tt1d_ctrl.components.polar:COMPONENT",
        "sliding_mode": "tt1d_ctrl.components.sliding_mode:COMPONENT",
        "io_linearizing": "tt1d_ctrl.components.io_linearizing:COMPONENT",
    },
    "filters": {
        "ekf": "tt1d_ctrl.components.filters:EKF",
        "ukf": "tt1d_ctrl.components.filters:UKF",
        "ekf_fused": "tt1d_ctrl.components.filters:EKF_FUSED",
    },
}

#: The default of each selecting key.
DEFAULT = {"ib.law": "polar", "pb.law": "io_linearizing", "pb.filter": "ekf"}

#: Components by the part they play elsewhere in the package: the paper's
#: image-based law (its errata's counter-examples), the law a run folder written
#: before ``ib.law`` existed ran, the filter whose step is one fused function and
#: its step-by-step twin (the benchmark), the law basin maps show beside a run's own.
ROLES = {
    "paper_ib_law": "sliding_mode",
    "legacy_ib_law": "sliding_mode",
    "fused_filter": "ekf_fused",
    "reference_filter": "ekf",
    "fast_ib_law": "polar",
}


def _entry_points(kind: str) -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=GROUPS[kind])}


@cache
def _table(kind: str) -> dict[str, Any]:
    """Name -> "module:attribute" or entry point, the package's own first."""
    table: dict[str, Any] = dict(BUILTIN[kind])
    for name, ep in _entry_points(kind).items():
        if name in table and ep.value != table[name]:
            continue  # a package's entry point never shadows a built-in component
        table[name] = ep
    return table


def names(kind: str, scheme: str | None = None) -> tuple[str, ...]:
    """The names selectable for a kind of component.

    Parameters
    ----------
    kind : {"laws", "filters"}
        The kind.
    scheme : {"ib", "pb"}, optional
        Only the laws of this scheme (imports each law's spec).

    Returns
    -------
    tuple of str
        The package's own first, then the installed packages', in order.
    """
    table = _table(kind)
    if scheme is None:
        return tuple(table)
    return tuple(n for n in table if getattr(spec(kind, n), "scheme", None) == scheme)


@cache
def spec(kind: str, name: str) -> Any:
    """The spec of the component ``name`` (imported on first use).

    Parameters
    ----------
    kind : {"laws", "filters"}
        The kind.
    name : str
        Its name, as a scenario selects it.

    Returns
    -------
    LawSpec or FilterSpec

    Raises
    ------
    ValueError
        If no component has this name (the message lists the names), or its
        entry point does not give a spec of this kind.
    """
    from tt1d_ctrl.contracts import FilterSpec, LawSpec

    table = _table(kind)
    if name not in table:
        raise ValueError(_unknown(kind, table))
    where = table[name]
    try:
        if isinstance(where, str):
            module, _, attribute = where.partition(":")
            found = getattr(import_module(module), attribute)
        else:
            found = where.load()
    except (ImportError, AttributeError) as exc:
        raise ValueError(
            f"the {kind[:-1]} {name!r} cannot be loaded from "
            f"{getattr(where, 'value', where)!r}: {exc}"
        ) from None
    cls = LawSpec if kind == "laws" else FilterSpec
    if not isinstance(found, cls) or found.name != name:
        raise ValueError(
            f"the {kind[:-1]} {name!r} ({getattr(where, 'value', where)!r}) is not a "
            f"{cls.__name__} named {name!r}"
        )
    return found


def law_spec(name: str, scheme: str | None = None) -> Any:
    """The spec of the law ``name``, checked to be of ``scheme`` when given.

    Parameters
    ----------
    name : str
        The law's name (``ib.law``, ``pb.law``).
    scheme : {"ib", "pb"}, optional
        The scheme whose key selects it.

    Returns
    -------
    LawSpec

    Raises
    ------
    ValueError
        An unknown name, or a law of the other scheme.
    """
    if scheme is not None and name not in _table("laws"):
        raise ValueError(_unknown("laws", names("laws", scheme)))
    found = spec("laws", name)
    if scheme is not None and found.scheme != scheme:
        own = ", ".join(repr(n) for n in names("laws", scheme))
        raise ValueError(f"a law of the {found.scheme!r} scheme; expected one of {own}")
    return found


def _unknown(kind: str, known: Any) -> str:
    """The message for a name no component of ``kind`` has: the names it may be."""
    listed = ", ".join(repr(n) for n in known)
    return (
        f"expected one of {listed}, or a {kind[:-1]} that an installed package "
        f"declares in the entry-point group {GROUPS[kind]!r}"
    )


def filter_spec(name: str) -> Any:
    """The spec of the pose filter ``name`` (``pb.filter``).

    Parameters
    ----------
    name : str
        The filter's name.

    Returns
    -------
    FilterSpec
    """
    return spec("filters", name)
