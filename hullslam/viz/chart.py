"""What every map of a run shares: the axes' names, the hull regions and the a-priori objects
with their legend entries, on the unrolled hull chart (s, g) or on the plate (x, y)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np

matplotlib.use("Agg")
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from hullslam.hull.objects import LINE_TYPES, HullObject  # noqa: E402
from hullslam.hull.surface import REGIONS, Hull  # noqa: E402

OBJECT_COLOURS = {
    "weld_butt": "0.55", "weld_seam": "0.7", "sea_chest_grating": "tab:blue", "hole": "black",
    "anode": "tab:orange", "depth_marking": "tab:green", "bilge_keel": "tab:brown",
}
# Axis names of every map: the chart when the hull is known, else the recording's plate.
CHART_AXES = ("s along the ship [m]", "g girth from the port waterline [m]")
PLATE_AXES = ("plate x, along the ship [m]", "plate y, down the hull [m]")
# Compact objects (no side longer than this, m) are labelled with their id, and brought into
# view when they come within NEAR_M (m) of the path's bounding box.
LABEL_MAX_SIZE_M = 3.0
NEAR_M = 3.0

View = tuple[float, float, float, float]  # x0, x1, y0, y1 (m)


def map_view(xy: np.ndarray, objects: Sequence[HullObject]) -> View:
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


def name_axes(ax, chart: bool) -> None:
    """The axes' names: chart (s, g) or plate (x, y)."""
    ax.set_xlabel((CHART_AXES if chart else PLATE_AXES)[0])
    ax.set_ylabel((CHART_AXES if chart else PLATE_AXES)[1])


def draw_regions(ax, hull: Hull, view: View) -> None:
    """The girth boundaries of the hull regions within the view, each region named."""
    breaks = hull.girth_breaks_m
    for g_lo, g_hi, name in zip(breaks[:-1], breaks[1:], REGIONS, strict=True):
        if view[2] <= g_lo <= view[3]:
            ax.axhline(g_lo, color="0.75", lw=0.8, ls=":", zorder=0)
        if g_hi > view[2] and g_lo < view[3]:
            ax.text(view[0], max(g_lo, view[2]), " " + name.replace("_", " "), fontsize=8,
                    color="0.45", va="top", clip_on=True)


def draw_objects(ax, objects: Sequence[HullObject], view: View) -> list:
    """The objects overlapping the view; returns legend handles, one per type drawn. Weld
    lines (a few cm wide) are drawn as lines along their length, the rest as chart rectangles;
    compact ones are labelled with their id."""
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
