"""Objects on the hull (the a-priori map): weld lines, bilge keel, anodes, gratings, holes, ...

Every object is an axis-aligned rectangle in the hull chart (s, g): centre (s_m, g_m), length_m
along s, width_m along g, height_m the protrusion along the outward normal (anodes, bilge keel,
weld beads). Holes and sea-chest gratings are openings (height 0, no acoustic return).

The map is built from a scenario by ``hullslam.sim.objects.build_objects`` and read and written
as the recording's ``objects.yaml`` by ``hullslam.io.objects``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LINE_TYPES = ("weld_butt", "weld_seam")  # thin lines; looked up per family by sorted search
OPENING_TYPES = ("hole", "sea_chest_grating")


@dataclass(frozen=True)
class HullObject:
    """One object, a chart rectangle (see the module docstring); lengths in m."""

    id: str
    type: str
    s_m: float
    g_m: float
    length_m: float
    width_m: float
    height_m: float = 0.0
    label: str | None = None

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(s_min, s_max, g_min, g_max) of the rectangle, m."""
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        return (self.s_m - hl, self.s_m + hl, self.g_m - hw, self.g_m + hw)

    @property
    def is_opening(self) -> bool:
        return self.type in OPENING_TYPES


@dataclass(frozen=True)
class LineFamily:
    """Thin lines of one orientation, sorted by their centre coordinate ("across" = s for butts).

    ``centre``, ``half_width``: across the line (m); ``lo``, ``hi``: extent along the line (m);
    ``index``: index of each line in the ``ObjectIndex.objects`` tuple; all shape (n,).
    ``lut`` maps cells of ``cell_m`` from ``x0_m`` to the nearest line, so a query is an index
    computation and a gather instead of a binary search.
    """

    centre: np.ndarray
    half_width: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    index: np.ndarray
    lut: np.ndarray
    x0_m: float
    cell_m: float

    @classmethod
    def build(cls, centre: np.ndarray, half_width: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              index: np.ndarray) -> LineFamily:
        gaps = np.diff(centre)
        cell = float(np.clip(gaps[gaps > 0].min() / 4 if np.any(gaps > 0) else 0.05, 1e-3, 0.05))
        x0 = float(centre.min() - 1.0) if centre.size else 0.0
        n = int(np.ceil((float(centre.max()) + 1.0 - x0) / cell)) + 1 if centre.size else 1
        xc = x0 + (np.arange(n) + 0.5) * cell
        if centre.size:
            k = np.clip(np.searchsorted(centre, xc), 1, max(centre.size - 1, 1))
            k0 = np.clip(k - 1, 0, centre.size - 1)
            k1 = np.clip(k, 0, centre.size - 1)
            lut = np.where(np.abs(xc - centre[k1]) < np.abs(xc - centre[k0]), k1, k0)
        else:
            lut = np.zeros(n, np.int64)
        return cls(centre, half_width, lo, hi, index, lut.astype(np.int32), x0, cell)

    def near(self, across: np.ndarray, along: np.ndarray, reach_m: float = 0.0
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Points within ``half_width + reach_m`` of their nearest line (and within its ends).

        Returns:
            flat indices into the (raveled) points, |across - centre| (m), the line's half
            width (m) and the line's index into the objects; all shape (n,).
        """
        a = np.asarray(across, np.float32).ravel()
        if self.centre.size == 0 or a.size == 0:
            e = np.zeros(0, np.float32)
            return np.zeros(0, np.int64), e, e, np.zeros(0, np.int32)
        cell = ((a - np.float32(self.x0_m)) * np.float32(1.0 / self.cell_m)).astype(np.int32)
        # One gather of the nearest centre for all points; the line index only for the few near.
        off = np.abs(a - np.take(self.centre[self.lut], cell, mode="clip"))
        at = np.flatnonzero(off <= np.float32(self.half_width.max() + reach_m))
        k, off = np.take(self.lut, cell[at], mode="clip"), off[at]
        al = np.asarray(along, np.float32).ravel()[at]
        keep = ((off <= self.half_width[k] + np.float32(reach_m)) & (al >= self.lo[k])
                & (al <= self.hi[k]))
        k = k[keep]
        return at[keep], off[keep], self.half_width[k], self.index[k]


class ObjectIndex:
    """Fast chart look-ups of objects: which object covers a point, which lie in a box.

    Weld butts and seams go into two sorted line families (a binary search per point, whatever
    their number); every other object is a box found by its bounds. Boxes win over lines where
    both cover a point (an anode welded on a seam is the anode).
    """

    def __init__(self, objects: list[HullObject] | tuple[HullObject, ...]) -> None:
        self.objects: tuple[HullObject, ...] = tuple(objects)
        butts = [i for i, o in enumerate(self.objects) if o.type == "weld_butt"]
        seams = [i for i, o in enumerate(self.objects) if o.type == "weld_seam"]
        self.butts = self._family(butts, across="s")
        self.seams = self._family(seams, across="g")
        self.box_index = np.array([i for i, o in enumerate(self.objects)
                                   if o.type not in LINE_TYPES], dtype=np.int64)
        b = np.array([self.objects[i].bounds for i in self.box_index], dtype=float)
        self.box_bounds = b.reshape(-1, 4)

    def _family(self, idx: list[int], across: str) -> LineFamily:
        objs = [self.objects[i] for i in idx]
        if across == "s":
            c = [o.s_m for o in objs]
            hw = [0.5 * o.length_m for o in objs]
            lo = [o.bounds[2] for o in objs]
            hi = [o.bounds[3] for o in objs]
        else:
            c = [o.g_m for o in objs]
            hw = [0.5 * o.width_m for o in objs]
            lo = [o.bounds[0] for o in objs]
            hi = [o.bounds[1] for o in objs]
        order = np.argsort(c, kind="stable")
        f32 = np.float32
        return LineFamily.build(np.asarray(c, f32)[order], np.asarray(hw, f32)[order],
                                np.asarray(lo, f32)[order], np.asarray(hi, f32)[order],
                                np.asarray(idx, np.int32)[order])

    def boxes_in(self, s_min: float, s_max: float, g_min: float, g_max: float,
                 margin_m: float = 0.0) -> np.ndarray:
        """Indices (into ``objects``) of the box objects overlapping a chart rectangle."""
        b = self.box_bounds
        hit = ((b[:, 0] - margin_m <= s_max) & (b[:, 1] + margin_m >= s_min)
               & (b[:, 2] - margin_m <= g_max) & (b[:, 3] + margin_m >= g_min))
        return self.box_index[hit]

    def cover(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Index into ``objects`` of the object covering each chart point (m), -1 where none."""
        s = np.asarray(s, dtype=np.float32)
        g = np.asarray(g, dtype=np.float32)
        out = np.full(s.shape, -1, dtype=np.int32)
        flat = out.reshape(-1)
        for fam, across, along in ((self.butts, s, g), (self.seams, g, s)):
            at, _, _, k = fam.near(across, along)
            flat[at] = k
        if s.size:
            for i in self.boxes_in(float(s.min()), float(s.max()), float(g.min()),
                                   float(g.max())):
                s0, s1, g0, g1 = self.objects[i].bounds
                out[(s >= s0) & (s <= s1) & (g >= g0) & (g <= g1)] = i
        return out
