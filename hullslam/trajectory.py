"""Trajectories (time-stamped 3-D poses) and their TUM files (``t x y z qx qy qz qw``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hullslam import HullSlamError


@dataclass(frozen=True)
class Trajectory:
    """Poses of the body in a named frame.

    t: (N,) s, strictly increasing; position: (N, 3) m; quat: (N, 4) x, y, z, w of the
    rotation frame <- body; frame: "plate" or "ship".
    """

    t: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    frame: str = "plate"

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if self.position.shape != (n, 3) or self.quat.shape != (n, 4):
            raise ValueError(
                f"trajectory arrays disagree: t {self.t.shape}, position {self.position.shape}, "
                f"quat {self.quat.shape}"
            )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def yaw(self) -> np.ndarray:
        """Rotation about the frame's z axis of each pose, rad (plate frame: the heading)."""
        x, y, z, w = self.quat.T
        return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def at(self, t: np.ndarray) -> Trajectory:
        """Poses at times t (clamped to the span): linear in position, slerp in rotation."""
        t = np.clip(np.asarray(t, dtype=float), self.t[0], self.t[-1])
        position = np.column_stack([np.interp(t, self.t, p) for p in self.position.T])
        if len(self) == 1:
            return Trajectory(t, position, np.repeat(self.quat, len(t), axis=0), self.frame)
        quat = Slerp(self.t, Rotation.from_quat(self.quat))(t).as_quat()
        return Trajectory(t, position, quat, self.frame)

    @property
    def distance(self) -> np.ndarray:
        """Cumulative path length, shape (N,), starting at 0."""
        steps = np.linalg.norm(np.diff(self.position, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])


def planar_quat(yaw_rad: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) x, y, z, w of rotations by yaw about z."""
    half = 0.5 * np.asarray(yaw_rad, dtype=float)
    zero = np.zeros_like(half)
    return np.stack([zero, zero, np.sin(half), np.cos(half)], axis=-1)


def write_tum(path: Path | str, trajectory: Trajectory) -> None:
    """Write ``t x y z qx qy qz qw`` rows, space separated, readable by evo."""
    data = np.column_stack([trajectory.t, trajectory.position, trajectory.quat])
    np.savetxt(path, data, fmt="%.9f", header=f"frame: {trajectory.frame}  t x y z qx qy qz qw")


def read_tum(path: Path | str, frame: str = "plate") -> Trajectory:
    """Read a TUM file; errors name the file and the row."""
    path = Path(path)
    rows = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None
    for lineno, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        try:
            values = [float(v) for v in parts]
        except ValueError:
            raise HullSlamError(f"{path}: line {lineno}: not a number") from None
        if len(values) != 8 or not np.all(np.isfinite(values)):
            raise HullSlamError(f"{path}: line {lineno}: expected 8 finite numbers "
                                f"t x y z qx qy qz qw")
        rows.append(values)
    if not rows:
        raise HullSlamError(f"{path}: no poses")
    data = np.asarray(rows)
    if np.any(np.diff(data[:, 0]) <= 0):
        bad = int(np.argmax(np.diff(data[:, 0]) <= 0)) + 2
        raise HullSlamError(f"{path}: pose {bad}: time does not increase")
    return Trajectory(data[:, 0], data[:, 1:4], data[:, 4:8], frame)
