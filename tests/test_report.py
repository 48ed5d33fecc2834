"""Tests of ``tt1d report``: both paper reports build, with every figure and verdict.

Each report is built once per module, through the command line: the IB one from a
run folder written by ``tt1d simulate``, the PB one from its scenario file.
"""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path

import pytest

from tt1d_ctrl.cli.main import main
from tt1d_ctrl.report.build import DERIVATIONS, build_report
from tt1d_ctrl.report.content import ERRATA, FIGURES
from tt1d_ctrl.sim.run_record import RunRecord
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]

EXPECTED_FIGURES = {
    "ib": {
        "basin.png",
        "paths.png",
        "monte_carlo.png",
        "velocities.png",
        "outputs.png",
        "tensor.png",
        "image_points.png",
        "surfaces.png",
        "stability.png",
        "chattering.png",
        "counterexample.png",
    },
    "pb": {
        "basin.png",
        "paths.png",
        "monte_carlo.png",
        "velocities.png",
        "outputs.png",
        "tensor.png",
        "image_points.png",
        "error_dynamics.png",
        "ekf.png",
        "nees.png",
        "observability.png",
    },
}
EXPECTED_VERDICTS = {
    "ib": {
        "run.regulation",
        "run.monte_carlo",
        "ib.reaching",
        "ib.lyapunov",
        "ib.commutation",
        "ib.orientation_decay",
        "chattering.ranking",
        "counterexample.E2",
    },
    "pb": {
        "run.regulation",
        "run.monte_carlo",
        "pb.error_dynamics",
        "pb.zero_dynamics",
        "pb.estimation",
        "obs.trajectory",
        "obs.singular_cases",
        "counterexample.E11",
    },
}


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("reports")
    run_dir = base / "run_ib"
    args = ["simulate", str(ROOT / "sims/paper_ib.toml"), "--out", str(run_dir)]
    assert main([*args, "--quiet"]) == 0
    assert main(["report", str(run_dir), "--quiet"]) == 0  # -> run_ib/report
    pb = base / "pb"
    args = ["report", str(ROOT / "sims/paper_pb.toml"), "--out", str(pb), "--quiet"]
    assert main(args) == 0
    return {"ib": run_dir / "report", "pb": pb}


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_report_has_every_figure_and_verdict(reports, scheme):
    out = reports[scheme]
    data = json.loads((out / "analysis.json").read_text())
    assert data["scheme"] == scheme and data["passed"] is True
    assert {v["key"] for v in data["verdicts"]} == EXPECTED_VERDICTS[scheme]
    for v in data["verdicts"]:
        assert v["passed"] is True, v
        assert v["criterion"] and v["numbers"], v["key"]
    files = {f["file"] for f in data["figures"]}
    assert files == EXPECTED_FIGURES[scheme]
    assert {p.name for p in out.glob("*.png")} == files
    md = (out / "report.md").read_text()
    for f in files:
        png = (out / f).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000, f
        assert f"]({f})" in md, f
    for v in data["verdicts"]:
        assert f"`{v['key']}`" in md
    assert md.count("**FAIL**") == 0


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_html_is_self_contained(reports, scheme):
    out = reports[scheme]
    page = (out / "report.html").read_text()
    assert "<script" not in page
    assert not re.search(r'(src|href)="(?!data:)', page)  # nothing to fetch
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == len(EXPECTED_FIGURES[scheme])
    embedded = {base64.b64decode(b) for b in images}
    assert embedded == {(out / f).read_bytes() for f in EXPECTED_FIGURES[scheme]}
    assert page.count('class="pass">PASS') >= len(EXPECTED_VERDICTS[scheme])


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_report_holds_derivations_and_errata(reports, scheme):
    md = (reports[scheme] / "report.md").read_text()
    derivations = DERIVATIONS.read_text()
    for name in re.findall(r"^### `(\w+)`", derivations, flags=re.M):
        assert f"##### `{name}`" in md, name  # shifted two levels down
    assert derivations.count("$$") == md.count("$$")
    assert [e[0] for e in ERRATA] == [f"E{i}" for i in range(1, 16)]
    for e in ERRATA:
        assert f"| {e[0]} |" in md
    page = (reports[scheme] / "report.html").read_text()
    assert page.count('<div class="math"><math') == derivations.count("$$") // 2


def test_ib_report_chattering_table(reports):
    data = json.loads((reports["ib"] / "analysis.json").read_text())
    rows = data["chattering"]["rows"]
    assert {(r["variant"], r["rate_hz"]) for r in rows} == {
        (v, r) for v in ("sign", "saturation", "super_twisting") for r in (10.0, 50.0)
    }
    md = (reports["ib"] / "report.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| `")]
    assert (
        len(
            [
                t
                for t in table
                if t.split("|")[1].strip()
                in ("`sign`", "`saturation`", "`super_twisting`")
            ]
        )
        == 12
    )


def test_report_numbers_match_the_run(reports):
    """analysis.json restates the run's own summary and tolerances."""
    out = reports["ib"]
    data = json.loads((out / "analysis.json").read_text())
    summary = json.loads((out.parent / "summary.json").read_text())
    reg = next(v for v in data["verdicts"] if v["key"] == "run.regulation")
    assert reg["numbers"]["position_error_cm"] == pytest.approx(
        100 * summary["position_error_m"], rel=1e-5
    )
    assert data["summary"]["switch_time_s"] == pytest.approx(summary["switch_time_s"])


def test_force_semantics(reports, tmp_path, capsys):
    out = reports["pb"]
    run_dir = out / "run"  # the run the PB report kept
    assert (run_dir / "arrays.npz").is_file()
    target = tmp_path / "again"
    target.mkdir()
    (target / "polar.png").write_bytes(b"old")  # an earlier IB report's figure
    (target / "holiday.png").write_bytes(b"mine")  # a user's own picture
    (target / "notes.txt").write_text("mine")
    args = ["report", str(run_dir), "--out", str(target), "--quiet", "--no-variants"]
    args += ["--mc-runs", "0"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pass --force" in err[0]
    assert main([*args, "--force"]) == 0
    assert not (target / "polar.png").exists()  # an old figure does not survive
    assert (target / "notes.txt").read_text() == "mine"  # nothing else is touched
    assert (target / "holiday.png").read_bytes() == b"mine"
    assert (target / "report.html").is_file()


def test_bad_sources(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "x.csv"
    bad.write_text("a,b\n")
    for args in (
        ["report", str(tmp_path / "missing")],
        ["report", str(bad)],
        ["report", str(tmp_path)],  # a folder that is not a run
        ["report"],
    ):
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("tt1d report: error:"), err
    monkeypatch.chdir(tmp_path)  # no sims/ here
    assert main(["report", "--publish"]) == 2
    assert "repository root" in capsys.readouterr().err


def test_report_monte_carlo_section(reports):
    # The IB report's Monte Carlo: the default 100 seeds of the scenario (0-99);
    # measured 100 of 100 within 2 cm / 1 deg over their last second, see
    # tests/test_closed_loop.py. This report was built from a run folder, which has
    # no scenario file to name in a rerun command (the rerun commands of a report
    # built from its file: tests/test_analysis.py).
    data = json.loads((reports["ib"] / "analysis.json").read_text())
    mc = next(v for v in data["verdicts"] if v["key"] == "run.monte_carlo")["numbers"]
    assert mc["runs"] == 100 and mc["seeds"] == [0, 99]
    assert mc["share"] == mc["within"] / 100 >= mc["required_share"] == 0.95
    assert len(mc["outside"]) == 100 - mc["within"]
    assert all("rerun" not in w for w in mc["outside"])
    assert mc["window_s"] == 1.0 and mc["envelope_position_cm"]["max"] <= 2.0
    assert len(data["monte_carlo"]) == 100


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("--mc-runs", "-1", "--mc-runs must be >= 0"),
        ("--mc-share", "1.5", "--mc-share must be in (0, 1]"),
        ("--mc-share", "0", "--mc-share must be in (0, 1]"),
        ("--mc-share", "nan", "--mc-share must be in (0, 1]"),
        ("--workers", "0", "--workers must be >= 1"),
    ],
)
def test_bad_monte_carlo_options(tmp_path, capsys, option, value, says):
    # Refused in one line before anything runs or is written (a scenario file is
    # otherwise simulated first, and the Monte Carlo runs after the analysis).
    out = tmp_path / "r"
    args = ["report", str(ROOT / "sims/paper_ib.toml"), "--out", str(out), "--quiet"]
    assert main([*args, option, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


def test_report_of_the_polar_law_shows_its_basin(tmp_path):
    """The default IB law's report: its own verdicts, and the basin of both laws.

    Measured on the 125-start grid (ideal sensor, 25 s, the scenario's 2 cm / 1 deg):
    the polar law 125, the sliding-mode law 38.
    """
    out = tmp_path / "polar"
    args = ["report", str(ROOT / "sims/ib_polar.toml"), "--out", str(out)]
    assert main([*args, "--quiet", "--mc-runs", "0", "--no-variants"]) == 0
    data = json.loads((out / "analysis.json").read_text())
    assert {v["key"] for v in data["verdicts"]} == {
        "run.regulation",
        "ib.polar_condition",
        "ib.polar_lyapunov",
        "counterexample.E2",
    }
    assert data["passed"] is True
    assert "basin.png" in {f["file"] for f in data["figures"]}
    figures = {f["file"] for f in data["figures"]}
    assert "surfaces.png" not in figures and POLAR_FIGURES <= figures
    polar, sliding = data["basin"]
    assert (polar["law"], sliding["law"]) == ("polar", "sliding_mode")
    assert polar["runs"] == 125 and polar["share"] >= 0.99
    assert sliding["share"] < 0.5 and sliding["outcomes"]["T121 crossed zero"] > 0
    cell = polar["results"][0]
    assert (
        cell["rerun"].startswith("tt1d simulate")
        and "--set ib.law=polar" in (cell["rerun"])
    )
    md = (out / "report.md").read_text()
    assert "## Basin of attraction" in md and "| polar law | 100.0 % (125)" in md


#: The polar law's figure (its report has no sliding surfaces or sliding-mode V).
POLAR_FIGURES = {"polar.png"}


def test_figure_specs_cover_both_schemes():
    names = [f.file for f in FIGURES]
    assert len(names) == len(set(names))
    for scheme, expected in EXPECTED_FIGURES.items():
        extra = POLAR_FIGURES if scheme == "ib" else set()
        assert {f.file for f in FIGURES if scheme in f.schemes} == expected | extra


def test_unstable_run_is_reported_as_failing(tmp_path):
    """The printed D21 with phi1_hat = phi1 (erratum E2): the report says FAIL."""
    sc = load_scenario(ROOT / "sims/paper_ib.toml").with_overrides(
        ib__decoupling="paper", ib__phi1=math.radians(-35.0)
    )
    rec = RunRecord.from_result(simulate(sc), name="ib_printed_d21")
    build_report(rec, tmp_path, compare_variants=False, counterexample=False)
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert data["passed"] is False
    failed = {v["key"] for v in data["verdicts"] if not v["passed"]}
    assert {"run.regulation", "ib.reaching", "ib.lyapunov"} <= failed
    md = (tmp_path / "report.md").read_text()
    assert md.splitlines()[2].startswith("Source: `ib_printed_d21`. **FAIL**")
    assert md.count("**FAIL**") >= 2 * len(failed)  # overview table and sections
    page = (tmp_path / "report.html").read_text()
    assert 'class="fail">FAIL' in page


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_html_renders_its_maths_as_mathml(reports, scheme):
    # Every derived expression is MathML (rendered by browsers without a script);
    # no LaTeX source is left in the HTML, and report.md keeps the LaTeX.
    html_text = (reports[scheme] / "report.html").read_text()
    md = (reports[scheme] / "report.md").read_text()
    blocks = md.count("$$") // 2
    assert blocks >= 20
    assert html_text.count('<math xmlns="http://www.w3.org/1998/Math/MathML"') == blocks
    for latex in ("\\left", "\\frac", "\\begin{", "\\sin{", "$$", 'class="math latex"'):
        assert latex not in html_text, latex


@pytest.mark.parametrize(
    ("name", "changes", "says"),
    [
        # law (7) never ran: its commutation has nothing to judge (was a TypeError)
        ("paper_ib", {"duration": 0.3}, "Law (7) never ran"),
        # camera 1 at the target: no true tensor, no |C1| (was a ZeroDivisionError)
        ("ib_polar", {"duration": 0.5, "robot__x0": (0.0, 0.0, 0.0)}, "at the target"),
        # within round-off of it: the same (the bound read 8e11, "condition fails")
        (
            "ib_polar",
            {"duration": 0.5, "robot__x0": (1e-12, 0.0, 0.2)},
            "at the target",
        ),
    ],
)
def test_a_report_of_a_short_or_degenerate_run_says_why_it_fails(
    tmp_path, name, changes, says
):
    """The review: runs that simulate accepts crashed the report."""
    sc = load_scenario(ROOT / f"sims/{name}.toml").with_overrides(**changes)
    rec = RunRecord.from_result(simulate(sc), name=name)
    build_report(rec, tmp_path, compare_variants=False, counterexample=True)
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert data["passed"] is False
    details = [v["detail"] for v in data["verdicts"] if not v["passed"]]
    assert any(says in d for d in details), details
    assert (tmp_path / "tensor.png").is_file()


def test_a_counter_example_not_shown_does_not_fail_a_good_run(tmp_path):
    """A newcomer's polar-law run converged, yet its report said FAIL: erratum E2
    (the sliding-mode law's) was not shown from its start. A counter-example is no
    property of the run: SHOWN or NOT SHOWN, outside the run's PASS or FAIL. From
    phi1 = 0 the erratum is harmless (theory E2), so it is not shown there."""
    sc = load_scenario(ROOT / "sims/ib_polar.toml").with_overrides(
        robot__x0=(0.0, -1.35, 0.0)
    )
    rec = RunRecord.from_result(simulate(sc), name="polar_phi1_0")
    build_report(rec, tmp_path, compare_variants=False, counterexample=True)
    data = json.loads((tmp_path / "analysis.json").read_text())
    e2 = next(v for v in data["verdicts"] if v["key"] == "counterexample.E2")
    assert e2["passed"] is False and e2["kind"] == "demo"
    assert e2["label"] == "NOT SHOWN"
    assert data["passed"] is True and data["failing"] == []  # every check passes
    md = (tmp_path / "report.md").read_text()
    head = md.splitlines()[2]
    assert head.startswith("Source: `polar_phi1_0`. **PASS**") and "FAIL" not in head
    assert "0 of 1 counter-examples shown" in head
    assert "**NOT SHOWN**" in md
