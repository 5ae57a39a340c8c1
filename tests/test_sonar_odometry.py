"""Sonar odometry: the lever-arm geometry, a simulated run against truth, foreign recordings."""

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.frontend.sonar_odometry import body_motion
from hullslam.geometry import se3
from hullslam.io.csvio import read_table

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
                 "metrics.json", "registrations.csv", "report.md", "plots/psr.png",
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
