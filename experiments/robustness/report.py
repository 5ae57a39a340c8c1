"""Tables and figures of the robustness sweep (experiments/robustness) from its sweep folder.

    python experiments/robustness/report.py /tmp/robustness [MORE_SWEEPS ...] [--out DIR]

Reads only the sweeps' run folders (DIR/cells.csv, DIR/cells/<id>/runs/<label>/metrics.json);
writes tables.md (per scene and realism variant: ATE and final error build-up of each
back-end, mean and sd over the seeds, and fused / best single source, the mean and the worst
seed) and figures/<part>.png (ATE against strength, per scene, one figure per realism part).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (experiments may plot; the library may not)
import numpy as np  # noqa: E402
import yaml  # noqa: E402

HERE = Path(__file__).resolve().parent
BACKENDS = ("isam2", "isam2_before", "sonar_only", "wheels_only", "dead_reckoning")
FUSED = ("isam2", "isam2_before")  # iSAM2 now, and with the wheel scale as it was before
SINGLE = ("sonar_only", "wheels_only")  # the single sources the fused estimate must beat
PARTS = ("wheels", "body", "hull", "depth", "timing", "calibration", "all")
GOAL = 0.8  # fused ATE at most this times the best single source's


def variant(overrides: list[str]) -> tuple[str, float]:
    """(realism part or "all" or "ideal", strength) of a cell's dataset overrides."""
    values = dict(o.split("=", 1) for o in overrides)
    if values.get("realism.profile") != "realistic":
        return "ideal", 0.0
    sources = yaml.safe_load(values.get("realism.sources", "null"))
    part = "all" if sources is None else "+".join(sources)
    return part, float(values.get("realism.strength", 1.0))


def load(sweeps: list[Path]) -> dict[tuple[str, str, float], list[dict[str, dict[str, float]]]]:
    """(scene, part, strength) -> per seed {back-end: {ate_cm, ebu_pct}} of the done cells."""
    out: dict = defaultdict(list)
    for sweep in sweeps:
        with open(sweep / "cells.csv") as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            runs = sweep / "cells" / row["id"] / "runs"
            if not all((runs / b / "metrics.json").exists() for b in BACKENDS):
                continue
            metrics = {b: json.loads((runs / b / "metrics.json").read_text()) for b in BACKENDS}
            scene = Path(row["dataset.scenario"]).stem
            part, strength = variant(json.loads(row["dataset.overrides"]))
            out[(scene, part, strength)].append({
                b: {"ate_cm": 100.0 * m["ate_rmse_m"]["value"],
                    "ebu_pct": m["ebu_final_pct"]["value"]} for b, m in metrics.items()})
    return out


def ratio(seed: dict[str, dict[str, float]], fused: str = "isam2") -> float:
    """A seed's fused ATE over the best single source's."""
    return seed[fused]["ate_cm"] / min(seed[b]["ate_cm"] for b in SINGLE)


def ms(values: list[float], nd: int = 1) -> str:
    """Mean +- sample sd (the mean alone for one value)."""
    sd = f" +- {np.std(values, ddof=1):.{nd}f}" if len(values) > 1 else ""
    return f"{np.mean(values):.{nd}f}{sd}"


def _order(data: dict, scene: str) -> list[tuple[str, str, float]]:
    return sorted((k for k in data if k[0] == scene),
                  key=lambda k: (k[2] > 0, PARTS.index(k[1]) if k[1] in PARTS else 99, k[2]))


def summary(data: dict) -> str:
    """One row per cell: the ATE (cm) of each back-end and the fused / best single ratios."""
    lines = ["| scene | realism | strength | seeds | " + " | ".join(BACKENDS) + " | " +
             " | ".join(f"{f} / best single (mean, worst)" for f in FUSED) + " |",
             "|" + " --- |" * (4 + len(BACKENDS) + len(FUSED))]
    for scene in sorted({k[0] for k in data}):
        for key in _order(data, scene):
            seeds = data[key]
            lines.append(f"| {scene} | {key[1]} | {key[2]:g} | {len(seeds)} | " + " | ".join(
                ms([s[b]["ate_cm"] for s in seeds]) for b in BACKENDS) + " | " + " | ".join(
                f"{np.mean(r):.2f}, {max(r):.2f}" for r in
                ([ratio(s, f) for s in seeds] for f in FUSED)) + " |")
    return "\n".join(lines) + "\n"


def tables(data: dict) -> str:
    lines = ["## Summary: ATE RMSE (cm)", "", summary(data), "## Per scene", ""]
    for scene in sorted({k[0] for k in data}):
        lines += [f"### {scene}", "",
                  "| realism | strength | seeds | " + " | ".join(
                      f"{b} ATE cm" for b in BACKENDS) + " | " + " | ".join(
                      f"{b} EBU %" for b in BACKENDS) + " | " + " | ".join(
                      f"{b} / best single: mean, worst" for b in FUSED) + " | goal (isam2) |",
                  "|" + " --- |" * (3 + 2 * len(BACKENDS) + len(FUSED) + 1)]
        for key in _order(data, scene):
            seeds = data[key]
            r = {f: [ratio(s, f) for s in seeds] for f in FUSED}
            lines.append(
                f"| {key[1]} | {key[2]:g} | {len(seeds)} | "
                + " | ".join(ms([s[b]["ate_cm"] for s in seeds]) for b in BACKENDS) + " | "
                + " | ".join(ms([s[b]["ebu_pct"] for s in seeds], 2) for b in BACKENDS) + " | "
                + " | ".join(f"{np.mean(r[f]):.2f}, {max(r[f]):.2f}" for f in FUSED)
                + f" | {'met' if max(r['isam2']) <= GOAL else 'NOT met'} |")
        lines.append("")
    return "\n".join(lines)


def figures(data: dict, out: Path) -> list[Path]:
    """figures/<part>.png: ATE (top) and final error build-up (bottom) of every back-end
    against the part's strength (0 = the ideal world), one column per scene."""
    (out / "figures").mkdir(parents=True, exist_ok=True)
    scenes = sorted({k[0] for k in data})
    rows = (("ate_cm", "ATE RMSE, cm"), ("ebu_pct", "final error build-up, %"))
    written = []
    for part in PARTS:
        if not any(k[1] == part for k in data):
            continue
        fig, axes = plt.subplots(len(rows), len(scenes), figsize=(5.2 * len(scenes), 7.0),
                                 squeeze=False)
        for col, scene in enumerate(scenes):
            keys = sorted([k for k in data if k[0] == scene and k[1] in (part, "ideal")],
                          key=lambda k: k[2])
            if not keys:
                continue
            x = [k[2] for k in keys]
            n = min(len(data[k]) for k in keys)
            for (metric, label), ax in zip(rows, axes[:, col], strict=True):
                for b in BACKENDS:
                    values = [[s[b][metric] for s in data[k]] for k in keys]
                    ax.errorbar(x, [np.mean(v) for v in values], yerr=[np.std(v) for v in values],
                                marker="o", capsize=3, label=b)
                ax.set_yscale("log")
                ax.set_xticks(x)
                ax.set_xlabel("realism strength (0 = ideal)")
                ax.set_ylabel(label)
                ax.set_title(f"{scene}: {part} ({n} seed{'s' if n > 1 else ''} per point)",
                             fontsize=9)
                ax.grid(True, which="both", alpha=0.3)
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        path = out / "figures" / f"{part}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+",
                        help="the sweep folders (hullslam sweep --out)")
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args()
    data = load(args.sweeps)
    if not data:
        raise SystemExit(f"{', '.join(map(str, args.sweeps))}: no finished cells")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tables.md").write_text(tables(data))
    figures(data, args.out)
    worst = max(ratio(s) for seeds in data.values() for s in seeds)
    print(f"{sum(len(v) for v in data.values())} cells; worst fused / best single "
          f"{worst:.2f} (goal {GOAL}); {'met' if worst <= GOAL else 'not met'}"
          + ("" if math.isfinite(worst) else " (a run without a finite ATE)"))


if __name__ == "__main__":
    main()
