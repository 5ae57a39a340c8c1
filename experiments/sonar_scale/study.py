"""Sonar odometry scale error (issue 17): where the forward-distance bias comes from.

Frame pairs are rendered by the simulator's own sonar renderer at the true poses of a scenario's
mission, so every pair's true sonar motion is known exactly; each pair is registered with
``register_sonar`` and the forward error (measured minus true sonar x, in sonar frame 1) is
split by

- ``steps``: the `default` preset with one step switched off at a time (log, fixed-pattern
  removal, realigned second pass, spectral weight, plate projection, forward warp);
- ``bands``: range band: only the polar bins of one slant-range band take part (a polar mask,
  as the waterline mask), for `default` and `default` without fixed-pattern removal;
- ``shift``: shift size: frame 2 at frame 1's pose moved straight ahead by d (pure
  translation, no rotation), d from 0.5 to 9 cm: a fixed pattern common to both frames pulls
  the estimate towards zero by a share that falls with d;
- ``sim``: simulator factors: speckle persistence, texture contrast, the fixed gain patterns,
  sonar tilt and height, n_f;
- ``pull``: the pull towards zero, 2 cm straight ahead on the hull-fixed speckle alone
  (persistence 1): the spectral weight's width, the taper, the coherence weight, frames
  low-passed across beams; then the mission's pairs.

The bias of a group of pairs is sum(measured x - true x) / sum(true x) (the distance error of
chaining them), with its standard error from the pairs' spread.

    python experiments/sonar_scale/study.py [--scenes weld_line_ds2 quickstart] [--pairs 40]
        [--seed 0] [--only steps|bands|shift|sim|pull] [--work /tmp/sonar_scale]
        [--report RESULTS.md]

(a scene is a name in configs/scenarios/ or a scenario file's path from the repository root,
e.g. experiments/odometry_consistency/calibration/side_straight.yaml; the ``sim`` and
``pull`` studies run on the first scene only).

Per-pair results are cached as JSON in WORK (one file per scene, study and seed; delete them
after a change of the registration or the renderer). RESULTS.md next to this file gets the
tables, figures/ the figures.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hullslam.config import ScenarioConfig, load_config
from hullslam.config.registration import DefaultPreset, Preset
from hullslam.frontend.registration import register_sonar
from hullslam.frontend.sonar_odometry import sonar_motion
from hullslam.geometry import se3
from hullslam.geometry.sonar import SonarGeometry
from hullslam.sim.appearance import Appearance
from hullslam.sim.scenario import SimulatedMission, random_streams, simulate_mission
from hullslam.sim.sonar import SonarRenderer

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
STUDIES = ("steps", "bands", "shift", "sim", "pull")
N_F = 3  # the odometry's frame step
BANDS_M = ((0.2, 2.5), (2.5, 5.0), (5.0, 7.5), (7.5, 10.0))
SHIFTS_M = (0.005, 0.01, 0.02, 0.03, 0.04, 0.06, 0.09)
DEFAULT = DefaultPreset()


def _variant(**changes: dict) -> DefaultPreset:
    """`default` with some fields of the preset or of its domains ("polar", "cartesian",
    "both") changed."""
    top = {k: v for k, v in changes.items() if k not in ("polar", "cartesian", "both")}
    polar = DEFAULT.polar.model_copy(update={**changes.get("both", {}),
                                             **changes.get("polar", {})})
    cart = DEFAULT.cartesian.model_copy(update={**changes.get("both", {}),
                                                **changes.get("cartesian", {})})
    return DEFAULT.model_copy(update={**top, "polar": polar, "cartesian": cart})


NO_FPR = _variant(polar={"remove_fixed_pattern": False})
# Preset steps, each switched off alone. The taper cannot be switched off (the windows that
# follow the content need one, 8 px at least); "spectral weight off" is a 0.5 px peak, i.e.
# nearly plain phase correlation.
STEPS: dict[str, Preset] = {
    "default": DEFAULT,
    "no log intensity": _variant(both={"log_intensity": False}),
    "no fixed-pattern removal (polar)": NO_FPR,
    "no realigned second pass": _variant(both={"realign": False}),
    "spectral weight off (sigma 0.5 px)": _variant(cartesian={"peak_sigma_px": 0.5}),
    "slant-range fans (no plate projection)": _variant(ground_plate=False),
    "no forward warp": _variant(forward_warp=False),
}


# --------------------------------------------------------------------------------------------
# the scene and its renderer


@dataclass(frozen=True)
class Scene:
    mission: SimulatedMission
    renderer: SonarRenderer
    geometry: SonarGeometry


# The study's speckle: the physical model (the simulator's default is still "cells", see
# SonarConfig.speckle_model); the earlier tables in RESULTS.md were made with "cells".
SPECKLE_MODEL = "resolution_cell"


def make_scene(name: str, sonar: dict | None = None, world_fouling: dict | None = None
               ) -> Scene:
    """The scenario's mission and renderer, with sonar-config and fouling fields changed; the
    speckle is ``SPECKLE_MODEL``'s unless ``sonar`` says otherwise."""
    path = ROOT / (name if name.endswith(".yaml") else f"configs/scenarios/{name}.yaml")
    cfg = load_config(ScenarioConfig, path)
    sonar = {"speckle_model": SPECKLE_MODEL, **(sonar or {})}
    cfg = cfg.model_copy(update={"sonar": cfg.sonar.model_copy(update=sonar)})
    if world_fouling:
        fouling = cfg.world.fouling.model_copy(update=world_fouling)
        cfg = cfg.model_copy(update={"world": cfg.world.model_copy(update={"fouling": fouling})})
    rngs = random_streams(cfg.seed)
    mission = simulate_mission(cfg, rngs)
    appearance = Appearance(cfg.world, mission.hull, mission.objects,
                            path=(mission.motion.t, mission.motion.s, mission.motion.g),
                            rng=rngs["world"])
    renderer = SonarRenderer(cfg.sonar, mission.hull, mission.objects, appearance,
                             rng=rngs["sonar"])
    return Scene(mission, renderer, cfg.sonar.geometry())


def _plate_pose(m, k: int) -> np.ndarray:
    return se3.planar(m.s[k], m.g[k], m.yaw[k])


def true_sonar_motion(geometry: SonarGeometry, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """True s1Ts2 (4, 4) of body plate poses p1, p2."""
    return sonar_motion(se3.inverse(p1) @ p2, (geometry.mount_x_m, geometry.mount_y_m))


# --------------------------------------------------------------------------------------------
# pairs


def pair_starts(scene: Scene, n: int, seed: int, n_f: int) -> np.ndarray:
    """n first-frame indices drawn uniformly along the mission (seeded), leaving room for n_f
    frames and skipping the first and last 2 s (acceleration)."""
    m = scene.mission.frame_motion
    margin = int(2 * scene.mission.config.sonar.rate_hz)
    rng = np.random.default_rng(seed)
    return np.sort(rng.integers(margin, len(m.t) - n_f - margin, size=n))


Register = Callable[[np.ndarray, np.ndarray], tuple[float, float, float]]


def run_pairs(scene: Scene, starts: np.ndarray, seed: int, n_f: int, methods: dict[str, Register],
              forward_m: float | None = None) -> dict[str, list[list[float]]]:
    """Render each pair and register it with every method; per method a list of rows
    (true x, y, yaw, measured x, y, yaw) in sonar frame 1 (m, rad).

    forward_m: None: frame 2 is the mission's frame n_f later; else frame 2 is frame 1's pose
    moved straight ahead by forward_m (body x), the same time.
    """
    m = scene.mission.frame_motion
    out: dict[str, list[list[float]]] = {name: [] for name in methods}
    for i, k in enumerate(starts):
        rng = np.random.default_rng([seed, int(k), i])  # this pair's speckle and waves
        p1 = _plate_pose(m, k)
        if forward_m is None:
            k2 = k + n_f
            p2, pose2, t2 = _plate_pose(m, k2), (m.s[k2], m.g[k2], m.yaw[k2]), m.t[k2]
        else:
            p2 = p1 @ se3.planar(forward_m, 0.0, 0.0)
            pose2, t2 = (p2[0, 3], p2[1, 3], m.yaw[k]), m.t[k]
        a = scene.renderer.render(m.s[k], m.g[k], m.yaw[k], m.t[k], rng).image
        b = scene.renderer.render(*pose2, t2, rng).image
        truth = true_sonar_motion(scene.geometry, p1, p2)
        true = [truth[0, 3], truth[1, 3], float(se3.yaw_of(truth))]
        for name, method in methods.items():
            out[name].append(true + list(method(a, b)))
    return out


def by_preset(geometry: SonarGeometry, preset: Preset, mask: np.ndarray | None = None
              ) -> Register:
    def method(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
        r = register_sonar(a, b, geometry, preset, mask=mask)
        return r.x_m, r.y_m, r.dtheta_rad
    return method


def band_mask(geometry: SonarGeometry, lo: float, hi: float) -> np.ndarray:
    r = geometry.ranges_m
    return np.broadcast_to(((r >= lo) & (r < hi))[:, None], geometry.shape).copy()


# --------------------------------------------------------------------------------------------
# statistics


def bias_pct(rows: list[list[float]]) -> tuple[float, float]:
    """Forward distance error of the pairs, % of the true distance, and its standard error."""
    a = np.asarray(rows, float)
    e = a[:, 3] - a[:, 0]
    total = float(np.sum(a[:, 0]))
    return 100.0 * float(np.sum(e)) / total, 100.0 * float(np.std(e, ddof=1)) * np.sqrt(
        len(e)) / total


def yaw_bias_mdeg(rows: list[list[float]]) -> float:
    a = np.asarray(rows, float)
    return 1e3 * float(np.rad2deg(np.mean(a[:, 5] - a[:, 2])))


# --------------------------------------------------------------------------------------------
# the studies: each returns {label: rows}; labels "method|speckle|value" where they split


# The speckle of the scenes: the renderer's (the study's earlier devices, a speckle cell of N
# bins and a "smooth N bins" field, are gone with the renderer's cells; RESULTS.md keeps
# their tables, made with the earlier renderer).
SPECKLES = {"as simulated": {}}


def study_steps(name: str, starts, seed):
    out = {}
    for sp, kw in SPECKLES.items():
        scene = make_scene(name, **kw)
        rows = run_pairs(scene, starts, seed, N_F,
                         {k: by_preset(scene.geometry, p) for k, p in STEPS.items()})
        out |= {f"{k}|{sp}": v for k, v in rows.items()}
    return out


def study_bands(name: str, starts, seed):
    out = {}
    for sp, kw in SPECKLES.items():
        scene = make_scene(name, **kw)
        methods = {}
        for lo, hi in BANDS_M:
            mask = band_mask(scene.geometry, lo, hi)
            methods[f"default|{sp}|{lo}-{hi}"] = by_preset(scene.geometry, DEFAULT, mask)
            methods[f"no fixed-pattern removal|{sp}|{lo}-{hi}"] = by_preset(scene.geometry,
                                                                           NO_FPR, mask)
        out |= run_pairs(scene, starts, seed, N_F, methods)
    return out


def study_shift(name: str, starts, seed):
    out = {}
    for sp, kw in SPECKLES.items():
        scene = make_scene(name, **kw)
        methods = {"default": by_preset(scene.geometry, DEFAULT),
                   "no fixed-pattern removal": by_preset(scene.geometry, NO_FPR)}
        for d in SHIFTS_M:
            for m, rows in run_pairs(scene, starts, seed, N_F, methods, forward_m=d).items():
                out[f"{m}|{sp}|{d}"] = rows
    return out


SIM_CASES = {
    "as simulated": {},
    "speckle persistence 0.4": {"sonar": {"speckle_persistence": 0.4}},
    "speckle persistence 1.0": {"sonar": {"speckle_persistence": 1.0}},
    "texture contrast 0.1": {"world_fouling": {"contrast": 0.1}},
    "texture contrast 0.6": {"world_fouling": {"contrast": 0.6}},
    "no gain patterns, no noise floor": {"sonar": {"insonification_contrast": 0.0,
                                                   "beam_stripe_contrast": 0.0,
                                                   "noise_floor": 0.0}},
    "tilt 5 deg": {"sonar": {"tilt_deg": 5.0}},
    "tilt 20 deg": {"sonar": {"tilt_deg": 20.0}},
    "height 0.15 m": {"sonar": {"height_m": 0.15}},
    "height 0.6 m": {"sonar": {"height_m": 0.6}},
}
SIM_NF = (1, 2, 6)


def study_sim(name: str, starts, seed):
    out = {}
    for label, case in SIM_CASES.items():
        scene = make_scene(name, **case)
        out[label] = run_pairs(scene, starts, seed, N_F,
                               {"d": by_preset(scene.geometry, DEFAULT)})["d"]
    for sp, kw in SPECKLES.items():
        scene = make_scene(name, **kw)
        for n_f in SIM_NF:
            out[f"n_f = {n_f}, {sp}"] = run_pairs(scene, starts, seed, n_f,
                                                  {"d": by_preset(scene.geometry, DEFAULT)})["d"]
    return out


# --------------------------------------------------------------------------------------------
# report


def _cell(rows: list[list[float]]) -> str:
    b, se = bias_pct(rows)
    return f"{b:+.2f} +- {se:.2f}"


def _table(header: list[str], lines: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(line) + " |" for line in lines)]


METHODS = ("default", "no fixed-pattern removal")


def report_steps(res: dict) -> list[str]:
    cols = [(sc, sp) for sc in res for sp in SPECKLES]
    return _table(["`default` with", *(f"{sc}, {sp}: forward error %" for sc, sp in cols),
                   *(f"{sc}, {sp}: yaw bias mdeg/pair" for sc, sp in cols)],
                  [[k, *(_cell(res[sc][f"{k}|{sp}"]) for sc, sp in cols),
                    *(f"{yaw_bias_mdeg(res[sc][f'{k}|{sp}']):+.1f}" for sc, sp in cols)]
                   for k in STEPS])


def report_bands(res: dict) -> list[str]:
    lines = [[sc, sp, m, *(_cell(r[f"{m}|{sp}|{lo}-{hi}"]) for lo, hi in BANDS_M)]
             for sc, r in res.items() for sp in SPECKLES for m in METHODS]
    return _table(["scene", "speckle", "preset", *(f"{lo}-{hi} m" for lo, hi in BANDS_M)],
                  lines)


def report_shift(res: dict) -> list[str]:
    lines = [[sc, sp, m, *(_cell(r[f"{m}|{sp}|{d}"]) for d in SHIFTS_M)]
             for sc, r in res.items() for sp in SPECKLES for m in METHODS]
    return _table(["scene", "speckle", "preset", *(f"{100 * d:g} cm" for d in SHIFTS_M)],
                  lines)


def report_sim(res: dict) -> list[str]:
    scenes = list(res)
    labels = list(res[scenes[0]])
    return _table(["simulator", *(f"{sc}: forward error %" for sc in scenes)],
                  [[k, *(_cell(res[sc][k]) for sc in scenes)] for k in labels])


def figures(results: dict, out: Path) -> list[str]:
    """Bias against range band and measured against true shift; the Markdown links."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    links = []
    styles = {("default", "as simulated"): "o-", ("no fixed-pattern removal", "as simulated"):
              "s--"}
    if "bands" in results:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        centres = np.array([0.5 * (lo + hi) for lo, hi in BANDS_M])
        for j, (sc, r) in enumerate(results["bands"].items()):
            for i, ((m, sp), style) in enumerate(styles.items()):
                b = np.array([bias_pct(r[f"{m}|{sp}|{lo}-{hi}"]) for lo, hi in BANDS_M])
                ax.errorbar(centres + 0.08 * (4 * j + i), b[:, 0], b[:, 1], fmt=style,
                            capsize=3, label=f"{sc}, {m}, speckle {sp}")
        ax.axhspan(-0.5, 0.5, color="0.85", zorder=0, label="+-0.5 %")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("slant-range band centre (m); only that band's bins registered")
        ax.set_ylabel("forward distance error (%)")
        ax.set_ylim(-15, 15)
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "bias_by_range_band.png", dpi=110)
        plt.close(fig)
        links.append("![bias by range band](figures/bias_by_range_band.png)")
    if "shift" in results:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for sc, r in results["shift"].items():
            for (m, sp), style in styles.items():
                ratio = [100 * np.mean(np.asarray(r[f"{m}|{sp}|{d}"])[:, 3]) / d
                         for d in SHIFTS_M]
                ax.plot(100 * np.array(SHIFTS_M), ratio, style,
                        label=f"{sc}, {m}, speckle {sp}")
        ax.axhline(100, color="k", lw=0.5)
        for k in range(1, 5):  # one range bin and its multiples (the earlier speckle's cell)
            ax.axvline(100 * k * SonarGeometry().range_resolution_m, color="0.7", lw=0.5)
        ax.set_xscale("log")
        ax.set_xlabel("true forward shift (cm); grey: multiples of one range bin")
        ax.set_ylabel("mean measured / true (%)")
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "measured_vs_true_shift.png", dpi=110)
        plt.close(fig)
        links.append("![measured vs true shift](figures/measured_vs_true_shift.png)")
    return links


def write_report(results: dict, args: argparse.Namespace) -> None:
    """Rewrite RESULTS.md's tables section from the results."""
    cmd = ("python experiments/sonar_scale/study.py --scenes " + " ".join(args.scenes)
           + f" --pairs {args.pairs} --seed {args.seed}"
           + (f" --only {args.only}" if args.only else "")
           + (f" --report {args.report}" if args.report != "RESULTS.md" else ""))
    text = [f"Regenerate: `{cmd}`", ""]
    makers = {"steps": ("Preset steps, one switched off at a time", report_steps),
              "bands": ("By slant-range band (only that band's polar bins)", report_bands),
              "shift": ("By shift size (pure forward motion)", report_shift),
              "sim": ("By simulator factor (`default`)", report_sim),
              "pull": ("The pull towards zero (2 cm straight ahead unless "
                       f"\"mission pairs\"; {min(args.pairs, PULL_PAIRS)} pairs)", report_pull)}
    for study, res in results.items():
        title, make = makers[study]
        text += [f"### {title}", "", *make(res), ""]
    text += figures(results, HERE / "figures")
    path = HERE / args.report
    old = path.read_text() if path.exists() else "# Sonar scale study: results\n\n"
    start, end = "<!-- tables -->", "<!-- /tables -->"
    block = "\n".join([start, *text, end])
    if start in old:
        new = old[:old.index(start)] + block + old[old.index(end) + len(end):]
    else:
        new = old.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(new)


# --------------------------------------------------------------------------------------------
# the pull towards zero


def beam_blurred(geometry: SonarGeometry, sigma_beams: float) -> Register:
    """`default` on polar frames low-passed across beams (Gaussian, sigma in beams)."""
    k = 2 * int(np.ceil(3 * sigma_beams)) + 1

    def method(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
        blur = [cv2.GaussianBlur(x.astype(np.float32), (k, 1), sigma_beams, sigmaY=0)
                for x in (a, b)]
        r = register_sonar(*blur, geometry)
        return r.x_m, r.y_m, r.dtheta_rad
    return method


PULL_SCENES = {"persistence 1": {"sonar": {"speckle_persistence": 1.0}}}
PULL_SHIFT_M = 0.02
PULL_PAIRS = 20  # the pull study's pairs (the first of the scene's)


def study_pull(name: str, starts, seed):
    """2 cm straight ahead on the hull-fixed speckle only (no fresh speckle): `default`
    with its spectral weight's sigma, taper or coherence weight changed, and on frames
    low-passed across beams; then the mission's pairs."""
    out = {}
    for sp, kw in PULL_SCENES.items():
        scene = make_scene(name, **kw)
        g = scene.geometry
        methods = {"default (sigma 3 px)": by_preset(g, DEFAULT),
                   "sigma 1.5 px": by_preset(g, _variant(cartesian={"peak_sigma_px": 1.5})),
                   "sigma 6 px (2 pyramid levels)": by_preset(g, _variant(
                       cartesian={"peak_sigma_px": 6.0, "pyramid_levels": 2})),
                   "taper 15 %": by_preset(g, _variant(both={"taper_fraction": 0.15})),
                   "coherence weight, box 9": by_preset(g, _variant(
                       cartesian={"coherence_box": 9}))}
        methods |= {f"frames low-passed across beams, sigma {s} beams": beam_blurred(g, s)
                    for s in (0.7, 1.0, 1.5)}
        for m, rows in run_pairs(scene, starts[:PULL_PAIRS], seed, N_F, methods,
                                 forward_m=PULL_SHIFT_M).items():
            out[f"{m}|{sp}"] = rows
    for sp, kw in SPECKLES.items():
        scene = make_scene(name, **kw)
        rows = run_pairs(scene, starts[:PULL_PAIRS], seed, N_F,
                         {"default (sigma 3 px)": by_preset(scene.geometry, DEFAULT),
                          "coherence weight, box 9": by_preset(scene.geometry, _variant(
                              cartesian={"coherence_box": 9})),
                          "frames low-passed across beams, sigma 1.0 beams":
                          beam_blurred(scene.geometry, 1.0)})
        out |= {f"{m}|mission pairs, {sp}": v for m, v in rows.items()}
    return out


def report_pull(res: dict) -> list[str]:
    lines = []
    for sc, r in res.items():
        cols = sorted({k.split("|")[1] for k in r}, key=list(dict.fromkeys(
            k.split("|")[1] for k in r)).index)
        methods = list(dict.fromkeys(k.split("|")[0] for k in r))
        lines += _table([f"{sc}: `default` with", *cols],
                        [[m, *(_cell(r[f"{m}|{c}"]) if f"{m}|{c}" in r else "-"
                               for c in cols)] for m in methods])
    return lines


# --------------------------------------------------------------------------------------------
# main


def cached(work: Path, scene_name: str, study: str, seed: int, n: int) -> dict:
    path = work / f"{Path(scene_name).stem}_{study}_seed{seed}_pairs{n}.json"
    if path.exists():
        return json.loads(path.read_text())
    starts = pair_starts(make_scene(scene_name), n, seed, max((N_F, *SIM_NF)))
    rows = {"steps": study_steps, "bands": study_bands, "shift": study_shift,
            "sim": study_sim, "pull": study_pull}[study](scene_name, starts, seed)
    work.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rows))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=["weld_line_ds2", "quickstart"])
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=STUDIES)
    ap.add_argument("--work", type=Path, default=Path("/tmp/sonar_scale"))
    ap.add_argument("--report", default="RESULTS.md",
                    help="file next to this one that gets the tables (the calibration scenes': "
                         "RESULTS_calibration.md)")
    args = ap.parse_args()
    # The simulator and pull studies (many renderer variants) run on the first scene only.
    def scenes(study: str) -> list[str]:
        return args.scenes[:1] if study in ("sim", "pull") else args.scenes

    for study in (args.only,) if args.only else STUDIES:
        for sc in scenes(study):
            cached(args.work, sc, study, args.seed, args.pairs)
    # The report has every study whose results are all cached (so --only adds one).
    results = {s: {sc: cached(args.work, sc, s, args.seed, args.pairs) for sc in scenes(s)}
               for s in STUDIES
               if all((args.work / f"{Path(sc).stem}_{s}_seed{args.seed}_pairs{args.pairs}.json"
                       ).exists()
                      for sc in scenes(s))}
    write_report(results, args)


if __name__ == "__main__":
    main()
