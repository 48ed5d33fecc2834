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

from tt1d_ctrl.geometry.recovery import heading1_candidates_batch

__all__ = ["GRID_POINTS", "Camera1Heading", "votes_batch"]

#: Width (rad) of the kernel that finds the mode of the candidates.
KERNEL = math.radians(2.0)
#: Grid step (rad) on which the mode is searched.
GRID = math.radians(0.25)


def _half_turn(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles modulo pi, in [-pi/2, pi/2)."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def _half_turn_near(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`_half_turn` of angles in (-pi, pi), the same numbers without fmod.

    NumPy's ``%`` is ``fmod`` (slow: a few tens of ns an element) plus the divisor
    for a negative remainder; in this range that is one exact subtraction
    (Sterbenz) or that addition. A new array.
    """
    r = a + math.pi / 2  # in (-pi/2, 3 pi/2)
    r -= math.pi * (r >= math.pi)
    r += math.pi * (r < 0.0)
    r -= math.pi / 2
    return r


#: The grid on which the mode is searched, [-pi/2, pi/2) by GRID (rad).
_GRID = np.arange(-math.pi / 2, math.pi / 2, GRID)
_GRID.setflags(write=False)
#: Its number of points.
GRID_POINTS = _GRID.shape[0]


def votes_batch(N: NDArray[np.float64]) -> list[NDArray[np.float64] | None]:
    """The kernel votes on the grid of each tensor's candidates for ``phi1``.

    What :meth:`Camera1Heading.add` adds to its density for one tensor, for many
    at once (the batched simulator's); element by element the same operations, so
    each row is what the tensor alone gives, bit for bit.

    Parameters
    ----------
    N : ndarray, shape (B, 8)
        Determined tensors (any scale and sign).

    Returns
    -------
    list of (ndarray, shape (GRID_POINTS,)) or None
        Per tensor the sum over its one or two candidates of the Gaussian kernel of
        width :data:`KERNEL` around each; None where the poses cannot be recovered
        (a degenerate configuration, or a tensor that is not finite).
    """
    phi, count, why = heading1_candidates_batch(N)  # in [-pi/2, pi/2)
    d = _half_turn_near(_GRID[None, None, :] - phi[:, :, None])  # (B, 2, G)
    d /= KERNEL
    np.square(d, out=d)
    d *= -0.5
    np.exp(d, out=d)
    votes = d[:, 0]
    two = count == 2
    votes[two] += d[two, 1]
    return [None if w >= 0 else v for v, w in zip(votes, why, strict=True)]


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
        self._grid = _GRID
        self._score = np.zeros_like(self._grid)  # kernel density of the candidates
        self._preloaded: tuple[NDArray[np.float64], NDArray | None] | None = None

    def preload(
        self, N: NDArray[np.float64], votes: NDArray[np.float64] | None
    ) -> None:
        """Give the votes of ``N`` computed elsewhere, for :meth:`add` of that ``N``.

        The batched simulator computes the votes of all its runs' tensors at once
        (:func:`votes_batch`); the next :meth:`add` uses them if it is given the same
        ``N``, and computes its own otherwise.

        Parameters
        ----------
        N : ndarray, shape (8,)
            The tensor the votes are of.
        votes : ndarray, shape (G,), or None
            Its row of :func:`votes_batch` (None: its poses cannot be recovered).
        """
        self._preloaded = (N, votes)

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
        pre = self._preloaded
        if pre is not None and np.array_equal(pre[0], N):
            votes = pre[1]
        else:
            t = np.asarray(N, dtype=float)
            if t.shape != (8,) or not np.isfinite(t).all():
                raise ValueError(f"N must be 8 finite numbers, got shape {t.shape}")
            votes = votes_batch(t[None])[0]
        self._preloaded = None
        if votes is None:  # the poses cannot be recovered: skipped
            return self.value
        self._score += votes
        self._used += 1
        if self._used >= self.minimum:
            self.value = float(self._grid[int(np.argmax(self._score))])
        return self.value
