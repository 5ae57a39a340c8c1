"""Particle filter: the time of one update (``ParticleFilter.add``: one keyframe's constraints)
at N particles, on a hull stream (odometry, IMU, hull prior) and on a landmark stream (Victoria
Park: odometry and tree sightings), wall clock and process CPU. Recorded results:
benchmarks/backend/README.md, section "Particle filter".

    OMP_NUM_THREADS=1 python benchmarks/backend/bench_particle_filter.py [--particles 100 1000]
        [--s-max 104] [--poses 2000]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from hullslam.backend import BackendContext, gtsam_datasets, make_backend
from hullslam.config.backend import ParticleFilterConfig
from hullslam.constraints import LandmarkObservation

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the hull stream of bench_backend
from bench_backend import feed, hull_stream, stats  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--s-max", type=float, default=104.0,
                        help="lawnmower_1km up to this s (m); 104: 523 keyframes")
    parser.add_argument("--poses", type=int, default=2000, help="Victoria Park's first poses")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    per_key, t, wTb, _, mission = hull_stream(args.s_max)
    vp = gtsam_datasets.victoria_park(args.poses)
    n_obs = sum(isinstance(c, LandmarkObservation) for cs in vp.per_key for c in cs)
    for n in args.particles:
        cfg = ParticleFilterConfig(particles=n)
        pf = make_backend(cfg, BackendContext(hull=mission.hull, rng=np.random.default_rng(0)))
        wall, cpu = feed(pf, per_key, t)
        err = np.linalg.norm(pf.estimate().wTb[:, :3, 3] - wTb[:, :3, 3], axis=1)
        print(f"hull s_max {args.s_max:g} m, {len(t)} keyframes, N {n}: wall {stats(wall[1:])};"
              f" CPU {stats(cpu[1:])}; error vs truth max {err.max():.3f} m")
        pf = make_backend(cfg, BackendContext(rng=np.random.default_rng(0)))
        wall, cpu = feed(pf, vp.per_key, np.arange(len(vp.per_key), dtype=float))
        sighted = np.array([any(isinstance(c, LandmarkObservation) for c in cs)
                            for cs in vp.per_key])
        print(f"victoria park {args.poses} poses ({n_obs} sightings, "
              f"{len(pf.estimate().landmarks)} trees), N {n}: wall {stats(wall[1:])}; CPU "
              f"{stats(cpu[1:])}; keyframes with sightings CPU {stats(cpu[sighted])}, without "
              f"{stats(cpu[~sighted][1:])}")


if __name__ == "__main__":
    main()
