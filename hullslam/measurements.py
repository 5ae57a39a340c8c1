"""Sensor measurements as columnar, time-ordered series (frozen dataclasses of numpy arrays).

A mission has thousands of wheel and IMU samples; columns keep them fast to simulate, write,
read and integrate. Times are seconds from the start of the recording.
"""

from __future__ import annotations

from dataclasses import dataclass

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
