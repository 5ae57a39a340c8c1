"""The Frontend protocol: a stage that turns measurements into constraints, keyframe by keyframe.

The pipeline streams every measurement of a mission in time order to every front-end
(``push``) and, at each keyframe, asks each for the constraints that end at it
(``constraints``) before the back-end adds the keyframe. When a keyframe is asked for, every
sensor series has been delivered up to a sample at or after its time (or to its end), so a
front-end can interpolate at the keyframe without looking ahead itself.

A front-end that needs the current estimate (loop closure, object association) declares
``per_backend = True``: it gets one instance per back-end (each sees every measurement, and
its ``constraints`` go to its back-end only), and after that back-end has added the keyframe,
``after(event, view)`` returns more constraints among the keyframes already added, which the
back-end takes with ``extend``. ``event`` is the KeyframeEvent (the keyframe, its sonar frame,
what the shared front-ends made of it); ``view`` answers with the back-end's current estimate
and the marginal covariance of any added keyframe.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from hullslam.config.schema import RobotConfig, SensorsConfig
from hullslam.constraints import Constraint, Keyframe
from hullslam.geometry.sonar import SonarGeometry
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.io.recording import HullFile
from hullslam.measurements import Measurement, SonarFrame
from hullslam.trajectory import Trajectory
from hullslam.types import Metric


@dataclass(frozen=True)
class KeyframeEvent:
    """One keyframe of the stream: its sonar frame and, per shared front-end (by name, in
    stream order), the constraints that end at it."""

    keyframe: Keyframe
    frame: SonarFrame
    made: dict[str, list[Constraint]]


@dataclass(frozen=True)
class FrontendContext:
    """What a front-end knows of the mission besides its measurements.

    geometry: the sonar (sonar.yaml). hull: the ship hull when known. objects: the a-priori
    map. robot, sensors: the recording's calibration and sensor specifications (robot.yaml):
    the one source of noise defaults. depth_lever_b: the depth sensor in the body frame (3,) m.
    start_plate: the known start pose in the plate frame (4, 4) (the first ground-truth pose,
    else the origin). kinds: the sensor kinds the mission has ("sonar", "wheels", "imu",
    "depth"). sources: the experiment's ``sources`` section (the priors' sigmas).
    groundtruth, hull_file: the recording's ground truth (plate frame) and hull placement,
    for truth labels in a front-end's tables only (loop_candidates.csv ``truth_same``),
    never for its estimates.
    """

    geometry: SonarGeometry
    hull: Hull | None = None
    objects: tuple[HullObject, ...] = ()
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    depth_lever_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start_plate: np.ndarray = field(default_factory=lambda: np.eye(4))
    kinds: frozenset[str] = frozenset()
    sources: Any = None
    groundtruth: Trajectory | None = None
    hull_file: HullFile | None = None


@dataclass(frozen=True)
class Table:
    """A CSV a front-end leaves in the run folder: its header and rows."""

    header: tuple[str, ...]
    rows: tuple[tuple[object, ...], ...]


@dataclass(frozen=True)
class SensorFault:
    """One sensor fault of a mission: the stream (``wheels.csv: left encoder``), what
    (``dropout``, ``stuck``, ``zero``, ``gap``, ``blind``), its time window in s and a detail
    (samples, reasons). hullslam.frontend.faults finds them."""

    stream: str
    kind: str
    t_start_s: float
    t_end_s: float
    detail: str = ""

    def __str__(self) -> str:
        what = {"dropout": "no readings (NaN)", "stuck": "repeats one reading",
                "zero": "reads 0 while the robot moves", "gap": "no samples",
                "blind": "every registration rejected"}[self.kind]
        detail = f" ({self.detail})" if self.detail else ""
        return (f"{self.stream}: {what} from {self.t_start_s:.2f} s to {self.t_end_s:.2f} s"
                f"{detail}")


@dataclass(frozen=True)
class FrontendSummary:
    """What a front-end reports at the end of a run.

    metrics: scalars for metrics.json; tables: file name -> Table for the run folder
    (registrations.csv, loop_candidates.csv, ...); times_ms: label -> per-event times (ms) for
    the timing histograms; faults: what it found wrong with its sensor (a blind sonar), for
    run.json and the summary.
    """

    metrics: dict[str, Metric] = field(default_factory=dict)
    tables: dict[str, Table] = field(default_factory=dict)
    times_ms: dict[str, np.ndarray] = field(default_factory=dict)
    faults: tuple[SensorFault, ...] = ()


class EstimateView(Protocol):
    """A back-end's current state, as an estimate-aware front-end sees it."""

    def estimate(self) -> Any:
        """The back-end's current Estimate (keys, t_s, wTb, landmarks): every keyframe, so
        its cost grows with the mission; a stage that needs a few poses asks for them."""
        ...

    def pose(self, key: int) -> np.ndarray:
        """Keyframe ``key``'s pose wTb (4, 4) as the estimate has it (``Backend.pose``)."""
        ...

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        """A landmark's world position (3,), None when the back-end has none of that id."""
        ...

    def marginal_covariance(self, key: int) -> np.ndarray:
        """Marginal covariance (6, 6) of keyframe ``key``'s pose, rotation first."""
        ...


class Frontend(Protocol):
    """One source of constraints (``sources: {NAME: true}``).

    name: its source name. produces: the constraint types it emits (checked against the
    back-end at start-up). needs: the dataset parts it cannot work without ("sonar",
    "wheels", "imu", "depth", "hull"); a missing one turns an automatic source off with a note
    and a required one into an error naming the file. Config / config_key: its config model
    and its section under ``frontend:`` (None: it has none). switch: whether it appears among
    the ``sources:`` switches (False for a front-end a back-end asks for itself).
    per_backend: one instance per back-end, with ``after`` (see the module docstring).
    opt_in (optional, default False): a source left out of ``sources:`` stays off (the
    object and loop-closure stages: they change what a run estimates).
    """

    name: ClassVar[str]
    produces: ClassVar[frozenset[type]]
    needs: ClassVar[frozenset[str]]
    Config: ClassVar[type | None]
    config_key: ClassVar[str | None]
    switch: ClassVar[bool]
    per_backend: ClassVar[bool]

    @classmethod
    def create(cls, config: Any, context: FrontendContext) -> Frontend:
        """The front-end for its config (an instance of ``Config``, or None) on a mission."""
        ...

    def push(self, measurement: Measurement) -> None:
        """Take the next measurement of the stream (ignore the kinds it does not use)."""
        ...

    def constraints(self, keyframe: Keyframe) -> list[Constraint]:
        """The constraints that end at ``keyframe`` (its priors, previous keyframe -> it)."""
        ...

    def summary(self) -> FrontendSummary:
        """What it reports for the run folder."""
        ...
