"""Detections to map objects: a spatial index, the Mahalanobis gate and the joint test.

The map holds the a-priori objects (objects.yaml, placed on the hull: world points with the
map's own sigma) and the objects mapped so far, each attached to the keyframe that saw it
best on its first visit (its reference): its world point is that keyframe's current pose
estimate applied to the detection's body point, so it follows the estimate of any back-end
(only ``EstimateView`` is read).

Gate. A detection z (body xy, covariance R) of keyframe k against object j predicted at
q = kTw p_j (body point, 3-vector): innovation z - q_xy, covariance
S = H P_rel H^T + R + M_j with H = [[q]x, -I] (rows x, y; Pose3 tangent order, right
perturbation of the pose), M_j the object's own covariance in body k, and P_rel the
uncertainty of pose k relative to the object's reference: P_k - A P_ref A^T with
A = Ad(kTref) (the growth of the marginal along the chain since the reference, exact for a
chain of odometry; clipped to a floor after loop closures), P_k for an a-priori object.

Joint test (pairwise consistency, as in PCM). Two associations (i, j), (i', j') are
consistent when the vector between the detections matches the one between the objects: the
pose's translation cancels, its rotation and the objects' relative uncertainty remain. The
largest set of mutually consistent associations (a maximum clique, Bron-Kerbosch) is taken;
an association of it that another set at most one smaller assigns differently (the same
detection to another object or the same object to another detection) is ambiguous and left
out: a row of identical anodes shifted by one spacing, a single detection gated by two
gratings.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import chi2

from hullslam.config.objects import ObjectAssociationConfig
from hullslam.frontend.objects.detector import Detection
from hullslam.geometry import se3

# Pending (unindexed) objects before the index is rebuilt: at least this many, else
# sqrt(n): a query costs O(log n + sqrt n), an insertion O(sqrt n log n) amortised.
MIN_PENDING = 32


@dataclass
class MapObject:
    """One object of the map (mutable state of the association).

    id: the landmark id (the a-priori map's, or "obj_NNNNN"). type: a detector type.
    w_p: (3,) world point of an a-priori object (None for a mapped one). ref_key, ref_t_s,
    ref_xy_b, ref_cov_b, ref_score: the reference sighting (keyframe, time, body xy (2,) m,
    its covariance (2, 2), detection score); None before the first sighting. last_t_s: the
    last sighting. sightings: how many; confirmed: in the map (a new object becomes so at
    ``confirm_sightings``).
    """

    id: str
    type: str
    w_p: np.ndarray | None = None
    ref_key: int | None = None
    ref_t_s: float = np.nan
    ref_xy_b: np.ndarray | None = None
    ref_cov_b: np.ndarray | None = None
    ref_score: float = -np.inf
    last_t_s: float = np.nan
    sightings: int = 0
    confirmed: bool = True

    @property
    def apriori(self) -> bool:
        return self.w_p is not None


class SpatialIndex:
    """Objects by world point: a cKDTree over the points at the last rebuild plus a short
    list of those added since (rebuilt when it exceeds max(MIN_PENDING, sqrt n))."""

    def __init__(self) -> None:
        self._tree: cKDTree | None = None
        self._indexed: np.ndarray = np.zeros(0, dtype=int)
        self._pending: list[tuple[int, np.ndarray]] = []

    def __len__(self) -> int:
        return len(self._indexed) + len(self._pending)

    def rebuild(self, points: np.ndarray) -> None:
        """Index every object afresh at ``points`` (n, 3) (object i at row i)."""
        self._indexed = np.arange(len(points))
        self._tree = cKDTree(points) if len(points) else None
        self._pending = []

    def add(self, i: int, point: np.ndarray, points: Callable) -> None:
        """Add object i at ``point`` (3,); ``points()`` gives every object's current point
        for a rebuild."""
        self._pending.append((i, np.asarray(point, dtype=float)))
        if len(self._pending) > max(MIN_PENDING, int(np.sqrt(len(self)))):
            self.rebuild(points())

    def query(self, point: np.ndarray, radius_m: float) -> list[int]:
        """Objects within ``radius_m`` of ``point`` (3,)."""
        out = [] if self._tree is None else [int(self._indexed[i]) for i in
                                             self._tree.query_ball_point(point, radius_m)]
        out.extend(i for i, p in self._pending if np.sum((p - point) ** 2) <= radius_m ** 2)
        return out


@dataclass(frozen=True)
class Pair:
    """A gated association: detection i with object j (``ObjectMap.objects`` index).

    d2: squared Mahalanobis distance; q_b: (3,) the object's predicted point in body k;
    cov_obj_b: (2, 2) the object's own covariance in body k; p_rel: (6, 6) the pose's
    uncertainty relative to the object's reference; ref_key: the reference (None for an
    a-priori object not yet seen); injected: a wrong candidate put in on purpose
    (``wrong_candidate_share``).
    """

    i: int
    j: int
    d2: float
    q_b: np.ndarray
    cov_obj_b: np.ndarray
    p_rel: np.ndarray
    ref_key: int | None
    injected: bool = False


@dataclass(frozen=True)
class Association:
    """The joint test's answer for one keyframe: every gated pair, the accepted ones (indices
    into ``pairs``) and the support of each pair (the size of the largest consistent set
    holding it)."""

    pairs: tuple[Pair, ...]
    accepted: frozenset[int]
    support: tuple[int, ...]


@dataclass
class PoseSource:
    """The back-end's poses, landmarks and marginals for one keyframe's stage: each asked of
    the view (``EstimateView``) one key at a time and at most once, so a keyframe costs
    what it reads, not the length of the mission (the whole estimate is never made here)."""

    view: object
    _poses: dict[int, np.ndarray] = field(default_factory=dict)
    _landmarks: dict[str, np.ndarray | None] = field(default_factory=dict)
    _covs: dict[int, np.ndarray] = field(default_factory=dict)

    def pose(self, key: int) -> np.ndarray:
        if key not in self._poses:
            self._poses[key] = np.asarray(self.view.pose(key), dtype=float)
        return self._poses[key]

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        if landmark_id not in self._landmarks:
            p = self.view.landmark(landmark_id)
            self._landmarks[landmark_id] = None if p is None else np.asarray(p, dtype=float)
        return self._landmarks[landmark_id]

    def cov(self, key: int) -> np.ndarray:
        if key not in self._covs:
            self._covs[key] = np.asarray(self.view.marginal_covariance(key), dtype=float)
        return self._covs[key]


class ObjectMap:
    """The a-priori and mapped objects, their index, and the association of a keyframe's
    detections (see the module docstring).

    revisit_s: sightings this long after an object's reference are a revisit (its
    reference stays); rng, wrong_share: the robustness study's injected wrong candidates.
    """

    def __init__(self, config: ObjectAssociationConfig, apriori: Sequence[MapObject],
                 revisit_s: float, rng: np.random.Generator | None = None,
                 wrong_share: float = 0.0) -> None:
        self.config, self.revisit_s = config, revisit_s
        self.objects: list[MapObject] = list(apriori)
        self.by_id = {o.id: i for i, o in enumerate(self.objects)}
        self.gate_d2 = float(chi2.ppf(config.gate_probability, 2))
        self.pair_d2 = float(chi2.ppf(config.pairwise_probability, 2))
        floor = np.r_[np.full(3, np.deg2rad(config.floor_sigma_deg)),
                      np.full(3, config.floor_sigma_m)]
        self.floor = np.diag(floor ** 2)
        self.index = SpatialIndex()
        self.index.rebuild(self._static_points())
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.wrong_share = wrong_share
        self._n_new = 0
        self._tentative: list[MapObject] = []  # new objects not yet confirmed (or dropped)
        # Objects per reference keyframe, and the keyframes no object refers to any more
        # (for a stage that keeps the reference frames: it takes them with ``released``).
        self.ref_count: Counter[int] = Counter()
        self._released: set[int] = set()

    def _static_points(self) -> np.ndarray:
        """World points for the index without an estimate: a-priori points; a mapped object
        is added with its point when mapped (see ``add``)."""
        return np.array([o.w_p for o in self.objects]).reshape(-1, 3)

    # --- the map ----------------------------------------------------------------------------
    def world_point(self, obj: MapObject, poses: PoseSource) -> np.ndarray:
        """The object's world point (3,) under the current estimate: a back-end's landmark
        when it has one, else its reference keyframe's pose applied to the reference
        sighting."""
        if obj.apriori:
            return obj.w_p
        lm = poses.landmark(obj.id)
        if lm is not None:
            return lm
        return (poses.pose(obj.ref_key) @ np.r_[obj.ref_xy_b, 0.0, 1.0])[:3]

    def add(self, det: Detection, key: int, t_s: float, poses: PoseSource) -> MapObject:
        """A new (tentative) object from a detection no map object gated."""
        self._n_new += 1
        obj = MapObject(f"obj_{self._n_new:05d}", det.type, confirmed=False)
        self.sighted(obj, det, key, t_s)
        self.objects.append(obj)
        if not obj.confirmed:
            self._tentative.append(obj)
        i = len(self.objects) - 1
        self.by_id[obj.id] = i
        self.index.add(i, self.world_point(obj, poses), lambda: self.points(poses))
        return obj

    def points(self, poses: PoseSource) -> np.ndarray:
        """Every object's current world point (n, 3)."""
        return np.array([self.world_point(o, poses) for o in self.objects]).reshape(-1, 3)

    def sighted(self, obj: MapObject, det: Detection, key: int, t_s: float) -> bool:
        """Record a sighting; the first visit's best-scored one becomes the reference.
        Returns whether the reference changed."""
        first_visit = obj.ref_key is None or t_s - obj.ref_t_s < self.revisit_s
        obj.last_t_s = t_s
        obj.sightings += 1
        if not obj.confirmed and obj.sightings >= self.config.confirm_sightings:
            obj.confirmed = True
        if first_visit and det.score > obj.ref_score:
            self._release(obj.ref_key)
            self.ref_count[key] += 1
            obj.ref_key, obj.ref_t_s, obj.ref_score = key, t_s, det.score
            obj.ref_xy_b, obj.ref_cov_b = det.xy_b_m.copy(), det.cov_b.copy()
            return True
        return False

    def _release(self, key: int | None) -> None:
        if key is not None:
            self.ref_count[key] -= 1
            if self.ref_count[key] <= 0:
                del self.ref_count[key]
                self._released.add(key)

    def released(self) -> set[int]:
        """The reference keyframes released since the last call."""
        out, self._released = self._released, set()
        return out

    def drop_stale(self, t_s: float, poses: PoseSource) -> list[MapObject]:
        """Forget tentative objects not seen for ``tentative_timeout_s`` (clutter); only the
        tentative ones are looked at, not the whole map."""
        self._tentative = [o for o in self._tentative if not o.confirmed]
        stale = [o for o in self._tentative if t_s - o.last_t_s > self.config.tentative_timeout_s]
        if stale:
            gone = {id(o) for o in stale}
            for o in stale:
                self._release(o.ref_key)
            self._tentative = [o for o in self._tentative if id(o) not in gone]
            self.objects = [o for o in self.objects if id(o) not in gone]
            self.by_id = {o.id: i for i, o in enumerate(self.objects)}
            self.index.rebuild(self.points(poses))
        return stale

    # --- gate -------------------------------------------------------------------------------
    def gate(self, dets: Sequence[Detection], key: int, poses: PoseSource) -> list[Pair]:
        """Every (detection, same-type object) pair within the Mahalanobis gate, plus (with
        ``wrong_share``) injected wrong ones."""
        kTw = se3.inverse(poses.pose(key))
        P_k = poses.cov(key)
        lam = float(np.linalg.eigvalsh(P_k[3:, 3:]).max())
        rot = float(np.linalg.eigvalsh(P_k[:3, :3]).max())
        wTk = poses.pose(key)
        out: list[Pair] = []
        for i, d in enumerate(dets):
            w_d = (wTk @ np.r_[d.xy_b_m, 0.0, 1.0])[:3]
            reach = float(np.hypot(*d.xy_b_m))
            sigma = np.sqrt(lam + rot * reach ** 2 + np.linalg.eigvalsh(d.cov_b).max()
                            + self.config.map_sigma_m ** 2)
            radius = np.sqrt(self.gate_d2) * sigma + self.config.index_slack_m
            found = [j for j in self.index.query(w_d, radius)
                     if self.objects[j].type == d.type]
            for j in found:
                pair = self._pair(i, j, d, key, kTw, P_k, poses)
                if pair.d2 <= self.gate_d2:
                    out.append(pair)
            if self.wrong_share and self.rng.random() < self.wrong_share:
                wrong = [j for j, o in enumerate(self.objects)
                         if o.type == d.type and o.confirmed and j not in found]
                if wrong:
                    j = wrong[int(self.rng.integers(len(wrong)))]
                    pair = self._pair(i, j, d, key, kTw, P_k, poses)
                    out.append(Pair(pair.i, pair.j, pair.d2, pair.q_b, pair.cov_obj_b,
                                    pair.p_rel, pair.ref_key, injected=True))
        return out

    def _pair(self, i: int, j: int, d: Detection, key: int, kTw: np.ndarray, P_k: np.ndarray,
              poses: PoseSource) -> Pair:
        obj = self.objects[j]
        q = (kTw @ np.r_[self.world_point(obj, poses), 1.0])[:3]
        if obj.apriori or obj.ref_key is None:
            p_rel = P_k
            m = np.eye(2) * self.config.map_sigma_m ** 2 if obj.apriori else np.zeros((2, 2))
        else:
            A = se3.adjoint(kTw @ poses.pose(obj.ref_key))
            p_rel = clip_psd(P_k - A @ poses.cov(obj.ref_key) @ A.T, self.floor)
            kRref = (kTw @ poses.pose(obj.ref_key))[:2, :2]
            m = kRref @ obj.ref_cov_b @ kRref.T
        H = np.hstack([se3.skew(q), -np.eye(3)])[:2]
        S = H @ p_rel @ H.T + d.cov_b + m
        nu = d.xy_b_m - q[:2]
        return Pair(i, j, float(nu @ np.linalg.solve(S, nu)), q, m, p_rel, obj.ref_key)

    # --- joint test -------------------------------------------------------------------------
    def consistent(self, a: Pair, b: Pair, dets: Sequence[Detection]) -> bool:
        """Pairwise consistency of two associations of different detections and objects."""
        dz = dets[a.i].xy_b_m - dets[b.i].xy_b_m
        dq = a.q_b - b.q_b
        H = se3.skew(dq)[:2]
        p_rot = a.p_rel[:3, :3] if np.trace(a.p_rel) >= np.trace(b.p_rel) else b.p_rel[:3, :3]
        # Objects attached to different references carry those keyframes' relative error.
        diff = a.p_rel - b.p_rel
        w, v = np.linalg.eigh(0.5 * (diff + diff.T))
        extra = (v * np.abs(w)) @ v.T
        Hb = np.hstack([se3.skew(b.q_b), -np.eye(3)])[:2]
        S = (H @ p_rot @ H.T + dets[a.i].cov_b + dets[b.i].cov_b + a.cov_obj_b + b.cov_obj_b
             + Hb @ extra @ Hb.T)
        r = dz - dq[:2]
        return float(r @ np.linalg.solve(S, r)) <= self.pair_d2

    def associate(self, dets: Sequence[Detection], pairs: Sequence[Pair]) -> Association:
        """The largest consistent set of pairs, ambiguous ones left out."""
        n = len(pairs)
        adj = [set() for _ in range(n)]
        for a in range(n):
            for b in range(a + 1, n):
                pa, pb = pairs[a], pairs[b]
                if pa.i != pb.i and pa.j != pb.j and self.consistent(pa, pb, dets):
                    adj[a].add(b)
                    adj[b].add(a)
        cliques = list(maximal_cliques(adj))
        support = [0] * n
        for c in cliques:
            for p in c:
                support[p] = max(support[p], len(c))
        if not cliques:
            return Association(tuple(pairs), frozenset(), tuple(support))
        best = min(cliques, key=lambda c: (-len(c), sum(pairs[p].d2 for p in c)))
        size = len(best)
        accepted = set()
        for p in best:
            i, j = pairs[p].i, pairs[p].j
            rivals = [q for q in range(n) if (pairs[q].i == i) != (pairs[q].j == j)]
            if not any(support[q] >= max(size - 1, 1) for q in rivals):
                accepted.add(p)
        return Association(tuple(pairs), frozenset(accepted), tuple(support))


def clip_psd(P: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """The symmetric part of P with negative eigenvalues set to 0, plus ``floor``."""
    w, v = np.linalg.eigh(0.5 * (P + P.T))
    return (v * np.maximum(w, 0.0)) @ v.T + floor


def maximal_cliques(adj: Sequence[set[int]]) -> Iterator[frozenset[int]]:
    """Every maximal clique of an undirected graph (Bron-Kerbosch with a pivot)."""
    def expand(r: set[int], p: set[int], x: set[int]) -> Iterator[frozenset[int]]:
        if not p and not x:
            yield frozenset(r)
            return
        pivot = max(p | x, key=lambda u: len(adj[u] & p))
        for v in list(p - adj[pivot]):
            yield from expand(r | {v}, p & adj[v], x & adj[v])
            p = p - {v}
            x = x | {v}

    yield from expand(set(), set(range(len(adj))), set())
