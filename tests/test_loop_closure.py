"""The loop_closure and objects sources on rendered frames: a true revisit is accepted with the
relative pose close to the truth, aliasing is rejected, every candidate is kept with its
truth label; the sonar view resampling; the objects source's landmark constraints."""

from __future__ import annotations

import numpy as np
import pytest
from test_association import View
from test_object_detection import GEO, renderer

from hullslam.config.objects import ObjectAssociationConfig, ObjectsConfig
from hullslam.constraints import Keyframe, LandmarkObservation, LandmarkPrior, LoopClosure
from hullslam.frontend.base import FrontendContext, KeyframeEvent
from hullslam.frontend.objects.stage import CANDIDATE_HEADER, LoopClosureFrontend, ObjectsFrontend
from hullslam.geometry import se3
from hullslam.geometry.sonar import plate_to_polar, view_from
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.measurements import SonarFrame
from hullslam.trajectory import Trajectory, planar_quat

# Two gratings and a hole ahead of the robot at (100, 5.5) heading +s (the chart is the plate).
SCENE = [
    {"id": "g1", "type": "sea_chest_grating", "s_m": 105.0, "g_m": 4.5, "length_m": 1.6,
     "width_m": 1.0},
    {"id": "g2", "type": "sea_chest_grating", "s_m": 105.5, "g_m": 7.0, "length_m": 1.6,
     "width_m": 1.0},
    {"id": "h1", "type": "hole", "s_m": 104.0, "g_m": 6.0, "length_m": 0.3, "width_m": 0.3},
]
A = (100.0, 5.5, 0.0)
CONFIG = ObjectsConfig(association=ObjectAssociationConfig(confirm_sightings=1))


def frames(scene, poses, seeds):
    ren = renderer(scene)
    return [ren.render(*p, 0.0, np.random.default_rng(s)).image for p, s in zip(poses, seeds,
                                                                               strict=True)]


def run_revisit(scene_a, scene_b, B, drift, sigma_m=0.3, sigma_deg=2.0, config=CONFIG):
    """Keyframe 0 at A (t 0 s) sees scene_a; keyframe 1 at B (t 100 s) sees scene_b; the
    estimate has keyframe 0 right and keyframe 1 off by ``drift`` (x, y m, yaw rad) with the
    given sigma. Returns the stage and keyframe 1's constraints."""
    (im_a,) = frames(scene_a, [A], [5])
    (im_b,) = frames(scene_b, [B], [6])
    wA, wB = se3.planar(*A), se3.planar(*B)
    gt = Trajectory(np.array([0.0, 100.0]), np.array([[A[0], A[1], 0.0], [B[0], B[1], 0.0]]),
                    planar_quat(np.array([A[2], B[2]])))
    stage = LoopClosureFrontend.create(config, FrontendContext(GEO, groundtruth=gt))
    assert stage.after(KeyframeEvent(Keyframe(0, 0.0), SonarFrame(0, 0.0, im_a), {}),
                       View(wA[None], [0.01], [0.05])) == []
    view = View(np.stack([wA, wB @ se3.planar(*drift)]), [0.01, sigma_m], [0.05, sigma_deg])
    out = stage.after(KeyframeEvent(Keyframe(1, 100.0), SonarFrame(1, 100.0, im_b), {}), view)
    return stage, out, se3.inverse(wA) @ wB


@pytest.mark.parametrize("B", [(100.3, 5.8, np.deg2rad(3.0)), (100.4, 5.1, np.deg2rad(-4.0)),
                               (100.2, 5.3, np.deg2rad(-2.0))],
                         ids=["left_turned", "right_turned", "slightly_right"])
def test_a_true_revisit_is_accepted_with_the_relative_pose_close_to_truth(B):
    stage, out, truth = run_revisit(SCENE, SCENE, B, drift=(0.15, -0.1, np.deg2rad(1.0)))
    (closure,) = out
    assert isinstance(closure, LoopClosure) and (closure.key1, closure.key2) == (0, 1)
    err = se3.inverse(truth) @ closure.b1Tb2
    e = np.array([err[0, 3], err[1, 3], se3.yaw_of(err)])
    assert np.hypot(*e[:2]) < 0.10 and abs(np.rad2deg(e[2])) < 1.0
    # Its covariance covers the error (99.9 % of a 3-D Gaussian).
    assert e @ np.linalg.solve(closure.cov[np.ix_([3, 4, 2], [3, 4, 2])], e) < 16.27
    (row,) = [c for c in stage.candidates if c.kind == "keyframe"]
    assert row.accepted and row.truth_same == 1 and row.truth_error_m < 0.10
    assert row.verifier_score >= CONFIG.loop_closure.min_psr
    assert stage.summary().metrics["loop_closure_accepted"].value == 1


def test_aliasing_a_look_alike_place_is_rejected():
    """At B the robot truly sees a second pair of gratings and a hole placed as the first ones
    but 0.4 m across (a look-alike place); its estimate thinks it is back at A (sigma 0.5 m):
    the objects gate and agree, but the registration of the frames, whose background differs,
    gives no sharp peak and the closure is not taken."""
    shifted = [{**o, "id": o["id"] + "_b", "g_m": o["g_m"] + 0.4} for o in SCENE]
    twin = [{**o, "s_m": o["s_m"] + 30.0} for o in shifted]
    B = (130.0, 5.5, np.deg2rad(2.0))
    # Keyframe 1's estimate: at A's place, so drift = inv(wB) @ wA.
    wA, wB = se3.planar(*A), se3.planar(*B)
    d = se3.inverse(wB) @ wA
    stage, out, _ = run_revisit(SCENE + twin, SCENE + twin, B,
                                drift=(d[0, 3], d[1, 3] + 0.4, se3.yaw_of(d)),
                                sigma_m=0.5, sigma_deg=3.0)
    assert out == []
    scored = [c for c in stage.candidates if c.kind == "keyframe"]
    assert scored and all(not c.accepted for c in scored)
    assert max(c.verifier_score for c in scored) < CONFIG.loop_closure.min_psr
    assert all(c.truth_same == 0 for c in stage.candidates if c.kind == "object")


def test_every_candidate_is_a_row_of_loop_candidates_csv():
    stage, _, _ = run_revisit(SCENE, SCENE, (100.3, 5.8, np.deg2rad(3.0)),
                              drift=(0.15, -0.1, np.deg2rad(1.0)))
    table = stage.summary().tables["loop_candidates.csv"]
    assert table.header == CANDIDATE_HEADER
    kinds = [r[1] for r in table.rows]
    assert kinds.count("keyframe") == 1 and kinds.count("object") >= 2
    assert {r[10] for r in table.rows} <= {0, 1}  # labelled from the ground truth


def test_view_from_moves_a_plate_point_to_where_the_other_pose_sees_it():
    """A bright dot on the plate seen from pose k; resampled to pose r, it sits at the pixel
    where r sees that plate point."""
    rows, cols = GEO.shape
    image = np.zeros((rows, cols), np.float32)
    p_b = np.array([5.0, 0.6])  # body k, m
    col, row = plate_to_polar(GEO, p_b[0] - GEO.mount_x_m, p_b[1] - GEO.mount_y_m)
    image[int(round(float(row))) - 2:int(round(float(row))) + 3,
          int(round(float(col))) - 2:int(round(float(col))) + 3] = 1.0
    rTk = se3.planar(0.3, -0.2, np.deg2rad(4.0))
    view, valid = view_from(image, GEO, se3.inverse(rTk))
    q = (rTk @ np.r_[p_b, 0.0, 1.0])[:2]
    col_r, row_r = plate_to_polar(GEO, q[0] - GEO.mount_x_m, q[1] - GEO.mount_y_m)
    peak = np.unravel_index(np.argmax(view), view.shape)
    assert abs(peak[0] - row_r) <= 2.5 and abs(peak[1] - col_r) <= 2.5
    assert valid.any() and not valid.all()


def test_objects_source_sends_the_map_prior_once_then_observations():
    """An a-priori grating on the hull: its first association comes with a LandmarkPrior at
    the map's point, later ones only with the bearing-range observation, which the detector's
    body point reproduces through the sonar geometry."""
    hull = Hull()
    obj = HullObject("grating_1", "sea_chest_grating", 105.0, 4.5, 1.6, 1.0)
    (image,) = frames([{"id": obj.id, "type": obj.type, "s_m": obj.s_m, "g_m": obj.g_m,
                        "length_m": obj.length_m, "width_m": obj.width_m}], [A], [5])
    stage = ObjectsFrontend.create(CONFIG, FrontendContext(GEO, hull=hull, objects=(obj,)))
    sRb, p = hull.pose(np.array([A[0]]), np.array([A[1]]), np.array([A[2]]))
    wTb = se3.pose(sRb[0], p[0])
    view = View(wTb[None], [0.05], [0.5])
    event = KeyframeEvent(Keyframe(0, 0.0), SonarFrame(0, 0.0, image), {})
    first = stage.after(event, view)
    assert [type(c) for c in first] == [LandmarkPrior, LandmarkObservation]
    np.testing.assert_allclose(first[0].w_p, hull.point(obj.s_m, obj.g_m).reshape(3))
    obs = first[1]
    assert obs.landmark_id == "grating_1" and obs.key == 0
    np.linalg.cholesky(obs.cov)
    again = stage.after(KeyframeEvent(Keyframe(1, 1.0), SonarFrame(1, 1.0, image), {}),
                        View(np.stack([wTb, wTb]), [0.05, 0.05], [0.5, 0.5]))
    assert [type(c) for c in again] == [LandmarkObservation]


def test_a_revisit_whose_views_do_not_overlap_is_scored_not_registered():
    """A guess that puts the reference's view beside this frame's fan: nothing to compare,
    the candidate gets no score (and no error from an all-masked registration)."""
    (image,) = frames(SCENE, [A], [5])
    stage = LoopClosureFrontend.create(CONFIG, FrontendContext(GEO))
    _, _, psr = stage._register(image, image, se3.planar(0.0, 25.0, 0.0))
    assert psr == -np.inf


def counting_registrations(monkeypatch) -> list[int]:
    """Count LoopClosureFrontend._register calls (one per rotation tried, plus the last)."""
    calls: list[int] = []
    register = LoopClosureFrontend._register

    def counted(self, *args):
        calls.append(1)
        return register(self, *args)

    monkeypatch.setattr(LoopClosureFrontend, "_register", counted)
    return calls


@pytest.mark.parametrize(("sigma_deg", "registrations"), [(0.01, 4), (2.0, 6)])
def test_the_rotations_tried_cover_three_sigma_of_the_guess(monkeypatch, sigma_deg,
                                                            registrations):
    """One object: the guess's rotation is the estimate's. Sure to its floor (0.5 deg, 3
    sigma 1.5 deg) one 2 deg step either way is tried, then the last registration (4); at 2
    deg sigma the whole +-4 deg search (5 tries + 1)."""
    calls = counting_registrations(monkeypatch)
    hole = [o for o in SCENE if o["id"] == "h1"]
    stage, out, _ = run_revisit(hole, hole, (100.3, 5.6, np.deg2rad(0.3)),
                                drift=(0.05, -0.05, np.deg2rad(0.2)), sigma_m=0.1,
                                sigma_deg=sigma_deg)
    assert len([c for c in stage.candidates if c.kind == "keyframe"]) == 1
    assert len(calls) == registrations


def test_a_rejected_reference_is_not_verified_again_for_retry_s():
    """The look-alike place of the aliasing test, seen at keyframes 1-3 (t 100, 101, 102 s):
    rejected at t 100, the reference is skipped at 101 (under retry_s 2 s) and verified again
    at 102."""
    shifted = [{**o, "id": o["id"] + "_b", "g_m": o["g_m"] + 0.4} for o in SCENE]
    scene = SCENE + [{**o, "s_m": o["s_m"] + 30.0} for o in shifted]
    B = (130.0, 5.5, np.deg2rad(2.0))
    (im_a,) = frames(scene, [A], [5])
    (im_b,) = frames(scene, [B], [6])
    wA, wB = se3.planar(*A), se3.planar(*B)
    wEst = wB @ (se3.inverse(wB) @ wA @ se3.planar(0.0, 0.4, 0.0))  # at A's place, 0.4 m off
    stage = LoopClosureFrontend.create(CONFIG, FrontendContext(GEO))
    stage.after(KeyframeEvent(Keyframe(0, 0.0), SonarFrame(0, 0.0, im_a), {}),
                View(wA[None], [0.01], [0.05]))
    scored = []
    for k, t in ((1, 100.0), (2, 101.0), (3, 102.0)):
        view = View(np.stack([wA] + [wEst] * k), [0.01] + [0.5] * k, [0.05] + [3.0] * k)
        assert stage.after(KeyframeEvent(Keyframe(k, t), SonarFrame(k, t, im_b), {}),
                           view) == []
        scored.append(len([c for c in stage.candidates if c.kind == "keyframe"]))
    assert CONFIG.loop_closure.retry_s == 2.0
    assert scored[0] >= 1 and scored[1] == scored[0] and scored[2] > scored[1]
