"""The errata of the paper: a table of pure data for the report.

:data:`ERRATA` lists each erratum of theory §11 as ``(id, what the paper prints,
fact or resolution, where the report checks it)``; :mod:`tt1d_ctrl.report.build` prints
it as the errata table.
"""

from __future__ import annotations

__all__ = ["ERRATA"]

#: Errata of the paper (theory §11), with where this report checks each one.
ERRATA = (
    (
        "E1",
        "2nd calibration constraint T112+T121+T211+T222 = 0",
        "T112+T121+T211-T222 = 0 (the printed one fails for (4))",
        "derivations",
    ),
    ("E2", "(6) D21 = -sin φ1/T_N", "+sin φ1/T_N", "IB counter-example"),
    (
        "E3",
        "(6) for normalised elements, T121 constant",
        "exact only for a constant normaliser (D_A); current T121 gives D_B",
        "derivations",
    ),
    (
        "E4",
        "D singular when reaching the target",
        "det D = -ty2/T_N²: the whole line ty2 = 0; column 2 vanishes at x2 = y2 = 0",
        "ib.commutation",
    ),
    ("E5", "T^m_N not defined", "metric T121: a positive tuning constant", "scenario"),
    (
        "E6",
        "T122' = -T112 ω",
        "general ℓ: -(T112 + ℓ c1) ω; normalised form in theory §4",
        "ib.orientation_decay",
    ),
    (
        "E7",
        "(9) never singular",
        "needs cos φ2 ≠ 0 at the start of step 2, ty1 ≠ 0",
        "ib.orientation_decay",
    ),
    (
        "E8",
        "bearing convention not stated",
        "θ from the forward axis, positive clockwise; u = cam 1, v = cam 2, w = cam 3",
        "conventions",
    ),
    (
        "E9",
        "φ reference implicit",
        "φ counter-clockwise from +y; heading (-sin φ, cos φ)",
        "conventions",
    ),
    (
        "E10",
        "(11) full rank due to the cosines",
        "det H = -y1 cos φ1 cos φ2; normalised -ty1 y1 cos φ1/T121⁴",
        "obs.singular_cases",
    ),
    (
        "E11",
        "(13) stable iff k > 0",
        "discrete time: 0 < k Ts < 2",
        "pb.error_dynamics, PB counter-example",
    ),
    (
        "E12",
        "no problem with the short baseline",
        "at C2 = C3 the estimate has a 2-D null space; ξ and T122/T112 survive",
        "tensor figure",
    ),
    (
        "E13",
        "camera 1 = initial view",
        "the tensor is undetermined at C2 = C1",
        "bootstrap phase",
    ),
    ("E14", "ξ reused in (12)", "a different quantity (position error)", "—"),
    (
        "E15",
        "references not given",
        "cosine references; PB path x = x0 (y/y0)^p",
        "outputs figure",
    ),
)
