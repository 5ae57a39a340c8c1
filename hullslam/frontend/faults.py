"""Sensor faults found in a recording's streams: what a run should say happened, and when.

A run goes on through a failed encoder, a blind sonar, an IMU or depth outage (the back-end
bridges them with the other sources); these checks say so, one line each, with the times:

- wheels.csv: an encoder reading NaN (dropout), exactly 0 while the others read motion
  (``zero``), or repeating one value while another wheel's reading changes (``stuck``);
- imu.csv, depth.csv: gaps of more than ``GAP_FACTOR`` sample intervals;
- depth.csv: one value repeated for ``STUCK_S`` or longer (white noise never repeats);
- frames.csv: gaps (dropped frames) and, from the sonar odometry, runs of ``BLIND_S`` or
  longer in which every registration was rejected (a blind or lost sonar).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hullslam.frontend.base import SensorFault
from hullslam.io.recording import Recording

GAP_FACTOR = 5.0  # a gap: a sample interval this many times the median one
STUCK_S = 1.0  # an encoder or depth reading repeated this long is stuck
MOVING_MPS = 0.02  # the wheels read motion when their median speed is above this
BLIND_S = 2.0  # registrations all rejected this long: the sonar saw nothing usable
ENCODERS = {"front": "v_front", "left": "v_left", "right": "v_right", "steer": "steer"}


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(),
                    strict=True))


def _repeats(values: np.ndarray) -> np.ndarray:
    """True where a sample equals the one before (NaN never does)."""
    return np.concatenate([[False], values[1:] == values[:-1]])


def _long_runs(t: np.ndarray, mask: np.ndarray, min_s: float, back: int = 0
               ) -> list[tuple[int, int]]:
    """Runs [a, b) of ``mask`` spanning at least ``min_s`` (from sample a - back to b - 1)."""
    return [(a, b) for a, b in runs(mask) if t[b - 1] - t[max(a - back, 0)] >= min_s]


def _gaps(stream: str, t: np.ndarray) -> list[SensorFault]:
    if len(t) < 3:
        return []
    dt = np.diff(t)
    limit = GAP_FACTOR * float(np.median(dt))
    return [SensorFault(stream, "gap", float(t[i]), float(t[i + 1]),
                        f"{dt[i]:.2f} s without samples")
            for i in np.flatnonzero(dt > limit)]


def sensor_faults(rec: Recording) -> list[SensorFault]:
    """The faults in a recording's sensor streams, by stream then time (the sonar odometry
    reports a blind sonar itself: ``sonar_blind``)."""
    faults: list[SensorFault] = []
    if (w := rec.wheels) is not None:
        speeds = np.column_stack([w.v_front, w.v_left, w.v_right])
        with np.errstate(all="ignore"):
            moving = np.nanmedian(np.where(np.isfinite(speeds), np.abs(speeds), np.nan),
                                  axis=1) > MOVING_MPS
        changes = np.column_stack([~_repeats(c) for c in (w.v_front, w.v_left, w.v_right,
                                                          w.steer)])
        for i, (name, column) in enumerate(ENCODERS.items()):
            values = getattr(w, column)
            stream = f"wheels.csv: {name} encoder"
            for a, b in runs(np.isnan(values)):
                faults.append(SensorFault(stream, "dropout", float(w.t[a]), float(w.t[b - 1]),
                                          f"{b - a} samples"))
            if i < 3:
                for a, b in _long_runs(w.t, (values == 0.0) & moving, STUCK_S):
                    faults.append(SensorFault(stream, "zero", float(w.t[a]), float(w.t[b - 1]),
                                              f"{b - a} samples"))
            others_change = np.delete(changes, i, axis=1).any(axis=1)
            for a, b in _long_runs(w.t, _repeats(values) & (values != 0.0), STUCK_S, back=1):
                if others_change[a:b].any():
                    faults.append(SensorFault(stream, "stuck", float(w.t[a - 1]),
                                              float(w.t[b - 1]),
                                              f"{b - a + 1} samples of {values[a]:.4g}"))
    if rec.imu is not None:
        faults += _gaps("imu.csv", rec.imu.t)
    if (d := rec.depth) is not None:
        faults += _gaps("depth.csv", d.t)
        for a, b in _long_runs(d.t, _repeats(d.depth), STUCK_S, back=1):
            faults.append(SensorFault("depth.csv", "stuck", float(d.t[a - 1]), float(d.t[b - 1]),
                                      f"{b - a + 1} samples of {d.depth[a]:.3f} m"))
    faults += _gaps("frames.csv", rec.frame_t)
    return faults


def sonar_blind(t1: np.ndarray, t2: np.ndarray, accepted: np.ndarray, reason: Sequence[str]
                ) -> list[SensorFault]:
    """Runs of rejected sonar registrations (pairs t1 -> t2, s) spanning ``BLIND_S`` or more,
    with the rejection reasons (registrations.csv holds the same columns)."""
    faults = []
    for a, b in runs(~np.asarray(accepted, dtype=bool)):
        if t2[b - 1] - t1[a] >= BLIND_S:
            reasons = sorted(set(reason[a:b]) - {""})
            faults.append(SensorFault("sonar", "blind", float(t1[a]), float(t2[b - 1]),
                                      f"{b - a} pairs; {', '.join(reasons)}"))
    return faults


def fault_summary(faults: Sequence[SensorFault]) -> str:
    """One clause for a run's summary line: how many faults, each stream, kind and window."""
    if not faults:
        return ""
    items = "; ".join(f"{f.stream} {f.kind} {f.t_start_s:.1f}-{f.t_end_s:.1f} s" for f in faults)
    return f"{len(faults)} sensor fault{'s' if len(faults) > 1 else ''} ({items})"
