"""Consistency of odometry covariances: known answers on synthetic constraints."""

from __future__ import annotations

import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.constraints import Odometry, planar_covariance
from hullslam.evaluation.consistency import (
    CHI2_3_95,
    Calibration,
    binned,
    calibrate_constraints,
    calibrated,
    consistency,
    fit_calibration,
    fit_growth,
    lag1,
    nees,
    planar_errors,
    window_scale,
)
from hullslam.geometry import se3
from hullslam.geometry.se3 import PLANAR
from hullslam.trajectory import Trajectory, planar_quat

SIGMAS = np.array([0.004, 0.002, 0.003])  # x m, y m, yaw rad of every step


def _truth(n: int, rng: np.random.Generator) -> Trajectory:
    """A wandering planar path of n poses (steps of 5-10 cm, turns up to 0.2 rad)."""
    steps = se3.planar(rng.uniform(0.05, 0.1, n - 1), rng.uniform(-0.02, 0.02, n - 1),
                       rng.uniform(-0.2, 0.2, n - 1))
    poses = se3.chain(se3.planar(1.0, 2.0, 0.3), steps)
    return Trajectory(np.arange(n, dtype=float), poses[:, :3, 3], planar_quat(se3.yaw_of(poses)))


def _constraints(truth: Trajectory, errors: np.ndarray, cov3: np.ndarray) -> list[Odometry]:
    """Odometry between consecutive poses: truth composed with the error (x, y, yaw), stated
    covariance cov3 (3, 3) or one per step (N - 1, 3, 3)."""
    T = se3.from_quat(truth.position, truth.quat)
    cov3 = np.broadcast_to(cov3, (len(truth) - 1, 3, 3))
    return [Odometry(k, k + 1, se3.inverse(T[k]) @ T[k + 1] @ se3.planar(*errors[k]),
                     planar_covariance(cov3[k], (0.01, 0.01, 0.01)), "x")
            for k in range(len(truth) - 1)]


@pytest.fixture
def synthetic() -> tuple[Trajectory, np.ndarray]:
    rng = np.random.default_rng(7)
    n = 4001
    return _truth(n, rng), rng.standard_normal((n - 1, 3)) * SIGMAS


def test_errors_are_recovered_in_the_later_body_frame(synthetic):
    truth, e = synthetic
    errors = planar_errors(_constraints(truth, e, np.diag(SIGMAS ** 2)), truth)
    # Measured = true step then the error motion, so the error is exactly e (to rounding).
    np.testing.assert_allclose(errors.error, e, atol=1e-12)
    T = se3.from_quat(truth.position, truth.quat)
    steps = np.linalg.norm((se3.inverse(T[:-1]) @ T[1:])[:, :2, 3], axis=1)
    np.testing.assert_allclose(errors.step_m, steps)


def test_honest_gaussian_errors_give_nees_three(synthetic):
    truth, e = synthetic
    c = consistency(planar_errors(_constraints(truth, e, np.diag(SIGMAS ** 2)), truth))
    # 4000 samples: mean NEES 3 +- 0.04 (1 sigma: sqrt(6 / 4000)), coverage 0.95 +- 0.004.
    assert abs(c.mean_nees - 3.0) < 0.15
    assert abs(c.scale - 1.0) < 0.05
    assert abs(c.coverage_95 - 0.95) < 0.015
    assert abs(c.median_nees - 2.366) < 0.15
    np.testing.assert_allclose(c.axis_scale, 1.0, atol=0.08)
    np.testing.assert_allclose(c.rms, SIGMAS, rtol=0.05)
    np.testing.assert_allclose(c.lag1, 0.0, atol=0.06)


def test_errors_twice_the_stated_sigma_give_scale_four(synthetic):
    truth, e = synthetic
    errors = planar_errors(_constraints(truth, 2.0 * e, np.diag(SIGMAS ** 2)), truth)
    c = consistency(errors)
    assert abs(c.scale - 4.0) < 0.2
    np.testing.assert_allclose(c.axis_scale, 4.0, rtol=0.08)
    assert c.coverage_95 < 0.6  # P(chi2_3 < 7.81 / 4) = 0.42
    # Calibrating the covariance by that scale restores honesty.
    fixed = consistency(planar_errors(_constraints(truth, 2.0 * e, np.diag(SIGMAS ** 2) * c.scale),
                                      truth))
    assert abs(fixed.mean_nees - 3.0) < 1e-9 * 3 + 1e-6


def test_correlated_covariance_is_used_in_the_nees():
    rng = np.random.default_rng(3)
    n = 3001
    truth = _truth(n, rng)
    A = np.array([[0.004, 0.0, 0.0], [0.0038, 0.001, 0.0], [0.0, 0.003, 0.0005]])
    cov3 = A @ A.T
    e = rng.standard_normal((n - 1, 3)) @ A.T
    errors = planar_errors(_constraints(truth, e, cov3), truth)
    c = consistency(errors)
    assert abs(c.mean_nees - 3.0) < 0.2 and abs(c.coverage_95 - 0.95) < 0.02
    np.testing.assert_allclose(nees(errors), np.einsum("ni,ij,nj->n", e, np.linalg.inv(cov3), e),
                               rtol=1e-6)
    # Dropping the correlations keeps the mean (tr(D^-1 C) = 3) but not the distribution.
    diag = planar_errors(_constraints(truth, e, np.diag(np.diag(cov3))), truth)
    assert consistency(diag).coverage_95 < 0.935  # 0.922 expected, 0.95 when correlated


def test_lag1_and_window_scale_see_correlated_errors():
    rng = np.random.default_rng(11)
    n = 6001
    truth = _truth(n, rng)
    # AR(1) errors with coefficient 0.8 and unit marginal variance in sigmas.
    w = rng.standard_normal((n - 1, 3))
    z = np.empty_like(w)
    z[0] = w[0]
    for k in range(1, n - 1):
        z[k] = 0.8 * z[k - 1] + np.sqrt(1 - 0.8 ** 2) * w[k]
    errors = planar_errors(_constraints(truth, z * SIGMAS, np.diag(SIGMAS ** 2)), truth)
    rho, pairs = lag1(errors)
    assert pairs == n - 2
    np.testing.assert_allclose(rho, 0.8, atol=0.05)
    # Per step honest, but the sum of 10 AR(1) steps has variance 10 + 2 sum_j (10 - j) 0.8^j
    # = 57.0 against the stated 10: a window scale of 5.7.
    assert abs(consistency(errors).scale - 1.0) < 0.15
    np.testing.assert_allclose(window_scale(errors, 10)[2], 5.7, rtol=0.2)
    np.testing.assert_allclose(window_scale(errors, 1), consistency(errors).axis_scale)


def test_lag1_skips_gaps_between_keys(synthetic):
    truth, e = synthetic
    cons = _constraints(truth, e, np.diag(SIGMAS ** 2))
    errors = planar_errors(cons[::2], truth)  # 0->1, 2->3, ...: none follows another
    rho, pairs = lag1(errors)
    assert pairs == 0 and np.all(np.isnan(rho))
    assert np.all(np.isnan(window_scale(errors, 2)))


def test_growth_fit_recovers_constant_and_per_metre_parts():
    rng = np.random.default_rng(5)
    n = 20001
    truth = _truth(n, rng)
    errors = planar_errors(_constraints(truth, np.zeros((n - 1, 3)), np.eye(3)), truth)
    a, b = np.array([0.002, 0.001, 0.0005]), np.array([0.05, 0.0, 0.01])
    sigma = np.sqrt(a ** 2 + np.outer(errors.step_m, b) ** 2)
    noisy = _constraints(truth, rng.standard_normal((n - 1, 3)) * sigma, np.eye(3))
    g = fit_growth(planar_errors(noisy, truth), errors.step_m)
    np.testing.assert_allclose(g.a, a, rtol=0.15)
    np.testing.assert_allclose(g.b[[0, 2]], b[[0, 2]], rtol=0.15)
    assert g.b[1] < 0.005


def test_fit_calibration_finds_scale_and_floor():
    rng = np.random.default_rng(9)
    n = 4001
    truth = _truth(n, rng)
    # Stated sigmas varying by a factor 10 between steps (else scale and floor are one).
    stated_sigma = SIGMAS * np.exp(rng.uniform(-1.15, 1.15, (n - 1, 1)))
    stated = np.einsum("ni,ij->nij", stated_sigma ** 2, np.eye(3))
    # True errors: 3x the stated variance plus an x floor of 5 mm per pair.
    true_sigma = np.sqrt(3.0 * stated_sigma ** 2 + np.array([0.005, 0.0, 0.0]) ** 2)
    errors = planar_errors(_constraints(truth, rng.standard_normal((n - 1, 3)) * true_sigma,
                                        stated), truth)
    cal = fit_calibration(errors, "pair")
    assert abs(cal.scale_xy - 3.0) < 0.4 and abs(cal.scale_yaw - 3.0) < 0.4
    assert abs(cal.floor_x_m - 0.005) < 0.001
    assert cal.floor_y_m < 0.001 and cal.floor_yaw_rad < 0.001
    after = consistency(calibrated(errors, cal))
    assert abs(after.mean_nees - 3.0) < 0.2 and abs(after.coverage_95 - 0.95) < 0.02
    only = fit_calibration(errors, "pair", floors=False)
    assert only.floor_x_m == only.floor_y_m == only.floor_yaw_rad == 0.0
    assert abs(only.scale_yaw - consistency(errors).axis_scale[2]) < 0.3


def test_per_metre_floor_models_a_scale_error():
    rng = np.random.default_rng(13)
    n = 3001
    truth = _truth(n, rng)
    errors0 = planar_errors(_constraints(truth, np.zeros((n - 1, 3)), np.eye(3)), truth)
    # A 5 % (1 sigma) random scale error on x on top of the stated white noise.
    e = rng.standard_normal((n - 1, 3)) * SIGMAS
    e[:, 0] += 0.05 * errors0.step_m * rng.standard_normal(n - 1)
    errors = planar_errors(_constraints(truth, e, np.diag(SIGMAS ** 2)), truth)
    cal = fit_calibration(errors, "metre", scale=1.0)
    assert cal.scale_xy == cal.scale_yaw == 1.0
    assert abs(cal.floor_x_m - 0.05) < 0.012


def test_calibrate_constraints_changes_only_the_planar_block(synthetic):
    truth, e = synthetic
    cons = _constraints(truth, e, np.diag(SIGMAS ** 2))[:5]
    cal = fit_calibration(planar_errors(cons, truth), "pair", floors=False)
    out = calibrate_constraints(cons, cal)
    d = np.sqrt([cal.scale_xy, cal.scale_xy, cal.scale_yaw])
    for c0, c1 in zip(cons, out, strict=True):
        np.testing.assert_allclose(c1.cov[np.ix_(PLANAR, PLANAR)],
                                   d[:, None] * c0.cov[np.ix_(PLANAR, PLANAR)] * d[None, :])
        np.testing.assert_array_equal(c1.cov[np.ix_([0, 1, 5], [0, 1, 5])],
                                      c0.cov[np.ix_([0, 1, 5], [0, 1, 5])])
        np.testing.assert_array_equal(c1.b1Tb2, c0.b1Tb2)
        assert c1.key1 == c0.key1 and c1.source == c0.source
        np.linalg.cholesky(c1.cov)


def test_binned_splits_by_the_covariate(synthetic):
    truth, e = synthetic
    # First half honest, second half 3x the stated sigma; the covariate is the index.
    e = e.copy()
    e[2000:] *= 3.0
    errors = planar_errors(_constraints(truth, e, np.diag(SIGMAS ** 2)), truth)
    rows = binned(errors, np.arange(len(errors)), [0, 2000, 4000, 5000])
    assert [r[2] for r in rows] == [2000, 2000]  # the empty last bin is left out
    assert abs(rows[0][3] - 3.0) < 0.2 and abs(rows[1][3] - 27.0) < 1.8
    np.testing.assert_allclose(rows[1][4], 3.0 * SIGMAS, rtol=0.06)


def test_calibration_covariance_per_metre():
    cal = Calibration(4.0, 9.0, 0.05, 0.01, 0.02, "metre")
    cov3 = np.diag([1e-6, 4e-6, 1e-4])
    cov3[0, 2] = cov3[2, 0] = 5e-6
    out = cal.covariance(np.stack([cov3, cov3]), np.array([0.1, 0.2]))
    expected = np.diag([4e-6, 16e-6, 9e-4])
    expected[0, 2] = expected[2, 0] = 5e-6 * 2.0 * 3.0
    np.testing.assert_allclose(out[0], expected + np.diag([0.005, 0.001, 0.002]) ** 2)
    np.testing.assert_allclose(out[1], expected + np.diag([0.01, 0.002, 0.004]) ** 2)
    per_pair = Calibration(1.0, 1.0, 0.05, 0.01, 0.02, "pair")
    np.testing.assert_allclose(per_pair.covariance(cov3, 0.3),
                               cov3 + np.diag([0.05, 0.01, 0.02]) ** 2)


def test_bad_input_is_named(synthetic):
    truth, e = synthetic
    cons = _constraints(truth, e, np.diag(SIGMAS ** 2))
    with pytest.raises(HullSlamError, match="no odometry"):
        planar_errors([], truth)
    short = Trajectory(truth.t[:3], truth.position[:3], truth.quat[:3])
    with pytest.raises(HullSlamError, match=r"constraint 2 \(x, keys 2 -> 3\)"):
        planar_errors(cons[:5], short)
    singular = [cons[0], Odometry(1, 2, cons[1].b1Tb2, np.zeros((6, 6)), "sonar")]
    with pytest.raises(HullSlamError, match="constraint 1 .sonar.*positive definite"):
        planar_errors(singular, truth)
    errors = planar_errors(cons[:10], truth)
    with pytest.raises(HullSlamError, match="floor_per"):
        fit_calibration(errors, "second")
    with pytest.raises(HullSlamError, match="covariate"):
        fit_growth(errors, np.ones(3))
    assert CHI2_3_95 == pytest.approx(7.8147, abs=1e-4)
