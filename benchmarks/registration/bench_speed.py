"""Time of `default`'s rotation + translation against cv2.phaseCorrelate's translation, side by
side in one run, at the default and the native sonar size.

Frames: the real renderer (default scenario config), robot on the flat port side at g = 12 m,
frame 2 4 cm ahead of frame 1 (the weld-line runs' step at n_f = 3). `default`:
``register_sonar(polar1, polar2, geometry)`` from the polar frames (its fans made inside, as
sonar odometry calls it, width_px 1024). cv2.phaseCorrelate: translation only, on the two
Cartesian fans (565 x 1024 at both sizes: the odometry's fan width) made beforehand, i.e. with
less work than `default` does. The methods alternate on the same pair, ``--reps`` times each
after two warm-up calls; the table has the medians of the wall-clock time and of the
process's CPU time (``time.process_time``: one thread each, so it is the time the call ran;
it does not count the time other jobs on the cores took the CPU, which the wall clock does)
and the ratios of the medians. glibc's malloc is told to keep freed memory
(``mallopt``: no trimming, no mmap for large blocks) so that neither method page-faults its
temporaries in anew on every call: without it cv2.phaseCorrelate's ~9 MB buffers took 2-3x
its steady time in whichever size ran first (20-29 against 9 CPU ms).

``--accuracy N``: a second table, the errors of ``register_sonar`` against the renderer's truth
on N driving pairs per size (the check that a speed change did not cost accuracy): frame 2
forward 3-5 cm, sideways +-5 mm, yaw +-0.3 deg from frame 1, start poses along the port
flat side (s 100-200 m, g 6-12 m), seeded. Mean absolute and mean signed errors of the
rotation (mdeg) and the forward and sideways motion (mm), in the sonar frame.

    OMP_NUM_THREADS=1 python benchmarks/registration/bench_speed.py [--reps 40] [--accuracy 12]
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.schema import ScenarioConfig, SonarConfig  # noqa: E402
from hullslam.frontend.registration import register_sonar  # noqa: E402
from hullslam.frontend.sonar_odometry import sonar_motion  # noqa: E402
from hullslam.geometry import se3  # noqa: E402
from hullslam.geometry.sonar import polar_to_cartesian  # noqa: E402
from hullslam.sim.appearance import Appearance  # noqa: E402
from hullslam.sim.objects import build_objects  # noqa: E402
from hullslam.sim.sonar import SonarRenderer  # noqa: E402

cv2.setNumThreads(1)
WIDTH_PX = 1024
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc malloc.h


def keep_freed_memory() -> None:
    """glibc: never trim the heap, never mmap large blocks (no-op elsewhere)."""
    name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(name) if name else None
    if libc is not None and hasattr(libc, "mallopt"):
        libc.mallopt(_M_TRIM_THRESHOLD, 1 << 30)
        libc.mallopt(_M_MMAP_THRESHOLD, 1 << 30)
SIZES = {"default (256 x 512)": {}, "native (768 x 1666)": {"n_beams": 768,
                                                         "n_range_bins": 1666,
                                                         "range_min_m": 0.0}}


def renderer(sonar: SonarConfig, seed: int) -> SonarRenderer:
    cfg = ScenarioConfig()
    hull = cfg.hull.build()
    objs = build_objects(cfg.world, hull)
    app = Appearance(cfg.world, hull, objs, rng=np.random.default_rng(seed))
    return SonarRenderer(sonar, hull, objs, app, rng=np.random.default_rng(seed + 1))


def frames(sonar: SonarConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    ren = renderer(sonar, seed)
    rng = np.random.default_rng(seed)
    return (ren.render(150.0, 12.0, 0.0, 0.0, rng).image,
            ren.render(150.04, 12.0, 0.0, 0.4, rng).image)


def accuracy_row(label: str, sonar: SonarConfig, n_pairs: int, seed: int) -> str:
    """Markdown row: register_sonar's errors on ``n_pairs`` seeded driving pairs."""
    ren = renderer(sonar, seed)
    geometry = sonar.geometry()
    mount = np.array([geometry.mount_x_m, geometry.mount_y_m])
    rng = np.random.default_rng(seed + 100)
    errors = []
    for _ in range(n_pairs):
        s0, g0 = rng.uniform(100.0, 200.0), rng.uniform(6.0, 12.0)
        dx, dy = rng.uniform(0.03, 0.05), rng.uniform(-0.005, 0.005)
        dth = np.deg2rad(rng.uniform(-0.3, 0.3))
        f1 = ren.render(s0, g0, 0.0, 0.0, rng).image
        f2 = ren.render(s0 + dx, g0 + dy, dth, 0.1, rng).image
        s1Ts2 = sonar_motion(se3.planar(dx, dy, dth), mount)
        truth = np.r_[s1Ts2[:2, 3], dth]
        r = register_sonar(f1, f2, geometry, width_px=WIDTH_PX)
        errors.append(np.array([r.x_m, r.y_m, r.dtheta_rad]) - truth)
    e = np.array(errors) * np.array([1e3, 1e3, 1e3 * np.rad2deg(1.0)])
    mean_abs, mean = np.abs(e).mean(axis=0), e.mean(axis=0)
    return (f"| {label} | {n_pairs} | {mean_abs[2]:.1f} | {mean[2]:+.1f} | {mean_abs[0]:.2f} | "
            f"{mean[0]:+.2f} | {mean_abs[1]:.2f} | {mean[1]:+.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--accuracy", type=int, default=0, metavar="N",
                    help="also the errors on N driving pairs per size")
    args = ap.parse_args()
    keep_freed_memory()
    print("| sonar | fan | default rotation + translation, median ms (CPU ms) | "
          "cv2.phaseCorrelate translation, median ms (CPU ms) | ratio (CPU) |\n"
          "|---|---|---|---|---|")
    for label, changes in SIZES.items():
        sonar = SonarConfig().model_copy(update=changes)
        geometry = sonar.geometry()
        p1, p2 = frames(sonar, args.seed)
        f1, _ = polar_to_cartesian(p1.astype(np.float32), geometry, WIDTH_PX)
        f2, _ = polar_to_cartesian(p2.astype(np.float32), geometry, WIDTH_PX)
        ours, theirs = [], []
        for k in range(args.reps + 2):
            t0, c0 = time.perf_counter(), time.process_time()
            register_sonar(p1, p2, geometry, width_px=WIDTH_PX)
            t1, c1 = time.perf_counter(), time.process_time()
            cv2.phaseCorrelate(f1, f2)
            t2, c2 = time.perf_counter(), time.process_time()
            if k >= 2:
                ours.append((t1 - t0, c1 - c0))
                theirs.append((t2 - t1, c2 - c1))
        (a, a_cpu), (b, b_cpu) = (1e3 * np.median(t, axis=0) for t in (ours, theirs))
        print(f"| {label} | {f1.shape[0]} x {f1.shape[1]} | {a:.1f} ({a_cpu:.1f}) | "
              f"{b:.1f} ({b_cpu:.1f}) | {a / b:.2f} ({a_cpu / b_cpu:.2f}) |")
    if args.accuracy > 0:
        print("\n| sonar | pairs | rot mean abs mdeg | rot mean mdeg | forward mean abs mm | "
              "forward mean mm | sideways mean abs mm | sideways mean mm |\n"
              "|---|---|---|---|---|---|---|---|")
        for label, changes in SIZES.items():
            print(accuracy_row(label, SonarConfig().model_copy(update=changes), args.accuracy,
                               args.seed))


if __name__ == "__main__":
    main()
