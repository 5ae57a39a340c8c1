"""``hullslam pr RUN... --out DIR``: loop-closure precision/recall of run folders (or of every
run below a folder: an experiment of several back-ends, a sweep's cells).

DIR gets pr.csv (run, kind, threshold, precision, recall, tp, fp, n_true), summary.csv (the
operating point of each run and kind, the time per loop-closure event), the PR curves with
the thesis's requirement lines (precision 0.98, recall 0.90), the event times, each run's
accepted closures on the hull chart (or the plate) and report.html.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hullslam.config.base import read_yaml, validate  # noqa: E402
from hullslam.evaluation.compare import load_run, recording_of, unique_labels  # noqa: E402
from hullslam.evaluation.loop_closure import (  # noqa: E402
    KINDS,
    MAX_ERROR_M,
    REQUIRED_PRECISION,
    REQUIRED_RECALL,
    RunPr,
    pr_rows,
    run_folders,
    run_pr,
)
from hullslam.io.atomic import AtomicFolder  # noqa: E402
from hullslam.io.csvio import write_rows  # noqa: E402
from hullslam.io.objects import read_objects_yaml  # noqa: E402
from hullslam.io.recording import HullFile  # noqa: E402
from hullslam.viz.report import ReportSection, write_html_report  # noqa: E402
from hullslam.viz.run import plot_plate_trajectory  # noqa: E402

CHART_RUNS = 12  # at most this many runs get their closures drawn (a sweep may have hundreds)
KIND_TITLES = {"keyframe": "loop closures (revisited keyframe pairs)",
               "object": "object associations (detection to map object)"}


def _fmt(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3g}"


def plot_pr(runs: Sequence[RunPr], kind: str, path: Path) -> Path:
    """Precision against recall per run over the verifier-score threshold, the run's own
    operating point marked, the requirement lines drawn."""
    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    for i, r in enumerate(runs):
        c = r.curves.get(kind)
        if c is None or not len(c.threshold):
            continue
        colour = f"C{i % 10}"
        ax.plot(c.recall, c.precision, ".-", color=colour, lw=1, ms=3,
                label=f"{r.label} ({c.n_true} true of {c.n_labelled})")
        if math.isfinite(c.operating_precision):
            ax.plot(c.operating_recall, c.operating_precision, "*", color=colour, ms=12,
                    mec="k")
    ax.axhline(REQUIRED_PRECISION, color="tab:red", ls="--", lw=1,
               label=f"required precision {REQUIRED_PRECISION}")
    ax.axvline(REQUIRED_RECALL, color="tab:red", ls=":", lw=1,
               label=f"required recall {REQUIRED_RECALL}")
    ax.plot([], [], "*", color="0.5", mec="k", ms=12, label="the run's decisions")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("recall (among the scored candidates)")
    ax.set_ylabel("precision")
    ax.set_title(f"{KIND_TITLES[kind]}: threshold on the verifier score")
    ax.grid(True, color="0.9")
    ax.legend(fontsize=8, loc="lower left")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_event_times(runs: Sequence[RunPr], path: Path) -> Path:
    """Time per loop-closure event per run (box plot, ms), the thesis's 2 s budget marked."""
    timed = [r for r in runs if len(r.event_ms)]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.6 * len(timed) + 3.0), 4.5),
                           layout="constrained")
    ax.boxplot([r.event_ms for r in timed], tick_labels=[r.label for r in timed], showfliers=True)
    ax.axhline(2000.0, color="tab:red", ls="--", lw=1, label="thesis budget 2 s")
    ax.set_ylabel("time per loop-closure event [ms]")
    ax.set_yscale("log")
    ax.tick_params(axis="x", rotation=30)
    ax.set_title("loop-closure events: detection, association and verification")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _closures_on_chart(r: RunPr, path: Path) -> Path | None:
    """The run's trajectory with its accepted closures, on the hull chart when the run's
    recording (with its hull.yaml) is still there, else on the plate."""
    run = load_run(r.path, r.label)
    rec = recording_of(run)
    hull = objects = None
    if rec is not None and (rec / "hull.yaml").is_file():
        hull = validate(HullFile, read_yaml(rec / "hull.yaml"), str(rec / "hull.yaml"))
        if (rec / "objects.yaml").is_file():
            objects = read_objects_yaml(rec / "objects.yaml")
    keys = np.asarray(r.closures, dtype=int).reshape(-1, 2)
    keys = keys[(keys >= 0).all(axis=1) & (keys < len(run.est)).all(axis=1)]
    return plot_plate_trajectory(run.est, run.gt, r.label, path, hull=hull, objects=objects,
                                 loop_closures=keys)


def pr_to_folder(paths: Sequence[Path | str], out: Path | str,
                 max_error_m: float = MAX_ERROR_M) -> list[RunPr]:
    """Analyse the run folders under ``paths`` and write DIR (see the module docstring)
    atomically; a revisit further than ``max_error_m`` from the true relative pose is wrong.
    Returns the runs' analyses."""
    folders = run_folders(paths)
    runs = [run_pr(f, label, max_error_m)
            for f, label in zip(folders, unique_labels(_short_names(folders)), strict=True)]
    with AtomicFolder(out) as folder:
        d = folder.tmp
        header, rows = pr_rows(runs)
        write_rows(d / "pr.csv", header, rows)
        summary = _summary(runs)
        write_rows(d / "summary.csv", list(summary[0]), [list(x) for x in summary[1]])
        (d / "plots").mkdir()
        figures = [plot_pr(runs, k, d / "plots" / f"pr_{k}.png") for k in KINDS
                   if any(k in r.curves for r in runs)]
        if any(len(r.event_ms) for r in runs):
            figures.append(plot_event_times(runs, d / "plots" / "event_times.png"))
        for r in runs[:CHART_RUNS]:
            figures.append(_closures_on_chart(r, d / "plots" / f"closures_{r.label}.png"))
        notes = [f"{len(runs)} run(s); recall is among the scored candidates; a revisit is "
                 f"right when it is the same place and within {max_error_m:g} m of the true "
                 "relative pose; the star is each run's own decision (accepted), which adds "
                 "the pose and object checks to the score threshold"]
        if len(runs) > CHART_RUNS:
            notes.append(f"closures drawn for the first {CHART_RUNS} runs only")
        write_html_report(d / "report.html", "loop-closure precision and recall", [
            ReportSection("operating points", summary[0], summary[1]),
            ReportSection("figures", figures=tuple(figures), notes=tuple(notes))])
        folder.commit()
    return runs


def _short_names(folders: Sequence[Path]) -> list[str]:
    """Each folder's path below the folders' common parent, "/" replaced by "_"."""
    parts = [f.resolve().parts for f in folders]
    n = 0
    while all(len(p) > n + 1 and p[n] == parts[0][n] for p in parts):
        n += 1
    return ["_".join(p[n:]) for p in parts]


def _summary(runs: Sequence[RunPr]) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    header = ("run", "kind", "candidates labelled", "true", "precision", "recall",
              "accepted wrong", "closure error max m", "events", "event median ms",
              "event max ms")
    rows = []
    for r in runs:
        for kind, c in r.curves.items():
            closures = kind == "keyframe"
            ev = r.event_ms if closures else np.zeros(0)
            err = r.closure_error_m[np.isfinite(r.closure_error_m)] if closures else []
            rows.append((r.label, kind, str(c.n_labelled), str(c.n_true),
                         _fmt(c.operating_precision), _fmt(c.operating_recall),
                         str(c.accepted_wrong), _fmt(float(np.max(err))) if len(err) else "n/a",
                         str(len(ev)),
                         _fmt(float(np.median(ev))) if len(ev) else "n/a",
                         _fmt(float(np.max(ev))) if len(ev) else "n/a"))
    return header, tuple(rows)
