"""``hullslam run`` and ``hullslam odometry``: a dataset through the online loop into a run
folder (or, with several back-ends, one per back-end and their comparison)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from hullslam import HullSlamError
from hullslam.backend import make_backend
from hullslam.config.backend import Isam2Config, ParticleFilterConfig
from hullslam.config.base import dump_yaml
from hullslam.evaluation.compare import compare_runs
from hullslam.evaluation.metrics import write_metrics
from hullslam.evaluation.odometry import odometry_metrics
from hullslam.frontend import FRONTENDS, Frontend
from hullslam.frontend.base import SensorFault
from hullslam.frontend.faults import fault_summary
from hullslam.frontend.sonar_odometry import registration_table, run_sonar_odometry
from hullslam.frontend.wheel_odometry import WheelKeyframes, WheelModel
from hullslam.io.csvio import write_rows
from hullslam.io.recording import open_recording
from hullslam.io.run import RunWriter, machine_load, peak_memory_mb
from hullslam.pipeline import sources as src
from hullslam.pipeline.config import SOURCE_NAMES, ExperimentConfig, FrontendConfig
from hullslam.pipeline.dataset import Dataset, open_dataset
from hullslam.pipeline.graph import run_graph
from hullslam.pipeline.loop import (
    BackendRun,
    EveryNthFrame,
    Keyframer,
    Progress,
    keyframe_events,
    no_progress,
    run_backends,
)
from hullslam.pipeline.output import (
    BackendResult,
    mission_faults,
    summary_line,
    write_backend_run,
    write_report,
)
from hullslam.trajectory import write_tum
from hullslam.types import Metric
from hullslam.viz.compare import write_comparison
from hullslam.viz.odometry import plot_psr, plot_velocity
from hullslam.viz.run import plot_error_vs_distance, plot_plate_trajectory, plot_timing_histograms


@contextmanager
def threads(n: int) -> Iterator[None]:
    """OpenCV and the BLAS limited to ``n`` threads for a run (0: their own choice)."""
    cv2.setNumThreads(n if n > 0 else -1)  # OpenCV: -1 is its default, 0 would be serial
    if n == 0:
        yield
        return
    with threadpool_limits(limits=n):
        yield


def _frontend(name: str, config: ExperimentConfig, dataset: Dataset) -> Frontend:
    cls = FRONTENDS[name]
    section = None if cls.config_key is None else getattr(config.frontend, cls.config_key)
    return cls.create(section, dataset.frontend_context(config.sources))


def keyframer(config: ExperimentConfig, dataset: Dataset, sonar: bool) -> Keyframer:
    """Keyframes at the sonar pair boundaries (every n_f-th frame) when the sonar is used,
    else chosen among the frames by the back-end's keyframe policy from the wheel rates."""
    if sonar:
        return EveryNthFrame(config.frontend.sonar_odometry.n_f)
    if dataset.recording.wheels is None:
        raise HullSlamError(f"{dataset.recording.path}: without sonar odometry the "
                                "keyframes are chosen from the wheel odometry, which needs "
                                "wheels.csv")
    return WheelKeyframes(WheelModel.from_config(dataset.robot, dataset.sensors.wheels),
                          config.backend.keyframes)


def _backend_run(member: src.Member, sources: tuple[str, ...], dataset: Dataset,
                 index: int, notes: list[str]) -> BackendRun:
    """The member's back-end on the dataset, with its own random stream (seeded from the
    experiment's seed and its index among the back-ends)."""
    bcfg = member.config.backend
    if isinstance(bcfg, Isam2Config | ParticleFilterConfig) and "imu" in sources and \
            dataset.hull is None and bcfg.imu.gravity:
        # Gravity is -z of the ship frame; without the hull the world is the plate frame.
        bcfg = bcfg.model_copy(update={"imu": bcfg.imu.model_copy(update={"gravity": False})})
        notes.append(f"no hull.yaml: the IMU gravity direction is off for {member.label} (the "
                     "world is the plate frame)")
    seed = member.config.seed if member.config.seed is not None else (dataset.seed or 0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    stages = {n: _frontend(n, member.config, dataset) for n in sources
              if FRONTENDS[n].per_backend}
    return BackendRun(member.label, make_backend(bcfg, dataset.backend_context(rng)),
                      tuple(n for n in sources if not FRONTENDS[n].per_backend), stages,
                      online=[] if member.config.evaluation.online else None)


def run_experiment(config: ExperimentConfig, out: Path | str,
                   progress: Progress = no_progress, base_dir: Path | str = ".") -> str:
    """``hullslam run``: dataset -> front-ends -> back-end(s), online -> evaluation -> a run
    folder.

    One back-end (``backend:``): RUN is its run folder. Several (``backends:``): the dataset
    is read or simulated once, each front-end runs once, every back-end gets the identical
    constraint stream (the sources it uses) as it is made and writes RUN/runs/LABEL/, and RUN
    itself holds config.yaml, run.json (the shared stages) and the comparison of the runs
    (what ``hullslam compare RUN/runs/*`` writes). RUN appears only when complete.

    A ``dataset: {gtsam: FILE}`` streams that file's constraints into the back-ends instead
    (``hullslam.pipeline.graph.run_graph``).

    base_dir: the experiment file's folder, against which relative dataset paths resolve.
    Returns a summary (one line per back-end). Raises HullSlamError for what the user can fix,
    at start-up where possible (an enabled source a back-end would drop, both or no datasets).
    """
    if config.dataset.gtsam is not None:  # a constraint file: no sensors, no front-ends
        return run_graph(config, out, progress)
    config = config.model_copy(update={"dataset": config.dataset.resolved(base_dir)})
    members = src.members(config)
    with threads(config.frontend.threads), RunWriter(out) as run:
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        dataset = open_dataset(config.dataset, config.sources, config.seed, run)
        timings["dataset"] = time.perf_counter() - t0
        use, notes = src.available(dataset.kinds, str(dataset.recording.path), members)
        notes = [*dataset.recording.notes, *dataset.notes, *notes]
        own = set().union(*(m.own for m in members))
        taken = {m.label: tuple(n for n in FRONTENDS if m.takes(n, use)) for m in members}
        shared_names = [n for n in FRONTENDS if (n in own or use.get(n)) and
                        not FRONTENDS[n].per_backend]
        shared = {n: _frontend(n, config, dataset) for n in shared_names}
        runs, run_notes = [], []
        for i, m in enumerate(members):
            run_notes.append([])
            runs.append(_backend_run(m, taken[m.label], dataset, i, run_notes[-1]))
        keys = keyframer(members[0].config, dataset, "sonar" in shared)
        listeners = [s for r in runs for s in r.stages.values()]
        t0 = time.perf_counter()
        events = keyframe_events(dataset.recording, shared, keys, listeners, progress, timings)
        n = run_backends(events, runs, dataset.start_prior)
        timings["loop"] = time.perf_counter() - t0
        summaries = {name: fe.summary() for name, fe in shared.items()}
        faults = mission_faults(dataset, summaries.values())
        if not config.backends:
            m, r = members[0], runs[0]
            result = _write(run, m, r, taken[m.label], summaries, dataset, config,
                            f"{config.name}: {m.config.backend.name} on "
                            f"{dataset.recording.path.name}", [*notes, *run_notes[0]], timings,
                            faults)
            run.commit()
            return summary_line(result, n) + _faults_clause(faults)

        ds = config.dataset
        where = ds.scenario.name if ds.scenario is not None else ds.recording.name
        keyframes = ("the sonar pair times" if "sonar" in shared else
                     "chosen from the wheel odometry by the keyframe policy")
        results = []
        for m, r, extra in zip(members, runs, run_notes, strict=True):
            # Its config.yaml: this back-end, with exactly the sources it took switched on.
            saved = m.config.model_copy(update={"sources": m.config.sources.model_copy(
                update={s: s in taken[m.label] for s in SOURCE_NAMES})})
            with RunWriter(run.path(f"runs/{m.label}")) as child:
                results.append(_write(
                    child, m, r, taken[m.label], summaries, dataset, saved,
                    f"{config.name}: {m.label} on {where}",
                    [*notes, *extra, f"one of {len(members)} back-ends of experiment "
                     f"'{config.name}': they share the keyframes ({keyframes}) and the "
                     "constraint stream"], timings, faults))
                child.commit()
            timings |= {f"{m.label}/{k}": results[-1].timings_s[k]
                        for k in ("backend", "evaluation")}
        t0 = time.perf_counter()
        comparison = compare_runs([run.tmp / "runs" / m.label for m in members])
        write_comparison(comparison, run.tmp, f"{config.name}: {len(members)} back-ends on "
                                              f"{where}")
        timings["comparison"] = time.perf_counter() - t0
        run.path("config.yaml").write_text(dump_yaml(config))
        run.write_run_json(seed=dataset.seed, timings_s=timings, recording=dataset.where,
                           sources=list(shared), notes=notes,
                           sensor_faults=[str(f) for f in faults],
                           runs=[m.label for m in members])
        run.commit()
    return "\n".join([f"{len(members)} back-ends on {n} keyframes, comparison in report.html"
                      + _faults_clause(faults),
                      *(f"  runs/{r.label}: {summary_line(r, n)}" for r in results)])


def _faults_clause(faults: list[SensorFault]) -> str:
    """The summary's clause on the mission's sensor faults ("" without any)."""
    return f"; {fault_summary(faults)}" if faults else ""


def _write(run: RunWriter, member: src.Member, r: BackendRun, taken: tuple[str, ...],
           summaries: dict, dataset: Dataset, saved: ExperimentConfig, title: str,
           notes: list[str], timings: dict[str, float], faults: list[SensorFault]
           ) -> BackendResult:
    """One back-end's run folder; ``timings``: the shared stages, of which it lists the
    front-ends it took, then its own back-end and stage times."""
    used = tuple(n for n in taken if n not in member.own) + tuple(sorted(member.own))
    own_timings = {k: v for k, v in timings.items()
                   if not k.startswith("frontend_") or k.removeprefix("frontend_") in taken}
    own_timings["backend"] = float(np.sum(r.update_ms)) / 1e3
    own_timings |= {f"stage_{k}": v for k, v in r.stage_s.items()}
    return write_backend_run(run, r.label, r.backend, used,
                             [summaries[n] for n in taken if n in summaries] +
                             [s.summary() for s in r.stages.values()],
                             np.asarray(r.update_ms), dataset, saved, title, notes, own_timings,
                             faults, None if r.online is None else np.asarray(r.online))


def run_odometry(recording: Path | str, out: Path | str, config: FrontendConfig,
                 progress: Progress = no_progress) -> str:
    """``hullslam odometry``: sonar odometry over a recording folder into a run folder.

    Returns a one-line summary.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    rec = open_recording(recording)
    cfg = config.sonar_odometry
    with threads(config.threads), RunWriter(out) as run:
        timings["open_recording"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = run_sonar_odometry(rec, cfg, progress)
        timings["sonar_odometry"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        run.path("config.yaml").write_text(dump_yaml(config))
        write_tum(run.path("trajectory_est.tum"), result.trajectory)
        gt = None if rec.groundtruth is None else rec.groundtruth.at(result.trajectory.t)
        if gt is not None:
            write_tum(run.path("trajectory_gt.tum"), gt)
        table = registration_table(result)
        write_rows(run.path("registrations.csv"), list(table.header), [list(r) for r in
                                                                        table.rows])
        metrics = odometry_metrics(result, rec)
        metrics["peak_memory_mb"] = Metric(peak_memory_mb(), "MB")
        write_metrics(run.path("metrics.json"), metrics)
        plots = [plot_plate_trajectory(result.trajectory, gt, "sonar odometry",
                                       run.path("plots/trajectory.png"),
                                       rejected=np.flatnonzero(~result.accepted) + 1,
                                       hull=rec.hull, objects=rec.objects)]
        if gt is not None:
            plots.append(plot_error_vs_distance(result.trajectory, gt,
                                                run.path("plots/error.png")))
        plots += [plot_velocity(result, rec, run.path("plots/velocity.png")),
                  plot_psr(result, run.path("plots/psr.png"))]
        if len(result.time_ms):
            load = machine_load()
            plots.append(plot_timing_histograms(
                {"sonar registration": result.time_ms}, run.path("plots/timing.png"),
                note=f"load average {load['load_average_1min']} on {load['cpu_count']} CPUs"))
        notes = rec.notes if gt is None else ("errors are against the known start pose, "
                                              "without alignment", *rec.notes)
        write_report(run.path("report.html"), f"sonar odometry of {rec.path}", metrics,
                     plots, notes)
        timings["evaluation"] = time.perf_counter() - t0
        run.write_run_json(seed=None, timings_s=timings, recording=str(Path(recording).resolve()))
        run.commit()
    summary = (f"{len(result.accepted)} registrations, {np.mean(result.accepted) * 100:.1f} % "
               f"accepted, {metrics['distance_est_m'].value:.2f} m")
    if "ebu_final_pct" in metrics and metrics["ebu_final_pct"].value is not None and \
            math.isfinite(metrics["ebu_final_pct"].value):
        summary += f", error build-up {metrics['ebu_final_pct'].value:.2f} %"
    return summary
