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
