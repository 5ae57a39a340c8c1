"""Front-end configs: sonar odometry (and, as they land, the other front-ends)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hullslam.config.base import StrictModel


class SonarOdometryConfig(StrictModel):
    """Phase-correlation sonar odometry (thesis Chapter 6, Appendix B).

    Frames k and k + n_f are registered; a registration is rejected (and counted) when its PSR
    is under ``psr_min``, when it implies an impossible speed or turn rate, or when it
    disagrees with the gyro (and, if a gate is set, the wheels). A rejected step is bridged by
    the last accepted velocity in the chained trajectory and gives no constraint.
    """

    enabled: bool = True
    preset: Literal["thesis", "default"] = "default"
    # Heading change per pair from the sonar registration, or from the gyro (body z rate
    # integrated): the thesis found sonar yaw too unreliable (Section 7-2) and the IMU's rate
    # gyro is good over a pair; the translation always comes from the sonar.
    rotation: Literal["sonar", "gyro"] = "sonar"
    n_f: int = Field(3, ge=1, le=50)  # frames between registered pairs (thesis: 3)
    width_px: int = Field(1024, ge=128, le=4096)  # Cartesian fan width for the translation
    # Reject registrations with a lower PSR; None: the preset's own threshold (PSR_MIN).
    psr_min: float | None = Field(None, ge=0)
    max_speed_mps: float = Field(0.6, gt=0, le=5)
    max_yaw_rate_deg_s: float = Field(20.0, gt=0, le=360)
    gyro_gate_deg: float | None = Field(1.5, gt=0, le=90)  # |dyaw_sonar - dyaw_gyro| per pair
    wheel_gate_mps: float | None = Field(None, gt=0, le=5)  # |v_sonar - min wheel speed|
    sigma_roll_pitch_deg: float = Field(2.0, gt=0, le=90)  # lifting the planar motion to 3-D
    sigma_z_m: float = Field(0.02, gt=0, le=1)


# PSR thresholds per preset. thesis: its PSR < 40 rule (Section 7-1-2; unrelated images gave
# PSR < 20 there, and up to 15 on simulated unrelated frames here). default: its PSR is on
# another scale; unrelated simulated frames reach 6.8, overlapping pairs 20-35 (measured on
# the weld-line recordings, experiments/thesis_reproduction).
PSR_MIN = {"thesis": 40.0, "default": 12.0}


def psr_threshold(cfg: SonarOdometryConfig) -> float:
    """The PSR acceptance threshold in force."""
    return PSR_MIN[cfg.preset] if cfg.psr_min is None else cfg.psr_min


class FrontendConfig(StrictModel):
    """The front-ends of a run (``hullslam odometry --config`` reads this)."""

    sonar_odometry: SonarOdometryConfig = SonarOdometryConfig()
