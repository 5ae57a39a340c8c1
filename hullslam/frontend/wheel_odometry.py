"""Wheel odometry preintegration (tricycle model) and the dead-reckoning baseline (numpy only).

Tricycle (thesis eq. 3-2..3-5): the front wheel, steered at alpha, sits ``arm_m`` ahead of the
body origin (rear-axle midpoint). Per encoder sample the robot's body speed v and yaw rate w
are measured twice:

- front wheel: v = v_front cos(alpha), w = v_front sin(alpha) / arm_m;
- rear wheels: v = (v_left + v_right) / 2, w = (v_right - v_left) / track_m.

Each sample fuses the available readings (NaN = dropout) by weighted least squares with the
first-order (linearised) covariances of the encoder noise. When the chi-square of the
disagreement between the readings (dof = readings - 2) exceeds its 99 % gate, a stuck, zeroed
or slipping wheel is isolated leave-one-out and excluded from that sample (with all three
wheels reading), else the sample's covariance is inflated (see ``fuse_wheels``).
Slip of all wheels at once (slime) cannot show here: it shows as disagreement with the other
sources (sonar), which the back-end's robust kernel handles.

Between two keyframes the fused (v, w) are integrated along exact arcs in the tangent plane of
the hull (the hull is developable, so the chart is an isometry and planar motion in it is exact)
and the 3 x 3 covariance of (x, y, yaw) is propagated to first order, P <- F P F^T + G Q G^T.
A model floor proportional to the distance (and, for the yaw, to the angle turned) covers what
the encoder noise does not (creep, wheel radius error, micro-slip); the out-of-plane components
(roll, pitch, z) get sigmas that grow with the distance (bilge curvature), via
``planar_covariance``.

Wheel sample k reports the speed over (t[k-1], t[k]] (encoder counts over the last period), so
its value is held over that interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hullslam import HullSlamError
from hullslam.config.backend import KeyframePolicy
from hullslam.config.schema import RobotGeometry, WheelEncoderConfig
from hullslam.constraints import Constraint, Keyframe, Odometry, planar_covariance
from hullslam.frontend.base import FrontendContext, FrontendSummary
from hullslam.frontend.history import SensorHistory
from hullslam.geometry.se3 import planar
from hullslam.measurements import (
    ImuSeries,
    Measurement,
    SonarFrame,
    WheelSeries,
    series_concat,
    series_forget,
    series_join,
)

CHI2_GATE_99 = {1: 6.63, 2: 9.21}  # chi-square 99 % quantiles by degrees of freedom


@dataclass(frozen=True)
class WheelModel:
    """Geometry and noise of the wheel odometry.

    speed_sigma_mps: per-sample white noise of each wheel speed reading (incl. quantisation).
    steer_sigma_rad: per-sample noise of the steering angle.
    floor_frac: translation sigma per metre travelled (unmodelled error), 1 sigma. Its main
    part is creep: rubber wheels on steel micro-slip, so the encoders over-read by a few %
    even without slime (thesis Table 7-3: the minimum of the three read 4.8-8.0 % long over
    30 m; the simulator draws 6 +- 1 % per wheel). Uncalibrated, that is a 6 % sigma. This
    covariance stays right for any consumer; the iSAM2 back-end with its wheel-scale state
    estimates the creep and swaps this floor (and ``floor_turn_frac``) for a residual one,
    ``backend.wheel_scale.frontend_floor_frac`` must equal it (tests check the defaults).
    floor_yaw_rad_per_m: yaw sigma per metre travelled: the wheels' creep differs (simulated
    sd 1 % each), so the rear-wheel yaw rate is off by ~sqrt(2) 1 % / track = 0.9 deg/m.
    floor_turn_frac: yaw sigma per radian turned: creep scales the measured turn as it scales
    the distance (a lawn-mower U-turn of 180 deg reads 10-15 deg long).
    floor_skid_frac: sideways sigma, as a fraction of arm_m x the angle turned (= the distance
    driven times the sine of the steering angle): while steering, the rear axle skids outwards
    and the front wheel scrubs, which the tricycle's no-sideways-motion model does not hold;
    its errors keep one sign through a turn. 0.25: in turns the wheels' sideways information
    is no stronger than the sonar's (a few mm per pair), so the sonar decides it
    (experiments/robustness).
    tilt_sigma_rad, normal_sigma_m: out-of-plane sigma floors (roll/pitch, z) of one step;
    tilt_per_m, normal_per_m: their growth per metre (bilge curvature).
    gap_speed_sigma_mps: speed sigma of a sample with too few readings (value held from the
    last good sample).
    """

    arm_m: float = RobotGeometry().arm_m
    track_m: float = RobotGeometry().track_m
    speed_sigma_mps: float = 0.0025
    steer_sigma_rad: float = math.radians(0.06)
    floor_frac: float = 0.06
    floor_yaw_rad_per_m: float = math.radians(1.0)
    floor_turn_frac: float = 0.06
    floor_skid_frac: float = 0.25
    tilt_sigma_rad: float = 0.002
    tilt_per_m: float = 0.5
    normal_sigma_m: float = 0.002
    normal_per_m: float = 0.15
    gap_speed_sigma_mps: float = 0.2

    @classmethod
    def from_config(cls, robot: RobotGeometry, wheels: WheelEncoderConfig, **kw: float
                    ) -> WheelModel:
        """The model for a robot and its encoders: white noise plus the quantisation variance
        of one pulse per sample period (conservative: counts carry over, so it does not add
        up over time) and the steering quantisation."""
        pulse_mps = 2.0 * math.pi * robot.wheel_radius_m / wheels.pulses_per_rev * wheels.rate_hz
        speed = math.sqrt(wheels.speed_noise_mps ** 2 + pulse_mps ** 2 / 12.0)
        step = 2.0 * math.pi / wheels.steer_steps
        steer = math.sqrt(math.radians(wheels.steer_noise_deg) ** 2 + step ** 2 / 12.0)
        return cls(arm_m=robot.arm_m, track_m=robot.track_m, speed_sigma_mps=speed,
                   steer_sigma_rad=steer, **kw)


@dataclass(frozen=True)
class BodyRates:
    """Per-sample body speed and yaw rate, held over (t[k-1], t[k]].

    t: (N,) s; v: (N,) m/s; w: (N,) rad/s; cov: (N, 2, 2) of (v, w); chi2: (N,) disagreement
    of all the readings (NaN where fewer than three readings); inflated: (N,) bool, down-weighted
    (failed the gate: one encoder excluded or the covariance inflated, or too few readings);
    good: (N,) bool, determined by its own readings (the others hold the last good value).
    """

    t: np.ndarray
    v: np.ndarray
    w: np.ndarray
    cov: np.ndarray
    chi2: np.ndarray
    inflated: np.ndarray
    excluded: np.ndarray  # (N,) int: the encoder left out (index into ENCODERS), -1 none
    good: np.ndarray


@dataclass(frozen=True)
class PlanarIncrement:
    """Motion between two times in the tangent plane of the first pose.

    x, y (m) and yaw (rad) of the second pose in the first's body frame; cov (3, 3) of
    (x, y, yaw) in that frame; distance_m travelled; n_down_weighted samples.
    """

    x: float
    y: float
    yaw: float
    cov: np.ndarray
    distance_m: float
    n_down_weighted: int


ENCODERS = ("front", "left", "right")  # BodyRates.excluded indexes this


@dataclass(frozen=True)
class _Rows:
    """Information form of the readings of one encoder (or a sum of them), per sample:
    info (N, 2, 2), eta (N, 2), zwz (N,) (z^T W z) and rows (N,) int, the scalar readings."""

    info: np.ndarray
    eta: np.ndarray
    zwz: np.ndarray
    rows: np.ndarray

    def __add__(self, other: _Rows) -> _Rows:
        return _Rows(self.info + other.info, self.eta + other.eta, self.zwz + other.zwz,
                     self.rows + other.rows)


def _front_rows(vf: np.ndarray, al: np.ndarray, model: WheelModel) -> _Rows:
    """Front wheel: (v, w) = (vf cos a, vf sin a / arm) with its linearised 2 x 2 covariance
    plus the second-order term sv2 * sa2 (non-zero at rest, where the linearisation is 0)."""
    n, sv2, sa2, arm = len(vf), model.speed_sigma_mps ** 2, model.steer_sigma_rad ** 2, \
        model.arm_m
    front = np.isfinite(vf) & np.isfinite(al)
    c, s = np.cos(np.where(front, al, 0.0)), np.sin(np.where(front, al, 0.0))
    v0 = np.where(front, vf, 0.0)
    J = np.zeros((n, 2, 2))  # d(v, w) / d(vf, alpha)
    J[:, 0, 0], J[:, 0, 1] = c, -v0 * s
    J[:, 1, 0], J[:, 1, 1] = s / arm, v0 * c / arm
    Cf = J @ np.diag([sv2, sa2]) @ J.transpose(0, 2, 1) + np.diag([1.0, 1.0 / arm ** 2]) * sv2 * sa2
    Wf = np.linalg.inv(Cf)
    zf = np.stack([v0 * c, v0 * s / arm], axis=-1)
    return _Rows(Wf * front[:, None, None], np.einsum("nij,nj->ni", Wf, zf) * front[:, None],
                 np.einsum("ni,nij,nj->n", zf, Wf, zf) * front, 2 * front.astype(int))


def _rear_rows(speed: np.ndarray, sign: float, model: WheelModel) -> _Rows:
    """One rear wheel, one row: v_left = v - half w (sign -1), v_right = v + half w (+1)."""
    sv2 = model.speed_sigma_mps ** 2
    ok = np.isfinite(speed)
    h = np.array([1.0, sign * 0.5 * model.track_m])
    z = np.where(ok, speed, 0.0)
    return _Rows(np.outer(h, h)[None] / sv2 * ok[:, None, None],
                 (h[None] * (z / sv2)[:, None]) * ok[:, None], z * z / sv2 * ok, ok.astype(int))


def _solve(r: _Rows) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Weighted least squares of (v, w) per sample: x (N, 2), cov (N, 2, 2), chi2 (N,) of the
    disagreement (NaN where the readings are not redundant) and good (N,) (determined)."""
    n = len(r.rows)
    det = r.info[:, 0, 0] * r.info[:, 1, 1] - r.info[:, 0, 1] * r.info[:, 1, 0]
    good = (r.rows >= 2) & (det > 1e-9 * np.maximum(r.info[:, 0, 0] * r.info[:, 1, 1], 1e-300))
    cov = np.empty((n, 2, 2))
    cov[good] = np.linalg.inv(r.info[good])
    x = np.zeros((n, 2))
    x[good] = np.einsum("nij,nj->ni", cov[good], r.eta[good])
    chi2 = np.full(n, np.nan)
    redundant = good & (r.rows > 2)
    chi2[redundant] = np.maximum(r.zwz - np.einsum("ni,ni->n", x, r.eta), 0.0)[redundant]
    return x, cov, chi2, good


def _gate(chi2: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """True where the disagreement exceeds its 99 % chi-square gate."""
    limit = np.array([CHI2_GATE_99.get(int(d), np.inf) for d in dof])
    return np.isfinite(chi2) & (chi2 > limit)


def fuse_wheels(wheels: WheelSeries, model: WheelModel, held: np.ndarray | None = None
                ) -> BodyRates:
    """Body speed and yaw rate of every sample from the three wheel and the steering encoders.

    A sample whose readings disagree beyond the 99 % gate is first tested for one faulty
    encoder (stuck, zeroed or slipping alone), leave one out: without the left wheel the front
    and right readings must agree (1 dof), without the right one the front and left; if exactly
    one of these agrees, the left (or right) wheel is excluded; if neither does, the front
    wheel (with its steering) is, and the rear wheels give (v, w). If both agree the fault is
    not isolated and the full solution is kept, as for a sample with only two of the wheels
    (one test, nothing to leave out). Either way the sample's covariance is inflated by the
    disagreement, chi2 / dof.

    held: the (v, w) (2,) of the last good sample before these (a stream fused chunk by
    chunk), held over the first samples if they are not determined; None: zero.
    """
    vf, al, vl, vr = (np.asarray(a, dtype=float) for a in
                      (wheels.v_front, wheels.steer, wheels.v_left, wheels.v_right))
    n = len(vf)
    front, left, right = (_front_rows(vf, al, model), _rear_rows(vl, -1.0, model),
                          _rear_rows(vr, 1.0, model))
    x, cov, chi2, good = _solve(front + left + right)
    dof = (front + left + right).rows - 2
    bad = good & _gate(chi2, dof)
    excluded = np.full(n, -1)

    # Leave one out where all three wheels read (4 rows, 2 dof).
    test = bad & (dof == 2)
    if test.any():
        x_nl, cov_nl, chi2_nl, _ = _solve(front + right)  # without the left wheel
        x_nr, cov_nr, chi2_nr, _ = _solve(front + left)  # without the right wheel
        x_nf, cov_nf, _, _ = _solve(left + right)  # without the front wheel
        ok_nl, ok_nr = ~_gate(chi2_nl, np.ones(n)), ~_gate(chi2_nr, np.ones(n))
        for code, mask, xs, cs in ((1, ok_nl & ~ok_nr, x_nl, cov_nl),
                                   (2, ok_nr & ~ok_nl, x_nr, cov_nr),
                                   (0, ~ok_nl & ~ok_nr, x_nf, cov_nf)):
            m = test & mask
            x[m], cov[m], excluded[m] = xs[m], cs[m], code
    # Whether or not a fault was isolated, the sample stays down-weighted by chi2 / dof: a
    # single noisy reading can fail the gate too (about 5 % of the samples of a normal turn),
    # and then leaving it out must not make the sample more certain than before.
    cov[bad] *= (chi2[bad] / dof[bad])[:, None, None]

    # Samples with too few readings hold the last good value with a large covariance.
    arm = model.arm_m
    gap = np.diag([model.gap_speed_sigma_mps ** 2, (model.gap_speed_sigma_mps / arm) ** 2])
    last = np.maximum.accumulate(np.where(good, np.arange(n), -1))
    before = np.zeros(2) if held is None else np.asarray(held, dtype=float)
    x[~good] = np.where((last >= 0)[:, None], x[np.maximum(last, 0)], before)[~good]
    cov[~good] = gap
    return BodyRates(t=np.asarray(wheels.t, dtype=float), v=x[:, 0], w=x[:, 1], cov=cov,
                     chi2=chi2, inflated=bad | ~good, excluded=excluded, good=good)


def integrate(rates: BodyRates, t0_s: float, t1_s: float, model: WheelModel) -> PlanarIncrement:
    """Integrate body rates over [t0_s, t1_s] into a planar increment with its covariance."""
    t = rates.t
    if t1_s < t0_s:
        raise HullSlamError(f"wheel odometry: keyframe times not increasing ({t0_s} > {t1_s})")
    lo = int(np.searchsorted(t, t0_s, side="right"))
    hi = min(int(np.searchsorted(t, t1_s, side="left")), len(t) - 1)
    x = y = yaw = dist = turned = 0.0
    P = np.zeros((3, 3))
    n_down = 0
    for k in range(max(lo, 1), hi + 1):
        dt = min(t[k], t1_s) - max(t[k - 1], t0_s)
        if dt <= 0.0:
            continue
        v, w = rates.v[k], rates.w[k]
        step, dyaw = v * dt, w * dt
        half = 0.5 * dyaw
        sinc = math.sin(half) / half if abs(half) > 1e-9 else 1.0
        chord = step * sinc
        phi = yaw + half
        cp, sp = math.cos(phi), math.sin(phi)
        F = np.array([[1.0, 0.0, -chord * sp], [0.0, 1.0, chord * cp], [0.0, 0.0, 1.0]])
        # d(x, y, yaw)/d(v, w); the chord's dependence on w is second order and left out.
        G = np.array([[dt * cp, -0.5 * chord * sp * dt], [dt * sp, 0.5 * chord * cp * dt],
                      [0.0, dt]])
        P = F @ P @ F.T + G @ rates.cov[k] @ G.T
        x += chord * cp
        y += chord * sp
        yaw += dyaw
        dist += abs(step)
        turned += abs(dyaw)
        n_down += bool(rates.inflated[k])
    yaw_floor2 = (model.floor_yaw_rad_per_m * dist) ** 2 + (model.floor_turn_frac * turned) ** 2
    skid2 = (model.floor_skid_frac * model.arm_m * turned) ** 2
    P = P + np.diag([(model.floor_frac * dist) ** 2, (model.floor_frac * dist) ** 2 + skid2,
                     yaw_floor2])
    return PlanarIncrement(x, y, yaw, P, dist, n_down)


def to_odometry(inc: PlanarIncrement, key1: int, key2: int, model: WheelModel,
                source: str = "wheels") -> Odometry:
    """The increment as an Odometry constraint; covariance moved to the later body frame."""
    c, s = math.cos(inc.yaw), math.sin(inc.yaw)
    J = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # (x, y) into body 2 axes
    cov3 = J @ inc.cov @ J.T
    tilt = model.tilt_sigma_rad + model.tilt_per_m * inc.distance_m
    normal = model.normal_sigma_m + model.normal_per_m * inc.distance_m
    cov = planar_covariance(cov3, (tilt, tilt, normal))
    return Odometry(key1, key2, planar(inc.x, inc.y, inc.yaw), cov, source)


def wheel_odometry(wheels: WheelSeries, keyframe_t: np.ndarray, model: WheelModel,
                   first_key: int = 0) -> list[Odometry]:
    """One "wheels" Odometry per consecutive keyframe pair (keys first_key, first_key + 1, ...)."""
    rates = fuse_wheels(wheels, model)
    kt = np.asarray(keyframe_t, dtype=float)
    return [to_odometry(integrate(rates, kt[i], kt[i + 1], model), first_key + i,
                        first_key + i + 1, model) for i in range(len(kt) - 1)]


def dead_reckoning_rates(wheels: WheelSeries, imu: ImuSeries, model: WheelModel,
                         gyro_noise_rad_s_rthz: float) -> BodyRates:
    """The current system's rates (thesis eq. 7-1): v = min(v_front, v_left, v_right) over the
    readings present, yaw rate = gyro z (the hull normal: on a developable hull the tangent-plane
    yaw rate is exactly the body z rate) averaged over each wheel period."""
    t = np.asarray(wheels.t, dtype=float)
    speeds = np.column_stack([wheels.v_front, wheels.v_left, wheels.v_right])
    present = np.isfinite(speeds).any(axis=1)
    v = np.where(present, np.nanmin(np.where(np.isfinite(speeds), speeds, np.inf), axis=1), 0.0)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (imu.gyro[1:, 2] + imu.gyro[:-1, 2])
                                                * np.diff(imu.t))])
    h = np.interp(t, imu.t, heading)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if len(t) > 1 else 1.0))
    w = np.diff(h, prepend=h[0]) / dt
    cov = np.zeros((len(t), 2, 2))
    cov[:, 0, 0] = np.where(present, model.speed_sigma_mps ** 2, model.gap_speed_sigma_mps ** 2)
    cov[:, 1, 1] = gyro_noise_rad_s_rthz ** 2 / dt
    return BodyRates(t=t, v=v, w=w, cov=cov, chi2=np.full(len(t), np.nan), inflated=~present,
                     excluded=np.full(len(t), -1), good=present)


def dead_reckoning_odometry(wheels: WheelSeries, imu: ImuSeries, keyframe_t: np.ndarray,
                            model: WheelModel, gyro_noise_rad_s_rthz: float = math.radians(0.03),
                            first_key: int = 0) -> list[Odometry]:
    """Odometry constraints of source "dead_reckoning" (the baseline) between keyframes."""
    rates = dead_reckoning_rates(wheels, imu, model, gyro_noise_rad_s_rthz)
    kt = np.asarray(keyframe_t, dtype=float)
    return [to_odometry(integrate(rates, kt[i], kt[i + 1], model), first_key + i,
                        first_key + i + 1, model, source="dead_reckoning")
            for i in range(len(kt) - 1)]


def select_keyframes(rates: BodyRates, candidate_t: np.ndarray, min_interval_s: float,
                     max_interval_s: float, distance_m: float, rotation_rad: float
                     ) -> np.ndarray:
    """Keyframe times among ``candidate_t`` (e.g. sonar frame times), the first always included.

    A candidate becomes a keyframe when, since the last keyframe, at least ``min_interval_s``
    passed and the wheels moved ``distance_m`` or turned ``rotation_rad``, or when
    ``max_interval_s`` passed. Distance and turn come from the fused wheel rates.
    """
    cand = np.asarray(candidate_t, dtype=float)
    if len(cand) == 0:
        return cand
    dt = np.diff(rates.t, prepend=rates.t[0])
    dist = np.interp(cand, rates.t, np.cumsum(np.abs(rates.v) * dt))
    turn = np.interp(cand, rates.t, np.cumsum(rates.w * dt))
    chosen = [0]
    for i in range(1, len(cand)):
        j = chosen[-1]
        elapsed = cand[i] - cand[j]
        moved = dist[i] - dist[j] >= distance_m or abs(turn[i] - turn[j]) >= rotation_rad
        if elapsed >= max_interval_s or (elapsed >= min_interval_s and moved):
            chosen.append(i)
    return cand[chosen]


class _StreamedRates:
    """The fused wheel rates of a stream, fused as they are read (the last good value carried
    from one fusion to the next, so they equal ``fuse_wheels`` of the whole series) and
    forgotten before a time."""

    def __init__(self, model: WheelModel) -> None:
        self.model = model
        self._rates: BodyRates | None = None
        self._held: np.ndarray | None = None
        self._pending: list[WheelSeries] = []
        self.t_last: float | None = None  # time of the last sample fused

    def push(self, chunk: WheelSeries) -> None:
        self._pending.append(chunk)

    def fuse(self) -> BodyRates | None:
        """The rates of the samples pushed since the last call (None: none), now part of
        ``rates``."""
        if not self._pending:
            return None
        chunk = self._pending[0] if len(self._pending) == 1 else series_join(self._pending)
        self._pending.clear()
        rates = fuse_wheels(chunk, self.model, self._held)
        if rates.good.any():
            last = int(np.flatnonzero(rates.good)[-1])
            self._held = np.array([rates.v[last], rates.w[last]])
        self._rates = series_concat(self._rates, rates)
        if len(rates.t):
            self.t_last = float(rates.t[-1])
        return rates

    @property
    def rates(self) -> BodyRates | None:
        self.fuse()
        return self._rates

    def forget(self, t_s: float) -> None:
        self._rates = series_forget(self.rates, t_s)

    def increment(self, t0_s: float, t1_s: float) -> PlanarIncrement:
        """``integrate`` over [t0_s, t1_s]; no motion (and no covariance) before any sample."""
        if self.rates is None:
            return PlanarIncrement(0.0, 0.0, 0.0, np.zeros((3, 3)), 0.0, 0)
        return integrate(self.rates, t0_s, t1_s, self.model)


class WheelsFrontend:
    """The "wheels" source: tricycle odometry of the three wheel and the steering encoders
    between consecutive keyframes (``fuse_wheels``, ``integrate``), with the robot.yaml model."""

    name: ClassVar[str] = "wheels"
    produces: ClassVar[frozenset[type]] = frozenset({Odometry})
    needs: ClassVar[frozenset[str]] = frozenset({"wheels"})
    Config: ClassVar[type | None] = None
    config_key: ClassVar[str | None] = None
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self, context: FrontendContext) -> None:
        self.model = WheelModel.from_config(context.robot, context.sensors.wheels)
        self._rates = _StreamedRates(self.model)
        self._last: Keyframe | None = None

    @classmethod
    def create(cls, config: None, context: FrontendContext) -> WheelsFrontend:
        return cls(context)

    def push(self, m: Measurement) -> None:
        if isinstance(m, WheelSeries):
            self._rates.push(m)

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        last, self._last = self._last, keyframe
        self._rates.forget(last.t_s if last is not None else keyframe.t_s)
        if last is None:
            return []
        inc = self._rates.increment(last.t_s, keyframe.t_s)
        return [to_odometry(inc, last.key, keyframe.key, self.model)]

    def summary(self) -> FrontendSummary:
        return FrontendSummary()


class DeadReckoningFrontend:
    """The current system's odometry (thesis eq. 7-1: min of the three wheel speeds, gyro
    heading), source "dead_reckoning": what the dead-reckoning baseline chains. Not a switch:
    a back-end asks for it (``SourceUse.own``)."""

    name: ClassVar[str] = "dead_reckoning"
    produces: ClassVar[frozenset[type]] = frozenset({Odometry})
    needs: ClassVar[frozenset[str]] = frozenset({"wheels", "imu"})
    Config: ClassVar[type | None] = None
    config_key: ClassVar[str | None] = None
    switch: ClassVar[bool] = False
    per_backend: ClassVar[bool] = False

    def __init__(self, context: FrontendContext) -> None:
        self.model = WheelModel.from_config(context.robot, context.sensors.wheels)
        self.gyro_noise = math.radians(context.sensors.imu.gyro_noise_deg_s_rthz)
        self.history = SensorHistory()
        self._last: Keyframe | None = None

    @classmethod
    def create(cls, config: None, context: FrontendContext) -> DeadReckoningFrontend:
        return cls(context)

    def push(self, m: Measurement) -> None:
        self.history.push(m)

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        last, self._last = self._last, keyframe
        h, out = self.history, []
        if last is not None and h.wheels is not None and h.imu is not None:
            rates = dead_reckoning_rates(h.wheels, h.imu, self.model, self.gyro_noise)
            out = [to_odometry(integrate(rates, last.t_s, keyframe.t_s, self.model), last.key,
                               keyframe.key, self.model, source=self.name)]
        # Keep the wheel sample before the keyframe (its period ends after it) and the IMU
        # samples from before that one (the heading at its time).
        keep = keyframe.t_s
        if h.wheels is not None and len(h.wheels.t):
            i = max(int(np.searchsorted(h.wheels.t, keyframe.t_s, side="left")) - 1, 0)
            keep = min(keep, float(h.wheels.t[i]))
        h.forget(keep)
        return out

    def summary(self) -> FrontendSummary:
        return FrontendSummary()


class WheelKeyframes:
    """Keyframes chosen among the sonar frames as the stream goes by, from the fused wheel
    rates, by a back-end's keyframe policy (``select_keyframes`` over a whole series)."""

    def __init__(self, model: WheelModel, policy: KeyframePolicy) -> None:
        self.policy = policy
        self._rates = _StreamedRates(model)
        self._cum: tuple[np.ndarray, np.ndarray] | None = None  # distance, turn at each sample
        self._chosen: tuple[float, float, float] | None = None  # t, distance, turn

    def push(self, m: Measurement) -> None:
        if isinstance(m, WheelSeries):
            self._rates.push(m)

    def _accumulate(self) -> None:
        """Distance and turn at the samples fused since the last call."""
        t_prev = self._rates.t_last
        r = self._rates.fuse()
        if r is None:
            return
        dt = np.diff(r.t, prepend=r.t[0] if t_prev is None else t_prev)
        base = (0.0, 0.0) if self._cum is None else (self._cum[0][-1], self._cum[1][-1])
        dist = base[0] + np.cumsum(np.abs(r.v) * dt)
        turn = base[1] + np.cumsum(r.w * dt)
        self._cum = (dist, turn) if self._cum is None else (
            np.concatenate([self._cum[0], dist]), np.concatenate([self._cum[1], turn]))

    def is_keyframe(self, frame: SonarFrame) -> bool:
        """Whether ``frame`` becomes the next keyframe (the first frame always does)."""
        self._accumulate()
        rates = self._rates.rates
        if rates is None or self._cum is None:
            raise HullSlamError("keyframes: no wheel sample before the sonar frame at "
                                f"{frame.t:.3f} s; the wheel policy needs wheels.csv")
        dist = float(np.interp(frame.t, rates.t, self._cum[0]))
        turn = float(np.interp(frame.t, rates.t, self._cum[1]))
        p = self.policy
        chosen = self._chosen is None
        if not chosen:
            t0, d0, a0 = self._chosen
            elapsed = frame.t - t0
            moved = dist - d0 >= p.distance_m or abs(turn - a0) >= math.radians(p.rotation_deg)
            chosen = elapsed >= p.max_interval_s or (elapsed >= p.min_interval_s and moved)
        if chosen:
            self._chosen = (frame.t, dist, turn)
        # The samples before this frame are needed no more (the next ones interpolate later).
        keep = int(max(np.searchsorted(rates.t, frame.t, side="left") - 1, 0))
        self._rates.forget(frame.t)
        self._cum = (self._cum[0][keep:], self._cum[1][keep:])
        return chosen
