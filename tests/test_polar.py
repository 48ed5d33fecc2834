"""The polar image-based law (theory §13): its terms, its verdict, its basin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tt1d_ctrl.analysis.stability_polar import polar_stability
from tt1d_ctrl.campaigns.campaign import (
    SweepSpec,
    grid_size,
    plan_runs,
    run_campaign,
)
from tt1d_ctrl.campaigns.summary import outcome, summarize_campaign
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.functions import evaluate
from tt1d_ctrl.sim.run_record import RunRecord
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate


def _translation(pose):
    x, y, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    return np.array([-x * c - y * s, x * s - y * c])


def test_polar_terms_against_the_poses():
    """rho, psi and u from a tensor of any scale and sign equal their definitions."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        c1 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        c2 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        (T,) = evaluate("tensor_from_poses", c1, c2)
        scale = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10.0)
        rho, psi, u, h = evaluate("ib_polar_terms", scale * T, c1[2])
        r1 = math.hypot(*c1[:2])
        assert rho[0] == pytest.approx(math.hypot(*c2[:2]) / r1, rel=1e-9)
        assert abs(float(wrap_angle(psi[0] - 2 * c2[2]))) < 1e-9
        t2 = _translation(c2) / r1
        assert min(np.abs(u - t2).max(), np.abs(u + t2).max()) < 1e-9
        assert np.hypot(*h) == pytest.approx(1.0)


def test_polar_law_is_the_derived_formula():
    """The generated law against its formula (theory §13), saturated and not."""
    k_v, rho_s, k_a, h, L = 0.25, 0.3, 2.5, 6.0, 1.5
    for rho, a, g in ((0.8, 0.4, -0.3), (0.1, -2.0, 0.2), (0.05, 1e-6, 0.01)):
        (u,) = evaluate("ib_polar_law", rho, a, g, k_v, rho_s, k_a, h, L)
        c = k_v / max(rho, rho_s)
        sinc = math.sin(a) / a
        w = k_a * a + c / L * math.cos(a) * sinc * (a + h * g)
        np.testing.assert_allclose(u, [c * rho * math.cos(a), w], rtol=1e-12)


@pytest.fixture(scope="module")
def paper_start():
    return load_scenario("sims/ib_polar.toml")


def test_polar_paper_start_precision(paper_start):
    """The paper's start keeps the verification issue's precision: 2 cm / 1 deg.

    Measured over seeds 0-99: 100/100, median 0.48 cm, worst 1.27 cm (the
    sliding-mode settling law: median 1.04, worst 1.99 cm); 10 seeds here.
    """
    for seed in range(10):
        res = simulate(paper_start.with_overrides(seed=seed))
        assert res.summary["converged"], (seed, res.summary["envelope_position_m"])
        assert res.summary["envelope_position_m"] < 0.02


def test_polar_verdicts_pass_and_fail_for_their_reasons(paper_start):
    good = RunRecord.from_result(simulate(paper_start))
    (cond, lyap), _, series = polar_stability(good)
    assert cond.passed and lyap.passed, (cond.numbers, lyap.numbers)
    assert cond.numbers["margin"] > 2.0  # 2.5 - 0.83 |1/1.46 - 1/1.5|
    V = series["polar_V"]
    assert np.nanmax(V) <= V[np.flatnonzero(np.isfinite(V))[0]] * 1.05
    # A stand-in L of 0.1 m for |C1| = 1.46 m: (k_v / rho_s) |1/1.46 - 10| = 7.8 >
    # k_alpha: the condition no longer guarantees V' <= 0 (the run itself converges).
    bad = RunRecord.from_result(simulate(paper_start.with_overrides(ib__polar_L=0.1)))
    (cond, _), _, _ = polar_stability(bad)
    assert not cond.passed and cond.numbers["margin"] < 0
    assert "condition fails" in cond.detail
    # The camera 0.2 m ahead of the axle, which the law does not model (the proof
    # assumes ell = 0): the gains' inequality still holds, but it guarantees
    # nothing with an offset, so the condition fails for that reason; and V does
    # not fall as designed (measured V_end / V_start 0.30 > 0.1).
    off = RunRecord.from_result(simulate(paper_start.with_overrides(robot__ell=0.2)))
    (cond, lyap), _, _ = polar_stability(off)
    assert not cond.passed and cond.numbers["margin"] > 0
    assert "ell = 0.2 m is not 0" in cond.detail
    assert not lyap.passed and lyap.numbers["V_end_over_start"] > 0.1


@pytest.mark.parametrize("heading_deg", [135.0, 180.0, -150.0])
def test_polar_law_from_headings_beyond_the_representative(heading_deg):
    """Camera 1's heading beyond ±90 deg: cheirality turns the representative round
    (measured: all three within 1 cm; the analytic sensor, without bearings, cannot)."""
    sc = load_scenario("sims/basin_ib.toml").with_overrides(
        robot__x0=(-0.55, -1.35, math.radians(heading_deg))
    )
    res = simulate(sc)
    assert res.summary["converged"], res.summary["envelope_position_m"]
    assert abs(
        float(wrap_angle(math.radians(res.events["phi1_deg"] - heading_deg)))
    ) < (math.radians(3.0))


def test_outcomes_name_the_cause():
    base = {"converged": False, "envelope_position_m": 0.01}
    assert outcome({**base, "converged": True}, 0.03, 2.0) == "converged"
    stop = "stopped at t = 4 s: the normalising element T121 changed sign"
    assert outcome({**base, "stopped": stop}, 0.03, 2.0) == "T121 crossed zero"
    assert outcome({**base, "error": "ValueError: x"}, 0.03, 2.0) == "stopped"
    assert outcome({**base, "envelope_position_m": 0.05}, 0.03, 2.0) == "position off"
    assert outcome(base, 0.03, 2.0) == "heading off"


#: A seeded grid over the wide box of the basin issue (ideal sensor, 0.2 deg, 25 s):
#: 3 x 3 starts for 3 headings. Measured: the polar law 27 of 27; the paper's
#: sliding-mode law with the package's settling 11 of 27 (11 stop where its spiral
#: crosses T121 = 0). sims/basin_ib.toml is the 125-start grid of basin.png (polar
#: 125 of 125, sliding mode 41 of 125).
GRID = SweepSpec(
    "grid",
    {"x_m": (-1.5, 1.5), "y_m": (-2.5, -1.0), "phi_deg": (-60.0, 60.0)},
    grid_points=3,
)


@pytest.fixture(scope="module")
def basin():
    sc = load_scenario("sims/basin_ib.toml")
    planned = plan_runs(sc, GRID, grid_size(GRID), 0)
    tol = (sc.tolerances.position, math.degrees(sc.tolerances.orientation))
    out = {}
    for law in ("polar", "sliding_mode"):
        one = sc.with_overrides(ib__law=law)
        results = run_campaign(one, planned, workers=2)
        out[law] = summarize_campaign(results, "sims/basin_ib.toml", tol)
    return out


def test_basin_of_the_polar_law_reaches_the_goal(basin):
    s = basin["polar"]
    assert s["runs"] == 27
    assert s["success_rate"] == 1.0, s["failures"]  # 27 of 27: >= 99 % of 27
    assert s["outcomes"]["T121 crossed zero"] == 0
    assert all(r["rerun"].startswith("tt1d simulate") for r in s["results"])


def test_polar_law_brings_the_wide_box_in():
    """The goal: >= 99 % of random starts in the wide box within 3 cm / 2 deg.

    x in [-1.5, 1.5] m, y in [-2.5, -1] m, phi in [-90, 90] deg, noise 0-0.5 deg,
    25 s, package defaults. Measured: 200 of these 200 (seeds 0-199), 997 of 1000 on
    seeds 1000-1999 (996 in 20 s); the sliding-mode law with its settling 36.1 % (20 s).
    """
    sc = load_scenario("sims/basin_ib.toml")
    spec = SweepSpec(
        "random",
        {
            "x_m": (-1.5, 1.5),
            "y_m": (-2.5, -1.0),
            "phi_deg": (-90.0, 90.0),
            "noise_deg": (0.0, 0.5),
        },
    )
    results = run_campaign(sc, plan_runs(sc, spec, 200, 0), workers=2)
    share = sum(r["converged"] for r in results) / len(results)
    assert share >= 0.99, [r for r in results if not r["converged"]]


def test_basin_of_the_paper_law_is_its_documented_limitation(basin):
    s = basin["sliding_mode"]
    assert s["success_rate"] < 0.6, s["success_rate"]
    assert s["outcomes"]["T121 crossed zero"] >= 5, s["outcomes"]


def test_basin_of_the_position_based_scheme():
    """The PB scheme on the same seeded grid (its paper file, ideal sensor, 40 s).

    Measured: 26 of 27 (the miss ends 3.9 cm away, start (-1.5, -2.5, 60 deg)); on
    the reports' 125-start grid 119 (6 miss by 3.1-7.4 cm, all at ±90 deg). The
    basin issue's goal is the image-based scheme's; this keeps the PB figure honest.
    """
    sc = load_scenario("sims/paper_pb.toml").with_overrides(camera__mode="ideal")
    results = run_campaign(sc, plan_runs(sc, GRID, grid_size(GRID), 0), workers=2)
    assert sum(r["converged"] for r in results) >= 26
