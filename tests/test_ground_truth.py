"""The true pose reaches only the plant and the sensor's projection.

The loop hands the true pose only to the sensor (``measure(pose)``), which turns it
into an observation for the runtime controller; the controller (its estimator,
filter and law) knows the plant otherwise only by odometry (the command executed).
Here the pose handed to the sensor is a guard that raises as soon as it is read
anywhere but in the sensor's projection (the runtime controller included); the runs
must be bit for bit those of the unguarded loop.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.control.io_linearizing import IOLinearizingController, PBParams
from tt1d_ctrl.sim import simulation
from tt1d_ctrl.sim.scenario_io import load_scenario

SIMS = Path(__file__).resolve().parent.parent / "sims"
#: The modules that may read the true pose: the sensor's projection and what it uses.
ALLOWED = (
    "tt1d_ctrl.sim.measure",
    "tt1d_ctrl.sim.bearing_sensor",
    "tt1d_ctrl.sim.rendered_sensor",
    "tt1d_ctrl.vision",
    "tt1d_ctrl.geometry",
    "tt1d_ctrl.conventions",
    "tt1d_ctrl.functions",
)


class GroundTruthLeak(AssertionError):
    """The true pose was read outside the sensor's projection."""


class GuardedPose:
    """A pose that refuses to be read from a forbidden module."""

    reads = 0  #: reads allowed so far (the sensor's projection)

    def __init__(self, pose: np.ndarray) -> None:
        self._pose = np.array(pose, dtype=float)

    def _check(self) -> None:
        GuardedPose.reads += 1
        frame = sys._getframe(2)  # the reader (past this class), or numpy's code
        while frame is not None and frame.f_globals.get("__name__", "").startswith(
            "numpy"
        ):
            frame = frame.f_back
        module = frame.f_globals.get("__name__", "") if frame is not None else ""
        if not module.startswith(ALLOWED):
            raise GroundTruthLeak(f"the true pose was read in {module}")

    def __array__(self, dtype=None, copy=None):
        self._check()
        return self._pose if dtype is None else self._pose.astype(dtype)

    def __getitem__(self, index):
        self._check()
        return self._pose[index]

    def __len__(self) -> int:
        return 3

    def __iter__(self):
        self._check()
        return iter(self._pose)


def _guard(monkeypatch) -> None:
    """The simulator's sensor receives a guarded pose instead of the true one."""

    class GuardedMeasure(simulation.Measure):
        def __call__(self, pose):
            return super().__call__(GuardedPose(pose))

    monkeypatch.setattr(simulation, "Measure", GuardedMeasure)


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("paper_ib", {}),
        ("paper_ib", {"ib__align": True}),
        ("paper_ib", {"sensor__outlier_fraction": 0.2}),
        ("ib_polar", {}),
        ("paper_ib", {"sensor__mode": "analytic"}),
        ("paper_pb", {}),
        ("paper_pb", {"pb__camera1_state": "known", "pb__filter": "ukf"}),
        (
            "paper_pb",
            {
                "pb__filter": "ekf_fused",
                "pb__camera1_state": "known",
                "pb__orientation_gain": 0.0,
            },
        ),
    ],
)
def test_no_controller_or_filter_reads_the_true_pose(monkeypatch, name, overrides):
    sc = load_scenario(SIMS / f"{name}.toml").with_overrides(duration=6.0, **overrides)
    reference = simulation.simulate(sc)
    _guard(monkeypatch)
    GuardedPose.reads = 0
    guarded = simulation.simulate(sc)
    assert GuardedPose.reads >= guarded.u.shape[0]  # the sensor read every view
    np.testing.assert_array_equal(guarded.u, reference.u)
    np.testing.assert_array_equal(guarded.x, reference.x)


def test_the_guard_catches_a_controller_that_reads_it():
    law = IOLinearizingController(PBParams(), ell=0.1)
    pose = GuardedPose(np.array([-0.6, -1.8, 0.0]))
    law.start(0.0, np.array([-0.6, -1.8, 0.0]))
    with pytest.raises(GroundTruthLeak, match=r"tt1d_ctrl\.control"):
        law(0.5, pose)
    with pytest.raises(GroundTruthLeak, match="test_ground_truth"):
        float(pose[1])  # a stepper's own "if pose[1] > ..." is caught the same way
    # ... and lets the sensor's projection read it.
    from tt1d_ctrl.conventions import bearings

    assert bearings(pose, np.array([[1.0, 2.0]])).shape == (1,)
