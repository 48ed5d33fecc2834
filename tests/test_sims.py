"""Smoke run of every scenario file users may copy: it loads and simulates."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = sorted((Path(__file__).resolve().parent.parent / "sims").glob("*.toml"))


def test_there_are_scenarios():
    assert {p.name for p in SIMS} >= {"paper_ib.toml", "paper_pb.toml"}


@pytest.mark.parametrize("path", SIMS, ids=[p.stem for p in SIMS])
def test_scenario_runs(path):
    sc = load_scenario(path).with_overrides(duration=3.0)
    res = simulate(sc)
    assert res.stopped is None
    assert np.isfinite(res.x).all() and np.isfinite(res.u).all()
    # The robot moved (it is not stuck in its bootstrap) and obeyed its limits.
    assert np.hypot(*(res.x[-1, :2] - res.x[0, :2])) > 0.01
    assert np.abs(res.u[:, 0]).max() <= sc.robot.v_max + 1e-12
    assert np.abs(res.u[:, 1]).max() <= sc.robot.omega_max + 1e-12
