"""Config loading: strict keys, bounds, full error paths, overrides, safe YAML."""

from pathlib import Path

import pytest

from hullslam import HullSlamError
from hullslam.config import ScenarioConfig, dump_yaml, load_config, validate
from hullslam.config.base import section_of

SCENARIOS = sorted((Path(__file__).parents[1] / "configs" / "scenarios").glob("*.yaml"))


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


def test_section_lookup():
    assert section_of(ScenarioConfig(), "sensors.imu").rate_hz == 100.0
    with pytest.raises(HullSlamError, match="does not exist"):
        section_of(ScenarioConfig(), "sonr")
