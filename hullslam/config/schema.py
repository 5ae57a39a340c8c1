"""The scenario config: hull, world, robot, sonar, sensors, mission and events.

Every section is strict (unknown keys are errors) and bounded. Keys carrying a unit end in it.
Angles in configs are degrees (``_deg``); everything inside the code is SI (rad).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, field_validator, model_validator

from hullslam.config.base import StrictModel
from hullslam.geometry.sonar import SonarGeometry
from hullslam.hull.surface import Hull

Pos = Annotated[float, Field(gt=0)]


# --- hull and world ------------------------------------------------------------------------
class HullConfig(StrictModel):
    """Parametric midbody: box section with rounded bilges (see hullslam.hull.surface)."""

    length_m: float = Field(200.0, gt=5, le=500)
    beam_m: float = Field(32.0, gt=2, le=150)
    draft_m: float = Field(12.0, gt=1, le=30)
    bilge_radius_m: float = Field(2.0, gt=0.1, le=10)

    @model_validator(mode="after")
    def _bilge_fits(self) -> HullConfig:
        if self.bilge_radius_m >= min(self.draft_m, self.beam_m / 2):
            raise ValueError("bilge_radius_m must be smaller than draft_m and beam_m / 2")
        return self

    def build(self) -> Hull:
        return Hull(self.length_m, self.beam_m, self.draft_m, self.bilge_radius_m)


ObjectType = Literal[
    "weld_butt", "weld_seam", "sea_chest_grating", "hole", "anode", "depth_marking", "bilge_keel"
]


class ObjectConfig(StrictModel):
    """One object of the a-priori map, placed in chart coordinates.

    (s_m, g_m) is the centre; length_m runs along s, width_m along g. height_m is the
    protrusion out of the hull (anodes, bilge keel, weld beads); holes and gratings are openings.
    """

    id: str = Field(min_length=1)
    type: ObjectType
    s_m: float
    g_m: float = Field(ge=0)
    length_m: float = Field(gt=0, le=1000)
    width_m: float = Field(gt=0, le=1000)  # a weld butt spans the whole girth
    height_m: float = Field(0.0, ge=0, le=1.0)
    label: str | None = None  # text of a depth marking, e.g. "8M"


class AreaConfig(StrictModel):
    """A chart rectangle [s_min_m, s_max_m] x [g_min_m, g_max_m]."""

    s_min_m: float
    s_max_m: float
    g_min_m: float = Field(ge=0)
    g_max_m: float = Field(ge=0)

    @model_validator(mode="after")
    def _ordered(self) -> AreaConfig:
        if self.s_max_m <= self.s_min_m or self.g_max_m <= self.g_min_m:
            raise ValueError("need s_min_m < s_max_m and g_min_m < g_max_m")
        return self


class FoulingAreaConfig(AreaConfig):
    """An area with its own fouling level (0 clean steel .. 1 heavy growth)."""

    level: float = Field(ge=0, le=1)


class SlimeAreaConfig(AreaConfig):
    """A slimy area: the robot moves at ``robot_speed_factor`` of what its wheels turn."""

    robot_speed_factor: float = Field(0.6, ge=0, le=1)


class FoulingConfig(StrictModel):
    """Procedural fouling texture; the robot's cleaning changes it where it drives."""

    level: float = Field(0.5, ge=0, le=1)  # background fouling level
    patch_scale_m: float = Field(1.5, gt=0.05, le=50)  # size of fouling patches
    contrast: float = Field(0.35, ge=0, le=1)  # relative reflectivity variation of patches
    areas: list[FoulingAreaConfig] = []
    clean_width_m: float = Field(0.9, ge=0, le=3)  # width of the strip the robot cleans
    cleaned_factor: float = Field(0.55, ge=0, le=1.5)  # reflectivity multiplier once cleaned


class CreepConfig(StrictModel):
    """Wheel creep: how much more each wheel turns than the ground it covers, in %.

    Rubber wheels pressed onto steel by magnets deform and micro-slip, so encoders over-read
    even without slime: on the Pioneering Spirit, in the thesis's ideal conditions, the minimum
    of the three encoders read 4.8-8.0 % long over 30 m (Table 7-3). Each wheel gets a mission
    constant ~ N(mean_pct, sd_pct) plus a slow Gauss-Markov variation (walk_pct, time_s) as the
    surface changes. Ground truth and the slip events are unaffected; only encoders see it.
    """

    mean_pct: float = Field(6.0, ge=-20, le=50)
    sd_pct: float = Field(1.0, ge=0, le=20)
    walk_pct: float = Field(1.0, ge=0, le=20)
    time_s: float = Field(20.0, gt=0, le=1e5)


class WorldConfig(StrictModel):
    """Objects on the hull. Weld lines are generated from the plate layout; the rest is listed."""

    butt_spacing_m: float = Field(12.0, gt=0.5, le=50)  # plate length: butts cross the ship
    butt_offset_m: float = Field(0.0, ge=0)  # s of the first butt
    seam_spacing_m: float = Field(2.5, gt=0.5, le=20)  # strake width: seams run along
    weld_width_m: float = Field(0.025, gt=0, le=0.2)
    weld_height_m: float = Field(0.004, ge=0, le=0.05)
    bilge_keel: bool = True  # a bilge keel along the middle of the port bilge
    bilge_keel_s_m: tuple[float, float] = (60.0, 140.0)
    bilge_keel_height_m: float = Field(0.35, ge=0.05, le=1.0)
    bilge_keel_width_m: float = Field(0.2, gt=0.01, le=2.0)  # base of the fin on the chart
    objects: list[ObjectConfig] = []
    fouling: FoulingConfig = FoulingConfig()
    slime_areas: list[SlimeAreaConfig] = []
    creep: CreepConfig = CreepConfig()


# --- sonar ---------------------------------------------------------------------------------
class WaterlineConfig(StrictModel):
    """Surface reflections and wave reverberation (thesis Fig. 7-5); they do not move with the hull.

    They appear when the sonar's view reaches within ``visible_within_m`` of the waterline.
    """

    enabled: bool = True
    visible_within_m: float = Field(9.0, ge=0, le=30)
    strength: float = Field(1.0, ge=0, le=5)
    wave_period_s: float = Field(3.5, gt=0.2, le=30)
    wave_speed_mps: float = Field(1.5, gt=0, le=20)


class SonarGeometryConfig(StrictModel):
    """A forward-looking sonar's image geometry and its mount on the robot (m, deg): the fields
    of ``SonarGeometry``, with its defaults, as the simulator's ``sonar`` section and a
    recording's ``sonar.yaml`` (``hullslam.io.recording.SonarFile``) both hold them."""

    fov_deg: float = Field(SonarGeometry.fov_deg, gt=0, le=360)
    n_beams: int = Field(SonarGeometry.n_beams, ge=2)
    range_min_m: float = Field(SonarGeometry.range_min_m, ge=0)
    range_max_m: float = Field(SonarGeometry.range_max_m, gt=0)
    n_range_bins: int = Field(SonarGeometry.n_range_bins, ge=2)
    tilt_deg: float = Field(SonarGeometry.tilt_deg, ge=-90, le=90)
    elevation_width_deg: float = Field(SonarGeometry.elevation_width_deg, gt=0, le=180)
    height_m: float = SonarGeometry.height_m
    mount_x_m: float = SonarGeometry.mount_x_m
    mount_y_m: float = SonarGeometry.mount_y_m

    @model_validator(mode="after")
    def _ranges(self) -> SonarGeometryConfig:
        if self.range_max_m <= self.range_min_m:
            raise ValueError("range_max_m must be greater than range_min_m")
        return self

    def geometry(self) -> SonarGeometry:
        return SonarGeometry(**{k: getattr(self, k) for k in SonarGeometryConfig.model_fields})


# What the renderer supports (and keeps a frame's memory bounded): name -> (min, max).
SIMULATED_SONAR_LIMITS = {
    "fov_deg": (1, 180), "n_beams": (8, 2048), "range_min_m": (0, 50), "range_max_m": (0.5, 100),
    "n_range_bins": (16, 4096), "tilt_deg": (-30, 90), "elevation_width_deg": (1, 60),
    "height_m": (0, 2), "mount_x_m": (-3, 3), "mount_y_m": (-3, 3)}


class SonarConfig(SonarGeometryConfig):
    """BlueView M900-2250-130 at 2250 kHz (thesis Table 3-1, A-1); defaults sized for speed.

    Native size: n_beams 768, n_range_bins 1666, range_min_m 0 (6 mm bins over 10 m).
    The geometry fields are ``SonarGeometryConfig``'s; the rest is how the simulator renders.
    """

    beam_width_deg: float = Field(1.0, gt=0.05, le=10)  # horizontal (azimuth) beam width
    rate_hz: float = Field(10.0, gt=0, le=50)
    speckle_looks: float = Field(1.0, ge=0.5, le=100)  # 1 = fully developed speckle
    # Share of the speckle fixed to the hull (the same scatterers seen again from nearly the
    # same place); the rest is drawn anew every frame. Frame-to-frame correlation of speckle.
    speckle_persistence: float = Field(0.7, ge=0, le=1)
    # How the hull-fixed speckle is made. "resolution_cell": a continuous complex scatterer
    # field on the hull summed over each bin's resolution cell (range bin x azimuth beam
    # pattern): it moves with the hull for sub-bin motion and neighbouring beams overlap.
    # "cells": one Gamma value per hull cell of one range bin at the bin centre, white across
    # beams; it does not move for sub-cell motion and locks the sonar odometry at multiples of
    # the cell (+2 % scale error, experiments/sonar_scale). "cells" stays the default until the
    # object detector and the sonar covariance are re-fitted on "resolution_cell" (issue 17).
    speckle_model: Literal["cells", "resolution_cell"] = "cells"
    insonification_contrast: float = Field(0.3, ge=0, le=1)
    beam_stripe_contrast: float = Field(0.12, ge=0, le=1)
    noise_floor: float = Field(0.02, ge=0, le=1)  # additive noise level, relative to the gain
    gain: float = Field(0.35, gt=0, le=10)  # intensity mapped to 1/4 of the full scale
    bit_depth: Literal[8, 16] = 16
    grazing_exponent: float = Field(1.0, ge=0, le=4)  # backscatter ~ cos(incidence)^this
    visible_min_bins: int = Field(3, ge=1)  # image bins with lit, unshadowed samples to be seen
    waterline: WaterlineConfig = WaterlineConfig()

    @model_validator(mode="after")
    def _simulated(self) -> SonarConfig:
        for name, (lo, hi) in SIMULATED_SONAR_LIMITS.items():
            if not lo <= getattr(self, name) <= hi:
                raise ValueError(f"{name}={getattr(self, name)}: the simulator renders "
                                 f"{lo}..{hi}")
        return self


# --- robot and sensors ---------------------------------------------------------------------
class RobotGeometry(StrictModel):
    """Tricycle crawler (thesis eq. 3-2..3-5): front wheel steered at arm_m ahead of the centre.

    The body origin (centre) is the midpoint of the rear axle, the robot's centre of rotation.
    The simulator's ``robot`` section and a recording's ``robot.yaml`` both hold these fields.
    """

    arm_m: float = Field(0.8, gt=0.1, le=3)  # l: front wheel to centre
    track_m: float = Field(0.9, gt=0.1, le=3)  # distance between the rear wheels
    wheel_radius_m: float = Field(0.1, gt=0.01, le=1)


class RobotConfig(RobotGeometry):
    """The simulated robot: its geometry and how its autopilot drives."""

    max_steer_deg: float = Field(70.0, gt=1, le=89)
    max_steer_rate_deg_s: float = Field(30.0, gt=0, le=360)
    max_accel_mps2: float = Field(0.05, gt=0, le=2)
    lookahead_m: float = Field(0.8, gt=0.05, le=10)  # path follower look-ahead
    # Autopilot wiggle: slow Gauss-Markov disturbances of the steering and speed commands.
    steer_wiggle_deg: float = Field(0.3, ge=0, le=10)  # 1 sigma
    speed_wiggle_frac: float = Field(0.01, ge=0, le=0.5)  # 1 sigma, relative to the speed
    wiggle_time_s: float = Field(5.0, gt=0, le=1000)  # correlation time of both


class WheelEncoderConfig(StrictModel):
    """Three wheel encoders (RLI200, 2800 ppr, thesis Table A-3) and the steering encoder (A-5)."""

    rate_hz: float = Field(20.0, gt=0, le=1000)
    pulses_per_rev: int = Field(2800, ge=1)
    speed_noise_mps: float = Field(0.002, ge=0, le=1)
    steer_steps: int = Field(4096, ge=2)
    steer_noise_deg: float = Field(0.044, ge=0, le=10)


class ImuConfig(StrictModel):
    """Xsens MTi-20 (thesis Table A-2); no magnetometer, so its yaw output drifts."""

    rate_hz: float = Field(100.0, ge=50, le=2000)
    gyro_noise_deg_s_rthz: float = Field(0.03, ge=0, le=10)
    gyro_bias_stability_deg_h: float = Field(18.0, ge=0, le=3600)
    accel_noise_ug_rthz: float = Field(60.0, ge=0, le=1e5)
    accel_bias_stability_ug: float = Field(15.0, ge=0, le=1e5)
    # Correlation time of the in-run (Gauss-Markov) bias; its Allan deviation peaks near 1.9x.
    bias_corr_time_s: float = Field(100.0, gt=0, le=1e6)
    attitude_noise_deg: float = Field(0.2, ge=0, le=10)  # roll/pitch output noise, 1 sigma
    orientation_output: bool = True


class DepthConfig(StrictModel):
    """Pressure depth sensor ATM.1ST (thesis Table A-4); errors in % of the full scale."""

    rate_hz: float = Field(10.0, gt=0, le=1000)
    full_scale_m: float = Field(30.0, gt=1, le=1000)
    accuracy_fs_pct: float = Field(0.1, ge=0, le=10)  # white noise, 1 sigma
    total_error_fs_pct: float = Field(0.8, ge=0, le=10)  # bound (3 sigma) of the mission offset
    lever_x_m: float = Field(0.0, ge=-3, le=3)  # sensor position in the body frame
    lever_y_m: float = Field(0.0, ge=-3, le=3)
    lever_z_m: float = Field(0.15, ge=-3, le=3)

    @property
    def offset_sigma_m(self) -> float:
        """1 sigma of the mission offset (m): the total error bound is 3 sigma."""
        return self.total_error_fs_pct / 100.0 * self.full_scale_m / 3.0


class SensorsConfig(StrictModel):
    wheels: WheelEncoderConfig = WheelEncoderConfig()
    imu: ImuConfig = ImuConfig()
    depth: DepthConfig = DepthConfig()


# --- mission -------------------------------------------------------------------------------
class StartConfig(StrictModel):
    s_m: float = 100.0
    g_m: float = Field(9.2, ge=0)
    yaw_deg: float = Field(0.0, ge=-360, le=360)


class _MissionBase(StrictModel):
    start: StartConfig = StartConfig()
    speed_mps: float = Field(0.14, gt=0.005, le=0.5)


class StraightMission(_MissionBase):
    """Drive a straight lane of ``length_m`` along the start heading."""

    type: Literal["straight"] = "straight"
    length_m: float = Field(30.0, gt=0, le=5000)


class TurnMission(_MissionBase):
    """Straight lead-in, an arc turning by ``turn_deg`` (left +), straight lead-out."""

    type: Literal["turn"] = "turn"
    lead_in_m: float = Field(2.0, ge=0, le=100)
    turn_deg: float = Field(56.4, ge=-180, le=180)
    radius_m: float = Field(3.0, gt=0.1, le=100)
    lead_out_m: float = Field(2.0, ge=0, le=100)


class LawnmowerMission(_MissionBase):
    """Coverage of a chart area with lanes along s, joined by U-turns, starting at ``start``."""

    type: Literal["lawnmower"] = "lawnmower"
    area: AreaConfig = AreaConfig(s_min_m=80.0, s_max_m=120.0, g_min_m=2.0, g_max_m=10.0)
    lane_spacing_m: float = Field(0.9, gt=0.1, le=20)


class WaypointMission(_MissionBase):
    """Follow chart waypoints [[s_m, g_m], ...] from ``start`` with the steering limits."""

    type: Literal["waypoints"] = "waypoints"
    waypoints: list[tuple[float, float]] = Field(min_length=1)


Mission = Annotated[
    StraightMission | TurnMission | LawnmowerMission | WaypointMission,
    Field(discriminator="type"),
]


# --- events --------------------------------------------------------------------------------
class WindowConfig(StrictModel):
    """A time window [t_start_s, t_end_s) of the mission."""

    t_start_s: float = Field(ge=0)
    t_end_s: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> WindowConfig:
        if self.t_end_s <= self.t_start_s:
            raise ValueError("t_end_s must be after t_start_s")
        return self


class SlipWindowConfig(WindowConfig):
    """Wheel slip in a time window: the robot moves at ``robot_speed_factor`` of its wheel speed."""

    robot_speed_factor: float = Field(0.3, ge=0, le=1)


class EncoderFailureConfig(WindowConfig):
    """An encoder failure: ``stuck`` (holds its last value), ``zero``, or ``dropout`` (NaN)."""

    sensor: Literal["front", "left", "right", "steer"]
    mode: Literal["stuck", "zero", "dropout"]


class KidnapConfig(StrictModel):
    """The robot lifted at ``t_s`` and put down (ds_m, dg_m) further along the chart, same
    heading (a diver moving it, a magnet letting go and catching again): from then on it is
    there and goes on with its mission from there (the rest of the path moved with it).
    """

    t_s: float = Field(gt=0)
    ds_m: float = Field(0.0, ge=-1000, le=1000)
    dg_m: float = Field(0.0, ge=-100, le=100)

    @model_validator(mode="after")
    def _moves(self) -> KidnapConfig:
        if self.ds_m == 0.0 and self.dg_m == 0.0:
            raise ValueError("a kidnap moves the robot: give ds_m or dg_m")
        return self


class EventsConfig(StrictModel):
    """What happens during the mission: slip, and sensor faults in time windows.

    sonar_blind: the sonar sees no hull (only its noise floor and speckle: aerated water, the
    head knocked out of its tilt); imu_dropouts: no IMU samples; depth_stuck: the depth
    sensor repeats its last reading. kidnap: the robot moved elsewhere mid-mission
    (``KidnapConfig``, in time order); the wheels and the IMU feel nothing of the lift (they
    are simulated from the path as driven), the depth sensor and the sonar see where it is.
    """

    slip: list[SlipWindowConfig] = []
    encoder_failures: list[EncoderFailureConfig] = []
    sonar_blind: list[WindowConfig] = []
    imu_dropouts: list[WindowConfig] = []
    depth_stuck: list[WindowConfig] = []
    kidnap: list[KidnapConfig] = []

    @field_validator("kidnap")
    @classmethod
    def _in_order(cls, kidnaps: list[KidnapConfig]) -> list[KidnapConfig]:
        times = [k.t_s for k in kidnaps]
        if times != sorted(set(times)):
            raise ValueError(f"kidnap: times {times} must increase")
        return kidnaps


# --- realism -------------------------------------------------------------------------------
# Error sources that no estimator model holds (issue 14). The ``ideal`` profile (the default)
# has none of them, so a scenario simulates exactly as it did before they existed; the
# ``realistic`` profile switches on the parts listed in ``realism.sources`` with the defaults
# below, every amplitude, rate and tolerance times ``realism.strength``.
REALISM_SOURCES = ("wheels", "body", "hull", "depth", "timing", "calibration")
RealismSource = Literal["wheels", "body", "hull", "depth", "timing", "calibration"]


class _Scalable(StrictModel):
    """A realism part whose amplitudes, rates and tolerances scale with the strength; the
    fields named in ``_fixed`` (durations, periods, sizes) do not."""

    _fixed: ClassVar[tuple[str, ...]] = ()

    def scaled(self, strength: float) -> _Scalable:
        update = {name: value * strength for name, value in self.model_dump().items()
                  if name not in self._fixed and isinstance(value, float)}
        for name, field in type(self).model_fields.items():  # keep probabilities within bounds
            for bound in field.metadata:
                if name in update and getattr(bound, "le", None) is not None:
                    update[name] = min(update[name], bound.le)
        return self.model_copy(update=update)


class WheelRealismConfig(_Scalable):
    """What the wheels do that the tricycle model and the encoder model do not hold.

    understeer: the body turns this much less than the steering angle says (the front wheel
    scrubs sideways); a mission constant ~ N(understeer_pct, understeer_pct / 3); the rear
    wheels roll with the true turn. Sideways skid of the rear axle while steering:
    ``skid_frac`` x speed x sin(steer), outwards; on slime (slip factor f < 1) the robot slides
    down the hull at ``slide_mps`` x (1 - f) x the slope; plus a slow sideways wander (sigma
    ``wander_mps``, 10 s). The autopilot steers back, as a real one following the lane would.
    One wheel slipping while the others grip: episodes (Poisson, ``single_slip_per_min`` per
    wheel) of ``single_slip_s`` in which that wheel turns ``single_slip_pct`` % more. A magnet
    wheel crossing a weld bead lifts off with probability ``lift_probability`` and spins
    ``lift_spin_m`` more than the ground it covers. Encoder dropouts (NaN): Poisson,
    ``dropout_per_min`` per encoder, ``dropout_s`` long.
    """

    _fixed: ClassVar[tuple[str, ...]] = ("single_slip_s", "dropout_s")

    understeer_pct: float = Field(3.0, ge=0, le=50)
    skid_frac: float = Field(0.05, ge=0, le=1)
    slide_mps: float = Field(0.004, ge=0, le=0.1)
    wander_mps: float = Field(0.0005, ge=0, le=0.05)
    single_slip_per_min: float = Field(0.3, ge=0, le=60)
    single_slip_s: float = Field(4.0, gt=0, le=600)
    single_slip_pct: float = Field(25.0, ge=0, le=500)
    lift_probability: float = Field(0.2, ge=0, le=1)
    lift_spin_m: float = Field(0.02, ge=0, le=1)
    dropout_per_min: float = Field(0.2, ge=0, le=60)
    dropout_s: float = Field(0.5, gt=0, le=60)


class BodyRealismConfig(_Scalable):
    """The body is not on the design surface: it rests on its three wheels, each on whatever
    lies under it: the true hull (its dents and waviness, realism.hull), weld beads and anodes
    (their heights from the world), and fouling ``fouling_thickness_m`` thick at level 1
    (thinner with the fouling level, +-50 % with its patches). Height, roll and pitch follow
    from the three contact heights. Seen by the IMU, the depth sensor and the ground truth;
    the sonar images are rendered at the nominal height above the hull (the calibration part
    draws the sonar's height error)."""

    fouling_thickness_m: float = Field(0.012, ge=0, le=0.2)


class HullRealismConfig(_Scalable):
    """The hull as built, against the design drawing that hull.yaml and objects.yaml carry.

    Plates dish between frames (every ``panel_length_m`` along s) and stiffeners (every
    ``panel_width_m`` along g): sin x sin dishes, inwards, each panel's depth ~ U(0.5, 1.5) x
    ``waviness_m``; dents (``dents_per_100m2``, depth ~ U(0.5, 1) x ``dent_depth_m``, Gaussian,
    radius ~ U(0.5, 1) x ``dent_radius_m``). Beam, bilge radius and draft (the waterline read
    off the draft marks) off by U(+-tolerance); the weld layout (butt and seam spacing) scaled
    by U(+-``layout_pct``) % about the hull's middle, each weld and listed object moved by
    N(0, ``weld_position_m``) / N(0, ``object_position_m``).
    """

    _fixed: ClassVar[tuple[str, ...]] = ("panel_length_m", "panel_width_m", "dent_radius_m")

    waviness_m: float = Field(0.006, ge=0, le=0.2)
    panel_length_m: float = Field(0.8, gt=0.1, le=10)
    panel_width_m: float = Field(0.8, gt=0.1, le=10)
    dent_depth_m: float = Field(0.03, ge=0, le=0.5)
    dent_radius_m: float = Field(0.4, gt=0.02, le=5)
    dents_per_100m2: float = Field(0.5, ge=0, le=100)
    beam_tol_m: float = Field(0.05, ge=0, le=2)
    bilge_radius_tol_m: float = Field(0.15, ge=0, le=2)
    draft_tol_m: float = Field(0.05, ge=0, le=2)
    layout_pct: float = Field(0.05, ge=0, le=5)
    weld_position_m: float = Field(0.01, ge=0, le=1)
    object_position_m: float = Field(0.02, ge=0, le=1)


class DepthRealismConfig(_Scalable):
    """Depth errors beyond a constant offset and white noise.

    Temperature: the sensor settles from an offset ~ N(0, ``settle_fs_pct`` % FS) with time
    constant ``settle_time_s``, then drifts (Gauss-Markov, sigma ``drift_fs_pct`` % FS,
    ``drift_time_s``). The waterline moves against the hull (tide at the berth, cargo and
    ballast) by ``level_amplitude_m`` over ``level_period_s`` (random phase). Waves: surface
    amplitude ``wave_amplitude_m``, period ``wave_period_s``, their pressure decaying with
    depth as exp(-k depth) (deep-water waves, k = 4 pi^2 / (g T^2)). Stuck readings: Poisson,
    ``stuck_per_hour``, each ``stuck_s`` long (the reading repeats)."""

    _fixed: ClassVar[tuple[str, ...]] = ("settle_time_s", "drift_time_s", "level_period_s",
                                         "wave_period_s", "stuck_s")

    settle_fs_pct: float = Field(0.1, ge=0, le=10)
    settle_time_s: float = Field(600.0, gt=0, le=1e6)
    drift_fs_pct: float = Field(0.05, ge=0, le=10)
    drift_time_s: float = Field(3600.0, gt=0, le=1e7)
    level_amplitude_m: float = Field(0.03, ge=0, le=10)
    level_period_s: float = Field(44712.0, gt=0, le=1e7)  # the 12.42 h lunar tide
    wave_amplitude_m: float = Field(0.1, ge=0, le=5)
    wave_period_s: float = Field(6.0, gt=0.5, le=60)
    stuck_per_hour: float = Field(6.0, ge=0, le=3600)
    stuck_s: float = Field(2.0, gt=0, le=600)


class TimingRealismConfig(_Scalable):
    """Clocks. Each sonar frame is stamped ``latency`` after its ping (a mission constant ~
    N(``sonar_latency_s``, ``sonar_latency_sd_s``)) plus N(0, ``stamp_jitter_s``); frames are
    dropped with probability ``frame_drop_pct`` % (absent from frames.csv); the IMU stream has
    gaps (Poisson, ``imu_gaps_per_hour``, each ``imu_gap_s`` long)."""

    _fixed: ClassVar[tuple[str, ...]] = ("imu_gap_s",)

    sonar_latency_s: float = Field(0.05, ge=0, le=2)
    sonar_latency_sd_s: float = Field(0.02, ge=0, le=1)
    stamp_jitter_s: float = Field(0.003, ge=0, le=0.5)
    frame_drop_pct: float = Field(1.0, ge=0, le=90)
    imu_gaps_per_hour: float = Field(6.0, ge=0, le=3600)
    imu_gap_s: float = Field(0.3, gt=0, le=60)


class CalibrationRealismConfig(_Scalable):
    """The robot as built differs from its calibration files: each value is drawn once per
    mission, uniformly within +- its datasheet / drawing tolerance; sonar.yaml and robot.yaml
    keep the nominal values (what the user has), the simulation uses the drawn ones."""

    sonar_tilt_deg: float = Field(1.0, ge=0, le=10)
    sonar_yaw_deg: float = Field(0.5, ge=0, le=10)  # the head's heading on the robot
    sonar_height_m: float = Field(0.01, ge=0, le=0.2)
    sonar_mount_m: float = Field(0.01, ge=0, le=0.5)  # mount_x_m and mount_y_m each
    wheel_radius_pct: float = Field(1.0, ge=0, le=20)  # tyre wear and compression
    track_m: float = Field(0.005, ge=0, le=0.2)
    arm_m: float = Field(0.005, ge=0, le=0.2)
    steer_offset_deg: float = Field(0.5, ge=0, le=10)  # the steering encoder's zero


class RealismConfig(StrictModel):
    """Which realism parts are on, how strong, and their parameters (see REALISM_SOURCES)."""

    profile: Literal["ideal", "realistic"] = "ideal"
    sources: list[RealismSource] = list(REALISM_SOURCES)  # what ``realistic`` switches on
    strength: float = Field(1.0, ge=0, le=10)
    wheels: WheelRealismConfig = WheelRealismConfig()
    body: BodyRealismConfig = BodyRealismConfig()
    hull: HullRealismConfig = HullRealismConfig()
    depth: DepthRealismConfig = DepthRealismConfig()
    timing: TimingRealismConfig = TimingRealismConfig()
    calibration: CalibrationRealismConfig = CalibrationRealismConfig()

    def on(self, source: RealismSource) -> bool:
        """Whether ``source`` is simulated."""
        return self.profile == "realistic" and source in self.sources and self.strength > 0

    def part(self, source: RealismSource) -> _Scalable | None:
        """The part's parameters at the configured strength, None when it is off."""
        return getattr(self, source).scaled(self.strength) if self.on(source) else None


# --- the scenario --------------------------------------------------------------------------
class ScenarioConfig(StrictModel):
    """Everything ``hullslam simulate`` needs; same config + same seed = same recording."""

    name: str = "scenario"
    seed: int = Field(0, ge=0)
    sim_rate_hz: float = Field(100.0, ge=20, le=2000)  # kinematics integration rate
    duration_max_s: float = Field(20000.0, gt=0)  # safety stop for missions
    hull: HullConfig = HullConfig()
    world: WorldConfig = WorldConfig()
    robot: RobotConfig = RobotConfig()
    sonar: SonarConfig = SonarConfig()
    sensors: SensorsConfig = SensorsConfig()
    mission: Mission = StraightMission()
    events: EventsConfig = EventsConfig()
    realism: RealismConfig = RealismConfig()
