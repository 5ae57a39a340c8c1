"""Thesis weld-line experiment (Tables 7-3, 7-4, 7-5) on the simulated datasets 1-4.

Simulates configs/scenarios/weld_line_ds{1..4}.yaml, runs sonar odometry with the `thesis` and
`default` presets and with `default` taking its heading from the gyro (n_f = 3), and writes the
tables to RESULTS.md next to this file.

    python experiments/thesis_reproduction/reproduce.py --work /tmp/thesis_repro [--jobs 2]

Recordings and run folders that already exist in --work are reused, so a stopped run resumes.
"""

from __future__ import annotations

import argparse
import json
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hullslam.config import ScenarioConfig, load_config
from hullslam.config.frontend import FrontendConfig, SonarOdometryConfig
from hullslam.pipeline import run_odometry
from hullslam.sim.scenario import simulate_recording

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
DATASETS = (1, 2, 3, 4)
# Front-end variants: run-folder name -> SonarOdometryConfig fields.
VARIANTS = {"thesis": {"preset": "thesis"}, "default": {"preset": "default"},
            "default_gyro": {"preset": "default", "rotation": "gyro"}}
# Thesis Table 7-3 (visual odometry and wheel encoders) and Table 7-4 (precision).
THESIS_73 = {1: ("14.42 m, 3.8 %", "29.21 m, 2.6 %", "15.90 m, 6.0 %", "32.39 m, 8.0 %"),
             2: ("-", "30.33 m, 1.1 %", "-", "31.45 m, 4.8 %"),
             3: ("14.80 m, 1.3 %", "30.29 m, 1.0 %", "15.50 m, 3.3 %", "31.63 m, 5.4 %"),
             4: ("14.48 m, 3.5 %", "28.17 m, 6.1 %", "16.15 m, 7.7 %", "31.72 m, 5.7 %")}
THESIS_74 = {1: "100 %", 2: "100 %", 3: "99.8 %", 4: "86.7 %"}


def recording(work: Path, ds: int | str) -> Path:
    """The simulated recording of weld-line dataset ds (1-4) or of the scenario named ds."""
    name = f"weld_line_ds{ds}" if isinstance(ds, int) else ds
    out = work / "rec" / (f"ds{ds}" if isinstance(ds, int) else ds)
    if not out.exists():
        config = load_config(ScenarioConfig, ROOT / "configs" / "scenarios" / f"{name}.yaml")
        simulate_recording(config, out)
    return out


def odometry(work: Path, ds: int | str, variant: str) -> Path:
    rec = recording(work, ds)
    out = work / "runs" / (f"{variant}_ds{ds}" if isinstance(ds, int) else f"{variant}_{ds}")
    if not out.exists():
        config = FrontendConfig(sonar_odometry=SonarOdometryConfig(n_f=3, **VARIANTS[variant]))
        run_odometry(rec, out, config)
    return out


def metrics(run: Path) -> dict[str, float | None]:
    data = json.loads((run / "metrics.json").read_text())
    return {k: v["value"] for k, v in data.items()}


def fmt(value: float | None, digits: int = 2, unit: str = "") -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def midway_distance(run: Path) -> float | None:
    """Estimated distance when the true distance passes the 15.0 m marker."""
    import numpy as np

    est = np.loadtxt(run / "trajectory_est.tum")[:, 1:4]
    gt = np.loadtxt(run / "trajectory_gt.tum")[:, 1:4]
    d_gt = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(gt, axis=0), axis=1))])
    d_est = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(est, axis=0), axis=1))])
    k = int(np.searchsorted(d_gt, 15.0))
    return float(d_est[k]) if k < len(d_est) else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="folder for recordings/runs")
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    jobs = [(ds, variant) for ds in DATASETS for variant in VARIANTS]
    jobs += [("wheel_slip", variant) for variant in ("thesis", "default")]
    with ProcessPoolExecutor(args.jobs) as pool:
        sources = [*DATASETS, "wheel_slip"]
        list(pool.map(recording, [args.work] * len(sources), sources))  # simulate once each
        runs = dict(zip(jobs, pool.map(odometry, [args.work] * len(jobs),
                                       *zip(*jobs, strict=True)), strict=True))
    write_results(runs)


def write_results(runs: dict[tuple[int, str], Path]) -> None:
    lines = ["# Thesis reproduction: weld-line datasets 1-4 (simulated)", "",
             "Regenerate: `python experiments/thesis_reproduction/reproduce.py "
             "--work /tmp/thesis_repro --jobs 2` (about 25 min on 2 cores).", "",
             "What the numbers say, and what they do not, is discussed in README.md.", "",
             "Simulated recordings of `configs/scenarios/weld_line_ds{1..4}.yaml` (30.0 m from "
             "weld line to weld line, marker at 15.0 m, depths 9.2 / 12.2 / 12.4 / 6.5 m); sonar "
             "odometry with n_f = 3. Error build-up is thesis eq. 4-1 (position error per metre "
             "travelled); wheels are the thesis's min of the three encoders (eq. 7-1).", "",
             "## Table 7-3: estimated distance and error build-up", "",
             "| dataset | marker | thesis VO | thesis wheels | ours `thesis` | ours `default` | "
             "ours `default` + gyro heading | ours wheels |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for ds in DATASETS:
        m = {p: metrics(runs[(ds, p)]) for p in VARIANTS}
        th = THESIS_73[ds]
        mids = {p: midway_distance(runs[(ds, p)]) for p in VARIANTS}
        cells_mid = [f"{fmt(mids[p])} m, {fmt(m[p].get('ebu_midway_pct'), 1)} %" for p in VARIANTS]
        cells_fin = [f"{fmt(m[p]['distance_est_m'])} m, {fmt(m[p].get('ebu_final_pct'), 1)} %"
                     for p in VARIANTS]
        wheel = m["default"]
        lines.append(f"| {ds} | midway | {th[0]} | {th[2]} | {' | '.join(cells_mid)} | - |")
        lines.append(f"| {ds} | final | {th[1]} | {th[3]} | {' | '.join(cells_fin)} | "
                     f"{fmt(wheel.get('wheel_distance_m'))} m, "
                     f"{fmt(wheel.get('wheel_distance_error_pct'), 1)} % |")
    lines += ["", "Our wheel error is the distance error (|d_wheels - d_true| / d_true): the "
              "simulated encoders only see noise and quantisation here, no slip, as on the "
              "thesis's Pioneering Spirit runs.", "",
              "## Table 7-4: precision (share of registrations with PSR >= threshold)", "",
              "| dataset | thesis | ours `thesis` (PSR >= 40) | ours `default` (PSR >= 12) |",
              "| --- | --- | --- | --- |"]
    for ds in DATASETS:
        m = {p: metrics(runs[(ds, p)]) for p in VARIANTS}
        lines.append(f"| {ds} | {THESIS_74[ds]} | {fmt(m['thesis']['precision_psr_pct'], 1)} % | "
                     f"{fmt(m['default']['precision_psr_pct'], 1)} % |")
    lines += ["", "## Trajectory accuracy: ATE RMSE and final heading error", "",
              "| dataset | " + " | ".join(f"`{v}` ATE, heading" for v in VARIANTS) + " |",
              "| --- |" + " --- |" * len(VARIANTS)]
    for ds in DATASETS:
        m = {p: metrics(runs[(ds, p)]) for p in VARIANTS}
        lines.append(f"| {ds} | " + " | ".join(
            f"{fmt(m[v].get('ate_rmse_m'), 3)} m, {fmt(m[v].get('heading_error_final_deg'), 2)} deg"
            for v in VARIANTS) + " |")
    lines += ["", "## Table 7-5: time per registration (dataset 1, one registration = rotation "
              "+ translation)", "", "| | thesis (MATLAB, i7-3630QM) | ours `thesis` | ours "
              "`default` |", "| --- | --- | --- | --- |"]
    m = {p: metrics(runs[(1, p)]) for p in VARIANTS}
    for stat in ("median", "p95", "max"):
        key = f"registration_time_{stat}"
        lines.append(f"| {stat} | {'2397 ms (mean)' if stat == 'median' else '-'} | "
                     f"{fmt(m['thesis'].get(key), 0)} ms | {fmt(m['default'].get(key), 0)} ms |")
    lines += ["", "Times are per registration on one core of this 2-core machine, Cartesian fan "
              "1024 px wide, sonar 256 beams x 512 bins (the thesis: 768 x 1666 native)."]
    lines += ["", "## Wheel slip (thesis Table 7-7, Fig. 7-11, 7-12)", "",
              "`configs/scenarios/wheel_slip.yaml`: 6.5 m along the flat side; from 48 s the "
              "robot moves at 15 % of its wheel speed.", "",
              "| | true distance | wheels (min of three) | ours `thesis` | ours `default` |",
              "| --- | --- | --- | --- | --- |"]
    m = {v: metrics(runs[("wheel_slip", v)]) for v in ("thesis", "default")}
    lines.append(f"| distance | {fmt(m['default'].get('distance_true_m'))} m | "
                 f"{fmt(m['default'].get('wheel_distance_m'))} m | "
                 f"{fmt(m['thesis']['distance_est_m'])} m | "
                 f"{fmt(m['default']['distance_est_m'])} m |")
    lines.append(f"| error build-up | | | {fmt(m['thesis'].get('ebu_final_pct'), 1)} % | "
                 f"{fmt(m['default'].get('ebu_final_pct'), 1)} % |")
    lines += ["", "## Figures", ""]
    figures = HERE / "figures"
    figures.mkdir(exist_ok=True)
    for ds, variant, plot in ((1, "default", "velocity"), (1, "default_gyro", "error"),
                              (1, "thesis", "error"), (4, "default", "trajectory"),
                              ("wheel_slip", "default", "velocity")):
        name = f"{'ds' if isinstance(ds, int) else ''}{ds}_{variant}_{plot}.png"
        shutil.copyfile(runs[(ds, variant)] / "plots" / f"{plot}.png", figures / name)
        lines.append(f"![dataset {ds}, {variant}: {plot}](figures/{name})")
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
