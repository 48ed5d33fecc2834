"""A simulated run as a ROS 2 bag (MCAP), which Foxglove, ros2 bag play and Rerun open.

Topics (frames and conventions: :mod:`tt1d_ctrl.bags.messages`), one message per
control step at its time (the run starts at 0 s):

==========================  ======================================================
``/camera/image_raw``       the rendered camera image (``sensor_msgs/Image``, mono8)
``/camera/camera_info``     the rendered camera's calibration (with each image)
``/tt1d/bearings``          the ideal sensor's bearings instead (rad; the current
                            view against fixed views, or triplets ``3 x m``)
``/cmd_vel``                the executed command (``geometry_msgs/TwistStamped``)
``/odom``                   dead reckoning of the executed commands (eq. (2)) in
                            ``odom`` (``nav_msgs/Odometry``)
``/tt1d/true_pose``         the true camera pose in ``target`` (``PoseStamped``)
``/tf``, ``/tf_static``     ``odom -> base_link`` each step; ``target -> odom`` and
                            ``base_link -> camera`` (the camera centre) once
``/tt1d/tensor``            the measured normalised tensor and whether determined
``/tt1d/outputs``           IB: the law's outputs and errors (labelled)
``/tt1d/estimate``          PB: the filter's pose and covariance in ``target``
``/tt1d/scenario``          once: the run's scenario (JSON, SI; ``std_msgs/String``)
``/tt1d/reference/*``       once: the tracker's reference images (``target``,
                            ``initial``, ``start``), or the fixed views' bearings
                            (``bearings``: theta1 then theta3, rad)
==========================  ======================================================
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.bags import messages as msg
from tt1d_ctrl.runtime.observation import Bearings, Image, Observation, Triplets
from tt1d_ctrl.sim.result import SimulationResult
from tt1d_ctrl.sim.robot import dead_reckoning

__all__ = ["TOPICS", "write_run_bag"]

#: Topic -> message type key of :data:`tt1d_ctrl.bags.messages.TYPES`.
TOPICS = {
    "/camera/image_raw": "image",
    "/camera/camera_info": "camera_info",
    "/tt1d/bearings": "array",
    "/cmd_vel": "cmd_vel",
    "/odom": "odom",
    "/tt1d/true_pose": "true_pose",
    "/tf": "tf",
    "/tf_static": "tf",
    "/tt1d/tensor": "array",
    "/tt1d/outputs": "array",
    "/tt1d/estimate": "estimate",
    "/tt1d/scenario": "string",
    "/tt1d/reference/target": "image",
    "/tt1d/reference/initial": "image",
    "/tt1d/reference/start": "image",
    "/tt1d/reference/bearings": "array",
}


def write_run_bag(
    res: SimulationResult,
    path: Path,
    observations: list[Observation],
    *,
    camera: Any | None = None,
    references: dict[str, NDArray] | None = None,
    force: bool = False,
) -> dict[str, int]:
    """Write the run into ``path`` (a ``.mcap`` file), written whole or not at all.

    Parameters
    ----------
    res : SimulationResult
        The run.
    path : Path
        The bag file (``.mcap``).
    observations : list of Observation
        What the controller was given at each step
        (``simulate(..., observations=...)``).
    camera : object, optional
        The rendered camera (its ``K``, ``image_size``, and ``xi``/``D``), for
        ``/camera/camera_info``.
    references : dict, optional
        The tracker's reference images, or the fixed views' bearings
        (``simulate(..., references=...)``).
    force : bool
        Overwrite an existing ``path``.

    Returns
    -------
    dict
        Messages written per topic.

    Raises
    ------
    ValueError
        ``path`` is not ``.mcap``, exists (without ``force``), or rosbags is missing.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.suffix != ".mcap":
        raise ValueError(f"--bag {path}: expected a .mcap file")
    if path.exists() and not force:
        raise ValueError(f"--bag {path} exists; pass --force to overwrite")
    ts = msg.typestore()
    sc = res.scenario
    n = res.u.shape[0]
    period = float(res.t[1] - res.t[0]) if res.t.shape[0] > 1 else 0.1
    odo = dead_reckoning(res.u, period, sc.robot.ell)
    x0 = res.x[0]
    columns = law_of(sc).columns  # the law's own, those it publishes
    bagged = [i for i, c in enumerate(columns) if c.bag]
    out_labels = [columns[i].bag_name for i in bagged]
    counts = dict.fromkeys(TOPICS, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        bag = Path(tmp) / "bag"
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns: dict[str, Any] = {}

            def put(topic: str, t: float, message: Any) -> None:
                if topic not in conns:
                    kind = msg.TYPES[TOPICS[topic]]
                    conns[topic] = w.add_connection(topic, kind, typestore=ts)
                data = ts.serialize_cdr(message, msg.TYPES[TOPICS[topic]])
                w.write(conns[topic], round(t * 1e9), data)
                counts[topic] += 1

            put("/tf_static", 0.0, msg.tf_message(ts, 0.0, [
                ("target", "odom", x0[:2], float(x0[2])),
                ("base_link", "camera", np.zeros(2), 0.0)]))  # fmt: skip
            scenario = json.dumps(dataclasses.asdict(sc))
            put("/tt1d/scenario", 0.0, ts.types[msg.TYPES["string"]](data=scenario))
            refs = dict(references or {})
            if "theta1" in refs:
                views = np.stack((refs.pop("theta1"), refs.pop("theta3")))
                put("/tt1d/reference/bearings", 0.0, msg.float_array(
                    ts, views, ["theta1_rad", "theta3_rad"]))  # fmt: skip
            for name, img in refs.items():
                put(f"/tt1d/reference/{name}", 0.0, msg.image(ts, 0.0, img))
            for k in range(n + 1):
                t = float(res.t[k])
                last = res.u[k - 1] if k > 0 else np.zeros(2)
                put("/tt1d/true_pose", t, msg.pose_stamped(ts, t, res.x[k]))
                put("/odom", t, msg.odometry(ts, t, odo[k], last[0], last[1]))
                put("/tf", t, msg.tf_message(ts, t, [
                    ("odom", "base_link", odo[k, :2],
                     float(odo[k, 2]) + msg.YAW_OFFSET)]))  # fmt: skip
                if res.x_hat is not None and res.sigma is not None:
                    P = np.diag(np.square(res.sigma[k]))
                    put("/tt1d/estimate", t,
                        msg.pose_with_covariance(ts, t, res.x_hat[k], P))  # fmt: skip
                if k == n:
                    break
                _observation(put, ts, t, observations[k], camera)
                put("/cmd_vel", t, msg.twist_stamped(ts, t, *res.u[k]))
                tensor = np.append(res.N[k], float(res.determined[k]))
                labels = [*msg.N_LABELS, "determined"]
                put("/tt1d/tensor", t, msg.float_array(ts, tensor, labels))
                if bagged:
                    values = res.law[k, bagged]
                    put("/tt1d/outputs", t, msg.float_array(ts, values, out_labels))
        written = next(bag.glob("*.mcap"))
        if path.exists():
            path.unlink()
        shutil.move(str(written), path)
    return {k: v for k, v in counts.items() if v}


def _observation(put, ts, t: float, obs: Observation, camera: Any | None) -> None:
    if isinstance(obs, Image):
        put("/camera/image_raw", t, msg.image(ts, t, obs.image))
        if camera is not None:
            put("/camera/camera_info", t, msg.camera_info(ts, t, camera))
    elif isinstance(obs, Bearings):
        put("/tt1d/bearings", t, msg.float_array(ts, obs.theta2, ["theta2_rad"]))
    elif isinstance(obs, Triplets):
        values = np.stack((obs.theta1, obs.theta2, obs.theta3))
        put("/tt1d/bearings", t, msg.float_array(
            ts, values, ["theta1_rad", "theta2_rad", "theta3_rad"]))  # fmt: skip
