"""Constraints: what front-ends produce and back-ends consume (numpy only, never gtsam).

Keys are keyframe indices k = 0, 1, 2, ... in time order. Poses are 4 x 4 homogeneous matrices of
the body B in the world frame W (the ship frame when the hull is known, else the plate frame).
Covariances of poses are 6 x 6 in GTSAM's Pose3 tangent order: rotation first (rx, ry, rz in
rad), then translation (tx, ty, tz in m), both expressed in the body frame of the later pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Keyframe:
    """A state of the back-end: key k at time t_s (s)."""

    key: int
    t_s: float


@dataclass(frozen=True)
class PosePrior:
    """Known pose of keyframe ``key`` (e.g. the start at a known weld line): wTb (4, 4)."""

    key: int
    wTb: np.ndarray
    cov: np.ndarray  # (6, 6), rotation first


@dataclass(frozen=True)
class Odometry:
    """Relative motion from keyframe key1 to key2 measured by one source.

    b1Tb2: pose of the body at key2 in the body frame at key1 (4, 4). ``source`` names the
    front-end ("sonar", "wheels", ...), so a back-end can use or compare sources separately.
    """

    key1: int
    key2: int
    b1Tb2: np.ndarray
    cov: np.ndarray  # (6, 6), rotation first
    source: str


@dataclass(frozen=True)
class DepthPrior:
    """Measured depth (-z in the ship frame) of a sensor at ``lever_b`` (3,) m in the body frame."""

    key: int
    depth_m: float
    sigma_m: float
    lever_b: np.ndarray


@dataclass(frozen=True)
class HullSurfacePrior:
    """The body origin lies on the hull surface and body z along its outward normal."""

    key: int
    sigma_height_m: float
    sigma_tilt_rad: float


@dataclass(frozen=True)
class ImuSegment:
    """Raw IMU samples between two keyframes, for the back-end to preintegrate.

    t_s: (N,) s; gyro: (N, 3) rad/s; accel: (N, 3) m/s^2 specific force; both in the body frame.
    """

    key1: int
    key2: int
    t_s: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class LandmarkObservation:
    """An object seen from keyframe ``key``: bearing (rad, left +) and slant range (m) in the
    sonar frame, with covariance (2, 2) of (bearing, range)."""

    key: int
    landmark_id: str
    bearing_rad: float
    range_m: float
    cov: np.ndarray


@dataclass(frozen=True)
class LandmarkPrior:
    """Known position of landmark ``landmark_id`` (an object of the a-priori map, objects.yaml):
    w_p (3,) m in the world frame, cov (3, 3) m^2. Sent once, with or before the landmark's
    first LandmarkObservation."""

    landmark_id: str
    w_p: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class LoopClosure:
    """A relative pose between a revisited keyframe pair, to be used with a robust kernel."""

    key1: int
    key2: int
    b1Tb2: np.ndarray
    cov: np.ndarray  # (6, 6), rotation first
    score: float


Constraint = (
    PosePrior | Odometry | DepthPrior | HullSurfacePrior | ImuSegment | LandmarkObservation
    | LandmarkPrior | LoopClosure
)


def planar_covariance(cov_xy_yaw: np.ndarray, sigma_out_of_plane: tuple[float, float, float]
                      ) -> np.ndarray:
    """Lift a planar covariance of (x, y, yaw) to the 6 x 6 Pose3 order (rx, ry, rz, tx, ty, tz).

    sigma_out_of_plane: (roll rad, pitch rad, z m) standard deviations for what the planar source
    does not measure.
    """
    cov = np.zeros((6, 6))
    cov[0, 0], cov[1, 1], cov[5, 5] = np.square(sigma_out_of_plane)
    idx = [3, 4, 2]  # x, y, yaw in Pose3 tangent order
    cov[np.ix_(idx, idx)] = cov_xy_yaw
    return cov
