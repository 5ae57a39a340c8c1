"""A scenario config -> a simulated mission -> a recording folder with its ground truth."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from hullslam import HullSlamError
from hullslam.config.base import dump_yaml
from hullslam.config.schema import REALISM_SOURCES, ScenarioConfig
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.io.recording import HullFile, Recording, RecordingWriter, RobotFile
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.sim.appearance import Appearance
from hullslam.sim.realism import (
    BodyContact,
    Truth,
    body_contact,
    depth_errors,
    encoder_errors,
    frame_times,
    imu_gap_windows,
    realize,
    stuck_windows,
    with_stuck,
    without_windows,
)
from hullslam.sim.robot import MotionTruth, simulate_motion, slip_intervals
from hullslam.sim.sensors import (
    body_pose,
    depth_offset,
    mission_creep,
    simulate_depth,
    simulate_imu,
    simulate_wheels,
)
from hullslam.sim.sonar import SonarRenderer
from hullslam.trajectory import Trajectory, planar_quat

# Independent random streams, derived from the config seed in this fixed order, so adding a
# sensor or changing the sonar size never changes the robot's path for the same seed. New
# streams go at the end, so existing seeds keep their paths; the realism parts have one each.
STREAMS = ("motion", "wheels", "imu", "depth", "world", "sonar",
           "calibration", "hull", "body", "wheel_realism", "depth_realism", "timing")

Progress = Callable[[Iterable, int, str], Iterable]


def random_streams(seed: int) -> dict[str, np.random.Generator]:
    """One numpy Generator per simulator part, all derived from ``seed``."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children,
                                                                       strict=True)}


@dataclass(frozen=True)
class SimulatedMission:
    """Everything of a mission except the sonar images.

    ``config`` is the scenario as its files state it (the nominal calibration, the design
    hull and map); ``truth`` the world as simulated (hullslam.sim.realism; the config itself
    without realism). ``hull`` and ``objects`` are as built (what the sonar sees); ``body``
    what the wheels rest on (None: the body lies on the hull surface).
    """

    config: ScenarioConfig
    truth: Truth
    hull: Hull
    objects: list[HullObject]
    motion: MotionTruth
    wheels: WheelSeries
    wheel_failures: list[dict]
    imu: ImuSeries
    depth: DepthSeries
    frame_t: np.ndarray  # (K,) s, the sonar frames' time stamps (frames.csv)
    ping_t: np.ndarray  # (K,) s, when those frames were pinged (what their images show)
    creep: np.ndarray  # (len(motion.t), 3) the wheels' creep (front, left, right), fraction
    depth_offset_m: float  # the depth sensor's constant offset, reading - true depth
    body: BodyContact | None = None

    @property
    def frame_motion(self) -> MotionTruth:
        """The motion at the frames' ping times."""
        return self.motion.at(self.ping_t)

    def groundtruth(self) -> Trajectory:
        """Body poses at the frame stamps in the plate frame: the chart of the design hull
        (hull.yaml), z the height above its surface."""
        m = self.motion.at(self.frame_t)
        if self.body is None and self.truth.config.hull == self.config.hull:
            position = np.column_stack([m.s, m.g, np.zeros_like(m.s)])
            return Trajectory(m.t, position, planar_quat(m.yaw), "plate")
        sRb, p = body_pose(self.hull, m, self.body)
        design = self.config.hull.build()
        s, g, height = design.chart(p)
        pRb = design.frame(s, g).swapaxes(-1, -2) @ sRb
        return Trajectory(m.t, np.column_stack([s, g, height]),
                          Rotation.from_matrix(pRb).as_quat(), "plate")

    def ship_poses(self) -> Trajectory:
        """Body poses at the frame stamps in the ship frame."""
        m = self.motion.at(self.frame_t)
        sRb, position = body_pose(self.hull, m, self.body)
        return Trajectory(m.t, position, Rotation.from_matrix(sRb).as_quat(), "ship")


def simulate_mission(config: ScenarioConfig,
                     rngs: dict[str, np.random.Generator] | None = None) -> SimulatedMission:
    """Robot motion and all non-imaging sensors for a scenario (fast: no rendering).

    ``rngs`` are the streams of :func:`random_streams`; by default made from the config seed.
    The events' faults (sonar blind, IMU dropouts, stuck depth) and the realism parts apply.
    """
    rngs = random_streams(config.seed) if rngs is None else rngs
    truth = realize(config, rngs)
    hull = truth.config.hull.build()
    motion = simulate_motion(truth.config, rngs["motion"], truth.skid, rngs["wheel_realism"])
    placed = kidnapped(motion, truth.config, hull)  # where it is; ``motion``: as driven
    realism = config.realism
    contact = (body_contact(motion, truth, rngs["body"])
               if any(realism.on(p) for p in ("wheels", "body", "hull")) else None)
    body = contact if realism.on("body") or realism.on("hull") else None
    errors, dropouts = encoder_errors(motion, truth, contact, config.robot.wheel_radius_m,
                                      rngs["wheel_realism"])
    duration = motion.duration_s
    events = truth.config.events
    events = events.model_copy(update={
        "encoder_failures": [*events.encoder_failures, *dropouts],
        "imu_dropouts": [*events.imu_dropouts,
                         *imu_gap_windows(duration, config, rngs["timing"])],
        "depth_stuck": [*events.depth_stuck,
                        *stuck_windows(duration, config, rngs["depth_realism"])]})
    truth = replace(truth, config=truth.config.model_copy(update={"events": events}))
    creep = mission_creep(motion, truth.config, rngs["wheels"])
    wheels, failures = simulate_wheels(motion, truth.config, rngs["wheels"], errors, creep)
    imu = without_windows(simulate_imu(motion, hull, truth.config, rngs["imu"], body),
                          events.imu_dropouts)
    offset = depth_offset(truth.config, rngs["depth"])
    depth = simulate_depth(placed, hull, truth.config, rngs["depth"], body, offset)
    depth = with_stuck(DepthSeries(depth.t, depth.depth + depth_errors(
        depth.t, depth.depth, config, rngs["depth_realism"])), events.depth_stuck)
    ping_t, frame_t = frame_times(float(motion.t[-1]), truth, rngs["timing"])
    return SimulatedMission(config, truth, hull, truth.objects, placed, wheels, failures, imu,
                            depth, frame_t, ping_t, creep, offset, body)


def kidnapped(motion: MotionTruth, config: ScenarioConfig, hull: Hull) -> MotionTruth:
    """The motion where the robot is: from each kidnap of ``events.kidnap`` on (its first
    motion sample at or after ``t_s``), the path as driven moved by that kidnap's (ds, dg)
    and every earlier one's. The wheels and the IMU are simulated from the path as driven,
    so the new place must hold the robot as the old one did: the same hull section (its
    frame) all along the moved path, else HullSlamError names the kidnap."""
    kidnaps = config.events.kidnap
    if not kidnaps:
        return motion
    if config.realism.on("body") or config.realism.on("hull"):
        raise HullSlamError("events.kidnap: not simulated with the realism parts 'body' or "
                            "'hull' (the wheels' contact heights follow the path as driven)")
    ds, dg = np.zeros(len(motion)), np.zeros(len(motion))
    for i, k in enumerate(kidnaps):
        after = motion.t >= k.t_s
        if not after.any():
            raise HullSlamError(f"events.kidnap[{i}]: t_s {k.t_s:g} s is after the mission's "
                                f"end ({motion.t[-1]:.1f} s)")
        ds[after] += k.ds_m
        dg[after] += k.dg_m
        moved = after & (dg != 0.0)
        if moved.any() and not np.allclose(hull.frame(motion.s[moved], motion.g[moved]),
                                           hull.frame(motion.s[moved] + ds[moved],
                                                      motion.g[moved] + dg[moved]),
                                           atol=1e-9):
            raise HullSlamError(f"events.kidnap[{i}]: dg_m {k.dg_m:g} moves the path onto "
                                "another part of the hull section (the IMU, simulated from "
                                "the path as driven, would not feel the new attitude)")
    return replace(motion, s=motion.s + ds, g=motion.g + dg)


def sonar_renderer(mission: SimulatedMission, appearance: Appearance,
                   rng: np.random.Generator) -> SonarRenderer:
    """The mission's sonar as built (its true tilt, height, mount and heading on the robot),
    blind in the windows of ``events.sonar_blind``."""
    truth = mission.truth
    return SonarRenderer(truth.config.sonar, mission.hull, mission.objects, appearance, rng=rng,
                         mount_yaw_rad=truth.sonar_yaw_rad,
                         blind=tuple((w.t_start_s, w.t_end_s)
                                     for w in truth.config.events.sonar_blind))


def write_mission(writer: RecordingWriter, mission: SimulatedMission) -> None:
    """Everything of a mission but the frames into a recording: the sensor streams, the
    nominal calibration and the design drawing (what a user has), and the truth in truth/."""
    config, truth = mission.config, mission.truth
    writer.write_wheels(mission.wheels)
    writer.write_imu(mission.imu)
    writer.write_depth(mission.depth)
    writer.write_groundtruth(mission.groundtruth())
    writer.write_hull(HullFile(hull=config.hull))
    writer.write_objects(truth.map_objects)
    writer.write_robot(RobotFile.from_config(config.robot, config.sensors))
    ship = mission.ship_poses()
    writer.write_truth_table("ship_poses.csv", {
        "t": ship.t, "x": ship.position[:, 0], "y": ship.position[:, 1],
        "z": ship.position[:, 2], "qx": ship.quat[:, 0], "qy": ship.quat[:, 1],
        "qz": ship.quat[:, 2], "qw": ship.quat[:, 3]})
    writer.write_truth_rows("slip.csv", ["t_start", "t_end", "robot_speed_factor"],
                            [list(iv) for iv in slip_intervals(mission.motion)])
    writer.write_truth_rows("encoder_failures.csv", ["sensor", "mode", "t_start", "t_end"],
                            [[f["sensor"], f["mode"], f["t_start"], f["t_end"]]
                             for f in mission.wheel_failures])
    m = mission.frame_motion
    creep_pct = 100.0 * np.column_stack([np.interp(m.t, mission.motion.t, c)
                                         for c in mission.creep.T])
    writer.write_truth_table("wheel_creep.csv", {
        "t": mission.frame_t, "front_pct": creep_pct[:, 0], "left_pct": creep_pct[:, 1],
        "right_pct": creep_pct[:, 2]})
    writer.write_truth_text("sensor_errors.yaml", yaml.safe_dump(
        {"depth_offset_m": mission.depth_offset_m}))
    writer.write_truth_text("scenario.yaml", dump_yaml(config))
    events = truth.config.events
    faults = [[sensor, mode, w.t_start_s, w.t_end_s]
              for sensor, mode, windows in (("sonar", "blind", events.sonar_blind),
                                            ("imu", "dropout", events.imu_dropouts),
                                            ("depth", "stuck", events.depth_stuck))
              for w in windows]
    if faults:
        writer.write_truth_rows("faults.csv", ["sensor", "mode", "t_start", "t_end"], faults)
    if config.realism.profile != "ideal":
        writer.write_truth_text("realism.yaml", realism_report(mission))
        writer.write_truth_table("pings.csv", {"t": mission.frame_t, "t_ping": mission.ping_t})


def realism_report(mission: SimulatedMission) -> str:
    """truth/realism.yaml: the parts simulated, the values drawn, and the true robot, sonar
    and hull beside the nominal ones the recording's files hold."""
    config, truth = mission.config, mission.truth
    sections = {"parts": [p for p in REALISM_SOURCES if config.realism.on(p)],
                "strength": config.realism.strength,
                "drawn": {k: float(v) for k, v in truth.drawn.items()}}
    for name in ("robot", "sonar", "hull"):
        sections[name] = {"true": getattr(truth.config, name).model_dump(mode="json"),
                          "nominal": getattr(config, name).model_dump(mode="json")}
    return yaml.safe_dump(sections, sort_keys=False)


def _identity(iterable: Iterable, total: int, label: str) -> Iterable:
    return iterable


def _renderer(mission: SimulatedMission, rngs: dict[str, np.random.Generator]
              ) -> SonarRenderer:
    """The mission's sonar renderer with its world appearance (streams "world", "sonar")."""
    motion = mission.motion
    lifts = [k.t_s for k in mission.truth.config.events.kidnap]  # not driven, not cleaned
    appearance = Appearance(mission.config.world, mission.hull, mission.objects,
                            path=(motion.t, motion.s, motion.g), rng=rngs["world"],
                            jumps=np.searchsorted(motion.t, lifts) - 1)
    return sonar_renderer(mission, appearance, rngs["sonar"])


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
                     config.sonar.geometry(), np.arange(len(m.t)), mission.frame_t,
                     config.sonar.rate_hz, mission.wheels, mission.imu, mission.depth,
                     mission.groundtruth(), HullFile(hull=config.hull),
                     tuple(mission.truth.map_objects),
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
            writer.add_frame(mission.frame_t[k], frame.image)
            visibility.append([k, f"{mission.frame_t[k]:.6f}", ";".join(frame.visible_ids)])
        write_mission(writer, mission)
        writer.write_truth_rows("visibility.csv", ["index", "t", "object_ids"], visibility)
        writer.commit()
    distance = float(mission.motion.distance[-1])
    depth = mission.hull.depth(m.s, m.g)
    return (f"{len(m.t)} frames, {mission.motion.t[-1]:.1f} s, {distance:.1f} m travelled, "
            f"depth {depth.min():.1f}-{depth.max():.1f} m")
