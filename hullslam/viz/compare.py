"""``hullslam compare`` output: the comparison table, overlaid figures and report.html.

```
DIR/ comparison.md comparison.csv report.html plots/trajectories.png plots/error_vs_distance.png
```
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.evaluation.compare import (  # noqa: E402
    LEGEND,
    RUN_COLUMNS,
    Comparison,
    cell_text,
    compare_runs,
    comparison_markdown,
    definitions,
    run_rows,
    shared_map,
    table_rows,
    write_comparison_csv,
)
from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.hull.objects import HullObject  # noqa: E402
from hullslam.io.atomic import AtomicFolder  # noqa: E402
from hullslam.io.recording import HullFile  # noqa: E402
from hullslam.trajectory import Trajectory  # noqa: E402
from hullslam.viz.chart import draw_objects, draw_regions, map_view, name_axes  # noqa: E402
from hullslam.viz.report import Link, ReportSection, write_html_report  # noqa: E402


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _colors(n: int) -> list:
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def magnification(max_error_m: float, extent_m: float, share: float = 0.15) -> float:
    """The factor that draws the largest error as about ``share`` of the path's extent: the
    largest of 1, 2, 5 x 10^n not above extent * share / error, and at least 1."""
    if max_error_m <= 0 or extent_m <= 0:
        return 1.0
    want = share * extent_m / max_error_m
    if want <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(want))
    return max(f * decade for f in (1.0, 2.0, 5.0) if f * decade <= want)


def _map_axes(ax, hull: HullFile | None, objects: Sequence[HullObject], points: np.ndarray
              ) -> list:
    """A map around ``points`` (N, 2), as a run's own plot draws it (its view, names, hull
    regions, objects); returns the objects' legend handles."""
    view = map_view(points, objects)
    handles = []
    if hull is not None:
        draw_regions(ax, hull.hull.build(), view)
        handles = draw_objects(ax, objects, view)
    name_axes(ax, chart=hull is not None)
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[3], view[2])  # g (and plate y) grow downwards, as on the hull
    ax.set_aspect("equal")
    ax.grid(True, color="0.92", lw=0.6)
    return handles


def plot_trajectories(c: Comparison, path: Path, hull: HullFile | None = None,
                      objects: Sequence[HullObject] = ()) -> Path:
    """Every estimate and each distinct ground truth, on the hull chart when ``hull`` (the runs'
    recording's hull.yaml) is given with its ``objects``, else on the plate; below, one panel
    per run with a truth: its estimate with the position errors magnified (truth + k x error,
    k for that run), so that centimetres show on a path of metres."""
    def to_map(traj: Trajectory) -> np.ndarray:
        x, y = traj.position[:, 0], traj.position[:, 1]
        return np.column_stack(hull.plate_to_chart(x, y) if hull is not None else (x, y))

    ests = [to_map(r.est) for r in c.runs]
    truths = [to_map(c.runs[g[0]].gt) for g in c.truth_groups]
    # Each run's truth at its own stamps, for its errors.
    at_est = [None if r.gt is None else
              to_map(r.gt if np.array_equal(r.gt.t, r.est.t) else r.gt.at(r.est.t))
              for r in c.runs]
    with_truth = [i for i, g in enumerate(at_est) if g is not None]
    columns = 2 if len(with_truth) > 1 else 1
    grid_rows = -(-len(with_truth) // columns)
    fig = plt.figure(figsize=(11, 4.6 + 3.2 * grid_rows), layout="constrained")
    spec = fig.add_gridspec(1 + grid_rows, columns, height_ratios=[1.5] + [1] * grid_rows)
    colours = _colors(len(c.runs))

    ax = fig.add_subplot(spec[0, :])
    object_handles = _map_axes(ax, hull, objects, np.vstack([*ests, *truths]))
    for run, e, colour in zip(c.runs, ests, colours, strict=True):
        ax.plot(e[:, 0], e[:, 1], ".-", ms=2, lw=1, color=colour, label=run.label)
    for group, gt, ls in zip(c.truth_groups, truths, ("-", "--", "-.", ":") * len(truths),
                             strict=False):
        label = ("ground truth" if len(c.truth_groups) == 1 else
                 f"truth of {', '.join(c.runs[i].label for i in group)}")
        # On top of the estimates, thin, so that an estimate on the truth stays visible.
        ax.plot(gt[:, 0], gt[:, 1], color="k", lw=0.8, ls=ls, zorder=3, label=label)
    starts = np.array([e[0] for e in ests])
    ax.plot(starts[:, 0], starts[:, 1], "o", color="k", mfc="none", zorder=4, label="start")
    ax.legend(handles=[*ax.get_legend_handles_labels()[0], *object_handles], fontsize=8,
              loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("trajectories at the keyframes" + (
        "; below, each run's position errors magnified k times: truth + k (estimate - truth)"
        if with_truth else ""), fontsize=10)

    for n, i in enumerate(with_truth):
        e, g = ests[i], at_est[i]
        extent = float(np.max(g.max(axis=0) - g.min(axis=0)))
        k = magnification(float(np.max(np.linalg.norm(e - g, axis=1))), extent)
        shown = g + k * (e - g)
        bx = fig.add_subplot(spec[1 + n // columns, n % columns])
        _map_axes(bx, hull, (), np.vstack([g, shown]))
        bx.plot(g[:, 0], g[:, 1], color="k", lw=0.8, zorder=3)
        bx.plot(shown[:, 0], shown[:, 1], ".-", ms=2, lw=1, color=colours[i])
        bx.plot(*shown[-1], "s", color=colours[i], mec="k", ms=5, zorder=4)
        bx.set_title(f"{c.runs[i].label}: errors × {k:g}", fontsize=9)
    return _save(fig, path)


def plot_errors(c: Comparison, path: Path) -> Path:
    """Plate position error and heading error vs the true distance, one curve per run that
    has a ground truth (each against its own)."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    for run, color in zip(c.runs, _colors(len(c.runs)), strict=True):
        if run.gt is None:
            continue
        gt = run.gt if np.array_equal(run.gt.t, run.est.t) else run.gt.at(run.est.t)
        d = path_length(gt.position[:, :2])
        err = np.linalg.norm(run.est.position[:, :2] - gt.position[:, :2], axis=1)
        heading = np.rad2deg(np.angle(np.exp(1j * (run.est.yaw - gt.yaw))))
        ax.plot(d, 100.0 * err, color=color, label=run.label)
        bx.plot(d, heading, color=color, label=run.label)
    ax.set_ylabel("position error [cm]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    bx.axhline(0.0, color="k", lw=0.5)
    bx.set_ylabel("heading error [deg]")
    bx.set_xlabel("distance travelled (true) [m]")
    ax.set_title("error vs distance")
    return _save(fig, path)


def write_comparison(c: Comparison, folder: Path, title: str) -> list[Path]:
    """Write comparison.md, comparison.csv, plots/ and report.html into ``folder`` (which
    exists); returns the files written."""
    folder = Path(folder)
    hull, objects = shared_map(c)
    figures = [plot_trajectories(c, folder / "plots" / "trajectories.png", hull, objects)]
    if c.truth_groups:
        figures.append(plot_errors(c, folder / "plots" / "error_vs_distance.png"))
    md = folder / "comparison.md"
    md.write_text(comparison_markdown(c, title, folder, figures))
    csv = folder / "comparison.csv"
    write_comparison_csv(csv, c)
    shown, hidden = table_rows(c)
    runs = tuple((Link(label, run.report) if run.report is not None else label, path,
                  backend, Link(dataset, Path(run.dataset)) if dataset else "", seed)
                 for run, (label, path, backend, dataset, seed)
                 in zip(c.runs, run_rows(c, folder), strict=True))
    table = tuple((t.name, t.row.unit, *(cell_text(t.row, i, "{} ★")
                                         for i in range(len(c.runs)))) for t in shown)
    sections = [
        ReportSection("Runs", RUN_COLUMNS, runs,
                      notes=("a run's name links to its own report, a dataset to its file",)),
        ReportSection("Metrics", ("metric", "unit", *c.labels), table,
                      notes=(f"★ {LEGEND}", *hidden, *c.notes)),
        ReportSection("Metric definitions", ("metric", "unit", "definition"),
                      tuple(definitions(shown))),
        ReportSection("Figures", figures=tuple(figures)),
    ]
    report = write_html_report(folder / "report.html", title, sections)
    return [md, csv, *figures, report]


def compare_to_folder(runs: Sequence[Path | str], out: Path | str,
                      title: str | None = None) -> Comparison:
    """``hullslam compare RUN... --out DIR``: read the run folders, write DIR atomically (it
    appears only when complete and is never written over)."""
    c = compare_runs(runs)
    with AtomicFolder(out) as folder:
        write_comparison(c, folder.tmp, title or f"comparison of {', '.join(c.labels)}")
        folder.commit()
    return c
