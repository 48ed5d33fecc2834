"""Scenario files: every parameter of a closed-loop run, with units, validated.

A scenario is a TOML file (see ``sims/``) whose keys carry their unit in their name
(``duration_s``, ``noise_deg``, ``x0 = [x_m, y_m, phi_deg]``). :func:`load_scenario`
turns it into frozen dataclasses in SI units and radians; anything unknown, missing,
non-finite, of the wrong type or out of range raises ``ValueError`` with a one-line
message naming the key (``robot.x0``) and what is expected.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "CameraParams",
    "IBParams",
    "PBParams",
    "RobotParams",
    "Scenario",
    "SceneParams",
    "SensorParams",
    "Tolerances",
    "load_scenario",
    "parse_scenario",
    "scenario_from_dict",
    "validate",
]

_DEG = math.pi / 180.0


def _key(name: str, unit: str | None = None, *, scale: float = 1.0, **check: Any):
    """Field metadata: TOML key ``name`` (with unit suffix) and conversion to SI."""
    return {"key": name, "unit": unit, "scale": scale, **check}


def _pose_meta(name: str, **check: Any) -> dict[str, Any]:
    return _key(name, "[m, m, deg]", pose=True, **check)


@dataclass(frozen=True, slots=True)
class RobotParams:
    """The camera-robot (eq. (1)) and its actuators.

    Attributes: ``x0`` true start pose of the camera (m, m, rad); ``ell`` camera offset
    ahead of the axle (m); ``v_max`` (m/s), ``omega_max`` (rad/s) velocity limits;
    ``actuation_rate`` (Hz) highest rate at which the robot accepts a new command;
    ``noise_v`` (m/s), ``noise_omega`` (rad/s) standard deviations of actuator noise.
    """

    x0: tuple[float, float, float] = field(metadata=_pose_meta("x0"))
    ell: float = field(default=0.0, metadata=_key("ell_m", "m"))
    v_max: float = field(default=0.5, metadata=_key("v_max_mps", "m/s", gt=0))
    omega_max: float = field(
        default=1.0, metadata=_key("omega_max_radps", "rad/s", gt=0)
    )
    actuation_rate: float = field(
        default=10.0, metadata=_key("actuation_rate_hz", "Hz", gt=0)
    )
    noise_v: float = field(default=0.0, metadata=_key("noise_v_mps", "m/s", ge=0))
    noise_omega: float = field(
        default=0.0, metadata=_key("noise_omega_radps", "rad/s", ge=0)
    )


@dataclass(frozen=True, slots=True)
class SceneParams:
    """Landmarks and the auxiliary view.

    ``points`` (n, 3) landmark positions (m, height ignored by the ideal sensor), given
    explicitly or drawn (``count`` points uniformly in an annulus ``radius_min`` to
    ``radius_max`` around the origin, heights in ``height``) with ``seed``.
    ``camera1`` is ``"initial"`` (camera 1 is the start view, as in the paper) or
    ``"pose"`` (a distinct view at ``camera1_pose``, m, m, rad).
    """

    points: tuple[tuple[float, float, float], ...] = field(
        default=(), metadata=_key("points", "[m, m, m]", points=True)
    )
    count: int = field(default=24, metadata=_key("count", None, integer=True, ge=5))
    radius_min: float = field(default=2.5, metadata=_key("radius_min_m", "m", gt=0))
    radius_max: float = field(default=5.0, metadata=_key("radius_max_m", "m", gt=0))
    height: tuple[float, float] = field(
        default=(0.5, 2.5), metadata=_key("height_m", "[m, m]", length=2)
    )
    seed: int = field(default=1, metadata=_key("seed", None, integer=True, ge=0))
    camera1: str = field(
        default="initial", metadata=_key("camera1", None, choices=("initial", "pose"))
    )
    camera1_pose: tuple[float, float, float] | None = field(
        default=None, metadata=_pose_meta("camera1_pose")
    )

    def landmarks(self) -> np.ndarray:
        """Landmark positions, shape (n, 3), metres."""
        if self.points:
            return np.array(self.points, dtype=float)
        rng = np.random.default_rng(self.seed)
        r = np.sqrt(rng.uniform(self.radius_min**2, self.radius_max**2, self.count))
        a = rng.uniform(-math.pi, math.pi, self.count)
        z = rng.uniform(*self.height, self.count)
        return np.column_stack((r * np.cos(a), r * np.sin(a), z))


@dataclass(frozen=True, slots=True)
class SensorParams:
    """How bearings are measured and the tensor obtained from them.

    ``mode``: ``"estimated"`` (bearings -> calibrated 5-point estimate at every step)
    or ``"analytic"`` (the exact tensor of the true poses: ground truth, for analysis
    only). ``noise`` bearing noise std (rad); ``outlier_fraction`` share of wrong
    correspondences per frame (RANSAC is used when > 0); ``dropout_fraction`` share of
    points missing per frame; ``ransac_threshold`` (rad); ``min_gap``: the estimate is
    used only when its two smallest singular values differ by this factor (a 1-D null
    space, SPEC §8: not at camera 1).
    """

    mode: str = field(
        default="estimated",
        metadata=_key("mode", None, choices=("estimated", "analytic")),
    )
    noise: float = field(
        default=0.0, metadata=_key("noise_deg", "deg", scale=_DEG, ge=0)
    )
    outlier_fraction: float = field(
        default=0.0, metadata=_key("outlier_fraction", None, ge=0, lt=0.5)
    )
    dropout_fraction: float = field(
        default=0.0, metadata=_key("dropout_fraction", None, ge=0, lt=0.8)
    )
    ransac_threshold: float = field(
        default=1.5 * _DEG,
        metadata=_key("ransac_threshold_deg", "deg", scale=_DEG, gt=0),
    )
    min_gap: float = field(default=2.5, metadata=_key("min_gap", None, gt=1))


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Where the bearings come from: the ideal sensor, or rendered camera images.

    ``mode``: ``"ideal"`` (bearings of the landmarks with the ``[sensor]`` errors) or
    ``"rendered"`` (markers rendered into 8-bit images, matched, tracked and turned
    into bearings with the projection centre only; ``sensor.noise_deg``,
    ``outlier_fraction`` and ``dropout_fraction`` are then unused: the errors are
    those of the image chain). ``model``: ``"omni"`` (unified sphere model,
    ``cv2.omnidir`` conventions) or ``"perspective"`` (pinhole looking forward).
    ``calibration``: a ``cv2.omnidir.calibrate`` result (``.yml``/``.xml``/``.npz``,
    path relative to the working folder) that replaces ``focal``, ``center``, ``xi``,
    ``distortion`` and ``image_size``. ``image_size`` (px), ``center`` projection
    centre (px), ``focal`` (px; None: 130 omni, 400 perspective), ``xi``,
    ``distortion`` (k1, k2, p1, p2), ``height`` of the viewpoint above the ground (m),
    ``mirrored`` (a camera looking up into the mirror: the image is a mirror image of
    a top view), ``forward`` image angle of the heading (rad, from +u towards +v),
    ``rim_radius``/``blind_radius`` of the mirror's annulus (px). Rendering:
    ``marker_size`` (m), ``noise`` (grey levels), ``blur`` (px); an ``occluder_width``
    wedge (rad) fixed to the robot at ``occluder_bearing`` (rad) from
    ``occluder_start`` (s); random occlusions of ``occlusion_fraction`` of the time,
    ``occlusion_frames`` long on average. Tracking: ``detector``, ``max_tracks``,
    ``min_tracks`` (fewer verified tracks stop the run), ``redetect_every`` (frames),
    ``ransac_threshold`` (rad) of the per-step verification (the image chain's
    bearings are accurate to ~0.1 deg; ``sensor.ransac_threshold_deg`` suits the
    ideal sensor's noise).
    """

    mode: str = field(
        default="ideal", metadata=_key("mode", None, choices=("ideal", "rendered"))
    )
    model: str = field(
        default="omni", metadata=_key("model", None, choices=("omni", "perspective"))
    )
    calibration: str = field(default="", metadata=_key("calibration", None, text=True))
    image_size: tuple[float, float] = field(
        default=(800.0, 600.0), metadata=_key("image_size_px", "px", length=2, gt=0)
    )
    center: tuple[float, float] = field(
        default=(404.0, 316.0), metadata=_key("center_px", "px", length=2)
    )
    focal: tuple[float, float] | None = field(
        default=None, metadata=_key("focal_px", "px", length=2, gt=0)
    )
    xi: float = field(default=0.9, metadata=_key("xi", None, ge=0))
    distortion: tuple[float, float, float, float] = field(
        default=(0.0, 0.0, 0.0, 0.0), metadata=_key("distortion", None, length=4)
    )
    height: float = field(default=1.0, metadata=_key("height_m", "m"))
    mirrored: bool = field(default=True, metadata=_key("mirrored", None, boolean=True))
    forward: float = field(
        default=-math.pi / 2, metadata=_key("forward_deg", "deg", scale=_DEG)
    )
    rim_radius: float = field(default=280.0, metadata=_key("rim_px", "px", gt=0))
    blind_radius: float = field(default=30.0, metadata=_key("blind_px", "px", ge=0))
    marker_size: float = field(default=0.4, metadata=_key("marker_size_m", "m", gt=0))
    noise: float = field(default=2.0, metadata=_key("noise_grey", "grey", ge=0))
    blur: float = field(default=0.0, metadata=_key("blur_px", "px", ge=0))
    occluder_width: float = field(
        default=0.0, metadata=_key("occluder_deg", "deg", scale=_DEG, ge=0)
    )
    occluder_bearing: float = field(
        default=0.0, metadata=_key("occluder_bearing_deg", "deg", scale=_DEG)
    )
    occluder_start: float = field(
        default=0.0, metadata=_key("occluder_start_s", "s", ge=0)
    )
    occlusion_fraction: float = field(
        default=0.0, metadata=_key("occlusion_fraction", None, ge=0, lt=1)
    )
    occlusion_frames: float = field(
        default=10.0, metadata=_key("occlusion_frames", None, ge=1)
    )
    detector: str = field(
        default="sift",
        metadata=_key("detector", None, choices=("sift", "orb", "akaze")),
    )
    max_tracks: int = field(
        default=100, metadata=_key("max_tracks", None, integer=True, ge=5)
    )
    min_tracks: int = field(
        default=8, metadata=_key("min_tracks", None, integer=True, ge=5)
    )
    redetect_every: int = field(
        default=10, metadata=_key("redetect_every", None, integer=True, ge=1)
    )
    ransac_threshold: float = field(
        default=0.5 * _DEG,
        metadata=_key("ransac_threshold_deg", "deg", scale=_DEG, gt=0),
    )


@dataclass(frozen=True, slots=True)
class IBParams:
    """Image-based two-step sliding-mode scheme (paper §III, SPEC §4, §12).

    ``rate`` controller rate (Hz); ``tau`` duration of the first step (s); ``kappa``,
    ``lam`` gains of law (7); ``T_N`` positive stand-in for the metric normaliser (m);
    ``phi1`` heading of camera 1 used by the controller (rad; the paper sets 0);
    ``decoupling``: "A" (constant normaliser), "B" (current T121), "paper" (eq. (6) as
    printed, wrong D21); ``switch_det``: commute to law (8) when |det D| < switch_det /
    T_N; ``k_v`` (m/s), ``k_omega`` (rad/s) gains of (8); ``lambda_omega`` (1/s) of
    (9); ``switching``: "sign" (the paper), "saturation" (boundary layer of width
    ``boundary_layer``) or "super_twisting"; ``bootstrap_v`` (m/s) forward speed while
    the tensor is not yet determined (camera 2 at camera 1); ``align`` (an extension
    of the paper, :mod:`tt1d_ctrl.alignment`): turn in place towards the target, at
    ``align_gain`` (1/s) on its bearing, before law (7) starts.
    """

    rate: float = field(default=10.0, metadata=_key("control_rate_hz", "Hz", gt=0))
    tau: float = field(default=9.4, metadata=_key("tau_s", "s", gt=0))
    kappa: tuple[float, float] = field(
        default=(0.1, 0.1), metadata=_key("kappa", None, length=2, ge=0)
    )
    lam: tuple[float, float] = field(
        default=(2.0, 2.0), metadata=_key("lambda", "1/s", length=2, gt=0)
    )
    T_N: float = field(default=1.0, metadata=_key("T_N_m", "m", gt=0))
    phi1: float = field(default=0.0, metadata=_key("phi1_deg", "deg", scale=_DEG))
    decoupling: str = field(
        default="A", metadata=_key("decoupling", None, choices=("A", "B", "paper"))
    )
    switch_det: float = field(default=0.02, metadata=_key("switch_det", None, ge=0))
    k_v: float = field(default=0.1, metadata=_key("k_v_mps", "m/s", gt=0))
    k_omega: float = field(default=0.3, metadata=_key("k_omega_radps", "rad/s", gt=0))
    lambda_omega: float = field(default=1.0, metadata=_key("lambda_omega", "1/s", gt=0))
    switching: str = field(
        default="sign",
        metadata=_key(
            "switching", None, choices=("sign", "saturation", "super_twisting")
        ),
    )
    boundary_layer: float = field(
        default=0.05, metadata=_key("boundary_layer", None, gt=0)
    )
    bootstrap_v: float = field(default=0.1, metadata=_key("bootstrap_v_mps", "m/s"))
    align: bool = field(default=False, metadata=_key("align_first", None, boolean=True))
    align_gain: float = field(default=4.0, metadata=_key("align_gain", "1/s", gt=0))


@dataclass(frozen=True, slots=True)
class PBParams:
    """Position-based scheme: EKF on tensor elements + IO linearisation (paper §IV).

    ``Ts`` sampling period (s); ``tau`` time at which the references reach the target
    (s); ``k`` gains of law (13) (1/s; 0 < k Ts < 2 required, SPEC E11);
    ``path_exponent`` p of the reference path ``x = x0 (y / y0)^p`` (2: the paper's
    parabola; 3: zero curvature at the target, no heading lag); ``feedforward``:
    "increment" ``(x_d(t + Ts) - x_d(t)) / Ts``, which makes ``xi_{k+1} = (1 - k Ts)
    xi_k`` exact for eq. (2), or "derivative" ``x_d'(t)`` as printed in the paper
    (leaves an O(Ts^2 x_d'') tracking error); ``filter``
    "ekf" (filterpy), "ukf" (filterpy) or "ekf_fused" (the same EKF as one fused
    CasADi function per step, several times faster); ``prior_pose`` the stated prior
    of the start pose (m, m, rad), or None for "the robot is told its nominal start
    ``robot.x0``" (the paper measured
    it); ``prior_sigma`` its standard deviations (m, m, rad); ``process_sigma`` per-step
    process noise std (m, m, rad); ``measurement_noise``: "fixed" (R =
    measurement_sigma^2 I) or "estimated" (R = first-order covariance of the tensor
    estimate from its residuals, plus measurement_sigma^2 I as a floor);
    ``measurement_sigma`` std of each normalised
    measured element.
    """

    Ts: float = field(default=0.5, metadata=_key("Ts_s", "s", gt=0))
    tau: float = field(default=40.0, metadata=_key("tau_s", "s", gt=0))
    k: tuple[float, float] = field(
        default=(0.4, 0.4), metadata=_key("k", "1/s", length=2, gt=0)
    )
    path_exponent: float = field(
        default=2.0, metadata=_key("path_exponent", None, ge=2)
    )
    feedforward: str = field(
        default="increment",
        metadata=_key("feedforward", None, choices=("increment", "derivative")),
    )
    filter: str = field(
        default="ekf",
        metadata=_key("filter", None, choices=("ekf", "ukf", "ekf_fused")),
    )
    prior_pose: tuple[float, float, float] | None = field(
        default=None, metadata=_pose_meta("prior_pose")
    )
    prior_sigma: tuple[float, float, float] = field(
        default=(0.05, 0.05, 2 * _DEG), metadata=_pose_meta("prior_sigma", gt=0)
    )
    process_sigma: tuple[float, float, float] = field(
        default=(0.005, 0.005, 0.2 * _DEG),
        metadata=_pose_meta("process_sigma", gt=0),
    )
    measurement_noise: str = field(
        default="fixed",
        metadata=_key("measurement_noise", None, choices=("fixed", "estimated")),
    )
    measurement_sigma: float = field(
        default=0.01, metadata=_key("measurement_sigma", None, gt=0)
    )


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Convergence tolerances on the final true pose.

    ``position`` (m) and ``orientation`` (rad).
    """

    position: float = field(default=0.02, metadata=_key("position_m", "m", gt=0))
    orientation: float = field(
        default=1.0 * _DEG, metadata=_key("orientation_deg", "deg", scale=_DEG, gt=0)
    )


@dataclass(frozen=True, slots=True)
class Scenario:
    """A whole closed-loop run: ``scheme`` "ib" or "pb", ``duration`` (s), ``seed``."""

    scheme: str = field(metadata=_key("scheme", None, choices=("ib", "pb")))
    duration: float = field(metadata=_key("duration_s", "s", gt=0))
    robot: RobotParams
    seed: int = field(default=0, metadata=_key("seed", None, integer=True, ge=0))
    scene: SceneParams = field(default_factory=SceneParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    camera: CameraParams = field(default_factory=CameraParams)
    ib: IBParams = field(default_factory=IBParams)
    pb: PBParams = field(default_factory=PBParams)
    tolerances: Tolerances = field(default_factory=Tolerances)

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with top-level fields or ``robot__x0``-style nested fields changed."""
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            if "__" in name:
                table, key = name.split("__", 1)
                nested.setdefault(table, {})[key] = value
            else:
                top[name] = value
        try:
            for table, values in nested.items():
                if table not in _TABLES:
                    raise TypeError(f"no table {table!r}")
                top[table] = replace(getattr(self, table), **values)
            new = replace(self, **top)
        except TypeError as exc:
            raise ValueError(f"bad override {sorted(changes)}: {exc}") from None
        return validate(new)


_TABLES = {
    "robot": RobotParams,
    "scene": SceneParams,
    "sensor": SensorParams,
    "camera": CameraParams,
    "ib": IBParams,
    "pb": PBParams,
    "tolerances": Tolerances,
}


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
    return sc


def parse_scenario(data: dict[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML; ``ValueError`` names a bad key."""
    return validate(_build(Scenario, data, ""))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The scenario file.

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
    data.pop("sweep", None)  # the campaign table, read by tt1d_ctrl.campaign
    try:
        return parse_scenario(data)
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from None


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Rebuild a :class:`Scenario` from ``dataclasses.asdict`` output (SI, radians).

    This is the inverse of what ``scenario.json`` in a run folder holds; lists become
    tuples again. A table missing from ``data`` (a run folder written before that
    table existed) takes its defaults. Use :func:`load_scenario` for user-written TOML.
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
