"""What a component is: the contracts of laws, pose filters and their specs.

A researcher swaps three kinds of component, each with one calling shape:

* an **image-based law** (:class:`ImageLaw`): per control step, the tensor
  measurement of the current view and its statistics in
  (:class:`~tt1d_ctrl.runtime.meter.TensorMeasurement`), a command ``(v, omega)`` out;
* a **pose law** (:class:`PoseLaw`), the position-based scheme's: the filter's pose
  estimate and covariance in, a command out;
* a **pose filter** (:class:`PoseFilter`): the executed command and the measured
  tensor elements in, a belief of the pose out.

Each is declared by a spec (:class:`LawSpec`, :class:`FilterSpec`): its factory, its
parameter table (a frozen dataclass whose fields carry their keys, units and bounds,
:mod:`tt1d_ctrl.params`), the columns it logs (:class:`Column`: ``trajectory.csv``,
the bag's topics), its validation rules and design warnings, and the verdicts that
judge it. :mod:`tt1d_ctrl.registry` finds specs by name, among the package's own
and those of installed packages (entry points); nothing else in the package knows a
component by name.

Conventions (:mod:`tt1d_ctrl.conventions`): SI units and radians; a command is
``(v, omega)`` in m/s and rad/s; time-major arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Column",
    "FilterSpec",
    "ImageLaw",
    "LawContext",
    "LawSpec",
    "PoseFilter",
    "PoseLaw",
    "PreloadsHeading",
    "Spec",
    "resolve",
]

Array = NDArray[np.float64]

#: Units a column may have, and how it is written: radians as degrees in
#: ``trajectory.csv`` (``name_deg``) and as radians in bags (``name_rad``).
UNITS = (None, "m", "rad", "m/s", "rad/s", "s")
_SUFFIX = {"m": "_m", "m/s": "_mps", "rad/s": "_radps", "s": "_s"}


@dataclass(frozen=True, slots=True)
class Column:
    """One quantity a law logs at each step it computes.

    ``name`` without unit (``"alpha"``); ``unit`` its SI unit (one of
    :data:`UNITS`; None: dimensionless); ``doc`` one line on what it is; ``bag``:
    also published on the bag's ``/tt1d/outputs`` topic.
    """

    name: str
    unit: str | None = None
    doc: str = ""
    bag: bool = True

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"column {self.name!r}: expected an identifier")
        if self.unit not in UNITS:
            raise ValueError(
                f"column {self.name!r}: unit {self.unit!r}, expected one of {UNITS}"
            )

    @property
    def csv_name(self) -> str:
        """Its name in ``trajectory.csv``: the unit in the name, radians as degrees."""
        if self.unit == "rad":
            return f"{self.name}_deg"
        return self.name + _SUFFIX.get(self.unit or "", "")

    @property
    def bag_name(self) -> str:
        """Its label on the bag's outputs topic (SI: radians as ``_rad``)."""
        return self.name + ("_rad" if self.unit == "rad" else "")

    def to_csv(self, values: Array) -> Array:
        """The values in the unit of :attr:`csv_name` (radians to degrees).

        Parameters
        ----------
        values : ndarray
            The logged values (SI).

        Returns
        -------
        ndarray
        """
        return np.degrees(values) if self.unit == "rad" else values


@dataclass(frozen=True, slots=True)
class LawContext:
    """What a law is given when it is made: never a pose, never a scenario.

    ``period`` the control period (s); ``ell`` the camera offset the law assumes
    (m); ``log`` the step log (:class:`~tt1d_ctrl.runtime.steppers.StepLog`: row
    ``k`` of ``law`` holds the law's columns, ``phase`` and ``events`` its phases);
    ``odometry`` returns the command the robot executed over the last period
    (m/s, rad/s); ``estimator`` the measurement path (its ``bearings`` of the last
    observation, its meter's settings); ``table`` the scheme's table (``[ib]`` or
    ``[pb]``: its rate, first step, bootstrap speed), for a law with a table of its
    own; ``prior`` the pose filter's prior mean of the start (m, m, rad; pose laws
    only).
    """

    period: float
    ell: float
    log: Any
    odometry: Callable[[], Array]
    estimator: Any
    table: Any = None
    prior: Array | None = None


@runtime_checkable
class ImageLaw(Protocol):
    """An image-based law: the tensor of the current view in, a command out.

    ``step(k, t, m)`` is called at control step ``k``, ``t`` seconds after the
    first step, with the measurement ``m`` (``m.N`` the normalised tensor (8,),
    ``m.determined``, ``m.gap``, ``m.cov``); it returns ``(v, omega)`` (m/s, rad/s)
    and logs its columns into ``log.law[k]``. It raises
    :class:`~tt1d_ctrl.errors.DegenerateGeometryError` when it cannot go on (the
    controller stops the robot, saying why). ``coast(odometry, periods)`` accounts
    for control periods without a step (a missing frame), under the executed
    command.
    """

    def step(self, k: int, t: float, m: Any) -> Array:
        """The command ``(v, omega)`` for the measurement ``m`` at step ``k``.

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        m : TensorMeasurement
            The current view's tensor (``N`` (8,), ``determined``, ``gap``, ``cov``).

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        ...

    def coast(self, odometry: Array, periods: int) -> None:
        """Account for ``periods`` periods without a step, under ``odometry``.

        Parameters
        ----------
        odometry : ndarray, shape (2,)
            The command executed over those periods (m/s, rad/s).
        periods : int
            How many periods had no step.
        """
        ...


@runtime_checkable
class PoseLaw(Protocol):
    """A pose law: the filter's pose estimate in, a command out.

    ``step(k, t, mean, covariance)``: ``mean`` (3,) the estimated pose (m, m, rad),
    ``covariance`` (3, 3); returns ``(v, omega)`` and logs its columns.
    """

    def step(self, k: int, t: float, mean: Array, covariance: Array) -> Array:
        """The command ``(v, omega)`` for the estimated pose at step ``k``.

        Parameters
        ----------
        k : int
            The control step.
        t : float
            Time since the first step (s).
        mean : ndarray, shape (3,)
            The estimated pose (m, m, rad).
        covariance : ndarray, shape (3, 3)
            Its covariance.

        Returns
        -------
        ndarray, shape (2,)
            ``(v, omega)`` (m/s, rad/s).
        """
        ...


@runtime_checkable
class PoseFilter(Protocol):
    """A filter of the robot's pose from the measured tensor elements.

    ``advance(u, z, R)`` predicts over one period with the executed command ``u``
    (2,) (None: no motion yet) and updates with the measured elements ``z`` (3,)
    ``(T122, T211, T111) / T121`` and their covariance ``R`` (None: the filter's
    own), returning the update's NIS (or NaN); ``z = None`` only predicts.
    ``mean`` (3,) and ``covariance`` (3, 3) are the belief of the pose.
    """

    @property
    def mean(self) -> Array:
        """The estimated pose (3,): m, m, rad."""
        ...

    @property
    def covariance(self) -> Array:
        """Its covariance (3, 3)."""
        ...

    def advance(
        self, u: Array | None, z: Array | None = None, R: Array | None = None
    ) -> float:
        """Predict with ``u``, update with ``z`` (and ``R``); the update's NIS.

        Parameters
        ----------
        u : ndarray, shape (2,) or None
            The executed command (m/s, rad/s); None: no motion yet.
        z : ndarray, shape (3,), optional
            The measured elements; None only predicts.
        R : ndarray, shape (3, 3), optional
            Their covariance (None: the filter's own).

        Returns
        -------
        float
            The update's NIS, or NaN.
        """
        ...


@runtime_checkable
class PreloadsHeading(Protocol):
    """A law that estimates camera 1's heading from its first tensors.

    The batched engine (:mod:`tt1d_ctrl.sim.batch`) computes those estimates for
    many runs at once and hands them over through ``heading.preload``.
    """

    heading: Any


#: A hook named by ``"module:attribute"``, imported when first used (so that a
#: spec can name an analysis of a higher layer), or the callable itself.
Hook = Callable[..., Any] | str | None


def resolve(hook: Hook) -> Callable[..., Any] | None:
    """The callable a hook names (imported on first use), or None.

    Parameters
    ----------
    hook : callable, str or None
        A callable, or ``"package.module:attribute"``.

    Returns
    -------
    callable or None
    """
    if hook is None or callable(hook):
        return hook
    from importlib import import_module

    module, _, name = hook.partition(":")
    return getattr(import_module(module), name)


@dataclass(frozen=True, slots=True)
class Spec:
    """What every component declares: the fields laws and filters share.

    ``name`` what scenario files select it by; ``label`` words for reports
    (``"polar law"``); ``make`` its factory; ``params`` its own parameter table (a
    frozen dataclass in :mod:`tt1d_ctrl.params`' style) read from the scenario's
    table ``[name]``, or None when it reads its scheme's table; ``reads`` the
    fields of the scheme's table it reads (the others set away from their
    defaults are said to have no effect); ``rules(scenario)`` raises a one-line
    ``ValueError`` where the scenario breaks a rule of the component;
    ``warnings(scenario)`` the lines said where the scenario is outside the
    component's design; ``verdicts(record)`` its checks,
    ``(verdicts, details, series)`` (:mod:`tt1d_ctrl.analysis`).
    """

    name: str
    label: str
    make: Callable[..., Any]
    params: type | None = None
    reads: tuple[str, ...] = ()
    rules: Hook = None
    warnings: Hook = None
    verdicts: Hook = None

    def check(self, sc: Any) -> None:
        """Raise the component's rules on a scenario (nothing when it has none).

        Parameters
        ----------
        sc : Scenario
            The scenario.
        """
        rules = resolve(self.rules)
        if rules is not None:
            rules(sc)

    def design_warnings(self, sc: Any) -> list[str]:
        """The lines on a scenario outside the component's design.

        Parameters
        ----------
        sc : Scenario
            The scenario.

        Returns
        -------
        list of str
        """
        warn = resolve(self.warnings)
        return [] if warn is None else list(warn(sc))


@dataclass(frozen=True, slots=True)
class LawSpec(Spec):
    """A law's spec (:class:`Spec`), for the scheme ``scheme`` ("ib" or "pb").

    ``make(params, ctx)`` returns an :class:`ImageLaw` (IB) or a :class:`PoseLaw`
    (PB) from its table and a :class:`LawContext`; ``columns`` what it logs;
    ``variant(scenario)`` its name in the chattering tables (its switching
    function, say); ``chattering_note(scenario)`` the sentence that opens a
    report's chattering section; ``compare`` runs the variants of the law side by
    side for that section, ``(verdicts, rows, traces)``, or None.
    """

    scheme: str = "ib"
    columns: tuple[Column, ...] = ()
    variant: Hook = None
    chattering_note: Hook = None
    compare: Hook = None


@dataclass(frozen=True, slots=True)
class FilterSpec(Spec):
    """A pose filter's spec (:class:`Spec`).

    ``make(scenario, prior, camera1)`` returns a :class:`PoseFilter` initialised at
    the prior mean (3,) of the start (m, m, rad), with camera 1's pose (3,) where it
    is not the start view; ``fused(scenario, law_spec, fixed_views)`` tells whether
    its one-call step (``fused_step``) covers the run.
    """

    fused: Hook = None
    fused_step: Hook = None
