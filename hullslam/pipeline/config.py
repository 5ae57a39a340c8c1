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

Several back-ends over one dataset: ``backends:`` instead of ``backend:``, a list of back-end
mappings, each with an optional ``label`` (its run folder, RUN/runs/LABEL/; default: its name,
with ``_2``, ``_3`` ... for repeats). The dataset is read or simulated once and every back-end
gets the identical constraint stream (the subset of it that it uses), so they share one
keyframe policy::

    backends:
      - {name: isam2}
      - {name: isam2, label: isam2_batch, batch: true}
      - {name: dead_reckoning}

With several back-ends, a source switch set ``true`` must be used by at least one of them; each
back-end takes the sources it uses (``hullslam.pipeline.sources``).

The schema is built from the registries: a switch under ``sources:`` for every registered
front-end (``hullslam.frontend.FRONTENDS``, plug-ins included), its config section under
``frontend:`` (``config_key``), and every registered back-end's ``Config`` in the ``backend``
union (``hullslam.backend.BACKENDS``), so a plug-in is configured like a built-in.
"""

from __future__ import annotations

import functools
import math
import operator
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, create_model, field_validator, model_serializer, model_validator

from hullslam import HullSlamError
from hullslam.backend import BACKENDS
from hullslam.config.backend import Isam2Config
from hullslam.config.base import StrictModel
from hullslam.frontend import FRONTENDS

# The source switches, in the order a back-end receives a keyframe's constraints.
SOURCE_NAMES = tuple(name for name, cls in FRONTENDS.items() if cls.switch)


def _module_attribute(model: type[StrictModel]) -> type[StrictModel]:
    """A model made here at import, kept as an attribute of this module so that configs
    pickle (Dask sends them to other processes)."""
    globals()[model.__name__] = model
    return model


class GraphNoiseConfig(StrictModel):
    """The measurement noise given to a GTSAM example file's constraints (null: the file's;
    Victoria Park: 0.2 rad and 0.63 m for every sighting, as ``gtsam.load2D`` reads it):
    the sightings' bearing and range sigmas, and a factor on the odometry's yaw sigma."""

    bearing_sigma_rad: float | None = Field(None, gt=0, le=3.2)
    range_sigma_m: float | None = Field(None, gt=0, le=100)
    odometry_yaw_scale: float = Field(1.0, gt=0, le=1000)


GRAPH_FILES = ("victoria_park.txt", "T1_city10000_04.txt", "w10000.graph")


class StartPriorConfig(StrictModel):
    """What is known of the start pose (the first keyframe's PosePrior), per chart axis.

    By default the start is known (the first ground-truth pose, 1 mm and 1 mrad). A coarse
    start says where the robot is believed to be and how well: ``s_m``, ``g_m``,
    ``heading_deg`` the believed chart position and heading (null: the true start's; on a
    plate recording without hull.yaml s, g are the plate's x, y), ``sigma_s_m``,
    ``sigma_g_m``, ``sigma_heading_deg`` its 1-sigma uncertainty along them (the prior's
    covariance, in the body frame as every PosePrior's). "Somewhere along a 20 m lane at a
    known depth": ``{s_m: CENTRE, sigma_s_m: 6}``. Out of the surface (tilt, height) it stays
    the known start's. Only the back-ends get it; the front-ends' chains start at the truth
    (their constraints are relative).
    """

    s_m: float | None = None
    g_m: float | None = None
    heading_deg: float | None = Field(None, ge=-360, le=360)
    sigma_s_m: float = Field(1e-3, gt=0, le=1e4)
    sigma_g_m: float = Field(1e-3, gt=0, le=1e4)
    sigma_heading_deg: float = Field(math.degrees(1e-3), gt=0, le=360)


class DatasetConfig(StrictModel):
    """Exactly one of a recording folder, a scenario YAML to simulate, or a GTSAM example file.

    Relative paths are resolved against the experiment file's folder. ``overrides``: KEY=VALUE
    changes of the scenario, as ``hullslam simulate --set`` takes them (e.g.
    ``[sonar.rate_hz=1.25]``), applied before the experiment's ``seed``. ``stream``: a
    scenario is rendered frame by frame as the run reaches it and never written, so memory
    and disk stay flat however long the mission (the 1 km lawn-mower at the sonar's 10 Hz);
    off, it is first written to RUN/recording/ (``hullslam show`` and other runs can read it).

    ``gtsam``: one of the planar data sets shipped with gtsam (``GRAPH_FILES``, found by
    ``gtsam.findExampleDataFile``), read as a constraint stream without front-ends: keyframe k
    is pose k of the file (its time in the run folder is k), and the run is compared with
    gtsam's batch optimisation of the same constraints (``hullslam.pipeline.graph``).
    ``poses``: its first N poses only; ``noise``: the constraints' noise (Victoria Park).

    ``start``: what the back-ends are told of the start pose (``StartPriorConfig``; a coarse start
    for relocalisation); a gtsam file's first pose keeps its own prior.
    """

    recording: Path | None = None
    scenario: Path | None = None
    gtsam: Literal[GRAPH_FILES] | None = None
    poses: int | None = Field(None, ge=2)
    noise: GraphNoiseConfig = GraphNoiseConfig()
    overrides: tuple[str, ...] = ()
    stream: bool = False
    start: StartPriorConfig = StartPriorConfig()

    @model_validator(mode="after")
    def _exactly_one(self) -> DatasetConfig:
        given = [k for k in ("recording", "scenario", "gtsam") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'recording' (a folder), 'scenario' (a "
                             "scenario YAML to simulate) or 'gtsam' (one of gtsam's example "
                             f"files: {', '.join(GRAPH_FILES)})")
        if self.overrides and self.scenario is None:
            raise ValueError("overrides change a scenario; a recording is read as it is")
        if self.stream and self.scenario is None:
            raise ValueError("stream renders a scenario as the run goes; a recording is read "
                             "as it is")
        if self.gtsam is None and (self.poses is not None or
                                   self.noise != GraphNoiseConfig()):
            raise ValueError("poses and noise are for a 'gtsam' example file")
        if self.gtsam is not None and self.start != StartPriorConfig():
            raise ValueError("start: a gtsam example file's first pose has the file's prior; "
                             "start is for recordings and scenarios")
        if self.gtsam not in (None, "victoria_park.txt") and self.noise != GraphNoiseConfig():
            raise ValueError(f"noise: {self.gtsam} is a pose graph; noise changes Victoria "
                             "Park's sightings and odometry")
        bad = [o for o in self.overrides if "=" not in o]
        if bad:
            raise ValueError(f"overrides: '{bad[0]}' is not KEY=VALUE")
        return self

    def resolved(self, base_dir: Path | str) -> DatasetConfig:
        """The same dataset with relative paths made absolute against ``base_dir``."""
        base = Path(base_dir)
        return self.model_copy(update={k: (None if p is None else (base / p).resolve())
                                       for k, p in (("recording", self.recording),
                                                    ("scenario", self.scenario))})


class _SourceParameters(StrictModel):
    """Which measurement sources become constraints (null = the back-end's default; for the
    opt-in sources, objects and loop_closure, null is off).

    depth_sigma_m: 1-sigma white noise of a DepthPrior; null: the recording's sensor
    specification (robot.yaml ``sensors.depth``: accuracy_fs_pct of full_scale_m; the
    simulated sensor: 0.03 m). The sensor's mission offset (up to 0.24 m at 3 sigma) is a state
    of the iSAM2 graph (``backend.depth_bias``; with it off, raise this to ~0.09 m).
    depth_lever_m: the depth sensor in the body frame (x, y, z m); null = the recording's
    robot.yaml (the scenario's when simulated), else the default robot's.
    hull_height_sigma_m, hull_tilt_sigma_deg: the HullSurfacePrior (body origin on the
    surface, body z along the normal).
    """

    depth_sigma_m: float | None = Field(None, gt=0, le=10)
    depth_lever_m: tuple[float, float, float] | None = None
    hull_height_sigma_m: float = Field(0.005, gt=0, le=1)
    hull_tilt_sigma_deg: float = Field(0.5, gt=0, le=45)

    @model_validator(mode="after")
    def _lever_bounded(self) -> _SourceParameters:
        if self.depth_lever_m is not None and max(map(abs, self.depth_lever_m)) > 3.0:
            raise ValueError("depth_lever_m: each component must be within 3 m")
        return self


SourcesConfig = _module_attribute(create_model(
    "SourcesConfig", __base__=_SourceParameters, __module__=__name__,
    __doc__=_SourceParameters.__doc__,
    **{name: (bool | None, None) for name in SOURCE_NAMES}))


class _FrontendBase(StrictModel):
    """The front-ends of a run (``hullslam odometry --config`` reads this): a section per
    front-end with a config (``sonar_odometry``, ...), and the run's thread count."""

    # Threads of OpenCV and of the BLAS (numpy's matrix products) during a run; 0 = the
    # libraries' own choice (all cores). With more than one thread the order of parallel sums
    # varies and the registrations differ at the 1e-8 m level with the thread count; at 1 a
    # run is the same bit for bit in every process.
    threads: int = Field(1, ge=0, le=256)


FrontendConfig = _module_attribute(create_model(
    "FrontendConfig", __base__=_FrontendBase, __module__=__name__,
    __doc__=_FrontendBase.__doc__,
    **{cls.config_key: (cls.Config, cls.Config()) for cls in FRONTENDS.values()
       if cls.config_key is not None}))

# Every registered back-end's config, discriminated on ``name``.
BackendConfig = Annotated[functools.reduce(operator.or_, [cls.Config for cls in
                                                           BACKENDS.values()]),
                          Field(discriminator="name")]


# A back-end's label is the name of its run folder (RUN/runs/LABEL/).
LABEL_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"


def _labelled(model: type[StrictModel]) -> type[StrictModel]:
    """``model`` with an optional ``label``: one entry of ``backends:``."""
    return create_model(f"Labelled{model.__name__}", __base__=model, __module__=__name__,
                        __doc__=f"{model.__doc__}\n\nlabel: its run folder name.",
                        label=(str | None, Field(None, max_length=64, pattern=LABEL_PATTERN)))


# Every back-end model of the BackendConfig union, with a label; the same discriminator.
_LABELLED = tuple(_module_attribute(_labelled(cls.Config)) for cls in BACKENDS.values())
LabelledBackendConfig = Annotated[functools.reduce(operator.or_, _LABELLED),
                                  Field(discriminator="name")]


class EvaluationConfig(StrictModel):
    """What metrics.json reports besides the defaults (ATE from the known start pose, error
    build-up midway and final, heading, RPE).

    alignments: extra ATEs after a rigid least-squares fit, no scale (``se2``: about the plate
    z; ``se3``: 3-D, as ``evo_ape -a``). rpe_segment_m: the true path length of the RPE
    segments. ebu_at_m: distance markers for the error build-up (the thesis weld-line table
    reports midway and final; e.g. ``[15, 30]``). nees: the NEES of every keyframe's marginal
    covariance at the end of the run against the truth (diagnostics.csv column ``nees``,
    metrics ``nees_*``; one marginal per keyframe, which costs iSAM2 a few ms each). A back-end
    that reports its poses as filtered when added (the particle filter) gets ``nees_filtered``
    whenever there is a truth. online: the newest keyframe's pose as each back-end held it
    right after that keyframe (its add and its stages' extend), written as
    trajectory_online.tum: what the robot knew then, where trajectory_est.tum is the end's
    smoothed hindsight (a relocalisation's convergence is read from it); it costs one
    ``pose(key)`` per keyframe.
    """

    alignments: tuple[Literal["se2", "se3"], ...] = ()
    nees: bool = False
    online: bool = False
    rpe_segment_m: float = Field(1.0, gt=0, le=1000)
    ebu_at_m: tuple[float, ...] = ()

    @field_validator("ebu_at_m")
    @classmethod
    def _positive(cls, markers: tuple[float, ...]) -> tuple[float, ...]:
        if any(d <= 0 for d in markers):
            raise ValueError("distance markers must be positive (m)")
        return markers


class ExperimentConfig(StrictModel):
    """One run: dataset -> front-ends -> back-end(s) -> evaluation."""

    name: str = Field("experiment", min_length=1, max_length=100)
    # Seed of the simulation of a scenario dataset (null: the scenario's own seed); the
    # pipeline itself is deterministic.
    seed: int | None = Field(None, ge=0, le=2**32 - 1)
    dataset: DatasetConfig
    frontend: FrontendConfig = FrontendConfig()
    sources: SourcesConfig = SourcesConfig()
    backend: BackendConfig = Isam2Config()
    # Several back-ends over the same dataset and constraint stream (instead of ``backend``);
    # after validation every entry has its unique label.
    backends: tuple[LabelledBackendConfig, ...] = ()
    evaluation: EvaluationConfig = EvaluationConfig()

    @field_validator("backends", mode="after")
    @classmethod
    def _labels_unique(cls, backends: tuple) -> tuple:
        given: dict[str, int] = {}
        for i, b in enumerate(backends):
            if b.label is not None:
                if b.label in given:
                    raise ValueError(f"label '{b.label}' is given twice (entries {given[b.label]} "
                                     f"and {i}); labels name the run folders, so they must be "
                                     f"unique")
                given[b.label] = i
        taken, out = set(given), []
        for b in backends:
            label = b.label
            if label is None:
                label, n = b.name, 1
                while label in taken:
                    n += 1
                    label = f"{b.name}_{n}"
                taken.add(label)
            out.append(b if b.label == label else b.model_copy(update={"label": label}))
        for i, b in enumerate(out[1:], start=1):
            if b.keyframes != out[0].keyframes:
                raise ValueError(f"entry {i} ('{b.label}'): keyframes differ from entry 0's; "
                                 f"the back-ends of one experiment share the keyframes (and so "
                                 f"the constraint stream)")
        return tuple(out)

    @model_validator(mode="after")
    def _one_backend_form(self) -> ExperimentConfig:
        if self.backends and "backend" in self.model_fields_set:
            raise ValueError("give either 'backend' (one back-end) or 'backends' (a list of "
                             "back-ends run over the same data), not both (to run one "
                             "back-end of a 'backends' experiment: --set backend.name=NAME)")
        return self

    @classmethod
    def prepare_overrides(cls, data: dict[str, Any], overrides: list[tuple[str, Any]]) -> None:
        """An override that names the back-end (``backend.name=NAME`` or a whole ``backend``)
        replaces the file's back-end: the file's ``backends:`` list is dropped, and when the
        name changes so are its ``backend:`` settings (another back-end's), and its source
        switches set true become automatic (null), as they said what the file's back-end
        needs. Switches the overrides set keep their meaning."""
        keys = [k for k, _ in overrides]
        names = [v.get("name") if isinstance(v, dict) else None if k == "backend" else v
                 for k, v in overrides if k in ("backend", "backend.name")]
        if not names:
            inside = next((k for k in keys if k.startswith("backend.")), None)
            if inside is not None and "backends" in data:
                raise HullSlamError(f"--set {inside}: the experiment runs several back-ends "
                                    "(backends:); choose one with --set backend.name=NAME, or "
                                    "change the entry in the file")
            return
        old = data.get("backend")
        old_name = (old.get("name") if isinstance(old, dict) else None) or (
            None if "backends" in data else cls.model_fields["backend"].default.name)
        data.pop("backends", None)
        if names[-1] == old_name:
            return
        data.pop("backend", None)
        sources = data.get("sources")
        if isinstance(sources, dict) and "sources" not in keys:
            for name in SOURCE_NAMES:
                if sources.get(name) is True and f"sources.{name}" not in keys:
                    sources[name] = None

    @model_serializer(mode="wrap")
    def _dump_one_form(self, handler):
        """Dump only the form in use, so a saved config.yaml loads again."""
        data = handler(self)
        data.pop("backend" if self.backends else "backends", None)
        return data

    def per_backend(self) -> tuple[tuple[str, ExperimentConfig], ...]:
        """(label, the single-back-end experiment) for each entry of ``backends`` (empty for
        the single form); the experiment is the same apart from ``backend``."""
        common = self.model_dump(exclude={"backend", "backends"})
        return tuple((b.label, ExperimentConfig.model_validate(
            {**common, "backend": b.model_dump(exclude={"label"})})) for b in self.backends)
