"""``hullslam compare`` output: the comparison table, overlaid figures and report.html.

```
DIR/ comparison.md comparison.csv report.html plots/trajectories.png plots/error_vs_distance.png
```
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.evaluation.compare import (  # noqa: E402
    Comparison,
    compare_runs,
    comparison_markdown,
    format_value,
    run_rows,
    write_comparison_csv,
)
from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.io.atomic import AtomicFolder  # noqa: E402
from hullslam.viz.report import ReportSection, write_html_report  # noqa: E402


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _colors(n: int) -> list:
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def plot_trajectories(c: Comparison, path: Path) -> Path:
    """Every estimate and each distinct ground truth on the plate (x = s along, y = g down)."""
    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    for run, color in zip(c.runs, _colors(len(c.runs)), strict=True):
        ax.plot(run.est.position[:, 0], run.est.position[:, 1], ".-", ms=2, lw=1, color=color,
                label=run.label)
    for group, ls in zip(c.truth_groups, ("-", "--", "-.", ":") * len(c.truth_groups),
                         strict=False):
        gt = c.runs[group[0]].gt
        label = ("ground truth" if len(c.truth_groups) == 1 else
                 f"truth of {', '.join(c.runs[i].label for i in group)}")
        # On top of the estimates, thin, so that an estimate on the truth stays visible.
        ax.plot(gt.position[:, 0], gt.position[:, 1], color="k", lw=0.8, ls=ls, zorder=3,
                label=label)
    starts = np.array([r.est.position[0, :2] for r in c.runs])
    ax.plot(starts[:, 0], starts[:, 1], "o", color="k", mfc="none", zorder=4, label="start")
    ax.set_xlabel("plate x = s along the ship [m]")
    ax.set_ylabel("plate y = g down the hull [m]")
    ax.invert_yaxis()
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title("trajectories at the keyframes")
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
    figures = [plot_trajectories(c, folder / "plots" / "trajectories.png")]
    if c.truth_groups:
        figures.append(plot_errors(c, folder / "plots" / "error_vs_distance.png"))
    md = folder / "comparison.md"
    md.write_text(comparison_markdown(c, title, folder, figures))
    csv = folder / "comparison.csv"
    write_comparison_csv(csv, c)
    table = tuple((row.name, row.unit, *(f"{format_value(m)} ★" if i in row.best
                                         else format_value(m) for i, m in enumerate(row.cells)))
                  for row in c.rows)
    sections = [
        ReportSection("Runs", ("run", "folder", "back-end", "dataset"),
                      tuple(run_rows(c, folder))),
        ReportSection("Metrics", ("metric", "unit", *c.labels), table,
                      notes=("★ the best run of a row where a smaller magnitude is better "
                             "(errors, times, warnings); empty: the run has no such metric; "
                             "n/a: not defined for it", *c.notes)),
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
