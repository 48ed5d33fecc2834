"""Stability verdicts of the image-based two-step law (paper §III, theory §4).

From a finished run:

* **reaching condition** ``s_i ds_i/dt < 0`` of law (7), checked on the logged
  surfaces outside the quasi-sliding band ``delta_i = kappa_i dt + 3 sigma_i`` (the
  band of a sampled law, widened by the noise ``sigma_i`` of the measured outputs
  against the true ones);
* **Lyapunov function** ``V = s^T s / 2`` decreasing in the reaching phase;
* **commutation** to the bounded law (8) near the singularity of ``D``;
* **second step**: exponential decay of ``T122`` under law (9) at the rate set by
  ``lambda_omega``.

Every derived quantity comes from the generated functions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.control.sliding_mode import Phase
from tt1d_ctrl.conventions import I122
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = [
    "DECAY_RATE_RTOL",
    "ib_outputs",
    "ib_stability",
    "orientation_design_rate",
    "robust_std",
]

Array = NDArray[np.float64]

#: Second step: largest relative error of the measured decay rate of T122.
DECAY_RATE_RTOL = 0.25


def robust_std(a: ArrayLike) -> Array:
    """Standard deviation from the median absolute deviation, per column.

    ``1.4826 * median(|a - median(a)|)``: a noise level that a few large excursions
    do not inflate. Shape (m,) for ``a`` of shape (n, m); 0 for fewer than 2 rows.

    Parameters
    ----------
    a : array_like, shape (n, m)
        Samples, time-major, one column a signal (any unit).

    Returns
    -------
    ndarray, shape (m,)
        The robust standard deviation of each column, in the unit of ``a``.
    """
    a = np.asarray(a, dtype=float)
    if a.shape[0] < 2:
        return np.zeros(a.shape[1:])
    return 1.4826 * np.median(np.abs(a - np.median(a, axis=0)), axis=0)


def ib_outputs(N: ArrayLike) -> Array:
    """Outputs ``xi`` (eq. (5)) of normalised tensors ``N`` (n, 8); shape (n, 2).

    Rows of NaN stay NaN. From the generated ``ib_terms``.

    Parameters
    ----------
    N : array_like, shape (n, 8)
        Normalised tensor elements ``T_ijk / T121`` (dimensionless), one row a
        sample; a row with any non-finite element gives a NaN output row.

    Returns
    -------
    ndarray, shape (n, 2)
        ``(xi1, xi2) = (T112 + T121, T212 + T221)`` normalised (dimensionless).
    """
    N = np.asarray(N, dtype=float)
    ev = Evaluator("ib_terms")
    out = np.full((N.shape[0], 2), np.nan)
    for k, row in enumerate(N):
        if np.all(np.isfinite(row)):
            out[k] = ev(row, 0.0, 1.0, 0.0)[0]
    return out


def _band_change(s: Array, band: Array, pairs: NDArray[np.bool_]) -> dict[str, Any]:
    """Per surface: steps outside the band, share approaching, net change of s²/2."""
    dt_change = 0.5 * (s[1:] ** 2 - s[:-1] ** 2)  # = s ds/dt * dt to first order
    out: dict[str, Any] = {}
    for i in range(2):
        m = pairs & (np.abs(s[:-1, i]) > band[i])
        approach = s[:-1, i] * (s[1:, i] - s[:-1, i]) < 0
        out[f"steps_outside_band_{i + 1}"] = int(m.sum())
        out[f"share_s_dsdt_negative_{i + 1}"] = (
            float(approach[m].mean()) if m.any() else None
        )
        out[f"net_change_in_band_units_{i + 1}"] = float(
            dt_change[m, i].sum() / (0.5 * band[i] ** 2)
        )
    return out


def ib_stability(
    rec: RunRecord, N_true: Array | None = None
) -> tuple[list[Verdict], dict[str, Any], dict[str, Any]]:
    """Verdicts on the stability of the image-based two-step (sliding-mode) law.

    Parameters
    ----------
    rec : RunRecord
        An IB run.
    N_true : ndarray, shape (n, 8), optional
        Its true normalised tensor (computed when omitted).

    Returns
    -------
    verdicts : list of Verdict
        ``ib.reaching``, ``ib.lyapunov``, ``ib.commutation``, ``ib.orientation_decay``
        (the polar law's are :mod:`tt1d_ctrl.analysis.stability_polar`'s).
    details : dict
        JSON-ready figures (band, noise, fit).
    series : dict
        Arrays for the figures: ``xi_true`` (n, 2), ``V`` (n,), ``band`` (2,),
        ``V_band``, the decay fit (``fit_t``, ``fit_N122``).
    """
    sc = rec.scenario
    p = sc.ib
    dt = rec.period
    s = rec.get("s")
    phase = rec.get("phase")
    outputs = rec.get("outputs")
    N = rec.get("N")
    t = rec.get("t")[: rec.n]
    N_true = rec.true_tensor() if N_true is None else N_true
    xi_true = ib_outputs(N_true)

    reach = phase == Phase.REACHING
    sigma = robust_std((outputs - xi_true)[reach]) if reach.any() else np.zeros(2)
    band = np.asarray(p.kappa) * dt + 3.0 * sigma
    pairs = reach[:-1] & reach[1:]
    V = 0.5 * np.sum(s**2, axis=1)
    V_band = 0.5 * float(np.sum(band**2))
    verdicts: list[Verdict] = []

    ch = _band_change(s, band, pairs)
    nets = [ch["net_change_in_band_units_1"], ch["net_change_in_band_units_2"]]
    ok = bool(pairs.any()) and all(v <= 1.0 for v in nets)
    verdicts.append(
        Verdict(
            "ib.reaching",
            "Reaching condition s·ds/dt < 0 of law (7)",
            ok,
            "for each surface, over the law-(7) steps that start outside the band "
            "|s_i| > δ_i = κ_i·dt + 3σ_i, the net change of s_i²/2 is at most one "
            "band (δ_i²/2): outside the band s moves towards 0 on balance",
            {
                "band_1": band[0],
                "band_2": band[1],
                "sigma_xi_1": sigma[0],
                "sigma_xi_2": sigma[1],
                "law7_steps": int(pairs.sum()),
                **ch,
                "max_abs_s_1": float(np.abs(s[reach, 0]).max())
                if reach.any()
                else None,
                "max_abs_s_2": float(np.abs(s[reach, 1]).max())
                if reach.any()
                else None,
            },
            "σ_i is the noise of the measured outputs against the true ones (MAD); "
            "single noisy excursions out of the band are corrected in the next steps."
            if ok
            else "outside the band the surfaces move away from 0: law (7) does not "
            "enforce the sliding mode.",
        )
    )

    above = pairs & (V[:-1] > V_band)
    dV = V[1:] - V[:-1]
    net_V = float(dV[above].sum() / V_band) if V_band > 0 else math.inf
    share_V = float((dV[above] < 0).mean()) if above.any() else None
    ok = bool(pairs.any()) and net_V <= 1.0
    verdicts.append(
        Verdict(
            "ib.lyapunov",
            "V = ½ sᵀs decreasing in the reaching phase",
            ok,
            "over the law-(7) steps with V > V_band = |δ|²/2, the net change of V is "
            "at most V_band",
            {
                "V_band": V_band,
                "steps_above_band": int(above.sum()),
                "share_decreasing": share_V,
                "net_change_in_V_band_units": net_V,
                "V_max_over_V_band": float(V[reach].max() / V_band)
                if reach.any() and V_band > 0
                else None,
            },
            "V stays within a few bands and falls back whenever noise lifts it."
            if ok
            else "V grows: the reaching phase diverges.",
        )
    )

    verdicts.append(_commutation(rec))
    decay, fit = _orientation_decay(rec, N, N_true, t, dt)
    verdicts.append(decay)
    details = {"band": band, "sigma_xi": sigma, "V_band": V_band}
    series = {"xi_true": xi_true, "V": V, "band": band, "V_band": V_band, **fit}
    return verdicts, details, series


def _commutation(rec: RunRecord) -> Verdict:
    """``ib.commutation``, judged on the true decoupling matrix along the run."""
    sc = rec.scenario
    p = sc.ib
    phase = rec.get("phase")
    u = rec.get("u")
    x = rec.get("x")[: rec.n]
    law7 = phase == Phase.REACHING
    first = (phase == Phase.REACHING) | (phase == Phase.BOUNDED)
    threshold = p.switch_det / p.T_N
    dec = Evaluator("decoupling_from_poses")
    c1 = rec.camera1
    true_det = np.array([float(dec(c1, xk, p.T_N, sc.robot.ell)[2][0]) for xk in x])
    near = first & (np.abs(true_det) < threshold)  # the singular neighbourhood
    inside = law7 & (np.abs(true_det) < 0.5 * threshold)  # law (7) deep inside it
    saturated = law7 & near & (np.abs(u[:, 1]) >= sc.robot.omega_max - 1e-9)
    switched = np.flatnonzero(phase == Phase.BOUNDED)
    title = "Commutation to the bounded law (8) near the singularity of D"
    criterion = (
        f"law (7) commutes to (8) before τ = {p.tau:g} s; it never runs where the "
        f"true |det D| is below half the threshold switch_det/T_N = {threshold:.3g} "
        "(the commutation comes before the singularity, whatever the noise of the "
        "measured det D), and it never saturates ω in the singular neighbourhood "
        "(true |det D| below the threshold)"
    )
    numbers: dict[str, Any] = {
        "threshold": threshold,
        "law7_steps_deep_in_singularity": int(inside.sum()),
        "law7_saturated_steps_near_singularity": int(saturated.sum()),
        "min_true_abs_det_law7": float(np.abs(true_det[law7]).min())
        if law7.any()
        else None,
        "max_abs_omega_law7_radps": float(np.abs(u[law7, 1]).max())
        if law7.any()
        else None,
    }
    if not law7.any() or switched.size == 0:
        if not law7.any():
            detail = (
                f"Law (7) never ran (the run ended at t = {rec.n * sc.period:.3g} s, "
                "before the sliding mode's first step): there is no commutation to "
                "judge."
            )
        else:
            why = (
                "the commutation is disabled (switch_det = 0)"
                if p.switch_det == 0
                else "|det D| never fell below the threshold"
            )
            detail = (
                f"The law never commuted ({why}): law (7) ran on towards the "
                "singularity of D at the target position (theory E4), down to a true "
                f"|det D| of {numbers['min_true_abs_det_law7']:.3g}."
            )
        return Verdict("ib.commutation", title, False, criterion, numbers, detail)
    k = int(switched[0])
    t_sw = float(rec.get("t")[k])
    numbers |= {
        "switch_time_s": t_sw,
        "abs_det_at_switch": float(abs(rec.get("det")[k])),
        "true_abs_det_at_switch": float(abs(true_det[k])),
        "distance_to_target_at_switch_m": float(np.hypot(*x[k, :2])),
        "bounded_steps": int(switched.size),
        "max_abs_omega_bounded_radps": float(np.abs(u[switched, 1]).max()),
    }
    ok = t_sw < p.tau and not inside.any() and not saturated.any()
    return Verdict(
        "ib.commutation",
        title,
        bool(ok),
        criterion,
        numbers,
        "D is singular on the whole target position (column 2 vanishes, theory E4); "
        "the commutation keeps ω bounded there."
        if ok
        else "Law (7) ran too close to the singularity of D before commuting "
        "(theory E4): its ω grows as 1/det D there.",
    )


def orientation_design_rate(lam: float, dt: float, median: int = 1) -> float:
    """Decay rate (1/s) of ``tan phi2`` under the sampled law (9).

    Law (9), ``omega = lambda_omega N122 / N112``, gives ``r_{k+1} = r_k - lambda_omega
    dt r_{k-d}`` for ``r = tan phi2`` at the target position (theory §4), where
    ``d = (median - 1) / 2`` is the delay of a median of the last ``median``
    measurements of a monotone decay (its middle sample). The rate is ``-ln|z| / dt``
    of the slowest root of ``z^(d+1) - z^d + lambda_omega dt``; ``d = 0`` gives
    ``-ln(1 - lambda_omega dt) / dt``.

    Parameters
    ----------
    lam : float
        ``lambda_omega`` (1/s).
    dt : float
        Control period (s).
    median : int
        Number of step-2 measurements whose median the law uses (odd, >= 1).

    Returns
    -------
    float
        The rate (1/s), or NaN when the sampled loop does not decay (``|z| >= 1``).
    """
    if median < 1 or median % 2 == 0:
        raise ValueError(f"median must be an odd number >= 1, got {median}")
    d = (median - 1) // 2
    coeffs = np.zeros(d + 2)  # z^(d+1) - z^d + lam dt
    coeffs[0] = 1.0
    coeffs[1] -= 1.0
    coeffs[-1] += lam * dt
    z = float(np.abs(np.roots(coeffs)).max())
    return -math.log(z) / dt if 0.0 < z < 1.0 else math.nan


def _orientation_decay(
    rec: RunRecord, N: Array, N_true: Array, t: Array, dt: float
) -> tuple[Verdict, dict[str, Any]]:
    """Fit |N122| = a exp(-r t) over the second step while above the noise floor."""
    p = rec.scenario.ib
    phase = rec.get("phase")
    idx = np.flatnonzero(phase == Phase.ORIENTATION)
    lam = p.lambda_omega
    design = orientation_design_rate(lam, dt, p.step2_median)
    crit = (
        f"the rate r of |N122| ∝ exp(-r t) fitted over step 2 is within "
        f"{100 * DECAY_RATE_RTOL:g}% of the rate of the sampled law (9), "
        f"-ln|z|/dt of its slowest root z (λ_ω = {lam:g} 1/s, median of "
        f"{p.step2_median} step(s)), on at least 5 samples"
    )
    title = "Second step: exponential decay of T122 at λ_ω"
    if idx.size < 5:
        return Verdict(
            title=title,
            key="ib.orientation_decay",
            passed=False,
            criterion=crit,
            numbers={"samples": int(idx.size)},
            detail="the second step has fewer than 5 samples.",
        ), {}
    y = N[idx, I122]
    noise = robust_std((y - N_true[idx, I122])[:, None])[0]
    floor = max(5.0 * noise, 1e-3)
    above = np.abs(y) > floor
    stop = int(np.argmin(above)) if not above.all() else idx.size
    use = idx[:stop]
    numbers: dict[str, Any] = {
        "lambda_omega_per_s": lam,
        "design_rate_per_s": design,
        "noise_floor": floor,
        "samples": int(use.size),
    }
    if use.size < 5:
        return Verdict(
            "ib.orientation_decay",
            title,
            False,
            crit,
            numbers,
            "|T122| is at the noise floor from the start of step 2.",
        ), {}
    slope, icpt = np.polyfit(t[use], np.log(np.abs(N[use, I122])), 1)
    rate = -float(slope)
    resid = np.log(np.abs(N[use, I122])) - (slope * t[use] + icpt)
    r2 = 1.0 - float(np.var(resid) / np.var(np.log(np.abs(N[use, I122]))))
    rel = abs(rate - design) / design
    numbers |= {
        "measured_rate_per_s": rate,
        "relative_error": rel,
        "fit_r2": r2,
        "fit_from_s": float(t[use[0]]),
        "fit_to_s": float(t[use[-1]]),
    }
    ok = rel <= DECAY_RATE_RTOL
    fit = {
        "fit_t": t[use],
        "fit_N122": np.sign(N[use[0], I122]) * np.exp(slope * t[use] + icpt),
        "design_N122": N[use[0], I122] * np.exp(-design * (t[use] - t[use[0]])),
    }
    detail = (
        "At the target position N122 = tan φ2 and law (9) gives φ2' = -λ_ω tan φ2 "
        "(theory §4), so T122 decays at λ_ω."
    )
    return Verdict("ib.orientation_decay", title, bool(ok), crit, numbers, detail), fit
