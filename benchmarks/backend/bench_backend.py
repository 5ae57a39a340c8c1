"""Back-end benchmarks: iSAM2 update time per keyframe on a simulated hull mission, and iSAM2 vs
batch LM (and the shipped ground truth) on GTSAM's City10000 and w10000, all through
``Isam2Backend.add``. Commands and recorded results: benchmarks/backend/README.md.

    python benchmarks/backend/bench_backend.py hull [--s-max 160] [--no-lm] [--extra-updates N]
        [--set field=value ...]
    python benchmarks/backend/bench_backend.py city10000|w10000 [--poses N] [--set ...]

``--set`` overrides Isam2Config fields (e.g. ``--set relinearize_threshold=1e-4``). Times are
per ``add()`` call (constraint checks, factor construction, iSAM2 update): wall clock and the
process CPU time, which is what to compare when the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gtsam
import numpy as np

from hullslam.backend import BackendContext, gtsam_datasets, make_backend
from hullslam.config.backend import Isam2Config, RobustConfig
from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.constraints import HullSurfacePrior, Keyframe, Odometry, PosePrior
from hullslam.frontend.imu import imu_segments
from hullslam.frontend.wheel_odometry import WheelModel, wheel_odometry
from hullslam.geometry.se3 import from_quat, inverse
from hullslam.sim.scenario import simulate_mission


def stats(times_s: np.ndarray) -> str:
    ms = np.asarray(times_s) * 1e3
    return (f"median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms, "
            f"max {ms.max():.1f} ms over {len(ms)}")


def feed(backend, per_key: list[list], t: np.ndarray, every: int = 0
         ) -> tuple[np.ndarray, np.ndarray]:
    """Add every keyframe; wall and CPU seconds of each add(). every: print the CPU time of
    the last ``every`` adds as they go (0: quiet)."""
    wall, cpu = np.empty(len(per_key)), np.empty(len(per_key))
    for k, cs in enumerate(per_key):
        w0, c0 = time.perf_counter(), time.process_time()
        backend.add(Keyframe(k, float(t[k])), cs)
        wall[k], cpu[k] = time.perf_counter() - w0, time.process_time() - c0
        if every and (k + 1) % every == 0:
            work = np.array(backend.update_work[-every:], dtype=float).reshape(-1, 2)
            print(f"    keyframes {k + 1 - every}-{k}: CPU {stats(cpu[k + 1 - every:k + 1])}; "
                  f"per add: relinearised {work[:, 0].mean():.1f}, re-eliminated "
                  f"{work[:, 1].mean():.1f} variables", flush=True)
    return wall, cpu


def pose_diff(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pose translation (m) and rotation (rad) differences of (K, 4, 4) poses."""
    dt = np.linalg.norm(a[:, :3, 3] - b[:, :3, 3], axis=1)
    dr = np.array([np.linalg.norm(gtsam.Rot3.Logmap(gtsam.Rot3(x[:3, :3].T @ y[:3, :3])))
                   for x, y in zip(a, b, strict=True)])
    return dt, dr


def hull_stream(s_max_m: float):
    """lawnmower_1km up to s_max_m (160 m: the full 1.1 km), 1 s keyframes: the constraints
    per keyframe (wheels + IMU (gyro + gravity) + sonar (truth + noise 2 mrad / 1 cm) + hull
    prior), their times (K,), the true poses (K, 4, 4), their girth (K,) m and the mission."""
    scen = load_config(ScenarioConfig, "configs/scenarios/lawnmower_1km.yaml",
                       [f"mission.area.s_max_m={s_max_m}"])
    mission = simulate_mission(scen)
    ship = mission.ship_poses()
    idx = np.arange(0, len(ship.t), 10)
    t, wTb = ship.t[idx], from_quat(ship.position[idx], ship.quat[idx])
    odo = wheel_odometry(mission.wheels, t, WheelModel.from_config(scen.robot,
                                                                   scen.sensors.wheels))
    imu = imu_segments(mission.imu, t)
    rng = np.random.default_rng(0)
    sig = np.array([0.002] * 3 + [0.01] * 3)
    per_key = []
    for k in range(len(t)):
        if k == 0:
            cs = [PosePrior(0, wTb[0], np.diag([1e-8] * 6))]
        else:
            rel = inverse(wTb[k - 1]) @ wTb[k] @ gtsam.Pose3.Expmap(rng.normal(0, sig)).matrix()
            cs = [odo[k - 1], imu[k - 1], Odometry(k - 1, k, rel, np.diag(sig ** 2), "sonar")]
        per_key.append(cs + [HullSurfacePrior(k, 0.005, 0.01)])
    return per_key, t, wTb, mission.frame_motion.g[idx], mission


def hull_mission(cfg: Isam2Config, s_max_m: float, lm: bool, extra_updates: int) -> None:
    """iSAM2 on ``hull_stream`` (s_max 160 m: ~1.5 h), against the truth and (lm)
    batch LM (~30 min for the full mission: LM's iterates are Values that Python does not hold,
    so pybind11 copies them into every custom factor call, benchmarks/backend/README.md 3a).
    extra_updates: iSAM2 update() calls after the last keyframe, each printed with the variables
    it relinearised and the graph error: converged, the first few relinearise and then none;
    a Gauss-Newton cycle relinearises the same variables every time (README 3b)."""
    per_key, t, wTb, girth, mission = hull_stream(s_max_m)
    be = make_backend(cfg, BackendContext(hull=mission.hull))
    wall, cpu = feed(be, per_key, t, every=500)
    est = be.estimate().wTb
    err, _ = pose_diff(est, wTb)
    print(f"hull lawnmower s_max {s_max_m:g} m: {len(t)} keyframes, "
          f"{mission.motion.distance[-1]:.0f} m, {t[-1] - t[0]:.0f} s; iSAM2 total "
          f"{wall.sum():.1f} s wall, {cpu.sum():.1f} s CPU")
    print(f"  vs truth: final {err[-1]:.3f} m, max {err.max():.3f} m; {len(be.warnings)} "
          "warnings")
    rel = np.einsum("nji,njk->nik", wTb[:, :3, :3], est[:, :3, :3])  # truth^-1 estimate
    heading = np.abs(np.rad2deg(np.arctan2(rel[:, 1, 0], rel[:, 0, 0])))
    flat, bottom = mission.hull.girth_breaks_m[1:3]  # port side -> bilge -> bottom
    for region, sel in (("side", girth < flat), ("bilge", (girth >= flat) & (girth <= bottom)),
                        ("bottom", girth > bottom)):
        if sel.any():
            print(f"  heading error on the {region:6s} ({sel.sum()} keyframes): median "
                  f"{np.median(heading[sel]):.2f} deg, max {heading[sel].max():.2f} deg")
    for w in be.warnings[:10]:
        print(f"    {w}")
    for i in range(extra_updates):
        relinearised = be.iterate()
        print(f"  extra update {i + 1}: relinearised {relinearised}, graph error "
              f"{be.graph_error():.3f}")
    for name, sel in (("first 10 min", t - t[0] <= 600), ("first hour", t - t[0] <= 3600),
                      ("last 10 min", t - t[0] >= t[-1] - t[0] - 600), ("all", t >= t[0])):
        print(f"  add() {name:12s} wall: {stats(wall[sel])}; CPU: {stats(cpu[sel])}")
    if not lm:
        return
    lm = make_backend(cfg.model_copy(update={"batch": True}), BackendContext(hull=mission.hull))
    feed(lm, per_key, t)
    w0 = time.perf_counter()
    ref = lm.estimate().wTb
    dt, dr = pose_diff(est, ref)
    print(f"  iSAM2 vs batch LM ({time.perf_counter() - w0:.0f} s): max {dt.max() * 1e3:.2f} mm "
          f"(newest pose {dt[-1] * 1e3:.2f} mm, all but newest {dt[:-1].max() * 1e3:.2f} mm), "
          f"max {dr.max():.1e} rad; LM vs truth final {pose_diff(ref, wTb)[0][-1]:.3f} m")


def planar_graph(name: str, cfg: Isam2Config, n_poses: int | None) -> None:
    """iSAM2 vs LM on a GTSAM pose graph (plain least squares: no kernel on loop closures)."""
    graph = (gtsam_datasets.city10000 if name == "city10000" else gtsam_datasets.w10000)(n_poses)
    cfg = cfg.model_copy(update={"loop_closure_robust": RobustConfig(kernel="none")})
    be = make_backend(cfg)
    t = np.arange(len(graph.per_key), dtype=float)
    wall, cpu = feed(be, graph.per_key, t, every=1000)
    isam = gtsam_datasets.planar(be.estimate().wTb)
    lm = make_backend(cfg.model_copy(update={"batch": True}))
    feed(lm, graph.per_key, t)
    w0 = time.perf_counter()
    ref = gtsam_datasets.planar(lm.estimate().wTb)
    lm_s = time.perf_counter() - w0
    dxy = np.linalg.norm(isam[:, :2] - ref[:, :2], axis=1)
    dth = np.abs((isam[:, 2] - ref[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    chi2 = (be.graph_error(), lm.graph_error())
    print(f"{graph.name}: {len(t)} poses, {be.graph.size()} factors; iSAM2 total "
          f"{wall.sum():.1f} s wall, {cpu.sum():.1f} s CPU; LM {lm_s:.1f} s; "
          f"warnings {len(be.warnings)}")
    print(f"  add() wall: {stats(wall)}; CPU: {stats(cpu)}")
    print(f"  iSAM2 vs LM: max |dxy| {dxy.max():.2e} m, max |dtheta| {dth.max():.2e} rad; "
          f"error iSAM2 {chi2[0]:.3f}, LM {chi2[1]:.3f}")
    if graph.gt is not None:
        for label, est in (("LM", ref), ("iSAM2", isam)):
            e = np.linalg.norm(est[:, :2] - graph.gt[:, :2], axis=1)
            print(f"  {label} vs shipped ground truth: median {np.median(e):.3f} m, p95 "
                  f"{np.percentile(e, 95):.3f} m, max {e.max():.3f} m")
        cov = lm.marginal_covariance(len(t) - 1)
        print(f"  LM sigma_xy of the last pose {np.sqrt(cov[3, 3] + cov[4, 4]):.3f} m, its error "
              f"{np.linalg.norm(ref[-1, :2] - graph.gt[-1, :2]):.3f} m")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["hull", "city10000", "w10000"])
    ap.add_argument("--poses", type=int, default=None, help="first N poses (all if omitted)")
    ap.add_argument("--s-max", type=float, default=160.0, help="lawnmower area end s (m)")
    ap.add_argument("--no-lm", action="store_true", help="hull: skip the batch LM comparison")
    ap.add_argument("--extra-updates", type=int, default=0,
                    help="hull: iSAM2 updates after the last keyframe (a convergence check)")
    ap.add_argument("--set", nargs="*", default=[], help="Isam2Config field=value (JSON)")
    args = ap.parse_args()
    fields = {}
    for item in args.set:
        key, value = item.split("=", 1)
        fields[key] = json.loads(value)
    cfg = Isam2Config(**fields)
    shown = {"relinearize_threshold", "relinearize_threshold_rad", "relinearize_skip",
             "updates_per_keyframe", "partial_relinearization_check"}
    print(f"Isam2Config {cfg.model_dump(include=shown)}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    if args.what == "hull":
        hull_mission(cfg, args.s_max, not args.no_lm, args.extra_updates)
    else:
        planar_graph(args.what, cfg, args.poses)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
