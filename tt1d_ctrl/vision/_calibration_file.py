"""Reading a saved OpenCV calibration: ``.npz`` or an OpenCV ``FileStorage`` file.

One concept: the named values of a calibration file, shared by the loaders of the
omnidirectional (:mod:`tt1d_ctrl.vision.omni_calibration`) and the pinhole
(:mod:`tt1d_ctrl.vision.perspective_calibration`) models.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

__all__ = ["CalibrationValues", "read_calibration"]


class CalibrationValues:
    """The values read from one calibration file, looked up by alternative names.

    Parameters
    ----------
    path : pathlib.Path
        The file, named in error messages.
    values : dict
        Node or array name -> value.
    """

    def __init__(self, path: Path, values: dict[str, Any]) -> None:
        self.path = path
        self.values = values

    def get(self, *names: str) -> Any:
        """The first of ``names`` that the file holds; ``ValueError`` if none.

        Parameters
        ----------
        *names : str
            Alternative names of one value (``"K", "camera_matrix"``).

        Returns
        -------
        object
            The value (an array, a list of numbers or a number).
        """
        for n in names:
            if n in self.values:
                return self.values[n]
        raise ValueError(f"{self.path}: missing {' or '.join(names)}")

    def image_size(self) -> Any:
        """``(width, height)`` (px): ``image_width``/``image_height`` or a size node.

        Returns
        -------
        object
            Two numbers, in any array shape.
        """
        v = self.values
        if "image_width" in v and "image_height" in v:
            return (v["image_width"], v["image_height"])
        return self.get("image_size", "size")


def read_calibration(path: str | Path, nodes: tuple[str, ...]) -> CalibrationValues:
    """Read a calibration saved as ``.npz`` or as an OpenCV ``FileStorage`` file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` (every array is read) or ``.yml``, ``.yaml``, ``.xml``, ``.json``
        (the nodes named in ``nodes`` that the file has).
    nodes : tuple of str
        The ``FileStorage`` nodes to look for.

    Returns
    -------
    CalibrationValues

    Raises
    ------
    ValueError
        Missing file or unknown format.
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
            for name in nodes:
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
    return CalibrationValues(p, values)
