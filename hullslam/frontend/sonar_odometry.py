"""Sonar odometry over a recording: register frame pairs, turn sonar motion into body motion
(thesis Appendix B, exact for the lever arm), reject outliers, chain the plate trajectory.

Body frame B: x forward, y left, origin at the robot's centre of rotation; the sonar sits at
(mount_x_m, mount_y_m) in B. A registration gives sonar frame 2 in sonar frame 1 (s1Ts2); the
body moved b1Tb2 = bTs s1Ts2 sTb, i.e. the thesis's v_robot = v_sonar + r_sonar x omega, but
without linearising the rotation.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError
from hullslam.config.frontend import SonarOdometryConfig, psr_threshold
from hullslam.config.schema import SensorsConfig
from hullslam.constraints import Odometry, planar_covariance
from hullslam.frontend.registration import Preset, ThesisPreset, get_preset, register_sonar
from hullslam.geometry import se3
from hullslam.geometry.sonar import SonarGeometry, waterline_mask
from hullslam.io.recording import Recording
from hullslam.trajectory import Trajectory

Progress = Callable[[Iterable, int, str], Iterable]


@dataclass(frozen=True)
class SonarOdometryResult:
    """Every registration of a run, the accepted body motions, and the chained trajectory.

    Per pair p (arrays of shape (P,)): frame indices k1, k2; times t1, t2 (s); the registration
    (tx_px, ty_px of the Cartesian fan, dtheta_rad, psr of the translation and of the rotation,
    time_ms, masked_pct); the body motion (dx_m, dy_m forward/left in body 1, dyaw_rad; zero
    at a standstill); ``accepted``, ``standstill`` and the rejection ``reason`` ("" when
    accepted). trajectory: the chained body poses in the plate frame at t1[0] and every t2.
    constraints: one Odometry (source "sonar") per accepted pair, keyed by pair end points
    (key = pair index, 0 at the start).
    """

    k1: np.ndarray
    k2: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    tx_px: np.ndarray
    ty_px: np.ndarray
    dtheta_rad: np.ndarray
    psr: np.ndarray
    psr_rotation: np.ndarray
    time_ms: np.ndarray
    masked_pct: np.ndarray  # share of the polar bins masked (waterline), %
    dx_m: np.ndarray
    dy_m: np.ndarray
    dyaw_rad: np.ndarray
    accepted: np.ndarray
    standstill: np.ndarray  # (P,) bool: zero motion emitted (``is_standstill``)
    reason: tuple[str, ...]
    trajectory: Trajectory
    constraints: tuple[Odometry, ...]
    psr_min: float  # the PSR threshold that was applied

    @property
    def speed_mps(self) -> np.ndarray:
        """Body speed of each pair from its measured motion, m/s."""
        return np.hypot(self.dx_m, self.dy_m) / (self.t2 - self.t1)


def calibrated_covariance(cov: np.ndarray, cfg: SonarOdometryConfig) -> np.ndarray:
    """The body-motion covariance (3, 3: x m, y m, yaw rad) of a pair with the calibration of
    ``cfg`` applied: D cov D + diag(floors)^2, D = sqrt of the variance factors."""
    d = np.sqrt([cfg.cov_scale_xy, cfg.cov_scale_xy, cfg.cov_scale_yaw])
    floors = np.array([cfg.sigma_floor_x_m, cfg.sigma_floor_y_m,
                       np.deg2rad(cfg.sigma_floor_yaw_deg)])
    return d[:, None] * cov * d[None, :] + np.diag(floors ** 2)


def forward_scale(geometry: SonarGeometry, preset: str | Preset) -> float:
    """Factor on the registered forward motion: the thesis's slant-range fans overstate it on
    the tilted sonar and it scales the forward speed by cos(tilt) (eq. B-1); the default
    preset's fans are projected onto the plate (1)."""
    if isinstance(get_preset(preset), ThesisPreset):
        return float(np.cos(np.deg2rad(geometry.tilt_deg)))
    return 1.0


def body_motion(s1Ts2: np.ndarray, cov_sonar: np.ndarray, mount_xy: tuple[float, float]
                ) -> tuple[np.ndarray, np.ndarray]:
    """Body motion b1Tb2 (4, 4) and its planar covariance (x, y, yaw) from the sonar's.

    cov_sonar: (3, 3) covariance of the sonar motion (x, y, yaw).
    """
    bTs = se3.planar(mount_xy[0], mount_xy[1], 0.0)
    b1Tb2 = bTs @ s1Ts2 @ se3.inverse(bTs)
    # t_b = t_s + (I - R) m, so d t_b / d yaw = -(dR/dyaw) m.
    yaw = se3.yaw_of(s1Ts2)
    mx, my = mount_xy
    jac = np.eye(3)
    jac[0, 2] = np.sin(yaw) * mx + np.cos(yaw) * my
    jac[1, 2] = -np.cos(yaw) * mx + np.sin(yaw) * my
    return b1Tb2, jac @ cov_sonar @ jac.T


def _gyro_yaw(rec: Recording, t1: float, t2: float) -> float | None:
    """Yaw change about body z integrated from the gyro between t1 and t2 (rad)."""
    if rec.imu is None:
        return None
    t, wz = rec.imu.t, rec.imu.gyro[:, 2]
    inside = (t > t1) & (t < t2)
    grid = np.concatenate([[t1], t[inside], [t2]])
    return float(np.trapezoid(np.interp(grid, t, wz), grid))


def is_standstill(rec: Recording, cfg: SonarOdometryConfig, t1: float, t2: float,
                  xy_m: np.ndarray, cov_xy: np.ndarray) -> bool:
    """True when the wheels, the gyro and the sonar all say the robot did not move.

    Wheels: each encoder's mean speed over [t1, t2] under ``standstill_speed_mps`` (a
    slipping wheel still turns, so slip is not taken for rest); gyro (if recorded): mean yaw
    rate under ``standstill_yaw_rate_deg_s``; sonar: its translation xy_m (2,) within its
    covariance cov_xy (2, 2), squared Mahalanobis distance under ``standstill_chi2``. False
    without wheels.csv or encoder samples in the interval.
    """
    if not cfg.standstill or rec.wheels is None:
        return False
    w = rec.wheels
    inside = (w.t > t1) & (w.t <= t2)
    speeds = np.column_stack([w.v_front, w.v_left, w.v_right])[inside]
    finite = np.isfinite(speeds)
    n = finite.sum(axis=0)  # readings per encoder (a failed one may have none)
    if not np.any(n):
        return False
    means = np.where(finite, speeds, 0.0).sum(axis=0)[n > 0] / n[n > 0]
    wheel_speed = np.max(np.abs(means))
    if not wheel_speed < cfg.standstill_speed_mps:
        return False
    gyro = _gyro_yaw(rec, t1, t2)
    if gyro is not None and abs(gyro) / (t2 - t1) >= np.deg2rad(cfg.standstill_yaw_rate_deg_s):
        return False
    try:
        d2 = float(xy_m @ np.linalg.solve(cov_xy, xy_m))
    except np.linalg.LinAlgError:
        return False
    return d2 < cfg.standstill_chi2


def _wheel_speed(rec: Recording, t1: float, t2: float) -> float | None:
    """Mean of the thesis's wheel speed min(v_front, v_left, v_right) (eq. 7-1) over [t1, t2]."""
    if rec.wheels is None:
        return None
    w = rec.wheels
    inside = (w.t >= t1) & (w.t <= t2)
    if not np.any(inside):
        return None
    v = np.nanmin(np.column_stack([w.v_front, w.v_left, w.v_right])[inside], axis=1)
    return float(np.nanmean(v)) if np.any(np.isfinite(v)) else None


# Sensor history used for the waterline mask before a pair's first frame, s: the depth and
# the accelerometer's gravity direction are averaged over it (their noise would otherwise
# move the mask edge from pair to pair).
_ATTITUDE_WINDOW_S = 1.0
# The sonar depth is floored to this step (m), erring towards masking more, and the unit up
# vector's components are rounded to _UP_STEP (about 1 deg): the mask then stays the same,
# and its windows cached, over many pairs. Both are well inside waterline_margin_m.
_DEPTH_STEP_M = 0.05
_UP_STEP = 0.02
# A pair whose waterline mask leaves less than this share of the polar bins has too little
# hull in view to register; it is rejected (reason "waterline").
_MIN_HULL_SHARE = 0.25


def waterline_bins(rec: Recording, cfg: SonarOdometryConfig, t1: float, t2: float
                   ) -> np.ndarray | None:
    """Polar bins that see the hull only (not the water surface) over a pair, or None.

    The up direction in the body frame is the mean accelerometer reading (at the crawler's
    accelerations, gravity's reaction), the sonar depth the mean depth-sensor reading
    corrected by the lever arm between the depth sensor and the sonar along that direction.

    Returns:
        (n_range_bins, n_beams) bool, True where the bin can be used; None when the mask is
        off, the recording has no depth.csv or imu.csv, or no bin is masked.
    """
    on = cfg.registration.name == "default" if cfg.waterline_mask is None else cfg.waterline_mask
    if not on or rec.depth is None or rec.imu is None:
        return None
    t0 = t1 - _ATTITUDE_WINDOW_S
    up = _window_mean(rec.imu.t, rec.imu.accel, t0, t2)
    depth = _window_mean(rec.depth.t, rec.depth.depth[:, None], t0, t2)[0]
    g = rec.geometry
    sensors = rec.robot.sensors if rec.robot is not None else SensorsConfig()
    lever = np.array([sensors.depth.lever_x_m, sensors.depth.lever_y_m,
                      sensors.depth.lever_z_m])
    sonar = np.array([g.mount_x_m, g.mount_y_m, g.height_m])
    norm = float(np.linalg.norm(up))
    if not norm > 0:
        return None
    up = np.round(up / norm / _UP_STEP) * _UP_STEP
    depth_sonar = depth - float(up @ (sonar - lever)) / float(np.linalg.norm(up))
    depth_sonar = np.floor(depth_sonar / _DEPTH_STEP_M) * _DEPTH_STEP_M
    mask = waterline_mask(g, up, depth_sonar, cfg.waterline_margin_m,
                          np.deg2rad(cfg.waterline_elevation_factor * g.elevation_width_deg))
    return None if mask.all() else mask


def _window_mean(t: np.ndarray, values: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Mean of (N, D) samples with t0 <= t <= t1, or the sample nearest to t1 if none."""
    inside = (t >= t0) & (t <= t1)
    if np.any(inside):
        return values[inside].mean(axis=0)
    return values[int(np.argmin(np.abs(t - t1)))]


def start_pose(rec: Recording) -> np.ndarray:
    """The known start pose in the plate frame (first ground-truth pose), else the origin."""
    if rec.groundtruth is None:
        return np.eye(4)
    gt = rec.groundtruth.at(np.array([rec.frame_t[0]]))
    return se3.from_quat(gt.position, gt.quat)[0]


def run_sonar_odometry(rec: Recording, cfg: SonarOdometryConfig,
                       progress: Progress = lambda it, total, label: it) -> SonarOdometryResult:
    """Sonar odometry over every n_f-th frame pair of a recording."""
    geometry = rec.geometry
    mount = (geometry.mount_x_m, geometry.mount_y_m)
    pairs = [(k, k + cfg.n_f) for k in range(0, len(rec) - cfg.n_f, cfg.n_f)]
    if not pairs:
        raise HullSlamError(f"{rec.path}: {len(rec)} frames, sonar odometry with n_f = "
                            f"{cfg.n_f} needs at least {cfg.n_f + 1}")
    rows: list[dict] = []
    steps: list[np.ndarray] = []
    constraints: list[Odometry] = []
    velocity = np.zeros(3)  # last accepted (dx, dy, dyaw) per second, bridges rejections
    image2, k_loaded = None, -1
    sigma_rp = np.deg2rad(cfg.sigma_roll_pitch_deg)
    psr_min = psr_threshold(cfg)
    scale_x = forward_scale(geometry, cfg.registration)
    for p, (k1, k2) in enumerate(progress(pairs, len(pairs), "register")):
        image1 = image2 if k_loaded == k1 else rec.frame(k1)
        image2, k_loaded = rec.frame(k2), k2
        t1, t2 = float(rec.frame_t[k1]), float(rec.frame_t[k2])
        dt = t2 - t1
        mask = waterline_bins(rec, cfg, t1, t2)
        too_little_hull = mask is not None and mask.mean() < _MIN_HULL_SHARE
        reg = register_sonar(image1, image2, geometry, cfg.registration, width_px=cfg.width_px,
                             mask=None if too_little_hull else mask,
                             centre=cfg.rotation_centre)
        gyro = _gyro_yaw(rec, t1, t2)
        if cfg.rotation == "gyro" and gyro is None:
            raise HullSlamError(f"{rec.path}: sonar_odometry.rotation is 'gyro' but there is no "
                                f"imu.csv")
        dtheta = gyro if cfg.rotation == "gyro" else reg.dtheta_rad
        s1Ts2 = se3.planar(reg.x_m * scale_x, reg.y_m, dtheta)
        b1Tb2, cov = body_motion(s1Ts2, reg.cov, mount)
        cov = calibrated_covariance(cov, cfg)
        dx, dy, dyaw = b1Tb2[0, 3], b1Tb2[1, 3], se3.yaw_of(b1Tb2)
        psr = min(reg.translation.psr, reg.rotation.psr)
        reason = ""
        wheel = _wheel_speed(rec, t1, t2)
        still = is_standstill(rec, cfg, t1, t2, np.array([reg.x_m, reg.y_m]), reg.cov[:2, :2])
        if still:
            # Zero motion, as certain as the sensors' agreement allows: integrating the
            # registration noise at rest would drift (the wheel-slip run's final stop).
            b1Tb2 = np.eye(4)
            cov = np.diag([cfg.standstill_sigma_m**2, cfg.standstill_sigma_m**2,
                           np.deg2rad(cfg.standstill_sigma_yaw_deg)**2])
            dx = dy = dyaw = 0.0
        elif too_little_hull:
            reason = "waterline"
        elif not np.isfinite(psr) or psr < psr_min:
            reason = "psr"
        elif np.hypot(dx, dy) / dt > cfg.max_speed_mps:
            reason = "speed"
        elif abs(dyaw) / dt > np.deg2rad(cfg.max_yaw_rate_deg_s):
            reason = "yaw_rate"
        elif cfg.gyro_gate_deg is not None and gyro is not None and \
                abs(dyaw - gyro) > np.deg2rad(cfg.gyro_gate_deg):
            reason = "gyro"
        elif cfg.wheel_gate_mps is not None and wheel is not None and \
                abs(np.hypot(dx, dy) / dt - wheel) > cfg.wheel_gate_mps:
            reason = "wheels"
        accepted = reason == ""
        if accepted:
            velocity = np.array([dx, dy, dyaw]) / dt
            constraints.append(Odometry(p, p + 1, b1Tb2,
                                        planar_covariance(cov, (sigma_rp, sigma_rp, cfg.sigma_z_m)),
                                        "sonar"))
            steps.append(b1Tb2)
        else:
            steps.append(se3.planar(*(velocity * dt)))
        rows.append(dict(k1=k1, k2=k2, t1=t1, t2=t2, standstill=still,
                         tx_px=reg.translation.tx_px,
                         ty_px=reg.translation.ty_px, dtheta_rad=reg.dtheta_rad, psr=psr,
                         psr_rotation=reg.rotation.psr, time_ms=reg.time_ms,
                         masked_pct=0.0 if mask is None else 100.0 * (1.0 - mask.mean()),
                         dx_m=dx, dy_m=dy,
                         dyaw_rad=dyaw, accepted=accepted, reason=reason))

    poses = se3.chain(start_pose(rec), np.asarray(steps).reshape(-1, 4, 4))
    t = np.array([rec.frame_t[0], *[r["t2"] for r in rows]])
    trajectory = Trajectory(t, poses[:, :3, 3], se3.quat_xyzw(poses), "plate")
    cols = {name: np.array([r[name] for r in rows]) for name in
            ("k1", "k2", "t1", "t2", "tx_px", "ty_px", "dtheta_rad", "psr", "psr_rotation",
             "time_ms", "masked_pct", "dx_m", "dy_m", "dyaw_rad")}
    return SonarOdometryResult(**{k: v.astype(int) if k in ("k1", "k2") else v.astype(float)
                                  for k, v in cols.items()},
                               accepted=np.array([r["accepted"] for r in rows], dtype=bool),
                               standstill=np.array([r["standstill"] for r in rows], dtype=bool),
                               reason=tuple(r["reason"] for r in rows),
                               trajectory=trajectory, constraints=tuple(constraints),
                               psr_min=psr_min)
