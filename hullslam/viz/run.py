"""Figures of a ``hullslam run``: estimate vs truth on the plate, position error vs distance."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.trajectory import Trajectory  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_plate_trajectory(est: Trajectory, gt: Trajectory | None, label: str, path: Path,
                          rejected: np.ndarray | None = None) -> Path:
    """Estimated poses vs the truth on the plate (x = s along, y = g down); ``rejected``:
    indices of poses reached without a measurement (e.g. a rejected registration)."""
    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    if gt is not None:
        ax.plot(gt.position[:, 0], gt.position[:, 1], color="tab:blue", lw=1,
                label="ground truth")
    ax.plot(est.position[:, 0], est.position[:, 1], ".-", ms=3, color="tab:orange",
            label=label)
    if rejected is not None and rejected.size:
        ax.plot(est.position[rejected, 0], est.position[rejected, 1], "x", color="tab:red",
                ms=4, label="rejected registration")
    ax.plot(est.position[0, 0], est.position[0, 1], "o", color="tab:green", label="start")
    ax.set_xlabel("plate x = s along the ship [m]")
    ax.set_ylabel("plate y = g down the hull [m]")
    ax.invert_yaxis()
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title("trajectory at the keyframes")
    return _save(fig, path)


def plot_error_vs_distance(est: Trajectory, gt: Trajectory, path: Path) -> Path:
    """Plate position error and heading error at each keyframe vs the true distance."""
    d = path_length(gt.position[:, :2])
    err = np.linalg.norm(est.position[:, :2] - gt.position[:, :2], axis=1)
    heading = np.rad2deg(np.angle(np.exp(1j * (est.yaw - gt.yaw))))
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    ax.plot(d, 100.0 * err, color="tab:red")
    ax.set_ylabel("position error [cm]")
    ax.set_ylim(bottom=0)
    bx.plot(d, heading, color="tab:purple")
    bx.axhline(0.0, color="k", lw=0.5)
    bx.set_ylabel("heading error [deg]")
    bx.set_xlabel("distance travelled (true) [m]")
    ax.set_title("error vs distance")
    return _save(fig, path)
