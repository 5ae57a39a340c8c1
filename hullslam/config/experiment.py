"""Experiment config (``hullslam run EXPERIMENT.yaml``): a dataset, the front-ends, a back-end.

```yaml
name: quickstart_isam2
seed: 1
dataset: {scenario: ../scenarios/quickstart.yaml}   # or {recording: path/to/REC}
frontend: {sonar_odometry: {n_f: 3}}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backend: {name: isam2}
```

Source switches are ``true`` (use it; an error if the back-end cannot or the recording lacks
the data), ``false`` (off) or left out (``null``: on when the back-end uses it and the data
exist, with a note when the data are missing). So an experiment names only its back-end and
gets that back-end's sensible inputs: iSAM2 fuses everything, ``odometry_only`` chains its
``source``, ``dead_reckoning`` builds its own wheel + gyro odometry from the raw streams.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, model_validator

from hullslam.config.backend import BackendConfig, Isam2Config
from hullslam.config.base import StrictModel
from hullslam.config.frontend import FrontendConfig

SOURCE_NAMES = ("sonar", "wheels", "imu", "depth", "hull_surface")


class DatasetConfig(StrictModel):
    """Exactly one of a recording folder or a scenario YAML simulated into RUN/recording/.

    Relative paths are resolved against the experiment file's folder.
    """

    recording: Path | None = None
    scenario: Path | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> DatasetConfig:
        if (self.recording is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'recording' (a folder) or 'scenario' (a "
                             "scenario YAML to simulate)")
        return self

    def resolved(self, base_dir: Path | str) -> DatasetConfig:
        """The same dataset with relative paths made absolute against ``base_dir``."""
        base = Path(base_dir)
        return DatasetConfig(**{k: (None if p is None else (base / p).resolve())
                                for k, p in (("recording", self.recording),
                                             ("scenario", self.scenario))})


class SourcesConfig(StrictModel):
    """Which measurement sources become constraints (null = the back-end's default).

    depth_sigma_m: 1-sigma of a DepthPrior (the simulated sensor: 0.03 m white noise plus a
    mission offset of up to 0.24 m at 3 sigma, i.e. 0.08 m). depth_lever_m: the depth sensor in
    the body frame (x, y, z m); null = the scenario's when simulated, else the body origin (a
    recording does not say where its sensor sits). hull_height_sigma_m, hull_tilt_sigma_deg:
    the HullSurfacePrior (body origin on the surface, body z along the normal).
    """

    sonar: bool | None = None
    wheels: bool | None = None
    imu: bool | None = None
    depth: bool | None = None
    hull_surface: bool | None = None
    depth_sigma_m: float = Field(0.1, gt=0, le=10)
    depth_lever_m: tuple[float, float, float] | None = None
    hull_height_sigma_m: float = Field(0.005, gt=0, le=1)
    hull_tilt_sigma_deg: float = Field(0.5, gt=0, le=45)

    @model_validator(mode="after")
    def _lever_bounded(self) -> SourcesConfig:
        if self.depth_lever_m is not None and max(map(abs, self.depth_lever_m)) > 3.0:
            raise ValueError("depth_lever_m: each component must be within 3 m")
        return self


class ExperimentConfig(StrictModel):
    """One run: dataset -> front-ends -> back-end -> evaluation."""

    name: str = Field("experiment", min_length=1, max_length=100)
    # Seed of the simulation of a scenario dataset (null: the scenario's own seed); the
    # pipeline itself is deterministic.
    seed: int | None = Field(None, ge=0, le=2**32 - 1)
    dataset: DatasetConfig
    frontend: FrontendConfig = FrontendConfig()
    sources: SourcesConfig = SourcesConfig()
    backend: BackendConfig = Isam2Config()
