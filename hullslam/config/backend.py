"""Back-end configs: a discriminated union on ``name`` (``backend: {name: isam2, ...}``).

Every model is strict (unknown keys are errors) and bounded. ``make_backend`` in
``hullslam.backend`` turns one of these into a running back-end; the experiment's
``BackendConfig`` union of every registered back-end's model is in ``hullslam.pipeline.config``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from hullslam.config.base import StrictModel


class RobustConfig(StrictModel):
    """An M-estimator on whitened residuals; ``threshold`` in sigmas (the kernel's c or k).

    Cauchy is the default: its influence falls off for gross errors (a slipping wheel's
    residual is hundreds of sigmas), where Huber's stays constant and still drags the estimate.
    """

    kernel: Literal["none", "huber", "cauchy", "tukey", "geman_mcclure"] = "cauchy"
    threshold: float = Field(2.5, gt=0, le=100)


class KeyframePolicy(StrictModel):
    """A new keyframe once any limit is reached since the last one (and ``min_interval_s``)."""

    min_interval_s: float = Field(0.1, ge=0, le=60)
    max_interval_s: float = Field(2.0, gt=0, le=600)
    distance_m: float = Field(0.25, gt=0, le=50)
    rotation_deg: float = Field(10.0, gt=0, le=180)

    @model_validator(mode="after")
    def _ordered(self) -> KeyframePolicy:
        if self.max_interval_s < self.min_interval_s:
            raise ValueError("max_interval_s must be at least min_interval_s")
        return self


class GyroBiasConfig(StrictModel):
    """The gyro's bias (3-vector in the body frame, rad/s) as a state: gyro = rate + b + noise.

    The simulated gyro (``sensors.imu``, after the Xsens MTi-20) has a constant per mission,
    drawn with sigma = bias stability (18 deg/h), plus a Gauss-Markov part of sd 18 / 0.617 =
    29 deg/h (its Allan deviation peaks at the stability) and correlation time 100 s. On a
    vertical side gravity observes the rotation about the hull normal (body z) and the hull
    prior the tilt, so there the bias is observable; on the flat bottom body z is vertical and
    its bias is not (the heading drifts with it). With ``estimate`` there is one b_k per
    keyframe that has an ImuSegment, each gyro factor k-1 -> k corrects its rotation by b_k to
    first order, and consecutive b are linked by a random walk, or one b for the mission: the
    bias learned on a side carries over to where it is not observable.

    prior_sigma_deg_h: prior on the first b (mean 0), per axis: the simulator's constant and
    stationary Gauss-Markov part together, sqrt(18^2 + 29^2) = 34 deg/h. random_walk_deg_h_
    per_sqrt_s: the walk of b; a Gauss-Markov part of sd q and correlation time tau moves like a
    random walk of q sqrt(2 / tau) over times below tau (29 deg/h and 100 s give 4.1); 0 makes
    b one constant per mission. residual_deg_h: the part of the bias the state does not follow,
    kept in each gyro factor's covariance as ``ImuFactorConfig.gyro_bias_deg_h`` is without the
    state (which it replaces there): the Gauss-Markov part with a constant b, 0 with the walk.

    Defaults (measured with wheels + IMU + hull prior from the side to the bottom, simulated
    with heading_side.yaml's robot and sensors): off. With a constant bias (40 deg/h
    injected) one b learned on the side cuts the mean heading error on the bottom ~3-10x (27
    min mission: 2.58 -> 0.26 deg). With the simulator's own bias, whose Gauss-Markov part is
    larger than its constant, the side's b is only partly the bottom's and no setting beats no
    state reliably: 27 min, 2 seeds, mean bottom error 2.19 / 0.32 deg without the state, 1.11
    / 0.83 with one b, 0.75 / 1.59 with a walk of 1, 2.95 / 0.69 with the walk of 4.1 (which
    forgets the side within ~(34 / 4.1)^2 = 70 s); 11 min, 6 seeds: 0.69, 0.74, 0.59, 0.53.
    And it costs: a long-memory b links the poses far apart, a change of it turns every later
    heading, and on the 1 km mission (sonar stand-in) iSAM2 took 984 s CPU with one b and 504 s
    with a walk of 1 against 130 s without (add() median 156 / 28 / 16 ms; bottom heading
    error median 1.54 / 0.60 / 3.50 deg). When on, one constant (the default walk of 0) is the
    model for a gyro whose bias is mostly a turn-on constant.
    """

    estimate: bool = False
    prior_sigma_deg_h: float = Field(34.0, gt=0, le=36000)
    random_walk_deg_h_per_sqrt_s: float = Field(0.0, ge=0, le=3600)
    residual_deg_h: float = Field(29.0, ge=0, le=3600)


class ImuFactorConfig(StrictModel):
    """How ImuSegments become factors: gyro rotation preintegration + a gravity direction.

    gyro_noise_deg_s_rthz: white gyro noise density used for the preintegrated covariance.
    gyro_bias_deg_h: uncompensated gyro bias, added as a random-walk-like term per second
    (without the bias state; ``gyro_bias_state`` replaces it by its ``residual_deg_h``).
    Both null (the default): the recording's sensor specification (robot.yaml
    ``sensors.imu.gyro_noise_deg_s_rthz`` and ``gyro_bias_stability_deg_h``).
    gravity_sigma_deg: 1-sigma of the accelerometer-mean gravity direction per keyframe (covers
    the robot's own accelerations, bias and misalignment).
    max_dynamic_mps2: segments whose mean specific force differs from g by more than this are
    not used for the gravity direction (the robot is not quasi-static).
    """

    gyro_noise_deg_s_rthz: float | None = Field(None, ge=0, le=10)
    gyro_bias_deg_h: float | None = Field(None, ge=0, le=3600)
    gravity_sigma_deg: float = Field(0.5, gt=0, le=30)
    max_dynamic_mps2: float = Field(0.3, gt=0, le=10)
    gravity: bool = True  # use the gravity-direction factor (attitude) at all
    gyro_bias_state: GyroBiasConfig = GyroBiasConfig()


class DepthBiasConfig(StrictModel):
    """The depth sensor's offset as one state per mission: depth(x_k) + b = z_k + white noise.

    A pressure sensor's offset (calibration, atmospheric pressure) is constant over a mission to
    well below its white noise: the simulator draws one per mission, and the atmosphere moves
    ~1 hPa (1 cm of water) per hour. One constant is therefore the model, not a random walk.
    With ``estimate`` the DepthPrior sigma should be the white noise alone (the offset is no
    longer folded into it). prior_m, sigma_m: prior on the offset (m); sigma_m null (the
    default): the sensor's total error / 3 from the recording's specification (robot.yaml
    ``sensors.depth``: total_error_fs_pct of full_scale_m, a 3-sigma bound; the default sensor:
    0.08 m).
    """

    estimate: bool = True
    prior_m: float = Field(0.0, ge=-100, le=100)
    sigma_m: float | None = Field(None, gt=0, le=100)


class WheelScaleConfig(StrictModel):
    """The wheel odometry's scale (creep) as a state: wheels read (1 + s) x the true motion.

    Creep is a bias, not white noise: rubber wheels on steel micro-slip, so the encoders
    over-read the distance and the turn alike by a few % (thesis Table 7-3: 4.8-8.0 %; the
    simulator, ``world.creep``: 6 +- 1 % per wheel and mission plus a 1 % Gauss-Markov walk with
    a 20 s correlation time). With ``estimate`` each wheel factor k-1 -> k un-scales its
    increment by (1 + s); s is one constant per mission by default, or with a random walk one
    s_k per keyframe that has wheel odometry, consecutive ones linked by the walk. Without
    wheel odometry no state is made.

    prior_mean, prior_sigma: prior on the first s (fraction, 0.06 = 6 % over-read). Default
    uncalibrated: mean 0 and a sigma that covers the thesis's 4.8-8 % within 1 sigma; a
    calibrated robot would set its measured creep and ~0.01. random_walk_sigma_per_sqrt_s: the
    walk of s (1/sqrt(s)); a Gauss-Markov walk of sd q and correlation time tau moves like a
    random walk of q sqrt(2 / tau) over times below tau: 1 % and 20 s give 0.003. Default 0,
    one s per mission: with a walk the state also takes up what is not creep, a wheel slipping
    alone or spinning over a weld for a few seconds, the sonar's own along-track error, and
    hands it on to the poses (experiments/robustness: with the simulator's realism the 0.003
    walk made the fused ATE on the 56 deg turn 1.3x the sonar's alone; the creep's own slow
    walk is left to the residual floor). The state is the ratio r = 1 / (1 + s) of the true
    motion to the wheels', in which the wheel residual is linear; prior and walk are
    converted to it.
    bound, bound_sigma: |s| <= bound, a hinge on r (zero inside, linear beyond with this sigma):
    slip of all wheels looks like a scale too, and unbounded the state would explain it
    (measured: s = 1.45 over a slime patch, the wheels then never rejected); creep of a few %
    must not reach it. (A saturating reparametrisation, s = bound tanh(u / bound), made
    Gauss-Newton go round a two-cycle where the slime pushed s near the bound.)

    The pairing with the front-end: the wheel odometry's covariance carries a floor for the
    uncalibrated creep (``WheelModel.floor_frac`` and ``floor_turn_frac``, 6 % of the distance
    and of the angle turned), right for a consumer without this state. With the state the
    back-end takes over that part: it replaces ``frontend_floor_frac`` by ``residual_floor_frac``
    in each wheel factor's translation covariance, the white part the state cannot follow (the
    creep differs between the wheels, sd 1 %, and the fused speed weighs them differently as
    the steering changes), and in its yaw by ``residual_turn_floor_frac``. The turn keeps the
    front-end's 6 % by default: the yaw comes from the rear wheels' difference, so their creep
    difference (sd 1.4 %) reaches the turn magnified by the turn radius / track (x 2 on a 2 m
    radius) and the turn is over-read by another fraction than the distance; a 1 % residual
    there let the turns pull s off the distance's creep (experiments/robustness). The
    subtraction uses the chord and the net turn of the increment, never more than the
    front-end added (distance >= chord, angle turned >= net turn).
    """

    estimate: bool = True
    prior_mean: float = Field(0.0, ge=-0.5, le=0.5)
    prior_sigma: float = Field(0.08, gt=0, le=1)
    random_walk_sigma_per_sqrt_s: float = Field(0.0, ge=0, le=1)
    frontend_floor_frac: float = Field(0.06, ge=0, le=1)
    residual_floor_frac: float = Field(0.01, ge=0, le=1)
    residual_turn_floor_frac: float = Field(0.06, ge=0, le=1)
    bound: float = Field(0.2, gt=0, lt=1)
    bound_sigma: float = Field(0.002, gt=0, le=1)

    @model_validator(mode="after")
    def _consistent(self) -> WheelScaleConfig:
        for name in ("residual_floor_frac", "residual_turn_floor_frac"):
            if getattr(self, name) > self.frontend_floor_frac:
                raise ValueError(f"{name} must not exceed frontend_floor_frac")
        if abs(self.prior_mean) >= 0.9 * self.bound:
            raise ValueError("prior_mean must lie well inside +-bound")
        return self


class BackendConfigBase(StrictModel):
    """What every back-end's config has (a plug-in's too): its registry ``name`` (a Literal,
    the discriminator of the experiment's ``backend`` union) and the keyframe policy that picks
    keyframes among the sonar frames when the sonar odometry does not (the back-ends of one
    experiment share it)."""

    name: str
    keyframes: KeyframePolicy = KeyframePolicy()

    def named_sources(self) -> dict[str, list[str]]:
        """Fields that name sources (field -> the names), checked against the registered
        front-ends at start-up: a misspelt name would otherwise match nothing, silently."""
        return {}


class Isam2Config(BackendConfigBase):
    """GTSAM iSAM2 (or, with ``batch: true``, Levenberg-Marquardt over the same factors)."""

    name: Literal["isam2"] = "isam2"
    # Relinearise a variable when its accumulated update exceeds this: m for translations,
    # landmarks and the depth offset, a fraction for the wheel scale (1e-3: 1 mm per m);
    # relinearize_threshold_rad for pose rotations (null = the same number). Until then its
    # factors keep their Jacobians. The robot moves ~0.2 m per keyframe and the goal is cm:
    # 1 mm / 0.2 mrad keep iSAM2 within ~2 mm of batch LM on the hull mission at ~2/3 of the
    # cost of 1e-4 everywhere (benchmarks/backend/README.md).
    relinearize_threshold: float = Field(1e-3, gt=0, le=10)
    relinearize_threshold_rad: float | None = Field(2e-4, gt=0, le=10)
    relinearize_skip: int = Field(1, ge=1, le=1000)
    # Check only the variables the new factors reach (GTSAM's enablePartialRelinearizationCheck).
    partial_relinearization_check: bool = False
    # iSAM2 update() calls per keyframe (the extra ones add nothing, they iterate: robust
    # kernels re-weight and the newest pose converges instead of taking one Gauss-Newton step;
    # with 1 the newest pose is ~8 mm off batch LM instead of ~4 mm).
    updates_per_keyframe: int = Field(2, ge=1, le=20)
    factorization: Literal["CHOLESKY", "QR"] = "CHOLESKY"
    batch: bool = False  # reference mode: LM over all factors at every estimate()
    robust: RobustConfig = RobustConfig()  # for the odometry sources listed below
    robust_sources: list[str] = ["wheels"]
    loop_closure_robust: RobustConfig = RobustConfig(kernel="cauchy", threshold=2.5)
    landmark_robust: RobustConfig = RobustConfig(kernel="huber", threshold=1.345)
    # A weak prior on a new landmark at its first sighting (one bearing-range leaves its
    # elevation free); sigma in m.
    landmark_prior_sigma_m: float = Field(5.0, gt=0, le=1000)
    # Keyframes with no usable pose constraint are kept by a weak prior at their predicted pose
    # (sigmas: rotation rad, translation m), and a warning names them.
    fallback_sigma_rad: float = Field(0.5, gt=0, le=10)
    fallback_sigma_m: float = Field(5.0, gt=0, le=1000)
    imu: ImuFactorConfig = ImuFactorConfig()
    depth_bias: DepthBiasConfig = DepthBiasConfig()
    wheel_scale: WheelScaleConfig = WheelScaleConfig()  # for the "wheels" odometry


class OdometryOnlyConfig(BackendConfigBase):
    """Chain the Odometry constraints of one source from the first pose prior."""

    name: Literal["odometry_only"] = "odometry_only"
    source: str = "wheels"


class DeadReckoningConfig(BackendConfigBase):
    """The current system (thesis eq. 7-1): min of the three wheel speeds, gyro heading.

    Consumes the Odometry constraints of source "dead_reckoning" that
    ``hullslam.frontend.wheel_odometry.dead_reckoning_odometry`` makes.
    """

    name: Literal["dead_reckoning"] = "dead_reckoning"


class FilterImuConfig(StrictModel):
    """How the particle filter uses an ImuSegment: the gyro's relative rotation joins the
    proposal (its yaw about body z), the accelerometer's gravity direction weighs the
    particles (it fixes the heading on a vertical side and the girth on a bilge; only with the
    hull, whose ship frame has z up). Noise null: the recording's sensor specification, as for
    ``ImuFactorConfig``; gravity_sigma_deg and max_dynamic_mps2 as there."""

    gyro_noise_deg_s_rthz: float | None = Field(None, ge=0, le=10)
    gyro_bias_deg_h: float | None = Field(None, ge=0, le=3600)
    gravity: bool = True
    gravity_sigma_deg: float = Field(0.5, gt=0, le=30)
    max_dynamic_mps2: float = Field(0.3, gt=0, le=10)


class RelocaliseConfig(StrictModel):
    """The particle filter noticing it is lost (a kidnapped robot) and finding itself again on
    the a-priori map, after augmented MCL (Thrun et al., Probabilistic Robotics 8.3.5).

    Each keyframe's sightings (the landmark observations a stage adds, as the ``objects``
    source does) give the share of the cloud's weight that matched them to a landmark (within
    the association or landmark gate; the mean over the sightings; clutter matches nothing
    wherever the cloud is, a sighting of the map matches nothing where it is not); a fast and a
    slow exponential average of it (``alpha_fast``, ``alpha_slow`` per keyframe with
    sightings) are compared from the ``warmup`` th such keyframe on, and when the fast one
    falls below ``ratio`` x the slow one the sightings no longer fit where the cloud is
    (augmented MCL's w_fast / w_slow, with this share as the likelihood: the filter's
    likelihood of an unmatched sighting is a constant floor, which barely moves an average
    of the likelihoods): at the next keyframe ``share`` of the particles (drawn with the
    context's generator) are re-spread by sensor resetting: each moved to where one of the
    lost keyframe's sightings (drawn) falls on one of the map's objects (drawn), its heading
    kept (the gyro and gravity hold it through a lift), its map landmarks reset to the map,
    its weight the mean; the next sightings tell the right pairs from the wrong. The slow
    average is held while the cloud is lost; a warning names the keyframe where that starts
    and where the sightings match again.
    """

    enabled: bool = False
    # Set on experiments/relocalisation's fit runs (seed 1): a real but unmapped feature (a
    # weld crossing the detector takes for a hole) seen over 4-8 keyframes with sightings
    # must not look lost; a kidnap is noticed after ~18 (2-3 m at 0.25 m/s and 2 Hz).
    alpha_fast: float = Field(0.1, gt=0, le=1)
    alpha_slow: float = Field(0.01, gt=0, le=1)
    ratio: float = Field(0.2, gt=0, lt=1)
    warmup: int = Field(20, ge=1, le=10_000)
    share: float = Field(0.3, gt=0, le=1)


class ParticleFilterConfig(BackendConfigBase):
    """Rao-Blackwellised particle filter (FastSLAM) on the hull chart; see
    ``hullslam.backend.particle_filter`` for the model.

    particles: N. proposal: "fastslam2" samples each pose from the motion model conditioned on
    that keyframe's depth, gravity and landmark observations (linearised per particle);
    "fastslam1" from the motion model alone, the measurements only weigh. resample_ess_frac:
    resample (systematic) when the effective sample size falls below this fraction of N.
    robust_sources, odometry_gate_chi2_pct: an odometry of a robust source whose increment
    disagrees with the other sources' beyond this chi-square quantile (%) is left out of that
    keyframe's proposal (counted in the diagnostics), the filter's counterpart of iSAM2's robust
    kernel on the wheels (names of registered sources, checked at start-up). data_association:
    "known" uses the observations' landmark ids;
    "maximum_likelihood" ignores them, each particle picks its most likely landmark (its own
    and the a-priori map's) or makes a new one when none lies within ``association_gate_chi2_pct``
    (%). new_landmarks: false matches only the a-priori map (relocalisation) and holds its
    objects where the map puts them (localisation: the map's sigma is in each sighting's
    innovation; updated from the particles' own sightings, the map was dragged along by the
    cloud, 0.2 m of drift in 20 m on experiments/relocalisation's fit seed); an observation
    that matches none is clutter, uniform over ``clutter_extent_rad_m`` of bearing x range
    (the sonar's field: its fov in rad times its range span in m; the default 130 deg x 6.6 m,
    the BlueView's fan out to the detector's 7 m), so a particle that explains a sighting by
    the map outweighs one that cannot by the ratio of the two densities (the likelihood of a
    match at the association gate, the floor of mapping filters, left a hole sighting's match
    only ~1.3 nats above no match: the cloud took ~10 m to narrow). use_map: the point objects
    of the a-priori map (at most ``map_max_size_m`` long and wide) are landmarks from the
    start, at their chart position with ``map_sigma_m`` per axis. landmark_gate_chi2_pct: a
    known-association observation beyond it is an outlier for that particle: weighed at the
    gate, not used. loop_closure_cauchy: the Cauchy kernel's threshold (sigmas) of a loop
    closure's weight. fallback_sigma_*: a keyframe without usable odometry spreads the cloud
    by these (and a warning names it).
    relocalise: noticing a kidnapping and re-spreading particles over the map
    (``RelocaliseConfig``; off by default).
    """

    name: Literal["particle_filter"] = "particle_filter"
    particles: int = Field(500, ge=1, le=1_000_000)
    proposal: Literal["fastslam2", "fastslam1"] = "fastslam2"
    resample_ess_frac: float = Field(0.5, gt=0, le=1)
    robust_sources: list[str] = ["wheels"]
    odometry_gate_chi2_pct: float = Field(99.9, gt=0, lt=100)
    data_association: Literal["known", "maximum_likelihood"] = "known"
    association_gate_chi2_pct: float = Field(99.0, gt=0, lt=100)
    new_landmarks: bool = True
    clutter_extent_rad_m: float = Field(15.0, gt=0, le=1e4)
    use_map: bool = True
    map_max_size_m: float = Field(2.0, gt=0, le=100)
    map_sigma_m: float = Field(0.05, gt=0, le=100)
    landmark_gate_chi2_pct: float = Field(99.99, gt=0, lt=100)
    loop_closure_cauchy: float = Field(2.5, gt=0, le=100)
    fallback_sigma_rad: float = Field(0.5, gt=0, le=10)
    fallback_sigma_m: float = Field(5.0, gt=0, le=1000)
    imu: FilterImuConfig = FilterImuConfig()
    depth_bias: DepthBiasConfig = DepthBiasConfig()
    wheel_scale: WheelScaleConfig = WheelScaleConfig()  # per particle, for the "wheels"
    relocalise: RelocaliseConfig = RelocaliseConfig()

    def named_sources(self) -> dict[str, list[str]]:
        return {"robust_sources": list(self.robust_sources)}
