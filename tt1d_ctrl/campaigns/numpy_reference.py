"""The benchmark's yardstick: the PB closed loop written in plain NumPy.

``tt1d bench`` times the package's position-based loop (the fused EKF, law (13),
:mod:`tt1d_ctrl.runtime.pb_step`) against this loop, which does the same work a
step the way one would write it without generated functions: the bearings, the
design rows, the SVD, the null vector and its covariance, the EKF's predict and
update with the Jacobians of eq. (2) and eq. (11) coded by hand, law (13) and the
exact flow of the plant, all NumPy on small arrays. Measured on the same machine
in the same sitting, the ratio of the two times holds from one machine to another
(the issue's target: the package at least 4x faster).

It is a yardstick, not a second implementation: only the benchmark runs it, and a
test checks that it follows the package's loop (poses within 1e-9 m on the bench
scenario), so that it does the same work and not less.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.references import path_point
from tt1d_ctrl.conventions import I121, MEASURED_ELEMENTS, wrap_angle
from tt1d_ctrl.geometry._linear_fit import NULL_K
from tt1d_ctrl.registry import ROLES
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.simulation import prior_of_start

#: The filter this loop is the plain-NumPy twin of.
FUSED = ROLES["fused_filter"]

__all__ = ["numpy_pb_loop"]

_Z = list(MEASURED_ELEMENTS)


def _bearings(pose, xy, sigma, z):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = xy[:, 0] - pose[0], xy[:, 1] - pose[1]
    return wrap_angle(np.arctan2(c * dx + s * dy, c * dy - s * dx) + sigma * z)


def _measurement(x, c1):
    """``h`` (3,) and ``H`` (3, 3) of the normalised elements (eq. (4), (11))."""
    s1, k1 = math.sin(c1[2]), math.cos(c1[2])
    tx1, ty1 = -(k1 * c1[0] + s1 * c1[1]), s1 * c1[0] - k1 * c1[1]
    s, c = math.sin(x[2]), math.cos(x[2])
    tx2, ty2 = -(c * x[0] + s * x[1]), s * x[0] - c * x[1]
    Tm = np.array([ty1 * s - tx2 * k1, -tx1 * s - ty2 * k1, ty1 * s - ty2 * s1])
    Hm = np.array(
        [
            [k1 * c, k1 * s, ty1 * c - k1 * ty2],
            [-k1 * s, k1 * c, -tx1 * c + k1 * tx2],
            [-s1 * s, s1 * c, ty1 * c + s1 * tx2],
        ]
    )
    t121 = ty1 * c + tx2 * s1
    d121 = np.array([-s1 * c, -s1 * s, -ty1 * s + s1 * ty2])
    h = Tm / t121
    return h, (Hm - np.outer(h, d121)) / t121


def _unsupported(sc: Scenario) -> str | None:
    """What of the scenario this loop does not do (None: it follows the package's).

    The PB scheme with the fused EKF (camera 1 the start view, known to the filter
    as its prior), R estimated from the fit, law (13) alone with the increment
    feed-forward, the ideal sensor seeing every landmark, the camera offset known
    exactly, no actuator noise and a new command accepted every control period.
    """
    p, r, sensor = sc.pb, sc.robot, sc.sensor
    checks = (
        (sc.scheme == "pb", "scheme = 'pb'"),
        (p.filter == FUSED, f"pb.filter = {FUSED!r}"),
        (p.camera1_state == "known", "pb.camera1_state = 'known'"),
        (sc.scene.camera1 == "initial", "scene.camera1 = 'initial'"),
        (p.orientation_gain == 0, "pb.orientation_gain = 0"),
        (p.measurement_noise == "estimated", "pb.measurement_noise = 'estimated'"),
        (p.feedforward == "increment", "pb.feedforward = 'increment'"),
        (r.ell_error == 0, "robot.ell_error_m = 0"),
        (r.noise_v == 0 and r.noise_omega == 0, "no actuator noise"),
        (r.actuation_rate * p.Ts >= 1 - 1e-9, "robot.actuation_rate_hz >= 1 / pb.Ts"),
        (sensor.mode != "analytic" and sc.camera.mode != "rendered", "ideal sensor"),
        (
            sensor.outlier_fraction == 0 and sensor.dropout_fraction == 0,
            "no outliers or dropped points",
        ),
        (not any(sc.camera.center_error), "no projection-centre error"),
    )
    for ok, needs in checks:
        if not ok:
            return f"needs {needs}"
    return None


def _heading(a: float) -> NDArray[np.float64]:
    """The unit vector of heading ``a`` (rad): (-sin a, cos a)."""
    return np.array([-math.sin(a), math.cos(a)])


def numpy_pb_loop(sc: Scenario) -> NDArray[np.float64]:
    """Run the PB benchmark scenario's closed loop in plain NumPy.

    Parameters
    ----------
    sc : Scenario
        A scenario of the kind the benchmark times
        (:func:`tt1d_ctrl.campaigns.bench._scenario`): see :func:`_unsupported`.

    Returns
    -------
    ndarray, shape (n + 1, 3)
        The true poses (m, m, rad), as ``simulate(sc).x``.

    Raises
    ------
    ValueError
        For a scenario outside what this loop does.
    """
    why = _unsupported(sc)
    if why is not None:
        raise ValueError(f"numpy_pb_loop does not cover this scenario: {why}")
    p, r = sc.pb, sc.robot
    period, ell = p.Ts, r.ell
    n = max(1, math.ceil(sc.duration / period - 1e-9))
    rng = np.random.default_rng(sc.seed)
    xy = sc.scene.landmarks()[:, :2]
    sigma = sc.sensor.noise
    m = xy.shape[0]
    start = np.array(r.x0, dtype=float)
    draws = [rng.standard_normal(m) if sigma > 0 else np.zeros(m) for _ in range(2)]
    th1 = _bearings(start, xy, sigma, draws[0])
    th3 = _bearings(np.zeros(3), xy, sigma, draws[1])
    K = NULL_K.reshape(2, 2, 2, 6)
    u1, w3 = (
        np.column_stack((np.sin(th1), np.cos(th1))),
        np.column_stack((np.sin(th3), np.cos(th3))),
    )
    C = np.einsum("ni,nk,ijkc->jnc", u1, w3, K)
    x_hat = prior_of_start(sc)
    c1 = x_hat.copy()
    x0d, y0d = float(x_hat[0]), float(x_hat[1])
    P = np.diag(np.square(p.prior_sigma))
    Q = np.diag(np.square(p.process_sigma))
    floor = np.eye(3) * p.measurement_sigma**2
    gains = np.asarray(p.k, dtype=float)
    pose = start.copy()
    poses = np.zeros((n + 1, 3))
    poses[0] = pose
    u = np.zeros(2)
    z = np.zeros(m)
    for k in range(n):
        t = k * period
        if sigma > 0:
            rng.standard_normal(out=z)
        th2 = _bearings(pose, xy, sigma, z)
        M = np.sin(th2)[:, None] * C[0] + np.cos(th2)[:, None] * C[1]
        _, sv, vt = np.linalg.svd(M, full_matrices=False)
        T = NULL_K @ vt[-1]
        T /= np.linalg.norm(T)
        if k > 0:  # predict with the command executed (eq. (2) and its F)
            v, w = u
            s, c = math.sin(x_hat[2]), math.cos(x_hat[2])
            F = np.array(
                [
                    [1.0, 0.0, period * (w * ell * s - v * c)],
                    [0.0, 1.0, -period * (w * ell * c + v * s)],
                    [0.0, 0.0, 1.0],
                ]
            )
            x_hat = x_hat + period * np.array(
                [-(w * ell * c + v * s), -(w * ell * s - v * c), w]
            )
            P = F @ P @ F.T + Q
        gap = sv[-2] / max(sv[-1], 1e-15 * sv[0])
        if gap >= sc.sensor.min_gap and abs(T[I121]) >= 1e-9:
            N = T / T[I121]
            scale = sv[-1] / math.sqrt(m - 5) / sv[:-1]
            B = NULL_K @ (vt[:-1].T * scale)
            L = (B - np.outer(N, B[I121])) / T[I121]
            R = (L @ L.T)[np.ix_(_Z, _Z)] + floor
            h, H = _measurement(x_hat, c1)
            y = N[_Z] - h
            S = H @ P @ H.T + R
            G = np.linalg.solve(S, H @ P).T  # no NIS gate (as the scenario's filter)
            x_hat = x_hat + G @ y
            ikh = np.eye(3) - G @ H
            P = ikh @ P @ ikh.T + G @ R @ G.T
        x_hat[2] = wrap_angle(x_hat[2])
        xd, yd, _, _ = path_point(t, x0d, y0d, p.tau, p.path_exponent)
        xn, yn, _, _ = path_point(t + period, x0d, y0d, p.tau, p.path_exponent)
        nu = np.array([(xn - xd) / period, (yn - yd) / period])
        nu -= gains * (x_hat[:2] - (xd, yd))
        s, c = math.sin(x_hat[2]), math.cos(x_hat[2])
        cmd = np.array([-s * nu[0] + c * nu[1], -(c * nu[0] + s * nu[1]) / ell])
        u = np.clip(cmd, [-r.v_max, -r.omega_max], [r.v_max, r.omega_max])
        v, w = u  # the exact flow of eq. (1) over the period
        a = w * period / 2
        sinc = math.sin(a) / a if a != 0 else 1.0
        centre = (
            pose[:2]
            - ell * _heading(pose[2])
            + v * period * sinc * _heading(pose[2] + a)
            + ell * _heading(pose[2] + w * period)
        )
        pose = np.array([centre[0], centre[1], wrap_angle(pose[2] + w * period)])
        poses[k + 1] = pose
    return poses
