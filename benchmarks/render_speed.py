"""Sonar render speed on one core: frames/s at the default and the native image size.

    python benchmarks/render_speed.py [--frames N]

Thread counts are pinned to 1 before numpy loads, so the numbers are per core.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.schema import SonarConfig, WorldConfig  # noqa: E402
from hullslam.hull.surface import Hull  # noqa: E402
from hullslam.sim.appearance import Appearance  # noqa: E402
from hullslam.sim.objects import build_objects  # noqa: E402
from hullslam.sim.sonar import SonarRenderer  # noqa: E402

cv2.setNumThreads(1)

SIZES = {
    "default 256 x 512": {},
    "native 768 x 1666": {"n_beams": 768, "n_range_bins": 1666, "range_min_m": 0.0},
}
# (label, s_m, g_m, yaw_rad): robot poses on the port side of the default hull.
POSES = [
    ("side 6.5 m, waterline", 100.0, 6.5, 0.0),
    ("side 5 m, anode + cleaned", 101.0, 5.0, 0.0),
    ("bottom (flat)", 100.0, 25.0, 0.5),
    ("side 9.5 m, bilge in view", 100.0, 9.5, 0.0),
    ("on the bilge, heading down", 100.0, 10.8, 1.2),
    ("8.5 m, facing the bilge keel", 90.0, 8.5, 1.5708),  # worst case: keel shadow
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    hull = Hull()
    world = WorldConfig(objects=[{"id": "anode_1", "type": "anode", "s_m": 106.0, "g_m": 5.3,
                                  "length_m": 0.6, "width_m": 0.25, "height_m": 0.08}])
    objects = build_objects(world, hull)
    t = np.linspace(0.0, 600.0, 601)
    path = (t, 90.0 + 0.14 * t, np.full_like(t, 5.0))
    appearance = Appearance(world, hull, objects, path=path, rng=np.random.default_rng(0))
    print(f"{'size':<20} {'pose':<28} {'ms/frame':>9} {'frames/s':>9}")
    for size, fields in SIZES.items():
        renderer = SonarRenderer(SonarConfig(**fields), hull, objects, appearance,
                                 rng=np.random.default_rng(1))
        rng = np.random.default_rng(2)
        n = args.frames if not fields else max(4, args.frames // 8)
        total = 0.0
        for label, s, g, yaw in POSES:
            renderer.render(s, g, yaw, 700.0, rng)  # warm-up
            t0 = time.perf_counter()
            for k in range(n):
                renderer.render(s + 0.01 * k, g, yaw, 700.0 + 0.1 * k, rng)
            dt = (time.perf_counter() - t0) / n
            total += dt
            print(f"{size:<20} {label:<28} {1e3 * dt:9.1f} {1.0 / dt:9.1f}")
        mean = total / len(POSES)
        print(f"{size:<20} {'mean over poses':<28} {1e3 * mean:9.1f} {1.0 / mean:9.1f}")


if __name__ == "__main__":
    main()
