"""Registries of plug-in classes: the built-ins and those other packages register through
Python entry points (the convention pytest and flake8 use)::

    # another package's pyproject.toml
    [project.entry-points."hullslam.backends"]
    my_filter = "my_package.filters:MyFilter"     # MyFilter.name == "my_filter"

Groups: ``hullslam.frontends``, ``hullslam.backends``. A registered class carries its short
name as the class attribute ``name``, the key under which configs refer to it.
"""

from __future__ import annotations

from collections.abc import Iterable
from importlib.metadata import entry_points
from typing import TypeVar

from hullslam import HullSlamError

T = TypeVar("T")


def registry(builtins: Iterable[type[T]], group: str) -> dict[str, type[T]]:
    """Short name -> class: ``builtins``, then every entry point of ``group``.

    Raises HullSlamError naming the entry point when it fails to load, when its name is taken
    or when it differs from the class's ``name``.
    """
    out: dict[str, type[T]] = {cls.name: cls for cls in builtins}
    for ep in entry_points(group=group):
        try:
            cls = ep.load()
        except Exception as exc:  # a broken plug-in names itself instead of breaking hullslam
            raise HullSlamError(f"entry point {group}:{ep.name} ({ep.value}) failed to load: "
                                f"{exc}") from exc
        if ep.name in out:
            raise HullSlamError(f"entry point {group}:{ep.name}: the name is taken")
        if getattr(cls, "name", None) != ep.name:
            raise HullSlamError(f"entry point {group}:{ep.name}: its class is named "
                                f"'{getattr(cls, 'name', None)}'")
        out[ep.name] = cls
    return out
