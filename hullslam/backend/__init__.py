"""Back-ends: estimate the trajectory (and landmarks) from keyframes and their constraints.

Entry point for the pipeline::

    backend = make_backend(config.backend, context)   # BackendContext: hull, bTs, map, rng
    check_supported(type(backend), produced_constraint_types)   # at start-up
    for keyframe, constraints in stream:      # time order, keys 0, 1, 2, ...
        backend.add(keyframe, constraints)    # constraints that END at this keyframe:
                                              # priors on k, odometry/IMU k-1 -> k, loops j -> k
        backend.marginal_covariance(k)        # for stages that gate on the uncertainty
        backend.extend(more)                  # what such a stage found among added keyframes
    estimate = backend.estimate()             # any time; backend.warnings says what was skipped

Registered back-ends: the built-ins below and every entry point of the group
``hullslam.backends`` (``name = "package.module:BackendClass"``), so another package adds a
back-end without editing this one. A back-end class follows ``base.Backend``: its ``Config``
model (a pydantic model with ``name: Literal["its name"]``) joins the experiment schema.
"""

from __future__ import annotations

from hullslam.backend.base import (
    Backend,
    BackendContext,
    BackendWarning,
    Diagnostics,
    Estimate,
    FilteredPoses,
    SourceUse,
    check_supported,
)
from hullslam.backend.baselines import DeadReckoning, OdometryOnly
from hullslam.backend.isam2 import Isam2Backend
from hullslam.backend.particle_filter import ParticleFilter
from hullslam.config.backend import Isam2Config
from hullslam.plugins import Registry

# Short names (``backend: {name: ...}``) -> implementations: built-ins, then plug-ins.
BACKENDS: Registry[Backend] = Registry((Isam2Backend, DeadReckoning, OdometryOnly,
                                        ParticleFilter), "hullslam.backends")


def make_backend(config=None, context: BackendContext | None = None) -> Backend:
    """A back-end from its config (default: iSAM2) on the mission ``context`` (default: no
    hull, sonar at the body origin, no map, seed 0)."""
    config = config or Isam2Config()
    return BACKENDS[config.name].create(config, context or BackendContext())


__all__ = ["BACKENDS", "Backend", "BackendContext", "BackendWarning", "Diagnostics",
           "Estimate", "FilteredPoses", "SourceUse", "check_supported", "make_backend"]
