"""Runs that cannot go on stop with a clear message instead of driving on garbage."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tt1d_ctrl.cli import main
from tt1d_ctrl.geometry import tensor_from_poses
from tt1d_ctrl.scenario import load_scenario
from tt1d_ctrl.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"
# A start from which the constant-bearing spiral of the IB references sweeps the
# heading through 90 deg, so the metric T121 crosses zero (tests/test_closed_loop.py).
BAD_START = (-0.8, -1.2, 0.0)


def test_ib_stops_when_t121_crosses_zero():
    sc = load_scenario(SIMS / "paper_ib.toml").with_overrides(robot__x0=BAD_START)
    res = simulate(sc)
    assert res.stopped is not None and "T121 changed sign" in res.stopped
    assert res.summary["converged"] is False
    assert res.summary["stopped"] == res.stopped
    # The true T121 along the executed path: the stop is the first step at which it
    # has the opposite sign to the start (the sensor only sees bearings).
    c1 = np.array(BAD_START)
    t121 = np.array([tensor_from_poses(c1, x)[2] for x in res.x])
    flipped = np.flatnonzero(np.sign(t121) != np.sign(t121[0]))
    assert flipped.size == 1 and flipped[0] == res.x.shape[0] - 1
    assert res.u.shape[0] == res.x.shape[0] - 1 == res.N.shape[0]


def test_cli_reports_the_stop(tmp_path, capsys):
    out = tmp_path / "run"
    x, y, phi = BAD_START
    code = main(
        [
            "simulate",
            str(SIMS / "paper_ib.toml"),
            "--x0",
            str(x),
            str(y),
            str(math.degrees(phi)),
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stopped at t =" in err[0] and "Traceback" not in err[0]
    assert (out / "summary.json").is_file() and (out / "trajectory.csv").is_file()
