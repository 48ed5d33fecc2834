"""The scenario: every parameter of a closed-loop run, composed from its components.

A scenario is a TOML file (see ``sims/``) whose keys carry their unit in their name
(``duration_s``, ``noise_deg``, ``x0 = [x_m, y_m, phi_deg]``). Each table is the
parameter dataclass of the component it configures, defined with that component:
``[robot]`` :class:`~tt1d_ctrl.sim.robot.RobotParams`, ``[scene]``
:class:`~tt1d_ctrl.sim.scene.SceneParams`, ``[sensor]``
:class:`~tt1d_ctrl.sim.bearing_sensor.SensorParams`, ``[camera]``
:class:`~tt1d_ctrl.vision.camera_params.CameraParams`, ``[ib]``
:class:`~tt1d_ctrl.control.ib_params.IBParams`, ``[pb]``
:class:`~tt1d_ctrl.control.io_linearizing.PBParams`, ``[safety]``
:class:`~tt1d_ctrl.runtime.controller.SafetyParams` (a robot's controller; the
simulator's clock is exact); ``[tolerances]`` is the run's own; a law of an
installed package with a table of its own reads ``[its name]``. :class:`Scenario`
composes them and :func:`validate` checks the rules that span tables and those of
the scenario's components (:mod:`tt1d_ctrl.contracts`). Reading TOML is
:mod:`tt1d_ctrl.sim.scenario_io` (:func:`load_scenario`);
anything unknown, missing, non-finite, of the wrong type or out of range raises
``ValueError`` with a one-line message naming the key (``robot.x0``) and what is
expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from tt1d_ctrl.assembly.components import components_of, law_of
from tt1d_ctrl.control.ib_params import IBParams
from tt1d_ctrl.control.io_linearizing import PBParams
from tt1d_ctrl.params import DEG, check_fields, key
from tt1d_ctrl.runtime.controller import SafetyParams
from tt1d_ctrl.sim.bearing_sensor import SensorParams
from tt1d_ctrl.sim.robot import RobotParams
from tt1d_ctrl.sim.scene import SceneParams
from tt1d_ctrl.vision.camera_params import CameraParams

__all__ = [
    "TABLES",
    "CameraParams",
    "IBParams",
    "PBParams",
    "RobotParams",
    "SafetyParams",
    "Scenario",
    "SceneParams",
    "SensorParams",
    "Tolerances",
    "validate",
]


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Convergence tolerances on the true pose over the end of the run (its envelope).

    ``position`` (m) and ``orientation`` (rad) bound the worst distance to the target
    and the worst heading error over the last ``window`` seconds of the run
    (:func:`tt1d_ctrl.sim.metrics.envelope`); a run shorter than the window is
    not judged (:func:`tt1d_ctrl.sim.metrics.judged`: it does not converge), its
    envelope is over all of it.
    """

    position: float = field(default=0.02, metadata=key("position_m", "m", gt=0))
    orientation: float = field(
        default=1.0 * DEG, metadata=key("orientation_deg", "deg", scale=DEG, gt=0)
    )
    window: float = field(default=1.0, metadata=key("window_s", "s", gt=0))

    def __post_init__(self) -> None:
        check_fields(self, "tolerances.")


#: The most control steps a run takes (10^7: 11.6 days at 10 Hz; each step keeps
#: about 0.8 kB of records).
MAX_STEPS = 10**7


@dataclass(frozen=True, slots=True)
class Scenario:
    """A whole closed-loop run: ``scheme`` "ib" or "pb", ``duration`` (s), ``seed``."""

    scheme: str = field(metadata=key("scheme", None, choices=("ib", "pb")))
    duration: float = field(metadata=key("duration_s", "s", gt=0))
    robot: RobotParams
    seed: int = field(default=0, metadata=key("seed", None, integer=True, ge=0))
    scene: SceneParams = field(default_factory=SceneParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    camera: CameraParams = field(default_factory=CameraParams)
    ib: IBParams = field(default_factory=IBParams)
    pb: PBParams = field(default_factory=PBParams)
    tolerances: Tolerances = field(default_factory=Tolerances)
    safety: SafetyParams = field(default_factory=SafetyParams)
    #: The table of a law that has its own (``[name]`` in the file), else None.
    law_params: Any = None

    def __post_init__(self) -> None:
        check_fields(self, "")  # scheme, duration, seed (the tables check theirs)
        own = law_of(self).params
        if own is not None and self.law_params is None:  # the law's defaults
            object.__setattr__(self, "law_params", own())
        steps = self.duration / self.period
        if steps > MAX_STEPS:  # its arrays would not fit in memory: say so first
            raise ValueError(
                f"duration_s = {self.duration:g} s is {steps:.3g} control steps of "
                f"{self.period:g} s; at most {MAX_STEPS:.0e} steps are run"
            )

    @property
    def period(self) -> float:
        """The controller's period (s): ``1 / ib.rate`` (IB) or ``pb.Ts`` (PB)."""
        return 1.0 / self.ib.rate if self.scheme == "ib" else self.pb.Ts

    @property
    def steps(self) -> int:
        """The control steps the run takes: the duration's periods, rounded up."""
        return max(1, math.ceil(self.duration / self.period - 1e-9))

    def camera1(self) -> np.ndarray:
        """True pose of camera 1 (m, m, rad): the start view, or ``scene.camera1_pose``.

        Returns
        -------
        ndarray, shape (3,)
            ``robot.x0`` when ``scene.camera1 = "initial"`` (as in the paper), else the
            stated auxiliary pose.
        """
        scene = self.scene
        if scene.camera1 == "pose" and scene.camera1_pose is not None:
            return np.array(scene.camera1_pose, dtype=float)
        return np.array(self.robot.x0, dtype=float)

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with top-level fields or ``robot__x0``-style nested fields changed.

        Parameters
        ----------
        **changes
            New field values in the dataclasses' own units (SI, radians): a
            top-level field by name (``scheme="pb"``, ``duration=20.0``), or a field
            of a table as ``table__field`` (``robot__x0=(1.0, -2.0, 0.3)``,
            ``pb__k=(0.8, 0.8)``).

        Returns
        -------
        Scenario
            The changed copy, validated; ``self`` is unchanged.

        Raises
        ------
        ValueError
            If a table or field does not exist, or the result is not a valid
            scenario (the message names the key).
        """
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            if isinstance(value, np.ndarray):  # numbers (or points) as given
                value = value.tolist()
            if isinstance(value, list):  # a sequence, stored as a tuple
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            if "__" in name:
                table, key = name.split("__", 1)
                nested.setdefault(table, {})[key] = value
            else:
                top[name] = value
        try:
            for table, values in nested.items():
                if table not in TABLES:
                    raise TypeError(f"no table {table!r} (tables: {', '.join(TABLES)})")
                current = getattr(self, table)
                unknown = sorted(set(values) - {f.name for f in fields(current)})
                if unknown:
                    known = ", ".join(f.name for f in fields(current))
                    raise TypeError(f"{table} has no field {unknown[0]!r} ({known})")
                top[table] = replace(current, **values)
            new = replace(self, **top)
        except TypeError as exc:
            raise ValueError(f"bad override {sorted(changes)}: {exc}") from None
        return validate(new)


#: The tables of a scenario file and the dataclass each is read into.
TABLES = {
    "robot": RobotParams,
    "scene": SceneParams,
    "sensor": SensorParams,
    "camera": CameraParams,
    "ib": IBParams,
    "pb": PBParams,
    "tolerances": Tolerances,
    "safety": SafetyParams,
}


def validate(sc: Scenario) -> Scenario:
    """Check a scenario's values and cross-table rules; return it or raise.

    The rules of the scenario's own tables (:data:`RULES`), then those of its
    components (:meth:`~tt1d_ctrl.contracts.Spec.check`: its law's, its filter's).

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
    # Each table checked its own fields when it was made (its __post_init__).
    check_fields(sc, "")
    for rule in RULES:
        rule(sc)
    for spec in components_of(sc):
        spec.check(sc)
    return sc


def _scene_rules(sc: Scenario) -> None:
    """The scene's ranges and camera 1's stated pose."""
    scene = sc.scene
    if scene.height[0] > scene.height[1]:
        raise ValueError("scene.height_m = [low, high]: low must not exceed high")
    if scene.camera1 == "pose" and scene.camera1_pose is None:
        raise ValueError(
            "scene.camera1 = 'pose' needs scene.camera1_pose = [x_m, y_m, phi_deg]"
        )
    if scene.radius_min >= scene.radius_max:
        raise ValueError("scene.radius_min_m must be smaller than scene.radius_max_m")
    lo, hi = scene.sector
    if not lo < hi <= lo + 2 * math.pi + 1e-9:
        raise ValueError(
            "scene.sector_deg = [low, high]: need low < high <= low + 360, got "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}]"
        )


def _camera_rules(sc: Scenario) -> None:
    """The camera's pixels, rim and tracks; a centre error needs the omni model."""
    cam = sc.camera
    if any(v != round(v) for v in cam.image_size):
        raise ValueError(f"camera.image_size_px = {list(cam.image_size)}: whole pixels")
    if cam.blind_radius >= cam.rim_radius:
        raise ValueError("camera.blind_px must be smaller than camera.rim_px")
    if cam.min_tracks > cam.max_tracks:
        raise ValueError("camera.min_tracks must not exceed camera.max_tracks")
    if any(cam.center_error) and cam.mode == "ideal" and cam.model != "omni":
        raise ValueError(
            "camera.center_error_px with camera.mode = 'ideal' needs "
            "camera.model = 'omni' (the ideal sensor projects every landmark)"
        )


def _robot_rules(sc: Scenario) -> None:
    """The bootstrap's speed is one the robot can drive."""
    if sc.scheme == "ib" and abs(sc.ib.bootstrap_v) > sc.robot.v_max:
        raise ValueError(
            f"ib.bootstrap_v_mps = {sc.ib.bootstrap_v}: must not exceed "
            f"robot.v_max_mps = {sc.robot.v_max}"
        )


def _pb_rules(sc: Scenario) -> None:
    """An estimated ``R`` needs a residual: more landmarks than unknowns."""
    if sc.scheme != "pb" or sc.pb.measurement_noise != "estimated":
        return
    points = sc.scene.points
    n = len(points) if points is not None and len(points) else sc.scene.count
    if n <= 5:
        raise ValueError(
            f"pb.measurement_noise = 'estimated' needs at least 6 landmarks, got "
            f"{n}: 5 triplets fit the 5 unknowns of the calibrated tensor "
            "exactly and leave no residual to estimate R from; add landmarks "
            "or set pb.measurement_noise = 'fixed'"
        )


def _law_table_rule(sc: Scenario) -> None:
    """A law with a table of its own has it, of its type."""
    spec = law_of(sc)
    if spec.params is None:
        return
    if not isinstance(sc.law_params, spec.params):
        raise ValueError(
            f"the law {spec.name!r} reads the table [{spec.name}] "
            f"({spec.params.__name__}), got {type(sc.law_params).__name__}"
        )


#: The rules that span the scenario's own tables, in the order checked.
RULES = (_robot_rules, _pb_rules, _scene_rules, _camera_rules, _law_table_rule)
