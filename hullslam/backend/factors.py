"""Custom factors of the hull graph, as numpy error functions with analytic Jacobians.

Each ``*_error`` function takes numpy poses (for speed ``scaled_between_error`` takes
gtsam.Pose3 and ``gyro_bias_rotation_error`` gtsam.Rot3) and returns (error, Jacobians); the
``*_factor`` functions wrap them in ``gtsam.CustomFactor``.
Pose Jacobians are with respect to GTSAM's Pose3 retraction T' = T Exp(xi), xi = (omega, v)
rotation first, i.e. R' = R Exp(omega), t' = t + R v.
For that perturbation:  d(R a)/d omega = -R [a]x,  d t/d v = R,  d(R^T b)/d omega = [R^T b]x.
The tests check every Jacobian against central differences of the same retraction.

The callbacks run on every relinearisation, so they avoid per-call work that does not depend on
the pose: the hull factor keeps the hull region it last found (a plane or the bilge cylinder,
``HullPatch``) and asks ``Hull.chart`` again only when the pose has left it. Where GTSAM has an
exact equivalent the factor is GTSAM's (gyro rotation, gravity direction); the numpy error
function stays as the reference the tests compare it with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from hullslam import HullSlamError
from hullslam.geometry.se3 import skew
from hullslam.hull.surface import Hull

E_Z = np.array([0.0, 0.0, 1.0])
# A factor keeps its hull region while the closest point is within this of the region's ends
# (the plane or the bilge cylinder continued a little). The hull is only C1 where the side or
# the bottom meets the bilge: the normal's derivative jumps from 0 to 1 / radius. A pose that
# sits on such a break (a lawn-mower lane at the bilge's start) flipped its factor between the
# two regions from one linearisation to the next, and iSAM2's Gauss-Newton steps went round a
# two-cycle, relinearising the whole graph on every update (benchmarks/backend, section 3).
# Continued by 5 mm, a region differs from the hull by under 1e-5 m in height and 2.5e-3 rad
# in normal (5 mm / the 2 m bilge radius), far inside the prior's sigmas.
EDGE_TOL_M = 0.005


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


@dataclass(frozen=True)
class HullPatch:
    """One region of the hull section, in closed form: a plane or the bilge cylinder.

    region: index into ``hull.surface.REGIONS``; g0: girth of the point the patch was made at,
    g_range: the region's girth interval (m); for a plane p0 (3,) is the surface point at g0
    (x = 0), e_g (3,) the girth direction and n (3,) the outward normal; for a
    bilge p0 is the point on the cylinder axis (x = 0), radius_m its radius and n_ends (2, 3)
    the outward normals at the two ends of the quarter circle.
    """

    region: int
    p0: np.ndarray
    e_g: np.ndarray
    n: np.ndarray
    g0: float
    g_range: tuple[float, float]
    radius_m: float
    n_ends: np.ndarray

    @classmethod
    def at(cls, hull: Hull, t: np.ndarray) -> HullPatch:
        """The region holding the closest surface point of t (3,), found by ``Hull.chart``."""
        _, g, _ = hull.chart(t)
        g = float(g)
        region = int(hull.region(g))
        br = hull.girth_breaks_m
        lo, hi = float(br[region]), float(br[region + 1])
        frame = hull.frame(0.0, g)
        p = hull.point(0.0, g)
        radius = hull.bilge_radius_m if region in (1, 3) else 0.0
        axis = p - radius * frame[:, 2]  # the cylinder axis (bilge) or the foot point (plane)
        ends = np.array([hull.normal(0.0, lo), hull.normal(0.0, hi)])
        return cls(region, axis, frame[:, 1].copy(), frame[:, 2].copy(), g, (lo, hi), radius,
                   ends)

    def local(self, t: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        """Height above the surface (m), outward normal n (3,) and dn/dt (3, 3) at t (3,), or
        None when the closest point of t is no longer in this region."""
        d = t - self.p0
        d[0] = 0.0  # the section does not depend on x
        if self.radius_m == 0.0:  # a plane: constant normal, girth along e_g
            g = self.g0 + float(self.e_g @ d)
            if not self.g_range[0] - EDGE_TOL_M <= g <= self.g_range[1] + EDGE_TOL_M:
                return None
            return float(self.n @ d), self.n, np.zeros((3, 3))
        rho = math.sqrt(d[1] * d[1] + d[2] * d[2])
        n = d / rho
        if min(float(self.n_ends[0] @ n), float(self.n_ends[1] @ n)) < -EDGE_TOL_M / rho:
            return None  # outside the quarter circle
        e_g = np.array([0.0, n[2], -n[1]])  # n x e_s
        # The normal turns with the position at curvature 1 / rho along the girth direction.
        return rho - self.radius_m, n, np.outer(e_g, e_g) / rho


def hull_surface_error(wTb: np.ndarray, hull: Hull, patch: HullPatch | None = None,
                       neighbour: HullPatch | None = None
                       ) -> tuple[np.ndarray, np.ndarray, HullPatch]:
    """Hull residual (3,), d/d xi (3, 6) and the hull region used (pass it to the next call).

    patch: the region this factor used last; neighbour: one to try next (e.g. the previous
    keyframe's), before asking ``Hull.chart``.

    err[0]: height of the body origin above the surface along the outward normal n (m);
    err[1:3]: x, y of the normal in the body frame, R^T n (sin of the tilt, ~rad): zero when
    body z is the outward normal. On a bilge n turns with the position at curvature
    1 / (radius + height) along the girth direction e_g: dn/dt = e_g e_g^T / (r + h).
    """
    R, t = wTb[:3, :3], wTb[:3, 3]
    local = None if patch is None else patch.local(t)
    if local is None and neighbour is not None:
        patch, local = neighbour, neighbour.local(t)
    if local is None:  # first call, or the pose moved to another region
        patch = HullPatch.at(hull, t)
        local = patch.local(t)
        if local is None:
            raise HullSlamError(f"hull factor: no hull region holds the point {t.tolist()} "
                                "(far inside the hull?)")
    h, n, dn_dt = local
    m = R.T @ n
    J = np.empty((3, 6))
    J[0, :3] = 0.0
    J[0, 3:] = n @ R
    J[1, :3] = (0.0, -m[2], m[1])  # rows 0, 1 of [m]x
    J[2, :3] = (m[2], 0.0, -m[0])
    J[1:, 3:] = (R.T @ dn_dt @ R)[:2]
    return np.array([h, m[0], m[1]]), J, patch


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


def depth_bias_error(wTb: np.ndarray, bias_m: float, lever_b: np.ndarray, depth_m: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth residual with the sensor's offset (1,): depth(wTb) + bias - measured, with
    d/d xi (1, 6) and d/d bias (1, 1). The sensor reads true depth + bias + white noise."""
    err, J = depth_error(wTb, lever_b, depth_m - bias_m)
    return err, J, np.ones((1, 1))


def scaled_between_error(wTb1: gtsam.Pose3, wTb2: gtsam.Pose3, zeta: np.ndarray, ratio: float
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Between residual of an odometry whose increments are 1 / ratio times the true motion
    (6,), with d/d xi1, d/d xi2 (6, 6) and d/d ratio (6, 1). The poses are gtsam.Pose3 (this
    runs on every relinearisation of every wheel factor; GTSAM's own Pose3 algebra is half the
    cost of numpy matrices here).

    zeta (6,): Log of the measured b1Tb2 (rotation first). Creep scales the wheel speed and the
    turn rate alike, so a measured increment is Exp(xi_true / ratio) (ratio = 1 / (1 + s) for
    wheels that over-read by s): the prediction scales it back, Z = Exp(ratio zeta), and the
    residual is Log(Z^-1 T1^-1 T2), GTSAM's BetweenFactorPose3 residual at ratio 1. In the
    ratio the residual is linear to first order (Gauss-Newton's model of it is exact but for
    the Log), which over-read fractions s or bounded reparametrisations of s are not. With
    E = Z^-1 T12 and e = Log E: d e/d xi2 = Jr^-1(e); d e/d xi1 = -Jr^-1(e) Ad(T12^-1); and
    since Z(ratio + d) = Z Exp(d zeta) exactly (same direction):
    d e/d ratio = -Jr^-1(e) Ad(E^-1) zeta.
    """
    T12 = wTb1.between(wTb2)
    E = gtsam.Pose3.Expmap(zeta * ratio).between(T12)
    Jinv = gtsam.Pose3.LogmapDerivative(E)
    J1 = -Jinv @ T12.inverse().AdjointMap()
    Jr = -(Jinv @ (E.inverse().AdjointMap() @ zeta))[:, None]
    return gtsam.Pose3.Logmap(E), J1, Jinv, Jr


def interval_error(x: float, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """How far x lies outside [lo, hi] (1,) and its derivative (1, 1): zero inside, linear
    outside (a hinge: each piece is linear, so Gauss-Newton's model of it is exact)."""
    if x < lo:
        return np.array([x - lo]), np.ones((1, 1))
    if x > hi:
        return np.array([x - hi]), np.ones((1, 1))
    return np.zeros(1), np.zeros((1, 1))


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


def depth_factor(key: int, depth_m: float, sigma_m: float, lever_b: np.ndarray,
                 bias_key: int | None = None) -> gtsam.CustomFactor:
    """Depth of the sensor at lever_b; with ``bias_key`` (a 1-vector state, m) the sensor's
    constant offset is estimated: depth(x) + b = measured + white noise of sigma_m."""
    lever = np.asarray(lever_b, dtype=float)
    noise = gtsam.noiseModel.Isotropic.Sigma(1, sigma_m)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        err, J = depth_error(_pose(values, this.keys()[0]), lever, depth_m)
        if H is not None:
            H[0] = J
        return err

    def error_biased(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None
                     ) -> np.ndarray:
        kp, kb = this.keys()
        err, J, Jb = depth_bias_error(_pose(values, kp), float(values.atVector(kb)[0]), lever,
                                      depth_m)
        if H is not None:
            H[0], H[1] = J, Jb
        return err

    if bias_key is None:
        return gtsam.CustomFactor(noise, [key], error)
    return gtsam.CustomFactor(noise, [key, bias_key], error_biased)


def scaled_between_factor(key1: int, key2: int, ratio_key: int, b1Tb2: np.ndarray,
                          noise: gtsam.noiseModel.Base) -> gtsam.CustomFactor:
    """Odometry from key1 to key2 measured by a source whose increments are 1 / ratio times the
    motion, ratio the 1-vector state at ratio_key (wheel creep); see ``scaled_between_error``."""
    zeta = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(np.asarray(b1Tb2, dtype=float))))

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        k1, k2, kr = this.keys()
        err, J1, J2, Jr = scaled_between_error(values.atPose3(k1), values.atPose3(k2), zeta,
                                               float(values.atVector(kr)[0]))
        if H is not None:
            H[0], H[1], H[2] = J1, J2, Jr
        return err

    return gtsam.CustomFactor(noise, [key1, key2, ratio_key], error)


def interval_factor(key: int, lo: float, hi: float, sigma: float) -> gtsam.CustomFactor:
    """A 1-vector state inside [lo, hi]: free inside, beyond it ``interval_error`` / sigma."""
    noise = gtsam.noiseModel.Isotropic.Sigma(1, sigma)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        err, J = interval_error(float(values.atVector(this.keys()[0])[0]), lo, hi)
        if H is not None:
            H[0] = J
        return err

    return gtsam.CustomFactor(noise, [key], error)


def hull_surface_factor(key: int, hull: Hull, sigma_height_m: float, sigma_tilt_rad: float,
                        latest: list[HullPatch | None] | None = None) -> gtsam.CustomFactor:
    """Body on the hull surface. latest: a one-element list shared by the factors of one graph,
    holding the region any of them used last (a new keyframe is almost always in the region
    of the previous one, which saves the chart lookup)."""
    noise = gtsam.noiseModel.Diagonal.Sigmas(
        np.array([sigma_height_m, sigma_tilt_rad, sigma_tilt_rad]))
    patch: list[HullPatch | None] = [None]  # the region this factor found last
    shared = [None] if latest is None else latest

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        err, J, patch[0] = hull_surface_error(_pose(values, this.keys()[0]), hull, patch[0],
                                              shared[0])
        shared[0] = patch[0]
        if H is not None:
            H[0] = J
        return err

    return gtsam.CustomFactor(noise, [key], error)


def rotation_between_factor(key1: int, key2: int, b1Rb2: np.ndarray, cov: np.ndarray
                            ) -> gtsam.NonlinearFactor:
    """Relative rotation (gyro preintegration) between two Pose3 states; cov (3, 3).

    GTSAM's own BetweenFactorPose3 with no information on the translation: the rotation part
    of Pose3's between residual is exactly Log(b1Rb2^T R1^T R2) (``rotation_between_error``)
    and its rows do not depend on the translations, so a square-root information [[L, 0],
    [0, 0]] (L^T L = cov^-1) gives the rotation-only factor in C++, with no Python callback.
    """
    L = np.linalg.cholesky(np.linalg.inv(0.5 * (cov + cov.T))).T  # upper triangular
    R = np.zeros((6, 6))
    R[:3, :3] = L
    noise = gtsam.noiseModel.Gaussian.SqrtInformation(R, False)  # not "smart": keep the zeros
    meas = gtsam.Pose3(gtsam.Rot3(np.asarray(b1Rb2, dtype=float)), np.zeros(3))
    return gtsam.BetweenFactorPose3(key1, key2, meas, noise)


def gyro_bias_rotation_error(wRb1: gtsam.Rot3, wRb2: gtsam.Rot3, b1Rb2: gtsam.Rot3,
                             d_rot_d_bias: np.ndarray, bias_rad_s: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gyro rotation residual with a constant gyro bias b (3,) (rad/s, body frame) as a state:
    Log(M^T R1^T R2) (3,) with M = b1Rb2 Exp(J b), and d/d xi1, d/d xi2 (3, 6), d/d b (3, 3).
    The rotations are gtsam.Rot3 (this runs on every relinearisation of every gyro factor;
    with GTSAM's own Rot3 algebra it took 0.6 of the time it took on numpy matrices).

    b1Rb2 and J = d_rot_d_bias (3, 3) come from ``imu.preintegrate_rotation`` of the raw gyro
    (integrated at b = 0; M is the first-order correction for the bias, the standard on-
    manifold preintegration result). With E = M^T R1^T R2 and e = Log E: d e/d xi2 = Jr^-1(e),
    d e/d xi1 = -Jr^-1(e) R2^T R1 as for ``rotation_between_error``, and since
    Exp(J (b + d)) = Exp(J b) Exp(Jr(J b) J d), M^T turns by Exp(-Jr(J b) J d) on the left:
    d e/d b = -Jr^-1(e) E^T Jr(J b) J.
    """
    phi = d_rot_d_bias @ bias_rad_s
    R12 = wRb1.between(wRb2)
    E = b1Rb2.compose(gtsam.Rot3.Expmap(phi)).between(R12)
    err = gtsam.Rot3.Logmap(E)
    Jinv = gtsam.Rot3.LogmapDerivative(err)
    J1 = np.zeros((3, 6))
    J2 = np.zeros((3, 6))
    J1[:, :3] = -Jinv @ R12.inverse().matrix()
    J2[:, :3] = Jinv
    Jb = -Jinv @ E.inverse().matrix() @ gtsam.Rot3.ExpmapDerivative(phi) @ d_rot_d_bias
    return err, J1, J2, Jb


def gyro_bias_rotation_factor(key1: int, key2: int, bias_key: int, b1Rb2: np.ndarray,
                              d_rot_d_bias: np.ndarray, cov: np.ndarray) -> gtsam.CustomFactor:
    """Relative rotation from the gyro between two Pose3 states, corrected by the gyro-bias
    state at bias_key (a 3-vector, rad/s); cov (3, 3): the white noise and only the part of
    the bias the state does not follow. See ``gyro_bias_rotation_error``."""
    meas = gtsam.Rot3(np.asarray(b1Rb2, dtype=float))
    jac = np.asarray(d_rot_d_bias, dtype=float)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        k1, k2, kb = this.keys()
        err, J1, J2, Jb = gyro_bias_rotation_error(
            values.atPose3(k1).rotation(), values.atPose3(k2).rotation(), meas, jac,
            values.atVector(kb))
        if H is not None:
            H[0], H[1], H[2] = J1, J2, Jb
        return err

    noise = gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov + cov.T))
    return gtsam.CustomFactor(noise, [key1, key2, bias_key], error)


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
