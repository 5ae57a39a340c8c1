"""The command line as a user meets it: simulate, show, config dump, one-line errors."""

import hashlib
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.io import open_recording

TINY = {
    "name": "tiny",
    "seed": 3,
    "world": {"bilge_keel": False, "objects": [
        {"id": "anode_t", "type": "anode", "s_m": 104.0, "g_m": 6.6, "length_m": 0.5,
         "width_m": 0.15, "height_m": 0.08}]},
    "sonar": {"n_beams": 64, "n_range_bins": 128},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                "length_m": 0.6, "speed_mps": 0.2},
}


@pytest.fixture
def tiny_yaml(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


def run(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args], catch_exceptions=False)


def digest(folder: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(path.relative_to(folder).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def test_simulate_then_show(tiny_yaml, tmp_path):
    result = run("simulate", str(tiny_yaml), "--out", str(tmp_path / "rec"))
    assert result.exit_code == 0, result.output
    rec = open_recording(tmp_path / "rec")
    assert len(rec) >= 30 and rec.frame(0).shape == (128, 64)
    assert rec.wheels is not None and rec.imu is not None and rec.depth is not None
    assert rec.objects and any(o.id == "anode_t" for o in rec.objects)
    assert (tmp_path / "rec" / "truth" / "visibility.csv").exists()
    result = run("show", str(tmp_path / "rec"), "--frame", "5", "--out", str(tmp_path / "f.png"))
    assert result.exit_code == 0, result.output
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_same_seed_same_recording_bit_for_bit(tiny_yaml, tmp_path):
    for name in ("a", "b"):
        assert run("simulate", str(tiny_yaml), "--out", str(tmp_path / name)).exit_code == 0
    assert run("simulate", str(tiny_yaml), "--out", str(tmp_path / "c"), "--seed", "4"
               ).exit_code == 0
    assert digest(tmp_path / "a") == digest(tmp_path / "b")
    assert digest(tmp_path / "a") != digest(tmp_path / "c")


def test_config_error_is_one_line_and_exit_1(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("sonar:\n  tilt_dg: 12\n")
    result = CliRunner().invoke(main, ["simulate", str(path), "--out", str(tmp_path / "rec")])
    assert result.exit_code == 1
    assert result.output.strip().count("\n") == 0
    assert "sonar.tilt_dg: unknown key" in result.output
    assert not (tmp_path / "rec").exists()


def test_existing_output_is_kept(tiny_yaml, tmp_path):
    out = tmp_path / "rec"
    out.mkdir()
    (out / "mine.txt").write_text("data")
    result = CliRunner().invoke(main, ["simulate", str(tiny_yaml), "--out", str(out)])
    assert result.exit_code == 1 and "already exists" in result.output
    assert (out / "mine.txt").read_text() == "data"


def test_show_on_a_foreign_recording(oculus_rec, tmp_path):
    result = run("show", str(oculus_rec), "--frame", "1", "--out", str(tmp_path / "o.png"))
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o.png").exists()


def test_show_bad_folder_exit_1(tmp_path):
    result = CliRunner().invoke(main, ["show", str(tmp_path / "nope"), "--out", "x.png"])
    assert result.exit_code == 1 and "not a recording folder" in result.output


def test_config_dump_sections():
    result = run("config", "dump", "sonar")
    assert result.exit_code == 0
    assert yaml.safe_load(result.output)["n_beams"] == 256
    assert run("config", "dump").exit_code == 0
