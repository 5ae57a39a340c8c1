"""Import speed: seconds of recording imported per second of wall time, for a 10 Hz sonar.

A synthetic recording (speckle frames of the default sonar size, IMU at 100 Hz, wheels at
20 Hz, depth and ground truth at 10 Hz) is exported as a ROS 2 and a ROS 1 bag, and both are
imported back; the real M1200d pings (703 x 256, 8 bit), repeated with increasing ping ids,
make an Oculus raw file of the same rate. Command and results: README.md beside this file.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

from hullslam.geometry.sonar import SonarGeometry
from hullslam.io.importers import import_recording
from hullslam.io.recording import RecordingWriter
from hullslam.io.rosbag_export import export_rosbag
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.trajectory import Trajectory

RAW = Path(__file__).parents[2] / "tests" / "data" / "liboculus_m1200d" / "three_pings_8bit.raw"
PING_BYTES = 182016  # one SimplePingResult of the sample
PING_ID_AT = 53  # byte offset of pingId in a version-0 ping


def synthetic_recording(out: Path, duration_s: float, n_beams: int, n_bins: int,
                        seed: int) -> Path:
    rng = np.random.default_rng(seed)
    geometry = SonarGeometry(n_beams=n_beams, n_range_bins=n_bins)
    with RecordingWriter(out, geometry, rate_hz=10.0) as writer:
        base = rng.gamma(2.0, 20.0, (n_bins, n_beams))
        for k in range(int(duration_s * 10)):
            speckle = rng.gamma(4.0, 0.25, (n_bins, n_beams))
            writer.add_frame(k / 10.0, np.clip(base * speckle, 0, 255).astype(np.uint8))
        t = np.arange(0.0, duration_s, 0.01)
        writer.write_imu(ImuSeries(t, rng.normal(0, 0.01, (t.size, 3)),
                                   rng.normal([0, 0, 9.81], 0.05, (t.size, 3)), None))
        tw = np.arange(0.0, duration_s, 0.05)
        v = rng.normal(0.15, 0.01, (3, tw.size))
        writer.write_wheels(WheelSeries(tw, *v, rng.normal(0, 0.01, tw.size)))
        td = np.arange(0.0, duration_s, 0.1)
        writer.write_depth(DepthSeries(td, 6.0 + rng.normal(0, 0.01, td.size)))
        quat = np.tile([0.0, 0.0, 0.0, 1.0], (td.size, 1))
        writer.write_groundtruth(Trajectory(td, np.column_stack([0.15 * td, 0 * td, 0 * td]),
                                            quat))
        return writer.commit()


def oculus_file(out: Path, n_pings: int) -> Path:
    pings = bytearray(RAW.read_bytes())
    data = bytearray()
    first = int.from_bytes(pings[PING_ID_AT:PING_ID_AT + 4], "little")
    for k in range(n_pings):
        ping = bytearray(pings[(k % 3) * PING_BYTES:(k % 3 + 1) * PING_BYTES])
        ping[PING_ID_AT:PING_ID_AT + 4] = (first + k).to_bytes(4, "little")
        data += ping
    out.write_bytes(bytes(data))
    return out


def timed(fn, *args, **kwargs) -> tuple[float, float, object]:
    """Wall and CPU seconds (all threads of this process) of one call, and its result."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = fn(*args, **kwargs)
    return time.perf_counter() - t0, time.process_time() - c0, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="scratch folder (emptied)")
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--beams", type=int, default=256)
    parser.add_argument("--bins", type=int, default=512)
    args = parser.parse_args()
    shutil.rmtree(args.work, ignore_errors=True)
    args.work.mkdir(parents=True)
    rec = synthetic_recording(args.work / "rec", args.duration_s, args.beams, args.bins, seed=1)
    rate = (args.work / "rate.yaml")
    rate.write_text("rate_hz: 10.0\n")
    print("| source | frames | recording s | export wall s | import wall s | import CPU s "
          "| x real time (wall) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, ros1, name in (("ROS 2 bag", False, "bag2"), ("ROS 1 bag", True, "bag1.bag")):
        t_export, _, _ = timed(export_rosbag, rec, args.work / name, ros1=ros1)
        wall, cpu, summary = timed(import_recording, "rosbag", args.work / name,
                                   args.work / f"{name}.rec")
        seconds = summary.duration_s + 0.1  # the last frame's period too
        print(f"| {label} {args.bins} x {args.beams} | {summary.n_frames} | {seconds:.0f} | "
              f"{t_export:.2f} | {wall:.2f} | {cpu:.2f} | {seconds / wall:.0f} |")
    raw = oculus_file(args.work / "pings.raw", int(args.duration_s * 10))
    wall, cpu, summary = timed(import_recording, "oculus", raw, args.work / "raw.rec", rate)
    seconds = summary.duration_s + 0.1
    print(f"| Oculus raw 703 x 256 | {summary.n_frames} | {seconds:.0f} | - | {wall:.2f} | "
          f"{cpu:.2f} | {seconds / wall:.0f} |")


if __name__ == "__main__":
    main()
