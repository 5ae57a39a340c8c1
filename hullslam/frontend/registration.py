"""Phase-correlation registration of sonar images: translation, and rotation + translation.

Sign convention (contract): a result (tx, ty) is the motion of image content from image 1 to
image 2, I2(row, col) = I1(row - ty, col - tx): tx along columns (right +), ty along rows
(down +), in pixels. For polar images tx is the bearing shift in beams and ty the range shift
in bins.

Two presets (``PRESETS``):

- ``thesis``: Chapter 6 / Appendix C of the thesis, step for step with the Table 6-7 values:
  median filter, edge mask, normalised cross-power spectrum, Butterworth low pass whose cut-off
  comes from a flood fill on the phase-difference gradient, Ren et al. sub-pixel peak, PSR.
- ``default``: ours, measured in ``benchmarks/registration``: log intensity, fixed-pattern
  removal on polar images (range profile and beam gain), a cosine taper shaped to the valid
  data with the mean removed inside it (no fixed edge), one pyrDown level, a fixed Gaussian
  spectral weight (the peak becomes a Gaussian of known width), a log-parabola sub-pixel peak
  refined on the band-limited surface with a local matrix DFT, one realignment pass (image 2
  moved back, residual measured) against the window's bias to zero, and a covariance from the
  peak curvature scaled by 1/PSR^2 and a calibration factor.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import scipy.fft as sfft

from hullslam import HullSlamError
from hullslam.frontend import phase_correlation as pc
from hullslam.geometry.sonar import SonarGeometry, cartesian_maps

# Covariance given when the peak is not a proper maximum (flat or saddle): large, so that a
# back-end trusts the measurement very little, but finite.
_UNINFORMATIVE_VAR_PX2 = 1.0e4


@dataclass(frozen=True)
class Registration:
    """Translation between two images of the same shape (see the module's sign convention)."""

    tx_px: float  # content motion along columns (right +), px (beams for polar images)
    ty_px: float  # content motion along rows (down +), px (range bins for polar images)
    psr: float  # peak-to-sidelobe ratio of the correlation surface (eq. 6-17)
    fc: float | None  # Butterworth cut-off used (cycles/px), None when no Butterworth filter
    cov: np.ndarray  # (2, 2) covariance of (tx_px, ty_px), px^2
    time_ms: float  # wall time of the registration


@dataclass(frozen=True)
class SonarRegistration:
    """Rigid motion of the sonar between two polar frames (frame 2 expressed in frame 1).

    dtheta_rad is the rotation of the sonar from frame 1 to frame 2, counter-clockwise
    positive (about the sonar z, left turn +). Scene content then moves towards higher polar
    column indices (lower bearings): a point at bearing b in frame 1 is at b - dtheta in
    frame 2. (x_m, y_m) is the origin of sonar frame 2 in sonar frame 1 (x forward, y left),
    from the translation between frame 1's Cartesian fan and frame 2's fan rotated back by
    dtheta about the sonar origin.
    """

    dtheta_rad: float
    x_m: float
    y_m: float
    cov: np.ndarray  # (3, 3) covariance of (x_m, y_m, dtheta_rad), m^2 / m rad / rad^2
    rotation: Registration  # polar registration (tx in beams, ty in range bins)
    translation: Registration  # Cartesian fan registration, px of the fan image
    resolution_m: float  # metres per Cartesian fan pixel
    time_ms: float


@dataclass(frozen=True)
class ThesisParams:
    """Thesis pipeline parameters for one image domain (Table 6-7)."""

    median_px: int  # S_med, median filter size (odd; 1 disables)
    mask_fraction: float  # n_m, edge mask size as a fraction of the larger image side
    flood_tolerance: float  # T_flood on the [0, 1] phase-gradient image
    butterworth_order: int  # k_bw
    cov_scale: float  # calibration of the peak-shape covariance (not calibrated: 1)


@dataclass(frozen=True)
class DefaultParams:
    """Our pipeline's parameters for one image domain (measured, see benchmarks/registration)."""

    log_intensity: bool  # register log(I + offset): speckle becomes additive, equal variance
    log_offset: float  # offset as a fraction of the mean intensity inside the mask
    remove_fixed_pattern: bool  # subtract row and column means inside the mask
    taper_fraction: float  # cosine taper width as a fraction of the larger image side
    peak_sigma_px: float  # Gaussian spectral weight exp(-2 pi^2 s^2 f^2): peak std in px
    coherence_box: int  # side (bins) of the box estimating the spectral coherence; 0 = off
    pyramid_levels: int  # cv2.pyrDown steps before the FFTs (the Gaussian weight leaves
    #                      nothing above 0.5 / 2^levels cycles/px when peak_sigma_px >= 2^levels)
    refine: bool  # refine the log-parabola peak on the band-limited surface (matrix DFT)
    realign: bool  # move image 2 back by the estimate and measure the residual once more
    cov_scale: float  # calibration: cov = cov_scale * inv(-Hessian(log c)) / PSR^2


@dataclass(frozen=True)
class ThesisPreset:
    cartesian: ThesisParams
    polar: ThesisParams


@dataclass(frozen=True)
class DefaultPreset:
    cartesian: DefaultParams
    polar: DefaultParams


Preset = ThesisPreset | DefaultPreset

PRESETS: dict[str, Preset] = {
    "thesis": ThesisPreset(
        cartesian=ThesisParams(median_px=5, mask_fraction=0.03, flood_tolerance=0.24,
                               butterworth_order=2, cov_scale=1.0),
        polar=ThesisParams(median_px=3, mask_fraction=0.03, flood_tolerance=0.20,
                           butterworth_order=2, cov_scale=1.0),
    ),
    "default": DefaultPreset(
        cartesian=DefaultParams(log_intensity=True, log_offset=0.1, remove_fixed_pattern=False,
                                taper_fraction=0.03, peak_sigma_px=3.0, coherence_box=0,
                                pyramid_levels=1, refine=True, realign=True,
                                cov_scale=1.0),
        polar=DefaultParams(log_intensity=True, log_offset=0.1, remove_fixed_pattern=True,
                            taper_fraction=0.03, peak_sigma_px=3.0, coherence_box=0,
                            pyramid_levels=1, refine=True, realign=True,
                                cov_scale=1.0),
    ),
}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; HullSlamError naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise HullSlamError(
            f"unknown registration preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        ) from None


def register(img1: np.ndarray, img2: np.ndarray, *, polar: bool, preset: str = "default",
             mask: np.ndarray | None = None) -> Registration:
    """Translation of the content of ``img1`` to ``img2`` by phase correlation.

    Args:
        img1, img2: (H, W) images of the same shape, any real dtype (converted to float32).
            Cartesian fans are 0 outside the fan.
        polar: True for polar sonar images (polar parameters, rectangular data area), False
            for Cartesian fans.
        preset: a key of ``PRESETS``.
        mask: optional (H, W) bool, True where both images hold data. Default: the whole
            image for polar images; for Cartesian fans the pixels > 0 (per image for
            ``thesis``, as in the thesis; in both images for ``default``).

    Returns:
        The Registration; see the module docstring for the sign convention.

    Raises:
        HullSlamError: unknown preset, shapes that differ, not 2-D, or a mask of another shape.
    """
    t0 = time.perf_counter()
    params = get_preset(preset)
    a, b = _as_pair(img1, img2)
    if mask is not None and np.shape(mask) != a.shape:
        raise HullSlamError(f"mask has shape {np.shape(mask)}, the images {a.shape}")
    if isinstance(params, ThesisPreset):
        p = params.polar if polar else params.cartesian
        result = _register_thesis(a, b, p, polar=polar, mask=mask)
    else:
        p = params.polar if polar else params.cartesian
        if mask is None:
            if polar:
                window = _rect_window(a.shape, _taper_px(a.shape, p))
                valid = np.ones(a.shape, bool)
            else:
                valid = _fan_footprint(a) & _fan_footprint(b)
                window = _mask_window(valid, _taper_px(a.shape, p))
        else:
            valid = np.asarray(mask, dtype=bool)
            window = _mask_window(valid, _taper_px(a.shape, p))
        a = _prepare_default(a, valid, p)
        b = _prepare_default(b, valid, p)
        result = _correlate_default(a, b, window, p)
    return _with_time(result, t0)


def register_sonar(polar1: np.ndarray, polar2: np.ndarray, geometry: SonarGeometry,
                   preset: str = "default", *, width_px: int = 1024) -> SonarRegistration:
    """Rotation and translation of the sonar between two polar frames (Fig. 6-11).

    The rotation comes from the column (bearing) shift of the polar images; frame 2 is then
    resampled onto frame 1's Cartesian fan rotated back by that angle about the sonar
    origin, and the remaining translation comes from the two fans.

    Args:
        polar1, polar2: (n_range_bins, n_beams) polar images (contract layout), any dtype.
        geometry: the sonar geometry; non-uniform ``bearings_deg`` are interpolated.
        preset: a key of ``PRESETS``.
        width_px: width of the Cartesian fan used for the translation, px.

    Returns:
        The SonarRegistration (sonar frame 2 in sonar frame 1).

    Raises:
        HullSlamError: unknown preset, or images that do not match the geometry.
    """
    t0 = time.perf_counter()
    params = get_preset(preset)
    a, b = _as_pair(polar1, polar2)
    if a.shape != geometry.shape:
        raise HullSlamError(
            f"polar image has shape {a.shape}, the sonar geometry says {geometry.shape}"
        )
    map_col, map_row, res = cartesian_maps(geometry, width_px)
    inside = map_col >= 0

    if isinstance(params, ThesisPreset):
        rot = _register_thesis(a, b, params.polar, polar=True, mask=None)
    else:
        # Log and fixed-pattern removal once, in the polar domain where the range profile and
        # the beam gains are separable; both steps then use the cleaned images.
        valid = np.ones(a.shape, bool)
        a = _prepare_default(a, valid, params.polar)
        b = _prepare_default(b, valid, params.polar)
        rot = _correlate_default(a, b, _rect_window(a.shape, _taper_px(a.shape, params.polar)),
                                 params.polar)

    dtheta, dtheta_dtx = _rotation_from_column_shift(geometry, rot.tx_px)
    # Frame 2 seen in frame 1's orientation: the fan pixel at bearing b samples frame 2 at
    # bearing b - dtheta.
    if geometry.bearings_deg is None:
        col2 = np.where(inside, map_col + np.float32(rot.tx_px), np.float32(-1.0))
    else:
        col2 = np.where(inside, geometry.column_of_bearing(
            _fan_bearings(geometry, width_px) - dtheta), -1.0)
        col2 = np.nan_to_num(col2, nan=-1.0).astype(np.float32)

    if isinstance(params, ThesisPreset):
        fan1 = cv2.remap(a, map_col, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        fan2 = cv2.remap(b, col2, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        trans = _register_thesis(fan1, fan2, params.cartesian, polar=False, mask=None)
    else:
        fan1 = cv2.remap(a, map_col, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        # Replicating the edge beam fills the wedge rotated out of the field of view; the
        # window is zero at the fan edge, so the fill carries little weight and no hard edge.
        fan2 = cv2.remap(b, col2, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        window = _fan_window(geometry, width_px, _taper_px(fan1.shape, params.cartesian))
        trans = _correlate_default(fan1, fan2, window, params.cartesian)

    # Content moving down (rows +) means the sonar moved forward (x +); content moving right
    # (columns +, towards -y) means it moved left (y +).
    x_m, y_m = trans.ty_px * res, trans.tx_px * res
    cov = np.zeros((3, 3))
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    cov[:2, :2] = swap @ trans.cov @ swap.T * res**2
    # Rotation and translation come from separate correlations; their correlation is ignored.
    cov[2, 2] = rot.cov[0, 0] * dtheta_dtx**2
    return SonarRegistration(dtheta_rad=dtheta, x_m=x_m, y_m=y_m, cov=cov, rotation=rot,
                             translation=trans, resolution_m=res,
                             time_ms=(time.perf_counter() - t0) * 1e3)


# --------------------------------------------------------------------------------------------
# thesis pipeline


def _register_thesis(a: np.ndarray, b: np.ndarray, p: ThesisParams, *, polar: bool,
                     mask: np.ndarray | None) -> Registration:
    """Appendix C-1-1 with the filters of Section 6-2, on float32 images."""
    n_px = int(round(p.mask_fraction * max(a.shape)))
    masks = []
    for img in (a, b):
        if polar and mask is None:
            masks.append(pc.thesis_border_mask(img.shape, n_px))
        else:
            footprint = (img > 0) if mask is None else np.asarray(mask, dtype=bool)
            masks.append(pc.thesis_fan_mask(footprint, n_px))
    # Median filter first (Section 6-3-3: "prior to the edge mask operation").
    if p.median_px > 1:
        a, b = cv2.medianBlur(a, p.median_px), cv2.medianBlur(b, p.median_px)
    f1 = sfft.fft2(a * masks[0], workers=1)
    f2 = sfft.fft2(b * masks[1], workers=1)
    cross = f1 * np.conj(f2)
    c_uv = sfft.fftshift(cross / np.maximum(np.abs(cross), np.finfo(np.float32).tiny))
    fc = pc.flood_fill_cutoff(c_uv, p.flood_tolerance)
    c_uv = c_uv * pc.butterworth(pc.centred_frequency_radius(c_uv.shape), fc,
                                 p.butterworth_order)
    surface = np.abs(sfft.fftshift(sfft.ifft2(sfft.ifftshift(c_uv), workers=1)))
    row, col, peak = pc.ren_subpixel_peak(surface)
    h, w = surface.shape
    # C_uv = F1 conj(F2) puts the peak at minus the content motion: shift = centre - peak.
    tx, ty = (w // 2) - col, (h // 2) - row
    psr = pc.peak_to_sidelobe_ratio(surface, peak)
    ri, ci = int(round(row)), int(round(col))
    _, _, hess = pc.gaussian_subpixel_peak(surface, ri % h, ci % w)
    cov = _peak_covariance(hess, psr, p.cov_scale)
    return Registration(tx_px=float(tx), ty_px=float(ty), psr=psr, fc=fc, cov=cov, time_ms=0.0)


# --------------------------------------------------------------------------------------------
# default pipeline


def _prepare_default(img: np.ndarray, valid: np.ndarray, p: DefaultParams) -> np.ndarray:
    """Log intensity and (polar) fixed-pattern removal; float32, same shape."""
    x = img
    if p.log_intensity:
        level = float(np.mean(x[valid])) if valid.any() else 0.0
        offset = max(p.log_offset * level, 1e-6)
        x = np.log(np.maximum(x, 0.0) + np.float32(offset))
    if p.remove_fixed_pattern:
        # Near-range glare and beam-pattern stripes do not move with the scene: remove the
        # row means (range profile) and column means (beam gains) inside the data area.
        w = valid.astype(np.float32)
        x = x * w
        x = x - (x.sum(axis=1) / np.maximum(w.sum(axis=1), 1.0))[:, None] * w
        x = x - (x.sum(axis=0) / np.maximum(w.sum(axis=0), 1.0))[None, :] * w
    return np.ascontiguousarray(x, dtype=np.float32)


def _correlate_default(a: np.ndarray, b: np.ndarray, window: np.ndarray,
                       p: DefaultParams) -> Registration:
    """Windowed, Gaussian-weighted phase correlation with sub-pixel peak and covariance.

    A fixed window biases the peak towards zero by a few per cent of the shift, so image 2 is
    moved back by the first estimate (cubic interpolation) and the small residual measured
    again; image 1's spectrum is reused.
    """
    scale = 2**p.pyramid_levels
    fa, shape = _windowed_spectrum(a, window, p.pyramid_levels)
    fb, _ = _windowed_spectrum(b, window, p.pyramid_levels)
    tx, ty, psr, hess = _peak(fa, fb, shape, p)
    tx, ty = tx * scale, ty * scale
    if p.realign:
        back = np.array([[1.0, 0.0, tx], [0.0, 1.0, ty]])  # b'(r, c) = b(r + ty, c + tx)
        b2 = cv2.warpAffine(b, back, b.shape[::-1], flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_REPLICATE)
        fb, _ = _windowed_spectrum(b2, window, p.pyramid_levels)
        rx, ry, psr, hess = _peak(fa, fb, shape, p)
        tx, ty = tx + rx * scale, ty + ry * scale
    cov = _peak_covariance(hess, psr, p.cov_scale) * scale**2
    return Registration(tx_px=float(tx), ty_px=float(ty), psr=psr, fc=None, cov=cov,
                        time_ms=0.0)


def _windowed_spectrum(x: np.ndarray, window: np.ndarray, levels: int
                       ) -> tuple[np.ndarray, tuple[int, int]]:
    """rfft2 of (x - weighted mean) * window after ``levels`` pyrDown steps; padded shape."""
    mean = float((x * window).sum()) / float(window.sum())
    x = (x - np.float32(mean)) * window
    # Everything above the Gaussian weight's band is discarded anyway: decimating first makes
    # the FFTs 4x cheaper per level. Only phases matter, so the pyramid's gain does not.
    for _ in range(levels):
        x = cv2.pyrDown(x)
    shape = (sfft.next_fast_len(x.shape[0]), sfft.next_fast_len(x.shape[1], real=True))
    return sfft.rfft2(x, s=shape, workers=1), shape


def _peak(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int], p: DefaultParams
          ) -> tuple[float, float, float, np.ndarray]:
    """(tx, ty, psr, Hessian of log c) of the weighted phase-only correlation, in the
    (decimated) pixels of the spectra."""
    scale = 2**p.pyramid_levels
    cross = fb * np.conj(fa)  # peak at +content motion
    # Phase only (eq. 6-3) times the fixed Gaussian weight, folded into one real array.
    weight = _gaussian_weight(shape, p.peak_sigma_px / scale) / (np.abs(cross) + np.float32(1e-20))
    if p.coherence_box > 1:
        weight *= _coherence_weight(fa, fb, cross, p.coherence_box)
    cross *= weight
    surface = sfft.irfft2(cross, s=shape, workers=1)
    h, w = shape
    r0, c0 = np.unravel_index(int(np.argmax(surface)), shape)
    peak = float(surface[r0, c0])
    d_row, d_col, hess = pc.gaussian_subpixel_peak(surface, r0, c0)
    row, col = r0 + d_row, c0 + d_col
    if p.refine:
        row, col = _refine_peak(cross, shape, row, col)
    psr = pc.peak_to_sidelobe_ratio(surface, peak)
    ty = (row + h / 2) % h - h / 2  # wrap to [-H/2, H/2)
    tx = (col + w / 2) % w - w / 2
    return float(tx), float(ty), psr, hess


def _coherence_weight(fa: np.ndarray, fb: np.ndarray, cross: np.ndarray, box: int
                      ) -> np.ndarray:
    """Maximum-likelihood (Hannan-Thomson) weight g^2 / (1 - g^2) of each frequency.

    The coherence g^2 = |<F2 F1*>|^2 / (<|F1|^2> <|F2|^2>) is estimated with box averages
    over box x box neighbouring bins (the shift's phase ramp is nearly constant over a few
    bins) and corrected for the bias of a finite average. Speckle-dominated frequencies get
    weight ~0 instead of the full weight of pure phase correlation.
    """
    k = (box, box)
    c2 = cross.view(np.float32).reshape(*cross.shape, 2)
    cb = cv2.boxFilter(c2, -1, k, borderType=cv2.BORDER_REFLECT)
    num = cb[..., 0] ** 2 + cb[..., 1] ** 2
    pa = cv2.boxFilter(fa.real**2 + fa.imag**2, -1, k, borderType=cv2.BORDER_REFLECT)
    pb = cv2.boxFilter(fb.real**2 + fb.imag**2, -1, k, borderType=cv2.BORDER_REFLECT)
    n = float(box * box)
    g2 = num / (pa * pb + np.float32(1e-30))
    g2 = np.clip((n * g2 - 1.0) / (n - 1.0), 0.0, 0.98)  # unbiased for independent bins
    return g2 / (1.0 - g2)


def _refine_peak(spectrum: np.ndarray, shape: tuple[int, int], row: float, col: float
                 ) -> tuple[float, float]:
    """Newton steps on the band-limited surface, sampled on 3 x 3 grids by matrix DFT.

    The log-parabola is exact only for a Gaussian peak; with noise and the taper the peak
    deviates, and the exact interpolated surface removes that bias.
    """
    for step in (0.2, 0.05):
        offsets = np.array([-step, 0.0, step])
        patch = pc.half_spectrum_dft(spectrum, shape, row + offsets, col + offsets)
        d_row, d_col = _parabola_vertex(patch)
        row += d_row * step
        col += d_col * step
    return row, col


def _parabola_vertex(patch: np.ndarray) -> tuple[float, float]:
    """Vertex of separable parabolas through a 3 x 3 patch, in grid steps, clipped to +-1."""
    dyy = patch[2, 1] - 2.0 * patch[1, 1] + patch[0, 1]
    dxx = patch[1, 2] - 2.0 * patch[1, 1] + patch[1, 0]
    d_row = -0.5 * (patch[2, 1] - patch[0, 1]) / dyy if dyy < 0 else 0.0
    d_col = -0.5 * (patch[1, 2] - patch[1, 0]) / dxx if dxx < 0 else 0.0
    return float(np.clip(d_row, -1.0, 1.0)), float(np.clip(d_col, -1.0, 1.0))


def _peak_covariance(hessian: np.ndarray, psr: float, scale: float) -> np.ndarray:
    """scale * inv(-H) / PSR^2 in (x, y) order, px^2; a peak's location error grows with its
    width (inverse curvature of log c) and falls with its height above the noise (PSR)."""
    info = -hessian
    if not (np.all(np.isfinite(info)) and np.linalg.det(info) > 0 and info[0, 0] > 0
            and np.isfinite(psr) and psr > 0):
        return np.eye(2) * _UNINFORMATIVE_VAR_PX2
    cov = scale * np.linalg.inv(info) / psr**2
    return 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------------
# helpers and caches


def _as_pair(img1: np.ndarray, img2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(img1)
    b = np.asarray(img2)
    if a.ndim != 2 or b.ndim != 2:
        raise HullSlamError(f"registration needs 2-D images, got shapes {a.shape} and {b.shape}")
    if a.shape != b.shape:
        raise HullSlamError(f"registration needs images of one shape, got {a.shape} and {b.shape}")
    return (np.ascontiguousarray(a, dtype=np.float32), np.ascontiguousarray(b, dtype=np.float32))


def _with_time(r: Registration, t0: float) -> Registration:
    return Registration(tx_px=r.tx_px, ty_px=r.ty_px, psr=r.psr, fc=r.fc, cov=r.cov,
                        time_ms=(time.perf_counter() - t0) * 1e3)


def _taper_px(shape: tuple[int, ...], p: DefaultParams) -> float:
    return max(p.taper_fraction * max(shape), 2.0)


def _fan_footprint(img: np.ndarray) -> np.ndarray:
    """Pixels > 0, closed with a 5 x 5 kernel so that dark speckle inside the fan is not a hole."""
    fp = (img > 0).astype(np.uint8)
    return cv2.morphologyEx(fp, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).astype(bool)


def _mask_window(valid: np.ndarray, taper_px: float) -> np.ndarray:
    """Taper window of a mask, cached on the mask's bits: a recording's fan never changes."""
    return _packed_mask_window(np.packbits(valid).tobytes(), valid.shape, taper_px)


@lru_cache(maxsize=16)
def _packed_mask_window(bits: bytes, shape: tuple[int, int], taper_px: float) -> np.ndarray:
    valid = np.unpackbits(np.frombuffer(bits, np.uint8), count=shape[0] * shape[1])
    return pc.taper_window(valid.reshape(shape).astype(bool), taper_px)


@lru_cache(maxsize=16)
def _rect_window(shape: tuple[int, int], taper_px: float) -> np.ndarray:
    return pc.taper_window(np.ones(shape, bool), taper_px)


@lru_cache(maxsize=16)
def _fan_window(geometry: SonarGeometry, width_px: int, taper_px: float) -> np.ndarray:
    map_col, _, _ = cartesian_maps(geometry, width_px)
    return pc.taper_window(map_col >= 0, taper_px)


@lru_cache(maxsize=16)
def _fan_bearings(geometry: SonarGeometry, width_px: int) -> np.ndarray:
    """Bearing (rad) of every Cartesian fan pixel, NaN outside the fan."""
    map_col, _, _ = cartesian_maps(geometry, width_px)
    bearing = np.interp(map_col, np.arange(geometry.n_beams), geometry.bearings_rad)
    return np.where(map_col >= 0, bearing, np.nan)


@lru_cache(maxsize=32)
def _gaussian_weight(shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    """exp(-2 pi^2 sigma^2 |f|^2) on the rfft2 grid (float32): the correlation peak of an ideal
    phase-only spectrum becomes a Gaussian of std sigma_px."""
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    return np.exp(-2.0 * np.pi**2 * sigma_px**2 * (fy**2 + fx**2)).astype(np.float32)


def _rotation_from_column_shift(geometry: SonarGeometry, tx_beams: float
                                ) -> tuple[float, float]:
    """Sonar rotation (rad, CCW +) from a polar column shift, and d(rotation)/d(shift).

    Content at column c moves to c + tx, i.e. from bearing b(c) to b(c + tx) = b(c) - dtheta;
    with non-uniform bearings the difference is averaged over the columns that stay inside.
    """
    b = geometry.bearings_rad
    cols = np.arange(geometry.n_beams, dtype=float)
    moved = cols + tx_beams
    keep = (moved >= 0) & (moved <= geometry.n_beams - 1)
    if not keep.any():
        spacing = float(b[0] - b[-1]) / (geometry.n_beams - 1)
        return tx_beams * spacing, spacing
    dtheta = float(np.mean(b[keep] - np.interp(moved[keep], cols, b)))
    spacing = float(np.mean(-np.gradient(b)[keep]))
    return dtheta, spacing
