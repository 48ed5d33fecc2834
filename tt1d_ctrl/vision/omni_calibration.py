"""Reading a ``cv2.omnidir.calibrate`` result into an :class:`OmniCamera`.

OpenCV's omnidirectional calibration writes ``K``, ``xi``, ``D`` and the image size
to a YAML/XML file (``cv2.FileStorage``) or, saved from Python, to ``.npz``; the mount
of the camera on the robot (height, mirror, forward direction, annulus) is not part of
it and is given separately.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.vision._calibration_file import read_calibration
from tt1d_ctrl.vision.omni_camera import OmniCamera

__all__ = ["load_omnidir_calibration"]


_CALIBRATION_NODES = (
    "K camera_matrix xi D distortion_coefficients image_size size image_width "
    "image_height"
).split()


def load_omnidir_calibration(path: str | Path, **mount: Any) -> OmniCamera:
    """Load a ``cv2.omnidir.calibrate`` result saved to a file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` with arrays ``K``, ``xi``, ``D`` and ``image_size`` (or ``size``), or
        an OpenCV ``FileStorage`` file (``.yml``, ``.yaml``, ``.xml``, ``.json``) with
        nodes ``K`` (or ``camera_matrix``), ``xi``, ``D`` (or
        ``distortion_coefficients``) and ``image_width``/``image_height`` (or
        ``image_size``).
    **mount
        Mounting of :class:`OmniCamera` (``height``, ``mirrored``, ``forward``,
        ``rim_radius``, ``blind_radius``) and its ``bearing_method``.

    Returns
    -------
    OmniCamera

    Raises
    ------
    ValueError
        Missing file, unknown format, or a missing or invalid parameter.
    """
    found = read_calibration(path, tuple(_CALIBRATION_NODES))
    K = found.get("K", "camera_matrix")
    xi = found.get("xi")
    D = found.get("D", "distortion_coefficients")
    size = found.image_size()
    try:
        return OmniCamera.from_omnidir(K, xi, D, np.asarray(size, float), **mount)
    except (TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"{found.path}: invalid calibration ({exc})") from None
