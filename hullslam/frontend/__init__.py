"""Front-ends: turn measurements into constraints (sonar registration and odometry, ...).

Front-ends never import gtsam and never plot; they return frozen dataclasses. Each source of
constraints follows ``base.Frontend``; ``FRONTENDS`` holds the built-ins and every entry point
of the group ``hullslam.frontends`` (see ``hullslam.plugins``).
"""

from hullslam.frontend.base import Frontend, FrontendContext, FrontendSummary, Table
from hullslam.frontend.imu import ImuFrontend
from hullslam.frontend.objects.stage import LoopClosureFrontend, ObjectsFrontend
from hullslam.frontend.priors import DepthFrontend, HullSurfaceFrontend
from hullslam.frontend.sonar_odometry import SonarFrontend
from hullslam.frontend.wheel_odometry import DeadReckoningFrontend, WheelsFrontend
from hullslam.plugins import Registry

# Short names (the ``sources:`` switches) -> front-ends, in the order a back-end receives a
# keyframe's constraints (after the start prior): built-ins, then plug-ins.
FRONTENDS: Registry[Frontend] = Registry(
    (SonarFrontend, WheelsFrontend, DeadReckoningFrontend, ImuFrontend, DepthFrontend,
     HullSurfaceFrontend, ObjectsFrontend, LoopClosureFrontend), "hullslam.frontends")

__all__ = ["FRONTENDS", "Frontend", "FrontendContext", "FrontendSummary", "Table"]
