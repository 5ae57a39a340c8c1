"""Trajectory metrics (pure numpy): ATE, error build-up (thesis eq. 4-1), heading error build-up.

Estimates and ground truth are compared at the same time stamps, with the known start pose (no
alignment): that is how the thesis evaluates, starting from a known weld line.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hullslam.trajectory import Trajectory


@dataclass(frozen=True)
class Metric:
    """One number with its unit, as written to metrics.json."""

    value: float | int | None
    unit: str


def path_length(position: np.ndarray) -> np.ndarray:
    """Cumulative path length (N,) of positions (N, 3) or (N, 2), starting at 0."""
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def error_build_up(est: np.ndarray, gt: np.ndarray, at: int = -1) -> float:
    """Thesis eq. 4-1: position error at index ``at`` per metre travelled (true), in %.

    est, gt: positions (N, 3) at the same stamps, both starting at the known start pose.
    """
    travelled = path_length(gt)[at]
    if travelled <= 0:
        return float("nan")
    return float(100.0 * np.linalg.norm(est[at] - gt[at]) / travelled)


def index_at_distance(gt: np.ndarray, distance_m: float) -> int | None:
    """First index where the true path length reaches ``distance_m`` (None if never)."""
    d = path_length(gt)
    if d[-1] < distance_m:
        return None
    return int(np.searchsorted(d, distance_m))


def ate(est: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    """Absolute trajectory error without alignment: (RMSE, max) of position differences, m."""
    err = np.linalg.norm(est - gt, axis=1)
    return float(np.sqrt(np.mean(err**2))), float(np.max(err))


def heading_error_build_up(yaw_est: np.ndarray, yaw_gt: np.ndarray) -> float:
    """Final heading error as % of the true total heading change (thesis Section 7-2)."""
    true_change = float(np.unwrap(yaw_gt)[-1] - np.unwrap(yaw_gt)[0])
    est_change = float(np.unwrap(yaw_est)[-1] - np.unwrap(yaw_est)[0])
    if abs(true_change) < 1e-9:
        return float("nan")
    return 100.0 * abs(est_change - true_change) / abs(true_change)


def trajectory_errors(est: Trajectory, gt: Trajectory) -> dict[str, Metric]:
    """Accuracy of a plate-frame estimate against the truth at the same stamps.

    Positions are compared in the plate (x, y); z is the height above the hull. Heading errors
    are signed (estimate - truth) at the end and absolute at worst; the heading error build-up
    is a % of the true heading change, so it is only given (else null) when the truth turns by
    at least 5 deg. The midway error build-up is at half the true distance.
    """
    e, g = est.position[:, :2], gt.position[:, :2]
    rmse, worst = ate(e, g)
    true_distance = float(path_length(g)[-1])
    mid = index_at_distance(g, 0.5 * true_distance)
    heading = np.rad2deg(np.angle(np.exp(1j * (est.yaw - gt.yaw))))
    turned = abs(np.unwrap(gt.yaw)[-1] - np.unwrap(gt.yaw)[0]) >= np.deg2rad(5.0)
    return {
        "distance_true_m": Metric(true_distance, "m"),
        "ate_rmse_m": Metric(rmse, "m"),
        "ate_max_m": Metric(worst, "m"),
        "ebu_final_pct": Metric(error_build_up(e, g), "%"),
        "ebu_midway_pct": Metric(error_build_up(e, g, mid) if mid else None, "%"),
        "heading_error_final_deg": Metric(float(heading[-1]), "deg"),
        "heading_error_max_deg": Metric(float(np.max(np.abs(heading))), "deg"),
        "heading_ebu_pct": Metric(heading_error_build_up(est.yaw, gt.yaw) if turned else None,
                                  "%"),
    }


def timing_summary(time_ms: np.ndarray, prefix: str) -> dict[str, Metric]:
    """Median, p95 and max of per-event times, ms."""
    t = np.asarray(time_ms, dtype=float)
    if t.size == 0:
        return {}
    return {f"{prefix}_median": Metric(float(np.median(t)), "ms"),
            f"{prefix}_p95": Metric(float(np.percentile(t, 95)), "ms"),
            f"{prefix}_max": Metric(float(np.max(t)), "ms")}


def write_metrics(path: Path, metrics: dict[str, Metric]) -> None:
    """metrics.json: {"name": {"value": ..., "unit": ...}, ...}; NaN becomes null."""
    def clean(m: Metric) -> dict:
        d = asdict(m)
        if isinstance(d["value"], float) and not np.isfinite(d["value"]):
            d["value"] = None
        return d

    path.write_text(json.dumps({k: clean(m) for k, m in metrics.items()}, indent=1) + "\n")


def read_metrics(path: Path) -> dict[str, Metric]:
    data = json.loads(Path(path).read_text())
    return {k: Metric(v["value"], v["unit"]) for k, v in data.items()}
