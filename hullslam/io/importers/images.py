"""A plain folder of polar sonar images, a CSV of their times and a geometry YAML: what any sonar
software can be made to write.

```
SOURCE/
  times.csv    file,t         one row per image: its path (relative to SOURCE) and time, s
  sonar.yaml   the geometry and mount, as a recording's sonar.yaml (ARCHITECTURE.md)
  *.png ...    8- or 16-bit grayscale polar images (PNG, TIFF, PGM: what OpenCV reads)
```

Images in another layout are turned into the contract's with ``transpose`` (rows are beams),
``flip_range`` (row 0 is the farthest bin) and ``sonar.mirror`` (column 0 is the rightmost beam).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import cv2
import numpy as np

from hullslam import HullSlamError
from hullslam.config.base import StrictModel, read_yaml, validate
from hullslam.io.importers.base import (
    ImportSummary,
    Ping,
    Progress,
    RecordingBuilder,
    SonarSettings,
)
from hullslam.io.recording import SonarFile


class ImageFolderImportConfig(StrictModel):
    """Import YAML of ``hullslam import images``."""

    sonar: SonarSettings = SonarSettings()  # a mount given here replaces the geometry YAML's
    times: str = "times.csv"  # relative to SOURCE
    geometry: str = "sonar.yaml"  # relative to SOURCE
    transpose: bool = False  # the images' rows are beams and their columns range bins
    flip_range: bool = False  # row 0 is the farthest range bin


def read_times(path: Path) -> tuple[list[str], np.ndarray]:
    """The (file, t) rows of times.csv; errors name the row."""
    if not path.exists():
        raise HullSlamError(f"{path}: missing (one row file,t per image)")
    with path.open(encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    if not rows or [h.strip() for h in rows[0]][:2] != ["file", "t"]:
        raise HullSlamError(f"{path}: the header must start with file,t")
    files, times = [], []
    for r, row in enumerate(rows[1:], start=2):
        if len(row) < 2:
            raise HullSlamError(f"{path}: row {r}: expected file,t")
        try:
            t = float(row[1])
        except ValueError:
            raise HullSlamError(f"{path}: row {r}, column t: '{row[1]}' is not a number") from None
        if not np.isfinite(t):
            raise HullSlamError(f"{path}: row {r}, column t: {row[1]} is not finite")
        files.append(row[0].strip())
        times.append(t)
    if not files:
        raise HullSlamError(f"{path}: no images listed")
    return files, np.asarray(times)


class ImageFolderImporter:
    """Folder of polar images + times.csv + sonar.yaml -> recording folder."""

    name = "images"
    config_model = ImageFolderImportConfig
    description = "folder of polar images with times.csv (file,t) and a sonar.yaml geometry"

    def run(self, source: Path, out: Path, config: ImageFolderImportConfig, progress: Progress,
            base_dir: Path = Path()) -> ImportSummary:
        if not source.is_dir():
            raise HullSlamError(f"{source}: not a folder")
        geometry_path = source / config.geometry
        if not geometry_path.exists():
            raise HullSlamError(f"{geometry_path}: missing (the sonar geometry, as a "
                                f"recording's sonar.yaml)")
        sonar_file = validate(SonarFile, read_yaml(geometry_path), str(geometry_path))
        geometry = sonar_file.geometry()
        if config.sonar.mount is not None:
            geometry = dataclasses.replace(geometry, **config.sonar.mount.model_dump())
        files, times = read_times(source / config.times)
        ranges = geometry.ranges_m
        bearings = np.rad2deg(geometry.bearings_rad)
        if config.sonar.mirror:  # the images' columns run right to left
            bearings = -bearings[::-1]
        with RecordingBuilder(out, config.sonar, "images", source, config,
                              geometry=geometry) as rec:
            for name, t in progress(zip(files, times, strict=True), len(files), "images"):
                path = source / name
                image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
                if image is None:
                    raise HullSlamError(f"{path}: missing or not a readable image")
                if config.transpose:
                    image = np.swapaxes(image, 0, 1)
                if config.flip_range:
                    image = image[::-1]
                rec.add_ping(Ping(float(t - times[0]) + config.sonar.time_offset_s, image,
                                  ranges, bearings, str(path)))
            return rec.commit(sonar_file.rate_hz)
