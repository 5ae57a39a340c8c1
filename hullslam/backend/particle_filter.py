"""Rao-Blackwellised particle filter (FastSLAM 2.0, 1.0 as an option) on the hull chart.

Numpy only (no gtsam): the same constraint stream as iSAM2, an interchangeable back-end.

State. Particle n holds a pose on the surface, the chart state x_n = (s, g, psi) (see
``backend.chart``: the ship hull when known, else the plane of the first pose prior), its
path (every keyframe's state, kept as an ancestry tree: each keyframe stores the particles'
states and, when it resampled, which particle each survivor came from), and Gaussians it
conditions on that path (Rao-Blackwellised): one 2-D EKF per landmark, the landmark's chart
point (s, g) on the surface (hull objects lie on the hull, and one sonar bearing-range leaves
the elevation free, so a 3-D point would be unobservable off the surface), and a scalar
Kalman filter of the depth sensor's mission offset. Three degrees of freedom because a
magnetic crawler cannot leave the hull: the hull surface is a constraint on the state, exact
by construction, and HullSurfacePrior is used as that constraint (its sigmas are the
out-of-surface part of ``marginal_covariance``). A mean of chart states is a point on the hull
(the developable chart is an isometry), which a mean of 3-D poses is not.

Proposal: the fused odometry. Every Odometry k-1 -> k (sonar, wheels, ...) and the gyro's
relative rotation (ImuSegment) measure the same increment, and a relative measurement's
likelihood depends only on the increment, not on where the particle was: sampling the
increment from the product of all of them (an information-weighted mean of their planar
(x, y, yaw) parts) is the optimal proposal for them and leaves their weights equal, where
drawing from one source and weighing by the others would only add weight variance (and
collapse the effective sample size whenever the sonar is sharper than the wheels). An odometry
of a ``robust_sources`` source (the wheels, which slip) that disagrees with the rest beyond a
chi-square gate is left out of that keyframe (counted in ``odometry_rejected``), as iSAM2's
robust kernel would all but ignore it. Increments are composed in 3-D and projected back onto
the surface, so the bilge's curvature is exact.

Measurements of the new keyframe (its DepthPrior, the ImuSegment's gravity direction, its
LandmarkObservations) are linearised per particle at the predicted pose: with "fastslam2"
they condition the proposal (a Gaussian per particle, sampled once) and weigh by their
predictive likelihood; with "fastslam1" the pose is drawn from the motion alone and they weigh
at the sampled pose (so is the first keyframe's under either: drawn from the start prior, so a
coarse start keeps all its hypotheses for the map to choose among: relocalisation). After
sampling, each particle's landmark EKFs and offset filter update at its pose. Gravity is used
only with the hull (its ship frame has z up). Loop closures, an
Odometry from an older keyframe and pose priors after the first weigh the particles through
their ancestors' poses (loop closures with a Cauchy kernel); ``extend`` does the same for
constraints that a stage finds later. A-priori map objects (the context's, and those a
LandmarkPrior gives) are landmarks from the start, so a map match is a landmark observation of
a known landmark. Every constraint type is used
(``supports`` lists them all); anything else is refused with HullSlamError.

Resampling: systematic, when the effective sample size 1 / sum w^2 falls below
``resample_ess_frac`` N. Randomness: only the context's generator (same seed, same bits).

Outputs. ``estimate()`` is the weighted mean of the current particles' paths (the posterior
mean the filter holds of the whole trajectory: the path of the surviving lineage far back,
a mean near the present); ``best_estimate()`` is the path of the particle whose accumulated
likelihood is highest (its weight had it never been resampled). ``marginal_covariance(k)``
is the covariance of the same paths at k plus the mean covariance the samples at k were
drawn from (so a collapsed cloud still has the spread of one proposal). ``diagnostics()``
per keyframe: the effective sample size before resampling, whether it resampled, the cloud's
spread, rejected odometry and landmark outliers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.stats import chi2

from hullslam import HullSlamError
from hullslam.backend.base import (
    BackendContext,
    BackendWarning,
    Diagnostics,
    Estimate,
    FilteredPoses,
    SourceUse,
    describe,
    invalid_reason,
)
from hullslam.backend.chart import HullChart, PlaneChart, sonar_bearing_range
from hullslam.backend.imu import PreintegratedRotation, preintegrate_rotation
from hullslam.backend.wheels import white_wheel_cov
from hullslam.config.backend import ParticleFilterConfig
from hullslam.config.schema import SensorsConfig
from hullslam.constraints import (
    Constraint,
    DepthPrior,
    HullSurfacePrior,
    ImuSegment,
    Keyframe,
    LandmarkObservation,
    LandmarkPrior,
    LoopClosure,
    Odometry,
    PosePrior,
)
from hullslam.geometry.se3 import PLANAR, inverse, planar, skew, wrap_angle
from hullslam.hull.objects import HullObject
from hullslam.types import Metric

WHEEL_SOURCE = "wheels"  # the odometry whose creep is a state (wheel_scale)
LOG_2PI = math.log(2.0 * math.pi)
# Out of the surface (roll rad, pitch rad, height m), 1 sigma, for marginal_covariance when no
# HullSurfacePrior says otherwise: the hull-surface prior's defaults (SourcesConfig).
OUT_OF_SURFACE_SIGMAS = (math.radians(0.5), math.radians(0.5), 0.005)


@dataclass
class _Level:
    """One keyframe of the particle history.

    x: (N, 3) the particles' states at this keyframe before it resampled; steps: its
    resamplings in order (``add``, then any ``extend``), each (N,): after it, particle n is
    the one that was step[n] before it; kernel: (3, 3) the weighted mean chart covariance the
    states were drawn from.
    """

    key: int
    t_s: float
    x: np.ndarray
    kernel: np.ndarray
    steps: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class Association:
    """Which landmark each particle gave one observation: the keyframe, the id the
    observation carried, and the slot per particle (N,) (-1: none), in the particles' order
    after ``steps`` resamplings of history level ``level``."""

    key: int
    given_id: str
    level: int
    steps: int
    slot: np.ndarray


@dataclass
class _Block:
    """A measurement linearised at x_lin, per particle: residual r = z - h(x_lin) (N, m),
    d h / d x (N, m, 3), the covariance of z given the pose (N, m, m) (noise plus the
    Rao-Blackwellised state's), and which particles use it (None: all); the others add
    ``floor`` to their log weight instead."""

    r: np.ndarray
    H: np.ndarray
    S: np.ndarray
    use: np.ndarray | None = None
    floor: np.ndarray | float = 0.0
    gate: float | None = None  # d^2 beyond it for every particle: an outlier, not used


@dataclass(frozen=True)
class _Motion:
    """A keyframe's fused odometry: from keyframe ``base``, the increment per particle T
    (N, 4, 4) (None: no usable odometry), its planar covariance (3, 3) of (x, y, yaw) in the
    body at the base, the constraints it used (ids), how many it rejected, and the log weight
    of the sources' agreement (N,)."""

    base: int
    T: np.ndarray | None
    cov3: np.ndarray
    used: set[int]
    rejected: int
    logw: np.ndarray


@dataclass
class _Stats:
    ess: list[float] = field(default_factory=list)
    resampled: list[float] = field(default_factory=list)
    mean: list[np.ndarray] = field(default_factory=list)  # (3,) the cloud's chart mean
    cov: list[np.ndarray] = field(default_factory=list)  # (3, 3) and its covariance
    odometry_rejected: list[float] = field(default_factory=list)
    landmark_outliers: list[float] = field(default_factory=list)
    sightings_matched: list[float] = field(default_factory=list)  # weight share; nan: none
    respread: list[float] = field(default_factory=list)  # particles re-spread over the map


@dataclass
class _Watch:
    """The relocalisation monitor (``RelocaliseConfig``): the fast and slow averages of the
    share of the weight that matched the sightings to landmarks, how many keyframes with
    sightings it has seen, whether the cloud is lost and whether to re-spread particles at the
    next keyframe (from the lost keyframe's sightings)."""

    fast: float | None = None
    slow: float | None = None
    seen: int = 0
    lost: bool = False
    pending: bool = False
    sightings: list[LandmarkObservation] = field(default_factory=list)  # the lost keyframe's


def systematic_resample(w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices (N,) of a systematic resampling of normalised weights w (N,): one uniform draw."""
    n = len(w)
    u = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(np.cumsum(w), u), n - 1)


def planar_delta(T_ref: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(x, y, yaw) of T_ref^-1 T for poses (..., 4, 4): the planar part of T in GTSAM's
    tangent at T_ref to first order (the yaw of the rotation: its rotation vector's z for
    the small roll and pitch of motion on a surface)."""
    D = inverse(T_ref) @ T
    return np.stack([D[..., 0, 3], D[..., 1, 3], np.arctan2(D[..., 1, 0], D[..., 0, 0])],
                    axis=-1)


def fuse(deltas: Sequence[np.ndarray], infos: Sequence[np.ndarray]
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Information-weighted mean (..., 3) of planar increments (..., 3) (per particle or
    shared) with information (3, 3) each (may be singular), the total information and the
    residual cost sum (d - mean)^T I (d - mean) (...)."""
    info = np.sum(infos, axis=0)
    mean = sum(d @ a for d, a in zip(deltas, infos, strict=True)) @ np.linalg.pinv(info)
    cost = sum(np.einsum("...i,ij,...j->...", d - mean, a, d - mean)
               for d, a in zip(deltas, infos, strict=True))
    return mean, info, np.asarray(cost)


def _chol_solve(C: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For SPD C (N, m, m) and r (N, m): C^-1 (N, m, m), r^T C^-1 r (N,), log det C (N,).
    Closed forms for m = 1, 2 (most measurements): numpy's batched linalg costs more per
    call than the arithmetic of a 2 x 2."""
    m = C.shape[-1]
    if m == 1:
        Cinv = 1.0 / C
        return Cinv, r[:, 0] ** 2 * Cinv[:, 0, 0], np.log(C[:, 0, 0])
    if m == 2:
        a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
        det = a * d - b * b
        Cinv = np.stack([np.stack([d, -b], -1), np.stack([-b, a], -1)], -2) / det[:, None, None]
        return Cinv, np.einsum("ni,nij,nj->n", r, Cinv, r), np.log(det)
    Cinv = np.linalg.inv(C)
    return Cinv, np.einsum("ni,nij,nj->n", r, Cinv, r), np.linalg.slogdet(C)[1]


def assimilate(blocks: Sequence[_Block], x_lin: np.ndarray, mu: np.ndarray, Sigma: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    """Condition per-particle pose Gaussians N(mu, Sigma) (N, 3), (N, 3, 3) on linearised
    measurements, one after another (Kalman updates); return the posterior, the log
    predictive likelihood of the measurements (N,) and, per block, which particles use it
    (N,): none when it is beyond its gate for every particle (an outlier). With Sigma = 0
    (a sampled pose) this is the likelihood at x_lin.

    The gate is on the best particle, not each: at a loop closure after drift most particles'
    innovations are large, and exactly those must lose weight. (Measured on Victoria Park's
    first 2000 poses: a per-particle robust likelihood, N + a constant outlier density, left
    the mean 2-3x further from the batch optimum.)
    """
    logw = np.zeros(len(mu))
    inliers = []
    mu, Sigma = mu.copy(), Sigma.copy()
    for b in blocks:
        m = b.r.shape[1]
        dx = mu - x_lin
        dx[:, 2] = wrap_angle(dx[:, 2])
        innov = b.r - np.einsum("nij,nj->ni", b.H, dx)
        SHt = Sigma @ np.swapaxes(b.H, -1, -2)
        C = b.H @ SHt + b.S
        Cinv, d2, logdet = _chol_solve(C, innov)
        ll = -0.5 * (d2 + logdet + m * LOG_2PI)
        use = np.ones(len(mu), dtype=bool) if b.use is None else b.use
        if b.gate is not None and np.any(use) and float(np.min(d2[use])) > b.gate:
            inliers.append(np.zeros(len(mu), dtype=bool))
            continue
        logw += np.where(use, ll, b.floor)
        inliers.append(use)
        K = SHt @ Cinv * use[:, None, None]
        mu += np.einsum("nij,nj->ni", K, innov)
        Sigma -= K @ C @ np.swapaxes(K, -1, -2)
        Sigma = 0.5 * (Sigma + np.swapaxes(Sigma, -1, -2))
    return mu, Sigma, logw, inliers


def _logsumexp(a: np.ndarray) -> float:
    top = float(np.max(a))
    return top + math.log(float(np.sum(np.exp(a - top))))


class ParticleFilter:
    """FastSLAM on the hull chart behind the Backend protocol (see the module docstring)."""

    name: ClassVar[str] = "particle_filter"
    supports: ClassVar[frozenset[type]] = frozenset({
        PosePrior, Odometry, DepthPrior, HullSurfacePrior, ImuSegment, LandmarkObservation,
        LandmarkPrior, LoopClosure})
    Config: ClassVar[type] = ParticleFilterConfig

    def __init__(self, config: ParticleFilterConfig | None = None,
                 context: BackendContext | None = None) -> None:
        context = context or BackendContext()
        self.config = resolved_config(config or ParticleFilterConfig(), context.sensors)
        cfg = self.config
        self.n = cfg.particles
        self.rng = context.rng
        self.hull = context.hull
        self.chart: HullChart | PlaneChart | None = (HullChart(context.hull)
                                                     if context.hull is not None else None)
        self.bTs = np.asarray(context.bTs, dtype=float)
        self._objects = tuple(o for o in context.objects
                              if cfg.use_map and max(o.length_m, o.width_m) <= cfg.map_max_size_m)
        self._map_sg = np.array([(o.s_m, o.g_m) for o in self._objects]).reshape(-1, 2)
        if not cfg.new_landmarks and not self._objects:
            raise HullSlamError(
                "backend.new_landmarks: false matches landmark observations only to the "
                f"a-priori map, and there is none ({len(context.objects)} objects in the map, "
                f"use_map {cfg.use_map}, map_max_size_m {cfg.map_max_size_m}): every "
                "observation would be dropped")
        if cfg.relocalise.enabled and not self._objects:
            raise HullSlamError(
                "backend.relocalise: re-spreads particles over the a-priori map, and there is "
                f"none ({len(context.objects)} objects in the map, use_map {cfg.use_map}, "
                f"map_max_size_m {cfg.map_max_size_m})")
        self._watch = _Watch()
        self._odo_gate = {d: float(chi2.ppf(cfg.odometry_gate_chi2_pct / 100.0, d))
                          for d in (1, 2, 3)}
        self._lm_gate = float(chi2.ppf(cfg.landmark_gate_chi2_pct / 100.0, 2))
        self._assoc_gate = float(chi2.ppf(cfg.association_gate_chi2_pct / 100.0, 2))
        self._levels: list[_Level] = []
        self._level_of: dict[int, int] = {}
        self._warnings: list[BackendWarning] = []
        self._stats = _Stats()
        self.x = np.zeros((self.n, 3))
        self.logw = np.full(self.n, -math.log(self.n))
        self.path_loglik = np.zeros(self.n)
        self.resample_count = 0
        # Landmarks: global index j < n_landmarks for known ids (and the map's); with maximum-
        # likelihood association each particle's own landmarks follow, lm_count[n] in all.
        self.lm_ids: list[str] = []
        self._lm_index: dict[str, int] = {}
        self.lm_mu = np.zeros((self.n, 0, 2))
        self.lm_P = np.zeros((self.n, 0, 2, 2))
        self.lm_count = np.zeros(self.n, dtype=int)
        self._associations: list[Association] = []
        self._depth_seen = False
        self.bias_mu = np.full(self.n, cfg.depth_bias.prior_m)
        self.bias_P = np.full(self.n, cfg.depth_bias.sigma_m ** 2 if cfg.depth_bias.estimate
                              else 0.0)
        self.wheel_s = np.full(self.n, cfg.wheel_scale.prior_mean)  # creep (over-read)
        self._wheel_t: float | None = None  # time of the latest creep step
        self.surface_sigmas = OUT_OF_SURFACE_SIGMAS
        self._cache: dict[str, Estimate] = {}  # estimate(), best_estimate() until the next step
        self._preintegrated: dict[int, object] = {}  # the current step's ImuSegments

    @classmethod
    def create(cls, config: ParticleFilterConfig, context: BackendContext) -> ParticleFilter:
        return cls(config, context)

    @classmethod
    def source_use(cls, config: ParticleFilterConfig) -> SourceUse:
        return SourceUse()  # every source whose constraints it supports (all of them)

    # --- Backend protocol --------------------------------------------------------------------
    @property
    def warnings(self) -> list[BackendWarning]:
        return list(self._warnings)

    def add(self, keyframe: Keyframe, constraints: Sequence[Constraint]) -> None:
        k = keyframe.key
        if self._levels and k <= self._levels[-1].key:
            raise HullSlamError(f"backend: keyframe {k} after {self._levels[-1].key}; keys "
                                "must increase")
        usable = self._usable(k, constraints, adding=True)
        self._cache.clear()
        self._preintegrated.clear()
        priors = [c for c in usable if isinstance(c, PosePrior) and c.key == k]
        odometry = [c for c in usable if isinstance(c, Odometry) and c.key2 == k]
        imu = [c for c in usable if isinstance(c, ImuSegment) and c.key2 == k]
        for c in usable:
            if isinstance(c, HullSurfacePrior):
                self.surface_sigmas = (c.sigma_tilt_rad, c.sigma_tilt_rad, c.sigma_height_m)
        rejected, respread = 0, 0
        in_motion: set[int] = set()  # ids of the constraints the proposal's motion used
        logw_motion = np.zeros(self.n)
        if not self._levels:
            x_hat, Sigma = self._start(k, priors[0] if priors else None)
            in_motion |= {id(c) for c in priors[:1]}
        else:
            motion = self._motion(keyframe.t_s, odometry, imu)
            in_motion, rejected, logw_motion = motion.used, motion.rejected, motion.logw
            if motion.T is None:
                self._warn(k, "keyframe", "no usable odometry from a known keyframe; the cloud "
                           "is spread by backend.fallback_sigma_m / _rad around its last poses")
                x_hat = self.x.copy()
                Sigma = np.broadcast_to(np.diag([self.config.fallback_sigma_m ** 2] * 2
                                                + [self.config.fallback_sigma_rad ** 2]),
                                        (self.n, 3, 3)).copy()
            else:
                x_base = self._states_at(motion.base)
                if self._watch.pending and self._watch.sightings[0].key == motion.base:
                    respread = self._respread(x_base)
                x_hat, Sigma = self._predict(x_base, motion.T, motion.cov3)
        for c in usable:
            if isinstance(c, LandmarkPrior):
                self._landmark_prior(k, c)
        # Measurements of keyframe k itself (usable ones all involve k): into the proposal
        # (fastslam2) or weights; relative ones the motion did not use: weights.
        absolute = (DepthPrior, LandmarkObservation, PosePrior)
        measurements = [c for c in usable if isinstance(c, absolute) and id(c) not in in_motion]
        relative = [c for c in usable if isinstance(c, Odometry | LoopClosure | ImuSegment)
                    and id(c) not in in_motion]
        x, kernel, logw, outliers = self._propagate(k, x_hat, Sigma, measurements, imu)
        self.x = x
        self._levels.append(_Level(k, keyframe.t_s, x.copy(), kernel))
        self._level_of[k] = len(self._levels) - 1
        logw = logw + logw_motion + self._weigh_relative(relative)
        self._stats.odometry_rejected.append(float(rejected))
        self._stats.landmark_outliers.append(float(outliers))
        self._stats.sightings_matched.append(math.nan)
        self._stats.respread.append(float(respread))
        self._reweigh(logw, new_level=True)

    def extend(self, constraints: Sequence[Constraint]) -> None:
        if not self._levels:
            raise HullSlamError("backend: extend() before the first keyframe")
        k = self._levels[-1].key
        usable = self._usable(None, constraints, adding=False)
        self._cache.clear()
        logw = np.zeros(self.n)
        matched = []  # per sighting, the share of the weight that matched it to a landmark
        relative = []
        for c in usable:
            if isinstance(c, LoopClosure | Odometry | PosePrior):
                relative.append(c)
            elif isinstance(c, LandmarkObservation | DepthPrior):
                x = self._states_at(c.key)
                inc, (used,) = self._update_at(c.key, x, [c])
                if isinstance(c, LandmarkObservation):
                    matched.append(float(np.exp(self.logw) @ used))
                logw += inc
            elif isinstance(c, LandmarkPrior):
                self._landmark_prior(k, c)
            else:
                self._warn(k, describe(c), "only relative constraints, pose priors, depth and "
                           "landmark observations can be added to existing keyframes; skipped")
        logw += self._weigh_relative(relative)
        if matched:
            self._watch_sightings(k, float(np.mean(matched)),
                                  [c for c in usable if isinstance(c, LandmarkObservation)])
        self._reweigh(logw, new_level=False)

    def estimate(self) -> Estimate:
        if "mean" not in self._cache:
            paths = self._paths()
            w = np.exp(self.logw)
            x = np.stack([_mean_state(p, w) for p in paths]) if paths else np.zeros((0, 3))
            self._cache["mean"] = self._as_estimate(x, self._landmark_means(False),
                                                    self.landmark_covariances(False))
        return self._cache["mean"]

    def best_estimate(self) -> Estimate:
        """The path and map of the particle with the highest accumulated likelihood (ties:
        the lowest index)."""
        if "best" not in self._cache:
            n = int(np.argmax(self.path_loglik))
            paths = self._paths()
            x = np.stack([p[n] for p in paths]) if paths else np.zeros((0, 3))
            self._cache["best"] = self._as_estimate(x, self._landmark_means(True),
                                                    self.landmark_covariances(True))
        return self._cache["best"]

    def pose(self, key: int) -> np.ndarray:
        if key not in self._level_of:
            raise HullSlamError(f"backend: no keyframe {key}")
        return _poses(self._require_chart(), _mean_state(self._states_at(key), np.exp(self.logw)))

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        j = self._landmark_slots(False).get(landmark_id) if self._levels else None
        return None if j is None else self._landmark_mean(j, self._landmark_weights(False))

    def marginal_covariance(self, key: int) -> np.ndarray:
        if key not in self._level_of:
            raise HullSlamError(f"backend: no keyframe {key}")
        level = self._levels[self._level_of[key]]
        x = self._states_at(key)
        w = np.exp(self.logw)
        mean = _mean_state(x, w)
        return self._pose_cov(mean, _cloud_cov(x, w, mean) + level.kernel)

    def diagnostics(self) -> Diagnostics:
        """Per keyframe: the effective sample size before resampling, whether it resampled,
        the cloud's spread in the chart (1 sigma), the odometry left out and the landmark
        outliers; ``estimates["best"]`` is ``best_estimate()``; ``filtered`` the weighted mean
        pose of the cloud when each keyframe was added and the cloud's covariance then (that
        of ``pose_covariance``, the one a gate would use); ``associations`` (with its own data
        association) those of ``associations()``."""
        s = self._stats
        cov3 = np.array(s.cov).reshape(-1, 3, 3)
        sigma = np.sqrt(np.diagonal(cov3, axis1=1, axis2=2))
        per_keyframe = {"ess": np.array(s.ess), "resampled": np.array(s.resampled),
                        "sigma_s_m": sigma[:, 0], "sigma_g_m": sigma[:, 1],
                        "sigma_heading_deg": np.rad2deg(sigma[:, 2]),
                        "odometry_rejected": np.array(s.odometry_rejected),
                        "landmark_outliers": np.array(s.landmark_outliers)}
        if not np.all(np.isnan(s.sightings_matched)):
            per_keyframe["sightings_matched"] = np.array(s.sightings_matched)
        if self.config.relocalise.enabled:
            per_keyframe["respread"] = np.array(s.respread)
        ess = np.array(s.ess)
        metrics: dict[str, Metric] = {
            "pf_particles": Metric(self.n, ""),
            "pf_ess_mean_pct": Metric(float(100.0 * ess.mean() / self.n) if ess.size else None,
                                      "%"),
            "pf_ess_min_pct": Metric(float(100.0 * ess.min() / self.n) if ess.size else None,
                                     "%"),
            "pf_resample_count": Metric(self.resample_count, ""),
            "pf_odometry_rejected": Metric(int(sum(s.odometry_rejected)), "")}
        w = np.exp(self.logw)
        if self.config.depth_bias.estimate and self._depth_seen:
            metrics["depth_offset_est_m"] = Metric(float(w @ self.bias_mu), "m")
        if self._wheel_t is not None:  # iSAM2's name: the final creep (its mean is over time)
            metrics["wheel_scale_est_final_pct"] = Metric(100.0 * float(w @ self.wheel_s), "%")
        filtered = None
        if s.mean:
            mean = np.array(s.mean)
            filtered = FilteredPoses(_poses(self._require_chart(), mean),
                                     np.stack([self._pose_cov(m, c)
                                               for m, c in zip(mean, cov3, strict=True)]))
        own = self.config.data_association != "known"
        return Diagnostics(metrics, per_keyframe,
                           {"best": self.best_estimate()} if self._levels else {}, filtered,
                           tuple(self.associations()) if own else ())

    def pose_covariance(self) -> np.ndarray:
        """The current cloud's pose covariance (6, 6) in the body frame at its weighted mean
        (GTSAM's tangent order): the spread of the particles' newest states, the covariance a
        gate on the next measurement would use."""
        w = np.exp(self.logw)
        mean = _mean_state(self.x, w)
        return self._pose_cov(mean, _cloud_cov(self.x, w, mean))

    def _pose_cov(self, mean: np.ndarray, C: np.ndarray) -> np.ndarray:
        """A chart covariance C (3, 3) at chart state ``mean`` (3,) as a Pose3 covariance
        (6, 6), the out-of-surface sigmas added."""
        J = self._require_chart().twist_jacobian(mean)
        cov = J @ C @ J.T
        tilt_x, tilt_y, height = self.surface_sigmas
        cov[0, 0] += tilt_x ** 2
        cov[1, 1] += tilt_y ** 2
        cov[5, 5] += height ** 2
        return 0.5 * (cov + cov.T)

    # --- extras ------------------------------------------------------------------------------
    def landmark_covariances(self, best: bool = False) -> dict[str, np.ndarray]:
        """Covariance (3, 3) of each landmark of ``estimate()`` (``best``: of
        ``best_estimate()``) in the world frame: the chart covariance (the particles' spread
        plus their mean EKF covariance) through the surface's axes (rank 2: on the surface)."""
        w = self._landmark_weights(best)
        out = {}
        chart = self._require_chart()
        for lid, j in self._landmark_slots(best).items():
            have = self.lm_count > j
            wj = w * have
            wj = wj / wj.sum()
            mu = wj @ self.lm_mu[:, j]
            d = self.lm_mu[:, j] - mu
            C = np.einsum("n,ni,nj->ij", wj, d, d) + np.einsum("n,nij->ij", wj, self.lm_P[:, j])
            E = chart.point_axes(mu)
            out[lid] = E @ C @ E.T
        return out

    def associations(self) -> list[tuple[int, str, str | None]]:
        """For every landmark observation so far: its keyframe, the id it carried and the
        landmark the best particle gave it (an id of ``best_estimate().landmarks``; None:
        none, an outlier or, matching only the map, no map object)."""
        n = np.array([int(np.argmax(self.path_loglik))])
        names = {j: lid for lid, j in self._landmark_slots(True).items()}
        out = []
        for a in self._associations:
            j = int(a.slot[self._index_at(a.level, a.steps, n)[0]])
            out.append((a.key, a.given_id, names.get(j) if j >= 0 else None))
        return out

    # --- internals: constraints --------------------------------------------------------------
    def _usable(self, k: int | None, constraints: Sequence[Constraint], adding: bool
                ) -> list[Constraint]:
        """Valid constraints among known keyframes (k: the one being added); the others are
        warned about. Unknown constraint types are refused."""
        out = []
        for c in constraints:
            if not isinstance(c, tuple(self.supports)):
                raise HullSlamError(f"backend: '{self.name}' does not use {describe(c)}")
            keys = [getattr(c, a) for a in ("key1", "key2", "key") if hasattr(c, a)]
            missing = [key for key in keys if key != k and key not in self._level_of]
            problem = invalid_reason(c)
            if not problem and missing:
                problem = f"refers to unknown keyframe(s) {missing}"
            elif not problem and isinstance(c, Odometry | LoopClosure | ImuSegment) and \
                    c.key1 == c.key2:
                problem = "relative constraint from a keyframe to itself"
            elif not problem and adding and keys and k not in keys:
                problem = f"does not involve the keyframe being added ({k})"
            if problem:
                self._warn(k if k is not None else self._levels[-1].key, describe(c),
                           f"{problem}; constraint skipped")
            else:
                out.append(c)
        return out

    def _start(self, k: int, prior: PosePrior | None) -> tuple[np.ndarray, np.ndarray]:
        """The first keyframe's predicted states and covariance (N, 3), (N, 3, 3)."""
        wTb = np.eye(4) if prior is None else np.asarray(prior.wTb, dtype=float)
        if self.chart is None:
            self.chart = PlaneChart.through(wTb)
        self._init_map()
        x0 = self.chart.project(wTb[:3, :3], wTb[:3, 3])
        if prior is None:
            self._warn(k, "keyframe", "no pose prior on the first keyframe; the cloud starts "
                       "at the world origin spread by backend.fallback_sigma_m / _rad")
            cov3 = np.diag([self.config.fallback_sigma_m ** 2] * 2
                           + [self.config.fallback_sigma_rad ** 2])
        else:
            cov3 = np.asarray(prior.cov, dtype=float)[np.ix_(PLANAR, PLANAR)]
        A = _chart_rotation(x0[2])
        Sigma = A @ cov3 @ A.T
        return np.tile(x0, (self.n, 1)), np.broadcast_to(Sigma, (self.n, 3, 3)).copy()

    def _watch_sightings(self, k: int, matched: float, sightings: list[LandmarkObservation]
                         ) -> None:
        """The relocalisation monitor on keyframe k's sightings: ``matched``, the share of
        the cloud's weight that matched them to a landmark (the mean over the sightings; kept
        in the diagnostics); with ``relocalise`` on, its fast and slow averages decide
        whether the cloud is lost (``RelocaliseConfig``), with a warning where that starts
        and where it ends."""
        self._stats.sightings_matched[-1] = matched
        cfg, w = self.config.relocalise, self._watch
        if not cfg.enabled:
            return
        w.seen += 1
        if w.fast is None or w.slow is None:
            w.fast = w.slow = matched
            return
        w.fast += cfg.alpha_fast * (matched - w.fast)
        if not w.lost:
            w.slow += cfg.alpha_slow * (matched - w.slow)
        if w.seen < cfg.warmup:
            return
        lost = w.fast < cfg.ratio * w.slow
        if lost and not w.lost:
            self._warn(k, "relocalisation", f"the sightings matched to the map fell to "
                       f"{w.fast:.2f} of the weight (fast average; long-term {w.slow:.2f}): "
                       f"lost (kidnapped?); re-spreading {cfg.share:.0%} of the particles "
                       "over the a-priori map")
        elif w.lost and not lost:
            self._warn(k, "relocalisation", f"the sightings match the map again ({w.fast:.2f} "
                       f"of the weight, long-term {w.slow:.2f}): relocalised")
        w.lost = w.pending = lost
        w.sightings = sightings if lost else []

    def _respread(self, x_base: np.ndarray) -> int:
        """Sensor resetting: ``relocalise.share`` of the particles' base states x_base (N, 3)
        moved (in place) to where one of the lost keyframe's sightings (drawn for each)
        falls on one of the map's objects (drawn for each), heading kept; their map
        landmarks reset, their weight the mean. Returns how many."""
        cfg, chart = self.config.relocalise, self._require_chart()
        sightings = self._watch.sightings
        m = max(1, round(cfg.share * self.n))
        rows = self.rng.choice(self.n, size=m, replace=False)
        pick = self.rng.integers(len(sightings), size=m)
        obj = self.rng.integers(len(self._objects), size=m)
        p_b = np.stack([self._sighting_in_body(c)[:2] for c in sightings])
        A = _chart_rotation(x_base[rows, 2])[:, :2, :2]
        x_base[rows, :2] = self._map_sg[obj] - np.einsum("mij,mj->mi", A, p_b[pick])
        x_base[rows] = chart.clip(x_base[rows])
        self._reset_map_landmarks(rows)
        self.logw[rows] = -math.log(self.n)
        self.logw -= _logsumexp(self.logw)
        self._watch.pending = False
        return m

    def _init_map(self) -> None:
        """The a-priori map's point objects as landmarks of every particle."""
        objects: tuple[HullObject, ...] = self._objects
        if not objects:
            return
        self._grow(len(objects))
        for j, o in enumerate(objects):
            self.lm_ids.append(o.id)
            self._lm_index[o.id] = j
        self._reset_map_landmarks(slice(None))
        self.lm_count[:] = len(objects)

    def _reset_map_landmarks(self, rows: slice | np.ndarray) -> None:
        """The a-priori map's objects as landmarks 0..len(map)-1 of the particles ``rows``:
        at their map position, ``map_sigma_m`` per axis."""
        n_map = len(self._objects)
        self.lm_mu[rows, :n_map] = self._map_sg
        self.lm_P[rows, :n_map] = np.eye(2) * self.config.map_sigma_m ** 2

    def _motion(self, t_s: float, odometry: list[Odometry], imu: list[ImuSegment]) -> _Motion:
        """The fused increment from the base keyframe (the previous one if an odometry starts
        there, else the latest that one does) to the new one, per particle.

        Every increment is taken as (x, y, yaw) in the body at the base with its covariance
        rotated there (first order); the wheels' increment is un-scaled by each particle's
        creep (to first order: times 1 / (1 + s)) with the residual floor. Information-
        weighted fusion, after the robust sources' chi-square gate against the rest (at the
        mean creep).
        """
        prev = self._levels[-1].key
        if not odometry:
            return _Motion(prev, None, np.zeros((3, 3)), set(), 0, np.zeros(self.n))
        base = prev if any(c.key1 == prev for c in odometry) else max(c.key1 for c in odometry)
        odo = [c for c in odometry if c.key1 == base]
        segments = [s for s in imu if s.key1 == base]
        cfg = self.config
        scaled = [cfg.wheel_scale.estimate and c.source == WHEEL_SOURCE for c in odo]
        if any(scaled):
            self._walk_wheel_scale(t_s)
        ratio = 1.0 / (1.0 + self.wheel_s)
        deltas, infos, robust = [], [], []
        for c, sc in zip(odo, scaled, strict=True):
            d = planar_delta(np.eye(4), np.asarray(c.b1Tb2, dtype=float))
            cov = white_wheel_cov(c, cfg.wheel_scale) if sc else np.asarray(c.cov, dtype=float)
            A = _chart_rotation(d[2])
            infos.append(np.linalg.inv(A @ cov[np.ix_(PLANAR, PLANAR)] @ A.T))
            deltas.append(d * ratio[:, None] if sc else d)
            robust.append(c.source in cfg.robust_sources)
        for seg in segments:
            pre = self._gyro(seg)
            deltas.append(np.array([0.0, 0.0, math.atan2(pre.b1Rb2[1, 0], pre.b1Rb2[0, 0])]))
            infos.append(np.diag([0.0, 0.0, 1.0 / pre.cov[2, 2]]))
            robust.append(False)
        keep = np.ones(len(deltas), dtype=bool)
        mean_of = [np.mean(d, axis=0) if d.ndim == 2 else d for d in deltas]
        for i in np.flatnonzero(robust):
            others = [j for j in range(len(deltas)) if j != i and keep[j]]
            dof = _rank(np.sum([infos[j] for j in others], axis=0)) if others else 0
            if dof == 0:
                continue
            cost_all = fuse([mean_of[j] for j in [*others, i]], [infos[j] for j in [*others, i]])[2]
            cost_others = fuse([mean_of[j] for j in others], [infos[j] for j in others])[2]
            if float(cost_all - cost_others) > self._odo_gate[dof]:
                keep[i] = False
        used = {id(c) for c in odo} | {id(s) for s in segments}
        rejected = int(np.sum(~keep))
        mean, info, cost = fuse([d for d, ok in zip(deltas, keep, strict=True) if ok],
                                [a for a, ok in zip(infos, keep, strict=True) if ok])
        if _rank(info) < 3:
            return _Motion(base, None, np.zeros((3, 3)), set(), rejected, np.zeros(self.n))
        # The particles' increments: the first odometry's 3-D increment (its out-of-plane part
        # kept: the bilge's pitch) moved in its plane to each fused (x, y, yaw).
        T_ref = np.asarray(odo[0].b1Tb2, dtype=float)
        out_of_plane = inverse(planar(*planar_delta(np.eye(4), T_ref)[[0, 1, 2]])) @ T_ref
        T = planar(*np.broadcast_to(mean, (self.n, 3)).T) @ out_of_plane
        # Their agreement weighs the particles (their creep); a constant without the state.
        return _Motion(base, T, np.linalg.inv(info), used, rejected,
                       -0.5 * np.broadcast_to(cost, (self.n,)))

    def _walk_wheel_scale(self, t_s: float) -> None:
        """Each particle's wheel creep s for the keyframe at t_s: drawn from the prior at the
        first wheel odometry, then a random walk over the time since the last, within the
        bound."""
        cfg = self.config.wheel_scale
        if self._wheel_t is None:
            self.wheel_s = cfg.prior_mean + cfg.prior_sigma * self.rng.standard_normal(self.n)
        else:
            sigma = cfg.random_walk_sigma_per_sqrt_s * math.sqrt(max(t_s - self._wheel_t, 0.0))
            self.wheel_s = self.wheel_s + sigma * self.rng.standard_normal(self.n)
        self.wheel_s = np.clip(self.wheel_s, -cfg.bound, cfg.bound)
        self._wheel_t = t_s

    def _gyro(self, seg: ImuSegment) -> PreintegratedRotation:
        """The segment's gyro rotation and gravity direction (once per step)."""
        cfg = self.config.imu
        if id(seg) not in self._preintegrated:
            self._preintegrated[id(seg)] = preintegrate_rotation(
                seg, math.radians(cfg.gyro_noise_deg_s_rthz),
                math.radians(cfg.gyro_bias_deg_h) / 3600.0)
        return self._preintegrated[id(seg)]

    def _predict(self, x_base: np.ndarray, T: np.ndarray, cov3: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """States after the increments T (N, 4, 4) from x_base (N, 3), and their chart
        covariance from the planar covariance cov3 (3, 3) in the body at the base."""
        chart = self._require_chart()
        R, t = chart.lift(x_base)
        x_hat = chart.project(R @ T[:, :3, :3], t + np.einsum("nij,nj->ni", R, T[:, :3, 3]))
        A = _chart_rotation(x_base[:, 2])
        return x_hat, A @ cov3 @ np.swapaxes(A, -1, -2)

    def _propagate(self, k: int, x_hat: np.ndarray, Sigma: np.ndarray,
                   measurements: list[Constraint], imu: list[ImuSegment]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Sample keyframe k's states from the proposal, update the particles' landmarks and
        offset; returns the states (N, 3), the mean proposal covariance (3, 3), the log
        weights (N,) and the number of landmark observations left out as outliers."""
        chart = self._require_chart()
        # The first keyframe's states are drawn from the start prior alone and weighed by its
        # measurements: every particle starts at the prior's mean, so a proposal conditioned
        # there would pull them all onto one hypothesis (with a coarse start, the map object
        # nearest the mean) and a relocalisation could never choose among the others.
        fast2 = self.config.proposal == "fastslam2" and bool(self._levels)
        eps = self.rng.standard_normal((self.n, 3))
        gravity = [s for s in imu if s.key2 == k]
        mu, Sig, logw, outliers = x_hat, Sigma, np.zeros(self.n), 0
        if fast2 and (measurements or gravity):
            blocks, assoc = self._blocks(x_hat, Sigma, measurements, gravity)
            mu, Sig, logw, inliers = assimilate(blocks, x_hat, x_hat, Sigma)
        x = chart.clip(mu + np.einsum("nij,nj->ni", _cholesky3(Sig), eps))
        if measurements or gravity:
            zero = np.zeros((self.n, 3, 3))
            if not fast2:
                blocks, assoc = self._blocks(x, zero, measurements, gravity)
                _, _, logw, inliers = assimilate(blocks, x, x, zero)
            outliers = self._apply_updates(k, len(self._levels), x, measurements, assoc,
                                           inliers)
        w = np.exp(self.logw)
        return x, np.einsum("n,nij->ij", w, Sig), logw, outliers

    def _blocks(self, x_lin: np.ndarray, Sigma: np.ndarray, measurements: list[Constraint],
                gravity: list[ImuSegment]) -> tuple[list[_Block], list[np.ndarray | None]]:
        """Linearised measurement blocks of keyframe measurements at x_lin and, per block,
        the landmark each particle associates (None for other measurements)."""
        chart = self._require_chart()
        R, t = chart.lift(x_lin)
        J = chart.twist_jacobian(x_lin)
        blocks, assoc = [], []
        for c in measurements:
            if isinstance(c, DepthPrior):
                blocks.append(self._depth_block(c, R, t, J))
                assoc.append(None)
            elif isinstance(c, PosePrior):
                blocks.append(self._prior_block(c, x_lin, R, t))
                assoc.append(None)
        for seg in gravity:
            block = self._gravity_block(seg, R, J)
            if block is not None:
                blocks.append(block)
                assoc.append(None)
        used = np.zeros((self.n, self.lm_mu.shape[1]), dtype=bool)
        for c in measurements:
            if isinstance(c, LandmarkObservation):
                j = self._associate(c, x_lin, R, t, J, Sigma, used)
                blocks.append(self._landmark_block(c, j, R, t, J))
                assoc.append(j)
                used[np.flatnonzero(j >= 0), j[j >= 0]] = True  # one observation each
        return blocks, assoc

    def _depth_block(self, c: DepthPrior, R: np.ndarray, t: np.ndarray, J: np.ndarray
                     ) -> _Block:
        lever = np.asarray(c.lever_b, dtype=float)
        depth = -(t[:, 2] + R[:, 2, :] @ lever)
        Rl = R @ skew(lever)
        H_xi = np.concatenate([Rl[:, 2, :], -R[:, 2, :]], axis=-1)[:, None, :]
        r = (c.depth_m - depth - self.bias_mu)[:, None]
        S = (c.sigma_m ** 2 + self.bias_P)[:, None, None]
        return _Block(r, H_xi @ J, S)

    def _gravity_block(self, seg: ImuSegment, R: np.ndarray, J: np.ndarray) -> _Block | None:
        cfg = self.config.imu
        if self.hull is None or not cfg.gravity:
            return None
        pre = self._gyro(seg)
        if pre.up_b2 is None or pre.dynamic_mps2 > cfg.max_dynamic_mps2:
            return None
        B = _orthonormal_complement(pre.up_b2)  # (3, 2)
        u = R[:, 2, :]  # the ship's up in each body
        H_xi = np.concatenate([B.T @ skew(u), np.zeros((self.n, 2, 3))], axis=-1)
        r = -(u @ B)
        S = np.broadcast_to(np.eye(2) * math.radians(cfg.gravity_sigma_deg) ** 2,
                            (self.n, 2, 2))
        return _Block(r, H_xi @ J, S)

    def _prior_block(self, c: PosePrior, x_lin: np.ndarray, R: np.ndarray, t: np.ndarray
                     ) -> _Block:
        """An absolute pose measurement (a prior after the first keyframe): planar error in
        the body frame, linear in the chart state through the chart rotation."""
        chart = self._require_chart()
        wTb = np.asarray(c.wTb, dtype=float)
        x_meas = chart.project(wTb[:3, :3], wTb[:3, 3])
        r = x_meas - x_lin
        r[:, 2] = wrap_angle(r[:, 2])
        A = _chart_rotation(x_lin[:, 2])
        S = A @ np.asarray(c.cov, dtype=float)[np.ix_(PLANAR, PLANAR)] @ np.swapaxes(A, -1, -2)
        return _Block(r, np.broadcast_to(np.eye(3), (self.n, 3, 3)), S)

    # --- landmarks ---------------------------------------------------------------------------
    def _associate(self, c: LandmarkObservation, x_lin: np.ndarray, R: np.ndarray,
                   t: np.ndarray, J: np.ndarray, Sigma: np.ndarray, used: np.ndarray
                   ) -> np.ndarray:
        """The landmark index each particle gives observation c (N,), -1: a new landmark
        (or, without ``new_landmarks``, none). Maximum likelihood among the particle's three
        nearest landmarks not yet matched at this keyframe, if within the association gate.
        (The classic rule, new when the best likelihood is below a constant, turns down
        landmarks seen once from afar: their innovation covariance is wide, so their density
        is low even where they fit.)"""
        if self.config.data_association == "known":
            j = self._lm_index.get(c.landmark_id)
            return np.full(self.n, -1 if j is None else j, dtype=int)
        n_slots = self.lm_mu.shape[1]
        if n_slots == 0:
            return np.full(self.n, -1, dtype=int)
        l_obs = self._inverse_observation(c, x_lin, R, t)
        d = np.sum((self.lm_mu - l_obs[:, None, :]) ** 2, axis=-1)
        d[(np.arange(n_slots)[None, :] >= self.lm_count[:, None]) | used] = np.inf
        n_cand = min(3, n_slots)
        cand = np.argpartition(d, n_cand - 1, axis=1)[:, :n_cand]  # (N, C)
        rows = np.repeat(np.arange(self.n), n_cand)
        jc = cand.ravel()
        r, Hx, S = self._landmark_terms(c, self.lm_mu[rows, jc], self.lm_P[rows, jc],
                                        R[rows], t[rows], J[rows])
        C = Hx @ Sigma[rows] @ np.swapaxes(Hx, -1, -2) + S
        _, d2, logdet = _chol_solve(C, r)
        d2 = np.where(np.isfinite(d[rows, jc]), d2, np.inf).reshape(self.n, n_cand)
        ll = -0.5 * (d2 + logdet.reshape(self.n, n_cand))
        best = np.argmax(ll, axis=1)
        ok = np.take_along_axis(d2, best[:, None], axis=1)[:, 0] <= self._assoc_gate
        return np.where(ok, cand[np.arange(self.n), best], -1)

    def _new_landmark_ll(self, c: LandmarkObservation) -> float:
        """Log likelihood (without 2 pi) of an observation of a new landmark (maximum-
        likelihood association): that of a match at the association gate, with the
        measurement's own covariance."""
        return -0.5 * (self._assoc_gate + math.log(np.linalg.det(np.asarray(c.cov))))

    def _landmark_terms(self, c: LandmarkObservation, lm: np.ndarray, P: np.ndarray,
                        R: np.ndarray, t: np.ndarray, J: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residual (M, 2), d h / d x (M, 2, 3) and predictive covariance (M, 2, 2) of c
        against landmarks lm (M, 2) with covariances P (M, 2, 2) from poses (R, t)."""
        chart = self._require_chart()
        z, H_xi, H_p = sonar_bearing_range(R, t, self.bTs, chart.lift_points(lm))
        Hl = H_p @ chart.point_axes(lm)
        r = np.stack([wrap_angle(c.bearing_rad - z[:, 0]), c.range_m - z[:, 1]], axis=-1)
        S = Hl @ P @ np.swapaxes(Hl, -1, -2) + np.asarray(c.cov, dtype=float)
        return r, H_xi @ J, S

    def _landmark_block(self, c: LandmarkObservation, j: np.ndarray, R: np.ndarray,
                        t: np.ndarray, J: np.ndarray) -> _Block:
        known = j >= 0
        jj = np.maximum(j, 0)
        rows = np.arange(self.n)
        if self.lm_mu.shape[1] == 0:  # nothing to match: every particle starts a landmark
            r, H, S = np.zeros((self.n, 2)), np.zeros((self.n, 2, 3)), \
                np.broadcast_to(np.asarray(c.cov, dtype=float), (self.n, 2, 2))
        else:
            r, H, S = self._landmark_terms(c, self.lm_mu[rows, jj], self.lm_P[rows, jj], R, t,
                                           J)
        if self.config.data_association == "known":
            return _Block(r, H, S, use=known, gate=self._lm_gate)
        floor = (self._new_landmark_ll(c) if self.config.new_landmarks else
                 -math.log(self.config.clutter_extent_rad_m))
        return _Block(r, H, S, use=known, floor=floor)

    def _inverse_observation(self, c: LandmarkObservation, x: np.ndarray, R: np.ndarray,
                             t: np.ndarray) -> np.ndarray:
        """The chart point (N, 2) each pose sees at c's bearing and range: the sonar ray's
        intersection with the body's tangent plane (the elevation nearest 0), unrolled into
        the chart, then two Gauss-Newton steps on the surface."""
        chart = self._require_chart()
        p_b = self._sighting_in_body(c)
        A = _chart_rotation(x[:, 2])[:, :2, :2]
        lm = x[:, :2] + A @ p_b[:2]
        z_obs = np.array([c.bearing_rad, c.range_m])
        for _ in range(2):
            z, _, H_p = sonar_bearing_range(R, t, self.bTs, chart.lift_points(lm))
            Hl = H_p @ chart.point_axes(lm)
            ok = np.abs(np.linalg.det(Hl)) > 1e-9
            e = z_obs - z
            e[:, 0] = wrap_angle(e[:, 0])
            step = np.linalg.solve(np.where(ok[:, None, None], Hl, np.eye(2)), e[..., None])[..., 0]
            lm = lm + step * ok[:, None]
        return lm

    def _sighting_in_body(self, c: LandmarkObservation) -> np.ndarray:
        """The body point (3,) c's bearing and range see on the body's tangent plane (the
        sonar ray's intersection with it, the elevation nearest 0)."""
        Rbs, tbs = self.bTs[:3, :3], self.bTs[:3, 3]
        cb, sb = math.cos(c.bearing_rad), math.sin(c.bearing_rad)
        a = c.range_m * (Rbs[2, 0] * cb + Rbs[2, 1] * sb)
        b = c.range_m * Rbs[2, 2]
        amp = math.hypot(a, b)
        phi = math.atan2(b, a)
        if amp < 1e-12:
            elev = 0.0
        else:
            ratio = max(-1.0, min(1.0, -tbs[2] / amp))
            sols = (phi + math.acos(ratio), phi - math.acos(ratio))
            elev = min(sols, key=lambda e: abs(wrap_angle(e)))
        ce = math.cos(elev)
        return Rbs @ (c.range_m * np.array([ce * cb, ce * sb, math.sin(elev)])) + tbs

    def _apply_updates(self, key: int, level: int, x: np.ndarray,
                       measurements: list[Constraint], assoc: list[np.ndarray | None],
                       inliers: list[np.ndarray]) -> int:
        """Landmark EKFs (new ones initialised) and the depth offset at states x (N, 3) of
        keyframe ``key``, the particles in their order at history level ``level`` (the newest,
        or the one being made), ``inliers`` per measurement the particles that use it; returns
        the number of landmark observations most of the particles' weight took as outliers."""
        chart = self._require_chart()
        R, t = chart.lift(x)
        J = chart.twist_jacobian(x)
        n_out = 0
        w = np.exp(self.logw)
        obs = [c for c in measurements if isinstance(c, LandmarkObservation)]
        lm_assoc = [(j, inl) for j, inl in zip(assoc, inliers, strict=True) if j is not None]
        for c, (j, inl) in zip(obs, lm_assoc, strict=True):
            new = j < 0
            if np.any(~new) and w[~new] @ inl[~new] < 0.5 * w[~new].sum():
                n_out += 1
            if self.config.data_association == "known" and np.all(new):
                j = np.full(self.n, self._new_global(c.landmark_id), dtype=int)
                self._init_landmarks(c, x, R, t, np.arange(self.n), j)
            else:
                if np.any(new) and self.config.new_landmarks:
                    rows = np.flatnonzero(new)
                    j = j.copy()
                    j[rows] = self.lm_count[rows]
                    self._grow(int(self.lm_count[rows].max()) + 1)
                    self._init_landmarks(c, x, R, t, rows, j[rows])
                    self.lm_count[rows] += 1
                upd = ~new & inl
                if not self.config.new_landmarks:  # localisation: the map's objects stay put
                    upd &= j >= len(self._objects)
                upd = np.flatnonzero(upd)
                self._ekf(c, upd, j[upd], R, t, J)
            steps = len(self._levels[level].steps) if level < len(self._levels) else 0
            self._associations.append(Association(key, c.landmark_id, level, steps, j.copy()))
        for c in measurements:
            if isinstance(c, DepthPrior):
                self._update_bias(c, R, t)
                self._depth_seen = True
        return n_out

    def _landmark_prior(self, k: int, c: LandmarkPrior) -> None:
        """A map landmark at c's position (its chart point; the covariance through the
        surface's axes) for every particle, unless the landmark is known already. With the
        filter's own association it must come before the particles' own landmarks (their
        slots follow the shared ones); later it is left out with a warning."""
        if c.landmark_id in self._lm_index:
            return
        own = self.config.data_association != "known" and np.any(
            self.lm_count > len(self.lm_ids))
        if own:
            self._warn(k, describe(c), "a map landmark after the filter's own landmarks; "
                       "skipped (send LandmarkPriors with the first keyframe)")
            return
        chart = self._require_chart()
        sg = np.array(chart.chart(np.asarray(c.w_p, dtype=float)), dtype=float)
        E = chart.point_axes(sg)  # (3, 2) the surface's axes there
        j = self._new_global(c.landmark_id)
        self.lm_mu[:, j] = sg
        self.lm_P[:, j] = E.T @ np.asarray(c.cov, dtype=float) @ E

    def _new_global(self, landmark_id: str) -> int:
        j = len(self.lm_ids)
        self.lm_ids.append(landmark_id)
        self._lm_index[landmark_id] = j
        self._grow(j + 1)
        self.lm_count[:] = j + 1
        return j

    def _grow(self, n_slots: int) -> None:
        cap = self.lm_mu.shape[1]
        if n_slots <= cap:
            return
        new = max(n_slots, 2 * cap, 8)
        self.lm_mu = np.concatenate([self.lm_mu, np.zeros((self.n, new - cap, 2))], axis=1)
        self.lm_P = np.concatenate([self.lm_P, np.tile(np.eye(2), (self.n, new - cap, 1, 1))],
                                   axis=1)

    def _init_landmarks(self, c: LandmarkObservation, x: np.ndarray, R: np.ndarray,
                        t: np.ndarray, rows: np.ndarray, j: np.ndarray) -> None:
        """Landmarks j (M,) of particles rows (M,) at c's inverse observation, covariance
        Hl^-1 cov Hl^-T."""
        chart = self._require_chart()
        lm = self._inverse_observation(c, x[rows], R[rows], t[rows])
        _, _, H_p = sonar_bearing_range(R[rows], t[rows], self.bTs, chart.lift_points(lm))
        Hl = H_p @ chart.point_axes(lm)
        Hinv = np.linalg.pinv(Hl)
        P = Hinv @ np.asarray(c.cov, dtype=float) @ np.swapaxes(Hinv, -1, -2)
        self.lm_mu[rows, j] = lm
        self.lm_P[rows, j] = P + np.eye(2) * 1e-9

    def _ekf(self, c: LandmarkObservation, rows: np.ndarray, j: np.ndarray, R: np.ndarray,
             t: np.ndarray, J: np.ndarray) -> None:
        """EKF update of landmarks j (M,) of particles rows (M,) at their sampled poses."""
        if rows.size == 0:
            return
        chart = self._require_chart()
        lm, P = self.lm_mu[rows, j], self.lm_P[rows, j]
        z, _, H_p = sonar_bearing_range(R[rows], t[rows], self.bTs, chart.lift_points(lm))
        Hl = H_p @ chart.point_axes(lm)
        r = np.stack([wrap_angle(c.bearing_rad - z[:, 0]), c.range_m - z[:, 1]], axis=-1)
        PHt = P @ np.swapaxes(Hl, -1, -2)
        S = Hl @ PHt + np.asarray(c.cov, dtype=float)
        K = PHt @ _chol_solve(S, r)[0]
        self.lm_mu[rows, j] = lm + np.einsum("mij,mj->mi", K, r)
        P = P - K @ S @ np.swapaxes(K, -1, -2)
        self.lm_P[rows, j] = 0.5 * (P + np.swapaxes(P, -1, -2))

    def _update_bias(self, c: DepthPrior, R: np.ndarray, t: np.ndarray) -> None:
        lever = np.asarray(c.lever_b, dtype=float)
        depth = -(t[:, 2] + R[:, 2, :] @ lever)
        S = self.bias_P + c.sigma_m ** 2
        K = self.bias_P / S
        self.bias_mu = self.bias_mu + K * (c.depth_m - depth - self.bias_mu)
        self.bias_P = (1.0 - K) * self.bias_P

    # --- weights, resampling, history --------------------------------------------------------
    def _update_at(self, key: int, x: np.ndarray, measurements: list[Constraint]
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
        """Weigh by (and update with) measurements of keyframe ``key`` at the current
        particles' states there x (N, 3) (``extend``): the log weights (N,) and, per
        measurement, which particles used it (a landmark observation: matched it)."""
        zero = np.zeros((self.n, 3, 3))
        blocks, assoc = self._blocks(x, zero, measurements, [])
        _, _, logw, inliers = assimilate(blocks, x, x, zero)
        self._apply_updates(key, len(self._levels) - 1, x, measurements, assoc, inliers)
        return logw, inliers

    def _weigh_relative(self, constraints: Sequence[Constraint]) -> np.ndarray:
        """Log weights (N,) of relative constraints between added keyframes (loop closures
        with a Cauchy kernel, odometry not used by the proposal) and later pose priors,
        through each particle's states at their keyframes."""
        chart = self._require_chart()
        logw = np.zeros(self.n)
        for c in constraints:
            if isinstance(c, PosePrior):
                x = self._states_at(c.key)
                R, t = chart.lift(x)
                _, _, ll, _ = assimilate([self._prior_block(c, x, R, t)], x, x,
                                         np.zeros((self.n, 3, 3)))
                logw += ll
                continue
            if isinstance(c, ImuSegment):
                pre = self._gyro(c)
                T_meas = np.eye(4)
                T_meas[:3, :3] = pre.b1Rb2
                info = np.diag([0.0, 0.0, 1.0 / pre.cov[2, 2]])
            else:
                T_meas = np.asarray(c.b1Tb2, dtype=float)
                info = np.linalg.inv(np.asarray(c.cov, dtype=float)[np.ix_(PLANAR, PLANAR)])
            T1 = _poses(chart, self._states_at(c.key1))
            T2 = _poses(chart, self._states_at(c.key2))
            e = planar_delta(T_meas, inverse(T1) @ T2)
            d2 = np.einsum("ni,ij,nj->n", e, info, e)
            if isinstance(c, LoopClosure):
                cc = self.config.loop_closure_cauchy ** 2
                logw -= 0.5 * cc * np.log1p(d2 / cc)
            else:
                logw -= 0.5 * d2
        return logw

    def _reweigh(self, logw_inc: np.ndarray, new_level: bool) -> None:
        """Multiply the weights, record the effective sample size and resample if it is low
        (for a new keyframe: its statistics; else the newest keyframe's are revised)."""
        self.path_loglik = self.path_loglik + logw_inc
        logw = self.logw + logw_inc
        logw -= _logsumexp(logw)
        w = np.exp(logw)
        ess = 1.0 / float(np.sum(w ** 2))
        mean = _mean_state(self.x, w)
        cov = _cloud_cov(self.x, w, mean)
        resampled = ess < self.config.resample_ess_frac * self.n
        if resampled:
            idx = systematic_resample(w, self.rng)
            self._levels[-1].steps.append(idx)
            self.x = self.x[idx]
            self.path_loglik = self.path_loglik[idx]
            self.lm_mu, self.lm_P = self.lm_mu[idx], self.lm_P[idx]
            self.lm_count = self.lm_count[idx]
            self.bias_mu, self.bias_P = self.bias_mu[idx], self.bias_P[idx]
            self.wheel_s = self.wheel_s[idx]
            logw = np.full(self.n, -math.log(self.n))
            self.resample_count += 1
        self.logw = logw
        s = self._stats
        if new_level:
            s.ess.append(ess)
            s.resampled.append(float(resampled))
            s.mean.append(mean)
            s.cov.append(cov)
        else:
            s.ess[-1] = min(s.ess[-1], ess)
            s.resampled[-1] = max(s.resampled[-1], float(resampled))
            s.mean[-1], s.cov[-1] = mean, cov

    def _index_at(self, level: int, steps: int = 0, particle: np.ndarray | None = None
                  ) -> np.ndarray:
        """Where the current particles (or ``particle``) were in history level ``level``
        after its first ``steps`` resamplings (0: as sampled)."""
        idx = np.arange(self.n) if particle is None else np.asarray(particle)
        for i in range(len(self._levels) - 1, level - 1, -1):
            for step in reversed(self._levels[i].steps[steps if i == level else 0:]):
                idx = step[idx]
        return idx

    def _states_at(self, key: int) -> np.ndarray:
        """The current particles' states (N, 3) at keyframe ``key`` (their ancestors')."""
        i = self._level_of[key]
        return self._levels[i].x[self._index_at(i)]

    def _paths(self) -> list[np.ndarray]:
        """The current particles' states at every keyframe: a list of (N, 3), key order."""
        idx = np.arange(self.n)
        out = []
        for level in reversed(self._levels):
            for step in reversed(level.steps):
                idx = step[idx]
            out.append(level.x[idx])
        return out[::-1]

    # --- outputs -----------------------------------------------------------------------------
    def _landmark_weights(self, best: bool) -> np.ndarray:
        if not best:
            return np.exp(self.logw)
        w = np.zeros(self.n)
        w[int(np.argmax(self.path_loglik))] = 1.0
        return w

    def _landmark_slots(self, best: bool) -> dict[str, int]:
        """Landmark id -> slot: the known ids and the map's; with maximum-likelihood
        association the best particle's own landmarks follow as "pf_0000", ..."""
        slots = dict(self._lm_index)
        if self.config.data_association != "known":
            n = int(np.argmax(self.path_loglik))
            first = len(self.lm_ids)
            slots |= {f"pf_{j - first:04d}": j for j in range(first, int(self.lm_count[n]))}
        return slots

    def _landmark_means(self, best: bool) -> dict[str, np.ndarray]:
        """World positions of the landmarks: their weighted mean over the particles that have
        them (``best``: the best particle's)."""
        if not self._levels:
            return {}
        w = self._landmark_weights(best)
        means = {lid: self._landmark_mean(j, w) for lid, j in self._landmark_slots(best).items()}
        return {lid: p for lid, p in means.items() if p is not None}

    def _landmark_mean(self, j: int, w: np.ndarray) -> np.ndarray | None:
        """World position of landmark slot j: the mean over the particles that have it under
        weights ``w`` (N,); None when none has it."""
        wj = w * (self.lm_count > j)
        if wj.sum() <= 0.0:
            return None
        return self._require_chart().lift_points((wj / wj.sum()) @ self.lm_mu[:, j])

    def _as_estimate(self, x: np.ndarray, landmarks: dict[str, np.ndarray],
                     landmark_cov: dict[str, np.ndarray]) -> Estimate:
        keys = np.array([lv.key for lv in self._levels], dtype=int)
        t = np.array([lv.t_s for lv in self._levels])
        wTb = _poses(self.chart, x) if len(x) else np.zeros((0, 4, 4))
        return Estimate(keys, t, wTb, landmarks, landmark_cov)

    def _require_chart(self) -> HullChart | PlaneChart:
        if self.chart is None:
            raise HullSlamError("backend: no keyframe yet")
        return self.chart

    def _warn(self, key: int, factor: str, message: str) -> None:
        self._warnings.append(BackendWarning(key, factor, message))


def resolved_config(config: ParticleFilterConfig, sensors: SensorsConfig
                    ) -> ParticleFilterConfig:
    """``config`` with the noise it leaves null from the sensor specification: the gyro's
    white noise and bias stability, the depth sensor's offset sigma."""
    imu, depth = config.imu, config.depth_bias
    return config.model_copy(update={
        "imu": imu.model_copy(update={
            "gyro_noise_deg_s_rthz": (sensors.imu.gyro_noise_deg_s_rthz
                                      if imu.gyro_noise_deg_s_rthz is None
                                      else imu.gyro_noise_deg_s_rthz),
            "gyro_bias_deg_h": (sensors.imu.gyro_bias_stability_deg_h
                                if imu.gyro_bias_deg_h is None else imu.gyro_bias_deg_h)}),
        "depth_bias": depth.model_copy(update={
            "sigma_m": sensors.depth.offset_sigma_m if depth.sigma_m is None else depth.sigma_m})})


def _chart_rotation(psi: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) mapping a body-frame planar perturbation (x, y, yaw) at heading psi to the
    chart (ds, dg, dpsi) (the isometric chart: a rotation by psi)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    A = np.zeros((*psi.shape, 3, 3))
    A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1], A[..., 2, 2] = c, -s, s, c, 1.0
    return A


def _mean_state(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted mean (3,) of states (N, 3): (s, g) arithmetic, the heading circular."""
    psi = math.atan2(float(w @ np.sin(x[:, 2])), float(w @ np.cos(x[:, 2])))
    return np.array([w @ x[:, 0], w @ x[:, 1], psi])


def _cloud_cov(x: np.ndarray, w: np.ndarray, mean: np.ndarray) -> np.ndarray:
    d = x - mean
    d[:, 2] = wrap_angle(d[:, 2])
    return np.einsum("n,ni,nj->ij", w, d, d)


def _poses(chart: HullChart | PlaneChart, x: np.ndarray) -> np.ndarray:
    R, t = chart.lift(x)
    T = np.zeros((*x.shape[:-1], 4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, t, 1.0
    return T


def _rank(info: np.ndarray) -> int:
    """Rank of a symmetric positive semi-definite information matrix (3, 3)."""
    ev = np.linalg.eigvalsh(info)
    return int(np.sum(ev > 1e-12 * max(float(ev[-1]), 1e-300)))


def _cholesky3(S: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors (N, 3, 3) of covariances (N, 3, 3), in closed form; a singular
    covariance (exact odometry) gets zeros where its factor would divide by zero."""
    L = np.zeros_like(S)
    l00 = np.sqrt(np.maximum(S[:, 0, 0], 0.0))
    inv0 = np.where(l00 > 0.0, 1.0 / np.where(l00 > 0.0, l00, 1.0), 0.0)
    l10, l20 = S[:, 1, 0] * inv0, S[:, 2, 0] * inv0
    l11 = np.sqrt(np.maximum(S[:, 1, 1] - l10 ** 2, 0.0))
    inv1 = np.where(l11 > 0.0, 1.0 / np.where(l11 > 0.0, l11, 1.0), 0.0)
    l21 = (S[:, 2, 1] - l20 * l10) * inv1
    L[:, 0, 0], L[:, 1, 0], L[:, 2, 0], L[:, 1, 1], L[:, 2, 1] = l00, l10, l20, l11, l21
    L[:, 2, 2] = np.sqrt(np.maximum(S[:, 2, 2] - l20 ** 2 - l21 ** 2, 0.0))
    return L


def _orthonormal_complement(u: np.ndarray) -> np.ndarray:
    """Two orthonormal columns (3, 2) perpendicular to the unit vector u (3,)."""
    a = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(u, e1)])
