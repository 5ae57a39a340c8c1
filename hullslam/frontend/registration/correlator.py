"""The `default` correlator: our phase-correlation pipeline (``config.registration.DefaultPreset``).

Log intensity, fixed-pattern removal on polar images (range profile and beam gain), one
pyrDown level (all later steps run on the decimated images), a cosine taper shaped to the
valid data with the mean removed inside it, a fixed Gaussian spectral weight, a coarse pass
one level lower, then a pass whose windows follow the content by the coarse shift (no bias
towards zero, no image resampled), a log-parabola sub-pixel peak refined on the band-limited
surface with a local matrix DFT, and a covariance from the peak curvature and the
size-normalised PSR, calibrated on simulated fans (benchmarks/registration). Sonar rotation:
polar images about the robot's centre of rotation (thesis App. C-1-3, by a cached cv2.remap
map: a turn on the spot is a pure column shift; a polar image finer than the fan decimated to
it first, ``sonar_levels``), frame 2's resampled so that the forward motion (from a coarse
pass) is taken out and cannot read as rotation; the fans sampled straight at the working
level from the polar images smoothed for it; optionally rotation and translation refined
jointly by a rigid ECC fit of the fans so that sideways motion does not read as rotation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np
import scipy.fft as sfft

from hullslam.config.registration import DefaultParams, DefaultPreset
from hullslam.frontend.registration.common import (
    distance_to_invalid,
    gaussian_subpixel_peak,
    peak_covariance,
    peak_to_sidelobe_ratio,
    secondary_peak_ratio,
)
from hullslam.frontend.registration.results import (
    Registration,
    SonarRegistration,
    sonar_registration,
)
from hullslam.geometry.sonar import SonarGeometry, cartesian_maps
from hullslam.geometry.sonar_warps import (
    decimate,
    decimate_mask,
    decimated_fan_mask,
    fan_pixel_to_sonar,
    fan_prefilter,
    forward_of_centre,
    forward_removed_polar,
    polar_mask_on_fan,
    robot_polar_grid,
    rotated_fan,
    to_robot_polar,
)

# Narrowest fan the rigid ECC refinement runs on, px (narrower ones lose accuracy).
_ECC_MIN_WIDTH_PX = 512


def register_default(a: np.ndarray, b: np.ndarray, p: DefaultParams, *, polar: bool,
                     mask: np.ndarray | None) -> Registration:
    """``register`` with our pipeline, on checked float32 images (time_ms left at 0)."""
    if mask is None and polar:
        valid = None
    elif mask is None:
        valid = _fan_footprint(a, b)
    else:
        valid = np.asarray(mask, dtype=bool)
    a = decimate(_condition(a, valid, p), p.pyramid_levels)
    b = decimate(_condition(b, valid, p), p.pyramid_levels)
    if valid is None:
        window = _rect_window(a.shape, _taper_px(a.shape, p))
    else:
        window = _mask_window(valid, p)
    return _correlate_default(a, b, window, p)


def register_sonar_default(a: np.ndarray, b: np.ndarray, geometry: SonarGeometry,
                           params: DefaultPreset, width_px: int, valid: np.ndarray | None,
                           centre: str, refine: bool | None, t0: float) -> SonarRegistration:
    """``register_sonar`` with our pipeline, on checked float32 polar images.

    valid: (n_range_bins, n_beams) bool of the bins to use, None for all; centre: "robot" or
    "sonar"; refine: the rigid ECC refinement (None: the preset's ``sonar_refine``); t0:
    ``time.perf_counter()`` at the start.
    """
    # The robot-centred grid of a sonar mounted at the robot centre is the sonar-centred one.
    centred = geometry if centre == "robot" else replace(geometry, mount_x_m=0.0,
                                                          mount_y_m=0.0)
    ground = params.ground_plate
    map_col, map_row, res = cartesian_maps(geometry, width_px, ground)
    pcart = params.cartesian
    # A polar image finer than the fan is decimated first (`sonar_levels`, after the log):
    # the fans are sampled from it, the polar stages run that many levels lower.
    k = sonar_levels(geometry, res, pcart.pyramid_levels)
    # Log and fixed-pattern removal once, in the sonar's polar domain where the range
    # profile and the beam gains are separable; every later step uses the cleaned images.
    # The removal is linear and runs after the decimation (4^k times fewer pixels).
    valid_k = None if valid is None or k == 0 else decimate_mask(valid, k)
    a_k, b_k = (_remove_fixed_pattern(decimate(_log_intensity(x, valid, params.polar), k),
                                      valid if k == 0 else valid_k, params.polar)
                for x in (a, b))
    params = _polar_levels_lower(params, k)
    pp = params.polar
    grid = robot_polar_grid(centred, pp.pyramid_levels, ground)
    a_dec = decimate(a_k, pp.pyramid_levels - k)
    b_dec = decimate(b_k, pp.pyramid_levels - k)
    rp1 = to_robot_polar(a_dec, grid)
    # Both fans from the images smoothed for the working-level fan.
    a_fan, b_fan = (fan_prefilter(x, geometry, width_px, ground, pcart.pyramid_levels, k)
                    for x in (a_k, b_k))
    fan1 = rotated_fan(a_fan, geometry, width_px, 0.0, ground, pcart.pyramid_levels, k)
    if valid is None:
        rot_window = _grid_window(centred, pp, ground)
        fan_window = _fan_window(geometry, width_px, pcart.pyramid_levels,
                                 _taper_px(fan1.shape, pcart), ground)
    else:
        rot_window, fan_window = _masked_windows(np.packbits(valid).tobytes(), centred,
                                                 params, width_px)
    rp2 = to_robot_polar(b_dec, grid)
    start = None
    if params.forward_warp:
        # Coarse rotation, then coarse translation on the fans: the forward motion, which
        # frame 2's polar image is resampled without (see DefaultPreset.forward_warp).
        scale_p, scale_c = 2**pp.pyramid_levels, 2**pcart.pyramid_levels
        dtheta_c = _coarse_shift(rp1, rp2, rot_window, pp)[0] * scale_p * grid.spacing_rad
        # Frame 2's coarse fan: straight at the coarse pass's level from the polar stage's
        # image when that is finer (the default sonar); otherwise at the fans' level from
        # frame 2 smoothed for them (native size: from its 2.4 cm bins the coarse pass lost
        # 0.7 mdeg and 0.06 mm on the driving pairs), decimated by the coarse pass.
        lf, lc = pcart.pyramid_levels, pcart.pyramid_levels + 1
        if pp.pyramid_levels < lc:
            fan2_coarse = rotated_fan(fan_prefilter(b_dec, geometry, width_px, ground, lc,
                                                    pp.pyramid_levels),
                                      geometry, width_px, dtheta_c, ground, lc,
                                      pp.pyramid_levels)
        else:
            b_lf = b_fan if lf == k else fan_prefilter(decimate(b_k, lf - k), geometry,
                                                       width_px, ground, lf, lf)
            fan2_coarse = rotated_fan(b_lf, geometry, width_px, dtheta_c, ground, lf, lf)
        start = _coarse_shift(fan1, fan2_coarse, fan_window, pcart,
                              pp.pyramid_levels < lc)
        forward = forward_of_centre(centred, dtheta_c, start[1] * scale_c * res,
                                    start[0] * scale_c * res)
        # On an arc without sideslip the centre also moves -forward tan(dtheta / 2)
        # sideways in frame 2's axes (0.7 mm at 1.4 deg and 6 cm, which read as -10 mdeg).
        rp2, inside = forward_removed_polar(b_dec, centred, pp.pyramid_levels, ground,
                                            forward, -forward * np.tan(0.5 * dtheta_c))
        # The cells that left the fan hold 0, an edge fixed in frame 2: tapered out, or
        # it pulls a turn's column shift towards zero (-10 mdeg at 1.4 deg and 6 cm).
        rot_window = cv2.multiply(rot_window,
                                  taper_window(inside, _taper_px(inside.shape, pp), False))
        # The final pass makes its own coarse pass on the forward-removed image: starting
        # it from the coarse column shift above (taken with the forward motion in) cost
        # 0.03 deg of heading and 2 % of yaw RPE on 33-cm steps (weld-line recordings).
    rot = _correlate_default(rp1, rp2, rot_window, pp)
    dtheta = rot.tx_px * grid.spacing_rad
    fan2 = rotated_fan(b_fan, geometry, width_px, dtheta, ground, pcart.pyramid_levels, k)
    # The coarse translation (if made) starts the final pass: the rotation changed it by
    # a fraction of a pixel, and it only places the windows and the search.
    trans = _correlate_default(fan1, fan2, fan_window, pcart, start)
    dtheta_dtx = grid.spacing_rad
    refined = False
    if params.sonar_refine if refine is None else refine:
        # ECC has no sub-pixel peak model: keep its fans at least _ECC_MIN_WIDTH_PX wide.
        levels = min(pcart.pyramid_levels,
                     max(int(np.floor(np.log2(width_px / _ECC_MIN_WIDTH_PX))), 0))
        plain1, plain2 = (cv2.remap(_condition(x, valid, pp), map_col, map_row,
                                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                          for x in (a, b))
        ecc = _refine_rigid(decimate(plain1, levels), decimate(plain2, levels),
                            geometry, width_px, levels,
                            (dtheta, trans.ty_px * res, trans.tx_px * res), ground)
        if ecc is not None:
            dtheta, x_ecc, y_ecc = ecc
            trans = replace(trans, tx_px=y_ecc / res, ty_px=x_ecc / res)
            refined = True
    return sonar_registration(rot, trans, dtheta, dtheta_dtx, res, refined, t0)


def sonar_levels(geometry: SonarGeometry, resolution_m: float, fan_levels: int) -> int:
    """pyrDown steps that bring a polar image to the fan's sampling: the most (at most
    ``fan_levels``, the fan's working level) that leave range bins no coarser than a fan
    pixel of ``resolution_m``. 0 for the default sonar (1.95 cm bins, 1.77 cm pixels at
    1024 px), 1 for the native 768 x 1666 one (0.59 cm bins)."""
    k = 0
    while k < fan_levels and geometry.range_resolution_m * 2 ** (k + 1) <= resolution_m:
        k += 1
    return k


def _polar_levels_lower(params: DefaultPreset, k: int) -> DefaultPreset:
    """``params`` with the polar stages ``k`` pyrDown steps lower and the Gaussian weight as
    wide in the sonar's cells (``peak_sigma_px`` counts the polar image's pixels after
    ``sonar_levels`` steps)."""
    if k == 0:
        return params
    pp = params.polar
    return params.model_copy(update={"polar": pp.model_copy(update={
        "pyramid_levels": pp.pyramid_levels + k, "peak_sigma_px": pp.peak_sigma_px * 2**k})})


def _condition(img: np.ndarray, valid: np.ndarray | None, p: DefaultParams) -> np.ndarray:
    """Log intensity and (polar) fixed-pattern removal at full resolution; float32.

    ``valid`` (bool, image shape) marks the data area; None means the whole image.
    """
    return _remove_fixed_pattern(_log_intensity(img, valid, p), valid, p)


def _log_intensity(img: np.ndarray, valid: np.ndarray | None, p: DefaultParams
                   ) -> np.ndarray:
    """log(I + offset) (``p.log_intensity``; else a copy), float32, a new array."""
    if not p.log_intensity:
        return np.array(img, dtype=np.float32)
    # The offset needs the mean level only roughly: every 4th pixel and row is plenty.
    sub = img[::4, ::4]
    level = float(sub.mean() if valid is None else sub[valid[::4, ::4]].mean())
    offset = max(p.log_offset * level, 1e-6)
    x = cv2.max(img, 0.0)  # a new array: the steps below work in place
    np.add(x, np.float32(offset), out=x)
    return cv2.log(x, dst=x)


def _remove_fixed_pattern(x: np.ndarray, valid: np.ndarray | None, p: DefaultParams
                          ) -> np.ndarray:
    """Near-range glare and beam-pattern stripes do not move with the scene: the row means
    (range profile) and column means (beam gains) inside the data area removed
    (``p.remove_fixed_pattern``), in place where there is no mask; float32."""
    if p.remove_fixed_pattern:
        if valid is None:
            x -= x.mean(axis=1, keepdims=True)
            x -= x.mean(axis=0, keepdims=True)
        else:
            w = valid.astype(np.float32)
            x = x * w
            x = x - (x.sum(axis=1) / np.maximum(w.sum(axis=1), 1.0))[:, None] * w
            x = x - (x.sum(axis=0) / np.maximum(w.sum(axis=0), 1.0))[None, :] * w
    return np.ascontiguousarray(x, dtype=np.float32)


def _coarse_shift(a: np.ndarray, b: np.ndarray, window: np.ndarray, p: DefaultParams,
                  b_coarse: bool = False) -> tuple[float, float]:
    """Content shift (tx, ty) from ``a`` to ``b`` in working px, from a phase correlation one
    pyrDown level below ``p``'s (the first pass of ``_correlate_default``; 4x cheaper FFTs,
    the fixed window biases it towards zero by a few per cent).

    Its Gaussian peak is at least one coarse pixel wide: a narrower one (a sharp
    ``peak_sigma_px``) locks the log-parabola to whole coarse pixels, further off than the
    final pass's refinement reaches. ``b_coarse``: ``b`` is already at the coarse level."""
    a2, w2 = cv2.pyrDown(a), cv2.pyrDown(window)
    b2 = b if b_coarse else cv2.pyrDown(b)
    w2 = cv2.multiply(w2, w2)
    shape2 = _fast_shape(a2.shape)
    levels = p.pyramid_levels + 1
    sigma = max(p.peak_sigma_px, 2.0**levels) / 2**levels
    pk = _coarse_peak(_windowed_spectrum(a2, w2, shape2), _windowed_spectrum(b2, w2, shape2),
                      shape2, sigma, 0, (0.0, 0.0))
    return 2.0 * pk.tx, 2.0 * pk.ty


def _correlate_default(a: np.ndarray, b: np.ndarray, window: np.ndarray, p: DefaultParams,
                       start: tuple[float, float] | None = None) -> Registration:
    """Windowed, weighted phase correlation of decimated images, in full-resolution px.

    A window fixed in the image weights content near its edge differently in the two frames
    and biases the peak towards zero by a few per cent of the shift. So a first, coarse pass
    (one more pyrDown level, 4x cheaper FFTs; the Gaussian weight keeps nearly the same
    band) finds the shift t, and in the second pass the windows follow the content: image 1
    is weighted by w(x) w(x + t), image 2 by w(x) w(x - t), so every scene point carries the
    same weight in both, both windows still vanish outside the data area, and no image is
    resampled (w^2 is the same window at t = 0). The second pass takes t's phase ramp out of
    the cross spectrum, so its peak sits at the small residual, which is refined.

    Args:
        a, b: (h, w) float32 images after ``p.pyramid_levels`` pyrDown steps.
        window: (h, w) float32 taper window at the same level.
        p: parameters.
        start: the coarse shift t (working px) when already known (``_coarse_shift`` of these
            or nearly the same images); None computes it. Unused without ``p.realign``.
    """
    scale = 2**p.pyramid_levels
    tx = ty = 0.0
    if p.realign:
        tx, ty = _coarse_shift(a, b, window, p) if start is None else start
        w_a = cv2.multiply(window, _shift_window(window, -tx, -ty))
        w_b = cv2.multiply(window, _shift_window(window, tx, ty))
    else:
        w_a = w_b = cv2.multiply(window, window)
    shape = _fast_shape(a.shape)
    fa, fb = _windowed_spectrum(a, w_a, shape), _windowed_spectrum(b, w_b, shape)
    pk = _coarse_peak(fa, fb, shape, _working_sigma(p), p.coherence_box, (tx, ty))
    rx, ry, psr, ratio = _finish_peak(pk, shape, p)
    tx, ty, hess = tx + rx, ty + ry, pk.hessian
    cov = peak_covariance(hess, psr, p.cov_scale, p.cov_psr_power,
                           float(window.sum())) * scale**2
    return Registration(tx_px=float(tx * scale), ty_px=float(ty * scale), psr=psr, fc=None,
                        cov=cov, time_ms=0.0, peak_ratio=ratio)


def _working_sigma(p: DefaultParams) -> float:
    """The Gaussian peak's std at the working level, px."""
    return p.peak_sigma_px / 2**p.pyramid_levels


def _fast_shape(shape: tuple[int, ...]) -> tuple[int, int]:
    return (sfft.next_fast_len(shape[0], real=True), sfft.next_fast_len(shape[1], real=True))


def _shift_window(w: np.ndarray, tx: float, ty: float) -> np.ndarray:
    """w'(r, c) = w(r - ty, c - tx), linear (the window is smooth), 0 outside."""
    fwd = np.array([[1.0, 0.0, tx], [0.0, 1.0, ty]])
    return cv2.warpAffine(w, fwd, w.shape[::-1], flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT)


def _windowed_spectrum(x: np.ndarray, window: np.ndarray, shape: tuple[int, int]
                       ) -> np.ndarray:
    """rfft2 (float32) of (x - weighted mean) * window, zero-padded to ``shape``."""
    mean = float(cv2.sumElems(cv2.multiply(x, window))[0]) / float(window.sum())
    return sfft.rfft2(cv2.multiply(cv2.subtract(x, mean), window), s=shape, workers=1)


@dataclass(frozen=True)
class _Peak:
    """Integer and log-parabola maximum of one weighted correlation (working px)."""

    cross: np.ndarray  # (H, W // 2 + 1) weighted cross spectrum (the surface's rfft2)
    surface: np.ndarray  # (H, W) correlation surface
    row: int  # integer maximum
    col: int
    tx: float  # log-parabola residual shift, wrapped to [-W/2, W/2)
    ty: float
    hessian: np.ndarray  # (2, 2) Hessian of log c at the maximum, (x, y) order


def _coarse_peak(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int], sigma_px: float,
                 box: int, known: tuple[float, float]) -> _Peak:
    """Weighted correlation of two spectra with the ``known`` shift (tx, ty) taken out first,
    so that its peak sits at the residual; sigma_px: the Gaussian weight's peak std (working
    px), box: the coherence box (``DefaultParams.coherence_box``)."""
    cross = fb * np.conj(fa)  # peak at +content motion
    if known != (0.0, 0.0):
        cross *= _phase_ramp(shape, -known[0], -known[1])
    # Phase only (eq. 6-3) times the fixed Gaussian weight, folded into one real array.
    weight = _gaussian_weight(shape, sigma_px) / (np.abs(cross) + np.float32(1e-20))
    if box > 1:
        weight *= _coherence_weight(fa, fb, cross, box)
    cross *= weight
    surface = sfft.irfft2(cross, s=shape, workers=1)
    r0, c0 = np.unravel_index(int(np.argmax(surface)), shape)
    d_row, d_col, hess = gaussian_subpixel_peak(surface, r0, c0)
    h, w = shape
    return _Peak(cross=cross, surface=surface, row=int(r0), col=int(c0),
                 tx=(c0 + d_col + w / 2) % w - w / 2, ty=(r0 + d_row + h / 2) % h - h / 2,
                 hessian=hess)


def _finish_peak(pk: _Peak, shape: tuple[int, int], p: DefaultParams
                 ) -> tuple[float, float, float, float]:
    """(tx, ty, psr, peak ratio) of the final pass: the peak refined on the band-limited
    surface, PSR (eq. 6-17) and the second peak outside 3 sigma of the Gaussian lobe."""
    tx, ty = pk.tx, pk.ty
    if p.refine:
        ty, tx = _refine_peak(pk.cross, shape, ty, tx)
    peak = float(pk.surface[pk.row, pk.col])
    psr = peak_to_sidelobe_ratio(pk.surface, peak)
    lobe = int(np.ceil(3 * max(_working_sigma(p), 1.0)))
    ratio = secondary_peak_ratio(pk.surface, pk.row, pk.col, lobe)
    return float(tx), float(ty), psr, ratio


def _phase_ramp(shape: tuple[int, int], tx: float, ty: float) -> np.ndarray:
    """exp(-2 pi i (fx tx + fy ty)) on the rfft2 grid: multiplying a spectrum by it moves
    the signal by (tx, ty) px."""
    ey = np.exp(-2j * np.pi * ty * np.fft.fftfreq(shape[0])).astype(np.complex64)
    ex = np.exp(-2j * np.pi * tx * np.fft.rfftfreq(shape[1])).astype(np.complex64)
    return ey[:, None] * ex[None, :]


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
        patch = half_spectrum_dft(spectrum, shape, row + offsets, col + offsets)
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


def _refine_rigid(fan1: np.ndarray, fan2: np.ndarray, geometry: SonarGeometry, width_px: int,
                  levels: int, start: tuple[float, float, float], ground: bool = False
                  ) -> tuple[float, float, float] | None:
    """Joint rotation + translation (dtheta_rad, x_m, y_m) of the sonar by a rigid ECC fit.

    Each phase correlation measures one average: the polar column shift mixes rotation with
    sideways motion (bearings of near points move more), the fan shift mixes sideways motion
    with rotation (far points move more). Alternating the two converges slowly because the
    two are nearly alike for a fan seen from its apex; ``cv2.findTransformECC`` with
    MOTION_EUCLIDEAN fits all three at once. None when ECC fails or runs far from the start
    (more than 2 degrees or 10 working px away), which then stands.

    Args:
        fan1, fan2: (h, w) float32 working-level fans of frames 1 and 2 (not rotated).
        geometry, width_px, levels: how the fans were made.
        start: (dtheta_rad, x_m, y_m) from phase correlation.
    """
    m = fan_pixel_to_sonar(geometry, width_px, levels, ground)
    m_inv = np.linalg.inv(m)

    def sonar2_of_sonar1(dtheta: float, x: float, y: float) -> np.ndarray:
        c, s = np.cos(dtheta), np.sin(dtheta)
        r_t = np.array([[c, s], [-s, c]])  # R^T: p2 = R^T (p1 - t)
        t = np.eye(3)
        t[:2, :2] = r_t
        t[:2, 2] = -r_t @ np.array([x, y])
        return t

    # ECC's warp maps template (frame 1) pixels to input (frame 2) pixels.
    warp0 = (m_inv @ sonar2_of_sonar1(*start) @ m)[:2].astype(np.float32)
    mask = decimated_fan_mask(geometry, width_px, levels, ground)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-5)
    try:
        _, warp = cv2.findTransformECC(fan1, fan2, warp0, cv2.MOTION_EUCLIDEAN, criteria,
                                       mask, 5)
    except cv2.error:
        return None
    t = m @ np.vstack([warp.astype(np.float64), [0.0, 0.0, 1.0]]) @ m_inv
    rot = t[:2, :2].T
    dtheta = float(np.arctan2(rot[1, 0], rot[0, 0]))
    x, y = -rot @ t[:2, 2]
    moved_px = np.hypot(*(warp[:, 2] - warp0[:, 2]))
    if not (np.isfinite(dtheta) and abs(dtheta - start[0]) < np.deg2rad(2.0) and moved_px < 10):
        return None
    return dtheta, float(x), float(y)


# --------------------------------------------------------------------------------------------
# windows and spectral weights (cached)


def _taper_px(shape: tuple[int, ...], p: DefaultParams) -> float:
    """Taper width at the working level; at least 8 px, below which the linearly shifted
    windows of ``_correlate_default`` are no longer accurate (bias of a few 0.01 px)."""
    return max(p.taper_fraction * max(shape), 8.0)


def _fan_footprint(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pixels > 0 in both images, closed with a 5 x 5 kernel so that dark speckle inside the
    fan is not a hole."""
    fp = cv2.bitwise_and((a > 0).view(np.uint8), (b > 0).view(np.uint8))
    return cv2.morphologyEx(fp, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).astype(bool)


def _mask_window(valid: np.ndarray, p: DefaultParams) -> np.ndarray:
    """Taper window at the working level of a full-resolution data mask, cached on the
    mask's bits: a recording's fan never changes."""
    return _packed_mask_window(np.packbits(valid).tobytes(), valid.shape, p)


@lru_cache(maxsize=16)
def _packed_mask_window(bits: bytes, shape: tuple[int, int], p: DefaultParams) -> np.ndarray:
    valid = np.unpackbits(np.frombuffer(bits, np.uint8), count=shape[0] * shape[1])
    valid = decimate_mask(valid.reshape(shape).astype(bool), p.pyramid_levels)
    return taper_window(valid, _taper_px(valid.shape, p))


@lru_cache(maxsize=8)
def _grid_window(geometry: SonarGeometry, p: DefaultParams, ground: bool = False
                 ) -> np.ndarray:
    """Taper window of the robot-centred polar grid's valid cells (working level)."""
    valid = robot_polar_grid(geometry, p.pyramid_levels, ground).valid
    return taper_window(valid, _taper_px(valid.shape, p))


@lru_cache(maxsize=32)
def _masked_windows(bits: bytes, geometry: SonarGeometry, params: DefaultPreset, width_px: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Taper windows (robot-centred polar grid, Cartesian fan; working level) of the data
    area with a polar bin mask taken out, cached on the mask's bits: the mask follows the
    depth and attitude, which change slowly. The grid is centred on ``geometry``'s mount."""
    pp, pcart, ground = params.polar, params.cartesian, params.ground_plate
    valid = np.unpackbits(np.frombuffer(bits, np.uint8), count=geometry.shape[0]
                          * geometry.shape[1]).reshape(geometry.shape).astype(bool)
    grid = robot_polar_grid(geometry, pp.pyramid_levels, ground)
    dec = decimate_mask(valid, pp.pyramid_levels).view(np.uint8)
    on_grid = cv2.remap(dec, grid.map_col, grid.map_row, cv2.INTER_NEAREST,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    rot_window = taper_window(on_grid & grid.valid, _taper_px(grid.valid.shape, pp))
    map_col, map_row, _ = cartesian_maps(geometry, width_px, ground)
    fan = decimate_mask(polar_mask_on_fan(valid, map_col, map_row), pcart.pyramid_levels)
    return rot_window, taper_window(fan, _taper_px(fan.shape, pcart))


@lru_cache(maxsize=16)
def _rect_window(shape: tuple[int, int], taper_px: float) -> np.ndarray:
    return taper_window(np.ones(shape, bool), taper_px)


@lru_cache(maxsize=16)
def _fan_window(geometry: SonarGeometry, width_px: int, levels: int, taper_px: float,
                ground: bool = False) -> np.ndarray:
    """Taper window of the Cartesian fan at the working level."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    return taper_window(decimate_mask(map_col >= 0, levels), taper_px)


@lru_cache(maxsize=32)
def _gaussian_weight(shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    """exp(-2 pi^2 sigma^2 |f|^2) on the rfft2 grid (float32): the correlation peak of an ideal
    phase-only spectrum becomes a Gaussian of std sigma_px."""
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    return np.exp(-2.0 * np.pi**2 * sigma_px**2 * (fy**2 + fx**2)).astype(np.float32)


def taper_window(mask: np.ndarray, taper_px: float, exact: bool = True) -> np.ndarray:
    """Smooth apodisation window shaped to a valid-data mask.

    w = (1 - cos(pi * min(d / T, 1))) / 2 with d the Euclidean distance to the nearest
    invalid pixel (or the image border). The window and its first derivative vanish at the
    mask edge, so a mask edge that is identical in both frames creates no fixed pattern once
    the mean is subtracted inside the mask.

    Args:
        mask: (H, W) bool or 0/1, True where the image has data.
        taper_px: taper width T in pixels.
        exact: the exact distance (``distance_to_invalid``); False: OpenCV's 5 x 5 chamfer
            approximation (within 2 %, 2.5x cheaper: for the per-pair windows).

    Returns:
        (H, W) float32 window in [0, 1].
    """
    m = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2), np.uint8)
    m[1:-1, 1:-1] = np.asarray(mask, dtype=bool)
    d = (distance_to_invalid(m) if exact else cv2.distanceTransform(
        m, cv2.DIST_L2, cv2.DIST_MASK_5))[1:-1, 1:-1]
    ramp = np.minimum(d / max(taper_px, 1e-6), 1.0)
    return (0.5 - 0.5 * np.cos(np.pi * ramp)).astype(np.float32)


def half_spectrum_dft(spectrum: np.ndarray, full_shape: tuple[int, int],
                      rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Evaluate the real inverse DFT of an rfft2 half spectrum at arbitrary (fractional) points.

    The matrix-multiply DFT of Guizar-Sicairos et al. (2008), restricted to a small grid
    around the peak: c(y, x) = Re(E_y @ S @ E_x) / (H W), with the half spectrum's columns
    weighted twice except DC and Nyquist so that the result equals ``irfft2`` on the
    integer grid.

    Args:
        spectrum: (H, W // 2 + 1) complex half spectrum (``scipy.fft.rfft2`` layout).
        full_shape: (H, W) of the real signal.
        rows: (ny,) fractional row coordinates; cols: (nx,) fractional column coordinates.

    Returns:
        (ny, nx) real values of the band-limited interpolated surface.
    """
    h, w = full_shape
    ky = np.fft.fftfreq(h)  # cycles per pixel
    kx = np.arange(spectrum.shape[1]) / w
    weight = np.full(spectrum.shape[1], 2.0)
    weight[0] = 1.0
    if w % 2 == 0:
        weight[-1] = 1.0
    e_y = np.exp(2j * np.pi * np.outer(np.asarray(rows, float), ky)).astype(spectrum.dtype)
    e_x = np.exp(2j * np.pi * np.outer(kx, np.asarray(cols, float))) * weight[:, None]
    # (ny, H) @ (H, Wk) first: the large product stays in the spectrum's precision.
    return np.real((e_y @ spectrum).astype(np.complex128) @ e_x) / (h * w)
