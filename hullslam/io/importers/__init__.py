"""Importers: real recordings (ROS bags, Oculus raw pings, folders of polar images) into the one
recording folder (ARCHITECTURE.md, "Recording folder").

``IMPORTERS`` maps the short name that ``hullslam import KIND`` takes to an importer class (the
:class:`~hullslam.io.importers.base.Importer` protocol, its ``name`` the key); other packages add
theirs through the entry-point group ``hullslam.importers`` (see ``hullslam.plugins``)::

    [project.entry-points."hullslam.importers"]
    mysonar = "mypackage.hullslam_plugin:MySonarImporter"   # MySonarImporter.name == "mysonar"
"""

from __future__ import annotations

from pathlib import Path

from hullslam import HullSlamError
from hullslam.config.base import load_config
from hullslam.io.importers.base import Importer, ImportSummary, Progress, no_progress
from hullslam.io.importers.images import ImageFolderImporter
from hullslam.io.importers.oculus import OculusImporter
from hullslam.io.importers.rosbag import RosbagImporter
from hullslam.plugins import registry

ENTRY_POINT_GROUP = "hullslam.importers"

IMPORTERS: dict[str, type[Importer]] = registry(
    (RosbagImporter, OculusImporter, ImageFolderImporter), ENTRY_POINT_GROUP)


def get_importer(kind: str) -> Importer:
    try:
        return IMPORTERS[kind]()
    except KeyError:
        raise HullSlamError(f"unknown import kind {kind!r}; known: "
                            f"{', '.join(sorted(IMPORTERS))}") from None


def import_recording(kind: str, source: Path | str, out: Path | str,
                     config_path: Path | str | None = None,
                     progress: Progress = no_progress) -> ImportSummary:
    """Import ``source`` with the importer ``kind`` into the recording folder ``out``.

    Args:
        kind: a key of ``IMPORTERS``.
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


__all__ = ["ENTRY_POINT_GROUP", "IMPORTERS", "ImportSummary", "Importer", "get_importer",
           "import_recording"]
