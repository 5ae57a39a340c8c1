"""The hull as built: its surface's offset from the smooth parametric hull, in chart coordinates.

Real plating is not the drawing. Plates dish inwards between the frames and stiffeners that
carry them (the "hungry horse" look of an old hull), and there are dents. The offset is along
the outward normal (negative = inwards), a function of the chart (s, g):

    d(s, g) = -a_ij sin(pi u) sin(pi v) - sum_k depth_k exp(-|p - c_k|^2 / (2 radius_k^2))

with u, v the position inside panel (i, j) of ``panel_length_m`` x ``panel_width_m`` (frames
from ``s0_m``, stiffeners from g = 0) and a_ij the panel's own dishing depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError

PANEL_TABLE = 4096  # panel dishing depths, looked up by a hash of the panel index
DENT_REACH = 3.5  # a dent is evaluated within this many radii of its centre


@dataclass(frozen=True)
class HullDeviation:
    """Offset of the as-built surface from the smooth hull along the outward normal, m.

    Attributes:
        panel_length_m, panel_width_m: panel size along s (frame spacing) and g (stiffeners).
        s0_m: s of a frame.
        panel_depth_m: (PANEL_TABLE,) dishing depth of the panels (>= 0), by panel hash.
        dents: (D, 4) rows (s_m, g_m, depth_m, radius_m) of the dents (depth > 0 inwards).
    """

    panel_length_m: float
    panel_width_m: float
    s0_m: float
    panel_depth_m: np.ndarray
    dents: np.ndarray

    def __post_init__(self) -> None:
        if self.panel_depth_m.shape != (PANEL_TABLE,) or self.dents.ndim != 2 \
                or self.dents.shape[1] != 4:
            raise HullSlamError("HullDeviation: panel_depth_m must have shape "
                                f"({PANEL_TABLE},) and dents shape (D, 4)")

    @classmethod
    def draw(cls, waviness_m: float, panel_length_m: float, panel_width_m: float,
             dent_depth_m: float, dent_radius_m: float, dents_per_100m2: float,
             area: tuple[float, float, float, float], rng: np.random.Generator
             ) -> HullDeviation:
        """A random as-built surface: panel depths ~ U(0.5, 1.5) x ``waviness_m``; dents
        Poisson(``dents_per_100m2`` x area / 100) in ``area`` = (s_min, s_max, g_min, g_max),
        depth ~ U(0.5, 1) x ``dent_depth_m``, radius ~ U(0.5, 1) x ``dent_radius_m``."""
        s0 = float(rng.uniform(0.0, panel_length_m))
        depth = waviness_m * rng.uniform(0.5, 1.5, PANEL_TABLE)
        s_min, s_max, g_min, g_max = area
        n = int(rng.poisson(dents_per_100m2 * (s_max - s_min) * (g_max - g_min) / 100.0))
        dents = np.column_stack([rng.uniform(s_min, s_max, n), rng.uniform(g_min, g_max, n),
                                 dent_depth_m * rng.uniform(0.5, 1.0, n),
                                 dent_radius_m * rng.uniform(0.5, 1.0, n)])
        return cls(panel_length_m, panel_width_m, s0, depth, dents.reshape(-1, 4))

    @property
    def max_depth_m(self) -> float:
        """The deepest the surface can lie below the smooth hull (dish + the deepest dent)."""
        dent = float(self.dents[:, 2].max()) if len(self.dents) else 0.0
        return float(self.panel_depth_m.max()) + dent

    def panel_depth(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Dishing depth a_ij (m, >= 0) of the panel holding each chart point."""
        i = np.floor((np.asarray(s, dtype=float) - self.s0_m) / self.panel_length_m)
        j = np.floor(np.asarray(g, dtype=float) / self.panel_width_m)
        key = (i.astype(np.int64) * 92821 + j.astype(np.int64) * 68917) % PANEL_TABLE
        return self.panel_depth_m[key]

    def offset(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Offset (m) along the outward normal at chart points (any shape); negative inwards."""
        s, g = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(g, dtype=float))
        u = (s - self.s0_m) / self.panel_length_m
        v = g / self.panel_width_m
        d = np.array(-self.panel_depth(s, g) * np.sin(np.pi * (u - np.floor(u)))
                     * np.sin(np.pi * (v - np.floor(v))), dtype=float)
        for ds, dg, depth, radius in self.dents:
            near = (np.abs(s - ds) < DENT_REACH * radius) & (np.abs(g - dg) < DENT_REACH * radius)
            if np.any(near):
                r2 = (s[near] - ds) ** 2 + (g[near] - dg) ** 2
                d[near] -= depth * np.exp(-0.5 * r2 / (radius * radius))
        return d
