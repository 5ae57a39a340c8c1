"""IMU helpers for the front-end: cut the IMU stream into per-keyframe segments (numpy only)."""

from __future__ import annotations

import numpy as np

from hullslam.constraints import ImuSegment
from hullslam.measurements import ImuSeries


def imu_segments(imu: ImuSeries, keyframe_t: np.ndarray, first_key: int = 0
                 ) -> list[ImuSegment]:
    """One ImuSegment per consecutive keyframe pair, samples in [t_k, t_k+1] (both ends
    interpolated, so the segments tile time exactly and no rotation is lost between them).

    The samples strictly inside each interval are found by binary search (the stream is
    sorted), so a long mission costs O(samples + keyframes log samples).
    """
    kt = np.asarray(keyframe_t, dtype=float)
    ends_gyro = np.column_stack([np.interp(kt, imu.t, imu.gyro[:, j]) for j in range(3)])
    ends_accel = np.column_stack([np.interp(kt, imu.t, imu.accel[:, j]) for j in range(3)])
    lo = np.searchsorted(imu.t, kt, side="right")  # first sample after t_k
    hi = np.searchsorted(imu.t, kt, side="left")  # first sample at or after t_k
    out = []
    for i in range(len(kt) - 1):
        inside = slice(lo[i], max(lo[i], hi[i + 1]))  # t_k < t < t_k+1
        t = np.concatenate([[kt[i]], imu.t[inside], [kt[i + 1]]])
        gyro = np.vstack([ends_gyro[i], imu.gyro[inside], ends_gyro[i + 1]])
        accel = np.vstack([ends_accel[i], imu.accel[inside], ends_accel[i + 1]])
        out.append(ImuSegment(first_key + i, first_key + i + 1, t, gyro, accel))
    return out
