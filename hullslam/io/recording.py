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

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml
from pydantic import Field, model_validator

from hullslam import HullSlamError
from hullslam.config.base import StrictModel, read_yaml, validate
from hullslam.config.schema import HullConfig, RobotConfig, SensorsConfig
from hullslam.geometry.sonar import SonarGeometry
from hullslam.hull.objects import HullObject, read_objects_yaml, write_objects_yaml
from hullslam.hull.surface import Hull
from hullslam.io.atomic import AtomicFolder
from hullslam.io.csvio import read_table, write_rows, write_table
from hullslam.measurements import (
    KINDS,
    DepthSeries,
    ImuSeries,
    Measurement,
    Series,
    WheelSeries,
    interleave,
)
from hullslam.trajectory import Trajectory

FRAME_NAME = "{:06d}.png"
POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")


class SonarFile(StrictModel):
    """sonar.yaml: the sonar's image geometry and its mount on the robot (m, deg)."""

    fov_deg: float = Field(gt=0, le=360)
    n_beams: int = Field(ge=2)
    range_min_m: float = Field(ge=0)
    range_max_m: float = Field(gt=0)
    n_range_bins: int = Field(ge=2)
    tilt_deg: float = Field(ge=-90, le=90)
    elevation_width_deg: float = Field(gt=0, le=180)
    height_m: float
    mount_x_m: float
    mount_y_m: float
    bearings_deg: list[float] | None = None
    rate_hz: float | None = Field(None, gt=0)
    model: str | None = None

    @model_validator(mode="after")
    def _consistent(self) -> SonarFile:
        if self.range_max_m <= self.range_min_m:
            raise ValueError("range_max_m must be greater than range_min_m")
        if self.bearings_deg is not None and len(self.bearings_deg) != self.n_beams:
            raise ValueError(f"bearings_deg lists {len(self.bearings_deg)} bearings, "
                             f"n_beams is {self.n_beams}")
        return self

    def geometry(self) -> SonarGeometry:
        data = self.model_dump(exclude={"rate_hz", "model"})
        if data["bearings_deg"] is not None:
            data["bearings_deg"] = tuple(data["bearings_deg"])
        return SonarGeometry(**data)

    @classmethod
    def from_geometry(cls, geometry: SonarGeometry, rate_hz: float | None = None) -> SonarFile:
        return cls(
            fov_deg=geometry.fov_deg, n_beams=geometry.n_beams,
            range_min_m=geometry.range_min_m, range_max_m=geometry.range_max_m,
            n_range_bins=geometry.n_range_bins, tilt_deg=geometry.tilt_deg,
            elevation_width_deg=geometry.elevation_width_deg, height_m=geometry.height_m,
            mount_x_m=geometry.mount_x_m, mount_y_m=geometry.mount_y_m,
            bearings_deg=None if geometry.bearings_deg is None else list(geometry.bearings_deg),
            rate_hz=rate_hz,
        )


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


class RobotFile(StrictModel):
    """robot.yaml: the robot's calibration, what a user knows from its drawings and datasheets.

    The tricycle geometry (m) and the sensors' specifications: encoder resolution and noise,
    IMU noise densities and bias stability, the depth sensor's accuracy and its lever arm in the
    body frame. Without it the schema defaults are assumed (and a note says so).
    """

    arm_m: float = Field(0.8, gt=0.1, le=3)  # front wheel to the rear-axle centre
    track_m: float = Field(0.9, gt=0.1, le=3)  # distance between the rear wheels
    wheel_radius_m: float = Field(0.1, gt=0.01, le=1)
    sensors: SensorsConfig = SensorsConfig()

    @classmethod
    def from_config(cls, robot: RobotConfig, sensors: SensorsConfig) -> RobotFile:
        return cls(arm_m=robot.arm_m, track_m=robot.track_m,
                   wheel_radius_m=robot.wheel_radius_m, sensors=sensors)

    def robot(self) -> RobotConfig:
        """The geometry as a RobotConfig (path-follower fields at their defaults)."""
        return RobotConfig(arm_m=self.arm_m, track_m=self.track_m,
                           wheel_radius_m=self.wheel_radius_m)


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
    notes: tuple[str, ...] = field(default=())  # one line per optional part that is missing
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
        path = self.frame_path(k)
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise HullSlamError(f"{path}: not a readable image (frames.csv row {k + 2})")
        if image.ndim != 2 or image.dtype not in (np.uint8, np.uint16):
            raise HullSlamError(f"{path}: expected an 8- or 16-bit grayscale image, got "
                                f"{image.dtype} with shape {image.shape}")
        if image.shape != self.geometry.shape:
            raise HullSlamError(
                f"{path}: image is {image.shape[0]} x {image.shape[1]}, sonar.yaml says "
                f"n_range_bins x n_beams = {self.geometry.shape[0]} x {self.geometry.shape[1]}"
            )
        return image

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


def open_recording(path: Path | str) -> Recording:
    """Open and validate a recording folder."""
    path = Path(path)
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
    present = set(os.listdir(path / "frames")) if (path / "frames").is_dir() else set()
    for k, i in enumerate(index):
        if FRAME_NAME.format(i) not in present:
            raise HullSlamError(f"{path / 'frames' / FRAME_NAME.format(i)}: missing "
                                f"(frames.csv row {k + 2})")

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

    recording = Recording(path, geometry, index, table["t"], sonar.rate_hz, wheels, imu, depth,
                          groundtruth, hull, objects, robot, tuple(notes))
    recording.frame(0)  # the shape check, once up front
    return recording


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
