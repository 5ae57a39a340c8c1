"""Configs: strict pydantic schema, safe YAML loading and ``--set`` overrides."""

from hullslam.config.base import dump_yaml, load_config, read_yaml, validate
from hullslam.config.schema import ScenarioConfig

__all__ = ["ScenarioConfig", "dump_yaml", "load_config", "read_yaml", "validate"]
