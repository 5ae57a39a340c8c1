"""ROS bags in and out: the round trip, bags "from other robots" written here with rosbags, and
the errors a user meets (missing topic, unknown type, empty and truncated bags)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2

from hullslam import HullSlamError
from hullslam.cli import main
from hullslam.io import open_recording
from hullslam.io.importers import import_recording
from hullslam.io.importers.images import ImageFolderImporter
from hullslam.io.importers.ros_types import typestore
from hullslam.io.importers.rosbag import bearings_of_directions
from hullslam.io.rosbag_export import EPOCH_NS, Messages, export_rosbag

OCULUS = Path(__file__).parent / "data" / "liboculus_m1200d"
CONTRACT_TEXT = ("frames.csv", "imu.csv", "wheels.csv", "groundtruth.csv", "sonar.yaml",
                 "robot.yaml", "hull.yaml", "objects.yaml")


def test_bundled_definitions_have_the_published_md5_sums():
    store = typestore(ros1=True)
    # The md5 sums the packages' generated ROS 1 code publishes.
    assert store.generate_msgdef("marine_acoustic_msgs/msg/ProjectedSonarImage")[1] == \
        "c72fc8e29ab227a547720a36666022fd"
    assert store.generate_msgdef("sonar_oculus/msg/OculusPing")[1] == \
        "9f6ad8a7bb36e92c4f0225b11da7ca2e"
    assert store.generate_msgdef("tf2_msgs/msg/TFMessage")[1] == \
        "94810edda583a504dfda3829e70d7eec"


@pytest.mark.parametrize("ros1", [False, True], ids=["ros2", "ros1"])
def test_export_then_import_gives_the_same_recording(tiny_recording, tmp_path, ros1):
    bag = tmp_path / ("tiny.bag" if ros1 else "tiny")
    summary = export_rosbag(tiny_recording, bag, ros1=ros1)
    assert summary.messages["/sonar/image"] == len(open_recording(tiny_recording))
    result = import_recording("rosbag", bag, tmp_path / "back")  # no import YAML
    assert result.notes == ()
    a, b = open_recording(tiny_recording), open_recording(tmp_path / "back")
    for k in range(len(a)):
        assert np.array_equal(a.frame(k), b.frame(k))
    for name in CONTRACT_TEXT:
        if (tiny_recording / name).exists():
            assert (tiny_recording / name).read_text() == (tmp_path / "back" / name).read_text(), \
                name
    # Depth goes through a pressure in Pa and back: equal to the last bit in this recording,
    # to 1e-12 m in general.
    assert np.allclose(a.depth.depth, b.depth.depth, rtol=0, atol=1e-12)


def test_bearings_of_both_beam_frame_conventions():
    b = np.deg2rad(np.array([30.0, 10.0, -25.0]))  # left +
    z_forward = np.column_stack([np.zeros(3), -np.sin(b), np.cos(b)])  # marine_msgs 2.x
    x_forward = np.column_stack([np.cos(b), -np.sin(b), np.zeros(3)])  # 1.0: x fwd, z down
    assert np.allclose(bearings_of_directions(z_forward), [30.0, 10.0, -25.0])
    assert np.allclose(bearings_of_directions(x_forward), [30.0, 10.0, -25.0])


# --- a bag "from another robot" ---------------------------------------------------------------
N_RANGES, N_BEAMS = 32, 16
RANGES = np.linspace(0.5, 4.0, N_RANGES)
BEARINGS = np.linspace(20.0, -20.0, N_BEAMS)  # left +, as the beams are listed


def _write_bag(path: Path, ros1: bool, items: list[tuple[str, str, int, object]]) -> None:
    store = typestore(ros1)
    writer = Writer1(path) if ros1 else Writer2(path, version=8)
    with writer:
        conns = {}
        for topic, msgtype, _, _ in items:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for topic, msgtype, t_ns, msg in sorted(items, key=lambda i: i[2]):
            raw = store.serialize_ros1(msg, msgtype) if ros1 else store.serialize_cdr(msg,
                                                                                        msgtype)
            writer.write(conns[topic], t_ns, bytes(raw))


def _sonar(m: Messages, t_ns: int, image: np.ndarray, ranges=RANGES, bearings=BEARINGS,
           dtype: int = 0):
    b = np.deg2rad(bearings)
    data = m.t["marine_acoustic_msgs/msg/SonarImageData"](
        is_bigendian=False, dtype=dtype, beam_count=image.shape[1],
        data=np.ascontiguousarray(image).view(np.uint8).ravel())
    info = m.t["marine_acoustic_msgs/msg/PingInfo"](
        frequency=1.2e6, sound_speed=1500.0, tx_beamwidths=np.zeros(0, np.float32),
        rx_beamwidths=np.zeros(0, np.float32))
    return m.t["marine_acoustic_msgs/msg/ProjectedSonarImage"](
        header=m.header(t_ns, "sonar"), ping_info=info,
        beam_directions=[m.vector(0.0, -np.sin(x), np.cos(x)) for x in b],
        ranges=np.asarray(ranges, np.float32), image=data)


def _robot_bag(path: Path, ros1: bool, drop: int | None = None, range_change: int | None = None,
               extra: list | None = None) -> Path:
    m = Messages(ros1)
    t0 = 1_600_000_000 * 10**9
    items = []
    for k in range(12):
        if k == drop:
            continue
        image = np.full((N_RANGES, N_BEAMS), 10, np.uint8)
        image[5, 0] = 200  # near, leftmost beam
        ranges = RANGES if range_change is None or k < range_change else RANGES * 2
        items.append(("/oculus/sonar_image", "marine_acoustic_msgs/msg/ProjectedSonarImage",
                      t0 + k * 100_000_000, _sonar(m, t0 + k * 100_000_000, image, ranges)))
    unknown = np.zeros(9)
    unknown[0] = -1.0
    for i in range(60):  # 50 Hz
        t = t0 + i * 20_000_000
        items.append(("/imu/raw", "sensor_msgs/msg/Imu", t, m.t["sensor_msgs/msg/Imu"](
            header=m.header(t, "imu"), orientation=m.quat(np.array([0, 0, 0, 1.0])),
            orientation_covariance=unknown, angular_velocity=m.vector(0.1, 0.0, 0.0),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=m.vector(0, 0, 9.8),
            linear_acceleration_covariance=np.zeros(9))))
    for i in range(12):
        t = t0 + i * 100_000_000
        items.append(("/bar30/pressure", "sensor_msgs/msg/FluidPressure", t,
                      m.t["sensor_msgs/msg/FluidPressure"](
                          header=m.header(t, "base_link"),
                          fluid_pressure=101325.0 + 1025.0 * 9.80665 * 3.0, variance=0.0)))
        items.append(("/joint_states", "sensor_msgs/msg/JointState", t,
                      m.t["sensor_msgs/msg/JointState"](
                          header=m.header(t, "base_link"), name=["steer", "rl", "rr", "fw"],
                          position=np.array([0.2, 0.0, 0.0, 0.0]),
                          velocity=np.array([0.0, 2.0, 2.2, 2.1]), effort=np.zeros(0))))
        pose = m.t["geometry_msgs/msg/Pose"](
            position=m.t["geometry_msgs/msg/Point"](x=0.01 * i, y=0.0, z=0.0),
            orientation=m.quat(np.array([0, 0, 0, 1.0])))
        items.append(("/mocap/pose", "geometry_msgs/msg/PoseStamped", t,
                      m.t["geometry_msgs/msg/PoseStamped"](header=m.header(t, "world"),
                                                           pose=pose)))
    _write_bag(path, ros1, items + (extra or []))
    return path


ROBOT_YAML = {
    "sonar": {"mount": {"tilt_deg": 15.0, "elevation_width_deg": 20.0, "height_m": 0.3,
                        "mount_x_m": 0.9, "mount_y_m": 0.0}},
    "imu": {"topic": "/imu/raw", "rpy_deg": [0.0, 0.0, 90.0], "time_offset_s": 0.5},
    "depth": {"topic": "/bar30/pressure"},
    "wheels": {"topic": "/joint_states", "wheel_radius_m": 0.05, "arm_m": 0.8, "track_m": 0.9,
               "joints": {"front": "fw", "left": "rl", "right": "rr", "steer": "steer"}},
    "groundtruth": {"topic": "/mocap/pose", "xyz_m": [1.0, 2.0, 0.0], "rpy_deg": [0, 0, 90]},
}


def _config(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "import.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("ros1", [False, True], ids=["ros2", "ros1"])
def test_a_robot_bag_with_an_import_yaml(tmp_path, ros1):
    bag = _robot_bag(tmp_path / ("robot.bag" if ros1 else "robot"), ros1, drop=6)
    summary = import_recording("rosbag", bag, tmp_path / "rec", _config(tmp_path, ROBOT_YAML))
    rec = open_recording(tmp_path / "rec")
    assert len(rec) == 11 and rec.frame_t[0] == 0.0 and rec.frame_t[-1] == pytest.approx(1.1)
    g = rec.geometry
    assert (g.n_range_bins, g.n_beams, g.fov_deg) == (N_RANGES, N_BEAMS, pytest.approx(40.0))
    assert g.range_min_m == pytest.approx(0.5) and g.range_max_m == pytest.approx(4.0)
    assert g.tilt_deg == 15.0 and g.bearings_deg is None
    assert rec.frame(0)[5, 0] == 200  # the leftmost beam stays in column 0
    # IMU: the yaw-90 mount turns the IMU's x rate into the body's y; the offset moves it.
    assert np.allclose(rec.imu.gyro, [0.0, 0.1, 0.0]) and rec.imu.quat is None
    assert rec.imu.t[0] == pytest.approx(0.5)
    assert np.allclose(rec.depth.depth, 3.0)
    w = rec.wheels
    assert np.allclose([w.v_front[0], w.v_left[0], w.v_right[0], w.steer[0]],
                       [0.105, 0.1, 0.11, 0.2])
    # Ground truth: x along the mocap frame becomes y of the plate, offset by (1, 2).
    assert np.allclose(rec.groundtruth.position[3], [1.0, 2.03, 0.0])
    assert any("1 gap(s)" in n and "sonar" in n for n in summary.notes)
    assert (tmp_path / "rec" / "import.yaml").exists()


def test_a_range_change_is_resampled_or_refused(tmp_path):
    bag = _robot_bag(tmp_path / "robot", False, range_change=6)
    config = {"sonar": {"mount": ROBOT_YAML["sonar"]["mount"]}, "imu": None, "depth": None,
              "wheels": None, "groundtruth": None}
    summary = import_recording("rosbag", bag, tmp_path / "rec", _config(tmp_path, config))
    assert any("changed at /oculus/sonar_image message 7" in n for n in summary.notes)
    rec = open_recording(tmp_path / "rec")
    # Range doubled: the bright bin at 0.5 + 5 x 0.113 m now shows at 2 x that range, which on
    # the first ping's grid lies (2 x 1.065 - 0.5) / 0.113 = 14.4 bins out; bins beyond the
    # first grid's 4 m are simply not kept.
    column = rec.frame(8)[:, 0].astype(float)
    assert 14 <= int(np.argmax(column)) <= 15 and rec.frame(0)[5, 0] == 200
    config["sonar"]["on_geometry_change"] = "refuse"
    with pytest.raises(HullSlamError, match="message 7: the sonar's range or beam table changed"):
        import_recording("rosbag", bag, tmp_path / "rec2", _config(tmp_path, config))
    assert not (tmp_path / "rec2").exists()


def test_oculus_pings_in_a_bag_keep_their_pixels(tmp_path):
    """sonar_oculus/OculusPing (Bruce SLAM's) with the three real pings as PNG CompressedImage."""
    m = Messages(True)
    meta = json.loads((OCULUS / "ping_metadata.json").read_text())
    bearings = np.loadtxt(OCULUS / "bearings_deg.csv", comments="#")  # the file's, starboard +
    items = []
    for k, ping in enumerate(meta):
        image = cv2.imread(str(OCULUS / Path(ping["file"]).name), cv2.IMREAD_UNCHANGED)
        t = 1_600_000_000 * 10**9 + k * 100_000_000
        fire = m.t["sonar_oculus/msg/OculusFire"](
            header=m.header(t, "sonar"), mode=2, gamma=127, flags=25, range=2.0, gain=50.0,
            speed_of_sound=1490.0, salinity=0.0)
        png = m.t["sensor_msgs/msg/CompressedImage"](
            header=m.header(t, "sonar"), format="png",
            data=np.frombuffer(cv2.imencode(".png", image)[1].tobytes(), np.uint8))
        msg = m.t["sonar_oculus/msg/OculusPing"](
            header=m.header(t, "sonar"), fire_msg=fire, ping_id=415323 + k, part_number=1042,
            start_time=0, bearings=np.round(bearings * 100).astype(np.int16),
            range_resolution=ping["rangeRes"], num_ranges=ping["nRanges"],
            num_beams=ping["nBeams"], ping=png)
        items.append(("/sonar_oculus_node/M1200d/ping", "sonar_oculus/msg/OculusPing", t, msg))
    _write_bag(tmp_path / "bruce.bag", True, items)
    import_recording("rosbag", tmp_path / "bruce.bag", tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    for k, ping in enumerate(meta):
        expected = cv2.imread(str(OCULUS / Path(ping["file"]).name), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(rec.frame(k), expected)
    assert np.allclose(np.rad2deg(rec.geometry.bearings_rad), -bearings, atol=1e-9)
    assert rec.geometry.range_max_m == pytest.approx(702 * meta[0]["rangeRes"], abs=1e-6)


def test_image_topic_with_a_geometry_file_keeps_16_bits(tmp_path):
    m = Messages(False)
    items = []
    rng = np.random.default_rng(4)
    images = [rng.integers(0, 65535, (N_RANGES, N_BEAMS), dtype=np.uint16) for _ in range(3)]
    for k, image in enumerate(images):
        t = 10**18 + k * 10**8
        items.append(("/sonar/polar", "sensor_msgs/msg/Image", t, m.t["sensor_msgs/msg/Image"](
            header=m.header(t, "sonar"), height=N_RANGES, width=N_BEAMS, encoding="mono16",
            is_bigendian=0, step=2 * N_BEAMS, data=image.view(np.uint8).ravel())))
    _write_bag(tmp_path / "img", False, items)
    sonar = {"fov_deg": 40.0, "n_beams": N_BEAMS, "range_min_m": 0.5, "range_max_m": 4.0,
             "n_range_bins": N_RANGES, "tilt_deg": 10.0, "elevation_width_deg": 20.0,
             "height_m": 0.3, "mount_x_m": 1.0, "mount_y_m": 0.0}
    (tmp_path / "geom.yaml").write_text(yaml.safe_dump(sonar))
    config = _config(tmp_path, {"sonar": {"topic": "/sonar/polar", "geometry": "geom.yaml"}})
    import_recording("rosbag", tmp_path / "img", tmp_path / "rec", config)
    rec = open_recording(tmp_path / "rec")
    assert rec.frame(2).dtype == np.uint16 and np.array_equal(rec.frame(2), images[2])


def test_errors_name_the_problem(tmp_path):
    bag = _robot_bag(tmp_path / "robot", False)
    with pytest.raises(HullSlamError, match=r"no topic /nope \(imu.topic\); the bag has "
                                            r".*/imu/raw \(sensor_msgs/msg/Imu\)"):
        import_recording("rosbag", bag, tmp_path / "a", _config(tmp_path,
                                                                {"imu": {"topic": "/nope"}}))
    with pytest.raises(HullSlamError, match="topic /imu/raw has type sensor_msgs/msg/Imu, "
                                            "which sonar cannot read"):
        import_recording("rosbag", bag, tmp_path / "b",
                         _config(tmp_path, {"sonar": {"topic": "/imu/raw"}}))
    with pytest.raises(HullSlamError, match=r"import.yaml: imu.rpy_degs: unknown key"):
        import_recording("rosbag", bag, tmp_path / "c", _config(tmp_path,
                                                                {"imu": {"rpy_degs": [0, 0, 0]}}))
    with pytest.raises(HullSlamError, match="do not overlap the sonar frames.*imu.time_offset_s"):
        import_recording("rosbag", bag, tmp_path / "d",
                         _config(tmp_path, {**ROBOT_YAML, "imu": {**ROBOT_YAML["imu"],
                                                                  "time_offset_s": 60.0}}))
    _write_bag(tmp_path / "empty", False, [])
    with pytest.raises(HullSlamError, match="the bag has no messages"):
        import_recording("rosbag", tmp_path / "empty", tmp_path / "e")
    two_imus = _robot_bag(tmp_path / "two_imus", False, extra=[
        ("/imu/other", "sensor_msgs/msg/Imu", 1_600_000_000 * 10**9, _still_imu())])
    with pytest.raises(HullSlamError, match=r"several imu topics \(/imu/other, /imu/raw\)"):
        import_recording("rosbag", two_imus, tmp_path / "f")
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no partial folders


def _still_imu():
    m = Messages(False)
    return m.t["sensor_msgs/msg/Imu"](
        header=m.header(1_600_000_000 * 10**9, "imu"), orientation=m.quat(np.array([0, 0, 0, 1.])),
        orientation_covariance=np.zeros(9), angular_velocity=m.vector(0, 0, 0),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=m.vector(0, 0, 9.8),
        linear_acceleration_covariance=np.zeros(9))


@pytest.mark.parametrize("ros1", [False, True], ids=["ros2", "ros1"])
def test_a_truncated_bag_is_one_clear_error(tiny_recording, tmp_path, ros1):
    bag = tmp_path / ("t.bag" if ros1 else "t")
    export_rosbag(tiny_recording, bag, ros1=ros1)
    data = bag if ros1 else next(bag.glob("*.db3"))
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(HullSlamError, match="truncated bag"):
        import_recording("rosbag", bag, tmp_path / "rec")
    assert not (tmp_path / "rec").exists()


def test_cli_export_and_import(tiny_recording, tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["--quiet", "export", "rosbag", str(tiny_recording), "--out",
                                  str(tmp_path / "t.bag"), "--ros1"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(main, ["--quiet", "import", "rosbag", str(tmp_path / "t.bag"),
                                  "--out", str(tmp_path / "rec")])
    assert result.exit_code == 0, result.output
    assert "116 frames" in result.output or "frames" in result.output
    assert len(open_recording(tmp_path / "rec")) == len(open_recording(tiny_recording))
    result = runner.invoke(main, ["export", "rosbag", str(tiny_recording), "--out",
                                  str(tmp_path / "t.bag")])
    assert result.exit_code == 1 and result.output.startswith("error: ")
    assert result.output.count("\n") == 1
    result = runner.invoke(main, ["import", "nope", str(tmp_path / "t.bag"), "--out",
                                  str(tmp_path / "x")])
    assert result.exit_code == 1 and "unknown import kind 'nope'; known: images, oculus, " \
                                     "rosbag" in result.output


def test_export_stamps_start_at_the_epoch(tiny_recording, tmp_path):
    from rosbags.highlevel import AnyReader

    export_rosbag(tiny_recording, tmp_path / "b")
    with AnyReader([tmp_path / "b"]) as reader:
        assert reader.start_time == EPOCH_NS


def test_odometry_wheels_float_depth_and_imu_orientation(tmp_path):
    """nav_msgs/Odometry as the tricycle's wheels (consistent with wheel_odometry's model),
    std_msgs/Float64 depth (bag times), an IMU orientation turned into the body frame."""
    m = Messages(False)
    t0 = 1_600_000_000 * 10**9
    items = []
    for k in range(5):
        t = t0 + k * 100_000_000
        image = np.full((N_RANGES, N_BEAMS), 10, np.uint8)
        items.append(("/sonar", "marine_acoustic_msgs/msg/ProjectedSonarImage", t,
                      _sonar(m, t, image)))
        twist = m.t["geometry_msgs/msg/Twist"](linear=m.vector(0.1, 0, 0),
                                               angular=m.vector(0, 0, 0.05))
        odom = m.t["nav_msgs/msg/Odometry"](
            header=m.header(t, "odom"), child_frame_id="base_link",
            pose=m.t["geometry_msgs/msg/PoseWithCovariance"](
                pose=m.t["geometry_msgs/msg/Pose"](
                    position=m.t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=m.quat(np.array([0, 0, 0, 1.0]))), covariance=np.zeros(36)),
            twist=m.t["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                               covariance=np.zeros(36)))
        items.append(("/odom", "nav_msgs/msg/Odometry", t, odom))
        items.append(("/depth", "std_msgs/msg/Float64", t + 50_000_000,
                      m.t["std_msgs/msg/Float64"](data=2.5 + 0.01 * k)))
        q = np.array([0.0, 0.0, np.sin(0.15), np.cos(0.15)])  # yaw 0.3 rad of the IMU
        items.append(("/imu", "sensor_msgs/msg/Imu", t, m.t["sensor_msgs/msg/Imu"](
            header=m.header(t, "imu"), orientation=m.quat(q), orientation_covariance=np.zeros(9),
            angular_velocity=m.vector(0, 0, 0.05), angular_velocity_covariance=np.zeros(9),
            linear_acceleration=m.vector(0, 0, 9.8), linear_acceleration_covariance=np.zeros(9))))
    _write_bag(tmp_path / "odom", False, items)
    config = {"wheels": {"topic": "/odom", "arm_m": 0.8, "track_m": 0.9, "wheel_radius_m": 0.1},
              "depth": {"topic": "/depth"}, "imu": {"rpy_deg": [180.0, 0.0, 0.0]},
              "groundtruth": None}
    import_recording("rosbag", tmp_path / "odom", tmp_path / "rec", _config(tmp_path, config))
    rec = open_recording(tmp_path / "rec")
    w = rec.wheels
    # wheel_odometry's tricycle: v = vf cos(a) = (vl + vr) / 2, w = vf sin(a) / arm = (vr - vl)
    # / track.
    assert np.allclose(w.v_front * np.cos(w.steer), 0.1)
    assert np.allclose(w.v_front * np.sin(w.steer) / 0.8, 0.05)
    assert np.allclose((w.v_left + w.v_right) / 2, 0.1)
    assert np.allclose((w.v_right - w.v_left) / 0.9, 0.05)
    assert np.allclose(rec.depth.t, np.arange(5) * 0.1 + 0.05)
    assert np.allclose(rec.depth.depth, 2.5 + 0.01 * np.arange(5))
    # IMU upside down (roll 180 deg): the body's rate is -z, and local-level <- body composes
    # the IMU's yaw with the mount.
    assert np.allclose(rec.imu.gyro, [0.0, 0.0, -0.05])
    from scipy.spatial.transform import Rotation

    expected = (Rotation.from_euler("z", 0.3) * Rotation.from_euler("x", np.pi).inv()).as_quat()
    assert np.allclose(np.abs(rec.imu.quat[0] @ expected), 1.0)


class MyFolders(ImageFolderImporter):
    name = "myfolders"


def test_importers_from_entry_points(monkeypatch):
    import importlib
    from importlib.metadata import EntryPoint

    import hullslam.io.importers as importers
    import hullslam.plugins

    plugin = EntryPoint("myfolders", f"{__name__}:MyFolders", importers.ENTRY_POINT_GROUP)
    monkeypatch.setattr(hullslam.plugins, "entry_points",
                        lambda group: [plugin] if group == importers.ENTRY_POINT_GROUP else [])
    try:
        importlib.reload(importers)
        assert set(importers.IMPORTERS) == {"rosbag", "oculus", "images", "myfolders"}
        assert isinstance(importers.get_importer("myfolders"), MyFolders)
    finally:
        monkeypatch.undo()
        importlib.reload(importers)
    assert "myfolders" not in importers.IMPORTERS


def test_an_import_yaml_overrides_what_an_export_carries(tiny_recording, tmp_path):
    export_rosbag(tiny_recording, tmp_path / "bag")
    mount = {"tilt_deg": 25.0, "elevation_width_deg": 14.0, "height_m": 0.4, "mount_x_m": 0.7,
             "mount_y_m": 0.1}
    config = _config(tmp_path, {"sonar": {"mount": mount, "stamp": "bag"}, "imu": None})
    summary = import_recording("rosbag", tmp_path / "bag", tmp_path / "rec", config)
    rec, original = open_recording(tmp_path / "rec"), open_recording(tiny_recording)
    g = rec.geometry
    assert (g.tilt_deg, g.elevation_width_deg, g.height_m, g.mount_x_m, g.mount_y_m) == \
        tuple(mount.values())
    assert g.n_beams == original.geometry.n_beams and rec.imu is None
    assert np.array_equal(rec.frame_t, original.frame_t)  # bag times = header stamps here
    assert "imu" not in summary.streams
