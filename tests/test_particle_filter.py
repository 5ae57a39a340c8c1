"""The particle filter's own checks beyond the contract (test_backend_contract.py): resampling
and fusion on known answers, landmarks and data association on a planar scene with a known
truth, the consistency of its cloud (NEES), same seed same bits, and what it refuses.

The scene: a car-like robot on a circle of radius 8 m in the world's x-y plane, a keyframe every
0.2 rad of arc (1.6 m), odometry with sigmas 3 cm / 3 cm / 0.5 deg per step, 10 point landmarks
on rings of radius 4 and 12 m seen within 9 m at 2 deg / 5 cm (the sensor at the body origin),
the first pose known.
"""

import json
import math
import shutil

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam import HullSlamError
from hullslam.backend import BackendContext, make_backend
from hullslam.backend.particle_filter import fuse, systematic_resample
from hullslam.cli import main
from hullslam.config.backend import ParticleFilterConfig
from hullslam.constraints import (
    Keyframe,
    LandmarkObservation,
    LandmarkPrior,
    Odometry,
    PosePrior,
)
from hullslam.evaluation.estimates import (
    association_scores,
    landmark_errors,
    nees_metrics,
    pose_nees,
)
from hullslam.geometry.se3 import inverse, planar
from hullslam.hull.objects import HullObject
from hullslam.pipeline import ExperimentConfig, check_experiment
from hullslam.trajectory import read_tum

RADIUS_M, STEP_RAD, N_KEYFRAMES = 8.0, 0.2, 40
ODO_SIGMAS = (0.03, 0.03, math.radians(0.5))  # x m, y m, yaw rad per step
OBS_SIGMAS = (math.radians(2.0), 0.05)  # bearing rad, range m
SEEN_WITHIN_M = 9.0


def odometry_cov(sigmas=ODO_SIGMAS) -> np.ndarray:
    """Pose3 covariance (rotation first) with the planar sigmas and a tight out-of-plane."""
    return np.diag([1e-6, 1e-6, sigmas[2] ** 2, sigmas[0] ** 2, sigmas[1] ** 2, 1e-6])


def scene(noise_seed: int, n_keyframes: int = N_KEYFRAMES, landmarks: bool = True):
    """True poses (K, 4, 4), landmarks id -> (3,) and the constraints per keyframe (noisy
    odometry drawn with ``noise_seed``; sightings noisy as well)."""
    rng = np.random.default_rng(noise_seed)
    a = STEP_RAD * np.arange(n_keyframes)
    wTb = planar(RADIUS_M * np.sin(a), RADIUS_M * (1.0 - np.cos(a)), a)
    ring = [(r, phi) for r in (4.0, 12.0) for phi in np.linspace(0, 2 * np.pi, 5, endpoint=False)]
    lms = {f"l{j}": np.array([r * np.sin(phi), RADIUS_M - r * np.cos(phi), 0.0])
           for j, (r, phi) in enumerate(ring)} if landmarks else {}
    cov, obs_cov = odometry_cov(), np.diag(np.square(OBS_SIGMAS))
    per_key = [[PosePrior(0, wTb[0], np.diag([1e-8] * 6))]]
    for k in range(n_keyframes):
        if k > 0:
            e = rng.standard_normal(3) * ODO_SIGMAS
            per_key.append([Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k] @ planar(*e),
                                     cov, "odometry")])
        for lid, p in lms.items():
            p_b = (inverse(wTb[k]) @ np.append(p, 1.0))[:3]
            r = float(np.linalg.norm(p_b))
            if r < SEEN_WITHIN_M:
                n = rng.standard_normal(2) * OBS_SIGMAS
                per_key[k].append(LandmarkObservation(k, lid, math.atan2(p_b[1], p_b[0]) + n[0],
                                                      r + n[1], obs_cov))
    return wTb, lms, per_key


def run(per_key, seed=0, **config):
    pf = make_backend(ParticleFilterConfig(**config),
                      BackendContext(rng=np.random.default_rng(seed)))
    for k, cs in enumerate(per_key):
        pf.add(Keyframe(k, float(k)), cs)
    return pf


def test_systematic_resampling_keeps_each_particle_floor_or_ceil_of_n_w_times():
    rng = np.random.default_rng(0)
    assert systematic_resample(np.array([0.0, 1.0, 0.0]), rng).tolist() == [1, 1, 1]
    assert systematic_resample(np.full(4, 0.25), rng).tolist() == [0, 1, 2, 3]
    w = rng.dirichlet(np.ones(50))
    for _ in range(20):
        counts = np.bincount(systematic_resample(w, rng), minlength=50)
        assert np.all(counts >= np.floor(50 * w)) and np.all(counts <= np.ceil(50 * w))


def test_fusion_is_the_information_weighted_mean_and_its_cost():
    a, b = np.array([1.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.2])
    ia, ib = np.diag([1.0, 1.0, 0.0]), np.diag([3.0, 1.0, 4.0])
    mean, info, cost = fuse([a, b], [ia, ib])
    np.testing.assert_allclose(mean, [2.5, 0.0, 0.2])
    np.testing.assert_allclose(info, np.diag([4.0, 2.0, 4.0]))
    np.testing.assert_allclose(cost, 1.5 ** 2 * 1.0 + 0.5 ** 2 * 3.0)


def test_known_association_maps_the_landmarks_and_tracks_the_truth():
    wTb, lms, per_key = scene(1)
    pf = run(per_key, particles=300)
    est = pf.estimate()
    # Measured: landmarks 4.3 cm RMSE (6.7 cm worst), poses 11 cm at worst (6.5 cm at the
    # end, where the odometry alone is 38 cm off: test below).
    err = landmark_errors(est.landmarks, lms)
    assert err["n_landmarks_matched"].value == len(lms)
    assert err["landmark_rmse_m"].value < 0.1
    assert np.max(np.linalg.norm(est.wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)) < 0.2
    for cov in est.landmark_cov.values():  # on the plane: rank 2, nothing out of it
        assert cov.shape == (3, 3) and abs(cov[2, 2]) < 1e-12
        assert np.linalg.eigvalsh(cov[:2, :2]).min() > 0
    best = pf.diagnostics().estimates["best"]
    assert best.wTb.shape == est.wTb.shape and set(best.landmarks) == set(lms)


def test_landmarks_beat_odometry_alone():
    wTb, _, per_key = scene(1)
    with_lm = run(per_key, particles=300).estimate().wTb
    odo = [[c for c in cs if not isinstance(c, LandmarkObservation)] for cs in per_key]
    without = run(odo, particles=300).estimate().wTb
    e_with = np.linalg.norm(with_lm[-1, :3, 3] - wTb[-1, :3, 3])
    e_without = np.linalg.norm(without[-1, :3, 3] - wTb[-1, :3, 3])
    assert e_with < 0.5 * e_without


def test_maximum_likelihood_association_recovers_the_hidden_ids():
    _, lms, per_key = scene(2)
    pf = run(per_key, particles=200, data_association="maximum_likelihood")
    pairs = pf.associations()
    n_obs = sum(isinstance(c, LandmarkObservation) for cs in per_key for c in cs)
    assert len(pairs) == n_obs
    scores = association_scores([p[1] for p in pairs], [p[2] for p in pairs])
    # Measured (seeds 2, 3): precision 1.0, recall 0.83 and 0.96 (15 and 12 landmarks for 10:
    # a true match beyond the 99 % gate starts a duplicate, which later sightings then share).
    assert scores["association_precision"].value == 1.0
    assert scores["association_recall"].value > 0.75
    assert len(lms) <= scores["n_landmarks_est"].value <= 2 * len(lms)
    assert all(lid.startswith("pf_") for lid in pf.estimate().landmarks)


def test_same_seed_same_bits_other_seed_other_draws():
    _, _, per_key = scene(3)
    a, b, c = (run(per_key, seed=s, particles=100) for s in (5, 5, 6))
    assert np.array_equal(a.estimate().wTb, b.estimate().wTb)
    assert np.array_equal(a.best_estimate().wTb, b.best_estimate().wTb)
    assert all(np.array_equal(a.estimate().landmarks[i], b.estimate().landmarks[i])
               for i in a.estimate().landmarks)
    for name, series in a.diagnostics().per_keyframe.items():
        assert np.array_equal(series, b.diagnostics().per_keyframe[name]), name
    assert not np.array_equal(a.estimate().wTb, c.estimate().wTb)


def test_the_cloud_is_consistent_on_odometry_alone():
    """NEES of the filtered pose (the cloud's mean and covariance when each keyframe was
    added) at the last keyframe, over 40 noise draws: chi-square with 3 dof, mean 3 (the mean of
    40 has sigma 0.39). Measured 2.81, 92.5 % within the 95 % bound."""
    last = []
    for seed in range(40):
        wTb, _, per_key = scene(100 + seed, n_keyframes=15, landmarks=False)
        f = run(per_key, seed=seed, particles=300).diagnostics().filtered
        assert f.wTb.shape == (15, 4, 4) and f.cov.shape == (15, 6, 6)
        last.append(pose_nees(f.wTb[-1:], wTb[-1:], f.cov[-1:])[0])
    m = nees_metrics(np.array(last))
    assert 2.0 < m["nees_mean"].value < 4.2


def test_pose_nees_known_answer():
    est = planar(0.0, 0.0, 0.0)[None]
    truth = planar(0.1, 0.0, 0.0)[None]
    cov = np.diag([1.0, 1.0, 1e-2, 1e-2, 1.0, 1.0])[None]
    np.testing.assert_allclose(pose_nees(est, truth, cov), [1.0])


def test_unknown_constraint_types_are_refused():
    class Altitude:
        key = 0

    pf = make_backend(ParticleFilterConfig())
    with pytest.raises(HullSlamError, match="does not use"):
        pf.add(Keyframe(0, 0.0), [Altitude()])


def test_map_only_association_without_a_map_is_refused_at_construction():
    cfg = ParticleFilterConfig(new_landmarks=False, data_association="maximum_likelihood")
    with pytest.raises(HullSlamError, match="new_landmarks.*there is none"):
        make_backend(cfg, BackendContext())
    anode = HullObject("o1", "anode", 10.0, 5.0, 0.3, 0.2)
    with pytest.raises(HullSlamError, match="use_map False"):
        make_backend(cfg.model_copy(update={"use_map": False}), BackendContext(objects=(anode,)))
    assert make_backend(cfg, BackendContext(objects=(anode,))).lm_ids == []  # until keyframe 0


@pytest.fixture(scope="module")
def pf_runs(tmp_path_factory, tiny_world):
    """The particle filter in ``hullslam run`` on the tiny mission (sonar off: the back-end is
    what is tested), twice with the same seed."""
    root = tiny_world(tmp_path_factory.mktemp("pf_run"))
    path = root / "pf.yaml"
    path.write_text(yaml.safe_dump({
        "name": "pf", "dataset": {"recording": "rec"}, "sources": {"sonar": False},
        "backend": {"name": "particle_filter", "particles": 200},
        "evaluation": {"nees": True}}))
    outs = []
    for i in range(2):
        out = root / f"out_{i}"
        result = CliRunner().invoke(main, ["--quiet", "run", str(path), "--out", str(out)],
                                    catch_exceptions=False)
        assert result.exit_code == 0, result.output
        outs.append(out)
    return outs


def test_pf_run_folder_holds_both_paths_ess_and_nees(pf_runs):
    out = pf_runs[0]
    for f in ("trajectory_est.tum", "trajectory_best.tum", "trajectory_gt.tum", "metrics.json",
              "diagnostics.csv", "report.html"):
        assert (out / f).is_file(), f
    est, best = read_tum(out / "trajectory_est.tum"), read_tum(out / "trajectory_best.tum")
    np.testing.assert_array_equal(est.t, best.t)
    diag = np.genfromtxt(out / "diagnostics.csv", delimiter=",", names=True)
    assert len(diag) == len(est)
    assert np.all((diag["ess"] > 0) & (diag["ess"] <= 200))
    assert np.all(np.isfinite(diag["nees_filtered"])) and np.all(np.isfinite(diag["nees"]))
    m = {k: v["value"] for k, v in json.loads((out / "metrics.json").read_text()).items()}
    # iSAM2 on the same sources: 4.2 mm RMSE (test_run.py); the filter: 6.5 mm (10.7 mm max).
    assert m["ate_rmse_m"] < 0.015 and m["backend_warnings"] == 0
    assert m["pf_particles"] == 200 and "nees_filtered_mean" in m


def test_pf_run_same_seed_same_bits(pf_runs):
    a, b = pf_runs
    for f in ("trajectory_est.tum", "trajectory_best.tum", "diagnostics.csv"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def lane_scene(x0_m: float, noise_seed: int, x_sigma_m: float = 6.0,
               kidnap: tuple[int, float] | None = None):
    """Relocalisation (a stand-in: sightings from the true poses plus noise, not a detector):
    a straight 30 m run along x from x0_m, a keyframe every 0.5 m, 30 anodes of the a-priori map
    scattered 0.8-2.5 m either side of the lane over x -5..55 m, seen ahead within 4 m and
    +-60 deg (1 deg, 2 cm); the start known only as "somewhere on the 20 m lane x 0..20":
    x = 10 m, sigma ``x_sigma_m`` (6 m: the uniform's), y and heading known. kidnap (K, dx):
    from keyframe K on the robot is dx further along x than it drove (the odometry is of the
    drive)."""
    rng = np.random.default_rng(noise_seed)
    n_keyframes, step_m = 61, 0.5
    driven = planar(x0_m + step_m * np.arange(n_keyframes), np.zeros(n_keyframes),
                    np.zeros(n_keyframes))
    wTb = driven.copy()
    if kidnap is not None:
        wTb[kidnap[0]:, 0, 3] += kidnap[1]
    layout = np.random.default_rng(100)
    objects = tuple(HullObject(f"a{j}", "anode", float(x), float(y), 0.3, 0.2) for j, (x, y) in
                    enumerate(zip(layout.uniform(-5, 55, 30),
                                  layout.choice([-1, 1], 30) * layout.uniform(0.8, 2.5, 30),
                                  strict=True)))
    sigmas = (0.01, 0.01, math.radians(0.2))
    obs_cov = np.diag([math.radians(1.0) ** 2, 0.02 ** 2])
    start = np.diag([1e-6, 1e-6, math.radians(1.0) ** 2, x_sigma_m ** 2, 0.05 ** 2, 1e-6])
    per_key = [[PosePrior(0, planar(10.0, 0.0, 0.0), start)]]
    for k in range(n_keyframes):
        if k > 0:
            e = rng.standard_normal(3) * sigmas
            per_key.append([Odometry(k - 1, k, inverse(driven[k - 1]) @ driven[k] @ planar(*e),
                                     odometry_cov(sigmas), "odometry")])
        for o in objects:
            p_b = (inverse(wTb[k]) @ np.array([o.s_m, o.g_m, 0.0, 1.0]))[:3]
            r, b = float(np.hypot(p_b[0], p_b[1])), math.atan2(p_b[1], p_b[0])
            if r < 4.0 and abs(b) < math.radians(60):
                n = rng.standard_normal(2) * [math.radians(1.0), 0.02]
                per_key[k].append(LandmarkObservation(k, o.id, b + n[0], r + n[1], obs_cov))
    return wTb, objects, per_key, step_m


@pytest.mark.parametrize(("x0_m", "noise_seed", "travel_m"), [(3.0, 0, 6.0), (7.0, 0, 2.5)])
def test_relocalisation_on_the_a_priori_map(x0_m, noise_seed, travel_m):
    """The filter finds itself on the map from a coarse start, matching sightings to map objects
    only (ids hidden), an unmatched sighting clutter (``clutter_extent_rad_m``). Measured with
    2000 particles over starts x0 = 0 (noise seed 4), 3, 7, 12, 15, 18, 20 m: within 0.3 m for
    good after 0-6 m of travel (the issue's target: 20 m), the same with 1000; the cases here
    are the slowest two at least 2 m from the prior's mean (6.0 m, 2.5 m). (With an unmatched
    sighting weighed at the association gate's likelihood instead: 1-10 m, and with 1000
    particles x0 = 0 locked onto a wrong place.)"""
    wTb, objects, per_key, step_m = lane_scene(x0_m, noise_seed)
    pf = make_backend(ParticleFilterConfig(particles=2000, data_association="maximum_likelihood",
                                           new_landmarks=False, map_sigma_m=0.02),
                      BackendContext(objects=objects, rng=np.random.default_rng(0)))
    for k, cs in enumerate(per_key):
        pf.add(Keyframe(k, float(k)), cs)
    f = pf.diagnostics().filtered
    err = np.linalg.norm(f.wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)
    assert err[0] > 2.0  # it did not start there
    k_conv = next(k for k in range(len(err)) if np.all(err[k:] < 0.3))
    assert k_conv * step_m == travel_m
    # ... and is sure of it 2 m later (the cloud's sigma along the lane: 1.4 m at k_conv for
    # x0 = 0, its last far particles dying out); from there every sighting the best particle
    # matched went to its own anode (a few beyond the association gate match none).
    assert np.all(np.sqrt(f.cov[k_conv + 4:, 3, 3]) < 0.1)
    later = [(given, got) for k, given, got in pf.associations() if k >= k_conv + 4]
    matched = [(given, got) for given, got in later if got is not None]
    assert len(matched) > 0.8 * len(later) and all(given == got for given, got in matched)


@pytest.mark.parametrize("relocalise", [True, False])
def test_a_kidnapped_filter_notices_and_finds_itself_again(relocalise):
    """Known start (x = 10 m), lifted 12 m further along the lane at keyframe 24 (12 m of
    travel), the odometry of the drive only; the sightings come as the objects stage sends
    them (extend). With ``relocalise`` the share of the weight matching the sightings drops
    from 0.7-1.0 to 0 at the lift; its fast average (0.1 per keyframe with sightings) falls
    under 0.2 x the slow one at the 19th keyframe with sightings after it (46; 27-30 see
    nothing): a warning there, 300 particles (30 %) reset onto sighting-object pairs at 47 and
    50, a second warning when the sightings match again, and within 0.3 m for good from
    keyframe 56 (16 m after the lift; the weighted mean crosses between the two groups for
    a few keyframes). Without it the error stays the lift's 12 m."""
    wTb, objects, per_key, _ = lane_scene(10.0, 3, x_sigma_m=0.01, kidnap=(24, 12.0))
    pf = make_backend(ParticleFilterConfig(
        particles=1000, data_association="maximum_likelihood", new_landmarks=False,
        map_sigma_m=0.02, relocalise={"enabled": relocalise}),
        BackendContext(objects=objects, rng=np.random.default_rng(0)))
    for k, cs in enumerate(per_key):
        pf.add(Keyframe(k, float(k)), [c for c in cs if not isinstance(c, LandmarkObservation)])
        pf.extend([c for c in cs if isinstance(c, LandmarkObservation)])
    err = np.linalg.norm(pf.diagnostics().filtered.wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)
    assert np.all(err[:24] < 0.3)  # on track before the lift
    warnings = [(w.key, w.message) for w in pf.warnings if w.factor == "relocalisation"]
    if not relocalise:
        assert warnings == []
        assert np.all(np.abs(err[24:] - 12.0) < 0.5)
        return
    assert warnings[0][0] == 46 and "lost" in warnings[0][1]
    assert len(warnings) == 2 and "match the map again" in warnings[1][1]
    assert next(k for k in range(len(err)) if np.all(err[k:] < 0.3)) == 56
    respread = pf.diagnostics().per_keyframe["respread"]
    assert np.flatnonzero(respread).tolist() == [47, 50] and respread[47] == 300


def test_gravity_without_a_hull_is_switched_off_with_a_note(tmp_path, tiny_recording):
    """Without hull.yaml the world is the plate frame, whose z is not up: the filter's IMU
    gravity direction cannot be used, which the run says (it was dropped silently)."""
    rec = tmp_path / "rec"
    shutil.copytree(tiny_recording, rec, ignore=shutil.ignore_patterns("hull.yaml", "frames"))
    (rec / "frames").symlink_to(tiny_recording / "frames", target_is_directory=True)
    path = tmp_path / "pf.yaml"
    path.write_text(yaml.safe_dump({
        "name": "pf_plate", "dataset": {"recording": "rec"},
        "sources": {"sonar": False, "imu": True},
        "backend": {"name": "particle_filter", "particles": 50}}))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["--quiet", "run", str(path), "--out", str(out)],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    notes = json.loads((out / "run.json").read_text())["notes"]
    assert any("gravity direction is off for particle_filter" in n for n in notes), notes


def test_a_misspelt_robust_source_is_refused_at_start_up():
    """robust_sources names front-ends; a name that is none would gate nothing, silently."""
    good = ExperimentConfig.model_validate({
        "dataset": {"recording": "rec"},
        "backend": {"name": "particle_filter", "robust_sources": ["wheels", "sonar"]}})
    check_experiment(good)
    bad = good.model_copy(update={"backend": good.backend.model_copy(
        update={"robust_sources": ["whels"]})})
    with pytest.raises(HullSlamError, match=r"backend.robust_sources: 'whels' is not a source"):
        check_experiment(bad)
    several = ExperimentConfig.model_validate({
        "dataset": {"recording": "rec"},
        "backends": [{"name": "isam2"},
                     {"name": "particle_filter", "robust_sources": ["whels"]}]})
    with pytest.raises(HullSlamError, match=r"backends.1.robust_sources: 'whels'"):
        check_experiment(several)


def test_landmark_priors_are_map_landmarks():
    """LandmarkPrior (the a-priori map as constraints: issue 13's object source) places map
    landmarks like BackendContext.objects does: the lane start found with the sightings' ids;
    a prior for a landmark the filter already has changes nothing."""
    wTb, objects, per_key, _ = lane_scene(3.0, 0)
    priors = [LandmarkPrior(o.id, np.array([o.s_m, o.g_m, 0.0]), np.diag([4e-4, 4e-4, 1.0]))
              for o in objects]
    pf = make_backend(ParticleFilterConfig(particles=500),
                      BackendContext(rng=np.random.default_rng(0)))
    for k, cs in enumerate(per_key):
        pf.add(Keyframe(k, float(k)), (priors if k == 0 else []) + cs)
    assert pf.warnings == []
    est = pf.estimate()
    assert set(est.landmarks) == {o.id for o in objects}
    err = np.linalg.norm(est.wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)
    # Measured: 2.7 cm at the end, 4.6 cm at the start (the surviving lineage began at the
    # truth, 7 m from the prior's mean); landmarks within 3.3 cm of their priors.
    assert err[-1] < 0.05 and err[0] < 0.1
    for o in objects:  # sighted or not, each stays at its prior within a few sigma
        np.testing.assert_allclose(est.landmarks[o.id][:2], [o.s_m, o.g_m], atol=0.1)
    before = {i: p.copy() for i, p in est.landmarks.items()}
    pf.extend([LandmarkPrior(objects[0].id, np.array([0.0, 0.0, 0.0]), np.eye(3))])
    assert all(np.array_equal(before[i], p) for i, p in pf.estimate().landmarks.items())
