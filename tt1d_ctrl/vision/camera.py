"""Camera models: a central catadioptric camera (unified sphere model) and a pinhole.

The public namespace of the camera models, each in a module of its own:

- :mod:`tt1d_ctrl.vision.camera_base`: the local frame and the pixel conventions, the
  :class:`Camera` protocol, :func:`bearing_from_pixel` (weak calibration) and the
  helpers the models share (``local_coordinates``);
- :mod:`tt1d_ctrl.vision.omni_camera`: :class:`OmniCamera` (the unified sphere model in
  ``cv2.omnidir`` form, the mirror flip) and :func:`load_omnidir_calibration`;
- :mod:`tt1d_ctrl.vision.perspective_camera`: :class:`PerspectiveCamera`, the pinhole
  (OpenCV's pinhole model), and :func:`load_pinhole_calibration`.

Users import from here (``from tt1d_ctrl.vision.camera import OmniCamera``). The model
modules import :mod:`tt1d_ctrl.vision.camera_base`, never this module, so re-exporting
them here makes no import cycle.
"""

from tt1d_ctrl.vision.camera_base import PAPER_CENTER as PAPER_CENTER
from tt1d_ctrl.vision.camera_base import PAPER_SIZE as PAPER_SIZE
from tt1d_ctrl.vision.camera_base import Camera, bearing_from_pixel
from tt1d_ctrl.vision.camera_base import local_coordinates as local_coordinates
from tt1d_ctrl.vision.omni_calibration import load_omnidir_calibration
from tt1d_ctrl.vision.omni_camera import OmniCamera
from tt1d_ctrl.vision.perspective_calibration import load_pinhole_calibration
from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera

__all__ = [
    "Camera",
    "OmniCamera",
    "PerspectiveCamera",
    "bearing_from_pixel",
    "load_omnidir_calibration",
    "load_pinhole_calibration",
]
