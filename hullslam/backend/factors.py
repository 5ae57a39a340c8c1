"""Custom factors of the hull graph, as numpy error functions with analytic Jacobians.

Each ``*_error`` function takes numpy poses and returns (error, Jacobians); the ``*_factor``
functions wrap them in ``gtsam.CustomFactor``. Pose Jacobians are with respect to GTSAM's Pose3
retraction T' = T Exp(xi), xi = (omega, v) rotation first, i.e. R' = R Exp(omega), t' = t + R v.
For that perturbation:  d(R a)/d omega = -R [a]x,  d t/d v = R,  d(R^T b)/d omega = [R^T b]x.
The tests check every Jacobian against central differences of the same retraction.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from hullslam.hull.surface import Hull

E_Z = np.array([0.0, 0.0, 1.0])


def skew(a: np.ndarray) -> np.ndarray:
    """[a]x, the cross-product matrix of a (3,)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix (angle below pi)."""
    return np.asarray(gtsam.Rot3.Logmap(gtsam.Rot3(R)))


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian of SO(3) at phi (3,): d Log(R Exp(d)) / d d = Jr^-1(Log R)."""
    theta = float(np.linalg.norm(phi))
    W = skew(phi)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * W + W @ W / 12.0
    c = 1.0 / theta ** 2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) + 0.5 * W + c * (W @ W)


# --- error functions -------------------------------------------------------------------------
def depth_error(wTb: np.ndarray, lever_b: np.ndarray, depth_m: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Depth residual (1,) predicted - measured, of the sensor at lever_b, and d/d xi (1, 6).

    depth = -z of w_p = t + R lever_b in the ship frame (z up, z = 0 at the waterline).
    """
    R, t = wTb[:3, :3], wTb[:3, 3]
    err = np.array([-(t + R @ lever_b)[2] - depth_m])
    J = np.concatenate([E_Z @ R @ skew(lever_b), -E_Z @ R])[None, :]
    return err, J


def hull_surface_error(wTb: np.ndarray, hull: Hull) -> tuple[np.ndarray, np.ndarray]:
    """Hull residual (3,) and d/d xi (3, 6).

    err[0]: height of the body origin above the surface along the outward normal n (m);
    err[1:3]: x, y of the normal in the body frame, R^T n (sin of the tilt, ~rad): zero when
    body z is the outward normal. On a bilge n turns with the position at curvature
    1 / (radius + height) along the girth direction e_g: dn/dt = e_g e_g^T / (r + h).
    """
    R, t = wTb[:3, :3], wTb[:3, 3]
    s, g, h = hull.chart(t)
    frame = hull.frame(s, g)
    e_g, n = frame[:, 1], frame[:, 2]
    region = int(hull.region(g))
    curvature = 1.0 / (hull.bilge_radius_m + float(h)) if region in (1, 3) else 0.0
    dn_dt = curvature * np.outer(e_g, e_g)
    m = R.T @ n
    err = np.array([float(h), m[0], m[1]])
    J = np.zeros((3, 6))
    J[0, 3:] = n @ R
    J[1:, :3] = skew(m)[:2]
    J[1:, 3:] = (R.T @ dn_dt @ R)[:2]
    return err, J


def rotation_between_error(wTb1: np.ndarray, wTb2: np.ndarray, b1Rb2: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation-only between residual Log(b1Rb2_meas^T R1^T R2) (3,) and d/d xi1, d/d xi2."""
    R1, R2 = wTb1[:3, :3], wTb2[:3, :3]
    err = so3_log(b1Rb2.T @ R1.T @ R2)
    Jinv = right_jacobian_inv(err)
    J1 = np.zeros((3, 6))
    J2 = np.zeros((3, 6))
    J1[:, :3] = -Jinv @ R2.T @ R1
    J2[:, :3] = Jinv
    return err, J1, J2


def bearing_range_error(wTb: np.ndarray, w_l: np.ndarray, bTs: np.ndarray, bearing_rad: float,
                        range_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sonar bearing (left +, about sonar z) and slant range residuals (2,) of a point landmark
    w_l (3,), with d/d xi (2, 6) and d/d w_l (2, 3). bTs: sonar in body (4, 4)."""
    R, t = wTb[:3, :3], wTb[:3, 3]
    Rbs, tbs = bTs[:3, :3], bTs[:3, 3]
    p_b = R.T @ (w_l - t)
    p_s = Rbs.T @ (p_b - tbs)
    rho2 = p_s[0] ** 2 + p_s[1] ** 2
    r = float(np.linalg.norm(p_s))
    bearing = math.atan2(p_s[1], p_s[0])
    d_bearing = (bearing - bearing_rad + math.pi) % (2.0 * math.pi) - math.pi
    err = np.array([d_bearing, r - range_m])
    D = np.vstack([np.array([-p_s[1], p_s[0], 0.0]) / rho2, p_s / r])  # d(b, r)/d p_s
    A = D @ Rbs.T  # d(b, r)/d p_b
    J_pose = np.hstack([A @ skew(p_b), -A])
    J_l = A @ R.T
    return err, J_pose, J_l


# --- gtsam wrappers --------------------------------------------------------------------------
def _pose(values: gtsam.Values, key: int) -> np.ndarray:
    return values.atPose3(key).matrix()


def depth_factor(key: int, depth_m: float, sigma_m: float, lever_b: np.ndarray
                 ) -> gtsam.CustomFactor:
    lever = np.asarray(lever_b, dtype=float)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        err, J = depth_error(_pose(values, this.keys()[0]), lever, depth_m)
        if H is not None:
            H[0] = J
        return err

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(1, sigma_m), [key], error)


def hull_surface_factor(key: int, hull: Hull, sigma_height_m: float, sigma_tilt_rad: float
                        ) -> gtsam.CustomFactor:
    noise = gtsam.noiseModel.Diagonal.Sigmas(
        np.array([sigma_height_m, sigma_tilt_rad, sigma_tilt_rad]))

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        err, J = hull_surface_error(_pose(values, this.keys()[0]), hull)
        if H is not None:
            H[0] = J
        return err

    return gtsam.CustomFactor(noise, [key], error)


def rotation_between_factor(key1: int, key2: int, b1Rb2: np.ndarray, cov: np.ndarray
                            ) -> gtsam.CustomFactor:
    """Relative rotation (gyro preintegration) between two Pose3 states; cov (3, 3)."""
    meas = np.asarray(b1Rb2, dtype=float)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        k1, k2 = this.keys()
        err, J1, J2 = rotation_between_error(_pose(values, k1), _pose(values, k2), meas)
        if H is not None:
            H[0], H[1] = J1, J2
        return err

    return gtsam.CustomFactor(gtsam.noiseModel.Gaussian.Covariance(cov), [key1, key2], error)


def bearing_range_factor(pose_key: int, landmark_key: int, bTs: np.ndarray, bearing_rad: float,
                         range_m: float, noise: gtsam.noiseModel.Base) -> gtsam.CustomFactor:
    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        kp, kl = this.keys()
        err, Jp, Jl = bearing_range_error(_pose(values, kp), np.asarray(values.atPoint3(kl)),
                                          bTs, bearing_rad, range_m)
        if H is not None:
            H[0], H[1] = Jp, Jl
        return err

    return gtsam.CustomFactor(noise, [pose_key, landmark_key], error)


def gravity_factor(key: int, up_b: np.ndarray, sigma_rad: float) -> gtsam.NonlinearFactor:
    """Attitude from the accelerometer: the measured up direction in the body frame (3,)
    must map to the ship frame's +z (GTSAM's AttitudeFactorPose3, 2-D error)."""
    return gtsam.AttitudeFactorPose3(key, gtsam.Unit3(E_Z), gtsam.noiseModel.Isotropic.Sigma(
        2, sigma_rad), gtsam.Unit3(np.asarray(up_b, dtype=float)))
