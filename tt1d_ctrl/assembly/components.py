"""A scenario's components: the specs its selecting keys name.

``ib.law`` (IB) or ``pb.law`` (PB) names the law, ``pb.filter`` the pose filter;
:mod:`tt1d_ctrl.registry` resolves the names. A scenario is read duck-typed
(:class:`~tt1d_ctrl.sim.scenario.Scenario`, or anything with its tables).
"""

from __future__ import annotations

from typing import Any

from tt1d_ctrl import registry
from tt1d_ctrl.contracts import FilterSpec, LawSpec, Spec

__all__ = ["components_of", "filter_of", "law_of", "law_params"]


def law_of(sc: Any) -> LawSpec:
    """The spec of the scenario's law (``ib.law`` or ``pb.law``, by its scheme).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    LawSpec
    """
    table = sc.ib if sc.scheme == "ib" else sc.pb
    return registry.law_spec(table.law, sc.scheme)


def filter_of(sc: Any) -> FilterSpec | None:
    """The spec of the scenario's pose filter (``pb.filter``); None for IB.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    FilterSpec or None
    """
    return registry.filter_spec(sc.pb.filter) if sc.scheme == "pb" else None


def components_of(sc: Any) -> list[Spec]:
    """The scenario's components: its law, then its filter (PB).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    list of Spec
    """
    f = filter_of(sc)
    return [law_of(sc)] if f is None else [law_of(sc), f]


def law_params(sc: Any) -> Any:
    """The law's parameter table: its own (``[name]``) or its scheme's.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    dataclass instance
        ``sc.law_params`` for a law with a table of its own, else ``sc.ib`` or
        ``sc.pb``.
    """
    spec = law_of(sc)
    if spec.params is not None:
        return sc.law_params
    return sc.ib if sc.scheme == "ib" else sc.pb
