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
from typing import ClassVar

import numpy as np

from hullslam import HullSlamError
from hullslam.config.frontend import SonarOdometryConfig, psr_threshold
from hullslam.config.schema import SensorsConfig
from hullslam.constraints import Constraint, Keyframe, Odometry, planar_covariance
from hullslam.frontend.base import FrontendContext, FrontendSummary, Table
from hullslam.frontend.faults import sonar_blind
from hullslam.frontend.history import SensorHistory
from hullslam.frontend.registration import Preset, ThesisPreset, get_preset, register_sonar
from hullslam.geometry import se3
from hullslam.geometry.sonar import SonarGeometry, waterline_mask
from hullslam.io.recording import Recording
from hullslam.measurements import (
    ImuSeries,
    Measurement,
    SensorStreams,
    SonarFrame,
    WheelSeries,
    aligned,
)
from hullslam.trajectory import Trajectory
from hullslam.types import Metric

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


def sonar_motion(b1Tb2: np.ndarray, mount_xy: tuple[float, float]) -> np.ndarray:
    """The sonar's motion s1Ts2 (4, 4) of a body motion b1Tb2 (the inverse of
    :func:`body_motion`'s pose part)."""
    bTs = se3.planar(mount_xy[0], mount_xy[1], 0.0)
    return se3.inverse(bTs) @ b1Tb2 @ bTs


def _gyro_yaw(imu: ImuSeries | None, t1: float, t2: float) -> float | None:
    """Yaw change about body z integrated from the gyro between t1 and t2 (rad)."""
    if imu is None:
        return None
    t, wz = imu.t, imu.gyro[:, 2]
    inside = (t > t1) & (t < t2)
    grid = np.concatenate([[t1], t[inside], [t2]])
    return float(np.trapezoid(np.interp(grid, t, wz), grid))


def is_standstill(streams: SensorStreams, cfg: SonarOdometryConfig, t1: float, t2: float,
                  xy_m: np.ndarray, cov_xy: np.ndarray) -> bool:
    """True when the wheels, the gyro and the sonar all say the robot did not move.

    Wheels: each encoder's mean speed over [t1, t2] under ``standstill_speed_mps`` (a
    slipping wheel still turns, so slip is not taken for rest); gyro (if recorded): mean yaw
    rate under ``standstill_yaw_rate_deg_s``; sonar: its translation xy_m (2,) within its
    covariance cov_xy (2, 2), squared Mahalanobis distance under ``standstill_chi2``. False
    without wheel samples in the interval.
    """
    if not cfg.standstill or streams.wheels is None:
        return False
    w = streams.wheels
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
    gyro = _gyro_yaw(streams.imu, t1, t2)
    if gyro is not None and abs(gyro) / (t2 - t1) >= np.deg2rad(cfg.standstill_yaw_rate_deg_s):
        return False
    try:
        d2 = float(xy_m @ np.linalg.solve(cov_xy, xy_m))
    except np.linalg.LinAlgError:
        return False
    return d2 < cfg.standstill_chi2


def _wheel_speed(wheels: WheelSeries | None, t1: float, t2: float) -> float | None:
    """Mean of the thesis's wheel speed min(v_front, v_left, v_right) (eq. 7-1) over [t1, t2]."""
    if wheels is None:
        return None
    w = wheels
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


def waterline_bins(streams: SensorStreams, geometry: SonarGeometry, sensors: SensorsConfig,
                   cfg: SonarOdometryConfig, t1: float, t2: float) -> np.ndarray | None:
    """Polar bins that see the hull only (not the water surface) over a pair, or None.

    The up direction in the body frame is the mean accelerometer reading (at the crawler's
    accelerations, gravity's reaction), the sonar depth the mean depth-sensor reading
    corrected by the lever arm (``sensors.depth``) between the depth sensor and the sonar
    along that direction.

    Returns:
        (n_range_bins, n_beams) bool, True where the bin can be used; None when the mask is
        off, there is no depth or IMU series, or no bin is masked.
    """
    on = cfg.registration.name == "default" if cfg.waterline_mask is None else cfg.waterline_mask
    if not on or streams.depth is None or streams.imu is None:
        return None
    t0 = t1 - _ATTITUDE_WINDOW_S
    up = _window_mean(streams.imu.t, streams.imu.accel, t0, t2)
    depth = _window_mean(streams.depth.t, streams.depth.depth[:, None], t0, t2)[0]
    g = geometry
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


REGISTRATION_COLUMNS = ("t", "tx", "ty", "dtheta", "psr", "accepted", "time_ms", "k1", "k2",
                        "t1", "psr_rotation", "dx_m", "dy_m", "dyaw_rad", "masked_pct",
                        "standstill", "reason")


class SonarOdometry:
    """Sonar odometry pair by pair, as the frames arrive: registration, the body motion, the
    gates, the chained plate trajectory (a rejected pair bridged by the last accepted
    velocity) and every registration kept for ``result``.

    geometry: the sonar; sensors: the specifications (the depth sensor's lever arm for the
    waterline mask); start_plate: the known start pose (4, 4) in the plate frame.
    """

    def __init__(self, cfg: SonarOdometryConfig, geometry: SonarGeometry,
                 sensors: SensorsConfig, start_plate: np.ndarray) -> None:
        self.cfg, self.geometry, self.sensors = cfg, geometry, sensors
        self._mount = (geometry.mount_x_m, geometry.mount_y_m)
        self._sigma_rp = np.deg2rad(cfg.sigma_roll_pitch_deg)
        self.psr_min = psr_threshold(cfg)
        self._scale_x = forward_scale(geometry, cfg.registration)
        self._start = start_plate
        self._velocity = np.zeros(3)  # last accepted (dx, dy, dyaw) per second
        self._rows: list[dict] = []
        self._steps: list[np.ndarray] = []
        self._constraints: list[Odometry] = []
        self._t0: float | None = None

    def pair(self, frame1: SonarFrame, frame2: SonarFrame, streams: SensorStreams,
             key1: int, key2: int) -> Odometry | None:
        """Register frame2 against frame1; the Odometry key1 -> key2 if accepted, else None.

        ``streams`` must hold the wheel, IMU and depth samples over [t1 - 1 s, t2] and the
        ones bracketing t2 (``measurements.aligned`` delivers them before frame2).
        """
        cfg = self.cfg
        t1, t2 = frame1.t, frame2.t
        if self._t0 is None:
            self._t0 = t1
        dt = t2 - t1
        mask = waterline_bins(streams, self.geometry, self.sensors, cfg, t1, t2)
        too_little_hull = mask is not None and mask.mean() < _MIN_HULL_SHARE
        reg = register_sonar(frame1.image, frame2.image, self.geometry, cfg.registration,
                             width_px=cfg.width_px, mask=None if too_little_hull else mask,
                             centre=cfg.rotation_centre)
        gyro = _gyro_yaw(streams.imu, t1, t2)
        if cfg.rotation == "gyro" and gyro is None:
            raise HullSlamError("sonar_odometry.rotation is 'gyro' but there is no imu.csv")
        dtheta = gyro if cfg.rotation == "gyro" else reg.dtheta_rad
        s1Ts2 = se3.planar(reg.x_m * self._scale_x, reg.y_m, dtheta)
        b1Tb2, cov = body_motion(s1Ts2, reg.cov, self._mount)
        cov = calibrated_covariance(cov, cfg)
        dx, dy, dyaw = b1Tb2[0, 3], b1Tb2[1, 3], se3.yaw_of(b1Tb2)
        psr = min(reg.translation.psr, reg.rotation.psr)
        reason = ""
        wheel = _wheel_speed(streams.wheels, t1, t2)
        still = is_standstill(streams, cfg, t1, t2, np.array([reg.x_m, reg.y_m]),
                              reg.cov[:2, :2])
        if still:
            # Zero motion, as certain as the sensors' agreement allows: integrating the
            # registration noise at rest would drift (the wheel-slip run's final stop).
            b1Tb2 = np.eye(4)
            cov = np.diag([cfg.standstill_sigma_m**2, cfg.standstill_sigma_m**2,
                           np.deg2rad(cfg.standstill_sigma_yaw_deg)**2])
            dx = dy = dyaw = 0.0
        elif too_little_hull:
            reason = "waterline"
        elif not np.isfinite(psr) or psr < self.psr_min:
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
        constraint = None
        if accepted:
            self._velocity = np.array([dx, dy, dyaw]) / dt
            constraint = Odometry(key1, key2, b1Tb2, planar_covariance(
                cov, (self._sigma_rp, self._sigma_rp, cfg.sigma_z_m)), "sonar")
            self._constraints.append(constraint)
            self._steps.append(b1Tb2)
        else:
            self._steps.append(se3.planar(*(self._velocity * dt)))
        self._rows.append(dict(k1=frame1.index, k2=frame2.index, t1=t1, t2=t2,
                               standstill=still, tx_px=reg.translation.tx_px,
                               ty_px=reg.translation.ty_px, dtheta_rad=reg.dtheta_rad,
                               psr=psr, psr_rotation=reg.rotation.psr, time_ms=reg.time_ms,
                               masked_pct=0.0 if mask is None else
                               100.0 * (1.0 - mask.mean()),
                               dx_m=dx, dy_m=dy, dyaw_rad=dyaw, accepted=accepted,
                               reason=reason))
        return constraint

    def result(self) -> SonarOdometryResult:
        """Every registration so far, the accepted motions and the chained trajectory."""
        rows = self._rows
        poses = se3.chain(self._start, np.asarray(self._steps).reshape(-1, 4, 4))
        t = np.array([self._t0 if self._t0 is not None else 0.0, *[r["t2"] for r in rows]])
        trajectory = Trajectory(t, poses[:, :3, 3], se3.quat_xyzw(poses), "plate")
        cols = {name: np.array([r[name] for r in rows]) for name in
                ("k1", "k2", "t1", "t2", "tx_px", "ty_px", "dtheta_rad", "psr",
                 "psr_rotation", "time_ms", "masked_pct", "dx_m", "dy_m", "dyaw_rad")}
        return SonarOdometryResult(
            **{k: v.astype(int) if k in ("k1", "k2") else v.astype(float)
               for k, v in cols.items()},
            accepted=np.array([r["accepted"] for r in rows], dtype=bool),
            standstill=np.array([r["standstill"] for r in rows], dtype=bool),
            reason=tuple(r["reason"] for r in rows), trajectory=trajectory,
            constraints=tuple(self._constraints), psr_min=self.psr_min)


def registration_table(r: SonarOdometryResult) -> Table:
    """registrations.csv: t (of the second frame), tx, ty (Cartesian fan px), dtheta (rad),
    psr, accepted (0/1), time_ms, then the pair, the body motion, the share of the polar bins
    masked (waterline, %), standstill (0/1: zero motion emitted) and the rejection reason."""
    rows = tuple((f"{r.t2[p]:.6f}", f"{r.tx_px[p]:.5f}", f"{r.ty_px[p]:.5f}",
                  f"{r.dtheta_rad[p]:.7f}", f"{r.psr[p]:.3f}", int(r.accepted[p]),
                  f"{r.time_ms[p]:.2f}", int(r.k1[p]), int(r.k2[p]), f"{r.t1[p]:.6f}",
                  f"{r.psr_rotation[p]:.3f}", f"{r.dx_m[p]:.6f}", f"{r.dy_m[p]:.6f}",
                  f"{r.dyaw_rad[p]:.7f}", f"{r.masked_pct[p]:.2f}", int(r.standstill[p]),
                  r.reason[p]) for p in range(len(r.t2)))
    return Table(REGISTRATION_COLUMNS, rows)


class SonarFrontend:
    """The "sonar" source: phase-correlation odometry between consecutive keyframes' frames
    (the keyframes are every ``n_f``-th frame when sonar is on)."""

    name: ClassVar[str] = "sonar"
    produces: ClassVar[frozenset[type]] = frozenset({Odometry})
    needs: ClassVar[frozenset[str]] = frozenset({"sonar"})
    Config: ClassVar[type] = SonarOdometryConfig
    config_key: ClassVar[str] = "sonar_odometry"
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self, cfg: SonarOdometryConfig, context: FrontendContext) -> None:
        self.odometry = SonarOdometry(cfg, context.geometry, context.sensors,
                                      context.start_plate)
        self.history = SensorHistory()
        self._frame: SonarFrame | None = None  # the latest frame
        self._key: tuple[int, SonarFrame] | None = None  # the previous keyframe and its frame

    @classmethod
    def create(cls, config: SonarOdometryConfig, context: FrontendContext) -> SonarFrontend:
        return cls(config, context)

    def push(self, m: Measurement) -> None:
        if isinstance(m, SonarFrame):
            self._frame = m
        else:
            self.history.push(m)

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        if self._frame is None:
            raise HullSlamError("sonar odometry: a keyframe before the first sonar frame")
        out = []
        if self._key is not None:
            key1, frame1 = self._key
            odo = self.odometry.pair(frame1, self._frame, self.history, key1, keyframe.key)
            out = [odo] if odo is not None else []
        self._key = (keyframe.key, self._frame)
        self.history.forget(self._frame.t - _ATTITUDE_WINDOW_S)
        return out

    def summary(self) -> FrontendSummary:
        r = self.odometry.result()
        metrics = {"sonar_accepted_pct": Metric(float(100.0 * np.mean(r.accepted))
                                                if len(r.accepted) else None, "%")}
        return FrontendSummary(metrics, {"registrations.csv": registration_table(r)},
                               {"sonar registration": r.time_ms},
                               tuple(sonar_blind(r.t1, r.t2, r.accepted, r.reason)))


def run_sonar_odometry(rec: Recording, cfg: SonarOdometryConfig,
                       progress: Progress = lambda it, total, label: it) -> SonarOdometryResult:
    """Sonar odometry over every n_f-th frame pair of a recording (the keyframes of a run
    with sonar), streamed as a run streams it."""
    if len(rec) <= cfg.n_f:
        raise HullSlamError(f"{rec.path}: {len(rec)} frames, sonar odometry with n_f = "
                            f"{cfg.n_f} needs at least {cfg.n_f + 1}")
    sensors = rec.robot.sensors if rec.robot is not None else SensorsConfig()
    frontend = SonarFrontend(cfg, FrontendContext(rec.geometry, sensors=sensors,
                                                  start_plate=start_pose(rec)))
    last = (len(rec) - 1) // cfg.n_f * cfg.n_f  # the last frame that ends a full pair
    key = 0
    for m in progress(aligned(rec.measurements(), rec.ends), len(rec), "register"):
        frontend.push(m)
        if isinstance(m, SonarFrame) and m.index % cfg.n_f == 0 and m.index <= last:
            frontend.constraints(Keyframe(key, m.t))
            key += 1
    return frontend.odometry.result()
