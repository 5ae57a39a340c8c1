"""Wheel odometry preintegration: known arcs, covariance against Monte Carlo, dropout, slip."""

import dataclasses
import math

import numpy as np
import pytest

from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.frontend.wheel_odometry import (
    WheelModel,
    dead_reckoning_odometry,
    fuse_wheels,
    integrate,
    select_keyframes,
    wheel_odometry,
)
from hullslam.geometry.se3 import inverse, planar, yaw_of
from hullslam.measurements import ImuSeries, WheelSeries
from hullslam.sim.robot import tricycle_rates
from hullslam.sim.scenario import simulate_mission

MODEL = WheelModel(floor_frac=0.0, floor_yaw_rad_per_m=0.0, floor_turn_frac=0.0,
                   floor_skid_frac=0.0)
RATE_HZ = 20.0


def constant_drive(v_front, steer, duration_s, rng=None, sigma=0.0, sigma_steer=0.0):
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / RATE_HZ)
    _, _, vl, vr = tricycle_rates(v_front, steer, MODEL.arm_m, MODEL.track_m)
    cols = [np.full(len(t), v) for v in (v_front, vl, vr, steer)]
    if rng is not None:
        cols = [c + rng.normal(0.0, s, len(t)) for c, s in
                zip(cols, (sigma, sigma, sigma, sigma_steer), strict=True)]
    return WheelSeries(t, cols[0], cols[1], cols[2], cols[3])


def test_constant_steering_drives_the_tricycle_circle():
    v_front, steer, T = 0.15, math.radians(20.0), 10.0
    inc = integrate(fuse_wheels(constant_drive(v_front, steer, T), MODEL), 0.0, T, MODEL)
    speed, yaw_rate, _, _ = tricycle_rates(v_front, steer, MODEL.arm_m, MODEL.track_m)
    yaw = yaw_rate * T
    radius = speed / yaw_rate  # = arm / tan(steer)
    assert radius == pytest.approx(MODEL.arm_m / math.tan(steer))
    assert inc.yaw == pytest.approx(yaw, abs=1e-9)
    assert inc.x == pytest.approx(radius * math.sin(yaw), abs=1e-9)
    assert inc.y == pytest.approx(radius * (1.0 - math.cos(yaw)), abs=1e-9)
    assert inc.distance_m == pytest.approx(speed * T)


def test_the_yaw_floor_grows_with_the_angle_turned():
    """Creep scales the measured turn like the distance: sigma = floor_turn_frac * |turn|."""
    w = constant_drive(0.15, math.radians(30.0), 10.0)
    turning = dataclasses.replace(MODEL, floor_turn_frac=0.06)
    plain = integrate(fuse_wheels(w, MODEL), 0.0, 10.0, MODEL)
    inc = integrate(fuse_wheels(w, turning), 0.0, 10.0, turning)
    assert inc.cov[2, 2] - plain.cov[2, 2] == pytest.approx((0.06 * abs(inc.yaw)) ** 2)
    np.testing.assert_allclose(inc.cov[:2, :2], plain.cov[:2, :2])


def test_the_sideways_floor_grows_with_the_angle_turned():
    """Skid while steering: sideways sigma = floor_skid_frac * arm_m * |turn|, in body 1."""
    w = constant_drive(0.15, math.radians(30.0), 10.0)
    skidding = dataclasses.replace(MODEL, floor_skid_frac=0.25)
    plain = integrate(fuse_wheels(w, MODEL), 0.0, 10.0, MODEL)
    inc = integrate(fuse_wheels(w, skidding), 0.0, 10.0, skidding)
    extra = inc.cov - plain.cov
    assert extra[1, 1] == pytest.approx((0.25 * MODEL.arm_m * abs(inc.yaw)) ** 2)
    extra[1, 1] = 0.0
    np.testing.assert_allclose(extra, 0.0, atol=1e-15)
    straight = constant_drive(0.15, 0.0, 10.0)
    np.testing.assert_allclose(integrate(fuse_wheels(straight, skidding), 0.0, 10.0,
                                         skidding).cov,
                               integrate(fuse_wheels(straight, MODEL), 0.0, 10.0, MODEL).cov)


def test_propagated_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    v_front, steer, T, sigma, sigma_steer = 0.15, math.radians(15.0), 4.0, 0.01, 0.01
    model = WheelModel(speed_sigma_mps=sigma, steer_sigma_rad=sigma_steer, floor_frac=0.0,
                       floor_yaw_rad_per_m=0.0, floor_turn_frac=0.0, floor_skid_frac=0.0)
    samples = []
    for _ in range(1500):
        w = constant_drive(v_front, steer, T, rng, sigma, sigma_steer)
        inc = integrate(fuse_wheels(w, model), 0.0, T, model)
        samples.append([inc.x, inc.y, inc.yaw])
    mc = np.cov(np.array(samples).T)
    predicted = integrate(fuse_wheels(constant_drive(v_front, steer, T), model), 0.0, T,
                          model).cov
    np.testing.assert_allclose(np.sqrt(np.diag(predicted)), np.sqrt(np.diag(mc)), rtol=0.1)


def test_dropout_is_bridged_and_raises_the_covariance():
    w = constant_drive(0.15, 0.0, 6.0)
    v_front, v_left = w.v_front.copy(), w.v_left.copy()
    v_front[40:80] = np.nan  # front wheel out: the rear wheels still give (v, w)
    v_left[60:70] = np.nan  # and one rear wheel too: held at the last good value
    broken = WheelSeries(w.t, v_front, v_left, w.v_right, w.steer)
    good = integrate(fuse_wheels(w, MODEL), 0.0, 6.0, MODEL)
    inc = integrate(fuse_wheels(broken, MODEL), 0.0, 6.0, MODEL)
    assert np.isfinite([inc.x, inc.y, inc.yaw]).all()
    assert inc.x == pytest.approx(good.x, abs=1e-6)
    assert np.trace(inc.cov) > 10 * np.trace(good.cov)
    assert inc.n_down_weighted == 10


def test_a_stuck_wheel_is_down_weighted():
    w = constant_drive(0.15, 0.0, 6.0)
    v_right = w.v_right.copy()
    v_right[40:] = 0.0  # right encoder reads zero while the robot drives straight
    rates = fuse_wheels(WheelSeries(w.t, w.v_front, w.v_left, v_right, w.steer), MODEL)
    assert rates.inflated[40:].all() and not rates.inflated[1:40].any()
    inc = integrate(rates, 0.0, 6.0, MODEL)
    good = integrate(fuse_wheels(w, MODEL), 0.0, 6.0, MODEL)
    assert np.trace(inc.cov) > 100 * np.trace(good.cov)


@pytest.mark.parametrize(("encoder", "code"), [("v_front", 0), ("v_left", 1), ("v_right", 2)])
def test_one_faulty_encoder_in_a_turn_is_isolated_and_left_out(encoder, code):
    """A wheel that reads zero while the robot turns: the other readings still give the true
    body rates (noise-free), not a compromise with the faulty one; the sample stays flagged."""
    v_front, steer = 0.15, math.radians(30.0)
    w = constant_drive(v_front, steer, 6.0)
    columns = {name: getattr(w, name).copy() for name in ("v_front", "v_left", "v_right")}
    columns[encoder][40:] = 0.0
    rates = fuse_wheels(WheelSeries(w.t, columns["v_front"], columns["v_left"],
                                    columns["v_right"], w.steer), MODEL)
    speed, yaw_rate, _, _ = tricycle_rates(v_front, steer, MODEL.arm_m, MODEL.track_m)
    assert (rates.excluded[40:] == code).all() and (rates.excluded[:40] == -1).all()
    assert rates.inflated[40:].all()
    np.testing.assert_allclose(rates.v[40:], speed, atol=1e-9)
    np.testing.assert_allclose(rates.w[40:], yaw_rate, atol=1e-9)


def test_odometry_on_a_simulated_turn_is_consistent_with_truth():
    cfg = load_config(ScenarioConfig, "configs/scenarios/turn_56deg.yaml")
    mission = simulate_mission(cfg)
    model = WheelModel.from_config(cfg.robot, cfg.sensors.wheels)
    kt = mission.frame_t[::10]
    m = mission.motion.at(kt)
    truth = planar(m.s, m.g, m.yaw)
    odo = wheel_odometry(mission.wheels, kt, model)
    assert len(odo) == len(kt) - 1 and all(o.source == "wheels" for o in odo)
    def mean_nees(cov_factor: float) -> float:
        z = []
        for o in odo:
            err = inverse(inverse(truth[o.key1]) @ truth[o.key2]) @ o.b1Tb2
            e = np.array([yaw_of(err), err[0, 3], err[1, 3]])  # (rz, tx, ty) in body 2
            cov = cov_factor * o.cov[np.ix_([2, 3, 4], [2, 3, 4])]
            z.append(e @ np.linalg.solve(cov, e))
        return float(np.mean(z))

    assert all(np.linalg.eigvalsh(o.cov).min() > 0 for o in odo)
    # Two-sided (3 dof: chi2 mean 3). The errors are mostly the creep, a bias of one sign that
    # the 6 % floor (for consumers without the wheel-scale state) covers: measured 1.26. The
    # same errors over a covariance 4x too large or too small fall outside the band.
    honest = (0.9, 4.5)
    assert honest[0] < mean_nees(1.0) < honest[1]
    assert mean_nees(4.0) < honest[0] and mean_nees(0.25) > honest[1]


def test_dead_reckoning_uses_the_minimum_wheel_speed_and_gyro_heading():
    w = constant_drive(0.15, 0.0, 5.0)
    fast_front = WheelSeries(w.t, w.v_front * 1.5, w.v_left, w.v_right, w.steer)  # slipping
    t = np.arange(0.0, 5.0 + 1e-9, 0.01)
    gyro = np.zeros((len(t), 3))
    gyro[:, 2] = 0.02
    imu = ImuSeries(t, gyro, np.tile([0.0, 0.0, 9.81], (len(t), 1)), None)
    (odo,) = dead_reckoning_odometry(fast_front, imu, np.array([0.0, 5.0]), MODEL)
    assert odo.source == "dead_reckoning"
    assert yaw_of(odo.b1Tb2) == pytest.approx(0.1, abs=2e-3)
    assert np.hypot(*odo.b1Tb2[:2, 3]) == pytest.approx(0.75, abs=0.01)  # 0.15 m/s, not 0.225


def test_keyframes_by_distance_time_and_rotation():
    rates = fuse_wheels(constant_drive(0.2, 0.0, 20.0), MODEL)
    cand = np.arange(0.0, 20.0, 0.1)
    kt = select_keyframes(rates, cand, 0.1, 100.0, 0.5, math.radians(10))
    np.testing.assert_allclose(np.diff(kt), 2.5, atol=0.11)  # 0.5 m at 0.2 m/s
    kt = select_keyframes(rates, cand, 0.1, 1.0, 100.0, math.radians(10))
    np.testing.assert_allclose(np.diff(kt), 1.0, atol=0.11)
    turning = fuse_wheels(constant_drive(0.2, math.radians(30), 20.0), MODEL)
    kt = select_keyframes(turning, cand, 0.1, 100.0, 100.0, math.radians(10))
    yaw_rate = 0.2 * math.sin(math.radians(30)) / MODEL.arm_m
    np.testing.assert_allclose(np.diff(kt), math.radians(10) / yaw_rate, atol=0.11)
