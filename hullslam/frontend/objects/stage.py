"""The ``objects`` and ``loop_closure`` sources: stages that read the back-end's estimate.

At each keyframe (after the back-end has added it) the stage detects objects in the keyframe's
sonar frame, gates them against the map with the back-end's marginals and keeps the jointly
consistent associations (``association.ObjectMap``). Then:

- ``objects`` turns every accepted association with a map object in the graph's map (the
  a-priori map, or a mapped object once confirmed) into a ``LandmarkObservation``
  (bearing-range from the sonar, covariance through the plate projection): the landmark
  factors of iSAM2, the updates of a filter.
- ``loop_closure`` looks for revisits: accepted associations with map objects (a-priori or
  mapped) whose reference sighting (the best of their first visit) is at least
  ``min_gap_s`` older. Per such reference keyframe (the ones
  with most matched objects first) the two sonar frames are registered
  (``register_sonar``); the closure is kept when the registration is sure (PSR), agrees with
  the estimate's relative pose under its uncertainty (Mahalanobis, 3 dof) and carries every
  matched object onto its detection (2 dof each). The registration gives the
  ``LoopClosure``'s relative pose.

Every scored candidate is kept for ``loop_candidates.csv`` (``candidate_table``): one row per
gated association (kind ``object``) and per verified keyframe pair (kind ``keyframe``), with
the detector's and the verifier's scores, whether it was accepted and, with the recording's
ground truth, whether it truly is the same object or place (``truth_same``).

Switched on together, the loop-closure stage sends the landmark constraints as well (one map,
one detection pass) and the objects stage stands aside.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections import defaultdict
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.stats import chi2

from hullslam.config.objects import ObjectsConfig
from hullslam.constraints import (
    Constraint,
    Keyframe,
    LandmarkObservation,
    LandmarkPrior,
    LoopClosure,
    planar_covariance,
)
from hullslam.frontend.base import (
    EstimateView,
    FrontendContext,
    FrontendSummary,
    KeyframeEvent,
    Table,
)
from hullslam.frontend.objects.association import Association, MapObject, ObjectMap, PoseSource
from hullslam.frontend.objects.detector import DETECTED_TYPES, Detection, ObjectDetector
from hullslam.frontend.registration import register_sonar
from hullslam.frontend.sonar_odometry import body_motion, forward_scale
from hullslam.geometry import se3
from hullslam.geometry.se3 import PLANAR
from hullslam.geometry.sonar import plate_jacobian, view_from
from hullslam.measurements import Measurement
from hullslam.types import Metric

CANDIDATE_HEADER = ("t", "kind", "key", "ref_key", "object_id", "type", "detector_score",
                    "gate_d2", "verifier_score", "accepted", "truth_same", "truth_error_m",
                    "time_ms")
# (roll, pitch, z) sigmas of a planar loop closure: rad, rad, m (the hull prior holds them).
OUT_OF_PLANE_SIGMA = (np.deg2rad(2.0), np.deg2rad(2.0), 0.05)
# A revisit is verified only when the resampled view holds at least this share of the
# reference frame's bins (else the registration has next to nothing to compare).
MIN_OVERLAP = 0.1


@dataclass(frozen=True)
class Candidate:
    """One row of loop_candidates.csv.

    kind "object": detection and map object (object_id; ref_key its reference keyframe, -1
    for an a-priori object not yet seen), detector_score the detection's, gate_d2 its squared
    Mahalanobis distance, verifier_score the joint test's support (the largest consistent set
    holding it), accepted by the joint test; time_ms the keyframe's detection and
    association. kind "keyframe": a revisit ref_key -> key through the matched objects
    (object_id, ";"-joined), detector_score the weakest of their detections, gate_d2 the
    squared Mahalanobis distance of the verified relative pose to the estimate's,
    verifier_score the registration's PSR, accepted as a LoopClosure; truth_error_m the
    verified relative pose's translation error against the ground truth; time_ms its
    verification. truth_same: 1 same object or place, 0 not, None without ground truth.
    """

    t_s: float
    kind: str
    key: int
    ref_key: int
    object_id: str
    type: str
    detector_score: float
    gate_d2: float
    verifier_score: float
    accepted: bool
    truth_same: int | None
    truth_error_m: float = math.nan
    time_ms: float = math.nan

    def row(self) -> tuple:
        def num(x: float) -> str:
            return "" if math.isnan(x) else f"{x:.6g}"

        truth = "" if self.truth_same is None else self.truth_same
        return (f"{self.t_s:.6f}", self.kind, self.key, self.ref_key, self.object_id, self.type,
                num(self.detector_score), num(self.gate_d2), num(self.verifier_score),
                int(self.accepted), truth, num(self.truth_error_m), num(self.time_ms))


def candidate_table(rows: list[Candidate]) -> Table:
    return Table(CANDIDATE_HEADER, tuple(c.row() for c in rows))


def apriori_objects(context: FrontendContext) -> list[MapObject]:
    """The a-priori map's detectable objects as map objects: on the hull (ship frame, the
    world when the hull is known); without the hull the plate-to-chart placement is unknown
    and the a-priori map is not used."""
    if context.hull is None:
        return []
    out = []
    for o in context.objects:
        if o.type in DETECTED_TYPES and o.type != "bilge_keel":  # a line, not a point
            out.append(MapObject(o.id, o.type, w_p=np.asarray(context.hull.point(o.s_m, o.g_m),
                                                              dtype=float).reshape(3)))
    return out


class Truth:
    """The recording's ground truth for the labels: where a detection truly lies on the plate
    (and on the chart), and whether it is on an a-priori object."""

    def __init__(self, context: FrontendContext, radius_m: float) -> None:
        self.gt, self.hull_file, self.radius_m = context.groundtruth, context.hull_file, radius_m
        self.objects = {o.id: o for o in context.objects}

    @property
    def known(self) -> bool:
        return self.gt is not None

    def pose(self, t_s: float) -> np.ndarray:
        """True body pose in the plate frame (4, 4) at t_s."""
        g = self.gt.at(np.array([t_s]))
        return se3.from_quat(g.position[0], g.quat[0])

    def plate_point(self, t_s: float, xy_b: np.ndarray) -> np.ndarray:
        """True plate point (2,) of a body point on the plate seen at t_s."""
        return (self.pose(t_s) @ np.r_[xy_b, 0.0, 1.0])[:2]

    def on_object(self, t_s: float, xy_b: np.ndarray, object_id: str) -> int | None:
        """1 when the point lies within ``radius_m`` of the a-priori object's rectangle."""
        if self.gt is None or self.hull_file is None or object_id not in self.objects:
            return None
        s, g = self.hull_file.plate_to_chart(*self.plate_point(t_s, xy_b))
        s0, s1, g0, g1 = self.objects[object_id].bounds
        d = math.hypot(max(s0 - s, 0.0, s - s1), max(g0 - g, 0.0, g - g1))
        return int(d <= self.radius_m)

    def same(self, t1_s: float, xy1_b: np.ndarray, t2_s: float, xy2_b: np.ndarray) -> int | None:
        """1 when two sightings' true plate points lie within ``radius_m``."""
        if self.gt is None:
            return None
        d = np.linalg.norm(self.plate_point(t1_s, xy1_b) - self.plate_point(t2_s, xy2_b))
        return int(d <= self.radius_m)

    def relative(self, t1_s: float, t2_s: float) -> np.ndarray:
        """True b1Tb2 (4, 4) between two times (plate frame)."""
        return se3.inverse(self.pose(t1_s)) @ self.pose(t2_s)


class _ObjectStage(ABC):
    """What the two sources share: the detector, the map, the association per keyframe, the
    candidates and the event times. Subclasses say what becomes a constraint (``emit``)."""

    produces: ClassVar[frozenset[type]]
    name: ClassVar[str]
    needs: ClassVar[frozenset[str]] = frozenset({"sonar"})
    Config: ClassVar[type] = ObjectsConfig
    config_key: ClassVar[str] = "objects"
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = True
    opt_in: ClassVar[bool] = True

    def __init__(self, config: ObjectsConfig, context: FrontendContext) -> None:
        self.config, self.geometry = config, context.geometry
        self.detector = ObjectDetector(config.detector, context.geometry)
        self.map = ObjectMap(config.association, apriori_objects(context),
                             revisit_s=config.loop_closure.min_gap_s,
                             rng=np.random.default_rng(config.seed),
                             wrong_share=config.wrong_candidate_share)
        self.truth = Truth(context, config.truth_radius_m)
        self.mount_b = np.array([context.geometry.mount_x_m, context.geometry.mount_y_m])
        self.candidates: list[Candidate] = []
        self.frame_ms: list[float] = []
        self.n_detections = 0
        self.in_graph: set[str] = set()  # a-priori objects whose LandmarkPrior was sent
        self.injected = [0, 0]  # wrong_candidate_share's pairs: rejected, accepted
        # Both sources on: the loop-closure stage also sends the landmark constraints.
        sources = context.sources
        self.shared = bool(sources is not None and getattr(sources, "objects", None)
                           and getattr(sources, "loop_closure", None))

    @classmethod
    def create(cls, config: ObjectsConfig | None, context: FrontendContext) -> _ObjectStage:
        return cls(config or ObjectsConfig(), context)

    def push(self, measurement: Measurement) -> None:  # noqa: B027 (the protocol's, a no-op)
        """Nothing: it reads the keyframes' frames from the events."""

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        return []

    def after(self, event: KeyframeEvent, view: EstimateView) -> list[Constraint]:
        """Detect, associate, emit; then the map takes the keyframe's sightings."""
        t0 = time.perf_counter()
        key, t_s = event.keyframe.key, event.keyframe.t_s
        poses = PoseSource(view)
        dets = self.detector.detect(event.frame.image)
        self.n_detections += len(dets)
        out: list[Constraint] = []
        if dets:
            self.map.drop_stale(t_s, poses)
            pairs = self.map.gate(dets, key, poses)
            assoc = self.map.associate(dets, pairs)
            self._record(dets, assoc, key, t_s, 1e3 * (time.perf_counter() - t0))
            out = self.emit(event, dets, assoc, poses)
            self._update_map(event, dets, assoc, poses)
        self.frame_ms.append(1e3 * (time.perf_counter() - t0))
        return out

    @abstractmethod
    def emit(self, event: KeyframeEvent, dets: tuple[Detection, ...], assoc: Association,
             poses: PoseSource) -> list[Constraint]:
        """The constraints of this keyframe's associations (among the added keyframes)."""

    # --- the map and the candidates -----------------------------------------------------------
    def _record(self, dets: tuple[Detection, ...], assoc: Association, key: int, t_s: float,
                time_ms: float) -> None:
        for n, p in enumerate(assoc.pairs):
            obj, d = self.map.objects[p.j], dets[p.i]
            if p.injected:
                self.injected[n in assoc.accepted] += 1
            if obj.apriori:
                truth = self.truth.on_object(t_s, d.xy_b_m, obj.id)
            elif obj.ref_key is not None:
                truth = self.truth.same(obj.ref_t_s, obj.ref_xy_b, t_s, d.xy_b_m)
            else:
                truth = None
            self.candidates.append(Candidate(
                t_s, "object", key, -1 if p.ref_key is None else p.ref_key, obj.id, obj.type,
                d.score, p.d2, float(assoc.support[n]), n in assoc.accepted, truth,
                time_ms=time_ms))

    def _update_map(self, event: KeyframeEvent, dets: tuple[Detection, ...],
                    assoc: Association, poses: PoseSource) -> None:
        key, t_s = event.keyframe.key, event.keyframe.t_s
        gated = {p.i for p in assoc.pairs if not p.injected}
        for n in assoc.accepted:
            p = assoc.pairs[n]
            self.map.sighted(self.map.objects[p.j], dets[p.i], key, t_s)
        for i, d in enumerate(dets):
            if i not in gated and d.score >= self.config.association.map_min_score:
                self.map.add(d, key, t_s, poses)

    def observation(self, key: int, obj: MapObject, d: Detection) -> LandmarkObservation:
        """The detection as a bearing-range observation of the object (sonar frame)."""
        J = plate_jacobian(self.geometry, *(d.xy_b_m - self.mount_b))  # d xy / d (r, b)
        Jinv = np.linalg.inv(J)
        cov_rb = Jinv @ d.cov_b @ Jinv.T
        cov_br = cov_rb[::-1, ::-1]
        return LandmarkObservation(key, obj.id, float(d.bearing_rad), float(d.range_m),
                                   0.5 * (cov_br + cov_br.T))

    def landmark_constraints(self, key: int, dets: tuple[Detection, ...], assoc: Association
                             ) -> list[Constraint]:
        """An observation per accepted association with a confirmed object; an a-priori
        object's first comes with its LandmarkPrior (the map's position and sigma). With
        ``sightings: all`` every other point detection too, as "sighting_KEY_I" (an id no
        map holds: the back-end's own association places it)."""
        out: list[Constraint] = []
        sigma2 = self.config.association.map_sigma_m ** 2
        for n in sorted(assoc.accepted):
            p = assoc.pairs[n]
            obj = self.map.objects[p.j]
            if obj.apriori and obj.id not in self.in_graph:
                self.in_graph.add(obj.id)
                out.append(LandmarkPrior(obj.id, obj.w_p, sigma2 * np.eye(3)))
            if obj.confirmed:
                out.append(self.observation(key, obj, dets[p.i]))
        if self.config.sightings == "all":  # the back-end associates the rest itself
            matched = {assoc.pairs[n].i for n in assoc.accepted}
            out.extend(self.observation(key, MapObject(f"sighting_{key}_{i}", d.type), d)
                       for i, d in enumerate(dets)
                       if i not in matched and d.type != "bilge_keel")
        return out

    def summary(self) -> FrontendSummary:
        rows = self.candidates
        objects = [c for c in rows if c.kind == "object"]
        metrics = {
            f"{self.name}_detections": Metric(self.n_detections, ""),
            f"{self.name}_object_candidates": Metric(len(objects), ""),
            f"{self.name}_object_accepted": Metric(sum(c.accepted for c in objects), ""),
            f"{self.name}_map_objects": Metric(sum(o.confirmed for o in self.map.objects), ""),
        }
        if self.config.wrong_candidate_share:
            metrics[f"{self.name}_injected"] = Metric(sum(self.injected), "")
            metrics[f"{self.name}_injected_accepted"] = Metric(self.injected[1], "")
        labelled = [c for c in objects if c.accepted and c.truth_same is not None]
        if labelled:
            metrics[f"{self.name}_object_precision"] = Metric(
                float(np.mean([c.truth_same for c in labelled])), "")
        return FrontendSummary(metrics, {"loop_candidates.csv": candidate_table(rows)},
                               {f"{self.name} per keyframe": np.asarray(self.frame_ms)})


class ObjectsFrontend(_ObjectStage):
    """``objects``: landmark observations of the associated map objects (module docstring).
    With ``loop_closure`` on as well, that stage sends them from its own map and this one
    stands aside (one detection pass, one map)."""

    name: ClassVar[str] = "objects"
    produces: ClassVar[frozenset[type]] = frozenset({LandmarkObservation, LandmarkPrior})

    def after(self, event: KeyframeEvent, view: EstimateView) -> list[Constraint]:
        return [] if self.shared else super().after(event, view)

    def emit(self, event: KeyframeEvent, dets: tuple[Detection, ...], assoc: Association,
             poses: PoseSource) -> list[Constraint]:
        return self.landmark_constraints(event.keyframe.key, dets, assoc)

    def summary(self) -> FrontendSummary:
        return FrontendSummary() if self.shared else super().summary()


class LoopClosureFrontend(_ObjectStage):
    """``loop_closure``: revisits verified by registration (module docstring)."""

    name: ClassVar[str] = "loop_closure"
    # With ``objects`` on too it sends that source's landmark constraints as well.
    produces: ClassVar[frozenset[type]] = frozenset({LoopClosure})

    def __init__(self, config: ObjectsConfig, context: FrontendContext) -> None:
        super().__init__(config, context)
        lc = config.loop_closure
        self.lc = lc
        self.consistency_d2 = float(chi2.ppf(lc.consistency_probability, 3))
        self.object_d2 = float(chi2.ppf(lc.object_probability, 2))
        self.scale_x = forward_scale(context.geometry, lc.registration)
        self.floor = np.diag([lc.floor_sigma_m ** 2, lc.floor_sigma_m ** 2,
                              np.deg2rad(lc.floor_sigma_deg) ** 2])
        self.images: dict[int, np.ndarray] = {}  # reference keyframes' frames
        self.last_closure_s = -math.inf
        self.rejected_s: dict[int, float] = {}  # reference keyframe -> when last rejected
        self.event_ms: list[float] = []

    def _update_map(self, event: KeyframeEvent, dets: tuple[Detection, ...],
                    assoc: Association, poses: PoseSource) -> None:
        super()._update_map(event, dets, assoc, poses)
        if event.keyframe.key in self.map.ref_count:
            self.images[event.keyframe.key] = event.frame.image
        for k in self.map.released():
            if k not in self.map.ref_count:
                self.images.pop(k, None)

    def emit(self, event: KeyframeEvent, dets: tuple[Detection, ...], assoc: Association,
             poses: PoseSource) -> list[Constraint]:
        t_s = event.keyframe.t_s
        landmarks = (self.landmark_constraints(event.keyframe.key, dets, assoc) if self.shared
                     else [])
        if t_s - self.last_closure_s < self.lc.hold_s:
            return landmarks
        by_ref: dict[int, list[int]] = defaultdict(list)
        for n in assoc.accepted:
            p = assoc.pairs[n]
            obj = self.map.objects[p.j]
            if (obj.confirmed and p.ref_key is not None
                    and t_s - obj.ref_t_s >= self.lc.min_gap_s and p.ref_key in self.images
                    and t_s - self.rejected_s.get(p.ref_key, -math.inf) >= self.lc.retry_s):
                by_ref[p.ref_key].append(n)
        if not by_ref:
            return landmarks
        t0 = time.perf_counter()
        order = sorted(by_ref, key=lambda r: (-len(by_ref[r]), r))[:self.lc.max_registrations]
        out: list[Constraint] = landmarks
        for ref in order:
            closure = self._verify(event, dets, assoc, by_ref[ref], ref, poses)
            if closure is not None:
                out.append(closure)
                self.last_closure_s = t_s
                break
            self.rejected_s[ref] = t_s
        self.event_ms.append(1e3 * (time.perf_counter() - t0))
        return out

    def _register(self, image_r: np.ndarray, image_k: np.ndarray, guess: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, float]:
        """rTk (4, 4) from registering the reference frame against this one resampled to the
        reference's view under ``guess`` (rTk), its planar covariance (3, 3) and the PSR
        (-inf when the views share under MIN_OVERLAP of the bins)."""
        view, valid = view_from(image_k, self.geometry, se3.inverse(guess))
        if valid.mean() < MIN_OVERLAP:  # the two views hardly overlap: nothing to verify
            return guess, np.eye(3), -math.inf
        reg = register_sonar(image_r, view, self.geometry, self.lc.registration,
                             width_px=self.lc.width_px, mask=valid)
        correction, cov3 = body_motion(se3.planar(reg.x_m * self.scale_x, reg.y_m,
                                                  reg.dtheta_rad), reg.cov, tuple(self.mount_b))
        psr = float(min(reg.translation.psr, reg.rotation.psr))
        return correction @ guess, cov3, psr if np.isfinite(psr) else -math.inf

    def _verify(self, event: KeyframeEvent, dets: tuple[Detection, ...], assoc: Association,
                matched: list[int], ref: int, poses: PoseSource) -> LoopClosure | None:
        """Verify the revisit ref -> this keyframe; the LoopClosure when every check passes,
        else None. Scores one candidate (a row of loop_candidates.csv).

        The matched objects give the relative pose (a rigid fit of their reference body
        points onto the detections; one object: its translation with the estimate's
        rotation); this keyframe's frame is resampled to the view from the reference
        keyframe under it (``geometry.sonar.view_from``) and registered against the
        reference's frame (``_register``; a few rotations about the objects tried). A right
        relative pose leaves a small correction and a sharp peak
        (the PSR, the verifier's score); a wrong one (aliasing) a blurred one. Registering
        the two frames directly is not used: across lanes a sideways offset reads partly as
        rotation (the weakly observable mode of the sonar odometry).
        """
        t0 = time.perf_counter()
        key, t_s = event.keyframe.key, event.keyframe.t_s
        rTk_est = se3.inverse(poses.pose(ref)) @ poses.pose(key)
        refs = np.array([self.map.objects[assoc.pairs[n].j].ref_xy_b for n in matched])
        seen = np.array([dets[assoc.pairs[n].i].xy_b_m for n in matched])
        c = seen.mean(axis=0)
        p_rel = assoc.pairs[matched[0]].p_rel[np.ix_(PLANAR, PLANAR)]
        if len(matched) >= 2:
            R, t = se3.rigid_alignment(seen, refs)
            # The fit's rotation variance: the points' noise over their spread about c.
            noise = sum(np.linalg.eigvalsh(dets[assoc.pairs[n].i].cov_b)[-1]
                        + np.linalg.eigvalsh(self.map.objects[assoc.pairs[n].j].ref_cov_b)[-1]
                        for n in matched) / len(matched)
            var_rot = noise / max(float(np.sum((seen - c) ** 2)), 1e-12)
        else:
            R = rTk_est[:2, :2]
            t = refs[0] - R @ seen[0]
            var_rot = p_rel[2, 2]
        guess = se3.planar(t[0], t[1], math.atan2(R[1, 0], R[0, 0]))
        # The objects pin the translation at their centre better than the rotation about it,
        # which the registration cannot correct together with the sideways offset it implies:
        # rotations about that centre are tried, the steps within 3 sigma of the guess's
        # rotation (at most search_deg), the sharpest peak wins, and one more registration
        # from there gives the pose.
        lc = self.lc
        steps = min(int(lc.search_deg / lc.search_step_deg + 1e-9),
                    round(3.0 * math.degrees(math.sqrt(var_rot)) / lc.search_step_deg))
        best = None
        for a in lc.search_step_deg * np.arange(-steps, steps + 1):
            turn = se3.planar(*c, 0.0) @ se3.planar(0.0, 0.0, np.deg2rad(a)) @ \
                se3.planar(*-c, 0.0)
            tried = self._register(self.images[ref], event.frame.image, guess @ turn)
            if best is None or tried[2] > best[2]:
                best = tried
        rTk, cov3, psr = self._register(self.images[ref], event.frame.image, best[0])
        # Against the estimate: the planar difference under the relative uncertainty.
        diff = se3.inverse(rTk_est) @ rTk
        e = np.array([diff[0, 3], diff[1, 3], se3.yaw_of(diff)])
        cov3 = cov3 * lc.covariance_scale + self.floor
        d2_pose = float(e @ np.linalg.solve(p_rel + cov3, e))
        # The matched objects carried onto their detections by the verified pose.
        kTr = se3.inverse(rTk)
        d2_objects = 0.0
        for n in matched:
            p = assoc.pairs[n]
            obj, d = self.map.objects[p.j], dets[p.i]
            R2 = kTr[:2, :2]
            r = d.xy_b_m - (kTr @ np.r_[obj.ref_xy_b, 0.0, 1.0])[:2]
            S = d.cov_b + R2 @ obj.ref_cov_b @ R2.T
            d2_objects = max(d2_objects, float(r @ np.linalg.solve(S, r)))
        ok = psr >= lc.min_psr and d2_pose <= self.consistency_d2 and d2_objects <= self.object_d2
        truth, err = None, math.nan
        first = self.map.objects[assoc.pairs[matched[0]].j]
        if self.truth.known:
            truth = self.truth.same(first.ref_t_s, first.ref_xy_b, t_s, seen[0])
            err = float(np.linalg.norm((se3.inverse(self.truth.relative(first.ref_t_s, t_s))
                                        @ rTk)[:2, 3]))
        self.candidates.append(Candidate(
            t_s, "keyframe", key, ref,
            ";".join(self.map.objects[assoc.pairs[n].j].id for n in matched), "",
            min(dets[assoc.pairs[n].i].score for n in matched), d2_pose, psr, bool(ok), truth,
            err, 1e3 * (time.perf_counter() - t0)))
        if not ok:
            return None
        return LoopClosure(ref, key, rTk, planar_covariance(cov3, OUT_OF_PLANE_SIGMA), psr)

    def summary(self) -> FrontendSummary:
        base = super().summary()
        closures = [c for c in self.candidates if c.kind == "keyframe"]
        metrics = dict(base.metrics)
        metrics["loop_closure_candidates"] = Metric(len(closures), "")
        metrics["loop_closure_accepted"] = Metric(sum(c.accepted for c in closures), "")
        wrong = [c for c in closures if c.accepted and c.truth_same == 0]
        if any(c.truth_same is not None for c in closures):
            metrics["loop_closure_accepted_wrong"] = Metric(len(wrong), "")
        times = dict(base.times_ms)
        times["loop-closure event"] = np.asarray(self.event_ms)
        return FrontendSummary(metrics, base.tables, times)
