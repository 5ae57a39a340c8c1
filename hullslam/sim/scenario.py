"""A scenario config -> a simulated mission -> a recording folder with its ground truth."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from hullslam import HullSlamError
from hullslam.config.base import dump_yaml
from hullslam.config.schema import ScenarioConfig
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.io.recording import HullFile, Recording, RecordingWriter, RobotFile
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.sim.appearance import Appearance
from hullslam.sim.objects import build_objects
from hullslam.sim.robot import MotionTruth, simulate_motion, slip_intervals
from hullslam.sim.sensors import (
    depth_offset,
    mission_creep,
    simulate_depth,
    simulate_imu,
    simulate_wheels,
)
from hullslam.sim.sonar import SonarRenderer
from hullslam.trajectory import Trajectory, planar_quat

# Independent random streams, derived from the config seed in this fixed order, so adding a
# sensor or changing the sonar size never changes the robot's path for the same seed.
STREAMS = ("motion", "wheels", "imu", "depth", "world", "sonar")

Progress = Callable[[Iterable, int, str], Iterable]


def random_streams(seed: int) -> dict[str, np.random.Generator]:
    """One numpy Generator per simulator part, all derived from ``seed``."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children,
                                                                       strict=True)}


@dataclass(frozen=True)
class SimulatedMission:
    """Everything of a mission except the sonar images."""

    config: ScenarioConfig
    hull: Hull
    objects: list[HullObject]
    motion: MotionTruth
    wheels: WheelSeries
    wheel_failures: list[dict]
    imu: ImuSeries
    depth: DepthSeries
    frame_t: np.ndarray  # (K,) s, sonar frame times
    creep: np.ndarray  # (len(motion.t), 3) the wheels' creep (front, left, right), fraction
    depth_offset_m: float  # the depth sensor's offset, reading - true depth

    @property
    def frame_motion(self) -> MotionTruth:
        return self.motion.at(self.frame_t)

    def groundtruth(self) -> Trajectory:
        """Body poses at the frame times in the plate frame (the unrolled hull chart)."""
        m = self.frame_motion
        position = np.column_stack([m.s, m.g, np.zeros_like(m.s)])
        return Trajectory(m.t, position, planar_quat(m.yaw), "plate")

    def ship_poses(self) -> Trajectory:
        """Body poses at the frame times in the ship frame."""
        m = self.frame_motion
        sRb, position = self.hull.pose(m.s, m.g, m.yaw)
        return Trajectory(m.t, position, Rotation.from_matrix(sRb).as_quat(), "ship")


def simulate_mission(config: ScenarioConfig,
                     rngs: dict[str, np.random.Generator] | None = None) -> SimulatedMission:
    """Robot motion and all non-imaging sensors for a scenario (fast: no rendering).

    ``rngs`` are the streams of :func:`random_streams`; by default made from the config seed.
    """
    rngs = random_streams(config.seed) if rngs is None else rngs
    hull = config.hull.build()
    objects = build_objects(config.world, hull)
    motion = simulate_motion(config, rngs["motion"])
    creep = mission_creep(motion, config, rngs["wheels"])
    wheels, failures = simulate_wheels(motion, config, rngs["wheels"], creep)
    imu = simulate_imu(motion, hull, config, rngs["imu"])
    offset = depth_offset(config, rngs["depth"])
    depth = simulate_depth(motion, hull, config, rngs["depth"], offset)
    frame_t = np.arange(0.0, motion.t[-1] + 1e-9, 1.0 / config.sonar.rate_hz)
    return SimulatedMission(config, hull, objects, motion, wheels, failures, imu, depth, frame_t,
                            creep, offset)


def _identity(iterable: Iterable, total: int, label: str) -> Iterable:
    return iterable


def _renderer(mission: SimulatedMission, rngs: dict[str, np.random.Generator]
              ) -> SonarRenderer:
    """The mission's sonar renderer with its world appearance (streams "world", "sonar")."""
    config = mission.config
    appearance = Appearance(config.world, mission.hull, mission.objects,
                            path=(mission.motion.t, mission.motion.s, mission.motion.g),
                            rng=rngs["world"])
    return SonarRenderer(config.sonar, mission.hull, mission.objects, appearance,
                         rng=rngs["sonar"])


def streamed_recording(config: ScenarioConfig) -> Recording:
    """A scenario as a Recording whose frames are rendered as a stream reaches them, never
    written: memory and disk stay flat with the mission's length.

    The sensor series and the ground truth are the simulator's values (a written recording
    holds them as rounded in its CSVs; the images are the same bit for bit). Frames are
    rendered in order, each once per pass; asking for frame 0 starts a new pass with the
    renderer's streams reset, so every pass gives the same frames.
    """
    mission = simulate_mission(config, random_streams(config.seed))
    m = mission.frame_motion
    state: dict[str, object] = {"next": 0}

    def render(k: int) -> np.ndarray:
        if k == 0:
            rngs = random_streams(config.seed)
            state["renderer"], state["rng"] = _renderer(mission, rngs), rngs["sonar"]
        elif k != state["next"]:
            raise HullSlamError(f"scenario '{config.name}': a streamed simulation renders its "
                                f"frames in order (asked for {k} after {state['next'] - 1})")
        state["next"] = k + 1
        return state["renderer"].render(m.s[k], m.g[k], m.yaw[k], m.t[k],
                                        state["rng"]).image

    notes = ("simulated and streamed: the frames are rendered as the run reaches them and "
             "not written",)
    return Recording(Path(f"<scenario {config.name}, seed {config.seed}>"),
                     config.sonar.geometry(), np.arange(len(m.t)), m.t, config.sonar.rate_hz,
                     mission.wheels, mission.imu, mission.depth, mission.groundtruth(),
                     HullFile(hull=config.hull), tuple(mission.objects),
                     RobotFile.from_config(config.robot, config.sensors), notes, render=render)


def simulate_recording(config: ScenarioConfig, out: Path | str,
                       progress: Progress = _identity) -> str:
    """Simulate a scenario into the recording folder ``out``; returns a one-line summary."""
    rngs = random_streams(config.seed)
    mission = simulate_mission(config, rngs)
    m = mission.frame_motion
    renderer = _renderer(mission, rngs)
    geometry = config.sonar.geometry()
    visibility: list[list[object]] = []
    with RecordingWriter(out, geometry, config.sonar.rate_hz) as writer:
        for k in progress(range(len(m.t)), len(m.t), "render"):
            frame = renderer.render(m.s[k], m.g[k], m.yaw[k], m.t[k], rngs["sonar"])
            writer.add_frame(m.t[k], frame.image)
            visibility.append([k, f"{m.t[k]:.6f}", ";".join(frame.visible_ids)])
        writer.write_wheels(mission.wheels)
        writer.write_imu(mission.imu)
        writer.write_depth(mission.depth)
        writer.write_groundtruth(mission.groundtruth())
        writer.write_hull(HullFile(hull=config.hull))
        writer.write_objects(mission.objects)
        writer.write_robot(RobotFile.from_config(config.robot, config.sensors))
        ship = mission.ship_poses()
        writer.write_truth_table("ship_poses.csv", {
            "t": ship.t, "x": ship.position[:, 0], "y": ship.position[:, 1],
            "z": ship.position[:, 2], "qx": ship.quat[:, 0], "qy": ship.quat[:, 1],
            "qz": ship.quat[:, 2], "qw": ship.quat[:, 3]})
        writer.write_truth_rows("visibility.csv", ["index", "t", "object_ids"], visibility)
        writer.write_truth_rows("slip.csv", ["t_start", "t_end", "robot_speed_factor"],
                                [list(iv) for iv in slip_intervals(mission.motion)])
        writer.write_truth_rows("encoder_failures.csv", ["sensor", "mode", "t_start", "t_end"],
                                [[f["sensor"], f["mode"], f["t_start"], f["t_end"]]
                                 for f in mission.wheel_failures])
        creep_pct = 100.0 * np.column_stack([np.interp(m.t, mission.motion.t, c)
                                             for c in mission.creep.T])
        writer.write_truth_table("wheel_creep.csv", {
            "t": m.t, "front_pct": creep_pct[:, 0], "left_pct": creep_pct[:, 1],
            "right_pct": creep_pct[:, 2]})
        writer.write_truth_text("sensor_errors.yaml", yaml.safe_dump(
            {"depth_offset_m": mission.depth_offset_m}))
        writer.write_truth_text("scenario.yaml", dump_yaml(config))
        writer.commit()
    distance = float(mission.motion.distance[-1])
    depth = mission.hull.depth(m.s, m.g)
    return (f"{len(m.t)} frames, {mission.motion.t[-1]:.1f} s, {distance:.1f} m travelled, "
            f"depth {depth.min():.1f}-{depth.max():.1f} m")
