"""Pose recovery from a calibrated 1D trifocal tensor (theory §9).

Three 2-vectors are linear in the tensor (any scale and sign):

* ``g = R(phi1) t2``, ``h = R(phi2) t1`` and ``m = R(phi2)^T t1 - R(phi1)^T t2``,
* and eliminating ``t`` gives ``m = R(-2 phi2) h - R(-2 phi1) g``.

So ``a = R(-2 phi2) h`` is an intersection of the circles ``|a| = |h|`` and
``|a - m| = |g|``: ``a = alpha m ± beta J m``, with ``beta`` clipped to 0 when noise
makes the circles miss each other. Each root gives ``phi2 = (∠h - ∠a) / 2`` and
``phi1 = (∠g - ∠(a - m)) / 2`` modulo pi, then ``t1 = R(phi2)^T h``,
``t2 = R(phi1)^T g`` and ``C_i = -R(phi_i) t_i``. The 16 algebraic candidates (sign of
``T`` × root × phi1 + pi × phi2 + pi) all reproduce ``±T``. Cheirality (every point
in front of the three cameras, as omnidirectional bearings are full directions)
removes the sign and the pi-flips; the two roots are a genuine ambiguity that
sometimes survives it and then needs a prior.

Positions are known up to one common positive scale: they are returned with
``|C1| = 1``, the distance from camera 1 to the target being the unit (camera 1 at
the target is degenerate). :meth:`PoseRecovery.scaled` applies a metric scale.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry._pose_algebra import (
    _DEGENERATE_WHY,
    _ROOT_TOL,
    DEGENERATE_RTOL,
    _algebraic,
    _cheirality,
    _degenerate,
    _headings1,
    _roots_batch,
)
from tt1d_ctrl.geometry.estimation import TensorEstimate

__all__ = [
    "PoseCandidate",
    "PosePrior",
    "PoseRecovery",
    "heading1_candidates",
    "heading1_candidates_batch",
    "recover_poses",
]


@dataclass(frozen=True, slots=True, eq=False)
class PoseCandidate:
    """One algebraic solution of the pose recovery.

    Attributes
    ----------
    phi1, phi2 : float
        Headings (rad) of cameras 1 and 2, in (-pi, pi].
    c1, c2 : ndarray, shape (2,)
        Positions of cameras 1 and 2, global frame, in the result's length unit.
    cheirality : float or None
        Fraction of the informative points triangulated in front of all three
        cameras; None when no bearings were given.
    root : int
        +1 or -1: which intersection of the two circles (module docstring).
    """

    phi1: float
    phi2: float
    c1: NDArray[np.float64]
    c2: NDArray[np.float64]
    cheirality: float | None
    root: int


@dataclass(frozen=True, slots=True, eq=False)
class PosePrior:
    """Prior poses used to pick among candidates, e.g. known C1 or an EKF prediction.

    Attributes
    ----------
    c1, c2 : array_like, shape (3,), or None
        Poses ``(x, y, phi)`` of cameras 1 and 2, global frame (rad for phi). Positions
        may be in any unit: the candidate is scaled optimally before comparison.
    """

    c1: ArrayLike | None = None
    c2: ArrayLike | None = None

    def cost(self, cand: PoseCandidate) -> float:
        """Squared heading errors (rad²) plus relative squared position error.

        The candidate's positions are first scaled by the factor ``s >= 0`` that best
        fits the prior positions (least squares); the position term is the squared
        error of the scaled positions divided by the squared norm of the prior ones.

        Parameters
        ----------
        cand : PoseCandidate
            The candidate compared with the prior poses that are given.

        Returns
        -------
        float
            The cost, >= 0; smaller is closer to the prior.

        Raises
        ------
        ValueError
            If neither ``c1`` nor ``c2`` is given, or a given pose is not a finite
            ``(x, y, phi)``.
        """
        pairs = [
            (np.asarray(p, dtype=float), c, phi)
            for p, c, phi in (
                (self.c1, cand.c1, cand.phi1),
                (self.c2, cand.c2, cand.phi2),
            )
            if p is not None
        ]
        if not pairs:
            raise ValueError("PosePrior needs c1 and/or c2 as (x, y, phi)")
        for p, _, _ in pairs:
            if p.shape != (3,) or not np.isfinite(p).all():
                raise ValueError(f"prior poses must be finite (x, y, phi), got {p}")
        cost = sum(float(wrap_angle(phi - p[2]) ** 2) for p, _, phi in pairs)
        ref = sum(float(p[:2] @ p[:2]) for p, _, _ in pairs)
        own = sum(float(c @ c) for _, c, _ in pairs)
        if ref > 0.0 and own > 0.0:
            s = max(0.0, sum(float(c @ p[:2]) for p, c, _ in pairs) / own)
            cost += sum(float(np.sum((s * c - p[:2]) ** 2)) for p, c, _ in pairs) / ref
        return cost


@dataclass(frozen=True, slots=True, eq=False)
class PoseRecovery:
    """Recovered poses of cameras 1 and 2 (camera 3 is the origin, theory §1).

    Attributes
    ----------
    phi1, phi2 : float
        Headings (rad) of the selected candidate.
    c1, c2 : ndarray, shape (2,)
        Positions of the selected candidate, global frame, in the unit stated by
        ``scale_source``.
    candidates : tuple of PoseCandidate
        Candidates surviving cheirality; all 16 (8 if the roots coincide) without
        bearings.
    ambiguous : bool
        Candidates from both roots remain, and the roots differ.
    resolved : bool
        Whether cheirality was applied (bearings given).
    selected_by : str
        ``"cheirality"``, ``"prior"`` or ``"unresolved"`` (the first candidate).
    scale_source : str
        What fixes the length unit: ``"|C1| = 1"`` or the argument of
        :meth:`scaled`.
    """

    phi1: float
    phi2: float
    c1: NDArray[np.float64]
    c2: NDArray[np.float64]
    candidates: tuple[PoseCandidate, ...]
    ambiguous: bool
    resolved: bool
    selected_by: str
    scale_source: str

    @property
    def pose1(self) -> NDArray[np.float64]:
        """Pose ``(x1, y1, phi1)`` of camera 1, shape (3,)."""
        return np.array([*self.c1, self.phi1])

    @property
    def pose2(self) -> NDArray[np.float64]:
        """Pose ``(x2, y2, phi2)`` of camera 2, shape (3,)."""
        return np.array([*self.c2, self.phi2])

    def scaled(
        self,
        *,
        c1_distance: float | None = None,
        c2_distance: float | None = None,
        baseline: float | None = None,
    ) -> PoseRecovery:
        """Apply a metric scale from one known length (m).

        Parameters
        ----------
        c1_distance : float, optional
            Known ``|C1|``, distance from camera 1 to the target (known ``x1, y1``).
        c2_distance : float, optional
            Known ``|C2|``, distance from camera 2 to the target.
        baseline : float, optional
            Known ``|C1 - C2|``, e.g. from odometry between views 1 and 2.

        Returns
        -------
        PoseRecovery
            The same recovery with every position multiplied by one positive factor
            so that the selected candidate has the given length.

        Raises
        ------
        ValueError
            Unless exactly one length, positive and finite, is given.
        DegenerateGeometryError
            If that length is zero in the recovery.
        """
        given = {
            "c1_distance": (c1_distance, self.c1),
            "c2_distance": (c2_distance, self.c2),
            "baseline": (baseline, self.c1 - self.c2),
        }
        lengths = {k: (float(d), v) for k, (d, v) in given.items() if d is not None}
        if len(lengths) != 1:
            raise ValueError("give exactly one of c1_distance, c2_distance, baseline")
        [(name, (length, vec))] = lengths.items()
        if not (np.isfinite(length) and length > 0):
            raise ValueError(
                f"{name} must be a positive finite length (m), got {length}"
            )
        current = float(np.hypot(*vec))
        if current <= DEGENERATE_RTOL * (np.hypot(*self.c1) + np.hypot(*self.c2)):
            raise DegenerateGeometryError(f"{name} is zero in this recovery: no scale")
        k = length / current
        cands = tuple(replace(c, c1=c.c1 * k, c2=c.c2 * k) for c in self.candidates)
        return replace(
            self,
            c1=self.c1 * k,
            c2=self.c2 * k,
            candidates=cands,
            scale_source=f"{name} = {length:g} m",
        )


def recover_poses(
    T: ArrayLike | TensorEstimate,
    theta1: ArrayLike | None = None,
    theta2: ArrayLike | None = None,
    theta3: ArrayLike | None = None,
    *,
    prior: PosePrior | None = None,
    cheirality_tol: float = 0.0,
) -> PoseRecovery:
    """Recover the poses of cameras 1 and 2 from a calibrated tensor (theory §9).

    Parameters
    ----------
    T : array_like, shape (8,), or TensorEstimate
        Tensor of any scale and sign. A 7-point estimate is implicitly projected on
        the calibration constraints (``g`` averages its two expressions).
    theta1, theta2, theta3 : array_like, shape (n,), optional
        Bearings (rad) of the features the tensor was estimated from, for cheirality.
        All three or none.
    prior : PosePrior, optional
        Picks the candidate closest to it among the cheirality survivors (or among
        all candidates without bearings).
    cheirality_tol : float
        Candidates whose cheirality score is within this of the best survive. 0
        keeps only the best; with noisy bearings a small value (0.05) keeps a
        candidate that loses a few points to noise.

    Returns
    -------
    PoseRecovery
        Selected poses (positions with ``|C1| = 1``), surviving candidates, flags.

    Raises
    ------
    ValueError
        Bad shapes or non-finite values.
    DegenerateGeometryError
        ``T = 0``, camera 2 at camera 1, or camera 1 or 2 at the target position.
    """
    t = np.asarray(T.T if isinstance(T, TensorEstimate) else T, dtype=float)
    if t.shape != (8,) or not np.isfinite(t).all():
        raise ValueError(f"T must be a finite array of shape (8,), got shape {t.shape}")
    if not np.any(t):
        raise DegenerateGeometryError("T is zero: no poses")
    if not 0.0 <= cheirality_tol <= 1.0:
        raise ValueError(f"cheirality_tol must be in [0, 1], got {cheirality_tol}")
    algebraic, beta = _algebraic(t / np.linalg.norm(t))
    scale = 1.0 / float(np.hypot(*algebraic[0][2]))  # |C1| = |h| for every candidate
    thetas = (theta1, theta2, theta3)
    given = [th is not None for th in thetas]
    if any(given) and not all(given):
        raise ValueError("give all three of theta1, theta2, theta3, or none")
    if all(given):
        th = [np.asarray(x, dtype=float) for x in thetas]
        if (
            any(x.ndim != 1 for x in th)
            or len({len(x) for x in th}) != 1
            or not th[0].size
        ):
            raise ValueError(
                "theta1, theta2, theta3 must be 1-D of one equal length > 0"
            )
        if not all(np.isfinite(x).all() for x in th):
            raise ValueError("bearings must be finite (rad)")
        p = np.stack([np.column_stack((np.sin(x), np.cos(x))) for x in th])
        score: Any
        score, resid = _cheirality(algebraic, p)
        keep = np.flatnonzero(score >= score.max() - cheirality_tol)
    else:
        score = [None] * len(algebraic)
        resid = np.zeros(len(algebraic))
        keep = np.arange(len(algebraic))
    cands = tuple(
        PoseCandidate(
            a[0],
            a[1],
            a[2] * scale,
            a[3] * scale,
            None if score[i] is None else float(score[i]),
            a[4],
        )
        for i, a in ((i, algebraic[i]) for i in keep)
    )
    if prior is not None:
        best, by = min(range(len(cands)), key=lambda i: prior.cost(cands[i])), "prior"
    elif all(given):
        order = sorted(
            range(len(cands)), key=lambda i: (-score[keep[i]], resid[keep[i]])
        )
        best, by = order[0], "cheirality"
    else:
        best, by = 0, "unresolved"
    sel = cands[best]
    return PoseRecovery(
        phi1=sel.phi1,
        phi2=sel.phi2,
        c1=sel.c1,
        c2=sel.c2,
        candidates=cands,
        ambiguous=beta > _ROOT_TOL and len({c.root for c in cands}) == 2,
        resolved=all(given),
        selected_by=by,
        scale_source="|C1| = 1",
    )


def heading1_candidates(T: ArrayLike) -> NDArray[np.float64]:
    """Camera 1's heading from a calibrated tensor, one candidate per root, modulo pi.

    The headings of :func:`recover_poses` without the positions, the sign of ``T``
    or cheirality (theory §9): cheap enough for every control step.

    Parameters
    ----------
    T : array_like, shape (8,)
        Tensor of any scale and sign.

    Returns
    -------
    ndarray, shape (1,) or (2,)
        ``phi1`` (rad) of each distinct root, in ``[-pi/2, pi/2)``.

    Raises
    ------
    DegenerateGeometryError
        Camera 2 at camera 1, or camera 1 or 2 at the target position.
    """
    t = np.asarray(T, dtype=float)
    if t.shape != (8,) or not np.isfinite(t).all():
        raise ValueError(f"T must be 8 finite numbers, got shape {t.shape}")
    phi, count, why = heading1_candidates_batch(t[None])
    if why[0] >= 0:
        raise DegenerateGeometryError(
            f"poses not determined: {_DEGENERATE_WHY[why[0]]}"
        )
    return phi[0, : count[0]].copy()


def heading1_candidates_batch(
    T: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.int_], NDArray[np.int_]]:
    """:func:`heading1_candidates` of many tensors at once (the batched simulator's).

    Parameters
    ----------
    T : ndarray, shape (B, 8)
        Tensors, any scale and sign (a row that is not finite is reported in
        ``why``).

    Returns
    -------
    phi : ndarray, shape (B, 2)
        ``phi1`` (rad) of each root in ``[-pi/2, pi/2)`` (with one root, twice).
    count : ndarray of int, shape (B,)
        The number of distinct roots (1 or 2).
    why : ndarray of int, shape (B,)
        -1, or for a tensor that determines no poses (or is not finite) the index
        of the reason in ``_DEGENERATE_WHY`` (its ``phi`` is meaningless).

    Notes
    -----
    Row by row the operations of one tensor (each norm is NumPy's of that tensor),
    so each row equals :func:`heading1_candidates` of it bit for bit. (Since this
    batched form, squares are products, ``x * x``, not ``x ** 2``, which the C
    ``pow`` does not always round correctly: against the earlier code the
    candidates move by an ulp on about 0.1 % of tensors, and where ``beta`` is at
    round-off, near ``_ROOT_TOL``, their count may differ.)
    """
    norm = np.array([np.linalg.norm(t) for t in T])
    zero, finite = norm == 0.0, np.isfinite(norm)
    with np.errstate(invalid="ignore"):
        unit = T / np.where(zero | ~finite, 1.0, norm)[:, None]
        g, h, m, a, beta = _roots_batch(unit)
    why = np.where(zero, _DEGENERATE_WHY.index("T = 0"), _degenerate(g, h, m))
    why = np.where(finite, why, _DEGENERATE_WHY.index("T not finite"))
    with np.errstate(invalid="ignore"):
        phi = _headings1(g[:, None], m[:, None], a)  # (B, 2)
    count = np.where(beta > _ROOT_TOL, 2, 1)
    return (phi + np.pi / 2) % np.pi - np.pi / 2, count, why
