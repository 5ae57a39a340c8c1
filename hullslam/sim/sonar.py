"""Forward-looking sonar renderer: exact hull geometry, beam pattern, shadows, image defects.

Frames. Body B (robot): x forward, y left, z out of the hull, origin on the hull surface at the
robot centre. Sonar S: at (mount_x_m, mount_y_m, height_m) in B, its x axis tilted down (towards
the hull) by tilt_deg about its y axis, so bRs = Ry(tilt). A point p_s in S has slant range
|p_s|, bearing atan2(y, x) (left +) and elevation asin(z / r) (0 on the beam axis, + towards
the body horizon).

Image formation (thesis Section 3-1-3). The hull is sampled on a fixed grid, fixed to the sonar:
for every sub-range-bin r_k (``range_oversampling`` per bin) and every beam bearing theta_j
(plus margins) the grid holds the point where that ray meets a flat hull plate. Per frame the
grid is laid on the chart at the robot's pose (the chart is an isometric unrolling, so this is
exact on the developable midbody); each sample carries its plate area dA and receives
reflectivity(s, g, t) from the appearance. On a flat region without relief the geometry of each
sample (range, bearing, elevation, incidence) does not depend on the pose and is precomputed;
samples on a curved region (the bilge), beyond the robot's plate, or with relief (anodes, bilge
keel) are lifted onto the true hull and projected exactly. A sample returns

    reflectivity * cos(incidence)^grazing_exponent * B(elevation) * dA / (r dtheta dr)

into its (range, bearing) bin (np.bincount), where B is the two-way elevation beam pattern
(Gaussian, -3 dB full width elevation_width_deg) and dA / (r dtheta dr) is the area a bin
covers relative to its nominal area, i.e. what the sonar's time-varying gain leaves after it
has compensated the spreading loss. Samples facing away (the far side of the bilge) return
nothing; openings have reflectivity 0. Shadows: protruding samples (relief > 2 cm) mark, per
beam, the elevation interval they cover from their range on; samples farther away inside it
are shadowed. Then: azimuth blur (beam_width_deg), waterline reflections and reverberation,
inhomogeneous insonification and beam stripes (fixed per renderer), additive noise floor and
multiplicative gamma speckle (shape speckle_looks, mean 1), gain, clip and quantisation. The
speckle's hull-fixed part (``sonar.speckle_model``) is either one value per hull cell of one
range bin ("cells", the default for now) or a continuous complex scatterer field on the hull
summed over each bin's resolution cell ("resolution_cell": the bin in range, the azimuth beam
pattern), which moves with the hull for sub-bin motion and makes neighbouring beams overlap
(``SonarRenderer._build_speckle``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import special
from scipy.ndimage import uniform_filter1d
from scipy.signal import lfilter

from hullslam import HullSlamError
from hullslam.config.schema import SonarConfig
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.sim.appearance import WELD_GAIN, Appearance, value_noise

MIN_RELIEF_M = 0.005  # relief below this (weld beads, paint) is shading only, not geometry
OCCLUDER_M = 0.02  # relief above this casts shadows
SHADOW_GAP_M = 0.03  # a sample this far behind an occluder in range can be in its shadow
LIT_BEAM = 0.1  # a sample counts for visibility where the beam pattern is at least this
BEARING_MARGIN_DEG = 4.0  # extra grid bearings each side (curved hull, relief)
RANGE_MARGIN_M = 0.5  # extra grid ranges beyond range_max_m (curved hull)
COARSE = (8, 2)  # grid stride (range, bearing) on which the smooth fouling is evaluated
HULL_LUT_M = 0.001  # girth step of the section look-up table (nearest entry)
WAVE_AMPLITUDE_M = 0.25
SPECKLE_TABLE_BITS = 20  # 2^20 hull-fixed scatterer variates, indexed by a hash of the node
SPECKLE_BLOCK = 64  # the scatterer lattice is hashed and kept in blocks of 64 x 64 nodes
SPECKLE_SUB_RANGE = 1  # samples of the scatterer field per range bin (the bin averages them)
SPECKLE_FIELD_SIGMA = 1.0  # Gaussian smoothing of the scatterer lattice, nodes
SPECKLE_CALIBRATION_FRAMES = 12  # fields that measure the normalisation of the hull-fixed part
EXP_TABLE_MAX = 40.0  # exponential variates beyond this (probability 4e-18) are clipped
REVERB_LENGTH_M = 0.8  # decay length of the wave reverberation tail


@dataclass(frozen=True)
class SonarRender:
    """One rendered frame.

    image: polar image (n_range_bins, n_beams), uint16 (bit_depth 16) or uint8, row 0 nearest.
    visible_ids: ids of the objects whose insonified, unshadowed samples fall into at least
    ``visible_min_bins`` image bins, sorted.
    """

    image: np.ndarray
    visible_ids: tuple[str, ...]


def _hash_nodes(i: np.ndarray, j: np.ndarray, key: np.uint32) -> np.ndarray:
    """A 32-bit multiply-xorshift hash of hull lattice nodes (i, j) (uint32 arrays); its top
    bits index a table of variates."""
    h = (i * np.uint32(0x9E3779B1)) ^ (j * np.uint32(0x85EBCA77)) ^ key
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    return h


def _field_ksize() -> int:
    return 2 * int(np.ceil(3.0 * SPECKLE_FIELD_SIGMA)) + 1


EXP_TABLE_SIZE = 16384  # steps of the exponential-to-Gamma table over [0, EXP_TABLE_MAX]


def _exp_to_gamma_table(shape: float) -> np.ndarray:
    """Gamma(shape) quantiles of a unit exponential variate x at x = k EXP_TABLE_MAX / size,
    k = 0..size (and once more the last, so that linear interpolation needs no test)."""
    x = np.linspace(0.0, EXP_TABLE_MAX, EXP_TABLE_SIZE + 1)
    y = special.gammainccinv(shape, np.exp(-x))
    return np.append(y, y[-1]).astype(np.float32)


def _gamma_of_exp(x: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Gamma variates of unit exponential variates x: linear interpolation in the table."""
    t = np.minimum(x, np.float32(EXP_TABLE_MAX)) * np.float32(EXP_TABLE_SIZE / EXP_TABLE_MAX)
    k = t.astype(np.int32)
    t -= k
    lo = np.take(table, k)
    return lo + t * (np.take(table, k + 1) - lo)


def _beam(el: np.ndarray, width_rad: float) -> np.ndarray:
    """Two-way elevation beam pattern, 1 on the axis, 0.5 at +-width/2."""
    return np.exp(np.float32(-4.0 * np.log(2.0) / width_rad**2) * el * el)


class SonarRenderer:
    """Renders polar sonar images of the hull at robot poses given in chart coordinates.

    Args:
        sonar: the sonar config (geometry, defects, gain). hull: the hull chart.
        objects: the map (for ids in ``visible_ids``); must be the appearance's objects.
        appearance: reflectivity and relief of the world.
        seed, rng: the generator drawing the fixed per-instance defects (insonification,
            beam stripes) and, when ``render`` gets none, the per-frame speckle.
        range_oversampling: grid samples per range bin.
        mount_yaw_rad: the head's heading on the robot (about body z, left +): a mounting
            error, which sonar.yaml (no such field) takes to be 0.
        blind: time windows (t_start_s, t_end_s) in which the sonar sees no hull, only its
            noise floor and speckle (aerated water, a knocked head).
    """

    def __init__(self, sonar: SonarConfig, hull: Hull, objects: list[HullObject],
                 appearance: Appearance, seed: int | None = None,
                 rng: np.random.Generator | None = None, range_oversampling: int = 2,
                 mount_yaw_rad: float = 0.0,
                 blind: tuple[tuple[float, float], ...] = ()) -> None:
        if [o.id for o in objects] != [o.id for o in appearance.objects]:
            raise HullSlamError("SonarRenderer: objects differ from the appearance's objects")
        self.rng = rng if rng is not None else np.random.default_rng(
            0 if seed is None else seed)
        self.sonar, self.hull, self.appearance = sonar, hull, appearance
        self.ids = [o.id for o in objects]
        geo = sonar.geometry()
        self.nr, self.nb = geo.shape
        self.r0, self.dr = geo.range_min_m, geo.range_resolution_m
        bearings = geo.bearings_rad
        self.theta0, self.dth = float(bearings[0]), float(bearings[0] - bearings[1])
        self.h = sonar.height_m
        t = np.deg2rad(sonar.tilt_deg)
        self.tilt = t
        self.bRs = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
        self.mount_yaw = float(mount_yaw_rad)
        self.blind = tuple(blind)
        if self.mount_yaw != 0.0:  # about body z, after the tilt: the plate hits are the same
            c, sn = np.cos(self.mount_yaw), np.sin(self.mount_yaw)
            self.bRs = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]]) @ self.bRs
        self.mount = np.array([sonar.mount_x_m, sonar.mount_y_m, sonar.height_m])
        self.ew = np.deg2rad(sonar.elevation_width_deg)
        self.p = sonar.grazing_exponent
        self.full = float(2**sonar.bit_depth - 1)
        self._build_grid(range_oversampling)
        self._build_defects()
        self._build_speckle(geo)
        g_lut = np.arange(-1.0, hull.girth_total_m + 1.0, HULL_LUT_M)
        pts, frames = hull.point(0.0, g_lut), hull.frame(0.0, g_lut)
        self._lut_g0 = float(g_lut[0])
        # y, z of the section and the girth tangent (e_g_y, e_g_z), every HULL_LUT_M of girth.
        self._lut = [np.ascontiguousarray(q, np.float32) for q in
                     (pts[:, 1], pts[:, 2], frames[:, 1, 1], frames[:, 2, 1])]

    # --- pose-independent precomputation ---------------------------------------------------
    def _build_speckle(self, geo) -> None:
        """The hull-fixed speckle of ``sonar.speckle_model``: "cells" (below) or
        "resolution_cell" (:meth:`_build_resolution_cell_speckle`)."""
        if self.sonar.speckle_model == "resolution_cell":
            self._build_resolution_cell_speckle()
            return
        # "cells": Gamma(persistence * looks) variates, one per hull cell of one range bin,
        # looked up by a hash of the cell (no spatial period) at each bin centre. Gamma(a) +
        # Gamma(b) = Gamma(a + b), so with the per-frame Gamma((1 - persistence) * looks) the
        # speckle stays exactly Gamma(looks) distributed, with frame-to-frame correlation
        # ``persistence`` wherever a bin sees the same hull cell again.
        looks, keep = self.sonar.speckle_looks, self.sonar.speckle_persistence
        self._speckle_table = None
        if keep > 0:
            self._speckle_table = self.rng.standard_gamma(keep * looks,
                                                          size=1 << SPECKLE_TABLE_BITS,
                                                          dtype=np.float32)
            self._speckle_key = np.uint32(self.rng.integers(0, 2**32 - 1))
        p_s, _, _ = self._plate(np.maximum(geo.ranges_m, 1e-3), geo.bearings_rad)
        ub, vb = self._body_uv(p_s)
        self._bin_u, self._bin_v = ub.astype(np.float32), vb.astype(np.float32)

    def _cell_speckle(self, s_m: float, g_m: float, cy: float, sy: float,
                      rng: np.random.Generator) -> np.ndarray:
        """The "cells" model's speckle (n_range_bins, n_beams), Gamma(looks) / looks."""
        looks, keep = self.sonar.speckle_looks, self.sonar.speckle_persistence
        shape = self._bin_u.shape
        if keep >= 1.0:
            fresh = np.float32(0.0)
        elif keep == 0.0 and looks == 1.0:  # shape 1 is exponential, which numpy draws faster
            fresh = rng.standard_exponential(size=shape, dtype=np.float32)
        else:
            fresh = rng.standard_gamma((1.0 - keep) * looks, size=shape, dtype=np.float32)
        if self._speckle_table is None:
            return fresh * np.float32(1.0 / looks)
        s = s_m + cy * self._bin_u - sy * self._bin_v
        g = g_m + sy * self._bin_u + cy * self._bin_v
        inv_cell = np.float32(1.0 / self.dr)
        i = np.floor(s * inv_cell).astype(np.int32).view(np.uint32)
        j = np.floor(g * inv_cell).astype(np.int32).view(np.uint32)
        h = _hash_nodes(i, j, self._speckle_key)
        fixed = self._speckle_table[h >> np.uint32(32 - SPECKLE_TABLE_BITS)]
        return (fixed + fresh) * np.float32(1.0 / looks)

    def _build_resolution_cell_speckle(self) -> None:
        """The speckle's resolution cell, its hull-fixed scatterer field and its look-up tables.

        Each bin's echo is the coherent sum of the hull's scatterers over its resolution cell:
        the bin in range (``SPECKLE_SUB_RANGE`` samples, a box; one suffices while the field
        is correlated over about two bins) times the azimuth beam pattern
        (Gaussian amplitude whose intensity has the -3 dB full width ``beam_width_deg``), so
        neighbouring beams are as correlated as their overlap makes them. The hull-fixed part
        is a complex Gaussian field on the hull: a lattice of complex normal variates every
        range bin (looked up by a hash of the lattice node: no spatial period), smoothed by a
        Gaussian of one node and interpolated bilinearly, so it moves with the hull
        continuously. It is sampled at sub-beam bearings (per band of rows, at most one node
        apart at the band's far edge), summed over the resolution cell, and its intensity (an
        exponential variate) is mapped to Gamma(persistence * looks) by its quantiles. The
        per-frame part, Gamma((1 - persistence) * looks), is white in range and filtered by the
        same beam pattern across beams. Gamma(a) + Gamma(b) = Gamma(a + b): the speckle is
        Gamma(looks) / looks at every bin, with frame-to-frame correlation ``persistence``
        wherever a bin sees the same hull again.
        """
        looks, keep = self.sonar.speckle_looks, self.sonar.speckle_persistence
        sigma = np.sqrt(2.0) * np.deg2rad(self.sonar.beam_width_deg) / 2.3548  # amplitude, rad
        half = max(1, int(np.ceil(3.0 * sigma / self.dth)))  # beams each side of a beam
        k = np.exp(-0.5 * (np.arange(-half, half + 1) * self.dth / sigma) ** 2)
        self._fresh_kernel = (k / np.sqrt(np.sum(k * k))).astype(np.float32)[None, :]
        self._fresh_table = _exp_to_gamma_table((1.0 - keep) * looks) if keep < 1.0 else None
        self._fixed_table = None
        if keep <= 0:
            return
        self._fixed_table = _exp_to_gamma_table(keep * looks)
        # Real and imaginary parts of the scatterers, E |c|^2 = 1.
        self._speckle_field = self.rng.standard_normal((2, 1 << SPECKLE_TABLE_BITS),
                                                       dtype=np.float32) * np.float32(0.5**0.5)
        self._speckle_key = np.uint32(self.rng.integers(0, 2**32 - 1))
        self._blocks: dict[tuple[int, int], np.ndarray] = {}  # the last frame's lattice blocks
        # Beam pattern (amplitude): the sum over a beam's sub-beam bearings (a box of one beam
        # spacing), then a Gaussian across beams, narrower by the box's variance; beams
        # farther apart than that (a sparse fan) keep the box alone.
        var_k = sigma**2 - self.dth**2 / 12.0
        m = np.arange(-half, half + 1)
        kb = (np.exp(-0.5 * (m * self.dth) ** 2 / var_k) if var_k > 0 else (m == 0) * 1.0)
        self._beam_kernel = kb.astype(np.float32)[None, :]
        # Sub-beam bearings per beam: at most one node (one range bin) apart at each bin's far
        # edge, odd (one on every beam's axis); rows with the same count form a band.
        r_far = self.r0 + (np.arange(self.nr) + 1.0) * self.dr
        n_sub = np.maximum(np.ceil(r_far * self.dth / self.dr).astype(int), 1)
        n_sub += 1 - n_sub % 2
        cuts = [0, *(np.flatnonzero(np.diff(n_sub)) + 1), self.nr]
        self._bands: list[tuple[int, int, np.ndarray]] = []  # rows k0:k1, sample offsets
        self._fixed_var = np.empty((self.nr, self.nb), np.float32)
        outline: list[np.ndarray] = []
        for k0, k1 in zip(cuts[:-1], cuts[1:], strict=True):
            n = int(n_sub[k0])
            sub = (np.arange((k1 - k0) * SPECKLE_SUB_RANGE) + 0.5) / SPECKLE_SUB_RANGE - 0.5
            r = self.r0 + (k0 + sub) * self.dr
            off = (np.arange((self.nb + 2 * half) * n) - half * n - (n - 1) / 2) / n  # beams
            p_s, _, _ = self._plate(np.maximum(r, 1e-3), self.theta0 - off * self.dth)
            u, v = self._body_uv(p_s)
            # (g, s) lattice offsets of every sample from the robot, in nodes (cv2.transform).
            self._bands.append((k0, k1, np.dstack([u, v]).astype(np.float32) / self.dr))
            self._fixed_var[k0:k1] = self._cell_variance(u, v, n, kb) / (
                SPECKLE_SUB_RANGE * n) ** 2  # of the mean over the samples, not their sum
            outline += [np.stack([u[[0, -1]].ravel(), v[[0, -1]].ravel()]),
                        np.stack([u[:, [0, -1]].ravel(), v[:, [0, -1]].ravel()])]
        self._sp_outline = tuple(np.concatenate(outline, axis=1))
        # The bilinear interpolation between nodes lowers the variance by a share that the
        # model above leaves out: measured per range row on SPECKLE_CALIBRATION_FRAMES fields
        # far apart on the hull (independent nodes), averaged over the beams, smoothed in range.
        cal = np.mean([self._fixed_intensity(1000.0 + 53.3 * k, 7.1 * k, 1.0, 0.0)
                       for k in range(SPECKLE_CALIBRATION_FRAMES)], axis=0)
        ratio = uniform_filter1d(cal[:, half:-half].mean(axis=1), 33, mode="nearest")
        self._fixed_var *= ratio[:, None].astype(np.float32)

    def _cell_variance(self, u: np.ndarray, v: np.ndarray, n_sub: int, kb: np.ndarray
                       ) -> np.ndarray:
        """Expected |sum|^2 over the resolution cells of a band of rows, sampled at plate
        points (u, v) (SPECKLE_SUB_RANGE rows per bin, n_sub sub-beam bearings per beam, beam
        kernel kb): the field's covariance is C0 exp(-d^2 / (4 a^2)) for Gaussian smoothing of
        sigma = one node (C0 = the kernel's sum of squares), separable along range and across
        it on the locally orthogonal polar grid."""
        half, nr_sub = kb.size // 2, SPECKLE_SUB_RANGE
        rows = u.shape[0] // nr_sub
        k1 = cv2.getGaussianKernel(_field_ksize(), SPECKLE_FIELD_SIGMA).ravel()
        c0 = float(np.sum(k1 * k1)) ** 2
        rho2 = 4.0 * (SPECKLE_FIELD_SIGMA * self.dr) ** 2
        mid = half * n_sub + (n_sub - 1) // 2 + n_sub * np.arange(self.nb)  # beam axes
        ur = u[:, mid].reshape(rows, nr_sub, self.nb)
        vr = v[:, mid].reshape(rows, nr_sub, self.nb)
        d2 = (ur[:, :, None] - ur[:, None]) ** 2 + (vr[:, :, None] - vr[:, None]) ** 2
        var_r = np.exp(-d2 / rho2).sum(axis=(1, 2))  # box of nr_sub samples, weights 1
        centre = np.arange(rows) * nr_sub + (nr_sub - 1) // 2
        step2 = ((u[centre][:, mid + 1] - u[centre][:, mid]) ** 2  # to the next sub-beam
                 + (v[centre][:, mid + 1] - v[centre][:, mid]) ** 2)
        wk = np.repeat(kb, n_sub)  # the weights of the sub-beam bearings of one beam's sum
        var_t = np.zeros_like(step2)
        for m in range(wk.size):  # lag m between sub-beam bearings, counted both ways
            var_t += (1 + (m > 0)) * np.dot(wk[: wk.size - m], wk[m:]) * np.exp(
                -(m * m) * step2 / rho2)
        return c0 * var_r * var_t

    def _speckle(self, s_m: float, g_m: float, cy: float, sy: float,
                 rng: np.random.Generator) -> np.ndarray:
        """Speckle (n_range_bins, n_beams), Gamma(looks) / looks, mean 1."""
        if self.sonar.speckle_model == "cells":
            return self._cell_speckle(s_m, g_m, cy, sy, rng)
        out = np.zeros((self.nr, self.nb), np.float32)
        if self._fresh_table is not None:
            half = self._fresh_kernel.shape[1] // 2
            z = rng.standard_normal((2, self.nr, self.nb + 2 * half), dtype=np.float32)
            re, im = (cv2.filter2D(p, -1, self._fresh_kernel)[:, half:half + self.nb] for p in z)
            out += _gamma_of_exp(np.float32(0.5) * (re * re + im * im), self._fresh_table)
        if self._fixed_table is not None:
            out += _gamma_of_exp(self._fixed_intensity(s_m, g_m, cy, sy), self._fixed_table)
        return out * np.float32(1.0 / self.sonar.speckle_looks)

    def _fixed_intensity(self, s_m: float, g_m: float, cy: float, sy: float) -> np.ndarray:
        """|hull-fixed field summed over each bin's resolution cell|^2 / its expectation."""
        a = self.dr
        half = self._beam_kernel.shape[1] // 2
        ou, ov = self._sp_outline
        pad = _field_ksize() // 2 + 3
        s_out, g_out = s_m + cy * ou - sy * ov, g_m + sy * ou + cy * ov
        i0 = int(np.floor(s_out.min() / a)) - pad
        j0 = int(np.floor(g_out.min() / a)) - pad
        i1 = int(np.floor(s_out.max() / a)) + pad
        j1 = int(np.floor(g_out.max() / a)) + pad
        i0, j0 = i0 - i0 % SPECKLE_BLOCK, j0 - j0 % SPECKLE_BLOCK
        nbi, nbj = (i1 - i0) // SPECKLE_BLOCK + 1, (j1 - j0) // SPECKLE_BLOCK + 1
        tile = np.empty((2, nbi * SPECKLE_BLOCK, nbj * SPECKLE_BLOCK), np.float32)
        used = {}
        for bi in range(nbi):
            for bj in range(nbj):
                key = (i0 // SPECKLE_BLOCK + bi, j0 // SPECKLE_BLOCK + bj)
                block = self._blocks.get(key)
                if block is None:
                    block = self._lattice_block(*key)
                used[key] = block
                tile[:, bi * SPECKLE_BLOCK:(bi + 1) * SPECKLE_BLOCK,
                     bj * SPECKLE_BLOCK:(bj + 1) * SPECKLE_BLOCK] = block
        self._blocks = used  # the next frame mostly sees the same hull again
        ksz = _field_ksize()
        # Lattice coordinates (g, s) of every sample, relative to the tile's first node.
        to_tile = np.array([[sy, cy, g_m / a - j0], [cy, -sy, s_m / a - i0]])
        lattice = [cv2.GaussianBlur(part, (ksz, ksz), SPECKLE_FIELD_SIGMA) for part in tile]
        beams = np.empty((2, self.nr, self.nb + 2 * half), np.float32)
        for k0, k1, uv in self._bands:
            maps = cv2.transform(uv, to_tile)
            for part, out in zip(lattice, beams, strict=True):  # real, imaginary part
                f = cv2.remap(part, maps, None, cv2.INTER_LINEAR)  # all inside the tile
                # Mean over each bin's samples (an exact box average for integer factors).
                out[k0:k1] = cv2.resize(f, (out.shape[1], k1 - k0),
                                        interpolation=cv2.INTER_AREA)
        amp = [cv2.filter2D(b, -1, self._beam_kernel)[:, half:half + self.nb] for b in beams]
        return (amp[0] ** 2 + amp[1] ** 2) / self._fixed_var

    def _lattice_block(self, bi: int, bj: int) -> np.ndarray:
        """Scatterers (real, imaginary part) of the SPECKLE_BLOCK^2 lattice nodes from node
        (bi, bj) * SPECKLE_BLOCK: a 32-bit multiply-xorshift hash of the node, whose top bits
        index the table."""
        base_i, base_j = bi * SPECKLE_BLOCK, bj * SPECKLE_BLOCK
        n = np.arange(SPECKLE_BLOCK, dtype=np.int64)
        ii = (base_i + n).astype(np.uint32)[:, None]
        jj = (base_j + n).astype(np.uint32)[None, :]
        h = _hash_nodes(ii, jj, self._speckle_key)
        return np.take(self._speckle_field, h >> np.uint32(32 - SPECKLE_TABLE_BITS), axis=1)

    def _plate(self, r: np.ndarray, th: np.ndarray) -> tuple[np.ndarray, ...]:
        """Where the rays (r, theta) meet the flat plate z_B = 0 (grids of r x theta).

        Solves -sin(t) cos(theta) cos(e) + cos(t) sin(e) = -h / r for the elevation e.
        Returns p_s (3, K, J), elevation e, and ``valid`` (the ray reaches the plate).
        """
        rr, tt = np.meshgrid(r, th, indexing="ij")
        st, ct = np.sin(self.tilt), np.cos(self.tilt)
        k = np.hypot(st * np.cos(tt), ct)
        alpha = np.arctan2(st * np.cos(tt), ct)
        q = self.h / (rr * k)
        valid = q < 1.0
        e = alpha - np.arcsin(np.minimum(q, 1.0))
        p_s = rr * np.stack([np.cos(e) * np.cos(tt), np.cos(e) * np.sin(tt), np.sin(e)])
        return p_s, e, valid

    def _body_uv(self, p_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p_b = np.einsum("ij,jkl->ikl", self.bRs, p_s) + self.mount[:, None, None]
        return p_b[0], p_b[1]

    def _build_grid(self, n_sub: int) -> None:
        mc = int(np.ceil(np.deg2rad(BEARING_MARGIN_DEG) / self.dth))
        self.mc = mc
        sc, jc = COARSE
        n_cols = self.nb + 2 * mc
        n_cols += (-n_cols) % jc
        th = self.theta0 - (np.arange(n_cols) - mc) * self.dth
        i_lo = max(0, int(np.floor((self.h - self.r0) / self.dr)))
        i_hi = self.nr + int(np.ceil(RANGE_MARGIN_M / self.dr))
        n_rows = (i_hi - i_lo) * n_sub
        n_rows += (-n_rows) % sc
        sub = (np.arange(n_rows) + 0.5) / n_sub - 0.5  # sub-bin offsets, in bins
        r = self.r0 + (i_lo + sub) * self.dr
        p_s, e, valid = self._plate(r, th)
        u, v = self._body_uv(p_s)
        # Plate area of each sample: |d(u, v)/dk x d(u, v)/dj| for unit index steps.
        du_k, du_j = np.gradient(u)
        dv_k, dv_j = np.gradient(v)
        d_area = np.abs(du_k * dv_j - du_j * dv_k)
        rr = np.broadcast_to(r[:, None], u.shape)
        area_norm = d_area / (rr * self.dth * self.dr)  # bin area relative to r dtheta dr
        cos_inc = self.h / rr
        w = _beam(e, self.ew) * cos_inc**self.p * area_norm * valid
        row = np.rint((rr - self.r0) / self.dr).astype(np.int64)
        col = np.broadcast_to(np.arange(n_cols)[None, :] - mc, u.shape)
        inside = valid & (row >= 0) & (row < self.nr) & (col >= 0) & (col < self.nb)
        self.trash = self.nr * self.nb
        idx = np.where(inside, row * self.nb + col, self.trash)
        plate = np.bincount(idx.ravel(), w.ravel(), minlength=self.trash + 1)[:-1]
        # "Source level": a flat plate of reflectivity 1 peaks at intensity 1.
        centre = plate.reshape(self.nr, self.nb)[:, self.nb // 2 - self.nb // 8:
                                                 self.nb // 2 + self.nb // 8 + 1]
        self.norm = float(1.0 / max(centre.mean(axis=1).max(), 1e-12))
        self.shape = u.shape
        self.U, self.V = u.astype(np.float32), v.astype(np.float32)
        self.w_flat = (w * self.norm).astype(np.float32).ravel()
        self.area_range = (d_area * valid * (self.norm / (self.dth * self.dr))
                           ).astype(np.float32).ravel()
        self.idx_flat = idx.ravel()
        self.row_flat = np.where(inside, row, -1).reshape(-1)
        self.col_flat = np.where(inside, col, -1).reshape(-1)
        self.el_flat = e.astype(np.float32).reshape(-1)
        self.lit_flat = (inside & (_beam(e, self.ew) >= LIT_BEAM)).ravel()
        self.r_grid = r
        # Ground footprint of a sample radially and tangentially (m), and its ground azimuth.
        self.a_rad = np.hypot(du_k, dv_k).astype(np.float32)
        self.a_tan = np.hypot(du_j, dv_j).astype(np.float32)
        self.foot = np.maximum(self.a_rad, self.a_tan)
        self.reach_m = 0.5 * float(self.foot[valid].max())
        self.a2r_row = np.mean(self.a_rad**2, axis=1)
        self.a2t_row = np.mean(self.a_tan**2, axis=1)
        # Ground azimuth of each grid column (at far range, where it matters for thin lines).
        self.phi_col = np.arctan2(v[-1] - self.mount[1], u[-1] - self.mount[0])
        edge = np.zeros(u.shape, bool)
        edge[[0, -1], :] = True
        edge[:, [0, -1]] = True
        self.outline_u, self.outline_v = u[edge], v[edge]
        # Coarse grid at the centres of (sc x jc) blocks, so cv2.resize maps it back exactly.
        rc = self.r0 + (i_lo + (np.arange(n_rows // sc) * sc + (sc - 1) / 2 + 0.5) / n_sub
                        - 0.5) * self.dr
        thc = self.theta0 - (np.arange(n_cols // jc) * jc + (jc - 1) / 2 - mc) * self.dth
        pc, _, _ = self._plate(rc, thc)
        uc, vc = self._body_uv(pc)
        self.Uc, self.Vc = uc.astype(np.float32), vc.astype(np.float32)

    def _build_defects(self) -> None:
        """Insonification and beam-stripe gain maps, fixed for this sonar instance."""
        cfg, rng = self.sonar, self.rng
        rel_th = np.linspace(1.0, -1.0, self.nb)[None, :]
        rel_r = np.linspace(0.0, 1.0, self.nr)[:, None]
        field = np.zeros((self.nr, self.nb))
        for _ in range(3):
            kt, kr, ph = rng.uniform(1.0, 4.0), rng.uniform(0.5, 3.0), rng.uniform(0, 2 * np.pi)
            field += np.cos(np.pi * (kt * rel_th + kr * rel_r) + ph)
        field /= max(field.std(), 1e-9)
        ins = 1.0 + cfg.insonification_contrast * (0.5 * field - rel_th**2 + 1.0 / 3.0)
        n = rng.standard_normal(self.nb + 2)
        n = np.convolve(n, [0.25, 0.5, 0.25], mode="valid") / np.sqrt(0.375)
        period = max(3.0, 1.5 / np.rad2deg(self.dth))  # beam overlap, about every 1.5 deg
        stripes = 1.0 + cfg.beam_stripe_contrast * (
            0.7 * n + 0.5 * np.cos(2 * np.pi * np.arange(self.nb) / period + rng.uniform(0, 6)))
        self.gain_map = np.maximum(ins * stripes[None, :], 0.05).astype(np.float32)
        self.blur_sigma = np.deg2rad(cfg.beam_width_deg) / self.dth / 2.3548
        self._wave_seed = int(rng.integers(0, 2**31 - 1))
        self._wave_dir = rng.uniform(0, 2 * np.pi)

    # --- per frame ---------------------------------------------------------------------------
    def render(self, s_m: float, g_m: float, yaw_rad: float, t_s: float,
               rng: np.random.Generator | None = None) -> SonarRender:
        """Render the frame of a robot at chart (s_m, g_m) m, yaw_rad (0 = +s), time t_s s.

        ``rng`` draws this frame's speckle and waterline jitter (default: the renderer's).
        """
        rng = rng if rng is not None else self.rng
        hull, app = self.hull, self.appearance
        n_cols = self.shape[1]
        sRb, st = hull.pose(float(s_m), float(g_m), float(yaw_rad))
        sRs = (sRb @ self.bRs).astype(np.float32)
        t_son = (st + sRb @ self.mount).astype(np.float32)
        if any(t0 <= t_s < t1 for t0, t1 in self.blind):
            # No echo: the noise is the receiver's, drawn anew (nothing fixed to the hull).
            looks = self.sonar.speckle_looks
            speckle = rng.standard_gamma(looks, size=(self.nr, self.nb),
                                         dtype=np.float32) * np.float32(1.0 / looks)
            nothing = np.zeros((self.nr, self.nb), np.float32)
            return SonarRender(self._finish(nothing, speckle, sRs, t_son, float(st[2]),
                                            float(t_s), rng, echoes=False), ())
        cy, sy = np.float32(np.cos(yaw_rad)), np.float32(np.sin(yaw_rad))
        s0, g0 = np.float32(s_m), np.float32(g_m)
        # Chart position of every sample: the grid is unrolled onto the chart at the pose.
        S = s0 + (cy * self.U - sy * self.V)
        G = g0 + (sy * self.U + cy * self.V)
        so = s_m + cy * self.outline_u - sy * self.outline_v
        go = g_m + sy * self.outline_u + cy * self.outline_v
        s_lo, s_hi, g_lo, g_hi = float(so.min()), float(so.max()), float(go.min()), float(go.max())

        # --- appearance --------------------------------------------------------------------------
        Sc = s0 + (cy * self.Uc - sy * self.Vc)
        Gc = g0 + (sy * self.Uc + cy * self.Vc)
        rho = cv2.resize(app.plate_reflectivity(Sc, Gc, float(t_s)), (n_cols, self.shape[0]),
                         interpolation=cv2.INTER_LINEAR)
        rho_f = rho.reshape(-1)
        labels: list[tuple[np.ndarray, np.ndarray]] = []  # (flat sample indices, object index)
        # Weld beads, box-filtered over the sample's footprint across the line, brighter the
        # more squarely they face the sonar (cos of the angle between ray and line normal).
        cos_b = np.cos(self.phi_col + yaw_rad).astype(np.float32)
        cos_s = np.sin(self.phi_col + yaw_rad).astype(np.float32)
        for hits, cosine in zip(app.welds(S, G, self.reach_m), (cos_b, cos_s), strict=True):
            if hits.at.size == 0:
                continue
            row, col = np.divmod(hits.at, n_cols)
            c = cosine[col]
            foot = np.sqrt(self.a2r_row[row] * c * c + self.a2t_row[row] * (1.0 - c * c))
            cov = hits.coverage(foot)
            rho_f[hits.at] *= 1.0 + WELD_GAIN * cov * (0.3 + 0.7 * np.abs(c))
            big = cov >= 0.5
            labels.append((hits.at[big], hits.index[big]))
        relief: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for i in app.index.boxes_in(s_lo, s_hi, g_lo, g_hi, margin_m=0.1):
            sl = self._slice(app.objects[int(i)], float(s_m), float(g_m), float(cy), float(sy))
            if sl is None:
                continue
            # Evaluate the object only on the samples within its rectangle (+ antialiasing).
            o = app.objects[int(i)]
            s0_, s1_, g0_, g1_ = o.bounds
            m = float(self.reach_m)
            Ss, Gs = S[sl], G[sl]
            kk, jj = np.nonzero((Ss >= s0_ - m) & (Ss <= s1_ + m) & (Gs >= g0_ - m)
                                & (Gs <= g1_ + m))
            if kk.size == 0:
                continue
            fi = (kk + sl[0].start) * n_cols + jj + sl[1].start
            p = app.patch(int(i), S.reshape(-1)[fi], G.reshape(-1)[fi], rho_f[fi],
                          self.foot.reshape(-1)[fi])
            rho_f[fi] = p.reflectivity
            labels.append((fi[p.inside], np.full(int(p.inside.sum()), i, np.int32)))
            hm = p.height > MIN_RELIEF_M
            if np.any(hm):
                relief.append((fi[hm], p.height[hm], p.dh_ds[hm], p.dh_dg[hm]))
        girth = hull.girth_total_m
        wet = None
        if g_lo < 0 or g_hi > girth:  # air above the waterlines: no return
            wet = ((G >= 0) & (G <= girth)).reshape(-1)
            rho_f *= wet

        # --- which samples need the exact projection ---------------------------------------------
        br = hull.girth_breaks_m
        reg = int(hull.region(float(g_m)))
        special_mask = None
        if reg in (0, 2, 4):  # on a flat region: only samples beyond its edges are off the plate
            a, b = br[reg], br[reg + 1]
            if (reg > 0 and g_lo < a) or (reg < 4 and g_hi > b):
                G_f = G.reshape(-1)
                special_mask = (G_f > b) if reg == 0 else (G_f < a) if reg == 4 else (
                    (G_f < a) | (G_f > b))
        else:
            special_mask = np.ones(rho_f.size, bool)
        if relief:
            if special_mask is None:
                special_mask = np.zeros(rho_f.size, bool)
            hh = np.zeros(rho_f.size, np.float32)
            hs_, hg_ = hh.copy(), hh.copy()
            for fi, hv, hs, hg in relief:
                special_mask[fi] = True
                hh[fi], hs_[fi], hg_[fi] = hv, hs, hg
        n = rho_f.size
        if special_mask is None:
            special = np.zeros(0, np.int64)
        else:
            special = np.flatnonzero(special_mask)
            # Mostly off the plate (on or near the bilge): project everything, no gathers.
            if special.size > n // 2:
                special = np.arange(n)
        every = special.size == n

        def pick(x: np.ndarray) -> np.ndarray:
            return x if every else x[special]

        if relief:
            h, dh_ds, dh_dg = pick(hh), pick(hs_), pick(hg_)
        else:
            h = np.zeros(special.size, np.float32)
            dh_ds = dh_dg = h

        # --- accumulate --------------------------------------------------------------------------
        weight = rho_f * self.w_flat
        lit = self.lit_flat if wet is None else self.lit_flat & wet
        image = np.zeros(self.trash + 1)
        if special.size:
            weight[special] = 0.0
            lit = lit.copy()
            sp = self._project(special, pick(S.reshape(-1)), pick(G.reshape(-1)), h, dh_ds,
                               dh_dg, sRs, t_son)
            sp_w = pick(rho_f) * sp["w"]
            sp_lit = sp["lit"] if wet is None else sp["lit"] & pick(wet)
            occ = h > OCCLUDER_M
            if np.any(occ & (sp["row"] >= 0)):
                sh_sp, sh_flat = self._shadows(sp, occ, test_flat=not every)
                sp_w[sh_sp] = 0.0
                sp_lit &= ~sh_sp
                weight[sh_flat] = 0.0
                lit[sh_flat] = False
            lit[special] = sp_lit
            image += np.bincount(sp["idx0"], sp_w * sp["f0"], minlength=self.trash + 1)
            image += np.bincount(sp["idx1"], sp_w * sp["f1"], minlength=self.trash + 1)
        if not every:
            image += np.bincount(self.idx_flat, weight, minlength=self.trash + 1)
        intensity = image[:-1].astype(np.float32).reshape(self.nr, self.nb)

        # --- visibility truth: lit, unshadowed samples inside the image per object ---------------
        visible: tuple[str, ...] = ()
        if labels:
            at = np.concatenate([x[0] for x in labels])
            obj = np.concatenate([x[1] for x in labels])
            keep = lit[at]
            at, obj = at[keep], obj[keep]
            bins = self.idx_flat[at]
            if special.size:
                pos = np.searchsorted(special, at)
                pos_c = np.minimum(pos, special.size - 1)
                is_sp = special[pos_c] == at
                bins = np.where(is_sp, sp["idx0"][pos_c], bins)
            # Distinct image bins per object: mark (object, bin) cells, count per object.
            present, compact = np.unique(obj, return_inverse=True)
            seen = np.zeros((present.size, self.trash + 1), bool)
            seen[compact, bins] = True
            counts = seen[:, :-1].sum(axis=1)
            visible = tuple(sorted(self.ids[k] for k, c in zip(present, counts, strict=True)
                                   if c >= self.sonar.visible_min_bins))
        speckle = self._speckle(float(s_m), float(g_m), float(cy), float(sy), rng)
        return SonarRender(self._finish(intensity, speckle, sRs, t_son, float(st[2]),
                                        float(t_s), rng),
                           visible)

    def _slice(self, o: HullObject, s_m: float, g_m: float, cy: float, sy: float
               ) -> tuple[slice, slice] | None:
        """Grid rows and columns that can hold samples of object ``o`` (None: none)."""
        m = 0.1
        s0, s1, g0, g1 = o.bounds
        cs = np.array([s0 - m, s1 + m, s1 + m, s0 - m]) - s_m
        cg = np.array([g0 - m, g0 - m, g1 + m, g1 + m]) - g_m
        u = cy * cs + sy * cg - self.mount[0]  # body frame, relative to the sonar foot
        v = -sy * cs + cy * cg - self.mount[1]
        # Is the foot inside the (rotated) rectangle? Test in the chart frame.
        fs = s_m + cy * self.mount[0] - sy * self.mount[1]
        fg = g_m + sy * self.mount[0] + cy * self.mount[1]
        foot_in = (s0 - m <= fs <= s1 + m) and (g0 - m <= fg <= g1 + m)
        d_corner = np.hypot(u, v)
        if foot_in:
            d_min, cols = 0.0, slice(0, self.shape[1])
        else:
            # Distance from the foot to the rectangle, in the chart frame.
            ds = max(s0 - m - fs, 0.0, fs - s1 - m)
            dg = max(g0 - m - fg, 0.0, fg - g1 - m)
            d_min = float(np.hypot(ds, dg))
            if self.mount_yaw != 0.0:  # into the head's axes before its tilt
                c, sn = np.cos(self.mount_yaw), np.sin(self.mount_yaw)
                u, v = c * u + sn * v, c * v - sn * u
            x = np.cos(self.tilt) * u + np.sin(self.tilt) * self.h
            if np.all(x <= 0):
                return None  # behind the sonar
            th = np.arctan2(v, np.maximum(x, 1e-6))
            if np.any(x <= 0):
                th = np.where(x <= 0, np.sign(v) * np.pi / 2, th)
            pad = np.deg2rad(2.0)
            j0 = int(np.floor((self.theta0 - th.max() - pad) / self.dth)) + self.mc
            j1 = int(np.ceil((self.theta0 - th.min() + pad) / self.dth)) + self.mc + 1
            j0, j1 = max(j0, 0), min(j1, self.shape[1])
            if j1 <= j0:
                return None
            cols = slice(j0, j1)
        r_min = np.sqrt(d_min**2 + self.h**2) - 0.3
        r_max = np.sqrt(d_corner.max() ** 2 + self.h**2) + 0.3
        k0 = int(np.searchsorted(self.r_grid, r_min))
        k1 = int(np.searchsorted(self.r_grid, r_max))
        if k1 <= k0:
            return None
        return (slice(k0, k1), cols)

    def _project(self, flat: np.ndarray, s: np.ndarray, g: np.ndarray, h: np.ndarray,
                 dh_ds: np.ndarray, dh_dg: np.ndarray, sRs: np.ndarray, t_son: np.ndarray
                 ) -> dict[str, np.ndarray]:
        """Exact projection of grid samples ``flat`` at chart (s, g), lifted by their relief h.

        Returns per sample: weight w (without reflectivity), the two image bins idx0, idx1 of
        a linear split in range with fractions f0, f1, lit (insonified, facing, in the image),
        image row and column (-1 outside) and elevation el (rad).
        """
        # Section point (y, z) and girth tangent (ty, tz) from the 1 mm look-up table.
        cell = ((g - np.float32(self._lut_g0)) * np.float32(1.0 / HULL_LUT_M) + 0.5
                ).astype(np.int32)
        y0, z0, ty, tz = (np.take(q, cell, mode="clip") for q in self._lut)
        # Hull normal n = (0, -tz, ty) (the midbody normal has no x part), e_g = (0, ty, tz).
        ny, nz = -tz, ty.copy()
        tilted = np.flatnonzero((dh_ds != 0) | (dh_dg != 0))
        if tilted.size:  # the relief's own normal (e_s, e_g, n) components, normalised
            a_s, a_g = dh_ds[tilted], dh_dg[tilted]
            inv = 1.0 / np.sqrt(1.0 + a_s * a_s + a_g * a_g)
            ty_t, tz_t = ty[tilted], tz[tilted]
            nx_t = -a_s * inv
            ny[tilted] = (-a_g * ty_t - tz_t) * inv
            nz[tilted] = (-a_g * tz_t + ty_t) * inv
        px = s - t_son[0]
        py = y0 - h * tz - t_son[1]
        pz = z0 + h * ty - t_son[2]
        # Range and incidence do not depend on the rotation: cull in the ship frame first.
        r = np.sqrt(px * px + py * py + pz * pz)
        cos_inc = -(ny * py + nz * pz) / r
        if tilted.size:
            cos_inc[tilted] -= nx_t * px[tilted] / r[tilted]
        n = r.size
        out = {"w": np.zeros(n, np.float32), "idx0": np.full(n, self.trash, np.int64),
               "idx1": np.full(n, self.trash, np.int64), "f0": np.zeros(n, np.float32),
               "f1": np.zeros(n, np.float32), "lit": np.zeros(n, bool),
               "row": np.full(n, -1, np.int64), "col": np.full(n, -1, np.int64),
               "el": np.zeros(n, np.float32)}
        # Only samples facing the sonar within the range window return: beyond the bilge's
        # horizon most do not, so the rest of the work is done on the survivors only.
        k = np.flatnonzero((cos_inc > 0) & (r < self.r0 + self.dr * self.nr))
        if k.size == 0:
            return out
        px, py, pz, r, cos_inc = px[k], py[k], pz[k], r[k], cos_inc[k]
        R = sRs  # sonar frame = R^T (p - t)
        xs = R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz
        ys = R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz
        zs = R[0, 2] * px + R[1, 2] * py + R[2, 2] * pz
        inv_r = 1.0 / r
        el = np.arcsin(np.clip(zs * inv_r, -1, 1))
        th = np.arctan2(ys, xs)
        beam = _beam(el, self.ew)
        facing = cos_inc if self.p == 1.0 else cos_inc**self.p
        # dA / (r dtheta dr) at the sample's true range r (area_range holds dA / (dtheta dr)).
        w = beam * facing * np.take(self.area_range, flat[k]) * inv_r
        row_f = (r - self.r0) * np.float32(1.0 / self.dr)
        r0 = np.floor(row_f)
        f1 = row_f - r0
        r0 = r0.astype(np.int64)
        col = np.rint((self.theta0 - th) * np.float32(1.0 / self.dth)).astype(np.int64)
        ok_c = (col >= 0) & (col < self.nb)
        ok0 = ok_c & (r0 >= 0) & (r0 < self.nr)
        ok1 = ok_c & (r0 >= -1) & (r0 < self.nr - 1)
        idx0 = np.where(ok0, r0 * self.nb + col, self.trash)
        out["w"][k] = w
        out["idx0"][k] = idx0
        out["idx1"][k] = np.where(ok1, r0 * self.nb + col + self.nb, self.trash)
        out["f0"][k] = 1.0 - f1
        out["f1"][k] = f1
        out["lit"][k] = ok0 & (beam >= LIT_BEAM)
        out["row"][k] = np.where(ok0, r0, -1)
        out["col"][k] = np.where(ok_c, col, -1)
        out["el"][k] = el
        return out

    def _shadows(self, sp: dict[str, np.ndarray], occ: np.ndarray, test_flat: bool = True
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Samples behind protruding ones, inside the elevation interval they cover per beam.

        Per image cell the occluders' elevation interval is kept, accumulated outwards in
        range (max of the top, min of the bottom) and delayed by SHADOW_GAP_M; a sample whose
        elevation falls inside the interval of its beam at its range is shadowed.

        Returns:
            shadowed flags of the special samples, flat indices of shadowed plate samples.
        """
        ok = occ & (sp["row"] >= 0) & (sp["col"] >= 0)
        cols = sp["col"][ok]
        c0, c1 = int(cols.min()), int(cols.max()) + 1
        nc = c1 - c0
        row_min = int(sp["row"][ok].min())
        top = np.full((self.nr, nc), -np.inf, np.float32)
        bot = np.full((self.nr, nc), np.inf, np.float32)
        cell = sp["row"][ok] * nc + (cols - c0)
        np.maximum.at(top.reshape(-1), cell, sp["el"][ok])
        np.minimum.at(bot.reshape(-1), cell, sp["el"][ok])
        gap = int(np.ceil(SHADOW_GAP_M / self.dr))
        top[row_min:] = np.maximum.accumulate(top[row_min:], axis=0)
        bot[row_min:] = np.minimum.accumulate(bot[row_min:], axis=0)
        top = np.concatenate([np.full((gap, nc), -np.inf, np.float32), top[:-gap]]).reshape(-1)
        bot = np.concatenate([np.full((gap, nc), np.inf, np.float32), bot[:-gap]]).reshape(-1)

        def behind(row: np.ndarray, col: np.ndarray, el: np.ndarray) -> np.ndarray:
            shape = row.shape
            row, col, el = row.ravel(), col.ravel(), el.ravel()
            cand = np.flatnonzero((row > row_min) & (col >= c0) & (col < c1))
            cell = row[cand] * nc + (col[cand] - c0)
            e = el[cand]
            out = np.zeros(row.size, bool)
            out[cand] = (e >= bot[cell]) & (e <= top[cell])
            return out.reshape(shape)

        sh_sp = behind(sp["row"], sp["col"], sp["el"])
        if not test_flat:
            return sh_sp, np.zeros(0, np.int64)
        # Plate samples of the beams concerned, from the nearest occluder on (grid views).
        k0 = int(np.searchsorted(self.r_grid, self.r0 + self.dr * (row_min - 1)))
        j0, j1 = c0 + self.mc, c1 + self.mc
        K, J = self.shape
        view = (slice(k0, K), slice(j0, j1))
        sh = behind(self.row_flat.reshape(K, J)[view], self.col_flat.reshape(K, J)[view],
                    self.el_flat.reshape(K, J)[view])
        kk, jj = np.nonzero(sh)
        return sh_sp, (kk + k0) * J + jj + j0

    def _waterline(self, sRs: np.ndarray, t_son: np.ndarray, depth_robot: float, t: float,
                   rng: np.random.Generator) -> np.ndarray | None:
        """Surface reflections and wave reverberation (intensity), None when not visible."""
        wl = self.sonar.waterline
        depth = -float(t_son[2])
        if not wl.enabled or wl.strength <= 0 or depth <= 0:
            return None
        fade = np.clip((wl.visible_within_m - depth_robot) / (0.3 * wl.visible_within_m + 1e-9),
                       0.0, 1.0)
        if fade <= 0:
            return None
        n_e = 48
        th = self.theta0 - np.arange(self.nb) * self.dth
        el = rng.uniform(-1.5, 1.5, size=(n_e, self.nb)) * self.ew
        d_s = np.stack([np.cos(el) * np.cos(th), np.cos(el) * np.sin(th), np.sin(el)])
        d = np.einsum("ij,jkl->ikl", sRs.astype(float), d_s)
        up = d[2]
        ok = up > 0.05
        r_flat = depth / np.where(ok, up, 1.0)
        x = t_son[0] + r_flat * d[0]
        y = t_son[1] + r_flat * d[1]
        k = 2 * np.pi / (wl.wave_speed_mps * wl.wave_period_s)
        omega = 2 * np.pi / wl.wave_period_s
        phase = k * (x * np.cos(self._wave_dir) + y * np.sin(self._wave_dir)) - omega * t
        r = (depth + WAVE_AMPLITUDE_M * np.sin(phase)) / np.where(ok, up, 1.0)
        crest = (0.5 + 0.5 * np.cos(phase)) ** 2  # crests facing the sonar reflect most
        row = np.rint((r - self.r0) / self.dr).astype(np.int64)
        col = np.broadcast_to(np.arange(self.nb), row.shape)
        good = ok & (row >= 0) & (row < self.nr)
        wgt = _beam(el, self.ew) * crest * (0.3 / (n_e * self.dr))
        img = np.bincount((row * self.nb + col)[good], wgt[good],
                          minlength=self.nr * self.nb).reshape(self.nr, self.nb)
        rows_hit = np.flatnonzero(img.any(axis=1))
        if rows_hit.size == 0:
            return None
        r_start = int(rows_hit[0])
        # Reverberation: each surface return decays over REVERB_LENGTH_M in range.
        img[r_start:] = lfilter([1.0], [1.0, -np.exp(-self.dr / REVERB_LENGTH_M)],
                                img[r_start:], axis=0)
        # Moving wave texture (coarse value noise, drifting outwards at the wave speed).
        rc = (np.arange(0, self.nr, 8, dtype=np.float32) * np.float32(self.dr))[:, None]
        cc = (np.arange(0, self.nb, 4, dtype=np.float32) / np.float32(8.0))[None, :]
        wobble = value_noise(cc + 0 * rc, (rc - np.float32(wl.wave_speed_mps * t)) / 0.3,
                             self._wave_seed)
        wobble = cv2.resize(wobble, (self.nb, self.nr), interpolation=cv2.INTER_LINEAR)
        img = img.astype(np.float32) * (0.6 + 0.4 * wobble)
        img = cv2.GaussianBlur(img, (1, 5), 0, sigmaY=1.2)
        return (wl.strength * fade) * img

    def _finish(self, intensity: np.ndarray, speckle: np.ndarray, sRs: np.ndarray,
                t_son: np.ndarray, z_robot: float, t: float, rng: np.random.Generator,
                echoes: bool = True) -> np.ndarray:
        """Beam blur, waterline, gain maps, noise, speckle, gain and quantisation; without
        ``echoes`` (a blind sonar) no waterline either."""
        cfg = self.sonar
        if self.blur_sigma > 0.3:
            k = 2 * int(np.ceil(3 * self.blur_sigma)) + 1
            intensity = cv2.GaussianBlur(intensity, (k, 1), self.blur_sigma, sigmaY=0)
        wave = self._waterline(sRs, t_son, -z_robot, t, rng) if echoes else None
        if wave is not None:
            intensity += wave
        intensity *= self.gain_map
        if cfg.noise_floor > 0:
            intensity += np.float32(cfg.noise_floor * cfg.gain)
        intensity *= speckle
        scale = np.float32(0.25 * self.full / cfg.gain)
        out = np.clip(intensity * scale, 0, self.full)
        return out.astype(np.uint16 if cfg.bit_depth == 16 else np.uint8)
