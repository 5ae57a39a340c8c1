"""Figures of a sonar odometry run: velocity (thesis Fig. 7-4) and PSR (Fig. 7-6).

Trajectory and error plots are shared with every run: hullslam.viz.run.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.frontend.sonar_odometry import SonarOdometryResult  # noqa: E402
from hullslam.io.recording import Recording  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_velocity(result: SonarOdometryResult, rec: Recording, path: Path) -> Path:
    """Speed from sonar, from the wheels (min of three, eq. 7-1) and the truth, over time."""
    fig, ax = plt.subplots(figsize=(10, 4), layout="constrained")
    t_mid = 0.5 * (result.t1 + result.t2)
    ax.plot(t_mid, result.speed_mps, ".", ms=3, color="tab:orange", label="sonar")
    if result.standstill.any():
        still = result.standstill
        ax.plot(t_mid[still], np.zeros(int(still.sum())), "|", ms=6, color="tab:green",
                label="standstill: zero motion emitted")
    if rec.wheels is not None:
        w = rec.wheels
        v = np.nanmin(np.column_stack([w.v_front, w.v_left, w.v_right]), axis=1)
        ax.plot(w.t, v, lw=0.6, color="tab:gray", label="wheels, min of three")
    if rec.groundtruth is not None:
        gt = rec.groundtruth
        speed = np.linalg.norm(np.diff(gt.position, axis=0), axis=1) / np.diff(gt.t)
        ax.plot(0.5 * (gt.t[1:] + gt.t[:-1]), speed, lw=1, color="tab:blue", label="truth")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    ax.set_title("velocity: sonar vs wheels (thesis Fig. 7-4)")
    return _save(fig, path)


def plot_psr(result: SonarOdometryResult, path: Path) -> Path:
    """PSR of every registration with the acceptance threshold (thesis Fig. 7-6)."""
    fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
    ax.plot(result.t2, result.psr, ".", ms=3, color="tab:purple", label="PSR")
    ax.axhline(result.psr_min, color="tab:red", lw=1, label=f"threshold {result.psr_min:g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("PSR")
    ax.legend(fontsize=8)
    ax.set_title("peak-to-sidelobe ratio (thesis Fig. 7-6)")
    return _save(fig, path)
