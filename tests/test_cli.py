"""The command line as a user meets it: simulate, show, config dump, one-line errors."""

import hashlib
import json
import os
import subprocess
import sys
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


def test_quiet_works_after_the_subcommand_too(tmp_path):
    result = CliRunner().invoke(main, ["config", "dump", "sonar.n_beams", "--quiet"])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(main, ["show", str(tmp_path / "nope"), "--out", "x.png",
                                       "--quiet"])
    assert result.exit_code == 1 and "not a recording folder" in result.output


def command_helps() -> dict[str, str]:
    """The --help text of the group and of every command, at click's default width (80)."""
    helps = {"hullslam": CliRunner().invoke(main, ["--help"]).output}
    for name, command in main.commands.items():
        helps[name] = CliRunner().invoke(main, [name, "--help"]).output
        for sub in getattr(command, "commands", {}):
            helps[f"{name} {sub}"] = CliRunner().invoke(main, [name, sub, "--help"]).output
    return helps


def test_help_reads_as_plain_text_with_whole_summaries():
    helps = command_helps()
    assert {"run", "sweep", "config dump"} <= set(helps)
    for name, text in helps.items():
        assert "``" not in text and ":class:" not in text, name  # no reST markup
        if "Commands:" in text:  # a group: each command's summary whole, not cut with "..."
            summaries = [line for line in text.split("Commands:")[1].splitlines() if line]
            assert summaries and all(line.endswith(".") and not line.endswith("...")
                                     for line in summaries), name
        else:
            assert "--quiet" in text, name


def test_config_dump_of_the_experiment_and_a_dotted_key():
    result = run("config", "dump", "experiment")
    assert result.exit_code == 0 and yaml.safe_load(result.output)["backend"]["name"] == "isam2"
    assert yaml.safe_load(run("config", "dump", "sonar.n_beams").output) == {"n_beams": 256}
    result = CliRunner().invoke(main, ["config", "dump", "sonar.foo"])
    assert result.exit_code == 1 and result.output.count("\n") == 1
    assert "scenario.sonar has no key 'foo' (its keys: fov_deg" in result.output


def test_register_takes_a_recordings_frames_as_polar(tiny_recording):
    frames = tiny_recording / "frames"
    polar = run("register", str(frames / "000010.png"), str(frames / "000012.png"), "--polar",
                "--sonar", str(tiny_recording / "sonar.yaml"), "--json")
    auto = CliRunner().invoke(
        main, ["register", str(frames / "000010.png"), str(frames / "000012.png"), "--json"])
    assert auto.exit_code == 0, auto.output
    assert auto.stderr.startswith(f"note: the images are frames of the recording "
                                  f"{tiny_recording}: registered as polar frames")
    a, b = json.loads(polar.stdout), json.loads(auto.stdout)
    assert "rotation_deg" in b
    assert {k: v for k, v in a.items() if k != "time_ms"} == \
        {k: v for k, v in b.items() if k != "time_ms"}


def test_an_unreadable_image_gives_our_error_alone(tmp_path):
    """OpenCV's own warning (printed by its C++ logger) stays out of the terminal."""
    script = "import sys; from hullslam.cli import main; sys.argv[0] = 'hullslam'; main()"
    done = subprocess.run([sys.executable, "-c", script, "register", str(tmp_path / "no.png"),
                           str(tmp_path / "no.png")], capture_output=True, text=True,
                          timeout=120, env={k: v for k, v in os.environ.items()
                                            if k != "OPENCV_LOG_LEVEL"})
    assert done.returncode == 1
    assert done.stderr == f"error: {tmp_path / 'no.png'}: not a readable image\n"


def test_set_backend_name_runs_one_back_end_of_a_multi_back_end_experiment(tiny_world,
                                                                           tmp_path):
    """`run --help`'s example, on an experiment of several back-ends with every source on."""
    root = tiny_world(tmp_path)
    path = root / "multi.yaml"
    path.write_text(yaml.safe_dump({
        "name": "multi", "dataset": {"recording": "rec"},
        "sources": {"sonar": True, "wheels": True, "imu": True},
        "backends": [{"name": "isam2"}, {"name": "dead_reckoning"}]}))
    result = run("run", str(path), "--out", str(tmp_path / "out"),
                 "--set", "backend.name=dead_reckoning")
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {tmp_path / 'out'}: dead_reckoning, ")
    saved = yaml.safe_load((tmp_path / "out" / "config.yaml").read_text())
    assert saved["backend"]["name"] == "dead_reckoning" and "backends" not in saved
