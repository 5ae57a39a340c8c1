"""Registries of plug-in classes: the built-ins and those other packages register through
Python entry points (the convention pytest and flake8 use)::

    # another package's pyproject.toml
    [project.entry-points."hullslam.backends"]
    my_filter = "my_package.filters:MyFilter"     # MyFilter.name == "my_filter"

Groups: ``hullslam.frontends``, ``hullslam.backends``. A registered class carries its short
name as the class attribute ``name``, the key under which configs refer to it. A registry
loads its plug-ins when first read, not when hullslam is imported, so a plug-in may import
hullslam's modules (``hullslam.backend.base``, ...) without a circular import.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from importlib.metadata import entry_points
from typing import Generic, TypeVar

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


class Registry(Mapping[str, type[T]], Generic[T]):
    """``registry(builtins, group)`` as a read-only mapping, loaded when first read."""

    def __init__(self, builtins: Iterable[type[T]], group: str) -> None:
        self._builtins, self.group = tuple(builtins), group
        self._classes: dict[str, type[T]] | None = None

    def _loaded(self) -> dict[str, type[T]]:
        if self._classes is None:
            self._classes = registry(self._builtins, self.group)
        return self._classes

    def __getitem__(self, name: str) -> type[T]:
        return self._loaded()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._loaded())

    def __len__(self) -> int:
        return len(self._loaded())
