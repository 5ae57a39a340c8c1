"""``hullslam show``: one sonar frame (polar and Cartesian) and where the robot is on the hull."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from hullslam.geometry.sonar import polar_to_cartesian  # noqa: E402
from hullslam.io.recording import Recording  # noqa: E402
from hullslam.viz.chart import draw_objects, draw_regions, name_axes  # noqa: E402


def _display(image: np.ndarray) -> np.ndarray:
    """Intensity scaled for the eye: robust max, square-root contrast."""
    img = image.astype(np.float32)
    top = np.percentile(img, 99.5) or 1.0
    return np.sqrt(np.clip(img / top, 0.0, 1.0))


def show_frame(recording: Recording, k: int, out: Path | str) -> Path:
    """Draw frame k: polar image, Cartesian fan and the hull chart (or plate) with the pose.

    Works with any recording folder of the contract; the chart panel needs groundtruth.csv
    (and hull.yaml and objects.yaml for the hull outline and the objects).
    """
    geometry = recording.geometry
    image = _display(recording.frame(k))
    fan, res = polar_to_cartesian(image, geometry, width_px=600)
    t = float(recording.frame_t[k])

    fig, axes = plt.subplot_mosaic([["polar", "fan"], ["chart", "chart"]], figsize=(13, 10),
                                   layout="constrained",
                                   gridspec_kw={"width_ratios": [1, 1.4],
                                                "height_ratios": [1, 1]})
    ax = axes["polar"]
    b = np.rad2deg(geometry.bearings_rad)
    r = geometry.ranges_m
    ax.imshow(image, cmap="copper", origin="upper", aspect="auto",
              extent=(b[0], b[-1], r[-1], r[0]))
    ax.invert_yaxis()
    ax.set_xlabel("bearing [deg] (left +)")
    ax.set_ylabel("slant range [m]")
    ax.set_title(f"polar frame {k} (t = {t:.1f} s)")

    ax = axes["fan"]
    h, w = fan.shape
    ax.imshow(fan, cmap="copper", origin="upper", extent=(-w / 2 * res, w / 2 * res, 0, h * res))
    ax.set_xlabel("lateral [m] (the sonar's left is on the left)")
    ax.set_ylabel("forward [m]")
    ax.set_title("Cartesian fan")
    ax.set_aspect("equal")

    _draw_chart(axes["chart"], recording, t)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _draw_chart(ax, recording: Recording, t: float) -> None:
    gt = recording.groundtruth
    if gt is None:
        ax.text(0.5, 0.5, "no groundtruth.csv:\nposition unknown", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return
    x, y = gt.position[:, 0], gt.position[:, 1]
    yaw = gt.yaw
    if recording.hull is not None:
        x, y = recording.hull.plate_to_chart(x, y)
        yaw = yaw + np.deg2rad(recording.hull.plate_origin.yaw_deg)
    i = int(np.clip(np.searchsorted(gt.t, t), 0, len(gt) - 1))

    pad = 12.0
    view = (x.min() - pad, x.max() + pad, y.min() - pad / 2, y.max() + pad / 2)
    hull = recording.hull_model
    object_handles = []
    if hull is not None:
        view = (view[0], view[1], max(view[2], 0.0), min(view[3], hull.girth_total_m))
        draw_regions(ax, hull, view)
        object_handles = draw_objects(ax, recording.objects or (), view)
    ax.plot(x, y, color="tab:blue", lw=1.0, label="ground truth")
    ax.plot(x[0], y[0], "o", color="tab:green", ms=5, label="start")
    geometry = recording.geometry
    # The sonar's footprint (flat approximation, for orientation only) at this frame.
    c, s = np.cos(yaw[i]), np.sin(yaw[i])
    sx, sy = x[i] + c * geometry.mount_x_m, y[i] + s * geometry.mount_x_m
    b = geometry.bearings_rad
    reach = geometry.range_max_m
    fan = [(sx, sy)] + [(sx + reach * np.cos(yaw[i] + a), sy + reach * np.sin(yaw[i] + a))
                        for a in np.linspace(b[0], b[-1], 30)]
    # Chart coordinates are drawn directly, s to the right and g downwards (the hull seen from
    # inside, as a mirror of the view from the water); the robot's left is yaw + 90 deg.
    ax.add_patch(Polygon(fan, closed=True, color="tab:orange", alpha=0.2, label="sonar view"))
    ax.plot(x[i], y[i], "s", color="tab:red", ms=6, label="robot")
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[3], view[2])  # g grows downwards, as on the hull
    ax.set_aspect("equal")
    name_axes(ax, chart=hull is not None)
    ax.set_title("position on the hull")
    ax.legend(handles=[*ax.get_legend_handles_labels()[0], *object_handles], loc="lower right",
              fontsize=7)
