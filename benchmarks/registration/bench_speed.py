"""Time of `default`'s rotation + translation against cv2.phaseCorrelate's translation, side by
side in one run, at the default and the native sonar size.

Frames: the real renderer (default scenario config), robot on the flat port side at g = 12 m,
frame 2 4 cm ahead of frame 1 (the weld-line runs' step at n_f = 3). `default`:
``register_sonar(polar1, polar2, geometry)`` from the polar frames (its fans made inside, as
sonar odometry calls it, width_px 1024). cv2.phaseCorrelate: translation only, on the two
Cartesian fans (565 x 1024 at both sizes: the odometry's fan width) made beforehand, i.e. with
less work than `default` does. The methods alternate on the same pair, ``--reps`` times each
after two warm-up calls; the table has the median and the ratio of the medians.

    OMP_NUM_THREADS=1 python benchmarks/registration/bench_speed.py [--reps 40]
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.schema import ScenarioConfig, SonarConfig  # noqa: E402
from hullslam.frontend.registration import register_sonar  # noqa: E402
from hullslam.geometry.sonar import polar_to_cartesian  # noqa: E402
from hullslam.sim.appearance import Appearance  # noqa: E402
from hullslam.sim.objects import build_objects  # noqa: E402
from hullslam.sim.sonar import SonarRenderer  # noqa: E402

cv2.setNumThreads(1)
WIDTH_PX = 1024
SIZES = {"default (256 x 512)": {}, "native (768 x 1666)": {"n_beams": 768,
                                                         "n_range_bins": 1666,
                                                         "range_min_m": 0.0}}


def frames(sonar: SonarConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    cfg = ScenarioConfig()
    hull = cfg.hull.build()
    objs = build_objects(cfg.world, hull)
    app = Appearance(cfg.world, hull, objs, rng=np.random.default_rng(seed))
    ren = SonarRenderer(sonar, hull, objs, app, rng=np.random.default_rng(seed + 1))
    rng = np.random.default_rng(seed)
    return (ren.render(150.0, 12.0, 0.0, 0.0, rng).image,
            ren.render(150.04, 12.0, 0.0, 0.4, rng).image)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    print("| sonar | fan | default rotation + translation, median ms | cv2.phaseCorrelate "
          "translation, median ms | ratio |\n|---|---|---|---|---|")
    for label, changes in SIZES.items():
        sonar = SonarConfig().model_copy(update=changes)
        geometry = sonar.geometry()
        p1, p2 = frames(sonar, args.seed)
        f1, _ = polar_to_cartesian(p1.astype(np.float32), geometry, WIDTH_PX)
        f2, _ = polar_to_cartesian(p2.astype(np.float32), geometry, WIDTH_PX)
        ours, theirs = [], []
        for k in range(args.reps + 2):
            t0 = time.perf_counter()
            register_sonar(p1, p2, geometry, width_px=WIDTH_PX)
            t1 = time.perf_counter()
            cv2.phaseCorrelate(f1, f2)
            t2 = time.perf_counter()
            if k >= 2:
                ours.append(t1 - t0)
                theirs.append(t2 - t1)
        a, b = 1e3 * np.median(ours), 1e3 * np.median(theirs)
        print(f"| {label} | {f1.shape[0]} x {f1.shape[1]} | {a:.1f} | {b:.1f} | {a / b:.2f} |")


if __name__ == "__main__":
    main()
