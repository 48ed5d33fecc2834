"""The envelope of a run and the image-based scheme's settling of the last centimetres.

* :func:`tt1d_ctrl.sim.metrics.envelope` against hand-made poses;
* camera 1's heading from the tensor (:func:`heading1_candidates`,
  :class:`Camera1Heading`) against the true heading, without ground truth;
* the step-2 law: the paper's ``v = k_v sign(s1)`` limit-cycles at the actuation
  limit, the settling law does not.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.control.camera1_heading import Camera1Heading
from tt1d_ctrl.control.sliding_mode import Phase
from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.geometry.estimation import estimate_tensor
from tt1d_ctrl.geometry.recovery import heading1_candidates, recover_poses
from tt1d_ctrl.geometry.tensor import tensor_from_poses
from tt1d_ctrl.sim.metrics import envelope, sign_changes
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"


def _half_turn(a):
    return (np.asarray(a) + np.pi / 2) % np.pi - np.pi / 2


# ----------------------------------------------------------------------------------
# the envelope


def test_envelope_is_the_worst_over_the_window():
    t = np.arange(0.0, 3.05, 0.1)
    x = np.zeros((t.size, 3))
    x[:, 1] = np.where(np.arange(t.size) % 2, 0.01, 0.03)  # a 2-sample limit cycle
    x[-1, 1] = 0.001  # the last sample alone looks converged
    x[-5, 2] = math.radians(-3.0)  # one heading excursion 0.4 s before the end
    x[5, 2] = math.radians(40.0)  # outside the window: ignored
    pos, ang = envelope(t, x, 1.0)
    assert pos == pytest.approx(0.03) and math.degrees(ang) == pytest.approx(3.0)
    # The window counts from the last sample: 0.3 s holds the last 4 samples.
    assert envelope(t, x, 0.3)[0] == pytest.approx(0.03)
    assert envelope(t, x, 1e-6)[0] == pytest.approx(0.001)
    # Headings are wrapped: 359 deg is 1 deg off.
    x[-1, 2] = math.radians(359.0)
    assert math.degrees(envelope(t, x, 1e-6)[1]) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("t", "x", "window", "says"),
    [
        (np.arange(3.0), np.zeros((3, 3)), 0.0, "window must be positive"),
        (np.arange(3.0), np.zeros((2, 3)), 1.0, "t (n,) and x (n, 3) expected"),
        (np.zeros(0), np.zeros((0, 3)), 1.0, "t (n,) and x (n, 3) expected"),
    ],
)
def test_envelope_rejects_bad_input(t, x, window, says):
    with pytest.raises(ValueError, match=re.escape(says)):
        envelope(t, x, window)


# ----------------------------------------------------------------------------------
# camera 1's heading from the tensor


def test_heading1_candidates_hold_the_true_heading(rng):
    for _ in range(200):
        c1 = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)]
        c2 = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)]
        T = tensor_from_poses(c1, c2) * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10)
        cands = heading1_candidates(T)
        assert cands.shape in ((1,), (2,))
        assert np.all((-np.pi / 2 <= cands) & (cands < np.pi / 2))
        # One root is the true heading (modulo pi), to round-off.
        assert np.abs(_half_turn(cands - c1[2])).min() < 1e-9
        # They are the headings of pose recovery's candidates, modulo pi.
        full = _half_turn([c.phi1 for c in recover_poses(T).candidates])
        assert (
            np.abs(_half_turn(cands[:, None] - full[None, :])).min(axis=1).max() < 1e-9
        )


def test_heading1_candidates_refuse_degenerate_tensors():
    with pytest.raises(DegenerateGeometryError, match="T = 0"):
        heading1_candidates(np.zeros(8))
    c1 = np.array([-0.5, -1.3, -0.6])
    with pytest.raises(DegenerateGeometryError, match="camera 2 at camera 1"):
        heading1_candidates(tensor_from_poses(c1, c1))
    with pytest.raises(ValueError, match="8 finite numbers"):
        heading1_candidates(np.full(8, np.nan))


def test_camera1_heading_from_noisy_tensors_along_a_path(rng):
    # Camera 2 drives from near camera 1 towards the target; every tensor is
    # estimated from noisy bearings (0.2 deg, 60 points). The false root moves with
    # camera 2, the true one does not: the mode is the true heading.
    c1 = np.array([-0.55, -1.35, math.radians(-35.0)])
    points = rng.uniform(-4, 4, (60, 2))
    est = Camera1Heading(samples=30, minimum=5)
    values = []
    for s in np.linspace(0.1, 0.7, 40):
        c2 = c1 + s * np.array([0.55, 1.35, math.radians(20.0)])
        th = [
            bearings(c, points) + rng.normal(0, math.radians(0.2), 60)
            for c in (c1, c2, np.zeros(3))
        ]
        values.append(est.add(estimate_tensor(*th).T))
    assert values[:4] == [None] * 4 and values[4] is not None
    assert est.complete and values[-1] == values[29]  # frozen after 30 tensors
    # Measured: within 0.5 deg of the truth; the bound is the kernel's width.
    assert abs(math.degrees(_half_turn(values[-1] - c1[2]))) < 2.0


def test_camera1_heading_rejects_bad_counts():
    with pytest.raises(ValueError, match="minimum <= samples"):
        Camera1Heading(samples=3, minimum=5)


# ----------------------------------------------------------------------------------
# step 2: a limit cycle, or not


@pytest.mark.parametrize("name", ["paper_ib.toml", "paper_ib_sign.toml"])
def test_step2_limit_cycle_of_the_printed_law_only(name):
    sc = load_scenario(SIMS / name).with_overrides(sensor__noise=0.0)
    res = simulate(sc)
    last = (res.t[:-1] >= res.t[-1] - 1.0) & (res.phase == Phase.ORIENTATION)
    v = res.u[last, 0]
    if sc.ib.settle_layer == 0:
        # v = k_v sign(s1) at 10 Hz: full speed, reversing, every step of the last s.
        assert np.all(np.abs(v) == pytest.approx(sc.ib.k_v))
        assert sign_changes(v) >= 0.8 * (v.size - 1)
    else:
        # Settled: the commands are a small fraction of k_v. Measured: |v| < 2 mm/s.
        assert np.abs(v).max() < 0.1 * sc.ib.k_v
    # Both are noise-free runs within the tolerances over the last second.
    assert res.summary["converged"], res.summary["envelope_position_m"]
