"""Object association: the Mahalanobis gate under the back-end's marginals, the pairwise joint
test (aliasing left out), the spatial index, and the sources' LandmarkObservation."""

from __future__ import annotations

import numpy as np
import pytest

from hullslam.config.objects import ObjectAssociationConfig
from hullslam.frontend.objects import Detection
from hullslam.frontend.objects.association import (
    MapObject,
    ObjectMap,
    PoseSource,
    SpatialIndex,
    maximal_cliques,
)
from hullslam.geometry import se3

ROW = [(52.0 + 1.5 * n, 7.6) for n in range(5)]  # a row of identical anodes, 1.5 m apart


class View:
    """A back-end's estimate and marginals, given: poses (K, 4, 4), sigmas per key."""

    def __init__(self, wTb: np.ndarray, sigma_m: list[float], sigma_deg: list[float]) -> None:
        self.wTb = np.asarray(wTb)
        self.covs = [np.diag(np.r_[np.full(3, np.deg2rad(a)) ** 2, np.full(3, s) ** 2])
                     for s, a in zip(sigma_m, sigma_deg, strict=True)]
        self.asked: list[int] = []

    def pose(self, key: int) -> np.ndarray:
        return self.wTb[key]

    def landmark(self, landmark_id: str) -> None:
        return None

    def marginal_covariance(self, key: int) -> np.ndarray:
        self.asked.append(key)
        return self.covs[key]


def det(kind: str, xy_b, sigma_m: float = 0.05, score: float = 10.0) -> Detection:
    return Detection(kind, score, np.asarray(xy_b, float), np.eye(2) * sigma_m ** 2,
                     float(np.hypot(*xy_b)), 0.0, 0.0, 0.0, 0.0, np.zeros(5))


def apriori(points, kind="anode") -> list[MapObject]:
    return [MapObject(f"{kind}_{n}", kind, w_p=np.array([s, g, 0.0]))
            for n, (s, g) in enumerate(points)]


def seen_from(wTb: np.ndarray, points) -> list[np.ndarray]:
    """Body xy of world points (plate world, z = 0) seen from pose wTb."""
    bTw = se3.inverse(wTb)
    return [(bTw @ np.array([s, g, 0.0, 1.0]))[:2] for s, g in points]


def associate(objects, dets, view, **kw):
    m = ObjectMap(ObjectAssociationConfig(), objects, revisit_s=60.0, **kw)
    poses = PoseSource(view)
    pairs = m.gate(dets, 0, poses)
    return m, m.associate(dets, pairs)


def accepted_ids(m, assoc) -> dict[int, str]:
    return {assoc.pairs[n].i: m.objects[assoc.pairs[n].j].id for n in assoc.accepted}


def test_a_true_view_of_the_row_is_accepted_object_for_object():
    """The robot 4 m before the middle anode, its estimate 0.1 m off with 0.15 m sigma: each
    detection gates only its own anode and all three are accepted."""
    true = se3.planar(51.0, 5.0, np.deg2rad(20.0))
    est = se3.planar(51.1, 4.95, np.deg2rad(20.5))
    dets = [det("anode", xy) for xy in seen_from(true, ROW[:3])]
    m, assoc = associate(apriori(ROW), dets, View(est[None], [0.15], [1.0]))
    assert accepted_ids(m, assoc) == {0: "anode_0", 1: "anode_1", 2: "anode_2"}
    assert all(p.d2 < 9.21 for p in assoc.pairs)


def test_a_wrong_candidate_outside_the_gate_is_not_a_pair():
    """A detected anode 0.75 m from every map anode (between two), under 0.1 m of pose and
    0.05 m of map uncertainty, gates none of them; a hole at an anode's place is another type."""
    pose = se3.planar(51.0, 5.0, 0.0)
    between = seen_from(pose, [(52.75, 7.6)])[0]
    at_anode = seen_from(pose, [ROW[0]])[0]
    m, assoc = associate(apriori(ROW), [det("anode", between), det("hole", at_anode)],
                         View(pose[None], [0.1], [0.5]))
    assert assoc.pairs == () and not assoc.accepted


def test_aliasing_row_under_a_large_uncertainty_is_left_out():
    """Pose sigma 1.5 m (one anode spacing): three detections of the row gate several anodes
    each; the true assignment and the one shifted by a spacing are equally consistent, so
    nothing is accepted (a missed association, not a wrong one)."""
    true = se3.planar(51.0, 5.0, 0.0)
    dets = [det("anode", xy) for xy in seen_from(true, ROW[1:4])]
    m, assoc = associate(apriori(ROW), dets, View(true[None], [1.5], [1.0]))
    assert len(assoc.pairs) > len(dets)  # the gate let the neighbours in
    assert max(assoc.support) == 3
    assert not assoc.accepted


def test_joint_test_rejects_an_injected_wrong_candidate():
    """Three true associations plus, for every detection, a wrong same-type object put in past
    the gate (wrong_candidate_share 1): the wrong ones are inconsistent with the others (3 m
    to 4.5 m off) and only the true set is accepted."""
    far = [(70.0, 7.6), (75.0, 3.0), (80.0, 9.0)]
    true = se3.planar(51.0, 5.0, 0.0)
    dets = [det("anode", xy) for xy in seen_from(true, ROW[:3])]
    m, assoc = associate(apriori(ROW[:3] + far), dets, View(true[None], [0.1], [0.5]),
                         rng=np.random.default_rng(1), wrong_share=1.0)
    assert sum(p.injected for p in assoc.pairs) == 3
    assert accepted_ids(m, assoc) == {0: "anode_0", 1: "anode_1", 2: "anode_2"}
    assert not any(assoc.pairs[n].injected for n in assoc.accepted)


def test_the_gate_uses_the_uncertainty_relative_to_the_objects_reference():
    """A mapped object seen from keyframe 0 (sigma 1 m): seen again from keyframe 1 (sigma
    1.01 m, almost all of it shared along the chain) it is gated with the small relative
    uncertainty, so a detection 0.5 m off is out of the gate, while a detection of the same
    object at its true place is in."""
    w0 = se3.planar(10.0, 2.0, 0.0)
    w1 = se3.planar(10.5, 2.0, 0.0)
    view = View(np.stack([w0, w1]), [1.0, 1.01], [0.2, 0.21])
    m = ObjectMap(ObjectAssociationConfig(confirm_sightings=1), [], revisit_s=60.0)
    poses = PoseSource(view)
    m.add(det("hole", (3.0, 0.5)), 0, 0.0, poses)
    assert m.objects[0].confirmed and m.objects[0].ref_key == 0
    on = m.gate([det("hole", (2.5, 0.5))], 1, PoseSource(view))
    off = m.gate([det("hole", (2.5, 1.0))], 1, PoseSource(view))
    assert len(on) == 1 and on[0].d2 < 1.0
    assert off == []
    assert 0 in view.asked and 1 in view.asked  # both marginals were read


def test_maximal_cliques_of_a_small_graph():
    # 0-1-2 a triangle, 2-3 an edge, 4 alone.
    adj = [{1, 2}, {0, 2}, {0, 1, 3}, {2}, set()]
    assert set(maximal_cliques(adj)) == {frozenset({0, 1, 2}), frozenset({2, 3}),
                                         frozenset({4})}


@pytest.mark.parametrize("n", [10, 200])
def test_spatial_index_finds_what_a_scan_finds(n):
    rng = np.random.default_rng(n)
    points = rng.uniform(0, 50, (n, 3))
    index = SpatialIndex()
    index.rebuild(points[: n // 2])
    for i in range(n // 2, n):
        index.add(i, points[i], lambda i=i: points[: i + 1])
    assert len(index) == n
    for q in rng.uniform(0, 50, (20, 3)):
        want = set(np.flatnonzero(np.linalg.norm(points - q, axis=1) <= 5.0))
        assert set(index.query(q, 5.0)) == want
