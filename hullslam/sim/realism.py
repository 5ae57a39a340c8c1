"""The world as it is, not as its files say: the realism parts of a scenario (issue 14).

``ScenarioConfig.realism`` (profile ``realistic``) switches on error sources that no estimator
model holds; this module draws them and hands the simulator the true world. What the
recording's files say (sonar.yaml, robot.yaml, hull.yaml, objects.yaml) stays the nominal
config: the user's calibration and the design drawing. Every draw comes from the part's own
random stream (``hullslam.sim.scenario.STREAMS``), so switching one part on changes nothing
that the others draw.

- calibration: the sonar's tilt, heading, height and mount and the wheel radius, track, arm
  and steering zero as built, uniform within their tolerances.
- hull: beam, bilge radius and draft as built; the weld layout and listed objects moved; the
  plating's dishing and dents (:class:`hullslam.hull.deviation.HullDeviation`).
- body: the robot rests on its wheels (:class:`BodyContact`) on fouling, welds, anodes and the
  as-built plating, so it is lifted and tilted off the design surface.
- wheels: understeer, sideways skid and slide (:class:`hullslam.sim.robot.Skid`), a wheel
  slipping alone, magnet wheels lifting off weld beads, encoder dropouts.
- depth: temperature settling and drift, the waterline moving, wave pressure, stuck readings.
- timing: sonar latency and stamp jitter, dropped frames, IMU gaps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hullslam.config.schema import (
    EncoderFailureConfig,
    HullConfig,
    ScenarioConfig,
    WindowConfig,
)
from hullslam.hull.deviation import HullDeviation
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.measurements import DepthSeries, ImuSeries
from hullslam.sim.appearance import Appearance, value_noise
from hullslam.sim.objects import build_objects
from hullslam.sim.robot import MotionTruth, Skid, gauss_markov, reference_path
from hullslam.sim.sensors import GRAVITY_MPS2, EncoderErrors

AREA_MARGIN_M = 4.0  # the as-built plating is drawn this far around the mission's path
SLOPE_STEP_M = 0.01  # girth step of the downhill-slope table of the slide
WAVE_COMPONENTS = 5  # the wave pressure is a sum of this many swell components
ENCODERS = ("front", "left", "right", "steer")
ENVELOPE_STEPS = 4  # offsets each side along the way at which a wheel meets the relief


@dataclass(frozen=True)
class Truth:
    """The true world of a mission, where it differs from the scenario's (nominal) config.

    Attributes:
        config: the scenario as simulated: robot and sonar as built, the hull as built
            (smooth part), and the events with the drawn faults (encoder dropouts, IMU gaps,
            stuck depth readings). Without realism, the config itself.
        map_objects: the design drawing's objects (objects.yaml).
        objects: the objects as built (what the sonar sees, what the wheels roll over).
        deviation: the plating's offset from the smooth hull, None when the hull part is off.
        skid: the wheels' sideways motion, None when the wheels part is off.
        sonar_yaw_rad: the sonar head's heading error on the robot.
        steer_offset_rad: the steering encoder's zero error.
        latency_s: sonar time stamp minus ping time.
        drawn: every drawn value by name, for truth/realism.yaml.
    """

    config: ScenarioConfig
    map_objects: list[HullObject]
    objects: list[HullObject]
    deviation: HullDeviation | None = None
    skid: Skid | None = None
    sonar_yaw_rad: float = 0.0
    steer_offset_rad: float = 0.0
    latency_s: float = 0.0
    drawn: dict[str, float] = field(default_factory=dict)


def realize(config: ScenarioConfig, rngs: dict[str, np.random.Generator]) -> Truth:
    """Draw the as-built robot, sonar and hull and the wheels' skid (before any motion)."""
    r = config.realism
    design = config.hull.build()
    map_objects = build_objects(config.world, design)
    robot, sonar, hull_cfg, objects = config.robot, config.sonar, config.hull, map_objects
    drawn: dict[str, float] = {}
    deviation = skid = None
    sonar_yaw = steer_offset = latency = 0.0
    if (c := r.part("calibration")) is not None:
        u = rngs["calibration"].uniform(-1.0, 1.0, 9)
        sonar = sonar.model_copy(update={
            "tilt_deg": sonar.tilt_deg + u[0] * c.sonar_tilt_deg,
            "height_m": sonar.height_m + u[2] * c.sonar_height_m,
            "mount_x_m": sonar.mount_x_m + u[3] * c.sonar_mount_m,
            "mount_y_m": sonar.mount_y_m + u[4] * c.sonar_mount_m})
        sonar_yaw = math.radians(u[1] * c.sonar_yaw_deg)
        robot = robot.model_copy(update={
            "wheel_radius_m": robot.wheel_radius_m * (1.0 + 0.01 * u[5] * c.wheel_radius_pct),
            "track_m": robot.track_m + u[6] * c.track_m, "arm_m": robot.arm_m + u[7] * c.arm_m})
        steer_offset = math.radians(u[8] * c.steer_offset_deg)
        drawn |= {f"sonar_{k}_error_{unit}": float(getattr(sonar, f"{k}_{unit}")
                                                   - getattr(config.sonar, f"{k}_{unit}"))
                  for k, unit in (("tilt", "deg"), ("height", "m"), ("mount_x", "m"),
                                  ("mount_y", "m"))}
        drawn |= {f"{k}_error_m": float(getattr(robot, f"{k}_m") - getattr(config.robot,
                                                                           f"{k}_m"))
                  for k in ("wheel_radius", "track", "arm")}
        drawn |= {"sonar_yaw_error_deg": math.degrees(sonar_yaw),
                  "steer_offset_error_deg": math.degrees(steer_offset)}
    if (h := r.part("hull")) is not None:
        rng = rngs["hull"]
        u = rng.uniform(-1.0, 1.0, 5)
        hull_cfg = HullConfig.model_validate(hull_cfg.model_dump() | {
            "beam_m": hull_cfg.beam_m + u[0] * h.beam_tol_m,
            "bilge_radius_m": hull_cfg.bilge_radius_m + u[1] * h.bilge_radius_tol_m,
            "draft_m": hull_cfg.draft_m + u[2] * h.draft_tol_m})
        scale = 1.0 + 0.01 * h.layout_pct * u[3:5]  # butt spacing, seam spacing
        objects = as_built_objects(map_objects, 0.5 * design.length_m, float(scale[0]),
                                   float(scale[1]), h.weld_position_m, h.object_position_m, rng)
        pts = reference_path(config).points
        area = (float(pts[:, 0].min()) - AREA_MARGIN_M, float(pts[:, 0].max()) + AREA_MARGIN_M,
                float(pts[:, 1].min()) - AREA_MARGIN_M, float(pts[:, 1].max()) + AREA_MARGIN_M)
        deviation = HullDeviation.draw(h.waviness_m, h.panel_length_m, h.panel_width_m,
                                       h.dent_depth_m, h.dent_radius_m, h.dents_per_100m2,
                                       area, rng)
        drawn |= {f"hull_{k}_error_m": float(getattr(hull_cfg, f"{k}_m")
                                             - getattr(config.hull, f"{k}_m"))
                  for k in ("beam", "bilge_radius", "draft")}
        drawn |= {"butt_spacing_scale": float(scale[0]), "seam_spacing_scale": float(scale[1]),
                  "dents": len(deviation.dents), "plating_max_depth_m": deviation.max_depth_m}
    if (w := r.part("wheels")) is not None:
        rng = rngs["wheel_realism"]
        understeer = max(0.0, 0.01 * rng.normal(w.understeer_pct, w.understeer_pct / 3.0))
        true_hull = hull_cfg.build()
        g = np.arange(-1.0, true_hull.girth_total_m + 1.0, SLOPE_STEP_M)
        downhill = -true_hull.frame(0.0, g)[:, 2, 1]  # gravity (0, 0, -1) along e_g
        skid = Skid(understeer, w.skid_frac, w.slide_mps, w.wander_mps, g, downhill)
        drawn["understeer_pct"] = 100.0 * understeer
    if (tm := r.part("timing")) is not None:
        latency = max(0.0, float(rngs["timing"].normal(tm.sonar_latency_s,
                                                       tm.sonar_latency_sd_s)))
        drawn["sonar_latency_s"] = latency
    truth_config = config.model_copy(update={"robot": robot, "sonar": sonar, "hull": hull_cfg})
    return Truth(truth_config, map_objects, objects, deviation, skid, sonar_yaw, steer_offset,
                 latency, drawn)


def as_built_objects(objects: list[HullObject], s_ref_m: float, butt_scale: float,
                     seam_scale: float, weld_sd_m: float, object_sd_m: float,
                     rng: np.random.Generator) -> list[HullObject]:
    """The drawing's objects as built: weld butts at s_ref + (s - s_ref) x butt_scale, seams at
    g x seam_scale, each weld moved by N(0, weld_sd_m) across itself, every other object by
    N(0, object_sd_m) in s and g. Same ids, same order."""
    out = []
    for o in objects:
        e = rng.normal(0.0, 1.0, 2)
        if o.type == "weld_butt":
            o = _moved(o, s_ref_m + (o.s_m - s_ref_m) * butt_scale + weld_sd_m * e[0], o.g_m)
        elif o.type == "weld_seam":
            o = _moved(o, o.s_m, o.g_m * seam_scale + weld_sd_m * e[0])
        else:
            o = _moved(o, o.s_m + object_sd_m * e[0], o.g_m + object_sd_m * e[1])
        out.append(o)
    return out


def _moved(o: HullObject, s_m: float, g_m: float) -> HullObject:
    return HullObject(o.id, o.type, float(s_m), float(max(g_m, 0.0)), o.length_m, o.width_m,
                      o.height_m, o.label)


# --- the body on its wheels ----------------------------------------------------------------
@dataclass(frozen=True)
class BodyContact:
    """What the front, left and right wheels rest on: the ground's height above the smooth
    hull along its normal (m), at the motion samples, and whether each is on a weld bead.

    Attributes:
        t: (N,) s. height: (N, 3) m, front, left, right. on_weld: (N, 3) bool.
        arm_m, track_m: the true wheel geometry (front wheel ahead of the rear-axle centre,
            rear wheel spacing).
    """

    t: np.ndarray
    height: np.ndarray
    on_weld: np.ndarray
    arm_m: float
    track_m: float

    def pose(self, hull: Hull, motion: MotionTruth) -> tuple[np.ndarray, np.ndarray]:
        """Ship-frame pose (sRb (N, 3, 3), origin (N, 3) m) of the body at motion's samples.

        The rear-axle centre lies at the mean of the rear contacts' heights along the normal;
        body x points to the front contact, body y from the right to the left contact.
        """
        hf, hl, hr = (np.interp(motion.t, self.t, self.height[:, i]) for i in range(3))
        h0 = 0.5 * (hl + hr)
        zero = np.zeros_like(h0)
        x = np.stack([np.full_like(h0, self.arm_m), zero, hf - h0], axis=-1)
        y = np.stack([zero, np.full_like(h0, self.track_m), hl - hr], axis=-1)
        z = np.cross(x, y)
        z /= np.linalg.norm(z, axis=-1, keepdims=True)
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        tilt = np.stack([x, np.cross(z, x), z], axis=-1)  # columns: the body axes
        sRf, p = hull.pose(motion.s, motion.g, motion.yaw)  # the body flat on the hull
        return sRf @ tilt, p + h0[:, None] * sRf[..., :, 2]


def wheel_tracks(motion: MotionTruth, arm_m: float, track_m: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Chart positions (s, g), each (N, 3), of the front, left and right wheel contacts."""
    c, sn = np.cos(motion.yaw), np.sin(motion.yaw)
    bx = np.array([arm_m, 0.0, 0.0])
    by = np.array([0.0, 0.5 * track_m, -0.5 * track_m])
    s = motion.s[:, None] + c[:, None] * bx - sn[:, None] * by
    g = motion.g[:, None] + sn[:, None] * bx + c[:, None] * by
    return s, g


def body_contact(motion: MotionTruth, truth: Truth, rng: np.random.Generator) -> BodyContact:
    """The ground under each wheel: the as-built plating (realism.hull), and with
    realism.body the fouling the wheels press on and the weld beads and boxes of the as-built
    objects, as a wheel rolls over them (the envelope of its circle along its way)."""
    config = truth.config
    robot = config.robot
    s, g = wheel_tracks(motion, robot.arm_m, robot.track_m)
    height = np.zeros(s.shape)
    if truth.deviation is not None:
        height += truth.deviation.offset(s, g)
    app = Appearance(config.world, config.hull.build(), truth.objects, rng=rng)
    relief, on_weld = app.relief(s, g)
    if (b := config.realism.part("body")) is not None:
        seed = int(rng.integers(0, 2**31 - 1))
        p = config.world.fouling.patch_scale_m
        patches = 1.0 + 0.5 * value_noise(s / p, g / p, seed)
        height += b.fouling_thickness_m * app.fouling_level(s, g) * patches
        height += wheel_envelope(app, s, g, motion.yaw, robot.wheel_radius_m, relief)
    return BodyContact(motion.t, height, on_weld, robot.arm_m, robot.track_m)


def wheel_envelope(app: Appearance, s: np.ndarray, g: np.ndarray, yaw: np.ndarray,
                   radius_m: float, relief: np.ndarray) -> np.ndarray:
    """Lift (m) of wheels of ``radius_m`` at chart points (s, g) (N, 3) heading ``yaw`` (N,):
    max over offsets u along the way of relief(p + u) - u^2 / (2 radius), the circle resting
    on the relief (``relief``: at u = 0), up to the tallest object the wheel can climb."""
    tallest = max([app.world.weld_height_m, *(o.height_m for o in app.objects)])
    reach = math.sqrt(2.0 * radius_m * min(tallest, radius_m))
    lift = relief.astype(float)
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    for u in np.linspace(-reach, reach, 2 * ENVELOPE_STEPS + 1):
        if u != 0.0:
            ahead, _ = app.relief(s + u * cy, g + u * sy)
            lift = np.maximum(lift, ahead - u * u / (2.0 * radius_m))
    return lift


# --- wheels --------------------------------------------------------------------------------
def encoder_errors(motion: MotionTruth, truth: Truth, contact: BodyContact | None,
                   nominal_radius_m: float, rng: np.random.Generator
                   ) -> tuple[EncoderErrors, list[EncoderFailureConfig]]:
    """The encoders' extra spin (a wheel slipping alone, lifting off weld beads), the robot's
    nominal radius and steering zero, and the drawn encoder dropouts."""
    w = truth.config.realism.part("wheels")
    radius = None if nominal_radius_m == truth.config.robot.wheel_radius_m else nominal_radius_m
    if w is None:
        return EncoderErrors(None, radius, truth.steer_offset_rad), []
    n, duration = len(motion.t), motion.duration_s
    dt = duration / max(n - 1, 1)
    turning = np.abs(np.column_stack([motion.v_front, motion.v_left, motion.v_right]))
    spin = np.zeros((n, 3))
    for i in range(3):  # one wheel slipping while the others grip
        for t0, t1 in _episodes(rng, w.single_slip_per_min / 60.0, w.single_slip_s, duration):
            k = (motion.t >= t0) & (motion.t < t1)
            spin[k, i] += 0.01 * w.single_slip_pct * turning[k, i]
    if contact is not None:  # lifting off a weld bead: the wheel spins free across it
        for i in range(3):
            on = contact.on_weld[:, i].astype(np.int8)
            edges = np.diff(np.concatenate([[0], on, [0]]))
            for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                            strict=True):
                if rng.random() < w.lift_probability:
                    spin[a:b, i] += w.lift_spin_m / ((b - a) * dt)
    failures = [EncoderFailureConfig(sensor=name, mode="dropout", t_start_s=t0, t_end_s=t1)
                for name in ENCODERS
                for t0, t1 in _episodes(rng, w.dropout_per_min / 60.0, w.dropout_s, duration)]
    return EncoderErrors(spin, radius, truth.steer_offset_rad), failures


def _episodes(rng: np.random.Generator, rate_per_s: float, mean_s: float, duration_s: float
              ) -> list[tuple[float, float]]:
    """Poisson episodes over [0, duration_s): starts uniform, lengths U(0.5, 1.5) x mean_s."""
    n = int(rng.poisson(rate_per_s * duration_s))
    start = np.sort(rng.uniform(0.0, duration_s, n))
    length = mean_s * rng.uniform(0.5, 1.5, n)
    return [(float(a), float(a + b)) for a, b in zip(start, length, strict=True)]


# --- depth ---------------------------------------------------------------------------------
def depth_errors(t: np.ndarray, depth_m: np.ndarray, config: ScenarioConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Depth reading errors (m) at times t (s) of a sensor at true depths ``depth_m``:
    temperature settling and drift, the waterline moving, wave pressure (realism.depth)."""
    d = config.realism.part("depth")
    if d is None or len(t) == 0:
        return np.zeros(len(t))
    pct_m = config.sensors.depth.full_scale_m / 100.0
    settle = rng.normal(0.0, d.settle_fs_pct * pct_m) * np.exp(-(t - t[0]) / d.settle_time_s)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    drift = gauss_markov(len(t), dt, d.drift_fs_pct * pct_m, d.drift_time_s, rng)[:, 0]
    level = d.level_amplitude_m * np.sin(2.0 * np.pi * t / d.level_period_s
                                         + rng.uniform(0.0, 2.0 * np.pi))
    period = d.wave_period_s * rng.uniform(0.8, 1.25, WAVE_COMPONENTS)
    phase = rng.uniform(0.0, 2.0 * np.pi, WAVE_COMPONENTS)
    k = 4.0 * np.pi**2 / (GRAVITY_MPS2 * period**2)  # deep-water wave number, 1/m
    waves = (d.wave_amplitude_m / math.sqrt(WAVE_COMPONENTS)) * np.sum(
        np.exp(-np.outer(np.maximum(depth_m, 0.0), k))
        * np.sin(2.0 * np.pi * t[:, None] / period + phase), axis=1)
    return settle + drift + level + waves


def hold(t: np.ndarray, values: np.ndarray, windows: list[WindowConfig]) -> np.ndarray:
    """Values that repeat the last reading before each window inside it (a stuck sensor)."""
    out = values.copy()
    for wdw in windows:
        rows = np.flatnonzero((t >= wdw.t_start_s) & (t < wdw.t_end_s))
        if len(rows):
            out[rows] = out[rows[0] - 1] if rows[0] > 0 else out[rows[0]]
    return out


def stuck_windows(duration_s: float, config: ScenarioConfig, rng: np.random.Generator
                  ) -> list[WindowConfig]:
    """The drawn stuck-reading windows of the depth sensor (realism.depth)."""
    d = config.realism.part("depth")
    if d is None:
        return []
    return [WindowConfig(t_start_s=a, t_end_s=b)
            for a, b in _episodes(rng, d.stuck_per_hour / 3600.0, d.stuck_s, duration_s)]


# --- timing --------------------------------------------------------------------------------
def frame_times(duration_s: float, truth: Truth, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
    """Ping times and time stamps (s) of the sonar frames that reach the recording.

    Pings every 1 / rate_hz; without realism.timing the stamp is the ping time. With it, the
    stamp is ping + latency + N(0, stamp_jitter_s) (jitter within +-0.4 periods, so stamps
    increase) and ``frame_drop_pct`` % of the frames are lost.
    """
    rate = truth.config.sonar.rate_hz
    ping = np.arange(0.0, duration_s + 1e-9, 1.0 / rate)
    tm = truth.config.realism.part("timing")
    if tm is None:
        return ping, ping
    jitter = np.clip(rng.normal(0.0, tm.stamp_jitter_s, len(ping)), -0.4 / rate, 0.4 / rate)
    keep = rng.random(len(ping)) >= 0.01 * tm.frame_drop_pct
    return ping[keep], (ping + truth.latency_s + jitter)[keep]


def imu_gap_windows(duration_s: float, config: ScenarioConfig, rng: np.random.Generator
                    ) -> list[WindowConfig]:
    """The drawn IMU gaps (realism.timing)."""
    tm = config.realism.part("timing")
    if tm is None:
        return []
    return [WindowConfig(t_start_s=a, t_end_s=b)
            for a, b in _episodes(rng, tm.imu_gaps_per_hour / 3600.0, tm.imu_gap_s, duration_s)]


def without_windows(imu: ImuSeries, windows: list[WindowConfig]) -> ImuSeries:
    """The IMU stream with its samples inside the windows removed (dropouts, gaps)."""
    if not windows:
        return imu
    keep = np.ones(len(imu.t), bool)
    for w in windows:
        keep &= ~((imu.t >= w.t_start_s) & (imu.t < w.t_end_s))
    return ImuSeries(imu.t[keep], imu.gyro[keep], imu.accel[keep],
                     None if imu.quat is None else imu.quat[keep])


def with_stuck(depth: DepthSeries, windows: list[WindowConfig]) -> DepthSeries:
    return DepthSeries(depth.t, hold(depth.t, depth.depth, windows)) if windows else depth
