"""Rigid transforms as 4 x 4 homogeneous matrices (numpy only; the back-end converts to gtsam).

Names carry frames: ``aTb`` maps points in frame b to frame a; ``b1Tb2`` is the pose of b2 in b1.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# The planar components (x, y, yaw) in the Pose3 tangent order (rx, ry, rz, tx, ty, tz): a
# pose covariance's planar block is cov[np.ix_(PLANAR, PLANAR)].
PLANAR = (3, 4, 2)


def pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous matrices (..., 4, 4) from rotations (..., 3, 3) and translations (..., 3)."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def planar(x: np.ndarray | float, y: np.ndarray | float, yaw_rad: np.ndarray | float) -> np.ndarray:
    """Poses (..., 4, 4) in a plane: translation (x, y, 0), rotation yaw about z."""
    x, y, yaw = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, yaw_rad)))
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*yaw.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return pose(R, np.stack([x, y, np.zeros_like(x)], axis=-1))


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse transforms, shape (..., 4, 4)."""
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    return pose(Rt, -(Rt @ T[..., :3, 3:4])[..., 0])


def chain(start: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Compose ``start`` (4, 4) with relative steps (K, 4, 4): poses (K + 1, 4, 4)."""
    out = np.empty((len(steps) + 1, 4, 4))
    out[0] = start
    for k, step in enumerate(steps):
        out[k + 1] = out[k] @ step
    return out


def quat_xyzw(T: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) x, y, z, w of the rotation parts."""
    R = np.asarray(T)[..., :3, :3]
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(*R.shape[:-2], 4)


def from_quat(position: np.ndarray, quat_xyzw_: np.ndarray) -> np.ndarray:
    """Poses (N, 4, 4) from positions (N, 3) and quaternions (N, 4) x, y, z, w."""
    return pose(Rotation.from_quat(quat_xyzw_).as_matrix(), position)


def yaw_of(T: np.ndarray) -> np.ndarray:
    """Rotation about z of each pose (the heading in a plate frame), rad."""
    return np.arctan2(T[..., 1, 0], T[..., 0, 0])


def skew(a: np.ndarray) -> np.ndarray:
    """[a]x, the cross-product matrices (..., 3, 3) of vectors (..., 3): skew(a) @ b = a x b."""
    a = np.asarray(a, dtype=float)
    S = np.zeros((*a.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -a[..., 2], a[..., 1], -a[..., 0]
    return S - np.swapaxes(S, -1, -2)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def adjoint(T: np.ndarray) -> np.ndarray:
    """Adjoint (6, 6) of a pose in GTSAM's Pose3 tangent order (rotation first): a tangent
    vector xi at the identity in frame b maps to Ad(aTb) xi in frame a, so a covariance of
    pose b's right perturbation (rotation, translation in b) is Ad P Ad^T in frame a."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = R
    out[3:, :3] = skew(t) @ R
    return out


def rigid_alignment(est: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid motion (R, t) with gt ~ R @ est + t, no scale (Umeyama 1991).

    est, gt: corresponding points (N, D), D = 2 or 3. Returns R (D, D), a proper rotation,
    and t (D,). With collinear points the rotation about the line is arbitrary, which moves no
    point and so changes no error.
    """
    mu_e, mu_g = est.mean(axis=0), gt.mean(axis=0)
    cov = (gt - mu_g).T @ (est - mu_e) / len(est)
    U, _, Vt = np.linalg.svd(cov)
    S = np.eye(est.shape[1])
    S[-1, -1] = np.sign(np.linalg.det(U) * np.linalg.det(Vt)) or 1.0
    R = U @ S @ Vt
    return R, mu_g - R @ mu_e
