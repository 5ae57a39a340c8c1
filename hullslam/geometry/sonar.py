"""Forward-looking sonar image geometry: bearings, ranges and the polar -> Cartesian fan.

Polar image (contract): row 0 is the nearest range bin, rows ascend in range; column 0 is the
leftmost beam (bearing +fov/2) and bearings decrease with the column index, uniformly spaced
unless ``bearings_deg`` lists them. Bearing is counter-clockwise positive about the sonar z
(left = +).

Cartesian fan image (our convention): the sonar sits at the bottom centre, forward is up (row
index decreases with forward distance), left of the sonar is on the left (column index
increases towards the sonar's right, -y). One pixel is ``resolution_m`` on each side.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from hullslam import HullSlamError


@dataclass(frozen=True)
class SonarGeometry:
    """Geometry of a forward-looking sonar and its mount on the robot (SI units, degrees)."""

    fov_deg: float = 130.0
    n_beams: int = 256
    range_min_m: float = 0.2
    range_max_m: float = 10.0
    n_range_bins: int = 512
    tilt_deg: float = 10.0
    elevation_width_deg: float = 20.0
    height_m: float = 0.306
    mount_x_m: float = 1.141
    mount_y_m: float = 0.0
    bearings_deg: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.bearings_deg is not None:
            b = np.asarray(self.bearings_deg, dtype=float)
            if b.shape != (self.n_beams,):
                raise HullSlamError(
                    f"bearings_deg: lists {b.size} bearings but n_beams is {self.n_beams}"
                )
            if not np.all(np.diff(b) < 0):
                raise HullSlamError("bearings_deg: must decrease strictly from left to right")
        if not self.range_max_m > self.range_min_m >= 0.0:
            raise HullSlamError("range_max_m: must be greater than range_min_m >= 0")

    @property
    def bearings_rad(self) -> np.ndarray:
        """Bearing of every column, shape (n_beams,), decreasing from +fov/2."""
        if self.bearings_deg is not None:
            return np.deg2rad(np.asarray(self.bearings_deg, dtype=float))
        half = np.deg2rad(self.fov_deg) / 2.0
        return np.linspace(half, -half, self.n_beams)

    @property
    def ranges_m(self) -> np.ndarray:
        """Slant range of every row, shape (n_range_bins,), ascending."""
        return np.linspace(self.range_min_m, self.range_max_m, self.n_range_bins)

    @property
    def range_resolution_m(self) -> float:
        return (self.range_max_m - self.range_min_m) / (self.n_range_bins - 1)

    @property
    def shape(self) -> tuple[int, int]:
        """Polar image shape (n_range_bins, n_beams)."""
        return (self.n_range_bins, self.n_beams)

    def column_of_bearing(self, bearing_rad: np.ndarray) -> np.ndarray:
        """Fractional column index of a bearing; NaN outside the field of view."""
        bearing = np.asarray(bearing_rad, dtype=float)
        if self.bearings_deg is None:  # uniform: the linear map, 4x cheaper than np.interp
            half = np.deg2rad(self.fov_deg) / 2.0
            col = (half - bearing) * ((self.n_beams - 1) / (2.0 * half))
            return np.where((col >= 0.0) & (col <= self.n_beams - 1), col, np.nan)
        b = self.bearings_rad
        return np.interp(-bearing, -b, np.arange(self.n_beams, dtype=float), left=np.nan,
                         right=np.nan)

    def row_of_range(self, range_m: np.ndarray) -> np.ndarray:
        """Fractional row index of a slant range; NaN outside the range window."""
        r = np.asarray(range_m, dtype=float)
        row = (r - self.range_min_m) / self.range_resolution_m
        return np.where((row >= 0) & (row <= self.n_range_bins - 1), row, np.nan)


@lru_cache(maxsize=16)
def cartesian_maps(geometry: SonarGeometry, width_px: int, ground: bool = False
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """cv2.remap maps from a Cartesian fan of ``width_px`` columns to the polar image.

    Args:
        geometry: the sonar.
        width_px: fan width in pixels.
        ground: False: the fan of slant range and bearing (what the sonar measures, the
            orthographic approximation when used for motion). True: the projection onto a flat
            hull plate ``height_m`` below the sonar, exact for the tilt: pixel (x forward,
            y left) on the plate, measured from the sonar's foot, samples the polar bin at the
            slant range and sonar-frame bearing of that plate point. Motion measured in this
            fan is motion on the plate, in metres.

    Returns:
        map_col, map_row: float32 arrays (height_px, width_px) of polar column/row per pixel,
        -1 outside the fan; resolution_m: metres per Cartesian pixel.
    """
    b = geometry.bearings_rad
    h = geometry.height_m if ground else 0.0
    reach = np.sqrt(max(geometry.range_max_m**2 - h**2, 0.0))
    widest = float(np.max(np.abs(b)))
    half_width_m = reach * np.sin(widest) if widest < np.pi / 2 else reach
    resolution_m = 2.0 * half_width_m / width_px
    height_px = int(np.ceil(reach / resolution_m))
    cols = (np.arange(width_px) + 0.5) * resolution_m - half_width_m  # rightward = -y
    rows = (height_px - np.arange(height_px) - 0.5) * resolution_m  # forward x
    x, y = np.meshgrid(rows, -cols, indexing="ij")
    if ground:
        map_col, map_row = plate_to_polar(geometry, x, y)
    else:
        map_col = geometry.column_of_bearing(np.arctan2(y, x))
        map_row = geometry.row_of_range(np.hypot(x, y))
    outside = np.isnan(map_col) | np.isnan(map_row)
    map_col[outside] = -1.0
    map_row[outside] = -1.0
    return map_col.astype(np.float32), map_row.astype(np.float32), resolution_m


def plate_to_polar(geometry: SonarGeometry, x: np.ndarray, y: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Fractional polar (column, row) of flat-plate points (x forward, y left) measured from the
    sonar's foot, ``height_m`` below the sonar tilted down by ``tilt_deg``; NaN outside."""
    h, tilt = geometry.height_m, np.deg2rad(geometry.tilt_deg)
    # The plate point (x, y, -h) in the sonar frame, pitched down by the tilt about y.
    x_sonar = x * np.cos(tilt) + h * np.sin(tilt)
    return (geometry.column_of_bearing(np.arctan2(y, x_sonar)),
            geometry.row_of_range(np.sqrt(x**2 + y**2 + h**2)))


def polar_to_plate(geometry: SonarGeometry, range_m: np.ndarray, bearing_rad: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Flat-plate point (x forward, y left, m, from the sonar's foot) seen at a slant range and
    bearing: the inverse of :func:`plate_to_polar`; NaN where the ray never meets the plate.

    The ray (r, b) at elevation e (up +) reaches the plate ``height_m`` below the sonar when
    -sin(t) cos(b) cos(e) + cos(t) sin(e) = -h / r (t the tilt), i.e.
    e = atan2(sin t cos b, cos t) - asin(h / (r k)) with k = hypot(sin t cos b, cos t).
    """
    r = np.asarray(range_m, dtype=float)
    b = np.asarray(bearing_rad, dtype=float)
    h, t = geometry.height_m, np.deg2rad(geometry.tilt_deg)
    k = np.hypot(np.sin(t) * np.cos(b), np.cos(t))
    q = h / np.maximum(r * k, 1e-12)
    with np.errstate(invalid="ignore"):
        e = np.arctan2(np.sin(t) * np.cos(b), np.cos(t)) - np.arcsin(np.where(q <= 1.0, q, np.nan))
    x_sonar, y_sonar, z_sonar = r * np.cos(e) * np.cos(b), r * np.cos(e) * np.sin(b), r * np.sin(e)
    return x_sonar * np.cos(t) + z_sonar * np.sin(t), y_sonar


@lru_cache(maxsize=16)
def _bins_on_plate(geometry: SonarGeometry) -> tuple[np.ndarray, np.ndarray]:
    """The plate point (x, y) of every polar bin, about the robot's centre (the sonar's foot
    plus the mount), each (n_range_bins, n_beams), read-only: the same for every view."""
    rows, _ = geometry.shape
    r = geometry.range_min_m + np.arange(rows) * geometry.range_resolution_m
    x, y = polar_to_plate(geometry, r[:, None], geometry.bearings_rad[None, :])
    x, y = x + geometry.mount_x_m, y + geometry.mount_y_m
    x.flags.writeable = y.flags.writeable = False
    return x, y


def view_from(polar: np.ndarray, geometry: SonarGeometry, kTr: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """A polar frame taken at body pose k resampled to how the flat plate it shows would look
    from body pose r: kTr (4, 4) is pose r in body frame k (planar, on the plate).

    Each bin of the new image is a plate point of the view from r (``polar_to_plate``), moved
    into body k and looked up in ``polar`` (``plate_to_polar``, bilinear). Returns the image
    (float32, the polar shape) and the bins (bool) that frame k saw.
    """
    rows, _ = geometry.shape
    x, y = _bins_on_plate(geometry)
    xk = kTr[0, 0] * x + kTr[0, 1] * y + (kTr[0, 3] - geometry.mount_x_m)
    yk = kTr[1, 0] * x + kTr[1, 1] * y + (kTr[1, 3] - geometry.mount_y_m)
    col, row = plate_to_polar(geometry, xk, yk)
    valid = np.isfinite(col) & np.isfinite(row) & (row >= 0) & (row <= rows - 1)
    map_col = np.where(valid, col, -1.0).astype(np.float32)
    map_row = np.where(valid, row, -1.0).astype(np.float32)
    out = cv2.remap(polar.astype(np.float32), map_col, map_row, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return out, valid


def plate_jacobian(geometry: SonarGeometry, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """d(x, y) / d(range, bearing) of plate points (x forward, y left, m, from the sonar's
    foot), shape (..., 2, 2): how a slant-range (m) and bearing (rad) error moves the point.

    The inverse of the Jacobian of :func:`plate_to_polar`'s r = |(x, y, h)|,
    b = atan2(y, x cos t + h sin t).
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    h, t = geometry.height_m, np.deg2rad(geometry.tilt_deg)
    r = np.sqrt(x**2 + y**2 + h**2)
    c = x * np.cos(t) + h * np.sin(t)
    d2 = c**2 + y**2
    polar_of_plate = np.stack([np.stack([x / r, y / r], axis=-1),
                               np.stack([-y * np.cos(t) / d2, c / d2], axis=-1)], axis=-2)
    return np.linalg.inv(polar_of_plate)


def polar_to_cartesian(polar: np.ndarray, geometry: SonarGeometry, width_px: int = 512
                       ) -> tuple[np.ndarray, float]:
    """Resample a polar image (n_range_bins, n_beams) onto the Cartesian fan.

    Returns:
        The fan image (float32, 0 outside the fan) and its resolution in m per pixel.
    """
    if polar.shape != geometry.shape:
        raise HullSlamError(
            f"polar image has shape {polar.shape}, the sonar geometry says {geometry.shape}"
        )
    map_col, map_row, res = cartesian_maps(geometry, width_px)
    fan = cv2.remap(polar.astype(np.float32), map_col, map_row, interpolation=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return fan, res


def rotation_of_column_shift(geometry: SonarGeometry, tx_beams: float) -> tuple[float, float]:
    """Sonar rotation (rad, counter-clockwise +) that moves polar content by tx_beams columns,
    and d(rotation)/d(shift) (rad per column).

    A left turn moves the scene to lower bearings, i.e. higher column indices: content at
    column c moves to c + tx, from bearing b(c) to b(c + tx) = b(c) - dtheta. With non-uniform
    bearings the difference is averaged over the columns that stay inside.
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


def sonar_up(geometry: SonarGeometry, up_body: np.ndarray) -> np.ndarray:
    """The upward unit vector (3,) in the sonar frame from the one in the body frame.

    The sonar frame is the body frame pitched down (towards the hull) by ``tilt_deg`` about y:
    bRs = Ry(tilt), so u_s = Ry(tilt)^T u_b.
    """
    u = np.asarray(up_body, dtype=float)
    norm = float(np.linalg.norm(u))
    if u.shape != (3,) or not norm > 0:
        raise HullSlamError(f"up_body: need a non-zero 3-vector, got {u!r}")
    c, s = np.cos(np.deg2rad(geometry.tilt_deg)), np.sin(np.deg2rad(geometry.tilt_deg))
    bRs = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return bRs.T @ (u / norm)


def surface_ranges(geometry: SonarGeometry, up_sonar: np.ndarray, depth_m: float,
                   elevation_half_rad: float) -> np.ndarray:
    """Nearest slant range at which each beam meets the water surface, m, shape (n_beams,).

    A ray of bearing b and elevation el has the direction d = (cos el cos b, cos el sin b,
    sin el) in the sonar frame and climbs u . d per metre; the surface ``depth_m`` above the
    sonar is reached at depth_m / (u . d). The beam spans elevations [-e, e]; the ray that
    climbs fastest sets the range. u . d = A cos el + B sin el is largest at the elevation
    closest to atan2(B, A). Beams that never climb give inf; a sonar at or above the surface
    gives 0 for the beams that climb.

    Args:
        geometry: the sonar.
        up_sonar: (3,) upward unit vector in the sonar frame (``sonar_up``).
        depth_m: depth of the sonar below the surface, m.
        elevation_half_rad: half the elevation extent e of the beam considered, rad.
    """
    b = geometry.bearings_rad
    u = np.asarray(up_sonar, dtype=float)
    a_coef = u[0] * np.cos(b) + u[1] * np.sin(b)
    b_coef = np.full_like(b, u[2])
    e = float(elevation_half_rad)
    candidates = [np.clip(np.arctan2(b_coef, a_coef), -e, e), np.full_like(b, -e),
                  np.full_like(b, e)]
    climb = np.max([a_coef * np.cos(el) + b_coef * np.sin(el) for el in candidates], axis=0)
    return np.where(climb > 0, max(depth_m, 0.0) / np.maximum(climb, 1e-12), np.inf)


def waterline_mask(geometry: SonarGeometry, up_body: np.ndarray, depth_sonar_m: float,
                   margin_m: float, elevation_half_rad: float) -> np.ndarray:
    """Polar bins that cannot see the water surface: True where the image shows the hull only.

    Surface reflections and their reverberation tail start where the beam first meets the
    surface and fill every farther range bin of that beam (thesis Fig. 7-5); they are fixed
    to the sonar's depth and attitude and move with the waves, not with the hull. The bins
    from ``margin_m`` (wave height, depth error) before that range on are masked.

    Args:
        geometry: the sonar.
        up_body: (3,) upward direction in the body frame (e.g. the mean accelerometer reading).
        depth_sonar_m: depth of the sonar, m.
        margin_m: depth margin, m: the mask starts where the surface would be reached if it
            were ``margin_m`` nearer.
        elevation_half_rad: half the elevation extent of the beam, rad.

    Returns:
        (n_range_bins, n_beams) bool, the polar image layout.
    """
    start = surface_ranges(geometry, sonar_up(geometry, up_body), depth_sonar_m - margin_m,
                           elevation_half_rad)
    return geometry.ranges_m[:, None] < start[None, :]
