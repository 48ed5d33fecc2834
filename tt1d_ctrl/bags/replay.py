"""The runtime controller over a recorded bag: what it would have sent.

:func:`replay_bag` reads a ROS 1 or ROS 2 bag (sqlite3 or MCAP) with ``rosbags``, steps
a :class:`~tt1d_ctrl.runtime.controller.RuntimeController` on every camera image
(raw or compressed) with the odometry the robot reported before it, and returns the
commands, the estimated tensor and, for PB, pose at each image. What the controller
needs beyond the images comes, in this order, from the options, else from the bag:

* the scheme, its law and the tracker's settings: ``scenario`` (a TOML file), else the
  bag's ``/tt1d/scenario`` (written by ``tt1d simulate --bag``), else the package's
  defaults (the image-based polar law; a PB replay needs the scenario's prior);
* the camera: ``camera`` (a ``cv2.omnidir`` calibration file), else the camera of
  the bag's own ``/tt1d/scenario``, else the bag's ``CameraInfo`` (with the default
  mirror mounting), else the ``scenario`` file's;
* the reference images: the bag's ``/tt1d/reference/target`` and ``initial`` (else
  ``target`` given as an image file, and the first frame as camera 1's view).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.bags.messages import phi_of_yaw, typestore
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.outdir import clear_own
from tt1d_ctrl.runtime.controller import RuntimeController, is_ok
from tt1d_ctrl.runtime.estimator import Estimator
from tt1d_ctrl.runtime.observation import Bearings, Image, Triplets
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.scenario_io import load_scenario, parse_scenario, scenario_from_dict
from tt1d_ctrl.sim.simulation import make_controller
from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.camera_params import known_camera
from tt1d_ctrl.vision.omni_calibration import load_omnidir_calibration
from tt1d_ctrl.vision.omni_camera import OmniCamera
from tt1d_ctrl.vision.tracker_factory import make_tracker

__all__ = ["REPLAY_FILES", "ReplayResult", "replay_bag", "write_replay"]

#: What :func:`write_replay` writes in its folder (``estimate.csv`` for PB,
#: ``report.md`` when the bag has a truth or commands): what ``--force`` replaces.
REPLAY_FILES = (
    "commands.csv", "tensor.csv", "estimate.csv", "replay.mcap", "report.md"
)  # fmt: skip

#: Raw image encodings read (grey, or colour converted to grey).
ENCODINGS = ("mono8", "bgr8", "rgb8", "bgra8", "rgba8")


@dataclass(slots=True)
class ReplayResult:
    """What the controller did over a bag (time-major lists, one row per image).

    ``t`` (s, the bag's clock), ``commands`` (v m/s, omega rad/s), ``status``,
    ``tensor`` (N, 8) and ``determined``; PB: ``estimate`` (x, y, phi) and the bag's
    ``true_pose`` at each image when it has one; ``recorded_cmd`` the bag's
    ``/cmd_vel`` at each image, when it has one. Frames the controller held or
    refused have a NaN tensor.
    """

    scheme: str
    t: list[float] = field(default_factory=list)
    commands: list[tuple[float, float]] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    tensor: list[NDArray[np.float64]] = field(default_factory=list)
    determined: list[bool] = field(default_factory=list)
    estimate: list[NDArray[np.float64]] = field(default_factory=list)
    covariance: list[NDArray[np.float64]] = field(default_factory=list)
    true_pose: list[NDArray[np.float64]] = field(default_factory=list)
    recorded_cmd: list[tuple[float, float]] = field(default_factory=list)
    final_true_pose: NDArray[np.float64] | None = None
    warnings: list[str] = field(default_factory=list)


def _reader(path: Path):
    ts = typestore()  # one line without rosbags
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise ValueError(f"{path}: no such bag")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise ValueError(
            f"{path}: not a ROS 2 bag folder (no metadata.yaml); expected a ROS 2 bag "
            "folder, a .mcap or .db3 file, or a ROS 1 .bag"
        )
    if path.is_file() and path.suffix not in (".mcap", ".db3", ".bag"):
        raise ValueError(
            f"{path}: expected a ROS 2 bag folder, a .mcap or .db3 file, or a ROS 1 "
            ".bag (the kind is read from the suffix)"
        )
    try:
        reader = AnyReader([path], default_typestore=ts)
        reader.open()
    except Exception as exc:  # rosbags raises several kinds for a broken file
        raise ValueError(
            f"{path}: cannot read the bag ({type(exc).__name__}: {exc})"
        ) from None
    return reader


def _decode(msgtype: str, m: Any, topic: str) -> NDArray[np.uint8]:
    if msgtype.endswith("CompressedImage"):
        img = cv2.imdecode(np.frombuffer(bytes(m.data), np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(
                f"{topic}: an image of format {m.format!r} cannot be decoded"
            )
        return np.asarray(img, np.uint8)
    if m.encoding not in ENCODINGS:
        raise ValueError(
            f"{topic}: image encoding {m.encoding!r} is not supported (expected one "
            f"of {', '.join(ENCODINGS)}, or a CompressedImage)"
        )
    channels = 1 if m.encoding == "mono8" else len(m.encoding) - 1
    data = np.asarray(m.data, np.uint8)
    rows = data.reshape(m.height, m.step)[:, : m.width * channels]
    img = rows.reshape(m.height, m.width, channels)
    if channels == 1:
        return np.ascontiguousarray(img[:, :, 0])
    code = {
        "bgr8": cv2.COLOR_BGR2GRAY, "rgb8": cv2.COLOR_RGB2GRAY,
        "bgra8": cv2.COLOR_BGRA2GRAY, "rgba8": cv2.COLOR_RGBA2GRAY,
    }[m.encoding]  # fmt: skip
    return np.asarray(cv2.cvtColor(img, code), np.uint8)


def _yaw_to_phi(q: Any) -> float:
    return phi_of_yaw(2.0 * math.atan2(q.z, q.w))


def _messages(reader, topics: set[str]) -> Iterator[tuple[str, float, str, Any]]:
    conns = [c for c in reader.connections if c.topic in topics]
    it = reader.messages(connections=conns)
    while True:
        try:
            c, t_ns, raw = next(it)
            m = reader.deserialize(raw, c.msgtype)
        except StopIteration:
            return
        except Exception as exc:  # a corrupt chunk or message, whatever raises
            raise ValueError(
                f"{reader.paths[0]}: corrupt bag ({type(exc).__name__}: {exc})"
            ) from None
        yield c.topic, t_ns * 1e-9, c.msgtype, m


class _Side:
    """Time-sorted odometry, truth and recorded commands, looked up by time."""

    def __init__(self) -> None:
        self.series: dict[str, tuple[list[float], list[NDArray[np.float64]]]] = {
            "odom": ([], []), "truth": ([], []), "cmd": ([], []),
        }  # fmt: skip

    def add(self, name: str, t: float, value: NDArray[np.float64]) -> None:
        times, values = self.series[name]
        times.append(t)
        values.append(value)

    def sort(self) -> None:
        for name, (times, values) in self.series.items():
            order = np.argsort(times, kind="stable")
            self.series[name] = ([times[i] for i in order], [values[i] for i in order])

    def last(self, name: str) -> NDArray[np.float64] | None:
        """The last value of a series, or None."""
        values = self.series[name][1]
        return values[-1] if values else None

    def at(self, name: str, t: float, default: NDArray[np.float64]):
        """The last value at or before ``t`` (``default`` before the first)."""
        times, values = self.series[name]
        i = int(np.searchsorted(times, t, side="right")) - 1
        return default if i < 0 else values[i]


def _side_channels(reader, odom_topic: str) -> _Side:
    side = _Side()
    wanted = {odom_topic, "/cmd_vel", "/tt1d/true_pose"}
    for topic, t, _, m in _messages(reader, wanted):
        if topic == odom_topic:
            tw = m.twist.twist
            side.add("odom", t, np.array([tw.linear.x, tw.angular.z]))
        elif topic == "/cmd_vel":
            side.add("cmd", t, np.array([m.twist.linear.x, m.twist.angular.z]))
        else:
            q, pos = m.pose.orientation, m.pose.position
            side.add("truth", t, np.array([pos.x, pos.y, _yaw_to_phi(q)]))
    side.sort()
    return side


#: The camera topic replay reads unless told otherwise.
_IMAGE_TOPIC = "/camera/image_raw"


def replay_bag(
    path: Path,
    *,
    scenario: Path | None = None,
    camera: Path | None = None,
    target: Path | None = None,
    image_topic: str = _IMAGE_TOPIC,
    odom_topic: str = "/odom",
) -> ReplayResult:
    """Run the runtime controller over the images of a bag.

    Parameters
    ----------
    path : Path
        A ROS 2 bag (folder, ``.mcap`` or ``.db3``) or a ROS 1 ``.bag``.
    scenario : Path, optional
        A scenario TOML file (the scheme, law, tracker and filter settings).
    camera : Path, optional
        A ``cv2.omnidir`` calibration file (``.yml``/``.xml``/``.npz``).
    target : Path, optional
        The target view as an image file, when the bag has no reference images.
    image_topic, odom_topic : str
        The camera images (``sensor_msgs/Image`` or ``CompressedImage``) and the
        odometry (``nav_msgs/Odometry``: its twist is what the robot executed).

    Returns
    -------
    ReplayResult

    Raises
    ------
    ValueError
        One line: a missing, truncated or corrupt bag, a missing topic, an
        unsupported image encoding, or missing reference images or camera.
    """
    path = Path(path)
    reader = _reader(path)
    try:
        topics = {c.topic for c in reader.connections}
        kinds = {c.topic: c.msgtype for c in reader.connections}
        if image_topic not in topics and "/tt1d/bearings" in topics:
            out = _replay_bearings(reader, path, scenario, odom_topic)
            ignored = [
                option
                for option, given in (
                    ("--camera", camera is not None),
                    ("--target", target is not None),
                    ("--image-topic", image_topic != _IMAGE_TOPIC),
                )
                if given
            ]
            if ignored:
                out.warnings.append(
                    f"{', '.join(ignored)} ignored: the bag holds the ideal sensor's "
                    "bearings (/tt1d/bearings), not images"
                )
            return out
        for name, topic in (
            ("--image-topic", image_topic),
            ("--odom-topic", odom_topic),
        ):
            if topic not in topics:
                raise ValueError(
                    f"{path}: no topic {topic} ({name}); the bag has "
                    f"{', '.join(sorted(topics)) or 'no topics'}"
                )
        image_kind, odom_kind = kinds[image_topic], kinds[odom_topic]
        if not image_kind.endswith(("/Image", "/CompressedImage")):
            raise ValueError(
                f"{path}: {image_topic} carries {image_kind}, not images "
                "(sensor_msgs/Image or CompressedImage)"
            )
        if not odom_kind.endswith("/Odometry"):
            raise ValueError(
                f"{path}: {odom_topic} carries {odom_kind}, not nav_msgs/Odometry"
            )
        once = {"/tt1d/scenario", "/tt1d/reference/target", "/tt1d/reference/initial",
                "/tt1d/reference/start", "/camera/camera_info"}  # fmt: skip
        first: dict[str, Any] = {}
        for topic, _, msgtype, m in _messages(reader, once & topics):
            first.setdefault(topic, (msgtype, m))
        if scenario is not None:
            sc = load_scenario(scenario)
        elif "/tt1d/scenario" in first:
            sc = scenario_from_dict(json.loads(first["/tt1d/scenario"][1].data))
        else:  # the package's defaults: the image-based polar law
            sc = parse_scenario(
                {"scheme": "ib", "duration_s": 1.0, "robot": {"x0": [0.0, -1.0, 0.0]}}
            )
        refs: dict[str, NDArray[np.uint8]] = {}
        for name in ("target", "initial", "start"):
            topic = f"/tt1d/reference/{name}"
            if topic in first:
                msgtype, m = first[topic]
                refs[name] = _decode(msgtype, m, topic)
        if target is not None:  # an explicit target view wins over the bag's
            img = cv2.imread(str(target), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise ValueError(f"--target {target}: not an image file")
            refs["target"] = np.asarray(img, np.uint8)
        if "target" not in refs:
            if target is None:
                raise ValueError(
                    f"{path}: no /tt1d/reference/target image: give the target view "
                    "with --target IMAGE"
                )
            img = cv2.imread(str(target), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise ValueError(f"--target {target}: not an image file")
            refs["target"] = np.asarray(img, np.uint8)
        cam: Camera
        if camera is not None:
            cam = load_omnidir_calibration(camera)
        elif "/tt1d/scenario" in first:  # a bag of tt1d simulate: its own camera
            cam = known_camera(sc.camera)
        elif "/camera/camera_info" in first:
            info = first["/camera/camera_info"][1]
            if info.distortion_model != "omnidir_mei":
                raise ValueError(
                    f"{path}: CameraInfo distortion model {info.distortion_model!r}: "
                    "give the omnidirectional calibration with --camera"
                )
            d = np.asarray(info.d, float)
            cam = OmniCamera(
                K=np.asarray(info.k, float).reshape(3, 3),
                xi=float(d[0]),
                D=d[1:5],
                image_size=(int(info.width), int(info.height)),
            )
        elif scenario is not None:
            cam = known_camera(sc.camera)
        else:
            raise ValueError(f"{path}: no camera: give a calibration with --camera")
        # Everything but the images first: the odometry (and truth) an image is
        # stepped with is the last at or before its time, whatever order the bag
        # stores messages of equal time in.
        side = _side_channels(reader, odom_topic)
        out = ReplayResult(sc.scheme)
        ctrl = None
        for _, t, msgtype, m in _messages(reader, {image_topic}):
            img = _decode(msgtype, m, image_topic)
            if ctrl is None:
                initial = refs.get("initial", img)
                try:
                    tracker = make_tracker(
                        sc.camera, sc.sensor.min_gap, refs["target"], initial,
                        sc.seed, refs.get("start"), model=cam,
                    )  # fmt: skip
                except Exception as exc:
                    raise ValueError(f"{path}: cannot start tracking: {exc}") from None
                ctrl = _controller(sc, Estimator(
                    sc.sensor, seed=sc.seed, covariance=_with_cov(sc), tracker=tracker,
                    cov_scale=float(sc.camera.redetect_every)))  # fmt: skip
            _step(out, ctrl, side, t, Image(img))
        out.final_true_pose = side.last("truth")
        if scenario is not None and "/tt1d/scenario" in first:
            out.warnings += _scheme_mismatch(sc, first["/tt1d/scenario"][1].data)
        if ctrl is None:
            raise ValueError(f"{path}: no message on {image_topic}")
        return out
    finally:
        reader.close()


def _step(out: ReplayResult, ctrl: RuntimeController, side: _Side, t: float,
          obs: Any) -> None:  # fmt: skip
    """One controller step on an observation at ``t``, recorded into ``out``."""
    k_before = ctrl.k
    cmd = ctrl.step(t, obs, side.at("odom", t, np.zeros(2)))
    stepped = ctrl.k > k_before  # held, waiting and stopped frames were not
    out.t.append(t)
    out.commands.append((cmd.v, cmd.omega))
    out.status.append(cmd.status)
    log = ctrl.log
    k = ctrl.k - 1
    out.tensor.append(np.array(log.N[k]) if stepped else np.full(8, np.nan))
    out.determined.append(bool(log.determined[k]) if stepped else False)
    if ctrl.belief is not None:  # a pose filter's belief (PB)
        mean, cov = ctrl.belief(False)
        out.estimate.append(np.array(mean))
        out.covariance.append(np.array(cov))
    out.true_pose.append(side.at("truth", t, np.full(3, np.nan)))
    out.recorded_cmd.append(tuple(side.at("cmd", t, np.full(2, np.nan))))


def _scheme_mismatch(sc: Scenario, recorded: str) -> list[str]:
    """The warning when ``--scenario``'s scheme is not the one the bag recorded."""
    scheme = str(json.loads(recorded).get("scheme"))
    if scheme == sc.scheme:
        return []
    return [
        f"--scenario is {sc.scheme.upper()} but the bag was recorded with the "
        f"{scheme.upper()} scheme"
    ]


def _replay_bearings(reader, path: Path, scenario: Path | None, odom_topic: str):
    """A bag of the ideal sensor: its ``/tt1d/bearings`` instead of images."""
    topics = {c.topic for c in reader.connections}
    if odom_topic not in topics:
        raise ValueError(f"{path}: no topic {odom_topic} (--odom-topic)")
    once = {"/tt1d/scenario", "/tt1d/reference/bearings"} & topics
    first: dict[str, Any] = {}
    for topic, _, _, m in _messages(reader, once):
        first.setdefault(topic, m)
    if scenario is not None:
        sc = load_scenario(scenario)
    elif "/tt1d/scenario" in first:
        sc = scenario_from_dict(json.loads(first["/tt1d/scenario"].data))
    else:
        raise ValueError(
            f"{path}: a bag of bearings needs its scenario (--scenario FILE.toml)"
        )
    views = None
    if "/tt1d/reference/bearings" in first:
        v = np.asarray(first["/tt1d/reference/bearings"].data, float).reshape(2, -1)
        views = (v[0].copy(), v[1].copy())
    else:  # triplets only: a bag of one view's bearings cannot be replayed
        for _, _, _, m in _messages(reader, {"/tt1d/bearings"}):
            if m.layout.dim and m.layout.dim[0].label == "theta2_rad":
                raise ValueError(
                    f"{path}: /tt1d/bearings holds the current view only and the bag "
                    "has no /tt1d/reference/bearings (views 1 and 3): record it again "
                    "with this version of tt1d simulate --bag"
                )
            break
    est = Estimator(sc.sensor, seed=sc.seed, covariance=_with_cov(sc), views=views)
    ctrl = _controller(sc, est)
    side = _side_channels(reader, odom_topic)
    out = ReplayResult(sc.scheme)
    for _, t, _, m in _messages(reader, {"/tt1d/bearings"}):
        values = np.asarray(m.data, float)
        obs: Any
        if views is not None:
            obs = Bearings(values)
        else:
            th = values.reshape(3, -1)
            obs = Triplets(th[0].copy(), th[1].copy(), th[2].copy())
        _step(out, ctrl, side, t, obs)
    out.final_true_pose = side.last("truth")
    if not out.t:
        raise ValueError(f"{path}: no message on /tt1d/bearings")
    if scenario is not None and "/tt1d/scenario" in first:
        out.warnings += _scheme_mismatch(sc, first["/tt1d/scenario"].data)
    return out


def _with_cov(sc: Scenario) -> bool:
    return sc.scheme == "pb" and sc.pb.measurement_noise == "estimated"


def _controller(sc: Scenario, est: Estimator) -> RuntimeController:
    """The controller of the scenario's scheme with the bag's estimator."""
    return make_controller(sc, est)


def write_replay(result: ReplayResult, out: Path) -> list[str]:
    """Write a replay's outputs into the folder ``out``, replacing only its own.

    Written into a temporary folder inside ``out`` first (the same file system), then
    each file renamed into place, which replaces an earlier one atomically: an error
    while writing leaves ``out`` as it was. Then the names of :data:`REPLAY_FILES`
    that this replay did not write (an earlier PB replay's ``estimate.csv``) are
    removed; every other file of ``out`` is kept.

    Parameters
    ----------
    result : ReplayResult
        From :func:`replay_bag`.
    out : Path
        The output folder.

    Returns
    -------
    list of str
        The files written: ``commands.csv`` (``t_s, v_mps, omega_radps, status``),
        ``tensor.csv``, for PB ``estimate.csv``, ``replay.mcap`` (a bag of the
        outputs: ``/cmd_vel``, ``/tt1d/tensor``, PB ``/tt1d/estimate``) and, when the
        bag held a true pose or commands, ``report.md`` with the errors.
    """
    import csv
    import shutil
    import tempfile

    from rosbags.rosbag2 import StoragePlugin, Writer

    from tt1d_ctrl.bags import messages as msg

    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".tt1d-replay."))
    try:
        files = ["commands.csv", "tensor.csv"]
        with open(tmp / "commands.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(("t_s", "v_mps", "omega_radps", "status"))
            for t, (v, om), st in zip(result.t, result.commands, result.status,
                                      strict=True):  # fmt: skip
                w.writerow((repr(t), repr(v), repr(om), st))
        names = msg.N_LABELS
        with open(tmp / "tensor.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(("t_s", *names, "determined"))
            for t, N, det in zip(result.t, result.tensor, result.determined,
                                 strict=True):  # fmt: skip
                w.writerow((repr(t), *map(repr, map(float, N)), int(det)))
        if result.estimate:
            files.append("estimate.csv")
            with open(tmp / "estimate.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(("t_s", "x_m", "y_m", "phi_rad"))
                for t, x in zip(result.t, result.estimate, strict=True):
                    w.writerow((repr(t), *map(repr, map(float, x))))
        ts = msg.typestore()
        bag = tmp / "bag"
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as bw:
            kinds = {"/cmd_vel": "cmd_vel", "/tt1d/tensor": "array",
                     "/tt1d/estimate": "estimate"}  # fmt: skip
            conns = {
                topic: bw.add_connection(topic, msg.TYPES[kind], typestore=ts)
                for topic, kind in kinds.items()
                if topic != "/tt1d/estimate" or result.estimate
            }
            for k, t in enumerate(result.t):
                ns = round(t * 1e9)
                v, om = result.commands[k]
                out_msgs = [("/cmd_vel", msg.twist_stamped(ts, t, v, om))]
                tensor = np.append(result.tensor[k], float(result.determined[k]))
                out_msgs.append(("/tt1d/tensor", msg.float_array(
                    ts, tensor, [*names, "determined"])))  # fmt: skip
                if result.estimate:
                    P = result.covariance[k]
                    out_msgs.append(("/tt1d/estimate", msg.pose_with_covariance(
                        ts, t, result.estimate[k], P)))  # fmt: skip
                for topic, m in out_msgs:
                    kind = msg.TYPES[kinds[topic]]
                    bw.write(conns[topic], ns, ts.serialize_cdr(m, kind))
        shutil.move(str(next(bag.glob("*.mcap"))), tmp / "replay.mcap")
        shutil.rmtree(bag)
        files.append("replay.mcap")
        report = _report(result)
        if report:
            (tmp / "report.md").write_text(report)
            files.append("report.md")
        for name in files:
            (tmp / name).replace(out / name)
        clear_own(out, [name for name in REPLAY_FILES if name not in files])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return files


def _report(result: ReplayResult) -> str:
    """A short report of the replay against the bag's truth and commands, or ""."""
    lines = []
    rec = np.array(result.recorded_cmd, float)
    cmd = np.array(result.commands, float)
    ok = np.isfinite(rec).all(axis=1)
    if ok.any():
        d = np.abs(cmd[ok] - rec[ok])
        lines += [
            "## Commands against the bag's /cmd_vel",
            "",
            f"{int(ok.sum())} images: |v - v_bag| max {d[:, 0].max():.3g} m/s, "
            f"|omega - omega_bag| max {d[:, 1].max():.3g} rad/s (the bag's commands "
            "are the executed ones, within the robot's limits).",
            "",
        ]
    truth = np.array(result.true_pose, float)
    has = np.isfinite(truth).all(axis=1) if truth.size else np.zeros(0, bool)
    if result.estimate and has.any():
        est = np.array(result.estimate)[has]
        err = est[:, :2] - truth[has, :2]
        dphi = wrap_angle(est[:, 2] - truth[has, 2])
        pos = np.hypot(err[:, 0], err[:, 1])
        lines += [
            "## Estimation errors against the bag's true pose",
            "",
            f"position: median {100 * np.median(pos):.3g} cm, max "
            f"{100 * pos.max():.3g} cm; heading: median "
            f"{np.degrees(np.median(np.abs(dphi))):.3g} deg, max "
            f"{np.degrees(np.abs(dphi).max()):.3g} deg.",
            "",
        ]
    if result.final_true_pose is not None:
        last = result.final_true_pose
        lines += [
            "## Where the recorded robot ended (its last true pose in the bag)",
            "",
            f"{100 * np.hypot(last[0], last[1]):.3g} cm from the target, "
            f"{np.degrees(abs(last[2])):.3g} deg off its heading.",
            "",
        ]
    if not lines:
        return ""
    stops = [s for s in result.status if not is_ok(s)]
    head = [
        f"# tt1d replay ({result.scheme})",
        "",
        f"{len(result.t)} frames from t = {result.t[0]:.3f} s to {result.t[-1]:.3f} "
        f"s; {len(stops)} steps not ok"
        + (f" (first: {stops[0]})" if stops else "")
        + ".",
        "",
    ]
    return "\n".join(head + lines)
