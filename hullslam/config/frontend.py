"""Front-end configs: sonar odometry (the experiment's ``frontend`` section is built from the
registered front-ends in ``hullslam.pipeline.config``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hullslam.config.base import StrictModel
from hullslam.config.registration import DefaultPreset, PresetSection


class SonarOdometryConfig(StrictModel):
    """Phase-correlation sonar odometry (thesis Chapter 6, Appendix B).

    Frames k and k + n_f are registered; a registration is rejected (and counted) when its PSR
    is under ``psr_min``, when it implies an impossible speed or turn rate, or when it
    disagrees with the gyro (and, if a gate is set, the wheels). A rejected step is bridged by
    the last accepted velocity in the chained trajectory and gives no constraint. Bins that
    can see the water surface are masked (``waterline_*``); at a standstill (wheels, gyro and
    sonar agree) the pair gives zero motion (``standstill_*``).
    """

    enabled: bool = True
    # The registration pipeline and its parameters (config.registration): a preset's short
    # name ("default" or "thesis") or its section, e.g. {name: default, polar: {...}}.
    registration: PresetSection = DefaultPreset()
    # Heading change per pair from the sonar registration, or from the gyro (body z rate
    # integrated): the thesis found sonar yaw too unreliable (Section 7-2) and the IMU's rate
    # gyro is good over a pair; the translation always comes from the sonar.
    rotation: Literal["sonar", "gyro"] = "sonar"
    # Centre of the polar images the rotation is measured on: "robot" (centre of rotation,
    # thesis App. C-1-3) or "sonar" (the sonar's own polar images, as the thesis ran it).
    # None: the preset's ("sonar" for thesis, "robot" for default).
    rotation_centre: Literal["robot", "sonar"] | None = None
    n_f: int = Field(3, ge=1, le=50)  # frames between registered pairs (thesis: 3)
    width_px: int = Field(1024, ge=128, le=4096)  # Cartesian fan width for the translation
    # Reject registrations with a lower PSR; None: the preset's own threshold (PSR_MIN).
    psr_min: float | None = Field(None, ge=0)
    max_speed_mps: float = Field(0.6, gt=0, le=5)
    max_yaw_rate_deg_s: float = Field(20.0, gt=0, le=360)
    gyro_gate_deg: float | None = Field(1.5, gt=0, le=90)  # |dyaw_sonar - dyaw_gyro| per pair
    wheel_gate_mps: float | None = Field(None, gt=0, le=5)  # |v_sonar - min wheel speed|
    # Calibration of the body-motion covariance (x, y, yaw) of an accepted pair against ground
    # truth: the peak-shape covariance times cov_scale_* (variance factors) plus the floors'
    # squares, per pair. Fitted by maximum likelihood on simulated weld line 1 (10 m), the
    # 56 deg turn and a bilge lawn-mower (training NEES 3.24 -> 3.02, ideal 3), held out on
    # the quickstart (NEES 3.19 -> 2.36; iSAM2 ATE 1.8 -> 1.5 cm), experiments/
    # odometry_consistency. 1, 1, 0, 0, 0: uncalibrated.
    cov_scale_xy: float = Field(0.422, gt=0, le=1e4)
    cov_scale_yaw: float = Field(1.334, gt=0, le=1e4)
    sigma_floor_x_m: float = Field(0.00133, ge=0, le=1)
    sigma_floor_y_m: float = Field(0.00205, ge=0, le=1)
    sigma_floor_yaw_deg: float = Field(0.0102, ge=0, le=10)
    sigma_roll_pitch_deg: float = Field(2.0, gt=0, le=90)  # lifting the planar motion to 3-D
    sigma_z_m: float = Field(0.02, gt=0, le=1)
    # Near the waterline the beams that climb towards the surface show its reflections and
    # wave reverberation, which do not move with the hull (thesis Fig. 7-5). Those bins are
    # predicted from the depth sensor and the accelerometer's up direction and given no
    # weight (geometry.sonar.waterline_mask). None: on for `default`, off for `thesis`
    # (faithful: the thesis only rejects by PSR). Needs depth.csv and imu.csv, else off. A
    # pair with less than a quarter of its bins left is rejected (reason "waterline").
    waterline_mask: bool | None = None
    # The mask starts where the surface would be met if it were this much nearer: wave
    # height (the reverberation reaches down to the troughs) and depth-sensor error.
    waterline_margin_m: float = Field(0.5, ge=0, le=10)
    # Half the elevation extent of the beam that can still return the surface, in elevation
    # beam widths (-3 dB full width): 1.0 is where the two-way pattern is down 12 dB.
    waterline_elevation_factor: float = Field(1.0, ge=0, le=5)
    # Standstill: when over a pair every wheel's mean speed is under standstill_speed_mps, the
    # gyro's mean yaw rate under standstill_yaw_rate_deg_s and the sonar's shift within its
    # own noise (squared Mahalanobis distance of (x, y) under standstill_chi2), the pair
    # gives zero motion with the standstill_sigma_* covariance instead of the registration's
    # noise. Needs wheels.csv (imu.csv, when present, must agree). At rest on rendered frames
    # the default preset's shift is 1-2 mm per pair at a stated sigma of 0.5 mm (d^2 up to
    # 12), hence the 5-sigma bound; a 1 cm/s slide (3 mm per pair) gives d^2 of about 36.
    standstill: bool = True
    standstill_speed_mps: float = Field(0.005, gt=0, le=1)
    standstill_yaw_rate_deg_s: float = Field(0.2, gt=0, le=90)
    standstill_chi2: float = Field(25.0, gt=0)
    standstill_sigma_m: float = Field(0.0005, gt=0, le=1)  # per pair, each of x and y
    standstill_sigma_yaw_deg: float = Field(0.01, gt=0, le=10)  # per pair


# PSR thresholds per preset. thesis: its PSR < 40 rule (Section 7-1-2; unrelated images gave
# PSR < 20 there, and up to 15 on simulated unrelated frames here). default: its PSR is on
# another scale; unrelated simulated frames reach 6.8, overlapping pairs 20-35 (measured on
# the weld-line recordings, experiments/thesis_reproduction).
PSR_MIN = {"thesis": 40.0, "default": 12.0}


def psr_threshold(cfg: SonarOdometryConfig) -> float:
    """The PSR acceptance threshold in force."""
    return PSR_MIN[cfg.registration.name] if cfg.psr_min is None else cfg.psr_min
