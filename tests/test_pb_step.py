"""The fused PB step (one CasADi call after the SVD) equals the step-by-step loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.assembly.components import filter_of, law_of
from tt1d_ctrl.campaigns.bench import _scenario
from tt1d_ctrl.contracts import resolve
from tt1d_ctrl.sim.measure import Measure
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"


def _fused_applies(sc, fixed_views: bool) -> bool:
    """The scenario's filter has a fused step and it covers the run."""
    applies = resolve(filter_of(sc).fused)
    return applies is not None and applies(sc.pb, law_of(sc), fixed_views)


# The fused step is law (13) with the 3-state EKF: camera 1 known, no orientation step.
PB = load_scenario(SIMS / "paper_pb.toml").with_overrides(
    pb__filter="ekf_fused", pb__camera1_state="known", pb__orientation_gain=0.0
)

CASES = {
    "paper": PB,
    "Ts 0.1 s, 20 landmarks (the benchmark's)": _scenario("pb", 400),
    "fixed R": PB.with_overrides(
        pb__measurement_noise="fixed", pb__measurement_sigma=0.01
    ),
    "noise-free": PB.with_overrides(sensor__noise=0.0),
    "offset error": PB.with_overrides(robot__ell_error=0.02, seed=3),
    # the sensor's bearings carry the centre's error; the fused step takes them
    "projection-centre error": PB.with_overrides(camera__center_error=(2.0, -1.0)),
}


@pytest.mark.parametrize("name", CASES)
def test_fused_step_equals_the_step_by_step_loop(name):
    sc = CASES[name]
    a, b = simulate(sc, fused=False), simulate(sc)
    # The same functions in one composition: equal to round-off, which the closed
    # loop carries along (measured: poses within 1.5e-13 m over 80-400 steps).
    for field in ("x", "x_hat", "u", "sigma"):
        np.testing.assert_allclose(getattr(b, field), getattr(a, field), atol=1e-9)
    np.testing.assert_array_equal(b.determined, a.determined)
    np.testing.assert_array_equal(b.phase, a.phase)
    det = a.determined
    assert det.sum() > 10
    # N where determined (undetermined N is any vector of a 2-D null space).
    np.testing.assert_allclose(b.N[det], a.N[det], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(b.nis[det], a.nis[det], rtol=1e-6, atol=1e-9)
    assert np.isnan(b.nis[~det]).all() and np.isnan(a.nis[~det]).all()
    for key in ("position_error_m", "orientation_error_deg", "estimation_error_m"):
        assert b.summary[key] == pytest.approx(a.summary[key], abs=1e-9)


@pytest.mark.parametrize(
    "overrides",
    [
        {"pb__filter": "ekf"},
        {"sensor__outlier_fraction": 0.1},
        {"sensor__dropout_fraction": 0.1},
        {"sensor__mode": "analytic", "pb__measurement_noise": "fixed"},
        {"pb__orientation_gain": 1.0},
    ],
)
def test_fused_step_applies_only_where_it_is_the_same_step(overrides):
    sc = PB.with_overrides(**overrides)
    rng = np.random.default_rng(0)
    measure = Measure(sc, np.array(sc.robot.x0), rng, sc.pb.Ts)
    assert not _fused_applies(sc, measure.estimator.views is not None)
    measure = Measure(PB, np.array(PB.robot.x0), rng, PB.pb.Ts)
    assert _fused_applies(PB, measure.estimator.views is not None)
