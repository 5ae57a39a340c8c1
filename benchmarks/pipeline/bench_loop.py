"""The online loop's own cost per keyframe, beyond the work of its stages.

A synthetic mission at the real sensor rates (sonar frames 10 Hz, wheels 20 Hz, IMU 100 Hz,
depth 10 Hz; keyframes every 3rd frame) streams through ``keyframe_events`` and
``run_backends`` with stages that do nothing (six no-op front-ends, a no-op back-end): what is
left is the loop (stream interleaving, holding frames until every series reached them,
dispatch, timing). Then the built-in wheel, IMU, depth and hull front-ends with the no-op
back-end: total minus their own measured time is the loop's share again. Times are wall clock
(the stages' own are timed by the pipeline); "CPU ms/kf" is the process's CPU time for the
whole run, which another job on the machine does not inflate (with no-op stages it is the
loop's own cost).

    python benchmarks/pipeline/bench_loop.py [--keyframes 3000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from hullslam.config.schema import SonarConfig
from hullslam.frontend import FRONTENDS, FrontendContext, FrontendSummary
from hullslam.io.recording import Recording
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.pipeline.config import SourcesConfig
from hullslam.pipeline.loop import BackendRun, EveryNthFrame, keyframe_events, run_backends


class NullFrontend:
    per_backend = False

    def push(self, m):
        pass

    def constraints(self, keyframe):
        return []

    def summary(self):
        return FrontendSummary()


class NullBackend:
    def add(self, keyframe, constraints):
        pass

    def extend(self, constraints):
        pass


def mission(n_keyframes: int) -> Recording:
    n_frames = 3 * n_keyframes
    frame_t = np.arange(n_frames) / 10.0
    end = frame_t[-1] + 0.5
    wt, it, dt = (np.arange(0.0, end, 1.0 / r) for r in (20.0, 100.0, 10.0))
    wheels = WheelSeries(wt, *(np.full(len(wt), 0.2) for _ in range(3)), np.zeros(len(wt)))
    imu = ImuSeries(it, np.zeros((len(it), 3)), np.tile([0.0, 0.0, 9.81], (len(it), 1)), None)
    depth = DepthSeries(dt, np.full(len(dt), 6.0))
    geometry = SonarConfig(n_beams=8, n_range_bins=16).geometry()
    image = np.zeros(geometry.shape, np.uint16)
    return Recording(Path("<synthetic>"), geometry, np.arange(n_frames), frame_t, 10.0, wheels,
                     imu, depth, render=lambda k: image)


def run(rec: Recording, frontends: dict) -> tuple[float, float, float, int]:
    """Wall s of the whole run, wall s inside the stages, CPU s of the whole run, keyframes."""
    timings: dict[str, float] = {}
    c0, t0 = time.process_time(), time.perf_counter()
    events = keyframe_events(rec, frontends, EveryNthFrame(3), timings_s=timings)
    start = lambda t: None  # noqa: E731 (the no-op back-end takes anything)
    n = run_backends(events, [BackendRun("null", NullBackend(), tuple(frontends))], start)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    return total, sum(timings.values()), cpu, n


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--keyframes", type=int, default=3000)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    rec = mission(a.keyframes)
    ctx = FrontendContext(rec.geometry, sources=SourcesConfig())
    cases = {
        "six no-op front-ends": lambda: {f"null{i}": NullFrontend() for i in range(6)},
        "wheels, imu, depth, hull_surface": lambda: {
            n: FRONTENDS[n].create(None, ctx) for n in ("wheels", "imu", "depth",
                                                        "hull_surface")},
    }
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"{a.keyframes} keyframes, {len(rec)} frames; best of {a.repeat}")
    print(f"{'stages':36s} {'total ms/kf':>12s} {'stages ms/kf':>13s} {'loop ms/kf':>11s} "
          f"{'CPU ms/kf':>10s}")
    for label, make in cases.items():
        best = min((run(rec, make()) for _ in range(a.repeat)), key=lambda r: r[0] - r[1])
        total, stages, cpu, n = best
        print(f"{label:36s} {1e3 * total / n:12.4f} {1e3 * stages / n:13.4f} "
              f"{1e3 * (total - stages) / n:11.4f} {1e3 * cpu / n:10.4f}")


if __name__ == "__main__":
    main()
