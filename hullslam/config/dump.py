"""``hullslam config dump``: the defaults of every config schema, or of one key in it, as YAML.

```
hullslam config dump                         the scenario (hullslam simulate)
hullslam config dump sonar.n_beams           a section or a value of the scenario
hullslam config dump experiment.sources      ... of the experiment (hullslam run)
hullslam config dump backend.isam2.keyframes ... of a back-end, by its name
hullslam config dump frontend | sweep        the front-end (hullslam odometry), a sweep
```
"""

from __future__ import annotations

from typing import Any, get_args

import yaml
from pydantic import BaseModel, TypeAdapter

from hullslam.config.backend import BackendConfig
from hullslam.config.base import lookup
from hullslam.config.experiment import ExperimentConfig
from hullslam.config.frontend import FrontendConfig
from hullslam.config.schema import ScenarioConfig
from hullslam.config.sweep import SweepConfig

# Schema name -> (model, what reads it). "backend" is the union of the back-ends, by name.
SCHEMAS: dict[str, tuple[Any, str]] = {
    "scenario": (ScenarioConfig, "hullslam simulate SCENARIO.yaml"),
    "experiment": (ExperimentConfig, "hullslam run EXPERIMENT.yaml"),
    "backend": (BackendConfig, "an experiment's backend: or an entry of its backends:, one "
                               "of these by name"),
    "frontend": (FrontendConfig, "an experiment's frontend:, or hullslam odometry --config "
                                 "FRONTEND.yaml"),
    "sweep": (SweepConfig, "hullslam sweep SWEEP.yaml"),
}


def defaults(model: type[BaseModel]) -> dict[str, Any]:
    """The defaults of a model as plain data; a field without a default is null, or the
    defaults of its section when it is one."""
    out = {}
    for name, field in model.model_fields.items():
        if not field.is_required():
            out[name] = TypeAdapter(field.annotation).dump_python(
                field.get_default(call_default_factory=True), mode="json")
        elif isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel):
            out[name] = defaults(field.annotation)
        else:
            out[name] = None
    return out


def _required(model: type[BaseModel]) -> list[str]:
    return [name for name, field in model.model_fields.items() if field.is_required()]


def dump_defaults(what: str | None) -> str:
    """YAML of the defaults at ``what``: ``[SCHEMA.]KEY.KEY...`` with SCHEMA one of SCHEMAS
    (the scenario when the first part is none of them), headed by a comment naming the schema,
    what reads it and its required keys. Raises HullSlamError for an unknown key, naming where
    the lookup stopped and the keys there."""
    head, _, rest = (what or "").partition(".")
    if head not in SCHEMAS:
        head, rest = "scenario", what or ""
    model, reader = SCHEMAS[head]
    if head == "backend":
        members = get_args(get_args(model)[0])
        data = {get_args(m.model_fields["name"].annotation)[0]: defaults(m)
                for m in members}
        required: list[str] = []
    else:
        data, required = defaults(model), _required(model)
    value = lookup(data, rest or None, head)
    comment = f"# {head}{'.' + rest if rest else ''}: the defaults, for {reader}"
    if required and not rest:
        comment += f"; required: {', '.join(required)}"
    if not isinstance(value, dict):
        value = {rest.rsplit(".", 1)[-1]: value}
    return comment + "\n" + yaml.safe_dump(value, sort_keys=False)
