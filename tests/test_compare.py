"""Several back-ends over one dataset (``backends:``) and ``hullslam compare``.

On the tiny mission of test_run.py: the dataset is read or simulated once, each front-end runs
once, and every back-end sees the identical constraint stream, so each run of a multi-back-end
experiment equals the same back-end run alone, bit for bit; compare's tables are the runs'
metrics.json values.
"""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from test_run import FAST_SONAR, RUN_FILES

import hullslam.pipeline as pipeline
import hullslam.pipeline.dataset as pipeline_dataset
import hullslam.pipeline.run as pipeline_run
from hullslam import HullSlamError
from hullslam.cli import main
from hullslam.config import load_config
from hullslam.config.base import validate
from hullslam.evaluation.compare import compare_runs, same_truth, unique_labels
from hullslam.pipeline import ExperimentConfig
from hullslam.trajectory import Trajectory, planar_quat, read_tum, write_tum

COMPARISON_FILES = ("comparison.md", "comparison.csv", "report.html", "plots/trajectories.png",
                    "plots/error_vs_distance.png")
# Sonar off: the back-ends are what is compared (test_run.py says why); two identical iSAM2s.
BACKENDS = [{"name": "isam2"}, {"name": "isam2", "label": "twin"},
            {"name": "odometry_only", "source": "wheels"}, {"name": "dead_reckoning"}]
LABELS = ["isam2", "twin", "odometry_only", "dead_reckoning"]


def cli(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args])


def metrics(run: Path) -> dict[str, float]:
    return {k: v["value"] for k, v in json.loads((run / "metrics.json").read_text()).items()}


@pytest.fixture(scope="module")
def world(tmp_path_factory, tiny_world) -> dict[str, Path]:
    root = tiny_world(tmp_path_factory.mktemp("compare"))
    return {"root": root, "scenario": root / "tiny.yaml"}


def write_experiment(world, name: str, **sections) -> Path:
    path = world["root"] / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "dataset": {"recording": "rec"}, **sections}))
    return path


@pytest.fixture(scope="module")
def multi(world) -> Path:
    out = world["root"] / "out_multi"
    path = write_experiment(world, "multi", sources={"sonar": False}, backends=BACKENDS)
    result = cli("run", str(path), "--out", str(out))
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith(f"wrote {out}: 4 back-ends on ")
    assert [line.split(":")[0] for line in lines[1:]] == [f"  runs/{x}" for x in LABELS]
    return out


def single(world, name: str, backend: dict) -> Path:
    """The same back-end run alone (the single form) on the same recording."""
    out = world["root"] / f"out_single_{name}"
    config = validate(ExperimentConfig, {"name": name, "dataset": {"recording": "rec"},
                                         "sources": {"sonar": False}, "backend": backend})
    pipeline.run_experiment(config, out, base_dir=world["root"])
    return out


def test_layout_runs_and_comparison(multi):
    for label in LABELS:
        for f in RUN_FILES:
            assert (multi / "runs" / label / f).is_file(), (label, f)
    for f in ("config.yaml", "run.json", *COMPARISON_FILES):
        assert (multi / f).is_file(), f
    # Top level: the comparison, not a run (a sweep reads RUN/runs/*/metrics.json).
    assert not (multi / "metrics.json").exists() and not (multi / "recording").exists()
    assert sorted(p.name for p in (multi / "runs").iterdir()) == sorted(LABELS)
    assert not list(multi.parent.glob(".*partial"))
    info = json.loads((multi / "run.json").read_text())
    assert info["runs"] == LABELS
    assert "dataset" in info["stage_timings_s"] and "isam2/backend" in info["stage_timings_s"]
    # The saved experiment loads again, in its multi form.
    saved = load_config(ExperimentConfig, multi / "config.yaml")
    assert [b.label for b in saved.backends] == LABELS


def test_identical_back_ends_give_identical_runs(multi):
    a, b = multi / "runs" / "isam2", multi / "runs" / "twin"
    assert (a / "trajectory_est.tum").read_text() == (b / "trajectory_est.tum").read_text()
    ma, mb = metrics(a), metrics(b)
    # Timings and the process's peak memory (which only grows from one back-end to the next)
    # are measurements of the machine, not results.
    def results(m):
        return {k: v for k, v in m.items() if "_ms_" not in k and k != "peak_memory_mb"}

    assert results(ma) == results(mb)


@pytest.mark.parametrize(("label", "backend"), [
    ("isam2", {"name": "isam2"}),
    ("odometry_only", {"name": "odometry_only", "source": "wheels"}),
    ("dead_reckoning", {"name": "dead_reckoning"}),
])
def test_each_back_end_equals_its_run_alone(world, multi, label, backend):
    """Same keyframes and constraints as alone: the trajectories agree bit for bit."""
    alone = single(world, label, backend)
    run = multi / "runs" / label
    assert (run / "trajectory_est.tum").read_text() == (alone / "trajectory_est.tum").read_text()
    assert (run / "trajectory_gt.tum").read_text() == (alone / "trajectory_gt.tum").read_text()
    assert json.loads((run / "run.json").read_text())["sources"] == \
        json.loads((alone / "run.json").read_text())["sources"]


def test_a_runs_config_reproduces_it_alone(world, multi):
    """runs/LABEL/config.yaml is that back-end's single-form experiment, with the sources it
    took switched on and the others off."""
    run = multi / "runs" / "odometry_only"
    config = load_config(ExperimentConfig, run / "config.yaml")
    assert not config.backends and config.backend.name == "odometry_only"
    assert (config.sources.wheels, config.sources.imu, config.sources.sonar) == (True, False,
                                                                                 False)
    again = world["root"] / "out_again"
    pipeline.run_experiment(config, again)
    assert (again / "trajectory_est.tum").read_text() == \
        (run / "trajectory_est.tum").read_text()


def test_the_best_value_of_a_row_is_marked(multi):
    """The wheel chain (odometry_only) has the lowest ATE (no slip on this mission): bold."""
    md = (multi / "comparison.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| ate_rmse_m |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2 + LABELS.index("odometry_only")].startswith("**")
    assert sum(c.startswith("**") for c in cells) == 1


def test_comparison_table_is_the_runs_metrics(multi, tmp_path):
    with (multi / "comparison.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["metric", "unit", *LABELS]
    per_run = {label: json.loads((multi / "runs" / label / "metrics.json").read_text())
               for label in LABELS}
    names = {r[0] for r in rows[1:]}
    assert names == set().union(*per_run.values())
    for name, unit, *cells in rows[1:]:
        for label, cell in zip(LABELS, cells, strict=True):
            m = per_run[label].get(name)
            if m is None or m["value"] is None:
                assert cell == ""
            else:
                assert float(cell) == m["value"] and unit == m["unit"]
    # `hullslam compare RUN/runs/*` writes the same table.
    out = tmp_path / "cmp"
    result = cli("compare", *(str(multi / "runs" / x) for x in LABELS), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {out}: 4 runs (isam2, twin, odometry_only, ")
    for f in COMPARISON_FILES:
        assert (out / f).is_file(), f
    assert (out / "comparison.csv").read_text() == (multi / "comparison.csv").read_text()
    assert "runs/isam2" in (multi / "report.html").read_text()


def test_scenario_simulated_once_and_front_ends_run_once(world, monkeypatch):
    """With sonar: one simulation into RUN/recording/, one sonar odometry, and every back-end
    on the sonar keyframes."""
    calls = {"simulate": 0}
    simulate, frontend = pipeline_dataset.simulate_recording, pipeline_run._frontend

    def counting_simulate(*args, **kwargs):
        calls["simulate"] += 1
        return simulate(*args, **kwargs)

    def counting_frontend(name, *args):
        calls[name] = calls.get(name, 0) + 1
        return frontend(name, *args)

    monkeypatch.setattr(pipeline_dataset, "simulate_recording", counting_simulate)
    monkeypatch.setattr(pipeline_run, "_frontend", counting_frontend)
    config = validate(ExperimentConfig, {
        "name": "sim", "dataset": {"scenario": "tiny.yaml"}, "frontend": FAST_SONAR,
        "sources": {"sonar": True},
        "backends": [{"name": "odometry_only", "source": "sonar"},
                     {"name": "odometry_only", "source": "wheels"}, {"name": "dead_reckoning"}]})
    out = world["root"] / "out_sim"
    summary = pipeline.run_experiment(config, out, base_dir=world["root"])
    assert calls == {"simulate": 1, "sonar": 1, "wheels": 1, "dead_reckoning": 1}
    assert (out / "recording" / "sonar.yaml").is_file()
    labels = ["odometry_only", "odometry_only_2", "dead_reckoning"]
    assert summary.splitlines()[1].startswith("  runs/odometry_only: odometry_only, ")
    stamps = [read_tum(out / "runs" / x / "trajectory_est.tum").t for x in labels]
    reg = np.genfromtxt(out / "runs" / "odometry_only" / "registrations.csv", delimiter=",",
                        names=True)
    np.testing.assert_array_equal(stamps[0], np.concatenate([[reg["t1"][0]], reg["t"]]))
    for t in stamps[1:]:
        np.testing.assert_array_equal(t, stamps[0])
    assert [(out / "runs" / x / "registrations.csv").is_file() for x in labels] == \
        [True, False, False]
    for x in labels:
        assert not (out / "runs" / x / "recording").exists()
        info = json.loads((out / "runs" / x / "run.json").read_text())
        assert info["recording"] == str((out / "recording").resolve())
    assert json.loads((out / "runs" / "odometry_only_2" / "run.json").read_text())[
        "sources"] == ["wheels"]


def test_different_ground_truths_are_noted(multi, tmp_path):
    """A copy of a run with its truth and estimate moved 1 m along: compared, with a warning;
    the two folders named isam2 become isam2 and isam2_2."""
    other = tmp_path / "elsewhere" / "isam2"
    shutil.copytree(multi / "runs" / "isam2", other)
    for name in ("trajectory_gt.tum", "trajectory_est.tum"):
        t = read_tum(other / name)
        write_tum(other / name, Trajectory(t.t, t.position + [1.0, 0.0, 0.0], t.quat))
    c = compare_runs([multi / "runs" / "isam2", multi / "runs" / "twin", other])
    assert c.labels == ("isam2", "twin", "isam2_2")
    assert c.truth_groups == ((0, 1), (2,))
    assert any("ground truths differ" in n for n in c.notes)
    out = tmp_path / "cmp"
    result = cli("compare", str(multi / "runs" / "isam2"), str(other), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "ground truths differ" in (out / "report.html").read_text()


def test_same_truth():
    t = np.linspace(0.0, 10.0, 101)
    yaw = 0.3 * t
    gt = Trajectory(t, np.column_stack([np.cos(yaw), np.sin(yaw), 0 * t]), planar_quat(yaw))
    sub = Trajectory(t[::4], gt.position[::4], gt.quat[::4])
    assert same_truth(gt, sub) and same_truth(sub, gt)
    moved = Trajectory(t, gt.position + [0.05, 0.0, 0.0], gt.quat)
    assert not same_truth(gt, moved)
    later = Trajectory(t + 8.0, gt.position, gt.quat)
    assert not same_truth(gt, later)  # overlap of 2 s out of 10


def test_unique_labels():
    assert unique_labels(["a", "b", "a", "a"]) == ["a", "b", "a_2", "a_3"]
    assert unique_labels(["a", "a", "a_2"]) == ["a", "a_3", "a_2"]


def test_backend_labels_default_to_names_made_unique(tmp_path):
    config = validate(ExperimentConfig, {
        "dataset": {"recording": "rec"},
        "backends": [{"name": "isam2"}, {"name": "isam2", "label": "isam2_2"},
                     {"name": "isam2"}, {"name": "dead_reckoning"}]})
    assert [b.label for b in config.backends] == ["isam2", "isam2_2", "isam2_3",
                                                  "dead_reckoning"]
    assert [(label, c.backend.name) for label, c in config.per_backend()] == [
        ("isam2", "isam2"), ("isam2_2", "isam2"), ("isam2_3", "isam2"),
        ("dead_reckoning", "dead_reckoning")]


@pytest.mark.parametrize(("sections", "overrides", "expected"), [
    ({"backends": [{"name": "isam2", "label": "a"}, {"name": "dead_reckoning", "label": "a"}]},
     (), "backends: label 'a' is given twice (entries 0 and 1)"),
    ({"backends": [{"name": "isam2", "relinearise": 1}]}, (),
     "backends.0.relinearise: unknown key"),
    ({"backends": [{"name": "isam2", "label": "a/b"}]}, (), "backends.0.label:"),
    ({"backends": [{"name": "isam2"}, {"name": "dead_reckoning",
                                       "keyframes": {"distance_m": 1.0}}]}, (),
     "entry 1 ('dead_reckoning'): keyframes differ from entry 0's"),
    ({"backends": [{"name": "isam2"}]}, ("--set", "backend.batch=true"),
     "--set backend.batch: the experiment runs several back-ends (backends:); choose one "
     "with --set backend.name=NAME"),
    ({"sources": {"sonar": True}, "backends": [{"name": "dead_reckoning"},
                                               {"name": "odometry_only"}]}, (),
     "sources.sonar: none of the back-ends uses it"),
    ({"backends": [{"name": "isam2"}, {"name": "odometry_only", "source": "imu"}]}, (),
     "backends.1.source: 'imu' is not an odometry source"),
])
def test_multi_back_end_errors_are_one_line_at_start_up(world, sections, overrides, expected):
    path = write_experiment(world, "bad", **sections)
    out = world["root"] / "out_bad"
    result = cli("run", str(path), "--out", str(out), *overrides)
    assert result.exit_code == 1
    assert expected in result.output
    assert result.output.count("\n") == 1 and result.output.startswith("error: ")
    assert not out.exists()


def test_check_experiment_validates_every_back_end_without_data():
    """What a sweep checks before running: each back-end's sources, no data read."""
    good = validate(ExperimentConfig, {"dataset": {"recording": "no/such/folder"},
                                       "sources": {"sonar": True},
                                       "backends": [{"name": "isam2"}, {"name": "dead_reckoning"}]})
    pipeline.check_experiment(good)
    bad = good.model_copy(update={"backends": good.backends[1:]})
    with pytest.raises(HullSlamError, match="sources.sonar: none of the back-ends uses it"):
        pipeline.check_experiment(bad)


def test_compare_errors_name_the_folder_and_file(multi, tmp_path):
    out = tmp_path / "cmp"
    broken = tmp_path / "broken"
    shutil.copytree(multi / "runs" / "isam2", broken)
    (broken / "trajectory_est.tum").unlink()
    bad_json = tmp_path / "bad_json"
    shutil.copytree(multi / "runs" / "isam2", bad_json)
    (bad_json / "metrics.json").write_text('{"ate_rmse_m": {"value": 1}}')
    for args, expected in [
        ((str(broken),), f"{broken}: not a run folder, trajectory_est.tum is missing"),
        ((str(multi),), f"{multi}: not a run folder, metrics.json is missing; it holds the "
                        f"runs of several back-ends: compare {multi / 'runs'}/*"),
        ((str(tmp_path / "nothing"),), "nothing: not a run folder (no such folder)"),
        ((str(bad_json),), "metrics.json: metric 'ate_rmse_m': expected"),
    ]:
        result = cli("compare", *args, "--out", str(out))
        assert result.exit_code == 1, args
        assert expected in result.output
        assert result.output.count("\n") == 1 and result.output.startswith("error: ")
        assert not out.exists()
    with pytest.raises(HullSlamError, match="at least one run folder"):
        compare_runs([])
