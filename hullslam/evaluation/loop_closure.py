"""Loop-closure precision and recall from run folders (``hullslam pr``): read every scored
candidate of loop_candidates.csv, sweep a threshold over the verifier's score, and the time
per loop-closure event. Nothing is re-run: the candidates carry their scores and truth labels.

Per kind of candidate (``keyframe``: a revisited keyframe pair, a LoopClosure if accepted;
``object``: a detection with a map object): at a threshold T the candidates with
``verifier_score >= T`` are the positives; precision = the share of them that are right,
recall = the share of all right candidates among them (recall among the scored candidates: a
revisit that never became a candidate is not counted). An object candidate is right when
``truth_same`` is 1; a revisit when it is also within ``max_error_m`` of the true relative
pose (``truth_error_m``): the same place with a wrong pose would bend the map as much as a
wrong place. The run's own decision (``accepted``, which adds the other checks) is the
operating point.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullslam import HullSlamError

CANDIDATES = "loop_candidates.csv"
COLUMNS = ("t", "kind", "key", "ref_key", "object_id", "type", "detector_score", "gate_d2",
           "verifier_score", "accepted", "truth_same", "truth_error_m", "time_ms")
KINDS = ("keyframe", "object")
# The thesis's requirement on loop closures (Section 5-4): precision and recall at least.
REQUIRED_PRECISION = 0.98
REQUIRED_RECALL = 0.90
MAX_ERROR_M = 0.2  # a revisit's verified pose further than this from the truth is wrong


@dataclass(frozen=True)
class Candidates:
    """loop_candidates.csv as columns: t, key, ref_key, detector_score, gate_d2, verifier_score,
    truth_error_m, time_ms (N,) float; kind, object_id (N,) str; accepted (N,) bool;
    truth_same (N,) float (1, 0, NaN unlabelled)."""

    t: np.ndarray
    kind: np.ndarray
    key: np.ndarray
    ref_key: np.ndarray
    object_id: np.ndarray
    detector_score: np.ndarray
    gate_d2: np.ndarray
    verifier_score: np.ndarray
    accepted: np.ndarray
    truth_same: np.ndarray
    truth_error_m: np.ndarray
    time_ms: np.ndarray

    def of(self, kind: str) -> np.ndarray:
        return self.kind == kind


def read_candidates(path: Path | str) -> Candidates:
    """Read loop_candidates.csv; HullSlamError naming the file, the row and the column for a
    missing column or a bad value."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise HullSlamError(f"{path}: missing column(s) {', '.join(missing)}")
            rows = list(reader)
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None

    def number(i: int, row: dict, name: str, empty: float = math.nan) -> float:
        text = row[name]
        if text in ("", None):
            return empty
        try:
            return float(text)
        except ValueError:
            raise HullSlamError(f"{path}: row {i + 2}, {name}: not a number ({text!r})") from None

    cols: dict[str, list] = {c: [] for c in COLUMNS}
    for i, row in enumerate(rows):
        if row["kind"] not in KINDS:
            raise HullSlamError(f"{path}: row {i + 2}, kind: {row['kind']!r} is not one of "
                                f"{', '.join(KINDS)}")
        for c in ("accepted", "truth_same"):
            if row[c] not in ("0", "1", "") or (c == "accepted" and row[c] == ""):
                raise HullSlamError(f"{path}: row {i + 2}, {c}: expected 0 or 1, got "
                                    f"{row[c]!r}")
        for c in COLUMNS:
            cols[c].append(row[c] if c in ("kind", "object_id", "type") else number(i, row, c))
    return Candidates(
        np.asarray(cols["t"], float), np.asarray(cols["kind"], str),
        np.asarray(cols["key"], float), np.asarray(cols["ref_key"], float),
        np.asarray(cols["object_id"], str), np.asarray(cols["detector_score"], float),
        np.asarray(cols["gate_d2"], float), np.asarray(cols["verifier_score"], float),
        np.asarray(cols["accepted"], float) == 1,
        np.asarray(cols["truth_same"], float), np.asarray(cols["truth_error_m"], float),
        np.asarray(cols["time_ms"], float))


@dataclass(frozen=True)
class PrCurve:
    """Precision and recall against the threshold on the verifier score (each (M,), the
    thresholds ascending: every distinct score), and the run's operating point (its
    ``accepted`` decisions; NaN when it accepted none / nothing is true). n_true: the
    candidates with truth_same 1; n_labelled: with a label."""

    threshold: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    tp: np.ndarray
    fp: np.ndarray
    n_true: int
    n_labelled: int
    operating_precision: float
    operating_recall: float
    accepted_wrong: int


def pr_curve(score: np.ndarray, truth: np.ndarray, accepted: np.ndarray) -> PrCurve:
    """The curve over the labelled candidates (truth 0 or 1; NaN rows left out)."""
    keep = np.isfinite(truth)
    s, y, a = score[keep], truth[keep] == 1, accepted[keep]
    s = np.where(np.isfinite(s), s, -np.inf)
    thresholds = np.unique(s[np.isfinite(s)])
    tp = np.array([np.sum(y & (s >= th)) for th in thresholds], dtype=int)
    fp = np.array([np.sum(~y & (s >= th)) for th in thresholds], dtype=int)
    n_true = int(y.sum())
    with np.errstate(invalid="ignore", divide="ignore"):
        precision = np.where(tp + fp > 0, tp / np.maximum(tp + fp, 1), np.nan)
        recall = tp / n_true if n_true else np.full(len(tp), np.nan)
    op_tp, op_fp = int(np.sum(y & a)), int(np.sum(~y & a))
    return PrCurve(thresholds, precision, recall, tp, fp, n_true, int(keep.sum()),
                   op_tp / (op_tp + op_fp) if op_tp + op_fp else math.nan,
                   op_tp / n_true if n_true else math.nan, op_fp)


@dataclass(frozen=True)
class RunPr:
    """One run's loop-closure analysis: curves per kind, the time per loop-closure event
    (ms, one per keyframe with a revisit candidate: its detection and association plus every
    verification), the accepted closures (M, 2) as (ref_key, key) and their relative pose's
    translation error against the ground truth (M,) m (NaN without it)."""

    label: str
    path: Path
    curves: dict[str, PrCurve]
    event_ms: np.ndarray
    closures: np.ndarray
    closure_error_m: np.ndarray


def run_pr(path: Path | str, label: str, max_error_m: float = MAX_ERROR_M) -> RunPr:
    """The analysis of the run folder ``path`` (its loop_candidates.csv); a revisit further
    than ``max_error_m`` from the true relative pose counts as wrong."""
    path = Path(path)
    if not (path / CANDIDATES).is_file():
        raise HullSlamError(f"{path}: no {CANDIDATES} (the run had neither the objects nor the "
                            "loop_closure source)")
    c = read_candidates(path / CANDIDATES)
    revisit = c.of("keyframe")
    right = np.where(revisit & (c.truth_error_m > max_error_m), 0.0, c.truth_same)
    curves = {k: pr_curve(c.verifier_score[c.of(k)], right[c.of(k)], c.accepted[c.of(k)])
              for k in KINDS if c.of(k).any()}
    events = []
    for key in np.unique(c.key[revisit]):
        verify = revisit & (c.key == key)
        association = c.of("object") & (c.key == key)
        first = float(c.time_ms[association][0]) if association.any() else 0.0
        events.append(first + float(np.nansum(c.time_ms[verify])))
    closures = np.column_stack([c.ref_key[revisit & c.accepted],
                                c.key[revisit & c.accepted]]).astype(int).reshape(-1, 2)
    return RunPr(label, path, curves, np.asarray(events), closures,
                 c.truth_error_m[revisit & c.accepted])


def run_folders(paths: Sequence[Path | str]) -> list[Path]:
    """The run folders under ``paths``: each itself when it holds loop_candidates.csv, else
    every folder below it that does (an experiment of several back-ends, a sweep's cells), in
    name order. HullSlamError for a path with none."""
    out: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise HullSlamError(f"{p}: not a folder")
        found = [p] if (p / CANDIDATES).is_file() else sorted(
            f.parent for f in p.rglob(CANDIDATES))
        if not found:
            raise HullSlamError(f"{p}: no {CANDIDATES} in it or below it (runs need the "
                                "objects or loop_closure source)")
        out.extend(found)
    return out


def pr_rows(runs: Sequence[RunPr]) -> tuple[list[str], list[list[object]]]:
    """pr.csv: one row per run, kind and threshold."""
    header = ["run", "kind", "threshold", "precision", "recall", "tp", "fp", "n_true"]
    rows: list[list[object]] = []
    for r in runs:
        for kind, c in r.curves.items():
            for i, th in enumerate(c.threshold):
                rows.append([r.label, kind, f"{th:.6g}", f"{c.precision[i]:.6g}",
                             f"{c.recall[i]:.6g}", int(c.tp[i]), int(c.fp[i]), c.n_true])
    return header, rows
