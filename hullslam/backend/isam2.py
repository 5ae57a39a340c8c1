"""The factor-graph back-end: GTSAM iSAM2, or batch Levenberg-Marquardt over the same factors.

State: one Pose3 per keyframe, X(k) = wTb in the world frame (the ship frame when the hull is
known), one Point3 per landmark, L(j), and (``depth_bias.estimate``) one constant depth-sensor
offset B = b(0), a 1-vector in m, with a prior from the config, and (``wheel_scale.estimate``)
the wheel odometry's scale S(k) = r(k), a 1-vector per keyframe with wheel odometry: the ratio
of the true motion to what the wheels read, r = 1 / (1 + s) for wheels that over-read by s
(creep), with a prior on the first, a random walk between consecutive ones (one constant S for
the mission when the walk's sigma is 0) and a bound |s| <= ``wheel_scale.bound``, and
(``imu.gyro_bias_state.estimate``, off by default) the gyro's bias G(k) = g(k), a 3-vector in
rad/s in the body frame per keyframe with an ImuSegment, with a zero-mean prior on the first and
a random walk between consecutive ones (one constant G for the mission when the walk is 0, the
default). No velocity or accelerometer-bias states: the IMU enters as a gyro-preintegrated
relative rotation (corrected to first order by G when estimated) plus an accelerometer gravity
direction (see imu.py).

Constraint -> factor:
  PosePrior          PriorFactorPose3
  Odometry           BetweenFactorPose3, robust kernel for ``robust_sources`` (default wheels);
                     "wheels" with the scale state: CustomFactor with the increment un-scaled
                     by (1 + s), its covariance's creep floor replaced (WheelScaleConfig)
  LoopClosure        BetweenFactorPose3 with ``loop_closure_robust``
  DepthPrior         CustomFactor on -z of the sensor point (analytic Jacobian), + B if estimated
  HullSurfacePrior   CustomFactor: height along the normal, body z along the normal
  ImuSegment         BetweenFactorPose3 with rotation-only information + AttitudeFactorPose3;
                     with the bias state the rotation is a CustomFactor on X(k-1), X(k), G
  LandmarkObservation CustomFactor bearing-range of the sonar (bTs), robust
  LandmarkPrior      PriorFactorPoint3 on the landmark (made at that point if new)
A keyframe whose constraints cannot place it (all invalid or none relative) is kept with a weak
prior at its predicted pose; a failing update is rolled back and that keyframe is kept the same
way. Both are recorded in ``warnings`` with the keyframe and the factor; the run goes on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import ClassVar

import gtsam
import numpy as np

from hullslam import HullSlamError
from hullslam.backend import factors
from hullslam.backend.base import (
    BackendContext,
    BackendWarning,
    Diagnostics,
    Estimate,
    SourceUse,
    describe,
    invalid_reason,
)
from hullslam.backend.imu import preintegrate_rotation
from hullslam.backend.wheels import white_wheel_cov
from hullslam.config.backend import Isam2Config, RobustConfig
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
from hullslam.types import Metric

# Initial guess for a new pose: compose with the odometry of the first source found here.
SOURCE_PREFERENCE = ("sonar", "wheels", "dead_reckoning")


def X(k: int) -> int:
    return gtsam.symbol("x", k)


def L(j: int) -> int:
    return gtsam.symbol("l", j)


# The depth sensor's offset (m): one constant per mission, see DepthBiasConfig.
B = gtsam.symbol("b", 0)
# The odometry source whose scale (creep) is a state, see WheelScaleConfig.
WHEEL_SOURCE = "wheels"


def S(k: int) -> int:
    """The wheel scale of the wheel factors added with keyframe k (a 1-vector, fraction)."""
    return gtsam.symbol("s", k)


def G(k: int) -> int:
    """The gyro bias of the gyro factors added with keyframe k (a 3-vector, rad/s, body)."""
    return gtsam.symbol("g", k)


def robust(base: gtsam.noiseModel.Base, cfg: RobustConfig) -> gtsam.noiseModel.Base:
    """Wrap a noise model in the configured M-estimator (or return it for "none")."""
    m = gtsam.noiseModel.mEstimator
    kernel = {"huber": m.Huber, "cauchy": m.Cauchy, "tukey": m.Tukey,
              "geman_mcclure": m.GemanMcClure}.get(cfg.kernel)
    if kernel is None:
        return base
    return gtsam.noiseModel.Robust.Create(kernel.Create(cfg.threshold), base)


def isam2_params(cfg: Isam2Config) -> gtsam.ISAM2Params:
    """GTSAM's ISAM2Params from the config: per-variable relinearisation thresholds (pose
    rotation rad, pose translation / landmark / depth offset m)."""
    params = gtsam.ISAM2Params()
    rot = cfg.relinearize_threshold if cfg.relinearize_threshold_rad is None else \
        cfg.relinearize_threshold_rad
    thresholds = gtsam.ISAM2ThresholdMap()  # every symbol the graph uses must be listed
    thresholds.insert(("x", np.array([rot] * 3 + [cfg.relinearize_threshold] * 3)))
    thresholds.insert(("l", np.full(3, cfg.relinearize_threshold)))
    thresholds.insert(("b", np.full(1, cfg.relinearize_threshold)))
    thresholds.insert(("s", np.full(1, cfg.relinearize_threshold)))
    # A gyro-bias change d turns a keyframe's gyro rotation by T d (T <= max_interval_s):
    # relinearise when that reaches the pose rotation threshold.
    thresholds.insert(("g", np.full(3, rot / cfg.keyframes.max_interval_s)))
    params.setRelinearizeThreshold(thresholds)
    params.relinearizeSkip = cfg.relinearize_skip
    params.enablePartialRelinearizationCheck = cfg.partial_relinearization_check
    params.setFactorization(cfg.factorization)
    return params


def resolved_config(config: Isam2Config, sensors: SensorsConfig) -> Isam2Config:
    """``config`` with the noise it leaves null taken from the sensor specification: the
    gyro's white noise and bias stability, the depth sensor's offset bound (3 sigma)."""
    imu, depth = config.imu, config.depth_bias
    spec_imu, spec_depth = sensors.imu, sensors.depth
    return config.model_copy(update={
        "imu": imu.model_copy(update={
            "gyro_noise_deg_s_rthz": (spec_imu.gyro_noise_deg_s_rthz
                                      if imu.gyro_noise_deg_s_rthz is None
                                      else imu.gyro_noise_deg_s_rthz),
            "gyro_bias_deg_h": (spec_imu.gyro_bias_stability_deg_h
                                if imu.gyro_bias_deg_h is None else imu.gyro_bias_deg_h)}),
        "depth_bias": depth.model_copy(update={
            "sigma_m": (spec_depth.offset_sigma_m if depth.sigma_m is None
                        else depth.sigma_m)})})


def gaussian(cov: np.ndarray) -> gtsam.noiseModel.Base:
    return gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov + cov.T))


def _first_paragraph(exc: Exception) -> str:
    """gtsam's error message up to its first blank line, on one line (it names the variable
    on the second: "... near variable\\n8646911284551352335 (Symbol: x15).")."""
    text = str(exc).strip().split("\n\n")[0]
    return " ".join(text.split()) or type(exc).__name__


class Isam2Backend:
    """iSAM2 over keyframe poses and landmarks; ``batch: true`` gives the LM reference."""

    name: ClassVar[str] = "isam2"
    supports: ClassVar[frozenset[type]] = frozenset({
        PosePrior, Odometry, DepthPrior, HullSurfacePrior, ImuSegment, LandmarkObservation,
        LandmarkPrior, LoopClosure})
    Config: ClassVar[type] = Isam2Config

    def __init__(self, config: Isam2Config | None = None,
                 context: BackendContext | None = None) -> None:
        """context: the hull (needed for HullSurfacePrior), the sonar in the body (landmarks),
        the sensor specifications (the IMU noise the config leaves null)."""
        context = context or BackendContext()
        self.config = resolved_config(config or Isam2Config(), context.sensors)
        self.hull = context.hull
        self.bTs = np.asarray(context.bTs, dtype=float)
        self._keyframes: list[Keyframe] = []
        self._keys: set[int] = set()  # keys of self._keyframes
        self._warnings: list[BackendWarning] = []
        self._graph = gtsam.NonlinearFactorGraph()  # every factor accepted, for batch/g2o
        self._initial = gtsam.Values()  # initial guesses of every variable
        self._landmarks: dict[str, int] = {}
        self._hull_region: list[factors.HullPatch | None] = [None]  # shared by hull factors
        # Wheel scale states: keyframes that have one, and the latest (key, t_s), which the next
        # one is linked to by the random walk.
        self._scale_keyframes: list[int] = []
        self._scale_last: tuple[int, float] | None = None
        self._bias_keyframes: list[int] = []  # the same for the gyro bias states
        self._bias_last: tuple[int, float] | None = None
        self._isam = self._new_isam()
        self._result: gtsam.Values | None = None  # cached estimate
        self._marginals: gtsam.Marginals | None = None
        self.update_times_s: list[float] = []
        # Per successful iSAM2 keyframe: (variables relinearised, variables re-eliminated),
        # summed over its update() calls: the work that explains the update time.
        self.update_work: list[tuple[int, int]] = []

    @classmethod
    def create(cls, config: Isam2Config, context: BackendContext) -> Isam2Backend:
        return cls(config, context)

    @classmethod
    def source_use(cls, config: Isam2Config) -> SourceUse:
        return SourceUse()  # every source whose constraints it supports

    # --- Backend protocol --------------------------------------------------------------------
    @property
    def warnings(self) -> list[BackendWarning]:
        return list(self._warnings)

    def add(self, keyframe: Keyframe, constraints: Sequence[Constraint]) -> None:
        k = keyframe.key
        if self._keyframes and k <= self._keyframes[-1].key:
            raise HullSlamError(
                f"backend: keyframe {k} after {self._keyframes[-1].key}; keys must increase")
        new = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        placed = False  # a prior or a relative pose to an existing keyframe
        usable = []
        for c in constraints:
            problem = invalid_reason(c) or self._dangling(c, k)
            if problem:
                self._warn(k, describe(c), f"{problem}; constraint skipped")
            else:
                usable.append(c)
        priors = [c for c in usable if isinstance(c, PosePrior) and c.key == k]
        guess = np.asarray(priors[0].wTb, dtype=float) if priors else self._predict(k, usable)
        for c in usable:
            if isinstance(c, PosePrior):
                new.add(gtsam.PriorFactorPose3(X(c.key), gtsam.Pose3(c.wTb), gaussian(c.cov)))
                placed = placed or c.key == k
            elif isinstance(c, Odometry | LoopClosure):
                new.add(self._between(c, keyframe, new, values))
                placed = placed or (c.key2 == k and c.key1 != k)
            elif isinstance(c, DepthPrior):
                new.add(factors.depth_factor(X(c.key), c.depth_m, c.sigma_m, c.lever_b,
                                             self._depth_bias_key(new, values)))
            elif isinstance(c, HullSurfacePrior):
                if self.hull is None:
                    raise HullSlamError("backend: HullSurfacePrior needs the hull model "
                                        "(BackendContext.hull)")
                new.add(factors.hull_surface_factor(X(c.key), self.hull, c.sigma_height_m,
                                                    c.sigma_tilt_rad, self._hull_region))
            elif isinstance(c, ImuSegment):
                self._add_imu(new, values, c, keyframe)
            elif isinstance(c, LandmarkObservation):
                self._add_landmark(new, values, c, guess if c.key == k else
                                   self._pose_of(c.key))
        values.insert(X(k), gtsam.Pose3(guess))
        if not placed:
            self._warn(k, "keyframe", "no usable pose prior or relative pose; kept by a weak "
                       "prior at its predicted pose")
            new.add(self._fallback_prior(k, guess))
        self._keyframes.append(keyframe)
        self._keys.add(k)
        self._commit(k, new, values, guess, [describe(c) for c in constraints])
        if values.exists(S(k)) and self._initial.exists(S(k)):  # made here, not rolled back
            self._scale_keyframes.append(k)
            self._scale_last = (S(k), keyframe.t_s)
        if values.exists(G(k)) and self._initial.exists(G(k)):  # as for the scale
            self._bias_keyframes.append(k)
            self._bias_last = (G(k), keyframe.t_s)

    def estimate(self) -> Estimate:
        result = self._values()
        keys = np.array([kf.key for kf in self._keyframes], dtype=int)
        wTb = np.array([result.atPose3(X(int(k))).matrix() for k in keys]).reshape(-1, 4, 4)
        landmarks = {lid: np.asarray(result.atPoint3(L(j))) for lid, j in self._landmarks.items()}
        return Estimate(keys, np.array([kf.t_s for kf in self._keyframes]), wTb, landmarks)

    def pose(self, key: int) -> np.ndarray:
        if key not in self._keys:
            raise HullSlamError(f"backend: no keyframe {key}")
        if self.config.batch:
            return self._values().atPose3(X(key)).matrix()
        return self._pose_of(key)  # the cached estimate, else this variable's alone

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        j = self._landmarks.get(landmark_id)
        if j is None:
            return None
        if self.config.batch or self._result is not None:
            return np.asarray(self._values().atPoint3(L(j)))
        return np.asarray(self._isam.calculateEstimatePoint3(L(j)))

    def marginal_covariance(self, key: int) -> np.ndarray:
        if key not in self._keys:
            raise HullSlamError(f"backend: no keyframe {key}")
        if not self.config.batch:
            return np.asarray(self._isam.marginalCovariance(X(key)))
        if self._marginals is None:
            self._marginals = gtsam.Marginals(self._graph, self._values())
        return np.asarray(self._marginals.marginalCovariance(X(key)))

    def extend(self, constraints: Sequence[Constraint]) -> None:
        if not self._keyframes:
            raise HullSlamError("backend: extend() before the first keyframe")
        k = self._keyframes[-1].key
        new = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        for c in constraints:
            problem = invalid_reason(c) or self._dangling(c, None)
            if problem:
                self._warn(k, describe(c), f"{problem}; constraint skipped")
            elif isinstance(c, LoopClosure | Odometry):
                new.add(self._between(c, None, new, values))
            elif isinstance(c, LandmarkObservation):
                self._add_landmark(new, values, c, self._pose_of(c.key))
            elif isinstance(c, LandmarkPrior):
                j = self._landmarks.get(c.landmark_id)
                if j is None:
                    j = self._landmarks[c.landmark_id] = len(self._landmarks)
                    values.insert(L(j), np.asarray(c.w_p, dtype=float))
                new.add(gtsam.PriorFactorPoint3(L(j), np.asarray(c.w_p, dtype=float),
                                                gaussian(c.cov)))
            else:
                self._warn(k, describe(c), "only relative constraints, landmark "
                           "observations and landmark priors can be added to existing "
                           "keyframes; skipped")
        if new.size():
            self._commit(k, new, values, None, [describe(c) for c in constraints])

    def diagnostics(self) -> Diagnostics:
        metrics: dict[str, Metric] = {}
        if (bias := self.depth_bias_m) is not None:
            metrics["depth_offset_est_m"] = Metric(bias, "m")
        if len(scale := self.wheel_scale()[1]):
            metrics["wheel_scale_est_final_pct"] = Metric(100.0 * float(scale[-1]), "%")
            metrics["wheel_scale_est_mean_pct"] = Metric(100.0 * float(np.mean(scale)), "%")
        per_keyframe = {}
        if not self.config.batch:
            work = np.array(self.update_work, dtype=float).reshape(-1, 2)
            per_keyframe = {"variables_relinearized": work[:, 0],
                            "variables_reeliminated": work[:, 1]}
        return Diagnostics(metrics, per_keyframe)

    # --- extras --------------------------------------------------------------------------------
    @property
    def depth_bias_m(self) -> float | None:
        """Estimated offset of the depth sensor (m, reading - true depth), None if not
        estimated (``depth_bias.estimate`` off, or no DepthPrior yet)."""
        result = self._values()
        return float(result.atVector(B)[0]) if result.exists(B) else None

    def wheel_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimated wheel scale: keyframe keys (K,) that have a state and s (K,), the
        fraction the wheels over-read (0.06 = 6 %); empty without the state (``wheel_scale.
        estimate`` off, or no wheel odometry). With a constant scale (no walk) K = 1."""
        result = self._values()
        keys = np.array(self._scale_keyframes, dtype=int)
        return keys, np.array([1.0 / float(result.atVector(S(int(k)))[0]) - 1.0 for k in keys])

    def gyro_bias(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimated gyro bias: keyframe keys (K,) that have a state and b (K, 3) in rad/s,
        body frame (the gyro reads rate + b); empty without the state (``imu.gyro_bias_state.
        estimate`` off, or no ImuSegment). With a constant bias (no walk) K = 1."""
        result = self._values()
        keys = np.array(self._bias_keyframes, dtype=int)
        return keys, np.array([result.atVector(G(int(k))) for k in keys]).reshape(-1, 3)

    def graph_error(self) -> float:
        """The graph's error 0.5 sum |whitened residual|^2 (robust: the kernels' cost) at the
        current estimate."""
        return float(self._graph.error(self._values()))

    def iterate(self) -> int:
        """One more iSAM2 update without new factors (e.g. before reading the final estimate);
        returns the number of variables it relinearised (batch mode: 0, LM iterates anyway)."""
        if self.config.batch:
            return 0
        self._result, self._marginals = None, None
        return int(self._isam.update().getVariablesRelinearized())

    @property
    def linearization_point(self) -> gtsam.Values:
        """Where iSAM2's factors are linearised (its marginals are those of the graph there);
        batch mode: the current estimate."""
        return self._values() if self.config.batch else self._isam.getLinearizationPoint()

    @property
    def graph(self) -> gtsam.NonlinearFactorGraph:
        """Every accepted factor (a copy-free view; do not modify)."""
        return self._graph

    def write_g2o(self, path: Path | str) -> None:
        """The graph's poses and pose-pose/prior factors as g2o (custom factors are not
        representable in g2o and are left out by gtsam.writeG2o; the gyro's rotation-only
        factors are EDGE_SE3 with zero translation information, or, with the gyro-bias state,
        custom factors and left out)."""
        gtsam.writeG2o(self._graph, self._values(), str(path))

    # --- internals -----------------------------------------------------------------------------
    def _new_isam(self) -> gtsam.ISAM2:
        isam = gtsam.ISAM2(isam2_params(self.config))
        # When iSAM2 (C++) linearises a CustomFactor, pybind11 hands the Python callback its
        # linearisation point; a Values that no Python object wraps is COPIED for every call,
        # O(variables) per factor evaluation: the update time grew linearly with the mission
        # (benchmarks/backend, section 3). Holding a Python reference to that Values (an
        # ISAM2 member, stable for the object's life) makes pybind11 pass it by reference.
        self._theta = isam.getLinearizationPoint()
        return isam

    def _between(self, c: Odometry | LoopClosure, keyframe: Keyframe | None,
                 graph: gtsam.NonlinearFactorGraph, values: gtsam.Values
                 ) -> gtsam.NonlinearFactor:
        """The factor of a relative pose: robust for loop closures and ``robust_sources``,
        the wheels' un-scaled by their scale state when it is estimated (only while their
        keyframe is added: ``keyframe``)."""
        cfg = (self.config.loop_closure_robust if isinstance(c, LoopClosure) else
               self.config.robust if c.source in self.config.robust_sources else None)
        scale = None if keyframe is None else self._wheel_scale_key(c, keyframe, graph, values)
        cov = c.cov if scale is None else self._wheel_white_cov(c)
        noise = gaussian(cov) if cfg is None else robust(gaussian(cov), cfg)
        if scale is None:
            return gtsam.BetweenFactorPose3(X(c.key1), X(c.key2), gtsam.Pose3(c.b1Tb2), noise)
        return factors.scaled_between_factor(X(c.key1), X(c.key2), scale, c.b1Tb2, noise)

    def _warn(self, key: int, factor: str, message: str) -> None:
        self._warnings.append(BackendWarning(key, factor, message))

    def _dangling(self, c: Constraint, k: int | None) -> str | None:
        """Why ``c`` cannot join the graph while keyframe ``k`` is added (None: among the
        keyframes already added), or None."""
        keys = [getattr(c, a) for a in ("key1", "key2", "key") if hasattr(c, a)]
        missing = [key for key in keys if key != k and key not in self._keys]
        if missing:
            return f"refers to unknown keyframe(s) {missing}"
        if isinstance(c, Odometry | LoopClosure | ImuSegment) and c.key1 == c.key2:
            return "relative constraint from a keyframe to itself"
        if k is not None and k not in keys:
            return f"does not involve the keyframe being added ({k})"
        return None

    def _pose_of(self, key: int) -> np.ndarray:
        if self._result is not None:
            return self._result.atPose3(X(key)).matrix()
        if self.config.batch:  # LM starts from the chained initial guesses
            return self._initial.atPose3(X(key)).matrix()
        return self._isam.calculateEstimatePose3(X(key)).matrix()

    def _predict(self, k: int, constraints: Sequence[Constraint]) -> np.ndarray:
        """Initial guess of keyframe k: previous pose composed with the preferred odometry."""
        odo = [c for c in constraints if isinstance(c, Odometry | LoopClosure) and c.key2 == k]
        rank = {s: i for i, s in enumerate(SOURCE_PREFERENCE)}
        odo.sort(key=lambda c: (isinstance(c, LoopClosure), rank.get(getattr(c, "source", ""),
                                                                       len(rank))))
        if odo:
            return self._pose_of(odo[0].key1) @ odo[0].b1Tb2
        if self._keyframes:
            return self._pose_of(self._keyframes[-1].key)
        return np.eye(4)

    def _depth_bias_key(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values
                        ) -> int | None:
        """B if the offset is estimated; created with its prior at the first DepthPrior."""
        cfg = self.config.depth_bias
        if not cfg.estimate:
            return None
        if not (self._initial.exists(B) or values.exists(B)):
            values.insert(B, np.array([cfg.prior_m]))
            graph.add(gtsam.PriorFactorVector(B, np.array([cfg.prior_m]),
                                              gtsam.noiseModel.Isotropic.Sigma(1, cfg.sigma_m)))
        return B

    def _wheel_scale_key(self, c: Constraint, keyframe: Keyframe,
                         graph: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> int | None:
        """The scale state of a "wheels" Odometry added with ``keyframe`` (None: not scaled).

        S(k) is made at the first such factor of keyframe k: with the prior if it is the
        first, else starting at the latest state's estimate and linked to it by the random
        walk over the time between them; each with the bound. Without a walk the first state
        is the only one. The state is the ratio r = 1 / (1 + s); the config's numbers are on s
        (prior sigma and walk to first order: dr = -ds / (1 + s)^2).
        """
        cfg = self.config.wheel_scale
        if not (cfg.estimate and isinstance(c, Odometry) and c.source == WHEEL_SOURCE):
            return None
        if self._scale_last is not None and cfg.random_walk_sigma_per_sqrt_s == 0.0:
            return self._scale_last[0]  # one constant per mission
        key = S(keyframe.key)
        if values.exists(key):
            return key
        graph.add(factors.interval_factor(key, 1.0 / (1.0 + cfg.bound), 1.0 / (1.0 - cfg.bound),
                                          cfg.bound_sigma))
        if self._scale_last is None:
            r0 = np.array([1.0 / (1.0 + cfg.prior_mean)])
            values.insert(key, r0)
            graph.add(gtsam.PriorFactorVector(key, r0, gtsam.noiseModel.Isotropic.Sigma(
                1, cfg.prior_sigma * r0[0] ** 2)))
            return key
        last, t_last = self._scale_last
        values.insert(key, self._vector_of(last))
        sigma = (cfg.random_walk_sigma_per_sqrt_s * np.sqrt(max(keyframe.t_s - t_last, 1e-6))
                 / (1.0 + cfg.prior_mean) ** 2)
        graph.add(gtsam.BetweenFactorVector(last, key, np.zeros(1),
                                            gtsam.noiseModel.Isotropic.Sigma(1, sigma)))
        return key

    def _wheel_white_cov(self, c: Odometry) -> np.ndarray:
        """The wheel covariance with the creep floor replaced (``wheels.white_wheel_cov``)."""
        return white_wheel_cov(c, self.config.wheel_scale)

    def _gyro_bias_key(self, keyframe: Keyframe, graph: gtsam.NonlinearFactorGraph,
                       values: gtsam.Values) -> int:
        """The gyro-bias state of the gyro factors added with ``keyframe``.

        G(k) is made at the first ImuSegment of keyframe k: with the prior (mean 0) if it is
        the first, else starting at the latest state's estimate and linked to it by the random
        walk over the time between them. Without a walk the first state is the only one.
        """
        cfg = self.config.imu.gyro_bias_state
        if self._bias_last is not None and cfg.random_walk_deg_h_per_sqrt_s == 0.0:
            return self._bias_last[0]  # one constant per mission
        key = G(keyframe.key)
        if values.exists(key):
            return key
        if self._bias_last is None:
            values.insert(key, np.zeros(3))
            graph.add(gtsam.PriorFactorVector(key, np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(
                3, np.deg2rad(cfg.prior_sigma_deg_h) / 3600.0)))
            return key
        last, t_last = self._bias_last
        values.insert(key, self._vector_of(last))
        sigma = (np.deg2rad(cfg.random_walk_deg_h_per_sqrt_s) / 3600.0
                 * np.sqrt(max(keyframe.t_s - t_last, 1e-6)))
        graph.add(gtsam.BetweenFactorVector(last, key, np.zeros(3),
                                            gtsam.noiseModel.Isotropic.Sigma(3, sigma)))
        return key

    def _vector_of(self, key: int) -> np.ndarray:
        if self._result is not None:
            return np.asarray(self._result.atVector(key))
        if self.config.batch:
            return np.asarray(self._initial.atVector(key))
        return np.asarray(self._isam.calculateEstimateVector(key))

    def _fallback_prior(self, k: int, guess: np.ndarray) -> gtsam.NonlinearFactor:
        sig = np.array([self.config.fallback_sigma_rad] * 3 + [self.config.fallback_sigma_m] * 3)
        return gtsam.PriorFactorPose3(X(k), gtsam.Pose3(guess),
                                      gtsam.noiseModel.Diagonal.Sigmas(sig))

    def _add_imu(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values,
                 seg: ImuSegment, keyframe: Keyframe) -> None:
        """The gyro rotation (with the bias state if estimated) and the gravity direction."""
        cfg = self.config.imu
        state = cfg.gyro_bias_state
        bias_deg_h = state.residual_deg_h if state.estimate else cfg.gyro_bias_deg_h
        pre = preintegrate_rotation(seg, np.deg2rad(cfg.gyro_noise_deg_s_rthz),
                                    np.deg2rad(bias_deg_h) / 3600.0)
        if state.estimate:
            graph.add(factors.gyro_bias_rotation_factor(
                X(seg.key1), X(seg.key2), self._gyro_bias_key(keyframe, graph, values),
                pre.b1Rb2, pre.d_rot_d_bias, pre.cov))
        else:
            graph.add(factors.rotation_between_factor(X(seg.key1), X(seg.key2), pre.b1Rb2,
                                                      pre.cov))
        if cfg.gravity and pre.up_b2 is not None and pre.dynamic_mps2 <= cfg.max_dynamic_mps2:
            graph.add(factors.gravity_factor(X(seg.key2), pre.up_b2,
                                             np.deg2rad(cfg.gravity_sigma_deg)))

    def _add_landmark(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values,
                      obs: LandmarkObservation, wTb: np.ndarray) -> None:
        noise = robust(gaussian(obs.cov), self.config.landmark_robust)
        j = self._landmarks.get(obs.landmark_id)
        if j is None:
            # First sighting: the point at (bearing, range) in the sonar plane (elevation 0),
            # held by a weak prior because one bearing-range leaves the elevation free.
            j = self._landmarks[obs.landmark_id] = len(self._landmarks)
            p_s = obs.range_m * np.array([np.cos(obs.bearing_rad), np.sin(obs.bearing_rad), 0.0])
            w_l = (wTb @ self.bTs @ np.append(p_s, 1.0))[:3]
            values.insert(L(j), w_l)
            graph.add(gtsam.PriorFactorPoint3(L(j), w_l, gtsam.noiseModel.Isotropic.Sigma(
                3, self.config.landmark_prior_sigma_m)))
        graph.add(factors.bearing_range_factor(X(obs.key), L(j), self.bTs, obs.bearing_rad,
                                               obs.range_m, noise))

    def _commit(self, k: int, new: gtsam.NonlinearFactorGraph, values: gtsam.Values,
                guess: np.ndarray | None, names: list[str]) -> None:
        """Update with keyframe k's factors (guess: its initial pose) or, with guess None,
        with more factors among the added keyframes (``extend``, counted with keyframe k); on
        a failure roll the new factors back and keep a new keyframe by a weak prior."""
        self._result, self._marginals = None, None
        start = time.perf_counter()
        work = (0, 0)
        if self.config.batch:
            self._append(new, values)
        else:
            try:
                results = [self._isam.update(new, values)]
                for _ in range(self.config.updates_per_keyframe - 1):
                    results.append(self._isam.update())
                self._append(new, values)
                work = (sum(r.getVariablesRelinearized() for r in results),
                        sum(r.getVariablesReeliminated() for r in results))
            except RuntimeError as exc:  # gtsam's IndeterminantLinearSystemException et al.
                first = _first_paragraph(exc)
                self._warn(k, ", ".join(names) or "keyframe", f"update failed ({first}); its "
                           "factors were dropped" + ("" if guess is None else
                                                     " and it is kept by a weak prior"))
                try:
                    self._rebuild()
                except RuntimeError as again:
                    raise HullSlamError(
                        f"isam2: keyframe {k}'s update failed ({first}), and rebuilding the "
                        f"graph without its factors failed too ({_first_paragraph(again)}): "
                        "the factors accepted so far are indeterminate when eliminated "
                        "afresh; the run stops here") from again
                if guess is not None:
                    fallback = gtsam.NonlinearFactorGraph()
                    fallback.add(self._fallback_prior(k, guess))
                    only_pose = gtsam.Values()
                    only_pose.insert(X(k), gtsam.Pose3(guess))
                    self._isam.update(fallback, only_pose)
                    self._append(fallback, only_pose)
        elapsed = time.perf_counter() - start
        if guess is None:  # counted with the keyframe whose stages found them
            self.update_times_s[-1] += elapsed
            self.update_work[-1] = (self.update_work[-1][0] + work[0],
                                    self.update_work[-1][1] + work[1])
        else:
            self.update_times_s.append(elapsed)
            self.update_work.append(work)

    def _append(self, new: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> None:
        self._graph.push_back(new)
        self._initial.insert(values)

    def _rebuild(self) -> None:
        """A fresh iSAM2 from the accepted factors, at the last good estimate of their
        variables (a failed update may already hold the rolled-back keyframe's: they go)."""
        try:
            current = self._isam.calculateEstimate()
            for key in current.keys():
                if not self._initial.exists(key):
                    current.erase(key)
        except RuntimeError:
            current = self._initial
        self._isam = self._new_isam()
        self._isam.update(self._graph, current)

    def _levenberg_marquardt(self) -> gtsam.Values:
        """Batch LM over every factor from the initial guesses, GTSAM's optimize() loop run
        here: holding a Python reference to the optimizer's current values lets pybind11 pass
        them to the custom factors by reference instead of copying them into every call (as
        for iSAM2, ``_new_isam``); the trial values of each step are still copied. Same
        iterates as optimize(), ~2x faster (benchmarks/backend/README.md, 3a)."""
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(100)
        params.setRelativeErrorTol(1e-10)
        params.setAbsoluteErrorTol(1e-12)
        optimizer = gtsam.LevenbergMarquardtOptimizer(self._graph, self._initial, params)
        while True:
            current = optimizer.values()  # noqa: F841 -- the reference pybind11 finds
            before = optimizer.error()
            optimizer.iterate()
            after = optimizer.error()
            if (optimizer.iterations() >= params.getMaxIterations() or not math.isfinite(after)
                    or gtsam.checkConvergence(params.getRelativeErrorTol(),
                                              params.getAbsoluteErrorTol(),
                                              params.getErrorTol(), before, after)):
                return optimizer.values()

    def _values(self) -> gtsam.Values:
        if self._result is None:
            if self.config.batch:
                self._result = self._levenberg_marquardt()
            else:
                self._result = self._isam.calculateEstimate()
        return self._result
