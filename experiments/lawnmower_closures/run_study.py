"""The lawn-mower with loop closures (issue 13's main study, reduced): a section of the 1 km
lawn-mower (section.yaml) through iSAM2 and the particle filter, with and without the object
landmarks and the image-to-map loop closures.

    python experiments/lawnmower_closures/run_study.py --work /tmp/lawnmower_closures

Two runs of section.yaml, each holding both back-ends on the identical constraint stream:
``closures`` as the file is (sources objects and loop_closure on) and ``open`` without those
two sources. Then ``hullslam compare`` of the four back-end runs (the error against distance,
the trajectories) and ``hullslam pr`` of the two with closures (closure precision and
recall, the time per loop-closure event, the accepted closures on the chart). Writes
RESULTS.md, summary.csv and figures/ next to this file. ``--set KEY=VALUE`` changes both runs
(e.g. ``dataset.overrides=[]`` for the whole 1 km mission: README.md); ``--jobs 2`` runs the
two side by side.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hullslam.config.base import load_config
from hullslam.io.run import machine_load
from hullslam.pipeline import ExperimentConfig, run_experiment
from hullslam.viz.compare import compare_to_folder
from hullslam.viz.pr import pr_to_folder

HERE = Path(__file__).resolve().parent
BACKENDS = ("isam2", "pf_500")  # the labels of section.yaml's back-ends
WRONG_POSE_M = 0.2  # as experiments/loop_closure: a closure this far off would bend the map
OFF = ["sources.objects=false", "sources.loop_closure=false"]


def run(work: Path, name: str, sets: list[str]) -> tuple[Path, float]:
    """The run's folder in WORK (made unless it is there) and its wall time, s (nan when it
    was there)."""
    out = work / name
    if (out / "run.json").is_file():
        return out, float("nan")
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    config = load_config(ExperimentConfig, HERE / "section.yaml", sets)
    print(run_experiment(config, out, base_dir=HERE), flush=True)
    return out, time.perf_counter() - t0


def metric(run_dir: Path, name: str) -> float:
    m = json.loads((run_dir / "metrics.json").read_text())
    return float(m[name]["value"]) if name in m else float("nan")


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                          check=False).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--jobs", type=int, default=1, choices=(1, 2),
                    help="2: the two runs side by side (one process each)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(args.jobs) as pool:
        jobs = [pool.submit(run, args.work, "closures", args.sets),
                pool.submit(run, args.work, "open", args.sets + OFF)]
        (closures, t_closures), (open_, t_open) = (j.result() for j in jobs)
    # Back-end runs under distinct names for the comparison (compare labels by folder name).
    labelled = args.work / "labelled"
    shutil.rmtree(labelled, ignore_errors=True)
    pairs = {}
    for kind, parent in (("closures", closures), ("open", open_)):
        for b in BACKENDS:
            pairs[b, kind] = labelled / f"{b}_{kind}"
            shutil.copytree(parent / "runs" / b, pairs[b, kind])
    compare_dir, pr_dir = args.work / "compare", args.work / "pr"
    for d in (compare_dir, pr_dir):
        shutil.rmtree(d, ignore_errors=True)
    compare_to_folder([pairs[b, k] for b in BACKENDS for k in ("open", "closures")],
                      compare_dir)
    analyses = pr_to_folder([pairs[b, "closures"] for b in BACKENDS], pr_dir, WRONG_POSE_M)
    figures = HERE / "figures"
    shutil.rmtree(figures, ignore_errors=True)
    shutil.copytree(pr_dir / "plots", figures)
    for png in ("error_vs_distance.png", "trajectories.png"):
        shutil.copy(compare_dir / "plots" / png, figures / png)
    shutil.copy(pr_dir / "summary.csv", HERE / "summary.csv")
    write_results(args, pairs, analyses, (t_closures, t_open))


def write_results(args, pairs, analyses, wall_s) -> None:
    load = machine_load()
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    merged = subprocess.run(["git", "merge-base", "--is-ancestor", "main", "HEAD"], cwd=HERE,
                            check=False).returncode == 0
    sets = "".join(f" --set {s}" for s in args.sets)
    lines = [
        "# Lawn-mower with loop closures: results (reduced study)", "",
        f"Regenerate: `python experiments/lawnmower_closures/run_study.py --work "
        f"{args.work}{sets}`", "",
        f"Generated {now} on {platform.node()} ({load['cpu_count']} cores, shared; load "
        f"average {load['load_average_1min']}) at commit {git('rev-parse', '--short', 'HEAD')} "
        f"(main {git('rev-parse', '--short', 'main')} "
        f"{'merged in' if merged else 'not merged in'}); wall time of the runs "
        f"(both back-ends each): closures {wall_s[0]:.0f} s, open {wall_s[1]:.0f} s. Every "
        "number is from the real front-ends on rendered sonar frames.", "",
        "| back-end | sources | ATE RMSE m | ATE max m | error build-up final % | "
        "closures accepted | accepted wrong | worst closure error m | closure precision | "
        "closure recall | object assoc. precision | events | event median ms | "
        "event p95 ms | event max ms |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
        "| --- |",
    ]
    by_backend = dict(zip(BACKENDS, analyses, strict=True))  # pr_to_folder keeps the order
    for b in BACKENDS:
        for kind in ("open", "closures"):
            r = pairs[b, kind]
            cells = [b, "every source" + (" + objects + loop_closure" if kind == "closures"
                                          else ""),
                     f"{metric(r, 'ate_rmse_m'):.3f}", f"{metric(r, 'ate_max_m'):.3f}",
                     f"{metric(r, 'ebu_final_pct'):.2f}"]
            a = by_backend[b] if kind == "closures" else None
            if a is None:
                cells += ["-"] * 10
            else:
                kf, ob = a.curves.get("keyframe"), a.curves.get("object")
                err = a.closure_error_m[np.isfinite(a.closure_error_m)]
                ev = a.event_ms
                cells += [str(len(a.closures)), str(kf.accepted_wrong if kf else 0),
                          f"{np.max(err):.3f}" if len(err) else "n/a",
                          _f(kf.operating_precision if kf else np.nan),
                          _f(kf.operating_recall if kf else np.nan),
                          _f(ob.operating_precision if ob else np.nan), str(len(ev)),
                          *(f"{q:.0f}" if len(ev) else "n/a" for q in (
                              np.median(ev) if len(ev) else 0,
                              np.percentile(ev, 95) if len(ev) else 0,
                              np.max(ev) if len(ev) else 0))]
            lines.append("| " + " | ".join(cells) + " |")
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n")


def _f(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.3f}"


if __name__ == "__main__":
    sys.exit(main())
