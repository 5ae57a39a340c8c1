"""Side-by-side comparison of run folders (``hullslam compare``), read from the folders only.

A run folder (ARCHITECTURE.md) needs config.yaml, metrics.json and trajectory_est.tum here;
trajectory_gt.tum is used when present. Analysis never re-runs SLAM: everything below comes
from those files. Runs are labelled by their folder name (``isam2``, ``isam2_2`` for a repeat).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hullslam import HullSlamError
from hullslam.config.base import read_yaml
from hullslam.evaluation.metrics import Metric
from hullslam.io.csvio import write_rows
from hullslam.trajectory import Trajectory, read_tum

RUN_FILES = ("config.yaml", "metrics.json", "trajectory_est.tum")  # required; the truth is not
# Metrics where a smaller magnitude is better (errors, times, warnings): the best run of such a
# row is marked. Signed heading errors count by magnitude; counts like n_keyframes are not marked.
SMALLER_IS_BETTER = frozenset({
    "ate_rmse_m", "ate_max_m", "ebu_final_pct", "ebu_midway_pct", "heading_error_final_deg",
    "heading_error_max_deg", "heading_ebu_pct", "depth_error_rms_m", "depth_error_max_m",
    "hull_height_max_m", "backend_warnings"})
# Relative errors, aligned ATEs, error build-up at distance markers, update times.
SMALLER_IS_BETTER_PREFIXES = ("rpe_", "ate_se2_", "ate_se3_", "ebu_at_", "backend_update_ms_")
# Two ground truths are the same dataset's when they agree within this at common times (m, in
# the plate); the margin covers interpolating one keyframe-sampled truth at the other's stamps.
SAME_TRUTH_TOL_M = 0.02


@dataclass(frozen=True)
class RunFolder:
    """What a comparison reads from one run folder.

    config: config.yaml as plain data; est, gt: plate-frame trajectories (gt None when the run
    has no trajectory_gt.tum).
    """

    label: str
    path: Path
    config: dict[str, Any]
    metrics: dict[str, Metric]
    est: Trajectory
    gt: Trajectory | None

    @property
    def dataset(self) -> str:
        """The recording or scenario the run's config names ("" when it names none)."""
        ds = self.config.get("dataset")
        if not isinstance(ds, dict):
            return ""
        return str(ds.get("recording") or ds.get("scenario") or "")

    @property
    def backend(self) -> str:
        b = self.config.get("backend")
        return str(b.get("name", "")) if isinstance(b, dict) else ""


@dataclass(frozen=True)
class MetricRow:
    """One metric across the runs: cells[i] is run i's Metric (None: run i has no such metric);
    best: indices of the best runs (empty when the row has no clear better direction)."""

    name: str
    unit: str
    cells: tuple[Metric | None, ...]
    best: tuple[int, ...]


@dataclass(frozen=True)
class Comparison:
    """Runs side by side. truth_groups: indices of runs whose ground truths agree, one group
    per distinct truth (runs without a truth are in none); notes: what the reader should know."""

    runs: tuple[RunFolder, ...]
    rows: tuple[MetricRow, ...]
    truth_groups: tuple[tuple[int, ...], ...]
    notes: tuple[str, ...]

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(r.label for r in self.runs)


def _read_metrics(path: Path) -> dict[str, Metric]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise HullSlamError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise HullSlamError(f"{path}: expected an object of metrics")
    out = {}
    for name, entry in data.items():
        if (not isinstance(entry, dict) or set(entry) != {"value", "unit"}
                or not isinstance(entry["unit"], str)
                or not (entry["value"] is None or isinstance(entry["value"], int | float))
                or isinstance(entry["value"], bool)):
            raise HullSlamError(f"{path}: metric '{name}': expected {{\"value\": number or "
                                f"null, \"unit\": text}}")
        out[name] = Metric(entry["value"], entry["unit"])
    return out


def load_run(path: Path | str, label: str) -> RunFolder:
    """Read one run folder. Raises HullSlamError naming the folder and the missing or bad file."""
    path = Path(path)
    if not path.is_dir():
        raise HullSlamError(f"{path}: not a run folder (no such folder)")
    for name in RUN_FILES:
        if not (path / name).is_file():
            hint = (f"; it holds the runs of several back-ends: compare {path / 'runs'}/*"
                    if (path / "runs").is_dir() else "")
            raise HullSlamError(f"{path}: not a run folder, {name} is missing{hint}")
    config = read_yaml(path / "config.yaml")
    if not isinstance(config, dict):
        raise HullSlamError(f"{path / 'config.yaml'}: expected a mapping at the top level")
    gt_path = path / "trajectory_gt.tum"
    return RunFolder(label, path, config, _read_metrics(path / "metrics.json"),
                     read_tum(path / "trajectory_est.tum"),
                     read_tum(gt_path) if gt_path.is_file() else None)


def unique_labels(names: Sequence[str]) -> list[str]:
    """The names, with ``_2``, ``_3`` ... appended to repeats (never clashing with a name)."""
    taken, seen, out = set(names), set(), []
    for name in names:
        label, n = name, 1
        while label in seen or (label != name and label in taken):
            n += 1
            label = f"{name}_{n}"
        seen.add(label)
        out.append(label)
    return out


def same_truth(a: Trajectory, b: Trajectory, tol_m: float = SAME_TRUTH_TOL_M) -> bool:
    """Whether two ground truths describe the same motion: their time spans overlap by half of
    each, and there the denser, interpolated at the sparser's stamps, agrees within tol_m."""
    lo, hi = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    spans = (a.t[-1] - a.t[0], b.t[-1] - b.t[0])
    if hi < lo or any(hi - lo < 0.5 * s for s in spans):
        return False
    dense, sparse = (a, b) if len(a) >= len(b) else (b, a)
    inside = (sparse.t >= lo) & (sparse.t <= hi)
    diff = dense.at(sparse.t[inside]).position[:, :2] - sparse.position[inside, :2]
    return bool(np.max(np.linalg.norm(diff, axis=1)) <= tol_m)


def _best(name: str, cells: Sequence[Metric | None]) -> tuple[int, ...]:
    if name not in SMALLER_IS_BETTER and not name.startswith(SMALLER_IS_BETTER_PREFIXES):
        return ()
    values = {i: abs(c.value) for i, c in enumerate(cells)
              if c is not None and c.value is not None and math.isfinite(c.value)}
    if len(values) < 2:
        return ()
    low = min(values.values())
    return tuple(i for i, v in values.items() if v == low)


def compare_runs(paths: Sequence[Path | str]) -> Comparison:
    """Read run folders and put their metrics side by side (rows in first-seen order).

    Raises HullSlamError for no paths, a folder that is not a run folder, or a metric whose
    unit differs between runs.
    """
    if not paths:
        raise HullSlamError("compare: give at least one run folder")
    paths = [Path(p) for p in paths]
    labels = unique_labels([p.resolve().name for p in paths])
    runs = tuple(load_run(p, label) for p, label in zip(paths, labels, strict=True))

    names: dict[str, str] = {}  # metric -> unit, first-seen order
    for run in runs:
        for name, m in run.metrics.items():
            unit = names.setdefault(name, m.unit)
            if unit != m.unit:
                first = next(r for r in runs if name in r.metrics)
                raise HullSlamError(f"{run.path / 'metrics.json'}: {name} is in '{m.unit}', "
                                    f"{first.path / 'metrics.json'} has it in '{unit}'")
    rows = []
    for name, unit in names.items():
        cells = tuple(run.metrics.get(name) for run in runs)
        rows.append(MetricRow(name, unit, cells, _best(name, cells)))

    groups: list[list[int]] = []
    for i, run in enumerate(runs):
        if run.gt is None:
            continue
        for group in groups:
            if same_truth(runs[group[0]].gt, run.gt):
                group.append(i)
                break
        else:
            groups.append([i])
    notes = []
    if len(groups) > 1:
        notes.append("the ground truths differ (different datasets?): " + "; ".join(
            ", ".join(runs[i].label for i in g) for g in groups) + " (one group per truth); "
            "their errors are each against their own truth")
    without = [r.label for r in runs if r.gt is None]
    if without:
        notes.append(f"no ground truth (trajectory_gt.tum): {', '.join(without)}; not in the "
                     "error plot")
    return Comparison(runs, tuple(rows), tuple(tuple(g) for g in groups), tuple(notes))


def format_value(m: Metric | None) -> str:
    """A cell: "" for a metric the run lacks, "n/a" for a null value, else 4 significant digits."""
    if m is None:
        return ""
    if m.value is None:
        return "n/a"
    return f"{m.value:.4g}" if isinstance(m.value, float) else str(m.value)


def run_rows(c: Comparison, relative_to: Path) -> list[tuple[str, ...]]:
    """One row per run: label, folder (relative to ``relative_to``), back-end, dataset."""
    return [(r.label, Path(os.path.relpath(r.path.resolve(), relative_to.resolve())).as_posix(),
             r.backend, r.dataset) for r in c.runs]


def comparison_markdown(c: Comparison, title: str, relative_to: Path,
                        figures: Sequence[Path] = ()) -> str:
    """comparison.md: the runs, the metrics side by side (best of a row in bold), notes and
    figures (linked relative to ``relative_to``, the folder the file is written to)."""
    lines = [f"# {title}", "", "| run | folder | back-end | dataset |", "| --- | --- | --- | --- |"]
    lines += ["| " + " | ".join(row) + " |" for row in run_rows(c, relative_to)]
    lines += ["", "| metric | unit | " + " | ".join(c.labels) + " |",
              "| --- | --- |" + " --- |" * len(c.runs)]
    for row in c.rows:
        cells = [f"**{format_value(m)}**" if i in row.best else format_value(m)
                 for i, m in enumerate(row.cells)]
        lines.append(f"| {row.name} | {row.unit} | " + " | ".join(cells) + " |")
    lines += ["", "Bold: the best run of a row where a smaller magnitude is better (errors, "
              "times, warnings). Empty: the run has no such metric; n/a: not defined for it."]
    lines += [f"- {n}" for n in c.notes]
    lines += [""] + [f"![{f.stem}]({Path(os.path.relpath(f, relative_to)).as_posix()})"
                     for f in figures]
    return "\n".join(lines) + "\n"


def write_comparison_csv(path: Path, c: Comparison) -> None:
    """comparison.csv: metric, unit, then one column of values per run (full precision; empty
    for a metric the run lacks or a null value)."""
    rows: list[list[object]] = []
    for row in c.rows:
        rows.append([row.name, row.unit, *("" if m is None or m.value is None else repr(m.value)
                                           for m in row.cells)])
    write_rows(path, ["metric", "unit", *c.labels], rows)
