"""What the comparison's tables and report.html tell a reader, on run folders made by hand:
links to each run's report, metric definitions, no rows that say nothing, no "best" where it
means nothing, the dataset and its seed, the true value beside an estimated sensor error, and
the errors magnified on the map."""

import csv
import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.config.schema import HullConfig
from hullslam.evaluation.compare import compare_runs, shared_map, table_rows
from hullslam.evaluation.metrics import Metric, write_metrics
from hullslam.hull.objects import HullObject
from hullslam.io.csvio import write_table
from hullslam.io.objects import write_objects_yaml
from hullslam.io.recording import HullFile
from hullslam.trajectory import Trajectory, planar_quat, write_tum
from hullslam.viz.compare import compare_to_folder, magnification

N = 50


class Links(HTMLParser):
    """Every <a href> of a page and, per table cell, its text."""

    def __init__(self, text: str):
        super().__init__()
        self.links: dict[str, str] = {}  # text -> href
        self.cells: list[str] = []
        self._href: str | None = None
        self._cell = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        if tag == "a":
            self._href = dict(attrs)["href"]
        elif tag == "td":
            self.cells.append("")
            self._cell = True

    def handle_endtag(self, tag):
        self._href = None if tag == "a" else self._href
        self._cell = False if tag == "td" else self._cell

    def handle_data(self, data):
        if self._href is not None:
            self.links[data] = self._href
        if self._cell:
            self.cells[-1] += data


def truth(shift_m: float = 0.0) -> Trajectory:
    x = np.linspace(0.0, 5.0, N)
    return Trajectory(np.arange(N) * 0.5, np.column_stack([100.0 + x + shift_m,
                                                           np.full(N, 6.0), np.zeros(N)]),
                      planar_quat(np.zeros(N)))


def make_run(folder: Path, metrics: dict[str, float | None], *, drift_m: float = 0.01,
             z_m: float = 0.0, gt: Trajectory | None = None, seed: int | None = 1,
             recording: Path | None = None, scenario: str = "quickstart.yaml") -> Path:
    """A run folder: config.yaml, run.json, metrics.json, the trajectories, a report.html."""
    gt = truth() if gt is None else gt
    folder.mkdir(parents=True)
    est = Trajectory(gt.t, gt.position + np.column_stack([
        np.zeros(N), np.linspace(0.0, drift_m, N), np.full(N, z_m)]), gt.quat)
    write_tum(folder / "trajectory_est.tum", est)
    write_tum(folder / "trajectory_gt.tum", gt)
    (folder / "config.yaml").write_text(yaml.safe_dump(
        {"name": folder.name, "seed": None, "dataset": {"scenario": f"/data/{scenario}"},
         "backend": {"name": folder.name}}))
    (folder / "run.json").write_text(json.dumps(
        {"seed": seed, "recording": None if recording is None else str(recording)}))
    write_metrics(folder / "metrics.json", {k: Metric(v, "%" if k.endswith("_pct") else "m")
                                            for k, v in metrics.items()})
    (folder / "report.html").write_text("<html></html>")
    return folder


def simulated_recording(folder: Path) -> Path:
    """A recording's hull.yaml, objects.yaml and the simulator's truth of its sensor errors."""
    (folder / "truth").mkdir(parents=True)
    (folder / "hull.yaml").write_text(yaml.safe_dump(
        HullFile(hull=HullConfig()).model_dump(mode="json")))
    write_objects_yaml(folder / "objects.yaml",
                       [HullObject("anode_1", "anode", 103.0, 6.5, 0.5, 0.15, 0.08)])
    (folder / "truth" / "sensor_errors.yaml").write_text("depth_offset_m: -0.125\n")
    t = np.arange(0.0, 30.0, 0.1)
    write_table(folder / "truth" / "wheel_creep.csv",  # the three wheels' mean is 5 + t / 10 %
                {"t": t, "front_pct": 5.0 + t / 10, "left_pct": 4.0 + t / 10,
                 "right_pct": 6.0 + t / 10})
    return folder


COMMON = {"ate_rmse_m": 0.02, "ebu_midway_pct": 0.6, "ebu_at_2.5m_pct": 0.6,
          "heading_ebu_pct": None, "hull_height_max_m": 0.0}


@pytest.fixture
def two_runs(tmp_path) -> tuple[Path, Path, Path]:
    rec = simulated_recording(tmp_path / "rec")
    fused = make_run(tmp_path / "runs" / "isam2", {**COMMON, "hull_height_max_m": 0.003,
                                                   "depth_offset_est_m": -0.12,
                                                   "wheel_scale_est_final_pct": 7.0,
                                                   "wheel_scale_est_mean_pct": 6.0},
                     z_m=0.003, recording=rec)
    planar = make_run(tmp_path / "runs" / "wheels_only", {**COMMON, "ate_rmse_m": 0.2},
                      drift_m=0.3, recording=rec)
    return fused, planar, rec


def test_the_report_links_each_runs_report_and_names_dataset_and_seed(two_runs, tmp_path):
    fused, planar, _ = two_runs
    out = tmp_path / "cmp"
    compare_to_folder([fused, planar], out)
    page = Links((out / "report.html").read_text())
    assert page.links["isam2"] == "../runs/isam2/report.html"
    assert page.links["wheels_only"] == "../runs/wheels_only/report.html"
    assert page.links["quickstart.yaml"].endswith("/data/quickstart.yaml")
    row = page.cells.index("isam2")
    assert page.cells[row:row + 5] == ["isam2", "../runs/isam2", "isam2", "quickstart.yaml",
                                       "1"]
    md = (out / "comparison.md").read_text()
    assert "| [isam2](../runs/isam2/report.html) | ../runs/isam2 | isam2 | " \
           "[quickstart.yaml](" in md


def test_every_metric_shown_is_defined(two_runs, tmp_path):
    out = tmp_path / "cmp"
    compare_to_folder(two_runs[:2], out)
    page = Links((out / "report.html").read_text())

    def definition(name: str) -> str:  # the definitions table comes last
        return page.cells[len(page.cells) - 1 - page.cells[::-1].index(name) + 2]

    assert "(1 + s) x the true motion" in definition("wheel_scale_est_final_pct")
    assert "100 s" not in definition("wheel_scale_est_mean_pct")
    shown, _ = table_rows(compare_runs(two_runs[:2]))
    for name in (n for t in shown for n in t.names):
        assert definition(name) not in ("", "-"), name


def test_rows_without_any_value_are_hidden_and_equal_rows_share_one(two_runs, tmp_path):
    out = tmp_path / "cmp"
    compare_to_folder(two_runs[:2], out)
    md = (out / "comparison.md").read_text()
    assert "| heading_ebu_pct |" not in md.split("| metric | unit | definition |")[0]
    assert "not defined for any run, so not shown: heading_ebu_pct" in md
    assert "| ebu_midway_pct = ebu_at_2.5m_pct | % | **0.6** | **0.6** |" in md
    # comparison.csv keeps every metric of every run.
    with (out / "comparison.csv").open() as f:
        names = [row[0] for row in csv.reader(f)][1:]
    assert {"heading_ebu_pct", "ebu_midway_pct", "ebu_at_2.5m_pct"} <= set(names)


def test_a_planar_run_is_not_ranked_on_the_height_it_does_not_estimate(two_runs):
    c = compare_runs(two_runs[:2])
    row = next(r for r in c.rows if r.name == "hull_height_max_m")
    assert row.unranked == (1,) and row.best == ()  # one ranked value: nothing to compare
    ate = next(r for r in c.rows if r.name == "ate_rmse_m")
    assert ate.best == (0,) and ate.unranked == ()


def test_no_run_is_best_when_the_ground_truths_differ(tmp_path):
    a = make_run(tmp_path / "a", COMMON)
    b = make_run(tmp_path / "b", {**COMMON, "ate_rmse_m": 0.5}, gt=truth(shift_m=1.0), seed=2)
    c = compare_runs([a, b])
    assert c.truth_groups == ((0,), (1,))
    assert all(r.best == () for r in c.rows)
    assert any("no run is marked best" in n for n in c.notes)
    same = compare_runs([a, make_run(tmp_path / "c", {**COMMON, "ate_rmse_m": 0.5})])
    assert next(r for r in same.rows if r.name == "ate_rmse_m").best == (0,)


def test_estimated_sensor_errors_show_their_true_value(two_runs, tmp_path):
    fused, planar, _ = two_runs
    c = compare_runs([fused, planar])
    truth_of = {r.name: r.truth for r in c.rows if r.truth}
    assert truth_of["depth_offset_est_m"] == (-0.125, None)
    # The keyframes run 0 .. 24.5 s: the wheels' mean creep is 5 + t / 10 % there.
    assert truth_of["wheel_scale_est_final_pct"][0] == pytest.approx(5.0 + 2.45)
    assert truth_of["wheel_scale_est_mean_pct"][0] == pytest.approx(5.0 + 1.225)
    out = tmp_path / "cmp"
    compare_to_folder([fused, planar], out)
    assert "| depth_offset_est_m | m | -0.12 (true -0.125) |  |" in \
        (out / "comparison.md").read_text()


def test_the_map_is_the_recordings_hull_chart_with_its_objects(two_runs, tmp_path):
    hull, objects = shared_map(compare_runs(two_runs[:2]))
    assert hull is not None and [o.id for o in objects] == ["anode_1"]
    other = make_run(tmp_path / "other", COMMON, recording=tmp_path / "elsewhere")
    assert shared_map(compare_runs([two_runs[0], other])) == (None, ())


@pytest.mark.parametrize("error_m, extent_m, k", [
    (0.02, 5.0, 20.0),   # 0.15 * 5 / 0.02 = 37.5 -> 20
    (0.35, 5.0, 2.0),    # 2.1 -> 2
    (0.002, 5.0, 200.0),  # 375 -> 200
    (1.0, 5.0, 1.0),     # errors already visible: not shrunk
    (0.0, 5.0, 1.0),
])
def test_magnification(error_m, extent_m, k):
    assert magnification(error_m, extent_m) == k


def test_compare_counts_in_words(tmp_path):
    run = make_run(tmp_path / "only", {"ate_rmse_m": 0.02})
    result = CliRunner().invoke(main, ["compare", str(run), "--out", str(tmp_path / "cmp")])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {tmp_path / 'cmp'}: 1 run (only), 1 metric\n")
