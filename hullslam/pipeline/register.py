"""``hullslam register``: one image pair by phase correlation."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hullslam import HullSlamError
from hullslam.config.base import read_yaml, validate
from hullslam.frontend.registration import register
from hullslam.geometry.sonar import rotation_of_column_shift
from hullslam.io.recording import SonarFile


def register_images(path1: Path | str, path2: Path | str, *, polar: bool, preset: str,
                    sonar_yaml: Path | str | None = None) -> dict[str, float]:
    """``hullslam register``: one image pair; keys tx_px, ty_px, psr, fc, time_ms and, for
    polar frames with a sonar.yaml, rotation_deg (counter-clockwise +)."""
    images = []
    for path in (path1, path2):
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise HullSlamError(f"{path}: not a readable image")
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        images.append(image)
    if images[0].shape != images[1].shape:
        raise HullSlamError(f"{path2}: shape {images[1].shape} differs from {path1}: "
                            f"{images[0].shape}")
    r = register(images[0], images[1], polar=polar, preset=preset)
    out = {"tx_px": r.tx_px, "ty_px": r.ty_px, "psr": r.psr,
           "fc": None if r.fc is None or not np.isfinite(r.fc) else r.fc, "time_ms": r.time_ms}
    if polar and sonar_yaml is not None:
        geometry = validate(SonarFile, read_yaml(sonar_yaml), str(sonar_yaml)).geometry()
        if geometry.shape != images[0].shape:
            raise HullSlamError(f"{sonar_yaml}: describes {geometry.shape} images, {path1} is "
                                f"{images[0].shape}")
        out["rotation_deg"] = float(np.rad2deg(rotation_of_column_shift(geometry, r.tx_px)[0]))
    return out
