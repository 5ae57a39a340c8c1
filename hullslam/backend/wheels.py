"""The wheels' creep as a back-end state: the covariance a wheel odometry keeps (numpy only).

The wheel front-end's covariance carries a floor for the uncalibrated creep (6 % of the
distance and of the angle turned); a back-end that estimates the creep as a state (iSAM2's
scale variables, the particle filter's per-particle scale) takes that part over and keeps only
the residual floor the state cannot follow (``WheelScaleConfig``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hullslam import HullSlamError
from hullslam.config.backend import WheelScaleConfig
from hullslam.constraints import Odometry


def white_wheel_cov(c: Odometry, cfg: WheelScaleConfig) -> np.ndarray:
    """The wheel covariance (6, 6) with the front-end's creep floor replaced by the residual
    ones (see WheelScaleConfig): x, y (tangent 3, 4) by the chord, yaw (2) by the net turn
    (``residual_turn_floor_frac``), which never exceed the distance and the angle the
    front-end used.

    Raises:
        HullSlamError: the result is not positive definite (``frontend_floor_frac`` is more
            than the front-end's floor).
    """
    drop = cfg.frontend_floor_frac ** 2 - cfg.residual_floor_frac ** 2
    drop_turn = cfg.frontend_floor_frac ** 2 - cfg.residual_turn_floor_frac ** 2
    T = np.asarray(c.b1Tb2, dtype=float)
    chord2 = float(T[0, 3] ** 2 + T[1, 3] ** 2)
    turn2 = float(np.sum(Rotation.from_matrix(T[:3, :3]).as_rotvec() ** 2))
    cov = np.array(c.cov, dtype=float)
    cov[3, 3] -= drop * chord2
    cov[4, 4] -= drop * chord2
    cov[2, 2] -= drop_turn * turn2
    if np.min(np.linalg.eigvalsh(0.5 * (cov + cov.T))) <= 0.0:
        raise HullSlamError(
            f"backend.wheel_scale.frontend_floor_frac: {cfg.frontend_floor_frac} is more "
            f"than the creep floor in the wheel odometry {c.key1} -> {c.key2}; set it to "
            "the front-end's WheelModel.floor_frac")
    return cov
