"""``hullslam sweep`` on a real Dask cluster (worker processes on loopback): cells, the aggregate
table against the cells' own metrics, resuming after an interruption, failing cells, start-up
errors and refusing a changed sweep.

The cells are tiny: the 1.5 m straight of conftest.TINY_SCENARIO with a 128 x 256 sonar and sonar
odometry off, each a few seconds; the cluster's workers are shared across tests where the test
is not about the embedded cluster.
"""

import csv
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hullslam import HullSlamError
from hullslam.cli import main
from hullslam.evaluation.metrics import Metric, read_metrics, write_metrics
from hullslam.sweep import cell_id, load_sweep, run_sweep, worst_of, write_aggregate

NO_SONAR = {"sonar": False}
# Cheapest back-end: chains the wheel odometry between keyframes.
WHEELS_ONLY = {"name": "odometry_only", "source": "wheels"}


def cli(*args: str):
    return CliRunner().invoke(main, ["--quiet", *args], catch_exceptions=False)


@pytest.fixture(scope="module")
def world(tmp_path_factory, tiny_world) -> Path:
    """A folder with the tiny scenario YAML and its recording (conftest.py)."""
    return tiny_world(tmp_path_factory.mktemp("sweep"))


@pytest.fixture(scope="module")
def cluster():
    """A one-worker LocalCluster on loopback, used through its address (``--scheduler``)."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as c, Client(c, set_as_default=False) as client:
        yield c.scheduler_address, set(client.run(os.getpid).values())


def write(folder: Path, name: str, data: dict) -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def sweep_file(folder: Path, base: dict, **sweep) -> Path:
    """base.yaml (the experiment) and sweep.yaml next to it in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    write(folder, "base.yaml", base)
    return write(folder, "sweep.yaml", {"name": "test", "base": "base.yaml", **sweep})


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_sweep_runs_cells_on_a_local_cluster_and_aggregates_their_metrics(world, tmp_path):
    """Two seeds of an experiment over two back-ends, on an embedded two-process cluster: each
    cell simulates its seed once and holds runs/isam2/ and runs/dead_reckoning/."""
    base = {"name": "tiny", "dataset": {"scenario": str(world / "tiny.yaml")},
            "sources": NO_SONAR, "backends": [{"name": "isam2"}, {"name": "dead_reckoning"}]}
    path = sweep_file(tmp_path, base, seeds=[1, 2])
    out = tmp_path / "out"
    result = cli("sweep", str(path), "--out", str(out), "--workers", "2")
    assert result.exit_code == 0, result.output
    assert result.output.strip().endswith(
        f"2 cells: 2 done, 0 failed, 0 skipped (already done); {out / 'aggregate.md'}")
    cells = read_csv(out / "cells.csv")
    assert [(c["seed"], c["status"]) for c in cells] == [("1", "done"), ("2", "done")]
    for c in cells:  # each cell ran on the recording of its own seed, simulated in recordings/
        saved = yaml.safe_load((out / "cells" / c["id"] / "config.yaml").read_text())
        rec = Path(saved["dataset"]["recording"])
        assert rec.parent == out / "recordings" and saved["seed"] == int(c["seed"])
        assert yaml.safe_load((rec / "truth" / "scenario.yaml").read_text())["seed"] == \
            int(c["seed"])
        assert not (out / "cells" / c["id"] / "recording").exists()

    table = {(r["run"], r["metric"]): r for r in read_csv(out / "aggregate.csv")}
    assert {run for run, _ in table} == {"isam2", "dead_reckoning"}
    for label in ("isam2", "dead_reckoning"):
        runs = [read_metrics(out / "cells" / c["id"] / "runs" / label / "metrics.json")
                for c in cells]
        for name in ("ate_rmse_m", "heading_error_final_deg", "n_keyframes"):
            v = np.array([m[name].value for m in runs], dtype=float)
            row = table[(label, name)]
            assert int(row["n"]) == 2 and row["unit"] == runs[0][name].unit
            assert float(row["mean"]) == pytest.approx(v.mean(), rel=1e-7)
            assert float(row["std"]) == pytest.approx(v.std(ddof=1), rel=1e-6, abs=1e-12)
            if name == "n_keyframes":
                assert row["worst"] == ""
            else:  # the largest magnitude, sign kept (heading errors are signed)
                assert float(row["worst"]) == pytest.approx(v[np.argmax(np.abs(v))], rel=1e-7)
    # The seeds differ, so the simulated missions and the errors do.
    assert float(table[("isam2", "ate_rmse_m")]["std"]) > 0
    md = (out / "aggregate.md").read_text()
    assert "| ate_rmse_m | m | dead_reckoning | 2 |" in md


def test_worst_is_the_smallest_where_larger_is_better():
    assert worst_of("sonar_accepted_pct", [90.0, 75.0, 99.0]) == 75.0
    assert worst_of("loop_precision_pct", [100.0, 98.0]) == 98.0
    assert worst_of("ate_max_m", [0.01, 0.03, 0.02]) == 0.03
    assert worst_of("heading_error_final_deg", [0.5, -1.5, 1.0]) == -1.5
    assert worst_of("distance_est_m", [29.0, 31.0]) is None


class Interrupted(Exception):
    """Stands in for the sweep process being killed."""


def stop_after(k: int):
    """A progress wrapper that lets ``k`` cells be recorded, then aborts the sweep."""

    def wrap(iterable, total, label):
        for i, item in enumerate(iterable):
            yield item
            if i + 1 == k:
                raise Interrupted

    return wrap


def test_a_rerun_after_an_interruption_keeps_finished_cells_and_runs_the_rest(
        world, tmp_path, cluster):
    base = {"name": "tiny", "dataset": {"recording": str(world / "rec")}, "sources": NO_SONAR,
            "backend": WHEELS_ONLY}
    path = sweep_file(tmp_path, base,
                      grid={"backend.keyframes.distance_m": [0.2, 0.3, 0.4, 0.5]})
    out = tmp_path / "out"
    with pytest.raises(Interrupted):
        run_sweep(load_sweep(path), out, workers=1, progress=stop_after(1))
    # Closing the cluster killed its worker: the cells that had not finished have no folder.
    finished = {p.name: (p / "metrics.json").stat() for p in (out / "cells").iterdir()
                if p.is_dir() and not p.name.startswith(".")}
    assert 1 <= len(finished) < 4
    # cells.csv follows the cells as they finish: the recorded one is done, even after a kill.
    status = {c["id"]: c["status"] for c in read_csv(out / "cells.csv")}
    done = [i for i, s in status.items() if s == "done"]
    assert len(done) == 1 and done[0] in finished
    assert sorted(status.values()) == ["done"] + ["pending"] * 3

    address, _ = cluster
    result = run_sweep(load_sweep(path), out, scheduler=address)
    assert (result.total, result.done, result.failed, result.skipped) == \
        (4, 4 - len(finished), 0, len(finished))
    for name, before in finished.items():  # not recomputed: the very same files
        after = (out / "cells" / name / "metrics.json").stat()
        assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert [c["status"] for c in read_csv(out / "cells.csv")] == ["done"] * 4
    assert not [p for p in (out / "cells").iterdir() if p.name.endswith(".partial")]
    # Keyframes every 0.2 .. 0.5 m over 1.5 m: fewer keyframes for larger spacing.
    table = {r["backend.keyframes.distance_m"]: float(r["mean"])
             for r in read_csv(out / "aggregate.csv") if r["metric"] == "n_keyframes"}
    assert table["0.2"] > table["0.3"] > table["0.5"] >= 3


def test_a_failing_cell_is_recorded_the_others_finish_and_a_rerun_retries_it(
        world, tmp_path, cluster):
    """Through ``--scheduler``: the cells run in the given cluster's worker processes."""
    address, worker_pids = cluster
    base = {"name": "tiny", "dataset": {"recording": "rec"}, "sources": NO_SONAR,
            "backend": WHEELS_ONLY}
    tmp_path.joinpath("rec").symlink_to(world / "rec")
    # Valid configs, but the second recording does not exist: it fails when the cell runs.
    path = sweep_file(tmp_path, base, grid={"dataset.recording": ["rec", "missing_rec"]})
    out = tmp_path / "out"
    result = cli("sweep", str(path), "--out", str(out), "--scheduler", address)
    assert result.exit_code == 1
    assert "2 cells: 1 done, 1 failed, 0 skipped" in result.output
    cells = {c["dataset.recording"]: c for c in read_csv(out / "cells.csv")}
    assert cells["rec"]["status"] == "done"
    assert cells["missing_rec"]["status"] == "failed"
    assert "missing_rec" in cells["missing_rec"]["error"]
    failed = json.loads((out / "failed" / f"{cells['missing_rec']['id']}.json").read_text())
    assert failed["overrides"] == {"dataset.recording": "missing_rec"}
    assert "missing_rec" in failed["error"] and "Traceback" in failed["traceback"]
    assert int(failed["host"].rsplit(":", 1)[1]) in worker_pids
    assert {r["dataset.recording"] for r in read_csv(out / "aggregate.csv")} == {"rec"}

    shutil.copytree(world / "rec", tmp_path / "missing_rec")  # the user fixes the input
    result = cli("sweep", str(path), "--out", str(out), "--scheduler", address)
    assert result.exit_code == 0, result.output
    assert "2 cells: 1 done, 0 failed, 1 skipped" in result.output
    assert not (out / "failed" / f"{cells['missing_rec']['id']}.json").exists()
    assert {r["dataset.recording"] for r in read_csv(out / "aggregate.csv")} == \
        {"rec", "missing_rec"}

    # The same folder with other --set values or another base experiment: refused up front.
    with pytest.raises(HullSlamError, match=r"other --set overrides \(sources.depth_sigma_m\)"):
        run_sweep(load_sweep(path, ["sources.depth_sigma_m=0.2"]), out)
    write(tmp_path, "base.yaml", {**base, "sources": {"sonar": False, "depth": False}})
    with pytest.raises(HullSlamError, match=r"another base experiment .*sources.depth changed"):
        run_sweep(load_sweep(path), out)
    write(tmp_path, "base.yaml", base)
    record = json.loads((out / "sweep.json").read_text())
    record["cells"][cells["rec"]["id"]] = {"dataset.recording": "other_rec"}
    (out / "sweep.json").write_text(json.dumps(record))
    with pytest.raises(HullSlamError, match=f"cell {cells['rec']['id']} was"):
        run_sweep(load_sweep(path), out)
    # A folder that is not a sweep is not written into.
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "data.txt").write_text("x")
    with pytest.raises(HullSlamError, match="holds no sweep.json"):
        run_sweep(load_sweep(path), tmp_path / "other")


def test_cells_of_one_scenario_and_seed_share_one_recording(world, tmp_path, cluster):
    """Two grid values x one seed on a scenario: one simulation, both cells read it."""
    address, _ = cluster
    base = {"name": "tiny", "dataset": {"scenario": str(world / "tiny.yaml")},
            "sources": NO_SONAR, "backend": WHEELS_ONLY}
    path = sweep_file(tmp_path, base, grid={"backend.keyframes.distance_m": [0.3, 0.5]},
                      seeds=[4])
    sweep = load_sweep(path)
    assert len({c.recording for c in sweep.cells}) == 1
    out = tmp_path / "out"
    result = run_sweep(sweep, out, scheduler=address)
    assert (result.done, result.failed) == (2, 0)
    recordings = [p for p in (out / "recordings").iterdir() if not p.name.startswith(".")]
    assert [p.name for p in recordings] == [sweep.cells[0].recording]
    assert recordings[0].name.startswith("tiny_run__seed-4__")
    for cell in sweep.cells:
        saved = yaml.safe_load((out / "cells" / cell.id / "config.yaml").read_text())
        assert saved["dataset"]["recording"] == str(recordings[0])
    # The same recording as `hullslam simulate` with that seed, bit for bit.
    own = tmp_path / "own"
    assert cli("simulate", str(world / "tiny.yaml"), "--out", str(own), "--seed", "4"
               ).exit_code == 0
    for f in ("frames.csv", "wheels.csv", "frames/000010.png"):
        assert (own / f).read_bytes() == (recordings[0] / f).read_bytes(), f
    record = json.loads((out / "sweep.json").read_text())
    assert set(record["recordings"].values()) == {recordings[0].name}


def test_a_folder_of_another_sweep_is_refused_and_one_may_add_cells(world, tmp_path,
                                                                     cluster):
    address, _ = cluster
    base = {"name": "tiny", "dataset": {"recording": str(world / "rec")}, "sources": NO_SONAR,
            "backend": WHEELS_ONLY}
    first = sweep_file(tmp_path / "a", base, grid={"backend.keyframes.distance_m": [0.3]})
    out = tmp_path / "out"
    assert run_sweep(load_sweep(first), out, scheduler=address).done == 1
    before = (out / "sweep.json").read_text()
    # Other grid values, same base: its cells would leave the old one as a stray.
    other = sweep_file(tmp_path / "b", base, grid={"backend.keyframes.distance_m": [0.4]})
    with pytest.raises(HullSlamError, match=r"holds another sweep \('test' from .*a/sweep\.yaml"
                                            r"\): 1 cell of it \(\{\"backend\.keyframes\."
                                            r"distance_m\": 0\.3\}\) is not in .*b/sweep\.yaml"):
        run_sweep(load_sweep(other), out, scheduler=address)
    assert (out / "sweep.json").read_text() == before
    # Adding a value keeps the finished cell and runs the new one.
    more = sweep_file(tmp_path / "c", base, grid={"backend.keyframes.distance_m": [0.3, 0.4]})
    result = run_sweep(load_sweep(more), out, scheduler=address)
    assert (result.total, result.done, result.skipped) == (2, 1, 1)


@pytest.mark.parametrize("sweep, overrides, message", [
    ({"grid": {"frontend.sonar_odometry.n_ff": [1, 2]}}, (),
     "cell frontend.sonar_odometry.n_ff=1: frontend.sonar_odometry.n_ff: unknown key"),
    ({"grid": {"frontend.sonar_odometry.n_f": [2, 0]}}, (),
     "cell frontend.sonar_odometry.n_f=0: frontend.sonar_odometry.n_f: must be greater"),
    ({"grid": {"backend.name": ["isam2", "particle_filterr"]}}, (),
     "cell backend.name=particle_filterr: backend.name: must be one of"),
    ({"grid": {"backend.name": ["isam2", "dead_reckoning"]}}, ("sources.wheels=true",),
     "cell backend.name=dead_reckoning: sources.wheels: the 'dead_reckoning' back-end does "
     "not use it"),
    ({"grid": {"sources.sonar.x": [1]}}, (), "grid sources.sonar.x: 'sonar' is a value"),
    ({"grid": {"backend.name": []}}, (), "grid: backend.name: give at least one value"),
    ({"grid": {"backend": [{"name": "isam2"}], "backend.name": ["isam2"]}}, (),
     "backend.name and backend set the same value"),
    ({"grid": {"seed": [1]}, "seeds": [1, 2]}, (), "grid.seed: the seeds are set by 'seeds'"),
    ({"seeds": [1, 1]}, (), "seeds: a seed is listed twice"),
    ({"grid": {"backend.name": ["isam2"]}}, ("backend.name=isam2",),
     "--set backend.name: "),
    ({"seeds": {"range": 2}}, ("seed=4",), "--set seed: "),
])
def test_bad_sweeps_fail_at_start_up_naming_the_key(tmp_path, sweep, overrides, message):
    base = {"name": "tiny", "dataset": {"recording": "rec"}, "sources": NO_SONAR}
    path = sweep_file(tmp_path, base, **sweep)
    with pytest.raises(HullSlamError, match="^.*" + message.replace("(", r"\(")):
        load_sweep(path, overrides)
    result = cli("sweep", str(path), "--out", str(tmp_path / "out"),
                 *(f"--set={o}" for o in overrides))
    assert result.exit_code == 1 and result.output.count("\n") == 1
    assert not (tmp_path / "out").exists()  # nothing was started


def test_a_bad_scheduler_address_fails_before_anything_is_written(tmp_path):
    base = {"name": "tiny", "dataset": {"recording": "rec"}, "sources": NO_SONAR}
    path = sweep_file(tmp_path, base, seeds=[1, 2])
    with pytest.raises(HullSlamError, match="--scheduler localhost: missing port number"):
        run_sweep(load_sweep(path), tmp_path / "out", scheduler="localhost")
    assert not (tmp_path / "out").exists()


def make_cell(folder: Path, runs: dict[str, dict[str, float]]) -> None:
    """A finished cell folder made by hand: one metrics.json, or runs/<label>/metrics.json."""
    for label, values in runs.items():
        run = folder / "runs" / label if label != "-" else folder
        run.mkdir(parents=True)
        write_metrics(run / "metrics.json", {k: Metric(v, "%" if k.endswith("_pct") else "m")
                                             for k, v in values.items()})


def test_multi_backend_cells_aggregate_per_grid_value_and_label(tmp_path):
    """The group is the grid values and the run label (cell folders made by hand)."""
    base = {"name": "tiny", "dataset": {"recording": "rec"}, "sources": NO_SONAR}
    path = sweep_file(tmp_path, base, grid={"sources.depth_sigma_m": [0.1, 0.2]},
                      seeds={"range": 2, "start": 7})
    out = tmp_path / "out"
    ate = {(0.1, 7): (0.1, 0.5), (0.1, 8): (0.3, 0.7), (0.2, 7): (0.2, 0.9), (0.2, 8): (0.2, 1.1)}
    for (sigma, seed), (a_isam2, a_dr) in ate.items():
        make_cell(out / "cells" / cell_id([("sources.depth_sigma_m", sigma), ("seed", seed)]),
                  {"isam2": {"ate_rmse_m": a_isam2, "sonar_accepted_pct": 90.0 + 10 * a_isam2},
                   "dead_reckoning": {"ate_rmse_m": a_dr}})
    assert write_aggregate(load_sweep(path), out) == []
    rows = {(r["sources.depth_sigma_m"], r["run"], r["metric"]): r
            for r in read_csv(out / "aggregate.csv")}
    assert len(rows) == 6
    r = rows[("0.1", "isam2", "ate_rmse_m")]
    assert (r["n"], float(r["mean"]), float(r["std"]), float(r["worst"])) == \
        ("2", pytest.approx(0.2), pytest.approx(np.std([0.1, 0.3], ddof=1)), 0.3)
    r = rows[("0.1", "isam2", "sonar_accepted_pct")]
    assert (float(r["mean"]), float(r["worst"])) == (pytest.approx(92.0), pytest.approx(91.0))
    r = rows[("0.2", "dead_reckoning", "ate_rmse_m")]
    assert (float(r["mean"]), float(r["worst"])) == (pytest.approx(1.0), 1.1)
    assert "| ate_rmse_m | m | 0.2 | dead_reckoning | 2 | 1 |" in \
        (out / "aggregate.md").read_text()



def test_precedence_is_base_then_cell_then_set(tmp_path):
    base = {"name": "tiny", "dataset": {"recording": "rec"}, "sources": NO_SONAR,
            "backend": {"name": "isam2", "keyframes": {"distance_m": 0.4}}}
    path = sweep_file(tmp_path, base, grid={"backend.keyframes.distance_m": [0.2, 0.3]},
                      seeds={"range": 2, "start": 5})
    sweep = load_sweep(path, ["backend.keyframes.max_interval_s=3", "sources.imu=false"])
    got = [(c.config.backend.keyframes.distance_m, c.config.seed) for c in sweep.cells]
    assert got == [(0.2, 5), (0.2, 6), (0.3, 5), (0.3, 6)]
    for c in sweep.cells:
        assert c.config.backend.name == "isam2"  # from the base
        assert c.config.backend.keyframes.max_interval_s == 3.0  # --set
        assert c.config.sources.imu is False and c.config.sources.sonar is False
        assert c.config.dataset.recording == Path("rec")  # resolved when the cell runs


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", [*sorted(ROOT.glob("configs/sweeps/*.yaml")),
                                  ROOT / "experiments/seed_sweep/sweep.yaml"],
                         ids=lambda p: p.name if p.parent.name == "sweeps" else p.parent.name)
def test_the_shipped_sweeps_validate(path):
    sweep = load_sweep(path)
    assert len({c.id for c in sweep.cells}) == len(sweep.cells) > 1
    if path.parent.name == "seed_sweep":  # the study: 20 seeds x 2 back-ends
        assert [c.config.seed for c in sweep.cells] == list(range(20))
        assert [b.label for b in sweep.cells[0].config.backends] == ["isam2", "dead_reckoning"]


def test_cell_ids_are_readable_and_independent_of_the_grid_order():
    a = cell_id([("backend.name", "isam2"), ("frontend.sonar_odometry.n_f", 2), ("seed", 3)])
    b = cell_id([("seed", 3), ("frontend.sonar_odometry.n_f", 2), ("backend.name", "isam2")])
    assert a == b and a.startswith("name-isam2__n_f-2__seed-3__")
    assert cell_id([("backend.name", "isam2"), ("seed", 4)]) != \
        cell_id([("backend.name", "isam2"), ("seed", 3)])
    assert cell_id([("backend", {"name": "odometry_only", "source": "wheels"})]).startswith(
        "backend-name-odometry_only-source-wheels__")
