"""RANSAC for the tensor estimate: MSAC over batched minimal samples (theory §8).

One concept: the robust loop that chooses the inliers, with the options of an
estimate it runs under (:class:`_Options`, the keywords of
:func:`tt1d_ctrl.geometry.estimation.estimate_tensor`, checked together). The
least-squares refits on the inliers are the caller's,
:mod:`tt1d_ctrl.geometry.estimation`.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry._linear_fit import NULL_K, _minimal_null_vectors
from tt1d_ctrl.geometry.bearing_errors import _Design, _errors

__all__: list[str] = []  # a private module: no public API

_BATCH: Final = 32  # RANSAC hypotheses solved and scored together


class _Options(NamedTuple):  # a NamedTuple: cheaper to build than a dataclass
    """Settings of one estimate (keywords of ``estimate_tensor``); ``check`` them."""

    calibrated: bool
    ransac: bool
    threshold: float
    confidence: float
    max_iterations: int
    error: str
    strict: bool
    rank_tol: float
    covariance: bool = False
    residuals: bool = True

    def check(self, n: int) -> None:
        k = 5 if self.calibrated else 7
        if n < k:
            method = "calibrated (5-point)" if self.calibrated else "7-point"
            raise DegenerateGeometryError(
                f"{method} estimation needs at least {k} bearing triplets, got {n}"
            )
        if self.error not in ("sampson", "transfer"):
            raise ValueError(f"error must be 'sampson' or 'transfer': {self.error!r}")
        ok = self.threshold > 0 and 0 < self.confidence < 1 and self.max_iterations >= 1
        if not ok:
            raise ValueError(
                "need threshold > 0 (rad), 0 < confidence < 1, max_iterations >= 1, "
                f"got {self.threshold}, {self.confidence}, {self.max_iterations}"
            )


def _ransac(d: _Design, o: _Options, rng: np.random.Generator) -> tuple[NDArray, int]:
    """MSAC over minimal samples, batched; returns the best hypothesis' inliers."""
    n, k = len(d.A), (5 if o.calibrated else 7)
    M = d.A @ NULL_K if o.calibrated else d.A
    best_cost, best_in, needed, done = np.inf, np.ones(n, bool), o.max_iterations, 0
    while done < needed:
        nb = min(_BATCH, o.max_iterations - done)
        if n == k:
            idx = np.broadcast_to(np.arange(n), (nb, n))
        else:
            idx = np.argpartition(rng.random((nb, n)), k, axis=1)[:, :k]
        z = _minimal_null_vectors(M[idx])
        hyp = z @ NULL_K.T if o.calibrated else z
        err = _errors(d, hyp, o.error)
        cost = (np.minimum(err, o.threshold) ** 2).sum(axis=1)
        b, done = int(np.argmin(cost)), done + nb
        if cost[b] < best_cost:
            best_cost, best_in = cost[b], err[b] < o.threshold
            w = best_in.mean() ** k  # probability that a sample is all inliers
            if w >= 1.0:
                needed = done
            elif w > 0.0:
                trials = np.log(1.0 - o.confidence) / np.log1p(-w)
                needed = min(o.max_iterations, int(np.ceil(trials)))
    return best_in, done
