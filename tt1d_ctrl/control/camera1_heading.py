"""The heading of camera 1 from the tensor, for the image-based law's decoupling matrix.

The decoupling matrix of law (7) and the forward distance used by the settling step
(:mod:`tt1d_ctrl.control.sliding_mode`) depend on ``phi1``, the heading of camera 1
in the target's frame (theory §4). The paper sets ``phi1 := 0`` in the controller
(harmless for the sign of D21, theory E2, but the matrix is then wrong by the
rotation ``phi1``). An angle is scale-free, so the tensor determines it: pose recovery
(theory §9) gives, for each determined tensor, candidates for ``phi1`` from its two
roots, each modulo ``pi``. The true root is the same at every step, the false one
moves with camera 2: over the first determined steps the true value is the mode of
all candidates. Each candidate is taken modulo ``pi`` into ``[-pi/2, pi/2)``, the
representative for which the paper's positive stand-in ``T_N`` of the normaliser has
the right sign (the sign condition of theory §4: the target in front of camera 1).
No ground truth and no metric information is used.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.recovery import heading1_candidates

__all__ = ["Camera1Heading"]

#: Width (rad) of the kernel that finds the mode of the candidates.
KERNEL = math.radians(2.0)
#: Grid step (rad) on which the mode is searched.
GRID = math.radians(0.25)


def _half_turn(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles modulo pi, in [-pi/2, pi/2)."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


class Camera1Heading:
    """Running estimate of camera 1's heading from determined tensors.

    Parameters
    ----------
    samples : int
        Number of determined tensors used; later ones are ignored (near the target
        the estimate degenerates, theory E12, and ``phi1`` is constant).
    minimum : int
        Number of determined tensors before :attr:`value` is available.

    Attributes
    ----------
    value : float or None
        The estimate (rad), or None before ``minimum`` tensors were added.
    """

    def __init__(self, samples: int = 40, minimum: int = 5) -> None:
        if not 1 <= minimum <= samples:
            raise ValueError(f"need 1 <= minimum <= samples, got {minimum}, {samples}")
        self.samples = samples
        self.minimum = minimum
        self._used = 0
        self.value: float | None = None
        self._grid = np.arange(-math.pi / 2, math.pi / 2, GRID)
        self._score = np.zeros_like(self._grid)  # kernel density of the candidates

    @property
    def used(self) -> int:
        """Number of determined tensors used so far."""
        return self._used

    @property
    def complete(self) -> bool:
        """Whether ``samples`` tensors have been used (the estimate is frozen)."""
        return self._used >= self.samples

    def add(self, N: NDArray[np.float64]) -> float | None:
        """Use one determined tensor; return the current estimate.

        Parameters
        ----------
        N : ndarray, shape (8,)
            A determined tensor (any scale and sign).

        Returns
        -------
        float or None
            The estimate (rad) in ``[-pi/2, pi/2)``, or None while fewer than
            ``minimum`` tensors gave candidates. A tensor whose poses cannot be
            recovered (a degenerate configuration) is skipped.
        """
        if self.complete:
            return self.value
        try:
            candidates = heading1_candidates(N)  # one vote per root
        except DegenerateGeometryError:
            return self.value
        d = _half_turn(self._grid[:, None] - candidates[None, :])
        self._score += np.exp(-0.5 * (d / KERNEL) ** 2).sum(axis=1)
        self._used += 1
        if self._used >= self.minimum:
            self.value = float(self._grid[int(np.argmax(self._score))])
        return self.value
