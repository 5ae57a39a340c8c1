"""Strict YAML configs: safe loading, pydantic validation, dotted overrides, readable errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from hullslam import HullSlamError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def read_yaml(path: Path | str) -> Any:
    """Load a YAML file with ``yaml.safe_load``; errors name the file (and line)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise HullSlamError(f"{path}:{where} malformed YAML: {problem}") from None


def format_validation_error(exc: ValidationError, data: Any = None, source: str = "") -> str:
    """One clause per problem: ``source: a.b.c: message``, joined by "; "."""
    lines = []
    for err in exc.errors():
        loc = ".".join(_user_path(err["loc"], data))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (misspelled?)"
        elif err["type"] in ("union_tag_not_found", "union_tag_invalid"):
            ctx = err.get("ctx", {})
            loc = f"{loc}.{str(ctx.get('discriminator', 'type')).strip(chr(39))}"
            msg = (f"must be one of {ctx['expected_tags']}" if "expected_tags" in ctx
                   else "is required")
        msg = msg.replace("Input should be", "must be").replace("Value error, ", "")
        prefix = f"{source}: " if source else ""
        lines.append(f"{prefix}{loc or '<root>'}: {msg}")
    return "; ".join(lines)


def _user_path(loc: tuple[Any, ...], data: Any) -> list[str]:
    """The location as the user wrote it: pydantic adds the tag of a discriminated union
    (``mission.turn.speed_mps``), which is not a key in the file, so walk the input and drop it
    (the value of its "type"/"name" key, or a tag left to its default: a level of the path
    that the input does not have).
    """
    parts, node = [], data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and part not in node and (part in node.values()
                                                            or i < len(loc) - 1):
            continue  # the tag of a discriminated union
        parts.append(str(part))
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
    return parts


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``a.b.c = value`` in nested dicts, creating levels as needed. A section given by
    its short name (``registration: thesis``) is the section ``{name: thesis}`` here, so its
    parameters can be set too."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif isinstance(child, str):
            child = node[part] = {"name": child}
        if not isinstance(child, dict):
            raise HullSlamError(f"--set {key}: '{part}' is a value, not a section")
        node = child
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``a.b=c`` (the value as YAML, so numbers and lists work)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise HullSlamError(f"--set {text}: expected key=value, e.g. sonar.tilt_deg=12")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise HullSlamError(f"--set {text}: the value is not valid YAML") from None
    return key.strip(), value


def validate(model: type[M], data: Any, source: str = "") -> M:
    """Validate plain data against a model, raising HullSlamError naming every bad field."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise HullSlamError(f"{source}: expected a mapping at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise HullSlamError(format_validation_error(exc, data, source)) from None


def load_config(model: type[M], path: Path | str | None = None,
                overrides: list[str] | tuple[str, ...] = ()) -> M:
    """Defaults < file < ``--set`` overrides, validated strictly."""
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        loaded = read_yaml(path)
        source = str(path)
        if loaded is not None and not isinstance(loaded, dict):
            raise HullSlamError(f"{path}: expected a mapping at the top level")
        data = loaded or {}
    for item in overrides:
        key, value = parse_override(item)
        set_dotted(data, key, value)
    return validate(model, data, source)


def updated(model: M, **changes: Any) -> M:
    """A copy of a config with fields replaced, validated like a file (``model_copy`` is not:
    a variant of a preset for a study must meet the same bounds)."""
    return type(model).model_validate({**dict(model), **changes})


def dump_yaml(model: BaseModel) -> str:
    """The config as YAML, in field order."""
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False)


def section_of(model: BaseModel, section: str | None) -> BaseModel:
    """The sub-config at a dotted path (``sonar``, ``sensors.imu``), or the model itself."""
    node = model
    for part in (section.split(".") if section else ()):
        child = getattr(node, part, None) if part in type(node).model_fields else None
        if not isinstance(child, BaseModel):
            names = ", ".join(n for n, f in type(node).model_fields.items()
                              if isinstance(getattr(node, n), BaseModel))
            raise HullSlamError(f"config section '{section}' does not exist; sections: {names}")
        node = child
    return node
