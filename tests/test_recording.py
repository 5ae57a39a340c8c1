"""Recording folders: round trip, validation errors naming file and row, foreign recordings."""

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hullslam import HullSlamError
from hullslam.config.schema import HullConfig
from hullslam.geometry.sonar import SonarGeometry
from hullslam.io import RecordingWriter, open_recording
from hullslam.io.recording import (
    HullFile,
    RobotFile,
    coverage_notes,
    recording_of_frame,
    skipping_bad_frames,
)
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.trajectory import Trajectory, planar_quat

GEOMETRY = SonarGeometry(n_beams=32, n_range_bins=48)
ROBOT = RobotFile(arm_m=0.7, track_m=0.85, wheel_radius_m=0.08)


def _write(out: Path, n_frames: int = 4) -> dict:
    rng = np.random.default_rng(0)
    t = np.arange(n_frames) * 0.1
    images = [rng.integers(0, 65535, GEOMETRY.shape, dtype=np.uint16) for _ in t]
    tw = np.arange(0, 0.4, 0.05)
    wheels = WheelSeries(tw, np.full_like(tw, 0.2), np.full_like(tw, 0.19),
                         np.where(tw > 0.2, np.nan, 0.21), np.full_like(tw, 0.01))
    imu = ImuSeries(tw, rng.normal(size=(len(tw), 3)), rng.normal(size=(len(tw), 3)),
                    np.tile([0.0, 0.0, 0.0, 1.0], (len(tw), 1)))
    depth = DepthSeries(t, 6.0 + 0.01 * t)
    gt = Trajectory(t, np.column_stack([100 + 0.2 * t, np.full_like(t, 6.0), 0 * t]),
                    planar_quat(0.1 * t))
    with RecordingWriter(out, GEOMETRY, rate_hz=10.0) as writer:
        for ti, image in zip(t, images, strict=True):
            writer.add_frame(ti, image)
        writer.write_wheels(wheels)
        writer.write_imu(imu)
        writer.write_depth(depth)
        writer.write_groundtruth(gt)
        writer.write_hull(HullFile(hull=HullConfig()))
        writer.write_objects([])
        writer.write_robot(ROBOT)
        writer.commit()
    return {"images": images, "wheels": wheels, "imu": imu, "depth": depth, "gt": gt}


def test_round_trip(tmp_path):
    data = _write(tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    assert len(rec) == 4 and rec.geometry == GEOMETRY and rec.rate_hz == 10.0
    np.testing.assert_array_equal(rec.frame(2), data["images"][2])
    np.testing.assert_allclose(rec.wheels.v_left, data["wheels"].v_left)
    # A dropped-out encoder reading is an empty cell on disk and NaN in memory.
    np.testing.assert_array_equal(np.isnan(rec.wheels.v_right), np.isnan(data["wheels"].v_right))
    np.testing.assert_allclose(rec.imu.gyro, data["imu"].gyro, rtol=1e-8)
    np.testing.assert_allclose(rec.groundtruth.position, data["gt"].position)
    np.testing.assert_allclose(rec.groundtruth.yaw, 0.1 * data["gt"].t, atol=1e-9)
    assert rec.hull.hull == HullConfig() and rec.objects == ()
    assert rec.robot == ROBOT and rec.robot.robot().track_m == 0.85
    assert rec.notes == ()


def test_refuses_to_overwrite(tmp_path):
    out = tmp_path / "rec"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    with pytest.raises(HullSlamError, match="already exists"):
        RecordingWriter(out, GEOMETRY)
    assert (out / "precious.txt").read_text() == "keep me"


def test_failed_write_leaves_no_folder(tmp_path):
    with pytest.raises(RuntimeError), RecordingWriter(tmp_path / "rec", GEOMETRY) as writer:
        writer.add_frame(0.0, np.zeros(GEOMETRY.shape, np.uint16))
        raise RuntimeError("simulated crash")
    assert list(tmp_path.iterdir()) == []


def test_missing_frame_file(tmp_path):
    _write(tmp_path / "rec")
    (tmp_path / "rec" / "frames" / "000002.png").unlink()
    with pytest.raises(HullSlamError, match=r"000002\.png: missing \(frames\.csv row 4;"):
        open_recording(tmp_path / "rec")


def test_wrong_image_shape(tmp_path):
    _write(tmp_path / "rec")
    cv2.imwrite(str(tmp_path / "rec" / "frames" / "000001.png"), np.zeros((10, 10), np.uint8))
    rec = open_recording(tmp_path / "rec")
    with pytest.raises(HullSlamError, match=r"000001\.png: image is 10 x 10, sonar\.yaml says"):
        rec.frame(1)


def test_non_monotonic_time(tmp_path):
    _write(tmp_path / "rec")
    path = tmp_path / "rec" / "depth.csv"
    lines = path.read_text().splitlines()
    lines[2], lines[3] = lines[3], lines[2]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(HullSlamError, match=r"depth\.csv: row 4: t does not increase"):
        open_recording(tmp_path / "rec")


def test_nan_is_an_error_naming_row_and_column(tmp_path):
    _write(tmp_path / "rec")
    path = tmp_path / "rec" / "imu.csv"
    lines = path.read_text().splitlines()
    cells = lines[3].split(",")
    cells[4] = "nan"
    lines[3] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(HullSlamError, match=r"imu\.csv: row 4, column ax: nan is not finite"):
        open_recording(tmp_path / "rec")


def test_malformed_yaml(tmp_path):
    _write(tmp_path / "rec")
    (tmp_path / "rec" / "sonar.yaml").write_text("fov_deg: [130\n")
    with pytest.raises(HullSlamError, match=r"sonar\.yaml: line \d+ malformed YAML"):
        open_recording(tmp_path / "rec")


def test_sonar_yaml_unknown_key(tmp_path):
    _write(tmp_path / "rec")
    path = tmp_path / "rec" / "sonar.yaml"
    data = yaml.safe_load(path.read_text())
    data["n_beam"] = data.pop("n_beams")
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(HullSlamError, match=r"sonar\.yaml: .*n_beams: Field required"):
        open_recording(tmp_path / "rec")


def test_optional_files_are_optional(tmp_path):
    _write(tmp_path / "rec")
    for name in ("wheels.csv", "imu.csv", "depth.csv", "groundtruth.csv", "hull.yaml",
                 "objects.yaml", "robot.yaml"):
        (tmp_path / "rec" / name).unlink()
    rec = open_recording(tmp_path / "rec")
    assert rec.wheels is None and rec.groundtruth is None and rec.robot is None
    assert len(rec.notes) == 7 and any("wheels.csv" in n for n in rec.notes)


def test_robot_yaml_errors_name_the_field(tmp_path):
    _write(tmp_path / "rec")
    (tmp_path / "rec" / "robot.yaml").write_text("arm_m: 0.7\nsensors: {depth: {lever_z_m: 9}}\n")
    with pytest.raises(HullSlamError, match=r"robot.yaml: sensors.depth.lever_z_m"):
        open_recording(tmp_path / "rec")


def test_foreign_recording_with_real_pings(oculus_rec):
    rec = open_recording(oculus_rec)
    assert len(rec) == 3 and rec.frame(0).dtype == np.uint8
    assert rec.geometry.bearings_rad[0] == pytest.approx(np.deg2rad(30.0))
    # The static sonar's bright band of bottom returns sits at 0.7-1.2 m (its README).
    profile = rec.frame(0).mean(axis=1)
    peak_range = rec.geometry.ranges_m[int(np.argmax(profile))]
    assert 0.6 < peak_range < 1.3


def test_a_sensor_file_that_ends_before_the_sonar_is_noted(tmp_path):
    """The warning names the file, when it ends, by how much, and what that does to a run."""
    data = _write(tmp_path / "rec", n_frames=20)  # frames 0 .. 1.9 s, sensors to 0.35 s
    rec = open_recording(tmp_path / "rec")
    assert data["wheels"].t[-1] == pytest.approx(0.35)
    assert rec.warnings[0] == ("wheels.csv ends at 0.35 s, 1.55 s before the last sonar frame "
                               "(1.90 s): after it, there is no wheel odometry (the back-end "
                               "skips those constraints, with a warning each)")
    assert rec.warnings[1].startswith("imu.csv ends at 0.35 s, 1.55 s before the last sonar "
                                      "frame (1.90 s): after it, the IMU factors hold its last "
                                      "reading")
    assert len(rec.warnings) == 2  # depth.csv and groundtruth.csv cover every frame
    assert set(rec.warnings) <= set(rec.notes)  # the notes go into run.json and the report


def test_coverage_notes_both_ends_within_two_sample_intervals():
    frame_t = np.arange(0.0, 10.0, 0.1)  # the last frame at 9.9 s
    late = np.arange(3.0, 9.95, 0.05)  # starts 3 s late, ends 0.0 s before the last frame
    early = np.arange(0.0, 9.75, 0.05)  # ends 0.15 s before: within 2 x 0.1 s, no note
    notes = coverage_notes(frame_t, {"depth.csv": late, "wheels.csv": early,
                                     "groundtruth.csv": np.arange(0.0, 5.0, 0.1)})
    assert notes == [
        "depth.csv starts at 3.00 s, 3.00 s after the first sonar frame (0.00 s): before it, "
        "the depth priors hold its first reading",
        "groundtruth.csv ends at 4.90 s, 5.00 s before the last sonar frame (9.90 s): after "
        "it, there is no truth: evaluating a run fails (trim frames.csv to its span, or remove "
        "it to run without evaluation)"]


def test_frames_that_frames_csv_does_not_list_are_noted(tmp_path):
    _write(tmp_path / "rec", n_frames=8)
    lines = (tmp_path / "rec" / "frames.csv").read_text().splitlines()
    (tmp_path / "rec" / "frames.csv").write_text("\n".join(lines[:6]) + "\n")  # 5 frames
    rec = open_recording(tmp_path / "rec")
    assert len(rec) == 5
    assert rec.warnings[0] == ("frames/ holds 3 frame files that frames.csv does not list "
                               "(000005.png, 000006.png, 000007.png): not used; frames.csv "
                               "has 5 rows (truncated?)")


def test_bad_frames_stop_the_reader_unless_skipped(tmp_path):
    data = _write(tmp_path / "rec", n_frames=8)
    (tmp_path / "rec" / "frames" / "000002.png").unlink()
    (tmp_path / "rec" / "frames" / "000005.png").write_bytes(b"not a png")
    with pytest.raises(HullSlamError, match=r"000002\.png: missing \(frames\.csv row 4; "
                                            r"--skip-bad-frames leaves out such frames\)"):
        open_recording(tmp_path / "rec")
    rec = open_recording(tmp_path / "rec", skip_bad_frames=True)
    assert len(rec) == 6 and list(rec.frame_index) == [0, 1, 3, 4, 6, 7]
    np.testing.assert_allclose(rec.frame_t, np.array([0, 1, 3, 4, 6, 7]) * 0.1)
    np.testing.assert_array_equal(rec.frame(4), data["images"][6])
    assert rec.warnings[0] == ("skipped 2 bad frames of 8 (--skip-bad-frames): row 4 "
                               "(000002.png: missing), row 7 (000005.png: not a readable "
                               "image)")
    # The CLI's flag reaches a reader that its caller opens without saying (the pipeline).
    with skipping_bad_frames():
        assert len(open_recording(tmp_path / "rec")) == 6
    with pytest.raises(HullSlamError, match="missing"):
        open_recording(tmp_path / "rec")


def test_a_corrupt_frame_met_during_a_run_names_its_row_and_the_flag(tmp_path):
    _write(tmp_path / "rec", n_frames=6)
    (tmp_path / "rec" / "frames" / "000003.png").write_bytes(b"\x89PNG broken")
    rec = open_recording(tmp_path / "rec")  # only frame 0 is read up front
    with pytest.raises(HullSlamError, match=r"000003\.png: not a readable image \(frames\.csv "
                                            r"row 5; --skip-bad-frames leaves out"):
        rec.frame(3)


def test_the_recording_of_a_frame_file(tmp_path):
    _write(tmp_path / "rec")
    assert recording_of_frame(tmp_path / "rec" / "frames" / "000001.png") == tmp_path / "rec"
    assert recording_of_frame(tmp_path / "rec" / "sonar.yaml") is None
    cv2.imwrite(str(tmp_path / "loose.png"), np.zeros((4, 4), np.uint8))
    assert recording_of_frame(tmp_path / "loose.png") is None
