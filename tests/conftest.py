"""Shared fixtures."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

OCULUS = Path(__file__).parent / "data" / "liboculus_m1200d"


def oculus_recording(out: Path) -> Path:
    """The three real Oculus pings as a recording folder made by hand, 'by other software'.

    Oculus bearings are positive to starboard; the contract's are positive to the left, so the
    columns keep their order (left to right) and the bearings change sign.
    """
    meta = json.loads((OCULUS / "ping_metadata.json").read_text())
    bearings = -np.loadtxt(OCULUS / "bearings_deg.csv", comments="#")
    (out / "frames").mkdir(parents=True)
    sonar = {"fov_deg": float(bearings[0] - bearings[-1]), "n_beams": len(bearings),
             "range_min_m": 0.0, "range_max_m": meta[0]["range"],
             "n_range_bins": meta[0]["nRanges"], "tilt_deg": 0.0, "elevation_width_deg": 20.0,
             "height_m": 0.5, "mount_x_m": 0.0, "mount_y_m": 0.0,
             "bearings_deg": [float(b) for b in bearings]}
    (out / "sonar.yaml").write_text(yaml.safe_dump(sonar))
    rows = ["index,t"]
    for k, ping in enumerate(meta):
        image = cv2.imread(str(OCULUS / Path(ping["file"]).name), cv2.IMREAD_UNCHANGED)
        cv2.imwrite(str(out / "frames" / f"{k:06d}.png"), image)
        rows.append(f"{k},{k * 0.0625}")
    (out / "frames.csv").write_text("\n".join(rows) + "\n")
    return out


@pytest.fixture
def oculus_rec(tmp_path: Path) -> Path:
    return oculus_recording(tmp_path / "oculus")
