"""A folder of polar images + times.csv + sonar.yaml."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hullslam import HullSlamError
from hullslam.io import open_recording
from hullslam.io.importers import import_recording

BEARINGS = [25.0, 20.0, 12.0, 5.0, 0.0, -5.0, -12.0, -20.0, -25.0]  # not uniform
SONAR = {"fov_deg": 50.0, "n_beams": 9, "range_min_m": 0.3, "range_max_m": 6.0,
         "n_range_bins": 20, "tilt_deg": 12.0, "elevation_width_deg": 20.0, "height_m": 0.3,
         "mount_x_m": 1.0, "mount_y_m": 0.0, "bearings_deg": BEARINGS, "rate_hz": 4.0}


def _folder(root: Path, images: list[np.ndarray], times: list[float]) -> Path:
    root.mkdir()
    (root / "sonar.yaml").write_text(yaml.safe_dump(SONAR))
    rows = ["file,t"]
    for k, (image, t) in enumerate(zip(images, times, strict=True)):
        cv2.imwrite(str(root / f"ping_{k}.png"), image)
        rows.append(f"ping_{k}.png,{t}")
    (root / "times.csv").write_text("\n".join(rows) + "\n")
    return root


def test_images_keep_their_bits_and_the_bearing_table(tmp_path):
    rng = np.random.default_rng(2)
    images = [rng.integers(0, 65535, (20, 9)).astype(np.uint16) for _ in range(3)]
    source = _folder(tmp_path / "src", images, [100.0, 100.25, 100.5])
    import_recording("images", source, tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    assert np.allclose(rec.frame_t, [0.0, 0.25, 0.5]) and rec.rate_hz == 4.0
    assert np.array_equal(rec.frame(1), images[1])
    assert np.allclose(np.rad2deg(rec.geometry.bearings_rad), BEARINGS)
    assert rec.geometry.tilt_deg == 12.0


def test_other_layouts_become_the_contract_one(tmp_path):
    image = np.zeros((20, 9), np.uint8)
    image[2, 1] = 255  # near range, second beam from the left
    stored = image[::-1, ::-1].T  # rows are beams (right to left), columns far range first
    source = _folder(tmp_path / "src", [stored, stored], [0.0, 0.1])
    (source / "import.yaml").write_text(yaml.safe_dump(
        {"transpose": True, "flip_range": True, "sonar": {"mirror": True}}))
    import_recording("images", source, tmp_path / "rec", source / "import.yaml")
    rec = open_recording(tmp_path / "rec")
    assert np.array_equal(rec.frame(0), image)
    # The mirrored table: the robot's bearings are the geometry YAML's.
    assert np.allclose(np.rad2deg(rec.geometry.bearings_rad), BEARINGS)


def test_errors_name_the_file_and_row(tmp_path):
    image = np.zeros((20, 9), np.uint8)
    source = _folder(tmp_path / "src", [image, image], [0.0, 0.1])
    (source / "ping_1.png").unlink()
    with pytest.raises(HullSlamError, match="ping_1.png: missing or not a readable image"):
        import_recording("images", source, tmp_path / "rec")
    (source / "times.csv").write_text("file,t\nping_0.png,zero\n")
    with pytest.raises(HullSlamError, match=r"times.csv: row 2, column t: 'zero' is not a number"):
        import_recording("images", source, tmp_path / "rec")
    colour = np.zeros((20, 9, 3), np.uint8)
    colour[..., 2] = 9
    cv2.imwrite(str(source / "ping_0.png"), colour)
    (source / "times.csv").write_text("file,t\nping_0.png,0\n")
    with pytest.raises(HullSlamError, match="a colour image"):
        import_recording("images", source, tmp_path / "rec")
    cv2.imwrite(str(source / "ping_0.png"), np.zeros((21, 9), np.uint8))
    with pytest.raises(HullSlamError, match="image is 21 x 9, its header says 20 ranges x 9"):
        import_recording("images", source, tmp_path / "rec")
    assert not (tmp_path / "rec").exists()
