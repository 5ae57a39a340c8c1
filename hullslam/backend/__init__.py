"""Back-ends: estimate the trajectory (and landmarks) from keyframes and their constraints.

Entry point for the pipeline::

    backend = make_backend(config.backend, hull=hull, bTs=bTs)
    check_supported(type(backend), produced_constraint_types)   # at start-up
    for keyframe, constraints in stream:      # time order, keys 0, 1, 2, ...
        backend.add(keyframe, constraints)    # constraints that END at this keyframe:
                                              # priors on k, odometry/IMU k-1 -> k, loops j -> k
    estimate = backend.estimate()             # any time; backend.warnings says what was skipped

Constraints come from the front-ends (numpy only): ``frontend.wheel_odometry.wheel_odometry``
("wheels"), ``dead_reckoning_odometry`` ("dead_reckoning"), ``frontend.imu.imu_segments``, the
sonar odometry ("sonar"), DepthPrior / HullSurfacePrior per keyframe. Keyframe times come from
``frontend.wheel_odometry.select_keyframes`` with the back-end config's ``keyframes`` policy.
"""

from __future__ import annotations

import numpy as np

from hullslam.backend.base import Backend, BackendWarning, Estimate, check_supported
from hullslam.backend.baselines import DeadReckoning, OdometryOnly
from hullslam.backend.isam2 import Isam2Backend
from hullslam.config.backend import BackendConfig, Isam2Config
from hullslam.hull.surface import Hull

# Short names (``backend: {name: ...}``) -> implementations; each has from_config(config,
# hull=, bTs=) and its config model in hullslam.config.backend.
BACKENDS: dict[str, type[Backend]] = {
    "isam2": Isam2Backend,
    "dead_reckoning": DeadReckoning,
    "odometry_only": OdometryOnly,
}


def make_backend(config: BackendConfig | None = None, hull: Hull | None = None,
                 bTs: np.ndarray | None = None) -> Backend:
    """A back-end from its config (default: iSAM2). hull: the ship hull (HullSurfacePrior);
    bTs: sonar pose in the body frame (4, 4) for landmark observations."""
    config = config or Isam2Config()
    return BACKENDS[config.name].from_config(config, hull=hull, bTs=bTs)


__all__ = ["BACKENDS", "Backend", "BackendWarning", "Estimate", "check_supported",
           "make_backend"]
