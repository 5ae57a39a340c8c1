"""The Backend protocol, shared by every back-end (iSAM2, particle filter, baselines)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from hullslam import HullSlamError
from hullslam.config.schema import RobotConfig, SensorsConfig
from hullslam.constraints import Constraint, Keyframe
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.types import Metric


@dataclass(frozen=True)
class Estimate:
    """A back-end's current estimate.

    keys: (K,) keyframe keys in time order; t_s: (K,) s; wTb: (K, 4, 4) body poses in the world
    frame; landmarks: landmark id -> position (3,) in the world frame; landmark_cov: id ->
    its covariance (3, 3) in m^2 in the world frame, for the landmarks a back-end gives one.
    """

    keys: np.ndarray
    t_s: np.ndarray
    wTb: np.ndarray
    landmarks: dict[str, np.ndarray] = field(default_factory=dict)
    landmark_cov: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class BackendWarning:
    """Something a back-end skipped or patched instead of failing the run.

    key: the keyframe being added; factor: the constraint type (and source) at fault.
    """

    key: int
    factor: str
    message: str

    def __str__(self) -> str:
        return f"keyframe {self.key}, {self.factor}: {self.message}"


@dataclass(frozen=True)
class BackendContext:
    """What a back-end knows of the mission besides its constraints, given at construction.

    rng: the back-end's own random stream, derived from the experiment's seed (a sampling
    back-end draws only from it: same seed, same bits). hull: the ship hull when known (the
    world frame is then the ship frame; else the plate frame). bTs: the sonar in the body frame
    (4, 4). objects: the a-priori object map (objects.yaml) in the hull chart. robot, sensors:
    the recording's calibration and sensor specifications (robot.yaml), the one source of the
    estimator's noise defaults.
    """

    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    hull: Hull | None = None
    bTs: np.ndarray = field(default_factory=lambda: np.eye(4))
    objects: tuple[HullObject, ...] = ()
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)


@dataclass(frozen=True)
class Diagnostics:
    """What a back-end reports about itself beyond its estimate.

    metrics: scalars for metrics.json (an estimated sensor offset, a particle filter's mean
    effective sample size, ...). per_keyframe: series of one value per added keyframe, in key
    order, written to diagnostics.csv (relinearised variables, effective sample size, ...).
    estimates: other estimates than ``estimate()`` by name (a particle filter's best particle:
    "best"), each written as trajectory_NAME.tum. filtered: each keyframe's pose as the
    back-end held it when the keyframe was added (a filter's, before any later measurement),
    whose NEES against the truth joins diagnostics.csv. associations: a back-end's own data
    association, one (keyframe, the observation's landmark_id, the landmark of ``estimate()``
    it gave it or None) per LandmarkObservation in the order added, scored against the ids
    (associations.csv; pairwise precision and recall in metrics).
    """

    metrics: dict[str, Metric] = field(default_factory=dict)
    per_keyframe: dict[str, np.ndarray] = field(default_factory=dict)
    estimates: dict[str, Estimate] = field(default_factory=dict)
    filtered: FilteredPoses | None = None
    associations: tuple[tuple[int, str, str | None], ...] = ()


@dataclass(frozen=True)
class FilteredPoses:
    """Keyframe poses as they were estimated when each keyframe was added, in key order:
    wTb (K, 4, 4) in the world frame and their covariances cov (K, 6, 6) in the body frame,
    GTSAM's tangent order (rotation first)."""

    wTb: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class SourceUse:
    """Which front-ends a configured back-end takes.

    only: the switchable sources it takes (None: every source whose constraint types it
    supports). own: front-ends it needs whatever the switches say (the dead-reckoning baseline
    builds its own odometry from the raw wheel and gyro streams).
    """

    only: frozenset[str] | None = None
    own: frozenset[str] = frozenset()


class Backend(Protocol):
    """Keyframes arrive in time order with their constraints; the estimate is there any time.

    ``supports`` lists the constraint types the back-end uses; start-up checks that every
    constraint a configured front-end produces is supported, so nothing is dropped silently.
    ``Config`` is its config model: a ``config.backend.BackendConfigBase`` whose ``name`` is a
    Literal of the registry name.
    """

    name: ClassVar[str]
    supports: ClassVar[frozenset[type]]
    Config: ClassVar[type]

    @classmethod
    def create(cls, config: Any, context: BackendContext) -> Backend:
        """The back-end for ``config`` (an instance of ``Config``) on the mission ``context``."""
        ...

    @classmethod
    def source_use(cls, config: Any) -> SourceUse:
        """The front-ends this configuration takes."""
        ...

    def add(self, keyframe: Keyframe, constraints: Sequence[Constraint]) -> None:
        """Add keyframe k with the constraints that end at it (priors on k, k-1 -> k, ...)."""
        ...

    def extend(self, constraints: Sequence[Constraint]) -> None:
        """Add constraints among keyframes already added (a loop closure or a landmark
        observation that a stage found after reading the estimate at keyframe k)."""
        ...

    def estimate(self) -> Estimate:
        """The current estimate of every keyframe so far."""
        ...

    def pose(self, key: int) -> np.ndarray:
        """Keyframe ``key``'s pose wTb (4, 4) in the world frame, as ``estimate()`` has it,
        without making the whole estimate (a stage reads a few poses per keyframe: this keeps
        its cost flat however long the mission). Raises HullSlamError for an unknown key."""
        ...

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        """Landmark ``landmark_id``'s world position (3,), as ``estimate().landmarks`` has
        it, or None when the back-end holds no such landmark."""
        ...

    def marginal_covariance(self, key: int) -> np.ndarray:
        """Marginal covariance (6, 6) of keyframe ``key``'s pose, rotation first, in the
        body frame (GTSAM's Pose3 convention: wTb Exp(xi))."""
        ...

    def diagnostics(self) -> Diagnostics:
        """What the back-end reports for metrics.json and diagnostics.csv."""
        ...

    @property
    def warnings(self) -> list[BackendWarning]:
        """What was skipped or patched so far (NaN input, unconstrained keyframes, ...)."""
        ...


def check_supported(backend: type[Backend], produced: set[type]) -> None:
    """Refuse a configuration whose front-ends produce constraints the back-end would drop."""
    dropped = sorted(t.__name__ for t in produced - backend.supports)
    if dropped:
        raise HullSlamError(
            f"backend.name: '{backend.name}' does not use {', '.join(dropped)} that the "
            f"configured front-ends produce; disable those front-ends or choose another back-end"
        )


def invalid_reason(constraint: Constraint) -> str | None:
    """Why a constraint cannot be used (NaN/inf values, non-positive covariance), or None."""
    for name, value in vars(constraint).items():
        if isinstance(value, np.ndarray | float) and not np.all(np.isfinite(value)):
            return f"non-finite {name}"
    cov = getattr(constraint, "cov", None)
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        if np.abs(cov - cov.T).max() > 1e-12 * max(1.0, float(np.abs(cov).max())):
            return "covariance not symmetric"
        try:  # Cholesky succeeds exactly for positive definite matrices
            np.linalg.cholesky(0.5 * (cov + cov.T))
        except np.linalg.LinAlgError:
            return "covariance not positive definite"
    for name in ("sigma_m", "sigma_height_m", "sigma_tilt_rad"):
        if getattr(constraint, name, 1.0) <= 0.0:
            return f"{name} not positive"
    return None


def describe(constraint: Constraint) -> str:
    """Short name of a constraint for messages: type, source and keys."""
    name = type(constraint).__name__
    source = getattr(constraint, "source", None)
    keys = [getattr(constraint, k) for k in ("key1", "key2", "key") if hasattr(constraint, k)]
    return f"{name}{f'[{source}]' if source else ''}({', '.join(map(str, keys))})"
