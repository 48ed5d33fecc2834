"""The 1D trifocal tensor from the poses of cameras 1 and 2 (theory §2).

Derived from first principles: the 2x3 projection matrices ``M_i = [R_i^T | t_i]``,
``M_3 = [I | 0]``, and the vanishing of the 6x6 determinant
``det [[M1, u, 0, 0], [M2, 0, v, 0], [M3, 0, 0, w]]`` for corresponding points. Its
coefficients are the tensor elements, up to one overall sign chosen so that the
result reads as eq. (4) of the paper (the sign is immaterial for a homogeneous
constraint). The calibration constraints and the identities used for pose recovery
are then checked symbolically.
"""

from __future__ import annotations

import itertools
from functools import cache

import sympy as sp

from derivations.symbols import C1, C2, check, rot, translation

#: Index triples (i, j, k) in the package order T111, T112, ..., T222.
INDICES = tuple(itertools.product((1, 2), repeat=3))


def projection_matrix(pose: sp.Matrix) -> sp.Matrix:
    """``M = [R(phi)^T | t]``: maps homogeneous global points to the 1D image."""
    return rot(pose[2]).T.row_join(translation(pose))


@cache
def tensor_from_poses() -> sp.Matrix:
    """The eight metric elements (8x1) as functions of C1 and C2 (camera 3 at 0)."""
    u = sp.symbols("u1 u2", real=True)
    v_ = sp.symbols("v1 v2", real=True)
    w = sp.symbols("w1 w2", real=True)
    m3 = sp.eye(2).row_join(sp.zeros(2, 1))
    z = sp.zeros(2, 1)
    big = sp.Matrix.vstack(
        projection_matrix(C1).row_join(sp.Matrix(u)).row_join(z).row_join(z),
        projection_matrix(C2).row_join(z).row_join(sp.Matrix(v_)).row_join(z),
        m3.row_join(z).row_join(z).row_join(sp.Matrix(w)),
    )
    det = sp.expand(big.det(method="berkowitz"))
    # Trilinear in (u, v, w): the coefficient of u_i v_j w_k is one element.
    elements = [-sp.diff(det, u[i - 1], v_[j - 1], w[k - 1]) for (i, j, k) in INDICES]
    return sp.Matrix([sp.trigsimp(sp.expand(e)) for e in elements])


def paper_eq4() -> sp.Matrix:
    """Eq. (4) as printed, to check the derivation against (theory §2: correct)."""
    tx1, ty1 = translation(C1)
    tx2, ty2 = translation(C2)
    s1, c1 = sp.sin(C1[2]), sp.cos(C1[2])
    s2, c2 = sp.sin(C2[2]), sp.cos(C2[2])
    return sp.Matrix(
        [
            ty1 * s2 - ty2 * s1,
            -ty1 * c2 + ty2 * c1,
            ty1 * c2 + tx2 * s1,
            ty1 * s2 - tx2 * c1,
            -tx1 * s2 - ty2 * c1,
            tx1 * c2 - ty2 * s1,
            -tx1 * c2 + tx2 * c1,
            -tx1 * s2 + tx2 * s1,
        ]
    )


#: Calibration constraints (K1), (K2) as rows over the package order (erratum E1).
K = sp.Matrix(
    [
        [-1, 0, 0, 1, 0, 1, 1, 0],
        [0, 1, 1, 0, 1, 0, 0, -1],
    ]
)


def pose_recovery_vectors(T: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """The 2-vectors g, h, m of theory §9 from any tensor ``T`` (8x1)."""
    t111, t112, t121, t122, t211, t212, t221, t222 = T
    g = sp.Rational(1, 2) * sp.Matrix(
        [t111 - t122 + t212 + t221, t112 + t121 + t222 - t211]
    )
    h = sp.Rational(1, 2) * sp.Matrix(
        [(t212 - t221) - (t111 + t122), (t121 - t112) - (t211 + t222)]
    )
    m = sp.Rational(1, 2) * sp.Matrix(
        [(t212 - t221) + (t111 + t122), (t121 - t112) + (t211 + t222)]
    )
    return g, h, m


def verify() -> dict[str, str]:
    """Check every claim of theory §2-§3 symbolically; return what was proven."""
    T = tensor_from_poses()
    check(T - paper_eq4(), "the determinant construction reproduces eq. (4)")
    check(K * T, "both calibration constraints hold for every pose")
    t1, t2 = translation(C1), translation(C2)
    # Erratum E1: the printed second constraint leaves exactly this residual, and the
    # residual is not identically zero (an exact witness pose where it is -1).
    printed_k2 = T[1] + T[2] + T[4] + T[7]
    residual = 2 * (t2[0] * sp.sin(C1[2]) - t1[0] * sp.sin(C2[2]))
    check(printed_k2 - residual, "printed K2 leaves 2 (tx2 sin phi1 - tx1 sin phi2)")
    witness = {C1[0]: 0, C1[1]: -2, C1[2]: sp.pi / 6, C2[0]: 0, C2[1]: -1}
    witness[C2[2]] = sp.pi / 2
    if sp.nsimplify(printed_k2.subs(witness)) != -1:
        raise AssertionError("derivation check failed: the printed K2 has a witness")
    r1t2 = rot(C1[2]) * t2
    check(r1t2 - sp.Matrix([T[0] - T[3], T[1] + T[2]]), "R(phi1) t2 = (T111-T122, xi1)")
    check(r1t2 - sp.Matrix([T[5] + T[6], T[7] - T[4]]), "R(phi1) t2 = (xi2, T222-T211)")
    g, h, m = pose_recovery_vectors(T)
    check(g - r1t2, "g = R(phi1) t2")
    check(h - rot(C2[2]) * t1, "h = R(phi2) t1")
    check(
        m - (rot(C2[2]).T * t1 - rot(C1[2]).T * t2), "m = R(phi2)^T t1 - R(phi1)^T t2"
    )
    at_target = T.subs({C2[0]: 0, C2[1]: 0, C2[2]: 0})
    ty1 = t1[1]
    tx1 = t1[0]
    check(
        at_target - sp.Matrix([0, -ty1, ty1, 0, 0, tx1, -tx1, 0]),
        "value of T at the target (theory §3)",
    )
    return {
        "eq4": "determinant construction = eq. (4) as printed",
        "K1": "-T111 + T122 + T212 + T221 = 0 identically",
        "K2": "T112 + T121 + T211 - T222 = 0 identically (paper prints +T222)",
        "E1": "the printed +T222 leaves 2 (tx2 sin phi1 - tx1 sin phi2), -1 at a "
        "witness pose: not identically zero",
        "xi": "xi1 = [R(phi1) t2]_y, xi2 = [R(phi1) t2]_x",
        "ghm": "g = R(phi1) t2, h = R(phi2) t1, m = R(phi2)^T t1 - R(phi1)^T t2",
    }


def functions() -> list:
    """Specs of the generated tensor functions."""
    from derivations.emit import Spec

    pose = "pose (x, y, phi) in m, m, rad, frame of camera 3"
    return [
        Spec(
            "tensor_from_poses",
            "Metric 1D trifocal tensor, eq. (4), derived from the projection matrices.",
            (("c1", C1, f"camera 1 {pose}"), ("c2", C2, f"camera 2 {pose}")),
            (("T", tensor_from_poses(), "elements [T111..T222] (8,), metres"),),
        ),
    ]
