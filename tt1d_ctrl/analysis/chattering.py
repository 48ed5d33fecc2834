"""Chattering of the image-based law's switching functions, compared.

The IB scenario is run once for each switching function of the sliding-mode laws
(``"sign"``, the paper's; ``"saturation"``, a boundary layer; ``"super_twisting"``),
at the robot's 10 Hz actuation limit and at a finer rate, with the scenario's bearing
noise and without it. For each run, over the closed-loop part (after the bootstrap):

* sign changes per second of ``v`` and ``omega`` and their total variation
  (:func:`tt1d_ctrl.sim.metrics.chattering`);
* the share of command power above ``CUTOFF_HZ``, from a periodogram
  (``scipy.signal.periodogram``) of the command as the wheels receive it: held
  between updates, resampled at ``GRID_HZ``.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from tt1d_ctrl.sim.metrics import chattering
from tt1d_ctrl.sim.run_record import Verdict
from tt1d_ctrl.sim.scenario import Scenario

__all__ = [
    "CUTOFF_HZ",
    "GRID_HZ",
    "RATES_HZ",
    "VARIANTS",
    "command_spectrum",
    "compare_switching",
    "high_frequency_share",
    "ranking_verdict",
    "switching_section",
]

Array = NDArray[np.float64]

VARIANTS = ("sign", "saturation", "super_twisting")
RATES_HZ = (10.0, 50.0)
CUTOFF_HZ = 1.0  #: power above this frequency counts as chattering
GRID_HZ = 100.0  #: resampling rate of the held command


def command_spectrum(
    u: ArrayLike, dt: float, grid: float = GRID_HZ
) -> tuple[Array, Array]:
    """Periodogram of a held command sampled every ``dt`` seconds.

    Parameters
    ----------
    u : array_like, shape (n,)
        Command samples (any unit), each held for ``dt`` s.
    dt : float
        Hold time (s).
    grid : float
        Resampling rate (Hz); rounded so that ``dt`` spans a whole number of samples.

    Returns
    -------
    f : ndarray
        Frequencies (Hz).
    P : ndarray
        Power spectral density (unit² / Hz), mean removed.
    """
    rep = max(1, round(grid * dt))
    held = np.repeat(np.asarray(u, dtype=float), rep)
    f, P = signal.periodogram(held, fs=rep / dt, detrend="constant")
    return f, P


def high_frequency_share(
    u: ArrayLike, dt: float, cutoff: float = CUTOFF_HZ, grid: float = GRID_HZ
) -> float:
    """Share of the (mean-removed) power of a held command above ``cutoff`` Hz.

    0 for a constant command.

    Parameters
    ----------
    u : array_like, shape (n,)
        Command samples (any unit), each held for ``dt`` s.
    dt : float
        Hold time (s).
    cutoff : float, optional
        Frequency above which power counts (Hz); default :data:`CUTOFF_HZ`.
    grid : float, optional
        Resampling rate of :func:`command_spectrum` (Hz); default :data:`GRID_HZ`.

    Returns
    -------
    float
        Fraction of the periodogram's power above ``cutoff``, in [0, 1].
    """
    f, P = command_spectrum(u, dt, grid)
    total = float(P.sum())
    return float(P[f > cutoff].sum() / total) if total > 0 else 0.0


def compare_switching(
    sc: Scenario, rates: tuple[float, ...] = RATES_HZ, noise_free: bool = True
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run the IB scenario for every switching function and rate; measure chattering.

    Parameters
    ----------
    sc : Scenario
        An IB scenario; its control and actuation rates are overridden.
    rates : tuple of float
        Control (= actuation) rates (Hz).
    noise_free : bool
        Also run every variant with noise-free bearings.

    Returns
    -------
    rows : list of dict
        One per run: ``variant``, ``rate_hz``, ``noise_deg``, the chattering figures,
        ``omega_hf_share`` and ``v_hf_share`` (above ``CUTOFF_HZ``),
        ``position_error_cm``, ``orientation_error_deg``, ``converged``.
    traces : dict
        Per variant, at the first rate with the scenario's noise: ``t`` (m,) s,
        ``u`` (m, 2), ``f`` and ``P_omega`` (the periodogram of omega).
    """
    from tt1d_ctrl.sim.simulation import simulate

    if sc.scheme != "ib":
        raise ValueError("the switching comparison needs an image-based scenario")
    noises = [sc.sensor.noise] + ([0.0] if noise_free and sc.sensor.noise > 0 else [])
    plan = [
        (noise, rate, variant)
        for noise in noises
        for rate in rates
        for variant in VARIANTS
    ]
    runs = [
        sc.with_overrides(
            ib__switching=variant,
            ib__rate=rate,
            robot__actuation_rate=rate,
            sensor__noise=noise,
        )
        for noise, rate, variant in plan
    ]
    rows: list[dict[str, Any]] = []
    traces: dict[str, Any] = {}
    if sc.camera.mode == "rendered" and (os.cpu_count() or 1) > 1:
        # Through images each run takes seconds: two worker processes (each on one
        # BLAS/OpenCV thread); the runs are seeded, so the results do not change.
        from tt1d_ctrl.campaigns.campaign import init_worker

        with ProcessPoolExecutor(max_workers=2, initializer=init_worker) as pool:
            results = list(pool.map(simulate, runs))
    else:
        results = [simulate(run, warn=False) for run in runs]
    for (noise, rate, variant), res in zip(plan, results, strict=True):
        dt = 1.0 / rate
        k0 = int(np.argmax(res.phase > 0)) if (res.phase > 0).any() else 0
        u = res.u[k0:]
        dur = u.shape[0] * dt
        row: dict[str, Any] = {
            "variant": variant,
            "rate_hz": rate,
            "noise_deg": math.degrees(noise),
            **chattering(u, dur),
            "omega_hf_share": high_frequency_share(u[:, 1], dt),
            "v_hf_share": high_frequency_share(u[:, 0], dt),
            "position_error_cm": 100 * res.summary["position_error_m"],
            "orientation_error_deg": res.summary["orientation_error_deg"],
            "converged": res.summary["converged"],
        }
        rows.append(row)
        if noise == sc.sensor.noise and rate == rates[0]:
            f, P = command_spectrum(u[:, 1], dt)
            traces[variant] = {
                "t": res.t[k0 : k0 + u.shape[0]],
                "u": u,
                "f": f,
                "P_omega": P,
            }
    return rows, traces


def ranking_verdict(rows: list[dict[str, Any]]) -> Verdict:
    """``chattering.ranking``: the discontinuous ``sign()`` chatters most.

    In every group (rate, noise), ``sign`` must have the largest total variation and
    the largest high-frequency share of ``omega``.

    Parameters
    ----------
    rows : list of dict
        One row per run of the comparison, with ``variant``, ``rate_hz`` (Hz),
        ``noise_deg`` (deg), ``omega_total_variation_radps`` (rad/s) and
        ``omega_hf_share`` (fraction).

    Returns
    -------
    Verdict
        Passed when there is at least one group and ``sign`` leads both rankings in
        every group; numbers give the order by total variation and the failing
        groups.
    """
    groups: dict[tuple[float, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["rate_hz"], r["noise_deg"]), []).append(r)
    order: dict[str, list[str]] = {}
    failing = []
    for (rate, noise), rs in groups.items():
        by_tv = sorted(rs, key=lambda r: -r["omega_total_variation_radps"])
        by_hf = sorted(rs, key=lambda r: -r["omega_hf_share"])
        label = f"{rate:g} Hz, {noise:g} deg"
        order[label] = [r["variant"] for r in by_tv]
        if by_tv[0]["variant"] != "sign" or by_hf[0]["variant"] != "sign":
            failing.append(label)
    return Verdict(
        "chattering.ranking",
        "sign() chatters most; the boundary layer and super-twisting less",
        bool(groups) and not failing,
        "in every (rate, noise) group, the sign() variant has the largest total "
        f"variation of ω and the largest share of ω power above {CUTOFF_HZ:g} Hz",
        {"order_by_omega_total_variation": order, "failing_groups": failing},
        "The sign function switches the full gain at every sample inside the band; "
        "the boundary layer is linear there and super-twisting is continuous.",
    )


def switching_section(
    sc: Any,
) -> tuple[list[Verdict], list[dict[str, Any]], dict[str, Any]]:
    """The sliding-mode law's switching functions compared, as its spec's hook.

    Parameters
    ----------
    sc : Scenario
        The run's scenario.

    Returns
    -------
    verdicts, rows, traces
        ``[chattering.ranking]``, :func:`compare_switching`'s rows and traces.
    """
    rows, traces = compare_switching(sc)
    return [ranking_verdict(rows)], rows, traces
