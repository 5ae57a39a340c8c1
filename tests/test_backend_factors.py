"""Custom factors: analytic Jacobians against central differences on GTSAM's Pose3 retraction,
and the gtsam wrappers against the numpy error functions."""

import gtsam
import numpy as np
import pytest

from hullslam.backend import factors
from hullslam.hull.surface import Hull

HULL = Hull(200.0, 32.0, 12.0, 2.0)
EPS = 1e-6


def retract(T: np.ndarray, xi: np.ndarray) -> np.ndarray:
    return gtsam.Pose3(T).retract(xi).matrix()


def numerical(f, T: np.ndarray) -> np.ndarray:
    """d f(T Exp(xi)) / d xi at 0, central differences, shape (m, 6)."""
    cols = []
    for i in range(6):
        d = np.zeros(6)
        d[i] = EPS
        cols.append((f(retract(T, d)) - f(retract(T, -d))) / (2 * EPS))
    return np.column_stack(cols)


def hull_pose(s, g, yaw, lift=0.0, tilt=(0.0, 0.0, 0.0)):
    sRb, p = HULL.pose(s, g, yaw)
    T = np.eye(4)
    T[:3, :3] = sRb @ gtsam.Rot3.Expmap(np.array(tilt)).matrix()
    T[:3, 3] = p + lift * HULL.normal(s, g)
    return T


POSES = {
    "side": hull_pose(100.0, 5.0, 0.4, 0.03, (0.02, -0.01, 0.0)),
    "bilge": hull_pose(100.0, 11.0, -0.7, -0.02, (0.01, 0.03, 0.1)),
    "bottom": hull_pose(90.0, 20.0, 2.0, 0.05, (-0.02, 0.01, 0.0)),
}


@pytest.mark.parametrize("where", POSES)
def test_depth_jacobian(where):
    T, lever = POSES[where], np.array([0.3, -0.2, 0.15])
    err, J = factors.depth_error(T, lever, 4.0)
    assert err[0] == pytest.approx(-(T[:3, 3] + T[:3, :3] @ lever)[2] - 4.0)
    np.testing.assert_allclose(J, numerical(lambda P: factors.depth_error(P, lever, 4.0)[0], T),
                               atol=1e-7)


@pytest.mark.parametrize("where", POSES)
def test_hull_surface_jacobian(where):
    T = POSES[where]
    err, J, _ = factors.hull_surface_error(T, HULL)
    num = numerical(lambda P: factors.hull_surface_error(P, HULL)[0], T)
    np.testing.assert_allclose(J, num, atol=1e-6)


def test_depth_bias_jacobians():
    T, lever = POSES["bilge"], np.array([0.3, -0.2, 0.15])
    err, J, Jb = factors.depth_bias_error(T, 0.07, lever, 4.0)
    assert err[0] == pytest.approx(-(T[:3, 3] + T[:3, :3] @ lever)[2] + 0.07 - 4.0)
    np.testing.assert_allclose(J, numerical(
        lambda P: factors.depth_bias_error(P, 0.07, lever, 4.0)[0], T), atol=1e-7)
    num_b = (factors.depth_bias_error(T, 0.07 + EPS, lever, 4.0)[0]
             - factors.depth_bias_error(T, 0.07 - EPS, lever, 4.0)[0]) / (2 * EPS)
    np.testing.assert_allclose(Jb, num_b[None, :], atol=1e-7)


def test_hull_surface_error_is_zero_on_the_hull_and_measures_height():
    for g in (3.0, 11.0, 25.0):
        err, _, _ = factors.hull_surface_error(hull_pose(100.0, g, 0.3), HULL)
        np.testing.assert_allclose(err, 0.0, atol=1e-12)
    err, _, _ = factors.hull_surface_error(hull_pose(100.0, 5.0, 0.3, lift=0.1), HULL)
    assert err[0] == pytest.approx(0.1)


def test_hull_patch_matches_the_chart_and_is_left_at_region_ends():
    """The cached region (plane or bilge cylinder) gives Hull.chart's height and normal for
    points anywhere in it, and gives up once the closest point lies in the next region."""
    br = HULL.girth_breaks_m
    rng = np.random.default_rng(3)
    for region in range(5):
        g_mid = 0.5 * (br[region] + br[region + 1])
        patch = factors.HullPatch.at(HULL, HULL.point(50.0, g_mid))
        assert patch.region == region
        for g in rng.uniform(br[region], br[region + 1], 20):
            lift = rng.uniform(-0.05, 0.3)
            p = HULL.point(rng.uniform(0, 200), g) + lift * HULL.normal(0.0, g)
            h, n, _ = patch.local(p)
            s_c, g_c, h_c = HULL.chart(p)
            assert h == pytest.approx(float(h_c), abs=1e-12)
            np.testing.assert_allclose(n, HULL.normal(s_c, g_c), atol=1e-12)
        beyond = br[region + 1] + 0.2 if region < 4 else br[region] - 0.2
        assert patch.local(HULL.point(50.0, beyond)) is None


def test_hull_factor_follows_the_pose_across_regions():
    """One factor evaluated at poses on the side, then on the bilge, then the bottom: each time
    the residual of a fresh chart lookup."""
    f = factors.hull_surface_factor(1, HULL, 0.01, 0.02)
    for where in ("side", "bilge", "bottom", "side"):
        values = gtsam.Values()
        values.insert(1, gtsam.Pose3(POSES[where]))
        np.testing.assert_allclose(f.unwhitenedError(values), factors.hull_surface_error(
            POSES[where], HULL)[0], atol=1e-12)


def test_rotation_between_jacobians():
    T1, T2 = POSES["side"], POSES["bilge"]
    meas = gtsam.Rot3.Expmap(np.array([0.1, -0.2, 0.3])).matrix()
    _, J1, J2 = factors.rotation_between_error(T1, T2, meas)
    np.testing.assert_allclose(J1, numerical(
        lambda P: factors.rotation_between_error(P, T2, meas)[0], T1), atol=1e-6)
    np.testing.assert_allclose(J2, numerical(
        lambda P: factors.rotation_between_error(T1, P, meas)[0], T2), atol=1e-6)


def test_bearing_range_jacobians_and_value():
    T = POSES["side"]
    bTs = gtsam.Pose3(gtsam.Rot3.Ry(np.deg2rad(10)), np.array([1.141, 0.0, 0.306])).matrix()
    p_s = np.array([3.0, 1.0, -0.5])
    w_l = (T @ bTs @ np.append(p_s, 1.0))[:3]
    bearing, rng = np.arctan2(1.0, 3.0), np.linalg.norm(p_s)
    err, Jp, Jl = factors.bearing_range_error(T, w_l, bTs, bearing, rng)
    np.testing.assert_allclose(err, 0.0, atol=1e-12)
    np.testing.assert_allclose(Jp, numerical(
        lambda P: factors.bearing_range_error(P, w_l, bTs, bearing, rng)[0], T), atol=1e-6)
    num_l = np.column_stack([
        (factors.bearing_range_error(T, w_l + d, bTs, bearing, rng)[0]
         - factors.bearing_range_error(T, w_l - d, bTs, bearing, rng)[0]) / (2 * EPS)
        for d in np.eye(3) * EPS])
    np.testing.assert_allclose(Jl, num_l, atol=1e-6)


def test_gtsam_wrappers_evaluate_the_numpy_errors():
    T = POSES["bilge"]
    values = gtsam.Values()
    values.insert(1, gtsam.Pose3(T))
    values.insert(2, gtsam.Pose3(POSES["side"]))
    lever = np.array([0.0, 0.0, 0.15])
    f = factors.depth_factor(1, 10.0, 0.05, lever)
    np.testing.assert_allclose(f.unwhitenedError(values), factors.depth_error(T, lever, 10.0)[0])
    f = factors.hull_surface_factor(1, HULL, 0.01, 0.02)
    np.testing.assert_allclose(f.unwhitenedError(values), factors.hull_surface_error(T, HULL)[0])
    meas = gtsam.Rot3.Expmap(np.array([0.1, -0.2, 0.3])).matrix()
    f = factors.rotation_between_factor(1, 2, meas, np.eye(3) * 1e-4)
    err, J1, J2 = factors.rotation_between_error(T, POSES["side"], meas)
    np.testing.assert_allclose(f.unwhitenedError(values)[:3], err, atol=1e-12)
    # GTSAM's BetweenFactorPose3 with rotation-only information = the numpy factor: the same
    # cost and the same Gauss-Newton information (translation rows carry no weight).
    cov = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]]) * 1e-5
    f = factors.rotation_between_factor(1, 2, meas, cov)
    J = np.hstack([J1, J2])
    assert f.error(values) == pytest.approx(0.5 * err @ np.linalg.solve(cov, err), rel=1e-10)
    np.testing.assert_allclose(f.linearize(values).information(),
                               J.T @ np.linalg.solve(cov, J), rtol=1e-9, atol=1e-6)
    values.insert(3, np.array([0.04]))
    f = factors.depth_factor(1, 10.0, 0.05, lever, bias_key=3)
    err, J, Jb = factors.depth_bias_error(T, 0.04, lever, 10.0)
    np.testing.assert_allclose(f.unwhitenedError(values), err)
    np.testing.assert_allclose(f.linearize(values).jacobian()[0], np.hstack([J, Jb]) / 0.05,
                               atol=1e-9)
    # Linearisation goes through our Jacobian: the Jacobian factor holds the whitened J.
    lin = factors.depth_factor(1, 10.0, 0.05, lever).linearize(values)
    A = lin.jacobian()[0]
    np.testing.assert_allclose(A, factors.depth_error(T, lever, 10.0)[1] / 0.05, atol=1e-9)


def test_gravity_factor_zero_for_true_up_and_sees_tilt():
    T = POSES["side"]
    up_b = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    values = gtsam.Values()
    values.insert(1, gtsam.Pose3(T))
    assert np.abs(factors.gravity_factor(1, up_b, 0.01).unwhitenedError(values)).max() < 1e-9
    axis = np.cross(up_b, [0.3, 0.5, 0.8])
    tilted = gtsam.Rot3.Expmap(0.05 * axis / np.linalg.norm(axis)).matrix() @ up_b
    err = factors.gravity_factor(1, tilted, 0.01).unwhitenedError(values)
    assert np.linalg.norm(err) == pytest.approx(0.05, rel=0.02)
