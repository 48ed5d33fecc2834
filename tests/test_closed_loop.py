"""Closed-loop properties of both schemes: the issue's acceptance criteria.

Every bound below was measured on the code it tests (numbers in the comments) and is
justified from the design where the design gives one. A criterion that the code does
not meet is kept at the issue's tolerance and marked ``xfail(strict=True)`` with the
measured numbers, so that ``pytest -ra`` shows the gap and the test fails (XPASS) on
the day the gap closes.
"""

from __future__ import annotations

import functools
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from tt1d_ctrl.control.references import path_reference
from tt1d_ctrl.control.sliding_mode import Phase
from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.geometry.tensor import sign_condition
from tt1d_ctrl.runtime.meter import TensorMeter
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import SimulationResult, simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"
IB = load_scenario(SIMS / "paper_ib.toml")
PB = load_scenario(SIMS / "paper_pb.toml")
PAPER = {"ib": IB, "pb": PB}

#: The issue's convergence tolerances on the true pose over the last second of a run
#: (the envelope, tt1d_ctrl.sim.metrics.envelope): (m, deg).
TOLERANCE = {"ib": (0.02, 1.0), "pb": (0.03, 2.0)}
IB_SIGN = load_scenario(SIMS / "paper_ib_sign.toml")
#: Seeds of the noisy Monte Carlo runs (bearing noise 0.2 deg, the files' default).
SEEDS = tuple(range(5))


@functools.cache
def run(sc: Scenario) -> SimulationResult:
    """One closed loop per distinct scenario (frozen, hence hashable): several tests
    look at the same runs. The results are shared, so tests must not modify them."""
    return simulate(sc)


def final_error(res: SimulationResult) -> tuple[float, float]:
    """Worst distance (m) and heading error (deg) of the true pose over the last 1 s.

    Computed here from the poses (not read from the summary), so that the summary's
    own envelope is checked too.
    """
    assert res.scenario.tolerances.window == 1.0
    last = res.t >= res.t[-1] - 1.0 - 1e-9
    x = res.x[last]
    heading = np.abs(wrap_angle(x[:, 2]))
    errors = float(np.hypot(x[:, 0], x[:, 1]).max()), math.degrees(heading.max())
    assert res.summary["envelope_position_m"] == pytest.approx(errors[0], abs=1e-12)
    return errors


def assert_converged(runs: dict[str, SimulationResult], scheme: str) -> None:
    pos_tol, deg_tol = TOLERANCE[scheme]
    errors = {name: final_error(res) for name, res in runs.items()}
    bad = {k: e for k, e in errors.items() if e[0] > pos_tol or e[1] > deg_tol}
    table = ", ".join(
        f"{k}: {e[0] * 100:.2f} cm {e[1]:.2f} deg" for k, e in errors.items()
    )
    assert not bad, f"not within {pos_tol * 100:g} cm and {deg_tol:g} deg: {table}"


# 1. The paper scenarios converge


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_paper_scenario_converges_noise_free(scheme):
    # Measured (envelope over the last second): IB 0.91 cm 0.30 deg; PB 0.05 cm
    # 0.003 deg (after the orientation step).
    res = run(PAPER[scheme].with_overrides(sensor__noise=0.0))
    assert_converged({"noise-free": res}, scheme)


#: Seeds of the Monte Carlo runs of the paper scenarios with bearing noise.
MC_SEEDS = tuple(range(100))
#: Share of those runs that must end within the issue's tolerance (see below).
MC_SHARE = {"ib": 0.95, "pb": 1.0}


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_paper_scenario_converges_with_bearing_noise(scheme):
    """With 0.2 deg bearing noise the precision is a random variable: the claim is
    checked over 100 seeded runs, by the envelope (worst distance and heading over
    the last second), as a share within the tolerance, a worst case and a median.

    Measured, seeds 0-99: IB 100 of 100 within 2 cm / 1 deg (median 1.04 cm, worst
    1.99 cm and 0.55 deg; held out, seeds 100-299: 199 of 200, worst 2.18 cm); PB
    (priors drawn with the seed) 100 of 100 within 3 cm / 2 deg (median 0.37 cm,
    worst 1.12 cm and 0.24 deg).

    The IB figures are those of the package's settling (sims/paper_ib.toml): camera
    1's heading from the tensor, a boundary layer on v, the forward distance in step
    2 and a median of three step-2 measurements. The paper's law as printed
    (sims/paper_ib_sign.toml) limit-cycles by k_v Ts = 1 cm at the 10 Hz actuation
    limit: 66 of 100 keep 2 cm / 1 deg over the last second (the last sample alone:
    98). The worst case allowed is the tolerance plus half that cycle, k_v Ts / 2.
    """
    sc = PAPER[scheme]
    assert sc.sensor.noise == pytest.approx(math.radians(0.2), rel=1e-12)
    pos_tol, deg_tol = TOLERANCE[scheme]
    errors = np.array([final_error(run(sc.with_overrides(seed=s))) for s in MC_SEEDS])
    within = (errors[:, 0] <= pos_tol) & (errors[:, 1] <= deg_tol)
    outside = {
        s: e.round(4).tolist()
        for s, e, ok in zip(MC_SEEDS, errors, within, strict=True)
        if not ok
    }
    assert within.mean() >= MC_SHARE[scheme], f"outside (m, deg): {outside}"
    assert np.all(errors[:, 1] <= deg_tol), errors[:, 1].max()
    worst = pos_tol + (sc.ib.k_v / sc.ib.rate / 2 if scheme == "ib" else 0.0)
    assert errors[:, 0].max() <= worst, errors[:, 0].max()
    # The typical run is well inside: median at most 60 % of the tolerance.
    assert np.median(errors[:, 0]) <= 0.6 * pos_tol


@pytest.mark.parametrize(
    ("scheme", "outliers", "share"), [("ib", 0.2, 0.85), ("pb", 0.3, 1.0)]
)
def test_paper_scenario_converges_with_outliers(scheme, outliers, share):
    """Wrong correspondences in every frame (a random current bearing), on top of the
    0.2 deg noise: RANSAC until a tensor is determined, then the triplets that tensor
    accepts (tt1d_ctrl.runtime.meter). No run may stop: a spurious "determined" RANSAC
    estimate near camera 1 or the target used to flip the sign of T121.

    Measured over the last second of each run (the envelope): IB with 20 % outliers,
    seeds 0-19, 18 of 20 within 2 cm / 1 deg (median 1.11 cm, worst 3.76 cm and
    1.08 deg; over seeds 100-159: 60 of 60); PB with 30 %, seeds 0-9, 10 of 10
    within 3 cm / 2 deg (worst 0.79 cm, 1.74 deg). Before the meter's degeneracy
    checks (final sample, the paper's law): IB 2 of 20 within (16 stopped), PB 8 of
    10 (worst 1.97 cm, 2.59 deg).
    """
    sc = PAPER[scheme].with_overrides(sensor__outlier_fraction=outliers)
    pos_tol, deg_tol = TOLERANCE[scheme]
    runs = [run(sc.with_overrides(seed=s)) for s in range(20 if scheme == "ib" else 10)]
    assert all(r.stopped is None for r in runs), [r.stopped for r in runs]
    errors = np.array([final_error(r) for r in runs])
    within = (errors[:, 0] <= pos_tol) & (errors[:, 1] <= deg_tol)
    assert within.mean() >= share, errors.round(4).tolist()


# 2. Other starting poses in front of the target

GRID = list(itertools.product([-0.8, -0.3, 0.3, 0.8], [-2.0, -1.2], [-30, 0, 30]))

# Noise-free IB failures of the paper's law as printed, measured (worst distance and
# heading error over the last second). They come in mirror
# pairs (x, phi) -> (-x, -phi). Every one satisfies the sign condition of theory §4 at
# the start; they fail because the heading sweeps through +-90 deg on the way, where
# T121 = ty1 cos(phi2) + tx2 sin(phi1) changes sign and the normalised outputs flip
# (T121 < 0 from 6-8 s on, where the run now stops with that message; for
# (-+0.8, -2, 0) min T121 = 0.11 at phi2 = -+87 deg and the commutation never
# happens). The cosine references shrink xi1 and xi2 in proportion, which keeps the
# target's bearing relative to the heading constant: an
# equiangular spiral whose heading sweep grows with the initial bearing (here
# |bearing| >= 21.8 deg fails, <= 21.5 deg converges). Neither phi1_hat = true phi1,
# decoupling "B" nor tau = 20 s repairs them.
_IB_GRID_MEASURED_FAILURES = {
    (-0.8, -2.0, 0): "2.59 cm, 0.08 deg (no commutation before tau)",
    # heading still above 1 deg at 13 s: law (9) at the paper's lambda_omega = 1/s
    (-0.3, -2.0, -30): "1.84 cm, 1.16 deg (envelope: heading decay too slow)",
    (-0.3, -1.2, 0): "0.85 cm, 1.22 deg (envelope: heading decay too slow)",
    (-0.8, -2.0, 30): "stopped at 7.5 s: T121 changed sign (30.8 cm away)",
    (-0.8, -1.2, 0): "stopped at 6.3 s: T121 changed sign (11.0 cm away)",
    (-0.8, -1.2, 30): "stopped at 6.0 s: T121 changed sign (42.6 cm away)",
    (-0.3, -2.0, 30): "stopped at 7.8 s: T121 changed sign (17.0 cm away)",
    (-0.3, -1.2, 30): "stopped at 6.8 s: T121 changed sign (25.4 cm away)",
}
IB_SIGN_GRID_FAILURES = _IB_GRID_MEASURED_FAILURES | {
    (-x, y, -p): why for (x, y, p), why in _IB_GRID_MEASURED_FAILURES.items()
}
#: With the package's settling (sims/paper_ib.toml) the two starts that did not
#: commute before tau converge; the spiral through T121 = 0 remains (the basin issue).
IB_GRID_FAILURES = {
    pose: why for pose, why in IB_SIGN_GRID_FAILURES.items() if "T121" in why
}


def _grid_params(failures: dict[tuple[float, float, int], str]) -> list:
    params = []
    for pose in GRID:
        marks = ()
        if pose in failures:
            reason = f"start {pose} (m, m, deg) ends {failures[pose]}"
            xfail = pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)
            marks = (xfail,)
        params.append(pytest.param(pose, marks=marks, id="x{}_y{}_phi{}".format(*pose)))
    return params


def _in_front(x: float, y: float, phi: float) -> bool:
    """The sign condition of theory §4 at the start (camera 1 = start view).

    ``ty1 cos phi2 > 0``.
    """
    return sign_condition((x, y, phi), (x, y, phi)) > 0


@pytest.mark.parametrize("pose", _grid_params(IB_SIGN_GRID_FAILURES))
def test_ib_paper_law_converges_from_grid_of_starts(pose):
    # The paper's law as printed (sims/paper_ib_sign.toml), noise-free.
    x, y, phi_deg = pose
    x0 = (x, y, math.radians(phi_deg))
    assert _in_front(*x0)
    res = run(IB_SIGN.with_overrides(sensor__noise=0.0, robot__x0=x0))
    assert_converged({str(pose): res}, "ib")


@pytest.mark.parametrize("pose", _grid_params(IB_GRID_FAILURES))
def test_ib_converges_from_grid_of_starts(pose):
    # The package's settling (sims/paper_ib.toml), noise-free: the starts that did
    # not commute before tau, and the slow heading decay, are repaired; the spiral
    # through T121 = 0 (10 starts) is not.
    x, y, phi_deg = pose
    x0 = (x, y, math.radians(phi_deg))
    res = run(IB.with_overrides(sensor__noise=0.0, robot__x0=x0))
    assert_converged({str(pose): res}, "ib")


@pytest.mark.parametrize("pose", _grid_params({}))
def test_ib_with_alignment_converges_from_grid_of_starts(pose):
    # The extension of tt1d_ctrl.control.alignment (turn towards the target, from the
    # first determined tensor and odometry, before law (7)) removes the equiangular
    # spiral that makes the paper's law fail from half of this grid (see above).
    # Measured, noise-free: all 24 converge, at most 1.42 cm and 0.44 deg; the loop
    # closes by
    # 1.5 s. (With 0.2 deg noise 20 of 24 meet 2 cm / 1 deg; the worst ends 6.3 cm.)
    x, y, phi_deg = pose
    x0 = (x, y, math.radians(phi_deg))
    res = run(IB.with_overrides(sensor__noise=0.0, robot__x0=x0, ib__align=True))
    assert res.stopped is None
    assert_converged({str(pose): res}, "ib")
    # The bearing measured (pose recovery + odometry) when the turn starts, against
    # the true bearing of the target from that pose (noise-free: within 0.3 deg).
    turning = np.flatnonzero(res.phase == Phase.ALIGN)
    if turning.size:  # starts already facing the target within 1 deg do not turn
        pose = res.x[turning[0]]
        true = math.degrees(bearings(pose, np.zeros((1, 2)))[0])
        assert abs(res.events["target_bearing_deg"] - true) < 1.0


@pytest.mark.parametrize("pose", _grid_params({}))
def test_pb_converges_from_grid_of_starts(pose):
    # Measured: all 24 converge, at most 0.38 cm and 1.78 deg (the heading, the zero
    # dynamics, ends worst from the starts with the largest |x0| / y0^2).
    x, y, phi_deg = pose
    x0 = (x, y, math.radians(phi_deg))
    assert _in_front(*x0)
    res = run(PB.with_overrides(sensor__noise=0.0, robot__x0=x0))
    assert_converged({str(pose): res}, "pb")


# 3. IB: the sliding surfaces are reached; commutation and second step

IB_RUNS = {"noise-free": {"sensor__noise": 0.0}} | {
    f"seed {s}": {"seed": s} for s in SEEDS
}


@pytest.mark.parametrize("name", IB_RUNS)
def test_ib_sliding_surfaces_reached_in_first_step(name):
    res = run(IB.with_overrides(**IB_RUNS[name]))
    p = IB.ib
    dt = 1.0 / p.rate
    phase = res.phase
    # The phases follow each other in order and all four occur.
    assert np.all(np.diff(phase) >= 0)
    assert set(phase.tolist()) == {
        Phase.BOOTSTRAP,
        Phase.REACHING,
        Phase.BOUNDED,
        Phase.ORIENTATION,
    }
    reaching = np.flatnonzero(phase == Phase.REACHING)
    last = reaching[-1]
    assert phase[last + 1] == Phase.BOUNDED
    # A sampled sign law keeps s in a quasi-sliding band of about kappa Ts per step
    # (kappa Ts = 0.01 here). At the end of the first step, the last step of law (7)
    # before the commutation, |s| <= 2 kappa Ts. Measured: noise-free (0.0071, 0.0020);
    # seeds 0-4 at most (0.0104, 0.0077); seeds 0-19 at most (0.0120, 0.0101).
    band = np.asarray(p.kappa) * dt
    assert np.all(np.abs(res.s[last]) <= 2 * band), res.s[last]
    # s . ds/dt < 0 on most steps of law (7), leaving out the first 5 steps (0.5 s)
    # after the references start (at s = 0). Measured share per surface: noise-free
    # (0.91, 0.99); seeds 0-19 at least 0.76.
    k = reaching[5:-1]
    share = np.mean(res.s[k] * (res.s[k + 1] - res.s[k]) < 0, axis=0)
    assert np.all(share >= (0.85 if name == "noise-free" else 0.7)), share
    if name == "noise-free":
        # Measured max |s| over the whole of law (7): (0.0155, 0.0224).
        assert np.all(np.abs(res.s[reaching]).max(axis=0) <= 3 * band)


@pytest.mark.parametrize("name", IB_RUNS)
def test_ib_commutes_before_tau_and_starts_step_two_at_tau(name):
    res = run(IB.with_overrides(**IB_RUNS[name]))
    tau, dt = IB.ib.tau, 1.0 / IB.ib.rate
    summary = res.summary
    t = res.t[:-1]
    # Measured commutation at 8.6-8.8 s, tau = 9.4 s.
    switch = summary["switch_time_s"]
    assert switch is not None
    assert summary["loop_closed_s"] < switch < tau
    assert switch == pytest.approx(t[np.argmax(res.phase == Phase.BOUNDED)], abs=1e-12)
    # Step 2 starts at the first control instant at or after tau (here exactly tau).
    step2 = summary["step2_start_s"]
    assert step2 == pytest.approx(
        t[np.argmax(res.phase == Phase.ORIENTATION)], abs=1e-12
    )
    assert tau - 1e-9 <= step2 < tau + dt
    np.testing.assert_allclose(step2, tau, rtol=0, atol=1e-9)


# 4. PB: the tracking error decays like (1 - k Ts)^k

# Camera 1 a distinct, known view, and a prior 28 cm from the true start with a prior
# covariance that admits it: the first (exact, analytic) measurement moves the
# estimate to within 1 mm of the truth while the reference, started from the prior,
# stays put. That creates an initial tracking error of the *estimated* state. With the
# paper's start (camera 1 = start view, prior = start) the reference starts at the
# estimate and the error starts at 0, so there is no decay to see (next test).
#: Law (13) as the paper analyses it: from the true start (the prior is the start,
#: camera 1 known), its gains k = 0.4 1/s (k Ts = 0.2) and no orientation step.
PB_LAW = PB.with_overrides(
    pb__prior_error="none",
    pb__camera1_state="known",
    pb__k=(0.4, 0.4),
    pb__orientation_gain=0.0,
    pb__tau=40.0,
)

PB_DECAY = PB_LAW.with_overrides(
    sensor__mode="analytic",
    sensor__noise=0.0,
    scene__camera1="pose",
    scene__camera1_pose=(0.5, -2.5, 0.0),
    pb__prior_pose=(-0.4, -1.6, 0.0),
    pb__prior_sigma=(0.5, 0.5, 0.1),
)


def test_pb_tracking_error_decays_at_designed_rate():
    # theory §7: law (13) applied to the Euler model (2) gives
    # xi_{k+1} = (1 - k Ts) xi_k + d_k exactly, d_k = x_d,k + Ts x_d'(t_k) - x_d,k+1
    # being the reference's own Euler defect (|d_k| <= 0.62 mm here). The filter
    # predicts with (2) and its updates correct the exact-flow plant's departure from
    # (2), so the recursion holds up to that mismatch. Over steps 1-9 |xi| falls from
    # 0.23 to 0.04 m, far above d_k. Measured: least-squares ratio 0.8069; per step
    # 0.806-0.814 (1 - k Ts = 0.8).
    sc = PB_DECAY
    ratio = 1.0 - sc.pb.k[0] * sc.pb.Ts
    assert sc.pb.k[0] == sc.pb.k[1]
    xi = run(sc).s
    assert np.linalg.norm(xi[1]) > 0.2
    a, b = 1, 9
    fit = np.sum(xi[a + 1 : b + 1] * xi[a:b]) / np.sum(xi[a:b] * xi[a:b])
    np.testing.assert_allclose(fit, ratio, rtol=0, atol=0.015)
    norms = np.linalg.norm(xi, axis=1)
    np.testing.assert_allclose(
        norms[a + 1 : b + 1] / norms[a:b], ratio, rtol=0, atol=0.02
    )


@pytest.mark.parametrize("feedforward", ["increment", "derivative"])
def test_pb_paper_tracking_error_is_the_forced_response_of_the_reference_defect(
    feedforward,
):
    # In the paper scenario the error starts at 0. With the paper's feed-forward (the
    # reference's derivative) it is the response of xi_{k+1} = (1 - k Ts) xi_k + d_k
    # to the reference defect d_k = x_d,k + Ts x_d',k - x_d,k+1 (steady state about
    # d / (k Ts)); feeding forward the increment over Ts (the default) makes d_k = 0.
    # What remains in both is the Euler-vs-exact-flow mismatch over one 0.5 s step
    # (~ Ts^2 / 2 |v omega|, plus the filter's corrections): measured 0.33 mm.
    sc = PB_LAW.with_overrides(
        sensor__mode="analytic",
        sensor__noise=0.0,
        pb__feedforward=feedforward,
        pb__measurement_noise="fixed",  # no estimate to take R from in analytic mode
        pb__measurement_sigma=0.01,
    )
    res = run(sc)
    p, xi = sc.pb, res.s
    t = res.t[:-1]
    ref = [path_reference(tk, res.refs[0], p.tau, p.path_exponent) for tk in t]
    xd = np.array([r for r, _ in ref])
    xd_rate = np.array([r for _, r in ref])
    np.testing.assert_allclose(xd, res.refs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(xi[0], 0.0, rtol=0, atol=1e-12)
    if feedforward == "derivative":
        d = xd[:-1] + p.Ts * xd_rate[:-1] - xd[1:]
        assert np.abs(d).max() > 2e-4  # the defect is real, not round-off
    else:
        d = 0.0
    residual = xi[1:] - (1.0 - np.asarray(p.k) * p.Ts) * xi[:-1] - d
    assert np.abs(residual).max() <= 0.5e-3


def test_pb_increment_feedforward_halves_the_tracking_error():
    # Measured max |xi|: 2.3 mm (increment) against 5.1 mm (derivative).
    base = PB_LAW.with_overrides(sensor__mode="analytic", sensor__noise=0.0)
    inc = run(base.with_overrides(pb__feedforward="increment"))
    der = run(base.with_overrides(pb__feedforward="derivative"))
    e_inc = np.linalg.norm(inc.s, axis=1).max()
    e_der = np.linalg.norm(der.s, axis=1).max()
    assert e_inc < 0.6 * e_der


# 5. EKF consistency in the loop

NEES_SEEDS = tuple(range(20))


def test_pb_filter_nees_noise_free_is_small():
    # Without bearing noise the only model error is the exact flow's departure from
    # (2), below 1 mm a step, against a process noise of 5 mm a step: the filter's
    # covariance must bound the error with room to spare. Measured max NEES 0.019
    # (a consistent filter would average 3).
    res = run(PB_LAW.with_overrides(sensor__noise=0.0))
    assert np.nanmax(res.nees) <= 0.1


def test_pb_filter_is_consistent_while_tracking():
    # The paper scenario's filter takes R from the tensor estimate's own residuals
    # (pb.measurement_noise = "estimated"), so it should be consistent: NEES ~ chi2(3).
    # For S independent runs the mean NEES at one step is chi2(3 S) / S; with S = 20
    # its 99 % band is [1.78, 4.60]. Over the tracking phase (steps 5-70: moving, the
    # tensor determined) measured: grand mean 2.42, 89 % of the steps inside the band
    # (priors drawn from prior_sigma, camera 1 in the state; the 50-seed version of
    # this check is tests/test_pb_prior.py). Not asserted: steps 0-4 (before the
    # tensor is determined the filter only predicts from its prior) and from step 71
    # on, where the robot stands at the target, the tensor is undetermined there
    # (theory §8) and the filter only predicts and grows conservative.
    nees = np.array([run(PB.with_overrides(seed=s)).nees for s in NEES_SEEDS])
    tracking = nees[:, 5:71]
    assert np.isfinite(tracking).all()
    s = len(NEES_SEEDS)
    low, high = chi2.ppf([0.005, 0.995], 3 * s) / s
    per_step = tracking.mean(axis=0)
    inside = np.mean((per_step >= low) & (per_step <= high))
    assert inside >= 0.85
    assert low <= tracking.mean() <= high  # about 3, the consistent value


def test_pb_fixed_r_filter_is_inconsistent_the_way_it_is_documented():
    # With a fixed R = 0.01^2 I the filter is overconfident just after the tensor is
    # determined (short baseline: error std of T122 / T121 ~0.02 > 0.01) and very
    # conservative later (std ~0.002 << 0.01): measured mean NEES 3.7 over steps
    # 5-20 and 0.19 after. This is why the scenario estimates R.
    fixed = PB_LAW.with_overrides(
        pb__measurement_noise="fixed", pb__measurement_sigma=0.01
    )
    nees = np.array([run(fixed.with_overrides(seed=s)).nees for s in NEES_SEEDS[:10]])
    assert np.nanmean(nees[:, 25:71]) < 1.0


# 6. Chattering: sign against the boundary layer at 10 Hz


def test_ib_sign_law_chatters_more_than_boundary_layer():
    # The sign law reverses omega at full amplitude (+-k_omega in law (8), a jump of
    # 2 k_omega = 0.6 rad/s each time); inside the boundary layer the saturation law
    # scales every reversal by |s| / width < 1 and reverses less often. Measured means
    # over seeds 0-4 (0.2 deg noise): omega sign changes 2.50 against 1.27 per s
    # (x1.97), omega total variation 29.8 against 9.9 rad/s (x3.0); noise-free 2.71
    # against 0.14 per s and 30.1 against 3.9 rad/s.
    def mean_chattering(switching: str) -> tuple[float, float]:
        figures = [
            run(IB.with_overrides(seed=s, ib__switching=switching)).summary[
                "chattering"
            ]
            for s in SEEDS
        ]
        return (
            float(np.mean([f["omega_sign_changes_per_s"] for f in figures])),
            float(np.mean([f["omega_total_variation_radps"] for f in figures])),
        )

    assert IB.ib.rate == 10.0 and IB.robot.actuation_rate == 10.0
    sign_changes, sign_tv = mean_chattering("sign")
    sat_changes, sat_tv = mean_chattering("saturation")
    assert sign_changes >= 1.5 * sat_changes
    assert sign_tv >= 2.0 * sat_tv


# 7. Ground truth never enters the controller


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_estimated_mode_never_computes_the_true_tensor(scheme, monkeypatch):
    # The only way from the true pose to a tensor, other than through bearings, is the
    # analytic mode's exact tensor (ground truth, for analysis). Make it explode: the
    # estimated mode must not notice, and must give the same run.
    sc = PAPER[scheme].with_overrides(seed=1)
    reference = run(sc)

    def forbidden(self, T):
        raise AssertionError("ground truth tensor evaluated in the estimated mode")

    monkeypatch.setattr(TensorMeter, "exact", forbidden)
    res = simulate(sc)
    np.testing.assert_array_equal(res.u, reference.u)
    with pytest.raises(AssertionError, match="ground truth"):
        simulate(sc.with_overrides(sensor__mode="analytic"))


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_landmark_heights_change_nothing(scheme, rng):
    # Bearings are planar: the landmarks' heights must not reach the sensor's output,
    # the estimate or the controller. Same landmarks, heights redrawn at random.
    sc = PAPER[scheme].with_overrides(seed=2)
    points = sc.scene.landmarks()
    moved = points.copy()
    moved[:, 2] = rng.uniform(-10.0, 10.0, points.shape[0])
    a = simulate(sc.with_overrides(scene__points=tuple(map(tuple, points))))
    b = simulate(sc.with_overrides(scene__points=tuple(map(tuple, moved))))
    for name in ("x", "u", "N", "s", "outputs"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_pb_belief_before_first_measurement_ignores_true_start(rng):
    # The filter starts from the stated prior and, until the tensor is determined
    # (camera 2 still at camera 1), only predicts with the commands it sent. So moving
    # the true start while keeping the prior must leave the estimates and commands of
    # those first steps bit for bit unchanged, and change them once bearings count.
    prior = PB.robot.x0
    sc = PB.with_overrides(pb__prior_pose=prior)
    shift = np.array([*rng.uniform(-0.1, 0.1, 2), math.radians(rng.uniform(-5, 5))])
    a = run(sc)
    b = run(sc.with_overrides(robot__x0=tuple((np.array(prior) + shift).tolist())))
    k0 = min(np.argmax(a.determined), np.argmax(b.determined))
    assert k0 >= 1
    np.testing.assert_array_equal(a.x_hat[0], prior)
    np.testing.assert_array_equal(b.x_hat[0], prior)
    np.testing.assert_array_equal(a.x_hat[:k0], b.x_hat[:k0])
    np.testing.assert_array_equal(a.u[:k0], b.u[:k0])
    assert not np.array_equal(a.x[k0], b.x[k0])
    assert not np.array_equal(a.x_hat[k0], b.x_hat[k0])


# 8. Actuation limit


def test_actuation_rate_limits_executed_command():
    # Control at 50 Hz, actuators at 10 Hz: the executed command may change only every
    # fifth control step (0.1 s). Measured: 135 changes in 700 steps, all at multiples
    # of 5. With 50 Hz actuators the same check must fail (666 changes, 1-step gaps).
    sc = IB.with_overrides(ib__rate=50.0, robot__actuation_rate=10.0)
    res = run(sc)

    def change_steps(u):
        return np.flatnonzero(np.any(np.diff(u, axis=0) != 0, axis=1)) + 1

    steps = change_steps(res.u)
    assert steps.size > 50  # the command does change
    assert np.all(steps % 5 == 0)
    assert np.all(np.diff(res.t[steps]) >= 0.1 - 1e-9)
    assert steps.size <= sc.duration * sc.robot.actuation_rate
    fast = run(sc.with_overrides(robot__actuation_rate=50.0))
    assert np.diff(change_steps(fast.u)).min() == 1
