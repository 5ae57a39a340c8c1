"""Robot kinematics, mission paths and the path follower (hullslam.sim.robot)."""

import math

import numpy as np
import pytest

from hullslam.config.schema import ScenarioConfig
from hullslam.sim.robot import (
    lawnmower_lanes_g,
    min_turn_radius_m,
    reference_path,
    simulate_motion,
    slip_intervals,
    tricycle_rates,
)

CALM = {"steer_wiggle_deg": 0.0, "speed_wiggle_frac": 0.0}  # no autopilot wiggle


def scenario(mission: dict, robot: dict | None = None, **rest) -> ScenarioConfig:
    return ScenarioConfig.model_validate({"mission": mission, "robot": robot or {}, **rest})


def run(config: ScenarioConfig, seed: int = 0):
    return simulate_motion(config, np.random.default_rng(seed))


def straight(length_m=4.0, yaw_deg=0.0, **rest):
    return {"type": "straight", "length_m": length_m,
            "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": yaw_deg}, **rest}


# --- kinematics ----------------------------------------------------------------------------
def test_tricycle_rates_follow_thesis_equations():
    v, alpha, arm, track = 0.2, math.radians(25.0), 0.8, 0.9
    speed, yaw_rate, v_left, v_right = tricycle_rates(v, alpha, arm, track)
    assert speed == pytest.approx(v * math.cos(alpha))
    assert yaw_rate == pytest.approx(v * math.sin(alpha) / arm)
    assert v_left == pytest.approx(speed - 0.45 * yaw_rate)
    assert v_right == pytest.approx(speed + 0.45 * yaw_rate)
    # The centre drives a circle of radius arm / tan(alpha).
    assert speed / yaw_rate == pytest.approx(arm / math.tan(alpha))


def test_constant_steer_arc_has_tricycle_radius_and_yaw_rate():
    # A planned turn tighter than the robot can drive: the steering saturates at its limit
    # for a long stretch, so the robot drives at exactly constant steering.
    cfg = scenario({"type": "turn", "lead_in_m": 0.5, "turn_deg": 150.0, "radius_m": 1.0,
                    "lead_out_m": 3.0}, {**CALM, "max_steer_deg": 20.0})
    m = run(cfg)
    steady = m.steer == math.radians(20.0)
    assert steady.sum() > 500
    # Algebraic circle fit to the centre positions driven at constant steering.
    s, g = m.s[steady], m.g[steady]
    a = np.column_stack([s, g, np.ones_like(s)])
    cs, cg, c0 = np.linalg.lstsq(a, s**2 + g**2, rcond=None)[0]
    radius = math.sqrt(c0 + (cs / 2) ** 2 + (cg / 2) ** 2)
    alpha = float(np.median(m.steer[steady]))
    assert radius == pytest.approx(cfg.robot.arm_m / math.tan(alpha), rel=1e-9)
    # Truth is consistent: yaw rate = v_front sin(alpha) / l, and matches the yaw history.
    np.testing.assert_allclose(m.yaw_rate, m.v_front * np.sin(m.steer) / cfg.robot.arm_m,
                               atol=1e-12)
    dt = np.diff(m.t)
    np.testing.assert_allclose(np.diff(m.yaw), m.yaw_rate[:-1] * dt, atol=1e-12)
    np.testing.assert_allclose(m.v_left, m.speed - 0.45 * m.yaw_rate, atol=1e-12)


# --- missions ------------------------------------------------------------------------------
def test_straight_mission_is_exact_without_wiggle():
    m = run(scenario(straight(4.0, yaw_deg=30.0), CALM))
    assert m.distance[-1] == pytest.approx(4.0, abs=1e-6)
    assert np.ptp(m.yaw) < 1e-9
    assert m.s[-1] - 100.0 == pytest.approx(4.0 * math.cos(math.radians(30)), abs=1e-6)
    assert m.g[-1] - 6.0 == pytest.approx(4.0 * math.sin(math.radians(30)), abs=1e-6)


def test_straight_mission_with_wiggle_keeps_length_and_heading():
    m = run(scenario(straight(4.0)))
    assert m.distance[-1] == pytest.approx(4.0, abs=0.01)
    assert np.degrees(np.max(np.abs(m.yaw))) < 0.5
    assert np.max(np.abs(m.g - 6.0)) < 0.01


def test_speed_profile_starts_and_stops_at_rest_within_limits():
    cfg = scenario(straight(3.0, speed_mps=0.2), CALM)
    m = run(cfg)
    dt = 1.0 / cfg.sim_rate_hz
    assert m.speed[0] <= cfg.robot.max_accel_mps2 * dt + 1e-12
    assert m.speed[-1] == 0.0
    assert m.speed.max() == pytest.approx(0.2)
    accel = np.abs(np.diff(m.speed)) / dt
    assert np.max(accel[:-2]) <= cfg.robot.max_accel_mps2 * (1 + 1e-9)
    assert np.max(accel[-2:]) <= cfg.robot.max_accel_mps2 * 1.13  # the shortened last step
    # A trapezoid profile takes length / v + v / a.
    assert m.duration_s == pytest.approx(3.0 / 0.2 + 0.2 / cfg.robot.max_accel_mps2, abs=0.1)


@pytest.mark.parametrize("turn_deg, radius_m, lead_m", [(56.4, 3.0, 2.0), (-56.4, 2.5, 1.5),
                                                         (120.0, 1.0, 1.5)])
def test_turn_mission_heading_change(turn_deg, radius_m, lead_m):
    cfg = scenario({"type": "turn", "turn_deg": turn_deg, "radius_m": radius_m,
                    "lead_in_m": lead_m, "lead_out_m": lead_m, "speed_mps": 0.1})
    m = run(cfg)
    assert np.degrees(m.yaw[-1] - m.yaw[0]) == pytest.approx(turn_deg, abs=0.5)
    end = reference_path(cfg).points[-1]
    assert math.hypot(m.s[-1] - end[0], m.g[-1] - end[1]) < 0.02


def lawnmower(spacing_m=0.9, **area):
    box = {"s_min_m": 80.0, "s_max_m": 90.0, "g_min_m": 2.0, "g_max_m": 4.7, **area}
    return {"type": "lawnmower", "area": box, "lane_spacing_m": spacing_m,
            "start": {"s_m": 80.0, "g_m": 2.0, "yaw_deg": 0.0}, "speed_mps": 0.2}


def test_lawnmower_lanes_cover_the_area():
    cfg = scenario(lawnmower())
    np.testing.assert_allclose(lawnmower_lanes_g(cfg.mission), [2.0, 2.9, 3.8, 4.7])
    far = scenario({**lawnmower(), "start": {"s_m": 90.0, "g_m": 5.0, "yaw_deg": 180.0}})
    np.testing.assert_allclose(lawnmower_lanes_g(far.mission), [4.7, 3.8, 2.9, 2.0])


# Half circles, and omega turns (0.5 < 2 * 1.3 r_min). At 0.2 m/s the steering rate limit
# (2 s from 0 to 60 deg) makes the robot swing wide of the planned turns.
@pytest.mark.parametrize("spacing_m, turn_tolerance_m", [(0.9, 0.25), (0.5, 0.5)])
def test_lawnmower_follows_lanes_within_steering_limits(spacing_m, turn_tolerance_m):
    cfg = scenario(lawnmower(spacing_m))
    m = run(cfg)
    lanes = lawnmower_lanes_g(cfg.mission)
    mid = (m.s > 83.0) & (m.s < 87.0)
    # In the middle of the area the robot is on a lane, and every lane is driven.
    off_lane = np.min(np.abs(m.g[mid, None] - lanes[None, :]), axis=1)
    assert off_lane.max() < 0.03
    for g_lane in lanes:
        on = np.abs(m.g - g_lane) < 0.03
        assert m.s[on].min() < 80.5 and m.s[on].max() > 89.5
    # U-turns stay within the steering angle and rate limits and near the area.
    robot = cfg.robot
    assert np.degrees(np.abs(m.steer).max()) <= robot.max_steer_deg + 1e-9
    rate = np.abs(np.diff(m.steer)) * cfg.sim_rate_hz
    assert np.degrees(rate.max()) <= robot.max_steer_rate_deg_s + 1e-6
    planned = reference_path(cfg).points
    lo, hi = planned.min(axis=0) - turn_tolerance_m, planned.max(axis=0) + turn_tolerance_m
    assert np.all((m.s > lo[0]) & (m.s < hi[0]) & (m.g > lo[1]) & (m.g < hi[1]))
    assert planned[:, 0].min() > 80.0 - 3 * min_turn_radius_m(robot) - spacing_m
    # It stops at the end of the last lane.
    end = reference_path(cfg).points[-1]
    assert math.hypot(m.s[-1] - end[0], m.g[-1] - end[1]) < 0.02
    assert m.speed[-1] == 0.0


def test_waypoint_mission_reaches_the_last_waypoint():
    cfg = scenario({"type": "waypoints", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                    "waypoints": [[102.0, 6.0], [103.0, 7.5], [105.0, 7.5]]})
    m = run(cfg)
    assert math.hypot(m.s[-1] - 105.0, m.g[-1] - 7.5) < 0.05
    assert m.distance[-1] > 5.0


# --- slip ----------------------------------------------------------------------------------
def test_slip_window_slows_the_body_not_the_wheels():
    cfg = scenario(straight(4.0), CALM,
                   events={"slip": [{"t_start_s": 10.0, "t_end_s": 15.0,
                                     "robot_speed_factor": 0.3}]})
    m = run(cfg)
    inside = (m.t >= 10.0) & (m.t < 15.0)
    np.testing.assert_allclose(m.slip_factor[inside], 0.3)
    np.testing.assert_allclose(m.speed[inside], 0.3 * 0.14, rtol=1e-9)
    np.testing.assert_allclose(m.v_left[inside], 0.14, rtol=1e-9)  # wheels turn as commanded
    np.testing.assert_allclose(m.v_front[inside], 0.14, rtol=1e-9)
    assert np.all(m.slip_factor[~inside] == 1.0)
    assert slip_intervals(m) == [(10.0, 15.0, 0.3)]
    # The robot still completes the lane, 5 s * 0.7 * 0.14 m/s later than without slip.
    assert m.distance[-1] == pytest.approx(4.0, abs=1e-6)
    calm = run(scenario(straight(4.0), CALM))
    assert m.duration_s - calm.duration_s == pytest.approx(5.0 * 0.7, abs=0.02)


def test_slime_area_slips_while_the_robot_is_inside():
    slime = {"s_min_m": 101.0, "s_max_m": 102.0, "g_min_m": 5.0, "g_max_m": 7.0,
             "robot_speed_factor": 0.5}
    m = run(scenario(straight(4.0), CALM, world={"slime_areas": [slime]}))
    inside = (m.s >= 101.0) & (m.s <= 102.0)
    assert np.all(m.slip_factor[inside] == 0.5) and np.all(m.slip_factor[~inside] == 1.0)
    (t0, t1, factor), = slip_intervals(m)
    assert factor == 0.5
    assert t1 - t0 == pytest.approx(1.0 / (0.5 * 0.14), abs=0.02)


# --- determinism and interpolation ---------------------------------------------------------
def test_same_seed_same_motion():
    cfg = scenario({"type": "turn", "lead_in_m": 0.5, "lead_out_m": 0.5})
    a, b, c = run(cfg, 3), run(cfg, 3), run(cfg, 4)
    for name in ("s", "g", "yaw", "steer", "v_front", "speed"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.steer, c.steer)


def test_at_interpolates_yaw_unwrapped_and_keeps_samples():
    m = run(scenario({"type": "turn", "lead_in_m": 0.3, "turn_deg": 180.0, "radius_m": 1.0,
                      "lead_out_m": 0.3, "start": {"s_m": 100, "g_m": 6, "yaw_deg": 170}}))
    k = int(np.argmax(m.yaw > math.pi))  # the yaw passes +pi and keeps increasing
    assert 0 < k < len(m) - 1
    mid = m.at(0.5 * (m.t[k - 1] + m.t[k]))
    assert mid.yaw[0] == pytest.approx(0.5 * (m.yaw[k - 1] + m.yaw[k]))
    same = m.at(m.t[:10])
    np.testing.assert_array_equal(same.s, m.s[:10])
