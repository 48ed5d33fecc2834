"""The benchmark: medians of repeated timings of the per-step and whole-loop paths.

Each figure is the median over ``repeats`` timings of a batch of calls (so timer
resolution does not matter), on one thread. Figures (keys of :func:`run_benchmark`):

* ``tensor_estimate_us``: calibrated 5-point estimate from 20 bearing triplets;
* ``ransac_estimate_us``: RANSAC estimate from 20 triplets, 30 % of them outliers;
* ``ib_step_us``: one image-based control step (sliding-mode law on a tensor);
  ``ib_polar_step_us`` one step of the polar law (the default, theory §13);
* ``pb_step_us``: one position-based step (EKF predict + update and law (13)), with
  the fused EKF (:mod:`tt1d_ctrl.filters.fused_ekf`); ``pb_step_filterpy_us`` the same
  with the filterpy EKF it is tested against;
* ``ib_loop_400_ms``, ``ib_polar_loop_400_ms``, ``pb_loop_400_ms``: 400-step
  ideal-sensor closed loops (IB: sliding mode, polar), 20
  landmarks, bearing noise, tensor (and for PB its covariance) estimated every step,
  the PB loop with the fused EKF, i.e. the fused step of
  :mod:`tt1d_ctrl.runtime.pb_step`;
* ``pb_numpy_loop_400_ms``: the same PB loop written in plain NumPy
  (:mod:`tt1d_ctrl.campaigns.numpy_reference`), timed beside it;
  ``pb_loop_speedup`` the ratio of the two (the target: at least 4) and
  ``pb_loop_speedup_bound`` the most it can be while each step makes its SVD and
  the fused step: the NumPy loop's time over 400 of those two, timed alone;
* ``campaign_1000_s``, ``runs_per_s``: 1000 ideal-sensor IB runs of
  ``sims/sweep_ib.toml`` (random starts and noise) on 2 worker processes with the
  batched engine (quick: 200 runs, and the time of 1000 at that rate);
  ``campaign_single_1000_s`` the same runs one by one and ``campaign_speedup`` the
  ratio (which carries from machine to machine); ``basin_10000_s`` a
  10^4-start basin map of ``sims/basin_ib.toml`` (polar law, 25 s runs) at the rate
  of 500 of its starts (quick: 100); ``campaign_svd_floor_s`` and
  ``basin_svd_floor_s`` the time the SVDs alone of those runs' steps take on 2
  workers (every step's SVD of its ``n`` x 6 system, ``n`` the scene's landmarks,
  timed alone: LAPACK's cost, which no engine whose runs equal their single runs
  avoids): the least either figure can be;
* ``render_frame_ms``, ``track_frame_ms``: one 800x600 rendered omnidirectional
  frame (median), and one tracked frame (LK, verification and re-detection; the
  mean over whole re-detection cycles in steady state, see :func:`_rendering`);
  ``track_frame_median_ms`` a frame without re-detection, ``redetect_frame_ms``
  a frame with one, ``render_track_frame_ms`` a rendered and tracked frame (the
  project's target: under 1.5 ms).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from tt1d_ctrl.registry import ROLES

__all__ = ["machine", "run_benchmark"]

_SIMS = Path(__file__).resolve().parents[2] / "sims"


def _median_time(fn: Callable[[], object], number: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time (s) of ``number`` calls of ``fn``."""
    fn()  # warm up (caches, first CasADi calls)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def _triplets(rng: np.random.Generator, n: int, outliers: float = 0.0):
    from tt1d_ctrl.conventions import bearings

    pts = rng.uniform(-4.0, 4.0, (n, 2))
    c1, c2 = np.array([-0.55, -1.35, -0.61]), np.array([-0.3, -0.9, -0.35])
    th = [
        bearings(c, pts) + 0.003 * rng.standard_normal(n) for c in (c1, c2, np.zeros(3))
    ]
    k = round(outliers * n)
    th[1][:k] = rng.uniform(-math.pi, math.pi, k)
    return th


def _scenario(scheme: str, steps: int):
    from tt1d_ctrl.sim.scenario_io import load_scenario

    name = "paper_ib.toml" if scheme == "ib" else "paper_pb.toml"
    path = _SIMS / name
    if not path.is_file():
        raise ValueError(f"benchmark scenario {path} not found (run from a checkout)")
    sc = load_scenario(path).with_overrides(scene__count=20)
    # 400 steps of motion, not of waiting at the target: IB at its 10 Hz with the
    # first step over 3/4 of the run; PB at Ts = 0.1 s over its 40 s task.
    if scheme == "ib":
        duration = steps / sc.ib.rate
        return sc.with_overrides(duration=duration, ib__tau=0.75 * duration)
    return sc.with_overrides(
        duration=steps * 0.1,
        pb__Ts=0.1,
        pb__tau=steps * 0.1,
        pb__filter=ROLES["fused_filter"],
        pb__camera1_state="known",  # the fused step is the 3-state EKF
        pb__orientation_gain=0.0,  # and law (13) alone
    )


def machine() -> dict[str, str | int]:
    """What the benchmark ran on: CPU model, cores, Python, NumPy and its BLAS.

    Returns
    -------
    dict
        ``cpu``, ``cores``, ``python``, ``numpy``, ``blas`` (name and version).
    """
    import os
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    blas = "unknown"
    try:
        config = np.show_config(mode="dicts")
        info = config["Build Dependencies"]["blas"]
        blas = f"{info.get('name', '?')} {info.get('version', '')}".strip()
    except Exception:  # older NumPy: no dict mode
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count() or 1,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "blas": blas,
    }


def _campaign(quick: bool) -> dict[str, float]:
    """The campaign figures: sweep_ib runs and a basin map's, on 2 workers.

    ``campaign_1000_s`` and ``runs_per_s``: 1000 runs of ``sims/sweep_ib.toml`` with
    the batched engine (quick: 200, and the time of 1000 at their rate);
    ``campaign_single_1000_s`` the same runs one by one (the per-run engine) and
    ``campaign_speedup`` the ratio;
    ``basin_10000_s``: a 10^4-start basin map of ``sims/basin_ib.toml`` (the polar
    law, 25 s runs), timed on 500 of its starts (quick: 100) and scaled to 10^4.
    """
    from tt1d_ctrl.campaigns.campaign import (
        grid_size,
        load_sweep,
        plan_runs,
        run_campaign,
    )

    def rate(name: str, runs: int, engine: str = "batched") -> tuple[float, float]:
        """Runs per second, and the SVD time alone of their steps on 2 workers (s)."""
        path = _SIMS / name
        if not path.is_file():
            raise ValueError(f"benchmark scenario {path} not found (need a checkout)")
        sc, spec = load_sweep(path)
        if spec.mode == "grid":  # a finer grid than the file's, cut to `runs` starts
            points = math.ceil(runs ** (1.0 / len(spec.ranges)))
            spec = replace(spec, grid_points=points)
            planned = plan_runs(sc, spec, grid_size(spec), 0)[:runs]
        else:
            planned = plan_runs(sc, spec, runs, 0)
        t0 = time.perf_counter()
        rows = run_campaign(sc, planned, workers=2, engine=engine)
        wall = time.perf_counter() - t0
        steps = sum(r.get("steps", 0) for r in rows)
        svd = _svd_us(sc.scene.count, 200, 5 if quick else 15)
        return runs / wall, 1e-6 * steps * svd / 2

    runs = 200 if quick else 1000
    batched, floor = rate("sweep_ib.toml", runs)
    single, _ = rate("sweep_ib.toml", runs, "single")
    starts = 100 if quick else 500
    basin, basin_floor = rate("basin_ib.toml", starts)
    return {
        "campaign_1000_s": 1000.0 / batched,
        "runs_per_s": batched,
        "campaign_svd_floor_s": floor * 1000.0 / runs,
        "campaign_single_1000_s": 1000.0 / single,
        "campaign_speedup": batched / single,
        "basin_10000_s": 1e4 / basin,
        "basin_svd_floor_s": basin_floor * 1e4 / starts,
    }


def _svd_us(n: int, number: int, repeats: int) -> float:
    """One SVD of a current view's ``n`` x 6 system against fixed views (us).

    The LAPACK call every IB and PB step makes (its single run's, so the batched
    engine's too: each run equals its single run bit for bit), on the rows of
    ``n`` noisy bearings.
    """
    from tt1d_ctrl.geometry.kernels import null_vectors

    rows = _rows(n)
    return 1e6 * _median_time(lambda: null_vectors(rows), number, repeats)


def _rows(n: int) -> np.ndarray:
    """The n x 6 system of ``n`` noisy bearings of the current view (seeded by n)."""
    from tt1d_ctrl.geometry.fixed_views import FixedViewsEstimator

    th = _triplets(np.random.default_rng(n), n)
    return FixedViewsEstimator(th[0], th[2]).rows(th[1])


def _fused_step_us(number: int, repeats: int) -> float:
    """One evaluation of the fused PB step (:mod:`tt1d_ctrl.runtime.pb_step`) (us).

    Timed alone on the SVD of 20 noisy bearings' system and a plausible belief
    (the CasADi virtual machine's time does not depend on the values).
    """
    from tt1d_ctrl.functions import Evaluator
    from tt1d_ctrl.geometry.kernels import null_vectors
    from tt1d_ctrl.runtime.pb_step import INPUTS, pb_step_function

    s, vt = null_vectors(_rows(20))
    ev = Evaluator(pb_step_function())
    values = {
        "vt": vt, "s": s, "n": 20, "x": [-0.6, -1.8, 0.0], "P": 1e-2 * np.eye(3),
        "u": [0.05, 0.01], "predict": 1, "Q": 1e-6 * np.eye(3), "Ts": 0.1,
        "ell": 0.1, "use_cov": 1, "R": 1e-4 * np.eye(3), "floor": 1e-8 * np.eye(3),
        "min_gap": 2.5, "gate": math.inf, "c1": [-0.6, -1.8, 0.0], "ref": [0.0, 0.0],
        "rate": [0.0, 0.0], "k": [1.0, 1.0],
    }  # fmt: skip
    for i, name in enumerate(INPUTS):
        value = np.asarray(values[name], dtype=float)
        ev.inputs[i][...] = value.reshape(ev.inputs[i].shape, order="F")
    return 1e6 * _median_time(ev.run, number, repeats)


def _pb_loops(reps: int) -> dict[str, float]:
    """The PB 400-step loop, and the plain NumPy loop doing the same work beside it.

    Timed alternately in the same sitting (after one warm-up run each), medians of
    ``reps`` runs, so that the ratio ``pb_loop_speedup`` (NumPy time over the
    package's) holds from one machine to another.
    """
    from tt1d_ctrl.campaigns.numpy_reference import numpy_pb_loop
    from tt1d_ctrl.sim.simulation import simulate

    sc = _scenario("pb", 400)
    loops: tuple[Callable[[], object], ...] = (
        lambda: simulate(sc, warn=False),
        lambda: numpy_pb_loop(sc),
    )
    times: tuple[list[float], list[float]] = ([], [])
    for loop in loops:
        loop()
    for _ in range(reps):
        for loop, kept in zip(loops, times, strict=True):
            t0 = time.perf_counter()
            loop()
            kept.append(time.perf_counter() - t0)
    own_ms, plain_ms = (1e3 * statistics.median(kept) for kept in times)
    number = 200 if reps > 3 else 50
    least_ms = 0.4 * (_svd_us(20, number, reps) + _fused_step_us(number, reps))
    return {
        "pb_loop_400_ms": own_ms,
        "pb_numpy_loop_400_ms": plain_ms,
        "pb_loop_speedup": plain_ms / own_ms,
        "pb_loop_speedup_bound": plain_ms / least_ms,
    }


def run_benchmark(*, quick: bool = False, seed: int = 0) -> dict[str, float | None]:
    """Measure every figure; ``quick`` uses few repetitions (for tests and CI).

    Parameters
    ----------
    quick : bool, optional
        Few repetitions (3 repeats of 20 calls instead of 15 of 200), default False.
    seed : int, optional
        Seed of the random test data (default 0).

    Returns
    -------
    dict
        Figure name -> value (units in the name: ``_us`` microseconds, ``_ms``
        milliseconds); medians over the repeats, except the means over
        re-detection cycles ``track_frame_ms`` and ``render_track_frame_ms``.
    """
    from tt1d_ctrl.control.io_linearizing import IOLinearizingController
    from tt1d_ctrl.control.polar import PolarController
    from tt1d_ctrl.control.sliding_mode import SlidingModeController
    from tt1d_ctrl.geometry.estimation import estimate_tensor
    from tt1d_ctrl.geometry.tensor import tensor_from_poses
    from tt1d_ctrl.sim.simulation import make_filter, simulate

    rng = np.random.default_rng(seed)
    reps, number = (3, 20) if quick else (15, 200)
    out: dict[str, float | None] = {}
    th = _triplets(rng, 20)
    out["tensor_estimate_us"] = 1e6 * _median_time(
        lambda: estimate_tensor(*th), number, reps
    )
    tho = _triplets(rng, 20, outliers=0.3)
    out["ransac_estimate_us"] = 1e6 * _median_time(
        lambda: estimate_tensor(*tho, ransac=True, rng=seed), max(1, number // 10), reps
    )
    sc_ib = _scenario("ib", 400)
    c1 = np.array(sc_ib.robot.x0)
    T = tensor_from_poses(c1, [-0.3, -0.9, -0.35])
    N = T / T[2]
    ctrl = SlidingModeController(sc_ib.ib, 0.0)
    ctrl.start(0.0, N)
    out["ib_step_us"] = 1e6 * _median_time(lambda: ctrl(1.0, N), number, reps)
    polar = PolarController(sc_ib.ib, 0.1)
    polar.track(N, True)
    polar.start(c1[2])
    out["ib_polar_step_us"] = 1e6 * _median_time(
        lambda: polar(1.0, c1[2], True), number, reps
    )
    sc_pb = _scenario("pb", 400)
    p = sc_pb.pb
    x0 = np.array(sc_pb.robot.x0)
    law = IOLinearizingController(p, sc_pb.robot.ell_model)
    law.start(0.0, x0)
    Tp = tensor_from_poses(x0, [-0.5, -1.5, 0.1])
    z = (Tp / Tp[2])[[3, 4, 0]]
    u = np.array([0.05, 0.01])
    for key, role in (
        ("pb_step_us", "fused_filter"),
        ("pb_step_filterpy_us", "reference_filter"),
    ):
        kind = ROLES[role]
        one = sc_pb.with_overrides(pb__filter=kind, pb__camera1_state="known")
        ekf, _ = make_filter(one, x0)

        def pb_step(ekf=ekf) -> None:
            ekf.predict(u)
            b = ekf.update(z)
            law(1.0, b.x)

        out[key] = 1e6 * _median_time(pb_step, number, reps)
    loop_reps = 3 if quick else 7
    sc_polar = sc_ib.with_overrides(ib__law=ROLES["fast_ib_law"])
    for sc in (sc_ib, sc_polar, sc_pb):  # a loop that stops early would time less
        res = simulate(sc, warn=False)
        if res.stopped is not None or res.u.shape[0] != 400:
            raise RuntimeError(
                f"the {sc.scheme} benchmark loop ran {res.u.shape[0]} of 400 steps "
                f"({res.stopped})"
            )
    out["ib_loop_400_ms"] = 1e3 * _median_time(
        lambda: simulate(sc_ib, warn=False), 1, loop_reps
    )
    out["ib_polar_loop_400_ms"] = 1e3 * _median_time(
        lambda: simulate(sc_polar, warn=False), 1, loop_reps
    )
    out.update(_pb_loops(loop_reps))
    out.update(_campaign(quick))
    out.update(_rendering(quick))
    return out


def _rendering(quick: bool) -> dict[str, float | None]:
    """Time rendering and tracking over whole re-detection cycles in steady state.

    The frames follow the paper's IB start moving 1 cm and 0.01 rad per frame, the
    scene of ``sims/paper_ib.toml`` and its ``[camera]`` table. Tracking includes the
    per-frame 1D-TT RANSAC verification and, every ``redetect_every`` frames, the
    re-detection. The frames up to the first re-detection are a warm-up (the first
    re-detection comes only once a track is lost); then ``k`` complete cycles are
    timed, from the frame after one re-detection to the k-th re-detection after it
    (k = 1 quick, 3 otherwise), so that the means weigh re-detection as in steady
    state (1 frame in ``redetect_every``).

    Returns
    -------
    dict
        ``render_frame_ms`` (median), ``track_frame_ms`` (mean over the cycles),
        ``track_frame_median_ms`` (a frame without re-detection),
        ``redetect_frame_ms`` (mean of the re-detection frames, None if none came)
        and ``render_track_frame_ms`` (mean of render + track per frame).
    """
    from tt1d_ctrl.sim.rendered_sensor import RenderedSensor

    sc = _scenario("ib", 10)
    x0 = np.array(sc.robot.x0)
    sensor = RenderedSensor(sc.scene.landmarks(), x0, sc.camera, sc.sensor, seed=0)
    tracker = sensor.tracker
    cycles = 1 if quick else 3
    limit = 4 * tracker.params.redetect_every  # frames a cycle may take at most
    step = 0.01 * np.array([-math.sin(x0[2]), math.cos(x0[2]), 1.0])

    def frame(k: int) -> tuple[float, float, bool]:
        before = tracker.redetections
        t0 = time.perf_counter()
        image = sensor.renderer.render(x0 + (k + 1) * step).image
        t1 = time.perf_counter()
        tracker.step(image)
        t2 = time.perf_counter()
        return t1 - t0, t2 - t1, tracker.redetections > before

    k = 0
    while k < limit and not frame(k)[2]:  # warm-up: up to the first re-detection
        k += 1
    render: list[float] = []
    track: list[float] = []
    redetect: list[float] = []
    for _ in range(cycles):
        for _ in range(limit):
            k += 1
            r, t, again = frame(k)
            render.append(r)
            (redetect if again else track).append(t)
            if again:
                break
    every = track + redetect
    return {
        "render_frame_ms": 1e3 * statistics.median(render),
        "track_frame_ms": 1e3 * statistics.mean(every),
        "track_frame_median_ms": 1e3 * statistics.median(every),
        "redetect_frame_ms": 1e3 * statistics.mean(redetect) if redetect else None,
        "render_track_frame_ms": 1e3
        * (statistics.mean(render) + statistics.mean(every)),
    }
