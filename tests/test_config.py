"""Config loading: strict keys, bounds, full error paths, overrides, safe YAML."""

from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from hullslam import HullSlamError
from hullslam.backend import BACKENDS
from hullslam.cli import main
from hullslam.config import ScenarioConfig, dump_yaml, load_config, validate
from hullslam.config.sweep import SweepConfig
from hullslam.pipeline import DatasetConfig, ExperimentConfig, check_experiment

ROOT = Path(__file__).parents[1]
SCENARIOS = sorted((ROOT / "configs" / "scenarios").glob("*.yaml"))
EXPERIMENTS = ROOT / "configs" / "experiments"


def test_defaults_round_trip_through_yaml(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(dump_yaml(ScenarioConfig()))
    assert load_config(ScenarioConfig, path) == ScenarioConfig()


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    assert load_config(ScenarioConfig, path).name == path.stem


def test_misspelled_nested_key_names_its_path():
    with pytest.raises(HullSlamError, match=r"sonar\.tilt_dg: unknown key"):
        validate(ScenarioConfig, {"sonar": {"tilt_dg": 12}})


def test_out_of_range_names_path_and_bound(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("sonar:\n  tilt_deg: 100\n")
    with pytest.raises(HullSlamError, match=r"bad\.yaml: sonar\.tilt_deg: must be less than or "
                                             r"equal to 90"):
        load_config(ScenarioConfig, path)


def test_union_member_errors_use_the_users_path():
    with pytest.raises(HullSlamError, match=r"mission\.turn_deg: must be"):
        validate(ScenarioConfig, {"mission": {"type": "turn", "turn_deg": 400}})
    with pytest.raises(HullSlamError, match=r"world\.objects\.0\.width_m"):
        validate(ScenarioConfig, {"world": {"objects": [
            {"id": "a", "type": "anode", "s_m": 1, "g_m": 1, "length_m": 1, "width_m": -1}]}})


def test_overrides_win_over_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("seed: 3\nsonar: {n_beams: 128}\nmission: {type: straight}\n")
    config = load_config(ScenarioConfig, path, ["sonar.n_beams=64", "mission.length_m=2.5"])
    assert (config.seed, config.sonar.n_beams, config.mission.length_m) == (3, 64, 2.5)


def test_mission_type_is_required_and_named():
    with pytest.raises(HullSlamError, match=r"mission\.type: is required"):
        validate(ScenarioConfig, {"mission": {"length_m": 3}})
    with pytest.raises(HullSlamError, match=r"mission\.type: must be one of 'straight', 'turn'"):
        validate(ScenarioConfig, {"mission": {"type": "circle"}})


def test_bad_override_syntax():
    with pytest.raises(HullSlamError, match="expected key=value"):
        load_config(ScenarioConfig, None, ["sonar.n_beams"])


def test_malformed_yaml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("sonar:\n  n_beams: [1, 2\n")
    with pytest.raises(HullSlamError, match=r"broken\.yaml: line \d+ malformed YAML"):
        load_config(ScenarioConfig, path)


def test_yaml_is_loaded_safely(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(HullSlamError, match="malformed YAML"):
        load_config(ScenarioConfig, path)


def test_an_empty_file_is_refused(tmp_path):
    """An empty scenario would silently simulate the default 30 m mission."""
    for text in ("", "# only a comment\n"):
        path = tmp_path / "empty.yaml"
        path.write_text(text)
        with pytest.raises(HullSlamError, match=r"empty\.yaml: the file holds no settings"):
            load_config(ScenarioConfig, path)


@pytest.mark.parametrize("overrides, message", [
    (["backend.nam=dead_reckoning"], r"^--set backend\.nam=dead_reckoning: unknown key"),
    (["sonar.n_beams=1"], r"^--set sonar\.n_beams=1: must be greater than or equal to 2$"),
    (["sonar.n_beams=4"], r"n_beams=4: the simulator renders 8\.\.2048"),
    (["backend=3"], r"^--set backend=3: must be a valid dictionary"),
    (["backend={name: isam2, relinearize_skipp: 2}"],
     r"^--set backend=\{name: isam2, relinearize_skipp: 2\}: backend\.relinearize_skipp: "
     r"unknown key"),
    (["dataset.recording=rec"], r"quickstart_isam2\.yaml with --set dataset\.recording=rec: "
                                r"dataset: give exactly one of"),
])
def test_a_bad_override_is_blamed_on_the_option(overrides, message):
    """The option is named, not the file (which is named when the two only clash)."""
    model = ScenarioConfig if overrides[0].startswith("sonar") else ExperimentConfig
    path = None if model is ScenarioConfig else EXPERIMENTS / "quickstart_isam2.yaml"
    with pytest.raises(HullSlamError, match=message):
        load_config(model, path, overrides)
    # A bad value in the file is still the file's.
    with pytest.raises(HullSlamError, match=r"^.*quickstart_compare\.yaml: backends\.0\.name"):
        validate(ExperimentConfig, {"dataset": {"recording": "r"}, "backends": [{"name": "x"}]},
                 str(EXPERIMENTS / "quickstart_compare.yaml"), {"seed": "seed=1"})


@pytest.mark.parametrize("name", ["quickstart_compare", "quickstart_isam2"])
def test_set_backend_name_runs_that_back_end_on_a_quickstart_experiment(name):
    """The `run --help` example: the override replaces the file's back-end (or list of them);
    the file's switches set true become automatic, as they named what its back-ends need."""
    path = EXPERIMENTS / f"{name}.yaml"
    config = load_config(ExperimentConfig, path, ["backend.name=dead_reckoning"])
    assert config.backend.name == "dead_reckoning" and config.backends == ()
    assert all(getattr(config.sources, s) is None for s in ("sonar", "wheels", "imu"))
    check_experiment(config)  # the start-up checks of `hullslam run` pass
    # A switch the command line sets keeps its meaning: true is required.
    config = load_config(ExperimentConfig, path, ["backend.name=dead_reckoning",
                                                  "sources.wheels=true"])
    assert config.sources.wheels is True
    with pytest.raises(HullSlamError, match="sources.wheels: the 'dead_reckoning' back-end "
                                            "does not use it"):
        check_experiment(config)


def test_set_backend_name_keeps_the_files_settings_of_the_same_back_end():
    path = EXPERIMENTS / "quickstart_dead_reckoning.yaml"
    same = load_config(ExperimentConfig, path, ["backend.name=dead_reckoning"])
    assert same == load_config(ExperimentConfig, path)
    other = load_config(ExperimentConfig, path, ["backend.name=isam2",
                                                 "backend.keyframes.distance_m=0.4"])
    assert other.backend.name == "isam2"
    assert other.backend.keyframes.distance_m == 0.4  # the override, set after the reset
    assert other.backend.keyframes.max_interval_s == 2.0  # the default, not the file's dr value
    assert other.sources.sonar is False  # false stays off


def dump_defaults(key: str | None) -> str:
    """`hullslam config dump KEY`'s output; its one-line error as a HullSlamError."""
    result = CliRunner().invoke(main, ["config", "dump", *([key] if key else [])])
    if result.exit_code == 1:
        raise HullSlamError(result.output.removeprefix("error: ").strip())
    assert result.exit_code == 0, result.output
    return result.output


def test_config_dump_shows_every_schema_and_dotted_keys():
    experiment = yaml.safe_load(dump_defaults("experiment"))
    assert dump_defaults("experiment").startswith("# experiment: the defaults, for hullslam "
                                                  "run EXPERIMENT.yaml; required: dataset\n")
    assert list(experiment["dataset"]) == list(DatasetConfig.model_fields)
    assert experiment["dataset"]["recording"] is None is experiment["dataset"]["scenario"]
    assert experiment["backend"]["name"] == "isam2"
    assert experiment["frontend"]["sonar_odometry"]["n_f"] == 3
    backends = yaml.safe_load(dump_defaults("backend"))
    assert list(backends) == list(BACKENDS)
    assert {"isam2", "odometry_only", "dead_reckoning"} <= set(backends)
    assert backends["odometry_only"]["source"] == "wheels"
    assert yaml.safe_load(dump_defaults("backend.isam2.keyframes")) == \
        ExperimentConfig.model_fields["backend"].default.keyframes.model_dump()
    sweep = yaml.safe_load(dump_defaults("sweep"))
    assert sweep == {"name": "sweep", "base": None, "grid": {}, "seeds": None}
    assert "required: base" in dump_defaults("sweep")
    assert SweepConfig.model_fields["base"].is_required()
    # Dotted keys: a section, or one value as a mapping of its name.
    assert yaml.safe_load(dump_defaults("sonar.n_beams")) == {"n_beams": 256}
    assert yaml.safe_load(dump_defaults("frontend.sonar_odometry.n_f")) == {"n_f": 3}
    assert yaml.safe_load(dump_defaults("sensors.imu"))["rate_hz"] == 100.0
    assert yaml.safe_load(dump_defaults(None))["sonar"]["n_beams"] == 256


@pytest.mark.parametrize("key, message", [
    ("sonr", r"'scenario\.sonr' does not exist: scenario has no key 'sonr' \(its keys: name, "),
    ("sonar.foo", r"scenario\.sonar has no key 'foo' \(its keys: fov_deg, n_beams, "),
    ("sonar.n_beams.x", r"scenario\.sonar\.n_beams is a value, not a section"),
    ("backend.isam3", r"backend has no key 'isam3' \(its keys: isam2, "),
    ("experiment.sources.sonr", r"experiment\.sources has no key 'sonr' \(its keys: .*sonar, "),
])
def test_config_dump_of_an_unknown_key_names_where_it_stopped(key, message):
    with pytest.raises(HullSlamError, match=message):
        dump_defaults(key)
