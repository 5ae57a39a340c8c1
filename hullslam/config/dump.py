"""``hullslam config dump``: the defaults of a config schema, or of one key in it, as YAML.

The command names the schemas (``hullslam.cli``); a schema is a model, or a discriminated
union of models (the back-ends), shown as a mapping from each member's ``name`` to its
defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, get_args

import yaml
from pydantic import BaseModel, TypeAdapter

from hullslam.config.base import lookup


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


def _members(schema: Any) -> tuple[type[BaseModel], ...] | None:
    """The models of a discriminated union ``Annotated[A | B, Field(discriminator=...)]``."""
    if isinstance(schema, type) and issubclass(schema, BaseModel):
        return None
    return get_args(get_args(schema)[0])


def dump_defaults(schemas: Mapping[str, tuple[Any, str]], what: str | None) -> str:
    """YAML of the defaults at ``what``: ``[SCHEMA.]KEY.KEY...`` with SCHEMA one of
    ``schemas`` (name -> (model or union, what reads it); the first when the first part of
    ``what`` names none of them), headed by a comment naming the schema, what reads it and its
    required keys. Raises HullSlamError for an unknown key, naming where the lookup stopped and
    the keys there."""
    head, _, rest = (what or "").partition(".")
    if head not in schemas:
        head, rest = next(iter(schemas)), what or ""
    schema, reader = schemas[head]
    members = _members(schema)
    if members is not None:
        data = {get_args(m.model_fields["name"].annotation)[0]: defaults(m) for m in members}
        required: list[str] = []
    else:
        data = defaults(schema)
        required = [n for n, f in schema.model_fields.items() if f.is_required()]
    value = lookup(data, rest or None, head)
    comment = f"# {head}{'.' + rest if rest else ''}: the defaults, for {reader}"
    if required and not rest:
        comment += f"; required: {', '.join(required)}"
    if not isinstance(value, dict):
        value = {rest.rsplit(".", 1)[-1]: value}
    return comment + "\n" + yaml.safe_dump(value, sort_keys=False)
