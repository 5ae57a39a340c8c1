"""The IMU front-end: the IMU stream cut into per-keyframe segments (numpy only)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from hullslam.constraints import Constraint, ImuSegment, Keyframe
from hullslam.frontend.base import FrontendContext, FrontendSummary
from hullslam.frontend.history import SensorHistory
from hullslam.measurements import ImuSeries, Measurement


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


class ImuFrontend:
    """The "imu" source: the raw IMU samples between consecutive keyframes (``imu_segments``),
    for the back-end to preintegrate."""

    name: ClassVar[str] = "imu"
    produces: ClassVar[frozenset[type]] = frozenset({ImuSegment})
    needs: ClassVar[frozenset[str]] = frozenset({"imu"})
    Config: ClassVar[type | None] = None
    config_key: ClassVar[str | None] = None
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self) -> None:
        self.history = SensorHistory()
        self._last: Keyframe | None = None

    @classmethod
    def create(cls, config: None, context: FrontendContext) -> ImuFrontend:
        return cls()

    def push(self, m: Measurement) -> None:
        if isinstance(m, ImuSeries):
            self.history.push(m)

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        last, self._last = self._last, keyframe
        out = []
        if last is not None and self.history.imu is not None:
            out = imu_segments(self.history.imu, np.array([last.t_s, keyframe.t_s]),
                               first_key=last.key)
        self.history.forget(keyframe.t_s)
        return out

    def summary(self) -> FrontendSummary:
        return FrontendSummary()
