"""Components: the registry, the contracts, and the house knowing none by name."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tt1d_ctrl import registry
from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.assembly.design import design_warnings
from tt1d_ctrl.contracts import Column, FilterSpec, ImageLaw, LawSpec, PoseLaw
from tt1d_ctrl.errors import DesignWarning
from tt1d_ctrl.sim.outputs import trajectory_table
from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tt1d_ctrl"
PLUGIN = ROOT / "tests" / "data" / "plugin_law"

#: Where a component may be named: its own module, the registry. The filters'
#: implementations name filterpy's algorithms ("ekf", "ukf") in their own settings.
_OWN = ("components/", "registry.py", "filters/")


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if not rel.startswith("_generated/"):
            yield rel, ast.parse(path.read_text(encoding="utf-8"))


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            value = body[0].value
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                out.add(id(value))
    return out


def test_no_module_outside_the_components_names_one():
    names = set(registry.names("laws")) | set(registry.names("filters"))
    found = []
    for rel, tree in _modules():
        if rel.startswith(_OWN):
            continue
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and node.value in names
                and id(node) not in docs
            ):
                found.append(f"{rel}:{node.lineno} {node.value!r}")
    assert not found, f"components named outside their own modules: {found}"


def test_the_name_check_finds_a_name():
    # The check above is no check if it cannot see a name where one is.
    tree = ast.parse('def f(sc):\n    """polar"""\n    return sc.ib.law == "polar"\n')
    docs = _docstrings(tree)
    hits = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and n.value == "polar" and id(n) not in docs
    ]
    assert len(hits) == 1


def _layer(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def test_no_private_name_is_imported_across_a_layer():
    found = []
    for rel, tree in _modules():
        here = "tt1d_ctrl." + rel[:-3].replace("/", ".")
        for node in ast.walk(tree):
            if not (isinstance(node, ast.ImportFrom) and node.module):
                continue
            if not node.module.startswith("tt1d_ctrl"):
                continue
            private = [a.name for a in node.names if a.name.startswith("_")]
            private = [n for n in private if not n.startswith("__")]  # dunders
            if private and _layer(node.module) != _layer(here):
                found.append(f"{rel}:{node.lineno} {node.module} {private}")
    assert not found, f"private names imported across layers: {found}"


def test_builtin_specs_keep_their_contract():
    for name in registry.names("laws"):
        spec = registry.law_spec(name)
        assert isinstance(spec, LawSpec) and spec.name == name
        assert spec.scheme in ("ib", "pb") and spec.columns
        assert all(isinstance(c, Column) for c in spec.columns)
    for name in registry.names("filters"):
        assert isinstance(registry.filter_spec(name), FilterSpec)


@pytest.mark.parametrize(("name", "kind"), [("ib_polar", ImageLaw),
                                            ("paper_ib", ImageLaw),
                                            ("paper_pb", PoseLaw)])  # fmt: skip
def test_the_built_laws_keep_their_calling_shape(name, kind):
    from tt1d_ctrl.contracts import PoseFilter
    from tt1d_ctrl.sim.simulation import Run

    ctrl = Run(load_scenario(ROOT / "sims" / f"{name}.toml")).ctrl
    assert isinstance(ctrl.stepper.law, kind)
    if kind is PoseLaw:
        assert isinstance(ctrl.stepper.filter, PoseFilter)
    assert registry.names("laws", "pb") == ("io_linearizing",)


def test_an_unknown_or_misplaced_name_is_one_line():
    with pytest.raises(ValueError, match=r"ib\.law = 'nope': expected one of 'polar'"):
        load_scenario(ROOT / "sims" / "ib_polar.toml", {"ib.law": "nope"})
    with pytest.raises(ValueError, match="a law of the 'pb' scheme"):
        load_scenario(ROOT / "sims" / "ib_polar.toml", {"ib.law": "io_linearizing"})
    with pytest.raises(ValueError, match=r"pb\.filter = 'kalman'"):
        load_scenario(ROOT / "sims" / "paper_pb.toml", {"pb.filter": "kalman"})


@pytest.mark.parametrize("name", ["ib_polar", "paper_ib", "paper_pb"])
def test_trajectory_columns_are_the_laws_own(name):
    sc = load_scenario(ROOT / "sims" / f"{name}.toml").with_overrides(duration=3.0)
    res = simulate(sc)
    names, rows = trajectory_table(res)
    spec = law_of(sc)
    for i, column in enumerate(spec.columns):
        j = names.index(column.csv_name)
        logged = res.law[:, i]
        np.testing.assert_array_equal(rows[:-1, j], column.to_csv(logged))
    assert res.law.shape[1] == len(spec.columns)
    # the columns hold what the law's analyses read from its record's terms
    law = {c.name: res.law[:, i] for i, c in enumerate(spec.columns)}
    done = np.isfinite(res.law).all(axis=1)
    assert done.sum() >= 5  # PB: 6 steps of 0.5 s
    expected = {
        "polar": {"rho": res.outputs[:, 0], "alpha": res.outputs[:, 1],
                  "phi2": res.s[:, 0], "gamma": res.s[:, 1]},
        "sliding_mode": {"xi1": res.outputs[:, 0], "xi2": res.outputs[:, 1],
                         "xi1_ref": res.refs[:, 0], "xi2_ref": res.refs[:, 1],
                         "s1": res.s[:, 0], "s2": res.s[:, 1], "det_D": res.det},
        "io_linearizing": {"ref_x": res.refs[:, 0], "ref_y": res.refs[:, 1],
                           "error_x": res.s[:, 0], "error_y": res.s[:, 1]},
    }[spec.name]  # fmt: skip
    assert law.keys() == expected.keys()
    for key, values in expected.items():
        np.testing.assert_array_equal(law[key][done], values[done], err_msg=key)
    # IB: nothing logged while the straight bootstrap runs (NaN), the law's after
    if sc.scheme == "ib":
        boot = res.phase == 0
        assert boot.any() and np.isnan(res.law[boot]).all()
        assert np.isfinite(res.law[~boot]).all() and (~boot).any()


def test_simulate_raises_design_warnings():
    sc = load_scenario(ROOT / "sims" / "ib_polar.toml").with_overrides(
        robot__ell=0.1, duration=0.5
    )
    lines = design_warnings(sc)
    assert any("polar law assumes the camera on the axle" in x for x in lines)
    with pytest.warns(DesignWarning, match="camera on the axle"):
        simulate(sc)
    assert design_warnings(load_scenario(ROOT / "sims" / "ib_polar.toml")) == []


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The out-of-tree law package, installed (pip) into a folder on the path."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
         "--target", str(target), str(PLUGIN)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    sys.path.insert(0, str(target))
    registry._table.cache_clear()
    registry.spec.cache_clear()
    yield target
    sys.path.remove(str(target))
    for module in [m for m in sys.modules if m.startswith("tt1d_capped")]:
        del sys.modules[module]
    registry._table.cache_clear()
    registry.spec.cache_clear()


def _cli(args, target, cwd):
    env = {**os.environ, "PYTHONPATH": str(target), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "tt1d_ctrl.cli.main", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip


def _capped_file(tmp_path: Path, cap: float) -> Path:
    text = (ROOT / "sims" / "ib_polar.toml").read_text()
    path = tmp_path / "capped.toml"
    path.write_text(
        text.replace('law = "polar"', 'law = "capped_polar"', 1)
        + f"\n[capped_polar]\nv_cap_mps = {cap}\n"
    )
    return path


def test_a_plugin_law_runs_where_the_packages_do(plugin, tmp_path):
    assert "capped_polar" in registry.names("laws", "ib")
    cap = 0.12
    sc = load_scenario(_capped_file(tmp_path, cap))
    assert law_of(sc).label == "capped polar law" and sc.law_params.v_cap == cap
    res = simulate(sc)
    # its own table is read: the speed never exceeds the cap the polar law passes
    closed = res.phase != 0
    assert np.abs(res.u[:, 0]).max() <= cap + 1e-12
    assert np.abs(res.u[closed, 0]).max() == pytest.approx(cap)
    free = simulate(sc.with_overrides(ib__law="polar", law_params=None))
    assert np.abs(free.u[:, 0]).max() > 2 * cap  # the package's law: 0.245 m/s
    with pytest.raises(ValueError, match=r"capped_polar\.v_cap_mps = -1"):
        load_scenario(_capped_file(tmp_path, -1))

    # the CLI: simulate (with a bag), a sweep, a report, all selecting it by name
    path = _capped_file(tmp_path, cap)
    run = _cli(["simulate", str(path), "--out", "run", "--bag", "run.mcap",
                "--quiet"], plugin, tmp_path)  # fmt: skip
    assert run.returncode == 0, run.stderr  # ran to its end (14 s, capped: 0.12 m/s)
    header = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()[0]
    assert all(c.csv_name in header.split(",") for c in law_of(sc).columns)
    saved = json.loads((tmp_path / "run" / "scenario.json").read_text())
    assert saved["ib"]["law"] == "capped_polar"
    assert saved["law_params"] == {"v_cap": cap}
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "run.mcap"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/tt1d/outputs"]
        assert conns, "no outputs topic in the bag"
        _, _, raw = next(reader.messages(connections=conns))
        labels = [d.label for d in reader.deserialize(raw, conns[0].msgtype).layout.dim]
    assert "alpha_rad" in " ".join(labels)
    sweep = _cli(["sweep", str(path), "--runs", "3", "--out", "sweep",
                  "--set", "sweep.x_m=[-0.5, 0.5]"], plugin, tmp_path)  # fmt: skip
    assert sweep.returncode == 0, sweep.stderr
    assert (tmp_path / "sweep" / "campaign.json").is_file()
    report = _cli(["report", str(path), "--out", "rep", "--no-basin",
                   "--mc-runs", "0", "--no-variants"], plugin, tmp_path)  # fmt: skip
    assert report.returncode == 0, report.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    # its spec's verdicts (the polar law's, which it names) and its chattering variant
    assert "`ib.polar_lyapunov`" in md and "| `capped polar` |" in md
    # the rebuilt run is the plugin's: its folder's scenario.json
    again = _cli(["simulate", str(tmp_path / "run" / "scenario.json"), "--out",
                  "again", "--quiet"], plugin, tmp_path)  # fmt: skip
    assert again.returncode == 0, again.stderr
    a = json.loads((tmp_path / "run" / "summary.json").read_text())
    b = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert a["final_pose_m_m_deg"] == b["final_pose_m_m_deg"]
