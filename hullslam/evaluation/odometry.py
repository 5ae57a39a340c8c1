"""Metrics of a sonar odometry run against the recording's ground truth (thesis Section 7-1)."""

from __future__ import annotations

import numpy as np

from hullslam.evaluation.metrics import (
    Metric,
    path_length,
    timing_summary,
    trajectory_errors,
)
from hullslam.frontend.sonar_odometry import SonarOdometryResult
from hullslam.io.recording import Recording


def wheel_distance(rec: Recording, t_end: float) -> float | None:
    """Distance by the thesis's wheel odometry, integrated min(v_front, v_left, v_right)."""
    if rec.wheels is None:
        return None
    w = rec.wheels
    v = np.nanmin(np.column_stack([w.v_front, w.v_left, w.v_right]), axis=1)
    v = np.where(np.isfinite(v), v, 0.0)
    keep = w.t <= t_end
    return float(np.sum(v[keep][:-1] * np.diff(w.t[keep]))) if keep.sum() > 1 else 0.0


def odometry_metrics(result: SonarOdometryResult, rec: Recording) -> dict[str, Metric]:
    """Accuracy (when ground truth exists), robustness and timing of a sonar odometry run."""
    n = len(result.accepted)
    reasons = np.array(result.reason)
    metrics: dict[str, Metric] = {
        "registrations": Metric(n, "count"),
        "accepted_pct": Metric(100.0 * float(np.mean(result.accepted)), "%"),
        # The thesis's "precision" (Table 7-4): share of registrations with PSR >= threshold.
        "precision_psr_pct": Metric(100.0 * float(np.mean(result.psr >= result.psr_min)), "%"),
        **{f"rejected_{r}": Metric(int(np.sum(reasons == r)), "count")
           for r in ("psr", "speed", "yaw_rate", "gyro", "wheels", "waterline")},
        "standstill_pairs": Metric(int(np.sum(result.standstill)), "count"),
        # Mean share of the polar bins masked as seeing the water surface (waterline).
        "waterline_masked_pct": Metric(float(np.mean(result.masked_pct)), "%"),
        "distance_est_m": Metric(float(path_length(result.trajectory.position)[-1]), "m"),
        **timing_summary(result.time_ms, "registration_time"),
    }
    est = result.trajectory
    if rec.groundtruth is not None:
        gt = rec.groundtruth.at(est.t)
        metrics.update(trajectory_errors(est, gt))
        true_distance = metrics["distance_true_m"].value
        metrics["distance_error_pct"] = Metric(
            100.0 * abs(metrics["distance_est_m"].value - true_distance) / true_distance
            if true_distance > 0 else float("nan"), "%")
        wheels = wheel_distance(rec, float(est.t[-1]))
        if wheels is not None and true_distance > 0:
            metrics["wheel_distance_m"] = Metric(wheels, "m")
            metrics["wheel_distance_error_pct"] = Metric(
                100.0 * abs(wheels - true_distance) / true_distance, "%")
    return metrics
