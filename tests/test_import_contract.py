"""Every registered importer: a strict import YAML schema, a validated recording from a sample
source, and the shared refusals (a missing source, an --out that holds data)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hullslam import HullSlamError
from hullslam.config.base import StrictModel
from hullslam.io import open_recording
from hullslam.io.importers import IMPORTERS, import_recording
from hullslam.io.rosbag_export import export_rosbag

RAW = Path(__file__).parent / "data" / "liboculus_m1200d" / "three_pings_8bit.raw"


def _rosbag(tmp: Path, tiny: Path) -> tuple[Path, dict]:
    return export_rosbag(tiny, tmp / "bag").path, {}


def _oculus(tmp: Path, tiny: Path) -> tuple[Path, dict]:
    return RAW, {"rate_hz": 10.0}


def _images(tmp: Path, tiny: Path) -> tuple[Path, dict]:
    src = tmp / "images"
    src.mkdir()
    rec = open_recording(tiny)
    rows = ["file,t"]
    for k in range(3):
        cv2.imwrite(str(src / f"{k}.png"), rec.frame(k))
        rows.append(f"{k}.png,{rec.frame_t[k]}")
    (src / "times.csv").write_text("\n".join(rows) + "\n")
    (src / "sonar.yaml").write_text((tiny / "sonar.yaml").read_text())
    return src, {}


SAMPLES = {"rosbag": _rosbag, "oculus": _oculus, "images": _images}


def test_every_importer_has_a_sample_here():
    assert set(SAMPLES) == set(IMPORTERS)


@pytest.mark.parametrize("kind", sorted(IMPORTERS))
def test_importer_contract(kind, tiny_recording, tmp_path):
    importer = IMPORTERS[kind]
    assert importer.name == kind
    assert issubclass(importer.config_model, StrictModel) and importer.description
    assert importer.config_model.model_config["extra"] == "forbid"
    assert "sonar" in importer.config_model.model_fields
    source, config = SAMPLES[kind](tmp_path, tiny_recording)
    (tmp_path / "import.yaml").write_text(yaml.safe_dump(config))
    summary = import_recording(kind, source, tmp_path / "rec", tmp_path / "import.yaml")
    rec = open_recording(tmp_path / "rec")
    assert summary.n_frames == len(rec) >= 3 and rec.frame_t[0] == 0.0
    assert np.all(np.diff(rec.frame_t) > 0)
    provenance = yaml.safe_load((tmp_path / "rec" / "import.yaml").read_text())
    assert provenance["kind"] == kind and list(provenance["notes"]) == list(summary.notes)
    with pytest.raises(HullSlamError, match="already exists and is not empty"):
        import_recording(kind, source, tmp_path / "rec", tmp_path / "import.yaml")
    with pytest.raises(HullSlamError, match="no such file or folder"):
        import_recording(kind, tmp_path / "nope", tmp_path / "rec2")
