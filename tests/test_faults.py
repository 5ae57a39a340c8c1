"""Faults during a mission: the run goes on and says what happened and when; a killed run
leaves nothing that looks finished, and the next one into the same folder starts clean."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hullslam import HullSlamError
from hullslam.config import load_config
from hullslam.frontend.faults import fault_summary, sensor_faults, sonar_blind
from hullslam.io.atomic import OWNER_FILE, AtomicFolder, partial_path, unfinished
from hullslam.io.csvio import read_table
from hullslam.io.recording import open_recording
from hullslam.pipeline import ExperimentConfig, run_experiment

# An 8 m lane at 0.25 m/s (about 37 s) with a 5 Hz, 128 x 256 sonar and the default wheel
# creep; the faulty copy adds the faults one after another: an encoder stuck, the sonar
# blind for 10 s, the IMU out for 5 s, the depth sensor stuck.
CLEAN = {
    "name": "faults", "seed": 4,
    "world": {"bilge_keel": False},
    "sonar": {"n_beams": 128, "n_range_bins": 256, "rate_hz": 5.0},
    "mission": {"type": "straight", "start": {"s_m": 100.0, "g_m": 6.0, "yaw_deg": 0.0},
                "length_m": 8.0, "speed_mps": 0.25},
}
FAULTS = {
    "encoder_failures": [{"sensor": "left", "mode": "stuck", "t_start_s": 3.0, "t_end_s": 8.0}],
    "sonar_blind": [{"t_start_s": 10.0, "t_end_s": 20.0}],
    "imu_dropouts": [{"t_start_s": 20.0, "t_end_s": 25.0}],
    "depth_stuck": [{"t_start_s": 26.0, "t_end_s": 32.0}],
}
EXPERIMENT = {
    "frontend": {"sonar_odometry": {"n_f": 2}},
    "sources": {"sonar": True, "wheels": True, "imu": True, "depth": True,
                "hull_surface": True},
    "backend": {"name": "isam2"},
}


SUMMARIES: dict[str, str] = {}  # run name -> what run_experiment returned


def _run(root: Path, name: str, scenario: dict) -> Path:
    (root / f"{name}.yaml").write_text(yaml.safe_dump(scenario))
    (root / f"exp_{name}.yaml").write_text(yaml.safe_dump(
        {"name": name, "dataset": {"scenario": f"{name}.yaml"}, **EXPERIMENT}))
    config = load_config(ExperimentConfig, root / f"exp_{name}.yaml")
    SUMMARIES[name] = run_experiment(config, root / name, base_dir=root)
    return root / name


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("faults")
    return (_run(root, "clean", CLEAN),
            _run(root, "faulty", dict(CLEAN, events=FAULTS)))


def metric(run: Path, name: str) -> float:
    return json.loads((run / "metrics.json").read_text())[name]["value"]


def test_sonar_fusion_with_creep_is_accurate(runs):
    # The clean 8 m lane, sonar odometry and wheels with the default 6 +- 1 % creep, IMU,
    # depth and hull: measured ATE 3.4 cm RMSE (2.8 cm with the wheel scale's former random
    # walk), the wheel scale estimated at 6.6 %, near the creep.
    clean, _ = runs
    assert metric(clean, "ate_rmse_m") < 0.05
    assert metric(clean, "ebu_final_pct") < 1.5
    assert 3.0 < metric(clean, "wheel_scale_est_final_pct") < 10.0


def test_a_run_goes_on_through_the_faults_within_twice_the_clean_error(runs):
    # measured: 5.9 cm against the clean 3.4 cm
    clean, faulty = runs
    assert metric(faulty, "n_keyframes") == metric(clean, "n_keyframes")
    assert metric(faulty, "ate_rmse_m") <= 2.0 * metric(clean, "ate_rmse_m")


def faults_of(run: Path) -> list:
    """The stream faults of a run's recording and the sonar's from its registrations.csv."""
    reg = read_table(run / "registrations.csv", ("t1", "t", "accepted"))
    with open(run / "registrations.csv") as f:
        reason = [row["reason"] for row in csv.DictReader(f)]
    return (sensor_faults(open_recording(run / "recording"))
            + sonar_blind(reg["t1"], reg["t"], reg["accepted"] > 0, reason))


def test_the_faults_are_found_with_their_times(runs):
    _, faulty = runs
    found = {(f.stream, f.kind): f for f in faults_of(faulty)}
    assert set(found) == {("wheels.csv: left encoder", "stuck"), ("sonar", "blind"),
                          ("imu.csv", "gap"), ("depth.csv", "stuck")}
    # Each within a sample interval (wheels 20 Hz, IMU 100 Hz, depth 10 Hz) or a pair (2
    # frames at 5 Hz) of the simulated window: a stuck reading starts at the last good sample
    # it repeats, a gap at the last sample before it.
    for key, t0, t1, tol in ((("wheels.csv: left encoder", "stuck"), 3.0, 8.0, 0.051),
                             (("sonar", "blind"), 10.0, 20.0, 0.41),
                             (("imu.csv", "gap"), 20.0, 25.0, 0.011),
                             (("depth.csv", "stuck"), 26.0, 32.0, 0.11)):
        assert found[key].t_start_s == pytest.approx(t0, abs=tol), key
        assert found[key].t_end_s == pytest.approx(t1, abs=tol), key
    blind = str(found[("sonar", "blind")])
    assert blind.startswith("sonar: every registration rejected from 9.") and "psr" in blind
    summary = fault_summary(sorted(found.values(), key=lambda f: f.t_start_s))
    assert summary.startswith("4 sensor faults (wheels.csv: left encoder stuck 3.0-8.0 s; ")
    assert "imu.csv gap 20.0-25.0 s" in summary and fault_summary([]) == ""


def test_the_run_says_what_failed_and_when(runs):
    """run.json's sensor_faults and the summary line: the same faults, in time order."""
    _, faulty = runs
    expect = sorted(faults_of(faulty), key=lambda f: (f.t_start_s, f.stream))
    assert json.loads((faulty / "run.json").read_text())["sensor_faults"] == [
        str(f) for f in expect]
    assert SUMMARIES["faulty"].endswith("; " + fault_summary(expect))
    report = (faulty / "report.html").read_text()
    assert "sensor fault: depth.csv: repeats one reading from 2" in report


def test_a_clean_recording_has_no_faults(runs):
    clean, _ = runs
    assert faults_of(clean) == []
    assert json.loads((clean / "run.json").read_text())["sensor_faults"] == []
    assert "sensor fault" not in SUMMARIES["clean"]


# --- killed runs ---------------------------------------------------------------------------
def test_a_killed_run_leaves_nothing_finished_and_the_next_starts_clean(tiny_world, tmp_path):
    root = tiny_world(tmp_path)
    (root / "exp.yaml").write_text(yaml.safe_dump(  # no sonar: quick
        {"name": "killed", "dataset": {"recording": "rec"}, "backend": {"name": "isam2"},
         "sources": {"sonar": False, "wheels": True, "imu": True}}))
    out = root / "run"
    command = [str(Path(sys.executable).parent / "hullslam"), "--quiet", "run",
               str(root / "exp.yaml"), "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    partial = partial_path(out)
    deadline = time.monotonic() + 60.0
    while not (partial / OWNER_FILE).exists() and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists() and partial.is_dir()
    note = unfinished(out)
    assert note is not None and f"pid {proc.pid}" in note
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "did not finish" in done.stderr and f"pid {proc.pid}" in done.stderr
    assert (out / "metrics.json").exists() and not partial.exists()
    assert "did not finish" in json.loads((out / "run.json").read_text())["recovered"]


def test_a_folder_still_being_written_is_not_touched(tmp_path):
    out = tmp_path / "run"
    partial = partial_path(out)
    partial.mkdir()
    (partial / "half.csv").write_text("t\n1\n")
    (partial / OWNER_FILE).write_text(json.dumps(
        {"pid": os.getppid(), "host": os.uname().nodename, "started": "now"}))
    with pytest.raises(HullSlamError, match="another hullslam process"):
        AtomicFolder(out)
    assert (partial / "half.csv").exists()
    finished = AtomicFolder(tmp_path / "other")
    assert finished.recovered is None
    finished.path("a.txt").write_text("a")
    assert finished.commit() == tmp_path / "other"
    assert sorted(p.name for p in (tmp_path / "other").iterdir()) == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")] == [partial.name]
