"""Tensor element dynamics, decoupling matrices and the orientation step (theory §4).

The element dynamics are derived twice and checked against each other:

1. in pose space, by the chain rule ``T' = (dT/dC2) C2'`` with ``C2'`` from eq. (1);
2. in tensor space, from the factored form ``T_ijk = a_i A_jk + b_j B_ik``
   (``a = (ty1, -tx1)``, ``A = [[s2, -c2], [c2, s2]]``, ``b = (-ty2, tx2)``,
   ``B = [[s1, -c1], [c1, s1]]``): ``A' = omega P A`` and ``b' = omega P b + e`` with a
   constant ``P`` and a pose-free ``e``, both found symbolically below. Hence
   ``T'_ijk = omega sum_j' P_jj' T_ij'k + e_j B_ik``: a law that a controller can
   evaluate from measured elements.

The decoupling matrices of the outputs ``xi = (T112 + T121, T212 + T221) / normaliser``
follow for a constant normaliser (``D_A``, what eq. (6) assumes) and for the current
``T121`` (``D_B``, what a scale-free estimate gives); the printed eq. (6) is kept as
``D_paper`` to show erratum E2.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from derivations.symbols import (
    C1,
    C2,
    T_N,
    N,
    T121m,
    U,
    camera_kinematics,
    check,
    det,
    ell,
    omega,
    phi1,
    translation,
    v,
)
from derivations.tensor import INDICES, tensor_from_poses

#: Output selector: xi = L @ T (before normalisation).
L = sp.Matrix([[0, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1, 1, 0]])


def _factors() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    tx1, ty1 = translation(C1)
    tx2, ty2 = translation(C2)
    s1, c1 = sp.sin(C1[2]), sp.cos(C1[2])
    s2, c2 = sp.sin(C2[2]), sp.cos(C2[2])
    a = sp.Matrix([ty1, -tx1])
    A = sp.Matrix([[s2, -c2], [c2, s2]])
    b = sp.Matrix([-ty2, tx2])
    B = sp.Matrix([[s1, -c1], [c1, s1]])
    return a, A, b, B


@cache
def pose_rates() -> sp.Matrix:
    """Metric element rates (8x1) by the chain rule, as functions of poses and u."""
    T = tensor_from_poses()
    c2dot = camera_kinematics(C2, U, ell)
    return sp.expand(T.jacobian(C2) * c2dot)


@cache
def tensor_space_law() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """``(P, e, B)`` of the tensor-space law, derived from the factored form."""
    a, A, b, B = _factors()
    T = tensor_from_poses()
    factored = sp.Matrix(
        [
            a[i - 1] * A[j - 1, k - 1] + b[j - 1] * B[i - 1, k - 1]
            for (i, j, k) in INDICES
        ]
    )
    check(T - factored, "T_ijk = a_i A_jk + b_j B_ik")
    P = sp.simplify(A.diff(C2[2]) * A.inv())
    if P.free_symbols:
        raise AssertionError("dA/dphi2 A^-1 is not constant")
    bdot = b.jacobian(C2) * camera_kinematics(C2, U, ell)
    e = sp.simplify(bdot - omega * P * b)
    if e.free_symbols - {v, omega, ell}:
        raise AssertionError("b' - omega P b depends on the pose")
    return P, e, B


def tensor_rates(T: sp.Matrix, scale: sp.Expr = sp.S.One) -> sp.Matrix:
    """``T'`` from the tensor-space law, for elements ``T`` given in units of ``scale``.

    With ``scale = 1`` this is the metric law; with ``T = N`` and ``scale = T_N`` it is
    the rate of elements normalised by a constant ``T_N``.
    """
    P, e, B = tensor_space_law()
    out = []
    for i, j, k in INDICES:
        mixed = sum(
            P[j - 1, jj - 1] * T[4 * (i - 1) + 2 * (jj - 1) + (k - 1)] for jj in (1, 2)
        )
        out.append(omega * mixed + e[j - 1] * B[i - 1, k - 1] / scale)
    return sp.Matrix(out)


def normalized_rates_current() -> sp.Matrix:
    """Rates of ``N = T / T121`` with the current metric ``T121`` (= ``T121m``)."""
    rates = tensor_rates(N, T121m)  # = T'/T121m expressed with N = T/T121m
    return sp.expand(rates - N * rates[2])


@cache
def decoupling() -> dict[str, sp.Matrix]:
    """``D_A``, ``D_B``, ``D_paper`` (2x2) as functions of N, phi1 and normalisers."""
    d_a = (L * tensor_rates(N, T_N)).jacobian(U)
    d_b = (L * normalized_rates_current()).jacobian(U)
    s1, c1 = sp.sin(phi1), sp.cos(phi1)
    d_paper = sp.Matrix(
        [[-c1 / T_N, N[3] - N[0]], [-s1 / T_N, N[7] - N[4]]]
    )  # eq. (6) as printed (ell = 0)
    return {"D_A": sp.expand(d_a), "D_B": sp.expand(d_b), "D_paper": d_paper}


def _pose_subs(scale: sp.Expr) -> dict[sp.Symbol, sp.Expr]:
    T = tensor_from_poses()
    return {N[n]: T[n] / scale for n in range(8)}


def verify() -> dict[str, str]:
    """Check every claim of theory §4 symbolically; return what was proven."""
    T = tensor_from_poses()
    check(tensor_rates(T) - pose_rates(), "tensor-space law = chain rule, all 8 rates")
    P, e, _ = tensor_space_law()
    ty1 = translation(C1)[1]
    ty2 = translation(C2)[1]
    s1, c1 = sp.sin(phi1), sp.cos(phi1)
    d = decoupling()
    # D_A against the chain rule on xi = L T / T_N (constant T_N).
    direct_a = (L * pose_rates() / T_N).jacobian(U)
    check(d["D_A"].subs(_pose_subs(T_N)) - direct_a, "D_A = d(xi')/du, constant T_N")
    # D_B against the chain rule on xi = L T / T121(C).
    xi_b = L * T / T[2]
    direct_b = (xi_b.jacobian(C2) * camera_kinematics(C2, U, ell)).jacobian(U)
    subs_b = {**_pose_subs(T121m), T121m: T[2]}
    check(d["D_B"].subs(subs_b) - direct_b, "D_B = d(xi')/du, current T121")
    check(
        det(d["D_A"]).subs(_pose_subs(T_N)) + (ell + ty2) / T_N**2,
        "det D_A = -(ell + ty2) / T_N^2",
    )
    check(
        det(d["D_B"]).subs(subs_b) - ty1 * (C2[1] - ell * sp.cos(C2[2])) / T[2] ** 3,
        "det D_B = ty1 (y2 - ell cos phi2) / T121^3",
    )
    diff = (d["D_A"] - d["D_paper"]).subs({ell: 0})
    check(
        diff.subs(_pose_subs(T_N)) - sp.Matrix([[0, 0], [2 * s1 / T_N, 0]]),
        "erratum E2: D_A - D_(6) = [[0, 0], [2 s1 / T_N, 0]]",
    )
    xi = L * T
    spec_a = sp.Matrix(
        [
            [-c1 / T_N, -xi[1] / T_N + ell * s1 / T_N],
            [s1 / T_N, xi[0] / T_N + ell * c1 / T_N],
        ]
    )
    check(d["D_A"].subs(_pose_subs(T_N)) - spec_a, "D_A in the xi form of theory §4")
    rates = pose_rates()
    check(rates[3] + (T[1] + ell * c1) * omega, "T122' = -(T112 + ell c1) omega")
    n122dot = normalized_rates_current()[3].subs(subs_b)
    direct_n122 = (
        sp.Matrix([T[3] / T[2]]).jacobian(C2) * camera_kinematics(C2, U, ell)
    )[0]
    check(n122dot - direct_n122, "N122' with current normalisation")
    return {
        "law": f"T'_ijk = omega sum_j' P_jj' T_ij'k + e_j B_ik, P = {P.tolist()}, "
        f"e = {list(e)}",
        "D_A": "det D_A = -(ell + ty2)/T_N^2",
        "D_B": "det D_B = ty1 (y2 - ell cos phi2)/T121^3",
        "E2": "D21 of eq. (6) has the wrong sign",
        "T122": "T122' = -(T112 + ell c1) omega",
    }


def functions() -> list:
    """Specs of the generated element-rate and image-based control functions."""
    from derivations.emit import Spec

    d = decoupling()
    xi = L * N
    n_in = ("N", N, "normalised tensor (8,), T / T121")
    phi_in = ("phi1", phi1, "camera 1 heading used by the controller, rad")
    tn_in = ("T_N", T_N, "positive stand-in for the metric normaliser, m")
    ell_in = ("ell", sp.Symbol("ell", real=True), "camera offset, m")
    T = tensor_from_poses()
    subs_b = {**_pose_subs(T121m), T121m: T[2]}
    return [
        Spec(
            "tensor_rates",
            "Element rates T' under eq. (1) from the elements themselves (theory §4).",
            (
                ("T", N, "elements (8,) in units of the normaliser"),
                ("u", U, "command (v, omega) in m/s, rad/s"),
                ("phi1", phi1, "camera 1 heading, rad"),
                ("ell", ell, "camera offset ahead of the axle, m"),
                (
                    "scale",
                    sp.Symbol("scale", real=True),
                    "normaliser (1 for metric), m",
                ),
            ),
            (
                (
                    "Tdot",
                    tensor_rates(N, sp.Symbol("scale", real=True)),
                    "rates (8,) with the normaliser held constant, 1/s",
                ),
            ),
        ),
        Spec(
            "ib_terms",
            "Outputs xi (eq. (5)) and the decoupling matrices of the IB scheme.",
            (n_in, phi_in, tn_in, ell_in),
            (
                ("xi", xi, "(xi1, xi2) = (N112 + N121, N212 + N221)"),
                ("D_A", d["D_A"], "decoupling for a constant normaliser T_N (2, 2)"),
                ("D_B", d["D_B"].subs(T121m, T_N), "decoupling, current T121 := T_N"),
                ("D_paper", d["D_paper"], "eq. (6) as printed (wrong D21, E2)"),
            ),
        ),
        Spec(
            "decoupling_from_poses",
            "D_A and D_B with their determinants from true poses (analysis only).",
            (
                ("c1", C1, "camera 1 pose (m, m, rad)"),
                ("c2", C2, "camera 2 pose (m, m, rad)"),
                tn_in,
                ell_in,
            ),
            (
                ("D_A", d["D_A"].subs(_pose_subs(T_N)), "(2, 2), constant T_N"),
                ("D_B", d["D_B"].subs(subs_b), "(2, 2), true current T121"),
                ("det_A", sp.Matrix([-(ell + translation(C2)[1]) / T_N**2]), "(1,)"),
                (
                    "det_B",
                    sp.Matrix(
                        [translation(C1)[1] * (C2[1] - ell * sp.cos(C2[2])) / T[2] ** 3]
                    ),
                    "(1,)",
                ),
            ),
        ),
    ]
