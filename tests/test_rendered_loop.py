"""Closed loops through rendered images: both paper scenarios, a stop, the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.cli.main import main
from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.sim.rendered_sensor import RenderedSensor
from tt1d_ctrl.sim.scenario import CameraParams, SensorParams
from tt1d_ctrl.sim.scenario_io import load_scenario, parse_scenario
from tt1d_ctrl.sim.simulation import simulate
from tt1d_ctrl.vision.camera_params import make_camera

SIMS = Path(__file__).resolve().parent.parent / "sims"


def _rendered(name: str, **changes):
    sc = load_scenario(SIMS / f"{name}.toml")
    return sc.with_overrides(camera__mode="rendered", **changes)


@pytest.fixture(scope="module")
def ib_run():
    return simulate(_rendered("paper_ib"))


@pytest.fixture(scope="module")
def pb_run():
    return simulate(_rendered("paper_pb"))


def test_ib_converges_with_rendered_inputs(ib_run):
    # The bound for the image-based scheme: 3 cm and 2 deg (measured:
    # ~1.1-1.5 cm, ~0.1 deg; the ideal sensor with 0.2 deg noise: 1.0 cm, 0.13 deg).
    s = ib_run.summary
    assert s["stopped"] is None
    assert s["position_error_m"] < 0.03
    assert s["orientation_error_deg"] < 2.0
    assert s["camera_mode"] == "rendered"


def test_pb_converges_with_rendered_inputs(pb_run):
    # The bound for the position-based scheme: 5 cm and 3 deg (measured:
    # ~1 mm, ~0.1 deg); the filter's estimate is as good.
    s = pb_run.summary
    assert s["stopped"] is None
    assert s["position_error_m"] < 0.05
    assert s["orientation_error_deg"] < 3.0
    assert s["estimation_error_m"] < 0.05


def test_pb_filter_on_tracked_bearings_is_not_overconfident():
    # The verdict of the PB report (tt1d_ctrl.analysis.verdicts.estimation_verdict) over
    # four seeds: >= 95 % of the x, y, phi errors within 3 sigma and the mean NEES below
    # the upper end of its 95 % chi2 band. Tracked bearings carry the drift of their
    # track for up to camera.redetect_every frames, and R is scaled by that count
    # (tt1d_ctrl.sim.simulation._Measure). Measured, seeds 0-3: mean NEES 0.17-1.54,
    # every error within 3 sigma; without the scale seed 2 fails (mean NEES 8.8, 84 %
    # of the y errors within 3 sigma).
    from tt1d_ctrl.analysis.verdicts import estimation_verdict
    from tt1d_ctrl.sim.run_record import RunRecord

    sc = load_scenario(SIMS / "paper_pb_rendered.toml")
    for seed in range(4):
        rec = RunRecord.from_result(simulate(sc.with_overrides(seed=seed)), name="pb")
        v, _ = estimation_verdict(rec)
        assert v.passed, (seed, v.numbers)


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_perspective_camera_closes_both_loops(scheme):
    # A conventional camera (pinhole looking forward, 90 deg field of view) and 120
    # landmarks in the 240 deg ahead of the target (sims/paper_*_perspective.toml),
    # within the bounds for rendered inputs: IB 3 cm / 2 deg, PB 5 cm / 3 deg
    # (the files' tolerances). Measured on the files' seed: IB 2.11 cm, 0.15 deg; PB
    # 0.88 cm, 0.16 deg. Over seeds 0-5: IB 4 of 6 within (3.75 and 8.06 cm the
    # others), PB 5 of 6 (seed 5: 3.1 deg). Before the pinhole's image shift came
    # from phase correlation, LK lost almost every track once the robot turned ~5
    # deg a frame (PB seed 2: 93 tracks to 7 in one step).
    sc = load_scenario(SIMS / f"paper_{scheme}_perspective.toml")
    assert sc.camera.model == "perspective"
    s = simulate(sc).summary
    assert s["stopped"] is None
    assert s["position_error_m"] <= sc.tolerances.position
    assert math.radians(s["orientation_error_deg"]) <= sc.tolerances.orientation
    assert s["tracking_bearing_error_median_deg"] < 0.15


@pytest.mark.parametrize("run", ["ib_run", "pb_run"])
def test_summary_reports_the_tracking_figures(run, request):
    s = request.getfixturevalue(run).summary
    for key in (
        "tracking_tracks_alive_min",
        "tracking_redetections",
        "tracking_bearing_error_median_deg",
        "tracking_reprojection_error_median_px",
        "render_ms_per_frame",
        "track_ms_per_frame",
    ):
        assert key in s
    # the bearings the loop used, against ground truth: measured medians 0.05-0.1
    # deg, 0.35-0.55 px
    assert s["tracking_bearing_error_median_deg"] < 0.15
    assert s["tracking_reprojection_error_median_px"] < 1.0
    assert s["tracking_tracks_alive_min"] >= 40
    json.dumps(s)  # serialisable as summary.json


def test_ideal_scenarios_are_unchanged():
    sc = load_scenario(SIMS / "paper_ib.toml")
    assert sc.camera == CameraParams()
    assert sc.camera.mode == "ideal"
    s = simulate(sc.with_overrides(duration=0.5)).summary
    assert s["camera_mode"] == "ideal"
    assert not any(k.startswith("tracking_") for k in s)


def test_most_features_occluded_stops_with_a_clear_message():
    # An occluder covering 330 deg of the view from t = 2 s: the loop must stop
    # instead of driving on the few features left.
    sc = _rendered(
        "paper_ib",
        camera__occluder_width=math.radians(330.0),
        camera__occluder_start=2.0,
    )
    res = simulate(sc)
    assert res.stopped is not None
    assert "tracking lost" in res.stopped and "feature tracks fit" in res.stopped
    t_stop = float(res.stopped.split("t = ")[1].split(" s")[0])
    assert 2.0 <= t_stop <= 2.5  # at the occluder, not later
    assert res.summary["converged"] is False
    assert res.u.shape[0] == round(t_stop * 10)  # nothing executed after the stop


def test_cli_rendered_run_writes_frames_video_and_tracking(tmp_path, capsys):
    out, video = tmp_path / "run", tmp_path / "view.mp4"
    code = main(
        [
            "simulate",
            str(SIMS / "paper_ib.toml"),
            "--camera",
            "rendered",
            "--duration",
            "1",
            "--save-frames",
            "--video",
            str(video),
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    frames = sorted((out / "frames").glob("frame_*.png"))
    assert len(frames) == 10
    assert video.is_file() and video.stat().st_size > 10_000
    s = json.loads((out / "summary.json").read_text())
    assert s["camera_mode"] == "rendered" and "tracking_redetections" in s


def test_cli_frames_need_rendered_images(tmp_path, capsys):
    code = main(
        [
            "simulate",
            str(SIMS / "paper_ib.toml"),
            "--save-frames",
            "--out",
            str(tmp_path / "run"),
            "--quiet",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "--camera rendered" in err and len(err.splitlines()) == 1


def test_cli_reports_a_tracking_stop(tmp_path, capsys):
    scen = tmp_path / "occluded.toml"
    text = (SIMS / "paper_ib.toml").read_text()
    scen.write_text(
        text + '\n[camera]\nmode = "rendered"\noccluder_deg = 330.0\n'
        "occluder_start_s = 1.0\n"
    )
    code = main(["simulate", str(scen), "--out", str(tmp_path / "r"), "--quiet"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tracking lost" in err[0]


def test_camera_table_parses_units_and_validates(tmp_path):
    base = {"scheme": "ib", "duration_s": 1.0, "robot": {"x0": [-0.5, -1.3, -30.0]}}
    sc = parse_scenario(
        base
        | {
            "camera": {
                "mode": "rendered",
                "forward_deg": 90.0,
                "mirrored": False,
                "focal_px": [120.0, 121.0],
                "occluder_deg": 45.0,
            }
        }
    )
    c = sc.camera
    assert c.forward == pytest.approx(math.pi / 2) and c.mirrored is False
    assert c.occluder_width == pytest.approx(math.pi / 4) and c.focal == (120, 121)
    cam = make_camera(c)
    assert (
        cam.K[0, 0] == 120
        and cam.K[1, 1] == 121
        and cam.center.tolist()
        == [
            404,
            316,
        ]
    )
    bad = [
        ({"mode": "camera"}, "camera.mode"),
        ({"mirrored": 1}, "camera.mirrored"),
        ({"calibration": 3}, "camera.calibration"),
        ({"image_size_px": [800.5, 600]}, "image_size_px"),
        ({"blind_px": 300.0}, "blind_px"),
        ({"occlusion_fraction": 1.0}, "camera.occlusion_fraction"),
        ({"min_tracks": 4}, "camera.min_tracks"),
        ({"frame_rate": 3}, "unknown key 'camera.frame_rate'"),
    ]
    for table, message in bad:
        with pytest.raises(ValueError, match=message.replace(".", r"\.")):
            parse_scenario(base | {"camera": table})


def test_calibration_file_drives_the_camera(tmp_path):
    K = np.array([[125.0, 0.0, 400.0], [0.0, 125.0, 310.0], [0.0, 0.0, 1.0]])
    path = tmp_path / "calib.npz"
    np.savez(
        path,
        K=K,
        xi=np.array([[0.85]]),
        D=np.zeros((1, 4)),
        image_size=np.array([800, 600]),
    )
    cam = make_camera(CameraParams(mode="rendered", calibration=str(path)))
    np.testing.assert_array_equal(cam.K, K)
    assert cam.xi == 0.85 and cam.center.tolist() == [400.0, 310.0]


def test_distinct_auxiliary_view_is_matched_like_the_start():
    # camera 1 elsewhere than the start: the start image is matched to the target
    # too, and the first measurement is already determined (three distinct views)
    L = load_scenario(SIMS / "paper_ib.toml").scene.landmarks()
    c1 = np.array([0.6, -1.6, math.radians(20.0)])
    start = np.array([-0.55, -1.35, math.radians(-35.0)])
    s = RenderedSensor(
        L, c1, CameraParams(mode="rendered"), SensorParams(), start=start
    )
    _, th2, _, idx = s.tracker.step(s.observe(start).image)
    assert len(idx) >= 30 and s.determined
    ok = np.isfinite(s.points[idx]).all(1)
    err = np.abs(wrap_angle(th2[ok] - bearings(start, s.points[idx[ok]])))
    assert np.median(err) < math.radians(0.1)


def test_video_kinds(tmp_path, capfd):
    # WebM (VP9) plays in browsers; an unknown kind is refused before anything runs.
    import cv2

    from tt1d_ctrl.cli.main import main
    from tt1d_ctrl.sim.rendered_sensor import FrameWriter

    writer = FrameWriter(None, tmp_path / "v.webm", fps=10.0)
    for k in range(5):
        writer(k, np.full((120, 160, 3), 40 * k, np.uint8))
    writer.close()
    cap = cv2.VideoCapture(str(tmp_path / "v.webm"))
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little")
    assert fourcc == b"VP90" and cap.get(cv2.CAP_PROP_FRAME_COUNT) == 5
    assert "not supported" not in capfd.readouterr().err  # OpenCV's tag notice
    out = tmp_path / "run"
    args = ["simulate", str(SIMS / "paper_ib_rendered.toml"), "--out", str(out)]
    assert main([*args, "--video", str(tmp_path / "v.gif")]) == 2
    assert ".webm (plays in browsers)" in capfd.readouterr().err
    assert not out.exists()  # nothing half-made
