"""Calibration errors: the camera offset the controller assumes, the projection centre.

Both enter as scenario keys (``robot.ell_error_m``, ``camera.center_error_px``), can
be set from the command line (``tt1d simulate --set``), and are swept by campaigns,
whose failures reproduce alone through the printed command.
"""

from __future__ import annotations

import json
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
from tt1d_ctrl.campaigns.summary import summarize_campaign
from tt1d_ctrl.cli.main import main
from tt1d_ctrl.sim.bearing_sensor import CentreError
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import make_filter

SIMS = Path(__file__).resolve().parent.parent / "sims"
PB = load_scenario(SIMS / "paper_pb.toml")


def test_controller_and_filter_use_the_assumed_offset():
    sc = PB.with_overrides(robot__ell_error=0.02)
    assert sc.robot.ell == pytest.approx(0.1) and sc.robot.ell_model == pytest.approx(
        0.12
    )
    ekf, _ = make_filter(sc, np.array(sc.robot.x0))
    assert ekf.params.ell == pytest.approx(0.12)
    with pytest.raises(ValueError, match="ell_m \\+ ell_error_m = 0"):
        PB.with_overrides(robot__ell_error=-0.1)


def test_centre_error_moves_bearings_as_the_image_angle_does():
    # First order: the image angle gamma of a pixel at offset (du, dv) = p - c from
    # the centre moves by (dv eu - du ev) / r^2 when the centre moves by (eu, ev);
    # the mirror image reverses bearings. The second-order term is |e| / r ~ 1e-3
    # of it here (e = 0.11 px, r > 30 px), so rtol 1e-2.
    err = (0.1, -0.05)
    sc = PB.with_overrides(camera__center_error=err)
    landmarks = sc.scene.landmarks()
    centre = CentreError(sc.camera, landmarks)
    pose = np.array([-0.4, -1.5, 0.3])
    dtheta = centre(pose)
    uv, _ = centre.true.project(pose, landmarks)
    d = uv - np.array(sc.camera.center)
    expected = -(d[:, 1] * err[0] - d[:, 0] * err[1]) / (d * d).sum(1)
    np.testing.assert_allclose(dtheta, expected, rtol=1e-2, atol=1e-9)
    assert np.abs(dtheta).max() > 1e-4  # a real perturbation (rad)


def test_centre_error_with_ideal_perspective_camera_is_rejected():
    with pytest.raises(ValueError, match=r"camera\.model = 'omni'"):
        PB.with_overrides(camera__center_error=(1.0, 0.0), camera__model="perspective")


def test_set_option_sets_keys_in_file_units(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", str(SIMS / "paper_pb.toml"), "--duration", "5", "--quiet"]
    sets = ["--set", "robot.ell_error_m=0.02", "--set", "camera.center_error_px=[2,0]"]
    assert main([*args, *sets, "--out", str(out)]) == 0
    assert "less than pb.tau_s" in capsys.readouterr().err  # a 5 s run: said
    sc = json.loads((out / "scenario.json").read_text())
    assert sc["robot"]["ell_error"] == 0.02
    assert sc["camera"]["center_error"] == [2.0, 0.0]
    for bad, message in (
        ("robot.nope=1", "unknown key 'robot.nope'"),
        ("robot.ell_error_m", "expected KEY=VALUE"),
        ("camera.center_error_px=x", "camera.center_error_px = 'x'"),
    ):
        code = main([*args, "--set", bad, "--out", str(tmp_path / "bad"), "--force"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and message in err[0], err


def _sweep_file(tmp_path: Path, table: str) -> Path:
    path = tmp_path / "sweep_pb.toml"
    path.write_text((SIMS / "paper_pb.toml").read_text() + "\n[sweep]\n" + table)
    return path


def test_plans_cover_ranges_and_choices(tmp_path):
    path = _sweep_file(
        tmp_path,
        'mode = "random"\nell_error_m = [-0.02, 0.02]\ncenter_error_u_px = [-3, 3]\n'
        'camera = ["ideal", "rendered"]\n',
    )
    sc, spec = load_sweep(path)
    runs = plan_runs(sc, spec, 40, seed=0)
    assert {r["camera"] for r in runs} == {"ideal", "rendered"}
    assert all(-0.02 <= r["ell_error_m"] <= 0.02 for r in runs)
    one = _scenario_for(sc, runs[0])
    assert one.robot.ell_error == runs[0]["ell_error_m"]
    assert one.camera.center_error == (runs[0]["center_error_u_px"], 0.0)
    assert one.camera.mode == runs[0]["camera"]
    grid = plan_runs(sc, spec.__class__("grid", spec.ranges, 2, spec.choices), 8, 0)
    assert (
        len({(r["ell_error_m"], r["center_error_u_px"], r["camera"]) for r in grid})
        == 8
    )


def test_bad_choice_is_one_line(tmp_path, capsys):
    path = _sweep_file(tmp_path, 'camera = ["ideal", "fisheye"]\n')
    assert main(["sweep", str(path), "--runs", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.camera" in err[0]


def test_calibration_failure_reproduces_alone(tmp_path):
    # A 25 px error of the projection centre leaves the PB robot 5.3 cm from the
    # target (measured, seed 4: 8 px 0.56 cm, 15 px 0.88 cm, 25 px 5.3 cm; tolerance
    # 3 cm): a failure, whose rerun command carries the errors through --set and
    # gives the same run.
    path = _sweep_file(
        tmp_path,
        'mode = "grid"\ngrid_points = 1\nell_error_m = [0.01, 0.01]\n'
        "center_error_u_px = [25, 25]\n",
    )
    sc, spec = load_sweep(path)
    (result,) = run_campaign(sc, plan_runs(sc, spec, 1, seed=4))
    (failure,) = summarize_campaign([result], str(path))["failures"]
    assert failure["position_error_m"] > 0.03 and failure["stopped"] is None
    cmd = failure["rerun"]
    assert "--set robot.ell_error_m=0.01" in cmd
    assert "--set camera.center_error_px=[25.0,0.0]" in cmd
    out = tmp_path / "rerun"
    assert main([*cmd.split()[1:], "--out", str(out), "--quiet"]) == 0
    alone = json.loads((out / "summary.json").read_text())
    assert alone["position_error_m"] == failure["position_error_m"]
    assert math.isclose(
        alone["orientation_error_deg"], failure["orientation_error_deg"]
    )


def test_rendered_images_use_the_true_centre_and_bearings_the_known_one():
    from tt1d_ctrl.sim.rendered_sensor import RenderedSensor
    from tt1d_ctrl.vision.camera_params import known_camera, make_camera

    sc = load_scenario(SIMS / "paper_pb_rendered.toml")
    sc = sc.with_overrides(camera__center_error=(3.0, -2.0))
    true, known = make_camera(sc.camera), known_camera(sc.camera)
    np.testing.assert_allclose(known.center - true.center, [3.0, -2.0], atol=1e-12)
    x0 = np.array(sc.robot.x0)
    sensor = RenderedSensor(sc.scene.landmarks(), x0, sc.camera, sc.sensor, seed=0)
    np.testing.assert_allclose(sensor.renderer.camera.center, true.center)
    np.testing.assert_allclose(sensor.tracker.camera.center, known.center)
    np.testing.assert_allclose(
        sensor.theta3, known.bearing(sensor.tracker.target_px), atol=1e-12
    )


def test_sweep_command_plots_calibration_errors(tmp_path):
    path = _sweep_file(
        tmp_path,
        "ell_error_m = [-0.01, 0.01]\ncenter_error_v_px = [-2, 2]\n"
        'camera = ["ideal"]\n',
    )
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                str(path),
                "--runs",
                "2",
                "--workers",
                "1",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    data = json.loads((out / "campaign.json").read_text())
    assert data["success_by_camera"]["ideal"]["runs"] == 2
    assert (out / "calibration.png").stat().st_size > 0


def test_parse_settings_reads_toml_values_and_bare_words():
    from tt1d_ctrl.cli.common import parse_settings

    got = parse_settings(
        ["robot.ell_m=0.12", "camera.center_px=[400, 300]", "camera.mode=rendered"]
    )
    assert got == {
        "robot.ell_m": 0.12,
        "camera.center_px": [400, 300],
        "camera.mode": "rendered",
    }
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_settings(["=3"])
