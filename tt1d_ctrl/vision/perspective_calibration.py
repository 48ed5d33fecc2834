"""Reading a ``cv2.calibrateCamera`` result into a :class:`PerspectiveCamera`.

OpenCV's pinhole calibration gives the camera matrix, the distortion coefficients
``(k1, k2, p1, p2[, k3])`` and the image size; its sample program writes them to a
YAML/XML file (``camera_matrix``, ``distortion_coefficients``, ``image_width``,
``image_height``), and from Python they are easily saved to ``.npz``. The mounting
(height of the optical centre) is given separately.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.vision._calibration_file import read_calibration
from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera

__all__ = ["load_pinhole_calibration"]

_CALIBRATION_NODES = (
    "K camera_matrix D dist_coeffs distortion_coefficients image_size size "
    "image_width image_height"
).split()


def load_pinhole_calibration(path: str | Path, **mount: Any) -> PerspectiveCamera:
    """Load a ``cv2.calibrateCamera`` result saved to a file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` with arrays ``K`` (or ``camera_matrix``), ``D`` (or ``dist_coeffs``,
        ``distortion_coefficients``) and ``image_size`` (or ``size``), or an OpenCV
        ``FileStorage`` file (``.yml``, ``.yaml``, ``.xml``, ``.json``) with nodes of
        those names or ``image_width``/``image_height``.
    **mount
        ``height``, ``near`` and ``bearing_method`` of :class:`PerspectiveCamera`.

    Returns
    -------
    PerspectiveCamera

    Raises
    ------
    ValueError
        Missing file, unknown format, or a missing or invalid parameter (distortion
        beyond ``k3`` included).
    """
    found = read_calibration(path, tuple(_CALIBRATION_NODES))
    K = found.get("K", "camera_matrix")
    D = found.get("D", "dist_coeffs", "distortion_coefficients")
    size = found.image_size()
    try:
        return PerspectiveCamera.from_calibration(
            K, D, np.asarray(size, float), **mount
        )
    except (TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"{found.path}: invalid calibration ({exc})") from None
