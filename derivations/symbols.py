"""The symbols shared by every derivation, with the conventions of theory §1."""

from __future__ import annotations

import random

import sympy as sp

#: Camera 1 (fixed auxiliary view) pose, metres and radians.
x1, y1, phi1 = sp.symbols("x1 y1 phi1", real=True)
#: Camera 2 (current view) pose, metres and radians; also the EKF state.
x2, y2, phi2 = sp.symbols("x2 y2 phi2", real=True)
#: Linear (m/s) and angular (rad/s, CCW positive) velocity commands.
v, omega = sp.symbols("v omega", real=True)
#: Camera offset ahead of the wheel axle (m) and sampling period (s).
ell = sp.symbols("ell", real=True)
Ts = sp.symbols("Ts", positive=True)
#: Constant normaliser of D_A (the metric T121 at some instant; a tuning constant).
T_N = sp.symbols("T_N", real=True, nonzero=True)
#: Current metric T121, the normaliser of D_B.
T121m = sp.symbols("T121m", real=True, nonzero=True)

#: The eight (normalised) tensor elements as free symbols, in the package order.
N = sp.Matrix(sp.symbols("N111 N112 N121 N122 N211 N212 N221 N222", real=True))

C1 = sp.Matrix([x1, y1, phi1])
C2 = sp.Matrix([x2, y2, phi2])
U = sp.Matrix([v, omega])


def rot(angle: sp.Expr) -> sp.Matrix:
    """Rotation ``R(angle) = [[c, -s], [s, c]]`` (camera to global)."""
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


def translation(pose: sp.Matrix) -> sp.Matrix:
    """``t = -R(phi)^T (x, y)``: the origin (camera 3) in the camera's frame."""
    return -rot(pose[2]).T * sp.Matrix([pose[0], pose[1]])


def camera_kinematics(pose: sp.Matrix, u: sp.Matrix, offset: sp.Expr) -> sp.Matrix:
    """Eq. (1), derived: the camera sits ``offset`` ahead of the axle midpoint ``r``.

    ``C = r + ell (-sin phi, cos phi)``, ``r' = v (-sin phi, cos phi)``,
    ``phi' = omega``.
    """
    t = sp.Symbol("t", real=True)
    phi_t = sp.Function("phi")(t)
    rx, ry = sp.Function("rx")(t), sp.Function("ry")(t)
    centre = sp.Matrix([rx - offset * sp.sin(phi_t), ry + offset * sp.cos(phi_t)])
    rates = {
        sp.Derivative(rx, t): -u[0] * sp.sin(phi_t),
        sp.Derivative(ry, t): u[0] * sp.cos(phi_t),
        sp.Derivative(phi_t, t): u[1],
    }
    cdot = centre.diff(t).subs(rates).subs(phi_t, pose[2])
    return sp.Matrix([sp.expand(cdot[0]), sp.expand(cdot[1]), u[1]])


def det(M: sp.Matrix) -> sp.Expr:
    """Determinant of a 2x2 or 3x3 matrix by cofactors, without any simplification."""
    if M.shape == (2, 2):
        return M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    if M.shape == (3, 3):
        return sum(M[0, j] * det(M.minor_submatrix(0, j)) * (-1) ** j for j in range(3))
    raise ValueError(f"det supports 2x2 and 3x3 matrices, got {M.shape}")


def _exact_points(expr: sp.Expr, count: int = 6) -> bool | None:
    """Decide ``expr == 0`` by exact evaluation at random rational points.

    Each angle ``a`` that appears only inside ``sin(a)``/``cos(a)`` is replaced by an
    exact rational point ``(sin a, cos a) = (2t, 1 - t^2) / (1 + t^2)`` of the unit
    circle, every other symbol by a random rational. A non-zero rational function of
    these values vanishes at ``count`` random points with negligible probability
    (Schwartz-Zippel), so a zero at all of them proves the identity in practice and a
    non-zero value disproves it for certain. Returns ``None`` when an angle also
    appears outside a trigonometric function, where this test does not apply.
    """
    trig = expr.atoms(sp.sin, sp.cos)
    angles = {f.args[0] for f in trig}
    if not all(a.is_Symbol for a in angles):
        return None
    stripped = expr.xreplace({f: sp.Dummy() for f in trig})
    if stripped.free_symbols & angles:
        return None
    rng = random.Random(20261212)
    for _ in range(count):
        values: dict[sp.Basic, sp.Expr] = {}
        for a in sorted(angles, key=str):
            t = sp.Rational(rng.randint(-97, 97), rng.randint(1, 89))
            values[sp.sin(a)] = 2 * t / (1 + t**2)
            values[sp.cos(a)] = (1 - t**2) / (1 + t**2)
        others = sorted(expr.free_symbols - angles, key=str)
        values.update(
            {s: sp.Rational(rng.randint(1, 97), rng.randint(1, 89)) for s in others}
        )
        if sp.nsimplify(expr.xreplace(values)) != 0:
            return False
    return True


def is_zero(expr: sp.Expr | sp.Matrix) -> bool:
    """Whether ``expr`` is identically zero (every entry, for a matrix)."""
    items = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    for e in items:
        verdict = _exact_points(sp.sympify(e))
        if verdict is None:
            verdict = sp.simplify(sp.expand_trig(sp.expand(e))) == 0
        if not verdict:
            return False
    return True


def check(expr: sp.Expr | sp.Matrix, claim: str) -> None:
    """Assert that ``expr`` is identically zero; ``claim`` says what that proves."""
    if not is_zero(expr):
        raise AssertionError(f"derivation check failed: {claim}")
