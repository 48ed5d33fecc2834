"""Scenario files: every parameter of a closed-loop run, with units, validated.

A scenario is a TOML file (see ``sims/``) whose keys carry their unit in their name
(``duration_s``, ``noise_deg``, ``x0 = [x_m, y_m, phi_deg]``). :func:`load_scenario`
turns it into frozen dataclasses in SI units and radians; anything unknown, missing,
non-finite, of the wrong type or out of range raises ``ValueError`` with a one-line
message naming the key (``robot.x0``) and what is expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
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
    ahead of the axle (m); ``ell_error`` (m) error of the offset the controllers and
    the filter assume (they use :attr:`ell_model` ``= ell + ell_error``, the robot
    moves with ``ell``); ``v_max`` (m/s), ``omega_max`` (rad/s) velocity limits;
    ``actuation_rate`` (Hz) highest rate at which the robot accepts a new command;
    ``noise_v`` (m/s), ``noise_omega`` (rad/s) standard deviations of actuator noise.
    """

    x0: tuple[float, float, float] = field(metadata=_pose_meta("x0"))
    ell: float = field(default=0.0, metadata=_key("ell_m", "m"))
    ell_error: float = field(default=0.0, metadata=_key("ell_error_m", "m"))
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

    @property
    def ell_model(self) -> float:
        """The offset (m) the controllers and the filter use: ``ell + ell_error``."""
        return self.ell + self.ell_error


@dataclass(frozen=True, slots=True)
class SceneParams:
    """Landmarks and the auxiliary view.

    ``points`` (n, 3) landmark positions (m, height ignored by the ideal sensor), given
    explicitly or drawn (``count`` points uniformly in an annulus ``radius_min`` to
    ``radius_max`` around the origin, within the ``sector`` of directions (rad, CCW
    from the target's forward +y axis, as headings are; the whole circle by default:
    a forward-looking pinhole needs the landmarks ahead), heights in ``height``) with
    ``seed``.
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
    sector: tuple[float, float] = field(
        default=(-math.pi, math.pi),
        metadata=_key("sector_deg", "[deg, deg]", scale=_DEG, length=2),
    )
    seed: int = field(default=1, metadata=_key("seed", None, integer=True, ge=0))
    camera1: str = field(
        default="initial", metadata=_key("camera1", None, choices=("initial", "pose"))
    )
    camera1_pose: tuple[float, float, float] | None = field(
        default=None, metadata=_pose_meta("camera1_pose")
    )

    def landmarks(self) -> np.ndarray:
        """Landmark positions, shape (n, 3), metres.

        Returns
        -------
        ndarray, shape (n, 3)
            ``points`` if given; otherwise ``count`` points drawn with ``seed``,
            uniform in area in the annulus ``radius_min`` to ``radius_max`` (m) about
            the origin and in the ``sector`` of directions, heights uniform in
            ``height`` (m). The same on every call.
        """
        if self.points:
            return np.array(self.points, dtype=float)
        rng = np.random.default_rng(self.seed)
        r = np.sqrt(rng.uniform(self.radius_min**2, self.radius_max**2, self.count))
        lo, hi = self.sector
        if hi - lo >= 2 * math.pi - 1e-9:  # the whole circle (the draw of old)
            a = rng.uniform(-math.pi, math.pi, self.count)
        else:  # directions CCW from +y: (-sin, cos) = (cos, sin) of 90 deg more
            a = rng.uniform(lo, hi, self.count) + math.pi / 2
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
    ``"rendered"`` (markers rendered into 8-bit images, matched, tracked and turned into
    bearings with the projection centre only; ``sensor.noise_deg``, ``outlier_fraction``
    and ``dropout_fraction`` are then unused: the errors are those of the image chain).
    ``model``: ``"omni"`` (unified sphere model, ``cv2.omnidir`` conventions) or
    ``"perspective"`` (pinhole looking forward). ``calibration``: a
    ``cv2.omnidir.calibrate`` result (``.yml``/``.xml``/``.npz``, path relative to the
    working folder) that replaces ``focal``, ``center``, ``xi``, ``distortion`` and
    ``image_size``. ``image_size`` (px), ``center`` projection centre (px), ``focal``
    (px; None: 130 omni, 400 perspective), ``xi``, ``distortion`` (k1, k2, p1, p2),
    ``center_error`` (px) error of the projection centre the robot knows: images are
    made with ``center``, bearings computed from ``center + center_error`` (with ``mode
    = "ideal"`` too: the landmarks are then projected with the omnidirectional model,
    and each bearing moves as the pixel's image angle about the wrong centre does),
    ``height`` of the viewpoint above the ground (m), ``mirrored`` (a camera looking up
    into the mirror: the image is a mirror image of a top view), ``forward`` image angle
    of the heading (rad, from +u towards +v), ``rim_radius``/``blind_radius`` of the
    mirror's annulus (px). Rendering: ``marker_size`` (m), ``noise`` (grey levels),
    ``blur`` (px); an ``occluder_width`` wedge (rad) fixed to the robot at
    ``occluder_bearing`` (rad) from ``occluder_start`` (s); random occlusions of
    ``occlusion_fraction`` of the time, ``occlusion_frames`` long on average. Tracking:
    ``detector``, ``max_tracks``, ``min_tracks`` (fewer verified tracks stop the run),
    ``redetect_every`` (frames), ``ransac_threshold`` (rad) of the per-step verification
    (the image chain's bearings are accurate to ~0.1 deg;
    ``sensor.ransac_threshold_deg`` suits the ideal sensor's noise).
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
    center_error: tuple[float, float] = field(
        default=(0.0, 0.0), metadata=_key("center_error_px", "px", length=2)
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
    of the paper, :mod:`tt1d_ctrl.control.alignment`): turn in place towards the target,
    at ``align_gain`` (1/s) on its bearing, before law (7) starts.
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
        from tt1d_ctrl.sim.scenario_io import validate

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


_IO_NAMES = ("load_scenario", "parse_scenario", "scenario_from_dict", "validate")


def __getattr__(name: str) -> Any:
    # Reading and validation live in tt1d_ctrl.sim.scenario_io (which imports this
    # module); they are also reachable here, the scenario's public API in one place.
    if name in _IO_NAMES:
        from tt1d_ctrl.sim import scenario_io

        return getattr(scenario_io, name)
    raise AttributeError(f"module 'tt1d_ctrl.sim.scenario' has no attribute {name!r}")
