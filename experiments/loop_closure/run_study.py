"""Loop-closure study (issue 13, reduced): precision/recall of the image-to-map loop closures,
the ATE with and without them, and the time per loop-closure event, on an aliasing scene and
a revisit scene.

    python experiments/loop_closure/run_study.py --work /tmp/loop_closure

Fit (nothing reported from it): objects_aliasing seed 11 and objects_revisit seed 22, run with
the shipped defaults; the registration PSR threshold (``min_psr``) is chosen as the smallest
score above every wrong candidate (a different place, or a relative pose more than
WRONG_POSE_M off) that passes the pose check. Report: objects_aliasing seed 4 and
objects_revisit seed 21, each run with the fitted threshold and closures on (sources objects
and loop_closure), and without them (the same sources otherwise). Every run is iSAM2 with
sonar (n_f 1 at the scenes' 2 Hz), wheels, IMU, depth and hull-surface priors, streamed.
Writes RESULTS.md and figures/ next to this file (``hullslam pr`` of the report runs).
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from hullslam.config.base import load_config
from hullslam.evaluation.loop_closure import read_candidates, run_pr
from hullslam.io.run import machine_load
from hullslam.pipeline import ExperimentConfig, run_experiment
from hullslam.viz.pr import pr_to_folder

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FIT = (("objects_aliasing", 11), ("objects_revisit", 22))
REPORT = (("objects_aliasing", 4), ("objects_revisit", 21))
ROBUST_SHARE = 0.2
WRONG_POSE_M = 0.2  # a closure this far off the true relative pose would bend the map
CHI2_3_999 = 16.27  # the pose check at consistency_probability 0.999


def experiment(scene: str, seed: int, closures: bool, min_psr: float | None,
               wrong_share: float = 0.0) -> ExperimentConfig:
    sets = [f"dataset.scenario={ROOT / 'configs/scenarios' / scene}.yaml",
            f"frontend.objects.wrong_candidate_share={wrong_share}", "dataset.stream=true",
            f"seed={seed}", f"name={scene}_s{seed}",
            f"sources.objects={str(closures).lower()}",
            f"sources.loop_closure={str(closures).lower()}"]
    if min_psr is not None:
        sets.append(f"frontend.objects.loop_closure.min_psr={min_psr}")
    return load_config(ExperimentConfig, HERE / "aliasing.yaml", sets)


def run(work: Path, scene: str, seed: int, closures: bool, min_psr: float | None = None,
        wrong_share: float = 0.0) -> Path:
    """The run's folder in WORK (made unless it is there: the study can be continued)."""
    out = work / (f"{scene}_s{seed}_{'closures' if closures else 'open'}"
                  + (f"_wrong{wrong_share:g}" if wrong_share else ""))
    if not (out / "metrics.json").is_file():
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        print(run_experiment(experiment(scene, seed, closures, min_psr, wrong_share), out),
              flush=True)
        print(f"  {out.name}: {time.perf_counter() - t0:.0f} s", flush=True)
    return out


def fit_min_psr(runs: list[Path]) -> tuple[float, list[str]]:
    """The smallest PSR above every wrong candidate that passes the pose check."""
    wrong, right = [], []
    for r in runs:
        c = read_candidates(r / "loop_candidates.csv")
        kf = c.of("keyframe")
        ok_pose = c.gate_d2[kf] <= CHI2_3_999
        bad = (c.truth_same[kf] == 0) | (c.truth_error_m[kf] > WRONG_POSE_M)
        wrong += list(c.verifier_score[kf][ok_pose & bad])
        right += list(c.verifier_score[kf][ok_pose & ~bad])
    top = max(wrong, default=0.0)
    threshold = float(np.floor(top) + 1.0)
    notes = [f"fit candidates passing the pose check: {len(right)} right (PSR "
             f"{_range(right)}), {len(wrong)} wrong (PSR {_range(wrong)})",
             f"min_psr = {threshold:g} (the smallest whole PSR above every wrong one)"]
    return threshold, notes


def _range(x: list[float]) -> str:
    return f"{min(x):.1f}-{max(x):.1f}" if x else "none"


def metric(run: Path, name: str) -> float:
    m = json.loads((run / "metrics.json").read_text())
    return float(m[name]["value"]) if name in m else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    fit_runs = [run(args.work, s, seed, True) for s, seed in FIT]
    min_psr, fit_notes = fit_min_psr(fit_runs)
    print("\n".join(fit_notes), flush=True)
    rows = []
    report_runs = []
    for scene, seed in REPORT:
        closed = run(args.work, scene, seed, True, min_psr)
        open_ = run(args.work, scene, seed, False)
        report_runs.append(closed)
        rows.append((scene, seed, open_, closed))
    # Robustness: 20 % of the detections get a wrong same-type map object among their gated
    # candidates before the joint test (wrong_candidate_share); the ATE against the clean run.
    robust = [(scene, seed, run(args.work, scene, seed, True, min_psr, ROBUST_SHARE))
              for scene, seed in REPORT]
    pr_dir = args.work / "pr"
    shutil.rmtree(pr_dir, ignore_errors=True)
    analyses = pr_to_folder(report_runs, pr_dir, WRONG_POSE_M)
    figures = HERE / "figures"
    shutil.rmtree(figures, ignore_errors=True)
    shutil.copytree(pr_dir / "plots", figures)
    shutil.copy(pr_dir / "summary.csv", HERE / "summary.csv")
    write_results(rows, analyses, robust, min_psr, fit_notes, args.work)


def write_results(rows, analyses, robust, min_psr, fit_notes, work: Path) -> None:
    load = machine_load()
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Loop closures: results (reduced study)", "",
        f"Regenerate: `python experiments/loop_closure/run_study.py --work {work}`", "",
        f"Generated {now} on {platform.node()} ({load['cpu_count']} cores, shared; load "
        f"average {load['load_average_1min']}); each run 4-8 min of wall time at that "
        "load. Method: the "
        "docstring of run_study.py. Every number below is from the real front-ends (the "
        "detector, the association, the registration) on rendered sonar frames.", "",
        "## Fit (objects_aliasing seed 11, objects_revisit seed 22; not reported)", "",
        *[f"- {n}" for n in fit_notes], "",
        f"## Report (objects_aliasing seed 4, objects_revisit seed 21; min_psr {min_psr:g})",
        "",
        "| scene | seed | ATE open m | ATE closures m | ATE max open m | ATE max closures m "
        "| closures accepted | accepted wrong | worst closure error m | closure precision | "
        "closure recall | object assoc. precision | event median ms | event max ms |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for (scene, seed, open_, closed), a in zip(rows, analyses, strict=True):
        kf, ob = a.curves.get("keyframe"), a.curves.get("object")
        err = a.closure_error_m[np.isfinite(a.closure_error_m)]
        lines.append(
            f"| {scene} | {seed} | {metric(open_, 'ate_rmse_m'):.4f} | "
            f"{metric(closed, 'ate_rmse_m'):.4f} | {metric(open_, 'ate_max_m'):.4f} | "
            f"{metric(closed, 'ate_max_m'):.4f} | {len(a.closures)} | "
            f"{kf.accepted_wrong if kf else 0} | {np.max(err) if len(err) else float('nan'):.3f} "
            f"| {_f(kf.operating_precision if kf else np.nan)} | "
            f"{_f(kf.operating_recall if kf else np.nan)} | "
            f"{_f(ob.operating_precision if ob else np.nan)} | "
            f"{np.median(a.event_ms) if len(a.event_ms) else float('nan'):.0f} | "
            f"{np.max(a.event_ms) if len(a.event_ms) else float('nan'):.0f} |")
    lines += ["", f"## Robustness: {ROBUST_SHARE:.0%} wrong candidates injected past the "
              "detector", "", "| scene | seed | ATE clean m | ATE injected m | change | "
              "injected pairs | accepted by the joint test | closures accepted | wrong |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (scene, seed, r), (_, _, _, closed) in zip(robust, rows, strict=True):
        a = run_pr(r, r.name, WRONG_POSE_M)
        clean, hit = metric(closed, "ate_rmse_m"), metric(r, "ate_rmse_m")
        injected = metric(r, "loop_closure_injected")
        let_in = metric(r, "loop_closure_injected_accepted")
        wrong = a.curves["keyframe"].accepted_wrong if "keyframe" in a.curves else 0
        lines.append(f"| {scene} | {seed} | {clean:.4f} | {hit:.4f} | "
                     f"{100 * (hit - clean) / clean:+.1f} % | {injected:.0f} | {let_in:.0f} | "
                     f"{len(a.closures)} | {wrong} |")
    lines += [
        "", "Recall is among the scored candidates (each keyframe of a revisit is one), so a "
        "revisit with some accepted keyframes counts its other keyframes as misses; the "
        "system takes one closure per pass (`hold_s`). A closure is wrong when it is another "
        f"place (`truth_same` 0) or its verified relative pose is more than {WRONG_POSE_M:g} m "
        "off the true one (`truth_error_m`, the translation); the worst closure error is "
        "over the accepted ones. ATE open: the same run without the objects and "
        "loop_closure sources.",
        "", "Figures (figures/, from `hullslam pr` of the report runs): PR curves "
        "(pr_keyframe.png, pr_object.png) with the thesis's 0.98 / 0.90 lines, the event "
        "times (event_times.png), each run's accepted closures (closures_*.png).", "",
        "The injection puts, for 20 % of the detections, a wrong same-type map object among "
        "the gated candidates without passing the gate (harsher than a detector's "
        "confusion): a lone association has no partner for the joint test, so some reach "
        "the landmark factors, held there by their Huber kernel.", "",
        "Not done here (reduced): the 1 km lawn-mower at 10 Hz with closures, the particle "
        "filter (issue 12), more seeds. `experiment()` in run_study.py builds each run from "
        "aliasing.yaml with `--set`-style changes (e.g. "
        "`frontend.objects.wrong_candidate_share=0.2`).",
    ]
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n")


def _f(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.3f}"


if __name__ == "__main__":
    sys.exit(main())
