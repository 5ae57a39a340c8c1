"""Thesis experiments on simulated recordings: weld lines (Tables 7-3, 7-4, 7-5, wheel slip)
and rotation (Section 7-2, Table 7-6).

weld: simulates configs/scenarios/weld_line_ds{1..4}.yaml and wheel_slip.yaml, runs sonar
odometry with the `thesis` and `default` presets and with `default` taking its heading from the
gyro (n_f = 3). rotation: simulates turn_56deg.yaml and runs both presets on both rotation
centres (the sonar's polar images; the robot's centre of rotation, App. C-1-3) for several n_f.
The tables go to RESULTS.md next to this file, one section per experiment.

    python experiments/thesis_reproduction/reproduce.py --work /tmp/thesis_repro [--jobs 2]
        [--only weld|rotation]

Recordings and run folders that already exist in --work are reused, so a stopped run resumes.
With --only, the other experiments' sections of RESULTS.md are kept as they are.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hullslam.config import ScenarioConfig, load_config
from hullslam.config.frontend import SonarOdometryConfig
from hullslam.pipeline import FrontendConfig, run_odometry
from hullslam.sim.scenario import simulate_recording

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
DATASETS = (1, 2, 3, 4)
# Front-end variants: run-folder name -> SonarOdometryConfig fields. The thesis runs without
# our standstill detector (faithful); its waterline mask is off by the preset already.
VARIANTS = {"thesis": {"registration": "thesis", "standstill": False},
            "default": {"registration": "default"},
            "default_gyro": {"registration": "default", "rotation": "gyro"}}
# Ablations run on one recording each: dataset 4 without the waterline mask, the wheel-slip
# run without the standstill detector.
ABLATIONS = {"default_nomask": {"registration": "default", "waterline_mask": False},
             "default_nostill": {"registration": "default", "standstill": False}}
# Rotation experiment: each preset on the sonar's polar images and on the robot-centred ones.
ROTATION_VARIANTS = {"thesis": {"registration": "thesis", "standstill": False},
                     "thesis_cor": {"registration": "thesis", "standstill": False,
                                    "rotation_centre": "robot"},
                     "default_sonar": {"registration": "default", "rotation_centre": "sonar"},
                     "default": {"registration": "default"}}
ROTATION_NF = (2, 3, 4, 6)
ROTATION_SCENARIO = "turn_56deg"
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


def odometry(work: Path, ds: int | str, variant: str, n_f: int = 3) -> Path:
    """The run folder of one front-end variant (VARIANTS or ROTATION_VARIANTS) on ds."""
    rec = recording(work, ds)
    name = f"{variant}_ds{ds}" if isinstance(ds, int) else f"{variant}_{ds}"
    out = work / "runs" / (name if n_f == 3 else f"{name}_nf{n_f}")
    if not out.exists():
        fields = (ROTATION_VARIANTS if ds == ROTATION_SCENARIO
                  else VARIANTS | ABLATIONS)[variant]
        config = FrontendConfig(sonar_odometry=SonarOdometryConfig(n_f=n_f, **fields))
        run_odometry(rec, out, config)
    return out


def metrics(run: Path | None) -> dict[str, float | None]:
    """The metric values of a run folder; {} for a run that was not made (--quick)."""
    if run is None:
        return {}
    data = json.loads((run / "metrics.json").read_text())
    return {k: v["value"] for k, v in data.items()}


def fmt(value: float | None, digits: int = 2, unit: str = "") -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


# A table cell made of missing values only ("- m, - %", "- ms"): shown as a plain "-".
_EMPTY_CELL = re.compile(r"^ *-( [a-z%]+)?(, -( [a-z%]+)?)? *$")


def tidy_row(line: str) -> str:
    """A markdown table row with its all-missing cells reduced to "-"."""
    if not line.startswith("|"):
        return line
    return "|".join(" - " if _EMPTY_CELL.match(c) and c.strip() else c
                    for c in line.split("|"))


def true_heading_change_deg(run: Path) -> float:
    """Heading change from the first to the last ground-truth pose of a run, deg."""
    import numpy as np

    q = np.loadtxt(run / "trajectory_gt.tum")[:, 4:8]  # qx qy qz qw
    yaw = np.unwrap(np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]),
                               1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    return float(np.rad2deg(yaw[-1] - yaw[0]))


def midway_distance(run: Path | None) -> float | None:
    """Estimated distance when the true distance passes the 15.0 m marker."""
    import numpy as np

    if run is None:
        return None
    est = np.loadtxt(run / "trajectory_est.tum")[:, 1:4]
    gt = np.loadtxt(run / "trajectory_gt.tum")[:, 1:4]
    d_gt = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(gt, axis=0), axis=1))])
    d_est = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(est, axis=0), axis=1))])
    k = int(np.searchsorted(d_gt, 15.0))
    return float(d_est[k]) if k < len(d_est) else None


EXPERIMENTS = ("weld", "rotation")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="folder for recordings/runs")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--only", choices=EXPERIMENTS, help="run one experiment only")
    parser.add_argument("--quick", action="store_true",
                        help="no `thesis` runs on the weld-line and wheel-slip recordings, and "
                             "the rotation experiment's `thesis` runs at n_f = 3 only (the "
                             "thesis preset takes ~0.3 s per registration on an idle core)")
    args = parser.parse_args()
    chosen = EXPERIMENTS if args.only is None else (args.only,)
    jobs: list[tuple[int | str, str, int]] = []
    sources: list[int | str] = []
    if "weld" in chosen:
        weld = [v for v in VARIANTS if not (args.quick and v == "thesis")]
        jobs += [(ds, variant, 3) for ds in DATASETS for variant in weld]
        jobs += [("wheel_slip", variant, 3) for variant in ("thesis", "default") if variant in weld]
        jobs += [(4, "default_nomask", 3), ("wheel_slip", "default_nostill", 3)]
        sources += [*DATASETS, "wheel_slip"]
    if "rotation" in chosen:
        jobs += [(ROTATION_SCENARIO, v, n) for n in ROTATION_NF for v in ROTATION_VARIANTS
                 if not (args.quick and v.startswith("thesis") and n != 3)]
        sources.append(ROTATION_SCENARIO)
    with ProcessPoolExecutor(args.jobs) as pool:
        list(pool.map(recording, [args.work] * len(sources), sources))  # simulate once each
        runs = dict(zip(jobs, pool.map(odometry, [args.work] * len(jobs),
                                       *zip(*jobs, strict=True)), strict=True))
    sections = {}
    if "weld" in chosen:
        sections["weld"] = weld_section({(ds, v): run for (ds, v, _), run in runs.items()
                                         if ds != ROTATION_SCENARIO})
    if "rotation" in chosen:
        sections["rotation"] = rotation_section(
            {(v, n): run for (ds, v, n), run in runs.items() if ds == ROTATION_SCENARIO})
    if args.quick:
        for lines in sections.values():
            lines += ["", "Regenerated with `--quick`: the `thesis` runs marked \"-\" were not "
                      "made; run without `--quick` for them."]
    write_results({name: [tidy_row(x) for x in lines] for name, lines in sections.items()})


HEADER = ["# Thesis reproduction (simulated)", "",
          "Regenerate: `python experiments/thesis_reproduction/reproduce.py "
          "--work /tmp/thesis_repro --jobs 2` (about 40 min on 2 idle cores); one experiment: "
          "add `--only weld` or `--only rotation`.", "",
          "What the numbers say, and what they do not, is discussed in README.md."]


def write_results(sections: dict[str, list[str]]) -> None:
    """RESULTS.md with the given sections replaced (or added), every other section kept,
    also those other scripts write (parameter_study.py's ``parameters``)."""
    path = HERE / "RESULTS.md"
    old = path.read_text() if path.exists() else ""
    blocks = {m.group(1): m.group(2)
              for m in re.finditer(r"<!-- (\w+) -->\n(.*?)<!-- /\1 -->\n", old, re.S)}
    for name in EXPERIMENTS:
        if name in sections:
            blocks[name] = "\n".join(sections[name]) + "\n"
    text = "\n".join(HEADER) + "\n"
    for name, body in blocks.items():
        text += f"\n<!-- {name} -->\n{body}<!-- /{name} -->\n"
    path.write_text(text)


def weld_section(runs: dict[tuple[int | str, str], Path]) -> list[str]:
    lines = ["## Weld-line datasets 1-4", "",
             "Simulated recordings of `configs/scenarios/weld_line_ds{1..4}.yaml` (30.0 m from "
             "weld line to weld line, marker at 15.0 m, depths 9.2 / 12.2 / 12.4 / 6.5 m); sonar "
             "odometry with n_f = 3. Error build-up is thesis eq. 4-1 (position error per metre "
             "travelled); wheels are the thesis's min of the three encoders (eq. 7-1).", "",
             "### Table 7-3: estimated distance and error build-up", "",
             "| dataset | marker | thesis VO | thesis wheels | ours `thesis` | ours `default` | "
             "ours `default` + gyro heading | ours wheels |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for ds in DATASETS:
        m = {p: metrics(runs.get((ds, p))) for p in VARIANTS}
        th = THESIS_73[ds]
        mids = {p: midway_distance(runs.get((ds, p))) for p in VARIANTS}
        cells_mid = [f"{fmt(mids[p])} m, {fmt(m[p].get('ebu_midway_pct'), 1)} %" for p in VARIANTS]
        cells_fin = [f"{fmt(m[p].get('distance_est_m'))} m, {fmt(m[p].get('ebu_final_pct'), 1)} %"
                     for p in VARIANTS]
        wheel = m["default"]
        lines.append(f"| {ds} | midway | {th[0]} | {th[2]} | {' | '.join(cells_mid)} | - |")
        lines.append(f"| {ds} | final | {th[1]} | {th[3]} | {' | '.join(cells_fin)} | "
                     f"{fmt(wheel.get('wheel_distance_m'))} m, "
                     f"{fmt(wheel.get('wheel_distance_error_pct'), 1)} % |")
    lines += ["", "Our wheel error is the distance error (|d_wheels - d_true| / d_true): the "
              "simulated encoders only see noise and quantisation here, no slip, as on the "
              "thesis's Pioneering Spirit runs.", "",
              "### Table 7-4: precision (share of registrations with PSR >= threshold)", "",
              "| dataset | thesis | ours `thesis` (PSR >= 40) | ours `default` (PSR >= 12) |",
              "| --- | --- | --- | --- |"]
    for ds in DATASETS:
        m = {p: metrics(runs.get((ds, p))) for p in VARIANTS}
        lines.append(f"| {ds} | {THESIS_74[ds]} | "
                     f"{fmt(m['thesis'].get('precision_psr_pct'), 1)} % | "
                     f"{fmt(m['default'].get('precision_psr_pct'), 1)} % |")
    lines += ["", "### Trajectory accuracy: ATE RMSE and final heading error", "",
              "| dataset | " + " | ".join(f"`{v}` ATE, heading" for v in VARIANTS) + " |",
              "| --- |" + " --- |" * len(VARIANTS)]
    for ds in DATASETS:
        m = {p: metrics(runs.get((ds, p))) for p in VARIANTS}
        lines.append(f"| {ds} | " + " | ".join(
            f"{fmt(m[v].get('ate_rmse_m'), 3)} m, {fmt(m[v].get('heading_error_final_deg'), 2)} deg"
            for v in VARIANTS) + " |")
    lines += ["", "### Table 7-5: time per registration (dataset 1, one registration = rotation "
              "+ translation)", "", "| | thesis (MATLAB, i7-3630QM) | ours `thesis` | ours "
              "`default` |", "| --- | --- | --- | --- |"]
    m = {p: metrics(runs.get((1, p))) for p in VARIANTS}
    for stat in ("median", "p95", "max"):
        key = f"registration_time_{stat}"
        lines.append(f"| {stat} | {'2397 ms (mean)' if stat == 'median' else '-'} | "
                     f"{fmt(m['thesis'].get(key), 0)} ms | {fmt(m['default'].get(key), 0)} ms |")
    lines += ["", "Times are per registration on one core of this 2-core machine, Cartesian fan "
              "1024 px wide, sonar 256 beams x 512 bins (the thesis: 768 x 1666 native)."]
    lines += ["", "### Waterline (dataset 4, thesis Fig. 7-5)", "",
              "At 6.5 m depth the beams on the waterline side meet the water surface from about "
              "7 m range on; its reflections and wave reverberation move with the sonar and the "
              "waves, not with the hull. `default` masks the bins that can see the surface, "
              "predicted from the depth sensor and the accelerometer's up direction "
              "(`waterline_mask`, 0.5 m margin).", "",
              "| `default` | masked bins | precision | distance | error build-up midway, final | "
              "heading error | ATE RMSE |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for label, variant in (("without the mask", "default_nomask"), ("with the mask", "default")):
        m = metrics(runs.get((4, variant)))
        lines.append(f"| {label} | {fmt(m.get('waterline_masked_pct'), 1)} % | "
                     f"{fmt(m.get('precision_psr_pct'), 1)} % | {fmt(m.get('distance_est_m'))} m | "
                     f"{fmt(m.get('ebu_midway_pct'), 1)} %, {fmt(m.get('ebu_final_pct'), 1)} % | "
                     f"{fmt(m.get('heading_error_final_deg'), 2)} deg | "
                     f"{fmt(m.get('ate_rmse_m'), 3)} m |")
    lines += ["", "### Wheel slip (thesis Table 7-7, Fig. 7-11, 7-12)", "",
              "`configs/scenarios/wheel_slip.yaml`: 6.5 m along the flat side; from 48 s the "
              "robot moves at 15 % of its wheel speed. `default` detects standstill (wheels, "
              "gyro and sonar shift all at rest) and then emits zero motion.", "",
              "| | true distance | wheels (min of three) | ours `thesis` | ours `default` "
              "without standstill | ours `default` |",
              "| --- | --- | --- | --- | --- | --- |"]
    slip = ("thesis", "default_nostill", "default")
    m = {v: metrics(runs.get(("wheel_slip", v))) for v in slip}
    lines.append(f"| distance | {fmt(m['default'].get('distance_true_m'))} m | "
                 f"{fmt(m['default'].get('wheel_distance_m'))} m | "
                 + " | ".join(f"{fmt(m[v].get('distance_est_m'))} m" for v in slip) + " |")
    lines.append("| error build-up | | | "
                 + " | ".join(f"{fmt(m[v].get('ebu_final_pct'), 1)} %" for v in slip) + " |")
    lines.append("| standstill pairs | | | "
                 + " | ".join(f"{fmt(m[v].get('standstill_pairs'), 0)}" for v in slip) + " |")
    lines += ["", "### Figures", ""]
    figures = HERE / "figures"
    figures.mkdir(exist_ok=True)
    for ds, variant, plot in ((1, "default", "velocity"), (1, "default_gyro", "error"),
                              (1, "thesis", "error"), (4, "default", "trajectory"),
                              ("wheel_slip", "default", "velocity")):
        name = f"{'ds' if isinstance(ds, int) else ''}{ds}_{variant}_{plot}.png"
        if (ds, variant) not in runs:
            continue
        shutil.copyfile(runs[(ds, variant)] / "plots" / f"{plot}.png", figures / name)
        lines.append(f"![dataset {ds}, {variant}: {plot}](figures/{name})")
    return lines


def rotation_section(runs: dict[tuple[str, int], Path]) -> list[str]:
    """Thesis Section 7-2: yaw error build-up vs n_f, sonar- vs robot-centred polar images."""
    turn = true_heading_change_deg(runs[("default", 3)])
    lines = ["## Rotation (thesis Section 7-2, Table 7-6, Fig. 7-9, 7-10)", "",
             f"`configs/scenarios/{ROTATION_SCENARIO}.yaml`: a turn of 56.4 deg on the port "
             "flat side (lead-in 1.5 m, arc of radius 2.5 m, lead-out 1.5 m, 0.1 m/s). Yaw error "
             "build-up: |final heading error| / true heading change (the thesis's measure). "
             "\"sonar centre\": rotation from the sonar's own polar images (as the thesis "
             "ran it, Fig. 7-9); \"robot centre\": polar images recomputed about the robot's "
             "centre of rotation (App. C-1-3, Fig. 7-10; 16 s per registration in the thesis, "
             "a cached remap here).", ""]
    lines += [f"True heading change: {turn:.1f} deg.", ""]
    cols = [("thesis", "ours `thesis`, sonar centre"),
            ("thesis_cor", "ours `thesis`, robot centre"),
            ("default_sonar", "ours `default`, sonar centre"),
            ("default", "ours `default`, robot centre")]
    thesis = {3: ("34.0 %", "9.0 %"), 4: ("-", "1.7 %")}
    lines += ["| n_f | thesis, sonar centre | thesis, robot centre | "
              + " | ".join(c for _, c in cols) + " |",
              "| --- |" + " --- |" * (2 + len(cols))]
    for n in ROTATION_NF:
        th = thesis.get(n, ("-", "-"))
        cells = [f"{fmt(metrics(runs.get((v, n))).get('heading_ebu_pct'), 1)} %" for v, _ in cols]
        lines.append(f"| {n} | {th[0]} | {th[1]} | " + " | ".join(cells) + " |")
    lines += ["", "Final heading error (deg, estimate - truth) and time per registration "
              "(median, ms) at n_f = 3:", "", "| | " + " | ".join(c for _, c in cols) + " |",
              "| --- |" + " --- |" * len(cols)]
    m3 = {v: metrics(runs.get((v, 3))) for v, _ in cols}
    lines.append("| heading error | " + " | ".join(
        f"{fmt(m3[v].get('heading_error_final_deg'), 2)} deg" for v, _ in cols) + " |")
    lines.append("| time per registration | " + " | ".join(
        f"{fmt(m3[v].get('registration_time_median'), 0)} ms" for v, _ in cols) + " |")
    return lines


if __name__ == "__main__":
    main()
