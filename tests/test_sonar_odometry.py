"""Sonar odometry: the lever-arm geometry, a simulated run against truth, foreign recordings."""

import dataclasses
import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.config.frontend import SonarOdometryConfig
from hullslam.evaluation.consistency import nees, planar_errors
from hullslam.frontend.sonar_odometry import (
    body_motion,
    calibrated_covariance,
    is_standstill,
    run_sonar_odometry,
    sonar_motion,
)
from hullslam.geometry import se3
from hullslam.io.csvio import read_table
from hullslam.io.recording import RecordingWriter, open_recording
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries

STRAIGHT = {
    "name": "odometry_test",
    "seed": 5,
    "world": {"bilge_keel": False, "fouling": {"contrast": 0.5, "patch_scale_m": 0.6}},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 8.0, "yaw_deg": 0.0},
                "length_m": 1.5, "speed_mps": 0.15},
}


def run(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args], catch_exceptions=False)


@pytest.mark.parametrize("yaw", [0.0, 0.05, -0.2])
def test_body_motion_undoes_the_lever_arm(yaw):
    mount = (1.141, 0.05)
    bTs = se3.planar(*mount, 0.0)
    b1Tb2 = se3.planar(0.03, -0.01, yaw)
    s1Ts2 = se3.inverse(bTs) @ b1Tb2 @ bTs
    got, _ = body_motion(s1Ts2, np.eye(3), mount)
    np.testing.assert_allclose(got, b1Tb2, atol=1e-12)
    # sonar_motion is its inverse: the sonar's motion of the same body motion.
    np.testing.assert_allclose(sonar_motion(b1Tb2, mount), s1Ts2, atol=1e-12)


def test_body_motion_covariance_is_the_linearised_map():
    mount = (1.141, 0.0)
    x0 = np.array([0.04, 0.01, 0.1])
    cov = np.diag([1e-6, 4e-6, 1e-5])

    def f(x):
        T, _ = body_motion(se3.planar(*x), cov, mount)
        return np.array([T[0, 3], T[1, 3], se3.yaw_of(T)])

    jac = np.column_stack([(f(x0 + d) - f(x0 - d)) / 2e-7 for d in np.eye(3) * 1e-7])
    _, got = body_motion(se3.planar(*x0), cov, mount)
    np.testing.assert_allclose(got, jac @ cov @ jac.T, rtol=1e-5, atol=1e-14)


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("odo")
    (tmp / "s.yaml").write_text(yaml.safe_dump(STRAIGHT))
    assert run("simulate", str(tmp / "s.yaml"), "--out", str(tmp / "rec")).exit_code == 0
    result = run("odometry", str(tmp / "rec"), "--out", str(tmp / "run"))
    assert result.exit_code == 0, result.output
    return tmp / "run"


def test_run_folder_contract(straight_run):
    for name in ("config.yaml", "run.json", "trajectory_est.tum", "trajectory_gt.tum",
                 "metrics.json", "registrations.csv", "report.html", "plots/psr.png",
                 "plots/velocity.png", "plots/trajectory.png"):
        assert (straight_run / name).exists(), name
    table = read_table(straight_run / "registrations.csv",
                       ("t", "tx", "ty", "dtheta", "psr", "accepted", "time_ms"),
                       increasing="t")
    assert len(table["t"]) >= 30
    info = json.loads((straight_run / "run.json").read_text())
    assert "sonar_odometry" in info["stage_timings_s"] and info["libraries"]["numpy"]


def test_straight_lane_is_tracked(straight_run):
    # 1.5 m at 8 m depth, default sonar and preset; measured: distance error 1.1 %, error
    # build-up 2.1 %, ATE max 3.1 cm (the 30 m weld-line runs reach 1.6 %, RESULTS.md).
    metrics = json.loads((straight_run / "metrics.json").read_text())
    assert metrics["distance_true_m"]["value"] == pytest.approx(1.5, abs=0.02)
    assert metrics["accepted_pct"]["value"] > 90
    assert metrics["distance_error_pct"]["value"] < 3.0
    assert metrics["ebu_final_pct"]["value"] < 4.0
    assert metrics["ate_max_m"]["value"] < 0.05


def test_gyro_heading_option(straight_run, tmp_path):
    rec = straight_run.parent / "rec"
    result = run("odometry", str(rec), "--out", str(tmp_path / "gyro"),
                 "--set", "sonar_odometry.rotation=gyro")
    assert result.exit_code == 0, result.output
    metrics = json.loads((tmp_path / "gyro" / "metrics.json").read_text())
    # The MTi-20 gyro over ~12 s: its bias (18 deg/h in-run, drawn per mission) gave 0.12 deg.
    assert abs(metrics["heading_error_final_deg"]["value"]) < 0.5
    assert metrics["distance_error_pct"]["value"] < 3.0


def test_odometry_on_a_static_real_sonar(oculus_rec, tmp_path):
    result = run("odometry", str(oculus_rec), "--out", str(tmp_path / "run"),
                 "--set", "sonar_odometry.n_f=1", "--set", "sonar_odometry.psr_min=0",
                 "--set", "sonar_odometry.width_px=256")
    assert result.exit_code == 0, result.output
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["registrations"]["value"] == 2
    assert metrics["distance_est_m"]["value"] < 0.01  # the sonar did not move
    assert not (tmp_path / "run" / "trajectory_gt.tum").exists()


@pytest.mark.parametrize("polar", [False, True])
def test_register_command_sign_convention(oculus_rec, tmp_path, polar):
    import cv2

    image1 = cv2.imread(str(oculus_rec / "frames" / "000000.png"), cv2.IMREAD_UNCHANGED)
    tx, ty = 7, -4  # image2(row, col) = image1(row - ty, col - tx)
    image2 = np.roll(image1, (ty, tx), axis=(0, 1))
    cv2.imwrite(str(tmp_path / "a.png"), image1)
    cv2.imwrite(str(tmp_path / "b.png"), image2)
    args = ["register", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--json"]
    if polar:
        args += ["--polar", "--sonar", str(oculus_rec / "sonar.yaml")]
    result = run(*args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["tx_px"] == pytest.approx(tx, abs=0.1)
    assert out["ty_px"] == pytest.approx(ty, abs=0.1)
    assert {"psr", "fc", "time_ms"} <= set(out)
    if polar:  # content moving to higher columns = a left (counter-clockwise) turn
        bearings = np.array(yaml.safe_load((oculus_rec / "sonar.yaml").read_text())
                            ["bearings_deg"])
        expected = np.mean(bearings[:-tx] - bearings[tx:])  # every beam moved tx columns
        assert out["rotation_deg"] == pytest.approx(expected, abs=0.02)
        assert 7 * 0.2 < out["rotation_deg"] < 7 * 0.27


def test_too_few_frames_is_one_line(oculus_rec, tmp_path):
    result = CliRunner().invoke(main, ["odometry", str(oculus_rec), "--out", str(tmp_path / "r"),
                                       "--set", "sonar_odometry.n_f=5"])
    assert result.exit_code == 1 and "needs at least 6" in result.output
    assert not (tmp_path / "r").exists()


# --- standstill ----------------------------------------------------------------------------


def write_resting_recording(out, wheel_speed_mps: float, up_body=(0.0, -1.0, 0.0),
                            depth_m: float | None = None):
    """13 frames rendered at one pose on the flat side (new speckle each), encoders reading
    ``wheel_speed_mps`` with their noise, the gyro at rest, the accelerometer reading g along
    ``up_body`` (heading +s on the port side: up is to the right), a depth.csv if given."""
    from hullslam.config.schema import ScenarioConfig
    from hullslam.sim.appearance import Appearance
    from hullslam.sim.objects import build_objects
    from hullslam.sim.sonar import SonarRenderer

    cfg = ScenarioConfig()
    hull = cfg.hull.build()
    objs = build_objects(cfg.world, hull)
    app = Appearance(cfg.world, hull, objs, rng=np.random.default_rng(0))
    ren = SonarRenderer(cfg.sonar, hull, objs, app, rng=np.random.default_rng(1))
    rng = np.random.default_rng(2)
    writer = RecordingWriter(out, cfg.sonar.geometry(), 10.0)
    for k in range(13):
        writer.add_frame(0.1 * k, ren.render(100.0, 12.0, 0.0, 0.1 * k, rng).image)
    t = np.arange(0.0, 1.25, 0.05)
    speed = [wheel_speed_mps + rng.normal(0.0, 0.002, t.size) for _ in range(3)]
    writer.write_wheels(WheelSeries(t, *speed, np.zeros(t.size)))
    ti = np.arange(0.0, 1.25, 0.01)
    accel = np.tile(9.81 * np.asarray(up_body), (ti.size, 1))
    writer.write_imu(ImuSeries(ti, rng.normal(0.0, 0.003, (ti.size, 3)), accel, None))
    if depth_m is not None:
        writer.write_depth(DepthSeries(t, np.full(t.size, depth_m)))
    return open_recording(writer.commit())


@pytest.fixture(scope="module")
def resting(tmp_path_factory):
    return write_resting_recording(tmp_path_factory.mktemp("rest") / "rec", 0.0)


def test_standstill_gives_zero_motion(resting):
    cfg = SonarOdometryConfig(n_f=3)
    still = run_sonar_odometry(resting, cfg)
    assert still.standstill.all() and still.accepted.all()
    np.testing.assert_array_equal(still.trajectory.position, 0.0)
    cov = still.constraints[0].cov  # Pose3 tangent order: rotation first
    assert cov[2, 2] == pytest.approx(np.deg2rad(cfg.standstill_sigma_yaw_deg) ** 2)
    assert cov[3, 3] == pytest.approx(cfg.standstill_sigma_m**2)
    # Without the detector the registration noise is integrated: the estimate wanders.
    drift = run_sonar_odometry(resting, cfg.model_copy(update={"standstill": False}))
    assert not drift.standstill.any()
    assert np.linalg.norm(drift.trajectory.position[-1]) > 1e-4


def test_standstill_needs_every_sensor_to_agree(resting, tmp_path):
    cfg = SonarOdometryConfig(n_f=3)
    t1, t2 = float(resting.frame_t[0]), float(resting.frame_t[3])
    small, cov = np.array([0.001, -0.0005]), np.eye(2) * 0.002**2
    assert is_standstill(resting, cfg, t1, t2, small, cov)
    assert not is_standstill(resting, cfg, t1, t2, np.array([0.02, 0.0]), cov)  # sonar moved
    # A yaw-rate threshold at half the gyro noise's mean rate over the window: turning.
    inside = (resting.imu.t >= t1) & (resting.imu.t <= t2)
    rate = abs(np.mean(resting.imu.gyro[inside, 2]))
    turning = cfg.model_copy(update={"standstill_yaw_rate_deg_s": 0.5 * np.rad2deg(rate)})
    assert not is_standstill(resting, turning, t1, t2, small, cov)
    # Wheels that turn while the robot stays (full slip) are not a standstill.
    slipping = write_resting_recording(tmp_path / "slip", 0.1)
    assert not is_standstill(slipping, cfg, t1, t2, small, cov)
    assert not run_sonar_odometry(slipping, cfg).standstill.any()


# --- waterline -----------------------------------------------------------------------------

NEAR_WATERLINE = {  # weld-line dataset 4 (6.5 m depth, surface in view), 2 m of it
    "name": "waterline_test",
    "seed": 4,
    "hull": {"length_m": 382.0, "beam_m": 124.0, "draft_m": 25.0, "bilge_radius_m": 3.0},
    "world": {"bilge_keel": False, "fouling": {"level": 0.35, "patch_scale_m": 2.0,
                                               "contrast": 0.3}},
    "mission": {"type": "straight", "start": {"s_m": 180.0, "g_m": 6.5, "yaw_deg": 180.0},
                "length_m": 2.0, "speed_mps": 0.13},
}


def test_waterline_mask_keeps_the_heading(tmp_path):
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(NEAR_WATERLINE))
    assert run("simulate", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "rec")).exit_code == 0
    rec = open_recording(tmp_path / "rec")
    masked = run_sonar_odometry(rec, SonarOdometryConfig())
    plain = run_sonar_odometry(rec, SonarOdometryConfig(waterline_mask=False))
    assert np.all(masked.masked_pct > 1.0) and np.all(plain.masked_pct == 0.0)
    gt = rec.groundtruth.at(masked.trajectory.t)

    def heading_error_deg(result):
        return abs(np.rad2deg(se3.yaw_of(se3.inverse(se3.from_quat(gt.position, gt.quat)[-1])
                                         @ se3.from_quat(result.trajectory.position,
                                                         result.trajectory.quat)[-1])))

    # Measured over these 59 pairs: 9.6 deg unmasked (the surface drags the heading by about
    # 0.17 deg per pair, 44 deg over 10 m), 0.4 deg masked (5 % of the bins).
    assert heading_error_deg(plain) > 4.0
    assert heading_error_deg(masked) < 1.0


def test_pairs_that_see_mostly_water_are_rejected(tmp_path):
    # Depth and attitude say the sonar looks up at the surface 0.2 m above: every beam climbs
    # and meets it within the 0.5 m margin, so no bin shows the hull for sure.
    rec = write_resting_recording(tmp_path / "rec", 0.05, up_body=(0.0, 0.0, 1.0), depth_m=0.2)
    result = run_sonar_odometry(rec, SonarOdometryConfig(n_f=3))
    assert set(result.reason) == {"waterline"} and not result.accepted.any()
    assert np.all(result.masked_pct > 75.0)


def test_calibrated_covariance_scales_and_floors():
    """D cov D + diag(floors)^2 with D the square roots of the variance factors; the
    uncalibrated setting (1, 1, 0, 0, 0) returns the covariance unchanged."""
    cov = np.array([[4e-6, 1e-6, 0.0], [1e-6, 9e-6, 2e-7], [0.0, 2e-7, 1e-6]])
    plain = SonarOdometryConfig(cov_scale_xy=1.0, cov_scale_yaw=1.0, sigma_floor_x_m=0.0,
                                sigma_floor_y_m=0.0, sigma_floor_yaw_deg=0.0)
    np.testing.assert_array_equal(calibrated_covariance(cov, plain), cov)
    cfg = SonarOdometryConfig(cov_scale_xy=4.0, cov_scale_yaw=9.0, sigma_floor_x_m=0.001,
                              sigma_floor_y_m=0.002, sigma_floor_yaw_deg=0.0)
    out = calibrated_covariance(cov, cfg)
    assert out[0, 0] == pytest.approx(4 * 4e-6 + 1e-6)
    assert out[1, 1] == pytest.approx(4 * 9e-6 + 4e-6)
    assert out[0, 1] == pytest.approx(4 * 1e-6)
    assert out[1, 2] == pytest.approx(6 * 2e-7)  # sqrt(4) * sqrt(9)
    assert out[2, 2] == pytest.approx(9 * 1e-6)


def test_the_covariance_is_honest_two_sided(straight_run):
    """The sonar constraints' NEES against truth on the simulated lane (not a calibration
    scene: experiments/README.md) lies in a band around 3 (3 dof) that the same errors over a
    covariance 4x too large or too small leave."""
    rec = open_recording(straight_run.parent / "rec")
    result = run_sonar_odometry(rec, SonarOdometryConfig())
    errors = planar_errors(list(result.constraints),
                           rec.groundtruth.at(np.asarray(result.trajectory.t)))

    def mean_nees(cov_factor: float) -> float:
        return float(np.mean(nees(dataclasses.replace(errors, cov=cov_factor * errors.cov))))

    # 43 pairs (1 sigma of the mean NEES of honest errors: sqrt(6 / 43) = 0.37); measured
    # 1.97 with the default calibration: on the conservative side, as on the calibration set.
    honest = (1.0, 6.0)
    assert honest[0] < mean_nees(1.0) < honest[1]
    assert mean_nees(4.0) < honest[0] and mean_nees(0.25) > honest[1]
