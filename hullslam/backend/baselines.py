"""Baselines: chain one odometry source (odometry_only) or the current system (dead_reckoning).

Neither optimises: each keyframe is the previous one composed with its odometry, and the
covariance is propagated in the body frame, cov_k = Ad(D^-1) cov_k-1 Ad(D^-1)^T + cov_D with
D = b1Tb2 (GTSAM's Pose3 convention: wTb Exp(xi), rotation first). They support the start
prior and odometry only, and take one odometry source by design (``source_use``); the pipeline
gives them nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from hullslam import HullSlamError
from hullslam.backend.base import (
    BackendContext,
    BackendWarning,
    Diagnostics,
    Estimate,
    SourceUse,
    describe,
    invalid_reason,
)
from hullslam.config.backend import DeadReckoningConfig, OdometryOnlyConfig
from hullslam.constraints import Constraint, Keyframe, Odometry, PosePrior
from hullslam.geometry.se3 import adjoint, inverse

FALLBACK_SIGMAS = np.array([0.5, 0.5, 0.5, 5.0, 5.0, 5.0])  # rad, m: a keyframe not chained
# The front-end of the current system (thesis eq. 7-1: min of the wheel speeds, gyro heading),
# which the dead-reckoning baseline needs whatever the source switches say.
OWN_SOURCE = "dead_reckoning"


class OdometryOnly:
    """Chain the Odometry constraints of one source from the first pose prior."""

    name: ClassVar[str] = "odometry_only"
    supports: ClassVar[frozenset[type]] = frozenset({PosePrior, Odometry})
    Config: ClassVar[type] = OdometryOnlyConfig

    def __init__(self, config: OdometryOnlyConfig | None = None) -> None:
        self.source = (config or OdometryOnlyConfig()).source
        self._keys: list[int] = []
        self._t: list[float] = []
        self._poses: dict[int, np.ndarray] = {}
        self._covs: dict[int, np.ndarray] = {}
        self._warnings: list[BackendWarning] = []

    @classmethod
    def create(cls, config: OdometryOnlyConfig, context: BackendContext) -> OdometryOnly:
        return cls(config)

    @classmethod
    def source_use(cls, config: OdometryOnlyConfig) -> SourceUse:
        if config.source == OWN_SOURCE:
            return SourceUse(only=frozenset(), own=frozenset({OWN_SOURCE}))
        return SourceUse(only=frozenset({config.source}))

    @property
    def warnings(self) -> list[BackendWarning]:
        return list(self._warnings)

    def add(self, keyframe: Keyframe, constraints: Sequence[Constraint]) -> None:
        k = keyframe.key
        if self._keys and k <= self._keys[-1]:
            raise HullSlamError(f"backend: keyframe {k} after {self._keys[-1]}; keys must "
                                "increase")
        pose = cov = None
        for c in constraints:
            problem = invalid_reason(c)
            if problem:
                self._warnings.append(BackendWarning(k, describe(c), f"{problem}; skipped"))
            elif isinstance(c, PosePrior) and c.key == k:
                pose, cov = np.asarray(c.wTb, dtype=float), np.asarray(c.cov, dtype=float)
            elif (pose is None and isinstance(c, Odometry) and c.source == self.source
                  and c.key2 == k and c.key1 in self._poses):
                D = np.asarray(c.b1Tb2, dtype=float)
                A = adjoint(inverse(D))
                pose = self._poses[c.key1] @ D
                cov = A @ self._covs[c.key1] @ A.T + np.asarray(c.cov, dtype=float)
            elif not isinstance(c, Odometry | PosePrior):
                raise HullSlamError(f"backend: '{self.name}' does not use {describe(c)}")
        if pose is None:
            self._warnings.append(BackendWarning(
                k, "keyframe", f"no '{self.source}' odometry from a known keyframe nor a pose "
                "prior; the previous pose is held with a large covariance"))
            prev = self._keys[-1] if self._keys else None
            pose = self._poses[prev] if prev is not None else np.eye(4)
            cov = (self._covs[prev] if prev is not None else 0.0) + np.diag(FALLBACK_SIGMAS ** 2)
        self._keys.append(k)
        self._t.append(keyframe.t_s)
        self._poses[k], self._covs[k] = pose, 0.5 * (cov + cov.T)

    def extend(self, constraints: Sequence[Constraint]) -> None:
        if constraints:
            raise HullSlamError(f"backend: '{self.name}' chains odometry as it arrives; it "
                                f"takes no constraints on keyframes already added "
                                f"({describe(constraints[0])})")

    def estimate(self) -> Estimate:
        wTb = np.array([self._poses[k] for k in self._keys]).reshape(-1, 4, 4)
        return Estimate(np.array(self._keys, dtype=int), np.array(self._t), wTb)

    def pose(self, key: int) -> np.ndarray:
        if key not in self._poses:
            raise HullSlamError(f"backend: no keyframe {key}")
        return self._poses[key].copy()

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        return None  # odometry only: no landmarks

    def diagnostics(self) -> Diagnostics:
        return Diagnostics()

    def marginal_covariance(self, key: int) -> np.ndarray:
        if key not in self._covs:
            raise HullSlamError(f"backend: no keyframe {key}")
        return self._covs[key].copy()


class DeadReckoning(OdometryOnly):
    """The current system: chains the "dead_reckoning" odometry (thesis eq. 7-1, min of the
    three wheel speeds, gyro heading) made by ``frontend.wheel_odometry.dead_reckoning_odometry``.
    """

    name: ClassVar[str] = "dead_reckoning"
    Config: ClassVar[type] = DeadReckoningConfig

    def __init__(self, config: DeadReckoningConfig | None = None) -> None:
        super().__init__(OdometryOnlyConfig(source=OWN_SOURCE))

    @classmethod
    def create(cls, config: DeadReckoningConfig, context: BackendContext) -> DeadReckoning:
        return cls(config)

    @classmethod
    def source_use(cls, config: DeadReckoningConfig) -> SourceUse:
        return SourceUse(only=frozenset(), own=frozenset({OWN_SOURCE}))
