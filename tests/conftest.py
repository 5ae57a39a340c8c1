"""Shared fixtures."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hullslam.config import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.sim.scenario import simulate_recording

OCULUS = Path(__file__).parent / "data" / "liboculus_m1200d"

# The tiny mission of the end-to-end tests (test_run, test_compare, test_sweep): 1.5 m straight
# along the port flat side at 6 m depth, 0.2 m/s, a 128 x 256 sonar, no wheel creep (the run
# tests bound the fusion against the encoder noise model alone).
TINY_SCENARIO = {
    "name": "tiny_run",
    "seed": 3,
    "world": {"bilge_keel": False, "creep": {"mean_pct": 0.0, "sd_pct": 0.0, "walk_pct": 0.0}},
    "sonar": {"n_beams": 128, "n_range_bins": 256},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                "length_m": 1.5, "speed_mps": 0.2},
}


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


@pytest.fixture(scope="session")
def tiny_recording(tmp_path_factory) -> Path:
    """The tiny mission's recording, simulated once per session; tests must not change it."""
    root = tmp_path_factory.mktemp("tiny")
    (root / "tiny.yaml").write_text(yaml.safe_dump(TINY_SCENARIO))
    simulate_recording(load_config(ScenarioConfig, root / "tiny.yaml"), root / "rec")
    return root / "rec"


@pytest.fixture(scope="session")
def tiny_world(tiny_recording):
    """Fills a test's folder with the tiny scenario (tiny.yaml) and its recording (rec, a link
    to the session's), so experiments there can name either relatively."""
    def fill(root: Path) -> Path:
        (root / "tiny.yaml").write_text(yaml.safe_dump(TINY_SCENARIO))
        (root / "rec").symlink_to(tiny_recording, target_is_directory=True)
        return root
    return fill
