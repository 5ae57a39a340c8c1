"""Peak memory and disk of ``hullslam run`` against mission length: a scenario streamed
(``dataset.stream: true``, frames rendered as the run reaches them) against the same scenario
written to RUN/recording/ first.

The quickstart scenario (port flat side, 10 Hz sonar at the default 256 x 512, 0.2 m/s) with
its lane lengthened, through sonar odometry and dead reckoning (``odometry_only`` of the
sonar, ``dead_reckoning``: their own state is one pose per keyframe, so what grows is the
pipeline's), and through iSAM2 fusing every source (its graph grows with the mission by
design). Each run is a fresh process; peak memory is the run's own ``peak_memory_mb``.

    python benchmarks/pipeline/bench_stream.py [--lengths 5 10 20 40] [--isam2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def disk_mb(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def run(length_m: float, stream: bool, backends: list[dict], work: Path) -> dict:
    name = f"{'stream' if stream else 'write'}_{length_m:g}_{backends[0]['name']}"
    experiment = work / f"{name}.yaml"
    experiment.write_text(yaml.safe_dump({
        "name": name, "seed": 1,
        "dataset": {"scenario": str(ROOT / "configs/scenarios/quickstart.yaml"),
                    "overrides": [f"mission.length_m={length_m}"], "stream": stream},
        "backends": backends}))
    out = work / name
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from hullslam.cli import main; main()", "--quiet",
                    "run", str(experiment), "--out", str(out)], check=True,
                   capture_output=True, text=True)
    wall = time.perf_counter() - t0
    peak = max(json.loads(p.read_text())["peak_memory_mb"]["value"]
               for p in out.glob("runs/*/metrics.json"))
    frames = sum(1 for _ in open(out / "runs" / backends[0]["label"] / "trajectory_est.tum"))
    return {"length_m": length_m, "stream": stream, "peak_mb": peak, "disk_mb": disk_mb(out),
            "wall_s": wall, "keyframes": frames}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lengths", type=float, nargs="+", default=[5.0, 10.0, 20.0, 40.0])
    p.add_argument("--isam2", action="store_true", help="also iSAM2 over every source")
    a = p.parse_args()
    odometry = [{"name": "odometry_only", "source": "sonar", "label": "sonar_only"},
                {"name": "dead_reckoning", "label": "dead_reckoning"}]
    cases = [("sonar + dead reckoning", odometry)]
    if a.isam2:
        cases.append(("iSAM2, every source", [{"name": "isam2", "label": "isam2"}]))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'back-ends':24s} {'length m':>8s} {'dataset':>8s} {'keyframes':>9s} "
          f"{'peak MB':>8s} {'disk MB':>8s} {'wall s':>7s}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, backends in cases:
            for length in a.lengths:
                for stream in (True, False):
                    r = run(length, stream, backends, Path(tmp))
                    print(f"{label:24s} {length:8g} {'stream' if stream else 'written':>8s} "
                          f"{r['keyframes']:9d} {r['peak_mb']:8.0f} {r['disk_mb']:8.1f} "
                          f"{r['wall_s']:7.0f}", flush=True)


if __name__ == "__main__":
    main()
