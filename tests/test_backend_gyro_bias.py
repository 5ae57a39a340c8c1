"""The gyro-bias state of the iSAM2 back-end: the factor's Jacobians, the reduction to the
bias-free gyro factor, and on simulated missions with a known gyro bias: recovered on the
vertical side, not invented without information, carried from the side to the bottom."""

import dataclasses

import gtsam
import numpy as np
from test_backend_factors import EPS, numerical  # central differences on Pose3's retraction

from hullslam.backend import BackendContext, factors
from hullslam.backend.imu import preintegrate_rotation
from hullslam.backend.isam2 import G, Isam2Backend
from hullslam.config.backend import Isam2Config
from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.constraints import HullSurfacePrior, ImuSegment, Keyframe, PosePrior
from hullslam.frontend.imu import imu_segments
from hullslam.frontend.wheel_odometry import WheelModel, wheel_odometry
from hullslam.geometry.se3 import from_quat
from hullslam.sim.scenario import simulate_mission


def rotation(rotvec) -> np.ndarray:
    return gtsam.Rot3.Expmap(np.asarray(rotvec, dtype=float)).matrix()


def test_gyro_bias_rotation_jacobians_and_reduction_to_the_plain_factor():
    rng = np.random.default_rng(5)
    T1 = gtsam.Pose3.Expmap(rng.normal(size=6)).matrix()
    T2 = T1 @ gtsam.Pose3.Expmap(np.array([0.05, -0.02, 0.3, 0.2, 0.01, 0.0])).matrix()
    meas = rotation([0.04, -0.03, 0.28])
    jac = -1.5 * np.eye(3) + 0.1 * rng.normal(size=(3, 3))
    b = np.array([2e-4, -1e-4, 3e-4])

    def err(P1, P2, bias):
        return factors.gyro_bias_rotation_error(gtsam.Rot3(P1[:3, :3]), gtsam.Rot3(P2[:3, :3]),
                                                gtsam.Rot3(meas), jac, bias)

    e, J1, J2, Jb = err(T1, T2, b)
    np.testing.assert_allclose(J1, numerical(lambda P: err(P, T2, b)[0], T1), atol=1e-8)
    np.testing.assert_allclose(J2, numerical(lambda P: err(T1, P, b)[0], T2), atol=1e-8)
    num_b = np.column_stack([(err(T1, T2, b + d)[0] - err(T1, T2, b - d)[0]) / (2 * EPS)
                             for d in np.eye(3) * EPS])
    np.testing.assert_allclose(Jb, num_b, atol=1e-8)
    # At b = 0 it is the plain gyro factor's residual and pose Jacobians.
    plain = factors.rotation_between_error(T1, T2, meas)
    for a, c in zip(err(T1, T2, np.zeros(3))[:3], plain, strict=True):
        np.testing.assert_allclose(a, c, atol=1e-12)


def test_the_wrapper_evaluates_the_error_and_a_known_bias_explains_the_gyro():
    """A gyro that reads rate + b integrates to a rotation that the factor, given b, matches."""
    t = np.linspace(0.0, 1.0, 101)
    rate = np.array([0.05, -0.1, 0.2])
    b = np.deg2rad(np.array([30.0, -20.0, 40.0])) / 3600.0
    seg = ImuSegment(0, 1, t, np.tile(rate + b, (len(t), 1)), np.tile([0.0, 0.0, 9.8], (101, 1)))
    pre = preintegrate_rotation(seg, 0.01, 0.0)
    T1 = np.eye(4)
    T2 = np.eye(4)
    T2[:3, :3] = rotation(rate * 1.0)  # the true motion
    f = factors.gyro_bias_rotation_factor(1, 2, 3, pre.b1Rb2, pre.d_rot_d_bias, pre.cov)
    values = gtsam.Values()
    values.insert(1, gtsam.Pose3(T1))
    values.insert(2, gtsam.Pose3(T2))
    values.insert(3, b)
    np.testing.assert_allclose(f.unwhitenedError(values), factors.gyro_bias_rotation_error(
        gtsam.Rot3(), gtsam.Rot3(T2[:3, :3]), gtsam.Rot3(pre.b1Rb2), pre.d_rot_d_bias, b)[0],
        atol=1e-15)
    assert np.linalg.norm(f.unwhitenedError(values)) < 1e-9  # the bias is explained
    assert np.linalg.norm(factors.rotation_between_error(T1, T2, pre.b1Rb2)[0]) > 5e-5
    # The Jacobians reach GTSAM in key order (x1, x2, b): unit noise leaves them unwhitened.
    unit = factors.gyro_bias_rotation_factor(1, 2, 3, pre.b1Rb2, pre.d_rot_d_bias, np.eye(3))
    values.update(2, gtsam.Pose3(T2 @ gtsam.Pose3.Expmap(np.full(6, 0.01)).matrix()))
    _, J1, J2, Jb = factors.gyro_bias_rotation_error(
        gtsam.Rot3(), values.atPose3(2).rotation(), gtsam.Rot3(pre.b1Rb2), pre.d_rot_d_bias, b)
    np.testing.assert_allclose(unit.linearize(values).jacobian()[0], np.hstack([J1, J2, Jb]),
                               atol=1e-12)


# --- simulated missions with a known constant gyro bias ----------------------------------------
DEG_H = np.deg2rad(1.0) / 3600.0  # 1 deg/h in rad/s
BIAS_DEG_H = np.array([20.0, -15.0, 40.0])  # body x, y, z; 40 deg/h about the hull normal
CONSTANT = Isam2Config(imu={"gyro_bias_state": {  # one b per mission
    "estimate": True, "random_walk_deg_h_per_sqrt_s": 0.0, "residual_deg_h": 29.0}})


def simulated(g_min_m: float, g_max_m: float, bias_deg_h: np.ndarray, lane_m: float = 10.0):
    """A lawn-mower of lanes along the ship from girth g_min_m to g_max_m (heading_side.yaml's
    robot and sensors, a keyframe every 2 s), its gyro with no bias of its own plus the
    constant ``bias_deg_h`` (3,): times (K,), true poses (K, 4, 4), girths (K,) and the
    constraints of each keyframe (wheels + IMU + hull prior, the start known)."""
    cfg = load_config(ScenarioConfig, "configs/scenarios/heading_side.yaml", [
        "mission.area.s_min_m=100", f"mission.area.s_max_m={100.0 + lane_m}",
        f"mission.area.g_min_m={g_min_m}", f"mission.area.g_max_m={g_max_m}",
        f"mission.start.g_m={g_min_m}", "sonar.rate_hz=0.5",
        "sensors.imu.gyro_bias_stability_deg_h=0"])
    mission = simulate_mission(cfg)
    imu = dataclasses.replace(mission.imu, gyro=mission.imu.gyro + bias_deg_h * DEG_H)
    ship = mission.ship_poses()
    t, wTb = ship.t, from_quat(ship.position, ship.quat)
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(cfg.robot, cfg.sensors.wheels))
    segments = imu_segments(imu, t)
    per_key = [([PosePrior(0, wTb[0], np.diag([1e-8] * 6))] if k == 0 else
                [odo[k - 1], segments[k - 1]]) + [HullSurfacePrior(k, 0.005, 0.01)]
               for k in range(len(t))]
    return t, wTb, mission.frame_motion.g, per_key, mission.hull


def fuse(config: Isam2Config, mission) -> tuple[Isam2Backend, np.ndarray]:
    """Run the back-end over a ``simulated`` mission: it and the heading error (K,) in deg."""
    t, wTb, _, per_key, hull = mission
    be = Isam2Backend(config, BackendContext(hull=hull))
    for k, cs in enumerate(per_key):
        be.add(Keyframe(k, float(t[k])), cs)
    est = be.estimate().wTb
    err = np.einsum("nji,njk->nik", wTb[:, :3, :3], est[:, :3, :3])
    return be, np.rad2deg(np.arctan2(err[:, 1, 0], err[:, 0, 0]))


def test_the_bias_about_the_hull_normal_is_recovered_on_the_vertical_side():
    """On the side gravity observes the rotation about the hull normal (body z): in 5 min a
    40 deg/h body-z bias is recovered (measured 36.9 deg/h, marginal sigma 6.5), and a gyro
    without bias is not given one (measured -1.5). The heading stays within 0.2 deg."""
    for true in (BIAS_DEG_H, np.zeros(3)):
        be, head = fuse(CONSTANT, simulated(3.0, 7.0, true))
        keys, b = be.gyro_bias()
        assert keys.tolist() == [1]  # one constant, made with the first ImuSegment
        assert abs(b[0, 2] / DEG_H - true[2]) < 10.0
        assert np.all(np.abs(head) < 0.5)


def test_on_the_bottom_the_bias_about_the_vertical_is_not_invented():
    """On the flat bottom body z is vertical: gravity says nothing about the rotation about it,
    and the body-z bias stays near the prior's mean 0 whatever it is (measured 1.5 deg/h for a
    true 0, 7.5 for a true 40; marginal sigma 31 of the prior's 34)."""
    for true in (BIAS_DEG_H, np.zeros(3)):
        be, _ = fuse(CONSTANT, simulated(20.0, 22.0, true))
        _, b = be.gyro_bias()
        assert abs(b[0, 2] / DEG_H) < 0.5 * BIAS_DEG_H[2]


def test_the_bias_learned_on_the_side_keeps_the_heading_on_the_bottom():
    """Side (girth 7-10 m) -> bilge -> bottom (13.1-14.5 m), 9 min: without the state the
    heading on the bottom drifts with the 40 deg/h body-z bias (measured mean |error| 0.96 deg
    there); with one constant bias learned on the side (37.7 deg/h) it is 0.05 deg."""
    mission = simulated(7.0, 14.5, BIAS_DEG_H)
    bottom = mission[2] > 13.2
    assert bottom.sum() > 50
    _, plain = fuse(Isam2Config(), mission)
    be, with_state = fuse(CONSTANT, mission)
    assert np.abs(plain[bottom]).mean() > 0.6  # the drift is there to remove
    assert np.abs(with_state[bottom]).mean() < 0.2 * np.abs(plain[bottom]).mean()
    assert abs(be.gyro_bias()[1][0, 2] / DEG_H - BIAS_DEG_H[2]) < 8.0


def test_batch_lm_uses_the_same_factors():
    mission = simulated(3.0, 5.0, BIAS_DEG_H, lane_m=6.0)
    inc, _ = fuse(CONSTANT, mission)
    batch, _ = fuse(CONSTANT.model_copy(update={"batch": True}), mission)
    np.testing.assert_allclose(batch.gyro_bias()[1], inc.gyro_bias()[1], atol=0.5 * DEG_H)
    np.testing.assert_allclose(batch.estimate().wTb, inc.estimate().wTb, atol=5e-3)


class FailingUpdate:
    """Stands in for the back-end's ISAM2 until the rollback replaces it: update() fails like
    an indeterminant system, everything else is the real ISAM2's."""

    def __init__(self, isam: gtsam.ISAM2) -> None:
        self.isam = isam

    def update(self, *args):
        raise RuntimeError("Indeterminant linear system detected (test)")

    def __getattr__(self, name: str):
        return getattr(self.isam, name)


def test_a_rolled_back_keyframe_leaves_no_bias_state():
    """A keyframe whose update fails is kept by a weak prior without its factors: its bias
    state must not stay behind, and the next keyframe's state walks from the one before."""
    t, wTb, _, per_key, hull = simulated(3.0, 5.0, np.zeros(3), lane_m=6.0)
    walk = {"estimate": True, "random_walk_deg_h_per_sqrt_s": 4.1, "residual_deg_h": 0.0}
    be = Isam2Backend(Isam2Config(imu={"gyro_bias_state": walk}), BackendContext(hull=hull))
    for k in range(8):
        if k == 5:
            be._isam = FailingUpdate(be._isam)
        be.add(Keyframe(k, float(t[k])), per_key[k])
    assert any("update failed" in w.message for w in be.warnings if w.key == 5)
    keys, b = be.gyro_bias()
    assert keys.tolist() == [1, 2, 3, 4, 6, 7]
    graph_keys = set(be.graph.keyVector())
    assert G(5) not in graph_keys and {G(k) for k in keys} <= graph_keys
    walks = [f for f in (be.graph.at(i) for i in range(be.graph.size()))
             if isinstance(f, gtsam.BetweenFactorVector) and f.keys()[1] == G(6)]
    assert [list(f.keys()) for f in walks] == [[G(4), G(6)]]
    assert np.all(np.abs(b) < 100.0 * DEG_H)
