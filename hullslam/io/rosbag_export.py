"""A recording folder (simulated or imported) as a ROS 2 (default) or ROS 1 bag of standard
messages, so a simulated hull mission can drive a ROS stack.

Topics (the importer's defaults: ``hullslam import rosbag BAG`` needs no import YAML):

```
/sonar/image          marine_acoustic_msgs/ProjectedSonarImage  frame "sonar"
/imu/data             sensor_msgs/Imu            frame "base_link" (orientation_covariance[0] = -1
                                                 when the IMU gives no orientation)
/depth/pressure       sensor_msgs/FluidPressure  Pa: 101325 + 1025 x 9.80665 x depth
/wheels/joint_states  sensor_msgs/JointState     front_wheel, left_wheel, right_wheel velocities
                                                 in rad/s (speed / wheel radius), steering position
/groundtruth/pose     geometry_msgs/PoseStamped  frame "plate"
/tf_static            tf2_msgs/TFMessage         base_link -> sonar (mount, pitched down by tilt)
/hullslam/recording   std_msgs/String            the side files (sonar.yaml, robot.yaml, ...)
                                                 and the time origin, for an exact round trip
```

Stamps are the recording's times from a fixed origin (``EPOCH_NS``, 2023-11-14). The sonar beams'
directions follow marine_msgs 2.x (z forward, x up, y right); ranges are the bin ranges.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from hullslam import HullSlamError
from hullslam.io.importers.base import Progress, no_progress
from hullslam.io.importers.ros_types import PROJECTED_SONAR_IMAGE, typestore
from hullslam.io.importers.rosbag import (
    FLUID_PRESSURE,
    IMU,
    JOINT_STATE,
    POSE_STAMPED,
    RECORDING_TOPIC,
    STRING,
    TF_MESSAGE,
    RosDepth,
    WheelJoints,
)
from hullslam.io.recording import Recording, RobotFile, open_recording

EPOCH_NS = 1_700_000_000 * 1_000_000_000
TOPICS = {"sonar": "/sonar/image", "imu": "/imu/data", "depth": "/depth/pressure",
          "wheels": "/wheels/joint_states", "groundtruth": "/groundtruth/pose",
          "tf": "/tf_static"}
SIDE_FILES = ("sonar.yaml", "robot.yaml", "hull.yaml", "objects.yaml")


@dataclass(frozen=True)
class ExportSummary:
    path: Path
    ros1: bool
    messages: dict[str, int]  # topic -> messages written

    def __str__(self) -> str:
        version = "ROS 1" if self.ros1 else "ROS 2"
        return f"{version} bag, " + ", ".join(f"{n} on {t}" for t, n in self.messages.items())


class Messages:
    """Builds standard messages in one typestore (ROS 1 or ROS 2 field sets)."""

    def __init__(self, ros1: bool):
        self.ros1 = ros1
        self.store = typestore(ros1)
        self.t = self.store.types

    def header(self, t_ns: int, frame: str):
        stamp = self.t["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000,
                                                       nanosec=t_ns % 1_000_000_000)
        extra = {"seq": 0} if self.ros1 else {}
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **extra)

    def vector(self, x: float, y: float, z: float):
        return self.t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def quat(self, q: np.ndarray):
        return self.t["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]),
                                                      z=float(q[2]), w=float(q[3]))

    def serialize(self, msg, msgtype: str) -> bytes:
        if self.ros1:
            return bytes(self.store.serialize_ros1(msg, msgtype))
        return bytes(self.store.serialize_cdr(msg, msgtype))


def _sonar_message(m: Messages, rec: Recording, k: int, t_ns: int, directions: list,
                   ranges: np.ndarray):
    image = rec.frame(k)
    dtype = 0 if image.dtype == np.uint8 else 2  # DTYPE_UINT8 / DTYPE_UINT16
    data = m.t["marine_acoustic_msgs/msg/SonarImageData"](
        is_bigendian=False, dtype=dtype, beam_count=image.shape[1],
        data=np.ascontiguousarray(image, dtype=image.dtype.newbyteorder("<")).view(np.uint8)
        .ravel())
    elevation = np.float32(np.deg2rad(rec.geometry.elevation_width_deg))
    info = m.t["marine_acoustic_msgs/msg/PingInfo"](
        frequency=0.0, sound_speed=0.0,
        tx_beamwidths=np.full(image.shape[1], elevation, dtype=np.float32),
        rx_beamwidths=np.zeros(0, dtype=np.float32))
    return m.t[PROJECTED_SONAR_IMAGE](header=m.header(t_ns, "sonar"), ping_info=info,
                                      beam_directions=directions, ranges=ranges, image=data)


def _recording_text(rec: Recording) -> str:
    files = {name: (rec.path / name).read_text(encoding="utf-8") for name in SIDE_FILES
             if (rec.path / name).exists()}
    return yaml.safe_dump({"t0_ns": EPOCH_NS, "files": files}, sort_keys=False)


def _tf_static(m: Messages, rec: Recording):
    g = rec.geometry
    half = np.deg2rad(g.tilt_deg) / 2.0  # pitched down by the tilt: + rotation about y
    transform = m.t["geometry_msgs/msg/Transform"](
        translation=m.vector(g.mount_x_m, g.mount_y_m, g.height_m),
        rotation=m.quat(np.array([0.0, np.sin(half), 0.0, np.cos(half)])))
    stamped = m.t["geometry_msgs/msg/TransformStamped"](
        header=m.header(EPOCH_NS, "base_link"), child_frame_id="sonar", transform=transform)
    return m.t[TF_MESSAGE](transforms=[stamped])


def _stream_messages(m: Messages, rec: Recording) -> list[tuple[int, str, str, object]]:
    """(stamp ns, topic, type, message) of every non-sonar sample."""
    out: list[tuple[int, str, str, object]] = []

    def ns(t: float) -> int:
        return EPOCH_NS + int(round(t * 1e9))

    if rec.imu is not None:
        zeros = np.zeros(9)
        unknown = np.zeros(9)
        unknown[0] = -1.0
        for i, t in enumerate(rec.imu.t):
            q = rec.imu.quat[i] if rec.imu.quat is not None else np.array([0, 0, 0, 1.0])
            msg = m.t[IMU](
                header=m.header(ns(t), "base_link"), orientation=m.quat(q),
                orientation_covariance=zeros if rec.imu.quat is not None else unknown,
                angular_velocity=m.vector(*rec.imu.gyro[i]), angular_velocity_covariance=zeros,
                linear_acceleration=m.vector(*rec.imu.accel[i]),
                linear_acceleration_covariance=zeros)
            out.append((ns(t), TOPICS["imu"], IMU, msg))
    if rec.depth is not None:
        d = RosDepth()
        for t, depth in zip(rec.depth.t, rec.depth.depth, strict=True):
            pa = d.air_pressure_pa + d.water_density_kgm3 * d.gravity_mps2 * float(depth)
            msg = m.t[FLUID_PRESSURE](header=m.header(ns(t), "base_link"), fluid_pressure=pa,
                                      variance=0.0)
            out.append((ns(t), TOPICS["depth"], FLUID_PRESSURE, msg))
    if rec.wheels is not None:
        w = rec.wheels
        radius = (rec.robot or RobotFile()).wheel_radius_m
        j = WheelJoints()
        names = [j.front, j.left, j.right, j.steer]
        for i, t in enumerate(w.t):
            msg = m.t[JOINT_STATE](
                header=m.header(ns(t), "base_link"), name=names,
                position=np.array([np.nan, np.nan, np.nan, w.steer[i]]),
                velocity=np.array([w.v_front[i] / radius, w.v_left[i] / radius,
                                   w.v_right[i] / radius, 0.0]),
                effort=np.zeros(0))
            out.append((ns(t), TOPICS["wheels"], JOINT_STATE, msg))
    if rec.groundtruth is not None:
        g = rec.groundtruth
        for i, t in enumerate(g.t):
            pose = m.t["geometry_msgs/msg/Pose"](
                position=m.t["geometry_msgs/msg/Point"](
                    x=float(g.position[i, 0]), y=float(g.position[i, 1]),
                    z=float(g.position[i, 2])),
                orientation=m.quat(g.quat[i]))
            msg = m.t[POSE_STAMPED](header=m.header(ns(t), "plate"), pose=pose)
            out.append((ns(t), TOPICS["groundtruth"], POSE_STAMPED, msg))
    return out


def export_rosbag(recording: Path | str, out: Path | str, ros1: bool = False,
                  progress: Progress = no_progress) -> ExportSummary:
    """Write the recording folder ``recording`` as a bag at ``out``.

    Args:
        recording: the recording folder.
        out: a ``.bag`` file (ROS 1) or a bag folder (ROS 2); it must not exist. The bag appears
            only when complete.
        ros1: ROS 1 (rosbag format 2.0) instead of ROS 2 (sqlite3, rosbag2 metadata version 8).
        progress: ``progress(iterable, total, label)`` wrapper.
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    rec = open_recording(recording)
    out = Path(out)
    if out.exists():
        raise HullSlamError(f"{out}: already exists; choose another --out or remove it")
    if ros1 and out.suffix != ".bag":
        raise HullSlamError(f"{out}: a ROS 1 bag's name must end in .bag")
    partial = out.parent / f".{out.name}.partial"  # the bag is written inside, then moved
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    tmp = partial / out.name

    m = Messages(ros1)
    bearings = rec.geometry.bearings_rad
    # marine_msgs 2.x beam frame: z forward, x up, y right (bearings are left +).
    directions = [m.vector(0.0, -np.sin(b), np.cos(b)) for b in bearings]
    ranges = rec.geometry.ranges_m.astype(np.float32)
    frame_ns = [EPOCH_NS + int(round(t * 1e9)) for t in rec.frame_t]
    samples = _stream_messages(m, rec)
    first = min([frame_ns[0], *(s[0] for s in samples)])
    fixed = [(first, RECORDING_TOPIC, STRING, m.t[STRING](data=_recording_text(rec))),
             (first, TOPICS["tf"], TF_MESSAGE, _tf_static(m, rec))]
    # Sonar frames are read when written: (stamp, topic, type, frame index).
    events = sorted([*fixed, *samples, *((t, TOPICS["sonar"], PROJECTED_SONAR_IMAGE, k)
                                          for k, t in enumerate(frame_ns))],
                    key=lambda e: e[0])
    writer = Writer1(tmp) if ros1 else Writer2(tmp, version=8)
    counts: dict[str, int] = {}
    try:
        with writer:
            connections = {}
            for _, topic, msgtype, _ in fixed + samples + [(0, TOPICS["sonar"],
                                                            PROJECTED_SONAR_IMAGE, None)]:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=m.store)
            for t_ns, topic, msgtype, msg in progress(events, len(events), "messages"):
                if topic == TOPICS["sonar"]:
                    msg = _sonar_message(m, rec, int(msg), t_ns, directions, ranges)
                writer.write(connections[topic], t_ns, m.serialize(msg, msgtype))
                counts[topic] = counts.get(topic, 0) + 1
    except BaseException:
        shutil.rmtree(partial)
        raise
    tmp.rename(out)
    partial.rmdir()
    return ExportSummary(out, ros1, counts)
