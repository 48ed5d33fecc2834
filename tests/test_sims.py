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


def test_the_polar_laws_settings_listed_in_its_file_are_its_defaults(tmp_path):
    # sims/ib_polar.toml lists the default law's settings as comments (a newcomer
    # found them nowhere): uncommented, each key parses and the law is unchanged,
    # so the listed values are the defaults and the names are the file's keys.
    import re

    path = SIMS[0].parent / "ib_polar.toml"
    text = path.read_text()
    listed = re.compile(r"^# ([A-Za-z_]+ = [-0-9.]+)(?=\s)", flags=re.M)
    assert len(listed.findall(text)) >= 12
    copy = tmp_path / "listed.toml"
    copy.write_text(listed.sub(r"\1", text))
    assert load_scenario(copy).ib == load_scenario(path).ib
