"""Building blocks both registration pipelines use: the peak of a correlation surface (log-
parabola location and Hessian), its PSR and second-peak ratio, the peak covariance, and the
exact distance transform the masks and windows are made from.

Shapes are (rows, cols). Thesis references (``thesis_sonar_slam.txt``): eq. 6-17 (PSR).
"""

from __future__ import annotations

import cv2
import numpy as np

# Covariance given when the peak is not a proper maximum (flat or saddle): large, so that a
# back-end trusts the measurement very little, but finite.
UNINFORMATIVE_VAR_PX2 = 1.0e4


def peak_to_sidelobe_ratio(surface: np.ndarray, peak: float) -> float:
    """PSR = (peak - mean) / std over the whole surface (eq. 6-17; MATLAB std, ddof = 1).

    One pass (cv2.meanStdDev, double accumulation; its std has ddof = 0)."""
    mean, std = cv2.meanStdDev(surface)
    n = surface.size
    s = float(std[0, 0]) * np.sqrt(n / (n - 1))
    return (peak - float(mean[0, 0])) / s if s > 0 else float("inf")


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
    n_r, n_c = min(exclude_px, h // 2), min(exclude_px, w // 2)
    rest = surface.copy()
    rest[np.ix_((row + np.arange(-n_r, n_r + 1)) % h, (col + np.arange(-n_c, n_c + 1)) % w)] = (
        -np.inf)
    return max(float(rest.max()), 0.0) / peak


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


def peak_covariance(hessian: np.ndarray, psr: float, scale: float, power: float = 2.0,
                    n_px: float = 1.0) -> np.ndarray:
    """scale * inv(-H) / PSR^2 * (sqrt(n_px) / PSR)^(power - 2) in (x, y) order, px^2.

    A peak's location error grows with its width (inverse curvature of log c) and falls with
    its height above the noise (PSR). PSR^2 grows with the number of pixels n_px for a given
    image quality, and so does the information; sqrt(n_px) / PSR measures the quality alone.
    The thesis pipeline uses power 2 (1 / PSR^2); ``default`` uses 3, fitted on simulated
    fan pairs (the error variance grows 16x from the speckle to the low-contrast case while
    1 / PSR^2 grows 5x).
    """
    info = -hessian
    if not (np.all(np.isfinite(info)) and np.linalg.det(info) > 0 and info[0, 0] > 0
            and np.isfinite(psr) and psr > 0):
        return np.eye(2) * UNINFORMATIVE_VAR_PX2
    cov = scale * np.linalg.inv(info) / psr**2 * (np.sqrt(n_px) / psr) ** (power - 2.0)
    return 0.5 * (cov + cov.T)
