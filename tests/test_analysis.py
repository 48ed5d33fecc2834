"""Tests of the analysis: verdicts pass on the paper runs and fail where theory says.

The paper scenarios are simulated once per module. Tolerances are stated where used:
exact algebra 1e-12; measured decay rates against their design values within the
verdicts' own tolerances.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import control as ct
import numpy as np
import pytest

from tt1d_ctrl.analysis.chattering import command_spectrum, high_frequency_share
from tt1d_ctrl.analysis.observability import observability_rank, singular_cases
from tt1d_ctrl.analysis.stability_ib import ib_stability, robust_std
from tt1d_ctrl.analysis.stability_pb import (
    error_dynamics_verdict,
    pb_error_system,
    pb_step_experiment,
)
from tt1d_ctrl.analysis.verdicts import analyze, estimation_verdict
from tt1d_ctrl.campaigns.monte_carlo import (
    MonteCarloConfig,
    is_random,
    monte_carlo_verdict,
    noise_monte_carlo,
)
from tt1d_ctrl.functions import evaluate
from tt1d_ctrl.sim.run_record import RunRecord
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]


def run(name: str, **overrides) -> RunRecord:
    sc = load_scenario(ROOT / "sims" / f"{name}.toml")
    if overrides:
        sc = sc.with_overrides(**overrides)
    return RunRecord.from_result(simulate(sc), name=name)


@pytest.fixture(scope="module")
def ib():
    return analyze(run("paper_ib"))


@pytest.fixture(scope="module")
def pb():
    return analyze(run("paper_pb"))


# ----------------------------------------------------------------------------------
# the paper runs pass every verdict


def test_paper_ib_passes_every_verdict(ib):
    failed = {v.key: v.numbers for v in ib.verdicts if not v.passed}
    assert not failed, failed
    keys = {v.key for v in ib.verdicts}
    assert keys == {
        "run.regulation",
        "ib.reaching",
        "ib.lyapunov",
        "ib.commutation",
        "ib.orientation_decay",
        "chattering.ranking",
        "counterexample.E2",
    }


def test_paper_pb_passes_every_verdict(pb):
    failed = {v.key: v.numbers for v in pb.verdicts if not v.passed}
    assert not failed, failed
    keys = {v.key for v in pb.verdicts}
    assert keys == {
        "run.regulation",
        "pb.error_dynamics",
        "pb.zero_dynamics",
        "pb.estimation",
        "obs.trajectory",
        "obs.singular_cases",
        "counterexample.E11",
    }


def test_ib_second_step_decays_at_lambda_omega(ib):
    v = ib.verdict("ib.orientation_decay").numbers
    lam, dt = 2.0, 0.1  # sims/paper_ib.toml: lambda_omega, 1 / control_rate_hz
    # With the median of three measurements: the slowest root of z^2 - z + lam dt.
    z = (1 + math.sqrt(1 - 4 * lam * dt)) / 2
    assert v["design_rate_per_s"] == pytest.approx(-math.log(z) / dt)
    # The fit covers the decay until |N122| reaches the noise floor: about 1.2 s at
    # this rate, 12 samples (the paper's lambda_omega = 1 without the median: 20+).
    # The recursion's second root (0.28 a step) makes the first steps faster than
    # one exponential: measured r2 0.91 (0.98 without the median). 0.85 still
    # refuses a decay that is not exponential (a saturated omega decays linearly:
    # tests/test_verdicts_fail.py); the rate itself is the verdict's check.
    assert v["samples"] >= 10 and v["fit_r2"] > 0.85
    assert v["measured_rate_per_s"] == pytest.approx(v["design_rate_per_s"], rel=0.25)


def test_ib_commutes_near_the_target(ib):
    v = ib.verdict("ib.commutation").numbers
    assert v["switch_time_s"] < 9.4  # before tau
    assert v["abs_det_at_switch"] < v["threshold"]
    assert v["distance_to_target_at_switch_m"] < 0.05
    k_omega = load_scenario(ROOT / "sims" / "paper_ib.toml").ib.k_omega
    assert v["max_abs_omega_bounded_radps"] <= k_omega + 1e-12  # law (8) is bounded


def test_ib_surfaces_stay_near_the_band(ib):
    v = ib.verdict("ib.reaching").numbers
    # The noise of xi (0.2 deg bearings, 60 points) is a few 1e-3; the band is the
    # sampled law's kappa*dt = 0.01 plus 3 sigma. With camera 1's heading recovered
    # the surfaces hardly leave the band: their net change outside it is not positive.
    for i in (1, 2):
        assert 0 < v[f"sigma_xi_{i}"] < 0.01
        assert v[f"band_{i}"] == pytest.approx(0.01 + 3 * v[f"sigma_xi_{i}"])
        assert v[f"net_change_in_band_units_{i}"] <= 0


def test_pb_zero_dynamics_stable_while_moving(pb):
    v = pb.verdict("pb.zero_dynamics").numbers
    assert 0 < v["eigenvalue_min"] <= v["eigenvalue_max"] < 1
    assert v["eigenvalue_at_rest"] == pytest.approx(1.0, abs=1e-6)  # not driven
    # Linearisation: eigenvalue 1 - Ts V / ell, with V the reference speed.
    zd = pb.series["zero"]
    sc = pb.record.scenario
    refs = pb.record.get("refs")
    speed = np.hypot(*np.gradient(refs, sc.pb.Ts, axis=0).T)
    k = int(np.argmin(zd["eigenvalue"]))
    assert zd["eigenvalue"][k] == pytest.approx(
        1 - sc.pb.Ts * speed[k] / sc.robot.ell, abs=0.03
    )


def test_pb_estimation_is_not_overconfident(pb):
    v, bands = estimation_verdict(pb.record)
    assert v.passed
    assert v.numbers["mean_nees"] < v.numbers["mean_nees_band_high"]
    lo, hi = bands["nees_band"]
    assert lo == pytest.approx(0.2158, abs=1e-4) and hi == pytest.approx(
        9.348, abs=1e-3
    )


# ----------------------------------------------------------------------------------
# deliberately unstable configurations fail


def test_printed_d21_with_true_phi1_fails():
    rec = run(
        "paper_ib",
        ib__decoupling="paper",
        ib__phi1=math.radians(-35.0),
        ib__phi1_source="given",
    )
    a = analyze(rec, compare_variants=False, counterexample=False)
    assert not a.passed
    failed = {v.key for v in a.verdicts if not v.passed}
    assert {"run.regulation", "ib.reaching", "ib.lyapunov"} <= failed
    # theory E2: the printed sign ends 0.19-0.82 m from the target.
    assert 15 < a.verdict("run.regulation").numbers["position_error_cm"] < 85
    assert a.verdict("ib.lyapunov").numbers["net_change_in_V_band_units"] > 10


def test_ib_counterexample_reported_in_paper_analysis(ib):
    v = ib.verdict("counterexample.E2")
    assert v.passed  # the printed D21 fails, the corrected one converges
    assert v.numbers["position_error_cm"] > 15
    assert v.numbers["corrected_position_error_cm"] < 2


@pytest.mark.parametrize("kTs", [0.2, 1.0, 1.9])
def test_pb_error_dynamics_stable_gains(kTs):
    sc = load_scenario(ROOT / "sims" / "paper_pb.toml")
    k = np.full(2, kTs / sc.pb.Ts)
    poles = pb_error_system(k, sc.pb.Ts).poles()
    np.testing.assert_allclose(np.sort(poles.real), [1 - kTs] * 2, rtol=0, atol=1e-12)
    assert error_dynamics_verdict(sc, k).passed
    step = pb_step_experiment(sc, k)
    # The true plant (exact flow, not Euler) follows the eigenvalue to 0.02 a step.
    np.testing.assert_allclose(step["ratio"], 1 - kTs, rtol=0, atol=0.02)


@pytest.mark.parametrize("kTs", [2.0, 2.1, 3.0])
def test_pb_error_dynamics_unstable_gains_fail(kTs):
    sc = load_scenario(ROOT / "sims" / "paper_pb.toml")
    k = np.full(2, kTs / sc.pb.Ts)
    v = error_dynamics_verdict(sc, k)
    assert not v.passed
    assert v.numbers["max_abs_pole"] == pytest.approx(abs(1 - kTs), abs=1e-12)
    if kTs > 2:
        assert np.all(np.abs(pb_step_experiment(sc, k)["ratio"]) > 1)


def test_pb_counterexample_in_paper_analysis(pb):
    v = pb.verdict("counterexample.E11")
    assert v.passed  # k Ts = 2.1 is reported unstable
    assert v.numbers["pole_1"] == pytest.approx(-1.1, abs=1e-12)
    assert v.numbers["measured_ratio_1"] < -1


# ----------------------------------------------------------------------------------
# observability


def test_generated_observability_equals_control_obsv(rng):
    for _ in range(20):
        x = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)])
        u = rng.uniform(-0.5, 0.5, 2)
        c1 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-1, 1)])
        O_gen, _ = evaluate("observability", x, u, c1, 0.5, 0.1)
        _, F, _ = evaluate("discrete_model", x, u, 0.5, 0.1)
        _, H = evaluate("measurement", x, c1)
        np.testing.assert_allclose(ct.obsv(F, H), O_gen, rtol=1e-12, atol=1e-12)


def test_observability_drops_where_spec_says():
    rows = {r["name"]: r for r in singular_cases()}
    assert all(r["ok"] for r in rows.values()), rows
    assert rows["y1 = 0, stationary"]["rank"] == 2
    assert rows["ty1 = 0, stationary"]["rank"] == 2
    assert rows["ty1 = 0, stationary"]["rank_metric"] == 3
    assert rows["cos φ2 = 0, stationary"]["rank_metric"] == 2
    assert rows["cos φ2 = 0, moving v = 0.2 m/s"]["rank_metric"] == 3


def test_observability_drop_at_random_states(rng):
    """theory §6 as a property: stationary, y1 = 0 or cos phi1 = 0 gives rank 2, and
    moving camera 1 off that set restores rank 3."""
    for _ in range(20):
        x = np.array([*rng.uniform(-1.5, -0.2, 2), rng.uniform(-1, 1)])
        for c1, off in (
            (
                np.array([rng.uniform(-3, -0.5), 0.0, rng.uniform(0.2, 1.0)]),  # y1 = 0
                np.array([0.0, -1.0, 0.0]),
            ),
            (
                np.array([*rng.uniform(-3, -0.5, 2), math.pi / 2]),  # cos phi1 = 0
                np.array([0.0, 0.0, -0.5]),
            ),
        ):
            O_n, O_m = evaluate("observability", x, np.zeros(2), c1, 0.5, 0.1)
            assert observability_rank(O_n)[0] == 2
            assert observability_rank(O_m)[0] == 2
            O_n, O_m = evaluate("observability", x, np.zeros(2), c1 + off, 0.5, 0.1)
            assert observability_rank(O_n)[0] == 3
            assert observability_rank(O_m)[0] == 3


def test_paper_trajectory_is_observable(ib, pb):
    # The PB filter's model along the paper run; the IB scheme has no filter.
    v = pb.verdict("obs.trajectory").numbers
    assert v["min_rank"] == 3 and v["min_rank_metric"] == 3
    assert v["min_sigma_min"] > 0.1 and v["max_cond"] < 100
    # Generated O against central differences (1e-6 steps) of the model's values:
    # truncation ~h^2 = 1e-12 plus rounding ~eps/h = 2e-10 relative; measured 1.7e-10.
    # 1e-8 is 50 times that, far below any wrong term of a Jacobian (order 1).
    assert v["obsv_max_diff"] < 1e-8
    assert "obs.trajectory" not in {w.key for w in ib.verdicts}


# ----------------------------------------------------------------------------------
# chattering


def test_chattering_ranks_the_variants(ib):
    rows = ib.details["chattering"]["rows"]
    assert len(rows) == 12  # 3 variants x 2 rates x (scenario noise, noise-free)
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["rate_hz"], r["noise_deg"]), {})[r["variant"]] = r
    for g in groups.values():
        tv = {k: r["omega_total_variation_radps"] for k, r in g.items()}
        hf = {k: r["omega_hf_share"] for k, r in g.items()}
        assert tv["sign"] > tv["super_twisting"] > tv["saturation"], tv
        assert hf["sign"] > max(hf["saturation"], hf["super_twisting"]), hf
        # The discontinuous law switches v at almost every sample in step 2.
        assert (
            g["sign"]["v_total_variation_mps"]
            > 3 * g["saturation"]["v_total_variation_mps"]
        )
    # Its chattering frequency follows the control rate.
    s10 = groups[(10.0, 0.0)]["sign"]["v_sign_changes_per_s"]
    s50 = groups[(50.0, 0.0)]["sign"]["v_sign_changes_per_s"]
    assert s50 > 3 * s10


def test_high_frequency_share_of_known_signals():
    dt = 0.1
    t = np.arange(200) * dt
    assert high_frequency_share(np.ones(200), dt) == 0.0
    slow = np.sin(2 * np.pi * 0.25 * t)  # 0.25 Hz, held at 10 Hz
    assert high_frequency_share(slow, dt) < 0.01
    alternating = np.where(np.arange(200) % 2 == 0, 1.0, -1.0)  # 5 Hz square
    assert high_frequency_share(alternating, dt) > 0.99
    f, P = command_spectrum(slow, dt)
    assert f[np.argmax(P)] == pytest.approx(0.25, abs=0.05)


def test_robust_std_ignores_outliers(rng):
    a = rng.normal(0.0, 0.3, (2000, 2))
    a[:50] = 40.0  # 2.5% gross outliers
    np.testing.assert_allclose(robust_std(a), 0.3, rtol=0.1, atol=0)


def test_ib_stability_on_a_run_from_its_folder(tmp_path):
    """The analysis reads a run folder exactly as the fresh result."""
    from tt1d_ctrl.sim.outputs import write_run

    sc = load_scenario(ROOT / "sims" / "paper_ib.toml")
    res = simulate(sc)
    write_run(res, tmp_path)
    fresh = ib_stability(RunRecord.from_result(res))[0]
    loaded = ib_stability(RunRecord.from_folder(tmp_path))[0]
    for a, b in zip(fresh, loaded, strict=True):
        assert a.passed == b.passed
        for key, value in a.numbers.items():
            if isinstance(value, float):
                assert b.numbers[key] == pytest.approx(value, rel=1e-12, abs=1e-15)


# ----------------------------------------------------------------------------------
# the Monte Carlo over seeded noise draws


@pytest.fixture(scope="module")
def ib_draws():
    """20 seeded runs of the paper's law as printed (seeds 0-19), through the campaign.

    The printed law limit-cycles at the actuation limit, so some of its runs end
    outside the tolerances over their last second: both verdicts can be shown.
    """
    sc = load_scenario(ROOT / "sims" / "paper_ib_sign.toml")
    return sc, noise_monte_carlo(sc, 20)


def _oracle_envelopes(sc, seeds):
    """Worst |position| (cm) and |phi| (deg) over each run's last window, by hand."""
    out = []
    for seed in seeds:
        res = simulate(sc.with_overrides(seed=seed))
        last = res.t >= res.t[-1] - sc.tolerances.window - 1e-9
        x = res.x[last]
        phi = np.abs((x[:, 2] + np.pi) % (2 * np.pi) - np.pi)
        out.append((100 * np.hypot(x[:, 0], x[:, 1]).max(), np.degrees(phi.max())))
    return np.array(out)


def test_monte_carlo_verdict_against_independent_runs(ib_draws):
    sc, results = ib_draws
    v = monte_carlo_verdict(results, sc, MonteCarloConfig(runs=20, share=0.4))
    # Oracle: the same seeds simulated one by one here, the envelope of the true
    # poses over the last window against the scenario's tolerances. Runs are
    # deterministic, so the figures agree to 1e-12.
    e = _oracle_envelopes(sc, range(20))
    tol = (100 * sc.tolerances.position, math.degrees(sc.tolerances.orientation))
    within = (e[:, 0] <= tol[0]) & (e[:, 1] <= tol[1])
    n = v.numbers
    assert n["runs"] == 20 and n["seeds"] == [0, 19] and n["window_s"] == 1.0
    assert n["within"] == within.sum() and n["share"] == within.mean()
    assert n["envelope_position_cm"]["max"] == pytest.approx(e[:, 0].max(), abs=1e-9)
    assert n["envelope_position_cm"]["p50"] == pytest.approx(np.median(e[:, 0]))
    # The worst runs outside are listed, worst first (relative to the tolerances).
    excess = np.maximum(e[:, 0] / tol[0], e[:, 1] / tol[1])
    ranked = [int(k) for k in np.argsort(-excess) if not within[k]]
    assert [o["seed"] for o in n["outside"]] == ranked[: len(n["outside"])]
    assert len(n["outside"]) == min(5, len(ranked))
    # the text says how many ran outside, and that the list is cut when it is
    cut = f"({len(n['outside'])} worst listed)"
    assert f"{len(ranked)} of 20 runs end outside" in v.detail
    assert (cut in v.detail) is (len(ranked) > 5)
    worst = ranked[0]
    assert n["outside"][0]["envelope_position_cm"] == pytest.approx(e[worst, 0])
    # Measured (the printed law): 9 of 20 keep 2 cm and 1 deg over the last second.
    assert 0.4 <= within.mean() < 1.0
    assert v.passed is bool(within.mean() >= 0.4)


def test_monte_carlo_lists_a_stopped_run_before_those_that_ran_on(ib_draws):
    # The review: a stopped run was ranked by the envelope of the second before its
    # stop, and the text gave that envelope without saying it stopped. Here the
    # best run is made to have stopped (its row as a stop writes it).
    sc, results = ib_draws
    best = min(results, key=lambda r: r["envelope_position_m"])
    why = "stopped at t = 5.00 s: T121 changed sign"
    rows = [
        r | {"stopped": why, "converged": False} if r is best else r for r in results
    ]
    v = monte_carlo_verdict(rows, sc, MonteCarloConfig(runs=20, share=0.4))
    first = v.numbers["outside"][0]
    assert first["seed"] == best["seed"] and first["stopped"] == why
    assert f"the worst is seed {best['seed']} ({why})" in v.detail
    assert v.numbers["stopped"] == 1


def test_monte_carlo_verdict_fails_below_the_required_share(ib_draws):
    sc, results = ib_draws
    cfg = MonteCarloConfig(runs=20, share=0.95, scenario_path="sims/paper_ib_sign.toml")
    v = monte_carlo_verdict(results, sc, cfg)
    assert not v.passed  # the limit cycle of the printed law leaves runs outside
    worst = v.numbers["outside"][0]["seed"]
    rerun = (
        f"tt1d simulate sims/paper_ib_sign.toml --seed {worst} "
        f"--out runs/paper_ib_sign_seed{worst}"  # each rerun its own folder
    )
    assert v.numbers["outside"][0]["rerun"] == rerun
    assert f"seed {worst}" in v.detail and rerun in v.detail
    # A failed run (an error) counts as outside and is listed first.
    broken = [*results[:3], {**results[3], "error": "RuntimeError: x", "converged": 0}]
    v = monte_carlo_verdict(broken, sc, MonteCarloConfig(runs=4, share=0.5))
    assert v.numbers["errors"] == 1 and v.numbers["outside"][0]["seed"] == 3
    # A stopped run counts as outside, but its "last second" (before the stop) is
    # not a precision: the percentiles are of the runs that ran to their end.
    halted = {**results[2], "stopped": "stopped at t = 2.00 s: x", "converged": False}
    halted["envelope_position_m"] = 9.0
    v = monte_carlo_verdict([*results[:2], halted], sc, MonteCarloConfig(runs=3))
    assert v.numbers["stopped"] == 1 and v.numbers["envelope_position_cm"]["max"] < 900


def test_monte_carlo_skipped_without_randomness():
    rec = run("paper_ib", sensor__noise=0.0)
    cfg = MonteCarloConfig(runs=3)
    a = analyze(rec, compare_variants=False, counterexample=False, monte_carlo=cfg)
    assert "run.monte_carlo" not in {v.key for v in a.verdicts}


@pytest.mark.parametrize(
    ("kw", "says"),
    [
        ({"runs": 0}, "runs must be >= 1"),
        ({"share": 0.0}, "share must be in (0, 1]"),
        ({"share": 1.01}, "share must be in (0, 1]"),
        ({"workers": 0}, "workers must be >= 1"),
    ],
)
def test_monte_carlo_config_rejects_bad_values(kw, says):
    with pytest.raises(ValueError, match=re.escape(says)):
        MonteCarloConfig(**kw)


def test_monte_carlo_randomness_rule():
    sc = load_scenario(ROOT / "sims" / "paper_ib.toml")
    quiet = sc.with_overrides(sensor__noise=0.0)
    assert is_random(sc) and not is_random(quiet)
    assert is_random(quiet.with_overrides(sensor__outlier_fraction=0.1))
    assert is_random(quiet.with_overrides(robot__noise_v=0.01))
    # the rendered camera draws patterns, image noise and occlusions from the seed
    assert is_random(quiet.with_overrides(camera__mode="rendered"))


def test_the_chattering_text_is_the_runs_laws():
    # Without the variants' comparison the section says which switching function
    # the sliding-mode run used (it said the polar law has none, for any IB run).
    from tt1d_ctrl.report.content import chattering_blocks

    for name, says in (
        ("paper_ib", "with its switching function `sign`"),
        ("ib_polar", "the polar law has no switching function"),
    ):
        rec = run(name, duration=2.0)
        a = analyze(rec, compare_variants=False, counterexample=False)
        assert says in chattering_blocks(a)[0].text


def test_the_mean_nees_band_counts_correlated_steps_once():
    # One run's NEES values are correlated (most PB steps only predict): the band
    # of their mean uses the effective sample size. White noise keeps its n; an
    # AR(1) series with rho = 0.9 has about n (1 - rho) / (1 + rho) = n / 19.
    from tt1d_ctrl.analysis.verdicts import effective_samples, estimation_verdict

    rng = np.random.default_rng(4)
    white = rng.standard_normal(20000)
    assert effective_samples(white) == pytest.approx(20000, rel=0.05)
    ar = np.zeros(20000)
    for k in range(1, ar.size):
        ar[k] = 0.9 * ar[k - 1] + rng.standard_normal()
    assert effective_samples(ar) == pytest.approx(20000 / 19, rel=0.25)
    # a constant series repeats one value: one sample (the review: it counted 5)
    assert effective_samples(np.ones(5)) == 1 and effective_samples(np.ones(1)) == 1
    # Geyer's pairs: x_k = e_k - 0.2 e_k-1 + 0.9 e_k-2 has rho_1 = -0.205 and
    # rho_2 = 0.486, so tau = 1 + 2 (rho_1 + rho_2) = 1.56; a cut at the first
    # lag that is not positive (the review) took tau = 1, n samples
    e = rng.standard_normal(20002)
    ma = e[2:] - 0.2 * e[1:-1] + 0.9 * e[:-2]
    assert effective_samples(ma) == pytest.approx(20000 / 1.562, rel=0.1)
    # anticorrelated series count their n (tau <= 0 divided by zero or went negative)
    for alternating in (np.array([1.0, 2.0, 1.0, 2.0]), (-1.0) ** np.arange(11)):
        assert effective_samples(alternating) == alternating.size
    # The audit's run: 3 deg of noise, every error within 3 sigma; with 80
    # independent steps its mean NEES 4.1 read as overconfident (band up to 3.6).
    v, _ = estimation_verdict(run("paper_pb", sensor__noise=math.radians(3.0)))
    assert min(v.numbers[f"within_3sigma_{c}"] for c in "xy") == 1.0
    assert v.numbers["nees_effective_samples"] < 10 < v.numbers["nees_samples"]
    assert v.passed and v.numbers["mean_nees"] > 3.6
