"""Robot motion on the hull: tricycle kinematics, missions as reference paths, a path follower.

The hull midbody is developable and the chart (s, g) is an isometric unrolling of it, so the
robot is simulated as planar motion in (s, g, yaw) and lifted to 3-D with ``Hull.pose``. In the
chart, yaw 0 drives towards +s and yaw +90 deg towards +g (down the hull); a positive steering
angle turns left, i.e. increases the yaw.

Tricycle (thesis eq. 3-2..3-5): the front wheel, steered at alpha, sits ``arm_m`` ahead of the
body origin, the rear-axle midpoint, which is the centre of rotation. With v the front wheel
ground speed, the centre moves at v cos(alpha) along the body x axis and the yaw rate is
v sin(alpha) / arm_m, so the centre drives a circle of radius arm_m / tan(alpha).

Every mission becomes a reference polyline in chart coordinates; a pure-pursuit follower drives
it with the steering angle and rate limits and an acceleration-limited speed profile that
starts and stops at rest. The follower knows the true pose (an ideal autopilot); wheel slip
therefore slows the robot down without pushing it off the path, and sideways skid
(``Skid``, realism) is steered back as it shows.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields

import numpy as np
from scipy.signal import lfilter

from hullslam import HullSlamError
from hullslam.config.schema import (
    LawnmowerMission,
    RobotConfig,
    ScenarioConfig,
    StraightMission,
    TurnMission,
    WaypointMission,
)

PATH_STEP_M = 0.05  # sample spacing of the reference polylines
TURN_RADIUS_MARGIN = 1.3  # planned turn radii are at least this times the robot's minimum
_WIGGLE_CHUNK = 65536  # disturbance samples drawn at a time


# --- data ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotionTruth:
    """True planar motion of the robot in chart coordinates; every array has shape (N,).

    Sample k holds the state at ``t[k]`` and the controls held over [t[k], t[k+1]).

    Attributes:
        t: time in s from the start of the mission.
        s, g: chart position of the body origin (rear-axle midpoint) in m.
        yaw: heading in the tangent plane in rad, unwrapped (0 = +s, +pi/2 = +g).
        steer: front wheel steering angle in rad, left positive.
        v_front, v_left, v_right: wheel surface speeds in m/s as the wheels turn (what the
            encoders see; with slip they exceed the ground speeds).
        speed: true ground speed of the body origin in m/s.
        yaw_rate: true yaw rate in the tangent plane in rad/s.
        slip_factor: true motion / commanded wheel motion (1 = no slip).
    """

    t: np.ndarray
    s: np.ndarray
    g: np.ndarray
    yaw: np.ndarray
    steer: np.ndarray
    v_front: np.ndarray
    v_left: np.ndarray
    v_right: np.ndarray
    speed: np.ndarray
    yaw_rate: np.ndarray
    slip_factor: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def distance(self) -> np.ndarray:
        """Cumulative path length of the body origin in m, shape (N,), from sampled positions."""
        step = np.hypot(np.diff(self.s), np.diff(self.g))
        return np.concatenate([[0.0], np.cumsum(step)])

    def at(self, t: np.ndarray | float) -> MotionTruth:
        """The motion linearly interpolated at times ``t`` (s), clamped to the recorded span."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        values = {f.name: np.interp(t, self.t, getattr(self, f.name)) for f in fields(self)}
        values["t"] = t
        return MotionTruth(**values)


def slip_intervals(motion: MotionTruth) -> list[tuple[float, float, float]]:
    """Maximal runs of constant slip, as (t_start_s, t_end_s, robot_speed_factor).

    A run ends at the time of the first sample after it (sample k's factor holds until t[k+1]).
    """
    f = motion.slip_factor
    if len(f) == 0:
        return []
    change = np.flatnonzero(np.diff(f) != 0.0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(f) - 1]])
    return [
        (float(motion.t[a]), float(motion.t[b]), float(f[a]))
        for a, b in zip(starts, ends, strict=True)
        if f[a] != 1.0 and b > a
    ]


@dataclass(frozen=True)
class Skid:
    """Sideways motion that the tricycle model does not have (``realism.wheels``).

    understeer: the body turns this fraction less than the steering says. skid_frac: the rear
    axle skids outwards at skid_frac x ground speed x sin(steer). slide_mps: on slime (slip
    factor f < 1) the robot slides down the hull at slide_mps x (1 - f) x ``downhill(g)``, the
    slope along +g (1 on a vertical side, 0 on the flat bottom), given on the grid
    ``downhill_g_m`` with values ``downhill``. wander_mps: sigma of a slow (``wander_time_s``)
    Gauss-Markov sideways velocity, drawn from the generator given to simulate_motion.
    """

    understeer: float
    skid_frac: float
    slide_mps: float
    wander_mps: float
    downhill_g_m: np.ndarray
    downhill: np.ndarray
    wander_time_s: float = 10.0


def tricycle_rates(
    v_front_mps: np.ndarray | float, steer_rad: np.ndarray | float, arm_m: float, track_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tricycle kinematics (thesis eq. 3-4, 3-5) from the front wheel ground speed.

    Returns:
        speed of the body origin (m/s), yaw rate (rad/s, left positive), and the ground speeds
        of the left and right rear wheels (m/s).
    """
    v = np.asarray(v_front_mps, dtype=float)
    alpha = np.asarray(steer_rad, dtype=float)
    speed = v * np.cos(alpha)
    yaw_rate = v * np.sin(alpha) / arm_m
    half = 0.5 * track_m
    return speed, yaw_rate, speed - half * yaw_rate, speed + half * yaw_rate


def gauss_markov(
    n: int, dt_s: float, sigma: float, tau_s: float, rng: np.random.Generator,
    width: int = 1, x0: np.ndarray | None = None,
) -> np.ndarray:
    """First-order Gauss-Markov (stationary AR(1)) sequences, shape (n, width).

    Standard deviation ``sigma``, correlation time ``tau_s``, sample spacing ``dt_s``. Starts
    from ``x0`` (propagated one step), or from a draw of the stationary distribution.
    """
    if sigma == 0.0:
        return np.zeros((n, width))
    phi = math.exp(-dt_s / tau_s)
    if x0 is None:
        x0 = rng.normal(0.0, sigma, width)
    w = rng.normal(0.0, sigma * math.sqrt(1.0 - phi * phi), (n, width))
    return lfilter([1.0], [1.0, -phi], w, axis=0, zi=phi * np.asarray(x0)[None, :])[0]


# --- reference paths -----------------------------------------------------------------------
@dataclass(frozen=True)
class ReferencePath:
    """A mission's reference path in chart coordinates, sampled every ~``PATH_STEP_M``.

    Attributes:
        points: (N, 2) chart positions (s, g) in m, starting at the mission start.
        yaw: (N,) path heading at each point in rad (unwrapped).
        curvature: (N,) signed curvature in 1/m (left +) of the piece ending at each point.
        corner: (N,) True where the heading jumps (straight lines joined at an angle).
    """

    points: np.ndarray
    yaw: np.ndarray
    curvature: np.ndarray
    corner: np.ndarray

    @property
    def length_m(self) -> float:
        return float(np.hypot(*np.diff(self.points, axis=0).T).sum())


class _PathBuilder:
    """Chains lines and arcs from a pose, sampled every ``PATH_STEP_M`` of arc length."""

    def __init__(self, s_m: float, g_m: float, yaw_rad: float) -> None:
        self.s, self.g, self.yaw = s_m, g_m, yaw_rad
        self.pieces = [np.array([[s_m, g_m, yaw_rad, 0.0, 0.0]])]  # s, g, yaw, curvature, corner

    def _add(self, s: np.ndarray, g: np.ndarray, yaw: np.ndarray, curvature: float) -> None:
        n = len(s)
        self.pieces.append(np.column_stack([s, g, yaw, np.full(n, curvature), np.zeros(n)]))
        self.s, self.g, self.yaw = float(s[-1]), float(g[-1]), float(yaw[-1])

    @staticmethod
    def _arc_lengths(length_m: float) -> np.ndarray:
        n = max(1, math.ceil(length_m / PATH_STEP_M))
        return np.linspace(length_m / n, length_m, n)

    def line(self, length_m: float) -> None:
        if length_m <= 1e-9:
            return
        u = self._arc_lengths(length_m)
        self._add(self.s + u * math.cos(self.yaw), self.g + u * math.sin(self.yaw),
                  np.full(len(u), self.yaw), 0.0)

    def arc(self, radius_m: float, sweep_rad: float) -> None:
        """Arc of ``radius_m`` turning by ``sweep_rad`` (left positive)."""
        if abs(sweep_rad) < 1e-12:
            return
        sign = math.copysign(1.0, sweep_rad)
        u = self._arc_lengths(radius_m * abs(sweep_rad))
        yaw = self.yaw + sign * u / radius_m
        r = sign * radius_m
        self._add(self.s + r * (np.sin(yaw) - math.sin(self.yaw)),
                  self.g + r * (math.cos(self.yaw) - np.cos(yaw)), yaw, sign / radius_m)

    def goto(self, s_m: float, g_m: float) -> None:
        """Straight line to a point (a corner in the path if the heading changes)."""
        ds, dg = s_m - self.s, g_m - self.g
        if math.hypot(ds, dg) <= 1e-9:
            return
        yaw = self.yaw + _wrap(math.atan2(dg, ds) - self.yaw)
        if abs(yaw - self.yaw) > 1e-9:
            self.pieces[-1][-1, 4] = 1.0
        self.yaw = yaw
        self.line(math.hypot(ds, dg))

    def u_turn(self, offset_m: float, sign: float, radius_min_m: float) -> None:
        """Reverse the heading, ending ``offset_m`` to the side (left for sign +1).

        A half circle when it is wide enough; otherwise an omega turn with ``radius_min_m``:
        away by beta, back by pi + 2 beta, away by beta (three tangent circles).
        """
        if offset_m >= 2.0 * radius_min_m:
            self.arc(0.5 * offset_m, sign * math.pi)
            return
        r = radius_min_m
        theta = math.atan2(0.5 * offset_m + r, math.sqrt(4 * r * r - (0.5 * offset_m + r) ** 2))
        beta = 0.5 * math.pi - theta
        self.arc(r, -sign * beta)
        self.arc(r, sign * (math.pi + 2.0 * beta))
        self.arc(r, -sign * beta)

    def build(self) -> ReferencePath:
        a = np.vstack(self.pieces)
        return ReferencePath(points=a[:, :2].copy(), yaw=a[:, 2].copy(),
                             curvature=a[:, 3].copy(), corner=a[:, 4] > 0.5)


def _wrap(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def min_turn_radius_m(robot: RobotConfig) -> float:
    """Smallest radius the body origin can drive, arm_m / tan(max_steer), in m."""
    return robot.arm_m / math.tan(math.radians(robot.max_steer_deg))


def lawnmower_lanes_g(mission: LawnmowerMission) -> np.ndarray:
    """Girths of the lanes in m: g_min + k * spacing while <= g_max, in driving order.

    The lanes start on the g edge of the area nearest the start.
    """
    a = mission.area
    n = int(math.floor((a.g_max_m - a.g_min_m) / mission.lane_spacing_m + 1e-9)) + 1
    lanes = a.g_min_m + mission.lane_spacing_m * np.arange(n)
    if abs(mission.start.g_m - lanes[-1]) < abs(mission.start.g_m - lanes[0]):
        lanes = lanes[::-1]
    return lanes


def reference_path(config: ScenarioConfig) -> ReferencePath:
    """The mission's reference path in chart coordinates.

    It starts at ``mission.start``. Straight: a lane of ``length_m`` along the start yaw. Turn:
    lead-in, arc, lead-out. Lawn-mower: a line from the start to the area corner nearest it,
    then lanes along s over [s_min, s_max] at ``lawnmower_lanes_g``, joined by U-turns that bulge
    beyond the s edges. Waypoints: straight lines through them (the follower rounds corners).
    """
    mission = config.mission
    start = mission.start
    path = _PathBuilder(start.s_m, start.g_m, math.radians(start.yaw_deg))
    if isinstance(mission, StraightMission):
        path.line(mission.length_m)
    elif isinstance(mission, TurnMission):
        path.line(mission.lead_in_m)
        path.arc(mission.radius_m, math.radians(mission.turn_deg))
        path.line(mission.lead_out_m)
    elif isinstance(mission, LawnmowerMission):
        a = mission.area
        lanes = lawnmower_lanes_g(mission)
        forward = abs(start.s_m - a.s_min_m) <= abs(start.s_m - a.s_max_m)
        s_from, s_to = (a.s_min_m, a.s_max_m) if forward else (a.s_max_m, a.s_min_m)
        path.goto(s_from, lanes[0])
        path.goto(s_to, lanes[0])
        radius_min = TURN_RADIUS_MARGIN * min_turn_radius_m(config.robot)
        for g_prev, g_next in zip(lanes[:-1], lanes[1:], strict=True):
            sign = math.copysign(1.0, math.cos(path.yaw) * (g_next - g_prev))
            path.u_turn(abs(g_next - g_prev), sign, radius_min)
            path.line(a.s_max_m - a.s_min_m)
    elif isinstance(mission, WaypointMission):
        for s_m, g_m in mission.waypoints:
            path.goto(s_m, g_m)
    else:  # pragma: no cover - the schema admits no other mission
        raise HullSlamError(f"mission.type: unsupported mission {type(mission).__name__}")
    return path.build()


# --- simulation ----------------------------------------------------------------------------
def simulate_motion(config: ScenarioConfig, rng: np.random.Generator, skid: Skid | None = None,
                    skid_rng: np.random.Generator | None = None) -> MotionTruth:
    """Drive the configured mission with the path follower; the true motion at ``sim_rate_hz``.

    The robot starts at rest at ``mission.start`` and stops at rest at the end of the
    reference path (or at ``duration_max_s``). ``rng`` drives the small autopilot wiggle
    (``robot.steer_wiggle_deg``, ``robot.speed_wiggle_frac``); same seed, same motion.
    ``skid`` adds the sideways motion of :class:`Skid`, its wander drawn from ``skid_rng``.
    """
    path = reference_path(config)
    seg_len = np.hypot(*np.diff(path.points, axis=0).T)
    keep = np.concatenate([[True], seg_len > 1e-12])
    if not keep[1:].any():
        raise HullSlamError("mission: the reference path has zero length")
    path = ReferencePath(path.points[keep], path.yaw[keep], path.curvature[keep],
                         path.corner[keep])
    return _follow(path, config, rng, skid, skid_rng)


def _pursuit_correction(path: ReferencePath, u_cum: np.ndarray, robot: RobotConfig) -> np.ndarray:
    """Curvature feed-forward correction at each path point, in 1/m, shape (N,).

    Pure pursuit alone anticipates curvature changes (it steers into a turn before the turn
    and out of it before its end), which leaves heading errors after short lead-outs. Adding
    (path curvature - what pure pursuit commands from exactly on the path) makes the follower
    exact on the reference path; pure pursuit remains the feedback on any deviation. Near
    corners (no defined curvature) the correction is off and plain pure pursuit rounds them.
    """
    lookahead = robot.lookahead_m
    total = u_cum[-1]
    u_t = u_cum + lookahead
    over = np.maximum(u_t - total, 0.0)
    end_dir = path.points[-1] - path.points[-2]
    end_dir = end_dir / np.hypot(*end_dir)
    target = np.column_stack([np.interp(u_t, u_cum, path.points[:, i]) for i in range(2)])
    target += over[:, None] * end_dir[None, :]
    d = target - path.points
    c, sn = np.cos(path.yaw), np.sin(path.yaw)
    lx, ly = c * d[:, 0] + sn * d[:, 1], c * d[:, 1] - sn * d[:, 0]
    kappa_max = math.tan(math.radians(robot.max_steer_deg)) / robot.arm_m
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa_pp = np.where(lx > 0.0, 2.0 * ly / (lx * lx + ly * ly),
                            np.where(ly >= 0.0, kappa_max, -kappa_max))
    # Curvature over segment i (points i -> i+1) is that of the piece ending at point i + 1.
    correction = np.append(path.curvature[1:], 0.0) - kappa_pp
    u_corner = u_cum[path.corner]
    if len(u_corner):
        first = np.searchsorted(u_corner, u_cum - PATH_STEP_M)  # first corner at or after
        near = first < len(u_corner)
        near[near] = u_corner[first[near]] <= u_t[near]
        correction[near] = 0.0
    return correction


def _gm_blocks(sigmas: tuple[float, ...], tau_s: float, dt_s: float, rng: np.random.Generator
               ) -> Iterator[list[list[float]]]:
    """Endless blocks of independent Gauss-Markov sequences, one list per sigma."""
    if not any(sigmas):
        zeros = [0.0] * _WIGGLE_CHUNK
        while True:
            yield [zeros] * len(sigmas)
    state: list[np.ndarray | None] = [None] * len(sigmas)
    while True:
        block = []
        for c, sigma in enumerate(sigmas):
            seq = gauss_markov(_WIGGLE_CHUNK, dt_s, sigma, tau_s, rng, x0=state[c])
            state[c] = seq[-1]
            block.append(seq[:, 0].tolist())
        yield block


def _follow(path: ReferencePath, config: ScenarioConfig, rng: np.random.Generator,
            skid: Skid | None = None, skid_rng: np.random.Generator | None = None
            ) -> MotionTruth:
    """Pure pursuit along the polyline; a lean scalar loop (python floats, math module)."""
    robot, mission = config.robot, config.mission
    seg = np.diff(path.points, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    unit = seg / seg_len[:, None]
    u_cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    correction = _pursuit_correction(path, u_cum, robot).tolist()
    # Python lists: element access on them is several times faster than on numpy arrays.
    px, py = path.points[:, 0].tolist(), path.points[:, 1].tolist()
    ux, uy = unit[:, 0].tolist(), unit[:, 1].tolist()
    lens, ucum = seg_len.tolist(), u_cum.tolist()
    last_seg = len(lens) - 1
    total = ucum[-1]
    end_x, end_y, end_ux, end_uy = px[-1], py[-1], ux[-1], uy[-1]

    dt = 1.0 / config.sim_rate_hz
    arm = robot.arm_m
    steer_max = math.radians(robot.max_steer_deg)
    dsteer_max = math.radians(robot.max_steer_rate_deg_s) * dt
    kappa_max = math.tan(steer_max) / arm
    lookahead = robot.lookahead_m
    far2 = (0.25 * lookahead) ** 2
    window = int((2.0 * lookahead + 1.0) / PATH_STEP_M)
    reach2 = max(0.5 * lookahead, 2.05 * min_turn_radius_m(robot)) ** 2
    v_max, accel = mission.speed_mps, robot.max_accel_mps2
    dv = accel * dt
    two_accel = 2.0 * accel
    brake_dist = v_max * v_max / (2.0 * accel) + 0.5 * v_max * dt
    half_dv = 0.5 * dv
    half_dv2 = half_dv * half_dv
    windows = [(w.t_start_s, w.t_end_s, w.robot_speed_factor) for w in config.events.slip]
    areas = [(a.s_min_m, a.s_max_m, a.g_min_m, a.g_max_m, a.robot_speed_factor)
             for a in config.world.slime_areas]
    has_slip = bool(windows or areas)
    wiggle = _gm_blocks((math.radians(robot.steer_wiggle_deg), robot.speed_wiggle_frac),
                        robot.wiggle_time_s, dt, rng)
    wig_steer: list[float] = []
    wig_speed: list[float] = []
    if skid is not None:
        keep_turn = 1.0 - skid.understeer
        wander = _gm_blocks((skid.wander_mps,), skid.wander_time_s, dt, skid_rng)
        wander_v: list[float] = []
        slope_step = float(skid.downhill_g_m[1] - skid.downhill_g_m[0])
        slope_g0, slope = float(skid.downhill_g_m[0]), skid.downhill.tolist()
        n_slope = len(slope) - 1
    cos, sin, tan, atan, sqrt = math.cos, math.sin, math.tan, math.atan, math.sqrt

    x, y = mission.start.s_m, mission.start.g_m
    yaw = math.radians(mission.start.yaw_deg)
    steer = 0.0
    v_profile = 0.0
    slip = 1.0
    i = j = 0  # segment of the robot's projection, segment of the look-ahead point
    u_target = 0.0  # path length at the look-ahead point
    w = 0  # index into the current wiggle block
    rec_x: list[float] = []
    rec_y: list[float] = []
    rec_yaw: list[float] = []
    rec_steer: list[float] = []
    rec_v: list[float] = []
    rec_slip: list[float] = []
    n_max = int(config.duration_max_s * config.sim_rate_hz)
    k = 0
    while k < n_max:
        if w >= len(wig_steer):
            wig_steer, wig_speed = next(wiggle)
            if skid is not None:
                (wander_v,) = next(wander)
            w = 0

        # Projection on the path: i is the nearest path point, found by descent (advance while
        # the next point is nearer), which also holds when the robot cuts inside a tight turn.
        # Then u_robot = ucum[i] + along, along in [-PATH_STEP_M, len_i / 2] (or beyond the
        # end on the last segment).
        while True:
            along = (x - px[i]) * ux[i] + (y - py[i]) * uy[i]
            if along > 0.5 * lens[i] and i < last_seg:
                i += 1
            else:
                break
        ex, ey = x - px[i], y - py[i]
        if ex * ex + ey * ey > far2:
            # Far from the nearest point found: descent can stall at a sharp corner (a lane
            # reversal), so look for a nearer point within a window ahead.
            best, best_d2 = i, ex * ex + ey * ey
            for q in range(i + 1, min(i + window, last_seg + 1)):
                ex, ey = x - px[q], y - py[q]
                if ex * ex + ey * ey < best_d2:
                    best, best_d2 = q, ex * ex + ey * ey
            i = best
            along = (x - px[i]) * ux[i] + (y - py[i]) * uy[i]
        u_robot = ucum[i] + (along if along > -PATH_STEP_M else -PATH_STEP_M)
        remaining = total - u_robot
        if remaining <= 0.0:
            break

        # Look-ahead point: lookahead_m along the path from the robot's projection, never
        # moving back, and pushed on while it is closer than reach_m (a point that close may
        # lie inside the turning circle, where pure pursuit would orbit it for ever). Past
        # the end of the path it lies on the extension of the last segment.
        if u_robot + lookahead > u_target:
            u_target = u_robot + lookahead
        while True:
            if u_target >= total:
                tx = end_x + (u_target - total) * end_ux
                ty = end_y + (u_target - total) * end_uy
            else:
                while ucum[j + 1] < u_target:
                    j += 1
                frac = u_target - ucum[j]
                tx, ty = px[j] + frac * ux[j], py[j] + frac * uy[j]
            dx, dy = tx - x, ty - y
            if dx * dx + dy * dy >= reach2:
                break
            u_target += PATH_STEP_M

        # Pure pursuit: the circle through the robot and the target, tangent to the heading,
        # plus the curvature feed-forward correction (interpolated along the segment).
        c, sn = cos(yaw), sin(yaw)
        lx, ly = c * dx + sn * dy, c * dy - sn * dx
        if lx > 0.0:
            kappa = 2.0 * ly / (lx * lx + ly * ly)
        else:  # target behind: turn as hard as possible towards it
            kappa = kappa_max if ly >= 0.0 else -kappa_max
        frac = along / lens[i]
        frac = 0.0 if frac < 0.0 else (1.0 if frac > 1.0 else frac)
        kappa += correction[i] + frac * (correction[i + 1] - correction[i])
        steer_cmd = atan(kappa * arm) + wig_steer[w]
        if steer_cmd > steer_max:
            steer_cmd = steer_max
        elif steer_cmd < -steer_max:
            steer_cmd = -steer_max
        if steer_cmd > steer + dsteer_max:
            steer += dsteer_max
        elif steer_cmd < steer - dsteer_max:
            steer -= dsteer_max
        else:
            steer = steer_cmd

        # Speed: accelerate to v_max, brake so as to stop at the end of the path. The braking
        # curve v^2 / (2 a) + v dt / 2 = remaining decelerates by exactly a dt per step.
        v_profile += dv
        if remaining < brake_dist:
            v_des = sqrt(two_accel * remaining + half_dv2) - half_dv
            if v_profile > v_des:
                v_profile = v_des
        if v_profile > v_max:
            v_profile = v_max
        v = v_profile * (1.0 + wig_speed[w])
        lateral = wander_v[w] * dt if skid is not None else 0.0
        w += 1

        if has_slip:
            t = k * dt
            slip = 1.0
            for t0, t1, factor in windows:
                if t0 <= t < t1:
                    slip *= factor
            for s0, s1, g0, g1, factor in areas:
                if s0 <= x <= s1 and g0 <= y <= g1:
                    slip *= factor
        step = slip * v * dt
        last = step >= remaining
        if last:  # shorten the final step to end exactly at the path end
            v = remaining / (slip * dt)
            step = remaining

        rec_x.append(x)
        rec_y.append(y)
        rec_yaw.append(yaw)
        rec_steer.append(steer)
        rec_v.append(v)
        rec_slip.append(slip)

        # Exact integration of the arc driven over the step (constant speed and steering).
        dyaw = step * tan(steer) / arm
        if skid is not None:
            dyaw *= keep_turn
            lateral -= skid.skid_frac * step * sin(steer)  # outwards of the turn
        half = 0.5 * dyaw
        chord = step * sin(half) / half if (half > 1e-12 or half < -1e-12) else step
        x += chord * cos(yaw + half)
        y += chord * sin(yaw + half)
        if skid is not None:
            x -= lateral * sin(yaw + half)
            y += lateral * cos(yaw + half)
            if slip < 1.0:  # sliding down the hull on slime
                q = int((y - slope_g0) / slope_step)
                y += skid.slide_mps * (1.0 - slip) * dt * slope[min(max(q, 0), n_slope)]
        yaw += dyaw
        k += 1
        if last:
            break

    # The final state, at rest.
    rec_x.append(x)
    rec_y.append(y)
    rec_yaw.append(yaw)
    rec_steer.append(steer)
    rec_v.append(0.0)
    rec_slip.append(slip)

    steer_arr = np.array(rec_steer)
    v_centre = np.array(rec_v)  # commanded centre speed, as the wheels turn
    slip_arr = np.array(rec_slip)
    v_front = v_centre / np.cos(steer_arr)
    _, yaw_rate_cmd, v_left, v_right = tricycle_rates(v_front, steer_arr, arm, robot.track_m)
    if skid is not None:  # the rear wheels roll with the turn the body makes
        yaw_rate_cmd = keep_turn * yaw_rate_cmd
        v_left = v_centre - 0.5 * robot.track_m * yaw_rate_cmd
        v_right = v_centre + 0.5 * robot.track_m * yaw_rate_cmd
    return MotionTruth(
        t=np.arange(len(rec_x)) * dt, s=np.array(rec_x), g=np.array(rec_y), yaw=np.array(rec_yaw),
        steer=steer_arr, v_front=v_front, v_left=v_left, v_right=v_right,
        speed=slip_arr * v_centre, yaw_rate=slip_arr * yaw_rate_cmd, slip_factor=slip_arr,
    )
