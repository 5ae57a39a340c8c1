"""Object detection in polar frames: geometry, shadow test, rendered objects, truth labels."""

from __future__ import annotations

import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.config.objects import ObjectDetectorConfig
from hullslam.config.schema import SonarConfig, WorldConfig
from hullslam.evaluation.detection import FramePose, label_frame, pr_point
from hullslam.frontend.objects import Detection, ObjectDetector
from hullslam.geometry.sonar import SonarGeometry, plate_jacobian, plate_to_polar, polar_to_plate
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.io.recording import read_visibility
from hullslam.sim.appearance import Appearance
from hullslam.sim.objects import build_objects
from hullslam.sim.sonar import SonarRenderer

GEO = SonarGeometry()
HULL = Hull()
CHI2_2D_999 = 13.82  # 99.9 % of a 2-D Gaussian's squared Mahalanobis distances
S0, G0 = 100.0, 5.5  # robot on the port flat side heading +s: body x = +s, body y = +g


def renderer(objects=(), seed=0, **world):
    cfg = WorldConfig(**{"bilge_keel": False, "butt_offset_m": 7.0, **world,
                         "objects": list(objects)})
    objs = build_objects(cfg, HULL)
    app = Appearance(cfg, HULL, objs, rng=np.random.default_rng(seed))
    return SonarRenderer(SonarConfig(), HULL, objs, app, rng=np.random.default_rng(seed + 1))


def detect(ren, s=S0, g=G0, yaw=0.0, seed=5):
    image = ren.render(s, g, yaw, 0.0, np.random.default_rng(seed)).image
    return ObjectDetector(ObjectDetectorConfig(), ren.sonar.geometry()).detect(image)


def mahalanobis2(d: Detection, xy_b: np.ndarray) -> float:
    e = d.xy_b_m - xy_b
    return float(e @ np.linalg.solve(d.cov_b, e))


# --- geometry --------------------------------------------------------------------------------
def test_polar_to_plate_inverts_plate_to_polar():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.8, 9.0, 200), rng.uniform(-4.0, 4.0, 200)
    col, row = plate_to_polar(GEO, x, y)
    keep = np.isfinite(col) & np.isfinite(row)
    r = GEO.range_min_m + row[keep] * GEO.range_resolution_m
    b = np.interp(col[keep], np.arange(GEO.n_beams), GEO.bearings_rad)
    xb, yb = polar_to_plate(GEO, r, b)
    assert keep.sum() > 150
    np.testing.assert_allclose(xb, x[keep], atol=1e-9)
    np.testing.assert_allclose(yb, y[keep], atol=1e-9)


def test_polar_to_plate_matches_the_renderers_ray_plate_intersection():
    """The renderer solves the same intersection in its own code (sonar frame, then the
    mount): both give the same body-frame point."""
    ren = renderer()
    r, b = np.array([1.5, 3.0, 6.0, 9.0]), np.deg2rad(np.array([40.0, -10.0, 0.0, 55.0]))
    p_s, _, valid = ren._plate(r, b)
    p_b = np.einsum("ij,jkl->ikl", ren.bRs, p_s) + ren.mount[:, None, None]
    diag = np.arange(r.size)
    x, y = polar_to_plate(GEO, r, b)
    assert valid[diag, diag].all()
    np.testing.assert_allclose(x + GEO.mount_x_m, p_b[0][diag, diag], atol=1e-9)
    np.testing.assert_allclose(y + GEO.mount_y_m, p_b[1][diag, diag], atol=1e-9)
    np.testing.assert_allclose(p_b[2][diag, diag], 0.0, atol=1e-9)  # on the plate


def test_polar_to_plate_nan_before_the_beam_meets_the_plate():
    x, y = polar_to_plate(GEO, np.array([0.5 * GEO.height_m, 2.0]), np.array([0.0, 0.0]))
    assert np.isnan(x[0]) and np.isnan(y[0]) and np.isfinite(x[1])


def test_plate_jacobian_matches_finite_differences():
    x, y = np.array([1.2, 4.0, 7.5]), np.array([0.3, -2.0, 3.1])
    col, row = plate_to_polar(GEO, x, y)
    r = np.sqrt(x**2 + y**2 + GEO.height_m**2)
    b = np.arctan2(y, x * np.cos(np.deg2rad(GEO.tilt_deg))
                   + GEO.height_m * np.sin(np.deg2rad(GEO.tilt_deg)))
    jac = plate_jacobian(GEO, x, y)
    eps = 1e-6
    for j, (dr, db) in enumerate(((eps, 0.0), (0.0, eps))):
        xp, yp = polar_to_plate(GEO, r + dr, b + db)
        xm, ym = polar_to_plate(GEO, r - dr, b - db)
        np.testing.assert_allclose(jac[:, 0, j], (xp - xm) / (2 * eps), rtol=1e-5)
        np.testing.assert_allclose(jac[:, 1, j], (yp - ym) / (2 * eps), rtol=1e-5)


# --- synthetic frames: the shadow test and the projection ------------------------------------
def speckle_frame(seed=0, level=1000.0):
    """A flat lit frame of fully developed speckle (exponential intensities)."""
    rng = np.random.default_rng(seed)
    return rng.exponential(level, GEO.shape)


def test_dark_patch_with_a_bright_face_before_it_is_an_anode_without_a_hole():
    """The shadow test along the beam: the same black patch is a protrusion's shadow when a
    bright return lies just before it in range, an opening when plain plate does."""
    det = ObjectDetector(ObjectDetectorConfig(), GEO)
    rows, cols = slice(200, 240), slice(120, 128)
    plain = speckle_frame()
    plain[rows, cols] *= 0.02
    faced = plain.copy()
    faced[190:196, cols] *= 6.0  # the face, 10 cm before the shadow
    (hole,) = det.detect(plain.astype(np.uint16))
    (anode,) = det.detect(faced.astype(np.uint16))
    assert hole.type == "hole" and anode.type == "anode"
    assert hole.descriptor[4] < 1.4 <= anode.descriptor[4]  # lead ratio


def test_detection_lies_where_the_geometry_puts_the_pixel():
    """A hole at a known polar window comes out at the plate point of its centre bin, in
    the body frame (the sonar's mount added)."""
    det = ObjectDetector(ObjectDetectorConfig(), GEO)
    image = speckle_frame(seed=1)
    image[250:270, 60:72] *= 0.02
    (hole,) = det.detect(image.astype(np.uint16))
    r = GEO.range_min_m + 259.5 * GEO.range_resolution_m
    b = float(np.interp(65.5, np.arange(GEO.n_beams), GEO.bearings_rad))
    x, y = polar_to_plate(GEO, r, b)
    expected = np.array([x + GEO.mount_x_m, y + GEO.mount_y_m])
    assert hole.type == "hole"
    assert np.hypot(*(hole.xy_b_m - expected)) < 0.05
    assert hole.range_m == pytest.approx(r, abs=0.05)
    assert hole.bearing_rad == pytest.approx(b, abs=np.deg2rad(1.0))
    assert mahalanobis2(hole, expected) < CHI2_2D_999


def test_sizes_are_in_metres_so_the_native_image_size_finds_the_same_hole():
    """At the BlueView's native 768 beams x 1666 bins the same 0.3 m opening, 4 m ahead,
    comes out at the same plate point as at the default size."""
    found = []
    for geo in (GEO, SonarGeometry(n_beams=768, n_range_bins=1666, range_min_m=0.0)):
        x, y = np.meshgrid(np.linspace(3.85, 4.15, 40), np.linspace(-0.15, 0.15, 40))
        col, row = plate_to_polar(geo, x, y)
        image = np.random.default_rng(2).exponential(1000.0, geo.shape)
        image[np.round(row).astype(int), np.round(col).astype(int)] *= 0.02
        (hole,) = ObjectDetector(ObjectDetectorConfig(), geo).detect(image.astype(np.uint16))
        assert hole.type == "hole"
        found.append(hole.xy_b_m - [geo.mount_x_m, geo.mount_y_m])
    np.testing.assert_allclose(found[0], [4.0, 0.0], atol=0.05)
    np.testing.assert_allclose(found[1], [4.0, 0.0], atol=0.05)


def test_flat_speckle_frame_has_no_detections():
    det = ObjectDetector(ObjectDetectorConfig(), GEO)
    for seed in range(3):
        assert det.detect(speckle_frame(seed).astype(np.uint16)) == ()


def test_wrong_image_shape_is_a_clear_error():
    det = ObjectDetector(ObjectDetectorConfig(), GEO)
    with pytest.raises(HullSlamError, match="shape"):
        det.detect(np.zeros((10, 10), np.uint16))


# --- rendered frames: objects at known positions ---------------------------------------------
@pytest.mark.parametrize("obj, ahead_m, left_m", [
    ({"type": "hole", "length_m": 0.3, "width_m": 0.3}, 4.0, 0.5),
    ({"type": "sea_chest_grating", "length_m": 1.6, "width_m": 1.0}, 4.5, -0.5),
    ({"type": "anode", "length_m": 0.5, "width_m": 0.15, "height_m": 0.08}, 3.0, 0.4),
], ids=["hole", "grating", "anode"])
def test_rendered_object_is_detected_with_its_type_within_its_covariance(obj, ahead_m, left_m):
    """An object ahead_m in front of the sonar's foot and left_m to the left: one detection,
    of its type, the true centre inside its 99.9 % ellipse."""
    x_b, y_b = GEO.mount_x_m + ahead_m, left_m
    ren = renderer([{"id": "o", "s_m": S0 + x_b, "g_m": G0 + y_b, **obj}])
    dets = detect(ren)
    assert [d.type for d in dets] == [obj["type"]]
    assert mahalanobis2(dets[0], np.array([x_b, y_b])) < CHI2_2D_999


def test_bilge_keel_is_detected_across_the_line():
    """From the flat side near the bilge, heading along the ship, the keel on the bilge: a
    line along body x, found within its across-line sigma."""
    ren = renderer(bilge_keel=True, bilge_keel_s_m=(90.0, 130.0))
    (keel,) = detect(ren, g=8.8)
    assert keel.type == "bilge_keel"
    assert abs(np.cos(keel.axis_b_rad)) > 0.95  # along the ship
    # Across the line the plate projection of the curved bilge puts it 2.5-3 m to the left.
    assert 2.3 < keel.xy_b_m[1] < 3.2
    across = np.array([-np.sin(keel.axis_b_rad), np.cos(keel.axis_b_rad)])
    assert across @ keel.cov_b @ across < 0.1**2


def test_plain_hull_yields_no_detections():
    """Fouling, weld butts and seams, waterline and bilge in view, default sonar defects."""
    ren = renderer()
    for s, g, seed in ((S0, G0, 1), (S0 + 7.0, 7.0, 2), (S0 + 20.0, 3.5, 3)):
        assert detect(ren, s, g, seed=seed) == ()


# --- truth labels ----------------------------------------------------------------------------
def test_frame_pose_chart_body_round_trip():
    pose = FramePose(10.0, 4.0, np.deg2rad(30.0))
    x, y = pose.to_body(12.0, 5.0)
    assert x == pytest.approx(2.0 * np.cos(np.deg2rad(30)) + np.sin(np.deg2rad(30)))
    s, g = pose.to_chart(x, y)
    assert (s, g) == (pytest.approx(12.0), pytest.approx(5.0))


def _det(kind: str, xy: tuple[float, float], score: float = 10.0) -> Detection:
    return Detection(kind, score, np.array(xy, float), np.eye(2) * 0.01, 4.0, 0.0, 200.0,
                     128.0, 0.0, np.zeros(5))


def test_labels_true_positive_duplicate_clutter_and_wrong_type():
    pose = FramePose(0.0, 0.0, 0.0)
    hole = HullObject("h", "hole", 5.0, 0.0, 0.3, 0.3)
    behind = HullObject("b", "anode", -5.0, 0.0, 0.5, 0.15, 0.07)  # behind the sonar
    dets = [_det("hole", (5.05, 0.0), 5.0), _det("hole", (5.0, 0.1), 9.0),
            _det("anode", (5.0, -0.1)), _det("hole", (8.0, 2.0)), _det("anode", (-5.0, 0.0))]
    labelled, in_view = label_frame(7, dets, pose, [hole, behind], GEO)
    assert [o.object_id for o in in_view] == ["h"]
    assert in_view[0].best_score == 9.0  # the higher-scored detection takes the object
    assert [d.true_positive for d in labelled] == [False, True, False, False, False]
    assert [d.object_id for d in labelled] == ["h", "h", "h", None, "b"]
    assert not labelled[4].counted
    np.testing.assert_allclose(labelled[1].error_b_m, [0.0, 0.1])
    assert labelled[1].nees == pytest.approx(1.0)
    p = pr_point(labelled, in_view, "hole", 0.0)
    assert (p.tp, p.fp, p.n_objects, p.detected) == (1, 2, 1, 1)
    assert pr_point(labelled, in_view, "hole", 9.5).detected == 0
    # The anode behind the sonar does not count, and a detection on it is left out.
    assert pr_point(labelled, in_view, "anode", 0.0).fp == 1


def test_read_visibility_and_its_errors(tmp_path):
    path = tmp_path / "visibility.csv"
    path.write_text("index,t,object_ids\n0,0.000000,a;b\n1,0.500000,\n")
    assert read_visibility(path) == {0: ("a", "b"), 1: ()}
    path.write_text("index,t\n0,0.0\n")
    with pytest.raises(HullSlamError, match="header"):
        read_visibility(path)
    path.write_text("index,t,object_ids\nx,0.0,a\n")
    with pytest.raises(HullSlamError, match="row 2"):
        read_visibility(path)
