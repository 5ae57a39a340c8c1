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
from hullslam.config.base import read_yaml, validate
from hullslam.evaluation.metrics import Metric, describe_metric
from hullslam.hull.objects import HullObject
from hullslam.io.csvio import read_table, write_rows
from hullslam.io.objects import read_objects_yaml
from hullslam.io.recording import HullFile
from hullslam.trajectory import Trajectory, read_tum

RUN_FILES = ("config.yaml", "metrics.json", "trajectory_est.tum")  # required; the truth is not
# Metrics of the estimated height above the hull: a run whose estimate keeps z = 0 throughout
# (the baselines chain planar odometry) does not estimate it, so its value is not ranked.
HEIGHT_METRICS = frozenset({"hull_height_max_m"})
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
    seed: int | None = None  # run.json's: the seed of a simulated dataset
    recording: Path | None = None  # run.json's: the recording folder the run read

    @property
    def dataset(self) -> str:
        """The recording or scenario the run's config names ("" when it names none)."""
        ds = self.config.get("dataset")
        if not isinstance(ds, dict):
            return ""
        return str(ds.get("recording") or ds.get("scenario") or "")

    @property
    def report(self) -> Path | None:
        """The run's own report.html, when it has one."""
        path = self.path / "report.html"
        return path if path.is_file() else None

    @property
    def estimates_height(self) -> bool:
        """Whether the estimate leaves the hull plane (z != 0 somewhere): planar baselines
        keep z = 0 by construction, so their height metrics are no estimates."""
        return bool(np.any(self.est.position[:, 2] != 0.0))

    @property
    def backend(self) -> str:
        b = self.config.get("backend")
        return str(b.get("name", "")) if isinstance(b, dict) else ""


@dataclass(frozen=True)
class MetricRow:
    """One metric across the runs: cells[i] is run i's Metric (None: run i has no such metric);
    best: indices of the best runs (empty when the row has no clear better direction, or the
    runs' ground truths differ); unranked: runs whose value is no estimate (a planar run's
    height above the hull), left out of best."""

    name: str
    unit: str
    cells: tuple[Metric | None, ...]
    best: tuple[int, ...]
    unranked: tuple[int, ...] = ()
    truth: tuple[float | None, ...] = ()  # per run, the true value of an estimated quantity

    @property
    def defined(self) -> bool:
        """Whether some run has a value."""
        return any(m is not None and m.value is not None for m in self.cells)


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
    info = _run_info(path / "run.json")
    seed = info.get("seed", config.get("seed"))
    recording = info.get("recording")
    return RunFolder(label, path, config, _read_metrics(path / "metrics.json"),
                     read_tum(path / "trajectory_est.tum"),
                     read_tum(gt_path) if gt_path.is_file() else None,
                     seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
                     Path(recording) if isinstance(recording, str) else None)


def _run_info(path: Path) -> dict[str, Any]:
    """run.json as a mapping ({} when it is missing or unreadable: it only informs here)."""
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def recording_of(run: RunFolder) -> Path | None:
    """The recording folder the run read, when it is still there."""
    rec = run.recording
    if rec is not None and not rec.is_dir() and rec.name == "recording":
        # An experiment over several back-ends compares RUN/runs/* before RUN is in place:
        # its recording is then RUN/recording/ next to the runs.
        rec = run.path.parent.parent / "recording"
    return rec if rec is not None and rec.is_dir() else None


def true_values(run: RunFolder) -> dict[str, float]:
    """The true values of the sensor errors a run estimated, from its simulated recording's
    truth/: depth_offset_est_m -> sensor_errors.yaml's depth_offset_m;
    wheel_scale_est_final_pct / _mean_pct -> the three wheels' mean creep (wheel_creep.csv, %)
    at the last keyframe / averaged over the keyframes. Empty for what the recording lacks."""
    rec = recording_of(run)
    out: dict[str, float] = {}
    if rec is None:
        return out
    if "depth_offset_est_m" in run.metrics and (rec / "truth/sensor_errors.yaml").is_file():
        errors = read_yaml(rec / "truth/sensor_errors.yaml")
        if isinstance(errors, dict) and isinstance(errors.get("depth_offset_m"), float):
            out["depth_offset_est_m"] = errors["depth_offset_m"]
    if any(n.startswith("wheel_scale_est_") for n in run.metrics) and \
            (rec / "truth/wheel_creep.csv").is_file():
        creep = read_table(rec / "truth/wheel_creep.csv",
                           ("t", "front_pct", "left_pct", "right_pct"))
        mean = (creep["front_pct"] + creep["left_pct"] + creep["right_pct"]) / 3.0
        at_keys = np.interp(run.est.t, creep["t"], mean)
        out |= {"wheel_scale_est_final_pct": float(at_keys[-1]),
                "wheel_scale_est_mean_pct": float(np.mean(at_keys))}
    return out


def shared_map(c: Comparison) -> tuple[HullFile | None, tuple[HullObject, ...]]:
    """The hull (hull.yaml) and a-priori objects of the recording every run read, to draw the
    runs on the hull chart as their own plots do; (None, ()) when the runs read different
    recordings, or theirs has no hull.yaml or is no longer there."""
    recordings = {recording_of(r) for r in c.runs}
    rec = recordings.pop() if len(recordings) == 1 else None
    if rec is None or not (rec / "hull.yaml").is_file():
        return None, ()
    hull = validate(HullFile, read_yaml(rec / "hull.yaml"), str(rec / "hull.yaml"))
    objects = (tuple(read_objects_yaml(rec / "objects.yaml"))
               if (rec / "objects.yaml").is_file() else ())
    return hull, objects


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


def _best(name: str, cells: Sequence[Metric | None], unranked: Sequence[int] = ()
          ) -> tuple[int, ...]:
    if name not in SMALLER_IS_BETTER and not name.startswith(SMALLER_IS_BETTER_PREFIXES):
        return ()
    values = {i: abs(c.value) for i, c in enumerate(cells) if i not in unranked and
              c is not None and c.value is not None and math.isfinite(c.value)}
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
    rows = []
    planar = tuple(i for i, run in enumerate(runs) if not run.estimates_height)
    truths = [true_values(run) for run in runs]
    for name, unit in names.items():
        cells = tuple(run.metrics.get(name) for run in runs)
        unranked = tuple(i for i in planar if cells[i] is not None) \
            if name in HEIGHT_METRICS else ()
        best = _best(name, cells, unranked) if len(groups) <= 1 else ()
        truth = tuple(t.get(name) for t in truths)
        rows.append(MetricRow(name, unit, cells, best, unranked,
                              truth if any(v is not None for v in truth) else ()))
    notes = []
    if len(groups) > 1:
        notes.append("the ground truths differ (different datasets?): " + "; ".join(
            ", ".join(runs[i].label for i in g) for g in groups) + " (one group per truth); "
            "their errors are each against their own truth, so no run is marked best")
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


@dataclass(frozen=True)
class TableRow:
    """A row as the comparison tables show it: the metric names it stands for (several when
    their values agree in every run) and the row of the first."""

    names: tuple[str, ...]
    row: MetricRow

    @property
    def name(self) -> str:
        return " = ".join(self.names)


def table_rows(c: Comparison) -> tuple[list[TableRow], list[str]]:
    """The rows the tables show, and notes on the others: a metric that no run has a value for
    is left out, and one whose values equal an earlier metric's in every run (the error build-up
    at a marker that is the midway point) shares its row. comparison.csv keeps every metric."""
    shown: list[TableRow] = []
    undefined = []
    for row in c.rows:
        if not row.defined:
            undefined.append(row.name)
            continue
        twin = next((i for i, t in enumerate(shown) if _same_values(t.row, row)), None)
        if twin is None:
            shown.append(TableRow((row.name,), row))
        else:
            shown[twin] = TableRow((*shown[twin].names, row.name), shown[twin].row)
    notes = [f"not defined for any run, so not shown: {', '.join(undefined)}"] if undefined \
        else []
    return shown, notes


def _same_values(a: MetricRow, b: MetricRow) -> bool:
    """Two rows of measured values (floats, not all zero) that agree exactly in every run."""
    def values(row: MetricRow) -> list[float | int | None]:
        return [None if m is None else m.value for m in row.cells]

    va = values(a)
    return (a.unit == b.unit and va == values(b) and
            all(isinstance(v, float) for v in va) and any(v != 0.0 for v in va))


def definitions(rows: Sequence[TableRow]) -> list[tuple[str, str, str]]:
    """(metric, unit, definition) of each metric shown."""
    return [(name, t.row.unit, describe_metric(name, t.row.unit) or "-")
            for t in rows for name in t.names]


UNRANKED_MARK = "†"
LEGEND = ("the best run of a row where a smaller magnitude is better (errors, times, "
          "warnings), when the runs share one ground truth; empty: the run has no such "
          "metric; n/a: not defined for it; (true x): the simulator's value, from the "
          "recording's truth/; " + UNRANKED_MARK + ": not estimated (the run keeps the body on "
          "the hull plane, z = 0, by construction), so not ranked")


def cell_text(row: MetricRow, i: int, best: str) -> str:
    """Run i's cell of a row: the value, with ``best`` around it for the best run (``best``
    holds ``{}`` for the value) or the unranked mark."""
    text = format_value(row.cells[i])
    if row.truth and row.truth[i] is not None:
        text += f" (true {row.truth[i]:.4g})"
    if i in row.best:
        return best.format(text)
    return f"{text} {UNRANKED_MARK}" if i in row.unranked else text


def run_rows(c: Comparison, relative_to: Path) -> list[tuple[str, ...]]:
    """One row per run: label, folder (relative to ``relative_to``), back-end, the dataset's
    name (its file or folder; its path is :func:`relative`) and seed ("" when unknown)."""
    return [(r.label, relative(r.path, relative_to), r.backend, Path(r.dataset).name,
             "" if r.seed is None else str(r.seed)) for r in c.runs]


def relative(path: Path | str, to: Path) -> str:
    """``path`` relative to the folder ``to``, with forward slashes."""
    return Path(os.path.relpath(Path(path).resolve(), Path(to).resolve())).as_posix()


RUN_COLUMNS = ("run", "folder", "back-end", "dataset", "seed")


def comparison_markdown(c: Comparison, title: str, relative_to: Path,
                        figures: Sequence[Path] = ()) -> str:
    """comparison.md: the runs (each linked to its report), the metrics side by side (best of a
    row in bold), their definitions, notes and figures (linked relative to ``relative_to``, the
    folder the file is written to)."""
    def link(text: str, target: Path | str | None) -> str:
        return f"[{text}]({relative(target, relative_to)})" if target and text else text

    lines = [f"# {title}", "", "| " + " | ".join(RUN_COLUMNS) + " |",
             "|" + " --- |" * len(RUN_COLUMNS)]
    for run, (label, folder, backend, dataset, seed) in zip(c.runs, run_rows(c, relative_to),
                                                             strict=True):
        cells = (link(label, run.report), folder, backend, link(dataset, run.dataset), seed)
        lines.append("| " + " | ".join(cells) + " |")
    shown, hidden = table_rows(c)
    lines += ["", "| metric | unit | " + " | ".join(c.labels) + " |",
              "| --- | --- |" + " --- |" * len(c.runs)]
    for t in shown:
        cells = [cell_text(t.row, i, "**{}**") for i in range(len(c.runs))]
        lines.append(f"| {t.name} | {t.row.unit} | " + " | ".join(cells) + " |")
    lines += ["", f"Bold: {LEGEND}."]
    lines += [f"- {n}" for n in (*hidden, *c.notes)]
    lines += ["", "| metric | unit | definition |", "| --- | --- | --- |"]
    lines += [f"| {name} | {unit} | {text} |" for name, unit, text in definitions(shown)]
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
