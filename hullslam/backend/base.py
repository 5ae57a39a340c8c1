"""The Backend protocol, shared by every back-end (iSAM2, particle filter, baselines)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np

from hullslam import HullSlamError
from hullslam.constraints import Constraint, Keyframe


@dataclass(frozen=True)
class Estimate:
    """A back-end's current estimate.

    keys: (K,) keyframe keys in time order; t_s: (K,) s; wTb: (K, 4, 4) body poses in the world
    frame; landmarks: landmark id -> position (3,) in the world frame.
    """

    keys: np.ndarray
    t_s: np.ndarray
    wTb: np.ndarray
    landmarks: dict[str, np.ndarray] = field(default_factory=dict)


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


class Backend(Protocol):
    """Keyframes arrive in time order with their constraints; the estimate is there any time.

    ``supports`` lists the constraint types the back-end uses; configuration checks that every
    constraint a front-end produces is supported, so nothing is dropped silently.
    """

    name: ClassVar[str]
    supports: ClassVar[frozenset[type]]

    def add(self, keyframe: Keyframe, constraints: Sequence[Constraint]) -> None:
        """Add keyframe k with the constraints that end at it (priors on k, k-1 -> k, ...)."""
        ...

    def estimate(self) -> Estimate:
        """The current estimate of every keyframe so far."""
        ...

    def marginal_covariance(self, key: int) -> np.ndarray:
        """Marginal covariance (6, 6) of keyframe ``key``'s pose, rotation first."""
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
