"""The hull's acoustic appearance as functions of chart coordinates (s, g), evaluated on demand.

Nothing is rasterised over the ship: fouling is seeded value noise (hashed lattice), weld lines
come from sorted line families, boxes (anodes, gratings, ...) from their rectangles. The only
raster is the first-clean time of the robot's path, over the path's bounding box at 5 cm.

Reflectivity is a dimensionless backscatter strength (about 0.3 for clean steel, 0.8 for heavy
growth, 0 for openings); height is the protrusion along the outward hull normal in m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hullslam import HullSlamError
from hullslam.config.schema import WorldConfig
from hullslam.hull.objects import HullObject, ObjectIndex
from hullslam.hull.surface import Hull

RHO_STEEL = 0.3  # clean painted steel
RHO_FOULING = 0.5  # added by full fouling (level 1)
RHO_ANODE = 0.9  # rough zinc
RHO_GRATING = 0.8  # grating bars and frame
WELD_GAIN = 2.5  # a weld bead facing the sonar returns (1 + this) x the plate around it
MARKING_GAIN = 0.8  # raised depth-marking glyphs
CLEAN_RASTER_M = 0.05  # first-clean-time raster resolution
CLEAN_TEXTURE = 0.3  # cleaning keeps this fraction of the fouling contrast
GRATING_PITCH_M = 0.08  # bar spacing along s
GRATING_BAR_M = 0.025  # bar width

# 3 x 5 glyphs for depth markings (rows top to bottom = increasing g, columns along s).
_GLYPHS = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111",
    "3": "111001111001111", "4": "101101111001001", "5": "111100111001111",
    "6": "111100111101111", "7": "111001001001001", "8": "111101111101111",
    "9": "111101111001111", "M": "101111111101101", ".": "000000000000010",
    "-": "000000111000000", " ": "000000000000000",
}
_BAR = "111111111111111"  # unknown characters become a solid bar


@dataclass(frozen=True)
class Patch:
    """What one object does to a set of chart points (all arrays shaped like the points).

    reflectivity: replaces the plate's; height: m along the normal; dh_ds, dh_dg: its slopes
    (m/m); inside: the point lies in the object's rectangle (for labels and visibility).
    """

    reflectivity: np.ndarray
    height: np.ndarray
    dh_ds: np.ndarray
    dh_dg: np.ndarray
    inside: np.ndarray


@dataclass(frozen=True)
class WeldHits:
    """Points near the weld lines of one family (butts or seams), all shape (n,).

    at: flat indices into the (raveled) query points; offset: distance from the line's centre
    across it (m); half_width: the line's (m); index: the line's index in ``objects``.
    """

    at: np.ndarray
    offset: np.ndarray
    half_width: np.ndarray
    index: np.ndarray

    def coverage(self, footprint_m: np.ndarray | float) -> np.ndarray:
        """Fraction of each sample (of size ``footprint_m`` across the line) on the bead."""
        return box_coverage(self.offset, self.half_width, footprint_m)


@dataclass(frozen=True)
class Surface:
    """The full appearance at chart points (arrays shaped like the points).

    reflectivity (dimensionless), height (m), dh_ds, dh_dg (m/m), index of the object covering
    the point in ``Appearance.objects`` (-1 none).
    """

    reflectivity: np.ndarray
    height: np.ndarray
    dh_ds: np.ndarray
    dh_dg: np.ndarray
    index: np.ndarray


def _hash01(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """A deterministic pseudo-random value in [0, 1) per integer lattice point (float32)."""
    with np.errstate(over="ignore"):
        h = (ix.astype(np.uint32) * np.uint32(0x8DA6B343)) ^ (
            iy.astype(np.uint32) * np.uint32(0xD8163841)) ^ np.uint32(seed)
        h ^= h >> np.uint32(13)
        h *= np.uint32(0x85EBCA6B)
        h ^= h >> np.uint32(16)
    return h.astype(np.float32) * np.float32(2.0**-32)


def value_noise(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise in [-1, 1] with one lattice cell per unit of x and y (float32)."""
    x = np.asarray(x, dtype=np.float32)
    y = np.asarray(y, dtype=np.float32)
    xf, yf = np.floor(x), np.floor(y)
    ix, iy = xf.astype(np.int64), yf.astype(np.int64)
    fx, fy = x - xf, y - yf
    ux = fx * fx * (3.0 - 2.0 * fx)  # smoothstep: no creases at the lattice lines
    uy = fy * fy * (3.0 - 2.0 * fy)
    a = _hash01(ix, iy, seed)
    b = _hash01(ix + 1, iy, seed)
    c = _hash01(ix, iy + 1, seed)
    d = _hash01(ix + 1, iy + 1, seed)
    top = a + ux * (b - a)
    bot = c + ux * (d - c)
    return 2.0 * (top + uy * (bot - top)) - 1.0


def pulse_coverage(x: np.ndarray, duty: float, footprint: np.ndarray | float) -> np.ndarray:
    """Box-filtered square wave: fraction of [x - f/2, x + f/2] on pulses [k, k + duty).

    x and the footprint f are in periods; antialiases thin periodic features (grating bars)
    seen by samples larger than them.
    """
    f = np.maximum(np.asarray(footprint, dtype=np.float32), np.float32(1e-4))

    def integral(z: np.ndarray) -> np.ndarray:
        zf = np.floor(z)
        return zf * duty + np.minimum(z - zf, duty)

    return (integral(x + 0.5 * f) - integral(x - 0.5 * f)) / f


def box_coverage(d: np.ndarray, half: float, footprint: np.ndarray | float) -> np.ndarray:
    """Fraction of a sample of size ``footprint`` at offset d inside [-half, half] (1-D, m)."""
    f = np.maximum(np.asarray(footprint, dtype=np.float32), np.float32(1e-4))
    return np.clip((half - np.abs(d)) / f + 0.5, 0.0, 1.0)


class CleanRaster:
    """First time (s) each chart cell was driven over by the cleaning strip; inf = never.

    The path (robot centre) is resampled at the raster resolution and a disk of the clean width
    is painted at each point with its time, keeping the minimum, so a revisited cell keeps the
    time of its first cleaning. Built once; the look-up is an index computation and a gather.
    jumps: the segments (i: from sample i to i + 1) the robot did not drive (a kidnap's lift).
    """

    def __init__(self, t_s: np.ndarray, s_m: np.ndarray, g_m: np.ndarray, width_m: float,
                 resolution_m: float = CLEAN_RASTER_M, jumps: Sequence[int] = ()) -> None:
        t, s, g = (np.asarray(a, dtype=float).ravel() for a in (t_s, s_m, g_m))
        if not (t.shape == s.shape == g.shape) or t.size == 0:
            raise HullSlamError("cleaning path: t_s, s_m and g_m must be equal-length, non-empty")
        if np.any(np.diff(t) < 0) or not np.all(np.isfinite(np.concatenate([t, s, g]))):
            raise HullSlamError("cleaning path: times must be finite and non-decreasing")
        self.res = resolution_m
        radius = 0.5 * width_m
        # Resample so consecutive points are at most one cell apart; the jumps are not driven,
        # so not cleaned (only their ends).
        step = np.hypot(np.diff(s), np.diff(g))
        n_sub = np.maximum(np.ceil(step / resolution_m).astype(int), 1)
        n_sub[np.asarray(jumps, dtype=int)] = 1
        cum = np.concatenate([[0], np.cumsum(n_sub)])
        u = np.arange(cum[-1] + 1, dtype=float)
        seg = np.clip(np.searchsorted(cum, u, side="right") - 1, 0, max(len(step) - 1, 0))
        if len(step):
            frac = (u - cum[seg]) / n_sub[seg]
            ts = t[seg] + frac * (t[seg + 1] - t[seg])
            ss = s[seg] + frac * (s[seg + 1] - s[seg])
            gs = g[seg] + frac * (g[seg + 1] - g[seg])
        else:
            ts, ss, gs = t, s, g
        self.s0 = float(ss.min() - radius - 2 * resolution_m)
        self.g0 = float(gs.min() - radius - 2 * resolution_m)
        self.ns = int(np.ceil((ss.max() + radius + 2 * resolution_m - self.s0) / resolution_m)) + 1
        self.ng = int(np.ceil((gs.max() + radius + 2 * resolution_m - self.g0) / resolution_m)) + 1
        first = np.full(self.ns * self.ng, np.inf, dtype=np.float32)
        if width_m > 0:
            rc = int(np.ceil(radius / resolution_m))
            di, dj = np.mgrid[-rc:rc + 1, -rc:rc + 1]
            keep = np.hypot(di, dj) * resolution_m <= radius
            offsets = (di[keep] * self.ng + dj[keep]).astype(np.int64)
            ci = np.rint((ss - self.s0) / resolution_m).astype(np.int64)
            cj = np.rint((gs - self.g0) / resolution_m).astype(np.int64)
            centre = ci * self.ng + cj
            chunk = max(1, 2_000_000 // offsets.size)
            for k in range(0, centre.size, chunk):
                cells = (centre[k:k + chunk, None] + offsets[None, :]).ravel()
                times = np.repeat(ts[k:k + chunk].astype(np.float32), offsets.size)
                np.minimum.at(first, cells, times)
        self.first = first

    def first_clean_time(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        """First-clean time (s) at chart points, inf where never cleaned (float32)."""
        i = np.rint((np.asarray(s, np.float32) - self.s0) / self.res).astype(np.int64)
        j = np.rint((np.asarray(g, np.float32) - self.g0) / self.res).astype(np.int64)
        ok = (i >= 0) & (i < self.ns) & (j >= 0) & (j < self.ng)
        cell = np.where(ok, i * self.ng + j, 0)
        return np.where(ok, self.first[cell], np.float32(np.inf))


class Appearance:
    """Reflectivity and relief of the hull world, deterministic from the generator's state.

    Args:
        world: fouling and weld parameters. hull: the chart. objects: the map
            (``hullslam.sim.objects.build_objects``).
        path: the robot's path (t_s, s_m, g_m) arrays (robot centre, chart m); the area within
            ``clean_width_m / 2`` of it is cleaned from the time the robot passes. None: never.
        jumps: the path's segments it did not drive (``CleanRaster``).
        rng: draws the noise seeds once (the appearance itself has no randomness afterwards).
    """

    def __init__(self, world: WorldConfig, hull: Hull, objects: list[HullObject],
                 path: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                 rng: np.random.Generator | None = None, jumps: Sequence[int] = ()) -> None:
        rng = rng if rng is not None else np.random.default_rng(0)
        self.world = world
        self.hull = hull
        self.index = ObjectIndex(objects)
        self.objects = self.index.objects
        f = world.fouling
        self.patch_scale_m = f.patch_scale_m
        self.contrast = f.contrast
        self.cleaned_factor = f.cleaned_factor
        self._seeds = [int(x) for x in rng.integers(0, 2**31 - 1, size=4)]
        self._areas = [(a.s_min_m, a.s_max_m, a.g_min_m, a.g_max_m, a.level) for a in f.areas]
        self.clean = (CleanRaster(*path, width_m=f.clean_width_m, jumps=jumps)
                      if path is not None and f.clean_width_m > 0 else None)

    # --- smooth parts (cheap to evaluate on a coarse grid and interpolate) --------------------
    def fouling_level(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Fouling level in [0, 1]: the background, overridden by later areas (float32)."""
        s = np.asarray(s, np.float32)
        g = np.asarray(g, np.float32)
        level = np.full(s.shape, self.world.fouling.level, dtype=np.float32)
        for s0, s1, g0, g1, lv in self._areas:
            level[(s >= s0) & (s <= s1) & (g >= g0) & (g <= g1)] = lv
        return level

    def plate_reflectivity(self, s: np.ndarray, g: np.ndarray, t: float) -> np.ndarray:
        """Reflectivity of the bare (fouled, maybe cleaned) plate at time t (s), float32.

        Fouled: (RHO_STEEL + RHO_FOULING * level) * (1 + contrast * noise). Cleaned (the robot
        passed before t): ``cleaned_factor`` times that with a weaker, different noise, so a
        revisited place is darker, more uniform and not a copy of what the robot saw before.
        """
        s = np.asarray(s, np.float32)
        g = np.asarray(g, np.float32)
        p = np.float32(self.patch_scale_m)
        noise = 0.65 * value_noise(s / p, g / p, self._seeds[0]) + 0.35 * value_noise(
            s * (3.1 / p), g * (3.1 / p), self._seeds[1])
        mean = RHO_STEEL + RHO_FOULING * self.fouling_level(s, g)
        rho = mean * (1.0 + self.contrast * noise)
        if self.clean is not None:
            cleaned = self.clean.first_clean_time(s, g) <= t
            if np.any(cleaned):
                n2 = value_noise(s[cleaned] * (2.0 / p), g[cleaned] * (2.0 / p), self._seeds[2])
                rho[cleaned] = (self.cleaned_factor * mean[cleaned]
                                * (1.0 + CLEAN_TEXTURE * self.contrast * n2))
        return np.maximum(rho, 0.0).astype(np.float32)

    # --- thin lines ----------------------------------------------------------------------------
    def welds(self, s: np.ndarray, g: np.ndarray, reach_m: float = 0.0
              ) -> tuple[WeldHits, WeldHits]:
        """Points within a weld's half width + ``reach_m`` (m) of a butt and of a seam.

        A bead covering a fraction c of a sample multiplies its reflectivity by
        1 + WELD_GAIN * c (times how squarely the bead faces the sonar, for the renderer).
        """
        return (WeldHits(*self.index.butts.near(s, g, reach_m)),
                WeldHits(*self.index.seams.near(g, s, reach_m)))

    # --- boxes ---------------------------------------------------------------------------------
    def patch(self, i: int, s: np.ndarray, g: np.ndarray, plate: np.ndarray,
              footprint_m: np.ndarray | float = 0.0) -> Patch:
        """What box object ``i`` does at chart points near it (plate: their plate reflectivity)."""
        o = self.objects[i]
        ds = np.asarray(s, np.float32) - np.float32(o.s_m)
        dg = np.asarray(g, np.float32) - np.float32(o.g_m)
        hl, hw = 0.5 * o.length_m, 0.5 * o.width_m
        inside = (np.abs(ds) <= hl) & (np.abs(dg) <= hw)
        zero = np.zeros(ds.shape, np.float32)
        rho, h, hs, hg = plate.astype(np.float32, copy=True), zero, zero, zero
        if o.type == "anode":
            e = float(np.clip(0.5 * o.height_m, 0.02, 0.25 * min(o.length_m, o.width_m)))
            rs, rg = np.clip((hl - np.abs(ds)) / e, 0, 1), np.clip((hw - np.abs(dg)) / e, 0, 1)
            slope_s = np.where((rs > 0) & (rs < 1), -np.sign(ds) / e, 0.0)
            slope_g = np.where((rg > 0) & (rg < 1), -np.sign(dg) / e, 0.0)
            h = o.height_m * rs * rg
            hs, hg = o.height_m * slope_s * rg, o.height_m * rs * slope_g
            rho = np.where(rs * rg > 0, np.maximum(rho, RHO_ANODE), rho)
        elif o.type == "bilge_keel":
            e = min(0.1, 0.25 * o.length_m)
            rs = np.clip((hl - np.abs(ds)) / e, 0, 1)
            rg = np.clip((hw - np.abs(dg)) / hw, 0, 1)  # a ridge: steep faces, sharp top
            slope_s = np.where((rs > 0) & (rs < 1), -np.sign(ds) / e, 0.0)
            slope_g = np.where(rg > 0, -np.sign(dg) / hw, 0.0)
            h = o.height_m * rs * rg
            hs, hg = o.height_m * slope_s * rg, o.height_m * rs * slope_g
            rho = np.where(rs * rg > 0, 1.3 * rho, rho)
        elif o.type == "sea_chest_grating":
            fw = min(0.05, 0.1 * min(o.length_m, o.width_m))  # solid frame around the bars
            solid_s = np.abs(ds) > hl - fw
            solid_g = np.abs(dg) > hw - fw
            bars = pulse_coverage((ds + hl) / GRATING_PITCH_M, GRATING_BAR_M / GRATING_PITCH_M,
                                  np.asarray(footprint_m, np.float32) / GRATING_PITCH_M)
            steel = np.where(solid_s | solid_g, 1.0, bars)
            cov = box_coverage(ds, hl, footprint_m) * box_coverage(dg, hw, footprint_m)
            rho = (1.0 - cov) * rho + cov * RHO_GRATING * steel  # the openings return nothing
        elif o.type == "hole":
            cov = box_coverage(ds, hl, footprint_m) * box_coverage(dg, hw, footprint_m)
            rho = (1.0 - cov) * rho
        elif o.type == "depth_marking":
            glyph = self._glyph(o, ds, dg) & inside
            rho = np.where(glyph, (1.0 + MARKING_GAIN) * rho, rho)
            h = np.where(glyph, o.height_m, 0.0)
        f32 = np.float32
        return Patch(np.asarray(rho, f32), np.asarray(h, f32), np.asarray(hs, f32),
                     np.asarray(hg, f32), inside)

    def _glyph(self, o: HullObject, ds: np.ndarray, dg: np.ndarray) -> np.ndarray:
        """The label's 3 x 5 characters laid along s over the rectangle (one blank column apart)."""
        text = (o.label or "").upper() or "-"
        bitmaps = np.array([[c == "1" for c in _GLYPHS.get(ch, _BAR)] for ch in text])
        n_cols = 4 * len(text) - 1
        col = np.floor((ds + 0.5 * o.length_m) / o.length_m * n_cols).astype(np.int64)
        row = np.floor((dg + 0.5 * o.width_m) / o.width_m * 5).astype(np.int64)
        ch, cc = col // 4, col % 4
        ok = (col >= 0) & (col < n_cols) & (row >= 0) & (row < 5) & (cc < 3)
        bit = np.clip(row, 0, 4) * 3 + np.clip(cc, 0, 2)
        return ok & bitmaps[np.clip(ch, 0, len(text) - 1), bit]

    # --- everything at once ----------------------------------------------------------------------
    def surface(self, s: np.ndarray, g: np.ndarray, t: float = 0.0,
                footprint_m: float = 0.0) -> Surface:
        """Reflectivity, relief and covering object at chart points (m) at time t (s).

        A straightforward evaluation for any point set; the renderer uses the same parts on its
        sample grid with per-sample footprints and view-dependent weld brightness.
        """
        s = np.asarray(s, np.float32)
        g = np.asarray(g, np.float32)
        rho = self.plate_reflectivity(s, g, t)
        height = np.zeros(s.shape, np.float32)
        index = np.full(s.shape, -1, np.int32)
        for hits in self.welds(s, g, 0.5 * footprint_m):
            cov = hits.coverage(footprint_m)
            rho.reshape(-1)[hits.at] *= 1.0 + WELD_GAIN * cov
            height.reshape(-1)[hits.at] = self.world.weld_height_m * cov
            index.reshape(-1)[hits.at[cov >= 0.5]] = hits.index[cov >= 0.5]
        dh_ds = np.zeros(s.shape, np.float32)
        dh_dg = np.zeros(s.shape, np.float32)
        if s.size:
            for i in self.index.boxes_in(float(s.min()), float(s.max()), float(g.min()),
                                         float(g.max()), margin_m=footprint_m):
                p = self.patch(int(i), s, g, rho, footprint_m)
                near = p.inside | (p.height > 0) | (p.reflectivity != rho)
                rho = np.where(near, p.reflectivity, rho)
                height = np.where(near, p.height, height)
                dh_ds = np.where(near, p.dh_ds, dh_ds)
                dh_dg = np.where(near, p.dh_dg, dh_dg)
                index = np.where(p.inside, i, index).astype(np.int32)
        # Above the waterline and beyond the other one there is air: no acoustic return.
        wet = (g >= 0) & (g <= self.hull.girth_total_m)
        return Surface(np.where(wet, rho, 0.0).astype(np.float32), height.astype(np.float32),
                       dh_ds, dh_dg, index)

    def reflectivity(self, s: np.ndarray, g: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Reflectivity (dimensionless) at chart points (m) at time t (s)."""
        return self.surface(s, g, t).reflectivity

    def height(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Protrusion along the outward normal (m) at chart points (m)."""
        return self.relief(s, g)[0]

    def relief(self, s: np.ndarray, g: np.ndarray, footprint_m: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray]:
        """Protrusion (m) at chart points (m), averaged over ``footprint_m``, and whether each
        point is on a weld bead (half of the footprint or more); without the reflectivity,
        and each box evaluated only near its rectangle (for many points: wheel tracks)."""
        s = np.asarray(s, np.float32)
        g = np.asarray(g, np.float32)
        height = np.zeros(s.shape, np.float32)
        on_weld = np.zeros(s.shape, bool)
        for hits in self.welds(s, g, 0.5 * footprint_m):
            cov = hits.coverage(footprint_m)
            height.reshape(-1)[hits.at] = self.world.weld_height_m * cov
            on_weld.reshape(-1)[hits.at[cov >= 0.5]] = True
        if s.size:
            m = footprint_m + 0.1
            for i in self.index.boxes_in(float(s.min()), float(s.max()), float(g.min()),
                                         float(g.max()), margin_m=footprint_m):
                s0, s1, g0, g1 = self.objects[int(i)].bounds
                near = np.flatnonzero((s >= s0 - m) & (s <= s1 + m) & (g >= g0 - m)
                                      & (g <= g1 + m))
                if near.size:
                    p = self.patch(int(i), s.reshape(-1)[near], g.reshape(-1)[near],
                                   np.zeros(near.size, np.float32), footprint_m)
                    flat = height.reshape(-1)  # as in surface: the box replaces the plate
                    flat[near] = np.where(p.inside | (p.height > 0), p.height, flat[near])
        return height, on_weld
