"""Importers: real recordings (ROS bags, Oculus raw pings, folders of polar images) into the one
recording folder (ARCHITECTURE.md, "Recording folder").

``IMPORTERS`` maps the short name that ``hullslam import KIND`` takes to an importer; other
packages add theirs through the entry-point group ``hullslam.importers`` (each entry point
names an object with the :class:`~hullslam.io.importers.base.Importer` protocol)::

    [project.entry-points."hullslam.importers"]
    mysonar = "mypackage.hullslam_plugin:MySonarImporter"
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

from hullslam import HullSlamError
from hullslam.config.base import load_config
from hullslam.io.importers.base import Importer, ImportSummary, Progress, no_progress
from hullslam.io.importers.images import ImageFolderImporter
from hullslam.io.importers.oculus import OculusImporter
from hullslam.io.importers.rosbag import RosbagImporter

ENTRY_POINT_GROUP = "hullslam.importers"

IMPORTERS: dict[str, Importer] = {
    "rosbag": RosbagImporter(),
    "oculus": OculusImporter(),
    "images": ImageFolderImporter(),
}


def available_importers() -> dict[str, Importer]:
    """The built-in importers and those of installed packages (entry points); a plug-in may
    not replace a built-in name."""
    found = dict(IMPORTERS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in IMPORTERS:
            raise HullSlamError(f"entry point {ep.value!r} ({ENTRY_POINT_GROUP}): the importer "
                                f"name {ep.name!r} is built in; choose another")
        loaded = ep.load()
        found[ep.name] = loaded() if isinstance(loaded, type) else loaded
    return found


def get_importer(kind: str) -> Importer:
    importers = available_importers()
    try:
        return importers[kind]
    except KeyError:
        raise HullSlamError(f"unknown import kind {kind!r}; known: "
                            f"{', '.join(sorted(importers))}") from None


def import_recording(kind: str, source: Path | str, out: Path | str,
                     config_path: Path | str | None = None,
                     progress: Progress = no_progress) -> ImportSummary:
    """Import ``source`` with the importer ``kind`` into the recording folder ``out``.

    Args:
        kind: a key of ``available_importers()``.
        source: the file or folder to read.
        out: the recording folder to write (must not exist or be empty).
        config_path: the import YAML (the importer's ``config_model``); None: its defaults.
        progress: ``progress(iterable, total, label)`` wrapper for long loops.
    """
    importer = get_importer(kind)
    source = Path(source)
    if not source.exists():
        raise HullSlamError(f"{source}: no such file or folder")
    config = load_config(importer.config_model, config_path)
    base_dir = Path(config_path).parent if config_path is not None else Path()
    return importer.run(source, Path(out), config, progress, base_dir)


__all__ = ["ENTRY_POINT_GROUP", "IMPORTERS", "ImportSummary", "Importer", "available_importers",
           "get_importer", "import_recording"]
