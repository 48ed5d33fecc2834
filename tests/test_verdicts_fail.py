"""Every verdict of a report fails for the reason it exists.

For each verdict, a run (or a record) built to break the property it checks, next
to the paper run where it holds. A derived fact (``kind = "fact"``) is shown to
report a broken derivation. The paper runs passing every verdict are in
tests/test_analysis.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tt1d_ctrl.analysis.chattering import ranking_verdict
from tt1d_ctrl.analysis.counterexamples import run_counterexample
from tt1d_ctrl.analysis.observability import (
    observability_along,
    singular_cases,
    singular_cases_verdict,
    trajectory_verdict,
)
from tt1d_ctrl.analysis.regulation import regulation_verdict
from tt1d_ctrl.analysis.stability_ib import ib_stability
from tt1d_ctrl.analysis.stability_pb import pb_stability
from tt1d_ctrl.analysis.verdicts import estimation_verdict
from tt1d_ctrl.sim.run_record import RunRecord
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

SIMS = Path(__file__).resolve().parent.parent / "sims"


def record(name: str, **overrides) -> RunRecord:
    sc = load_scenario(SIMS / f"{name}.toml").with_overrides(**overrides)
    return RunRecord.from_result(simulate(sc), name=name)


def verdict(verdicts, key):
    return next(v for v in verdicts if v.key == key)


@pytest.fixture(scope="module")
def ib():
    return record("paper_ib")


@pytest.fixture(scope="module")
def pb():
    return record("paper_pb")


# ----------------------------------------------------------------------------------
# both schemes


def test_regulation_fails_for_a_run_stopped_short(ib):
    assert regulation_verdict(ib).passed
    short = record("paper_ib", duration=8.0)  # the robot is still on its way
    v = regulation_verdict(short)
    assert not v.passed and v.numbers["envelope_position_cm"] > 2.0


def test_regulation_is_not_established_by_a_run_shorter_than_its_window():
    # From the target itself, 0.2 s: the bootstrap drives off at 0.1 m/s, 2 cm
    # away at the end, within the 3 cm tolerance; but 0.2 s is no last second. It
    # passed, and the summary said converged.
    rec = record("paper_ib", duration=0.2, robot__x0=(0.0, 0.0, 0.0))
    v = regulation_verdict(rec)
    assert v.numbers["envelope_position_cm"] < 3.0 and not v.passed
    assert "shorter than the 1 s window" in v.detail
    assert rec.summary["converged"] is False


def test_regulation_fails_for_a_limit_cycle_whatever_its_last_sample():
    # The printed law, seed 0: its last sample is 1.01 cm from the target, but over
    # the last second its limit cycle reaches 2.62 cm.
    rec = record("paper_ib_sign", seed=0)
    v = regulation_verdict(rec)
    assert v.numbers["position_error_cm"] < 2.0 < v.numbers["envelope_position_cm"]
    assert not v.passed


# ----------------------------------------------------------------------------------
# image-based


def test_commutation_fails_when_it_is_disabled(ib):
    assert verdict(ib_stability(ib)[0], "ib.commutation").passed
    rec = record("paper_ib", ib__switch_det=0.0)
    v = verdict(ib_stability(rec)[0], "ib.commutation")
    assert not v.passed and "disabled" in v.detail
    # Law (7) ran on to a true |det D| well below the default threshold (0.02).
    assert v.numbers["min_true_abs_det_law7"] < 0.005


def test_reaching_and_lyapunov_fail_with_the_printed_decoupling_matrix(ib):
    good = ib_stability(ib)[0]
    assert verdict(good, "ib.reaching").passed and verdict(good, "ib.lyapunov").passed
    rec = record(
        "paper_ib",
        ib__decoupling="paper",
        ib__phi1_source="given",
        ib__phi1=math.radians(-35.0),
    )
    bad = ib_stability(rec)[0]
    assert not verdict(bad, "ib.reaching").passed
    assert not verdict(bad, "ib.lyapunov").passed


def test_orientation_decay_fails_when_the_actuator_cannot_follow_law_9(ib):
    assert verdict(ib_stability(ib)[0], "ib.orientation_decay").passed
    # omega saturated at 0.05 rad/s: the heading decays linearly, not at lambda.
    rec = record("paper_ib", robot__omega_max=0.05, duration=20.0)
    v = verdict(ib_stability(rec)[0], "ib.orientation_decay")
    assert not v.passed
    assert v.numbers["measured_rate_per_s"] < 0.75 * v.numbers["design_rate_per_s"]


def test_chattering_ranking_fails_when_sign_is_not_the_worst():
    rows = [
        {"variant": name, "rate_hz": 10.0, "noise_deg": 0.2, **figures}
        for name, figures in (
            ("sign", {"omega_total_variation_radps": 1.0, "omega_hf_share": 0.5}),
            ("saturation", {"omega_total_variation_radps": 2.0, "omega_hf_share": 0.1}),
        )
    ]
    assert not ranking_verdict(rows).passed
    rows[1]["omega_total_variation_radps"] = 0.5
    assert ranking_verdict(rows).passed
    assert not ranking_verdict([]).passed  # nothing compared: no claim


def test_counterexample_e2_fails_where_the_erratum_is_harmless():
    # theory E2: with camera 1 heading straight at the target (phi1 = 0) the
    # printed and the corrected D21 coincide, so the printed one does not fail.
    rec = record("paper_ib", robot__x0=(0.0, -1.35, 0.0))
    v = run_counterexample(rec)[0]
    assert v.key == "counterexample.E2" and not v.passed
    assert v.numbers["position_error_cm"] < 2.0  # the "printed" run converges
    assert v.detail.startswith("Not reproduced from this scenario")  # says why


# ----------------------------------------------------------------------------------
# position-based


def test_error_dynamics_fail_with_a_wrong_camera_offset(pb):
    assert verdict(pb_stability(pb)[0], "pb.error_dynamics").passed
    # The controller assumes ell = 0.18 m, the robot has 0.1 m: one channel's
    # realised pole is 1 - k Ts ell / ell_model = 0.889 instead of 1 - k Ts = 0.8
    # (k Ts = 0.2, theory §7).
    rec = record("paper_pb", robot__ell_error=0.08)
    v = verdict(pb_stability(rec)[0], "pb.error_dynamics")
    assert not v.passed
    kTs = v.numbers["kTs_1"]
    assert v.numbers["pole_1"] == pytest.approx(1 - kTs)
    ratios = sorted([v.numbers["measured_ratio_1"], v.numbers["measured_ratio_2"]])
    assert ratios[1] == pytest.approx(1 - kTs * 0.1 / 0.18, abs=0.02)


def test_zero_dynamics_fail_with_the_camera_behind_the_axle(pb):
    assert verdict(pb_stability(pb)[0], "pb.zero_dynamics").passed
    # ell < 0: the eigenvalue 1 - Ts V / ell exceeds 1 while the reference moves.
    rec = record("paper_pb", robot__ell=-0.1)
    v = verdict(pb_stability(rec)[0], "pb.zero_dynamics")
    assert not v.passed and v.numbers["eigenvalue_max"] > 1.0


def test_estimation_fails_when_the_filter_trusts_its_measurements_too_much(pb):
    assert estimation_verdict(pb)[0].passed
    # R = (1e-5)^2 I, fixed: 1e4 times smaller in variance than the estimate's own
    # covariance (normalised elements, ~1e-3).
    rec = record("paper_pb", pb__measurement_noise="fixed", pb__measurement_sigma=1e-5)
    v = estimation_verdict(rec)[0]
    assert not v.passed and v.numbers["mean_nees"] > v.numbers["mean_nees_band_high"]


@pytest.mark.parametrize(
    ("camera1", "why"),
    [
        ((-1.0, -2.0, math.pi / 2), "rank"),  # cos phi1 = 0: rank 2 at rest
        ((-1.0, 0.0, 0.3), "conditioning"),  # y1 = 0: rank restored only by motion
    ],
)
def test_observability_fails_with_camera_1_on_a_singular_set(pb, camera1, why):
    assert trajectory_verdict(pb, observability_along(pb)).passed
    # det H_n = -ty1 y1 cos phi1 / T121^4 vanishes for every camera 2 (theory §6);
    # the motion terms of F restore rank 3 while the robot moves, weakly.
    rec = record("paper_pb", scene__camera1="pose", scene__camera1_pose=camera1)
    v = trajectory_verdict(rec, observability_along(rec))
    assert not v.passed
    if why == "rank":
        assert v.numbers["min_rank"] == 2
    else:  # measured: condition number 1e5 (it depends on the run); paper run 4.1
        assert v.numbers["min_rank"] == 3 and v.numbers["max_cond"] > 1e3


def test_singular_cases_is_a_fact_that_reports_a_wrong_rank():
    rows = singular_cases(0.5, 0.1)
    v = singular_cases_verdict(rows, 0.5, 0.1)
    assert v.passed and v.kind == "fact" and v.label == "FACT"
    rows[1] = {**rows[1], "ok": False}  # as a wrong generated Jacobian would give
    v = singular_cases_verdict(rows, 0.5, 0.1)
    assert not v.passed and v.label == "FAIL"
    assert v.numbers["mismatches"] == [rows[1]["name"]]


def test_counterexample_e11_fails_on_a_saturated_plant(pb):
    assert run_counterexample(pb)[0].passed
    # With v limited to 0.1 mm/s the linear analysis no longer describes the plant:
    # in one axis the error cannot grow by 1.1 per step (measured ratio 0.94).
    rec = record("paper_pb", robot__v_max=1e-4, ib__bootstrap_v=0.0)
    v = run_counterexample(rec)[0]
    ratios = [v.numbers["measured_ratio_1"], v.numbers["measured_ratio_2"]]
    assert not v.passed and min(abs(r) for r in ratios) < 1.0
    assert v.detail.startswith("Not reproduced: with these gains")  # says why


def test_counterexamples_demonstrate_the_laws_errata_whatever_the_runs_options():
    # The audit's FAILs on good runs: under super-twisting the printed D21 also
    # converged, and an ell error rescaled law (13)'s gain below k Ts = 2; the
    # demonstrations now run the printed law (sign switching) with a correct ell.
    from tt1d_ctrl.analysis.counterexamples import run_counterexample

    for name, changes in (
        ("paper_ib", {"ib__switching": "super_twisting"}),
        ("paper_pb", {"robot__ell_error": 0.05}),
    ):
        v, _, _ = run_counterexample(record(name, **changes))
        assert v.passed, (name, v.numbers)


def test_zero_dynamics_name_the_heading_not_themselves_when_stable():
    # At 3 deg of bearing noise the heading ends beyond 2 deg through the estimate,
    # with stable zero dynamics: the verdict fails, and its text says so (it read as
    # unstable zero dynamics).
    rec = record("paper_pb", sensor__noise=math.radians(3.0))
    v = verdict(pb_stability(rec)[0], "pb.zero_dynamics")
    assert abs(v.numbers["eigenvalue_min"]) < 1 and abs(v.numbers["eigenvalue_max"]) < 1
    assert not v.passed and v.detail.startswith("The zero dynamics are stable")
