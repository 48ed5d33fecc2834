"""ROS 2 messages of a run, and the conventions that map the package's frames to ROS.

Frames (REP 103/105): ``target`` is the package's global frame (camera 3, the target
view: x to its right, y ahead, z up); ``odom`` has its origin at the start pose, its
y axis along the start heading (the package's convention, theory §1); ``base_link``
is the robot (the camera centre), **x forward**, y to its left. A pose ``(x, y,
phi)`` of the package (``phi`` counter-clockwise from +y) is the ROS pose ``(x, y)``
with yaw ``phi + pi/2`` (the heading ``(-sin phi, cos phi)`` is base_link's x axis).

Camera info: ``sensor_msgs/CameraInfo`` has no model for Mei's unified camera; the
omnidirectional camera is written with ``distortion_model = "omnidir_mei"`` and ``d =
[xi, k1, k2, p1, p2]`` (``cv2.omnidir``'s parameters, xi first), ``k`` its camera
matrix; the perspective camera as ``"plumb_bob"`` with ``d = [k1, k2, p1, p2, k3]``.
The ``tt1d`` topics carry the estimate as ``std_msgs/Float64MultiArray`` whose layout
labels name each value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import TENSOR_LABELS, wrap_angle

__all__ = [
    "N_LABELS",
    "TYPES",
    "YAW_OFFSET",
    "camera_info",
    "float_array",
    "image",
    "odometry",
    "phi_of_yaw",
    "pose_stamped",
    "pose_with_covariance",
    "stamp",
    "tf_message",
    "twist_stamped",
    "typestore",
]

#: Labels of the normalised tensor's elements (``N = T / T121``) in the bags.
N_LABELS = tuple("N" + name[1:] for name in TENSOR_LABELS)
#: ROS yaw minus the package's heading phi (rad).
YAW_OFFSET = math.pi / 2
#: The message type of each topic a run's bag holds.
TYPES = {
    "image": "sensor_msgs/msg/Image",
    "camera_info": "sensor_msgs/msg/CameraInfo",
    "cmd_vel": "geometry_msgs/msg/TwistStamped",
    "odom": "nav_msgs/msg/Odometry",
    "true_pose": "geometry_msgs/msg/PoseStamped",
    "tf": "tf2_msgs/msg/TFMessage",
    "array": "std_msgs/msg/Float64MultiArray",
    "estimate": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "string": "std_msgs/msg/String",
}


def typestore():
    """The ROS 2 Jazzy type store of ``rosbags``.

    Returns
    -------
    rosbags.typesys.store.Typestore

    Raises
    ------
    ValueError
        One line, when rosbags (the ``[ros]`` extra) is not installed.
    """
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ValueError(
            "ROS 2 bags need rosbags: pip install 'tt1d-ctrl[ros]'"
        ) from None
    return get_typestore(Stores.ROS2_JAZZY)


def stamp(ts, t: float):
    """``builtin_interfaces/Time`` of ``t`` seconds.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).

    Returns
    -------
    builtin_interfaces/msg/Time
    """
    ns = round(t * 1e9)
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def phi_of_yaw(yaw: float) -> float:
    """The package's heading phi (rad) of a ROS yaw (rad), wrapped.

    Parameters
    ----------
    yaw : float
        Yaw about z, counter-clockwise from +x (rad).

    Returns
    -------
    float
        ``phi`` counter-clockwise from +y, in (-pi, pi].
    """
    return float(wrap_angle(float(yaw) - YAW_OFFSET))


def _header(ts, t: float, frame: str):
    return ts.types["std_msgs/msg/Header"](stamp=stamp(ts, t), frame_id=frame)


def _quaternion(ts, yaw: float):
    return ts.types["geometry_msgs/msg/Quaternion"](
        x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
    )


def _pose(ts, x: float, y: float, yaw: float):
    point = ts.types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
    return ts.types["geometry_msgs/msg/Pose"](
        position=point, orientation=_quaternion(ts, yaw)
    )


def _twist(ts, v: float, omega: float):
    vec = ts.types["geometry_msgs/msg/Vector3"]
    return ts.types["geometry_msgs/msg/Twist"](
        linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(omega))
    )


def image(ts, t: float, img: NDArray[np.uint8], frame: str = "camera"):
    """``sensor_msgs/Image`` (mono8) of a grey image.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    img : ndarray of uint8, shape (h, w)
        The image.
    frame : str
        Its frame.

    Returns
    -------
    sensor_msgs/msg/Image
    """
    h, w = img.shape[:2]
    return ts.types[TYPES["image"]](
        header=_header(ts, t, frame), height=h, width=w, encoding="mono8",
        is_bigendian=0, step=w, data=np.ascontiguousarray(img, np.uint8).ravel(),
    )  # fmt: skip


def camera_info(ts, t: float, camera: Any, frame: str = "camera"):
    """``sensor_msgs/CameraInfo`` of an omnidirectional or perspective camera.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    camera : object
        Its ``K`` (3, 3), ``image_size`` (w, h) px, and ``xi``, ``D`` (omni) or
        ``D`` (perspective).
    frame : str
        Its frame.

    Returns
    -------
    sensor_msgs/msg/CameraInfo
        Distortion as the module docstring says (``omnidir_mei`` or ``plumb_bob``).
    """
    K = np.asarray(camera.K, dtype=float)
    w, h = camera.image_size
    if hasattr(camera, "xi"):
        model = "omnidir_mei"
        d = np.concatenate(([float(camera.xi)], np.asarray(camera.D, float)))
    else:
        model = "plumb_bob"
        d = np.asarray(getattr(camera, "D", np.zeros(5)), float)
    P = np.hstack((K, np.zeros((3, 1))))
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return ts.types[TYPES["camera_info"]](
        header=_header(ts, t, frame), height=int(h), width=int(w),
        distortion_model=model, d=d, k=K.ravel(), r=np.eye(3).ravel(), p=P.ravel(),
        binning_x=0, binning_y=0, roi=roi,
    )  # fmt: skip


def twist_stamped(ts, t: float, v: float, omega: float, frame: str = "base_link"):
    """``geometry_msgs/TwistStamped`` (the ``/cmd_vel`` of ROS 2 Jazzy controllers).

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    v, omega : float
        Linear (m/s, along base_link's x) and angular (rad/s, counter-clockwise)
        velocity.
    frame : str
        Its frame.

    Returns
    -------
    geometry_msgs/msg/TwistStamped
    """
    twist = _twist(ts, v, omega)
    return ts.types[TYPES["cmd_vel"]](header=_header(ts, t, frame), twist=twist)


def odometry(ts, t: float, pose: NDArray[np.float64], v: float, omega: float):
    """``nav_msgs/Odometry`` in ``odom`` of the package's pose ``(x, y, phi)``.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    pose : ndarray, shape (3,)
        ``(x, y, phi)`` in ``odom`` (m, m, rad; phi counter-clockwise from +y).
    v, omega : float
        The executed velocity (m/s, rad/s).

    Returns
    -------
    nav_msgs/msg/Odometry
    """
    cov = np.zeros(36)
    p = ts.types["geometry_msgs/msg/PoseWithCovariance"](
        pose=_pose(ts, pose[0], pose[1], pose[2] + YAW_OFFSET), covariance=cov
    )
    tw = ts.types["geometry_msgs/msg/TwistWithCovariance"](
        twist=_twist(ts, v, omega), covariance=cov
    )
    return ts.types[TYPES["odom"]](
        header=_header(ts, t, "odom"), child_frame_id="base_link", pose=p, twist=tw
    )


def pose_stamped(ts, t: float, pose: NDArray[np.float64], frame: str = "target"):
    """``geometry_msgs/PoseStamped`` of the package's pose ``(x, y, phi)``.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    pose : ndarray, shape (3,)
        ``(x, y, phi)`` (m, m, rad).
    frame : str
        Its frame.

    Returns
    -------
    geometry_msgs/msg/PoseStamped
    """
    return ts.types[TYPES["true_pose"]](
        header=_header(ts, t, frame),
        pose=_pose(ts, pose[0], pose[1], pose[2] + YAW_OFFSET),
    )


def pose_with_covariance(
    ts, t: float, pose: NDArray[np.float64], P: NDArray[np.float64]
):
    """``PoseWithCovarianceStamped`` in ``target`` of an estimate and its covariance.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    pose : ndarray, shape (3,)
        ``(x, y, phi)`` (m, m, rad).
    P : ndarray, shape (3, 3)
        Its covariance (m², rad²), placed at x, y and yaw of the 6 x 6 matrix.

    Returns
    -------
    geometry_msgs/msg/PoseWithCovarianceStamped
    """
    cov = np.zeros((6, 6))
    idx = (0, 1, 5)  # x, y, yaw
    cov[np.ix_(idx, idx)] = P
    inner = ts.types["geometry_msgs/msg/PoseWithCovariance"](
        pose=_pose(ts, pose[0], pose[1], pose[2] + YAW_OFFSET), covariance=cov.ravel()
    )
    return ts.types[TYPES["estimate"]](header=_header(ts, t, "target"), pose=inner)


def tf_message(ts, t: float, links: list[tuple[str, str, NDArray[np.float64], float]]):
    """``tf2_msgs/TFMessage`` of planar transforms.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    t : float
        Time (s).
    links : list of (str, str, ndarray, float)
        ``(parent, child, (x, y), yaw)`` per transform (m, rad).

    Returns
    -------
    tf2_msgs/msg/TFMessage
    """
    tr = ts.types["geometry_msgs/msg/TransformStamped"]
    vec = ts.types["geometry_msgs/msg/Vector3"]
    out = [
        tr(
            header=_header(ts, t, parent),
            child_frame_id=child,
            transform=ts.types["geometry_msgs/msg/Transform"](
                translation=vec(x=float(xy[0]), y=float(xy[1]), z=0.0),
                rotation=_quaternion(ts, yaw),
            ),
        )
        for parent, child, xy, yaw in links
    ]
    return ts.types[TYPES["tf"]](transforms=out)


def float_array(ts, values: NDArray[np.float64], labels: list[str]):
    """``std_msgs/Float64MultiArray`` whose layout's one dimension names the values.

    Parameters
    ----------
    ts : rosbags.typesys.store.Typestore
        The type store (:func:`typestore`).
    values : ndarray
        The values (flattened, row-major).
    labels : list of str
        One per row of ``values``, or per value; joined by commas as the label.

    Returns
    -------
    std_msgs/msg/Float64MultiArray
    """
    dim = ts.types["std_msgs/msg/MultiArrayDimension"]
    values = np.asarray(values, dtype=float).ravel()
    dims = [dim(label=",".join(labels), size=values.size, stride=values.size)]
    layout = ts.types["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=0)
    return ts.types[TYPES["array"]](layout=layout, data=values)
