"""ROS 2 bags: a simulated run out (tt1d simulate --bag) and back in (tt1d replay)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader  # the [ros] extra, which [test] includes

from tt1d_ctrl.cli.main import main

SIMS = Path(__file__).resolve().parent.parent / "sims"


#: The robot's limits in every paper file (v_max_mps, omega_max_radps): the bag's
#: /cmd_vel holds the executed, clipped command; replay writes the law's.
LIMITS = np.array([0.5, 1.0])


def _sent(out: Path) -> tuple[np.ndarray, set]:
    """A replay's commands.csv as the robot would execute them, (n, 2), and its
    statuses."""
    rows = np.genfromtxt(out / "commands.csv", delimiter=",", names=True, dtype=None,
                         encoding=None)  # fmt: skip
    cmd = np.column_stack((rows["v_mps"], rows["omega_radps"]))
    return np.clip(cmd, -LIMITS, LIMITS), set(rows["status"])


def _recorded_run(base: Path, scenario: str, duration: str) -> Path:
    """``tt1d simulate SCENARIO --duration D --bag`` into ``base``; the bag."""
    bag = base / "run.mcap"
    args = ["simulate", str(SIMS / scenario), "--duration", duration, "--quiet"]
    assert main([*args, "--out", str(base / "run"), "--bag", str(bag)]) == 0
    return bag


def _topics(bag: Path) -> dict[str, tuple[str, int]]:
    with AnyReader([bag]) as r:
        return {c.topic: (c.msgtype, c.msgcount) for c in r.connections}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 3 s rendered IB run (30 frames) with its bag."""
    base = tmp_path_factory.mktemp("bags")
    return base, _recorded_run(base, "paper_ib_rendered.toml", "3")


def test_the_bag_holds_every_topic(rendered):
    base, bag = rendered
    topics = _topics(bag)
    steps = 30
    expected = {
        "/camera/image_raw": ("sensor_msgs/msg/Image", steps),
        "/camera/camera_info": ("sensor_msgs/msg/CameraInfo", steps),
        "/cmd_vel": ("geometry_msgs/msg/TwistStamped", steps),
        "/odom": ("nav_msgs/msg/Odometry", steps + 1),
        "/tt1d/true_pose": ("geometry_msgs/msg/PoseStamped", steps + 1),
        "/tf": ("tf2_msgs/msg/TFMessage", steps + 1),
        "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
        "/tt1d/tensor": ("std_msgs/msg/Float64MultiArray", steps),
        "/tt1d/outputs": ("std_msgs/msg/Float64MultiArray", steps),
        "/tt1d/scenario": ("std_msgs/msg/String", 1),
        "/tt1d/reference/target": ("sensor_msgs/msg/Image", 1),
        "/tt1d/reference/initial": ("sensor_msgs/msg/Image", 1),
    }
    assert topics == expected
    u = np.load(base / "run" / "arrays.npz")["u"]
    x = np.load(base / "run" / "arrays.npz")["x"]
    with AnyReader([bag]) as r:
        conns = {c.topic: c for c in r.connections}
        cmds = [r.deserialize(raw, c.msgtype) for c, _, raw in
                r.messages(connections=[conns["/cmd_vel"]])]  # fmt: skip
        poses = [r.deserialize(raw, c.msgtype) for c, _, raw in
                 r.messages(connections=[conns["/tt1d/true_pose"]])]  # fmt: skip
        info = next(
            r.deserialize(raw, c.msgtype)
            for c, _, raw in r.messages(connections=[conns["/camera/camera_info"]])
        )
    np.testing.assert_array_equal([[m.twist.linear.x, m.twist.angular.z]
                                   for m in cmds], u)  # fmt: skip
    # the package's heading phi (CCW from +y) is ROS yaw phi + pi/2 (x forward)
    yaw = [2 * np.arctan2(m.pose.orientation.z, m.pose.orientation.w) for m in poses]
    np.testing.assert_allclose(np.unwrap(yaw) - np.pi / 2, np.unwrap(x[:, 2]),
                               atol=1e-12)  # fmt: skip
    assert info.distortion_model == "omnidir_mei" and len(info.d) == 5


def test_a_replayed_rendered_run_gives_the_simulated_commands(rendered, tmp_path):
    base, bag = rendered
    out = tmp_path / "replay"
    assert main(["replay", str(bag), "--out", str(out)]) == 0
    sent, status = _sent(out)
    np.testing.assert_allclose(sent, np.load(base / "run" / "arrays.npz")["u"],
                               atol=1e-9)  # fmt: skip
    assert status == {"ok"}
    assert {p.name for p in out.iterdir()} == {
        "commands.csv", "tensor.csv", "replay.mcap", "report.md"}  # fmt: skip
    assert _topics(out / "replay.mcap")["/cmd_vel"] == (
        "geometry_msgs/msg/TwistStamped", 30)  # fmt: skip
    assert "max 0 m/s" in (out / "report.md").read_text()


def test_a_pb_run_with_the_ideal_sensor_carries_bearings_and_the_estimate(tmp_path):
    bag = _recorded_run(tmp_path, "paper_pb.toml", "5")
    topics = _topics(bag)
    assert topics["/tt1d/bearings"] == ("std_msgs/msg/Float64MultiArray", 10)
    assert topics["/tt1d/estimate"] == (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        11,
    )
    assert "/camera/image_raw" not in topics
    with AnyReader([bag]) as r:
        (c,) = [c for c in r.connections if c.topic == "/tt1d/scenario"]
        ((_, _, raw),) = list(r.messages(connections=[c]))
        assert json.loads(r.deserialize(raw, c.msgtype).data)["scheme"] == "pb"
    # replayed from its bearings (the fixed views in /tt1d/reference/bearings)
    sent, est = _replayed(bag, tmp_path / "replay")
    run = np.load(tmp_path / "run" / "arrays.npz")
    np.testing.assert_allclose(sent, run["u"], atol=1e-9)
    np.testing.assert_allclose(est, run["x_hat"][:-1], atol=1e-9)
    # without the fixed views the current view's bearings cannot be used: refused
    old = tmp_path / "old"
    _rewrite(bag, old, without="/tt1d/reference/bearings")
    assert main(["replay", str(old), "--out", str(tmp_path / "no")]) == 2
    assert not (tmp_path / "no").exists()


def _write_bag(path: Path, encoding: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tt1d_ctrl.bags import messages as msg

    ts = msg.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        img = msg.image(ts, 0.0, np.zeros((4, 4), np.uint8))
        img.encoding = encoding
        c = w.add_connection("/camera/image_raw", msg.TYPES["image"], typestore=ts)
        w.write(c, 0, ts.serialize_cdr(img, msg.TYPES["image"]))
        o = w.add_connection("/odom", msg.TYPES["odom"], typestore=ts)
        w.write(o, 0, ts.serialize_cdr(msg.odometry(ts, 0.0, np.zeros(3), 0, 0),
                                       msg.TYPES["odom"]))  # fmt: skip
        ref = w.add_connection(
            "/tt1d/reference/target", msg.TYPES["image"], typestore=ts
        )
        w.write(ref, 0, ts.serialize_cdr(img, msg.TYPES["image"]))


def test_bad_bags_are_refused_in_one_line(rendered, tmp_path, capsys):
    _, bag = rendered
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(bag.read_bytes()[:200_000])
    float_images = tmp_path / "float"
    _write_bag(float_images, "32FC1")
    cases = [
        ([str(tmp_path / "missing.mcap")], "no such bag"),
        ([str(truncated)], "cannot read the bag"),
        ([str(bag), "--image-topic", "/nope"], "no topic /nope (--image-topic)"),
        ([str(bag), "--odom-topic", "/nope"], "no topic /nope (--odom-topic)"),
        ([str(float_images)], "image encoding '32FC1' is not supported"),
    ]
    for args, says in cases:
        out = tmp_path / "out"
        assert main(["replay", *args, "--out", str(out)]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], (args, err)
        assert not out.exists()  # nothing half-written
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_replay_force_replaces_its_own_files_only(tmp_path, capsys, monkeypatch):
    """--force writes into a non-empty folder (the current one too): the replay's
    files are replaced, a stale one of an earlier replay removed, the user's kept;
    an --out whose file would be the bag itself is refused."""
    bag = _recorded_run(tmp_path, "paper_ib.toml", "1")
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "estimate.csv").write_text("an earlier PB replay's")
    assert main(["replay", str(bag), "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err
    monkeypatch.chdir(out)
    assert main(["replay", str(bag), "--out", ".", "--force"]) == 0
    written = {"commands.csv", "tensor.csv", "replay.mcap", "report.md"}
    assert {p.name for p in out.iterdir()} == {"notes.txt", *written}
    assert (out / "notes.txt").read_text() == "mine"
    assert _sent(out)[0].shape == (10, 2)
    mcap = tmp_path / "replay.mcap"
    bag.rename(mcap)
    assert main(["replay", str(mcap), "--out", str(tmp_path), "--force"]) == 2
    assert "would replace the bag's replay.mcap" in capsys.readouterr().err
    assert mcap.exists()


def test_simulate_refuses_a_bag_it_cannot_write_before_running(tmp_path, capsys):
    sim = ["simulate", str(SIMS / "paper_ib.toml"), "--out", str(tmp_path / "r")]
    assert main([*sim, "--bag", str(tmp_path / "run.bag")]) == 2
    assert "expected a .mcap file" in capsys.readouterr().err
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"mine")
    assert main([*sim, "--bag", str(existing)]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert existing.read_bytes() == b"mine" and not (tmp_path / "r").exists()


def test_compressed_images_replay_the_same(rendered, tmp_path):
    """The same run with its images PNG-compressed (sensor_msgs/CompressedImage, as
    image_transport records them), the scenario given as a file: the same commands."""
    import cv2
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tt1d_ctrl.bags import messages as msg

    base, bag = rendered
    ts = msg.typestore()
    out_bag = tmp_path / "compressed"
    with (
        AnyReader([bag]) as r,
        Writer(out_bag, version=9, storage_plugin=StoragePlugin.MCAP) as w,
    ):
        conns: dict = {}
        for c, t, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            topic, kind = c.topic, c.msgtype
            if topic == "/camera/image_raw":
                img = np.asarray(m.data, np.uint8).reshape(m.height, m.width)
                ok, png = cv2.imencode(".png", img)
                assert ok
                kind = "sensor_msgs/msg/CompressedImage"
                topic = "/camera/image_raw/compressed"
                m = ts.types[kind](header=m.header, format="png", data=png.ravel())
            if topic == "/tt1d/scenario":
                continue  # the scenario comes from the file
            if topic not in conns:
                conns[topic] = w.add_connection(topic, kind, typestore=ts)
            w.write(conns[topic], t, ts.serialize_cdr(m, kind))
    out = tmp_path / "replay"
    args = ["replay", str(out_bag), "--image-topic", "/camera/image_raw/compressed"]
    scenario = ["--scenario", str(SIMS / "paper_ib_rendered.toml")]
    assert main([*args, *scenario, "--out", str(out)]) == 0
    sent, _ = _sent(out)
    np.testing.assert_allclose(sent, np.load(base / "run" / "arrays.npz")["u"],
                               atol=1e-9)  # fmt: skip


@pytest.fixture(scope="module")
def pb_rendered(tmp_path_factory):
    """An 8 s rendered PB run (16 frames at Ts = 0.5 s) with its bag."""
    base = tmp_path_factory.mktemp("pb_bags")
    return base, _recorded_run(base, "paper_pb_rendered.toml", "8")


def _rewrite(bag: Path, out: Path, *, drop_image: int | None = None, shift=0.0,
             images_first: bool = False, without: str = "") -> None:  # fmt: skip
    """A copy of ``bag``: an image dropped, all times shifted (s), each image written
    before the other messages of its time, or a topic left out."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tt1d_ctrl.bags import messages as msg

    ts = msg.typestore()
    with AnyReader([bag]) as r:
        items = [(c.topic, c.msgtype, t, r.deserialize(raw, c.msgtype))
                 for c, t, raw in r.messages()]  # fmt: skip
    if images_first:
        items.sort(key=lambda it: (it[2], it[0] != "/camera/image_raw"))
    k = -1
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict = {}
        for topic, kind, t, m in items:
            if topic == without:
                continue
            if topic == "/camera/image_raw":
                k += 1
                if k == drop_image:
                    continue
            if topic not in conns:
                conns[topic] = w.add_connection(topic, kind, typestore=ts)
            w.write(conns[topic], t + round(shift * 1e9), ts.serialize_cdr(m, kind))


def _replayed(bag: Path, out: Path):
    assert main(["replay", str(bag), "--out", str(out)]) == 0
    sent, _ = _sent(out)
    est = np.genfromtxt(out / "estimate.csv", delimiter=",", names=True)
    return sent, np.column_stack((est["x_m"], est["y_m"], est["phi_rad"]))


def test_a_replayed_pb_run_gives_its_commands_and_estimates(pb_rendered, tmp_path):
    """With the odometry in play (the PB filter predicts with it): the same commands
    and estimates, also with the images stored before the odometry of their time and
    with a clock since the epoch (as real bags have)."""
    base, bag = pb_rendered
    run = np.load(base / "run" / "arrays.npz")
    u, x_hat = run["u"], run["x_hat"][:-1]
    for name, kw in (("as is", {}), ("images first", {"images_first": True}),
                     ("epoch", {"shift": 1.7e9})):  # fmt: skip
        src = bag
        if kw:
            src = tmp_path / name.replace(" ", "_")
            _rewrite(bag, src, **kw)
        sent, est = _replayed(src, tmp_path / f"out_{name.replace(' ', '_')}")
        np.testing.assert_allclose(sent, u, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(est, x_hat, atol=1e-9, err_msg=name)


def test_a_dropped_frame_is_coasted_through(pb_rendered, tmp_path):
    """One image of the PB bag missing: the filter predicts over the gap with the
    odometry it has (measured: 2.1 cm from the full run's estimate just after the gap,
    one update fewer; back within 0.6 cm at the end)."""
    base, bag = pb_rendered
    x_hat = np.load(base / "run" / "arrays.npz")["x_hat"][:-1]
    src = tmp_path / "dropped"
    _rewrite(bag, src, drop_image=6)
    _, est = _replayed(src, tmp_path / "out")
    assert _sent(tmp_path / "out")[1] == {"ok"} and len(est) == len(x_hat) - 1
    kept = np.delete(x_hat, 6, axis=0)
    gap = np.hypot(*(est[:, :2] - kept[:, :2]).T)
    assert gap.max() < 0.03 and gap[-1] < 0.01


def test_wrong_topic_types_are_refused_in_one_line(rendered, tmp_path, capsys):
    _, bag = rendered
    for args, says in (
        (["--image-topic", "/tt1d/tensor"], "carries std_msgs/msg/Float64MultiArray"),
        (["--odom-topic", "/cmd_vel"], "not nav_msgs/Odometry"),
    ):
        assert main(["replay", str(bag), *args, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err


def test_a_ros1_bag_replays_the_same(rendered, tmp_path):
    """The rendered run's bag converted to ROS 1 (rosbags.convert): same commands."""
    from rosbags.convert import convert
    from rosbags.typesys import Stores, get_typestore

    base, bag = rendered
    ros1 = tmp_path / "run.bag"
    convert([bag], ros1, "sqlite3", 8, None, "file",
            get_typestore(Stores.ROS2_JAZZY), get_typestore(Stores.ROS1_NOETIC),
            [], [], [], [])  # fmt: skip
    out = tmp_path / "replay"
    assert main(["replay", str(ros1), "--out", str(out)]) == 0
    sent, _ = _sent(out)
    np.testing.assert_allclose(sent, np.load(base / "run" / "arrays.npz")["u"],
                               atol=1e-9)  # fmt: skip


def test_options_a_bearings_bag_cannot_use_are_said(tmp_path, capsys):
    # --camera, --target and --image-topic on a bag of bearings, and an IB scenario
    # over a PB bag: each said in one warning line (they were silently ignored).
    from tt1d_ctrl.bags.replay import replay_bag

    bag = _recorded_run(tmp_path, "paper_pb.toml", "2")
    res = replay_bag(
        bag,
        camera=tmp_path / "none.yml",
        target=tmp_path / "none.png",
        image_topic="/nope",
    )
    assert res.warnings == [
        "--camera, --target, --image-topic ignored: the bag holds the ideal "
        "sensor's bearings (/tt1d/bearings), not images"
    ]
    res = replay_bag(bag, scenario=SIMS / "ib_polar.toml")
    assert res.warnings == [
        "--scenario is IB but the bag was recorded with the PB scheme"
    ]
