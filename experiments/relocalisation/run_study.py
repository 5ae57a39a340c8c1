"""Relocalisation study (issue 12): the particle filter against iSAM2 from a coarse start and
after a kidnapping, with the real object detector against the a-priori map.

    python experiments/relocalisation/run_study.py --work /tmp/relocalisation

Scene: ``configs/scenarios/objects_relocalisation.yaml`` (a row of map objects, many alike,
along 60 m of the port flat side at 5.5 m depth; the robot drives 30 m towards the stern).
Coarse start (``pf.yaml``, ``isam2.yaml``): the back-ends are told the robot starts at
s = 145 m with 6 m 1-sigma along the lane (depth and heading known); the true start is moved
along the lane (``STARTS``). Kidnap (``KIDNAPS``): the start is known, and mid-mission the
robot is lifted and put down elsewhere along the lane (the scenario's ``events.kidnap``); the
sensors see nothing of the lift. Every run is streamed, sonar n_f 1 at the scene's 2 Hz,
wheels, IMU, depth, hull surface and the ``objects`` source (the filter gets every
sighting, ``sightings: all``, and associates them itself; iSAM2 the object stage's gated,
jointly consistent associations).

Nothing is fitted here: the filter, the detector and the association run with their shipped
defaults (fitted on other scenes: experiments/object_detection, backend_comparison); the
seeds below are the only ones run. The error is the online one (trajectory_online.tum: the
newest pose as the back-end held it right after each keyframe) against the truth, on the
chart; converged = below CONVERGED_M from then on. Writes RESULTS.md and
figures/relocalisation.png next to this file (``--out``: another report, its figure
figures/STEM.png beside it).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (experiments may plot; the library may not)
import numpy as np  # noqa: E402

from hullslam import HullSlamError  # noqa: E402
from hullslam.config.base import load_config  # noqa: E402
from hullslam.io.run import machine_load  # noqa: E402
from hullslam.pipeline import ExperimentConfig, run_experiment  # noqa: E402

HERE = Path(__file__).resolve().parent
GUESS_S_M = 145.0  # the coarse prior's mean (pf.yaml, isam2.yaml)
STARTS = (136.0, 141.0, 145.0, 149.0, 154.0)  # true starts along the 20 m lane, s m
SEEDS = (1, 2)
CONVERGED_M = 0.3
BACKENDS = ("pf", "isam2")


@dataclass(frozen=True)
class Case:
    """One run: back-end ("pf" or "isam2"), scenario seed, the true start s (m) and, for a
    kidnapping, its time (s) and shift along the lane (m)."""

    backend: str
    seed: int
    start_s_m: float
    kidnap_t_s: float | None = None
    kidnap_ds_m: float = 0.0

    @property
    def name(self) -> str:
        tail = (f"_kidnap{self.kidnap_t_s:g}s{self.kidnap_ds_m:+g}m"
                if self.kidnap_t_s is not None else "")
        return f"{self.backend}_s{self.seed}_start{self.start_s_m:g}{tail}"


def experiment(case: Case) -> ExperimentConfig:
    overrides = [f"mission.start.s_m={case.start_s_m}"]
    sets = [f"seed={case.seed}", f"name={case.name}"]
    if case.kidnap_t_s is not None:
        overrides += ["mission.length_m=40",
                      f"events.kidnap=[{{t_s: {case.kidnap_t_s:g}, ds_m: {case.kidnap_ds_m:g}}}]"]
        sets += ["dataset.start={}"]  # the start is known; the lift is the surprise
    sets.append("dataset.overrides=[" + ", ".join(f'"{o}"' for o in overrides) + "]")
    return load_config(ExperimentConfig, HERE / f"{case.backend}.yaml", sets)


def run(work: Path, case: Case) -> Path:
    """The run's folder in WORK (made unless it is there: the study can be continued). A run
    whose back-end raises leaves WORK/NAME.failed with the error's first line instead."""
    out = work / case.name
    failed = work / f"{case.name}.failed"
    if not (out / "metrics.json").is_file() and not failed.is_file():
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        try:
            print(run_experiment(experiment(case), out, base_dir=HERE), flush=True)
        except HullSlamError as exc:  # iSAM2 stopped (an indeterminate system): the outcome
            failed.write_text(" ".join(str(exc).split())[:300])
        print(f"  {out.name}: {time.perf_counter() - t0:.0f} s", flush=True)
    return out


def _tum(path: Path) -> np.ndarray:
    return np.loadtxt(path, comments="#").reshape(-1, 8)


@dataclass(frozen=True)
class Outcome:
    case: Case
    t_s: np.ndarray  # keyframe times
    travel_m: np.ndarray  # true distance driven since the start (the lift not counted)
    error_m: np.ndarray  # online chart error
    update_ms: float  # median back-end update
    first_map_match: str  # iSAM2: its first accepted a-priori association, true or false
    warnings: list[str]
    failure: str = ""  # the back-end's exception, when it raised
    commit: str = ""  # the code the run ran on (run.json)
    candidates: tuple[tuple[float, bool, bool], ...] = ()  # object stage: t, map object, accepted

    def associations_after(self, t_s: float) -> str:
        """What the object stage associated from t_s on: gated and accepted pairs with
        a-priori map objects, accepted ones with objects it mapped itself."""
        later = [c for c in self.candidates if c[0] >= t_s]
        gated = sum(c[1] for c in later)
        accepted = sum(c[1] and c[2] for c in later)
        own = sum(not c[1] and c[2] for c in later)
        return (f"after the lift {gated} detections gated with a-priori map objects "
                f"({accepted} accepted), {own} accepted with objects it mapped itself")

    def converged(self, after_t_s: float = 0.0) -> tuple[float, float] | None:
        """(time s, distance m) from ``after_t_s`` to the keyframe after which the error
        stays under CONVERGED_M; None if it never does (or the run failed)."""
        if self.failure:
            return None
        later = self.t_s >= after_t_s
        bad = np.flatnonzero(later & (self.error_m >= CONVERGED_M))
        k = int(np.flatnonzero(later)[0]) if bad.size == 0 else int(bad[-1]) + 1
        if k >= len(self.t_s):
            return None
        k0 = int(np.flatnonzero(later)[0])
        return (float(self.t_s[k] - self.t_s[k0]),
                float(self.travel_m[k] - self.travel_m[k0]))


def outcome(case: Case, folder: Path) -> Outcome:
    failed = folder.parent / f"{case.name}.failed"
    if failed.is_file():
        nan = np.array([np.nan])
        return Outcome(case, np.zeros(1), np.zeros(1), nan, math.nan, "", [],
                       failed.read_text())
    online, gt = _tum(folder / "trajectory_online.tum"), _tum(folder / "trajectory_gt.tum")
    err = np.hypot(*(online[:, 1:3] - gt[:, 1:3]).T)
    step = np.hypot(*np.diff(gt[:, 1:3], axis=0).T)
    if case.kidnap_t_s is not None:  # the lift is no travel
        step[np.abs(step) > 1.0] = 0.0
    travel = np.r_[0.0, np.cumsum(step)]
    metrics = json.loads((folder / "metrics.json").read_text())
    first, candidates = "", []
    with open(folder / "loop_candidates.csv") as f:
        for row in csv.DictReader(f):
            if row["kind"] != "object":
                continue
            apriori = not row["object_id"].startswith(("obj_", "sighting_"))
            candidates.append((float(row["t"]), apriori, row["accepted"] == "1"))
            if not first and apriori and row["accepted"] == "1":
                truth = {"1": "true", "0": "false"}.get(row["truth_same"], "?")
                first = f"{row['object_id']} at t {float(row['t']):.1f} s ({truth})"
    run_json = json.loads((folder / "run.json").read_text())
    warnings = run_json.get("backend_warnings", [])
    return Outcome(case, gt[:, 0], travel, err, metrics["backend_update_ms_median"]["value"],
                   first, [w if isinstance(w, str) else json.dumps(w) for w in warnings],
                   commit=str(run_json.get("git_commit") or ""), candidates=tuple(candidates))


def _relocalisation_warning(o: Outcome, warning: str) -> str:
    """A filter's relocalisation warning in short: what, at which keyframe and time."""
    key = int(re.search(r"keyframe (\d+)", warning).group(1))
    what = "lost" if "lost" in warning else "matched again"
    return f"{what} at keyframe {key} (t {o.t_s[key]:.1f} s)"


def _fmt(c: tuple[float, float] | None) -> tuple[str, str]:
    return ("never", "never") if c is None else (f"{c[0]:.1f}", f"{c[1]:.1f}")


def figure(outcomes: list[Outcome], path: Path) -> None:
    coarse = [o for o in outcomes if o.case.kidnap_t_s is None]
    kidnaps = [o for o in outcomes if o.case.kidnap_t_s is not None]
    fig, axes = plt.subplots(1, 2 if kidnaps else 1, figsize=(13 if kidnaps else 7, 4.5),
                             squeeze=False)
    colours = {"pf": "tab:blue", "isam2": "tab:red"}
    for ax, group, title in ((axes[0, 0], coarse, "coarse start (6 m along the lane)"),
                             *(((axes[0, 1], kidnaps, "kidnapped mid-mission"),)
                               if kidnaps else ())):
        for o in group:
            ax.semilogy(o.travel_m, np.maximum(o.error_m, 1e-3), color=colours[o.case.backend],
                        lw=1.0, alpha=0.7)
        for b, label in (("pf", "particle filter"), ("isam2", "iSAM2")):
            ax.plot([], [], color=colours[b], label=label)
        ax.axhline(CONVERGED_M, color="k", ls=":", lw=1, label=f"{CONVERGED_M} m")
        ax.set_xlabel("distance travelled (m)")
        ax.set_ylabel("online position error (m)")
        ax.set_title(title)
        ax.legend(loc="upper right")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _code(outcomes: list[Outcome]) -> str:
    """Which commits the runs ran on, each with the newest main commit it holds."""
    commits = sorted({o.commit for o in outcomes if o.commit})
    return ", ".join(f"{_git('rev-parse', '--short', c)} (main at "
                     f"{_git('rev-parse', '--short', _git('merge-base', c, 'main'))})"
                     for c in commits) or "unknown"


def _what_isam2_did(o: Outcome) -> str:
    """One phrase: how iSAM2's run went (a raise, converged, or where it stayed)."""
    if o.failure:
        return f"raised: {o.failure}"
    c = o.converged()
    if c is not None:
        return (f"converged: its first accepted map association {o.first_map_match}"
                if o.first_map_match else "converged")
    match = o.first_map_match or "none accepted"
    return (f"stayed {np.nanmedian(o.error_m):.1f} m off (median), never under "
            f"{CONVERGED_M} m; first accepted map association: {match}")


def results(outcomes: list[Outcome], command: str, elapsed_s: float, figure_path: str) -> str:
    load = machine_load()
    lines = [
        "# Relocalisation: particle filter vs iSAM2 (issue 12)", "",
        f"Regenerate: `{command}` (this run: {elapsed_s / 60:.0f} min for what was not yet "
        f"in WORK, at load {load['load_average_1min']} on {load['cpu_count']} CPUs; the runs "
        f"ran on commit {_code(outcomes)}, {datetime.date.today()}).", "",
        "Reduced study (README.md): the starts x seeds below. Seeds reported here only; the "
        "relocalise monitor and the map sigma were set on seed 1 (not reported). Real "
        "detector, real sonar odometry, the scene's a-priori map. Error: the online chart "
        "position error (trajectory_online.tum vs the truth); converged: under "
        f"{CONVERGED_M} m from then on; distance: the true path length driven until then. "
        "Median update: the back-end's add + extend per keyframe, at that load.", ""]
    coarse = [o for o in outcomes if o.case.kidnap_t_s is None]
    if coarse:
        lines += [
            f"## Coarse start: prior at s = {GUESS_S_M:g} m, 6 m 1-sigma along the lane", "",
            "| back-end | seed | true start s (m) | offset (m) | error at start (m) | "
            "converged after (s) | after (m) | final error (m) | median update (ms) | "
            "what it did (iSAM2) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for o in coarse:
            if o.failure:
                lines.append(f"| {o.case.backend} | {o.case.seed} | {o.case.start_s_m:g} | "
                             f"{o.case.start_s_m - GUESS_S_M:+g} | | never | never | | | "
                             f"{_what_isam2_did(o)} |")
                continue
            t, d = _fmt(o.converged())
            lines.append(
                f"| {o.case.backend} | {o.case.seed} | {o.case.start_s_m:g} | "
                f"{o.case.start_s_m - GUESS_S_M:+g} | {o.error_m[0]:.2f} | {t} | {d} | "
                f"{o.error_m[-1]:.2f} | {o.update_ms:.1f} | "
                f"{_what_isam2_did(o) if o.case.backend == 'isam2' else '-'} |")
        lines.append("")
        for b in BACKENDS:
            group = [o for o in coarse if o.case.backend == b]
            done = [c for c in (o.converged() for o in group) if c is not None]
            if group:
                worst = f", after at most {max(c[1] for c in done):.1f} m" if done else ""
                raised = sum(bool(o.failure) for o in group)
                lines.append(f"- {b}: {len(done)} of {len(group)} runs converged{worst}"
                             + (f"; {raised} raised" if raised else "") + ".")
        lines.append("")
    kidnaps = [o for o in outcomes if o.case.kidnap_t_s is not None]
    if kidnaps:
        lines += [
            "## Kidnapped robot: known start, lifted and put down elsewhere along the lane",
            "",
            "| back-end | seed | start s (m) | kidnap at (s) | shift (m) | error before (m) | "
            "error after the lift (m) | recovered after (s) | after (m) | final error (m) | "
            "warnings (filter), what it did (iSAM2) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for o in kidnaps:
            c = o.case
            if o.failure:
                lines.append(f"| {c.backend} | {c.seed} | {c.start_s_m:g} | {c.kidnap_t_s:g} | "
                             f"{c.kidnap_ds_m:+g} | raised: {o.failure} | | | | | |")
                continue
            before = o.error_m[o.t_s < c.kidnap_t_s]
            after = o.error_m[o.t_s >= c.kidnap_t_s]
            t, d = _fmt(o.converged(c.kidnap_t_s))
            warned = "; ".join(_relocalisation_warning(o, w) for w in o.warnings
                               if "relocalisation:" in w) or "-"
            if c.backend == "isam2":
                warned = f"{warned}; {o.associations_after(c.kidnap_t_s)}"
            lines.append(
                f"| {c.backend} | {c.seed} | {c.start_s_m:g} | {c.kidnap_t_s:g} | "
                f"{c.kidnap_ds_m:+g} | {before.max():.2f} | {after[0]:.2f} | {t} | {d} | "
                f"{o.error_m[-1]:.2f} | {warned} |")
        lines.append("")
    lines += [f"![error vs distance]({figure_path})", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="folder for the runs")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--starts", type=float, nargs="*", default=list(STARTS))
    ap.add_argument("--kidnap", type=float, nargs="*", default=[],
                    help="kidnappings as T_S DS_M pairs (start at s 145 m, 40 m lane)")
    ap.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    ap.add_argument("--isam2-seeds", type=int, nargs="+", default=None,
                    help="iSAM2 on these of the seeds only (default: all; it takes ~2x the "
                         "filter's time with the object stage)")
    ap.add_argument("--out", type=Path, default=HERE / "RESULTS.md")
    args = ap.parse_args()
    if len(args.kidnap) % 2:
        ap.error("--kidnap takes T_S DS_M pairs")
    t0 = time.perf_counter()
    isam2_seeds = set(args.seeds if args.isam2_seeds is None else args.isam2_seeds)
    runs = [(b, seed) for seed in args.seeds for b in args.backends
            if b != "isam2" or seed in isam2_seeds]
    cases = [Case(b, seed, s) for b, seed in runs for s in args.starts]
    cases += [Case(b, seed, GUESS_S_M, t, ds) for b, seed in runs
              for t, ds in zip(args.kidnap[::2], args.kidnap[1::2], strict=True)]
    args.work.mkdir(parents=True, exist_ok=True)
    outcomes = [outcome(c, run(args.work, c)) for c in cases]
    name = "relocalisation" if args.out.name == "RESULTS.md" else args.out.stem
    figure(outcomes, args.out.parent / "figures" / f"{name}.png")
    command = "python experiments/relocalisation/run_study.py " + " ".join(sys.argv[1:])
    args.out.write_text(results(outcomes, command, time.perf_counter() - t0,
                                f"figures/{name}.png"))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
