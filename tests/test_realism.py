"""The realism parts of the simulator (hullslam.sim.realism): each error source with a known
answer, the nominal files against the drawn truth, and nothing changed when they are off."""

import math

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from hullslam.config.base import load_config, read_yaml
from hullslam.config.schema import REALISM_SOURCES, ScenarioConfig, WindowConfig
from hullslam.hull.deviation import PANEL_TABLE, HullDeviation
from hullslam.io.csvio import read_table
from hullslam.io.objects import read_objects_yaml
from hullslam.io.recording import open_recording
from hullslam.sim.appearance import Appearance
from hullslam.sim.objects import build_objects
from hullslam.sim.realism import depth_errors, hold, wheel_tracks
from hullslam.sim.scenario import (
    STREAMS,
    random_streams,
    simulate_mission,
    simulate_recording,
    sonar_renderer,
)
from hullslam.sim.sonar import SonarRenderer

QUIET_WHEELS = {"understeer_pct": 0.0, "skid_frac": 0.0, "slide_mps": 0.0, "wander_mps": 0.0,
                "single_slip_per_min": 0.0, "lift_probability": 0.0, "dropout_per_min": 0.0}
QUIET_DEPTH = {"settle_fs_pct": 0.0, "drift_fs_pct": 0.0, "level_amplitude_m": 0.0,
               "wave_amplitude_m": 0.0, "stuck_per_hour": 0.0}
# A 2 m lane on the port flat side at 6 m depth crossing the weld butts at s = 101 and 103,
# no creep, no autopilot wiggle, noise-free encoders: wheel distances are exact to a pulse.
BASE = {
    "seed": 2,
    "world": {"bilge_keel": False, "butt_spacing_m": 2.0, "butt_offset_m": 1.0,
              "creep": {"mean_pct": 0.0, "sd_pct": 0.0, "walk_pct": 0.0},
              "fouling": {"level": 0.0}},
    "robot": {"steer_wiggle_deg": 0.0, "speed_wiggle_frac": 0.0},
    "sensors": {"wheels": {"speed_noise_mps": 0.0, "steer_noise_deg": 0.0}},
    "sonar": {"n_beams": 32, "n_range_bins": 64},
    "mission": {"type": "straight", "start": {"s_m": 100.5, "g_m": 6.0},
                "length_m": 2.0, "speed_mps": 0.2},
}
TURN = {"type": "turn", "start": {"s_m": 100.0, "g_m": 6.0}, "lead_in_m": 0.5,
        "turn_deg": 60.0, "radius_m": 2.0, "lead_out_m": 0.5, "speed_mps": 0.2}


def scenario(*sources: str, mission: dict | None = None, **realism) -> ScenarioConfig:
    data = dict(BASE, realism={"profile": "realistic", "sources": list(sources), **realism})
    if mission is not None:
        data["mission"] = mission
    return ScenarioConfig.model_validate(data)


def distances(mission) -> tuple[np.ndarray, np.ndarray]:
    """Distance read by the front, left and right encoders and the true wheel distance (m)."""
    w, m = mission.wheels, mission.motion
    dt = np.diff(w.t, prepend=w.t[0])
    names = ("v_front", "v_left", "v_right")
    read = np.array([np.nansum(getattr(w, n) * dt) for n in names])
    true = np.array([np.sum(getattr(m, n)[:-1] * np.diff(m.t)) for n in names])
    return read, true


def body_euler(traj) -> np.ndarray:
    """Roll, pitch, yaw (rad) of plate-frame poses."""
    return Rotation.from_quat(traj.quat).as_euler("xyz")


# --- off means off ---------------------------------------------------------------------------
def test_the_old_streams_keep_their_seeds():
    old = ("motion", "wheels", "imu", "depth", "world", "sonar")
    assert STREAMS[:len(old)] == old
    children = np.random.SeedSequence(9).spawn(len(old))
    rngs = random_streams(9)
    for name, child in zip(old, children, strict=True):
        assert rngs[name].random() == np.random.default_rng(child).random()


@pytest.mark.parametrize("realism", [
    {"profile": "ideal", "wheels": {"understeer_pct": 20.0}},  # parameters, but the ideal profile
    {"profile": "realistic", "sources": []},
    {"profile": "realistic", "strength": 0.0},
])
def test_realism_off_changes_nothing(realism):
    plain = simulate_mission(ScenarioConfig.model_validate(BASE))
    other = simulate_mission(ScenarioConfig.model_validate(dict(BASE, realism=realism)))
    for a, b in ((plain.motion.s, other.motion.s), (plain.wheels.v_left, other.wheels.v_left),
                 (plain.imu.gyro, other.imu.gyro), (plain.depth.depth, other.depth.depth),
                 (plain.frame_t, other.frame_t),
                 (plain.groundtruth().quat, other.groundtruth().quat)):
        np.testing.assert_array_equal(a, b)
    assert other.body is None and other.truth.config.robot == plain.config.robot


# --- calibration -----------------------------------------------------------------------------
def test_calibration_files_are_nominal_and_the_truth_is_within_tolerance(tmp_path):
    config = scenario("calibration", mission=dict(BASE["mission"], length_m=0.3))
    simulate_recording(config, tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    assert rec.robot.wheel_radius_m == config.robot.wheel_radius_m
    assert rec.robot.track_m == config.robot.track_m and rec.robot.arm_m == config.robot.arm_m
    assert rec.geometry.tilt_deg == config.sonar.tilt_deg
    assert rec.geometry.height_m == config.sonar.height_m
    assert rec.geometry.mount_x_m == config.sonar.mount_x_m
    report = read_yaml(tmp_path / "rec" / "truth" / "realism.yaml")
    assert report["parts"] == ["calibration"]
    true_sonar, true_robot = report["sonar"]["true"], report["robot"]["true"]
    drawn, tol = report["drawn"], config.realism.calibration
    for key, limit in (("tilt_deg", tol.sonar_tilt_deg), ("height_m", tol.sonar_height_m),
                       ("mount_x_m", tol.sonar_mount_m), ("mount_y_m", tol.sonar_mount_m)):
        error = true_sonar[key] - getattr(config.sonar, key)
        stem, unit = key.rsplit("_", 1)
        assert drawn[f"sonar_{stem}_error_{unit}"] == pytest.approx(error, abs=1e-12)
        assert 0.0 < abs(error) <= limit
    radius_error = true_robot["wheel_radius_m"] - config.robot.wheel_radius_m
    assert 0.0 < abs(radius_error) <= 0.01 * tol.wheel_radius_pct * config.robot.wheel_radius_m
    assert 0.0 < abs(true_robot["track_m"] - config.robot.track_m) <= tol.track_m
    assert 0.0 < abs(drawn["sonar_yaw_error_deg"]) <= tol.sonar_yaw_deg


def test_the_simulation_uses_the_true_calibration():
    config = scenario("calibration")
    mission = simulate_mission(config)
    truth = mission.truth
    # Pulses are counted on the true wheel and converted with the nominal radius.
    read, true = distances(mission)
    ratio = config.robot.wheel_radius_m / truth.config.robot.wheel_radius_m
    pulse_m = 2 * math.pi * 0.1 / 2800
    np.testing.assert_allclose(read, true * ratio, atol=2 * pulse_m)
    # The rear wheels are the true track apart: v_right - v_left = track x yaw rate.
    m = mission.motion
    turning = np.abs(m.yaw_rate) > 1e-3
    if turning.any():
        np.testing.assert_allclose((m.v_right - m.v_left)[turning] / m.yaw_rate[turning],
                                   truth.config.robot.track_m, rtol=1e-9)
    # The sonar is rendered as built.
    app = Appearance(config.world, mission.hull, mission.objects, rng=np.random.default_rng(0))
    renderer = sonar_renderer(mission, app, np.random.default_rng(0))
    assert renderer.sonar == truth.config.sonar and renderer.sonar != config.sonar
    assert renderer.mount_yaw == pytest.approx(math.radians(truth.drawn["sonar_yaw_error_deg"]))


def test_strength_scales_the_drawn_errors():
    one = simulate_mission(scenario("calibration", "hull")).truth.drawn
    two = simulate_mission(scenario("calibration", "hull", strength=2.0)).truth.drawn
    for key in ("sonar_tilt_error_deg", "wheel_radius_error_m", "hull_beam_error_m",
                "hull_draft_error_m"):
        assert two[key] == pytest.approx(2.0 * one[key], rel=1e-9)


# --- hull ------------------------------------------------------------------------------------
def test_plating_dishes_between_frames_and_dents_by_their_depth():
    depth = np.full(PANEL_TABLE, 0.006)
    dev = HullDeviation(0.8, 0.8, 0.3, depth, np.array([[100.3, 4.0, 0.03, 0.4]]))
    # Zero on the frame and stiffener lines, the full dish at a panel's centre.
    assert dev.offset(49.9, 2.0) == pytest.approx(0.0, abs=1e-12)  # a frame (s0 + 62 L)
    assert dev.offset(50.3, 2.4) == pytest.approx(0.0, abs=1e-12)  # a stiffener (3 W)
    assert dev.offset(50.3, 2.0) == pytest.approx(-0.006)  # the panel's centre
    assert dev.offset(49.9 + 0.8 * 7, 5.0) == pytest.approx(0.0, abs=1e-12)
    # The dent's centre lies on a frame and a stiffener line: only the dent is there.
    assert dev.offset(100.3, 4.0) == pytest.approx(-0.03)
    drawn = HullDeviation.draw(0.006, 0.8, 0.8, 0.03, 0.4, 0.0, (90, 110, 0, 10),
                               np.random.default_rng(1))
    s, g = np.meshgrid(np.linspace(90, 110, 801), np.linspace(0, 10, 401))
    d = drawn.offset(s, g)
    assert len(drawn.dents) == 0
    assert d.max() <= 1e-12 and 0.5 * 0.006 <= -d.min() <= 1.5 * 0.006


def test_true_hull_and_weld_layout_differ_from_the_drawing_within_tolerance(tmp_path):
    config = scenario("hull", mission=dict(BASE["mission"], length_m=0.3))
    mission = simulate_mission(config)
    tol, design, true = config.realism.hull, config.hull, mission.truth.config.hull
    assert 0.0 < abs(true.beam_m - design.beam_m) <= tol.beam_tol_m
    assert 0.0 < abs(true.bilge_radius_m - design.bilge_radius_m) <= tol.bilge_radius_tol_m
    assert 0.0 < abs(true.draft_m - design.draft_m) <= tol.draft_tol_m
    drawing = {o.id: o for o in build_objects(config.world, design.build())}
    assert [o.id for o in mission.truth.map_objects] == list(drawing)
    scale = mission.truth.drawn["butt_spacing_scale"]
    assert 0.0 < abs(scale - 1.0) <= 0.01 * tol.layout_pct
    s_ref = 0.5 * design.length_m
    for o in mission.objects:
        if o.type == "weld_butt":
            expected = s_ref + (drawing[o.id].s_m - s_ref) * scale
            assert abs(o.s_m - expected) < 5 * tol.weld_position_m
            assert o.s_m != drawing[o.id].s_m
    simulate_recording(config, tmp_path / "rec")
    assert read_objects_yaml(tmp_path / "rec" / "objects.yaml") == list(drawing.values())


def test_ground_truth_is_the_height_above_the_design_hull():
    # The body rests on the as-built plating of a hull whose beam is off: on the port side its
    # height above the drawing is half the beam error plus the rear contacts' mean offset.
    mission = simulate_mission(scenario("hull"))
    gt = mission.groundtruth()
    m = mission.motion.at(gt.t)
    dev = mission.truth.deviation
    s, g = wheel_tracks(m, mission.truth.config.robot.arm_m, mission.truth.config.robot.track_m)
    rear = 0.5 * (dev.offset(s[:, 1], g[:, 1]) + dev.offset(s[:, 2], g[:, 2]))
    half_beam_error = 0.5 * mission.truth.drawn["hull_beam_error_m"]
    np.testing.assert_allclose(gt.position[:, 2], half_beam_error + rear, atol=1e-9)
    np.testing.assert_allclose(gt.position[:, :2], np.column_stack([m.s, m.g]), atol=1e-9)
    assert np.ptp(gt.position[:, 2]) > 1e-3  # the plating's dishes


# --- body ------------------------------------------------------------------------------------
def test_the_body_rocks_over_a_weld_butt():
    mission = simulate_mission(scenario("body"))
    gt = mission.groundtruth()
    weld_m, arm_m = mission.config.world.weld_height_m, mission.config.robot.arm_m
    # Both rear wheels on the butt: the body is lifted by the bead's height.
    assert gt.position[:, 2].max() == pytest.approx(weld_m, rel=1e-4)
    roll, pitch, _ = body_euler(gt).T
    assert np.abs(pitch).max() == pytest.approx(math.atan(weld_m / arm_m), rel=1e-4)
    assert np.abs(roll).max() < 1e-9  # the wheels cross the butt side by side


def test_fouling_lifts_the_body_by_its_thickness():
    data = dict(BASE, world=dict(BASE["world"], weld_height_m=0.0, fouling={"level": 1.0}),
                realism={"profile": "realistic", "sources": ["body"],
                         "body": {"fouling_thickness_m": 0.01}})
    height = simulate_mission(ScenarioConfig.model_validate(data)).groundtruth().position[:, 2]
    assert np.all((height >= 0.005) & (height <= 0.015))  # 1 cm +- 50 % in patches
    assert np.ptp(height) > 1e-4


def test_the_front_wheel_climbing_an_anode_pitches_the_body():
    # A 3 cm anode on the lane's centre line, no weld beads: the front wheel (on the centre
    # line) climbs it, the rear wheels (0.9 m apart) pass either side of its 15 cm.
    anode = {"id": "anode_1", "type": "anode", "s_m": 101.5, "g_m": 6.0, "length_m": 0.3,
             "width_m": 0.15, "height_m": 0.03}
    data = dict(BASE, world=dict(BASE["world"], weld_height_m=0.0, objects=[anode]),
                realism={"profile": "realistic", "sources": ["body"]})
    mission = simulate_mission(ScenarioConfig.model_validate(data))
    gt, arm_m = mission.groundtruth(), mission.config.robot.arm_m
    roll, pitch, _ = body_euler(gt).T
    assert np.abs(pitch).max() == pytest.approx(math.atan(0.03 / arm_m), rel=1e-3)
    assert np.abs(roll).max() < 1e-9
    # The body origin, the rear axle's mid-point, stays on the plate: only the nose lifts.
    assert np.abs(gt.position[:, 2]).max() < 1e-9


# --- wheels ----------------------------------------------------------------------------------
def test_a_wheel_lifting_off_a_weld_spins_by_the_set_distance():
    config = scenario("wheels", wheels=QUIET_WHEELS | {"lift_probability": 1.0,
                                                      "lift_spin_m": 0.05})
    read, true = distances(simulate_mission(config))
    # Each wheel crosses one butt (the rear wheels s = 101, the front one s = 103).
    np.testing.assert_allclose(read - true, 0.05, atol=2 * 2 * math.pi * 0.1 / 2800)


def test_one_wheel_slips_while_the_others_grip():
    config = scenario("wheels", mission=dict(BASE["mission"], length_m=6.0),
                      wheels=QUIET_WHEELS | {"single_slip_per_min": 20.0, "single_slip_s": 1.0,
                                             "single_slip_pct": 50.0})
    mission = simulate_mission(config)
    w = mission.wheels
    truth = mission.motion.at(w.t)
    cruising = truth.v_left > 0.15
    ratio = np.column_stack([getattr(w, n)[cruising] / getattr(truth, n)[cruising]
                             for n in ("v_front", "v_left", "v_right")])
    slipping = np.abs(ratio - 1.5) < 0.06  # one pulse per sample is 2.2 % of the speed
    gripping = np.abs(ratio - 1.0) < 0.06
    clean = np.all(slipping | gripping, axis=1)  # not a sample an episode starts or ends in
    assert clean.mean() > 0.6
    alone = clean & (slipping.sum(axis=1) == 1)
    assert alone.sum() > 20 and np.all(gripping[alone].sum(axis=1) == 2)
    assert slipping[alone].any(axis=0).all()  # each wheel slipped alone at some time


def test_encoder_dropouts_are_drawn_and_read_nan():
    config = scenario("wheels", mission=dict(BASE["mission"], length_m=6.0),
                      wheels=QUIET_WHEELS | {"dropout_per_min": 10.0, "dropout_s": 0.5})
    mission = simulate_mission(config)
    drawn = [f for f in mission.wheel_failures if f["mode"] == "dropout"]
    assert len(drawn) >= 4
    columns = {"front": "v_front", "left": "v_left", "right": "v_right", "steer": "steer"}
    for f in drawn:
        rows = (mission.wheels.t >= f["t_start"]) & (mission.wheels.t < f["t_end"])
        assert np.all(np.isnan(getattr(mission.wheels, columns[f["sensor"]])[rows]))


def test_understeer_turns_the_body_less_than_its_steering():
    config = scenario("wheels", mission=TURN, wheels=QUIET_WHEELS | {"understeer_pct": 5.0})
    mission = simulate_mission(config)
    m = mission.motion
    keep = 1.0 - 0.01 * mission.truth.drawn["understeer_pct"]
    tricycle = m.v_front * np.sin(m.steer) / config.robot.arm_m
    np.testing.assert_allclose(m.yaw_rate, keep * tricycle, atol=1e-12)
    # The rear wheels roll with the true turn; the heading integrates it.
    np.testing.assert_allclose(m.v_right - m.v_left, config.robot.track_m * m.yaw_rate,
                               atol=1e-12)
    np.testing.assert_allclose(np.diff(m.yaw), keep * np.diff(m.t) * (
        m.v_front * np.cos(m.steer) * np.tan(m.steer))[:-1] / config.robot.arm_m, atol=1e-12)
    assert math.degrees(m.yaw[-1]) == pytest.approx(60.0, abs=1.5)  # the autopilot steers on


def _sideways_mps(m) -> np.ndarray:
    """Chart velocity of the body origin across its heading (body y, left +), per step."""
    ds, dg, dt = np.diff(m.s), np.diff(m.g), np.diff(m.t)
    mid = m.yaw[:-1] + 0.5 * np.diff(m.yaw)
    return (-np.sin(mid) * ds + np.cos(mid) * dg) / dt


def test_the_rear_axle_skids_out_of_turns():
    config = scenario("wheels", mission=TURN, wheels=QUIET_WHEELS | {"skid_frac": 0.1})
    m = simulate_mission(config).motion
    speed = np.hypot(np.diff(m.s), np.diff(m.g)) / np.diff(m.t)
    expected = -0.1 * speed * np.sin(m.steer[:-1])
    np.testing.assert_allclose(_sideways_mps(m), expected, atol=2e-5)
    assert np.abs(expected).max() > 5e-3


def test_the_robot_slides_down_the_side_on_slime():
    data = dict(BASE, world=dict(BASE["world"], slime_areas=[
        {"s_min_m": 101.0, "s_max_m": 102.0, "g_min_m": 5.0, "g_max_m": 7.0,
         "robot_speed_factor": 0.5}]), realism={
        "profile": "realistic", "sources": ["wheels"],
        "wheels": QUIET_WHEELS | {"slide_mps": 0.01}})
    m = simulate_mission(ScenarioConfig.model_validate(data)).motion
    side = _sideways_mps(m)
    slime = (m.slip_factor[:-1] == 0.5) & (np.abs(m.yaw[:-1]) < 0.2)
    # Down the vertical side (+g, body y at yaw 0) at slide_mps x (1 - 0.5), as seen from
    # the body: 5 mm/s times the cosine of the crab angle the autopilot holds against it.
    np.testing.assert_allclose(side[slime], 0.005 * np.cos(m.yaw[:-1][slime]), rtol=1e-3)
    assert slime.sum() > 100


# --- depth -----------------------------------------------------------------------------------
def depth_only(**part) -> ScenarioConfig:
    return ScenarioConfig.model_validate(dict(BASE, realism={
        "profile": "realistic", "sources": ["depth"], "depth": QUIET_DEPTH | part}))


def test_depth_settles_from_its_offset_with_the_time_constant():
    t = np.arange(0.0, 1200.0, 0.1)
    e = depth_errors(t, np.full(len(t), 6.0), depth_only(settle_fs_pct=0.5, settle_time_s=300),
                     np.random.default_rng(4))
    assert e[np.searchsorted(t, 300.0)] == pytest.approx(e[0] * math.exp(-1.0), rel=1e-9)
    assert abs(e[0]) > 1e-3


def test_the_waterline_moves_by_its_amplitude():
    t = np.arange(0.0, 2000.0, 0.5)
    e = depth_errors(t, np.full(len(t), 6.0),
                     depth_only(level_amplitude_m=0.2, level_period_s=1000.0),
                     np.random.default_rng(5))
    assert np.ptp(e) == pytest.approx(0.4, rel=1e-3)


def test_wave_pressure_decays_with_depth():
    t = np.arange(0.0, 600.0, 0.1)
    config = depth_only(wave_amplitude_m=0.2, wave_period_s=6.0)
    surface = depth_errors(t, np.zeros(len(t)), config, np.random.default_rng(6))
    deep = depth_errors(t, np.full(len(t), 60.0), config, np.random.default_rng(6))
    assert np.sqrt(np.mean(surface**2)) == pytest.approx(0.2 / math.sqrt(2.0), rel=0.1)
    assert np.abs(deep).max() < 0.01 * np.abs(surface).max()


def test_stuck_depth_readings_repeat():
    config = depth_only(stuck_per_hour=600.0, stuck_s=2.0)
    mission = simulate_mission(config)
    windows = mission.truth.config.events.depth_stuck
    assert len(windows) >= 1
    d = mission.depth
    for w in windows:
        rows = np.flatnonzero((d.t >= w.t_start_s) & (d.t < w.t_end_s))
        if len(rows) and rows[0] > 0:
            assert np.all(d.depth[rows] == d.depth[rows[0] - 1])
    assert np.all(hold(np.arange(5.0), np.arange(5.0), [WindowConfig(t_start_s=1.5,
                                                                     t_end_s=3.5)])
                  == [0.0, 1.0, 1.0, 1.0, 4.0])


# --- timing and faults -----------------------------------------------------------------------
def test_dropped_frames_are_absent_and_stamps_lag_their_pings(tmp_path):
    config = scenario("timing", mission=dict(BASE["mission"], length_m=0.6),
                      timing={"frame_drop_pct": 30.0, "imu_gaps_per_hour": 0.0})
    mission = simulate_mission(config)
    simulate_recording(config, tmp_path / "rec")
    frames = read_table(tmp_path / "rec" / "frames.csv", ("index", "t"))
    np.testing.assert_allclose(frames["t"], mission.frame_t, atol=1e-6)
    pings = np.round(mission.ping_t * config.sonar.rate_hz)
    all_pings = int(np.floor(mission.motion.t[-1] * config.sonar.rate_hz)) + 1
    assert 0.5 * all_pings < len(pings) < 0.9 * all_pings  # about 30 % lost
    assert len(frames["t"]) == len(pings) and len(np.unique(pings)) == len(pings)
    lag = mission.frame_t - mission.ping_t
    latency = mission.truth.drawn["sonar_latency_s"]
    assert np.all(np.abs(lag - latency) <= 0.4 / config.sonar.rate_hz)
    assert np.mean(lag) == pytest.approx(latency, abs=3e-3)
    truth = read_table(tmp_path / "rec" / "truth" / "pings.csv", ("t", "t_ping"))
    np.testing.assert_allclose(truth["t_ping"], mission.ping_t, atol=1e-6)
    # Ground truth is the pose at the stamp, in the recording's one clock.
    gt = open_recording(tmp_path / "rec").groundtruth
    np.testing.assert_allclose(gt.position[:, 0], mission.motion.at(mission.frame_t).s,
                               atol=1e-6)


def test_imu_gaps_have_no_samples():
    config = scenario("timing", mission=dict(BASE["mission"], length_m=6.0),
                      timing={"imu_gaps_per_hour": 600.0, "imu_gap_s": 1.0})
    mission = simulate_mission(config)
    gaps = mission.truth.config.events.imu_dropouts
    assert len(gaps) >= 1
    for w in gaps:
        assert not np.any((mission.imu.t >= w.t_start_s) & (mission.imu.t < w.t_end_s))
    assert len(mission.imu.t) < int(mission.motion.t[-1] * 100) + 1


def test_fault_events_are_simulated_and_listed(tmp_path):
    events = {"sonar_blind": [{"t_start_s": 2.0, "t_end_s": 3.0}],
              "imu_dropouts": [{"t_start_s": 4.0, "t_end_s": 5.0}],
              "depth_stuck": [{"t_start_s": 6.0, "t_end_s": 7.0}]}
    config = ScenarioConfig.model_validate(dict(BASE, events=events))
    simulate_recording(config, tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    assert not np.any((rec.imu.t >= 4.0) & (rec.imu.t < 5.0))
    stuck = (rec.depth.t >= 6.0) & (rec.depth.t < 7.0)
    assert np.all(rec.depth.depth[stuck] == rec.depth.depth[np.argmax(stuck) - 1])
    means = np.array([rec.frame(k).mean() for k in range(len(rec))])
    blind = (rec.frame_t >= 2.0) & (rec.frame_t < 3.0)
    assert means[blind].max() < 0.5 * means[~blind].min()  # no hull in view
    faults = yaml.safe_load(yaml.safe_dump(
        read_table(tmp_path / "rec" / "truth" / "faults.csv", ("t_start", "t_end"))["t_start"]
        .tolist()))
    assert faults == [2.0, 4.0, 6.0]


def test_a_blind_sonar_shows_its_noise_floor():
    config = ScenarioConfig.model_validate(dict(BASE, sonar={
        "n_beams": 64, "n_range_bins": 128, "speckle_looks": 100.0, "noise_floor": 0.05,
        "beam_stripe_contrast": 0.0, "insonification_contrast": 0.0}))
    hull = config.hull.build()
    objects = build_objects(config.world, hull)
    app = Appearance(config.world, hull, objects, rng=np.random.default_rng(0))
    renderer = SonarRenderer(config.sonar, hull, objects, app, rng=np.random.default_rng(1),
                             blind=((1.0, 2.0),))
    frame = renderer.render(100.0, 6.0, 0.0, 1.5)
    full = 2**16 - 1
    assert frame.visible_ids == ()
    assert frame.image.mean() / (0.25 * full) == pytest.approx(0.05, rel=0.02)
    assert renderer.render(100.0, 6.0, 0.0, 2.5).image.mean() > 3 * frame.image.mean()


def test_a_yawed_sonar_head_sees_what_a_turned_robot_would():
    config = ScenarioConfig.model_validate(dict(BASE, sonar={
        "n_beams": 96, "n_range_bins": 128, "speckle_looks": 100.0, "speckle_persistence": 0.0,
        "noise_floor": 0.0, "beam_stripe_contrast": 0.0, "insonification_contrast": 0.0,
        "waterline": {"enabled": False}}, world=dict(BASE["world"], fouling={
            "level": 0.5, "contrast": 0.6, "patch_scale_m": 0.5})))
    hull = config.hull.build()
    objects = build_objects(config.world, hull)
    app = Appearance(config.world, hull, objects, rng=np.random.default_rng(0))
    yaw = math.radians(3.0)
    yawed = SonarRenderer(config.sonar, hull, objects, app, rng=np.random.default_rng(1),
                          mount_yaw_rad=yaw)
    plain = SonarRenderer(config.sonar, hull, objects, app, rng=np.random.default_rng(1))
    # The plain robot turned by the head's yaw about the head's mount point.
    mx, my = config.sonar.mount_x_m, config.sonar.mount_y_m
    head = np.array([100.0 + mx, 6.0 + my])
    origin = head - np.array([math.cos(yaw) * mx - math.sin(yaw) * my,
                              math.sin(yaw) * mx + math.cos(yaw) * my])
    a = yawed.render(100.0, 6.0, 0.0, 0.0).image.astype(float)
    b = plain.render(origin[0], origin[1], yaw, 0.0).image.astype(float)
    c = plain.render(100.0, 6.0, 0.0, 0.0).image.astype(float)
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.999
    assert np.corrcoef(a.ravel(), c.ravel())[0, 1] < 0.95  # not the unturned view


@pytest.mark.parametrize("name", ["weld_line_ds1", "turn_56deg", "wheel_slip", "lawnmower_1km"])
def test_thesis_and_1km_scenarios_switch_realism_on(name):
    config = load_config(ScenarioConfig, f"configs/scenarios/{name}.yaml",
                         ["realism.profile=realistic"])
    assert all(config.realism.on(p) for p in REALISM_SOURCES)
