"""Stability verdicts of the position-based scheme (paper §IV-B, theory §7).

* **error dynamics** ``xi_{k+1} = (1 - k Ts) xi_k`` of law (13): discrete
  eigenvalues from python-control (``ct.ss``, ``poles``), against the decay measured
  in a step experiment on the true plant;
* **zero dynamics** (the heading): linearised along the reference path.

Every derived quantity comes from the generated functions.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.control.references import path_reference
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.sim.metrics import envelope
from tt1d_ctrl.sim.robot import Robot
from tt1d_ctrl.sim.run_record import RunRecord, Verdict
from tt1d_ctrl.sim.scenario import Scenario

__all__ = [
    "STEP_RATIO_ATOL",
    "error_dynamics_verdict",
    "pb_error_system",
    "pb_stability",
    "pb_step_experiment",
    "pb_zero_dynamics",
]

Array = NDArray[np.float64]

#: Largest difference of the measured per-step ratio from the eigenvalue 1 - k Ts.
STEP_RATIO_ATOL = 0.02


def pb_error_system(k: ArrayLike, Ts: float) -> ct.StateSpace:
    """Closed-loop error dynamics of law (13): ``xi_{k+1} = (1 - k Ts) xi_k + Ts w``.

    Parameters
    ----------
    k : array_like, shape (2,)
        Gains (1/s).
    Ts : float
        Sampling period (s).

    Returns
    -------
    control.StateSpace
        Discrete-time (``dt = Ts``), 2 states (position errors, m), input ``w`` the
        velocity mismatch (m/s), outputs the errors.
    """
    k = np.asarray(k, dtype=float)
    return ct.ss(np.diag(1.0 - k * Ts), Ts * np.eye(2), np.eye(2), np.zeros((2, 2)), Ts)


def pb_step_experiment(
    sc: Scenario,
    k: ArrayLike | None = None,
    offset: ArrayLike = (0.001, -0.001),
    steps: int = 8,
) -> dict[str, Array]:
    """Decay of a position offset under law (13) on the true plant.

    The robot of the scenario (exact flow with its true ``robot.ell``, actuators;
    actuator noise off) starts at ``robot.x0`` with a constant reference displaced by
    ``offset`` (m), fed back with its true pose through the law as the run's
    controller has it (its assumed offset ``robot.ell_model``): the controller and
    plant of the run, mismatches included, without the filter. The
    offset is small (1 mm) so that the heading turns little in a step: the exact flow
    departs from eq. (2) by about ``omega Ts / 2`` of the step, ``omega ~ k e / ell``.

    Parameters
    ----------
    sc : Scenario
        The scenario: its robot (start ``robot.x0``, ``ell``, actuators) and its PB
        period ``pb.Ts`` (s) and gains ``pb.k``.
    k : array_like, shape (2,), optional
        Gains of law (13) (1/s); default the scenario's ``pb.k``.
    offset : array_like, shape (2,), optional
        Offset of the reference from the start position (m); default (1 mm, -1 mm).
    steps : int, optional
        Number of control periods simulated (default 8).

    Returns
    -------
    dict
        ``t`` (steps+1,) s, ``error`` (steps+1, 2) m, ``ratio`` (2,) least-squares
        per-step ratio ``sum e_{k+1} e_k / sum e_k^2``, ``predicted`` (steps+1, 2)
        the python-control response of :func:`pb_error_system`.
    """
    p = sc.pb
    gains = np.asarray(p.k if k is None else k, dtype=float)
    robot = Robot(
        replace(sc.robot, noise_v=0.0, noise_omega=0.0), np.random.default_rng(0)
    )
    io = Evaluator("io_linearization")
    ref = robot.x[:2] + np.asarray(offset, dtype=float)
    e = np.zeros((steps + 1, 2))
    for j in range(steps):
        e[j] = robot.x[:2] - ref
        _, m_inv = io(robot.x[2], sc.robot.ell_model)  # the law's own offset
        robot.command(m_inv @ (-gains * e[j]))
        robot.advance(p.Ts)
    e[steps] = robot.x[:2] - ref
    ratio = np.sum(e[1:] * e[:-1], axis=0) / np.sum(e[:-1] ** 2, axis=0)
    t = np.arange(steps + 1) * p.Ts
    resp = ct.initial_response(pb_error_system(gains, p.Ts), T=t, X0=e[0])
    return {"t": t, "error": e, "ratio": ratio, "predicted": np.asarray(resp.outputs).T}


def pb_zero_dynamics(rec: RunRecord) -> dict[str, Array]:
    """The heading under perfect tracking, linearised along the reference path.

    With ``xi = 0`` law (13) sets ``omega(phi) = [M^-1(phi) xd']_2``; the discrete zero
    dynamics ``phi_{k+1} = phi_k + Ts omega(phi_k)`` have the eigenvalue
    ``1 + Ts d omega / d phi`` at the path tangent heading (central difference of the
    generated ``io_linearization``).

    Parameters
    ----------
    rec : RunRecord
        A PB run: its times ``t``, first reference ``refs[0]`` (m), true headings
        (rad) and the scenario's path (``pb.tau``, ``pb.path_exponent``), ``pb.Ts``
        (s) and ``robot.ell`` (m).

    Returns
    -------
    dict
        ``t`` (n,) s, ``eigenvalue`` (n,) (dimensionless), ``moving`` (n,) bool
        (reference speed > 1 mm/s), ``tangent`` (n,) rad and ``lag`` (n,) rad, the
        true heading minus the tangent (wrapped).
    """
    sc = rec.scenario
    p = sc.pb
    t = rec.get("t")[: rec.n]
    start = rec.get("refs")[0]
    io = Evaluator("io_linearization")
    rates = np.array([path_reference(tk, start, p.tau, p.path_exponent)[1] for tk in t])
    tangent = np.arctan2(-rates[:, 0], rates[:, 1])
    h = 1e-6
    eig = np.ones(rec.n)
    for j in range(rec.n):
        w = [(io(tangent[j] + d, sc.robot.ell)[1] @ rates[j])[1] for d in (h, -h)]
        eig[j] = 1.0 + p.Ts * (w[0] - w[1]) / (2 * h)
    moving = np.hypot(rates[:, 0], rates[:, 1]) > 1e-3
    lag = wrap_angle(rec.get("x")[: rec.n, 2] - tangent)
    return {"t": t, "eigenvalue": eig, "moving": moving, "tangent": tangent, "lag": lag}


def pb_stability(
    rec: RunRecord, k: ArrayLike | None = None
) -> tuple[list[Verdict], dict[str, Any], dict[str, Any]]:
    """Verdicts on the PB error dynamics and zero dynamics.

    Parameters
    ----------
    rec : RunRecord
        A PB run.
    k : array_like, shape (2,), optional
        Gains to analyse instead of the scenario's (to show an unstable choice; the
        run itself is not repeated).

    Returns
    -------
    verdicts, details, series
        ``pb.error_dynamics`` and ``pb.zero_dynamics``; JSON-ready figures; arrays for
        the figures (``step``: the step experiment, ``zero``: the zero dynamics).
    """
    sc = rec.scenario
    gains = np.asarray(sc.pb.k if k is None else k, dtype=float)
    Ts = sc.pb.Ts
    step = pb_step_experiment(sc, gains)
    verdicts = [error_dynamics_verdict(sc, gains, step)]
    zd = pb_zero_dynamics(rec)
    mv: NDArray[np.bool_] = np.asarray(zd["moving"], dtype=bool)
    final_phi = float(wrap_angle(rec.get("x")[-1, 2]))
    _, worst_phi = envelope(rec.get("t"), rec.get("x"), sc.tolerances.window)
    tol = sc.tolerances.orientation
    eig_mv = zd["eigenvalue"][mv]
    stable = bool(mv.any() and np.all(np.abs(eig_mv) < 1.0))
    ok = stable and worst_phi <= tol
    why = (
        "The heading follows the path tangent (eigenvalue 1 - Ts·V/ℓ for speed V; "
        "the lag is largest at the start, where the path leaves at an angle to "
        "the start heading) and is not driven once the reference stops "
        "(eigenvalue 1): the path must arrive tangent to the y axis (theory §7)."
    )
    if stable and not ok:
        why = (
            "The zero dynamics are stable, but the heading is "
            f"{math.degrees(worst_phi):.3g} deg off over the last "
            f"{sc.tolerances.window:g} s, beyond the tolerance: not their doing "
            "(the law steers the estimated heading; see the estimate's error in "
            "pb.estimation). " + why
        )
    elif not mv.any():
        why = "The reference never moved: no zero dynamics to judge. " + why
    verdicts.append(
        Verdict(
            "pb.zero_dynamics",
            "Zero dynamics (orientation) of the IO-linearised loop",
            ok,
            "the linearised heading dynamics along the reference, 1 + Ts·∂ω/∂φ, lie "
            "inside the unit circle while the reference moves (0 < Ts·V/ℓ < 2 for "
            "speed V; a camera behind the axle, ℓ < 0, or a reference too fast for "
            f"Ts break it), and the heading keeps the tolerance "
            f"({math.degrees(tol):g} deg) over the last {sc.tolerances.window:g} s",
            {
                "eigenvalue_min": float(eig_mv.min()) if mv.any() else None,
                "eigenvalue_max": float(eig_mv.max()) if mv.any() else None,
                "eigenvalue_at_rest": float(zd["eigenvalue"][~mv].mean())
                if (~mv).any()
                else None,
                "max_abs_heading_lag_deg": float(
                    np.degrees(np.abs(zd["lag"][mv]).max())
                )
                if mv.any()
                else None,
                "heading_lag_at_arrival_deg": float(np.degrees(zd["lag"][mv][-1]))
                if mv.any()
                else None,
                "final_heading_deg": math.degrees(final_phi),
                "envelope_heading_deg": math.degrees(worst_phi),
            },
            why,
        )
    )
    details = {"gains": gains, "Ts": Ts, "step_ratio": step["ratio"]}
    return verdicts, details, {"step": step, "zero": zd}


def error_dynamics_verdict(
    sc: Scenario, gains: ArrayLike, step: dict[str, Array] | None = None
) -> Verdict:
    """``pb.error_dynamics``: the realised per-step error ratio is the designed one.

    The design is ``xi_{k+1} = (1 - k Ts) xi_k`` (python-control poles of
    :func:`pb_error_system`). The check measures the ratio on the run's own plant
    (:func:`pb_step_experiment`: the true ``ell``, the actuators, the law with the
    controller's ``ell_model``): a wrong assumed offset, or a plant that departs from
    eq. (2), shows as a ratio away from the design.

    Parameters
    ----------
    sc : Scenario
        The scenario: its PB period ``pb.Ts`` (s), robot and assumed offset.
    gains : array_like, shape (2,)
        Gains ``k`` of law (13) for x and y (1/s).
    step : dict, optional
        The output of :func:`pb_step_experiment` for these gains (computed if
        omitted).

    Returns
    -------
    Verdict
        Passed when every measured ratio is within :data:`STEP_RATIO_ATOL` of its
        designed eigenvalue ``1 - k_i Ts`` and inside the unit circle. Numbers: the
        gains, ``k Ts``, the design poles, the measured ratios, both offsets (m).
    """
    gains = np.asarray(gains, dtype=float)
    Ts = sc.pb.Ts
    step = pb_step_experiment(sc, gains) if step is None else step
    poles = np.real(pb_error_system(gains, Ts).poles())
    design = 1.0 - gains * Ts
    ratio = np.asarray(step["ratio"], dtype=float)
    close = bool(np.all(np.abs(ratio - design) <= STEP_RATIO_ATOL))
    # Strictly inside the unit circle, designed and measured (k Ts = 2 is marginal).
    contracting = bool(np.all(np.abs(ratio) < 1.0) and np.all(np.abs(poles) < 1.0))
    offset_mm = 1000 * float(np.abs(step["error"][0]).max())
    if not contracting:
        detail = (
            "The measured error grows by |ratio| > 1 per step: the sampled loop is "
            "unstable (0 < k·Ts < 2 is needed, theory E11)."
        )
    elif not close:
        detail = (
            "The error contracts, but not at the designed rate: the plant is not "
            f"the one law (13) was designed for (ℓ = {sc.robot.ell:g} m, the law "
            f"assumes {sc.robot.ell_model:g} m)."
        )
    else:
        detail = "The realised error dynamics are the designed ones."
    detail += (
        f" Measured in a small-signal step experiment on the run's plant (reference "
        f"displaced by {offset_mm:g} mm per axis, true-pose feedback): the paper run "
        "starts on its reference and has no transient to measure."
    )
    return Verdict(
        "pb.error_dynamics",
        "Closed-loop error dynamics ξ_{k+1} = (1 - k·Ts) ξ_k of law (13)",
        close and contracting,
        "the per-step error ratio measured on the run's plant (true ℓ, actuators, "
        f"the law's assumed ℓ) is within {STEP_RATIO_ATOL:g} of the designed "
        "eigenvalue 1 - k_i·Ts in each axis, and both are inside the unit circle",
        {
            "k_1": gains[0],
            "k_2": gains[1],
            "Ts_s": Ts,
            "kTs_1": gains[0] * Ts,
            "kTs_2": gains[1] * Ts,
            "pole_1": design[0],
            "pole_2": design[1],
            "max_abs_pole": float(np.abs(poles).max()),
            "measured_ratio_1": ratio[0],
            "measured_ratio_2": ratio[1],
            "ell_m": sc.robot.ell,
            "ell_model_m": sc.robot.ell_model,
            "step_offset_m": offset_mm / 1000,
            "step_steps": int(step["t"].size - 1),
            "monotone": bool(np.all(gains * Ts <= 1.0)),
        },
        detail,
    )
