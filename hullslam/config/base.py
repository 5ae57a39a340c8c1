"""Strict YAML configs: safe loading, pydantic validation, dotted overrides, readable errors."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from hullslam import HullSlamError


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    @classmethod
    def prepare_overrides(cls, data: dict[str, Any], overrides: list[tuple[str, Any]]) -> None:
        """Adapt the file's ``data`` (in place) before the ``overrides`` (dotted key, value) are
        set in it; nothing here (``ExperimentConfig`` drops a back-end form an override
        replaces)."""


M = TypeVar("M", bound=StrictModel)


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


def format_validation_error(exc: ValidationError, data: Any = None, source: str = "",
                            overrides: Mapping[str, str] | None = None) -> str:
    """One clause per problem: ``source: a.b.c: message``, joined by "; ".

    overrides: dotted key -> the ``--set`` text that set it. A problem at such a key is the
    option's (``--set a.b=x: message``; under it ``--set a=x: a.b: message``), one above it
    the file's and the option's together (``source with --set a.b=x: a: message``); others
    are the file's.
    """
    lines = []
    for err in exc.errors():
        loc = section = ".".join(_user_path(err["loc"], data))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (misspelled?)"
        elif err["type"] in ("union_tag_not_found", "union_tag_invalid"):
            ctx = err.get("ctx", {})
            loc = f"{loc}.{str(ctx.get('discriminator', 'type')).strip(chr(39))}"
            msg = (f"must be one of {ctx['expected_tags']}" if "expected_tags" in ctx
                   else "is required")
        msg = msg.replace("Input should be", "must be").replace("Value error, ", "")
        lines.append(_blame(section, loc, msg, source, overrides or {}))
    return "; ".join(lines)


def _blame(section: str, loc: str, msg: str, source: str, overrides: Mapping[str, str]) -> str:
    """``what: loc: msg``, what being the --set option that set the value at ``section``, the
    file, or both (an option set a value inside it)."""
    mine = [(key, text) for key, text in overrides.items()
            if section == key or section.startswith(key + ".")]
    if mine:
        key, text = mine[-1]
        return f"--set {text}: {msg}" if key == loc else f"--set {text}: {loc}: {msg}"
    inside = [text for key, text in overrides.items() if section and
              key.startswith(section + ".")]
    what = f"{source} with --set {inside[-1]}" if inside and source else source
    return f"{what}: {loc or '<root>'}: {msg}" if what else f"{loc or '<root>'}: {msg}"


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


def validate(model: type[M], data: Any, source: str = "",
             overrides: Mapping[str, str] | None = None) -> M:
    """Validate plain data against a model, raising HullSlamError naming every bad field
    (and the ``--set`` option that set it: ``overrides`` maps dotted key -> option text)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise HullSlamError(f"{source}: expected a mapping at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise HullSlamError(format_validation_error(exc, data, source, overrides)) from None


def load_config(model: type[M], path: Path | str | None = None,
                overrides: list[str] | tuple[str, ...] = ()) -> M:
    """Defaults < file < ``--set`` overrides, validated strictly.

    A file without any setting (empty, or only comments) is refused: it is a mistake far more
    often than a wish for the defaults, which need no file (``hullslam config dump``).
    """
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        loaded = read_yaml(path)
        source = str(path)
        if loaded is None:
            raise HullSlamError(f"{path}: the file holds no settings (it is empty); "
                                "`hullslam config dump` shows what it can set")
        if not isinstance(loaded, dict):
            raise HullSlamError(f"{path}: expected a mapping at the top level")
        data = loaded
    items = [parse_override(item) for item in overrides]
    apply_overrides(model, data, items)
    texts = {key: text for (key, _), text in zip(items, overrides, strict=True)}
    return validate(model, data, source, texts)


def apply_overrides(model: type[StrictModel], data: dict[str, Any],
                    items: Iterable[tuple[str, Any]]) -> None:
    """Set each (dotted key, value) in ``data``, in order, once the model's
    ``prepare_overrides`` has adapted the file's data to them."""
    items = list(items)
    model.prepare_overrides(data, items)
    for key, value in items:
        set_dotted(data, key, value)


def updated(model: M, **changes: Any) -> M:
    """A copy of a config with fields replaced, validated like a file (``model_copy`` is not:
    a variant of a preset for a study must meet the same bounds)."""
    return type(model).model_validate({**dict(model), **changes})


def dump_yaml(model: BaseModel) -> str:
    """The config as YAML, in field order."""
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False)


def lookup(data: Any, key: str | None, root: str) -> Any:
    """The value at dotted ``key`` in plain config data (all of it for no key). An unknown key
    is an error naming where the lookup stopped and the keys there (``root``: the data's name,
    e.g. ``scenario``, printed before the key)."""
    node, path = data, [root]
    for part in (key.split(".") if key else ()):
        if not isinstance(node, dict) or part not in node:
            there = (f"{'.'.join(path)} is a value, not a section" if not isinstance(node, dict)
                     else f"{'.'.join(path)} has no key '{part}' (its keys: {', '.join(node)})")
            raise HullSlamError(f"'{root}.{key}' does not exist: {there}")
        node = node[part]
        path.append(part)
    return node
