"""Reading a ``cv2.omnidir.calibrate`` result into an :class:`OmniCamera`.

OpenCV's omnidirectional calibration writes ``K``, ``xi``, ``D`` and the image size
to a YAML/XML file (``cv2.FileStorage``) or, saved from Python, to ``.npz``; the mount
of the camera on the robot (height, mirror, forward direction, annulus) is not part of
it and is given separately.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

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
        ``rim_radius``, ``blind_radius``).

    Returns
    -------
    OmniCamera

    Raises
    ------
    ValueError
        Missing file, unknown format, or a missing or invalid parameter.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such calibration file")
    values: dict[str, Any] = {}
    if p.suffix == ".npz":
        with np.load(p) as data:
            values = {k: data[k] for k in data.files}
    elif p.suffix in (".yml", ".yaml", ".xml", ".json"):
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
        try:
            for name in _CALIBRATION_NODES:
                node = fs.getNode(name)
                if node.empty():
                    continue
                if node.isReal() or node.isInt():
                    values[name] = node.real()
                elif node.isSeq():
                    values[name] = [node.at(i).real() for i in range(node.size())]
                else:
                    values[name] = node.mat()
        finally:
            fs.release()
    else:
        raise ValueError(f"{p}: expected .npz, .yml, .yaml, .xml or .json")

    def get(*names: str) -> Any:
        for n in names:
            if n in values:
                return values[n]
        raise ValueError(f"{p}: missing {' or '.join(names)}")

    K, xi, D = get("K", "camera_matrix"), get("xi"), get("D", "distortion_coefficients")
    if "image_width" in values and "image_height" in values:
        size = (values["image_width"], values["image_height"])
    else:
        size = get("image_size", "size")
    try:
        return OmniCamera.from_omnidir(K, xi, D, np.asarray(size, float), **mount)
    except (TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"{p}: invalid calibration ({exc})") from None
