"""The algebra of pose recovery: the candidates from a tensor, and cheirality.

Private to :mod:`tt1d_ctrl.geometry.recovery` (theory §9): the algebraic solution
for the pose candidates of cameras 1 and 2 from a calibrated tensor, and the
cheirality test that picks the one placing the triangulated points in front.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.errors import DegenerateGeometryError

#: Norm of g, h or m, relative to |T|, below which the poses are not determined.
DEGENERATE_RTOL: Final = 1e-9
#: beta below this means the two roots coincide (a single candidate family).
_ROOT_TOL: Final = 1e-9


def _rot(phi: NDArray) -> NDArray:
    """Stack of rotation matrices R(phi), shape (..., 2, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    if np.ndim(phi) == 0:  # one matrix (the candidates' loop): the same numbers, fast
        return np.array([[c, -s], [s, c]])
    return np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)


def _angle(v: NDArray) -> NDArray:
    return np.arctan2(v[..., 1], v[..., 0])


#: Why a tensor's poses are not determined, by :func:`_roots_batch`'s code.
_DEGENERATE_WHY: Final = (
    "camera 2 at camera 1 (m = 0)",
    "camera 1 at the target position (h = 0): phi2 and C2 not separable",
    "camera 2 at the target position (g = 0): phi1 and C1 not separable",
    "T = 0",
    "T not finite",
)


def _roots_batch(T: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray]:
    """``g``, ``h``, ``m`` (B, 2) of each unit tensor of ``T`` (B, 8), its roots.

    Returns ``(g, h, m, a, beta)`` with the roots ``a`` (B, 2, 2): ``a[:, 0]`` for
    ``r = 1``, ``a[:, 1]`` for ``r = -1`` (the same root when ``beta <= _ROOT_TOL``),
    and :func:`_degenerate` tells which rows determine no poses. Element by element
    the operations of one tensor, so each row is what one tensor alone gives.
    """
    T111, T112, T121, T122, T211, T212, T221, T222 = T.T
    g = 0.5 * np.stack((T111 - T122 + T212 + T221, T112 + T121 + T222 - T211), -1)
    h = 0.5 * np.stack(
        ((T212 - T221) - (T111 + T122), (T121 - T112) - (T211 + T222)), -1
    )
    m = 0.5 * np.stack(
        ((T212 - T221) + (T111 + T122), (T121 - T112) + (T211 + T222)), -1
    )
    ng, nh, nm = (np.hypot(x[:, 0], x[:, 1]) for x in (g, h, m))
    with np.errstate(divide="ignore", invalid="ignore"):  # degenerate rows: unused
        alpha = (nh * nh - ng * ng + nm * nm) / (2.0 * (nm * nm))
        beta = np.sqrt(np.maximum(nh * nh / (nm * nm) - alpha * alpha, 0.0))
    jm = np.stack((-m[:, 1], m[:, 0]), -1)
    a = np.stack(
        (
            alpha[:, None] * m + beta[:, None] * jm,
            alpha[:, None] * m + (-beta)[:, None] * jm,
        ),
        1,
    )
    a[:, 1] = np.where((beta > _ROOT_TOL)[:, None], a[:, 1], a[:, 0])  # one root
    return g, h, m, a, beta


def _degenerate(g: NDArray, h: NDArray, m: NDArray) -> NDArray:
    """Which rows (B,) determine no poses: -1, else the index in _DEGENERATE_WHY."""
    why = np.full(g.shape[0], -1)
    for i, x in reversed(list(enumerate((m, h, g)))):  # the first that holds wins
        why[np.hypot(x[:, 0], x[:, 1]) <= DEGENERATE_RTOL] = i
    return why


def _roots(T: NDArray) -> tuple[NDArray, NDArray, NDArray, list[NDArray], float]:
    """``g``, ``h``, ``m`` of the tensor, the one or two roots ``a``, relative beta."""
    g, h, m, a, beta = _roots_batch(T[None])
    why = int(_degenerate(g, h, m)[0])
    if why >= 0:
        raise DegenerateGeometryError(f"poses not determined: {_DEGENERATE_WHY[why]}")
    b = float(beta[0])
    roots = [a[0, 0], a[0, 1]] if b > _ROOT_TOL else [a[0, 0]]
    return g[0], h[0], m[0], roots, b


def _headings1(g: NDArray, m: NDArray, a: NDArray) -> NDArray:
    """Camera 1's heading (rad) of each root ``a`` (..., 2), modulo pi, broadcast."""
    return 0.5 * (_angle(g) - _angle(a - m))


def _heading1(g: NDArray, m: NDArray, a: NDArray) -> float:
    """Camera 1's heading (rad) of the root ``a``, modulo pi."""
    return float(_headings1(g, m, a))


def _algebraic(T: NDArray) -> tuple[list, float]:
    """All 16 candidates (phi1, phi2, c1, c2, root) and the relative beta.

    In the order root, sign of the translation, then ``phi1`` and ``phi2`` or
    their turns by pi; computed for all candidates at once.
    """
    g, h, m, roots, beta = _roots(T)
    r = len(roots)
    # one root at a time: arctan2 of a vector may differ by an ulp from a scalar's
    half2 = np.array([0.5 * (_angle(h) - _angle(a)) for a in roots])
    half1 = np.array([_heading1(g, m, a) for a in roots])
    # candidate axes: (root, sign, f1, f2), flattened in this order
    phi2 = half2[:, None, None, None] + np.pi * _TURN2
    phi1 = half1[:, None, None, None] + np.pi * _TURN1
    shape = (r, 2, 2, 2)
    phi1 = wrap_angle(np.broadcast_to(phi1, shape)).ravel()
    phi2 = wrap_angle(np.broadcast_to(phi2, shape)).ravel()
    sign = np.broadcast_to(_SIGN, shape).ravel()[:, None, None]
    r1, r2 = _rot(phi1), _rot(phi2)  # (K, 2, 2)
    # stacked products: the same numbers as one candidate's matrix products
    c1 = (-r1 @ (np.swapaxes(r2, 1, 2) @ (sign * h[:, None])))[..., 0]
    c2 = (-r2 @ (np.swapaxes(r1, 1, 2) @ (sign * g[:, None])))[..., 0]
    root = (1, -1)
    out = [
        (float(phi1[i]), float(phi2[i]), c1[i], c2[i], root[i // 8])
        for i in range(8 * r)
    ]
    return out, beta


#: The candidates' choices on the axes (root, sign, f1, f2): the sign of the
#: translation (+1, -1), and the half turns (0, 1) of phi1 and of phi2.
_SIGN: Final = np.array((1.0, -1.0))[None, :, None, None]
_TURN1: Final = np.array((0.0, 1.0))[None, None, :, None]
_TURN2: Final = np.array((0.0, 1.0))[None, None, None, :]


def _cheirality(cands: list, p: NDArray) -> tuple[NDArray, NDArray]:
    """Cheirality score and mean squared angular triangulation residual per candidate.

    Each point is triangulated from the three rays by least squares (perpendicular
    distances); its depth ``d_i . (P - C_i)`` must be positive in every view.
    """
    phi = np.array([[c[0], c[1], 0.0] for c in cands])  # (K, 3)
    centres = np.array([[c[2], c[3], np.zeros(2)] for c in cands])  # (K, 3, 2)
    cos, sin = np.cos(phi)[..., None], np.sin(phi)[..., None]  # (K, 3, 1)
    p0, p1 = p[..., 0], p[..., 1]  # (3, n)
    d = np.stack((cos * p0 - sin * p1, sin * p0 + cos * p1), -1)  # rays (K, 3, n, 2)
    n0, n1 = -d[..., 1], d[..., 0]  # the rays' normals (K, 3, n)
    nrm = np.stack((n0, n1), -1)
    # normal equations of each point, summed over the views: M (2 x 2) and b
    m00, m11, m01 = (n0 * n0).sum(1), (n1 * n1).sum(1), (n0 * n1).sum(1)  # (K, n)
    offset = n0 * centres[:, :, None, 0] + n1 * centres[:, :, None, 1]  # (K, 3, n)
    b0, b1 = (n0 * offset).sum(1), (n1 * offset).sum(1)
    det = m00 * m11 - m01**2
    trace = m00 + m11
    ok = det > 1e-10 * trace**2  # rays not all parallel: the point is informative
    safe = np.where(ok, det, 1.0)
    P = np.stack((m11 * b0 - m01 * b1, m00 * b1 - m01 * b0), -1) / safe[..., None]
    rel = P[:, None] - centres[:, :, None]  # (K, 3, n, 2)
    depth = (d * rel).sum(-1)
    front = (depth > 0).all(axis=1) & ok
    n_ok = np.maximum(ok.sum(-1), 1)
    sin2 = (nrm * rel).sum(-1) ** 2 / np.maximum((rel * rel).sum(-1), 1e-300)
    return front.sum(-1) / n_ok, np.where(ok[:, None], sin2, 0.0).mean(axis=(1, 2))
