"""Relocalisation plumbing (issue 12): a coarse start prior from the experiment config, the
simulator's kidnap event, the objects stage's unassociated sightings for a back-end that
associates them itself, and the online trajectory of a run."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from hullslam import HullSlamError
from hullslam.config.schema import ScenarioConfig
from hullslam.pipeline import ExperimentConfig, check_experiment, run_experiment
from hullslam.pipeline.config import DatasetConfig, SourcesConfig
from hullslam.pipeline.dataset import START_SIGMAS, open_dataset
from hullslam.sim.appearance import CleanRaster
from hullslam.sim.scenario import simulate_mission
from hullslam.trajectory import read_tum

SCENE = {
    "name": "kidnap", "seed": 2, "world": {"bilge_keel": False},
    "sonar": {"n_beams": 64, "n_range_bins": 128, "rate_hz": 2.0},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                "length_m": 6.0, "speed_mps": 0.25}}


def _scene(**events) -> ScenarioConfig:
    return ScenarioConfig.model_validate({**SCENE, "events": events})


def test_a_kidnap_moves_the_truth_and_nothing_the_wheels_or_imu_feel():
    """Lifted 8 m towards the bow and 0.5 m down the flat side at 12 s: the ground truth jumps
    by exactly that from the first frame at or after 12 s and the path goes on from there;
    the wheels and the IMU read bit for bit what they read without the lift, the depth sensor
    reads 0.5 m deeper from then on (it sees where the robot is)."""
    clean = simulate_mission(_scene())
    lifted = simulate_mission(_scene(kidnap=[{"t_s": 12.0, "ds_m": 8.0, "dg_m": 0.5}]))
    gt0, gt1 = clean.groundtruth(), lifted.groundtruth()
    np.testing.assert_array_equal(gt0.t, gt1.t)
    after = gt0.t >= 12.0
    np.testing.assert_allclose(gt1.position[~after], gt0.position[~after], atol=1e-12)
    np.testing.assert_allclose(gt1.position[after] - gt0.position[after],
                               np.tile([8.0, 0.5, 0.0], (after.sum(), 1)), atol=1e-9)
    np.testing.assert_array_equal(gt1.quat, gt0.quat)
    for name in ("v_front", "v_left", "v_right", "steer"):
        np.testing.assert_array_equal(getattr(lifted.wheels, name), getattr(clean.wheels, name))
    np.testing.assert_array_equal(lifted.imu.gyro, clean.imu.gyro)
    np.testing.assert_array_equal(lifted.imu.accel, clean.imu.accel)
    d_after = lifted.depth.t >= 12.01  # the first motion sample at or after t_s, 1 ms steps
    np.testing.assert_allclose((lifted.depth.depth - clean.depth.depth)[d_after], 0.5,
                               atol=1e-9)
    np.testing.assert_allclose((lifted.depth.depth - clean.depth.depth)[lifted.depth.t < 12.0],
                               0.0, atol=1e-12)


@pytest.mark.parametrize(("events", "message"), [
    ({"kidnap": [{"t_s": 12.0}]}, "a kidnap moves the robot"),
    ({"kidnap": [{"t_s": 12.0, "ds_m": 1.0}, {"t_s": 5.0, "ds_m": 1.0}]}, "must increase"),
])
def test_a_bad_kidnap_is_refused_naming_the_field(events, message):
    with pytest.raises(ValidationError, match=message):
        _scene(**events)


def test_a_kidnap_onto_another_part_of_the_section_or_after_the_end_is_refused():
    with pytest.raises(HullSlamError, match=r"events.kidnap\[0\]: dg_m 5 moves the path"):
        simulate_mission(_scene(kidnap=[{"t_s": 12.0, "dg_m": 5.0}]))  # into the bilge
    with pytest.raises(HullSlamError, match=r"events.kidnap\[0\]: t_s 99 s is after"):
        simulate_mission(_scene(kidnap=[{"t_s": 99.0, "ds_m": 1.0}]))


def _start_prior(tmp_path, start):
    path = tmp_path / "scene.yaml"
    path.write_text(ScenarioConfig.model_validate(SCENE).model_dump_json())
    dataset = open_dataset(DatasetConfig(scenario=path, start=start), SourcesConfig())
    return dataset.start_prior(0.0)


def test_a_coarse_start_prior_has_its_mean_and_sigmas_per_chart_axis(tmp_path):
    """Robot at s 100, g 6, heading 0 on the port side (body x along +s, body y down the hull
    = +g): a start believed at s 96 m with 6 m along s, 0.2 m down the hull and 2 deg of
    heading is a prior 4 m aft of the truth with those sigmas on body x, y and yaw; the rest
    stays the known start's 1 mm / 1 mrad. The default prior is the truth, as before."""
    known = _start_prior(tmp_path, {})
    np.testing.assert_array_equal(known.cov, np.diag(START_SIGMAS ** 2))
    coarse = _start_prior(tmp_path, {"s_m": 96.0, "sigma_s_m": 6.0, "sigma_g_m": 0.2,
                                     "sigma_heading_deg": 2.0})
    np.testing.assert_allclose(coarse.wTb[:3, 3] - known.wTb[:3, 3], [-4.0, 0.0, 0.0],
                               atol=1e-9)
    np.testing.assert_allclose(coarse.wTb[:3, :3], known.wTb[:3, :3], atol=1e-12)
    expected = np.diag(START_SIGMAS ** 2)
    expected[3, 3], expected[4, 4], expected[2, 2] = 36.0, 0.04, math.radians(2.0) ** 2
    np.testing.assert_allclose(coarse.cov, expected, atol=1e-15)


def test_a_start_off_the_chart_or_on_a_gtsam_file_is_refused(tmp_path):
    with pytest.raises(HullSlamError, match=r"dataset.start: \(s_m, g_m\) = \(250, 6\) is off"):
        _start_prior(tmp_path, {"s_m": 250.0})
    with pytest.raises(ValidationError, match="start is for recordings and scenarios"):
        DatasetConfig(gtsam="victoria_park.txt", start={"sigma_s_m": 3.0})


def test_unassociated_sightings_need_a_back_end_that_associates_them():
    """``sightings: all`` sends every detection; a back-end associating by id (iSAM2, the
    filter with known association) would make each a landmark of its own: refused at
    start-up, accepted for the filter's own association."""
    base = {"dataset": {"recording": "rec"}, "sources": {"objects": True},
            "frontend": {"objects": {"sightings": "all"}}}
    for backend in ({"name": "isam2"}, {"name": "particle_filter"}):
        with pytest.raises(HullSlamError, match="frontend.objects.sightings: 'all'"):
            check_experiment(ExperimentConfig.model_validate({**base, "backend": backend}))
    check_experiment(ExperimentConfig.model_validate({**base, "backend": {
        "name": "particle_filter", "data_association": "maximum_likelihood"}}))


def test_the_online_trajectory_is_each_keyframes_newest_pose_then(tmp_path, tiny_recording):
    """evaluation.online: trajectory_online.tum has a row per keyframe; its last row is the
    end's estimate of the last keyframe (nothing comes after it), its first the start prior's
    pose (the known start), where the end's smoothed estimate has moved on."""
    config = ExperimentConfig.model_validate({
        "dataset": {"recording": str(tiny_recording)}, "evaluation": {"online": True},
        "sources": {"sonar": False, "wheels": True, "imu": True}})
    run_experiment(config, tmp_path / "run")
    online = read_tum(tmp_path / "run" / "trajectory_online.tum")
    est = read_tum(tmp_path / "run" / "trajectory_est.tum")
    gt = read_tum(tmp_path / "run" / "trajectory_gt.tum")
    np.testing.assert_array_equal(online.t, est.t)
    np.testing.assert_allclose(online.position[-1], est.position[-1], atol=1e-9)
    np.testing.assert_allclose(online.position[0], gt.position[0], atol=1e-3)


def test_the_lift_is_not_cleaned():
    """The cleaning strip follows the path the robot drove: the straight line of a lift (a
    jump segment) is not painted, its ends are."""
    t, s, g = np.array([0.0, 10.0, 10.01, 20.0]), np.array([0.0, 1.0, 9.0, 10.0]), np.zeros(4)
    probe_s, probe_g = np.array([5.0, 0.5, 9.5]), np.zeros(3)
    driven = CleanRaster(t, s, g, width_m=0.9).first_clean_time(probe_s, probe_g)
    lifted = CleanRaster(t, s, g, width_m=0.9, jumps=[1]).first_clean_time(probe_s, probe_g)
    assert np.isfinite(driven).all()
    assert lifted[0] == np.inf and np.isfinite(lifted[1:]).all()
