"""Victoria Park: a table and a figure from run folders of configs/experiments/victoria_park.yaml
(it reads the folders only; it runs nothing).

    python experiments/victoria_park/report.py RUN [RUN ...] \
        --figure experiments/victoria_park/figures/victoria_park.png

Each RUN holds batch/ (gtsam's batch optimum of the constraints) and runs/LABEL/ (one back-end
each). Prints one markdown row per back-end run: poses and landmarks against the batch optimum,
time, effective sample size, and the association's precision and recall where the run made its
own. The figure: the batch trajectory and landmarks of the first RUN with every run's
trajectory over it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (experiments may plot; the library may not)

from hullslam.evaluation.estimates import read_landmarks_csv  # noqa: E402
from hullslam.trajectory import read_tum  # noqa: E402

COLUMNS = (("traj_rmse_vs_batch_m", "poses RMSE m", "{:.2f}"),
           ("traj_max_vs_batch_m", "poses max m", "{:.1f}"),
           ("landmark_rmse_vs_batch_m", "landmarks RMSE m", "{:.2f}"),
           ("time_s", "wall s", "{:.1f}"),
           ("cpu_time_s", "CPU s", "{:.1f}"),
           ("backend_update_ms_median", "update median ms", "{:.1f}"),
           ("pf_ess_min_pct", "ESS min %", "{:.1f}"),
           ("association_precision", "assoc. precision", "{:.3f}"),
           ("association_recall", "assoc. recall", "{:.3f}"),
           ("n_landmarks", "trees", "{:d}"))


def metrics(folder: Path) -> dict:
    return {k: v["value"] for k, v in json.loads((folder / "metrics.json").read_text()).items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--figure", type=Path)
    parser.add_argument("--held-out-from", type=int, default=2000,
                        help="also the poses' RMSE from this pose on (the part of the file a "
                             "noise fit on the poses before it did not see)")
    args = parser.parse_args()
    held = f"poses {args.held_out_from}+ RMSE m"
    print("| run | " + " | ".join(c[1] for c in COLUMNS) + f" | {held} |")
    print("| --- " * (len(COLUMNS) + 2) + "|")
    for run in args.runs:
        b = metrics(run / "batch")
        print(f"| {run.name}/batch | 0 | 0 | 0 | {b['time_s']:.1f} | "
              f"{b['cpu_time_s']:.1f} |" + " |" * (len(COLUMNS) - 4))
        batch = read_tum(run / "batch" / "trajectory_est.tum").position[args.held_out_from:]
        for child in sorted((run / "runs").iterdir()):
            m = metrics(child)
            cells = [fmt.format(m[k]) if m.get(k) is not None else "" for k, _, fmt in COLUMNS]
            est = read_tum(child / "trajectory_est.tum").position[args.held_out_from:]
            rmse = float(np.sqrt(np.mean(np.sum((est - batch) ** 2, axis=1))))
            print(f"| {run.name}/{child.name} | " + " | ".join(cells) + f" | {rmse:.2f} |")
    if args.figure is None:
        return
    first = args.runs[0]
    batch = read_tum(first / "batch" / "trajectory_est.tum")
    trees, _ = read_landmarks_csv(first / "batch" / "landmarks.csv")
    fig, ax = plt.subplots(figsize=(9, 7))
    ax.plot(batch.position[:, 0], batch.position[:, 1], "k-", lw=1.2, label="gtsam batch")
    ax.plot([p[0] for p in trees.values()], [p[1] for p in trees.values()], "k+", ms=6,
            label="trees (batch)")
    for run in args.runs:
        for child in sorted((run / "runs").iterdir()):
            est = read_tum(child / "trajectory_est.tum")
            ax.plot(est.position[:, 0], est.position[:, 1], lw=0.8,
                    label=f"{run.name}/{child.name}: "
                          f"{metrics(child)['traj_rmse_vs_batch_m']:.1f} m RMSE")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Victoria Park: particle filter against gtsam's batch optimum")
    ax.legend(fontsize=7, loc="best")
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=130, bbox_inches="tight")


if __name__ == "__main__":
    main()
