"""Phase-correlation registration of sonar images: translation, and rotation + translation.

Sign convention (contract): a result (tx, ty) is the motion of image content from image 1 to
image 2, I2(row, col) = I1(row - ty, col - tx): tx along columns (right +), ty along rows
(down +), in pixels. For polar images tx is the bearing shift in beams and ty the range shift
in bins.

Two presets (``PRESETS``):

- ``thesis``: Chapter 6 / Appendix C of the thesis, step for step with the Table 6-7 values:
  median filter, edge mask, normalised cross-power spectrum, Butterworth low pass whose cut-off
  comes from a flood fill on the phase-difference gradient, Ren et al. sub-pixel peak, PSR.
  The rotation is the column shift of the sonar's own polar images (thesis Fig. 6-11).
- ``default``: ours, measured in ``benchmarks/registration``: log intensity, fixed-pattern
  removal on polar images (range profile and beam gain), one pyrDown level (all later steps
  run on the decimated images), a cosine taper shaped to the valid data with the mean removed
  inside it, a fixed Gaussian spectral weight, a coarse pass one level lower, then a pass
  whose windows follow the content by the coarse shift (no bias towards zero, no image
  resampled), a log-parabola sub-pixel peak refined on the band-limited surface with a local
  matrix DFT, and a covariance from the peak curvature and the size-normalised PSR,
  calibrated on simulated fans. Sonar rotation: polar images about the robot's centre of
  rotation (thesis App. C-1-3, by a cached cv2.remap map: a turn on the spot is a pure column
  shift), with frame 2's resampled so that the forward motion (from a coarse pass) is taken
  out and cannot read as rotation; optionally rotation and translation refined jointly by a
  rigid ECC fit of the fans so that sideways motion does not read as rotation.

``register_sonar`` takes an optional polar bin mask (e.g. the bins that can see the water
surface, ``geometry.sonar.waterline_mask``): masked bins get no weight in any correlation
(``default``: the taper windows are shaped to the mask; ``thesis``: its edge masks are).
Either preset can measure the rotation about the sonar or about the robot's centre.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np
import scipy.fft as sfft
from scipy import ndimage

from hullslam import HullSlamError
from hullslam.frontend import phase_correlation as pc
from hullslam.geometry.sonar import (
    SonarGeometry,
    cartesian_maps,
    plate_to_polar,
    rotation_of_column_shift,
)

# Covariance given when the peak is not a proper maximum (flat or saddle): large, so that a
# back-end trusts the measurement very little, but finite.
_UNINFORMATIVE_VAR_PX2 = 1.0e4
# Narrowest fan the rigid ECC refinement runs on, px (narrower ones lose accuracy).
_ECC_MIN_WIDTH_PX = 512


@dataclass(frozen=True)
class Registration:
    """Translation between two images of the same shape (see the module's sign convention)."""

    tx_px: float  # content motion along columns (right +), px (beams for polar images)
    ty_px: float  # content motion along rows (down +), px (range bins for polar images)
    psr: float  # peak-to-sidelobe ratio of the correlation surface (eq. 6-17)
    fc: float | None  # Butterworth cut-off used (cycles/px), None when no Butterworth filter
    cov: np.ndarray  # (2, 2) covariance of (tx_px, ty_px), px^2
    time_ms: float  # wall time of the registration
    # Second-highest maximum of the correlation surface outside the main lobe over the main
    # peak, in [0, 1] (NaN if not computed): near 1 means an ambiguous (repetitive) pair.
    peak_ratio: float = float("nan")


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
    # Polar registration: tx in columns, ty in range rows of the polar grid used (thesis:
    # the sonar's beams and bins; default: the grid about the robot's centre of rotation,
    # same size as the sonar image, see ``robot_polar_grid``; with ``forward_warp`` frame 2's
    # image has the forward motion taken out, so ty is only what is left of it).
    rotation: Registration
    translation: Registration  # Cartesian fan registration, px of the fan image
    resolution_m: float  # metres per Cartesian fan pixel
    time_ms: float
    # True when the rigid (rotation + translation) ECC refinement was used (``default``);
    # rotation / translation then hold the phase-correlation start, translation's shift
    # replaced by the refined one.
    refined: bool = False


@dataclass(frozen=True)
class ThesisParams:
    """Thesis pipeline parameters for one image domain (Table 6-7)."""

    median_px: int  # S_med, median filter size (odd; 1 disables)
    mask_fraction: float  # n_m, edge mask size as a fraction of the larger image side
    flood_tolerance: float  # T_flood on the [0, 1] phase-gradient image
    butterworth_order: int  # k_bw
    cov_scale: float  # calibration of the peak-shape covariance (not calibrated: 1)
    # Butterworth cut-off f_c (as flood_fill_cutoff returns it) instead of the flood fill's:
    # the thesis's search for the optimal cut-off (Fig. 6-12). None: the flood fill.
    cutoff: float | None = None

    def __post_init__(self) -> None:
        if self.median_px < 1 or self.median_px % 2 == 0:
            raise HullSlamError(f"thesis median_px (S_med) must be odd and >= 1, got "
                                f"{self.median_px}")


@dataclass(frozen=True)
class DefaultParams:
    """Our pipeline's parameters for one image domain (measured, see benchmarks/registration)."""

    log_intensity: bool  # register log(I + offset): speckle becomes additive, equal variance
    log_offset: float  # offset as a fraction of the mean intensity inside the mask
    remove_fixed_pattern: bool  # subtract row and column means inside the mask
    taper_fraction: float  # cosine taper width as a fraction of the larger image side
    peak_sigma_px: float  # Gaussian spectral weight exp(-2 pi^2 s^2 f^2): peak std in px
    coherence_box: int  # side (bins) of the box estimating the spectral coherence (in the
    #                     realignment pass, where no phase ramp is left); 0 = off
    pyramid_levels: int  # cv2.pyrDown steps before the FFTs (the Gaussian weight leaves
    #                      nothing above 0.5 / 2^levels cycles/px when peak_sigma_px >= 2^levels)
    refine: bool  # refine the log-parabola peak on the band-limited surface (matrix DFT)
    realign: bool  # coarse pass first, then windows that follow the content (no bias)
    cov_scale: float  # calibration of the covariance (see _peak_covariance)
    cov_psr_power: float = 2.0  # of the size-normalised PSR; 3 fits speckle vs low contrast


@dataclass(frozen=True)
class ThesisPreset:
    cartesian: ThesisParams
    polar: ThesisParams


@dataclass(frozen=True)
class DefaultPreset:
    cartesian: DefaultParams
    polar: DefaultParams
    # register_sonar: refine the phase-correlation rotation and translation jointly by a
    # rigid ECC fit of the fans (cv2.findTransformECC, MOTION_EUCLIDEAN): exact on planar
    # textures, but on rendered weld-line frames (dataset 1, 12 pairs) it doubled the spread
    # of the sideways motion (9.4 vs 3.9 mm) and of the rotation (0.081 vs 0.036 deg): off.
    sonar_refine: bool = False
    # register_sonar: fans and the robot-centred polar grid projected onto the flat hull plate
    # (exact for the height and tilt, see geometry.sonar.cartesian_maps): a rigid motion of the
    # robot on the plate is then a rigid motion of the fan. The thesis uses slant-range fans
    # (the orthographic approximation) and corrects the forward speed by cos(tilt) (eq. B-1).
    ground_plate: bool = True
    # register_sonar: measure the rotation on polar images with the forward motion taken out.
    # Driving forward by d moves a point at (rho, phi) about the robot centre by d sin(phi) /
    # rho in bearing: it cancels only for content symmetric about the centre line, otherwise
    # it reads as rotation (weld-line dataset 1: +5.5 mdeg per pair, 4 deg over 30 m). A
    # coarse rotation and translation give the forward motion (precise, and independent of
    # the rotation error); frame 2's robot-centred polar image is resampled with it (and the
    # sideways step an arc without sideslip implies) taken out, then rotation and
    # translation are measured as before. The measured sideways motion is left in: it is
    # the weakly observable "turn about a point ahead" mode, and taking it out too feeds
    # the rotation error back (it diverges).
    forward_warp: bool = True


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
                                cov_scale=0.26, cov_psr_power=3.0),
        # Polar sigma 2 (not the Cartesian 3): on the rendered weld-line pairs (datasets 1-3,
        # n_f = 3, with forward_warp) the rotation error fell from 54 to 25 mdeg per pair
        # (sd); sharper weights (1-1.5) halve it again on straight runs but bias a turn's
        # column shift (turn_56deg: -14 to -27 mdeg per pair). Cost: on random pairs with
        # up to 4 cm of sideways motion the rotation error grows (0.18 -> 0.24 deg,
        # benchmarks/registration, "Heading-drift fix").
        polar=DefaultParams(log_intensity=True, log_offset=0.1, remove_fixed_pattern=True,
                            taper_fraction=0.03, peak_sigma_px=2.0, coherence_box=0,
                            pyramid_levels=1, refine=True, realign=True,
                            cov_scale=0.26, cov_psr_power=3.0),
    ),
}


def get_preset(name: str | Preset) -> Preset:
    """The preset called ``name`` (a preset object is returned as it is, for parameter
    studies); HullSlamError naming the known ones otherwise."""
    if isinstance(name, ThesisPreset | DefaultPreset):
        return name
    try:
        return PRESETS[name]
    except KeyError:
        raise HullSlamError(
            f"unknown registration preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        ) from None


def register(img1: np.ndarray, img2: np.ndarray, *, polar: bool,
             preset: str | Preset = "default", mask: np.ndarray | None = None) -> Registration:
    """Translation of the content of ``img1`` to ``img2`` by phase correlation.

    Args:
        img1, img2: (H, W) images of the same shape, any real dtype (converted to float32).
            Cartesian fans are 0 outside the fan.
        polar: True for polar sonar images (polar parameters, rectangular data area), False
            for Cartesian fans.
        preset: a key of ``PRESETS``, or a preset object (a variant of one, for studies).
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
        if mask is None and polar:
            valid = None
        elif mask is None:
            valid = _fan_footprint(a, b)
        else:
            valid = np.asarray(mask, dtype=bool)
        a = _decimate(_condition(a, valid, p), p.pyramid_levels)
        b = _decimate(_condition(b, valid, p), p.pyramid_levels)
        if valid is None:
            window = _rect_window(a.shape, _taper_px(a.shape, p))
        else:
            window = _mask_window(valid, p)
        result = _correlate_default(a, b, window, p)
    return _with_time(result, t0)


def register_sonar(polar1: np.ndarray, polar2: np.ndarray, geometry: SonarGeometry,
                   preset: str | Preset = "default", *, width_px: int = 1024,
                   refine: bool | None = None, mask: np.ndarray | None = None,
                   centre: str | None = None) -> SonarRegistration:
    """Rotation and translation of the sonar between two polar frames (Fig. 6-11).

    The rotation comes from the column (bearing) shift of polar images; frame 2 is then
    resampled onto frame 1's Cartesian fan rotated back by that angle about the sonar
    origin, and the remaining translation comes from the two fans. ``thesis`` does this once
    on the sonar's polar images. ``default`` uses polar images about the robot's centre of
    rotation (``geometry.mount_x_m``, ``mount_y_m`` behind the sonar), where a turn on the
    spot is a pure column shift. A translation, sideways in particular, shifts bearings too
    and reads partly as rotation (thesis 6-4-2); with ``refine`` a rigid ECC fit of the two
    fans, started from the phase-correlation result, estimates both at once.

    Args:
        polar1, polar2: (n_range_bins, n_beams) polar images (contract layout), any dtype.
        geometry: the sonar geometry; non-uniform ``bearings_deg`` are interpolated.
        preset: a key of ``PRESETS``, or a preset object.
        width_px: width of the Cartesian fan used for the translation, px.
        refine: ``default`` only: joint rigid ECC refinement (``_refine_rigid``); None
            takes the preset's ``sonar_refine``.
        mask: optional (n_range_bins, n_beams) bool in the polar layout, True where both
            frames show content that moves with the hull; the rest (e.g. the water surface
            and its reverberation, ``geometry.sonar.waterline_mask``) gets no weight in any
            correlation. None: every bin.
        centre: centre of the polar images the rotation is measured on: "robot" (the
            robot's centre of rotation, thesis App. C-1-3) or "sonar" (the sonar's own
            polar images, thesis Fig. 6-11). None: the preset's, "sonar" for ``thesis``
            (as the thesis ran it), "robot" for ``default``.

    Returns:
        The SonarRegistration (sonar frame 2 in sonar frame 1).

    Raises:
        HullSlamError: unknown preset, images that do not match the geometry, a mask of
            another shape or with no bin left, or an unknown centre.
    """
    t0 = time.perf_counter()
    params = get_preset(preset)
    a, b = _as_pair(polar1, polar2)
    if a.shape != geometry.shape:
        raise HullSlamError(
            f"polar image has shape {a.shape}, the sonar geometry says {geometry.shape}"
        )
    if mask is not None and np.shape(mask) != a.shape:
        raise HullSlamError(f"mask has shape {np.shape(mask)}, the polar images {a.shape}")
    valid = None if mask is None or np.all(mask) else np.ascontiguousarray(mask, dtype=bool)
    if valid is not None and not valid.any():
        raise HullSlamError("mask: every bin is masked, nothing left to register")
    if centre is None:
        centre = "sonar" if isinstance(params, ThesisPreset) else "robot"
    if centre not in ("robot", "sonar"):
        raise HullSlamError(f"unknown rotation centre {centre!r}; known: robot, sonar")
    # The robot-centred grid of a sonar mounted at the robot centre is the sonar-centred one.
    centred = geometry if centre == "robot" else replace(geometry, mount_x_m=0.0,
                                                          mount_y_m=0.0)
    ground = isinstance(params, DefaultPreset) and params.ground_plate
    map_col, map_row, res = cartesian_maps(geometry, width_px, ground)

    if isinstance(params, ThesisPreset):
        polar_mask = fan_mask = None
        if valid is not None:
            # The thesis's masks, shrunk and blurred from the data area, with the masked bins
            # taken out of it (the polar border mask blanks the one-pixel frame too). Its
            # Gaussian reaches 2 n beyond the area: eroded by that, a masked bin gets weight 0.
            polar_mask = _erode(valid, 2 * _thesis_mask_px(params.polar, a.shape))
            polar_mask[[0, -1], :] = polar_mask[:, [0, -1]] = False
            fan_mask = _polar_mask_on_fan(valid, map_col, map_row)
            fan_mask = _erode(fan_mask, 2 * _thesis_mask_px(params.cartesian, fan_mask.shape))
        if centre == "sonar":
            rot = _register_thesis(a, b, params.polar, polar=True, mask=polar_mask)
            dtheta, dtheta_dtx = rotation_of_column_shift(geometry, rot.tx_px)
        else:
            # App. C-1-3: polar images recomputed about the robot's centre of rotation (full
            # resolution); their data area is not rectangular, so it gets the fan recipe.
            grid = robot_polar_grid(geometry, 0, False)
            area = grid.valid
            if valid is not None:
                area = area & (_decimated_robot_polar(_erode(valid, 2 * _thesis_mask_px(
                    params.polar, a.shape)).astype(np.float32), grid) > 0.5)
            rot = _register_thesis(_decimated_robot_polar(a, grid),
                                   _decimated_robot_polar(b, grid), params.polar, polar=False,
                                   mask=area)
            dtheta_dtx = grid.spacing_rad
            dtheta = rot.tx_px * dtheta_dtx
        col2 = _rotated_fan_columns(geometry, width_px, dtheta)
        fan1 = cv2.remap(a, map_col, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        fan2 = cv2.remap(b, col2, map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        trans = _register_thesis(fan1, fan2, params.cartesian, polar=False, mask=fan_mask)
        refined = False
    else:
        pp, pcart = params.polar, params.cartesian
        # Log and fixed-pattern removal once, in the sonar's polar domain where the range
        # profile and the beam gains are separable; every later step uses the cleaned images.
        a, b = _condition(a, valid, pp), _condition(b, valid, pp)
        grid = robot_polar_grid(centred, pp.pyramid_levels, ground)
        a_dec, b_dec = _decimate(a, pp.pyramid_levels), _decimate(b, pp.pyramid_levels)
        rp1 = _decimated_robot_polar(a_dec, grid)
        fan1_full = cv2.remap(a, map_col, map_row, cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)
        fan1 = _decimate(fan1_full, pcart.pyramid_levels)
        if valid is None:
            rot_window = _grid_window(centred, pp, ground)
            fan_window = _fan_window(geometry, width_px, pcart.pyramid_levels,
                                     _taper_px(fan1.shape, pcart), ground)
        else:
            rot_window, fan_window = _masked_windows(np.packbits(valid).tobytes(), centred,
                                                     params, width_px)
        rp2 = _decimated_robot_polar(b_dec, grid)
        start = None
        if params.forward_warp:
            # Coarse rotation, then coarse translation on the fans: the forward motion, which
            # frame 2's polar image is resampled without (see DefaultPreset.forward_warp).
            scale_p, scale_c = 2**pp.pyramid_levels, 2**pcart.pyramid_levels
            dtheta_c = _coarse_shift(rp1, rp2, rot_window, pp)[0] * scale_p * grid.spacing_rad
            b_fan = b_dec if pcart.pyramid_levels == pp.pyramid_levels else _decimate(
                b, pcart.pyramid_levels)
            start = _coarse_shift(fan1, _rotated_fan(b_fan, geometry, width_px, dtheta_c,
                                                     ground, pcart.pyramid_levels, True),
                                  fan_window, pcart)
            forward = _forward_of_centre(centred, dtheta_c, start[1] * scale_c * res,
                                         start[0] * scale_c * res)
            # On an arc without sideslip the centre also moves -forward tan(dtheta / 2)
            # sideways in frame 2's axes (0.7 mm at 1.4 deg and 6 cm, which read as -10 mdeg).
            rp2, inside = _forward_removed_polar(b_dec, centred, grid, pp.pyramid_levels,
                                                 ground, forward,
                                                 -forward * np.tan(0.5 * dtheta_c))
            # The cells that left the fan hold 0, an edge fixed in frame 2: tapered out, or
            # it pulls a turn's column shift towards zero (-10 mdeg at 1.4 deg and 6 cm).
            rot_window = cv2.multiply(rot_window,
                                      pc.taper_window(inside, _taper_px(inside.shape, pp)))
        rot = _correlate_default(rp1, rp2, rot_window, pp)
        dtheta = rot.tx_px * grid.spacing_rad
        fan2 = _rotated_fan(b, geometry, width_px, dtheta, ground, pcart.pyramid_levels)
        # The coarse translation (if made) starts the final pass: the rotation changed it by
        # a fraction of a pixel, and it only places the windows and the search.
        trans = _correlate_default(fan1, fan2, fan_window, pcart, start)
        dtheta_dtx = grid.spacing_rad
        refined = False
        if params.sonar_refine if refine is None else refine:
            # ECC has no sub-pixel peak model: keep its fans at least _ECC_MIN_WIDTH_PX wide.
            levels = min(pcart.pyramid_levels,
                         max(int(np.floor(np.log2(width_px / _ECC_MIN_WIDTH_PX))), 0))
            plain2 = cv2.remap(b, map_col, map_row, cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
            ecc = _refine_rigid(_decimate(fan1_full, levels), _decimate(plain2, levels),
                                geometry, width_px, levels,
                                (dtheta, trans.ty_px * res, trans.tx_px * res), ground)
            if ecc is not None:
                dtheta, x_ecc, y_ecc = ecc
                trans = replace(trans, tx_px=y_ecc / res, ty_px=x_ecc / res)
                refined = True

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
                             time_ms=(time.perf_counter() - t0) * 1e3, refined=refined)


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
    map_col, map_row = _robot_polar_maps(geometry, levels, rho_m, phi_rad, ground)
    valid = map_col >= 0
    return RobotPolarGrid(map_col=map_col, map_row=map_row, valid=valid, rho_m=rho_m,
                          phi_rad=phi_rad, spacing_rad=spacing)


def _robot_polar_maps(geometry: SonarGeometry, levels: int, rho_m: np.ndarray,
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


def _decimated_robot_polar(polar_dec: np.ndarray, grid: RobotPolarGrid) -> np.ndarray:
    """A decimated sonar polar image resampled onto the robot-centred grid, 0 outside."""
    return cv2.remap(polar_dec, grid.map_col, grid.map_row, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT)


def _forward_of_centre(geometry: SonarGeometry, dtheta: float, x_m: float, y_m: float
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


def _forward_removed_polar(polar_dec: np.ndarray, geometry: SonarGeometry,
                           grid: RobotPolarGrid, levels: int, ground: bool, forward_m: float,
                           left_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Frame 2's decimated polar image on the centred grid with a translation taken out.

    Cell (rho, phi) samples frame 2 at the point (forward_m, left_m) (frame 2's axes) behind
    rho (cos phi, sin phi): if frame 2 is frame 1 moved by that and turned about the centre,
    the result is frame 1 turned only, a pure column shift of ``grid``. The maps are
    computed per call (~1 ms): the motion changes with every pair.

    Returns:
        The image (float32, 0 where the point is outside the fan) and where it is inside
        (bool, the grid's shape).
    """
    shifted = replace(geometry, mount_x_m=geometry.mount_x_m + forward_m,
                      mount_y_m=geometry.mount_y_m + left_m)
    map_col, map_row = _robot_polar_maps(shifted, levels, grid.rho_m, grid.phi_rad, ground)
    image = cv2.remap(polar_dec, map_col, map_row, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT)
    return image, map_col >= 0


def _fan_pixel_to_sonar(geometry: SonarGeometry, width_px: int, levels: int,
                        ground: bool = False) -> np.ndarray:
    """3 x 3 homogeneous map from working-level fan pixels (col, row) to sonar (x, y), m."""
    map_col, _, res = cartesian_maps(geometry, width_px, ground)
    s = 2.0**levels  # working pixel (i, j) sits at full-resolution pixel (s i, s j)
    half_width = 0.5 * width_px * res
    return np.array([[0.0, -s * res, (map_col.shape[0] - 0.5) * res],
                     [-s * res, 0.0, half_width - 0.5 * res],
                     [0.0, 0.0, 1.0]])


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
    m = _fan_pixel_to_sonar(geometry, width_px, levels, ground)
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
    mask = _decimated_fan_mask(geometry, width_px, levels, ground)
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


@lru_cache(maxsize=16)
def _decimated_fan_mask(geometry: SonarGeometry, width_px: int, levels: int,
                        ground: bool = False) -> np.ndarray:
    """uint8 mask of the working-level fan (cv2 mask layout)."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    return _decimate_mask(map_col >= 0, levels).astype(np.uint8)


def _rotated_fan(polar: np.ndarray, geometry: SonarGeometry, width_px: int, dtheta: float,
                 ground: bool, levels: int, decimated: bool = False) -> np.ndarray:
    """A polar image on the Cartesian fan rotated back by dtheta (``_rotated_fan_columns``),
    at the working level ``levels``.

    ``polar`` is the full-resolution image, resampled and then decimated; with ``decimated``
    it is already decimated ``levels`` times and is resampled straight onto the working-level
    fan (4^levels times fewer pixels, a little less sharp: for coarse passes). Replicating
    the edge beam fills the wedge rotated out of the field of view; the window is zero at the
    fan edge, so the fill carries little weight and no hard edge.
    """
    at = levels if decimated else 0
    _, map_row, _ = _fan_maps(geometry, width_px, ground, at)
    fan = cv2.remap(polar, _rotated_fan_columns(geometry, width_px, dtheta, ground, at),
                    map_row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return fan if decimated else _decimate(fan, levels)


def _rotated_fan_columns(geometry: SonarGeometry, width_px: int, dtheta: float,
                         ground: bool = False, levels: int = 0) -> np.ndarray:
    """Polar column map of frame 2 seen in frame 1's orientation (rotated back by dtheta
    about the sonar origin): the fan pixel at bearing b samples frame 2 at bearing b - dtheta.

    On the ground-plate fan the rotation is about the sonar's foot on the plate; the tilted
    sonar's bearing then turns by dtheta * d(bearing)/d(azimuth) (first order in dtheta).
    With ``levels`` > 0: the map of the working-level fan into the polar image decimated as
    often (see ``_fan_maps``).
    """
    map_col, _, rate = _fan_maps(geometry, width_px, ground, levels)
    if rate is not None:
        return cv2.scaleAdd(rate, float(dtheta), map_col)
    full_col, _, _ = cartesian_maps(geometry, width_px, ground)
    inside = full_col >= 0
    turn = dtheta * _bearing_per_azimuth(geometry, width_px) if ground else dtheta
    if geometry.bearings_deg is None:
        spacing = np.deg2rad(geometry.fov_deg) / (geometry.n_beams - 1)
        col2 = np.where(inside, full_col + np.float32(turn / spacing), np.float32(-1.0))
    else:
        col2 = np.where(inside, geometry.column_of_bearing(
            _fan_bearings(geometry, width_px, ground) - turn), -1.0)
        col2 = np.nan_to_num(col2, nan=-1.0).astype(np.float32)
    return col2 if levels == 0 else _decimated_map(col2, levels)


@lru_cache(maxsize=16)
def _fan_maps(geometry: SonarGeometry, width_px: int, ground: bool, levels: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The fan's remap maps at a working level, and how its columns turn with the rotation.

    Working pixel (i, j) sits at full-resolution (2^l i, 2^l j) in the fan and in the polar
    image alike, so the maps are the full ones subsampled and divided by 2^l (-1 kept
    outside). rate: float32 d(polar column)/d(dtheta) per fan pixel (0 outside) for the
    ground-plate fan of uniformly spaced beams, where ``_rotated_fan_columns`` is then one
    cv2.scaleAdd; None otherwise.
    """
    map_col, map_row, _ = cartesian_maps(geometry, width_px, ground)
    rate = None
    if ground and geometry.bearings_deg is None:
        spacing = np.deg2rad(geometry.fov_deg) / (geometry.n_beams - 1)
        rate = np.where(map_col >= 0, _bearing_per_azimuth(geometry, width_px) / spacing,
                        0.0).astype(np.float32)
    if levels == 0:
        return map_col, map_row, rate
    scale = np.float32(2**levels)
    return (_decimated_map(map_col, levels), _decimated_map(map_row, levels),
            None if rate is None else rate[::2**levels, ::2**levels] / scale)


def _decimated_map(full: np.ndarray, levels: int) -> np.ndarray:
    """A full-resolution remap map (-1 outside) at the working level ``levels``."""
    s = 2**levels
    sub = full[::s, ::s]
    return np.where(sub >= 0, sub / np.float32(s), np.float32(-1.0)).astype(np.float32)


# --------------------------------------------------------------------------------------------
# thesis pipeline


def _register_thesis(a: np.ndarray, b: np.ndarray, p: ThesisParams, *, polar: bool,
                     mask: np.ndarray | None) -> Registration:
    """Appendix C-1-1 with the filters of Section 6-2, on float32 images."""
    n_px = _thesis_mask_px(p, a.shape)
    masks = []
    for img in (a, b):
        if polar and mask is None:
            masks.append(pc.thesis_border_mask(img.shape, n_px))
        else:
            footprint = (img > 0) if mask is None else np.asarray(mask, dtype=bool)
            masks.append(pc.thesis_fan_mask(footprint, n_px))
    # Median filter first (Section 6-3-3: "prior to the edge mask operation").
    if p.median_px > 1:
        a, b = _median(a, p.median_px), _median(b, p.median_px)
    f1 = sfft.fft2(a * masks[0], workers=1)
    f2 = sfft.fft2(b * masks[1], workers=1)
    cross = f1 * np.conj(f2)
    c_uv = sfft.fftshift(cross / np.maximum(np.abs(cross), np.finfo(np.float32).tiny))
    fc = pc.flood_fill_cutoff(c_uv, p.flood_tolerance) if p.cutoff is None else p.cutoff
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
    # Main lobe: the Butterworth's point spread, about 1 / fc wide.
    ratio = pc.secondary_peak_ratio(surface, ri % h, ci % w, max(2, int(np.ceil(1.0 / fc))))
    return Registration(tx_px=float(tx), ty_px=float(ty), psr=psr, fc=fc, cov=cov, time_ms=0.0,
                        peak_ratio=ratio)


def _median(img: np.ndarray, size: int) -> np.ndarray:
    """size x size median, edges replicated: OpenCV's for the sizes it takes on float32 images
    (3, 5), scipy's beyond (the thesis's Table 6-5 goes up to 15)."""
    if size <= 5:
        return cv2.medianBlur(img, size)
    return ndimage.median_filter(img, size=size, mode="nearest")


def _thesis_mask_px(p: ThesisParams, shape: tuple[int, ...]) -> int:
    """Edge mask size n of the thesis (n_m of the larger image side), px."""
    return int(round(p.mask_fraction * max(shape)))


def _erode(valid: np.ndarray, n_px: int) -> np.ndarray:
    """A bool mask with every pixel closer than n_px (Euclidean) to a False pixel removed."""
    if n_px < 1:
        return valid
    m = valid.astype(np.uint8)
    return pc.distance_to_invalid(m) > n_px


# --------------------------------------------------------------------------------------------
# default pipeline


def _condition(img: np.ndarray, valid: np.ndarray | None, p: DefaultParams) -> np.ndarray:
    """Log intensity and (polar) fixed-pattern removal at full resolution; float32.

    ``valid`` (bool, image shape) marks the data area; None means the whole image.
    """
    x = img
    if p.log_intensity:
        # The offset needs the mean level only roughly: every 4th pixel and row is plenty.
        sub = x[::4, ::4]
        level = float(sub.mean() if valid is None else sub[valid[::4, ::4]].mean())
        offset = max(p.log_offset * level, 1e-6)
        x = cv2.log(cv2.max(x, 0.0) + np.float32(offset))
    if p.remove_fixed_pattern:
        # Near-range glare and beam-pattern stripes do not move with the scene: remove the
        # row means (range profile) and column means (beam gains) inside the data area.
        if valid is None:
            x = x - x.mean(axis=1, keepdims=True)
            x = x - x.mean(axis=0, keepdims=True)
        else:
            w = valid.astype(np.float32)
            x = x * w
            x = x - (x.sum(axis=1) / np.maximum(w.sum(axis=1), 1.0))[:, None] * w
            x = x - (x.sum(axis=0) / np.maximum(w.sum(axis=0), 1.0))[None, :] * w
    return np.ascontiguousarray(x, dtype=np.float32)


def _decimate(x: np.ndarray, levels: int) -> np.ndarray:
    """``levels`` cv2.pyrDown steps: working pixel (i, j) sits at full-res (2^l i, 2^l j)."""
    for _ in range(levels):
        x = cv2.pyrDown(x)
    return x


def _decimate_mask(valid: np.ndarray, levels: int) -> np.ndarray:
    """A data mask at the working level: pixels whose pyrDown support is all valid."""
    m = valid.astype(np.float32)
    for _ in range(levels):
        m = cv2.pyrDown(m)
    return m > 0.999


def _coarse_shift(a: np.ndarray, b: np.ndarray, window: np.ndarray, p: DefaultParams
                  ) -> tuple[float, float]:
    """Content shift (tx, ty) from ``a`` to ``b`` in working px, from a phase correlation one
    pyrDown level below ``p``'s (the first pass of ``_correlate_default``; 4x cheaper FFTs,
    the fixed window biases it towards zero by a few per cent).

    Its Gaussian peak is at least one coarse pixel wide: a narrower one (a sharp
    ``peak_sigma_px``) locks the log-parabola to whole coarse pixels, further off than the
    final pass's refinement reaches."""
    a2, b2, w2 = cv2.pyrDown(a), cv2.pyrDown(b), cv2.pyrDown(window)
    w2 = cv2.multiply(w2, w2)
    shape2 = _fast_shape(a2.shape)
    levels = p.pyramid_levels + 1
    coarse = replace(p, pyramid_levels=levels, peak_sigma_px=max(p.peak_sigma_px, 2.0**levels))
    pk = _coarse_peak(_windowed_spectrum(a2, w2, shape2), _windowed_spectrum(b2, w2, shape2),
                      shape2, coarse, 0, (0.0, 0.0))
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
    pk = _coarse_peak(fa, fb, shape, p, p.coherence_box, (tx, ty))
    rx, ry, psr, ratio = _finish_peak(pk, shape, p)
    tx, ty, hess = tx + rx, ty + ry, pk.hessian
    cov = _peak_covariance(hess, psr, p.cov_scale, p.cov_psr_power,
                           float(window.sum())) * scale**2
    return Registration(tx_px=float(tx * scale), ty_px=float(ty * scale), psr=psr, fc=None,
                        cov=cov, time_ms=0.0, peak_ratio=ratio)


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


def _coarse_peak(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int], p: DefaultParams,
                 box: int, known: tuple[float, float]) -> _Peak:
    """Weighted correlation of two spectra with the ``known`` shift (tx, ty) taken out first,
    so that its peak sits at the residual."""
    cross = fb * np.conj(fa)  # peak at +content motion
    if known != (0.0, 0.0):
        cross *= _phase_ramp(shape, -known[0], -known[1])
    # Phase only (eq. 6-3) times the fixed Gaussian weight, folded into one real array.
    weight = _gaussian_weight(shape, p.peak_sigma_px / 2**p.pyramid_levels) / (
        np.abs(cross) + np.float32(1e-20))
    if box > 1:
        weight *= _coherence_weight(fa, fb, cross, box)
    cross *= weight
    surface = sfft.irfft2(cross, s=shape, workers=1)
    r0, c0 = np.unravel_index(int(np.argmax(surface)), shape)
    d_row, d_col, hess = pc.gaussian_subpixel_peak(surface, r0, c0)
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
    psr = pc.peak_to_sidelobe_ratio(pk.surface, peak)
    lobe = int(np.ceil(3 * max(p.peak_sigma_px / 2**p.pyramid_levels, 1.0)))
    ratio = pc.secondary_peak_ratio(pk.surface, pk.row, pk.col, lobe)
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


def _peak_covariance(hessian: np.ndarray, psr: float, scale: float, power: float = 2.0,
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
        return np.eye(2) * _UNINFORMATIVE_VAR_PX2
    cov = scale * np.linalg.inv(info) / psr**2 * (np.sqrt(n_px) / psr) ** (power - 2.0)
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
    return replace(r, time_ms=(time.perf_counter() - t0) * 1e3)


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
    valid = _decimate_mask(valid.reshape(shape).astype(bool), p.pyramid_levels)
    return pc.taper_window(valid, _taper_px(valid.shape, p))


@lru_cache(maxsize=8)
def _grid_window(geometry: SonarGeometry, p: DefaultParams, ground: bool = False
                 ) -> np.ndarray:
    """Taper window of the robot-centred polar grid's valid cells (working level)."""
    valid = robot_polar_grid(geometry, p.pyramid_levels, ground).valid
    return pc.taper_window(valid, _taper_px(valid.shape, p))


def _polar_mask_on_fan(valid: np.ndarray, map_col: np.ndarray, map_row: np.ndarray
                       ) -> np.ndarray:
    """A polar bin mask (n_range_bins, n_beams) on the Cartesian fan of the maps: bool,
    True inside the fan where the nearest polar bin is True."""
    on_fan = cv2.remap(valid.view(np.uint8), map_col, map_row, cv2.INTER_NEAREST,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return (on_fan > 0) & (map_col >= 0)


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
    dec = _decimate_mask(valid, pp.pyramid_levels).view(np.uint8)
    on_grid = cv2.remap(dec, grid.map_col, grid.map_row, cv2.INTER_NEAREST,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    rot_window = pc.taper_window(on_grid & grid.valid, _taper_px(grid.valid.shape, pp))
    map_col, map_row, _ = cartesian_maps(geometry, width_px, ground)
    fan = _decimate_mask(_polar_mask_on_fan(valid, map_col, map_row), pcart.pyramid_levels)
    return rot_window, pc.taper_window(fan, _taper_px(fan.shape, pcart))


@lru_cache(maxsize=16)
def _rect_window(shape: tuple[int, int], taper_px: float) -> np.ndarray:
    return pc.taper_window(np.ones(shape, bool), taper_px)


@lru_cache(maxsize=16)
def _fan_window(geometry: SonarGeometry, width_px: int, levels: int, taper_px: float,
                ground: bool = False) -> np.ndarray:
    """Taper window of the Cartesian fan at the working level."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    return pc.taper_window(_decimate_mask(map_col >= 0, levels), taper_px)


@lru_cache(maxsize=16)
def _fan_bearings(geometry: SonarGeometry, width_px: int, ground: bool = False) -> np.ndarray:
    """Bearing (rad) of every Cartesian fan pixel, NaN outside the fan."""
    map_col, _, _ = cartesian_maps(geometry, width_px, ground)
    bearing = np.interp(map_col, np.arange(geometry.n_beams), geometry.bearings_rad)
    return np.where(map_col >= 0, bearing, np.nan)


@lru_cache(maxsize=16)
def _bearing_per_azimuth(geometry: SonarGeometry, width_px: int) -> np.ndarray:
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


@lru_cache(maxsize=32)
def _gaussian_weight(shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    """exp(-2 pi^2 sigma^2 |f|^2) on the rfft2 grid (float32): the correlation peak of an ideal
    phase-only spectrum becomes a Gaussian of std sigma_px."""
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    return np.exp(-2.0 * np.pi**2 * sigma_px**2 * (fy**2 + fx**2)).astype(np.float32)


