"""Object detector speed per frame: empty views and views with objects, default and native size.

Frames come from the real renderer (``hullslam.sim.sonar``; default scenario hull, world and
sonar, speckle looks 1, persistence 0.7, fouling, weld butts and seams): the robot on the port
flat side heading along the ship. "empty" views hold no object of the map (weld lines,
fouling, waterline or the bilge may be in view); the others one object 3-5 m ahead. Each
frame is detected ``--repeats`` times; the table gives the median and the 95th percentile
of the wall time over the repeats of a case, and the median CPU time of the thread
(``time.thread_time``: what the call cost, without the waits for a core of a loaded
machine). One core (OMP/OpenBLAS/MKL and OpenCV pinned to 1 thread).

Usage (from the repository root):
    python benchmarks/objects/bench_objects.py [--repeats 30] [--native]
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.objects import ObjectDetectorConfig  # noqa: E402
from hullslam.config.schema import SonarConfig, WorldConfig  # noqa: E402
from hullslam.frontend.objects import ObjectDetector  # noqa: E402
from hullslam.hull.surface import Hull  # noqa: E402
from hullslam.sim.appearance import Appearance  # noqa: E402
from hullslam.sim.objects import build_objects  # noqa: E402
from hullslam.sim.sonar import SonarRenderer  # noqa: E402

cv2.setNumThreads(1)

SIZES = {
    "default 256 x 512": {},
    "native 768 x 1666": {"n_beams": 768, "n_range_bins": 1666, "range_min_m": 0.0},
}
OBJECTS = [
    {"id": "hole", "type": "hole", "s_m": 145.5, "g_m": 6.3, "length_m": 0.3, "width_m": 0.3},
    {"id": "grating", "type": "sea_chest_grating", "s_m": 165.5, "g_m": 5.5, "length_m": 1.6,
     "width_m": 1.0},
    {"id": "anode", "type": "anode", "s_m": 184.5, "g_m": 5.9, "length_m": 0.5,
     "width_m": 0.15, "height_m": 0.08},
]
# (case, s_m, g_m): robot poses heading +s; the objects sit at s 145-185, the keel at 60-100.
POSES = [
    ("empty, side 5.5 m", 20.0, 5.5),
    ("empty, side 3 m, waterline", 30.0, 3.0),
    ("empty, side 9 m, bilge", 40.0, 9.0),
    ("empty, side 7 m, weld butt", 114.0, 7.0),
    ("hole ahead", 141.0, 5.5),
    ("grating ahead", 160.0, 5.5),
    ("anode ahead", 180.0, 5.5),
    ("bilge keel", 80.0, 8.8),
]


def frames(sonar: SonarConfig, seed: int = 3) -> list[tuple[str, np.ndarray]]:
    hull = Hull()
    world = WorldConfig(bilge_keel_s_m=(60.0, 100.0), objects=OBJECTS)
    objects = build_objects(world, hull)
    appearance = Appearance(world, hull, objects, rng=np.random.default_rng(seed))
    renderer = SonarRenderer(sonar, hull, objects, appearance, rng=np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    return [(case, renderer.render(s, g, 0.0, 0.0, rng).image) for case, s, g in POSES]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--native", action="store_true", help="also the native image size")
    args = ap.parse_args()
    print(f"{'size':18s} {'case':28s} {'detections':>17s} {'wall median':>11s} "
          f"{'wall p95':>8s} {'CPU median':>10s}  (ms)")
    for size, sets in SIZES.items():
        if size.startswith("native") and not args.native:
            continue
        sonar = SonarConfig(**sets)
        detector = ObjectDetector(ObjectDetectorConfig(), sonar.geometry())
        empty_wall, empty_cpu = [], []
        for case, image in frames(sonar):
            found = detector.detect(image)
            wall, cpu = [], []
            for _ in range(args.repeats):
                t0, c0 = time.perf_counter(), time.thread_time()
                detector.detect(image)
                wall.append((time.perf_counter() - t0) * 1e3)
                cpu.append((time.thread_time() - c0) * 1e3)
            if case.startswith("empty"):
                empty_wall += wall
                empty_cpu += cpu
            kinds = ",".join(d.type for d in found) or "-"
            print(f"{size:18s} {case:28s} {kinds:>17s} {np.median(wall):11.2f} "
                  f"{np.percentile(wall, 95):8.2f} {np.median(cpu):10.2f}")
        print(f"{size:18s} {'all empty views':28s} {'':>17s} {np.median(empty_wall):11.2f} "
              f"{np.percentile(empty_wall, 95):8.2f} {np.median(empty_cpu):10.2f}")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
