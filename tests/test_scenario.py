"""Tests of tt1d_ctrl.sim.scenario: loading, unit conversion, validation, overrides."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tomllib
from pathlib import Path

import pytest

from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.scenario_io import load_scenario, parse_scenario

SIMS = Path(__file__).resolve().parent.parent / "sims"
FILES = {"ib": SIMS / "paper_ib.toml", "pb": SIMS / "paper_pb.toml"}


def raw(scheme: str) -> dict:
    """The parsed TOML of a paper scenario, as written (degrees, units in keys)."""
    return tomllib.loads(FILES[scheme].read_text())


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def to_toml(data: dict) -> str:
    """Write a scenario dict (scalars and one level of tables) back to TOML."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for name, table in data.items():
        if isinstance(table, dict):
            lines.append(f"\n[{name}]")
            lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(to_toml(data))
    return path


# Loading and units


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_paper_scenarios_load(scheme):
    sc = load_scenario(FILES[scheme])
    assert isinstance(sc, Scenario)
    assert sc.scheme == scheme
    assert sc.duration == raw(scheme)["duration_s"]


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_units_converted_to_si_and_radians(scheme):
    sc, data = load_scenario(FILES[scheme]), raw(scheme)
    deg = math.pi / 180
    x, y, phi_deg = data["robot"]["x0"]
    assert sc.robot.x0 == pytest.approx((x, y, phi_deg * deg), rel=1e-15, abs=0)
    assert sc.sensor.noise == pytest.approx(
        data["sensor"]["noise_deg"] * deg, rel=1e-15
    )
    assert sc.sensor.ransac_threshold == pytest.approx(
        data["sensor"]["ransac_threshold_deg"] * deg, rel=1e-15
    )
    assert sc.tolerances.orientation == pytest.approx(
        data["tolerances"]["orientation_deg"] * deg, rel=1e-15
    )
    assert sc.tolerances.position == data["tolerances"]["position_m"]
    assert sc.robot.ell == data["robot"]["ell_m"]
    if scheme == "pb":
        sx, sy, sphi = data["pb"]["prior_sigma"]
        assert sc.pb.prior_sigma == pytest.approx((sx, sy, sphi * deg), rel=1e-15)
        px, py, pphi = data["pb"]["process_sigma"]
        assert sc.pb.process_sigma == pytest.approx((px, py, pphi * deg), rel=1e-15)
        assert sc.pb.k == tuple(data["pb"]["k"])
    else:
        assert sc.ib.phi1 == pytest.approx(data["ib"]["phi1_deg"] * deg, rel=1e-15)
        assert sc.ib.kappa == tuple(data["ib"]["kappa"])


def test_paper_ib_start_is_the_papers_start():
    # The paper's image-based experiment starts at (-0.55, -1.35, -35 deg):
    # theory §10 A.
    sc = load_scenario(FILES["ib"])
    assert sc.robot.x0 == pytest.approx((-0.55, -1.35, math.radians(-35.0)), rel=1e-15)
    assert sc.robot.x0[2] == pytest.approx(-0.6108652381980153, rel=1e-15)
    assert sc.sensor.noise == pytest.approx(0.0034906585039886592, rel=1e-15)


@pytest.mark.parametrize("scheme", ["ib", "pb"])
def test_writer_round_trip(scheme, tmp_path):
    # The TOML writer of these tests reproduces the paper scenarios exactly, so the
    # failures below come from the one change each case makes.
    assert load_scenario(write(tmp_path, raw(scheme))) == load_scenario(FILES[scheme])


def test_scalar_gain_broadcasts_to_both_channels(tmp_path):
    data = raw("ib")
    data["ib"]["kappa"] = 0.3
    assert load_scenario(write(tmp_path, data)).ib.kappa == (0.3, 0.3)


# Validation: every error names its key


def _set(table: str | None, key: str, value):
    def change(data: dict) -> None:
        (data if table is None else data[table])[key] = value

    return change


def _delete(table: str | None, key: str):
    def change(data: dict) -> None:
        del (data if table is None else data[table])[key]

    return change


NAN, INF = float("nan"), float("inf")

INVALID = [
    # (id, scheme, change, key the message must name)
    ("unknown-top-level", "ib", _set(None, "colour", "red"), "colour"),
    ("unknown-in-table", "ib", _set("robot", "wheel_m", 0.05), "robot.wheel_m"),
    ("unknown-table", "pb", _set(None, "mpc", {"horizon": 10}), "mpc"),
    ("string-for-number", "ib", _set("robot", "v_max_mps", "fast"), "robot.v_max_mps"),
    ("string-in-pose", "ib", _set("robot", "x0", [-0.55, "a", -35.0]), "robot.x0"),
    ("bool-for-number", "pb", _set("pb", "Ts_s", True), "pb.Ts_s"),
    ("float-for-integer", "ib", _set("scene", "count", 2.5), "scene.count"),
    ("string-for-integer", "ib", _set(None, "seed", "zero"), "seed"),
    ("nan", "ib", _set("sensor", "noise_deg", NAN), "sensor.noise_deg"),
    ("nan-in-pose", "pb", _set("robot", "x0", [NAN, -1.8, 0.0]), "robot.x0"),
    ("nan-in-pair", "ib", _set("ib", "lambda", [2.0, NAN]), "ib.lambda"),
    ("inf", "ib", _set("ib", "tau_s", INF), "ib.tau_s"),
    ("negative-kappa", "ib", _set("ib", "kappa", [-0.1, 0.1]), "ib.kappa"),
    ("negative-k_v", "ib", _set("ib", "k_v_mps", -0.1), "ib.k_v_mps"),
    ("zero-lambda", "ib", _set("ib", "lambda", [2.0, 0.0]), "ib.lambda"),
    ("negative-pb-k", "pb", _set("pb", "k", [0.4, -0.4]), "pb.k"),
    ("negative-noise", "pb", _set("sensor", "noise_deg", -0.2), "sensor.noise_deg"),
    ("short-pose", "ib", _set("robot", "x0", [-0.55, -1.35]), "robot.x0"),
    (
        "long-pose",
        "pb",
        _set("pb", "prior_pose", [0.0, -1.8, 0.0, 1.0]),
        "pb.prior_pose",
    ),
    ("long-pair", "ib", _set("ib", "kappa", [0.1, 0.1, 0.1]), "ib.kappa"),
    ("bad-scheme", "ib", _set(None, "scheme", "mpc"), "scheme"),
    ("bad-switching", "ib", _set("ib", "switching", "tanh"), "ib.switching"),
    ("bad-decoupling", "ib", _set("ib", "decoupling", "C"), "ib.decoupling"),
    ("bad-sensor-mode", "pb", _set("sensor", "mode", "exact"), "sensor.mode"),
    ("bad-filter", "pb", _set("pb", "filter", "pf"), "pb.filter"),
    ("pb-k-Ts-equals-2", "pb", _set("pb", "k", [4.0, 0.4]), "pb.k"),
    ("pb-k-Ts-above-2", "pb", _set("pb", "k", [0.4, 10.0]), "pb.k"),
    ("pb-ell-zero", "pb", _set("robot", "ell_m", 0.0), "robot.ell_m"),
    ("missing-x0", "ib", _delete("robot", "x0"), "robot.x0"),
    ("missing-scheme", "pb", _delete(None, "scheme"), "scheme"),
    ("missing-robot", "pb", _delete(None, "robot"), "robot"),
    (
        "camera1-pose-without-pose",
        "ib",
        _set("scene", "camera1", "pose"),
        "camera1_pose",
    ),
    ("radii-reversed", "ib", _set("scene", "radius_min_m", 6.0), "scene.radius_min_m"),
]


@pytest.mark.parametrize(
    ("scheme", "change", "key"),
    [pytest.param(s, c, k, id=i) for i, s, c, k in INVALID],
)
def test_invalid_scenario_raises_value_error_naming_the_key(
    scheme, change, key, tmp_path
):
    data = copy.deepcopy(raw(scheme))
    change(data)
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=re.escape(key)) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message  # the file, then the key
    # The key is named in the statement itself, not only in a list of expected keys.
    assert key in message.split(";")[0]
    assert "\n" not in message  # one line
    # parse_scenario on the same data names the key without the file.
    with pytest.raises(ValueError, match=re.escape(key)):
        parse_scenario(tomllib.loads(path.read_text()))


def test_pb_k_ts_just_below_two_is_accepted(tmp_path):
    data = raw("pb")
    data["pb"]["k"] = [3.99, 0.4]  # k Ts = 1.995 < 2
    assert load_scenario(write(tmp_path, data)).pb.k == (3.99, 0.4)


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "no_such_scenario.toml"
    with pytest.raises(ValueError, match=re.escape(str(path))):
        load_scenario(path)
    with pytest.raises(ValueError, match="no such scenario file"):
        load_scenario(tmp_path)  # a directory is not a scenario file either


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('scheme = "ib"\nduration_s = \n[robot\n')
    with pytest.raises(ValueError, match=re.escape(str(path))) as info:
        load_scenario(path)
    assert "TOML" in str(info.value)


# Overrides


def test_with_overrides_returns_new_frozen_scenario_and_keeps_original():
    sc = load_scenario(FILES["ib"])
    pristine = load_scenario(FILES["ib"])
    new = sc.with_overrides(
        seed=7,
        sensor__noise=0.0,
        robot__x0=(0.3, -1.2, 0.5),
        robot__ell=0.05,
        ib__switching="saturation",
    )
    assert new is not sc and new != sc
    assert new.seed == 7
    assert new.sensor.noise == 0.0
    assert new.robot.x0 == (0.3, -1.2, 0.5)  # SI units and radians, not degrees
    assert new.robot.ell == 0.05
    assert new.ib.switching == "saturation"
    # Everything not overridden is carried over.
    assert new.robot.v_max == sc.robot.v_max
    assert new.sensor.mode == sc.sensor.mode
    assert new.pb == sc.pb and new.scene == sc.scene
    # The original is untouched.
    assert sc == pristine
    assert sc.seed == 0
    assert sc.robot.x0 == pytest.approx((-0.55, -1.35, math.radians(-35.0)))
    assert sc.ib.switching == "sign"
    # Both are frozen, at the top and in the tables.
    with pytest.raises(dataclasses.FrozenInstanceError):
        new.seed = 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        new.robot.x0 = (0.0, 0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.sensor.noise = 1.0


def test_with_overrides_without_changes_is_equal():
    sc = load_scenario(FILES["pb"])
    assert sc.with_overrides() == sc
    assert hash(sc.with_overrides()) == hash(sc)


# Validation of programmatic overrides and of the cross-field rules.


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"sensor__noise": -0.01}, "sensor.noise_deg"),
        ({"scene__count": 3}, "scene.count"),
        ({"ib__switching": "tanh"}, "ib.switching"),
        ({"pb__prior_sigma": (0.0, 0.05, 0.03)}, "pb.prior_sigma"),
        ({"ib__bootstrap_v": 2.0}, "ib.bootstrap_v_mps"),
        ({"scene__height": (2.0, 1.0)}, "scene.height_m"),
    ],
)
def test_with_overrides_validates(changes, key):
    sc = load_scenario(SIMS / "paper_ib.toml")
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        sc.with_overrides(**changes)


def test_with_overrides_unknown_field_is_a_value_error():
    sc = load_scenario(SIMS / "paper_ib.toml")
    with pytest.raises(ValueError, match="robot__nope"):
        sc.with_overrides(robot__nope=1.0)


def test_pb_start_abeam_of_target_is_rejected():
    sc = load_scenario(SIMS / "paper_pb.toml")
    with pytest.raises(ValueError, match="y = 0"):
        sc.with_overrides(robot__x0=(0.5, 0.0, 0.0))
    with pytest.raises(ValueError, match="k \\* Ts"):
        sc.with_overrides(pb__k=(4.0, 0.4))


def test_a_run_folder_written_before_new_keys_is_rebuilt_as_it_ran():
    # A scenario.json of a run made before the IB settling and the PB filter's
    # camera-1 state existed lacks those keys: they take the values of the law that
    # made the run, not today's defaults.
    import dataclasses

    from tt1d_ctrl.sim.scenario_io import scenario_from_dict

    data = dataclasses.asdict(load_scenario(FILES["pb"]))
    for table, keys in {
        "ib": ("phi1_source", "settle_layer", "step2_distance", "step2_median"),
        "pb": ("prior_error", "camera1_state", "orientation_gain"),
    }.items():
        for k in keys:
            del data[table][k]
    old = scenario_from_dict(data)
    assert (old.ib.phi1_source, old.ib.settle_layer, old.ib.step2_median) == (
        "given",
        0.0,
        1,
    )
    assert old.pb.camera1_state == "known" and old.pb.orientation_gain == 0.0
    assert old.pb.prior_error == "none"
    # A complete scenario.json keeps its own values.
    new = scenario_from_dict(dataclasses.asdict(load_scenario(FILES["pb"])))
    assert new.pb.camera1_state == "estimated" and new.pb.orientation_gain == 1.0


def test_overrides_check_poses_and_name_the_fields():
    # A newcomer's findings: a start of 2 or 4 numbers was accepted (the error came
    # at the run's start), a list failed with a TypeError's text, and an unknown
    # field gave the dataclass's constructor message.
    from pathlib import Path

    import numpy as np

    from tt1d_ctrl.sim.scenario_io import load_scenario

    root = Path(__file__).resolve().parent.parent
    sc = load_scenario(root / "sims" / "paper_ib.toml")
    for bad in ((0.0, 0.0), (1.0, 2.0, 3.0, 4.0)):
        with pytest.raises(ValueError, match=r"robot\.x0 = .*expected a pose of 3"):
            sc.with_overrides(robot__x0=bad)
    assert sc.with_overrides(robot__x0=[0.1, -1.8, 0.2]).robot.x0 == (0.1, -1.8, 0.2)
    start = np.array([0.1, -1.8, 0.2])  # NumPy arrays too, points as well
    assert sc.with_overrides(robot__x0=start).robot.x0 == (0.1, -1.8, 0.2)
    pts = np.array([[2.0, 1.0, 0.0], [-2.0, 1.5, 0.0], [1.0, 3.0, 0.0]] * 3)
    pts[:, 0] += np.arange(9)  # nine distinct landmarks
    pb = load_scenario(root / "sims" / "paper_pb.toml").with_overrides(
        scene__points=pts
    )
    assert len(pb.scene.landmarks()) == 9
    with pytest.raises(ValueError, match=r"robot has no field 'x00' \(x0, ell,"):
        sc.with_overrides(robot__x00=(0.0, -1.0, 0.0))
    with pytest.raises(ValueError, match=r"no table 'nope' \(tables: robot,"):
        sc.with_overrides(nope__x=1)


def test_a_duration_beyond_the_step_limit_is_refused_before_allocating():
    # 10^9 s at 10 Hz would need arrays of tens of GiB: a one-line ValueError naming
    # duration_s and the limit, not a MemoryError from NumPy.
    from tt1d_ctrl.sim.scenario import MAX_STEPS

    sc = load_scenario(SIMS / "ib_polar.toml")
    with pytest.raises(ValueError, match=r"duration_s = 1e\+09 s is 1e\+10 control"):
        sc.with_overrides(duration=1e9)
    sc.with_overrides(duration=MAX_STEPS * sc.period)  # the limit itself: a run
    with pytest.raises(ValueError, match="at most 1e\\+07 steps"):
        sc.with_overrides(duration=MAX_STEPS * sc.period * (1 + 1e-6))
    # and a copy made without with_overrides is checked as well
    with pytest.raises(ValueError, match="duration_s = nan: expected a finite"):
        dataclasses.replace(sc, duration=math.nan)


def test_an_unknown_key_given_by_set_is_blamed_on_the_set(tmp_path):
    with pytest.raises(ValueError, match=r"with --set camera\.fov: unknown key"):
        load_scenario(SIMS / "paper_ib_perspective.toml", {"camera.fov": 60})
    # the review: an unknown table, and a cross-field rule naming the --set's key
    with pytest.raises(ValueError, match=r"with --set foo\.bar: unknown key 'foo'"):
        load_scenario(SIMS / "ib_polar.toml", {"foo.bar": 1})
    with pytest.raises(ValueError, match=r"with --set robot\.v_max_mps: ib\.boot"):
        load_scenario(SIMS / "ib_polar.toml", {"robot.v_max_mps": 0.01})
    # a bad file with an unrelated --set is the file's fault
    bad = tmp_path / "bad.toml"
    bad.write_text((SIMS / "ib_polar.toml").read_text() + "\n[foo]\nbar = 1\n")
    with pytest.raises(ValueError, match=r"bad\.toml: unknown key 'foo'"):
        load_scenario(bad, {"foo.baz": 1})
    # a key is named whole: a bad ib.polar_end_undetermined in the file is not an
    # --set of ib.polar_end (the second review), nor any message with "seed" a
    # --set seed
    worse = tmp_path / "worse.toml"
    worse.write_text(
        (SIMS / "ib_polar.toml")
        .read_text()
        .replace("[ib]", "[ib]\npolar_end_undetermined = -1")
    )
    with pytest.raises(ValueError, match=r"worse\.toml: ib\.polar_end_undetermined"):
        load_scenario(worse, {"ib.polar_end": 0.06, "seed": 3})


def test_a_run_folder_from_before_the_polar_law_reruns_its_law():
    # scenario.json of a run written before ib.law existed (the published paper_ib
    # run of commit eaec568): it ran the sliding mode, and is rebuilt so, not with
    # today's default polar law (the review: it reran under the polar law unsaid).
    from tt1d_ctrl.sim.scenario_io import load_scenario_json

    old = Path(__file__).parent / "data" / "scenario_before_ib_law.json"
    assert "law" not in json.loads(old.read_text())["ib"]
    sc = load_scenario_json(old)
    assert sc.ib.law == "sliding_mode"
