"""Sweep throughput: cells per minute of ``hullslam sweep`` on the embedded LocalCluster.

A small sweep of seeds over the tiny mission of tests/test_run.py (1.5 m straight, 128 x 256
sonar, iSAM2 on wheels, IMU, depth and hull-surface priors: each cell simulates its seed's
recording and runs the back-end), timed with each number of worker processes, from a fresh
sweep folder each time. The cluster start (worker processes importing hullslam) is timed
separately and included in the sweep's wall time, as a user meets it. CPU s is the sweep's
processor time, this process and its worker processes together (they are its children): on a
loaded machine the wall time says little, the CPU time per cell still does.

    OMP_NUM_THREADS=1 python benchmarks/sweep/bench_sweep.py [--cells 8] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import yaml

from hullslam.sweep import dask_client, load_sweep, run_sweep

SCENARIO = {
    "name": "bench_sweep",
    "seed": 3,
    "world": {"bilge_keel": False},
    "sonar": {"n_beams": 128, "n_range_bins": 256},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                "length_m": 1.5, "speed_mps": 0.2},
}


def cpu_s() -> float:
    """User + system time of this process and of its finished children (the workers)."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=8, help="seeds in the sweep")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        root = Path(tmp)
        (root / "tiny.yaml").write_text(yaml.safe_dump(SCENARIO))
        (root / "base.yaml").write_text(yaml.safe_dump({
            "name": "bench", "dataset": {"scenario": "tiny.yaml"},
            "sources": {"sonar": False}, "backend": {"name": "isam2"}}))
        (root / "sweep.yaml").write_text(yaml.safe_dump({
            "name": "bench", "base": "base.yaml", "seeds": {"range": args.cells}}))
        print(f"{args.cells} cells; {load()}")
        print(f"{'workers':>7} {'cluster start s':>15} {'sweep s':>8} {'cells/min':>9} "
              f"{'CPU s':>6} {'CPU s/cell':>10}")
        for n in args.workers:
            t0 = time.perf_counter()
            with dask_client(n):
                pass
            start_s = time.perf_counter() - t0
            t0, c0 = time.perf_counter(), cpu_s()
            result = run_sweep(load_sweep(root / "sweep.yaml"), root / f"out_{n}", workers=n)
            sweep_s, sweep_cpu_s = time.perf_counter() - t0, cpu_s() - c0
            if result.done != args.cells:
                raise SystemExit(f"{result.summary()}: expected {args.cells} done")
            print(f"{n:>7} {start_s:>15.1f} {sweep_s:>8.1f} {60 * args.cells / sweep_s:>9.2f} "
                  f"{sweep_cpu_s:>6.1f} {sweep_cpu_s / args.cells:>10.1f}", flush=True)
        print(load())


if __name__ == "__main__":
    main()
