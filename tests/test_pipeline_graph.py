"""``hullslam run`` on a gtsam example file (``dataset: {gtsam: ...}``): the file's constraints
stream into the back-ends pose by pose and each run is compared with gtsam's batch optimum.

Victoria Park's first 200 poses (22 trees): measured (seed 0) the particle filter with 300
particles and the file's ids 1.8 cm RMSE from the batch optimum (landmarks 2.3 cm); with its own
association 8.9 cm, pairwise precision 0.80 and recall 1.0 (19 trees for 22: with the file's
0.2 rad bearing sigma, nearby trees merge).
"""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from pydantic import ValidationError

from hullslam.cli import main
from hullslam.config.base import load_config
from hullslam.evaluation.estimates import read_landmarks_csv
from hullslam.pipeline import check_experiment
from hullslam.pipeline.config import DatasetConfig, ExperimentConfig
from hullslam.trajectory import read_tum


def metrics(run):
    return {k: v["value"] for k, v in json.loads((run / "metrics.json").read_text()).items()}


@pytest.fixture(scope="module")
def vp_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("graph")
    path = root / "vp.yaml"
    path.write_text(yaml.safe_dump({
        "name": "vp", "dataset": {"gtsam": "victoria_park.txt", "poses": 200},
        "backends": [{"name": "particle_filter", "particles": 300, "label": "known"},
                     {"name": "particle_filter", "particles": 300, "label": "hidden",
                      "data_association": "maximum_likelihood"}]}))
    out = root / "out"
    result = CliRunner().invoke(main, ["--quiet", "run", str(path), "--out", str(out)],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return out


def test_graph_run_compares_with_the_batch_optimum(vp_run):
    batch = read_tum(vp_run / "batch" / "trajectory_est.tum")
    assert len(batch) == 200 and np.array_equal(batch.t, np.arange(200.0))
    lms, _ = read_landmarks_csv(vp_run / "batch" / "landmarks.csv")
    known = vp_run / "runs" / "known"
    est = read_tum(known / "trajectory_est.tum")
    np.testing.assert_array_equal(est.t, batch.t)
    m = metrics(known)
    d = np.linalg.norm(est.position - batch.position, axis=1)
    np.testing.assert_allclose(m["traj_rmse_vs_batch_m"], np.sqrt(np.mean(d ** 2)), rtol=1e-6)
    assert m["traj_rmse_vs_batch_m"] < 0.06
    assert m["n_landmarks_vs_batch"] == len(lms) and m["landmark_rmse_vs_batch_m"] < 0.1
    est_lms, cov = read_landmarks_csv(known / "landmarks.csv")
    assert set(est_lms) == set(lms) and set(cov) == set(lms)
    assert not (known / "associations.csv").exists()  # the file's ids: nothing to score


def test_graph_run_scores_the_filters_own_association(vp_run):
    hidden = vp_run / "runs" / "hidden"
    rows = (hidden / "associations.csv").read_text().splitlines()
    m = metrics(hidden)
    assert rows[0] == "key,given_id,assigned" and len(rows) - 1 == m["n_observations"]
    assert m["association_recall"] > 0.9 and m["association_precision"] > 0.7


def test_graph_dataset_options_are_checked():
    with pytest.raises(ValidationError, match="exactly one"):
        DatasetConfig(gtsam="victoria_park.txt", recording="rec")
    with pytest.raises(ValidationError, match="victoria_park.txt"):
        DatasetConfig(gtsam="intel.gfs")
    with pytest.raises(ValidationError, match="poses and noise"):
        DatasetConfig(recording="rec", poses=10)
    with pytest.raises(ValidationError, match="pose graph"):
        DatasetConfig(gtsam="w10000.graph", noise={"range_sigma_m": 0.1})


def test_shipped_filter_experiments_validate():
    """configs/experiments/victoria_park.yaml and quickstart_pf.yaml load and (the hull one)
    pass the start-up checks of hullslam run."""
    root = Path(__file__).resolve().parents[1] / "configs" / "experiments"
    vp = load_config(ExperimentConfig, root / "victoria_park.yaml")
    assert vp.dataset.gtsam == "victoria_park.txt"
    assert [b.data_association for b in vp.backends] == ["known", "maximum_likelihood"]
    qs = load_config(ExperimentConfig, root / "quickstart_pf.yaml")
    assert [b.name for b in qs.backends] == ["isam2", "particle_filter", "dead_reckoning"]
    check_experiment(qs)


def test_graph_run_refuses_sources(tmp_path):
    path = tmp_path / "vp.yaml"
    path.write_text(yaml.safe_dump({"name": "vp", "sources": {"wheels": True},
                                    "dataset": {"gtsam": "victoria_park.txt", "poses": 10}}))
    result = CliRunner().invoke(main, ["--quiet", "run", str(path), "--out",
                                       str(tmp_path / "out")])
    assert result.exit_code == 1
    assert "sources.wheels: dataset.gtsam is a file of constraints" in result.output
    assert not (tmp_path / "out").exists()
