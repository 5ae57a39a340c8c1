"""Gyro rotation preintegration and the accelerometer's gravity direction (numpy only).

The crawler moves at ~0.1 m/s with accelerations below 0.05 m/s^2, so the specific force is
gravity to within ~0.3 deg: the mean accelerometer reading over a keyframe interval is an
attitude measurement (roll/pitch w.r.t. gravity), and the gyro gives the relative rotation,
with its first-order derivative with respect to a constant gyro bias for the back-end's bias
state (``imu.gyro_bias_state``).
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
    g (m/s^2), a measure of how quasi-static the interval was.

    d_rot_d_bias (3, 3): how b1Rb2 moves with a constant gyro bias b (rad/s, body frame; the
    gyro reads true rate + b), to first order and as a right perturbation: integrating the
    gyro minus b gives b1Rb2 Exp(d_rot_d_bias b). The integration itself is at b = 0 (the raw
    gyro), which the first order covers: |d_rot_d_bias b| is ~ T |b|, 2e-4 rad for 2 s at
    the simulator's 20 deg/h, so the neglected second order is ~1e-8 rad.
    """

    b1Rb2: np.ndarray
    cov: np.ndarray
    up_b2: np.ndarray | None
    dynamic_mps2: float
    d_rot_d_bias: np.ndarray


def preintegrate_rotation(segment: ImuSegment, gyro_noise_rad_s_rthz: float,
                          gyro_bias_rad_s: float) -> PreintegratedRotation:
    """Integrate a segment's gyro (midpoint rule) with first-order covariance propagation and
    the bias Jacobian.

    Each step: dR <- dR Exp(w dt), cov <- E^T cov E + Jr (sigma^2 dt) Jr^T with E = Exp(w dt);
    an uncompensated constant bias adds (bias T)^2 per axis (pass 0 where the bias is a state).
    A white error n in step k's rotation vector, Exp(w dt + n) = Exp(w dt) Exp(Jr n), reaches the
    end as R_N Exp(R_N^T R_k Jr_k n) with R_k the body after step k in body 1. So, unrolled, the
    covariance is R_N^T (sum_k R_k Jr_k Jr_k^T R_k^T sigma^2 dt_k) R_N, and a bias, the error
    n = -b dt_k in every step, gives d_rot_d_bias = -R_N^T sum_k R_k Jr_k dt_k (the standard
    on-manifold preintegration result, the recursion J <- E^T J - Jr dt unrolled). That is how
    both are computed: the rotations are chained one by one, the rest vectorised.
    """
    t = np.asarray(segment.t_s, dtype=float)
    gyro = np.asarray(segment.gyro, dtype=float)
    accel = np.asarray(segment.accel, dtype=float)
    dt = np.diff(t)
    phi = 0.5 * (gyro[:-1] + gyro[1:]) * dt[:, None]  # (N-1, 3) rotation of each step
    steps = Rotation.from_rotvec(phi).as_matrix()
    rots = np.empty((len(t), 3, 3))  # body at sample k in body 1
    rots[0] = np.eye(3)
    for k, E in enumerate(steps):
        rots[k + 1] = rots[k] @ E
    R = rots[-1]
    Jr = _right_jacobian(phi)
    A = rots[1:] @ Jr  # R_k Jr_k: an error of step k seen in body 1
    Q = np.einsum("nij,nkj,n->ik", A, A, gyro_noise_rad_s_rthz ** 2 * dt)
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    cov = R.T @ Q @ R + np.eye(3) * ((gyro_bias_rad_s * duration) ** 2 + 1e-12)
    d_rot_d_bias = -R.T @ np.einsum("nij,n->ij", A, dt)
    up, dynamic = None, math.inf
    if len(t):
        f_b2 = np.einsum("ji,njk,nk->ni", R, rots, accel)  # R^T R_k a_k
        mean = f_b2.mean(axis=0)
        norm = float(np.linalg.norm(mean))
        if norm > 0.0:
            up, dynamic = mean / norm, abs(norm - GRAVITY_MPS2)
    return PreintegratedRotation(R, cov, up, dynamic, d_rot_d_bias)


def _right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobians of SO(3) at rotation vectors phi (N, 3), shape (N, 3, 3)."""
    theta = np.linalg.norm(phi, axis=1)
    W = np.zeros((len(phi), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    W = W - W.transpose(0, 2, 1)
    small = theta < 1e-6
    th = np.where(small, 1.0, theta)
    a = np.where(small, 0.5, (1.0 - np.cos(th)) / th ** 2)
    b = np.where(small, 1.0 / 6.0, (th - np.sin(th)) / th ** 3)
    return np.eye(3) - a[:, None, None] * W + b[:, None, None] * (W @ W)
