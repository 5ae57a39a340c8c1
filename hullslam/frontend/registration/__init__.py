"""Phase-correlation registration of sonar images: translation, and rotation + translation.

Sign convention (contract): a result (tx, ty) is the motion of image content from image 1 to
image 2, I2(row, col) = I1(row - ty, col - tx): tx along columns (right +), ty along rows
(down +), in pixels. For polar images tx is the bearing shift in beams and ty the range shift
in bins.

Two presets (``PRESETS``; their parameters are config sections, ``config.registration``):

- ``thesis``: Chapter 6 / Appendix C of the thesis, step for step with the Table 6-7 values
  (``thesis``).
- ``default``: ours, measured in ``benchmarks/registration`` (``correlator``).

The module layout: ``results`` (what a registration returns), ``common`` (peak location, PSR,
covariance), ``thesis`` and ``correlator`` (the two pipelines); the sonar warps they run on
(robot-centred polar grid, rotated fans) are in ``geometry.sonar_warps``.

``register_sonar`` takes an optional polar bin mask (e.g. the bins that can see the water
surface, ``geometry.sonar.waterline_mask``): masked bins get no weight in any correlation
(``default``: the taper windows are shaped to the mask; ``thesis``: its edge masks are).
Either preset can measure the rotation about the sonar or about the robot's centre.
"""

from __future__ import annotations

import time

import numpy as np

from hullslam import HullSlamError
from hullslam.config.registration import (
    PRESETS,
    DefaultParams,
    DefaultPreset,
    Preset,
    ThesisParams,
    ThesisPreset,
    get_preset,
)
from hullslam.frontend.registration.correlator import register_default, register_sonar_default
from hullslam.frontend.registration.results import (
    Registration,
    SonarRegistration,
    as_pair,
    with_time,
)
from hullslam.frontend.registration.thesis import register_sonar_thesis, register_thesis
from hullslam.geometry.sonar import SonarGeometry

__all__ = ["PRESETS", "DefaultParams", "DefaultPreset", "Preset", "Registration",
           "SonarRegistration", "ThesisParams", "ThesisPreset", "get_preset", "register",
           "register_sonar"]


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
    a, b = as_pair(img1, img2)
    if mask is not None and np.shape(mask) != a.shape:
        raise HullSlamError(f"mask has shape {np.shape(mask)}, the images {a.shape}")
    p = params.polar if polar else params.cartesian
    if isinstance(params, ThesisPreset):
        result = register_thesis(a, b, p, polar=polar, mask=mask)
    else:
        result = register_default(a, b, p, polar=polar, mask=mask)
    return with_time(result, t0)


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
        refine: ``default`` only: joint rigid ECC refinement; None takes the preset's
            ``sonar_refine``.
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
    a, b = as_pair(polar1, polar2)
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
    if isinstance(params, ThesisPreset):
        return register_sonar_thesis(a, b, geometry, params, width_px, valid, centre, t0)
    return register_sonar_default(a, b, geometry, params, width_px, valid, centre, refine, t0)
