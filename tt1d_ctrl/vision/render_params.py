"""The parameters of the rendered world: :class:`RenderParams`.

How the markers look, the image noise and blur, and the occlusions that
:class:`~tt1d_ctrl.vision.render.Renderer` draws.

Occlusion. ``occluder_width`` is an opaque wedge fixed to the robot (a mast, a
person walking along), centred on ``occluder_bearing``, present from
``occluder_start`` (frame count times ``period``, in s). ``occlusion_fraction`` hides
markers at random: each is hidden in episodes whose mean length is
``occlusion_frames`` frames, and hidden that share of the time.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RenderParams"]


@dataclass(frozen=True, slots=True)
class RenderParams:
    """How the world looks.

    Attributes
    ----------
    marker_size : float
        Side of each square marker (m).
    noise : float
        Standard deviation of the additive image noise (grey levels).
    blur : float
        Standard deviation of a Gaussian blur (px); 0 for none.
    occluder_width, occluder_bearing : float
        Width and centre of an opaque wedge fixed to the robot (rad, theory §1 bearing).
    occluder_start : float
        Time from which the wedge is there (s).
    occlusion_fraction : float
        Share of the time each marker is hidden at random, in [0, 1).
    occlusion_frames : float
        Mean length of a random occlusion (frames), >= 1.
    period : float
        Time between frames (s), to time the occluder.
    max_marker_px : float
        Markers seen larger than this (px) are not drawn (too close to be features).
    seed : int
        Seed of the patterns, of the noise and of the random occlusions.
    """

    marker_size: float = 0.4
    noise: float = 2.0
    blur: float = 0.0
    occluder_width: float = 0.0
    occluder_bearing: float = 0.0
    occluder_start: float = 0.0
    occlusion_fraction: float = 0.0
    occlusion_frames: float = 10.0
    period: float = 0.1
    max_marker_px: float = 120.0
    seed: int = 0
