"""Phase-correlation building blocks: the thesis formulas and the pieces of our own pipeline.

Every function here works on plain arrays and is unit-tested on its own. Shapes are (rows,
cols); "frequency" means normalised frequency in cycles per pixel, in [-0.5, 0.5).

Thesis references (``thesis_sonar_slam.txt``): eq. 6-8/6-9 and Appendix C-1-2 (Ren et al.
sub-pixel peak), eq. 6-11/6-12 (Butterworth low pass), Appendix C-2-3 (flood-fill cut-off),
eq. 6-17 (PSR), Appendix C-2-1 (edge masks).
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from scipy import ndimage
from skimage.segmentation import flood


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


def secondary_peak_ratio(surface: np.ndarray, row: int, col: int, exclude_px: int) -> float:
    """Highest value of a correlation surface outside the main lobe over the main peak.

    The lobe is the (2 n + 1)^2 box about (row, col), wrapping around the edges like the
    surface. A ratio near 1 means a second, almost equal candidate shift (an ambiguous pair,
    e.g. a repetitive weld pattern); values are clipped at 0 below.

    Args:
        surface: (H, W) real correlation surface.
        row, col: integer position of the main peak.
        exclude_px: half-width n of the excluded box, px.
    """
    h, w = surface.shape
    peak = float(surface[row, col])
    if not peak > 0:
        return float("nan")
    rest = np.roll(surface, (h // 2 - row, w // 2 - col), axis=(0, 1))
    n_r, n_c = min(exclude_px, h // 2), min(exclude_px, w // 2)
    rest[h // 2 - n_r:h // 2 + n_r + 1, w // 2 - n_c:w // 2 + n_c + 1] = -np.inf
    return max(float(rest.max()), 0.0) / peak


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


def peak_to_sidelobe_ratio(surface: np.ndarray, peak: float) -> float:
    """PSR = (peak - mean) / std over the whole surface (eq. 6-17; MATLAB std, ddof = 1)."""
    s = float(np.std(surface, ddof=1))
    return (peak - float(np.mean(surface))) / s if s > 0 else float("inf")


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


def distance_to_invalid(mask_u8: np.ndarray) -> np.ndarray:
    """Euclidean distance (px, float32) of every pixel to the nearest zero pixel.

    OpenCV's exact transform returns the square root of an integer squared distance, but its
    last bit varies with the memory layout of its buffers (1 ulp, seen between processes:
    runs differed at ~1e-7 m unless PYTHONHASHSEED was fixed). The squared distance is rounded
    back to its integer and its square root taken by numpy (correctly rounded), so every
    process gets the same windows and masks.
    """
    d = cv2.distanceTransform(mask_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64)
    return np.sqrt(np.rint(d * d)).astype(np.float32)


def _shrink_and_blur(mask_u8: np.ndarray, n_px: int) -> np.ndarray:
    n = max(int(n_px), 1)
    dist = distance_to_invalid(mask_u8)
    shrunk = (dist > n).astype(np.float32)
    return cv2.GaussianBlur(shrunk, (6 * n + 1, 6 * n + 1), sigmaX=n, sigmaY=n,
                            borderType=cv2.BORDER_CONSTANT)


def taper_window(mask: np.ndarray, taper_px: float) -> np.ndarray:
    """Smooth apodisation window shaped to a valid-data mask.

    w = (1 - cos(pi * min(d / T, 1))) / 2 with d the Euclidean distance to the nearest
    invalid pixel (or the image border). The window and its first derivative vanish at the
    mask edge, so a mask edge that is identical in both frames creates no fixed pattern once
    the mean is subtracted inside the mask.

    Args:
        mask: (H, W) bool or 0/1, True where the image has data.
        taper_px: taper width T in pixels.

    Returns:
        (H, W) float32 window in [0, 1].
    """
    m = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2), np.uint8)
    m[1:-1, 1:-1] = np.asarray(mask, dtype=bool)
    d = distance_to_invalid(m)[1:-1, 1:-1]
    ramp = np.minimum(d / max(taper_px, 1e-6), 1.0)
    return (0.5 - 0.5 * np.cos(np.pi * ramp)).astype(np.float32)


def gaussian_subpixel_peak(surface: np.ndarray, row: int, col: int
                           ) -> tuple[float, float, np.ndarray]:
    """Sub-pixel peak and Hessian from a Gaussian (log-parabola) fit on the 3 x 3 neighbourhood.

    Exact for a Gaussian-shaped peak, which is what a Gaussian spectral weighting of an ideal
    phase-only cross-power spectrum produces. Neighbours wrap around the array edge.

    Args:
        surface: (H, W) real correlation surface.
        row, col: integer maximum.

    Returns:
        (d_row, d_col, hessian): sub-pixel offsets from (row, col) in [-0.5, 0.5] (clipped) and
        the 2 x 2 Hessian of log(surface) at the peak in (col, row) = (x, y) order, 1/px^2.
    """
    h, w = surface.shape
    rr = (row + np.arange(-1, 2)) % h
    cc = (col + np.arange(-1, 2)) % w
    patch = surface[np.ix_(rr, cc)].astype(np.float64)
    # The log needs positive values; clamping at a tiny fraction of the peak keeps a peak
    # with a negative neighbour (noise) finite and strongly curved.
    lg = np.log(np.maximum(patch, max(patch[1, 1], 1e-30) * 1e-6))
    dyy = lg[2, 1] - 2.0 * lg[1, 1] + lg[0, 1]
    dxx = lg[1, 2] - 2.0 * lg[1, 1] + lg[1, 0]
    dxy = 0.25 * (lg[2, 2] - lg[2, 0] - lg[0, 2] + lg[0, 0])
    gy = 0.5 * (lg[2, 1] - lg[0, 1])
    gx = 0.5 * (lg[1, 2] - lg[1, 0])
    d_row = -gy / dyy if dyy < 0 else 0.0
    d_col = -gx / dxx if dxx < 0 else 0.0
    hessian = np.array([[dxx, dxy], [dxy, dyy]])
    return float(np.clip(d_row, -0.5, 0.5)), float(np.clip(d_col, -0.5, 0.5)), hessian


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
