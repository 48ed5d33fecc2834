"""Shared fixtures and independent oracles for the tests."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """The only source of randomness in the tests: seeded, so every run is the same."""
    return np.random.default_rng(20261212)


def tensor_oracle(c1, c2) -> np.ndarray:
    """Eq. (4) of the paper typed in by hand (theory §2): an oracle independent of the
    sympy derivation and of the generated code."""
    x1, y1, p1 = c1
    x2, y2, p2 = c2
    s1, c1_ = np.sin(p1), np.cos(p1)
    s2, c2_ = np.sin(p2), np.cos(p2)
    tx1, ty1 = -x1 * c1_ - y1 * s1, x1 * s1 - y1 * c1_
    tx2, ty2 = -x2 * c2_ - y2 * s2, x2 * s2 - y2 * c2_
    return np.array(
        [
            ty1 * s2 - ty2 * s1,
            -ty1 * c2_ + ty2 * c1_,
            ty1 * c2_ + tx2 * s1,
            ty1 * s2 - tx2 * c1_,
            -tx1 * s2 - ty2 * c1_,
            tx1 * c2_ - ty2 * s1,
            -tx1 * c2_ + tx2 * c1_,
            -tx1 * s2 + tx2 * s1,
        ]
    )


#: The five scene points of theory §10.
THEORY_POINTS = np.array(
    [[2.0, 3.0], [-1.5, 4.0], [3.0, -2.0], [-4.0, -1.0], [0.5, 5.0]]
)
