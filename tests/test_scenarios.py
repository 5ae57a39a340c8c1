"""The shipped scenarios simulate, and their ground truth matches what they claim."""

from pathlib import Path

import numpy as np
import pytest

from hullslam.config import ScenarioConfig, load_config
from hullslam.io.objects import read_objects_yaml, write_objects_yaml
from hullslam.sim.objects import build_objects
from hullslam.sim.robot import slip_intervals
from hullslam.sim.scenario import simulate_mission

SCENARIOS = Path(__file__).parents[1] / "configs" / "scenarios"
# Thesis Tables 7-1, 7-2: reference depth and average velocity per weld-line dataset.
WELD_LINE = {1: (9.2, 0.14), 2: (12.2, 0.13), 3: (12.4, 0.14), 4: (6.5, 0.13)}


def mission(name: str):
    return simulate_mission(load_config(ScenarioConfig, SCENARIOS / f"{name}.yaml"))


@pytest.mark.parametrize("dataset", sorted(WELD_LINE))
def test_weld_line_datasets(dataset):
    depth_m, speed_mps = WELD_LINE[dataset]
    m = mission(f"weld_line_ds{dataset}")
    distance = m.motion.distance
    assert distance[-1] == pytest.approx(30.0, abs=0.05)
    depth = m.hull.depth(m.motion.s, m.motion.g)
    assert np.all(np.abs(depth - depth_m) < 0.05)
    assert distance[-1] / m.motion.t[-1] == pytest.approx(speed_mps, abs=0.01)
    assert 200.0 < m.motion.t[-1] < 260.0  # thesis: 224.9-240.4 s
    # Weld butts at the start, the midway marker (15.0 m) and the end (30.0 m).
    butts = np.array([o.s_m for o in m.objects if o.type == "weld_butt"])
    start_s = m.motion.s[0]
    direction = np.sign(m.motion.s[-1] - start_s)
    for along in (0.0, 15.0, 30.0):
        assert np.min(np.abs(butts - (start_s + direction * along))) < 0.05
    midway = np.argmin(np.abs(distance - 15.0))
    assert abs(m.motion.s[midway] - (start_s + direction * 15.0)) < 0.05
    # On the vertical flat side, heading never leaves the lane.
    assert np.ptp(m.motion.g) < 0.05


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_a_priori_map_round_trips(path, tmp_path):
    config = load_config(ScenarioConfig, path)
    objects = build_objects(config.world, config.hull.build())
    write_objects_yaml(tmp_path / "objects.yaml", objects)
    assert read_objects_yaml(tmp_path / "objects.yaml") == objects


def test_turn_is_56_4_degrees():
    m = mission("turn_56deg")
    turn_deg = np.rad2deg(m.motion.yaw[-1] - m.motion.yaw[0])
    assert turn_deg == pytest.approx(-56.4, abs=0.5)
    assert np.all(m.hull.region(m.motion.g) == 0)  # all on the port flat side


def test_wheel_slip_from_48_s():
    m = mission("wheel_slip")
    intervals = slip_intervals(m.motion)
    assert len(intervals) == 1
    assert intervals[0][0] == pytest.approx(48.0, abs=0.1)
    assert m.motion.distance[-1] == pytest.approx(6.5, abs=0.5)
    # The wheels keep turning: integrated wheel speed overstates the distance.
    dt = np.diff(m.wheels.t, append=m.wheels.t[-1])
    wheel_distance = np.nansum(np.minimum(m.wheels.v_left, m.wheels.v_right) * dt)
    assert wheel_distance > 1.2 * m.motion.distance[-1]


def test_lawnmower_covers_a_kilometre_of_side_and_bottom():
    m = mission("lawnmower_1km")
    assert m.motion.distance[-1] > 1000.0
    regions = set(np.unique(m.hull.region(m.motion.g)).tolist())
    assert {0, 1, 2} <= regions  # port side, bilge and flat bottom
    types = [o.type for o in m.objects]
    assert types.count("sea_chest_grating") >= 2 and types.count("hole") >= 2
    assert types.count("anode") >= 2
