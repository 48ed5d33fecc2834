"""The calibration-asymmetry sweep: ``fy_over_fx`` with both bearing methods.

``tt1d sweep`` sets the true camera's ``fy = fy_over_fx * fx`` and runs each value
with the centre-only bearings (the paper's weak calibration) and the calibrated ones
(the whole model, which the robot knows); sims/sweep_pb_asymmetry.toml is that
campaign around the rendered PB experiment. In closed loop the centre-only error
grows with the asymmetry and the calibrated one does not.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tt1d_ctrl.campaigns.campaign import (
    _scenario_for,
    grid_size,
    load_sweep,
    plan_runs,
    run_campaign,
)
from tt1d_ctrl.campaigns.summary import summarize_campaign
from tt1d_ctrl.cli.main import main
from tt1d_ctrl.vision.camera_params import make_camera

SIMS = Path(__file__).resolve().parent.parent / "sims"
SWEEP = SIMS / "sweep_pb_asymmetry.toml"


def test_the_sweep_sets_the_true_focal_lengths_and_the_method():
    sc, spec = load_sweep(SWEEP)
    assert spec.ranges == {"fy_over_fx": (0.9, 1.1)}
    assert spec.choices == {"bearings": ("centre", "calibrated")}
    assert grid_size(spec) == 10
    runs = plan_runs(sc, spec, 10, seed=0)
    assert {(round(r["fy_over_fx"], 9), r["bearings"]) for r in runs} == {
        (a, m) for a in (0.9, 0.95, 1.0, 1.05, 1.1) for m in ("centre", "calibrated")
    }
    for run in runs:
        one = _scenario_for(sc, run)
        assert one.camera.focal == (130.0, run["fy_over_fx"] * 130.0)
        assert one.camera.bearings == run["bearings"]
        cam = make_camera(one.camera)
        assert cam.K[1, 1] == run["fy_over_fx"] * 130.0
        assert cam.bearing_method == run["bearings"]
    # Without camera.focal_px, fx is the model's default (400 px for the pinhole).
    persp = sc.with_overrides(camera__model="perspective", camera__focal=None)
    one = _scenario_for(persp, {"seed": 0, "fy_over_fx": 1.1})
    assert one.camera.focal == (400.0, 1.1 * 400.0)


@pytest.mark.parametrize(
    ("change", "table", "message"),
    [
        ('mode = "ideal"', "fy_over_fx = [0.9, 1.1]\n", "needs rendered images"),
        ("", 'fy_over_fx = [1.0, 1.1]\ncamera = ["ideal", "rendered"]\n', "rendered"),
        ("", "fy_over_fx = [0.0, 1.1]\n", "ratios must be > 0"),
        (
            'mode = "rendered"\ncalibration = "c.npz"',
            "fy_over_fx = [1, 1.1]\n",
            "replaces",
        ),
        ("", 'bearings = ["exact"]\n', "sweep.bearings"),
    ],
)
def test_the_sweep_refuses_what_it_cannot_apply(tmp_path, change, table, message):
    text = SWEEP.read_text().split("[sweep]")[0]
    if change:
        text = text.replace('mode = "rendered"', change)
    path = tmp_path / "bad.toml"
    path.write_text(text + "[sweep]\n" + table)
    with pytest.raises(ValueError, match=message):
        load_sweep(path)


#: fy / fx and the bearing method of each closed loop (seed 0, as the sweep's file).
_PLAN = [
    {"seed": 0, "fy_over_fx": ratio, "bearings": method}
    for ratio, method in (
        (1.0, "centre"),
        (1.05, "centre"),
        (1.1, "centre"),
        (1.0, "calibrated"),
        (1.1, "calibrated"),
    )
]


@pytest.fixture(scope="module")
def loops():
    sc, _ = load_sweep(SWEEP)
    results = run_campaign(sc, _PLAN)
    tol = sc.tolerances  # the bounds with rendered inputs: 5 cm, 3 deg
    return summarize_campaign(
        results, str(SWEEP), (tol.position, math.degrees(tol.orientation))
    )


def test_centre_only_error_grows_with_the_asymmetry_calibrated_does_not(loops):
    # Measured, seed 0: the tracked bearings' error in closed loop (median, p90) is
    # 0.053 / 0.26 deg for both methods at fy/fx = 1; centre 1.00 / 1.43 deg at 1.05
    # and 2.01 / 2.84 deg at 1.1 (the image angle's error reaches atan((a - 1) / (2
    # sqrt a)): 1.4 and 2.7 deg), calibrated 0.059 / 0.30 deg at 1.1. These are set by
    # the geometry; the closed loop's ending is not, to the centimetre: OpenCV's
    # rendering and tracking differ in their last bits between CPUs (its SIMD
    # dispatch), and the loop amplifies them. Final position and heading, Xeon /
    # EPYC: centre 0.16 / 0.23, 2.6 / 1.4, 10.4 / 10.4 cm (heading 0.13 / 0.62, 16 /
    # 24, 18 / 18 deg), calibrated 0.05 / 0.14 and 0.34 / 0.22 cm (at most 1.6 deg).
    # Over seeds 0-2 and fy/fx 0.9-1.1 (EPYC) the calibrated runs end within 1.3 cm
    # and 2 deg; every centre-only run with |fy/fx - 1| >= 0.05 ends more than 5 deg
    # off (5.5-40 deg) and 1.4-39 cm away. So the test asserts what holds with a
    # margin on both: the bearing errors' bands, a centre-only position error that
    # grows with the asymmetry and reaches 5 cm at 1.1, headings beyond 5 deg (the 3
    # deg tolerance, failed) for the asymmetric centre-only runs, and calibrated runs
    # converged by the scenario's own tolerances (5 cm, 3 deg), within 2 deg, and at
    # fy/fx = 1.1 at most a fifth of the centre-only run's distance (seed 0, EPYC:
    # 0.51 against 10.4 cm).
    by = {(r["bearings"], r["fy_over_fx"]): r for r in loops["results"]}
    ratios = (1.0, 1.05, 1.1)
    median = [by["centre", a]["tracking_bearing_error_median_deg"] for a in ratios]
    assert median[0] < 0.1 < 0.7 < median[1] < 1.3 < 1.7 < median[2] < 2.3
    centre = [by["centre", a]["position_error_m"] for a in ratios]
    assert centre[0] < 0.005 and centre[0] < centre[1] < centre[2] and centre[2] > 0.05
    for a in (1.05, 1.1):
        assert by["centre", a]["orientation_error_deg"] > 5.0
    for a in (1.0, 1.1):
        run = by["calibrated", a]
        assert run["tracking_bearing_error_median_deg"] < 0.1
        assert run["tracking_bearing_error_p90_deg"] < 0.4
        assert run["outcome"] == "converged" and run["stopped"] is None
        assert run["orientation_error_deg"] < 2.0
        assert run["focal"] == [130.0, 130.0 * a]
    far = by["centre", 1.1]["position_error_m"]
    assert by["calibrated", 1.1]["position_error_m"] < 0.2 * far
    calibrated = [
        by["calibrated", a]["tracking_bearing_error_median_deg"] for a in (1.0, 1.1)
    ]
    assert calibrated[1] < 1.3 * calibrated[0]  # no growth beyond the loops' spread
    assert loops["success_by_bearings"] == {
        "calibrated": {"runs": 2, "success_rate": 1.0},
        "centre": {"runs": 3, "success_rate": pytest.approx(1 / 3)},
    }


def test_an_asymmetry_failure_reproduces_alone(loops, tmp_path):
    # The rerun command carries fy/fx as camera.focal_px and the method as
    # camera.bearings, and gives the same run.
    (failure,) = [f for f in loops["failures"] if f["fy_over_fx"] == 1.05]
    cmd = failure["rerun"]
    assert "--set camera.focal_px=[130.0,136.5] --set camera.bearings=centre" in cmd
    out = tmp_path / "rerun"
    assert main([*cmd.split()[1:], "--out", str(out), "--quiet"]) == 0
    alone = json.loads((out / "summary.json").read_text())
    assert alone["position_error_m"] == failure["position_error_m"]
    assert alone["camera_bearings"] == "centre"
