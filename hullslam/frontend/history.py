"""The recent past of the sensor series, as a front-end keeps it while the stream goes by."""

from __future__ import annotations

from hullslam.measurements import (
    DepthSeries,
    ImuSeries,
    Measurement,
    WheelSeries,
    series_concat,
    series_forget,
)


class SensorHistory:
    """Wheel, IMU and depth samples as they arrive (``push``), forgotten before a time
    (``forget``), so a long mission keeps only the window its front-end reads.

    ``wheels``, ``imu``, ``depth``: the samples kept (None until the first chunk of a kind).
    """

    def __init__(self) -> None:
        self.wheels: WheelSeries | None = None
        self.imu: ImuSeries | None = None
        self.depth: DepthSeries | None = None

    def push(self, m: Measurement) -> None:
        if isinstance(m, WheelSeries):
            self.wheels = series_concat(self.wheels, m)
        elif isinstance(m, ImuSeries):
            self.imu = series_concat(self.imu, m)
        elif isinstance(m, DepthSeries):
            self.depth = series_concat(self.depth, m)

    def forget(self, t_s: float) -> None:
        """Drop the samples before ``t_s``, keeping the last one before it (the samples
        bracketing ``t_s`` stay, for interpolation and for a wheel period ending after it)."""
        self.wheels, self.imu, self.depth = (series_forget(s, t_s) for s in
                                             (self.wheels, self.imu, self.depth))

