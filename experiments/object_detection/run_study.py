"""Object detection study (issue 13): precision and recall per object type and range band.

Simulates the scenes once into WORK/rec/NAME (``hullslam simulate``), runs the detector on
every frame, labels every detection against the simulator's truth
(``hullslam.evaluation.detection``) and writes RESULTS.md, figures/ and the per-detection
tables next to this file.

    python experiments/object_detection/run_study.py --work /tmp/object_detection [--fit]

``--fit`` also fits the classification thresholds and the position covariances on the
training scenes (objects_train, seeds 1 and 2) by a grid search and prints them with the
shipped defaults; the test scenes (objects_lane seed 3, objects_aliasing seed 4) are only
evaluated, with the shipped defaults (``ObjectDetectorConfig()``), never fitted on.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import itertools
import os
import platform
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.objects import ObjectDetectorConfig, PositionSigma  # noqa: E402
from hullslam.evaluation.detection import (  # noqa: E402
    RANGE_BANDS_M,
    FramePose,
    LabelledDetection,
    ObjectInView,
    label_frame,
    pr_curve,
    pr_point,
)
from hullslam.frontend.objects import (  # noqa: E402
    DETECTED_TYPES,
    Detection,
    FrameAnalysis,
    ObjectDetector,
    region_types,
)
from hullslam.geometry.sonar import plate_jacobian  # noqa: E402
from hullslam.io.recording import Recording, open_recording, read_visibility  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
HULLSLAM = Path(sys.executable).parent / "hullslam"
LANDMARK_TYPES = (*DETECTED_TYPES, "depth_marking")  # what counts for recall
TRAIN = (("objects_train", 1), ("objects_train", 2))
TEST = (("objects_lane", 3), ("objects_aliasing", 4))
# Regions are extracted once down to this score (the grid's lowest min_score), then classified.
ANALYSIS_MIN_SCORE = 2.0
MATCH_RADIUS_M = 0.5
# The fit's grid (classification thresholds and the operating score).
GRID = {
    "hole_ratio": (0.2, 0.25, 0.3, 0.35),
    "hole_ratio_large": (0.15, 0.2, 0.25, 0.3),
    "lead_ratio": (1.3, 1.4, 1.5, 1.6, 1.8),
    "grating_ratio": (0.35, 0.4, 0.45),
    "grating_mean_ratio": (0.48, 0.5, 0.52),
    "grating_min_area_m2": (0.45, 0.6),
    # Not under 2.5: an empty frame's regions to describe grow from 1.5 at 3 to 7.5 at 2
    # (measured on objects_train), and the detector's budget is 5 ms per keyframe.
    "min_score": (2.5, 3.0, 4.0, 5.0),
    "max_range_m": (6.0, 7.0, 8.0, 10.0),
    "keel_min_score": (4.0, 6.0, 8.0, 10.0),
    "keel_min_length_m": (0.5, 1.0, 2.0, 3.0),
}
BETA = 0.5  # the fit maximises the mean F-beta over the types: precision weighs more


@dataclass(frozen=True)
class Scene:
    """A simulated recording with the truth of every frame and the detector's analysis."""

    name: str
    recording: Recording
    poses: tuple[FramePose, ...]
    visible: tuple[tuple, ...]  # per frame, the visible landmark HullObjects
    frames: tuple[FrameAnalysis, ...]
    time_ms: np.ndarray  # per frame, analyse() wall time


def simulate(work: Path, scenario: str, seed: int) -> Path:
    """WORK/rec/SCENARIO_sSEED, simulated unless it is there."""
    out = work / "rec" / f"{scenario}_s{seed}"
    if not (out / "frames.csv").exists():
        cmd = ["nice", "-n", "10", str(HULLSLAM), "--quiet", "simulate",
               str(ROOT / "configs" / "scenarios" / f"{scenario}.yaml"), "--out", str(out),
               "--seed", str(seed)]
        subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
        (work / "rec" / f"{out.name}.cmd").write_text(shlex.join(cmd[3:]) + "\n")
    return out


def load_scene(path: Path, detector: ObjectDetector) -> Scene:
    rec = open_recording(path)
    vis = read_visibility(path / "truth" / "visibility.csv")
    objects = {o.id: o for o in rec.objects}
    gt = rec.groundtruth.at(rec.frame_t)
    chart = rec.hull.plate_to_chart if rec.hull is not None else (lambda x, y: (x, y))
    yaw0 = np.deg2rad(rec.hull.plate_origin.yaw_deg) if rec.hull is not None else 0.0
    s, g = chart(gt.position[:, 0], gt.position[:, 1])
    poses = tuple(FramePose(float(a), float(b), float(c + yaw0))
                  for a, b, c in zip(s, g, gt.yaw, strict=True))
    visible = tuple(tuple(objects[i] for i in vis[int(k)] if objects[i].type in LANDMARK_TYPES)
                    for k in rec.frame_index)
    frames, times = [], []
    for k in range(len(rec)):
        image = rec.frame(k)
        t0 = cv2.getTickCount()
        frames.append(detector.analyse(image))
        times.append((cv2.getTickCount() - t0) / cv2.getTickFrequency() * 1e3)
    return Scene(path.name, rec, poses, visible, tuple(frames), np.array(times))


def detections(detector: ObjectDetector, frame: FrameAnalysis) -> list[Detection]:
    """The detector's output for an analysed frame (``ObjectDetector.detect`` without the
    image work)."""
    cfg = detector.config
    return [*(d for d in map(detector.classify, frame.regions)
              if d is not None and d.score >= cfg.min_score),
            *(d for d in frame.keel if detector.keel_reported(d))]


def label(scenes: list[Scene], detector: ObjectDetector
          ) -> tuple[list[LabelledDetection], list[ObjectInView]]:
    labelled, in_view = [], []
    for sc in scenes:
        geo = sc.recording.geometry
        for k, frame in enumerate(sc.frames):
            lab, view = label_frame(k, detections(detector, frame), sc.poses[k], sc.visible[k],
                                    geo, MATCH_RADIUS_M)
            labelled += lab
            in_view += view
    return labelled, in_view


@dataclass(frozen=True)
class Candidates:
    """Every region of the training scenes as each type it can be given, labelled once, so
    the grid search is array arithmetic. Per region (R,): its features; per region and
    kind (R, 3) for REGION_KINDS: the score, whether the detection is a true positive, is
    left out (a detection of a visible object that does not count), and the key of the
    object it finds (-1 none). keel: the same for the keel detections (K,). view_key,
    view_type: every object in view (scene, frame, object) and its type."""

    core: np.ndarray
    lead: np.ndarray
    mean: np.ndarray
    area: np.ndarray
    score: np.ndarray
    range_m: np.ndarray  # (R, 3)
    tp: np.ndarray
    skip: np.ndarray
    key: np.ndarray
    keel_score: np.ndarray
    keel_tp: np.ndarray
    keel_skip: np.ndarray
    keel_key: np.ndarray
    keel_length: np.ndarray
    view_key: np.ndarray
    view_type: np.ndarray


REGION_KINDS = ("anode", "hole", "sea_chest_grating")


def candidates(scenes: list[Scene], detector: ObjectDetector) -> Candidates:
    keys: dict[tuple, int] = {}
    feats, tp, skip, key, keel, views = [], [], [], [], [], []

    def one(d: Detection, sc: Scene, k: int) -> tuple[bool, bool, int]:
        (lb,), _ = label_frame(k, [d], sc.poses[k], sc.visible[k], sc.recording.geometry,
                               MATCH_RADIUS_M)
        skip = lb.object_id is not None and not lb.counted and lb.type == lb.object_type
        obj = keys.setdefault((sc.name, k, lb.object_id), len(keys)) if lb.true_positive else -1
        return lb.true_positive, skip, obj

    for sc in scenes:
        for k, frame in enumerate(sc.frames):
            for o in label_frame(k, [], sc.poses[k], sc.visible[k], sc.recording.geometry)[1]:
                views.append((keys.setdefault((sc.name, k, o.object_id), len(keys)), o.type))
            for d in frame.keel:
                keel.append((d.score, *one(d, sc, k), d.descriptor[0]))
            for r in frame.regions:
                dets = [detector.as_type(r, kind) for kind in REGION_KINDS]
                if any(d is None for d in dets):
                    continue
                feats.append((r.core_ratio, r.lead_ratio, r.mean_ratio, r.area_m2, r.score,
                              *(d.range_m for d in dets)))
                row = [one(d, sc, k) for d in dets]
                tp.append([x[0] for x in row])
                skip.append([x[1] for x in row])
                key.append([x[2] for x in row])
    f = np.array(feats).reshape(-1, 8)
    kl = np.array(keel, dtype=float).reshape(-1, 5)
    v = np.array([x[0] for x in views])
    return Candidates(*f[:, :5].T, f[:, 5:], np.array(tp, bool).reshape(-1, 3),
                      np.array(skip, bool).reshape(-1, 3), np.array(key, int).reshape(-1, 3),
                      kl[:, 0], kl[:, 1].astype(bool), kl[:, 2].astype(bool),
                      kl[:, 3].astype(int), kl[:, 4], v,
                      np.array([x[1] for x in views]))


def macro_f(c: Candidates, cfg: ObjectDetectorConfig) -> float:
    """Mean F-beta (BETA) over the detected types of the classification of ``cfg``
    (``region_types``, what ``ObjectDetector.classify`` applies) on the candidates; a second
    detection of an object in a frame counts as a true positive here (the evaluation counts
    it as false)."""
    kinds = region_types(cfg, c.core, c.lead, c.mean, c.area)
    on = c.score >= cfg.min_score
    fs = []
    for j, kind in enumerate(REGION_KINDS):
        sel = (kinds == kind) & on & ~c.skip[:, j] & (c.range_m[:, j] <= cfg.max_range_m)
        fs.append(_f(int(np.sum(c.tp[sel, j])), int(np.sum(sel)),
                       np.unique(c.key[sel & c.tp[:, j], j]), c, REGION_KINDS[j]))
    sel = ((c.keel_score >= cfg.keel_min_score) & (c.keel_length >= cfg.keel_min_length_m)
           & ~c.keel_skip)
    fs.append(_f(int(np.sum(c.keel_tp[sel])), int(np.sum(sel)),
                   np.unique(c.keel_key[sel & c.keel_tp]), c, "bilge_keel"))
    return float(np.mean(fs))


def _f(tp: int, n: int, found: np.ndarray, c: Candidates, kind: str) -> float:
    n_view = int(np.sum(c.view_type == kind))
    if tp == 0 or n_view == 0:
        return 0.0
    precision = tp / n
    recall = np.isin(c.view_key[c.view_type == kind], found).mean()
    return (1 + BETA**2) * precision * recall / (BETA**2 * precision + recall)


def fit(scenes: list[Scene], base: ObjectDetectorConfig) -> tuple[ObjectDetectorConfig, str]:
    """Grid search of the classification thresholds and the operating scores (mean F-beta
    over the detected types), then the position sigmas per type from the true positives."""
    geo = scenes[0].recording.geometry
    cands = candidates(scenes, ObjectDetector(base, geo))
    # The mean F-beta is a sum of the keel's term (keel_* only) and the regions' (the rest):
    # the two grids are searched one after the other, which finds the joint optimum.
    best_cfg, best, n_trials = base, 0.0, 0
    for part in ([k for k in GRID if not k.startswith("keel_")],
                 [k for k in GRID if k.startswith("keel_")]):
        trials = [best_cfg.model_copy(update=dict(zip(part, values, strict=True)))
                  for values in itertools.product(*(GRID[k] for k in part))]
        scores = [macro_f(cands, cfg) for cfg in trials]
        best_cfg, best = trials[int(np.argmax(scores))], max(scores)
        n_trials += len(trials)
    summary = f"mean F{BETA:g} {best:.3f} on the training scenes ({n_trials} trials)"
    print(f"fit: {summary}", file=sys.stderr)
    # Position sigmas: RMS of the true positives' errors in slant range and bearing.
    detector = ObjectDetector(best_cfg, geo)
    mount = np.array([geo.mount_x_m, geo.mount_y_m])
    errs: dict[str, list[np.ndarray]] = {kind: [] for kind in DETECTED_TYPES}
    for sc in scenes:
        for k, frame in enumerate(sc.frames):
            dets = detections(detector, frame)
            lab, _ = label_frame(k, dets, sc.poses[k], sc.visible[k], geo, MATCH_RADIUS_M)
            for d, lb in zip(dets, lab, strict=True):
                if lb.true_positive and d.type == "bilge_keel":  # across the line only
                    across = np.array([-np.sin(d.axis_b_rad), np.cos(d.axis_b_rad)])
                    errs[d.type].append(np.array([float(across @ lb.error_b_m)]))
                elif lb.true_positive:
                    jac = plate_jacobian(geo, *(d.xy_b_m - mount))
                    errs[d.type].append(np.linalg.solve(jac, lb.error_b_m))
    sigmas: dict[str, object] = {}
    if len(errs["bilge_keel"]) >= 5:
        sigmas["keel_sigma_across_m"] = round(float(np.sqrt(np.mean(
            np.square(errs.pop("bilge_keel"))))), 3)
    for kind, e in errs.items():
        if len(e) >= 5 and kind != "bilge_keel":
            e = np.array(e)
            sigmas[f"sigma_{kind}"] = PositionSigma(
                range_m=round(float(np.sqrt(np.mean(e[:, 0] ** 2))), 3),
                bearing_deg=round(float(np.rad2deg(np.sqrt(np.mean(e[:, 1] ** 2)))), 2))
    return best_cfg.model_copy(update=sigmas), summary


def marking_contrast(path: Path, detector: ObjectDetector) -> np.ndarray:
    """Per frame and depth marking in view, (mean ratio over the analysis bins inside its
    rectangle, their number): what a detector of raised glyphs would have to find."""
    rec = open_recording(path)
    scene_objects = {o.id: o for o in rec.objects if o.type == "depth_marking"}
    vis = read_visibility(path / "truth" / "visibility.csv")
    gt = rec.groundtruth.at(rec.frame_t)
    mount = np.array([rec.geometry.mount_x_m, rec.geometry.mount_y_m])
    out = []
    for k in range(len(rec)):
        marks = [scene_objects[i] for i in vis[int(rec.frame_index[k])] if i in scene_objects]
        if not marks:
            continue
        ratio, searched, plate = detector.ratio_map(rec.frame(k))
        pose = FramePose(gt.position[k, 0], gt.position[k, 1], gt.yaw[k])
        s, g = pose.to_chart(plate[..., 0] + mount[0], plate[..., 1] + mount[1])
        for o in marks:
            s0, s1, g0, g1 = o.bounds
            inside = searched & (s >= s0) & (s <= s1) & (g >= g0) & (g <= g1)
            if inside.sum() >= 3:
                out.append((float(np.mean(ratio[inside])), int(inside.sum())))
    return np.array(out).reshape(-1, 2)


# --- results -------------------------------------------------------------------------------
def band_name(band: tuple[float, float]) -> str:
    return f"{band[0]:g}-{band[1]:g} m"


def fmt(x: float, digits: int = 3) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}f}"


def pr_table(labelled, in_view) -> list[str]:
    rows = ["| type | range | precision | recall | TP | FP | objects in view | detected |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for kind in LANDMARK_TYPES:
        for band in ((0.0, np.inf), *RANGE_BANDS_M):
            p = pr_point(labelled, in_view, kind, -np.inf, band)
            if p.n_objects == 0 and p.tp + p.fp == 0:
                continue
            name = "all" if band[1] == np.inf else band_name(band)
            rows.append(f"| {kind} | {name} | {fmt(p.precision)} | {fmt(p.recall)} | {p.tp} | "
                        f"{p.fp} | {p.n_objects} | {p.detected} |")
    return rows


def covariance_table(labelled) -> list[str]:
    rows = ["| type | true positives | mean NEES (ideal 2) | within 95 % ellipse | "
            "RMS error (m) |", "| --- | --- | --- | --- | --- |"]
    for kind in DETECTED_TYPES:
        tp = [d for d in labelled if d.true_positive and d.type == kind]
        if not tp:
            continue
        nees = np.array([d.nees for d in tp])
        err = np.array([np.hypot(*d.error_b_m) for d in tp])
        rows.append(f"| {kind} | {len(tp)} | {np.mean(nees):.2f} | "
                    f"{np.mean(nees <= 5.991) * 100:.0f} % | {np.sqrt(np.mean(err**2)):.3f} |")
    return rows


def confusion(labelled) -> list[str]:
    kinds = (*DETECTED_TYPES,)
    truth = (*LANDMARK_TYPES, None)
    rows = ["| detected \\ truth | " + " | ".join(str(t or "clutter") for t in truth) + " |",
            "| --- |" + " --- |" * len(truth)]
    for kind in kinds:
        counts = [sum(1 for d in labelled if d.type == kind and d.object_type == t)
                  for t in truth]
        rows.append(f"| {kind} | " + " | ".join(str(c) for c in counts) + " |")
    return rows


def plot_pr(test: dict[str, tuple], cfg: ObjectDetectorConfig, out: Path) -> list[Path]:
    """One figure per type: the PR curve over the score of each test scene and of both
    together, the operating point (min_score, or keel_min_score) marked."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in DETECTED_TYPES:
        fig, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
        for name, (lab, view) in test.items():
            if not any(d.type == kind for d in lab) or not any(o.type == kind for o in view):
                continue
            curve = pr_curve(lab, view, kind)
            ax.plot([p.recall for p in curve], [p.precision for p in curve], label=name)
            operating = cfg.keel_min_score if kind == "bilge_keel" else cfg.min_score
            op = pr_point(lab, view, kind, operating)
            ax.plot([op.recall], [op.precision], "o", color=ax.lines[-1].get_color())
        ax.axhline(0.98, color="0.6", ls="--", lw=0.8)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("recall (objects in view)")
        ax.set_ylabel("precision")
        ax.set_title(f"{kind} (dot: the operating point)")
        ax.legend(loc="lower left", fontsize=8)
        path = out / f"pr_{kind}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write_tables(work: Path, test: dict[str, tuple]) -> None:
    """Every labelled candidate (down to the analysis score) and every object in view, so
    precision and recall can be recomputed at any score."""
    with (work / "detections.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scene", "frame", "type", "score", "range_m", "object_id", "object_type",
                    "counted", "true_positive", "err_x_m", "err_y_m", "nees"])
        for name, (lab, _) in test.items():
            for d in lab:
                w.writerow([name, d.frame, d.type, f"{d.score:.4f}", f"{d.range_m:.3f}",
                            d.object_id or "", d.object_type or "", int(d.counted),
                            int(d.true_positive), f"{d.error_b_m[0]:.4f}",
                            f"{d.error_b_m[1]:.4f}", f"{d.nees:.4f}"])
    with (work / "in_view.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scene", "frame", "object_id", "type", "range_m", "best_score"])
        for name, (_, view) in test.items():
            for o in view:
                w.writerow([name, o.frame, o.object_id, o.type, f"{o.range_m:.3f}",
                            f"{o.best_score:.4f}"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--fit", action="store_true", help="fit on the training scenes too")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    shipped = ObjectDetectorConfig()
    analysis_cfg = shipped.model_copy(update={"min_score": ANALYSIS_MIN_SCORE})
    lines_fit: list[str] = []
    if args.fit:
        train = []
        for scenario, seed in TRAIN:
            path = simulate(args.work, scenario, seed)
            geo = open_recording(path).geometry
            train.append(load_scene(path, ObjectDetector(analysis_cfg, geo)))
        fitted, summary = fit(train, shipped)
        diff = {k: (getattr(shipped, k), v) for k, v in fitted.model_dump().items()
                if getattr(shipped, k).__eq__(getattr(fitted, k)) is not True}
        print("fitted config (field: shipped -> fitted):")
        for k, (a, b) in diff.items():
            print(f"  {k}: {a} -> {b}")
        if not diff:
            print("  the shipped defaults are the fit")
        lines_fit = [f"Fit: {summary}; "
                     + ("the shipped defaults are the fit." if not diff else "it differs:"),
                     *(f"- `{k}`: shipped {a}, fitted {b}" for k, (a, b) in diff.items())]
    # The operating point (the shipped detector) and, for the PR curves over the score,
    # every candidate down to the analysis score (keel scores down to 0).
    test: dict[str, tuple] = {}
    curves: dict[str, tuple] = {}
    times = []
    for scenario, seed in TEST:
        path = simulate(args.work, scenario, seed)
        geo = open_recording(path).geometry
        scene = load_scene(path, ObjectDetector(analysis_cfg, geo))
        test[scene.name] = label([scene], ObjectDetector(shipped, geo))
        curves[scene.name] = label([scene], ObjectDetector(
            analysis_cfg.model_copy(update={"keel_min_score": 0.0}), geo))
        times.append(scene.time_ms)
    marks = np.concatenate([marking_contrast(args.work / "rec" / f"{s}_s{n}",
                                             ObjectDetector(shipped, geo)) for s, n in TEST])
    z = (marks[:, 0] - 1.0) * np.sqrt(marks[:, 1] / 2.0)
    def pool(runs: dict[str, tuple]) -> tuple[list, list]:
        return ([d for lab, _ in runs.values() for d in lab],
                [o for _, view in runs.values() for o in view])

    pooled = pool(test)
    write_tables(args.work, curves)
    figures = plot_pr({**curves, "both": pool(curves)}, shipped, HERE / "figures")
    t = np.concatenate(times)
    load = os.getloadavg()[0]
    cmd = "python experiments/object_detection/run_study.py --work /tmp/object_detection"
    text = [
        "# Object detection: results", "",
        f"Regenerate: `{cmd}` (add `--fit` to re-run the fit on the training scenes).", "",
        f"Generated {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on "
        f"{platform.node()} ({os.cpu_count()} cores, shared; load average {load:.1f}). "
        "Question and method: README.md.", "",
        "Test scenes (nothing fitted on them): "
        + ", ".join(f"`configs/scenarios/{s}.yaml` seed {n}" for s, n in TEST)
        + ". Detector: the shipped `ObjectDetectorConfig()` defaults, fitted on "
        + ", ".join(f"`{s}` seed {n}" for s, n in TRAIN) + ".", "",
        "## Precision and recall at the operating point, both test scenes", "",
        f"Dark regions: `min_score` {shipped.min_score:g}, `max_range_m` "
        f"{shipped.max_range_m:g}; keel: `keel_min_score` {shipped.keel_min_score:g}, "
        f"`keel_min_length_m` {shipped.keel_min_length_m:g}.", "",
        *pr_table(*pooled), "",
        "Recall is by the range of the object's reference point, precision by the range of "
        "the detection; for the bilge keel these differ (the nearest in-view point of its "
        "centre line; the ridge point the detector reports, usually farther).", "",
    ]
    for name, (lab, view) in test.items():
        text += [f"## {name}", "", *pr_table(lab, view), ""]
    text += ["## What the detections are (both test scenes, operating point)", "",
             "Rows: the detected type; columns: the type of the visible object within "
             f"{MATCH_RADIUS_M} m (clutter: none).", "", *confusion(pooled[0]), "",
             "## Position covariance of the true positives (both test scenes)", "",
             *covariance_table(pooled[0]), "",
             "## PR curves over the score", "",
             *[f"![{p.stem}](figures/{p.name})" for p in figures], "",
             "## Depth markings", "",
             f"Not detected. Over the {marks.shape[0]} frames with a marking in view (both "
             "test scenes), the mean intensity ratio over the analysis bins inside its "
             f"rectangle is {np.mean(marks[:, 0]):.2f} (5th-95th percentile "
             f"{np.percentile(marks[:, 0], 5):.2f}-{np.percentile(marks[:, 0], 95):.2f}) on "
             f"{np.median(marks[:, 1]):.0f} bins (median): a speckle z-score "
             f"(ratio - 1) x sqrt(bins / 2) of {np.median(z):.1f} (median, 95th percentile "
             f"{np.percentile(z, 95):.1f}), against the {shipped.min_score:g} a dark region needs "
             "and the ~1e5 bins a frame has to search.", "",
             "## Time", "",
             f"`ObjectDetector.analyse` per frame over the {t.size} test frames "
             f"(analysis down to score {ANALYSIS_MIN_SCORE:g}, one OpenCV thread, load "
             f"{load:.1f}): median {np.median(t):.2f} ms, 95th percentile "
             f"{np.percentile(t, 95):.2f} ms, max {t.max():.2f} ms. The empty-frame benchmark: "
             "benchmarks/objects/.", ""]
    if lines_fit:
        text += ["## Fit (training scenes)", "", *lines_fit, ""]
    (HERE / "RESULTS.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
