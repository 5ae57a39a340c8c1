"""The `thesis` pipeline: Chapter 6 / Appendix C of the thesis, step for step.

Median filter, edge mask, normalised cross-power spectrum, Butterworth low pass whose cut-off
comes from a flood fill on the phase-difference gradient, Ren et al. sub-pixel peak, PSR, with
the Table 6-7 values (``config.registration.ThesisPreset``). The sonar rotation is the column
shift of the sonar's own polar images (thesis Fig. 6-11), or of polar images about the robot's
centre of rotation (App. C-1-3).

Thesis references (``thesis_sonar_slam.txt``): eq. 6-8/6-9 and Appendix C-1-2 (Ren et al.
sub-pixel peak), eq. 6-11/6-12 (Butterworth low pass), Appendix C-2-3 (flood-fill cut-off),
eq. 6-17 (PSR), Appendix C-2-1 (edge masks). "Frequency" means normalised frequency in
cycles per pixel, in [-0.5, 0.5).
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
import scipy.fft as sfft
from scipy import ndimage
from skimage.segmentation import flood

from hullslam.config.registration import ThesisParams, ThesisPreset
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
from hullslam.geometry.sonar import SonarGeometry, cartesian_maps, rotation_of_column_shift
from hullslam.geometry.sonar_warps import (
    polar_mask_on_fan,
    robot_polar_grid,
    rotated_fan_columns,
    to_robot_polar,
)


def register_thesis(a: np.ndarray, b: np.ndarray, p: ThesisParams, *, polar: bool,
                    mask: np.ndarray | None) -> Registration:
    """Appendix C-1-1 with the filters of Section 6-2, on float32 images."""
    n_px = thesis_mask_px(p, a.shape)
    masks = []
    for img in (a, b):
        if polar and mask is None:
            masks.append(thesis_border_mask(img.shape, n_px))
        else:
            footprint = (img > 0) if mask is None else np.asarray(mask, dtype=bool)
            masks.append(thesis_fan_mask(footprint, n_px))
    # Median filter first (Section 6-3-3: "prior to the edge mask operation").
    if p.median_px > 1:
        a, b = median(a, p.median_px), median(b, p.median_px)
    f1 = sfft.fft2(a * masks[0], workers=1)
    f2 = sfft.fft2(b * masks[1], workers=1)
    cross = f1 * np.conj(f2)
    c_uv = sfft.fftshift(cross / np.maximum(np.abs(cross), np.finfo(np.float32).tiny))
    fc = flood_fill_cutoff(c_uv, p.flood_tolerance) if p.cutoff is None else p.cutoff
    c_uv = c_uv * butterworth(centred_frequency_radius(c_uv.shape), fc,
                                 p.butterworth_order)
    surface = np.abs(sfft.fftshift(sfft.ifft2(sfft.ifftshift(c_uv), workers=1)))
    row, col, peak = ren_subpixel_peak(surface)
    h, w = surface.shape
    # C_uv = F1 conj(F2) puts the peak at minus the content motion: shift = centre - peak.
    tx, ty = (w // 2) - col, (h // 2) - row
    psr = peak_to_sidelobe_ratio(surface, peak)
    ri, ci = int(round(row)), int(round(col))
    _, _, hess = gaussian_subpixel_peak(surface, ri % h, ci % w)
    cov = peak_covariance(hess, psr, p.cov_scale)
    # Main lobe: the Butterworth's point spread, about 1 / fc wide.
    ratio = secondary_peak_ratio(surface, ri % h, ci % w, max(2, int(np.ceil(1.0 / fc))))
    return Registration(tx_px=float(tx), ty_px=float(ty), psr=psr, fc=fc, cov=cov, time_ms=0.0,
                        peak_ratio=ratio)


def median(img: np.ndarray, size: int) -> np.ndarray:
    """size x size median, edges replicated: OpenCV's for the sizes it takes on float32 images
    (3, 5), scipy's beyond (the thesis's Table 6-5 goes up to 15)."""
    if size <= 5:
        return cv2.medianBlur(img, size)
    return ndimage.median_filter(img, size=size, mode="nearest")


def thesis_mask_px(p: ThesisParams, shape: tuple[int, ...]) -> int:
    """Edge mask size n of the thesis (n_m of the larger image side), px."""
    return int(round(p.mask_fraction * max(shape)))


def erode(valid: np.ndarray, n_px: int) -> np.ndarray:
    """A bool mask with every pixel closer than n_px (Euclidean) to a False pixel removed."""
    if n_px < 1:
        return valid
    m = valid.astype(np.uint8)
    return distance_to_invalid(m) > n_px


def register_sonar_thesis(a: np.ndarray, b: np.ndarray, geometry: SonarGeometry,
                          params: ThesisPreset, width_px: int, valid: np.ndarray | None,
                          centre: str, t0: float) -> SonarRegistration:
    """``register_sonar`` with the thesis pipeline, on checked float32 polar images.

    valid: (n_range_bins, n_beams) bool of the bins to use, None for all; centre: "sonar" or
    "robot"; t0: ``time.perf_counter()`` at the start.
    """
    map_col, map_row, res = cartesian_maps(geometry, width_px, False)
    polar_mask = fan_mask = None
    if valid is not None:
        # The thesis's masks, shrunk and blurred from the data area, with the masked bins
        # taken out of it (the polar border mask blanks the one-pixel frame too). Its
        # Gaussian reaches 2 n beyond the area: eroded by that, a masked bin gets weight 0.
        polar_mask = erode(valid, 2 * thesis_mask_px(params.polar, a.shape))
        polar_mask[[0, -1], :] = polar_mask[:, [0, -1]] = False
        fan_mask = polar_mask_on_fan(valid, map_col, map_row)
        fan_mask = erode(fan_mask, 2 * thesis_mask_px(params.cartesian, fan_mask.shape))
    if centre == "sonar":
        rot = register_thesis(a, b, params.polar, polar=True, mask=polar_mask)
        dtheta, dtheta_dtx = rotation_of_column_shift(geometry, rot.tx_px)
    else:
        # App. C-1-3: polar images recomputed about the robot's centre of rotation (full
        # resolution); their data area is not rectangular, so it gets the fan recipe.
        grid = robot_polar_grid(geometry, 0, False)
        area = grid.valid
        if valid is not None:
            area = area & (to_robot_polar(erode(valid, 2 * thesis_mask_px(
                params.polar, a.shape)).astype(np.float32), grid) > 0.5)
        rot = register_thesis(to_robot_polar(a, grid), to_robot_polar(b, grid), params.polar,
                              polar=False, mask=area)
        dtheta_dtx = grid.spacing_rad
        dtheta = rot.tx_px * dtheta_dtx
    col2 = rotated_fan_columns(geometry, width_px, dtheta)
    fan1 = cv2.remap(a, map_col, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    fan2 = cv2.remap(b, col2, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    trans = register_thesis(fan1, fan2, params.cartesian, polar=False, mask=fan_mask)
    return sonar_registration(rot, trans, dtheta, dtheta_dtx, res, False, t0)


# --------------------------------------------------------------------------------------------
# the thesis formulas


def ren_subpixel_peak(surface: np.ndarray) -> tuple[float, float, float]:
    """Sub-pixel maximum of a correlation surface after Ren et al. (eq. 6-8, 6-9; App. C-1-2).

    D = c(+1) - c(-1) along each axis and delta = D / (c(0) + |D|); neighbours wrap around
    the array edge, as in the thesis code.

    Args:
        surface: (H, W) real correlation surface (the thesis passes ``abs(C_xy)``).

    Returns:
        (row, col, peak): fractional array index of the peak and the surface value at the
        integer maximum.
    """
    h, w = surface.shape
    r, c = np.unravel_index(int(np.argmax(surface)), surface.shape)
    peak = float(surface[r, c])
    d_row = float(surface[(r + 1) % h, c] - surface[(r - 1) % h, c])
    d_col = float(surface[r, (c + 1) % w] - surface[r, (c - 1) % w])
    # Eq. 6-9; written as D / (c0 + |D|) so that D = 0 gives 0 (the thesis' sign/(1 + c0/|D|)
    # divides by zero there).
    return (r + d_row / (peak + abs(d_row)), c + d_col / (peak + abs(d_col)), peak)


def centred_frequency_radius(shape: tuple[int, int]) -> np.ndarray:
    """Normalised frequency radius r = sqrt(m^2 + n^2) (eq. 6-12) on the fftshift-ed grid.

    Eq. 6-12 with the index counted so that r = 0 falls on the DC sample of the fftshift-ed
    spectrum (index H // 2, W // 2): m = (u - floor(M/2)) / M for u = 0..M-1. Shape (H, W).
    """
    m = np.fft.fftshift(np.fft.fftfreq(shape[0]))
    n = np.fft.fftshift(np.fft.fftfreq(shape[1]))
    return np.hypot(m[:, None], n[None, :])


def butterworth(radius: np.ndarray | float, fc: float, order: int) -> np.ndarray:
    """Butterworth low pass of eq. 6-11, H = 1 / (1 + (r / fc)^(2k)).

    As written in the thesis (no square root), so H(0) = 1 and H(fc) = 1/2.

    Args:
        radius: normalised frequency radius (cycles per pixel), any shape.
        fc: normalised cut-off frequency, > 0.
        order: filter order k.
    """
    return 1.0 / (1.0 + (np.asarray(radius, dtype=float) / fc) ** (2 * order))


def flood_fill_cutoff(cross_power_shifted: np.ndarray, tolerance: float) -> float:
    """Adaptive cut-off frequency from the phase-difference matrix (App. C-2-3).

    L = angle(C_uv); G = Sobel gradient magnitude of L (MATLAB ``imgradient``); G scaled to
    [0, 1] (``mat2gray``); 8-connected flood fill from the spectrum centre with the tolerance
    (``grayconnected``); fc = the largest normalised radius norm(y / H, x / W) in the region.

    Args:
        cross_power_shifted: (H, W) complex normalised cross-power spectrum, fftshift-ed so
            that DC sits at (H // 2, W // 2).
        tolerance: flood tolerance on the [0, 1] gradient image (0.24 Cartesian, 0.20 polar).

    Returns:
        fc in cycles per pixel; at least one frequency step (1 / max(H, W)) so that the
        Butterworth filter stays defined when the region is the seed alone.
    """
    h, w = cross_power_shifted.shape
    phase = np.angle(cross_power_shifted)
    g = np.hypot(ndimage.sobel(phase, axis=0, mode="nearest"),
                 ndimage.sobel(phase, axis=1, mode="nearest"))
    span = float(g.max() - g.min())
    g = (g - g.min()) / span if span > 0 else np.zeros_like(g)
    region = flood(g, (h // 2, w // 2), connectivity=2, tolerance=tolerance)
    rows, cols = np.nonzero(region)
    fc = float(np.max(np.hypot((rows - h // 2) / h, (cols - w // 2) / w)))
    return max(fc, 1.0 / max(h, w))


def thesis_fan_mask(footprint: np.ndarray, n_px: int) -> np.ndarray:
    """Fan-shaped edge mask for Cartesian images (App. C-2-1, 'cartesian').

    Footprint with holes filled, shrunk by n pixels, smoothed by a Gaussian of sigma n and
    size 6n + 1. MATLAB's ``bwmorph(..., 'shrink', n)`` peels n boundary layers; for the
    convex fan that equals an erosion by n pixels, done here with a distance transform.

    Args:
        footprint: (H, W) bool, True where the image has data.
        n_px: mask size in pixels (n_m = 3 % of the larger image side in the thesis).

    Returns:
        (H, W) float32 mask in [0, 1].
    """
    filled = ndimage.binary_fill_holes(footprint).astype(np.uint8)
    return _shrink_and_blur(filled, n_px)


def thesis_border_mask(shape: tuple[int, int], n_px: int) -> np.ndarray:
    """Rectangular edge mask for polar images (App. C-2-1, 'polar'), float32 (H, W).

    The thesis blanks row 1, the last 35 rows and a few edge columns because its sonar left
    them empty; that is device-specific, so only the one-pixel border is blanked here before
    the same shrink and Gaussian smoothing as the fan mask.
    """
    return _border_mask_cached(tuple(shape), int(n_px)).copy()


@lru_cache(maxsize=8)
def _border_mask_cached(shape: tuple[int, int], n_px: int) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    mask[1:-1, 1:-1] = 1
    return _shrink_and_blur(mask, n_px)


def _shrink_and_blur(mask_u8: np.ndarray, n_px: int) -> np.ndarray:
    n = max(int(n_px), 1)
    dist = distance_to_invalid(mask_u8)
    shrunk = (dist > n).astype(np.float32)
    return cv2.GaussianBlur(shrunk, (6 * n + 1, 6 * n + 1), sigmaX=n, sigmaY=n,
                            borderType=cv2.BORDER_CONSTANT)
