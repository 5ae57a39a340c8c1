"""The recent past of the sensor series, as a front-end keeps it while the stream goes by."""

from __future__ import annotations

from hullslam.measurements import (
    DepthSeries,
    ImuSeries,
    Measurement,
    Series,
    WheelSeries,
    series_concat,
    series_forget,
    series_join,
)


class SensorHistory:
    """Wheel, IMU and depth samples as they arrive (``push``), forgotten before a time
    (``forget``), so a long mission keeps only the window its front-end reads.

    ``wheels``, ``imu``, ``depth``: the samples kept (None until the first chunk of a kind).
    Chunks are joined when a series is read, not as they arrive (once per keyframe rather
    than once per frame).
    """

    def __init__(self) -> None:
        self._series: dict[type, Series | None] = dict.fromkeys(_KINDS)
        self._pending: dict[type, list[Series]] = {k: [] for k in _KINDS}

    def push(self, m: Measurement) -> None:
        if type(m) in self._pending:
            self._pending[type(m)].append(m)

    def _get(self, kind: type) -> Series | None:
        pending = self._pending[kind]
        if pending:
            joined = pending[0] if len(pending) == 1 else series_join(pending)
            self._series[kind] = series_concat(self._series[kind], joined)
            pending.clear()
        return self._series[kind]

    @property
    def wheels(self) -> WheelSeries | None:
        return self._get(WheelSeries)

    @property
    def imu(self) -> ImuSeries | None:
        return self._get(ImuSeries)

    @property
    def depth(self) -> DepthSeries | None:
        return self._get(DepthSeries)

    def forget(self, t_s: float) -> None:
        """Drop the samples before ``t_s``, keeping the last one before it (the samples
        bracketing ``t_s`` stay, for interpolation and for a wheel period ending after it)."""
        for kind in _KINDS:
            self._series[kind] = series_forget(self._get(kind), t_s)


_KINDS = (WheelSeries, ImuSeries, DepthSeries)

