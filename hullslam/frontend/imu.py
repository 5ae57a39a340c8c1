"""IMU helpers for the front-end: cut the IMU stream into per-keyframe segments (numpy only)."""

from __future__ import annotations

import numpy as np

from hullslam.constraints import ImuSegment
from hullslam.measurements import ImuSeries


def imu_segments(imu: ImuSeries, keyframe_t: np.ndarray, first_key: int = 0
                 ) -> list[ImuSegment]:
    """One ImuSegment per consecutive keyframe pair, samples in [t_k, t_k+1] (both ends
    interpolated, so the segments tile time exactly and no rotation is lost between them)."""
    kt = np.asarray(keyframe_t, dtype=float)
    out = []
    for i in range(len(kt) - 1):
        t0, t1 = kt[i], kt[i + 1]
        inside = (imu.t > t0) & (imu.t < t1)
        t = np.concatenate([[t0], imu.t[inside], [t1]])
        gyro = np.column_stack([np.interp(t, imu.t, imu.gyro[:, j]) for j in range(3)])
        accel = np.column_stack([np.interp(t, imu.t, imu.accel[:, j]) for j in range(3)])
        out.append(ImuSegment(first_key + i, first_key + i + 1, t, gyro, accel))
    return out
