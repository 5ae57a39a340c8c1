"""Sonar image warps: the robot-centred polar grid, rotated fans, working-level (pyramid) maps.

The remaps that sonar registration runs its correlations on, built on ``geometry.sonar``'s
polar <-> Cartesian fan maps (``cartesian_maps``): the polar grid about the robot's centre of
rotation (thesis App. C-1-3), frame 2's polar image with a translation taken out, the fan
rotated back by an angle, and the maps and masks at a working level of ``levels`` cv2.pyrDown
steps (working pixel (i, j) sits at full-resolution (2^l i, 2^l j)). Maps that depend only on
the sonar are cached.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from hullslam.geometry.sonar import SonarGeometry, cartesian_maps, plate_to_polar


def decimate(x: np.ndarray, levels: int) -> np.ndarray:
    """``levels`` cv2.pyrDown steps: working pixel (i, j) sits at full-res (2^l i, 2^l j)."""
    for _ in range(levels):
        x = cv2.pyrDown(x)
    return x


def decimate_mask(valid: np.ndarray, levels: int) -> np.ndarray:
    """A data mask at the working level: pixels whose pyrDown support is all valid."""
    m = valid.astype(np.float32)
    for _ in range(levels):
        m = cv2.pyrDown(m)
    return m > 0.999


@dataclass(frozen=True)
class RobotPolarGrid:
    """Polar grid about the robot's centre of rotation (thesis App. C-1-3), decimated.

    Rows are uniform in range rho from the centre, columns uniform in bearing phi about it,
    decreasing with the column like the sonar's (column c at phi_max - c * spacing). A turn
    of the robot about its centre by dtheta moves content by dtheta / spacing columns.
    """

    map_col: np.ndarray  # (h, w) float32 sonar polar column (decimated px) per cell, -1 outside
    map_row: np.ndarray  # (h, w) float32 sonar polar row (decimated px) per cell, -1 outside
    valid: np.ndarray  # (h, w) bool, cell inside the sonar's fan
    rho_m: np.ndarray  # (h,) range of every row from the robot centre, m
    phi_rad: np.ndarray  # (w,) bearing of every column about the robot centre, rad
    spacing_rad: float  # bearing step per column at full resolution (2^levels finer), rad


@lru_cache(maxsize=8)
def robot_polar_grid(geometry: SonarGeometry, levels: int, ground: bool = False
                     ) -> RobotPolarGrid:
    """The cached robot-centred polar grid of a sonar, after ``levels`` pyrDown steps.

    The full-resolution grid has the sonar image's shape; it spans the range and bearing
    interval the sonar's fan covers as seen from the robot centre (law of sines of App.
    C-1-3, here by sampling the fan). The thesis interpolates scattered points (griddata,
    16 s per frame); a cv2.remap with this map takes about a millisecond.
    """
    n_r, n_b = geometry.shape
    mount = np.array([geometry.mount_x_m, geometry.mount_y_m])
    r = np.linspace(geometry.range_min_m, geometry.range_max_m, 64)[:, None]
    beta = np.linspace(geometry.bearings_rad[0], geometry.bearings_rad[-1], 64)
    x = mount[0] + r * np.cos(beta)[None, :]
    y = mount[1] + r * np.sin(beta)[None, :]
    rho, phi = np.hypot(x, y), np.arctan2(y, x)
    h, w = n_r, n_b
    for _ in range(levels):
        h, w = (h + 1) // 2, (w + 1) // 2
    rho_m = np.linspace(rho.min(), rho.max(), h)
    phi_rad = np.linspace(phi.max(), phi.min(), w)
    spacing = float(phi_rad[0] - phi_rad[-1]) / ((w - 1) * 2**levels)
    map_col, map_row = robot_polar_maps(geometry, levels, rho_m, phi_rad, ground)
    valid = map_col >= 0
    return RobotPolarGrid(map_col=map_col, map_row=map_row, valid=valid, rho_m=rho_m,
                          phi_rad=phi_rad, spacing_rad=spacing)


def robot_polar_maps(geometry: SonarGeometry, levels: int, rho_m: np.ndarray,
                     phi_rad: np.ndarray, ground: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps of a robot-centred (rho_m, phi_rad) grid into a decimated polar image.

    Cell (rho, phi) samples the point rho (cos phi, sin phi) of the robot frame (x forward,
    y left, m), i.e. that point minus the mount in the sonar frame; -1 outside the fan.
    """
    x = rho_m[:, None] * np.cos(phi_rad)[None, :] - geometry.mount_x_m
    y = rho_m[:, None] * np.sin(phi_rad)[None, :] - geometry.mount_y_m
    scale = 2.0**levels
    if ground:  # (x, y) on the plate from the sonar's foot
        col, row = plate_to_polar(geometry, x, y)
        col, row = col / scale, row / scale
    else:
        col = geometry.column_of_bearing(np.arctan2(y, x)) / scale
        row = geometry.row_of_range(np.hypot(x, y)) / scale
    outside = np.isnan(col) | np.isnan(row)
    col[outside] = -1.0
    row[outside] = -1.0
    return col.astype(np.float32), row.astype(np.float32)


def to_robot_polar(polar_dec: np.ndarray, grid: RobotPolarGrid) -> np.ndarray:
    """A decimated sonar polar image resampled onto the robot-centred grid, 0 outside."""
    return cv2.remap(polar_dec, grid.map_col, grid.map_row, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT)


def forward_of_centre(geometry: SonarGeometry, dtheta: float, x_m: float, y_m: float
                       ) -> float:
    """Forward motion (m) of the polar grid's centre, ``geometry``'s mount behind the sonar,
    along its own x axis in frame 2, for the sonar motion (dtheta, x_m, y_m) (frame 2 in 1).

    The centre moves by t_c = t_s + (I - R) m (the lever arm m, see body_motion in
    frontend.sonar_odometry); in frame 2's axes that is R^T t_c, of which x is returned.
    """
    c, s = np.cos(dtheta), np.sin(dtheta)
    mx, my = geometry.mount_x_m, geometry.mount_y_m
    tx = x_m + (1.0 - c) * mx + s * my
    ty = y_m - s * mx + (1.0 - c) * my
    return float(c * tx + s * ty)


def forward_removed_polar(polar_dec: np.ndarray, geometry: SonarGeometry, levels: int,
                          ground: bool, forward_m: float, left_m: float = 0.0
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Frame 2's decimated polar image on the centred grid (``robot_polar_grid(geometry,
    levels, ground)``) with a translation taken out.

    Cell (rho, phi) samples frame 2 at the point (forward_m, left_m) (frame 2's axes) behind
    rho (cos phi, sin phi): if frame 2 is frame 1 moved by that and turned about the centre,
    the result is frame 1 turned only, a pure column shift of the grid. The maps are those
    of ``robot_polar_maps`` with the mount moved by the translation (to ~1e-5 px), computed
    per call from the cached rays of the grid's cells (``_moved_rays``: no arctan2 per cell).

    Returns:
        The image (float32, 0 where the point is outside the fan) and where it is inside
        (bool, the grid's shape).
    """
    bearing, rng = _moved_rays(geometry, levels, ground, forward_m, left_m)
    scale = 2.0**levels
    if geometry.bearings_deg is None:  # uniform beams: the linear map, in float32
        half = np.deg2rad(geometry.fov_deg) / 2.0
        per_rad = (geometry.n_beams - 1) / (2.0 * half)
        col = cv2.addWeighted(bearing, -per_rad / scale, bearing, 0.0, half * per_rad / scale)
        col_max = (geometry.n_beams - 1) / scale
    else:
        col = (geometry.column_of_bearing(bearing) / scale).astype(np.float32)
        col_max = np.inf
    row = cv2.addWeighted(rng, 1.0 / (geometry.range_resolution_m * scale), rng, 0.0,
                          -geometry.range_min_m / (geometry.range_resolution_m * scale))
    row_max = (geometry.n_range_bins - 1) / scale
    inside = (col >= 0.0) & (col <= col_max) & (row >= 0.0) & (row <= row_max)
    col[~inside] = -1.0
    row[~inside] = -1.0
    image = cv2.remap(polar_dec, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return image, inside


@lru_cache(maxsize=8)
def _grid_rays(geometry: SonarGeometry, levels: int, ground: bool
               ) -> tuple[np.ndarray, ...]:
    """Per cell of ``robot_polar_grid(geometry, levels, ground)`` (float32): the point (x, y)
    in the sonar frame (on the plate from the sonar's foot when ``ground``), the forward
    coordinate x_s its bearing is measured with (x cos t + h sin t on the plate, see
    ``plate_to_polar``; x on the slant fan), the bearing atan2(y, x_s), x_s^2 + y^2 and the
    squared slant range x^2 + y^2 (+ h^2 on the plate)."""
    grid = robot_polar_grid(geometry, levels, ground)
    x = grid.rho_m[:, None] * np.cos(grid.phi_rad)[None, :] - geometry.mount_x_m
    y = grid.rho_m[:, None] * np.sin(grid.phi_rad)[None, :] - geometry.mount_y_m
    tilt = np.deg2rad(geometry.tilt_deg)
    xs = x * np.cos(tilt) + geometry.height_m * np.sin(tilt) if ground else x
    h2 = geometry.height_m**2 if ground else 0.0
    return tuple(v.astype(np.float32) for v in (x, y, xs, np.arctan2(y, xs), xs**2 + y**2,
                                                 x**2 + y**2 + h2))


def _moved_rays(geometry: SonarGeometry, levels: int, ground: bool, forward_m: float,
                left_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(bearing, slant range) of every grid cell's point moved by (-forward_m, -left_m).

    The bearing is the cell's plus the angle between the two rays, atan(cross / dot) with
    cross = y fs - x_s l and dot = |r_s|^2 - (x_s fs + y l) (fs the forward step along x_s:
    f cos t on the plate), by its series below 0.1 rad (truncation < 1e-12 rad, every cell
    but a few next to the sonar) and np.arctan2 above; the range from
    |r|^2 - 2 (x f + y l) + f^2 + l^2."""
    x, y, xs, bearing, rs2, r2 = _grid_rays(geometry, levels, ground)
    f, lft = float(forward_m), float(left_m)
    fs = f * np.cos(np.deg2rad(geometry.tilt_deg)) if ground else f
    cross = cv2.addWeighted(y, fs, xs, -lft, 0.0)
    dot = cv2.subtract(rs2, cv2.addWeighted(xs, fs, y, lft, 0.0))
    z = cv2.divide(cross, dot)
    far = ~((dot > 0.0) & (np.abs(z) <= 0.1))
    np.clip(z, -0.1, 0.1, out=z)  # the far cells' series is replaced below
    z2 = cv2.multiply(z, z)
    poly = np.float32(1.0 / 9.0) * z2
    for c in (-1.0 / 7.0, 1.0 / 5.0, -1.0 / 3.0):
        poly += np.float32(c)
        poly *= z2
    poly += np.float32(1.0)
    poly *= z
    if far.any():
        poly[far] = np.arctan2(cross[far], dot[far])
    rng = cv2.sqrt(cv2.add(cv2.addWeighted(x, -2.0 * f, y, -2.0 * lft, 0.0),
                           r2 + np.float32(f * f + lft * lft)))
    return cv2.add(bearing, poly), rng


def fan_pixel_to_sonar(geometry: SonarGeometry, width_px: int, levels: int,
                       ground: bool = False) -> np.ndarray:
    """3 x 3 homogeneous map from working-level fan pixels (col, row) to sonar (x, y), m."""
    map_col, _, res = cartesian_maps(geometry, width_px, ground)
    s = 2.0**levels  # working pixel (i, j) sits at full-resolution pixel (s i, s j)
    half_width = 0.5 * width_px * res
    return np.array([[0.0, -s * res, (map_col.shape[0] - 0.5) * res],
                     [-s * res, 0.0, half_width - 0.5 * res],
                     [0.0, 0.0, 1.0]])



@lru_cache(maxsize=16)
def decimated_fan_mask(geometry: SonarGeometry, width_px: int, levels: int,
                       ground: bool = False) -> np.ndarray:
    """uint8 mask of the working-level fan (cv2 mask layout)."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    return decimate_mask(map_col >= 0, levels).astype(np.uint8)


def rotated_fan(polar: np.ndarray, geometry: SonarGeometry, width_px: int, dtheta: float,
                ground: bool, levels: int, polar_levels: int = 0) -> np.ndarray:
    """A polar image on the Cartesian fan rotated back by dtheta (``rotated_fan_columns``),
    at the working level ``levels``.

    ``polar`` is the image after ``polar_levels`` (<= ``levels``) pyrDown steps, smoothed as
    ``levels`` pyrDown steps of the full fan would have (``fan_prefilter``); it is resampled
    straight onto the working-level fan (4^levels times fewer pixels than the full fan).
    Replicating the edge beam fills the wedge rotated out of the field of view; the window
    is zero at the fan edge, so the fill carries little weight and no hard edge.
    """
    _, map_row, _ = fan_maps(geometry, width_px, ground, levels, polar_levels)
    return cv2.remap(polar, rotated_fan_columns(geometry, width_px, dtheta, ground, levels,
                                              polar_levels),
                     map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def fan_prefilter(polar: np.ndarray, geometry: SonarGeometry, width_px: int, ground: bool,
                  levels: int, polar_levels: int = 0) -> np.ndarray:
    """A polar image after ``polar_levels`` pyrDown steps, smoothed along range for a fan
    sampled at the working level ``levels`` straight from it: a Gaussian of the std of
    ``levels`` pyrDown steps on the full fan (sqrt((4^l - 1) / 3) fan px, in range bins)
    less the pyrDown steps the image had (variances subtract); unchanged when nothing is left
    (an image decimated as often as the fan, with bins coarser than its pixels).

    Along range only: smoothing across beams as well (the same number of cells) lowered the
    per-pair translation noise (1 m RPE -15 to -25 % on 33-cm steps of weld-line recordings)
    but moved a sideways bias that the error build-up collects (+6 to +12 %, 0.48 -> 0.54 %
    on one), see benchmarks/registration, "Speed"."""
    _, _, res = cartesian_maps(geometry, width_px, ground)
    var = ((4.0**levels - 1.0) / 3.0 * (res / geometry.range_resolution_m) ** 2
           - (4.0**polar_levels - 1.0) / 3.0)
    if var <= 1e-6:
        return polar
    k = _gaussian_kernel(float(np.sqrt(var)) / 2**polar_levels)
    return cv2.sepFilter2D(polar, -1, _ONE, k, borderType=cv2.BORDER_REPLICATE)


_ONE = np.ones((1, 1), np.float32)


@lru_cache(maxsize=8)
def _gaussian_kernel(sigma: float) -> np.ndarray:
    return cv2.getGaussianKernel(2 * int(np.ceil(3.0 * sigma)) + 1, sigma).astype(np.float32)


def rotated_fan_columns(geometry: SonarGeometry, width_px: int, dtheta: float,
                        ground: bool = False, levels: int = 0,
                        polar_levels: int | None = None) -> np.ndarray:
    """Polar column map of frame 2 seen in frame 1's orientation (rotated back by dtheta
    about the sonar origin): the fan pixel at bearing b samples frame 2 at bearing b - dtheta.

    On the ground-plate fan the rotation is about the sonar's foot on the plate; the tilted
    sonar's bearing then turns by dtheta * d(bearing)/d(azimuth) (first order in dtheta).
    With ``levels`` > 0: the map of the working-level fan into the polar image decimated
    ``polar_levels`` times (None: as often; see ``fan_maps``).
    """
    map_col, _, rate = fan_maps(geometry, width_px, ground, levels, polar_levels)
    if rate is not None:
        return cv2.scaleAdd(rate, float(dtheta), map_col)
    full_col, _, _ = cartesian_maps(geometry, width_px, ground)
    inside = full_col >= 0
    turn = dtheta * bearing_per_azimuth(geometry, width_px) if ground else dtheta
    if geometry.bearings_deg is None:
        spacing = np.deg2rad(geometry.fov_deg) / (geometry.n_beams - 1)
        col2 = np.where(inside, full_col + np.float32(turn / spacing), np.float32(-1.0))
    else:
        col2 = np.where(inside, geometry.column_of_bearing(
            fan_bearings(geometry, width_px, ground) - turn), -1.0)
        col2 = np.nan_to_num(col2, nan=-1.0).astype(np.float32)
    return col2 if levels == 0 else decimated_map(col2, levels, polar_levels)


@lru_cache(maxsize=16)
def fan_maps(geometry: SonarGeometry, width_px: int, ground: bool, levels: int,
             polar_levels: int | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The fan's remap maps at a working level, and how its columns turn with the rotation.

    Working pixel (i, j) sits at full-resolution (2^l i, 2^l j) in the fan and in a polar
    image decimated as often (l = ``levels``), so the maps are the full ones subsampled by
    2^l and divided by 2^p, p = ``polar_levels`` (None: l) the polar image's level. Outside
    the fan both maps point at bin (0, 0), the value cv2.remap's BORDER_REPLICATE gives the
    usual -1 there, but on its fast path (3x faster on a fan box 37 % outside the fan; the
    taper windows are zero there). rate: float32 d(polar column)/d(dtheta) per fan pixel (0
    outside) for the ground-plate fan of uniformly spaced beams, where
    ``rotated_fan_columns`` is then one cv2.scaleAdd; None otherwise.
    """
    map_col, map_row, _ = cartesian_maps(geometry, width_px, ground)
    rate = None
    if ground and geometry.bearings_deg is None:
        spacing = np.deg2rad(geometry.fov_deg) / (geometry.n_beams - 1)
        rate = np.where(map_col >= 0, bearing_per_azimuth(geometry, width_px) / spacing,
                        0.0).astype(np.float32)
    if levels > 0:
        polar_levels = levels if polar_levels is None else polar_levels
        map_col = decimated_map(map_col, levels, polar_levels)
        map_row = decimated_map(map_row, levels, polar_levels)
        rate = None if rate is None else rate[::2**levels, ::2**levels] / np.float32(
            2**polar_levels)
    return np.maximum(map_col, 0.0), np.maximum(map_row, 0.0), rate


def decimated_map(full: np.ndarray, levels: int, polar_levels: int | None = None
                  ) -> np.ndarray:
    """A full-resolution remap map (-1 outside) at the working level ``levels``, into a
    polar image decimated ``polar_levels`` times (None: as often)."""
    s = 2**levels
    sub = full[::s, ::s]
    scale = np.float32(2 ** (levels if polar_levels is None else polar_levels))
    return np.where(sub >= 0, sub / scale, np.float32(-1.0)).astype(np.float32)


def polar_mask_on_fan(valid: np.ndarray, map_col: np.ndarray, map_row: np.ndarray
                       ) -> np.ndarray:
    """A polar bin mask (n_range_bins, n_beams) on the Cartesian fan of the maps: bool,
    True inside the fan where the nearest polar bin is True."""
    on_fan = cv2.remap(valid.view(np.uint8), map_col, map_row, cv2.INTER_NEAREST,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return (on_fan > 0) & (map_col >= 0)



@lru_cache(maxsize=16)
def fan_bearings(geometry: SonarGeometry, width_px: int, ground: bool = False) -> np.ndarray:
    """Bearing (rad) of every Cartesian fan pixel, NaN outside the fan."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    bearing = np.interp(map_col, np.arange(geometry.n_beams), geometry.bearings_rad)
    return np.where(map_col >= 0, bearing, np.nan)


@lru_cache(maxsize=16)
def bearing_per_azimuth(geometry: SonarGeometry, width_px: int) -> np.ndarray:
    """d(sonar bearing)/d(plate azimuth about the sonar's foot) of every ground-fan pixel.

    The bearing of plate point (rho cos psi, rho sin psi, -h) of the sonar tilted by phi is
    atan2(A, B) with A = rho sin psi, B = rho cos psi cos phi + h sin phi.
    """
    map_col, _, res = cartesian_maps(geometry, width_px, True)
    h_px, w_px = map_col.shape
    x = ((h_px - np.arange(h_px) - 0.5) * res)[:, None]
    y = -(((np.arange(w_px) + 0.5) * res) - 0.5 * w_px * res)[None, :]
    rho, psi = np.hypot(x, y), np.arctan2(y, x)
    tilt, height = np.deg2rad(geometry.tilt_deg), geometry.height_m
    a = rho * np.sin(psi)
    b = rho * np.cos(psi) * np.cos(tilt) + height * np.sin(tilt)
    return (rho * (b * np.cos(psi) + a * np.cos(tilt) * np.sin(psi)) / (a * a + b * b)
            ).astype(np.float32)

