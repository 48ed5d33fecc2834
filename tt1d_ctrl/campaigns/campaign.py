"""Monte Carlo robustness campaigns: many closed loops over starts and disturbances.

A campaign draws ``runs`` variations of a scenario from its ``[sweep]`` table:

.. code-block:: toml

    [sweep]
    mode = "random"              # "random": uniform draws; "grid": full factorial
    x_m = [-0.8, 0.8]            # start x range (m)
    y_m = [-2.0, -1.0]           # start y range (m)
    phi_deg = [-30.0, 30.0]      # start heading range (deg)
    noise_deg = [0.0, 0.5]       # bearing noise std range (deg)
    outlier_fraction = [0.0, 0.2]
    ell_error_m = [-0.02, 0.02]  # error of the camera offset the controller assumes (m)
    center_error_u_px = [-3.0, 3.0]  # error of the known projection centre (px)
    center_error_v_px = [-3.0, 3.0]
    fy_over_fx = [0.9, 1.1]      # asymmetry of the true camera: fy = ratio * fx
    camera = ["ideal", "rendered"]   # with and without rendering (a choice per run)
    bearings = ["centre", "calibrated"]  # camera.bearings (a choice per run)
    grid_points = 3              # values per swept quantity in "grid" mode

A quantity left out keeps the scenario's value. Ranges are drawn uniformly (grid:
``grid_points`` values each); ``camera`` lists modes and ``bearings`` methods
(``camera.bearings``) to choose from (grid: each). ``fy_over_fx`` sets the focal
lengths of the camera's true model to ``(fx, ratio * fx)`` (``fx`` from
``camera.focal_px`` or the model's default); the robot knows that model, and its
bearings use all of it or only the centre as ``camera.bearings`` says. It needs
rendered images: the ideal sensor does not image the landmarks through the model.
Run ``i`` gets seed ``seed + i``, so any run (a failure, say) can be rerun alone with
``tt1d simulate`` and the printed arguments (``--set`` for the calibration errors).
Runs execute in a process pool, each worker on one BLAS/OpenCV thread.
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.conventions import degrees_exact
from tt1d_ctrl.params import number
from tt1d_ctrl.sim.metrics import judged
from tt1d_ctrl.sim.result import SimulationResult
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.vision.camera_params import focal_lengths

__all__ = [
    "SweepSpec",
    "grid_size",
    "load_sweep",
    "plan_runs",
    "run_campaign",
]

_RANGES = (
    "x_m",
    "y_m",
    "phi_deg",
    "noise_deg",
    "outlier_fraction",
    "ell_error_m",
    "center_error_u_px",
    "center_error_v_px",
    "fy_over_fx",
)
_CHOICES = {"camera": ("ideal", "rendered"), "bearings": ("centre", "calibrated")}
#: Figures of a rendered run kept in its result: how far its tracked bearings were
#: from the truth (deg), what a calibration error (``fy_over_fx``) acts on first.
_TRACKING = ("tracking_bearing_error_median_deg", "tracking_bearing_error_p90_deg")

#: The campaign engines (:func:`run_campaign`).
ENGINES = ("batched", "single")
#: The most runs a worker steps in lockstep at once.
BATCH = 64
#: Swept quantities set through ``tt1d simulate --set`` in a rerun command.
_SETTINGS = {
    "outlier_fraction": "sensor.outlier_fraction",
    "ell_error_m": "robot.ell_error_m",
}


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """What a campaign varies.

    ``ranges``: name -> (low, high), in the key's unit; ``choices``: name -> the
    options to choose from (``camera``: modes).
    """

    mode: str
    ranges: dict[str, tuple[float, float]]
    grid_points: int = 3
    choices: dict[str, tuple[str, ...]] = field(default_factory=dict)


def load_sweep(
    path: str | Path, settings: dict[str, Any] | None = None
) -> tuple[Scenario, SweepSpec]:
    """The scenario and its ``[sweep]`` table; ``ValueError`` names a bad key.

    Parameters
    ----------
    path : str or pathlib.Path
        A scenario TOML file with a ``[sweep]`` table (format in the module
        docstring).
    settings : dict, optional
        Scenario keys set as the file would (``{"ib.law": "sliding_mode"}``), as
        ``tt1d sweep --set`` gives them; ``sweep.*`` keys set the ``[sweep]``
        table's (``{"sweep.x_m": [-1.0, 1.0]}``).

    Returns
    -------
    scenario : Scenario
        The scenario, as :func:`~tt1d_ctrl.sim.scenario.load_scenario` reads it.
    spec : SweepSpec
        The mode, the swept ranges (low, high) in each key's unit (m, deg or a
        fraction) and the number of grid points.

    Raises
    ------
    ValueError
        If the table is missing, or a key, range, mode or ``grid_points`` is invalid.
    """
    settings = dict(settings or {})
    swept = {k[6:]: settings.pop(k) for k in list(settings) if k.startswith("sweep.")}
    sc = load_scenario(path, settings)
    if not judged(sc.steps * sc.period, sc.tolerances.window):
        raise ValueError(
            f"duration_s = {sc.duration:g} s is shorter than tolerances.window_s = "
            f"{sc.tolerances.window:g} s: no run of the campaign could be judged"
        )
    table = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("sweep")
    if table is None and swept:  # the table made of --set sweep.KEY=... alone
        table = {}
    if not isinstance(table, dict):
        raise ValueError(
            f"{path}: no [sweep] table (see 'tt1d sweep --help'; or give its keys "
            "with --set sweep.KEY=VALUE)"
        )
    table |= swept
    mode = table.get("mode", "random")
    if mode not in ("random", "grid"):
        raise ValueError(f"sweep.mode = {mode!r}: expected 'random' or 'grid'")
    ranges: dict[str, tuple[float, float]] = {}
    choices: dict[str, tuple[str, ...]] = {}
    for key, value in table.items():
        if key in ("mode", "grid_points"):
            continue
        if key in _CHOICES:
            options = _CHOICES[key]
            ok = isinstance(value, list) and value and set(value) <= set(options)
            if not ok or len(set(value)) != len(value):
                raise ValueError(
                    f"sweep.{key} = {value!r}: expected a list of distinct values "
                    f"among {', '.join(repr(o) for o in options)}"
                )
            choices[key] = tuple(value)
            continue
        if key not in _RANGES:
            expected = ", ".join(("mode", "grid_points", *_RANGES, *_CHOICES))
            raise ValueError(f"unknown key 'sweep.{key}'; expected one of {expected}")
        if not isinstance(value, list) or len(value) != 2:
            raise ValueError(f"sweep.{key} = {value!r}: expected [low, high]")
        lo, hi = (number(v, f"sweep.{key}", {}) for v in value)
        if lo > hi:
            raise ValueError(f"sweep.{key} = {value}: low must not exceed high")
        ranges[key] = (lo, hi)
    points = table.get("grid_points", 3)
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ValueError(f"sweep.grid_points = {points!r}: expected an integer >= 1")
    if "fy_over_fx" in ranges:
        _check_asymmetry(sc, ranges["fy_over_fx"], choices)
    for key, bounds in ranges.items():  # each end makes a run, before any starts
        for end in bounds:
            try:
                _scenario_for(sc, {"seed": sc.seed, key: end})
            except ValueError as exc:
                raise ValueError(f"sweep.{key} = {list(bounds)}: {exc}") from None
    return sc, SweepSpec(mode, ranges, points, choices)


def _check_asymmetry(
    sc: Scenario, bounds: tuple[float, float], choices: dict[str, tuple[str, ...]]
) -> None:
    """``sweep.fy_over_fx`` is positive, on rendered runs, without a calibration."""
    if bounds[0] <= 0:
        raise ValueError(f"sweep.fy_over_fx = {list(bounds)}: ratios must be > 0")
    if "ideal" in choices.get("camera", (sc.camera.mode,)):
        raise ValueError(
            "sweep.fy_over_fx needs rendered images (camera.mode = 'rendered', "
            "sweep.camera = ['rendered']): the ideal sensor does not image the "
            "landmarks through the camera model"
        )
    if sc.camera.calibration:
        raise ValueError(
            "sweep.fy_over_fx sets camera.focal_px, which the camera.calibration "
            f"file {sc.camera.calibration!r} replaces"
        )


def grid_size(spec: SweepSpec) -> int:
    """Number of runs of the full factorial design of a grid-mode sweep.

    Parameters
    ----------
    spec : SweepSpec
        The sweep (its ranges, ``grid_points`` and choices).

    Returns
    -------
    int
        ``grid_points ** len(ranges)`` times the number of each choice's options.
    """
    n = spec.grid_points ** len(spec.ranges)
    for options in spec.choices.values():
        n *= len(options)
    return n


def plan_runs(sc: Scenario, spec: SweepSpec, runs: int, seed: int) -> list[dict]:
    """The override dictionary of each run (values in the sweep's units).

    Grid mode cycles through the full factorial design until ``runs`` runs.

    Parameters
    ----------
    sc : Scenario
        The campaign's scenario.
    spec : SweepSpec
        What to vary, and how (``"random"`` or ``"grid"``).
    runs : int
        Number of runs to plan (at least 1).
    seed : int
        Seed of the random draws; run ``i`` gets the scenario seed ``seed + i``.

    Returns
    -------
    list of dict
        One dict per run: ``seed`` and a value for each swept key (``x_m``, ``y_m``
        in m, ``phi_deg``, ``noise_deg`` in deg, ``outlier_fraction``, ``fy_over_fx``,
        a ``camera`` mode, a ``bearings`` method).

    Raises
    ------
    ValueError
        If ``runs < 1``.
    """
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    rng = np.random.default_rng(seed)
    keys = sorted(spec.ranges)
    picks = sorted(spec.choices)
    if spec.mode == "grid":
        axes: list[list] = [
            [float(v) for v in np.linspace(*spec.ranges[k], spec.grid_points)]
            for k in keys
        ]
        axes += [list(spec.choices[k]) for k in picks]
        design = list(itertools.product(*axes)) or [()]
        rows = [design[i % len(design)] for i in range(runs)]
    else:
        rows = []
        for _ in range(runs):  # draws in a fixed order: ranges, then choices
            row: list[Any] = [float(rng.uniform(*spec.ranges[k])) for k in keys]
            row += [spec.choices[k][rng.integers(len(spec.choices[k]))] for k in picks]
            rows.append(tuple(row))
    return [
        {"seed": seed + i, **dict(zip(keys + picks, row, strict=True))}
        for i, row in enumerate(rows)
    ]


def _start(sc: Scenario, run: dict) -> tuple[tuple[float, float, float], float]:
    """A planned run's start pose (m, m, rad) and bearing noise (rad)."""
    x0 = list(sc.robot.x0)
    for i, key in enumerate(("x_m", "y_m")):
        if key in run:
            x0[i] = run[key]
    if "phi_deg" in run:
        x0[2] = math.radians(run["phi_deg"])
    noise = math.radians(run["noise_deg"]) if "noise_deg" in run else sc.sensor.noise
    return (x0[0], x0[1], x0[2]), noise


def _start_fields(x0: Sequence[float], noise: float) -> dict[str, Any]:
    """A row's start and noise, in the run's very radians once read back.

    In degrees that the rerun command's ``--x0`` and ``--noise-deg`` turn back into
    the radians of the run (:func:`~tt1d_ctrl.conventions.degrees_exact`).
    """
    return {
        "x0_m_m_deg": [x0[0], x0[1], degrees_exact(x0[2])],
        "noise_deg": degrees_exact(noise),
    }


def _scenario_for(sc: Scenario, run: dict) -> Scenario:
    x0, noise = _start(sc, run)
    changes: dict[str, Any] = {"seed": run["seed"], "robot__x0": x0}
    if "noise_deg" in run:
        changes["sensor__noise"] = noise
    if "outlier_fraction" in run:
        changes["sensor__outlier_fraction"] = run["outlier_fraction"]
    if "ell_error_m" in run:
        changes["robot__ell_error"] = run["ell_error_m"]
    if "center_error_u_px" in run or "center_error_v_px" in run:
        du, dv = sc.camera.center_error
        changes["camera__center_error"] = (
            run.get("center_error_u_px", du),
            run.get("center_error_v_px", dv),
        )
    if "fy_over_fx" in run:
        fx = focal_lengths(sc.camera)[0]
        changes["camera__focal"] = (fx, run["fy_over_fx"] * fx)
    if "camera" in run:
        changes["camera__mode"] = run["camera"]
    if "bearings" in run:
        changes["camera__bearings"] = run["bearings"]
    return sc.with_overrides(**changes)


def _one_batch(
    args: tuple[Scenario, list[dict]], engine: str = "batched"
) -> list[dict]:
    """Worker: simulate a batch of runs of one scenario; a run's failure is its row.

    With ``engine = "batched"`` the runs the batched engine takes step in lockstep
    (:func:`~tt1d_ctrl.sim.batch.simulate_batch`, each equal to its single run), the
    others alone; ``"single"`` runs each alone.
    """
    from tt1d_ctrl.sim.batch import simulate_alone, simulate_batch

    sc, runs = args
    rows: list[dict | None] = [None] * len(runs)
    made: list[tuple[int, Scenario]] = []
    for i, run in enumerate(runs):
        try:  # a drawn value that makes no valid run (a start at the target)
            made.append((i, _scenario_for(sc, run)))
        except ValueError as exc:  # its row says where it would have started
            rows[i] = _error_row({**run, **_start_fields(*_start(sc, run))}, exc)
    scenarios = [one for _, one in made]
    results: list[SimulationResult | Exception]
    if engine == "batched":
        results = list(simulate_batch(scenarios))
    else:
        results = [simulate_alone(one) for one in scenarios]
    for (i, one), res in zip(made, results, strict=True):
        rows[i] = _result_row(sc, one, runs[i], res)
    return rows  # type: ignore[return-value]


def _error_row(run: dict, exc: Exception) -> dict:
    """The row of a run whose scenario could not be made."""
    return {**run, "error": f"{type(exc).__name__}: {exc}", "converged": False}


def _result_row(
    sc: Scenario, one: Scenario, run: dict, res: SimulationResult | Exception
) -> dict:
    """The campaign's row of one run: its plan, start and figures, or its error."""
    run = {**run, **_start_fields(one.robot.x0, one.sensor.noise)}
    if any(one.camera.center_error):
        run["center_error"] = list(one.camera.center_error)
    if "fy_over_fx" in run:
        run["focal"] = list(focal_lengths(one.camera))
    if isinstance(res, Exception):
        return _error_row(run, res)
    pos = np.hypot(res.x[:, 0], res.x[:, 1])
    inside = pos <= sc.tolerances.position
    # Convergence time: first instant after which the position stays within tolerance.
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    s = res.summary
    return {
        **run,
        "converged": s["converged"],
        "stopped": s["stopped"],
        "steps": int(res.u.shape[0]),
        "final_pose_m_m_deg": s["final_pose_m_m_deg"],
        "position_error_m": s["position_error_m"],
        "orientation_error_deg": s["orientation_error_deg"],
        "envelope_position_m": s["envelope_position_m"],
        "envelope_orientation_deg": s["envelope_orientation_deg"],
        "convergence_time_s": float(res.t[k]) if k < res.t.shape[0] else None,
        "omega_sign_changes_per_s": s["chattering"]["omega_sign_changes_per_s"],
        "omega_total_variation_radps": s["chattering"]["omega_total_variation_radps"],
        **{k: s[k] for k in _TRACKING if k in s},
    }


def init_worker() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    import cv2

    cv2.setNumThreads(1)


def run_campaign(
    sc: Scenario,
    planned: list[dict],
    *,
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
    scheduler: str | None = None,
    engine: str = "batched",
) -> list[dict]:
    """Simulate every planned run; results in plan order.

    In ``workers`` local processes, or, with ``scheduler`` (an address such as
    ``tcp://10.0.0.5:8786``), on a Dask distributed cluster (the ``[dask]`` extra),
    whose workers receive the scenario once and the runs in batches.

    Parameters
    ----------
    sc : Scenario
        The campaign's scenario, which each run's overrides modify.
    planned : list of dict
        The runs, from :func:`plan_runs`.
    workers : int, optional
        Number of local processes (default 1: in this process).
    progress : callable, optional
        Called with the number of runs finished, as they finish (a batch at a
        time).
    scheduler : str, optional
        Address of a Dask scheduler; when given, ``workers`` is ignored.
    engine : {"batched", "single"}, optional
        ``"batched"`` (default): the runs the batched engine takes
        (:func:`~tt1d_ctrl.sim.batch.batch_reason`) step in lockstep, batches of at
        most :data:`BATCH` runs, each run equal to its single run; the others run
        alone. ``"single"``: every run alone (the same results, slower).

    Returns
    -------
    list of dict
        One result per run, in plan order: the plan's values, the start
        ``x0_m_m_deg``, ``noise_deg`` (and the swept calibration: ``center_error``
        and ``focal`` (px)), ``converged``, ``stopped``, ``steps`` (the control
        steps it ran: fewer than the duration's when it stopped),
        ``final_pose_m_m_deg``, final errors (``position_error_m``,
        ``orientation_error_deg``) and their envelope, ``convergence_time_s``,
        chattering figures and, for rendered runs, the tracked bearings' error
        (``tracking_bearing_error_median_deg``, ``..._p90_deg``); or ``error`` (a
        message) for a run that raised.

    Raises
    ------
    ValueError
        If ``scheduler`` is given and Dask is not installed.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if scheduler is not None:
        return _run_on_dask(sc, planned, scheduler, progress, engine)
    # batches: big enough to batch well, several per worker to share the load
    batches = _batches(planned, 4 * max(1, workers))
    out: list[dict] = []
    if workers <= 1:
        for batch in batches:
            out.extend(_one_batch((sc, batch), engine))
            if progress is not None:
                progress(len(batch))
        return out
    with ProcessPoolExecutor(max_workers=workers, initializer=init_worker) as pool:
        jobs = [(sc, batch) for batch in batches]
        for rows in pool.map(_one_batch, jobs, [engine] * len(jobs)):
            out.extend(rows)
            if progress is not None:
                progress(len(rows))
        return out


def require_dask() -> None:
    """Raise a one-line ``ValueError`` unless ``dask.distributed`` can be imported."""
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise ValueError(
            "--scheduler needs Dask: pip install 'tt1d-ctrl[dask]' (on the "
            "workers too), or use --workers for local processes"
        ) from None


def _batches(planned: list[dict], parts: int) -> list[list[dict]]:
    """Consecutive batches of the plan: about ``parts``, of at most :data:`BATCH`."""
    size = max(1, min(BATCH, math.ceil(len(planned) / max(1, parts))))
    return [planned[i : i + size] for i in range(0, len(planned), size)]


def _run_on_dask(
    sc: Scenario,
    planned: list[dict],
    scheduler: str,
    progress: Callable[[int], None] | None,
    engine: str,
) -> list[dict]:
    """The runs on a Dask cluster: the scenario sent once, runs in batches.

    Each worker receives batches of consecutive runs (about four per worker, so that
    a slow batch does not hold the others up), not single runs; results come back in
    plan order.
    """
    require_dask()
    from dask.distributed import Client, as_completed

    with Client(scheduler) as client:
        client.run(init_worker)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        batches = _batches(planned, 4 * workers)
        shared = client.scatter(sc, broadcast=True)
        futures = [
            client.submit(_one_batch, (shared, b), engine, pure=False) for b in batches
        ]
        sizes = {f.key: len(b) for f, b in zip(futures, batches, strict=True)}
        for done in as_completed(futures):
            if progress is not None:
                progress(sizes[done.key])
        return [r for batch in client.gather(futures) for r in batch]
