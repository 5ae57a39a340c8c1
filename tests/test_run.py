"""``hullslam run`` end to end on a tiny simulated mission: the run folder contract, bounded
errors per back-end, and one-line start-up errors.

The mission (conftest.TINY_SCENARIO): 1.5 m straight along the port flat side at 6 m depth,
0.2 m/s, a 128 x 256 sonar, no wheel creep (the bounds are on the fusion against the encoder
noise model). Measured on it
(seed 3, 2026-12-13): iSAM2 without sonar ATE 4.2 mm RMSE / 6.6 mm max, depth error 4.2 mm
(the depth offset is estimated from the known start pose); odometry_only(wheels) 0.3 mm;
dead_reckoning 16 mm RMSE / 27 mm max (min of the three wheel speeds: the inner wheels read
low); iSAM2 with the sonar odometry of these tiny images 15 mm RMSE, every pair accepted. The
sonar-enabled run is checked for the contract, not for accuracy: these images are far smaller
than the real sonar's, and the accuracy bounds are on back-end runs with sonar off.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.io import open_recording
from hullslam.pipeline import plate_to_ship, ship_to_plate
from hullslam.trajectory import read_tum

FAST_SONAR = {"sonar_odometry": {"width_px": 256}}  # the tiny fan needs no 1024 px grid
RUN_FILES = ("config.yaml", "run.json", "trajectory_est.tum", "trajectory_gt.tum",
             "metrics.json", "report.html", "plots/trajectory.png", "plots/error.png")


def cli(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args], catch_exceptions=False)


@pytest.fixture(scope="module")
def world(tmp_path_factory, tiny_world) -> dict[str, Path]:
    """A folder with the tiny scenario YAML and its recording (conftest.py)."""
    root = tiny_world(tmp_path_factory.mktemp("run"))
    return {"root": root, "scenario": root / "tiny.yaml", "recording": root / "rec"}


def experiment(world, name: str, **sections) -> Path:
    """An experiment YAML next to the recording, with a relative dataset path."""
    data = {"name": name, "dataset": {"recording": "rec"}, **sections}
    path = world["root"] / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def metrics(run: Path) -> dict[str, float]:
    return {k: v["value"] for k, v in json.loads((run / "metrics.json").read_text()).items()}


def run_ok(world, name: str, *extra: str, **sections) -> Path:
    out = world["root"] / f"out_{name}"
    result = cli("run", str(experiment(world, name, **sections)), "--out", str(out), *extra)
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {out}: ")
    for f in RUN_FILES:
        assert (out / f).is_file(), f
    return out


def test_isam2_with_sonar_from_a_scenario_keeps_the_run_folder_contract(world):
    """The scenario, with the dataset's overrides, is simulated into RUN/recording/; keyframes
    sit at the sonar pair times."""
    path = world["root"] / "isam2_scenario.yaml"
    path.write_text(yaml.safe_dump({"name": "isam2_scenario",
                                    "dataset": {"scenario": "tiny.yaml",
                                                "overrides": ["sonar.rate_hz=5.0"]},
                                    "frontend": FAST_SONAR}))
    out = world["root"] / "out_isam2_scenario"
    result = cli("run", str(path), "--out", str(out))
    assert result.exit_code == 0, result.output
    for f in (*RUN_FILES, "registrations.csv", "recording/sonar.yaml"):
        assert (out / f).is_file(), f
    rec = open_recording(out / "recording")
    assert rec.rate_hz == 5.0
    np.testing.assert_allclose(np.diff(rec.frame_t), 0.2, atol=1e-6)
    reg = np.genfromtxt(out / "registrations.csv", delimiter=",", names=True)
    est, gt = read_tum(out / "trajectory_est.tum"), read_tum(out / "trajectory_gt.tum")
    np.testing.assert_allclose(est.t, np.concatenate([[reg["t1"][0]], reg["t"]]))
    np.testing.assert_allclose(gt.t, est.t)
    assert len(reg) == (len(rec) - 1) // 3  # n_f = 3
    info = json.loads((out / "run.json").read_text())
    assert info["seed"] == 3 and "frontend_sonar" in info["stage_timings_s"]
    assert info["sources"] == ["sonar", "wheels", "imu", "depth", "hull_surface"]
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert Path(saved["dataset"]["scenario"]) == world["scenario"].resolve()
    m = metrics(out)
    assert m["n_keyframes"] == len(est) and m["backend_warnings"] == 0
    assert all(m[k] is not None for k in ("ate_rmse_m", "backend_update_ms_p95"))


@pytest.fixture(scope="module")
def isam2_run(world) -> Path:
    """iSAM2 on wheels, IMU, depth and hull priors (sonar off: this is about the back-end)."""
    return run_ok(world, "isam2", "--set", "sources.sonar=false")


def test_isam2_fuses_wheels_imu_depth_and_hull(isam2_run):
    out = isam2_run
    m = metrics(out)
    # Measured 4.2 mm RMSE, 6.6 mm max: bounds at 1 % of the distance (15 mm) and, for depth,
    # at the depth sensor's white-noise 1 sigma (30 mm).
    assert m["ate_rmse_m"] < 0.015 and m["ate_max_m"] < 0.02
    assert m["depth_error_max_m"] < 0.03
    assert m["hull_height_max_m"] < 0.01  # the hull-surface prior, sigma 5 mm
    assert m["heading_error_max_deg"] < 0.5
    assert m["backend_warnings"] == 0
    assert not (out / "registrations.csv").exists()


def test_dead_reckoning_drifts_more_than_isam2(world, isam2_run):
    out = run_ok(world, "dead_reckoning", backend={"name": "dead_reckoning"})
    m = metrics(out)
    # Measured 16 mm RMSE, 27 mm max, 1.8 % error build-up (the min of the three speeds).
    assert m["ate_max_m"] < 0.06 and m["ebu_final_pct"] < 4.0
    assert m["ate_rmse_m"] > 2.0 * metrics(isam2_run)["ate_rmse_m"]
    assert json.loads((out / "run.json").read_text())["sources"] == ["dead_reckoning"]


def test_odometry_only_chains_the_wheels(world):
    out = run_ok(world, "odometry_only", sources={"sonar": False},
                 backend={"name": "odometry_only", "source": "wheels"})
    m = metrics(out)
    assert m["ate_max_m"] < 0.01  # measured 0.3 mm: no slip on this mission
    assert m["backend_warnings"] == 0


def test_plate_and_ship_frames_round_trip(world):
    rec = open_recording(world["recording"])
    gt = rec.groundtruth
    back = ship_to_plate(rec.hull, rec.hull_model, gt.t, plate_to_ship(rec.hull, rec.hull_model,
                                                                        gt))
    np.testing.assert_allclose(back.position, gt.position, atol=1e-9)
    np.testing.assert_allclose(back.yaw, gt.yaw, atol=1e-9)


@pytest.mark.parametrize(("sections", "expected"), [
    ({"dataset": {"recording": "rec", "scenario": "tiny.yaml"}}, "dataset: give exactly one"),
    ({"dataset": {"recording": "rec", "overrides": ["sonar.rate_hz=5"]}},
     "dataset: overrides change a scenario"),
    ({"dataset": {"recording": "rec"}, "backend": {"name": "isam2", "relinearise": 1}},
     "relinearise: unknown key"),  # base.py says backend.isam2.relinearise (the tag)
    ({"dataset": {"recording": "rec"}, "sources": {"sonar": True},
      "backend": {"name": "dead_reckoning"}},
     "sources.sonar: the 'dead_reckoning' back-end does not use it"),
    ({"dataset": {"recording": "rec"}, "sources": {"depth": True},
      "backend": {"name": "odometry_only", "source": "wheels"}},
     "sources.depth: the 'odometry_only' back-end does not use it"),
])
def test_config_errors_are_one_line_at_start_up(world, sections, expected):
    path = world["root"] / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", **sections}))
    out = world["root"] / "out_bad"
    result = CliRunner().invoke(main, ["--quiet", "run", str(path), "--out", str(out)])
    assert result.exit_code == 1
    assert expected in result.output
    assert result.output.count("\n") == 1 and result.output.startswith("error: ")
    assert not out.exists()
