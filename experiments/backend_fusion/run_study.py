"""Back-end fusion study (issue 4): each source alone and fused, against the current system.

Simulates every dataset ONCE into WORK/rec/NAME (``hullslam simulate``), runs every
configuration of the table on it (``hullslam run`` with a ``dataset.recording`` override) into
WORK/runs/NAME/CONFIG, and writes RESULTS.md and figures/ next to this file from the run
folders (the analysis never re-runs SLAM).

    python experiments/backend_fusion/run_study.py --work /tmp/backend_fusion [--jobs 1]
        [--rerun isam2] [--datasets ds1 ds2 ...]

Recordings and runs that exist in --work are reused (a stopped study resumes); ``--rerun
PREFIX`` runs the configurations whose name starts with PREFIX again (e.g. after a back-end
change). Every run is ``OMP_NUM_THREADS=1 nice -n 10 hullslam --quiet run ...``; the exact
command of each is in WORK/runs/NAME/CONFIG.cmd and in RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from hullslam.config.schema import RobotConfig, SensorsConfig  # noqa: E402
from hullslam.evaluation.metrics import path_length  # noqa: E402
from hullslam.hull.surface import Hull  # noqa: E402
from hullslam.trajectory import Trajectory, read_tum  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
HULLSLAM = Path(sys.executable).parent / "hullslam"
SOURCES = ("sonar", "wheels", "imu", "depth", "hull_surface")


@dataclass(frozen=True)
class Dataset:
    """A scenario simulated once; ``sim_sets``: ``hullslam simulate --set`` overrides;
    ``run_sets``: ``hullslam run --set`` overrides every configuration gets on it."""

    scenario: str
    label: str
    sim_sets: tuple[str, ...] = ()
    run_sets: tuple[str, ...] = ()
    weld_line: bool = False


# Cost (measured, see README.md): sonar odometry 0.05-0.15 s per registered pair, rendering
# ~0.1 s per frame on this loaded machine, so the sonar is simulated only at the frames that
# are registered. Weld lines: 1.25 Hz registered frame to frame (n_f = 1, 0.8 s and 0.11 m
# between frames, as n_f = 8 at 10 Hz; the thesis study uses n_f = 3 at 10 Hz), ~270 keyframes
# with sonar, ~130 without (the 0.25 m keyframe policy among the frame times). The 1 km
# mission: 0.2 Hz, frame to frame (1 m between frames), 1100 frames instead of 55k and ~1100
# keyframes with or without sonar.
DATASETS = {
    **{f"ds{d}": Dataset(f"weld_line_ds{d}", f"weld line {d}", ("sonar.rate_hz=1.25",),
                         ("frontend.sonar_odometry.n_f=1",), weld_line=True)
       for d in (1, 2, 3, 4)},
    "lawnmower": Dataset("lawnmower_1km", "lawn-mower 1 km", ("sonar.rate_hz=0.2",),
                         ("frontend.sonar_odometry.n_f=1",)),
    "heading_side": Dataset("heading_side", "heading, vertical side"),
    "heading_bottom": Dataset("heading_bottom", "heading, flat bottom"),
}


def only(*on: str) -> tuple[str, ...]:
    """--set switches for iSAM2 with exactly the sources ``on`` (the start prior always)."""
    return tuple(f"sources.{s}={'true' if s in on else 'false'}" for s in SOURCES)


# Table rows: name -> (experiment YAML in configs/experiments, --set overrides).
CONFIGS: dict[str, tuple[str, tuple[str, ...]]] = {
    "dead_reckoning": ("fusion_dead_reckoning", ()),
    "odometry_only_wheels": ("fusion_odometry_only", ()),
    "odometry_only_sonar": ("fusion_odometry_only", ("backend.source=sonar", "sources.sonar=true",
                                                     "sources.wheels=false")),
    "isam2_wheels": ("fusion_isam2", only("wheels")),
    "isam2_sonar": ("fusion_isam2", only("sonar")),
    "isam2_wheels_imu": ("fusion_isam2", only("wheels", "imu")),
    "isam2_sonar_imu": ("fusion_isam2", only("sonar", "imu")),
    "isam2_sonar_wheels_imu": ("fusion_isam2", only("sonar", "wheels", "imu")),
    "isam2_sonar_wheels_imu_depth": ("fusion_isam2", only("sonar", "wheels", "imu", "depth")),
    "isam2_all": ("fusion_isam2", only(*SOURCES)),
    "isam2_wheels_imu_depth_hull": ("fusion_isam2", only("wheels", "imu", "depth",
                                                         "hull_surface")),
    "isam2_wheels_imu_no_gravity": ("fusion_isam2", (*only("wheels", "imu"),
                                                     "backend.imu.gravity=false")),
}
# The same rows without the wheel-scale (creep) state: the back-end before issue 4's scale
# state, wheel creep as white noise (6 % per metre); before/after in one table.
NO_SCALE = ("backend.wheel_scale.estimate=false",)
CONFIGS |= {f"{c}_no_scale": (CONFIGS[c][0], (*CONFIGS[c][1], *NO_SCALE))
            for c in ("isam2_wheels_imu", "isam2_sonar_wheels_imu", "isam2_all")}
TABLE_CONFIGS = tuple(c for c in CONFIGS if c != "isam2_wheels_imu_no_gravity")
# The 1 km mission has ~1100 keyframes: the baselines and the fusion rows only (with the
# hull-surface prior one iSAM2 run took 11 min on the loaded machine, against 36 s of
# back-end for wheels + IMU).
LAWNMOWER_CONFIGS = ("dead_reckoning", "odometry_only_wheels", "odometry_only_sonar",
                     "isam2_wheels_imu", "isam2_sonar_wheels_imu", "isam2_all",
                     "isam2_wheels_imu_no_scale", "isam2_sonar_wheels_imu_no_scale",
                     "isam2_all_no_scale")
HEADING_CONFIGS = ("dead_reckoning", "odometry_only_wheels", "isam2_wheels_imu_no_gravity",
                   "isam2_wheels_imu", "isam2_wheels_imu_depth_hull", "isam2_wheels_imu_no_scale")
PLAN = {**{d: TABLE_CONFIGS for d in ("ds1", "ds2", "ds3", "ds4")},
        "lawnmower": LAWNMOWER_CONFIGS,
        "heading_side": HEADING_CONFIGS, "heading_bottom": HEADING_CONFIGS}


def env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1"}


def recording(work: Path, name: str) -> Path:
    """Simulate dataset ``name`` into WORK/rec/NAME unless it is there."""
    ds = DATASETS[name]
    out = work / "rec" / name
    if not (out / "frames.csv").exists():
        cmd = ["nice", "-n", "10", str(HULLSLAM), "--quiet", "simulate",
               str(ROOT / "configs" / "scenarios" / f"{ds.scenario}.yaml"), "--out", str(out)]
        cmd += [a for s in ds.sim_sets for a in ("--set", s)]
        subprocess.run(cmd, check=True, env=env())
        (work / "rec" / f"{name}.cmd").write_text(shlex.join(cmd[3:]) + "\n")
    return out


def depth_lever(rec: Path) -> str:
    """The depth sensor's lever arm of the simulated robot, as a --set.

    The pipeline reads no robot calibration from a recording: it uses the schema defaults for
    the robot geometry and encoder noise, and the body origin for the depth lever arm. So the
    scenario (truth/scenario.yaml) must use the default robot and sensors, and its lever arm
    is passed explicitly.
    """
    scenario = yaml.safe_load((rec / "truth" / "scenario.yaml").read_text())
    for section, default in (("robot", RobotConfig()), ("sensors", SensorsConfig())):
        if scenario[section] != default.model_dump(mode="json"):
            raise SystemExit(f"{rec / 'truth' / 'scenario.yaml'}: its {section} differs from the "
                             "schema defaults, which `hullslam run` assumes for a recording")
    d = scenario["sensors"]["depth"]
    return f"sources.depth_lever_m=[{d['lever_x_m']},{d['lever_y_m']},{d['lever_z_m']}]"


def run_command(work: Path, name: str, config: str) -> list[str]:
    rec = work / "rec" / name
    yaml_name, sets = CONFIGS[config]
    out = work / "runs" / name / config
    cmd = ["nice", "-n", "10", str(HULLSLAM), "--quiet", "run",
           str(ROOT / "configs" / "experiments" / f"{yaml_name}.yaml"), "--out", str(out)]
    sets = ("dataset.scenario=null", f"dataset.recording={rec}", depth_lever(rec),
            *DATASETS[name].run_sets, *sets)
    return cmd + [a for s in sets for a in ("--set", s)]


def run(work: Path, name: str, config: str, rerun: tuple[str, ...]) -> Path | None:
    """Run one row into WORK/runs/NAME/CONFIG (reused when done); None when it failed (its
    output is in WORK/runs/NAME/CONFIG.log and a later call runs it again)."""
    out = work / "runs" / name / config
    if (out / "metrics.json").exists() and not config.startswith(rerun):
        return out
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = run_command(work, name, config)
    (out.parent / f"{config}.cmd").write_text(shlex.join(cmd[3:]) + "\n")
    done = subprocess.run(cmd, env=env(), capture_output=True, text=True)
    (out.parent / f"{config}.log").write_text(done.stdout + done.stderr)
    if done.returncode != 0:
        shutil.rmtree(out, ignore_errors=True)
        return None
    return out


# --- analysis (reads the run folders) ----------------------------------------------------------
def metrics(run: Path) -> dict[str, float | None]:
    return {k: v["value"] for k, v in json.loads((run / "metrics.json").read_text()).items()}


def run_info(run: Path) -> dict:
    return json.loads((run / "run.json").read_text())


def fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def heading_error_deg(run: Path) -> tuple[Trajectory, Trajectory, np.ndarray]:
    est, gt = read_tum(run / "trajectory_est.tum"), read_tum(run / "trajectory_gt.tum")
    return est, gt, np.rad2deg(np.angle(np.exp(1j * (est.yaw - gt.yaw))))


def hull_of(rec: Path) -> Hull:
    h = yaml.safe_load((rec / "hull.yaml").read_text())["hull"]
    return Hull(h["length_m"], h["beam_m"], h["draft_m"], h["bilge_radius_m"])


def region_heading(run: Path, hull: Hull) -> dict[str, tuple[float, float]]:
    """RMS and max |heading error| (deg) over the keyframes whose true girth lies on the port
    side, the bilge or the bottom (plate y = g for simulated recordings)."""
    _, gt, err = heading_error_deg(run)
    breaks = hull.girth_breaks_m
    g = gt.position[:, 1]
    masks = {"side": g < breaks[1], "bilge": (g >= breaks[1]) & (g < breaks[2]),
             "bottom": (g >= breaks[2]) & (g < breaks[3])}
    return {r: (float(np.sqrt(np.mean(err[m] ** 2))), float(np.max(np.abs(err[m]))))
            if m.any() else (None, None) for r, m in masks.items()}


def drift_deg_per_h(run: Path) -> float:
    """Slope of a straight-line fit of the heading error over time, deg/h."""
    est, _, err = heading_error_deg(run)
    return float(np.polyfit(est.t - est.t[0], err, 1)[0] * 3600.0)


def sources_of(run: Path) -> str:
    return "+".join(run_info(run)["sources"])


def run_seconds(run: Path) -> float:
    return float(sum(run_info(run)["stage_timings_s"].values()))


def dataset_table(name: str, runs: dict[str, Path]) -> list[str]:
    head = ("| configuration | sources | ATE RMSE (m) | ATE max (m) | error build-up midway (%) "
            "| error build-up final (%) | heading error final (deg) | heading error max (deg) "
            "| distance est / true (m) | wheel scale est final / mean (%) | keyframes "
            "| warnings | run time (s) |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for config, run in runs.items():
        m = metrics(run)
        cells = [f"`{config}`", sources_of(run), fmt(m.get("ate_rmse_m"), 3),
                 fmt(m.get("ate_max_m"), 3), fmt(m.get("ebu_midway_pct"))]
        cells += [fmt(m.get("ebu_final_pct")), fmt(m.get("heading_error_final_deg")),
                  fmt(m.get("heading_error_max_deg")),
                  f"{fmt(m.get('distance_est_m'))} / {fmt(m.get('distance_true_m'))}",
                  f"{fmt(m.get('wheel_scale_est_final_pct'))} / "
                  f"{fmt(m.get('wheel_scale_est_mean_pct'))}"
                  if "wheel_scale_est_final_pct" in m else "-",
                  str(m.get("n_keyframes")), str(m.get("backend_warnings")),
                  fmt(run_seconds(run), 0)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def summary_table(runs: dict[tuple[str, str], Path]) -> list[str]:
    """ATE RMSE and final error build-up of every configuration on every table dataset."""
    names = [d for d in PLAN if not d.startswith("heading")]
    lines = ["| configuration | " + " | ".join(DATASETS[d].label for d in names) + " |",
             "| --- |" + " --- |" * len(names)]
    for config in TABLE_CONFIGS:
        cells = []
        for d in names:
            if (d, config) not in runs:
                cells.append("-")
                continue
            m = metrics(runs[(d, config)])
            cells.append(f"{fmt(m.get('ate_rmse_m'), 3)} m, {fmt(m.get('ebu_final_pct'))} %")
        lines.append(f"| `{config}` | " + " | ".join(cells) + " |")
    return lines


# --- figures -----------------------------------------------------------------------------------
TRAJ_CONFIGS = ("dead_reckoning", "odometry_only_wheels", "odometry_only_sonar",
                "isam2_wheels_imu", "isam2_sonar_wheels_imu", "isam2_all")


def figure_trajectories(runs: dict[tuple[str, str], Path], name: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(10, 5.5), layout="constrained")
    gt = read_tum(runs[(name, "dead_reckoning")] / "trajectory_gt.tum")
    ax.plot(gt.position[:, 0], gt.position[:, 1], color="k", lw=2, label="ground truth")
    for config in (c for c in TRAJ_CONFIGS if (name, c) in runs):
        est = read_tum(runs[(name, config)] / "trajectory_est.tum")
        ax.plot(est.position[:, 0], est.position[:, 1], lw=1, label=config)
    ax.set_xlabel("s along the ship [m]")
    ax.set_ylabel("g girth from the port waterline [m]")
    ax.invert_yaxis()
    if not DATASETS[name].weld_line:
        ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title(f"{DATASETS[name].label}: keyframe trajectories on the hull chart")
    return _save(fig, path)


def figure_error_vs_distance(runs: dict[tuple[str, str], Path], name: str, path: Path) -> Path:
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, layout="constrained")
    for config in (c for c in TRAJ_CONFIGS if (name, c) in runs):
        est, gt, heading = heading_error_deg(runs[(name, config)])
        d = path_length(gt.position[:, :2])
        ax.plot(d, np.linalg.norm(est.position[:, :2] - gt.position[:, :2], axis=1), lw=1,
                label=config)
        bx.plot(d, heading, lw=1, label=config)
    ax.set_ylabel("position error [m]")
    ax.set_yscale("log")
    ax.set_ylim(bottom=1e-3)
    bx.set_ylabel("heading error [deg]")
    bx.axhline(0.0, color="k", lw=0.5)
    bx.set_xlabel("distance travelled (true) [m]")
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(f"{DATASETS[name].label}: error vs distance")
    return _save(fig, path)


def figure_heading(runs: dict[tuple[str, str], Path], path: Path) -> Path:
    """Heading error over time on the vertical side vs the flat bottom, one panel per row."""
    configs = ("isam2_wheels_imu", "isam2_wheels_imu_no_gravity", "odometry_only_wheels")
    fig, axes = plt.subplots(len(configs), 1, figsize=(10, 8), sharex=True,
                             layout="constrained")
    for ax, config in zip(axes, configs, strict=True):
        for name, color in (("heading_side", "tab:blue"), ("heading_bottom", "tab:red")):
            est, _, err = heading_error_deg(runs[(name, config)])
            ax.plot((est.t - est.t[0]) / 60.0, err, color=color, label=DATASETS[name].label)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel("heading error [deg]")
        ax.set_title(config)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    return _save(fig, path)


def figure_lawnmower_heading(runs: dict[tuple[str, str], Path], hull: Hull, path: Path
                             ) -> Path:
    """Heading error over time on the 1 km mission, with the true girth (side, bilge,
    bottom) underneath."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, layout="constrained",
                                 height_ratios=(2, 1))
    for config in ("dead_reckoning", "odometry_only_wheels", "isam2_wheels_imu",
                   "isam2_sonar_wheels_imu", "isam2_all"):
        if ("lawnmower", config) not in runs:
            continue
        est, gt, err = heading_error_deg(runs[("lawnmower", config)])
        ax.plot((est.t - est.t[0]) / 60.0, err, lw=1, label=config)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("heading error [deg]")
    ax.legend(fontsize=8)
    ax.set_title("lawn-mower 1 km: heading error over time")
    bx.plot((gt.t - gt.t[0]) / 60.0, gt.position[:, 1], color="k", lw=1)
    for g, label in zip(hull.girth_breaks_m[1:3], ("side | bilge", "bilge | bottom"),
                        strict=True):
        bx.axhline(g, color="tab:gray", ls="--", lw=1)
        bx.text(0.0, g, label, fontsize=8, va="bottom")
    bx.invert_yaxis()
    bx.set_ylabel("true girth g [m]")
    bx.set_xlabel("time [min]")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# --- RESULTS.md --------------------------------------------------------------------------------
def write_results(work: Path, runs: dict[tuple[str, str], Path], argv: list[str]) -> None:
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()
    lines = ["# Back-end fusion study: results", "",
             f"Regenerate: `python experiments/backend_fusion/run_study.py {shlex.join(argv)}`",
             "", f"Generated {now} on {platform.node()} ({os.cpu_count()} cores, shared with "
             f"other jobs; load average at the end {load[0]:.1f}), run times are wall-clock per "
             "run on one core and were measured on a loaded machine. Question, findings and "
             "caveats: README.md.", "",
             "Every configuration runs on the same recording per dataset; the known start pose "
             "(the first ground-truth pose) is a prior for every back-end. Errors are at the "
             "keyframes in the plate frame (the unrolled hull), without alignment; error "
             "build-up is thesis eq. 4-1 (position error / true distance), midway at half the "
             "true distance. Keyframes: at the sonar pairs when sonar is used, else by the "
             "keyframe policy (0.25 m or 2 s) among the sonar frame times.", "",
             "## Summary: ATE RMSE and final error build-up", ""]
    lines += summary_table(runs)
    for name in PLAN:
        ds = DATASETS[name]
        sim = " ".join([f"simulate configs/scenarios/{ds.scenario}.yaml --out WORK/rec/{name}",
                        *(f"--set {s}" for s in ds.sim_sets)])
        lines += ["", f"## {ds.label} (`configs/scenarios/{ds.scenario}.yaml`)", "",
                  f"Recording: `hullslam {sim}`" + (
                      f"; every run adds `{' '.join('--set ' + s for s in ds.run_sets)}`"
                      if ds.run_sets else ""), ""]
        present = {c: runs[(name, c)] for c in PLAN[name] if (name, c) in runs}
        missing = [c for c in PLAN[name] if c not in present]
        if "odometry_only_wheels" in present:
            m = metrics(present["odometry_only_wheels"])
            lines += [f"The wheel odometry's distance is "
                      f"{100.0 * (m['distance_est_m'] / m['distance_true_m'] - 1.0):.1f} % "
                      "longer than the true one (`odometry_only_wheels`: the creep, and slip "
                      "where the scenario has it), the reference for the estimated wheel "
                      "scale.", ""]
        if present:
            lines += dataset_table(name, present)
        if missing:
            lines += ["", f"Not run (time): {', '.join(f'`{c}`' for c in missing)}."]
    lines += ["", "## Heading on the vertical side vs the flat bottom", "",
              "`heading_side` / `heading_bottom`: the same 20 min lawn-mower (same seed, so the "
              "same gyro bias) on the port side and on the flat bottom. Heading error "
              "(estimate - truth) over the keyframes; drift is the slope of a straight-line fit "
              "over time.", "",
              "| configuration | side: final / max / RMS (deg) | side drift (deg/h) | bottom: "
              "final / max / RMS (deg) | bottom drift (deg/h) |", "| --- | --- | --- | --- | --- |"]
    for config in HEADING_CONFIGS:
        if not all((n, config) in runs for n in ("heading_side", "heading_bottom")):
            continue
        cells = []
        for name in ("heading_side", "heading_bottom"):
            run = runs[(name, config)]
            _, _, err = heading_error_deg(run)
            cells += [f"{err[-1]:.2f} / {np.max(np.abs(err)):.2f} / "
                      f"{np.sqrt(np.mean(err ** 2)):.2f}", f"{drift_deg_per_h(run):.1f}"]
        lines.append(f"| `{config}` | " + " | ".join(cells) + " |")
    hull = hull_of(work / "rec" / "lawnmower")
    lines += ["", "Lawn-mower 1 km, heading error by hull region (true girth of the keyframe): "
              "RMS / max (deg).", "", "| configuration | port side | bilge | bottom |",
              "| --- | --- | --- | --- |"]
    for config in (c for c in LAWNMOWER_CONFIGS if ("lawnmower", c) in runs):
        r = region_heading(runs[("lawnmower", config)], hull)
        lines.append(f"| `{config}` | " + " | ".join(
            f"{fmt(r[k][0])} / {fmt(r[k][1])}" for k in ("side", "bilge", "bottom")) + " |")
    lines += ["", "## Commands of the runs", "",
              "Each run is `OMP_NUM_THREADS=1 nice -n 10 hullslam --quiet run ...` with "
              "(WORK = the --work folder):", "", "```"]
    for config in CONFIGS:
        cmd = shlex.join(run_command(work, "ds1", config)[4:])
        lines.append(f"# {config}\nhullslam {cmd}".replace(str(ROOT) + "/", "").replace(
            str(work / "runs" / "ds1"), "WORK/runs/NAME").replace(
            str(work / "rec" / "ds1"), "WORK/rec/NAME"))
    lines += ["```", "", "plus, per dataset, the `--set` overrides given with its table "
              "(e.g. `frontend.sonar_odometry.n_f=1`), and the lever arm of its scenario."]
    lines += ["", "## Figures", ""]
    figures = HERE / "figures"
    figures.mkdir(exist_ok=True)
    plots = [("ds1", lambda p: figure_trajectories(runs, "ds1", p), "ds1_trajectories"),
             ("ds1", lambda p: figure_error_vs_distance(runs, "ds1", p), "ds1_error"),
             ("ds4", lambda p: figure_error_vs_distance(runs, "ds4", p), "ds4_error"),
             ("lawnmower", lambda p: figure_trajectories(runs, "lawnmower", p),
              "lawnmower_trajectories"),
             ("lawnmower", lambda p: figure_error_vs_distance(runs, "lawnmower", p),
              "lawnmower_error"),
             ("lawnmower", lambda p: figure_lawnmower_heading(runs, hull, p),
              "lawnmower_heading"),
             ("heading_side", lambda p: figure_heading(runs, p), "heading_side_vs_bottom")]
    needed = {name: [(name, "dead_reckoning")] for name in PLAN}  # a figure draws what ran
    needed["heading_side"] = [(n, c) for n in ("heading_side", "heading_bottom")
                              for c in PLAN[n]]
    made = [make(figures / f"{stem}.png") for name, make, stem in plots
            if all(key in runs for key in needed[name])]
    lines += [f"![{p.stem}](figures/{p.name})" for p in made]
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="folder for recordings/runs")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time (one core each)")
    parser.add_argument("--rerun", nargs="*", default=[],
                        help="run configurations whose name starts with these again")
    parser.add_argument("--datasets", nargs="*", default=list(PLAN), choices=list(PLAN),
                        help="datasets to simulate and run (RESULTS.md needs them all)")
    parser.add_argument("--no-results", action="store_true", help="only run, write nothing")
    parser.add_argument("--results-only", action="store_true",
                        help="run nothing: write RESULTS.md from the runs in WORK (missing "
                             "ones are listed as not run)")
    args = parser.parse_args()
    work = args.work.resolve()
    argv = ["--work", str(args.work), "--jobs", str(args.jobs)]
    if args.results_only:
        runs = {(d, c): work / "runs" / d / c for d in PLAN for c in PLAN[d]
                if (work / "runs" / d / c / "metrics.json").exists()}
        write_results(work, runs, argv)
        return
    jobs = [(d, c) for d in args.datasets for c in PLAN[d]]
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(lambda d: recording(work, d), args.datasets))
        done = dict(zip(jobs, pool.map(lambda j: run(work, *j, tuple(args.rerun)), jobs),
                        strict=True))
    failed = [f"{d}/{c}" for (d, c), out in done.items() if out is None]
    if failed:
        raise SystemExit(f"failed (see WORK/runs/NAME/CONFIG.log; run again to retry): "
                         f"{', '.join(failed)}")
    if not args.no_results:
        write_results(work, done, argv)


if __name__ == "__main__":
    main()
