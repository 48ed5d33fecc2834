"""Campaigns agree with the single runs they contain; failures reproduce alone."""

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
from tt1d_ctrl.sim.simulation import simulate

SWEEP = Path(__file__).resolve().parent.parent / "sims" / "sweep_ib.toml"


@pytest.fixture(scope="module")
def campaign():
    sc, spec = load_sweep(SWEEP)
    planned = plan_runs(sc, spec, 6, seed=3)
    results = run_campaign(sc, planned, workers=2)
    return sc, planned, results


def test_campaign_matches_single_runs(campaign):
    sc, planned, results = campaign
    assert [r["seed"] for r in results] == [3, 4, 5, 6, 7, 8]
    for run, r in zip(planned, results, strict=True):
        alone = simulate(_scenario_for(sc, run)).summary
        # Same seed, same scenario, deterministic code: identical to the last bit.
        assert r["position_error_m"] == alone["position_error_m"]
        assert r["converged"] == alone["converged"]
    summary = summarize_campaign(results, str(SWEEP))
    rate = np.mean([r["converged"] for r in results])
    assert summary["success_rate"] == rate
    finished = [r for r in results if not r["stopped"]]  # ran to their end
    assert summary["finished"] == len(finished)
    errs = [r["position_error_m"] for r in finished]
    assert summary["position_error_m"]["p50"] == pytest.approx(np.median(errs))
    assert summary["position_error_m"]["max"] == max(errs)
    # a stopped run's "last second" is before its stop: not in the precision figures
    stopped = {**results[0], "stopped": "stopped at t = 3.00 s: T121 changed sign"}
    stopped["envelope_position_m"] = 9.0
    again = summarize_campaign([stopped, *results[1:]], str(SWEEP))
    assert again["envelope_position_m"]["max"] < 9.0
    assert again["finished"] == len([r for r in results[1:] if not r["stopped"]])


def test_random_plan_respects_ranges():
    sc, spec = load_sweep(SWEEP)
    runs = plan_runs(sc, spec, 50, seed=0)
    for key, (lo, hi) in spec.ranges.items():
        values = [r[key] for r in runs]
        assert lo <= min(values) and max(values) <= hi


def test_failure_is_recorded_and_reproduces_alone(tmp_path):
    # A start heading well away from the target does not converge (see sims/sweep_ib).
    sc, _ = load_sweep(SWEEP)
    run = {"seed": 11, "x_m": 0.37, "y_m": -1.82, "phi_deg": -28.0}
    (result,) = run_campaign(sc, [run])
    summary = summarize_campaign([result], str(SWEEP))
    assert summary["success_rate"] == 0.0
    (failure,) = summary["failures"]
    assert "--seed 11" in failure["rerun"]
    # Rerun through the printed command line: same final error.
    args = failure["rerun"].split()[1:]
    out = tmp_path / "rerun"
    # Exit 1: the run stops (T121 crosses zero, see tests/test_stops.py), as recorded.
    assert failure["stopped"] is not None
    assert main([*args, "--out", str(out), "--quiet"]) == 1
    alone = json.loads((out / "summary.json").read_text())
    assert alone["position_error_m"] == pytest.approx(
        failure["position_error_m"], rel=1e-9, abs=1e-12
    )  # the command prints the start pose to 17 significant digits


def test_a_drawn_start_that_is_no_valid_run_is_its_own_failure(tmp_path, capsys):
    # A PB grid across y = 0 (abeam of the target, refused by the scenario's rules):
    # the run at y = 0 failed the whole campaign; it is that run's error row now,
    # with its start and a rerun command that shows the error, and the others run.
    text = (SWEEP.parent / "paper_pb.toml").read_text().split("[sweep]")[0]
    text = text.replace("duration_s = 40.0", "duration_s = 1.0")
    path = tmp_path / "pb_grid.toml"
    path.write_text(
        text + '\n[sweep]\nmode = "grid"\ngrid_points = 3\ny_m = [-1.0, 1.0]\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 0
    rows = json.loads((out / "campaign.json").read_text())["results"]
    assert [r["y_m"] for r in rows] == [-1.0, 0.0, 1.0]
    bad = rows[1]
    assert bad["error"].startswith("ValueError: pb: the start") and not bad["converged"]
    assert bad["x0_m_m_deg"][1] == 0.0 and "--x0 -0.6 0.0 0.0" in bad["rerun"]
    assert all("error" not in r for r in (rows[0], rows[2]))
    args = bad["rerun"].split()[1:]  # the rerun shows the same refusal
    assert main([*args, "--out", str(tmp_path / "rerun")]) == 2
    assert "has y = 0" in capsys.readouterr().err


def test_sweep_command_writes_outputs(tmp_path):
    out = tmp_path / "sw"
    code = main(
        [
            "sweep",
            str(SWEEP),
            "--runs",
            "4",
            "--workers",
            "1",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    data = json.loads((out / "campaign.json").read_text())
    assert data["runs"] == 4 and len(data["results"]) == 4
    assert (out / "starts.png").stat().st_size > 0
    assert (out / "noise.png").stat().st_size > 0


def test_the_sweeps_last_line_counts_the_failures_as_campaign_json(tmp_path, capsys):
    # "3 failed (2 of them stopped)" beside outcomes that said 2 "T121 crossed zero"
    # and 0 "stopped" (a newcomer's finding): the line gives the outcomes' counts.
    out = tmp_path / "sw"
    args = ["sweep", str(SWEEP), "--runs", "40", "--seed", "11", "--quiet"]
    assert main([*args, "--out", str(out)]) == 0
    outcomes = json.loads((out / "campaign.json").read_text())["outcomes"]
    line = capsys.readouterr().out.strip().splitlines()[-1]
    failed = {c: n for c, n in outcomes.items() if c != "converged" and n}
    assert failed, outcomes  # measured: 1 T121 crossed zero, 2 position off
    said = ", ".join(f"{n} {c}" for c, n in failed.items())
    assert f"{sum(failed.values())} failed ({said})" in line


def test_bad_sweep_table(tmp_path, capsys):
    text = SWEEP.read_text().replace("x_m = [-0.6, 0.6]", "x_m = [0.6, -0.6]")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["sweep", str(bad), "--runs", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.x_m" in err[0]


def test_bench_quick_runs(capsys):
    assert main(["bench", "--quick", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    host = figures.pop("machine")
    assert host["cores"] >= 1 and host["cpu"] and host["blas"]
    for key in (
        "tensor_estimate_us",
        "ransac_estimate_us",
        "ib_step_us",
        "ib_polar_step_us",
        "pb_step_us",
        "ib_loop_400_ms",
        "ib_polar_loop_400_ms",
        "pb_loop_400_ms",
        "campaign_1000_s",
        "runs_per_s",
        "campaign_svd_floor_s",
        "basin_svd_floor_s",
        "pb_loop_speedup_bound",
        "render_frame_ms",
        "track_frame_ms",
        "track_frame_median_ms",
        "render_track_frame_ms",
    ):
        assert math.isfinite(figures[key]) and figures[key] > 0
    # None only when no re-detection came within the cycle's frame limit
    assert figures["redetect_frame_ms"] is None or figures["redetect_frame_ms"] > 0
    from tt1d_ctrl.cli.bench import MEANINGS

    assert set(figures) == set(MEANINGS)  # the table explains every figure
    # a floor is part of its figure's time, a bound at least its figure
    assert figures["campaign_svd_floor_s"] < figures["campaign_1000_s"]
    assert figures["basin_svd_floor_s"] < figures["basin_10000_s"]
    assert figures["pb_loop_speedup_bound"] > figures["pb_loop_speedup"]


def test_bench_table_gives_each_target_its_verdict(capsys, monkeypatch):
    import tt1d_ctrl.campaigns.bench as bench

    made_up = {
        "pb_loop_400_ms": 10.0,  # < 15: met
        "pb_loop_speedup": 2.0,  # >= 4: not met
        "campaign_1000_s": 7.0,  # < 1: not met
        "runs_per_s": 140.0,  # no target
        "campaign_svd_floor_s": 1.2,  # the target of campaign_1000_s below it
        "basin_svd_floor_s": 9.0,  # below 15: the target is within reach
        "pb_loop_speedup_bound": 3.0,  # below 4: out of reach
    }
    monkeypatch.setattr(bench, "run_benchmark", lambda **kw: made_up)
    assert main(["bench"]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()[2:]}
    assert " met " in lines["pb_loop_400_ms"] + " "
    assert "NOT met" in lines["pb_loop_speedup"] and ">= 4" in lines["pb_loop_speedup"]
    assert "NOT met" in lines["campaign_1000_s"]
    assert "met" not in lines["runs_per_s"] and "their rate" in lines["runs_per_s"]
    assert "OUT of reach" in lines["campaign_svd_floor_s"]
    assert "< 1" in lines["campaign_svd_floor_s"]
    assert "in reach" in lines["basin_svd_floor_s"]
    assert "OUT of reach" not in lines["basin_svd_floor_s"]
    assert "OUT of reach" in lines["pb_loop_speedup_bound"]


def test_scheduler_without_dask_is_a_clear_error(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails
    code = main(
        [
            "sweep",
            str(SWEEP),
            "--runs",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tt1d-ctrl[dask]" in err[0]


def test_campaign_figures_from_a_summary(tmp_path):
    from tt1d_ctrl.report.figures_campaign import write_campaign_figures
    from tt1d_ctrl.sim.scenario import Tolerances

    rng = np.random.default_rng(0)
    results = [
        {
            "x0_m_m_deg": [
                rng.uniform(-1, 1),
                rng.uniform(-2, -1),
                rng.uniform(-20, 20),
            ],
            "noise_deg": rng.uniform(0, 0.5),
            "camera": "ideal" if i % 2 else "rendered",
            "ell_error_m": rng.uniform(-0.02, 0.02),
            "envelope_position_m": rng.uniform(0, 0.05),
            "envelope_orientation_deg": rng.uniform(0, 3),
            "converged": bool(i % 3),
        }
        for i in range(12)
    ]
    files = write_campaign_figures({"results": results}, Tolerances(), tmp_path)
    assert files == ["starts.png", "noise.png", "calibration.png"]
    same_noise = [{**r, "noise_deg": 0.2} for r in results]  # noise not swept
    other = tmp_path / "same_noise"
    other.mkdir()
    kept = write_campaign_figures({"results": same_noise}, Tolerances(), other)
    assert kept == ["starts.png", "calibration.png"]
    for f in files:
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Nothing finished: nothing to draw.
    assert (
        write_campaign_figures({"results": [{"error": "x"}]}, Tolerances(), tmp_path)
        == []
    )


def test_sweep_sets_scenario_keys_and_reruns_keep_them(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", str(SWEEP), "--runs", "2", "--quiet"]
    assert main([*args, "--set", "ib.law=polar", "--out", str(out)]) == 0
    data = json.loads((out / "campaign.json").read_text())
    assert all("--set ib.law=polar" in r["rerun"] for r in data["results"])
    assert main([*args, "--set", "ib.law=nope", "--out", str(tmp_path / "t")]) == 2


def test_set_reaches_the_sweep_table_and_not_the_reruns(tmp_path, capsys):
    # --set sweep.KEY sets the [sweep] table's range (it was refused as an unknown
    # scenario key); the rerun commands, which run one scenario, do not carry it.
    out = tmp_path / "c"
    args = ["sweep", str(SWEEP), "--runs", "2", "--out", str(out), "--quiet"]
    assert main([*args, "--set", "sweep.x_m=[1,0]"]) == 2
    assert "sweep.x_m = [1, 0]: low must not exceed high" in capsys.readouterr().err
    fixed = ["--set", "sweep.x_m=[0.25,0.25]", "--set", "ib.tau_s=9.0"]
    assert main([*args, *fixed]) == 0
    runs = json.loads((out / "campaign.json").read_text())["results"]
    assert all(r["x0_m_m_deg"][0] == 0.25 for r in runs)
    assert all("--set ib.tau_s=9.0" in r["rerun"] for r in runs)
    assert not any("sweep." in r["rerun"] for r in runs)
    # a file without a [sweep] table takes it from --set sweep.KEY alone (a
    # newcomer's: "no [sweep] table"); with neither, the error says both ways
    polar = SWEEP.parent / "ib_polar.toml"
    new = ["sweep", str(polar), "--runs", "2", "--quiet", "--set", "duration_s=2.0"]
    assert (
        main([*new, "--set", "sweep.x_m=[-0.5,0.5]", "--out", str(tmp_path / "d")]) == 0
    )
    rows = json.loads((tmp_path / "d" / "campaign.json").read_text())["results"]
    assert all(-0.5 <= r["x_m"] <= 0.5 for r in rows) and len(rows) == 2
    assert main([*new, "--out", str(tmp_path / "e")]) == 2
    assert "or give its keys with --set sweep.KEY=VALUE" in capsys.readouterr().err


def test_a_sweep_range_whose_end_is_no_run_is_refused_before_running(tmp_path, capsys):
    # A negative noise std at one end: refused at once, naming sweep.noise_deg
    # (it failed mid-campaign, naming a drawn value of sensor.noise_deg).
    text = SWEEP.read_text().replace("= [0.0, 0.5]", "= [-0.5, 0.5]")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["sweep", str(bad), "--runs", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.noise_deg = [-0.5, 0.5]: sensor.noise_deg" in err[0]
    assert not (tmp_path / "o").exists()


def test_rerun_angles_are_the_runs_radians_exactly():
    # A row's degrees (start heading, noise) go back through the CLI's
    # math.radians to the very radians the run used: reruns start bit for bit
    # where the campaign's run did (about 5 % of the plain round trips miss an ulp).
    from tt1d_ctrl.campaigns.campaign import _result_row
    from tt1d_ctrl.conventions import degrees_exact

    rng = np.random.default_rng(5)
    for d in rng.uniform(-180.0, 180.0, 20000):
        r = math.radians(float(d))
        assert math.radians(degrees_exact(r)) == r
    sc, spec = load_sweep(SWEEP)
    for run in plan_runs(sc, spec, 40, 0):
        one = _scenario_for(sc, run)
        row = _result_row(sc, one, run, ValueError("not run"))
        assert math.radians(row["x0_m_m_deg"][2]) == one.robot.x0[2]
        assert math.radians(row["noise_deg"]) == one.sensor.noise


def test_sweep_force_clears_its_own_figures_only(tmp_path):
    # --force removes what an earlier campaign wrote there (its basin.png), never a
    # user's file of the same kind (the review's holiday.png).
    out = tmp_path / "c"
    out.mkdir()
    (out / "basin.png").write_bytes(b"old campaign")
    (out / "holiday.png").write_bytes(b"mine")
    args = ["sweep", str(SWEEP), "--runs", "2", "--out", str(out), "--quiet"]
    assert main([*args, "--force"]) == 0
    assert not (out / "basin.png").exists()  # a random campaign draws no basin
    assert (out / "holiday.png").read_bytes() == b"mine"
    assert (out / "campaign.json").is_file() and (out / "starts.png").is_file()


def test_a_campaign_of_runs_too_short_to_judge_is_refused(tmp_path, capsys):
    # Runs shorter than their envelope window cannot converge (nothing to judge):
    # such a campaign is refused up front, not run into 'heading off' outcomes.
    out = tmp_path / "c"
    args = ["sweep", str(SWEEP), "--runs", "2", "--out", str(out), "--quiet"]
    assert main([*args, "--set", "duration_s=0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shorter than tolerances.window_s = 1 s" in err[0]
