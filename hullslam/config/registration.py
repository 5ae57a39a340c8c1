"""Registration presets: the parameters of the `thesis` and `default` phase-correlation
pipelines, as config sections (``frontend.sonar_odometry.registration``).

A preset is chosen by its short name (``registration: thesis``) or given as a section with its
parameters (``registration: {name: default, polar: {peak_sigma_px: 2.5}}``, or
``--set frontend.sonar_odometry.registration.polar.peak_sigma_px=2.5``). Each preset has a
parameter set per image domain, ``cartesian`` (the fan translation) and ``polar`` (the
rotation); a domain given in part keeps that domain's defaults for the rest.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import BeforeValidator, Field, field_validator, model_validator

from hullslam import HullSlamError
from hullslam.config.base import StrictModel


class ThesisParams(StrictModel):
    """Thesis pipeline parameters for one image domain (Table 6-7)."""

    median_px: int = Field(ge=1, le=31)  # S_med, median filter size (odd; 1 disables)
    # n_m, edge mask size as a fraction of the larger image side
    mask_fraction: float = Field(0.03, ge=0, le=0.25)
    flood_tolerance: float = Field(gt=0, le=1)  # T_flood on the [0, 1] phase-gradient image
    butterworth_order: int = Field(2, ge=1, le=16)  # k_bw
    cov_scale: float = Field(1.0, gt=0, le=1e6)  # peak-shape covariance factor (uncalibrated)
    # Butterworth cut-off f_c (cycles/px, as flood_fill_cutoff returns it) instead of the
    # flood fill's: the thesis's search for the optimal cut-off (Fig. 6-12); inf leaves the
    # spectrum unfiltered. None: the flood fill.
    cutoff: float | None = Field(None, gt=0)

    @field_validator("median_px")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"must be odd (S_med), got {v}")
        return v


class DefaultParams(StrictModel):
    """Our pipeline's parameters for one image domain (measured, see benchmarks/registration)."""

    # Register log(I + offset): speckle becomes additive, of equal variance; the offset is a
    # fraction of the mean intensity inside the mask.
    log_intensity: bool = True
    log_offset: float = Field(0.1, ge=0, le=10)
    remove_fixed_pattern: bool  # subtract row and column means inside the mask
    taper_fraction: float = Field(0.03, ge=0, le=0.5)  # cosine taper, of the larger side
    peak_sigma_px: float = Field(gt=0, le=64)  # Gaussian spectral weight: peak std, px
    # Side (bins) of the box estimating the spectral coherence (in the realignment pass, where
    # no phase ramp is left); 0 = off.
    coherence_box: int = Field(0, ge=0, le=64)
    # cv2.pyrDown steps before the FFTs (the Gaussian weight leaves nothing above
    # 0.5 / 2^levels cycles/px when peak_sigma_px >= 2^levels).
    pyramid_levels: int = Field(1, ge=0, le=4)
    refine: bool = True  # refine the log-parabola peak on the band-limited surface
    realign: bool = True  # coarse pass first, then windows that follow the content
    # Covariance: cov_scale inv(-H) / PSR^2 (sqrt(n) / PSR)^(cov_psr_power - 2), fitted on
    # simulated fans (benchmarks/registration, "Covariance calibration").
    cov_scale: float = Field(0.26, gt=0, le=1e6)
    cov_psr_power: float = Field(3.0, ge=0, le=10)


def _domain_defaults(data: Any, defaults: dict[str, dict[str, Any]]) -> Any:
    """Fill the image domains' own defaults into a preset given as a mapping: a domain given
    in part keeps the rest of its defaults (not the other domain's)."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    for domain, values in defaults.items():
        given = data.get(domain)
        if given is None:
            data[domain] = values
        elif isinstance(given, dict):
            data[domain] = {**values, **given}
    return data


class ThesisPreset(StrictModel):
    """Chapter 6 / Appendix C of the thesis, step for step with the Table 6-7 values."""

    DOMAINS: ClassVar[dict[str, dict[str, Any]]] = {
        "cartesian": {"median_px": 5, "flood_tolerance": 0.24},
        "polar": {"median_px": 3, "flood_tolerance": 0.20},
    }

    name: Literal["thesis"] = "thesis"
    cartesian: ThesisParams
    polar: ThesisParams

    @model_validator(mode="before")
    @classmethod
    def _defaults(cls, data: Any) -> Any:
        return _domain_defaults(data, cls.DOMAINS)


class DefaultPreset(StrictModel):
    """Ours (module docstring of ``frontend.registration``; measured in
    benchmarks/registration)."""

    DOMAINS: ClassVar[dict[str, dict[str, Any]]] = {
        "cartesian": {"remove_fixed_pattern": False, "peak_sigma_px": 3.0},
        # Polar sigma 2 (not the Cartesian 3): on the rendered weld-line pairs (datasets 1-3,
        # n_f = 3, with forward_warp) the rotation error fell from 54 to 25 mdeg per pair
        # (sd); sharper weights (1-1.5) halve it again on straight runs but bias a turn's
        # column shift (turn_56deg: -14 to -27 mdeg per pair). Cost: on random pairs with
        # up to 4 cm of sideways motion the rotation error grows (0.18 -> 0.24 deg,
        # benchmarks/registration, "Heading-drift fix").
        "polar": {"remove_fixed_pattern": True, "peak_sigma_px": 2.0},
    }

    name: Literal["default"] = "default"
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

    @model_validator(mode="before")
    @classmethod
    def _defaults(cls, data: Any) -> Any:
        return _domain_defaults(data, cls.DOMAINS)


Preset = ThesisPreset | DefaultPreset

PRESETS: dict[str, Preset] = {"thesis": ThesisPreset(), "default": DefaultPreset()}


def _by_name(value: Any) -> Any:
    """A preset's short name stands for its section with the defaults; a section without a
    name is the ``default`` preset's."""
    if isinstance(value, str):
        return {"name": value}
    if isinstance(value, dict) and "name" not in value:
        return {"name": "default", **value}
    return value


# The config field type: a preset section, or its short name.
PresetSection = Annotated[Annotated[Preset, Field(discriminator="name")],
                          BeforeValidator(_by_name)]


def get_preset(name: str | Preset) -> Preset:
    """The preset called ``name`` (a preset object is returned as it is, for parameter
    studies); HullSlamError naming the known ones otherwise."""
    if isinstance(name, ThesisPreset | DefaultPreset):
        return name
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise HullSlamError(
            f"unknown registration preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        ) from None
