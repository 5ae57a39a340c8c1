"""iSAM2 back-end behaviour on simulated missions with known answers."""

import gtsam
import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.backend import BackendContext, make_backend
from hullslam.config.backend import Isam2Config, RobustConfig
from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.constraints import (
    DepthPrior,
    HullSurfacePrior,
    Keyframe,
    LandmarkObservation,
    LandmarkPrior,
    LoopClosure,
    Odometry,
    PosePrior,
)
from hullslam.frontend.imu import imu_segments
from hullslam.frontend.wheel_odometry import WheelModel, wheel_odometry
from hullslam.geometry.se3 import from_quat, inverse
from hullslam.sim.scenario import simulate_mission

TIGHT = np.diag([1e-8] * 6)


def mission_keyframes(path, overrides, every=10):
    cfg = load_config(ScenarioConfig, path, overrides)
    mission = simulate_mission(cfg)
    ship = mission.ship_poses()
    idx = np.arange(0, len(ship.t), every)
    return cfg, mission, ship.t[idx], from_quat(ship.position[idx], ship.quat[idx])


def noisy_sonar(wTb, sig, rng):
    out = []
    for k in range(1, len(wTb)):
        rel = inverse(wTb[k - 1]) @ wTb[k]
        out.append(Odometry(k - 1, k, rel @ gtsam.Pose3.Expmap(rng.normal(0, sig)).matrix(),
                            np.diag(sig ** 2), "sonar"))
    return out


def run(backend, t, per_key):
    for k in range(len(t)):
        backend.add(Keyframe(k, float(t[k])), per_key(k))
    return backend.estimate()


@pytest.fixture(scope="module")
def slip():
    """Port side, wheels slip to 15 % of their speed from 8 s to 60 s (thesis Table 7-7)."""
    return mission_keyframes("configs/scenarios/wheel_slip.yaml", [
        "mission.length_m=1.6",
        "events.slip=[{t_start_s: 8, t_end_s: 60, robot_speed_factor: 0.15}]"])


def test_robust_kernel_rejects_slipping_wheels(slip):
    cfg, mission, t, wTb = slip
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(cfg.robot, cfg.sensors.wheels))
    sonar = noisy_sonar(wTb, np.array([0.005] * 3 + [0.01] * 3), np.random.default_rng(0))

    def final_error(kernel, sources=("wheels", "sonar")):
        be = make_backend(Isam2Config(robust=RobustConfig(kernel=kernel)))
        est = run(be, t, lambda k: [PosePrior(0, wTb[0], TIGHT)] if k == 0 else
                  [c for c in (odo[k - 1], sonar[k - 1]) if c.source in sources])
        return float(np.linalg.norm(est.wTb[-1, :3, 3] - wTb[-1, :3, 3]))

    plain, cauchy, sonar_only = final_error("none"), final_error("cauchy"), \
        final_error("none", ("sonar",))
    travelled_by_wheels = sum(np.linalg.norm(o.b1Tb2[:3, 3]) for o in odo)
    true_distance = np.linalg.norm(wTb[-1, :3, 3] - wTb[0, :3, 3])
    assert travelled_by_wheels > 2.0 * true_distance  # the wheels do slip
    assert plain > 0.5 * (travelled_by_wheels - true_distance)  # Gaussian wheels: fooled
    # The wheel covariance has a 6 %/m floor for creep, so a slipping wheel is fewer sigmas
    # off than with white encoder noise alone and keeps a little more weight (measured 0.106).
    assert cauchy < 0.15 * plain
    assert cauchy < 2.0 * sonar_only + 0.05  # about as good as sonar alone


@pytest.mark.parametrize(("where", "g_m", "recovers"), [("side", 6.0, True),
                                                        ("bottom", 25.0, False)])
def test_gravity_makes_heading_observable_on_the_side_only(where, g_m, recovers):
    """Start with a heading 5 deg off (sigma 10 deg) and drive on wheels + IMU: on the vertical
    side gravity fixes the heading, on the flat bottom it cannot."""
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml", [
        "mission.length_m=2", f"mission.start.g_m={g_m}"], every=10)
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(cfg.robot, cfg.sensors.wheels))
    imu = imu_segments(mission.imu, t)
    wrong = wTb[0] @ gtsam.Pose3(gtsam.Rot3.Rz(np.deg2rad(5.0)), np.zeros(3)).matrix()
    prior_cov = np.diag([np.deg2rad(10.0) ** 2] * 3 + [1e-4] * 3)
    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull))
    est = run(be, t, lambda k: ([PosePrior(0, wrong, prior_cov)] if k == 0 else
                                [odo[k - 1], imu[k - 1]]) + [HullSurfacePrior(k, 0.005, 0.01)])
    err = inverse(wTb[-1]) @ est.wTb[-1]
    heading_err_deg = abs(np.rad2deg(np.arctan2(err[1, 0], err[0, 0])))
    sigma_deg = np.rad2deg(np.sqrt(be.marginal_covariance(len(t) - 1)[2, 2]))
    if recovers:
        assert heading_err_deg < 0.5 and sigma_deg < 1.0
    else:
        assert heading_err_deg > 4.0 and sigma_deg > 5.0


def test_depth_and_hull_priors_pull_a_biased_start_onto_the_hull():
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml",
                                             ["mission.length_m=1"], every=10)
    lever = np.array([0.0, 0.0, 0.15])
    rng = np.random.default_rng(1)
    # Start prior 0.3 m off the hull along the normal and 0.2 m too shallow, loosely held.
    off = wTb[0].copy()
    off[:3, 3] += 0.3 * off[:3, 2] + np.array([0.0, 0.0, 0.2])
    loose = np.diag([1e-4] * 3 + [1.0] * 3)
    sonar = noisy_sonar(wTb, np.array([1e-3] * 3 + [2e-3] * 3), rng)

    def depth(k):
        return -(wTb[k] @ np.append(lever, 1.0))[2]

    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull))
    est = run(be, t, lambda k: ([PosePrior(0, off, loose)] if k == 0 else [sonar[k - 1]])
              + [DepthPrior(k, depth(k), 0.01, lever), HullSurfacePrior(k, 0.005, 0.01)])
    np.testing.assert_allclose(est.wTb[:, :3, 3], wTb[:, :3, 3], atol=0.03)


def test_custom_factors_see_the_linearisation_point_not_copies(monkeypatch):
    """pybind11 copies a Values that no Python object wraps into every CustomFactor callback
    (O(variables) per evaluation, the update time then grows with the mission); the back-end
    holds iSAM2's linearisation point, so every evaluation gets that one object."""
    from hullslam.backend import factors

    seen = []  # kept alive, so copies could not share an id
    read = factors._pose
    monkeypatch.setattr(factors, "_pose", lambda values, key: (seen.append(values),
                                                                read(values, key))[1])
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml",
                                             ["mission.length_m=1"], every=10)
    sonar = noisy_sonar(wTb, np.array([1e-3] * 3 + [2e-3] * 3), np.random.default_rng(1))
    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull))
    run(be, t, lambda k: ([PosePrior(0, wTb[0], np.diag([1e-4] * 6))] if k == 0 else
                          [sonar[k - 1]]) + [HullSurfacePrior(k, 0.005, 0.01)])
    assert len(seen) > len(t) and len({id(v) for v in seen}) == 1


def test_batch_lm_and_incremental_agree():
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/turn_56deg.yaml",
                                             ["mission.lead_in_m=0.5", "mission.lead_out_m=0.5"])
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(cfg.robot, cfg.sensors.wheels))
    imu = imu_segments(mission.imu, t)
    sonar = noisy_sonar(wTb, np.array([0.002] * 3 + [0.005] * 3), np.random.default_rng(2))
    ests = {}
    for batch in (False, True):
        be = make_backend(Isam2Config(batch=batch), BackendContext(hull=mission.hull))
        ests[batch] = run(be, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else
                                            [odo[k - 1], imu[k - 1], sonar[k - 1]])
                          + [HullSurfacePrior(k, 0.005, 0.01)])
    # The newest pose has had two iSAM2 iterations only (robust wheels re-weighting): mm.
    np.testing.assert_allclose(ests[False].wTb[:-1], ests[True].wTb[:-1], atol=1e-3)
    np.testing.assert_allclose(ests[False].wTb, ests[True].wTb, atol=5e-3)


def test_landmarks_and_loop_closures():
    """A noisy sonar chain, an anode seen from every keyframe and a wrong loop closure: the
    landmark lands where it is, the outlier closure is shrugged off by its robust kernel."""
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml",
                                             ["mission.length_m=2"], every=10)
    bTs = gtsam.Pose3(gtsam.Rot3.Ry(np.deg2rad(10.0)), np.array([1.141, 0.0, 0.306])).matrix()
    w_l = wTb[len(t) // 2][:3, 3] + np.array([2.5, 0.0, 0.0]) + 0.0 * wTb[0][:3, 2]
    rng = np.random.default_rng(4)
    sonar = noisy_sonar(wTb, np.array([0.002] * 3 + [0.01] * 3), rng)
    obs_cov = np.diag([np.deg2rad(0.5) ** 2, 0.02 ** 2])

    def observe(k):
        p_s = (inverse(wTb[k] @ bTs) @ np.append(w_l, 1.0))[:3]
        b = np.arctan2(p_s[1], p_s[0]) + rng.normal(0, np.deg2rad(0.5))
        return LandmarkObservation(k, "anode_q1", b, np.linalg.norm(p_s) + rng.normal(0, 0.02),
                                   obs_cov)

    bogus = gtsam.Pose3(gtsam.Rot3(), np.array([1.0, 0.5, 0.0])).matrix()
    last = len(t) - 1
    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull, bTs=bTs))
    est = run(be, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else [sonar[k - 1]])
              + [observe(k), HullSurfacePrior(k, 0.005, 0.01)]
              + ([LoopClosure(0, last, bogus, np.diag([0.005 ** 2] * 3 + [0.01 ** 2] * 3), 0.9)]
                 if k == last else []))
    # Elevation from many views and the hull prior: within a few cm of the true object.
    assert np.linalg.norm(est.landmarks["anode_q1"] - w_l) < 0.15
    assert np.linalg.norm(est.wTb[-1, :3, 3] - wTb[-1, :3, 3]) < 0.1

    # A correct closure of the same pair tightens the end pose.
    true_rel = inverse(wTb[0]) @ wTb[last]
    good = make_backend(Isam2Config())
    run(good, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else [sonar[k - 1]])
        + ([LoopClosure(0, last, true_rel, np.diag([0.005 ** 2] * 3 + [0.01 ** 2] * 3), 0.9)]
           if k == last else []))
    open_ = make_backend(Isam2Config())
    run(open_, t, lambda k: [PosePrior(0, wTb[0], TIGHT)] if k == 0 else [sonar[k - 1]])
    assert np.trace(good.marginal_covariance(last)) < 0.5 * np.trace(
        open_.marginal_covariance(last))


def test_a_landmark_prior_from_the_map_pulls_a_drifted_pose_back():
    """A sonar chain biased 1 cm sideways per keyframe; an a-priori object (its map point
    with 1 cm sigma) seen at the last keyframe from the true pose: added with extend, the
    prior and the exact bearing-range bring the last pose's sideways error down."""
    cfg, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml",
                                             ["mission.length_m=2"], every=10)
    bTs = gtsam.Pose3(gtsam.Rot3.Ry(np.deg2rad(10.0)), np.array([1.141, 0.0, 0.306])).matrix()
    last = len(t) - 1
    w_l = (wTb[last] @ np.array([4.0, 0.8, 0.0, 1.0]))[:3]  # on the plate, 4 m ahead
    cov = np.diag([1e-6] * 3 + [1e-4] * 3)
    bias = gtsam.Pose3(gtsam.Rot3(), np.array([0.0, 0.01, 0.0])).matrix()
    sonar = [Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k] @ bias, cov, "sonar")
             for k in range(1, len(t))]
    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull, bTs=bTs))
    run(be, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else [sonar[k - 1]])
        + [HullSurfacePrior(k, 0.005, 0.01)])
    before = inverse(wTb[last]) @ be.estimate().wTb[last]
    p_s = (inverse(wTb[last] @ bTs) @ np.append(w_l, 1.0))[:3]
    be.extend([LandmarkPrior("grating_1", w_l, np.eye(3) * 0.01 ** 2),
               LandmarkObservation(last, "grating_1", float(np.arctan2(p_s[1], p_s[0])),
                                   float(np.linalg.norm(p_s)),
                                   np.diag([np.deg2rad(0.2) ** 2, 0.005 ** 2]))])
    est = be.estimate()
    after = inverse(wTb[last]) @ est.wTb[last]
    assert abs(before[1, 3]) > 0.1
    # One point fixes two of the three planar errors; the chain's yaw (rotation about the
    # object) keeps a few cm of the sideways one.
    assert abs(after[1, 3]) < 0.4 * abs(before[1, 3])
    np.testing.assert_allclose(est.landmarks["grating_1"], w_l, atol=0.02)
    assert be.warnings == []


def test_g2o_export_and_a_keyframe_without_pose_constraints(tmp_path):
    _, mission, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml",
                                           ["mission.length_m=1"], every=10)
    cov = np.diag([1e-6] * 3 + [1e-4] * 3)
    be = make_backend(Isam2Config(), BackendContext(hull=mission.hull))
    est = run(be, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else
                                [HullSurfacePrior(k, 0.01, 0.01)] if k == 2 else
                                [Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k], cov, "sonar")]))
    assert [w.key for w in be.warnings] == [2]
    assert "no usable pose prior" in be.warnings[0].message
    assert est.keys.tolist() == list(range(len(t))) and np.isfinite(est.wTb).all()
    np.testing.assert_allclose(est.wTb[:2], wTb[:2], atol=1e-6)
    path = tmp_path / "graph.g2o"
    be.write_g2o(path)
    graph, values = gtsam.readG2o(str(path), True)
    assert values.size() == len(t)
    n_between = sum(1 for line in path.read_text().splitlines() if line.startswith("EDGE_SE3"))
    assert n_between == len(t) - 2  # every odometry edge but the missing one


def test_depth_offset_is_estimated_from_a_known_start():
    """Depth readings = true depth + 0.12 m offset + 0.03 m white noise, a known start pose and
    noisy sonar odometry down the side: the offset state recovers the 0.12 m, and the depths
    are better than with the offset folded into a white sigma (the behaviour before)."""
    _, _, t, wTb = mission_keyframes("configs/scenarios/quickstart.yaml", [
        "mission.length_m=4", "mission.start.yaw_deg=60"], every=10)
    lever = np.array([0.1, 0.0, 0.15])
    rng = np.random.default_rng(5)
    offset, white = 0.12, 0.03
    depth = [-(T @ np.append(lever, 1.0))[2] + offset + rng.normal(0.0, white) for T in wTb]
    sonar = noisy_sonar(wTb, np.array([0.003] * 3 + [0.02] * 3), rng)

    def run_with(estimate, sigma):
        be = make_backend(Isam2Config(depth_bias={"estimate": estimate}))
        est = run(be, t, lambda k: ([PosePrior(0, wTb[0], TIGHT)] if k == 0 else [sonar[k - 1]])
                  + [DepthPrior(k, depth[k], sigma, lever)])
        return be, np.abs(est.wTb[:, 2, 3] - wTb[:, 2, 3]).mean()

    be, err_with = run_with(True, white)
    folded, err_folded = run_with(False, float(np.hypot(white, 0.08)))
    assert be.depth_bias_m == pytest.approx(offset, abs=0.04)
    assert folded.depth_bias_m is None
    assert err_with < 0.5 * err_folded


class _FailingRelinearisation:
    """An ISAM2 whose first update of one keyframe goes in and whose extra update then fails,
    as gtsam's IndeterminantLinearSystemException does when relinearising."""

    def __init__(self, isam):
        self._isam, self.failed = isam, False

    def update(self, *args):
        if not args and not self.failed:
            self.failed = True
            raise RuntimeError("Indeterminant linear system detected while working near x2")
        return self._isam.update(*args)

    def __getattr__(self, name):
        return getattr(self._isam, name)


def test_a_failed_update_after_the_keyframe_went_in_rolls_it_back_and_keeps_it_by_a_prior():
    """The keyframe's variables are already in iSAM2 when its second update fails: the
    rebuild leaves them out, so the weak-prior fallback can insert the keyframe again (it
    raised "key already exists" before)."""
    wTb = [np.eye(4) for _ in range(4)]
    for k in range(4):
        wTb[k][0, 3] = 0.1 * k
    cov = np.diag([1e-6] * 3 + [1e-4] * 3)
    be = make_backend(Isam2Config(updates_per_keyframe=2), BackendContext())
    for k in range(4):
        if k == 2:
            be._isam = _FailingRelinearisation(be._isam)
        be.add(Keyframe(k, float(k)), [PosePrior(0, wTb[0], TIGHT)] if k == 0 else
               [Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k], cov, "sonar")])
    assert [w.key for w in be.warnings] == [2]
    assert "update failed" in be.warnings[0].message
    est = be.estimate()
    assert est.keys.tolist() == [0, 1, 2, 3]
    np.testing.assert_allclose(est.wTb[1], wTb[1], atol=1e-3)


class _Indeterminate:
    """An ISAM2 whose every update raises gtsam's indeterminate-system error."""

    def __init__(self, isam):
        self._isam = isam

    def update(self, *args):
        raise RuntimeError("\nIndeterminate linear system detected while working near x2")

    def __getattr__(self, name):
        return getattr(self._isam, name)


def test_a_failed_rebuild_stops_the_run_with_one_line_naming_the_keyframe(monkeypatch):
    """When the rebuild from the accepted factors fails as well (the relocalisation study's
    wide prior did), the run stops with a HullSlamError saying which keyframe and both
    failures, not gtsam's RuntimeError and its traceback."""
    cov = np.diag([1e-6] * 3 + [1e-4] * 3)
    be = make_backend(Isam2Config(), BackendContext())
    step = np.eye(4)
    step[0, 3] = 0.1
    be.add(Keyframe(0, 0.0), [PosePrior(0, np.eye(4), TIGHT)])
    be.add(Keyframe(1, 1.0), [Odometry(0, 1, step, cov, "sonar")])
    fresh = be._new_isam
    be._isam = _Indeterminate(be._isam)
    monkeypatch.setattr(be, "_new_isam", lambda: _Indeterminate(fresh()))
    with pytest.raises(HullSlamError, match=r"keyframe 2's update failed \(Indeterminate "
                       r"linear system .*x2\), and rebuilding .* failed too \(Indeterminate"):
        be.add(Keyframe(2, 2.0), [Odometry(1, 2, step, cov, "sonar")])
