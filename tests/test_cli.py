"""Tests of the ``tt1d`` command line: ``estimate``, ``derive`` and ``--help``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl.cli.main import main
from tt1d_ctrl.conventions import bearings
from tt1d_ctrl.geometry.tensor import tensor_from_poses

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = np.zeros(3)
C1 = np.array([-0.55, -1.35, -0.61])
C2 = np.array([-0.30, -0.90, -0.35])


def write_csv(path: Path, rng, n=12, deg=False, extra_column=True) -> np.ndarray:
    """Noise-free bearing triplets of n random points; returns the true N."""
    P = rng.uniform(-6, 6, (n, 2))
    P = P[np.hypot(*P.T) > 0.5]  # keep every point away from the cameras
    th = np.column_stack([bearings(c, P) for c in (C1, C2, ORIGIN)])
    if deg:
        th = np.degrees(th)
    header = "id,theta1,theta2,theta3" if extra_column else "theta1,theta2,theta3"
    lines = [header]
    for i, row in enumerate(th):
        cells = [repr(float(t)) for t in row]
        lines.append(",".join(([str(i)] if extra_column else []) + cells))
    path.write_text("\n".join(lines) + "\n")
    T = tensor_from_poses(C1, C2)
    return T / T[2]


def one_error_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("tt1d estimate: error:"), err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------------------------
# tt1d estimate


@pytest.mark.parametrize("deg", [False, True])
def test_estimate_good_csv(tmp_path, rng, capsys, deg):
    csv = tmp_path / "triplets.csv"
    N = write_csv(csv, rng, deg=deg)
    args = ["estimate", str(csv)] + (["--deg"] if deg else [])
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert err == ""
    result = json.loads(out)
    # Noise-free calibrated solve on 12 points, round-tripped through repr() text
    # (and radians() for --deg): observed ~1e-13; 1e-9 as in the estimation tests.
    np.testing.assert_allclose(result["normalized"], N, rtol=1e-9, atol=1e-9)
    assert result["n_inliers"] == len(result["inliers"])
    assert result["null_space_dim"] == 1 and result["degeneracy"] is None


def test_estimate_uncalibrated_and_ransac(tmp_path, rng, capsys):
    csv = tmp_path / "triplets.csv"
    N = write_csv(csv, rng, n=15, extra_column=False)
    assert (
        main(["estimate", str(csv), "--uncalibrated", "--ransac", "--seed", "3"]) == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["calibrated"] is False
    # Noise-free data: every RANSAC hypothesis from inliers is exact (1e-9 as above).
    np.testing.assert_allclose(result["normalized"], N, rtol=1e-9, atol=1e-9)


def test_estimate_gives_the_covariance_when_asked(tmp_path, rng, capsys):
    # The README advertises the estimate's first-order covariance; the command
    # printed null. With --covariance it is the API's (noisy triplets: 0.3 deg).
    from tt1d_ctrl.geometry.estimation import estimate_tensor

    csv = tmp_path / "triplets.csv"
    write_csv(csv, rng, n=20, extra_column=False)
    th = np.loadtxt(csv, delimiter=",", skiprows=1)
    th += np.radians(0.3) * rng.standard_normal(th.shape)
    csv.write_text("theta1,theta2,theta3\n" + "\n".join(
        ",".join(repr(float(t)) for t in row) for row in th) + "\n")  # fmt: skip
    assert main(["estimate", str(csv)]) == 0
    assert json.loads(capsys.readouterr().out)["covariance"] is None
    assert main(["estimate", str(csv), "--covariance"]) == 0
    cov = np.array(json.loads(capsys.readouterr().out)["covariance"])
    api = estimate_tensor(*th.T, covariance=True).covariance
    assert cov.shape == (8, 8) and np.all(np.diag(cov) >= 0) and cov[2, 2] == 0
    np.testing.assert_allclose(cov, api, rtol=1e-9, atol=1e-15)
    assert main(["estimate", str(csv), "--threshold-deg", "1"]) == 2  # no --ransac
    assert "pass --ransac too" in one_error_line(capsys.readouterr().err)
    assert main(["estimate", str(csv), "--seed", "3"]) == 2  # ignored, it was
    assert "--seed is RANSAC's seed: pass --ransac too" in capsys.readouterr().err
    # 5 triplets determine the tensor but leave no residual: null, and why (the
    # review: exit 2 where the estimate itself is good)
    five = tmp_path / "five.csv"
    five.write_text("\n".join(csv.read_text().splitlines()[:6]) + "\n")
    assert main(["estimate", str(five), "--covariance"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["covariance"] is None and json.loads(out)["normalized"]
    assert (
        err.startswith("tt1d estimate: warning: no covariance") and "5 inliers" in err
    )


def test_estimate_out_file_and_force(tmp_path, rng, capsys):
    csv = tmp_path / "triplets.csv"
    write_csv(csv, rng)
    out = tmp_path / "est.json"
    out.write_text("old\n")
    assert main(["estimate", str(csv), "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--force" in line
    assert out.read_text() == "old\n"  # untouched
    assert main(["estimate", str(csv), "--out", str(out), "--force"]) == 0
    printed = capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads(printed)
    # refused before anything is printed (the review: the JSON, then an OSError)
    for where, says in [
        (tmp_path / "no" / "est.json", "no folder"),
        (tmp_path, "is a folder"),
    ]:
        assert main(["estimate", str(csv), "--out", str(where)]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and says in one_error_line(captured.err)
    for t in ("inf", "0", "200"):
        assert main(["estimate", str(csv), "--ransac", "--threshold-deg", t]) == 2
        assert "(0, 180) degrees" in one_error_line(capsys.readouterr().err)
    assert main(["estimate", str(csv), "--seed", "-1"]) == 2
    assert "--seed must be >= 0" in one_error_line(capsys.readouterr().err)
    assert main(["bench", "--seed", "-1"]) == 2  # refused before it measures
    err = capsys.readouterr().err
    assert err == "tt1d bench: error: --seed must be >= 0, got -1\n"


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """Bad CSV files, each with a word the one-line message must contain."""
    good_rows = ["0.1,0.2,0.3", "0.4,0.5,0.6", "0.7,0.8,0.9", "1.0,1.1,1.2"]
    cases = {
        "missing file": (tmp_path / "nowhere.csv", "no such file"),
        "wrong columns": ("a,b,c\n1,2,3\n", "missing column"),
        "fewer than 5 rows": (
            "theta1,theta2,theta3\n" + "\n".join(good_rows),
            "at least 5",
        ),
        "NaN cell": (
            "theta1,theta2,theta3\n" + "\n".join([*good_rows, "nan,0.1,0.2"]),
            "not finite",
        ),
        "non-number cell": (
            "theta1,theta2,theta3\n" + "\n".join([*good_rows, "0.1,abc,0.2"]),
            "not a number",
        ),
    }
    out = {}
    for i, (name, (content, word)) in enumerate(cases.items()):
        if isinstance(content, Path):
            out[name] = (content, word)
            continue
        path = tmp_path / f"bad{i}.csv"
        path.write_text(content + "\n")
        out[name] = (path, word)
    return out


@pytest.mark.parametrize(
    "case",
    ["missing file", "wrong columns", "fewer than 5 rows", "NaN cell", "non-number"],
)
def test_estimate_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    cases = _bad_inputs(tmp_path)
    path, word = cases[next(k for k in cases if k.startswith(case))]
    assert main(["estimate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert word in one_error_line(err)


@pytest.mark.parametrize("case", ["missing file", "NaN cell"])
def test_estimate_bad_input_in_a_subprocess(tmp_path, case):
    path, word = _bad_inputs(tmp_path)[case]
    proc = subprocess.run(
        [sys.executable, "-m", "tt1d_ctrl.cli.main", "estimate", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert word in one_error_line(proc.stderr)


# ----------------------------------------------------------------------------------
# tt1d derive --check


def test_derive_check_is_clean_on_the_checkout(capsys):
    assert main(["derive", "--check"]) == 0
    out, err = capsys.readouterr()
    assert "fresh" in out and err == ""


def test_derive_check_reports_a_tampered_copy(tmp_path, capsys):
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("tt1d_ctrl", "derivations", "reports"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=ignore)
    tampered = tmp_path / "tt1d_ctrl" / "_generated" / "tensor.py"
    text = tampered.read_text()
    assert "ca.sin(phi1)" in text
    tampered.write_text(text.replace("ca.sin(phi1)", "ca.cos(phi1)", 1))
    assert main(["derive", "--check", "--root", str(tmp_path)]) == 1
    out, err = capsys.readouterr()
    assert f"{tampered} (committed)" in out  # the unified diff names the file
    assert "-    w0 = ca.cos(phi1)" in out and "+    w0 = ca.sin(phi1)" in out
    assert "1 generated file(s) are stale" in err and "tt1d derive" in err
    assert tampered.read_text() != text  # --check writes nothing


# ----------------------------------------------------------------------------------
# help


@pytest.mark.parametrize("argv", [["--help"], ["estimate", "--help"]])
def test_help_exits_0(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: tt1d")
    if "estimate" in argv:
        assert "theta1,theta2,theta3" in out and "--deg" in out


def test_newcomer_edges(tmp_path, capsys):
    # Degree data without --deg is refused, not estimated into a meaningless tensor.
    csv = tmp_path / "deg.csv"
    csv.write_text("theta1,theta2,theta3\n" + "10,20,30\n" * 6)
    assert main(["estimate", str(csv)]) == 2
    assert "pass --deg" in capsys.readouterr().err
    # A row with more values than the header names is refused.
    csv.write_text("theta1,theta2,theta3\n0.1,0.2,0.3,0.4\n")
    assert main(["estimate", str(csv)]) == 2
    assert "4 values for the 3 columns" in capsys.readouterr().err
    # The output folder is the user's to name.
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", str(ROOT / "sims/paper_ib.toml")])
    assert exit_.value.code == 2 and "--out" in capsys.readouterr().err
    # A bad --set value is blamed on the --set, not on the file.
    args = ["simulate", str(ROOT / "sims/paper_pb.toml"), "--out", str(tmp_path / "r")]
    assert main([*args, "--set", "pb.orientation_gain=5"]) == 2
    assert "with --set pb.orientation_gain:" in capsys.readouterr().err
    # A camera behind the axle gets a one-line warning.
    assert main([*args, "--set", "robot.ell_m=-0.1", "--duration", "2", "--quiet"]) == 0
    assert "behind the axle" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("tt1d ")


def test_readme_python_snippet_runs_and_prints(capsys, monkeypatch):
    # The README's Python example, run as a script from the repository root.
    text = (ROOT / "README.md").read_text()
    start = text.index("```python") + len("```python")
    code = text[start : text.index("```", start)]
    monkeypatch.chdir(ROOT)
    exec(compile(code, "README.md", "exec"), {"__name__": "__main__"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "True" and float(lines[1].split()[0]) < 0.03


def test_estimate_warns_on_implausible_residuals(tmp_path, capsys, rng):
    # Random numbers are no bearing triplets: the fit leaves residuals of degrees
    # (measured median 14 deg), where noise of a real camera leaves tenths.
    csv = tmp_path / "garbage.csv"
    rows = "\n".join(",".join(map(str, r)) for r in rng.uniform(-3, 3, (20, 3)))
    csv.write_text("theta1,theta2,theta3\n" + rows + "\n")
    assert main(["estimate", str(csv)]) == 0
    assert "beyond any plausible noise" in capsys.readouterr().err
    # Bearings of real points: no warning.
    c1, c2 = np.array([-0.55, -1.35, -0.6]), np.array([-0.3, -0.9, -0.35])
    pts = rng.uniform(-4, 4, (20, 2))
    th = np.column_stack([bearings(c, pts) for c in (c1, c2, np.zeros(3))])
    csv.write_text(
        "theta1,theta2,theta3\n"
        + "\n".join(",".join(map(repr, map(float, r))) for r in th)
        + "\n"
    )
    assert main(["estimate", str(csv)]) == 0
    assert "plausible" not in capsys.readouterr().err


@pytest.mark.parametrize(
    ("path", "law", "columns", "changes"),
    [
        ("paper_ib.toml", "sliding_mode", ["xi1", "xi2", "xi1_ref", "s1", "det_D"], {}),
        # turning towards the target first: those steps are no law (7) either
        ("paper_ib.toml", "sliding_mode", ["s1"], {"ib__align": True}),
        ("ib_polar.toml", "polar", ["rho", "alpha_deg", "phi2_deg", "gamma_deg"], {}),
        (
            "paper_pb.toml",
            None,
            ["ref_x_m", "error_y_m", "x_hat_m", "sigma_phi_deg"],
            {},
        ),
    ],
)
def test_trajectory_csv_names_the_laws_columns(tmp_path, path, law, columns, changes):
    # trajectory.csv names what each law logs (no generic output1 / s1 for the
    # polar law's rho and heading), angles in degrees, and the values are the run's.
    from tt1d_ctrl.control.sliding_mode import Phase
    from tt1d_ctrl.sim.outputs import write_trajectory
    from tt1d_ctrl.sim.scenario_io import load_scenario
    from tt1d_ctrl.sim.simulation import simulate

    sc = load_scenario(ROOT / "sims" / path).with_overrides(duration=3.0, **changes)
    res = simulate(sc)
    assert law is None or sc.ib.law == law
    write_trajectory(res, tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert set(columns) <= set(header)
    assert not {"output1", "ref1"} & set(header)
    rows = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)[:-1]  # steps
    col = dict(zip(header, rows.T, strict=True))
    # before the loop closes (the bootstrap, the turn towards the target): NaN
    closed = ~np.isin(res.phase, (Phase.BOOTSTRAP, Phase.ALIGN))
    if law is not None:
        assert (~closed).any() and closed.any()  # both kinds of step are checked
        if changes:
            assert (res.phase == Phase.ALIGN).any()
        assert np.isnan(col["s1" if law == "sliding_mode" else "rho"][~closed]).all()
        assert np.isfinite(col["s1" if law == "sliding_mode" else "rho"][closed]).all()
    if law == "polar":
        np.testing.assert_allclose(col["rho"][closed], res.outputs[closed, 0], 1e-8)
        np.testing.assert_allclose(
            col["phi2_deg"][closed], np.degrees(res.s[closed, 0]), 1e-8, 1e-9
        )
    elif law == "sliding_mode":
        np.testing.assert_allclose(col["det_D"][closed], res.det[closed], 1e-8)
    else:
        np.testing.assert_allclose(col["error_y_m"], res.s[:, 1], rtol=1e-8, atol=1e-15)


def test_video_is_never_overwritten_without_force(tmp_path, capsys):
    video = tmp_path / "precious.webm"
    video.write_text("important")
    args = ["simulate", str(ROOT / "sims" / "ib_polar.toml"), "--camera", "rendered"]
    args += ["--duration", "0.1", "--video", str(video), "--out", str(tmp_path / "o")]
    assert main([*args, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--video" in err[0] and "--force" in err[0]
    assert video.read_text() == "important" and not (tmp_path / "o").exists()


def test_force_removes_the_earlier_outputs_and_nothing_else(tmp_path):
    # A folder of an earlier rendered run (frames/) and a user's own file: with
    # --force the new ideal run's folder has no stale frames, the user's file stays.
    out = tmp_path / "run"
    (out / "frames").mkdir(parents=True)
    (out / "frames" / "000000.png").write_bytes(b"old")
    (out / "summary.json").write_text("{}")
    (out / "notes.txt").write_text("mine")
    # and the report of the earlier run (tt1d report RUN_DIR writes RUN_DIR/report),
    # which would describe the run replaced (a newcomer's finding)
    (out / "report").mkdir()
    (out / "report" / "report.md").write_text("the earlier run's")
    args = ["simulate", str(ROOT / "sims" / "ib_polar.toml"), "--duration", "0.3"]
    assert main([*args, "--out", str(out), "--quiet"]) == 2  # not empty
    assert main([*args, "--out", str(out), "--quiet", "--force"]) == 0
    assert not (out / "frames").exists() and (out / "notes.txt").read_text() == "mine"
    assert not (out / "report").exists()
    assert json.loads((out / "summary.json").read_text())["steps"] == 3


def test_a_pb_run_shorter_than_its_references_is_said(tmp_path, capsys):
    # A newcomer's 30 s PB run ended 13 cm away, "did NOT converge", unexplained:
    # law (13)'s references reach the target at pb.tau_s = 36 s.
    args = ["simulate", str(ROOT / "sims" / "paper_pb.toml"), "--quiet"]
    assert main([*args, "--duration", "30", "--out", str(tmp_path / "a")]) == 0
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "lasts 30 s, less than pb.tau_s = 36 s" in line
    assert main([*args, "--duration", "36", "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err == ""
    # a run lasting tau itself, its periods' sum at round-off (the review: 30.3 s
    # of 0.3 s periods read as less than 30.3 s)
    tau = ["--set", "pb.Ts_s=0.3", "--set", "pb.tau_s=30.3", "--duration", "30.3"]
    assert main([*args, *tau, "--out", str(tmp_path / "c")]) == 0
    assert capsys.readouterr().err == ""
    # camera 1 at the target: PB is told too (its filter never updates)
    at = ["--set", "scene.camera1=pose", "--set", "scene.camera1_pose=[0,0,0]"]
    at += ["--set", "pb.camera1_state=known", "--duration", "36"]
    assert main([*args, *at, "--out", str(tmp_path / "d")]) == 0
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "camera 1 is at the target" in line and "never updates" in line


def test_trajectory_csv_ends_with_the_pose_the_summary_judges(tmp_path):
    # The last row is the end of the run (t = n periods): the final pose of the
    # summary, NaN where no step was taken; the PB estimate there too.
    from tt1d_ctrl.sim.outputs import write_trajectory
    from tt1d_ctrl.sim.scenario_io import load_scenario
    from tt1d_ctrl.sim.simulation import simulate

    res = simulate(load_scenario(ROOT / "sims" / "paper_pb.toml").with_overrides(
        duration=3.0))  # fmt: skip
    write_trajectory(res, tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == res.u.shape[0] + 1
    end = dict(zip(header, rows[-1], strict=True))
    x, y, phi = res.summary["final_pose_m_m_deg"]
    assert end["t_s"] == pytest.approx(3.0)
    assert (end["x_m"], end["y_m"], end["phi_deg"]) == pytest.approx((x, y, phi))
    assert end["x_hat_m"] == pytest.approx(res.x_hat[-1, 0])
    assert np.isnan(end["v_mps"]) and np.isnan(end["N111"])
    assert header.index("determined") < header.index("x_hat_m") < header.index("N111")


def test_unreadable_inputs_are_named_in_one_line(tmp_path, capsys):
    # A scenario file that is not UTF-8 and a run folder with a broken
    # scenario.json: one line naming the file (was the decoder's message alone).
    bad = tmp_path / "latin.toml"
    bad.write_bytes(b"scheme = 'ib'\n# \xff\xfe\n")
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}: not valid TOML" in err[0]
    run = tmp_path / "run"
    args = ["simulate", str(ROOT / "sims" / "ib_polar.toml"), "--duration", "0.2"]
    assert main([*args, "--out", str(run), "--quiet"]) == 0
    (run / "scenario.json").write_text("{'not': json}")
    assert main(["report", str(run), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{run / 'scenario.json'}: not valid JSON" in err[0]


@pytest.mark.parametrize(
    ("views", "says"),
    [
        (((0.0, 0.0, 0.3), C2, ORIGIN), "camera 1 at the target position"),
        ((C1, C1, ORIGIN), "camera 2 at camera 1"),
        ((C1, C1, C1), "the cameras at one place"),
    ],
)
def test_estimate_warns_of_an_undetermined_tensor(tmp_path, rng, capsys, views, says):
    # The JSON reports the degeneracy; stderr says it in one line (exit 0: the
    # estimate is printed, and what every member shares is still meaningful).
    P = rng.uniform(-6, 6, (12, 2))
    th = np.column_stack([bearings(np.array(c, float), P) for c in views])
    csv = tmp_path / "t.csv"
    csv.write_text("theta1,theta2,theta3\n" + "\n".join(
        ",".join(repr(float(x)) for x in row) for row in th) + "\n")  # fmt: skip
    assert main(["estimate", str(csv)]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["null_space_dim"] > 1
    err = out.err.strip().splitlines()
    assert len(err) == 1 and "the tensor is not determined" in err[0] and says in err[0]


def test_a_run_folder_reruns_from_its_scenario_json(tmp_path, capsys):
    # A newcomer could not rerun a run from its own folder (scenario.json is SI,
    # not the TOML's units): simulate takes it and gives the very run again.
    first, again = tmp_path / "a", tmp_path / "b"
    args = ["simulate", str(ROOT / "sims" / "ib_polar.toml"), "--x0", "0.3", "-1.8"]
    assert (
        main([*args, "20", "--seed", "4", "--duration", "3", "--out", str(first)]) == 0
    )
    assert main(["simulate", str(first / "scenario.json"), "--out", str(again)]) == 0
    a, b = (json.loads((d / "summary.json").read_text()) for d in (first, again))
    assert a == b
    capsys.readouterr()
    rerun = ["simulate", str(first / "scenario.json"), "--out", str(tmp_path / "c")]
    assert main([*rerun, "--set", "seed=3"]) == 2
    assert "--set reads a TOML scenario's keys" in capsys.readouterr().err
    assert (
        main(["simulate", str(first / "summary.json"), "--out", str(tmp_path / "d")])
        == 2
    )
    assert "does not describe a scenario" in capsys.readouterr().err
