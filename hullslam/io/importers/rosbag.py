"""ROS 1 and ROS 2 bags -> recording folder, through ``rosbags`` (pure Python, no ROS install).

Streams and the message types each may have (topics are named in the import YAML; a topic left
out is the bag's one topic of the first type listed, if there is exactly one):

- sonar: ``marine_acoustic_msgs/ProjectedSonarImage``, ``sonar_oculus/OculusPing``, or
  ``sensor_msgs/Image`` / ``CompressedImage`` with a geometry file (``sonar.geometry``);
- imu: ``sensor_msgs/Imu`` (rotated into the body frame by ``imu.rpy_deg``);
- depth: ``sensor_msgs/FluidPressure`` (depth = (p - air pressure) / (water density g)) or
  ``std_msgs/Float64`` / ``Float32`` holding the depth in m;
- wheels: ``sensor_msgs/JointState`` wheel velocities (rad/s, times the wheel radius) and the
  steering joint's position, or ``nav_msgs/Odometry`` (its twist, as the tricycle's wheels);
- groundtruth: ``geometry_msgs/PoseStamped`` or ``nav_msgs/Odometry`` (moved into the plate frame
  by ``groundtruth.xyz_m`` / ``rpy_deg``).

Times are the header stamps (``stamp: bag`` for the bag's receive times) plus each stream's
``time_offset_s``, from the first sonar ping (t = 0). A bag written by ``hullslam export rosbag``
carries the recording's side files and time origin on ``/hullslam/recording``; it imports with
no import YAML and gives back the same recording.

ProjectedSonarImage: ranges are bin centres, beam directions unit vectors in the sonar frame
(marine_msgs 2.x: z forward, x up, y right; 1.0: x forward, z down, y right). The forward axis is
whichever of x and z the beams point along, and the bearing (left +) is -atan2(y, forward).
Image data is row-major with the beam index fastest: row = range bin.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import yaml
from pydantic import Field
from scipy.spatial.transform import Rotation

from hullslam import HullSlamError
from hullslam.config.base import StrictModel, read_yaml, validate
from hullslam.io.importers.base import (
    ImportSummary,
    Ping,
    Progress,
    RecordingBuilder,
    SonarSettings,
    left_to_right,
)
from hullslam.io.importers.ros_types import OCULUS_PING, PROJECTED_SONAR_IMAGE, typestore
from hullslam.io.recording import RobotFile, SonarFile
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.trajectory import Trajectory

IMU = "sensor_msgs/msg/Imu"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
JOINT_STATE = "sensor_msgs/msg/JointState"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
FLOAT64 = "std_msgs/msg/Float64"
FLOAT32 = "std_msgs/msg/Float32"
STRING = "std_msgs/msg/String"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

# The recording's side files (sonar.yaml, robot.yaml, ...) and time origin, as one YAML text.
RECORDING_TOPIC = "/hullslam/recording"

# Message types each stream accepts, the first ones found automatically.
SONAR_TYPES = (PROJECTED_SONAR_IMAGE, OCULUS_PING, IMAGE, COMPRESSED_IMAGE)
STREAM_TYPES = {
    "sonar": SONAR_TYPES,
    "imu": (IMU,),
    "depth": (FLUID_PRESSURE, FLOAT64, FLOAT32),
    "wheels": (JOINT_STATE, ODOMETRY),
    "groundtruth": (POSE_STAMPED, ODOMETRY),
}
AUTO_TYPES = {"sonar": (PROJECTED_SONAR_IMAGE, OCULUS_PING), "imu": (IMU,),
              "depth": (FLUID_PRESSURE,), "wheels": (JOINT_STATE,),
              "groundtruth": (POSE_STAMPED,)}
_SONAR_DTYPES = {0: np.dtype("u1"), 2: np.dtype("u2")}  # SonarImageData DTYPE_UINT8 / UINT16
_IMAGE_ENCODINGS = {"mono8": np.dtype("u1"), "8UC1": np.dtype("u1"), "mono16": np.dtype("u2"),
                    "16UC1": np.dtype("u2")}


class Stream(StrictModel):
    """One topic and how to read its times."""

    topic: str | None = None  # None: the bag's one topic of this stream's default type
    time_offset_s: float = 0.0  # added to the stamps: the sensor clock's offset
    stamp: Literal["header", "bag"] = "header"  # header.stamp, or the bag's receive time


class RosSonar(SonarSettings, Stream):
    """The sonar topic (``sonar`` section)."""

    geometry: str | None = None  # sensor_msgs/Image pings: a sonar.yaml (relative to the YAML)
    transpose: bool = False  # Image pings: rows are beams
    flip_range: bool = False  # Image pings: row 0 is the farthest bin


class RosImu(Stream):
    # The IMU's mounting: rotation body <- IMU as roll, pitch, yaw (deg, extrinsic x-y-z).
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


class RosDepth(Stream):
    water_density_kgm3: float = Field(1025.0, gt=900, lt=1100)
    air_pressure_pa: float = Field(101325.0, gt=0)
    gravity_mps2: float = Field(9.80665, gt=9.7, lt=9.9)


class WheelJoints(StrictModel):
    front: str = "front_wheel"
    left: str = "left_wheel"
    right: str = "right_wheel"
    steer: str = "steering"


class RosWheels(Stream):
    joints: WheelJoints = WheelJoints()  # JointState joint names
    # The robot's geometry (m): None takes robot.yaml from the bag (hullslam's export) or the
    # defaults (``hullslam config dump robot``), with a note.
    wheel_radius_m: float | None = Field(None, gt=0)
    arm_m: float | None = Field(None, gt=0)
    track_m: float | None = Field(None, gt=0)


class RosGroundtruth(Stream):
    # Pose of the poses' frame in the plate frame: translation (m) and roll, pitch, yaw (deg).
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


class RosbagImportConfig(StrictModel):
    """Import YAML of ``hullslam import rosbag`` (``null`` turns a stream off)."""

    sonar: RosSonar = RosSonar()
    imu: RosImu | None = RosImu()
    depth: RosDepth | None = RosDepth()
    wheels: RosWheels | None = RosWheels()
    groundtruth: RosGroundtruth | None = RosGroundtruth()


def _stamp_ns(msg: Any, bag_ns: int, stream: Stream) -> int:
    header = getattr(msg, "header", None)
    if stream.stamp == "bag" or header is None:
        ns = bag_ns
    else:
        ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns + int(round(stream.time_offset_s * 1e9))


def bearings_of_directions(directions: np.ndarray) -> np.ndarray:
    """Bearings (deg, left +) of ProjectedSonarImage beam direction vectors (n, 3)."""
    forward = directions[:, 2] if np.mean(np.abs(directions[:, 2])) >= \
        np.mean(np.abs(directions[:, 0])) else directions[:, 0]
    return -np.rad2deg(np.arctan2(directions[:, 1], forward))


def _projected_ping(msg: Any, label: str) -> Ping:
    data = msg.image
    dtype = _SONAR_DTYPES.get(int(data.dtype))
    if dtype is None:
        raise HullSlamError(f"{label}: SonarImageData dtype {int(data.dtype)} is not supported "
                            f"(the recording stores 8- or 16-bit images: DTYPE_UINT8/UINT16)")
    n_beams = int(data.beam_count)
    ranges = np.asarray(msg.ranges, dtype=float)
    pixels = np.asarray(data.data, dtype=np.uint8).view(dtype.newbyteorder(
        ">" if data.is_bigendian else "<"))
    if pixels.size != ranges.size * n_beams:
        raise HullSlamError(f"{label}: {pixels.size} samples, expected {ranges.size} ranges x "
                            f"{n_beams} beams")
    image = pixels.reshape(ranges.size, n_beams).astype(dtype, copy=False)
    directions = np.array([(v.x, v.y, v.z) for v in msg.beam_directions], dtype=float)
    if directions.shape != (n_beams, 3):
        raise HullSlamError(f"{label}: {len(msg.beam_directions)} beam directions for "
                            f"{n_beams} beams")
    image, bearings = left_to_right(image, bearings_of_directions(directions))
    return Ping(0.0, image, ranges, bearings, label)


def _decode(data: np.ndarray, label: str) -> np.ndarray:
    image = cv2.imdecode(np.asarray(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise HullSlamError(f"{label}: the compressed image does not decode")
    return image


def _oculus_ping(msg: Any, label: str) -> Ping:
    bearings = np.asarray(msg.bearings, dtype=float) / 100.0
    n_ranges = int(msg.num_ranges)
    image = _decode(msg.ping.data, label)
    ranges = np.arange(n_ranges) * float(msg.range_resolution)
    # Oculus bearings are positive to starboard; the contract's to the left.
    image, bearings_left = left_to_right(image, -bearings)
    return Ping(0.0, image, ranges, bearings_left, label, float(msg.fire_msg.gain))


def _image_ping(msg: Any, label: str, msgtype: str, sonar: RosSonar, grid: SonarFile | None
                ) -> Ping:
    if grid is None:
        raise HullSlamError(f"{label}: {msgtype} carries no sonar geometry: name a sonar.yaml in "
                            f"sonar.geometry of the import YAML")
    if msgtype == COMPRESSED_IMAGE:
        image = _decode(msg.data, label)
    else:
        dtype = _IMAGE_ENCODINGS.get(msg.encoding)
        if dtype is None:
            raise HullSlamError(f"{label}: image encoding {msg.encoding!r}; supported: "
                                f"{', '.join(_IMAGE_ENCODINGS)}")
        rows = np.asarray(msg.data, dtype=np.uint8).reshape(int(msg.height), int(msg.step))
        order = ">" if msg.is_bigendian else "<"
        image = rows[:, :int(msg.width) * dtype.itemsize].copy().view(
            dtype.newbyteorder(order)).astype(dtype, copy=False)
    if sonar.transpose:
        image = np.swapaxes(image, 0, 1)
    if sonar.flip_range:
        image = image[::-1]
    geometry = grid.geometry()
    bearings = np.rad2deg(geometry.bearings_rad)
    return Ping(0.0, image, geometry.ranges_m, -bearings[::-1] if sonar.mirror else bearings,
                label)


def _open(source: Path):
    from rosbags.highlevel import AnyReader

    paths = [source]
    try:
        reader = AnyReader(paths, default_typestore=typestore(source.suffix == ".bag"))
        reader.open()
    except Exception as exc:  # rosbags raises its own error types, sqlite3's and struct's
        raise HullSlamError(f"{source}: cannot read the bag ({_one_line(exc)}); is it a "
                            f"truncated bag? (`rosbag reindex` / `ros2 bag reindex`)") from None
    return reader


def _one_line(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


class _Bag:
    """An open bag: its topics, a typestore for its messages, messages as objects."""

    def __init__(self, source: Path):
        self.source = source
        self.reader = _open(source)
        self.ros1 = not self.reader.is2
        self.store = typestore(self.ros1)
        self.topics = {c.topic: c.msgtype for c in self.reader.connections}
        if self.reader.message_count == 0:
            self.reader.close()
            raise HullSlamError(f"{source}: the bag has no messages")

    def close(self) -> None:
        self.reader.close()

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        bag_types = self.reader.typestore.fielddefs
        store = self.reader.typestore if msgtype in bag_types else self.store
        if msgtype not in store.fielddefs:
            raise HullSlamError(f"{self.source}: no definition of {msgtype} in the bag or "
                                f"bundled with hullslam")
        try:
            if self.ros1:
                return store.deserialize_ros1(raw, msgtype)
            return store.deserialize_cdr(raw, msgtype)
        except Exception as exc:
            raise HullSlamError(f"{self.source}: a {msgtype} message does not decode "
                                f"({_one_line(exc)}): a truncated bag, or a definition that "
                                f"differs?") from None

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        connections = [c for c in self.reader.connections if c.topic in topics]
        try:
            for conn, bag_ns, raw in self.reader.messages(connections=connections):
                yield conn.topic, bag_ns, self.deserialize(raw, conn.msgtype)
        except HullSlamError:
            raise
        except Exception as exc:
            raise HullSlamError(f"{self.source}: reading stopped ({_one_line(exc)}): a "
                                f"truncated bag? (`rosbag reindex` / `ros2 bag reindex`)") from None

    def count(self, topic: str) -> int:
        return sum(c.msgcount for c in self.reader.connections if c.topic == topic)

    def resolve(self, name: str, stream: Stream | None) -> str | None:
        """The topic of a stream: the configured one (checked) or the one of a default type."""
        if stream is None:
            return None
        listing = ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items()))
        if stream.topic is not None:
            if stream.topic not in self.topics:
                raise HullSlamError(f"{self.source}: no topic {stream.topic} ({name}.topic); the "
                                    f"bag has {listing}")
            msgtype = self.topics[stream.topic]
            if msgtype not in STREAM_TYPES[name]:
                raise HullSlamError(f"{self.source}: topic {stream.topic} has type {msgtype}, "
                                    f"which {name} cannot read; it reads "
                                    f"{', '.join(STREAM_TYPES[name])}")
            return stream.topic
        found = [t for t, m in sorted(self.topics.items()) if m in AUTO_TYPES[name]]
        if len(found) > 1:
            raise HullSlamError(f"{self.source}: several {name} topics ({', '.join(found)}): "
                                f"name one in {name}.topic of the import YAML")
        if not found and name == "sonar":
            raise HullSlamError(f"{self.source}: no sonar topic of type "
                                f"{' or '.join(AUTO_TYPES['sonar'])}: name it in sonar.topic "
                                f"of the import YAML; the bag has {listing}")
        return found[0] if found else None


@dataclasses.dataclass(frozen=True)
class _Exported:
    """What a hullslam export carries on RECORDING_TOPIC."""

    t0_ns: int | None
    files: dict[str, str]


def _exported(bag: _Bag) -> _Exported:
    if bag.topics.get(RECORDING_TOPIC) != STRING:
        return _Exported(None, {})
    for _, _, msg in bag.messages([RECORDING_TOPIC]):
        data = yaml.safe_load(msg.data)
        return _Exported(int(data["t0_ns"]), dict(data["files"]))
    return _Exported(None, {})


class _Columns:
    """Samples of one stream as lists, with their absolute times (ns)."""

    def __init__(self) -> None:
        self.t_ns: list[int] = []
        self.rows: list[tuple[float, ...]] = []

    def add(self, t_ns: int, row: tuple[float, ...]) -> None:
        self.t_ns.append(t_ns)
        self.rows.append(row)

    def arrays(self, t0_ns: int) -> tuple[np.ndarray, np.ndarray]:
        t = (np.asarray(self.t_ns, dtype=np.int64) - t0_ns) / 1e9
        return t, np.asarray(self.rows, dtype=float).reshape(len(self.rows), -1)


def _imu_row(msg: Any) -> tuple[float, ...]:
    q = msg.orientation
    known = msg.orientation_covariance[0] != -1.0
    quat = (q.x, q.y, q.z, q.w) if known else (np.nan,) * 4
    w, a = msg.angular_velocity, msg.linear_acceleration
    return (w.x, w.y, w.z, a.x, a.y, a.z, *quat)


def _wheel_row(msg: Any, msgtype: str, joints: WheelJoints, robot: RobotFile, label: str
               ) -> tuple[float, ...]:
    if msgtype == ODOMETRY:
        # The twist of base_link (the rear-axle centre) as the tricycle's wheel speeds.
        v, w = msg.twist.twist.linear.x, msg.twist.twist.angular.z
        if v == 0.0:  # turning on the spot: the front wheel stands across
            steer, front = float(np.sign(w) * np.pi / 2), abs(w * robot.arm_m)
        else:  # v = v_front cos(steer), w = v_front sin(steer) / arm (wheel_odometry)
            steer = float(np.arctan(w * robot.arm_m / v))
            front = v / np.cos(steer)
        half = 0.5 * w * robot.track_m
        return (front, v - half, v + half, steer)
    names = list(msg.name)
    values = []
    for role in ("front", "left", "right", "steer"):
        joint = getattr(joints, role)
        if joint not in names:
            raise HullSlamError(f"{label}: no joint {joint!r} (wheels.joints.{role}); the "
                                f"message names {', '.join(names)}")
        i = names.index(joint)
        array = msg.position if role == "steer" else msg.velocity
        if len(array) != len(names):
            what = "positions" if role == "steer" else "velocities"
            raise HullSlamError(f"{label}: {len(array)} {what} for {len(names)} joints")
        values.append(float(array[i]) * (1.0 if role == "steer" else robot.wheel_radius_m))
    return tuple(values)


def _pose_row(msg: Any, msgtype: str) -> tuple[float, ...]:
    pose = msg.pose.pose if msgtype == ODOMETRY else msg.pose
    p, q = pose.position, pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _depth_row(msg: Any, msgtype: str, depth: RosDepth) -> tuple[float, ...]:
    if msgtype == FLUID_PRESSURE:
        return ((msg.fluid_pressure - depth.air_pressure_pa)
                / (depth.water_density_kgm3 * depth.gravity_mps2),)
    return (float(msg.data),)


def _robot(exported: _Exported, wheels: RosWheels, notes: list[str]) -> RobotFile:
    if "robot.yaml" in exported.files:
        robot = validate(RobotFile, yaml.safe_load(exported.files["robot.yaml"]),
                         f"{RECORDING_TOPIC} robot.yaml")
    else:
        robot = RobotFile()
        if None in (wheels.wheel_radius_m, wheels.arm_m, wheels.track_m):
            notes.append("wheels: robot geometry not given (wheels.wheel_radius_m, arm_m, "
                         "track_m): the defaults are assumed")
    given = {k: v for k, v in (("wheel_radius_m", wheels.wheel_radius_m),
                               ("arm_m", wheels.arm_m), ("track_m", wheels.track_m))
             if v is not None}
    return robot.model_copy(update=given)


class RosbagImporter:
    """ROS 1 (.bag) and ROS 2 (folder with metadata.yaml) bags -> recording folder."""

    name = "rosbag"
    config_model = RosbagImportConfig
    description = "ROS 1 or ROS 2 bag (sonar, IMU, depth, wheels, ground truth topics)"

    def run(self, source: Path, out: Path, config: RosbagImportConfig, progress: Progress,
            base_dir: Path = Path()) -> ImportSummary:
        bag = _Bag(source)
        try:
            return self._run(bag, out, config, progress, base_dir)
        finally:
            bag.close()

    def _run(self, bag: _Bag, out: Path, config: RosbagImportConfig, progress: Progress,
             base_dir: Path) -> ImportSummary:
        exported = _exported(bag)
        streams: dict[str, Stream | None] = {
            "sonar": config.sonar, "imu": config.imu, "depth": config.depth,
            "wheels": config.wheels, "groundtruth": config.groundtruth}
        topics = {name: bag.resolve(name, s) for name, s in streams.items()}
        sonar_topic = topics["sonar"]
        assert sonar_topic is not None
        # The geometry: the import YAML's file, else the one a hullslam export carries, else
        # the first ping's (Image pings need one of the first two).
        side = dict(exported.files)
        grid = None
        if config.sonar.geometry is not None:
            path = base_dir / config.sonar.geometry
            grid = validate(SonarFile, read_yaml(path), str(path))
        elif "sonar.yaml" in side:
            grid = validate(SonarFile, yaml.safe_load(side["sonar.yaml"]),
                            f"{RECORDING_TOPIC} sonar.yaml")
        if config.sonar.geometry is not None or config.sonar.mount is not None:
            side.pop("sonar.yaml", None)  # the import YAML's geometry or mount wins
        geometry = None if grid is None else grid.geometry()
        if geometry is not None and config.sonar.mount is not None:
            geometry = dataclasses.replace(geometry, **config.sonar.mount.model_dump())

        with RecordingBuilder(out, config.sonar, "rosbag", bag.source, config,
                              geometry=geometry, side_files=side) as rec:
            for name, topic in topics.items():
                if topic is None and streams[name] is not None:
                    rec.notes.append(f"{name}: no topic of type {' or '.join(AUTO_TYPES[name])}"
                                     f" in the bag: not imported")
            robot = _robot(exported, config.wheels, rec.notes) if topics["wheels"] else None
            by_topic = {t: n for n, t in topics.items() if t is not None}
            columns = {n: _Columns() for n in by_topic.values() if n != "sonar"}
            t0_ns = exported.t0_ns
            total = sum(bag.count(t) for t in by_topic)
            k = 0
            for topic, bag_ns, msg in progress(bag.messages(list(by_topic)), total, "messages"):
                name = by_topic[topic]
                stream = streams[name]
                assert stream is not None
                t_ns = _stamp_ns(msg, bag_ns, stream)
                msgtype = bag.topics[topic]
                if name == "sonar":
                    label = f"{topic} message {k + 1}"
                    if t0_ns is None:
                        t0_ns = t_ns
                    if msgtype == PROJECTED_SONAR_IMAGE:
                        ping = _projected_ping(msg, label)
                    elif msgtype == OCULUS_PING:
                        ping = _oculus_ping(msg, label)
                    else:
                        ping = _image_ping(msg, label, msgtype, config.sonar, grid)
                    rec.add_ping(dataclasses.replace(ping, t_s=(t_ns - t0_ns) / 1e9))
                    k += 1
                elif name == "imu":
                    columns[name].add(t_ns, _imu_row(msg))
                elif name == "depth":
                    assert config.depth is not None
                    columns[name].add(t_ns, _depth_row(msg, msgtype, config.depth))
                elif name == "wheels":
                    assert config.wheels is not None and robot is not None
                    columns[name].add(t_ns, _wheel_row(msg, msgtype, config.wheels.joints,
                                                       robot, f"{topic} ({msgtype})"))
                else:
                    columns[name].add(t_ns, _pose_row(msg, msgtype))
            if t0_ns is None:
                raise HullSlamError(f"{bag.source}: topic {sonar_topic} has no messages")
            for name, col in columns.items():
                if not col.rows:
                    raise HullSlamError(f"{bag.source}: topic {topics[name]} ({name}) has no "
                                        f"messages")
                t, values = col.arrays(t0_ns)
                if name == "imu":
                    assert config.imu is not None
                    rec.add_imu(_imu_series(t, values, config.imu))
                elif name == "depth":
                    rec.add_depth(DepthSeries(t, values[:, 0]))
                elif name == "wheels":
                    rec.add_wheels(WheelSeries(t, *values.T))
                else:
                    assert config.groundtruth is not None
                    rec.add_groundtruth(_groundtruth(t, values, config.groundtruth))
            rate = grid.rate_hz if grid is not None else None
            return rec.commit(rate)


def _imu_series(t: np.ndarray, values: np.ndarray, imu: RosImu) -> ImuSeries:
    gyro, accel, quat = values[:, 0:3], values[:, 3:6], values[:, 6:10]
    if any(imu.rpy_deg):
        bRi = Rotation.from_euler("xyz", imu.rpy_deg, degrees=True)
        gyro, accel = bRi.apply(gyro), bRi.apply(accel)
        if not np.isnan(quat).any():
            quat = (Rotation.from_quat(quat) * bRi.inv()).as_quat()
    return ImuSeries(t, gyro, accel, None if np.isnan(quat).any() else quat)


def _groundtruth(t: np.ndarray, values: np.ndarray, gt: RosGroundtruth) -> Trajectory:
    position, quat = values[:, 0:3], values[:, 3:7]
    if any(gt.xyz_m) or any(gt.rpy_deg):
        pRs = Rotation.from_euler("xyz", gt.rpy_deg, degrees=True)
        position = pRs.apply(position) + np.asarray(gt.xyz_m)
        quat = (pRs * Rotation.from_quat(quat)).as_quat()
    return Trajectory(t, position, quat, "plate")
