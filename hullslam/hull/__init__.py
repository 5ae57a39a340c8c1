"""The hull world: parametric hull surface with its chart (s, g), and the objects on it."""

from hullslam.hull.surface import Hull

__all__ = ["Hull"]
