"""The recording's ``objects.yaml``: the a-priori object map (``HullObject`` rectangles in the hull
chart, see ``hullslam.hull.objects``) as a general-arrangement drawing would give it.

Contract, part of the recording folder::

    objects:
      - {id: butt_008, type: weld_butt, s_m: 96.0, g_m: 27.1, length_m: 0.025, width_m: 54.3,
         height_m: 0.004, label: null}
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import yaml

from hullslam import HullSlamError
from hullslam.config.base import read_yaml, validate
from hullslam.config.schema import ObjectConfig
from hullslam.hull.objects import HullObject

FIELDS = ("id", "type", "s_m", "g_m", "length_m", "width_m", "height_m", "label")


def write_objects_yaml(path: Path | str, objects: list[HullObject] | tuple[HullObject, ...]
                       ) -> None:
    """Write ``objects.yaml`` (format in the module docstring)."""
    rows = [{k: asdict(o)[k] for k in FIELDS} for o in objects]
    for row in rows:  # plain floats, so the file reads back without numpy tags
        for k in ("s_m", "g_m", "length_m", "width_m", "height_m"):
            row[k] = float(row[k])
    Path(path).write_text(yaml.safe_dump({"objects": rows}, sort_keys=False), encoding="utf-8")


def read_objects_yaml(path: Path | str) -> list[HullObject]:
    """Read ``objects.yaml``; every entry is validated like a config ``ObjectConfig``.

    Raises:
        HullSlamError: naming the file and the entry index and field at fault, or a duplicate id.
    """
    data = read_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list):
        raise HullSlamError(f"{path}: expected a mapping with an 'objects' list")
    out, seen = [], set()
    for i, entry in enumerate(data["objects"]):
        cfg = validate(ObjectConfig, entry, f"{path}: objects[{i}]")
        if cfg.id in seen:
            raise HullSlamError(f"{path}: objects[{i}].id: duplicate object id '{cfg.id}'")
        seen.add(cfg.id)
        out.append(HullObject(cfg.id, cfg.type, cfg.s_m, cfg.g_m, cfg.length_m, cfg.width_m,
                              cfg.height_m, cfg.label))
    return out
