"""The polar image-based law: scale-free polar coordinates from the tensor (theory §13).

The sliding-mode law of the paper normalises the tensor by ``T121``, which crosses
zero when the heading sweeps through ±90° relative to camera 1 (theory §2), and its
references keep the target's bearing constant (an equiangular spiral): from wide
starts the run breaks. This law uses what the tensor gives without that normaliser:

* with camera 1's heading ``phi1`` (from the tensor,
  :mod:`tt1d_ctrl.control.camera1_heading`), the vectors ``g = R(phi1) t2`` and
  ``h = R(phi2) t1`` of pose recovery (theory §9)
  give the distance ratio ``rho = |g| / |h| = |C2| / |C1|`` (scale- and sign-free),
  ``psi = 2 phi2`` (the angle from ``a = m + R(-2 phi1) g = R(-phi2) t1`` to ``h``,
  sign-free) and the target in camera 2's frame in units of ``|C1|``,
  ``u = R(phi1)^T g / |h| = t2 / |t1|`` (up to the sign of the estimate);
* polar coordinates of camera 2 about the target: distance ``rho`` (units of
  ``|C1|``), the target's bearing from the heading ``alpha`` (counter-clockwise) and
  the line of sight ``gamma = alpha + phi2``, whose kinematics under eq. (1) with
  ``ell = 0`` are ``rho' = -v cos(alpha) / |C1|``, ``gamma' = v sin(alpha) / rho``,
  ``alpha' = gamma' - omega``;
* a Lyapunov law in the manner of Aicardi et al. (1995), ``v = k_v sat(rho / rho_s)
  cos(alpha)`` and ``omega = k_alpha alpha + (c / L) cos(alpha) sinc(alpha) (alpha +
  h gamma)`` with ``c = k_v / max(rho, rho_s)`` and ``L`` a positive stand-in for the
  unknown ``|C1|`` (m). For ``V = rho^2 / 2 + alpha^2 / 2 + h (|C1| / L) gamma^2 / 2``,
  ``V' = -c rho^2 cos^2(alpha) / |C1| - k_alpha alpha^2 + c (1/|C1| - 1/L) alpha
  sin(alpha) cos(alpha)`` exactly, so ``V' <= 0`` whenever ``k_alpha > (k_v / rho_s)
  |1/|C1| - 1/L|`` (``|sin(alpha) cos(alpha)| <= |alpha|``).
"""

from __future__ import annotations

import sympy as sp

from derivations.symbols import C1, C2, U, camera_kinematics, check, rot, translation
from derivations.tensor import pose_recovery_vectors, tensor_from_poses

#: The polar state: distance in units of |C1|, bearing of the target from the
#: heading (CCW), line of sight (CCW from +y); and |C1| (m).
rho, alpha, gamma = sp.symbols("rho alpha gamma", real=True)
rho1 = sp.symbols("rho1", positive=True)
#: Gains: speed (m/s), saturation distance (units of |C1|), bearing gain (1/s),
#: line-of-sight weight, stand-in for |C1| (m).
k_v, rho_s, k_alpha, h_gain, L = sp.symbols("k_v rho_s k_alpha h L", positive=True)
#: The speed factor c = k_v / max(rho, rho_s) (m/s per unit of rho), positive.
c = sp.symbols("c", positive=True)


def _cross_dot(a: sp.Matrix, b: sp.Matrix) -> tuple[sp.Expr, sp.Expr]:
    return a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]


def polar_terms(T: sp.Matrix, phi1: sp.Expr) -> dict[str, sp.Matrix]:
    """``rho``, ``psi = 2 phi2``, ``u = t2 / |t1|`` and ``h / |h|`` from ``T``."""
    g, h, m = pose_recovery_vectors(T)
    a = m + rot(-2 * phi1) * g
    nh = sp.sqrt(h[0] ** 2 + h[1] ** 2)
    cross, dot = _cross_dot(a, h)
    return {
        "rho": sp.Matrix([sp.sqrt(g[0] ** 2 + g[1] ** 2) / nh]),
        "psi": sp.Matrix([sp.atan2(cross, dot)]),
        "u": rot(phi1).T * g / nh,
        "h_unit": h / nh,
    }


def polar_law() -> sp.Matrix:
    """``(v, omega)`` of the polar law from ``(rho, alpha, gamma)`` and the gains."""
    speed = k_v / sp.Max(rho, rho_s)
    v = speed * rho * sp.cos(alpha)
    w = k_alpha * alpha + speed / L * sp.cos(alpha) * sp.sinc(alpha) * (
        alpha + h_gain * gamma
    )
    return sp.Matrix([v, w])


def lyapunov(rho_: sp.Expr, alpha_: sp.Expr, gamma_: sp.Expr) -> sp.Expr:
    """``V = rho^2/2 + alpha^2/2 + h (|C1|/L) gamma^2/2``."""
    return (rho_**2 + alpha_**2 + h_gain * rho1 / L * gamma_**2) / 2


def verify() -> dict[str, str]:
    """Prove the claims of theory §13; return what was proven."""
    T = tensor_from_poses()
    g, h, m = pose_recovery_vectors(T)
    t1, t2 = translation(C1), translation(C2)
    phi1, phi2 = C1[2], C2[2]
    a = m + rot(-2 * phi1) * g
    check(a - rot(-phi2) * t1, "a = m + R(-2 phi1) g = R(-phi2) t1")
    check(h - rot(2 * phi2) * a, "h = R(2 phi2) a, so psi = 2 phi2")
    check(rot(phi1).T * g - t2, "R(phi1)^T g = t2")
    check(g.dot(g) - (C2[0] ** 2 + C2[1] ** 2), "|g| = |C2|")
    check(h.dot(h) - (C1[0] ** 2 + C1[1] ** 2), "|h| = |C1|")
    # Polar kinematics: x = r sin(gamma), y = -r cos(gamma), phi = gamma - alpha.
    r = sp.symbols("r", positive=True)
    v, w = U
    pose = sp.Matrix([r * sp.sin(gamma), -r * sp.cos(gamma), gamma - alpha])
    xdot = camera_kinematics(pose, U, 0)
    r_dot, gamma_dot = -v * sp.cos(alpha), v * sp.sin(alpha) / r
    moved = pose.jacobian([r, gamma, alpha]) * sp.Matrix(
        [r_dot, gamma_dot, gamma_dot - w]
    )
    check(moved - xdot, "polar kinematics: r' = -v cos a, gamma' = v sin a / r")
    # The Lyapunov identity, for the generated law itself: c = k_v / max(rho, rho_s)
    # (a positive symbol; the max is where the speed saturates) and sinc written out.
    law = polar_law().subs(sp.Max(rho, rho_s), k_v / c)
    law = law.replace(sp.sinc, lambda z: sp.sin(z) / z)
    law_v, law_w = law
    rates = {
        "rho": -law_v * sp.cos(alpha) / rho1,
        "gamma": law_v * sp.sin(alpha) / (rho * rho1),
    }
    rates["alpha"] = rates["gamma"] - law_w
    V = lyapunov(rho, alpha, gamma)
    V_dot = (
        V.diff(rho) * rates["rho"]
        + V.diff(alpha) * rates["alpha"]
        + V.diff(gamma) * rates["gamma"]
    )
    claim = (
        -c * rho**2 * sp.cos(alpha) ** 2 / rho1
        - k_alpha * alpha**2
        + c * (1 / rho1 - 1 / L) * alpha * sp.sin(alpha) * sp.cos(alpha)
    )
    check(sp.expand(V_dot - claim), "V' of the polar law")
    return {
        "terms": "rho = |C2|/|C1|, psi = 2 phi2, u = t2/|t1| from T and phi1",
        "kinematics": "r' = -v cos(alpha), gamma' = v sin(alpha)/r, alpha' = "
        "gamma' - omega",
        "lyapunov": "V' = -c rho^2 cos^2(alpha)/|C1| - k_alpha alpha^2 + c (1/|C1| - "
        "1/L) alpha sin(alpha) cos(alpha)",
    }


def functions() -> list:
    """Specs of the generated polar-law functions."""
    from derivations.emit import Spec
    from derivations.symbols import N
    from derivations.symbols import phi1 as phi1_sym

    terms = polar_terms(N, phi1_sym)
    x, y, phi = C2
    gamma_true = sp.atan2(x, -y)
    wrapped = gamma_true - phi
    alpha_true = sp.atan2(sp.sin(wrapped), sp.cos(wrapped))
    rho_true = sp.sqrt(x**2 + y**2) / rho1
    gains = (
        ("k_v", k_v, "speed gain, m/s"),
        ("rho_s", rho_s, "distance (units of |C1|) below which v scales with it"),
        ("k_alpha", k_alpha, "bearing gain, 1/s"),
        ("h", h_gain, "weight of the line of sight"),
        ("L", L, "positive stand-in for |C1|, m"),
    )
    return [
        Spec(
            "ib_polar_terms",
            "Scale-free polar terms of camera 2 from the tensor (theory §13).",
            (
                ("T", N, "tensor (8,), any scale and sign"),
                ("phi1", phi1_sym, "camera 1 heading, rad"),
            ),
            (
                ("rho", terms["rho"], "|C2| / |C1|"),
                ("psi", terms["psi"], "2 phi2 modulo 2 pi, rad"),
                ("u", terms["u"], "t2 / |t1| up to the sign of T (2,)"),
                ("h_unit", terms["h_unit"], "h / |h| = R(phi2) t1 / |t1| up to sign"),
            ),
        ),
        Spec(
            "ib_polar_law",
            "The polar law (v, omega) from the polar state (theory §13).",
            (
                ("rho", rho, "distance, units of |C1|"),
                ("alpha", alpha, "bearing of the target from the heading, CCW, rad"),
                ("gamma", gamma, "line of sight to the target, CCW from +y, rad"),
                *gains,
            ),
            (("u", polar_law(), "(v, omega), m/s and rad/s"),),
        ),
        Spec(
            "ib_polar_lyapunov",
            "True polar state and V of the polar law along a run (analysis only).",
            (
                ("c2", C2, "camera 2 pose (m, m, rad)"),
                ("rho1", rho1, "|C1|, m"),
                *gains[3:],
            ),
            (
                (
                    "state",
                    sp.Matrix([rho_true, alpha_true, gamma_true]),
                    "(rho, alpha, gamma)",
                ),
                ("V", sp.Matrix([lyapunov(rho_true, alpha_true, gamma_true)]), "(1,)"),
            ),
        ),
    ]
