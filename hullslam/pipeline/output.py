"""A back-end's run folder (contract in ARCHITECTURE.md): its estimate in the plate frame
against the ground truth, metrics.json, what its front-ends report, plots and report.html."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullslam.backend import Backend, Estimate
from hullslam.config.base import dump_yaml
from hullslam.evaluation.estimates import (
    association_scores,
    nees_metrics,
    pose_nees,
    write_landmarks_csv,
)
from hullslam.evaluation.metrics import (
    describe_metric,
    path_length,
    timing_summary,
    trajectory_errors,
    write_metrics,
)
from hullslam.frontend import FrontendSummary
from hullslam.frontend.base import SensorFault
from hullslam.frontend.faults import sensor_faults
from hullslam.geometry import se3
from hullslam.hull.surface import Hull
from hullslam.io.csvio import write_rows
from hullslam.io.run import RunWriter, machine_load, peak_memory_mb
from hullslam.pipeline.config import EvaluationConfig, ExperimentConfig
from hullslam.pipeline.dataset import Dataset
from hullslam.pipeline.frames import plate_to_ship, ship_to_plate
from hullslam.trajectory import Trajectory, write_tum
from hullslam.types import Metric
from hullslam.viz.report import ReportSection, write_html_report
from hullslam.viz.run import plot_error_vs_distance, plot_plate_trajectory, plot_timing_histograms


@dataclass(frozen=True)
class BackendResult:
    """What a back-end's run folder said: for the summary line and the comparison."""

    label: str
    backend: str
    used: tuple[str, ...]  # the sources it took, its own odometry last (as run.json lists them)
    metrics: dict[str, Metric]
    n_warnings: int
    timings_s: dict[str, float]


def write_report(path: Path, title: str, metrics: dict[str, Metric], plots: list[Path],
                 notes: Iterable[str] = ()) -> Path:
    """report.html: the metrics table (name, value, unit, what it is), the figures (linked
    relative to the report) and the notes; returns the path."""
    def cell(value: float | int | None) -> str:
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return "n/a"
        return f"{value:.4g}" if isinstance(value, float) else str(value)

    rows = tuple((name, cell(m.value), m.unit, describe_metric(name, m.unit))
                 for name, m in metrics.items())
    sections = [ReportSection("metrics", ("metric", "value", "unit", "definition"), rows)]
    if notes := tuple(notes):
        sections.append(ReportSection("notes", notes=notes))
    if plots:
        sections.append(ReportSection("figures", figures=tuple(plots)))
    return write_html_report(path, title, sections)


def experiment_metrics(est: Trajectory, gt: Trajectory | None, est_wTb: np.ndarray,
                       gt_wTb: np.ndarray | None, update_ms: np.ndarray, n_warnings: int,
                       hull: Hull | None, evaluation: EvaluationConfig | None = None
                       ) -> dict[str, Metric]:
    """metrics.json of a run: plate-frame errors at the keyframes (alignments, RPE segment
    and error build-up markers from ``evaluation``), depth and hull-height errors in the ship
    frame when the hull is known, back-end timing and warnings."""
    m: dict[str, Metric] = {"n_keyframes": Metric(len(est), ""),
                            "distance_est_m": Metric(float(path_length(est.position)[-1]), "m")}
    evaluation = evaluation or EvaluationConfig()
    if gt is not None:
        m |= trajectory_errors(est, gt, alignments=evaluation.alignments,
                               rpe_segment_m=evaluation.rpe_segment_m,
                               ebu_at_m=evaluation.ebu_at_m)
    if gt_wTb is not None:
        depth_err = gt_wTb[:, 2, 3] - est_wTb[:, 2, 3]  # depth = -z
        m |= {"depth_error_rms_m": Metric(float(np.sqrt(np.mean(depth_err ** 2))), "m"),
              "depth_error_max_m": Metric(float(np.max(np.abs(depth_err))), "m")}
    if hull is not None:
        m["hull_height_max_m"] = Metric(float(np.max(np.abs(est.position[:, 2]))), "m")
    m |= timing_summary(update_ms, "backend_update_ms")
    m["backend_warnings"] = Metric(n_warnings, "")
    return m


def write_diagnostics(path: Path, est: Estimate, per_keyframe: dict[str, np.ndarray]) -> None:
    """diagnostics.csv: key, t and a back-end's series of one value per keyframe."""
    columns = {"key": est.keys.astype(float), "t": est.t_s, **per_keyframe}
    write_rows(path, list(columns),
               [[f"{v:.9g}" for v in row] for row in zip(*columns.values(), strict=True)])


def write_associations(path: Path, associations: Sequence[tuple[int, str, str | None]]
                       ) -> dict[str, Metric]:
    """associations.csv (key, the observation's id, the landmark the back-end gave it; empty:
    none) and the association's pairwise precision and recall against the ids."""
    write_rows(path, ["key", "given_id", "assigned"],
               [[k, given, "" if got is None else got] for k, given, got in associations])
    return association_scores([a[1] for a in associations], [a[2] for a in associations])


def write_backend_run(run: RunWriter, label: str, backend: Backend, used: tuple[str, ...],
                      summaries: Sequence[FrontendSummary], update_ms: np.ndarray,
                      dataset: Dataset, saved: ExperimentConfig, title: str,
                      notes: Sequence[str], timings_s: dict[str, float],
                      faults: Sequence[SensorFault] = (),
                      online: np.ndarray | None = None) -> BackendResult:
    """Evaluate a finished back-end in the plate frame and write its run folder.

    used: the sources it took (for run.json and the report); summaries: what those front-ends
    report (metrics, tables such as registrations.csv, event times); update_ms: its update
    time per keyframe; saved: its config.yaml; timings_s: the stages' times for run.json, to
    which the evaluation's is added; faults: the mission's sensor faults (``mission_faults``),
    for run.json's ``sensor_faults``, the report's notes and the summary line; online:
    the newest pose after each keyframe (K, 4, 4), world frame (``evaluation.online``), for
    trajectory_online.tum.
    """
    t0 = time.perf_counter()
    est = backend.estimate()
    rec, hull = dataset.recording, dataset.hull

    def in_plate(e: Estimate) -> Trajectory:
        return (ship_to_plate(rec.hull, hull, e.t_s, e.wTb) if hull is not None else
                Trajectory(e.t_s, e.wTb[:, :3, 3], se3.quat_xyzw(e.wTb), "plate"))

    est_plate = in_plate(est)
    gt_plate = rec.groundtruth.at(est.t_s) if rec.groundtruth is not None else None
    gt_ship = (plate_to_ship(rec.hull, hull, gt_plate)
               if gt_plate is not None and hull is not None else None)
    # The truth in the back-end's world frame (the ship frame with the hull, else the plate).
    gt_world = gt_ship if hull is not None or gt_plate is None else \
        se3.from_quat(gt_plate.position, gt_plate.quat)
    warnings = backend.warnings
    metrics = experiment_metrics(est_plate, gt_plate, est.wTb, gt_ship, update_ms,
                                 len(warnings), hull, saved.evaluation)
    for summary in summaries:
        metrics |= summary.metrics
    diagnostics = backend.diagnostics()
    metrics |= diagnostics.metrics
    per_keyframe = dict(diagnostics.per_keyframe)
    if gt_world is not None and diagnostics.filtered is not None:
        nees = pose_nees(diagnostics.filtered.wTb, gt_world, diagnostics.filtered.cov)
        per_keyframe["nees_filtered"] = nees
        metrics |= nees_metrics(nees, prefix="nees_filtered")
    if gt_world is not None and saved.evaluation.nees:
        cov = np.stack([backend.marginal_covariance(int(k)) for k in est.keys])
        per_keyframe["nees"] = nees = pose_nees(est.wTb, gt_world, cov)
        metrics |= nees_metrics(nees)
    metrics["peak_memory_mb"] = Metric(peak_memory_mb(), "MB")

    run.path("config.yaml").write_text(dump_yaml(saved))
    write_tum(run.path("trajectory_est.tum"), est_plate)
    if online is not None:
        write_tum(run.path("trajectory_online.tum"),
                  in_plate(Estimate(est.keys, est.t_s, online, {})))
    for name, other in diagnostics.estimates.items():
        write_tum(run.path(f"trajectory_{name}.tum"), in_plate(other))
    if est.landmarks:
        write_landmarks_csv(run.path("landmarks.csv"), est.landmarks, est.landmark_cov)
    if diagnostics.associations:
        metrics |= write_associations(run.path("associations.csv"), diagnostics.associations)
    if gt_plate is not None:
        write_tum(run.path("trajectory_gt.tum"), gt_plate)
    times = {"back-end update": update_ms}
    for summary in summaries:
        for name, table in summary.tables.items():
            write_rows(run.path(name), list(table.header), [list(r) for r in table.rows])
        times |= {k: v for k, v in summary.times_ms.items() if len(v)}
    if per_keyframe:
        write_diagnostics(run.path("diagnostics.csv"), est, per_keyframe)
    write_metrics(run.path("metrics.json"), metrics)
    plots = [plot_plate_trajectory(est_plate, gt_plate, label, run.path("plots/trajectory.png"),
                                   hull=rec.hull, objects=rec.objects)]
    if gt_plate is not None:
        plots.append(plot_error_vs_distance(est_plate, gt_plate, run.path("plots/error.png")))
    load = machine_load()
    plots.append(plot_timing_histograms(
        times, run.path("plots/timing.png"),
        note=f"load average {load['load_average_1min']} on {load['cpu_count']} CPUs"))
    write_report(run.path("report.html"), title, metrics, plots,
                 (f"sources: {', '.join(used)}", *notes,
                  *(f"sensor fault: {f}" for f in faults)))
    timings_s = {**timings_s, "evaluation": time.perf_counter() - t0}
    run.write_run_json(seed=dataset.seed, timings_s=timings_s, recording=dataset.where,
                       sources=list(used), notes=list(notes),
                       sensor_faults=[str(f) for f in faults],
                       backend_warnings=[str(w) for w in warnings[:200]])
    return BackendResult(label, saved.backend.name, used, metrics, len(warnings), timings_s)


def mission_faults(dataset: Dataset, summaries: Iterable[FrontendSummary]
                   ) -> list[SensorFault]:
    """The sensor faults of a run's mission, in time order: those in the recording's streams
    and those its front-ends found (a blind sonar)."""
    found = [*sensor_faults(dataset.recording), *(f for s in summaries for f in s.faults)]
    return sorted(found, key=lambda f: (f.t_start_s, f.stream))


def summary_line(r: BackendResult, n_keyframes: int) -> str:
    summary = f"{r.backend}, {n_keyframes} keyframes, sources {'+'.join(r.used)}"
    if "ate_rmse_m" in r.metrics:
        summary += (f", ATE {r.metrics['ate_rmse_m'].value * 100:.1f} cm RMSE, error build-up "
                    f"{r.metrics['ebu_final_pct'].value:.2f} %")
    if r.n_warnings:
        summary += f", {r.n_warnings} back-end warnings"
    return summary
