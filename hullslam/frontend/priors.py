"""Per-keyframe priors: the depth sensor's reading, and the hull surface the robot sits on."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from hullslam.constraints import Constraint, DepthPrior, HullSurfacePrior, Keyframe
from hullslam.frontend.base import FrontendContext, FrontendSummary
from hullslam.frontend.history import SensorHistory
from hullslam.measurements import DepthSeries, Measurement


class DepthFrontend:
    """The "depth" source: the depth reading interpolated at each keyframe, as a DepthPrior of
    the sensor at its lever arm. Its sigma is ``sources.depth_sigma_m``, else the sensor's
    white noise from the specification (robot.yaml ``sensors.depth.accuracy_fs_pct`` of
    ``full_scale_m``)."""

    name: ClassVar[str] = "depth"
    produces: ClassVar[frozenset[type]] = frozenset({DepthPrior})
    needs: ClassVar[frozenset[str]] = frozenset({"depth", "hull"})  # depth is -z of the ship
    Config: ClassVar[type | None] = None
    config_key: ClassVar[str | None] = None
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self, context: FrontendContext) -> None:
        spec = context.sensors.depth
        given = getattr(context.sources, "depth_sigma_m", None)
        self.sigma_m = spec.accuracy_fs_pct / 100.0 * spec.full_scale_m if given is None \
            else given
        self.lever_b = np.asarray(context.depth_lever_b, dtype=float)
        self.history = SensorHistory()

    @classmethod
    def create(cls, config: None, context: FrontendContext) -> DepthFrontend:
        return cls(context)

    def push(self, m: Measurement) -> None:
        if isinstance(m, DepthSeries):
            self.history.push(m)

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        d = self.history.depth
        if d is None:
            return []
        depth = float(np.interp(keyframe.t_s, d.t, d.depth))
        self.history.forget(keyframe.t_s)
        return [DepthPrior(keyframe.key, depth, self.sigma_m, self.lever_b)]

    def summary(self) -> FrontendSummary:
        return FrontendSummary()


class HullSurfaceFrontend:
    """The "hull_surface" source: at every keyframe, the body origin on the hull surface and
    body z along its normal (``sources.hull_height_sigma_m``, ``hull_tilt_sigma_deg``)."""

    name: ClassVar[str] = "hull_surface"
    produces: ClassVar[frozenset[type]] = frozenset({HullSurfacePrior})
    needs: ClassVar[frozenset[str]] = frozenset({"hull"})
    Config: ClassVar[type | None] = None
    config_key: ClassVar[str | None] = None
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self, context: FrontendContext) -> None:
        self.sigma_height_m = context.sources.hull_height_sigma_m
        self.sigma_tilt_rad = math.radians(context.sources.hull_tilt_sigma_deg)

    @classmethod
    def create(cls, config: None, context: FrontendContext) -> HullSurfaceFrontend:
        return cls(context)

    def push(self, m: Measurement) -> None:
        pass

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        return [HullSurfacePrior(keyframe.key, self.sigma_height_m, self.sigma_tilt_rad)]

    def summary(self) -> FrontendSummary:
        return FrontendSummary()
