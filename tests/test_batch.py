"""The batched engine: each run equals its single run; campaigns use it.

The equality is the engine's whole promise (module :mod:`tt1d_ctrl.sim.batch`): the
issue asks for poses within 1e-12 m and the same stops and messages. Measured on
this machine the runs are bit-identical (the mapped functions are the single run's
functions evaluated column by column); 1e-12 m leaves room for another machine's
libm or BLAS ordering the same operations differently.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.campaigns.campaign import (
    _scenario_for,
    load_sweep,
    plan_runs,
    run_campaign,
)
from tt1d_ctrl.sim.batch import batch_reason, simulate_batch
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import SimulationResult, simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"
TOL_M = 1e-12  # the bound on poses (m); commands likewise (m/s, rad/s)


def _planned(name: str, runs: int, seed: int, **changes):
    sc, spec = load_sweep(SIMS / name)
    sc = sc.with_overrides(**changes) if changes else sc
    return [_scenario_for(sc, r) for r in plan_runs(sc, spec, runs, seed)]


def _mixed() -> list:
    """Both schemes and laws, stops, actuator noise, a fallback, a run that fails."""
    pb = load_scenario(SIMS / "paper_pb.toml").with_overrides(duration=8.0)
    return [
        # sliding mode from random starts: runs 31 and 36 of this plan stop (T121)
        *_planned("sweep_ib.toml", 40, 0)[28:38],
        *_planned("sweep_ib.toml", 3, 50, ib__law="polar", duration=8.0),
        *_planned("sweep_ib.toml", 2, 70, robot__noise_v=0.01, robot__noise_omega=0.02),
        pb,  # the augmented EKF (camera 1 estimated)
        pb.with_overrides(
            seed=4, pb__filter="ekf_fused", pb__camera1_state="known", pb__Ts=0.1
        ),
        pb.with_overrides(seed=5, pb__filter="ukf", pb__camera1_state="known"),
        pb.with_overrides(sensor__outlier_fraction=0.2),  # alone: not batched
        _landmark_on_camera(pb),  # fails at setup
    ]


def _landmark_on_camera(sc):
    """A scene with a landmark at the start view's centre: no bearing (ValueError)."""
    x, y, _ = sc.robot.x0
    far = ((1.0, 2.0, 0.0), (-2.0, 1.0, 0.0), (2.0, -1.0, 0.0), (-1.5, -2.5, 0.0))
    return sc.with_overrides(scene__points=((x, y, 0.0), *far, (3.0, 1.0, 0.0)))


@pytest.fixture(scope="module")
def both():
    scenarios = _mixed()
    alone: list = []
    for sc in scenarios:
        try:
            alone.append(simulate(sc))
        except ValueError as exc:
            alone.append(exc)
    return scenarios, alone, simulate_batch(scenarios)


def test_each_run_equals_its_single_run(both):
    scenarios, alone, batched = both
    stops = 0
    for sc, a, b in zip(scenarios, alone, batched, strict=True):
        if isinstance(a, Exception):
            assert type(b) is type(a) and str(b) == str(a)
            continue
        assert isinstance(b, SimulationResult)
        assert b.stopped == a.stopped  # the same stop, the same message
        stops += a.stopped is not None
        assert b.x.shape == a.x.shape
        assert np.abs(b.x - a.x).max() <= TOL_M
        assert np.abs(b.u - a.u).max() <= TOL_M
        assert b.summary["converged"] == a.summary["converged"]
        assert b.summary["position_error_m"] == pytest.approx(
            a.summary["position_error_m"], abs=TOL_M
        )
        if sc.scheme == "pb":
            assert np.abs(b.x_hat - a.x_hat).max() <= TOL_M
    assert stops >= 2, "the mix must exercise stops (the sliding-mode T121 stops)"


def test_which_runs_are_batched():
    pb = load_scenario(SIMS / "paper_pb.toml")
    assert batch_reason(pb) is None
    assert batch_reason(load_scenario(SIMS / "ib_polar.toml")) is None
    assert "rendered" in batch_reason(load_scenario(SIMS / "paper_ib_rendered.toml"))
    assert "outliers" in batch_reason(pb.with_overrides(sensor__outlier_fraction=0.1))
    assert "analytic" in batch_reason(pb.with_overrides(sensor__mode="analytic"))


def test_failures_stay_with_their_run():
    pb = load_scenario(SIMS / "paper_pb.toml").with_overrides(duration=1.0)
    ticks: list[int] = []
    out = simulate_batch([_landmark_on_camera(pb), pb], progress=ticks.append)
    assert isinstance(out[0], ValueError) and "coincide" in str(out[0])
    assert sum(ticks) == 2  # every run counted, failed or not
    assert isinstance(out[1], SimulationResult) and out[1].stopped is None


def test_one_run_batch_and_progress():
    sc = _planned("sweep_ib.toml", 1, 9)[0]
    ticks: list[int] = []
    (b,) = simulate_batch([sc], progress=ticks.append)
    a = simulate(sc)
    assert ticks == [1]
    assert np.abs(b.x - a.x).max() <= TOL_M


def test_campaign_engines_agree():
    sc, spec = load_sweep(SIMS / "sweep_ib.toml")
    planned = plan_runs(sc, spec, 8, seed=20)
    batched = run_campaign(sc, planned, engine="batched")
    single = run_campaign(sc, planned, engine="single")
    assert len(batched) == len(single) == 8
    for a, b in zip(single, batched, strict=True):
        assert a.keys() == b.keys()
        for key, value in a.items():
            if isinstance(value, float):
                assert b[key] == pytest.approx(value, abs=TOL_M), key
            else:
                assert b[key] == value, key


def test_unknown_engine_is_refused():
    sc, spec = load_sweep(SIMS / "sweep_ib.toml")
    with pytest.raises(ValueError, match="engine must be one of batched, single"):
        run_campaign(sc, plan_runs(sc, spec, 1, 0), engine="vector")


def test_batched_runs_do_not_share_random_streams():
    # Same start, different seeds: the bearing noise (and so the path) differs.
    sc = _planned("sweep_ib.toml", 1, 3)[0]
    a, b = simulate_batch([sc, sc.with_overrides(seed=sc.seed + 1)])
    assert np.abs(a.x[1:] - b.x[1:]).max() > 1e-6
    assert math.isfinite(a.summary["position_error_m"])


def test_numpy_reference_loop_does_the_same_work():
    # The benchmark's yardstick (pb_loop_speedup) must follow the package's PB loop,
    # or the ratio would compare different work. Measured: 6.2e-15 m over 400 steps
    # (the same operations in another order); 1e-9 m allows another BLAS.
    from tt1d_ctrl.campaigns.bench import _scenario
    from tt1d_ctrl.campaigns.numpy_reference import numpy_pb_loop

    sc = _scenario("pb", 400)
    own = simulate(sc).x
    plain = numpy_pb_loop(sc)
    assert plain.shape == own.shape == (401, 3)
    assert np.abs(plain - own).max() <= 1e-9
    # and a different scenario is not followed (the check can fail)
    other = numpy_pb_loop(sc.with_overrides(seed=sc.seed + 1))
    assert np.abs(other - own).max() > 1e-6


def test_sweep_engines_from_the_command_line(tmp_path):
    import json

    from tt1d_ctrl.cli.main import main

    outs = {}
    for engine in ("batched", "single"):
        out = tmp_path / engine
        args = ["sweep", str(SIMS / "sweep_ib.toml"), "--runs", "3", "--workers", "1"]
        assert main([*args, "--engine", engine, "--out", str(out), "--quiet"]) == 0
        outs[engine] = json.loads((out / "campaign.json").read_text())
    meta = {engine: outs[engine].pop("meta") for engine in outs}
    assert outs["batched"] == outs["single"]  # every figure of every run
    for engine, m in meta.items():  # how each ran is recorded
        assert m["engine"] == engine and m["workers"] == 1 and m["seed"] == 0
        assert m["wall_s"] > 0 and m["runs_per_s"] > 0
        assert m["command"].startswith("tt1d sweep")


def test_a_prepared_fit_is_refused_where_the_covariance_is_needed():
    from tt1d_ctrl.runtime.meter import CurrentFit, TensorMeter
    from tt1d_ctrl.runtime.sensor_params import SensorParams

    meter = TensorMeter(SensorParams(), covariance=True)
    rng = np.random.default_rng(0)
    meter.fix_views(rng.uniform(-3, 3, 8), rng.uniform(-3, 3, 8))
    fit = CurrentFit(np.ones(8) / math.sqrt(8), np.ones(8), 100.0, True, False)
    with pytest.raises(ValueError, match="no covariance"):
        meter.estimate_current(rng.uniform(-3, 3, 8), fit=fit)


def test_batched_heading_votes_equal_one_tensor_at_a_time():
    # The batched simulator preloads camera 1's heading votes computed for all its
    # runs at once; each row must be the single tensor's, bit for bit, degenerate
    # tensors (camera 2 at camera 1: no poses) included.
    from tt1d_ctrl.control.camera1_heading import Camera1Heading, votes_batch
    from tt1d_ctrl.errors import DegenerateGeometryError
    from tt1d_ctrl.geometry.recovery import (
        heading1_candidates,
        heading1_candidates_batch,
    )
    from tt1d_ctrl.geometry.tensor import tensor_from_poses

    rng = np.random.default_rng(7)
    tensors = []
    for i in range(200):
        c1, c2 = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        T = tensor_from_poses(c1, c1 if i % 25 == 0 else c2) * rng.uniform(-3, 3)
        tensors.append(T + (i % 2) * rng.normal(0, 1e-3, 8))
    batch = np.array(tensors)
    phi, count, why = heading1_candidates_batch(batch)
    votes = votes_batch(batch)
    degenerate = 0
    for T, p, c, w, v in zip(tensors, phi, count, why, votes, strict=True):
        try:
            alone = heading1_candidates(T)
        except DegenerateGeometryError:
            degenerate += 1
            assert w >= 0 and v is None
            continue
        assert np.array_equal(p[:c], alone)
        one = Camera1Heading(samples=1, minimum=1)
        one.add(T)
        assert np.array_equal(one._score, v)  # what add() computes itself
    assert degenerate == 4  # i = 0, 50, 100, 150: camera 2 at camera 1, no noise
    # a row that is not finite is reported, not turned into NaN votes
    broken = batch[1:4].copy()
    broken[1, 2] = np.nan
    assert votes_batch(broken)[1] is None and votes_batch(broken)[0] is not None


def test_the_votes_half_turn_without_fmod_is_numpys_bit_for_bit():
    # votes_batch wraps grid - candidate differences, all in (-pi, pi), by one
    # exact subtraction or one addition instead of NumPy's %: the same numbers,
    # the edges (zeros of either sign, the half turns, near -pi and pi) included.
    from tt1d_ctrl.control.camera1_heading import _half_turn, _half_turn_near

    rng = np.random.default_rng(3)
    edges = [0.0, -0.0, math.pi / 2, -math.pi / 2, np.nextafter(math.pi / 2, 0)]
    edges += [np.nextafter(-math.pi, 0), np.nextafter(math.pi, 0), 1e-300, -1e-300]
    a = np.concatenate((rng.uniform(-math.pi, math.pi, 10**6), edges))
    a = a[np.abs(a) < math.pi]
    assert np.array_equal(_half_turn_near(a), _half_turn(a))
    assert np.array_equal(np.signbit(_half_turn_near(a)), np.signbit(_half_turn(a)))


def test_a_preloaded_heading_vote_is_used_only_for_its_tensor():
    from tt1d_ctrl.control.camera1_heading import GRID_POINTS, Camera1Heading
    from tt1d_ctrl.geometry.tensor import tensor_from_poses

    T = tensor_from_poses([-0.55, -1.35, -0.61], [-0.3, -0.9, -0.35])
    fake = np.zeros(GRID_POINTS)
    fake[0] = 1.0  # a vote for the grid's first point, -90 deg
    h = Camera1Heading(minimum=1)
    h.preload(T, fake)
    assert h.add(T) == pytest.approx(-math.pi / 2)  # the preloaded vote was used
    other = Camera1Heading(minimum=1)
    other.preload(T, fake)
    assert other.add(2.0 * T) == pytest.approx(-0.61, abs=0.01)  # not: computed


def test_a_run_failing_as_it_closes_stays_with_its_run(monkeypatch):
    # The review's case: a run whose record could not be closed took the whole batch
    # (and its campaign) down; alone it is one error row.
    from tt1d_ctrl.sim import simulation

    pb = load_scenario(SIMS / "paper_pb.toml").with_overrides(duration=1.0)
    bad = pb.with_overrides(seed=99)
    finish = simulation.Run.finish

    def failing(self):
        if self.res.scenario.seed == 99:
            raise ArithmeticError("closing failed")
        return finish(self)

    monkeypatch.setattr(simulation.Run, "finish", failing)
    out = simulate_batch([pb, bad, pb.with_overrides(seed=3)])
    assert isinstance(out[1], ArithmeticError)
    assert all(isinstance(r, SimulationResult) for r in (out[0], out[2]))


def test_a_stop_at_the_first_step_says_why():
    from tt1d_ctrl.runtime.controller import Command
    from tt1d_ctrl.sim.simulation import Run

    run = Run(load_scenario(SIMS / "paper_pb.toml").with_overrides(duration=1.0))
    stop = Command(0.0, 0.0, 0.0, "stopped: the law gave a non-finite command", True)
    with pytest.raises(RuntimeError, match="first step: stopped: the law gave"):
        run.act(0, 0.0, stop)


def test_estimated_measurement_noise_needs_six_landmarks():
    pb = load_scenario(SIMS / "paper_pb.toml")
    with pytest.raises(ValueError, match="at least 6 landmarks, got 5"):
        pb.with_overrides(scene__count=5)
    assert pb.with_overrides(scene__count=5, pb__measurement_noise="fixed")
