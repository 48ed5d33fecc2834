"""The scene of a run: its landmarks and the auxiliary view (the ``[scene]`` table).

Landmarks are given as points or drawn, reproducibly, in an annulus about the
target; camera 1 is the start view (as in the paper) or a stated pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tt1d_ctrl.params import DEG, check_fields, key, pose_key

__all__ = ["SceneParams"]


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
        default=(), metadata=key("points", "[m, m, m]", points=True)
    )
    count: int = field(default=60, metadata=key("count", None, integer=True, ge=5))
    radius_min: float = field(default=1.5, metadata=key("radius_min_m", "m", gt=0))
    radius_max: float = field(default=4.0, metadata=key("radius_max_m", "m", gt=0))
    height: tuple[float, float] = field(
        default=(0.5, 2.5), metadata=key("height_m", "[m, m]", length=2)
    )
    sector: tuple[float, float] = field(
        default=(-math.pi, math.pi),
        metadata=key("sector_deg", "[deg, deg]", scale=DEG, length=2),
    )
    seed: int = field(default=1, metadata=key("seed", None, integer=True, ge=0))
    camera1: str = field(
        default="initial", metadata=key("camera1", None, choices=("initial", "pose"))
    )
    camera1_pose: tuple[float, float, float] | None = field(
        default=None, metadata=pose_key("camera1_pose")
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

    def __post_init__(self) -> None:
        check_fields(self, "scene.")
