"""``hullslam pr``: loop-closure precision/recall from run folders, on a tiny run whose
loop_candidates.csv is replaced by candidates with known answers; the sources switched on in
``hullslam run`` write the file; they stay off unless asked for."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam import HullSlamError
from hullslam.cli import main
from hullslam.evaluation.loop_closure import pr_curve, read_candidates, run_folders
from hullslam.frontend.objects.stage import CANDIDATE_HEADER


def cli(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args], catch_exceptions=False)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, tiny_world) -> Path:
    """The tiny mission through iSAM2 with the objects and loop_closure sources on."""
    root = tiny_world(tmp_path_factory.mktemp("pr"))
    exp = {"name": "tiny_objects", "dataset": {"recording": "rec"},
           "frontend": {"sonar_odometry": {"width_px": 256}},
           "sources": {"sonar": True, "wheels": True, "objects": True, "loop_closure": True},
           "backend": {"name": "isam2"}}
    (root / "exp.yaml").write_text(yaml.safe_dump(exp))
    result = cli("run", str(root / "exp.yaml"), "--out", str(root / "run"))
    assert result.exit_code == 0, result.output
    return root / "run"


# Known candidates: 4 revisits scored 30 (true), 25 (false), 20 (true), 10 (false), the run
# accepted the first and the third; two object rows, one unlabelled.
ROWS = [
    ["1.0", "object", 3, 0, "obj_00001", "hole", "6", "0.5", "2", 1, 1, "", "1.5"],
    ["1.0", "object", 3, -1, "grating_1", "sea_chest_grating", "9", "1.2", "2", 1, "", "",
     "1.5"],
    ["1.0", "keyframe", 3, 0, "obj_00001", "", "6", "0.4", "30", 1, 1, "0.01", "100"],
    ["2.0", "keyframe", 4, 1, "obj_00002", "", "6", "0.4", "25", 0, 0, "0.8", "120"],
    ["3.0", "keyframe", 5, 0, "obj_00001", "", "6", "0.4", "20", 1, 1, "0.02", "80"],
    ["3.0", "keyframe", 5, 1, "obj_00003", "", "6", "9.0", "10", 0, 0, "1.1", "90"],
]


def with_candidates(run: Path, dest: Path, rows) -> Path:
    shutil.copytree(run, dest)
    with (dest / "loop_candidates.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CANDIDATE_HEADER)
        w.writerows(rows)
    return dest


def test_the_run_writes_loop_candidates_and_the_sources_are_opt_in(tiny_run):
    with (tiny_run / "loop_candidates.csv").open() as f:
        assert tuple(next(csv.reader(f))) == CANDIDATE_HEADER
    config = yaml.safe_load((tiny_run / "config.yaml").read_text())
    assert config["sources"]["objects"] and config["sources"]["loop_closure"]
    from hullslam.pipeline.config import ExperimentConfig
    from hullslam.pipeline.sources import requested_sources
    plain = ExperimentConfig.model_validate({"dataset": {"recording": "x"}})
    requested, _ = requested_sources(plain)
    assert requested["objects"] is False and requested["loop_closure"] is False
    assert requested["sonar"] is None  # the others stay automatic


def test_pr_curve_known_answer():
    score = np.array([30.0, 25.0, 20.0, 10.0])
    truth = np.array([1.0, 0.0, 1.0, 0.0])
    c = pr_curve(score, truth, np.array([True, False, True, False]))
    np.testing.assert_array_equal(c.threshold, [10, 20, 25, 30])
    np.testing.assert_allclose(c.precision, [0.5, 2 / 3, 0.5, 1.0])
    np.testing.assert_allclose(c.recall, [1.0, 1.0, 0.5, 0.5])
    assert (c.operating_precision, c.operating_recall, c.accepted_wrong) == (1.0, 1.0, 0)


def test_hullslam_pr_on_runs_and_below_a_folder(tiny_run, tmp_path):
    a = with_candidates(tiny_run, tmp_path / "runs" / "a", ROWS)
    with_candidates(tiny_run, tmp_path / "runs" / "b", ROWS[:4])
    result = cli("pr", str(tmp_path / "runs"), "--out", str(tmp_path / "pr"))
    assert result.exit_code == 0, result.output
    assert "2 runs, 3 accepted loop closures" in result.output
    with (tmp_path / "pr" / "pr.csv").open() as f:
        rows = list(csv.DictReader(f))
    a_kf = [r for r in rows if r["run"] == "a" and r["kind"] == "keyframe"]
    assert [float(r["threshold"]) for r in a_kf] == [10, 20, 25, 30]
    assert [float(r["precision"]) for r in a_kf] == pytest.approx([0.5, 2 / 3, 0.5, 1.0])
    with (tmp_path / "pr" / "summary.csv").open() as f:
        summary = {(r["run"], r["kind"]): r for r in csv.DictReader(f)}
    assert summary[("a", "keyframe")]["events"] == "3"  # keyframes 3, 4, 5
    # Keyframe 5's event: its association (none recorded: 0) plus both verifications.
    assert float(summary[("a", "keyframe")]["event max ms"]) == pytest.approx(170.0)
    assert summary[("a", "object")]["candidates labelled"] == "1"
    for name in ("report.html", "plots/pr_keyframe.png", "plots/pr_object.png",
                 "plots/event_times.png", "plots/closures_a.png"):
        assert (tmp_path / "pr" / name).is_file(), name
    assert run_folders([a]) == [a]
    # The true revisit at keyframe 5 is 0.02 m off: wrong under --max-error-m 0.01.
    strict = cli("pr", str(a), "--out", str(tmp_path / "pr_strict"), "--max-error-m", "0.01")
    assert strict.exit_code == 0, strict.output
    with (tmp_path / "pr_strict" / "pr.csv").open() as f:
        kf = [r for r in csv.DictReader(f) if r["kind"] == "keyframe"]
    assert [float(r["precision"]) for r in kf] == pytest.approx([0.25, 1 / 3, 0.5, 1.0])


def test_bad_candidates_are_named_by_file_row_and_column(tiny_run, tmp_path):
    bad = [list(r) for r in ROWS]
    bad[2][8] = "sharp"
    run = with_candidates(tiny_run, tmp_path / "bad", bad)
    with pytest.raises(HullSlamError, match=r"loop_candidates.csv: row 4, verifier_score"):
        read_candidates(run / "loop_candidates.csv")
    result = cli("pr", str(tmp_path / "nothing_here"), "--out", str(tmp_path / "o"))
    assert result.exit_code == 1 and "not a folder" in result.output
