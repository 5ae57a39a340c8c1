"""Oculus raw ping files: the real M1200d pings (bit for bit against their lossless decode), and
synthetic version-2 files with what real recordings do (16 bit, gain rows, a range change,
dropped pings, a truncated end)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hullslam import HullSlamError
from hullslam.io import open_recording
from hullslam.io.importers import import_recording
from hullslam.io.importers.oculus import HEADER, MAGIC, PING_V2, SIMPLE_PING_RESULT

OCULUS = Path(__file__).parent / "data" / "liboculus_m1200d"
RAW = OCULUS / "three_pings_8bit.raw"


def _config(tmp_path: Path, data: dict) -> Path:
    (tmp_path / "import.yaml").write_text(yaml.safe_dump(data))
    return tmp_path / "import.yaml"


def test_real_pings_are_imported_bit_for_bit(tmp_path):
    summary = import_recording("oculus", RAW, tmp_path / "rec",
                               _config(tmp_path, {"rate_hz": 5.0}))
    rec = open_recording(tmp_path / "rec")
    assert len(rec) == 3 and np.allclose(rec.frame_t, [0.0, 0.2, 0.4])
    for k in range(3):
        expected = cv2.imread(str(OCULUS / f"three_pings_8bit_ping{k}_polar.png"),
                              cv2.IMREAD_UNCHANGED)
        assert np.array_equal(rec.frame(k), expected)
    # The file's bearings run from -30 (port) to +30 deg (starboard +); ours are left +.
    file_bearings = np.loadtxt(OCULUS / "bearings_deg.csv", comments="#")
    assert np.allclose(np.rad2deg(rec.geometry.bearings_rad), -file_bearings)
    assert rec.geometry.range_min_m == 0.0
    assert rec.geometry.range_max_m == pytest.approx(702 * 0.0028421889710794315, abs=1e-6)
    assert any("mount not given" in n for n in summary.notes)


def test_version_1_pings_need_a_rate(tmp_path):
    with pytest.raises(HullSlamError, match="carry no clock with a documented unit: give rate_hz"):
        import_recording("oculus", RAW, tmp_path / "rec")
    assert not (tmp_path / "rec").exists()


def test_not_an_oculus_file(tmp_path):
    (tmp_path / "x.raw").write_bytes(b"\x00" * 64)
    with pytest.raises(HullSlamError, match="byte 0: not an Oculus message"):
        import_recording("oculus", tmp_path / "x.raw", tmp_path / "rec")


def _v2_message(ping_id: int, t_s: float, image: np.ndarray, range_res: float,
                gain_percent: float) -> bytes:
    """A SimplePingResult2 message with 16-bit samples and a 4-byte gain before each row."""
    n_ranges, n_beams = image.shape
    bearings = np.round(np.linspace(-6000, 6000, n_beams)).astype("<i2")  # starboard +
    image_offset = PING_V2.itemsize + bearings.nbytes
    gains = np.full((n_ranges, 1), 1.5, "<f4").view(np.uint8)
    rows = np.hstack([gains, image.astype("<u2").view(np.uint8)])
    size = image_offset + rows.nbytes
    fields = np.zeros(1, PING_V2)
    head = fields["fire"]["head"]
    head["oculus_id"], head["msg_id"], head["version"] = MAGIC, SIMPLE_PING_RESULT, 2
    head["payload_size"] = size - HEADER.itemsize
    fields["fire"]["flags"] = 0x01 | 0x02 | 0x04  # metres, 16 bit, gain sent
    fields["fire"]["range"] = range_res * n_ranges
    fields["fire"]["gain_percent"] = gain_percent
    for name, value in (("ping_id", ping_id), ("ping_start_time", 1000.0 + t_s),
                        ("data_size", 1), ("range_resolution", range_res),
                        ("n_ranges", n_ranges), ("n_beams", n_beams),
                        ("image_offset", image_offset), ("image_size", rows.nbytes),
                        ("message_size", size)):
        fields[name] = value
    return fields.tobytes() + bearings.tobytes() + rows.tobytes()


def _status_message() -> bytes:
    head = np.zeros(1, HEADER)
    head["oculus_id"], head["msg_id"], head["payload_size"] = MAGIC, 0x01, 8
    return head.tobytes() + bytes(8)


def test_version_2_file_with_what_real_recordings_do(tmp_path):
    rng = np.random.default_rng(7)
    images = [rng.integers(0, 60000, (40, 24)).astype(np.uint16) for _ in range(4)]
    data = (_v2_message(10, 0.0, images[0], 0.05, 40.0) + _status_message()
            + _v2_message(11, 0.1, images[1], 0.05, 40.0)
            + _v2_message(13, 0.3, images[2], 0.05, 60.0)  # ping 12 dropped, gain changed
            + _v2_message(14, 0.4, images[3], 0.10, 60.0))  # range doubled
    (tmp_path / "m.raw").write_bytes(data + _v2_message(15, 0.5, images[0], 0.1, 60.0)[:500])
    summary = import_recording("oculus", tmp_path / "m.raw", tmp_path / "rec")
    rec = open_recording(tmp_path / "rec")
    assert len(rec) == 4 and np.allclose(rec.frame_t, [0.0, 0.1, 0.3, 0.4])
    assert rec.frame(0).dtype == np.uint16
    assert np.array_equal(rec.frame(0), images[0])  # the gain bytes are not pixels
    assert rec.geometry.range_max_m == pytest.approx(39 * 0.05)
    # The range-doubled ping on the first grid: bin r of the first grid is bin r / 2 there.
    assert np.array_equal(rec.frame(3)[0:39:2], images[3][:20])
    notes = " | ".join(summary.notes)
    assert "1 ping(s) dropped" in notes and "truncated" in notes
    assert "changed at m.raw ping id 14" in notes and "gain changed 1 time(s)" in notes
    assert "sonar: 1 gap(s)" in notes


def test_a_range_change_can_be_refused(tmp_path):
    image = np.ones((40, 24), np.uint16)
    (tmp_path / "m.raw").write_bytes(_v2_message(1, 0.0, image, 0.05, 40.0)
                                     + _v2_message(2, 0.1, image, 0.1, 40.0))
    config = _config(tmp_path, {"sonar": {"on_geometry_change": "refuse"}})
    with pytest.raises(HullSlamError, match="ping id 2: the sonar's range or beam table changed "
                                            r"\(range 1.950 -> 3.900 m"):
        import_recording("oculus", tmp_path / "m.raw", tmp_path / "rec", config)
