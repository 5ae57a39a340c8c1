"""The dataset of a run: a recording folder, or a scenario simulated into RUN/recording/ or
streamed without writing frames; with the robot's calibration and the known start pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError
from hullslam.backend import BackendContext
from hullslam.backend.chart import HullChart, PlaneChart
from hullslam.config.base import load_config
from hullslam.config.schema import RobotConfig, ScenarioConfig, SensorsConfig
from hullslam.constraints import PosePrior
from hullslam.frontend.base import FrontendContext
from hullslam.frontend.sonar_odometry import start_pose
from hullslam.geometry import se3
from hullslam.hull.surface import Hull
from hullslam.io.recording import Recording, RobotFile, open_recording
from hullslam.io.run import RunWriter
from hullslam.pipeline.config import DatasetConfig, SourcesConfig, StartPriorConfig
from hullslam.pipeline.frames import plate_to_ship
from hullslam.sim.scenario import simulate_recording, streamed_recording
from hullslam.trajectory import Trajectory, planar_quat

# The known start pose (first ground-truth pose): 1 mm and 1 mrad, 1 sigma.
START_SIGMAS = np.array([1e-3] * 3 + [1e-3] * 3)


@dataclass(frozen=True)
class Dataset:
    """A run's measurements and what is known about the robot besides them.

    recording: the measurement source (a folder, or a streamed simulation). robot, sensors:
    its calibration (the recording's robot.yaml, else the schema defaults with a note).
    depth_lever_b: the depth sensor in the body frame (3,) m. seed: of a simulated dataset.
    where: what run.json names as the recording. notes: one line per assumption made.
    start: what the back-ends are told of the start pose (``start_prior``).
    """

    recording: Recording
    robot: RobotConfig
    sensors: SensorsConfig
    depth_lever_b: np.ndarray
    seed: int | None
    where: str
    notes: tuple[str, ...]
    start: StartPriorConfig = StartPriorConfig()

    @property
    def hull(self) -> Hull | None:
        return self.recording.hull_model

    @property
    def kinds(self) -> frozenset[str]:
        """The parts it has: sensor kinds ("sonar", "wheels", "imu", "depth") and "hull"."""
        rec = self.recording
        parts = {"sonar": True, "wheels": rec.wheels is not None, "imu": rec.imu is not None,
                 "depth": rec.depth is not None, "hull": rec.hull is not None}
        return frozenset(k for k, present in parts.items() if present)

    def start_prior(self, t0_s: float) -> PosePrior:
        """The start pose at time t0_s (the first keyframe) in the world frame as the
        back-ends get it: the first ground-truth pose (else the origin of the plate), moved
        in the chart to ``start``'s believed position and heading, with its sigmas per chart
        axis (body-frame covariance; out of the surface the known start's)."""
        rec, hull = self.recording, self.hull
        plate0 = (rec.groundtruth.at(np.array([t0_s])) if rec.groundtruth is not None else
                  Trajectory(np.array([t0_s]), np.zeros((1, 3)), planar_quat(np.zeros(1))))
        wTb0 = (plate_to_ship(rec.hull, hull, plate0)[0] if hull is not None else
                se3.from_quat(plate0.position, plate0.quat)[0])
        st = self.start
        if st == StartPriorConfig():  # the known start, as it always was (bit for bit)
            return PosePrior(0, wTb0, np.diag(START_SIGMAS ** 2))
        chart = HullChart(hull) if hull is not None else PlaneChart.through(wTb0)
        x0 = chart.project(wTb0[:3, :3], wTb0[:3, 3])
        x = np.array([x0[0] if st.s_m is None else st.s_m,
                      x0[1] if st.g_m is None else st.g_m,
                      x0[2] if st.heading_deg is None else np.deg2rad(st.heading_deg)])
        (s_lo, s_hi), (g_lo, g_hi) = chart.bounds
        if not (s_lo <= x[0] <= s_hi and g_lo <= x[1] <= g_hi):
            raise HullSlamError(f"dataset.start: (s_m, g_m) = ({x[0]:g}, {x[1]:g}) is off the "
                                f"hull's chart (s {s_lo:g}..{s_hi:g} m, g {g_lo:g}..{g_hi:g} m)")
        lifted0, lifted = se3.pose(*chart.lift(x0)), se3.pose(*chart.lift(x))
        wTb = lifted @ se3.inverse(lifted0) @ wTb0  # the truth's tilt and height kept
        # Chart (ds, dg, dpsi) = A (x, y, yaw) of the body: the chart axes' sigmas in the body.
        c, s = np.cos(x[2]), np.sin(x[2])
        A = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        chart_cov = np.diag([st.sigma_s_m, st.sigma_g_m, np.deg2rad(st.sigma_heading_deg)]) ** 2
        cov = np.diag(START_SIGMAS ** 2)
        cov[np.ix_(se3.PLANAR, se3.PLANAR)] = A.T @ chart_cov @ A
        return PosePrior(0, wTb, cov)

    def frontend_context(self, sources: SourcesConfig) -> FrontendContext:
        rec = self.recording
        return FrontendContext(rec.geometry, hull=self.hull, objects=tuple(rec.objects or ()),
                               robot=self.robot, sensors=self.sensors,
                               depth_lever_b=self.depth_lever_b, start_plate=start_pose(rec),
                               kinds=self.kinds, sources=sources,
                               groundtruth=rec.groundtruth, hull_file=rec.hull)

    def backend_context(self, rng: np.random.Generator) -> BackendContext:
        g = self.recording.geometry
        tilt = np.deg2rad(g.tilt_deg)  # pitched down about body y: sonar x towards the hull
        sRy = np.array([[np.cos(tilt), 0.0, np.sin(tilt)], [0.0, 1.0, 0.0],
                        [-np.sin(tilt), 0.0, np.cos(tilt)]])
        bTs = se3.pose(sRy, np.array([g.mount_x_m, g.mount_y_m, g.height_m]))
        return BackendContext(rng=rng, hull=self.hull, bTs=bTs,
                              objects=tuple(self.recording.objects or ()), robot=self.robot,
                              sensors=self.sensors)


def open_dataset(dataset: DatasetConfig, sources: SourcesConfig, seed: int | None = None,
                 run: RunWriter | None = None) -> Dataset:
    """Open the recording, or simulate the scenario: written into RUN/recording/ of ``run``
    (when given and ``dataset.stream`` is off), else streamed. Either way the robot's
    calibration comes from the recording's robot.yaml (the simulator writes it).

    seed: the experiment's, which replaces the scenario's own.
    """
    if dataset.scenario is not None:
        overrides = [*dataset.overrides, *([] if seed is None else [f"seed={seed}"])]
        scenario = load_config(ScenarioConfig, dataset.scenario, overrides)
        if dataset.stream or run is None:
            rec = streamed_recording(scenario)
            where = f"{dataset.scenario} (seed {scenario.seed}), streamed"
        else:
            simulate_recording(scenario, run.path("recording"))
            rec = open_recording(run.path("recording"))
            where = str(run.out.resolve() / "recording")
        scenario_seed: int | None = scenario.seed
    else:
        rec, where, scenario_seed = open_recording(dataset.recording), str(dataset.recording), \
            None
    calibration = rec.robot if rec.robot is not None else RobotFile()
    lever = sources.depth_lever_m
    d = calibration.sensors.depth
    notes = []
    if lever is None and rec.robot is None:
        notes.append("the depth sensor's lever arm is not in the recording (no robot.yaml): "
                     f"the default ({d.lever_x_m}, {d.lever_y_m}, {d.lever_z_m}) m is used "
                     "(set sources.depth_lever_m)")
    lever_b = np.array(lever if lever is not None else (d.lever_x_m, d.lever_y_m, d.lever_z_m))
    return Dataset(rec, calibration.robot(), calibration.sensors, lever_b, scenario_seed,
                   where, tuple(notes), dataset.start)

