"""Back-end comparison: a table and a figure from a finished sweep folder (reads run folders
only; runs nothing).

    python experiments/backend_comparison/report.py DIR \
        --figure experiments/backend_comparison/figures/backend_comparison.png

DIR is ``hullslam sweep experiments/backend_comparison/sweep.yaml --out DIR``: cells.csv names
each cell's scenario and seed, DIR/cells/ID/runs/LABEL/metrics.json holds each back-end's
metrics. Prints, per scenario and back-end, mean +- sample std over the seeds (and the worst)
of the ATE, the final error build-up, the heading error, the NEES of the end-of-run marginals
and of the filter's cloud when each keyframe was added, the update time and peak memory.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (experiments may plot; the library may not)

LABELS = ("isam2", "pf_100", "pf_300", "pf_500", "pf_1000", "dead_reckoning")
COLUMNS = (("ate_rmse_m", "ATE RMSE m", 3), ("ebu_final_pct", "EBU final %", 2),
           ("heading_error_max_deg", "heading max deg", 2), ("nees_mean", "NEES (end)", 2),
           ("nees_filtered_mean", "NEES (filtered)", 2),
           ("backend_update_ms_median", "update median ms", 1),
           ("peak_memory_mb", "peak MB", 0))


def cells(sweep: Path) -> dict[str, list[Path]]:
    """Scenario name (the grid's ``dataset.scenario``, else the base experiment's name) ->
    its cells' folders (done ones), in cells.csv order."""
    out: dict[str, list[Path]] = {}
    with open(sweep / "cells.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["status"] == "done":
                name = (Path(row["dataset.scenario"]).stem if "dataset.scenario" in row
                        else json.loads((sweep / "sweep.json").read_text())["name"])
                out.setdefault(name, []).append(sweep / "cells" / row["id"])
    return out


def labels(folders: list[Path]) -> list[str]:
    """The back-end runs of the cells, in LABELS order, then any others."""
    present = sorted(p.name for p in (folders[0] / "runs").iterdir())
    return [lb for lb in LABELS if lb in present] + [lb for lb in present if lb not in LABELS]


def values(folders: list[Path], label: str, name: str) -> np.ndarray:
    out = []
    for cell in folders:
        m = json.loads((cell / "runs" / label / "metrics.json").read_text())
        v = m.get(name, {}).get("value")
        if v is not None:
            out.append(float(v))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--figure", type=Path)
    args = parser.parse_args()
    by_scenario = cells(args.sweep)
    print("| scenario | back-end | " + " | ".join(c[1] for c in COLUMNS) + " |")
    print("| --- " * (len(COLUMNS) + 2) + "|")
    for scenario, folders in by_scenario.items():
        for label in labels(folders):
            cells_ = []
            for name, _, digits in COLUMNS:
                v = values(folders, label, name)
                if not v.size:
                    cells_.append("")
                    continue
                worst = v[np.argmax(np.abs(v))]
                std = v.std(ddof=1) if v.size > 1 else 0.0
                cells_.append(f"{v.mean():.{digits}f} +- {std:.{digits}f} ({worst:.{digits}f})")
            print(f"| {scenario} ({len(folders)} seeds) | {label} | " + " | ".join(cells_) + " |")
    if args.figure is None:
        return
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    names = labels(next(iter(by_scenario.values())))
    x = np.arange(len(names))
    width = 0.8 / len(by_scenario)
    for i, (scenario, folders) in enumerate(by_scenario.items()):
        for ax, (name, title) in zip(axes, (("ate_rmse_m", "ATE RMSE (m)"),
                                            ("backend_update_ms_median",
                                             "update time per keyframe, median (ms)"),
                                            ("nees_filtered_mean",
                                             "NEES of the filtered cloud (3 = consistent)")),
                                     strict=True):
            v = [values(folders, label, name) for label in names]
            mean = [a.mean() if a.size else np.nan for a in v]
            std = [a.std(ddof=1) if a.size > 1 else 0.0 for a in v]
            ax.bar(x + i * width, mean, width, yerr=std, capsize=3,
                   label=f"{scenario} ({len(folders)} seeds)")
            ax.set_title(title, fontsize=9)
            ax.set_xticks(x + 0.4 - width / 2, names, rotation=20, fontsize=8)
    axes[0].set_yscale("log")
    axes[2].axhline(3.0, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=7)
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120, bbox_inches="tight")


if __name__ == "__main__":
    main()
