"""Sensor models: wheel and steering encoders, IMU (gyro, accelerometer, orientation), depth.

All take the true motion (``hullslam.sim.robot.MotionTruth``, planar in the hull chart) and a
``numpy.random.Generator``; nothing global. Frames: ship S (x bow, y port, z up, gravity
(0, 0, -9.80665) m/s^2), body B (x forward, y left, z out of the hull), sRb = ``Hull.pose``.
Sensor sample times start at the first motion sample and are spaced 1 / rate_hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from hullslam.config.schema import CreepConfig, ScenarioConfig
from hullslam.hull.surface import Hull
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.sim.robot import MotionTruth, gauss_markov

if TYPE_CHECKING:  # the realism module builds on this one
    from hullslam.sim.realism import BodyContact

GRAVITY_MPS2 = 9.80665
G_SHIP = np.array([0.0, 0.0, -GRAVITY_MPS2])  # gravity in the ship frame, m/s^2
ALLAN_PEAK_GM = 0.6174  # peak Allan deviation of a first-order Gauss-Markov process / its sigma
_WHEEL_COLUMNS = {"front": "v_front", "left": "v_left", "right": "v_right", "steer": "steer"}


def sample_times(motion: MotionTruth, rate_hz: float) -> np.ndarray:
    """Sensor sample times in s over the span of the motion, spaced 1 / rate_hz."""
    n = int(math.floor((motion.t[-1] - motion.t[0]) * rate_hz + 1e-9)) + 1
    return motion.t[0] + np.arange(n) / rate_hz


# --- wheels --------------------------------------------------------------------------------
def wheel_creep(n: int, dt_s: float, config: CreepConfig, rng: np.random.Generator
                ) -> np.ndarray:
    """Creep of the front, left and right wheels at n motion samples, shape (n, 3), as a
    fraction (0.04 = the wheel turns 4 % more than the ground it covers)."""
    constant = rng.normal(config.mean_pct, config.sd_pct, 3)
    walk = gauss_markov(n, dt_s, config.walk_pct, config.time_s, rng, width=3)
    return 0.01 * (constant[None, :] + walk)


@dataclass(frozen=True)
class EncoderErrors:
    """Encoder errors beyond noise and creep (``realism``).

    spin_mps: (N, 3) extra surface speed of the front, left and right wheels at the motion
    samples (a wheel slipping alone, lifting off a weld). wheel_radius_m: the radius the
    robot converts pulses with (its calibration), when it differs from the true one the
    config's robot has. steer_offset_rad: the steering encoder's zero error (reading - truth).
    """

    spin_mps: np.ndarray | None = None
    wheel_radius_m: float | None = None
    steer_offset_rad: float = 0.0


def mission_creep(motion: MotionTruth, config: ScenarioConfig, rng: np.random.Generator
                  ) -> np.ndarray:
    """The wheels' creep over a mission (``world.creep``), shape (len(motion.t), 3): front,
    left, right at the motion samples, as a fraction."""
    dt_truth = np.diff(motion.t)
    return wheel_creep(len(motion.t), float(dt_truth[0]) if len(dt_truth) else 1.0,
                       config.world.creep, rng)


def simulate_wheels(
    motion: MotionTruth, config: ScenarioConfig, rng: np.random.Generator,
    errors: EncoderErrors | None = None,
    creep: np.ndarray | None = None,
) -> tuple[WheelSeries, list[dict[str, str | float]]]:
    """Wheel and steering encoder readings and the encoder failure intervals.

    Wheel speed at sample k = (encoder pulses counted over (t[k-1], t[k]]) * 2 pi r / ppr *
    rate + white noise ``speed_noise_mps``. Pulse counts are integer increments of the floor of
    the wheel's cumulative turning; the fractional remainder carries over, so no distance is
    lost. The wheels turn as commanded (``motion.v_*``), slip or not, times (1 + creep) with
    each wheel's creep from ``world.creep``. Steering: the true angle quantised to
    ``steer_steps`` per turn, plus white noise ``steer_noise_deg``.

    Failures from ``events.encoder_failures`` over [t_start_s, t_end_s): ``stuck`` holds the
    last value before the failure, ``zero`` reads 0, ``dropout`` reads NaN. ``errors`` adds
    the wheels' extra spin (counted), the robot's own radius (pulses are counted on the true
    wheel, converted with this one) and a steering zero offset.

    creep: the wheels' creep (:func:`mission_creep`), drawn from ``rng`` first when not given.

    Returns:
        The series and the failures as dicts {sensor, mode, t_start, t_end} (s) for truth/.
    """
    wc = config.sensors.wheels
    t = sample_times(motion, wc.rate_hz)
    errors = errors if errors is not None else EncoderErrors()
    pulse_m = 2.0 * math.pi * config.robot.wheel_radius_m / wc.pulses_per_rev
    read_pulse_m = pulse_m if errors.wheel_radius_m is None else (
        2.0 * math.pi * errors.wheel_radius_m / wc.pulses_per_rev)
    dt_truth = np.diff(motion.t)
    creep = mission_creep(motion, config, rng) if creep is None else creep
    columns: dict[str, np.ndarray] = {}
    for i, name in enumerate(("v_front", "v_left", "v_right")):
        # Wheel speeds are held over each motion step: the turned distance is piecewise linear.
        turning = getattr(motion, name)[:-1] * (1.0 + creep[:-1, i])
        if errors.spin_mps is not None:
            turning = turning + errors.spin_mps[:-1, i]
        turned_m = np.concatenate([[0.0], np.cumsum(turning * dt_truth)])
        counts = np.floor(np.interp(t, motion.t, turned_m) / pulse_m)
        speed = np.diff(counts, prepend=counts[0]) * read_pulse_m * wc.rate_hz
        columns[name] = speed + rng.normal(0.0, wc.speed_noise_mps, len(t))
    step_rad = 2.0 * math.pi / wc.steer_steps
    steer = np.round((np.interp(t, motion.t, motion.steer) + errors.steer_offset_rad)
                     / step_rad) * step_rad
    columns["steer"] = steer + rng.normal(0.0, math.radians(wc.steer_noise_deg), len(t))

    failures: list[dict[str, str | float]] = []
    for f in config.events.encoder_failures:
        col = columns[_WHEEL_COLUMNS[f.sensor]]
        rows = np.flatnonzero((t >= f.t_start_s) & (t < f.t_end_s))
        if f.mode == "stuck":
            col[rows] = col[rows[0] - 1] if len(rows) and rows[0] > 0 else 0.0
        elif f.mode == "zero":
            col[rows] = 0.0
        else:
            col[rows] = np.nan
        failures.append({"sensor": f.sensor, "mode": f.mode,
                         "t_start": float(f.t_start_s), "t_end": float(f.t_end_s)})
    return WheelSeries(t=t, **columns), failures


# --- IMU -----------------------------------------------------------------------------------
def body_pose(hull: Hull, motion: MotionTruth, body: BodyContact | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Ship-frame pose (sRb (N, 3, 3), origin (N, 3) m) of the body at the motion samples: on
    the hull's surface, or lifted and tilted by what its wheels rest on (``body``)."""
    if body is None:
        return hull.pose(motion.s, motion.g, motion.yaw)
    return body.pose(hull, motion)


def simulate_imu(
    motion: MotionTruth, hull: Hull, config: ScenarioConfig, rng: np.random.Generator,
    body: BodyContact | None = None,
) -> ImuSeries:
    """IMU readings in the body frame from the true 3-D motion on the hull (see body_pose).

    gyro (rad/s): body angular velocity from the true attitude sRb(t) = ``hull.pose``, by
    central differences log(sRb[k-1]^T sRb[k+1]) / (2 dt) (crossing a bilge gives real roll and
    pitch rates), plus white noise density * sqrt(rate) and a bias: a constant drawn with sigma
    = bias stability plus a Gauss-Markov term (correlation time ``bias_corr_time_s``) whose
    Allan deviation peaks at the in-run bias stability.

    accel (m/s^2): specific force sRb^T (a_ship - g_ship), with a_ship the second derivative of
    the body origin's path (central differences at the motion rate, interpolated), plus white
    noise and a bias modelled as for the gyro. At rest on the vertical port side it reads +9.81
    along the body axis pointing up; on the flat bottom it reads -9.81 on body z (z points down).

    quat (x, y, z, w), rotation local-level <- body, local level = ship axes (z up): the true
    attitude, tilted by white roll/pitch noise ``attitude_noise_deg`` about horizontal axes, and
    turned about the vertical by the integral of the gyro bias' vertical component (yaw drift,
    no magnetometer; zero at the start).

    Observability: gravity is fixed in the ship frame, so the accelerometer measures the body's
    attitude up to a rotation about the vertical. On the vertical side the hull normal is
    horizontal, so turning on the hull (yaw) rotates the body about a horizontal axis and the
    accelerometer direction in the body frame changes with yaw: heading along the hull is
    observable from gravity. On the flat bottom the normal is vertical, yaw is a rotation about
    gravity and the accelerometer reads the same for every yaw: heading is unobservable there.
    """
    ic = config.sensors.imu
    t = sample_times(motion, ic.rate_hz)
    n = len(t)
    at = motion.at(t)
    sRb, _ = body_pose(hull, at, body)

    # Angular velocity in the body frame.
    gyro = np.zeros((n, 3))
    if n >= 3:
        b0Rb2 = np.matmul(sRb[:-2].transpose(0, 2, 1), sRb[2:])
        gyro[1:-1] = log_so3(b0Rb2) / (t[2:] - t[:-2])[:, None]
        gyro[0], gyro[-1] = gyro[1], gyro[-2]
    elif n == 2:
        gyro[:] = log_so3(sRb[0].T @ sRb[1]) / (t[1] - t[0])

    # Acceleration of the body origin in the ship frame, from its sampled path.
    p = hull.point(motion.s, motion.g) if body is None else body_pose(hull, motion, body)[1]
    a_ship = np.zeros((n, 3))
    if len(motion.t) >= 3:
        v_mid = np.diff(p, axis=0) / np.diff(motion.t)[:, None]
        t_mid = 0.5 * (motion.t[1:] + motion.t[:-1])
        a_node = np.diff(v_mid, axis=0) / np.diff(t_mid)[:, None]  # at motion.t[1:-1]
        a_ship = np.column_stack([np.interp(t, motion.t[1:-1], a_node[:, i]) for i in range(3)])
    accel = np.einsum("nji,nj->ni", sRb, a_ship - G_SHIP)

    dt = 1.0 / ic.rate_hz
    gyro_bias = _bias(n, dt, math.radians(ic.gyro_bias_stability_deg_h) / 3600.0,
                      ic.bias_corr_time_s, rng)
    gyro += gyro_bias + rng.normal(
        0.0, math.radians(ic.gyro_noise_deg_s_rthz) * math.sqrt(ic.rate_hz), (n, 3))
    accel += _bias(n, dt, ic.accel_bias_stability_ug * 1e-6 * GRAVITY_MPS2,
                   ic.bias_corr_time_s, rng)
    accel += rng.normal(0.0, ic.accel_noise_ug_rthz * 1e-6 * GRAVITY_MPS2 * math.sqrt(ic.rate_hz),
                        (n, 3))

    quat = None
    if ic.orientation_output:
        bias_up = np.einsum("nj,nj->n", sRb[:, 2, :], gyro_bias)  # vertical part, ship frame
        drift = np.concatenate([[0.0], np.cumsum(0.5 * (bias_up[1:] + bias_up[:-1]) * dt)])
        tilt = np.zeros((n, 3))
        tilt[:, :2] = rng.normal(0.0, math.radians(ic.attitude_noise_deg), (n, 2))
        heading_drift = Rotation.from_rotvec(np.outer(drift, [0.0, 0.0, 1.0])).as_matrix()
        lRb = heading_drift @ Rotation.from_rotvec(tilt).as_matrix() @ sRb
        quat = Rotation.from_matrix(lRb).as_quat(canonical=True)  # x, y, z, w with w >= 0
    return ImuSeries(t=t, gyro=gyro, accel=accel, quat=quat)


def log_so3(aRb: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) in rad of rotation matrices (..., 3, 3), angles below pi."""
    vee = np.stack([aRb[..., 2, 1] - aRb[..., 1, 2], aRb[..., 0, 2] - aRb[..., 2, 0],
                    aRb[..., 1, 0] - aRb[..., 0, 1]], axis=-1)
    sin_angle = 0.5 * np.linalg.norm(vee, axis=-1)
    cos_angle = 0.5 * (np.trace(aRb, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(sin_angle, cos_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(sin_angle > 1e-12, angle / (2.0 * sin_angle), 0.5)
    return vee * scale[..., None]


def _bias(n: int, dt_s: float, stability: float, tau_s: float,
          rng: np.random.Generator) -> np.ndarray:
    """Bias (n, 3): turn-on constant (sigma = stability) + Gauss-Markov in-run term."""
    turn_on = rng.normal(0.0, stability, 3)
    in_run = gauss_markov(n, dt_s, stability / ALLAN_PEAK_GM, tau_s, rng, width=3)
    return turn_on[None, :] + in_run


# --- depth ---------------------------------------------------------------------------------
def depth_offset(config: ScenarioConfig, rng: np.random.Generator) -> float:
    """The depth sensor's offset for a mission (m, reading - true depth): drawn with sigma =
    total_error_fs_pct % of the full scale / 3 (the total error as a 3-sigma bound)."""
    dc = config.sensors.depth
    return float(rng.normal(0.0, dc.total_error_fs_pct * (dc.full_scale_m / 100.0) / 3.0))


def simulate_depth(
    motion: MotionTruth, hull: Hull, config: ScenarioConfig, rng: np.random.Generator,
    body: BodyContact | None = None,
    offset_m: float | None = None,
) -> DepthSeries:
    """Depth (m, = -z in the ship frame) of the sensor at the body lever arm.

    The sensor sits at (lever_x_m, lever_y_m, lever_z_m) in the body frame. Errors: white noise
    with sigma accuracy_fs_pct % of the full scale, and one constant offset per mission
    (``offset_m``; :func:`depth_offset` draws it from ``rng`` first when not given). ``body``:
    the body's true contact pose (realism), else the robot sits on the hull.
    """
    dc = config.sensors.depth
    t = sample_times(motion, dc.rate_hz)
    at = motion.at(t)
    sRb, p = body_pose(hull, at, body)
    lever_b = np.array([dc.lever_x_m, dc.lever_y_m, dc.lever_z_m])
    depth = -(p + sRb @ lever_b)[:, 2]
    pct_m = dc.full_scale_m / 100.0  # 1 % of the full scale, in m
    offset = depth_offset(config, rng) if offset_m is None else offset_m
    depth = depth + offset + rng.normal(0.0, dc.accuracy_fs_pct * pct_m, len(t))
    return DepthSeries(t=t, depth=depth)
