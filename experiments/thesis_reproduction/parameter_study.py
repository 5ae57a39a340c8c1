"""Thesis parameter studies (Section 6-3: Tables 6-3 to 6-6, Fig. 6-12) on the simulated
weld-line recordings, with the registration error against ground truth next to the PSR.

The thesis tuned its pipeline by the mean PSR of one image pair per dataset. We have ground
truth, so every setting is also scored by what the odometry needs: the error of the measured
motion of each pair against the true one. Each setting is one `thesis` preset variant, varied
one parameter at a time from Table 6-7, run with ``register_sonar`` on the same seeded sample
of frame pairs per dataset (rotation on the polar images, translation on the
rotation-compensated Cartesian fans, as the odometry does).

    python experiments/thesis_reproduction/parameter_study.py --rec /tmp/thesis_repro/rec \\
        --work /tmp/param_study [--pairs 12] [--seed 0] [--only nf|mask|median|flood|cutoff]

Raw per-pair results are cached, one JSON file per dataset and setting, in
WORK/seed{S}_pairs{N}/ds{d}/; a re-run computes only the missing ones (delete the folder after
a change of the registration code). The section between ``<!-- parameters -->`` and
``<!-- /parameters -->`` of RESULTS.md is rewritten from every study whose results are all
cached; the rest of RESULTS.md is kept as it is. Figures go to figures/param_*.png.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullslam import HullSlamError
from hullslam.config.base import updated
from hullslam.config.frontend import SonarOdometryConfig
from hullslam.constraints import Odometry
from hullslam.evaluation.consistency import planar_errors
from hullslam.frontend.registration import PRESETS, ThesisParams, ThesisPreset, register_sonar
from hullslam.frontend.sonar_odometry import body_motion, forward_scale
from hullslam.geometry import se3
from hullslam.io.recording import Recording, open_recording
from hullslam.viz.parameters import StudyCurve, plot_cutoff_search, plot_parameter_study

HERE = Path(__file__).resolve().parent
DATASETS = (1, 2, 3, 4)
TABLE_67 = PRESETS["thesis"]  # the thesis's chosen values (Table 6-7)
assert isinstance(TABLE_67, ThesisPreset)
BASE_NF = 3  # the thesis's frame step
WIDTH_PX = SonarOdometryConfig().width_px  # the odometry's Cartesian fan width

# The values each study tries (thesis Section 6-3). n_f = 4 and 6 go beyond the thesis's 1-3.
NF_VALUES = (1, 2, 3, 4, 6)
MASK_PCT = (0, 1, 2, 3, 4)
MEDIAN_PX = (1, 3, 5, 7, 9, 11, 13, 15)  # the thesis's odd sizes 1-15
FLOOD_TOL = tuple(round(0.10 + 0.01 * i, 2) for i in range(21))  # 0.10 .. 0.30
CUTOFF = tuple(round(0.01 * i, 2) for i in range(1, 51))  # 0.01 .. 0.50
NO_FILTER = math.inf  # Butterworth cut-off that leaves the spectrum as it is (H = 1)
STUDIES = ("nf", "mask", "median", "flood", "cutoff")

# The thesis's numbers for its tuning datasets 1-4 (Table 6-2; its dataset 5 has no
# counterpart here). None where the thesis gives none.
THESIS_63 = {1: (400.6, 210.6, 153.3), 2: (73.8, 50.8, 37.7), 3: (99.1, 73.1, 48.0),
             4: (136.2, 92.3, 83.2)}
THESIS_64 = {1: (153.3, 172.1, 192.7, 218.8, 235.2), 2: (37.7, 40.8, 39.7, 38.8, 36.7),
             3: (48.0, 55.5, 62.6, 76.4, 93.3), 4: (83.2, 95.3, 99.2, 104.5, 109.1)}
THESIS_65 = {1: (218.8, None, 1), 2: (38.8, 44.0, 3), 3: (76.4, 89.0, 5), 4: (104.5, 149.5, 5)}
THESIS_66 = {1: (167.0, 266.6, 0.23, 0.19, 0.19), 2: (42.4, 109.8, 0.25, 0.14, 0.12),
             3: (89.0, 169.1, 0.23, 0.14, 0.13), 4: (149.5, 242.9, 0.26, 0.13, 0.16)}


# --------------------------------------------------------------------------------------------
# settings


@dataclass(frozen=True)
class Setting:
    """One registration setting: the frame step and the thesis parameters of both domains."""

    n_f: int
    cartesian: ThesisParams
    polar: ThesisParams

    @property
    def preset(self) -> ThesisPreset:
        return ThesisPreset(cartesian=self.cartesian, polar=self.polar)

    @property
    def key(self) -> str:
        """File name of the setting's cached results; equal settings share one file."""
        def part(p: ThesisParams) -> str:
            fc = "flood" if p.cutoff is None else "off" if math.isinf(p.cutoff) else \
                f"{p.cutoff:.3f}"
            return (f"m{p.median_px}-n{p.mask_fraction:.3f}-t{p.flood_tolerance:.3f}"
                    f"-k{p.butterworth_order}-fc{fc}")
        return f"nf{self.n_f}_c{part(self.cartesian)}_p{part(self.polar)}"


@dataclass(frozen=True)
class Variant:
    """A study's row: the value tried, in which image domain, and the full setting."""

    study: str
    domain: str  # "cartesian" (translation) or "polar" (rotation)
    value: float  # the varied parameter (NO_FILTER: the Butterworth filter left out)
    setting: Setting


def vary(domain: str, n_f: int = BASE_NF, **fields: object) -> Setting:
    """Table 6-7 with ``fields`` of one domain's ThesisParams replaced."""
    cart, polar = TABLE_67.cartesian, TABLE_67.polar
    if domain == "cartesian":
        cart = updated(cart, **fields)
    else:
        polar = updated(polar, **fields)
    return Setting(n_f, cart, polar)


def study_variants(study: str) -> list[Variant]:
    """Every variant of one study; Cartesian (translation) rows first, then polar ones."""
    if study == "nf":
        return [Variant(study, "cartesian", n, vary("cartesian", n_f=n)) for n in NF_VALUES]
    if study == "mask":
        return [Variant(study, "cartesian", pct, vary("cartesian", mask_fraction=pct / 100))
                for pct in MASK_PCT]
    if study == "median":
        return [Variant(study, d, s, vary(d, median_px=s)) for d in ("cartesian", "polar")
                for s in MEDIAN_PX]
    if study == "flood":
        return [Variant(study, d, t, vary(d, cutoff=t) if math.isinf(t) else
                        vary(d, flood_tolerance=t))
                for d in ("cartesian", "polar") for t in (*FLOOD_TOL, NO_FILTER)]
    if study == "cutoff":
        return [Variant(study, "cartesian", fc, vary("cartesian", cutoff=fc)) for fc in CUTOFF]
    raise HullSlamError(f"unknown study {study!r}; known: {', '.join(STUDIES)}")


# --------------------------------------------------------------------------------------------
# pairs and registrations


def sample_pairs(n_frames: int, n_pairs: int, max_step: int, rng: np.random.Generator
                 ) -> np.ndarray:
    """First frames of ``n_pairs`` pairs spread over a recording, sorted.

    The frames 0 .. n_frames - 1 - max_step (so that k1 + max_step is still a frame) are cut
    into n_pairs equal strata and one k1 is drawn uniformly in each: the pairs cover the whole
    mission, and every setting (any n_f <= max_step) uses the same first frames.
    """
    last = n_frames - 1 - max_step
    if n_pairs < 1 or last + 1 < n_pairs:
        raise HullSlamError(f"cannot draw {n_pairs} pairs {max_step} frames apart from "
                            f"{n_frames} frames")
    # Strata at least one frame wide (n_pairs <= last + 1), so every [lo, hi) holds a frame.
    edges = np.ceil(np.linspace(0, last + 1, n_pairs + 1)).astype(int)
    return np.array([rng.integers(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)])


def register_pairs(rec: Recording, frames: dict[int, np.ndarray], k1: Sequence[int],
                   setting: Setting) -> dict[str, object]:
    """Register the pairs (k1, k1 + n_f) with one setting and score them against the truth.

    The sonar motion becomes body motion as in ``run_sonar_odometry`` (the thesis's slant-range
    fans: forward motion scaled by cos(tilt), eq. B-1; lever arm exact); the errors are
    ``planar_errors`` of that motion against the ground truth (measured minus true, in the
    true body frame at the second frame).

    Returns:
        A JSON-able dict of per-pair lists (k1, k2, PSR and cut-off of the translation and
        rotation, errors x/y m and yaw rad, true step m and turn rad, time ms) and the fan
        resolution (m/px) and beam spacing (rad) that define a failure.
    """
    g = rec.geometry
    if rec.groundtruth is None:
        raise HullSlamError(f"{rec.path}: no groundtruth.csv, the study needs the true motion")
    scale_x = forward_scale(g, setting.preset)
    rows: dict[str, list] = {k: [] for k in ("k1", "k2", "psr_t", "psr_r", "fc_t", "fc_r",
                                             "time_ms")}
    constraints, times = [], []
    resolution = math.nan
    for i, a in enumerate(int(k) for k in k1):
        b = a + setting.n_f
        for k in (a, b):
            if k not in frames:
                frames[k] = rec.frame(k)
        reg = register_sonar(frames[a], frames[b], g, setting.preset, width_px=WIDTH_PX)
        b1Tb2, _ = body_motion(se3.planar(reg.x_m * scale_x, reg.y_m, reg.dtheta_rad),
                               reg.cov, (g.mount_x_m, g.mount_y_m))
        # Only the errors are used; a unit covariance keeps planar_errors' check satisfied.
        constraints.append(Odometry(2 * i, 2 * i + 1, b1Tb2, np.eye(6), "sonar"))
        times += [rec.frame_t[a], rec.frame_t[b]]
        resolution = reg.resolution_m
        for name, value in (("k1", a), ("k2", b), ("psr_t", reg.translation.psr),
                            ("psr_r", reg.rotation.psr), ("fc_t", reg.translation.fc),
                            ("fc_r", reg.rotation.fc), ("time_ms", reg.time_ms)):
            rows[name].append(value)
    err = planar_errors(constraints, rec.groundtruth.at(np.array(times)))
    return {**rows, "err_x_m": err.error[:, 0].tolist(), "err_y_m": err.error[:, 1].tolist(),
            "err_yaw_rad": err.error[:, 2].tolist(), "step_m": err.step_m.tolist(),
            "turn_rad": err.turn_rad.tolist(), "resolution_m": resolution,
            "beam_rad": float(np.mean(np.abs(np.diff(g.bearings_rad)))),
            "setting": {"n_f": setting.n_f, "cartesian": setting.cartesian.model_dump(),
                        "polar": setting.polar.model_dump()}}


def cache_dir(work: Path, seed: int, n_pairs: int, ds: int) -> Path:
    return work / f"seed{seed}_pairs{n_pairs}" / f"ds{ds}"


def run_studies(rec_root: Path, work: Path, studies: Sequence[str], n_pairs: int, seed: int
                ) -> None:
    """Compute and cache every missing (dataset, setting) result of the studies: the
    Cartesian (translation) variants of all studies first, then the polar ones."""
    variants = [v for s in studies for v in study_variants(s)]
    ordered = [v.setting for v in variants if v.domain == "cartesian"] + \
        [v.setting for v in variants if v.domain == "polar"]
    settings = list(dict.fromkeys(ordered))
    todo = [(s, ds) for s in settings for ds in DATASETS
            if not (cache_dir(work, seed, n_pairs, ds) / f"{s.key}.json").exists()]
    recs: dict[int, tuple[Recording, np.ndarray, dict[int, np.ndarray]]] = {}
    for j, (s, ds) in enumerate(todo):
        if ds not in recs:
            rec = open_recording(rec_root / f"ds{ds}")
            k1 = sample_pairs(len(rec), n_pairs, max(NF_VALUES),
                              np.random.default_rng([seed, ds]))
            recs[ds] = (rec, k1, {})
        rec, k1, frames = recs[ds]
        t0 = time.perf_counter()
        raw = register_pairs(rec, frames, k1, s)
        out = cache_dir(work, seed, n_pairs, ds)
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / f".{s.key}.json.tmp"
        tmp.write_text(json.dumps(raw))
        os.replace(tmp, out / f"{s.key}.json")
        print(f"{j + 1}/{len(todo)} ds{ds} {s.key}: {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# aggregation


@dataclass(frozen=True)
class Summary:
    """Means (and a median) over a set of pairs of one setting.

    psr: of the domain's registration (translation for Cartesian, rotation for polar rows);
    fc: mean Butterworth cut-off of that registration (cycles/px); t_err_mm: mean norm of the
    body translation error, t_med_mm its median; t_err_pct: total translation error over
    total true step, %; x_bias_pct: mean signed forward error over the mean true step, %
    (negative: the motion is under-measured); r_err_deg: mean absolute yaw error; fail:
    pairs whose translation error exceeds one fan pixel or whose yaw error exceeds one beam;
    n: pairs.
    """

    psr: float
    fc: float
    t_err_mm: float
    t_med_mm: float
    t_err_pct: float
    x_bias_pct: float
    r_err_deg: float
    fail: int
    n: int


def summarise(raws: Sequence[dict], domain: str) -> Summary:
    """The Summary of the pooled pairs of one or more cached results (same setting)."""
    def cat(name: str) -> np.ndarray:
        return np.concatenate([np.asarray(r[name], dtype=float) for r in raws])

    t_err = np.hypot(cat("err_x_m"), cat("err_y_m"))
    r_err = np.abs(cat("err_yaw_rad"))
    limit_t = np.concatenate([np.full(len(r["k1"]), r["resolution_m"]) for r in raws])
    limit_r = np.concatenate([np.full(len(r["k1"]), r["beam_rad"]) for r in raws])
    suffix = "t" if domain == "cartesian" else "r"
    return Summary(psr=float(np.mean(cat(f"psr_{suffix}"))),
                   fc=float(np.mean(cat(f"fc_{suffix}"))),
                   t_err_mm=1e3 * float(np.mean(t_err)), t_med_mm=1e3 * float(np.median(t_err)),
                   t_err_pct=100.0 * float(t_err.sum() / cat("step_m").sum()),
                   x_bias_pct=100.0 * float(cat("err_x_m").sum() / cat("step_m").sum()),
                   r_err_deg=float(np.rad2deg(np.mean(r_err))),
                   fail=int(np.sum((t_err > limit_t) | (r_err > limit_r))), n=len(t_err))


@dataclass(frozen=True)
class StudyResult:
    """Summaries of one study's variants: per dataset and pooled over the datasets."""

    variants: tuple[Variant, ...]
    per_dataset: dict[int, tuple[Summary, ...]]  # dataset -> one Summary per variant
    pooled: tuple[Summary, ...]

    def rows(self, domain: str) -> list[int]:
        return [i for i, v in enumerate(self.variants) if v.domain == domain]


def load_study(work: Path, study: str, n_pairs: int, seed: int) -> StudyResult | None:
    """The study's summaries from the cache; None if any result is missing."""
    variants = study_variants(study)
    raws: dict[int, list[dict]] = {}
    for ds in DATASETS:
        files = [cache_dir(work, seed, n_pairs, ds) / f"{v.setting.key}.json" for v in variants]
        if not all(f.exists() for f in files):
            return None
        raws[ds] = [json.loads(f.read_text()) for f in files]
    return aggregate(variants, raws)


def aggregate(variants: Sequence[Variant], raws: dict[int, list[dict]]) -> StudyResult:
    """Summaries of raw results, raws[dataset][i] belonging to variants[i]."""
    per = {ds: tuple(summarise([r], v.domain) for v, r in zip(variants, rs, strict=True))
           for ds, rs in raws.items()}
    pooled = tuple(summarise([raws[ds][i] for ds in raws], v.domain)
                   for i, v in enumerate(variants))
    return StudyResult(tuple(variants), per, pooled)


def best(result: StudyResult, rows: Sequence[int], measure: str, ds: int | None = None
         ) -> int:
    """The row (index into the variants) with the highest PSR or the lowest error
    ("psr", or "t_err_mm", "t_err_pct", "r_err_deg") per dataset, or pooled with ds None."""
    summaries = result.pooled if ds is None else result.per_dataset[ds]
    values = [getattr(summaries[i], measure) for i in rows]
    pick = int(np.argmax(values)) if measure == "psr" else int(np.argmin(values))
    return rows[pick]


# --------------------------------------------------------------------------------------------
# tables


# What "most accurate" minimises: the translation error for Cartesian parameters, the yaw
# error for polar ones (n_f: the translation error per distance, see the n_f table).
MEASURE = {"cartesian": "t_err_mm", "polar": "r_err_deg"}
DIGITS = {"t_err_mm": 2, "t_err_pct": 1, "r_err_deg": 3}


def fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def label(v: Variant) -> str:
    unit = {"nf": "n_f = {:g}", "mask": "n_m = {:g} %", "median": "S_med = {:g}",
            "flood": "T_flood = {:.2f}", "cutoff": "f_c = {:.2f}"}[v.study]
    return "no Butterworth" if math.isinf(v.value) else unit.format(v.value)


def psr_table(result: StudyResult, rows: Sequence[int], thesis: dict | None) -> list[str]:
    """Mean PSR per dataset (rows) and setting (columns), "ours (thesis)"."""
    heads = [label(result.variants[i]) for i in rows]
    lines = ["| dataset | " + " | ".join(heads) + " |", "| --- |" + " --- |" * len(rows)]
    for ds in DATASETS:
        cells = []
        for j, i in enumerate(rows):
            ours = fmt(result.per_dataset[ds][i].psr)
            ref = thesis[ds][j] if thesis is not None and j < len(thesis[ds]) else None
            cells.append(ours if ref is None else f"{ours} ({ref:.1f})")
        lines.append(f"| {ds} | " + " | ".join(cells) + " |")
    return lines


def accuracy_table(result: StudyResult, rows: Sequence[int], measure: str) -> list[str]:
    """Per setting: mean PSR, translation error per dataset and pooled, yaw error, failures;
    the most accurate setting (lowest pooled ``measure``, see ``best``) in bold."""
    top = best(result, rows, measure)
    datasets = list(result.per_dataset)
    lines = ["| setting | mean PSR | " + " | ".join(f"t err ds{ds}" for ds in datasets)
             + " | t err all (mm) | median | t err / step | forward bias | yaw err all (deg) | "
             "failures |", "| --- |" + " ---: |" * (len(datasets) + 7)]
    for i in rows:
        p = result.pooled[i]
        per = [fmt(result.per_dataset[ds][i].t_err_mm, 2) for ds in datasets]
        name = label(result.variants[i])
        cells = [f"**{name}**" if i == top else name, fmt(p.psr), *per, fmt(p.t_err_mm, 2),
                 fmt(p.t_med_mm, 2), f"{p.t_err_pct:.1f} %", f"{p.x_bias_pct:+.1f} %",
                 fmt(p.r_err_deg, 3), f"{p.fail}/{p.n}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def best_table(result: StudyResult, rows: Sequence[int], base: int, domain: str,
               thesis: dict | None, no_filter: int | None) -> list[str]:
    """Tables 6-5 / 6-6 layout: PSR without the filter, max PSR and where, with the thesis's
    values; then ours only: the most accurate value and the errors there, at the PSR optimum
    and at Table 6-7 (``base``)."""
    measure, unit = MEASURE[domain], "mm" if domain == "cartesian" else "deg"
    digits = DIGITS[measure]
    v = result.variants
    lines = ["| dataset | PSR (no filter) | max PSR | at | thesis: PSR (no filter), max PSR, "
             f"at | most accurate | its error ({unit}) | error at max PSR | error at Table "
             "6-7 |", "| --- |" + " --- |" * 8]
    for ds in DATASETS:
        s = result.per_dataset[ds]
        i_psr, i_acc = best(result, rows, "psr", ds), best(result, rows, measure, ds)
        ref = "-" if thesis is None else ", ".join(
            "-" if x is None else f"{x:g}" for x in thesis[ds][:3])
        lines.append(" | ".join([
            f"| {ds}", fmt(s[no_filter].psr), fmt(s[i_psr].psr), label(v[i_psr]), ref,
            label(v[i_acc]), fmt(getattr(s[i_acc], measure), digits),
            fmt(getattr(s[i_psr], measure), digits),
            fmt(getattr(s[base], measure), digits)]) + " |")
    return lines


UNITS = {"t_err_mm": "mm", "t_err_pct": "% of the step", "r_err_deg": "deg"}


def summary_table(results: dict[str, StudyResult | None]) -> list[str]:
    """One row per study and domain (pooled over the datasets): where the mean PSR peaks, where
    the error is lowest, and the errors there and at Table 6-7. The Butterworth-free row of
    the flood study is left out (it is not a tolerance)."""
    c67, p67 = TABLE_67.cartesian, TABLE_67.polar
    specs = (("nf", "cartesian", "n_f", BASE_NF, "t_err_pct"),
             ("mask", "cartesian", "n_m, Cartesian", 100 * c67.mask_fraction, "t_err_mm"),
             ("median", "cartesian", "S_med, Cartesian", c67.median_px, "t_err_mm"),
             ("median", "polar", "S_med, polar", p67.median_px, "r_err_deg"),
             ("flood", "cartesian", "T_flood, Cartesian", c67.flood_tolerance, "t_err_mm"),
             ("flood", "polar", "T_flood, polar", p67.flood_tolerance, "r_err_deg"),
             ("cutoff", "cartesian", "fixed f_c, Cartesian", None, "t_err_mm"))
    lines = ["| parameter | Table 6-7 | max mean PSR at | its error | most accurate | its error | "
             "error at Table 6-7 | error unit |", "| --- |" + " --- |" * 7]
    flood = results.get("flood")
    for study, domain, name, base, measure in specs:
        r = results.get(study)
        if r is None:
            continue
        rows = [i for i in r.rows(domain) if not math.isinf(r.variants[i].value)]
        i_psr, i_acc = best(r, rows, "psr"), best(r, rows, measure)
        if base is not None:
            base_label, base_error = label(r.variants[index_of(r, domain, base)]), \
                getattr(r.pooled[index_of(r, domain, base)], measure)
        else:  # Table 6-7 takes the cut-off from the flood fill
            base_label = f"flood fill, T_flood = {c67.flood_tolerance:.2f}"
            base_error = None if flood is None else getattr(
                flood.pooled[index_of(flood, "cartesian", c67.flood_tolerance)], measure)
        d = DIGITS[measure]
        lines.append(" | ".join([
            f"| {name}", base_label, label(r.variants[i_psr]),
            fmt(getattr(r.pooled[i_psr], measure), d), label(r.variants[i_acc]),
            fmt(getattr(r.pooled[i_acc], measure), d), fmt(base_error, d),
            UNITS[measure]]) + " |")
    return lines


def index_of(result: StudyResult, domain: str, value: float) -> int:
    return next(i for i, v in enumerate(result.variants)
                if v.domain == domain and (v.value == value or
                                           (math.isinf(v.value) and math.isinf(value))))


def section(results: dict[str, StudyResult | None], n_pairs: int, seed: int) -> list[str]:
    c67, p67 = TABLE_67.cartesian, TABLE_67.polar
    lines = [
        "## Parameter studies (thesis Section 6-3, Tables 6-3 to 6-6, Fig. 6-12)", "",
        f"Regenerate: `OMP_NUM_THREADS=1 python experiments/thesis_reproduction/"
        f"parameter_study.py --rec /tmp/thesis_repro/rec --work /tmp/param_study --pairs "
        f"{n_pairs} --seed {seed}` (one study: `--only nf|mask|median|flood|cutoff`).", "",
        f"The `thesis` preset varied one parameter at a time from Table 6-7 (Cartesian: n_m "
        f"{100 * c67.mask_fraction:g} %, S_med {c67.median_px}, T_flood {c67.flood_tolerance}, "
        f"k {c67.butterworth_order}; polar: {100 * p67.mask_fraction:g} %, {p67.median_px}, "
        f"{p67.flood_tolerance}, {p67.butterworth_order}; n_f {BASE_NF}). Each setting runs "
        f"`register_sonar` (rotation on the polar images, translation on the "
        f"rotation-compensated {WIDTH_PX} px Cartesian fans, as the odometry) on the same "
        f"{n_pairs} pairs per simulated weld-line dataset (one first frame drawn in each of "
        f"{n_pairs} equal parts of the mission, seed {seed}). PSR: of the translation for "
        "Cartesian parameters, of the rotation for polar ones. Errors: the body motion of "
        "each pair (as `run_sonar_odometry` makes it) against the ground truth "
        "(`evaluation.consistency.planar_errors`): t err = mean norm of the translation "
        "error (median: over the pooled pairs), t err / step = summed error over summed "
        "true motion, forward bias = mean signed error along the robot's x over the mean "
        "true step (negative: distance under-measured), yaw err = mean absolute yaw error; "
        "a failure is a pair with a "
        "translation error above one fan pixel or a yaw error above one beam. Changing a "
        "Cartesian parameter leaves the rotation as it is.",
        "",
        "The thesis's numbers (in parentheses or in their own column) are for its tuning "
        "datasets 1-4 (Table 6-2: Mineral China, OOCL Europe, Tosca, Fagelgracht; one image "
        "pair each, its dataset 5 left out), not the Chapter 7 weld-line datasets that we "
        "simulate: compare trends, not values. The thesis also tuned sequentially (Table 6-3 "
        "without mask, 6-5 with n_m = 3 % and no Butterworth filter), we vary around Table 6-7. "
        "n_m = 0 here still has the library's one-pixel soft edge (`thesis_fan_mask` shrinks "
        "by at least 1 px). The forward motion includes the cos(tilt) scaling of eq. B-1 that the "
        "odometry applies to the thesis's slant-range fans (-1.5 % of the step at 10 deg).",
        "",
        "### Summary: does the PSR-optimal setting give the most accurate motion?", "",
        "Pooled over the four datasets:", "", *summary_table(results), ""]
    r = results.get("nf")
    if r is not None:
        rows = r.rows("cartesian")
        lines += ["### Table 6-3: frame step n_f", "", "Mean PSR of the translation, ours "
                  "(thesis):", "", *psr_table(r, rows, THESIS_63), "",
                  "Accuracy (bold: lowest t err / step; a larger n_f means a longer true "
                  "step, so the error per pair alone would favour n_f = 1):", "",
                  *accuracy_table(r, rows, "t_err_pct"), ""]
    r = results.get("mask")
    if r is not None:
        rows = r.rows("cartesian")
        lines += ["### Table 6-4: edge mask n_m (Cartesian)", "", "Mean PSR, ours (thesis):",
                  "", *psr_table(r, rows, THESIS_64), "", "Accuracy:", "",
                  *accuracy_table(r, rows, "t_err_mm"), ""]
    r = results.get("median")
    if r is not None:
        lines += ["### Table 6-5: median filter S_med", ""]
        for domain, base, thesis in (("cartesian", c67.median_px, THESIS_65),
                                     ("polar", p67.median_px, None)):
            rows = r.rows(domain)
            what = "translation, Cartesian fans" if domain == "cartesian" else \
                "rotation, polar images; the thesis gives no table"
            lines += [f"{domain.capitalize()} ({what}); no filter = S_med 1:", "",
                      *best_table(r, rows, index_of(r, domain, base), domain, thesis,
                                  index_of(r, domain, 1)), "",
                      *accuracy_table(r, rows, MEASURE[domain]), ""]
        lines += ["![PSR and error vs S_med](figures/param_median.png)", ""]
    r = results.get("flood")
    rc = results.get("cutoff")
    if r is not None:
        lines += ["### Table 6-6: flood tolerance T_flood and the optimal cut-off f_c", ""]
        for domain, base, thesis in (("cartesian", c67.flood_tolerance, THESIS_66),
                                     ("polar", p67.flood_tolerance, None)):
            rows = [i for i in r.rows(domain) if not math.isinf(r.variants[i].value)]
            what = "translation" if domain == "cartesian" else "rotation; no thesis table"
            lines += [f"{domain.capitalize()} ({what}); no filter = no Butterworth filter:", "",
                      *best_table(r, rows, index_of(r, domain, base), domain,
                                  thesis, index_of(r, domain, NO_FILTER)), ""]
            if domain == "cartesian":
                lines += [*cutoff_table(r, rows, rc), ""]
            lines += [*accuracy_table(r, r.rows(domain), MEASURE[domain]), ""]
        lines += ["![PSR and error vs T_flood](figures/param_flood.png)", ""]
    if rc is not None:
        lines += ["### Fig. 6-12: PSR and error vs a fixed cut-off f_c (Cartesian)", "",
                  "![PSR and error vs f_c](figures/param_cutoff.png)", "",
                  "Red: the flood fill at T_flood 0.24, at its mean cut-off and the mean PSR "
                  "and error it gives (its cut-off differs from pair to pair).", "",
                  "Accuracy at every fifth f_c:", "",
                  *accuracy_table(rc, rc.rows("cartesian")[4::5], "t_err_mm"), ""]
    missing = [s for s in STUDIES if results.get(s) is None]
    if missing:
        lines += [f"Not run yet: {', '.join(missing)} (`--only ...`)."]
    return lines


def cutoff_table(flood: StudyResult, rows: Sequence[int], cutoff: StudyResult | None
                 ) -> list[str]:
    """Table 6-6's f_c columns: the flood-fill cut-off at the PSR-best tolerance and at Table
    6-7, the PSR-optimal fixed cut-off, and the most accurate one (ours only)."""
    base = index_of(flood, "cartesian", TABLE_67.cartesian.flood_tolerance)
    lines = ["| dataset | f_c at max-PSR T_flood | f_c at T_flood 0.24 | f_c,opt (max PSR) | "
             "thesis: T_flood, f_c, f_c,opt | most accurate f_c | t err there (mm) | "
             "at f_c,opt | at flood fill 0.24 |", "| --- |" + " --- |" * 8]
    for ds in DATASETS:
        s = flood.per_dataset[ds]
        i_psr = best(flood, rows, "psr", ds)
        ref = ", ".join(f"{x:g}" for x in THESIS_66[ds][2:])
        cells = [fmt(s[i_psr].fc, 3), fmt(s[base].fc, 3)]
        if cutoff is None:
            cells += ["-", ref, "-", "-", "-", fmt(s[base].t_err_mm, 2)]
        else:
            c_rows = cutoff.rows("cartesian")
            c = cutoff.per_dataset[ds]
            i_opt = best(cutoff, c_rows, "psr", ds)
            i_acc = best(cutoff, c_rows, "t_err_mm", ds)
            cells += [f"{cutoff.variants[i_opt].value:.2f}", ref,
                      f"{cutoff.variants[i_acc].value:.2f}", fmt(c[i_acc].t_err_mm, 2),
                      fmt(c[i_opt].t_err_mm, 2), fmt(s[base].t_err_mm, 2)]
        lines.append(f"| {ds} | " + " | ".join(cells) + " |")
    return lines


# --------------------------------------------------------------------------------------------
# figures and RESULTS.md


def curves(result: StudyResult, domain: str, error: str) -> list[StudyCurve]:
    rows = [i for i in result.rows(domain) if not math.isinf(result.variants[i].value)]
    x = np.array([result.variants[i].value for i in rows])
    return [StudyCurve(f"dataset {ds}", x,
                       np.array([result.per_dataset[ds][i].psr for i in rows]),
                       np.array([getattr(result.per_dataset[ds][i], error) for i in rows]))
            for ds in DATASETS]


def figures(results: dict[str, StudyResult | None]) -> None:
    out = HERE / "figures"
    flood, cutoff = results.get("flood"), results.get("cutoff")
    for name, xlabel in (("median", "median size S_med [px]"),
                         ("flood", "flood tolerance T_flood")):
        study = results.get(name)
        if study is not None:
            plot_parameter_study(
                [("Cartesian (translation)", curves(study, "cartesian", "t_err_mm"),
                  "translation error [mm]"),
                 ("polar (rotation)", curves(study, "polar", "r_err_deg"), "yaw error [deg]")],
                xlabel, out / f"param_{name}.png")
    if cutoff is not None:
        base = None if flood is None else index_of(flood, "cartesian",
                                                   TABLE_67.cartesian.flood_tolerance)
        flood_points = None if base is None else [
            (flood.per_dataset[ds][base].fc, flood.per_dataset[ds][base].psr,
             flood.per_dataset[ds][base].t_err_mm) for ds in DATASETS]
        plot_cutoff_search(curves(cutoff, "cartesian", "t_err_mm"), flood_points,
                           "translation error [mm]", out / "param_cutoff.png")


MARK_START, MARK_END = "<!-- parameters -->", "<!-- /parameters -->"


def replace_section(text: str, body: Sequence[str]) -> str:
    """``text`` with what lies between the parameters markers replaced by ``body`` (the
    markers appended at the end when absent); nothing else changes."""
    block = MARK_START + "\n" + "\n".join(body) + "\n" + MARK_END
    pattern = re.compile(re.escape(MARK_START) + r".*?" + re.escape(MARK_END), re.S)
    if pattern.search(text):
        return pattern.sub(lambda _: block, text, count=1)
    return text + ("" if text.endswith("\n") or not text else "\n") + "\n" + block + "\n"


def write_results(body: Sequence[str]) -> None:
    """Replace the parameters section of RESULTS.md, read and written in one go."""
    path = HERE / "RESULTS.md"
    text = replace_section(path.read_text() if path.exists() else "", body)
    tmp = path.with_name(".RESULTS.md.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rec", type=Path, required=True,
                        help="folder with the recordings ds1..ds4 (reproduce.py's WORK/rec)")
    parser.add_argument("--work", type=Path, default=Path("/tmp/param_study"),
                        help="cache folder for the raw per-setting results")
    parser.add_argument("--pairs", type=int, default=12, help="frame pairs per dataset")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pair sample")
    parser.add_argument("--only", choices=STUDIES, help="run one study only")
    args = parser.parse_args()
    chosen = STUDIES if args.only is None else (args.only,)
    try:
        run_studies(args.rec, args.work, chosen, args.pairs, args.seed)
    except HullSlamError as exc:
        sys.exit(f"error: {exc}")
    results = {s: load_study(args.work, s, args.pairs, args.seed) for s in STUDIES}
    figures(results)
    write_results(section(results, args.pairs, args.seed))


if __name__ == "__main__":
    main()
