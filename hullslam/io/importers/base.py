"""What every importer shares: the Importer protocol, the import YAML's common sections, and the
RecordingBuilder that turns pings as a sonar reports them into the one recording folder.

Real data does what the simulator does not, and the builder deals with it in one place:

- the range setting (or the beam table) changes mid-recording: every ping is resampled onto the
  first ping's polar grid (bilinear in range and bearing; bins a ping does not cover are 0) and
  a note says from which ping on, or with ``on_geometry_change: refuse`` the import stops with
  the ping named. The recording keeps one geometry (the contract has no per-frame geometry).
- gain changes are noted (intensities stay as recorded);
- 8- and 16-bit images are kept as they are; other sample types are refused;
- non-uniform beam spacing becomes ``bearings_deg`` in sonar.yaml; non-uniform range bins are
  resampled onto a uniform grid over the same span (noted);
- sensor clocks: each stream has a ``time_offset_s`` added to its stamps; gaps longer than
  ``gap_factor`` times a stream's median period (dropped pings, a stalled driver) are noted, and
  a stream whose stamps do not overlap the sonar's is an error (a clock offset to fix).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol, TypeVar

import cv2
import numpy as np
import yaml
from pydantic import BaseModel, Field

from hullslam import HullSlamError
from hullslam.config.base import StrictModel
from hullslam.geometry.sonar import SonarGeometry
from hullslam.io.recording import RecordingWriter as _Writer
from hullslam.io.recording import SonarFile, open_recording
from hullslam.measurements import DepthSeries, ImuSeries, WheelSeries
from hullslam.trajectory import Trajectory

T = TypeVar("T")
Progress = Callable[[Iterable[T], int, str], Iterator[T]]

# Spacing deviations below these count as uniform (float32 messages carry ~1e-7 relative).
_UNIFORM_RTOL = 1e-4
# Geometry values read from float32 messages are rounded to this many decimals (um, udeg).
_DECIMALS = 6
# Frames waiting for the writer thread at most (it encodes PNGs while the reader decodes).
_QUEUED_FRAMES = 8


def no_progress(iterable: Iterable[T], total: int, label: str) -> Iterator[T]:
    yield from iterable


class SonarMount(StrictModel):
    """Where the sonar sits on the robot and its vertical aperture: what no ping carries
    (m, deg; see sonar.yaml in ARCHITECTURE.md). The defaults are the simulated robot's."""

    tilt_deg: float = Field(10.0, ge=-90, le=90)
    elevation_width_deg: float = Field(20.0, gt=0, le=180)
    height_m: float = 0.306
    mount_x_m: float = 1.141
    mount_y_m: float = 0.0


class SonarSettings(StrictModel):
    """How pings become frames (the ``sonar`` section of every import YAML)."""

    mount: SonarMount | None = None  # None: the defaults, with a note saying so
    mirror: bool = False  # mounted upside down: the sonar's left is the robot's right
    time_offset_s: float = 0.0  # added to every ping's stamp
    on_geometry_change: Literal["resample", "refuse"] = "resample"
    gap_factor: float = Field(1.5, gt=1.0)  # gaps > gap_factor x median period are noted
    # zlib level of the frame PNGs: 0 (stored) keeps an import > 20x faster than real time for
    # a 10 Hz sonar (benchmarks/import); 1-9 make smaller files, each ~3x slower to write.
    png_compression: int = Field(0, ge=0, le=9)


@dataclass(frozen=True)
class Ping:
    """One sonar ping as a sonar reports it, in the contract's polar layout.

    image: (n_range_bins, n_beams) uint8 or uint16, row 0 the nearest range; ranges_m:
    (n_range_bins,) ascending; bearings_deg: (n_beams,) left +, strictly decreasing (column 0
    the leftmost beam); t_s: seconds from the recording's time origin; label: where it came
    from, for messages ("ping 17 (id 415340)").
    """

    t_s: float
    image: np.ndarray
    ranges_m: np.ndarray
    bearings_deg: np.ndarray
    label: str
    gain: float | None = None


@dataclass(frozen=True)
class ImportSummary:
    """What an import wrote."""

    path: Path
    n_frames: int
    duration_s: float  # first to last sonar frame
    streams: dict[str, int]  # optional stream -> samples written
    notes: tuple[str, ...]

    def __str__(self) -> str:
        parts = [f"{self.n_frames} frames over {self.duration_s:.1f} s"]
        parts += [f"{n} {name} samples" for name, n in self.streams.items()]
        return ", ".join(parts)


class Importer(Protocol):
    """A source format -> recording folder. Registered in ``IMPORTERS`` under ``name``."""

    name: ClassVar[str]  # the KIND of ``hullslam import KIND``
    config_model: type[BaseModel]  # the import YAML's schema (StrictModel, extra=forbid)
    description: str  # one line for ``hullslam import --help``

    def run(self, source: Path, out: Path, config: Any, progress: Progress,
            base_dir: Path = Path()) -> ImportSummary:
        """Read ``source`` and write the recording folder ``out`` (validated); relative paths
        in ``config`` are relative to ``base_dir`` (the import YAML's folder)."""
        ...


def mirror_ping(ping: Ping) -> Ping:
    """The ping of a sonar mounted upside down, as the robot sees it: columns and bearings swap
    sides (the sonar's left is the robot's right)."""
    return Ping(ping.t_s, ping.image[:, ::-1], ping.ranges_m, -ping.bearings_deg[::-1],
                ping.label, ping.gain)


def left_to_right(image: np.ndarray, bearings_left_deg: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Columns ordered as the contract wants them, leftmost beam first (bearings decreasing):
    a table given from right to left is reversed with its columns."""
    if bearings_left_deg.size > 1 and bearings_left_deg[-1] > bearings_left_deg[0]:
        return image[:, ::-1], bearings_left_deg[::-1]
    return image, bearings_left_deg


def as_frame_image(image: np.ndarray, label: str) -> np.ndarray:
    """A 2-D uint8/uint16 array; 3-channel images with equal channels (grey stored as colour)
    become one channel. Anything else is refused with the ping named."""
    if image.ndim == 3 and image.shape[2] in (3, 4):
        grey = image[:, :, 0]
        if not all(np.array_equal(grey, image[:, :, c]) for c in (1, 2)):
            raise HullSlamError(f"{label}: a colour image ({image.shape[2]} channels that differ);"
                                f" sonar frames are grayscale")
        image = grey
    if image.ndim != 2:
        raise HullSlamError(f"{label}: expected a 2-D polar image, got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise HullSlamError(f"{label}: {image.dtype} samples; the recording stores 8- or 16-bit "
                            f"images (convert with a fixed scale before importing)")
    return np.ascontiguousarray(image)


def _uniform(values: np.ndarray) -> bool:
    steps = np.diff(values)
    return bool(np.all(np.abs(steps - steps.mean()) <= _UNIFORM_RTOL * abs(steps.mean())))


def geometry_of(ranges_m: np.ndarray, bearings_deg: np.ndarray, mount: SonarMount
                ) -> SonarGeometry:
    """The contract geometry of a polar grid: uniform bearings as ``fov_deg``, others as
    ``bearings_deg``; ranges as their first and last bin (resample non-uniform ones first)."""
    b = np.round(np.asarray(bearings_deg, dtype=float), _DECIMALS)
    listed = None if _uniform(b) else tuple(float(x) for x in b)
    return SonarGeometry(
        fov_deg=float(b[0] - b[-1]), n_beams=int(b.size),
        range_min_m=float(np.round(ranges_m[0], _DECIMALS)),
        range_max_m=float(np.round(ranges_m[-1], _DECIMALS)), n_range_bins=int(ranges_m.size),
        tilt_deg=mount.tilt_deg, elevation_width_deg=mount.elevation_width_deg,
        height_m=mount.height_m, mount_x_m=mount.mount_x_m, mount_y_m=mount.mount_y_m,
        bearings_deg=listed)


class _Resampler:
    """cv2.remap maps from one ping grid onto the reference geometry, cached per source grid."""

    def __init__(self, geometry: SonarGeometry):
        self.ranges = geometry.ranges_m
        self.bearings = np.rad2deg(geometry.bearings_rad)
        self._maps: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, image: np.ndarray, ranges_m: np.ndarray, bearings_deg: np.ndarray
                 ) -> np.ndarray:
        key = ranges_m.tobytes() + b"|" + bearings_deg.tobytes()
        if key not in self._maps:
            rows = np.interp(self.ranges, ranges_m, np.arange(ranges_m.size, dtype=float),
                             left=-1.0, right=-1.0)
            cols = np.interp(-self.bearings, -bearings_deg,
                             np.arange(bearings_deg.size, dtype=float), left=-1.0, right=-1.0)
            map_col, map_row = np.meshgrid(cols, rows)
            self._maps[key] = (map_col.astype(np.float32), map_row.astype(np.float32))
        map_col, map_row = self._maps[key]
        return cv2.remap(image, map_col, map_row, interpolation=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def gap_note(name: str, t: np.ndarray, factor: float) -> str | None:
    """One line on the gaps of a stream longer than ``factor`` x its median period, or None."""
    if t.size < 3:
        return None
    dt = np.diff(t)
    period = float(np.median(dt))
    gaps = dt > factor * period
    if not gaps.any():
        return None
    k = int(np.argmax(np.where(gaps, dt, 0.0)))
    return (f"{name}: {int(gaps.sum())} gap(s) longer than {factor:g} x the median period "
            f"{period:.4g} s (dropped messages?); the longest {dt[k]:.3g} s after t = {t[k]:.3f} s")


def check_overlap(name: str, t: np.ndarray, frame_t: np.ndarray, offset_name: str) -> str | None:
    """Error when a stream's times miss the sonar frames entirely (a clock offset); a note when
    it covers only part of them."""
    if t.size == 0:
        raise HullSlamError(f"{name}: the topic has no messages")
    if t[-1] < frame_t[0] or t[0] > frame_t[-1]:
        raise HullSlamError(
            f"{name}: its times ({t[0]:.3f} .. {t[-1]:.3f} s) do not overlap the sonar frames "
            f"({frame_t[0]:.3f} .. {frame_t[-1]:.3f} s): do the clocks differ? set "
            f"{offset_name} in the import YAML")
    if t[0] > frame_t[0] + 1.0 or t[-1] < frame_t[-1] - 1.0:
        return (f"{name}: covers {t[0]:.2f} .. {t[-1]:.2f} s of the sonar's {frame_t[0]:.2f} .. "
                f"{frame_t[-1]:.2f} s")
    return None


@dataclass
class RecordingBuilder:
    """Collects pings and sensor series and writes a validated recording folder.

    The folder appears only on :meth:`commit` (RecordingWriter's atomic folder) and is opened
    with ``open_recording`` before it is reported, so an import never leaves a folder that the
    rest of hullslam would refuse.
    """

    out: Path
    sonar: SonarSettings
    kind: str
    source: Path
    config: BaseModel
    geometry: SonarGeometry | None = None  # None: from the first ping
    notes: list[str] = field(default_factory=list)
    side_files: dict[str, str] = field(default_factory=dict)  # name -> text, written verbatim
    _writer: _Writer | None = None
    _resample: _Resampler | None = None
    _first: Ping | None = None
    _changed: bool = False
    _gains: list[float] = field(default_factory=list)
    _series: dict[str, Callable[[_Writer], None]] = field(default_factory=dict)
    _counts: dict[str, int] = field(default_factory=dict)
    _frame_t: list[float] = field(default_factory=list)
    # One writer thread: PNG encoding (which releases the GIL) runs beside the decoding.
    _pool: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(max_workers=1))
    _queued: deque[Future] = field(default_factory=deque)

    def __enter__(self) -> RecordingBuilder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self._writer is not None:
            self._writer.__exit__(exc_type, exc, tb)

    def _drain(self, keep: int = 0) -> None:
        while len(self._queued) > keep:
            self._queued.popleft().result()  # re-raises the writer's error, if any

    def add_ping(self, ping: Ping) -> None:
        """Append a ping (times relative to the recording's origin, strictly increasing)."""
        if self.sonar.mirror:
            ping = mirror_ping(ping)
        image = as_frame_image(ping.image, ping.label)
        if image.shape != (ping.ranges_m.size, ping.bearings_deg.size):
            raise HullSlamError(f"{ping.label}: image is {image.shape[0]} x {image.shape[1]}, its "
                                f"header says {ping.ranges_m.size} ranges x "
                                f"{ping.bearings_deg.size} beams")
        if not np.all(np.diff(ping.bearings_deg) < 0):
            raise HullSlamError(f"{ping.label}: beam bearings do not change monotonically")
        if self._frame_t and ping.t_s <= self._frame_t[-1]:
            raise HullSlamError(f"{ping.label}: time {ping.t_s:.6f} s does not increase (the "
                                f"previous ping is at {self._frame_t[-1]:.6f} s)")
        if self._writer is None:
            self._start(ping)
        assert self._writer is not None and self._first is not None
        same = (np.array_equal(ping.ranges_m, self._first.ranges_m)
                and np.array_equal(ping.bearings_deg, self._first.bearings_deg))
        if not same and not self._changed:
            self._geometry_changed(ping)
        if self._resample is not None:
            image = self._resample(image, ping.ranges_m, ping.bearings_deg)
        if ping.gain is not None:
            self._gains.append(ping.gain)
        self._queued.append(self._pool.submit(self._writer.add_frame, ping.t_s, image))
        self._drain(keep=_QUEUED_FRAMES)
        self._frame_t.append(ping.t_s)

    def _start(self, ping: Ping) -> None:
        mount = self.sonar.mount
        preset = self.geometry is not None
        if self.geometry is None:
            if mount is None:
                mount = SonarMount()
                self.notes.append("sonar mount not given (sonar.mount in the import YAML): the "
                                  "default tilt, height and position are assumed")
            ranges = ping.ranges_m
            if not _uniform(ranges):
                ranges = np.linspace(ranges[0], ranges[-1], ranges.size)
                self.notes.append(f"{ping.label}: range bins are not uniformly spaced; every "
                                  f"ping is resampled onto {ranges.size} uniform bins")
            self.geometry = geometry_of(ranges, ping.bearings_deg, mount)
        elif ping.image.shape != self.geometry.shape:
            raise HullSlamError(f"{ping.label}: {ping.image.shape[0]} range bins x "
                                f"{ping.image.shape[1]} beams; the sonar geometry says "
                                f"{self.geometry.n_range_bins} x {self.geometry.n_beams}")
        self._first = ping
        # float32 messages: equal to their last bits, relative to the ranges and angles.
        if not (np.allclose(ping.ranges_m, self.geometry.ranges_m, rtol=1e-6, atol=1e-6)
                and np.allclose(ping.bearings_deg, np.rad2deg(self.geometry.bearings_rad),
                                rtol=1e-6, atol=1e-5)):
            self._resample = _Resampler(self.geometry)
            if preset:
                self.notes.append(f"{ping.label}: its range bins or beams differ from the sonar "
                                  f"geometry's: every ping is resampled onto the geometry's grid")
        self._writer = _Writer(self.out, self.geometry,
                               png_compression=self.sonar.png_compression)

    def _geometry_changed(self, ping: Ping) -> None:
        first = self._first
        assert first is not None and self.geometry is not None
        what = (f"range {first.ranges_m[-1]:.3f} -> {ping.ranges_m[-1]:.3f} m, "
                f"{first.ranges_m.size} -> {ping.ranges_m.size} bins, "
                f"{first.bearings_deg.size} -> {ping.bearings_deg.size} beams")
        if self.sonar.on_geometry_change == "refuse":
            raise HullSlamError(
                f"{ping.label}: the sonar's range or beam table changed ({what}); a recording "
                f"has one geometry: import the parts separately, or set "
                f"sonar.on_geometry_change: resample")
        self._changed = True
        self.notes.append(f"the sonar's range or beam table changed at {ping.label} ({what}): "
                          f"every ping is resampled onto the first ping's grid (bins it does "
                          f"not cover are 0)")
        if self._resample is None:
            self._resample = _Resampler(self.geometry)

    def add_wheels(self, wheels: WheelSeries) -> None:
        self._add("wheels", wheels.t, lambda w: w.write_wheels(wheels))

    def add_imu(self, imu: ImuSeries) -> None:
        self._add("imu", imu.t, lambda w: w.write_imu(imu))

    def add_depth(self, depth: DepthSeries) -> None:
        self._add("depth", depth.t, lambda w: w.write_depth(depth))

    def add_groundtruth(self, trajectory: Trajectory) -> None:
        self._add("groundtruth", trajectory.t, lambda w: w.write_groundtruth(trajectory))

    def _add(self, name: str, t: np.ndarray, write: Callable[[_Writer], None]) -> None:
        self._series[name] = write
        self._counts[name] = int(t.size)
        self._check_times(name, t)

    def _check_times(self, name: str, t: np.ndarray) -> None:
        if self._frame_t:
            note = check_overlap(name, t, np.asarray(self._frame_t), f"{name}.time_offset_s")
            if note:
                self.notes.append(note)
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise HullSlamError(f"{name}: message {k + 2} is not later than message {k + 1} "
                                f"(t = {t[k + 1]:.6f} s after {t[k]:.6f} s)")
        note = gap_note(name, t, self.sonar.gap_factor)
        if note:
            self.notes.append(note)

    def commit(self, rate_hz: float | None = None) -> ImportSummary:
        """Write the series, sonar.yaml (with the measured rate), import.yaml; validate."""
        if self._writer is None:
            raise HullSlamError(f"{self.source}: no sonar pings to import")
        assert self.geometry is not None
        self._drain()
        writer = self._writer
        frame_t = np.asarray(self._frame_t)
        note = gap_note("sonar", frame_t, self.sonar.gap_factor)
        if note:
            self.notes.append(note)
        if self._gains and min(self._gains) != max(self._gains):
            changes = int(np.count_nonzero(np.diff(self._gains)))
            self.notes.append(f"sonar gain changed {changes} time(s) ({min(self._gains):g} .. "
                              f"{max(self._gains):g}): intensities are as recorded")
        if rate_hz is None and frame_t.size > 1:
            rate_hz = round(1.0 / float(np.median(np.diff(frame_t))), 3)
        sonar = SonarFile.from_geometry(self.geometry, rate_hz)
        writer.path("sonar.yaml").write_text(
            yaml.safe_dump(sonar.model_dump(exclude_none=True), sort_keys=False), "utf-8")
        for write in self._series.values():
            write(writer)
        for name, text in self.side_files.items():
            writer.path(name).write_text(text, encoding="utf-8")
        provenance = {"kind": self.kind, "source": str(self.source),
                      "config": self.config.model_dump(mode="json"), "notes": self.notes}
        writer.path("import.yaml").write_text(yaml.safe_dump(provenance, sort_keys=False),
                                              encoding="utf-8")
        path = writer.commit()
        open_recording(path)
        return ImportSummary(path, int(frame_t.size), float(frame_t[-1] - frame_t[0]),
                             dict(self._counts), tuple(self.notes))
