"""``hullslam run`` on one of gtsam's planar example files (``dataset: {gtsam: FILE}``): the
file's constraints stream into every back-end keyframe by keyframe (keyframe k = pose k, no
front-ends), and each run is compared with gtsam's batch optimisation of the same constraints.

RUN/ (one back-end) or RUN/runs/LABEL/ (``backends:``) holds config.yaml, run.json,
trajectory_est.tum (pose k at time k s, z = 0, the back-end's ``estimate()``; any other
estimate it reports as trajectory_NAME.tum), landmarks.csv, diagnostics.csv, associations.csv
(a back-end's own data association: every sighting's keyframe, the id in the file and the
landmark it was given) and metrics.json: the poses' and landmarks' distance to the batch
optimum (``traj_rmse_vs_batch_m``, ``landmark_rmse_vs_batch_m``, ...), the association's
pairwise precision and recall against the file's ids, the back-end's time. RUN/batch/ holds
the batch optimum as trajectory_est.tum and landmarks.csv and its time (metrics.json).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from hullslam import HullSlamError
from hullslam.backend import Backend, make_backend
from hullslam.backend.base import BackendContext
from hullslam.backend.gtsam_datasets import (
    PlanarGraph,
    PlanarSolution,
    VictoriaParkNoise,
    example_graph,
    planar,
    planar_optimum,
)
from hullslam.config.base import dump_yaml
from hullslam.constraints import Keyframe, PosePrior
from hullslam.evaluation.estimates import write_landmarks_csv
from hullslam.evaluation.metrics import write_metrics
from hullslam.frontend.base import KeyframeEvent
from hullslam.geometry.se3 import wrap_angle
from hullslam.io.run import RunWriter
from hullslam.pipeline.config import SOURCE_NAMES, DatasetConfig, ExperimentConfig
from hullslam.pipeline.loop import BackendRun, Progress, no_progress, run_backends
from hullslam.pipeline.output import write_associations, write_diagnostics
from hullslam.trajectory import Trajectory, write_tum
from hullslam.types import Metric

SOURCE = "file"  # the one "front-end": the file's constraints of each pose


def load_graph(dataset: DatasetConfig) -> PlanarGraph:
    """The dataset's example file as constraints per pose (its noise applied)."""
    noise = dataset.noise
    return example_graph(dataset.gtsam, dataset.poses, VictoriaParkNoise(
        noise.bearing_sigma_rad, noise.range_sigma_m, noise.odometry_yaw_scale))


def run_graph(config: ExperimentConfig, out: Path | str, progress: Progress = no_progress
              ) -> str:
    """``hullslam run`` for a ``dataset: {gtsam: ...}`` experiment (module docstring).

    Returns a summary (one line per back-end). Raises HullSlamError for a source switched on:
    the file has no sensors for a front-end to read.
    """
    on = [n for n in SOURCE_NAMES if getattr(config.sources, n)]
    if on:
        raise HullSlamError(f"sources.{on[0]}: dataset.gtsam is a file of constraints, with no "
                            "sensor data for a front-end; leave the sources out")
    graph = load_graph(config.dataset)
    prior = next(c for c in graph.per_key[0] if isinstance(c, PosePrior))
    members = config.per_backend() or ((config.backend.name, config),)
    seed = config.seed or 0
    lines = []
    with RunWriter(out) as run:
        t0, c0 = time.perf_counter(), time.process_time()
        batch = planar_optimum(graph)
        _write_solution(run, "batch/", batch, time.perf_counter() - t0,
                        time.process_time() - c0)
        for i, (label, member) in enumerate(members):
            rng = np.random.default_rng(np.random.SeedSequence([seed, i]))
            backend = make_backend(member.backend, BackendContext(rng=rng))
            r = BackendRun(label, backend, (SOURCE,))
            t0, c0 = time.perf_counter(), time.process_time()
            run_backends(_events(graph, prior, progress), [r], lambda t_s: prior)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            folder = "" if not config.backends else f"runs/{label}/"
            metrics = _write_backend(run, folder, member, backend, np.asarray(r.update_ms),
                                     elapsed, cpu, batch)
            rmse = metrics["traj_rmse_vs_batch_m"].value
            lines.append(f"{folder or label}: {len(graph.per_key)} poses in {elapsed:.1f} s, "
                         f"{rmse:.3f} m RMSE from the batch optimum")
        run.path("config.yaml").write_text(dump_yaml(config))
        run.write_run_json(seed=seed, timings_s={"batch": batch.time_s},
                           recording=graph.name, runs=[label for label, _ in members])
        run.commit()
    return "\n".join(lines)


def _events(graph: PlanarGraph, prior: PosePrior, progress: Progress
            ) -> Iterator[KeyframeEvent]:
    """One event per pose: its constraints but the start prior (``run_backends`` adds it)."""
    for k in progress(range(len(graph.per_key)), len(graph.per_key), "poses"):
        cs = [c for c in graph.per_key[k] if c is not prior]
        yield KeyframeEvent(Keyframe(k, float(k)), None, {SOURCE: cs})


def _trajectory(poses: np.ndarray) -> Trajectory:
    """(K, 3) x, y, theta as a trajectory with pose k at time k."""
    half = 0.5 * poses[:, 2]
    quat = np.column_stack([np.zeros((len(poses), 2)), np.sin(half), np.cos(half)])
    xyz = np.column_stack([poses[:, :2], np.zeros(len(poses))])
    return Trajectory(np.arange(len(poses), dtype=float), xyz, quat, "world")


def _write_solution(run: RunWriter, folder: str, s: PlanarSolution, time_s: float,
                    cpu_s: float) -> None:
    write_tum(run.path(f"{folder}trajectory_est.tum"), _trajectory(s.poses))
    if s.landmarks:
        write_landmarks_csv(run.path(f"{folder}landmarks.csv"),
                            {k: np.append(v, 0.0) for k, v in s.landmarks.items()})
    write_metrics(run.path(f"{folder}metrics.json"), {
        "time_s": Metric(time_s, "s"), "cpu_time_s": Metric(cpu_s, "s"),
        "lm_time_s": Metric(s.lm_time_s, "s"),
        "graph_error": Metric(s.error, "")})


def _write_backend(run: RunWriter, folder: str, config: ExperimentConfig, backend: Backend,
                   update_ms: np.ndarray, elapsed_s: float, cpu_s: float,
                   batch: PlanarSolution) -> dict[str, Metric]:
    est = backend.estimate()
    poses = planar(est.wTb)
    d = np.linalg.norm(poses[:, :2] - batch.poses[:, :2], axis=1)
    yaw = np.abs(wrap_angle(poses[:, 2] - batch.poses[:, 2]))
    metrics = {"n_keyframes": Metric(len(poses), ""),
               "traj_rmse_vs_batch_m": Metric(float(np.sqrt(np.mean(d ** 2))), "m"),
               "traj_max_vs_batch_m": Metric(float(d.max()), "m"),
               "traj_final_vs_batch_m": Metric(float(d[-1]), "m"),
               "heading_rmse_vs_batch_deg": Metric(float(np.rad2deg(np.sqrt(np.mean(yaw ** 2)))),
                                                   "deg")}
    common = sorted(set(est.landmarks) & set(batch.landmarks))
    if common:
        dl = np.array([np.linalg.norm(est.landmarks[j][:2] - batch.landmarks[j]) for j in common])
        metrics |= {"landmark_rmse_vs_batch_m": Metric(float(np.sqrt(np.mean(dl ** 2))), "m"),
                    "landmark_max_vs_batch_m": Metric(float(dl.max()), "m"),
                    "n_landmarks_vs_batch": Metric(len(common), "")}
    metrics |= {"n_landmarks": Metric(len(est.landmarks), ""),
                "time_s": Metric(elapsed_s, "s"),
                "cpu_time_s": Metric(cpu_s, "s"),
                "batch_time_s": Metric(batch.time_s, "s"),
                "backend_update_ms_median": Metric(float(np.median(update_ms)), "ms"),
                "backend_update_ms_p95": Metric(float(np.percentile(update_ms, 95)), "ms"),
                "backend_update_ms_max": Metric(float(update_ms.max()), "ms"),
                "backend_warnings": Metric(len(backend.warnings), "")}
    diagnostics = backend.diagnostics()
    metrics |= diagnostics.metrics
    if diagnostics.associations:
        metrics |= write_associations(run.path(f"{folder}associations.csv"),
                                      diagnostics.associations)
    write_tum(run.path(f"{folder}trajectory_est.tum"), _trajectory(poses))
    for name, other in diagnostics.estimates.items():
        write_tum(run.path(f"{folder}trajectory_{name}.tum"), _trajectory(planar(other.wTb)))
    if est.landmarks:
        write_landmarks_csv(run.path(f"{folder}landmarks.csv"), est.landmarks, est.landmark_cov)
    write_diagnostics(run.path(f"{folder}diagnostics.csv"), est, diagnostics.per_keyframe)
    write_metrics(run.path(f"{folder}metrics.json"), metrics)
    if folder:
        run.path(f"{folder}config.yaml").write_text(dump_yaml(config))
    return metrics
