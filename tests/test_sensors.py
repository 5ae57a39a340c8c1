"""Sensor models (hullslam.sim.sensors): encoders, IMU, depth."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hullslam.config.schema import ScenarioConfig
from hullslam.sim.robot import MotionTruth, simulate_motion
from hullslam.sim.sensors import (
    GRAVITY_MPS2,
    log_so3,
    simulate_depth,
    simulate_imu,
    simulate_wheels,
)

QUIET_IMU = {"gyro_noise_deg_s_rthz": 0.0, "gyro_bias_stability_deg_h": 0.0,
             "accel_noise_ug_rthz": 0.0, "accel_bias_stability_ug": 0.0,
             "attitude_noise_deg": 0.0}
CALM = {"steer_wiggle_deg": 0.0, "speed_wiggle_frac": 0.0}
NO_CREEP = {"creep": {"mean_pct": 0.0, "sd_pct": 0.0, "walk_pct": 0.0}}


def scenario(**sections) -> ScenarioConfig:
    return ScenarioConfig.model_validate(sections)


def rest(s_m: float, g_m: float, yaw_deg: float, duration_s: float = 20.0,
         rate_hz: float = 100.0) -> MotionTruth:
    """The robot standing still at a chart pose."""
    n = int(duration_s * rate_hz) + 1
    const = np.ones(n)
    zero = np.zeros(n)
    return MotionTruth(t=np.arange(n) / rate_hz, s=s_m * const, g=g_m * const,
                       yaw=math.radians(yaw_deg) * const, steer=zero, v_front=zero,
                       v_left=zero, v_right=zero, speed=zero, yaw_rate=zero, slip_factor=const)


def straight_motion(config: ScenarioConfig) -> MotionTruth:
    return simulate_motion(config, np.random.default_rng(0))


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# --- wheels --------------------------------------------------------------------------------
def test_encoder_speeds_are_quantised_and_lose_no_distance():
    cfg = scenario(mission={"type": "straight", "length_m": 2.0}, robot=CALM, world=NO_CREEP,
                   sensors={"wheels": {"speed_noise_mps": 0.0, "steer_noise_deg": 0.0}})
    m = straight_motion(cfg)
    wheels, failures = simulate_wheels(m, cfg, rng())
    assert failures == []
    step = 2 * math.pi * 0.1 / 2800 * 20.0  # one pulse per sample interval, in m/s
    counts = wheels.v_left / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.min(np.diff(np.unique(wheels.v_left))) == pytest.approx(step)
    # Counted distance equals the turned distance to within one pulse.
    counted_m = wheels.v_left.sum() / 20.0
    assert counted_m == pytest.approx(2.0, abs=step / 20.0 + 1e-9)
    steer_step = 2 * math.pi / 4096
    np.testing.assert_allclose(wheels.steer / steer_step, np.round(wheels.steer / steer_step),
                               atol=1e-9)


def test_encoders_see_the_wheels_during_slip():
    cfg = scenario(mission={"type": "straight", "length_m": 3.0}, robot=CALM, world=NO_CREEP,
                   events={"slip": [{"t_start_s": 10.0, "t_end_s": 20.0,
                                     "robot_speed_factor": 0.2}]})
    m = straight_motion(cfg)
    wheels, _ = simulate_wheels(m, cfg, rng())
    inside = (wheels.t > 11.0) & (wheels.t < 19.0)
    assert np.mean(wheels.v_front[inside]) == pytest.approx(0.14, abs=0.003)
    assert np.mean(m.at(wheels.t[inside]).speed) == pytest.approx(0.2 * 0.14)


def test_creep_makes_every_wheel_over_read():
    """A constant creep scales each wheel's counted distance; the default (6 +- 1 % per
    wheel, slowly varying) makes even the minimum of the three read long, as in the thesis's
    ideal-condition runs (4.8-8 %, Table 7-3), while the truth is unchanged."""
    exact = scenario(mission={"type": "straight", "length_m": 3.0}, robot=CALM,
                     world={"creep": {"mean_pct": 5.0, "sd_pct": 0.0, "walk_pct": 0.0}},
                     sensors={"wheels": {"speed_noise_mps": 0.0}})
    m = straight_motion(exact)
    wheels, _ = simulate_wheels(m, exact, rng())
    assert wheels.v_left.sum() / 20.0 == pytest.approx(1.05 * 3.0, abs=2e-3)
    default = scenario(mission={"type": "straight", "length_m": 3.0}, robot=CALM)
    over = []
    for seed in range(20):
        w, _ = simulate_wheels(m, default, rng(seed))
        counted = np.array([w.v_front.sum(), w.v_left.sum(), w.v_right.sum()]) / 20.0
        over.append(counted.min() / 3.0 - 1.0)
    assert 0.035 < np.mean(over) < 0.06 and np.min(over) > 0.01


def test_encoder_noise_statistics():
    cfg = scenario()
    wheels, _ = simulate_wheels(rest(100.0, 6.0, 0.0, duration_s=200.0), cfg, rng())
    assert np.std(wheels.v_right) == pytest.approx(0.002, rel=0.1)
    assert np.std(wheels.steer) == pytest.approx(math.radians(0.044), rel=0.1)


def test_encoder_failure_modes():
    failures = [
        {"sensor": "front", "mode": "stuck", "t_start_s": 5.0, "t_end_s": 8.0},
        {"sensor": "left", "mode": "zero", "t_start_s": 6.0, "t_end_s": 7.0},
        {"sensor": "right", "mode": "dropout", "t_start_s": 9.0, "t_end_s": 10.0},
        {"sensor": "steer", "mode": "dropout", "t_start_s": 1.0, "t_end_s": 2.0},
    ]
    cfg = scenario(mission={"type": "straight", "length_m": 2.0},
                   events={"encoder_failures": failures})
    wheels, reported = simulate_wheels(straight_motion(cfg), cfg, rng())
    t = wheels.t
    stuck = (t >= 5.0) & (t < 8.0)
    assert np.all(wheels.v_front[stuck] == wheels.v_front[np.flatnonzero(stuck)[0] - 1])
    assert np.all(wheels.v_left[(t >= 6.0) & (t < 7.0)] == 0.0)
    dropped = (t >= 9.0) & (t < 10.0)
    assert np.all(np.isnan(wheels.v_right[dropped]))
    assert not np.any(np.isnan(wheels.v_right[~dropped]))
    assert np.all(np.isnan(wheels.steer[(t >= 1.0) & (t < 2.0)]))
    assert np.all(np.isfinite(wheels.v_front)) and np.all(np.isfinite(wheels.v_left))
    assert reported[0] == {"sensor": "front", "mode": "stuck", "t_start": 5.0, "t_end": 8.0}
    assert [r["mode"] for r in reported] == ["stuck", "zero", "dropout", "dropout"]


# --- IMU -----------------------------------------------------------------------------------
def test_gyro_and_accel_noise_at_rest_match_the_densities():
    cfg = scenario(sensors={"imu": {"rate_hz": 100.0}})
    imu = simulate_imu(rest(100.0, 6.0, 0.0, duration_s=100.0), cfg.hull.build(), cfg, rng())
    gyro_sigma = math.radians(0.03) * math.sqrt(100.0)
    accel_sigma = 60e-6 * GRAVITY_MPS2 * math.sqrt(100.0)
    np.testing.assert_allclose(np.std(imu.gyro, axis=0), gyro_sigma, rtol=0.1)
    np.testing.assert_allclose(np.std(imu.accel, axis=0), accel_sigma, rtol=0.1)


@pytest.mark.parametrize("g_m, yaw_deg, expected", [
    (6.0, 0.0, [0.0, -1.0, 0.0]),   # port side, along the ship: body y points down
    (6.0, 90.0, [-1.0, 0.0, 0.0]),  # port side, heading down: body x points down
    (6.0, -90.0, [1.0, 0.0, 0.0]),  # port side, heading up to the waterline
    (20.0, 0.0, [0.0, 0.0, -1.0]),  # flat bottom: body z (out of the hull) points down
    (20.0, 37.0, [0.0, 0.0, -1.0]),
])
def test_accelerometer_at_rest_reads_gravity_upwards(g_m, yaw_deg, expected):
    cfg = scenario(sensors={"imu": QUIET_IMU})
    imu = simulate_imu(rest(100.0, g_m, yaw_deg, 1.0), cfg.hull.build(), cfg, rng())
    np.testing.assert_allclose(imu.accel, np.tile(np.array(expected) * GRAVITY_MPS2,
                                                  (len(imu.t), 1)), atol=1e-9)
    np.testing.assert_allclose(imu.gyro, 0.0, atol=1e-12)


def test_heading_is_observable_from_gravity_on_the_side_only():
    cfg = scenario()
    hull = cfg.hull.build()

    def gravity_direction(g_m, yaw_deg):
        f = simulate_imu(rest(100.0, g_m, yaw_deg, 10.0), hull, cfg, rng()).accel.mean(axis=0)
        return f / np.linalg.norm(f)

    side = np.degrees(np.arccos(np.dot(gravity_direction(6.0, 0.0), gravity_direction(6.0, 10.0))))
    bottom = np.degrees(np.arccos(np.clip(
        np.dot(gravity_direction(20.0, 0.0), gravity_direction(20.0, 10.0)), -1, 1)))
    assert side == pytest.approx(10.0, abs=0.1)
    assert bottom < 0.05


def test_gyro_sees_the_bilge_curvature():
    """Driving down across the bilge turns the body by 90 deg about its y axis."""
    cfg = scenario(mission={"type": "straight", "length_m": 6.0,
                            "start": {"s_m": 100.0, "g_m": 9.0, "yaw_deg": 90.0}},
                   robot=CALM, sensors={"imu": QUIET_IMU})
    imu = simulate_imu(straight_motion(cfg), cfg.hull.build(), cfg, rng())
    angle = imu.gyro.sum(axis=0) / cfg.sensors.imu.rate_hz
    np.testing.assert_allclose(angle, [0.0, math.pi / 2, 0.0], atol=1e-3)
    assert imu.accel[-1, 2] == pytest.approx(-GRAVITY_MPS2, abs=0.1)  # now on the bottom
    assert imu.accel[0, 0] == pytest.approx(-GRAVITY_MPS2, abs=0.1)  # was heading down


def test_orientation_output_is_gravity_referenced_and_drifts_in_yaw():
    # A large bias on the bottom (vertical = body -z): the yaw drifts by -integral(bias_z).
    imu_cfg = {"gyro_bias_stability_deg_h": 3600.0, "bias_corr_time_s": 1e6}
    cfg = scenario(sensors={"imu": imu_cfg})
    motion = rest(100.0, 20.0, 30.0, 30.0)
    imu = simulate_imu(motion, cfg.hull.build(), cfg, rng(2))
    sRb, _ = cfg.hull.build().pose(motion.s[0], motion.g[0], motion.yaw[0])
    lRb = Rotation.from_quat(imu.quat).as_matrix()
    # Roll and pitch: the body's up direction agrees with the truth within the attitude noise.
    up_error = np.degrees(np.arccos(np.clip(lRb[:, 2, :] @ sRb[2, :], -1, 1)))
    assert np.mean(up_error) < 0.5
    # Yaw: the output starts true and drifts by the integrated vertical bias.
    drift = log_so3(lRb[-1] @ sRb.T)[2]
    bias_z = np.mean(imu.gyro[:, 2])  # at rest the gyro reads its bias plus noise
    assert abs(log_so3(lRb[0] @ sRb.T)[2]) < 0.01
    assert abs(drift) > math.radians(5.0)
    assert drift == pytest.approx(-bias_z * motion.duration_s, rel=0.05)


# --- depth ---------------------------------------------------------------------------------
@pytest.mark.parametrize("g_m, yaw_deg, lever, expected_m", [
    (6.0, 0.0, (0.0, 0.0, 0.15), 6.0),      # side: out of the hull is horizontal
    (6.0, 90.0, (0.5, 0.0, 0.15), 6.5),     # side, heading down: forward is down
    (6.0, 0.0, (0.0, 0.3, 0.0), 6.3),       # side, along the ship (+s): left is down (+g)
    (20.0, 0.0, (0.0, 0.0, 0.15), 12.15),   # bottom: out of the hull is down
])
def test_depth_lever_arm(g_m, yaw_deg, lever, expected_m):
    depth_cfg = {"accuracy_fs_pct": 0.0, "total_error_fs_pct": 0.0,
                 "lever_x_m": lever[0], "lever_y_m": lever[1], "lever_z_m": lever[2]}
    cfg = scenario(sensors={"depth": depth_cfg})
    depth = simulate_depth(rest(100.0, g_m, yaw_deg, 1.0), cfg.hull.build(), cfg, rng())
    np.testing.assert_allclose(depth.depth, expected_m, atol=1e-9)


def test_depth_noise_and_mission_offset():
    cfg = scenario(sensors={"depth": {"lever_z_m": 0.0}})
    hull = cfg.hull.build()
    motion = rest(100.0, 6.0, 0.0, 200.0)
    depth = simulate_depth(motion, hull, cfg, rng())
    assert np.std(depth.depth) == pytest.approx(0.001 * 30.0, rel=0.1)
    offsets = [simulate_depth(rest(100.0, 6.0, 0.0, 1.0), hull, cfg, rng(k)).depth.mean() - 6.0
               for k in range(300)]
    assert np.std(offsets) == pytest.approx(0.008 * 30.0 / 3.0, rel=0.15)


# --- determinism ---------------------------------------------------------------------------
def test_same_seed_same_sensor_data():
    cfg = scenario(mission={"type": "straight", "length_m": 1.0})
    hull = cfg.hull.build()
    m = straight_motion(cfg)
    for seed_a, seed_b, same in [(5, 5, True), (5, 6, False)]:
        wa, _ = simulate_wheels(m, cfg, rng(seed_a))
        wb, _ = simulate_wheels(m, cfg, rng(seed_b))
        ia, ib = (simulate_imu(m, hull, cfg, rng(seed)) for seed in (seed_a, seed_b))
        da, db = (simulate_depth(m, hull, cfg, rng(seed)) for seed in (seed_a, seed_b))
        for a, b in [(wa.v_left, wb.v_left), (ia.gyro, ib.gyro), (ia.quat, ib.quat),
                     (da.depth, db.depth)]:
            assert np.array_equal(a, b) == same
