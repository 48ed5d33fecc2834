"""Discrete model, EKF measurement, observability, IO-linearising law (theory §5-§7).

* The discrete model (2) is derived as the forward-Euler step of eq. (1); its
  Jacobians ``F = df/dx`` and ``G = df/du`` follow by differentiation.
* The exact flow of eq. (1) under a held command (zero-order hold) is derived by
  integrating the axle-midpoint motion on its arc; it is what the simulated plant uses.
* The EKF measures ``h(x) = (T122, T211, T111) / T121`` of the current camera pose
  ``x = (x2, y2, phi2)`` for a known camera 1; its Jacobian, the metric form of
  eq. (11), and the observability matrix ``[H; HF; HF^2]`` follow.
* Eq. (12)-(13): ``M(phi)`` relates commands to position increments, ``M^-1`` is the
  IO-linearising law.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from derivations.symbols import (
    C1,
    C2,
    Ts,
    U,
    camera_kinematics,
    check,
    det,
    ell,
    translation,
)
from derivations.tensor import tensor_from_poses

#: Indices of the measured elements T122, T211, T111 in the package order.
MEASURED = (3, 4, 0)
#: Hold time of one command in the exact flow (s).
dt = sp.symbols("dt", positive=True)


@cache
def discrete_model() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """``(f, F, G)``: eq. (2) ``x+ = x + Ts x'`` and its Jacobians in x and u."""
    f = C2 + Ts * camera_kinematics(C2, U, ell)
    return f, f.jacobian(C2), f.jacobian(U)


@cache
def exact_flow() -> sp.Matrix:
    """Camera pose after holding ``u`` for ``dt`` seconds, exactly (eq. (1) solved).

    The axle midpoint moves by ``v dt sinc(omega dt / 2)`` along the mean heading
    ``phi + omega dt / 2``; the camera sits ``ell`` ahead of it. ``sinc(0) = 1``
    makes the straight-line case a limit, not a division by zero.
    """
    x, y, phi = C2
    v, w = U
    heading = lambda a: sp.Matrix([-sp.sin(a), sp.cos(a)])  # noqa: E731
    axle = sp.Matrix([x, y]) - ell * heading(phi)
    chord = v * dt * sp.sinc(w * dt / 2) * heading(phi + w * dt / 2)
    centre = axle + chord + ell * heading(phi + w * dt)
    return sp.Matrix([centre[0], centre[1], phi + w * dt])


@cache
def measurement() -> dict[str, sp.Matrix]:
    """Metric and normalised measurement and Jacobian of the EKF (theory §6)."""
    T = tensor_from_poses()
    h_m = sp.Matrix([T[i] for i in MEASURED])
    h_n = h_m / T[2]
    return {
        "h_metric": h_m,
        "H_metric": sp.simplify(h_m.jacobian(C2)),
        "h": h_n,
        "H": h_n.jacobian(C2),
        "H_c1": h_n.jacobian(C1),
    }


def observability_matrix(H: sp.Matrix, F: sp.Matrix) -> sp.Matrix:
    """``[H; H F; H F^2]`` (9x3) for a 3-state system."""
    return sp.Matrix.vstack(H, H * F, H * F * F)


@cache
def io_linearization() -> tuple[sp.Matrix, sp.Matrix]:
    """``(M, M^-1)``: ``(x, y)+ = (x, y) + Ts M u`` and the law (13)."""
    _, _, G = discrete_model()
    M = sp.simplify(G[:2, :] / Ts)
    return M, sp.simplify(M.inv())


def verify() -> dict[str, str]:
    """Check every claim of theory §5-§7 symbolically; return what was proven."""
    f, F, G = discrete_model()
    x, y, phi = C2
    v, w = U
    s, c = sp.sin(phi), sp.cos(phi)
    check(
        f
        - sp.Matrix(
            [
                x - Ts * (w * ell * c + v * s),
                y - Ts * (w * ell * s - v * c),
                phi + Ts * w,
            ]
        ),
        "eq. (2) is the forward-Euler step of eq. (1)",
    )
    check(
        F
        - sp.Matrix(
            [
                [1, 0, Ts * (w * ell * s - v * c)],
                [0, 1, -Ts * (w * ell * c + v * s)],
                [0, 0, 1],
            ]
        ),
        "F of theory §5",
    )
    check(
        G - sp.Matrix([[-Ts * s, -Ts * ell * c], [Ts * c, -Ts * ell * s], [0, Ts]]),
        "G of theory §5",
    )
    flow = exact_flow()
    flow_rate = flow.replace(sp.sinc, lambda z: sp.sin(z) / z).diff(dt)
    at_end = camera_kinematics(flow, U, ell)
    check(flow_rate - at_end, "the exact flow solves eq. (1)")
    check(flow.subs(dt, 0) - C2, "flow starts at x")
    meas = measurement()
    tx1, ty1 = translation(C1)
    tx2, ty2 = translation(C2)
    s1, c1 = sp.sin(C1[2]), sp.cos(C1[2])
    eq11 = sp.Matrix(
        [
            [c1 * c, c1 * s, ty1 * c - ty2 * c1],
            [-c1 * s, c1 * c, -tx1 * c + tx2 * c1],
            [-s1 * s, s1 * c, ty1 * c + tx2 * s1],
        ]
    )
    check(meas["H_metric"] - eq11, "eq. (11) is the metric Jacobian")
    check(det(meas["H_metric"]) + C1[1] * c1 * c, "det H = -y1 cos phi1 cos phi2")
    T121 = tensor_from_poses()[2]
    check(
        det(meas["H"]) + ty1 * C1[1] * c1 / T121**4,
        "det H_n = -ty1 y1 cos phi1 / T121^4",
    )
    M, Minv = io_linearization()
    check(M.det() - ell, "det M = ell")
    check(Minv - sp.Matrix([[-s, c], [-c / ell, -s / ell]]), "M^-1 is eq. (13)")
    return {
        "eq2": "eq. (2) = forward Euler of eq. (1); F, G as theory §5",
        "flow": "exact zero-order-hold flow solves eq. (1)",
        "eq11": "eq. (11) = metric Jacobian, det = -y1 cos phi1 cos phi2",
        "H_n": "det H_n = -ty1 y1 cos phi1 / T121^4",
        "eq13": "det M = ell, M^-1 = eq. (13)",
    }


def functions() -> list:
    """Specs of the generated model, EKF and IO-linearisation functions."""
    from derivations.emit import Spec

    x_in = ("x", C2, "camera pose (x, y, phi) in m, m, rad")
    u_in = ("u", U, "command (v, omega) in m/s, rad/s")
    ell_in = ("ell", ell, "camera offset ahead of the axle, m")
    ts_in = ("Ts", Ts, "sampling period, s")
    c1_in = ("c1", C1, "camera 1 pose (x1, y1, phi1), same length unit as x")
    f, F, G = discrete_model()
    meas = measurement()
    M, Minv = io_linearization()
    return [
        Spec(
            "camera_kinematics",
            "Eq. (1): velocity of the camera centre.",
            (x_in, u_in, ell_in),
            (("xdot", camera_kinematics(C2, U, ell), "(3,) m/s, m/s, rad/s"),),
        ),
        Spec(
            "exact_flow",
            "Exact pose after holding u for dt seconds (zero-order hold).",
            (x_in, u_in, ell_in, ("dt", dt, "hold time, s")),
            (("x_next", exact_flow(), "(3,) pose after dt"),),
        ),
        Spec(
            "discrete_model",
            "Eq. (2) and its Jacobians F = df/dx, G = df/du (theory §5).",
            (x_in, u_in, ts_in, ell_in),
            (("x_next", f, "(3,)"), ("F", F, "(3, 3)"), ("G", G, "(3, 2)")),
        ),
        Spec(
            "measurement",
            "EKF measurement h = (T122, T211, T111) / T121 and its Jacobian.",
            (x_in, c1_in),
            (("z", meas["h"], "(3,) normalised"), ("H", meas["H"], "(3, 3)")),
        ),
        Spec(
            "measurement_camera1",
            "EKF measurement and its Jacobians in camera 2's and camera 1's poses "
            "(camera 1 estimated with the start, theory §6).",
            (x_in, c1_in),
            (
                ("z", meas["h"], "(3,) normalised"),
                ("H", meas["H"], "(3, 3), d z / d x"),
                ("H1", meas["H_c1"], "(3, 3), d z / d c1"),
            ),
        ),
        Spec(
            "measurement_metric",
            "Metric (T122, T211, T111) and eq. (11).",
            (x_in, c1_in),
            (("z", meas["h_metric"], "(3,) m"), ("H", meas["H_metric"], "(3, 3)")),
        ),
        Spec(
            "observability",
            "Observability matrices [H; HF; HF^2] (normalised and metric H).",
            (x_in, u_in, c1_in, ts_in, ell_in),
            (
                ("O", observability_matrix(meas["H"], F), "(9, 3) normalised"),
                ("O_metric", observability_matrix(meas["H_metric"], F), "(9, 3)"),
            ),
        ),
        Spec(
            "io_linearization",
            "Eq. (12)-(13): M(phi) and the IO-linearising law M^-1 (ell != 0).",
            (("phi", C2[2], "camera heading, rad"), ell_in),
            (("M", M, "(2, 2)"), ("M_inv", Minv, "(2, 2), eq. (13)")),
        ),
    ]
