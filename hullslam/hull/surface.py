"""Parametric ship hull (parallel midbody) and its chart coordinates (s, g).

Ship frame S: x towards the bow, y to port, z up, z = 0 at the waterline (depth = -z).
The midbody section is a box with rounded bilges: a vertical flat side from the waterline down to
the bilge, a quarter circle of radius ``bilge_radius_m``, and a flat bottom, mirrored to starboard.

Chart: s = x along the ship; g = girth distance along the section from the port waterline,
increasing downwards: port side, port bilge, bottom, starboard bilge, starboard side. The midbody
is a developable surface, so the chart is an isometry: distances and angles measured in (s, g)
are the true distances and angles on the hull. This is what makes the unrolled hull the "plate
frame" of a recording: x = s, y = g, z out of the hull.

The local hull frame at (s, g) has columns e_s = d p/d s, e_g = d p/d g and the outward normal
n = e_s x e_g, so it is right-handed and equals the plate frame (x along s, y down, z out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError

REGIONS = ("port_side", "port_bilge", "bottom", "starboard_bilge", "starboard_side")


@dataclass(frozen=True)
class Hull:
    """A hull midbody: ``length_m`` along x starting at s = 0, beam, draft and bilge radius in m."""

    length_m: float = 200.0
    beam_m: float = 32.0
    draft_m: float = 12.0
    bilge_radius_m: float = 2.0

    def __post_init__(self) -> None:
        if not 0.0 < self.bilge_radius_m < min(self.draft_m, self.beam_m / 2.0):
            raise HullSlamError(
                f"hull.bilge_radius_m: must be between 0 and min(draft_m, beam_m / 2) = "
                f"{min(self.draft_m, self.beam_m / 2.0)}, got {self.bilge_radius_m}"
            )

    # --- section lengths -------------------------------------------------------------------
    @property
    def flat_side_m(self) -> float:
        """Height of the vertical flat side, waterline to the start of the bilge."""
        return self.draft_m - self.bilge_radius_m

    @property
    def flat_bottom_m(self) -> float:
        """Width of the flat bottom between the two bilges."""
        return self.beam_m - 2.0 * self.bilge_radius_m

    @property
    def girth_breaks_m(self) -> np.ndarray:
        """Girth at the six region boundaries, shape (6,): 0, side end, bilge end, ..., total."""
        side, bottom = self.flat_side_m, self.flat_bottom_m
        bilge = 0.5 * np.pi * self.bilge_radius_m
        return np.cumsum([0.0, side, bilge, bottom, bilge, side])

    @property
    def girth_total_m(self) -> float:
        """Girth from port waterline to starboard waterline."""
        return float(self.girth_breaks_m[-1])

    def region(self, g: np.ndarray | float) -> np.ndarray:
        """Index into ``REGIONS`` of the section region containing girth g."""
        idx = np.searchsorted(self.girth_breaks_m[1:-1], np.asarray(g, dtype=float), side="right")
        return idx

    # --- chart -> 3-D ----------------------------------------------------------------------
    def _section(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Section point (y, z) and girth tangent (ty, tz) at girth g (any shape)."""
        g = np.asarray(g, dtype=float)
        br = self.girth_breaks_m
        r = self.bilge_radius_m
        half = 0.5 * self.beam_m
        yc = half - r  # |y| of the bilge circle centres
        zc = -(self.draft_m - r)  # z of the bilge circle centres
        reg = self.region(g)
        y = np.empty_like(g)
        z = np.empty_like(g)
        ty = np.empty_like(g)
        tz = np.empty_like(g)

        m = reg == 0  # port side, going down
        y[m], z[m], ty[m], tz[m] = half, -g[m], 0.0, -1.0
        m = reg == 1  # port bilge
        phi = (g[m] - br[1]) / r
        y[m], z[m] = yc + r * np.cos(phi), zc - r * np.sin(phi)
        ty[m], tz[m] = -np.sin(phi), -np.cos(phi)
        m = reg == 2  # bottom, port to starboard
        y[m], z[m], ty[m], tz[m] = yc - (g[m] - br[2]), -self.draft_m, -1.0, 0.0
        m = reg == 3  # starboard bilge
        phi = (g[m] - br[3]) / r
        y[m], z[m] = -yc - r * np.sin(phi), zc - r * np.cos(phi)
        ty[m], tz[m] = -np.cos(phi), np.sin(phi)
        m = reg == 4  # starboard side, going up
        y[m], z[m], ty[m], tz[m] = -half, zc + (g[m] - br[4]), 0.0, 1.0
        return y, z, ty, tz

    def point(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Hull surface point in the ship frame, shape (..., 3)."""
        s, g = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(g, dtype=float))
        y, z, _, _ = self._section(g)
        return np.stack([s, y, z], axis=-1)

    def frame(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Rotation ship <- hull-local frame at (s, g), shape (..., 3, 3).

        Columns: e_s (along the ship), e_g (down the girth), n (outward normal).
        """
        s, g = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(g, dtype=float))
        _, _, ty, tz = self._section(g)
        zero, one = np.zeros_like(ty), np.ones_like(ty)
        e_s = np.stack([one, zero, zero], axis=-1)
        e_g = np.stack([zero, ty, tz], axis=-1)
        n = np.stack([zero, -tz, ty], axis=-1)  # e_s x e_g
        return np.stack([e_s, e_g, n], axis=-1)

    def normal(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Outward unit surface normal in the ship frame, shape (..., 3)."""
        return self.frame(s, g)[..., :, 2]

    def depth(self, s: np.ndarray | float, g: np.ndarray | float) -> np.ndarray:
        """Depth below the waterline (= -z) of the hull point at (s, g), in m."""
        return -self.point(s, g)[..., 2]

    def pose(
        self, s: np.ndarray | float, g: np.ndarray | float, yaw_rad: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Ship-frame pose of a body on the hull at chart (s, g) with yaw in the tangent plane.

        Yaw 0 points along +s, yaw +90 deg along +g (down the hull on a side).

        Returns:
            sRb: rotation ship <- body, shape (..., 3, 3); st: body origin in ship frame (..., 3).
        """
        yaw = np.asarray(yaw_rad, dtype=float)
        c, sn = np.cos(yaw), np.sin(yaw)
        zero, one = np.zeros_like(c), np.ones_like(c)
        rows = [np.stack([c, -sn, zero], -1), np.stack([sn, c, zero], -1),
                np.stack([zero, zero, one], -1)]
        hRb = np.stack(rows, axis=-2)
        return self.frame(s, g) @ hRb, self.point(s, g)

    # --- 3-D -> chart ----------------------------------------------------------------------
    def chart(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest chart coordinates of ship-frame points p (..., 3).

        Returns:
            s, g and the signed height above the surface along the outward normal (m).
        """
        p = np.asarray(p, dtype=float)
        y, z = p[..., 1], p[..., 2]
        br = self.girth_breaks_m
        r = self.bilge_radius_m
        yc, zc = 0.5 * self.beam_m - r, -(self.draft_m - r)
        quarter = 0.5 * np.pi
        # The closest point on each region, as a girth; the overall closest wins.
        candidates = np.stack(
            [
                np.clip(-z, br[0], br[1]),
                br[1] + r * np.clip(np.arctan2(zc - z, y - yc), 0.0, quarter),
                np.clip(br[2] + (yc - y), br[2], br[3]),
                br[3] + r * np.clip(np.arctan2(-(y + yc), zc - z), 0.0, quarter),
                np.clip(br[4] + (z - zc), br[4], br[5]),
            ],
            axis=0,
        )
        dist = np.stack([self._distance(y, z, gi) for gi in candidates], axis=0)
        g = np.take_along_axis(candidates, np.argmin(dist, axis=0)[None], axis=0)[0]
        return p[..., 0].copy(), g, self._height(y, z, g)

    def _distance(self, y: np.ndarray, z: np.ndarray, g: np.ndarray) -> np.ndarray:
        ys, zs, _, _ = self._section(g)
        return np.hypot(y - ys, z - zs)

    def _height(self, y: np.ndarray, z: np.ndarray, g: np.ndarray) -> np.ndarray:
        ys, zs, ty, tz = self._section(g)
        return (y - ys) * (-tz) + (z - zs) * ty
