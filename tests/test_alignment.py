"""The target's bearing from a tensor after a straight motion, by pose recovery."""

from __future__ import annotations

import numpy as np
import pytest

from tt1d_ctrl.control.alignment import target_bearing_after_straight_motion
from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.tensor import tensor_from_poses


def test_bearing_matches_the_truth_for_random_straight_motions(rng):
    for _ in range(200):
        phi = rng.uniform(-1.2, 1.2)
        c1 = np.array([*rng.uniform([-1.5, -3.0], [1.5, -0.8]), phi])
        d = rng.uniform(0.02, 0.4)
        c2 = c1 + d * np.array([-np.sin(phi), np.cos(phi), 0.0])
        T = tensor_from_poses(c1, c2)
        T = T * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10.0)  # any scale and sign
        true = bearings(c2, np.zeros((1, 2)))[0]
        # Exact data: the chosen candidate reproduces the truth to round-off.
        np.testing.assert_allclose(
            target_bearing_after_straight_motion(T), true, rtol=0, atol=1e-7
        )


def test_camera_2_at_camera_1_is_degenerate():
    c1 = np.array([-0.5, -1.5, 0.2])
    with pytest.raises(DegenerateGeometryError):
        target_bearing_after_straight_motion(tensor_from_poses(c1, c1))
