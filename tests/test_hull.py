"""Hull surface and chart: geometry, frames, the inverse chart."""

import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.hull import Hull
from hullslam.hull.surface import REGIONS


@pytest.fixture
def hull() -> Hull:
    return Hull(length_m=120.0, beam_m=20.0, draft_m=8.0, bilge_radius_m=1.5)


def test_girth_is_side_bilge_bottom_bilge_side(hull):
    expected = 2 * (8.0 - 1.5) + np.pi * 1.5 + (20.0 - 3.0)
    assert hull.girth_total_m == pytest.approx(expected)
    assert hull.region([0.5, 7.0, 15.0, 27.0, 30.0]).tolist() == [0, 1, 2, 3, 4]
    assert len(REGIONS) == 5


def test_flat_side_girth_equals_depth(hull):
    g = np.linspace(0.0, hull.flat_side_m, 7)
    np.testing.assert_allclose(hull.depth(10.0, g), g)
    np.testing.assert_allclose(hull.point(10.0, g)[:, 1], 10.0)  # port side at y = +beam/2


def test_known_points(hull):
    np.testing.assert_allclose(hull.point(3.0, 0.0), [3.0, 10.0, 0.0])
    middle_bottom = hull.girth_total_m / 2
    np.testing.assert_allclose(hull.point(0.0, middle_bottom), [0.0, 0.0, -8.0], atol=1e-12)
    np.testing.assert_allclose(hull.point(0.0, hull.girth_total_m), [0.0, -10.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(hull.normal(0.0, middle_bottom), [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(hull.normal(0.0, 1.0), [0.0, 1.0, 0.0])


def test_frame_is_right_handed_and_tangent(hull):
    g = np.linspace(0.0, hull.girth_total_m, 501)
    frame = hull.frame(5.0, g)
    np.testing.assert_allclose(np.linalg.det(frame), 1.0, atol=1e-12)
    numeric = (hull.point(5.0, g + 1e-6) - hull.point(5.0, g - 1e-6)) / 2e-6
    np.testing.assert_allclose(numeric[1:-1], frame[1:-1, :, 1], atol=1e-6)


def test_chart_inverts_point_with_height(hull):
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 120, 400)
    g = rng.uniform(0, hull.girth_total_m, 400)
    h = rng.uniform(0.0, 0.5, 400)
    p = hull.point(s, g) + h[:, None] * hull.normal(s, g)
    s2, g2, h2 = hull.chart(p)
    np.testing.assert_allclose(s2, s)
    np.testing.assert_allclose(g2, g, atol=1e-9)
    np.testing.assert_allclose(h2, h, atol=1e-9)


def test_pose_yaw_convention(hull):
    # On the port side, yaw 0 drives towards the bow, yaw +90 deg drives down the hull.
    sRb, _ = hull.pose(10.0, 3.0, 0.0)
    np.testing.assert_allclose(sRb[:, 0], [1, 0, 0], atol=1e-12)
    sRb, _ = hull.pose(10.0, 3.0, np.pi / 2)
    np.testing.assert_allclose(sRb[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(sRb[:, 2], [0, 1, 0], atol=1e-12)  # body z out of the hull


def test_bad_bilge_radius_is_an_error():
    with pytest.raises(HullSlamError, match="bilge_radius_m"):
        Hull(length_m=10, beam_m=4, draft_m=3, bilge_radius_m=2.5)
