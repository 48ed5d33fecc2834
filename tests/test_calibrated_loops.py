"""A pinhole with a wide-angle lens in closed loop: the whole calibration, or not.

The position-based experiment through the forward camera of
sims/paper_pb_perspective.toml, its lens now distorting (OpenCV's k1, k2, p1, p2, k3)
and its K skewed: rendered through the whole model, tracked, and turned into
bearings by the centre-only method (``u_n = (u - cx) / fx``) or the calibrated one
(``cv2.undistortPoints`` of the skew-free pixels). The run records which.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"

#: A wide-angle lens (barrel distortion: a 112 deg field of view, no fold of the
#: distortion inside the image) and a 2 px skew.
LENS = {
    "camera__distortion": (-0.3, 0.08, 1e-3, -1e-3),
    "camera__k3": -5e-3,
    "camera__skew": 2.0,
}


@pytest.mark.parametrize("method", ["centre", "calibrated"])
def test_the_pinhole_needs_its_whole_calibration(method):
    # The tracked bearings' error in closed loop (median, p90), and the final error
    # against the bounds with rendered inputs (5 cm, 3 deg). Measured: centre
    # 0.84 / 5.1 deg, 7.5 cm and 5.1 deg off; calibrated 0.047 / 0.22 deg, 0.20 cm
    # and 0.20 deg off (the distortion-free camera of the file: 0.030 / 0.17 deg,
    # 0.50 cm, 0.32 deg).
    sc = load_scenario(SIMS / "paper_pb_perspective.toml")
    s = simulate(sc.with_overrides(camera__bearings=method, **LENS)).summary
    assert s["camera_bearings"] == method and s["stopped"] is None
    p90 = s["tracking_bearing_error_p90_deg"]
    if method == "calibrated":
        assert p90 < 0.4
        assert s["position_error_m"] < 0.01 and s["orientation_error_deg"] < 1.0
    else:
        assert p90 > 3.0
        assert s["position_error_m"] > 0.05 or s["orientation_error_deg"] > 3.0
