"""Gyro rotation preintegration and the accelerometer's gravity direction (numpy only).

The crawler moves at ~0.1 m/s with accelerations below 0.05 m/s^2, so the specific force is
gravity to within ~0.3 deg: the mean accelerometer reading over a keyframe interval is an
attitude measurement (roll/pitch w.r.t. gravity), and the gyro gives the relative rotation.
Velocity and accelerometer bias states (a full ImuFactor) would add nothing observable at
these speeds; see benchmarks/backend/README.md for the measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hullslam.constraints import ImuSegment

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class PreintegratedRotation:
    """b1Rb2 (3, 3) from the gyro, its covariance (3, 3) (right perturbation at b2, rad^2), and
    the mean up direction in body 2 up_b2 (3,) with the deviation of |mean specific force| from
    g (m/s^2), a measure of how quasi-static the interval was."""

    b1Rb2: np.ndarray
    cov: np.ndarray
    up_b2: np.ndarray | None
    dynamic_mps2: float


def preintegrate_rotation(segment: ImuSegment, gyro_noise_rad_s_rthz: float,
                          gyro_bias_rad_s: float) -> PreintegratedRotation:
    """Integrate a segment's gyro (midpoint rule) with first-order covariance propagation.

    Each step: dR <- dR Exp(w dt), cov <- E^T cov E + Jr (sigma^2 dt) Jr^T with E = Exp(w dt);
    an uncompensated constant bias adds (bias T)^2 per axis.
    """
    t = np.asarray(segment.t_s, dtype=float)
    gyro = np.asarray(segment.gyro, dtype=float)
    accel = np.asarray(segment.accel, dtype=float)
    R = np.eye(3)
    cov = np.zeros((3, 3))
    rots = [R]  # body at sample k in body 1
    for k in range(len(t) - 1):
        dt = t[k + 1] - t[k]
        phi = 0.5 * (gyro[k] + gyro[k + 1]) * dt
        E = Rotation.from_rotvec(phi).as_matrix()
        Jr = _right_jacobian(phi)
        cov = E.T @ cov @ E + Jr @ Jr.T * (gyro_noise_rad_s_rthz ** 2 * dt)
        R = R @ E
        rots.append(R)
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    cov = cov + np.eye(3) * (gyro_bias_rad_s * duration) ** 2 + np.eye(3) * 1e-12
    up, dynamic = None, math.inf
    if len(t):
        f_b2 = np.einsum("ji,njk,nk->ni", R, np.asarray(rots), accel)  # R^T R_k a_k
        mean = f_b2.mean(axis=0)
        norm = float(np.linalg.norm(mean))
        if norm > 0.0:
            up, dynamic = mean / norm, abs(norm - GRAVITY_MPS2)
    return PreintegratedRotation(R, cov, up, dynamic)


def _right_jacobian(phi: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(phi))
    W = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if theta < 1e-6:
        return np.eye(3) - 0.5 * W
    return (np.eye(3) - (1.0 - math.cos(theta)) / theta ** 2 * W
            + (theta - math.sin(theta)) / theta ** 3 * W @ W)
