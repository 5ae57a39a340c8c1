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
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.hull.objects import LINE_TYPES, HullObject  # noqa: E402
from hullslam.hull.surface import REGIONS  # noqa: E402
from hullslam.io.recording import HullFile  # noqa: E402
from hullslam.trajectory import Trajectory  # noqa: E402
from hullslam.viz.show import OBJECT_COLOURS  # noqa: E402

# Compact objects (no side longer than this, m) are labelled with their id, and brought into
# view when they come within NEAR_M (m) of the path's bounding box.
LABEL_MAX_SIZE_M = 3.0
NEAR_M = 3.0


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _view(xy: np.ndarray, objects: Sequence[HullObject]) -> tuple[float, float, float, float]:
    """Axis limits (x0, x1, y0, y1) around points (N, 2): a margin of 15 % of the extent, at
    least 1.5 m, widened to take in the whole of every compact object (not a weld line) that
    comes within NEAR_M of the path's bounding box, as the sonar sees it from there."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = max(1.5, 0.15 * float(np.max(hi - lo)))
    x0, x1, y0, y1 = lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad
    for obj in objects:
        s0, s1, g0, g1 = obj.bounds
        if obj.type in LINE_TYPES or max(obj.length_m, obj.width_m) > LABEL_MAX_SIZE_M:
            continue
        if s1 >= lo[0] - NEAR_M and s0 <= hi[0] + NEAR_M and g1 >= lo[1] - NEAR_M and \
                g0 <= hi[1] + NEAR_M:
            x0, x1 = min(x0, s0 - 0.3), max(x1, s1 + 0.3)
            y0, y1 = min(y0, g0 - 0.3), max(y1, g1 + 0.3)
    return x0, x1, y0, y1


def _draw_objects(ax, objects: Sequence[HullObject], view: tuple[float, float, float, float]
                  ) -> list:
    """The objects overlapping the view; returns legend handles, one per type drawn. Weld
    lines (a few cm wide) are drawn as lines along their length, the rest as chart rectangles."""
    handles = {}
    for obj in objects:
        s0, s1, g0, g1 = obj.bounds
        if s1 < view[0] or s0 > view[1] or g1 < view[2] or g0 > view[3]:
            continue
        colour = OBJECT_COLOURS.get(obj.type, "tab:red")
        line = obj.type in LINE_TYPES
        if line and obj.length_m < obj.width_m:  # across the ship: a butt
            ax.plot([obj.s_m, obj.s_m], [g0, g1], color=colour, lw=1.2, zorder=1)
        elif line:  # along the ship: a seam
            ax.plot([s0, s1], [obj.g_m, obj.g_m], color=colour, lw=1.2, zorder=1)
        else:
            ax.add_patch(Rectangle((s0, g0), obj.length_m, obj.width_m, lw=1.0,
                                   edgecolor=colour, facecolor=colour, alpha=0.45, zorder=1))
        if not line and max(obj.length_m, obj.width_m) <= LABEL_MAX_SIZE_M:
            ax.annotate(obj.id, (obj.s_m, g0), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7, color="0.3", clip_on=True)
        if obj.type not in handles:
            label = obj.type.replace("_", " ")
            handles[obj.type] = (Line2D([], [], color=colour, lw=1.5, label=label) if line
                                 else Patch(color=colour, alpha=0.45, label=label))
    return list(handles.values())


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
    view = _view(e if g is None else np.vstack([e, g]), objects)
    # Size the figure to the view's aspect (equal axes), the legend at the right.
    aspect = (view[3] - view[2]) / (view[1] - view[0])
    width = 8.0 if aspect <= 1.0 else float(np.clip(8.0 / aspect, 3.5, 8.0))
    fig, ax = plt.subplots(figsize=(width + 2.6, float(np.clip(width * aspect, 2.5, 8.0)) + 1.2),
                           layout="constrained")
    handles, object_handles = [], []
    if hull is not None:
        ax.set_xlabel("s along the ship [m]")
        ax.set_ylabel("g girth from the port waterline [m]")
        breaks = hull.hull.build().girth_breaks_m
        for g_lo, g_hi, name in zip(breaks[:-1], breaks[1:], REGIONS, strict=True):
            if view[2] <= g_lo <= view[3]:
                ax.axhline(g_lo, color="0.75", lw=0.8, ls=":", zorder=0)
            if g_hi > view[2] and g_lo < view[3]:
                ax.text(view[0], max(g_lo, view[2]), " " + name.replace("_", " "),
                        fontsize=8, color="0.45", va="top", clip_on=True)
        object_handles = _draw_objects(ax, objects, view)
    else:
        ax.set_xlabel("plate x (along the ship) [m]")
        ax.set_ylabel("plate y (down the hull) [m]")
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
        ax.set_title(f"{name}: {t.size} events, max {t.max():.3g} ms", fontsize=10)
        ax.set_xlabel("time per event [ms]")
        ax.set_ylabel("count")
        ax.legend(fontsize=8)
    fig.suptitle("timing" + (f"\n{note}" if note else ""), fontsize=11)
    return _save(fig, path)
