"""Trajectory metrics (pure numpy): ATE, RPE, error build-up (thesis eq. 4-1), heading error.

Estimates and ground truth are compared at the same time stamps. By default there is no
alignment: both start at the known start pose (as the thesis evaluates, from a known weld line),
so every error is drift. Rigid alignments (``se2`` in the plate, ``se3`` in space; Umeyama /
Horn least squares, no scale) are optional extras for comparison with the literature and evo.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hullslam import HullSlamError
from hullslam.geometry.se3 import rigid_alignment
from hullslam.trajectory import Trajectory
from hullslam.types import Metric

ALIGNMENTS = ("se2", "se3")  # the optional rigid alignments of trajectory_errors
STAMP_TOLERANCE_S = 1e-6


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


def aligned_ate(est: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    """ATE (RMSE, max), m, after the rigid alignment of est (N, D) onto gt (N, D)."""
    R, t = rigid_alignment(est, gt)
    return ate(est @ R.T + t, gt)


@dataclass(frozen=True)
class RelativeErrors:
    """Errors of the relative motion over segments of (at least) ``segment_m`` of true path.

    One segment starts at every keyframe i and ends at the first j whose true path length from
    i reaches segment_m; starts too near the end for that have none. Motions are planar, in the
    frame of pose i: trans_err_m = |est_i^-1 est_j - gt_i^-1 gt_j| of the translations (the
    translation norm of the SE(2) error), yaw_err_rad the wrapped difference of the turns.
    """

    segment_m: float
    i: np.ndarray  # (M,) int, segment starts
    j: np.ndarray  # (M,) int, segment ends
    length_m: np.ndarray  # (M,) true path length of each segment, >= segment_m
    trans_err_m: np.ndarray  # (M,)
    yaw_err_rad: np.ndarray  # (M,)


def relative_errors(est_xy: np.ndarray, est_yaw: np.ndarray, gt_xy: np.ndarray,
                    gt_yaw: np.ndarray, segment_m: float) -> RelativeErrors:
    """Relative pose errors of a planar estimate (N, 2), (N,) against the truth; see
    :class:`RelativeErrors`."""
    if segment_m <= 0:
        raise HullSlamError(f"RPE segment length must be > 0 m, got {segment_m}")
    d = path_length(gt_xy)
    i = np.arange(len(d))
    j = np.searchsorted(d, d + segment_m, side="left")
    keep = j < len(d)
    i, j = i[keep], j[keep]

    def local(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        delta = xy[j] - xy[i]
        c, s = np.cos(yaw[i]), np.sin(yaw[i])
        return np.column_stack([c * delta[:, 0] + s * delta[:, 1],
                                -s * delta[:, 0] + c * delta[:, 1]])

    trans = np.linalg.norm(local(est_xy, est_yaw) - local(gt_xy, gt_yaw), axis=1)
    turn_err = (est_yaw[j] - est_yaw[i]) - (gt_yaw[j] - gt_yaw[i])
    return RelativeErrors(float(segment_m), i, j, d[j] - d[i], trans,
                          np.angle(np.exp(1j * turn_err)))


def heading_error_build_up(yaw_est: np.ndarray, yaw_gt: np.ndarray) -> float:
    """Final heading error as % of the true total heading change (thesis Section 7-2)."""
    true_change = float(np.unwrap(yaw_gt)[-1] - np.unwrap(yaw_gt)[0])
    est_change = float(np.unwrap(yaw_est)[-1] - np.unwrap(yaw_est)[0])
    if abs(true_change) < 1e-9:
        return float("nan")
    return 100.0 * abs(est_change - true_change) / abs(true_change)


def _check_pair(est: Trajectory, gt: Trajectory) -> None:
    if len(est) != len(gt):
        raise HullSlamError(f"trajectory errors: the estimate has {len(est)} poses, the truth "
                            f"{len(gt)}; evaluate the truth at the estimate's stamps")
    if len(est) == 0:
        raise HullSlamError("trajectory errors: the estimate has no poses")
    off = np.abs(np.asarray(est.t) - np.asarray(gt.t))
    if np.max(off) > STAMP_TOLERANCE_S:
        k = int(np.argmax(off))
        raise HullSlamError(f"trajectory errors: pose {k}: stamps differ by {off[k]:.3g} s "
                            f"(estimate {est.t[k]:.6f} s, truth {gt.t[k]:.6f} s)")


def _tag(distance_m: float) -> str:
    """A distance for a metric name: 1.0 -> "1m", 0.5 -> "0.5m"."""
    return f"{distance_m:g}m"


def trajectory_errors(est: Trajectory, gt: Trajectory, *, alignments: Sequence[str] = (),
                      rpe_segment_m: float = 1.0,
                      ebu_at_m: Sequence[float] = ()) -> dict[str, Metric]:
    """Accuracy of a plate-frame estimate against the truth at the same stamps.

    The one entry point for every run (odometry and SLAM). Without alignment (known start
    pose): ``ate_rmse_m``/``ate_max_m`` of the plate (x, y) positions; the error build-up
    (eq. 4-1, position error / true distance) at the end, midway (half the true distance) and
    at each distance marker of ``ebu_at_m`` (``ebu_at_10m_pct``; null when the run is
    shorter); heading errors, signed (estimate - truth) at the end and absolute at worst; the
    heading error build-up, % of the true heading change, only when the truth turns by at least
    5 deg (else null). RPE over segments of ``rpe_segment_m`` of true path (see
    :class:`RelativeErrors`): ``rpe_1m_trans_rmse_pct`` the RMSE of trans_err / length in %
    (= cm per metre), ``rpe_1m_yaw_rmse_deg_per_m`` the RMSE of yaw_err / length; null when the
    run is shorter than one segment.

    alignments: any of ``ALIGNMENTS`` for extra ATEs after a rigid least-squares fit (no
    scale): ``ate_se2_rmse_m``/``ate_se2_max_m`` rotate about the plate z and shift in (x, y);
    ``ate_se3_*`` fit and measure the 3-D positions (= ``evo_ape tum gt est -a``).

    Raises:
        HullSlamError: different numbers of poses or stamps, no poses, an unknown
            alignment.
    """
    _check_pair(est, gt)
    e, g = est.position[:, :2], gt.position[:, :2]
    rmse, worst = ate(e, g)
    true_distance = float(path_length(g)[-1])
    mid = index_at_distance(g, 0.5 * true_distance)
    heading = np.rad2deg(np.angle(np.exp(1j * (est.yaw - gt.yaw))))
    turned = abs(np.unwrap(gt.yaw)[-1] - np.unwrap(gt.yaw)[0]) >= np.deg2rad(5.0)
    m = {
        "distance_true_m": Metric(true_distance, "m"),
        "ate_rmse_m": Metric(rmse, "m"),
        "ate_max_m": Metric(worst, "m"),
        "ebu_final_pct": Metric(error_build_up(e, g), "%"),
        "ebu_midway_pct": Metric(error_build_up(e, g, mid) if mid else None, "%"),
    }
    for marker in ebu_at_m:
        k = index_at_distance(g, marker)
        m[f"ebu_at_{_tag(marker)}_pct"] = Metric(error_build_up(e, g, k) if k else None, "%")
    m |= {
        "heading_error_final_deg": Metric(float(heading[-1]), "deg"),
        "heading_error_max_deg": Metric(float(np.max(np.abs(heading))), "deg"),
        "heading_ebu_pct": Metric(heading_error_build_up(est.yaw, gt.yaw) if turned else None,
                                  "%"),
    }
    rel = relative_errors(e, est.yaw, g, gt.yaw, rpe_segment_m)
    tag = _tag(rpe_segment_m)
    some = rel.i.size > 0
    m[f"rpe_{tag}_trans_rmse_pct"] = Metric(
        float(100.0 * np.sqrt(np.mean((rel.trans_err_m / rel.length_m) ** 2))) if some else None,
        "%")
    m[f"rpe_{tag}_yaw_rmse_deg_per_m"] = Metric(
        float(np.rad2deg(np.sqrt(np.mean((rel.yaw_err_rad / rel.length_m) ** 2))))
        if some else None, "deg/m")
    for name in alignments:
        if name not in ALIGNMENTS:
            raise HullSlamError(f"alignment '{name}': use one of {', '.join(ALIGNMENTS)}")
        dims = 2 if name == "se2" else 3
        a_rmse, a_max = aligned_ate(est.position[:, :dims], gt.position[:, :dims])
        m[f"ate_{name}_rmse_m"] = Metric(a_rmse, "m")
        m[f"ate_{name}_max_m"] = Metric(a_max, "m")
    return m


def timing_summary(time_ms: np.ndarray, prefix: str) -> dict[str, Metric]:
    """Median, p95 and max of per-event times, ms."""
    t = np.asarray(time_ms, dtype=float)
    if t.size == 0:
        return {}
    return {f"{prefix}_median": Metric(float(np.median(t)), "ms"),
            f"{prefix}_p95": Metric(float(np.percentile(t, 95)), "ms"),
            f"{prefix}_max": Metric(float(np.max(t)), "ms")}


_DESCRIPTIONS = {
    "distance_true_m": "true path length in the plate",
    "distance_est_m": "estimated path length",
    "ate_rmse_m": "absolute trajectory error, plate x-y, known start pose (no alignment): RMSE",
    "ate_max_m": "absolute trajectory error, plate x-y, known start pose (no alignment): max",
    "ebu_final_pct": "error build-up (thesis eq. 4-1): final position error / true distance",
    "ebu_midway_pct": "error build-up (eq. 4-1) at half the true distance",
    "heading_error_final_deg": "heading error at the end, estimate - truth",
    "heading_error_max_deg": "largest absolute heading error",
    "heading_ebu_pct": "heading error build-up: final heading-change error / true heading change",
    "accepted_pct": "sonar registrations accepted",
    "sonar_accepted_pct": "sonar registrations accepted",
    "peak_memory_mb": "peak resident memory of the process (ru_maxrss)",
    "n_keyframes": "keyframes in the estimate",
    "backend_warnings": "warnings raised by the back-end",
    "registrations": "sonar registrations (image pairs)",
    "precision_psr_pct": "registrations with PSR at or above the threshold (thesis Table 7-4)",
    "distance_error_pct": "|estimated - true distance| / true distance",
    "wheel_distance_m": "distance by the wheels, min of the three speeds (thesis eq. 7-1)",
    "wheel_distance_error_pct": "|wheel - true distance| / true distance",
    "depth_error_rms_m": "depth error in the ship frame: RMS",
    "depth_error_max_m": "depth error in the ship frame: max",
    "hull_height_max_m": "largest estimated height above the hull surface",
    "depth_offset_est_m": "the depth sensor's offset (reading - true depth) as estimated by "
                          "iSAM2",
    "wheel_scale_est_final_pct": "the wheels' over-read (creep) as estimated by iSAM2 at the "
                                 "last keyframe, in % of the true motion: s x 100 where the "
                                 "wheels read (1 + s) x the true motion",
    "wheel_scale_est_mean_pct": "the wheels' over-read (creep) as estimated by iSAM2, mean over "
                                "the keyframes, in % of the true motion (s x 100 as above)",
}
_PATTERNS = (
    (r"ate_se2_(rmse|max)_m", "absolute trajectory error, plate x-y, after SE(2) alignment "
                              "(rotation about z and shift, no scale): {0}"),
    (r"ate_se3_(rmse|max)_m", "absolute trajectory error, 3-D, after SE(3) Umeyama alignment "
                              "(no scale, as evo_ape -a): {0}"),
    (r"ebu_at_(.+)m_pct", "error build-up (eq. 4-1) at {0} m of true distance"),
    (r"rpe_(.+)m_trans_rmse_pct", "relative pose error over {0} m segments of true path: RMSE "
                                  "of translation error / segment length"),
    (r"rpe_(.+)m_yaw_rmse_deg_per_m", "relative pose error over {0} m segments of true path: "
                                      "RMSE of heading-change error / segment length"),
    (r"rejected_(.+)", "registrations rejected by the {0} gate"),
)
_TIMING = r"(.+?)(?:_time|_ms)?_(median|p95|max)"  # timing_summary names, unit ms


def describe_metric(name: str, unit: str = "") -> str:
    """A short description of a metric for reports ("" when the name is not known here)."""
    if name in _DESCRIPTIONS:
        return _DESCRIPTIONS[name]
    if unit == "ms" and (match := re.fullmatch(_TIMING, name)):
        return f"{match[1].replace('_', ' ')} time per event: {match[2]}"
    for pattern, text in _PATTERNS:
        if match := re.fullmatch(pattern, name):
            return text.format(*(g.replace("_", " ").replace("rmse", "RMSE")
                                 for g in match.groups()))
    return ""


def write_metrics(path: Path, metrics: dict[str, Metric]) -> None:
    """metrics.json: {"name": {"value": ..., "unit": ...}, ...}; NaN becomes null."""
    def clean(m: Metric) -> dict:
        d = asdict(m)
        if isinstance(d["value"], float) and not np.isfinite(d["value"]):
            d["value"] = None
        return d

    path.write_text(json.dumps({k: clean(m) for k, m in metrics.items()}, indent=1) + "\n")


def read_metrics(path: Path) -> dict[str, Metric]:
    """Read metrics.json; errors name the file and the entry."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise HullSlamError(f"{path}: not a readable metrics.json ({exc})") from None
    out = {}
    for k, v in data.items():
        if not isinstance(v, dict) or "value" not in v or "unit" not in v:
            raise HullSlamError(f"{path}: entry '{k}': expected {{\"value\": ..., \"unit\": ...}}")
        out[k] = Metric(v["value"], v["unit"])
    return out
