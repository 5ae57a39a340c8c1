"""Sensor measurements as columnar, time-ordered series (frozen dataclasses of numpy arrays).

A mission has thousands of wheel and IMU samples; columns keep them fast to simulate, write,
read and integrate. Times are seconds from the start of the recording.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class WheelSeries:
    """Wheel and steering encoders; all arrays shape (N,).

    v_front/v_left/v_right: wheel surface speeds in m/s as the encoders report them (slip makes
    them exceed the robot's speed). steer: front wheel steering angle in rad, left positive.
    """

    t: np.ndarray
    v_front: np.ndarray
    v_left: np.ndarray
    v_right: np.ndarray
    steer: np.ndarray


@dataclass(frozen=True)
class ImuSeries:
    """IMU samples in the body frame B (x forward, y left, z out of the hull).

    gyro: angular rate (N, 3) rad/s; accel: specific force (N, 3) m/s^2 (gravity included: at
    rest the accelerometer reads +g upwards); quat: the IMU's orientation output (N, 4) as
    x, y, z, w of the rotation local-level <- body, roll/pitch referenced to gravity and yaw
    drifting (no magnetometer), or None when the IMU gives no orientation.
    """

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    quat: np.ndarray | None


@dataclass(frozen=True)
class DepthSeries:
    """Pressure depth below the waterline in m, shape (N,)."""

    t: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class SonarFrame:
    """One polar sonar image: frame ``index`` (its row in the recording) at time ``t`` (s).

    image: (n_range_bins, n_beams) uint8 or uint16, row 0 the nearest range bin, column 0 the
    leftmost beam (ARCHITECTURE.md).
    """

    index: int
    t: float
    image: np.ndarray


Series = WheelSeries | ImuSeries | DepthSeries


class SensorStreams(Protocol):
    """Something holding a mission's sensor series (a recording, a front-end's history)."""

    wheels: WheelSeries | None
    imu: ImuSeries | None
    depth: DepthSeries | None
# What a measurement stream yields, in time order: a sensor series chunk holds the samples since
# the previous chunk of its kind; a frame follows the chunks up to its time.
Measurement = SonarFrame | WheelSeries | ImuSeries | DepthSeries
# The kind of each measurement type, as dataset parts and front-end ``needs`` name them.
KINDS: dict[type, str] = {SonarFrame: "sonar", WheelSeries: "wheels", ImuSeries: "imu",
                          DepthSeries: "depth"}


def series_slice(series: Series, lo: int, hi: int) -> Series:
    """Samples lo:hi of a series, or of any dataclass of per-sample columns (views)."""
    return type(series)(**{f.name: None if getattr(series, f.name) is None
                           else getattr(series, f.name)[lo:hi] for f in fields(series)})


def series_join(parts: Sequence[Series]) -> Series:
    """The samples of ``parts`` one after the other (the same type: a series, or any
    dataclass of per-sample columns)."""
    return type(parts[0])(**{f.name: None if getattr(parts[0], f.name) is None else
                             np.concatenate([getattr(p, f.name) for p in parts])
                             for f in fields(parts[0])})


def series_concat(a: Series | None, b: Series) -> Series:
    """The samples of ``a`` followed by those of ``b``; ``a`` None gives ``b``."""
    return b if a is None else series_join((a, b))


def series_forget(series: Series | None, t_s: float) -> Series | None:
    """The samples from the last one before ``t_s`` on (those bracketing ``t_s`` stay, for
    interpolation and for a wheel period that ends after it); None stays None."""
    if series is None:
        return None
    first = max(int(np.searchsorted(series.t, t_s, side="left")) - 1, 0)
    return series if first == 0 else series_slice(series, first, len(series.t))


def interleave(frame_t: np.ndarray, frame: Callable[[int], np.ndarray],
               series: Sequence[Series]) -> Iterator[Measurement]:
    """The time-ordered stream of a mission: before frame k (at frame_t[k]), each series'
    samples with t <= frame_t[k] not yet given, as one chunk per series; after the last
    frame, what remains. ``frame(k)`` gives image k and is called in order, once each."""
    given = [0] * len(series)
    cuts = [np.searchsorted(s.t, frame_t, side="right") for s in series]
    for k, t in enumerate(frame_t):
        for i, s in enumerate(series):
            if cuts[i][k] > given[i]:
                yield series_slice(s, given[i], int(cuts[i][k]))
                given[i] = int(cuts[i][k])
        yield SonarFrame(k, float(t), frame(k))
    for i, s in enumerate(series):
        if len(s.t) > given[i]:
            yield series_slice(s, given[i], len(s.t))


def aligned(stream: Iterable[Measurement], ends: dict[str, float]) -> Iterator[Measurement]:
    """The stream with each frame held back until every sensor series has delivered a sample
    at or after the frame's time, or its last sample (``ends``: kind -> time of its last
    sample). So whoever takes a frame has the samples that bracket its time: interpolation at
    the frame and a wheel period that ends after it need no look-ahead. Sensor chunks pass at
    once; frames keep their order."""
    held: deque[SonarFrame] = deque()
    mark = dict.fromkeys(ends, -math.inf)
    for m in stream:
        if isinstance(m, SonarFrame):
            held.append(m)
        else:
            if len(m.t):
                mark[KINDS[type(m)]] = float(m.t[-1])
            yield m
        while held and all(mark[k] >= min(held[0].t, end) for k, end in ends.items()):
            yield held.popleft()
    yield from held
