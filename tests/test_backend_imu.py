"""Gyro rotation preintegration: known answers for a constant rate."""

import gtsam
import numpy as np
import pytest

from hullslam.backend.imu import GRAVITY_MPS2, preintegrate_rotation
from hullslam.constraints import ImuSegment


def segment(rate_rad_s, n=101, duration_s=1.0, up_b=(0.0, 0.0, 1.0)):
    t = np.linspace(0.0, duration_s, n)
    gyro = np.tile(rate_rad_s, (n, 1))
    # A body turning at a constant rate about its z axis, gravity along z: the specific force
    # is constant in the body frame.
    accel = np.tile(GRAVITY_MPS2 * np.asarray(up_b), (n, 1))
    return ImuSegment(0, 1, t, gyro, accel)


def test_constant_rate_gives_the_exponential_and_linear_noise_growth():
    w = np.array([0.0, 0.0, 0.3])
    sigma, bias = 0.01, 1e-4
    pre = preintegrate_rotation(segment(w), sigma, bias)
    np.testing.assert_allclose(pre.b1Rb2, gtsam.Rot3.Expmap(w).matrix(), atol=1e-12)
    # About the rotation axis the noise adds up as sigma^2 T (+ the bias term).
    assert pre.cov[2, 2] == pytest.approx(sigma ** 2 + bias ** 2 + 1e-12, rel=1e-9)
    # Across the axis the transported noise has the same total for a rotation about z.
    assert pre.cov[0, 0] + pre.cov[1, 1] == pytest.approx(2 * (sigma ** 2 + bias ** 2),
                                                          rel=1e-3)
    np.testing.assert_allclose(pre.cov, pre.cov.T, atol=1e-18)
    np.testing.assert_allclose(pre.up_b2, [0.0, 0.0, 1.0], atol=1e-12)
    assert pre.dynamic_mps2 == pytest.approx(0.0, abs=1e-9)


def test_no_rotation_zero_motion_noise_is_isotropic_random_walk():
    pre = preintegrate_rotation(segment(np.zeros(3), duration_s=2.0), 0.02, 0.0)
    np.testing.assert_allclose(pre.b1Rb2, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(pre.cov, np.eye(3) * (0.02 ** 2 * 2.0 + 1e-12), rtol=1e-9)


def shifted(seg: ImuSegment, bias_rad_s: np.ndarray) -> ImuSegment:
    """The segment as read by a gyro whose bias is ``bias_rad_s`` lower (gyro - bias)."""
    return ImuSegment(seg.key1, seg.key2, seg.t_s, seg.gyro - bias_rad_s, seg.accel)


def test_bias_jacobian_matches_reintegration_with_a_shifted_gyro():
    """d_rot_d_bias against central differences: re-integrate the segment with the gyro
    shifted by +-eps per axis, Log(R(0)^T R(+-eps)) / eps (right perturbation)."""
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 2.0, 201)
    # A rate that turns about changing axes (a bilge crossing with steering), so the steps
    # do not commute and the transport by R_N^T R_k matters.
    gyro = np.column_stack([0.2 * np.sin(3.0 * t), 0.15 * np.cos(2.0 * t), 0.3 + 0.1 * t])
    gyro += rng.normal(0.0, 0.01, gyro.shape)
    seg = ImuSegment(0, 1, t, gyro, np.tile([0.0, 0.0, GRAVITY_MPS2], (len(t), 1)))
    pre = preintegrate_rotation(seg, 0.01, 0.0)
    eps = 1e-6
    num = np.empty((3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        plus = preintegrate_rotation(shifted(seg, d), 0.01, 0.0).b1Rb2
        minus = preintegrate_rotation(shifted(seg, -d), 0.01, 0.0).b1Rb2
        num[:, i] = (gtsam.Rot3.Logmap(gtsam.Rot3(pre.b1Rb2.T @ plus))
                     - gtsam.Rot3.Logmap(gtsam.Rot3(pre.b1Rb2.T @ minus))) / (2 * eps)
    np.testing.assert_allclose(pre.d_rot_d_bias, num, atol=1e-8)
    # To first order: a bias of 15-30 deg/h over 2 s of turning is corrected to ~5e-9 rad
    # (the second order, ~(T |b|)^2 |w| T).
    b = np.deg2rad(np.array([20.0, -15.0, 30.0])) / 3600.0
    corrected = pre.b1Rb2 @ gtsam.Rot3.Expmap(pre.d_rot_d_bias @ b).matrix()
    exact = preintegrate_rotation(shifted(seg, b), 0.01, 0.0).b1Rb2
    assert np.linalg.norm(gtsam.Rot3.Logmap(gtsam.Rot3(corrected.T @ exact))) < 2e-8


def test_bias_jacobian_of_a_constant_rate_is_the_right_jacobian():
    """Integrating w - b for T gives Exp((w - b) T) = Exp(w T) Exp(-Jr(w T) T b) to first
    order, whatever the number of steps."""
    w, T = np.array([0.1, -0.2, 0.3]), 1.5
    pre = preintegrate_rotation(segment(w, n=151, duration_s=T), 0.01, 0.0)
    Jr = np.asarray(gtsam.Rot3.ExpmapDerivative(w * T))  # GTSAM's right Jacobian of Exp
    np.testing.assert_allclose(pre.d_rot_d_bias, -Jr * T, atol=1e-12)
