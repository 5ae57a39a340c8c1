"""Objects in one polar sonar frame: openings, protrusions with their shadows, the bilge keel.

Polar image (contract): row 0 the nearest range bin, column 0 the leftmost beam (bearing
+fov/2). Positions are on the hull plate in the body frame B (x forward, y left, m), through
the sonar's mount and tilt (``geometry.sonar.polar_to_plate``), as the default sonar
odometry projects its fans.

Per frame:

1. Background: block means (``block_range_m`` x ``block_bearing_deg``); each block row divided
   by its level (the beam pattern's fall with range); a rank filter (the BACKGROUND_RANK
   quantile over ``max_object_m`` x ``max_object_deg`` of blocks), which dark objects up to
   that size do not lower; a 3 x 3 mean; bilinear back. Blocks under ``min_background`` of
   the frame's lit level (LIT_PERCENTILE of the blocks) are not searched, unless enclosed by
   lit plate (openings and shadows are; the near-range dark, the bilge curving away and the
   air beyond the waterline reach the image border and are not).
2. Ratio: the local mean over ``window_*`` divided by the background, on the analysis grid
   (every ``step``-th row: half the window, neighbouring rows of a window mean are alike).
3. Dark regions by hysteresis: bins under ``grow_ratio`` connected to one under
   ``dark_ratio``, closed over the window (a grating's openings between its bars join), each
   scored (1 - mean ratio) x sqrt(bins / 2), a CFAR-like statistic of the speckle; regions
   touching unsearched bins (cut off) are left out.
4. Per region: its plate footprint (centroid and second moments), its mean and core ratio,
   and the shadow test along the beams: the brightest cross-beam mean ratio within
   ``lead_m`` before its core's near edge, relative to the plate beside that band. A
   protrusion returns brightly from its face and hides what lies behind it (an anode); an
   opening returns nothing and has plain plate before it (a hole); a grating's bars return,
   so it is dark on average but not black (:func:`region_types`).
5. Bilge keel: per beam, a ridge brighter than ``keel_ratio`` x the plate at its range, with
   darkness before it (the bilge curving away) and a shadow from it to the end of the range
   (a fin higher than the sonar hides everything behind it), over ``keel_min_deg`` of
   adjacent beams; one per frame.

Depth markings (a few mm of raised glyphs) and weld lines are not detected: the first are
below the speckle at the default sonar (experiments/object_detection measures it), the
second are what the sonar odometry registers, not landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

from hullslam import HullSlamError
from hullslam.config.objects import ObjectDetectorConfig
from hullslam.geometry.sonar import SonarGeometry, plate_jacobian, polar_to_plate

DETECTED_TYPES = ("anode", "bilge_keel", "hole", "sea_chest_grating")
DESCRIPTOR_FIELDS = ("length_m", "width_m", "area_m2", "mean_ratio", "lead_ratio")
LIT_PERCENTILE = 90.0
ROW_PERCENTILE = 75.0  # a block row's level, robust to the dark bilge in part of it
KEEL_ISOLATION_SHARE = 0.7  # share of dark bins in the band before a keel's ridge
SIDE_BEAMS = 3  # beams either side of a region that give the plate level of its lead band
BACKGROUND_RANK = 0.6  # the background is this quantile of the block means around a bin


@dataclass(frozen=True)
class Detection:
    """One object seen in one frame.

    type: one of DETECTED_TYPES. score: its detection statistic (contrast x sqrt(bins)),
    higher is surer; thresholds and PR curves run over it. xy_b_m: (2,) position on the
    hull plate in the body frame (x forward, y left, m); cov_b: (2, 2) its covariance (m^2;
    for the bilge keel, a line, the variance along ``axis_b_rad`` is uninformative).
    range_m, bearing_rad: slant range and bearing of that point from the sonar. row, col:
    its fractional polar pixel. axis_b_rad: direction of the footprint's major axis in the
    body frame (mod pi). descriptor: (5,) see DESCRIPTOR_FIELDS: footprint length and width
    along and across the major axis (m), area (m^2), mean intensity ratio inside, the shadow
    test's lead ratio (about 1 before plain plate); for the keel: the length of the ridge
    seen, 0, 0, the ridge's contrast to the plate at its range, 0. The footprint of a shadow
    depends on the view (it lengthens with range), that of an opening much less.
    """

    type: str
    score: float
    xy_b_m: np.ndarray
    cov_b: np.ndarray
    range_m: float
    bearing_rad: float
    row: float
    col: float
    axis_b_rad: float
    descriptor: np.ndarray


@dataclass(frozen=True)
class Region:
    """A dark region of one frame with the features the classification uses.

    beam_cols, near_row: (m,) the beams of its core (its bins under ``dark_ratio``) and the
    first core row (image rows) of each. xy_p_m: (2,) area-weighted centroid on the plate
    from the sonar's foot (m). length_m, width_m, axis_rad: footprint along / across its
    major axis and that axis's direction (plate = body axes). area_m2: plate area.
    mean_ratio: mean intensity ratio inside; core_ratio: mean of its darker half. texture:
    var / mean^2 of the raw intensities inside (speckle alone: 1). lead_ratio, lead_row: the
    brightest cross-beam mean ratio in the lead band before the core and the (fractional)
    image row where it lies. score: (1 - mean_ratio) x sqrt(bins / 2), bins of the analysis
    grid.
    """

    beam_cols: np.ndarray
    near_row: np.ndarray
    xy_p_m: np.ndarray
    length_m: float
    width_m: float
    axis_rad: float
    area_m2: float
    mean_ratio: float
    core_ratio: float
    texture: float
    lead_ratio: float
    lead_row: float
    score: float


@dataclass(frozen=True)
class FrameAnalysis:
    """What one frame holds before classification: its dark regions that may reach
    ``min_score`` (edge regions left out) and its bilge-keel detections."""

    regions: tuple[Region, ...]
    keel: tuple[Detection, ...]


class ObjectDetector:
    """Detects objects in polar frames of one sonar; call :meth:`detect` per keyframe.

    Args:
        config: thresholds and sizes. geometry: the sonar (image shape, bearings, mount,
            tilt, height).
    """

    def __init__(self, config: ObjectDetectorConfig, geometry: SonarGeometry) -> None:
        self.config, self.geometry = config, geometry
        nr, nb = geometry.shape
        r = geometry.ranges_m
        b = geometry.bearings_rad
        dr = geometry.range_resolution_m
        db = np.abs(np.gradient(b))  # rad per beam
        db_deg = float(np.rad2deg(np.mean(db)))

        def px(size: float, step: float, limit: int) -> int:
            return int(np.clip(round(size / step), 1, limit))

        block = (px(config.block_range_m, dr, nr), px(config.block_bearing_deg, db_deg, nb))
        self.grid = (max(nr // block[0], 1), max(nb // block[1], 1))
        self.rank_window = (px(config.max_object_m, config.block_range_m, self.grid[0]) | 1,
                            px(config.max_object_deg, config.block_bearing_deg, self.grid[1]) | 1)
        self.window = (px(config.window_range_m, dr, nr) | 1,
                       px(config.window_bearing_deg, db_deg, nb) | 1)
        # Regions and the keel are found on the local mean sampled every ``step`` rows (half
        # the window: neighbouring rows of a window mean are nearly the same).
        self.step = max(self.window[0] // 2, 1)
        rows = np.arange(0, nr, self.step)
        self.shape = (rows.size, nb)
        ds = dr * self.step
        self.lead_rows = px(config.lead_m, ds, rows.size)
        self.keel_cols = px(config.keel_min_deg, db_deg, nb)
        self.keel_shadow_rows = px(config.keel_min_shadow_m, ds, rows.size)
        self.keel_ridge_rows = px(config.keel_ridge_m, ds, rows.size)
        self.face_gap_rows = px(config.face_m + config.window_range_m, ds, rows.size)
        self.close_kernel = cv2.getStructuringElement(
            cv2.MORPH_RECT, (self.window[1], max(self.window[0] // self.step, 1) | 1))
        # Plate point (from the sonar's foot) and plate area of every analysis bin.
        x, y = polar_to_plate(geometry, r[rows, None], b[None, :])
        self.plate_x, self.plate_y = x, y
        on_plate = np.isfinite(x)
        jac = plate_jacobian(geometry, np.where(on_plate, x, 1.0), np.where(on_plate, y, 0.0))
        area = np.abs(np.linalg.det(jac)) * ds * db[None, :]
        self.bin_area_m2 = np.where(on_plate, area, 0.0)
        self.on_plate = on_plate
        self.min_bins = max(int(config.min_area_m2 / max(area[on_plate].max(), 1e-12)), 4)

    # --- per frame --------------------------------------------------------------------------
    def detect(self, image: np.ndarray) -> tuple[Detection, ...]:
        """Objects in one polar frame (n_range_bins, n_beams), sorted by range.

        Raises:
            HullSlamError: the image does not have the geometry's shape.
        """
        frame = self.analyse(image)
        out = [d for d in map(self.classify, frame.regions)
               if d is not None and d.score >= self.config.min_score]
        out.extend(d for d in frame.keel if self.keel_reported(d))
        return tuple(sorted(out, key=lambda d: d.range_m))

    def keel_reported(self, keel: Detection) -> bool:
        """A keel detection is reported with ``keel_min_score`` and ``keel_min_length_m``."""
        return (keel.score >= self.config.keel_min_score
                and keel.descriptor[0] >= self.config.keel_min_length_m)

    def analyse(self, image: np.ndarray) -> FrameAnalysis:
        """The dark regions of a frame with their features, and the keel detections."""
        if image.shape != self.geometry.shape:
            raise HullSlamError(f"object detector: image has shape {image.shape}, the sonar "
                                f"geometry says {self.geometry.shape}")
        f = image.astype(np.float32)
        ratio, searched, local, row_level = self._maps(f)
        return FrameAnalysis(tuple(self._regions(f[::self.step], ratio, searched)),
                             tuple(self._keel(local, row_level)))

    def ratio_map(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the detector sees: the local mean / background ratio on the analysis grid
        (every ``step``-th image row), the bins it searches, and their plate points.

        Returns:
            ratio, searched: (n_range_bins / step, n_beams); plate_xy_m: (..., 2) plate
            point of each analysis bin from the sonar's foot (m, NaN off the plate).
        """
        ratio, searched, _, _ = self._maps(image.astype(np.float32))
        return ratio, searched, np.stack([self.plate_x, self.plate_y], axis=-1)

    def _maps(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Ratio, searched bins, local mean and the plate level of each analysis row."""
        background, searched, row_level = self._background(f)
        local = cv2.blur(f, (self.window[1], self.window[0]))[::self.step]
        ratio = np.where(searched, local / np.maximum(background, 1e-12), 1.0).astype(np.float32)
        return ratio, searched, local, row_level

    def _background(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Background and searched bins on the analysis grid, and the plate level of each
        analysis row (ROW_PERCENTILE of its block row), shape (rows, 1)."""
        nr, nb = self.shape
        small = cv2.resize(f, (self.grid[1], self.grid[0]), interpolation=cv2.INTER_AREA)
        level = float(np.percentile(small, LIT_PERCENTILE))
        # Dark areas enclosed by lit plate (openings, shadows) are searched; those reaching
        # the border of the image (near range, the bilge curving away) are not.
        lit = ndimage.binary_fill_holes(small > self.config.min_background * level)
        # The beam pattern makes intensity fall with range: divide each block row by its
        # level before the wide window, so far bins are not compared with brighter near ones.
        row_level = np.maximum(np.percentile(small, ROW_PERCENTILE, axis=1), 1e-12)[:, None]
        flat = (small / row_level).astype(np.float32)
        # A rank filter over blocks: dark objects covering less than BACKGROUND_RANK of the
        # window do not lower it (a closing or a mean would). np.partition over a strided
        # view is 3x faster than scipy.ndimage.percentile_filter on this small grid.
        kr, kb = self.rank_window
        padded = np.pad(flat, ((kr // 2, kr // 2), (kb // 2, kb // 2)), mode="edge")
        windows = sliding_window_view(padded, (kr, kb)).reshape(*flat.shape, kr * kb)
        k = int(BACKGROUND_RANK * (kr * kb - 1))
        ranked = np.partition(windows, k, axis=-1)[..., k] * row_level
        ranked = cv2.blur(ranked.astype(np.float32), (3, 3), borderType=cv2.BORDER_REPLICATE)
        background = cv2.resize(ranked, (nb, nr), interpolation=cv2.INTER_LINEAR)
        searched = cv2.resize(lit.astype(np.uint8), (nb, nr), interpolation=cv2.INTER_NEAREST)
        rows = cv2.resize(row_level.astype(np.float32), (1, nr), interpolation=cv2.INTER_LINEAR)
        return background, searched.astype(bool) & self.on_plate, rows

    def _regions(self, f: np.ndarray, ratio: np.ndarray, searched: np.ndarray
                 ) -> list[Region]:
        """Dark regions by hysteresis: bins under ``grow_ratio`` connected to one under
        ``dark_ratio``, closed over the window (a grating's openings between its bars)."""
        cfg = self.config
        seeds = ratio < cfg.dark_ratio
        if not seeds.any():
            return []
        grow = ((ratio < cfg.grow_ratio) & searched).astype(np.uint8)
        grow = cv2.morphologyEx(grow, cv2.MORPH_CLOSE, self.close_kernel) & searched.astype(
            np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(grow, connectivity=8)
        seeded = np.zeros(n, bool)
        seeded[labels[seeds & (grow > 0)]] = True
        seeded[0] = False
        # score = (1 - mean ratio) x sqrt(bins / 2) <= sqrt(bins / 2): regions too small to
        # reach min_score are not looked at.
        fewest = max(self.min_bins, int(np.ceil(2.0 * cfg.min_score**2)))
        nr, nb = ratio.shape
        out = []
        for i in np.flatnonzero(seeded & (stats[:, cv2.CC_STAT_AREA] >= fewest)):
            x0, y0, w, h = (int(v) for v in stats[i, :4])
            ys, xs = slice(y0, y0 + h), slice(x0, x0 + w)
            # A region touching the unsearched bins (or the fan's sides) may be cut off: the
            # edge of the near-range dark, of the bilge curving away, of an object half seen.
            if x0 == 0 or x0 + w == nb or not searched[
                    max(y0 - 1, 0):y0 + h + 1, x0 - 1:x0 + w + 1].all():
                continue
            rr, cc = np.nonzero(labels[ys, xs] == i)
            rr, cc = rr + ys.start, cc + xs.start
            if (1.0 - float(np.mean(ratio[rr, cc]))) * np.sqrt(rr.size / 2.0) < cfg.min_score:
                continue
            region = self._describe(rr, cc, f, ratio)
            if region is not None:
                out.append(region)
        return out

    def _describe(self, rr: np.ndarray, cc: np.ndarray, f: np.ndarray, ratio: np.ndarray
                  ) -> Region | None:
        cfg = self.config
        nr, nb = ratio.shape
        a = self.bin_area_m2[rr, cc]
        area = float(a.sum())
        if area < cfg.min_area_m2:
            return None
        x, y = self.plate_x[rr, cc], self.plate_y[rr, cc]
        cx, cy = float(np.sum(a * x) / area), float(np.sum(a * y) / area)
        dx, dy = x - cx, y - cy
        m = np.array([[np.sum(a * dx * dx), np.sum(a * dx * dy)],
                      [np.sum(a * dx * dy), np.sum(a * dy * dy)]]) / area
        evals, evecs = np.linalg.eigh(m)
        # A uniform rectangle of side L has variance L^2 / 12 along it.
        length, width = (float(np.sqrt(12.0 * max(v, 0.0))) for v in evals[::-1])
        if length > cfg.max_extent_m:
            return None
        axis = float(np.arctan2(evecs[1, 1], evecs[0, 1]))
        axis = float((axis + np.pi / 2) % np.pi - np.pi / 2)
        # Shadow test along the beams, on the region's core (its bins under dark_ratio, the
        # shadow itself rather than the darker speckle it grew into): the first core row of
        # each beam, and the cross-beam mean of the ratio at each offset before it.
        inside = ratio[rr, cc]
        core = inside < cfg.dark_ratio
        cr, ccc = rr[core], cc[core]
        order = np.lexsort((cr, ccc))
        beams, first = np.unique(ccc[order], return_index=True)
        near = cr[order][first]
        offsets = np.arange(1, self.lead_rows + 1)
        band_rows = near[None, :] - offsets[:, None]  # (lead, beams)
        ok = band_rows >= 0
        band = ratio[np.clip(band_rows, 0, nr - 1), beams[None, :]]
        counts = ok.sum(axis=1)
        profile = np.where(ok, band, 0.0).sum(axis=1) / np.maximum(counts, 1)
        profile[counts == 0] = 0.0
        k = int(np.argmax(profile)) if profile.size else 0
        # Relative to the plate beside the band (same rows, the beams either side): fouling
        # patches brighten both alike, a protrusion's face only the beams it shadows.
        side_cols = np.concatenate([np.arange(beams[0] - SIDE_BEAMS, beams[0]),
                                    np.arange(beams[-1] + 1, beams[-1] + 1 + SIDE_BEAMS)])
        side_cols = side_cols[(side_cols >= 0) & (side_cols < nb)]
        r0 = int(np.clip(np.min(near) - self.lead_rows, 0, nr - 1))
        r1 = int(np.clip(np.max(near), r0 + 1, nr))
        side = float(np.mean(ratio[r0:r1, side_cols])) if side_cols.size else 1.0
        lead = float(profile[k]) / max(side, 1e-6) if profile.size else 0.0
        lead_row = float(np.mean(near) - offsets[k]) if profile.size else float(np.mean(near))
        lead_row *= self.step
        mean_ratio = float(np.mean(inside))
        core_ratio = float(np.mean(np.sort(inside)[: max(inside.size // 2, 1)]))
        # Speckle alone has var / mean^2 = 1 per bin (fully developed, any mean); a grating's
        # bars and openings add their own contrast to it.
        raw = f[rr, cc]
        texture = float(np.var(raw) / max(float(np.mean(raw)) ** 2, 1e-12))
        score = float((1.0 - mean_ratio) * np.sqrt(rr.size / 2.0))
        step = self.step  # analysis rows -> image rows
        return Region(beams, near * step, np.array([cx, cy]), length, width, axis,
                      area, mean_ratio, core_ratio, texture, lead, lead_row, score)

    def classify(self, region: Region) -> Detection | None:
        """The detection a dark region makes (None: not an object, or beyond
        ``max_range_m``); see :func:`region_types`."""
        kind = str(region_types(self.config, region.core_ratio, region.lead_ratio,
                                region.mean_ratio, region.area_m2))
        det = self.as_type(region, kind) if kind else None
        return det if det is not None and det.range_m <= self.config.max_range_m else None

    def as_type(self, region: Region, kind: str) -> Detection | None:
        """The detection of a dark region taken as an object of type ``kind``: a shadow's
        protrusion lies between its bright face and the start of the shadow; an opening at
        the centroid of its footprint. None when the point is off the plate."""
        if kind == "anode":
            row = 0.5 * (region.lead_row + float(np.mean(region.near_row)))
            return self._detection(kind, region, row, float(np.mean(region.beam_cols)))
        row, col = self._pixel_of_plate(region.xy_p_m)
        return self._detection(kind, region, row, col, xy_p=region.xy_p_m)

    def _keel(self, local: np.ndarray, level: np.ndarray) -> list[Detection]:
        """The bilge keel: per beam, an isolated bright ridge with a shadow to the end of the
        range behind it (a fin higher than the sonar), over enough adjacent beams."""
        cfg = self.config
        nr, nb = local.shape
        # Bright against the plate at the same range; dark against the frame's lit level (the
        # noise floor does not fade with range as the plate does).
        bright = local > cfg.keel_ratio * level
        dark = local < cfg.keel_dark_ratio * float(np.max(level))
        last = nr - 1 - np.argmax(bright[::-1], axis=0)  # the farthest bright row of a beam
        last_lit = nr - 1 - np.argmax(~dark[::-1], axis=0)  # ... and its farthest not dark
        gap = self.face_gap_rows
        # Behind the ridge, a shadow to the end of the range.
        shadow = bright.any(axis=0) & (last_lit <= last + gap) & (
            nr - last >= self.keel_shadow_rows)
        cand = np.flatnonzero(shadow)
        if cand.size < self.keel_cols:
            return []
        # Before it, the dark of a hull curving away (a plate edge before the bilge is bright
        # there, not dark): the bright run ending at ``last`` starts after the last row that
        # is not bright before it; the band before that must be mostly dark.
        rows = np.arange(nr)[:, None]
        end = last[cand][None, :]
        run_start = np.max(np.where(~bright[:, cand] & (rows < end), rows, -1), axis=0) + 1
        ridge = self.keel_ridge_rows
        lo, hi = run_start - gap - ridge, run_start - gap
        band = (rows >= lo[None, :]) & (rows < hi[None, :])
        isolated = (lo >= 0) & (np.sum(dark[:, cand] & band, axis=0)
                                >= KEEL_ISOLATION_SHARE * ridge)
        ok = np.zeros(nb, bool)
        ok[cand[isolated]] = True
        # Speckle breaks beams out of a keel: join runs closer than the minimum length.
        ok = ndimage.binary_closing(ok, np.ones(self.keel_cols | 1, bool)) & shadow
        # One keel per frame (a ship has one per bilge and the sonar sees one side): the run
        # of beams with the strongest ridge.
        best: Detection | None = None
        for c0, c1 in _runs(ok):
            if c1 - c0 < self.keel_cols:
                continue
            cc = np.arange(c0, c1)
            x, y = self.plate_x[last[cc], cc], self.plate_y[last[cc], cc]
            good = np.isfinite(x)
            if good.sum() < 2:
                continue
            pts = np.column_stack([x[good], y[good]])
            k = int(np.argmin(np.hypot(pts[:, 0], pts[:, 1])))
            centred = pts - pts.mean(axis=0)
            _, _, vt = np.linalg.svd(centred, full_matrices=False)
            axis = float((np.arctan2(vt[0, 1], vt[0, 0]) + np.pi / 2) % np.pi - np.pi / 2)
            contrast = float(np.mean(local[last[cc], cc] / level[last[cc], 0]))
            score = float(contrast * np.sqrt(c1 - c0))
            if best is not None and score <= best.score:
                continue
            length = float(np.ptp(centred @ vt[0]))
            row, col = float(last[cc][good][k]) * self.step, float(cc[good][k])
            det = self._detection("bilge_keel", None, row, col, xy_p=pts[k], axis=axis,
                                  score=score, descriptor=np.array([length, 0.0, 0.0,
                                                                    contrast, 0.0]))
            best = det if det is not None else best
        return [] if best is None else [best]

    # --- geometry -------------------------------------------------------------------------------
    def _pixel_of_plate(self, xy_p: np.ndarray) -> tuple[float, float]:
        g = self.geometry
        h, t = g.height_m, np.deg2rad(g.tilt_deg)
        x, y = float(xy_p[0]), float(xy_p[1])
        r = np.sqrt(x * x + y * y + h * h)
        b = np.arctan2(y, x * np.cos(t) + h * np.sin(t))
        return float(g.row_of_range(r)), float(g.column_of_bearing(b))

    def _detection(self, kind: str, region: Region | None, row: float, col: float,
                   xy_p: np.ndarray | None = None, axis: float | None = None,
                   score: float | None = None, descriptor: np.ndarray | None = None
                   ) -> Detection | None:
        """A detection at polar pixel (row, col) (or plate point ``xy_p``) with the covariance
        of its type: the range and bearing sigmas through the plate projection; for the
        keel, a line, ``keel_sigma_across_m`` across its axis, ``line_sigma_along_m`` along."""
        g = self.geometry
        r = g.range_min_m + row * g.range_resolution_m
        b = float(np.interp(col, np.arange(g.n_beams), g.bearings_rad))
        if xy_p is None:
            xy_p = np.array(polar_to_plate(g, r, b), dtype=float)
        if not np.all(np.isfinite(xy_p)):
            return None
        if region is not None:
            axis = region.axis_rad
            score = region.score
            descriptor = np.array([region.length_m, region.width_m, region.area_m2,
                                   region.mean_ratio, region.lead_ratio])
        cfg = self.config
        if kind == "bilge_keel":
            u = np.array([np.cos(axis), np.sin(axis)])
            n = np.array([-u[1], u[0]])
            cov = (cfg.line_sigma_along_m**2 * np.outer(u, u)
                   + cfg.keel_sigma_across_m**2 * np.outer(n, n))
        else:
            jac = plate_jacobian(g, xy_p[0], xy_p[1])
            sigma = cfg.position_sigma(kind)
            cov = jac @ np.diag([sigma.range_m**2, np.deg2rad(sigma.bearing_deg) ** 2]) @ jac.T
        xy_b = xy_p + np.array([g.mount_x_m, g.mount_y_m])
        return Detection(kind, float(score), xy_b, cov, float(r), b, float(row), float(col),
                         float(axis), descriptor)


def region_types(config: ObjectDetectorConfig, core_ratio: np.ndarray | float,
                 lead_ratio: np.ndarray | float, mean_ratio: np.ndarray | float,
                 area_m2: np.ndarray | float) -> np.ndarray:
    """The type of dark regions from their features ("" where none), elementwise.

    Openings and shadows return nothing: their core is black, under ``hole_ratio`` (a large
    region, of a grating's size, under ``hole_ratio_large``: the window's smear at the edges
    weighs less in it); a shadow has its protrusion's bright return before it
    (``lead_ratio``), an anode; an opening without one is a hole. A grating's bars return,
    so its core is grey (under ``grating_ratio``), its mean under ``grating_mean_ratio``,
    and it is large (``grating_min_area_m2``).
    """
    core, area = np.asarray(core_ratio), np.asarray(area_m2)
    large = area >= config.grating_min_area_m2
    black = core < np.where(large, config.hole_ratio_large, config.hole_ratio)
    shadow = black & (np.asarray(lead_ratio) >= config.lead_ratio)
    grating = (~black & large & (core < config.grating_ratio)
               & (np.asarray(mean_ratio) < config.grating_mean_ratio))
    return np.where(shadow, "anode", np.where(black, "hole", np.where(
        grating, "sea_chest_grating", "")))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of the runs of True in a 1-D bool array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))
