"""The recording folder (contract in ARCHITECTURE.md): written by ``hullslam simulate``,
exported by users from real robots, read by everything downstream.

```
REC/
  sonar.yaml  frames.csv  frames/NNNNNN.png         required
  wheels.csv  imu.csv  depth.csv  groundtruth.csv   optional
  hull.yaml  objects.yaml  robot.yaml  truth/       optional
```

Reading validates: a missing frame file, an image of the wrong shape, non-monotonic time, NaN
or a malformed YAML raise a HullSlamError naming the file (and the row).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from pydantic import Field, ValidationError, model_validator

from hullslam import HullSlamError
from hullslam.config.base import StrictModel, read_yaml, validate
from hullslam.config.schema import (
    HullConfig,
    RobotConfig,
    RobotGeometry,
    SensorsConfig,
    SonarGeometryConfig,
)
from hullslam.geometry.sonar import SonarGeometry
from hullslam.hull.objects import HullObject
from hullslam.hull.surface import Hull
from hullslam.io.atomic import AtomicFolder
from hullslam.io.csvio import read_table, write_rows, write_table
from hullslam.io.objects import read_objects_yaml, write_objects_yaml
from hullslam.measurements import (
    KINDS,
    DepthSeries,
    ImuSeries,
    Measurement,
    Series,
    WheelSeries,
    interleave,
)
from hullslam.text import count
from hullslam.trajectory import Trajectory

FRAME_NAME = "{:06d}.png"
POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")


class SonarFile(SonarGeometryConfig):
    """sonar.yaml: the sonar's image geometry and its mount on the robot (m, deg), every field
    of ``SonarGeometryConfig`` given; optionally the bearing of each beam (a non-uniform
    table), the ping rate and the model."""

    bearings_deg: list[float] | None = None
    rate_hz: float | None = Field(None, gt=0)
    model: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _complete(cls, data: Any) -> Any:
        if isinstance(data, dict):
            missing = [k for k in SonarGeometryConfig.model_fields if k not in data]
            if missing:
                raise ValidationError.from_exception_data(cls.__name__, [
                    {"type": "missing", "loc": (k,), "input": data} for k in missing])
        return data

    @model_validator(mode="after")
    def _bearings(self) -> SonarFile:
        if self.bearings_deg is not None and len(self.bearings_deg) != self.n_beams:
            raise ValueError(f"bearings_deg lists {len(self.bearings_deg)} bearings, "
                             f"n_beams is {self.n_beams}")
        return self

    def geometry(self) -> SonarGeometry:
        bearings = None if self.bearings_deg is None else tuple(self.bearings_deg)
        return dataclasses.replace(super().geometry(), bearings_deg=bearings)

    @classmethod
    def from_geometry(cls, geometry: SonarGeometry, rate_hz: float | None = None) -> SonarFile:
        data = {k: getattr(geometry, k) for k in SonarGeometryConfig.model_fields}
        bearings = None if geometry.bearings_deg is None else list(geometry.bearings_deg)
        return cls(**data, bearings_deg=bearings, rate_hz=rate_hz)


class PlateOrigin(StrictModel):
    """Where the recording's plate frame lies on the hull chart: origin (s, g) and rotation."""

    s_m: float = 0.0
    g_m: float = 0.0
    yaw_deg: float = 0.0


class HullFile(StrictModel):
    """hull.yaml: the hull model and where the plate frame lies on its chart."""

    hull: HullConfig
    plate_origin: PlateOrigin = PlateOrigin()

    def plate_to_chart(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Chart (s, g) of plate-frame points (x, y)."""
        a = np.deg2rad(self.plate_origin.yaw_deg)
        s = self.plate_origin.s_m + np.cos(a) * x - np.sin(a) * y
        g = self.plate_origin.g_m + np.sin(a) * x + np.cos(a) * y
        return s, g


class RobotFile(RobotGeometry):
    """robot.yaml: the robot's calibration, what a user knows from its drawings and datasheets.

    The tricycle geometry (``RobotGeometry``, m) and the sensors' specifications: encoder
    resolution and noise, IMU noise densities and bias stability, the depth sensor's accuracy
    and its lever arm in the body frame. Without it the schema defaults are assumed (and a
    note says so).
    """

    sensors: SensorsConfig = SensorsConfig()

    @classmethod
    def from_config(cls, robot: RobotGeometry, sensors: SensorsConfig) -> RobotFile:
        return cls(**{k: getattr(robot, k) for k in RobotGeometry.model_fields}, sensors=sensors)

    def robot(self) -> RobotConfig:
        """The geometry as a RobotConfig (path-follower fields at their defaults)."""
        return RobotConfig(**{k: getattr(self, k) for k in RobotGeometry.model_fields})


@dataclass(frozen=True)
class Recording:
    """A validated recording folder. Frames are loaded on demand with :meth:`frame`.

    ``render``: where the frames come from instead of ``frames/`` (a simulation streamed
    without writing them: ``hullslam.sim.scenario.streamed_recording``); ``path`` then names
    the source in messages.
    """

    path: Path
    geometry: SonarGeometry
    frame_index: np.ndarray  # (K,) int, the NNNNNN of each frame file
    frame_t: np.ndarray  # (K,) s, strictly increasing
    rate_hz: float | None = None
    wheels: WheelSeries | None = None
    imu: ImuSeries | None = None
    depth: DepthSeries | None = None
    groundtruth: Trajectory | None = None
    hull: HullFile | None = None
    objects: tuple[HullObject, ...] | None = None
    robot: RobotFile | None = None
    # One line per optional part that is missing and per problem of the data (warnings).
    notes: tuple[str, ...] = field(default=())
    # The notes on the data's own problems (a subset of notes): sensor files that end before
    # or start after the sonar, frame files frames.csv does not list, skipped frames. A
    # command shows these to the user, not only in the run folder.
    warnings: tuple[str, ...] = field(default=())
    # (K,) int, the frames.csv row of each frame (the header is row 1) when frames were
    # skipped; None: frame k is row k + 2.
    frame_row: np.ndarray | None = None
    render: Callable[[int], np.ndarray] | None = None

    def __len__(self) -> int:
        return int(self.frame_t.shape[0])

    def frame_path(self, k: int) -> Path:
        return self.path / "frames" / FRAME_NAME.format(int(self.frame_index[k]))

    def frame(self, k: int) -> np.ndarray:
        """Polar image k as stored (uint8 or uint16), shape (n_range_bins, n_beams)."""
        if not 0 <= k < len(self):
            raise HullSlamError(f"{self.path}: frame {k} out of range (0..{len(self) - 1})")
        if self.render is not None:
            return self.render(k)
        row = k + 2 if self.frame_row is None else int(self.frame_row[k])
        return read_frame(self.frame_path(k), self.geometry.shape, row)

    @property
    def hull_model(self) -> Hull | None:
        return None if self.hull is None else self.hull.hull.build()

    @property
    def series(self) -> tuple[Series, ...]:
        """The sensor series present (wheels, IMU, depth, in that order)."""
        return tuple(s for s in (self.wheels, self.imu, self.depth) if s is not None)

    @property
    def ends(self) -> dict[str, float]:
        """Time of the last sample of each sensor series present (``measurements.aligned``)."""
        return {KINDS[type(s)]: float(s.t[-1]) for s in self.series if len(s.t)}

    def measurements(self) -> Iterator[Measurement]:
        """Every measurement in time order: the frames (read as they are reached) and the
        sensor series in chunks between them (``measurements.interleave``)."""
        return interleave(self.frame_t, self.frame, self.series)


# What a sensor file that does not cover the sonar frames does to a run, before it starts or
# after it ends ({edge}: its first or its last sample), for its note.
COVERAGE_EFFECTS = {
    "wheels.csv": "there is no wheel odometry (the back-end skips those constraints, with a "
                  "warning each)",
    "imu.csv": "the IMU factors hold its {edge} reading",
    "depth.csv": "the depth priors hold its {edge} reading",
    "groundtruth.csv": "there is no truth: evaluating a run fails (trim frames.csv to its span, "
                       "or remove it to run without evaluation)",
}

# Whether open_recording skips bad frames when its caller does not say: the scope of a
# command's --skip-bad-frames (see skipping_bad_frames).
_SKIP_BAD_FRAMES: ContextVar[bool] = ContextVar("skip_bad_frames", default=False)


@contextmanager
def skipping_bad_frames(skip: bool = True) -> Iterator[None]:
    """Within the block, open_recording skips missing and unreadable frames unless told
    otherwise: how a command's --skip-bad-frames reaches the reader through the layers
    between them (the pipeline opens the recording)."""
    token = _SKIP_BAD_FRAMES.set(skip)
    try:
        yield
    finally:
        _SKIP_BAD_FRAMES.reset(token)


def open_recording(path: Path | str, skip_bad_frames: bool | None = None) -> Recording:
    """Open and validate a recording folder.

    skip_bad_frames: leave out the frames whose file is missing, unreadable or of the wrong
    shape (every frame is read once to find them), with a warning listing them, instead of
    raising for the first; None: as the enclosing ``skipping_bad_frames`` says (default no).
    """
    path = Path(path)
    skip = _SKIP_BAD_FRAMES.get() if skip_bad_frames is None else skip_bad_frames
    if not path.is_dir():
        raise HullSlamError(f"{path}: not a recording folder (no such directory)")
    sonar_path = path / "sonar.yaml"
    if not sonar_path.exists():
        raise HullSlamError(f"{sonar_path}: missing (every recording needs sonar.yaml)")
    sonar = validate(SonarFile, read_yaml(sonar_path), str(sonar_path))
    geometry = _geometry(sonar, sonar_path)

    frames_csv = path / "frames.csv"
    if not frames_csv.exists():
        raise HullSlamError(f"{frames_csv}: missing (one row index,t per sonar frame)")
    table = read_table(frames_csv, ("index", "t"))
    index = table["index"]
    if np.any(index != np.round(index)) or np.any(index < 0):
        bad = int(np.argmax((index != np.round(index)) | (index < 0))) + 2
        raise HullSlamError(f"{frames_csv}: row {bad}: index must be a non-negative integer")
    index = index.astype(np.int64)
    if len(index) == 0:
        raise HullSlamError(f"{frames_csv}: no frames")
    warnings: list[str] = []
    present = set(os.listdir(path / "frames")) if (path / "frames").is_dir() else set()
    unlisted = sorted(_frame_files(present) - set(map(FRAME_NAME.format, index)))
    if unlisted:
        warnings.append(f"frames/ holds {count(len(unlisted), 'frame file')} that frames.csv "
                        f"does not list ({_some(unlisted)}): not used; frames.csv has "
                        f"{count(len(index), 'row')} (truncated?)")
    rows = np.arange(len(index)) + 2
    keep, bad = _check_frames(path, index, rows, geometry.shape, present, skip)
    if bad:
        warnings.append(f"skipped {count(len(bad), 'bad frame')} of {len(index)} "
                        f"(--skip-bad-frames): {_some(bad)}")
    if not keep.any():
        raise HullSlamError(f"{frames_csv}: none of the {len(index)} frames is readable")

    notes: list[str] = []
    wheels = imu = depth = groundtruth = None
    if (p := path / "wheels.csv").exists():
        cols = ("t", "v_front", "v_left", "v_right", "steer")
        w = read_table(p, cols, allow_missing=cols[1:])
        wheels = WheelSeries(w["t"], w["v_front"], w["v_left"], w["v_right"], w["steer"])
    else:
        notes.append("no wheels.csv: wheel odometry is disabled")
    if (p := path / "imu.csv").exists():
        q_cols = ("qx", "qy", "qz", "qw")
        m = read_table(p, ("t", "wx", "wy", "wz", "ax", "ay", "az"), optional=q_cols)
        quat = np.column_stack([m[c] for c in q_cols]) if all(c in m for c in q_cols) else None
        imu = ImuSeries(m["t"], np.column_stack([m["wx"], m["wy"], m["wz"]]),
                        np.column_stack([m["ax"], m["ay"], m["az"]]), quat)
    else:
        notes.append("no imu.csv: IMU factors are disabled")
    if (p := path / "depth.csv").exists():
        d = read_table(p, ("t", "depth"))
        depth = DepthSeries(d["t"], d["depth"])
    else:
        notes.append("no depth.csv: depth priors are disabled")
    if (p := path / "groundtruth.csv").exists():
        groundtruth = read_poses(p, "plate")
    else:
        notes.append("no groundtruth.csv: the start pose is unknown and nothing is evaluated")
    hull = None
    if (p := path / "hull.yaml").exists():
        hull = validate(HullFile, read_yaml(p), str(p))
    else:
        notes.append("no hull.yaml: hull-surface priors are disabled")
    objects = None
    if (p := path / "objects.yaml").exists():
        objects = tuple(read_objects_yaml(p))
    else:
        notes.append("no objects.yaml: there is no a-priori map for loop closure")
    robot = None
    if (p := path / "robot.yaml").exists():
        robot = validate(RobotFile, read_yaml(p), str(p))
    else:
        notes.append("no robot.yaml: the default robot geometry and sensor specifications "
                     "(`hullslam config dump robot`, `... sensors`) are assumed")

    frame_t = table["t"][keep]
    warnings += coverage_notes(frame_t, {
        name: series.t for name, series in (("wheels.csv", wheels), ("imu.csv", imu),
                                            ("depth.csv", depth),
                                            ("groundtruth.csv", groundtruth))
        if series is not None})
    recording = Recording(path, geometry, index[keep], frame_t, sonar.rate_hz, wheels, imu,
                          depth, groundtruth, hull, objects, robot, (*notes, *warnings),
                          tuple(warnings), None if keep.all() else rows[keep])
    if not skip:
        recording.frame(0)  # the shape check, once up front
    return recording


def recording_of_frame(path: Path | str) -> Path | None:
    """The recording folder that holds the frame file ``path`` (REC/frames/NNNNNN.png next to
    REC/sonar.yaml), or None for any other image."""
    path = Path(path)
    rec = path.parent.parent
    if path.parent.name == "frames" and _frame_files({path.name}) and \
            (rec / "sonar.yaml").is_file():
        return rec
    return None


def _frame_files(names: set[str]) -> set[str]:
    """The names that are frame files (NNNNNN.png)."""
    return {n for n in names if len(n) == len(FRAME_NAME.format(0)) and n.endswith(".png")
            and n[:-4].isdigit()}


def _some(items: list[str], n: int = 5) -> str:
    """The first n items, then how many more."""
    more = f" and {len(items) - n} more" if len(items) > n else ""
    return ", ".join(items[:n]) + more


def _check_frames(path: Path, index: np.ndarray, rows: np.ndarray, shape: tuple[int, int],
                  present: set[str], skip: bool) -> tuple[np.ndarray, list[str]]:
    """Which frames to keep (K,) bool, and a description of each bad one. Without ``skip`` a
    missing frame file raises (the others are found when read); with it, every frame is read."""
    keep = np.ones(len(index), dtype=bool)
    bad = []
    for k, (i, row) in enumerate(zip(index, rows, strict=True)):
        name = FRAME_NAME.format(i)
        if name not in present:
            if not skip:
                raise HullSlamError(f"{path / 'frames' / name}: missing (frames.csv row {row}; "
                                    "--skip-bad-frames leaves out such frames)")
            problem = "missing"
        elif skip:
            problem = _load_frame(path / "frames" / name, shape)[1]
            if not problem:
                continue
        else:
            continue
        keep[k] = False
        bad.append(f"row {row} ({name}: {problem})")
    return keep, bad


def _load_frame(path: Path, shape: tuple[int, int]) -> tuple[np.ndarray | None, str]:
    """(the image as stored, "") or (None, what is wrong with the file)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        return None, "not a readable image"
    if image.ndim != 2 or image.dtype not in (np.uint8, np.uint16):
        return None, (f"expected an 8- or 16-bit grayscale image, got {image.dtype} with "
                      f"shape {image.shape}")
    if image.shape != shape:
        return None, (f"image is {image.shape[0]} x {image.shape[1]}, sonar.yaml says "
                      f"n_range_bins x n_beams = {shape[0]} x {shape[1]}")
    return image, ""


def read_frame(path: Path, shape: tuple[int, int], row: int) -> np.ndarray:
    """A polar frame file as stored (uint8 or uint16) of ``shape`` (n_range_bins, n_beams);
    errors name the file and its frames.csv ``row``."""
    image, problem = _load_frame(path, shape)
    if image is None:
        raise HullSlamError(f"{path}: {problem} (frames.csv row {row}; --skip-bad-frames "
                            "leaves out such frames)")
    return image


def coverage_notes(frame_t: np.ndarray, streams: dict[str, np.ndarray]) -> list[str]:
    """A note for each sensor file (name -> its sample times, s) that starts after the first
    sonar frame or ends before the last one by more than two sample intervals (its own or the
    sonar's, whichever is longer): when, by how much, and what that does to a run."""
    notes = []
    frame_dt = float(np.median(np.diff(frame_t))) if len(frame_t) > 1 else 0.0
    for name, t in streams.items():
        if len(t) == 0:
            notes.append(f"{name} holds no samples")
            continue
        own_dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        tol = 2.0 * max(own_dt, frame_dt)
        effect = COVERAGE_EFFECTS.get(name, "the run has no data from it")
        if t[0] - frame_t[0] > tol:
            notes.append(f"{name} starts at {t[0]:.2f} s, {t[0] - frame_t[0]:.2f} s after the "
                         f"first sonar frame ({frame_t[0]:.2f} s): before it, "
                         + effect.format(edge="first"))
        if frame_t[-1] - t[-1] > tol:
            notes.append(f"{name} ends at {t[-1]:.2f} s, {frame_t[-1] - t[-1]:.2f} s before the "
                         f"last sonar frame ({frame_t[-1]:.2f} s): after it, "
                         + effect.format(edge="last"))
    return notes


def _geometry(sonar: SonarFile, source: Path) -> SonarGeometry:
    try:
        return sonar.geometry()
    except HullSlamError as exc:
        raise HullSlamError(f"{source}: {exc}") from None


def read_poses(path: Path, frame: str) -> Trajectory:
    """A pose table (t,x,y,z,qx,qy,qz,qw) as a Trajectory."""
    g = read_table(path, POSE_COLUMNS)
    quat = np.column_stack([g["qx"], g["qy"], g["qz"], g["qw"]])
    norm = np.linalg.norm(quat, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-3):
        bad = int(np.argmax(np.abs(norm - 1.0) > 1e-3)) + 2
        raise HullSlamError(f"{path}: row {bad}: quaternion is not unit length "
                            f"({norm[bad - 2]:.4f})")
    return Trajectory(g["t"], np.column_stack([g["x"], g["y"], g["z"]]), quat / norm[:, None],
                      frame)


def read_visibility(path: Path | str) -> dict[int, tuple[str, ...]]:
    """``truth/visibility.csv`` (index,t,object_ids; ids joined by ";") as frame index ->
    the ids of the objects the simulator says are visible in that frame."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None
    if not lines or [h.strip() for h in lines[0].split(",")] != ["index", "t", "object_ids"]:
        raise HullSlamError(f"{path}: expected the header index,t,object_ids")
    out: dict[int, tuple[str, ...]] = {}
    for row, line in enumerate(lines[1:], start=2):
        parts = line.split(",")
        if len(parts) != 3 or not parts[0].strip().isdigit():
            raise HullSlamError(f"{path}: row {row}: expected index,t,object_ids")
        out[int(parts[0])] = tuple(i for i in parts[2].strip().split(";") if i)
    return out


def write_poses(path: Path, trajectory: Trajectory) -> None:
    write_table(path, dict(zip(POSE_COLUMNS, [trajectory.t, *trajectory.position.T,
                                              *trajectory.quat.T], strict=True)))


class RecordingWriter(AtomicFolder):
    """Writes a recording folder; it appears only on :meth:`commit` (see AtomicFolder).

    ``png_compression`` is the zlib level of the frame PNGs (0 stores them uncompressed: about
    3x faster to write, and 1.35x larger for real sonar frames than level 1).
    """

    def __init__(self, out: Path | str, geometry: SonarGeometry, rate_hz: float | None = None,
                 png_compression: int = 1):
        super().__init__(out)
        (self.tmp / "frames").mkdir()
        self.geometry = geometry
        self._png = [cv2.IMWRITE_PNG_COMPRESSION, int(png_compression)]
        self._index: list[int] = []
        self._t: list[float] = []
        sonar = SonarFile.from_geometry(geometry, rate_hz)
        self._write_yaml("sonar.yaml", sonar.model_dump(exclude_none=True))

    def _write_yaml(self, name: str, data: object) -> None:
        self.path(name).write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")

    def add_frame(self, t: float, image: np.ndarray) -> None:
        """Append a polar frame (uint8 or uint16, n_range_bins x n_beams) at time t."""
        if image.shape != self.geometry.shape or image.dtype not in (np.uint8, np.uint16):
            raise ValueError(f"frame has shape {image.shape} and dtype {image.dtype}; expected "
                             f"{self.geometry.shape} uint8/uint16")
        if self._t and t <= self._t[-1]:
            raise ValueError(f"frame time {t} does not increase")
        k = len(self._index)
        cv2.imwrite(str(self.tmp / "frames" / FRAME_NAME.format(k)), image, self._png)
        self._index.append(k)
        self._t.append(float(t))

    def write_wheels(self, w: WheelSeries) -> None:
        write_table(self.tmp / "wheels.csv", {"t": w.t, "v_front": w.v_front, "v_left": w.v_left,
                                              "v_right": w.v_right, "steer": w.steer})

    def write_imu(self, m: ImuSeries) -> None:
        cols = {"t": m.t, "wx": m.gyro[:, 0], "wy": m.gyro[:, 1], "wz": m.gyro[:, 2],
                "ax": m.accel[:, 0], "ay": m.accel[:, 1], "az": m.accel[:, 2]}
        if m.quat is not None:
            cols.update(qx=m.quat[:, 0], qy=m.quat[:, 1], qz=m.quat[:, 2], qw=m.quat[:, 3])
        write_table(self.tmp / "imu.csv", cols)

    def write_depth(self, d: DepthSeries) -> None:
        write_table(self.tmp / "depth.csv", {"t": d.t, "depth": d.depth})

    def write_groundtruth(self, trajectory: Trajectory) -> None:
        write_poses(self.tmp / "groundtruth.csv", trajectory)

    def write_hull(self, hull: HullFile) -> None:
        self._write_yaml("hull.yaml", hull.model_dump(mode="json"))

    def write_robot(self, robot: RobotFile) -> None:
        self._write_yaml("robot.yaml", robot.model_dump(mode="json"))

    def write_objects(self, objects: list[HullObject]) -> None:
        write_objects_yaml(self.tmp / "objects.yaml", objects)

    def write_truth_table(self, name: str, columns: dict[str, np.ndarray]) -> None:
        write_table(self.path(f"truth/{name}"), columns)

    def write_truth_rows(self, name: str, header: list[str], rows: list[list[object]]) -> None:
        write_rows(self.path(f"truth/{name}"), header, rows)

    def write_truth_text(self, name: str, text: str) -> None:
        self.path(f"truth/{name}").write_text(text, encoding="utf-8")

    def commit(self) -> Path:
        """Write frames.csv and move the folder into place."""
        write_table(self.tmp / "frames.csv", {"index": np.asarray(self._index, dtype=float),
                                              "t": np.asarray(self._t)}, fmt=["%d", "%.6f"])
        return super().commit()
