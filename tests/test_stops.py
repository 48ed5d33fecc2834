"""Runs that cannot go on stop with a clear message instead of driving on garbage."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.cli.main import main
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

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


def test_ib_stops_when_the_tensor_is_never_determined():
    # Starting at the target with camera 1 = the start view, cameras 1 and 3 coincide:
    # every estimate stays undetermined (theory §8), so the references can never start.
    # The run drives straight ahead at bootstrap_v until tau and stops there.
    sc = load_scenario(SIMS / "paper_ib.toml").with_overrides(robot__x0=(0.0, 0.0, 0.0))
    res = simulate(sc)
    assert res.stopped is not None and "still undetermined" in res.stopped
    assert not res.determined.any()
    tau = sc.ib.tau
    assert abs(res.t[-1] - tau) < 1e-9  # stopped at the step at tau (94 x 0.1 s)
    # Straight ahead (+y, heading 0) at bootstrap_v the whole time.
    np.testing.assert_allclose(res.u, [[sc.ib.bootstrap_v, 0.0]] * res.u.shape[0])


def test_cli_warns_once_when_camera_1_is_at_the_target(tmp_path, capsys):
    # The run above, from the command line: one line says why it will stop (and
    # no second one about law (8)'s sign condition, which is 0 there); shorter than
    # tau, it says the loop never closes.
    args = ["simulate", str(SIMS / "paper_ib.toml"), "--x0", "0", "0", "0", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "r")]) == 1  # stopped at tau
    warning, stop = capsys.readouterr().err.strip().splitlines()
    assert "camera 1 is at the target position" in warning
    assert "camera1_at_target" in warning and "at tau = 9.4 s" in warning
    assert "stopped at t = 9.40 s" in stop
    assert main([*args, "--duration", "0.5", "--out", str(tmp_path / "s")]) == 0
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "camera 1 is at the target" in line and "the loop never closes" in line


def test_cli_warns_when_the_target_is_behind_camera_1(tmp_path, capsys):
    # From (5 m, 5 m, 0): the target lies behind camera 1 (ty1 = -5 m), where the
    # bounded law (8) drives the wrong way (theory §4). The run still happens (and
    # ends metres away); the user is told why first, in one line.
    # The target behind camera 1 is said whatever camera 2's heading: facing away
    # from it, ty1 and cos(phi2) are both negative and their product positive (a
    # newcomer's start drove 4.4 m away unwarned); the target in front with camera
    # 2 turned beyond 90 deg is law (8)'s sign condition.
    for x0, says in [
        (("5", "5", "0"), "ty1 = -5 m <= 0: the target is behind camera 1"),
        (("0", "-1.5", "180"), "ty1 = -1.5 m <= 0: the target is behind camera 1"),
        (("2", "0.5", "100"), "ty1 cos(phi2) = -0.357 m <= 0"),
    ]:
        args = ["simulate", str(SIMS / "paper_ib.toml"), "--x0", *x0, "--duration", "1"]
        assert main([*args, "--out", str(tmp_path / "run"), "--quiet", "--force"]) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], (x0, err)
    # The paper's start satisfies it: no warning.
    args = ["simulate", str(SIMS / "paper_ib.toml"), "--out", str(tmp_path / "ok")]
    assert main([*args, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_cli_warns_of_law_8_only_for_the_law_that_has_it(tmp_path, capsys):
    # The same start under the polar law (no law (8), theory §13): no sign-condition
    # warning (it converges from there); an offset ell, which the polar law does not
    # model, is warned of instead.
    args = ["simulate", str(SIMS / "ib_polar.toml"), "--x0", "0.783", "-1.321", "-66.9"]
    args += ["--duration", "0.5", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert capsys.readouterr().err == ""
    sliding = [*args, "--set", "ib.law=sliding_mode", "--out", str(tmp_path / "b")]
    assert main(sliding) == 0
    assert "ty1 = -0.202 m <= 0: the target is behind" in capsys.readouterr().err
    offset = [*args, "--set", "robot.ell_m=0.1", "--out", str(tmp_path / "c")]
    assert main(offset) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "polar law assumes the camera on the axle" in err[0]


def test_an_undetermined_stop_names_both_causes_with_the_runs_figures():
    # At 3 deg of bearing noise the estimate never becomes determined although the
    # robot leaves camera 1: the stop names the noise beside the degenerate
    # configurations, with the bootstrap's distance and the last gap; a noise std of
    # 90 deg or more (bearings uniform on the circle) is refused up front.
    sc = load_scenario(SIMS / "ib_polar.toml")
    sc = sc.with_overrides(sensor__noise=math.radians(3))
    res = simulate(sc)
    assert res.stopped is not None and "still undetermined after 9.4 s" in res.stopped
    assert "0.94 m of straight bootstrap" in res.stopped
    assert "bearing noise hides the geometry" in res.stopped
    assert "< sensor.min_gap = 2.5" in res.stopped
    with pytest.raises(ValueError, match=r"noise_deg = 90: expected a value < 90"):
        sc.with_overrides(sensor__noise=math.radians(90))


def test_a_duration_between_periods_is_said_and_durations_read_clean(tmp_path, capsys):
    # 0.15 s at 10 Hz: the run takes 2 steps (0.2 s), and says so in one line; the
    # summary's duration is the sum of the periods without its round-off
    # (14 s read 13.999999999999966).
    import json

    args = ["simulate", str(SIMS / "ib_polar.toml"), "--quiet"]
    assert main([*args, "--duration", "0.15", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the run takes 2 steps (0.2 s)" in err[0]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["duration_s"] == 0.2
    assert main([*args, "--duration", "14", "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err == ""
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["duration_s"] == 14


def test_settings_the_law_does_not_read_are_said(tmp_path, capsys):
    # ib.switching under the polar law changed nothing (bit-identical arrays) and
    # said nothing; now one line names it. No scenario file warns of itself.
    args = ["simulate", str(SIMS / "ib_polar.toml"), "--duration", "0.3", "--quiet"]
    st = [*args, "--set", "ib.switching=super_twisting", "--out", str(tmp_path / "a")]
    assert main(st) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "tt1d simulate: warning: ib.switching has no effect under ib.law = 'polar' "
        "(the other law's)"
    ]
    from tt1d_ctrl.assembly.design import unused_settings

    sliding = load_scenario(SIMS / "paper_ib.toml").with_overrides(ib__polar_k_v=0.3)
    assert unused_settings(sliding) == ["ib.polar_k_v_mps"]
    for path in sorted(SIMS.glob("*.toml")):
        sc = load_scenario(path)
        assert unused_settings(sc) == [], path
