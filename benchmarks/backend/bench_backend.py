"""Back-end benchmarks: iSAM2 on GTSAM's shipped graphs vs batch LM, and iSAM2 update time per
keyframe on a simulated hull mission. Run:  python benchmarks/backend/bench_backend.py [--poses N]
"""

from __future__ import annotations

import argparse
import time

import gtsam
import numpy as np

from hullslam.backend import make_backend
from hullslam.config.backend import Isam2Config
from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.constraints import HullSurfacePrior, Keyframe, Odometry, PosePrior
from hullslam.frontend.imu import imu_segments
from hullslam.frontend.wheel_odometry import WheelModel, wheel_odometry
from hullslam.geometry.se3 import from_quat, inverse
from hullslam.sim.scenario import simulate_mission


def isam_params(cfg: Isam2Config) -> gtsam.ISAM2Params:
    p = gtsam.ISAM2Params()
    p.setRelinearizeThreshold(cfg.relinearize_threshold)
    p.relinearizeSkip = cfg.relinearize_skip
    p.setFactorization(cfg.factorization)
    return p


def stats(times_s: list[float]) -> str:
    ms = np.asarray(times_s) * 1e3
    return (f"median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms, "
            f"max {ms.max():.2f} ms over {len(ms)} updates")


def lm(graph: gtsam.NonlinearFactorGraph, initial: gtsam.Values) -> gtsam.Values:
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(200)
    params.setRelativeErrorTol(1e-10)
    return gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()


def incremental_pose2(edges: list[tuple[int, int, gtsam.Pose2, gtsam.noiseModel.Base]],
                      n_poses: int, cfg: Isam2Config):
    """Feed a Pose2 graph to iSAM2 pose by pose (factors ending at each pose), then LM."""
    isam = gtsam.ISAM2(isam_params(cfg))
    by_end: dict[int, list] = {}
    for e in edges:
        if max(e[0], e[1]) < n_poses:
            by_end.setdefault(max(e[0], e[1]), []).append(e)
    graph, initial, times = gtsam.NonlinearFactorGraph(), gtsam.Values(), []
    current = gtsam.Values()
    for k in range(n_poses):
        new, vals = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if k == 0:
            new.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(), gtsam.noiseModel.Diagonal.Sigmas(
                np.full(3, 1e-4))))
            guess = gtsam.Pose2()
        else:
            i, j, z, _ = next(e for e in by_end[k] if min(e[0], e[1]) < k)
            guess = (current.atPose2(i).compose(z) if j == k
                     else current.atPose2(j).compose(z.inverse()))
        for i, j, z, noise in by_end.get(k, []):
            new.add(gtsam.BetweenFactorPose2(i, j, z, noise))
        vals.insert(k, guess)
        start = time.perf_counter()
        isam.update(new, vals)
        for _ in range(cfg.updates_per_keyframe - 1):
            isam.update()
        current = isam.calculateEstimate()
        times.append(time.perf_counter() - start)
        graph.push_back(new)
        initial.insert(vals)
    return current, lm(graph, initial), graph, times


def diff_pose2(a: gtsam.Values, b: gtsam.Values, n: int) -> tuple[float, float]:
    dt = [np.linalg.norm(a.atPose2(k).translation() - b.atPose2(k).translation())
          for k in range(n)]
    dr = [abs(gtsam.Rot2(a.atPose2(k).theta() - b.atPose2(k).theta()).theta()) for k in range(n)]
    return float(np.max(dt)), float(np.max(dr))


def w10000(n_poses: int, cfg: Isam2Config) -> None:
    graph, values = gtsam.load2D(gtsam.findExampleDataFile("w10000.graph"))
    edges = []
    for i in range(graph.size()):
        f = graph.at(i)
        if isinstance(f, gtsam.BetweenFactorPose2):
            edges.append((f.keys()[0], f.keys()[1], f.measured(), f.noiseModel()))
    n = min(n_poses, values.size())
    est, ref, g, times = incremental_pose2(edges, n, cfg)
    dt, dr = diff_pose2(est, ref, n)
    print(f"w10000 ({n} poses, {len(edges)} edges in file): iSAM2 vs LM max |dt| {dt:.2e} m, "
          f"max |dtheta| {dr:.2e} rad; chi2 iSAM2 {g.error(est):.3f}, LM {g.error(ref):.3f}")
    print(f"  iSAM2 update: {stats(times)}")


def city10000(n_poses: int, cfg: Isam2Config) -> None:
    """The first (unambiguous) measurement of each line, noise as in GTSAM's City10000 example
    (sigmas 1/30 m, 1/30 m, 1/100 rad), compared with the shipped ISAM2_GT_city10000.txt."""
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1 / 30, 1 / 30, 1 / 100]))
    edges = []
    for line in open(gtsam.findExampleDataFile("T1_city10000_04.txt")):
        p = line.split()
        i, j = int(p[1]), int(p[3])
        x, y, th = map(float, p[6:9])
        edges.append((i, j, gtsam.Pose2(x, y, th), noise))
    gt = np.loadtxt(gtsam.findExampleDataFile("ISAM2_GT_city10000.txt"))
    n = min(n_poses, len(gt))
    est, ref, g, times = incremental_pose2(edges, n, cfg)
    dt, dr = diff_pose2(est, ref, n)
    mine = np.array([[est.atPose2(k).x(), est.atPose2(k).y()] for k in range(n)])
    vs_gt = np.linalg.norm(mine - gt[:n, :2], axis=1)
    print(f"city10000 ({n} poses): iSAM2 vs LM max |dt| {dt:.2e} m, max |dtheta| {dr:.2e} rad; "
          f"vs shipped ISAM2_GT: median {np.median(vs_gt):.2e} m, max {vs_gt.max():.2e} m")
    print(f"  iSAM2 update: {stats(times)}")


def hull_mission(cfg: Isam2Config) -> None:
    """Lawnmower mission (1 s keyframes): wheels + IMU + noisy sonar + hull prior."""
    scen = load_config(ScenarioConfig, "configs/scenarios/lawnmower_1km.yaml",
                       ["mission.area.s_max_m=110"])
    mission = simulate_mission(scen)
    ship = mission.ship_poses()
    idx = np.arange(0, len(ship.t), 10)
    t, wTb = ship.t[idx], from_quat(ship.position[idx], ship.quat[idx])
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(scen.robot,
                                                                   scen.sensors.wheels))
    imu = imu_segments(mission.imu, t)
    rng = np.random.default_rng(0)
    sig = np.array([0.002] * 3 + [0.01] * 3)
    be = make_backend(cfg, hull=mission.hull)
    start = time.perf_counter()
    for k in range(len(t)):
        if k == 0:
            cs = [PosePrior(0, wTb[0], np.diag([1e-8] * 6))]
        else:
            rel = inverse(wTb[k - 1]) @ wTb[k] @ gtsam.Pose3.Expmap(rng.normal(0, sig)).matrix()
            cs = [odo[k - 1], imu[k - 1], Odometry(k - 1, k, rel, np.diag(sig ** 2), "sonar")]
        be.add(Keyframe(k, float(t[k])), cs + [HullSurfacePrior(k, 0.005, 0.01)])
    wall = time.perf_counter() - start
    err = np.linalg.norm(be.estimate().wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)
    print(f"hull lawnmower ({len(t)} keyframes, {mission.motion.distance[-1]:.0f} m, "
          f"{wall:.1f} s wall): final position error {err[-1]:.3f} m")
    print(f"  iSAM2 add(): {stats(be.update_times_s)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=10000)
    args = ap.parse_args()
    cfg = Isam2Config()
    hull_mission(cfg)
    city10000(args.poses, cfg)
    w10000(args.poses, cfg)


if __name__ == "__main__":
    main()
