"""Runs: a recording -> front-ends -> (back-end) -> evaluation -> a run folder.

``run_odometry`` (``hullslam odometry``) runs the sonar odometry alone; ``run_experiment``
(``hullslam run``) runs the whole chain: dataset -> front-ends -> constraints -> back-end ->
evaluation in the plate frame.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from hullslam import HullSlamError
from hullslam.backend import BACKENDS, BackendContext, check_supported, make_backend
from hullslam.config.backend import (
    BackendConfig,
    DeadReckoningConfig,
    Isam2Config,
    KeyframePolicy,
    OdometryOnlyConfig,
)
from hullslam.config.base import dump_yaml, load_config, read_yaml, validate
from hullslam.config.experiment import SOURCE_NAMES, EvaluationConfig, ExperimentConfig
from hullslam.config.frontend import FrontendConfig
from hullslam.config.schema import RobotConfig, ScenarioConfig, SensorsConfig
from hullslam.constraints import (
    Constraint,
    DepthPrior,
    HullSurfacePrior,
    ImuSegment,
    Keyframe,
    Odometry,
    PosePrior,
)
from hullslam.evaluation.compare import compare_runs
from hullslam.evaluation.metrics import (
    Metric,
    describe_metric,
    path_length,
    peak_memory_mb,
    timing_summary,
    trajectory_errors,
    write_metrics,
)
from hullslam.evaluation.odometry import odometry_metrics
from hullslam.frontend.imu import imu_segments
from hullslam.frontend.registration import register
from hullslam.frontend.sonar_odometry import SonarOdometryResult, run_sonar_odometry
from hullslam.frontend.wheel_odometry import (
    WheelModel,
    dead_reckoning_odometry,
    fuse_wheels,
    select_keyframes,
    wheel_odometry,
)
from hullslam.geometry import se3
from hullslam.geometry.sonar import rotation_of_column_shift
from hullslam.hull.surface import Hull
from hullslam.io.csvio import write_rows
from hullslam.io.recording import HullFile, Recording, RobotFile, SonarFile, open_recording
from hullslam.io.run import RunWriter, machine_load
from hullslam.sim.scenario import simulate_recording
from hullslam.trajectory import Trajectory, planar_quat, write_tum
from hullslam.viz.compare import write_comparison
from hullslam.viz.odometry import plot_psr, plot_velocity
from hullslam.viz.report import ReportSection, write_html_report
from hullslam.viz.run import plot_error_vs_distance, plot_plate_trajectory, plot_timing_histograms

Progress = Callable[[Iterable, int, str], Iterable]

REGISTRATION_COLUMNS = ["t", "tx", "ty", "dtheta", "psr", "accepted", "time_ms", "k1", "k2",
                        "t1", "psr_rotation", "dx_m", "dy_m", "dyaw_rad", "masked_pct",
                        "standstill", "reason"]


def write_registrations(path: Path, r: SonarOdometryResult) -> None:
    """registrations.csv: t (of the second frame), tx, ty (Cartesian fan px), dtheta (rad),
    psr, accepted (0/1), time_ms, then the pair, the body motion, the share of the polar bins
    masked (waterline, %), standstill (0/1: zero motion emitted) and the rejection reason."""
    rows = [[f"{r.t2[p]:.6f}", f"{r.tx_px[p]:.5f}", f"{r.ty_px[p]:.5f}",
             f"{r.dtheta_rad[p]:.7f}", f"{r.psr[p]:.3f}", int(r.accepted[p]),
             f"{r.time_ms[p]:.2f}", int(r.k1[p]), int(r.k2[p]), f"{r.t1[p]:.6f}",
             f"{r.psr_rotation[p]:.3f}", f"{r.dx_m[p]:.6f}", f"{r.dy_m[p]:.6f}",
             f"{r.dyaw_rad[p]:.7f}", f"{r.masked_pct[p]:.2f}", int(r.standstill[p]),
             r.reason[p]] for p in range(len(r.t2))]
    write_rows(path, REGISTRATION_COLUMNS, rows)


def register_images(path1: Path | str, path2: Path | str, *, polar: bool, preset: str,
                    sonar_yaml: Path | str | None = None) -> dict[str, float]:
    """``hullslam register``: one image pair; keys tx_px, ty_px, psr, fc, time_ms and, for
    polar frames with a sonar.yaml, rotation_deg (counter-clockwise +)."""
    images = []
    for path in (path1, path2):
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise HullSlamError(f"{path}: not a readable image")
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        images.append(image)
    if images[0].shape != images[1].shape:
        raise HullSlamError(f"{path2}: shape {images[1].shape} differs from {path1}: "
                            f"{images[0].shape}")
    r = register(images[0], images[1], polar=polar, preset=preset)
    out = {"tx_px": r.tx_px, "ty_px": r.ty_px, "psr": r.psr,
           "fc": None if r.fc is None or not np.isfinite(r.fc) else r.fc, "time_ms": r.time_ms}
    if polar and sonar_yaml is not None:
        geometry = validate(SonarFile, read_yaml(sonar_yaml), str(sonar_yaml)).geometry()
        if geometry.shape != images[0].shape:
            raise HullSlamError(f"{sonar_yaml}: describes {geometry.shape} images, {path1} is "
                                f"{images[0].shape}")
        out["rotation_deg"] = float(np.rad2deg(rotation_of_column_shift(geometry, r.tx_px)[0]))
    return out


@contextmanager
def threads(n: int) -> Iterator[None]:
    """OpenCV and the BLAS limited to ``n`` threads for a run (0: their own choice)."""
    cv2.setNumThreads(n if n > 0 else -1)  # OpenCV: -1 is its default, 0 would be serial
    if n == 0:
        yield
        return
    with threadpool_limits(limits=n):
        yield


def run_odometry(recording: Path | str, out: Path | str, config: FrontendConfig,
                 progress: Progress = lambda it, total, label: it) -> str:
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
        write_registrations(run.path("registrations.csv"), result)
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
    if "ebu_final_pct" in metrics:
        summary += f", error build-up {metrics['ebu_final_pct'].value:.2f} %"
    return summary


def write_report(path: Path, title: str, metrics: dict[str, Metric], plots: list[Path],
                 notes: Iterable[str] = ()) -> Path:
    """report.html: the metrics table (name, value, unit, what it is), the figures (linked
    relative to the report) and the notes; returns the path."""
    def cell(value: float | int | None) -> str:
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return "n/a"
        return f"{value:.4g}" if isinstance(value, float) else str(value)

    rows = tuple((name, cell(m.value), m.unit, describe_metric(name, m.unit))
                 for name, m in metrics.items())
    sections = [ReportSection("metrics", ("metric", "value", "unit", "definition"), rows)]
    if notes := tuple(notes):
        sections.append(ReportSection("notes", notes=notes))
    if plots:
        sections.append(ReportSection("figures", figures=tuple(plots)))
    return write_html_report(path, title, sections)


# --- hullslam run ------------------------------------------------------------------------------
# The constraint type each source produces (for check_supported).
SOURCE_TYPES: dict[str, type] = {"sonar": Odometry, "wheels": Odometry, "imu": ImuSegment,
                                 "depth": DepthPrior, "hull_surface": HullSurfacePrior}
ODOMETRY_SOURCES = ("sonar", "wheels", "dead_reckoning")  # what odometry_only can chain
# The known start pose (first ground-truth pose): 1 mm and 1 mrad, 1 sigma.
START_SIGMAS = np.array([1e-3] * 3 + [1e-3] * 3)


def backend_sources(config: BackendConfig) -> set[str]:
    """The sources a back-end uses. The baselines accept every constraint type (so that
    configurations validate) but use one odometry source by design: ``odometry_only`` its
    ``source``, ``dead_reckoning`` none of the switches (it builds its own wheel + gyro
    odometry from the raw streams). Others use what their ``supports`` lists."""
    if isinstance(config, DeadReckoningConfig):
        return set()
    if isinstance(config, OdometryOnlyConfig):
        return {config.source} & set(SOURCE_NAMES)
    supports = BACKENDS[config.name].supports
    return {name for name, kind in SOURCE_TYPES.items() if kind in supports}


def requested_sources(config: ExperimentConfig) -> dict[str, bool | None]:
    """Start-up check of the source switches against the back-end (before any data is read).

    Returns each source as True (required), None (use when the data exist) or False (off).
    Raises HullSlamError naming the switch when an enabled source would be dropped.
    """
    if isinstance(config.backend, OdometryOnlyConfig) and \
            config.backend.source not in ODOMETRY_SOURCES:
        raise HullSlamError(f"backend.source: '{config.backend.source}' is not an odometry "
                            f"source; use one of {', '.join(ODOMETRY_SOURCES)}")
    uses = backend_sources(config.backend)
    out: dict[str, bool | None] = {}
    for name in SOURCE_NAMES:
        switch = getattr(config.sources, name)
        if switch and name not in uses:
            raise HullSlamError(
                f"sources.{name}: the '{config.backend.name}' back-end does not use it (it uses "
                f"{', '.join(sorted(uses)) or 'only its own odometry'}); set it false or leave "
                f"it out, or choose another back-end")
        out[name] = False if name not in uses else switch
    if not config.frontend.sonar_odometry.enabled:
        if out["sonar"]:
            raise HullSlamError("sources.sonar: true contradicts "
                                "frontend.sonar_odometry.enabled: false")
        out["sonar"] = False
    produced = {PosePrior} | {SOURCE_TYPES[n] for n, on in out.items() if on is not False}
    check_supported(BACKENDS[config.backend.name], produced)
    return out


@dataclass(frozen=True)
class DatasetContext:
    """What the pipeline knows about the robot besides the sensor streams: its calibration
    (the recording's robot.yaml, else the schema defaults with a note), and the seed of a
    simulated dataset."""

    robot: RobotConfig
    sensors: SensorsConfig
    depth_lever_b: np.ndarray  # (3,) m, the depth sensor in the body frame
    seed: int | None
    notes: tuple[str, ...]


def plate_to_ship(hull_file: HullFile, hull: Hull, traj: Trajectory) -> np.ndarray:
    """Ship-frame poses wTb (N, 4, 4) of plate-frame poses (z = height above the hull)."""
    s, g = hull_file.plate_to_chart(traj.position[:, 0], traj.position[:, 1])
    sRb, p = hull.pose(s, g, traj.yaw + np.deg2rad(hull_file.plate_origin.yaw_deg))
    return se3.pose(sRb, p + traj.position[:, 2:3] * hull.normal(s, g))


def ship_to_plate(hull_file: HullFile, hull: Hull, t: np.ndarray, wTb: np.ndarray
                  ) -> Trajectory:
    """Plate-frame poses of ship-frame poses: chart (s, g) of the body origin, z = its height
    above the hull, yaw = the body x axis projected on the local hull frame (e_s, e_g)."""
    s, g, height = hull.chart(wTb[:, :3, 3])
    F = hull.frame(s, g)
    x_b = wTb[:, :3, 0]
    yaw_chart = np.arctan2(np.einsum("ni,ni->n", F[..., 1], x_b),
                           np.einsum("ni,ni->n", F[..., 0], x_b))
    a = np.deg2rad(hull_file.plate_origin.yaw_deg)
    ds, dg = s - hull_file.plate_origin.s_m, g - hull_file.plate_origin.g_m
    position = np.column_stack([np.cos(a) * ds + np.sin(a) * dg,
                                -np.sin(a) * ds + np.cos(a) * dg, height])
    return Trajectory(np.asarray(t, dtype=float), position, planar_quat(yaw_chart - a), "plate")


def _open_dataset(config: ExperimentConfig, run: RunWriter, progress: Progress
                  ) -> tuple[Recording, DatasetContext]:
    """Open the recording, or simulate the scenario into RUN/recording/ first; either way the
    robot's calibration comes from the recording's robot.yaml (the simulator writes it)."""
    ds = config.dataset
    rec_path, seed = ds.recording, None
    if ds.scenario is not None:
        overrides = [*ds.overrides, *([] if config.seed is None else [f"seed={config.seed}"])]
        scenario = load_config(ScenarioConfig, ds.scenario, overrides)
        simulate_recording(scenario, run.path("recording"), progress)
        rec_path, seed = run.path("recording"), scenario.seed
    rec = open_recording(rec_path)
    calibration = rec.robot if rec.robot is not None else RobotFile()
    lever = config.sources.depth_lever_m
    d = calibration.sensors.depth
    notes = []
    if lever is None and rec.robot is None:
        notes.append("the depth sensor's lever arm is not in the recording (no robot.yaml): "
                     f"the default ({d.lever_x_m}, {d.lever_y_m}, {d.lever_z_m}) m is used "
                     "(set sources.depth_lever_m)")
    lever_b = np.array(lever if lever is not None else (d.lever_x_m, d.lever_y_m, d.lever_z_m))
    return rec, DatasetContext(calibration.robot(), calibration.sensors, lever_b, seed,
                               tuple(notes))


def _available(rec: Recording, requested: dict[str, bool | None], dead_reckoning: bool
               ) -> tuple[dict[str, bool], list[str]]:
    """The sources to use given what the recording holds: a required source whose data is
    missing is an error naming the file; an automatic one is dropped with a note."""
    missing = {"sonar": None,
               "wheels": None if rec.wheels is not None else "wheels.csv",
               "imu": None if rec.imu is not None else "imu.csv",
               # Depth is -z in the ship frame: without the hull the world is the plate.
               "depth": ("depth.csv" if rec.depth is None else
                         "hull.yaml" if rec.hull is None else None),
               "hull_surface": None if rec.hull is not None else "hull.yaml"}
    use: dict[str, bool] = {}
    notes: list[str] = []
    for name, switch in requested.items():
        gap = missing[name]
        if switch is False:
            use[name] = False
        elif gap is None:
            use[name] = True
        elif switch:
            raise HullSlamError(f"sources.{name}: {rec.path / gap} is missing")
        else:
            use[name] = False
            notes.append(f"sources.{name}: off, the recording has no {gap}")
    if dead_reckoning and (rec.wheels is None or rec.imu is None):
        raise HullSlamError(f"{rec.path}: dead reckoning needs wheels.csv and imu.csv")
    return use, notes


def _keyframe_times(rec: Recording, sonar: SonarOdometryResult | None,
                    policy: KeyframePolicy, model: WheelModel) -> np.ndarray:
    """Keyframes at the sonar pair boundaries (t1[0], t2[0], t2[1], ...), so sonar odometry
    p -> p + 1 is keyframe p -> p + 1; without sonar, chosen among the frame times by the
    back-end's keyframe policy from the wheel rates."""
    if sonar is not None:
        return np.asarray(sonar.trajectory.t, dtype=float)
    if rec.wheels is None:
        raise HullSlamError(f"{rec.path}: without sonar odometry the keyframes are chosen "
                            "from the wheel odometry, which needs wheels.csv")
    return select_keyframes(fuse_wheels(rec.wheels, model), rec.frame_t, policy.min_interval_s,
                            policy.max_interval_s, policy.distance_m,
                            math.radians(policy.rotation_deg))


# The order in which a back-end gets each keyframe's constraints: the start prior, then the
# front-ends (a fixed order, so every back-end of an experiment sees the same stream).
STREAM_ORDER = ("sonar", "wheels", "dead_reckoning", "imu", "depth", "hull_surface")


@dataclass(frozen=True)
class _Member:
    """One back-end of an experiment: its label (run folder), its single-back-end experiment,
    the sources it asks for (as requested_sources returns) and its own odometry source, if any
    ("dead_reckoning": built from the raw wheel and gyro streams)."""

    label: str
    config: ExperimentConfig
    requested: dict[str, bool | None]
    own: str | None


def _own_odometry(bcfg: BackendConfig) -> str | None:
    return ("dead_reckoning" if isinstance(bcfg, DeadReckoningConfig) or
            (isinstance(bcfg, OdometryOnlyConfig) and bcfg.source == "dead_reckoning") else None)


def _members(config: ExperimentConfig) -> list[_Member]:
    """Every back-end of the experiment, validated at start-up (before any data is read).

    With several back-ends a source switched on must be used by at least one of them; each
    takes the sources it uses (a switch on for a source it does not use is off for it).
    Raises HullSlamError naming the switch or the back-end.
    """
    if not config.backends:
        return [_Member(config.backend.name, config, requested_sources(config),
                        _own_odometry(config.backend))]
    members = []
    for i, (label, c) in enumerate(config.per_backend()):
        uses = backend_sources(c.backend)
        c = c.model_copy(update={"sources": c.sources.model_copy(update={
            n: None for n in SOURCE_NAMES if getattr(c.sources, n) and n not in uses})})
        try:
            requested = requested_sources(c)
        except HullSlamError as exc:  # name the entry: "backend.source: ..." is entry i's
            msg = str(exc).removeprefix("backend.")
            raise HullSlamError(f"backends.{i}{'.' if msg != str(exc) else ': '}{msg} "
                                f"(back-end '{label}')") from None
        members.append(_Member(label, c, requested, _own_odometry(c.backend)))
    for name in SOURCE_NAMES:
        if getattr(config.sources, name) and not any(m.requested[name] for m in members):
            raise HullSlamError(f"sources.{name}: none of the back-ends uses it; set it false "
                                f"or leave it out")
    return members


def check_experiment(config: ExperimentConfig) -> None:
    """The start-up checks of ``hullslam run`` for one back-end or several (``backends:``),
    without reading any data. Raises HullSlamError naming the switch or the back-end."""
    _members(config)


def _union(members: list[_Member]) -> dict[str, bool | None]:
    """What the front-ends must produce for all back-ends: a source is required when one
    back-end requires it, automatic when one wants it if available, else off."""
    out: dict[str, bool | None] = {}
    for name in SOURCE_NAMES:
        asks = [m.requested[name] for m in members]
        out[name] = True if True in asks else None if None in asks else False
    return out


@dataclass(frozen=True)
class _Shared:
    """What every back-end of a run shares: the dataset, its keyframes (kt, s) and the
    constraints each front-end made (source -> constraints, in key order), computed once."""

    rec: Recording
    ctx: DatasetContext
    hull: Hull | None
    kt: np.ndarray
    prior: PosePrior
    made: dict[str, list[Constraint]]
    sonar: SonarOdometryResult | None
    notes: tuple[str, ...]
    timings_s: dict[str, float]
    recording: str  # where run.json says the recording is


def _front_ends(config: ExperimentConfig, members: list[_Member], run: RunWriter,
                recording: str, progress: Progress
                ) -> tuple[_Shared, dict[str, bool]]:
    """Open or simulate the dataset and run every front-end some back-end needs, once each.

    Returns the shared data and which sources are in use (for any back-end).
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    rec, ctx = _open_dataset(config, run, progress)
    timings["dataset"] = time.perf_counter() - t0
    own = any(m.own for m in members)
    use, notes = _available(rec, _union(members), own)
    hull = rec.hull_model if rec.hull is not None else None
    model = WheelModel.from_config(ctx.robot, ctx.sensors.wheels)
    made: dict[str, list[Constraint]] = {}

    def stage(name: str, make: Callable[[], list[Constraint]]) -> None:
        t0 = time.perf_counter()
        made[name] = list(make())
        timings[f"frontend_{name}"] = time.perf_counter() - t0

    sonar = None
    if use["sonar"]:
        t0 = time.perf_counter()
        sonar = run_sonar_odometry(rec, config.frontend.sonar_odometry, progress)
        timings["frontend_sonar"] = time.perf_counter() - t0
        made["sonar"] = list(sonar.constraints)
    # The keyframe policy is the same for every back-end (ExperimentConfig checks it).
    kt = _keyframe_times(rec, sonar, members[0].config.backend.keyframes, model)
    if len(kt) < 2:
        raise HullSlamError(f"{rec.path}: {len(kt)} keyframe(s); a run needs at least two")
    plate0 = (rec.groundtruth.at(kt[:1]) if rec.groundtruth is not None else
              Trajectory(kt[:1], np.zeros((1, 3)), planar_quat(np.zeros(1))))
    wTb0 = (plate_to_ship(rec.hull, hull, plate0)[0] if hull is not None else
            se3.from_quat(plate0.position, plate0.quat)[0])
    prior = PosePrior(0, wTb0, np.diag(START_SIGMAS ** 2))
    if use["wheels"]:
        stage("wheels", lambda: wheel_odometry(rec.wheels, kt, model))
    if own:
        gyro = math.radians(ctx.sensors.imu.gyro_noise_deg_s_rthz)
        stage("dead_reckoning", lambda: dead_reckoning_odometry(rec.wheels, rec.imu, kt, model,
                                                                gyro))
    if use["imu"]:
        stage("imu", lambda: imu_segments(rec.imu, kt))
    if use["depth"]:
        depth = np.interp(kt, rec.depth.t, rec.depth.depth)
        sigma, lever = config.sources.depth_sigma_m, ctx.depth_lever_b
        stage("depth", lambda: [DepthPrior(k, float(d), sigma, lever)
                                for k, d in enumerate(depth)])
    if use["hull_surface"]:
        s = config.sources
        stage("hull_surface", lambda: [
            HullSurfacePrior(k, s.hull_height_sigma_m, math.radians(s.hull_tilt_sigma_deg))
            for k in range(len(kt))])
    shared = _Shared(rec, ctx, hull, kt, prior, made, sonar, (*rec.notes, *ctx.notes, *notes),
                     timings, recording)
    return shared, use


def _sources_of(member: _Member, shared: _Shared, use: dict[str, bool]) -> tuple[str, ...]:
    """The front-end outputs one back-end takes, in STREAM_ORDER: the sources in use that it
    does not switch off, and its own odometry."""
    return tuple(n for n in STREAM_ORDER if n in shared.made and
                 (n == member.own or (use.get(n, False) and member.requested[n] is not False)))


@dataclass(frozen=True)
class _BackendResult:
    label: str
    backend: str
    used: tuple[str, ...]  # the sources it took, own odometry last (as run.json lists them)
    metrics: dict[str, Metric]
    n_warnings: int
    timings_s: dict[str, float]


def _run_backend(member: _Member, shared: _Shared, sources: tuple[str, ...], run: RunWriter,
                 saved: ExperimentConfig, title: str, progress: Progress,
                 extra_notes: tuple[str, ...] = ()) -> _BackendResult:
    """One back-end over its ``sources`` of the shared constraint stream, evaluated and written
    to ``run`` (a run folder per ARCHITECTURE.md) with ``saved`` as its config.yaml."""
    used = tuple(n for n in sources if n != member.own) + ((member.own,) if member.own else ())
    notes = [*shared.notes, *extra_notes]
    hull, kt = shared.hull, shared.kt
    per_key: list[list[Constraint]] = [[] for _ in kt]
    per_key[0].append(shared.prior)
    for name in sources:
        for c in shared.made[name]:
            per_key[getattr(c, "key2", getattr(c, "key", 0))].append(c)
    bcfg = member.config.backend
    if isinstance(bcfg, Isam2Config) and "imu" in sources and hull is None and bcfg.imu.gravity:
        # Gravity is -z of the ship frame; without the hull the world is the plate frame.
        bcfg = bcfg.model_copy(update={"imu": bcfg.imu.model_copy(update={"gravity": False})})
        notes.append("no hull.yaml: the IMU gravity-direction factor is off (the world is "
                     "the plate frame)")
    # The shared stages this run used (run once for all back-ends of a multi-back-end run).
    timings = {k: v for k, v in shared.timings_s.items()
               if not k.startswith("frontend_") or k.removeprefix("frontend_") in sources}

    # Back-end, in time order, each update timed.
    t0 = time.perf_counter()
    backend = make_backend(bcfg, BackendContext(hull=hull))
    update_ms = np.empty(len(kt))
    label = "back-end" if member.label == bcfg.name else f"back-end {member.label}"
    for k in progress(range(len(kt)), len(kt), label):
        t1 = time.perf_counter()
        backend.add(Keyframe(k, float(kt[k])), per_key[k])
        update_ms[k] = 1e3 * (time.perf_counter() - t1)
    est = backend.estimate()
    timings["backend"] = time.perf_counter() - t0

    # Evaluation in the plate frame.
    t0 = time.perf_counter()
    rec, sonar = shared.rec, shared.sonar
    est_plate = (ship_to_plate(rec.hull, hull, est.t_s, est.wTb) if hull is not None else
                 Trajectory(est.t_s, est.wTb[:, :3, 3], se3.quat_xyzw(est.wTb), "plate"))
    gt_plate = rec.groundtruth.at(est.t_s) if rec.groundtruth is not None else None
    gt_ship = (plate_to_ship(rec.hull, hull, gt_plate)
               if gt_plate is not None and hull is not None else None)
    warnings = backend.warnings
    metrics = experiment_metrics(est_plate, gt_plate, est.wTb, gt_ship, update_ms,
                                 len(warnings), hull, member.config.evaluation)
    if "sonar" in sources:
        metrics["sonar_accepted_pct"] = Metric(float(100.0 * np.mean(sonar.accepted)), "%")
    metrics |= backend.diagnostics().metrics
    metrics["peak_memory_mb"] = Metric(peak_memory_mb(), "MB")

    run.path("config.yaml").write_text(dump_yaml(saved))
    write_tum(run.path("trajectory_est.tum"), est_plate)
    if gt_plate is not None:
        write_tum(run.path("trajectory_gt.tum"), gt_plate)
    if "sonar" in sources:
        write_registrations(run.path("registrations.csv"), sonar)
    write_metrics(run.path("metrics.json"), metrics)
    plots = [plot_plate_trajectory(est_plate, gt_plate, member.label,
                                   run.path("plots/trajectory.png"), hull=rec.hull,
                                   objects=rec.objects)]
    if gt_plate is not None:
        plots.append(plot_error_vs_distance(est_plate, gt_plate, run.path("plots/error.png")))
    times = {"back-end update": update_ms}
    if "sonar" in sources and len(sonar.time_ms):
        times["sonar registration"] = sonar.time_ms
    load = machine_load()
    plots.append(plot_timing_histograms(
        times, run.path("plots/timing.png"),
        note=f"load average {load['load_average_1min']} on {load['cpu_count']} CPUs"))
    write_report(run.path("report.html"), title, metrics, plots,
                 (f"sources: {', '.join(used)}", *notes))
    timings["evaluation"] = time.perf_counter() - t0
    run.write_run_json(seed=shared.ctx.seed, timings_s=timings, recording=shared.recording,
                       sources=list(used), notes=list(notes),
                       backend_warnings=[str(w) for w in warnings[:200]])
    return _BackendResult(member.label, bcfg.name, used, metrics, len(warnings), timings)


def _summary(r: _BackendResult, n_keyframes: int) -> str:
    summary = f"{r.backend}, {n_keyframes} keyframes, sources {'+'.join(r.used)}"
    if "ate_rmse_m" in r.metrics:
        summary += (f", ATE {r.metrics['ate_rmse_m'].value * 100:.1f} cm RMSE, error build-up "
                    f"{r.metrics['ebu_final_pct'].value:.2f} %")
    if r.n_warnings:
        summary += f", {r.n_warnings} back-end warnings"
    return summary


def run_experiment(config: ExperimentConfig, out: Path | str,
                   progress: Progress = lambda it, total, label: it,
                   base_dir: Path | str = ".") -> str:
    """``hullslam run``: dataset -> front-ends -> back-end(s) -> evaluation -> a run folder.

    One back-end (``backend:``): RUN is its run folder. Several (``backends:``): the dataset
    is read or simulated once (RUN/recording/), each front-end runs once, every back-end gets
    the identical constraint stream (the sources it uses) and writes RUN/runs/LABEL/, and RUN
    itself holds config.yaml, run.json (the shared stages) and the comparison of the runs
    (what ``hullslam compare RUN/runs/*`` writes). RUN appears only when complete.

    base_dir: the experiment file's folder, against which relative dataset paths resolve.
    Returns a summary (one line per back-end). Raises HullSlamError for what the user can fix,
    at start-up where possible (an enabled source a back-end would drop, both or no datasets).
    """
    config = config.model_copy(update={"dataset": config.dataset.resolved(base_dir)})
    members = _members(config)
    recording = str(Path(out).resolve() / "recording" if config.dataset.scenario is not None
                    else config.dataset.recording)
    with threads(config.frontend.threads), RunWriter(out) as run:
        shared, use = _front_ends(config, members, run, recording, progress)
        n = len(shared.kt)
        if not config.backends:
            m = members[0]
            r = _run_backend(m, shared, _sources_of(m, shared, use), run, config,
                             f"{config.name}: {m.config.backend.name} on "
                             f"{shared.rec.path.name}", progress)
            run.commit()
            return _summary(r, n)

        ds = config.dataset
        where = ds.scenario.name if ds.scenario is not None else ds.recording.name
        keyframes = ("the sonar pair times" if shared.sonar is not None else
                     "chosen from the wheel odometry by the keyframe policy")
        results, timings = [], dict(shared.timings_s)
        for m in members:
            sources = _sources_of(m, shared, use)
            # Its config.yaml: this back-end, with exactly the sources it took switched on.
            saved = m.config.model_copy(update={"sources": m.config.sources.model_copy(
                update={s: s in sources for s in SOURCE_NAMES})})
            with RunWriter(run.path(f"runs/{m.label}")) as child:
                r = _run_backend(m, shared, sources, child, saved,
                                 f"{config.name}: {m.label} on {where}", progress,
                                 (f"one of {len(members)} back-ends of experiment "
                                  f"'{config.name}': they share the keyframes ({keyframes}) "
                                  "and the constraint stream",))
                child.commit()
            results.append(r)
            timings |= {f"{m.label}/{k}": r.timings_s[k] for k in ("backend", "evaluation")}
        t0 = time.perf_counter()
        comparison = compare_runs([run.tmp / "runs" / m.label for m in members])
        write_comparison(comparison, run.tmp, f"{config.name}: {len(members)} back-ends on "
                                              f"{where}")
        timings["comparison"] = time.perf_counter() - t0
        run.path("config.yaml").write_text(dump_yaml(config))
        run.write_run_json(seed=shared.ctx.seed, timings_s=timings, recording=recording,
                           sources=[s for s in STREAM_ORDER if s in shared.made],
                           notes=list(shared.notes), runs=[m.label for m in members])
        run.commit()
    return "\n".join([f"{len(members)} back-ends on {n} keyframes, comparison in report.html",
                      *(f"  runs/{r.label}: {_summary(r, n)}" for r in results)])


def experiment_metrics(est: Trajectory, gt: Trajectory | None, est_wTb: np.ndarray,
                       gt_wTb: np.ndarray | None, update_ms: np.ndarray, n_warnings: int,
                       hull: Hull | None, evaluation: EvaluationConfig | None = None
                       ) -> dict[str, Metric]:
    """metrics.json of a run: plate-frame errors at the keyframes (alignments, RPE segment
    and error build-up markers from ``evaluation``), depth and hull-height errors in the ship
    frame when the hull is known, back-end timing and warnings."""
    m: dict[str, Metric] = {"n_keyframes": Metric(len(est), ""),
                            "distance_est_m": Metric(float(path_length(est.position)[-1]), "m")}
    evaluation = evaluation or EvaluationConfig()
    if gt is not None:
        m |= trajectory_errors(est, gt, alignments=evaluation.alignments,
                               rpe_segment_m=evaluation.rpe_segment_m,
                               ebu_at_m=evaluation.ebu_at_m)
    if gt_wTb is not None:
        depth_err = gt_wTb[:, 2, 3] - est_wTb[:, 2, 3]  # depth = -z
        m |= {"depth_error_rms_m": Metric(float(np.sqrt(np.mean(depth_err ** 2))), "m"),
              "depth_error_max_m": Metric(float(np.max(np.abs(depth_err))), "m")}
    if hull is not None:
        m["hull_height_max_m"] = Metric(float(np.max(np.abs(est.position[:, 2]))), "m")
    m |= timing_summary(update_ms, "backend_update_ms")
    m["backend_warnings"] = Metric(n_warnings, "")
    return m
