"""Labelled sonar target chips (a dataset of images, not a recording): the inputs of an object
detector or classifier, e.g. the NKSID chips of real Oculus M750d frames.

```
FOLDER/
  CLASS/IMAGE.(jpg|png|...)    one sub-folder per class, images in Cartesian (fan) geometry
```

Chips are small crops of different sizes with no time order and no pose, so they do not fit the
recording folder (one polar geometry, frames in time): they load as a tuple of Chip. Grey
images stored as 3 equal colour channels become one channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hullslam import HullSlamError
from hullslam.io.importers.base import as_frame_image

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".pgm")


@dataclass(frozen=True)
class Chip:
    """One target chip: image (H, W) uint8/uint16 in fan geometry, its class and file."""

    image: np.ndarray
    label: str
    path: Path


def load_chips(folder: Path | str) -> tuple[Chip, ...]:
    """Every image of every class sub-folder of ``folder``, sorted by class and file name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise HullSlamError(f"{folder}: not a folder of class sub-folders")
    chips = []
    for class_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        for path in sorted(class_dir.iterdir()):
            if path.suffix.lower() not in IMAGE_SUFFIXES:
                continue
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if image is None:
                raise HullSlamError(f"{path}: not a readable image")
            chips.append(Chip(as_frame_image(image, str(path)), class_dir.name, path))
    if not chips:
        raise HullSlamError(f"{folder}: no images in class sub-folders")
    return tuple(chips)
