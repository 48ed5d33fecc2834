"""The camera's parameters (``[camera]``): model, calibration, rendering, tracking.

:func:`make_camera` turns the table into the camera model it describes and
:func:`known_camera` into the model the robot knows (with its ``center_error``); the
camera models themselves (:mod:`tt1d_ctrl.vision.camera`) take plain numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from tt1d_ctrl.params import DEG, check_fields, key

if TYPE_CHECKING:  # the models import OpenCV: loaded when a camera is made
    from tt1d_ctrl.vision.camera_base import Camera

__all__ = [
    "CameraParams",
    "bearing_method",
    "focal_lengths",
    "known_camera",
    "make_camera",
]


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Where the bearings come from: the ideal sensor, or rendered camera images.

    ``mode``: ``"ideal"`` (bearings of the landmarks with the ``[sensor]`` errors) or
    ``"rendered"`` (markers rendered into 8-bit images, matched, tracked and turned into
    bearings as ``bearings`` says; ``sensor.noise_deg``, ``outlier_fraction``
    and ``dropout_fraction`` are then unused: the errors are those of the image chain).
    ``model``: ``"omni"`` (unified sphere model, ``cv2.omnidir`` conventions) or
    ``"perspective"`` (pinhole looking forward, OpenCV's pinhole model). ``bearings``:
    "centre" (the weak calibration: the image angle about the projection centre for
    omni, the paper's; ``u_n = (u - cx) / fx`` for perspective), "calibrated" (the
    exact unprojection of the whole model) or "auto" (the default: calibrated when a
    ``calibration`` file is loaded, else centre). ``calibration``: a
    ``cv2.omnidir.calibrate`` (omni) or ``cv2.calibrateCamera`` (perspective) result
    (``.yml``/``.xml``/``.npz``, path relative to the working folder) that replaces
    ``focal``, ``center``, ``skew``, ``xi``, ``distortion``, ``k3`` and
    ``image_size``. ``image_size`` (px), ``center`` projection centre (px), ``focal``
    (px; None: 130 omni, 400 perspective), ``skew`` ``K[0, 1]`` (px), ``xi`` (omni),
    ``distortion`` (k1, k2, p1, p2), ``k3`` (perspective only),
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
        default="ideal", metadata=key("mode", None, choices=("ideal", "rendered"))
    )
    model: str = field(
        default="omni", metadata=key("model", None, choices=("omni", "perspective"))
    )
    calibration: str = field(default="", metadata=key("calibration", None, text=True))
    bearings: str = field(
        default="auto",
        metadata=key("bearings", None, choices=("auto", "centre", "calibrated")),
    )
    image_size: tuple[float, float] = field(
        default=(800.0, 600.0), metadata=key("image_size_px", "px", length=2, gt=0)
    )
    center: tuple[float, float] = field(
        default=(404.0, 316.0), metadata=key("center_px", "px", length=2)
    )
    focal: tuple[float, float] | None = field(
        default=None, metadata=key("focal_px", "px", length=2, gt=0)
    )
    skew: float = field(default=0.0, metadata=key("skew_px", "px"))
    xi: float = field(default=0.9, metadata=key("xi", None, ge=0))
    distortion: tuple[float, float, float, float] = field(
        default=(0.0, 0.0, 0.0, 0.0), metadata=key("distortion", None, length=4)
    )
    k3: float = field(default=0.0, metadata=key("k3", None))
    height: float = field(default=1.0, metadata=key("height_m", "m"))
    mirrored: bool = field(default=True, metadata=key("mirrored", None, boolean=True))
    forward: float = field(
        default=-math.pi / 2, metadata=key("forward_deg", "deg", scale=DEG)
    )
    center_error: tuple[float, float] = field(
        default=(0.0, 0.0), metadata=key("center_error_px", "px", length=2)
    )
    rim_radius: float = field(default=280.0, metadata=key("rim_px", "px", gt=0))
    blind_radius: float = field(default=30.0, metadata=key("blind_px", "px", ge=0))
    marker_size: float = field(default=0.4, metadata=key("marker_size_m", "m", gt=0))
    noise: float = field(default=2.0, metadata=key("noise_grey", "grey", ge=0))
    blur: float = field(default=0.0, metadata=key("blur_px", "px", ge=0))
    occluder_width: float = field(
        default=0.0, metadata=key("occluder_deg", "deg", scale=DEG, ge=0)
    )
    occluder_bearing: float = field(
        default=0.0, metadata=key("occluder_bearing_deg", "deg", scale=DEG)
    )
    occluder_start: float = field(
        default=0.0, metadata=key("occluder_start_s", "s", ge=0)
    )
    occlusion_fraction: float = field(
        default=0.0, metadata=key("occlusion_fraction", None, ge=0, lt=1)
    )
    occlusion_frames: float = field(
        default=10.0, metadata=key("occlusion_frames", None, ge=1)
    )
    detector: str = field(
        default="sift",
        metadata=key("detector", None, choices=("sift", "orb", "akaze")),
    )
    max_tracks: int = field(
        default=100, metadata=key("max_tracks", None, integer=True, ge=5)
    )
    min_tracks: int = field(
        default=8, metadata=key("min_tracks", None, integer=True, ge=5)
    )
    redetect_every: int = field(
        default=10, metadata=key("redetect_every", None, integer=True, ge=1)
    )
    ransac_threshold: float = field(
        default=0.5 * DEG,
        metadata=key("ransac_threshold_deg", "deg", scale=DEG, gt=0),
    )

    def __post_init__(self) -> None:
        check_fields(self, "camera.")
        if self.k3 != 0 and self.model == "omni":
            raise ValueError(
                f"camera.k3 = {self.k3}: the omnidirectional model's distortion is "
                "(k1, k2, p1, p2) only (camera.distortion)"
            )


def bearing_method(p: CameraParams) -> str:
    """How the camera turns pixels into bearings (either model).

    Parameters
    ----------
    p : CameraParams
        Its ``bearings``: "centre" (the weak calibration: the projection centre only
        for omni, the paper's; ``cx`` and ``fx`` for perspective), "calibrated" (the
        exact unprojection of the whole model) or "auto" (calibrated when a
        ``calibration`` file is loaded, else centre).

    Returns
    -------
    str
        ``"centre"`` or ``"calibrated"``.
    """
    if p.bearings == "auto":
        return "calibrated" if p.calibration else "centre"
    return p.bearings


def focal_lengths(p: CameraParams) -> tuple[float, float]:
    """The focal lengths ``(fx, fy)`` (px) of the model: ``focal`` or its default.

    Parameters
    ----------
    p : CameraParams
        The ``[camera]`` table (a ``calibration`` file's focal lengths are not read).

    Returns
    -------
    tuple of float
        ``focal``; when None, (130, 130) for omni and (400, 400) for perspective.
    """
    if p.focal is not None:
        return p.focal
    return (400.0, 400.0) if p.model == "perspective" else (130.0, 130.0)


def make_camera(p: CameraParams) -> Camera:
    """The camera model a ``[camera]`` table describes.

    Parameters
    ----------
    p : CameraParams
        Model, intrinsics (or a ``cv2.omnidir`` or ``cv2.calibrateCamera``
        calibration file), bearing method and mounting.

    Returns
    -------
    OmniCamera or PerspectiveCamera
    """
    from tt1d_ctrl.vision.omni_calibration import load_omnidir_calibration
    from tt1d_ctrl.vision.omni_camera import OmniCamera
    from tt1d_ctrl.vision.perspective_calibration import load_pinhole_calibration
    from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera

    size = (round(p.image_size[0]), round(p.image_size[1]))
    f = focal_lengths(p)
    K = np.array([[f[0], p.skew, p.center[0]], [0.0, f[1], p.center[1]], [0, 0, 1]])
    method = bearing_method(p)
    if p.model == "perspective":
        if p.calibration:
            return load_pinhole_calibration(
                p.calibration, bearing_method=method, height=p.height
            )
        D = np.array([*p.distortion, p.k3])
        return PerspectiveCamera(
            K=K, D=D, image_size=size, height=p.height, bearing_method=method
        )
    mount: dict[str, Any] = {
        "bearing_method": method,
        "height": p.height,
        "mirrored": p.mirrored,
        "forward": p.forward,
        "rim_radius": p.rim_radius,
        "blind_radius": p.blind_radius,
    }
    if p.calibration:
        return load_omnidir_calibration(p.calibration, **mount)
    return OmniCamera(K=K, xi=p.xi, D=np.array(p.distortion), image_size=size, **mount)


def known_camera(p: CameraParams) -> Camera:
    """The camera model the robot knows: :func:`make_camera` with ``center_error``.

    Its projection centre is ``center + center_error`` (px); images are made with the
    true model of :func:`make_camera`, bearings computed with this one.

    Parameters
    ----------
    p : CameraParams
        The ``[camera]`` table.

    Returns
    -------
    OmniCamera or PerspectiveCamera
        The same model as :func:`make_camera` (that very model when the error is 0).
    """
    from tt1d_ctrl.vision.omni_camera import OmniCamera
    from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera

    true = make_camera(p)
    if not any(p.center_error):
        return true
    assert isinstance(true, OmniCamera | PerspectiveCamera)
    K = true.K.copy()
    K[0, 2] += p.center_error[0]
    K[1, 2] += p.center_error[1]
    return replace(true, K=K)
