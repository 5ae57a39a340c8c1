"""Object detections against the simulator's truth: labels, precision and recall per type and
range band.

Truth: the a-priori map (``objects.yaml``, chart rectangles), the body pose per frame
(``groundtruth.csv``, plate frame; ``hull.yaml`` places the plate on the chart) and the ids the
renderer saw per frame (``truth/visibility.csv``). A detection is labelled with the visible
object whose rectangle lies within ``match_radius_m`` of its chart position (the nearest); it
is a true positive when its type is that object's and no higher-scored detection of the same
frame took the object. An object counts for recall in a frame when it is visible and its
reference point (the centre; for a long object, the bilge keel, the nearest point of its
centre line in the image) lies inside the polar image; a detection on a visible object that
does not count (its centre out of the image) is neither a true nor a false positive when it
has the object's type.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError
from hullslam.frontend.objects import Detection
from hullslam.geometry.sonar import SonarGeometry, plate_to_polar
from hullslam.hull.objects import HullObject

LONG_OBJECT_M = 5.0  # objects longer than this are lines: their nearest in-view point counts
LINE_STEP_M = 0.05  # sampling of a long object's centre line
RANGE_BANDS_M = ((0.0, 3.0), (3.0, 5.0), (5.0, 7.0), (7.0, 10.0))


@dataclass(frozen=True)
class FramePose:
    """The body pose of one frame on the hull chart: s, g (m) and yaw (rad, 0 = +s)."""

    s_m: float
    g_m: float
    yaw_rad: float

    def to_body(self, s: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Chart points (m) in the body frame (x forward, y left, m)."""
        c, si = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        ds, dg = np.asarray(s) - self.s_m, np.asarray(g) - self.g_m
        return c * ds + si * dg, -si * ds + c * dg

    def to_chart(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame points (m) on the chart (s, g in m)."""
        c, si = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        return self.s_m + c * np.asarray(x) - si * np.asarray(y), \
            self.g_m + si * np.asarray(x) + c * np.asarray(y)


@dataclass(frozen=True)
class LabelledDetection:
    """A detection with its truth label.

    frame: frame index; type, score, range_m: the detection's. object_id, object_type: the
    visible object it lies on (None: clutter). counted: that object counts for recall in
    this frame (its reference point is in the image). true_positive: counted, the right
    type, and the best-scored such detection of the object in the frame. error_b_m: (2,)
    detection minus the object's reference point, body frame (m; NaN without object).
    nees: squared Mahalanobis distance of that error under the detection's covariance.
    """

    frame: int
    type: str
    score: float
    range_m: float
    object_id: str | None
    object_type: str | None
    counted: bool
    true_positive: bool
    error_b_m: np.ndarray
    nees: float


@dataclass(frozen=True)
class ObjectInView:
    """An object that counts for recall in one frame: its slant range (m) from the sonar and
    the best score of a true-positive detection of it (-inf when it was missed)."""

    frame: int
    object_id: str
    type: str
    range_m: float
    best_score: float


@dataclass(frozen=True)
class _Reference:
    """An object's reference point in one frame: body xy (m), slant range (m), in the image."""

    xy_b_m: np.ndarray
    range_m: float
    counted: bool


def _reference(obj: HullObject, pose: FramePose, geometry: SonarGeometry,
               near_b_m: np.ndarray | None = None) -> _Reference:
    """Where an object is seen from a pose; long objects: the in-view centre-line point nearest
    the sonar (or, given ``near_b_m``, nearest that body point)."""
    mount = np.array([geometry.mount_x_m, geometry.mount_y_m])
    if max(obj.length_m, obj.width_m) > LONG_OBJECT_M:
        along_s = obj.length_m >= obj.width_m
        half = 0.5 * (obj.length_m if along_s else obj.width_m)
        u = np.arange(-half, half + 1e-9, LINE_STEP_M)
        s = obj.s_m + (u if along_s else 0.0 * u)
        g = obj.g_m + (0.0 * u if along_s else u)
    else:
        s, g = np.array([obj.s_m]), np.array([obj.g_m])
    x, y = pose.to_body(s, g)
    col, row = plate_to_polar(geometry, x - mount[0], y - mount[1])
    inside = np.isfinite(col) & np.isfinite(row)
    xy = np.column_stack([x, y])
    r = np.sqrt((x - mount[0]) ** 2 + (y - mount[1]) ** 2 + geometry.height_m ** 2)
    if near_b_m is not None and s.size > 1:
        k = int(np.argmin(np.sum((xy - near_b_m) ** 2, axis=1)))
        return _Reference(xy[k], float(r[k]), bool(inside.any()))
    if not inside.any():
        return _Reference(xy[0], float(r[0]), False)
    k = int(np.flatnonzero(inside)[np.argmin(r[inside])]) if s.size > 1 else 0
    return _Reference(xy[k], float(r[k]), True)


def _rectangle_distance(obj: HullObject, s: float, g: float) -> float:
    """Distance (m) from a chart point to an object's rectangle (0 inside)."""
    return float(np.hypot(max(abs(s - obj.s_m) - 0.5 * obj.length_m, 0.0),
                          max(abs(g - obj.g_m) - 0.5 * obj.width_m, 0.0)))


def label_frame(frame: int, detections: Sequence[Detection], pose: FramePose,
                visible: Sequence[HullObject], geometry: SonarGeometry,
                match_radius_m: float = 0.5) -> tuple[list[LabelledDetection],
                                                       list[ObjectInView]]:
    """Label one frame's detections and list the objects that count for recall in it.

    Args:
        frame: the frame index. detections: the detector's output for the frame. pose: the
        true body pose. visible: the map objects the simulator saw in the frame (weld lines
        excluded by the caller if they are not landmarks). geometry: the sonar.
        match_radius_m: how far from an object's rectangle a detection may lie.
    """
    order = sorted(range(len(detections)), key=lambda i: -detections[i].score)
    taken: set[str] = set()
    labelled: dict[int, LabelledDetection] = {}
    best: dict[str, float] = {}
    refs = {o.id: _reference(o, pose, geometry) for o in visible}
    for i in order:
        d = detections[i]
        s, g = pose.to_chart(d.xy_b_m[0], d.xy_b_m[1])
        dist = [(_rectangle_distance(o, float(s), float(g)), o) for o in visible]
        near = [(dd, o) for dd, o in dist if dd <= match_radius_m]
        if not near:
            labelled[i] = LabelledDetection(frame, d.type, d.score, d.range_m, None, None,
                                            False, False, np.full(2, np.nan), np.nan)
            continue
        obj = min(near, key=lambda t: t[0])[1]
        ref = refs[obj.id]
        if max(obj.length_m, obj.width_m) > LONG_OBJECT_M:
            ref = _reference(obj, pose, geometry, near_b_m=d.xy_b_m)
            ref = _Reference(ref.xy_b_m, ref.range_m, refs[obj.id].counted)
        err = d.xy_b_m - ref.xy_b_m
        try:
            nees = float(err @ np.linalg.solve(d.cov_b, err))
        except np.linalg.LinAlgError:
            nees = np.inf
        tp = ref.counted and d.type == obj.type and obj.id not in taken
        if tp:
            taken.add(obj.id)
            best[obj.id] = d.score
        labelled[i] = LabelledDetection(frame, d.type, d.score, d.range_m, obj.id, obj.type,
                                        ref.counted, tp, err, nees)
    in_view = [ObjectInView(frame, o.id, o.type, refs[o.id].range_m, best.get(o.id, -np.inf))
               for o in visible if refs[o.id].counted]
    return [labelled[i] for i in range(len(detections))], in_view


@dataclass(frozen=True)
class PrPoint:
    """Precision and recall of one type (and range band) at one score threshold."""

    type: str
    band: tuple[float, float]
    threshold: float
    tp: int
    fp: int
    n_objects: int
    detected: int

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def recall(self) -> float:
        return self.detected / self.n_objects if self.n_objects else float("nan")


def pr_point(labelled: Sequence[LabelledDetection], in_view: Sequence[ObjectInView],
             kind: str, threshold: float, band: tuple[float, float] = (0.0, np.inf)
             ) -> PrPoint:
    """Precision and recall of detections of type ``kind`` scoring at least ``threshold``.

    Precision counts the detections of that type whose range lies in ``band`` (m); one of the
    right type on a visible object that does not count for recall (its centre out of the
    image) is left out, neither true nor false. Recall counts the objects of that type that
    count in the band (by the range of their reference point) and the share of them found.
    """
    lo, hi = band
    dets = [d for d in labelled if d.type == kind and d.score >= threshold
            and lo <= d.range_m < hi and not (d.object_id is not None and not d.counted
                                              and d.type == d.object_type)]
    tp = sum(d.true_positive for d in dets)
    objs = [o for o in in_view if o.type == kind and lo <= o.range_m < hi]
    detected = sum(np.isfinite(o.best_score) and o.best_score >= threshold for o in objs)
    return PrPoint(kind, band, float(threshold), tp, len(dets) - tp, len(objs), detected)


def pr_curve(labelled: Sequence[LabelledDetection], in_view: Sequence[ObjectInView], kind: str,
             band: tuple[float, float] = (0.0, np.inf)) -> list[PrPoint]:
    """Precision and recall at every distinct score of the type's detections (ascending)."""
    scores = sorted({d.score for d in labelled if d.type == kind})
    if not scores:
        raise HullSlamError(f"no detections of type '{kind}' to draw a PR curve from")
    return [pr_point(labelled, in_view, kind, s, band) for s in scores]
