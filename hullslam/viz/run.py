"""Figures of a run: the trajectory on the unrolled hull chart (or the plate) with the a-priori
objects, position and heading error vs distance, and timing histograms."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.hull.objects import HullObject  # noqa: E402
from hullslam.io.recording import HullFile  # noqa: E402
from hullslam.text import count  # noqa: E402
from hullslam.trajectory import Trajectory  # noqa: E402
from hullslam.viz.chart import draw_objects, draw_regions, map_view, name_axes  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_plate_trajectory(est: Trajectory, gt: Trajectory | None, label: str, path: Path,
                          rejected: np.ndarray | None = None, *, hull: HullFile | None = None,
                          objects: Sequence[HullObject] | None = None,
                          loop_closures: np.ndarray | None = None) -> Path:
    """Estimated vs true poses, on the unrolled hull chart when ``hull`` (the recording's
    hull.yaml) is given, else on the plate.

    Args:
        est, gt: plate-frame trajectories at the keyframes (gt may be None).
        label: legend entry of the estimate (e.g. the back-end's name).
        rejected: indices of poses reached without a measurement (a rejected registration).
        hull: places the plate on the chart (s along the ship, g girth down from the port
            waterline); needed to draw ``objects`` (the a-priori map, chart rectangles) and the
            hull regions.
        loop_closures: (M, 2) keyframe index pairs, drawn between the estimated poses.
    """
    def to_map(traj: Trajectory) -> np.ndarray:
        x, y = traj.position[:, 0], traj.position[:, 1]
        return np.column_stack(hull.plate_to_chart(x, y) if hull is not None else (x, y))

    e = to_map(est)
    g = to_map(gt) if gt is not None else None
    objects = objects if hull is not None and objects else ()
    view = map_view(e if g is None else np.vstack([e, g]), objects)
    # Size the figure to the view's aspect (equal axes), the legend at the right.
    aspect = (view[3] - view[2]) / (view[1] - view[0])
    width = 8.0 if aspect <= 1.0 else float(np.clip(8.0 / aspect, 3.5, 8.0))
    fig, ax = plt.subplots(figsize=(width + 2.6, float(np.clip(width * aspect, 2.5, 8.0)) + 1.2),
                           layout="constrained")
    handles, object_handles = [], []
    name_axes(ax, chart=hull is not None)
    if hull is not None:
        draw_regions(ax, hull.hull.build(), view)
        object_handles = draw_objects(ax, objects, view)
    if g is not None:
        handles += ax.plot(g[:, 0], g[:, 1], color="tab:blue", lw=1.2, label="ground truth",
                           zorder=2)
    handles += ax.plot(e[:, 0], e[:, 1], ".-", ms=3, lw=1, color="tab:orange", label=label,
                       zorder=3)
    if rejected is not None and rejected.size:
        handles += ax.plot(e[rejected, 0], e[rejected, 1], "x", color="tab:red", ms=5,
                           label="rejected registration", zorder=4)
    if loop_closures is not None and len(loop_closures):
        pairs = np.asarray(loop_closures, dtype=int)
        for k1, k2 in pairs:
            ax.plot(e[[k1, k2], 0], e[[k1, k2], 1], "--o", color="tab:purple", lw=1.2, ms=5,
                    mfc="none", zorder=4)
        handles.append(Line2D([], [], ls="--", marker="o", mfc="none", color="tab:purple",
                              label=f"loop closure ({len(pairs)})"))
    handles += ax.plot(*e[0], "o", color="tab:green", ms=7, label="start", zorder=5)
    handles += ax.plot(*e[-1], "s", color="tab:orange", mec="k", ms=7, label="end (estimate)",
                       zorder=5)
    if g is not None:
        handles += ax.plot(*g[-1], "s", color="tab:blue", mec="k", ms=7, label="end (truth)",
                           zorder=5)
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[3], view[2])  # g (and plate y) grow downwards, as on the hull
    ax.set_aspect("equal")
    ax.grid(True, color="0.92", lw=0.6)
    ax.legend(handles=handles + object_handles, fontsize=8, loc="upper left",
              bbox_to_anchor=(1.01, 1.0))
    where = "on the hull chart" if hull is not None else "on the plate"
    ax.set_title(f"trajectory at the keyframes {where}")
    return _save(fig, path)


def plot_error_vs_distance(est: Trajectory, gt: Trajectory, path: Path) -> Path:
    """Plate position error (with the error build-up, eq. 4-1) and heading error at each
    keyframe vs the true distance."""
    d = path_length(gt.position[:, :2])
    err = np.linalg.norm(est.position[:, :2] - gt.position[:, :2], axis=1)
    heading = np.rad2deg(np.angle(np.exp(1j * (est.yaw - gt.yaw))))
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    ax.plot(d, 100.0 * err, color="tab:red", label="position error")
    ax.set_ylabel("position error [cm]")
    ax.set_ylim(bottom=0)
    ax.grid(True, color="0.92", lw=0.6)
    if d[-1] > 0:
        # Lines of constant error build-up: error = EBU * distance.
        for pct, ls in ((1.0, ":"), (2.0, "--")):
            ax.plot(d, pct * d, ls, color="0.5", lw=0.8, label=f"{pct:g} % of distance")
        ax.set_ylim(0, 1.15 * max(float(np.max(100.0 * err)), 1e-3))
    ax.legend(fontsize=8, loc="upper left")
    bx.plot(d, heading, color="tab:purple")
    bx.axhline(0.0, color="k", lw=0.5)
    bx.set_ylabel("heading error [deg]")
    bx.set_xlabel("distance travelled (true) [m]")
    bx.grid(True, color="0.92", lw=0.6)
    ax.set_title("error vs distance (known start pose, no alignment)")
    return _save(fig, path)


def plot_timing_histograms(times_ms: Mapping[str, np.ndarray], path: Path,
                           note: str = "") -> Path:
    """One histogram per timed event kind (e.g. "sonar registration", "back-end update"),
    ms, with the median and p95 marked. ``note`` goes under the title (e.g. machine load)."""
    series = {k: np.asarray(v, dtype=float) for k, v in times_ms.items() if len(v)}
    if not series:
        raise ValueError("plot_timing_histograms: no timings to plot")
    fig, axes = plt.subplots(len(series), 1, figsize=(8, 2.6 * len(series) + 0.6),
                             layout="constrained", squeeze=False)
    for ax, (name, t) in zip(axes[:, 0], series.items(), strict=True):
        ax.hist(t, bins=min(50, max(10, t.size // 5)), color="tab:blue", alpha=0.75)
        med, p95 = float(np.median(t)), float(np.percentile(t, 95))
        ax.axvline(med, color="k", lw=1, label=f"median {med:.3g} ms")
        ax.axvline(p95, color="tab:red", lw=1, ls="--", label=f"p95 {p95:.3g} ms")
        ax.set_title(f"{name}: {count(t.size, 'event')}, max {t.max():.3g} ms", fontsize=10)
        ax.set_xlabel("time per event [ms]")
        ax.set_ylabel("count")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize=8)
    fig.suptitle("timing" + (f"\n{note}" if note else ""), fontsize=11)
    return _save(fig, path)
