"""Are the odometry covariances honest? Measure them against ground truth, calibrate, show the
effect on iSAM2 (issues 3 and 4). See README.md for the question and RESULTS.md for the numbers.

    OMP_NUM_THREADS=1 nice -n 10 /work/venv/bin/python \
        experiments/odometry_consistency/study.py --work /tmp/odocons

Steps: (1) simulate the scenarios into WORK/rec_NAME (skipped when present); (2) run the
front-ends as ``hullslam run`` does (default FrontendConfig sonar odometry with its covariance
calibration off, UNCALIBRATED: the study fits it; keyframes at the sonar pair times, wheel
odometry and dead reckoning with the recording's robot), cached in WORK/frontends_NAME.pkl;
(3) consistency per source and scenario, growth fits, calibration by maximum likelihood on the
scenarios other than quickstart; (4) quickstart_compare's back-ends
before and after applying the calibration to the constraint stream (WORK/effect/...), also
with the sonar heading from the gyro; then RESULTS_data.json, tables.md and figures/ here.
``--tables-only`` rewrites tables.md from RESULTS_data.json without running anything.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pickle
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (experiments may plot; the library may not)
import numpy as np  # noqa: E402

from hullslam.backend import make_backend  # noqa: E402
from hullslam.config.base import load_config  # noqa: E402
from hullslam.config.schema import ScenarioConfig  # noqa: E402
from hullslam.evaluation.consistency import (  # noqa: E402
    AXES,
    Calibration,
    PlanarErrors,
    binned,
    calibrate_constraints,
    calibrated,
    consistency,
    fit_calibration,
    fit_growth,
    nees,
    planar_errors,
    window_scale,
)
from hullslam.frontend import FRONTENDS  # noqa: E402
from hullslam.frontend.base import KeyframeEvent  # noqa: E402
from hullslam.frontend.registration import get_preset  # noqa: E402
from hullslam.frontend.sonar_odometry import run_sonar_odometry  # noqa: E402
from hullslam.frontend.wheel_odometry import (  # noqa: E402
    WheelModel,
    dead_reckoning_odometry,
    wheel_odometry,
)
from hullslam.io.recording import RobotFile, open_recording  # noqa: E402
from hullslam.io.run import RunWriter, machine_load  # noqa: E402
from hullslam.pipeline import (  # noqa: E402
    BackendRun,
    DatasetConfig,
    ExperimentConfig,
    FrontendConfig,
    keyframe_events,
    keyframer,
    open_dataset,
    run_backends,
    sources,
    write_backend_run,
)
from hullslam.sim.scenario import simulate_recording  # noqa: E402

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
CALIBRATION = HERE / "calibration"
# name -> (scenario YAML, overrides). The calibration is fitted on the calibration scenes: a
# hull, places and seeds (501-503) of their own, disjoint from every scene whose accuracy
# any study reports (the thesis weld lines, the turn, the wheel slip, the 1 km lawn-mower,
# their seeds); it is tried on the held-out quickstart (experiments/README.md lists both sets).
SCENARIOS = {
    "quickstart": (REPO / "configs/scenarios/quickstart.yaml", []),
    "calib_side_straight": (CALIBRATION / "side_straight.yaml", []),
    "calib_side_turn": (CALIBRATION / "side_turn.yaml", []),
    "calib_bilge_lawnmower": (CALIBRATION / "bilge_lawnmower.yaml", []),
}
# The same scene at twice the speed: does the per-pair error grow with the step length?
# (In SCENARIOS each scene has one speed.) Measured, not used in the calibration.
SPEED_CHECK = {
    "calib_side_straight_fast": (CALIBRATION / "side_straight.yaml", ["mission.speed_mps=0.28"]),
}
HELD_OUT = "quickstart"  # the calibration is fitted on the others and tried on this one
# The sonar odometry's peak-shape covariance as it comes, the config's calibration (whose
# defaults this study fits) switched off, so that the fit does not depend on its own result.
UNCALIBRATED = {"cov_scale_xy": 1.0, "cov_scale_yaw": 1.0, "sigma_floor_x_m": 0.0,
                "sigma_floor_y_m": 0.0, "sigma_floor_yaw_deg": 0.0}
UNCALIBRATED_SONAR = FrontendConfig().sonar_odometry.model_copy(update=UNCALIBRATED)
SOURCES = ("sonar", "wheels", "dead_reckoning")
# Also measured: the sonar odometry with its heading from the gyro (the existing
# sonar_odometry.rotation: gyro), translation still from the registration.
VARIANT_SOURCES = ("sonar_gyro",)
EXPERIMENT = REPO / "configs/experiments/quickstart_compare.yaml"


def simulate(work: Path) -> None:
    for name, (yaml_path, overrides) in (SCENARIOS | SPEED_CHECK).items():
        out = work / f"rec_{name}"
        if not out.exists():
            t0 = time.perf_counter()
            simulate_recording(load_config(ScenarioConfig, yaml_path, overrides), out)
            print(f"simulated {name} in {time.perf_counter() - t0:.0f} s")


def front_ends(work: Path, name: str) -> dict:
    """The constraints of every odometry source and the truth at the keyframes (cached)."""
    cache = work / f"frontends_{name}.pkl"
    if cache.exists():
        return pickle.loads(cache.read_bytes())
    rec = open_recording(work / f"rec_{name}")
    t0 = time.perf_counter()
    sonar = run_sonar_odometry(rec, UNCALIBRATED_SONAR)
    t_sonar = time.perf_counter() - t0
    kt = np.asarray(sonar.trajectory.t, dtype=float)  # keyframes at the sonar pair times
    calibration = rec.robot if rec.robot is not None else RobotFile()
    model = WheelModel.from_config(calibration.robot(), calibration.sensors.wheels)
    gyro = math.radians(calibration.sensors.imu.gyro_noise_deg_s_rthz)
    data = {"kt": kt, "truth": rec.groundtruth.at(kt), "sonar_result": sonar,
            "constraints": {"sonar": list(sonar.constraints),
                            "wheels": wheel_odometry(rec.wheels, kt, model),
                            "dead_reckoning": dead_reckoning_odometry(rec.wheels, rec.imu, kt,
                                                                      model, gyro)},
            "sonar_s": t_sonar, "n_frames": len(rec)}
    gyro_cfg = UNCALIBRATED_SONAR.model_copy(update={"rotation": "gyro"})
    data["constraints"]["sonar_gyro"] = list(run_sonar_odometry(rec, gyro_cfg).constraints)
    cache.write_bytes(pickle.dumps(data))
    return data


def stats_row(e: PlanarErrors) -> dict:
    c = consistency(e)
    return {"n": c.n, "rms_mm": (c.rms[:2] * 1e3).tolist(), "rms_yaw_mdeg":
            float(np.degrees(c.rms[2]) * 1e3), "bias_sigma": c.z_mean.tolist(),
            "axis_scale": c.axis_scale.tolist(), "mean_nees": c.mean_nees,
            "median_nees": c.median_nees, "coverage_95": c.coverage_95, "scale": c.scale,
            "lag1": c.lag1.tolist(), "window10_scale": window_scale(e, 10).tolist(),
            "stated_sigma_mm": (np.median(e.sigma[:, :2], axis=0) * 1e3).tolist(),
            "stated_sigma_yaw_mdeg": float(np.degrees(np.median(e.sigma[:, 2])) * 1e3)}


def moving(e: PlanarErrors) -> np.ndarray:
    return e.step_m > 1e-3


def analyse(work: Path) -> tuple[dict, dict[str, Calibration]]:
    data = {name: front_ends(work, name) for name in SCENARIOS}
    errors = {name: {s: planar_errors(d["constraints"][s], d["truth"])
                     for s in SOURCES + VARIANT_SOURCES} for name, d in data.items()}
    out: dict = {"scenarios": {}, "pooled_fit": {}, "growth": {}, "psr_bins": {}}
    for name, d in data.items():
        sonar = d["sonar_result"]
        out["scenarios"][name] = {
            "n_frames": d["n_frames"], "pairs": len(sonar.accepted),
            "accepted_pct": float(100 * np.mean(sonar.accepted)),
            "distance_m": float(d["truth"].distance[-1]), "sonar_s": d["sonar_s"],
            **{s: stats_row(errors[name][s]) for s in SOURCES + VARIANT_SOURCES}}

    # Pooled over the scenarios other than the held-out one: growth and calibration.
    calibrations: dict[str, Calibration] = {}
    for s in SOURCES + VARIANT_SOURCES:
        train = [errors[n][s] for n in SCENARIOS if n != HELD_OUT]
        pooled = _concat(train)
        pooled = pooled.select(moving(pooled))
        g = fit_growth(pooled, pooled.step_m)
        out["growth"][s] = {"a": g.a.tolist(), "b_per_m": g.b.tolist(), "n": g.n}
        # Sonar: the peak-shape covariance rescaled plus floors per pair (cov_scale and
        # sigma_floor_*). Wheels: the encoder white-noise model kept (scale 1: the straight
        # runs have no lateral error, which would pull a free scale to nothing) plus floors
        # per metre travelled (a scale error: creep).
        per, fixed = ("pair", None) if s.startswith("sonar") else ("metre", 1.0)
        cal = fit_calibration(pooled, floor_per=per, scale=fixed)
        cal_scale_only = fit_calibration(pooled, floor_per=per, floors=False)
        calibrations[s] = cal
        calibrations[f"{s}_scale_only"] = cal_scale_only
        # The scale-error term from the growth fit (sigma_x = b_x L): covers the creep bias
        # of one step, not its correlation over many.
        calibrations[f"{s}_growth"] = Calibration(1.0, 1.0, float(g.b[0]), 0.0, 0.0, "metre")
        # The recommendation for the wheels: that forward term and the ML yaw floor.
        calibrations[f"{s}_recommended"] = Calibration(1.0, 1.0, float(g.b[0]), 0.0,
                                                       cal.floor_yaw_rad, "metre")
        out["pooled_fit"][s] = {
            "calibration": dataclasses.asdict(cal),
            "scale_only": [cal_scale_only.scale_xy, cal_scale_only.scale_yaw],
            "train": stats_row(pooled),
            "train_after": stats_row(calibrated(pooled, cal)),
            "per_scenario_after": {n: stats_row(calibrated(errors[n][s], cal))
                                   for n in SCENARIOS}}
    # Sonar error vs PSR (pooled, all scenarios) and vs step length.
    psr_rows = []
    for n, d in data.items():
        sr = d["sonar_result"]
        e = errors[n]["sonar"]
        psr_rows.append((e, sr.psr[e.key1]))  # sonar key k1 = pair index
    e_all = _concat([r[0] for r in psr_rows])
    psr_all = np.concatenate([r[1] for r in psr_rows])
    out["psr_bins"] = [dict(lo=lo, hi=hi, n=k, mean_nees=q, rms_mm=(r[:2] * 1e3).tolist(),
                            rms_yaw_mdeg=float(np.degrees(r[2]) * 1e3))
                       for lo, hi, k, q, r in binned(e_all, psr_all, [0, 15, 20, 25, 30, 40, 1e3])]
    figures(errors, data, calibrations)
    out["speed_check"] = {}
    for name in SPEED_CHECK:
        d = front_ends(work, name)
        out["speed_check"][name] = {
            "distance_m": float(d["truth"].distance[-1]), "pairs": len(d["sonar_result"].accepted),
            "accepted_pct": float(100 * np.mean(d["sonar_result"].accepted)),
            **{s: stats_row(planar_errors(d["constraints"][s], d["truth"]))
               for s in SOURCES + VARIANT_SOURCES}}
    return out, calibrations


def _concat(parts: list[PlanarErrors]) -> PlanarErrors:
    """Errors of several runs in one set; keys offset so that runs never 'follow' each other."""
    offset, fields = 0, {f: [] for f in ("key1", "key2", "error", "cov", "step_m", "turn_rad")}
    for p in parts:
        for f in fields:
            v = getattr(p, f)
            fields[f].append(v + offset if f in ("key1", "key2") else v)
        offset += int(p.key2.max()) + 2
    return PlanarErrors(**{f: np.concatenate(v) for f, v in fields.items()})


def figures(errors: dict, data: dict, calibrations: dict[str, Calibration]) -> None:
    fig_dir = HERE / "figures"
    fig_dir.mkdir(exist_ok=True)
    # Normalised errors along each run, per source and axis.
    fig, axes = plt.subplots(len(SOURCES), 3, figsize=(13, 8), sharex="col")
    for i, s in enumerate(SOURCES):
        for j, axis in enumerate(AXES):
            ax = axes[i, j]
            for n in SCENARIOS:
                e = errors[n][s]
                ax.plot(e.key2, e.normalised[:, j], ".", ms=2, label=n)
            ax.axhline(2, color="k", lw=0.5)
            ax.axhline(-2, color="k", lw=0.5)
            ax.set_yscale("symlog", linthresh=2)
            ax.set_title(f"{s}: {axis} error / stated sigma", fontsize=9)
            if i == len(SOURCES) - 1:
                ax.set_xlabel("keyframe")
    axes[0, 0].legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    fig.savefig(fig_dir / "normalised_errors.png", dpi=110)
    plt.close(fig)
    # Squared error against the step length, with the stated and the calibrated sigma.
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    for i, s in enumerate(("sonar", "wheels")):
        for j, axis in enumerate(AXES):
            ax = axes[i, j]
            for n in SCENARIOS:
                e = errors[n][s]
                unit = 1e3 if j < 2 else np.degrees(1) * 1e3
                ax.plot(e.step_m * 1e3, np.abs(e.error[:, j]) * unit, ".", ms=2, label=n)
                ax.plot(e.step_m * 1e3, e.sigma[:, j] * unit, "k_", ms=3, alpha=0.3)
                cal = calibrated(e, calibrations[s])
                ax.plot(e.step_m * 1e3, cal.sigma[:, j] * unit, "r_", ms=3, alpha=0.3)
            ax.set_yscale("log")
            ax.set_xlabel("true step length, mm")
            ax.set_ylabel("|error|, " + ("mm" if j < 2 else "mdeg"))
            ax.set_title(f"{s} {axis}: |error| (dots), stated (black) and calibrated (red) "
                         "sigma", fontsize=8)
    axes[0, 0].legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    fig.savefig(fig_dir / "error_vs_step.png", dpi=110)
    plt.close(fig)
    # NEES histograms before / after, pooled.
    fig, axes = plt.subplots(1, len(SOURCES), figsize=(13, 3.5))
    for ax, s in zip(axes, SOURCES, strict=True):
        pooled = _concat([errors[n][s] for n in SCENARIOS])
        bins = np.logspace(-3, 5, 49)
        ax.hist(nees(pooled), bins=bins, alpha=0.6, label="stated")
        ax.hist(nees(calibrated(pooled, calibrations[s])), bins=bins, alpha=0.6,
                label="calibrated")
        ax.axvline(7.81, color="k", lw=0.7)
        ax.set_xscale("log")
        ax.set_title(f"{s}: NEES (chi2 3 dof; 95 % bound 7.81)", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(fig_dir / "nees_hist.png", dpi=110)
    plt.close(fig)


def effect(work: Path, calibrations: dict[str, Calibration]) -> dict:
    """quickstart_compare's back-ends on the quickstart recording with the stated and the
    calibrated covariances: the pipeline's front-ends, keyframes and back-ends as ``hullslam
    run`` makes them (hullslam.pipeline's staged API), the keyframe events recorded once and
    replayed with the calibration applied to their sonar / wheel constraints. Run with the
    experiment's sonar odometry and again with ``rotation: gyro`` ("gyro_" runs)."""
    base = load_config(ExperimentConfig, EXPERIMENT)
    sonar = base.frontend.sonar_odometry.model_copy(update=UNCALIBRATED)
    base = base.model_copy(update={
        "dataset": DatasetConfig(recording=work / f"rec_{HELD_OUT}"),
        "frontend": base.frontend.model_copy(update={"sonar_odometry": sonar})})
    gyro_frontend = base.frontend.model_copy(update={"sonar_odometry": sonar.model_copy(
        update={"rotation": "gyro"})})
    results: dict = {}
    root = work / "effect"
    for prefix, config in (("", base), ("gyro_", base.model_copy(
            update={"frontend": gyro_frontend}))):
        members = sources.members(config)
        dataset = open_dataset(config.dataset, config.sources, config.seed)
        use, notes = sources.available(dataset.kinds, dataset.where, members)
        taken = {m.label: tuple(n for n in FRONTENDS if m.takes(n, use)) for m in members}
        shared = {n: FRONTENDS[n].create(
            None if FRONTENDS[n].config_key is None else
            getattr(config.frontend, FRONTENDS[n].config_key),
            dataset.frontend_context(config.sources))
            for n in FRONTENDS if any(n in t for t in taken.values())}
        if any(FRONTENDS[n].per_backend for n in shared):
            raise SystemExit(f"{EXPERIMENT}: a per-back-end stage reads the estimate; its "
                             "events cannot be replayed")
        events = list(keyframe_events(dataset.recording, shared,
                                      keyframer(config, dataset, "sonar" in shared)))
        summaries = {n: fe.summary() for n, fe in shared.items()}
        sonar_cal = calibrations["sonar_gyro" if prefix else "sonar"]
        # variant -> {source: calibration applied to its constraints}
        variants = {
            "stated": {},
            "sonar_cal": {"sonar": sonar_cal},
            "sonar_cal_wheels_growth": {"sonar": sonar_cal,
                                        "wheels": calibrations["wheels_growth"]},
            "sonar_cal_wheels_recommended": {"sonar": sonar_cal,
                                             "wheels": calibrations["wheels_recommended"]},
        }
        if not prefix:
            variants |= {
                "wheels_cal": {"wheels": calibrations["wheels"]},
                "both_cal": {"sonar": sonar_cal, "wheels": calibrations["wheels"]},
                "sonar_scale_only": {"sonar": calibrations["sonar_scale_only"]},
                "wheels_growth": {"wheels": calibrations["wheels_growth"]},
            }
        for variant, cal in variants.items():
            replayed = [KeyframeEvent(e.keyframe, e.frame, {
                n: calibrate_constraints(cs, cal[n]) if n in cal and cs else cs
                for n, cs in e.made.items()}) for e in events]
            for i, m in enumerate(members):
                # Only isam2 weighs covariances; with the gyro heading only the sonar changes.
                if variant != "stated" and m.config.backend.name != "isam2":
                    continue
                if prefix and "sonar" not in taken[m.label]:
                    continue
                key = f"{prefix}{variant}/{m.label}"
                out = root / key
                if not out.exists():
                    rng = np.random.default_rng(np.random.SeedSequence([m.config.seed or 0, i]))
                    run = BackendRun(m.label, make_backend(m.config.backend,
                                                           dataset.backend_context(rng)),
                                     taken[m.label])
                    run_backends(replayed, [run], dataset.start_prior)
                    with RunWriter(out) as child:
                        write_backend_run(child, m.label, run.backend, taken[m.label],
                                          [summaries[n] for n in taken[m.label]],
                                          np.asarray(run.update_ms), dataset, m.config,
                                          f"odometry_consistency {key}",
                                          [*notes, f"covariances: {prefix}{variant}"], {})
                        child.commit()
                results[key] = json.loads((out / "metrics.json").read_text())
    return results


def tables(d: dict) -> str:
    """The markdown tables of RESULTS.md from RESULTS_data.json."""
    def f(v: float, nd: int = 2) -> str:
        return "n/a" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"

    lines = ["### Per source and scenario (stated covariances)", "",
             "| scenario | source | n | RMS x, y mm | RMS yaw mdeg | stated sigma x, y mm (median)"
             " | stated yaw mdeg | bias x, y, yaw (sigmas) | var ratio x, y, yaw | mean NEES |"
             " NEES < 7.81 | scale | lag-1 x, y, yaw | 10-step var ratio x, y, yaw |",
             "|" + " --- |" * 14]
    for name, sc in d["scenarios"].items():
        for s in SOURCES + VARIANT_SOURCES:
            r = sc[s]
            lines.append(
                f"| {name} | {s} | {r['n']} | {f(r['rms_mm'][0])}, {f(r['rms_mm'][1])} | "
                f"{f(r['rms_yaw_mdeg'], 1)} | {f(r['stated_sigma_mm'][0])}, "
                f"{f(r['stated_sigma_mm'][1])} | {f(r['stated_sigma_yaw_mdeg'], 1)} | "
                + ", ".join(f(v) for v in r["bias_sigma"]) + " | "
                + ", ".join(f(v) for v in r["axis_scale"]) + f" | {f(r['mean_nees'])} | "
                f"{f(r['coverage_95'])} | {f(r['scale'])} | "
                + ", ".join(f(v) for v in r["lag1"]) + " | "
                + ", ".join(f(v, 1) for v in r["window10_scale"]) + " |")
    lines += ["", "### Scenario facts", "", "| scenario | frames | sonar pairs | accepted % | "
              "distance m | sonar odometry s |", "|" + " --- |" * 6]
    for name, sc in d["scenarios"].items():
        lines.append(f"| {name} | {sc['n_frames']} | {sc['pairs']} | "
                     f"{f(sc['accepted_pct'], 1)} | {f(sc['distance_m'])} | "
                     f"{f(sc['sonar_s'], 1)} |")
    if d.get("speed_check"):
        lines += ["", "### Speed check (same scene, faster; not in the calibration)", "",
                  "| scenario | source | n | RMS x, y mm | RMS yaw mdeg | stated sigma x, y mm | "
                  "mean NEES | NEES < 7.81 | scale | lag-1 x, y, yaw |", "|" + " --- |" * 10]
        for name, sc in d["speed_check"].items():
            for s in SOURCES + VARIANT_SOURCES:
                r = sc[s]
                lines.append(
                    f"| {name} | {s} | {r['n']} | {f(r['rms_mm'][0])}, {f(r['rms_mm'][1])} | "
                    f"{f(r['rms_yaw_mdeg'], 1)} | {f(r['stated_sigma_mm'][0])}, "
                    f"{f(r['stated_sigma_mm'][1])} | {f(r['mean_nees'])} | "
                    f"{f(r['coverage_95'])} | {f(r['scale'])} | "
                    + ", ".join(f(v) for v in r["lag1"]) + " |")
    lines += ["", f"### Calibration (maximum likelihood, fitted on all but {HELD_OUT})", "",
              "| source | scale xy | scale yaw | floor x | floor y | floor yaw | per | "
              "scale only (xy, yaw) | train NEES before -> after | train coverage before -> "
              "after |", "|" + " --- |" * 10]
    for s, fit in d["pooled_fit"].items():
        c = fit["calibration"]
        unit = ("mm", "mdeg") if c["floor_per"] == "pair" else ("%", "deg/m")
        k = 1e3 if c["floor_per"] == "pair" else 100.0
        yaw = math.degrees(c["floor_yaw_rad"]) * (1e3 if c["floor_per"] == "pair" else 1.0)
        lines.append(
            f"| {s} | {f(c['scale_xy'], 3)} | {f(c['scale_yaw'], 3)} | "
            f"{f(c['floor_x_m'] * k, 3)} {unit[0]} | {f(c['floor_y_m'] * k, 3)} {unit[0]} | "
            f"{f(yaw, 3)} {unit[1]} | {c['floor_per']} | "
            f"{f(fit['scale_only'][0], 3)}, {f(fit['scale_only'][1], 3)} | "
            f"{f(fit['train']['mean_nees'])} -> {f(fit['train_after']['mean_nees'])} | "
            f"{f(fit['train']['coverage_95'])} -> {f(fit['train_after']['coverage_95'])} |")
    lines += ["", "### After calibration, per scenario (quickstart held out)", "",
              "| source | scenario | mean NEES | NEES < 7.81 | var ratio x, y, yaw | "
              "10-step var ratio x, y, yaw |", "|" + " --- |" * 6]
    for s, fit in d["pooled_fit"].items():
        for name, r in fit["per_scenario_after"].items():
            lines.append(f"| {s} | {name} | {f(r['mean_nees'])} | {f(r['coverage_95'])} | "
                         + ", ".join(f(v) for v in r["axis_scale"]) + " | "
                         + ", ".join(f(v, 1) for v in r["window10_scale"]) + " |")
    lines += ["", "### Error growth with the true step length L (moving steps, training "
              "scenarios): e^2 = a^2 + (b L)^2", "",
              "| source | a x, y mm | a yaw mdeg | b x, y (per m) | b yaw deg/m | n |",
              "|" + " --- |" * 6]
    for s, g in d["growth"].items():
        lines.append(f"| {s} | {f(g['a'][0] * 1e3)}, {f(g['a'][1] * 1e3)} | "
                     f"{f(math.degrees(g['a'][2]) * 1e3, 1)} | {f(g['b_per_m'][0], 3)}, "
                     f"{f(g['b_per_m'][1], 3)} | {f(math.degrees(g['b_per_m'][2]), 2)} | "
                     f"{g['n']} |")
    lines += ["", "### Sonar error by PSR (all scenarios)", "",
              "| PSR | n | mean NEES | RMS x, y mm | RMS yaw mdeg |", "|" + " --- |" * 5]
    for b in d["psr_bins"]:
        lines.append(f"| {f(b['lo'], 0)}-{f(b['hi'], 0)} | {b['n']} | {f(b['mean_nees'])} | "
                     f"{f(b['rms_mm'][0])}, {f(b['rms_mm'][1])} | {f(b['rms_yaw_mdeg'], 1)} |")
    lines += ["", "### Effect on quickstart_compare (held-out quickstart recording)", "",
              "| covariances | back-end | ATE RMSE cm | ATE max cm | error build-up % | "
              "final heading error deg | depth error RMS cm |", "|" + " --- |" * 7]
    for key, m in d["effect"].items():
        variant, label = key.split("/")
        lines.append(f"| {variant} | {label} | {f(m['ate_rmse_m']['value'] * 100, 1)} | "
                     f"{f(m['ate_max_m']['value'] * 100, 1)} | "
                     f"{f(m['ebu_final_pct']['value'])} | "
                     f"{f(m['heading_error_final_deg']['value'])} | "
                     f"{f(m['depth_error_rms_m']['value'] * 100, 1)} |")
    lines += ["", f"Machine: load average {d['machine']['load_average_1min']} on "
              f"{d['machine']['cpu_count']} CPUs; the default preset's cov_scale was "
              f"{d['default_cov_scale']}; wall time {f(d['wall_s'], 0)} s."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path)
    parser.add_argument("--tables-only", action="store_true",
                        help="only rewrite tables.md from RESULTS_data.json")
    args = parser.parse_args()
    if args.tables_only:
        data = json.loads((HERE / "RESULTS_data.json").read_text())
        (HERE / "tables.md").write_text(tables(data))
        return
    if args.work is None:
        parser.error("--work is required")
    args.work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    simulate(args.work)
    out, calibrations = analyse(args.work)
    out["effect"] = effect(args.work, calibrations)
    out["machine"] = machine_load()
    preset = get_preset("default")  # the covariance calibration the measurement ran with
    out["default_cov_scale"] = {"cartesian": preset.cartesian.cov_scale,
                                "polar": preset.polar.cov_scale}
    out["wall_s"] = time.perf_counter() - t0
    (HERE / "RESULTS_data.json").write_text(json.dumps(out, indent=1) + "\n")
    (HERE / "tables.md").write_text(tables(out))


if __name__ == "__main__":
    main()
